"""Regenerate the sample motion libraries of ``stages/libraries`` byte for byte.

Each library is made by the project's own verbs, exactly as a user would: ``usdfight synth``
writes a 2-minute take of a sample performer (a fixed seed), and ``usdfight ingest`` turns
it into ``<performer>.usdc``. Run from anywhere::

    python stages/libraries/regenerate.py           # rewrite the libraries
    python stages/libraries/regenerate.py --check   # exit 1 if a committed library differs

The takes are written to a temporary folder and not kept (the libraries hold the capture).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SECONDS = 120.0
"""Length of each sample take, seconds."""
LIBRARIES = {
    "energetic": {"seed": 11, "tags": ("energetic", "kickboxer")},
    "tired": {"seed": 12, "tags": ("tired", "boxer")},
    "runner": {"seed": 13, "tags": ("runner",)},
}
"""Performer -> seed of its take and the style tags of its library."""


def build(performer: str, output: Path, workdir: Path) -> None:
    """Synthesise the performer's take and ingest it into ``output``."""
    settings = LIBRARIES[performer]
    take = workdir / f"{performer}_take.bvh"
    run = [sys.executable, "-m", "usdfight.cli"]
    subprocess.run(run + ["synth", "--performer", performer, "--seconds", str(SECONDS),
                          "--seed", str(settings["seed"]), "-o", str(take), "--quiet"],
                   check=True, cwd=REPO)
    tags = [arg for tag in settings["tags"] for arg in ("--style-tag", tag)]
    subprocess.run(run + ["ingest", str(take), "--performer", performer, "--name", performer,
                          *tags, "--no-source-files", "-o", str(output), "--quiet"],
                   check=True, cwd=REPO, stdout=subprocess.DEVNULL)


def main(argv: list[str] | None = None) -> int:
    """Rebuild (or, with ``--check``, verify) every sample library; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="compare with the committed libraries instead of rewriting them")
    parser.add_argument("performers", nargs="*", default=list(LIBRARIES),
                        help="which libraries (default: all)")
    args = parser.parse_args(argv)
    differ = []
    with tempfile.TemporaryDirectory() as workdir:
        for performer in args.performers:
            target = HERE / f"{performer}.usdc"
            output = Path(workdir) / target.name if args.check else target
            build(performer, output, Path(workdir))
            if args.check and (not target.exists() or target.read_bytes() != output.read_bytes()):
                differ.append(target.name)
            print(f"{'checked' if args.check else 'wrote'} {target.relative_to(REPO)}")
    if differ:
        print(f"differ from a fresh build: {', '.join(differ)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
