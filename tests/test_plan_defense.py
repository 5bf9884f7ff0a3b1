"""Fights that defend: reaction time, anticipation, guards, blocks, dodges and misses.

Hand-made positions for each mechanism of the opponent model (``usdfight.plan.expansion``
module docstring): a defender that perceives an attack in time blocks it and one that cannot
is hit; a defense launched on anticipation blocks an attack thrown blind into it; a dodge
makes the strike reach nothing; a strike at a target that stepped away is a miss; a raised
guard stops a strike when the draw falls below its chance. Alpha-beta still equals plain
min-max searching perceived states.
"""

from __future__ import annotations

import numpy as np
import plan_fixtures as pf
import pytest
from test_plan_search import random_state

from usdfight.plan import kernels
from usdfight.plan.bout import make_context
from usdfight.plan.expansion import _GUARD, child, expand, outcome_draw
from usdfight.plan.search import Searcher, best_index, next_chooser
from usdfight.plan.state import Avatar, State, perceived


def context_with(reaction_a: float = 0.2, reaction_b: float = 0.2, depth: int = 2):
    """The fixture library on two facing fighters with the given reaction times, seconds."""
    library = pf.library()
    a = pf.fighter("/Shot/A", (-0.5, 0.0), np.pi / 2, depth=depth, reaction_time=reaction_a)
    b = pf.fighter("/Shot/B", (0.5, 0.0), -np.pi / 2, depth=depth, reaction_time=reaction_b)
    return make_context([a, b], {"boxer": library}, 600, 30.0)


def index(ctx, label: str) -> int:
    labels = np.array([a.label for a in ctx.tables[0].actions])
    return int(np.flatnonzero(labels == label)[0])


def decide_and_play(ctx, state: State, chooser: int, depth: int = 2) -> list:
    """The bout's way: search the state as ``chooser`` perceives it, play the choice in the
    true state; returns the event kinds (launch first)."""
    seen = perceived(ctx, state, chooser, ctx.styles[chooser].reaction_time)
    exp, values = Searcher(ctx, root=chooser).root_values(seen, depth, exact=True)
    choice = int(exp.candidates[best_index(exp, values)])
    played = expand(ctx, state, chooser, chooser, candidates=np.array([choice]), prune=False,
                    outcome_seed=1)
    events: list = []
    child(ctx, state, played, 0, events)
    return choice, [e[1] for e in events]


def straight_launched(ctx, ago: float, target: int = 0, distance: float = 0.75) -> Avatar:
    """B's straight launched ``ago`` seconds before time 0, ``distance`` in front of A."""
    table = ctx.tables[1]
    straight = index(ctx, "straight")
    return Avatar(0.0, distance, np.pi, straight, -ago, table.duration[straight] - ago,
                  hit=table.hit_time[straight] - ago, target=target)


def test_a_defender_that_perceives_the_attack_in_time_blocks_and_one_that_cannot_is_hit():
    # B threw the straight 0.1 s ago. A defender reacting in 0.05 s has seen it and blocks;
    # one reacting in 0.2 s still sees B's body but not the strike, and is hit.
    for reaction, expected in ((0.05, "block"), (0.2, "hit")):
        ctx = context_with(reaction_a=reaction)
        state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1),
                       straight_launched(ctx, 0.1)), ((), ()))
        assert perceived(ctx, state, 0, reaction).avatars[1].hidden == (reaction > 0.1)
        choice, kinds = decide_and_play(ctx, state, 0)
        assert expected in kinds, (reaction, ctx.tables[0].actions[choice].label, kinds)
        if expected == "block":
            assert choice == index(ctx, "block")


def test_an_unperceived_launch_is_seen_as_a_body_neither_striking_nor_defending():
    ctx = context_with()
    attacker = straight_launched(ctx, 0.1)
    state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1), attacker), ((), ()))
    seen = perceived(ctx, state, 0, 0.2).avatars[1]
    assert seen.hidden and seen.hit == np.inf and seen.target == -1
    assert (seen.x, seen.z, seen.action, seen.start, seen.end) == (
        attacker.x, attacker.z, attacker.action, attacker.start, attacker.end)
    # Perceived once the reaction time has passed, and always with perfect information.
    assert perceived(ctx, state, 0, 0.05) is state
    assert perceived(ctx, state, 0, 0.0) is state


def test_a_defense_launched_on_anticipation_blocks_an_attack_thrown_blind_into_it():
    ctx = context_with()
    block = index(ctx, "block")
    straight = index(ctx, "straight")
    # B raised its block 0.1 s ago, before A's decision minus A's reaction time: A cannot
    # know, throws the straight that lands on what it sees, and meets the block (window
    # -0.3..0.15 s of defense launch minus attack launch).
    defender = Avatar(0.0, 0.75, np.pi, block, -0.1, ctx.tables[1].duration[block] - 0.1,
                      target=0)
    state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1), defender), ((), ()))
    seen = perceived(ctx, state, 0, 0.2)
    believed = expand(ctx, seen, 0, 0, candidates=np.array([straight]))
    assert believed.own_effect[0] < 1.0
    true = expand(ctx, state, 0, 0, candidates=np.array([straight]), outcome_seed=1)
    assert not true.own_lands[0] and true.own_effect[0] == 1.0
    events: list = []
    child(ctx, state, true, 0, events)
    assert [e[1] for e in events] == ["launch", "block"]
    _, _, actor, target, action, damage, _, _, attack, effectiveness = events[1]
    assert (actor, target, action, damage) == (1, 0, block, 0.0)
    assert (attack, effectiveness) == (straight, 1.0)


