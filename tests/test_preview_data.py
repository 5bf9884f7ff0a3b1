"""Tiny fighters for the preview tests: a 21-joint humanoid (CMU joint names), two teams.

``humanoid_shot`` builds a :class:`SolvedShot` from arrays; ``write_solved_stage`` writes the
same motion as a solved-shot stage (SkelRoots with FightAvatarAPI, SkelAnimations, FightEvent
prims and a camera), Z up in centimetres so the reader's unit conversion is exercised.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from usdfight.analysis.joints import detect_joints
from usdfight.motion.rotations import quat_from_yaw
from usdfight.motion.skeleton import Skeleton, fk
from usdfight.physics.bodies import fighter_capsules
from usdfight.records import Event, SolvedFighter, SolvedShot

_JOINTS = (
    ("Hips", -1, (0.0, 0.95, 0.0)),
    ("LeftUpLeg", 0, (0.09, -0.05, 0.0)), ("LeftLeg", 1, (0.0, -0.42, 0.0)),
    ("LeftFoot", 2, (0.0, -0.42, 0.0)), ("LeftToeBase", 3, (0.0, -0.05, 0.13)),
    ("RightUpLeg", 0, (-0.09, -0.05, 0.0)), ("RightLeg", 5, (0.0, -0.42, 0.0)),
    ("RightFoot", 6, (0.0, -0.42, 0.0)), ("RightToeBase", 7, (0.0, -0.05, 0.13)),
    ("Spine", 0, (0.0, 0.12, 0.0)), ("Spine1", 9, (0.0, 0.22, 0.0)),
    ("Neck1", 10, (0.0, 0.2, 0.0)), ("Head", 11, (0.0, 0.1, 0.0)),
    ("LeftShoulder", 10, (0.05, 0.17, 0.0)), ("LeftArm", 13, (0.13, 0.0, 0.0)),
    ("LeftForeArm", 14, (0.0, -0.28, 0.0)), ("LeftHand", 15, (0.0, -0.25, 0.0)),
    ("RightShoulder", 10, (-0.05, 0.17, 0.0)), ("RightArm", 17, (-0.13, 0.0, 0.0)),
    ("RightForeArm", 18, (0.0, -0.28, 0.0)), ("RightHand", 19, (0.0, -0.25, 0.0)),
)
FIRST_TIME_CODE = 1001.0
FPS = 24.0


def humanoid() -> Skeleton:
    """The 21-joint test skeleton, metres, Y up."""
    return Skeleton(tuple(j[0] for j in _JOINTS), np.array([j[1] for j in _JOINTS]),
                    np.array([j[2] for j in _JOINTS]))


def humanoid_motion(frames: int, start_x: float, heading: float,
                    phase: float) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations ``(F, J, 4)`` and translations ``(F, J, 3)``: a fighter bobbing and
    punching while stepping toward +x by 0.3 m."""
    skeleton = humanoid()
    lrot = np.tile([0.0, 0.0, 0.0, 1.0], (frames, skeleton.joint_count, 1))
    lpos = np.tile(skeleton.offsets, (frames, 1, 1))
    t = np.arange(frames) / FPS
    lpos[:, 0, 0] = start_x + 0.3 * np.sin(2 * np.pi * 0.5 * t + phase)
    lpos[:, 0, 1] = 0.95 + 0.03 * np.sin(2 * np.pi * 2.0 * t)
    lrot[:, 0] = quat_from_yaw(np.full(frames, heading))
    swing = 0.8 * np.sin(2 * np.pi * 1.5 * t + phase)  # shoulder pitch, radians
    for arm, sign in ((14, 1.0), (18, -1.0)):
        angle = -1.2 + sign * swing
        lrot[:, arm] = np.stack([np.sin(angle / 2), np.zeros(frames), np.zeros(frames),
                                 np.cos(angle / 2)], axis=-1)
    return lrot, lpos


def fighter_specs(frames: int) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """``(prim path, team, lrot, lpos)`` of the two test fighters facing each other."""
    red = humanoid_motion(frames, -0.7, np.pi / 2, 0.0)
    blue = humanoid_motion(frames, 0.7, -np.pi / 2, 1.3)
    return [("/World/Red1", "red", *red), ("/World/Blue1", "blue", *blue)]


def shot_events(gpos_blue: np.ndarray) -> list[Event]:
    """A launch at frame 2 and a hit on Blue1's head at frame 9 (seconds from frame 0)."""
    head = humanoid().index("Head")
    return [Event(2 / FPS, "launch", "/World/Red1", "/World/Blue1", "jab"),
            Event(9 / FPS, "hit", "/World/Red1", "/World/Blue1", "jab", 3.0,
                  tuple(gpos_blue[9, head].tolist()), (5.0, 0.0, 0.0))]


