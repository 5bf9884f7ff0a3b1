"""Retargeting onto production characters: speed, and where landed blows land on other sizes.

Two tables, every figure measured in this run:

1. **Speed**: 3,600 frames (60 s at 60 fps) of the energetic sample library's first take
   retargeted onto a 24-joint SMPL-named character (joint matching included), median of
   ``--repeats`` runs, against the 2 s target.
2. **Landed hits on scaled characters**: the character demo shot (``stages/demo/
   characters.usda``, 10 s, physics on) solved with both fighters' characters scaled to 0.8, 0.9, 1.0, 1.1 and
   1.25 times the 1.75 m capture (Mixamo and Unreal namings, capture proportions), and the
   plain demo shot (the capture itself) for comparison. At every ``hit`` event the gap from
   the striking hand's or foot's capsule (the actor's physics body, the effector's side) to
   the target's nearest body capsule is measured on the written motion read back through
   UsdSkel: negative inside the target, positive in the air. Printed: hits, the median and
   95th percentile of the absolute gap, the largest air gap and deepest penetration, and the
   share of hits within 3 cm of the surface (the target is all of them).

Each case is solved with seeds 1 to ``--seeds``. Run:
``python benchmarks/bench_retarget.py [--frames 1:600] [--seeds 3] [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from usdfight import api
from usdfight.motion.joint_match import match_joints
from usdfight.motion.retarget import retarget_motion
from usdfight.physics.bodies import body_capsules, segment_closest_params, segment_ends
from usdfight.synth.character import character_mesh, character_skeleton
from usdfight.usd.character import write_character
from usdfight.usd.solved import read_solved

REPO = Path(__file__).resolve().parents[1]
SCALES = (0.8, 0.9, 1.0, 1.1, 1.25)
CAPTURE_HEIGHT_M = 1.75
SPEED_TARGET_S = 2.0
SURFACE_TOLERANCE_M = 0.03


def speed_table(repeats: int) -> None:
    """Time 3,600 frames onto 24 joints."""
    from pxr import Usd

    from usdfight.usd.library_io import read_library

    stage = Usd.Stage.Open(str(REPO / "stages" / "libraries" / "energetic.usdc"))
    library = read_library(stage)
    take = library.takes[0]
    frames = 3600
    lrot, lpos = take.lrot[:frames], take.lpos[:frames]
    rig = character_skeleton("smpl", 1.8, "A")
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        match = match_joints(take.skeleton, rig.skeleton)
        retarget_motion(lrot, lpos, take.skeleton, rig.skeleton, match, rig.rest_lrot)
        times.append(time.perf_counter() - start)
    median = statistics.median(times)
    print(f"{'frames':>6} {'capture joints':>14} {'character joints':>16} {'median s':>9} "
          f"{'target s':>8} {'target/median':>13}")
    print(f"{lrot.shape[0]:>6} {take.skeleton.joint_count:>14} {rig.skeleton.joint_count:>16} "
          f"{median:>9.3f} {SPEED_TARGET_S:>8.1f} {SPEED_TARGET_S / median:>13.1f}")


def _scaled_stages(folder: Path, scale: float) -> Path:
    """A copy of the stages whose two sample characters are ``scale`` times the capture."""
    stages = folder / "stages"
    shutil.copytree(REPO / "stages", stages,
                    ignore=shutil.ignore_patterns("crowd", "scenarios", "*.py"))
    for name, naming in (("brawler", "mixamo"), ("scrapper", "unreal")):
        rig = character_skeleton(naming, CAPTURE_HEIGHT_M * scale, "A" if naming == "mixamo"
                                 else "T", leg_ratio=1.0)
        write_character(stages / "characters" / f"{name}.usda", rig, character_mesh(rig),
                        name=name.capitalize())
    return stages / "demo" / "characters.usda"


def hit_gaps(shot: Path, out: Path, frames: str, seed: int) -> np.ndarray:
    """Gap, metres, between the striking limb and the target's body at every hit."""
    result = api.solve_shot(shot, out, frames=frames, seed=seed)
    setup = result.setup
    solved = read_solved(out)
    by_path = {fighter.path: fighter for fighter in solved.fighters}
    bodies, effectors = {}, {}
    for fighter in setup.fighters:
        library = setup.libraries[fighter.library]
        bodies[fighter.path] = body_capsules(library.skeleton, library.joints,
                                             dict(fighter.body_radii))
        effectors[fighter.path] = {action.name: action.effector for action in library.actions}
    gaps = []
    for event in solved.events:
        if event.kind != "hit":
            continue
        actor, target = by_path[event.actor], by_path[event.target]
        frame = min(round(event.time * solved.fps), actor.gpos.shape[0] - 1)
        actor_body, target_body = bodies[event.actor], bodies[event.target]
        names = [token.rsplit("/", 1)[-1] for token in actor.joint_tokens]
        effector = effectors[event.actor].get(event.action, "")
        a0, a1 = segment_ends(actor_body, actor.gpos[frame])
        limbs = [s for s, part in enumerate(actor_body.part) if part in ("hand", "foot")]
        if effector in names:
            point = actor.gpos[frame, names.index(effector)]
            limbs = [min(limbs, key=lambda s: _segment_distance(a0[s], a1[s], point))]
        b0, b1 = segment_ends(target_body, target.gpos[frame])
        best = np.inf
        for s in limbs:
            u, v = segment_closest_params(a0[s][None], a1[s][None], b0, b1)
            pa = a0[s] + u[:, None] * (a1[s] - a0[s])
            pb = b0 + v[:, None] * (b1 - b0)
            gap = np.linalg.norm(pa - pb, axis=-1) - actor_body.radius[s] - target_body.radius
            best = min(best, float(gap.min()))
        gaps.append(best)
    return np.array(gaps)


