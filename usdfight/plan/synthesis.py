"""Motion synthesis: the chosen actions played from the library clips as one continuous motion.

Each launched action is played from its take, its root carried rigidly (turned and moved on
the floor) so that the action starts where and facing where the previous one left the
avatar. Across every boundary the outgoing clip keeps playing for :data:`BLEND_SECONDS` and
is cross-faded into the incoming one (smoothstep weights, quaternion nlerp). Finally the
support feet are kept planted: while a foot is in contact (:func:`usdfight.analysis.contacts.
foot_contacts`), the root is shifted on the floor by the opposite of the foot's drift since the
contact began; between contacts that shift eases back linearly, so nothing pops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfight.analysis.bodyframe import headings
from usdfight.analysis.contacts import foot_contacts
from usdfight.motion.rotations import quat_from_yaw, quat_mul, quat_normalize
from usdfight.motion.skeleton import Skeleton, fk, rest_positions
from usdfight.plan.cache import PlannerCache
from usdfight.records import MotionLibrary

BLEND_SECONDS = 0.15
"""Cross-fade length at each action boundary, seconds."""


@dataclass(frozen=True)
class Segment:
    """One launched action in a fighter's timeline."""

    start: float
    """Launch time, seconds from the shot start."""
    library: str
    action: int
    """Library key and action index in that library."""
    x: float
    z: float
    heading: float
    """Floor position (metres) and heading (radians) of the body frame at launch."""
    end: float = float("inf")
    """When the action ends (or was cut), seconds; the last segment holds its pose after
    it (a caught runaway and its chaser stop where the catch left them)."""


def _measured_take(library: MotionLibrary, take_index: int,
                   cache: PlannerCache) -> tuple[np.ndarray, np.ndarray]:
    """(world joint positions (F, J, 3), headings (F,)) of a take, measured once per cache."""
    take = library.takes[take_index]

    def measure() -> tuple[np.ndarray, np.ndarray]:
        _, gpos = fk(take.lrot, take.lpos, take.skeleton.parents)
        return gpos, headings(gpos, library.joints)

    return cache.measured_take(take, library.joints, measure)


def _joint_mapping(target: Skeleton, source: Skeleton) -> np.ndarray:
    """``(J_target,)`` source joint index for each target joint, ``-1`` when absent."""
    names = {name: i for i, name in enumerate(source.names)}
    return np.array([names.get(name, -1) for name in target.names], dtype=int)


def _retarget(target: Skeleton, source: Skeleton, cache: PlannerCache) -> tuple[np.ndarray, float]:
    """(joint mapping (J_target,), height ratio) from ``source`` to ``target``, cached."""
    return cache.retarget(target, source, lambda: (
        _joint_mapping(target, source), _height(target) / max(_height(source), 1e-6)))


def _pose(library: MotionLibrary, action_index: int, local_time: float, segment: Segment,
          skeleton: Skeleton, cache: PlannerCache) -> tuple[np.ndarray, np.ndarray]:
    """Placed pose ``(J, 4)``, ``(J, 3)`` of an action at ``local_time`` s after its launch."""
    action = library.actions[action_index]
    take = library.takes[action.take]
    gpos, heading = _measured_take(library, action.take, cache)
    position = action.start + local_time * take.fps
    position = float(np.clip(position, 0, take.frame_count - 1))
    lo = int(np.floor(position))
    hi = min(lo + 1, take.frame_count - 1)
    w = position - lo
    q0, q1 = take.lrot[lo], take.lrot[hi]
    q1 = np.where(np.sum(q0 * q1, axis=-1, keepdims=True) < 0, -q1, q1)
    lrot = quat_normalize((1 - w) * q0 + w * q1)
    lpos = (1 - w) * take.lpos[lo] + w * take.lpos[hi]
    root = int(np.flatnonzero(take.skeleton.parents < 0)[0])
    origin = gpos[action.start, library.joints.hips]
    turn = segment.heading - float(heading[action.start])
    cos, sin = np.cos(turn), np.sin(turn)
    rel = lpos[root] - np.array([origin[0], 0.0, origin[2]])
    placed = np.array([segment.x + rel[0] * cos + rel[2] * sin, rel[1],
                       segment.z - rel[0] * sin + rel[2] * cos])
    lrot = lrot.copy()
    lpos = lpos.copy()
    lrot[root] = quat_mul(quat_from_yaw(turn), lrot[root])
    lpos[root] = placed
    if take.skeleton is skeleton or take.skeleton.names == skeleton.names:
        return lrot, lpos
    mapping, scale = _retarget(skeleton, take.skeleton, cache)
    out_rot = np.tile([0.0, 0.0, 0.0, 1.0], (skeleton.joint_count, 1))
    out_pos = skeleton.offsets.copy()
    present = mapping >= 0
    out_rot[present] = lrot[mapping[present]]
    target_root = int(np.flatnonzero(skeleton.parents < 0)[0])
    out_pos[target_root] = placed * np.array([1.0, scale, 1.0])
    if mapping[target_root] < 0:
        out_rot[target_root] = lrot[root]
    return out_rot, out_pos


