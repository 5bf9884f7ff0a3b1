"""Expanding a node of the temporal-expansion tree: the chooser's candidates, hits, children.

:func:`expand` evaluates every candidate action of the chooser at one node together, in
loops over arrays compiled by :mod:`usdfight.plan.kernels` (aim, objective, hit tests),
after the pruning rules of :mod:`usdfight.plan.pruning` have set the implausible ones aside;
:func:`child` is the state after one candidate is launched, its hits resolved and, for the
bout, its events recorded. The two are kept in one module, longer than the planner's others,
because they are the two halves of one edge: :class:`Expansion` (what each candidate would do,
its ``incoming`` entries in the order both functions read) is the contract between them.

Each avatar is scored against its nearest opponent at its node (a chaser against the
runaway, the runaway against its nearest chaser). In a chase (some avatar cannot score by
hitting) attacks are plain moves and a chaser's hand within :data:`CATCH_DISTANCE` of the
runaway's torso axis catches it, which ends the chase.

Hits are tested on the kinematic motion: a strike reaches the opponent when its effector
at the hit time is within :data:`usdfight.plan.state.BODY_RADIUS` of the opponent's
hips-to-head axis (else it is a ``miss``). It is stopped when the opponent is in a defense
that the counter matrix says counters it at that launch offset (a ``dodge`` for the dodging
labels, a ``block`` for the others), or by the opponent's guard (below); a stopped strike
lets ``1 - effectiveness`` of its damage through and starts no hit reaction, one that is not
stopped is a ``hit``. A hit interrupts the struck avatar's action at the hit time and forces
a reaction (:func:`choose_reaction`): its next node has a single edge.

**The opponent model (issue 14).** With the paper's perfect information a min-max attacker
never throws a punch its opponent's best reply would block, and never one that would miss,
so its fights have no defense. Three mechanisms, measured by
``benchmarks/bench_fight_stats.py``, make defense part of the game:

- *Reaction time*: a fighter deciding less than its reaction time after an opponent's
  launch has not perceived what that action is, and the bout searches its decision from
  the state it perceives (:func:`usdfight.plan.state.perceived`; the module docstring of
  :mod:`usdfight.plan.state` gives the rule, and why the tree below the root keeps perfect
  information). A hidden action neither attacks nor defends here.
- *The guard as a state*: a fighter that is not in a hit reaction holds a guard as high as
  its hands are (:func:`usdfight.plan.kernels.guard_chance`: fully up with the higher hand
  within :data:`GUARD_FULL_GAP` of the head joint, down from :data:`GUARD_NO_GAP`; at
  :data:`GUARD_WHILE_ATTACKING` of it while throwing). It stops a strike with a chance
  that depends on where the strike arrives (:data:`usdfight.plan.features.GUARD_COVER`:
  jabs and straights come down the middle into the gloves, hooks round them, uppercuts
  under them), taking off :data:`GUARD_EFFECTIVENESS` of its damage. The search weighs a
  strike's damage by that chance (its expected damage) and follows the likelier outcome;
  the bout draws it from the shot seed and the strike (:func:`outcome_draw`), so the same
  shot and seed give the same fight whatever the workers or windows.
- *Covering up*: a fighter in a hit reaction covers up (:data:`COVER_UP_EFFECTIVENESS`), so
  a follow-up strike is a block and a struck fighter recovers instead of being locked in
  reactions.

Edge value (paper Eq. 4): ``f_z = sum of J over the root's team - sum over the other team``
where, for the edge's chooser, J is its full objective for the chosen action
(:mod:`usdfight.plan.objective`) and damage terms are added for every avatar a hit resolved
on this edge gives or receives. A leaf's value is the sum over its path (Eq. 5, summed by
:mod:`usdfight.plan.search`).

**Beats (issue 19).** With a director's beats open at a node (``ctx.beats``), the chooser
scores the beat's fighter instead of its nearest opponent, its edges carry the beat term and
the approach term, and the beat's pruning applies (:mod:`usdfight.plan.beats`); without
beats nothing of this runs.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass

import numpy as np

from usdfight.analysis.counters import DODGE_LABELS
from usdfight.plan import beats, kernels
from usdfight.plan.features import RANGE_CODES, ActionTable
from usdfight.plan.objective import damage_weights
from usdfight.plan.pruning import plausible
from usdfight.plan.state import (
    ATTACK,
    BODY_RADIUS,
    DEFENSE,
    TIME_EPS,
    Avatar,
    Context,
    K,
    State,
    Stats,
    position_at,
    segment_distance,
    to_world,
    torso_at,
    world_from,
    yaw_apply,
)

CATCH_DISTANCE = 0.15
"""A chaser's hand within this distance of the runaway's torso axis catches it, metres."""
CATCH_DAMAGE = 10.0
"""Damage-equivalent of a catch (like a strong strike at 10 m/s)."""
AIM_MAX = 0.3
"""Largest turn about the launch point that aims an attack at the opponent, radians (17 deg)."""
CHECKPOINT_RADIUS = 0.75
"""A path checkpoint is passed when the hips end an action within this distance, metres."""
HEAVY_HIT = 6.0
"""Impact damage from which the reaction is heavy (stagger), metres per second."""
KNOCKDOWN_HIT = 9.0
"""Impact damage from which the reaction is a knockdown, metres per second."""
GUARD_EFFECTIVENESS = 0.7
"""Share of a strike's damage a guard that stops it takes off (as a block's,
``usdfight.analysis.counters.BLOCK_EFFECTIVENESS``). The guard's constants were chosen by
measurement (``benchmarks/bench_fight_stats.py`` and the section-7 starts): 0.9 with half
the guard held while attacking and a full guard within 0.18 m made the sample fighters
throw fewer attacks (36.7 a minute pooled with the CMU pair, against 38.9) but let depth 4
beat depth 2 in only 55% of the swapped section-7 starts."""
GUARD_FULL_GAP = 0.15
"""Higher hand at most this far below the head joint: the guard is fully up, metres."""
GUARD_NO_GAP = 0.35
"""Higher hand this far below the head joint or lower: no guard at all, metres."""
LANDS_BELOW = 0.5
"""A strike lands (a hit, with a hit reaction) when a counter or guard takes off less than
this share of its damage; from it on it is blocked or dodged."""
GUARD_WHILE_ATTACKING = 0.7
"""Share of its guard a fighter keeps while it throws an attack (one hand is busy)."""
COVER_UP_EFFECTIVENESS = 1.0
"""Share of a strike's damage a fighter in a hit reaction takes off by covering up: all of
it, so a struck fighter recovers instead of being locked in reactions (the strike is a
block)."""
_GUARD = np.array([GUARD_EFFECTIVENESS, GUARD_FULL_GAP, GUARD_NO_GAP, LANDS_BELOW,
                   GUARD_WHILE_ATTACKING, COVER_UP_EFFECTIVENESS])
"""The guard constants as the kernels take them (order: :func:`kernels.guard_share`)."""
_OPEN_GUARD = np.array([0.0, GUARD_FULL_GAP, GUARD_NO_GAP, LANDS_BELOW, GUARD_WHILE_ATTACKING,
                        0.0])
"""The same with neither guard nor cover-up taking anything off: a beat's target letting
the beat land (:func:`usdfight.plan.beats.opens_guard`)."""

_NO_POINT = np.zeros(0)
_NO_USES = np.zeros(0, dtype=np.int64)
_NO_MATRIX = np.zeros((1, 1))
_NO_WINDOW = np.zeros((1, 1, 2))
_NEVER_CAUGHT = np.zeros(4096, dtype=bool)
_NEVER = np.full(4096, math.inf)
"""Shared read-only ``caught`` and ``catch_time`` of expansions outside a chase."""
_NEVER_CAUGHT.flags.writeable = False
_NEVER.flags.writeable = False


@dataclass(eq=False)
class Expansion:
    """All candidate actions of one chooser at one node, evaluated together."""

    chooser: int
    time: float
    candidates: np.ndarray
    """``(m,)`` action indices."""
    value: np.ndarray
    """``(m,)`` edge value f_z from the root team's view."""
    launch: tuple[float, float, float]
    """Launch (x, z, heading) of the chooser."""
    target: int
    end: np.ndarray
    """``(m,)`` end time of each candidate (cut short when hit)."""
    own_hit: np.ndarray
    """``(m,)`` impact time of the chooser's attack, inf if none."""
    own_resolved: np.ndarray
    """``(m,)`` whether that impact was resolved on this edge."""
    own_lands: np.ndarray
    own_damage: np.ndarray
    own_effect: np.ndarray
    """``(m,)`` counter effectiveness applied to the chooser's attack (0 when none)."""
    own_touches: np.ndarray
    """``(m,)`` whether the resolved attack reaches the target's body (else a miss)."""
    own_cancelled: np.ndarray
    """``(m,)`` whether an earlier landing hit on the chooser interrupts its attack."""
    incoming: list
    """Per pending enemy attack: [attacker, hit time, resolved (m,), lands (m,), damage (m,),
    effect (m,), touches (m,), cancelled (m,), expected damage (m,)]."""
    caught: np.ndarray
    """``(m,)`` whether the chase ends on this edge."""
    catch_time: np.ndarray
    aim: np.ndarray
    """``(m,)`` aim turn of each candidate about the launch point, radians."""
    beat_meets: np.ndarray | None = None
    """``(m,)`` whether each candidate's edge meets an open beat (``None``: no beat open)."""


