"""The pruning rules of the temporal-expansion search: implausible choices are not expanded.

Before the objective and the hit tests are computed, a free node's choices that no sensible
fighter would make are set aside (:func:`plausible`, called by
:func:`usdfight.plan.expansion.expand`), by the paper's rules:

- *out of reach*: an attack whose effector at its hit time would miss the opponent's body
  (where its known motion, or its last pose, puts it) by more than :data:`REACH_SLACK`,
  unless it is a step-in (it ends :data:`APPROACH` closer) or nothing else leaves the pose
  node;
- *idle defense*: a defense while the opponent is neither attacking nor showing any sign
  of attack (:func:`_idle_defenses`);
- *penetration*: a choice whose hips come within :data:`PENETRATION` of an opponent's at
  a sampled instant, or within :data:`OBSTACLE_CLEARANCE` of a body outside the bout
  (a crowd's other groups, :attr:`usdfight.plan.state.Context.obstacles`)
  (:func:`_penetrating`).

Forced edges are never pruned, and when the rules would prune every choice, all come back.
A probe (the killer heuristic's test of one choice, in
:class:`usdfight.plan.search.Searcher`) asks whether a choice passes on its own: the answer
is ``None`` when a rule flags it or when the answer depends on the other choices.
"""

from __future__ import annotations

import math

import numpy as np

from usdfight.plan import kernels
from usdfight.plan.features import CounterMatrix
from usdfight.plan.state import (
    ATTACK,
    BODY_RADIUS,
    TIME_EPS,
    Context,
    K,
    State,
    Stats,
)

REACH_SLACK = 0.0
"""An attack is out of reach when, at its hit time, its effector would miss the opponent's
body by more than this: zero is the paper's rule (opponent beyond the reaching distance), metres."""
APPROACH = 0.1
"""An attack out of reach is kept when it ends at least this much closer to the opponent
(where the opponent will be then) than it started: a step-in, metres."""
PENETRATION = 0.3
"""Hips closer than this at a sampled instant means the bodies penetrate, metres."""
OBSTACLE_CLEARANCE = 0.6
"""Hips closer than this to a body outside the bout (:attr:`Context.obstacles`) at a
sampled instant flag a choice as penetrating: the distance at which two bodies touch
(:data:`usdfight.crowd.metrics.BODY_CONTACT_M`), wider than :data:`PENETRATION` because that
body moves meanwhile in a way this bout cannot know. Measured on 100 fighters, 10 s
(``benchmarks/bench_crowd.py --large 0 --seconds 10``): frames where bodies of different
groups touch 29.7% without obstacles, 25.7% at 0.45 m, 23.8% at 0.6 m; closest hips 0.25,
0.14 and 0.46 m; metres."""

