"""Motion library layers: :class:`usdfight.records.MotionLibrary` to USD and back.

Layout of a library layer (``.usdc`` by default, ``.usda`` on request)::

    /<name>                      FightMotionLibrary (defaultPrim)
        Capture                  SkelRoot
            Skeleton             Skeleton (skel:animationSource -> the first take)
            Take000 ...          SkelAnimation, one per take, time codes 0 .. F-1
        Nodes/n000 ...           FightPoseNode
        Actions/a0000 ...        FightAction
        Counters/c0000 ...       FightCounter

:func:`read_library` reads the **composed** stage, so a stronger layer that overrides an
action's label, adds a ``FightCounter`` (by actions, or by labels through
``fight:attackLabels``/``fight:defenseLabels``) or deactivates one is what comes back.
Writing is atomic and deterministic: the same library gives the same bytes.
"""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

from usdfight.analysis.joints import ROLES, detect_joints, role_names
from usdfight.errors import BadInput, MalformedStage
from usdfight.motion.rotations import quat_normalize
from usdfight.motion.skeleton import Clip
from usdfight.records import ALL_LABELS, LABELS_BY_KIND, Action, Counter, MotionLibrary, PoseNode
from usdfight.usd import skel
from usdfight.usd.schemas import ensure_registered
from usdfight.usd.stage import attribute_value, relationship_targets

log = logging.getLogger(__name__)


