"""Per-action features precomputed once per fighter, as arrays the search reads in bulk.

An :class:`ActionTable` holds, for every action a fighter may launch (its own library's
actions, plus the hit reactions of its reaction library when its own has none), the figures
the objective and the hit test need: duration, root displacement and turn in the start body
frame, head facing at the last frame, effector position and velocity at the hit frame, the
torso (hips to head) and hands at a few sampled instants, and the action-graph successors.
Everything is measured from the library's clips with one definition of the body frame
(:mod:`usdfight.analysis.bodyframe`), so the search and the motion synthesis agree.

Body frame: x to the performer's left, y up, z forward; a world heading ``h`` (0 faces +Z,
positive toward +X) maps body ``(x, y, z)`` to world ``(x cos h + z sin h, y, -x sin h + z cos h)``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from usdfight.analysis.bodyframe import headings, to_body_frame
from usdfight.analysis.counters import CounterTable, arrival_effectiveness
from usdfight.errors import EmptyLibrary
from usdfight.motion.rotations import quat_apply, quat_inv, quat_mul, wrap_angle, yaw_of
from usdfight.motion.skeleton import fk
from usdfight.records import Action, Counter, Fighter, MotionLibrary

TRAJECTORY_SAMPLES = 9
"""Instants sampled over each action (evenly in time, first and last frame included)."""
KIND_CODES = {"attack": 0, "defense": 1, "transition": 2, "reaction": 3, "idle": 4, "unknown": 5}
RANGE_CODES = {"short": 0, "long": 1, "none": 2}
GUARD_COVER = {("high", "middle"): 0.8, ("high", "left"): 0.6, ("high", "right"): 0.6,
               ("high", "upwards"): 0.35, ("middle", "middle"): 0.5, ("middle", "left"): 0.5,
               ("middle", "right"): 0.5, ("middle", "upwards"): 0.5}
"""Chance that a fully raised guard (gloves at the head, elbows in) stops an attack, by where
it arrives (height, direction): jabs and straights come down the middle into the gloves,
hooks round them to the temples, uppercuts up through the gap between them, body shots
meet only the elbows; low strikes and unlisted arrivals are not covered. Calibrated so that
guarded exchanges land about a third of their strikes, as CompuBox counts of professional
bouts do (``benchmarks/bench_fight_stats.py``)."""


def guard_cover(action: Action) -> float:
    """:data:`GUARD_COVER` of an attack (0 for any other action)."""
    if action.kind != "attack":
        return 0.0
    return GUARD_COVER.get((action.height, action.direction), 0.0)


@dataclass(eq=False)
class ActionTable:
    """Arrays over the ``n`` actions one fighter may launch (see module docstring for frames)."""

    fighter: str
    """Prim path of the fighter the table is for (for messages)."""
    sources: list[tuple[str, int]]
    """``n`` (library key, action index in that library)."""
    actions: list[Action]
    """``n`` the action records."""
    kind: np.ndarray
    """``(n,)`` int kind code (:data:`KIND_CODES`)."""
    range_code: np.ndarray
    """``(n,)`` int range code (:data:`RANGE_CODES`)."""
    duration: np.ndarray
    """``(n,)`` seconds from the first to the last frame."""
    delta: np.ndarray
    """``(n, 2)`` hips floor displacement (x left, z forward) in the start body frame, metres."""
    turn: np.ndarray
    """``(n,)`` heading change, radians, positive toward the left."""
    head_end: np.ndarray
    """``(n,)`` head facing at the last frame relative to the start heading, radians."""
    hit_time: np.ndarray
    """``(n,)`` seconds from launch to impact (attacks), ``inf`` otherwise."""
    effector_at_hit: np.ndarray
    """``(n, 3)`` effector position at impact in the start body frame, metres."""
    velocity_at_hit: np.ndarray
    """``(n, 3)`` effector velocity at impact in the start body frame, metres per second."""
    impact_speed: np.ndarray
    """``(n,)`` effector speed at impact, metres per second (0 for non-attacks)."""
    reach: np.ndarray
    """``(n,)`` horizontal distance of the effector at impact from the start hips, metres."""
    torso: np.ndarray
    """``(n, K, 2, 3)`` hips and head positions at :data:`TRAJECTORY_SAMPLES` instants, body frame."""
    hands: np.ndarray
    """``(n, K, 2, 3)`` left and right hand positions at the sampled instants, body frame."""
    hand_height: np.ndarray
    """``(n, K, 2)`` the hands' heights above the floor at the sampled instants, metres (the
    y of :attr:`hands`): how high a guard is held."""
    guard_cover: np.ndarray
    """``(n,)`` chance that a fully raised guard stops each attack, from where it arrives
    (:data:`GUARD_COVER`; 0 for actions that are not attacks)."""
    hips_path: np.ndarray
    """``(n, K, 2)`` hips floor position (x, z) at the sampled instants, body frame."""
    protect: np.ndarray
    """``(n, 2)`` defenses: seconds from launch during which they protect."""
    end_node: np.ndarray
    """``(n,)`` action-graph pose node each action ends in, ``-1`` when it has none."""
    successors: list[np.ndarray]
    """Per action, indices of the non-reaction actions that may follow it (graph edges)."""
    successor_set: np.ndarray
    """``(n,)`` which of the table's distinct :attr:`successors` arrays follows each action
    (actions ending in one pose node share one): what figures computed per successor array
    are cached by."""
    reactions: np.ndarray
    """Indices of the hit reactions."""
    reaction_height: np.ndarray
    """``(len(reactions),)`` 0 head, 1 body: where each reaction is hit."""
    reaction_strength: np.ndarray
    """``(len(reactions),)`` 0 light (snap, body hit), 1 heavy (stagger), 2 knockdown."""
    recoveries: np.ndarray
    """Own ``stepBack`` transitions: a light or heavy hit with no reaction of its strength
    makes the avatar step back to recover its balance (paper section 5.1)."""
    get_up: int
    """Index of a ``getUp`` action forced after a knockdown, ``-1`` when none."""
    has_attacks: bool
    """Whether any action is an attack."""
    body_scale: float = 1.0
    """The fighter's body size relative to its capture (its library's
    :attr:`~usdfight.records.MotionLibrary.body_scale`): strikes onto it must come within
    ``BODY_RADIUS`` times this of its torso axis (:mod:`usdfight.plan.state`), unitless."""

    @property
    def size(self) -> int:
        """Number of actions n."""
        return len(self.actions)


def _action_features(library: MotionLibrary, action: Action, cache: dict) -> dict:
    """Measured features of one action from its take (see :class:`ActionTable`)."""
    take = library.takes[action.take]
    key = take  # clips hash by identity
    if key not in cache:
        grot, gpos = fk(take.lrot, take.lpos, take.skeleton.parents)
        cache[key] = (grot, gpos, headings(gpos, library.joints))
    grot, gpos, heading = cache[key]
    joints = library.joints
    first, last = action.start, min(action.end, take.frame_count - 1)
    fps = take.fps
    origin = gpos[first, joints.hips]
    h0 = float(heading[first])
    floor = 0.0

    def body(points: np.ndarray) -> np.ndarray:
        shifted = np.array(points, dtype=float)
        shifted[..., 1] -= floor
        return to_body_frame(shifted, origin, h0)

    end_hips = body(gpos[last, joints.hips])
    turn = float(wrap_angle(heading[last] - h0))
    # Head facing: the body forward at the start, turned by the head's own rotation since.
    head_change = quat_mul(grot[last, joints.head], quat_inv(grot[first, joints.head]))
    forward = np.array([np.sin(h0), 0.0, np.cos(h0)])
    head_forward = quat_apply(head_change, forward)
    head_end = float(wrap_angle(yaw_of(head_forward) - h0)) if np.hypot(
        head_forward[0], head_forward[2]) > 1e-6 else turn
    samples = np.rint(np.linspace(first, last, TRAJECTORY_SAMPLES)).astype(int)
    torso = body(gpos[samples][:, [joints.hips, joints.head]])
    hands = body(gpos[samples][:, [joints.left_hand, joints.right_hand]])
    features = {"duration": (last - first) / fps, "delta": (end_hips[0], end_hips[2]), "turn": turn,
                    "head_end": head_end, "torso": torso, "hands": hands,
                    "hips_path": torso[:, 0, [0, 2]], "hit_time": np.inf,
                    "effector": np.zeros(3), "velocity": np.zeros(3), "speed": 0.0, "reach": 0.0}
    if action.kind == "attack":
        names = take.skeleton.names
        if action.effector in names:
            effectors = [names.index(action.effector)]
        else:
            effectors = [joints.left_hand, joints.right_hand, joints.left_foot, joints.right_foot]
        velocity = np.gradient(gpos[first:last + 1][:, effectors], axis=0) * fps
        if 0 <= action.hit_frame <= last - first:
            frame = action.hit_frame
            which = int(np.argmax(np.linalg.norm(velocity[frame], axis=-1)))
        else:
            speed = np.linalg.norm(velocity, axis=-1)
            frame, which = np.unravel_index(int(np.argmax(speed)), speed.shape)
        effector = body(gpos[first + frame, effectors[which]])
        world_velocity = velocity[frame, which]
        body_velocity = to_body_frame(world_velocity, np.zeros(3), h0)
        features.update(hit_time=frame / fps, effector=effector, velocity=body_velocity,
                        speed=float(np.linalg.norm(body_velocity)),
                        reach=float(np.hypot(effector[0], effector[2])))
    return features


def _graph_successors(actions: list[Action], own_count: int) -> tuple[list[np.ndarray],
                                                                     np.ndarray]:
    """Per action, the own non-reaction actions whose start node is its end node, and the
    index of that array among the distinct ones (:attr:`ActionTable.successor_set`).

    Actions without graph nodes (``-1``), and reactions borrowed from another library, may be
    followed by any non-reaction action; so may an action whose end node starts nothing.
    """
    choosable = np.array([i for i in range(own_count) if actions[i].kind != "reaction"], dtype=int)
    by_node: dict[int, list[int]] = {}
    for i in choosable:
        by_node.setdefault(actions[i].start_node, []).append(int(i))
    # One array per pose node, shared by every action ending there (the search caches by it);
    # the array of every choosable action comes last.
    arrays = {node: np.array(members, dtype=int) for node, members in by_node.items()}
    index = {node: i for i, node in enumerate(arrays)}
    successors, sets = [], []
    for i, action in enumerate(actions):
        node = action.end_node if (i < own_count and action.end_node >= 0
                                   and action.end_node in arrays) else None
        successors.append(choosable if node is None else arrays[node])
        sets.append(len(arrays) if node is None else index[node])
    return successors, np.array(sets, dtype=int)


def _reaction_classes(actions: list[Action], reactions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hit height (0 head, 1 body) and strength (0 light, 1 heavy, 2 knockdown) of each reaction."""
    height = np.array([0 if (actions[i].label == "headSnap" or actions[i].height == "high") else 1
                       for i in reactions], dtype=int)
    strength = np.array([2 if actions[i].label == "knockdown" else 1 if actions[i].label == "stagger"
                         else 0 for i in reactions], dtype=int)
    return height, strength