_SAMPLES_AFTER_LAUNCH = np.arange(1, K)
_CHASE_SAMPLES = np.array([K // 2, K - 1])
_UNSEEN = object()
"""What :attr:`Context.signs` answers for a key it has not met (its values may be None)."""


def plausible(ctx: Context, state: State, chooser: int, cand: np.ndarray, geo: np.ndarray,
              striking: np.ndarray, x0: float, z0: float, stats: Stats | None,
              probe: bool) -> np.ndarray | None:
    """``(m,)`` which of ``chooser``'s candidates ``cand`` at its node the rules keep.

    ``geo`` and ``striking`` are the candidates' launch geometry
    (:func:`usdfight.plan.kernels.launch`), ``(x0, z0)`` the launch point (metres). With
    ``probe`` the answer is ``None`` when a rule flags a candidate. ``stats`` counts the
    choices each rule flags.
    """
    table = ctx.tables[chooser]
    me = state.avatars[chooser]
    t = me.end
    m = len(cand)
    keep = np.ones(m, dtype=bool)
    if not ctx.chase:
        # Out of reach: at its hit time the effector would miss the opponent's body (where
        # its known motion, or its last pose, puts it) by more than the slack, unless it
        # is a step-in (in a real take most forward moves are attacks), or nothing else
        # leaves this pose node (a sparse graph of a real take): the attacks that do
        # are the way on, swung as plain moves.
        flagged, count = kernels.out_of_reach(
            cand, table.end_node, int(table.end_node[me.action]), x0, z0, geo, striking,
            BODY_RADIUS * max((ctx.tables[e].body_scale for e in ctx.opponents[chooser]),
                              default=1.0), REACH_SLACK, APPROACH, keep)
        if probe and flagged:
            return None
        if stats is not None:
            stats.out_of_reach += count
        idle = _idle_defenses(ctx, state, chooser, cand, x0, z0, t, keep)
        if stats is not None:
            stats.idle_defense += idle
    # Penetration is tested on the choices the other rules keep: a choice they prune is
    # gone whatever its bodies do, and when they prune all, all come back untested.
    close = _penetrating(ctx, state, chooser, cand, keep, geo, x0, z0)
    keep &= ~close
    if probe and int(np.count_nonzero(keep)) < m:
        return None
    if stats is not None:
        stats.penetrating += int(np.count_nonzero(close))
        stats.candidates += m
        stats.free_nodes += 1
    return keep


def _idle_defenses(ctx: Context, state: State, chooser: int, cand: np.ndarray, x: float,
                   z: float, t: float, keep: np.ndarray) -> int:
    """Clear in ``keep`` the defending candidates of ``chooser`` at ``t`` that face no attack.

    Returns how many were cleared. The paper's rule prunes a defense when the opponent "is
    neither attacking nor showing any sign of attack". An opponent attacks when its
    launched attack is aimed at the chooser and has not hit yet (every candidate may answer
    it). It shows a sign of attack when it is in reach (hips closer than its longest
    attack's reach plus :data:`BODY_RADIUS`), its next choice is free (not a forced
    reaction), and one of the attacks it may launch then is countered by the candidate
    launched now: the offset ``t - opponent's end`` (defense launch minus attack launch,
    seconds, the counter matrix convention) falls inside the pair's window. Without that
    second clause no defense could ever counter an attack whose hit comes before the
    defense's protect interval starts (most punches), since a defense launched after the
    attack always comes too late for them.
    """
    for e in ctx.opponents[chooser]:
        other = state.avatars[e]
        if other.target == chooser and t - TIME_EPS <= other.hit < math.inf:
            return 0
    idle, count = kernels.defenses(cand, ctx.tables[chooser].kind)
    if not count:
        return 0
    for e in ctx.opponents[chooser]:
        other = state.avatars[e]
        matrix = ctx.counters.get((e, chooser))
        if matrix is None or other.forced >= 0:
            continue
        signs = _attack_signs(ctx, e, chooser, matrix, other.action)
        if signs is None:
            continue
        reach, lo, hi = signs
        ex, ez, _ = ctx.poses.end_pose(ctx.tables[e], other)
        if math.hypot(float(ex) - x, float(ez) - z) > reach:
            continue
        kernels.clear_countering(cand, idle, lo, hi, t - other.end)
    return kernels.clear_idle(idle, keep)


def _attack_signs(ctx: Context, attacker: int, defender: int, matrix: CounterMatrix,
                  current: int):
    """Reach and counter windows of the attacks ``attacker`` may launch after ``current``.

    Returns ``None`` when none of its successors is an attack, else ``(reach, lo, hi)``:
    the longest of those attacks' reach plus :data:`BODY_RADIUS` (metres), and per defender
    action the disjoint windows ``(n_defender, k)`` (padded with empty ones) of launch
    offsets at which it counters at least one of them, widened by :data:`TIME_EPS`. Cached
    on the context per successor set (:attr:`usdfight.plan.features.ActionTable.successor_set`:
    actions ending in one pose node share one).
    """
    table = ctx.tables[attacker]
    key = (attacker, defender, int(table.successor_set[current]))
    cached = ctx.signs.get(key, _UNSEEN)
    if cached is not _UNSEEN:
        return cached
    following = table.successors[current]
    attacks = following[table.kind[following] == ATTACK]
    signs = None
    if len(attacks):
        reach = float(np.max(np.hypot(table.effector_at_hit[attacks, 0],
                                      table.effector_at_hit[attacks, 2]))) \
            + BODY_RADIUS * ctx.tables[defender].body_scale
        effective = matrix.effectiveness[attacks] > 0
        windows = [_merged_windows(matrix.window[attacks[effective[:, d]], d])
                   if effective[:, d].any() else ([], []) for d in range(effective.shape[1])]
        width = max(1, max(len(w[0]) for w in windows))
        lo = np.full((len(windows), width), math.inf)
        hi = np.full((len(windows), width), -math.inf)
        for d, (starts, ends) in enumerate(windows):
            lo[d, :len(starts)] = starts
            hi[d, :len(ends)] = ends
        signs = (reach, lo, hi)
    ctx.signs[key] = signs
    return signs


def _merged_windows(windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and ends of the union of ``(k, 2)`` windows widened by :data:`TIME_EPS`, seconds.

    In order of start; a window starting at or before the farthest end so far joins it.
    """
    order = np.lexsort((windows[:, 1], windows[:, 0]))
    starts = windows[order, 0] - TIME_EPS
    ends = windows[order, 1] + TIME_EPS
    reach = np.maximum.accumulate(ends)
    opens = np.ones(len(starts), dtype=bool)
    opens[1:] = starts[1:] > reach[:-1]
    first = np.flatnonzero(opens)
    return starts[first], np.maximum.reduceat(ends, first)


def _penetrating(ctx: Context, state: State, chooser: int, cand: np.ndarray, tested: np.ndarray,
                 geo: np.ndarray, x0: float, z0: float) -> np.ndarray:
    """``(m,)`` whether a ``tested`` candidate's hips come within :data:`PENETRATION` of an
    opponent's.

    Tested at every sampled instant of the candidate after its launch against every
    opponent where its known motion puts it (its last pose once its action ends), so a pair
    of actions that crosses bodies mid-way is caught, not only one that ends inside (in a
    chase: the middle and last instants).
    """
    table = ctx.tables[chooser]
    extent = ctx.extents.get(chooser)
    if extent is None:
        extent = np.hypot(table.hips_path[..., 0], table.hips_path[..., 1]).max(axis=1)
        ctx.extents[chooser] = extent
    # A chase tests the middle and the end only: a chaser's catching run passes close to the
    # runaway by design, and testing every instant makes two chasers slower than one.
    samples = _CHASE_SAMPLES if ctx.chase else _SAMPLES_AFTER_LAUNCH
    t = state.avatars[chooser].end
    close = np.zeros(len(cand), dtype=bool)
    for other in ctx.opponents[chooser]:
        avatar = state.avatars[other]
        otab = ctx.tables[other]
        hips = ctx.poses.samples(otab, avatar)[3]
        now = (min(t, avatar.end) - avatar.start) / otab.duration[avatar.action]
        first = math.floor(min(max(now, 0.0), 1.0) * (K - 1))
        kernels.penetrating(cand, tested, table.hips_path, extent, geo, t, x0, z0, samples, hips,
                            first, avatar.start, avatar.end, float(otab.duration[avatar.action]),
                            PENETRATION, close)
    for hips in ctx.obstacles:
        # a body standing still: every sample is the same point
        kernels.penetrating(cand, tested, table.hips_path, extent, geo, t, x0, z0, samples, hips,
                            0, 0.0, 0.0, 1.0, OBSTACLE_CLEARANCE, close)
    return close
