"""Tiny hand-made motion libraries for the planner's unit tests (no synth, no analysis).

A 13-joint stick boxer at 30 fps performs a short take of procedural actions (guard, steps,
turns, a long right straight, a short left hook, a high block, a duck and three hit
reactions), each action its own segment, every boundary in one pose node, and a two-row
counter table. ``speed`` below 1 makes a slower (tired) performer.
"""

from __future__ import annotations

import numpy as np

from usdfight.motion.rotations import quat_from_yaw
from usdfight.motion.skeleton import Clip, Skeleton
from usdfight.records import Action, Counter, Fighter, JointMap, MotionLibrary, Style

NAMES = ("Hips", "Spine", "Head", "LeftShoulder", "LeftHand", "RightShoulder", "RightHand",
         "LeftUpLeg", "LeftFoot", "LeftToe", "RightUpLeg", "RightFoot", "RightToe")
PARENTS = (-1, 0, 1, 1, 3, 1, 5, 0, 7, 8, 0, 10, 11)
OFFSETS = ((0, 1.0, 0), (0, 0.25, 0), (0, 0.45, 0), (0.18, 0.2, 0), (0, -0.1, 0.3),
           (-0.18, 0.2, 0), (0, -0.1, 0.3), (0.1, 0, 0), (0, -0.92, 0), (0, -0.05, 0.12),
           (-0.1, 0, 0), (0, -0.92, 0), (0, -0.05, 0.12))
JOINTS = JointMap(hips=0, head=2, left_foot=8, right_foot=11, left_toe=9, right_toe=12,
                  left_hand=4, right_hand=6, left_shoulder=3, right_shoulder=5, left_hip=7,
                  right_hip=10)
FPS = 30.0


def skeleton() -> Skeleton:
    """The stick boxer's skeleton (metres, Y up, facing +Z)."""
    return Skeleton(NAMES, np.array(PARENTS), np.array(OFFSETS, dtype=float))


def _tent(s: np.ndarray, peak: float) -> np.ndarray:
    """0 -> 1 at ``peak`` -> 0 over s in [0, 1]."""
    return np.where(s <= peak, s / peak, (1 - s) / (1 - peak))


# name: (kind, label, frames, dx, dz, turn, height, direction, range, effector, hit, protect)
SPECS = (
    ("guard", "transition", "guard", 15, 0.0, 0.0, 0.0, "none", "none", "none", "", -1, (0, 0)),
    ("stepForward", "transition", "stepForward", 15, 0.0, 0.3, 0.0, "none", "none", "none", "", -1,
     (0, 0)),
    ("stepBack", "transition", "stepBack", 15, 0.0, -0.3, 0.0, "none", "none", "none", "", -1,
     (0, 0)),
    ("stepLeft", "transition", "stepLeft", 15, 0.3, 0.0, 0.0, "none", "none", "none", "", -1,
     (0, 0)),
    ("stepRight", "transition", "stepRight", 15, -0.3, 0.0, 0.0, "none", "none", "none", "", -1,
     (0, 0)),
    ("turnLeft", "transition", "turnLeft", 12, 0.0, 0.0, 0.5, "none", "none", "none", "", -1,
     (0, 0)),
    ("turnRight", "transition", "turnRight", 12, 0.0, 0.0, -0.5, "none", "none", "none", "", -1,
     (0, 0)),
    ("straight", "attack", "straight", 12, 0.0, 0.05, 0.0, "high", "middle", "long", "RightHand",
     5, (0, 0)),
    ("hook", "attack", "hook", 10, 0.0, 0.0, 0.0, "high", "right", "short", "LeftHand", 4, (0, 0)),
    ("block", "defense", "block", 12, 0.0, 0.0, 0.0, "high", "middle", "none", "", -1,
     (0.05, 0.35)),
    ("duck", "defense", "duck", 12, 0.0, 0.0, 0.0, "high", "right", "none", "", -1, (0.1, 0.3)),
    ("headSnap", "reaction", "headSnap", 12, 0.0, -0.15, 0.0, "high", "none", "none", "", -1,
     (0, 0)),
    ("bodyHit", "reaction", "bodyHit", 12, 0.0, -0.1, 0.0, "middle", "none", "none", "", -1,
     (0, 0)),
    ("stagger", "reaction", "stagger", 20, 0.0, -0.4, 0.0, "high", "none", "none", "", -1, (0, 0)),
)


