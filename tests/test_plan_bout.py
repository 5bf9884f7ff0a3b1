"""solve_bout: symmetry, determinism, reactions, bad input, synthesis and summaries."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import plan_fixtures as pf
import pytest

from usdfight.errors import BadInput, EmptyLibrary, SearchTooLarge
from usdfight.motion.skeleton import fk
from usdfight.plan import solve_bout
from usdfight.plan.bout import select
from usdfight.plan.synthesis import plant_support_feet
from usdfight.records import EndState, Event, FighterSummary


@pytest.fixture(scope="module")
def libraries():
    return {"boxer": pf.library()}


@pytest.fixture(scope="module")
def bout(libraries):
    a, b = pf.facing_pair(1.3, depth_a=3, depth_b=2)
    return solve_bout([a, b], libraries, 240, 30.0, seed=7)


def test_motions_cover_every_frame_and_events_are_sorted(bout):
    assert [m.fighter for m in bout.motions] == ["/Shot/A", "/Shot/B"]
    for motion in bout.motions:
        assert motion.lrot.shape == (240, 13, 4) and motion.lpos.shape == (240, 13, 3)
        assert np.allclose(np.linalg.norm(motion.lrot, axis=-1), 1.0)
        assert motion.launches[0].frame == 0
    keys = [(e.time, e.actor, e.kind) for e in bout.events]
    assert keys == sorted(keys)
    assert {"launch", "hit"} <= {e.kind for e in bout.events}
    assert bout.stats["decisions"] > 0 and 0 < bout.stats["share_pruned"] < 1


def test_every_hit_is_followed_by_a_forced_reaction_of_the_struck_fighter(bout):
    for hit in (e for e in bout.events if e.kind == "hit"):
        motion = next(m for m in bout.motions if m.fighter == hit.target)
        frame = round(hit.time * bout.fps)
        forced = [launch for launch in motion.launches if launch.forced and launch.frame == frame]
        assert forced, f"no reaction at frame {frame}"


def test_the_root_is_carried_without_jumps_across_action_boundaries(bout):
    for motion in bout.motions:
        steps = np.linalg.norm(np.diff(motion.lpos[:, 0, [0, 2]], axis=0), axis=-1)
        assert steps.max() < 0.08


def test_summary_counts_match_the_events(bout):
    a, b = bout.motions
    hits_by_a = [e for e in bout.events if e.kind == "hit" and e.actor == a.fighter]
    assert a.summary.attacks_landed == len(hits_by_a)
    assert a.summary.damage_given == pytest.approx(sum(e.damage for e in hits_by_a))
    assert a.summary.damage_given == pytest.approx(b.summary.damage_taken)
    assert sum(a.summary.actions_by_kind.values()) == len(a.launches)
    assert 0.3 < a.summary.median_distance_m < 3.0


def test_same_inputs_and_seed_give_identical_arrays(libraries):
    a, b = pf.facing_pair(1.2, temperature=0.3)
    first = solve_bout([a, b], libraries, 150, 30.0, seed=3)
    second = solve_bout([a, b], libraries, 150, 30.0, seed=3)
    for m1, m2 in zip(first.motions, second.motions):
        assert m1.lrot.tobytes() == m2.lrot.tobytes() and m1.lpos.tobytes() == m2.lpos.tobytes()
    assert first.events == second.events


def test_a_mirrored_start_gives_the_mirrored_fight(libraries):
    a, b = pf.facing_pair(1.1, depth_a=3, depth_b=2)
    swapped_a = dataclasses.replace(a, position=b.position, heading=b.heading, style=b.style)
    swapped_b = dataclasses.replace(b, position=a.position, heading=a.heading, style=a.style)
    first = solve_bout([a, b], libraries, 180, 30.0, seed=1)
    second = solve_bout([swapped_a, swapped_b], libraries, 180, 30.0, seed=1)
    np.testing.assert_allclose(first.motions[0].lpos, second.motions[1].lpos, atol=1e-9)
    np.testing.assert_allclose(first.motions[1].lrot, second.motions[0].lrot, atol=1e-9)
    swap = {"/Shot/A": "/Shot/B", "/Shot/B": "/Shot/A", "": ""}
    mirrored = sorted((e.time, e.kind, swap[e.actor], swap[e.target], e.action)
                      for e in second.events)
    assert sorted((e.time, e.kind, e.actor, e.target, e.action) for e in first.events) == mirrored


def test_reactions_come_from_the_reaction_library_when_the_own_has_none():
    libraries = {"noreact": pf.library("noreact", with_reactions=False), "react": pf.library()}
    a, b = pf.facing_pair(1.0, library="noreact", reaction_library="react")
    result = solve_bout([a, b], libraries, 240, 30.0, seed=2)
    reaction_launches = [launch for m in result.motions for launch in m.launches if launch.forced]
    assert reaction_launches and all(launch.library == "react" for launch in reaction_launches)


def test_without_any_reactions_the_error_names_the_fighter():
    libraries = {"noreact": pf.library("noreact", with_reactions=False)}
    a, b = pf.facing_pair(1.0, library="noreact")
    with pytest.raises(EmptyLibrary, match="/Shot/A"):
        solve_bout([a, b], libraries, 60, 30.0, seed=0)


@pytest.mark.parametrize("depth, error", [(0, BadInput), (40, SearchTooLarge)])
def test_absurd_depths_are_refused_naming_the_fighter(libraries, depth, error):
    a, b = pf.facing_pair(1.0)
    b = dataclasses.replace(b, style=dataclasses.replace(b.style, depth=depth))
    with pytest.raises(error, match="/Shot/B"):
        solve_bout([a, b], libraries, 60, 30.0, seed=0)


def test_empty_frame_range_and_overlapping_starts_are_refused(libraries):
    a, b = pf.facing_pair(1.0)
    with pytest.raises(BadInput, match="empty"):
        solve_bout([a, b], libraries, 0, 30.0, seed=0)
    with pytest.raises(BadInput, match="overlapping"):
        solve_bout([a, dataclasses.replace(b, position=(a.position[0] + 0.1, 0.0))], libraries,
                   30, 30.0, seed=0)


def test_temperature_zero_picks_the_best_and_ties_go_to_the_lowest_action():
    rng = np.random.default_rng(0)
    assert select(np.array([1.0, 3.0, 3.0]), np.array([5, 9, 2]), 0.0, rng) == 2
    picks = {select(np.array([1.0, 1.2, 0.9]), np.array([0, 1, 2]), 0.3,
                    np.random.default_rng(s)) for s in range(40)}
    assert len(picks) > 1


def test_planting_keeps_a_sliding_support_foot_in_place():
    library = pf.library()
    skeleton = library.skeleton
    frames = 40
    lrot = np.tile([0.0, 0.0, 0.0, 1.0], (frames, skeleton.joint_count, 1))
    lpos = np.tile(skeleton.offsets, (frames, 1, 1))
    lpos[:, 0, 2] = np.linspace(0.0, 0.1, frames)  # the whole body glides 10 cm
    planted = plant_support_feet(lrot, lpos, skeleton, library, 30.0)
    foot = fk(lrot, planted, skeleton.parents)[1][:, library.joints.left_foot]
    assert np.ptp(foot[:, 2]) < 0.01


def test_two_chasers_and_a_runaway_share_one_tree_and_a_catch_ends_the_chase():
    runner = pf.library("runner")
    runner.actions[:] = [a for a in runner.actions if a.kind != "attack"]
    libraries = {"runner": runner}
    chaser = {"library": "runner", "r_d": 0.1, "wd_minus": 0.0, "depth": 2}
    runaway = {"library": "runner", "r_d": 3.0, "wd_plus_short": 0.0, "wd_plus_long": 0.0, "depth": 2}
    fighters = [pf.fighter("/Shot/C1", (-0.6, 0.0), np.pi / 2, team="chasers", **chaser),
                pf.fighter("/Shot/C2", (0.0, -0.6), 0.0, team="chasers", **chaser),
                pf.fighter("/Shot/R", (0.0, 0.0), 0.0, team="runaway", **runaway)]
    result = solve_bout(fighters, libraries, 300, 30.0, seed=0)
    caught = [e for e in result.events if e.kind == "caught"]
    assert len(caught) <= 1
    if caught:
        assert caught[0].target == "/Shot/R"
        assert max(launch.frame for m in result.motions for launch in m.launches) <= \
            round(caught[0].time * 30.0) + 1


def test_progress_is_reported_in_frames_planned(libraries):
    a, b = pf.facing_pair(1.2)
    seen: list[int] = []
    solve_bout([a, b], libraries, 90, 30.0, seed=0, progress=seen.append)
    assert seen and seen == sorted(seen) and 0 <= seen[-1] < 90


def _continue(first, fighters):
    """The fighters placed where ``first`` left them, with its end states."""
    states = first.stats["end_states"]
    return [dataclasses.replace(f, position=states[f.path].position,
                                heading=states[f.path].heading) for f in fighters], states


def test_the_summary_dict_has_the_keys_solve_json_prints(bout):
    summary = bout.motions[0].summary
    assert list(summary.as_dict()) == [
        "actions_by_kind", "short_range_attacks", "long_range_attacks", "attacks_thrown",
        "attacks_landed", "attacks_blocked", "attacks_dodged", "attacks_missed", "blocks_made",
        "dodges_made", "defenses_made", "knockdowns", "damage_given", "damage_taken",
        "median_distance_m", "checkpoints_passed", "caught_at"]
    assert FighterSummary.from_dict(json.loads(json.dumps(summary.as_dict()))) == summary


def test_end_states_come_back_from_their_json_form_unchanged(libraries):
    """A crowd work file stores each EndState as JSON text: reading it back gives the very
    same record, pending events (whose actor the file leaves out) included."""
    a, b = pf.facing_pair(1.2, depth_a=3, depth_b=2)
    states = solve_bout([a, b], libraries, 91, 30.0, seed=5).stats["end_states"]
    assert all(isinstance(state, EndState) for state in states.values())
    text = json.dumps({path: state.to_json() for path, state in states.items()}, sort_keys=True)
    assert {path: EndState.from_json(values, path)
            for path, values in json.loads(text).items()} == states
    pending = dataclasses.replace(states["/Shot/A"], pending_events=(
        Event(0.25, "hit", "/Shot/A", "/Shot/B", "jab", 3.5, (0.1, 1.5, 0.0)),))
    assert EndState.from_json(json.loads(json.dumps(pending.to_json())), "/Shot/A") == pending


@pytest.mark.parametrize("span", [77, 90])
def test_a_bout_cut_in_two_windows_launches_what_one_bout_launches(libraries, span):
    """The cut falls inside a step (77) and inside a hit reaction (90)."""
    import pickle

    a, b = pf.facing_pair(1.2, depth_a=3, depth_b=2)
    whole = solve_bout([a, b], libraries, 2 * span + 1, 30.0, seed=5)
    first = solve_bout([a, b], libraries, span + 1, 30.0, seed=5, search_frames=2 * span + 1)
    placed, states = _continue(first, [a, b])
    assert pickle.loads(pickle.dumps(states)) == states
    second = solve_bout(placed, libraries, span + 1, 30.0, seed=5, initial_states=states)
    for one, early, late in zip(whole.motions, first.motions, second.motions):
        joined = [(x.frame, x.action, x.forced) for x in early.launches] + [
            (x.frame + span, x.action, x.forced) for x in late.launches]
        assert [(x.frame, x.action, x.forced) for x in one.launches] == joined
    hits = [(round(e.time, 6), e.actor, round(e.damage, 6)) for e in whole.events
            if e.kind == "hit"]
    split = [(round(e.time, 6), e.actor, round(e.damage, 6)) for e in first.events
             if e.kind == "hit"] + [(round(e.time + span / 30.0, 6), e.actor, round(e.damage, 6))
                                    for e in second.events if e.kind == "hit"]
    assert hits and hits == split
    assert all(m.launches for m in second.motions)
    ends = whole.stats["end_states"]
    for path, state in second.stats["end_states"].items():
        assert state.action == ends[path].action
        assert state.damage_given == pytest.approx(ends[path].damage_given)


def test_the_chaser_never_runs_through_the_runaway_in_the_scenario_shot():
    """stages/scenarios/chaser_vs_runaway.usda: hips stay a body width apart on every frame,
    through the catch and after it (the chase ends and both stop where it left them)."""
    from pathlib import Path

    from usdfight.usd.shot import read_shot

    shot = read_shot(Path(__file__).parents[1] / "stages/scenarios/chaser_vs_runaway.usda")
    result = solve_bout(shot.fighters, shot.libraries, shot.frame_count, shot.fps, shot.seed)
    hips = []
    for motion in result.motions:
        _, gpos = fk(motion.lrot, motion.lpos, motion.skeleton.parents)
        hips.append(gpos[:, motion.joints.hips][:, [0, 2]])
    assert any(e.kind == "caught" for e in result.events)
    assert np.linalg.norm(hips[0] - hips[1], axis=-1).min() >= 0.3


def test_counter_windows_move_with_the_attackers_hit_time_across_libraries():
    from usdfight.analysis.counters import BLOCK_EFFECTIVENESS
    from usdfight.plan.features import build_action_table, counter_matrix

    fast, slow = pf.library("fast"), pf.library("slow", speed=0.5)
    # The fast performer also throws a jab to the body the slow one never threw.
    jab = next(i for i, a in enumerate(fast.actions) if a.label == "hook")
    fast.actions[jab] = dataclasses.replace(fast.actions[jab], label="jab", height="middle",
                                            direction="middle")
    libraries = {"fast": fast, "slow": slow}
    attacker = build_action_table(pf.fighter("/A", library="fast"), libraries)
    defender = build_action_table(pf.fighter("/B", library="slow"), libraries)
    matrix = counter_matrix(attacker, defender, libraries)
    label = {a.label: i for i, a in enumerate(defender.actions)}
    straight = next(i for i, a in enumerate(attacker.actions) if a.label == "straight")
    own_straight = next(i for i, a in enumerate(defender.actions) if a.label == "straight")
    row = next(c for c in slow.counters if c.name == "c_straight_block")
    shift = attacker.hit_time[straight] - defender.hit_time[own_straight]
    assert shift < 0
    np.testing.assert_allclose(matrix.window[straight, label["block"]],
                               np.array(row.window) + shift)
    # Matched by where it arrives: a block covers the body, a duck does not.
    lo, hi = defender.protect[label["block"]]
    np.testing.assert_allclose(matrix.window[jab, label["block"]],
                               (attacker.hit_time[jab] - hi, attacker.hit_time[jab] - lo))
    assert matrix.effectiveness[jab, label["block"]] == BLOCK_EFFECTIVENESS
    assert matrix.effectiveness[jab, label["duck"]] == 0.0
    same = counter_matrix(defender, defender, libraries)
    np.testing.assert_allclose(same.window[own_straight, label["block"]], row.window)


def test_a_library_without_a_table_is_matched_by_arrival_like_a_foreign_attack():
    from usdfight.analysis.counters import arrival_effectiveness
    from usdfight.plan.features import build_action_table, counter_matrix

    bare = pf.library("bare", with_counters=False)
    libraries = {"bare": bare, "boxer": pf.library("boxer")}
    table = build_action_table(pf.fighter("/B", library="bare"), libraries)
    matrix = counter_matrix(table, table, libraries)
    # The same rule as for an attack of another performer that this one never threw.
    attacks = [i for i, a in enumerate(table.actions) if a.kind == "attack"]
    defenses = [i for i, a in enumerate(table.actions) if a.kind == "defense"]
    assert attacks and defenses
    covered = 0
    for a in attacks:
        for d in defenses:
            expected = arrival_effectiveness(table.actions[d], table.actions[a])
            assert matrix.effectiveness[a, d] == expected
            if expected:
                covered += 1
                lo, hi = table.protect[d]
                np.testing.assert_allclose(matrix.window[a, d],
                                           (table.hit_time[a] - hi, table.hit_time[a] - lo))
    assert covered
