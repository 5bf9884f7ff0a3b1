"""Reading and checking a shot's ``FightBeat`` prims (a director's beats, issue 19).

:func:`beat_problems` lists what is wrong with every beat of a stage (``usdfight validate``
reports them, :func:`read_beats` refuses the first with one line naming the prim): an actor
or target that is not a fighter, the actor as its own target, an event token outside
:data:`usdfight.records.BEAT_EVENTS`, a label none of the actor's libraries has for that
kind of event (an attack for ``hit``, ``knockdown`` and ``miss``, a defense for ``block``
and ``dodge``, any action for ``launch``), a pin without a label, a negative tolerance, and
a frame (or by-frame) outside the solved range.
"""

from __future__ import annotations

import math

from pxr import Usd

from usdfight.errors import MalformedStage
from usdfight.records import BEAT_EVENTS, Beat
from usdfight.usd.stage import number_value, relationship_targets

FIGHTER_API = "FightAvatarAPI"
_KINDS = {"hit": ("attack",), "knockdown": ("attack",), "miss": ("attack",),
          "block": ("defense",), "dodge": ("defense",), "launch": None}
"""Action kinds a beat's label must name, per event (``None``: any kind)."""


def beat_prims(stage: Usd.Stage) -> list[Usd.Prim]:
    """Every FightBeat prim of the composed stage, by prim path."""
    return sorted((p for p in stage.Traverse() if p.GetTypeName() == "FightBeat"),
                  key=lambda p: str(p.GetPath()))


def _fighter(stage: Usd.Stage, prim: Usd.Prim, name: str) -> tuple[str, str | None]:
    """(target path, problem) of the beat's relationship ``name``."""
    targets = relationship_targets(prim, name)
    if not targets:
        return "", f"{name} is not set; point it at a fighter (a SkelRoot with {FIGHTER_API})"
    target = stage.GetPrimAtPath(targets[0])
    if not target or not target.HasAPI(FIGHTER_API):
        return str(targets[0]), (f"{name} targets {targets[0]}, which is not a fighter (a "
                                 f"SkelRoot with {FIGHTER_API}); point it at one")
    return str(targets[0]), None


def _labels(stage: Usd.Stage, fighter: str) -> set[tuple[str, str]]:
    """(kind, label) of every FightAction in the fighter's library and reaction library."""
    prim = stage.GetPrimAtPath(fighter)
    out = set()
    for name in ("fight:library", "fight:reactionLibrary"):
        for target in relationship_targets(prim, name)[:1]:
            library = stage.GetPrimAtPath(target)
            if not library:
                continue
            for action in Usd.PrimRange(library):
                if action.GetTypeName() == "FightAction":
                    kind = action.GetAttribute("fight:kind").Get()
                    label = action.GetAttribute("fight:label").Get()
                    out.add((str(kind or "unknown"), str(label or "unknown")))
    return out


def _value(prim: Usd.Prim, name: str, fallback):
    attribute = prim.GetAttribute(name)
    if not attribute or not attribute.HasAuthoredValue():
        return fallback
    value = attribute.Get()
    return fallback if value is None else value


def _read(stage: Usd.Stage, prim: Usd.Prim, start: float | None,
          end: float | None) -> tuple[Beat | None, list[tuple[str, str]]]:
    """The beat of ``prim`` (frames as time codes) and its problems as (check, message)."""
    problems = []
    actor, problem = _fighter(stage, prim, "fight:actor")
    if problem:
        problems.append(("beatActor", problem))
    target, problem = _fighter(stage, prim, "fight:target")
    if problem:
        problems.append(("beatTarget", problem))
    if actor and actor == target:
        problems.append(("beatTarget", ("fight:target is the actor itself; point it at the "
                                       "actor's opponent")))
    event = str(_value(prim, "fight:event", "hit"))
    if event not in BEAT_EVENTS:
        problems.append(("beatEvent", (f"fight:event is {event!r}; use one of "
                                      f"{', '.join(BEAT_EVENTS)}")))
    label = str(_value(prim, "fight:label", ""))
    frame = float(number_value(prim, "fight:frame", 0.0))
    tolerance = float(number_value(prim, "fight:tolerance", 12.0))
    by_attr = prim.GetAttribute("fight:byFrame")
    by_frame = float(by_attr.Get()) if by_attr and by_attr.HasAuthoredValue() else None
    required = bool(_value(prim, "fight:required", False))
    if event in _KINDS and label and actor and not any(p[0] == "beatActor" for p in problems):
        kinds = _KINDS[event]
        if not any(lab == label and (kinds is None or kind in kinds)
                   for kind, lab in _labels(stage, actor)):
            what = "action" if kinds is None else f"{kinds[0]}"
            problems.append(("beatLabel", (f"fight:label {label!r}: the actor {actor}'s "
                                          f"libraries have no {what} labelled so; use one they "
                                          "have, or empty for any")))
    if event == "launch" and not label and by_frame is None:
        problems.append(("beatLabel", ("a launch beat (a pin) needs fight:label, the action "
                                      "to start on fight:frame")))
    if not (math.isfinite(frame) and math.isfinite(tolerance)) or tolerance < 0:
        problems.append(("beatFrame", (f"fight:frame {frame:g} / fight:tolerance {tolerance:g}: "
                                      "give a finite frame and a tolerance of 0 or more")))
    elif start is not None and end is not None:
        when, name = (by_frame, "fight:byFrame") if by_frame is not None else (frame,
                                                                               "fight:frame")
        if not start <= when <= end:
            problems.append(("beatFrame", (f"{name} {when:g} is outside the shot's frames "
                                          f"{start:g}:{end:g}; move it inside")))
    if problems:
        return None, problems
    return Beat(path=str(prim.GetPath()), actor=actor, target=target, event=event, label=label,
                frame=frame, tolerance=tolerance, by_frame=by_frame, required=required), []


def beat_problems(stage: Usd.Stage, start: float | None = None,
                  end: float | None = None) -> list[tuple[str, str, str]]:
    """(prim path, check, message) of every problem of the stage's beats; frames are checked
    against ``start``..``end`` time codes when given."""
    out = []
    for prim in beat_prims(stage):
        _, problems = _read(stage, prim, start, end)
        out += [(str(prim.GetPath()), check, message) for check, message in problems]
    return out


def read_beats(stage: Usd.Stage, start: float, end: float) -> tuple[Beat, ...]:
    """The stage's beats with frames as indices from ``start``; the first problem raises
    :class:`MalformedStage` naming the prim."""
    beats = []
    for prim in beat_prims(stage):
        beat, problems = _read(stage, prim, start, end)
        if problems:
            raise MalformedStage(f"{prim.GetPath()}: {problems[0][1]}")
        beats.append(Beat(path=beat.path, actor=beat.actor, target=beat.target, event=beat.event,
                          label=beat.label, frame=beat.frame - start, tolerance=beat.tolerance,
                          by_frame=None if beat.by_frame is None else beat.by_frame - start,
                          required=beat.required))
    return tuple(beats)
