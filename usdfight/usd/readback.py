"""Reading a solved shot's joints back through UsdSkel, to judge what was written (issue 7).

:func:`read_written_joints` opens a ``shot_solved.usda`` and, for every fighter (a SkelRoot
with ``FightAvatarAPI``), asks UsdSkel for the joint world and local transforms on every
time code from the stage's start to its end, as a DCC would see them. World positions come
back in metres, Y up (the stage's units and up axis undone); local rotations as unit
quaternions ``xyzw`` (their angular speed does not depend on the up axis or units).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel
from scipy.spatial.transform import Rotation

from usdfight.errors import MalformedStage
from usdfight.usd.solved import to_core_points
from usdfight.usd.stage import open_stage, prims_with_api, stage_units


@dataclass(frozen=True, eq=False)
class WrittenJoints:
    """One fighter's joints as UsdSkel composes them from the written layers."""

    path: str
    """Prim path of the fighter's SkelRoot."""
    tokens: tuple[str, ...]
    """Joint tokens in the Skeleton's order."""
    parents: np.ndarray
    """``(J,)`` int parent index of each joint, -1 for roots."""
    gpos: np.ndarray
    """``(F, J, 3)`` world joint positions per time code, metres, Y up."""
    lrot: np.ndarray
    """``(F, J, 4)`` local joint rotations ``xyzw`` per time code."""


def read_written_joints(path: str | os.PathLike) -> dict[str, WrittenJoints]:
    """Every fighter of the solved shot at ``path``, keyed by SkelRoot path.

    Raises :class:`MalformedStage` when a fighter has no animated Skeleton.
    """
    stage = open_stage(path)
    up_axis, metres_per_unit, _ = stage_units(stage)
    time_codes = np.arange(stage.GetStartTimeCode(), stage.GetEndTimeCode() + 0.5, 1.0)
    cache = UsdSkel.Cache()
    out: dict[str, WrittenJoints] = {}
    for prim in sorted(prims_with_api(stage, "FightAvatarAPI"), key=lambda p: str(p.GetPath())):
        root = UsdSkel.Root(prim)
        skeleton = None
        if root:
            cache.Populate(root, Usd.PrimDefaultPredicate)
            for child in Usd.PrimRange(prim):
                if child.IsA(UsdSkel.Skeleton) and UsdSkel.BindingAPI(
                        child).GetAnimationSourceRel().GetForwardedTargets():
                    skeleton = child
                    break
        if skeleton is None:
            raise MalformedStage(f"{path}: fighter {prim.GetPath()} has no animated Skeleton; "
                                 "read the solve's output (shot_solved.usda)")
        query = cache.GetSkelQuery(UsdSkel.Skeleton(skeleton))
        tokens = tuple(str(t) for t in query.GetJointOrder())
        world = np.empty((time_codes.size, len(tokens), 4, 4))
        local = np.empty_like(world)
        for frame, code in enumerate(time_codes.tolist()):
            time = Usd.TimeCode(code)
            world[frame] = np.array(query.ComputeJointWorldTransforms(UsdGeom.XformCache(time)),
                                    dtype=float).reshape(-1, 4, 4)
            local[frame] = np.array(query.ComputeJointLocalTransforms(time),
                                    dtype=float).reshape(-1, 4, 4)
        gpos = to_core_points(world[..., 3, :3], up_axis, metres_per_unit)
        # USD matrices act on row vectors: the rotation is the transpose of the 3x3 block.
        blocks = np.swapaxes(local[..., :3, :3], -1, -2).reshape(-1, 3, 3)
        blocks /= np.linalg.norm(blocks, axis=-2, keepdims=True)  # drop any scale
        lrot = Rotation.from_matrix(blocks).as_quat().reshape(time_codes.size, len(tokens), 4)
        parents = np.array(query.GetTopology().GetParentIndices(), dtype=np.int64)
        out[str(prim.GetPath())] = WrittenJoints(str(prim.GetPath()), tokens, parents, gpos,
                                                 lrot)
    return out
