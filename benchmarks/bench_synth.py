"""How long the sample performers take to generate: a 7-minute take of each, timed in one run.

Prints, per performer, the frames, the seconds to author and solve the take, the seconds to
write it as BVH, and the ratio of take length to generation time (how many times faster
than real time). Run: ``python benchmarks/bench_synth.py [--seconds 420]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from usdfight.motion.bvh import write_bvh
from usdfight.synth import PERFORMERS, generate_take


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=420.0, help="take length (default 420)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    print(f"{'performer':<10} {'frames':>7} {'generate s':>10} {'bvh write s':>11} "
          f"{'x real time':>11} {'segments':>8}")
    with tempfile.TemporaryDirectory() as folder:
        for performer in PERFORMERS:
            start = time.perf_counter()
            clip, segments = generate_take(performer, args.seconds, args.seed)
            generated = time.perf_counter() - start
            start = time.perf_counter()
            write_bvh(Path(folder) / f"{performer}.bvh", clip)
            written = time.perf_counter() - start
            print(f"{performer:<10} {clip.frame_count:>7} {generated:>10.2f} {written:>11.2f} "
                  f"{args.seconds / generated:>11.1f} {len(segments):>8}")


if __name__ == "__main__":
    main()
