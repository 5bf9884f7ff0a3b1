"""Capsule meshes: one template, posed with numpy, for every place that draws a body.

A capsule is a sphere swept along an axis from ``start`` to ``end``. Every capsule shares one
template: a pole vertex at each end, ``rings`` latitude rings per hemisphere of ``segments``
vertices each (the lower hemisphere anchored at ``start``, the upper at ``end``, so the band
between the two equators is the cylinder), triangles at the poles and quads between rings.
Posing is one vectorised expression over all capsules; the written fighter layers' rigidly
skinned proxy (:func:`capsule_mesh`, :mod:`usdfight.usd.output`) and the preview's bodies on
every frame (:func:`pose_capsules`, :mod:`usdfight.preview.render`) are the same mesh.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np


@dataclass(frozen=True, eq=False)
class CapsuleTemplate:
    """A unit capsule: each vertex's direction from its anchor end, which end that is, and
    the faces.

    A vertex's direction in a capsule's frame ``(u, v, d)`` (``d`` the unit axis) is
    ``cos_lat * (cos_lon * u + sin_lon * v) + sin_lat * d``.
    """

    cos_lat: np.ndarray
    """``(V,)`` cosine of each vertex's latitude (0 at the poles)."""
    sin_lat: np.ndarray
    """``(V,)`` sine of each vertex's latitude (-1 at the lower pole, 1 at the upper)."""
    cos_lon: np.ndarray
    """``(V,)`` cosine of each vertex's longitude around the axis."""
    sin_lon: np.ndarray
    """``(V,)`` sine of each vertex's longitude around the axis."""
    upper: np.ndarray
    """``(V,)`` bool, True for vertices anchored at the capsule's ``end``."""
    face_vertex_counts: np.ndarray
    """``(P,)`` int vertices per face: 3 at the poles, 4 between rings."""
    face_vertex_indices: np.ndarray
    """``(sum counts,)`` int vertex indices, counter-clockwise seen from outside."""

    @cached_property
    def directions(self) -> np.ndarray:
        """``(V, 3)`` unit vertex directions in the capsule's frame, axis along +z."""
        return np.stack([self.cos_lat * self.cos_lon, self.cos_lat * self.sin_lon,
                         self.sin_lat], axis=-1)

    @cached_property
    def triangles(self) -> np.ndarray:
        """``(T, 3)`` int vertex indices: the faces with every quad split along its first
        diagonal."""
        out = []
        start = 0
        for count in self.face_vertex_counts.tolist():
            face = self.face_vertex_indices[start:start + count].tolist()
            out.extend((face[0], face[k], face[k + 1]) for k in range(1, count - 1))
            start += count
        return np.array(out, dtype=np.int64)


def capsule_template(segments: int = 12, rings: int = 4) -> CapsuleTemplate:
    """A capsule of ``segments`` vertices around and ``rings`` latitude rings per hemisphere.

    >>> template = capsule_template(8, 2)
    >>> template.directions.shape, template.triangles.shape
    ((34, 3), (64, 3))
    """
    theta = 2.0 * np.pi * np.arange(segments) / segments
    # Latitudes from the lower pole's first ring up to the equator, then from the equator
    # up to the upper pole's last ring; the equator appears once per end.
    lower = -0.5 * np.pi + 0.5 * np.pi * np.arange(1, rings + 1) / rings
    upper = 0.5 * np.pi * np.arange(0, rings) / rings
    latitudes = list(lower) + list(upper)
    ring_count = len(latitudes)
    # Per-latitude scalars, as the proxy mesh has always computed them (bytes of written
    # layers depend on it).
    ring_cos_lat = np.repeat([np.cos(lat) for lat in latitudes], segments)
    ring_sin_lat = np.repeat([np.sin(lat) for lat in latitudes], segments)
    cos_lat = np.concatenate([[0.0], ring_cos_lat, [0.0]])
    sin_lat = np.concatenate([[-1.0], ring_sin_lat, [1.0]])
    cos_lon = np.concatenate([[0.0], np.tile(np.cos(theta), ring_count), [0.0]])
    sin_lon = np.concatenate([[0.0], np.tile(np.sin(theta), ring_count), [0.0]])
    is_upper = np.concatenate([[False], np.repeat(np.arange(ring_count) >= rings, segments),
                               [True]])
    top = 1 + ring_count * segments
    counts, indices = [], []
    for k in range(segments):
        k2 = (k + 1) % segments
        counts.append(3)
        indices.extend([0, 1 + k2, 1 + k])
        for ring in range(ring_count - 1):
            r0 = 1 + ring * segments
            r1 = r0 + segments
            counts.append(4)
            indices.extend([r0 + k, r0 + k2, r1 + k2, r1 + k])
        last = 1 + (ring_count - 1) * segments
        counts.append(3)
        indices.extend([last + k, last + k2, top])
    return CapsuleTemplate(cos_lat, sin_lat, cos_lon, sin_lon, is_upper,
                           np.array(counts, dtype=np.int64), np.array(indices, dtype=np.int64))


