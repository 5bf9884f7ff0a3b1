"""The temporal-expansion search: alpha-beta against plain min-max, pruning, the critical tree."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import plan_fixtures as pf
import pytest

from usdfight.plan.bout import make_context
from usdfight.plan.expansion import child, expand
from usdfight.plan.search import Searcher, best_index, next_chooser
from usdfight.plan.state import Avatar, State
from usdfight.plan.verify import critical_leaves, tree, tree_value


@pytest.fixture(scope="module")
def context():
    """The paper's perfect-information tree (reaction time 0): these tests pin its search."""
    library = pf.library()
    a, b = pf.facing_pair(1.0, reaction_time=0.0)
    return make_context([a, b], {"boxer": library}, 600, 30.0)


def random_state(ctx, rng) -> State:
    """Two avatars at a random distance and facing, in random actions, one maybe attacking."""
    avatars = []
    distance = rng.uniform(0.5, 2.2)
    centre = rng.uniform(-1, 1, size=2)
    axis = rng.uniform(-np.pi, np.pi)
    for side in (-1, 1):
        table = ctx.tables[0]
        action = int(rng.integers(0, 11))
        x = centre[0] + side * 0.5 * distance * np.sin(axis)
        z = centre[1] + side * 0.5 * distance * np.cos(axis)
        heading = axis + (np.pi if side > 0 else 0.0) + rng.uniform(-0.4, 0.4)
        elapsed = float(rng.uniform(0.0, table.duration[action]))
        end = round(rng.uniform(0.05, 0.5), 2) if rng.random() < 0.8 else 0.2
        start = end - table.duration[action]
        hit = math.inf
        if table.kind[action] == 0 and start + table.hit_time[action] > 0.0:
            hit = start + table.hit_time[action]
        avatars.append(Avatar(x, z, heading, action, start, end, hit=hit,
                              target=1 if side < 0 else 0))
        del elapsed
    return State(tuple(avatars), ((), ()))


def test_alphabeta_matches_plain_minimax_on_200_random_positions(context):
    rng = np.random.default_rng(5)
    differences = 0
    for trial in range(200):
        state = random_state(context, rng)
        depth = 2 + trial % 2
        root = next_chooser(context, state, 0)
        plain = Searcher(context, root)
        exp_plain, values_plain = plain.root_values(state, depth, exact=False, use_alphabeta=False)
        fast = Searcher(context, root)
        exp_fast, values_fast = fast.root_values(state, depth, exact=False)
        choice_plain = best_index(exp_plain, values_plain)
        choice_fast = best_index(exp_fast, values_fast)
        assert exp_plain.candidates[choice_plain] == exp_fast.candidates[choice_fast]
        assert values_plain.max() == values_fast.max()
        assert fast.stats.leaves <= plain.stats.leaves
        differences += fast.stats.leaves < plain.stats.leaves
    assert differences > 100


def test_exact_root_values_equal_minimax_for_every_choice(context):
    rng = np.random.default_rng(11)
    for _ in range(20):
        state = random_state(context, rng)
        root = next_chooser(context, state, 0)
        _, plain = Searcher(context, root).root_values(state, 3, exact=True, use_alphabeta=False)
        _, exact = Searcher(context, root).root_values(state, 3, exact=True)
        assert np.array_equal(plain, exact)


def test_alphabeta_leaves_never_below_the_critical_tree(context):
    rng = np.random.default_rng(3)
    for _ in range(15):
        state = random_state(context, rng)
        root = next_chooser(context, state, 0)
        searcher = Searcher(context, root)
        value = searcher.alphabeta(state, 3, -math.inf, math.inf)
        whole = tree(Searcher(context, root), state, 3)
        assert value == tree_value(whole)
        assert critical_leaves(whole) <= searcher.stats.leaves


def test_attacks_out_of_reach_and_idle_defenses_are_pruned(context):
    far = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1),
                 Avatar(0.0, 3.0, np.pi, 0, -0.3, 0.2, target=0)), ((), ()))
    exp = expand(context, far, 0, 0)
    kinds = context.tables[0].kind[exp.candidates]
    assert not np.isin(kinds, [0, 1]).any()
    assert len(exp.candidates) < len(context.tables[0].successors[0])


def test_pruned_choices_are_kept_when_nothing_else_is_possible(context):
    table = context.tables[0]
    attacks_only = np.flatnonzero(table.kind == 0)
    narrow = dataclasses.replace(table, successors=[attacks_only] * table.size)
    ctx = dataclasses.replace(context, tables=[narrow, context.tables[1]])
    far = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1),
                 Avatar(0.0, 3.0, np.pi, 0, -0.3, 0.2, target=0)), ((), ()))
    exp = expand(ctx, far, 0, 0)
    assert sorted(exp.candidates) == sorted(attacks_only)


