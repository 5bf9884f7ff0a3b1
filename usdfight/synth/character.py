"""Procedural production-style characters: a skeleton in a studio naming and a skinned body.

A character is built from one body plan (joint keys, parents and rest positions of a T-pose
adult facing +Z, its left at +X) scaled to a height and given its own proportions (longer
legs, shorter spine than the sample performers), then named after a rig convention
(:data:`NAMINGS`: Mixamo, HumanIK, the Unreal mannequin, SMPL and CMU's ASF names), with the
extra joints such rigs carry (fingers, twist or roll bones, a head end, a floor root). Its
rest pose is a T or an A pose (arms 45 degrees down), and every joint has a joint orient as
Maya-style rigs do (the joint's +Y points down its bone), so its rest local rotations are not
identity.

:func:`character_mesh` gives a smooth-skinned body: a tapered tube along every bone with an
elliptic section, each vertex weighted between the bone's two joints near the joints, so
elbows and knees bend smoothly. Arrays only; :mod:`usdfight.usd.character` writes them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfight.motion.rotations import (
    IDENTITY,
    quat_apply,
    quat_between,
    quat_from_euler,
    quat_inv,
    quat_mul,
)
from usdfight.motion.skeleton import Skeleton

_PLAN = (
    # key, parent, T-pose position of a 1.75 m body (metres, Y up, facing +Z, left at +X)
    ("hips", None, (0.0, 0.95, 0.0)),
    ("spine1", "hips", (0.0, 1.05, -0.01)),
    ("spine2", "spine1", (0.0, 1.16, -0.01)),
    ("spine3", "spine2", (0.0, 1.28, -0.01)),
    ("neck", "spine3", (0.0, 1.46, 0.0)),
    ("head", "neck", (0.0, 1.56, 0.02)),
    ("headEnd", "head", (0.0, 1.75, 0.02)),
    ("leftClavicle", "spine3", (0.03, 1.40, 0.0)),
    ("leftUpperArm", "leftClavicle", (0.18, 1.40, 0.0)),
    ("leftForearm", "leftUpperArm", (0.46, 1.40, 0.0)),
    ("leftHand", "leftForearm", (0.72, 1.40, 0.0)),
    ("leftIndex1", "leftHand", (0.81, 1.40, 0.02)),
    ("leftIndex2", "leftIndex1", (0.85, 1.40, 0.02)),
    ("leftThumb1", "leftHand", (0.75, 1.39, 0.05)),
    ("leftThigh", "hips", (0.09, 0.90, 0.0)),
    ("leftShin", "leftThigh", (0.09, 0.49, 0.0)),
    ("leftFoot", "leftShin", (0.09, 0.08, -0.02)),
    ("leftToe", "leftFoot", (0.09, 0.02, 0.12)),
    ("leftToeEnd", "leftToe", (0.09, 0.02, 0.19)),
)
"""The body plan; the right side mirrors the left (x negated)."""

_EXTRA_KEYS = {"headEnd", "leftIndex1", "leftIndex2", "leftThumb1", "leftToeEnd"}
_RADII = {"hips": 0.15, "spine1": 0.14, "spine2": 0.15, "spine3": 0.15, "neck": 0.06,
          "head": 0.10, "clavicle": 0.06, "upperArm": 0.055, "forearm": 0.045, "hand": 0.04,
          "thigh": 0.085, "shin": 0.06, "foot": 0.045, "toe": 0.035}
"""Body radius at each bone (the bone from the joint to its first child), metres for 1.75 m."""

_LEAF_LENGTHS = {"head": 0.19, "hand": 0.09, "foot": 0.14, "toe": 0.07}
"""Length of the body part drawn at a joint without children, metres for 1.75 m."""

NAMINGS = ("mixamo", "humanik", "unreal", "smpl", "cmu_asf")
"""The rig naming conventions :func:`character_skeleton` can write."""

_NAMES = {
    "mixamo": {"hips": "Hips", "spine1": "Spine", "spine2": "Spine1", "spine3": "Spine2",
               "neck": "Neck", "head": "Head", "headEnd": "HeadTop_End",
               "Clavicle": "{S}Shoulder", "UpperArm": "{S}Arm", "Forearm": "{S}ForeArm",
               "Hand": "{S}Hand", "Index1": "{S}HandIndex1", "Index2": "{S}HandIndex2",
               "Thumb1": "{S}HandThumb1", "Thigh": "{S}UpLeg", "Shin": "{S}Leg",
               "Foot": "{S}Foot", "Toe": "{S}ToeBase", "ToeEnd": "{S}Toe_End"},
    "humanik": {"hips": "Hips", "spine1": "Spine", "spine2": "Spine1", "spine3": "Spine2",
                "neck": "Neck", "head": "Head", "headEnd": None,
                "Clavicle": "{S}Shoulder", "UpperArm": "{S}Arm", "Forearm": "{S}ForeArm",
                "Hand": "{S}Hand", "Index1": "{S}HandIndex1", "Index2": "{S}HandIndex2",
                "Thumb1": "{S}HandThumb1", "Thigh": "{S}UpLeg", "Shin": "{S}Leg",
                "Foot": "{S}Foot", "Toe": "{S}ToeBase", "ToeEnd": None},
    "unreal": {"hips": "pelvis", "spine1": "spine_01", "spine2": "spine_02",
               "spine3": "spine_03", "neck": "neck_01", "head": "head", "headEnd": None,
               "Clavicle": "clavicle_{s}", "UpperArm": "upperarm_{s}",
               "Forearm": "lowerarm_{s}", "Hand": "hand_{s}", "Index1": "index_01_{s}",
               "Index2": "index_02_{s}", "Thumb1": "thumb_01_{s}", "Thigh": "thigh_{s}",
               "Shin": "calf_{s}", "Foot": "foot_{s}", "Toe": "ball_{s}", "ToeEnd": None},
    "smpl": {"hips": "m_avg_Pelvis", "spine1": "m_avg_Spine1", "spine2": "m_avg_Spine2",
             "spine3": "m_avg_Spine3", "neck": "m_avg_Neck", "head": "m_avg_Head",
             "headEnd": None, "Clavicle": "m_avg_{S1}_Collar",
             "UpperArm": "m_avg_{S1}_Shoulder", "Forearm": "m_avg_{S1}_Elbow",
             "Hand": "m_avg_{S1}_Wrist", "Index1": "m_avg_{S1}_Hand", "Index2": None,
             "Thumb1": None, "Thigh": "m_avg_{S1}_Hip", "Shin": "m_avg_{S1}_Knee",
             "Foot": "m_avg_{S1}_Ankle", "Toe": "m_avg_{S1}_Foot", "ToeEnd": None},
    "cmu_asf": {"hips": "root", "spine1": "lowerback", "spine2": "upperback",
                "spine3": "thorax", "neck": "lowerneck", "head": "head", "headEnd": None,
                "Clavicle": "{s}clavicle", "UpperArm": "{s}humerus", "Forearm": "{s}radius",
                "Hand": "{s}wrist", "Index1": "{s}hand", "Index2": "{s}fingers",
                "Thumb1": "{s}thumb", "Thigh": "{s}femur", "Shin": "{s}tibia",
                "Foot": "{s}foot", "Toe": "{s}toes", "ToeEnd": None},
}
"""Joint name of each plan key per naming; limb keys use ``{S}`` (Left/Right), ``{S1}``
(L/R) or ``{s}`` (l/r); ``None`` leaves the joint out."""


@dataclass(frozen=True, eq=False)
class CharacterRig:
    """A procedural character's skeleton and rest pose."""

    skeleton: Skeleton
    """Joint names (in the rig's naming), parents and rest local offsets, metres, Y up."""
    rest_lrot: np.ndarray
    """``(J, 4)`` rest local rotations (joint orients and the T or A pose), x y z w."""
    keys: tuple[str, ...]
    """The body-plan key of each joint (``leftForearm``), or the extra joint's own name."""


