"""Capsule bodies for the preview: one template mesh, posed per frame with numpy.

A capsule is two joint positions and a radius. Every capsule of a fighter shares one template
(two hemispheres of unit directions, the lower one anchored at the first joint and the upper
at the second, the band between them forming the cylinder), so posing a fighter is one
vectorised expression per frame and the renderer only swaps point and normal arrays.

:func:`fighter_capsules` takes the body model of :mod:`usdfight.physics.bodies` when that
module is importable, and otherwise builds one capsule per bone of the skeleton.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from usdfight.motion.skeleton import Skeleton
from usdfight.records import JointMap

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class CapsuleTemplate:
    """Unit capsule mesh: vertex directions, which end each vertex follows, and triangles."""

    directions: np.ndarray
    """``(V, 3)`` unit vectors from the capsule end to the vertex, capsule axis along +z."""
    upper: np.ndarray
    """``(V,)`` bool, True for vertices following the second end."""
    triangles: np.ndarray
    """``(T, 3)`` int vertex indices, counter-clockwise seen from outside."""


def capsule_template(segments: int = 12, rings: int = 4) -> CapsuleTemplate:
    """A capsule of ``segments`` around and ``rings`` latitude rings per hemisphere.

    >>> template = capsule_template(8, 2)
    >>> template.directions.shape, template.triangles.shape
    ((34, 3), (64, 3))
    """
    # Latitudes from the lower pole to the equator, then from the equator to the upper pole;
    # the equator appears twice (once per end) so stretching makes the cylinder.
    lower = np.linspace(-np.pi / 2, 0.0, rings + 1)[1:]
    upper = np.linspace(0.0, np.pi / 2, rings + 1)[:-1]
    latitudes = np.concatenate([lower, upper])
    longitudes = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    lat, lon = np.meshgrid(latitudes, longitudes, indexing="ij")
    ring_dirs = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)],
                         axis=-1).reshape(-1, 3)
    directions = np.concatenate([[[0.0, 0.0, -1.0]], ring_dirs, [[0.0, 0.0, 1.0]]])
    ring_count = latitudes.size
    is_upper = np.concatenate([[False], np.repeat(np.arange(ring_count) >= rings, segments),
                               [True]])
    bottom, top = 0, directions.shape[0] - 1

    def vertex(ring: int, seg: int) -> int:
        return 1 + ring * segments + seg % segments

    triangles = []
    for seg in range(segments):
        triangles.append((bottom, vertex(0, seg + 1), vertex(0, seg)))
        triangles.append((top, vertex(ring_count - 1, seg), vertex(ring_count - 1, seg + 1)))
        for ring in range(ring_count - 1):
            a, b = vertex(ring, seg), vertex(ring, seg + 1)
            c, d = vertex(ring + 1, seg), vertex(ring + 1, seg + 1)
            triangles.append((a, b, d))
            triangles.append((a, d, c))
    return CapsuleTemplate(directions, is_upper, np.array(triangles, dtype=np.int64))


def capsule_frames(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices whose third column is the unit axis ``start -> end``.

    ``start`` and ``end`` are ``(..., 3)`` metres; zero-length capsules (spheres) get +y.
    """
    axis = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
    length = np.linalg.norm(axis, axis=-1, keepdims=True)
    axis = np.where(length > 1e-9, axis / np.maximum(length, 1e-12), [0.0, 1.0, 0.0])
    helper = np.where(np.abs(axis[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    side = np.cross(axis, helper)
    side /= np.linalg.norm(side, axis=-1, keepdims=True)
    third = np.cross(axis, side)
    return np.stack([side, third, axis], axis=-1)


def pose_capsules(template: CapsuleTemplate, start: np.ndarray, end: np.ndarray,
                  radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points and unit normals ``(C * V, 3)`` of ``C`` capsules.

    ``start``/``end`` are ``(C, 3)`` capsule ends in metres and ``radii`` ``(C,)`` metres.
    """
    rotations = capsule_frames(start, end)  # (C, 3, 3)
    normals = np.einsum("cij,vj->cvi", rotations, template.directions)
    anchors = np.where(template.upper[None, :, None], end[:, None, :], start[:, None, :])
    points = anchors + normals * np.asarray(radii, dtype=float)[:, None, None]
    return points.reshape(-1, 3), normals.reshape(-1, 3)


def capsule_faces(template: CapsuleTemplate, count: int) -> np.ndarray:
    """VTK face array (``3, a, b, c`` per triangle) for ``count`` copies of ``template``."""
    vertex_count = template.directions.shape[0]
    offsets = (np.arange(count) * vertex_count)[:, None, None]
    triangles = (template.triangles[None] + offsets).reshape(-1, 3)
    return np.hstack([np.full((triangles.shape[0], 1), 3), triangles]).ravel()


_TORSO_WORDS = ("hip", "spine", "chest", "torso", "pelvis", "neck", "abdomen", "back")
_HEAD_RADIUS_M = 0.11
_TORSO_RADIUS_M = 0.11


def bone_capsules(skeleton: Skeleton, head: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """One capsule per bone: ``(C, 2)`` joint pairs and ``(C,)`` radii in metres.

    Bones shorter than 2 cm are skipped. Torso bones (names with hip, spine, chest, neck)
    are 11 cm thick; limbs get 12 % of their length, between 3.5 and 8 cm; ``head`` (a joint
    index, ``-1`` for none) gets an 11 cm sphere.
    """
    lengths = skeleton.bone_lengths()
    pairs, radii = [], []
    for joint, parent in enumerate(skeleton.parents):
        if parent < 0 or lengths[joint] < 0.02:
            continue
        name = skeleton.names[joint].lower()
        parent_name = skeleton.names[parent].lower()
        torso = any(word in name or word in parent_name for word in _TORSO_WORDS) and not any(
            limb in name for limb in ("leg", "arm", "shoulder", "clavicle", "thigh"))
        radius = _TORSO_RADIUS_M if torso else float(np.clip(0.12 * lengths[joint], 0.035, 0.08))
        pairs.append((int(parent), joint))
        radii.append(radius)
    if head >= 0:
        pairs.append((head, head))
        radii.append(_HEAD_RADIUS_M)
    return np.array(pairs, dtype=np.int64).reshape(-1, 2), np.array(radii, dtype=float)


def fighter_capsules(skeleton: Skeleton,
                     joints: JointMap | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The capsule body of a fighter: ``(C, 2)`` joint pairs, ``(C, 2)`` axis ends along each
    pair (0 at the first joint, 1 at the second) and ``(C,)`` radii in metres.

    With a joint map this is the physics body model
    (:func:`usdfight.physics.bodies.body_capsules`), so the preview draws the bodies physics
    collides; without one, :func:`bone_capsules`.
    """
    if joints is not None:
        from usdfight.physics.bodies import body_capsules

        model = body_capsules(skeleton, joints)
        pairs = np.stack([model.joint_a, model.joint_b], axis=-1).astype(np.int64)
        along = np.stack([model.t_a, model.t_b], axis=-1).astype(float)
        return pairs, along, np.asarray(model.radius, dtype=float)
    pairs, radii = bone_capsules(skeleton)
    return pairs, np.tile([0.0, 1.0], (pairs.shape[0], 1)), radii
