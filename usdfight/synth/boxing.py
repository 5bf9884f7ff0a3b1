"""The shadow-boxing and kickboxing performers: action authoring, scheduling and labels.

An orthodox fighter (left foot and left hand lead) in a guard stance performs one action at a
time; consecutive actions are separated by a double-support guard hold (both feet planted),
as in real shadow boxing, and every label boundary sits at the centre of such a hold.

Each action is authored in the performer's heading frame as minimum-jerk submovements of
body channels (hips offset, pelvis and chest angles, head, hand targets, elbow lift, a
kicking foot's offset, heel lifts) plus foot steps; every action returns its channels to the
guard pose, so velocity is continuous across action boundaries. Instances vary from the
seeded generator in speed, amplitude, target height, timing and step length.

Peak effector speeds (relative to the hips, metres per second). Published maxima of trained
fighters: straight punches (jab, cross) about 6-10 m/s and hooks about 8-11 m/s (Whiting,
Gregor and Finerman 1988, Med. Sci. Sports Exerc. 20(2); Piorkowski, Lees and Barton 2011,
Sports Biomech. 10(1); Kimm and Thiel 2015, Procedia Eng. 112); kick foot speeds about
10-16 m/s, roundhouse faster than front kick (Pieter and Pieter 1995, Biol. Sport 12(4);
Sorensen et al. 1996, J. Sports Sci. 14(6)). Shadow boxing is sub-maximal: CMU subject 14
(14_01) has a median strike peak of about 5.2 m/s by ``tests/reference_metrics.py`` (the hand
joint is the wrist). The energetic performer's authored submovement peaks are jab 6.3,
cross 7.0, hook 10 (its sweep partly cancels the wind-up), uppercut 7.6, front kick 12 and
roundhouse 15 m/s, with about 8% per-instance variation; measured on a 90 s take (seed 3)
the effector peaks have medians of jab 5.7, cross 6.4, hook 6.2, uppercut 6.4 m/s relative
to the hips and front kick 10.6, roundhouse 11.6 m/s in the world: the low end of the
published ranges, as shadow boxing is. The tired performer's speeds are scaled by 0.71.

Labels (``usdfight.records`` vocabulary). Height and direction say where an attack arrives
in the DEFENDER's frame, facing the performer: a lead (left) hook arrives at the defender's
right (``right``), a rear (right) hook or rear-leg roundhouse at the defender's ``left``;
jab, straight and front kick are ``middle``; uppercuts ``upwards``. Height is ``high`` for
the head, ``middle`` for the body, ``low`` for the legs. Defenses carry the arrivals they
protect: parry, high block, sway back and slips protect ``high``/``middle`` (straight
punches); a side block protects ``high`` on the side it covers (the performer's left arm
covers arrivals at their own left: ``left``); a duck protects ``high`` against the hook it
weaves under (moving toward the performer's left dodges an arrival at their ``right``).
Reactions carry where the acted hit landed (head snap ``high``/``middle``, body hit
``middle``/``middle``, stagger ``high``/``middle``, knockdown and get-up ``none``).
Transitions carry ``none``/``none``; the effector is the main moving joint (the stepping
foot first) or ``""``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from usdfight.synth.body import TOE_HEIGHT, Performance, yaw_matrix
from usdfight.synth.profiles import Tracks, duration_for_peak_speed, swing_height

# Channel layout of the authored tracks.
HIP, PELVIS, CHEST, HEAD, LHAND, RHAND, ELBOW, KICK, KICK_YAW, KICK_PITCH, HEEL = (
    0, 3, 6, 9, 11, 14, 17, 19, 22, 23, 24)
CHANNELS = 26
HAND = (LHAND, RHAND)
LEFT, RIGHT = 0, 1
FOOT_NAMES = ("LeftToeBase", "RightToeBase")
HAND_NAMES = ("LeftHand", "RightHand")


@dataclass(frozen=True)
class BoxerStyle:
    """How one performer moves."""

    name: str
    speed: float
    """Scale of effector peak speeds (1 for the energetic performer)."""
    tempo: float
    """Scale of step and recovery durations (larger is slower)."""
    hips_height: float
    """Guard hips height, metres."""
    guard_drop: float
    """How far below the energetic guard the hands sit, metres."""
    hold: tuple[float, float]
    """Range of the guard hold between actions, seconds."""
    footwork: float
    """Period of the light alternating foot lifts kept up during attacks, defenses and hit
    reactions, seconds (0: the feet stay planted)."""
    retract: float
    """Duration of a punch's retraction over its extension."""
    weights: dict
    """Relative frequency of each action maker name."""
    combo: float = 0.0
    """Chance that a punch opens a combination of two or three punches (short holds)."""


STYLES = {
    "energetic": BoxerStyle("energetic", 1.0, 1.0, 0.93, 0.0, (0.08, 0.22), 0.30, 1.6, {
        "jab": 14, "straight": 11, "hook": 8, "uppercut": 5, "front_kick": 2, "round_kick": 2,
        "parry": 2, "block": 1.5, "duck": 1.5, "sway": 1, "slip": 2,
        "step": 5, "turn": 1, "bounce": 3,
        "head_snap": 0.6, "body_hit": 0.6, "stagger": 0.4, "knockdown": 0.15}, 0.4),
    "tired": BoxerStyle("tired", 0.71, 1.1, 0.95, 0.12, (0.08, 0.22), 0.5, 1.65, {
        "jab": 9, "straight": 7, "hook": 5, "uppercut": 3,
        "parry": 3, "block": 2.5, "duck": 1.5, "sway": 1.5, "slip": 2,
        "step": 6, "turn": 1.2, "bounce": 1,
        "head_snap": 0.8, "body_hit": 0.8, "stagger": 0.5, "knockdown": 0.2}, 0.4),
}
"""The sample performers. The tired boxer is calibrated to the paper's (section 7: 240 actions
in 7 minutes against the energetic kickboxer's 279, 0.86): its slowness is in its actions,
not in pauses between them. It holds its guard between actions as briefly as the energetic
performer and throws combinations as often, but its strikes are slower (0.71), its punches
come back more slowly still (retraction 1.65 of the extension, times the tempo), its steps,
defenses and recoveries take 10% longer, its hands sit 12 cm lower, it stands 2 cm taller,
lifts its feet every 0.5 s instead of 0.3 s, blocks and parries more and never kicks.
Ingested at the same length and seed it gives 0.81 to 0.89 of the energetic performer's
actions a minute (seeds 1 to 3, 120 s and 7 minutes), a median strike peak speed 19 to 23%
lower, a guard 1.23 m above the floor against 1.35 m and strikes that take 0.20 to 0.22 s
instead of 0.13 s to come back from their farthest reach (``benchmarks/bench_tired.py
--condition-only``)."""

