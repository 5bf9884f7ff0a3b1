"""Reading a fight shot stage into a :class:`~usdfight.records.ShotSetup`: fighters, libraries, styles, range.

A shot is a composed stage holding fighters (SkelRoots with ``FightAvatarAPI``), the motion
libraries and styles they point at (usually brought in by sublayers or references), stage
metadata and optionally a ``FightShot`` prim with the solve settings. Everything is turned
into plain records in metres, Y up, and seconds, so the solver never sees ``pxr``:

- fighters come in the order of their prim paths (sorted, so reordering prims in a file does
  not change the solve), or in the order of the FightShot's ``fight:fighters`` when authored;
- each fighter's floor position (x, z) and heading come from its SkelRoot's world transform
  at the first frame: the heading is where the SkelRoot's local forward (+Z in the core's Y-up
  space, -Y for a Z-up stage) points, 0 along +Z, positive toward +X;
- the solve runs one frame per time code at the stage's ``timeCodesPerSecond``.

Bad input stops here with one line naming the prim (exit 2, nothing written): a missing or
mistyped library or style, hit reactions found nowhere for a fighter whose opponents can
attack, a depth of 0 or beyond :data:`usdfight.rules.MAX_SEARCH_DEPTH`, an empty or reversed frame range,
fighters overlapping at the start (closer than
:data:`usdfight.rules.MIN_START_SEPARATION_M`). Which
libraries may lack attacks (runners in a chase) is the planner's call
(:func:`usdfight.plan.solve_bout`). A fighter without ``fight:team`` is a team of its own
(its prim path). ``FightBeat`` prims are read and checked by :mod:`usdfight.usd.beats`
(a beat naming a fighter the shot does not solve is refused too).
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
from pxr import Tf, Usd, UsdGeom, UsdSkel

from usdfight.errors import BadInput, EmptyLibrary, MalformedStage, SearchTooLarge
from usdfight.motion.rotations import quat_apply, quat_inv, yaw_of
from usdfight.records import Fighter, FighterRig, MotionLibrary, ShotSetup, Style
from usdfight.rules import MAX_REACTION_TIME, MAX_SEARCH_DEPTH, check_start_separation
from usdfight.usd.beats import read_beats
from usdfight.usd.skel import up_axis_rotation
from usdfight.usd.stage import (
    missing_unit_metadata,
    number_value,
    open_stage,
    relationship_targets,
    stage_units,
    tf_message,
)
from usdfight.usd.styles import STYLE_ATTRIBUTES, WEIGHT_FIELDS

log = logging.getLogger(__name__)

MAX_FLOOR_EXTENT_M = 100000.0
"""Farthest from the origin a fighter may start, metres (beyond it 32-bit USD points lose
centimetres and the shot is surely mis-scaled)."""


def read_shot(path: str | os.PathLike, frames: tuple[float, float] | None = None,
              seed: int | None = None) -> ShotSetup:
    """Read the shot stage at ``path`` (``frames`` and ``seed`` override the FightShot's).

    Raises :class:`BadInput` subclasses with one line naming the prim for every bad input
    listed in the module docstring.
    """
    from usdfight.usd.library_io import read_library
    from usdfight.usd.styles import read_style

    path = Path(path)
    stage = open_stage(path)
    missing = missing_unit_metadata(stage)
    if "metersPerUnit" in missing:
        # USD falls back to centimetres, which silently shrinks a metre-authored layout 100x.
        raise MalformedStage(f"{path}: the root layer does not author metersPerUnit; add "
                             "'metersPerUnit = 1' (or 0.01 for centimetres) to its metadata")
    if missing:
        log.warning("%s does not author %s; USD's fallbacks are used", path, ", ".join(missing))
    up_axis, metres_per_unit, time_codes_per_second = stage_units(stage)
    shot_prim = _shot_prim(stage)
    start, end = _frame_range(stage, shot_prim, frames, path)
    first = Usd.TimeCode(start)
    settings = _settings(shot_prim)
    shot_seed = int(seed) if seed is not None else settings["seed"]
    del settings["seed"]

    fighter_prims = _fighter_prims(stage, shot_prim, path)
    xform_cache = UsdGeom.XformCache(first)
    styles: dict[str, Style] = {}
    library_paths: list[str] = []
    fighters: list[Fighter] = []
    rigs: dict[str, FighterRig] = {}
    for prim in fighter_prims:
        where = prim.GetPath()
        library = _single_target(prim, "fight:library", "FightMotionLibrary", where, True)
        reaction = _single_target(prim, "fight:reactionLibrary", "FightMotionLibrary", where,
                                  False)
        style_path = _single_target(prim, "fight:style", "FightStyle", where, True)
        if style_path not in styles:
            styles[style_path] = _checked_style(read_style(stage.GetPrimAtPath(style_path)),
                                                style_path)
        for key in (library, reaction):
            if key and key not in library_paths:
                library_paths.append(key)
        try:
            root_to_world = np.array(xform_cache.GetLocalToWorldTransform(prim), dtype=float)
        except Tf.ErrorException as exc:
            raise MalformedStage(f"{where}: its transform cannot be computed "
                                 f"({tf_message(exc)}); fix its xformOp values") from None
        position, heading = _floor_placement(root_to_world, up_axis, metres_per_unit, where)
        team = str(prim.GetAttribute("fight:team").Get() or "")
        opponents = tuple(str(p) for p in _targets(prim, "fight:opponents"))
        fighters.append(Fighter(
            path=str(where), library=library, style=styles[style_path],
            team=team or str(where), position=position, heading=heading,
            reaction_library=reaction, opponents=opponents,
            path_points=_checkpoints(stage, prim, xform_cache, up_axis, metres_per_unit),
            body_radii=_body_radii(prim, metres_per_unit),
            character=_character_target(prim)))
        rigs[str(where)] = _rig(prim, xform_cache, root_to_world, fighters[-1].character)

    check_start_separation(fighters)
    libraries = {key: read_library(stage, key) for key in library_paths}
    _check_reactions(fighters, libraries)
    characters = {}
    if any(fighter.character for fighter in fighters):
        fighters = _retargeted(stage, fighters, libraries, characters, up_axis,
                               metres_per_unit)
    beats = read_beats(stage, start, end)
    solved = {f.path for f in fighters}
    for beat in beats:
        for who in (beat.actor, beat.target):
            if who not in solved:
                raise MalformedStage(f"{beat.path}: {who} is not one of the shot's fighters "
                                     "(fight:fighters); add it or point the beat elsewhere")
    default_prim = stage.GetDefaultPrim()
    input_files = _layer_files(stage)
    return ShotSetup(
        path=str(path), fighters=fighters, libraries=libraries, styles=styles,
        start=start, end=end, time_codes_per_second=time_codes_per_second,
        frames_per_second=float(stage.GetFramesPerSecond()), up_axis=up_axis,
        metres_per_unit=metres_per_unit, seed=shot_seed,
        default_prim=default_prim.GetName() if default_prim else "",
        shot_prim=str(shot_prim.GetPath()) if shot_prim else "", settings=settings, rigs=rigs,
        input_files=input_files, input_hash=_contents_hash(input_files),
        characters=characters, beats=beats)


def _body_radii(prim: Usd.Prim, metres_per_unit: float) -> tuple[tuple[str, float], ...]:
    """``fight:bodyParts`` paired with ``fight:bodyRadii`` (stage units) as (part, metres)."""
    parts = list(prim.GetAttribute("fight:bodyParts").Get() or [])
    radii = list(prim.GetAttribute("fight:bodyRadii").Get() or [])
    if len(parts) != len(radii):
        raise MalformedStage(f"{prim.GetPath()}: fight:bodyParts names {len(parts)} parts but "
                             f"fight:bodyRadii has {len(radii)} radii; give one radius per part")
    return tuple((str(p), float(r) * metres_per_unit) for p, r in zip(parts, radii))


def _layer_files(stage: Usd.Stage) -> tuple[str, ...]:
    """Absolute real paths of the file-backed layers the stage uses, sorted."""
    files = set()
    for layer in stage.GetUsedLayers():
        if layer.anonymous or not layer.realPath:
            continue
        files.add(os.path.realpath(layer.realPath))
    return tuple(sorted(files))


def _contents_hash(files: tuple[str, ...]) -> str:
    """SHA-256 of the sorted SHA-256 digests of the files' bytes (independent of location)."""
    digests = sorted(hashlib.sha256(Path(name).read_bytes()).hexdigest() for name in files)
    return hashlib.sha256("\n".join(digests).encode("ascii")).hexdigest()


# --- helpers ---------------------------------------------------------------------------


def _shot_prim(stage: Usd.Stage) -> Usd.Prim | None:
    """The default prim when it is a FightShot, else the first FightShot, else ``None``."""
    default = stage.GetDefaultPrim()
    if default and default.IsA("FightShot"):
        return default
    for prim in stage.Traverse():
        if prim.IsA("FightShot"):
            return prim
    return None


def _settings(shot_prim: Usd.Prim | None) -> dict:
    """Seed and crowd settings of the FightShot (schema fallbacks without one)."""
    names = {"seed": ("fight:seed", 0), "grouping_radius": ("fight:groupingRadius", 4.0),
             "regroup_interval": ("fight:regroupInterval", 2.0), "workers": ("fight:workers", 0)}
    out = {}
    for key, (attribute, fallback) in names.items():
        value = number_value(shot_prim, attribute) if shot_prim else None
        out[key] = type(fallback)(value if value is not None else fallback)
    return out


def _frame_range(stage: Usd.Stage, shot_prim: Usd.Prim | None,
                 frames: tuple[float, float] | None, path: Path) -> tuple[float, float]:
    """Solved time code range from ``frames``, the FightShot, or the stage's start and end."""
    if frames is not None:
        start, end = float(frames[0]), float(frames[1])
        where = "--frames"
    elif shot_prim is not None:
        start = float(number_value(shot_prim, "fight:startFrame"))
        end = float(number_value(shot_prim, "fight:endFrame"))
        where = f"{shot_prim.GetPath()}: fight:startFrame/fight:endFrame"
    elif stage.HasAuthoredTimeCodeRange():
        start, end = float(stage.GetStartTimeCode()), float(stage.GetEndTimeCode())
        where = f"{path}: startTimeCode/endTimeCode"
    else:
        raise BadInput(f"{path}: no frame range; author a FightShot with fight:startFrame and "
                       "fight:endFrame, the stage's start/end time codes, or pass --frames")
    if not (math.isfinite(start) and math.isfinite(end)):
        raise BadInput(f"{where} {start:g}:{end:g}: frames must be finite time codes")
    if not end > start:
        raise BadInput(f"{where} {start:g}:{end:g} is an empty or reversed frame range; the "
                       "last frame must come after the first")
    if start != round(start) or end != round(end):
        raise BadInput(f"{where} {start:g}:{end:g}: frames must be whole time codes")
    return start, end


def _fighter_prims(stage: Usd.Stage, shot_prim: Usd.Prim | None, path: Path) -> list[Usd.Prim]:
    """The fighters: the FightShot's fight:fighters in order, else every FightAvatarAPI prim
    sorted by path."""
    targets = _targets(shot_prim, "fight:fighters") if shot_prim is not None else []
    if targets:
        prims = []
        for target in targets:
            prim = stage.GetPrimAtPath(target)
            if not prim or not prim.HasAPI("FightAvatarAPI"):
                raise MalformedStage(f"{shot_prim.GetPath()}: fight:fighters targets {target}, "
                                     "which is not a SkelRoot with FightAvatarAPI")
            prims.append(prim)
    else:
        prims = sorted((p for p in stage.Traverse() if p.HasAPI("FightAvatarAPI")),
                       key=lambda p: str(p.GetPath()))
    if not prims:
        raise BadInput(f"{path}: no fighters; apply FightAvatarAPI to the fighters' SkelRoots")
    for prim in prims:
        if not prim.IsA(UsdSkel.Root):
            raise MalformedStage(f"{prim.GetPath()}: has FightAvatarAPI but is a "
                                 f"{prim.GetTypeName() or 'typeless prim'}; make it a SkelRoot")
    return prims


def _targets(prim: Usd.Prim | None, name: str) -> list:
    if prim is None:
        return []
    return relationship_targets(prim, name)


def _single_target(prim: Usd.Prim, name: str, type_name: str, where, required: bool) -> str:
    """The one target of relationship ``name``, checked to be a ``type_name`` prim."""
    targets = _targets(prim, name)
    if not targets:
        if required:
            raise MalformedStage(f"{where}: {name} is not set; point it at a {type_name} prim")
        return ""
    target = prim.GetStage().GetPrimAtPath(targets[0])
    if not target:
        raise MalformedStage(f"{where}: {name} targets {targets[0]}, which is not on the stage "
                             "(check the sublayer or reference that should bring it in)")
    if not target.IsA(type_name):
        raise MalformedStage(f"{where}: {name} targets {targets[0]}, a "
                             f"{target.GetTypeName() or 'typeless prim'}, not a {type_name}")
    return str(targets[0])


def _checked_style(style: Style, style_path: str) -> Style:
    if style.depth < 1:
        raise SearchTooLarge(f"{style_path}: fight:depth {style.depth} cannot plan; give a "
                             f"depth from 1 to {MAX_SEARCH_DEPTH} plies")
    if style.depth > MAX_SEARCH_DEPTH:
        raise SearchTooLarge(f"{style_path}: fight:depth {style.depth} is beyond the "
                             f"{MAX_SEARCH_DEPTH}-ply budget; give a depth from 1 to "
                             f"{MAX_SEARCH_DEPTH}")
    for weight_field in WEIGHT_FIELDS:
        weight = getattr(style, weight_field)
        if not (math.isfinite(weight) and weight >= 0.0):
            raise BadInput(f"{style_path}: {STYLE_ATTRIBUTES[weight_field]} {weight} is not a finite "
                           "weight >= 0; use 0 to switch the term off")
    if not (math.isfinite(style.reaction_time) and 0.0 <= style.reaction_time <= MAX_REACTION_TIME):
        raise BadInput(f"{style_path}: fight:reactionTime {style.reaction_time} is not a number "
                       f"from 0 to {MAX_REACTION_TIME:g} seconds; trained boxers react in about "
                       "0.2 s, and 0 gives the paper's perfect information")
    if not (math.isfinite(style.temperature) and style.temperature >= 0.0):
        raise BadInput(f"{style_path}: fight:temperature {style.temperature} is not a finite "
                       "number >= 0; use 0 "
                       "for deterministic choices or a positive temperature")
    return style


def _to_core_points(points: np.ndarray, up_axis: str, metres_per_unit: float) -> np.ndarray:
    """``(..., 3)`` stage-space points to metres, Y up."""
    return quat_apply(quat_inv(up_axis_rotation(up_axis)), np.asarray(points) * metres_per_unit)


def _floor_placement(root_to_world: np.ndarray, up_axis: str, metres_per_unit: float,
                     where="the fighter") -> tuple[tuple[float, float], float]:
    """Floor position (x, z) in metres and heading in radians of a SkelRoot's transform."""
    origin = _to_core_points(root_to_world[3, :3], up_axis, metres_per_unit)
    if not (np.all(np.isfinite(root_to_world)) and np.all(np.abs(origin) <= MAX_FLOOR_EXTENT_M)):
        raise MalformedStage(f"{where}: its transform places it at {origin.tolist()} m; fighters "
                             f"stand within {MAX_FLOOR_EXTENT_M:g} m of the origin (fix its "
                             "xformOps)")
    forward_local = quat_apply(up_axis_rotation(up_axis), np.array([0.0, 0.0, 1.0]))
    forward_world = _to_core_points(forward_local @ root_to_world[:3, :3], up_axis, 1.0)
    heading = float(yaw_of(forward_world))
    return (float(origin[0]), float(origin[2])), heading


def _checkpoints(stage: Usd.Stage, prim: Usd.Prim, xform_cache: UsdGeom.XformCache,
                 up_axis: str, metres_per_unit: float) -> np.ndarray | None:
    """``(K, 2)`` floor checkpoints (x, z) in metres from the fighter's fight:path prim."""
    targets = _targets(prim, "fight:path")
    if not targets:
        return None
    target = stage.GetPrimAtPath(targets[0])
    if not target or not target.IsA(UsdGeom.PointBased):
        raise MalformedStage(f"{prim.GetPath()}: fight:path targets {targets[0]}, which is not a "
                             "UsdGeom curve or points prim")
    points = UsdGeom.PointBased(target).GetPointsAttr().Get(xform_cache.GetTime())
    if points is None or len(points) == 0:
        raise MalformedStage(f"{targets[0]}: the path prim has no points; author its checkpoints "
                             "as points")
    local = np.asarray(points, dtype=float)
    matrix = np.array(xform_cache.GetLocalToWorldTransform(target), dtype=float)
    world = local @ matrix[:3, :3] + matrix[3, :3]
    core = _to_core_points(world, up_axis, metres_per_unit)
    return core[:, [0, 2]].copy()


def _rig(prim: Usd.Prim, xform_cache: UsdGeom.XformCache, root_to_world: np.ndarray,
         character: str = "") -> FighterRig:
    """The SkelRoot's first Skeleton (if any), both world matrices and its character."""
    for child in Usd.PrimRange(prim):
        if child.IsA(UsdSkel.Skeleton):
            joints = tuple(str(t) for t in UsdSkel.Skeleton(child).GetJointsAttr().Get() or [])
            matrix = np.array(xform_cache.GetLocalToWorldTransform(child), dtype=float)
            return FighterRig(str(prim.GetPath()), str(child.GetPath()), joints, root_to_world,
                              matrix, character)
    return FighterRig(str(prim.GetPath()), "", (), root_to_world, root_to_world.copy(),
                      character)


def _character_target(prim: Usd.Prim) -> str:
    """The prim path ``fight:character`` targets, ``""`` when it is not authored."""
    targets = _targets(prim, "fight:character")
    return str(targets[0].GetPrimPath()) if targets else ""


def _retargeted(stage: Usd.Stage, fighters: list[Fighter], libraries: dict[str, MotionLibrary],
                characters: dict, up_axis: str, metres_per_unit: float) -> list[Fighter]:
    """Fighters bound to a character get their libraries retargeted onto it, under the keys
    ``<library>@<character>`` (with the joint map's pairs when authored) added to
    ``libraries``; ``characters`` is filled with the characters read."""
    from usdfight.motion.joint_match import check_match, match_joints
    from usdfight.motion.retarget import retarget_library
    from usdfight.usd.character import joint_map_pairs, read_character

    out = []
    for fighter in fighters:
        if not fighter.character:
            out.append(fighter)
            continue
        prim = stage.GetPrimAtPath(fighter.path)
        if fighter.character not in characters:
            characters[fighter.character] = read_character(stage, fighter.character, up_axis,
                                                           metres_per_unit, fighter.path)
        character = characters[fighter.character]
        try:
            pairs = joint_map_pairs(prim)
        except BadInput as exc:
            raise MalformedStage(f"{fighter.path}: {exc}") from None
        suffix = "@" + fighter.character + ("#" + ";".join(f"{a}={b}" for a, b in pairs)
                                            if pairs else "")
        keys = {}
        for key in (fighter.library, fighter.reaction_library):
            if not key:
                continue
            new_key = key + suffix
            keys[key] = new_key
            if new_key in libraries:
                continue
            library = libraries[key]
            try:
                match = match_joints(library.skeleton, character.skeleton, pairs)
            except BadInput as exc:
                raise MalformedStage(f"{fighter.path}: {exc}") from None
            check_match(match, f"{fighter.path}: fight:character {character.path}")
            log.info("%s: library %s retargeted onto %s:\n%s", fighter.path, key,
                     character.path, "\n".join(match.report()))
            libraries[new_key] = retarget_library(library, character.skeleton,
                                                  character.rest_lrot, match)
        out.append(replace(fighter, library=keys[fighter.library],
                           reaction_library=keys.get(fighter.reaction_library, "")))
    return out


def _check_reactions(fighters: list[Fighter], libraries: dict[str, MotionLibrary]) -> None:
    """A fighter whose opponents can attack needs hit reactions, its own or borrowed."""
    def has(key: str, kind: str) -> bool:
        return bool(key) and any(action.kind == kind for action in libraries[key].actions)

    for fighter in fighters:
        attacked = any(other.team != fighter.team and has(other.library, "attack")
                       for other in fighters)
        if attacked and not (has(fighter.library, "reaction")
                             or has(fighter.reaction_library, "reaction")):
            raise EmptyLibrary(f"{fighter.path}: neither its library {fighter.library} nor a "
                               "fight:reactionLibrary has hit reactions; set "
                               "fight:reactionLibrary to a library with reactions")
