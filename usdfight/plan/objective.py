"""The objective J = F_loc + F_score + F_control of one avatar (paper section 4, Eq. 1-3).

The paper writes the location function as squared errors yet adds it to the score; here the
location terms are COSTS, subtracted from J: facing angle (head direction at the action's
last frame against the direction to the opponent), distance error to the preferred distance,
global heading error, and distance to the next path checkpoint, each squared and weighted by
the avatar's :class:`~usdfight.records.Style`. The score adds ``w_D+ * D+`` for damage given
(short- or long-range weight by the attack's range) and subtracts ``w_D- * D-`` for damage
received, damage being the striking segment's speed at impact (m/s) scaled by any counter.
The control term is ``-w_dur * duration - w_rep * uses in the last 10 s``.
"""

from __future__ import annotations

import numpy as np

from usdfight.motion.rotations import wrap_angle
from usdfight.plan.features import RANGE_CODES
from usdfight.records import Style


def location_cost(style: Style, rel_x: np.ndarray, rel_z: np.ndarray, facing: np.ndarray,
                  heading: np.ndarray, x: np.ndarray, z: np.ndarray,
                  checkpoint: np.ndarray | None) -> np.ndarray:
    """``(m,)`` location cost (>= 0) at the end of ``m`` candidate actions.

    ``rel_x, rel_z`` are the avatar minus the opponent on the floor (metres), ``facing`` the
    head's heading and ``heading`` the body's (radians, 0 along +Z, positive toward +X),
    ``x, z`` the avatar's floor position and ``checkpoint`` the next path point (x, z) or None.
    """
    distance = np.hypot(rel_x, rel_z)
    toward = np.arctan2(-rel_x, -rel_z)
    angle = wrap_angle(toward - facing)
    cost = style.w_theta * angle ** 2 + style.w_r * (distance - style.r_d) ** 2
    if style.w_orient:
        cost = cost + style.w_orient * wrap_angle(heading - style.theta_d) ** 2
    if style.w_l and checkpoint is not None:
        cost = cost + style.w_l * ((x - checkpoint[0]) ** 2 + (z - checkpoint[1]) ** 2)
    return cost


def damage_weights(style: Style, range_code) -> np.ndarray:
    """Weight of damage given by attacks of the given range codes (short, long, none)."""
    return np.where(np.asarray(range_code) == RANGE_CODES["short"], style.wd_plus_short,
                    style.wd_plus_long)
