"""Physics for a planned shot: what each fighter's simulation gets, decided in one place.

Every fighter collides with its capsule body (:func:`usdfight.physics.bodies.fighter_bodies`,
with its ``fight:bodyRadii`` overrides) and is held to a joint speed limit: the 99.9th
percentile joint speed of its motion library's takes (:func:`usdfight.physics.metrics.
speed_percentile`), so physics never makes a joint move faster than the performer ever did
(issue 7). ``usdfight solve`` (through :func:`usdfight.api.solve_shot`), farm assembly and
``benchmarks/bench_physics.py`` all use this policy.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

from usdfight import records
from usdfight.physics.bodies import BodyModel, fighter_bodies
from usdfight.physics.metrics import speed_percentile
from usdfight.physics.solver import simulate


class PhysicsInputs(NamedTuple):
    """What the simulation of a shot's motions gets besides the motions and events."""

    bodies: list[BodyModel]
    """One capsule body per motion, in the motions' order."""
    speed_limits: list[float] | None
    """Joint speed limit per motion, radians per second, or ``None`` for no limit."""


def physics_inputs(motions: list[records.FighterMotion], fighters: list[records.Fighter],
                   libraries: dict[str, records.MotionLibrary],
                   speed_limit: bool = True) -> PhysicsInputs:
    """Bodies and speed limits of ``motions`` (a planned shot's, one per fighter, in the
    fighters' order); ``speed_limit=False`` leaves joint speeds unlimited (diagnosis)."""
    limits = None
    if speed_limit:
        by_library: dict[str, float] = {}
        for fighter in fighters:
            if fighter.library not in by_library:
                library = libraries[fighter.library]
                by_library[fighter.library] = speed_percentile(
                    [take.lrot for take in library.takes], library.fps)
        limits = [by_library[fighter.library] for fighter in fighters]
    return PhysicsInputs(fighter_bodies(motions, fighters), limits)


def make_physical(result: records.BoutResult, fighters: list[records.Fighter],
                  libraries: dict[str, records.MotionLibrary]) -> records.BoutResult:
    """The planned ``result`` made physical (paper section 6): contact physics over its
    motions with :func:`physics_inputs`; events and statistics are kept."""
    bodies, limits = physics_inputs(result.motions, fighters, libraries)
    motions = simulate(result.motions, result.events, result.fps, bodies=bodies,
                       speed_limits=limits)
    return dataclasses.replace(result, motions=motions)
