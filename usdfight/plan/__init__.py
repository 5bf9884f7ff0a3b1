"""Planning: the objective J = F_loc + F_score + F_control and the temporal-expansion game tree (paper sections 4 and 5).

:func:`solve_bout` plans and synthesises one bout. The game tree is in four modules, one job
each: :mod:`usdfight.plan.state` (avatars, nodes, the bout's context, perception),
:mod:`usdfight.plan.expansion` (a node's candidate actions, hits, child states) with
:mod:`usdfight.plan.pruning` (its pruning rules), :mod:`usdfight.plan.search` (min-max and
alpha-beta), and :mod:`usdfight.plan.verify` (checks for tests and benchmarks).
:mod:`usdfight.plan.objective` holds the objective, :mod:`usdfight.plan.features` the
per-action arrays, :mod:`usdfight.plan.synthesis` the playback of chosen actions.
"""

from usdfight.plan.bout import solve_bout

__all__ = ["solve_bout"]
