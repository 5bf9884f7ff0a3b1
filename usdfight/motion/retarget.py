"""Retargeting captured motion onto a production character's skeleton.

Three steps, all plain numpy over the core's arrays (metres, Y up):

1. **Joint matching** (:func:`match_joints`). Each skeleton's core joints (:data:`CORE_ROLES`:
   hips, spine, chest, neck, head and per side clavicle, upper arm, forearm, hand, thigh,
   shin, foot, toe) are found from a few name words and the hierarchy, not from one naming
   convention: the hands are the joints named ``wrist`` (else the shallowest ``hand``), the
   feet ``ankle`` (else ``foot``), the hips the lowest common ancestor of the feet, the chest
   that of the hands; forearm, upper arm and clavicle are the hand's ancestors in turn (twist
   and roll joints skipped), shin and thigh the foot's, the toe the foot's first child. So
   CMU's BVH (``LeftForeArm``) and ASF (``lradius``) names, HumanIK, Mixamo
   (``mixamorig_LeftHand``, ``mixamorig:LeftHand``), the Unreal mannequin (``lowerarm_l``)
   and SMPL (``L_Elbow``, whose ``L_Shoulder`` is the upper arm) all match. Spine and neck
   joints between the matched ends are paired evenly along their chains; the remaining
   joints pair when their names agree once rig prefixes and separators are gone (fingers
   of two CMU-like rigs). User pairs (``fight:characterJointMap``) override everything.
2. **Rest-pose matching and transfer** (:func:`retarget_motion`). Every matched character
   joint gets the capture joint's world rotation change from its rest pose, applied to the
   character's rest orientation after turning the character's rest bones onto the capture's
   rest bones (a T-pose capture drives an A-pose character with its arms where the capture's
   are): rotations are carried in each joint's own frame, whatever joint orients the rig
   has. Unmatched character joints (fingers, twist bones, face) keep their rest local
   transform, never identity; a floor root above the hips (the Unreal mannequin's ``root``,
   HumanIK's ``Reference``) keeps its rest rotation and height and follows the hips' floor
   position, the root motion game rigs expect. Bone lengths are the character's; the hips move as
   the capture's hips scaled by the leg-length ratio (:func:`leg_scale`).
3. **Feet** (two-bone IK on each leg): each ankle goes where the capture's ankle is, scaled by
   the same ratio, so a planted capture foot stays planted on the character (its slide is
   the capture's times the ratio); when the toe would go below the floor the ankle is raised
   until it does not.

Library keys, effector names and the measured sizes of the actions are carried over by
:func:`retarget_library`, so the planner and the physics see the character's proportions.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field, replace

import numpy as np

from usdfight.errors import BadInput
from usdfight.motion.rotations import (
    IDENTITY,
    quat_apply,
    quat_between,
    quat_inv,
    quat_mul,
    quat_normalize,
)
from usdfight.motion.skeleton import Clip, Skeleton, fk

log = logging.getLogger(__name__)

SIDES = ("left", "right")
LIMB_ROLES = ("clavicle", "upperArm", "forearm", "hand", "thigh", "shin", "foot", "toe")
CORE_ROLES = ("hips", "spine", "chest", "neck", "head") + tuple(
    f"{side}{role[0].upper()}{role[1:]}" for side in SIDES for role in LIMB_ROLES)
"""The joints every humanoid rig has and retargeting needs matched, by role name."""
REQUIRED_ROLES = ("hips", "chest", "head", "leftUpperArm", "leftForearm", "leftHand",
                  "rightUpperArm", "rightForearm", "rightHand", "leftThigh", "leftShin",
                  "leftFoot", "rightThigh", "rightShin", "rightFoot")
"""Roles without which a skeleton cannot be retargeted (the others may be missing: a rig
without clavicles or toes still works)."""
FLOOR_M = 0.0
"""Height of the floor in the core's space, metres."""

_PREFIXES = re.compile(r"^(mixamorig\d*[_:]|m_avg_|f_avg_|smpl_|bip\d+[_ ]|b_|def[-_]|jnt_|"
                       r"bn_|j_)", re.IGNORECASE)
_SKIP_WORDS = ("twist", "roll", "end", "nub", "site", "top", "ik", "pole", "ctrl", "helper",
               "dummy", "null")
_ASF_PARTS = ("clavicle", "humerus", "radius", "wrist", "hand", "fingers", "thumb", "hipjoint",
              "femur", "tibia", "foot", "toes")


def bare_name(name: str) -> str:
    """``name`` without namespaces, rig prefixes and separators, lower case
    (``mixamorig_LeftHand`` -> ``lefthand``).

    >>> bare_name("mixamorig:LeftForeArm"), bare_name("m_avg_L_Elbow")
    ('leftforearm', 'lelbow')
    """
    name = str(name).split("|")[-1]
    name = name.split(":")[-1] if not name.lower().startswith("mixamorig:") else name[10:]
    name = _PREFIXES.sub("", name)
    return re.sub(r"[^0-9a-z]", "", name.lower())


