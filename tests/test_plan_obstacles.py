"""Bodies outside a bout (a crowd's other groups) are obstacles its fighters keep clear of.

``solve_bout(obstacles=...)`` hands the planner floor positions of bodies it does not plan;
the penetration rule (``usdfight.plan.pruning``) then sets aside every choice whose hips
would pass within ``OBSTACLE_CLEARANCE`` of one, and a crowd passes each group the fighters
of the groups around it (``GroupTask.obstacles``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from usdfight.plan import solve_bout
from usdfight.plan.pruning import PENETRATION
from usdfight.records import Fighter, Style

REPO = Path(__file__).resolve().parents[1]
FPS = 30.0


@pytest.fixture(scope="module")
def libraries():
    from pxr import Usd

    from usdfight.usd.library_io import read_library

    stage = Usd.Stage.Open(str(REPO / "stages" / "libraries" / "energetic.usdc"))
    return {"energetic": read_library(stage)}


def pair() -> list[Fighter]:
    style = Style("general", depth=3, w_theta=10.0, w_r=10.0, r_d=0.8)
    return [Fighter("/Shot/A", "energetic", style, "a", (-1.2, 0.0), math.pi / 2 + 0.2),
            Fighter("/Shot/B", "energetic", style, "b", (1.2, 0.0), -math.pi / 2)]


def closest(result, points: np.ndarray) -> float:
    """Closest any fighter's hips come to any of ``points`` on the floor, metres."""
    return min(float(np.min(np.linalg.norm(m.lpos[:, 0][:, None, [0, 2]] - points[None], axis=2)))
               for m in result.motions)


def test_fighters_keep_clear_of_bodies_outside_their_bout(libraries):
    frames = int(12 * FPS) + 1
    free = solve_bout(pair(), libraries, frames, FPS, seed=1)
    # Bodies standing where A walked in the free bout, away from where both start: without
    # the bodies A walks right through them.
    starts = np.array([f.position for f in pair()])
    visited = free.motions[0].lpos[:, 0][:, [0, 2]]
    away = visited[np.min(np.linalg.norm(visited[:, None] - starts[None], axis=2), axis=1) > 0.6]
    assert len(away), "the free bout never leaves its start; this test checks nothing"
    points = away[np.linspace(0, len(away) - 1, 3).round().astype(int)]
    kept = solve_bout(pair(), libraries, frames, FPS, seed=1, obstacles=points)
    assert closest(free, points) < 0.01
    assert closest(kept, points) >= PENETRATION
    # still a fight
    assert all(m.summary.attacks_thrown > 0 for m in kept.motions)


def test_no_obstacles_is_the_bout_without_them(libraries):
    frames = int(4 * FPS) + 1
    plain = solve_bout(pair(), libraries, frames, FPS, seed=2)
    empty = solve_bout(pair(), libraries, frames, FPS, seed=2, obstacles=np.zeros((0, 2)))
    for a, b in zip(plain.motions, empty.motions):
        assert np.array_equal(a.lpos, b.lpos) and np.array_equal(a.lrot, b.lrot)
