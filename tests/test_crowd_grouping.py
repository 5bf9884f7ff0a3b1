"""Fight groups by proximity and team, regrouping, and window joins (usdfight.crowd)."""

from __future__ import annotations

import numpy as np

from usdfight.crowd.grouping import FightGroup, Grouping, form_groups
from usdfight.crowd.windows import join_to_previous, plan_windows
from usdfight.motion.rotations import quat_from_yaw, quat_normalize


def _groups(grouping: Grouping) -> list[tuple[str, ...]]:
    return [group.members for group in grouping.groups]


def test_nearest_opponents_pair_up_and_teammates_never_fight():
    paths = ["/r1", "/r2", "/b1", "/b2"]
    teams = ["red", "red", "blue", "blue"]
    positions = [(0.0, 0.0), (10.0, 0.0), (1.0, 0.0), (11.0, 0.0)]
    grouping = form_groups(paths, teams, positions, radius=4.0)
    assert _groups(grouping) == [("/b1", "/r1"), ("/b2", "/r2")]
    assert all(group.engaged for group in grouping.groups)
    assert grouping.idle == ()


def test_groups_do_not_depend_on_input_order():
    rng = np.random.default_rng(3)
    paths = [f"/f{i:02d}" for i in range(10)]
    teams = ["red" if i % 2 else "blue" for i in range(10)]
    positions = rng.uniform(-6, 6, size=(10, 2))
    reference = form_groups(paths, teams, positions, radius=4.0)
    order = rng.permutation(10)
    shuffled = form_groups([paths[i] for i in order], [teams[i] for i in order],
                           positions[order], radius=4.0)
    assert shuffled == reference


def test_equal_distances_are_broken_by_prim_path():
    # /b is exactly as far from /a as from /c; the lower path wins.
    grouping = form_groups(["/c", "/b", "/a"], ["red", "blue", "red"],
                           [(2.0, 0.0), (0.0, 0.0), (-2.0, 0.0)], radius=4.0, max_size=2)
    assert _groups(grouping) == [("/a", "/b")]
    # /c has no free opponent and every group is full: it idles.
    assert grouping.idle == ("/c",)


def test_a_newcomer_in_reach_joins_a_group_of_two_teams_at_most():
    paths = ["/r1", "/b1", "/r2", "/g1"]
    teams = ["red", "blue", "red", "green"]
    positions = [(0.0, 0.0), (1.0, 0.0), (0.5, 1.0), (30.0, 0.0)]
    previous = Grouping((FightGroup(("/b1", "/r1"), True),), ("/g1", "/r2"))
    grouping = form_groups(paths, teams, positions, radius=4.0, previous=previous)
    # r2 joins its team's fight; g1 (a third team) may not join it and has no one else.
    assert _groups(grouping) == [("/b1", "/r1", "/r2")]
    assert grouping.idle == ("/g1",)


def test_members_who_drift_apart_leave_their_group_for_a_nearer_fight():
    paths = ["/r1", "/b1", "/b2", "/r2"]
    teams = ["red", "blue", "blue", "red"]
    previous = Grouping((FightGroup(("/b1", "/b2", "/r1"), True),), ("/r2",))
    positions = [(0.0, 0.0), (1.0, 0.0), (30.0, 0.0), (31.0, 0.0)]
    grouping = form_groups(paths, teams, positions, radius=4.0, previous=previous)
    assert _groups(grouping) == [("/b1", "/r1"), ("/b2", "/r2")]


def test_a_drifting_member_with_no_free_opponent_walks_back_in():
    paths = ["/r1", "/b1", "/b2"]
    teams = ["red", "blue", "blue"]
    previous = Grouping((FightGroup(("/b1", "/b2", "/r1"), True),), ())
    positions = [(0.0, 0.0), (1.0, 0.0), (30.0, 0.0)]
    grouping = form_groups(paths, teams, positions, radius=4.0, previous=previous)
    assert _groups(grouping) == [("/b1", "/b2", "/r1")]
    assert not grouping.groups[0].engaged


def test_previous_partners_stay_together_against_a_slightly_nearer_stranger():
    paths = ["/r1", "/b1", "/b2"]
    teams = ["red", "blue", "blue"]
    positions = [(0.0, 0.0), (2.0, 0.0), (-1.8, 0.0)]
    previous = Grouping((FightGroup(("/b1", "/r1"), True),), ("/b2",))
    kept = form_groups(paths, teams, positions, radius=4.0, previous=previous, max_size=2)
    fresh = form_groups(paths, teams, positions, radius=4.0, max_size=2)
    assert _groups(kept) == [("/b1", "/r1")]
    assert _groups(fresh) == [("/b2", "/r1")]


def test_a_fighter_with_no_one_in_reach_walks_toward_the_nearest_free_opponent():
    paths = ["/r1", "/b1", "/b2"]
    teams = ["red", "blue", "blue"]
    positions = [(0.0, 0.0), (20.0, 0.0), (-12.0, 0.0)]
    grouping = form_groups(paths, teams, positions, radius=4.0, max_size=2)
    assert _groups(grouping) == [("/b2", "/r1")]
    assert not grouping.groups[0].engaged
    assert grouping.idle == ("/b1",)


def test_outnumbered_fighters_reinforce_the_nearest_group_with_room():
    paths = ["/r1", "/b1", "/b2", "/b3"]
    teams = ["red", "blue", "blue", "blue"]
    positions = [(0.0, 0.0), (1.0, 0.0), (9.0, 0.0), (-15.0, 0.0)]
    grouping = form_groups(paths, teams, positions, radius=4.0)
    assert _groups(grouping) == [("/b1", "/b2", "/b3", "/r1")]


