"""Which joints of a skeleton are the hips, head, feet, toes, hands, shoulders and hips.

Name heuristics cover the common exports (CMU and MotionBuilder ``LeftUpLeg``, Mixamo
``mixamorig:LeftFoot``, 3ds Max ``Bip01 L Foot``, Blender ``foot.L``, game rigs ``foot_l``,
``l_ankle``); a ``--joint-map`` file (role = joint name) settles anything else. Roles are the
``fight:jointRoles`` tokens of the usdFight schema.
"""

from __future__ import annotations

import logging
import re

from usdfight.errors import JointsNotFound
from usdfight.motion.skeleton import Skeleton
from usdfight.records import JointMap

log = logging.getLogger(__name__)

ROLES = ("hips", "head", "leftFoot", "rightFoot", "leftToe", "rightToe", "leftHand",
         "rightHand", "leftShoulder", "rightShoulder", "leftHip", "rightHip")
"""Role names, in the order of :class:`usdfight.records.JointMap` fields."""

_FIELDS = ("hips", "head", "left_foot", "right_foot", "left_toe", "right_toe", "left_hand",
           "right_hand", "left_shoulder", "right_shoulder", "left_hip", "right_hip")

# Body-part words per limb role, best first; matched against the name with its side removed.
_PART_WORDS = {
    "Foot": ("foot", "ankle"),
    "Toe": ("toebase", "toe", "toes", "ball"),
    "Hand": ("hand", "wrist"),
    "Shoulder": ("upperarm", "arm", "shoulder"),
    "Hip": ("upleg", "upperleg", "thigh", "hip", "leg"),
}
_HIPS_WORDS = ("hips", "hip", "pelvis", "root")
_HEAD_WORDS = ("head",)
_SIDE_PATTERNS = {
    "left": (r"^left[_ .]?", r"^l[_ .]", r"[_ .]left$", r"[_ .]l$", r"^l(?=[A-Z])"),
    "right": (r"^right[_ .]?", r"^r[_ .]", r"[_ .]right$", r"[_ .]r$", r"^r(?=[A-Z])"),
}


def _bare(name: str) -> str:
    """The name without namespaces and rig prefixes (``mixamorig:``, ``Bip01 ``)."""
    name = name.split(":")[-1].split("|")[-1]
    return re.sub(r"^(bip\d*|bip01|b_|def[-_]|jnt[_ ]?)\s*", "", name, flags=re.IGNORECASE).strip()


def _side_and_part(name: str) -> tuple[str, str]:
    """``(side, part)`` of a joint name: side ``left``/``right``/``""``, part lower case."""
    bare = _bare(name)
    for side, patterns in _SIDE_PATTERNS.items():
        for pattern in patterns:
            flags = 0 if "(?=[A-Z])" in pattern else re.IGNORECASE
            stripped, count = re.subn(pattern, "", bare, flags=flags)
            if count and stripped:
                return side, re.sub(r"[_ .\d]", "", stripped).lower()
    return "", re.sub(r"[_ .\d]", "", bare).lower()


def _find(skeleton: Skeleton, side: str, words: tuple[str, ...]) -> int | None:
    """First joint (by word preference, then hierarchy order) of ``side`` whose part matches."""
    parsed = [_side_and_part(name) for name in skeleton.names]
    for word in words:
        for j, (joint_side, part) in enumerate(parsed):
            if joint_side == side and part == word:
                return j
    for word in words:
        for j, (joint_side, part) in enumerate(parsed):
            if joint_side == side and part.endswith(word) and "end" not in part:
                return j
    return None


