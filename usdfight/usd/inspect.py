"""A summary of a fight stage: fighters, libraries and their action graphs, counters, styles.

Reads the prims directly through the usdFight schema attributes (the full library reader
lives elsewhere; a fighter's ``fight:character`` adds its joint match, from
:mod:`usdfight.usd.character`) into a plain JSON-ready dict (:func:`inspect_stage`), and renders it as
lines of text (:func:`summary_lines`). Graph connectivity treats each FightAction as a
directed edge from its ``fight:startNode`` to its ``fight:endNode`` pose node; the largest
strongly connected component is the part of the graph a fighter can keep moving around in.
"""

from __future__ import annotations

import os
from collections import Counter as Tally

import numpy as np
from pxr import Usd
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from usdfight.usd.stage import number_value, open_stage, relationship_targets, stage_units
from usdfight.usd.styles import STYLE_ATTRIBUTES, read_style

FIGHTER_API = "FightAvatarAPI"


def _first_target(prim: Usd.Prim, relationship: str) -> str:
    """The first target of ``relationship`` as a string, ``""`` when none."""
    targets = relationship_targets(prim, relationship)
    return str(targets[0]) if targets else ""


def graph_connectivity(node_paths: list[str], edges: list[tuple[str, str]]) -> dict:
    """Size figures of a directed pose graph.

    ``node_paths``: the pose nodes; ``edges``: (start node, end node) path pairs, one per
    action (targets outside ``node_paths`` are added as nodes). Returns nodes, edges,
    ``components`` (strongly connected) and ``largestComponent`` (nodes in the largest one).
    """
    index = {path: i for i, path in enumerate(node_paths)}
    for start, end in edges:
        for path in (start, end):
            index.setdefault(path, len(index))
    count = len(index)
    if count == 0:
        return {"nodes": 0, "edges": len(edges), "components": 0, "largestComponent": 0}
    rows = np.array([index[start] for start, _ in edges], dtype=np.int64)
    cols = np.array([index[end] for _, end in edges], dtype=np.int64)
    adjacency = coo_matrix((np.ones(len(edges)), (rows, cols)), shape=(count, count)).tocsr()
    components, labels = connected_components(adjacency, directed=True, connection="strong")
    largest = int(np.bincount(labels).max())
    return {"nodes": count, "edges": len(edges), "components": int(components),
            "largestComponent": largest}


def _library_summary(stage: Usd.Stage, library: Usd.Prim) -> dict:
    """Actions by kind and label, pose nodes, graph figures and counter rows of one library."""
    actions, nodes, counters = [], [], []
    for prim in Usd.PrimRange(library):
        type_name = prim.GetTypeName()
        if type_name == "FightAction":
            actions.append(prim)
        elif type_name == "FightPoseNode":
            nodes.append(prim)
        elif type_name == "FightCounter":
            counters.append(prim)
    kinds = Tally(str(a.GetAttribute("fight:kind").Get()) for a in actions)
    labels = Tally(str(a.GetAttribute("fight:label").Get()) for a in actions)
    edges, unlinked = [], 0
    for action in actions:
        start = _first_target(action, "fight:startNode")
        end = _first_target(action, "fight:endNode")
        if start and end:
            edges.append((start, end))
        else:
            unlinked += 1
    graph = graph_connectivity([str(n.GetPath()) for n in nodes], edges)
    graph["actionsWithoutNodes"] = unlinked
    return {
        "path": str(library.GetPath()),
        "performer": str(library.GetAttribute("fight:performer").Get() or ""),
        "framesPerSecond": float(number_value(library, "fight:framesPerSecond", 0.0)),
        "actions": len(actions),
        "actionsByKind": dict(sorted(kinds.items())),
        "actionsByLabel": dict(sorted(labels.items())),
        "poseNodes": len(nodes),
        "graph": graph,
        "counters": len(counters),
    }