def test_explicit_opponents_are_respected():
    paths = ["/r1", "/b1", "/b2"]
    teams = ["red", "blue", "blue"]
    positions = [(0.0, 0.0), (1.0, 0.0), (3.0, 0.0)]
    grouping = form_groups(paths, teams, positions, radius=4.0, max_size=2,
                           opponents=[("/b2",), (), ()])
    assert _groups(grouping) == [("/b2", "/r1")]


def test_windows_share_their_boundary_frame_and_merge_a_short_tail():
    windows = plan_windows(frame_count=130, fps=30.0, interval_s=2.0)
    assert [(w.start, w.stop) for w in windows] == [(0, 60), (60, 129)]
    windows = plan_windows(frame_count=181, fps=30.0, interval_s=2.0)
    assert [(w.start, w.stop) for w in windows] == [(0, 60), (60, 120), (120, 180)]


def test_a_window_starts_exactly_on_the_last_pose_and_blends_into_its_own_motion():
    frames, joints = 20, 3
    rng = np.random.default_rng(0)
    lrot = quat_normalize(np.tile(quat_from_yaw(0.3), (frames, joints, 1))
                          + 0.05 * rng.normal(size=(frames, joints, 4)))
    lpos = rng.normal(size=(frames, joints, 3))
    previous_rot = quat_from_yaw(np.array([0.0, 0.5, -0.2]))
    previous_pos = np.zeros((joints, 3))
    out_rot, out_pos = join_to_previous(lrot, lpos, previous_rot, previous_pos, blend_frames=8)
    assert np.allclose(out_rot[0], previous_rot)
    assert np.allclose(out_pos[0], previous_pos)
    dots = np.abs(np.sum(out_rot[8:] * lrot[8:], axis=-1))
    assert np.allclose(dots, 1.0) and np.allclose(out_pos[8:], lpos[8:])


def test_opponents_switch_when_another_opponent_gets_clearly_closer():
    paths = ["/r1", "/b1", "/r2", "/b2"]
    teams = ["red", "blue", "red", "blue"]
    previous = Grouping((FightGroup(("/b1", "/r1"), True), FightGroup(("/b2", "/r2"), True)), ())
    # r1 has moved next to b2 and r2 next to b1; the old partners are 3 m apart.
    positions = [(0.0, 0.0), (3.0, 0.0), (3.0, 0.6), (0.0, 0.6)]
    grouping = form_groups(paths, teams, positions, radius=4.0, previous=previous)
    assert _groups(grouping) == [("/b1", "/r2"), ("/b2", "/r1")]


def test_overlapping_group_members_are_pushed_just_apart():
    from usdfight.crowd.solve import separate_overlaps
    from usdfight.rules import MIN_START_SEPARATION_M

    positions = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 5.0], [5.0, 5.0]])
    out = separate_overlaps(positions)
    gaps = np.linalg.norm(out[:, None] - out[None], axis=-1)[np.triu_indices(4, 1)]
    assert gaps.min() >= MIN_START_SEPARATION_M
    assert np.allclose(out.mean(axis=0), positions.mean(axis=0))
    apart = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert separate_overlaps(apart).tobytes() == apart.tobytes()


def test_fighters_of_different_groups_start_a_window_apart_and_one_group_is_left_alone():
    from usdfight.crowd.solve import APART_ACROSS_GROUPS_M, separate_across_groups

    positions = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.0], [5.0, 5.0], [5.4, 5.0]])
    groups = np.array([0, 1, 1, 2, 2])
    out = separate_across_groups(positions, groups)
    for a in range(len(out)):
        for b in range(a + 1, len(out)):
            gap = float(np.hypot(*(out[a] - out[b])))
            if groups[a] != groups[b]:
                assert gap >= APART_ACROSS_GROUPS_M - 1e-9
    assert out[3:].tobytes() == positions[3:].tobytes()  # one group: the planner's business
    assert separate_across_groups(positions, groups).tobytes() == out.tobytes()


def test_each_group_plans_around_the_fighters_of_the_groups_near_it():
    from usdfight.crowd.solve import (
        OBSTACLE_RADIUS,
        CrowdSettings,
        group_window,
        initial_state,
        window_tasks,
    )
    from usdfight.records import Fighter, Style

    style = Style("general")
    spots = {"/C/A0": (0.0, 0.0), "/C/B0": (1.0, 0.0), "/C/A1": (0.0, 2.0), "/C/B1": (1.0, 2.0),
             "/C/A2": (20.0, 0.0), "/C/B2": (21.0, 0.0)}
    fighters = [Fighter(path, "lib", style, path[3], spot, 0.0)
                for path, spot in sorted(spots.items())]
    settings = CrowdSettings(frame_count=61, fps=30.0, grouping_radius=1.5)
    state = initial_state(fighters)
    grouping = group_window(fighters, state, settings)
    tasks = window_tasks(fighters, state, grouping, settings.windows()[0], settings, True)
    assert len([t for t in tasks if not t.idle]) == 3
    for task in tasks:
        mine = {f.path for f in task.fighters}
        starts = {f.path: np.array(f.position) for t in tasks for f in t.fighters}
        expected = sorted((float(p[0]), float(p[1])) for path, p in starts.items()
                          if path not in mine and min(np.hypot(*(p - starts[m]))
                                                      for m in mine) <= OBSTACLE_RADIUS)
        assert list(task.obstacles) == expected
    far = next(t for t in tasks if "/C/A2" in t.members)
    near = next(t for t in tasks if "/C/A0" in t.members)
    assert far.obstacles == () and len(near.obstacles) == 2
