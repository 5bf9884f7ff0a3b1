"""The solve pipeline end to end: read a shot, plan the bout, write the layers; bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

from usdfight import cli
from usdfight.analysis.library import build_library
from usdfight.errors import BadInput, EmptyLibrary, MalformedStage, SearchTooLarge
from usdfight.motion.rotations import quat_apply
from usdfight.synth import generate_take
from usdfight.usd.library_io import write_library
from usdfight.usd.shot import read_shot
from usdfight.usd.skel import up_axis_rotation
from usdfight.usd.validate import usd_validation_problems

REPO_STYLES = "styles.usda"


@pytest.fixture(scope="module")
def libraries(tmp_path_factory):
    """Energetic, tired and runner sample libraries (30 s takes) and the styles beside them."""
    folder = tmp_path_factory.mktemp("libraries")
    for performer in ("energetic", "tired", "runner"):
        clip, _ = generate_take(performer, 30.0, seed=11)
        library, _ = build_library([clip], performer, performer)
        write_library(folder / f"{performer}.usdc", library, source_files=[])
    (folder / REPO_STYLES).write_bytes((REPO / "stages" / "styles.usda").read_bytes())
    return folder


def author_shot(path, libraries, up_axis="Y", metres_per_unit=1.0, fps=60.0, start=1.0,
                end=120.0, fighters=None, depth=None, seed=5):
    """A two-fighter shot referencing the sample libraries and sublayering the styles."""
    fighters = fighters or {"/Shot/Red": ((-0.55, 0.0), 90.0, "Energetic", "GeneralBoxer"),
                            "/Shot/Blue": ((0.55, 0.0), -90.0, "Tired", "GeneralBoxer")}
    stage = Usd.Stage.CreateNew(str(path))
    layer = stage.GetRootLayer()
    layer.subLayerPaths.append(str(libraries / REPO_STYLES))
    UsdGeom.SetStageUpAxis(stage, up_axis)
    UsdGeom.SetStageMetersPerUnit(stage, metres_per_unit)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(end)
    shot = UsdGeom.Xform.Define(stage, "/Shot")
    stage.SetDefaultPrim(shot.GetPrim())
    settings = stage.DefinePrim("/Shot/Settings", "FightShot")
    settings.CreateAttribute("fight:startFrame", Sdf.ValueTypeNames.Double, False,
                             Sdf.VariabilityUniform).Set(start)
    settings.CreateAttribute("fight:endFrame", Sdf.ValueTypeNames.Double, False,
                             Sdf.VariabilityUniform).Set(end)
    settings.CreateAttribute("fight:seed", Sdf.ValueTypeNames.Int, False,
                             Sdf.VariabilityUniform).Set(seed)
    scope = UsdGeom.Scope.Define(stage, "/Shot/Libraries")
    scope.CreateVisibilityAttr(UsdGeom.Tokens.invisible)
    for name in ("Energetic", "Tired", "Runner"):
        prim = stage.DefinePrim(f"/Shot/Libraries/{name}")
        prim.GetReferences().AddReference(str(libraries / f"{name.lower()}.usdc"))
    up = up_axis_rotation(up_axis)
    for fighter, ((x, z), heading, library, style) in fighters.items():
        root = UsdSkel.Root.Define(stage, fighter)
        root.GetPrim().ApplyAPI("FightAvatarAPI")
        root.GetPrim().CreateRelationship("fight:library").SetTargets(
            [Sdf.Path(f"/Shot/Libraries/{library}")])
        root.GetPrim().CreateRelationship("fight:style").SetTargets([Sdf.Path(f"/Styles/{style}")])
        root.GetPrim().CreateAttribute("fight:team", Sdf.ValueTypeNames.Token, False,
                                       Sdf.VariabilityUniform).Set(fighter.rsplit("/", 1)[-1])
        position = quat_apply(up, np.array([x, 0.0, z])) / metres_per_unit
        xform = UsdGeom.Xformable(root)
        xform.AddTranslateOp().Set(Gf.Vec3d(*position.tolist()))
        (xform.AddRotateYOp() if up_axis == "Y" else xform.AddRotateZOp()).Set(heading)
    if depth is not None:
        style = stage.OverridePrim("/Styles/GeneralBoxer")
        style.CreateAttribute("fight:depth", Sdf.ValueTypeNames.Int, False,
                              Sdf.VariabilityUniform).Set(depth)
    layer.Save()
    return path


def test_read_shot_gives_fighters_in_path_order_placed_in_metres(tmp_path, libraries):
    shot = author_shot(tmp_path / "shot.usda", libraries, "Z", 0.01, 24.0, 1001.0, 1100.0)
    setup = read_shot(shot)
    assert [f.path for f in setup.fighters] == ["/Shot/Blue", "/Shot/Red"]
    blue, red = setup.fighters
    assert red.position == pytest.approx((-0.55, 0.0), abs=1e-9)
    assert blue.position == pytest.approx((0.55, 0.0), abs=1e-9)
    # Z up: rotating +90 about Z turns the local forward (-Y, the core's +Z) toward +X
    assert red.heading == pytest.approx(np.pi / 2)
    assert blue.heading == pytest.approx(-np.pi / 2)
    assert (setup.start, setup.end, setup.frame_count, setup.fps) == (1001.0, 1100.0, 100, 24.0)
    assert setup.seed == 5 and setup.up_axis == "Z" and setup.metres_per_unit == 0.01
    assert set(setup.libraries) == {"/Shot/Libraries/Energetic", "/Shot/Libraries/Tired"}
    assert red.style.name == "GeneralBoxer" and red.team == "Red"
    assert len(setup.input_hash) == 64


def test_solve_writes_a_valid_animated_shot_and_the_json_summary(tmp_path, libraries, capsys):
    shot = author_shot(tmp_path / "shot.usda", libraries)
    before = shot.read_bytes()
    out = tmp_path / "out" / "shot_solved.usda"
    code = cli.main(["solve", str(shot), "-o", str(out), "--json"])  # physics on by default
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert set(summary["fighters"]) == {"/Shot/Red", "/Shot/Blue"}
    assert "solve: 1 s of" in captured.err
    assert shot.read_bytes() == before
    stage = Usd.Stage.Open(str(out))
    assert usd_validation_problems(stage) == []
    for fighter in ("/Shot/Red", "/Shot/Blue"):
        animation = UsdSkel.Animation(stage.GetPrimAtPath(f"{fighter}/Skeleton/FightAnimation"))
        assert len(animation.GetRotationsAttr().GetTimeSamples()) == 120
    layer = Sdf.Layer.FindOrOpen(str(out.parent / "solve.usda"))
    assert layer.customLayerData["usdfight"]["seed"] == 5


def test_same_shot_and_seed_give_identical_bytes(tmp_path, libraries):
    shot = author_shot(tmp_path / "shot.usda", libraries, end=60.0)
    outputs = []
    for name in ("a", "b"):
        out = tmp_path / name / "shot_solved.usda"
        assert cli.main(["solve", str(shot), "-o", str(out), "--quiet", "--no-physics"]) == 0
        outputs.append({p.name: p.read_bytes() for p in out.parent.iterdir()})
    assert outputs[0] == outputs[1]


@pytest.mark.parametrize("change,error,words", [
    ({"end": 1.0}, BadInput, "empty or reversed frame range"),
    ({"start": 50.0, "end": 10.0}, BadInput, "empty or reversed frame range"),
    ({"depth": 0}, SearchTooLarge, "/Styles/GeneralBoxer: fight:depth 0"),
    ({"depth": 40}, SearchTooLarge, "/Styles/GeneralBoxer: fight:depth 40"),
    ({"fighters": {"/Shot/Red": ((0.0, 0.0), 0.0, "Energetic", "GeneralBoxer"),
                   "/Shot/Blue": ((0.1, 0.0), 180.0, "Energetic", "GeneralBoxer")}},
     BadInput, "/Shot/Blue and /Shot/Red start 0.10 m apart"),
    ({"fighters": {"/Shot/Red": ((-1.0, 0.0), 90.0, "Energetic", "NoSuchStyle"),
                   "/Shot/Blue": ((1.0, 0.0), -90.0, "Energetic", "GeneralBoxer")}},
     MalformedStage, "/Shot/Red: fight:style targets /Styles/NoSuchStyle, which is not on"),
    ({"fighters": {"/Shot/Red": ((-1.0, 0.0), 90.0, "Missing", "GeneralBoxer"),
                   "/Shot/Blue": ((1.0, 0.0), -90.0, "Energetic", "GeneralBoxer")}},
     MalformedStage, "/Shot/Red: fight:library targets /Shot/Libraries/Missing"),
    ({"fighters": {"/Shot/Red": ((-1.0, 0.0), 90.0, "Runner", "GeneralBoxer"),
                   "/Shot/Blue": ((1.0, 0.0), -90.0, "Energetic", "GeneralBoxer")}},
     EmptyLibrary, "/Shot/Red: neither its library /Shot/Libraries/Runner"),
])
def test_bad_shots_stop_with_one_line_naming_the_prim_and_write_nothing(
        tmp_path, libraries, capsys, change, error, words):
    shot = author_shot(tmp_path / "shot.usda", libraries, **change)
    with pytest.raises(error, match=words.replace("(", r"\(").replace(".", r"\.")):
        read_shot(shot)
    out = tmp_path / "out" / "shot_solved.usda"
    assert cli.main(["solve", str(shot), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("usdfight: error: ") and words in err[-1]
    assert not out.parent.exists()


def test_output_over_an_input_layer_is_refused(tmp_path, libraries):
    shot = author_shot(tmp_path / "shot.usda", libraries)
    assert cli.main(["solve", str(shot), "-o", str(shot), "--quiet"]) == 2
    assert cli.main(["solve", str(shot), "-o", str(tmp_path / "x.txt"), "--quiet"]) == 2


def test_frames_and_seed_on_the_command_line_override_the_shot(tmp_path, libraries):
    shot = author_shot(tmp_path / "shot.usda", libraries)
    setup = read_shot(shot, frames=(11.0, 40.0), seed=99)
    assert (setup.start, setup.end, setup.seed) == (11.0, 40.0, 99)
    assert cli.main(["solve", str(shot), "-o", str(tmp_path / "o" / "s.usda"),
                     "--frames", "x:y"]) == 2


def test_a_z_up_centimetre_shot_at_24_fps_solves_fighters_of_full_size(tmp_path, libraries):
    shot = author_shot(tmp_path / "shot.usda", libraries, "Z", 0.01, 24.0, 1001.0, 1048.0)
    out = tmp_path / "out" / "shot_solved.usda"
    assert cli.main(["solve", str(shot), "-o", str(out), "--quiet", "--no-physics"]) == 0
    stage = Usd.Stage.Open(str(out))
    assert usd_validation_problems(stage) == []
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Shot/Red"))
    cache.Populate(root, Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Shot/Red/Skeleton")))
    world = np.array(query.ComputeJointWorldTransforms(UsdGeom.XformCache(1001)))[:, 3, :3]
    assert world[0] == pytest.approx([-55.0, 0.0, 87.0], abs=5.0)  # hips, centimetres, Z up
    assert 140.0 < world[:, 2].max() < 190.0  # the head is a head's height above the floor


COMMITTED_SHOTS = sorted(str(p.relative_to(REPO)) for p in (REPO / "stages").glob("*/*.usda")
                         if p.parent.name in ("demo", "scenarios"))


@pytest.mark.parametrize("shot", COMMITTED_SHOTS)
def test_committed_shots_read_with_their_units_and_validate(shot):
    path = REPO / shot
    wanted = {line.split("@")[1] for line in path.read_text().splitlines() if ".usdc@" in line}
    missing = [name for name in wanted if not (path.parent / name).is_file()]
    if missing:
        pytest.skip(f"sample libraries not generated yet: {', '.join(missing)}")
    setup = read_shot(path)
    assert len(setup.fighters) >= 2
    assert all(f.style.depth >= 1 for f in setup.fighters)
    stage = Usd.Stage.Open(str(path))
    assert usd_validation_problems(stage) == []
    if "film" in shot:
        assert (setup.up_axis, setup.metres_per_unit, setup.fps, setup.start) == (
            "Z", 0.01, 24.0, 1001.0)
    if "path" in shot:
        assert all(f.path_points is not None and len(f.path_points) == 5 for f in setup.fighters)


def test_solve_as_a_subprocess_reports_bad_input_in_one_line(tmp_path, libraries):
    import subprocess
    import sys

    shot = author_shot(tmp_path / "shot.usda", libraries, start=50.0, end=10.0)
    out = tmp_path / "out" / "shot_solved.usda"
    done = subprocess.run([sys.executable, "-m", "usdfight.cli", "solve", str(shot), "-o",
                           str(out), "--quiet"], check=False, capture_output=True, text=True,
                          cwd=REPO)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0
    assert "/Shot/Settings: fight:startFrame/fight:endFrame 50:10" in done.stderr
    assert not out.parent.exists()
