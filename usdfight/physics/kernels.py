"""The per-frame particle loop of :mod:`usdfight.physics.solver`, compiled with numba when present.

Constraint relaxation is Gauss-Seidel (each constraint sees its predecessors' corrections),
which is what makes a handful of passes converge, and is inherently sequential: numpy would
pay its per-call overhead on every one of a frame's few hundred tiny constraints, so this
loop is written once as plain Python over arrays and compiled by numba (``cache=True``).
Without numba the same code runs as Python, identically but far slower.
"""

from __future__ import annotations

import math

import numpy as np

from usdfight.jit import HAVE_NUMBA, njit  # noqa: F401 (HAVE_NUMBA: is this module compiled)

SEPARATION_PASSES = 4
"""Passes over the core capsule pairs when whole fighters are shifted apart each frame."""


@njit(cache=True)
def _closest_params(p0, p1, q0, q1):
    """Closest-point parameters (s, t) of segments p0-p1 and q0-q1 (Ericson 5.1.9)."""
    # Scalars, not array temporaries: this runs for every contact pair in every pass.
    d1x, d1y, d1z = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    d2x, d2y, d2z = q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]
    rx, ry, rz = p0[0] - q0[0], p0[1] - q0[1], p0[2] - q0[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-12
    if a <= eps and e <= eps:
        return 0.0, 0.0
    if a <= eps:
        return 0.0, min(max(f / e, 0.0), 1.0)
    c = d1x * rx + d1y * ry + d1z * rz
    if e <= eps:
        return min(max(-c / a, 0.0), 1.0), 0.0
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denom = a * e - b * b
    s = 0.0
    if denom > eps * a * e:
        s = min(max((b * f - c * e) / denom, 0.0), 1.0)
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t = 1.0
        s = min(max((b - c) / a, 0.0), 1.0)
    return s, t


@njit(cache=True)
def _centre_direction(a0, a1, b0, b1):
    """Unit vector from the centre of segment b0-b1 to that of a0-a1 (+X if they coincide)."""
    dx = 0.5 * (a0[0] + a1[0] - b0[0] - b1[0])
    dy = 0.5 * (a0[1] + a1[1] - b0[1] - b1[1])
    dz = 0.5 * (a0[2] + a1[2] - b0[2] - b1[2])
    norm = math.sqrt(dx * dx + dy * dy + dz * dz)
    if norm < 1e-9:
        return 1.0, 0.0, 0.0
    return dx / norm, dy / norm, dz / norm


@njit(cache=True, inline="always")
def _capsule_gap(x, ia, ib, ta_i, tb_i, ja, jb, ta_j, tb_j, a0, a1, b0, b1):
    """Closest points of two capsule axes at positions ``x`` ``(P, 3)``.

    The first axis runs from ``ta_i`` to ``tb_i`` along the line from particle ``ia`` to
    ``ib``, the second likewise. Fills ``a0``/``a1`` and ``b0``/``b1`` ``(3,)`` with the two
    axes' ends and returns ``(nx, ny, nz, distance, s, t)``: the vector from the closest
    point on the second axis to that on the first (not normalised), its length, and the
    closest points' parameters along each axis. Inlined: it runs for every contact pair in
    every pass.
    """
    for c in range(3):
        along = x[ib, c] - x[ia, c]
        a0[c] = x[ia, c] + ta_i * along
        a1[c] = x[ia, c] + tb_i * along
        along = x[jb, c] - x[ja, c]
        b0[c] = x[ja, c] + ta_j * along
        b1[c] = x[ja, c] + tb_j * along
    s, t = _closest_params(a0, a1, b0, b1)
    nx = a0[0] + s * (a1[0] - a0[0]) - b0[0] - t * (b1[0] - b0[0])
    ny = a0[1] + s * (a1[1] - a0[1]) - b0[1] - t * (b1[1] - b0[1])
    nz = a0[2] + s * (a1[2] - a0[2]) - b0[2] - t * (b1[2] - b0[2])
    distance = math.sqrt(nx * nx + ny * ny + nz * nz)
    return nx, ny, nz, distance, s, t


@njit(cache=True, inline="always")
def _line_params(seg_a, seg_b, seg_ta, seg_tb, si, sj, s, t):
    """Parameters on each capsule's joint_a -> joint_b line of axis points ``s`` and ``t``
    (0 for a sphere)."""
    u = seg_ta[si] + s * (seg_tb[si] - seg_ta[si])
    v = seg_ta[sj] + t * (seg_tb[sj] - seg_ta[sj])
    if seg_a[si] == seg_b[si]:
        u = 0.0
    if seg_a[sj] == seg_b[sj]:
        v = 0.0
    return u, v


@njit(cache=True, inline="always")
def _unit_normal(nx, ny, nz, distance, a0, a1, b0, b1):
    """``(nx, ny, nz)`` of length ``distance`` made unit; axes that cross or lie along each
    other (two feet toe to toe) have no closest-point normal: the line between their centres."""
    if distance < 1e-9:
        return _centre_direction(a0, a1, b0, b1)
    return nx / distance, ny / distance, nz / distance


@njit(cache=True, inline="always")
def _closing_speed(velocity, ia, ib, ja, jb, u, v, nx, ny, nz):
    """m/s at which particle velocities ``(P, 3)`` (m/s) drive two capsules' points together.

    The points lie at ``u`` on the line from particle ``ia`` to ``ib`` and ``v`` on that
    from ``ja`` to ``jb``; ``n`` is the unit normal from the second point to the first.
    """
    closing = 0.0
    n = (nx, ny, nz)
    for c in range(3):
        va = (1.0 - u) * velocity[ia, c] + u * velocity[ib, c]
        vb = (1.0 - v) * velocity[ja, c] + v * velocity[jb, c]
        closing -= (va - vb) * n[c]
    return closing


@njit(cache=True)
def _closing_allowance(x, plan_velocity, seg_a, seg_b, seg_ta, seg_tb, seg_radius, pair_i,
                       pair_j, depth_before, dt):
    """``(P,)`` metres: per particle, the most its capsules close on a contact pair this frame.

    For each capsule pair the planned velocities (``plan_velocity`` ``(P, 3)`` m/s) of its
    closest points, along the normal between them (at positions ``x`` ``(P, 3)``), give the
    speed at which the plan drives them together; times ``dt`` s it is how far a contact
    must push to stop them. The pair's overlap may also have grown since the last frame
    ended (``depth_before`` ``(Q,)`` metres) by more: a foot stepping onto the opponent's,
    a limb returning to its plan. Either is how far the frame's own motion brought them
    together, what a contact must undo for them to stop at the surface.
    """
    extra = np.zeros(x.shape[0])
    a0 = np.empty(3)
    a1 = np.empty(3)
    b0 = np.empty(3)
    b1 = np.empty(3)
    for q in range(pair_i.shape[0]):
        si = pair_i[q]
        sj = pair_j[q]
        ia, ib, ja, jb = seg_a[si], seg_b[si], seg_a[sj], seg_b[sj]
        nx, ny, nz, distance, s, t = _capsule_gap(
            x, ia, ib, seg_ta[si], seg_tb[si], ja, jb, seg_ta[sj], seg_tb[sj], a0, a1, b0, b1)
        nx, ny, nz = _unit_normal(nx, ny, nz, distance, a0, a1, b0, b1)
        u, v = _line_params(seg_a, seg_b, seg_ta, seg_tb, si, sj, s, t)
        closing = _closing_speed(plan_velocity, ia, ib, ja, jb, u, v, nx, ny, nz)
        step = max(closing * dt, seg_radius[si] + seg_radius[sj] - distance - depth_before[q])
        if step <= 0.0:
            continue
        for p in (ia, ib, ja, jb):
            extra[p] = max(extra[p], step)
    return extra


@njit(cache=True)
def _within_budget(done, w, nx, ny, nz, budget):
    """The push ``w`` (m) along unit ``n``, shortened so ``|done + w n|`` stays within ``budget``.

    ``done`` ``(3,)`` is how far the particle has moved so far in this frame's relaxation
    (contacts, bones, floor together), metres.
    """
    ex = done[0] + w * nx
    ey = done[1] + w * ny
    ez = done[2] + w * nz
    if ex * ex + ey * ey + ez * ez <= budget * budget:
        return w
    # Largest m in [0, |w|] with |done + m d| <= budget, d = sign(w) n.
    sign = 1.0 if w >= 0.0 else -1.0
    along = sign * (done[0] * nx + done[1] * ny + done[2] * nz)
    rest = along * along - (done[0] ** 2 + done[1] ** 2 + done[2] ** 2) + budget * budget
    if rest <= 0.0:
        return 0.0
    return sign * min(max(-along + math.sqrt(rest), 0.0), abs(w))


@njit(cache=True)
def _hold_apex(x, inv_mass, group, height):
    """Move joint ``group[0]`` and its children ``group[1:4]`` to restore its plane height."""
    h, c1, c2, c3 = group[0], group[1], group[2], group[3]
    u = x[c2] - x[c1]
    v = x[c3] - x[c1]
    n = np.cross(u, v)
    norm = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    if norm < 1e-12:
        return
    n /= norm
    current = (x[h, 0] - x[c1, 0]) * n[0] + (x[h, 1] - x[c1, 1]) * n[1] + (x[h, 2] - x[c1, 2]) * n[2]
    children = (inv_mass[c1] + inv_mass[c2] + inv_mass[c3]) / 3.0
    total = inv_mass[h] + children
    if total <= 0.0:
        return
    change = height - current
    for c in range(3):
        x[h, c] += change * n[c] * inv_mass[h] / total
        shift = change * n[c] * children / total
        x[c1, c] -= shift
        x[c2, c] -= shift
        x[c3, c] -= shift


@njit(cache=True)
def _hold_bend(x, inv_mass, i, a, b, before):
    """Move particle ``a`` so bone ``a -> b`` turns as bone ``i -> a`` has since ``before``.

    The direction of ``a -> b`` at positions ``before`` ``(P, 3)`` is carried by the shortest
    arc from the direction ``i -> a`` had there to its direction now (the swing
    :mod:`.retarget` rebuilds joint rotations with), so the joint at ``a`` keeps the bend,
    and its local rotation, it had; ``b`` (where the contact is) stays put and the bone
    keeps its current length.
    """
    if inv_mass[a] <= 0.0:
        return
    px = before[a, 0] - before[i, 0]
    py = before[a, 1] - before[i, 1]
    pz = before[a, 2] - before[i, 2]
    sx, sy, sz = x[a, 0] - x[i, 0], x[a, 1] - x[i, 1], x[a, 2] - x[i, 2]
    pn = math.sqrt(px * px + py * py + pz * pz)
    sn = math.sqrt(sx * sx + sy * sy + sz * sz)
    if pn < 1e-9 or sn < 1e-9:
        return
    px, py, pz = px / pn, py / pn, pz / pn
    sx, sy, sz = sx / sn, sy / sn, sz / sn
    cos = px * sx + py * sy + pz * sz
    if cos <= -0.99:
        return  # turned half round: no well-defined shortest arc
    wx, wy, wz = py * sz - pz * sy, pz * sx - px * sz, px * sy - py * sx
    vx = before[b, 0] - before[a, 0]
    vy = before[b, 1] - before[a, 1]
    vz = before[b, 2] - before[a, 2]
    now = (x[b, 0] - x[a, 0]) ** 2 + (x[b, 1] - x[a, 1]) ** 2 + (x[b, 2] - x[a, 2]) ** 2
    scale = math.sqrt(now / max(vx * vx + vy * vy + vz * vz, 1e-18))
    vx, vy, vz = vx * scale, vy * scale, vz * scale
    along = (wx * vx + wy * vy + wz * vz) / (1.0 + cos)
    tx = cos * vx + wy * vz - wz * vy + along * wx
    ty = cos * vy + wz * vx - wx * vz + along * wy
    tz = cos * vz + wx * vy - wy * vx + along * wz
    dx = x[b, 0] - x[a, 0] - tx
    dy = x[b, 1] - x[a, 1] - ty
    dz = x[b, 2] - x[a, 2] - tz
    x[a, 0] += dx
    x[a, 1] += dy
    x[a, 2] += dz


@njit(cache=True)
def _fit_flat_feet(x, pinned, leg_ankle, leg_ball, foot_length):
    """Where ankle and ball are both pinned, slide the ankle horizontally to the foot's length.

    Their heights follow the plan, so their pinned floor distance alone would stretch or
    squash the foot bone as the heel rises.
    """
    for g in range(leg_ankle.shape[0]):
        a = leg_ankle[g]
        b = leg_ball[g]
        if a == b or not (pinned[a] and pinned[b]):
            continue
        dx = x[a, 0] - x[b, 0]
        dz = x[a, 2] - x[b, 2]
        dy = x[a, 1] - x[b, 1]
        flat = math.sqrt(dx * dx + dz * dz)
        wanted = foot_length[g] * foot_length[g] - dy * dy
        if flat < 1e-9 or wanted <= 0.0:
            continue
        scale = math.sqrt(wanted) / flat
        x[a, 0] = x[b, 0] + dx * scale
        x[a, 2] = x[b, 2] + dz * scale


@njit(cache=True)
def _relax(x, inv_mass, edge_i, edge_j, edge_length, seg_a, seg_b, seg_ta, seg_tb,
           seg_radius, pair_i, pair_j, floor, pinned, plan, anchor, apex, apex_height,
           leg_ankle, leg_ball, foot_length, iterations, push_step, pushed, plan_velocity,
           dt, pair_depth, seg_whole, seg_hold, hold_speed, own_velocity):
    """Project bones, capsule contacts, ground and pins on ``x`` ``(P, 3)`` in place.

    A contact pushes a particle only while the particle's whole move in this relaxation
    (contacts, bones and floor together, so pushes its own bones or the floor take back do
    not count) stays within how far contacts moved it the frame before (``pushed`` ``(P,)``
    metres, updated in place) plus ``push_step`` metres, plus what the
    planned motion (``plan_velocity`` ``(P, 3)`` m/s, frames ``dt`` s apart) or the frame's
    own motion brings its capsules closer to the other fighter's this frame
    (:func:`_closing_allowance`; ``pair_depth`` ``(Q,)`` holds each pair's overlap when the
    last frame ended, metres, and is overwritten with this frame's): a contact's push grows
    softly over several frames, so contacts that are not hits never jerk limbs, yet a limb
    swung into the opponent stops at its surface.

    Pinned particles sit over their ``anchor`` ``(P, 3)`` (x, z) at their planned height
    (``plan`` ``(P, 3)``) and move for nothing but the other fighter's pinned foot: two
    planted feet pressed together slide apart (the shove moves their anchors). Each row of
    ``apex`` ``(A, 4)``
    is a joint and three of its children: distances alone let the joint pop through its
    children's plane (a mirror image), so its signed height over that plane is held at
    ``apex_height`` ``(A,)`` metres. Capsules flagged in ``seg_whole`` ``(S,)`` (fists and
    feet) are pushed as wholes where touched past their line's end. Once such a push meets
    one that this frame's own motion (``own_velocity`` ``(P, 3)`` m/s, particles' moves into
    the frame) drives into the opponent faster than ``hold_speed`` m/s (a kick, not a step),
    and whose ``seg_hold`` ``(S,)`` is a particle (the joint above its line's first joint,
    else -1), every later pass first holds the bend at that first joint (the ankle) where
    this relaxation began (:func:`_hold_bend`): the bone above (the shin) turns with the
    stopped foot instead of the stop spinning the ankle faster than any capture does.
    """
    count = x.shape[0]
    bone_inv_mass = np.where(pinned, 0.0, inv_mass)
    for p in range(count):
        if pinned[p]:
            x[p, 0] = anchor[p, 0]
            x[p, 1] = plan[p, 1]
            x[p, 2] = anchor[p, 2]
    _fit_flat_feet(x, pinned, leg_ankle, leg_ball, foot_length)
    a0 = np.empty(3)
    a1 = np.empty(3)
    b0 = np.empty(3)
    b1 = np.empty(3)
    start = x.copy()  # where this frame's relaxation began
    moved = np.zeros(3)
    touched = np.zeros(count, dtype=np.bool_)
    holding = np.zeros(seg_a.shape[0], dtype=np.bool_)
    budget = pushed + push_step + _closing_allowance(
        x, plan_velocity, seg_a, seg_b, seg_ta, seg_tb, seg_radius, pair_i, pair_j, pair_depth,
        dt)
    for _ in range(iterations):
        # Bends held last pass go first, so the bones have their say after them.
        for g in range(seg_a.shape[0]):
            if holding[g]:
                _hold_bend(x, bone_inv_mass, seg_hold[g], seg_a[g], seg_b[g], start)
        for e in range(edge_i.shape[0]):
            i = edge_i[e]
            j = edge_j[e]
            wsum = bone_inv_mass[i] + bone_inv_mass[j]
            if wsum <= 0.0:
                continue
            dx = x[j, 0] - x[i, 0]
            dy = x[j, 1] - x[i, 1]
            dz = x[j, 2] - x[i, 2]
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            if length < 1e-9:
                continue
            k = (length - edge_length[e]) / (length * wsum)
            wi = bone_inv_mass[i] * k
            wj = bone_inv_mass[j] * k
            x[i, 0] += wi * dx
            x[i, 1] += wi * dy
            x[i, 2] += wi * dz
            x[j, 0] -= wj * dx
            x[j, 1] -= wj * dy
            x[j, 2] -= wj * dz
        for g in range(apex.shape[0]):
            _hold_apex(x, bone_inv_mass, apex[g], apex_height[g])
        for q in range(pair_i.shape[0]):
            si = pair_i[q]
            sj = pair_j[q]
            ia, ib, ja, jb = seg_a[si], seg_b[si], seg_a[sj], seg_b[sj]
            nx, ny, nz, distance, s, t = _capsule_gap(
                x, ia, ib, seg_ta[si], seg_tb[si], ja, jb, seg_ta[sj], seg_tb[sj], a0, a1, b0, b1)
            depth = seg_radius[si] + seg_radius[sj] - distance
            if depth <= 0.0:
                continue
            nx, ny, nz = _unit_normal(nx, ny, nz, distance, a0, a1, b0, b1)
            u, v = _line_params(seg_a, seg_b, seg_ta, seg_tb, si, sj, s, t)
            # Weights of the contact points on joint_a -> joint_b (spheres: all on joint_a).
            gia, gib = 1.0 - u, u
            gja, gjb = 1.0 - v, v
            # A contact on a free fist or foot past its line's end (knuckles past the hand
            # joint, toes past the ball) moves it as a whole: as a lever it would pull the
            # wrist or ankle into what it touches and spin the fist or foot about it.
            swung = _closing_speed(own_velocity, ia, ib, ja, jb, u, v, nx, ny, nz) > hold_speed
            if seg_whole[si] and (u < 0.0 or u > 1.0) and not (pinned[ia] or pinned[ib]):
                gia, gib = 1.0, 1.0
                holding[si] = holding[si] or (swung and seg_hold[si] >= 0)
            if seg_whole[sj] and (v < 0.0 or v > 1.0) and not (pinned[ja] or pinned[jb]):
                gja, gjb = 1.0, 1.0
                holding[sj] = holding[sj] or (swung and seg_hold[sj] >= 0)
            weights = bone_inv_mass
            denom = (weights[ia] * gia * gia + weights[ib] * gib * gib
                     + weights[ja] * gja * gja + weights[jb] * gjb * gjb)
            if denom <= 0.0:
                # Two planted feet pressed together: they slide (their anchors move).
                weights = inv_mass
                denom = (weights[ia] * gia * gia + weights[ib] * gib * gib
                         + weights[ja] * gja * gja + weights[jb] * gjb * gjb)
                if denom <= 0.0:
                    continue
            lam = depth / denom
            for p, g, sign in ((ia, gia, 1.0), (ib, gib, 1.0), (ja, gja, -1.0), (jb, gjb, -1.0)):
                # A contact near a pinned joint would fling its free neighbour: no particle
                # moves further than the depth for one contact.
                w = sign * min(lam * weights[p] * abs(g), depth)
                if g < 0.0:
                    w = -w
                if not pinned[p]:
                    for c in range(3):
                        moved[c] = x[p, c] - start[p, c]
                    w = _within_budget(moved, w, nx, ny, nz, budget[p])
                    touched[p] = True
                x[p, 0] += w * nx
                x[p, 1] += w * ny
                x[p, 2] += w * nz
                if pinned[p]:
                    anchor[p, 0] += w * nx
                    anchor[p, 2] += w * nz
        for p in range(count):
            x[p, 1] = max(x[p, 1], floor[p])
            if pinned[p]:
                x[p, 0] = anchor[p, 0]
                x[p, 1] = plan[p, 1]
                x[p, 2] = anchor[p, 2]
        _fit_flat_feet(x, pinned, leg_ankle, leg_ball, foot_length)
    for p in range(count):
        pushed[p] = 0.0
        if touched[p]:
            pushed[p] = math.sqrt((x[p, 0] - start[p, 0]) ** 2 + (x[p, 1] - start[p, 1]) ** 2
                                  + (x[p, 2] - start[p, 2]) ** 2)
    for q in range(pair_i.shape[0]):
        si = pair_i[q]
        sj = pair_j[q]
        distance = _capsule_gap(x, seg_a[si], seg_b[si], seg_ta[si], seg_tb[si], seg_a[sj],
                                seg_b[sj], seg_ta[sj], seg_tb[sj], a0, a1, b0, b1)[3]
        pair_depth[q] = max(seg_radius[si] + seg_radius[sj] - distance, 0.0)


@njit(cache=True)
def _candidates(x, seg_a, seg_b, seg_ta, seg_tb, seg_radius, pair_i, pair_j, margin, out):
    """Write into ``out`` the pairs whose bounding spheres are within ``margin``; their count."""
    n = 0
    segs = seg_a.shape[0]
    centre = np.empty((segs, 3))
    bound = np.empty(segs)
    for s in range(segs):
        half = 0.0
        for c in range(3):
            along = x[seg_b[s], c] - x[seg_a[s], c]
            start = x[seg_a[s], c] + seg_ta[s] * along
            end = x[seg_a[s], c] + seg_tb[s] * along
            centre[s, c] = 0.5 * (start + end)
            half += (end - start) ** 2
        bound[s] = 0.5 * math.sqrt(half) + seg_radius[s]
    for q in range(pair_i.shape[0]):
        i = pair_i[q]
        j = pair_j[q]
        reach = bound[i] + bound[j] + margin
        dx = centre[i, 0] - centre[j, 0]
        dy = centre[i, 1] - centre[j, 1]
        dz = centre[i, 2] - centre[j, 2]
        if dx * dx + dy * dy + dz * dz < reach * reach:
            out[n] = q
            n += 1
    return n


@njit(cache=True)
def _separate_bodies(x, held, fighter_of_particle, seg_a, seg_b, seg_ta, seg_tb, seg_radius,
                     seg_fighter, core_i, core_j, passes):
    """Translate whole fighters apart, along the floor, where their core capsules overlap.

    ``core_i``/``core_j`` ``(C,)`` are the pairs of core segments (torso, pelvis, neck, head)
    of two different fighters. Each overlapping pair moves both fighters' free particles
    (not ``held`` ones) horizontally apart by half the depth each, a rigid shift that changes
    no joint rotation, so bodies part at the hips and chest before limbs are pushed.
    """
    count = x.shape[0]
    a0 = np.empty(3)
    a1 = np.empty(3)
    b0 = np.empty(3)
    b1 = np.empty(3)
    for _ in range(passes):
        moved = False
        for q in range(core_i.shape[0]):
            si = core_i[q]
            sj = core_j[q]
            nx, _, nz, full, _, _ = _capsule_gap(
                x, seg_a[si], seg_b[si], seg_ta[si], seg_tb[si], seg_a[sj], seg_b[sj],
                seg_ta[sj], seg_tb[sj], a0, a1, b0, b1)
            depth = seg_radius[si] + seg_radius[sj] - full
            if depth <= 0.0:
                continue
            flat = math.sqrt(nx * nx + nz * nz)
            if flat >= 0.5 * full and flat > 1e-9:
                # Horizontal separation resolving the full 3D depth (at most twice it).
                step = 0.5 * depth * full / flat
                ux = nx / flat
                uz = nz / flat
            else:
                # One core over the other (or axes crossing): part them along the floor,
                # along the line between their centres.
                step = 0.5 * depth
                ux, _, uz = _centre_direction(a0, a1, b0, b1)
                flat = math.sqrt(ux * ux + uz * uz)
                if flat < 1e-9:
                    ux, uz = 1.0, 0.0
                else:
                    ux /= flat
                    uz /= flat
            fi = seg_fighter[si]
            fj = seg_fighter[sj]
            for p in range(count):
                if held[p]:
                    continue
                f = fighter_of_particle[p]
                if f == fi:
                    x[p, 0] += step * ux
                    x[p, 2] += step * uz
                elif f == fj:
                    x[p, 0] -= step * ux
                    x[p, 2] -= step * uz
            moved = True
        if not moved:
            return


@njit(cache=True)
def _reach_pinned_feet(x, held, anchor, plan, fighter_of_particle, leg_hip, leg_ankle,
                       leg_ball, leg_reach, foot_reach, reach_share):
    """Translate each fighter's free particles so its legs reach their pinned feet.

    Leg ``g`` runs from particle ``leg_hip[g]`` to ``leg_ankle[g]`` (bones ``leg_reach[g]``
    m long) and on to ``leg_ball[g]`` (``foot_reach[g]`` m from the hip when straight). A
    leg may span ``reach_share`` of that, or as much as the plan has it span if more.
    """
    count = x.shape[0]
    fighters = fighter_of_particle.max() + 1
    target = np.empty(3)
    for _ in range(2):
        shift = np.zeros((fighters, 3))
        pulls = np.zeros(fighters)
        for g in range(leg_hip.shape[0]):
            if held[leg_ankle[g]]:
                p = leg_ankle[g]
                reach = leg_reach[g]
            elif held[leg_ball[g]]:
                p = leg_ball[g]
                reach = foot_reach[g]
            else:
                continue
            target[0] = anchor[p, 0] - x[leg_hip[g], 0]
            target[1] = plan[p, 1] - x[leg_hip[g], 1]
            target[2] = anchor[p, 2] - x[leg_hip[g], 2]
            length = math.sqrt(target[0] ** 2 + target[1] ** 2 + target[2] ** 2)
            # Never ask for a more bent leg than the plan has.
            planned = 0.0
            for c in range(3):
                planned += (plan[p, c] - plan[leg_hip[g], c]) ** 2
            reach = max(reach_share * reach, min(math.sqrt(planned), reach))
            if length <= reach:
                continue
            f = fighter_of_particle[p]
            for c in range(3):
                shift[f, c] += target[c] * ((length - reach) / length)
            pulls[f] += 1.0
        moved = False
        for f in range(fighters):
            if pulls[f] > 0.0:
                for c in range(3):
                    shift[f, c] /= pulls[f]
                moved = True
        if not moved:
            return
        for p in range(count):
            if not held[p]:
                f = fighter_of_particle[p]
                for c in range(3):
                    x[p, c] += shift[f, c]


@njit(cache=True)
def run_frames(plan, fighter_of_particle, inv_mass, edge_i, edge_j, edge_length, seg_a, seg_b,
               seg_ta, seg_tb, seg_radius, seg_fighter, pair_i, pair_j, floor, pinned, leg_hip, leg_ankle,
               leg_ball, leg_reach, foot_reach, reach_share, apex, apex_height, stiff, damp,
               impulse_frame, impulse, dt, iterations, margin, max_error_speed, push_memory,
               core_i, core_j, max_push_speed, seg_whole, seg_hold, hold_speed):
    """Simulated positions ``(F, P, 3)`` tracking ``plan`` ``(F, P, 3)``; see the solver docs.

    ``stiff``/``damp`` ``(F, N)`` are the implicit PD factors per frame and fighter,
    ``impulse_frame`` ``(F,)`` the row of ``impulse`` ``(H, P, 3)`` (m/s) applied at each
    frame or -1; the PD velocity of a particle's error is held under ``max_error_speed`` m/s
    (a hit's velocity change comes on top). A particle pinned (``pinned`` ``(F, P)``) keeps the floor position (x, z) it
    had after the first frame of its pin, at its planned height. See
    :func:`_reach_pinned_feet` for the legs and :func:`_relax` for the rest.
    """
    frames = plan.shape[0]
    count = plan.shape[1]
    out = np.empty_like(plan)
    error = np.zeros((count, 3))
    error_prev = np.zeros((count, 3))
    x = np.empty((count, 3))
    chosen = np.empty(pair_i.shape[0], dtype=np.int64)
    anchor = np.zeros((count, 3))
    starting = np.zeros(count, dtype=np.bool_)
    held = np.zeros(count, dtype=np.bool_)
    pushed = np.full(count, 1e9)  # the first frame has no motion to jerk: unlimited
    velocity = np.empty(3)
    plan_velocity = np.zeros((count, 3))
    own_velocity = np.zeros((count, 3))  # each particle's move into this frame, m/s
    depth = np.zeros(pair_i.shape[0])  # each pair's overlap when the last frame ended
    for k in range(frames):
        if k > 0:
            for p in range(count):
                for c in range(3):
                    plan_velocity[p, c] = (plan[k, p, c] - plan[k - 1, p, c]) / dt
        for p in range(count):
            f = fighter_of_particle[p]
            if k > 0:
                speed = 0.0
                for c in range(3):
                    velocity[c] = (error[p, c] - error_prev[p, c]) / dt
                    velocity[c] = (velocity[c] - stiff[k, f] * error[p, c]) * damp[k, f]
                    speed += velocity[c] * velocity[c]
                # A joint held back (a foot blocked by a leg) returns no faster than this,
                # rather than snapping back when it comes free.
                speed = math.sqrt(speed)
                scale = max_error_speed / speed if speed > max_error_speed else 1.0
                for c in range(3):
                    velocity[c] *= scale
                    if impulse_frame[k] >= 0:
                        velocity[c] += impulse[impulse_frame[k], p, c] * damp[k, f]
                    error_prev[p, c] = error[p, c]
                    error[p, c] += dt * velocity[c]
            for c in range(3):
                x[p, c] = plan[k, p, c] + error[p, c]
        # A joint planted this frame is still free while this frame relaxes, so it lands
        # clear of the opponent; it is then held where it landed.
        for p in range(count):
            starting[p] = pinned[k, p] and (k == 0 or not pinned[k - 1, p])
            held[p] = pinned[k, p] and not starting[p]
        # Contact candidates come from the tracked pose, before the bodies are shifted apart
        # (legs reaching for pinned feet may bring them back together).
        n = _candidates(x, seg_a, seg_b, seg_ta, seg_tb, seg_radius, pair_i, pair_j, margin,
                        chosen)
        _separate_bodies(x, held, fighter_of_particle, seg_a, seg_b, seg_ta, seg_tb, seg_radius,
                         seg_fighter, core_i, core_j, SEPARATION_PASSES)
        _reach_pinned_feet(x, held, anchor, plan[k], fighter_of_particle, leg_hip, leg_ankle,
                           leg_ball, leg_reach, foot_reach, reach_share)
        near = chosen[:n]
        near_depth = depth[near]
        if k > 0:
            for p in range(count):
                for c in range(3):
                    own_velocity[p, c] = (x[p, c] - out[k - 1, p, c]) / dt
        _relax(x, inv_mass, edge_i, edge_j, edge_length, seg_a, seg_b, seg_ta, seg_tb,
               seg_radius, pair_i[near], pair_j[near], floor[k], held, plan[k],
               anchor, apex, apex_height, leg_ankle, leg_ball, foot_reach - leg_reach,
               iterations, max_push_speed * dt, pushed, plan_velocity, dt, near_depth,
               seg_whole, seg_hold, hold_speed, own_velocity)
        depth[:] = 0.0
        depth[near] = near_depth
        for p in range(count):
            if starting[p]:
                anchor[p, 0] = x[p, 0]
                anchor[p, 2] = x[p, 2]
            for c in range(3):
                if not held[p]:
                    # Constraint pushes move a joint without flinging it (Verlet would
                    # turn the whole push into velocity): contacts are inelastic.
                    error_prev[p, c] += push_memory * (x[p, c] - plan[k, p, c] - error[p, c])
                error[p, c] = x[p, c] - plan[k, p, c]
                if k == 0:
                    error_prev[p, c] = error[p, c]
                out[k, p, c] = x[p, c]
    return out


@njit(cache=True)
def limit_rotation_steps(rotations, max_step, max_lag):
    """``rotations`` ``(F, 4)`` (xyzw) turning at most ``max_step[f]`` rad into frame f.

    Frame by frame, a rotation further than ``max_step`` ``(F,)`` from the previous written
    one is slerped toward it, so it lags and then catches up, but never by more than
    ``max_lag`` ``(F,)`` rad (the turn then grows to keep up); frame 0 is kept.
    """
    frames = rotations.shape[0]
    out = np.empty_like(rotations)
    out[0] = rotations[0]
    for f in range(1, frames):
        target = rotations[f].copy()
        dot = 0.0
        for c in range(4):
            dot += out[f - 1, c] * target[c]
        if dot < 0.0:
            target = -target
            dot = -dot
        half = math.acos(min(dot, 1.0))
        step = max(max_step[f], 2.0 * half - max_lag[f])
        if 2.0 * half <= step or half < 1e-12:
            out[f] = rotations[f]
            continue
        share = step / (2.0 * half)
        sine = math.sin(half)
        a = math.sin((1.0 - share) * half) / sine
        b = math.sin(share * half) / sine
        norm = 0.0
        for c in range(4):
            out[f, c] = a * out[f - 1, c] + b * target[c]
            norm += out[f, c] * out[f, c]
        norm = math.sqrt(norm)
        sign = 1.0
        if (out[f, 0] * rotations[f, 0] + out[f, 1] * rotations[f, 1]
                + out[f, 2] * rotations[f, 2] + out[f, 3] * rotations[f, 3]) < 0.0:
            sign = -1.0
        for c in range(4):
            out[f, c] *= sign / norm
    return out
