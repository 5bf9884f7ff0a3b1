"""The crowd solve over windows: continuity, backends giving the same bytes, resume.

The planner is replaced here by :func:`walk_in_solver`, a small kinematic solver with the
signature of ``usdfight.plan.solve_bout`` (fighters walk toward their nearest in-group
opponent and strike at a fixed cadence), so these tests pin the crowd machinery alone and
stay fast; tests/test_crowd_shot.py runs the real planner.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from usdfight import records
from usdfight.crowd.pieces import load_pieces
from usdfight.crowd.solve import CrowdSettings, merge_summaries, solve_crowd
from usdfight.motion.rotations import quat_from_yaw, wrap_angle
from usdfight.motion.skeleton import Clip, Skeleton

HERE = Path(__file__).resolve().parent


TINY_OFFSETS = np.array([[0, 0.9, 0], [0.1, 0, 0], [-0.1, 0, 0], [0, 0.5, 0], [0.2, 0, 0],
                         [-0.2, 0, 0]])


def tiny_library(name: str = "/Libraries/tiny") -> records.MotionLibrary:
    """A 6-joint library (hips, hips sides, chest, shoulders) with one idle action: all the
    crowd layer needs to know of a library."""
    skeleton = Skeleton(("Hips", "LeftHip", "RightHip", "Chest", "LeftShoulder",
                         "RightShoulder"), np.array([-1, 0, 0, 0, 3, 3]), TINY_OFFSETS)
    frames = 30
    lrot = np.tile([0.0, 0.0, 0.0, 1.0], (frames, 6, 1))
    lrot[:, 3] = quat_from_yaw(0.2 * np.sin(np.linspace(0, 2 * np.pi, frames)))
    lpos = np.tile(skeleton.offsets, (frames, 1, 1))
    joints = records.JointMap(hips=0, head=3, left_foot=1, right_foot=2, left_toe=1,
                              right_toe=2, left_hand=4, right_hand=5, left_shoulder=4,
                              right_shoulder=5, left_hip=1, right_hip=2)
    idle = records.Action("a0000", 0, 0, frames - 1, "idle", "idle")
    return records.MotionLibrary(name, "nobody", skeleton, joints,
                                 [Clip(skeleton, lrot, lpos, 30.0, "tiny")], [idle])


def walk_in_solver(fighters, libraries, frame_count, fps, seed, budget_nodes=None,
                   initial_states=None, search_frames=None, outcome_seed=None, time_offset=0.0,
                   cache=None, obstacles=None):
    """Kinematic stand-in for solve_bout (it ignores ``obstacles``, the bodies of other
    groups): walk to 1 m of the nearest opponent, face it,
    launch a 'jab' every half second of its own clock, hit when within 1.2 m. Like the
    planner it continues ``initial_states`` (the jab clock, carried as ``frames_elapsed``, and
    the damage totals) and reports ``stats["end_states"]``."""
    initial_states = initial_states or {}
    rng = np.random.default_rng(seed)
    count = len(fighters)
    index = {f.path: i for i, f in enumerate(fighters)}
    position = np.array([f.position for f in fighters], dtype=float)
    heading = np.array([f.heading for f in fighters], dtype=float)
    wobble = rng.uniform(0.0, 0.1, size=count)
    lrot = np.tile([0.0, 0.0, 0.0, 1.0], (count, frame_count, 6, 1))
    lpos = np.tile(TINY_OFFSETS, (count, frame_count, 1, 1)).astype(float)
    launches = [[] for _ in range(count)]
    events = []
    clock = [int(initial_states[f.path].frames_elapsed) if f.path in initial_states else 0
             for f in fighters]
    for frame in range(frame_count):
        step = np.zeros_like(position)
        for i, fighter in enumerate(fighters):
            targets = [index[p] for p in fighter.opponents if p in index]
            if not targets:
                continue
            gaps = [np.hypot(*(position[j] - position[i])) for j in targets]
            j = targets[int(np.argmin(gaps))]
            offset = position[j] - position[i]
            distance = float(np.hypot(*offset))
            heading[i] += 0.2 * wrap_angle(np.arctan2(offset[0], offset[1]) - heading[i])
            if distance > 1.0:
                step[i] = offset / distance * min(1.5 / fps, distance - 1.0)
            if (frame + clock[i]) % int(fps / 2) == 0 and not (frame == 0 and clock[i]):
                launches[i].append(records.Launch(frame, "jab", fighter.library))
                if distance < 1.2:
                    events.append(records.Event(frame / fps, "hit", fighter.path,
                                                fighters[j].path, "jab", 2.0))
        position += step
        for i in range(count):
            lrot[i, frame, 0] = quat_from_yaw(heading[i])
            lrot[i, frame, 3] = quat_from_yaw(wobble[i] * np.sin(frame / 5.0))
            lpos[i, frame, 0] = (position[i, 0], 0.9, position[i, 1])
    motions = []
    for i, fighter in enumerate(fighters):
        library = libraries[fighter.library]
        motions.append(records.FighterMotion(
            fighter.path, library.skeleton, library.joints, lrot[i], lpos[i], fighter.team,
            launches[i], walk_in_summary(len(launches[i]), sum(
                e.damage for e in events if e.actor == fighter.path))))
    events.sort(key=lambda e: (e.time, e.actor))
    end_states = {}
    for i, fighter in enumerate(fighters):
        before = initial_states.get(fighter.path)
        end_states[fighter.path] = records.EndState(
            action="jab", library=fighter.library, elapsed=(clock[i] + frame_count - 1) / fps,
            frames_elapsed=float(clock[i] + frame_count - 1), remaining=0.0,
            position=(float(position[i, 0]), float(position[i, 1])), heading=float(heading[i]),
            damage_given=(before.damage_given if before else 0.0) + sum(
                e.damage for e in events if e.actor == fighter.path))
    return records.BoutResult(motions, events, fps, {"decisions": frame_count,
                                                     "end_states": end_states})


def walk_in_summary(jabs: int, damage: float) -> records.FighterSummary:
    """The summary of a walk-in window: ``jabs`` attacks thrown, ``damage`` given."""
    return records.FighterSummary(
        actions_by_kind={"attack": jabs}, short_range_attacks=jabs, long_range_attacks=0,
        attacks_thrown=jabs, attacks_landed=0, attacks_blocked=0, attacks_dodged=0,
        attacks_missed=0, blocks_made=0, dodges_made=0, defenses_made=0, knockdowns=0,
        damage_given=damage, damage_taken=0.0, median_distance_m=1.0, checkpoints_passed=0,
        caught_at=None)


def brawl(count: int = 8, spacing: float = 3.0) -> list[records.Fighter]:
    """Two teams on a jittered grid (seeded), facing the other team."""
    rng = np.random.default_rng(11)
    fighters = []
    for i in range(count):
        team = "red" if i % 2 == 0 else "blue"
        x = (i // 2) * spacing + rng.uniform(-0.3, 0.3)
        z = (-1.5 if team == "red" else 1.5) + rng.uniform(-0.3, 0.3)
        fighters.append(records.Fighter(f"/Shot/{team}{i:02d}", "/Libraries/tiny",
                                        records.Style("s"), team, (x, z),
                                        0.0 if team == "red" else np.pi))
    return fighters


SETTINGS = CrowdSettings(frame_count=121, fps=30.0, seed=5, grouping_radius=4.0,
                         regroup_interval=1.0)


def _solve(tmp_path=None, **options) -> records.BoutResult:
    return solve_crowd(brawl(), {"/Libraries/tiny": tiny_library()}, SETTINGS,
                       solver=walk_in_solver, **options)


def _same(a: records.BoutResult, b: records.BoutResult) -> None:
    assert [m.fighter for m in a.motions] == [m.fighter for m in b.motions]
    for x, y in zip(a.motions, b.motions):
        assert x.lrot.tobytes() == y.lrot.tobytes() and x.lpos.tobytes() == y.lpos.tobytes()
        assert x.launches == y.launches and x.summary == y.summary
    assert a.events == b.events and a.stats == b.stats


def test_summaries_add_up_over_windows_and_idle_windows_add_nothing():
    first = walk_in_summary(2, 1.5)
    second = dataclasses.replace(walk_in_summary(3, 2.0), actions_by_kind={"attack": 3,
                                                                           "defense": 1},
                                 median_distance_m=2.0, caught_at=2.5)
    merged = merge_summaries([None, first, None, second])
    assert merged.attacks_thrown == 5 and merged.damage_given == 3.5
    assert merged.actions_by_kind == {"attack": 5, "defense": 1}
    assert merged.caught_at == 2.5
    assert merged.median_distance_m == first.median_distance_m  # the caller recomputes it
    assert merge_summaries([None, None]) is None


def test_a_crowd_solve_covers_the_shot_and_joins_windows_without_jumps():
    result = _solve()
    assert [m.fighter for m in result.motions] == [f.path for f in brawl()]
    for motion in result.motions:
        assert motion.lrot.shape == (121, 6, 4)
        steps = np.linalg.norm(np.diff(motion.lpos[:, 0], axis=0), axis=-1)
        assert steps.max() < 3.0 / 30.0  # walking pace, no jump at any window boundary
    assert result.stats["crowd"]["windows"] == 4
    assert all(e.time <= 120 / 30.0 for e in result.events)


def test_every_fighter_ends_near_an_opponent():
    result = _solve()
    floor = {m.fighter: m.lpos[-1, 0, [0, 2]] for m in result.motions}
    teams = {f.path: f.team for f in brawl()}
    for path, where in floor.items():
        nearest = min(np.hypot(*(where - floor[o])) for o in floor if teams[o] != teams[path])
        assert nearest < 1.6


def test_process_pool_gives_the_same_result_as_one_worker():
    _same(_solve(workers=1), _solve(workers=2))


def test_dask_cluster_gives_the_same_result_as_one_worker():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        on_dask = _solve(scheduler=cluster.scheduler_address)
    _same(_solve(workers=1), on_dask)


def test_an_interrupted_solve_resumes_to_the_same_result(tmp_path):
    work = tmp_path / "work"
    seen = []

    def stop_after_two(progress):
        seen.append(progress.window)
        if progress.window == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _solve(work_dir=work, progress=stop_after_two)
    assert sorted(p.name for p in work.glob("w*.npz")) == ["w0000.npz", "w0001.npz"]
    resumed_windows = []
    resumed = _solve(work_dir=work, resume=True,
                     progress=lambda p: resumed_windows.append((p.window, p.resumed)))
    assert resumed_windows == [(0, True), (1, True), (2, False), (3, False)]
    _same(resumed, _solve())
    assert not work.exists()


def test_a_work_file_reads_back_the_same_floats(tmp_path):
    work = tmp_path / "work"
    _solve(work_dir=work, keep_work=True)
    pieces, _ = load_pieces(work / "w0001.npz")
    assert sorted(m for p in pieces for m in p.members) == sorted(f.path for f in brawl())
    assert all(p.lrot[m].dtype == np.float64 for p in pieces for m in p.members)


_KILLED_SOLVE = """
import sys, time
sys.path.insert(0, {tests!r})
import test_crowd_solve as t
def slow(progress):
    print(progress.as_json(), flush=True)
    time.sleep(0.4)