def build_action_table(fighter: Fighter, libraries: dict[str, MotionLibrary],
                       need_reactions: bool = True) -> ActionTable:
    """Measure every action ``fighter`` may launch into an :class:`ActionTable`.

    Hit reactions come from the fighter's reaction library when one with reactions is bound
    (``fight:reactionLibrary`` is for captures without real reactions, such as shadow boxing,
    whose few segments labelled as reactions are then not used as such), else from its own
    library; with neither, :class:`EmptyLibrary` names the fighter (unless ``need_reactions``
    is false, as in a chase, where nobody is struck).
    """
    own = libraries[fighter.library]
    sources = [(fighter.library, i) for i in range(len(own.actions))]
    actions = list(own.actions)
    own_count = len(actions)
    borrowed = libraries.get(fighter.reaction_library) \
        if fighter.reaction_library and fighter.reaction_library != fighter.library else None
    if borrowed is not None and not any(a.kind == "reaction" for a in borrowed.actions):
        borrowed = None
    if borrowed is not None or not any(a.kind == "reaction" and a.label != "getUp"
                                       for a in own.actions):
        if borrowed is None and need_reactions:
            raise EmptyLibrary(
                f"{fighter.path}: library {fighter.library!r} has no hit reactions and no "
                "reaction library with reactions is bound; bind one with "
                "fight:reactionLibrary on its FightAvatarAPI")
        for i, action in enumerate(borrowed.actions if borrowed is not None else ()):
            if action.kind == "reaction":
                sources.append((fighter.reaction_library, i))
                actions.append(action)
    if not any(a.kind != "reaction" for a in actions[:own_count]):
        raise EmptyLibrary(f"{fighter.path}: library {fighter.library!r} has no action to "
                           "choose (only reactions); ingest a take with fighting moves")
    successors, successor_set = _graph_successors(actions, own_count)
    cache: dict = {}
    feats = [_action_features(libraries[key], libraries[key].actions[i], cache)
             for key, i in sources]
    reactions = np.array([i for i, a in enumerate(actions) if a.kind == "reaction"
                          and a.label != "getUp" and (borrowed is None or i >= own_count)],
                         dtype=int)
    reaction_height, reaction_strength = _reaction_classes(actions, reactions)
    get_up = next((i for i, a in enumerate(actions) if a.label == "getUp"), -1)
    return ActionTable(
        fighter=fighter.path, sources=sources, actions=actions,
        kind=np.array([KIND_CODES.get(a.kind, 5) for a in actions], dtype=int),
        range_code=np.array([RANGE_CODES.get(a.range, 2) for a in actions], dtype=int),
        duration=np.array([max(f["duration"], 1e-3) for f in feats]),
        delta=np.array([f["delta"] for f in feats], dtype=float).reshape(-1, 2),
        turn=np.array([f["turn"] for f in feats]),
        head_end=np.array([f["head_end"] for f in feats]),
        hit_time=np.array([f["hit_time"] for f in feats]),
        effector_at_hit=np.array([f["effector"] for f in feats]),
        velocity_at_hit=np.array([f["velocity"] for f in feats]),
        impact_speed=np.array([f["speed"] for f in feats]),
        reach=np.array([f["reach"] for f in feats]),
        end_node=np.array([a.end_node for a in actions], dtype=int),
        torso=np.array([f["torso"] for f in feats]),
        hands=np.array([f["hands"] for f in feats]),
        hand_height=np.ascontiguousarray(np.array([f["hands"] for f in feats])[..., 1]),
        guard_cover=np.array([guard_cover(a) for a in actions]),
        hips_path=np.array([f["hips_path"] for f in feats]),
        protect=np.array([a.protect for a in actions], dtype=float).reshape(-1, 2),
        successors=successors, successor_set=successor_set,
        reactions=reactions, reaction_height=reaction_height,
        reaction_strength=reaction_strength, get_up=get_up,
        recoveries=np.array([i for i in range(own_count) if actions[i].label == "stepBack"],
                            dtype=int),
        has_attacks=bool(any(a.kind == "attack" for a in actions)),
        body_scale=float(own.body_scale))


