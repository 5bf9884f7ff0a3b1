"""Writing a solved bout as USD layers, exactly as DESIGN.md's "Output layout" says.

``write_result(out/shot_solved.usda, shot.usda, setup, result, provenance)`` writes every file
to a temporary beside it and renames them into place only once all are written, composing
files last (a failed write, such as a full disk, leaves the previous result whole; a crash
while renaming, an incomplete set that nothing yet sublayers):

- one layer per fighter (``fighter_<prim path>.usdc`` by default): ``over``s down to the
  fighter's SkelRoot; its Skeleton (an ``over`` of the shot's when the joints match, else a
  new ``def Skeleton "FightSkeleton"``, or ``"Skeleton"`` when the SkelRoot has none) gets
  SkelBindingAPI and ``skel:animationSource`` to a ``SkelAnimation "FightAnimation"`` with
  translations, rotations and scales on every solved time code; a ``Mesh "FightProxy"`` of
  the fighter's capsules (:mod:`usdfight.physics.capsules`) is skinned rigidly, one joint per
  vertex, with an identity ``geomBindTransform``. The animation is authored in the Skeleton's
  space: the SkelRoot's placement is undone so the composed joints land on the solved world
  motion. ``customLayerData["summary"]`` holds the fighter's summary;
- ``events.usda``: a ``def Scope "FightEvents"`` under the default prim with one
  ``FightEvent`` per event (time in time codes, impact point and velocity in stage units);
- ``solve.usda``: sublayers the fighter layers and the events layer; ``customLayerData``
  holds the tool and USD versions, the command line without ``-o`` and the execution-only
  flags, the input hash, the seed, the summaries and the deterministic search statistics;
- ``shot_solved.usda``: sublayers ``solve.usda`` and the shot (relative path), with upAxis,
  metersPerUnit, timeCodesPerSecond, framesPerSecond, start and end time codes and
  defaultPrim.

Every layer authors the shot's units and rates (a sublayer with another timeCodesPerSecond
would be rescaled). Nothing run-dependent is written, so the same shot and seed give the
same bytes.
"""

from __future__ import annotations

import logging
import os
import zlib
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

import usdfight
from usdfight.errors import BadInput
from usdfight.fileio import AtomicFiles, atomic_files
from usdfight.motion.retarget import rig_transforms
from usdfight.motion.rotations import quat_apply
from usdfight.motion.skeleton import rest_positions
from usdfight.physics.bodies import fighter_bodies
from usdfight.physics.capsules import capsule_mesh
from usdfight.records import BoutResult, Event, FighterMotion, ShotSetup
from usdfight.usd.character import CHARACTER_REFERENCE
from usdfight.usd.skel import (
    author_animation,
    author_skeleton,
    define_mesh,
    export_layer,
    joint_tokens,
    up_axis_rotation,
)

log = logging.getLogger(__name__)

EXECUTION_ONLY_FLAGS = ("--workers", "--scheduler", "--resume", "--task", "--json-progress",
                        "--quiet", "--wait")
"""Flags that change how a solve runs but not what it writes; left out of the provenance."""
FLAGS_WITH_VALUES = ("-o", "--output", "--workers", "--scheduler", "--resume", "--task")
"""Of the flags dropped from the provenance, those that take a value."""
EVENTS_SCOPE = "FightEvents"
ANIMATION_NAME = "FightAnimation"
PROXY_NAME = "FightProxy"


def provenance_command(argv: list[str]) -> list[str]:
    """``argv`` without ``-o OUT`` and the execution-only flags (with their values)."""
    out: list[str] = []
    skip = False
    for arg in argv:
        if skip:
            skip = False
            continue
        name = arg.split("=", 1)[0]
        if name in FLAGS_WITH_VALUES or name in EXECUTION_ONLY_FLAGS:
            skip = "=" not in arg and name in FLAGS_WITH_VALUES
            continue
        out.append(arg)
    return out


def fighter_layer_name(fighter_path: str, suffix: str = ".usdc") -> str:
    """File name of a fighter's layer: ``/Shot/BoxerA`` -> ``fighter_Shot_BoxerA.usdc``."""
    return "fighter_" + fighter_path.strip("/").replace("/", "_") + suffix


