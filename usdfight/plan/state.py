"""The nodes of the temporal-expansion game tree: avatars, states, the bout's fixed context.

A node of the tree (:mod:`usdfight.plan.search`) is a :class:`State`: every avatar's
current action, where it was launched and what it has pending (:class:`Avatar`). Avatar
states are immutable and shared by every node below the edge that made them. The
:class:`Context` holds what stays fixed during a bout. The geometry helpers here (where an
avatar is during its action, its torso axis, body-frame points in the world) are shared by
the expansion (:mod:`usdfight.plan.expansion`), the pruning rules
(:mod:`usdfight.plan.pruning`) and the bout (:mod:`usdfight.plan.bout`).

**Reaction time**, the first mechanism of the opponent model (issue 14; why the model is
needed, and its other two mechanisms, the guard and covering up, are described in
:mod:`usdfight.plan.expansion`): :attr:`usdfight.records.Style.reaction_time`,
``fight:reactionTime``, default 0.2 s (trained boxers' simple reaction times are about 0.15
to 0.25 s). A fighter deciding less than its reaction time after an opponent's launch has
not perceived what that action is: it sees the body move, but not the strike coming nor the
defense raised (:func:`perceived`). The bout searches each decision from the perceived
state and plays the choice in the true one, so a defense launched on anticipation blocks an
attack thrown blind into it, and a strike launched just before the defender decides lands
unless the defender anticipated it; an attack cannot be called back once launched, and a
defense protects over its interval whether or not the attack comes. Below the root the tree
is searched with perfect information from that perceived state (each fighter assumes it
will see what comes next): modelling every later chooser that has not yet perceived a
launch as acting on its best immediate choice instead (tried,
``benchmarks/bench_fight_stats.py`` and the section-7 starts) raised defense launches from
about 1 to 3 a minute but let depth 4 beat depth 2 in only 6 of 10 bouts, against 8 of 10
without, and depth as intelligence is the paper's. With ``reaction_time`` 0 this is the
paper's perfect-information search, which a chase always keeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usdfight.plan import kernels
from usdfight.plan.features import KIND_CODES, ActionTable, CounterMatrix
from usdfight.records import Style

BODY_RADIUS = 0.25
"""Reach of a strike onto the torso-and-head capsule axis: torso half-width (about 0.18 m)
plus a fist or foot (about 0.05 m) plus slack, metres, for a capture's own body; a fighter
retargeted onto a character is struck within this times its
:attr:`~usdfight.plan.features.ActionTable.body_scale`."""
REPETITION_WINDOW = 10.0
"""Seconds over which repeated uses of an action count against it (control term)."""
TIME_EPS = 1e-6
"""Two instants closer than this are simultaneous, seconds."""
K = kernels.SAMPLES
MEMO_ENTRIES = 4096
"""Avatar states a :class:`PoseMemo` keeps before it starts afresh."""

ATTACK = KIND_CODES["attack"]
DEFENSE = KIND_CODES["defense"]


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


class PoseMemo:
    """What the search measures of avatar states, measured once per state.

    An avatar state is immutable and shared by every node below the edge that made it, and
    most expansions read the same opponent state again: its action's sampled positions
    (:func:`action_samples`) and its end pose (:func:`position_at` its end) are computed the
    first time a node needs them and kept here, one memo per bout (:attr:`Context.poses`).
    An entry is keyed by the avatar object's identity and holds that avatar, so the
    identity is not reused while the entry lives, and the action table it was measured
    with. Past :data:`MEMO_ENTRIES` states the memo starts afresh (the search is depth
    first: the states it meets again are those of the current path and its siblings).
    """

    __slots__ = ("_end_poses", "_samples")

    def __init__(self):
        self._samples: dict[int, tuple] = {}
        self._end_poses: dict[int, tuple] = {}

    def samples(self, table: ActionTable, avatar: Avatar) -> tuple:
        """:func:`action_samples` of ``avatar`` with ``table``."""
        entry = self._samples.get(id(avatar))
        if entry is not None and entry[0] is avatar and entry[1] is table:
            return entry[2]
        samples = action_samples(table, avatar)
        if len(self._samples) >= MEMO_ENTRIES:
            self._samples.clear()
        self._samples[id(avatar)] = (avatar, table, samples)
        return samples

    def end_pose(self, table: ActionTable, avatar: Avatar) -> tuple:
        """World hips (x, z) and heading of ``avatar`` at its (possibly cut) end."""
        entry = self._end_poses.get(id(avatar))
        if entry is not None and entry[0] is avatar and entry[1] is table:
            return entry[2]
        pose = position_at(table, avatar, avatar.end)
        if len(self._end_poses) >= MEMO_ENTRIES:
            self._end_poses.clear()
        self._end_poses[id(avatar)] = (avatar, table, pose)
        return pose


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
    """Cache of :func:`usdfight.plan.pruning._attack_signs`: per (attacker, defender,
    attacker's successor set index) the reach and counter windows, filled as the search meets
    them."""
    bearings: dict = field(default_factory=dict)
    """Per avatar, ``(n,)`` bearing of each action's effector at impact in its start body
    frame (radians), measured when first needed."""
    reactions: dict = field(default_factory=dict)
    """Cache of :func:`usdfight.plan.expansion.reaction_terms`, keyed by the action table
    object itself (tables compare and hash by identity)."""
    time_offset: float = 0.0
    """Shot time of the bout's time 0, seconds: guard draws are keyed by shot time, so a
    window of a crowd solve draws what one long bout draws."""
    poses: PoseMemo = field(default_factory=PoseMemo)
    """Sampled positions and end poses of the avatar states the search meets."""
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, K)))
    """``(k, 2, K)`` floor positions (x, z rows, one column per sample, metres) of bodies
    outside the bout that its fighters must not walk into: in a crowd, the fighters of
    other groups near this one, where they stand at the window's start (their motion in
    the window is planned in parallel, unknown here). See
    :data:`usdfight.plan.pruning.OBSTACLE_CLEARANCE`."""
    beats: list = field(default_factory=list)
    """The director's beats of the bout (:class:`usdfight.plan.beats.PlanBeat`); empty: the
    search is exactly the beat-free one."""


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


def yaw_apply(heading, bx, bz):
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
    px, pz, _, _ = action_samples(table, avatar)
    return px[k], pz[k], avatar.heading + table.turn[a] * frac


def _fraction(table: ActionTable, avatar: Avatar, time: np.ndarray) -> np.ndarray:
    """Share of ``avatar``'s current action played at ``time`` (clamped to its cut end)."""
    t = np.minimum(time, avatar.end)
    return np.minimum(np.maximum((t - avatar.start) / table.duration[avatar.action], 0.0), 1.0)


