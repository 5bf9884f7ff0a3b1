"""Director's beats benchmark (issue 19): share of random feasible beats met, and the
planning cost with beats against the same bouts without them.

Bouts are the demo shot's pair (``stages/demo/shot.usda``, 60 fps) over ``--frames``
frames, each with ``--per-bout`` random ``hit`` beats: a random actor (its opponent the
target), a label drawn from the attack labels the actor's library has, a frame drawn in
its own slice of the bout (slices at least 1.5 s apart, the first after 1 s, the last 0.5 s
before the end, so every beat is feasible), tolerance 12 frames. Each bout is solved twice
with the same seed, with and without its beats; planning cost is CPU seconds (and search
nodes) per second of animation, the kernels compiled and the tables measured before timing.

Run: ``python benchmarks/bench_beats.py [--beats 200] [--per-bout 4] [--frames 600]``
Target: at least 95% of the beats met, cost ratio (with / without) at most 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from usdfight.plan import solve_bout
from usdfight.plan.cache import PlannerCache
from usdfight.records import Beat
from usdfight.usd.shot import read_shot

SHOT = REPO / "stages" / "demo" / "shot.usda"
TOLERANCE = 12.0


def random_beats(setup, rng: np.random.Generator, count: int, frames: int) -> list[Beat]:
    """``count`` feasible random hit beats over a bout of ``frames`` frames."""
    fps = setup.fps
    first, last = fps * 1.0, frames - 1 - fps * 0.5
    span = (last - first) / count
    beats = []
    for k in range(count):
        actor = setup.fighters[int(rng.integers(len(setup.fighters)))]
        target = next(f for f in setup.fighters if f.team != actor.team)
        labels = sorted({a.label for a in setup.libraries[actor.library].actions
                         if a.kind == "attack"})
        label = labels[int(rng.integers(len(labels)))]
        lo = first + k * span
        hi = lo + max(span - 1.5 * fps, 1.0)
        frame = float(round(rng.uniform(lo, hi)))
        beats.append(Beat(path=f"/Beats/b{k}", actor=actor.path, target=target.path,
                          event="hit", label=label, frame=frame, tolerance=TOLERANCE))
    return beats


def solve(setup, frames: int, seed: int, beats, cache) -> tuple[float, int, object]:
    t0 = time.process_time()
    result = solve_bout(setup.fighters, setup.libraries, frames, setup.fps, seed, beats=beats,
                        cache=cache)
    return time.process_time() - t0, int(result.stats["nodes"]), result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beats", type=int, default=200, help="beats in all (default 200)")
    parser.add_argument("--per-bout", type=int, default=4, help="beats per bout (default 4)")
    parser.add_argument("--frames", type=int, default=600, help="frames per bout (default 600)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    setup = read_shot(SHOT)
    cache = PlannerCache()
    solve(setup, 60, 0, None, cache)  # compile the kernels, measure the tables
    rng = np.random.default_rng(args.seed)
    bouts = max(1, -(-args.beats // args.per_bout))
    met = total = 0
    cpu = {False: 0.0, True: 0.0}
    nodes = {False: 0, True: 0}
    offs = []
    for b in range(bouts):
        count = min(args.per_bout, args.beats - b * args.per_bout)
        beats = random_beats(setup, rng, count, args.frames)
        seed = int(rng.integers(1 << 30))
        for with_beats in (False, True):
            seconds, n, result = solve(setup, args.frames, seed, beats if with_beats else None,
                                       cache)
            cpu[with_beats] += seconds
            nodes[with_beats] += n
        met += sum(d.met for d in result.beats)
        total += len(result.beats)
        offs += [d.off_by for d in result.beats if not d.met and d.off_by is not None]
        print(f"bout {b + 1}/{bouts}: {sum(d.met for d in result.beats)}/{len(result.beats)} "
              "met", file=sys.stderr)
    animation = bouts * (args.frames - 1) / setup.fps
    share = met / max(total, 1)
    ratio = cpu[True] / max(cpu[False], 1e-9)
    print(f"\n{total} random hit beats in {bouts} bouts of {args.frames} frames at "
          f"{setup.fps:g} fps (tolerance {TOLERANCE:g} frames), demo pair\n")
    print("| measure | without beats | with beats | ratio | target |")
    print("|---|---|---|---|---|")
    print(f"| beats met | - | {met}/{total} ({100 * share:.1f}%) | - | >= 95% "
          f"{'met' if share >= 0.95 else 'NOT met'} |")
    print(f"| CPU s per animation s | {cpu[False] / animation:.3f} | "
          f"{cpu[True] / animation:.3f} | {ratio:.2f} | <= 2 "
          f"{'met' if ratio <= 2 else 'NOT met'} |")
    print(f"| search nodes per animation s | {nodes[False] / animation:.0f} | "
          f"{nodes[True] / animation:.0f} | {nodes[True] / max(nodes[False], 1):.2f} | - |")
    if offs:
        print(f"\nunmet beats' nearest misses: median {np.median(offs):.0f} frames off the "
              f"window ({len(offs)} of {total - met} unmet had an event of the kind)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
