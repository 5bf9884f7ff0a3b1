"""Per-candidate loops of :func:`usdfight.plan.expansion.expand`, compiled with numba when present.

An expansion evaluates a few hundred candidate actions, each in a few dozen floating-point
operations; written as numpy over arrays that is about a hundred tiny array operations per
node, so the search paid numpy's per-call overhead, not arithmetic
(``benchmarks/bench_plan.py``). Here each stage of an expansion is one loop over the
candidates, compiled by numba (``cache=True``); without numba the same code runs as Python,
identically but far slower.

Identical results, not merely close ones: a fight is decided by comparisons between edge
values, so a last-bit difference can flip a tie and change the fight. Every expression
therefore keeps the operation order of the numpy formulation it replaced (no ``fastmath``,
no fused multiply-adds): ``x * cos + z * sin`` for a yaw, ``(a0 * b0 + a2 * b2) + a1 * b1``
for a 3-vector dot product (numpy's ``einsum`` order), a float ``%`` (fmod with numpy's sign rule)
for angle wrapping, libm's ``sin``, ``cos``, ``atan2`` and ``hypot`` (what numpy calls;
``np.hypot``, not ``math.hypot``, which Python computes its own way).
``tests/test_plan_search.py`` pins the compiled expansion against the same code run as
Python.
"""

from __future__ import annotations

import math

import numpy as np

from usdfight.jit import HAVE_NUMBA, njit  # noqa: F401 (HAVE_NUMBA: is this module compiled)

SAMPLES = 9
"""Sampled instants per action (``usdfight.plan.state.K``)."""
ATTACK_KIND = 0
"""Kind code of an attack (``usdfight.plan.features.KIND_CODES``)."""
DEFENSE_KIND = 1
"""Kind code of a defense."""
REACTION_KIND = 3
"""Kind code of a hit reaction."""

# Rows of the ``(8, m)`` candidate geometry returned by :func:`launch` (one array, not eight:
# handing an array back to Python costs about a microsecond, as much as the whole loop).
AIM, HEADING, END_X, END_Z, OPP_X, OPP_Z, DURATION, REACH_GAP = range(8)


@njit(cache=True)
def wrap(angle):
    """``angle`` wrapped into [-pi, pi) radians (a float ``%`` is fmod with numpy's sign rule)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _sample_index(time, start, end, duration):
    """Sample index of an action at ``time``: share played (clamped to its cut end) times 8."""
    frac = min(max((min(time, end) - start) / duration, 0.0), 1.0)
    return int(np.rint(frac * (SAMPLES - 1)))


@njit(cache=True)
def _segment_distance(px, py, pz, ax, ay, az, bx, by, bz):
    """Distance from point p to segment a-b, metres (``state.segment_distance`` order)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    t = ((apx * abx + apz * abz) + apy * aby) / max((abx * abx + abz * abz) + aby * aby, 1e-12)
    t = min(max(t, 0.0), 1.0)
    ox, oy, oz = apx - t * abx, apy - t * aby, apz - t * abz
    return math.sqrt((ox * ox + oz * oz) + oy * oy)


@njit(cache=True)
def avatar_samples(hips_path, torso, x, z, heading):
    """World hips ``(2, K)`` (x and z rows) and hips-and-head ``(K, 2, 3)`` of an action.

    ``hips_path`` ``(K, 2)`` and ``torso`` ``(K, 2, 3)`` are the action's body-frame samples,
    launched at ``(x, z)`` with ``heading`` (radians).
    """
    cos, sin = math.cos(heading), math.sin(heading)
    hips = np.empty((2, SAMPLES))
    world = np.empty((SAMPLES, 2, 3))
    for k in range(SAMPLES):
        hips[0, k] = x + (hips_path[k, 0] * cos + hips_path[k, 1] * sin)
        hips[1, k] = z + (-hips_path[k, 0] * sin + hips_path[k, 1] * cos)
        for j in range(2):
            world[k, j, 0] = x + (torso[k, j, 0] * cos + torso[k, j, 2] * sin)
            world[k, j, 1] = torso[k, j, 1]
            world[k, j, 2] = z + (-torso[k, j, 0] * sin + torso[k, j, 2] * cos)
    return hips, world


