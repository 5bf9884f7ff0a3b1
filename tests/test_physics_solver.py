"""Contact physics on tiny fighters: tracking, contacts, pinned feet, hits, rotations."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.test_physics_bodies import tiny_skeleton
from usdfight.errors import BadInput
from usdfight.motion.rotations import quat_from_yaw
from usdfight.motion.skeleton import Skeleton, fk
from usdfight.physics import PhysicsParams, simulate
from usdfight.physics.bodies import body_capsules, max_penetration
from usdfight.physics.metrics import angular_speeds, bone_length_error, head_push_along_impulse
from usdfight.physics.retarget import positions_to_motion
from usdfight.physics.solver import simulate_particles
from usdfight.records import Event, FighterMotion, JointMap


def standing(path: str, z: float, heading: float, frames: int = 40) -> FighterMotion:
    """The tiny stick figure standing still at (0, z) facing ``heading``."""
    skeleton, joints = tiny_skeleton()
    lrot = np.tile([0.0, 0.0, 0.0, 1.0], (frames, skeleton.joint_count, 1))
    lrot[:, 0] = quat_from_yaw(heading)
    lpos = np.tile(skeleton.offsets, (frames, 1, 1))
    lpos[:, 0] = [0.0, 0.9, z]
    return FighterMotion(path, skeleton, joints, lrot, lpos)


def world(motion: FighterMotion) -> np.ndarray:
    return fk(motion.lrot, motion.lpos, motion.skeleton.parents)[1]


def both_feet_down(motion: FighterMotion) -> np.ndarray:
    return np.ones((motion.lrot.shape[0], 2), dtype=bool)


def test_a_fighter_nobody_touches_follows_its_plan():
    motion = standing("/A", 0.0, 0.0)
    motion.lpos[:, 0, 0] = np.linspace(0.0, 0.5, motion.lpos.shape[0])  # walks sideways
    (out,) = simulate([motion], [], 60.0, support=[np.zeros((40, 2), dtype=bool)])
    assert np.abs(world(out) - world(motion)).max() < 1e-6


def test_overlapping_fighters_are_pushed_apart_to_within_two_centimetres():
    a = standing("/A", -0.1, 0.0)
    b = standing("/B", 0.1, np.pi)
    bodies = [body_capsules(m.skeleton, m.joints) for m in (a, b)]
    before = max_penetration(bodies, [world(a), world(b)])
    out = simulate([a, b], [], 60.0, support=[both_feet_down(a), both_feet_down(b)])
    after = max_penetration(bodies, [world(m) for m in out])
    assert before.min() > 0.05
    assert after.max() <= 0.02


def test_written_joints_lie_on_the_particles_and_keep_bone_lengths():
    a = standing("/A", -0.15, 0.0)
    b = standing("/B", 0.15, np.pi)
    out, particles = simulate_particles([a, b], [], 60.0,
                                        support=[both_feet_down(a), both_feet_down(b)])
    for motion, simulated in zip(out, particles):
        assert np.linalg.norm(world(motion) - simulated, axis=-1).max() < 0.01
        lengths = motion.skeleton.bone_lengths()
        assert bone_length_error(world(motion), motion.skeleton.parents, lengths) < 0.005


def test_a_supporting_foot_stays_put_while_the_plan_slides_it():
    motion = standing("/A", 0.0, 0.0)
    motion.lpos[:, 0, 2] = np.linspace(0.0, 0.05, 40)  # the whole plan skates 5 cm
    support = both_feet_down(motion)
    (out,) = simulate([motion], [], 60.0, support=[support])
    toe = world(out)[:, motion.joints.left_toe]
    planned_toe = world(motion)[:, motion.joints.left_toe]
    assert np.linalg.norm(planned_toe[-1] - planned_toe[0]) > 0.04
    assert np.linalg.norm(toe[1:, [0, 2]] - toe[1, [0, 2]], axis=-1).max() < 0.005


def head_hit(target: FighterMotion, time: float, speed: float = 6.0) -> Event:
    head = world(target)[round(time * 60.0), target.joints.head]
    return Event(time=time, kind="hit", actor="/B", target=target.fighter,
                 point=tuple(head), velocity=(0.0, 0.0, -speed))


def test_a_head_hit_snaps_the_head_along_the_punch_then_it_returns_to_the_plan():
    motion = standing("/A", 0.0, 0.0, frames=90)
    event = head_hit(motion, 0.25)
    (out,) = simulate([motion], [event], 60.0, support=[both_feet_down(motion)])
    pushed = head_push_along_impulse(world(out), motion.joints, event, 60.0)
    still = head_push_along_impulse(world(motion), motion.joints, event, 60.0)
    assert pushed > still + 0.02
    late = np.linalg.norm(world(out)[-1] - world(motion)[-1], axis=-1).max()
    assert late < 0.01


def necked(path: str, frames: int = 40) -> FighterMotion:
    """The tiny stick figure standing at the origin with a neck joint between chest and head."""
    skeleton, joints = tiny_skeleton()
    names = skeleton.names[:2] + ("neck",) + skeleton.names[2:]
    parents = np.concatenate([[-1, 0, 1, 2], np.where(skeleton.parents[3:] >= 2,
                                                       skeleton.parents[3:] + 1,
                                                       skeleton.parents[3:])])
    offsets = np.concatenate([skeleton.offsets[:2], [[0.0, 0.2, 0.0], [0.0, 0.1, 0.0]],
                              skeleton.offsets[3:]])
    neck_skeleton = Skeleton(names, parents, offsets)
    shifted = {field: (value + 1 if value >= 2 else value)
               for field, value in dataclasses.asdict(joints).items()}
    lrot = np.tile([0.0, 0.0, 0.0, 1.0], (frames, neck_skeleton.joint_count, 1))
    lpos = np.tile(neck_skeleton.offsets, (frames, 1, 1))
    return FighterMotion(path, neck_skeleton, JointMap(**shifted), lrot, lpos)


def test_a_hit_on_the_neck_snaps_the_head_that_rides_on_it():
    motion = necked("/A", frames=60)
    assert "neck" in body_capsules(motion.skeleton, motion.joints).part
    gpos = world(motion)
    k = round(0.25 * 60.0)
    point = gpos[k, 2] - [0.0, 0.03, 0.0]  # on the neck bone below the neck joint
    event = Event(time=0.25, kind="hit", actor="/B", target="/A", point=tuple(point),
                  velocity=(0.0, 0.0, -6.0))
    (out,) = simulate([motion], [event], 60.0, support=[both_feet_down(motion)])
    pushed = head_push_along_impulse(world(out), motion.joints, event, 60.0)
    assert pushed > head_push_along_impulse(gpos, motion.joints, event, 60.0) + 0.02


def test_a_head_moving_into_the_punch_is_knocked_further_off_its_plan():
    departures = []
    for walk in (0.0, 1.0):  # m/s into the punch
        motion = standing("/A", 0.0, 0.0, frames=60)
        motion.lpos[:, 0, 2] = walk * np.arange(60) / 60.0
        event = head_hit(motion, 0.25, speed=2.0)
        (out,) = simulate([motion], [event], 60.0, support=[np.zeros((60, 2), dtype=bool)])
        head = motion.joints.head
        departures.append(np.max((world(out)[:, head] - world(motion)[:, head])[15:22, 2]
                                 * -1.0))
    assert departures[1] > 1.3 * departures[0] > 0.0  # closing at 3 m/s, not 2


def test_hit_response_is_the_same_at_thirty_and_sixty_frames_per_second():
    pushes = []
    for fps in (30.0, 60.0):
        frames = int(fps)
        motion = standing("/A", 0.0, 0.0, frames=frames)
        event = head_hit(motion, 0.2)
        event = Event(time=0.2, kind="hit", actor="/B", target="/A", point=event.point,
                      velocity=event.velocity)
        (out,) = simulate([motion], [event], fps, support=[np.ones((frames, 2), dtype=bool)])
        pushes.append(head_push_along_impulse(world(out), motion.joints, event, fps))
    assert pushes[0] == pytest.approx(pushes[1], rel=0.25)


def test_same_input_gives_identical_bytes():
    a = standing("/A", -0.1, 0.0)
    b = standing("/B", 0.1, np.pi)
    events = [head_hit(b, 0.2)]
    events = [Event(time=0.2, kind="hit", actor="/A", target="/B", point=events[0].point,
                    velocity=(0.0, 0.0, 6.0))]
    support = [both_feet_down(a), both_feet_down(b)]
    first = simulate([a, b], events, 60.0, support=support)
    second = simulate([a, b], events, 60.0, support=support)
    for x, y in zip(first, second):
        assert x.lrot.tobytes() == y.lrot.tobytes()
        assert x.lpos.tobytes() == y.lpos.tobytes()


def test_retarget_of_the_planned_positions_gives_back_the_planned_rotations():
    motion = standing("/A", 0.0, 0.3, frames=5)
    rng = np.random.default_rng(3)
    twist = rng.normal(scale=0.3, size=(5, motion.skeleton.joint_count, 3))
    from scipy.spatial.transform import Rotation

    motion.lrot[:, 1:] = Rotation.from_rotvec(twist[:, 1:].reshape(-1, 3)).as_quat().reshape(
        5, -1, 4)
    grot, gpos = fk(motion.lrot, motion.lpos, motion.skeleton.parents)
    out = positions_to_motion(motion, gpos, grot)
    dots = np.abs(np.sum(out.lrot * motion.lrot, axis=-1))
    assert dots.min() > 1.0 - 1e-9


def test_motions_of_different_lengths_are_refused():
    with pytest.raises(BadInput, match="frames"):
        simulate([standing("/A", 0.0, 0.0, 10), standing("/B", 1.0, 0.0, 12)], [], 60.0)


def test_stiffer_tracking_returns_sooner_after_a_hit():
    motion = standing("/A", 0.0, 0.0, frames=60)
    event = head_hit(motion, 0.1)
    support = [both_feet_down(motion)]
    offsets = []
    for hz in (1.0, 4.0):
        params = PhysicsParams(hit_frequency_hz=hz, tracking_frequency_hz=hz)
        (out,) = simulate([motion], [event], 60.0, support=support, params=params)
        offsets.append(np.linalg.norm(world(out)[30] - world(motion)[30], axis=-1).max())
    assert offsets[1] < offsets[0]


def snapped_arm(motion: FighterMotion, frame: int) -> FighterMotion:
    """A copy of ``motion`` whose left upper arm turns 90 degrees about z at ``frame``."""
    lrot = motion.lrot.copy()
    lrot[frame:, 11] = [0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]
    return FighterMotion(motion.fighter, motion.skeleton, motion.joints, lrot, motion.lpos)


def test_speed_limit_slows_a_joint_physics_snaps_unless_near_a_hit_or_the_plan_does_it():
    plan = standing("/A", 0.0, 0.0)
    grot = fk(plan.lrot, plan.lpos, plan.skeleton.parents)[0]
    simulated = world(snapped_arm(plan, 10))
    limit = 5.0  # rad/s; the snap turns pi/2 rad in one 60 fps frame (94 rad/s)
    slowed = positions_to_motion(plan, simulated, grot, 60.0, limit, lag_tolerance_m=1.0)
    assert angular_speeds(slowed.lrot, 60.0).max() <= limit
    assert np.abs(world(slowed)[-1] - simulated[-1]).max() < 1e-6  # it catches up
    near_hit = np.zeros(40, dtype=bool)
    near_hit[8:13] = True
    free = positions_to_motion(plan, simulated, grot, 60.0, limit, near_hit, 1.0)
    assert angular_speeds(free.lrot, 60.0)[9, 11] > 90.0
    snapping_plan = snapped_arm(plan, 10)
    grot_snapping = fk(snapping_plan.lrot, snapping_plan.lpos, plan.skeleton.parents)[0]
    followed = positions_to_motion(snapping_plan, simulated, grot_snapping, 60.0, limit,
                                   lag_tolerance_m=1.0)
    assert np.abs(world(followed) - simulated).max() < 1e-6


def test_speed_limit_never_leaves_a_joint_further_behind_its_particle_than_the_tolerance():
    plan = standing("/A", 0.0, 0.0)
    grot = fk(plan.lrot, plan.lpos, plan.skeleton.parents)[0]
    simulated = world(snapped_arm(plan, 10))
    held = positions_to_motion(plan, simulated, grot, 60.0, 5.0, lag_tolerance_m=0.005)
    assert np.linalg.norm(world(held) - simulated, axis=-1).max() <= 0.005 + 1e-9
    speeds = angular_speeds(held.lrot, 60.0)[:, 11]
    assert speeds[9] < np.pi / 2 * 60.0  # it still lags, by the tolerance


def snap_kick(frames: int = 60) -> FighterMotion:
    """The tiny figure raising its right thigh, then snapping the shin out toe first (~13 m/s)."""
    from scipy.spatial.transform import Rotation

    def ease(start: int, stop: int) -> np.ndarray:
        t = np.clip((np.arange(frames) - start) / (stop - start), 0.0, 1.0)
        return t * t * (3.0 - 2.0 * t)

    motion = standing("/A", 0.0, 0.0, frames)
    chamber, snap = ease(10, 25), ease(28, 34)
    for joint, angle in ((7, -1.5 * chamber), (8, 1.8 * chamber * (1.0 - snap)),
                         (9, 1.2 * chamber)):  # hip, knee, ankle about x
        motion.lrot[:, joint] = Rotation.from_rotvec(np.outer(angle, [1.0, 0.0, 0.0])).as_quat()
    return motion


def test_a_fast_kick_stopped_by_the_body_turns_the_shin_not_the_ankle():
    kicker = snap_kick()
    target = standing("/B", 0.9, np.pi, 60)  # the toe meets its pelvis, planned 11 cm deep
    support = [both_feet_down(kicker), both_feet_down(target)]
    support[0][10:, 1] = False  # the kicking foot leaves the floor
    bodies = [body_capsules(m.skeleton, m.joints) for m in (kicker, target)]
    assert max_penetration(bodies, [world(kicker), world(target)]).max() > 0.1
    limit = 10.0  # rad/s; the plan's ankle turns at most 7.2
    planned = angular_speeds(kicker.lrot, 60.0)
    ankle = kicker.joints.right_foot
    speeds = {}
    for hold in (PhysicsParams().hold_bend_speed, np.inf):
        out, particles = simulate_particles([kicker, target], [], 60.0, support,
                                            PhysicsParams(hold_bend_speed=hold),
                                            speed_limits=[limit, limit])
        speeds[hold] = angular_speeds(out[0].lrot, 60.0)
        if np.isfinite(hold):
            assert max_penetration(bodies, [world(m) for m in out]).max() <= 0.02
            assert max(np.linalg.norm(world(m) - p, axis=-1).max()
                       for m, p in zip(out, particles)) < 0.01
    held = speeds[PhysicsParams().hold_bend_speed]
    assert np.all(held <= np.maximum(limit, planned) + 1e-6)
    assert speeds[np.inf][:, ankle].max() > 2.0 * limit  # unheld, the stop spins the ankle