def write_library(path: str | os.PathLike, library: MotionLibrary,
                  source_files: list[str] | None = None) -> Path:
    """Write ``library`` as a layer at ``path`` (``.usdc``/``.usd`` binary, ``.usda`` text).

    ``source_files`` are the capture files per take (written as asset paths relative to the
    library, those that exist); by default the takes' ``meta['source']``. Returns the path.
    """
    ensure_registered()
    path = Path(path)
    if path.suffix not in (".usda", ".usdc", ".usd"):
        raise BadInput(f"{path}: a library file must end in .usdc, .usd or .usda")
    stage = Usd.Stage.CreateInMemory()
    last = max((clip.frame_count for clip in library.takes), default=1) - 1
    stage.SetTimeCodesPerSecond(library.fps)
    stage.SetFramesPerSecond(library.fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(max(last, 0))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)

    root_path = Sdf.Path.absoluteRootPath.AppendChild(library.name)
    root = stage.DefinePrim(root_path, "FightMotionLibrary")
    stage.SetDefaultPrim(root)
    capture = UsdSkel.Root.Define(stage, root_path.AppendChild("Capture"))
    skeleton_path = capture.GetPath().AppendChild("Skeleton")
    usd_skeleton = skel.author_skeleton(stage, str(skeleton_path), library.skeleton)
    animation_paths = []
    for take_index, clip in enumerate(library.takes):
        animation_path = capture.GetPath().AppendChild(f"Take{take_index:03d}")
        skel.author_animation(stage, str(animation_path), library.skeleton, clip.lrot, clip.lpos,
                              np.arange(clip.frame_count, dtype=float))
        animation_paths.append(animation_path)
    binding = UsdSkel.BindingAPI.Apply(usd_skeleton.GetPrim())
    if animation_paths:
        binding.CreateAnimationSourceRel().SetTargets([animation_paths[0]])

    names = skel.joint_names(library.skeleton)
    roles = role_names(library.skeleton, library.joints)
    index_of = {name: i for i, name in enumerate(library.skeleton.names)}
    if source_files is None:
        source_files = [str(clip.meta.get("source", clip.name)) for clip in library.takes]
    uniform = Sdf.VariabilityUniform
    _set(root, "fight:performer", Sdf.ValueTypeNames.String, library.performer)
    _set(root, "fight:styleTags", Sdf.ValueTypeNames.TokenArray, list(library.style_tags))
    _set(root, "fight:framesPerSecond", Sdf.ValueTypeNames.Double, float(library.fps))
    _set(root, "fight:jointRoles", Sdf.ValueTypeNames.TokenArray, list(ROLES))
    _set(root, "fight:roleJoints", Sdf.ValueTypeNames.TokenArray,
         [names[index_of[roles[role]]] for role in ROLES])
    # Capture files that exist are recorded relative to the library, so the pair can move
    # together; a temporary take that is gone would only be an unresolvable dependency.
    existing = [os.path.relpath(Path(s).resolve(), path.resolve().parent).replace(os.sep, "/")
                for s in source_files if Path(s).is_file()]
    if existing:
        _set(root, "fight:sourceFiles", Sdf.ValueTypeNames.AssetArray,
             [Sdf.AssetPath(s) for s in existing])
    root.CreateRelationship("fight:skeleton", custom=False).SetTargets([skeleton_path])
    root.CreateRelationship("fight:animations", custom=False).SetTargets(animation_paths)
    del uniform

    nodes_path = root_path.AppendChild("Nodes")
    stage.DefinePrim(nodes_path, "Scope")
    node_paths = []
    for node in library.nodes:
        prim = stage.DefinePrim(nodes_path.AppendChild(node.name), "FightPoseNode")
        _set(prim, "fight:centrePose", Sdf.ValueTypeNames.Float3Array,
             Vt.Vec3fArray.FromNumpy(np.asarray(node.centre, dtype=np.float32)))
        _set(prim, "fight:members", Sdf.ValueTypeNames.Int, int(node.members))
        _set(prim, "fight:rmsRadius", Sdf.ValueTypeNames.Float, float(node.rms_radius))
        node_paths.append(prim.GetPath())

    actions_path = root_path.AppendChild("Actions")
    stage.DefinePrim(actions_path, "Scope")
    action_paths = {}
    for action in library.actions:
        prim = stage.DefinePrim(actions_path.AppendChild(action.name), "FightAction")
        action_paths[action.name] = prim.GetPath()
        prim.CreateRelationship("fight:animation", custom=False).SetTargets(
            [animation_paths[action.take]])
        values = [
            ("fight:startFrame", Sdf.ValueTypeNames.Int, int(action.start)),
            ("fight:endFrame", Sdf.ValueTypeNames.Int, int(action.end)),
            ("fight:kind", Sdf.ValueTypeNames.Token, action.kind),
            ("fight:label", Sdf.ValueTypeNames.Token, action.label),
            ("fight:height", Sdf.ValueTypeNames.Token, action.height),
            ("fight:direction", Sdf.ValueTypeNames.Token, action.direction),
            ("fight:range", Sdf.ValueTypeNames.Token, action.range),
            ("fight:effector", Sdf.ValueTypeNames.Token,
             names[index_of[action.effector]] if action.effector in index_of else ""),
            ("fight:hitFrame", Sdf.ValueTypeNames.Int, int(action.hit_frame)),
            ("fight:reach", Sdf.ValueTypeNames.Float, float(action.reach_m)),
            ("fight:impactSpeed", Sdf.ValueTypeNames.Float, float(action.impact_speed)),
            ("fight:rootDelta", Sdf.ValueTypeNames.Float3, Gf.Vec3f(*action.root_delta)),
            ("fight:turn", Sdf.ValueTypeNames.Float, math.degrees(action.turn)),
            ("fight:confidence", Sdf.ValueTypeNames.Float, float(action.confidence)),
            ("fight:protect", Sdf.ValueTypeNames.Float2, Gf.Vec2f(*action.protect)),
        ]
        for name, value_type, value in values:
            _set(prim, name, value_type, value)
        if 0 <= action.start_node < len(node_paths):
            prim.CreateRelationship("fight:startNode", custom=False).SetTargets(
                [node_paths[action.start_node]])
        if 0 <= action.end_node < len(node_paths):
            prim.CreateRelationship("fight:endNode", custom=False).SetTargets(
                [node_paths[action.end_node]])
        if action.label == "blend":  # captured actions leave the blend properties out
            prim.CreateRelationship("fight:blendSources", custom=False).SetTargets(
                [action_paths[name] for name in action.blend_sources if name in action_paths])
            _set(prim, "fight:blendSeconds", Sdf.ValueTypeNames.Float,
                 float(action.blend_seconds))

    counters_path = root_path.AppendChild("Counters")
    stage.DefinePrim(counters_path, "Scope")
    for counter in library.counters:
        prim = stage.DefinePrim(counters_path.AppendChild(counter.name), "FightCounter")
        prim.CreateRelationship("fight:attacks", custom=False).SetTargets(
            [action_paths[name] for name in counter.attacks if name in action_paths])
        prim.CreateRelationship("fight:defenses", custom=False).SetTargets(
            [action_paths[name] for name in counter.defenses if name in action_paths])
        _set(prim, "fight:window", Sdf.ValueTypeNames.Float2, Gf.Vec2f(*counter.window))
        _set(prim, "fight:effectiveness", Sdf.ValueTypeNames.Float, float(counter.effectiveness))
        _set(prim, "fight:source", Sdf.ValueTypeNames.Token, counter.source)

    layer = stage.GetRootLayer()
    layer.documentation = (f"usdfight motion library '{library.name}' of {library.performer}: "
                           f"{len(library.actions)} actions, {len(library.nodes)} pose nodes, "
                           f"{len(library.counters)} counters")
    skel.export_layer(layer, path)
    return path