def inspect_stage(stage: Usd.Stage) -> dict:
    """The summary of a composed stage as a JSON-ready dict (see the module docstring)."""
    up_axis, metres_per_unit, rate = stage_units(stage)
    fighters, libraries, styles, shots = [], [], [], []
    counters = 0
    events = Tally()
    for prim in stage.Traverse():
        type_name = prim.GetTypeName()
        if prim.HasAPI(FIGHTER_API):
            fighters.append({
                "path": str(prim.GetPath()),
                "team": str(prim.GetAttribute("fight:team").Get() or ""),
                "style": _first_target(prim, "fight:style"),
                "library": _first_target(prim, "fight:library"),
                "reactionLibrary": _first_target(prim, "fight:reactionLibrary"),
            })
            if _first_target(prim, "fight:character"):
                from usdfight.usd.character import match_summary

                fighters[-1]["character"] = _first_target(prim, "fight:character")
                fighters[-1]["characterMatch"] = match_summary(stage, prim)
        if type_name == "FightMotionLibrary":
            libraries.append(_library_summary(stage, prim))
        elif type_name == "FightCounter":
            counters += 1
        elif type_name == "FightStyle":
            style = read_style(prim)
            entry = {"path": str(prim.GetPath())}
            entry.update({attribute.split(":", 1)[1]: getattr(style, field)
                          for field, attribute in STYLE_ATTRIBUTES.items()})
            entry["desiredHeading"] = float(number_value(prim, "fight:desiredHeading"))
            styles.append(entry)
        elif type_name == "FightShot":
            shots.append({
                "path": str(prim.GetPath()),
                "startFrame": float(number_value(prim, "fight:startFrame")),
                "endFrame": float(number_value(prim, "fight:endFrame")),
                "seed": int(number_value(prim, "fight:seed")),
                "fighters": [str(t) for t in relationship_targets(prim, "fight:fighters")],
            })
        elif type_name == "FightEvent":
            events[str(prim.GetAttribute("fight:kind").Get())] += 1
    return {
        "file": stage.GetRootLayer().identifier,
        "units": {"upAxis": up_axis, "metersPerUnit": metres_per_unit,
                  "timeCodesPerSecond": rate},
        "fighters": fighters,
        "libraries": libraries,
        "counters": counters,
        "styles": styles,
        "shots": shots,
        "events": dict(sorted(events.items())),
    }


def inspect_file(path: str | os.PathLike) -> dict:
    """Open ``path`` (schemas checked, unreadable files raise) and summarise it."""
    return inspect_stage(open_stage(path))


def _tally_text(tally: dict) -> str:
    """``kind 3, other 1`` or ``none``."""
    return ", ".join(f"{key} {value}" for key, value in tally.items()) or "none"


def summary_lines(summary: dict) -> list[str]:
    """The :func:`inspect_stage` summary as human-readable lines."""
    units = summary["units"]
    header = (f"{summary['file']}: upAxis {units['upAxis']}, {units['metersPerUnit']:g} m per "
              f"unit, {units['timeCodesPerSecond']:g} time codes per second")
    lines = [header]
    lines.append(f"fighters: {len(summary['fighters'])}")
    for fighter in summary["fighters"]:
        lines.append(f"  {fighter['path']}: team {fighter['team'] or '-'}, style "
                     f"{fighter['style'] or '-'}, library {fighter['library'] or '-'}")
        if fighter.get("character"):
            match = fighter.get("characterMatch") or {}
            lines.append(f"    character {fighter['character']}: joint map (capture -> "
                         f"character) {', '.join(match.get('pairs', [])) or '-'}")
            for key, title in (("unusedCapture", "capture joints driving nothing"),
                               ("atRest", "character joints held at rest"),
                               ("followHips", "character joints following the hips"),
                               ("unmatchedCoreJoints", "core joints unmatched")):
                if match.get(key):
                    lines.append(f"      {title}: {', '.join(match[key])}")
    lines.append(f"libraries: {len(summary['libraries'])}")
    for library in summary["libraries"]:
        graph = library["graph"]
        lines.append(f"  {library['path']}: performer {library['performer'] or '-'}, "
                     f"{library['actions']} actions, {library['poseNodes']} pose nodes, "
                     f"{library['counters']} counter rows")
        lines.append(f"    by kind: {_tally_text(library['actionsByKind'])}")
        lines.append(f"    by label: {_tally_text(library['actionsByLabel'])}")
        lines.append(f"    graph: {graph['nodes']} nodes, {graph['edges']} edges, "
                     f"{graph['components']} strongly connected components, largest "
                     f"{graph['largestComponent']} nodes, {graph['actionsWithoutNodes']} "
                     "actions without start/end nodes")
    lines.append(f"counter table: {summary['counters']} rows")
    lines.append(f"styles: {len(summary['styles'])}")
    for style in summary["styles"]:
        weights = ", ".join(f"{key} {value:g}" for key, value in style.items()
                            if key not in ("path",))
        lines.append(f"  {style['path']}: {weights}")
    for shot in summary["shots"]:
        lines.append(f"shot {shot['path']}: frames {shot['startFrame']:g}-{shot['endFrame']:g}, "
                     f"seed {shot['seed']}, {len(shot['fighters'])} fighters listed")
    if summary["events"]:
        lines.append(f"events: {_tally_text(summary['events'])}")
    return lines
