"""The architecture of DESIGN.md, pinned: the core never imports ``pxr``; records flow down.

``motion``, ``analysis``, ``plan``, ``physics``, ``crowd``, ``synth`` and ``preview`` work on
numpy arrays and records; only ``usdfight/usd/`` touches USD (the API and the CLI reach it
through :mod:`usdfight.usd` functions). ``usd/`` reads stages into records and writes records
into layers; ``preview/`` renders records: neither imports the other's package back.
"""

from __future__ import annotations

import ast

import pytest
from conftest import REPO

CORE = ("motion", "analysis", "plan", "physics", "crowd", "synth", "preview")


def _imported_modules(path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
            names.extend(f"{node.module}.{alias.name}" for alias in node.names)
    return names


@pytest.mark.parametrize("package", CORE)
def test_core_package_never_imports_pxr(package):
    offenders = []
    for path in sorted((REPO / "usdfight" / package).rglob("*.py")):
        for name in _imported_modules(path):
            if name == "pxr" or name.startswith("pxr."):
                offenders.append(f"{path.relative_to(REPO)} imports {name}")
    assert offenders == []


def _imports_of_package(package: str) -> list[tuple[str, str]]:
    return [(str(path.relative_to(REPO)), name)
            for path in sorted((REPO / "usdfight" / package).rglob("*.py"))
            for name in _imported_modules(path)]


def test_preview_renders_records_and_never_opens_usd():
    offenders = [f"{path} imports {name}" for path, name in _imports_of_package("preview")
                 if name == "pxr" or name.startswith(("pxr.", "usdfight.usd"))]
    assert offenders == []


def test_usd_never_imports_the_preview():
    offenders = [f"{path} imports {name}" for path, name in _imports_of_package("usd")
                 if name.startswith("usdfight.preview")]
    assert offenders == []


def test_the_api_and_the_cli_import_pxr_only_through_usd():
    for name in ("api.py", "cli.py", "cli_options.py"):
        path = REPO / "usdfight" / name
        if path.is_file():
            modules = _imported_modules(path)
            assert not [m for m in modules if m == "pxr" or m.startswith("pxr.")], name


def test_records_errors_and_fileio_never_import_pxr():
    for name in ("records.py", "errors.py", "fileio.py", "jit.py", "fightstats.py",
                 "__init__.py", "rules.py", "frames.py"):
        modules = _imported_modules(REPO / "usdfight" / name)
        assert not [m for m in modules if m == "pxr" or m.startswith("pxr.")], name
