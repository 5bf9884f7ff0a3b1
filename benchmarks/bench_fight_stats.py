"""Fight statistics (issue 14): how often fighters attack, land, are blocked, dodged or miss.

Solves, without physics and by calling the planner directly (``read_shot`` then
``solve_bout``, as ``usdfight solve --no-physics`` does for a shot of up to four fighters),
the demo shot ``stages/demo/shot.usda``, every scenario of ``stages/scenarios/`` and a pair
of fighters ingested from the CMU boxing takes 14_01 and 13_17 of ``../shared/mocap``
(General Boxers 1 m apart; each binds the energetic sample library as its reaction library,
since shadow boxing has no hit reactions; skipped with the reason printed when the takes are
absent), ``--seconds`` each for every seed of ``--seeds``.

Prints one row per shot and fighter (its seeds pooled), then pooled over every General
Boxer: attacks thrown a minute; of those thrown, the shares landed, blocked, dodged, missed
and left without an outcome; defenses made a minute; the median distance to the nearest
opponent; the longest stretch without a defense. Then issue 14's targets beside the pooled
General Boxer figures, met or not. The counting rules are :mod:`usdfight.fightstats`'s. A
General Boxer is a fighter whose objective is Table 1's General Boxer (``stages/styles.usda``)
at any search depth and temperature, so the scenarios' Depth2/Depth4/Depth5 styles, which
inherit it, count.

Run: ``python benchmarks/bench_fight_stats.py [--seconds 60] [--seeds 1 2 3] [--quick]``
(``--quick``: 10 s, seed 1, no CMU pair, a smoke run).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from usdfight.fightstats import FighterStats, fighter_stats, pooled
from usdfight.plan import solve_bout
from usdfight.plan.cache import PlannerCache
from usdfight.records import Fighter, MotionLibrary, Style

MOCAP = REPO.parent / "shared" / "mocap"
CMU_TAKES = {"S14": "cmu_14_01_boxing_subject14.bvh", "S13": "cmu_13_17_boxing_subject13.bvh"}
"""The CMU pair: fighter name -> take of ``MOCAP``."""
CMU_FPS = 60.0
"""Frame rate of the CMU pair's bout (the shipped shots' rate)."""
ENERGETIC = REPO / "stages" / "libraries" / "energetic.usdc"
STYLES = REPO / "stages" / "styles.usda"
TARGET_THROWN_PER_MINUTE = (15.0, 40.0)
TARGET_LANDED = (0.20, 0.45)
TARGET_BLOCKED_OR_DODGED = 0.25
TARGET_DEFENSE_EVERY_S = 20.0


@dataclasses.dataclass
class Bout:
    """One shot to solve: its fighters and libraries, as plain records."""

    name: str
    """Shot name for the table."""
    fighters: list[Fighter]
    """The shot's fighters."""
    libraries: dict[str, MotionLibrary]
    """Every library the fighters bind."""
    frame_count: int
    """Frames to solve."""
    fps: float
    """Frames per second."""


def shot_bout(name: str, path: Path, seconds: float) -> Bout:
    """The shot at ``path`` read for its first ``seconds``, named ``name``."""
    from usdfight.usd.shot import read_shot

    authored = read_shot(path)
    last = authored.start + round(seconds * authored.time_codes_per_second)
    setup = read_shot(path, frames=(authored.start, last))
    return Bout(name, setup.fighters, setup.libraries, setup.frame_count, setup.fps)


def general_boxer() -> Style:
    """Table 1's General Boxer as ``stages/styles.usda`` defines it."""
    from usdfight.usd.stage import open_stage
    from usdfight.usd.styles import read_styles

    return read_styles(open_stage(STYLES))["/Styles/GeneralBoxer"]


def is_general_boxer(style: Style, general: Style) -> bool:
    """Whether ``style``'s objective is ``general``'s (search depth and temperature aside)."""
    return dataclasses.replace(style, name=general.name, depth=general.depth,
                               temperature=general.temperature) == general