# Guard pose in the heading frame: hand targets relative to the hips joint, metres.
GUARD_HANDS = np.array([[0.13, 0.47, 0.30], [-0.13, 0.46, 0.17]])
GUARD_ELBOW = 0.45
PELVIS_BLADE = -0.45
CHEST_TWIST = 0.25
# Orthodox stance: toe positions (x left, z forward) and foot yaw relative to the heading.
STANCE_TOES = np.array([[0.12, 0.25], [-0.15, -0.13]])
STANCE_FOOT_YAW = np.array([-0.30, -0.85])


@dataclass
class Label:
    """One labelled part of an action, times relative to the action start."""

    end: float
    kind: str
    label: str
    height: str = "none"
    direction: str = "none"
    effector: str = ""
    hit_time: float | None = None


@dataclass
class FootMove:
    """A foot lifting and landing elsewhere (or pivoting in place when ``lift`` is 0)."""

    foot: int
    start: float
    duration: float
    shift: np.ndarray
    """``(2,)`` displacement (x, z) in the heading frame at the action's start, metres."""
    turn: float = 0.0
    """Change of the foot's yaw, radians."""
    lift: float = 0.06
    """Apex of the swing, metres; 0 keeps the toe planted (a pivot)."""


@dataclass
class Act:
    """One authored action: channel submovements, foot moves and its labels."""

    duration: float
    labels: list[Label]
    moves: list[tuple[int, np.ndarray, float, float]] = field(default_factory=list)
    feet: list[FootMove] = field(default_factory=list)
    turn: float = 0.0
    """Change of heading over the action, radians (toward the left positive)."""
    kick_foot: int = -1
    kick_window: tuple[float, float] = (0.0, 0.0)

    def go_and_back(self, channel: int, delta, start: float, out: float, hold: float,
                    back: float) -> float:
        """Move channels out by ``delta`` and back; returns the time the return ends."""
        delta = np.atleast_1d(np.asarray(delta, dtype=float))
        self.moves.append((channel, delta, start, out))
        self.moves.append((channel, -delta, start + out + hold, back))
        return start + out + hold + back


