"""The offense/defense table (paper section 5.4): matching, kinematic replay, fast lookup.

**Matching.** Every attack arrives somewhere in the defender's frame (its ``height`` and
``direction``); every defense protects a set of arrivals: its own height and direction plus
those its label is known to cover (:data:`PROTECTS`: a sway back beats uppercuts and hooks,
a head slip beats straights, as the paper's experts say). An attack and a defense match when
the attack's arrival is in the defense's set.

**Window.** A defense protects during ``protect = (p0, p1)`` seconds after its launch; an
attack lands ``h`` seconds after its launch. Launched at offset ``tau`` (defense launch minus
attack launch) the defense covers the hit when ``tau + p0 <= h <= tau + p1``, so the window
is ``[h - p1, h - p0]``. A row groups attacks with the same label, height and direction and
close hit times, and defenses with the same label and close protect intervals, so its window
(the intersection over its members) is never empty.

**Effectiveness.** Each automatic pair is replayed kinematically (:func:`replay_pair`): the
defender stands where the attack's effector would hit its target joint, the defense is
launched in the middle of the window, and at the hit frame the effector either misses the
target (``e = 1``), meets a defender's hand first (a block, ``e =`` :data:`BLOCK_EFFECTIVENESS`)
or hits (no row). A row's ``e`` is the smallest over its pairs. A hit's damage that still
lands is scaled by ``1 - e``.

**Lookup.** :class:`CounterTable` answers ``effectiveness(attack, defense, offset)`` for the
planner from the composed rows: where any expert row covers an (attack, defense) pair, only
expert rows count for it (they override); elsewhere the automatic rows do.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdfight.records import Action, Counter, MotionLibrary

PROTECTS = {
    "duck": ({"high"}, {"left", "right", "middle"}),
    "swayBack": ({"high"}, {"upwards", "left", "right"}),
    "slipLeft": ({"high"}, {"middle"}),
    "slipRight": ({"high"}, {"middle"}),
    "block": ({"high", "middle"}, {"middle", "left", "right"}),
    "parry": ({"high", "middle"}, {"middle"}),
}
"""Heights and directions of arrivals each defense label protects, besides its own."""
HIT_RADIUS_M = 0.09
"""An effector this close to its target joint at the hit frame lands, metres."""
BLOCK_RADIUS_M = 0.14
"""A defender's hand this close to the effector at the hit frame blocks it, metres."""
BLOCK_EFFECTIVENESS = 0.7
"""Share of the damage a block or parry removes."""
DODGE_LABELS = ("duck", "swayBack", "slipLeft", "slipRight")
"""Defense labels that move the body out of the way (a miss) rather than block."""
GROUP_SPAN_S = 0.08
"""Largest spread of hit times (or protect starts and ends) inside one row, seconds."""


@dataclass(frozen=True)
class Trajectories:
    """Per-action body-frame paths the replay needs, each ``(frames, 3)`` metres."""

    effector: dict[str, np.ndarray]
    """Attack name -> effector path in the attacker's start body frame."""
    targets: dict[str, dict[str, np.ndarray]]
    """Defense name -> {'high': head, 'middle': torso, 'low': hips, 'hands': (F, 2, 3)}."""


def protects(defense: Action, attack: Action) -> bool:
    """Whether ``defense`` covers where ``attack`` arrives (height and direction)."""
    heights, directions = PROTECTS.get(defense.label, (set(), set()))
    heights = heights | {defense.height}
    directions = directions | {defense.direction}
    return attack.height in heights and attack.direction in directions


def arrival_effectiveness(defense: Action, attack: Action) -> float:
    """Share of ``attack``'s damage ``defense`` removes when matched only by where it arrives.

    The rule for pairs no kinematic replay has judged (libraries shipped without a table, and
    attacks of another performer that this one never threw): 0 when the defense does not
    cover the arrival (:func:`protects`), 1 for a dodge (a miss), else a block's
    :data:`BLOCK_EFFECTIVENESS`.
    """
    if not protects(defense, attack):
        return 0.0
    return 1.0 if defense.label in DODGE_LABELS else BLOCK_EFFECTIVENESS


def replay_pair(attack: Action, defense: Action, trajectories: Trajectories, fps: float,
                offset_s: float) -> float:
    """Share of ``attack``'s damage removed by ``defense`` launched ``offset_s`` after it.

    The defender faces the attacker with its target joint (head, torso or hips for high,
    middle, low) at its start pose placed exactly where the effector is at the hit frame;
    returns 1.0 for a miss, :data:`BLOCK_EFFECTIVENESS` for a block, 0.0 for a hit.
    """
    effector_path = trajectories.effector[attack.name]
    hit = min(attack.hit_frame, len(effector_path) - 1)
    strike = effector_path[hit]
    targets = trajectories.targets[defense.name]
    height = attack.height if attack.height in ("high", "middle", "low") else "high"
    target_path = targets[height]
    frame = round((attack.hit_frame / fps - offset_s) * fps)
    if frame < 0 or frame >= len(target_path):
        return 0.0
    # The defender faces the attacker: its body frame is the attacker's turned by 180 degrees
    # about y, with its start target joint on the strike point.
    flip = np.array([-1.0, 1.0, -1.0])
    origin = strike - target_path[0] * flip
    target = origin + target_path[frame] * flip
    if np.linalg.norm(target - strike) > HIT_RADIUS_M:
        return 1.0
    hands = origin + targets["hands"][frame] * flip
    if np.min(np.linalg.norm(hands - strike, axis=-1)) < BLOCK_RADIUS_M:
        return BLOCK_EFFECTIVENESS
    return 0.0


