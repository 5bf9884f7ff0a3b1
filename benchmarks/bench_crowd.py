"""Crowd benchmark: wall time with 1 and 2 workers, cost growth, memory, regrouping figures.

Run from the repository root::

    python benchmarks/bench_crowd.py                       # 100 and 200 fighters, 30 s, depth 3
    python benchmarks/bench_crowd.py --fighters 40 --seconds 10 --large 80   # a quick look

It builds two sample libraries (energetic and tired performers, 120 s takes each, through
``usdfight.synth`` and ``usdfight.analysis``), lays out a brawl of two teams with
``stages/crowd/make_layouts.py``, and solves it with :func:`usdfight.crowd.solve.solve_crowd`
(the real planner at the given depth, windows of the FightShot default 2 s, grouping radius
4 m, 30 fps). It prints one table: wall seconds with 1 and 2 workers and the speed-up, the
larger crowd's wall seconds with 2 workers and its ratio to the smaller one (linear growth
would be ``large / fighters``), the peak resident memory of the larger solve (this process and
its workers together, sampled every 50 ms), whether 1 and 2 workers gave identical arrays, and
the regrouping figures of the smaller crowd: opponent switches, fighters who switched, the
longest time a fighter idled while an opponent was free, and the longest time a fighter had
no opponent within the grouping radius while one was free (walking in), and how close
fighters of different groups come (hips distance; under 0.6 m their bodies pass through
each other). The machine is shared, so beside the wall figures it prints the load and a
load-free model of the 2-worker wall: every group's CPU seconds, measured in the 1-worker
run, scheduled window by window on two workers as the pool submits them (largest groups
first, each to the first free worker, all groups of a window done before the next starts),
plus the parent's own time. Targets (issue 8):
at most 120 s with 2 workers for 100 fighters, speed-up at least 1.7, ratio at most 2.2,
memory under 4 GB.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from usdfight import records
from usdfight.analysis.library import build_library
from usdfight.crowd.solve import CrowdSettings, solve_crowd
from usdfight.synth import generate_take


def _layouts():
    spec = importlib.util.spec_from_file_location("make_layouts",
                                                  REPO / "stages" / "crowd" / "make_layouts.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_layouts"] = module
    spec.loader.exec_module(module)
    return module


def sample_libraries(seconds: float) -> dict[str, records.MotionLibrary]:
    """The energetic and tired sample libraries, keyed by a library prim path."""
    out = {}
    for performer, seed in (("energetic", 1), ("tired", 2)):
        clip, _ = generate_take(performer, seconds, seed=seed)
        library, _ = build_library([clip], performer, performer)
        out[f"/Brawl/Libraries/{performer.capitalize()}"] = library
    return out


def brawl_fighters(count: int, libraries: dict, depth: int) -> list[records.Fighter]:
    """``count`` fighters of the stages/crowd brawl layout as solver records."""
    names = [key.rsplit("/", 1)[-1] for key in sorted(libraries)]
    placements = _layouts().brawl_layout(count, names)
    return [records.Fighter(f"/Brawl/{p.name}", f"/Brawl/Libraries/{p.library}",
                            records.Style(p.style, depth=depth), p.team, (p.x, p.z),
                            float(np.radians(p.heading_deg))) for p in placements]


class Usage:
    """Peak resident memory (bytes) and CPU seconds of this process and every descendant
    (the pool's workers are children of the forkserver), sampled in a thread."""

    def __init__(self, interval_s: float = 0.05):
        self.interval_s = interval_s
        self.peak = 0
        self._cpu: dict[int, float] = {}
        self._start_cpu = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        import psutil

        me = psutil.Process()
        while not self._stop.is_set():
            total = 0
            for process in [me, *me.children(recursive=True)]:
                try:
                    total += process.memory_info().rss
                    times = process.cpu_times()
                    self._cpu[process.pid] = times.user + times.system
                except psutil.Error:
                    pass
            self.peak = max(self.peak, total)
            time.sleep(self.interval_s)

    @property
    def cpu_seconds(self) -> float:
        """CPU seconds used while sampling (descendants as last seen)."""
        return sum(self._cpu.values()) - self._start_cpu

    def __enter__(self) -> Usage:  # noqa: PYI034 - never subclassed
        times = os.times()
        self._start_cpu = times.user + times.system
        self._thread.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self._stop.set()
        self._thread.join()


_TASK_TIMES: list[tuple[int, float]] = []
"""(group size, CPU seconds) of every group solved in this process, in order."""


def timed_solver(fighters, libraries, frame_count, fps, seed, **options):
    """``solve_bout`` that records its group size and CPU seconds in :data:`_TASK_TIMES`."""
    from usdfight.plan import solve_bout

    started = time.process_time()
    result = solve_bout(fighters, libraries, frame_count, fps, seed, **options)
    _TASK_TIMES.append((len(fighters), time.process_time() - started))
    return result


def modelled_wall(window_tasks: list[list[tuple[int, float]]], workers: int,
                  parent_seconds: float) -> float:
    """Wall seconds of the windows' groups ``(size, CPU s)`` on ``workers`` dedicated
    cores: largest first, each to the first free worker, a barrier at every window end."""
    total = parent_seconds
    for tasks in window_tasks:
        free = [0.0] * workers
        for _, seconds in sorted(tasks, key=lambda task: -task[0]):
            k = free.index(min(free))
            free[k] += seconds
        total += max(free)
    return total


def timed_solve(fighters, libraries, settings, workers: int, record: bool = False):
    """``(result, wall seconds, CPU seconds, peak bytes, per-window task times)`` of one
    crowd solve; with ``record`` (one worker only) every group's CPU seconds by window."""
    windows: list[list[tuple[int, float]]] = []
    mark = [len(_TASK_TIMES)]

    def split(_progress) -> None:
        windows.append(_TASK_TIMES[mark[0]:])
        mark[0] = len(_TASK_TIMES)

    with Usage() as usage:
        started = time.perf_counter()
        result = solve_crowd(fighters, libraries, settings, workers=workers,
                             solver=timed_solver if record else None,
                             progress=split if record else None)
        wall = time.perf_counter() - started
    return result, wall, usage.cpu_seconds, usage.peak, windows


def identical(a: records.BoutResult, b: records.BoutResult) -> bool:
    """Whether two results hold the same arrays and events."""
    return all(x.lrot.tobytes() == y.lrot.tobytes() and x.lpos.tobytes() == y.lpos.tobytes()
               for x, y in zip(a.motions, b.motions)) and a.events == b.events


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table."""
    try:
        import psutil  # noqa: F401 (the memory and CPU sampler needs it)
    except ImportError:
        print("bench_crowd: psutil is missing; install the dev extra: pip install '.[dev]'",
              file=sys.stderr)
        return 2
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fighters", type=int, default=100)
    parser.add_argument("--large", type=int, default=200, help="the larger crowd (0: skip)")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--depth", type=int, default=3)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--library-seconds", type=float, default=120.0)
    args = parser.parse_args(argv)
    libraries = sample_libraries(args.library_seconds)
    actions = {key.rsplit("/", 1)[-1]: len(lib.actions) for key, lib in libraries.items()}
    settings = CrowdSettings(frame_count=round(args.seconds * args.fps) + 1, fps=args.fps,
                             seed=7)
    fighters = brawl_fighters(args.fighters, libraries, args.depth)
    print(f"crowd benchmark: {args.fighters} and {args.large} fighters, {args.seconds:g} s at "
          f"{args.fps:g} fps, depth {args.depth}, windows of {settings.regroup_interval:g} s, "
          f"libraries {actions} actions", flush=True)
    load_before = os.getloadavg()[0]
    one, wall_one, cpu_one, _, per_window = timed_solve(fighters, libraries, settings, workers=1,
                                                       record=True)
    print(f"  {args.fighters} fighters, 1 worker: {wall_one:.1f} s", flush=True)
    task_cpu = sum(seconds for tasks in per_window for _, seconds in tasks)
    parent_cpu = max(cpu_one - task_cpu, 0.0)
    model_one = modelled_wall(per_window, 1, parent_cpu)
    model_two = modelled_wall(per_window, 2, parent_cpu)
    two, wall_two, cpu_two, memory_small, _ = timed_solve(fighters, libraries, settings,
                                                          workers=2)
    print(f"  {args.fighters} fighters, 2 workers: {wall_two:.1f} s", flush=True)
    animated = args.seconds * args.fighters / 2
    crowd = one.stats["crowd"]
    rows = [
        (f"wall, {args.fighters} fighters, 1 worker", f"{wall_one:.1f} s", ""),
        (f"wall, {args.fighters} fighters, 2 workers", f"{wall_two:.1f} s", "<= 120 s"),
        ("speed-up 1 -> 2 workers", f"{wall_one / wall_two:.2f}x", ">= 1.7x"),
        ("CPU s, 1 worker / 2 workers", f"{cpu_one:.0f} / {cpu_two:.0f}",
         "equal: no work duplicated"),
        ("model, 2 dedicated cores: wall", f"{model_two:.1f} s", "<= 120 s"),
        ("model, 2 dedicated cores: speed-up", f"{model_one / model_two:.2f}x", ">= 1.7x"),
        ("largest group, CPU s", f"{max((s for t in per_window for _, s in t), default=0):.2f}",
         ""),
        ("CPU s per pair-second of animation, 1 worker", f"{cpu_one / animated:.3f}", ""),
        ("identical arrays, 1 and 2 workers", str(identical(one, two)), "True"),
        (f"peak memory, {args.fighters} fighters, 2 workers", f"{memory_small / 2**30:.2f} GB",
         ""),
        ("fight groups per window (mean)", f"{np.mean(crowd['groups_per_window']):.1f}", ""),
        ("opponent switches", str(crowd["opponent_switches"]), "> 0"),
        ("fighters who switched opponents", (f"{crowd['fighters_switching']} of "
                                            f"{args.fighters}"), ""),
        ("longest idle while an opponent is free",
         f"{crowd['longest_idle_with_free_opponent_s']:.1f} s", "a few s"),
        ("longest out of reach while an opponent is free",
         f"{crowd['longest_out_of_reach_with_free_opponent_s']:.1f} s", ""),
        ("closest hips of different groups",
         f"{crowd['closest_hips_across_groups_m'] or float('inf'):.2f} m", ">= 0.6 m"),
        ("frames where bodies of different groups touch",
         f"{100 * crowd['share_frames_bodies_touch_across_groups']:.1f} %", "~0"),
    ]
    if args.large:
        large = brawl_fighters(args.large, libraries, args.depth)
        _, wall_large, cpu_large, memory_large, _ = timed_solve(large, libraries, settings,
                                                                workers=2)
        print(f"  {args.large} fighters, 2 workers: {wall_large:.1f} s", flush=True)
        rows += [
            (f"wall, {args.large} fighters, 2 workers", f"{wall_large:.1f} s", ""),
            (f"cost ratio {args.large} / {args.fighters} fighters",
             f"{wall_large / wall_two:.2f}",
             "<= 2.2" if args.large == 2 * args.fighters else ""),
            (f"CPU s ratio {args.large} / {args.fighters} fighters (2 workers)",
             f"{cpu_large / cpu_two:.2f}", "load-independent cost growth"),
            (f"peak memory, {args.large} fighters, 2 workers", f"{memory_large / 2**30:.2f} GB",
             "< 4 GB"),
        ]
    rows.append(("load average before / after (other work)",
                 f"{load_before:.1f} / {os.getloadavg()[0]:.1f}", "<= 2 for clean figures"))
    width = max(len(row[0]) for row in rows)
    print(f"\n{'figure':<{width}}  {'measured':>12}  target")
    for name, value, target in rows:
        print(f"{name:<{width}}  {value:>12}  {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
