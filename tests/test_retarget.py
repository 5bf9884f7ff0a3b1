"""Retargeting capture onto production rigs (issue 17): joint matching on five namings, T
against A rest poses, joint frames, feet and the floor, extra joints at rest, body size."""

from __future__ import annotations

import numpy as np
import pytest

from usdfight.errors import BadInput
from usdfight.motion.joint_match import CORE_ROLES, match_joints
from usdfight.motion.retarget import (
    foot_slide,
    neutral_skeleton,
    planted_frames,
    retarget_library,
    retarget_motion,
    rig_transforms,
)
from usdfight.motion.rotations import quat_from_euler
from usdfight.motion.skeleton import fk
from usdfight.synth.body import sample_skeleton
from usdfight.synth.character import NAMINGS, character_skeleton, role_names


def _capture_motion(frames: int = 90) -> tuple[np.ndarray, np.ndarray]:
    """A made-up capture on the sample skeleton: arms swinging, knees bending, hips walking."""
    skeleton = sample_skeleton()
    t = np.linspace(0.0, 1.5, frames)
    angles = np.zeros((frames, skeleton.joint_count, 3))
    for name, axis, amplitude in (("LeftArm", 2, -70.0), ("RightArm", 2, 60.0),
                                  ("LeftForeArm", 1, 80.0), ("RightForeArm", 1, -45.0),
                                  ("LeftUpLeg", 0, -35.0), ("LeftLeg", 0, 50.0),
                                  ("RightUpLeg", 0, 25.0), ("Spine1", 1, 20.0),
                                  ("Head", 0, 15.0)):
        angles[:, skeleton.index(name), axis] = amplitude * np.sin(2.0 * np.pi * t)
    lrot = quat_from_euler(angles, "XYZ")
    lpos = np.broadcast_to(skeleton.offsets, (frames, skeleton.joint_count, 3)).copy()
    lpos[:, 0] = np.stack([0.3 * t, 0.95 + 0.02 * np.sin(6 * t), 0.5 * t], axis=-1)
    return lrot, lpos


@pytest.mark.parametrize("naming", NAMINGS)
def test_core_joints_match_on_five_naming_conventions(naming):
    source = sample_skeleton()
    rig = character_skeleton(naming, 1.8, "A")
    match = match_joints(source, rig.skeleton)
    expected = role_names(naming)
    right = [role for role in CORE_ROLES
             if rig.skeleton.names[match.target_roles[role]] == expected[role]
             and match.source_of[match.target_roles[role]] == match.source_roles[role]]
    assert len(right) >= 0.95 * len(CORE_ROLES), sorted(set(CORE_ROLES) - set(right))


def test_mixamo_colon_spelling_and_cmu_asf_capture_names_match_too():
    capture = character_skeleton("cmu_asf", 1.75, "T")
    rig = character_skeleton("mixamo", 1.9, "T", colon=True)
    match = match_joints(neutral_skeleton(capture.skeleton, capture.rest_lrot), rig.skeleton)
    pairs = dict(match.pairs)
    assert pairs["lradius"] == "mixamorig:LeftForeArm"
    assert pairs["rfemur"] == "mixamorig:RightUpLeg"
    assert match.unmatched_roles == []


def test_report_lists_the_map_the_unused_capture_joints_and_the_joints_at_rest():
    rig = character_skeleton("unreal", 1.6, "T")
    match = match_joints(sample_skeleton(), rig.skeleton)
    report = "\n".join(match.report())
    assert "LeftForeArm -> lowerarm_l" in report
    assert "held at rest: root" not in report  # the floor root follows the hips
    assert "upperarm_twist_01_l" in report and "index_01_l" in report


def test_t_pose_and_a_pose_characters_take_the_same_world_pose():
    source = sample_skeleton()
    lrot, lpos = _capture_motion()
    poses = {}
    for pose in ("T", "A"):
        rig = character_skeleton("mixamo", 1.9, pose)
        match = match_joints(source, rig.skeleton)
        out_rot, out_pos = retarget_motion(lrot, lpos, source, rig.skeleton, match, rig.rest_lrot)
        neutral = neutral_skeleton(rig.skeleton, rig.rest_lrot)
        poses[pose] = fk(out_rot, out_pos, neutral.parents)[1]
    assert np.abs(poses["T"] - poses["A"]).max() < 0.01


def test_bones_point_where_the_captures_do_scaled_by_the_bone_lengths():
    source = sample_skeleton()
    lrot, lpos = _capture_motion()
    source_gpos = fk(lrot, lpos, source.parents)[1]
    rig = character_skeleton("smpl", 1.9, "A")
    match = match_joints(source, rig.skeleton)
    out_rot, out_pos = retarget_motion(lrot, lpos, source, rig.skeleton, match, rig.rest_lrot)
    gpos = fk(out_rot, out_pos, rig.skeleton.parents)[1]
    for upper, lower in (("leftUpperArm", "leftForearm"), ("rightForearm", "rightHand"),
                         ("spine", "chest")):
        s = (match.source_roles[upper], match.source_roles[lower])
        t = (match.target_roles[upper], match.target_roles[lower])
        source_bone = source_gpos[:, s[1]] - source_gpos[:, s[0]]
        target_bone = gpos[:, t[1]] - gpos[:, t[0]]
        length = np.linalg.norm(target_bone[0])
        scaled = source_bone / np.linalg.norm(source_bone, axis=-1, keepdims=True) * length
        assert np.abs(target_bone - scaled).max() < 0.01


