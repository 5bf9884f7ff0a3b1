"""Contact physics over solved motions: Verlet particles tracking the plan (paper section 6).

Each fighter's joints are particles (Jakobsen 2001, "Advanced character physics") with masses
from their capsules' volumes; joints at zero distance from their parent (CMU clavicles)
share the parent's particle. Bones are distance constraints, the children of one joint are
held rigid among themselves (the hips, spine and thighs form a rigid piece, whose apex may
not pop through its children's plane), relaxed by ``iterations`` Gauss-Seidel passes a
frame (:mod:`.kernels`, compiled with numba).

Every particle is pulled toward its planned (kinematic) position by PD control (Zordan and
Hodgins 2002), written in the particle's error from the plan ``e = x - x_plan``: the plan's
own acceleration is fed forward, so a fighter nobody touches follows its plan exactly (the
captured motion already holds it up against gravity), and the gains are physical
(``kp = omega^2``, ``kd = 2 zeta omega`` with ``omega = 2 pi f``, defaults 4 Hz and
critical damping), stepped implicitly, so any frame rate gives the same response and none
is unstable; an error shrinks no faster than ``max_return_speed``. Per frame, in order:

1. PD step of the error (and, on a hit frame, the impulse as a velocity change);
2. fighters whose core capsules (:data:`CORE_PARTS`) overlap are shifted apart along the
   floor as wholes (a rigid move of their free particles that turns no joint), so bodies
   part at the hips and chest before limbs are pushed; then a fighter whose hip is out of
   reach of its pinned foot moves toward it (as foot-skate cleanup moves the root);
3. ``iterations`` times: bone and rigidity constraints, pushing apart the capsules of
   different fighters that overlap (the repulsion, as position projection weighted by the
   particles' masses; a free fist or foot touched past its end joint, at the knuckles or
   toes, is pushed as a whole rather than levered about its wrist or ankle,
   :data:`WHOLE_PARTS`; a foot so stopped in a kick, faster than ``hold_bend_speed``, keeps
   its ankle's bend, so the shin turns with it instead of the ankle spinning), the ground
   plane (no joint below the floor or its planned height), and the supporting feet pinned:
   the ball of the foot (toe joint) over the whole contact phase, the ankle while the foot
   is flat; each pinned joint keeps the floor position it
   landed on (its first contact frame is still free, so it lands clear of the opponent),
   at its planned height. Nothing moves a pinned joint but the other fighter's pinned
   foot: two planted feet pressed together slide apart. How far a frame's relaxation moves
   a joint that contacts push (what its bones or the floor take back does not count)
   exceeds the last frame's by at most ``max_push_speed`` times the frame time, plus how
   far the plan, or the frame's own motion, brings the two capsules together that frame: a
   deep overlap is resolved over several frames instead of in one jerk, yet a limb swung
   into the opponent (or a foot stepping onto the opponent's) stops at the surface.

Verlet turns every constraint push into velocity; ``push_inelastic`` of it is taken back, so
a guard knocked by a punch moves aside without being flung.

A landed hit (a ``hit`` Event) gives the struck capsule's joints ``hit_velocity_gain`` times
the striking effector's velocity, lengthened by the speed at which the struck point's plan
moves into it (an inelastic blow stops a head that walks into the punch before knocking it
back), and the whole struck body ``hit_body_share`` of the effector's velocity (the
rigid-body response); a head is rigid on its neck over the blow, so a hit on the neck gives
the head the change of the neck's top joint. The struck fighter's tracking then stiffens
from ``hit_frequency_hz`` back to ``tracking_frequency_hz`` over ``reaction_time`` seconds,
so it blends into its planned (reaction) motion. Positions go back to joint rotations with
:mod:`.retarget`.
Everything runs over all fighters at once, in a fixed order: same input, same bytes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from usdfight.errors import BadInput
from usdfight.motion.skeleton import fk
from usdfight.physics.bodies import BodyModel, body_capsules, point_capsule_gaps
from usdfight.physics.kernels import run_frames
from usdfight.physics.metrics import away_from_hits
from usdfight.physics.retarget import positions_to_motion
from usdfight.records import Event, FighterMotion

log = logging.getLogger(__name__)

_ALIAS_BONE_M = 1e-4
CORE_PARTS = ("torso", "pelvis", "neck", "head")
"""Capsules whose overlap moves whole fighters apart (a rigid shift) before limbs are pushed."""
WHOLE_PARTS = ("hand", "foot")
"""Capsules a contact past their line's end (knuckles, toes) pushes as wholes, not as levers."""
HOLD_PARTS = ("foot",)
"""Of :data:`WHOLE_PARTS`, those whose first joint (the ankle) keeps its bend while a fast
contact pushes them as wholes (:attr:`PhysicsParams.hold_bend_speed`)."""
WATER_KG_M3 = 1000.0
"""Body density for particle masses, kg per cubic metre."""
PARTICLE_BASE_KG = 0.2
"""Mass every particle has before its capsules' share, kg."""


