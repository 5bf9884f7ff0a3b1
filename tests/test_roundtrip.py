"""Round-trips of a solved shot through ingest (UsdSkel input), BVH export and flattening.

The committed demo shot is solved over 90 frames once per module; every reader must give back
the joint world positions UsdSkel itself computes from the composed result, within 0.1 mm.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from conftest import REPO
from pxr import Sdf, Tf, Usd, UsdGeom, UsdSkel

from usdfight import cli
from usdfight.motion.bvh import read_bvh
from usdfight.usd.export import bvh_file_name
from usdfight.usd.skel import read_animation
from usdfight.usd.solved import to_core_points
from usdfight.usd.validate import usd_validation_problems

TOLERANCE_M = 1e-4
SHOT = REPO / "stages" / "demo" / "shot.usda"
FIGHTERS = ("/Shot/Blue", "/Shot/Red")


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("solved") / "shot_solved.usda"
    assert cli.main(["solve", str(SHOT), "-o", str(out), "--frames", "1:90", "--quiet"]) == 0
    return out


def usdskel_world_positions(path, fighter: str) -> tuple[np.ndarray, list[str]]:
    """``(F, J, 3)`` joint world positions (metres, Y up) as UsdSkel computes them."""
    stage = Usd.Stage.Open(str(path))
    up_axis, metres = str(UsdGeom.GetStageUpAxis(stage)), UsdGeom.GetStageMetersPerUnit(stage)
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath(fighter))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    skeleton = next(p for p in Usd.PrimRange(root.GetPrim()) if p.IsA(UsdSkel.Skeleton)
                    and UsdSkel.BindingAPI(p).GetAnimationSourceRel().GetTargets())
    query = cache.GetSkelQuery(UsdSkel.Skeleton(skeleton))
    times = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 0.5)
    world = np.stack([np.array(query.ComputeJointWorldTransforms(
        UsdGeom.XformCache(Usd.TimeCode(t))), dtype=float).reshape(-1, 4, 4)[:, 3, :3]
        for t in times])
    tokens = [str(t) for t in query.GetJointOrder()]
    return to_core_points(world, up_axis, metres), tokens


def animation_path(path, fighter: str) -> str:
    stage = Usd.Stage.Open(str(path))
    for prim in Usd.PrimRange(stage.GetPrimAtPath(fighter)):
        if prim.IsA(UsdSkel.Animation):
            return str(prim.GetPath())
    raise AssertionError(f"no SkelAnimation under {fighter}")


@pytest.mark.parametrize("fighter", FIGHTERS)
def test_usdskel_reader_gives_the_composed_joint_world_positions(solved, fighter):
    expected, _ = usdskel_world_positions(solved, fighter)
    clip = read_animation(solved, animation_path(solved, fighter))
    assert np.max(np.abs(clip.global_transforms()[1] - expected)) < TOLERANCE_M


def test_ingest_of_the_solved_result_keeps_joint_world_positions(solved, tmp_path):
    library = tmp_path / "red.usdc"
    fighter = "/Shot/Red"
    assert cli.main(["ingest", str(solved), "--performer", "red", "--animation",
                     animation_path(solved, fighter), "-o", str(library), "--quiet"]) == 0
    expected, _ = usdskel_world_positions(solved, fighter)
    stage = Usd.Stage.Open(str(library))
    capture = next(str(p.GetPath()) for p in stage.Traverse() if p.IsA(UsdSkel.Animation))
    got = read_animation(library, capture).global_transforms()[1]
    assert got.shape == expected.shape
    assert np.max(np.abs(got - expected)) < TOLERANCE_M


def test_bvh_export_reads_back_the_same_motion_with_valid_names(solved, tmp_path):
    folder = tmp_path / "bvh"
    assert cli.main(["export", str(solved), "--bvh", str(folder), "--quiet"]) == 0
    assert sorted(p.name for p in folder.iterdir()) == sorted(bvh_file_name(f) for f in FIGHTERS)
    for fighter in FIGHTERS:
        text = (folder / bvh_file_name(fighter)).read_text()
        assert "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation" in text
        assert text.count("CHANNELS 6") == 1  # only the root moves: MotionBuilder's layout
        clip = read_bvh(folder / bvh_file_name(fighter))
        assert clip.meta["units_to_metres"] == 0.01 and clip.fps == 60.0
        assert all(Tf.IsValidIdentifier(name) for name in clip.skeleton.names)
        expected, _ = usdskel_world_positions(solved, fighter)
        assert np.max(np.abs(clip.global_transforms()[1] - expected)) < TOLERANCE_M


def test_flattened_export_is_one_self_contained_valid_file(solved, tmp_path):
    flat = tmp_path / "flat.usdc"
    assert cli.main(["export", str(solved), "--flatten", str(flat), "--quiet"]) == 0
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copyfile(flat, alone / "flat.usdc")  # nothing beside it to resolve
    layer = Sdf.Layer.FindOrOpen(str(alone / "flat.usdc"))
    assert list(layer.subLayerPaths) == [] and list(layer.GetCompositionAssetDependencies()) == []
    for key in ("startTimeCode", "endTimeCode", "timeCodesPerSecond", "upAxis",
                "metersPerUnit"):
        assert layer.pseudoRoot.HasInfo(key), key
    stage = Usd.Stage.Open(layer)
    assert [p for p in usd_validation_problems(stage)] == []
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1.0, 90.0)
    for fighter in FIGHTERS:
        expected, tokens = usdskel_world_positions(solved, fighter)
        got, flat_tokens = usdskel_world_positions(alone / "flat.usdc", fighter)
        assert flat_tokens == tokens
        assert all(Tf.IsValidIdentifier(part) for token in tokens for part in token.split("/"))
        assert np.max(np.abs(got - expected)) < TOLERANCE_M


def test_root_layer_of_the_solved_shot_authors_the_time_codes(solved):
    layer = Sdf.Layer.FindOrOpen(str(solved))
    assert layer.HasStartTimeCode() and layer.HasEndTimeCode()
    assert layer.HasTimeCodesPerSecond() and layer.HasFramesPerSecond()
    assert (layer.startTimeCode, layer.endTimeCode, layer.timeCodesPerSecond) == (1.0, 90.0, 60.0)


def test_export_never_writes_over_the_solved_layers(solved, capsys):
    before = solved.read_bytes()
    assert cli.main(["export", str(solved), "--flatten", str(solved), "--quiet"]) == 2
    assert "overwrite" in capsys.readouterr().err
    assert solved.read_bytes() == before
