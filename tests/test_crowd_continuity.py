"""Crowd windows continue one bout: the planner's end state of a window starts the next.

A pair solved by the crowd solver in one-second windows (the real planner, on the small
fixture library of tests/plan_fixtures.py, at temperature 0) must launch, hit and score what
one ``solve_bout`` over the whole span does: actions in progress at a boundary run on, hit
reactions and damage carry over, and the pose never jumps at a join.
"""

from __future__ import annotations

import numpy as np
import plan_fixtures as pf
import pytest

from usdfight.crowd.pieces import load_pieces
from usdfight.crowd.solve import CrowdSettings, solve_crowd
from usdfight.motion.skeleton import fk
from usdfight.plan import solve_bout

FRAMES = 181
SETTINGS = CrowdSettings(frame_count=FRAMES, fps=30.0, seed=5, regroup_interval=1.0)
BOUNDARIES = (30, 60, 90, 120, 150)


@pytest.fixture(scope="module")
def libraries():
    return {"boxer": pf.library()}


@pytest.fixture(scope="module")
def pair():
    return list(pf.facing_pair(1.2, depth_a=3, depth_b=2))


@pytest.fixture(scope="module")
def whole(libraries, pair):
    return solve_bout(pair, libraries, FRAMES, 30.0, seed=5)


@pytest.fixture(scope="module")
def windowed(libraries, pair, tmp_path_factory):
    work = tmp_path_factory.mktemp("continuity") / "work"
    result = solve_crowd(pair, libraries, SETTINGS, work_dir=work, keep_work=True)
    return result, work


def _launches(motion):
    return [(x.frame, x.action, x.forced) for x in motion.launches]


def _joints(motion):
    return fk(motion.lrot, motion.lpos, motion.skeleton.parents)[1]


def test_windows_launch_and_hit_what_one_bout_does(whole, windowed):
    result, _ = windowed
    assert result.stats["crowd"]["windows"] == len(BOUNDARIES) + 1
    for one, cut in zip(whole.motions, result.motions):
        assert _launches(cut) == _launches(one)
    hits = [(round(e.time, 6), e.actor, e.target, round(e.damage, 6)) for e in whole.events
            if e.kind == "hit"]
    assert hits and hits == [(round(e.time, 6), e.actor, e.target, round(e.damage, 6))
                             for e in result.events if e.kind == "hit"]


def test_an_action_in_progress_at_a_boundary_runs_on_into_the_next_window(whole, windowed):
    _, work = windowed
    running = 0
    for w, boundary in enumerate(BOUNDARIES):
        pieces, _ = load_pieces(work / f"w{w:04d}.npz")
        for piece in pieces:
            for path, state in piece.end_states.items():
                if state.remaining > 0 and state.elapsed > 0:
                    running += 1
                    motion = next(m for m in whole.motions if m.fighter == path)
                    # one bout launched it before the boundary and nothing at the boundary
                    assert boundary not in [x.frame for x in motion.launches]
    assert running >= 3


def test_damage_totals_and_knockdown_state_carry_over(whole, windowed):
    result, _ = windowed
    for path, state in whole.stats["end_states"].items():
        carried = result.stats["end_states"][path]
        assert carried.damage_given == pytest.approx(state.damage_given)
        assert carried.damage_taken == pytest.approx(state.damage_taken)
        assert carried.damage_taken > 0
        assert carried.knocked_down == state.knocked_down
    for motion in result.motions:
        # Hits landed, and what went through the guard of blocked strikes.
        given = sum(e.damage for e in result.events if e.kind == "hit" and e.actor == motion.fighter)
        given += sum(e.damage for e in result.events
                     if e.kind == "block" and e.target == motion.fighter)
        assert result.stats["end_states"][motion.fighter].damage_given == pytest.approx(given)


def test_the_pose_never_jumps_at_a_join(whole, windowed):
    result, _ = windowed
    for one, cut in zip(whole.motions, result.motions):
        joints_one, joints_cut = _joints(one), _joints(cut)
        steps_one = np.linalg.norm(np.diff(joints_one, axis=0), axis=-1).max(axis=1)
        steps_cut = np.linalg.norm(np.diff(joints_cut, axis=0), axis=-1).max(axis=1)
        for boundary in BOUNDARIES:
            near = slice(boundary - 1, boundary + 3)
            # no joint moves faster across a join than the fastest motion of the bout
            assert steps_cut[near].max() <= steps_one.max() + 0.01
        # and the windowed motion stays close to the one bout: a window restarts each
        # fighter where the planner placed it, while the synthesised root has been shifted
        # by foot planting (``plan.synthesis.plant_support_feet``), by up to about 0.2 m
        # after a run of hit reactions (0.19 m in this bout)
        assert np.linalg.norm(joints_cut - joints_one, axis=-1).max() < 0.2


def test_two_workers_and_a_resume_continue_to_the_same_bytes(libraries, pair, windowed, tmp_path):
    result, _ = windowed
    on_two = solve_crowd(pair, libraries, SETTINGS, workers=2)
    work = tmp_path / "work"

    def stop(progress):
        if progress.window == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        solve_crowd(pair, libraries, SETTINGS, work_dir=work, progress=stop)
    resumed = solve_crowd(pair, libraries, SETTINGS, work_dir=work, resume=True)
    for other in (on_two, resumed):
        for x, y in zip(result.motions, other.motions):
            assert x.lrot.tobytes() == y.lrot.tobytes() and x.lpos.tobytes() == y.lpos.tobytes()
            assert x.launches == y.launches
        assert other.events == result.events
        assert other.stats["end_states"] == result.stats["end_states"]