def _words(name: str) -> list[str]:
    """Lower-case words of a joint name split at separators and case changes."""
    name = _PREFIXES.sub("", str(name).split(":")[-1])
    spaced = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", name)
    spaced = re.sub(r"([A-Z])([A-Z][a-z])", r"\1 \2", spaced)
    return [w for w in re.split(r"[^0-9A-Za-z]+", spaced.lower()) if w]


def side_of(name: str) -> str:
    """``"left"``, ``"right"`` or ``""`` from a joint name's words (``LeftArm``, ``upperarm_l``,
    ``L_Hip``, ``lhumerus``, ``Bip01 L Thigh``).

    >>> [side_of(n) for n in ("LeftUpLeg", "calf_r", "m_avg_L_Knee", "rfemur", "Spine")]
    ['left', 'right', 'left', 'right', '']
    """
    words = _words(name)
    for word in words:
        if word.startswith("left") or word == "l":
            return "left"
        if word.startswith("right") or word == "r":
            return "right"
    if words:
        first = words[0]
        for prefix, side in (("l", "left"), ("r", "right")):
            if first.startswith(prefix) and first[1:] in _ASF_PARTS:
                return side
    return ""


def _skipped(name: str) -> bool:
    bare = bare_name(name)
    return any(word in bare for word in _SKIP_WORDS)


@dataclass(frozen=True)
class JointMatch:
    """Which character joint each capture joint drives."""

    source_names: tuple[str, ...]
    """The capture skeleton's joint names."""
    target_names: tuple[str, ...]
    """The character skeleton's joint names."""
    source_of: np.ndarray
    """``(J_target,)`` int capture joint driving each character joint, ``-1`` for none (the
    joint is held at its rest transform)."""
    source_roles: dict = field(default_factory=dict)
    """Core role name -> capture joint index, for the roles found."""
    target_roles: dict = field(default_factory=dict)
    """Core role name -> character joint index, for the roles found."""

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """``(capture joint, character joint)`` names of every match, character order."""
        return [(self.source_names[s], self.target_names[t])
                for t, s in enumerate(self.source_of.tolist()) if s >= 0]

    @property
    def unmatched_source(self) -> list[str]:
        """Capture joints that drive nothing."""
        used = set(self.source_of[self.source_of >= 0].tolist())
        return [name for j, name in enumerate(self.source_names) if j not in used]

    @property
    def floor_roots(self) -> list[str]:
        """Unmatched character joints above the hips (a floor root), which follow the hips'
        floor position."""
        hips = self.target_roles.get("hips")
        if hips is None or len(self._target_parents) == 0:
            return []
        return [self.target_names[j] for j in _ancestors(self._target_parents, hips)[1:]
                if self.source_of[j] < 0]

    @property
    def at_rest(self) -> list[str]:
        """Character joints held at their rest transform (rotation and translation)."""
        moving = set(self.floor_roots)
        return [self.target_names[t] for t in np.flatnonzero(self.source_of < 0)
                if self.target_names[t] not in moving]

    @property
    def unmatched_roles(self) -> list[str]:
        """Core roles found on one side but not matched onto each other."""
        out = []
        for role in CORE_ROLES:
            s, t = self.source_roles.get(role), self.target_roles.get(role)
            if s is None or t is None or self.source_of[t] != s:
                out.append(role)
        return out

    def target_joint(self, source_name: str) -> str:
        """The character joint driven by capture joint ``source_name`` or, when it drives
        none, by its nearest matched ancestor (``""`` when there is none)."""
        if source_name not in self.source_names:
            return ""
        wanted = self.source_names.index(source_name)
        driven = {int(s): t for t, s in enumerate(self.source_of.tolist()) if s >= 0}
        parents = self._source_parents
        joint = wanted
        while joint >= 0:
            if joint in driven:
                return self.target_names[driven[joint]]
            joint = int(parents[joint])
        return ""

    _source_parents: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64),
                                        repr=False)
    _target_parents: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64),
                                        repr=False)

    def report(self) -> list[str]:
        """Lines describing the match: the pairs, capture joints unused, joints at rest."""
        lines = [f"  {source} -> {target}" for source, target in self.pairs]
        lines.append("  capture joints driving nothing: "
                     + (", ".join(self.unmatched_source) or "none"))
        lines.append("  character joints held at rest: " + (", ".join(self.at_rest) or "none"))
        if self.floor_roots:
            lines.append("  character joints following the hips on the floor: "
                         + ", ".join(self.floor_roots))
        missing = self.unmatched_roles
        if missing:
            lines.append("  core joints unmatched: " + ", ".join(missing))
        return lines


