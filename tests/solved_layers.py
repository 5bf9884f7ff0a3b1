"""The solved layers of the demo, every scenario and a crowd, pinned by hash.

Each case runs ``usdfight solve`` in its own process (from the repository root, the shot
given by its relative path, so the recorded command line is the same everywhere) and hashes
every file it writes. The relative path from the output folder back to the shot, which
depends on where the output goes, is replaced by ``<SHOT>`` before hashing.

The expected hashes live in ``tests/data/solved_layers.json``. A change that is meant to
change fights (a planner or physics change) re-records them::

    python tests/solved_layers.py --record          # every case
    python tests/solved_layers.py --record demo     # some cases

and says so in its commit message; a refactor keeps them byte-identical
(``tests/test_solved_layers.py``).

Byte-identity holds for one set of numerical packages: another NumPy, SciPy, Numba or
usd-core release may round a float differently and so change a fight. The file therefore
records the versions it was recorded with (:func:`environment`), and the test compares the
hashes only where those match (it skips, naming the versions, elsewhere: re-record there).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXPECTED = REPO / "tests" / "data" / "solved_layers.json"

_SCENARIOS = sorted(p.stem for p in (REPO / "stages" / "scenarios").glob("*.usda"))
CASES: dict[str, tuple[str, ...]] = {
    "demo": ("stages/demo/shot.usda", "--no-physics", "--frames", "1:121"),
    "demo_physics": ("stages/demo/shot.usda", "--frames", "1:121"),
    "demo_film": ("stages/demo/film_zup_cm_24fps.usda", "--no-physics", "--frames", "1001:1121"),
    **{f"scenario_{name}": (f"stages/scenarios/{name}.usda", "--no-physics", "--frames", "1:121")
       for name in _SCENARIOS},
    "crowd_brawl": ("stages/crowd/brawl.usda", "--no-physics", "--frames", "1001:1121"),
}
"""Case name -> the ``usdfight solve`` arguments (shot first, relative to the repository)."""


def solve_and_hash(case: str, folder: str | os.PathLike) -> dict[str, str]:
    """Solve one case into ``folder`` and return ``{file name: sha256}`` of what it wrote."""
    shot, *options = CASES[case]
    out = Path(folder).resolve() / "shot_solved.usda"
    command = [sys.executable, "-m", "usdfight.cli", "solve", shot, "-o", str(out),
               "--quiet", *options]
    run = subprocess.run(command, cwd=REPO, capture_output=True, text=True, check=False)
    if run.returncode != 0:
        raise RuntimeError(f"{case}: usdfight solve exited {run.returncode}: {run.stderr}")
    shot_relative = os.path.relpath(REPO / shot, out.parent).encode()
    hashes = {}
    for path in sorted(out.parent.iterdir()):
        data = path.read_bytes()
        if path.suffix == ".usda":
            data = data.replace(shot_relative, b"<SHOT>")
        hashes[path.name] = hashlib.sha256(data).hexdigest()
    return hashes


NUMERICAL_PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "usd-core")
"""The packages whose releases may change a solved float (see the module docstring)."""


def environment() -> dict[str, str]:
    """The Python minor version and the versions of :data:`NUMERICAL_PACKAGES` here."""
    found = {"python": ".".join(platform.python_version_tuple()[:2])}
    for name in NUMERICAL_PACKAGES:
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = "absent"
    return found


def _document() -> dict:
    return json.loads(EXPECTED.read_text()) if EXPECTED.is_file() else {}


def expected() -> dict[str, dict[str, str]]:
    """The recorded hashes, case -> file name -> sha256."""
    return _document().get("cases", {})


def recorded_environment() -> dict[str, str]:
    """The :func:`environment` the hashes were recorded in."""
    return _document().get("environment", {})


def record(cases: list[str]) -> None:
    """Solve ``cases`` and write their hashes into the expected file (others are kept when
    recorded in this same environment, dropped otherwise)."""
    table = expected() if recorded_environment() == environment() else {}
    for case in cases:
        with tempfile.TemporaryDirectory() as folder:
            table[case] = solve_and_hash(case, folder)
        print(f"recorded {case}: {len(table[case])} files", file=sys.stderr)
    table = {case: table[case] for case in CASES if case in table}
    document = {"environment": environment(), "cases": table}
    EXPECTED.write_text(json.dumps(document, indent=2, sort_keys=True) + "\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--record", action="store_true", help="re-record the expected hashes")
    parser.add_argument("cases", nargs="*", metavar="CASE",
                        help=f"cases to record (default: all of {', '.join(CASES)})")
    args = parser.parse_args()
    if not args.record:
        parser.error("give --record to re-record the hashes (pytest checks them)")
    unknown = sorted(set(args.cases) - set(CASES))
    if unknown:
        parser.error(f"unknown cases {', '.join(unknown)}; known: {', '.join(CASES)}")
    record(args.cases or list(CASES))
    return 0


if __name__ == "__main__":
    sys.exit(main())