@njit(cache=True)
def launch(cand, kind, hit_time, effector, bearing, delta, duration, t, x0, z0, h0,
           striking_allowed, opp_hips, opp_torso, opp_start, opp_end, opp_duration, aim_max):
    """Aim, heading, end point and the opponent's position at each candidate's end.

    ``opp_hips`` ``(2, K)`` and ``opp_torso`` ``(K, 2, 3)`` are the opponent's sampled world
    hips and hips-and-head (:func:`avatar_samples`). An attack is turned about the launch
    point (at most ``aim_max``) so its effector's ``bearing`` (``atan2`` of its body-frame
    x and z at impact) points at the opponent at the hit time. Returns the ``(8, m)`` geometry (rows :data:`AIM` to :data:`REACH_GAP`: aim and
    launch heading, radians; end point and the opponent there, metres; duration, seconds;
    distance from the effector at the hit time to the opponent's body axis, ``inf`` when
    the candidate does not strike, metres) and ``(m,)`` whether each candidate strikes.
    """
    m = len(cand)
    geo = np.empty((8, m))
    striking = np.zeros(m, dtype=np.bool_)
    plain = h0 + 0.0
    plain_cos, plain_sin = math.cos(plain), math.sin(plain)
    for i in range(m):
        a = cand[i]
        geo[DURATION, i] = duration[a]
        geo[AIM, i] = 0.0
        geo[REACH_GAP, i] = np.inf
        if striking_allowed and kind[a] == ATTACK_KIND:
            striking[i] = True
            k = _sample_index(t + hit_time[a], opp_start, opp_end, opp_duration)
            wanted = math.atan2(opp_hips[0, k] - x0, opp_hips[1, k] - z0) - (h0 + bearing[a])
            geo[AIM, i] = min(max(wrap(wanted), -aim_max), aim_max)
            heading = h0 + geo[AIM, i]
            cos, sin = math.cos(heading), math.sin(heading)
            fx = x0 + (effector[a, 0] * cos + effector[a, 2] * sin)
            fz = z0 + (-effector[a, 0] * sin + effector[a, 2] * cos)
            geo[REACH_GAP, i] = _segment_distance(
                fx, effector[a, 1], fz, opp_torso[k, 0, 0], opp_torso[k, 0, 1],
                opp_torso[k, 0, 2], opp_torso[k, 1, 0], opp_torso[k, 1, 1], opp_torso[k, 1, 2])
        else:
            heading, cos, sin = plain, plain_cos, plain_sin
        geo[HEADING, i] = heading
        geo[END_X, i] = x0 + (delta[a, 0] * cos + delta[a, 1] * sin)
        geo[END_Z, i] = z0 + (-delta[a, 0] * sin + delta[a, 1] * cos)
        k = _sample_index(t + geo[DURATION, i], opp_start, opp_end, opp_duration)
        geo[OPP_X, i] = opp_hips[0, k]
        geo[OPP_Z, i] = opp_hips[1, k]
    return geo, striking


@njit(cache=True)
def out_of_reach(cand, end_node, current_node, x0, z0, geo, striking, body_radius, slack,
                 approach, keep):
    """Clear in ``keep`` the attacks out of reach; return how many were flagged before and
    after the graph rule.

    A striking attack is out of reach when its effector misses the body by more than
    ``slack`` (its :data:`REACH_GAP` less ``body_radius``) and it is no step-in (it does not
    end ``approach`` closer to the opponent than it started). When nothing else leaves the
    current pose node (``current_node``, ``-1``: no node), the flagged attacks that do leave
    it are kept: they are the way on.
    """
    m = len(cand)
    far = np.zeros(m, dtype=np.bool_)
    count = 0
    for i in range(m):
        if striking[i] and geo[REACH_GAP, i] - body_radius > slack:
            closing = np.hypot(geo[OPP_X, i] - x0, geo[OPP_Z, i] - z0) - np.hypot(
                geo[OPP_X, i] - geo[END_X, i], geo[OPP_Z, i] - geo[END_Z, i])
            if not closing >= approach:
                far[i] = True
                count += 1
    flagged = count
    if count and current_node >= 0:
        leaves = False
        for i in range(m):
            if not far[i]:
                node = end_node[cand[i]]
                if node != current_node or node < 0:
                    leaves = True
                    break
        if not leaves:
            for i in range(m):
                if far[i] and end_node[cand[i]] != current_node:
                    far[i] = False
                    count -= 1
    for i in range(m):
        if far[i]:
            keep[i] = False
    return flagged, count


