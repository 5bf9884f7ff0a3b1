"""Figures that say whether contact physics did its job (issue 7's "done when" list).

All take plain arrays: world joint positions ``(F, J, 3)`` in metres, local rotations
``(F, J, 4)``, frame rates in frames per second, so the benchmark, the tests and a stage
read back through UsdSkel can all be judged the same way.
"""

from __future__ import annotations

import numpy as np

from usdfight.records import Event, JointMap


def bone_length_error(gpos: np.ndarray, parents: np.ndarray, lengths: np.ndarray) -> float:
    """Largest relative bone length error over all frames (0.01 is 1%).

    ``gpos`` ``(F, J, 3)`` world positions; ``lengths`` ``(J,)`` the skeleton's bone lengths
    in metres (bones shorter than 0.1 mm are skipped).
    """
    bones = np.flatnonzero((parents >= 0) & (lengths > 1e-4))
    if bones.size == 0:
        return 0.0
    measured = np.linalg.norm(gpos[:, bones] - gpos[:, parents[bones]], axis=-1)
    return float(np.max(np.abs(measured - lengths[bones]) / lengths[bones]))


def contact_phases(support: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` frame ranges (stop exclusive) where ``support`` ``(F,)`` is true."""
    edges = np.diff(np.concatenate([[0], np.asarray(support, dtype=np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def support_drift(gpos: np.ndarray, support: np.ndarray, joints: JointMap,
                  joint: str = "toe") -> np.ndarray:
    """Per contact phase, the largest horizontal distance a supporting foot moves, metres.

    ``joint`` is ``"toe"`` (the ball of the foot, the pinned point) or ``"ankle"``;
    ``support`` is ``(F, 2)`` bool left/right contact. Returns ``(phases,)`` over both feet.
    """
    left, right = ((joints.left_toe, joints.right_toe) if joint == "toe"
                   else (joints.left_foot, joints.right_foot))
    drifts = []
    for side, index in enumerate((left, right)):
        floor = gpos[:, index][:, [0, 2]]
        for start, stop in contact_phases(support[:, side]):
            path = floor[start:stop]
            drifts.append(float(np.linalg.norm(path - path[0], axis=-1).max()))
    return np.asarray(drifts)


def angular_speeds(lrot: np.ndarray, fps: float) -> np.ndarray:
    """``(F - 1, J)`` angular speed of each joint's local rotation between frames, rad/s."""
    dot = np.abs(np.sum(lrot[1:] * lrot[:-1], axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0)) * fps


def speed_percentile(rotations: list[np.ndarray], fps: float, percent: float = 99.9) -> float:
    """``percent``-th percentile of every joint's angular speed over takes ``(F, J, 4)``, rad/s.

    All takes are at ``fps``; takes of a single frame add nothing.
    """
    speeds = [angular_speeds(r, fps).ravel() for r in rotations if r.shape[0] > 1]
    return float(np.percentile(np.concatenate(speeds), percent)) if speeds else 0.0


def away_from_hits(frame_count: int, fps: float, events: list[Event], fighter: str,
                   window_s: float = 0.2) -> np.ndarray:
    """``(F,)`` bool: frames further than ``window_s`` seconds from a hit on or by ``fighter``."""
    keep = np.ones(frame_count, dtype=bool)
    times = np.arange(frame_count) / fps
    for event in events:
        if event.kind == "hit" and fighter in (event.actor, event.target):
            keep &= np.abs(times - event.time) > window_s
    return keep


def head_push_along_impulse(gpos: np.ndarray, joints: JointMap, event: Event, fps: float,
                            after_s: float = 0.1) -> float:
    """How far the struck head moves along the hit's velocity within ``after_s`` s, metres.

    Measured from the last frame before the hit, so the first simulated step counts.
    """
    k = max(round(event.time * fps) - 1, 0)
    stop = min(k + max(round(after_s * fps), 1), gpos.shape[0] - 1)
    direction = np.asarray(event.velocity, dtype=float)
    direction = direction / max(float(np.linalg.norm(direction)), 1e-12)
    head = gpos[:, joints.head]
    return float(np.max((head[k:stop + 1] - head[k]) @ direction))