def test_hit_interrupts_the_struck_action_and_forces_one_reaction(context):
    table = context.tables[0]
    straight = int(np.flatnonzero(np.array([a.label for a in table.actions]) == "straight")[0])
    # B stands 0.75 m in front of A in a long guard; A throws the straight.
    state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1),
                   Avatar(0.0, 0.75, np.pi, 1, -0.1, 0.4, target=0)), ((), ()))
    exp = expand(context, state, 0, 0, candidates=np.array([straight]))
    assert exp.own_resolved[0] and exp.own_lands[0]
    events: list = []
    after = child(context, state, exp, 0, events)
    struck = after.avatars[1]
    assert struck.end == pytest.approx(table.hit_time[straight])
    assert context.tables[1].kind[struck.forced] == 3
    assert [e[1] for e in events] == ["launch", "hit"]
    nxt = next_chooser(context, after, 0)
    assert nxt == 1
    assert list(expand(context, after, 1, 0).candidates) == [struck.forced]


def test_defense_launched_inside_its_window_blocks_the_attack(context):
    table = context.tables[0]
    labels = np.array([a.label for a in table.actions])
    straight = int(np.flatnonzero(labels == "straight")[0])
    block = int(np.flatnonzero(labels == "block")[0])
    # B launched the straight 0.05 s ago; A, 0.75 m away, chooses now.
    attacker = Avatar(0.0, 0.75, np.pi, straight, -0.05, table.duration[straight] - 0.05,
                      hit=table.hit_time[straight] - 0.05, target=0)
    state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1), attacker), ((), ()))
    exp = expand(context, state, 0, 0)
    assert block in exp.candidates
    k = int(np.flatnonzero(exp.candidates == block)[0])
    incoming = exp.incoming[0]
    assert incoming[2][k] and not incoming[3][k] and incoming[5][k] == 1.0
    guard = int(np.flatnonzero(exp.candidates == 0)[0])
    assert incoming[3][guard]
    assert exp.value[k] > exp.value[guard]
    events: list = []
    child(context, state, exp, k, events)
    assert [e[1] for e in events] == ["launch", "block"]


def test_defense_is_kept_when_the_opponent_may_attack_inside_its_window(context):
    table = context.tables[0]
    block = int(np.flatnonzero(np.array([a.label for a in table.actions]) == "block")[0])
    # B, 0.75 m in front of A, ends its guard 0.1 s after A chooses: a straight it launches
    # then is countered by a block A launches now (window -0.3..0.15 s, defense minus attack).
    soon = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1),
                  Avatar(0.0, 0.75, np.pi, 0, -0.4, 0.1, target=0)), ((), ()))
    assert block in expand(context, soon, 0, 0).candidates
    # B only chooses again in 1 s: no attack it may launch is inside any window, nothing is
    # in flight, so defending now is idle and pruned.
    late = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1),
                  Avatar(0.0, 0.75, np.pi, 0, -0.4, 1.0, target=0)), ((), ()))
    kinds = table.kind[expand(context, late, 0, 0).candidates]
    assert not (kinds == 1).any()


def test_defender_facing_an_attack_it_cannot_beat_to_the_hit_picks_the_defense(context):
    table = context.tables[0]
    block = int(np.flatnonzero(np.array([a.label for a in table.actions]) == "block")[0])
    straight = int(np.flatnonzero(np.array([a.label for a in table.actions]) == "straight")[0])
    # B launched the straight 0.05 s ago; none of A's own attacks would land before it.
    attacker = Avatar(0.0, 0.75, np.pi, straight, -0.05, table.duration[straight] - 0.05,
                      hit=table.hit_time[straight] - 0.05, target=0)
    state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1), attacker), ((), ()))
    exp, values = Searcher(context, root=0).root_values(state, 2, exact=True)
    k = best_index(exp, values)
    assert exp.candidates[k] == block
    events: list = []
    child(context, state, exp, k, events)
    assert [e[1] for e in events] == ["launch", "block"]


def test_simultaneous_ends_let_the_root_choose_first(context):
    state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1),
                   Avatar(0.0, 1.0, np.pi, 0, -0.5, 0.0, target=0)), ((), ()))
    assert next_chooser(context, state, 0) == 0
    assert next_chooser(context, state, 1) == 1


def test_critical_tree_counts_the_knuth_moore_minimal_leaves():
    # max( min(3, 5), min(2, 9) ) = 3: prove min(3, 5) exactly (2 leaves) and min(2, 9) <= 3
    # (1 leaf).
    tree = (True, [(False, [3.0, 5.0], 3.0), (False, [2.0, 9.0], 2.0)], 3.0)
    assert critical_leaves(tree) == 3
    # A perfectly ordered uniform tree of branching b and depth 2 needs 2b - 1 leaves.
    b = 4
    children = [(False, [float(10 - i)] + [20.0] * (b - 1), float(10 - i)) for i in range(b)]
    assert critical_leaves((True, children, 10.0)) == 2 * b - 1