def find_roles(skeleton: Skeleton) -> dict[str, int]:
    """Core role -> joint index of ``skeleton`` (see the module docstring); roles not found
    are absent.

    >>> from usdfight.synth.body import sample_skeleton
    >>> roles = find_roles(sample_skeleton())
    >>> [sample_skeleton().names[roles[r]] for r in ("hips", "chest", "leftUpperArm")]
    ['Hips', 'Spine2', 'LeftArm']
    """
    names = skeleton.names
    parents = skeleton.parents
    depth = _depths(parents)
    roles: dict[str, int] = {}

    def named(side: str, words: tuple[str, ...]) -> int | None:
        for word in words:
            found = [j for j, n in enumerate(names)
                     if side_of(n) == side and not _skipped(n) and word in _part(n)]
            if found:
                return min(found, key=lambda j: (depth[j], j))
        return None

    for side in SIDES:
        hand = named(side, ("wrist",)) if named(side, ("wrist",)) is not None else \
            named(side, ("hand",))
        foot = named(side, ("ankle",)) if named(side, ("ankle",)) is not None else \
            named(side, ("foot",))
        if hand is not None:
            roles[f"{side}Hand"] = hand
        if foot is not None:
            roles[f"{side}Foot"] = foot
            children = [c for c in skeleton.children(foot) if not _skipped(names[c])]
            if children:
                roles[f"{side}Toe"] = children[0]
    if "leftFoot" in roles and "rightFoot" in roles:
        roles["hips"] = _common_ancestor(parents, roles["leftFoot"], roles["rightFoot"])
    if "leftHand" in roles and "rightHand" in roles:
        roles["chest"] = _common_ancestor(parents, roles["leftHand"], roles["rightHand"])
    for side in SIDES:
        for role_list, start in ((("forearm", "upperArm", "clavicle"), f"{side}Hand"),
                                 (("shin", "thigh"), f"{side}Foot")):
            joint = roles.get(start)
            stop = roles.get("chest") if role_list[0] == "forearm" else roles.get("hips")
            for role in role_list:
                if joint is None:
                    break
                joint = _parent_skipping(parents, names, joint)
                if joint is None or joint == stop or joint < 0:
                    break
                roles[f"{side}{role[0].upper()}{role[1:]}"] = joint
    if "chest" in roles:
        heads = [j for j, n in enumerate(names) if "head" in _part(n) and not _skipped(n)
                 and not side_of(n) and _is_ancestor(parents, roles["chest"], j)]
        if heads:
            roles["head"] = min(heads, key=lambda j: (depth[j], j))
            neck = _path_down(parents, roles["chest"], roles["head"])
            if len(neck) > 1:
                roles["neck"] = neck[0]
    if "hips" in roles and "chest" in roles:
        spine = _path_down(parents, roles["hips"], roles["chest"])
        if len(spine) > 1:
            roles["spine"] = spine[0]
    return roles


def match_joints(source: Skeleton, target: Skeleton,
                 overrides: tuple[tuple[str, str], ...] | list = ()) -> JointMatch:
    """Match the capture skeleton ``source`` onto the character skeleton ``target``.

    ``overrides`` are ``(capture joint, character joint)`` name pairs applied last; an empty
    character joint unmatches the capture joint. Raises :class:`BadInput` for a pair naming
    a joint that does not exist.
    """
    source_roles = find_roles(source)
    target_roles = find_roles(target)
    source_of = np.full(target.joint_count, -1, dtype=np.int64)
    for role, t in target_roles.items():
        if role in source_roles:
            source_of[t] = source_roles[role]
    for top, bottom in (("hips", "chest"), ("chest", "head")):
        if all(role in source_roles and role in target_roles for role in (top, bottom)):
            _pair_chain(source_of, _path_down(source.parents, source_roles[top],
                                              source_roles[bottom])[:-1],
                        _path_down(target.parents, target_roles[top],
                                   target_roles[bottom])[:-1])
    used = set(source_of[source_of >= 0].tolist())
    source_bare = {bare_name(n): j for j, n in enumerate(source.names)}
    for t, name in enumerate(target.names):
        s = source_bare.get(bare_name(name))
        if source_of[t] < 0 and s is not None and s not in used:
            source_of[t] = s
            used.add(s)
    for capture_name, character_name in overrides:
        if capture_name not in source.names:
            raise BadInput(f"fight:characterJointMap names capture joint {capture_name!r}, "
                           "which the library's skeleton does not have")
        s = source.names.index(capture_name)
        source_of[source_of == s] = -1
        if character_name:
            if character_name not in target.names:
                raise BadInput(f"fight:characterJointMap names character joint "
                               f"{character_name!r}, which the character's Skeleton does not "
                               "have")
            source_of[target.names.index(character_name)] = s
    _drop_inconsistent(source_of, source.parents, target.parents)
    return JointMatch(tuple(source.names), tuple(target.names), source_of, source_roles,
                      target_roles, source.parents.copy(), target.parents.copy())


