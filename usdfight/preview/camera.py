"""The preview camera: an automatic one that frames every fighter smoothly, and projection.

The automatic camera looks across the fight (perpendicular to the line the fighters spread
along over the whole shot, from the +z side), tilted down, at the centre of the group. The
centre is low-passed over time (a Gaussian of ``smoothing_s`` seconds); the distance is the
least that keeps every joint, padded by a margin, inside the frustum, taken as a running
maximum over the Gaussian's support before being smoothed, so the smoothed camera is never
closer than any frame needs. Pure numpy, no VTK.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from usdfight.records import SolvedCamera

_TRUNCATE = 3.0
"""Gaussian support in standard deviations (scipy's ``truncate``)."""


def view_basis(position: np.ndarray, target: np.ndarray,
               up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit ``right``, ``up`` and ``forward`` vectors ``(..., 3)`` of cameras looking at a target."""
    forward = np.asarray(target, dtype=float) - np.asarray(position, dtype=float)
    forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right, axis=-1, keepdims=True)
    true_up = np.cross(right, forward)
    return right, true_up, forward


def project(camera: SolvedCamera, frame: int, points: np.ndarray, width: int,
            height: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates ``(N, 2)`` (x right, y down, origin top left) and depths ``(N,)``, metres.

    ``points`` are ``(N, 3)`` world positions in metres; the field of view is vertical and the
    horizontal one follows from ``width / height`` (VTK's convention).
    """
    right, up, forward = view_basis(camera.position[frame], camera.target[frame],
                                    camera.up[frame])
    relative = np.asarray(points, dtype=float) - camera.position[frame]
    depth = relative @ forward
    tan_v = np.tan(np.radians(camera.fov_deg[frame]) / 2.0)
    tan_h = tan_v * width / height
    safe = np.where(np.abs(depth) > 1e-9, depth, 1e-9)
    x_ndc = (relative @ right) / safe / tan_h
    y_ndc = (relative @ up) / safe / tan_v
    pixels = np.stack([(x_ndc + 1.0) * width / 2.0, (1.0 - y_ndc) * height / 2.0], axis=-1)
    return pixels, depth


def view_direction(points: np.ndarray, elevation_deg: float) -> np.ndarray:
    """``(3,)`` unit direction from camera to target looking across the group.

    ``points`` ``(F, N, 3)``; the horizontal part is perpendicular to the main horizontal
    axis of the fighters' positions over the shot, pointing toward -z (camera on the +z
    side), then tilted down by ``elevation_deg``.
    """
    floor = points[..., [0, 2]].reshape(-1, 2)
    spread = np.cov((floor - floor.mean(axis=0)).T) if floor.shape[0] > 1 else np.eye(2)
    eigenvalues, eigenvectors = np.linalg.eigh(np.atleast_2d(spread))
    main_axis = eigenvectors[:, -1]
    if eigenvalues[-1] - eigenvalues[0] < 1e-6:
        main_axis = np.array([1.0, 0.0])  # no preferred axis: look along -z
    across = np.array([-main_axis[1], main_axis[0]])
    if across[1] > 0 or (across[1] == 0 and across[0] < 0):
        across = -across
    elevation = np.radians(elevation_deg)
    return np.array([across[0] * np.cos(elevation), -np.sin(elevation),
                     across[1] * np.cos(elevation)])


def auto_camera(points: np.ndarray, fps: float, aspect: float, fov_deg: float = 35.0,
                elevation_deg: float = 15.0, margin_m: float = 0.15, min_distance_m: float = 3.0,
                smoothing_s: float = 0.5) -> SolvedCamera:
    """A camera per frame framing every point of ``points`` ``(F, N, 3)`` (metres, Y up).

    ``aspect`` is width over height; ``margin_m`` pads every point (capsule radii and air);
    ``smoothing_s`` is the standard deviation of the low-pass, seconds (0 for none).
    """
    points = np.asarray(points, dtype=float)
    frames = points.shape[0]
    forward = view_direction(points, elevation_deg)
    world_up = np.array([0.0, 1.0, 0.0])
    right = np.cross(forward, world_up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)

    low, high = points.min(axis=1), points.max(axis=1)
    centre = (low + high) / 2.0
    sigma = smoothing_s * fps
    if sigma > 0 and frames > 1:
        centre = gaussian_filter1d(centre, sigma, axis=0, mode="nearest", truncate=_TRUNCATE)

    tan_v = np.tan(np.radians(fov_deg) / 2.0)
    tan_h = tan_v * aspect
    relative = points - centre[:, None, :]
    along_right = np.abs(relative @ right) + margin_m
    along_up = np.abs(relative @ up) + margin_m
    toward = relative @ forward - margin_m  # points nearer the camera need more distance
    needed = np.maximum(along_right / tan_h - toward, along_up / tan_v - toward).max(axis=1)
    needed = np.maximum(needed, min_distance_m)
    if sigma > 0 and frames > 1:
        support = int(np.ceil(_TRUNCATE * sigma))
        needed = maximum_filter1d(needed, 2 * support + 1, mode="nearest")
        needed = gaussian_filter1d(needed, sigma, mode="nearest", truncate=_TRUNCATE)
    position = centre - needed[:, None] * forward
    return SolvedCamera(position, centre, np.tile(up, (frames, 1)),
                         np.full(frames, float(fov_deg)), name="auto")
