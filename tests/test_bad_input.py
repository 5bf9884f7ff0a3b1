"""Every file of the bad-input corpus (tests/data/bad) through every verb that reads files.

Each verb must answer a bad file with one line on stderr (``usdfight: error: ...``) naming
the file (and line, for BVH) or the prim at fault, exit 2, no traceback, and no output file;
the input stays byte-identical. Two verbs judge rather than consume, so they may succeed on
a stage they can read: ``validate`` exits 1 with its problems on stdout (or 0 for the cases
in :data:`VALIDATE_MAY_PASS`, whose fault only solving reveals), and ``inspect`` summarises
any readable stage (exit 0). A shot that references a motion library also holds that
library's capture animation, which ``ingest`` may legitimately read, so shots skip ingest.
"""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys

import pytest
from conftest import REPO

from usdfight import cli

BAD = REPO / "tests" / "data" / "bad"
CORPUS = sorted(p.name for p in BAD.iterdir()
                if not p.name.startswith(("_", ".")) and p.suffix in (".bvh", ".usda", ".usdc"))
VERBS = ("validate", "inspect", "ingest", "solve", "export", "preview")

READABLE_SHOTS = {name for name in CORPUS if name.startswith(("usd_", "solved_")) and name not in {
    "usd_empty_file.usda", "usd_truncated.usda", "usd_garbage.usdc", "usd_garbage_text.usda",
    "usd_header_only.usda", "usd_library_empty_graph.usda"}}
"""Stages that compose a library (and its capture animation): ingest is not run on them."""
VALIDATE_MAY_PASS = {"usd_library_without_attacks.usda"}
"""A library without attacks is only a fault for a fighter who must attack (a chase's runner
needs none), which the planner decides; validate reports take data by reading takes the way
ingest does, and placement, depth, frame range and library structure by reading a shot the
way solve does."""
KNOWN_FAILURES: dict[tuple[str, str], str] = {}


def argv_for(verb: str, source, out) -> list[str]:
    """The command line of ``verb`` on ``source`` writing under the folder ``out``."""
    return {"validate": ["validate", "--quiet", str(source)],
            "inspect": ["inspect", str(source)],
            "ingest": ["ingest", str(source), "--performer", "x", "-o", str(out / "lib.usdc"),
                       "--quiet"],
            "solve": ["solve", str(source), "-o", str(out / "o" / "shot_solved.usda"),
                      "--quiet", "--no-physics"],
            "export": ["export", str(source), "--bvh", str(out / "bvh"),
                       "--flatten", str(out / "flat.usda"), "--quiet"],
            "preview": ["preview", str(source), "-o", str(out / "frames"), "--quiet"]}[verb]


def allowed_codes(name: str, verb: str) -> set[int] | None:
    """Exit codes ``verb`` may give on corpus file ``name``; ``None`` when it is not run."""
    if name.endswith(".bvh"):
        return {2}
    if verb == "ingest" and name in READABLE_SHOTS:
        return None
    if verb == "validate":
        return {0, 1, 2} if name in VALIDATE_MAY_PASS else {1, 2}
    if verb == "inspect":
        return {0, 2}
    return {2}


def names_the_culprit(line: str, name: str) -> bool:
    """The error line names the file (with a line number for BVH parse errors) or a prim."""
    return name in line or re.search(r"(^|\s)/[A-Za-z_]\w*", line.split("error: ", 1)[-1])


CASES = [pytest.param(name, verb, id=f"{name}-{verb}",
                      marks=[pytest.mark.xfail(reason=KNOWN_FAILURES[(name, verb)],
                                               strict=False)]
                      if (name, verb) in KNOWN_FAILURES else [])
         for name in CORPUS for verb in VERBS if allowed_codes(name, verb) is not None]


def test_corpus_holds_at_least_thirty_files_of_both_formats():
    assert sum(name.endswith(".bvh") for name in CORPUS) >= 15
    assert sum(not name.endswith(".bvh") for name in CORPUS) >= 15


