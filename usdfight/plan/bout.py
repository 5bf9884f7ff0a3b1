"""A whole bout: decisions in time order, hit resolution, events, synthesis and summaries.

:func:`solve_bout` is the planner's entry point. At every instant some avatars' actions end,
each of them searches the temporal-expansion tree from the same state with itself at the
root (its own style depth), picks a choice (deterministically, or with its style's
temperature, see :func:`select`), and the choices are applied together (see
:mod:`usdfight.plan.search` for why that order-free application is symmetric). Forced hit
reactions are launched without a search. The chosen timelines are then played from the
library clips (:mod:`usdfight.plan.synthesis`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import logging
import math
import zlib
from collections import Counter as Tally

import numpy as np

from usdfight.errors import BadInput, EmptyLibrary, SearchTooLarge
from usdfight.motion.skeleton import fk
from usdfight.plan.beats import (
    action_labels,
    apply_pins,
    beat_event,
    is_met_by,
    open_beats,
    outcomes,
    plan_beats,
    root_filter,
)
from usdfight.plan.cache import PlannerCache
from usdfight.plan.expansion import child, expand
from usdfight.plan.features import ActionTable
from usdfight.plan.search import Searcher
from usdfight.plan.state import (
    REPETITION_WINDOW,
    TIME_EPS,
    Avatar,
    Context,
    K,
    State,
    Stats,
    perceived,
    position_at,
)
from usdfight.plan.synthesis import Segment, synthesize
from usdfight.records import (
    BoutResult,
    EndState,
    Event,
    Fighter,
    FighterMotion,
    FighterSummary,
    Launch,
    MotionLibrary,
)
from usdfight.rules import MAX_SEARCH_DEPTH as MAX_DEPTH
from usdfight.rules import check_start_separation, eligibility

log = logging.getLogger(__name__)

DEFAULT_BEAM = 10
"""Default plausibility beam (choices expanded per node with two or more plies below it):
full width costs ``b ** (depth / 2)`` expansions of ``b`` choices each, and a paper-sized
library has ``b`` of several hundred, so depth 4 is out of reach without it."""


@contextlib.contextmanager
def _without_cyclic_gc():
    """Pause Python's cyclic garbage collector around one search.

    A search allocates hundreds of thousands of short-lived states that reference counting
    frees (they form no cycles); the collector would otherwise walk the whole heap again and
    again (a quarter of the CPU of a depth-4 bout once large libraries and earlier results
    are in memory, ``benchmarks/bench_plan.py``).
    """
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def _validate(fighters: list[Fighter], libraries: dict[str, MotionLibrary], frame_count: int,
              fps: float) -> None:
    """Raise a one-line error for input the planner cannot use."""
    if frame_count <= 0:
        raise BadInput(f"frame range is empty ({frame_count} frames); give a range with the "
                       "last frame after the first")
    if not fps > 0:
        raise BadInput(f"frame rate {fps} is not positive; set timeCodesPerSecond on the shot")
    if len(fighters) < 2:
        raise BadInput("a bout needs at least two fighters; add a FightAvatarAPI prim")
    teams = {f.team for f in fighters}
    if len(teams) > 2:
        raise BadInput(f"{fighters[0].path}: at most two teams fight in one bout, found "
                       f"{sorted(teams)}; regroup the fighters")
    for fighter in fighters:
        if fighter.library not in libraries:
            raise BadInput(f"{fighter.path}: motion library {fighter.library!r} was not loaded; "
                           "fix fight:library")
        depth = fighter.style.depth
        if depth < 1:
            raise BadInput(f"{fighter.path}: style {fighter.style.name!r} has search depth "
                           f"{depth}; use 1 to {MAX_DEPTH}")
        if depth > MAX_DEPTH:
            raise SearchTooLarge(f"{fighter.path}: style {fighter.style.name!r} asks for depth "
                                 f"{depth}; the planner searches at most {MAX_DEPTH} plies")
    check_start_separation(fighters)


def _start_avatar(table: ActionTable, fighter: Fighter) -> Avatar:
    """A virtual action ending at time 0 exactly at the fighter's start position and heading.

    It is the choosable action with the most successors (a guard, in a boxing graph), so the
    first choice is as free as the graph allows.
    """
    choosable = [i for i in range(table.size) if table.kind[i] != 3]
    action = max(choosable, key=lambda i: (len(table.successors[i]), -i))
    end_x, end_z = table.hips_path[action, -1]
    heading = fighter.heading - table.turn[action]
    cos, sin = math.cos(heading), math.sin(heading)
    x = fighter.position[0] - (end_x * cos + end_z * sin)
    z = fighter.position[1] - (-end_x * sin + end_z * cos)
    duration = float(table.duration[action])
    return Avatar(x, z, heading, action, -duration, 0.0)


def _action_index(table: ActionTable, name: str, library: str, fighter: Fighter) -> int:
    """Index in ``table`` of the action called ``name`` from ``library``."""
    for i, (key, _) in enumerate(table.sources):
        if key == library and table.actions[i].name == name:
            return i
    raise BadInput(f"{fighter.path}: initial state names action {name!r} of library "
                   f"{library!r}, which the fighter's libraries lack; solve the window again")


def _continued_avatar(table: ActionTable, fighter: Fighter, initial: EndState,
                      paths: list[str]) -> Avatar:
    """The avatar of a fighter continuing an action in progress (see :func:`solve_bout`).

    The fighter's position and heading are where its hips are now, ``initial.elapsed``
    seconds into the action; the launch pose is backed out with the same sampled hips path
    the search reads (:func:`usdfight.plan.state.position_at`), so positions agree.
    """
    action = _action_index(table, initial.action, initial.library, fighter)
    elapsed = initial.elapsed
    frac = min(max(elapsed / float(table.duration[action]), 0.0), 1.0)
    bx, bz = table.hips_path[action, round(frac * (len(table.hips_path[action]) - 1))]
    heading = fighter.heading - float(table.turn[action]) * frac
    cos, sin = math.cos(heading), math.sin(heading)
    x = fighter.position[0] - (bx * cos + bz * sin)
    z = fighter.position[1] - (-bx * sin + bz * cos)
    forced = initial.forced
    pending = initial.pending_hit
    return Avatar(float(x), float(z), heading, action, -elapsed, max(initial.remaining, 0.0),
                  hit=math.inf if pending is None else pending,
                  target=paths.index(initial.target) if initial.target in paths else -1,
                  forced=-1 if not forced else _action_index(table, forced[0], forced[1], fighter),
                  checkpoint=initial.checkpoint, reacting=initial.reacting,
                  covered_until=-math.inf if initial.covered is None else initial.covered)


def _end_state(table: ActionTable, avatar: Avatar, horizon: float, fps: float, paths: list[str],
               history: list[tuple[float, int]], carried: tuple[Event, ...],
               damage: tuple[float, float], reacting_labels=("knockdown",)) -> EndState:
    """The end state of one fighter at ``horizon`` (see :func:`solve_bout`)."""
    now = min(horizon, avatar.end)
    x, z, heading = position_at(table, avatar, float(now))
    library, _ = table.sources[avatar.action]
    elapsed = now - avatar.start
    forced = None
    if avatar.forced >= 0:
        forced = (table.actions[avatar.forced].name, table.sources[avatar.forced][0])
    return EndState(
        action=table.actions[avatar.action].name,
        library=library,
        elapsed=float(elapsed),
        frames_elapsed=float(elapsed * fps),
        remaining=float(max(avatar.end - horizon, 0.0)),
        position=(float(x), float(z)),
        heading=float(heading),
        pending_hit=None if avatar.hit == math.inf else float(avatar.hit - horizon),
        target=paths[avatar.target] if avatar.hit != math.inf and avatar.target >= 0 else "",
        forced=forced,
        reacting=bool(avatar.reacting),
        covered=None if avatar.covered_until <= horizon else float(avatar.covered_until
                                                                  - horizon),
        knocked_down=table.actions[avatar.action].label in reacting_labels,
        checkpoint=int(avatar.checkpoint),
        damage_given=float(damage[0]),
        damage_taken=float(damage[1]),
        launches=tuple((table.actions[a].name, table.sources[a][0], float(t - horizon))
                       for t, a in history if t > horizon - REPETITION_WINDOW),
        pending_events=carried,
    )


def select(values: np.ndarray, candidates: np.ndarray, temperature: float,
           rng: np.random.Generator) -> int:
    """Index of the root choice: the best (ties to the lowest action), or sampled by temperature.

    With ``temperature > 0`` the probabilities are ``exp((v - v_max) / (T * s))`` where ``s``
    is the standard deviation of the root values (so T is in units of their spread), and the
    draw is a Russian roulette on ``rng`` (paper section 8).
    """
    searched = np.isfinite(values)
    if not searched.all():
        keep = np.flatnonzero(searched)
        return int(keep[select(values[keep], candidates[keep], temperature, rng)])
    top = values.max()
    spread = float(np.std(values)) if temperature > 0 and len(values) > 1 else 0.0
    if not spread > 0:
        tied = np.flatnonzero(values >= top)
        return int(tied[np.argmin(candidates[tied])])
    weights = np.exp((values - top) / (temperature * spread))
    order = np.argsort(candidates, kind="stable")
    cumulative = np.cumsum(weights[order])
    pick = rng.random() * cumulative[-1]
    return int(order[min(int(np.searchsorted(cumulative, pick, side="right")), len(order) - 1)])


def make_context(fighters: list[Fighter], libraries: dict[str, MotionLibrary],
                 frame_count: int, fps: float, beam: int | None = None,
                 search_frames: int | None = None, cache: PlannerCache | None = None) -> Context:
    """Validate the inputs and build the search context (tables, counters, teams, horizon).

    ``search_frames`` (default ``frame_count``) is how long the search believes the bout
    lasts: nodes from its last frame on are leaves. The action tables and counter matrices
    come from ``cache`` (default: made for this context alone).
    """
    _validate(fighters, libraries, frame_count, fps)
    if cache is None:
        cache = PlannerCache()
    # A chase (paper Table 1): some fighter cannot score by hitting (its damage-given weights
    # are zero): it is a runaway, the others chase it, and catching replaces hitting, so
    # nobody needs hit reactions.
    runaways = [f.style.wd_plus_short == 0 and f.style.wd_plus_long == 0 for f in fighters]
    chase = any(runaways)
    tables = [cache.action_table(f, libraries, need_reactions=not chase) for f in fighters]
    if not chase:
        for fighter, table in zip(fighters, tables):
            if not table.has_attacks:
                raise EmptyLibrary(f"{fighter.path}: library {fighter.library!r} has no attacks "
                                   "while its opponents can attack; bind a fighting library")
    paths = [f.path for f in fighters]
    opponents = []
    allowed = eligibility(fighters)
    for i, f in enumerate(fighters):
        mine = [int(j) for j in np.flatnonzero(allowed[i])]
        if not mine:
            raise BadInput(f"{f.path}: no opponent on another team; set fight:team or "
                           "fight:opponents")
        opponents.append(mine)
    counters = {}
    for i in range(len(fighters)):
        for j in opponents[i]:
            counters[(i, j)] = cache.counter_matrix(tables[i], tables[j], libraries)
            counters[(j, i)] = cache.counter_matrix(tables[j], tables[i], libraries)
    frames = max(frame_count, search_frames or 0)
    horizon = (frames - 1) / fps if frames > 1 else 1.0 / fps
    ctx = Context(paths=paths, tables=tables, styles=[f.style for f in fighters],
                  teams=[f.team for f in fighters], counters=counters, horizon=horizon,
                  opponents=opponents,
                  checkpoints=[None if f.path_points is None else np.asarray(f.path_points, float)
                               for f in fighters],
                  chase=chase,
                  chasers=tuple(chase and not runaway for runaway in runaways),
                  root_uses=[np.zeros(t.size, dtype=int) for t in tables], beam=beam)
    return ctx


def solve_bout(fighters: list[Fighter], libraries: dict[str, MotionLibrary], frame_count: int,
               fps: float, seed: int, budget_nodes: int | None = None,
               beam: int | None = DEFAULT_BEAM,
               decision_log: list | None = None, progress=None,
               initial_states: dict[str, EndState] | None = None,
               search_frames: int | None = None, outcome_seed: int | None = None,
               time_offset: float = 0.0, cache: PlannerCache | None = None,
               obstacles=None, beats=None, frame_offset: float = 0.0) -> BoutResult:
    """Plan and synthesise a bout of ``frame_count`` frames at ``fps`` for ``fighters``.

    Returns one :class:`FighterMotion` per fighter (in the given order; root translation is
    the world position, metres, Y up), the events sorted by time then actor, and search
    statistics (decisions, nodes, leaves per decision, share pruned). The same inputs and
    seed give identical arrays. ``budget_nodes`` caps the expansions of one decision: a
    decision that would exceed it raises :class:`SearchTooLarge` naming the fighter.
    ``beam`` is the plausibility beam: every node with two or more plies below it, the root
    included, expands only its ``beam`` best choices by immediate edge value; the last ply
    always evaluates every unpruned choice; ``None`` searches full width. With a
    ``decision_log`` list, every search appends ``(chooser, state, root uses)`` so a
    benchmark can replay the very same decisions. ``progress`` (a callable taking the
    number of frames planned so far) is called after every decision instant.

    Windows (a crowd solve): ``stats["end_states"]`` maps every fighter's path to its
    :class:`~usdfight.records.EndState` at the last frame (the action in progress and how
    far it got, where the hips are, a still unresolved impact, a forced next action, damage
    so far, the launches of the last 10 s, the events resolved after the last frame). Passing
    that dict as ``initial_states`` of the next window (which starts ON that last frame, with
    each fighter's ``position`` and ``heading`` set to the state's, or to where the crowd moved
    it) continues every action where it was, counts the recent launches against repetition,
    and emits the pending events. ``search_frames`` (default ``frame_count``) is how long the
    search believes the bout lasts: a window that is not the shot's last passes the frames
    left in the shot, so its last decisions look past the window as one bout would. With
    both, ``0..2T`` in one bout and ``0..T`` then ``T..2T`` launch the same actions at the
    same frames at temperature 0 (tests/test_plan_bout.py); what differs is the first
    blend of the second window (the previous action is not replayed) and, at temperature
    above zero, the random draws (each bout seeds its generators afresh).

    Whether a guard stops a strike is drawn from ``outcome_seed`` (default ``seed``) and the
    strike's shot time, ``time_offset`` seconds plus the bout's own
    (:func:`usdfight.plan.expansion.outcome_draw`): a crowd window passes the shot seed and its
    start, so its strikes end as in one long bout.

    ``obstacles`` (``(k, 2)`` floor positions, metres) are bodies outside the bout that
    stand in the way: no fighter plans a move whose hips pass within
    :data:`usdfight.plan.pruning.OBSTACLE_CLEARANCE` of one (a crowd passes the fighters of
    the nearby groups).

    ``cache`` keeps the action tables, counter matrices and measured takes for the caller's
    next bouts over the same libraries (a crowd solves many; see
    :class:`usdfight.plan.cache.PlannerCache`); by default they are measured for this bout.

    ``beats`` (:class:`usdfight.records.Beat`, frames from the shot's first, ``frame_offset``
    the shot frame of this bout's frame 0) are the director's beats: those whose two
    fighters are in the bout steer the searches (:mod:`usdfight.plan.beats`: a beat term
    and approach term in the involved fighters' trees, pruning in the beat's window, and at
    the root, among the searched choices, the ones that meet an open beat with the real
    outcome draw); pins cut the actor's action and launch theirs on their frame. The result's
    :attr:`~usdfight.records.BoutResult.beats` says which were met, and when. Without beats
    the bout is exactly the beat-free one.
    """
    if cache is None:
        cache = PlannerCache()
    ctx = make_context(fighters, libraries, frame_count, fps, beam=beam,
                       search_frames=search_frames, cache=cache)
    ctx.time_offset = float(time_offset)
    if obstacles is not None and len(obstacles):
        points = np.asarray(obstacles, dtype=float).reshape(-1, 2)
        ctx.obstacles = np.repeat(points[:, :, None], K, axis=2)
    ctx.beats = plan_beats(beats, ctx.paths, ctx.tables, fps, frame_offset)
    outcome_seed = seed if outcome_seed is None else outcome_seed
    tables = ctx.tables
    paths = ctx.paths
    horizon = (frame_count - 1) / fps if frame_count > 1 else 1.0 / fps
    initial_states = initial_states or {}
    rngs = [np.random.default_rng([seed & 0xFFFFFFFF, zlib.crc32(p.encode())]) for p in paths]
    avatars = tuple(_continued_avatar(t, f, initial_states[f.path], paths)
                    if f.path in initial_states else _start_avatar(t, f)
                    for t, f in zip(tables, fighters))
    state = State(avatars, tuple(() for _ in fighters))
    history: list[list[tuple[float, int]]] = [[] for _ in fighters]
    segments: list[list[list]] = [[] for _ in fighters]
    carried_events: list[Event] = []
    for i, fighter in enumerate(fighters):
        initial = initial_states.get(fighter.path)
        if initial is None:
            continue
        for name, library, time in initial.launches:
            history[i].append((float(time), _action_index(tables[i], name, library, fighter)))
        me = avatars[i]
        library, source_index = tables[i].sources[me.action]
        segments[i].append([Segment(me.start, library, source_index, me.x, me.z, me.heading),
                            me.end])
        carried_events.extend(dataclasses.replace(e, time=round(e.time, 9))
                              for e in initial.pending_events)
    raw_events: list[tuple] = []
    launches: list[list[Launch]] = [[] for _ in fighters]
    totals = Stats()
    decisions = 0
    order = sorted(range(len(fighters)), key=lambda i: paths[i])
    seen = 0
    decided = -math.inf  # the last decision instant
    while not state.caught:
        if ctx.beats:
            cut = list(state.avatars)
            for i in apply_pins(ctx, cut, decided):
                if segments[i]:
                    segments[i][-1][1] = cut[i].end
            state = State(tuple(cut), state.uses, state.caught)
        now = min(a.end for a in state.avatars)
        if now >= horizon - TIME_EPS:
            break
        choosers = [i for i in order if state.avatars[i].end <= now + TIME_EPS]
        decided = now
        choices = {}
        for c in choosers:
            me = state.avatars[c]
            if me.forced >= 0:
                choices[c] = me.forced
                continue
            for i in range(len(fighters)):
                counts = np.zeros(tables[i].size, dtype=int)
                for launched_at, action in history[i]:
                    if launched_at > now - REPETITION_WINDOW:
                        counts[action] += 1
                ctx.root_uses[i] = counts
            style = fighters[c].style
            root_state = perceived(ctx, State(state.avatars, tuple(() for _ in fighters),
                                              state.caught), c, style.reaction_time)
            if decision_log is not None:
                decision_log.append((c, root_state, [u.copy() for u in ctx.root_uses]))
            searcher = Searcher(ctx, root=c)
            with _without_cyclic_gc():
                exp, values = searcher.root_values(root_state, style.depth,
                                                   exact=style.temperature > 0)
            if budget_nodes is not None and searcher.stats.nodes > budget_nodes:
                raise SearchTooLarge(f"{paths[c]}: one decision expanded {searcher.stats.nodes} "
                                     f"nodes, over the budget of {budget_nodes}; lower the "
                                     "style depth")
            if ctx.beats and open_beats(ctx, c, now):
                values = root_filter(ctx, c, values, _true_meets(ctx, state, c, exp, values,
                                                                 outcome_seed))
            k = select(values, exp.candidates, style.temperature, rngs[c])
            choices[c] = int(exp.candidates[k])
            decisions += 1
            for name in ("nodes", "leaves", "candidates", "free_nodes", "pruned", "out_of_reach",
                         "idle_defense", "penetrating"):
                setattr(totals, name, getattr(totals, name) + getattr(searcher.stats, name))
        for c in choosers:
            exp = expand(ctx, state, c, root=c, candidates=np.array([choices[c]]), prune=False,
                         outcome_seed=outcome_seed)
            forced = state.avatars[c].forced >= 0
            state = child(ctx, state, exp, 0, raw_events)
            me = state.avatars[c]
            history[c].append((now, me.action))
            library, source_index = tables[c].sources[me.action]
            segments[c].append([Segment(now, library, source_index, me.x, me.z, me.heading),
                                me.end])
            launches[c].append(Launch(frame=round(now * fps),
                                      action=tables[c].actions[me.action].name,
                                      library=library, forced=forced))
        state = State(state.avatars, tuple(() for _ in fighters), state.caught)
        for b in ctx.beats:
            b.met = b.met or any(is_met_by(b, raw, ctx) for raw in raw_events[seen:])
        seen = len(raw_events)
        if progress is not None:
            progress(min(int(now * fps), frame_count - 1))
        for i, avatar in enumerate(state.avatars):
            if segments[i]:
                segments[i][-1][1] = avatar.end
    events = _events(raw_events, ctx, horizon)
    later = [e for e in _events(raw_events, ctx, math.inf) if e.time > horizon + TIME_EPS]
    later += [e for e in carried_events if e.time > horizon + TIME_EPS]
    events = sorted(events + [e for e in carried_events if e.time <= horizon + TIME_EPS],
                    key=lambda e: (e.time, e.actor, e.kind))
    motions = []
    for i, fighter in enumerate(fighters):
        library = libraries[fighter.library]
        timeline = [Segment(s.start, s.library, s.action, s.x, s.z, s.heading, end)
                    for s, end in segments[i]]
        lrot, lpos = synthesize(timeline, libraries, fighter.library, frame_count, fps,
                                cache=cache)
        motions.append(FighterMotion(fighter=fighter.path, skeleton=library.takes[0].skeleton,
                                     joints=library.joints, lrot=lrot, lpos=lpos,
                                     team=fighter.team, launches=launches[i]))
    motions = [dataclasses.replace(motion, summary=summary)
               for motion, summary in zip(motions, _summaries(motions, events, tables, ctx, state))]
    stats = {
        "decisions": decisions,
        "nodes": totals.nodes,
        "leaves": totals.leaves,
        "nodes_per_decision": totals.nodes / max(decisions, 1),
        "leaves_per_decision": totals.leaves / max(decisions, 1),
        "choices": totals.candidates,
        "branching": totals.candidates / max(totals.free_nodes, 1),
        "pruned": totals.pruned,
        "share_pruned": totals.pruned / max(totals.candidates, 1),
        "share_out_of_reach": totals.out_of_reach / max(totals.candidates, 1),
        "share_idle_defense": totals.idle_defense / max(totals.candidates, 1),
        "share_penetrating": totals.penetrating / max(totals.candidates, 1),
        "beam": beam,
    }
    end_states = {}
    for i, motion in enumerate(motions):
        initial = initial_states.get(paths[i])
        damage = ((initial.damage_given if initial else 0.0) + motion.summary.damage_given,
                  (initial.damage_taken if initial else 0.0) + motion.summary.damage_taken)
        carried = tuple(dataclasses.replace(e, time=e.time - horizon)
                        for e in later if e.actor == paths[i])
        end_states[paths[i]] = _end_state(tables[i], state.avatars[i], horizon, fps, paths,
                                          history[i], carried, damage)
    stats["end_states"] = end_states
    log.debug("bout solved: %s", stats)
    met = outcomes(beats, events, fps, action_labels(paths, tables), paths) if ctx.beats else []
    if met:
        events = sorted(events + [beat_event(done, fps) for done in met],
                        key=lambda e: (e.time, e.actor, e.kind))
    return BoutResult(motions=motions, events=events, fps=fps, stats=stats, beats=met)


def _true_meets(ctx: Context, state: State, chooser: int, exp, values: np.ndarray,
                outcome_seed: int) -> np.ndarray:
    """``(m,)`` whether each searched root choice meets an open beat when played in the bout
    (the real state and the real outcome draws), for :func:`usdfight.plan.beats.root_filter`."""
    out = np.zeros(len(exp.candidates), dtype=bool)
    if exp.beat_meets is None:
        return out
    for k in np.flatnonzero(np.isfinite(values) & exp.beat_meets):
        real = expand(ctx, state, chooser, root=chooser, candidates=exp.candidates[k:k + 1],
                      prune=False, outcome_seed=outcome_seed)
        out[k] = bool(real.beat_meets is not None and real.beat_meets[0])
    return out


def _events(raw: list[tuple], ctx: Context, horizon: float) -> list[Event]:
    """Event records from the search's tuples, inside the bout, sorted by time then actor."""
    out = []
    for time, kind, actor, target, action, damage, point, velocity, *stopped in raw:
        if time > horizon + TIME_EPS:
            continue
        attack, effectiveness = stopped if stopped else (-1, 0.0)
        table = ctx.tables[actor] if kind in ("launch", "hit", "block", "dodge", "miss", "knockdown") \
            else None
        name = table.actions[action].name if (table is not None and action >= 0) else ""
        out.append(Event(time=round(float(time), 9), kind=kind, actor=ctx.paths[actor],
                         target=ctx.paths[target] if target >= 0 else "", action=name,
                         damage=float(damage), point=tuple(float(v) for v in point),
                         velocity=tuple(float(v) for v in velocity),
                         attack=ctx.tables[target].actions[attack].name if attack >= 0 else "",
                         effectiveness=float(effectiveness)))
    out.sort(key=lambda e: (e.time, e.actor, e.kind))
    return out


def _summaries(motions: list[FighterMotion], events: list[Event], tables: list[ActionTable],
               ctx: Context, state: State) -> list[FighterSummary]:
    """Each motion's summary: launches by kind, hits, damage, distance kept."""
    hips = []
    for motion in motions:
        _, gpos = fk(motion.lrot, motion.lpos, motion.skeleton.parents)
        hips.append(gpos[:, motion.joints.hips][:, [0, 2]])
    summaries = []
    for i, motion in enumerate(motions):
        path = motion.fighter
        by_kind = Tally()
        short_range = long_range = 0
        names = {a.name: a for a in tables[i].actions}
        for launch in motion.launches:
            action = names[launch.action]
            by_kind[action.kind] += 1
            if action.kind == "attack":
                short_range += action.range == "short"
                long_range += action.range == "long"
        distances = np.min([np.linalg.norm(hips[i] - hips[j], axis=-1) for j in ctx.opponents[i]],
                           axis=0)
        mine = [e for e in events if e.actor == path]
        against = [e for e in events if e.target == path]
        caught = [e for e in events if e.kind == "caught"]
        summaries.append(FighterSummary(
            actions_by_kind=dict(sorted(by_kind.items())),
            short_range_attacks=int(short_range),
            long_range_attacks=int(long_range),
            attacks_thrown=int(by_kind["attack"]),
            attacks_landed=sum(e.kind == "hit" for e in mine),
            attacks_blocked=sum(e.kind == "block" for e in against),
            attacks_dodged=sum(e.kind == "dodge" for e in against),
            attacks_missed=sum(e.kind == "miss" for e in mine),
            blocks_made=sum(e.kind == "block" for e in mine),
            dodges_made=sum(e.kind == "dodge" for e in mine),
            defenses_made=int(by_kind["defense"]),
            knockdowns=sum(e.kind == "knockdown" for e in mine),
            # A blocked strike's damage that goes through the guard counts, as in the objective.
            damage_given=float(sum(e.damage for e in mine if e.kind == "hit")
                               + sum(e.damage for e in against if e.kind == "block")),
            damage_taken=float(sum(e.damage for e in against if e.kind == "hit")
                               + sum(e.damage for e in mine if e.kind == "block")),
            median_distance_m=float(np.median(distances)),
            checkpoints_passed=int(state.avatars[i].checkpoint),
            caught_at=float(caught[0].time) if caught and (
                caught[0].actor == path or caught[0].target == path) else None,
        ))
    return summaries
