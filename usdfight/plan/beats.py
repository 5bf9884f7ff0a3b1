"""A director's beats inside the search (issue 19): steering terms, pins, and outcomes.

A beat (:class:`usdfight.records.Beat`) asks that its actor make an event happen on its
target inside a window of frames. The planner meets it ahead of time, in the game trees of
the fighters involved, never by editing the result afterwards:

- *Lead window*: from :data:`LEAD` seconds before the beat's window opens until it closes,
  the actor and the target score each other (not their nearest opponents), and each pays
  :data:`W_NEAR` per squared metre its end point is farther from the other than the reach
  of the beat's actions, so they are in range when the window opens; an action of the
  actor that ends in reach (:data:`SLOT_REACH`) in a *slot* (a beat action launched next,
  when the graph allows one, would make the event inside the window) earns
  :data:`W_SLOT`, so the plausibility beam keeps the lines that lead to the beat. Outside
  the lead window nothing changes: styles are untouched.
- *Beat term*: every edge of any tree on which the beat's event happens inside its window
  (a strike of the beat's label landing, missing, knocking down, or stopped by the actor's
  defense; a launch) adds :data:`W_BEAT` to the value in the trees of the beat's two
  fighters (both want it: the target lets it happen), and counts for the actor's team in
  any other tree (:func:`steer`), so a tree looks for lines that meet the beat within its
  depth.
- *Pruning*: in the lead window, the target of a ``hit`` or ``knockdown`` beat chooses
  neither defenses nor attacks (it sets itself up: an attack of its own would put the
  actor in a hit reaction through the window), and the attacker of a
  ``block`` or ``dodge`` beat (the beat's target) drops its non-attacks when it has an
  attack; at the bout's root (:func:`root_filter`) a chooser whose searched choices include
  one that meets an open beat now, with the real outcome draw of its strike, keeps only
  those.
- *The scripted exchange*: around a ``hit`` or ``knockdown`` beat's window (strikes of
  the actor launched from :data:`GUARD_LEAD` before it opens until it closes) its target
  neither raises its guard nor covers up against the actor: the victim lets the beat land,
  in the search and in the bout alike (the same rule both ways, so the search predicts
  what the bout plays).
- *Pins*: a ``launch`` beat with a label forces that action on its frame: whatever the actor
  is doing then is cut at the pin's time and the pinned action is launched there (a hit
  reaction in progress is cut too; an impact of the cut action still to come is dropped).

Beats stop steering once met. :func:`outcomes` reads the bout's events: met or not, the
frame it happened, else the nearest miss (the matching event closest to the window).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from usdfight.plan import kernels
from usdfight.plan.state import BODY_RADIUS, TIME_EPS
from usdfight.records import Beat, BeatOutcome, Event

W_BEAT = 20.0
"""Value of an edge that meets a beat, as damage (metres per second, a strong hit is about
10) weighed by the largest damage weight of the fighter who makes it happen
(:func:`damage_scale`), so the beat outweighs what its style gains by fighting on."""
W_NEAR = 2.0
"""Weight of the squared distance beyond the beat actions' reach in the lead window, per
square metre, as damage weighed by the chooser's :func:`damage_scale`."""
SLOT_REACH = 0.35
"""An action ends in a slot only when it ends at most this much beyond the beat actions'
reach from the other fighter, metres."""
LEAD = 1.5
"""How long before a beat's window opens its actor starts closing in, seconds."""
W_SLOT = 3.0
"""Value of an action in the lead window that ends in a slot: a beat action launched next
would make the event inside the window (less as the slot is off, to zero at
:data:`SLOT_SPAN`), as damage weighed like :data:`W_BEAT`."""
TRUST = 0.0
"""A beat strike still to be resolved counts as meeting the beat when it would reach the
target's last known body within this, metres. 0.15 was tried (the target does close in):
the strikes chosen on that trust missed more often on the demo pair."""
GUARD_LEAD = 0.6
"""Strikes launched this long before a hit beat's window opens (or later, until it closes)
find the beat's target with its guard down, seconds (a strike's hit time is under it)."""
SLOT_SPAN = 0.5
"""How far off the window a slot still earns something, seconds."""

_STRIKES = ("hit", "knockdown", "miss")
_STOPS = ("block", "dodge")