def cmu_bout(seconds: float, general: Style) -> Bout | str:
    """The CMU pair, or the reason it is skipped."""
    missing = [name for name in CMU_TAKES.values() if not (MOCAP / name).is_file()]
    if missing:
        return f"CMU pair skipped: {', '.join(missing)} not found in {MOCAP}"
    from usdfight.analysis.library import build_library
    from usdfight.motion.bvh import read_bvh
    from usdfight.usd.library_io import read_library
    from usdfight.usd.stage import open_stage

    libraries = {"energetic": read_library(open_stage(ENERGETIC))}
    for name, take in CMU_TAKES.items():
        libraries[name], _ = build_library([read_bvh(MOCAP / take)], f"cmu_{name}",
                                           f"CMU {take}", source=str(MOCAP / take))
    fighters = [Fighter("/CMU/S14", "S14", general, "s14", (-0.5, 0.0), math.pi / 2 + 0.1,
                        reaction_library="energetic"),
                Fighter("/CMU/S13", "S13", general, "s13", (0.5, 0.0), -math.pi / 2,
                        reaction_library="energetic")]
    return Bout("CMU 14_01 vs 13_17", fighters, libraries, round(seconds * CMU_FPS) + 1, CMU_FPS)


def bouts(seconds: float, general: Style, with_cmu: bool):
    """The demo, every scenario (sorted by name), then the CMU pair or the reason it is
    skipped, each as it is needed."""
    yield shot_bout("demo", REPO / "stages" / "demo" / "shot.usda", seconds)
    for path in sorted((REPO / "stages" / "scenarios").glob("*.usda")):
        yield shot_bout(path.stem, path, seconds)
    if with_cmu:
        yield cmu_bout(seconds, general)


def solve_stats(bout: Bout, seeds: list[int]) -> tuple[dict[str, list[FighterStats]], float]:
    """Per fighter path its stats of every seed, and the solves' CPU seconds."""
    per_fighter: dict[str, list[FighterStats]] = {f.path: [] for f in bout.fighters}
    cache = PlannerCache()
    t0 = time.process_time()
    for seed in seeds:
        result = solve_bout(bout.fighters, bout.libraries, bout.frame_count, bout.fps, seed,
                            cache=cache)
        for path, stats in fighter_stats(result, bout.libraries, bout.fighters).items():
            per_fighter[path].append(stats)
    return per_fighter, time.process_time() - t0


def seeds_alike(per_seed: list[FighterStats]) -> bool:
    """Whether every seed gave the fighter the same counts."""
    counts = {(s.thrown, s.landed, s.blocked, s.dodged, s.missed, s.defenses) for s in per_seed}
    return len(counts) == 1


HEADER = ("| shot | fighter | style | thrown/min | landed | blocked | dodged | missed | "
          "no outcome | defenses/min | median dist m | longest w/o defense s |")


def row(shot: str, fighter: str, style: str, stats: FighterStats) -> str:
    """One table row."""
    shares = [stats.share(n) for n in (stats.landed, stats.blocked, stats.dodged, stats.missed,
                                       stats.unresolved)]
    return (f"| {shot} | {fighter} | {style} | {stats.thrown_per_minute:.1f} | "
            + " | ".join(_percent(share) for share in shares)
            + f" | {stats.defenses_per_minute:.1f} | {stats.median_distance_m:.2f} | "
            f"{stats.longest_without_defense_s:.1f} |")