def write_result(out_path: str | os.PathLike, shot_path: str | os.PathLike, setup: ShotSetup,
                 result: BoutResult, provenance: dict, fighter_suffix: str = ".usdc") -> list[Path]:
    """Write the solved shot at ``out_path`` and its layers beside it; returns the files written.

    ``provenance`` holds ``command`` (argv list), ``input_hash`` and ``seed``; the command is
    filtered through :func:`provenance_command`. ``result.motions`` are in metres, Y up,
    world space, one frame per solved time code of ``setup``.
    """
    out_path = Path(out_path)
    if fighter_suffix not in (".usdc", ".usda"):
        raise BadInput(f"fighter layer format {fighter_suffix!r}: use .usdc or .usda")
    if out_path.suffix not in (".usda", ".usdc", ".usd"):
        raise BadInput(f"-o {out_path}: the result must be a .usda, .usdc or .usd file")
    frames = setup.frame_count
    for motion in result.motions:
        if motion.lrot.shape[0] != frames or motion.lpos.shape[0] != frames:
            raise BadInput(f"{motion.fighter}: {motion.lrot.shape[0]} solved frames for a "
                           f"{frames}-frame range")
        if motion.fighter not in setup.rigs:
            raise BadInput(f"{motion.fighter}: not a fighter of {setup.path}")
    with atomic_files() as files:  # all replace the previous result together, or none
        return _write_layers(out_path, shot_path, setup, result, provenance, fighter_suffix,
                             files)


def _write_layers(out_path: Path, shot_path: str | os.PathLike, setup: ShotSetup,
                  result: BoutResult, provenance: dict, fighter_suffix: str,
                  files: AtomicFiles) -> list[Path]:
    """Stage every layer of :func:`write_result` into ``files``, composing files last."""
    out_dir = out_path.parent
    written: list[Path] = []
    fighter_files = []
    for motion in result.motions:
        name = fighter_layer_name(motion.fighter, fighter_suffix)
        layer = fighter_layer(setup, motion)
        written.append(_export(layer, out_dir / name, files))
        fighter_files.append(name)
    written.append(_export(events_layer(setup, result.events), out_dir / "events.usda", files))
    solve = _new_layer(setup)
    solve.subLayerPaths = [f"./{name}" for name in fighter_files] + ["./events.usda"]
    summaries = {motion.fighter: motion.summary_dict() for motion in result.motions}
    solve.customLayerData = _vt_dictionary({
        "usdfight": {
            "toolVersion": usdfight.__version__,
            "usdVersion": ".".join(str(v) for v in Usd.GetVersion()),
            "command": provenance_command([str(a) for a in provenance.get("command", [])]),
            "inputHash": str(provenance.get("input_hash", "")),
            "seed": int(provenance.get("seed", setup.seed)),
            "shot": _relative(Path(shot_path), out_dir),
            "summary": summaries,
            "stats": _deterministic(_stats_values(result.stats)),
        }
    })
    written.append(_export(solve, out_dir / "solve.usda", files))
    top = _new_layer(setup)
    top.subLayerPaths = ["./solve.usda", _relative(Path(shot_path), out_dir)]
    if setup.default_prim:
        top.defaultPrim = setup.default_prim
    written.append(_export(top, out_path, files))
    return written


def fighter_layer(setup: ShotSetup, motion: FighterMotion) -> Sdf.Layer:
    """The delta layer animating one fighter and giving it a rigidly skinned capsule body."""
    layer = _new_layer(setup)
    stage = Usd.Stage.Open(layer)
    rig = setup.rigs[motion.fighter]
    tokens = tuple(joint_tokens(motion.skeleton))
    Sdf.CreatePrimInLayer(layer, Sdf.Path(rig.skel_root))
    character = setup.characters.get(rig.character) if rig.character else None
    if character is not None:
        skeleton_path, placement = _place_character(layer, rig, character)
        tokens = character.tokens
    elif rig.skeleton and rig.joints == tokens:
        skeleton_path = rig.skeleton
        Sdf.CreatePrimInLayer(layer, Sdf.Path(skeleton_path))
        placement = rig.skeleton_to_world
    else:
        name = "FightSkeleton" if rig.skeleton else "Skeleton"
        skeleton_path = f"{rig.skel_root}/{name}"
        author_skeleton(stage, skeleton_path, motion.skeleton, setup.up_axis,
                        setup.metres_per_unit)
        placement = rig.skel_root_to_world
        if rig.skeleton:
            log.info("%s: Skeleton %s has other joints than the library's; animating a new "
                     "%s", motion.fighter, rig.skeleton, skeleton_path)
    lrot, lpos = motion.lrot, motion.lpos
    if character is not None:
        lrot, lpos = rig_transforms(lrot, lpos, character.skeleton, character.rest_lrot)
    animation = author_animation(stage, f"{skeleton_path}/{ANIMATION_NAME}", motion.skeleton,
                                 lrot, lpos, setup.time_codes(), setup.up_axis,
                                 setup.metres_per_unit, placement,
                                 tokens if character is not None else None)
    skeleton_prim = stage.GetPrimAtPath(skeleton_path)
    binding = UsdSkel.BindingAPI.Apply(skeleton_prim)
    binding.CreateAnimationSourceRel().SetTargets([animation.GetPath()])
    proxy = _author_proxy(stage, f"{rig.skel_root}/{PROXY_NAME}", skeleton_path, motion, setup,
                          None if character is None
                          else np.linalg.inv(np.asarray(character.skeleton_to_parent)))
    if character is not None:
        # The character's own meshes are the render body; the capsules stay for viewports.
        proxy.CreatePurposeAttr(UsdGeom.Tokens.proxy)
    layer.customLayerData = _vt_dictionary({"usdfight": {"fighter": motion.fighter,
                                                         "summary": motion.summary_dict()}})
    if character is not None:
        # Added once nothing composes the layer on its own, where the internal reference to
        # the shot's character cannot resolve (it does in the composed solved shot).
        del stage, binding, animation, skeleton_prim, proxy
        layer.GetPrimAtPath(f"{rig.skel_root}/{CHARACTER_REFERENCE}").referenceList.Prepend(
            Sdf.Reference(primPath=Sdf.Path(character.path)))
    return layer


