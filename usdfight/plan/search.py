"""The temporal-expansion game tree (paper section 5): state, expansion, min-max and alpha-beta.

A node is the moment an avatar's action ends: that avatar chooses its next action. Plies are
therefore not alternate; whoever's action ends first chooses, possibly several times in a
row. Every expansion evaluates all the chooser's candidate actions at once, in loops over
arrays compiled by :mod:`usdfight.plan.kernels` (objective, hit tests, pruning); the recursion
only walks the chosen children.

Simultaneous ends (the rule, symmetric in the fighters): when several avatars' actions end at
the same instant, the avatar whose decision is being searched (the root) chooses first and
the others answer knowing its choice (a cautious assumption every fighter makes about the
others alike); several non-root avatars tying are taken by prim path, which only matters in
trees of three or more. In the bout, every avatar ending at that instant searches from the
same state with itself as the root, and the choices are applied together; hits between
actions launched at one instant are resolved in the second edge, with the same rule both
ways (a hit lands unless the victim's own earlier hit has interrupted the attacker), so the
order of application does not change the result.

A hit interrupts the struck avatar's action at the hit time and forces a reaction: its next
node has a single edge. Depth is counted in plies (edges, forced ones included).

Teams: any number of avatars share one tree, in at most two teams; nodes of the root's team
maximise and the others minimise, so team scores are summed. Each avatar is scored against
its nearest opponent at its node (a chaser against the runaway, the runaway against its
nearest chaser). In a chase (some avatar cannot score by hitting) attacks are plain moves and
a chaser's hand within :data:`CATCH_DISTANCE` of the runaway's torso axis catches it, which
ends the chase.

Hits are tested on the kinematic motion: a strike reaches the opponent when its effector
at the hit time is within :data:`BODY_RADIUS` of the opponent's hips-to-head axis (else it
is a ``miss``). It is stopped when the opponent is in a defense that the counter matrix says
counters it at that launch offset (a ``dodge`` for the dodging labels, a ``block`` for the
others), or by the opponent's guard (below); a stopped strike lets ``1 - effectiveness`` of
its damage through and starts no hit reaction, one that is not stopped is a ``hit``.

**The opponent model (issue 14).** With the paper's perfect information a min-max attacker
never throws a punch its opponent's best reply would block, and never one that would miss,
so its fights have no defense. Three mechanisms, measured by
``benchmarks/bench_fight_stats.py``, make defense part of the game:

- *Reaction time* (:attr:`usdfight.records.Style.reaction_time`, ``fight:reactionTime``,
  default 0.2 s: trained boxers' simple reaction times are about 0.15 to 0.25 s). A fighter
  deciding less than its reaction time after an opponent's launch has not perceived what
  that action is: it sees the body move, but not the strike coming nor the defense raised
  (:func:`perceived`). The bout searches each decision from the perceived state and plays
  the choice in the true one, so a defense launched on anticipation blocks an attack thrown
  blind into it, and a strike launched just before the defender decides lands unless the
  defender anticipated it; an attack cannot be called back once launched, and a defense
  protects over its interval whether or not the attack comes. Below the root the tree is
  searched with perfect information from that perceived state (each fighter assumes it will
  see what comes next): modelling every later chooser that has not yet perceived a launch
  as acting on its best immediate choice instead (tried, ``benchmarks/bench_fight_stats.py``
  and the section-7 starts) raised defense launches from about 1 to 3 a minute but let
  depth 4 beat depth 2 in only 6 of 10 bouts, against 8 of 10 without, and depth as
  intelligence is the paper's. With ``reaction_time`` 0 this is the paper's
  perfect-information search, which a chase always keeps.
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
on this edge gives or receives. A leaf's value is the sum over its path (Eq. 5).
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass, field

import numpy as np

from usdfight.analysis.counters import DODGE_LABELS
from usdfight.plan import kernels
from usdfight.plan.features import KIND_CODES, RANGE_CODES, ActionTable, CounterMatrix
from usdfight.plan.objective import damage_weights
from usdfight.records import Style

BODY_RADIUS = 0.25
"""Reach of a strike onto the torso-and-head capsule axis: torso half-width (about 0.18 m)
plus a fist or foot (about 0.05 m) plus slack, metres."""
CATCH_DISTANCE = 0.15
"""A chaser's hand within this distance of the runaway's torso axis catches it, metres."""
CATCH_DAMAGE = 10.0
"""Damage-equivalent of a catch (like a strong strike at 10 m/s)."""
REACH_SLACK = 0.0
"""An attack is out of reach when, at its hit time, its effector would miss the opponent's
body by more than this: zero is the paper's rule (opponent beyond the reaching distance), metres."""
APPROACH = 0.1
"""An attack out of reach is kept when it ends at least this much closer to the opponent
(where the opponent will be then) than it started: a step-in, metres."""
PENETRATION = 0.3
"""Hips closer than this at a sampled instant means the bodies penetrate, metres."""
AIM_MAX = 0.3
"""Largest turn about the launch point that aims an attack at the opponent, radians (17 deg)."""
CHECKPOINT_RADIUS = 0.75
"""A path checkpoint is passed when the hips end an action within this distance, metres."""
HEAVY_HIT = 6.0
"""Impact damage from which the reaction is heavy (stagger), metres per second."""
KNOCKDOWN_HIT = 9.0
"""Impact damage from which the reaction is a knockdown, metres per second."""
REPETITION_WINDOW = 10.0
"""Seconds over which repeated uses of an action count against it (control term)."""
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
TIME_EPS = 1e-6
"""Two instants closer than this are simultaneous, seconds."""
K = kernels.SAMPLES

