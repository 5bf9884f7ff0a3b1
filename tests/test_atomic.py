"""Atomic writes: a writer killed mid-write leaves the previous result or nothing, never half
a file; and no verb changes a byte of its inputs."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from conftest import REPO

from usdfight import cli
from usdfight.fileio import atomic_path, atomic_write_text

SHOT = REPO / "stages" / "demo" / "shot.usda"


def digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_failed_write_keeps_the_previous_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "result.usda"
    atomic_write_text(target, "previous\n")
    with pytest.raises(RuntimeError), atomic_path(target) as temp:
        temp.write_text("half a fi")
        raise RuntimeError("killed")
    assert target.read_text() == "previous\n"
    assert [p.name for p in tmp_path.iterdir()] == ["result.usda"]


@pytest.mark.parametrize("previous", [True, False])
def test_process_killed_during_a_write_leaves_previous_result_or_nothing(tmp_path, previous):
    target = tmp_path / "take.bvh"
    if previous:
        target.write_text("HIERARCHY previous\n")
    started = tmp_path / "started"
    child = textwrap.dedent(f"""
        import time
        from pathlib import Path
        from usdfight.fileio import atomic_path
        with atomic_path({str(target)!r}) as temp:
            with open(temp, "w") as handle:
                handle.write("HIERARCHY half")
                handle.flush()
                Path({str(started)!r}).touch()
                time.sleep(60)
                handle.write(" the rest")
    """)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    process = subprocess.Popen([sys.executable, "-c", child], env=env)
    try:
        deadline = time.monotonic() + 60
        while not started.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert started.exists()
        os.kill(process.pid, signal.SIGKILL)
    finally:
        process.wait(timeout=30)
    if previous:
        assert target.read_text() == "HIERARCHY previous\n"
    else:
        assert not target.exists()


def test_every_writer_goes_through_fileio():
    """No module writes a result file except through usdfight.fileio (audit by grep)."""
    offenders = []
    for path in sorted((REPO / "usdfight").rglob("*.py")):
        if path.name == "fileio.py":
            continue
        for number, line in enumerate(path.read_text().splitlines(), start=1):
            code = line.split("#", 1)[0]
            if any(word in code for word in (".Export(", ".Save(", "write_text(",
                                              "write_bytes(", "np.save(", '"w")', '"wb")')):
                offenders.append(f"{path.relative_to(REPO)}:{number}: {line.strip()}")
    allowed = ("with atomic_path", "atomic_write", "temp", "handle.write")
    offenders = [o for o in offenders if not any(word in o for word in allowed)]
    # schemas.regenerate writes into a scratch folder it is given (a developer tool)
    offenders = [o for o in offenders if "usd/schemas.py" not in o]
    assert offenders == []


def test_inputs_are_byte_identical_after_every_verb(tmp_path):
    inputs = [SHOT, REPO / "stages" / "styles.usda", REPO / "stages" / "libraries" / "energetic.usdc",
              REPO / "stages" / "libraries" / "tired.usdc"]
    before = {path: digest(path) for path in inputs}
    take = tmp_path / "take.bvh"
    out = tmp_path / "out" / "shot_solved.usda"
    runs = [["synth", "--performer", "tired", "--seconds", "3", "-o", str(take), "--quiet"]]
    assert all(cli.main(argv) == 0 for argv in runs)
    take_digest = digest(take)
    runs = [["validate", "--quiet", str(SHOT)], ["inspect", str(SHOT)],
            ["ingest", str(take), "--performer", "t", "-o", str(tmp_path / "lib.usdc"),
             "--quiet"],
            ["solve", str(SHOT), "-o", str(out), "--frames", "1:20", "--no-physics", "--quiet"],
            ["export", str(out), "--bvh", str(tmp_path / "bvh"), "--flatten",
             str(tmp_path / "flat.usdc"), "--quiet"]]
    for argv in runs:
        assert cli.main(argv) == 0, argv
    solved_digest = digest(out)
    assert cli.main(["export", str(out), "--bvh", str(tmp_path / "bvh2"), "--quiet"]) == 0
    assert {path: digest(path) for path in inputs} == before
    assert digest(take) == take_digest and digest(out) == solved_digest
    leftovers = [p.name for p in tmp_path.rglob(".*part*")]
    assert leftovers == []
