"""Planner benchmark: search cost and quality for depths 2 to 5 (paper sections 5 and 7).

Prints, per library and depth, for a pair of general boxers at temperature 0:
CPU seconds per second of animation (the one-time action table, counter matrices and
kernel loading are timed apart), nodes and leaves per decision, the share of choices
pruned, and, on a sample of the bout's own decisions replayed, leaves against the exact
critical tree of that same search tree (Knuth-Moore minimal tree from the true values) and
alpha-beta's CPU speed-up over plain min-max. Libraries: a paper-sized one built from a
7-minute energetic sample take, and one built from the real CMU take 14_01 (with the sample
library as its reaction library) when ../shared/mocap is present.

Run: ``python benchmarks/bench_plan.py [--seconds 12] [--depths 2,3,4,5]``
Target (issue 5): depth 4 <= 0.25 CPU s per animation second on the paper-sized library,
leaves within 3x the critical tree.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from usdfight.analysis.library import build_library
from usdfight.plan import solve_bout
from usdfight.plan.bout import DEFAULT_BEAM, make_context
from usdfight.plan.cache import PlannerCache
from usdfight.plan.search import Searcher
from usdfight.plan.verify import critical_leaves, tree
from usdfight.records import Fighter, Style
from usdfight.synth.take import generate_take

MOCAP = REPO.parent / "shared" / "mocap" / "cmu_14_01_boxing_subject14.bvh"
FPS = 30.0


def pair(library: str, depth: int, reaction_library: str = "") -> list[Fighter]:
    """Two general boxers 1.2 m apart, facing each other within a few degrees."""
    style = Style("general", depth=depth)
    return [Fighter("/Shot/A", library, style, "a", (-0.6, 0.0), math.pi / 2 + 0.1,
                    reaction_library=reaction_library),
            Fighter("/Shot/B", library, style, "b", (0.6, 0.0), -math.pi / 2,
                    reaction_library=reaction_library)]


def replay(fighters, libraries, frames, log, depth, samples, tree_budget, cache):
    """Leaves/critical ratio and min-max/alpha-beta CPU ratio over sampled decisions."""
    ctx = make_context(fighters, libraries, frames, FPS, beam=DEFAULT_BEAM, cache=cache)
    picks = log[:: max(1, len(log) // samples)][:samples]
    ratios, speedups = [], []
    for chooser, state, uses in picks:
        ctx.root_uses = uses
        fast = Searcher(ctx, chooser)
        t0 = time.process_time()
        fast.root_values(state, depth, exact=False)
        t_fast = time.process_time() - t0
        projected = fast.stats.nodes * (DEFAULT_BEAM ** max(depth - 2, 0))
        if projected > tree_budget:
            continue
        plain = Searcher(ctx, chooser)
        t0 = time.process_time()
        plain.root_values(state, depth, exact=False, use_alphabeta=False)
        t_plain = time.process_time() - t0
        whole = tree(Searcher(ctx, chooser), state, depth)
        critical = critical_leaves(whole) if not isinstance(whole, float) else 1.0
        ratios.append(fast.stats.leaves / critical)
        speedups.append(t_plain / max(t_fast, 1e-9))
    return ratios, speedups


def run(name, libraries, library, reaction_library, depths, seconds, samples, tree_budget):
    """Print one table for one library."""
    lib = libraries[library]
    frames = int(seconds * FPS) + 1
    # Once per library, not per animation second: the action table and counter matrices
    # (kept between bouts by the cache) and loading the compiled search kernels; timed apart so the
    # table's figures are the search's own cost whichever depth comes first.
    cache = PlannerCache()
    t0 = time.process_time()
    solve_bout(pair(library, 1, reaction_library), libraries, 2, FPS, seed=1, cache=cache)
    setup = time.process_time() - t0
    print(f"\n{name}: {len(lib.actions)} actions, {len(lib.nodes)} pose nodes, "
          f"{len(lib.counters)} counter rows; {seconds:.0f} s bouts at {FPS:.0f} fps, "
          f"beam {DEFAULT_BEAM}\naction table, counter matrices and kernels ready in "
          f"{setup:.1f} CPU s, once per library, not in the table (one {seconds:.0f} s bout "
          f"paying them would add {setup / seconds:.3f} CPU s per second)")
    print(f"{'depth':>5} {'cpu s/s':>8} {'decisions':>9} {'nodes/dec':>10} {'leaves/dec':>11} "
          f"{'branching':>9} {'pruned':>7} {'leaves/critical':>16} {'ab speed-up':>12}")
    for depth in depths:
        fighters = pair(library, depth, reaction_library)
        log: list = []
        t0 = time.process_time()
        result = solve_bout(fighters, libraries, frames, FPS, seed=1, decision_log=log,
                            cache=cache)
        cpu = time.process_time() - t0
        stats = result.stats
        branching = stats["branching"]
        ratios, speedups = replay(fighters, libraries, frames, log, depth, samples, tree_budget,
                                  cache)
        ratio = f"{np.mean(ratios):.2f} (n={len(ratios)})" if ratios else "-"
        speed = f"{np.mean(speedups):.1f}x" if speedups else "-"
        print(f"{depth:>5} {cpu / seconds:>8.3f} {stats['decisions']:>9} "
              f"{stats['nodes_per_decision']:>10.1f} {stats['leaves_per_decision']:>11.1f} "
              f"{branching:>9.1f} {stats['share_pruned']:>7.2f} {ratio:>16} {speed:>12}",
              flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--depths", default="2,3,4,5")
    parser.add_argument("--samples", type=int, default=3)
    parser.add_argument("--tree-budget", type=int, default=20000,
                        help="largest projected expansions for the min-max and critical replay")
    args = parser.parse_args()
    depths = [int(d) for d in args.depths.split(",")]
    t0 = time.process_time()
    take, _ = generate_take("energetic", 420.0, seed=1)
    energetic, _ = build_library([take], "energetic7", "energetic")
    print(f"built the 7-minute energetic library in {time.process_time() - t0:.1f} CPU s")
    libraries = {"energetic": energetic}
    run("paper-sized sample library (7 min energetic)", libraries, "energetic", "", depths,
        args.seconds, args.samples, args.tree_budget)
    if MOCAP.is_file():
        from usdfight.motion.bvh import read_bvh
        cmu, _ = build_library([read_bvh(MOCAP)], "cmu14_01", "cmu subject 14")
        libraries["cmu"] = cmu
        run("CMU 14_01 library (reactions from the sample library)", libraries, "cmu",
            "energetic", depths, args.seconds, args.samples, args.tree_budget)
    else:
        print(f"\n(CMU take not found at {MOCAP}; skipped)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
