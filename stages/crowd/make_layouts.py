"""Generate the crowd layouts of stages/crowd/: a brawl and a battle of two teams.

Run from the repository root (it needs usd-core and the sample libraries)::

    python stages/crowd/make_layouts.py                      # brawl.usda and battle.usda
    python stages/crowd/make_layouts.py --libraries DIR --out DIR --brawl 48 --battle 160

``brawl.usda``: 48 fighters of the teams Red and Blue mingled in a 16 x 12 m yard, each
facing its nearest opponent (within a seeded 15 degrees); ``battle.usda``: 160 fighters in two armies drawn up in ranks
8 m apart on a 40 m front, facing each other (they walk in and the fight spreads along the
line). Both run 30 s at 24 fps from frame 1001, Y up, metres, sublayer ``stages/styles.usda``
and reference the fighting sample libraries (``stages/libraries/*.usdc`` other than the
runner) by relative paths. Positions and style choices come from a seeded generator, so the
files are the same on every run. :func:`author_crowd_shot` is also used by the tests to make
small crowds.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
STAGES = HERE.parent
STYLE_MIX = ("GeneralBoxer", "GeneralBoxer", "Infighter", "Outboxer")
"""Styles dealt to the fighters in turn (a general brawl with some specialists)."""


@dataclass(frozen=True)
class Placement:
    """One fighter of a layout."""

    name: str
    """Prim name under the shot's root prim."""
    team: str
    """Team token."""
    x: float
    """Floor position, metres."""
    z: float
    """Floor position, metres."""
    heading_deg: float
    """Rotation about +Y, degrees (0 faces +Z)."""
    library: str
    """Library name (the prim under /<Root>/Libraries)."""
    style: str
    """Style prim name under /Styles."""


def _face_nearest_opponent(xs: np.ndarray, zs: np.ndarray, teams: list[str]) -> np.ndarray:
    """Heading in degrees of each fighter toward its nearest opponent."""
    out = np.zeros(len(xs))
    for i in range(len(xs)):
        others = [j for j in range(len(xs)) if teams[j] != teams[i]]
        gaps = np.hypot(xs[others] - xs[i], zs[others] - zs[i])
        j = others[int(np.argmin(gaps))]
        out[i] = np.degrees(np.arctan2(xs[j] - xs[i], zs[j] - zs[i]))
    return out


def _spread(count: int, width: float, depth: float, min_gap: float,
            rng: np.random.Generator) -> np.ndarray:
    """``(count, 2)`` floor points in a width x depth rectangle at least ``min_gap`` apart
    (dart throwing with a seeded generator)."""
    points: list[tuple[float, float]] = []
    while len(points) < count:
        candidate = (rng.uniform(-width / 2, width / 2), rng.uniform(-depth / 2, depth / 2))
        if all(np.hypot(candidate[0] - p[0], candidate[1] - p[1]) >= min_gap for p in points):
            points.append(candidate)
    return np.array(points)


def brawl_layout(count: int, libraries: list[str], seed: int = 48) -> list[Placement]:
    """A brawl: ``count`` fighters, alternately Red and Blue, mingled in a yard, each facing
    its nearest opponent within a seeded 15 degrees, libraries and styles dealt at random
    (so no two neighbours start as mirror images and fight the same fight)."""
    rng = np.random.default_rng(seed)
    area = np.sqrt(count / 48.0)
    points = _spread(count, 16.0 * area, 12.0 * area, 1.2, rng)
    teams = ["Red" if i % 2 == 0 else "Blue" for i in range(count)]
    headings = _face_nearest_opponent(points[:, 0], points[:, 1], teams)
    headings += rng.uniform(-15.0, 15.0, size=count)
    library_picks = rng.integers(0, len(libraries), size=count)
    style_picks = rng.integers(0, len(STYLE_MIX), size=count)
    return [Placement(f"{teams[i]}_{i // 2:03d}", teams[i], float(points[i, 0]),
                      float(points[i, 1]), float(headings[i]), libraries[library_picks[i]],
                      STYLE_MIX[style_picks[i]]) for i in range(count)]


def battle_layout(count: int, libraries: list[str], seed: int = 160) -> list[Placement]:
    """A battle: two armies of ``count / 2`` in ranks 1.5 m apart, fronts 8 m apart, facing
    the other army within a seeded 15 degrees, libraries and styles dealt at random."""
    rng = np.random.default_rng(seed)
    per_team = count // 2
    ranks = max(int(np.ceil(per_team / 20)), 1)
    files = int(np.ceil(per_team / ranks))
    out = []
    for team, side in (("Red", -1.0), ("Blue", 1.0)):
        for k in range(per_team):
            rank, file = divmod(k, files)
            x = (file - (files - 1) / 2) * 2.0 + rng.uniform(-0.3, 0.3)
            z = side * (4.0 + 1.5 * rank) + rng.uniform(-0.3, 0.3)
            heading = (180.0 if side > 0 else 0.0) + rng.uniform(-15.0, 15.0)
            out.append(Placement(f"{team}_{k:03d}", team, float(x), float(z), float(heading),
                                 libraries[int(rng.integers(0, len(libraries)))],
                                 STYLE_MIX[int(rng.integers(0, len(STYLE_MIX)))]))
    return out


