"""Blended transitions where clips do not meet: which ones the action graph needs, and the
motion of each.

Short studio clips (a few punches, one run, one side step) seldom return to each other's
poses, so their actions fall into pose nodes that no action joins: the action graph is not
strongly connected and the solver could reach a run but never leave it. Following motion
graphs (Kovar, Gleicher and Pighin, "Motion Graphs", ACM SIGGRAPH 2002, sections 3 and 4),
ingest adds transitions made by blending two captured motions:

**Which transitions** (:func:`needed_transitions`). The graph's nodes are the pose nodes and
its edges the actions. A main strongly connected component is taken (the one holding most
actions). While some action cannot be left for the main component again (its end node cannot
reach it), the cheapest transition from such an end pose to a start pose that does reach it
is added; while some action cannot be reached from the main component, the cheapest
transition from a reachable end pose to its start pose is added. The cost is the RMS joint
distance between the two boundary poses in their body frames (the pose distance the nodes
are clustered by, Kovar et al.'s point-cloud distance at one frame with the root aligned).
Each added edge makes at least one more node both reachable and able to return, so the loop
ends, and it adds only transitions the graph needs, cheapest first.

**The motion** (:func:`blend`), from action A's end frame ``a`` to action B's start frame
``b`` over ``n`` frames (:func:`blend_frames`: :data:`MIN_BLEND_SECONDS` to
:data:`MAX_BLEND_SECONDS`, longer for larger pose gaps, as Kovar et al. suggest a window
that fits the difference):

1. *Root alignment*: B's capture is carried rigidly on the floor (a turn about the vertical
   and a floor translation, Kovar et al.'s 2-D alignment) so that its feet at ``b`` stand
   where A's feet are at ``a`` (least squares over the ankles and toes of the feet planted
   in both frames; with one common planted foot that foot and the heading; with none the
   hips and the heading).
2. *Blend*: frame ``i`` mixes A's frame ``a + i`` (its capture going on) with B's frame
   ``b - n + i`` (the capture leading into B), with B's weight ``3s^2 - 2s^3``,
   ``s = i / n`` (Kovar et al.'s smooth weights, zero slope at both ends): local rotations
   slerped, translations interpolated. Frame 0 is exactly A's end pose, frame ``n`` exactly
   B's start pose (aligned), so nothing jumps at either end. Frames beyond a take's ends
   hold its first or last frame.
3. *Constraints* (Kovar et al. section 4.2): a foot is planted at frame ``i`` when it is in
   contact in the source holding most of the weight there. A planted stretch that
   touches the blend's start keeps the foot where A left it, one that touches the end where
   B needs it, one that spans the whole blend moves it from one to the other, any other one
   keeps it where it lands. Two-bone IK (hip, knee, ankle; the foot keeps its orientation)
   puts the ankle there; between planted stretches the correction eases linearly, so the
   foot never pops. No foot joint goes below the floor (the two takes' floors, blended):
   an ankle target that would put the ankle or toe lower is raised. IK turns joints only,
   so no bone changes length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components
from scipy.spatial.distance import cdist

from usdfight.analysis import bodyframe
from usdfight.motion.rotations import quat_apply, quat_from_yaw, quat_inv, quat_mul, quat_slerp
from usdfight.motion.skeleton import Clip, fk
from usdfight.records import JointMap

MIN_BLEND_SECONDS = 0.2
"""Shortest blend, seconds (for a pose gap near zero)."""
MAX_BLEND_SECONDS = 0.5
"""Longest blend, seconds (for gaps of :data:`FULL_GAP_RMS_M` and more)."""
FULL_GAP_RMS_M = 0.30
"""RMS pose gap (body frame, metres) that gets the longest blend; smaller gaps get a blend
length in proportion between the two limits."""


@dataclass(frozen=True)
class Source:
    """What the blend needs of one take: its clip and per-frame measurements."""

    clip: Clip
    """The take, library frame rate."""
    gpos: np.ndarray
    """``(F, J, 3)`` world joint positions, floor levelled (y = 0 at the floor), metres."""
    heading: np.ndarray
    """``(F,)`` smoothed heading, radians."""
    contacts: np.ndarray
    """``(F, 2)`` bool foot contacts [left, right]."""
    floor: float
    """Height of the floor in the take's own coordinates, metres."""