@dataclass(frozen=True)
class PhysicsParams:
    """Gains and settings of :func:`simulate` (physical units, independent of frame rate)."""

    tracking_frequency_hz: float = 4.0
    """Natural frequency of the PD pull toward the plan, Hz (an error halves in ~70 ms)."""
    damping_ratio: float = 1.0
    """PD damping ratio (1 is critical: back to the plan without overshoot)."""
    iterations: int = 16
    """Gauss-Seidel constraint passes per frame."""
    collision_margin_m: float = 0.03
    """Capsule pairs closer than this (surface to surface, metres) are checked every pass."""
    hit_velocity_gain: float = 0.5
    """Velocity given to the struck point per unit closing speed, along the effector's
    velocity (0.5: a perfectly inelastic blow between a fist and a segment of about the same
    effective mass); the closing speed is the effector's plus the struck point's planned
    speed toward it."""
    hit_body_share: float = 0.05
    """Velocity given to the whole struck body per unit effector velocity."""
    hit_frequency_hz: float = 3.0
    """PD natural frequency of the struck fighter just after a hit, Hz (looser: it reels)."""
    reaction_time: float = 0.3
    """Seconds over which the struck fighter's tracking stiffens back to the plan."""
    push_inelastic: float = 0.5
    """Share of a constraint push (contacts, bones) that does not become velocity (0 is
    Jakobsen's Verlet, where all of it does; 1 moves joints without flinging them)."""
    max_push_speed: float = 1.0
    """m/s: how far a frame's relaxation moves a joint that contacts push (metres) may exceed
    the last frame's by this times the frame time, plus how far the plan or the frame's own
    motion brings the capsules in contact together that frame; a deeper overlap is resolved
    over several frames rather than in one jerk (whole bodies are shifted apart first)."""
    hold_bend_speed: float = 4.0
    """m/s: a free foot (:data:`HOLD_PARTS`) touched past its toe joint while its own motion
    that frame drives it into the opponent faster than this (a kick; feet stepping on each
    other in the CMU boxing takes close at up to 3.2 m/s) keeps the ankle's bend while it
    is stopped: the shin turns with the foot, rather than the stop spinning the ankle past
    any speed of the capture."""
    max_return_speed: float = 3.0
    """Fastest a joint's error from the plan may shrink, m/s, so a joint held back (a foot
    blocked by the opponent's leg) glides back to the plan instead of snapping."""


HIT_FREE_S = 0.2
"""Seconds either side of a landed hit on or by a fighter in which joint speed is not limited
(issue 7's window: a struck head may snap faster than anything in the capture)."""


