"""Capsule bodies sized from a skeleton, and capsule-capsule distances (their mesh is
:mod:`usdfight.physics.capsules`).

Paper section 6 models the bodies "by spheres and cylinders to reduce the computational cost
of collision detections". Here every body segment is a capsule (a sphere swept along a line
segment; a sphere when both ends coincide) whose axis lies on the line through two joints:

``end_a = (1 - t_a) * gpos[joint_a] + t_a * gpos[joint_b]`` and likewise ``end_b`` with
``t_b``, so the axis ends are linear in the joint positions. That lets the head capsule
run from the head joint on past it (CMU heads have no head-top joint) and the hand capsule
cover the fist beyond the wrist, while the simulator can still push the joints themselves.

Default radii per body part (metres), ``scale`` being the skeleton's hip-to-foot plus
hip-to-head chain length (about 1.4 m for an adult), never below the floors:

==========  =======================================  ========
part        radius                                   floor
==========  =======================================  ========
torso       0.090 * scale (hips to chest bones)      0.12
pelvis      0.085 * scale (left hip to right hip)    0.12
neck        0.045 * scale                            0.04
head        0.070 * scale, runs 0.09 m past the      0.09
            head joint along the neck
shoulder    0.30 * bone length (chest to upper arm)  0.04
upperArm    0.17 * bone length                       0.04
forearm     0.16 * bone length                       0.04
hand        0.032 * scale, a capsule from the wrist  0.04
            0.07 m on along the forearm (the fist)
thigh       0.17 * bone length                       0.04
shin        0.13 * bone length                       0.04
foot        0.35 * bone length, 0.04 m past the toe  0.04
other       any remaining bone, 0.04                 0.04
==========  =======================================  ========

``overrides`` (a fighter's per-part radii, e.g. read from USD) replace the computed radius
of a part but are still held to the floors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfight.errors import BadInput
from usdfight.motion.skeleton import Skeleton, rest_positions
from usdfight.records import JointMap

PARTS = ("torso", "pelvis", "neck", "head", "shoulder", "upperArm", "forearm", "hand",
         "thigh", "shin", "foot", "other")
"""Body part names a :class:`BodyModel` uses, the keys ``overrides`` accepts."""

TORSO_PARTS = ("torso", "pelvis")
MIN_TORSO_RADIUS = 0.12
"""Thinnest torso (and pelvis) capsule, metres."""
MIN_HEAD_RADIUS = 0.09
"""Thinnest head capsule, metres."""
MIN_LIMB_RADIUS = 0.04
"""Thinnest capsule of any other part, metres."""

HEAD_EXTENSION_M = 0.09
"""How far the head capsule runs past the head joint, metres."""
FIST_EXTENSION_M = 0.07
"""How far the hand capsule runs past the wrist joint, metres."""
TOE_EXTENSION_M = 0.04
"""How far the foot capsule runs past the toe joint, metres."""

# (ratio, measure): measure "scale" is the body scale, "bone" the segment's bone length.
_RADIUS_RULES = {
    "torso": (0.090, "scale"),
    "pelvis": (0.085, "scale"),
    "neck": (0.045, "scale"),
    "head": (0.070, "scale"),
    "shoulder": (0.30, "bone"),
    "upperArm": (0.17, "bone"),
    "forearm": (0.16, "bone"),
    "hand": (0.032, "scale"),
    "thigh": (0.17, "bone"),
    "shin": (0.13, "bone"),
    "foot": (0.35, "bone"),
    "other": (0.0, "bone"),
}
_MIN_BONE_M = 1e-4


def min_radius(part: str) -> float:
    """The thinnest radius allowed for ``part``, metres."""
    if part in TORSO_PARTS:
        return MIN_TORSO_RADIUS
    if part == "head":
        return MIN_HEAD_RADIUS
    return MIN_LIMB_RADIUS


@dataclass(frozen=True, eq=False)
class BodyModel:
    """A fighter's collision body: S capsules whose axes lie on lines through joint pairs."""

    joint_a: np.ndarray
    """``(S,)`` int first joint of each segment's line."""
    joint_b: np.ndarray
    """``(S,)`` int second joint (equal to ``joint_a`` for a sphere at that joint)."""
    t_a: np.ndarray
    """``(S,)`` position of the axis start along ``joint_a -> joint_b`` (0 at a, 1 at b)."""
    t_b: np.ndarray
    """``(S,)`` position of the axis end along ``joint_a -> joint_b``."""
    radius: np.ndarray
    """``(S,)`` capsule radius, metres."""
    part: tuple[str, ...]
    """Body part of each segment, one of :data:`PARTS`."""
    bind_joint: np.ndarray
    """``(S,)`` int joint whose transform carries the segment rigidly (proxy mesh skinning)."""

    @property
    def segment_count(self) -> int:
        """Number of segments S."""
        return int(self.radius.shape[0])


