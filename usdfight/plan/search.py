"""The temporal-expansion game tree (paper section 5): min-max and alpha-beta over it.

A node is the moment an avatar's action ends: that avatar chooses its next action. Plies are
therefore not alternate; whoever's action ends first chooses, possibly several times in a
row. Every expansion evaluates all the chooser's candidate actions at once
(:func:`usdfight.plan.expansion.expand`, in loops over arrays compiled by
:mod:`usdfight.plan.kernels`: objective, hit tests, pruning); the recursion only walks the
chosen children.

Simultaneous ends (the rule, symmetric in the fighters): when several avatars' actions end at
the same instant, the avatar whose decision is being searched (the root) chooses first and
the others answer knowing its choice (a cautious assumption every fighter makes about the
others alike); several non-root avatars tying are taken by prim path, which only matters in
trees of three or more. In the bout, every avatar ending at that instant searches from the
same state with itself as the root, and the choices are applied together; hits between
actions launched at one instant are resolved in the second edge, with the same rule both
ways (a hit lands unless the victim's own earlier hit has interrupted the attacker), so the
order of application does not change the result.

A hit interrupts the struck avatar's action at the hit time and forces a reaction: its next
node has a single edge. Depth is counted in plies (edges, forced ones included).

Teams: any number of avatars share one tree, in at most two teams; nodes of the root's team
maximise and the others minimise, so team scores are summed. An edge's value is the root
team's objective minus the other team's (paper Eq. 4, :mod:`usdfight.plan.expansion`); a
leaf's value is the sum over its path (Eq. 5).

The planner's modules, one job each: :mod:`usdfight.plan.state` (avatars, nodes, the bout's
context, geometry, what a fighter perceives: the opponent model's reaction time),
:mod:`usdfight.plan.expansion` (a node's candidate actions, hits and guards, child states),
:mod:`usdfight.plan.pruning` (the pruning rules), this module (the searcher) and
:mod:`usdfight.plan.verify` (the whole tree and its minimal proof, for tests and benchmarks).
"""

from __future__ import annotations

import math

import numpy as np

from usdfight.plan.expansion import Expansion, child, expand
from usdfight.plan.state import TIME_EPS, Context, State, Stats


def next_chooser(ctx: Context, state: State, root: int) -> int:
    """Who chooses next: the earliest end; ties go to the root, then by prim path."""
    ends = [a.end for a in state.avatars]
    first = min(ends)
    tied = [i for i, e in enumerate(ends) if e <= first + TIME_EPS]
    if len(tied) == 1:
        return tied[0]
    if root in tied:
        return root
    return min(tied, key=lambda i: ctx.paths[i])


def is_terminal(ctx: Context, state: State) -> bool:
    """A node past the horizon, or after a catch, has no children."""
    return state.caught or min(a.end for a in state.avatars) >= ctx.horizon - TIME_EPS


def expanded_children(ctx: Context, exp: Expansion, values: np.ndarray, maximising: bool,
                      depth: int) -> np.ndarray:
    """Indices of the children a node expands, best first by their path value.

    With ``ctx.beam`` set and ``depth >= 2`` plies left, only the ``beam`` best are kept
    (ties to the lower action index), so every algorithm searches the very same tree.
    """
    order = np.argsort(-values if maximising else values, kind="stable")
    if ctx.beam is not None and depth >= 2 and len(order) > ctx.beam:
        order = order[:ctx.beam]
    return order


