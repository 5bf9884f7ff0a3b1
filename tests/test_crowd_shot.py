"""Crowd shots end to end through the command line with the real planner: `usdfight solve`
with one worker, two workers and a Dask cluster give the same bytes; a solve killed with
SIGKILL resumes to the same bytes; farm tasks assemble to the same bytes; progress lines."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys

import pytest
from conftest import REPO

from usdfight import cli
from usdfight.analysis.library import build_library
from usdfight.synth import generate_take
from usdfight.usd.library_io import write_library


def _layouts():
    spec = importlib.util.spec_from_file_location("make_layouts",
                                                  REPO / "stages" / "crowd" / "make_layouts.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("make_layouts", module)  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def crowd_shot(tmp_path_factory):
    """A 6-fighter brawl, 2 s at 24 fps, windows of 1 s, depth 1, on a sample library."""
    folder = tmp_path_factory.mktemp("crowd")
    clip, _ = generate_take("energetic", 30.0, seed=4)
    library, _ = build_library([clip], "energetic", "energetic")
    write_library(folder / "energetic.usdc", library, source_files=[])
    layouts = _layouts()
    placements = layouts.brawl_layout(6, ["Energetic"], seed=3)
    return layouts.author_crowd_shot(folder / "brawl.usda", placements,
                                     {"Energetic": folder / "energetic.usdc"},
                                     REPO / "stages" / "styles.usda", seconds=2.0, fps=24.0,
                                     regroup_interval=1.0, depth=1, seed=9)


@pytest.fixture(scope="module")
def long_crowd_shot(crowd_shot):
    """The same brawl lasting 30 s: a solve that is still running when a test signals it
    (the 2 s one can finish first on an idle machine). Only ever interrupted, never solved
    whole."""
    layouts = _layouts()
    placements = layouts.brawl_layout(6, ["Energetic"], seed=3)
    return layouts.author_crowd_shot(crowd_shot.parent / "brawl_long.usda", placements,
                                     {"Energetic": crowd_shot.parent / "energetic.usdc"},
                                     REPO / "stages" / "styles.usda", seconds=30.0, fps=24.0,
                                     regroup_interval=1.0, depth=1, seed=9)


@pytest.fixture(scope="module")
def reference(crowd_shot, tmp_path_factory):
    """The files of an uninterrupted one-worker solve of the crowd shot."""
    return _solve(crowd_shot, tmp_path_factory.mktemp("reference") / "brawl_solved.usda",
                  "--workers", "1")


def _beside(tmp_path, name: str):
    """An output path as deep below the temporary root as the reference's (the result
    layer holds the shot's path relative to it, so the bytes compare only at equal depth)."""
    return tmp_path.parent / f"{tmp_path.name}_{name}" / "brawl_solved.usda"


def _solve(shot, out, *extra) -> dict[str, bytes]:
    code = cli.main(["solve", str(shot), "-o", str(out), "--quiet", "--no-physics", *extra])
    assert code == 0
    return {p.name: p.read_bytes() for p in sorted(out.parent.iterdir()) if p.is_file()}


def test_one_worker_two_workers_and_dask_write_the_same_bytes(crowd_shot, reference, tmp_path):
    one = reference
    two = _solve(crowd_shot, _beside(tmp_path, "two"), "--workers", "2")
    assert len([name for name in one if name.startswith("fighter_")]) == 6
    assert one == two
    assert not _beside(tmp_path, "two").with_suffix(".work").exists()
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        on_dask = _solve(crowd_shot, _beside(tmp_path, "dask"),
                         "--scheduler", cluster.scheduler_address)
    assert on_dask == one


