"""Brains against condition (paper section 7): the tired performer's figures and its bouts.

**Condition** (issue 14). The paper's tired boxer gave 240 actions in 7 minutes against the
energetic kickboxer's 279 (0.86). For each length and seed (120 s and 7 minutes, seeds 1 to
3 by default) both sample performers' takes are made by ``generate_take(performer, seconds,
seed)`` and ingested by ``build_library``; per take it prints the actions of each, the
tired performer's actions a minute over the energetic one's (target 0.80 to 0.90), the
median strike peak speed of each and how far the tired one's lies below (target 15 to 30%),
the guard height (hands above the floor in the guard between actions) and the median
strike recovery (farthest reach back to where the strike set off), all four figures by the
fixed definitions of ``tests/reference_metrics.py``.

**Bouts.** On the section-7 starts (``tests/test_section7.py``: start ``k`` places the
fighters ``1.0 + 0.1 * (k mod 10)`` m apart, odd ``k`` at temperature 0.3, 20 s at 30 fps),
for performers that differ from the energetic one step by step:

- ``energetic``: no handicap at all (the energetic library on both sides): what depth 5
  against depth 2 is worth by itself;
- ``strikes only``: the tired performer's action mix and strike speed, with the energetic
  performer's pauses, tempo, retraction, guard, stance, footwork and combinations;
- ``shipped``: the tired sample performer of ``usdfight.synth.boxing.STYLES``.

Each is a 120 s take (seed 1) analysed into a library. Per performer it prints the actions
and their count against the energetic library's, the median attack hit time after launch,
then the bouts at depth 5 against depth 2 (the performer on the left, the energetic fighter
on the right): how many the performer out-damages, and the damage each side gave in all.
``--equal`` adds the equal-depth bouts (3 against 3) that the performer should lose;
``--beam N`` widens the planner's plausibility beam (``0``: full width) to see what the
default beam costs a deep search.

Run: ``python benchmarks/bench_tired.py [--condition-only | --starts 6] [--seeds 1 2 3]
[--lengths 120 420] [--equal] [--beam 30] [--only shipped]``
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from test_section7 import FPS, FRAMES, GENERAL, start  # the section-7 starts
from test_synth_tired import condition  # the figures of the tired-performer tests

from usdfight.analysis.library import build_library
from usdfight.plan import solve_bout
from usdfight.plan.bout import DEFAULT_BEAM
from usdfight.plan.cache import PlannerCache
from usdfight.synth.boxing import STYLES
from usdfight.synth.take import generate_take

TIRED, ENERGETIC = STYLES["tired"], STYLES["energetic"]
ENERGETIC_BETWEEN = {"hold": ENERGETIC.hold, "tempo": ENERGETIC.tempo,
                     "footwork": ENERGETIC.footwork, "retract": ENERGETIC.retract,
                     "combo": ENERGETIC.combo, "guard_drop": ENERGETIC.guard_drop,
                     "hips_height": ENERGETIC.hips_height}
PERFORMERS = {
    "energetic": None,
    "strikes only": dataclasses.replace(TIRED, **ENERGETIC_BETWEEN),
    "shipped": TIRED,
}
SECONDS = 120.0


def condition_table(lengths: list[float], seeds: list[int]) -> None:
    """The tired performer against the energetic one, per length and seed (module docstring)."""
    print("tired against energetic, same length and seed (tired / energetic)")
    header = ("| length s | seed | actions | actions a minute ratio | median strike peak m/s | "
              "speed below | guard height m | strike recovery s |")
    print(header)
    print("|" + "---|" * (header.count("|") - 1), flush=True)
    for seconds in lengths:
        for seed in seeds:
            tired, energetic = condition("tired", seconds, seed), condition("energetic",
                                                                             seconds, seed)
            print(f"| {seconds:.0f} | {seed} | {tired['actions']} / {energetic['actions']} | "
                  f"{tired['actions'] / energetic['actions']:.3f} | "
                  f"{tired['speed']:.2f} / {energetic['speed']:.2f} | "
                  f"{1 - tired['speed'] / energetic['speed']:.1%} | "
                  f"{tired['guard']:.3f} / {energetic['guard']:.3f} | "
                  f"{tired['recovery']:.3f} / {energetic['recovery']:.3f} |", flush=True)


def library_for(name: str, energetic):
    """The performer's library (the energetic one itself for ``energetic``)."""
    if PERFORMERS[name] is None:
        return energetic
    take, _ = generate_take("tired", SECONDS, seed=1, style=PERFORMERS[name])
    library, _ = build_library([take], "tired", "tired")
    return library


