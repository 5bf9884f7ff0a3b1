"""How a solved bout fought: attacks thrown and what became of them, defenses, distance.

The figures issue 14 sets targets on, counted from a :class:`~usdfight.records.BoutResult`
and the motion libraries its launches name (plain records, no ``pxr``), for the fight
statistics benchmark and its tests:

- an attack *thrown* is a launch of an ``attack`` action the fighter chose (forced hit
  reactions are never attacks); its outcome is the event the planner recorded for it: a
  ``hit`` or ``miss`` whose actor is the attacker, a ``block`` or ``dodge`` whose *target* is
  the attacker (their actor is the defender). An attack still without an outcome at the end
  of the bout (or cut short by a blow) counts as thrown only;
- a *defense* is a launch of a ``defense`` action the fighter chose, plus every block or
  dodge credited to it while no defense of its own is in progress (a guard taking a strike);
  the longest stretch without one runs from the start of the bout, between defenses, and to
  its end;
- distance is, per frame, from the fighter's hips to the nearest opponent it may fight (the
  crowd solver's rule, :func:`usdfight.crowd.solve.nearest_opponent_distances`).

Per-minute figures divide by the bout's length, first to last frame; pooled figures
(:func:`pooled`) are per fighter-minute, with shares of all attacks thrown.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from usdfight.crowd.solve import nearest_opponent_distances
from usdfight.records import BoutResult, Event, Fighter, FighterMotion, Launch, MotionLibrary

_TIME_EPS_S = 1e-9
"""Slack when comparing a launch's frame time with an event's time, seconds."""


@dataclass(frozen=True)
class FighterStats:
    """One fighter's (or a pool of fighters') attacks, defenses and distance over a bout."""

    fighter: str
    """Prim path of the fighter, or a name for a pool."""
    seconds: float
    """Length of the bout from first to last frame, seconds (summed over a pool)."""
    thrown: int
    """Attacks launched by choice."""
    landed: int
    """``hit`` events the fighter dealt."""
    blocked: int
    """``block`` events against the fighter's attacks."""
    dodged: int
    """``dodge`` events against the fighter's attacks."""
    missed: int
    """``miss`` events of the fighter's attacks."""
    defenses: int
    """Defenses made: defense actions launched by choice, plus blocks and dodges credited
    while no defense was in progress."""
    longest_without_defense_s: float
    """Longest stretch of the bout without a defense made, seconds (the longest over a
    pool)."""
    distances_m: np.ndarray
    """``(F,)`` per frame floor distance from the hips to the nearest opponent, metres
    (every fighter's frames one after another for a pool)."""

    @property
    def minutes(self) -> float:
        """:attr:`seconds` in minutes."""
        return self.seconds / 60.0

    @property
    def thrown_per_minute(self) -> float:
        """Attacks thrown a minute (a fighter-minute for a pool)."""
        return self.thrown / self.minutes if self.seconds > 0 else float("nan")

    @property
    def defenses_per_minute(self) -> float:
        """Defenses made a minute (a fighter-minute for a pool)."""
        return self.defenses / self.minutes if self.seconds > 0 else float("nan")

    def share(self, count: int) -> float:
        """``count`` as a share of the attacks thrown; NaN when none was thrown."""
        return count / self.thrown if self.thrown else float("nan")

    @property
    def unresolved(self) -> int:
        """Attacks thrown without a recorded outcome (never negative)."""
        return max(0, self.thrown - self.landed - self.blocked - self.dodged - self.missed)

    @property
    def median_distance_m(self) -> float:
        """Median of :attr:`distances_m` over frames with an opponent, metres; NaN when none."""
        finite = self.distances_m[np.isfinite(self.distances_m)]
        return float(np.median(finite)) if finite.size else float("nan")


def longest_gap_s(times: Iterable[float], seconds: float) -> float:
    """Longest stretch of ``[0, seconds]`` without one of ``times`` (seconds).

    >>> longest_gap_s([4.0, 5.0, 18.0], 20.0)
    13.0
    >>> longest_gap_s([], 20.0)
    20.0
    """
    inside = sorted(min(max(float(t), 0.0), seconds) for t in times)
    return float(np.diff([0.0, *inside, seconds]).max())


def _action_kinds(libraries: dict[str, MotionLibrary]) -> dict[tuple[str, str], str]:
    """``(library key, action name) -> action kind`` of every library."""
    return {(key, action.name): action.kind
            for key, library in libraries.items() for action in library.actions}


def _defense_times(motion: FighterMotion, result: BoutResult,
                   kinds: dict[tuple[str, str], str]) -> list[float]:
    """When the fighter made a defense, seconds (see the module docstring)."""
    def is_defense(launch: Launch) -> bool:
        return not launch.forced and kinds.get((launch.library, launch.action)) == "defense"

    times = [launch.frame / result.fps for launch in motion.launches if is_defense(launch)]
    for event in result.events:
        if event.actor != motion.fighter or event.kind not in ("block", "dodge"):
            continue
        # The action in progress is the last launch (forced reactions included) up to then.
        before = [launch for launch in motion.launches
                  if launch.frame / result.fps <= event.time + _TIME_EPS_S]
        if not (before and is_defense(before[-1])):
            times.append(event.time)
    return sorted(times)


def _count(events: list[Event], kind: str, role: str, path: str) -> int:
    """Events of ``kind`` whose ``role`` (``actor`` or ``target``) is the fighter ``path``."""
    return sum(1 for event in events if event.kind == kind and getattr(event, role) == path)


def fighter_stats(result: BoutResult, libraries: dict[str, MotionLibrary],
                  fighters: list[Fighter]) -> dict[str, FighterStats]:
    """Per fighter path (in the result's motion order), its :class:`FighterStats`.

    ``libraries`` must hold every library a launch names (the ones the bout was solved
    with); ``fighters`` are the bout's fighters (teams and explicit opponents say whom each
    may fight, for the distance).
    """
    kinds = _action_kinds(libraries)
    distances = nearest_opponent_distances(result.motions, fighters)
    out = {}
    for motion, distance in zip(result.motions, distances):
        path = motion.fighter
        seconds = (motion.lrot.shape[0] - 1) / result.fps
        thrown = sum(1 for launch in motion.launches if not launch.forced
                     and kinds.get((launch.library, launch.action)) == "attack")
        events = result.events
        defense_times = _defense_times(motion, result, kinds)
        out[path] = FighterStats(
            fighter=path, seconds=seconds, thrown=thrown,
            landed=_count(events, "hit", "actor", path),
            blocked=_count(events, "block", "target", path),
            dodged=_count(events, "dodge", "target", path),
            missed=_count(events, "miss", "actor", path), defenses=len(defense_times),
            longest_without_defense_s=longest_gap_s(defense_times, seconds),
            distances_m=np.asarray(distance, dtype=float))
    return out


def pooled(stats: Iterable[FighterStats], name: str = "pooled") -> FighterStats:
    """The fighters of ``stats`` as one pool named ``name``: counts and seconds add up,
    distances join, the longest stretch without a defense is the longest of any."""
    stats = list(stats)
    return FighterStats(
        fighter=name, seconds=sum(s.seconds for s in stats),
        thrown=sum(s.thrown for s in stats), landed=sum(s.landed for s in stats),
        blocked=sum(s.blocked for s in stats), dodged=sum(s.dodged for s in stats),
        missed=sum(s.missed for s in stats), defenses=sum(s.defenses for s in stats),
        longest_without_defense_s=max((s.longest_without_defense_s for s in stats),
                                      default=0.0),
        distances_m=np.concatenate([s.distances_m for s in stats]) if stats
        else np.zeros(0))