_SAMPLES_AFTER_LAUNCH = np.arange(1, K)
_CHASE_SAMPLES = np.array([K // 2, K - 1])
_NO_POINT = np.zeros(0)
_NO_USES = np.zeros(0, dtype=np.int64)
_NO_MATRIX = np.zeros((1, 1))
_NO_WINDOW = np.zeros((1, 1, 2))
_NEVER_CAUGHT = np.zeros(4096, dtype=bool)
_NEVER = np.full(4096, math.inf)
"""Shared read-only ``caught`` and ``catch_time`` of expansions outside a chase."""
_NEVER_CAUGHT.flags.writeable = False
_NEVER.flags.writeable = False

ATTACK = KIND_CODES["attack"]
DEFENSE = KIND_CODES["defense"]
REACTION = KIND_CODES["reaction"]


@dataclass(frozen=True)
class Avatar:
    """One avatar's state in the tree: its current action and where it was launched."""

    x: float
    z: float
    heading: float
    """Position (floor, metres) and heading (radians) at the current action's launch."""
    action: int
    start: float
    end: float
    """Launch and end time of the current action, seconds (end may be cut short by a hit)."""
    hit: float = math.inf
    """Pending impact time of the current attack, ``inf`` when none or resolved."""
    target: int = -1
    """Avatar index the pending attack aims at."""
    forced: int = -1
    """Action forced at ``end`` (a hit reaction or a get-up), ``-1`` when free to choose."""
    checkpoint: int = 0
    """Index of the next path checkpoint."""
    reacting: bool = False
    """The current action is a forced reaction (or get-up): no strike lands until it ends,
    so a fighter who is hit recovers instead of being locked in reactions."""
    hidden: bool = False
    """Seen by the deciding fighter before it has perceived what the action is (see
    :func:`perceived`): its body moves as it does, but it neither attacks nor defends."""
    covered_until: float = -math.inf
    """After a hit reaction the fighter keeps covering up for its reaction time, while it
    takes in what the opponent is doing: strikes arriving before this time are blocked
    (seconds). Without it a strike timed to land as a reaction ends would find a fighter
    that cannot yet have seen it coming, and lock it in reactions."""

    def __getstate__(self):
        """Pickle the fields only, not the samples memo of :func:`_samples`."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


@dataclass(eq=False)
class Context:
    """What stays fixed during a bout: tables, styles, teams, counters, horizon."""

    paths: list[str]
    tables: list[ActionTable]
    styles: list[Style]
    teams: list[str]
    counters: dict[tuple[int, int], CounterMatrix]
    horizon: float
    """Bout length, seconds: nodes at or after it are leaves."""
    opponents: list[list[int]]
    """Per avatar, the avatars it fights (explicit opponents, else every other team's)."""
    checkpoints: list[np.ndarray | None]
    chase: bool = False
    """True when some avatar cannot score by hitting (a runaway): catching replaces hitting,
    and attacks are played as plain moves."""
    chasers: tuple[bool, ...] = ()
    root_uses: list[np.ndarray] = field(default_factory=list)
    """Per avatar, uses of each action in the last 10 s before the current decision."""
    beam: int | None = None
    """Plausibility beam: a node with two or more plies left below it expands only its
    ``beam`` best choices by immediate edge value (``None``: every unpruned choice)."""
    extents: dict = field(default_factory=dict)
    """Per avatar, ``(n,)`` farthest the hips get from the launch point during each action
    (metres), measured when first needed."""
    signs: dict = field(default_factory=dict)
    """Cache of :func:`_attack_signs`: per (attacker, defender, successor array) the reach
    and counter windows, filled as the search meets them."""
    bearings: dict = field(default_factory=dict)
    """Per avatar, ``(n,)`` bearing of each action's effector at impact in its start body
    frame (radians), measured when first needed."""
    reactions: dict = field(default_factory=dict)
    """Cache of :func:`reaction_terms` per action table."""
    time_offset: float = 0.0
    """Shot time of the bout's time 0, seconds: guard draws are keyed by shot time, so a
    window of a crowd solve draws what one long bout draws."""


@dataclass(frozen=True)
class State:
    """A node: every avatar's state, path uses and whether the chase is over."""

    avatars: tuple[Avatar, ...]
    uses: tuple[tuple[int, ...], ...]
    """Per avatar, actions launched inside the tree (added to the root's repetition counts)."""
    caught: bool = False


@dataclass
class Stats:
    """Search counters (reset per decision by the caller when wanted)."""

    nodes: int = 0
    """Nodes visited, killer probes (:meth:`Searcher._killer_cut`) that cut included."""
    leaves: int = 0
    candidates: int = 0
    """Choices met at fully expanded free nodes (a probe tests one choice and is not counted)."""
    free_nodes: int = 0
    """Fully expanded free nodes (not forced, not probes): ``candidates / free_nodes`` is the
    mean unpruned branching factor."""
    pruned: int = 0
    out_of_reach: int = 0
    idle_defense: int = 0
    penetrating: int = 0
    """Choices flagged by each pruning rule (a choice may be flagged by reach and by the idle
    defense rule; penetration is tested on the choices those two keep)."""


def _yaw_apply(heading, bx, bz):
    """World floor offset of body-frame (bx, bz) under ``heading`` (radians)."""
    cos, sin = np.cos(heading), np.sin(heading)
    return bx * cos + bz * sin, -bx * sin + bz * cos


def perceived(ctx: Context, state: State, chooser: int, reaction_time: float) -> State:
    """``state`` as ``chooser`` perceives it at its decision: opponents' launches of the last
    ``reaction_time`` seconds are not yet known.

    An opponent whose current action started less than ``reaction_time`` before the
    chooser's decision (``state.avatars[chooser].end``) is seen as a :attr:`Avatar.hidden`
    body: its motion is visible, but whether it attacks (its pending strike) or defends (its
    counters) is not. A forced reaction to a hit is known
    at once (the chooser saw the hit), and so is an action whose next action is forced.
    With ``reaction_time`` 0 every fighter sees everything: the paper's perfect information,
    which a chase keeps too (running is seen as it happens; nobody strikes or defends).
    """
    if reaction_time <= 0.0 or ctx.chase:
        return state
    now = state.avatars[chooser].end
    avatars = list(state.avatars)
    changed = False
    for e in ctx.opponents[chooser]:
        other = avatars[e]
        if other.reacting or other.forced >= 0 or other.hidden:
            continue
        known = other.start + reaction_time
        if now >= known - TIME_EPS:
            continue
        avatars[e] = Avatar(other.x, other.z, other.heading, other.action, other.start,
                            other.end, checkpoint=other.checkpoint, hidden=True,
                            covered_until=other.covered_until)
        changed = True
    if not changed:
        return state
    return State(tuple(avatars), state.uses, state.caught)


def position_at(table: ActionTable, avatar: Avatar, time) -> tuple:
    """World hips (x, z) and heading of ``avatar`` at ``time`` (scalar or array, seconds).

    Past its (possibly cut) end the avatar stays where the end left it.
    """
    a = avatar.action
    if isinstance(time, float):
        frac = min(max((min(time, avatar.end) - avatar.start) / table.duration[a], 0.0), 1.0)
        bx, bz = table.hips_path[a, round(frac * (K - 1))]
        cos, sin = math.cos(avatar.heading), math.sin(avatar.heading)
        return (avatar.x + bx * cos + bz * sin, avatar.z - bx * sin + bz * cos,
                avatar.heading + table.turn[a] * frac)
    frac = _fraction(table, avatar, time)
    k = np.rint(frac * (K - 1)).astype(int)
    px, pz, _, _ = _samples(table, avatar)
    return px[k], pz[k], avatar.heading + table.turn[a] * frac


def _end_pose(table: ActionTable, avatar: Avatar) -> tuple:
    """:func:`position_at` the avatar's (possibly cut) end, kept on the immutable avatar."""
    memo = avatar.__dict__.get("_end_pose")
    if memo is not None and memo[0] is table:
        return memo[1]
    pose = position_at(table, avatar, avatar.end)
    object.__setattr__(avatar, "_end_pose", (table, pose))
    return pose


def _fraction(table: ActionTable, avatar: Avatar, time: np.ndarray) -> np.ndarray:
    """Share of ``avatar``'s current action played at ``time`` (clamped to its cut end)."""
    t = np.minimum(time, avatar.end)
    return np.minimum(np.maximum((t - avatar.start) / table.duration[avatar.action], 0.0), 1.0)


def _samples(table: ActionTable, avatar: Avatar) -> tuple:
    """World hips x and z ``(K,)``, hips-and-head ``(K, 2, 3)`` and hips ``(2, K)`` of
    ``avatar``'s action.

    At its sampled instants; computed once per avatar (an avatar state is immutable and
    shared by every node below the edge that made it) and kept on the object.
    """
    memo = avatar.__dict__.get("_samples")
    if memo is not None and memo[0] is table:
        return memo[1]
    a = avatar.action
    hips, world = kernels.avatar_samples(table.hips_path[a], table.torso[a], avatar.x, avatar.z,
                                         avatar.heading)
    samples = (hips[0], hips[1], world, hips)
    object.__setattr__(avatar, "_samples", (table, samples))
    return samples


def torso_at(table: ActionTable, avatar: Avatar, time) -> tuple[np.ndarray, np.ndarray]:
    """World hips and head ``(..., 3)`` of ``avatar`` at ``time`` (seconds)."""
    k = np.rint(_fraction(table, avatar, time) * (K - 1)).astype(int)
    world = _samples(table, avatar)[2]
    return world[k, 0], world[k, 1]


def _to_world(avatar: Avatar, body: np.ndarray, heading=None, x=None, z=None) -> np.ndarray:
    """World points ``(..., 3)`` of body-frame points launched from ``avatar`` (or given pose)."""
    h = avatar.heading if heading is None else heading
    x0 = avatar.x if x is None else x
    z0 = avatar.z if z is None else z
    return _world_from(body, x0, z0, h)


def segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance ``(...)`` from points to segments a-b, all ``(..., 3)`` metres."""
    ab = b - a
    ap = point - a
    if ap.shape != ab.shape:
        ap, ab = np.broadcast_arrays(ap, ab)
    t = np.einsum("...i,...i->...", ap, ab) / np.maximum(np.einsum("...i,...i->...", ab, ab),
                                                         1e-12)
    off = ap - np.minimum(np.maximum(t, 0.0), 1.0)[..., None] * ab
    return np.sqrt(np.einsum("...i,...i->...", off, off))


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
    x0, z0, h0 = _end_pose(table, me)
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
    opp = state.avatars[target]
    opp_table = ctx.tables[target]
    _, _, opp_torso, opp_hips = _samples(opp_table, opp)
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
        keep = np.ones(m, dtype=bool)
        if not ctx.chase:
            # Out of reach: at its hit time the effector would miss the opponent's body (where
            # its known motion, or its last pose, puts it) by more than the slack, unless it
            # is a step-in (in a real take most forward moves are attacks), or nothing else
            # leaves this pose node (a sparse graph of a real take): the attacks that do
            # are the way on, swung as plain moves.
            flagged, count = kernels.out_of_reach(
                cand, table.end_node, int(table.end_node[me.action]), x0, z0, geo, striking,
                BODY_RADIUS, REACH_SLACK, APPROACH, keep)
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
        kept = int(np.count_nonzero(keep))
        if probe and kept < m:
            return None
        if stats is not None:
            stats.penetrating += int(np.count_nonzero(close))
            stats.candidates += m
            stats.free_nodes += 1
        if 0 < kept < m:
            if stats is not None:
                stats.pruned += m - kept
            sel = np.flatnonzero(keep)
            cand, geo, striking = cand[sel], geo[:, sel], striking[sel]
            m = kept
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
        matrix_w, opp.action, countered, BODY_RADIUS, TIME_EPS, table.guard_cover,
        opp_table.hand_height[opp.action],
        _guard_share(opp, opp_table), _GUARD, draw)
    own_hit, own_damage, own_effect, own_expected = own
    own_resolved, own_lands, own_touches = own_flags
    # (ii) enemies' pending attacks against the chooser's candidates.
    incoming = []
    for e in ctx.opponents[chooser]:
        other = state.avatars[e]
        if other.target != chooser or not (t - TIME_EPS <= other.hit < math.inf):
            continue
        otab = ctx.tables[e]
        fist = _world_from(otab.effector_at_hit[other.action], other.x, other.z, other.heading)
        matrix = ctx.counters.get((e, chooser))
        matrix_e, matrix_w = (matrix.effectiveness, matrix.window) if matrix is not None \
            else (_NO_MATRIX, _NO_WINDOW)
        draw = 0.5 if outcome_seed is None else outcome_draw(
            outcome_seed, ctx.paths[e], ctx.paths[chooser], ctx.time_offset + float(other.hit))
        (damage, effect, expected), (resolved, lands, touches) = kernels.incoming_hit(
            cand, geo, t, x0, z0, table.torso, fist, other.hit, not state.caught, me.forced < 0,
            t + style.reaction_time if me.reacting else me.covered_until,
            matrix_e, matrix_w, other.action, matrix is not None, t - other.start,
            float(otab.impact_speed[other.action]), BODY_RADIUS, TIME_EPS,
            float(otab.guard_cover[other.action]), table.hand_height, table.kind, _GUARD, draw)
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
    return Expansion(chooser=chooser, time=t, candidates=cand, value=value,
                     launch=(x0, z0, h0), target=target, end=end, own_hit=own_hit,
                     own_resolved=own_resolved, own_lands=own_lands, own_damage=own_damage,
                     own_effect=own_effect, own_touches=own_touches,
                     own_cancelled=own_cancelled, incoming=incoming, caught=caught,
                     catch_time=catch_time, aim=aim)


def _guard_share(avatar: Avatar, table: ActionTable) -> float:
    """How much of its guard ``avatar`` holds in its action: none in a hit reaction (it covers
    up instead), :data:`GUARD_WHILE_ATTACKING` in an attack, else all of it (a hidden action
    shows its hands, not what it is)."""
    if avatar.hidden:
        return 1.0
    kind = int(table.kind[avatar.action])
    if kind == REACTION:
        return 0.0
    return GUARD_WHILE_ATTACKING if kind == ATTACK else 1.0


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
        ex, ez, _ = _end_pose(ctx.tables[e], other)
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
    on the context per successor array, which the action table shares between actions
    ending in one pose node.
    """
    table = ctx.tables[attacker]
    following = table.successors[current]
    key = (attacker, defender, id(following))
    hit = ctx.signs.get(key)
    if hit is not None and hit[0] is following:
        return hit[1]
    attacks = following[table.kind[following] == ATTACK]
    signs = None
    if len(attacks):
        reach = float(np.max(np.hypot(table.effector_at_hit[attacks, 0],
                                      table.effector_at_hit[attacks, 2]))) + BODY_RADIUS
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
    ctx.signs[key] = (following, signs)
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
        hips = _samples(otab, avatar)[3]
        now = (min(t, avatar.end) - avatar.start) / otab.duration[avatar.action]
        first = math.floor(min(max(now, 0.0), 1.0) * (K - 1))
        kernels.penetrating(cand, tested, table.hips_path, extent, geo, t, x0, z0, samples, hips,
                            first, avatar.start, avatar.end, float(otab.duration[avatar.action]),
                            PENETRATION, close)
    return close


def other_action(state: State, avatar: int) -> int:
    """Current action index of ``avatar``."""
    return state.avatars[avatar].action


def _world_from(body: np.ndarray, x: float, z: float, heading: float) -> np.ndarray:
    """World points ``(..., 3)`` of body-frame points ``(..., 3)`` at a launch pose."""
    wx, wz = _yaw_apply(heading, body[..., 0], body[..., 2])
    out = np.empty(wx.shape + (3,))
    out[..., 0] = x + wx
    out[..., 1] = body[..., 1]
    out[..., 2] = z + wz
    return out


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
        hands = _world_from(table.hands[cand], x0, z0, h0[:, None, None])
        hips, head = torso_at(opp_table, opp, times)
        dist = np.minimum(segment_distance(hands[:, :, 0], hips, head),
                          segment_distance(hands[:, :, 1], hips, head))
    else:
        frac = np.minimum(np.maximum((times - opp.start) / opp_table.duration[opp.action], 0.0),
                          1.0)
        k = np.rint(frac * (K - 1)).astype(int)
        hands = _to_world(opp, opp_table.hands[opp.action, k])
        seg = table.torso[cand]
        hips = _world_from(seg[:, :, 0], x0, z0, h0[:, None])
        head = _world_from(seg[:, :, 1], x0, z0, h0[:, None])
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
    memo = ctx.reactions.get(id(table))
    if memo is not None and memo[0] is table:
        return memo[1]
    strength = table.reaction_strength.astype(int)
    height = table.reaction_height.astype(int)
    terms = (np.array([strength - s for s in range(3)]), np.array([height - h for h in range(2)]),
             np.array([table.actions[r].direction for r in table.reactions], dtype=object),
             np.array([float(table.duration[r]) for r in table.reactions]))
    ctx.reactions[id(table)] = (table, terms)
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
        dx, dz = _yaw_apply(h0, table.delta[a, 0], table.delta[a, 1])
        if math.hypot(x0 + dx - points[checkpoint][0], z0 + dz - points[checkpoint][1]) \
                <= CHECKPOINT_RADIUS:
            checkpoint += 1
    forced_next = table.get_up if (table.actions[a].label == "knockdown" and table.get_up >= 0) \
        else -1
    pending = float(exp.own_hit[k]) if not exp.own_resolved[k] else math.inf
    covered = t + ctx.styles[c].reaction_time if me_old.reacting else me_old.covered_until
    me = Avatar(x0, z0, h0, a, t, float(exp.end[k]), hit=pending, target=exp.target,
                forced=forced_next, checkpoint=checkpoint, reacting=me_old.forced >= 0,
                covered_until=covered)
    if events is not None:
        events.append((t, "launch", c, -1, a, 0.0, (x0, 0.0, z0), (0.0, 0.0, 0.0)))
    target = exp.target
    if exp.own_resolved[k] and not state.caught:
        opp = avatars[target]
        point = _world_from(table.effector_at_hit[a], x0, z0, h0)
        velocity = _world_from(table.velocity_at_hit[a], 0.0, 0.0, h0)
        hit_time = float(exp.own_hit[k])
        if exp.own_lands[k]:
            damage = float(exp.own_damage[k])
            hips, head = torso_at(ctx.tables[target], opp, hit_time)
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
        point = _world_from(otab.effector_at_hit[other.action], other.x, other.z, other.heading)
        velocity = _world_from(otab.velocity_at_hit[other.action], 0.0, 0.0, other.heading)
        avatars[e] = dataclasses.replace(other, hit=math.inf)
        if lands[k]:
            hips, head = torso_at(table, me, hit_time)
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


def next_chooser(ctx: Context, state: State, root: int) -> int:
    """Who chooses next: the earliest end; ties go to the root, then by prim path."""
    ends = [a.end for a in state.avatars]
    first = min(ends)
    tied = [i for i, e in enumerate(ends) if e <= first + TIME_EPS]
    if len(tied) == 1:
        return tied[0]
    if root in tied:
        return root
    return min(tied, key=lambda i: ctx.paths[i])


def is_terminal(ctx: Context, state: State) -> bool:
    """A node past the horizon, or after a catch, has no children."""
    return state.caught or min(a.end for a in state.avatars) >= ctx.horizon - TIME_EPS


def expanded_children(ctx: Context, exp: Expansion, values: np.ndarray, maximising: bool,
                      depth: int) -> np.ndarray:
    """Indices of the children a node expands, best first by their path value.

    With ``ctx.beam`` set and ``depth >= 2`` plies left, only the ``beam`` best are kept
    (ties to the lower action index), so every algorithm searches the very same tree.
    """
    order = np.argsort(-values if maximising else values, kind="stable")
    if ctx.beam is not None and depth >= 2 and len(order) > ctx.beam:
        order = order[:ctx.beam]
    return order


class Searcher:
    """Min-max and alpha-beta over the temporal-expansion tree of one decision."""

    def __init__(self, ctx: Context, root: int, prune: bool = True, killers: bool = True):
        self.ctx = ctx
        self.root = root
        self.prune = prune
        self.stats = Stats()
        self.killers: dict | None = {} if killers else None
        """The killer heuristic (``None`` turns it off): per chooser, its best reply at the
        last node one ply above the leaves searched (:meth:`_killer_cut`), and per (chooser,
        plies left), its best choice at the last such node (:meth:`_killer_first`)."""

    def _maximising(self, chooser: int) -> bool:
        return self.ctx.teams[chooser] == self.ctx.teams[self.root]

    def minimax(self, state: State, depth: int, path: float = 0.0) -> float:
        """Plain min-max value of ``state`` searched ``depth`` plies (the reference)."""
        if depth == 0 or is_terminal(self.ctx, state):
            self.stats.leaves += 1
            return path
        chooser = next_chooser(self.ctx, state, self.root)
        exp = expand(self.ctx, state, chooser, self.root, stats=self.stats, prune=self.prune)
        self.stats.nodes += 1
        maximising = self._maximising(chooser)
        kept = np.sort(expanded_children(self.ctx, exp, path + exp.value, maximising, depth))
        values = [self.minimax(child(self.ctx, state, exp, int(k)), depth - 1,
                               float(path + exp.value[k])) for k in kept]
        return max(values) if maximising else min(values)

    def alphabeta(self, state: State, depth: int, alpha: float, beta: float,
                  path: float = 0.0, exp: Expansion | None = None) -> float:
        """Fail-soft alpha-beta value of ``state`` (children ordered by their edge value).

        At the last ply the children's values are the path plus their edge values, already
        known from the expansion; the leaves counted are those a sequential alpha-beta in that
        order visits (up to and including the first cut-off). ``exp`` is the node's expansion
        when the caller already made it.
        """
        if depth == 0 or is_terminal(self.ctx, state):
            self.stats.leaves += 1
            return path
        chooser = next_chooser(self.ctx, state, self.root)
        maximising = self._maximising(chooser)
        if exp is None:
            if depth == 1:
                cut = self._killer_cut(state, chooser, maximising, alpha, beta, path)
                if cut is not None:
                    return cut
            exp = expand(self.ctx, state, chooser, self.root, stats=self.stats, prune=self.prune)
            self.stats.nodes += 1
        values = path + exp.value
        if depth == 1:
            # The best child (ties to the lower index, as the ordering has them) is the one
            # visited first: it alone cuts off when any does.
            first = int(np.argmax(values) if maximising else np.argmin(values))
            best = float(values[first])
            cuts = best >= beta if maximising else best <= alpha
            self.stats.leaves += 1 if cuts else len(values)
            if self.killers is not None:
                self.killers[chooser] = int(exp.candidates[first])
            return best
        order = expanded_children(self.ctx, exp, values, maximising, depth)
        order = self._killer_first(chooser, depth, exp, order)
        best = -math.inf if maximising else math.inf
        best_k = int(order[0])
        for k in order:
            v = self.alphabeta(child(self.ctx, state, exp, int(k)), depth - 1, alpha, beta,
                               float(values[k]))
            if (v > best) if maximising else (v < best):
                best, best_k = v, int(k)
            if maximising:
                alpha = max(alpha, best)
            else:
                beta = min(beta, best)
            if alpha >= beta:
                break
        if self.killers is not None:
            self.killers[(chooser, depth)] = int(exp.candidates[best_k])
        return best

    def _killer_first(self, chooser: int, depth: int, exp: Expansion,
                      order: np.ndarray) -> np.ndarray:
        """``order`` with the chooser's best choice at the last node of this depth first.

        The move ordering of the killer heuristic: the beam (the set searched) is unchanged,
        only the order in which alpha-beta visits it.
        """
        if self.killers is None:
            return order
        killer = self.killers.get((chooser, depth))
        if killer is None:
            return order
        at = np.flatnonzero(exp.candidates[order] == killer)
        if not len(at) or at[0] == 0:
            return order
        return np.concatenate([order[at[:1]], np.delete(order, at[0])])

    def _killer_cut(self, state: State, chooser: int, maximising: bool, alpha: float,
                    beta: float, path: float) -> float | None:
        """A cut-off proven by one choice at a node one ply above the leaves, else ``None``.

        The chooser's best reply at the last such node searched (its killer) is tried alone
        first: when it is one of the node's unpruned choices (the pruning rules pass it on
        its own) and its value already reaches the bound (``beta`` at a maximising node,
        ``alpha`` at a minimising one), the node fails high or low with that value, a valid
        fail-soft bound, without evaluating its other choices.
        """
        if self.killers is None:
            return None
        killer = self.killers.get(chooser)
        bound = beta if maximising else alpha
        me = state.avatars[chooser]
        if killer is None or me.forced >= 0 or not math.isfinite(bound):
            return None
        if not np.any(self.ctx.tables[chooser].successors[me.action] == killer):
            return None
        probe = expand(self.ctx, state, chooser, self.root, candidates=np.array([killer]),
                       prune=self.prune, probe=True)
        if probe is None:
            return None
        value = float(path + probe.value[0])
        if (value >= beta) if maximising else (value <= alpha):
            self.stats.nodes += 1
            self.stats.leaves += 1
            return value
        return None

    def root_values(self, state: State, depth: int, exact: bool, use_alphabeta: bool = True):
        """(expansion, values) of the root's choices; ``exact`` searches each in a full window.

        Without ``exact`` the values of choices other than the best are bounds, but the best
        and its value are exact; ties go to the lowest action index.
        """
        exp = expand(self.ctx, state, self.root, self.root, stats=self.stats, prune=self.prune)
        self.stats.nodes += 1
        values = exp.value.copy()
        if depth <= 1:
            self.stats.leaves += len(values)
            return exp, values
        order = expanded_children(self.ctx, exp, values, True, depth)
        best = -math.inf
        out = np.full(len(values), -math.inf)
        if not use_alphabeta:
            for k in np.sort(order):
                out[k] = self.minimax(child(self.ctx, state, exp, int(k)), depth - 1,
                                      float(values[k]))
            return exp, out
        # Root ordering by a one-ply look-ahead: each kept choice's node is expanded once
        # (alpha-beta expands it anyway and reuses it) and the choices are searched in the
        # order of their value after the best immediate reply.
        subs, looks, estimates = [], [], []
        for k in order:
            sub = child(self.ctx, state, exp, int(k))
            look = None
            estimate = float(values[k])
            if not is_terminal(self.ctx, sub):
                chooser = next_chooser(self.ctx, sub, self.root)
                look = expand(self.ctx, sub, chooser, self.root, stats=self.stats,
                              prune=self.prune)
                self.stats.nodes += 1
                replies = estimate + look.value
                estimate = float(replies.max() if self._maximising(chooser) else replies.min())
            subs.append(sub)
            looks.append(look)
            estimates.append(estimate)
        for i in np.argsort(-np.array(estimates), kind="stable"):
            k = order[i]
            if exact:
                v = self.alphabeta(subs[i], depth - 1, -math.inf, math.inf, float(values[k]),
                                   looks[i])
            else:
                # Open just below the best so far, so a tie is resolved exactly.
                alpha = best - 1e-9 * max(1.0, abs(best)) if best > -math.inf else -math.inf
                v = self.alphabeta(subs[i], depth - 1, alpha, math.inf, float(values[k]),
                                   looks[i])
            out[k] = v
            best = max(best, v)
        return exp, out


    def tree(self, state: State, depth: int, path: float = 0.0):
        """The whole searched tree: a leaf is its value, a node ``(maximising, children, value)``."""
        if depth == 0 or is_terminal(self.ctx, state):
            return path
        chooser = next_chooser(self.ctx, state, self.root)
        exp = expand(self.ctx, state, chooser, self.root, stats=self.stats, prune=self.prune)
        maximising = self._maximising(chooser)
        values = path + exp.value
        if depth == 1:
            children = [float(v) for v in values]
        else:
            kept = np.sort(expanded_children(self.ctx, exp, values, maximising, depth))
            children = [self.tree(child(self.ctx, state, exp, int(k)), depth - 1,
                                  float(values[k])) for k in kept]
        scores = [c if isinstance(c, float) else c[2] for c in children]
        return (maximising, children, max(scores) if maximising else min(scores))


def tree_value(node) -> float:
    """Min-max value of a node of :meth:`Searcher.tree`."""
    return node if isinstance(node, float) else node[2]


def _prove_at_least(node, v: float) -> float:
    if isinstance(node, float):
        return 1.0 if node >= v else math.inf
    maximising, children, _ = node
    if maximising:
        return min(_prove_at_least(c, v) for c in children)
    return sum(_prove_at_least(c, v) for c in children)


def _prove_at_most(node, v: float) -> float:
    if isinstance(node, float):
        return 1.0 if node <= v else math.inf
    maximising, children, _ = node
    if maximising:
        return sum(_prove_at_most(c, v) for c in children)
    return min(_prove_at_most(c, v) for c in children)


def critical_leaves(node) -> float:
    """Fewest leaves any alpha-beta order must visit to prove ``node``'s exact value.

    Computed from the true values (Knuth and Moore's minimal tree): at a max node one child
    proven exactly at the node's value and every other child proven at most that value; at a
    min node symmetrically; a leaf costs one.
    """
    if isinstance(node, float):
        return 1.0
    maximising, children, v = node
    bound = _prove_at_most if maximising else _prove_at_least
    others = [bound(c, v) for c in children]
    total = sum(others)
    best = math.inf
    for i, c in enumerate(children):
        if tree_value(c) == v:
            best = min(best, critical_leaves(c) + total - others[i])
    return best


def best_index(exp: Expansion, values: np.ndarray) -> int:
    """Index of the best root choice: highest value, ties to the lowest action index."""
    top = values.max()
    tied = np.flatnonzero(values >= top)
    return int(tied[np.argmin(exp.candidates[tied])])