def _set(prim: Usd.Prim, name: str, value_type, value) -> None:
    """Author a uniform schema attribute (explicit values, so DCCs without the plugin see them)."""
    attribute = prim.CreateAttribute(name, value_type, custom=False,
                                     variability=Sdf.VariabilityUniform)
    attribute.Set(value)


def find_libraries(stage: Usd.Stage) -> list[str]:
    """Prim paths of every FightMotionLibrary of the composed stage."""
    return [str(prim.GetPath()) for prim in stage.Traverse()
            if prim.GetTypeName() == "FightMotionLibrary"]


def read_library(stage: Usd.Stage, prim_path: str | None = None,
                 load_takes: bool = True) -> MotionLibrary:
    """The composed :class:`MotionLibrary` at ``prim_path`` (the first one when ``None``).

    Label, kind and figure overrides from stronger layers are respected; counter rows come
    from the composed ``FightCounter`` children, label-based rows expanded to the library's
    actions with those labels. ``load_takes=False`` skips the capture arrays (empty takes).
    """
    ensure_registered()
    where = stage.GetRootLayer().identifier
    if prim_path is None:
        found = find_libraries(stage)
        if not found:
            raise MalformedStage(f"{where}: no FightMotionLibrary prim; ingest a take first "
                                 "(usdfight ingest take.bvh -o library.usdc)")
        prim_path = found[0]
    root = stage.GetPrimAtPath(prim_path)
    if not root or root.GetTypeName() != "FightMotionLibrary":
        raise MalformedStage(f"{where}: {prim_path} is not a FightMotionLibrary prim")

    skeleton_targets = relationship_targets(root, "fight:skeleton")
    if not skeleton_targets or not stage.GetPrimAtPath(skeleton_targets[0]).IsA(UsdSkel.Skeleton):
        raise MalformedStage(f"{where}: {prim_path}.fight:skeleton does not target a Skeleton; "
                             "point it at the capture's Skeleton prim")
    usd_skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(skeleton_targets[0]))
    tokens = [str(t) for t in usd_skeleton.GetJointsAttr().Get() or []]
    skeleton, rest_rot, rest_pos = skel._skeleton_from_prim(where, usd_skeleton, tokens)
    fps = float(attribute_value(root, "fight:framesPerSecond", 60.0))

    animation_targets = relationship_targets(root, "fight:animations")
    takes: list[Clip] = []
    for target in animation_targets:
        prim = stage.GetPrimAtPath(target)
        if not prim or not prim.IsA(UsdSkel.Animation):
            raise MalformedStage(f"{where}: {prim_path}.fight:animations targets {target}, "
                                 "which is not a SkelAnimation")
        if load_takes:
            animation = UsdSkel.Animation(prim)
            times = skel._sample_times(animation)
            stage_lrot, stage_lpos = skel._animation_arrays(where, animation, tokens, rest_rot,
                                                            rest_pos, times)
            # A library referenced into a shot keeps the units of the layer that wrote it.
            take_up_axis, take_metres_per_unit = skel.authored_units(animation.GetRotationsAttr())
            lrot, lpos = skel.stage_to_core(stage_lrot, stage_lpos, skeleton.parents,
                                            take_up_axis, take_metres_per_unit)
            takes.append(Clip(skeleton, quat_normalize(lrot), lpos, fps, str(target),
                              {"source": where, "animation": str(target)}))
        else:
            takes.append(Clip(skeleton, np.zeros((0, skeleton.joint_count, 4)),
                              np.zeros((0, skeleton.joint_count, 3)), fps, str(target)))
    take_of = {str(t): i for i, t in enumerate(animation_targets)}

    roles = [str(t) for t in attribute_value(root, "fight:jointRoles", []) or []]
    role_joints = [str(t) for t in attribute_value(root, "fight:roleJoints", []) or []]
    joints = detect_joints(skeleton, {r: j for r, j in zip(roles, role_joints) if r in ROLES})

    nodes: list[PoseNode] = []
    node_of: dict[str, int] = {}
    actions: list[Action] = []
    counter_prims: list[Usd.Prim] = []
    for prim in Usd.PrimRange(root):
        type_name = prim.GetTypeName()
        if type_name == "FightPoseNode":
            node_of[str(prim.GetPath())] = len(nodes)
            centre = np.array(attribute_value(prim, "fight:centrePose", []), dtype=float)
            nodes.append(PoseNode(prim.GetName(), centre.reshape(-1, 3),
                                  int(attribute_value(prim, "fight:members", 0)),
                                  float(attribute_value(prim, "fight:rmsRadius", 0.0))))
        elif type_name == "FightCounter":
            counter_prims.append(prim)
    for prim in Usd.PrimRange(root):
        if prim.GetTypeName() == "FightAction":
            actions.append(_read_action(where, prim, take_of, node_of, takes, skeleton))
    by_label: dict[str, list[str]] = {}
    for action in actions:
        by_label.setdefault(action.label, []).append(action.name)
    action_of_path = {str(p.GetPath()): p.GetName() for p in Usd.PrimRange(root)
                      if p.GetTypeName() == "FightAction"}
    counters = [_read_counter(where, prim, action_of_path, by_label) for prim in counter_prims]
    tags = tuple(str(t) for t in attribute_value(root, "fight:styleTags", []) or [])
    sources = [str(a.path) for a in attribute_value(root, "fight:sourceFiles", []) or []]
    return MotionLibrary(name=root.GetName(), performer=str(attribute_value(
        root, "fight:performer", "")), skeleton=skeleton, joints=joints, takes=takes,
        actions=actions, nodes=nodes, counters=counters, style_tags=tags, fps=fps,
        source=", ".join(sources))