@dataclass(frozen=True)
class Transition:
    """One transition the graph needs: from action ``source``'s end to ``target``'s start."""

    source: int
    """Index of the action whose end pose the blend leaves."""
    target: int
    """Index of the action whose start pose the blend enters."""
    cost: float
    """RMS pose distance between the two boundary poses, metres."""


def blend_frames(gap_m: float, fps: float) -> int:
    """Blend length in frames for an RMS pose gap of ``gap_m`` metres at ``fps``."""
    share = min(max(gap_m / FULL_GAP_RMS_M, 0.0), 1.0)
    seconds = MIN_BLEND_SECONDS + share * (MAX_BLEND_SECONDS - MIN_BLEND_SECONDS)
    return max(2, round(seconds * fps))


def _reach(node_count: int, starts: np.ndarray, ends: np.ndarray, seeds: np.ndarray,
           backward: bool) -> np.ndarray:
    """``(N,)`` bool: nodes reachable from (or, ``backward``, reaching) any of ``seeds``."""
    rows, cols = (ends, starts) if backward else (starts, ends)
    # One extra node joined to every seed makes a multi-source search.
    hub = node_count
    rows = np.concatenate([rows, np.full(len(seeds), hub)])
    cols = np.concatenate([cols, seeds])
    matrix = coo_matrix((np.ones(len(rows)), (rows, cols)),
                        shape=(node_count + 1, node_count + 1)).tocsr()
    order = breadth_first_order(matrix, hub, directed=True, return_predecessors=False)
    found = np.zeros(node_count + 1, dtype=bool)
    found[order] = True
    return found[:node_count]


def needed_transitions(node_count: int, starts: np.ndarray, ends: np.ndarray,
                       start_poses: np.ndarray, end_poses: np.ndarray,
                       usable: np.ndarray | None = None) -> list[Transition]:
    """The transitions that make every action part of one strongly connected graph.

    ``starts``/``ends`` ``(E,)`` node of each action; ``start_poses``/``end_poses``
    ``(E, J, 3)`` its boundary poses (body frame, metres). ``usable`` ``(E,)`` marks the
    actions a transition may leave from or enter (all by default). Returns the transitions
    in the order they were added (cheapest of each round first).
    """
    starts = np.asarray(starts, dtype=np.int64)
    ends = np.asarray(ends, dtype=np.int64)
    edge_count = len(starts)
    usable = np.ones(edge_count, dtype=bool) if usable is None else np.asarray(usable, bool)
    added: list[Transition] = []
    if edge_count == 0:
        return added
    all_starts, all_ends = starts.copy(), ends.copy()
    for _ in range(4 * node_count + 4):
        matrix = coo_matrix((np.ones(len(all_starts)), (all_starts, all_ends)),
                            shape=(node_count, node_count))
        _, component = connected_components(matrix, directed=True, connection="strong")
        inside = component[starts] == component[ends]
        if inside.any():
            main = int(np.argmax(np.bincount(component[starts][inside])))
        else:
            main = int(component[starts[0]])
        seeds = np.flatnonzero(component == main)
        reached = _reach(node_count, all_starts, all_ends, seeds, backward=False)
        returns = _reach(node_count, all_starts, all_ends, seeds, backward=True)
        stuck = usable & ~returns[ends]
        unreached = usable & ~reached[starts]
        if stuck.any():
            leave, enter = stuck, usable & returns[starts]
        elif unreached.any():
            leave, enter = usable & reached[ends], unreached
        else:
            break
        if not enter.any() or not leave.any():
            break
        from_edges, to_edges = np.flatnonzero(leave), np.flatnonzero(enter)
        costs = _pose_costs(end_poses[from_edges], start_poses[to_edges])
        # The same node pair must not be joined again (it would change nothing).
        costs[ends[from_edges][:, None] == starts[to_edges][None, :]] = np.inf
        best = int(np.argmin(costs))
        if not np.isfinite(costs.flat[best]):
            break
        i, j = np.unravel_index(best, costs.shape)
        source, target = int(from_edges[i]), int(to_edges[j])
        added.append(Transition(source, target, float(costs[i, j])))
        all_starts = np.append(all_starts, ends[source])
        all_ends = np.append(all_ends, starts[target])
    return added


