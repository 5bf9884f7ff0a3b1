"""From takes to a motion library: segment, classify, cluster poses, repair, match counters.

:func:`build_library` is the whole of ``usdfight ingest`` short of file I/O (takes of any
frame rates, resampled to one; blended transitions where clips do not meet): it reads only
the clips' arrays (never labels or answer sheets) and returns a
:class:`usdfight.records.MotionLibrary` plus a report dict the command line prints.
"""

from __future__ import annotations

import logging
from collections import Counter as Tally
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from usdfight.analysis import bodyframe, classify, contacts, counters, graph, segment, transitions
from usdfight.analysis.joints import detect_joints, upper_body
from usdfight.errors import BadInput, EmptyLibrary
from usdfight.motion.resample import resample
from usdfight.motion.rotations import quat_apply
from usdfight.motion.skeleton import Clip
from usdfight.records import Action, MotionLibrary, PoseNode

log = logging.getLogger(__name__)

Progress = Callable[[str, float], None]
"""``progress(step, share_done)`` callback, share in [0, 1]."""
MIN_TAKE_SECONDS = 1.0
"""Shortest take the analysis accepts: a few of the shortest actions (0.35 s) and their
double-support phases."""
LONG_TAKE_SEGMENTS = 200
"""Takes with at least this many segments report classification progress as it goes."""


def _check_clip(clip: Clip) -> None:
    """Raise :class:`BadInput` for clips the analysis cannot use."""
    if clip.frame_count < 2 or clip.duration < MIN_TAKE_SECONDS:
        raise BadInput(f"{clip.name or 'take'}: holds {clip.duration:.2f} s of capture "
                       f"({clip.frame_count} frames); a take needs at least "
                       f"{MIN_TAKE_SECONDS:g} s to be cut into actions")
    if not (np.all(np.isfinite(clip.lrot)) and np.all(np.isfinite(clip.lpos))):
        raise BadInput(f"{clip.name or 'take'}: holds NaN or infinite values; re-export the take")
    if not np.isfinite(clip.fps) or clip.fps <= 0:
        raise BadInput(f"{clip.name or 'take'}: frame rate {clip.fps} is not positive")


def floor_level(gpos: np.ndarray, feet: tuple[int, ...]) -> float:
    """Height of the floor, metres: the 2nd percentile of the lowest foot joint per frame."""
    return float(np.percentile(np.min(gpos[:, list(feet), 1], axis=1), 2.0))


def body_pose(gpos_frame: np.ndarray, hips: int, heading: float) -> np.ndarray:
    """``(J, 3)`` floor-levelled world pose in the body frame at that frame, metres."""
    return bodyframe.to_body_frame(gpos_frame, gpos_frame[hips], heading)


