"""BVH reading and writing, and forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import mocap_take

from usdfight.errors import MalformedBvh
from usdfight.motion.bvh import read_bvh, write_bvh
from usdfight.motion.rotations import quat_apply, quat_from_euler, quat_mul
from usdfight.motion.skeleton import Clip, Skeleton

TINY = """HIERARCHY
ROOT Hips
{
	OFFSET 0 0 0
	CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
	JOINT Chest
	{
		OFFSET 0 30 0
		CHANNELS 3 Zrotation Xrotation Yrotation
		End Site
		{
			OFFSET 0 10 0
		}
	}
	JOINT Leg
	{
		OFFSET 10 -90 0
		CHANNELS 3 Xrotation Yrotation Zrotation
		End Site
		{
			OFFSET 0 -10 0
		}
	}
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 100 0 0 0 0 0 0 0 0 0 0
1 100 0 90 0 0 0 0 0 0 0 0
2 100 0 90 0 0 0 45 0 10 20 30
"""


def _tiny(tmp_path):
    path = tmp_path / "tiny.bvh"
    path.write_text(TINY)
    return path


def test_reads_hierarchy_channels_and_converts_centimetres(tmp_path):
    clip = read_bvh(_tiny(tmp_path))
    assert clip.skeleton.names == ("Hips", "Chest", "Leg")
    assert clip.fps == pytest.approx(30.0)
    assert clip.meta["units_to_metres"] == pytest.approx(0.01)
    _, gpos = clip.global_transforms()
    assert gpos[0, 1] == pytest.approx([0.0, 1.3, 0.0])
    # A 90 degree turn about Z takes the chest (0, 0.3, 0) above the hips to -x.
    assert gpos[1, 1] == pytest.approx([0.01 - 0.3, 1.0, 0.0], abs=1e-9)


def test_written_bvh_reads_back_to_same_world_positions(tmp_path):
    clip = read_bvh(_tiny(tmp_path))
    out = tmp_path / "out.bvh"
    write_bvh(out, clip)
    again = read_bvh(out)
    assert np.abs(again.global_transforms()[1] - clip.global_transforms()[1]).max() < 1e-5


def test_real_take_round_trips_within_a_hundredth_of_a_millimetre(tmp_path):
    clip = read_bvh(mocap_take("14_01"))
    assert clip.skeleton.joint_count == 21 and clip.fps == 60.0
    out = tmp_path / "rt.bvh"
    write_bvh(out, clip.slice(0, 300))
    again = read_bvh(out)
    error = np.abs(again.global_transforms()[1] - clip.slice(0, 300).global_transforms()[1])
    assert error.max() < 1e-5


@pytest.mark.parametrize("mutate, message", [
    (lambda t: t[: t.index("MOTION")], "no MOTION"),
    (lambda t: t.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), "4 channels"),
    (lambda t: t.replace("1 100 0 90", "1 100 0 nan"), "NaN"),
    (lambda t: t.replace("Frames: 3", "Frames: 5"), "truncated"),
    (lambda t: t.replace("Frames: 3", "Frames: 0"), "0 frames"),
    (lambda t: t.replace("Xrotation Yrotation Zrotation", "Xrotation Yrotation Wrotation"),
     "unknown channel"),
    (lambda t: t.replace("2 100 0 90 0 0 0 45 0 10 20 30", "2 100 0 90 0 0 0 45 0 10 20"),
     "11 values"),
])
def test_malformed_files_name_the_line(tmp_path, mutate, message):
    path = tmp_path / "bad.bvh"
    path.write_text(mutate(TINY))
    with pytest.raises(MalformedBvh) as caught:
        read_bvh(path)
    text = str(caught.value)
    assert str(path) in text and message in text
    assert "\n" not in text


def test_quaternion_product_composes_rotations():
    a = quat_from_euler(np.array([0.0, 0.0, 90.0]), "XYZ")
    b = quat_from_euler(np.array([90.0, 0.0, 0.0]), "XYZ")
    v = np.array([0.0, 1.0, 0.0])
    assert quat_apply(quat_mul(a, b), v) == pytest.approx(quat_apply(a, quat_apply(b, v)))


def test_clip_slice_keeps_skeleton_and_rate():
    skeleton = Skeleton(("root",), np.array([-1]), np.zeros((1, 3)))
    clip = Clip(skeleton, np.tile([0, 0, 0, 1.0], (10, 1, 1)), np.zeros((10, 1, 3)), 24.0)
    part = clip.slice(2, 5)
    assert part.frame_count == 3 and part.fps == 24.0 and part.skeleton is skeleton


def test_a_repeated_rotation_axis_is_refused_with_the_line(tmp_path):
    path = tmp_path / "bad.bvh"
    path.write_text(TINY.replace("Zrotation Xrotation Yrotation\n\t\tEnd",
                                 "Zrotation Xrotation Xrotation\n\t\tEnd"))
    with pytest.raises(MalformedBvh, match=r"bad.bvh:\d+: joint 'Chest' needs one each"):
        read_bvh(path)