def _pose_costs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(A, B)`` RMS joint distances between poses ``a`` ``(A, J, 3)`` and ``b`` ``(B, J, 3)``
    (:func:`usdfight.analysis.graph.rms_distance`, as a Euclidean distance of flat poses)."""
    joints = a.shape[1]
    return cdist(a.reshape(a.shape[0], -1), b.reshape(b.shape[0], -1)) / np.sqrt(joints)


def _floor_alignment(a: Source, frame_a: int, b: Source, frame_b: int, joints: JointMap,
                     held: np.ndarray) -> tuple[float, np.ndarray]:
    """Yaw (radians) and floor translation ``(3,)`` carrying take ``b`` so that its feet at
    ``frame_b`` stand on A's at ``frame_a`` (module docstring, step 1). ``held`` ``(2,)``
    marks the feet planted through the whole blend: when there are any, only they are
    matched (a foot planted throughout cannot move)."""
    feet = ((joints.left_foot, joints.left_toe), (joints.right_foot, joints.right_toe))
    common = [side for side in (0, 1)
              if a.contacts[frame_a, side] and b.contacts[frame_b, side]]
    if held.any():
        common = [side for side in (0, 1) if held[side]]
    yaw = float(a.heading[frame_a] - b.heading[frame_b])
    if len(common) == 2 or (len(common) == 1 and held.any()):
        points = sorted({j for side in common for j in feet[side]})
        pa = a.gpos[frame_a, points][:, [0, 2]]
        pb = b.gpos[frame_b, points][:, [0, 2]]
        ca, cb = pa - pa.mean(axis=0), pb - pb.mean(axis=0)
        # Rotation about +Y: x' = x cos + z sin, z' = -x sin + z cos (quat_from_yaw).
        yaw = float(np.arctan2(np.sum(ca[:, 0] * cb[:, 1] - ca[:, 1] * cb[:, 0]),
                               np.sum(ca[:, 0] * cb[:, 0] + ca[:, 1] * cb[:, 1])))
    if common:
        points = sorted({j for side in common for j in feet[side]})
    else:
        points = [joints.hips]
    turn = quat_from_yaw(yaw)
    moved = quat_apply(turn, b.gpos[frame_b, points] * np.array([1.0, 0.0, 1.0]))
    shift = np.mean(a.gpos[frame_a, points] * np.array([1.0, 0.0, 1.0]) - moved, axis=0)
    shift[1] = 0.0
    return yaw, shift


def blend(a: Source, frame_a: int, b: Source, frame_b: int, frames: int,
          joints: JointMap, name: str = "") -> tuple[Clip, np.ndarray]:
    """The blended transition from ``a`` at ``frame_a`` to ``b`` at ``frame_b`` over
    ``frames`` frames (``frames + 1`` poses), and ``(frames + 1, 2)`` planted feet.

    The clip is in A's world coordinates (its first frame is A's frame ``frame_a`` exactly).
    """
    skeleton = a.clip.skeleton
    parents = skeleton.parents
    root = int(np.flatnonzero(parents < 0)[0])
    steps = np.arange(frames + 1)
    index_a = np.clip(frame_a + steps, 0, a.clip.frame_count - 1)
    index_b = np.clip(frame_b - frames + steps, 0, b.clip.frame_count - 1)
    s = steps / frames
    weight = s * s * (3.0 - 2.0 * s)

    planted = np.where((weight < 0.5)[:, None], a.contacts[index_a], b.contacts[index_b])
    yaw, shift = _floor_alignment(a, frame_a, b, frame_b, joints, planted.all(axis=0))
    turn = quat_from_yaw(yaw)
    rot_b = b.clip.lrot[index_b].copy()
    pos_b = b.clip.lpos[index_b].copy()
    rot_b[:, root] = quat_mul(turn, rot_b[:, root])
    pos_b[:, root] = quat_apply(turn, pos_b[:, root] * np.array([1.0, 0.0, 1.0])) + shift \
        + pos_b[:, root] * np.array([0.0, 1.0, 0.0])
    joint_count = skeleton.joint_count
    lrot = quat_slerp(a.clip.lrot[index_a], rot_b,
                      np.broadcast_to(weight[:, None], (frames + 1, joint_count)))
    lpos = (a.clip.lpos[index_a] * (1.0 - weight)[:, None, None]
            + pos_b * weight[:, None, None])
    lrot[0], lpos[0] = a.clip.lrot[frame_a], a.clip.lpos[frame_a]
    lrot[-1], lpos[-1] = rot_b[-1], pos_b[-1]

    floor = a.floor * (1.0 - weight) + b.floor * weight
    foot_joints = list(joints.feet())
    lowest = min(0.0, float(a.gpos[index_a][:, foot_joints, 1].min()),
                 float(b.gpos[index_b][:, foot_joints, 1].min()))
    _plant_feet(lrot, lpos, parents, joints, planted, floor + lowest)
    clip = Clip(skeleton, lrot, lpos, a.clip.fps, name,
                {"blend": (a.clip.name, int(frame_a), b.clip.name, int(frame_b)),
                 "planted": planted})
    return clip, planted


def _plant_feet(lrot: np.ndarray, lpos: np.ndarray, parents: np.ndarray, joints: JointMap,
                planted: np.ndarray, floor: np.ndarray) -> None:
    """Keep planted feet still and every foot above ``floor`` ``(F,)`` by two-bone IK, in place
    (module docstring, step 3)."""
    grot, gpos = fk(lrot, lpos, parents)
    count = lrot.shape[0]
    last = count - 1
    legs = []
    for side, (ankle, toe) in enumerate(((joints.left_foot, joints.left_toe),
                                         (joints.right_foot, joints.right_toe))):
        knee = int(parents[ankle])
        hip = int(parents[knee]) if knee >= 0 else -1
        if knee < 0 or hip < 0:
            continue
        position = gpos[:, ankle].copy()
        orientation = grot[:, ankle].copy()
        target_pos = position.copy()
        target_rot = orientation.copy()
        known = np.zeros(count, dtype=bool)
        known[[0, last]] = True  # the two ends are the source poses exactly
        for first, stop in _runs(planted[:, side]):
            end = stop - 1
            stretch = slice(first, stop)
            if first == 0 and end == last:
                share = np.linspace(0.0, 1.0, stop - first)
                target_pos[stretch] = position[0] + share[:, None] * (position[last] - position[0])
                target_rot[stretch] = quat_slerp(orientation[0], orientation[last], share)
            else:
                anchor = 0 if first == 0 else (last if end == last else first)
                target_pos[stretch] = position[anchor]
                target_rot[stretch] = orientation[anchor]
            known[stretch] = True
        offset = target_pos - position
        frames = np.arange(count)
        for axis in range(3):
            offset[~known, axis] = np.interp(frames[~known], frames[known], offset[known, axis])
        turn = quat_mul(target_rot, quat_inv(orientation))
        turn[turn[:, 3] < 0] *= -1.0
        identity = np.array([0.0, 0.0, 0.0, 1.0])
        for frame in np.flatnonzero(~known):
            before = frames[known][frames[known] < frame].max()
            after = frames[known][frames[known] > frame].min()
            share = (frame - before) / (after - before)
            q_before = turn[before] if planted[before, side] else identity
            q_after = turn[after] if planted[after, side] else identity
            turn[frame] = quat_slerp(q_before, q_after, share)
        goal = position + offset
        goal_rot = quat_mul(turn, orientation)
        # No foot joint below the floor: the toe moves rigidly with the ankle.
        low = goal[:, 1]
        if toe != ankle:
            toe_at = goal + quat_apply(goal_rot, lpos[:, toe])
            low = np.minimum(low, toe_at[:, 1])
        goal[:, 1] += np.maximum(floor - low, 0.0)
        legs.append((hip, knee, ankle, goal, goal_rot))
    _bring_root_within_reach(lrot, lpos, parents, legs)
    grot, gpos = fk(lrot, lpos, parents)
    for hip, knee, ankle, goal, goal_rot in legs:
        _two_bone_ik(lrot, grot, gpos, lpos, parents, hip, knee, ankle, goal, goal_rot)


REACH_SHARE = 0.995
"""Share of a leg's length (hip to ankle, straight) an IK target may be from the hip."""


