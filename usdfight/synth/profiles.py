"""Smooth motion profiles: minimum-jerk submovements and the foot-step schedule they drive.

Human point-to-point movements follow a minimum-jerk profile (Flash and Hogan, "The
coordination of arm movements", J. Neurosci. 5(7), 1985): position
``x0 + D * (10 s^3 - 15 s^4 + 6 s^5)`` with ``s = t / T``, zero velocity and acceleration at
both ends, peak speed ``1.875 D / T`` at mid-movement. Complex paths (a hook's arc) are sums of
overlapping submovements (Morasso and Mussa Ivaldi 1982), so the speed never jumps.
"""

from __future__ import annotations

import numpy as np

PEAK_SPEED_FACTOR = 1.875
"""Peak speed of a minimum-jerk movement over its mean speed ``D / T``."""


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress in [0, 1] of normalised times ``s`` (clipped to [0, 1])."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def duration_for_peak_speed(distance: float, peak_speed: float) -> float:
    """Seconds a minimum-jerk movement of ``distance`` metres takes to peak at ``peak_speed`` m/s."""
    return PEAK_SPEED_FACTOR * distance / peak_speed


class Tracks:
    """``(F, C)`` channels built as sums of minimum-jerk submovements, in linear time."""

    def __init__(self, times: np.ndarray, channels: int):
        self.times = times
        self._ramps = np.zeros((times.shape[0], channels))
        self._steps = np.zeros((times.shape[0] + 1, channels))

    def add(self, channel: int, delta: np.ndarray | float, start: float, duration: float) -> None:
        """Move channels ``channel ...`` by ``delta`` over ``[start, start + duration]`` seconds."""
        delta = np.atleast_1d(np.asarray(delta, dtype=float))
        width = delta.shape[0]
        first = int(np.searchsorted(self.times, start, side="left"))
        last = int(np.searchsorted(self.times, start + duration, side="right"))
        progress = min_jerk((self.times[first:last] - start) / max(duration, 1e-6))
        self._ramps[first:last, channel:channel + width] += progress[:, None] * delta[None, :]
        self._steps[last, channel:channel + width] += delta

    def values(self) -> np.ndarray:
        """The ``(F, C)`` channel values."""
        return self._ramps + np.cumsum(self._steps, axis=0)[:-1]


def swing_height(s: np.ndarray, apex: float) -> np.ndarray:
    """Foot height above its planted level along a swing, ``apex`` at mid-swing, smooth ends."""
    s = np.clip(s, 0.0, 1.0)
    return apex * 0.5 * (1.0 - np.cos(2.0 * np.pi * s))