def _segment_distance(p0: np.ndarray, p1: np.ndarray, point: np.ndarray) -> float:
    s, _ = segment_closest_params(p0, p1, point, point)
    return float(np.linalg.norm(p0 + s * (p1 - p0) - point))


def hits_table(frames: str, seeds: int) -> None:
    print(f"\n{'character':<16} {'hits':>5} {'|gap| p50 cm':>12} {'|gap| p95 cm':>12} "
          f"{'air max cm':>10} {'deepest cm':>10} {'within 3 cm':>11}")
    with tempfile.TemporaryDirectory() as folder:
        cases = [("capture (none)", REPO / "stages" / "demo" / "shot.usda")]
        for scale in SCALES:
            cases.append((f"{scale:g} x capture", _scaled_stages(Path(folder) / f"s{scale}",
                                                                 scale)))
        for name, shot in cases:
            gaps = np.concatenate([
                hit_gaps(shot, Path(folder) / f"{name.replace(' ', '_')}_{seed}" / "out.usda",
                         frames, seed) for seed in range(1, seeds + 1)])
            if gaps.size == 0:
                print(f"{name:<16} {0:>5}")
                continue
            magnitude = np.abs(gaps) * 100.0
            print(f"{name:<16} {gaps.size:>5} {np.median(magnitude):>12.1f} "
                  f"{np.percentile(magnitude, 95):>12.1f} {max(gaps.max(), 0.0) * 100:>10.1f} "
                  f"{max(-gaps.min(), 0.0) * 100:>10.1f} "
                  f"{np.mean(np.abs(gaps) <= SURFACE_TOLERANCE_M):>11.0%}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", default="1:600", help="solved frames (default 1:600)")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 1..N per case (default 3)")
    parser.add_argument("--repeats", type=int, default=5, help="timing runs (default 5)")
    args = parser.parse_args()
    speed_table(args.repeats)
    hits_table(args.frames, args.seeds)


if __name__ == "__main__":
    main()