def body_scale(skeleton: Skeleton, joints: JointMap) -> float:
    """Hip-to-foot plus hip-to-head chain length of the skeleton, metres."""
    lengths = skeleton.bone_lengths()
    leg = sum(lengths[j] for j in _path_up(skeleton, joints.left_foot, joints.hips)[:-1])
    spine = sum(lengths[j] for j in _path_up(skeleton, joints.head, joints.hips)[:-1])
    return float(leg + spine)


def _path_up(skeleton: Skeleton, joint: int, ancestor: int) -> list[int]:
    """Joints from ``joint`` up to ``ancestor`` inclusive; raises when it is not an ancestor."""
    path = [joint]
    while path[-1] != ancestor:
        parent = int(skeleton.parents[path[-1]])
        if parent < 0:
            raise BadInput(f"joint {skeleton.names[ancestor]!r} is not an ancestor of "
                           f"{skeleton.names[joint]!r}; fix the joint map of this skeleton")
        path.append(parent)
    return path


def _common_ancestor(skeleton: Skeleton, a: int, b: int) -> int:
    """Lowest common ancestor of joints ``a`` and ``b``."""
    ancestors = set(_path_up(skeleton, a, _root_of(skeleton, a)))
    joint = b
    while joint not in ancestors:
        joint = int(skeleton.parents[joint])
    return joint


def _root_of(skeleton: Skeleton, joint: int) -> int:
    while skeleton.parents[joint] >= 0:
        joint = int(skeleton.parents[joint])
    return joint


def body_capsules(skeleton: Skeleton, joints: JointMap,
                  overrides: dict[str, float] | None = None) -> BodyModel:
    """Capsule body of ``skeleton``: per-part radii (module table) in metres, ``overrides`` by part.

    Raises :class:`usdfight.errors.BadInput` for an override naming an unknown part or a
    non-positive radius.
    """
    overrides = dict(overrides or {})
    for part, value in overrides.items():
        if part not in PARTS:
            raise BadInput(f"unknown body part {part!r} in radius overrides; use one of "
                           f"{', '.join(PARTS)}")
        if not float(value) > 0.0:
            raise BadInput(f"radius override for {part!r} is {value}; give a positive radius "
                           "in metres")
    lengths = skeleton.bone_lengths()
    parents = skeleton.parents
    scale = body_scale(skeleton, joints)
    rows: list[tuple[int, int, float, float, str]] = []
    claimed: set[int] = set()  # child joints whose bone a part already covers

    def nonzero_bones(path_down: list[int]) -> list[int]:
        return [j for j in path_down if parents[j] >= 0 and lengths[j] > _MIN_BONE_M]

    chest = _common_ancestor(skeleton, joints.left_hand, joints.right_hand)
    spine_down = _path_up(skeleton, chest, joints.hips)[::-1][1:]
    for j in nonzero_bones(spine_down):
        rows.append((int(parents[j]), j, 0.0, 1.0, "torso"))
    claimed.update(spine_down)

    neck_down = _path_up(skeleton, joints.head, chest)[::-1][1:]
    neck_bones = nonzero_bones(neck_down)
    for j in neck_bones:
        rows.append((int(parents[j]), j, 0.0, 1.0, "neck"))
    claimed.update(neck_down)
    if neck_bones:
        last = neck_bones[-1]
        rows.append((int(parents[last]), last, 1.0, 1.0 + HEAD_EXTENSION_M / lengths[last], "head"))
    else:
        rows.append((joints.head, joints.head, 0.0, 0.0, "head"))

    for hand in (joints.left_hand, joints.right_hand):
        arm_down = _path_up(skeleton, hand, chest)[::-1][1:]
        bones = nonzero_bones(arm_down)
        names = ["shoulder"] * max(len(bones) - 2, 0) + ["upperArm", "forearm"][-len(bones):]
        for j, part in zip(bones, names):
            rows.append((int(parents[j]), j, 0.0, 1.0, part))
        claimed.update(arm_down)
        if bones:
            rows.append((int(parents[hand]), hand, 1.0, 1.0 + FIST_EXTENSION_M / lengths[hand],
                         "hand"))
        else:
            rows.append((hand, hand, 0.0, 0.0, "hand"))

    rows.append((joints.left_hip, joints.right_hip, 0.0, 1.0, "pelvis"))
    for foot, toe in ((joints.left_foot, joints.left_toe), (joints.right_foot, joints.right_toe)):
        leg_down = _path_up(skeleton, foot, joints.hips)[::-1][1:]
        bones = nonzero_bones(leg_down)
        names = ["thigh", "shin"][-len(bones):] if bones else []
        # Bones above the thigh (hips to hip joint) lie inside the pelvis capsule.
        for j, part in zip(bones[-2:], names):
            rows.append((int(parents[j]), j, 0.0, 1.0, part))
        claimed.update(leg_down)
        toe_bones = nonzero_bones(_path_up(skeleton, toe, foot)[::-1][1:])
        for j in toe_bones:
            extension = TOE_EXTENSION_M / lengths[j] if j == toe else 0.0
            rows.append((int(parents[j]), j, 0.0, 1.0 + extension, "foot"))
        claimed.update(_path_up(skeleton, toe, foot))

    for j in range(skeleton.joint_count):
        if j not in claimed and parents[j] >= 0 and lengths[j] > _MIN_BONE_M:
            rows.append((int(parents[j]), j, 0.0, 1.0, "other"))

    joint_a = np.array([r[0] for r in rows], dtype=np.int64)
    joint_b = np.array([r[1] for r in rows], dtype=np.int64)
    t_a = np.array([r[2] for r in rows], dtype=float)
    t_b = np.array([r[3] for r in rows], dtype=float)
    part = tuple(r[4] for r in rows)
    radius = np.empty(len(rows))
    for s, (a, b, _, _, name) in enumerate(rows):
        ratio, measure = _RADIUS_RULES[name]
        size = scale if measure == "scale" else float(np.linalg.norm(
            rest_offset_between(skeleton, a, b)))
        value = float(overrides.get(name, ratio * size))
        radius[s] = max(value, min_radius(name))
    bind = np.array([_bind_joint(skeleton, int(a), int(b)) for a, b in zip(joint_a, joint_b)],
                    dtype=np.int64)
    return BodyModel(joint_a, joint_b, t_a, t_b, radius, part, bind)


