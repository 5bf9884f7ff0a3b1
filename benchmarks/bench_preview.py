"""Preview speed: frames per second at 640x360, image writing included (target: 20 or more).

Usage::

    python benchmarks/bench_preview.py [SOLVED.usda] [--frames N]

With a solved shot (``usdfight solve`` output) it renders that shot; without one it builds a
shot from the real CMU capture in ../shared/mocap (subject 14 boxing, two and eight
fighters facing each other in pairs). Prints one table: each configuration's frames, seconds,
frames per second, its ratio to the plain render (no image written) measured in the same
run, and CPU milliseconds per frame over all threads (llvmpipe renders on the CPU with
several threads, so on a busy machine the CPU figure is the steadier one; the header prints
the load average).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from usdfight.preview.dailies import PreviewOptions, render_preview
from usdfight.preview.render import FrameRenderer
from usdfight.records import Event, SolvedFighter, SolvedShot

SIZE = (640, 360)
CMU_TAKE = REPO.parent / "shared" / "mocap" / "cmu_14_01_boxing_subject14.bvh"


def capture_shot(fighter_count: int, frames: int) -> SolvedShot:
    """Pairs of CMU boxers facing each other 1.2 m apart, pairs 3 m apart, with some hits."""
    from usdfight.analysis.joints import detect_joints
    from usdfight.motion.bvh import read_bvh
    from usdfight.physics.bodies import fighter_capsules

    clip = read_bvh(CMU_TAKE)
    joints = detect_joints(clip.skeleton)
    pairs, along, radii = fighter_capsules(clip.skeleton, joints)
    _, gpos = clip.global_transforms()
    fighters, events = [], []
    for index in range(fighter_count):
        start = 300 + 97 * index
        motion = gpos[start:start + frames].copy()
        motion -= motion[:1, joints.hips] * [1.0, 0.0, 1.0]
        if index % 2:
            motion[..., [0, 2]] *= -1.0  # turn half a circle to face the partner
        pair, side = divmod(index, 2)
        motion += [(side - 0.5) * 1.2, 0.0, -3.0 * pair]
        path = f"/World/{'Red' if side == 0 else 'Blue'}{pair + 1}"
        fighters.append(SolvedFighter(path, "red" if side == 0 else "blue", motion, pairs,
                                       radii, joints.head, along))
    for second in np.arange(0.5, frames / clip.fps, 1.0):
        hit_frame = int(second * clip.fps)
        target = fighters[1]
        events.append(Event(float(second), "hit", fighters[0].path, target.path, "jab", 2.0,
                            tuple(target.gpos[hit_frame, joints.head].tolist())))
    return SolvedShot("cmu_pairs", 1001 + np.arange(frames), clip.fps, fighters, events)


def time_render_only(shot: SolvedShot, anti_aliasing: bool = False) -> tuple[float, float]:
    """Wall and CPU seconds (all threads) to render every frame without writing anything."""
    with FrameRenderer(shot, SIZE, anti_aliasing=anti_aliasing) as renderer:
        renderer.render(0)  # shader compilation is not per frame
        wall, cpu = time.perf_counter(), time.process_time()
        for frame in range(shot.frame_count):
            renderer.render(frame)
        return time.perf_counter() - wall, time.process_time() - cpu


def time_preview(shot: SolvedShot, folder: Path, **options) -> tuple[float, float]:
    """Wall and CPU seconds for :func:`render_preview` (scene build, render, write)."""
    wall, cpu = time.perf_counter(), time.process_time()
    render_preview(shot, PreviewOptions(folder, size=SIZE, **options))
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("solved", nargs="?", help="a solved shot to render")
    parser.add_argument("--frames", type=int, default=120, help="frames per configuration")
    args = parser.parse_args()
    shots = []
    if args.solved:
        from usdfight.usd.solved import read_solved

        shot = read_solved(args.solved)
        last = shot.time_codes[min(args.frames, shot.frame_count) - 1]
        shots.append(read_solved(args.solved, frames=(shot.time_codes[0], last)))
    else:
        if not CMU_TAKE.is_file():
            print(f"no solved shot given and no capture at {CMU_TAKE}", file=sys.stderr)
            return 2
        shots += [capture_shot(2, args.frames), capture_shot(8, args.frames)]
    try:
        import imageio_ffmpeg  # noqa: F401
        has_video = True
    except ImportError:
        has_video = False
    load = os.getloadavg()[0]
    print(f"preview at {SIZE[0]}x{SIZE[1]}, {os.cpu_count()} CPUs, load average {load:.2f}")
    print(f"{'shot':<12} {'fighters':>8} {'configuration':<28} {'frames':>6} {'seconds':>8} "
          f"{'frames/s':>9} {'vs render':>9} {'cpu ms/frame':>12}")
    for shot in shots:
        with tempfile.TemporaryDirectory() as temp:
            folder = Path(temp)
            plain = time_render_only(shot)
            base = plain[0]
            rows = [("render only (no files)", plain),
                    ("render only, with FXAA", time_render_only(shot, anti_aliasing=True)),
                    ("PNG frames (default)", time_preview(shot, folder / "png")),
                    ("EXR half frames", time_preview(shot, folder / "exr", exr=True))]
            if has_video:
                rows.append(("PNG frames + mp4", time_preview(shot, folder / "mp4",
                                                              mp4=folder / "movie.mp4")))
            for label, (seconds, cpu) in rows:
                rate = shot.frame_count / seconds
                print(f"{shot.name:<12} {len(shot.fighters):>8} {label:<28} {shot.frame_count:>6} "
                      f"{seconds:>8.2f} {rate:>9.1f} {base / seconds:>9.2f} "
                      f"{1000 * cpu / shot.frame_count:>12.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
