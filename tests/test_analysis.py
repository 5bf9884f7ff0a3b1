"""Capture analysis on tiny hand-made data: joint roles, contacts, cuts, pose graph, counters."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from usdfight.analysis import contacts, graph, segment
from usdfight.analysis.counters import CounterTable
from usdfight.analysis.joints import detect_joints, read_joint_map, role_names
from usdfight.errors import JointsNotFound
from usdfight.motion.skeleton import Skeleton
from usdfight.records import Action, Counter, JointMap, MotionLibrary

ANALYSIS = Path(__file__).resolve().parents[1] / "usdfight" / "analysis"


def _skeleton(names: tuple[str, ...]) -> Skeleton:
    parents = np.array([-1, 0, 1, 0, 3, 0, 0, 6, 0, 8])
    return Skeleton(names, parents, np.zeros((len(names), 3)))


def test_analysis_never_imports_synth_or_reads_labels():
    for path in ANALYSIS.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                assert not (node.module or "").startswith("usdfight.synth"), path
            if isinstance(node, ast.Import):
                assert not any(a.name.startswith("usdfight.synth") for a in node.names), path
        assert "labels.json" not in path.read_text(), path
        assert "meta[\"contacts\"]" not in path.read_text(), path


@pytest.mark.parametrize("names", [
    ("Hips", "LeftUpLeg", "LeftFoot", "RightUpLeg", "RightFoot", "Head", "LeftArm", "LeftHand",
     "RightArm", "RightHand"),
    ("mixamorig:Hips", "mixamorig:LeftUpLeg", "mixamorig:LeftFoot", "mixamorig:RightUpLeg",
     "mixamorig:RightFoot", "mixamorig:Head", "mixamorig:LeftArm", "mixamorig:LeftHand",
     "mixamorig:RightArm", "mixamorig:RightHand"),
    ("pelvis", "thigh_l", "foot_l", "thigh_r", "foot_r", "head", "upperarm_l", "hand_l",
     "upperarm_r", "hand_r"),
    ("Bip01 Pelvis", "Bip01 L Thigh", "Bip01 L Foot", "Bip01 R Thigh", "Bip01 R Foot",
     "Bip01 Head", "Bip01 L UpperArm", "Bip01 L Hand", "Bip01 R UpperArm", "Bip01 R Hand"),
])
def test_joint_roles_found_by_name_in_common_rig_conventions(names):
    joints = detect_joints(_skeleton(names))
    assert (joints.hips, joints.left_foot, joints.right_foot, joints.head) == (0, 2, 4, 5)
    assert (joints.left_hand, joints.right_hand, joints.left_hip, joints.right_hip) == (7, 9, 1, 3)
    assert joints.left_toe == 2  # no toe joint: the foot stands in


def test_missing_feet_error_names_the_joints_looked_for_and_the_joint_map_option():
    skeleton = _skeleton(("root", "a", "b", "c", "d", "e", "f", "g", "h", "i"))
    with pytest.raises(JointsNotFound) as error:
        detect_joints(skeleton)
    message = str(error.value)
    assert "LeftFoot" in message and "--joint-map" in message and "\n" not in message


def test_joint_map_file_settles_unusual_names(tmp_path):
    names = ("root", "thighL", "ankleL", "thighR", "ankleR", "skull", "armL", "palmL", "armR",
             "palmR")
    roles = ("hips", "leftHip", "leftFoot", "rightHip", "rightFoot", "head", "leftShoulder",
             "leftHand", "rightShoulder", "rightHand")
    path = tmp_path / "map.txt"
    path.write_text("# studio rig\n" + "".join(f"{r} = {n}\n" for r, n in zip(roles, names)))
    joints = detect_joints(_skeleton(names), read_joint_map(str(path)))
    assert role_names(_skeleton(names), joints)["leftHand"] == "palmL"


def _walker(frames: int, floor: float) -> tuple[np.ndarray, JointMap]:
    """Hips, two feet: the right foot swings up between frames 20 and 40."""
    joints = JointMap(0, 0, 1, 2, 1, 2, 0, 0, 0, 0, 0, 0)
    gpos = np.zeros((frames, 3, 3))
    gpos[:, 0, 1] = 0.9
    gpos[:, 1, 0] = 0.1
    gpos[:, 2, 0] = -0.1
    t = np.arange(frames)
    swing = (t >= 20) & (t < 40)
    gpos[swing, 2, 1] = 0.25 * np.sin(np.pi * (t[swing] - 20) / 20)
    gpos[swing, 2, 2] = 0.4 * (t[swing] - 20) / 20
    gpos[t >= 40, 2, 2] = 0.4
    gpos[..., 1] += floor
    return gpos, joints


def test_contacts_do_not_depend_on_where_the_floor_is():
    level, joints = _walker(60, 0.0)
    sunk, _ = _walker(60, -0.37)
    assert np.array_equal(contacts.foot_contacts(level, 60.0, joints),
                          contacts.foot_contacts(sunk, 60.0, joints))
    right = contacts.foot_contacts(level, 60.0, joints)[:, 1]
    assert right[:18].all() and not right[25:35].any() and right[45:].all()


def test_cuts_land_in_the_centre_of_calm_double_support():
    fps = 60.0
    gpos, joints = _walker(120, 0.0)
    contact = contacts.foot_contacts(gpos, fps, joints)
    cut = segment.segment_take(gpos, fps, contact, joints.hips, 0.9)
    inner = cut.cuts[1:-1]
    assert len(inner) >= 1
    assert all(np.all(contact[frame]) for frame in inner)
    # The stance after the swing (frames 41..119) is cut in the centre of its calm part,
    # once the landing has settled.
    assert any(60 <= frame <= 100 for frame in inner)


def test_every_pose_node_member_lies_within_five_centimetres_of_its_centre():
    rng = np.random.default_rng(7)
    base = rng.normal(size=(5, 21, 3))
    poses = np.concatenate([b + rng.normal(scale=0.02, size=(12, 21, 3)) for b in base])
    labels = graph.cluster_poses(poses)
    for node in np.unique(labels):
        members = poses[labels == node]
        assert graph.rms_distance(members, members.mean(axis=0)).max() <= graph.NODE_RMS_M
    assert len(np.unique(labels)) <= 15


def test_graph_repair_reattaches_near_misses_and_trims_the_rest():
    centres = np.zeros((4, 2, 3))
    centres[1, :, 0] = 0.5
    centres[2, :, 0] = 0.5 + 0.05   # a near miss of node 1
    centres[3, :, 0] = 3.0          # far from everything
    starts = np.array([0, 1, 1, 0])
    ends = np.array([1, 0, 2, 3])
    _, new_ends, keep, report = graph.repair_graph(centres, starts, ends)
    assert report.lscc_share_before == 0.5
    assert keep.tolist() == [True, True, True, False]
    assert new_ends[2] == 1 and report.trimmed == [3]


def _library_with_counters(counters: list[Counter]) -> MotionLibrary:
    actions = [Action("a0", 0, 0, 10, "attack", "hook", hit_frame=5),
               Action("a1", 0, 10, 20, "defense", "swayBack", protect=(0.1, 0.3)),
               Action("a2", 0, 20, 30, "defense", "duck", protect=(0.1, 0.3))]
    skeleton = _skeleton(("Hips", "LeftUpLeg", "LeftFoot", "RightUpLeg", "RightFoot", "Head",
                          "LeftArm", "LeftHand", "RightArm", "RightHand"))
    return MotionLibrary("lib", "p", skeleton, detect_joints(skeleton), [], actions,
                         counters=counters)


def test_counter_table_answers_inside_the_window_only():
    table = CounterTable(_library_with_counters(
        [Counter("c0", ("a0",), ("a1",), (-0.2, 0.0), 1.0)]))
    assert table.effectiveness(0, 1, -0.1) == 1.0
    assert table.effectiveness(0, 1, 0.05) == 0.0
    assert table.effectiveness(0, 2, -0.1) == 0.0
    assert table.defenses_for(0) == [1]


def test_expert_rows_override_automatic_rows_for_their_pairs():
    table = CounterTable(_library_with_counters([
        Counter("c0", ("a0",), ("a1",), (-0.2, 0.0), 1.0),
        Counter("x0", ("a0",), ("a1",), (-0.5, -0.3), 0.6, source="expert"),
        Counter("c1", ("a0",), ("a2",), (-0.2, 0.0), 0.7)]))
    assert table.effectiveness(0, 1, -0.1) == 0.0
    assert table.effectiveness(0, 1, -0.4) == pytest.approx(0.6)
    assert table.effectiveness(0, 2, -0.1) == pytest.approx(0.7)