class _Author:
    """Makes the actions of one performer from its style and a seeded generator."""

    def __init__(self, style: BoxerStyle, rng: np.random.Generator):
        self.style = style
        self.rng = rng
        self.guard = GUARD_HANDS + np.array([0.0, -style.guard_drop, -0.03 * style.guard_drop / 0.12])

    def vary(self, value: float, spread: float = 0.08) -> float:
        return float(value * (1.0 + spread * self.rng.standard_normal()))

    def uniform(self, low: float, high: float) -> float:
        return float(self.rng.uniform(low, high))

    def speed(self, base: float) -> float:
        return self.vary(base * self.style.speed, 0.08)

    def slow(self, seconds: float) -> float:
        return self.vary(seconds * self.style.tempo, 0.12)

    # --- attacks -----------------------------------------------------------------------
    def straight_punch(self, hand: int, label: str, base_speed: float) -> Act:
        high = self.rng.random() < 0.75
        height = "high" if high else "middle"
        target = np.array([0.02 if hand == LEFT else -0.02,
                           (0.46 if high else 0.22) + self.uniform(-0.04, 0.04),
                           0.56 + self.uniform(-0.03, 0.03)])
        delta = target - self.guard[hand]
        out = duration_for_peak_speed(float(np.linalg.norm(delta)), self.speed(base_speed))
        hold = self.uniform(0.02, 0.05)
        back = out * self.vary(self.style.retract, 0.1) * self.style.tempo
        act = Act(0.0, [])
        end = act.go_and_back(HAND[hand], delta, 0.0, out, hold, back)
        twist = (-0.12 if hand == LEFT else 0.45) * self.vary(1.0, 0.15)
        act.go_and_back(CHEST, [twist * 0.6, 0.05, 0.0], 0.0, out * 1.1, hold, back)
        act.go_and_back(PELVIS, [twist * 0.4, 0.0, 0.0], 0.0, out * 1.2, hold, back)
        act.go_and_back(HIP, [0.0, -0.01, 0.04 if hand == RIGHT else 0.02], 0.0, out, hold, back)
        if hand == RIGHT:
            act.go_and_back(HEEL + RIGHT, 0.35, 0.0, out, hold, back)
        if not high:
            act.go_and_back(HIP, [0.0, -0.08, 0.0], 0.0, out, hold, back)
        act.duration = end
        act.labels = [Label(end, "attack", label, height, "middle", HAND_NAMES[hand],
                            0.85 * out)]
        return act

    def jab(self) -> Act:
        return self.straight_punch(LEFT, "jab", 6.3)

    def straight(self) -> Act:
        return self.straight_punch(RIGHT, "straight", 7.0)

    def hook(self) -> Act:
        hand = LEFT if self.rng.random() < 0.55 else RIGHT
        side = 1.0 if hand == LEFT else -1.0  # the performer's side of the hooking hand
        high = self.rng.random() < 0.7
        act = Act(0.0, [])
        wind = 0.08
        act.moves.append((HAND[hand], np.array([side * 0.10, 0.0, 0.06]), 0.0, wind))
        target = np.array([-side * 0.02, (0.45 if high else 0.20) + self.uniform(-0.04, 0.04),
                           0.45 + self.uniform(-0.03, 0.03)])
        sweep = target - (self.guard[hand] + np.array([side * 0.10, 0.0, 0.06]))
        out = duration_for_peak_speed(float(np.linalg.norm(sweep)) + 0.12, self.speed(10.0))
        act.moves.append((HAND[hand], sweep, wind * 0.5, out))
        hit = wind * 0.5 + 0.85 * out
        hold = self.uniform(0.02, 0.05)
        back_start = wind * 0.5 + out + hold
        back = out * self.vary(self.style.retract * 1.15, 0.1) * self.style.tempo
        act.moves.append((HAND[hand], -(sweep + np.array([side * 0.10, 0.0, 0.06])),
                          back_start, back))
        act.go_and_back(ELBOW + hand, 0.9, 0.0, wind + out * 0.4, hold + out * 0.1, back)
        twist = -side * 0.5 * self.vary(1.0, 0.12)
        act.go_and_back(CHEST, [twist * 0.6, 0.05, 0.0], 0.02, wind + out, hold, back)
        act.go_and_back(PELVIS, [twist * 0.4, 0.0, 0.0], 0.02, wind + out, hold, back)
        if not high:
            act.go_and_back(HIP, [0.0, -0.09, 0.0], 0.0, wind + out, hold, back)
        if hand == RIGHT:
            act.go_and_back(HEEL + RIGHT, 0.35, 0.0, wind + out, hold, back)
        act.duration = back_start + back
        direction = "right" if hand == LEFT else "left"
        act.labels = [Label(act.duration, "attack", "hook", "high" if high else "middle",
                            direction, HAND_NAMES[hand], hit)]
        return act

    def uppercut(self) -> Act:
        hand = LEFT if self.rng.random() < 0.5 else RIGHT
        side = 1.0 if hand == LEFT else -1.0
        high = self.rng.random() < 0.75
        act = Act(0.0, [])
        dip = self.slow(0.16)
        dip_delta = np.array([-side * 0.02, -0.14, -0.03])
        act.moves.append((HAND[hand], dip_delta, 0.0, dip))
        act.go_and_back(HIP, [0.0, -0.06, 0.0], 0.0, dip, 0.0, dip * 0.8)
        target = np.array([-side * 0.03, (0.42 if high else 0.24) + self.uniform(-0.03, 0.03),
                           0.40 + self.uniform(-0.03, 0.03)])
        drive = target - (self.guard[hand] + dip_delta)
        out = duration_for_peak_speed(float(np.linalg.norm(drive)), self.speed(7.6))
        start = dip * 0.7
        act.moves.append((HAND[hand], drive, start, out))
        hold = self.uniform(0.02, 0.05)
        back = out * self.vary(self.style.retract * 1.05, 0.1) * self.style.tempo
        act.moves.append((HAND[hand], -(drive + dip_delta), start + out + hold, back))
        twist = -side * 0.3 * self.vary(1.0, 0.12)
        act.go_and_back(CHEST, [twist, -0.08, 0.0], start, out, hold, back)
        act.go_and_back(ELBOW + hand, -0.3, 0.0, dip, out, back)
        act.duration = start + out + hold + back
        act.labels = [Label(act.duration, "attack", "uppercut", "high" if high else "middle",
                            "upwards", HAND_NAMES[hand], start + 0.85 * out)]
        return act

    def front_kick(self) -> Act:
        foot = RIGHT if self.rng.random() < 0.6 else LEFT
        side = 1.0 if foot == LEFT else -1.0
        height_m = self.uniform(0.80, 1.05)  # toe height at impact (body)
        act = Act(0.0, [])
        lift = self.slow(0.20)
        chamber = np.array([side * -0.02 + (0.04 if foot == RIGHT else 0.0), 0.45, 0.30])
        base = STANCE_TOES[foot]
        extend = np.array([-base[0] + side * 0.06 - chamber[0],
                           height_m - TOE_HEIGHT - chamber[1],
                           0.62 - base[1] - chamber[2]])
        out = duration_for_peak_speed(float(np.linalg.norm(extend)), self.speed(12.0))
        hold = self.uniform(0.03, 0.06)
        retract = out * self.vary(1.8, 0.1)
        lower = self.slow(0.22)
        act.moves.append((KICK, chamber, 0.0, lift))
        act.moves.append((KICK, extend, lift * 0.8, out))
        t = lift * 0.8 + out + hold
        act.moves.append((KICK, -extend, t, retract))
        act.moves.append((KICK, -chamber, t + retract * 0.7, lower))
        end = t + retract * 0.7 + lower
        act.go_and_back(KICK_YAW, -STANCE_FOOT_YAW[foot], 0.0, lift, t - lift, lower)
        act.go_and_back(KICK_PITCH, -0.35, lift * 0.5, lift, t - lift, lower)
        act.go_and_back(CHEST, [0.0, -0.25, 0.0], 0.0, lift + out, hold, retract + lower * 0.5)
        support = 1 - foot
        act.go_and_back(HIP, [STANCE_TOES[support][0] * 0.6, 0.03, 0.02], 0.0, lift, t - lift,
                        lower)
        act.kick_foot = foot
        act.kick_window = (0.0, end)
        act.duration = end
        act.labels = [Label(end, "attack", "frontKick", "middle", "middle", FOOT_NAMES[foot],
                            lift * 0.8 + 0.85 * out)]
        return act

    def round_kick(self) -> Act:
        foot = RIGHT if self.rng.random() < 0.7 else LEFT
        side = 1.0 if foot == LEFT else -1.0
        roll = self.rng.random()
        height, height_m = ("high", 1.45) if roll < 0.25 else ("low", 0.50) if roll < 0.45 \
            else ("middle", 1.05)
        height_m += self.uniform(-0.05, 0.05)
        act = Act(0.0, [])
        lift = self.slow(0.20)
        base = STANCE_TOES[foot]
        chamber = np.array([side * 0.28, 0.40, 0.22 - base[1] * 0.3])
        arrive = np.array([-side * 0.05 - base[0] - chamber[0], height_m - TOE_HEIGHT - chamber[1],
                           0.55 - base[1] - chamber[2]])
        out = duration_for_peak_speed(float(np.linalg.norm(arrive)) * 1.15, self.speed(15.0))
        hold = self.uniform(0.02, 0.05)
        retract = out * self.vary(2.0, 0.1)
        lower = self.slow(0.24)
        act.moves.append((KICK, chamber, 0.0, lift))
        act.moves.append((KICK, arrive, lift * 0.7, out))
        t = lift * 0.7 + out + hold
        act.moves.append((KICK, -arrive, t, retract))
        act.moves.append((KICK, -chamber, t + retract * 0.7, lower))
        end = t + retract * 0.7 + lower
        turn = side * -1.1  # rear right leg: the pelvis turns to the left
        act.go_and_back(PELVIS, [-turn * 0.8, 0.0, 0.0], 0.0, lift + out, hold, retract + lower)
        act.go_and_back(CHEST, [-turn * 0.2, -0.15, side * 0.25], 0.0, lift + out, hold,
                        retract + lower)
        act.go_and_back(KICK_YAW, -turn * 0.9 - STANCE_FOOT_YAW[foot], 0.0, lift + out, hold,
                        retract + lower)
        act.go_and_back(KICK_PITCH, 0.5, 0.0, lift, t - lift, lower)
        support = 1 - foot
        act.go_and_back(HIP, [STANCE_TOES[support][0] * 0.6, 0.02, 0.0], 0.0, lift, t - lift,
                        lower)
        act.go_and_back(HEEL + support, 0.25, 0.0, lift, t - lift, lower)
        act.kick_foot = foot
        act.kick_window = (0.0, end)
        act.duration = end
        direction = "left" if foot == RIGHT else "right"
        act.labels = [Label(end, "attack", "roundKick", height, direction, FOOT_NAMES[foot],
                            lift * 0.7 + 0.85 * out)]
        return act

    # --- defenses ----------------------------------------------------------------------
    def parry(self) -> Act:
        hand = RIGHT if self.rng.random() < 0.6 else LEFT
        side = 1.0 if hand == LEFT else -1.0
        act = Act(0.0, [])
        out = self.slow(0.12)
        hold = self.uniform(0.03, 0.08)
        back = self.slow(0.22)
        end = act.go_and_back(HAND[hand], [-side * self.uniform(0.12, 0.17), 0.03,
                                           self.uniform(0.06, 0.12)], 0.0, out, hold, back)
        act.go_and_back(CHEST, [-side * 0.08, 0.0, 0.0], 0.0, out, hold, back)
        act.duration = end
        act.labels = [Label(end, "defense", "parry", "high", "middle", HAND_NAMES[hand])]
        return act

    def block(self) -> Act:
        act = Act(0.0, [])
        out = self.slow(0.15)
        hold = self.uniform(0.25, 0.5)
        back = self.slow(0.25)
        kind = self.rng.random()
        if kind < 0.5:  # high block: both forearms in front of the forehead
            act.go_and_back(LHAND, [-0.06, 0.12 + self.uniform(0, 0.04), 0.0], 0.0, out, hold, back)
            act.go_and_back(RHAND, [0.06, 0.13 + self.uniform(0, 0.04), 0.08], 0.0, out, hold, back)
            act.go_and_back(ELBOW, [-0.25, -0.25], 0.0, out, hold, back)
            act.go_and_back(HEAD, [0.0, 0.15], 0.0, out, hold, back)
            height, direction, effector = "high", "middle", "LeftHand"
        else:  # side block: one forearm covers the side of the head or the ribs
            hand = LEFT if self.rng.random() < 0.5 else RIGHT
            side = 1.0 if hand == LEFT else -1.0
            body = self.rng.random() < 0.3
            cover = [side * 0.05, -0.22 if body else 0.06, -0.12]
            act.go_and_back(HAND[hand], cover, 0.0, out, hold, back)
            act.go_and_back(ELBOW + hand, 0.5 if not body else -0.3, 0.0, out, hold, back)
            act.go_and_back(CHEST, [side * 0.12, 0.05, -side * 0.05], 0.0, out, hold, back)
            height = "middle" if body else "high"
            direction = "left" if hand == LEFT else "right"
            effector = HAND_NAMES[hand]
        act.duration = out + hold + back
        act.labels = [Label(act.duration, "defense", "block", height, direction, effector)]
        return act

    def duck(self) -> Act:
        act = Act(0.0, [])
        weave = 1.0 if self.rng.random() < 0.5 else -1.0  # toward the performer's left
        depth = self.uniform(0.18, 0.28)
        out = self.slow(0.22)
        hold = self.uniform(0.05, 0.15)
        back = self.slow(0.30)
        end = act.go_and_back(HIP, [weave * 0.07, -depth, -0.02], 0.0, out, hold, back)
        act.go_and_back(CHEST, [0.0, 0.35, weave * 0.15], 0.0, out, hold, back)
        act.go_and_back(HEAD, [0.0, -0.25], 0.0, out, hold, back)
        act.duration = end
        direction = "right" if weave > 0 else "left"
        act.labels = [Label(end, "defense", "duck", "high", direction, "Head")]
        return act

    def sway(self) -> Act:
        act = Act(0.0, [])
        out = self.slow(0.18)
        hold = self.uniform(0.08, 0.2)
        back = self.slow(0.3)
        end = act.go_and_back(HIP, [0.0, -0.01, -0.08], 0.0, out, hold, back)
        act.go_and_back(CHEST, [0.0, -0.32 * self.vary(1.0, 0.1), 0.0], 0.0, out, hold, back)
        act.go_and_back(HEEL + LEFT, 0.0, 0.0, out, hold, back)
        act.duration = end
        act.labels = [Label(end, "defense", "swayBack", "high", "middle", "Head")]
        return act

    def slip(self) -> Act:
        act = Act(0.0, [])
        side = 1.0 if self.rng.random() < 0.5 else -1.0  # +1 slips to the performer's left
        out = self.slow(0.15)
        hold = self.uniform(0.04, 0.12)
        back = self.slow(0.25)
        end = act.go_and_back(HIP, [side * 0.05, -0.05, 0.02], 0.0, out, hold, back)
        act.go_and_back(CHEST, [-side * 0.1, 0.12, side * 0.28 * self.vary(1.0, 0.1)], 0.0, out,
                        hold, back)
        act.go_and_back(HEAD, [0.0, -0.1], 0.0, out, hold, back)
        act.duration = end
        label = "slipLeft" if side > 0 else "slipRight"
        act.labels = [Label(end, "defense", label, "high", "middle", "Head")]
        return act

    # --- transitions -------------------------------------------------------------------
    def step(self, direction: str | None = None, length: float | None = None) -> Act:
        direction = direction or str(self.rng.choice(
            ["stepForward", "stepBack", "stepLeft", "stepRight"], p=[0.35, 0.3, 0.175, 0.175]))
        length = length if length is not None else self.uniform(0.15, 0.30)
        vector = {"stepForward": (0.0, 1.0), "stepBack": (0.0, -1.0), "stepLeft": (1.0, 0.0),
                  "stepRight": (-1.0, 0.0)}[direction]
        first = {"stepForward": LEFT, "stepBack": RIGHT, "stepLeft": LEFT,
                 "stepRight": RIGHT}[direction]
        shift = np.array(vector) * length
        swing = self.slow(0.26)
        gap = self.uniform(0.0, 0.06)
        act = Act(0.0, [])
        act.feet.append(FootMove(first, 0.0, swing, shift, lift=self.uniform(0.04, 0.07)))
        act.feet.append(FootMove(1 - first, swing + gap, swing,
                                 shift + self.rng.normal(0.0, 0.01, 2),
                                 lift=self.uniform(0.04, 0.07)))
        act.go_and_back(HIP, [0.0, -0.025, 0.0], 0.0, swing, gap, swing)
        act.duration = 2 * swing + gap
        act.labels = [Label(act.duration, "transition", direction, effector=FOOT_NAMES[first][:-7]
                            + "Foot")]
        return act

    def turn(self) -> Act:
        angle = self.uniform(0.35, 1.1) * (1.0 if self.rng.random() < 0.5 else -1.0)
        act = Act(0.0, [])
        swing = self.slow(0.32)
        gap = self.uniform(0.0, 0.05)
        first = RIGHT if angle > 0 else LEFT
        act.turn = angle
        act.feet.append(FootMove(first, 0.0, swing, np.zeros(2), lift=0.05))
        act.feet.append(FootMove(1 - first, swing + gap, swing, np.zeros(2), lift=0.05))
        act.duration = 2 * swing + gap
        label = "turnLeft" if angle > 0 else "turnRight"
        act.labels = [Label(act.duration, "transition", label, effector=FOOT_NAMES[first][:-7]
                            + "Foot")]
        return act

    def bounce(self) -> Act:
        """A guard bounce: light hops from foot to foot, both feet set down between hops.

        Each hop is an action of its own (the paper cuts at the centre of every double
        support), so each gets a ``guard`` label ending at the centre of the set that
        follows it.
        """
        act = Act(0.0, [])
        hops = int(self.rng.integers(2, 5))
        period = self.slow(0.42)
        swing = period - max(0.3 * period, 0.2)  # the set lasts a few frames at any rate
        foot = int(self.rng.integers(0, 2))
        for k in range(hops):
            start = k * period
            lift = self.uniform(0.06, 0.09)
            act.feet.append(FootMove((foot + k) % 2, start, swing,
                                     self.rng.normal(0.0, 0.015, 2), lift=lift))
            act.go_and_back(HIP, [0.0, 0.025, 0.0], start, swing * 0.5, 0.0, swing * 0.5)
            end = start + swing + 0.4 * (period - swing) if k < hops - 1 else hops * period
            act.labels.append(Label(end, "transition", "guard",
                                    effector=FOOT_NAMES[(foot + k) % 2][:-7] + "Foot"))
        act.duration = hops * period
        return act

    # --- reactions ---------------------------------------------------------------------
    def head_snap(self) -> Act:
        act = Act(0.0, [])
        out = self.vary(0.10, 0.15)
        hold = self.uniform(0.05, 0.12)
        back = self.slow(0.55)
        end = act.go_and_back(HEAD, [self.uniform(-0.25, 0.25), -0.55], 0.0, out, hold, back)
        act.go_and_back(CHEST, [0.0, -0.3, 0.0], 0.02, out * 1.4, hold, back)
        act.go_and_back(HIP, [0.0, 0.0, -0.06], 0.03, out * 1.6, hold, back)
        act.go_and_back(LHAND, [0.03, 0.06, -0.05], 0.0, out, hold, back)
        act.go_and_back(RHAND, [-0.03, 0.06, -0.05], 0.0, out, hold, back)
        act.duration = end
        act.labels = [Label(end, "reaction", "headSnap", "high", "middle", "Head")]
        return act

    def body_hit(self) -> Act:
        act = Act(0.0, [])
        out = self.vary(0.12, 0.15)
        hold = self.uniform(0.1, 0.2)
        back = self.slow(0.6)
        end = act.go_and_back(CHEST, [self.uniform(-0.2, 0.2), 0.45, 0.0], 0.0, out, hold, back)
        act.go_and_back(HIP, [0.0, -0.08, -0.07], 0.02, out * 1.5, hold, back)
        act.go_and_back(LHAND, [-0.05, -0.22, -0.12], 0.0, out * 1.3, hold, back)
        act.go_and_back(RHAND, [0.05, -0.22, -0.04], 0.0, out * 1.3, hold, back)
        act.duration = end
        act.labels = [Label(end, "reaction", "bodyHit", "middle", "middle", "Spine1")]
        return act

    def stagger(self) -> Act:
        act = Act(0.0, [])
        steps = int(self.rng.integers(2, 4))
        swing = self.vary(0.24, 0.1)
        t = 0.0
        for k in range(steps):
            foot = RIGHT if k % 2 == 0 else LEFT
            act.feet.append(FootMove(foot, t, swing, np.array([self.uniform(-0.08, 0.08),
                                                                -self.uniform(0.18, 0.32)]),
                                     lift=0.05))
            t += swing + 0.02
        # The last foot move brings the stance back together behind the new rear foot.
        act.feet.append(FootMove(LEFT if steps % 2 == 0 else RIGHT, t, swing, np.zeros(2),
                                 lift=0.04))
        t += swing
        act.go_and_back(CHEST, [0.0, -0.35, self.uniform(-0.15, 0.15)], 0.0, 0.15,
                        t - 0.15 - 0.45, 0.45)
        act.go_and_back(LHAND, [0.08, 0.05, -0.1], 0.0, 0.15, t - 0.6, 0.45)
        act.go_and_back(RHAND, [-0.08, 0.05, -0.1], 0.0, 0.15, t - 0.6, 0.45)
        act.duration = t
        act.labels = [Label(t, "reaction", "stagger", "high", "middle", "Hips")]
        return act

    def knockdown(self) -> Act:
        act = Act(0.0, [])
        fall = self.vary(0.75, 0.1)
        down = self.uniform(0.9, 1.4)
        # A tired boxer rises more slowly, yet within the 3 s an action may last.
        rise = self.uniform(1.0, 1.2) * np.sqrt(self.style.tempo)
        hips_drop = [0.0, -(self.style.hips_height - 0.24), -0.38]
        act.go_and_back(HIP, hips_drop, 0.0, fall, down, rise)
        act.go_and_back(CHEST, [0.0, -0.55, 0.0], 0.1, fall, down, rise)
        act.go_and_back(HEAD, [0.0, 0.35], 0.1, fall, down, rise)
        act.go_and_back(LHAND, [0.25, -0.55, -0.62], 0.0, fall, down, rise)
        act.go_and_back(RHAND, [-0.25, -0.54, -0.50], 0.0, fall, down, rise)
        act.go_and_back(ELBOW, [-0.35, -0.35], 0.0, fall, down, rise)
        act.duration = fall + down + rise
        split = fall + 0.5 * down
        act.labels = [Label(split, "reaction", "knockdown", effector="Hips"),
                      Label(act.duration, "reaction", "getUp", effector="Hips")]
        return act

    def add_footwork(self, act: Act) -> None:
        """Light alternating hops in place under an attack or defense (energetic boxers)."""
        period = self.style.footwork
        if period <= 0 or act.feet or act.kick_foot >= 0:
            return
        hops = max(1, round(act.duration / period))
        pace = act.duration / hops
        foot = int(self.rng.integers(0, 2))
        for k in range(hops):
            act.feet.append(FootMove((foot + k) % 2, k * pace, pace,
                                     self.rng.normal(0.0, 0.012, 2),
                                     lift=self.uniform(0.08, 0.11)))

    def make(self, name: str) -> Act:
        maker = {"jab": self.jab, "straight": self.straight, "hook": self.hook,
                 "uppercut": self.uppercut, "front_kick": self.front_kick,
                 "round_kick": self.round_kick, "parry": self.parry, "block": self.block,
                 "duck": self.duck, "sway": self.sway, "slip": self.slip, "step": self.step,
                 "turn": self.turn, "bounce": self.bounce, "head_snap": self.head_snap,
                 "body_hit": self.body_hit, "stagger": self.stagger,
                 "knockdown": self.knockdown}[name]
        act = maker()
        if act.labels[0].kind in ("attack", "defense") or name in ("head_snap", "body_hit"):
            self.add_footwork(act)
        return act


