"""Exporting a solved shot for tools that do not read composed USD fight results well.

- :func:`export_bvh` writes one BVH per fighter for MotionBuilder (and Blender, Maya): the
  fighter's SkelAnimation read the way UsdSkel composes it (its Skeleton's placement folded
  into the root, so the BVH root moves in world space), in centimetres, Y up, ``ZYX``
  rotation channels, joint names made valid identifiers (``mixamorig:Hips`` ->
  ``mixamorig_Hips``), at the shot's timeCodesPerSecond. File names come from the fighter's
  prim path: ``/Shot/Red`` -> ``Shot_Red.bvh``.
- :func:`export_flattened` writes the composed stage as one self-contained layer
  (``Usd.Stage.Flatten``: no sublayers, references or payloads left) for importers that
  handle composition poorly; the root layer's upAxis, metersPerUnit, time code rates and
  range and defaultPrim come along.

Both read everything before writing anything, write atomically, and never write over a
layer the solved shot uses; bad input raises :class:`~usdfight.errors.BadInput` subclasses
naming the file or prim.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdSkel

from usdfight.errors import BadUsage, MalformedStage
from usdfight.fileio import atomic_path
from usdfight.motion.bvh import write_bvh
from usdfight.motion.skeleton import Clip, Skeleton
from usdfight.usd.skel import joint_names, read_animation
from usdfight.usd.stage import open_stage, quiet_usd_diagnostics

log = logging.getLogger(__name__)

BVH_ROTATION_ORDER = "ZYX"
"""Rotation channel order of exported BVH (MotionBuilder's default)."""
BVH_UNITS_PER_METRE = 100.0
"""Exported BVH are in centimetres."""
RIGID_BONE_TOLERANCE_M = 1e-6
"""A joint whose translation stays within this of its rest offset on every frame is written
with 3 rotation channels only: USD stores animation translations as 32-bit floats, which
differ from the 64-bit rest offsets by rounding alone, metres."""


def bvh_file_name(fighter_path: str) -> str:
    """File name of a fighter's BVH: ``/Shot/Red`` -> ``Shot_Red.bvh``."""
    return fighter_path.strip("/").replace("/", "_") + ".bvh"


def fighter_clips(solved: str | os.PathLike) -> list[tuple[str, Clip]]:
    """``(fighter prim path, Clip)`` of every fighter of a solved shot, sorted by path.

    Each clip holds the world motion of the fighter's animated Skeleton (metres, Y up) with
    joint names made valid, unique identifiers. Raises :class:`MalformedStage` naming the
    fighter whose SkelRoot has no animated Skeleton.
    """
    stage = open_stage(solved)
    fighters = sorted((prim for prim in stage.Traverse() if prim.HasAPI("FightAvatarAPI")),
                      key=lambda prim: str(prim.GetPath()))
    if not fighters:
        raise MalformedStage(f"{solved}: no prim has FightAvatarAPI, so there is no fighter to "
                             "export; give a solved shot (out/shot_solved.usda)")
    clips = []
    for prim in fighters:
        animation = _animation_of(prim)
        if animation is None:
            raise MalformedStage(f"{solved}: fighter {prim.GetPath()} has no Skeleton with a "
                                 "skel:animationSource below it; export the solve's output "
                                 "(usdfight solve writes one per fighter)")
        clip = read_animation(solved, str(animation))
        skeleton = clip.skeleton
        valid = Skeleton(tuple(joint_names(skeleton)), skeleton.parents, skeleton.offsets)
        if int((skeleton.parents < 0).sum()) != 1:
            raise MalformedStage(f"{solved}: Skeleton of fighter {prim.GetPath()} has "
                                 f"{int((skeleton.parents < 0).sum())} root joints; a BVH holds "
                                 "exactly one")
        clips.append((str(prim.GetPath()), Clip(valid, clip.lrot, _snap_rigid_bones(clip),
                                                clip.fps, clip.name, clip.meta)))
    return clips


def export_bvh(solved: str | os.PathLike, folder: str | os.PathLike) -> list[Path]:
    """Write every fighter of ``solved`` as ``folder/<prim path>.bvh``; returns the files.

    Centimetres, ``ZYX`` channels, one frame per time code of the animation.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise BadUsage(f"--bvh {folder}: is a file; give a folder for the BVH files")
    clips = fighter_clips(solved)
    inputs = _used_layer_files(solved)
    targets = [folder / bvh_file_name(path) for path, _ in clips]
    _refuse_inputs(targets, inputs, "--bvh")
    for target, (path, clip) in zip(targets, clips):
        write_bvh(target, clip, order=BVH_ROTATION_ORDER, metres_to_units=BVH_UNITS_PER_METRE)
        log.info("exported %s to %s", path, target)
    return targets


def export_flattened(solved: str | os.PathLike, target: str | os.PathLike) -> Path:
    """Write the composed stage ``solved`` as one self-contained layer at ``target``.

    ``.usda`` gives text, ``.usdc`` or ``.usd`` binary. The flattened layer has no
    sublayers, references or payloads; asset paths are made absolute by USD.
    """
    target = Path(target)
    if target.suffix not in (".usda", ".usdc", ".usd"):
        raise BadUsage(f"--flatten {target}: the flattened file must end in .usda, .usdc or "
                       ".usd")
    stage = open_stage(solved)
    _refuse_inputs([target], _used_layer_files(solved, stage), "--flatten")
    with quiet_usd_diagnostics():
        layer = stage.Flatten()
    leftovers = list(layer.GetCompositionAssetDependencies())
    if leftovers:
        raise MalformedStage(f"{solved}: flattening left references to {', '.join(leftovers)}; "
                             "check the stage's composition arcs")
    with atomic_path(target) as temp:
        if not layer.Export(str(temp)):
            raise MalformedStage(f"{target}: USD could not write the flattened layer; check "
                                 "the folder is writable")
    return target


# --- helpers ---------------------------------------------------------------------------


def _snap_rigid_bones(clip: Clip) -> np.ndarray:
    """``(F, J, 3)`` translations with rounding-only deviations from the rest offsets removed
    (non-root joints within :data:`RIGID_BONE_TOLERANCE_M` on every frame), metres."""
    lpos = clip.lpos.copy()
    offsets = clip.skeleton.offsets
    deviation = np.max(np.abs(lpos - offsets), axis=(0, 2))
    rigid = (deviation <= RIGID_BONE_TOLERANCE_M) & (clip.skeleton.parents >= 0)
    lpos[:, rigid] = offsets[rigid]
    return lpos


def _animation_of(prim: Usd.Prim) -> Sdf.Path | None:
    """The SkelAnimation path bound to the first animated Skeleton below ``prim``."""
    for child in Usd.PrimRange(prim):
        if not child.IsA(UsdSkel.Skeleton):
            continue
        targets = UsdSkel.BindingAPI(child).GetAnimationSourceRel().GetForwardedTargets()
        for target in targets:
            animation = prim.GetStage().GetPrimAtPath(target)
            if animation and animation.IsA(UsdSkel.Animation):
                return target
    return None


def _used_layer_files(solved, stage: Usd.Stage | None = None) -> set[str]:
    """Real paths of every file-backed layer the solved shot uses."""
    stage = stage or open_stage(solved)
    return {os.path.realpath(layer.realPath) for layer in stage.GetUsedLayers()
            if not layer.anonymous and layer.realPath}


def _refuse_inputs(targets: list[Path], inputs: set[str], option: str) -> None:
    for target in targets:
        if os.path.realpath(target) in inputs:
            raise BadUsage(f"{option} {target}: writing it would overwrite a layer of the "
                           "solved shot; choose another output")