def build_library(clips: list[Clip], name: str, performer: str,
                  joint_overrides: dict[str, str] | None = None,
                  style_tags: tuple[str, ...] = (), progress: Progress | None = None,
                  source: str = "") -> tuple[MotionLibrary, dict]:
    """Analyse ``clips`` (one performer, one skeleton, metres, Y up) into a motion library.

    Takes of different frame rates are resampled to the highest of them, the library's rate.
    After the graph's repair (re-attachment), blended transitions join what still cannot be
    reached and left (:mod:`usdfight.analysis.transitions`); they are appended to the actions
    (kind ``transition``, label ``blend``) with their motions as extra takes.

    Returns the library and a report: per take its frame rate, the cut rules used and how
    many of its segments were kept, actions by kind and label, the graph's size and LSCC
    share before repair, the share of segments kept after it, re-attachments, blends and
    trims, the largest node radius, the counter matching figures and the warnings.
    """
    if not clips:
        raise BadInput("no takes given; pass at least one BVH or USD take")
    skeleton = clips[0].skeleton
    joints = detect_joints(skeleton, joint_overrides)  # a skeleton without feet says so first
    for clip in clips:
        _check_clip(clip)
        if clip.skeleton.names != skeleton.names:
            raise BadInput(f"{clip.name}: its joints differ from {clips[0].name}'s; one library "
                           "holds one skeleton, ingest the takes into separate libraries")
    # One library rate, the highest of the takes: slower takes are resampled up to it, so
    # no take loses motion and every action plays at the rate the library records.
    fps = max(float(clip.fps) for clip in clips)
    source_rates = [float(clip.fps) for clip in clips]
    clips = [resample(clip, fps) for clip in clips]
    # Footwork moves the legs between punches; the guard is judged on the upper body.
    upper = upper_body(skeleton, joints)
    say = progress or (lambda step, share: None)

    raw: list[tuple[int, int, int, classify.Classification]] = []
    take_reports = []
    feature_sets = []
    sources: list[transitions.Source] = []
    for take_index, clip in enumerate(clips):
        say(f"take {take_index + 1}/{len(clips)}: forward kinematics",
            0.9 * take_index / len(clips))
        grot, gpos = clip.global_transforms()
        floor = floor_level(gpos, joints.feet())
        gpos[..., 1] -= floor
        contact = contacts.foot_contacts(gpos, fps, joints)
        leg = contacts.leg_length(gpos, joints)
        heading = bodyframe.smooth_headings(bodyframe.headings(gpos, joints), fps)
        stand = float(np.percentile(gpos[:, joints.head, 1], 90))
        cut = segment.segment_take(gpos, fps, contact, joints.hips, leg,
                                   bodyframe.local_poses(gpos, joints.hips, heading)[:, upper],
                                   stand)
        head_up = quat_apply(grot[:, joints.head], np.array([0.0, 1.0, 0.0]))
        features = classify.take_features(gpos, heading, cut.energy, fps, joints, head_up,
                                          skeleton.names)
        feature_sets.append(features)
        sources.append(transitions.Source(clip, features.gpos, features.heading, contact, floor))
        median = float(np.median(cut.energy))
        segments = cut.segments()
        say(f"take {take_index + 1}/{len(clips)}: classifying {len(segments)} segments",
            0.9 * (take_index + 0.5) / len(clips))
        # Long takes (a few minutes) get a step of the progress bar every tenth of the way.
        step = max(1, len(segments) // 10) if len(segments) >= LONG_TAKE_SEGMENTS else 0
        support = [rule == "support" for rule in cut.rules]
        for number, (start, end) in enumerate(segments):
            stride = (support[number], support[number + 1])
            raw.append((take_index, start, end,
                        classify.classify_segment(features, skeleton, joints, start, end, median,
                                                  stride)))
            if step and number % step == step - 1:
                share = (take_index + 0.5 + 0.5 * (number + 1) / len(segments)) / len(clips)
                say(f"take {take_index + 1}/{len(clips)}: classified {number + 1} of "
                    f"{len(segments)} segments", 0.9 * share)
        take_reports.append({"take": clip.name, "fps": source_rates[take_index],
                             "frames": clip.frame_count,
                             "seconds": clip.duration, "segments": len(segments),
                             "cuts": cut.rule_counts(),
                             "cut_frames": [(int(f), r) for f, r in zip(cut.cuts, cut.rules)],
                             "double_support_share": float(np.mean(np.all(contact, axis=1)))})

    say("clustering poses", 0.9)
    poses = []
    for take_index, start, end, _ in raw:
        features = feature_sets[take_index]
        for frame in (start, end):
            poses.append(body_pose(features.gpos[frame], joints.hips, features.heading[frame]))
    poses_arr = np.array(poses) if poses else np.zeros((0, skeleton.joint_count, 3))
    labels = graph.cluster_poses(poses_arr)
    node_count = int(labels.max()) + 1 if labels.size else 0
    centres = np.array([poses_arr[labels == n].mean(axis=0) for n in range(node_count)])
    radii = [float(graph.rms_distance(poses_arr[labels == n], centres[n]).max())
             for n in range(node_count)]
    starts, ends = labels[0::2], labels[1::2]
    new_starts, new_ends, keep, repair = graph.repair_graph(centres, starts, ends)
    captured_inside = keep.copy()
    say("blending transitions", 0.92)
    blends = _blend_transitions(raw, sources, joints, fps, node_count, new_starts, new_ends,
                                poses_arr)
    if blends:
        # The blends join the graph as edges; what still cannot be reached and left goes.
        inside = graph.strongly_connected(
            node_count, np.concatenate([new_starts, [b.start_node for b in blends]]),
            np.concatenate([new_ends, [b.end_node for b in blends]]))
        keep = inside[:len(raw)]
        blends = [b for b, kept in zip(blends, inside[len(raw):]) if kept]
        repair.trimmed = [int(e) for e in np.flatnonzero(~keep)]
        repair.lscc_share_after = float(keep.mean()) if len(raw) else 1.0

    # Renumber nodes used by kept actions, in order of first use.
    used: dict[int, int] = {}
    for keep_it, a, b in zip(keep, new_starts, new_ends):
        if keep_it:
            used.setdefault(int(a), len(used))
            used.setdefault(int(b), len(used))
    for made in blends:
        used.setdefault(made.start_node, len(used))
        used.setdefault(made.end_node, len(used))
    members = Tally(int(n) for n in labels)
    nodes = [PoseNode(f"n{new:03d}", centres[old].astype(float), members[old], radii[old])
             for old, new in sorted(used.items(), key=lambda item: item[1])]

    warnings = _lost_takes(clips, raw, keep, take_reports)
    warnings += _blended_takes(clips, raw, keep, captured_inside, blends)
    warnings += _no_fighting(clips, raw, keep)
    for warning in warnings:
        log.warning("%s", warning)
    if not any(keep):
        names = ", ".join(clip.name for clip in clips)
        raise EmptyLibrary(f"{names}: no action is left after the action graph's repair "
                           f"({len(raw)} segments, every one trimmed), so there is no library "
                           "to write; ingest these takes together with takes whose poses "
                           "connect to theirs (a guard the performer returns to)")

    actions: list[Action] = []
    name_of: dict[int, str] = {}
    for segment_index, (keep_it, (take_index, start, end, result), a, b) in enumerate(
            zip(keep, raw, new_starts, new_ends)):
        if not keep_it:
            continue
        name_of[segment_index] = f"a{len(actions):04d}"
        actions.append(Action(
            name=f"a{len(actions):04d}", take=take_index, start=start, end=end,
            kind=result.kind, label=result.label, height=result.height,
            direction=result.direction, range=result.range, effector=result.effector,
            hit_frame=result.hit_frame, reach_m=result.reach_m,
            impact_speed=result.impact_speed, root_delta=result.root_delta, turn=result.turn,
            confidence=result.confidence, start_node=used[int(a)], end_node=used[int(b)],
            protect=result.protect))
    takes = list(clips)
    for made in blends:
        actions.append(Action(
            name=f"a{len(actions):04d}", take=len(takes), start=0,
            end=made.clip.frame_count - 1, kind="transition", label="blend",
            root_delta=made.root_delta, turn=made.turn, confidence=1.0,
            start_node=used[made.start_node], end_node=used[made.end_node],
            blend_sources=(name_of.get(made.source, ""), name_of.get(made.target, "")),
            blend_seconds=(made.clip.frame_count - 1) / fps))
        takes.append(made.clip)

    say("matching attacks and defenses", 0.95)
    trajectories = _trajectories(actions, feature_sets, joints, skeleton)
    rows, counter_report = counters.match_counters(actions, trajectories, fps)

    library = MotionLibrary(name=name, performer=performer, skeleton=skeleton, joints=joints,
                            takes=takes, actions=actions, nodes=nodes, counters=rows,
                            style_tags=tuple(style_tags), fps=fps, source=source)
    kept_radii = [node.rms_radius for node in nodes]
    report = {
        "takes": take_reports,
        "actions": len(actions),
        "by_kind": dict(sorted(Tally(a.kind for a in actions).items())),
        "by_label": dict(sorted(Tally(a.label for a in actions).items())),
        "unknown": sum(a.kind == "unknown" for a in actions),
        "nodes": len(nodes),
        "max_node_rms_m": max(kept_radii) if kept_radii else 0.0,
        "lscc_share_before_repair": repair.lscc_share_before,
        "lscc_share_after_repair": repair.lscc_share_after,
        "reattached": len(repair.reattached),
        "trimmed": len(repair.trimmed),
        "blends": len(blends),
        "blend_seconds": [round((b.clip.frame_count - 1) / fps, 4) for b in blends],
        "fps": fps,
        "trimmed_segments": [(raw[i][0], raw[i][1], raw[i][2]) for i in repair.trimmed],
        "counters": counter_report,
        "warnings": warnings,
    }
    say("done", 1.0)
    return library, report


@dataclass(frozen=True)
class _Blend:
    """A blended transition made for the graph, before it becomes an :class:`Action`."""

    clip: Clip
    source: int
    target: int
    start_node: int
    end_node: int
    root_delta: tuple[float, float, float]
    turn: float


def _blend_transitions(raw: list, sources: list[transitions.Source], joints, fps: float,
                       node_count: int, starts: np.ndarray, ends: np.ndarray,
                       poses: np.ndarray) -> list[_Blend]:
    """The blended transitions the graph needs (:mod:`usdfight.analysis.transitions`)."""
    if not raw:
        return []
    needed = transitions.needed_transitions(node_count, starts, ends, poses[0::2], poses[1::2])
    made = []
    for transition in needed:
        take_a, _, frame_a, _ = raw[transition.source]
        take_b, frame_b, _, _ = raw[transition.target]
        frames = transitions.blend_frames(transition.cost, fps)
        clip, _ = transitions.blend(
            sources[take_a], frame_a, sources[take_b], frame_b, frames, joints,
            name=f"blend_{sources[take_a].clip.name}_{frame_a}_{sources[take_b].clip.name}_"
                 f"{frame_b}")
        root_delta, turn = transitions.blend_motion_figures(clip, joints)
        made.append(_Blend(clip, transition.source, transition.target,
                           int(ends[transition.source]), int(starts[transition.target]),
                           root_delta, turn))
    return made


def _blended_takes(clips: list[Clip], raw: list, keep, captured_inside,
                   blends: list[_Blend]) -> list[str]:
    """One warning per take kept only through blended transitions: none of its actions meets
    the rest of the capture (the largest strongly connected component of captured actions)."""
    warnings = []
    for take_index, clip in enumerate(clips):
        mine = [i for i, (take, _, _, _) in enumerate(raw) if take == take_index]
        if not mine or any(captured_inside[i] for i in mine) or not any(keep[i] for i in mine):
            continue
        warnings.append(
            f"{clip.name}: none of its {len(mine)} actions shares a pose with the rest of the "
            f"capture; it is kept only through the {len(blends)} blended transitions (label "
            "blend) made at ingest; for captured transitions, ingest it with takes that "
            "return to its poses")
    return warnings


def _no_fighting(clips: list[Clip], raw: list, keep) -> list[str]:
    """A warning when no attack and no defense is kept: the library can only move."""
    kinds = {result.kind for (_, _, _, result), kept in zip(raw, keep) if kept}
    if not any(keep) or kinds & {"attack", "defense"}:
        return []
    names = ", ".join(clip.name for clip in clips)
    return [(f"{names}: no attack or defense among the {int(np.sum(keep))} kept actions: a "
             "fighter using this library can only move (a Path Follower or a Runaway); ingest "
             "these takes with the performer's fighting takes for a fighter that fights")]


def _lost_takes(clips: list[Clip], raw: list, keep, take_reports: list[dict]) -> list[str]:
    """One warning per take that gave segments of which the graph's repair kept none.

    Also records in each take's report how many of its segments were ``kept``.
    """
    kept = Tally(take_index for (take_index, _, _, _), keep_it in zip(raw, keep) if keep_it)
    given = Tally(take_index for take_index, _, _, _ in raw)
    warnings = []
    for take_index, clip in enumerate(clips):
        take_reports[take_index]["kept"] = int(kept[take_index])
        if given[take_index] and not kept[take_index]:
            warnings.append(
                f"{clip.name}: all {given[take_index]} of its actions were trimmed: their start "
                "and end poses are not connected both ways to the rest of the action graph "
                "(its largest strongly connected component), so the solver could never reach "
                "them and leave again; ingest it with takes that return to the same poses")
    return warnings


def _trajectories(actions: list[Action], feature_sets: list[classify.TakeFeatures],
                  joints, skeleton) -> counters.Trajectories:
    """Body-frame effector paths of attacks and target paths of defenses, for the replay."""
    effector: dict[str, np.ndarray] = {}
    targets: dict[str, dict[str, np.ndarray]] = {}
    for action in actions:
        if action.kind not in ("attack", "defense"):
            continue
        features = feature_sets[action.take]
        gpos = features.gpos[action.start:action.end + 1]
        body = bodyframe.to_body_frame(gpos, gpos[0, joints.hips],
                                       float(features.heading[action.start]))
        if action.kind == "attack":
            effector[action.name] = body[:, skeleton.index(action.effector)]
        elif action.kind == "defense":
            torso = 0.5 * (body[:, joints.hips] + 0.5 * (body[:, joints.left_shoulder]
                                                         + body[:, joints.right_shoulder]))
            targets[action.name] = {
                "high": body[:, joints.head], "middle": torso, "low": body[:, joints.hips],
                "hands": body[:, [joints.left_hand, joints.right_hand]]}
    return counters.Trajectories(effector, targets)


def summary_lines(report: dict) -> list[str]:
    """The ingest summary table (takes and cut rules, actions by kind and label, graph,
    counters) as text lines."""
    lines = [f"{'take':<32} {'seconds':>8} {'fps':>6} {'actions':>8} {'kept':>5}  cuts by rule"]
    for take in report["takes"]:
        rules = ", ".join(f"{rule} {count}" for rule, count in take["cuts"].items()
                          if rule not in ("takeStart", "takeEnd"))
        lines.append(f"{str(take['take'])[:32]:<32} {take['seconds']:>8.1f} "
                     f"{take.get('fps', report.get('fps', 0.0)):>6g} {take['segments']:>8} "
                     f"{take.get('kept', take['segments']):>5}  {rules}")
    lines.append("")
    lines.append(f"{'kind':<12} {'actions':>8}  labels")
    for kind, count in report["by_kind"].items():
        labels = ", ".join(f"{label} {n}" for label, n in report["by_label"].items()
                           if label in _labels_of(kind))
        lines.append(f"{kind:<12} {count:>8}  {labels}")
    lines.append(f"{'total':<12} {report['actions']:>8}")
    lines.append("")
    lines.append(f"graph: {report['nodes']} pose nodes (largest radius "
                 f"{report['max_node_rms_m'] * 100:.1f} cm RMS), largest strongly connected "
                 f"component {report['lscc_share_before_repair']:.0%} of actions before repair; "
                 f"{report['reattached']} edge ends re-attached, {report.get('blends', 0)} "
                 f"blended transitions added, {report['trimmed']} trimmed; "
                 f"{report['lscc_share_after_repair']:.0%} of segments kept")
    counters_report = report["counters"]
    lines.append(f"counters: {counters_report['rows']} rows from {counters_report['attacks']} "
                 f"attacks x {counters_report['defenses']} defenses "
                 f"({counters_report['pairs_rejected_by_replay']} of "
                 f"{counters_report['pairs_replayed']} replayed pairs rejected)")
    if "output" in report:
        lines.append(f"wrote {report['output']}")
    return lines


def _labels_of(kind: str) -> tuple[str, ...]:
    from usdfight.records import LABELS_BY_KIND

    return LABELS_BY_KIND.get(kind, ())