def test_json_progress_prints_one_line_per_window(crowd_shot, tmp_path, capsys):
    out = tmp_path / "out" / "brawl_solved.usda"
    assert cli.main(["solve", str(crowd_shot), "-o", str(out), "--quiet", "--no-physics",
                     "--workers", "1", "--json-progress"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [line["window"] for line in lines] == [0, 1]
    assert lines[-1]["frames_done"] == lines[-1]["frames_total"] == 49
    assert all({"groups", "elapsed_s", "remaining_s"} <= set(line) for line in lines)


_SCRIPT = "import sys; from usdfight.cli import main; sys.exit(main(sys.argv[1:]))"
_INTERRUPTIBLE = ("import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
                  + _SCRIPT)
"""The command line as a terminal starts it: a job started in the background by a
non-interactive shell (as CI may run the suite) inherits SIGINT ignored, and Python then never
turns SIGINT into KeyboardInterrupt; Ctrl-C at a terminal reaches the default handler."""


def test_a_solve_killed_with_sigkill_resumes_to_the_same_bytes(crowd_shot, reference, tmp_path):
    out = _beside(tmp_path, "killed")
    argv = [sys.executable, "-c", _SCRIPT, "solve", str(crowd_shot), "-o", str(out),
            "--quiet", "--no-physics", "--workers", "1", "--json-progress"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True, env=env)
    first = json.loads(process.stdout.readline())
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=60)
    assert first["window"] == 0
    assert not out.exists()  # no partial result
    assert (out.parent / "brawl_solved.work" / "w0000.npz").exists()
    resumed = _solve(crowd_shot, out, "--workers", "1", "--resume")
    assert resumed == reference


def test_farm_tasks_assemble_to_the_same_bytes_as_a_local_solve(crowd_shot, reference,
                                                                tmp_path):
    tasks_json = tmp_path / "plans" / "tasks.json"
    result = _beside(tmp_path, "farm")
    assert cli.main(["plan-tasks", str(crowd_shot), "-o", str(tasks_json), "--result",
                     str(result), "--shards", "2", "--no-physics", "--quiet"]) == 0
    document = json.loads(tasks_json.read_text())
    for task in document["tasks"]:
        assert task["command"][0] == "usdfight"
        assert cli.main([*task["command"][1:], "--quiet"]) == 0
    farm = {p.name: p.read_bytes() for p in sorted(result.parent.iterdir()) if p.is_file()}
    assert farm == reference
    assert (result.parent / "brawl_solved.work" / "w0001.s01.npz").exists()


def test_a_task_of_a_missing_plan_is_a_clear_error(crowd_shot, tmp_path, capsys):
    out = tmp_path / "none" / "brawl_solved.usda"
    assert cli.main(["solve", str(crowd_shot), "-o", str(out), "--task", "w0000s00"]) == 2
    assert "run usdfight plan-tasks first" in capsys.readouterr().err


def test_an_unreachable_scheduler_is_a_clear_error(crowd_shot, tmp_path, capsys):
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    out = tmp_path / "nowhere" / "brawl_solved.usda"
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert cli.main(["solve", str(crowd_shot), "-o", str(out), "--quiet",
                         "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "no Dask scheduler answers there" in capsys.readouterr().err
    assert not out.exists()


def _solve_process(shot, out, *extra) -> subprocess.Popen:
    """A real `usdfight solve` on two workers as its own process."""
    argv = [sys.executable, "-c", _INTERRUPTIBLE, "solve", str(shot), "-o", str(out),
            "--quiet", "--no-physics", "--workers", "2", *extra]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO)})


def _pool_workers(psutil, process: subprocess.Popen, count: int = 2) -> list:
    """The pool workers of a solve (children of its forkserver), once ``count`` are up."""
    import time

    parent = psutil.Process(process.pid)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            workers = [p for p in parent.children(recursive=True)
                       if p.parent() is not None and p.parent().pid != parent.pid]
        except psutil.NoSuchProcess:
            workers = []
        if len(workers) >= count:
            return workers
        time.sleep(0.02)
    raise AssertionError("the solve started no pool workers")


def _all_gone(psutil, processes, timeout: float = 5.0) -> bool:
    _, alive = psutil.wait_procs(processes, timeout=timeout)
    return not [p for p in alive if p.status() != psutil.STATUS_ZOMBIE]


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signalled_solve_leaves_no_process_behind(long_crowd_shot, tmp_path, signum, code):
    psutil = pytest.importorskip("psutil")
    process = _solve_process(long_crowd_shot, tmp_path / "out" / "brawl_solved.usda")
    workers = _pool_workers(psutil, process)
    tree = psutil.Process(process.pid).children(recursive=True)  # forkserver, tracker too
    process.send_signal(signum)  # to the solve alone, not its process group
    _, err = process.communicate(timeout=30)  # returns once no process holds the pipes
    assert process.returncode == code
    assert "--resume" in err and len(err.strip().splitlines()) == 1
    assert workers and _all_gone(psutil, tree)


def test_a_pool_worker_killed_with_sigkill_is_replaced_and_the_bytes_match(crowd_shot,
                                                                          reference, tmp_path):
    psutil = pytest.importorskip("psutil")
    out = _beside(tmp_path, "worker_killed")
    process = _solve_process(crowd_shot, out)
    victim = _pool_workers(psutil, process)[0]
    victim.send_signal(signal.SIGKILL)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 0, err
    assert "signal 9" in err  # the pool says which worker died and what it did about it
    solved = {p.name: p.read_bytes() for p in sorted(out.parent.iterdir()) if p.is_file()}
    assert solved == reference


def test_a_library_edited_between_plan_tasks_and_a_task_is_refused_naming_it(crowd_shot,
                                                                            tmp_path, capsys):
    import shutil

    from pxr import Sdf

    library = tmp_path / "energetic.usdc"
    shutil.copy(crowd_shot.parent / "energetic.usdc", library)
    layouts = _layouts()
    shot = layouts.author_crowd_shot(tmp_path / "brawl.usda",
                                     layouts.brawl_layout(6, ["Energetic"], seed=3),
                                     {"Energetic": library}, REPO / "stages" / "styles.usda",
                                     seconds=2.0, fps=24.0, regroup_interval=1.0, depth=1,
                                     seed=9)
    tasks_json = tmp_path / "tasks.json"
    assert cli.main(["plan-tasks", str(shot), "-o", str(tasks_json), "--shards", "1",
                     "--no-physics", "--quiet"]) == 0
    layer = Sdf.Layer.FindOrOpen(str(library))
    layer.customLayerData = {"edited": "after plan-tasks"}
    assert layer.Save()
    task = json.loads(tasks_json.read_text())["tasks"][0]
    assert cli.main([*task["command"][1:], "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "energetic.usdc changed" in err[0] and "plan-tasks" in err[0]
    assert not list((tmp_path / "brawl_solved.work").glob("*.npz"))