def parse_joint_map(pairs) -> tuple[tuple[str, str], ...]:
    """``("capture=character", ...)`` strings as ``(capture, character)`` pairs; raises
    :class:`BadInput` for an entry without ``=``."""
    out = []
    for entry in pairs:
        if "=" not in str(entry):
            raise BadInput(f"fight:characterJointMap entry {entry!r} is not "
                           "'captureJoint=characterJoint'")
        capture, character = (part.strip() for part in str(entry).split("=", 1))
        out.append((capture, character))
    return tuple(out)


def check_match(match: JointMatch, where: str) -> None:
    """Raise :class:`BadInput` naming ``where`` when a required role is unmatched."""
    missing = [role for role in REQUIRED_ROLES if role in match.unmatched_roles]
    if missing:
        raise BadInput(f"{where}: core joints {', '.join(missing)} of the character are not "
                       "matched to the capture's; name them in fight:characterJointMap "
                       "('captureJoint=characterJoint')")


def leg_length(skeleton: Skeleton, roles: dict[str, int]) -> float:
    """Mean rest length thigh-to-ankle of both legs, metres (0 when the legs are not found)."""
    gpos = rest_world(skeleton)[1]
    lengths = []
    for side in SIDES:
        thigh, shin, foot = (roles.get(f"{side}{r}") for r in ("Thigh", "Shin", "Foot"))
        if None not in (thigh, shin, foot):
            lengths.append(np.linalg.norm(gpos[shin] - gpos[thigh])
                           + np.linalg.norm(gpos[foot] - gpos[shin]))
    return float(np.mean(lengths)) if lengths else 0.0


def leg_scale(source: Skeleton, target: Skeleton, match: JointMatch,
              target_rest_lrot: np.ndarray | None = None) -> float:
    """Character leg length over capture leg length (the root motion scale)."""
    source_leg = leg_length(source, match.source_roles)
    target_leg = leg_length_posed(target, target_rest_lrot, match.target_roles)
    return target_leg / source_leg if source_leg > 0.0 and target_leg > 0.0 else 1.0


def leg_length_posed(skeleton: Skeleton, rest_lrot: np.ndarray | None, roles: dict) -> float:
    """:func:`leg_length` measured in the pose ``rest_lrot`` (lengths do not depend on it)."""
    del rest_lrot  # bone lengths are the offsets' norms whatever the rest rotations
    return leg_length(skeleton, roles)