def capsule_frames(start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray]:
    """Unit vectors ``u``, ``v``, ``d`` ``(..., 3)`` of each capsule's frame: ``d`` along
    ``start -> end`` (+y for a sphere), ``u`` and ``v`` across it (right-handed).

    ``start`` and ``end`` are ``(..., 3)`` metres.
    """
    axis = np.asarray(end, dtype=float) - np.asarray(start, dtype=float)
    length = np.linalg.norm(axis, axis=-1, keepdims=True)
    d = np.where(length > 1e-9, axis / np.where(length > 1e-9, length, 1.0), [0.0, 1.0, 0.0])
    helper = np.where(np.abs(d[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(d, u)
    return u, v, d


def pose_capsules(template: CapsuleTemplate, start: np.ndarray, end: np.ndarray,
                  radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points and unit normals ``(C * V, 3)`` of ``C`` capsules.

    ``start``/``end`` are ``(C, 3)`` capsule axis ends in metres and ``radii`` ``(C,)``
    metres.
    """
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    u, v, d = (axis[:, None, :] for axis in capsule_frames(start, end))
    column = (lambda values: values[None, :, None])
    ring = column(template.cos_lon) * u + column(template.sin_lon) * v
    normals = column(template.cos_lat) * ring + column(template.sin_lat) * d
    anchors = np.where(template.upper[None, :, None], end[:, None, :], start[:, None, :])
    points = anchors + np.asarray(radii, dtype=float)[:, None, None] * normals
    return points.reshape(-1, 3), normals.reshape(-1, 3)


class CapsuleMesh(NamedTuple):
    """A triangle-and-quad mesh of a body's capsules, rigidly bound one joint per vertex."""

    points: np.ndarray
    """``(V, 3)`` vertex positions, metres."""
    face_vertex_counts: np.ndarray
    """``(P,)`` int vertices per face (3 or 4)."""
    face_vertex_indices: np.ndarray
    """``(sum counts,)`` int vertex indices, counter-clockwise seen from outside."""
    joint_of_vertex: np.ndarray
    """``(V,)`` int joint each vertex is bound to (weight 1)."""


def capsule_mesh(body, gpos: np.ndarray, around: int = 12, rings_per_cap: int = 4) -> CapsuleMesh:
    """Proxy mesh of ``body`` (a :class:`usdfight.physics.bodies.BodyModel`) posed at world
    joint positions ``gpos`` ``(J, 3)`` (the bind pose), one template capsule per segment.

    Each capsule has ``around`` vertices per ring, ``rings_per_cap`` rings per hemisphere
    and a pole vertex at each end.
    """
    from usdfight.physics.bodies import segment_ends

    template = capsule_template(around, rings_per_cap)
    ends_a, ends_b = segment_ends(body, np.asarray(gpos, dtype=float))
    points, _ = pose_capsules(template, ends_a, ends_b, body.radius)
    count = body.segment_count
    vertex_count = template.upper.shape[0]
    offsets = np.repeat(np.arange(count) * vertex_count, template.face_vertex_indices.size)
    return CapsuleMesh(points, np.tile(template.face_vertex_counts, count),
                       np.tile(template.face_vertex_indices, count) + offsets,
                       np.repeat(np.asarray(body.bind_joint, dtype=np.int64), vertex_count))