def _height(skeleton: Skeleton) -> float:
    """Rest height of the root above the lowest joint, metres."""
    rest = rest_positions(skeleton)
    root = int(np.flatnonzero(skeleton.parents < 0)[0])
    return float(rest[root, 1] - rest[:, 1].min())


def synthesize(segments: list[Segment], libraries: dict[str, MotionLibrary], home: str,
               frame_count: int, fps: float, plant_feet: bool = True,
               cache: PlannerCache | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations ``(F, J, 4)`` and translations ``(F, J, 3)`` (metres) of a timeline.

    ``home`` is the key of the fighter's own library, whose skeleton the arrays index.
    ``cache`` keeps the measured takes for later calls (default: this call only).
    """
    if cache is None:
        cache = PlannerCache()
    library = libraries[home]
    skeleton = library.takes[0].skeleton
    joint_count = skeleton.joint_count
    lrot = np.zeros((frame_count, joint_count, 4))
    lpos = np.zeros((frame_count, joint_count, 3))
    starts = np.array([s.start for s in segments])
    for f in range(frame_count):
        time = f / fps
        i = max(int(np.searchsorted(starts, time + 1e-9, side="right")) - 1, 0)
        seg = segments[i]
        since = time - seg.start
        played = min(since, seg.end - seg.start) if i == len(segments) - 1 else since
        rot, pos = _pose(libraries[seg.library], seg.action, played, seg, skeleton, cache)
        if i > 0 and since < BLEND_SECONDS:
            prev = segments[i - 1]
            rot0, pos0 = _pose(libraries[prev.library], prev.action, time - prev.start, prev,
                               skeleton, cache)
            u = since / BLEND_SECONDS
            weight = u * u * (3.0 - 2.0 * u)
            rot0 = np.where(np.sum(rot0 * rot, axis=-1, keepdims=True) < 0, -rot0, rot0)
            rot = quat_normalize((1 - weight) * rot0 + weight * rot)
            pos = (1 - weight) * pos0 + weight * pos
        lrot[f], lpos[f] = rot, pos
    if plant_feet and frame_count > 3:
        lpos = plant_support_feet(lrot, lpos, skeleton, library, fps)
    return lrot, lpos


def plant_support_feet(lrot: np.ndarray, lpos: np.ndarray, skeleton: Skeleton,
                       library: MotionLibrary, fps: float) -> np.ndarray:
    """``lpos`` with the root shifted on the floor so feet in contact do not slide (metres)."""
    _, gpos = fk(lrot, lpos, skeleton.parents)
    contacts = foot_contacts(gpos, fps, library.joints)
    feet = (library.joints.left_foot, library.joints.right_foot)
    frame_count = gpos.shape[0]
    correction = np.full((frame_count, 2), np.nan)
    anchors: list = [None, None]
    for f in range(frame_count):
        drifts = []
        for side in (0, 1):
            if contacts[f, side]:
                if anchors[side] is None:
                    anchors[side] = gpos[f, feet[side], [0, 2]]
                drifts.append(gpos[f, feet[side], [0, 2]] - anchors[side])
            else:
                anchors[side] = None
        if drifts:
            correction[f] = -np.mean(drifts, axis=0)
    known = np.flatnonzero(~np.isnan(correction[:, 0]))
    if len(known) == 0:
        return lpos
    frames = np.arange(frame_count)
    out = lpos.copy()
    root = int(np.flatnonzero(skeleton.parents < 0)[0])
    # Between contacts the shift eases to the next contact's start (zero drift there).
    for axis, column in ((0, 0), (1, 2)):
        values = np.interp(frames, known, correction[known, axis], left=0.0, right=0.0)
        out[:, root, column] += values
    return out
