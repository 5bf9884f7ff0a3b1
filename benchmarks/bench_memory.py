"""Peak memory of ingesting a long take: a 30-minute energetic sample take is synthesised,
then ``usdfight ingest`` (:func:`usdfight.api.ingest`) runs on it in a child process, and
the child's peak resident set
(``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss``) is printed beside the take's own size,
so the ratio shows how much working memory ingest needs per byte of capture.

Run: ``python benchmarks/bench_memory.py [--seconds 1800]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run_child(function: str, **arguments) -> tuple[float, float]:
    """Call ``usdfight.api.<function>(**arguments)`` in a fresh process; (wall seconds, peak
    RSS MiB)."""
    code = ("import json, resource, sys; from usdfight import api; "
            "getattr(api, sys.argv[1])(**json.loads(sys.argv[2])); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    start = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", code, function, json.dumps(arguments)],
                         capture_output=True, text=True, env=env, check=False)
    if run.returncode != 0:
        raise SystemExit(f"usdfight.api.{function} failed: {run.stderr.strip()[-400:]}")
    peak_kib = float(run.stderr.strip().splitlines()[-1])
    return time.perf_counter() - start, peak_kib / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1800.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        take = Path(folder) / "long.bvh"
        synth_s, synth_mib = run_child("synth", performer="energetic", output=str(take),
                                       seconds=args.seconds)
        take_mib = take.stat().st_size / 2**20
        frames = int(args.seconds * 60)
        ingest_s, ingest_mib = run_child("ingest", takes=[str(take)], performer="long",
                                         output=str(Path(folder) / "long.usdc"))
        array_mib = frames * 22 * 7 * 8 / 2**20  # (F, J, 4+3) float64 local transforms
        print(f"{'step':8s} {'seconds':>8s} {'peak RSS MiB':>13s} {'RSS / take size':>16s}")
        print(f"{'synth':8s} {synth_s:8.1f} {synth_mib:13.0f} {synth_mib / take_mib:16.1f}")
        print(f"{'ingest':8s} {ingest_s:8.1f} {ingest_mib:13.0f} {ingest_mib / take_mib:16.1f}")
        print(f"take: {args.seconds:g} s, {frames} frames, BVH {take_mib:.0f} MiB, local "
              f"transforms as float64 arrays {array_mib:.0f} MiB")


if __name__ == "__main__":
    main()
