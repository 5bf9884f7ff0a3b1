"""Racing solves (issue 18, item 4): the output folder's lock lets one solve write a folder at
a time; a second refuses at once naming the first's host and process, or waits with --wait;
a stale lock of a dead process is removed; farm tasks write only their own files."""

from __future__ import annotations

import json
import logging
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO

from usdfight import cli
from usdfight.errors import FolderLocked
from usdfight.folderlock import LOCK_NAME, folder_lock, read_owner

SHOT = REPO / "stages" / "demo" / "shot.usda"
_HOLDER = """
import sys, time
from pathlib import Path
from usdfight.folderlock import folder_lock
folder, ready, release = map(Path, sys.argv[1:4])
with folder_lock(folder):
    ready.touch()
    while not release.exists():
        time.sleep(0.02)
"""


def _hold(tmp_path: Path, folder: Path) -> tuple[subprocess.Popen, Path]:
    """Another process holding ``folder``'s lock until the returned file is created."""
    ready, release = tmp_path / "ready", tmp_path / "release"
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(folder), str(ready),
                               str(release)], env={**os.environ, "PYTHONPATH": str(REPO)})
    deadline = time.monotonic() + 30
    while not ready.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert ready.exists()
    return holder, release


def _solve_argv(out: Path, *extra: str) -> list[str]:
    return ["solve", str(SHOT), "-o", str(out), "--frames", "1:24", "--no-physics", "--quiet",
            *extra]


def test_a_second_solve_on_a_held_folder_refuses_at_once_naming_host_and_process(tmp_path,
                                                                                 capsys):
    out = tmp_path / "out" / "shot_solved.usda"
    holder, release = _hold(tmp_path, out.parent)
    try:
        assert cli.main(_solve_argv(out)) == 2  # at once: the holder never lets go meanwhile
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1
        assert f"host {socket.gethostname()}, pid {holder.pid}" in err[0]
        assert "--wait" in err[0] and LOCK_NAME in err[0]
        assert sorted(p.name for p in out.parent.iterdir()) == [LOCK_NAME]  # nothing written
    finally:
        release.touch()
        holder.wait(timeout=30)
    assert not (out.parent / LOCK_NAME).exists()  # cleaned up by its holder


def test_a_solve_with_wait_waits_for_the_holder_then_writes(tmp_path):
    out = tmp_path / "out" / "shot_solved.usda"
    holder, release = _hold(tmp_path, out.parent)
    waiting = subprocess.Popen([sys.executable, "-m", "usdfight.cli", *_solve_argv(out),
                                "--wait"], env={**os.environ, "PYTHONPATH": str(REPO)},
                               stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(1.5)
        assert waiting.poll() is None and not out.exists()  # still waiting, nothing written
    finally:
        release.touch()
        holder.wait(timeout=30)
    _, err = waiting.communicate(timeout=120)
    assert waiting.returncode == 0, err
    assert out.exists() and not (out.parent / LOCK_NAME).exists()


def test_a_stale_lock_of_a_dead_process_is_removed_with_a_warning(tmp_path, caplog):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / LOCK_NAME).write_text(json.dumps({
        "host": socket.gethostname(), "pid": dead.pid, "started": "1", "command": "usdfight",
        "token": "old"}))
    with caplog.at_level(logging.WARNING, logger="usdfight.folderlock"), \
            folder_lock(tmp_path) as me:
        assert read_owner(tmp_path).token == me.token
    assert any("stale lock" in r.message and str(dead.pid) in r.message for r in caplog.records)
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_lock_of_another_host_is_never_taken_as_stale(tmp_path):
    (tmp_path / LOCK_NAME).write_text(json.dumps({
        "host": "farmnode-elsewhere", "pid": 1, "started": "", "command": "usdfight solve",
        "token": "theirs"}))
    with pytest.raises(FolderLocked, match="host farmnode-elsewhere, pid 1"), \
            folder_lock(tmp_path):
        pass
    assert read_owner(tmp_path).token == "theirs"


def test_the_lock_is_released_when_the_solve_fails(tmp_path):
    with pytest.raises(RuntimeError), folder_lock(tmp_path):
        raise RuntimeError("a failed solve")
    assert list(tmp_path.iterdir()) == []


def test_a_farm_task_writes_only_its_own_files_and_refuses_a_held_folder(tmp_path):
    from test_crowd_farm import LIBRARIES, _plan
    from test_crowd_solve import SETTINGS, brawl, walk_in_solver

    from usdfight import api
    from usdfight.crowd.tasks import run_task

    document = _plan(tmp_path, shards=2)
    work = Path(document["work_dir"])
    before = {p.name: p.stat().st_mtime_ns for p in work.iterdir()}
    run_task("w0000s01", brawl(), LIBRARIES, SETTINGS, work, solver=walk_in_solver)
    after = {p.name: p.stat().st_mtime_ns for p in work.iterdir()}
    assert sorted(set(after) - set(before)) == ["w0000.s01.npz", "w0000.s01.npz.sha256"]
    assert all(after[name] == before[name] for name in before)  # the manifest untouched
    holder, release = _hold(tmp_path, work.parent)
    try:
        with pytest.raises(FolderLocked, match=f"pid {holder.pid}"):
            api.solve_task(SHOT, work.parent / "brawl_solved.usda", "w0000s00")
    finally:
        release.touch()
        holder.wait(timeout=30)