def author_crowd_shot(path: str | Path, placements: list[Placement],
                      library_files: dict[str, str | Path], styles_file: str | Path,
                      root: str = "Brawl", seconds: float = 30.0, fps: float = 24.0,
                      start: float = 1001.0, seed: int = 1, grouping_radius: float = 4.0,
                      regroup_interval: float = 2.0, workers: int = 0,
                      depth: int | None = None) -> Path:
    """Write a crowd shot: a FightShot, the libraries referenced, one SkelRoot per fighter
    with FightAvatarAPI; file paths are authored relative to the shot. ``depth`` overrides
    every style's search depth in the shot's own layer."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

    from usdfight.usd import schemas

    schemas.register()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    def relative(target: str | Path) -> str:
        text = os.path.relpath(Path(target).resolve(), path.parent.resolve())
        return text if text.startswith(".") else f"./{text}"

    end = start + round(seconds * fps)
    layer = Sdf.Layer.CreateNew(str(path))
    stage = Usd.Stage.Open(layer)
    layer.subLayerPaths.append(relative(styles_file))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(end)
    top = UsdGeom.Xform.Define(stage, f"/{root}")
    stage.SetDefaultPrim(top.GetPrim())
    top.GetPrim().SetDocumentation(
        f"A crowd shot of {len(placements)} fighters in teams "
        f"{', '.join(sorted({p.team for p in placements}))}, generated by "
        "stages/crowd/make_layouts.py (edit that script, not this file).")
    settings = stage.DefinePrim(f"/{root}/Settings", "FightShot")
    for name, value_type, value in (
            ("fight:startFrame", Sdf.ValueTypeNames.Double, start),
            ("fight:endFrame", Sdf.ValueTypeNames.Double, end),
            ("fight:seed", Sdf.ValueTypeNames.Int, seed),
            ("fight:groupingRadius", Sdf.ValueTypeNames.Float, grouping_radius),
            ("fight:regroupInterval", Sdf.ValueTypeNames.Float, regroup_interval),
            ("fight:workers", Sdf.ValueTypeNames.Int, workers)):
        settings.CreateAttribute(name, value_type, False, Sdf.VariabilityUniform).Set(value)
    scope = UsdGeom.Scope.Define(stage, f"/{root}/Libraries")
    scope.CreateVisibilityAttr(UsdGeom.Tokens.invisible)
    for name in sorted(library_files):
        prim = stage.DefinePrim(f"/{root}/Libraries/{name}")
        prim.GetReferences().AddReference(relative(library_files[name]))
    fighters = []
    for placement in placements:
        prim_path = f"/{root}/{placement.name}"
        skel_root = UsdSkel.Root.Define(stage, prim_path)
        prim = skel_root.GetPrim()
        prim.ApplyAPI("FightAvatarAPI")
        prim.CreateRelationship("fight:library").SetTargets(
            [Sdf.Path(f"/{root}/Libraries/{placement.library}")])
        prim.CreateRelationship("fight:style").SetTargets(
            [Sdf.Path(f"/Styles/{placement.style}")])
        prim.CreateAttribute("fight:team", Sdf.ValueTypeNames.Token, False,
                             Sdf.VariabilityUniform).Set(placement.team)
        xform = UsdGeom.Xformable(skel_root)
        xform.AddTranslateOp().Set(Gf.Vec3d(placement.x, 0.0, placement.z))
        xform.AddRotateYOp().Set(round(placement.heading_deg, 3))
        fighters.append(Sdf.Path(prim_path))
    settings.CreateRelationship("fight:fighters").SetTargets(fighters)
    if depth is not None:
        for style in sorted({p.style for p in placements}):
            over = stage.OverridePrim(f"/Styles/{style}")
            over.CreateAttribute("fight:depth", Sdf.ValueTypeNames.Int, False,
                                 Sdf.VariabilityUniform).Set(depth)
    layer.Save()
    return path


def fighting_libraries(folder: Path) -> dict[str, Path]:
    """The fighting sample libraries in ``folder``: ``{Name: file}`` for every ``*.usdc``
    except runners, by file name."""
    found = {p.stem.capitalize(): p for p in sorted(folder.glob("*.usdc"))
             if "runner" not in p.stem.lower()}
    if not found:
        raise SystemExit(f"no fighting libraries (*.usdc) in {folder}; build the sample "
                         "libraries first")
    return found


def main(argv: list[str] | None = None) -> int:
    """Write brawl.usda and battle.usda."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--libraries", type=Path, default=STAGES / "libraries")
    parser.add_argument("--styles", type=Path, default=STAGES / "styles.usda")
    parser.add_argument("--out", type=Path, default=HERE)
    parser.add_argument("--brawl", type=int, default=48, help="fighters in the brawl")
    parser.add_argument("--battle", type=int, default=160, help="fighters in the battle")
    args = parser.parse_args(argv)
    libraries = fighting_libraries(args.libraries)
    names = sorted(libraries)
    brawl = author_crowd_shot(args.out / "brawl.usda", brawl_layout(args.brawl, names),
                              libraries, args.styles, root="Brawl", seed=48)
    battle = author_crowd_shot(args.out / "battle.usda", battle_layout(args.battle, names),
                               libraries, args.styles, root="Battle", seed=160)
    print(f"wrote {brawl} ({args.brawl} fighters) and {battle} ({args.battle} fighters)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(STAGES.parent))
    sys.exit(main())