def _read_action(where: str, prim: Usd.Prim, take_of: dict[str, int], node_of: dict[str, int],
                 takes: list[Clip], skeleton) -> Action:
    """One composed FightAction prim as an :class:`Action`."""
    path = prim.GetPath()
    targets = relationship_targets(prim, "fight:animation")
    if not targets or str(targets[0]) not in take_of:
        raise MalformedStage(f"{where}: {path}.fight:animation does not target one of the "
                             "library's fight:animations")
    take = take_of[str(targets[0])]
    start = int(attribute_value(prim, "fight:startFrame", 0))
    end = int(attribute_value(prim, "fight:endFrame", 0))
    frames = takes[take].frame_count
    if end <= start or start < 0 or (frames and end >= frames):
        raise MalformedStage(f"{where}: {path} spans frames {start}..{end}, outside its take of "
                             f"{frames} frames or empty; fix fight:startFrame/fight:endFrame")
    kind = str(attribute_value(prim, "fight:kind", "unknown"))
    label = str(attribute_value(prim, "fight:label", "unknown"))
    if kind not in LABELS_BY_KIND or label not in ALL_LABELS:
        raise MalformedStage(f"{where}: {path} has kind '{kind}' label '{label}', not in the "
                             "vocabulary of DESIGN.md")
    if label not in LABELS_BY_KIND[kind]:
        # An artist relabelled without changing the kind: the label decides.
        kind = next(k for k, labels in LABELS_BY_KIND.items() if label in labels)
    effector = str(attribute_value(prim, "fight:effector", ""))
    if effector and effector not in skeleton.names:
        raise MalformedStage(f"{where}: {path}.fight:effector '{effector}' is not a joint of the "
                             "library's Skeleton")

    def node(name: str) -> int:
        targets = relationship_targets(prim, name)
        return node_of.get(str(targets[0]), -1) if targets else -1

    delta = attribute_value(prim, "fight:rootDelta", (0.0, 0.0, 0.0))
    protect = attribute_value(prim, "fight:protect", (0.0, 0.0))
    return Action(
        name=prim.GetName(), take=take, start=start, end=end, kind=kind, label=label,
        height=str(attribute_value(prim, "fight:height", "none")),
        direction=str(attribute_value(prim, "fight:direction", "none")),
        range=str(attribute_value(prim, "fight:range", "none")), effector=effector,
        hit_frame=int(attribute_value(prim, "fight:hitFrame", -1)),
        reach_m=float(attribute_value(prim, "fight:reach", 0.0)),
        impact_speed=float(attribute_value(prim, "fight:impactSpeed", 0.0)),
        root_delta=tuple(float(v) for v in delta),
        turn=math.radians(float(attribute_value(prim, "fight:turn", 0.0))),
        confidence=float(attribute_value(prim, "fight:confidence", 1.0)),
        start_node=node("fight:startNode"), end_node=node("fight:endNode"),
        protect=(float(protect[0]), float(protect[1])),
        blend_sources=_blend_sources(prim),
        blend_seconds=float(attribute_value(prim, "fight:blendSeconds", 0.0)))


