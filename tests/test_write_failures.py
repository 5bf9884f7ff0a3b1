"""Full disks and read-only folders (issue 18, item 5): a write the system refuses is one line
naming the path and the error, exit 2, the previous output untouched, no temporary left."""

from __future__ import annotations

import errno
import os
import tempfile
import types

import pytest
from conftest import REPO

from usdfight import cli, fileio

SHOT = REPO / "stages" / "demo" / "shot.usda"


def _solve(out, *extra) -> int:
    return cli.main(["solve", str(SHOT), "-o", str(out), "--frames", "1:24", "--no-physics",
                     "--quiet", *extra])


def _snapshot(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _refuse_after(monkeypatch, allowed: int, number: int) -> None:
    """Let ``allowed`` temporary files be made, then fail the next with ``number``."""
    made = []

    def mkstemp(*args, **kwargs):
        if len(made) >= allowed:
            raise OSError(number, os.strerror(number), kwargs.get("dir"))
        made.append(1)
        return tempfile.mkstemp(*args, **kwargs)

    monkeypatch.setattr(fileio, "tempfile", types.SimpleNamespace(mkstemp=mkstemp))


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """A folder holding the result of an earlier solve (seed 1)."""
    out = tmp_path_factory.mktemp("previous") / "out" / "shot_solved.usda"
    assert _solve(out, "--seed", "1") == 0
    return out


@pytest.mark.parametrize("number, words", [
    (errno.ENOSPC, ("No space left on device", "free space")),
    (errno.EACCES, ("Permission denied", "check the folder's permissions")),
    (errno.EROFS, ("Read-only file system", "write to a writable folder")),
])
def test_a_refused_write_leaves_the_previous_result_whole(previous, monkeypatch, capsys,
                                                          number, words):
    before = _snapshot(previous.parent)
    _refuse_after(monkeypatch, 2, number)  # two layers staged, the third refused
    assert _solve(previous, "--seed", "2") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(word in err[0] for word in words)
    assert str(previous.parent) in err[0]  # names the file it could not write
    assert _snapshot(previous.parent) == before  # the seed-1 result, byte for byte, no temps


def test_a_full_disk_while_writing_a_crowd_work_file_is_one_line(tmp_path, monkeypatch,
                                                                 capsys):
    def fsync(_fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(fileio.os, "fsync", fsync)
    out = tmp_path / "out" / "shot_solved.usda"
    assert _solve(out, "--workers", "1") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "shot_solved.work" in err[0] and "No space left" in err[0]
    leftovers = [p.name for p in out.parent.rglob("*") if p.is_file()]
    assert not [name for name in leftovers if ".part" in name or name.endswith(".lock")]


def test_an_output_under_a_file_is_one_line_naming_it(tmp_path, capsys):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("a file, not a folder\n")
    assert _solve(blocker / "out" / "shot_solved.usda") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(blocker) in err[0] and "not a folder" in err[0]
    assert blocker.read_text() == "a file, not a folder\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root may write into a read-only folder")
def test_a_real_read_only_folder_is_one_line_and_the_result_is_untouched(previous, tmp_path,
                                                                         capsys):
    import shutil

    folder = tmp_path / "readonly"
    shutil.copytree(previous.parent, folder)
    before = _snapshot(folder)
    folder.chmod(0o555)
    try:
        assert _solve(folder / previous.name, "--seed", "2") == 2
    finally:
        folder.chmod(0o755)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(folder) in err[0] and "Permission denied" in err[0]
    assert _snapshot(folder) == before
