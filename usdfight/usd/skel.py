"""UsdSkel skeletons and animations to and from the core's arrays (metres, Y up).

The core keeps joint transforms as local rotations ``lrot`` ``(F, J, 4)`` (x, y, z, w) and
local translations ``lpos`` ``(F, J, 3)`` in metres, Y up. A stage may be Z up and in other
units (``metersPerUnit`` 0.01 for centimetres): on the way out every joint translation is
divided by the stage's metres per unit and each root joint's transform is turned from Y up to
the stage's up axis (a +90 degree turn about X for Z up); on the way in the same is undone,
and the Skeleton prim's own world transform (a placed SkelRoot) is folded into the roots, so
a read :class:`~usdfight.motion.skeleton.Clip` holds world motion.

Joint tokens are the skeleton's joint paths (``Hips/Spine/Chest``) with every name made a
valid USD identifier and unique (see :func:`joint_tokens`); a Skeleton and the animations
written for it always share the same tokens. Every animation authors translations,
rotations and scales on every time code (USD_NOTES: without scales UsdSkel's joint transforms
come back empty).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt
from scipy.spatial.transform import Rotation

from usdfight.errors import BadInput, MalformedStage, WriteFailed
from usdfight.fileio import AtomicFiles, atomic_path
from usdfight.motion.rotations import quat_apply, quat_mul, quat_normalize
from usdfight.motion.skeleton import Clip, Skeleton, fk
from usdfight.usd.stage import open_stage, quiet_usd_diagnostics

log = logging.getLogger(__name__)

_Y_TO_Z = np.array([np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)])
"""Quaternion (x, y, z, w) turning Y-up space into Z-up space: +90 degrees about X."""
NOISE = 1e-9
"""Written rotation components and translations smaller than this are written as 0."""


def up_axis_rotation(up_axis: str) -> np.ndarray:
    """``(4,)`` quaternion taking the core's Y-up space to a stage whose upAxis is ``up_axis``."""
    if up_axis == "Y":
        return np.array([0.0, 0.0, 0.0, 1.0])
    if up_axis == "Z":
        return _Y_TO_Z.copy()
    raise BadInput(f"upAxis {up_axis!r} is not supported: use 'Y' or 'Z'")


def joint_names(skeleton: Skeleton) -> list[str]:
    """Joint names of ``skeleton`` made valid, unique USD identifiers (``mixamorig:Hips`` ->
    ``mixamorig_Hips``), index for index."""
    used: set[str] = set()
    out: list[str] = []
    for name in skeleton.names:
        base = Tf.MakeValidIdentifier(str(name)) or "joint"
        candidate, count = base, 1
        while candidate in used:
            candidate = f"{base}_{count}"
            count += 1
        used.add(candidate)
        out.append(candidate)
    return out


def joint_tokens(skeleton: Skeleton) -> list[str]:
    """UsdSkel joint paths of ``skeleton`` (``Hips/Spine``) built from :func:`joint_names`."""
    names = joint_names(skeleton)
    out: list[str] = []
    for j, parent in enumerate(skeleton.parents):
        out.append(names[j] if parent < 0 else f"{out[parent]}/{names[j]}")
    return out


