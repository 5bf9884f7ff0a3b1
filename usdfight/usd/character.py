"""Production characters on stages: reading a ``fight:character`` and writing a character asset.

:func:`read_character` turns the prim a fighter's ``fight:character`` targets into a
:class:`~usdfight.records.Character`: its one Skeleton (joint tokens, rest local transforms
as core arrays in metres, Y up, with the Skeleton's transform relative to the character
prim's parent folded into the roots) and the meshes bound to it. The character is read in
the shot's units: references do not rescale, so a centimetre character in a metre shot
needs a scale on its prim (which is then part of the placement).

:func:`character_problems` lists what ``validate`` reports about a fighter's character: no
Skeleton (or several), joint map pairs naming joints that do not exist, core joints left
unmatched. :func:`write_character` writes a procedural character
(:mod:`usdfight.synth.character`) as a SkelRoot asset: a Skeleton with rest and bind
transforms and one Mesh bound to it with two joint influences per vertex.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

from usdfight.errors import BadInput, MalformedStage
from usdfight.motion.joint_match import REQUIRED_ROLES, match_joints, parse_joint_map
from usdfight.motion.rotations import quat_apply
from usdfight.motion.skeleton import Skeleton
from usdfight.records import Character
from usdfight.usd import skel
from usdfight.usd.skel import (
    author_skeleton,
    define_mesh,
    export_layer,
    rest_transforms,
    stage_to_core,
    up_axis_rotation,
)
from usdfight.usd.stage import relationship_targets

CHARACTER_REFERENCE = "FightCharacter"
"""Name of the prim, under a solved fighter's SkelRoot, that references its character."""


def character_skeletons(prim: Usd.Prim) -> list[Usd.Prim]:
    """Skeleton prims in the subtree of ``prim``."""
    return [p for p in Usd.PrimRange(prim) if p.IsA(UsdSkel.Skeleton)]


def read_character(stage: Usd.Stage, path: str, up_axis: str, metres_per_unit: float,
                   where: str = "") -> Character:
    """The character at prim ``path`` of ``stage`` (whose units are ``up_axis`` and
    ``metres_per_unit``); raises :class:`MalformedStage` naming ``where`` (the fighter) when
    it is not a prim with exactly one valid Skeleton."""
    where = where or path
    prim = stage.GetPrimAtPath(path)
    if not prim:
        raise MalformedStage(f"{where}: fight:character targets {path}, which is not on the "
                             "stage (check the reference that should bring the character in)")
    skeletons = character_skeletons(prim)
    if len(skeletons) != 1:
        raise MalformedStage(f"{where}: fight:character {path} holds {len(skeletons)} Skeleton "
                             "prims; point it at a prim whose subtree holds exactly one")
    usd_skeleton = UsdSkel.Skeleton(skeletons[0])
    tokens = [str(t) for t in usd_skeleton.GetJointsAttr().Get() or []]
    topology = UsdSkel.Topology(Vt.TokenArray(tokens))
    valid, reason = topology.Validate()
    if not tokens or not valid:
        raise MalformedStage(f"{where}: Skeleton {skeletons[0].GetPath()} of character {path} "
                             f"has no valid joints ({reason or 'none authored'})")
    parents = np.array(topology.GetParentIndices(), dtype=np.int64)
    rest_rot, rest_pos = rest_transforms(usd_skeleton, parents,
                                         f"{where}: Skeleton {skeletons[0].GetPath()} of "
                                         f"character {path}")
    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    skeleton_world = np.array(cache.GetLocalToWorldTransform(skeletons[0]), dtype=float)
    parent_world = np.array(cache.GetLocalToWorldTransform(prim.GetParent()), dtype=float) \
        if prim.GetParent() and not prim.GetParent().IsPseudoRoot() else np.eye(4)
    skeleton_to_parent = skeleton_world @ np.linalg.inv(parent_world)
    lrot, lpos = stage_to_core(rest_rot, rest_pos, parents, up_axis, metres_per_unit,
                               Gf.Matrix4d(skeleton_to_parent.tolist()))
    leaves = [token.rsplit("/", 1)[-1] for token in tokens]
    names = leaves if len(set(leaves)) == len(leaves) else [t.replace("/", "_") for t in tokens]
    meshes = tuple(str(p.GetPath()) for p in Usd.PrimRange(prim)
                   if p.IsA(UsdGeom.Mesh) and p.HasAPI(UsdSkel.BindingAPI))
    return Character(path=path, skeleton_path=str(skeletons[0].GetPath()), tokens=tuple(tokens),
                     skeleton=Skeleton(tuple(names), parents, lpos), rest_lrot=lrot,
                     skeleton_to_parent=skeleton_to_parent, meshes=meshes)


def joint_map_pairs(prim: Usd.Prim) -> tuple[tuple[str, str], ...]:
    """``fight:characterJointMap`` of a fighter as ``(capture, character)`` pairs."""
    return parse_joint_map(list(prim.GetAttribute("fight:characterJointMap").Get() or []))


