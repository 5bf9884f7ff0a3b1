"""The rules every package applies alike, each in one place: who may fight whom, how close
fighters may start, how deep a style may search.

The shot reader and ``usdfight validate`` (:mod:`usdfight.usd.shot`), the planner
(:mod:`usdfight.plan.bout`) and the crowd solver (:mod:`usdfight.crowd`) import these rather
than keep their own copies, so they cannot drift apart. Plain Python and numpy, no ``pxr``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from usdfight.errors import BadInput

MIN_START_SEPARATION_M = 0.35
"""Closest two fighters may start on the floor (hips to hips, about two torso radii),
metres. A shot whose fighters start closer is refused by the shot reader and
``usdfight validate``, a bout by the planner, and the crowd solver pushes the members of a
fight group this far apart at every window start.

Until issue 15 these were three numbers: 0.4 m in the shot reader, 0.3 m in the planner and
0.35 m in the crowd. The crowd's value is the one kept, so every solved crowd keeps its
bytes; a shot with fighters 0.35 to 0.4 m apart is now accepted, and a bout refuses starts
under 0.35 m (the crowd never hands it closer ones)."""

MAX_SEARCH_DEPTH = 8
"""Deepest search a style may ask for, plies (the benchmarks stop at 5)."""
MAX_REACTION_TIME = 1.0
"""Longest reaction time a style may ask for, seconds (a fighter that slow cannot box)."""


def may_fight(team_a: str, team_b: str, opponents_a: Sequence[str], opponents_b: Sequence[str],
              path_a: str, path_b: str) -> bool:
    """Whether fighters a and b may be opponents: other teams, and each in the other's
    explicit opponent list when that list is not empty (so the answer is symmetric).

    >>> may_fight("red", "blue", (), (), "/R", "/B")
    True
    >>> may_fight("red", "blue", ("/B",), ("/X",), "/R", "/B")
    False
    """
    if team_a == team_b:
        return False
    if opponents_a and path_b not in opponents_a:
        return False
    return not (opponents_b and path_a not in opponents_b)


def eligibility(fighters: Sequence) -> np.ndarray:
    """``(N, N)`` bool: whether fighter i may fight fighter j (:func:`may_fight`), for
    :class:`usdfight.records.Fighter` records; the diagonal is False."""
    count = len(fighters)
    out = np.zeros((count, count), dtype=bool)
    for i, a in enumerate(fighters):
        for j, b in enumerate(fighters):
            if i != j:
                out[i, j] = may_fight(a.team, b.team, tuple(a.opponents), tuple(b.opponents),
                                      a.path, b.path)
    return out


def check_start_separation(fighters: Sequence) -> None:
    """Raise :class:`BadInput` naming the first two fighters (records with ``path`` and floor
    ``position`` (x, z) in metres) that start closer than :data:`MIN_START_SEPARATION_M`."""
    for i, first in enumerate(fighters):
        for second in fighters[i + 1:]:
            gap = math.dist(first.position, second.position)
            if gap < MIN_START_SEPARATION_M:
                raise BadInput(f"{first.path} and {second.path} start {gap:.2f} m apart "
                               f"(overlapping); place them at least {MIN_START_SEPARATION_M} m "
                               "apart")