def character_skeleton(naming: str = "mixamo", height_m: float = 1.9, pose: str = "T",
                       leg_ratio: float = 1.06, colon: bool = False) -> CharacterRig:
    """A character of ``height_m`` metres in ``naming`` (:data:`NAMINGS`), rest ``pose`` ``"T"``
    or ``"A"``; ``leg_ratio`` lengthens the legs relative to the trunk (the head top stays at
    ``height_m``). ``colon`` spells Mixamo names ``mixamorig:Hips`` (not a valid USD name,
    for the core only) instead of ``mixamorig_Hips``.

    >>> rig = character_skeleton("unreal", 1.6)
    >>> rig.skeleton.names[:3], rig.skeleton.joint_count
    (('root', 'pelvis', 'spine_01'), 31)
    """
    if naming not in _NAMES:
        raise ValueError(f"naming {naming!r}: use one of {', '.join(NAMINGS)}")
    if pose not in ("T", "A"):
        raise ValueError(f"pose {pose!r}: use 'T' or 'A'")
    keys, parents, points = _plan_points(leg_ratio)
    points = points * (height_m / points[keys.index("headEnd"), 1])
    if pose == "A":
        points = _lower_arms(keys, parents, points, np.radians(45.0))
    table = _NAMES[naming]
    names, kept = [], []
    for j, key in enumerate(keys):
        name = _name(table, key)
        if name is not None:
            names.append(name)
            kept.append(j)
    if naming == "mixamo":
        names = [("mixamorig:" if colon else "mixamorig_") + n for n in names]
    kept_index = {j: i for i, j in enumerate(kept)}
    new_parents = []
    for j in kept:
        parent = parents[j]
        while parent >= 0 and parent not in kept_index:
            parent = parents[parent]
        new_parents.append(kept_index[parent] if parent >= 0 else -1)
    new_keys = [keys[j] for j in kept]
    kept_points = points[kept]
    extra_names, extra_parents, extra_points = _extras(naming, names, new_keys, kept_points)
    names += extra_names
    new_parents += extra_parents
    new_keys += extra_names
    kept_points = np.concatenate([kept_points, np.array(extra_points).reshape(-1, 3)])
    if -1 in extra_parents:
        # A floor root (Unreal's root, HumanIK's Reference) goes first and holds the body.
        floor = len(names) - len(extra_names) + extra_parents.index(-1)
        order = [floor] + [j for j in range(len(names)) if j != floor]
        remap = {old: new for new, old in enumerate(order)}
        new_parents = [remap[new_parents[j]] if new_parents[j] >= 0 else -1 for j in order]
        new_parents[1] = 0
        names = [names[j] for j in order]
        new_keys = [new_keys[j] for j in order]
        kept_points = kept_points[order]
    rest_lrot, offsets = _oriented(np.array(new_parents), kept_points)
    return CharacterRig(Skeleton(tuple(names), np.array(new_parents), offsets), rest_lrot,
                        tuple(new_keys))