@njit(cache=True)
def defenses(cand, kind):
    """``(m,)`` which candidates are defenses, and how many."""
    m = len(cand)
    defending = np.zeros(m, dtype=np.bool_)
    count = 0
    for i in range(m):
        if kind[cand[i]] == DEFENSE_KIND:
            defending[i] = True
            count += 1
    return defending, count


@njit(cache=True)
def clear_countering(cand, idle, lo, hi, offset):
    """Clear in ``idle`` the defenses whose launch ``offset`` (seconds) is in a window.

    ``lo, hi`` ``(n_defender, k)`` are per defender action the windows in which it counters
    an attack the opponent may launch.
    """
    for i in range(len(cand)):
        if idle[i]:
            a = cand[i]
            for j in range(lo.shape[1]):
                if lo[a, j] <= offset <= hi[a, j]:
                    idle[i] = False
                    break


@njit(cache=True)
def clear_idle(idle, keep):
    """Clear in ``keep`` the ``idle`` candidates; return how many were idle."""
    count = 0
    for i in range(len(idle)):
        if idle[i]:
            keep[i] = False
            count += 1
    return count


@njit(cache=True)
def penetrating(cand, tested, hips_path, extent, geo, t, x0, z0, samples, opp_hips, first,
                opp_start, opp_end, opp_duration, threshold, close):
    """Mark in ``close`` the tested candidates whose hips come within ``threshold`` of the
    opponent's at one of the ``samples`` instants (opponent's hips ``opp_hips`` ``(2, K)``
    where its known motion puts it, from sample ``first`` on).

    A candidate whose hips never get farther than ``extent`` from the launch point than the
    opponent's nearest remaining sample, less the threshold, cannot come close: skipped.
    """
    nearest = np.inf
    for k in range(first, SAMPLES):
        nearest = min(nearest, np.hypot(opp_hips[0, k] - x0, opp_hips[1, k] - z0))
    for i in range(len(cand)):
        a = cand[i]
        if not tested[i] or not extent[a] > nearest - threshold:
            continue
        cos, sin = math.cos(geo[HEADING, i]), math.sin(geo[HEADING, i])
        for s in samples:
            time = t + geo[DURATION, i] * (s / (SAMPLES - 1))
            bx = hips_path[a, s, 0] * cos + hips_path[a, s, 1] * sin
            bz = -hips_path[a, s, 0] * sin + hips_path[a, s, 1] * cos
            k = _sample_index(time, opp_start, opp_end, opp_duration)
            if np.hypot(x0 + bx - opp_hips[0, k], z0 + bz - opp_hips[1, k]) < threshold:
                close[i] = True
                break


@njit(cache=True)
def objective(cand, geo, head_end, turn, w_theta, w_r, r_d, w_orient, theta_d, w_l,
              checkpoint, root_uses, extra_uses, w_dur, w_rep, sign):
    """``(m,)`` the chooser's edge value before damage: ``sign * J``.

    ``J = -location cost - w_dur * duration - w_rep * uses`` (see
    :func:`usdfight.plan.objective.location_cost`, whose arithmetic this follows term for
    term; ``checkpoint`` is ``(x, z)`` or empty; uses are the root's counts plus the uses
    inside the tree, ``extra_uses``).
    """
    m = len(cand)
    value = np.empty(m)
    for i in range(m):
        a = cand[i]
        rel_x = geo[END_X, i] - geo[OPP_X, i]
        rel_z = geo[END_Z, i] - geo[OPP_Z, i]
        distance = np.hypot(rel_x, rel_z)
        angle = wrap(math.atan2(-rel_x, -rel_z) - (geo[HEADING, i] + head_end[a]))
        error = distance - r_d
        cost = w_theta * (angle * angle) + w_r * (error * error)
        if w_orient != 0.0:
            off = wrap((geo[HEADING, i] + turn[a]) - theta_d)
            cost = cost + w_orient * (off * off)
        if w_l != 0.0 and len(checkpoint):
            cx = geo[END_X, i] - checkpoint[0]
            cz = geo[END_Z, i] - checkpoint[1]
            cost = cost + w_l * (cx * cx + cz * cz)
        uses = float(root_uses[a])
        if len(extra_uses):
            count = 0
            for used in extra_uses:
                count += used == a
            uses = uses + count
        value[i] = sign * ((-cost - w_dur * geo[DURATION, i]) - w_rep * uses)
    return value


