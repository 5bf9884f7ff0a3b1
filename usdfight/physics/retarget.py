"""Simulated joint positions back to joint rotations, keeping each bone's planned twist.

Joints are visited parents first. A joint with one bone below it turns by the shortest arc
from that bone's planned world direction to the direction from its written position to the
simulated child (a swing: the twist about the bone stays the plan's). A joint with several
bones below it (the hips) turns by the rotation that best maps its planned bones onto the
simulated ones (Kabsch). A joint with none keeps its planned local rotation. Aiming from
the written parent rather than the simulated one keeps errors from adding up down a chain;
bone lengths are the skeleton's exactly, since only rotations and the root translation
change. Given a speed limit (the source capture's 99.9th percentile joint speed), each
joint's local rotation is then held to the larger of it and the plan's own speed away from
hits, lagging its particles by at most ``LAG_TOLERANCE_M``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from usdfight.motion.rotations import quat_apply, quat_between, quat_inv, quat_mul, quat_normalize
from usdfight.physics.kernels import limit_rotation_steps
from usdfight.records import FighterMotion

_ALIAS_BONE_M = 1e-4


def _kabsch(planned: np.ndarray, simulated: np.ndarray) -> np.ndarray:
    """``(F, 4)`` rotations best turning vectors ``planned`` onto ``simulated`` ``(F, K, 3)``."""
    cross = np.einsum("fki,fkj->fij", planned, simulated)
    u, _, vt = np.linalg.svd(cross)
    det = np.sign(np.linalg.det(np.einsum("fij,fjk->fik", u, vt)))
    fix = np.ones((cross.shape[0], 3))
    fix[:, 2] = det
    rotation = np.einsum("fji,fj,fkj->fik", vt, fix, u)
    return Rotation.from_matrix(rotation).as_quat()


_COLLINEAR_COS = 0.985
"""Bones below one joint closer in direction than this (about 10 degrees) aim as one."""


def _aiming_bones(parents: np.ndarray, offsets: np.ndarray,
                  lengths: np.ndarray) -> dict[int, list[int]]:
    """Per joint, the bones below it that aim it: the longest, and any other whose direction
    differs from every one kept by more than about 10 degrees.

    A production rig's twist joints sit along the bone they twist (an upper arm's twist joint
    a few centimetres down toward the elbow): fitting a rotation to nearly collinear bones
    leaves the turn about them undetermined, and it spins from frame to frame; the longest
    bone's swing is what those bones say.
    """
    below: dict[int, list[int]] = {j: [] for j in range(len(parents))}
    for j, parent in enumerate(parents):
        if parent >= 0 and lengths[j] >= _ALIAS_BONE_M:
            below[int(parent)].append(j)
    for j, bones in below.items():
        if len(bones) < 2:
            continue
        kept: list[int] = []
        for c in sorted(bones, key=lambda c: (-float(lengths[c]), c)):
            direction = offsets[c] / lengths[c]
            if all(abs(float(direction @ (offsets[k] / lengths[k]))) < _COLLINEAR_COS
                   for k in kept):
                kept.append(c)
        below[j] = sorted(kept)
    return below


SPEED_MARGIN = 0.98
"""Share of the speed limit the limiter aims at, so float32 USD read-back stays under it."""
LAG_TOLERANCE_M = 0.005
"""Furthest, metres, a speed-limited joint may leave its children's bones behind their
simulated joints: past it the joint turns faster (a limb stopped by a contact must turn)."""


def step_allowance(planned_lrot: np.ndarray, fps: float, speed_limit: float,
                   free: np.ndarray) -> np.ndarray:
    """``(F,)`` largest turn, rad, a joint may make into each frame of ``planned_lrot`` ``(F, 4)``.

    The larger of ``SPEED_MARGIN`` times ``speed_limit`` (rad/s) and the plan's own speed
    into that frame; unlimited (inf) on frame 0 and where ``free`` ``(F,)`` is set.
    """
    dot = np.abs(np.sum(planned_lrot[1:] * planned_lrot[:-1], axis=-1))
    planned_step = 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))
    allowed = np.full(planned_lrot.shape[0], np.inf)
    allowed[1:] = np.maximum(SPEED_MARGIN * speed_limit / fps, planned_step)
    allowed[np.asarray(free, dtype=bool)] = np.inf
    return allowed


def positions_to_motion(motion: FighterMotion, simulated: np.ndarray,
                        planned_grot: np.ndarray, fps: float | None = None,
                        speed_limit: float | None = None,
                        free: np.ndarray | None = None,
                        lag_tolerance_m: float = LAG_TOLERANCE_M) -> FighterMotion:
    """A copy of ``motion`` whose joints follow ``simulated`` ``(F, J, 3)`` world positions (m).

    ``planned_grot`` ``(F, J, 4)`` are the planned world rotations, whose twists are kept.
    Root translation comes from the simulated root; other local translations are unchanged.
    With ``speed_limit`` (rad/s, at ``fps`` frames per second), no joint's local rotation
    turns faster than the larger of it and the plan's own speed on that frame, except on
    frames where ``free`` ``(F,)`` is set (around hits): a faster turn is slerped toward the
    previous frame and catches up later, though never so far behind that a child bone's end
    lags more than ``lag_tolerance_m`` metres (then it turns as fast as it must); children
    then aim from the limited parent.
    """
    skeleton = motion.skeleton
    parents = skeleton.parents
    lpos = motion.lpos.copy()
    lengths = np.linalg.norm(lpos[0], axis=-1)
    lengths[parents < 0] = 0.0
    frames, count = simulated.shape[:2]
    grot = np.empty((frames, count, 4))
    written = np.empty((frames, count, 3))
    lrot = np.empty_like(motion.lrot)
    bones_below = _aiming_bones(parents, lpos[0], lengths)
    for j, parent in enumerate(parents):
        if parent < 0:
            lpos[:, j] = simulated[:, j]
            written[:, j] = simulated[:, j]
            parent_rot = None
        else:
            parent_rot = grot[:, parent]
            written[:, j] = written[:, parent] + quat_apply(parent_rot, lpos[:, j])
        below = bones_below[j]
        if not below:
            grot[:, j] = (motion.lrot[:, j] if parent_rot is None
                          else quat_mul(parent_rot, motion.lrot[:, j]))
        else:
            planned = np.stack([quat_apply(planned_grot[:, j], lpos[:, c]) for c in below], axis=1)
            aim = simulated[:, below] - written[:, j, None]
            if len(below) == 1:
                turn = quat_between(planned[:, 0], aim[:, 0])
            else:
                turn = _kabsch(planned, aim)
            grot[:, j] = quat_normalize(quat_mul(turn, planned_grot[:, j]))
        local = grot[:, j] if parent_rot is None else quat_mul(quat_inv(parent_rot), grot[:, j])
        # Stay in the planned quaternion's hemisphere so interpolation downstream is smooth.
        flip = np.sum(local * motion.lrot[:, j], axis=-1) < 0.0
        local[flip] *= -1.0
        if speed_limit is not None and below:
            allowed = step_allowance(motion.lrot[:, j], float(fps), float(speed_limit),
                                     np.zeros(frames, dtype=bool) if free is None else free)
            reach = max(float(lengths[c]) for c in below)
            max_lag = np.full(frames, lag_tolerance_m / reach)
            local = limit_rotation_steps(np.ascontiguousarray(local), allowed, max_lag)
            grot[:, j] = local if parent_rot is None else quat_mul(parent_rot, local)
        lrot[:, j] = local
    return FighterMotion(motion.fighter, skeleton, motion.joints, lrot, lpos, motion.team,
                         list(motion.launches), motion.summary)
