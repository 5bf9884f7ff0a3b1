"""The one reader of solved shots: ``shot_solved.usda`` into a
:class:`~usdfight.records.SolvedShot` (joints, capsule bodies, events, a camera).

The composed stage is read the way any DCC would: fighters are the prims with
``FightAvatarAPI`` (team from ``fight:team``), each drawn from its Skeleton's joint world
transforms as UsdSkel computes them (``UsdSkel.Cache`` and ``SkeletonQuery``, stage and cache
kept alive while querying), optionally with the joints' local rotations (what the physics
benchmark judges the written motion by); events are the ``FightEvent`` prims; frames are
the stage's start to end time codes, one per time code. Everything is turned into metres,
Y up, and seconds from the first frame here, once. A named ``UsdGeom.Camera`` is sampled per
frame. The preview renders what this returns and never opens USD itself.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdSkel
from scipy.spatial.transform import Rotation

from usdfight.errors import BadInput, JointsNotFound, MalformedStage
from usdfight.frames import in_range
from usdfight.motion.joint_match import find_roles, joint_map_from_roles
from usdfight.motion.skeleton import Skeleton
from usdfight.physics.bodies import fighter_capsules
from usdfight.records import EVENT_KINDS, Event, SolvedCamera, SolvedFighter, SolvedShot
from usdfight.usd.stage import (
    attribute_value,
    open_stage,
    prims_of_type,
    prims_with_api,
    relationship_targets,
    stage_units,
)

log = logging.getLogger(__name__)


def to_core_points(points: np.ndarray, up_axis: str, metres_per_unit: float) -> np.ndarray:
    """``(..., 3)`` stage-space points to metres, Y up (Z up: ``(x, y, z) -> (x, z, -y)``)."""
    points = np.asarray(points, dtype=float) * metres_per_unit
    if up_axis == "Z":
        return np.stack([points[..., 0], points[..., 2], -points[..., 1]], axis=-1)
    return points


def read_solved(path: str | os.PathLike, camera: str | None = None,
                frames: tuple[float, float] | None = None,
                local_rotations: bool = False) -> SolvedShot:
    """The solved shot at ``path`` as arrays; ``camera`` names a UsdGeom.Camera prim to use.

    ``frames`` (first, last time code, inclusive) limits the frames read; with
    ``local_rotations`` every fighter's :attr:`~usdfight.records.SolvedFighter.lrot` is read
    too (UsdSkel's composed local joint transforms, scale removed). Raises
    :class:`MalformedStage` when the stage has no fighter or a fighter has no skeleton, and
    :class:`BadInput` for a camera path that is not a Camera or a range outside the shot.
    """
    stage = open_stage(path)
    up_axis, metres_per_unit, time_codes_per_second = stage_units(stage)
    start, end = float(stage.GetStartTimeCode()), float(stage.GetEndTimeCode())
    if not stage.HasAuthoredTimeCodeRange():
        raise MalformedStage(f"{path}: the stage authors no startTimeCode/endTimeCode; a solved "
                             "shot always does (is this the solve's output?)")
    time_codes = np.arange(start, end + 0.5, 1.0)
    if frames is not None:
        first, last = frames
        time_codes = time_codes[in_range(time_codes, frames)]
        if time_codes.size == 0:
            raise BadInput(f"--frames {first:g}:{last:g} selects no frame of {path} (it spans "
                           f"{start:g}:{end:g})")
    fighter_prims = sorted(prims_with_api(stage, "FightAvatarAPI"), key=lambda p: str(p.GetPath()))
    if not fighter_prims:
        raise MalformedStage(f"{path}: no prim has FightAvatarAPI, so there is no fighter to "
                             "draw; give the solved shot (shot_solved.usda)")
    cache = UsdSkel.Cache()
    memo: dict = {}  # bodies per skeleton and labels per library, shared by fighters
    fighters = [_read_fighter(path, stage, cache, memo, prim, time_codes, up_axis,
                              metres_per_unit, local_rotations)
                for prim in fighter_prims]
    events = _read_events(stage, time_codes[0], time_codes_per_second, up_axis, metres_per_unit)
    preview_camera = None
    if camera:
        preview_camera = read_camera(stage, path, camera, time_codes, up_axis, metres_per_unit)
    name = Path(path).stem
    name = name.removesuffix("_solved")
    return SolvedShot(name, time_codes, time_codes_per_second, fighters, events, preview_camera)


def _read_fighter(path, stage: Usd.Stage, cache: UsdSkel.Cache, memo: dict, prim: Usd.Prim,
                  time_codes: np.ndarray, up_axis: str, metres_per_unit: float,
                  local_rotations: bool) -> SolvedFighter:
    """World joint positions ``(F, J, 3)`` (metres, Y up), the capsule body and, when asked,
    the local joint rotations ``(F, J, 4)`` of one fighter."""
    root = UsdSkel.Root(prim)
    if not root:
        raise MalformedStage(f"{path}: fighter {prim.GetPath()} is a {prim.GetTypeName() or 'typeless prim'}, "
                             "not a SkelRoot; FightAvatarAPI belongs on the SkelRoot")
    cache.Populate(root, Usd.PrimDefaultPredicate)
    skeleton_prim = _bound_skeleton(prim)
    if skeleton_prim is None:
        raise MalformedStage(f"{path}: fighter {prim.GetPath()} has no Skeleton below it; the "
                             "solved fighter layer adds one with its SkelAnimation")
    query = cache.GetSkelQuery(UsdSkel.Skeleton(skeleton_prim))
    if not query:
        raise MalformedStage(f"{path}: Skeleton {skeleton_prim.GetPath()} of fighter "
                             f"{prim.GetPath()} is invalid (check its joints and transforms)")
    tokens = [str(token) for token in query.GetJointOrder()]
    gpos = np.empty((time_codes.size, len(tokens), 3))
    local = np.empty((time_codes.size, len(tokens), 4, 4)) if local_rotations else None
    for frame, time_code in enumerate(time_codes.tolist()):
        time = Usd.TimeCode(time_code)
        world = query.ComputeJointWorldTransforms(UsdGeom.XformCache(time))
        gpos[frame] = np.array(world, dtype=float).reshape(-1, 4, 4)[:, 3, :3]
        if local is not None:
            local[frame] = np.array(query.ComputeJointLocalTransforms(time),
                                    dtype=float).reshape(-1, 4, 4)
    gpos = to_core_points(gpos, up_axis, metres_per_unit)
    skeleton = _core_skeleton(query, tokens, up_axis, metres_per_unit)
    body_key = ("body", tuple(tokens), np.round(skeleton.offsets, 6).tobytes())
    if body_key not in memo:
        joints = _joint_map(skeleton, prim)
        memo[body_key] = (joints, *fighter_capsules(skeleton, joints))
    joints, pairs, along, radii = memo[body_key]
    team = str(attribute_value(prim, "fight:team", "") or "")
    head = joints.head if joints is not None else -1
    return SolvedFighter(str(prim.GetPath()), team, gpos, pairs, radii, head, along,
                         _action_labels(stage, prim, memo), tuple(tokens), skeleton.parents,
                         None if local is None else _rotations(local))


def _rotations(local: np.ndarray) -> np.ndarray:
    """``(F, J, 4)`` unit quaternions ``xyzw`` of ``(F, J, 4, 4)`` row-vector USD matrices."""
    # USD matrices act on row vectors: the rotation is the transpose of the 3x3 block.
    blocks = np.swapaxes(local[..., :3, :3], -1, -2).reshape(-1, 3, 3)
    blocks /= np.linalg.norm(blocks, axis=-2, keepdims=True)  # drop any scale
    return Rotation.from_matrix(blocks).as_quat().reshape(local.shape[:2] + (4,))


def _action_labels(stage: Usd.Stage, prim: Usd.Prim, memo: dict) -> dict[str, str]:
    """``fight:label`` of every FightAction in the fighter's library and reaction library."""
    libraries = tuple(str(target) for relationship in ("fight:reactionLibrary", "fight:library")
                      for target in relationship_targets(prim, relationship))
    key = ("labels", libraries)
    if key in memo:
        return memo[key]
    labels: dict[str, str] = {}
    memo[key] = labels
    for relationship in ("fight:reactionLibrary", "fight:library"):  # own library wins
        for target in relationship_targets(prim, relationship):
            library = stage.GetPrimAtPath(target)
            if not library:
                continue
            for action in Usd.PrimRange(library):
                if action.GetTypeName() == "FightAction":
                    labels[action.GetName()] = str(attribute_value(action, "fight:label",
                                                                   action.GetName()))
    return labels


def _bound_skeleton(prim: Usd.Prim) -> Usd.Prim | None:
    """The Skeleton drawn for a SkelRoot: one with an animation source, else the first."""
    first = None
    for child in Usd.PrimRange(prim):
        if not child.IsA(UsdSkel.Skeleton):
            continue
        if UsdSkel.BindingAPI(child).GetAnimationSourceRel().GetForwardedTargets():
            return child
        first = first or child
    return first


def _core_skeleton(query: UsdSkel.SkeletonQuery, tokens: list[str], up_axis: str,
                   metres_per_unit: float) -> Skeleton:
    """The rest skeleton (names, parents, offsets in metres) the body model is sized from."""
    parents = np.array(query.GetTopology().GetParentIndices(), dtype=np.int64)
    rest = np.array(query.ComputeJointLocalTransforms(Usd.TimeCode.Default(), True),
                    dtype=float).reshape(-1, 4, 4)
    offsets = rest[:, 3, :3] * metres_per_unit
    roots = parents < 0
    offsets[roots] = to_core_points(rest[roots, 3, :3], up_axis, metres_per_unit)
    linear = rest[:, :3, :3]
    if not np.allclose(linear[~roots], np.eye(3), atol=1e-9):
        # A production rig's joint orients: bake the rest pose into the offsets (the core's
        # identity-rest convention) so the body model is sized from where the joints stand.
        world = rest.copy()
        for j, parent in enumerate(parents):
            if parent >= 0:
                world[j] = rest[j] @ world[parent]
        positions = world[:, 3, :3]
        offsets[~roots] = to_core_points(positions[~roots] - positions[parents[~roots]],
                                         up_axis, metres_per_unit)
    leaves = [token.rsplit("/", 1)[-1] for token in tokens]
    names = leaves if len(set(leaves)) == len(leaves) else [t.replace("/", "_") for t in tokens]
    return Skeleton(tuple(names), parents, offsets)


def _joint_map(skeleton: Skeleton, prim: Usd.Prim):
    """Role joints by name, or ``None`` (bone capsules are drawn) when they cannot be found."""
    from usdfight.analysis.joints import detect_joints

    try:
        return detect_joints(skeleton)
    except JointsNotFound as exc:
        try:  # production rigs (mixamorig_, SMPL): the retargeting's role finder
            return joint_map_from_roles(find_roles(skeleton))
        except BadInput:
            log.warning("%s: %s; drawing one capsule per bone", prim.GetPath(), exc)
            return None


def _read_events(stage: Usd.Stage, first_time_code: float, time_codes_per_second: float,
                 up_axis: str, metres_per_unit: float) -> list[Event]:
    """Every FightEvent prim as an :class:`Event` (seconds from the first frame, metres, Y up)."""
    events = []
    for prim in prims_of_type(stage, "FightEvent"):
        kind = str(attribute_value(prim, "fight:kind", "launch"))
        if kind not in EVENT_KINDS:
            log.warning("%s: unknown event kind %r skipped", prim.GetPath(), kind)
            continue
        actors = relationship_targets(prim, "fight:actor")
        targets = relationship_targets(prim, "fight:target")
        time_code = float(attribute_value(prim, "fight:time", first_time_code))
        point = to_core_points(np.array(attribute_value(prim, "fight:impactPoint", (0, 0, 0)),
                                        dtype=float), up_axis, metres_per_unit)
        velocity = to_core_points(np.array(attribute_value(prim, "fight:impactVelocity",
                                                           (0, 0, 0)), dtype=float),
                                  up_axis, metres_per_unit)
        events.append(Event(
            time=float((time_code - first_time_code) / time_codes_per_second), kind=kind,
            actor=str(actors[0]) if actors else "", target=str(targets[0]) if targets else "",
            action=str(attribute_value(prim, "fight:action", "")),
            damage=float(attribute_value(prim, "fight:damage", 0.0)),
            point=tuple(point.tolist()), velocity=tuple(velocity.tolist()),
            attack=str(attribute_value(prim, "fight:attack", "")),
            effectiveness=float(attribute_value(prim, "fight:effectiveness", 0.0))))
    events.sort(key=lambda e: (e.time, e.actor))
    return events


def read_camera(stage: Usd.Stage, path, camera_path: str, time_codes: np.ndarray,
                up_axis: str, metres_per_unit: float) -> SolvedCamera:
    """Sample the UsdGeom.Camera at ``camera_path`` at every time code (metres, Y up).

    The vertical field of view comes from the camera's vertical aperture and focal length;
    the render keeps it and widens or narrows the horizontal one to the image's aspect.
    """
    prim = stage.GetPrimAtPath(camera_path)
    if not prim or not prim.IsA(UsdGeom.Camera):
        cameras = [str(p.GetPath()) for p in stage.Traverse() if p.IsA(UsdGeom.Camera)]
        known = f"cameras in the stage: {', '.join(cameras)}" if cameras else "the stage has none"
        raise BadInput(f"{path}: --camera {camera_path} is not a UsdGeom.Camera prim ({known})")
    usd_camera = UsdGeom.Camera(prim)
    positions, targets, ups, fovs = [], [], [], []
    for time_code in time_codes.tolist():
        gf_camera = usd_camera.GetCamera(Usd.TimeCode(time_code))
        frustum = gf_camera.frustum
        eye = np.array(frustum.GetPosition(), dtype=float)
        direction = np.array(frustum.ComputeViewDirection(), dtype=float)
        distance = gf_camera.focusDistance if gf_camera.focusDistance > 0 else 1.0 / metres_per_unit
        positions.append(eye)
        targets.append(eye + direction * distance)
        ups.append(np.array(frustum.ComputeUpVector(), dtype=float))
        fovs.append(float(gf_camera.GetFieldOfView(Gf.Camera.FOVVertical)))
    position = to_core_points(np.array(positions), up_axis, metres_per_unit)
    target = to_core_points(np.array(targets), up_axis, metres_per_unit)
    up = to_core_points(np.array(ups), up_axis, 1.0)
    return SolvedCamera(position, target, up, np.array(fovs), name=camera_path)
