"""UsdSkel skeletons and animations: round trips through take files in any units and up axis."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import mocap_take
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

from usdfight.errors import BadInput, MalformedStage
from usdfight.motion.bvh import read_bvh
from usdfight.motion.rotations import quat_normalize
from usdfight.motion.skeleton import Clip, Skeleton
from usdfight.usd.skel import (
    author_animation,
    author_skeleton,
    joint_tokens,
    read_animation,
    write_take,
)

TOLERANCE_M = 1e-4  # 0.1 mm


def tiny_clip(frames: int = 30, seed: int = 3) -> Clip:
    """A 4-joint skeleton (one name not a USD identifier) moving through random poses."""
    skeleton = Skeleton(("Hips", "Spine", "mixamorig:Head", "LeftLeg"),
                        np.array([-1, 0, 1, 0]),
                        np.array([[0.0, 0.9, 0.0], [0.0, 0.3, 0.0], [0.0, 0.3, 0.05],
                                  [0.1, -0.45, 0.0]]))
    rng = np.random.default_rng(seed)
    lrot = quat_normalize(rng.normal(size=(frames, 4, 4)) * [0.3, 0.3, 0.3, 1.0]
                          + [0.0, 0.0, 0.0, 2.0])
    lpos = np.broadcast_to(skeleton.offsets, (frames, 4, 3)).copy()
    lpos[:, 0] = np.stack([np.linspace(0.0, 2.0, frames), 0.9 + 0.05 * np.sin(
        np.arange(frames)), np.linspace(1.0, -1.0, frames)], axis=-1)
    return Clip(skeleton, lrot, lpos, 30.0, "tiny")


def usdskel_world_positions_m(path, up_axis: str, metres_per_unit: float) -> np.ndarray:
    """``(F, J, 3)`` joint world positions UsdSkel itself computes, back in metres, Y up."""
    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache.Populate(root, Usd.TraverseInstanceProxies())
    skeleton = UsdSkel.Skeleton(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)))
    query = cache.GetSkelQuery(skeleton)
    xform_cache = UsdGeom.XformCache()
    out = []
    for time in range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1):
        xform_cache.SetTime(time)
        world = np.array(query.ComputeJointWorldTransforms(xform_cache))
        out.append(world[:, 3, :3])
    positions = np.array(out) * metres_per_unit
    if up_axis == "Z":  # stage (x, y, z) = core (x, -z, y)
        positions = np.stack([positions[..., 0], positions[..., 2], -positions[..., 1]], -1)
    return positions


@pytest.mark.parametrize("suffix,up_axis,metres_per_unit,fps,start", [
    (".usda", "Y", 1.0, 30.0, 0.0),
    (".usdc", "Z", 0.01, 24.0, 1001.0),
])
def test_take_round_trip_keeps_world_joint_positions_within_a_tenth_of_a_millimetre(
        tmp_path, suffix, up_axis, metres_per_unit, fps, start):
    clip = tiny_clip()
    clip.fps = fps
    path = write_take(tmp_path / f"take{suffix}", clip, up_axis, metres_per_unit, start)
    expected = clip.global_transforms()[1]

    back = read_animation(path)
    assert back.frame_count == clip.frame_count
    assert back.fps == pytest.approx(fps)
    assert back.meta["start_time_code"] == start
    assert back.skeleton.names == ("Hips", "Spine", "mixamorig_Head", "LeftLeg")
    np.testing.assert_allclose(back.global_transforms()[1], expected, atol=TOLERANCE_M)
    np.testing.assert_allclose(back.skeleton.offsets, clip.skeleton.offsets, atol=TOLERANCE_M)
    np.testing.assert_allclose(usdskel_world_positions_m(path, up_axis, metres_per_unit),
                               expected, atol=TOLERANCE_M)


def test_take_file_authors_stage_metadata_and_every_channel_on_every_frame(tmp_path):
    clip = tiny_clip(frames=5)
    clip.fps = 24.0
    path = write_take(tmp_path / "take.usda", clip, "Z", 0.01, 1001.0)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    assert stage.GetTimeCodesPerSecond() == 24.0 and stage.GetFramesPerSecond() == 24.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1001.0, 1005.0)
    assert stage.GetDefaultPrim().IsA(UsdSkel.Root)
    animation = UsdSkel.Animation(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Animation)))
    skeleton = UsdSkel.Skeleton(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)))
    assert list(animation.GetJointsAttr().Get()) == list(skeleton.GetJointsAttr().Get())
    for attr in (animation.GetTranslationsAttr(), animation.GetRotationsAttr(),
                 animation.GetScalesAttr()):
        assert attr.GetTimeSamples() == [1001.0, 1002.0, 1003.0, 1004.0, 1005.0]
    assert len(skeleton.GetRestTransformsAttr().Get()) == 4


def test_writing_the_same_take_twice_gives_identical_bytes(tmp_path):
    clip = tiny_clip(frames=8)
    for suffix in (".usda", ".usdc"):
        a = write_take(tmp_path / f"a{suffix}", clip).read_bytes()
        b = write_take(tmp_path / f"b{suffix}", clip).read_bytes()
        assert a == b


def test_a_placed_skel_root_is_folded_into_the_read_motion(tmp_path):
    clip = tiny_clip(frames=6)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdSkel.Root.Define(stage, "/Fighter")
    UsdGeom.Xformable(root).AddTranslateOp().Set(Gf.Vec3d(3.0, 0.0, -2.0))
    UsdGeom.Xformable(root).AddRotateYOp().Set(90.0)
    skeleton = author_skeleton(stage, "/Fighter/Skeleton", clip.skeleton)
    animation = author_animation(stage, "/Fighter/Skeleton/Anim", clip.skeleton, clip.lrot,
                                 clip.lpos, np.arange(6.0))
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets(
        [animation.GetPath()])
    path = tmp_path / "placed.usda"
    stage.GetRootLayer().Export(str(path))
    back = read_animation(path, "/Fighter/Skeleton/Anim")
    expected = clip.global_transforms()[1]
    # rotate 90 degrees about +Y: (x, y, z) -> (z, y, -x), then translate
    turned = np.stack([expected[..., 2], expected[..., 1], -expected[..., 0]], -1) + [3, 0, -2]
    np.testing.assert_allclose(back.global_transforms()[1], turned, atol=TOLERANCE_M)


def test_real_capture_survives_a_centimetre_z_up_take(tmp_path):
    clip = read_bvh(mocap_take("14_01")).slice(0, 40)
    path = write_take(tmp_path / "cmu.usdc", clip, "Z", 0.01, 1001.0)
    back = read_animation(path)
    assert back.skeleton.joint_count == clip.skeleton.joint_count
    np.testing.assert_allclose(back.global_transforms()[1], clip.global_transforms()[1],
                               atol=TOLERANCE_M)
    np.testing.assert_allclose(usdskel_world_positions_m(path, "Z", 0.01),
                               clip.global_transforms()[1], atol=TOLERANCE_M)


def test_joint_tokens_are_unique_valid_paths():
    skeleton = Skeleton(("a:b", "a.b", "c"), np.array([-1, 0, 1]), np.zeros((3, 3)))
    assert joint_tokens(skeleton) == ["a_b", "a_b/a_b_1", "a_b/a_b_1/c"]


def test_reading_a_stage_without_animation_names_the_file(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    UsdSkel.Root.Define(stage, "/Empty")
    path = tmp_path / "empty.usda"
    stage.GetRootLayer().Export(str(path))
    with pytest.raises(BadInput, match="empty.usda: the stage holds no SkelAnimation"):
        read_animation(path)
    with pytest.raises(BadInput, match="no SkelAnimation at /Empty/Anim"):
        read_animation(path, "/Empty/Anim")


def test_an_animation_with_no_skeleton_is_malformed(tmp_path):
    clip = tiny_clip(frames=2)
    stage = Usd.Stage.CreateInMemory()
    author_animation(stage, "/Anim", clip.skeleton, clip.lrot, clip.lpos, np.arange(2.0))
    path = tmp_path / "orphan.usda"
    stage.GetRootLayer().Export(str(path))
    with pytest.raises(MalformedStage, match="no Skeleton binds SkelAnimation /Anim"):
        read_animation(path)


def test_a_mis_shaped_animation_is_refused():
    clip = tiny_clip(frames=3)
    stage = Usd.Stage.CreateInMemory()
    with pytest.raises(BadInput, match="do not match 4 time codes"):
        author_animation(stage, "/Anim", clip.skeleton, clip.lrot, clip.lpos, np.arange(4.0))
    assert not stage.GetPrimAtPath(Sdf.Path("/Anim"))


def test_animation_authored_with_its_placement_composes_to_the_given_world_motion(tmp_path):
    clip = tiny_clip(frames=6)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdSkel.Root.Define(stage, "/Fighter")
    UsdGeom.Xformable(root).AddTranslateOp().Set(Gf.Vec3d(300.0, -50.0, 0.0))
    UsdGeom.Xformable(root).AddRotateZOp().Set(30.0)
    skeleton = author_skeleton(stage, "/Fighter/Skeleton", clip.skeleton, "Z", 0.01)
    placement = UsdGeom.Xformable(skeleton.GetPrim()).ComputeLocalToWorldTransform(0)
    animation = author_animation(stage, "/Fighter/Skeleton/Anim", clip.skeleton, clip.lrot,
                                 clip.lpos, np.arange(6.0), "Z", 0.01, placement)
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets(
        [animation.GetPath()])
    path = tmp_path / "placed.usda"
    stage.GetRootLayer().Export(str(path))
    back = read_animation(path)
    np.testing.assert_allclose(back.global_transforms()[1], clip.global_transforms()[1],
                               atol=TOLERANCE_M)


def test_a_take_referenced_into_a_z_up_centimetre_shot_reads_in_its_own_units(tmp_path):
    clip = tiny_clip(frames=10)
    write_take(tmp_path / "take.usdc", clip)  # metres, Y up, 30 fps
    stage = Usd.Stage.CreateNew(str(tmp_path / "shot.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(24.0)
    holder = stage.DefinePrim("/Shot/Take")
    holder.GetReferences().AddReference("./take.usdc")
    stage.GetRootLayer().Save()
    back = read_animation(tmp_path / "shot.usda", "/Shot/Take/Animation")
    assert back.frame_count == 10
    assert back.fps == pytest.approx(30.0)
    np.testing.assert_allclose(back.global_transforms()[1], clip.global_transforms()[1],
                               atol=TOLERANCE_M)
