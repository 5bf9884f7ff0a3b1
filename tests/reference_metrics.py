"""Fixed, package-independent figures of a boxing take: strikes, foot contacts, double support.

This module is the yardstick the sample performers (``usdfight.synth``) are measured with
against real capture (CMU subject 14). It deliberately imports nothing from ``usdfight``:
it has its own small BVH reader and forward kinematics (numpy and scipy only), so a bug in
the package cannot make both sides of a comparison wrong in the same way.

One fixed definition of each figure:

- **Hand speed** is the speed of each hand joint (``LeftHand``, ``RightHand``) relative to the
  hips joint, by central differences of world positions, metres per second, unsmoothed.
- **Strike**: a peak of one hand's speed of at least :data:`STRIKE_MIN_SPEED` (3.5 m/s),
  peaks of that hand at least :data:`STRIKE_MIN_SEPARATION` (0.25 s) apart
  (``scipy.signal.find_peaks`` with ``height`` and ``distance``). Strikes of both hands are
  counted; the strike rate is strikes per minute of take, the median strike peak speed the
  median of all peak heights.
- **Foot planted**: a foot is ankle plus toe joint (``LeftFoot``/``LeftToeBase``). Each of
  those joints' height is measured above that joint's own :data:`FLOOR_PERCENTILE` (2nd)
  percentile height over the whole take (robust to a floor offset and to the ankle sitting
  higher than the toe). A joint touches when it is within :data:`CONTACT_HEIGHT` (5 cm) of
  its floor and moves slower than :data:`CONTACT_SPEED` (0.5 m/s, 3-D speed); the foot is
  planted when its ankle or its toe touches.
- **Double support**: both feet planted in the same frame; the double-support fraction is
  the share of frames in double support, and :func:`in_double_support` says whether one
  frame lies inside such a phase.
- **Guard height**: the median height of the two hands (their mean) above the floor, the
  2nd percentile of the lower toe joint's height, over the frames where both feet are
  planted and both hands are slower than :data:`GUARD_STILL_SPEED` (0.5 m/s) relative to
  the hips: the guard a boxer holds between actions.
- **Strike recovery**: for each strike, the time from the hand's farthest reach to its return
  within :data:`RECOVERY_RADIUS` (5 cm) of where the strike set off, positions relative to
  the hips. The strike sets off at the last frame before its peak where the hand was slower
  than :data:`GUARD_STILL_SPEED` (at most :data:`RECOVERY_WINDOW` before it); the farthest
  reach is sought within that window after the peak and the return within it after the
  reach; a strike whose hand does not come back in time (the next punch of a combination
  launched from out there) has no recovery. Made to compare the sample performers: real
  hands seldom come back that close (9 of the 44 strikes of CMU 14_01 do).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import find_peaks
from scipy.spatial.transform import Rotation

STRIKE_MIN_SPEED = 3.5
"""Smallest hand-speed peak (relative to the hips) counted as a strike, m/s."""
STRIKE_MIN_SEPARATION = 0.25
"""Smallest time between two strikes of the same hand, seconds."""
FLOOR_PERCENTILE = 2.0
"""Percentile of a foot joint's height over the take taken as its floor level."""
CONTACT_HEIGHT = 0.05
"""Largest height above its floor level at which a foot joint can touch, metres."""
CONTACT_SPEED = 0.5
"""Largest speed at which a foot joint can touch, m/s."""
GUARD_STILL_SPEED = 0.5
"""Largest hand speed (relative to the hips) of a hand held in guard, m/s."""
RECOVERY_RADIUS = 0.05
"""Distance from its starting point within which a striking hand has recovered, metres."""
RECOVERY_WINDOW = 0.6
"""Longest time searched for a strike's start, its farthest reach and its return, seconds."""

_CHANNEL_AXES = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POSITION_AXES = {"Xposition": 0, "Yposition": 1, "Zposition": 2}


@dataclass(frozen=True)
class Take:
    """World joint positions of one take."""

    names: tuple[str, ...]
    """Joint names."""
    positions: np.ndarray
    """``(F, J, 3)`` world joint positions, metres, Y up."""
    fps: float
    """Frames per second."""

    def joint(self, name: str) -> np.ndarray:
        """``(F, 3)`` world positions of the joint called ``name``."""
        return self.positions[:, self.names.index(name)]

    @property
    def minutes(self) -> float:
        """Length of the take in minutes."""
        return self.positions.shape[0] / self.fps / 60.0


