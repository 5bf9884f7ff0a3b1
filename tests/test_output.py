"""The solved-shot writer: DESIGN.md's output layout, UsdSkel evaluation, validation, bytes."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

from usdfight.analysis.joints import detect_joints
from usdfight.motion.rotations import quat_apply, quat_from_euler, quat_from_yaw, quat_mul
from usdfight.motion.skeleton import fk
from usdfight.records import (
    BoutResult,
    Event,
    FighterMotion,
    FighterRig,
    FighterSummary,
    Launch,
    ShotSetup,
)
from usdfight.synth.body import sample_skeleton
from usdfight.usd.output import provenance_command, write_result
from usdfight.usd.skel import up_axis_rotation
from usdfight.usd.solved import _read_events as read_events
from usdfight.usd.validate import usd_validation_problems, validate_stage

TOLERANCE_M = 1e-4
FIGHTERS = {"/Shot/Red": ((-0.6, 0.0), np.pi / 2), "/Shot/Blue": ((0.6, 0.0), -np.pi / 2)}


def swinging_motion(fighter: str, frames: int, fps: float) -> FighterMotion:
    """The sample skeleton swaying its spine and arms while stepping toward +heading."""
    skeleton = sample_skeleton()
    (x, z), heading = FIGHTERS[fighter]
    t = np.arange(frames) / fps
    euler = np.zeros((frames, skeleton.joint_count, 3))
    euler[:, 1:, 0] = 20.0 * np.sin(2.0 * np.pi * 0.7 * t)[:, None]
    euler[:, 1:, 2] = 10.0 * np.cos(2.0 * np.pi * 1.3 * t)[:, None]
    lrot = quat_from_euler(euler, "ZXY")
    lrot[:, 0] = quat_mul(quat_from_yaw(heading), lrot[:, 0])
    lpos = np.broadcast_to(skeleton.offsets, (frames, skeleton.joint_count, 3)).copy()
    step = 0.3 * t
    lpos[:, 0] = np.stack([x + step * np.sin(heading), np.full(frames, 0.95),
                           z + step * np.cos(heading)], axis=-1)
    return FighterMotion(fighter, skeleton, detect_joints(skeleton), lrot, lpos, team=fighter,
                         launches=[Launch(0, "a0001", "/Libraries/energetic")],
                         summary=FighterSummary(
                             actions_by_kind={"attack": 1, "transition": 2},
                             short_range_attacks=1, long_range_attacks=0, attacks_thrown=1,
                             attacks_landed=1, attacks_blocked=0, attacks_dodged=0,
                             attacks_missed=0, blocks_made=0, dodges_made=0, defenses_made=0,
                             knockdowns=0, damage_given=1.25, damage_taken=0.0,
                             median_distance_m=0.9, checkpoints_passed=0, caught_at=None))


def author_shot(path, up_axis: str, metres_per_unit: float, fps: float, start: float,
                end: float) -> dict[str, FighterRig]:
    """A shot with two placed, skeleton-less fighters; returns their rigs."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, up_axis)
    UsdGeom.SetStageMetersPerUnit(stage, metres_per_unit)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(end)
    shot = UsdGeom.Xform.Define(stage, "/Shot")
    stage.SetDefaultPrim(shot.GetPrim())
    up = up_axis_rotation(up_axis)
    rigs = {}
    for fighter, ((x, z), heading) in FIGHTERS.items():
        root = UsdSkel.Root.Define(stage, fighter)
        position = quat_apply(up, np.array([x, 0.0, z])) / metres_per_unit
        xform = UsdGeom.Xformable(root)
        xform.AddTranslateOp().Set(Gf.Vec3d(*position.tolist()))
        xform.AddRotateYOp().Set(float(np.degrees(heading))) if up_axis == "Y" else \
            xform.AddRotateZOp().Set(float(np.degrees(heading)))
        matrix = np.array(xform.ComputeLocalToWorldTransform(start), dtype=float)
        rigs[fighter] = FighterRig(fighter, "", (), matrix, matrix.copy())
    stage.GetRootLayer().Save()
    return rigs


