"""Fights that defend, as real bouts count them (issue 14), over the shipped shots (slow).

The pooled General Boxers of the demo, every scenario and, when ../shared/mocap holds them,
the CMU 14_01 against 13_17 pair, 60 s each for seeds 1 to 3, exactly as
``benchmarks/bench_fight_stats.py`` solves and counts them: 15 to 40 attacks thrown a
fighter-minute, 20 to 45% of them landing, at least 25% blocked or dodged (CompuBox counts
of professional bouts: about a third of punches land, most of the rest are blocked, slipped
or missed). Run alone with ``pytest -m section7``.
"""

from __future__ import annotations

import sys

import pytest
from conftest import REPO

sys.path.insert(0, str(REPO / "benchmarks"))

import bench_fight_stats as bench

from usdfight.fightstats import pooled

pytestmark = pytest.mark.section7

SECONDS = 60.0
SEEDS = [1, 2, 3]


@pytest.fixture(scope="module")
def solved():
    """(every General Boxer's stats, each fighter's seeds pooled; why the CMU pair is
    missing, or "")."""
    general = bench.general_boxer()
    out = []
    missing = ""
    for bout in bench.bouts(SECONDS, general, with_cmu=True):
        if isinstance(bout, str):
            missing = bout
            continue
        per_fighter, _ = bench.solve_stats(bout, SEEDS)
        for fighter in bout.fighters:
            if bench.is_general_boxer(fighter.style, general):
                out.append(pooled(per_fighter[fighter.path], fighter.path))
    return out, missing


def test_general_boxers_throw_land_and_are_blocked_as_in_real_bouts(solved):
    general_boxers, missing = solved
    if missing:
        # Issue 14's pool includes the real-capture pair; the sample fighters alone throw
        # more (their shadow-boxing tempo: 42 a minute pooled, README Known limits).
        pytest.skip(missing)
    assert len(general_boxers) >= 10
    pool = pooled(general_boxers)
    low, high = bench.TARGET_THROWN_PER_MINUTE
    assert low <= pool.thrown_per_minute <= high, pool.thrown_per_minute
    landed = pool.share(pool.landed)
    assert bench.TARGET_LANDED[0] <= landed <= bench.TARGET_LANDED[1], landed
    defended = pool.share(pool.blocked + pool.dodged)
    assert defended >= bench.TARGET_BLOCKED_OR_DODGED, defended


def test_every_general_boxer_blocks_or_dodges_strikes(solved):
    general_boxers, _ = solved
    assert len(general_boxers) >= 8
    for stats in general_boxers:
        assert stats.defenses > 0, stats.fighter