def _bring_root_within_reach(lrot: np.ndarray, lpos: np.ndarray, parents: np.ndarray,
                             legs: list) -> None:
    """Move the root (in place) toward ankle targets a leg cannot reach from where the blend
    put the hips, so IK plants the foot instead of letting it slide."""
    root = int(np.flatnonzero(parents < 0)[0])
    _, gpos = fk(lrot, lpos, parents)
    # A leg as straight in the blend as in its source (the blend's two ends) is left alone.
    own = [np.linalg.norm(gpos[:, ankle] - gpos[:, hip], axis=-1) for hip, _, ankle, _, _ in legs]
    for _ in range(3):
        _, gpos = fk(lrot, lpos, parents)
        shift = np.zeros((lrot.shape[0], 3))
        for (hip, knee, ankle, goal, _), stretch in zip(legs, own):
            length = (np.linalg.norm(gpos[0, knee] - gpos[0, hip])
                      + np.linalg.norm(gpos[0, ankle] - gpos[0, knee]))
            gap = goal - gpos[:, hip]
            distance = np.linalg.norm(gap, axis=-1)
            excess = np.maximum(distance - np.maximum(REACH_SHARE * length, stretch), 0.0)
            shift += gap / np.maximum(distance, 1e-9)[:, None] * excess[:, None]
        if not np.any(shift):
            return
        lpos[:, root] += shift