@dataclass
class PlanBeat:
    """A beat in the planner's terms: indices into the bout, seconds from its start."""

    beat: Beat
    actor: int
    target: int
    actions: np.ndarray
    """``(n,)`` bool over the actor's table: actions whose event can meet the beat."""
    first: float
    last: float
    """The window, seconds (inclusive, widened by half a frame)."""
    reach: float
    """Median horizontal reach of the beat's actions at their hit time, metres."""
    pin: int = -1
    """Pinned action index in the actor's table, ``-1`` when the beat is not a pin."""
    pin_time: float = math.inf
    """When the pinned action starts, seconds."""
    leads: np.ndarray | None = None
    """``(n,)`` bool over the actor's table: actions after which a beat action may follow."""
    hit_time: float = 0.0
    """Median time from launch to the event of the beat's actions, seconds."""
    met: bool = False


def plan_beats(beats, paths: list[str], tables, fps: float,
               frame_offset: float = 0.0) -> list[PlanBeat]:
    """The beats whose actor and target are both in the bout, in planner terms.

    ``frame_offset`` is the shot frame of the bout's frame 0 (a crowd window's start).
    """
    out = []
    for beat in beats or ():
        if beat.actor not in paths or beat.target not in paths:
            continue
        actor, target = paths.index(beat.actor), paths.index(beat.target)
        table = tables[actor]
        kinds = np.asarray(table.kind)
        labels = np.array([a.label for a in table.actions], dtype=object)
        wanted = kinds == (kernels.DEFENSE_KIND if beat.event in _STOPS else
                           kernels.ATTACK_KIND)
        if beat.event == "launch":
            wanted = kinds != kernels.REACTION_KIND
        if beat.label:
            wanted &= labels == beat.label
        first, last = beat.window
        effector = np.asarray(table.effector_at_hit)[wanted]
        reach = float(np.median(np.hypot(effector[:, 0], effector[:, 2]))) if len(effector) \
            else 0.8
        leads = np.array([bool(wanted[np.asarray(nxt, dtype=int)].any())
                          for nxt in table.successors])
        hits = np.asarray(table.hit_time)[wanted]
        hits = hits[np.isfinite(hits)]
        pin = -1
        if beat.pin and wanted.any():
            pin = int(np.flatnonzero(wanted)[0])
        out.append(PlanBeat(beat, actor, target, wanted,
                            (first - frame_offset - 0.5) / fps, (last - frame_offset + 0.5) / fps,
                            reach, pin, (beat.frame - frame_offset) / fps, leads,
                            float(np.median(hits)) if len(hits) and beat.event != "launch"
                            else 0.0))
    return out


def damage_scale(style) -> float:
    """The largest of a style's damage weights (at least 1): what one metre per second of
    damage is worth to it."""
    return max(float(style.wd_plus_short), float(style.wd_plus_long), float(style.wd_minus),
               1.0)


def open_beats(ctx, chooser: int, t: float):
    """The unmet beats ``chooser`` acts in (as actor or target) whose lead window holds ``t``."""
    return [b for b in ctx.beats if not b.met and (b.actor == chooser or b.target == chooser)
            and b.first - LEAD - TIME_EPS <= t <= b.last + TIME_EPS]


def beat_target(ctx, chooser: int, t: float) -> int:
    """The opponent the chooser's open beat names (its actor or target), ``-1`` when none."""
    for b in open_beats(ctx, chooser, t):
        other = b.target if b.actor == chooser else b.actor
        if other in ctx.opponents[chooser]:
            return other
    return -1


def opens_guard(ctx, attacker: int, defender: int, t: float) -> bool:
    """Whether ``defender`` lowers its guard (and does not cover up) against ``attacker``'s
    strikes launched at ``t``: an open hit or knockdown beat of the two whose window starts
    less than :data:`GUARD_LEAD` after ``t`` and has not closed."""
    return any(not b.met and b.actor == attacker and b.target == defender
               and b.beat.event in ("hit", "knockdown")
               and b.first - GUARD_LEAD - TIME_EPS <= t <= b.last + TIME_EPS for b in ctx.beats)


def kept_anyway(ctx, chooser: int, t: float, cand: np.ndarray) -> np.ndarray:
    """``(m,)`` the actor's beat actions, which the pruning rules keep in the lead window
    (an out-of-reach beat strike is still searched: the other fighter may come to it)."""
    keep = np.zeros(len(cand), dtype=bool)
    for b in open_beats(ctx, chooser, t):
        if b.actor == chooser and b.beat.event != "launch":
            keep |= b.actions[cand]
    return keep