def outcome_draw(seed: int, attacker: str, target: str, hit_time: float) -> float:
    """The uniform draw in [0, 1) that decides whether a guard stops a strike in the bout.

    A hash of the shot seed, the two prim paths and the impact time (microseconds), so the
    same strike gets the same draw whatever the order of evaluation or the worker.
    """
    key = f"{seed}:{attacker}:{target}:{round(hit_time * 1e6)}".encode()
    return zlib.crc32(key) / 4294967296.0


def expand(ctx: Context, state: State, chooser: int, root: int,
           candidates: np.ndarray | None = None, stats: Stats | None = None,
           prune: bool = True, probe: bool = False,
           outcome_seed: int | None = None) -> Expansion | None:
    """Evaluate every candidate action of ``chooser`` at its node (see module docstring).

    Given ``candidates`` are played as forced (unpruned) edges, unless ``probe``: then they
    are tested by the pruning rules as choices of a free node, and ``None`` is returned when
    any is flagged or the test depends on the other choices (an attack out of reach). The
    per-candidate loops are the compiled stages of :mod:`usdfight.plan.kernels`.

    Guards: edge values weigh a strike's damage by the chance a guard stops it (its expected
    damage), and the state below follows the likelier outcome (a draw of 0.5), as the search
    cannot know the dice; with ``outcome_seed`` (the bout playing its one chosen candidate)
    each strike's outcome is drawn by :func:`outcome_draw` instead.
    """
    me = state.avatars[chooser]
    table = ctx.tables[chooser]
    style = ctx.styles[chooser]
    t = me.end
    x0, z0, h0 = ctx.poses.end_pose(table, me)
    x0, z0, h0 = float(x0), float(z0), float(h0)
    forced = me.forced >= 0 or (candidates is not None and not probe)
    if candidates is None:
        candidates = np.array([me.forced]) if me.forced >= 0 else table.successors[me.action]
    cand = candidates
    # Opponent: nearest enemy now.
    enemies = ctx.opponents[chooser]
    target = enemies[0]
    if len(enemies) > 1:
        best = math.inf
        for e in enemies:
            ex, ez, _ = position_at(ctx.tables[e], state.avatars[e], t)
            d = (ex - x0) ** 2 + (ez - z0) ** 2
            if d < best:
                best, target = d, e
    if ctx.beats:
        wanted = beats.beat_target(ctx, chooser, t)
        target = wanted if wanted >= 0 else target
    opp = state.avatars[target]
    opp_table = ctx.tables[target]
    _, _, opp_torso, opp_hips = ctx.poses.samples(opp_table, opp)
    opp_duration = float(opp_table.duration[opp.action])
    # Aim, end points and where the opponent will be (see kernels.launch).
    bearing = ctx.bearings.get(chooser)
    if bearing is None:
        bearing = np.arctan2(table.effector_at_hit[:, 0], table.effector_at_hit[:, 2])
        ctx.bearings[chooser] = bearing
    geo, striking = kernels.launch(
        cand, table.kind, table.hit_time, table.effector_at_hit, bearing, table.delta,
        table.duration, t, x0, z0, h0, not ctx.chase, opp_hips, opp_torso, opp.start, opp.end,
        opp_duration, AIM_MAX)
    # Pruning of implausible choices (never of forced edges), unless nothing is left; done
    # first so the objective and the hit tests are computed for the kept choices only.
    m = len(cand)
    if prune and not forced and (m > 1 or probe):
        keep = plausible(ctx, state, chooser, cand, geo, striking, x0, z0, stats, probe)
        if keep is None:
            return None
        if ctx.beats:
            keep = keep | beats.kept_anyway(ctx, chooser, t, cand)
        kept = int(np.count_nonzero(keep))
        if 0 < kept < m:
            if stats is not None:
                stats.pruned += m - kept
            sel = np.flatnonzero(keep)
            cand, geo, striking = cand[sel], geo[:, sel], striking[sel]
            m = kept
    if ctx.beats and prune and not forced and m > 1 and not probe:
        keep = beats.prune_mask(ctx, chooser, t, cand)
        if not keep.all():
            if stats is not None:
                stats.pruned += m - int(np.count_nonzero(keep))
            sel = np.flatnonzero(keep)
            cand, geo, striking = cand[sel], geo[:, sel], striking[sel]
            m = len(cand)
    points = ctx.checkpoints[chooser]
    checkpoint = _NO_POINT
    if points is not None and me.checkpoint < len(points):
        checkpoint = np.asarray(points[me.checkpoint], dtype=float)
    sign = 1.0 if ctx.teams[chooser] == ctx.teams[root] else -1.0
    extra = np.array(state.uses[chooser], dtype=np.int64) if state.uses[chooser] else _NO_USES
    value = kernels.objective(
        cand, geo, table.head_end, table.turn, float(style.w_theta), float(style.w_r),
        float(style.r_d), float(style.w_orient), float(style.theta_d), float(style.w_l),
        checkpoint, ctx.root_uses[chooser], extra, float(style.w_dur), float(style.w_rep), sign)
    aim, hc, dur = geo[kernels.AIM], geo[kernels.HEADING], geo[kernels.DURATION]
    end = t + dur
    # (i) the chooser's attacks against the target's known action.
    counters = ctx.counters.get((chooser, target))
    countered = opp_table.kind[opp.action] == DEFENSE and counters is not None and not opp.hidden
    matrix_e, matrix_w = (counters.effectiveness, counters.window) if counters is not None \
        else (_NO_MATRIX, _NO_WINDOW)
    draw = 0.5
    if outcome_seed is not None and m and table.kind[cand[0]] == ATTACK:
        draw = outcome_draw(outcome_seed, ctx.paths[chooser], ctx.paths[target],
                            ctx.time_offset + (t + float(table.hit_time[cand[0]])))
    own, own_flags = kernels.own_hits(
        cand, geo, striking, t, x0, z0, table.hit_time, table.effector_at_hit, table.impact_speed,
        opp_torso, opp.start, opp.end, opp_duration, opp.reacting, opp.covered_until,
        not state.caught, matrix_e,
        matrix_w, opp.action, countered, BODY_RADIUS * opp_table.body_scale, TIME_EPS,
        table.guard_cover,
        opp_table.hand_height[opp.action],
        _guard_share(opp, opp_table),
        _OPEN_GUARD if ctx.beats and beats.opens_guard(ctx, chooser, target, t) else _GUARD, draw)
    own_hit, own_damage, own_effect, own_expected = own
    own_resolved, own_lands, own_touches = own_flags
    # (ii) enemies' pending attacks against the chooser's candidates.
    incoming = []
    for e in ctx.opponents[chooser]:
        other = state.avatars[e]
        if other.target != chooser or not (t - TIME_EPS <= other.hit < math.inf):
            continue
        otab = ctx.tables[e]
        fist = world_from(otab.effector_at_hit[other.action], other.x, other.z, other.heading)
        matrix = ctx.counters.get((e, chooser))
        matrix_e, matrix_w = (matrix.effectiveness, matrix.window) if matrix is not None \
            else (_NO_MATRIX, _NO_WINDOW)
        draw = 0.5 if outcome_seed is None else outcome_draw(
            outcome_seed, ctx.paths[e], ctx.paths[chooser], ctx.time_offset + float(other.hit))
        (damage, effect, expected), (resolved, lands, touches) = kernels.incoming_hit(
            cand, geo, t, x0, z0, table.torso, fist, other.hit, not state.caught, me.forced < 0,
            t + style.reaction_time if me.reacting else me.covered_until,
            matrix_e, matrix_w, other.action, matrix is not None, t - other.start,
            float(otab.impact_speed[other.action]), BODY_RADIUS * table.body_scale, TIME_EPS,
            float(otab.guard_cover[other.action]), table.hand_height, table.kind,
            _OPEN_GUARD if ctx.beats and beats.opens_guard(ctx, e, chooser, other.start)
            else _GUARD, draw)
        incoming.append([e, other.hit, resolved, lands, damage, effect, touches, None, expected])
    # Who interrupts whom: the earlier landing hit cancels the later (ties: both land); a
    # blocked, dodged or missed strike interrupts nothing.
    own_cancelled = np.zeros(m, dtype=bool)
    for entry in incoming:
        e, hit_t, _, lands, damage, _, _, _, expected = entry
        own_cancel = lands & (hit_t < own_hit - TIME_EPS)
        their_cancel = own_lands & (own_hit < hit_t - TIME_EPS) & (target == e)
        own_cancelled |= own_cancel
        own_lands &= ~own_cancel
        own_damage = np.where(own_cancel, 0.0, own_damage)
        own_expected = np.where(own_cancel, 0.0, own_expected)
        lands &= ~their_cancel
        entry[3] = lands
        entry[4] = np.where(their_cancel, 0.0, damage)
        entry[7] = their_cancel
        entry[8] = np.where(their_cancel, 0.0, expected)
        end = np.where(lands, np.minimum(end, hit_t), end)
    # Damage terms.
    opp_sign = 1.0 if ctx.teams[target] == ctx.teams[root] else -1.0
    kernels.add_damage_given(value, cand, table.range_code, RANGE_CODES["short"],
                             float(style.wd_plus_short), float(style.wd_plus_long), sign,
                             opp_sign * ctx.styles[target].wd_minus, own_expected)
    for e, _, _, _, _, _, _, _, damage in incoming:
        e_sign = 1.0 if ctx.teams[e] == ctx.teams[root] else -1.0
        their_plus = damage_weights(ctx.styles[e], ctx.tables[e].range_code[other_action(state, e)])
        value = value + (e_sign * their_plus - sign * style.wd_minus) * damage
    # Chase: catching ends the bout.
    caught, catch_time = (_NEVER_CAUGHT[:m], _NEVER[:m]) if m <= len(_NEVER) else (
        np.zeros(m, dtype=bool), np.full(m, math.inf))
    if ctx.chase and not state.caught:
        caught, catch_time = _catches(ctx, state, chooser, target, cand,
                                                            dur, x0, z0, hc)
        if caught.any():
            if ctx.chasers[chooser]:
                gain = sign * ctx.styles[chooser].wd_plus_short - opp_sign * ctx.styles[target].wd_minus
            else:
                gain = opp_sign * ctx.styles[target].wd_plus_short - sign * style.wd_minus
            value = value + np.where(caught, gain * CATCH_DAMAGE, 0.0)
    beat_meets = None
    if ctx.beats:
        add, beat_meets = beats.steer(ctx, chooser, root, t, cand, geo, own_hit, own_resolved,
                                      own_lands, own_touches, own_damage, target, incoming,
                                      KNOCKDOWN_HIT)
        value = value + add
    return Expansion(chooser=chooser, time=t, candidates=cand, value=value,
                     launch=(x0, z0, h0), target=target, end=end, own_hit=own_hit,
                     own_resolved=own_resolved, own_lands=own_lands, own_damage=own_damage,
                     own_effect=own_effect, own_touches=own_touches,
                     own_cancelled=own_cancelled, incoming=incoming, caught=caught,
                     catch_time=catch_time, aim=aim, beat_meets=beat_meets)


