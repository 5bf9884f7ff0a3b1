"""Skeletons and clips as plain arrays, and forward kinematics over them.

A :class:`Skeleton` is joint names, a ``parents`` index array (parents come before their
children, the root has ``-1``) and rest offsets in metres. A :class:`Clip` holds local joint
rotations ``lrot`` ``(F, J, 4)`` and local translations ``lpos`` ``(F, J, 3)`` in metres at a
frame rate. Space is Y up, metres; a performer's body frame is x to their left, y up, z
forward.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdfight.motion.rotations import quat_apply, quat_mul


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy with its rest pose."""

    names: tuple[str, ...]
    """Joint names, unique, in hierarchy order."""
    parents: np.ndarray
    """``(J,)`` int parent index of each joint; ``-1`` for the root; ``parents[j] < j``."""
    offsets: np.ndarray
    """``(J, 3)`` rest local translation of each joint from its parent, metres."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "parents", np.asarray(self.parents, dtype=np.int64))
        object.__setattr__(self, "offsets", np.asarray(self.offsets, dtype=float))

    @property
    def joint_count(self) -> int:
        """Number of joints J."""
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name``; raises ``KeyError`` when absent."""
        return self.names.index(name)

    def bone_lengths(self) -> np.ndarray:
        """``(J,)`` rest distance of each joint from its parent, metres (0 for the root)."""
        lengths = np.linalg.norm(self.offsets, axis=-1)
        lengths[self.parents < 0] = 0.0
        return lengths

    def children(self, joint: int) -> list[int]:
        """Indices of the direct children of ``joint``."""
        return [int(j) for j in np.flatnonzero(self.parents == joint)]

    def paths(self) -> list[str]:
        """UsdSkel joint paths (``Hips/Spine/...``) in hierarchy order."""
        out: list[str] = []
        for j, parent in enumerate(self.parents):
            out.append(self.names[j] if parent < 0 else f"{out[parent]}/{self.names[j]}")
        return out


@dataclass(eq=False)
class Clip:
    """One take of one performer: local joint transforms at a fixed frame rate."""

    skeleton: Skeleton
    """The joint hierarchy the arrays index."""
    lrot: np.ndarray
    """``(F, J, 4)`` local joint rotations, unit quaternions (x, y, z, w)."""
    lpos: np.ndarray
    """``(F, J, 3)`` local joint translations, metres (root: world position)."""
    fps: float
    """Frames per second."""
    name: str = ""
    """Where the clip came from (file stem or prim path), for messages."""
    meta: dict = field(default_factory=dict)
    """Free-form provenance (source file, units found)."""

    @property
    def frame_count(self) -> int:
        """Number of frames F."""
        return int(self.lrot.shape[0])

    @property
    def duration(self) -> float:
        """Length in seconds, ``(F - 1) / fps``."""
        return max(self.frame_count - 1, 0) / self.fps

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """World joint rotations ``(F, J, 4)`` and positions ``(F, J, 3)`` in metres."""
        return fk(self.lrot, self.lpos, self.skeleton.parents)

    def slice(self, start: int, stop: int) -> Clip:
        """Frames ``start`` to ``stop - 1`` as a new clip sharing the skeleton."""
        return Clip(self.skeleton, self.lrot[start:stop].copy(), self.lpos[start:stop].copy(),
                    self.fps, self.name, dict(self.meta))


def fk(lrot: np.ndarray, lpos: np.ndarray, parents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics: local ``(..., J, 4)`` / ``(..., J, 3)`` to world rotations and positions.

    Broadcasts over leading dimensions, so one pose, a clip or a batch of clips work alike.

    >>> import numpy as np
    >>> lrot = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    >>> lpos = np.array([[0.0, 1.0, 0.0], [0.0, 0.5, 0.0]])
    >>> fk(lrot, lpos, np.array([-1, 0]))[1][1].tolist()
    [0.0, 1.5, 0.0]
    """
    grot = np.empty(np.broadcast_shapes(lrot.shape[:-1], lpos.shape[:-1]) + (4,))
    gpos = np.empty(grot.shape[:-1] + (3,))
    for j, parent in enumerate(parents):
        if parent < 0:
            grot[..., j, :] = lrot[..., j, :]
            gpos[..., j, :] = lpos[..., j, :]
        else:
            gpos[..., j, :] = quat_apply(grot[..., parent, :], lpos[..., j, :]) + gpos[..., parent, :]
            grot[..., j, :] = quat_mul(grot[..., parent, :], lrot[..., j, :])
    return grot, gpos


def rest_positions(skeleton: Skeleton) -> np.ndarray:
    """``(J, 3)`` world joint positions of the rest pose (identity rotations), metres."""
    lrot = np.tile([0.0, 0.0, 0.0, 1.0], (skeleton.joint_count, 1))
    return fk(lrot, skeleton.offsets, skeleton.parents)[1]