def _blend_sources(prim: Usd.Prim) -> tuple[str, str]:
    """Names of the two actions a blended transition joins, ``("", "")`` when none."""
    names = [target.name for target in relationship_targets(prim, "fight:blendSources")]
    names += ["", ""]
    return (names[0], names[1])


def _read_counter(where: str, prim: Usd.Prim, action_of_path: dict[str, str],
                  by_label: dict[str, list[str]]) -> Counter:
    """One composed FightCounter prim as a :class:`Counter` (labels expanded to actions)."""
    def members(rel: str, labels: str) -> tuple[str, ...]:
        names = []
        for target in relationship_targets(prim, rel):
            if str(target) not in action_of_path:
                raise MalformedStage(f"{where}: {prim.GetPath()}.{rel} targets {target}, which "
                                     "is not a FightAction of this library")
            names.append(action_of_path[str(target)])
        for label in attribute_value(prim, labels, []) or []:
            names.extend(by_label.get(str(label), []))
        return tuple(dict.fromkeys(names))

    window = attribute_value(prim, "fight:window", (0.0, 0.0))
    effectiveness = float(attribute_value(prim, "fight:effectiveness", 1.0))
    if not 0.0 <= effectiveness <= 1.0 or window[1] < window[0]:
        raise MalformedStage(f"{where}: {prim.GetPath()} has effectiveness {effectiveness} or "
                             f"window {tuple(window)}; use e in [0, 1] and earliest <= latest")
    return Counter(prim.GetName(), members("fight:attacks", "fight:attackLabels"),
                   members("fight:defenses", "fight:defenseLabels"),
                   (float(window[0]), float(window[1])), effectiveness,
                   str(attribute_value(prim, "fight:source", "automatic")))
