"""The sample boxers side by side with real shadow boxing (CMU subject 14), by fixed figures.

Figures come from ``tests/reference_metrics.py`` (which imports nothing from ``usdfight``):
strike rate, median strike peak speed and double-support fraction. Skips where the CMU takes
of ``../shared/mocap`` are absent.
"""

from __future__ import annotations

from functools import cache

import pytest
import reference_metrics as rm
from conftest import mocap_take

from usdfight.synth import generate_take

FIGURES = ("strike_rate_per_minute", "median_strike_peak_speed", "double_support_fraction")


@cache
def _synthetic(performer: str) -> dict[str, float]:
    clip, _ = generate_take(performer, 120.0, 1)
    _, gpos = clip.global_transforms()
    return rm.summary(rm.Take(clip.skeleton.names, gpos, clip.fps))


@pytest.mark.parametrize("figure", FIGURES)
def test_energetic_take_is_within_a_factor_of_one_and_a_half_of_subject_14(figure):
    real = rm.summary(rm.load_bvh(mocap_take("14_01")))
    ours = _synthetic("energetic")
    ratio = ours[figure] / real[figure]
    assert 1 / 1.5 <= ratio <= 1.5, f"{figure}: ours {ours[figure]:.3f}, CMU {real[figure]:.3f}"


def test_reference_figures_tell_boxing_from_a_warm_up():
    boxing = rm.summary(rm.load_bvh(mocap_take("14_01")))
    warmup = rm.summary(rm.load_bvh(mocap_take("14_06")))
    assert boxing["strike_rate_per_minute"] > 10 * warmup["strike_rate_per_minute"]
    assert boxing["double_support_fraction"] < warmup["double_support_fraction"]