def bouts(libraries, starts: int, depth_a: int, depth_b: int, beam: int | None = DEFAULT_BEAM,
          cache: PlannerCache | None = None):
    """(wins, losses of the left fighter, damage it gave, damage it took, CPU s); ``cache``
    keeps the action tables from one call to the next."""
    wins, losses, given, taken = 0, 0, 0.0, 0.0
    t0 = time.process_time()
    for k in range(starts):
        fighters = start(k, GENERAL, GENERAL, depth_a, depth_b, library_a="tired")
        result = solve_bout(fighters, libraries, FRAMES, FPS, seed=k, beam=beam, cache=cache)
        left, right = sorted(result.motions, key=lambda m: m.lpos[0, 0, 0])
        a, b = left.summary.damage_given, right.summary.damage_given
        wins += a > b
        losses += a < b
        given += a
        taken += b
    return wins, losses, given, taken, time.process_time() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=6)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3],
                        help="seeds of the condition table")
    parser.add_argument("--lengths", type=float, nargs="+", default=[120.0, 420.0],
                        help="take lengths of the condition table, seconds")
    parser.add_argument("--condition-only", action="store_true",
                        help="print the condition table and no bouts")
    parser.add_argument("--equal", action="store_true", help="also run depth 3 against 3")
    parser.add_argument("--only", default="", help="comma-separated performer names")
    parser.add_argument("--beam", type=int, default=DEFAULT_BEAM,
                        help=f"plausibility beam (default {DEFAULT_BEAM}; 0: full width)")
    args = parser.parse_args(argv)
    beam = args.beam or None
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(PERFORMERS)
    unknown = set(names) - set(PERFORMERS)
    if unknown:
        parser.error(f"unknown performer {sorted(unknown)}; choose from {list(PERFORMERS)}")
    condition_table(args.lengths, args.seeds)
    if args.condition_only:
        return 0
    print()
    take, _ = generate_take("energetic", SECONDS, seed=1)
    energetic, _ = build_library([take], "energetic", "energetic")
    print(f"{args.starts} starts, 20 s bouts at 30 fps, beam {beam or 'full width'}; "
          "left: the performer, right: energetic")
    print(f"energetic library: {len(energetic.actions)} actions in {SECONDS:.0f} s\n")
    header = ("| performer | actions | vs energetic | median hit s | 5 v 2: out-damages | "
              "damage given / taken |")
    if args.equal:
        header += " 3 v 3: loses | damage given / taken |"
    header += " CPU s |"
    print(header)
    print("|" + "---|" * (header.count("|") - 1), flush=True)
    cache = PlannerCache()
    for name in names:
        library = library_for(name, energetic)
        libraries = {"energetic": energetic, "tired": library}
        hits = [a.hit_frame / library.fps for a in library.actions if a.kind == "attack"]
        deep = bouts(libraries, args.starts, 5, 2, beam, cache)
        line = (f"| {name} | {len(library.actions)} | "
                f"{len(library.actions) / len(energetic.actions):.2f} | "
                f"{float(np.median(hits)):.2f} | {deep[0]} of {args.starts} | "
                f"{deep[2]:.1f} / {deep[3]:.1f} |")
        cpu = deep[4]
        if args.equal:
            equal = bouts(libraries, args.starts, 3, 3, beam, cache)
            line += f" {equal[1]} of {args.starts} | {equal[2]:.1f} / {equal[3]:.1f} |"
            cpu += equal[4]
        print(f"{line} {cpu:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