def load_bvh(path: str | Path) -> Take:
    """Read a BVH file into world joint positions in metres (units guessed from its height)."""
    tokens = Path(path).read_text().split()
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    stack: list[int] = []
    i = 0
    while tokens[i] != "MOTION":
        word = tokens[i]
        if word in ("ROOT", "JOINT"):
            names.append(tokens[i + 1])
            parents.append(stack[-1] if stack else -1)
            i += 2
        elif word == "End":
            depth = 0
            i += 2
            while True:  # skip the End Site block
                if tokens[i] == "{":
                    depth += 1
                elif tokens[i] == "}":
                    depth -= 1
                    if depth == 0:
                        break
                i += 1
            i += 1
        elif word == "{":
            stack.append(len(names) - 1)
            i += 1
        elif word == "}":
            stack.pop()
            i += 1
        elif word == "OFFSET":
            offsets.append([float(v) for v in tokens[i + 1:i + 4]])
            i += 4
        elif word == "CHANNELS":
            count = int(tokens[i + 1])
            channels.append(tokens[i + 2:i + 2 + count])
            i += 2 + count
        else:
            i += 1
    frames = int(tokens[i + 2])
    frame_time = float(tokens[i + 5])
    values = np.asarray(tokens[i + 6:], dtype=float).reshape(frames, -1)
    offsets_arr = np.asarray(offsets)
    parents_arr = np.asarray(parents)

    joint_count = len(names)
    lpos = np.broadcast_to(offsets_arr, (frames, joint_count, 3)).copy()
    lmat = np.empty((frames, joint_count, 3, 3))
    column = 0
    for j, joint_channels in enumerate(channels):
        block = values[:, column:column + len(joint_channels)]
        column += len(joint_channels)
        rot_cols = [k for k, c in enumerate(joint_channels) if c in _CHANNEL_AXES]
        order = "".join(_CHANNEL_AXES[joint_channels[k]] for k in rot_cols)
        lmat[:, j] = Rotation.from_euler(order, block[:, rot_cols], degrees=True).as_matrix()
        for k, c in enumerate(joint_channels):
            if c in _POSITION_AXES:
                lpos[:, j, _POSITION_AXES[c]] = block[:, k]

    gpos = _forward_kinematics(lmat, lpos, parents_arr)
    rest = _forward_kinematics(np.broadcast_to(np.eye(3), (1, joint_count, 3, 3)),
                               offsets_arr[None], parents_arr)[0]
    height = float(np.ptp(rest[:, 1]))
    scale = 0.01 if height > 100.0 else 0.0254 if height > 30.0 else 0.1 if height > 3.0 else 1.0
    fps = 1.0 / frame_time
    if abs(fps - round(fps)) < 0.01:
        fps = float(round(fps))
    return Take(tuple(names), gpos * scale, fps)