_PUNCHES = ("jab", "straight", "hook", "uppercut")
_SWAY = ((HIP, 3, 0.008), (CHEST, 3, 0.015), (HEAD, 2, 0.02), (LHAND, 3, 0.01), (RHAND, 3, 0.01))
"""Channels that drift slowly even in a held guard: (first channel, width, amplitude m/rad)."""


def _idle_sway(times: np.ndarray, style: BoxerStyle, rng: np.random.Generator) -> np.ndarray:
    """``(F, CHANNELS)`` slow smooth sway and breathing: a held guard is never frozen still.

    Each channel is a sum of three sinusoids of 0.15-0.6 Hz with random phases (the tired
    boxer sways 50% more and more slowly); amplitudes are a centimetre or a degree, so they
    change no strike, contact or segment.
    """
    sway = np.zeros((times.shape[0], CHANNELS))
    scale = 1.0 if style.tempo <= 1.0 else 1.5
    for first, width, amplitude in _SWAY:
        for channel in range(first, first + width):
            for _ in range(3):
                frequency = rng.uniform(0.15, 0.6) / style.tempo
                phase = rng.uniform(0.0, 2.0 * np.pi)
                sway[:, channel] += (scale * amplitude / 3.0) * np.sin(
                    2.0 * np.pi * frequency * times + phase)
    return sway


