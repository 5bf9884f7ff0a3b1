"""Which joint of a production character each capture joint drives.

Each skeleton's core joints (:data:`CORE_ROLES`: hips, spine, chest, neck, head and per
side clavicle, upper arm, forearm, hand, thigh, shin, foot, toe) are found from a few name words and the hierarchy, not from one naming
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

A :class:`JointMatch` holds the result and its report (the map, the capture joints driving
nothing, the character joints held at rest); :mod:`usdfight.motion.retarget` moves the
character with it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from usdfight.errors import BadInput
from usdfight.motion.skeleton import Skeleton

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
    """Twist, roll, end, helper and control joints, by the words of their names."""
    return any(word in _SKIP_WORDS or word.startswith(("twist", "roll"))
               for word in _words(name))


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
        return [self.target_names[j] for j in ancestors(self._target_parents, hips)[1:]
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
                 and not side_of(n) and is_ancestor(parents, roles["chest"], j)]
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


def ancestors(parents: np.ndarray, joint: int) -> list[int]:
    """``joint`` and its ancestors, itself first (``parents`` ``(J,)``)."""
    out = []
    while joint >= 0:
        out.append(int(joint))
        joint = int(parents[joint])
    return out


def _common_ancestor(parents: np.ndarray, a: int, b: int) -> int:
    above_a = ancestors(parents, a)
    for joint in ancestors(parents, b):
        if joint in above_a:
            return joint
    return -1


def is_ancestor(parents: np.ndarray, ancestor: int, joint: int) -> bool:
    """Whether ``ancestor`` is a strict ancestor of ``joint``."""
    return ancestor in ancestors(parents, joint)[1:]


def _path_down(parents: np.ndarray, top: int, bottom: int) -> list[int]:
    """Joints from below ``top`` down to ``bottom`` inclusive (empty when not below)."""
    chain = ancestors(parents, bottom)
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
        if parent >= 0 and not is_ancestor(source_parents, int(source_of[parent]), s):
            source_of[t] = -1
