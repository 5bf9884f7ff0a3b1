"""Capsule bodies: sizes from the skeleton, the proxy mesh, and capsule distances."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import mocap_take
from usdfight.errors import BadInput
from usdfight.motion.bvh import read_bvh
from usdfight.motion.skeleton import Skeleton, rest_positions
from usdfight.physics.bodies import (
    MIN_HEAD_RADIUS,
    MIN_LIMB_RADIUS,
    MIN_TORSO_RADIUS,
    body_capsules,
    capsule_penetration,
    max_penetration,
    point_capsule_gaps,
    segment_closest_params,
    segment_ends,
)
from usdfight.physics.capsules import capsule_mesh, capsule_template, pose_capsules
from usdfight.records import JointMap


def cmu_joint_map(skeleton: Skeleton) -> JointMap:
    """Role joints of the CMU 21-joint skeleton, by name."""
    i = skeleton.index
    return JointMap(hips=i("Hips"), head=i("Head"), left_foot=i("LeftFoot"),
                    right_foot=i("RightFoot"), left_toe=i("LeftToeBase"),
                    right_toe=i("RightToeBase"), left_hand=i("LeftHand"),
                    right_hand=i("RightHand"), left_shoulder=i("LeftArm"),
                    right_shoulder=i("RightArm"), left_hip=i("LeftUpLeg"),
                    right_hip=i("RightUpLeg"))


def tiny_skeleton() -> tuple[Skeleton, JointMap]:
    """A 15-joint stick figure (metres): hips, spine, head, two arms, two legs."""
    names = ("hips", "chest", "head", "lhip", "lknee", "lfoot", "ltoe", "rhip", "rknee",
             "rfoot", "rtoe", "larm", "lhand", "rarm", "rhand")
    parents = [-1, 0, 1, 0, 3, 4, 5, 0, 7, 8, 9, 1, 11, 1, 13]
    offsets = [[0, 0.9, 0], [0, 0.4, 0], [0, 0.2, 0], [0.1, -0.05, 0], [0, -0.4, 0],
               [0, -0.4, 0], [0, -0.05, 0.12], [-0.1, -0.05, 0], [0, -0.4, 0], [0, -0.4, 0],
               [0, -0.05, 0.12], [0.2, 0, 0], [0.5, 0, 0], [-0.2, 0, 0], [-0.5, 0, 0]]
    skeleton = Skeleton(names, np.array(parents), np.array(offsets, dtype=float))
    joints = JointMap(hips=0, head=2, left_foot=5, right_foot=9, left_toe=6, right_toe=10,
                      left_hand=12, right_hand=14, left_shoulder=11, right_shoulder=13,
                      left_hip=3, right_hip=7)
    return skeleton, joints


def test_every_part_is_at_least_its_floor_radius():
    skeleton, joints = tiny_skeleton()
    body = body_capsules(skeleton, joints)
    for part, radius in zip(body.part, body.radius):
        floor = {"torso": MIN_TORSO_RADIUS, "pelvis": MIN_TORSO_RADIUS,
                 "head": MIN_HEAD_RADIUS}.get(part, MIN_LIMB_RADIUS)
        assert radius >= floor, part
    assert {"torso", "pelvis", "head", "upperArm", "forearm", "hand", "thigh", "shin",
            "foot"} <= set(body.part)


def test_overrides_replace_a_part_radius_but_not_below_the_floor():
    skeleton, joints = tiny_skeleton()
    fat = body_capsules(skeleton, joints, {"thigh": 0.2, "head": 0.01})
    thighs = [r for p, r in zip(fat.part, fat.radius) if p == "thigh"]
    heads = [r for p, r in zip(fat.part, fat.radius) if p == "head"]
    assert thighs == [0.2, 0.2]
    assert heads == [MIN_HEAD_RADIUS]
    with pytest.raises(BadInput, match="unknown body part"):
        body_capsules(skeleton, joints, {"tail": 0.1})


def test_head_capsule_runs_past_the_head_joint():
    skeleton, joints = tiny_skeleton()
    body = body_capsules(skeleton, joints)
    rest = rest_positions(skeleton)
    start, end = segment_ends(body, rest)
    head = body.part.index("head")
    assert np.allclose(start[head], rest[joints.head])
    assert end[head][1] == pytest.approx(rest[joints.head][1] + 0.09)


def test_closest_params_match_a_brute_force_search():
    rng = np.random.default_rng(7)
    p0, p1, q0, q1 = rng.normal(size=(4, 50, 3))
    q1[:5] = q0[:5]  # some segments are points
    p1[5:8] = p0[5:8] + 1e-3 * (q1[5:8] - q0[5:8])  # nearly parallel
    s, t = segment_closest_params(p0, p1, q0, q1)
    grid = np.linspace(0.0, 1.0, 201)
    pts_p = p0[:, None] + grid[None, :, None] * (p1 - p0)[:, None]
    pts_q = q0[:, None] + grid[None, :, None] * (q1 - q0)[:, None]
    brute = np.linalg.norm(pts_p[:, :, None] - pts_q[:, None, :], axis=-1).min(axis=(1, 2))
    found = np.linalg.norm(p0 + s[:, None] * (p1 - p0) - q0 - t[:, None] * (q1 - q0), axis=-1)
    assert np.all(found <= brute + 1e-9)
    assert np.all(found >= brute - 0.02)


def test_the_compiled_closest_params_agree_with_the_numpy_reference():
    from usdfight.physics.kernels import _closest_params

    rng = np.random.default_rng(11)
    p0, p1, q0, q1 = rng.normal(size=(4, 200, 3))
    q1[:10] = q0[:10]  # points
    p1[10:20] = p0[10:20]
    p1[20:30] = p0[20:30] + 2.0 * (q1[20:30] - q0[20:30])  # parallel
    s, t = segment_closest_params(p0, p1, q0, q1)
    twin = np.array([_closest_params(*row) for row in zip(p0, p1, q0, q1)])
    gap = np.linalg.norm(p0 + s[:, None] * (p1 - p0) - q0 - t[:, None] * (q1 - q0), axis=-1)
    twin_gap = np.linalg.norm(p0 + twin[:, :1] * (p1 - p0) - q0 - twin[:, 1:] * (q1 - q0),
                              axis=-1)
    assert np.allclose(twin_gap, gap, atol=1e-12)
    general = np.arange(30, 200)
    assert np.allclose(twin[general], np.stack([s, t], axis=-1)[general], atol=1e-9)


def test_a_point_is_nearest_the_capsule_whose_surface_is_closest():
    start = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    end = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    gap, along = point_capsule_gaps(start, end, np.array([0.1, 0.3]), np.array([0.5, 0.5, 0.0]))
    assert gap == pytest.approx([0.4, np.hypot(0.5, 0.5) - 0.3])
    assert along == pytest.approx([0.5, 0.0])


def test_the_written_proxy_and_the_preview_pose_one_capsule_mesh():
    skeleton, joints = tiny_skeleton()
    body = body_capsules(skeleton, joints)
    rest = rest_positions(skeleton)
    mesh = capsule_mesh(body, rest)
    points, normals = pose_capsules(capsule_template(), *segment_ends(body, rest), body.radius)
    assert np.array_equal(mesh.points, points)
    assert np.allclose(np.linalg.norm(normals, axis=-1), 1.0)


def test_penetration_of_two_bodies_twenty_centimetres_apart_is_positive_and_apart_is_zero():
    skeleton, joints = tiny_skeleton()
    body = body_capsules(skeleton, joints)
    rest = rest_positions(skeleton)
    near = rest + np.array([0.0, 0.0, 0.2])
    far = rest + np.array([0.0, 0.0, 3.0])
    depth = capsule_penetration(body, rest, body, near)
    torso = body.radius[body.part.index("torso")]
    assert depth.max() == pytest.approx(2 * torso - 0.2)
    both = max_penetration([body, body], [np.stack([rest, rest]), np.stack([near, far])])
    assert both[0] > 0.0 and both[1] == 0.0


def test_proxy_mesh_faces_point_outward_and_vertices_lie_on_capsules():
    skeleton, joints = tiny_skeleton()
    body = body_capsules(skeleton, joints)
    rest = rest_positions(skeleton)
    mesh = capsule_mesh(body, rest)
    assert mesh.face_vertex_counts.sum() == mesh.face_vertex_indices.size
    assert mesh.joint_of_vertex.shape == (mesh.points.shape[0],)
    start, end = segment_ends(body, rest)
    per_segment = mesh.points.shape[0] // body.segment_count
    owner = np.repeat(np.arange(body.segment_count), per_segment)
    s, _ = segment_closest_params(start[owner], end[owner], mesh.points, mesh.points)
    axis_point = start[owner] + s[:, None] * (end[owner] - start[owner])
    assert np.allclose(np.linalg.norm(mesh.points - axis_point, axis=-1), body.radius[owner])
    offsets = np.concatenate([[0], np.cumsum(mesh.face_vertex_counts)[:-1]])
    outward = 0
    for offset, count in zip(offsets, mesh.face_vertex_counts):
        face = mesh.points[mesh.face_vertex_indices[offset:offset + count]]
        normal = np.cross(face[1] - face[0], face[2] - face[0])
        seg = owner[mesh.face_vertex_indices[offset]]
        centre = face.mean(axis=0)
        ss, _ = segment_closest_params(start[seg], end[seg], centre, centre)
        outward += float(np.dot(normal, centre - start[seg] - ss * (end[seg] - start[seg]))) > 0
    assert outward == len(mesh.face_vertex_counts)


def test_cmu_body_has_the_documented_parts_and_sensible_sizes():
    clip = read_bvh(mocap_take("14_01"))
    joints = cmu_joint_map(clip.skeleton)
    body = body_capsules(clip.skeleton, joints)
    radius = dict(zip(body.part, body.radius))
    assert MIN_TORSO_RADIUS <= radius["torso"] < 0.16
    assert MIN_HEAD_RADIUS <= radius["head"] < 0.13
    assert 0.04 <= radius["forearm"] < radius["thigh"] < 0.1
    assert "other" not in body.part


def test_fighter_bodies_take_each_fighters_radius_overrides_held_to_the_floors():
    from usdfight.physics.bodies import fighter_bodies
    from usdfight.records import Fighter, FighterMotion, Style

    skeleton, joints = tiny_skeleton()
    still = np.tile([0.0, 0.0, 0.0, 1.0], (1, skeleton.joint_count, 1))
    motions = [FighterMotion(p, skeleton, joints, still, skeleton.offsets[None]) for p in ("/A", "/B")]
    fighters = [Fighter("/A", "lib", Style("s"), "red", (0.0, 0.0), 0.0,
                        body_radii=(("head", 0.15), ("forearm", 0.01)))]
    custom, plain = fighter_bodies(motions, fighters)
    head = [s for s, p in enumerate(custom.part) if p == "head"]
    forearm = [s for s, p in enumerate(custom.part) if p == "forearm"]
    assert np.allclose(custom.radius[head], 0.15)
    assert np.allclose(custom.radius[forearm], MIN_LIMB_RADIUS)
    assert np.allclose(plain.radius, body_capsules(skeleton, joints).radius)


def test_shot_reads_body_radii_in_metres_and_rejects_unpaired_lists():
    from pxr import Usd, Vt

    from usdfight.errors import MalformedStage
    from usdfight.usd.schemas import ensure_registered
    from usdfight.usd.shot import _body_radii

    ensure_registered()
    stage = Usd.Stage.CreateInMemory()
    prim = stage.DefinePrim("/Red", "SkelRoot")
    prim.ApplyAPI("FightAvatarAPI")
    assert _body_radii(prim, 0.01) == ()
    prim.GetAttribute("fight:bodyParts").Set(Vt.TokenArray(["head", "torso"]))
    prim.GetAttribute("fight:bodyRadii").Set(Vt.FloatArray([12.0, 20.0]))
    radii = dict(_body_radii(prim, 0.01))
    assert radii.keys() == {"head", "torso"}
    assert radii["head"] == pytest.approx(0.12) and radii["torso"] == pytest.approx(0.20)
    prim.GetAttribute("fight:bodyRadii").Set(Vt.FloatArray([12.0]))
    with pytest.raises(MalformedStage, match="one radius per part"):
        _body_radii(prim, 0.01)
