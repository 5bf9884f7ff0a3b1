"""What the preview renders: a solved shot as plain arrays (metres, Y up), no ``pxr``.

:mod:`usdfight.usd.solved` reads a ``shot_solved.usda`` into a :class:`PreviewShot`; tests and
benchmarks build one from arrays directly. Frames are indexed ``0 .. F-1``; ``time_codes``
gives the stage time code of each (``1001, 1002, ...``), which names the written images.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdfight.records import Event


@dataclass(eq=False)
class PreviewFighter:
    """One fighter as the preview draws it: joint positions and the capsules between them."""

    path: str
    """Prim path of the fighter's SkelRoot (matches :attr:`Event.actor` / ``target``)."""
    team: str
    """Team name; every fighter of a team gets the team's colour."""
    gpos: np.ndarray
    """``(F, J, 3)`` world joint positions per frame, metres, Y up."""
    capsule_joints: np.ndarray
    """``(C, 2)`` int joint indices of each capsule's two ends (equal for a sphere)."""
    capsule_radii: np.ndarray
    """``(C,)`` capsule radii, metres."""
    head: int = -1
    """Joint index above which the overlay label sits; ``-1`` uses the highest joint."""
    capsule_t: np.ndarray | None = None
    """``(C, 2)`` where each capsule's axis starts and ends along its joint pair (0 at the
    first joint, 1 at the second; the physics body model runs heads and fists past their
    joints); ``None`` means ``(0, 1)``, joint to joint."""

    action_labels: dict[str, str] = field(default_factory=dict)
    """Label of each action name the fighter may launch (``a0042`` -> ``jab``), for the overlay;
    names missing here are shown as they are."""

    def __post_init__(self) -> None:
        self.gpos = np.asarray(self.gpos, dtype=float)
        self.capsule_joints = np.asarray(self.capsule_joints, dtype=np.int64).reshape(-1, 2)
        self.capsule_radii = np.asarray(self.capsule_radii, dtype=float).reshape(-1)
        if self.capsule_t is None:
            self.capsule_t = np.tile([0.0, 1.0], (self.capsule_joints.shape[0], 1))
        self.capsule_t = np.asarray(self.capsule_t, dtype=float).reshape(-1, 2)

    def capsule_ends(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """``(C, 3)`` start and end points of every capsule axis at frame index ``frame``, metres."""
        first = self.gpos[frame][self.capsule_joints[:, 0]]
        second = self.gpos[frame][self.capsule_joints[:, 1]]
        start = first + self.capsule_t[:, :1] * (second - first)
        end = first + self.capsule_t[:, 1:] * (second - first)
        return start, end

    @property
    def name(self) -> str:
        """The last element of :attr:`path` (``/World/Red1`` -> ``Red1``)."""
        return self.path.rstrip("/").rsplit("/", 1)[-1]


@dataclass(eq=False)
class PreviewCamera:
    """A camera per frame: where it is, what it looks at, which way is up, and its lens."""

    position: np.ndarray
    """``(F, 3)`` eye positions, metres, Y up."""
    target: np.ndarray
    """``(F, 3)`` points looked at, metres, Y up."""
    up: np.ndarray
    """``(F, 3)`` up vectors (need not be orthogonal to the view direction)."""
    fov_deg: np.ndarray
    """``(F,)`` vertical field of view, degrees."""
    name: str = "auto"
    """Where it came from: ``auto`` or the UsdGeom.Camera prim path."""

    def __post_init__(self) -> None:
        self.position = np.asarray(self.position, dtype=float).reshape(-1, 3)
        self.target = np.asarray(self.target, dtype=float).reshape(-1, 3)
        self.up = np.asarray(self.up, dtype=float).reshape(-1, 3)
        self.fov_deg = np.asarray(self.fov_deg, dtype=float).reshape(-1)


@dataclass(eq=False)
class PreviewShot:
    """A solved shot, ready to draw."""

    name: str
    """Shot name for headers and titles (the solved file's stem)."""
    time_codes: np.ndarray
    """``(F,)`` stage time code of each frame (``1001.0, 1002.0, ...``)."""
    fps: float
    """Frames per second (the stage's timeCodesPerSecond)."""
    fighters: list[PreviewFighter]
    """Every fighter, in the shot's order."""
    events: list[Event] = field(default_factory=list)
    """Every event; :attr:`Event.time` is seconds from the first frame."""
    camera: PreviewCamera | None = None
    """A stage camera to render through, or ``None`` for the automatic one."""

    def __post_init__(self) -> None:
        self.time_codes = np.asarray(self.time_codes, dtype=float).reshape(-1)

    @property
    def frame_count(self) -> int:
        """Number of frames F."""
        return int(self.time_codes.shape[0])

    def teams(self) -> list[str]:
        """Team names in order of first appearance."""
        return list(dict.fromkeys(fighter.team for fighter in self.fighters))

    def frame_seconds(self) -> np.ndarray:
        """``(F,)`` seconds of each frame from the first, ``(tc - tc[0]) / fps``."""
        return (self.time_codes - self.time_codes[0]) / self.fps