@dataclass(frozen=True, eq=False)
class ParticleSystem:
    """Every fighter's particles, constraints and capsules, concatenated (global indices)."""

    particle_of_joint: list[np.ndarray]
    """Per fighter ``(J,)`` global particle index of each joint."""
    fighter_of_particle: np.ndarray
    """``(P,)`` int fighter index of each particle."""
    edge_i: np.ndarray
    """``(E,)`` first particle of each distance constraint."""
    edge_j: np.ndarray
    """``(E,)`` second particle."""
    edge_length: np.ndarray
    """``(E,)`` rest distance, metres."""
    seg_a: np.ndarray
    """``(S,)`` particle at the capsule line's first joint."""
    seg_b: np.ndarray
    """``(S,)`` particle at its second joint."""
    seg_ta: np.ndarray
    """``(S,)`` axis start along the line."""
    seg_tb: np.ndarray
    """``(S,)`` axis end along the line."""
    seg_radius: np.ndarray
    """``(S,)`` capsule radius, metres."""
    seg_fighter: np.ndarray
    """``(S,)`` fighter of each capsule."""
    feet: list[tuple[np.ndarray, np.ndarray]]
    """Per fighter, (left, right) ``(2,)`` arrays of the (toe, ankle) particles of each foot."""
    leg_hips: list[tuple[int, int]]
    """Per fighter, (left, right) hip joint particle."""
    leg_lengths: list[tuple[float, float]]
    """Per fighter, (left, right) hip-to-ankle bone chain length, metres."""
    foot_lengths: list[tuple[float, float]]
    """Per fighter, (left, right) ankle-to-ball distance, metres."""
    mass: np.ndarray
    """``(P,)`` particle masses, kg: each capsule's volume of water shared by its two joints."""
    apex: np.ndarray
    """``(A, 4)`` a joint with three or more bones below it, and three of those children."""
    apex_height: np.ndarray
    """``(A,)`` signed rest height of the joint over its children's plane, metres."""
    seg_part: tuple[str, ...] = ()
    """Body part of each capsule (:data:`usdfight.physics.bodies.PARTS`)."""
    seg_hold: np.ndarray | None = None
    """``(S,)`` for a :data:`HOLD_PARTS` capsule, the particle of the joint above its line's
    first joint (a foot's knee), else -1."""

    @property
    def particle_count(self) -> int:
        """Number of particles P."""
        return int(self.fighter_of_particle.shape[0])