@njit(cache=True)
def guard_share(kind, guard):
    """Share of its guard a fighter holds in an action of ``kind``: none in a hit reaction (it
    covers up instead), ``guard[4]`` while it attacks (one hand is busy), else all of it.

    ``guard`` is the six guard constants of :mod:`usdfight.plan.expansion` in this order:
    effectiveness, full gap (m), no gap (m), landing limit, share held while attacking,
    cover-up effectiveness.
    """
    if kind == REACTION_KIND:
        return 0.0
    return guard[4] if kind == ATTACK_KIND else 1.0


@njit(cache=True)
def guard_chance(cover, head_y, hand_a_y, hand_b_y, guard):
    """Chance that a raised guard stops a strike whose line it covers with chance ``cover``.

    With the higher hand at most ``guard[1]`` metres below the head joint the guard is fully
    up (the chance is ``cover``), from ``guard[2]`` down it is down (0), linear between
    (``guard``: see :func:`guard_share`).
    """
    gap = head_y - max(hand_a_y, hand_b_y)
    return cover * min(max((guard[2] - gap) / (guard[2] - guard[1]), 0.0), 1.0)


@njit(cache=True)
def strike_outcome(speed, counter, chance, draw, guard):
    """Effectiveness applied and damage of a strike, and its expected damage, m/s.

    ``counter`` is the effectiveness of a counter that applies (0 when none); without one
    the guard stops the strike when ``draw`` (uniform in [0, 1)) falls below its ``chance``,
    taking off ``guard[0]``. The expected damage weighs both guard outcomes by the chance.
    """
    if counter > 0.0:
        damage = speed * (1.0 - counter)
        return counter, damage, damage
    expected = speed * (1.0 - guard[0] * chance)
    if draw < chance:
        return guard[0], speed * (1.0 - guard[0]), expected
    return 0.0, speed, expected


@njit(cache=True)
def own_hits(cand, geo, striking, t, x0, z0, hit_time, effector, impact_speed, opp_torso,
             opp_start, opp_end, opp_duration, opp_reacting, opp_covered_until, resolve,
             effectiveness, window, opp_action, countered, body_radius, time_eps, cover,
             opp_hand_y, opp_guard, guard, draw):
    """The chooser's attacks against the target's known action.

    An impact before the target's action ends is resolved on this edge (when ``resolve``):
    it touches when the effector is within ``body_radius`` of the target's body axis, and a
    counter (``countered``: the target is in a defense with a counter matrix row) launched
    inside its window applies its effectiveness ``e``; without one, the target's raised
    guard stops the strike with the chance :func:`guard_chance` gives its line's ``cover``
    and the hands' heights ``opp_hand_y`` ``(K, 2)``, times ``opp_guard`` (the target's
    :func:`guard_share`), decided by ``draw``
    (:func:`strike_outcome`). A target in a hit reaction (``opp_reacting``), or just out of
    one (before ``opp_covered_until``), covers up: the strike is blocked with ``guard[5]``
    and never starts another reaction. Only ``1 - e``
    of the damage goes through; a touching strike lands when ``e`` is below ``guard[3]``
    (the rest is a block or a dodge, without a hit reaction).
    Returns ``(4, m)`` impact time (``inf``: none), damage (m/s, 0 when it reaches nothing),
    the effectiveness applied and the expected damage, and ``(3, m)`` resolved, lands and
    touches.
    """
    m = len(cand)
    out = np.zeros((4, m))
    flags = np.zeros((3, m), dtype=np.bool_)
    offset = opp_start - t
    for i in range(m):
        a = cand[i]
        out[0, i] = np.inf
        if not striking[i]:
            continue
        out[0, i] = t + hit_time[a]
        flags[0, i] = out[0, i] < opp_end - time_eps
        if not flags[0, i] or not resolve:
            continue
        cos, sin = math.cos(geo[HEADING, i]), math.sin(geo[HEADING, i])
        fx = x0 + (effector[a, 0] * cos + effector[a, 2] * sin)
        fz = z0 + (-effector[a, 0] * sin + effector[a, 2] * cos)
        k = _sample_index(out[0, i], opp_start, opp_end, opp_duration)
        touches = _segment_distance(fx, effector[a, 1], fz, opp_torso[k, 0, 0],
                                    opp_torso[k, 0, 1], opp_torso[k, 0, 2], opp_torso[k, 1, 0],
                                    opp_torso[k, 1, 1], opp_torso[k, 1, 2]) <= body_radius
        counter = 0.0
        if countered and window[a, opp_action, 0] <= offset <= window[a, opp_action, 1]:
            counter = effectiveness[a, opp_action]
        if opp_reacting or out[0, i] < opp_covered_until:
            counter = max(counter, guard[5])
        chance = 0.0
        if cover[a] > 0.0 and opp_guard > 0.0:
            chance = opp_guard * guard_chance(cover[a], opp_torso[k, 1, 1], opp_hand_y[k, 0],
                                              opp_hand_y[k, 1], guard)
        effect, strength, expected = strike_outcome(impact_speed[a], counter, chance, draw, guard)
        out[2, i] = effect
        flags[2, i] = touches
        if touches:
            out[1, i] = strength
            out[3, i] = expected
            flags[1, i] = effect < guard[3] and strength > 1e-9
    return out, flags


