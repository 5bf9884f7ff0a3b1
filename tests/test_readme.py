"""The README's Quick start and CI agree: CI runs the README's test command verbatim."""

from __future__ import annotations

import re

from conftest import REPO


def _quick_start_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```(?:sh|bash)?\n(.*?)```", section, flags=re.DOTALL)
    return [line.strip() for block in blocks for line in block.splitlines()
            if line.strip() and not line.strip().startswith("#")]


def test_quick_start_has_exactly_two_commands():
    commands = _quick_start_commands()
    assert len(commands) == 2, commands
    assert all(command.startswith("python3 -m venv .venv") for command in commands)


def test_ci_runs_the_readme_test_command_verbatim():
    test_command = [c for c in _quick_start_commands() if "pytest" in c]
    assert len(test_command) == 1
    ci_lines = [line.strip() for line in (REPO / ".ci" / "run").read_text().splitlines()]
    assert test_command[0] in ci_lines