def test_a_fighter_reacting_to_a_hit_is_not_struck_again_until_it_recovers(context):
    table = context.tables[0]
    labels = np.array([a.label for a in table.actions])
    straight = int(np.flatnonzero(labels == "straight")[0])
    snap = int(np.flatnonzero(labels == "headSnap")[0])
    reacting = Avatar(0.0, 0.75, np.pi, snap, -0.05, 0.35, target=0, reacting=True)
    state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1), reacting), ((), ()))
    exp = expand(context, state, 0, 0, candidates=np.array([straight]))
    assert exp.own_resolved[0] and not exp.own_lands[0]
    fresh = dataclasses.replace(reacting, reacting=False)
    exp = expand(context, State((state.avatars[0], fresh), ((), ())), 0, 0,
                 candidates=np.array([straight]))
    assert exp.own_lands[0]


def test_a_killer_probe_agrees_with_the_full_expansion(context):
    rng = np.random.default_rng(11)
    checked = refused = 0
    for _ in range(60):
        state = random_state(context, rng)
        chooser = next_chooser(context, state, 0)
        if state.avatars[chooser].forced >= 0:
            continue
        full = expand(context, state, chooser, 0)
        value = dict(zip(full.candidates.tolist(), full.value.tolist()))
        successors = context.tables[chooser].successors[state.avatars[chooser].action]
        everything_kept = len(full.candidates) == len(successors)
        for action in successors:
            probe = expand(context, state, chooser, 0, candidates=np.array([action]), probe=True)
            if probe is None:
                refused += 1
                # Refused only when the choice is pruned, when its pruning depends on the
                # others (an attack), or when the node pruned all and so kept all.
                assert action not in value or context.tables[chooser].kind[action] == 0 \
                    or everything_kept
                continue
            checked += 1
            assert action in value, "a probe passed a choice the node prunes"
            assert probe.value[0] == pytest.approx(value[action], rel=1e-12, abs=1e-9)
    assert checked > 100 and refused > 10


def test_an_attack_out_of_reach_that_steps_in_is_kept(context):
    table = context.tables[0]
    straight = int(np.flatnonzero(np.array([a.label == "straight" for a in table.actions]))[0])
    hook = int(np.flatnonzero(np.array([a.label == "hook" for a in table.actions]))[0])
    lunge = table.delta.copy()
    lunge[straight] = (0.0, 0.6)
    ctx = dataclasses.replace(context, tables=[dataclasses.replace(table, delta=lunge),
                                               context.tables[1]])
    far = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1),
                 Avatar(0.0, 2.5, np.pi, 0, -0.3, 0.2, target=0)), ((), ()))
    kept = expand(ctx, far, 0, 0).candidates
    assert straight in kept and hook not in kept
    assert straight not in expand(context, far, 0, 0).candidates


def _compiled_stages():
    """The numba-compiled stages of :mod:`usdfight.plan.kernels` (their Python originals)."""
    from usdfight.plan import kernels
    return {name: getattr(kernels, name) for name in dir(kernels)
            if hasattr(getattr(kernels, name), "py_func")}


def test_compiled_expansion_equals_the_same_code_run_as_python(context, monkeypatch):
    """Compiled arithmetic must not move a last bit: a flipped tie would change the fight."""
    from usdfight.plan import kernels
    if not kernels.HAVE_NUMBA:
        pytest.skip("numba is not installed: the kernels already run as Python")
    rng = np.random.default_rng(11)
    states = [random_state(context, rng) for _ in range(200)]
    compiled = [(s, expand(context, s, next_chooser(context, s, 0), 0)) for s in states]
    with monkeypatch.context() as patch:
        for name, function in _compiled_stages().items():
            patch.setattr(kernels, name, function.py_func)
        for state, fast in compiled:
            slow = expand(context, state, fast.chooser, 0)
            for field in dataclasses.fields(fast):
                a, b = getattr(fast, field.name), getattr(slow, field.name)
                if field.name == "incoming":
                    assert len(a) == len(b)
                    for entry_a, entry_b in zip(a, b):
                        for x, y in zip(entry_a, entry_b):
                            assert np.array_equal(x, y)
                else:
                    assert np.array_equal(a, b), field.name


def test_wrap_matches_numpy_angle_wrapping_bit_for_bit():
    from usdfight.motion.rotations import wrap_angle
    from usdfight.plan import kernels
    angles = np.concatenate([np.random.default_rng(3).uniform(-20.0, 20.0, 5000),
                             np.pi * np.arange(-6, 7), [0.0, -0.0]])
    wrapped = np.array([kernels.wrap(float(a)) for a in angles])
    assert np.array_equal(wrapped, wrap_angle(angles))
    assert np.array_equal(np.signbit(wrapped), np.signbit(wrap_angle(angles)))


def test_counter_windows_merge_where_they_overlap_or_touch():
    from usdfight.plan.pruning import _merged_windows
    from usdfight.plan.state import TIME_EPS
    windows = np.array([[3.0, 4.0], [0.0, 1.0], [0.5, 2.0], [4.0 + TIME_EPS, 5.0], [1.5, 1.8]])
    starts, ends = _merged_windows(windows)
    assert np.allclose(starts, [0.0 - TIME_EPS, 3.0 - TIME_EPS])
    assert np.allclose(ends, [2.0 + TIME_EPS, 5.0 + TIME_EPS])