def test_rig_transforms_carry_rotations_in_each_joints_own_frame():
    source = sample_skeleton()
    lrot, lpos = _capture_motion(30)
    rig = character_skeleton("humanik", 1.7, "A")
    match = match_joints(source, rig.skeleton)
    out_rot, out_pos = retarget_motion(lrot, lpos, source, rig.skeleton, match, rig.rest_lrot)
    neutral = neutral_skeleton(rig.skeleton, rig.rest_lrot)
    rig_rot, rig_pos = rig_transforms(out_rot, out_pos, rig.skeleton, rig.rest_lrot)
    assert np.allclose(fk(rig_rot, rig_pos, rig.skeleton.parents)[1],
                       fk(out_rot, out_pos, neutral.parents)[1], atol=1e-9)
    finger = rig.skeleton.index("LeftHandIndex2")
    assert np.allclose(np.abs(np.sum(rig_rot[:, finger] * rig.rest_lrot[finger], axis=-1)), 1.0)
    arm = rig.skeleton.index("LeftArm")
    assert not np.allclose(np.abs(rig.rest_lrot[arm]), [0.0, 0.0, 0.0, 1.0], atol=0.1)
    assert not np.allclose(np.abs(rig_rot[:, arm]), np.abs(out_rot[:, arm]), atol=0.05)


def test_feet_stay_planted_and_above_the_floor_on_a_taller_character():
    source = sample_skeleton()
    frames = 120
    lrot, lpos = _capture_motion(frames)
    gpos = fk(lrot, lpos, source.parents)[1]
    foot = source.index("LeftFoot")
    planted = np.zeros(frames, dtype=bool)
    planted[30:70] = True
    # Pin the capture's left foot for 40 frames by moving the hips under it.
    lpos[30:70, 0] -= (gpos[30:70, foot] - gpos[30, foot]) * np.array([1.0, 0.0, 1.0])
    gpos = fk(lrot, lpos, source.parents)[1]
    rig = character_skeleton("unreal", 1.9, "T", leg_ratio=1.1)
    match = match_joints(source, rig.skeleton)
    out_rot, out_pos = retarget_motion(lrot, lpos, source, rig.skeleton, match, rig.rest_lrot)
    out = fk(out_rot, out_pos, rig.skeleton.parents)[1]
    capture = np.percentile(foot_slide(gpos, foot, planted), 95)
    character = np.percentile(foot_slide(out, match.target_roles["leftFoot"], planted), 95)
    assert character <= capture + 0.005
    feet = [match.target_roles[r] for r in ("leftFoot", "rightFoot", "leftToe", "rightToe")]
    assert out[:, feet, 1].min() >= min(0.0, gpos[:, [foot], 1].min()) - 1e-6
    assert planted_frames(out, match.target_roles["leftFoot"], 60.0)[35:65].mean() > 0.5


def test_joints_without_a_source_keep_their_rest_transform_never_identity():
    source = sample_skeleton()
    lrot, lpos = _capture_motion(20)
    rig = character_skeleton("unreal", 1.6, "A")
    match = match_joints(source, rig.skeleton)
    out_rot, out_pos = retarget_motion(lrot, lpos, source, rig.skeleton, match, rig.rest_lrot)
    rig_rot, rig_pos = rig_transforms(out_rot, out_pos, rig.skeleton, rig.rest_lrot)
    for name in ("upperarm_twist_01_l", "index_02_r", "thumb_01_l"):
        j = rig.skeleton.index(name)
        assert np.allclose(np.abs(np.sum(rig_rot[:, j] * rig.rest_lrot[j], axis=-1)), 1.0)
        assert np.allclose(rig_pos[:, j], rig.skeleton.offsets[j])
    root = rig.skeleton.index("root")
    pelvis = fk(out_rot, out_pos, rig.skeleton.parents)[1][:, rig.skeleton.index("pelvis")]
    assert np.allclose(rig_pos[:, root][:, [0, 2]], pelvis[:, [0, 2]])


def test_joint_map_overrides_and_bad_names_are_refused():
    source = sample_skeleton()
    rig = character_skeleton("mixamo", 1.8, "T")
    match = match_joints(source, rig.skeleton, [("LeftHand", "mixamorig_LeftHandIndex1")])
    assert dict(match.pairs)["LeftHand"] == "mixamorig_LeftHandIndex1"
    unmatched = match_joints(source, rig.skeleton, [("Head", "")])
    assert "head" in unmatched.unmatched_roles
    with pytest.raises(BadInput, match="mixamorig_Tail"):
        match_joints(source, rig.skeleton, [("Head", "mixamorig_Tail")])


def test_a_tall_and_a_short_fighter_plan_with_their_own_reaches():
    """1.9 m against 1.6 m: the planner's action table measures reach on each character."""
    from plan_fixtures import fighter as make_fighter
    from plan_fixtures import library as make_library

    from usdfight.plan.features import build_action_table

    library = make_library()
    reaches = {}
    for height in (1.9, 1.6):
        rig = character_skeleton("mixamo", height, "A", leg_ratio=1.0)
        match = match_joints(library.skeleton, rig.skeleton)
        retargeted = retarget_library(library, rig.skeleton, rig.rest_lrot, match)
        fighter = make_fighter(f"/F{height}")
        fighter = type(fighter)(**{**fighter.__dict__, "library": "lib",
                                   "reaction_library": ""})
        table = build_action_table(fighter, {"lib": retargeted}, need_reactions=False)
        attacks = np.array([a.kind == "attack" for a in table.actions])
        reaches[height] = float(np.median(table.reach[attacks]))
        assert retargeted.joints.left_hand == rig.skeleton.index("mixamorig_LeftHand")
    assert reaches[1.9] / reaches[1.6] == pytest.approx(1.9 / 1.6, rel=0.1)
