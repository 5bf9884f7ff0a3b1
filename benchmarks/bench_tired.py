"""Brains against condition (paper section 7): which tired performers a deeper search can beat.

Issue 5 asks the tired fighter searching 5 plies to out-damage the energetic fighter searching
2 in at least 60% of bouts; with the shipped tired sample performer it does not. This
benchmark measures why, on the section-7 starts (``tests/test_section7.py``: start ``k``
places the fighters ``1.0 + 0.1 * (k mod 10)`` m apart, odd ``k`` at temperature 0.3, 20 s at
30 fps), for performers that differ from the energetic one step by step:

- ``energetic``: no handicap at all (the energetic library on both sides): what depth 5
  against depth 2 is worth by itself;
- ``strikes only``: the tired performer's action mix and strike speed (0.75), with the
  energetic performer's pauses, tempo, guard and combinations;
- ``paper ratio``: as slow between actions as the paper's tired boxer (its action count over
  the energetic one's is the paper's 240 / 279), strikes at 0.8;
- ``shipped``: the tired sample performer of ``usdfight.synth.boxing.STYLES``.

Each is a 120 s take (seed 1) analysed into a library. Per performer it prints the actions
and their count against the energetic library's, the median attack hit time after launch,
then the bouts at depth 5 against depth 2 (the performer on the left, the energetic fighter
on the right): how many the performer out-damages, and the damage each side gave in all.
``--equal`` adds the equal-depth bouts (3 against 3) that the performer should lose;
``--beam N`` widens the planner's plausibility beam (``0``: full width) to see what the
default beam costs a deep search.

Run: ``python benchmarks/bench_tired.py [--starts 6] [--equal] [--beam 30] [--only shipped]``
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

from usdfight.analysis.library import build_library
from usdfight.plan import solve_bout
from usdfight.plan.bout import DEFAULT_BEAM
from usdfight.synth.boxing import STYLES
from usdfight.synth.take import generate_take

TIRED, ENERGETIC = STYLES["tired"], STYLES["energetic"]
ENERGETIC_BETWEEN = {"hold": ENERGETIC.hold, "tempo": ENERGETIC.tempo,
                     "footwork": ENERGETIC.footwork, "retract": ENERGETIC.retract,
                     "combo": ENERGETIC.combo, "guard_drop": ENERGETIC.guard_drop,
                     "hips_height": ENERGETIC.hips_height}
PERFORMERS = {
    "energetic": None,
    "strikes only": dataclasses.replace(TIRED, speed=0.75, **ENERGETIC_BETWEEN),
    "paper ratio": dataclasses.replace(TIRED, **{**ENERGETIC_BETWEEN, "hold": (0.1, 0.3),
                                                 "tempo": 1.2, "footwork": TIRED.footwork,
                                                 "speed": 0.8}),
    "shipped": TIRED,
}
SECONDS = 120.0


def library_for(name: str, energetic):
    """The performer's library (the energetic one itself for ``energetic``)."""
    if PERFORMERS[name] is None:
        return energetic
    take, _ = generate_take("tired", SECONDS, seed=1, style=PERFORMERS[name])
    library, _ = build_library([take], "tired", "tired")
    return library


def bouts(libraries, starts: int, depth_a: int, depth_b: int, beam: int | None = DEFAULT_BEAM):
    """(wins, losses of the left fighter, damage it gave, damage it took, CPU s)."""
    wins, losses, given, taken = 0, 0, 0.0, 0.0
    t0 = time.process_time()
    for k in range(starts):
        fighters = start(k, GENERAL, GENERAL, depth_a, depth_b, library_a="tired")
        result = solve_bout(fighters, libraries, FRAMES, FPS, seed=k, beam=beam)
        left, right = sorted(result.motions, key=lambda m: m.lpos[0, 0, 0])
        a, b = left.summary["damage_given"], right.summary["damage_given"]
        wins += a > b
        losses += a < b
        given += a
        taken += b
    return wins, losses, given, taken, time.process_time() - t0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--starts", type=int, default=6)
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
    for name in names:
        library = library_for(name, energetic)
        libraries = {"energetic": energetic, "tired": library}
        hits = [a.hit_frame / library.fps for a in library.actions if a.kind == "attack"]
        deep = bouts(libraries, args.starts, 5, 2, beam)
        line = (f"| {name} | {len(library.actions)} | "
                f"{len(library.actions) / len(energetic.actions):.2f} | "
                f"{float(np.median(hits)):.2f} | {deep[0]} of {args.starts} | "
                f"{deep[2]:.1f} / {deep[3]:.1f} |")
        cpu = deep[4]
        if args.equal:
            equal = bouts(libraries, args.starts, 3, 3, beam)
            line += f" {equal[1]} of {args.starts} | {equal[2]:.1f} / {equal[3]:.1f} |"
            cpu += equal[4]
        print(f"{line} {cpu:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
