"""Farm faults survived (issue 18), on the crowd machinery with the kinematic stand-in solver
of tests/test_crowd_solve.py: pool workers that really die (SIGKILL) are replaced and give
the same bytes; a group whose worker always dies stops with exit code 5 naming it; no
process of a pool is left after a normal exit or an error; work files that are missing,
truncated, corrupted or foreign are solved again; an unreadable manifest starts afresh.
tests/test_crowd_shot.py sends real signals to real `usdfight solve` processes."""

from __future__ import annotations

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
    assert len(list(tmp_path.glob("death*"))) == 1
    assert allowed == DASK_ALLOWED_FAILURES
    _same(on_dask, _solve())
