"""Ingest benchmark: accuracy against the sample performers' labels, figures on real CMU
capture, and the speed of ingesting a paper-sized (7-minute) take.

Run: ``python benchmarks/bench_ingest.py [--seeds 1 2 3] [--minutes 7]``. Prints three tables;
the speed table gives seconds and the ratio of capture time to ingest time measured in this
run (the target is a 7-minute take in under 20 s).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

import reference_metrics
from analysis_eval import score
from conftest import CMU_TAKES, MOCAP_DIR

from usdfight.analysis.library import build_library
from usdfight.motion.bvh import read_bvh
from usdfight.synth import generate_take


def sample_table(seeds: list[int]) -> None:
    """Boundary F1 and accuracies per performer, mean over seeds of 60-second takes."""
    print("sample performers (60 s takes), mean over seeds", seeds)
    print(f"{'performer':<10} {'F1@0.1s':>8} {'kind':>6} {'label':>6} {'hgt+dir':>8} "
          f"{'act/s':>6}")
    for performer in ("energetic", "tired", "runner"):
        rows = []
        for seed in seeds:
            clip, segments = generate_take(performer, 60.0, seed)
            library, _ = build_library([clip], "bench", performer)
            rows.append(score(library, segments, clip.fps, clip.frame_count))
        mean = {key: float(np.nanmean([row[key] for row in rows])) for key in rows[0]}
        print(f"{performer:<10} {mean['boundary_f1']:>8.2f} {mean['kind']:>6.2f} "
              f"{mean['label']:>6.2f} {mean['height_direction']:>8.2f} "
              f"{mean['actions_per_second']:>6.2f}")


def cmu_table() -> None:
    """Actions per minute, cuts in reference double support, lengths, attack share, graph."""
    print("\nreal CMU capture")
    print(f"{'take':<6} {'act/min':>8} {'cuts in DS':>10} {'len s':>11} {'attacks':>8} "
          f"{'LSCC':>6} {'node cm':>8}")
    for key, name in CMU_TAKES.items():
        path = MOCAP_DIR / name
        if not path.is_file():
            print(f"{key:<6} (missing: {path})")
            continue
        clip = read_bvh(path)
        library, report = build_library([clip], "cmu", "cmu")
        double = reference_metrics.double_support_mask(reference_metrics.load_bvh(path))
        cuts = sorted({a.start for a in library.actions} | {a.end for a in library.actions})[1:-1]
        seconds = [(a.end - a.start) / clip.fps for a in library.actions]
        attacks = Counter(a.kind for a in library.actions)["attack"] / len(library.actions)
        print(f"{key:<6} {len(library.actions) / (clip.duration / 60):>8.1f} "
              f"{np.mean(double[cuts]):>10.3f} {min(seconds):>5.2f}-{max(seconds):<5.2f} "
              f"{attacks:>8.2f} {report['lscc_share_before_repair']:>6.2f} "
              f"{report['max_node_rms_m'] * 100:>8.1f}")


def speed_table(minutes: float) -> None:
    """Seconds to analyse and write a take of ``minutes`` minutes (energetic performer)."""
    from usdfight.usd.library_io import write_library

    clip, _ = generate_take("energetic", minutes * 60.0, 1)
    start = time.perf_counter()
    library, report = build_library([clip], "bench", "energetic")
    analysed = time.perf_counter()
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "bench.usdc"
        write_library(out, library)
        written = time.perf_counter()
        size = out.stat().st_size
    total = written - start
    print(f"\ningest speed: {minutes:g}-minute take, {clip.frame_count} frames, "
          f"{len(library.actions)} actions, {len(library.counters)} counters")
    print(f"{'analyse s':>10} {'write s':>8} {'total s':>8} {'capture/ingest':>15} {'MB':>6}")
    print(f"{analysed - start:>10.2f} {written - analysed:>8.2f} {total:>8.2f} "
          f"{clip.duration / total:>15.1f} {size / 1e6:>6.1f}")
    del report


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--minutes", type=float, default=7.0)
    args = parser.parse_args()
    sample_table(args.seeds)
    cmu_table()
    speed_table(args.minutes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