class Searcher:
    """Min-max and alpha-beta over the temporal-expansion tree of one decision."""

    def __init__(self, ctx: Context, root: int, prune: bool = True, killers: bool = True):
        self.ctx = ctx
        self.root = root
        self.prune = prune
        self.stats = Stats()
        self.killers: dict | None = {} if killers else None
        """The killer heuristic (``None`` turns it off): per chooser, its best reply at the
        last node one ply above the leaves searched (:meth:`_killer_cut`), and per (chooser,
        plies left), its best choice at the last such node (:meth:`_killer_first`)."""

    def maximising(self, chooser: int) -> bool:
        """Whether ``chooser``'s nodes maximise: it is on the root's team."""
        return self.ctx.teams[chooser] == self.ctx.teams[self.root]

    def minimax(self, state: State, depth: int, path: float = 0.0) -> float:
        """Plain min-max value of ``state`` searched ``depth`` plies (the reference)."""
        if depth == 0 or is_terminal(self.ctx, state):
            self.stats.leaves += 1
            return path
        chooser = next_chooser(self.ctx, state, self.root)
        exp = expand(self.ctx, state, chooser, self.root, stats=self.stats, prune=self.prune)
        self.stats.nodes += 1
        maximising = self.maximising(chooser)
        kept = np.sort(expanded_children(self.ctx, exp, path + exp.value, maximising, depth))
        values = [self.minimax(child(self.ctx, state, exp, int(k)), depth - 1,
                               float(path + exp.value[k])) for k in kept]
        return max(values) if maximising else min(values)

    def alphabeta(self, state: State, depth: int, alpha: float, beta: float,
                  path: float = 0.0, exp: Expansion | None = None) -> float:
        """Fail-soft alpha-beta value of ``state`` (children ordered by their edge value).

        At the last ply the children's values are the path plus their edge values, already
        known from the expansion; the leaves counted are those a sequential alpha-beta in that
        order visits (up to and including the first cut-off). ``exp`` is the node's expansion
        when the caller already made it.
        """
        if depth == 0 or is_terminal(self.ctx, state):
            self.stats.leaves += 1
            return path
        chooser = next_chooser(self.ctx, state, self.root)
        maximising = self.maximising(chooser)
        if exp is None:
            if depth == 1:
                cut = self._killer_cut(state, chooser, maximising, alpha, beta, path)
                if cut is not None:
                    return cut
            exp = expand(self.ctx, state, chooser, self.root, stats=self.stats, prune=self.prune)
            self.stats.nodes += 1
        values = path + exp.value
        if depth == 1:
            # The best child (ties to the lower index, as the ordering has them) is the one
            # visited first: it alone cuts off when any does.
            first = int(np.argmax(values) if maximising else np.argmin(values))
            best = float(values[first])
            cuts = best >= beta if maximising else best <= alpha
            self.stats.leaves += 1 if cuts else len(values)
            if self.killers is not None:
                self.killers[chooser] = int(exp.candidates[first])
            return best
        order = expanded_children(self.ctx, exp, values, maximising, depth)
        order = self._killer_first(chooser, depth, exp, order)
        best = -math.inf if maximising else math.inf
        best_k = int(order[0])
        for k in order:
            v = self.alphabeta(child(self.ctx, state, exp, int(k)), depth - 1, alpha, beta,
                               float(values[k]))
            if (v > best) if maximising else (v < best):
                best, best_k = v, int(k)
            if maximising:
                alpha = max(alpha, best)
            else:
                beta = min(beta, best)
            if alpha >= beta:
                break
        if self.killers is not None:
            self.killers[(chooser, depth)] = int(exp.candidates[best_k])
        return best

    def _killer_first(self, chooser: int, depth: int, exp: Expansion,
                      order: np.ndarray) -> np.ndarray:
        """``order`` with the chooser's best choice at the last node of this depth first.

        The move ordering of the killer heuristic: the beam (the set searched) is unchanged,
        only the order in which alpha-beta visits it.
        """
        if self.killers is None:
            return order
        killer = self.killers.get((chooser, depth))
        if killer is None:
            return order
        at = np.flatnonzero(exp.candidates[order] == killer)
        if not len(at) or at[0] == 0:
            return order
        return np.concatenate([order[at[:1]], np.delete(order, at[0])])

    def _killer_cut(self, state: State, chooser: int, maximising: bool, alpha: float,
                    beta: float, path: float) -> float | None:
        """A cut-off proven by one choice at a node one ply above the leaves, else ``None``.

        The chooser's best reply at the last such node searched (its killer) is tried alone
        first: when it is one of the node's unpruned choices (the pruning rules pass it on
        its own) and its value already reaches the bound (``beta`` at a maximising node,
        ``alpha`` at a minimising one), the node fails high or low with that value, a valid
        fail-soft bound, without evaluating its other choices.
        """
        if self.killers is None:
            return None
        killer = self.killers.get(chooser)
        bound = beta if maximising else alpha
        me = state.avatars[chooser]
        if killer is None or me.forced >= 0 or not math.isfinite(bound):
            return None
        if not np.any(self.ctx.tables[chooser].successors[me.action] == killer):
            return None
        probe = expand(self.ctx, state, chooser, self.root, candidates=np.array([killer]),
                       prune=self.prune, probe=True)
        if probe is None:
            return None
        value = float(path + probe.value[0])
        if (value >= beta) if maximising else (value <= alpha):
            self.stats.nodes += 1
            self.stats.leaves += 1
            return value
        return None

    def root_values(self, state: State, depth: int, exact: bool, use_alphabeta: bool = True):
        """(expansion, values) of the root's choices; ``exact`` searches each in a full window.

        Without ``exact`` the values of choices other than the best are bounds, but the best
        and its value are exact; ties go to the lowest action index.
        """
        exp = expand(self.ctx, state, self.root, self.root, stats=self.stats, prune=self.prune)
        self.stats.nodes += 1
        values = exp.value.copy()
        if depth <= 1:
            self.stats.leaves += len(values)
            return exp, values
        order = expanded_children(self.ctx, exp, values, True, depth)
        best = -math.inf
        out = np.full(len(values), -math.inf)
        if not use_alphabeta:
            for k in np.sort(order):
                out[k] = self.minimax(child(self.ctx, state, exp, int(k)), depth - 1,
                                      float(values[k]))
            return exp, out
        # Root ordering by a one-ply look-ahead: each kept choice's node is expanded once
        # (alpha-beta expands it anyway and reuses it) and the choices are searched in the
        # order of their value after the best immediate reply.
        subs, looks, estimates = [], [], []
        for k in order:
            sub = child(self.ctx, state, exp, int(k))
            look = None
            estimate = float(values[k])
            if not is_terminal(self.ctx, sub):
                chooser = next_chooser(self.ctx, sub, self.root)
                look = expand(self.ctx, sub, chooser, self.root, stats=self.stats,
                              prune=self.prune)
                self.stats.nodes += 1
                replies = estimate + look.value
                estimate = float(replies.max() if self.maximising(chooser) else replies.min())
            subs.append(sub)
            looks.append(look)
            estimates.append(estimate)
        for i in np.argsort(-np.array(estimates), kind="stable"):
            k = order[i]
            if exact:
                v = self.alphabeta(subs[i], depth - 1, -math.inf, math.inf, float(values[k]),
                                   looks[i])
            else:
                # Open just below the best so far, so a tie is resolved exactly.
                alpha = best - 1e-9 * max(1.0, abs(best)) if best > -math.inf else -math.inf
                v = self.alphabeta(subs[i], depth - 1, alpha, math.inf, float(values[k]),
                                   looks[i])
            out[k] = v
            best = max(best, v)
        return exp, out


def best_index(exp: Expansion, values: np.ndarray) -> int:
    """Index of the best root choice: highest value, ties to the lowest action index."""
    top = values.max()
    tied = np.flatnonzero(values >= top)
    return int(tied[np.argmin(exp.candidates[tied])])