def rest_world(skeleton: Skeleton, rest_lrot: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
    """``(J, 4)`` world rotations and ``(J, 3)`` positions of the rest pose, metres."""
    if rest_lrot is None:
        rest_lrot = np.tile(IDENTITY, (skeleton.joint_count, 1))
    return fk(np.asarray(rest_lrot, dtype=float), skeleton.offsets, skeleton.parents)


def rest_alignment(source: Skeleton, target: Skeleton, match: JointMatch,
                   source_rest_lrot: np.ndarray | None = None,
                   target_rest_lrot: np.ndarray | None = None) -> np.ndarray:
    """``(J_target, 4)`` world rotations turning each matched character joint's rest bones onto
    the capture's rest bones (T against A pose); identity for unmatched joints.

    The bones of a character joint run to the matched joints below it; one bone turns by the
    shortest arc, several by the best-fitting rotation, none (a hand without matched fingers)
    by its parent's alignment.
    """
    _, source_gpos = rest_world(source, source_rest_lrot)
    _, target_gpos = rest_world(target, target_rest_lrot)
    source_of = match.source_of
    parents = target.parents
    nearest = _nearest_matched_ancestor(parents, source_of)
    alignment = np.tile(IDENTITY, (target.joint_count, 1))
    for t in range(target.joint_count):
        if source_of[t] < 0:
            parent = nearest[t]
            alignment[t] = alignment[parent] if parent >= 0 else IDENTITY
            continue
        below = [c for c in range(target.joint_count) if nearest[c] == t and source_of[c] >= 0]
        target_bones = np.array([target_gpos[c] - target_gpos[t] for c in below]).reshape(-1, 3)
        source_bones = np.array([source_gpos[source_of[c]] - source_gpos[source_of[t]]
                                 for c in below]).reshape(-1, 3)
        keep = (np.linalg.norm(target_bones, axis=-1) > 1e-6) & (
            np.linalg.norm(source_bones, axis=-1) > 1e-6)
        target_bones, source_bones = target_bones[keep], source_bones[keep]
        if len(target_bones) == 0:
            parent = nearest[t]
            alignment[t] = alignment[parent] if parent >= 0 else IDENTITY
        elif len(target_bones) == 1:
            alignment[t] = quat_between(target_bones[0], source_bones[0])
        else:
            alignment[t] = _best_rotation(target_bones, source_bones)
    return alignment


def retarget_motion(lrot: np.ndarray, lpos: np.ndarray, source: Skeleton, target: Skeleton,
                    match: JointMatch, target_rest_lrot: np.ndarray | None = None,
                    source_rest_lrot: np.ndarray | None = None,
                    scale: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Capture local transforms ``(F, Js, 4)``/``(F, Js, 3)`` (metres, Y up) as the
    character's ``(F, Jt, 4)``/``(F, Jt, 3)``.

    ``target_rest_lrot`` ``(Jt, 4)`` are the character's rest local rotations (its joint
    orients; identity by default), ``source_rest_lrot`` the capture's (identity, BVH's rest
    pose, by default); ``scale`` the root motion scale (:func:`leg_scale` by default).
    The result is for the :func:`neutral_skeleton` of ``target`` (identity rest rotations,
    the core's convention); :func:`rig_transforms` gives the rig's own local transforms.
    Translations of every joint but the hips are the rest offsets.
    """
    lrot = np.asarray(lrot, dtype=float)
    lpos = np.asarray(lpos, dtype=float)
    target_count = target.joint_count
    if target_rest_lrot is None:
        target_rest_lrot = np.tile(IDENTITY, (target_count, 1))
    target_rest_lrot = quat_normalize(np.asarray(target_rest_lrot, dtype=float))
    if scale is None:
        scale = leg_scale(source, target, match, target_rest_lrot)
    source_rest_grot, _ = rest_world(source, source_rest_lrot)
    target_rest_grot, _ = rest_world(target, target_rest_lrot)
    alignment = rest_alignment(source, target, match, source_rest_lrot, target_rest_lrot)
    source_grot, source_gpos = fk(lrot, lpos, source.parents)
    frames = lrot.shape[0]
    source_of = match.source_of
    hips = match.target_roles.get("hips", -1)
    source_hips = match.source_roles.get("hips", -1)
    grot = np.empty((frames, target_count, 4))
    gpos = np.empty((frames, target_count, 3))
    hips_world = scale * source_gpos[:, source_hips] if source_hips >= 0 else None
    floor_roots = set(_ancestors(target.parents, hips)[1:]) if hips >= 0 else set()
    for t, parent in enumerate(target.parents):
        s = source_of[t]
        if s >= 0:
            change = quat_mul(source_grot[:, s], quat_inv(source_rest_grot[s]))
            grot[:, t] = quat_mul(change, quat_mul(alignment[t], target_rest_grot[t]))
        elif parent >= 0:
            grot[:, t] = quat_mul(grot[:, parent], target_rest_lrot[t])
        else:
            grot[:, t] = target_rest_lrot[t]
        if t == hips and hips_world is not None:
            gpos[:, t] = hips_world
        elif parent < 0 and t in floor_roots and s < 0 and hips_world is not None:
            # A floor root above the hips (game rigs' root motion) carries the hips' floor
            # position; its rotation and height stay at rest.
            gpos[:, t] = np.stack([hips_world[:, 0], np.full(frames, target.offsets[t][1]),
                                   hips_world[:, 2]], axis=-1)
        elif parent >= 0:
            gpos[:, t] = gpos[:, parent] + quat_apply(grot[:, parent], target.offsets[t])
        else:
            gpos[:, t] = target.offsets[t]
    feet = [match.source_roles[r] for r in ("leftFoot", "rightFoot", "leftToe", "rightToe")
            if r in match.source_roles]
    floor = min(FLOOR_M, scale * float(np.min(source_gpos[:, feet, 1]))) if feet else FLOOR_M
    for side in SIDES:
        _leg_ik(grot, gpos, target, target_rest_lrot, match, side, scale * source_gpos, floor)
    neutral_grot = quat_mul(grot, quat_inv(target_rest_grot))
    return _to_local(neutral_grot, gpos, neutral_skeleton(target, target_rest_lrot), hips)


def neutral_skeleton(skeleton: Skeleton, rest_lrot: np.ndarray | None) -> Skeleton:
    """``skeleton`` with its rest pose ``rest_lrot`` baked into the offsets: the same rest
    joint positions with identity rest rotations (the core's convention, BVH's), so the
    planner, the physics and the capsules measure the character as it stands.

    :func:`retarget_motion` returns motion for this skeleton; :func:`rig_transforms` turns
    it back into the rig's own joint frames for writing.
    """
    _, gpos = rest_world(skeleton, rest_lrot)
    offsets = gpos.copy()
    has_parent = skeleton.parents >= 0
    offsets[has_parent] = gpos[has_parent] - gpos[skeleton.parents[has_parent]]
    return Skeleton(skeleton.names, skeleton.parents, offsets)


def rig_transforms(lrot: np.ndarray, lpos: np.ndarray, skeleton: Skeleton,
                   rest_lrot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local transforms ``(F, J, 4)``/``(F, J, 3)`` of the :func:`neutral_skeleton` of
    ``skeleton`` as the rig's own: rotations in each joint's frame (its rest rotation
    ``rest_lrot`` included), translations the rig's rest offsets except where the motion
    moves a joint (the roots and the hips)."""
    neutral = neutral_skeleton(skeleton, rest_lrot)
    rest_grot, _ = rest_world(skeleton, rest_lrot)
    grot, gpos = fk(lrot, lpos, skeleton.parents)
    rig_grot = quat_mul(grot, rest_grot)
    out_rot = np.empty_like(rig_grot)
    out_pos = np.broadcast_to(skeleton.offsets, gpos.shape).copy()
    for j, parent in enumerate(skeleton.parents):
        if parent < 0:
            out_rot[:, j] = rig_grot[:, j]
            out_pos[:, j] = gpos[:, j]
            continue
        inverse = quat_inv(rig_grot[:, parent])
        out_rot[:, j] = quat_mul(inverse, rig_grot[:, j])
        if not np.allclose(lpos[:, j], neutral.offsets[j], atol=1e-9):
            out_pos[:, j] = quat_apply(inverse, gpos[:, j] - gpos[:, parent])
    return quat_normalize(out_rot), out_pos


def retarget_clip(clip: Clip, target: Skeleton, match: JointMatch,
                  target_rest_lrot: np.ndarray | None = None, scale: float | None = None,
                  neutral: Skeleton | None = None) -> Clip:
    """:func:`retarget_motion` of a whole :class:`Clip` (same frame rate and metadata), on the
    :func:`neutral_skeleton` of ``target`` (``neutral`` when already built)."""
    new_lrot, new_lpos = retarget_motion(clip.lrot, clip.lpos, clip.skeleton, target, match,
                                         target_rest_lrot, scale=scale)
    if neutral is None:
        neutral = neutral_skeleton(target, target_rest_lrot)
    return Clip(neutral, new_lrot, new_lpos, clip.fps, clip.name, dict(clip.meta))


def retarget_library(library, target: Skeleton, target_rest_lrot: np.ndarray | None,
                     match: JointMatch):
    """A :class:`~usdfight.records.MotionLibrary` whose takes are retargeted onto ``target``
    (its skeleton the :func:`neutral_skeleton` of ``target``).

    Actions keep their frames; their effector joints are renamed to the character joints
    they drive and their measured sizes (reach, root displacement, impact speed) scaled by
    the leg ratio; the role joints are the character's. The planner and the physics then
    measure everything on the character's bones.
    """
    scale = leg_scale(library.skeleton, target, match, target_rest_lrot)
    neutral = neutral_skeleton(target, target_rest_lrot)
    takes = [retarget_clip(take, target, match, target_rest_lrot, scale, neutral)
             for take in library.takes]
    joints = joint_map_from_roles(match.target_roles)
    actions = [replace(action,
                       effector=match.target_joint(action.effector) if action.effector else "",
                       reach_m=action.reach_m * scale,
                       impact_speed=action.impact_speed * scale,
                       root_delta=tuple(float(v) * scale for v in action.root_delta))
               for action in library.actions]
    return replace(library, skeleton=neutral, joints=joints, takes=takes, actions=actions,
                   body_scale=library.body_scale * scale)


def joint_map_from_roles(roles: dict[str, int]):
    """The :class:`~usdfight.records.JointMap` of :func:`find_roles`' roles (its shoulders are
    the upper arms, its hips the thighs, toes fall back to the feet); raises
    :class:`BadInput` naming a missing role."""
    from usdfight.records import JointMap

    try:
        return JointMap(hips=roles["hips"], head=roles["head"], left_foot=roles["leftFoot"],
                        right_foot=roles["rightFoot"],
                        left_toe=roles.get("leftToe", roles["leftFoot"]),
                        right_toe=roles.get("rightToe", roles["rightFoot"]),
                        left_hand=roles["leftHand"], right_hand=roles["rightHand"],
                        left_shoulder=roles["leftUpperArm"],
                        right_shoulder=roles["rightUpperArm"], left_hip=roles["leftThigh"],
                        right_hip=roles["rightThigh"])
    except KeyError as missing:
        raise BadInput(f"the skeleton has no {missing.args[0]} joint; name it in "
                       "fight:characterJointMap") from None


def foot_slide(gpos: np.ndarray, foot: int, planted: np.ndarray) -> np.ndarray:
    """Horizontal movement of joint ``foot`` into each planted frame, metres, ``(P,)``.

    ``gpos`` ``(F, J, 3)``; ``planted`` ``(F,)`` bool (a frame counts when it and the frame
    before are planted).
    """
    step = np.linalg.norm(np.diff(gpos[:, foot, [0, 2]], axis=0), axis=-1)
    both = np.asarray(planted[1:], dtype=bool) & np.asarray(planted[:-1], dtype=bool)
    return step[both]


def planted_frames(gpos: np.ndarray, foot: int, fps: float, speed_m_s: float = 0.25,
                   height_m: float = 0.15) -> np.ndarray:
    """``(F,)`` bool: frames where joint ``foot`` is low and slow (a planted foot)."""
    speed = np.zeros(gpos.shape[0])
    if gpos.shape[0] > 1:
        speed = np.linalg.norm(np.gradient(gpos[:, foot], axis=0), axis=-1) * fps
    low = gpos[:, foot, 1] <= gpos[:, foot, 1].min() + height_m
    return (speed <= speed_m_s) & low


# --- helpers ---------------------------------------------------------------------------


def _part(name: str) -> str:
    """The name's bare form with side markers removed (``LeftForeArm`` -> ``forearm``)."""
    words = [w for w in _words(name) if w not in ("l", "r")]
    joined = "".join(words)
    for side in SIDES:
        if joined.startswith(side):
            return joined[len(side):]
    if side_of(name) and words and words[0][1:] in _ASF_PARTS:
        return words[0][1:] + "".join(words[1:])
    return joined


def _depths(parents: np.ndarray) -> np.ndarray:
    depth = np.zeros(len(parents), dtype=np.int64)
    for j, parent in enumerate(parents):
        depth[j] = depth[parent] + 1 if parent >= 0 else 0
    return depth


def _ancestors(parents: np.ndarray, joint: int) -> list[int]:
    """``joint`` and its ancestors, itself first."""
    out = []
    while joint >= 0:
        out.append(int(joint))
        joint = int(parents[joint])
    return out


def _common_ancestor(parents: np.ndarray, a: int, b: int) -> int:
    above_a = _ancestors(parents, a)
    for joint in _ancestors(parents, b):
        if joint in above_a:
            return joint
    return -1


def _is_ancestor(parents: np.ndarray, ancestor: int, joint: int) -> bool:
    return ancestor in _ancestors(parents, joint)[1:]


def _path_down(parents: np.ndarray, top: int, bottom: int) -> list[int]:
    """Joints from below ``top`` down to ``bottom`` inclusive (empty when not below)."""
    chain = _ancestors(parents, bottom)
    if top not in chain:
        return []
    return chain[:chain.index(top)][::-1]


def _parent_skipping(parents: np.ndarray, names, joint: int) -> int | None:
    """The nearest ancestor of ``joint`` that is not a twist, roll or helper joint."""
    parent = int(parents[joint])
    while parent >= 0 and _skipped(names[parent]):
        parent = int(parents[parent])
    return parent if parent >= 0 else None


def _pair_chain(source_of: np.ndarray, source_chain: list[int], target_chain: list[int]) -> None:
    """Pair the joints of two chains evenly (both start with an already matched joint)."""
    source_inner, target_inner = source_chain[1:], target_chain[1:]
    count = min(len(source_inner), len(target_inner))
    if count == 0:
        return
    source_pick = np.round(np.linspace(0, len(source_inner) - 1, count + 2)[1:-1]).astype(int) \
        if count < len(source_inner) else np.arange(count)
    target_pick = np.round(np.linspace(0, len(target_inner) - 1, count + 2)[1:-1]).astype(int) \
        if count < len(target_inner) else np.arange(count)
    for s, t in zip(source_pick.tolist(), target_pick.tolist()):
        if source_of[target_inner[t]] < 0:
            source_of[target_inner[t]] = source_inner[s]


def _drop_inconsistent(source_of: np.ndarray, source_parents: np.ndarray,
                       target_parents: np.ndarray) -> None:
    """Unmatch character joints whose matched ancestor drives a capture joint that is not an
    ancestor of theirs (a crossed-over pair), and duplicate uses of one capture joint."""
    seen: set[int] = set()
    for t in range(len(source_of)):
        s = int(source_of[t])
        if s < 0:
            continue
        if s in seen:
            source_of[t] = -1
            continue
        seen.add(s)
        parent = int(target_parents[t])
        while parent >= 0 and source_of[parent] < 0:
            parent = int(target_parents[parent])
        if parent >= 0 and not _is_ancestor(source_parents, int(source_of[parent]), s):
            source_of[t] = -1


def _nearest_matched_ancestor(parents: np.ndarray, source_of: np.ndarray) -> np.ndarray:
    """``(J,)`` nearest strict ancestor that is matched, ``-1`` when none."""
    out = np.full(len(parents), -1, dtype=np.int64)
    for j, parent in enumerate(parents):
        if parent >= 0:
            out[j] = parent if source_of[parent] >= 0 else out[parent]
    return out


def _best_rotation(from_vectors: np.ndarray, to_vectors: np.ndarray) -> np.ndarray:
    """``(4,)`` rotation best turning unit directions ``from_vectors`` onto ``to_vectors``."""
    from scipy.spatial.transform import Rotation

    a = from_vectors / np.linalg.norm(from_vectors, axis=-1, keepdims=True)
    b = to_vectors / np.linalg.norm(to_vectors, axis=-1, keepdims=True)
    rotation, _ = Rotation.align_vectors(b, a)
    return rotation.as_quat()


def _axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    half = 0.5 * angle[..., None]
    return np.concatenate([axis * np.sin(half), np.cos(half)], axis=-1)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _leg_ik(grot: np.ndarray, gpos: np.ndarray, target: Skeleton, target_rest_lrot: np.ndarray,
            match: JointMatch, side: str, goals: np.ndarray, floor: float) -> None:
    """Two-bone IK turning thigh and shin so the ankle reaches ``goals`` (the scaled capture
    joints, ``(F, Js, 3)``), the toe kept above ``floor`` (metres); updates ``grot``/``gpos``
    of the leg in place."""
    roles, source_roles = match.target_roles, match.source_roles
    names = [f"{side}{r}" for r in ("Thigh", "Shin", "Foot")]
    if any(name not in roles for name in names) or f"{side}Foot" not in source_roles:
        return
    thigh, shin, foot = (roles[name] for name in names)
    if match.source_of[foot] < 0:
        return
    goal = goals[:, source_roles[f"{side}Foot"]].copy()
    toe = roles.get(f"{side}Toe")
    if toe is not None:
        # The toe hangs off the ankle with the foot's world rotation, which IK leaves alone.
        toe_offset = gpos[:, toe] - gpos[:, foot]
        lift = np.maximum(floor - (goal[:, 1] + toe_offset[:, 1]), 0.0)
        goal[:, 1] += lift
    upper = float(np.linalg.norm(gpos[0, shin] - gpos[0, thigh]))
    lower = float(np.linalg.norm(gpos[0, foot] - gpos[0, shin]))
    a, b, c = gpos[:, thigh], gpos[:, shin], gpos[:, foot]
    reach = np.clip(np.linalg.norm(goal - a, axis=-1), 1e-4, (upper + lower) * (1 - 1e-4))
    current_hip = np.arccos(np.clip(np.sum(_unit(c - a) * _unit(b - a), axis=-1), -1, 1))
    current_knee = np.arccos(np.clip(np.sum(_unit(a - b) * _unit(c - b), axis=-1), -1, 1))
    wanted_hip = np.arccos(np.clip((lower ** 2 - upper ** 2 - reach ** 2)
                                   / (-2.0 * upper * reach), -1, 1))
    wanted_knee = np.arccos(np.clip((reach ** 2 - upper ** 2 - lower ** 2)
                                    / (-2.0 * upper * lower), -1, 1))
    axis = np.cross(c - a, b - a)
    weak = np.linalg.norm(axis, axis=-1) < 1e-6
    if np.any(weak):
        hips = roles.get("hips", 0)
        sideways = quat_apply(grot[:, hips], np.array([1.0, 0.0, 0.0]))
        axis = np.where(weak[:, None], -sideways, axis)
    axis = _unit(axis)
    bend_hip = _axis_angle(axis, wanted_hip - current_hip)
    bend_knee = _axis_angle(axis, wanted_knee - current_knee)
    bent_c = a + quat_apply(bend_hip, (b - a) + quat_apply(bend_knee, c - b))
    swing = quat_between(bent_c - a, goal - a)
    turn = quat_mul(swing, bend_hip)
    foot_grot = grot[:, foot].copy()
    leg = [j for j in range(target.joint_count) if _is_ancestor(target.parents, thigh, j)
           or j == thigh]
    for j in leg:
        if j == thigh:
            grot[:, j] = quat_normalize(quat_mul(turn, grot[:, j]))
        elif j == shin:
            grot[:, j] = quat_normalize(quat_mul(turn, quat_mul(bend_knee, grot[:, j])))
        elif j == foot:
            grot[:, j] = foot_grot
        elif match.source_of[j] < 0:
            grot[:, j] = quat_mul(grot[:, int(target.parents[j])], target_rest_lrot[j])
        if j != thigh:
            parent = int(target.parents[j])
            gpos[:, j] = gpos[:, parent] + quat_apply(grot[:, parent], target.offsets[j])


def _to_local(grot: np.ndarray, gpos: np.ndarray, target: Skeleton, hips: int
              ) -> tuple[np.ndarray, np.ndarray]:
    """World rotations and positions back to local ones: every rotation, and the translation
    of the roots and of ``hips`` (the joint the root motion moves); other translations are
    the rest offsets."""
    parents = target.parents
    lrot = np.empty_like(grot)
    lpos = np.broadcast_to(target.offsets, gpos.shape).copy()
    for j, parent in enumerate(parents):
        if parent < 0:
            lrot[:, j] = grot[:, j]
            lpos[:, j] = gpos[:, j]
        else:
            inverse = quat_inv(grot[:, parent])
            lrot[:, j] = quat_mul(inverse, grot[:, j])
            if j == hips:
                lpos[:, j] = quat_apply(inverse, gpos[:, j] - gpos[:, parent])
    return quat_normalize(lrot), lpos
