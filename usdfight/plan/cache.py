"""What the planner measures once per motion library and reuses from bout to bout.

A crowd solves one bout per fight group and window, all over the same few libraries, and
building an action table (the forward kinematics of every take), the counter matrix between
two tables and the takes that synthesis plays from cost more than solving a group's window.
A :class:`PlannerCache` keeps them as long as its owner solves bouts: a crowd solve's task
runner and each of its worker processes own one (:mod:`usdfight.crowd.parallel`), a
benchmark that solves many bouts makes one, and :func:`usdfight.plan.solve_bout` makes a
fresh one for its own call when given none.

Entries are keyed by the objects they describe (action tables, takes and skeletons hash by
identity) or, for action tables, by the library keys, and each entry holds the objects it was
measured from: it answers only for those very objects (a library replaced under its key is
measured again), and no object it names is freed, nor its identity reused, while it lives.
The least recently used entries go first.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable

import numpy as np

from usdfight.motion.skeleton import Clip, Skeleton
from usdfight.plan.features import ActionTable, CounterMatrix, build_action_table, counter_matrix
from usdfight.records import Fighter, JointMap, MotionLibrary

CACHE_ENTRIES = 256
"""Action tables, and as many counter matrices, a cache keeps."""
TAKE_ENTRIES = 32
"""Measured takes (and skeleton pairs retargeted between) a cache keeps: a crowd plays a few
libraries of a take or two each in every window, and a 7-minute take measures tens of MB."""


class _Recent:
    """At most ``size`` values by key, the least recently used dropped first; each value is
    kept with the objects it was made from and answers only for those very objects."""

    def __init__(self, size: int):
        self.size = size
        self._entries: OrderedDict = OrderedDict()

    def get(self, key, sources: tuple, make: Callable):
        """The value stored under ``key`` for ``sources``, else ``make()`` stored there."""
        entry = self._entries.get(key)
        if entry is not None and all(old is new for old, new in zip(entry[0], sources)):
            self._entries.move_to_end(key)
            return entry[1]
        value = make()
        self._entries[key] = (sources, value)
        self._entries.move_to_end(key)
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)
        return value


class PlannerCache:
    """Action tables, counter matrices and measured takes, kept between bouts (see module
    docstring)."""

    def __init__(self, entries: int = CACHE_ENTRIES, takes: int = TAKE_ENTRIES):
        self._tables = _Recent(entries)
        self._counters = _Recent(entries)
        self._takes = _Recent(takes)
        self._retargets = _Recent(takes)

    def action_table(self, fighter: Fighter, libraries: dict[str, MotionLibrary],
                     need_reactions: bool = True) -> ActionTable:
        """The fighter's :func:`~usdfight.plan.features.build_action_table`, measured once per
        (library, reaction library) objects.

        The table depends only on the two libraries (their keys name the sources) and on
        whether reactions are needed, so fighters sharing them share one table object (its
        ``fighter`` field names the first of them, a label only); that also keeps the counter
        matrices, cached per pair of tables, valid from one bout to the next.
        """
        own = libraries[fighter.library]
        borrowed = libraries.get(fighter.reaction_library) if fighter.reaction_library else None
        key = (fighter.library, len(own.actions), fighter.reaction_library, need_reactions)
        return self._tables.get(key, (own, borrowed),
                                lambda: build_action_table(fighter, libraries, need_reactions))

    def counter_matrix(self, attacker: ActionTable, defender: ActionTable,
                       libraries: dict[str, MotionLibrary]) -> CounterMatrix:
        """The :func:`~usdfight.plan.features.counter_matrix` between two tables, computed once
        per pair of table objects (and the defender's own library)."""
        home = libraries.get(defender.sources[0][0])
        return self._counters.get((attacker, defender), (home,),
                                  lambda: counter_matrix(attacker, defender, libraries))

    def measured_take(self, take: Clip, joints: JointMap,
                      measure: Callable[[], tuple]) -> tuple[np.ndarray, np.ndarray]:
        """What ``measure()`` returns for ``take`` with role ``joints`` (synthesis: world joint
        positions ``(F, J, 3)`` and headings ``(F,)``), measured once per take object."""
        return self._takes.get((take, joints), (), measure)

    def retarget(self, target: Skeleton, source: Skeleton,
                 measure: Callable[[], tuple]) -> tuple[np.ndarray, float]:
        """What ``measure()`` returns for a pair of skeletons (synthesis: the joint mapping and
        height ratio from ``source`` to ``target``), measured once per pair of objects."""
        return self._retargets.get((target, source), (), measure)