def test_a_dodge_makes_the_strike_reach_nothing():
    ctx = context_with()
    hook = index(ctx, "hook")
    duck = index(ctx, "duck")
    table = ctx.tables[1]
    # B's hook is on its way (launched 0.05 s ago, seen by a defender with no delay); A
    # ducks inside the hook-duck window (-0.25..0.1 s).
    ctx = context_with(reaction_a=0.0)
    attacker = Avatar(0.0, 0.75, np.pi, hook, -0.05, table.duration[hook] - 0.05,
                      hit=table.hit_time[hook] - 0.05, target=0)
    state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1), attacker), ((), ()))
    exp = expand(ctx, state, 0, 0, candidates=np.array([duck]), outcome_seed=1)
    events: list = []
    child(ctx, state, exp, 0, events)
    assert [e[1] for e in events] == ["launch", "dodge"]
    assert events[1][2] == 0 and events[1][5] == 0.0


def test_a_strike_at_a_target_that_stepped_out_of_reach_is_a_miss():
    ctx = context_with()
    step_back = index(ctx, "stepBack")
    # B's straight is in flight at A, 0.9 m away, just in reach of A standing in guard; A
    # steps back out of it before it arrives.
    state = State((Avatar(0.0, 0.0, 0.0, 0, -0.5, 0.0, target=1),
                   straight_launched(ctx, 0.02, distance=0.9)), ((), ()))
    standing = expand(ctx, state, 0, 0, candidates=np.array([0]), outcome_seed=1).incoming[0]
    assert standing[2][0] and standing[6][0]
    exp = expand(ctx, state, 0, 0, candidates=np.array([step_back]), outcome_seed=1)
    entry = exp.incoming[0]
    assert entry[2][0] and not entry[6][0]
    events: list = []
    child(ctx, state, exp, 0, events)
    assert [e[1] for e in events] == ["launch", "miss"]
    assert events[1][2:5] == (1, 0, index(ctx, "straight"))


@pytest.mark.parametrize("draw, blocked", [(0.3, True), (0.9, False)])
def test_a_raised_guard_stops_a_strike_when_the_draw_falls_below_its_chance(draw, blocked):
    effect, damage, expected = kernels.strike_outcome(5.0, 0.0, 0.6, draw, _GUARD)
    assert expected == pytest.approx(5.0 * (1.0 - 0.7 * 0.6))
    if blocked:
        assert (effect, damage) == pytest.approx((0.7, 1.5))
    else:
        assert (effect, damage) == (0.0, 5.0)
    # A counter that applies is no matter of chance.
    assert kernels.strike_outcome(5.0, 1.0, 0.6, draw, _GUARD) == (1.0, 0.0, 0.0)


def test_guard_chance_follows_the_hands_height_below_the_head():
    full = kernels.guard_chance(0.8, 1.6, 1.5, 1.0, _GUARD)
    half = kernels.guard_chance(0.8, 1.6, 1.35, 1.0, _GUARD)
    down = kernels.guard_chance(0.8, 1.6, 1.2, 1.1, _GUARD)
    assert full == pytest.approx(0.8) and half == pytest.approx(0.4) and down == 0.0


def test_the_guard_draw_depends_only_on_the_strike():
    one = outcome_draw(7, "/Shot/A", "/Shot/B", 1.25)
    assert one == outcome_draw(7, "/Shot/A", "/Shot/B", 1.25)
    assert 0.0 <= one < 1.0
    assert len({outcome_draw(7, "/Shot/A", "/Shot/B", t / 10) for t in range(50)}) == 50


def test_alphabeta_matches_plain_minimax_with_reaction_times():
    ctx = context_with()
    rng = np.random.default_rng(17)
    hidden = differences = 0
    for trial in range(100):
        state = random_state(ctx, rng)
        depth = 2 + trial % 2
        root = next_chooser(ctx, state, 0)
        seen = perceived(ctx, state, root, 0.2)
        hidden += seen is not state
        state = seen
        plain = Searcher(ctx, root)
        exp_plain, values_plain = plain.root_values(state, depth, exact=False,
                                                    use_alphabeta=False)
        fast = Searcher(ctx, root)
        exp_fast, values_fast = fast.root_values(state, depth, exact=False)
        assert exp_plain.candidates[best_index(exp_plain, values_plain)] == \
            exp_fast.candidates[best_index(exp_fast, values_fast)]
        assert values_plain.max() == values_fast.max()
        assert fast.stats.leaves <= plain.stats.leaves
        differences += fast.stats.leaves < plain.stats.leaves
    assert hidden > 10 and differences > 50
