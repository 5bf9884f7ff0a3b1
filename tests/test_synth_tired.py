"""The tired sample performer against the paper's statistic (section 7, issue 14).

The paper's tired boxer gave 240 actions in 7 minutes against the energetic kickboxer's 279
(0.86). Here each performer's 120 s take of one seed is ingested by the analysis, which
counts its actions, and measured by the fixed figures of ``tests/reference_metrics.py``
(strike peak speed, guard height, strike recovery). ``benchmarks/bench_tired.py
--condition-only`` prints the same figures at 120 s and at 7 minutes. Shorter takes would
not show the ratio: the first 25 s or so of every take act each of the performer's actions
once, the energetic performer's slow kicks included (at 60 s, seed 1, both give about 90).
"""

from __future__ import annotations

from functools import cache

import pytest
import reference_metrics as rm

from usdfight.analysis.library import build_library
from usdfight.synth import generate_take

SECONDS = 120.0
SEEDS = (1, 2, 3)


@cache
def condition(performer: str, seconds: float, seed: int) -> dict[str, float]:
    """Actions of the ingested take; its strike speed and rate, guard and strike recovery."""
    clip, _ = generate_take(performer, seconds, seed)
    library, _ = build_library([clip], performer, performer)
    _, gpos = clip.global_transforms()
    take = rm.Take(clip.skeleton.names, gpos, clip.fps)
    return {"actions": len(library.actions), "speed": rm.median_strike_peak_speed(take),
            "strikes": rm.strike_rate_per_minute(take), "guard": rm.guard_height(take),
            "recovery": rm.median_strike_recovery(take)}


def _pair(seed: int) -> tuple[dict[str, float], dict[str, float]]:
    return condition("tired", SECONDS, seed), condition("energetic", SECONDS, seed)


@pytest.mark.parametrize("seed", SEEDS)
def test_tired_boxer_acts_0_8_to_0_9_as_often_as_the_energetic_one_like_the_papers(seed):
    # Measured: 179 / 201 = 0.891, 185 / 218 = 0.849, 185 / 215 = 0.860 (seeds 1, 2, 3).
    tired, energetic = _pair(seed)
    assert 0.80 <= tired["actions"] / energetic["actions"] <= 0.90, (tired, energetic)


@pytest.mark.parametrize("seed", SEEDS)
def test_tired_strikes_peak_15_to_30_percent_slower_and_come_less_often(seed):
    # Measured: 19.9%, 21.0%, 18.5% below (4.77 against 5.95 m/s for seed 1); 51.5 against
    # 64.0 strikes a minute for seed 1.
    tired, energetic = _pair(seed)
    assert 0.70 * energetic["speed"] <= tired["speed"] <= 0.85 * energetic["speed"]
    assert tired["strikes"] < energetic["strikes"]


@pytest.mark.parametrize("seed", SEEDS)
def test_tired_guard_is_held_lower(seed):
    # Measured: 1.23 against 1.35 m above the floor for every seed.
    tired, energetic = _pair(seed)
    assert tired["guard"] <= energetic["guard"] - 0.06


@pytest.mark.parametrize("seed", SEEDS)
def test_tired_strikes_take_longer_to_come_back(seed):
    # Measured: 0.200 to 0.217 s against 0.133 s (12 or 13 frames against 8 at 60 fps).
    tired, energetic = _pair(seed)
    assert tired["recovery"] >= 1.3 * energetic["recovery"]