def _guard_share(avatar: Avatar, table: ActionTable) -> float:
    """How much of its guard ``avatar`` holds (:func:`usdfight.plan.kernels.guard_share`); a
    hidden action shows its hands, not what it is, so all of it."""
    if avatar.hidden:
        return 1.0
    return kernels.guard_share(int(table.kind[avatar.action]), _GUARD)


def other_action(state: State, avatar: int) -> int:
    """Current action index of ``avatar``."""
    return state.avatars[avatar].action


def _catches(ctx: Context, state: State, chooser: int, target: int, cand: np.ndarray,
             dur: np.ndarray, x0: float, z0: float, h0: np.ndarray):
    """Whether a chaser's hand comes within :data:`CATCH_DISTANCE` of the runaway's torso axis.

    Checked at the sampled instants of each candidate that the other avatar's known motion
    covers. Returns (caught (m,), first catch time (m,), unused, unused).
    """
    table = ctx.tables[chooser]
    opp = state.avatars[target]
    opp_table = ctx.tables[target]
    t = state.avatars[chooser].end
    fractions = np.linspace(0.0, 1.0, K)
    times = t + dur[:, None] * fractions[None, :]
    covered = times <= opp.end + TIME_EPS
    if ctx.chasers[chooser] == ctx.chasers[target]:
        return np.zeros(len(cand), dtype=bool), np.full(len(cand), math.inf)
    if ctx.chasers[chooser]:
        hands = world_from(table.hands[cand], x0, z0, h0[:, None, None])
        hips, head = torso_at(ctx.poses, opp_table, opp, times)
        dist = np.minimum(segment_distance(hands[:, :, 0], hips, head),
                          segment_distance(hands[:, :, 1], hips, head))
    else:
        frac = np.minimum(np.maximum((times - opp.start) / opp_table.duration[opp.action], 0.0),
                          1.0)
        k = np.rint(frac * (K - 1)).astype(int)
        hands = to_world(opp, opp_table.hands[opp.action, k])
        seg = table.torso[cand]
        hips = world_from(seg[:, :, 0], x0, z0, h0[:, None])
        head = world_from(seg[:, :, 1], x0, z0, h0[:, None])
        dist = np.minimum(segment_distance(hands[:, :, 0], hips, head),
                          segment_distance(hands[:, :, 1], hips, head))
    hit = (dist <= CATCH_DISTANCE) & covered
    caught = hit.any(axis=1)
    first = np.where(caught, times[np.arange(len(cand)), np.argmax(hit, axis=1)], math.inf)
    return caught, first