def role_names(naming: str) -> dict[str, str]:
    """Expected joint name of every core role (:data:`usdfight.motion.retarget.CORE_ROLES`) in
    ``naming``, for checking a match."""
    table = _NAMES[naming]
    roles = {"hips": "hips", "spine": "spine1", "chest": "spine3", "neck": "neck",
             "head": "head"}
    for side in ("left", "right"):
        for role, key in (("Clavicle", "Clavicle"), ("UpperArm", "UpperArm"),
                          ("Forearm", "Forearm"), ("Hand", "Hand"), ("Thigh", "Thigh"),
                          ("Shin", "Shin"), ("Foot", "Foot"), ("Toe", "Toe")):
            roles[f"{side}{role}"] = f"{side}{key}"
    out = {}
    for role, key in roles.items():
        name = _name(table, key)
        out[role] = ("mixamorig_" + name) if naming == "mixamo" else name
    return out


@dataclass(frozen=True, eq=False)
class CharacterMesh:
    """A skinned body mesh in the rest pose (its bind pose)."""

    points: np.ndarray
    """``(V, 3)`` rest-pose vertex positions, metres, Y up."""
    face_vertex_counts: np.ndarray
    """``(P,)`` int vertices per face."""
    face_vertex_indices: np.ndarray
    """``(sum counts,)`` int vertex indices, counter-clockwise seen from outside."""
    joint_indices: np.ndarray
    """``(V, 2)`` int joints influencing each vertex."""
    joint_weights: np.ndarray
    """``(V, 2)`` weights of those joints, summing to 1."""


