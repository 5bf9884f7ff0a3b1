"""Planning: the objective J = F_loc + F_score + F_control and the temporal-expansion game tree (paper sections 4 and 5).

:func:`solve_bout` plans and synthesises one bout; :mod:`usdfight.plan.search` holds the tree,
:mod:`usdfight.plan.objective` the objective, :mod:`usdfight.plan.features` the per-action
arrays, :mod:`usdfight.plan.synthesis` the playback of chosen actions.
"""

from usdfight.plan.bout import solve_bout

__all__ = ["solve_bout"]
