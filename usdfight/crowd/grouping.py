"""Fight groups: who fights whom in the next planning window (paper section 8).

A crowd is never searched as one game tree: fighters are split into small *fight groups*
of two to four fighters of at most two teams, each solved with its own tree. Groups are
re-formed from scratch at every planning-window boundary, that is every
``fight:regroupInterval`` seconds of the FightShot (the window length, see
:mod:`usdfight.crowd.windows`), from where the fighters stand, in this order:

1. **Pairing.** Fighters within ``radius`` of an opponent pair up, nearest pairs first.
   Fighters who were in one group in the last window count as ``partner_bonus`` times their
   distance (hysteresis): a pair stays together until its members drift apart (beyond
   ``radius / partner_bonus``) or one of them gets clearly closer to another opponent,
   which is when opponents switch.
2. **Joining.** A fighter left over within ``radius`` of a group with room (fewer than
   ``max_size`` members, and the fighter's team already one of the group's teams, so a
   group never holds three teams) joins the nearest such group: a new fighter came close.
3. **Approach.** A fighter with no opponent in reach is paired with the nearest *free*
   opponent anywhere in the layout (an approach group: the planner's distance term walks
   both in through the graph's stepping and turning transitions).
4. **Reinforcement.** A fighter still alone (every opponent is taken) joins the nearest
   group with room it may join, at any distance, and walks in; failing that it idles.

Who may fight whom is :func:`usdfight.rules.may_fight` (the planner applies the same rule).
Every fighter's opponents inside its group are passed to the planner as explicit
opponents, so an approach target is a real target. Proximity comes from a
``scipy.spatial.cKDTree``; every tie is broken by prim path (never by dict or set order), so
the same positions always give the same groups.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from usdfight.rules import may_fight

MAX_GROUP_SIZE = 4
"""Largest fight group (the paper's trees hold two or three avatars)."""
PARTNER_BONUS = 0.8
"""Previous partners are paired as if this factor closer (keeps stable pairs stable)."""


@dataclass(frozen=True)
class FightGroup:
    """One fight group of a planning window: its members and how it came about."""

    members: tuple[str, ...]
    """Prim paths of the members, sorted."""
    engaged: bool
    """True when every member has an opponent of the group within the grouping radius;
    False for groups whose members still have to walk in."""

    @property
    def key(self) -> str:
        """Stable name of the group: its members joined by ``|``."""
        return "|".join(self.members)


@dataclass(frozen=True)
class Grouping:
    """The fight groups of one planning window, and who idles."""

    groups: tuple[FightGroup, ...]
    """Groups ordered by their first member's prim path."""
    idle: tuple[str, ...]
    """Prim paths of fighters in no group (no opponent they may fight), sorted."""

    def group_of(self) -> dict[str, int]:
        """Map from prim path to the index of its group in :attr:`groups`."""
        return {path: g for g, group in enumerate(self.groups) for path in group.members}


def form_groups(paths: list[str] | tuple[str, ...], teams: list[str] | tuple[str, ...],
                positions: np.ndarray, radius: float,
                previous: Grouping | None = None,
                opponents: list[tuple[str, ...]] | None = None,
                max_size: int = MAX_GROUP_SIZE,
                partner_bonus: float = PARTNER_BONUS) -> Grouping:
    """Fight groups for fighters at ``positions`` ``(N, 2)`` floor (x, z) metres.

    ``paths`` and ``teams`` are per fighter; ``opponents`` holds each fighter's explicit
    opponents (empty tuple for automatic); ``radius`` is the grouping radius in metres;
    ``previous`` is the last window's grouping (None at the start of the shot). The rules
    are those of the module docstring; the result does not depend on the input order.
    """
    count = len(paths)
    positions = np.asarray(positions, dtype=float).reshape(count, 2)
    if opponents is None:
        opponents = [()] * count
    if max_size < 2:
        raise ValueError(f"max_size must be at least 2, got {max_size}")
    # Work in prim-path order so every later tie is a path tie.
    order = sorted(range(count), key=lambda i: paths[i])
    path = [paths[i] for i in order]
    team = [teams[i] for i in order]
    opp = [tuple(opponents[i]) for i in order]
    pos = positions[order]
    rank = {p: r for r, p in enumerate(path)}

    def eligible(a: int, b: int) -> bool:
        return may_fight(team[a], team[b], opp[a], opp[b], path[a], path[b])

    def dist(a: int, b: int) -> float:
        return float(np.hypot(*(pos[a] - pos[b])))

    groups: list[list[int]] = []
    partners: set[tuple[int, int]] = set()
    if previous is not None:
        for group in previous.groups:
            members = sorted(rank[p] for p in group.members if p in rank)
            partners.update((a, b) for a in members for b in members if a < b)
    member_of: dict[int, int] = {}

    # 1. Pairing, nearest first, previous partners counted closer.
    def pair_key(pair: tuple[int, int]) -> tuple[float, int, int]:
        a, b = pair
        factor = partner_bonus if (a, b) in partners else 1.0
        return (dist(a, b) * factor, a, b)

    tree = cKDTree(pos) if count else None
    reach = radius / partner_bonus if partners else radius
    candidates = [pair for pair in (sorted(tree.query_pairs(reach)) if count else [])
                  if eligible(*pair) and pair_key(pair)[0] <= radius]
    near_pairs = [pair for pair in candidates if dist(*pair) <= radius]
    for a, b in sorted(candidates, key=pair_key):
        if a in member_of or b in member_of:
            continue
        groups.append([a, b])
        member_of[a] = member_of[b] = len(groups) - 1

    # 2. Joining: a free fighter in reach of a group with room.
    def may_join(fighter: int, g: int) -> bool:
        members = groups[g]
        if len(members) >= max_size:
            return False
        teams_in = {team[m] for m in members}
        if team[fighter] not in teams_in and len(teams_in) >= 2:
            return False
        return any(eligible(fighter, m) for m in members)

    joins = []
    for a, b in near_pairs:
        for free, other in ((a, b), (b, a)):
            if free not in member_of and other in member_of and eligible(free, other):
                joins.append((dist(free, other), free, other))
    for _, free, other in sorted(joins):
        if free in member_of:
            continue
        g = member_of[other]
        if may_join(free, g):
            groups[g].append(free)
            member_of[free] = g

    # 3. Approach: pair the remaining free fighters with the nearest free opponent.
    free = [i for i in range(count) if i not in member_of]
    if len(free) >= 2:
        free_tree = cKDTree(pos[free])
        candidates = []
        distances, neighbours = free_tree.query(pos[free], k=len(free))
        distances = np.atleast_2d(distances)
        neighbours = np.atleast_2d(neighbours)
        for row, a in enumerate(free):
            for d, col in zip(distances[row], neighbours[row]):
                b = free[int(col)]
                if a < b and eligible(a, b):
                    candidates.append((float(d), a, b))
        for _, a, b in sorted(candidates):
            if a in member_of or b in member_of:
                continue
            groups.append([a, b])
            member_of[a] = member_of[b] = len(groups) - 1

    # 4. Reinforcement: join the nearest group with room, at any distance.
    for a in range(count):
        if a in member_of:
            continue
        options = []
        for g, members in enumerate(groups):
            if may_join(a, g):
                nearest = min(dist(a, m) for m in members if eligible(a, m))
                options.append((nearest, min(members), g))
        if options:
            _, _, g = min(options)
            groups[g].append(a)
            member_of[a] = g

    idle = tuple(path[i] for i in range(count) if i not in member_of)
    result = []
    for members in groups:
        members = sorted(members)
        engaged = all(any(eligible(a, b) and dist(a, b) <= radius for b in members if b != a)
                      for a in members)
        result.append(FightGroup(tuple(path[m] for m in members), engaged))
    result.sort(key=lambda group: group.members)
    return Grouping(tuple(result), idle)


def opponents_in_group(group: FightGroup, paths: list[str] | tuple[str, ...],
                       teams: list[str] | tuple[str, ...],
                       opponents: list[tuple[str, ...]] | None = None) -> dict[str, tuple[str, ...]]:
    """Each member's opponents inside ``group`` (sorted prim paths): what the planner gets
    as the member's explicit opponents for the window."""
    index = {p: i for i, p in enumerate(paths)}
    opponents = opponents if opponents is not None else [()] * len(paths)
    out = {}
    for a in group.members:
        ia = index[a]
        out[a] = tuple(b for b in group.members
                       if b != a and may_fight(teams[ia], teams[index[b]], tuple(opponents[ia]),
                                               tuple(opponents[index[b]]), a, b))
    return out