@dataclass(eq=False)
class CounterMatrix:
    """Composed offense/defense table between one attacker's and one defender's actions."""

    effectiveness: np.ndarray
    """``(n_attacker, n_defender)`` share of damage removed, 0 where no row applies."""
    window: np.ndarray
    """``(n_attacker, n_defender, 2)`` defense launch minus attack launch, seconds."""


def _automatic_rows(table: ActionTable) -> list[Counter]:
    """Counter rows for libraries shipped without a table: every defense against every attack
    arriving where it protects, as :func:`usdfight.analysis.counters.arrival_effectiveness`
    rules (the same rule as for attacks of another performer, below)."""
    rows = []
    for d, defense in enumerate(table.actions):
        lo, hi = table.protect[d]
        if defense.kind != "defense" or hi <= lo:
            continue
        for a, attack in enumerate(table.actions):
            effect = arrival_effectiveness(defense, attack) if attack.kind == "attack" else 0.0
            if effect > 0.0:
                hit = table.hit_time[a]
                rows.append(Counter(name=f"auto_{attack.name}_{defense.name}",
                                    attacks=(attack.name,), defenses=(defense.name,),
                                    window=(hit - hi, hit - lo), effectiveness=effect))
    return rows


def counter_matrix(attacker: ActionTable, defender: ActionTable,
                   libraries: dict[str, MotionLibrary]) -> CounterMatrix:
    """The defender library's composed counter table as a matrix over the two fighters' actions.

    The pairs come from :class:`usdfight.analysis.counters.CounterTable` over the defender's
    library (expert rows override automatic ones there), or from rows matched by where each
    attack arrives when the library was shipped without a table. A row names attacks of the
    defender's library; an attacker's action from another library stands for every such
    attack with its label, height and direction. A window is defense launch minus attack
    launch, so it moves with the hit: an attack that lands ``dt`` seconds later than the one
    a row names gets the row's window shifted by ``dt``. Several rows on one pair keep the
    largest effectiveness over the union of their windows. An attack of another library
    with no counterpart in the defender's (no attack of its label, height and direction) is
    matched to the defenses that cover where it arrives, as the automatic rows are.
    """
    home = defender.sources[0][0]
    library = libraries[home]
    if not library.counters:
        library = replace(library, counters=_automatic_rows(defender))
    table = CounterTable(library)
    # Own actions come first in the defender's table, at their library indices.
    by_attack: dict[int, list[tuple[int, tuple[float, float], float]]] = {}
    for attack, defense, window, effect in table.pairs():
        by_attack.setdefault(attack, []).append((defense, window, effect))
    by_signature: dict[tuple, list[int]] = {}
    for index, action in enumerate(library.actions):
        if action.kind == "attack":
            by_signature.setdefault((action.label, action.height, action.direction), []).append(index)
    eff = np.zeros((attacker.size, defender.size))
    window = np.zeros((attacker.size, defender.size, 2))
    defenses = [d for d in range(len(library.actions)) if defender.actions[d].kind == "defense"
                and defender.protect[d, 1] > defender.protect[d, 0]]
    for a, (key, source_index) in enumerate(attacker.sources):
        attack = attacker.actions[a]
        if attack.kind != "attack":
            continue
        named = [source_index] if key == home else by_signature.get(
            (attack.label, attack.height, attack.direction), [])
        if key != home and not named:
            # An attack this performer never threw: matched by where it arrives (the paper's
            # initial height-and-direction matching), its window from its own hit time.
            for d in defenses:
                effect = arrival_effectiveness(defender.actions[d], attack)
                if effect > 0.0:
                    lo, hi = defender.protect[d]
                    window[a, d] = (attacker.hit_time[a] - hi, attacker.hit_time[a] - lo)
                    eff[a, d] = effect
            continue
        for h in named:
            shift = float(attacker.hit_time[a] - defender.hit_time[h]) if key != home else 0.0
            for d, (lo, hi), effect in by_attack.get(h, []):
                lo, hi = lo + shift, hi + shift
                if eff[a, d] > 0.0:
                    lo, hi = min(lo, window[a, d, 0]), max(hi, window[a, d, 1])
                window[a, d] = (lo, hi)
                eff[a, d] = max(eff[a, d], effect)
    return CounterMatrix(effectiveness=eff, window=window)
