"""The performer's body frame: heading from the hips and shoulders, and poses expressed in it.

Body frame (records.py): origin on the floor under the hips, x to the performer's left, y up,
z forward (the facing direction, horizontal). The facing is the horizontal normal of the
mean of the hip line and the shoulder line, so a bladed boxing stance faces between its
hips and its shoulders, as a viewer would judge it.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from usdfight.motion.rotations import wrap_angle, yaw_of
from usdfight.records import JointMap

_FLOOR = np.array([1.0, 0.0, 1.0])
"""Keeps a point's x and z: the body frame's origin is on the floor."""


def headings(gpos: np.ndarray, joints: JointMap) -> np.ndarray:
    """``(F,)`` heading of the facing direction, radians (0 along +Z, positive toward +X).

    ``gpos`` is ``(F, J, 3)`` world joint positions in metres, Y up.
    """
    left = (gpos[:, joints.left_hip] - gpos[:, joints.right_hip]
            + gpos[:, joints.left_shoulder] - gpos[:, joints.right_shoulder])
    left[:, 1] = 0.0
    # x left, y up, z forward is right-handed: forward = left x up.
    forward = np.cross(left, np.array([0.0, 1.0, 0.0]))
    return yaw_of(forward)


def smooth_headings(heading: np.ndarray, fps: float, seconds: float = 0.05) -> np.ndarray:
    """Headings ``(F,)`` radians, unwrapped, Gaussian-smoothed over ``seconds``, rewrapped."""
    unwrapped = np.unwrap(heading)
    sigma = max(seconds * fps, 1e-3)
    return wrap_angle(gaussian_filter1d(unwrapped, sigma, mode="nearest"))


def to_body_frame(points: np.ndarray, origin: np.ndarray, heading) -> np.ndarray:
    """World points ``(..., 3)`` in the body frame at ``origin`` ``(..., 3)`` facing ``heading``
    ``(...)`` radians (origin and heading broadcast against the points' leading axes).

    The origin's height is ignored (the frame sits on the floor level ``floor_y`` the caller
    subtracts beforehand), so only its x and z are used.
    """
    rel = np.asarray(points, dtype=float) - np.asarray(origin, dtype=float) * _FLOOR
    cos, sin = np.cos(heading), np.sin(heading)
    # forward is (sin h, 0, cos h) and left (cos h, 0, -sin h): both are +Z and +X turned by h.
    x = rel[..., 0] * cos - rel[..., 2] * sin
    z = rel[..., 0] * sin + rel[..., 2] * cos
    return np.stack([x, rel[..., 1], z], axis=-1)


def turn_between(heading_start: float, heading_end: float) -> float:
    """Turn from one heading to another, radians in [-pi, pi), positive toward the left."""
    return float(wrap_angle(heading_end - heading_start))


def local_poses(gpos: np.ndarray, hips: int, heading: np.ndarray) -> np.ndarray:
    """``(F, J, 3)`` each frame's pose in its own body frame (under the hips, facing its
    heading ``(F,)`` radians), from world positions ``(F, J, 3)`` metres."""
    return to_body_frame(gpos, gpos[:, hips][:, None, :], np.asarray(heading)[:, None])
