"""Dying workers survived: kill a random pool worker with SIGKILL in N crowd solves and count
how many still finish byte-identical to an undisturbed solve, and what each fault cost.

    python benchmarks/bench_faults.py                      # 20 solves of the brawl
    python benchmarks/bench_faults.py --solves 5 --references 1

Each solve is a real ``usdfight solve SHOT --workers N`` process; once its pool workers are
up, one of them (chosen at random, seeded) is killed after a random delay within the first
:data:`KILL_WITHIN` of the undisturbed solve's pool time. The table lists, per solve, when the kill landed, whether
the worker was solving a group (then solved again), idle (then only replaced) or the pool
closing (the kill after its last group: nothing lost), the work lost (how long the killed
worker had been on its group, as the pool reports it), the exit code, whether every output
file matches the undisturbed solve byte for byte, the wall time and the fault's wall-time
cost (wall time minus the median of the undisturbed solves; on a shared machine the spread
of the undisturbed solves, printed too, bounds what it can resolve).
Needs psutil (the ``dev`` extra).
"""

from __future__ import annotations

import argparse
import contextlib
import random
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
KILL_WITHIN = 0.6
"""The kill comes within this share of the undisturbed pool time (a faster run on a shared
machine may otherwise finish first: such a solve is listed as "no kill")."""


def solve_argv(shot: str, out: Path, frames: str, workers: int, physics: bool) -> list[str]:
    argv = [sys.executable, "-m", "usdfight.cli", "solve", shot, "-o", str(out), "--frames",
            frames, "--workers", str(workers), "--quiet"]
    return argv if physics else [*argv, "--no-physics"]


def pool_workers(process: psutil.Process) -> list[psutil.Process]:
    """The solve's pool workers: its grandchildren (children of the forkserver)."""
    try:
        return [p for p in process.children(recursive=True)
                if p.ppid() != process.pid and p.status() != psutil.STATUS_ZOMBIE]
    except psutil.NoSuchProcess:
        return []


def outputs(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def run_solve(argv: list[str], workers: int, kill_after: float | None,
              rng: random.Random) -> dict:
    """One solve; ``kill_after`` seconds after its workers are up, SIGKILL one random worker.
    Returns timings (``pool``: how long workers were seen) and what happened."""
    started = time.perf_counter()
    child = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True, cwd=REPO)
    parent = psutil.Process(child.pid)
    up = last_seen = None
    killed = None
    while child.poll() is None:
        current = pool_workers(parent)
        now = time.perf_counter()
        if len(current) >= workers:
            up = up if up is not None else now
            last_seen = now
            if kill_after is not None and killed is None and now - up >= kill_after:
                victim = rng.choice(current)
                with contextlib.suppress(psutil.NoSuchProcess):
                    victim.send_signal(signal.SIGKILL)
                    killed = (victim.pid, now - started)
        time.sleep(0.01)
    _, err = child.communicate(timeout=3600)
    finished = time.perf_counter()
    return {"code": child.returncode, "wall": finished - started,
            "pool": (last_seen - up) if up is not None else 0.0, "killed": killed, "err": err,
            "busy": "solving it again" in err, "idle": "while idle" in err,
            "lost": [float(m) for m in re.findall(r"after ([0-9.]+) s on it", err)]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shot", default=str(REPO / "stages" / "crowd" / "brawl.usda"))
    parser.add_argument("--frames", default="1:24", help="time codes to solve (default 1:24)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--solves", type=int, default=20, help="faulted solves (default 20)")
    parser.add_argument("--references", type=int, default=3,
                        help="undisturbed solves for the reference time (default 3)")
    parser.add_argument("--physics", action="store_true",
                        help="also run contact physics (default: planning only, where the "
                             "pool works)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the kill choices")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    scratch = Path(tempfile.mkdtemp(prefix="bench_faults."))
    try:
        reference_out = scratch / "reference" / "out" / "brawl_solved.usda"
        references = []
        for _ in range(max(args.references, 1)):
            shutil.rmtree(reference_out.parent, ignore_errors=True)
            run = run_solve(solve_argv(args.shot, reference_out, args.frames, args.workers,
                                       args.physics), args.workers, None, rng)
            if run["code"] != 0:
                print(run["err"], file=sys.stderr)
                return 1
            references.append(run)
        expected = outputs(reference_out.parent)
        reference_wall = statistics.median(r["wall"] for r in references)
        pool_time = statistics.median(r["pool"] for r in references)
        print(f"shot {Path(args.shot).name}, frames {args.frames}, {args.workers} workers, "
              f"{'with' if args.physics else 'without'} physics; undisturbed: "
              f"{reference_wall:.2f} s wall (median of {len(references)}, "
              f"{min(r['wall'] for r in references):.2f} to "
              f"{max(r['wall'] for r in references):.2f}), pool up for {pool_time:.2f} s, "
              f"{len(expected)} files")
        print()
        print("| solve | kill at s | worker was | work lost s | exit | identical | wall s | "
              "fault cost s |")
        print("|---:|---:|---|---:|---:|---|---:|---:|")
        identical = 0
        costs: list[float] = []
        losses: list[float] = []
        for index in range(args.solves):
            out = scratch / f"solve{index:02d}" / "out" / "brawl_solved.usda"
            run = run_solve(solve_argv(args.shot, out, args.frames, args.workers, args.physics),
                            args.workers, rng.uniform(0.0, KILL_WITHIN * pool_time), rng)
            same = run["code"] == 0 and outputs(out.parent) == expected
            identical += same
            cost = run["wall"] - reference_wall
            if run["killed"]:
                costs.append(cost)
            state = "solving" if run["busy"] else "idle" if run["idle"] else \
                "no kill" if not run["killed"] else "closing"
            at = f"{run['killed'][1]:.2f}" if run["killed"] else "-"
            lost = sum(run["lost"])
            if run["killed"]:
                losses.append(lost)
            print(f"| {index + 1} | {at} | {state} | {lost:.2f} | {run['code']} | "
                  f"{'yes' if same else 'NO'} | {run['wall']:.2f} | {cost:+.2f} |")
            if not same:
                print(run["err"], file=sys.stderr)
            shutil.rmtree(out.parent.parent, ignore_errors=True)
        print()
        print(f"{identical} of {args.solves} faulted solves finished byte-identical; "
              f"{len(costs)} kills landed while the pool ran; work lost per kill median "
              f"{statistics.median(losses) if losses else 0.0:.2f} s, max "
              f"{max(losses) if losses else 0.0:.2f} s; wall-time cost median "
              f"{statistics.median(costs) if costs else 0.0:+.2f} s, max "
              f"{max(costs) if costs else 0.0:+.2f} s over an undisturbed {reference_wall:.2f} s")
        return 0 if identical == args.solves else 1
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