@njit(cache=True)
def incoming_hit(cand, geo, t, x0, z0, torso, fist, hit_t, resolve, can_be_hit, covered_until,
                 effectiveness, window, attacker_action, countered, offset, impact, body_radius,
                 time_eps, cover, hand_y, kind, guard, draw):
    """An enemy's pending attack (impact at ``hit_t``, effector at ``fist`` ``(3,)``) against
    each candidate: resolved when the impact comes before the candidate ends, touching the
    candidate's body axis at that instant, countered by a candidate launched at ``offset``
    (defense launch minus attack launch) inside its window, or meeting the raised guard of
    a candidate (its :func:`guard_share` by ``kind``; hands' heights ``hand_y``
    ``(n, K, 2)``, the strike line's ``cover``, decided by ``draw``), as in
    :func:`own_hits`; a chooser about to react (``can_be_hit`` false) or just out of a
    reaction (the strike arrives before ``covered_until``) covers up.
    Returns ``(3, m)`` damage (m/s), the effectiveness applied and the expected damage, and
    ``(3, m)`` resolved, lands and touches.
    """
    m = len(cand)
    out = np.zeros((3, m))
    flags = np.zeros((3, m), dtype=np.bool_)
    for i in range(m):
        a = cand[i]
        dur = geo[DURATION, i]
        flags[0, i] = hit_t < (t + dur) - time_eps
        if not flags[0, i] or not resolve:
            continue
        k = int(np.rint(min(max((hit_t - t) / dur, 0.0), 1.0) * (SAMPLES - 1)))
        cos, sin = math.cos(geo[HEADING, i]), math.sin(geo[HEADING, i])
        hx = x0 + (torso[a, k, 0, 0] * cos + torso[a, k, 0, 2] * sin)
        hz = z0 + (-torso[a, k, 0, 0] * sin + torso[a, k, 0, 2] * cos)
        tx = x0 + (torso[a, k, 1, 0] * cos + torso[a, k, 1, 2] * sin)
        tz = z0 + (-torso[a, k, 1, 0] * sin + torso[a, k, 1, 2] * cos)
        touches = _segment_distance(fist[0], fist[1], fist[2], hx, torso[a, k, 0, 1], hz,
                                    tx, torso[a, k, 1, 1], tz) <= body_radius
        counter = 0.0
        if countered and window[attacker_action, a, 0] <= offset <= window[attacker_action, a, 1]:
            counter = effectiveness[attacker_action, a]
        if not can_be_hit or hit_t < covered_until:
            counter = max(counter, guard[5])
        chance = 0.0
        share = guard_share(kind[a], guard)
        if cover > 0.0 and share > 0.0:
            chance = share * guard_chance(cover, torso[a, k, 1, 1], hand_y[a, k, 0],
                                          hand_y[a, k, 1], guard)
        effect, strength, expected = strike_outcome(impact, counter, chance, draw, guard)
        out[1, i] = effect
        flags[2, i] = touches
        if touches:
            out[0, i] = strength
            out[2, i] = expected
            flags[1, i] = effect < guard[3] and strength > 1e-9
    return out, flags


@njit(cache=True)
def add_damage_given(value, cand, range_code, short_code, given_short, given_long, sign, taken,
                     damage):
    """Add to ``value`` (in place) the damage terms of the chooser's landed attacks.

    ``(sign * w_D+ - taken) * damage`` where ``w_D+`` is ``given_short`` for short-range
    attacks (``range_code == short_code``), else ``given_long``, and ``taken`` is the
    target's weight of damage received with its team sign.
    """
    for i in range(len(cand)):
        given = given_short if range_code[cand[i]] == short_code else given_long
        value[i] = value[i] + (sign * given - taken) * damage[i]
