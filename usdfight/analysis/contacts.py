"""Foot contacts from foot and toe height and speed, robust to a floor that is not at zero.

A foot is its ankle and toe joints. Each joint's floor level is a low percentile of its own
height over the take (so a floor at -5 cm, or an ankle that never goes below 8 cm, are both
fine). A joint touches when it is near its floor level and moving slowly; the foot is in
contact when its ankle or toe touches. Thresholds scale with the leg length (a child's foot
moves less per second than an adult's), and the clean-up filter is in seconds, so any frame
rate gives the same answer.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import binary_opening

from usdfight.records import JointMap

FLOOR_PERCENTILE = 2.0
"""Percentile of a foot joint's height over the take taken as its floor level."""
CONTACT_HEIGHT_PER_LEG = 0.05 / 0.9
"""Largest height above its floor level at which a joint touches, in leg lengths (5 cm for a
0.9 m leg)."""
CONTACT_SPEED_PER_LEG = 0.45 / 0.9
"""Largest joint speed at which it touches, leg lengths per second (0.45 m/s for 0.9 m)."""
FLICKER_SECONDS = 1.0 / 30.0
"""Contacts shorter than this are removed, seconds."""


def leg_length(gpos: np.ndarray, joints: JointMap) -> float:
    """Median hip-to-ankle distance over the take, metres, from ``(F, J, 3)`` positions."""
    lengths = [np.linalg.norm(gpos[:, hip] - gpos[:, foot], axis=-1)
               for hip, foot in ((joints.left_hip, joints.left_foot),
                                 (joints.right_hip, joints.right_foot))]
    return float(np.median(np.concatenate(lengths)))


def joint_speeds(positions: np.ndarray, fps: float) -> np.ndarray:
    """Speed ``(F, ...)`` of positions ``(F, ..., 3)`` by central differences, metres per second."""
    if positions.shape[0] < 2:
        return np.zeros(positions.shape[:-1])
    return np.linalg.norm(np.gradient(positions, axis=0), axis=-1) * fps


def foot_contacts(gpos: np.ndarray, fps: float, joints: JointMap) -> np.ndarray:
    """``(F, 2)`` bool contacts [left, right] from ``(F, J, 3)`` world positions (metres, Y up).

    >>> import numpy as np
    >>> from usdfight.records import JointMap
    >>> jm = JointMap(0, 0, 1, 2, 1, 2, 0, 0, 0, 0, 0, 0)
    >>> gpos = np.zeros((10, 3, 3)); gpos[:, 0, 1] = 0.9; gpos[5:, 2, 1] = 0.3
    >>> foot_contacts(gpos - 0.07, 60.0, jm)[:, 1].tolist()
    [True, True, True, True, False, False, False, False, False, False]
    """
    frame_count = gpos.shape[0]
    leg = max(leg_length(gpos, joints), 1e-3)
    height_limit = CONTACT_HEIGHT_PER_LEG * leg
    speed_limit = CONTACT_SPEED_PER_LEG * leg
    flicker = max(1, round(FLICKER_SECONDS * fps))
    contacts = np.zeros((frame_count, 2), dtype=bool)
    for side, (foot, toe) in enumerate(((joints.left_foot, joints.left_toe),
                                        (joints.right_foot, joints.right_toe))):
        touching = np.zeros(frame_count, dtype=bool)
        for joint in sorted({foot, toe}):
            position = gpos[:, joint]
            height = position[:, 1] - np.percentile(position[:, 1], FLOOR_PERCENTILE)
            touching |= (height < height_limit) & (joint_speeds(position, fps) < speed_limit)
        if flicker > 1 and frame_count > 2 * flicker:
            # Opening drops touches shorter than the flicker time; gaps are kept, so a contact
            # is never invented where the foot was seen moving.
            touching = binary_opening(touching, np.ones(flicker + 1, dtype=bool))
        contacts[:, side] = touching
    return contacts
