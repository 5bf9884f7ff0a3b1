"""Planning windows and how consecutive windows join.

A crowd shot is cut into planning windows of ``fight:regroupInterval`` seconds; groups are
re-formed at every window boundary (:mod:`usdfight.crowd.grouping`). Consecutive windows
share their boundary frame: window k covers shot frames ``start..stop`` inclusive and window
k+1 starts at that ``stop``. A window ``k > 0`` continues the planner's bout: each fighter
the planner solved in window k starts with its end state (``initial_states`` of
``usdfight.plan.solve_bout``: where its hips are, the action in progress and how far in,
a pending blow or reaction, recent launches for the repetition count, damage so far), so
launches, hits and damage are those of one bout over both windows. What still differs is
the pose of the first frames (synthesis starts mid-action without replaying the blend
into it, a few centimetres), and fighters who were idle or pushed apart start afresh; so
every window's motion is still joined to the previous window by an *offset blend*: the difference between the previous window's last pose and this window's
first pose (per joint rotation, and every local translation) is added in full on the shared
frame and faded out with a smoothstep over ``blend_frames`` frames. So the shared frame is
exactly the previous pose, and the join is continuous in pose and smooth in velocity. A last
window shorter than half the interval is merged into the one before it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfight.analysis.bodyframe import headings
from usdfight.motion.rotations import quat_inv, quat_mul, quat_normalize
from usdfight.motion.skeleton import Skeleton, fk
from usdfight.records import JointMap

BLEND_SECONDS = 0.25
"""Length of the offset blend at a window boundary, seconds."""


@dataclass(frozen=True)
class Window:
    """One planning window: shot frame indices ``start..stop`` inclusive (0 = first frame)."""

    index: int
    """Position of the window in the shot, from 0."""
    start: int
    """First frame, shared with the previous window's last frame when ``index > 0``."""
    stop: int
    """Last frame, inclusive."""

    @property
    def frame_count(self) -> int:
        """Frames the planner solves, ``stop - start + 1``."""
        return self.stop - self.start + 1

    @property
    def name(self) -> str:
        """File-name stem of the window, ``w0003``."""
        return f"w{self.index:04d}"


def plan_windows(frame_count: int, fps: float, interval_s: float) -> list[Window]:
    """Windows of ``interval_s`` seconds (at least 2 frames) covering ``frame_count`` frames at
    ``fps``; consecutive windows share a frame; a short tail is merged into the last window."""
    if frame_count < 2:
        raise ValueError(f"a crowd solve needs at least 2 frames, got {frame_count}")
    step = max(round(interval_s * fps), 1)
    starts = list(range(0, frame_count - 1, step))
    stops = [min(s + step, frame_count - 1) for s in starts]
    if len(starts) > 1 and stops[-1] - starts[-1] < step / 2:
        starts.pop()
        stops.pop()
        stops[-1] = frame_count - 1
    return [Window(i, s, e) for i, (s, e) in enumerate(zip(starts, stops))]


def blend_weights(count: int, blend_frames: int) -> np.ndarray:
    """``(count,)`` offset weights: 1 on frame 0, smoothstep down to 0 at ``blend_frames``."""
    frames = np.arange(count, dtype=float)
    t = np.clip(frames / max(blend_frames, 1), 0.0, 1.0)
    return 1.0 - t * t * (3.0 - 2.0 * t)


def _scaled_rotation(q: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Rotations ``q`` ``(J, 4)`` scaled in angle by ``weight`` ``(F,)``: ``(F, J, 4)``."""
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    half = np.arccos(np.clip(q[..., 3], -1.0, 1.0))
    sin_half = np.sin(half)
    axis = np.where(sin_half[..., None] > 1e-12, q[..., :3] / np.maximum(sin_half, 1e-12)[..., None],
                    0.0)
    scaled_half = weight[:, None] * half[None, :]
    out = np.empty((weight.shape[0],) + q.shape)
    out[..., :3] = axis[None] * np.sin(scaled_half)[..., None]
    out[..., 3] = np.cos(scaled_half)
    return out


def join_to_previous(lrot: np.ndarray, lpos: np.ndarray, previous_lrot: np.ndarray,
                     previous_lpos: np.ndarray, blend_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Offset-blend a window's motion onto the previous window's last pose.

    ``lrot`` ``(F, J, 4)`` and ``lpos`` ``(F, J, 3)`` (metres) are the new window's local
    joint transforms; ``previous_lrot`` ``(J, 4)`` and ``previous_lpos`` ``(J, 3)`` the last
    frame of the previous window. Returns new arrays whose frame 0 equals the previous pose
    and which reach the new window's own motion after ``blend_frames`` frames.
    """
    weights = blend_weights(lrot.shape[0], blend_frames)
    rotation_offset = quat_normalize(quat_mul(previous_lrot, quat_inv(lrot[0])))
    offsets = _scaled_rotation(rotation_offset, weights)
    out_rot = quat_normalize(quat_mul(offsets, lrot))
    out_rot[0] = previous_lrot
    out_pos = lpos + weights[:, None, None] * (previous_lpos - lpos[0])[None]
    out_pos[0] = previous_lpos
    return out_rot, out_pos


def floor_state(lrot: np.ndarray, lpos: np.ndarray, skeleton: Skeleton,
                joints: JointMap) -> tuple[tuple[float, float], float]:
    """Where a pose stands: the floor position (x, z) under the hips in metres and the body
    frame's heading in radians (0 faces +Z, positive toward +X), from local joint rotations
    ``(J, 4)`` and translations ``(J, 3)``; the same body frame the analysis and the planner
    use (:mod:`usdfight.analysis.bodyframe`)."""
    _, gpos = fk(np.asarray(lrot, dtype=float)[None], np.asarray(lpos, dtype=float)[None],
                 skeleton.parents)
    heading = float(headings(gpos, joints)[0])
    hips = gpos[0, joints.hips]
    return (float(hips[0]), float(hips[2])), heading