def solve_into(folder, up_axis="Y", metres_per_unit=1.0, fps=30.0, start=1.0, frames=24,
               defenses=()):
    """Write the two swinging fighters' solve; ``defenses`` are events added to its launch
    and hit."""
    shot_path = folder / "shot.usda"
    end = start + frames - 1
    rigs = author_shot(shot_path, up_axis, metres_per_unit, fps, start, end)
    setup = ShotSetup(path=str(shot_path), fighters=[], libraries={}, styles={}, start=start,
                      end=end, time_codes_per_second=fps, frames_per_second=fps, up_axis=up_axis,
                      metres_per_unit=metres_per_unit, seed=7, default_prim="Shot", rigs=rigs)
    motions = [swinging_motion(f, frames, fps) for f in FIGHTERS]
    events = [Event(0.2, "launch", "/Shot/Red", "/Shot/Blue", "a0001"),
              Event(0.5, "hit", "/Shot/Red", "/Shot/Blue", "a0001", 3.5, (0.1, 1.5, 0.0),
                    (4.0, 0.0, 0.0)), *defenses]
    result = BoutResult(motions, events, fps, {"decisions": 4, "cpu_seconds": 0.123})
    out = folder / "out" / "shot_solved.usda"
    written = write_result(out, shot_path, setup, result,
                           {"command": ["solve", "shot.usda", "-o", "out/shot_solved.usda", "--quiet",
                                        "--seed", "7"], "input_hash": "abc", "seed": 7})
    return out, shot_path, motions, written


def usdskel_joint_world_m(stage, skeleton_path, time, up_axis, metres_per_unit):
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath(skeleton_path).GetParent())
    cache.Populate(root, Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton_path)))
    xform_cache = UsdGeom.XformCache(time)
    world = np.array(query.ComputeJointWorldTransforms(xform_cache))[:, 3, :3]
    down = up_axis_rotation(up_axis) * np.array([-1.0, -1.0, -1.0, 1.0])
    return quat_apply(down, world * metres_per_unit), cache, root


@pytest.mark.parametrize("up_axis,metres_per_unit,fps,start", [
    ("Y", 1.0, 30.0, 1.0), ("Z", 0.01, 24.0, 1001.0)])
def test_solved_shot_composes_to_the_solved_world_motion_in_the_shots_units(
        tmp_path, up_axis, metres_per_unit, fps, start):
    out, _, motions, _ = solve_into(tmp_path, up_axis, metres_per_unit, fps, start)
    stage = Usd.Stage.Open(str(out))
    assert UsdGeom.GetStageUpAxis(stage) == up_axis
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(metres_per_unit)
    assert stage.GetTimeCodesPerSecond() == fps
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (start, start + 23)
    for motion in motions:
        expected = fk(motion.lrot, motion.lpos, motion.skeleton.parents)[1]
        for frame in (0, 11, 23):
            got, _, _ = usdskel_joint_world_m(stage, f"{motion.fighter}/Skeleton",
                                              start + frame, up_axis, metres_per_unit)
            np.testing.assert_allclose(got, expected[frame], atol=TOLERANCE_M)