def rest_offset_between(skeleton: Skeleton, a: int, b: int) -> np.ndarray:
    """``(3,)`` rest-pose vector from joint ``a`` to joint ``b``, metres."""
    rest = rest_positions(skeleton)
    return rest[b] - rest[a]


def _bind_joint(skeleton: Skeleton, a: int, b: int) -> int:
    """The joint whose world transform moves the segment a-b rigidly."""
    if a == b or skeleton.parents[b] == a:
        return a
    if skeleton.parents[a] == b:
        return b
    return _common_ancestor(skeleton, a, b)


def segment_ends(body: BodyModel, gpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Capsule axis ends ``(..., S, 3)`` twice from world joint positions ``(..., J, 3)``, metres."""
    pa = gpos[..., body.joint_a, :]
    pb = gpos[..., body.joint_b, :]
    along = pb - pa
    return pa + body.t_a[:, None] * along, pa + body.t_b[:, None] * along


def segment_closest_params(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray,
                           q1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parameters ``s, t`` in [0, 1] of the closest points of segments ``p0-p1`` and ``q0-q1``.

    All inputs ``(..., 3)`` broadcast; returns two ``(...)`` arrays such that
    ``p0 + s (p1 - p0)`` and ``q0 + t (q1 - q0)`` are closest (Ericson, Real-Time Collision
    Detection, 5.1.9). Degenerate segments (points) are handled.
    """
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = np.sum(d1 * d1, axis=-1)
    e = np.sum(d2 * d2, axis=-1)
    f = np.sum(d2 * r, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    eps = 1e-12
    a_ok = a > eps
    e_ok = e > eps
    safe_a = np.where(a_ok, a, 1.0)
    safe_e = np.where(e_ok, e, 1.0)
    denom = a * e - b * b
    parallel = denom <= eps * np.maximum(a * e, eps)
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0.0, 1.0))
    t = (b * s + f) / safe_e
    s = np.where(t < 0.0, np.clip(-c / safe_a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / safe_a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    # Degenerate cases: p a point, q a point, or both.
    s = np.where(a_ok, s, 0.0)
    t = np.where(a_ok, t, np.clip(f / safe_e, 0.0, 1.0))
    s = np.where(a_ok & ~e_ok, np.clip(-c / safe_a, 0.0, 1.0), s)
    t = np.where(e_ok, t, 0.0)
    return s, t


def point_capsule_gaps(start: np.ndarray, end: np.ndarray, radius: np.ndarray,
                       point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far ``point`` ``(3,)`` is from the surface of each of S capsules, metres (negative
    inside), and where along each axis ``(S,)`` (0 at ``start``, 1 at ``end``) its closest
    point lies; ``start``/``end`` are ``(S, 3)`` axis ends, ``radius`` ``(S,)`` metres."""
    s, _ = segment_closest_params(start, end, point, point)
    closest = start + s[:, None] * (end - start)
    return np.linalg.norm(closest - point, axis=-1) - radius, s


def capsule_penetration(body_a: BodyModel, gpos_a: np.ndarray, body_b: BodyModel,
                        gpos_b: np.ndarray) -> np.ndarray:
    """Penetration depth ``(..., Sa, Sb)`` of every capsule pair of two bodies, metres.

    ``gpos_a`` ``(..., Ja, 3)`` and ``gpos_b`` ``(..., Jb, 3)`` are world joint positions;
    depth is radius sum minus axis distance (negative when apart).
    """
    a0, a1 = segment_ends(body_a, gpos_a)
    b0, b1 = segment_ends(body_b, gpos_b)
    a0, a1 = a0[..., :, None, :], a1[..., :, None, :]
    b0, b1 = b0[..., None, :, :], b1[..., None, :, :]
    s, t = segment_closest_params(a0, a1, b0, b1)
    pa = a0 + s[..., None] * (a1 - a0)
    pb = b0 + t[..., None] * (b1 - b0)
    distance = np.linalg.norm(pa - pb, axis=-1)
    return body_a.radius[:, None] + body_b.radius[None, :] - distance


def max_penetration(bodies: list[BodyModel], gposes: list[np.ndarray]) -> np.ndarray:
    """``(F,)`` deepest capsule penetration between any two different fighters per frame, metres.

    ``gposes`` are ``(F, J, 3)`` world joint positions, one per body; 0 where nothing touches.
    """
    frames = gposes[0].shape[0]
    deepest = np.zeros(frames)
    for i in range(len(bodies)):
        for k in range(i + 1, len(bodies)):
            depth = capsule_penetration(bodies[i], gposes[i], bodies[k], gposes[k])
            deepest = np.maximum(deepest, depth.reshape(frames, -1).max(axis=1))
    return deepest


def fighter_bodies(motions: list, fighters: list) -> list[BodyModel]:
    """Capsule bodies of ``motions`` (FighterMotion), each with its fighter's radius overrides.

    ``fighters`` are :class:`usdfight.records.Fighter` records; the one whose ``path`` is a
    motion's ``fighter`` gives its ``body_radii`` (part, metres); motions without one get
    the computed radii.
    """
    overrides = {f.path: dict(f.body_radii) for f in fighters}
    return [body_capsules(m.skeleton, m.joints, overrides.get(m.fighter)) for m in motions]


_TORSO_WORDS = ("hip", "spine", "chest", "torso", "pelvis", "neck", "abdomen", "back")
_HEAD_RADIUS_M = 0.11
_TORSO_RADIUS_M = 0.11


def bone_capsules(skeleton: Skeleton, head: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """One capsule per bone: ``(C, 2)`` joint pairs and ``(C,)`` radii in metres.

    Bones shorter than 2 cm are skipped. Torso bones (names with hip, spine, chest, neck)
    are 11 cm thick; limbs get 12 % of their length, between 3.5 and 8 cm; ``head`` (a joint
    index, ``-1`` for none) gets an 11 cm sphere.
    """
    lengths = skeleton.bone_lengths()
    pairs, radii = [], []
    for joint, parent in enumerate(skeleton.parents):
        if parent < 0 or lengths[joint] < 0.02:
            continue
        name = skeleton.names[joint].lower()
        parent_name = skeleton.names[parent].lower()
        torso = any(word in name or word in parent_name for word in _TORSO_WORDS) and not any(
            limb in name for limb in ("leg", "arm", "shoulder", "clavicle", "thigh"))
        radius = _TORSO_RADIUS_M if torso else float(np.clip(0.12 * lengths[joint], 0.035, 0.08))
        pairs.append((int(parent), joint))
        radii.append(radius)
    if head >= 0:
        pairs.append((head, head))
        radii.append(_HEAD_RADIUS_M)
    return np.array(pairs, dtype=np.int64).reshape(-1, 2), np.array(radii, dtype=float)


def fighter_capsules(skeleton: Skeleton,
                     joints: JointMap | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The capsule body of a fighter: ``(C, 2)`` joint pairs, ``(C, 2)`` axis ends along each
    pair (0 at the first joint, 1 at the second) and ``(C,)`` radii in metres.

    With a joint map this is the physics body model (:func:`body_capsules`), so the preview
    draws the bodies physics collides; without one, :func:`bone_capsules`.
    """
    if joints is not None:
        model = body_capsules(skeleton, joints)
        pairs = np.stack([model.joint_a, model.joint_b], axis=-1).astype(np.int64)
        along = np.stack([model.t_a, model.t_b], axis=-1).astype(float)
        return pairs, along, np.asarray(model.radius, dtype=float)
    pairs, radii = bone_capsules(skeleton)
    return pairs, np.tile([0.0, 1.0], (pairs.shape[0], 1)), radii