def reaction_terms(ctx: Context, table: ActionTable) -> tuple:
    """What :func:`choose_reaction` scores, per table, measured once per context.

    Per hit strength and height, ``(3, r)`` and ``(2, r)`` gaps to each of the table's
    ``r`` reactions' own; their directions and durations.
    """
    terms = ctx.reactions.get(table)
    if terms is not None:
        return terms
    strength = table.reaction_strength.astype(int)
    height = table.reaction_height.astype(int)
    terms = (np.array([strength - s for s in range(3)]), np.array([height - h for h in range(2)]),
             np.array([table.actions[r].direction for r in table.reactions], dtype=object),
             np.array([float(table.duration[r]) for r in table.reactions]))
    ctx.reactions[table] = terms
    return terms


def choose_reaction(table: ActionTable, victim: Avatar, attacker_table: ActionTable,
                    attacker: Avatar, damage: float, point: np.ndarray,
                    victim_hips: np.ndarray, victim_head: np.ndarray, terms: tuple) -> int:
    """The hit reaction for an impact: by height (head or body), side and strength.

    Height: the impact point is above the hips' level plus two thirds of the torso; strength:
    ``damage`` against :data:`HEAVY_HIT` and :data:`KNOCKDOWN_HIT`; side: the reaction's
    direction matching where the strike arrived (victim's frame); shorter reactions win
    ties, then the lowest index, so the choice is deterministic. A step back (the table's
    recoveries) stands in for a light or heavy reaction the library lacks. ``terms`` are
    the table's :func:`reaction_terms`.
    """
    height = 0 if point[1] >= victim_hips[1] + 0.66 * (victim_head[1] - victim_hips[1]) else 1
    strength = 2 if damage >= KNOCKDOWN_HIT else 1 if damage >= HEAVY_HIT else 0
    rel_x = (point[0] - victim_hips[0]) * math.cos(victim.heading) - (
        point[2] - victim_hips[2]) * math.sin(victim.heading)
    side = "left" if rel_x > 0.05 else "right" if rel_x < -0.05 else "middle"
    best, best_score = -1, -math.inf
    strength_gap, height_gap, directions, duration = terms
    scores = ((-2.0 * np.abs(strength_gap[strength]) - 1.0 * np.abs(height_gap[height])
               + 0.5 * (directions == side)) - 0.1 * duration)
    for reaction, score in zip(table.reactions.tolist(), scores.tolist()):
        if score > best_score + 1e-12:
            best, best_score = reaction, score
    # Stepping back to recover balance counts as a reaction of strength one half.
    for recovery in table.recoveries:
        score = -2.0 * abs(0.5 - strength) - 0.1 * float(table.duration[recovery])
        if score > best_score + 1e-12:
            best, best_score = int(recovery), score
    return best


