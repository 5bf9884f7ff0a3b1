"""Shared test fixtures: where the real capture data lives, and temporary output folders."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MOCAP_DIR = REPO.parent / "shared" / "mocap"
CMU_TAKES = {
    "14_01": "cmu_14_01_boxing_subject14.bvh",
    "14_02": "cmu_14_02_boxing_subject14.bvh",
    "13_17": "cmu_13_17_boxing_subject13.bvh",
    "14_06": "cmu_14_06_warmup_jumpingjacks_jog_squats.bvh",
}


def mocap_take(key: str) -> Path:
    """Path of a CMU take of ../shared/mocap; skips the test when the data is absent."""
    path = MOCAP_DIR / CMU_TAKES[key]
    if not path.is_file():
        pytest.skip(f"real capture data not found at {path} (the CMU takes live in "
                    "../shared/mocap beside the checkout)")
    return path


@pytest.fixture
def repo() -> Path:
    """The repository root."""
    return REPO
