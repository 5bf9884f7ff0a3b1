"""The Python API (usdfight.api): the README's example runs, a library call writes what the
command line writes, progress goes to a callback and nothing is printed."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import subprocess
import sys

import pytest
from conftest import REPO

import usdfight
from usdfight import api, cli
from usdfight.errors import BadUsage

DEMO = REPO / "stages" / "demo" / "shot.usda"


def _readme_example() -> str:
    section = (REPO / "README.md").read_text().split("## Python API", 1)[1].split("\n## ", 1)[0]
    (block,) = re.findall(r"```python\n(.*?)```", section, flags=re.DOTALL)
    return block


def test_the_readme_example_runs_from_a_scratch_folder(tmp_path):
    (tmp_path / "stages").symlink_to(REPO / "stages")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    run = subprocess.run([sys.executable, "-c", _readme_example()], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600, check=False)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "out" / "api" / "shot_solved.usda").is_file()
    assert "solve: reading stages/demo/shot.usda" in run.stdout
    assert "/Shot/Red" in run.stdout and "files written" in run.stdout


def test_a_library_solve_writes_the_bytes_and_summary_of_the_command_line(tmp_path, capsys):
    by_cli = tmp_path / "cli" / "shot_solved.usda"
    assert cli.main(["solve", str(DEMO), "-o", str(by_cli), "--frames", "1:30",
                     "--no-physics", "--json", "--quiet"]) == 0
    printed = json.loads(capsys.readouterr().out)
    by_api = tmp_path / "api" / "shot_solved.usda"
    steps = []
    result = usdfight.solve_shot(DEMO, by_api, frames=(1, 30), physics=False,
                                 progress=steps.append)
    assert capsys.readouterr() == ("", "")  # the library never prints
    assert {**printed, "output": ""} == {**json.loads(json.dumps(result.summary, default=str)),
                                         "output": ""}
    assert {p.name: p.read_bytes() for p in by_api.parent.iterdir()} == \
        {p.name: p.read_bytes() for p in by_cli.parent.iterdir()}
    assert sorted(result.files) == sorted(by_api.parent.iterdir())
    assert [m.fighter for m in result.result.motions] == [f.path for f in result.setup.fighters]
    counts = [step.done for step in steps if step.total]
    assert counts == sorted(counts) and counts[-1] == steps[-2].total == 30
    assert steps[0].message == f"reading {DEMO}" and steps[-1].message.startswith("wrote ")


def test_the_provenance_command_line_is_built_once_for_solve_and_farm():
    assert api.solve_command("shot.usda", frames="1001:1240", seed=4, usda=True) == \
        ["solve", "shot.usda", "--frames", "1001:1240", "--seed", "4", "--usda"]
    assert api.solve_command("shot.usda", frames=(1.5, 9.0)) == \
        ["solve", "shot.usda", "--frames", "1.5:9"]


def test_bad_calls_raise_one_line_errors_and_write_nothing(tmp_path):
    with pytest.raises(BadUsage, match="must be a .usda, .usdc or .usd"):
        usdfight.solve_shot(DEMO, tmp_path / "out" / "shot.txt")
    with pytest.raises(BadUsage, match="--every 0"):
        api.preview(DEMO, tmp_path / "frames", every=0)
    with pytest.raises(BadUsage, match="give --bvh DIR, --flatten FILE"):
        usdfight.export(DEMO)
    assert list(tmp_path.iterdir()) == []


def test_validate_reports_problems_and_unreadable_stages_without_raising():
    data = REPO / "tests" / "data"
    report = usdfight.validate([data / "validate_negative_weight.usda", data / "garbage.usda",
                                REPO / "stages" / "styles.usda"])
    assert not report.ok and report.stages == 3
    assert [(p.path, p.check) for p in report.problems] == [("/World/Boxer", "negativeWeight")]
    assert [p.file for p in report.unreadable] == [str(data / "garbage.usda")]
    assert usdfight.validate([REPO / "stages" / "styles.usda"]).ok


def test_a_small_bout_goes_to_the_crowd_solver_only_when_asked(tmp_path):
    from usdfight.crowd.run import crowd_requested

    setup = usdfight.read_shot(DEMO, frames="1:12")
    assert not crowd_requested(setup)
    assert all(crowd_requested(setup, **option) for option in
               ({"workers": 1}, {"workers": 0}, {"scheduler": "tcp://h:1"}, {"resume": True},
                {"crowd": True}))
    with pytest.raises(BadUsage, match="work folder"):
        usdfight.plan_shot(setup, crowd=True)


def test_importing_the_api_does_not_load_pxr():
    code = ("import sys, usdfight; usdfight.solve_shot; "
            "print('pxr' in sys.modules, usdfight.api.preview.__module__)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(REPO)}, check=True)
    assert run.stdout.split() == ["False", "usdfight.api"]


def test_progress_lines_of_the_command_line_come_from_the_callback(capsys):
    from usdfight.cli_options import ProgressLines

    lines = ProgressLines("solve")
    with contextlib.redirect_stderr(io.StringIO()) as err:
        lines(api.Progress("reading shot.usda"))
        for done in range(0, 121, 30):
            lines(api.Progress(done=done, total=121, fps=60.0))
    assert err.getvalue().splitlines() == ["solve: reading shot.usda",
                                           "solve: 1 s of 2.0 s animated",
                                           "solve: 2 s of 2.0 s animated"]


def test_the_shared_options_are_defined_once():
    cli_source = (REPO / "usdfight" / "cli.py").read_text()
    options_source = (REPO / "usdfight" / "cli_options.py").read_text()
    for option in ("--frames", "--seed", "--json", "--quiet"):
        assert f'"{option}"' not in cli_source, option
        assert options_source.count(f'"{option}"') == 1, option