def prune_mask(ctx, chooser: int, t: float, cand: np.ndarray) -> np.ndarray:
    """``(m,)`` which candidates the beat rules keep (module docstring, *Pruning*)."""
    keep = np.ones(len(cand), dtype=bool)
    kinds = ctx.tables[chooser].kind[cand]
    for b in open_beats(ctx, chooser, t):
        if b.target != chooser:
            continue
        if b.beat.event in ("hit", "knockdown"):
            keep &= (kinds != kernels.DEFENSE_KIND) & (kinds != kernels.ATTACK_KIND)
        elif b.beat.event in _STOPS and (kinds == kernels.ATTACK_KIND).any():
            keep &= kinds == kernels.ATTACK_KIND
    return keep if keep.any() else np.ones(len(cand), dtype=bool)


def meets(b: PlanBeat, chooser: int, t: float, cand: np.ndarray, own_hit, own_resolved,
          own_lands, own_touches, own_damage, target: int, incoming, knockdown: float,
          reach_gap):
    """``(m,)`` whether each candidate's edge makes beat ``b`` happen (as far as the edge knows)."""
    m = len(cand)

    def inside(time):
        return (time >= b.first - TIME_EPS) & (time <= b.last + TIME_EPS)

    out = np.zeros(m, dtype=bool)
    event = b.beat.event
    if chooser == b.actor:
        mine = b.actions[cand]
        if event == "launch":
            out = mine & inside(np.full(m, t))
        elif event in _STRIKES and target == b.target:
            when = inside(own_hit) & mine
            if event in ("hit", "knockdown"):
                # A strike the opponent's known motion does not cover yet is resolved later:
                # it counts when it is on its way to the body (within TRUST of it: the
                # target closes in, its approach term says so).
                out = when & ~own_resolved & (reach_gap <= BODY_RADIUS + TRUST)
            if event == "hit":
                out = out | (when & own_resolved & own_lands)
            elif event == "knockdown":
                out = out | (when & own_resolved & own_lands & (own_damage >= knockdown))
            else:
                out = when & own_resolved & ~own_touches
        elif event in _STOPS:
            for e, hit_t, resolved, lands, _, effect, touches, *_ in incoming:
                if e == b.target and inside(np.array([hit_t]))[0]:
                    out |= mine & resolved & ~lands & (effect > 0) & (touches | (event == "dodge"))
    elif chooser == b.target and event in _STRIKES:
        for e, hit_t, resolved, lands, damage, _, touches, *_ in incoming:
            if e == b.actor and inside(np.array([hit_t]))[0]:
                if event == "hit":
                    out |= resolved & lands
                elif event == "knockdown":
                    out |= resolved & lands & (damage >= knockdown)
                else:
                    out |= resolved & ~touches
    return out


def steer(ctx, chooser: int, root: int, t: float, cand: np.ndarray, geo: np.ndarray,
          own_hit, own_resolved, own_lands, own_touches, own_damage, target: int, incoming,
          knockdown: float):
    """(value to add (m,), (m,) whether the edge meets an open beat) for the chooser's edges.

    The beat term goes to the fighter who makes the event happen (the actor, or for a stop
    the defender), signed like its own objective: plus on the root's team, minus on the
    other; the approach term (lead window) likewise.
    """
    m = len(cand)
    add = np.zeros(m)
    met = np.zeros(m, dtype=bool)
    for b in open_beats(ctx, chooser, t):
        hit = meets(b, chooser, t, cand, own_hit, own_resolved, own_lands, own_touches,
                    own_damage, target, incoming, knockdown, geo[kernels.REACH_GAP])
        # The two fighters of a beat both want it in their own trees (the target lets it
        # happen); anyone else's tree weighs it for the actor's team.
        sign = 1.0 if root in (b.actor, b.target) or ctx.teams[b.actor] == ctx.teams[root] \
            else -1.0
        worth = damage_scale(ctx.styles[b.actor])
        add += sign * W_BEAT * worth * hit
        met |= hit
        own = 1.0 if ctx.teams[chooser] == ctx.teams[root] else -1.0
        gap = np.zeros(m)
        if b.beat.event != "launch" and target in (b.target, b.actor):
            gap = np.maximum(np.hypot(geo[kernels.END_X] - geo[kernels.OPP_X],
                                      geo[kernels.END_Z] - geo[kernels.OPP_Z]) - b.reach, 0.0)
            add -= own * W_NEAR * damage_scale(ctx.styles[chooser]) * gap ** 2
        if chooser != b.actor:
            continue
        # Timing: an action ending when a beat action launched next would make the event
        # inside the window (and after which one may follow) is a slot worth taking.
        when = t + geo[kernels.DURATION] + b.hit_time
        off = np.maximum(np.maximum(b.first - when, when - b.last), 0.0)
        add += sign * W_SLOT * worth * np.maximum(1.0 - off / SLOT_SPAN, 0.0) \
            * (b.leads[cand] & ~hit & (gap <= SLOT_REACH))
    return add, met


