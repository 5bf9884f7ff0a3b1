"""One home for each rule (usdfight.rules): the shot reader, the planner and the crowd apply
the same start separation and the same symmetric fight permission."""

from __future__ import annotations

import dataclasses

import numpy as np
import plan_fixtures as pf
import pytest

from usdfight.crowd.grouping import FightGroup, opponents_in_group
from usdfight.crowd.solve import separate_overlaps
from usdfight.errors import BadInput
from usdfight.plan import solve_bout
from usdfight.plan.bout import make_context
from usdfight.rules import MIN_START_SEPARATION_M, check_start_separation, eligibility, may_fight


@pytest.fixture(scope="module")
def libraries():
    return {"boxer": pf.library()}


def test_the_planner_refuses_starts_just_inside_the_separation_and_the_crowd_pushes_to_it(
        libraries):
    a, b = pf.facing_pair(1.0)
    close = dataclasses.replace(b, position=(a.position[0] + 0.99 * MIN_START_SEPARATION_M,
                                             0.0))
    with pytest.raises(BadInput, match="overlapping"):
        check_start_separation([a, close])
    with pytest.raises(BadInput, match="overlapping"):
        solve_bout([a, close], libraries, 30, 30.0, seed=0)
    pushed = separate_overlaps(np.array([a.position, close.position]))
    apart = dataclasses.replace(close, position=tuple(pushed[1]))
    check_start_separation([dataclasses.replace(a, position=tuple(pushed[0])), apart])


def test_fight_permission_is_symmetric_and_the_planner_and_the_groups_agree(libraries):
    red = dataclasses.replace(pf.fighter("/R", (0.0, 0.0), team="red"), opponents=("/B1",))
    blue_one = dataclasses.replace(pf.fighter("/B1", (1.0, 0.0), team="blue"),
                                   opponents=("/R2",))
    blue_two = pf.fighter("/B2", (-1.0, 0.0), team="blue")
    fighters = [red, blue_one, blue_two]
    # /R names /B1 only, /B1 names someone else: nobody here may fight anybody.
    assert not may_fight("red", "blue", ("/B1",), ("/R2",), "/R", "/B1")
    assert not eligibility(fighters).any()
    in_group = opponents_in_group(FightGroup(("/B1", "/B2", "/R"), True),
                                  [f.path for f in fighters], [f.team for f in fighters],
                                  [f.opponents for f in fighters])
    assert in_group == {"/B1": (), "/B2": (), "/R": ()}
    with pytest.raises(BadInput, match="/R: no opponent"):
        make_context(fighters, libraries, 60, 30.0)
    mutual = dataclasses.replace(blue_one, opponents=("/R",))
    assert make_context([red, mutual], libraries, 60, 30.0).opponents == [[1], [0]]