def events_layer(setup: ShotSetup, events: list[Event]) -> Sdf.Layer:
    """The layer of ``FightEvent`` prims, one per event, under the shot's default prim."""
    layer = _new_layer(setup)
    parent = Sdf.Path(f"/{setup.default_prim}") if setup.default_prim else Sdf.Path.absoluteRootPath
    scope_path = parent.AppendChild(EVENTS_SCOPE)
    scope = Sdf.CreatePrimInLayer(layer, scope_path)
    scope.specifier = Sdf.SpecifierDef
    scope.typeName = "Scope"
    up = up_axis_rotation(setup.up_axis)
    for index, event in enumerate(events):
        spec = Sdf.PrimSpec(scope, f"{event.kind}_{index + 1:04d}", Sdf.SpecifierDef,
                            "FightEvent")
        time_code = setup.start + event.time * setup.time_codes_per_second
        _uniform(spec, "fight:time", Sdf.ValueTypeNames.Double, float(time_code))
        _uniform(spec, "fight:kind", Sdf.ValueTypeNames.Token, event.kind)
        _uniform(spec, "fight:action", Sdf.ValueTypeNames.String, event.action)
        _uniform(spec, "fight:damage", Sdf.ValueTypeNames.Float, float(event.damage))
        if event.kind in ("block", "dodge", "beat"):
            _uniform(spec, "fight:attack", Sdf.ValueTypeNames.String, event.attack)
            _uniform(spec, "fight:effectiveness", Sdf.ValueTypeNames.Float,
                     float(event.effectiveness))
        point = quat_apply(up, np.asarray(event.point, dtype=float)) / setup.metres_per_unit
        velocity = quat_apply(up, np.asarray(event.velocity, dtype=float)) / setup.metres_per_unit
        _uniform(spec, "fight:impactPoint", Sdf.ValueTypeNames.Point3f, Gf.Vec3f(*point.tolist()))
        _uniform(spec, "fight:impactVelocity", Sdf.ValueTypeNames.Vector3f,
                 Gf.Vec3f(*velocity.tolist()))
        for name, target in (("fight:actor", event.actor), ("fight:target", event.target)):
            if target:
                relationship = Sdf.RelationshipSpec(spec, name, custom=False)
                relationship.targetPathList.explicitItems = [Sdf.Path(target)]
    return layer


# --- helpers ---------------------------------------------------------------------------


def _new_layer(setup: ShotSetup) -> Sdf.Layer:
    """An anonymous layer authoring the shot's units, rates and solved time code range."""
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.upAxis, setup.up_axis)
    layer.pseudoRoot.SetInfo(UsdGeom.Tokens.metersPerUnit, float(setup.metres_per_unit))
    layer.timeCodesPerSecond = float(setup.time_codes_per_second)
    layer.framesPerSecond = float(setup.frames_per_second)
    layer.startTimeCode = float(setup.start)
    layer.endTimeCode = float(setup.end)
    return layer


def _export(layer: Sdf.Layer, path: Path, files: AtomicFiles) -> Path:
    export_layer(layer, path, files)
    return path


def _relative(target: Path, folder: Path) -> str:
    """``target`` relative to ``folder`` as a USD asset path with forward slashes."""
    relative = os.path.relpath(os.path.abspath(target), os.path.abspath(folder))
    relative = relative.replace(os.sep, "/")
    return relative if relative.startswith(".") else f"./{relative}"


def _uniform(spec: Sdf.PrimSpec, name: str, type_name, value) -> None:
    attribute = Sdf.AttributeSpec(spec, name, type_name, Sdf.VariabilityUniform)
    attribute.default = value


