"""The figures physics is judged by, and physics on real capture staged face to face."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from tests.conftest import mocap_take
from tests.test_physics_bodies import tiny_skeleton
from tests.test_physics_solver import standing, world
from usdfight.analysis.contacts import foot_contacts
from usdfight.analysis.joints import detect_joints
from usdfight.motion.bvh import read_bvh
from usdfight.motion.rotations import quat_from_yaw
from usdfight.motion.skeleton import fk
from usdfight.physics import simulate
from usdfight.physics.bodies import body_capsules, max_penetration
from usdfight.physics.metrics import (
    angular_speeds,
    away_from_hits,
    contact_phases,
    support_drift,
)
from usdfight.physics.staging import face_to_face
from usdfight.records import Event


def test_angular_speed_of_a_steady_spin_is_its_rate():
    yaw = np.linspace(0.0, 1.0, 61)  # one radian in one second at 60 fps
    lrot = quat_from_yaw(yaw)[:, None, :]
    assert np.allclose(angular_speeds(lrot, 60.0), 1.0)


def test_drift_is_measured_per_contact_phase_from_its_first_frame():
    _, joints = tiny_skeleton()
    gpos = np.zeros((10, 15, 3))
    gpos[:, joints.left_toe, 0] = np.linspace(0.0, 0.09, 10)  # slides 1 cm a frame
    support = np.zeros((10, 2), dtype=bool)
    support[2:5, 0] = True
    support[7:9, 0] = True
    assert contact_phases(support[:, 0]) == [(2, 5), (7, 9)]
    assert np.allclose(support_drift(gpos, support, joints), [0.02, 0.01])


def test_frames_near_a_hit_are_left_out_of_the_speed_check():
    event = Event(time=0.5, kind="hit", actor="/A", target="/B")
    keep = away_from_hits(61, 60.0, [event], "/B", window_s=0.2)
    assert not keep[30] and not keep[18] and keep[17] and keep[43]
    assert away_from_hits(61, 60.0, [event], "/C").all()


def test_a_hit_on_someone_not_simulated_is_ignored_with_a_warning(caplog):
    motion = standing("/A", 0.0, 0.0, frames=20)
    stray = Event(time=0.1, kind="hit", actor="/A", target="/Nobody", velocity=(0, 0, 5))
    with caplog.at_level(logging.WARNING):
        (out,) = simulate([motion], [stray], 60.0)  # support from foot_contacts
    assert "not a simulated fighter" in caplog.text
    assert np.abs(world(out) - world(motion)).max() < 1e-6


def test_cmu_boxers_face_to_face_stop_passing_through_each_other():
    clips = [read_bvh(mocap_take(key)).slice(0, 120) for key in ("14_01", "13_17")]
    joints = [detect_joints(c.skeleton) for c in clips]
    motions = face_to_face(clips[0], joints[0], clips[1], joints[1], gap_m=0.6)
    bodies = [body_capsules(m.skeleton, m.joints) for m in motions]
    before = max_penetration(bodies, [fk(m.lrot, m.lpos, m.skeleton.parents)[1] for m in motions])
    out = simulate(motions, [], clips[0].fps)
    after = max_penetration(bodies, [fk(m.lrot, m.lpos, m.skeleton.parents)[1] for m in out])
    assert before.max() > 0.1  # the kinematic bodies overlap by more than 10 cm
    assert after.max() <= 0.02


def test_cmu_boxer_stepping_onto_the_others_planted_foot_stops_at_its_surface():
    # 13.2 s into these takes staged 0.6 m apart, one boxer's swinging foot comes down on
    # the other's planted one, pressed between that foot, the floor and its own leg.
    clips = [read_bvh(mocap_take(key)).slice(0, 800) for key in ("14_01", "13_17")]
    joints = [detect_joints(c.skeleton) for c in clips]
    staged = face_to_face(clips[0], joints[0], clips[1], joints[1], gap_m=0.6)
    motions = [dataclasses.replace(m, lrot=m.lrot[740:], lpos=m.lpos[740:]) for m in staged]
    planned = [fk(m.lrot, m.lpos, m.skeleton.parents)[1] for m in staged]
    support = [foot_contacts(g, clips[0].fps, m.joints)[740:] for g, m in zip(planned, staged)]
    bodies = [body_capsules(m.skeleton, m.joints) for m in motions]
    out = simulate(motions, [], clips[0].fps, support=support)
    after = max_penetration(bodies, [fk(m.lrot, m.lpos, m.skeleton.parents)[1] for m in out])
    assert max_penetration(bodies, [g[740:] for g in planned]).max() > 0.05
    assert after.max() <= 0.02