def core_to_stage(lrot: np.ndarray, lpos: np.ndarray, parents: np.ndarray, up_axis: str = "Y",
                  metres_per_unit: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Local joint transforms ``(..., J, 4)``/``(..., J, 3)`` from metres, Y up, to stage units
    and up axis: translations divided by ``metres_per_unit``, root joints turned up."""
    _check_units(metres_per_unit)
    up = up_axis_rotation(up_axis)
    return _rigid_to_roots(lrot, lpos, parents, up, 1.0 / metres_per_unit, np.zeros(3))


def stage_to_core(lrot: np.ndarray, lpos: np.ndarray, parents: np.ndarray, up_axis: str = "Y",
                  metres_per_unit: float = 1.0,
                  placement: Gf.Matrix4d | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Local joint transforms ``(..., J, 4)``/``(..., J, 3)`` in stage units and up axis to
    metres, Y up; ``placement`` (the Skeleton prim's local-to-world matrix, stage units) is
    folded into the root joints first."""
    _check_units(metres_per_unit)
    rotation, scale, translation = _factor_placement(placement)
    lrot, lpos = _rigid_to_roots(lrot, lpos, parents, rotation, scale, translation)
    down = up_axis_rotation(up_axis) * np.array([-1.0, -1.0, -1.0, 1.0])
    return _rigid_to_roots(lrot, lpos, parents, down, metres_per_unit, np.zeros(3))


def place_in_core(lrot: np.ndarray, lpos: np.ndarray, parents: np.ndarray,
                  placement: Gf.Matrix4d | np.ndarray | None, up_axis: str = "Y",
                  metres_per_unit: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Core local transforms ``(..., J, 4)``/``(..., J, 3)`` moved by ``placement``, a
    row-vector local-to-world matrix in the units and up axis of the stage that holds it."""
    _check_units(metres_per_unit)
    rotation, scale, translation = _factor_placement(placement)
    up = up_axis_rotation(up_axis)
    down = up * np.array([-1.0, -1.0, -1.0, 1.0])
    core_rotation = quat_mul(down, quat_mul(rotation, up))
    core_translation = quat_apply(down, translation) * metres_per_unit
    return _rigid_to_roots(lrot, lpos, parents, core_rotation, scale, core_translation)


def author_skeleton(stage: Usd.Stage, path: str, skeleton: Skeleton, up_axis: str = "Y",
                    metres_per_unit: float = 1.0,
                    rest_lrot: np.ndarray | None = None) -> UsdSkel.Skeleton:
    """Define a UsdSkel Skeleton at ``path`` for ``skeleton`` (offsets in metres, Y up).

    ``joints`` are :func:`joint_tokens`; ``restTransforms`` are local and ``bindTransforms``
    world, both in the stage's units and up axis given by ``up_axis`` and ``metres_per_unit``.
    ``rest_lrot`` ``(J, 4)`` sets rest rotations (identity by default, the BVH rest pose).
    """
    joint_count = skeleton.joint_count
    if rest_lrot is None:
        rest_lrot = np.tile([0.0, 0.0, 0.0, 1.0], (joint_count, 1))
    rest_lrot = np.asarray(rest_lrot, dtype=float)
    if rest_lrot.shape != (joint_count, 4):
        raise BadInput(f"rest rotations for Skeleton {path} are shaped {rest_lrot.shape}, "
                       f"expected ({joint_count}, 4)")
    stage_lrot, stage_lpos = core_to_stage(rest_lrot, skeleton.offsets, skeleton.parents,
                                           up_axis, metres_per_unit)
    world_rot, world_pos = fk(stage_lrot, stage_lpos, skeleton.parents)
    usd_skeleton = UsdSkel.Skeleton(define_leaf(stage, path, "Skeleton"))
    usd_skeleton.CreateJointsAttr(Vt.TokenArray(joint_tokens(skeleton)))
    usd_skeleton.CreateJointNamesAttr(Vt.TokenArray(joint_names(skeleton)))
    usd_skeleton.CreateRestTransformsAttr(_matrices(stage_lrot, stage_lpos))
    usd_skeleton.CreateBindTransformsAttr(_matrices(world_rot, world_pos))
    return usd_skeleton


def author_animation(stage: Usd.Stage, path: str, skeleton: Skeleton, lrot: np.ndarray,
                     lpos: np.ndarray, time_codes: np.ndarray, up_axis: str = "Y",
                     metres_per_unit: float = 1.0,
                     placement: Gf.Matrix4d | np.ndarray | None = None,
                     tokens: tuple[str, ...] | None = None) -> UsdSkel.Animation:
    """Define a SkelAnimation at ``path`` from ``lrot`` ``(F, J, 4)`` and ``lpos`` ``(F, J, 3)``
    (metres, Y up, world) sampled at ``time_codes`` ``(F,)``.

    Translations, rotations and scales (all ones) are authored at every time code, in the
    stage's units and up axis, with joint tokens identical to :func:`author_skeleton`'s.
    ``placement`` is the bound Skeleton prim's local-to-world matrix (stage units, row
    vectors, e.g. a placed SkelRoot's): its inverse is folded into the roots so the composed
    joints land on the given world motion. ``tokens`` replaces the joint tokens (a
    production Skeleton's own, in the skeleton's joint order).
    """
    lrot = np.asarray(lrot, dtype=float)
    lpos = np.asarray(lpos, dtype=float)
    time_codes = np.asarray(time_codes, dtype=float)
    joint_count = skeleton.joint_count
    frames = time_codes.shape[0]
    if lrot.shape != (frames, joint_count, 4) or lpos.shape != (frames, joint_count, 3):
        raise BadInput(f"animation {path}: rotations {lrot.shape} and translations {lpos.shape} "
                       f"do not match {frames} time codes and {joint_count} joints")
    stage_lrot, stage_lpos = core_to_stage(quat_normalize(lrot), lpos, skeleton.parents,
                                           up_axis, metres_per_unit)
    if placement is not None:
        rotation, scale, translation = _factor_placement(placement)
        inverse = rotation * np.array([-1.0, -1.0, -1.0, 1.0])
        stage_lrot, stage_lpos = _rigid_to_roots(stage_lrot, stage_lpos - np.where(
            (skeleton.parents < 0)[:, None], translation, 0.0), skeleton.parents, inverse,
            1.0 / scale, np.zeros(3))
    rotations = _canonical(stage_lrot)
    translations = _canonical(stage_lpos)
    scales = Vt.Vec3hArray.FromNumpy(np.ones((joint_count, 3), dtype=np.float16))
    animation = UsdSkel.Animation(define_leaf(stage, path, "SkelAnimation"))
    animation.CreateJointsAttr(Vt.TokenArray(list(tokens) if tokens is not None
                                             else joint_tokens(skeleton)))
    translations_attr = animation.CreateTranslationsAttr()
    rotations_attr = animation.CreateRotationsAttr()
    scales_attr = animation.CreateScalesAttr()
    with Sdf.ChangeBlock():
        for frame, time in enumerate(time_codes.tolist()):
            code = Usd.TimeCode(time)
            translations_attr.Set(Vt.Vec3fArray.FromNumpy(translations[frame]), code)
            rotations_attr.Set(Vt.QuatfArray.FromNumpy(rotations[frame]), code)
            scales_attr.Set(scales, code)
    return animation


def _canonical(values: np.ndarray) -> np.ndarray:
    """``values`` as float32 with rounding noise (magnitude under :data:`NOISE`) set to 0.

    Components that are zero in exact arithmetic come out of trigonometry as +-1e-17 or so,
    with a sign that depends on the machine's math library; writing them as 0 keeps layers
    byte-identical from one machine to the next.
    """
    out = values.astype(np.float32)
    out[np.abs(out) < NOISE] = 0.0
    return out


def read_animation(path: str | os.PathLike, prim_path: str | None = None) -> Clip:
    """Read a SkelAnimation of the stage at ``path`` as a :class:`Clip` in metres, Y up.

    Takes the first SkelAnimation in prim order, or the one at ``prim_path``. The skeleton is
    the Skeleton whose ``skel:animationSource`` targets it, else one with the same joints.
    Frames are the animation's time samples (one time code apart at the stage's
    ``timeCodesPerSecond``, which becomes the clip's fps); joints the animation leaves out
    keep their rest transform. ``clip.meta`` records the source, prims, first time code, up
    axis and metres per unit.
    """
    stage = open_stage(path)
    animation_prim = _find_animation(stage, path, prim_path)
    skeleton_prim = _find_skeleton(stage, path, animation_prim)
    usd_skeleton = UsdSkel.Skeleton(skeleton_prim)
    tokens = [str(t) for t in usd_skeleton.GetJointsAttr().Get() or []]
    if not tokens:
        raise MalformedStage(f"{path}: Skeleton {skeleton_prim.GetPath()} has no joints; "
                             "author its 'joints' attribute")
    skeleton, rest_rot, rest_pos = _skeleton_from_prim(path, usd_skeleton, tokens)
    times = _sample_times(UsdSkel.Animation(animation_prim))
    stage_lrot, stage_lpos = _animation_arrays(path, UsdSkel.Animation(animation_prim), tokens,
                                               rest_rot, rest_pos, times)
    up_axis, metres_per_unit = authored_units(UsdSkel.Animation(animation_prim)
                                              .GetRotationsAttr())
    first = Usd.TimeCode(times[0]) if times else Usd.TimeCode.Default()
    placement = UsdGeom.Xformable(skeleton_prim).ComputeLocalToWorldTransform(first)
    lrot, lpos = stage_to_core(stage_lrot, stage_lpos, skeleton.parents, up_axis,
                               metres_per_unit)
    lrot, lpos = place_in_core(lrot, lpos, skeleton.parents, placement,
                               str(UsdGeom.GetStageUpAxis(stage)),
                               float(UsdGeom.GetStageMetersPerUnit(stage)))
    fps = float(stage.GetTimeCodesPerSecond())
    step = float(np.median(np.diff(times))) if len(times) > 1 else 1.0
    start = float(times[0]) if times else float(stage.GetStartTimeCode())
    meta = {"source": str(path), "animation": str(animation_prim.GetPath()),
            "skeleton": str(skeleton_prim.GetPath()), "start_time_code": start,
            "time_code_step": step, "up_axis": up_axis, "metres_per_unit": metres_per_unit,
            "time_codes_per_second": fps}
    return Clip(skeleton, quat_normalize(lrot), lpos, fps / step,
                str(animation_prim.GetPath()), meta)


def write_take(path: str | os.PathLike, clip: Clip, up_axis: str = "Y",
               metres_per_unit: float = 1.0, start_time_code: float | None = None,
               root_name: str = "Take") -> Path:
    """Write ``clip`` as a take file (``.usda`` or ``.usdc``): SkelRoot ``/<root_name>`` with
    a Skeleton and its bound SkelAnimation, atomically.

    Authors upAxis, metersPerUnit, timeCodesPerSecond and framesPerSecond (the clip's fps),
    start and end time codes and defaultPrim. Frames go on consecutive time codes from
    ``start_time_code`` (the clip's ``meta["start_time_code"]`` or 0 by default).
    """
    path = Path(path)
    if path.suffix not in (".usda", ".usdc", ".usd"):
        raise BadInput(f"{path}: a take file must end in .usda, .usdc or .usd")
    if start_time_code is None:
        start_time_code = float(clip.meta.get("start_time_code", 0.0))
    stage = Usd.Stage.CreateInMemory()
    time_codes = start_time_code + np.arange(clip.frame_count, dtype=float)
    _author_stage_metadata(stage, up_axis, metres_per_unit, clip.fps, time_codes)
    root_path = Sdf.Path.absoluteRootPath.AppendChild(Tf.MakeValidIdentifier(root_name))
    root = UsdSkel.Root.Define(stage, root_path)
    stage.SetDefaultPrim(root.GetPrim())
    usd_skeleton = author_skeleton(stage, str(root_path.AppendChild("Skeleton")), clip.skeleton,
                                   up_axis, metres_per_unit)
    animation = author_animation(stage, str(root_path.AppendChild("Animation")), clip.skeleton,
                                 clip.lrot, clip.lpos, time_codes, up_axis, metres_per_unit)
    binding = UsdSkel.BindingAPI.Apply(usd_skeleton.GetPrim())
    binding.CreateAnimationSourceRel().SetTargets([animation.GetPath()])
    export_layer(stage.GetRootLayer(), path)
    return path


def define_leaf(stage: Usd.Stage, path: str, type_name: str) -> Usd.Prim:
    """A ``def`` of ``type_name`` at ``path`` in the edit target, ancestors left as ``over``s.

    ``Usd.Stage.DefinePrim`` would turn undefined ancestors of a delta layer into typeless
    ``def``s (USD_NOTES), which would shadow the shot's own prims.
    """
    layer = stage.GetEditTarget().GetLayer()
    spec = Sdf.CreatePrimInLayer(layer, Sdf.Path(path))
    spec.specifier = Sdf.SpecifierDef
    spec.typeName = type_name
    return stage.GetPrimAtPath(path)


def authored_units(attribute: Usd.Attribute) -> tuple[str, float]:
    """``(up_axis, metres_per_unit)`` of the layer holding ``attribute``'s strongest opinion.

    A take or library referenced into a shot keeps its own units: references do not rescale
    values, so data must be read in the units of the layer that authored it. Falls back to
    the composed stage's metadata when that layer authors none.
    """
    stage = attribute.GetPrim().GetStage()
    up_axis = str(UsdGeom.GetStageUpAxis(stage))
    metres_per_unit = float(UsdGeom.GetStageMetersPerUnit(stage))
    stack = attribute.GetPropertyStack(Usd.TimeCode.Default()) if attribute else []
    if stack:
        root = stack[0].layer.pseudoRoot
        if root.HasInfo(UsdGeom.Tokens.upAxis):
            up_axis = str(root.GetInfo(UsdGeom.Tokens.upAxis))
        if root.HasInfo(UsdGeom.Tokens.metersPerUnit):
            metres_per_unit = float(root.GetInfo(UsdGeom.Tokens.metersPerUnit))
    return up_axis, metres_per_unit


def export_layer(layer: Sdf.Layer, path: str | os.PathLike,
                 into: AtomicFiles | None = None) -> None:
    """Export ``layer`` to ``path`` atomically (format from the suffix); with ``into``, as
    one of a set of files replaced together (:func:`usdfight.fileio.atomic_files`)."""
    if into is not None:
        _export_to(layer, into.path(path), path)
        return
    with atomic_path(path) as temp:
        _export_to(layer, temp, path)


def _export_to(layer: Sdf.Layer, temp: Path, path: str | os.PathLike) -> None:
    """``layer.Export`` to ``temp``; :class:`WriteFailed` naming ``path`` when USD cannot."""
    with quiet_usd_diagnostics():  # USD's own error text goes to the debug log
        written = layer.Export(str(temp))
    if not written:
        raise WriteFailed(f"{path}: cannot write it (USD could not export the layer: the disk "
                          "may be full or the folder not writable); free space or write "
                          "elsewhere")


# --- helpers ---------------------------------------------------------------------------


def _author_stage_metadata(stage: Usd.Stage, up_axis: str, metres_per_unit: float, fps: float,
                           time_codes: np.ndarray) -> None:
    """Author upAxis, metersPerUnit, time code rates and the time code range."""
    up_axis_rotation(up_axis)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up_axis == "Z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, float(metres_per_unit))
    stage.SetTimeCodesPerSecond(float(fps))
    stage.SetFramesPerSecond(float(fps))
    stage.SetStartTimeCode(float(time_codes[0]))
    stage.SetEndTimeCode(float(time_codes[-1]))


def _check_units(metres_per_unit: float) -> None:
    if not metres_per_unit > 0.0:
        raise BadInput(f"metersPerUnit {metres_per_unit} must be positive (1 for metres, "
                       "0.01 for centimetres)")


def _rigid_to_roots(lrot: np.ndarray, lpos: np.ndarray, parents: np.ndarray,
                    rotation: np.ndarray, scale: float,
                    translation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Apply ``x -> scale * rotation(x) + translation`` to the space the roots live in.

    Root joints get the rotation prepended and their translation mapped; every other joint
    keeps its rotation and has its translation scaled (a uniform scale of the whole body).
    """
    lrot = np.array(lrot, dtype=float, copy=True)
    lpos = np.array(lpos, dtype=float, copy=True) * scale
    roots = np.asarray(parents) < 0
    lrot[..., roots, :] = quat_mul(rotation, lrot[..., roots, :])
    lpos[..., roots, :] = quat_apply(rotation, lpos[..., roots, :]) + translation
    return lrot, lpos


def _factor_placement(placement: Gf.Matrix4d | np.ndarray | None) -> tuple[np.ndarray, float, np.ndarray]:
    """Rotation quaternion, uniform scale and translation of a row-vector Gf matrix."""
    if placement is None:
        return np.array([0.0, 0.0, 0.0, 1.0]), 1.0, np.zeros(3)
    matrix = np.array(placement, dtype=float)
    linear = matrix[:3, :3].T  # column-vector convention
    determinant = float(np.linalg.det(linear))
    if determinant <= 0.0:
        raise MalformedStage("a Skeleton's world transform mirrors or collapses it; remove the "
                             "negative or zero scale from its xform")
    scale = determinant ** (1.0 / 3.0)
    if not np.allclose(linear.T @ linear, np.eye(3) * scale * scale, atol=1e-6 * scale * scale):
        log.warning("a Skeleton's world transform has non-uniform scale or shear; using its "
                    "nearest rotation and mean scale")
    rotation = Rotation.from_matrix(linear / scale).as_quat()
    return rotation, scale, matrix[3, :3].copy()


def _matrices(rot: np.ndarray, pos: np.ndarray) -> Vt.Matrix4dArray:
    """``(J, 4)`` rotations and ``(J, 3)`` translations as row-vector Gf matrices."""
    count = rot.shape[0]
    out = np.zeros((count, 4, 4))
    out[:, :3, :3] = np.transpose(Rotation.from_quat(rot).as_matrix(), (0, 2, 1))
    out[:, 3, :3] = pos
    out[:, 3, 3] = 1.0
    return Vt.Matrix4dArray.FromNumpy(out)


def _decompose(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(J, 4, 4)`` row-vector matrices to ``(J, 4)`` rotations and ``(J, 3)`` translations."""
    linear = np.transpose(matrices[:, :3, :3], (0, 2, 1))
    scales = np.linalg.norm(linear, axis=1, keepdims=True)
    rotation = Rotation.from_matrix(linear / np.where(scales > 1e-12, scales, 1.0)).as_quat()
    return rotation, matrices[:, 3, :3].copy()


def _find_animation(stage: Usd.Stage, path, prim_path: str | None) -> Usd.Prim:
    if prim_path is not None:
        prim = stage.GetPrimAtPath(prim_path)
        if not prim or not prim.IsA(UsdSkel.Animation):
            raise BadInput(f"{path}: no SkelAnimation at {prim_path}; name a SkelAnimation "
                           "prim of the stage")
        return prim
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Animation):
            return prim
    raise BadInput(f"{path}: the stage holds no SkelAnimation prim; give a take with "
                   "UsdSkel animation")


def _find_skeleton(stage: Usd.Stage, path, animation_prim: Usd.Prim) -> Usd.Prim:
    """The Skeleton bound to ``animation_prim``, else one with the same joints."""
    anim_path = animation_prim.GetPath()
    anim_joints = {str(t) for t in UsdSkel.Animation(animation_prim).GetJointsAttr().Get() or []}
    same_joints = None
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Skeleton):
            continue
        source = UsdSkel.BindingAPI(prim).GetAnimationSourceRel()
        if source and anim_path in source.GetForwardedTargets():
            return prim
        joints = {str(t) for t in UsdSkel.Skeleton(prim).GetJointsAttr().Get() or []}
        if same_joints is None and anim_joints and anim_joints <= joints:
            same_joints = prim
    if same_joints is not None:
        return same_joints
    raise MalformedStage(f"{path}: no Skeleton binds SkelAnimation {anim_path} or shares its "
                         "joints; bind one with skel:animationSource")


def _skeleton_from_prim(path, usd_skeleton: UsdSkel.Skeleton,
                        tokens: list[str]) -> tuple[Skeleton, np.ndarray, np.ndarray]:
    """Core skeleton (offsets in metres, Y up, from the units of the layer authoring the rest
    transforms) and the rest rotations and translations as authored."""
    prim_path = usd_skeleton.GetPath()
    topology = UsdSkel.Topology(Vt.TokenArray(tokens))
    valid, reason = topology.Validate()
    if not valid:
        raise MalformedStage(f"{path}: Skeleton {prim_path} has invalid joints ({reason})")
    parents = np.array(topology.GetParentIndices(), dtype=np.int64)
    rest = usd_skeleton.GetRestTransformsAttr().Get()
    rest_rot, rest_pos = rest_transforms(usd_skeleton, parents, f"{path}: Skeleton {prim_path}")
    leaves = [token.rsplit("/", 1)[-1] for token in tokens]
    names = leaves if len(set(leaves)) == len(leaves) else [t.replace("/", "_") for t in tokens]
    rest_attribute = usd_skeleton.GetRestTransformsAttr()
    if rest is None or len(rest) != len(tokens):
        rest_attribute = usd_skeleton.GetBindTransformsAttr()
    _, offsets = stage_to_core(rest_rot, rest_pos, parents, *authored_units(rest_attribute))
    return Skeleton(tuple(names), parents, offsets), rest_rot, rest_pos


def rest_transforms(usd_skeleton: UsdSkel.Skeleton, parents: np.ndarray,
                    where: str) -> tuple[np.ndarray, np.ndarray]:
    """``(J, 4)`` rest local rotations and ``(J, 3)`` translations of a Skeleton as authored
    (stage units and up axis): its restTransforms, else local transforms of its
    bindTransforms; raises :class:`MalformedStage` starting with ``where`` without either."""
    count = len(parents)
    rest = usd_skeleton.GetRestTransformsAttr().Get()
    if rest is not None and len(rest) == count:
        return _decompose(np.array(rest, dtype=float))
    bind = usd_skeleton.GetBindTransformsAttr().Get()
    if bind is None or len(bind) != count:
        raise MalformedStage(f"{where} has neither restTransforms nor bindTransforms for its "
                             f"{count} joints; author them")
    world = np.array(bind, dtype=float)
    local = world.copy()
    for j, parent in enumerate(parents):
        if parent >= 0:
            local[j] = world[j] @ np.linalg.inv(world[parent])
    return _decompose(local)


def define_mesh(stage: Usd.Stage, path: str, points: np.ndarray, face_vertex_counts: np.ndarray,
                face_vertex_indices: np.ndarray) -> UsdGeom.Mesh:
    """A polygonal Mesh leaf at ``path`` (:func:`define_leaf`): ``(V, 3)`` points in stage
    units, its faces, no subdivision, and its extent."""
    mesh = UsdGeom.Mesh(define_leaf(stage, path, "Mesh"))
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(face_vertex_counts.astype(np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(face_vertex_indices.astype(np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    low, high = points.min(axis=0), points.max(axis=0)
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*low.tolist()), Gf.Vec3f(*high.tolist())]))
    return mesh


def _sample_times(animation: UsdSkel.Animation) -> list[float]:
    """Union of the time samples of the animation's translations and rotations."""
    times: set[float] = set()
    for attr in (animation.GetTranslationsAttr(), animation.GetRotationsAttr()):
        if attr:
            times.update(attr.GetTimeSamples())
    return sorted(times)


def _animation_arrays(path, animation: UsdSkel.Animation, tokens: list[str],
                      rest_rot: np.ndarray, rest_pos: np.ndarray,
                      times: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Stage-space ``(F, J, 4)`` rotations and ``(F, J, 3)`` translations over ``times``."""
    anim_tokens = [str(t) for t in animation.GetJointsAttr().Get() or []]
    index = {token: i for i, token in enumerate(tokens)}
    mapped = [(a, index[t]) for a, t in enumerate(anim_tokens) if t in index]
    if not mapped:
        raise MalformedStage(f"{path}: SkelAnimation {animation.GetPath()} animates none of its "
                             "Skeleton's joints; make its joints match the Skeleton's")
    anim_index = np.array([a for a, _ in mapped])
    skel_index = np.array([j for _, j in mapped])
    codes = [Usd.TimeCode(t) for t in times] or [Usd.TimeCode.Default()]
    frames = len(codes)
    lrot = np.broadcast_to(rest_rot, (frames,) + rest_rot.shape).copy()
    lpos = np.broadcast_to(rest_pos, (frames,) + rest_pos.shape).copy()
    rotations_attr = animation.GetRotationsAttr()
    translations_attr = animation.GetTranslationsAttr()
    for frame, code in enumerate(codes):
        rotations = rotations_attr.Get(code)
        if rotations is not None and len(rotations) == len(anim_tokens):
            lrot[frame, skel_index] = np.asarray(rotations, dtype=float)[anim_index]
        translations = translations_attr.Get(code)
        if translations is not None and len(translations) == len(anim_tokens):
            lpos[frame, skel_index] = np.asarray(translations, dtype=float)[anim_index]
    bad = ~(np.isfinite(lrot).all(axis=(1, 2)) & np.isfinite(lpos).all(axis=(1, 2)))
    if bad.any():
        raise MalformedStage(f"{path}: SkelAnimation {animation.GetPath()} holds NaN or infinite "
                             f"rotations or translations at time code {times[int(np.argmax(bad))]:g}"
                             if times else f"{path}: SkelAnimation {animation.GetPath()} holds NaN "
                             "or infinite rotations or translations; clean the take")
    return lrot, lpos