def library(name: str = "boxer", speed: float = 1.0, with_reactions: bool = True,
            with_counters: bool = True, repeats: int = 1) -> MotionLibrary:
    """A procedural stick-boxer library; ``speed`` < 1 slows every action down."""
    skel = skeleton()
    frames_rot, frames_pos = [], []
    actions = []
    x = z = heading = 0.0
    frame = 0
    specs = [s for s in SPECS if with_reactions or s[1] != "reaction"]
    index = 0
    for _ in range(repeats):
        for spec in specs:
            (_, kind, label, frames, dx, dz, turn, height, direction, rng, effector,
             hit, protect) = spec
            frames = max(round(frames / speed), 4)
            hit_frame = round(hit / speed) if hit >= 0 else -1
            s = np.linspace(0.0, 1.0, frames + 1)
            smooth = s * s * (3 - 2 * s)
            for i, si in enumerate(s[:-1]):
                h = heading + turn * smooth[i]
                cos, sin = np.cos(heading), np.sin(heading)
                bx, bz = dx * smooth[i], dz * smooth[i]
                lrot = np.tile([0.0, 0.0, 0.0, 1.0], (len(NAMES), 1))
                lrot[0] = quat_from_yaw(h)
                lpos = np.array(OFFSETS, dtype=float)
                lpos[0] = [x + bx * cos + bz * sin, 1.0, z - bx * sin + bz * cos]
                if label == "straight":
                    lpos[6, 2] += 0.5 * _tent(np.array(si), 0.5)
                    lpos[6, 1] += 0.1 * _tent(np.array(si), 0.5)
                elif label == "hook":
                    lpos[4, 0] -= 0.25 * _tent(np.array(si), 0.5)
                    lpos[4, 2] += 0.2 * _tent(np.array(si), 0.5)
                    lpos[4, 1] += 0.1 * _tent(np.array(si), 0.5)
                elif label == "block":
                    lpos[4, 1] += 0.15 * _tent(np.array(si), 0.5)
                    lpos[6, 1] += 0.15 * _tent(np.array(si), 0.5)
                elif label == "duck":
                    lpos[0, 1] -= 0.35 * _tent(np.array(si), 0.5)
                frames_rot.append(lrot)
                frames_pos.append(lpos)
            cos, sin = np.cos(heading), np.sin(heading)
            x, z = x + dx * cos + dz * sin, z - dx * sin + dz * cos
            heading += turn
            actions.append(Action(name=f"a{index:04d}", take=0, start=frame, end=frame + frames,
                                  kind=kind, label=label, height=height, direction=direction,
                                  range=rng, effector=effector, hit_frame=hit_frame,
                                  start_node=0, end_node=0,
                                  protect=(protect[0] / speed, protect[1] / speed)))
            frame += frames
            index += 1
    last_rot = frames_rot[-1].copy()
    last_rot[0] = quat_from_yaw(heading)
    last_pos = np.array(OFFSETS, dtype=float)
    last_pos[0] = [x, 1.0, z]
    frames_rot.append(last_rot)
    frames_pos.append(last_pos)
    take = Clip(skel, np.array(frames_rot), np.array(frames_pos), FPS, name=name)
    by_label = {}
    for action in actions:
        by_label.setdefault(action.label, []).append(action.name)
    counters = []
    if with_counters:
        counters = [
            Counter("c_straight_block", tuple(by_label["straight"]), tuple(by_label["block"]),
                    (-0.3 / speed, 0.15 / speed), 1.0, "automatic"),
            Counter("c_hook_duck", tuple(by_label["hook"]), tuple(by_label["duck"]),
                    (-0.25 / speed, 0.1 / speed), 1.0, "automatic"),
        ]
    return MotionLibrary(name=name, performer=name, skeleton=skel, joints=JOINTS, takes=[take],
                         actions=actions, counters=counters, fps=FPS, source="plan_fixtures")


def fighter(path: str, position=(0.0, 0.0), heading: float = 0.0, team: str = "",
            library: str = "boxer", depth: int = 2, temperature: float = 0.0,
            reaction_library: str = "", **style) -> Fighter:
    """A fighter bound to a fixture library with a general boxer style."""
    return Fighter(path=path, library=library,
                   style=Style(name="general", depth=depth, temperature=temperature, **style),
                   team=team or path, position=tuple(position), heading=heading,
                   reaction_library=reaction_library)


def facing_pair(distance: float = 1.0, depth_a: int = 2, depth_b: int = 2, **style):
    """Two fighters ``distance`` metres apart on the x axis, facing each other."""
    a = fighter("/Shot/A", (-distance / 2, 0.0), np.pi / 2, depth=depth_a, **style)
    b = fighter("/Shot/B", (distance / 2, 0.0), -np.pi / 2, depth=depth_b, **style)
    return a, b