def character_mesh(rig: CharacterRig, segments: int = 10, rings: int = 7) -> CharacterMesh:
    """A smooth-skinned body for ``rig``: one tapered elliptic tube per body bone.

    >>> mesh = character_mesh(character_skeleton("mixamo", 1.9))
    >>> bool(np.allclose(mesh.joint_weights.sum(axis=1), 1.0)), mesh.points.shape[1]
    (True, 3)
    """
    skeleton = rig.skeleton
    from usdfight.motion.skeleton import fk

    _, gpos = fk(rig.rest_lrot, skeleton.offsets, skeleton.parents)
    scale = (gpos[:, 1].max() - gpos[:, 1].min()) / 1.75
    points, counts, indices, joints, weights = [], [], [], [], []
    for j, key in enumerate(rig.keys):
        part = key.replace("left", "").replace("right", "")
        part = part[0].lower() + part[1:] if part else part
        if part not in _RADII:
            continue
        children = [c for c in skeleton.children(j) if rig.keys[c] not in ("leftThumb1",
                                                                            "rightThumb1")]
        start = gpos[j]
        if children:
            child = children[0]
            end = gpos[child]
        elif part in _LEAF_LENGTHS and skeleton.parents[j] >= 0:
            # A rig without an end joint (the mannequin's head): the body part still gets
            # its shape, upward for the head, along the parent's bone otherwise.
            child = j
            along = start - gpos[skeleton.parents[j]]
            direction = np.array([0.0, 1.0, 0.0]) if part == "head" else \
                along / max(float(np.linalg.norm(along)), 1e-9)
            end = start + direction * _LEAF_LENGTHS[part] * scale
        else:
            continue
        radius = _RADII[part] * scale
        flat = 0.75 if part in ("hips", "spine1", "spine2", "spine3") else 1.0
        base = sum(len(p) for p in points)
        tube_points, tube_t = _tube(start, end, radius, flat, segments, rings)
        points.append(tube_points)
        blend = np.clip((tube_t - 0.6) / 0.4, 0.0, 1.0)
        child_weight = 0.5 * blend * blend * (3.0 - 2.0 * blend)
        joints.append(np.stack([np.full(len(tube_t), j), np.full(len(tube_t), child)], axis=1))
        weights.append(np.stack([1.0 - child_weight, child_weight], axis=1))
        face_counts, face_indices = _tube_faces(segments, rings)
        counts.append(face_counts)
        indices.append(face_indices + base)
    return CharacterMesh(np.concatenate(points), np.concatenate(counts),
                         np.concatenate(indices), np.concatenate(joints).astype(np.int64),
                         np.concatenate(weights))


# --- helpers ---------------------------------------------------------------------------


def _name(table: dict, key: str) -> str | None:
    for side, upper, short in (("left", "Left", "L"), ("right", "Right", "R")):
        if key.startswith(side) and key != side:
            pattern = table.get(key[len(side):])
            if pattern is None:
                return None
            return pattern.format(S=upper, S1=short, s=short.lower())
    return table.get(key)


def _plan_points(leg_ratio: float) -> tuple[list[str], list[int], np.ndarray]:
    """Keys, parents and positions of the mirrored plan, the legs stretched by
    ``leg_ratio`` and the trunk lifted by as much."""
    keys, parents, points = [], [], []
    for key, parent, position in _PLAN:
        sides = (("left", 1.0), ("right", -1.0)) if key.startswith("left") else (("", 1.0),)
        for side, sign in sides:
            name = side + key[4:] if side else key
            parent_name = parent
            if parent and parent.startswith("left") and side:
                parent_name = side + parent[4:]
            keys.append(name)
            parents.append(keys.index(parent_name) if parent_name else -1)
            points.append((position[0] * sign, position[1], position[2]))
    points = np.array(points, dtype=float)
    hip_height = points[keys.index("leftThigh"), 1]
    legs = np.array(["Thigh" in k or "Shin" in k or "Foot" in k or "Toe" in k for k in keys])
    points[legs, 1] = points[legs, 1] * leg_ratio
    points[~legs, 1] += hip_height * (leg_ratio - 1.0)
    return keys, parents, points


def _lower_arms(keys, parents, points, angle: float) -> np.ndarray:
    """Turn each arm (upper arm and below) down by ``angle`` about its shoulder."""
    points = points.copy()
    for side, sign in (("left", -1.0), ("right", 1.0)):
        shoulder = keys.index(f"{side}UpperArm")
        turn = quat_from_euler(np.array([0.0, 0.0, np.degrees(angle) * sign]), "XYZ")
        below = [j for j in range(len(keys)) if _below(parents, shoulder, j)]
        points[below] = points[shoulder] + quat_apply(turn, points[below] - points[shoulder])
    return points


