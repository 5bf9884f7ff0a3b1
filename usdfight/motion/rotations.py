"""Quaternion helpers over numpy arrays: the one rotation module of the core.

Quaternions are ``(..., 4)`` float arrays in scipy's ``(x, y, z, w)`` order (the order
``Vt.QuatfArray.FromNumpy`` takes). Every function broadcasts over leading dimensions, so
the same call serves one joint, a pose ``(J, 4)``, a clip ``(F, J, 4)`` or a batch.
Conversions to and from Euler angles go through :class:`scipy.spatial.transform.Rotation`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
UP = np.array([0.0, 1.0, 0.0])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of ``(..., 4)`` quaternions (apply ``b`` first, then ``a``)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_inv(q: np.ndarray) -> np.ndarray:
    """Inverse of unit quaternions ``(..., 4)`` (the conjugate)."""
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def quat_apply(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` ``(..., 3)`` by unit quaternions ``q`` ``(..., 4)``."""
    qv = q[..., :3]
    t = 2.0 * np.cross(qv, v)
    return v + q[..., 3:4] * t + np.cross(qv, t)


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)``; zero-length input becomes the identity."""
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    safe = np.where(norm > 1e-12, norm, 1.0)
    out = q / safe
    return np.where(norm > 1e-12, out, IDENTITY)


def quat_unroll(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along ``axis`` (time) so consecutive quaternions stay in one hemisphere."""
    q = np.array(q, copy=True)
    moved = np.moveaxis(q, axis, 0)
    for i in range(1, moved.shape[0]):
        flip = np.sum(moved[i] * moved[i - 1], axis=-1) < 0.0
        moved[i][flip] *= -1.0
    return q


def quat_slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray | float) -> np.ndarray:
    """Spherical interpolation from ``a`` to ``b`` ``(..., 4)`` by ``t`` in [0, 1]."""
    t = np.asarray(t, dtype=float)[..., None] if np.ndim(t) else float(t)
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0.0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    small = sin_theta < 1e-6
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / np.where(small, 1.0, sin_theta))
    wb = np.where(small, t, np.sin(t * theta) / np.where(small, 1.0, sin_theta))
    return quat_normalize(wa * a + wb * b)


def quat_from_euler(angles_deg: np.ndarray, order: str) -> np.ndarray:
    """Quaternions from intrinsic Euler angles ``(..., 3)`` in degrees, ``order`` like ``"ZYX"``.

    ``order`` lists the axes as a BVH channel list does: ``"ZYX"`` means
    ``R = Rz * Ry * Rx`` with the angles given in that order.
    """
    angles = np.asarray(angles_deg, dtype=float)
    flat = angles.reshape(-1, 3)
    quat = Rotation.from_euler(order.upper(), flat, degrees=True).as_quat()
    return quat.reshape(angles.shape[:-1] + (4,))


def quat_to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles in degrees ``(..., 3)`` from quaternions ``(..., 4)``."""
    flat = np.asarray(q, dtype=float).reshape(-1, 4)
    angles = Rotation.from_quat(flat).as_euler(order.upper(), degrees=True)
    return angles.reshape(np.shape(q)[:-1] + (3,))


def quat_from_yaw(yaw: np.ndarray | float) -> np.ndarray:
    """Quaternions ``(..., 4)`` turning by ``yaw`` radians about the +Y (up) axis."""
    half = 0.5 * np.asarray(yaw, dtype=float)
    zeros = np.zeros_like(half)
    return np.stack([zeros, np.sin(half), zeros, np.cos(half)], axis=-1)


def yaw_of(direction: np.ndarray) -> np.ndarray:
    """Heading in radians of horizontal directions ``(..., 3)``: 0 along +Z, positive toward +X."""
    return np.arctan2(direction[..., 0], direction[..., 2])


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles wrapped into [-pi, pi) radians."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def quat_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest-arc quaternions ``(..., 4)`` rotating unit vectors ``u`` onto ``v`` ``(..., 3)``."""
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    axis = np.cross(u, v)
    w = 1.0 + np.sum(u * v, axis=-1, keepdims=True)
    # Opposite vectors: pick any axis orthogonal to u.
    opposite = w[..., 0] < 1e-9
    if np.any(opposite):
        alt = np.cross(u, np.array([1.0, 0.0, 0.0]))
        weak = np.linalg.norm(alt, axis=-1, keepdims=True) < 1e-6
        alt = np.where(weak, np.cross(u, np.array([0.0, 0.0, 1.0])), alt)
        axis = np.where(opposite[..., None], alt, axis)
    return quat_normalize(np.concatenate([axis, w], axis=-1))
