"""Farm faults survived (issue 18), on the crowd machinery with the kinematic stand-in solver
of tests/test_crowd_solve.py: pool workers that really die (SIGKILL) are replaced and give
the same bytes; a group whose worker always dies stops with exit code 5 naming it; no
process of a pool is left after a normal exit or an error; work files that are missing,
truncated, corrupted or foreign are solved again; an unreadable manifest starts afresh.
tests/test_crowd_shot.py sends real signals to real `usdfight solve` processes."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from test_crowd_solve import SETTINGS, _same, _solve, brawl, tiny_library, walk_in_solver

from usdfight.crowd.parallel import DASK_ALLOWED_FAILURES
from usdfight.crowd.pool import TASK_TRIES
from usdfight.crowd.solve import solve_crowd
from usdfight.errors import WorkersKeptDying

psutil = pytest.importorskip("psutil")


@dataclass(frozen=True)
class DyingSolver:
    """The stand-in solver, except that the worker solving ``victim`` in window ``window``
    kills itself with SIGKILL, ``deaths`` times in all (counted in files under ``marks``, as
    every try runs in a fresh process)."""

    marks: str
    victim: str = "/Shot/red00"
    window_start: int = 30
    deaths: int = 1

    def __call__(self, fighters, libraries, frame_count, fps, seed, **options):
        if any(f.path == self.victim for f in fighters) and \
                round(options.get("time_offset", 0.0) * fps) == self.window_start:
            died = sorted(Path(self.marks).glob("death*"))
            if len(died) < self.deaths:
                (Path(self.marks) / f"death{len(died)}").touch()
                os.kill(os.getpid(), signal.SIGKILL)
        return walk_in_solver(fighters, libraries, frame_count, fps, seed, **options)


def _descendants() -> list:
    """Live child processes of this test process, multiprocessing's resource tracker aside
    (an idle helper that multiprocessing keeps for the life of the process)."""
    out = []
    for child in psutil.Process().children(recursive=True):
        try:
            if child.status() == psutil.STATUS_ZOMBIE:
                continue
            if "resource_tracker" in " ".join(child.cmdline()):
                continue
        except psutil.NoSuchProcess:
            continue
        out.append(child)
    return out


def _none_left(timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while _descendants() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _descendants() == []


def test_a_worker_killed_mid_group_is_replaced_and_gives_the_same_result(tmp_path, caplog):
    solver = DyingSolver(str(tmp_path))
    with caplog.at_level(logging.WARNING, logger="usdfight.crowd.pool"):
        killed = solve_crowd(brawl(), {"/Libraries/tiny": tiny_library()}, SETTINGS,
                             solver=solver, workers=2)
    assert len(list(tmp_path.glob("death*"))) == 1  # a worker really died
    _same(killed, _solve())
    assert any("window 1" in r.message and "/Shot/red00" in r.message and "signal 9" in
               r.message for r in caplog.records)
    _none_left()


def test_a_group_whose_worker_always_dies_stops_naming_window_group_and_cause(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    work = tmp_path / "work"
    solver = DyingSolver(str(marks), deaths=99)
    with pytest.raises(WorkersKeptDying) as caught:
        solve_crowd(brawl(), {"/Libraries/tiny": tiny_library()}, SETTINGS, solver=solver,
                    workers=2, work_dir=work)
    message = str(caught.value)
    assert caught.value.exit_code == 5
    assert "window 1" in message and "/Shot/red00" in message
    assert "signal 9" in message and "out-of-memory" in message and "--resume" in message
    assert "\n" not in message
    assert len(list(marks.glob("death*"))) == TASK_TRIES
    assert [p.name for p in sorted(work.glob("w*.npz"))] == ["w0000.npz"]  # kept
    _none_left()
    # the finished window is kept and a resume goes on from it to the undisturbed result
    windows = []
    resumed = _solve(work_dir=work, resume=True, progress=lambda p: windows.append(p.resumed))
    assert windows == [True, False, False, False]
    _same(resumed, _solve())


def _failing_solver(fighters, libraries, frame_count, fps, seed, **options):
    raise ValueError("a bug in the solver")


def test_no_pool_process_is_left_after_a_normal_exit_or_an_error():
    _solve(workers=2)
    _none_left()
    with pytest.raises(ValueError, match="a bug in the solver"):
        solve_crowd(brawl(), {"/Libraries/tiny": tiny_library()}, SETTINGS,
                    solver=_failing_solver, workers=2)
    _none_left()


def _stop_after_window_1(progress):
    if progress.window == 1:
        raise KeyboardInterrupt


def test_an_interrupted_pool_solve_leaves_no_process(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        _solve(workers=2, work_dir=tmp_path / "work", progress=_stop_after_window_1)
    _none_left()


def test_a_lost_dask_worker_is_retried_by_the_scheduler_and_gives_the_same_result(tmp_path):
    distributed = pytest.importorskip("distributed")
    solver = DyingSolver(str(tmp_path))
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        on_dask = solve_crowd(brawl(), {"/Libraries/tiny": tiny_library()}, SETTINGS,
                              solver=solver, scheduler=cluster.scheduler_address)
        with distributed.Client(cluster) as client:
            allowed = client.run_on_scheduler(
                lambda dask_scheduler: dask_scheduler.allowed_failures)
    deaths = sorted(p.name for p in tmp_path.glob("death*"))
    assert deaths == ["death0"], deaths
    assert allowed == DASK_ALLOWED_FAILURES, allowed
    _same(on_dask, _solve())


# --- work files verified ----------------------------------------------------------------

def _half_done(work: Path) -> None:
    """A solve interrupted after windows 0 and 1 (their files and manifest kept)."""
    with pytest.raises(KeyboardInterrupt):
        _solve(work_dir=work, progress=_stop_after_window_1)


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:300])


def _corrupt(path: Path) -> None:
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 16] = bytes(16)  # same size, zeroes in the middle of an array
    path.write_bytes(bytes(data))


def _foreign(path: Path) -> None:
    """Window 1's file of another solve (seed 6) copied over this one's."""
    other = path.parent.parent / "other"
    settings = dataclasses.replace(SETTINGS, seed=6)
    solve_crowd(brawl(), {"/Libraries/tiny": tiny_library()}, settings, solver=walk_in_solver,
                work_dir=other, keep_work=True)
    path.write_bytes((other / path.name).read_bytes())
    manifest = json.loads((path.parent / "manifest.json").read_text())
    del manifest["files"][path.name]  # as if killed between the file and the manifest
    (path.parent / "manifest.json").write_text(json.dumps(manifest))


@pytest.mark.parametrize("damage, says", [
    (Path.unlink, "is missing"),
    (_truncate, "is truncated"),
    (_corrupt, "is corrupted"),
    (_foreign, "is from another solve"),
])
def test_a_damaged_work_file_is_named_and_its_window_solved_again(tmp_path, caplog, damage,
                                                                  says):
    work = tmp_path / "work"
    _half_done(work)
    damage(work / "w0001.npz")
    windows = []
    with caplog.at_level(logging.WARNING, logger="usdfight.crowd.solve"):
        resumed = _solve(work_dir=work, resume=True,
                         progress=lambda p: windows.append((p.window, p.resumed)))
    assert windows == [(0, True), (1, False), (2, False), (3, False)]
    warnings = [r.message for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1
    assert "w0001.npz" in warnings[0] and says in warnings[0]
    assert "solving window 1 again" in warnings[0]
    _same(resumed, _solve())


@pytest.mark.parametrize("manifest", [b"{ half a manif", b"\xff\xfe\x00", b"[1, 2]"])
def test_an_unreadable_manifest_is_a_warning_and_a_fresh_start(tmp_path, caplog, manifest):
    work = tmp_path / "work"
    _half_done(work)
    (work / "manifest.json").write_bytes(manifest)
    windows = []
    with caplog.at_level(logging.WARNING, logger="usdfight.crowd.solve"):
        resumed = _solve(work_dir=work, resume=True, progress=lambda p: windows.append(p.resumed))
    assert windows == [False] * 4
    assert any("manifest.json cannot be read" in r.message and "starting over" in r.message
               for r in caplog.records)
    _same(resumed, _solve())


def test_a_damaged_shard_file_is_named_and_its_window_solved_again(tmp_path, caplog):
    from test_crowd_farm import LIBRARIES, _plan

    from usdfight.crowd.tasks import run_task

    document = _plan(tmp_path, shards=2)
    for task in document["tasks"][:2]:  # window 0
        run_task(task["id"], brawl(), LIBRARIES, SETTINGS, document["work_dir"],
                 solver=walk_in_solver)
    _truncate(Path(document["work_dir"]) / "w0000.s01.npz")
    windows = []
    with caplog.at_level(logging.WARNING, logger="usdfight.crowd.solve"):
        finished = solve_crowd(brawl(), LIBRARIES, SETTINGS, solver=walk_in_solver,
                               work_dir=document["work_dir"], resume=True,
                               progress=lambda p: windows.append(p.resumed))
    assert windows == [False] * 4
    assert any("w0000.s01.npz is truncated" in r.message for r in caplog.records)
    _same(finished, _solve())


# --- inputs changed during a farm run ---------------------------------------------------

def test_a_task_refuses_a_library_or_style_changed_since_plan_tasks_naming_it(tmp_path):
    from test_crowd_farm import LIBRARIES, _plan

    from usdfight import records
    from usdfight.crowd.tasks import run_task
    from usdfight.errors import InputsChanged

    document = _plan(tmp_path, shards=1)
    library = LIBRARIES["/Libraries/tiny"]
    edited = {"/Libraries/tiny": dataclasses.replace(
        library, actions=[dataclasses.replace(library.actions[0], label="guard")])}
    with pytest.raises(InputsChanged, match=r"library /Libraries/tiny changed .*plan-tasks"):
        run_task("w0000s00", brawl(), edited, SETTINGS, document["work_dir"],
                 solver=walk_in_solver)
    restyled = [dataclasses.replace(f, style=records.Style("s", w_r=3.0)) for f in brawl()]
    with pytest.raises(InputsChanged, match=r"style s changed"):
        run_task("w0000s00", restyled, LIBRARIES, SETTINGS, document["work_dir"],
                 solver=walk_in_solver)
    assert not list(Path(document["work_dir"]).glob("*.npz"))