def character_problems(stage: Usd.Stage, fighter: Usd.Prim,
                       library: Skeleton | None) -> list[tuple[str, str]]:
    """``(check, message)`` of everything wrong with ``fighter``'s character; ``library`` is
    its library's skeleton when it could be read (for the joint checks)."""
    targets = relationship_targets(fighter, "fight:character")
    if not targets:
        return []
    up_axis = str(UsdGeom.GetStageUpAxis(stage))
    metres_per_unit = float(UsdGeom.GetStageMetersPerUnit(stage))
    try:
        character = read_character(stage, str(targets[0]), up_axis, metres_per_unit,
                                   str(fighter.GetPath()))
    except MalformedStage as exc:
        check = "characterWithoutSkeleton" if "Skeleton prims" in str(exc) else "characterInvalid"
        return [(check, str(exc).split(": ", 1)[-1])]
    try:
        pairs = joint_map_pairs(fighter)
    except BadInput as exc:
        return [("characterJointMap", str(exc))]
    problems = []
    for capture, joint in pairs:
        if library is not None and capture not in library.names:
            problems.append(("characterJointMap", (f"fight:characterJointMap names capture joint "
                             f"{capture!r}, which the library's skeleton does not have (joints "
                             f"are named like {library.names[0]!r})")))
        if joint and joint not in character.skeleton.names:
            problems.append(("characterJointMap", (f"fight:characterJointMap names character "
                             f"joint {joint!r}, which Skeleton {character.skeleton_path} does "
                             "not have")))
    if library is not None and not problems:
        match = match_joints(library, character.skeleton, pairs)
        missing = [role for role in match.unmatched_roles if role in REQUIRED_ROLES]
        if missing:
            problems.append(("characterJointsUnmatched", (f"core joints {', '.join(missing)} of "
                             f"character {character.path} are not matched to the capture's; "
                             "name them in fight:characterJointMap "
                             "('captureJoint=characterJoint')")))
    return problems


def library_skeleton(stage: Usd.Stage, fighter: Usd.Prim):
    """The core skeleton of a fighter's library, or ``None`` when it cannot be read (other
    checks report why)."""
    for target in relationship_targets(fighter, "fight:library"):
        library = stage.GetPrimAtPath(target)
        for skeleton_path in relationship_targets(library, "fight:skeleton") if library else []:
            prim = stage.GetPrimAtPath(skeleton_path)
            if prim and prim.IsA(UsdSkel.Skeleton):
                usd_skeleton = UsdSkel.Skeleton(prim)
                tokens = [str(t) for t in usd_skeleton.GetJointsAttr().Get() or []]
                try:
                    return skel._skeleton_from_prim(str(target), usd_skeleton, tokens)[0]
                except MalformedStage:
                    return None
    return None


def match_summary(stage: Usd.Stage, fighter: Usd.Prim) -> dict:
    """The joint match of ``fighter``'s library onto its character as JSON-ready lists:
    ``pairs`` ("capture -> character"), ``unusedCapture``, ``atRest``, ``followHips`` and
    ``unmatchedCoreJoints``; empty when either skeleton cannot be read (``validate`` says
    why)."""
    targets = relationship_targets(fighter, "fight:character")
    library = library_skeleton(stage, fighter)
    if not targets or library is None:
        return {}
    try:
        character = read_character(stage, str(targets[0]),
                                   str(UsdGeom.GetStageUpAxis(stage)),
                                   float(UsdGeom.GetStageMetersPerUnit(stage)))
        match = match_joints(library, character.skeleton, joint_map_pairs(fighter))
    except BadInput:
        return {}
    return {"pairs": [f"{a} -> {b}" for a, b in match.pairs],
            "unusedCapture": match.unmatched_source, "atRest": match.at_rest,
            "followHips": match.floor_roots, "unmatchedCoreJoints": match.unmatched_roles}


def write_character(path: str | os.PathLike, rig, mesh, up_axis: str = "Y",
                    metres_per_unit: float = 1.0, name: str = "Character",
                    colour: tuple[float, float, float] = (0.75, 0.55, 0.4),
                    time_codes_per_second: float = 60.0) -> Path:
    """Write a procedural character (:class:`usdfight.synth.character.CharacterRig` and
    :class:`~usdfight.synth.character.CharacterMesh`) as a SkelRoot asset at ``path``.

    The SkelRoot ``/<name>`` (the default prim) holds ``Skeleton`` (rest and bind transforms
    of the rig's rest pose) and ``Body``, a Mesh bound to it with two joint influences per
    vertex and an identity geomBindTransform (its points are the rest pose). Authors the
    units and ``time_codes_per_second`` (the rate of the shots it goes into: a referenced
    layer with another rate would be rescaled). Writes atomically; ``.usda`` or ``.usdc``.
    """
    path = Path(path)
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up_axis == "Z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, float(metres_per_unit))
    stage.SetTimeCodesPerSecond(float(time_codes_per_second))
    stage.SetFramesPerSecond(float(time_codes_per_second))
    root = UsdSkel.Root.Define(stage, f"/{name}")
    stage.SetDefaultPrim(root.GetPrim())
    skeleton = author_skeleton(stage, f"/{name}/Skeleton", rig.skeleton, up_axis,
                               metres_per_unit, rest_lrot=rig.rest_lrot)
    points = quat_apply(up_axis_rotation(up_axis), mesh.points) / metres_per_unit
    body = define_mesh(stage, f"/{name}/Body", points, mesh.face_vertex_counts,
                       mesh.face_vertex_indices)
    body.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*colour)]))
    binding = UsdSkel.BindingAPI.Apply(body.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    influences = mesh.joint_indices.shape[1]
    binding.CreateJointIndicesPrimvar(constant=False, elementSize=influences).Set(
        Vt.IntArray.FromNumpy(mesh.joint_indices.reshape(-1).astype(np.int32)))
    binding.CreateJointWeightsPrimvar(constant=False, elementSize=influences).Set(
        Vt.FloatArray.FromNumpy(mesh.joint_weights.reshape(-1).astype(np.float32)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    UsdSkel.BindingAPI.Apply(root.GetPrim()).CreateSkeletonRel().SetTargets(
        [skeleton.GetPath()])
    export_layer(stage.GetRootLayer(), path)
    return path

