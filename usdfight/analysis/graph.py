"""The action-level motion graph: boundary poses clustered into nodes, actions as edges.

Start and end poses of actions (joint positions in the body frame of that frame, metres)
are clustered with scipy's hierarchical clustering (complete linkage on the RMS joint
distance). A cluster whose members are not all within :data:`NODE_RMS_M` of its centre is
re-clustered with a tighter cut until they are, so every node is a pose one can blend to
invisibly. Each action is an edge from its start node to its end node.

Connectivity: the largest strongly connected component (LSCC) holds the actions that can
be both reached and left forever. Its share of the actions is reported **before** repair.
Repair: an edge outside the LSCC whose start or end node lies within :data:`REPAIR_RMS_M` of
an LSCC node is re-attached to that node (a near miss: playback blends the pose gap over
:data:`BLEND_SECONDS`); what still cannot be reached and left is trimmed. Both lists are
reported. Ingest then adds blended transitions where the repair leaves actions out
(:mod:`usdfight.analysis.transitions`) and trims only what those cannot join.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

NODE_RMS_M = 0.05
"""Largest RMS joint distance of a member pose from its node's centre, metres."""
REPAIR_RMS_M = 0.15
"""Largest RMS pose gap bridged by re-attaching an edge to another node, metres."""
BLEND_SECONDS = 0.2
"""Blend time playback uses across a repaired pose gap, seconds."""


def rms_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """RMS joint distance between poses ``(..., J, 3)``, metres."""
    return np.sqrt(np.mean(np.sum((a - b) ** 2, axis=-1), axis=-1))


def cluster_poses(poses: np.ndarray, radius: float = NODE_RMS_M) -> np.ndarray:
    """``(N,)`` node index of each of ``(N, J, 3)`` poses; every member within ``radius`` RMS
    of its node's mean. Node indices are ordered by each node's first member."""
    count = poses.shape[0]
    if count == 0:
        return np.zeros(0, dtype=np.int64)
    flat = poses.reshape(count, -1) / np.sqrt(poses.shape[1])
    labels = np.zeros(count, dtype=np.int64)
    next_label = [0]

    def split(indices: np.ndarray, cut: float) -> None:
        if indices.size == 1:
            labels[indices] = next_label[0]
            next_label[0] += 1
            return
        groups = fcluster(linkage(flat[indices], "complete"), cut, "distance")
        for group in np.unique(groups):
            members = indices[groups == group]
            centre = poses[members].mean(axis=0)
            if rms_distance(poses[members], centre).max() <= radius or members.size == 1:
                labels[members] = next_label[0]
                next_label[0] += 1
            else:
                split(members, cut * 0.8)

    split(np.arange(count), 2.0 * radius)
    # Renumber by first appearance so the node order follows the takes.
    order: dict[int, int] = {}
    for label in labels:
        order.setdefault(int(label), len(order))
    return np.array([order[int(label)] for label in labels], dtype=np.int64)


def strongly_connected(node_count: int, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """``(E,)`` bool: edges ``starts[i] -> ends[i]`` inside the largest strongly connected
    component (largest by edges inside it)."""
    if len(starts) == 0:
        return np.zeros(0, dtype=bool)
    graph = coo_matrix((np.ones(len(starts)), (starts, ends)), shape=(node_count, node_count))
    _, component = connected_components(graph, directed=True, connection="strong")
    inside = component[starts] == component[ends]
    if not inside.any():
        return inside
    sizes = np.bincount(component[starts][inside])
    return inside & (component[starts] == int(np.argmax(sizes)))


@dataclass
class GraphRepair:
    """What :func:`repair_graph` changed."""

    lscc_share_before: float
    """Share of the actions in the LSCC before repair."""
    lscc_share_after: float
    """Share of the kept actions in the LSCC after repair (1 unless nothing was kept)."""
    reattached: list[tuple[int, str, int, int, float]] = field(default_factory=list)
    """``(action, 'start'|'end', old node, new node, pose gap m)`` per re-attachment."""
    trimmed: list[int] = field(default_factory=list)
    """Indices of actions dropped because they could not be reached and left."""


def repair_graph(centres: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                 radius: float = REPAIR_RMS_M) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                          GraphRepair]:
    """Make every kept edge part of one strongly connected graph.

    ``centres`` ``(N, J, 3)`` node poses; ``starts``/``ends`` ``(E,)`` node of each edge.
    Returns new starts, ends, a ``(E,)`` keep mask, and the :class:`GraphRepair` report.
    """
    starts = starts.copy()
    ends = ends.copy()
    edge_count = len(starts)
    inside = strongly_connected(len(centres), starts, ends)
    report = GraphRepair(float(inside.mean()) if edge_count else 1.0, 1.0)
    for _ in range(4):
        if inside.all():
            break
        core_nodes = np.unique(np.concatenate([starts[inside], ends[inside]]))
        if core_nodes.size == 0:
            break
        changed = False
        for edge in np.flatnonzero(~inside):
            for end_name, array in (("start", starts), ("end", ends)):
                node = int(array[edge])
                if node in core_nodes:
                    continue
                gaps = rms_distance(centres[core_nodes], centres[node])
                nearest = int(np.argmin(gaps))
                if gaps[nearest] <= radius:
                    array[edge] = int(core_nodes[nearest])
                    report.reattached.append((int(edge), end_name, node, int(core_nodes[nearest]),
                                              float(gaps[nearest])))
                    changed = True
        inside = strongly_connected(len(centres), starts, ends)
        if not changed:
            break
    keep = inside.copy() if edge_count else inside
    report.trimmed = [int(e) for e in np.flatnonzero(~keep)]
    report.lscc_share_after = float(keep.mean()) if edge_count else 1.0
    return starts, ends, keep, report