def _particle_map(parents: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """``(J,)`` local particle index per joint; zero-length bones share the parent's."""
    owner = np.arange(len(parents))
    for j, parent in enumerate(parents):
        if parent >= 0 and lengths[j] < _ALIAS_BONE_M:
            owner[j] = owner[parent]
    _, local = np.unique(owner, return_inverse=True)
    return local


def build_system(motions: list[FighterMotion], bodies: list[BodyModel]) -> ParticleSystem:
    """The particle system of ``motions`` with their capsule ``bodies`` (one per motion)."""
    particle_of_joint, fighter_of_particle = [], []
    edge_i, edge_j, edge_length = [], [], []
    segs = {k: [] for k in ("a", "b", "ta", "tb", "r", "f")}
    feet = []
    leg_hips, leg_lengths, foot_lengths = [], [], []
    masses = []
    apex, apex_height = [], []
    parts: list[str] = []
    holds = []
    base = 0
    for f, (motion, body) in enumerate(zip(motions, bodies)):
        skeleton = motion.skeleton
        parents = skeleton.parents
        lengths = np.linalg.norm(motion.lpos[0], axis=-1)
        lengths[parents < 0] = 0.0
        local = _particle_map(parents, lengths)
        count = int(local.max()) + 1
        glob = local + base
        particle_of_joint.append(glob)
        fighter_of_particle.append(np.full(count, f))
        # Rest positions from the planned first frame's offsets with identity rotations are
        # not what rigidity needs: sibling distances live in the controlling joint's frame,
        # so take them from the planned pose of frame 0 (rigid, hence frame independent).
        _, gpos0 = fk(motion.lrot[0], motion.lpos[0], parents)
        children: dict[int, list[int]] = {}
        for j, parent in enumerate(parents):
            if parent >= 0 and lengths[j] >= _ALIAS_BONE_M:
                edge_i.append(glob[parent])
                edge_j.append(glob[j])
                edge_length.append(lengths[j])
                children.setdefault(int(parent), []).append(j)
        for joint, group in children.items():
            if len(group) >= 3:
                c1, c2, c3 = group[:3]
                normal = np.cross(gpos0[c2] - gpos0[c1], gpos0[c3] - gpos0[c1])
                normal /= max(float(np.linalg.norm(normal)), 1e-12)
                apex.append([glob[joint], glob[c1], glob[c2], glob[c3]])
                apex_height.append(float(np.dot(gpos0[joint] - gpos0[c1], normal)))
            for x in range(len(group)):
                for y in range(x + 1, len(group)):
                    a, b = group[x], group[y]
                    edge_i.append(glob[a])
                    edge_j.append(glob[b])
                    edge_length.append(float(np.linalg.norm(gpos0[a] - gpos0[b])))
        segs["a"].append(glob[body.joint_a])
        segs["b"].append(glob[body.joint_b])
        segs["ta"].append(np.where(body.joint_a == body.joint_b, 0.0, body.t_a))
        segs["tb"].append(np.where(body.joint_a == body.joint_b, 0.0, body.t_b))
        segs["r"].append(body.radius)
        segs["f"].append(np.full(body.segment_count, f))
        parts.extend(body.part)
        holds.append(_hold_particles(body, parents, glob))
        mass = np.full(count, PARTICLE_BASE_KG)
        centre = np.clip(0.5 * (body.t_a + body.t_b), 0.0, 1.0)
        length = np.abs(body.t_b - body.t_a) * np.linalg.norm(
            gpos0[body.joint_b] - gpos0[body.joint_a], axis=-1)
        volume = np.pi * body.radius ** 2 * length + 4.0 / 3.0 * np.pi * body.radius ** 3
        np.add.at(mass, local[body.joint_a], (1.0 - centre) * volume * WATER_KG_M3)
        np.add.at(mass, local[body.joint_b], centre * volume * WATER_KG_M3)
        masses.append(mass)
        joints = motion.joints
        feet.append((glob[[joints.left_toe, joints.left_foot]],
                     glob[[joints.right_toe, joints.right_foot]]))
        leg_hips.append((int(glob[joints.left_hip]), int(glob[joints.right_hip])))
        chains = []
        for hip, ankle in ((joints.left_hip, joints.left_foot), (joints.right_hip, joints.right_foot)):
            chain, joint = 0.0, ankle
            while joint != hip and joint >= 0:
                chain += lengths[joint]
                joint = int(parents[joint])
            chains.append(chain)
        leg_lengths.append((chains[0], chains[1]))
        foot_lengths.append(tuple(float(np.linalg.norm(gpos0[toe] - gpos0[ankle])) for toe, ankle
                                  in ((joints.left_toe, joints.left_foot),
                                      (joints.right_toe, joints.right_foot))))
        base += count
    return ParticleSystem(
        particle_of_joint, np.concatenate(fighter_of_particle),
        np.asarray(edge_i, dtype=np.int64), np.asarray(edge_j, dtype=np.int64),
        np.asarray(edge_length, dtype=float),
        np.concatenate(segs["a"]), np.concatenate(segs["b"]), np.concatenate(segs["ta"]),
        np.concatenate(segs["tb"]), np.concatenate(segs["r"]), np.concatenate(segs["f"]), feet,
        leg_hips, leg_lengths, foot_lengths, np.concatenate(masses), np.asarray(apex, dtype=np.int64).reshape(-1, 4),
        np.asarray(apex_height, dtype=float), tuple(parts), np.concatenate(holds))


def _hold_particles(body: BodyModel, parents: np.ndarray, glob: np.ndarray) -> np.ndarray:
    """``(S,)`` per capsule of ``body``: :attr:`ParticleSystem.seg_hold` (global indices)."""
    hold = np.full(body.segment_count, -1, dtype=np.int64)
    for s, (part, a, b) in enumerate(zip(body.part, body.joint_a, body.joint_b)):
        if part not in HOLD_PARTS or glob[a] == glob[b]:
            continue
        above = int(parents[a])
        while above >= 0 and glob[above] == glob[a]:
            above = int(parents[above])
        if above >= 0:
            hold[s] = glob[above]
    return hold


FLAT_FOOT_M = 0.02
"""A supporting foot's ankle is pinned only while within this height of its lowest in the
contact phase (a flat foot), metres; otherwise only the ball is, and the heel may roll."""


def _pins(system: ParticleSystem, plan: np.ndarray, supports: list[np.ndarray]) -> np.ndarray:
    """``(F, P)`` bool: which particles are pinned to the floor on each frame.

    The ball of a supporting foot (toe joint) is pinned over the whole contact phase; the
    ankle while the foot is flat (:data:`FLAT_FOOT_M`).
    """
    frames, count = plan.shape[:2]
    mask = np.zeros((frames, count), dtype=bool)
    for f, support in enumerate(supports):
        for side in (0, 1):
            toe, ankle = (int(p) for p in system.feet[f][side])
            on = np.asarray(support[:, side], dtype=bool)
            mask[on, toe] = True
            if ankle == toe:
                continue
            edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
            for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
                height = plan[start:stop, ankle, 1]
                mask[start:stop, ankle] = height <= height.min() + FLAT_FOOT_M
    return mask


LEG_REACH_SHARE = 0.98
"""Share of thigh plus shin length a leg may span to a pinned ankle before the body moves
toward it (more when the plan itself has the leg straighter)."""


def _legs(system: ParticleSystem) -> tuple[np.ndarray, ...]:
    """Per leg ``(G,)``: hip, ankle and ball particles, straight length (m) to ankle and ball."""
    hip, ankle, ball, reach, foot_reach = [], [], [], [], []
    for f, sides in enumerate(system.feet):
        for side, (toe, foot) in enumerate(sides):
            hip.append(system.leg_hips[f][side])
            ankle.append(int(foot))
            ball.append(int(toe))
            reach.append(system.leg_lengths[f][side])
            foot_reach.append(system.leg_lengths[f][side] + system.foot_lengths[f][side])
    as_int = [np.asarray(v, dtype=np.int64) for v in (hip, ankle, ball)]
    return (*as_int, np.asarray(reach, dtype=float), np.asarray(foot_reach, dtype=float))


def _gain_tables(params: PhysicsParams, fps: float, frames: int, fighters: int,
                 hit_frames: dict[int, list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """Per frame and fighter ``(F, N)`` the implicit PD factors ``dt kp`` and ``1 / (1 + dt kd + dt^2 kp)``."""
    dt = 1.0 / fps
    omega = np.full((frames, fighters), 2.0 * np.pi * params.tracking_frequency_hz)
    reel = 2.0 * np.pi * params.hit_frequency_hz
    span = max(round(params.reaction_time * fps), 1)
    ramp = np.arange(span) / span
    ramp = ramp * ramp * (3.0 - 2.0 * ramp)  # smoothstep
    for fighter, frames_hit in hit_frames.items():
        for k in sorted(frames_hit):
            stop = min(k + span, frames)
            omega[k:stop, fighter] = reel + (omega[k:stop, fighter] - reel) * ramp[:stop - k]
    kp = omega * omega
    kd = 2.0 * params.damping_ratio * omega
    return dt * kp, 1.0 / (1.0 + dt * kd + dt * dt * kp)


def _hit_impulses(system: ParticleSystem, plan: np.ndarray, events: list[Event],
                  paths: list[str], fps: float, params: PhysicsParams
                  ) -> tuple[dict[int, np.ndarray], dict[int, list[int]]]:
    """Velocity changes per hit frame ``{k: (P, 3)}`` m/s and hit frames per struck fighter."""
    frames = plan.shape[0]
    impulses: dict[int, np.ndarray] = {}
    hit_frames: dict[int, list[int]] = {}
    for event in events:
        if event.kind != "hit":
            continue
        if event.target not in paths:
            log.warning("hit at %.3f s strikes %r, which is not a simulated fighter; ignored",
                        event.time, event.target)
            continue
        k = round(event.time * fps)
        if not 0 <= k < frames:
            continue
        fighter = paths.index(event.target)
        velocity = np.asarray(event.velocity, dtype=float)
        point = np.asarray(event.point, dtype=float)
        mine = np.flatnonzero(system.seg_fighter == fighter)
        pa, pb = plan[k, system.seg_a[mine]], plan[k, system.seg_b[mine]]
        start = pa + system.seg_ta[mine, None] * (pb - pa)
        end = pa + system.seg_tb[mine, None] * (pb - pa)
        gap, s = point_capsule_gaps(start, end, system.seg_radius[mine], point)
        best = int(np.argmin(gap))
        seg = mine[best]
        a, b = int(system.seg_a[seg]), int(system.seg_b[seg])
        line_t = 0.0 if a == b else float(
            system.seg_ta[seg] + s[best] * (system.seg_tb[seg] - system.seg_ta[seg]))
        # The blow is inelastic: a struck point moving into the fist (its planned velocity
        # against the fist's) is stopped as well as knocked on, so its velocity change grows
        # with the closing speed, not only with the fist's.
        before = max(k - 1, 0)
        moving = (1.0 - line_t) * (plan[k, a] - plan[before, a]) + line_t * (
            plan[k, b] - plan[before, b])
        speed = float(np.linalg.norm(velocity))
        along = velocity / max(speed, 1e-12)
        closing = speed + max(-float(moving @ along) * fps, 0.0)
        dv = impulses.setdefault(k, np.zeros((system.particle_count, 3)))
        dv[system.fighter_of_particle == fighter] += params.hit_body_share * velocity
        change_a, change_b = _distribute(line_t, params.hit_velocity_gain * closing * along)
        dv[a] += change_a
        if b != a:
            dv[b] += change_b
            # The head is rigid on its neck over the blow: it rides on the neck's top joint.
            if system.seg_part[seg] == "neck":
                for rider in _head_riders(system, fighter, (a, b)):
                    dv[rider] += change_b
        hit_frames.setdefault(fighter, []).append(k)
    return impulses, hit_frames


def _head_riders(system: ParticleSystem, fighter: int, struck: tuple[int, int]) -> list[int]:
    """Particles of ``fighter``'s head capsules that are not joints of the ``struck`` ones."""
    riders = set()
    for seg in np.flatnonzero(system.seg_fighter == fighter):
        if system.seg_part[seg] == "head":
            riders.update(int(p) for p in (system.seg_a[seg], system.seg_b[seg]))
    return sorted(riders.difference(struck))


def _distribute(line_t: float, change: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest changes of a line's two joints that move its point at ``line_t`` by ``change``."""
    weight_a, weight_b = 1.0 - line_t, line_t
    norm = weight_a * weight_a + weight_b * weight_b
    return change * (weight_a / norm), change * (weight_b / norm)


def simulate(motions: list[FighterMotion], events: list[Event], fps: float,
             support: list[np.ndarray] | None = None, params: PhysicsParams | None = None,
             bodies: list[BodyModel] | None = None,
             speed_limits: list[float] | None = None) -> list[FighterMotion]:
    """Physically corrected copies of ``motions`` (same skeletons, frames, fps).

    ``motions`` hold ``(F, J, 4)`` local rotations and ``(F, J, 3)`` translations (metres) at
    ``fps`` frames per second, all with the same F; ``events`` are the shot's events (only
    ``hit`` ones act; times in seconds, points in metres, velocities in m/s); ``support``
    gives per fighter ``(F, 2)`` bool left/right foot contact of the planned motion
    (computed with :func:`usdfight.analysis.contacts.foot_contacts` when ``None``);
    ``bodies`` default to :func:`usdfight.physics.bodies.body_capsules` of each skeleton.
    ``speed_limits`` (rad/s per fighter, normally the 99.9th percentile joint speed of the
    fighter's source capture, :func:`usdfight.physics.metrics.speed_percentile`; ``None``,
    the default, limits nothing): further than ``HIT_FREE_S`` from the fighter's landed hits,
    no written joint turns faster than the larger of its limit and the plan's own speed.
    """
    return simulate_particles(motions, events, fps, support, params, bodies, speed_limits)[0]


def simulate_particles(motions: list[FighterMotion], events: list[Event], fps: float,
                       support: list[np.ndarray] | None = None,
                       params: PhysicsParams | None = None,
                       bodies: list[BodyModel] | None = None,
                       speed_limits: list[float] | None = None
                       ) -> tuple[list[FighterMotion], list[np.ndarray]]:
    """:func:`simulate`, also returning each fighter's simulated joint positions ``(F, J, 3)``."""
    if not motions:
        return [], []
    params = params or PhysicsParams()
    frames = int(motions[0].lrot.shape[0])
    for motion in motions:
        if motion.lrot.shape[0] != frames:
            raise BadInput(f"fighter {motion.fighter} has {motion.lrot.shape[0]} frames, not "
                           f"{frames}; simulate the motions of one shot together")
    if bodies is None:
        bodies = [body_capsules(m.skeleton, m.joints) for m in motions]
    plan_joints = [fk(m.lrot, m.lpos, m.skeleton.parents) for m in motions]
    if support is None:
        from usdfight.analysis.contacts import foot_contacts

        support = [foot_contacts(gpos, fps, m.joints) for m, (_, gpos) in zip(motions, plan_joints)]
    system = build_system(motions, bodies)
    plan = np.empty((frames, system.particle_count, 3))
    for glob, (_, gpos) in zip(system.particle_of_joint, plan_joints):
        plan[:, glob] = gpos  # aliased joints write the same position as their owner
    particles = run_particles(system, plan, events, [m.fighter for m in motions], fps,
                              support, params)
    if speed_limits is None:
        speed_limits = [None] * len(motions)
    out, positions = [], []
    for motion, glob, (grot, _), limit in zip(motions, system.particle_of_joint, plan_joints,
                                              speed_limits):
        positions.append(particles[:, glob])
        free = ~away_from_hits(frames, fps, events, motion.fighter, HIT_FREE_S)
        out.append(positions_to_motion(motion, positions[-1], grot, fps, limit, free))
    return out, positions


def run_particles(system: ParticleSystem, plan: np.ndarray, events: list[Event],
                  paths: list[str], fps: float, support: list[np.ndarray],
                  params: PhysicsParams) -> np.ndarray:
    """Simulated particle positions ``(F, P, 3)``, metres, tracking ``plan`` ``(F, P, 3)``."""
    frames, count = plan.shape[:2]
    pinned = _pins(system, plan, support)
    floor = np.minimum(plan[..., 1], 0.0)
    impulses, hit_frames = _hit_impulses(system, plan, events, paths, fps, params)
    stiff, damp = _gain_tables(params, fps, frames, len(paths), hit_frames)
    impulse_frame = np.full(frames, -1, dtype=np.int64)
    rows = sorted(impulses)
    impulse_frame[rows] = np.arange(len(rows))
    impulse = (np.stack([impulses[k] for k in rows]) if rows else np.zeros((1, count, 3)))
    seg_f = system.seg_fighter
    pair_i, pair_j = np.nonzero(seg_f[:, None] < seg_f[None, :])
    core = np.isin(np.asarray(system.seg_part), CORE_PARTS)
    core_pairs = core[pair_i] & core[pair_j]
    return run_frames(
        np.ascontiguousarray(plan), system.fighter_of_particle, 1.0 / system.mass,
        system.edge_i, system.edge_j, system.edge_length, system.seg_a, system.seg_b,
        system.seg_ta, system.seg_tb, system.seg_radius, seg_f.astype(np.int64),
        pair_i.astype(np.int64),
        pair_j.astype(np.int64), np.ascontiguousarray(floor), pinned,
        *_legs(system), LEG_REACH_SHARE, system.apex,
        system.apex_height, stiff, damp, impulse_frame, impulse, 1.0 / fps,
        int(params.iterations), float(params.collision_margin_m), float(params.max_return_speed),
        float(params.push_inelastic), pair_i[core_pairs].astype(np.int64),
        pair_j[core_pairs].astype(np.int64), float(params.max_push_speed),
        np.isin(np.asarray(system.seg_part), WHOLE_PARTS), system.seg_hold,
        float(params.hold_bend_speed))