t._solve(work_dir={work!r}, progress=slow, resume=True)
"""


def test_a_solve_killed_with_sigkill_resumes_to_the_same_result(tmp_path):
    work = tmp_path / "work"
    script = _KILLED_SOLVE.format(tests=str(HERE), work=str(work))
    process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                               text=True, env={**os.environ, "PYTHONHASHSEED": "random"})
    first = process.stdout.readline()  # one window done
    assert '"window": 0' in first
    time.sleep(0.1)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    finished = sorted(work.glob("w*.npz"))
    assert finished  # window 0 at least; any half-written file is a hidden temporary
    for path in finished:
        load_pieces(path)
    _same(_solve(work_dir=work, resume=True), _solve())


def test_progress_reports_each_window_once_with_frames_done():
    lines = []
    _solve(progress=lambda p: lines.append(p))
    assert [p.frames_done for p in lines] == [31, 61, 91, 121]
    assert all(p.frames_total == 121 and p.groups >= 1 for p in lines)
    assert lines[-1].remaining_s == 0.0


def test_an_outnumbered_fighter_walks_in_as_reinforcement_instead_of_idling():
    library = {"/Libraries/tiny": tiny_library()}
    style = records.Style("s")
    fighters = [
        records.Fighter("/Shot/red0", "/Libraries/tiny", style, "red", (0.0, 0.0), 0.0),
        records.Fighter("/Shot/blue0", "/Libraries/tiny", style, "blue", (0.0, 1.0), np.pi),
        records.Fighter("/Shot/blue1", "/Libraries/tiny", style, "blue", (0.0, 9.0), np.pi),
    ]
    settings = CrowdSettings(frame_count=181, fps=30.0, seed=1, grouping_radius=4.0,
                             regroup_interval=1.0)
    result = solve_crowd(fighters, library, settings, solver=walk_in_solver)
    crowd = result.stats["crowd"]
    assert crowd["longest_idle_with_free_opponent_s"] == 0.0
    # blue1 walks in as reinforcement from the start: everybody is in one group throughout.
    assert crowd["groups_per_window"] == [1] * crowd["windows"]
    floor = {m.fighter: m.lpos[-1, 0, [0, 2]] for m in result.motions}
    assert np.hypot(*(floor["/Shot/blue1"] - floor["/Shot/red0"])) < 1.6


def test_fighters_nobody_can_take_idle_on_the_spot_and_join_when_a_place_frees():
    style = records.Style("s")
    fighters = [records.Fighter("/Shot/blue0", "/Libraries/tiny", style, "blue", (0.0, 0.0), 0.0)]
    fighters += [records.Fighter(f"/Shot/red{i}", "/Libraries/tiny", style, "red",
                                 (float(i - 2), 1.5 + 0.1 * i), np.pi) for i in range(5)]
    settings = CrowdSettings(frame_count=61, fps=30.0, seed=1, regroup_interval=1.0)
    result = solve_crowd(fighters, {"/Libraries/tiny": tiny_library()}, settings,
                         solver=walk_in_solver)
    # One group of four (blue0 and three reds); the two farthest reds idle in place.
    assert result.stats["crowd"]["groups_per_window"] == [1, 1]
    idle = [m for m in result.motions if m.fighter in ("/Shot/red0", "/Shot/red4")]
    for motion in idle:
        drift = np.linalg.norm(motion.lpos[:, 0, [0, 2]] - motion.lpos[0, 0, [0, 2]], axis=-1)
        assert drift.max() < 1e-9 and motion.launches == []
    assert result.stats["crowd"]["longest_idle_with_free_opponent_s"] == 0.0


def test_a_work_folder_of_another_input_is_not_resumed(tmp_path):
    work = tmp_path / "work"
    _solve(work_dir=work, keep_work=True)
    other = CrowdSettings(frame_count=121, fps=30.0, seed=6, regroup_interval=1.0)
    windows = []
    solve_crowd(brawl(), {"/Libraries/tiny": tiny_library()}, other, solver=walk_in_solver,
                work_dir=work, resume=True, progress=lambda p: windows.append(p.resumed))
    assert windows == [False] * 4