def _two_bone_ik(lrot: np.ndarray, grot: np.ndarray, gpos: np.ndarray, lpos: np.ndarray,
                 parents: np.ndarray, hip: int, knee: int, ankle: int, goal: np.ndarray,
                 goal_rot: np.ndarray) -> None:
    """Turn ``hip`` and ``knee`` so the ``ankle`` reaches ``goal`` ``(F, 3)``, then give the
    ankle the world orientation ``goal_rot`` ``(F, 4)``; updates ``lrot`` in place."""
    a, b, c = gpos[:, hip], gpos[:, knee], gpos[:, ankle]
    upper = np.linalg.norm(b - a, axis=-1)
    lower = np.linalg.norm(c - b, axis=-1)
    reach = np.clip(np.linalg.norm(goal - a, axis=-1), np.abs(upper - lower) + 1e-4,
                    upper + lower - 1e-4)

    def unit(v: np.ndarray) -> np.ndarray:
        return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)

    def angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.arccos(np.clip(np.sum(unit(u) * unit(v), axis=-1), -1.0, 1.0))

    def about(axis: np.ndarray, radians: np.ndarray) -> np.ndarray:
        half = 0.5 * radians[:, None]
        return np.concatenate([unit(axis) * np.sin(half), np.cos(half)], axis=-1)

    hip_now = angle(c - a, b - a)
    knee_now = angle(a - b, c - b)
    aim_now = angle(c - a, goal - a)
    hip_want = np.arccos(np.clip((lower ** 2 - upper ** 2 - reach ** 2)
                                 / (-2.0 * upper * reach), -1.0, 1.0))
    knee_want = np.arccos(np.clip((reach ** 2 - upper ** 2 - lower ** 2)
                                  / (-2.0 * upper * lower), -1.0, 1.0))
    bend = np.cross(c - a, b - a)
    # A straight leg has no bending plane: bend about the hips' sideways axis.
    sideways = quat_apply(grot[:, hip], np.array([1.0, 0.0, 0.0]))
    weak = np.linalg.norm(bend, axis=-1) < 1e-6
    bend[weak] = sideways[weak]
    aim_axis = np.cross(c - a, goal - a)
    still = np.linalg.norm(aim_axis, axis=-1) < 1e-9
    aim_axis[still] = bend[still]
    aim_now = np.where(still, 0.0, aim_now)
    r_hip = about(bend, hip_want - hip_now)
    r_knee = about(bend, knee_want - knee_now)
    r_aim = about(aim_axis, aim_now)
    hip_rot = quat_mul(r_aim, quat_mul(r_hip, grot[:, hip]))
    knee_rot = quat_mul(r_aim, quat_mul(r_hip, quat_mul(r_knee, grot[:, knee])))
    parent = int(parents[hip])
    parent_rot = grot[:, parent] if parent >= 0 else np.tile([0.0, 0.0, 0.0, 1.0], (len(a), 1))
    lrot[:, hip] = quat_mul(quat_inv(parent_rot), hip_rot)
    lrot[:, knee] = quat_mul(quat_inv(hip_rot), knee_rot)
    lrot[:, ankle] = quat_mul(quat_inv(knee_rot), goal_rot)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` ranges (stop exclusive) where ``mask`` ``(F,)`` is true."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def blend_motion_figures(clip: Clip, joints: JointMap) -> tuple[tuple[float, float, float], float]:
    """Root displacement (start body frame, metres) and turn (radians) of a blended clip."""
    _, gpos = clip.global_transforms()
    heading = bodyframe.smooth_headings(bodyframe.headings(gpos, joints), clip.fps)
    hips = gpos[:, joints.hips]
    delta = bodyframe.to_body_frame(hips[-1], hips[0], float(heading[0]))
    return ((float(delta[0]), 0.0, float(delta[2])),
            bodyframe.turn_between(float(heading[0]), float(heading[-1])))