def detect_joints(skeleton: Skeleton, overrides: dict[str, str] | None = None) -> JointMap:
    """The role joints of ``skeleton`` by name heuristics, with ``overrides`` (role -> name).

    Raises :class:`JointsNotFound` naming the roles and names looked for and the
    ``--joint-map`` option when a role cannot be found.

    >>> import numpy as np
    >>> names = ("Hips", "LeftUpLeg", "LeftFoot", "RightUpLeg", "RightFoot", "Head",
    ...          "LeftArm", "LeftHand", "RightArm", "RightHand")
    >>> sk = Skeleton(names, np.array([-1, 0, 1, 0, 3, 0, 0, 6, 0, 8]), np.zeros((10, 3)))
    >>> detect_joints(sk).left_toe  # no toe joint: the foot stands in
    2
    """
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(ROLES))
    if unknown:
        raise JointsNotFound(f"joint map names unknown role(s) {', '.join(unknown)}; roles are "
                             f"{', '.join(ROLES)}")
    found: dict[str, int | None] = {}
    for role, joint in overrides.items():
        if joint not in skeleton.names:
            raise JointsNotFound(f"joint map gives '{joint}' for {role} but the skeleton has no "
                                 f"such joint (it has {', '.join(skeleton.names[:8])}, ...)")
        found[role] = skeleton.index(joint)
    if "hips" not in found:
        hips = _find(skeleton, "", _HIPS_WORDS)
        found["hips"] = hips if hips is not None else int(next(
            j for j, parent in enumerate(skeleton.parents) if parent < 0))
    if "head" not in found:
        found["head"] = _find(skeleton, "", _HEAD_WORDS)
    for side in ("left", "right"):
        for part in ("Foot", "Hand", "Shoulder", "Hip", "Toe"):
            role = f"{side}{part}"
            if role in found:
                continue
            joint = _find(skeleton, side, _PART_WORDS[part])
            if joint is None and part == "Toe" and found.get(f"{side}Foot") is not None:
                children = skeleton.children(found[f"{side}Foot"])
                joint = children[0] if children else found[f"{side}Foot"]
            found[role] = joint
    missing = [role for role in ROLES if found.get(role) is None]
    if missing:
        looked = "; ".join(
            f"{role}: {_describe(role)}" for role in missing)
        raise JointsNotFound(
            f"skeleton has no recognisable {', '.join(missing)} joint(s) (looked for {looked}); "
            "give them with --joint-map FILE holding lines 'role = JointName'")
    log.debug("joint roles: %s", {role: skeleton.names[found[role]] for role in ROLES})
    return JointMap(**{field: int(found[role]) for field, role in zip(_FIELDS, ROLES)})


def _describe(role: str) -> str:
    """The names a role was looked for under, for error messages."""
    if role == "hips":
        return "/".join(_HIPS_WORDS)
    if role == "head":
        return "Head"
    side = "Left" if role.startswith("left") else "Right"
    part = role[len(side):]
    return "/".join(f"{side}{w.capitalize()}" for w in _PART_WORDS[part])


def role_names(skeleton: Skeleton, joints: JointMap) -> dict[str, str]:
    """Role -> joint name of a joint map, in :data:`ROLES` order."""
    return {role: skeleton.names[getattr(joints, field)] for field, role in zip(_FIELDS, ROLES)}


def joint_map_from_names(skeleton: Skeleton, names: dict[str, str]) -> JointMap:
    """A :class:`JointMap` from role -> joint name (every role given)."""
    return detect_joints(skeleton, names)


def read_joint_map(path: str) -> dict[str, str]:
    """Role -> joint name from a ``--joint-map`` file of ``role = JointName`` lines (``#`` comments)."""
    from usdfight.errors import UnreadableFile

    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read()
    except OSError as exc:
        raise UnreadableFile(f"{path}: cannot read the joint map ({exc.strerror}); "
                             "give a text file of 'role = JointName' lines") from None
    out: dict[str, str] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if "=" not in line and ":" not in line:
            raise JointsNotFound(f"{path}:{number}: expected 'role = JointName', found '{line}'")
        role, joint = re.split(r"[=:]", line, maxsplit=1)
        out[role.strip()] = joint.strip()
    return out


def upper_body(skeleton: Skeleton, joints: JointMap) -> list[int]:
    """Indices of the joints outside both legs (the hips, spine, head and arms)."""
    legs = {joints.left_hip, joints.right_hip}
    for j, parent in enumerate(skeleton.parents):
        if parent in legs:
            legs.add(j)
    return [j for j in range(skeleton.joint_count) if j not in legs]