def _coverage_order(style: BoxerStyle, rng: np.random.Generator) -> list[str]:
    """Every action maker of the style once (steps in all four directions), shuffled."""
    names = [n for n in style.weights if n != "step"]
    names = list(rng.permutation(names))
    names += ["step:stepForward", "step:stepBack", "step:stepLeft", "step:stepRight",
              "turn", "hook", "uppercut", "slip", "hook", "uppercut", "slip"]
    return names


def _floor_heading_rotate(vector_xz: np.ndarray, heading: float) -> np.ndarray:
    """Heading-frame (x, z) to world (x, z)."""
    c, s = np.cos(heading), np.sin(heading)
    x, z = vector_xz
    return np.array([x * c + z * s, -x * s + z * c])


def _step_toward_home(scheduled: list[tuple[float, Act]], rng: np.random.Generator) -> str:
    """A step direction, biased back toward the origin once the performer has wandered."""
    heading = 0.0
    position = np.zeros(2)
    for _, act in scheduled:
        heading += act.turn
        if act.labels[0].label.startswith("step"):
            vector = {"stepForward": (0.0, 1.0), "stepBack": (0.0, -1.0),
                      "stepLeft": (1.0, 0.0), "stepRight": (-1.0, 0.0)}[act.labels[0].label]
            position += _floor_heading_rotate(np.array(vector) * 0.22, heading)
    options = ["stepForward", "stepBack", "stepLeft", "stepRight"]
    if np.linalg.norm(position) < 1.0:
        return str(rng.choice(options, p=[0.35, 0.3, 0.175, 0.175]))
    home = -position
    scores = [float(np.dot(_floor_heading_rotate(np.array(v), heading), home))
              for v in ((0.0, 1.0), (0.0, -1.0), (1.0, 0.0), (-1.0, 0.0))]
    return options[int(np.argmax(scores))]