def _pack(values: np.ndarray, span: float) -> list[np.ndarray]:
    """Indices of sorted ``values`` ``(N, k)`` packed greedily into groups spanning <= span."""
    order = np.lexsort(values.T[::-1]) if values.ndim > 1 else np.argsort(values, kind="stable")
    groups: list[list[int]] = []
    low = None
    for index in order:
        value = values[index]
        if groups and np.all(np.abs(value - low) <= span):
            groups[-1].append(int(index))
        else:
            groups.append([int(index)])
            low = value
    return [np.array(g) for g in groups]


def match_counters(actions: list[Action], trajectories: Trajectories,
                   fps: float) -> tuple[list[Counter], dict]:
    """Automatic offense/defense rows of a library's actions, and a report of the matching."""
    attacks = [a for a in actions if a.kind == "attack" and a.hit_frame >= 0]
    defenses = [d for d in actions if d.kind == "defense" and d.protect[1] > d.protect[0]]
    attack_groups: dict[tuple[str, str, str], list[Action]] = {}
    for attack in attacks:
        attack_groups.setdefault((attack.label, attack.height, attack.direction), []).append(attack)
    defense_groups: dict[str, list[Action]] = {}
    for defense in defenses:
        defense_groups.setdefault(defense.label, []).append(defense)
    rows: list[Counter] = []
    replayed = failed = 0
    for key in sorted(attack_groups):
        group = attack_groups[key]
        hits = np.array([a.hit_frame / fps for a in group])
        for attack_pack in _pack(hits, GROUP_SPAN_S):
            pack_attacks = [group[i] for i in attack_pack]
            for label in sorted(defense_groups):
                candidates = [d for d in defense_groups[label] if protects(d, pack_attacks[0])]
                if not candidates:
                    continue
                intervals = np.array([d.protect for d in candidates])
                for defense_pack in _pack(intervals, GROUP_SPAN_S):
                    pack_defenses = [candidates[i] for i in defense_pack]
                    lo = max(h for h in hits[attack_pack]) - min(d.protect[1] for d in pack_defenses)
                    hi = min(h for h in hits[attack_pack]) - max(d.protect[0] for d in pack_defenses)
                    if hi < lo:
                        continue
                    middle = 0.5 * (lo + hi)
                    kept_defenses = []
                    effect = 1.0
                    for defense in pack_defenses:
                        results = [replay_pair(a, defense, trajectories, fps, middle)
                                   for a in pack_attacks]
                        replayed += len(results)
                        if min(results) > 0.0:
                            kept_defenses.append(defense)
                            effect = min(effect, min(results))
                        else:
                            failed += len(results)
                    if not kept_defenses:
                        continue
                    rows.append(Counter(
                        name=f"c{len(rows):04d}",
                        attacks=tuple(a.name for a in pack_attacks),
                        defenses=tuple(d.name for d in kept_defenses),
                        window=(float(lo), float(hi)), effectiveness=float(effect),
                        source="automatic"))
    report = {"attacks": len(attacks), "defenses": len(defenses), "rows": len(rows),
              "pairs_replayed": replayed, "pairs_rejected_by_replay": failed}
    return rows, report


class CounterTable:
    """Fast ``effectiveness(attack, defense, offset)`` lookups over a library's composed rows.

    Indices are positions in ``library.actions``.
    """

    def __init__(self, library: MotionLibrary):
        index = library.action_index()
        expert_pairs: set[tuple[int, int]] = set()
        rows: dict[tuple[int, int], list[tuple[float, float, float, bool]]] = {}
        for counter in library.counters:
            expert = counter.source == "expert"
            for attack in counter.attacks:
                for defense in counter.defenses:
                    if attack not in index or defense not in index:
                        continue
                    pair = (index[attack], index[defense])
                    if expert:
                        expert_pairs.add(pair)
                    rows.setdefault(pair, []).append(
                        (counter.window[0], counter.window[1], counter.effectiveness, expert))
        self._rows = {pair: np.array([r[:3] for r in entries
                                      if r[3] or pair not in expert_pairs])
                      for pair, entries in rows.items()}
        self._rows = {pair: r for pair, r in self._rows.items() if r.size}
        self._defenses_of: dict[int, list[int]] = {}
        for attack, defense in sorted(self._rows):
            self._defenses_of.setdefault(attack, []).append(defense)

    def effectiveness(self, attack_index: int, defense_index: int, launch_offset_s: float) -> float:
        """Share of the attack's damage the defense removes at this launch offset (0 if none)."""
        rows = self._rows.get((attack_index, defense_index))
        if rows is None:
            return 0.0
        inside = (rows[:, 0] <= launch_offset_s) & (launch_offset_s <= rows[:, 1])
        return float(rows[inside, 2].max()) if inside.any() else 0.0

    def defenses_for(self, attack_index: int) -> list[int]:
        """Indices of the defenses with any row against ``attack_index``."""
        return list(self._defenses_of.get(attack_index, []))

    def window(self, attack_index: int, defense_index: int) -> tuple[float, float] | None:
        """Union bounds of the windows of the pair's rows, seconds, or ``None``."""
        rows = self._rows.get((attack_index, defense_index))
        if rows is None:
            return None
        return (float(rows[:, 0].min()), float(rows[:, 1].max()))

    def pairs(self):
        """Every (attack index, defense index, union window, largest effectiveness) with rows.

        The window is the union bounds of the pair's rows (seconds), the effectiveness the
        largest of theirs: the planner's summary of a pair (``usdfight.plan.features``).
        """
        for (attack, defense), rows in sorted(self._rows.items()):
            yield attack, defense, self.window(attack, defense), float(rows[:, 2].max())

    def __len__(self) -> int:
        return len(self._rows)
