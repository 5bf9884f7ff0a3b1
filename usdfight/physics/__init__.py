"""Contact physics: capsule bodies, Verlet particles, PD tracking, collisions and hit reactions (paper section 6).

:func:`simulate` turns solved (kinematic) fighter motions into physically corrected ones;
:mod:`.bodies` sizes the capsules the solver, the proxy mesh and the penetration figure share.
"""

from usdfight.physics.solver import PhysicsParams, simulate

__all__ = ["PhysicsParams", "simulate"]
