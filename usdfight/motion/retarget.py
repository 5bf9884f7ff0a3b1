"""Retargeting captured motion onto a production character's skeleton.

Three steps, all plain numpy over the core's arrays (metres, Y up):

1. **Joint matching** (:func:`usdfight.motion.joint_match.match_joints`): the core joints
   of both skeletons found from names and the hierarchy, any naming convention.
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
from dataclasses import replace

import numpy as np

from usdfight.motion.joint_match import (
    SIDES,
    JointMatch,
    ancestors,
    is_ancestor,
    joint_map_from_roles,
)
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

FLOOR_M = 0.0
"""Height of the floor in the core's space, metres."""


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
    target_leg = leg_length(target, match.target_roles)
    return target_leg / source_leg if source_leg > 0.0 and target_leg > 0.0 else 1.0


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
    floor_roots = set(ancestors(target.parents, hips)[1:]) if hips >= 0 else set()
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
    leg = [j for j in range(target.joint_count) if is_ancestor(target.parents, thigh, j)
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