def perform(style_name: str, seconds: float, fps: float, rng: np.random.Generator,
            style: BoxerStyle | None = None,
            only: tuple[str, ...] = ()) -> tuple[Performance, list[dict]]:
    """Author a boxing take: the per-frame targets and the label segments (frames).

    ``style`` (when given) is used instead of ``STYLES[style_name]``; ``only`` (action maker
    names such as ``jab`` or ``step:stepLeft``) restricts the take to those actions, drawn
    with the style's weights (a short studio clip of punches or of side steps).
    """
    style = style if style is not None else STYLES[style_name]
    if only:
        style = replace(style, combo=0.0, weights={
            name: style.weights.get(name.split(":")[0], 1.0) for name in only})
    author = _Author(style, rng)
    frames = max(2, round(seconds * fps))
    times = np.arange(frames) / fps
    tracks = Tracks(times, CHANNELS)

    # Schedule actions: hold, action, hold, action ... until the take is full.
    names = list(style.weights)
    weights = np.array([style.weights[n] for n in names], dtype=float)
    weights /= weights.sum()
    coverage = [] if only else _coverage_order(style, rng)
    scheduled: list[tuple[float, Act]] = []
    holds: list[tuple[float, float]] = []
    t = author.uniform(*style.hold)
    holds.append((0.0, t))
    total = times[-1]
    combo: list[str] = []
    while True:
        if combo:
            pick = combo.pop(0)
        elif coverage:
            pick = coverage.pop(0)
        else:
            pick = str(rng.choice(names, p=weights))
            if pick in _PUNCHES and rng.random() < style.combo:
                combo = [str(p) for p in rng.choice(_PUNCHES, size=int(rng.integers(1, 3)))]
        if pick == "step" and not only:
            pick = "step:" + _step_toward_home(scheduled, rng)
        if pick.startswith("step:"):
            act = author.step(pick.split(":")[1])
        else:
            act = author.make(pick)
        hold = author.uniform(*style.hold)
        if combo:  # the next punch of a combination follows after a brief set
            hold = author.uniform(0.06, 0.1)
        hold = max(hold, 4.0 / fps)  # a double-support hold of at least a few frames
        if t + act.duration + 0.1 > total:
            break
        scheduled.append((t, act))
        holds.append((t + act.duration, min(t + act.duration + hold, total)))
        t += act.duration + hold
        if t >= total:
            break
    if holds[-1][1] < total:
        holds[-1] = (holds[-1][0], total)

    for start, act in scheduled:
        for channel, delta, begin, duration in act.moves:
            tracks.add(channel, delta, start + begin, duration)
    channels = tracks.values() + _idle_sway(times, style, rng)

    # Feet and heading, in world space.
    heading = np.zeros(frames)
    toes = np.zeros((frames, 2, 3))
    foot_yaw = np.zeros((frames, 2))
    lift = np.zeros((frames, 2))
    contacts = np.ones((frames, 2), dtype=bool)
    current_heading = 0.0
    current_toes = np.array([STANCE_TOES[0], STANCE_TOES[1]])
    current_yaw = STANCE_FOOT_YAW.copy()
    toe_tracks = Tracks(times, 4)  # x, z of both toes
    yaw_tracks = Tracks(times, 3)  # both foot yaws and the heading
    toe_tracks.add(0, current_toes.reshape(-1), -1.0, 0.5)
    yaw_tracks.add(0, np.array([*current_yaw, 0.0]), -1.0, 0.5)
    for start, act in scheduled:
        if act.turn:
            yaw_tracks.add(2, act.turn, start, act.duration)
            centre = current_toes.mean(axis=0) - _floor_heading_rotate(STANCE_TOES.mean(axis=0),
                                                                        current_heading)
        for move in act.feet:
            if act.turn:
                new_heading = current_heading + act.turn
                target = centre + _floor_heading_rotate(STANCE_TOES[move.foot], new_heading)
                shift = target - current_toes[move.foot]
                turn = act.turn
            elif move is act.feet[-1] and len(act.feet) > 1:
                # The closing move restores the stance relative to the other foot.
                other = 1 - move.foot
                target = current_toes[other] + _floor_heading_rotate(
                    STANCE_TOES[move.foot] - STANCE_TOES[other] + move.shift * 0.05,
                    current_heading)
                shift = target - current_toes[move.foot]
                turn = 0.0
            else:
                shift = _floor_heading_rotate(move.shift, current_heading)
                turn = move.turn
            begin = start + move.start
            toe_tracks.add(2 * move.foot, shift, begin, move.duration)
            if turn:
                yaw_tracks.add(move.foot, turn, begin, move.duration)
            current_toes[move.foot] += shift
            current_yaw[move.foot] += turn
            first = int(np.searchsorted(times, begin, side="left"))
            last = int(np.searchsorted(times, begin + move.duration, side="right"))
            if move.lift > 0:
                s = (times[first:last] - begin) / move.duration
                lift[first:last, move.foot] = np.maximum(lift[first:last, move.foot],
                                                         swing_height(s, move.lift))
                contacts[max(first - 1, 0):last, move.foot] = False
        if act.turn:
            current_heading += act.turn
        if act.kick_foot >= 0:
            first = int(np.searchsorted(times, start + act.kick_window[0], side="left"))
            last = int(np.searchsorted(times, start + act.kick_window[1], side="right"))
            contacts[max(first - 1, 0):last, act.kick_foot] = False
    toe_xz = toe_tracks.values().reshape(frames, 2, 2)
    yaws = yaw_tracks.values()
    heading = yaws[:, 2]
    foot_yaw = yaws[:, :2]
    toes[..., 0] = toe_xz[..., 0]
    toes[..., 2] = toe_xz[..., 1]
    toes[..., 1] = TOE_HEIGHT + lift

    rot = yaw_matrix(heading)  # (F, 3, 3) heading frame to world
    # Kicking foot offsets ride on the kicking foot's planted toe.
    kick = channels[:, KICK:KICK + 3]
    kick_foot_of_frame = np.full(frames, -1)
    for start, act in scheduled:
        if act.kick_foot >= 0:
            first = int(np.searchsorted(times, start, side="left"))
            last = int(np.searchsorted(times, start + act.duration, side="right"))
            kick_foot_of_frame[first:last] = act.kick_foot
    kick_world = np.einsum("fij,fj->fi", rot, kick)
    foot_pitch = np.zeros((frames, 2))
    foot_pitch += channels[:, HEEL:HEEL + 2]
    for foot in (LEFT, RIGHT):
        mine = kick_foot_of_frame == foot
        toes[mine, foot] += kick_world[mine]
        foot_yaw[mine, foot] += channels[mine, KICK_YAW]
        foot_pitch[mine, foot] += channels[mine, KICK_PITCH]

    # Hips ride on the stance centre; the body channels are heading-frame offsets.
    centre_xz = toe_xz.mean(axis=1) - np.einsum("fij,j->fi", rot[:, ::2, ::2],
                                                STANCE_TOES.mean(axis=0))
    bounce = 0.0
    hips = np.zeros((frames, 3))
    hips[:, 0] = centre_xz[:, 0]
    hips[:, 2] = centre_xz[:, 1]
    hips[:, 1] = style.hips_height + bounce
    hips += np.einsum("fij,fj->fi", rot, channels[:, HIP:HIP + 3])

    pelvis = np.zeros((frames, 3))
    pelvis[:, 0] = heading + PELVIS_BLADE + channels[:, PELVIS]
    pelvis[:, 1] = 0.06 + channels[:, PELVIS + 1]
    pelvis[:, 2] = channels[:, PELVIS + 2]
    chest = np.zeros((frames, 3))
    chest[:, 0] = CHEST_TWIST + channels[:, CHEST]
    chest[:, 1] = 0.10 + channels[:, CHEST + 1]
    chest[:, 2] = channels[:, CHEST + 2]
    head = np.zeros((frames, 2))
    head[:, 1] = -(pelvis[:, 1] + chest[:, 1]) * 0.7 + channels[:, HEAD + 1]
    head[:, 0] = -(pelvis[:, 0] - heading) - chest[:, 0] + channels[:, HEAD]

    hand_local = author.guard[None] + np.stack([channels[:, LHAND:LHAND + 3],
                                                channels[:, RHAND:RHAND + 3]], axis=1)
    hands = hips[:, None, :] + np.einsum("fij,fkj->fki", rot, hand_local)
    elbow_angle = GUARD_ELBOW + channels[:, ELBOW:ELBOW + 2]
    sides = np.array([1.0, -1.0])
    elbow_local = np.stack([sides * np.sin(elbow_angle), -np.cos(elbow_angle),
                            np.full_like(elbow_angle, -0.35)], axis=-1)
    elbow_poles = np.einsum("fij,fkj->fki", rot, elbow_local)
    knee_local = np.stack([np.sin(foot_yaw), np.full_like(foot_yaw, 0.15), np.cos(foot_yaw)],
                          axis=-1)
    performance = Performance(hips, pelvis, chest, head, hands, elbow_poles, toes, foot_yaw,
                              foot_pitch, knee_local, contacts)
    segments = _segments(scheduled, holds, fps, frames)
    return performance, segments


def _segments(scheduled: list[tuple[float, Act]], holds: list[tuple[float, float]], fps: float,
              frames: int) -> list[dict]:
    """Label segments in frames, cut at the centre of the guard holds between actions."""
    cuts = [0] + [round(0.5 * (begin + end) * fps) for begin, end in holds[1:-1]]
    cuts.append(frames)
    segments: list[dict] = []
    for i, (start, act) in enumerate(scheduled):
        part_start = cuts[i]
        for k, label in enumerate(act.labels):
            last = k == len(act.labels) - 1
            part_end = cuts[i + 1] - 1 if last else round((start + label.end) * fps)
            hit = None if label.hit_time is None else round((start + label.hit_time) * fps)
            segments.append({"start": part_start, "end": part_end, "kind": label.kind,
                             "label": label.label, "height": label.height,
                             "direction": label.direction, "effector": label.effector,
                             "hit_frame": hit})
            part_start = part_end + 1
    return segments