def child(ctx: Context, state: State, exp: Expansion, k: int,
          events: list | None = None) -> State:
    """The state after the chooser launches candidate ``k`` of ``exp``.

    With ``events`` a list, appends (time, kind, actor, target, action index, damage, point,
    velocity) tuples for the bout's timeline; a block's or a dodge's also carries the index of
    the attack it stopped (in the target's table) and the effectiveness applied.
    """
    c = exp.chooser
    table = ctx.tables[c]
    a = int(exp.candidates[k])
    x0, z0, h0 = exp.launch
    h0 = h0 + float(exp.aim[k])
    t = exp.time
    avatars = list(state.avatars)
    me_old = state.avatars[c]
    checkpoint = me_old.checkpoint
    points = ctx.checkpoints[c]
    if points is not None and checkpoint < len(points):
        dx, dz = yaw_apply(h0, table.delta[a, 0], table.delta[a, 1])
        if math.hypot(x0 + dx - points[checkpoint][0], z0 + dz - points[checkpoint][1]) \
                <= CHECKPOINT_RADIUS:
            checkpoint += 1
    forced_next = table.get_up if (table.actions[a].label == "knockdown" and table.get_up >= 0) \
        else -1
    pending = float(exp.own_hit[k]) if not exp.own_resolved[k] else math.inf
    covered = t + ctx.styles[c].reaction_time if me_old.reacting else me_old.covered_until
    me = Avatar(x0, z0, h0, a, t, float(exp.end[k]), hit=pending, target=exp.target,
                forced=forced_next, checkpoint=checkpoint,
                reacting=me_old.forced >= 0 and not (ctx.beats and beats.pinned(ctx, c, a, t)),
                covered_until=covered)
    if events is not None:
        events.append((t, "launch", c, -1, a, 0.0, (x0, 0.0, z0), (0.0, 0.0, 0.0)))
    target = exp.target
    if exp.own_resolved[k] and not state.caught:
        opp = avatars[target]
        point = world_from(table.effector_at_hit[a], x0, z0, h0)
        velocity = world_from(table.velocity_at_hit[a], 0.0, 0.0, h0)
        hit_time = float(exp.own_hit[k])
        if exp.own_lands[k]:
            damage = float(exp.own_damage[k])
            hips, head = torso_at(ctx.poses, ctx.tables[target], opp, hit_time)
            reaction = choose_reaction(ctx.tables[target], opp, table, me, damage, point, hips, head,
                                       reaction_terms(ctx, ctx.tables[target]))
            avatars[target] = dataclasses.replace(opp, end=hit_time, hit=math.inf,
                                                  forced=reaction)
            if events is not None:
                events.append((hit_time, "hit", c, target, a, damage, tuple(point), tuple(velocity)))
                if ctx.tables[target].actions[reaction].label == "knockdown":
                    events.append((hit_time, "knockdown", c, target, a, damage,
                                   tuple(point), tuple(velocity)))
        elif events is not None:
            kind = unlanded_kind(float(exp.own_effect[k]), bool(exp.own_touches[k]),
                                 bool(exp.own_cancelled[k]),
                                 ctx.tables[target].actions[opp.action].label)
            if kind == "miss":
                events.append((hit_time, kind, c, target, a, 0.0, tuple(point), tuple(velocity)))
            elif kind is not None:
                events.append((hit_time, kind, target, c, opp.action,
                               float(exp.own_damage[k]), tuple(point), tuple(velocity), a,
                               float(exp.own_effect[k])))
    for e, hit_time, resolved, lands, damage, effect, touches, cancelled, _ in exp.incoming:
        if not resolved[k]:
            continue
        other = avatars[e]
        otab = ctx.tables[e]
        point = world_from(otab.effector_at_hit[other.action], other.x, other.z, other.heading)
        velocity = world_from(otab.velocity_at_hit[other.action], 0.0, 0.0, other.heading)
        avatars[e] = dataclasses.replace(other, hit=math.inf)
        if lands[k]:
            hips, head = torso_at(ctx.poses, table, me, hit_time)
            reaction = choose_reaction(table, me, otab, other, float(damage[k]), point, hips, head,
                                       reaction_terms(ctx, table))
            me = dataclasses.replace(me, end=hit_time, hit=math.inf, forced=reaction)
            if events is not None:
                events.append((hit_time, "hit", e, c, other.action, float(damage[k]),
                               tuple(point), tuple(velocity)))
                if table.actions[reaction].label == "knockdown":
                    events.append((hit_time, "knockdown", e, c, other.action, float(damage[k]),
                                   tuple(point), tuple(velocity)))
        elif events is not None:
            kind = unlanded_kind(float(effect[k]), bool(touches[k]), bool(cancelled[k]),
                                 table.actions[a].label)
            if kind == "miss":
                events.append((hit_time, kind, e, c, other.action, 0.0, tuple(point),
                               tuple(velocity)))
            elif kind is not None:
                events.append((hit_time, kind, c, e, a, float(damage[k]), tuple(point),
                               tuple(velocity), other.action, float(effect[k])))
    avatars[c] = me
    uses = list(state.uses)
    uses[c] = uses[c] + (a,)
    caught = state.caught or bool(exp.caught[k])
    if exp.caught[k] and events is not None:
        chaser, runaway = (c, target) if ctx.chasers[c] else (target, c)
        events.append((float(exp.catch_time[k]), "caught", chaser, runaway, -1, 0.0,
                       (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    return State(tuple(avatars), tuple(uses), caught)


def unlanded_kind(effect: float, touches: bool, cancelled: bool, defense_label: str):
    """The event of a resolved strike that did not land: ``block``, ``dodge``, ``miss`` or None.

    A strike interrupted by an earlier hit on its attacker is no event; one the target's
    defense counters (``effect > 0``) is a dodge when the defense is one of
    :data:`DODGE_LABELS` (whether or not the body was reached) and a block when it reached
    the body; one that reached nothing is a miss; one that reached a target already in a hit
    reaction is no event (that strike neither lands nor misses).
    """
    if cancelled:
        return None
    if effect > 0 and defense_label in DODGE_LABELS:
        return "dodge"
    if not touches:
        return "miss"
    if effect > 0:
        return "block"
    return None
