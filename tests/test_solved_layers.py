"""Refactors keep fights byte-identical: the solved layers of the demo, every scenario and a
crowd match the hashes recorded in ``tests/data/solved_layers.json``.

A change meant to change fights re-records them with ``python tests/solved_layers.py
--record`` (see :mod:`solved_layers`).
"""

from __future__ import annotations

import pytest
from solved_layers import CASES, environment, expected, recorded_environment, solve_and_hash


def test_every_case_is_recorded():
    assert sorted(expected()) == sorted(CASES), \
        "run: python tests/solved_layers.py --record"


@pytest.mark.parametrize("case", list(CASES))
def test_solved_layers_are_byte_identical_to_the_recorded_hashes(case, tmp_path):
    here, then = environment(), recorded_environment()
    if here != then:
        differ = ", ".join(f"{k} {then.get(k)} there, {v} here" for k, v in here.items()
                           if then.get(k) != v)
        pytest.skip(f"hashes recorded with other numerical packages ({differ}); re-record "
                    "with python tests/solved_layers.py --record to pin this environment")
    recorded = expected().get(case)
    if recorded is None:
        pytest.fail(f"{case} has no recorded hashes: run python tests/solved_layers.py "
                    f"--record {case}")
    assert solve_and_hash(case, tmp_path) == recorded, \
        (f"{case}: the solved layers changed; if the change is meant to change fights, "
         f"re-record with python tests/solved_layers.py --record {case}")