def outcome(beat: Beat, events: list[Event], fps: float, labels: dict) -> BeatOutcome:
    """Whether ``beat`` was met by ``events`` (bout time), the frame, else the nearest miss.

    ``labels`` maps (actor path, action name) to the action's label.
    """
    first, last = beat.window
    best = None
    for e in events:
        if e.kind != beat.event or e.actor != beat.actor:
            continue
        if beat.event != "launch" and e.target != beat.target:
            continue
        if beat.label and labels.get((e.actor, e.action)) != beat.label:
            continue
        if beat.event in _STOPS and not beat.label and labels.get((e.actor, e.action)) is None:
            continue
        frame = e.time * fps
        off = max(first - frame, frame - last, 0.0)
        if best is None or off < best[0] - 1e-9:
            best = (off, frame, e.action)
    if best is None:
        return BeatOutcome(beat, False, None)
    return BeatOutcome(beat, best[0] <= 0.5 + 1e-9, round(best[1], 3), best[2])


def outcomes(beats, events: list[Event], fps: float, labels: dict,
             paths) -> list[BeatOutcome]:
    """:func:`outcome` of every beat whose fighters are both in ``paths``; ``labels`` maps
    (fighter path, action name) to the action's label."""
    return [outcome(b, events, fps, labels) for b in beats or ()
            if b.actor in paths and b.target in paths]


def action_labels(paths, tables) -> dict:
    """(fighter path, action name) to label, for :func:`outcomes`."""
    return {(path, action.name): action.label
            for path, table in zip(paths, tables) for action in table.actions}


def beat_event(done: BeatOutcome, fps: float) -> Event:
    """The ``beat`` event of an outcome: at the frame it was met (or its nearest miss, else
    the beat's frame); ``action`` is the beat's prim path, ``attack`` ``met`` or ``unmet``
    and ``damage`` the frames it was off by (0 when met)."""
    beat = done.beat
    frame = done.frame if done.frame is not None else (
        beat.by_frame if beat.by_frame is not None else beat.frame)
    return Event(time=round(float(frame) / fps, 9), kind="beat", actor=beat.actor,
                 target=beat.target, action=beat.path, attack="met" if done.met else "unmet",
                 damage=float(done.off_by or 0.0))


def is_met_by(b: PlanBeat, raw: tuple, ctx) -> bool:
    """Whether one of the bout's raw event tuples meets ``b`` (to stop steering)."""
    time, kind, actor, target, action = raw[:5]
    if kind != b.beat.event or actor != b.actor:
        return False
    if kind != "launch" and target != b.target:
        return False
    if action < 0 or not b.actions[action]:
        return False
    return b.first - TIME_EPS <= time <= b.last + TIME_EPS


def root_filter(ctx, chooser: int, values: np.ndarray, true_meets: np.ndarray) -> np.ndarray:
    """``values`` with every choice that does not meet an open beat set to ``-inf`` when
    some searched choice does (the bout's root pruning)."""
    searched = np.isfinite(values)
    if not (true_meets & searched).any():
        return values
    return np.where(true_meets & searched, values, -math.inf)



def pinned(ctx, actor: int, action: int, t: float) -> bool:
    """Whether ``actor`` launching ``action`` at ``t`` is a pin (not a hit reaction)."""
    return any(b.actor == actor and b.pin == action and abs(b.pin_time - t) <= TIME_EPS
               for b in ctx.beats)


def apply_pins(ctx, avatars: list, now: float) -> list[int]:
    """Cut the actions of pinned actors at their pins' times (module docstring, *Pins*):
    pins from ``now`` (the last decision instant) on.

    ``avatars`` (a list) is changed in place; returns the avatars cut or forced.
    """
    changed = []
    for b in ctx.beats:
        if b.met or b.pin < 0 or b.pin_time < now - TIME_EPS:
            continue
        me = avatars[b.actor]
        if me.forced == b.pin and abs(me.end - b.pin_time) <= TIME_EPS:
            continue
        if me.end > b.pin_time + TIME_EPS and me.start < b.pin_time - TIME_EPS:
            avatars[b.actor] = dataclasses.replace(
                me, end=b.pin_time, forced=b.pin,
                hit=me.hit if me.hit <= b.pin_time + TIME_EPS else math.inf)
            changed.append(b.actor)
        elif abs(me.end - b.pin_time) <= TIME_EPS:
            avatars[b.actor] = dataclasses.replace(me, forced=b.pin)
            changed.append(b.actor)
    return changed