def test_solved_shot_passes_usd_validation_and_skins_the_proxy_bodies(tmp_path):
    out, _, _, _ = solve_into(tmp_path, "Z", 0.01, 24.0, 1001.0)
    stage = Usd.Stage.Open(str(out))
    assert usd_validation_problems(stage) == []
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Shot/Red"))
    cache.Populate(root, Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Shot/Red/Skeleton")))
    bindings = cache.ComputeSkelBindings(root, Usd.TraverseInstanceProxies())
    skinning = bindings[0].GetSkinningTargets()[0]
    assert skinning.GetPrim().GetPath() == Sdf.Path("/Shot/Red/FightProxy")
    rest = np.array(UsdGeom.Mesh(skinning.GetPrim()).GetPointsAttr().Get())
    points = UsdGeom.Mesh(skinning.GetPrim()).GetPointsAttr().Get()
    assert skinning.ComputeSkinnedPoints(query.ComputeSkinningTransforms(1010), points, 1010)
    skinned = np.array(points)
    assert skinned.shape == rest.shape
    assert np.abs(skinned - rest).max() > 1.0  # centimetres: the body moved off its rest pose


def test_output_files_follow_the_design_layout(tmp_path):
    out, _shot_path, _, written = solve_into(tmp_path)
    names = sorted(p.name for p in written)
    assert names == ["events.usda", "fighter_Shot_Blue.usdc", "fighter_Shot_Red.usdc",
                     "shot_solved.usda", "solve.usda"]
    top = Sdf.Layer.FindOrOpen(str(out))
    assert list(top.subLayerPaths) == ["./solve.usda", "../shot.usda"]
    assert top.defaultPrim == "Shot"
    solve = Sdf.Layer.FindOrOpen(str(out.parent / "solve.usda"))
    assert list(solve.subLayerPaths) == ["./fighter_Shot_Red.usdc", "./fighter_Shot_Blue.usdc",
                                         "./events.usda"]
    data = solve.customLayerData["usdfight"]
    assert list(data["command"]) == ["solve", "shot.usda", "--seed", "7"]
    assert data["seed"] == 7 and data["inputHash"] == "abc"
    assert "cpu_seconds" not in data["stats"] and data["stats"]["decisions"] == 4
    assert data["summary"]["/Shot/Red"]["actions_by_kind"]["attack"] == 1
    assert data["summary"]["/Shot/Red"]["damage_given"] == 1.25
    red = Sdf.Layer.FindOrOpen(str(out.parent / "fighter_Shot_Red.usdc"))
    assert red.GetPrimAtPath("/Shot").specifier == Sdf.SpecifierOver
    assert red.GetPrimAtPath("/Shot/Red").specifier == Sdf.SpecifierOver
    assert red.GetPrimAtPath("/Shot/Red/Skeleton").typeName == "Skeleton"
    stage = Usd.Stage.Open(str(out))
    animation = UsdSkel.Animation(stage.GetPrimAtPath("/Shot/Red/Skeleton/FightAnimation"))
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/Shot/Red/Skeleton"))
    assert list(animation.GetJointsAttr().Get()) == list(skeleton.GetJointsAttr().Get())
    for attr in (animation.GetTranslationsAttr(), animation.GetRotationsAttr(),
                 animation.GetScalesAttr()):
        assert len(attr.GetTimeSamples()) == 24
    events = [p for p in stage.Traverse() if p.GetTypeName() == "FightEvent"]
    assert [p.GetName() for p in events] == ["launch_0001", "hit_0002"]
    hit = events[1]
    assert hit.GetAttribute("fight:time").Get() == pytest.approx(1.0 + 0.5 * 30.0)
    assert hit.GetRelationship("fight:target").GetTargets() == [Sdf.Path("/Shot/Blue")]
    assert hit.GetAttribute("fight:damage").Get() == pytest.approx(3.5)


def test_blocks_dodges_and_misses_are_written_valid_and_read_back(tmp_path):
    defenses = (Event(0.4, "block", "/Shot/Blue", "/Shot/Red", "a0002", 1.5, attack="a0001",
                      effectiveness=0.7),
                Event(0.6, "dodge", "/Shot/Blue", "/Shot/Red", "a0003", attack="a0001",
                      effectiveness=1.0),
                Event(0.7, "miss", "/Shot/Red", "/Shot/Blue", "a0001", 0.0, (0.2, 1.4, 0.3),
                      (5.0, 0.0, 0.0)))
    out, _, _, _ = solve_into(tmp_path, "Z", 0.01, 24.0, 1001.0, defenses=defenses)
    stage = Usd.Stage.Open(str(out))
    assert validate_stage(stage) == []
    events = read_events(stage, 1001.0, 24.0, "Z", 0.01)
    assert [(e.kind, e.actor, e.target, e.action) for e in events[1:]] == [
        ("block", "/Shot/Blue", "/Shot/Red", "a0002"), ("hit", "/Shot/Red", "/Shot/Blue", "a0001"),
        ("dodge", "/Shot/Blue", "/Shot/Red", "a0003"), ("miss", "/Shot/Red", "/Shot/Blue", "a0001")]
    # A block and a dodge name the attack they stopped and how much of it.
    assert [(e.attack, e.effectiveness) for e in events[1:] if e.kind in ("block", "dodge")] == [
        ("a0001", pytest.approx(0.7)), ("a0001", 1.0)]
    miss = events[-1]
    assert miss.time == pytest.approx(0.7) and miss.damage == 0.0
    np.testing.assert_allclose(miss.point, (0.2, 1.4, 0.3), atol=1e-6)
    np.testing.assert_allclose(miss.velocity, (5.0, 0.0, 0.0), atol=1e-5)


def test_same_result_gives_identical_bytes_and_leaves_the_shot_untouched(tmp_path):
    first = tmp_path / "a"
    second = tmp_path / "b"
    first.mkdir()
    second.mkdir()
    out_a, shot_a, _, written_a = solve_into(first)
    shot_bytes = shot_a.read_bytes()
    _out_b, _, _, written_b = solve_into(second)
    for a, b in zip(written_a, written_b):
        assert a.name == b.name
        assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()
    assert shot_a.read_bytes() == shot_bytes
    assert not [p for p in out_a.parent.iterdir() if ".part" in p.name]


def test_provenance_drops_the_output_and_execution_only_flags():
    argv = ["solve", "shot.usda", "-o", "out/x.usda", "--workers", "4", "--quiet",
            "--scheduler=tcp://h:1", "--seed", "3", "--json"]
    assert provenance_command(argv) == ["solve", "shot.usda", "--seed", "3", "--json"]


@pytest.mark.parametrize("joints_match", [True, False])
def test_a_fighter_with_its_own_skeleton_is_animated_in_place_or_beside_it(tmp_path, joints_match):
    from usdfight.usd.output import fighter_layer
    from usdfight.usd.skel import author_skeleton, joint_tokens

    motion = swinging_motion("/Shot/Red", 12, 30.0)
    shot_path = tmp_path / "shot.usda"
    stage = Usd.Stage.CreateNew(str(shot_path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(30.0)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Shot").GetPrim())
    root = UsdSkel.Root.Define(stage, "/Shot/Red")
    UsdGeom.Xformable(root).AddTranslateOp().Set(Gf.Vec3d(-0.6, 0.0, 0.0))
    skeleton = motion.skeleton
    if not joints_match:
        from usdfight.motion.skeleton import Skeleton
        skeleton = Skeleton(skeleton.names[:3], skeleton.parents[:3], skeleton.offsets[:3])
    author_skeleton(stage, "/Shot/Red/Skeleton", skeleton)
    stage.GetRootLayer().Save()
    matrix = np.array(UsdGeom.Xformable(root).ComputeLocalToWorldTransform(1.0))
    rig = FighterRig("/Shot/Red", "/Shot/Red/Skeleton", tuple(joint_tokens(skeleton)), matrix,
                     matrix.copy())
    setup = ShotSetup(path=str(shot_path), fighters=[], libraries={}, styles={}, start=1.0,
                      end=12.0, time_codes_per_second=30.0, frames_per_second=30.0,
                      up_axis="Y", metres_per_unit=1.0, seed=0, default_prim="Shot",
                      rigs={"/Shot/Red": rig})
    layer = fighter_layer(setup, motion)
    expected_path = "/Shot/Red/Skeleton" if joints_match else "/Shot/Red/FightSkeleton"
    spec = layer.GetPrimAtPath(expected_path)
    assert spec.specifier == (Sdf.SpecifierOver if joints_match else Sdf.SpecifierDef)
    layer.Export(str(tmp_path / "red.usda"))
    top = Sdf.Layer.CreateNew(str(tmp_path / "top.usda"))
    top.subLayerPaths = ["./red.usda", "./shot.usda"]
    top.timeCodesPerSecond = 30.0
    top.Save()
    composed = Usd.Stage.Open(str(tmp_path / "top.usda"))
    got, _, _ = usdskel_joint_world_m(composed, expected_path, 5.0, "Y", 1.0)
    expected = fk(motion.lrot, motion.lpos, motion.skeleton.parents)[1][4]
    np.testing.assert_allclose(got, expected, atol=TOLERANCE_M)
