"""Checks of the search, for tests and benchmarks: the whole searched tree and its minimal proof.

:func:`tree` builds every node a :class:`~usdfight.plan.search.Searcher` would consider (the
same beam and pruning); :func:`critical_leaves` counts the fewest leaves any alpha-beta
order must visit to prove a node's value (Knuth and Moore's minimal tree), so
``tests/test_plan_search.py`` and ``benchmarks/bench_plan.py`` pin alpha-beta against it the
way perft node counts pin a chess engine. The planner itself never calls these.
"""

from __future__ import annotations

import math

import numpy as np

from usdfight.plan.expansion import child, expand
from usdfight.plan.search import Searcher, expanded_children, is_terminal, next_chooser
from usdfight.plan.state import State


def tree(searcher: Searcher, state: State, depth: int, path: float = 0.0):
    """The whole tree ``searcher`` searches below ``state``: a leaf is its value, a node
    ``(maximising, children, value)``."""
    ctx = searcher.ctx
    if depth == 0 or is_terminal(ctx, state):
        return path
    chooser = next_chooser(ctx, state, searcher.root)
    exp = expand(ctx, state, chooser, searcher.root, stats=searcher.stats, prune=searcher.prune)
    maximising = searcher.maximising(chooser)
    values = path + exp.value
    if depth == 1:
        children = [float(v) for v in values]
    else:
        kept = np.sort(expanded_children(ctx, exp, values, maximising, depth))
        children = [tree(searcher, child(ctx, state, exp, int(k)), depth - 1, float(values[k]))
                    for k in kept]
    scores = [c if isinstance(c, float) else c[2] for c in children]
    return (maximising, children, max(scores) if maximising else min(scores))


def tree_value(node) -> float:
    """Min-max value of a node of :func:`tree`."""
    return node if isinstance(node, float) else node[2]


def _prove_at_least(node, v: float) -> float:
    if isinstance(node, float):
        return 1.0 if node >= v else math.inf
    maximising, children, _ = node
    if maximising:
        return min(_prove_at_least(c, v) for c in children)
    return sum(_prove_at_least(c, v) for c in children)


def _prove_at_most(node, v: float) -> float:
    if isinstance(node, float):
        return 1.0 if node <= v else math.inf
    maximising, children, _ = node
    if maximising:
        return sum(_prove_at_most(c, v) for c in children)
    return min(_prove_at_most(c, v) for c in children)


def critical_leaves(node) -> float:
    """Fewest leaves any alpha-beta order must visit to prove ``node``'s exact value.

    Computed from the true values (Knuth and Moore's minimal tree): at a max node one child
    proven exactly at the node's value and every other child proven at most that value; at a
    min node symmetrically; a leaf costs one.
    """
    if isinstance(node, float):
        return 1.0
    maximising, children, v = node
    bound = _prove_at_most if maximising else _prove_at_least
    others = [bound(c, v) for c in children]
    total = sum(others)
    best = math.inf
    for i, c in enumerate(children):
        if tree_value(c) == v:
            best = min(best, critical_leaves(c) + total - others[i])
    return best
