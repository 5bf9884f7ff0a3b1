"""Regenerate the sample production characters of ``stages/characters`` byte for byte.

Each character is procedural (:mod:`usdfight.synth.character`): a skinned body on a skeleton
in a studio naming, other proportions and another rest pose than the sample performers::

    python stages/characters/make_characters.py           # rewrite the characters
    python stages/characters/make_characters.py --check   # exit 1 if a committed one differs

- ``brawler.usda``: Mixamo naming (``mixamorig_Hips``), 1.90 m, long legs, A pose, Maya-style
  joint orients, fingers and end joints the captures do not have.
- ``scrapper.usda``: Unreal mannequin naming (``pelvis``, ``upperarm_l``), 1.60 m, T pose,
  a floor ``root`` joint and upper-arm twist bones.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHARACTERS = {
    "brawler": {"naming": "mixamo", "height_m": 1.9, "pose": "A", "leg_ratio": 1.08,
                "colour": (0.72, 0.52, 0.38)},
    "scrapper": {"naming": "unreal", "height_m": 1.6, "pose": "T", "leg_ratio": 0.97,
                 "colour": (0.45, 0.55, 0.75)},
}
"""Character -> its naming, height, rest pose, leg proportion and display colour."""


def build(name: str, output: Path) -> Path:
    """Write character ``name`` to ``output``."""
    from usdfight.synth.character import character_mesh, character_skeleton
    from usdfight.usd.character import write_character

    settings = CHARACTERS[name]
    rig = character_skeleton(settings["naming"], settings["height_m"], settings["pose"],
                             settings["leg_ratio"])
    return write_character(output, rig, character_mesh(rig), name=name.capitalize(),
                           colour=settings["colour"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="compare with the committed files instead of writing them")
    args = parser.parse_args(argv)
    stale = []
    with tempfile.TemporaryDirectory() as folder:
        for name in CHARACTERS:
            committed = HERE / f"{name}.usda"
            fresh = build(name, Path(folder) / f"{name}.usda")
            if args.check:
                if not committed.is_file() or committed.read_bytes() != fresh.read_bytes():
                    stale.append(committed.name)
            else:
                committed.write_bytes(fresh.read_bytes())
                print(f"wrote {committed} ({committed.stat().st_size / 1024:.0f} KiB)")
    if stale:
        print(f"stale: {', '.join(stale)}; run python stages/characters/make_characters.py")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