def _below(parents, ancestor: int, joint: int) -> bool:
    while joint >= 0:
        joint = parents[joint]
        if joint == ancestor:
            return True
    return False


def _extras(naming: str, names: list[str], keys: list[str], points: np.ndarray):
    """Extra joints of a rig convention: twist or roll bones and a floor root."""
    extra_names, extra_parents, extra_points = [], [], []
    if naming == "unreal":
        for side, short in (("left", "l"), ("right", "r")):
            upper = keys.index(f"{side}UpperArm")
            fore = keys.index(f"{side}Forearm")
            extra_names.append(f"upperarm_twist_01_{short}")
            extra_parents.append(upper)
            extra_points.append(points[upper] + 0.5 * (points[fore] - points[upper]))
        extra_names.append("root")
        extra_parents.append(-1)
        extra_points.append(np.zeros(3))
    if naming == "humanik":
        extra_names.append("Reference")
        extra_parents.append(-1)
        extra_points.append(np.zeros(3))
    return extra_names, extra_parents, extra_points


def _oriented(parents: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rest local rotations and offsets giving world ``points`` with each joint's +Y down its
    first child's bone (leaves take their parent's orientation)."""
    count = len(parents)
    grot = np.tile(IDENTITY, (count, 1))
    for j in range(count):
        children = [c for c in range(count) if parents[c] == j]
        bone = points[children[0]] - points[j] if children else None
        if bone is not None and np.linalg.norm(bone) > 1e-6:
            grot[j] = quat_between(np.array([0.0, 1.0, 0.0]), bone)
        elif parents[j] >= 0:
            grot[j] = grot[parents[j]]
    lrot = np.empty((count, 4))
    offsets = np.empty((count, 3))
    for j, parent in enumerate(parents):
        if parent < 0:
            lrot[j] = grot[j]
            offsets[j] = points[j]
        else:
            inverse = quat_inv(grot[parent])
            lrot[j] = quat_mul(inverse, grot[j])
            offsets[j] = quat_apply(inverse, points[j] - points[parent])
    return lrot, offsets


def _tube(start: np.ndarray, end: np.ndarray, radius: float, flat: float, segments: int,
          rings: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of a closed tube from ``start`` to ``end`` (poles at each end) and each
    vertex's position along it in [0, 1]."""
    axis = end - start
    length = max(float(np.linalg.norm(axis)), 1e-6)
    direction = axis / length
    helper = np.array([0.0, 0.0, 1.0]) if abs(direction[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(direction, helper)
    u /= np.linalg.norm(u)
    v = np.cross(direction, u)
    angles = 2.0 * np.pi * np.arange(segments) / segments
    t_rings = np.linspace(0.0, 1.0, rings + 2)[1:-1]
    profile = radius * (0.75 + 0.35 * np.sin(np.pi * t_rings))
    out = [start - direction * radius * 0.4]
    ts = [0.0]
    for t, r in zip(t_rings, profile):
        centre = start + axis * t
        ring = centre + r * (np.cos(angles)[:, None] * u + flat * np.sin(angles)[:, None] * v)
        out.extend(ring)
        ts.extend([t] * segments)
    out.append(end + direction * radius * 0.3)
    ts.append(1.0)
    return np.array(out), np.array(ts)


def _tube_faces(segments: int, rings: int) -> tuple[np.ndarray, np.ndarray]:
    counts, indices = [], []
    last = 1 + rings * segments
    for k in range(segments):
        counts.append(3)
        indices += [0, 1 + (k + 1) % segments, 1 + k]
    for ring in range(rings - 1):
        first = 1 + ring * segments
        for k in range(segments):
            a, b = first + k, first + (k + 1) % segments
            counts.append(4)
            indices += [a, b, b + segments, a + segments]
    first = 1 + (rings - 1) * segments
    for k in range(segments):
        counts.append(3)
        indices += [last, first + k, first + (k + 1) % segments]
    return np.array(counts, dtype=np.int64), np.array(indices, dtype=np.int64)