def action_samples(table: ActionTable, avatar: Avatar) -> tuple:
    """World hips x and z ``(K,)``, hips-and-head ``(K, 2, 3)`` and hips ``(2, K)`` of
    ``avatar``'s action at its sampled instants, metres.

    The search reads them through the context's :class:`PoseMemo`, which computes them once
    per avatar state.
    """
    a = avatar.action
    hips, world = kernels.avatar_samples(table.hips_path[a], table.torso[a], avatar.x, avatar.z,
                                         avatar.heading)
    return (hips[0], hips[1], world, hips)


def torso_at(poses: PoseMemo, table: ActionTable, avatar: Avatar,
             time) -> tuple[np.ndarray, np.ndarray]:
    """World hips and head ``(..., 3)`` of ``avatar`` at ``time`` (seconds)."""
    k = np.rint(_fraction(table, avatar, time) * (K - 1)).astype(int)
    world = poses.samples(table, avatar)[2]
    return world[k, 0], world[k, 1]


def to_world(avatar: Avatar, body: np.ndarray, heading=None, x=None, z=None) -> np.ndarray:
    """World points ``(..., 3)`` of body-frame points launched from ``avatar`` (or given pose)."""
    h = avatar.heading if heading is None else heading
    x0 = avatar.x if x is None else x
    z0 = avatar.z if z is None else z
    return world_from(body, x0, z0, h)


def world_from(body: np.ndarray, x: float, z: float, heading: float) -> np.ndarray:
    """World points ``(..., 3)`` of body-frame points ``(..., 3)`` at a launch pose."""
    wx, wz = yaw_apply(heading, body[..., 0], body[..., 2])
    out = np.empty(wx.shape + (3,))
    out[..., 0] = x + wx
    out[..., 1] = body[..., 1]
    out[..., 2] = z + wz
    return out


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