def targets(pool: FighterStats, seconds: float) -> list[str]:
    """Issue 14's targets beside the pooled General Boxer figures, as table lines."""
    low, high = TARGET_THROWN_PER_MINUTE
    landed = pool.share(pool.landed)
    defended = pool.share(pool.blocked + pool.dodged)
    longest = pool.longest_without_defense_s
    every = (_yes(longest <= TARGET_DEFENSE_EVERY_S) if seconds > TARGET_DEFENSE_EVERY_S
             else f"not tested ({seconds:g} s bouts)")
    rows = [
        (f"{low:.0f} to {high:.0f} attacks thrown a fighter-minute",
         f"{pool.thrown_per_minute:.1f}", _yes(low <= pool.thrown_per_minute <= high)),
        (f"{TARGET_LANDED[0]:.0%} to {TARGET_LANDED[1]:.0%} of thrown attacks land",
         _percent(landed), _yes(TARGET_LANDED[0] <= landed <= TARGET_LANDED[1])),
        (f"at least {TARGET_BLOCKED_OR_DODGED:.0%} blocked or dodged", _percent(defended),
         _yes(defended >= TARGET_BLOCKED_OR_DODGED)),
        (f"every fighter defends at least once in every {TARGET_DEFENSE_EVERY_S:.0f} s",
         f"longest stretch without: {longest:.1f} s", every),
    ]
    return ["| target (issue 14) | measured | met |", "|---|---|---|",
            *(f"| {target} | {measured} | {met} |" for target, measured, met in rows)]


def _yes(met: bool) -> str:
    return "yes" if met else "no"


def _percent(share: float) -> str:
    """A share as a whole percentage (``<1%`` when above 0 but below 1%), ``-`` when there is
    none (nothing thrown)."""
    if math.isnan(share):
        return "-"
    return "<1%" if 0.0 < share < 0.005 else f"{share:.0%}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=None,
                        help="length of every bout (default 60, 10 with --quick)")
    parser.add_argument("--seeds", type=int, nargs="+", default=None,
                        help="seeds of every shot (default 1 2 3, 1 with --quick)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 10 s, seed 1, no CMU pair")
    args = parser.parse_args(argv)
    seconds = args.seconds or (10.0 if args.quick else 60.0)
    seeds = args.seeds or ([1] if args.quick else [1, 2, 3])
    if not seconds > 0:
        parser.error(f"--seconds {seconds:g}: give a positive length")
    t0 = time.process_time()
    general = general_boxer()
    print(f"{seconds:g} s bouts, seeds {' '.join(map(str, seeds))}, no physics; shares are of "
          "attacks thrown; each fighter's seeds pooled\n")
    print(HEADER)
    print("|" + "---|" * (HEADER.count("|") - 1), flush=True)
    general_pool: list[FighterStats] = []
    every: list[FighterStats] = []
    skipped, cpu, starred = "", 0.0, False
    for bout in bouts(seconds, general, with_cmu=not args.quick):
        if isinstance(bout, str):
            skipped = bout
            continue
        per_fighter, solve_cpu = solve_stats(bout, seeds)
        cpu += solve_cpu
        alike = len(seeds) > 1 and all(seeds_alike(stats) for stats in per_fighter.values())
        starred |= alike
        shot = bout.name + (" *" if alike else "")
        for fighter in bout.fighters:
            stats = pooled(per_fighter[fighter.path], fighter.path)
            boxer = is_general_boxer(fighter.style, general)
            every.append(stats)
            if boxer:
                general_pool.append(stats)
            style = fighter.style.name + (" (GB)" if boxer else "")
            print(row(shot, fighter.path.rsplit("/", 1)[-1], style, stats), flush=True)
    print(row("all", f"{len(every)} fighters", "any", pooled(every)))
    pool = pooled(general_pool)
    print(row("**pooled**", f"{len(general_pool)} fighters", "General Boxer", pool))
    if skipped:
        print(f"\n({skipped})")
    print("\nGB: a General Boxer (Table 1's objective at any depth and temperature)."
          + ("\n*: every seed gave every fighter of the shot the same counts (choices at "
             "temperature 0 draw nothing)." if starred else "") + "\n")
    print("\n".join(targets(pool, seconds)))
    print(f"\nsolves: {cpu:.1f} CPU s; in all {time.process_time() - t0:.1f} CPU s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