def _place_character(layer: Sdf.Layer, rig, character) -> tuple[str, np.ndarray]:
    """Reference the fighter's character under its SkelRoot (as a plain Xform: the fighter's
    SkelRoot is the one skinning it); returns the placed Skeleton's path and its
    local-to-world matrix at the first frame (stage units, row vectors)."""
    path = Sdf.Path(rig.skel_root).AppendChild(CHARACTER_REFERENCE)
    spec = Sdf.CreatePrimInLayer(layer, path)
    spec.specifier = Sdf.SpecifierDef
    spec.typeName = "Xform"
    relative = Sdf.Path(character.skeleton_path).MakeRelativePath(Sdf.Path(character.path))
    skeleton_path = str(path) if str(relative) == "." else str(path.AppendPath(relative))
    Sdf.CreatePrimInLayer(layer, Sdf.Path(skeleton_path))
    placement = np.asarray(character.skeleton_to_parent) @ np.asarray(rig.skel_root_to_world)
    return skeleton_path, placement


def _author_proxy(stage: Usd.Stage, path: str, skeleton_path: str, motion: FighterMotion,
                  setup: ShotSetup, geom_bind: np.ndarray | None = None) -> UsdGeom.Mesh:
    """A capsule Mesh bound rigidly (one joint, weight 1 per vertex) in the rest pose.

    ``geom_bind`` (row-vector 4x4, stage units) takes the mesh's points into the bound
    Skeleton's space; identity by default (a Skeleton placed where the SkelRoot is), the
    inverse of the character's Skeleton placement for a character."""
    body = fighter_bodies([motion], setup.fighters)[0]
    mesh_data = capsule_mesh(body, rest_positions(motion.skeleton))
    up = up_axis_rotation(setup.up_axis)
    points = quat_apply(up, mesh_data.points) / setup.metres_per_unit
    mesh = define_mesh(stage, path, points, mesh_data.face_vertex_counts,
                       mesh_data.face_vertex_indices)
    hue = (zlib.crc32(motion.fighter.encode("utf-8")) % 360) / 360.0
    colour = Gf.Vec3f(*_hsv_to_rgb(hue, 0.55, 0.85))
    mesh.CreateDisplayColorAttr(Vt.Vec3fArray([colour]))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([Sdf.Path(skeleton_path)])
    binding.CreateJointIndicesPrimvar(constant=False, elementSize=1).Set(
        Vt.IntArray.FromNumpy(mesh_data.joint_of_vertex.astype(np.int32)))
    binding.CreateJointWeightsPrimvar(constant=False, elementSize=1).Set(
        Vt.FloatArray.FromNumpy(np.ones(len(points), dtype=np.float32)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0) if geom_bind is None
                                        else Gf.Matrix4d(np.asarray(geom_bind).tolist()))
    return mesh


def _hsv_to_rgb(hue: float, saturation: float, value: float) -> tuple[float, float, float]:
    """An RGB triple in [0, 1] for a hue in [0, 1) (display colours of proxy bodies)."""
    sector = int(hue * 6.0) % 6
    fraction = hue * 6.0 - int(hue * 6.0)
    p = value * (1.0 - saturation)
    q = value * (1.0 - saturation * fraction)
    t = value * (1.0 - saturation * (1.0 - fraction))
    return [(value, t, p), (q, value, p), (p, value, t), (p, q, value), (t, p, value),
            (value, p, q)][sector]


def _stats_values(stats: dict) -> dict:
    """The statistics as plain values: the planner's end states in their JSON form."""
    if "end_states" not in stats:
        return stats
    return {**stats, "end_states": {path: state.to_json()
                                    for path, state in stats["end_states"].items()}}


def _deterministic(stats: dict) -> dict:
    """Search statistics without wall- or CPU-clock figures (those change run to run)."""
    clock_words = ("time", "seconds", "elapsed", "wall", "cpu")
    return {key: value for key, value in stats.items()
            if not any(word in key.lower() for word in clock_words)}


def _vt_dictionary(value):
    """Python dicts and lists as values USD's customLayerData can hold (VtDictionary)."""
    if isinstance(value, dict):
        return {str(key): _vt_dictionary(item) for key, item in value.items()}
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        items = list(value)
        if all(isinstance(item, str) for item in items):
            return Vt.StringArray(items)
        if all(isinstance(item, (int, np.integer)) and not isinstance(item, bool)
               for item in items):
            return Vt.IntArray([int(item) for item in items])
        if all(isinstance(item, (int, float, np.integer, np.floating)) for item in items):
            return Vt.DoubleArray([float(item) for item in items])
        return {f"{index:04d}": _vt_dictionary(item) for index, item in enumerate(items)}
    if value is None:
        return ""
    return str(value)
