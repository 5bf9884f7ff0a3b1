"""Two singly captured takes staged face to face, with hits: physics inputs without a solver.

Used by the physics tests and ``benchmarks/bench_physics.py`` to exercise contact physics
on real capture: each take is turned and moved so its performers start facing each other
``gap_m`` apart (close enough that the kinematic bodies pass through each other), and
synthetic ``hit`` events land on the opponent's head along the line between the fighters.
"""

from __future__ import annotations

import numpy as np

from usdfight.analysis.bodyframe import headings
from usdfight.motion.floor import place_on_floor
from usdfight.motion.skeleton import Clip, fk
from usdfight.records import Event, FighterMotion, JointMap


def staged_motion(clip: Clip, joints: JointMap, path: str, position: tuple[float, float],
                  heading: float, team: str = "") -> FighterMotion:
    """``clip`` turned about Y and moved so frame 0 has its hips over ``position`` (x, z; m),
    facing ``heading`` (radians, 0 along +Z)."""
    _, gpos = fk(clip.lrot[:1], clip.lpos[:1], clip.skeleton.parents)
    turn = heading - float(headings(gpos, joints)[0])
    root = int(np.flatnonzero(clip.skeleton.parents < 0)[0])
    start = clip.lpos[0, root, [0, 2]]
    lrot, lpos = place_on_floor(clip.lrot, clip.lpos, root, start, turn, position)
    return FighterMotion(path, clip.skeleton, joints, lrot, lpos, team)


def face_to_face(clip_a: Clip, joints_a: JointMap, clip_b: Clip, joints_b: JointMap,
                 gap_m: float = 0.6) -> list[FighterMotion]:
    """Two motions of equal length starting ``gap_m`` metres apart along Z, facing each other."""
    frames = min(clip_a.frame_count, clip_b.frame_count)
    a = staged_motion(clip_a.slice(0, frames), joints_a, "/Shot/Fighters/A", (0.0, -0.5 * gap_m),
                      0.0, "red")
    b = staged_motion(clip_b.slice(0, frames), joints_b, "/Shot/Fighters/B", (0.0, 0.5 * gap_m),
                      np.pi, "blue")
    return [a, b]


def head_hits(motions: list[FighterMotion], times: list[float], fps: float,
              speed: float = 7.0) -> list[Event]:
    """``hit`` events at ``times`` (s), alternately A on B and B on A, landing on the head.

    The point is the struck head joint's planned position, the velocity ``speed`` m/s
    horizontal from the striker's head toward it.
    """
    heads = []
    for motion in motions:
        _, gpos = fk(motion.lrot, motion.lpos, motion.skeleton.parents)
        heads.append(gpos[:, motion.joints.head])
    events = []
    for n, time in enumerate(times):
        actor, target = (0, 1) if n % 2 == 0 else (1, 0)
        k = min(round(time * fps), heads[0].shape[0] - 1)
        direction = heads[target][k] - heads[actor][k]
        direction[1] = 0.0
        direction /= max(float(np.linalg.norm(direction)), 1e-9)
        events.append(Event(time=time, kind="hit", actor=motions[actor].fighter,
                            target=motions[target].fighter, damage=speed,
                            point=tuple(float(v) for v in heads[target][k]),
                            velocity=tuple(float(v) for v in speed * direction)))
    return events
