"""Fight statistics counted from a hand-made bout: thrown, outcomes, defenses, distance."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest
from conftest import REPO

from usdfight.analysis.joints import detect_joints
from usdfight.fightstats import fighter_stats, longest_gap_s, pooled
from usdfight.records import (
    Action,
    BoutResult,
    Event,
    Fighter,
    FighterMotion,
    Launch,
    MotionLibrary,
    Style,
)
from usdfight.synth.body import sample_skeleton

FPS = 10.0
FRAMES = 201  # 20 s
RED, BLUE = "/Shot/Red", "/Shot/Blue"
KINDS = {"jab": "attack", "hook": "attack", "straight": "attack", "parry": "defense",
         "block": "defense", "slipLeft": "defense", "guard": "transition",
         "headSnap": "reaction"}


def library(name: str) -> MotionLibrary:
    skeleton = sample_skeleton()
    actions = [Action(label, 0, 0, 10, kind, label) for label, kind in KINDS.items()]
    return MotionLibrary(name, name, skeleton, detect_joints(skeleton), [], actions)


def motion(path: str, xs: np.ndarray, launches: list[Launch]) -> FighterMotion:
    """A fighter whose hips stand at ``(xs[frame], 0)``."""
    skeleton = sample_skeleton()
    lrot = np.tile([0.0, 0.0, 0.0, 1.0], (FRAMES, skeleton.joint_count, 1))
    lpos = np.tile(skeleton.offsets, (FRAMES, 1, 1))
    lpos[:, 0] = np.stack([xs, np.full(FRAMES, 0.95), np.zeros(FRAMES)], axis=-1)
    return FighterMotion(path, skeleton, detect_joints(skeleton), lrot, lpos, path,
                         launches=launches)


@pytest.fixture(scope="module")
def bout():
    """Red throws four attacks (one lands, one is blocked, one dodged, one misses), takes a
    hit reaction and parries once; Blue throws one that lands, blocks and slips by choice
    and dodges once while only in guard. Blue steps back from 1 m to 2 m after 10 s."""
    red_launches = [Launch(0, "jab", "lib"), Launch(20, "hook", "lib"),
                    Launch(40, "parry", "lib"), Launch(60, "straight", "lib"),
                    Launch(80, "headSnap", "reactions", forced=True), Launch(100, "jab", "lib"),
                    Launch(150, "guard", "lib")]
    blue_launches = [Launch(10, "block", "lib"), Launch(30, "jab", "lib"),
                     Launch(70, "guard", "lib"), Launch(190, "slipLeft", "lib")]
    blue_x = np.where(np.arange(FRAMES) <= 100, 0.5, 1.5)
    motions = [motion(RED, np.full(FRAMES, -0.5), red_launches),
               motion(BLUE, blue_x, blue_launches)]
    events = [
        Event(0.0, "launch", RED, BLUE, "jab"),
        Event(0.5, "hit", RED, BLUE, "jab", 3.0),
        Event(2.5, "block", BLUE, RED, "block"),       # Blue's block in progress
        Event(3.5, "hit", BLUE, RED, "jab", 2.0),
        Event(6.5, "miss", RED, BLUE, "straight", 0.0, (0.1, 1.5, 0.0)),
        Event(8.2, "knockdown", BLUE, RED, "jab"),     # not an attack outcome
        Event(10.5, "dodge", BLUE, RED, "guard"),      # Blue only in guard: a defense too
    ]
    result = BoutResult(motions, events, FPS)
    fighters = [Fighter(RED, "lib", Style("GeneralBoxer"), RED, (-0.5, 0.0), 0.0),
                Fighter(BLUE, "lib", Style("GeneralBoxer"), BLUE, (0.5, 0.0), 0.0)]
    libraries = {"lib": library("lib"), "reactions": library("reactions")}
    return fighter_stats(result, libraries, fighters)


def test_attacks_thrown_are_chosen_attack_launches_and_their_outcomes_are_counted(bout):
    red, blue = bout[RED], bout[BLUE]
    assert list(bout) == [RED, BLUE]
    assert red.seconds == pytest.approx(20.0)
    assert (red.thrown, red.landed, red.blocked, red.dodged, red.missed) == (4, 1, 1, 1, 1)
    assert red.unresolved == 0
    assert red.thrown_per_minute == pytest.approx(12.0)
    assert [red.share(n) for n in (red.landed, red.missed)] == [0.25, 0.25]
    assert (blue.thrown, blue.landed, blue.blocked, blue.dodged, blue.missed) == (1, 1, 0, 0, 0)


def test_defenses_are_chosen_defense_launches_and_blocks_or_dodges_made_in_guard(bout):
    red, blue = bout[RED], bout[BLUE]
    assert red.defenses == 1  # the parry at 4 s; the forced reaction is no defense
    assert red.longest_without_defense_s == pytest.approx(16.0)
    assert blue.defenses == 3  # block at 1 s, the guard's dodge at 10.5 s, slip at 19 s
    assert blue.longest_without_defense_s == pytest.approx(9.5)
    assert blue.defenses_per_minute == pytest.approx(9.0)


def test_distance_is_to_the_nearest_opponent_frame_by_frame(bout):
    red = bout[RED]
    assert red.distances_m.shape == (FRAMES,)
    np.testing.assert_allclose(red.distances_m[:101], 1.0)
    np.testing.assert_allclose(red.distances_m[101:], 2.0)
    assert red.median_distance_m == pytest.approx(1.0)


def test_pooled_figures_are_per_fighter_minute_and_shares_of_all_thrown(bout):
    pool = pooled(bout.values(), "GeneralBoxer")
    assert pool.fighter == "GeneralBoxer" and pool.seconds == pytest.approx(40.0)
    assert (pool.thrown, pool.landed, pool.blocked, pool.dodged, pool.missed) == (5, 2, 1, 1, 1)
    assert pool.thrown_per_minute == pytest.approx(7.5)
    assert pool.share(pool.blocked + pool.dodged) == pytest.approx(0.4)
    assert pool.defenses == 4 and pool.longest_without_defense_s == pytest.approx(16.0)
    assert pool.distances_m.shape == (2 * FRAMES,)
    assert pool.median_distance_m == pytest.approx(1.0)


def test_a_fighter_that_never_defends_goes_the_whole_bout_without_and_no_throw_has_no_share():
    assert longest_gap_s([], 20.0) == 20.0
    assert longest_gap_s([4.0, 5.0, 18.0], 20.0) == 13.0
    empty = pooled([])
    assert empty.thrown == 0 and np.isnan(empty.share(0)) and np.isnan(empty.thrown_per_minute)
    assert np.isnan(empty.median_distance_m)


def test_the_fight_stats_benchmark_runs_quick_and_prints_the_targets(capsys, monkeypatch):
    """``bench_fight_stats.py --quick --seconds 5`` (about 10 to 20 s on 2 cores)."""
    spec = importlib.util.spec_from_file_location(
        "bench_fight_stats", REPO / "benchmarks" / "bench_fight_stats.py")
    bench = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, bench)  # its dataclass looks itself up there
    spec.loader.exec_module(bench)
    assert bench.main(["--quick", "--seconds", "5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split(" | ")[0] + " | " + line.split(" | ")[1]: line.split(" | ")
            for line in lines if line.startswith("| ") and line.count("|") == 13}
    demo_red = rows["| demo | Red"]
    assert demo_red[2] == "GeneralBoxer (GB)" and float(demo_red[3]) > 0
    pool = next(cells for key, cells in rows.items() if key.startswith("| **pooled**"))
    assert pool[2] == "General Boxer" and float(pool[3]) > 0
    assert sum(row[2].endswith("(GB)") for row in rows.values()) == int(pool[1].split()[0])
    verdicts = [line.rsplit(" | ", 1)[-1] for line in lines
                if line.startswith("| ") and line.count("|") == 4 and "target" not in line]
    assert len(verdicts) == 4
    assert verdicts[-1] == "not tested (5 s bouts) |"
    assert all(v in ("yes |", "no |") for v in verdicts[:3])
