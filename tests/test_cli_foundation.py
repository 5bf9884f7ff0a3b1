"""The validate, inspect and schemas verbs, in-process and as a subprocess: exit codes,
output, and errors as one line without a traceback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from usdfight.cli import main
from usdfight.usd.schemas import plugin_folder

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"
STYLES = str(REPO / "stages" / "styles.usda")
CLEAN = str(DATA / "fight_clean.usda")
GARBAGE = str(DATA / "garbage.usda")
NEGATIVE = str(DATA / "validate_negative_weight.usda")


def _in_process(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _subprocess(argv: list[str]) -> tuple[int, str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    env["PYTHONPATH"] = str(REPO)
    run = subprocess.run([sys.executable, "-m", "usdfight.cli", *argv], cwd="/", env=env,
                         capture_output=True, text=True, timeout=120, check=False)
    return run.returncode, run.stdout, run.stderr


@pytest.fixture(params=["in-process", "subprocess"])
def usdfight(request, capsys):
    """Run the command line one way or the other; returns (exit code, stdout, stderr)."""
    if request.param == "in-process":
        return lambda *argv: _in_process(capsys, list(argv))
    return lambda *argv: _subprocess(list(argv))


def _assert_one_line_error(err: str, *words: str) -> None:
    lines = [line for line in err.splitlines() if line.startswith("usdfight: error:")]
    assert lines, err
    assert "Traceback" not in err
    for word in words:
        assert any(word in line for line in lines), (word, err)


def test_validate_clean_stages_exits_0(usdfight):
    code, out, err = usdfight("validate", STYLES, CLEAN)
    assert code == 0, out + err
    assert out == ""
    assert "0 problems in 2 stages" in err


def test_validate_with_problems_exits_1_and_prints_prim_paths(usdfight):
    code, out, _ = usdfight("validate", NEGATIVE)
    assert code == 1
    (line,) = out.splitlines()
    assert "/World/Boxer" in line and "fight:wDamageReceived" in line


def test_validate_json_lists_the_problems(usdfight):
    code, out, _ = usdfight("validate", "--json", "--quiet", NEGATIVE, STYLES)
    assert code == 1
    problems = json.loads(out)
    assert [(p["path"], p["check"]) for p in problems] == [("/World/Boxer", "negativeWeight")]
    assert problems[0]["file"] == NEGATIVE


def test_validate_unreadable_exits_2_with_one_line_per_file(usdfight):
    code, out, err = usdfight("validate", GARBAGE, str(DATA / "missing.usda"))
    assert out == ""
    assert code == 2
    _assert_one_line_error(err, "garbage.usda", "missing.usda: no such file")


def test_inspect_prints_a_summary(usdfight):
    code, out, _ = usdfight("inspect", CLEAN)
    assert code == 0
    assert "fighters: 2" in out and "counter table: 1 rows" in out


def test_inspect_json_is_machine_readable(usdfight):
    code, out, _ = usdfight("inspect", "--json", STYLES)
    assert code == 0
    summary = json.loads(out)
    assert len(summary["styles"]) == 6
    assert summary["units"]["timeCodesPerSecond"] == 60.0


def test_inspect_unreadable_exits_2_without_traceback(usdfight):
    code, out, err = usdfight("inspect", GARBAGE)
    assert code == 2 and out == ""
    _assert_one_line_error(err, "garbage.usda")


def test_schemas_path_prints_the_plugin_folder(usdfight):
    code, out, _ = usdfight("schemas", "--path")
    assert code == 0
    folder = Path(out.strip())
    assert folder == plugin_folder()
    assert (folder / "plugInfo.json").is_file() and (folder / "generatedSchema.usda").is_file()


def test_schemas_without_path_tells_dccs_what_to_set(usdfight):
    code, out, _ = usdfight("schemas")
    assert code == 0
    assert f"PXR_PLUGINPATH_NAME={plugin_folder()}" in out
    assert "FightAvatarAPI" in out


def test_help_lists_the_foundation_verbs(usdfight):
    code, out, _ = usdfight("--help")
    assert code == 0
    for verb in ("validate", "inspect", "schemas"):
        assert verb in out


def test_missing_stage_argument_is_a_usage_error(usdfight):
    code, _, err = usdfight("validate")
    assert code == 2
    _assert_one_line_error(err, "STAGE")


def test_usd_composition_warnings_become_problems_not_terminal_noise(usdfight):
    code, out, err = usdfight("validate", str(DATA / "validate_missing_sublayer.usda"))
    assert code == 1
    assert "validate_missing_sublayer_not_here.usda" in out
    assert "Warning:" not in err and "Warning:" not in out