def _forward_kinematics(lmat: np.ndarray, lpos: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """World positions ``(F, J, 3)`` from local rotation matrices and translations."""
    gmat = np.empty_like(lmat)
    gpos = np.empty(lpos.shape)
    for j, parent in enumerate(parents):
        if parent < 0:
            gmat[:, j] = lmat[:, j]
            gpos[:, j] = lpos[:, j]
        else:
            gmat[:, j] = gmat[:, parent] @ lmat[:, j]
            gpos[:, j] = np.einsum("fij,fj->fi", gmat[:, parent], lpos[:, j]) + gpos[:, parent]
    return gpos


def hand_speeds(take: Take) -> np.ndarray:
    """``(F, 2)`` speed of the left and right hand relative to the hips, m/s."""
    hips = take.joint("Hips")
    speeds = []
    for name in ("LeftHand", "RightHand"):
        relative = take.joint(name) - hips
        speeds.append(np.linalg.norm(np.gradient(relative, axis=0), axis=-1) * take.fps)
    return np.stack(speeds, axis=1)


def strike_peaks(take: Take) -> list[tuple[int, int, float]]:
    """Every strike as ``(frame, hand index 0 left / 1 right, peak speed m/s)``, by frame."""
    speeds = hand_speeds(take)
    distance = max(1, math.ceil(STRIKE_MIN_SEPARATION * take.fps))
    peaks: list[tuple[int, int, float]] = []
    for hand in range(2):
        frames, _ = find_peaks(speeds[:, hand], height=STRIKE_MIN_SPEED, distance=distance)
        peaks.extend((int(f), hand, float(speeds[f, hand])) for f in frames)
    return sorted(peaks)


def strike_rate_per_minute(take: Take) -> float:
    """Strikes (both hands) per minute of take."""
    return len(strike_peaks(take)) / take.minutes


def median_strike_peak_speed(take: Take) -> float:
    """Median peak hand speed of the strikes, m/s (NaN when there is none)."""
    peaks = strike_peaks(take)
    return float(np.median([p[2] for p in peaks])) if peaks else float("nan")


def feet_planted(take: Take) -> np.ndarray:
    """``(F, 2)`` bool: left and right foot planted per frame (module docstring's test)."""
    out = []
    for side in ("Left", "Right"):
        touching = np.zeros(take.positions.shape[0], dtype=bool)
        for name in (f"{side}Foot", f"{side}ToeBase"):
            position = take.joint(name)
            height = position[:, 1] - np.percentile(position[:, 1], FLOOR_PERCENTILE)
            speed = np.linalg.norm(np.gradient(position, axis=0), axis=-1) * take.fps
            touching |= (height < CONTACT_HEIGHT) & (speed < CONTACT_SPEED)
        out.append(touching)
    return np.stack(out, axis=1)


def double_support_mask(take: Take) -> np.ndarray:
    """``(F,)`` bool: both feet planted."""
    return np.all(feet_planted(take), axis=1)


def double_support_fraction(take: Take) -> float:
    """Share of the take's frames in double support, in [0, 1]."""
    return float(np.mean(double_support_mask(take)))


def in_double_support(take: Take, frame: int) -> bool:
    """Whether ``frame`` lies inside a double-support phase (both feet planted there)."""
    return bool(double_support_mask(take)[frame])


def guard_height(take: Take) -> float:
    """Median height of the hands above the floor in the guard between actions, metres."""
    toes = np.minimum(take.joint("LeftToeBase")[:, 1], take.joint("RightToeBase")[:, 1])
    floor = np.percentile(toes, FLOOR_PERCENTILE)
    hands = 0.5 * (take.joint("LeftHand")[:, 1] + take.joint("RightHand")[:, 1])
    held = np.all(hand_speeds(take) < GUARD_STILL_SPEED, axis=1) & np.all(feet_planted(take),
                                                                          axis=1)
    return float(np.median(hands[held] - floor)) if held.any() else float("nan")


def strike_recovery_times(take: Take) -> list[float]:
    """Per strike that recovers, seconds from the hand's farthest reach back to its start."""
    hips = take.joint("Hips")
    relative = np.stack([take.joint(name) - hips for name in ("LeftHand", "RightHand")], axis=1)
    speeds = hand_speeds(take)
    window = max(1, round(RECOVERY_WINDOW * take.fps))
    times = []
    for frame, hand, _ in strike_peaks(take):
        start = frame
        while start > max(frame - window, 0) and speeds[start, hand] >= GUARD_STILL_SPEED:
            start -= 1
        path = relative[frame:frame + 2 * window, hand]
        distance = np.linalg.norm(path - relative[start, hand], axis=-1)
        reach = int(np.argmax(distance[:window]))
        back = np.flatnonzero(distance[reach:reach + window] < RECOVERY_RADIUS)
        if back.size:
            times.append(float(back[0]) / take.fps)
    return times


def median_strike_recovery(take: Take) -> float:
    """Median strike recovery time, seconds (NaN when no strike recovers)."""
    times = strike_recovery_times(take)
    return float(np.median(times)) if times else float("nan")


def summary(take: Take) -> dict[str, float]:
    """The figures at once: strike rate per minute, median strike peak speed, double support."""
    return {
        "strike_rate_per_minute": strike_rate_per_minute(take),
        "median_strike_peak_speed": median_strike_peak_speed(take),
        "double_support_fraction": double_support_fraction(take),
    }
