"""Where fighters stand: floor geometry shared by the planner's synthesis, the crowd, physics
staging and the benchmarks.

Floor positions are ``(x, z)`` metres (Y up); headings are radians, 0 along +Z, positive
toward +X (:func:`usdfight.motion.rotations.quat_from_yaw`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from usdfight.motion.rotations import quat_apply, quat_from_yaw, quat_mul
from usdfight.motion.skeleton import fk


def place_on_floor(lrot: np.ndarray, lpos: np.ndarray, root: int, origin: Sequence[float],
                   turn: float, position: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """A clip turned ``turn`` radians about the vertical through floor point ``origin``
    ``(x, z)`` and moved so that point lands on ``position`` ``(x, z)``, metres.

    ``lrot`` ``(F, J, 4)`` and ``lpos`` ``(F, J, 3)`` are local rotations and translations
    whose joint ``root`` carries the world placement; copies are returned.
    """
    yaw = quat_from_yaw(turn)
    lrot = np.array(lrot, dtype=float)
    lpos = np.array(lpos, dtype=float)
    lrot[:, root] = quat_mul(yaw, lrot[:, root])
    lpos[:, root] = quat_apply(yaw, lpos[:, root] - np.array([origin[0], 0.0, origin[1]])) \
        + np.array([position[0], 0.0, position[1]])
    return lrot, lpos


def hips_tracks(motions: Sequence) -> np.ndarray:
    """``(F, N, 2)`` floor position of each motion's hips per frame, metres.

    ``motions`` are :class:`usdfight.records.FighterMotion` records of equal length.
    """
    tracks = []
    for motion in motions:
        _, gpos = fk(motion.lrot, motion.lpos, motion.skeleton.parents)
        tracks.append(gpos[:, motion.joints.hips][:, [0, 2]])
    return np.stack(tracks, axis=1)


def nearest_opponent_distances(hips: np.ndarray, allowed: np.ndarray) -> list[np.ndarray]:
    """Per fighter ``(F,)`` floor distance from its hips to the nearest opponent's, metres.

    ``hips`` is ``(F, N, 2)`` (:func:`hips_tracks`); ``allowed`` ``(N, N)`` says who may
    fight whom (:func:`usdfight.rules.eligibility`). Infinite for a fighter with no opponent.
    """
    out = []
    for i in range(hips.shape[1]):
        others = np.flatnonzero(allowed[i])
        if not others.size:
            out.append(np.full(hips.shape[0], np.inf))
            continue
        gaps = np.linalg.norm(hips[:, others] - hips[:, i:i + 1], axis=-1)
        out.append(gaps.min(axis=1))
    return out