@pytest.mark.parametrize("name,verb", CASES)
def test_bad_file_gives_one_line_exit_two_and_writes_nothing(name, verb, tmp_path, capfd):
    source = BAD / name
    before = hashlib.sha256(source.read_bytes()).hexdigest()
    code = cli.main(argv_for(verb, source, tmp_path))
    out, err = capfd.readouterr()
    assert code in allowed_codes(name, verb), (code, err)
    assert "Traceback" not in err and "Traceback" not in out
    assert list(tmp_path.iterdir()) == [], f"{verb} wrote {list(tmp_path.rglob('*'))}"
    assert hashlib.sha256(source.read_bytes()).hexdigest() == before
    lines = [line for line in err.splitlines() if line.strip()]
    if code == 2:
        assert len(lines) == 1, err
        assert lines[0].startswith("usdfight: error: "), lines[0]
        assert names_the_culprit(lines[0], name), lines[0]
    elif code == 1:  # validate: problems on stdout, one line each with the prim path
        assert lines == []
        problems = [line for line in out.splitlines() if line.strip()]
        assert problems and all(line.startswith(f"{source}: /") for line in problems)
    else:
        assert lines == [], err


@pytest.mark.parametrize("name", [n for n in CORPUS if n.endswith(".bvh")
                                  and n not in {"bvh_no_feet.bvh", "bvh_single_frame.bvh",
                                                "bvh_static_short.bvh"}])
def test_bvh_parse_errors_name_the_line(name, tmp_path, capsys):
    assert cli.main(argv_for("ingest", BAD / name, tmp_path)) == 2
    assert re.search(rf"{re.escape(name)}:\d+: ", capsys.readouterr().err)


def test_skeleton_without_feet_names_the_file_and_the_joint_map_option(tmp_path, capsys):
    assert cli.main(argv_for("ingest", BAD / "bvh_no_feet.bvh", tmp_path)) == 2
    err = capsys.readouterr().err
    assert "bvh_no_feet.bvh" in err and "--joint-map" in err


@pytest.mark.parametrize("name,words", [
    ("usd_depth_zero.usda", "/Styles/GeneralBoxer: fight:depth 0"),
    ("usd_depth_absurd.usda", "beyond the 8-ply budget"),
    ("usd_depth_wrong_type.usda", "/Styles/GeneralBoxer.fight:depth: holds 'deep'"),
    ("usd_nan_temperature.usda", "fight:temperature nan is not a finite"),
    ("usd_negative_weight.usda", "fight:wDamageReceived -5.0"),
    ("usd_nan_position.usda", "/Shot/Blue: its transform places it at [nan"),
    ("usd_reversed_range.usda", "60:1 is an empty or reversed frame range"),
    ("usd_range_wrong_type.usda", "/Shot/Settings.fight:startFrame: holds 'one'"),
])
def test_solve_refusals_name_the_prim_and_the_fix(name, words, tmp_path, capsys):
    assert cli.main(argv_for("solve", BAD / name, tmp_path)) == 2
    assert words in capsys.readouterr().err


def test_validate_reports_wrongly_typed_values_instead_of_failing(capsys):
    assert cli.main(["validate", "--quiet", str(BAD / "usd_weight_wrong_type.usda")]) == 1
    assert "/Styles/GeneralBoxer.fight:wR: holds 'heavy' (authored as token)" in \
        capsys.readouterr().out


@pytest.mark.parametrize("name,verb", [("bvh_truncated_motion.bvh", "ingest"),
                                       ("usd_garbage.usdc", "validate"),
                                       ("usd_depth_wrong_type.usda", "solve"),
                                       ("usd_no_fighters.usda", "export")])
def test_as_a_subprocess_bad_input_is_one_line_without_traceback(name, verb, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    run = subprocess.run([sys.executable, "-m", "usdfight.cli",
                          *argv_for(verb, BAD / name, tmp_path)],
                         capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120,
                         check=False)
    assert run.returncode == 2
    assert "Traceback" not in run.stderr
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("usdfight: error: ")
    assert names_the_culprit(lines[0], name)
    assert list(tmp_path.iterdir()) == []
