"""The architecture of DESIGN.md, pinned: the core never imports ``pxr``.

``motion``, ``analysis``, ``plan``, ``physics``, ``crowd``, ``synth`` and ``preview`` work on
numpy arrays and records; only ``usdfight/usd/`` (and the CLI's verb handlers) touch USD.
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
    return names


@pytest.mark.parametrize("package", CORE)
def test_core_package_never_imports_pxr(package):
    offenders = []
    for path in sorted((REPO / "usdfight" / package).rglob("*.py")):
        for name in _imported_modules(path):
            if name == "pxr" or name.startswith("pxr."):
                offenders.append(f"{path.relative_to(REPO)} imports {name}")
    assert offenders == []


def test_records_errors_and_fileio_never_import_pxr():
    for name in ("records.py", "errors.py", "fileio.py", "jit.py", "fightstats.py",
                 "__init__.py"):
        modules = _imported_modules(REPO / "usdfight" / name)
        assert not [m for m in modules if m == "pxr" or m.startswith("pxr.")], name