def humanoid_shot(frames: int = 16) -> SolvedShot:
    """Two fighters of two teams as a :class:`SolvedShot` built from arrays."""
    skeleton = humanoid()
    joints = detect_joints(skeleton)
    pairs, along, radii = fighter_capsules(skeleton, joints)
    fighters = []
    for path, team, lrot, lpos in fighter_specs(frames):
        gpos = fk(lrot, lpos, skeleton.parents)[1]
        fighters.append(SolvedFighter(path, team, gpos, pairs, radii, joints.head, along))
    events = shot_events(fighters[1].gpos)
    return SolvedShot("testshot", FIRST_TIME_CODE + np.arange(frames), FPS, fighters, events)


def write_solved_stage(path: Path, frames: int = 16) -> Path:
    """Write the test fighters as a solved shot stage: Z up, centimetres, 24 fps, a camera."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel

    from usdfight.usd.schemas import ensure_registered
    from usdfight.usd.skel import author_animation, author_skeleton

    ensure_registered()
    skeleton = humanoid()
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(FPS)
    stage.SetFramesPerSecond(FPS)
    stage.SetStartTimeCode(FIRST_TIME_CODE)
    stage.SetEndTimeCode(FIRST_TIME_CODE + frames - 1)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    time_codes = FIRST_TIME_CODE + np.arange(frames)
    gpos_by_path = {}
    for prim_path, team, lrot, lpos in fighter_specs(frames):
        root = UsdSkel.Root.Define(stage, prim_path)
        root.GetPrim().ApplyAPI("FightAvatarAPI")
        root.GetPrim().CreateAttribute("fight:team", Sdf.ValueTypeNames.Token,
                                       custom=False, variability=Sdf.VariabilityUniform).Set(team)
        usd_skeleton = author_skeleton(stage, f"{prim_path}/Skeleton", skeleton, "Z", 0.01)
        animation = author_animation(stage, f"{prim_path}/Animation", skeleton, lrot, lpos,
                                     time_codes, "Z", 0.01)
        binding = UsdSkel.BindingAPI.Apply(usd_skeleton.GetPrim())
        binding.CreateAnimationSourceRel().SetTargets([animation.GetPath()])
        gpos_by_path[prim_path] = fk(lrot, lpos, skeleton.parents)[1]
    UsdGeom.Scope.Define(stage, "/World/FightEvents")
    for index, event in enumerate(shot_events(gpos_by_path["/World/Blue1"])):
        prim = stage.DefinePrim(f"/World/FightEvents/e{index:03d}", "FightEvent")
        prim.CreateAttribute("fight:time", Sdf.ValueTypeNames.Double).Set(
            FIRST_TIME_CODE + event.time * FPS)
        prim.CreateAttribute("fight:kind", Sdf.ValueTypeNames.Token).Set(event.kind)
        prim.CreateAttribute("fight:action", Sdf.ValueTypeNames.String).Set(event.action)
        prim.CreateAttribute("fight:damage", Sdf.ValueTypeNames.Float).Set(event.damage)
        x, y, z = (np.array(event.point) * 100.0).tolist()  # Y-up metres to Z-up centimetres
        prim.CreateAttribute("fight:impactPoint", Sdf.ValueTypeNames.Point3f).Set(
            Gf.Vec3f(x, -z, y))
        prim.CreateRelationship("fight:actor").SetTargets([event.actor])
        prim.CreateRelationship("fight:target").SetTargets([event.target])
    camera = UsdGeom.Camera.Define(stage, "/World/Cam")
    # 6 m back along -Y (Z-up), 1.5 m up, looking along +Y: rotate +90 degrees about X.
    camera.AddTranslateOp().Set(Gf.Vec3d(0.0, -600.0, 150.0))
    camera.AddRotateXOp().Set(90.0)
    camera.CreateFocalLengthAttr(24.0)
    camera.CreateFocusDistanceAttr(600.0)
    stage.GetRootLayer().Save()
    return path


def test_the_test_humanoid_has_every_role_joint_and_a_physics_body():
    skeleton = humanoid()
    joints = detect_joints(skeleton)
    pairs, along, radii = fighter_capsules(skeleton, joints)
    assert skeleton.names[joints.head] == "Head"
    assert pairs.shape[0] == radii.shape[0] == along.shape[0] >= 15
    assert (radii >= 0.04).all()
