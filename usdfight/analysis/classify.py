"""Classification of segments from the trajectories of their fast joints (paper section 3).

Each action is looked at in the body frame at its first frame (x left, y up, z forward,
origin on the floor under the hips). The joints with large acceleration decide:

- **attack**: a hand (or foot) moves fast relative to the hips, away from the body, to an
  extension far from its shoulder (hip). Its velocity direction just before impact gives
  the label (forward: jab with the lead hand, straight with the rear one; sideways: hook;
  upward: uppercut; for feet frontKick or roundKick); the effector's height at impact
  against the performer's standing height gives the height; the side it arrives from,
  mirrored into the defender's frame (the attacker's left is the defender's right), gives
  the direction.
- **defense**: no strike, but the head leaves its start position quickly (duck down,
  swayBack back, slipLeft or slipRight sideways) or the hands come up in front of the head
  (block) or sweep across it (parry).
- **reaction**: a violent, unprepared head or hips motion (headSnap, bodyHit, stagger), or a
  fall (knockdown) or a rise from the floor (getUp).
- **transition**: the hips travel or the body turns (steps, turns, run, stop) or stays in
  guard; **idle** when nothing moves and the hands are down.

Every threshold is relative to the performer (standing height, arm and leg lengths) and
every rate is per second. Each label gets a confidence from the margin of its deciding
figure over its threshold; a segment whose deciding margin is too small is ``unknown``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from usdfight.analysis.bodyframe import to_body_frame, turn_between
from usdfight.motion.skeleton import Skeleton
from usdfight.records import JointMap

STRIKE_SPEED_PER_ARM = 3.0 / 0.6
"""Smallest peak hand speed relative to the hips for a punch, arm lengths per second."""
STRIKE_EXTENSION = 0.72
"""Smallest shoulder-to-hand distance at impact for a straight punch, in arm lengths."""
HOOK_MAX_EXTENSION = 0.82
"""A punch sweeping sideways with the arm short of this extension (arm lengths) is a hook."""
UPPERCUT_DIP = 0.04
"""Hand dip before rising into the target that marks an uppercut, in standing heights."""
BENT_STRIKE_EXTENSION = 0.45
"""Smallest shoulder-to-hand distance at impact for a hook or uppercut, in arm lengths."""
KICK_SPEED_PER_LEG = 3.5 / 0.9
"""Smallest peak foot speed relative to the hips for a kick, leg lengths per second."""
KICK_HEIGHT = 0.30
"""Smallest foot height at impact for a kick, in standing heights."""
HIGH_HEIGHT = 0.75
"""Impacts at or above this share of the standing height arrive high."""
HIGH_KICK_HEIGHT = 0.9
"""Kicks (their ankle at impact, below the striking instep) arrive high from this share up."""
LOW_HEIGHT = 0.45
"""Impacts below this share of the standing height arrive low."""
DUCK_DROP = 0.11
"""Head drop for a duck, in standing heights."""
HEAD_SHIFT = 0.045
"""Head shift on the hips, back or sideways, for a sway or slip, in standing heights."""
HEAD_SNAP_TILT = np.radians(24.0)
"""Backward tilt of the head (its own up axis) for a head snap, radians."""
STAGGER_BACK = 0.11
"""Hips pushed back, with the head thrown back, for a stagger, in standing heights."""
BODY_HIT_HANDS_DROP = 0.12
"""Both hands dropping this far with the trunk folding is a body hit, in standing heights."""
HAND_MOVE = 0.06
"""A hand leaving its start by this much is a hand defense, in standing heights."""
BLOCK_HOLD = 0.3
"""A hand held out at least this long blocks rather than parries, seconds."""
STEP_DISTANCE = 0.12
"""Hips travel for a step, in leg lengths."""
TURN_ANGLE = np.radians(20.0)
"""Heading change for a turn, radians."""
RUN_SPEED_PER_LEG = 1.6
"""Mean hips speed of a run, leg lengths per second."""
STRIDE_BRAKING = 0.8
"""A running step ending below this share of its starting hips speed is braking (``stop``)."""
IDLE_ENERGY = 0.15
"""Mean motion energy below this share of the take median is idle (hands down) or guard."""
UNKNOWN_CONFIDENCE = 0.4
"""Segments whose kind decision has a smaller confidence are labelled unknown."""


@dataclass(frozen=True)
class TakeFeatures:
    """Per-take arrays the classifier reads, computed once per take."""

    gpos: np.ndarray
    """``(F, J, 3)`` world joint positions, metres, floor at y = 0."""
    heading: np.ndarray
    """``(F,)`` smoothed facing heading, radians."""
    energy: np.ndarray
    """``(F,)`` motion energy, m^2/s^4."""
    fps: float
    """Frames per second."""
    stand_height: float
    """Standing head height above the floor, metres."""
    arm_m: float
    """Shoulder-to-hand length of a straight arm, metres."""
    leg_m: float
    """Hip-to-ankle length, metres."""
    lead_side: int
    """Which hand leads the stance over the take: 0 left (orthodox), 1 right (southpaw)."""
    head_up: np.ndarray | None = None
    """``(F, 3)`` world direction of the head joint's up axis (its rest +Y), or ``None``."""
    joint_names: tuple[str, ...] = ()
    """Joint names of the skeleton, for effector fields."""


def take_features(gpos: np.ndarray, heading: np.ndarray, energy: np.ndarray, fps: float,
                  joints: JointMap, head_up: np.ndarray | None = None,
                  joint_names: tuple[str, ...] = ()) -> TakeFeatures:
    """Per-take figures from floor-levelled positions ``(F, J, 3)`` metres and headings.

    ``head_up`` ``(F, 3)`` is the head's up axis in the world (for head snaps), optional.
    """
    stand = float(np.percentile(gpos[:, joints.head, 1], 90))
    arm = float(np.percentile(np.concatenate([
        np.linalg.norm(gpos[:, joints.left_hand] - gpos[:, joints.left_shoulder], axis=-1),
        np.linalg.norm(gpos[:, joints.right_hand] - gpos[:, joints.right_shoulder], axis=-1)]),
        99.5))
    leg = float(np.median(np.linalg.norm(gpos[:, joints.left_hip] - gpos[:, joints.left_foot],
                                         axis=-1)))
    forward = np.stack([np.sin(heading), np.cos(heading)], axis=-1)
    lead = [np.median(np.sum((gpos[:, foot][:, [0, 2]] - gpos[:, joints.hips][:, [0, 2]])
                             * forward, axis=-1))
            for foot in (joints.left_foot, joints.right_foot)]
    return TakeFeatures(gpos, heading, energy, fps, max(stand, 1e-3), max(arm, 1e-3),
                        max(leg, 1e-3), 0 if lead[0] >= lead[1] else 1, head_up,
                        tuple(joint_names))


@dataclass(frozen=True)
class Classification:
    """What :func:`classify_segment` decided about one segment."""

    kind: str
    label: str
    height: str = "none"
    direction: str = "none"
    range: str = "none"
    effector: str = ""
    hit_frame: int = -1
    reach_m: float = 0.0
    impact_speed: float = 0.0
    root_delta: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turn: float = 0.0
    confidence: float = 1.0
    protect: tuple[float, float] = (0.0, 0.0)


def _margin(value: float, threshold: float) -> float:
    """Confidence in [0, 1] of ``value >= threshold``: 0.5 at the threshold, 1 at twice it."""
    if threshold <= 0:
        return 1.0
    return float(np.clip(0.5 + 0.5 * (value - threshold) / threshold, 0.0, 1.0))


def _speed(points: np.ndarray, fps: float) -> np.ndarray:
    """Speed ``(N,)`` of ``(N, 3)`` points, metres per second."""
    if len(points) < 2:
        return np.zeros(len(points))
    return np.linalg.norm(np.gradient(points, axis=0), axis=-1) * fps


def _height_class(y: float, stand: float, kick: bool = False) -> str:
    """``high``, ``middle`` or ``low`` for an impact ``y`` metres up on a ``stand`` m performer."""
    ratio = y / stand
    high = HIGH_KICK_HEIGHT if kick else HIGH_HEIGHT
    return "high" if ratio >= high else "low" if ratio < LOW_HEIGHT else "middle"


def classify_segment(features: TakeFeatures, skeleton: Skeleton, joints: JointMap,
                     start: int, end: int, energy_median: float,
                     stride: tuple[bool, bool] = (False, False)) -> Classification:
    """Kind, label and figures of frames ``start`` to ``end`` (inclusive) of a take.

    ``stride`` says whether the segment's start and end cuts are support cuts (the segmenter
    found the body running there): such a segment is part of a run, setting off, running or
    braking to a halt. A decision whose confidence is below :data:`UNKNOWN_CONFIDENCE` comes
    back as kind and label ``unknown`` (keeping its root displacement, turn and confidence)
    rather than a guess.
    """
    decided = _decide(features, skeleton, joints, start, end, energy_median, stride)
    if decided.confidence < UNKNOWN_CONFIDENCE:
        return Classification("unknown", "unknown", root_delta=decided.root_delta,
                              turn=decided.turn, confidence=decided.confidence)
    return decided


def _decide(features: TakeFeatures, skeleton: Skeleton, joints: JointMap, start: int, end: int,
            energy_median: float, stride: tuple[bool, bool] = (False, False)) -> Classification:
    """The classifier's best decision for one segment, with its confidence."""
    fps = features.fps
    gpos = features.gpos[start:end + 1]
    origin = gpos[0, joints.hips]
    heading0 = float(features.heading[start])
    body = to_body_frame(gpos, origin, heading0)
    hips = body[:, joints.hips]
    root_delta = (float(hips[-1, 0]), 0.0, float(hips[-1, 2]))
    turn = turn_between(heading0, float(features.heading[end]))
    common = {"root_delta": root_delta, "turn": turn}
    stand, leg = features.stand_height, features.leg_m

    hips_travel = float(np.hypot(*root_delta[::2]))
    mean_hips_speed = float(np.mean(_speed(hips * np.array([1.0, 0.0, 1.0]), fps)))
    running = mean_hips_speed > RUN_SPEED_PER_LEG * leg
    # A running arm swing is fast but is no punch.
    attack = None if running else _best_attack(features, skeleton, joints, body, fps, start)
    if attack is not None:
        return Classification(**attack, **common)

    hips_y = body[:, joints.hips, 1]

    # Falls and rises first: nothing else moves the hips that far vertically.
    drop = float(hips_y[0] - hips_y.min())
    if drop > 0.35 * leg and hips_y[-1] < hips_y[0] - 0.3 * leg:
        return Classification("reaction", "knockdown", confidence=_margin(drop, 0.35 * leg),
                              **common)
    if hips_y[0] < hips_y.max() - 0.35 * leg and hips_y[0] < 0.6 * leg:
        return Classification("reaction", "getUp", confidence=0.8, **common)

    # One step of a run (cut at support centres): setting off from a stand, a running step,
    # or braking (slowing step by step down to the stance that ends the run).
    if any(stride):
        first_speed = float(np.mean(_speed(hips[: max(3, len(hips) // 4)], fps)))
        last_speed = float(np.mean(_speed(hips[-max(3, len(hips) // 4):], fps)))
        braking = last_speed < STRIDE_BRAKING * first_speed
        if stride[1] and (not stride[0] or not braking):
            return Classification("transition", "run", confidence=0.8, **common)
        return Classification("transition", "stop", confidence=0.8, **common)
    # Running and stopping move the head about the hips too: they come before evasions.
    if running:
        return Classification("transition", "run",
                              confidence=_margin(mean_hips_speed, RUN_SPEED_PER_LEG * leg),
                              **common)
    start_speed = float(np.mean(_speed(hips[: max(3, len(hips) // 4)], fps)))
    end_speed = float(np.mean(_speed(hips[-max(3, len(hips) // 4):], fps)))
    run_speed = RUN_SPEED_PER_LEG * leg
    if start_speed > 0.6 * run_speed and end_speed < 0.4 * start_speed:
        return Classification("transition", "stop",
                              confidence=_margin(start_speed, 0.6 * run_speed), **common)
    if end_speed > 0.8 * run_speed and mean_hips_speed > 0.5 * run_speed:
        # Setting off: slow at the start, running by the end.
        return Classification("transition", "run",
                              confidence=_margin(end_speed, 0.8 * run_speed), **common)
    # Turning swings the head about the hips too: a turn is judged before evasions.
    if abs(turn) >= TURN_ANGLE and abs(turn) * leg > hips_travel:
        return Classification("transition", "turnLeft" if turn > 0 else "turnRight",
                              confidence=_margin(abs(turn), TURN_ANGLE), **common)
    evasion = _head_or_hands(features, joints, body, start, end, heading0)
    if evasion is not None:
        return Classification(**evasion, **common)

    if hips_travel >= STEP_DISTANCE * leg:
        dx, dz = root_delta[0], root_delta[2]
        label = ("stepForward" if dz > 0 else "stepBack") if abs(dz) >= abs(dx) else \
            ("stepLeft" if dx > 0 else "stepRight")
        return Classification("transition", label,
                              confidence=_margin(hips_travel, STEP_DISTANCE * leg), **common)
    mean_energy = float(np.mean(features.energy[start:end + 1]))
    hands_up = float(np.mean([np.median(body[:, hand, 1]) for hand in
                              (joints.left_hand, joints.right_hand)])) / stand
    calm = mean_energy < IDLE_ENERGY * energy_median
    if calm and hands_up < 0.65:
        return Classification("idle", "idle", confidence=0.8, **common)
    confidence = 0.7 if hands_up >= 0.7 else 0.5
    return Classification("transition", "guard", confidence=confidence, **common)


def _best_attack(features: TakeFeatures, skeleton: Skeleton, joints: JointMap,
                 body: np.ndarray, fps: float, start: int) -> dict | None:
    """The strongest strike of the segment as Classification fields, or ``None``."""
    stand, arm, leg = features.stand_height, features.arm_m, features.leg_m
    hips = body[:, joints.hips]
    best: dict | None = None
    best_score = 0.0
    limbs = ((joints.left_hand, joints.left_shoulder, 0, "hand"),
             (joints.right_hand, joints.right_shoulder, 1, "hand"),
             (joints.left_foot, joints.left_hip, 0, "foot"),
             (joints.right_foot, joints.right_hip, 1, "foot"))
    for effector, base, side, limb in limbs:
        rel = body[:, effector] - hips
        speed = _speed(rel, fps)
        if len(speed) < 4:
            continue
        limb_len = arm if limb == "hand" else leg
        speed_limit = (STRIKE_SPEED_PER_ARM * arm) if limb == "hand" else KICK_SPEED_PER_LEG * leg
        peak = int(np.argmax(speed))
        if speed[peak] < speed_limit:
            continue
        extension = np.linalg.norm(body[:, effector] - body[:, base], axis=-1) / limb_len
        # Impact: the first frame after the speed peak where the limb reaches 95% of its
        # largest extension within 0.25 s, or the extension maximum itself.
        window_end = min(len(extension), peak + round(0.25 * fps) + 1)
        window_start = max(0, peak - round(0.1 * fps))
        window = extension[window_start:window_end]
        top = window_start + int(np.argmax(window))
        reach_ext = float(extension[top])
        hit = window_start + int(np.flatnonzero(window >= 0.95 * reach_ext)[0])
        if limb == "foot":
            # The standing leg is straightest before the kick: a kick lands where the foot
            # is highest.
            hit = window_start + int(np.argmax(body[window_start:window_end, effector, 1]))
            reach_ext = float(extension[hit])
        if limb == "hand" and reach_ext < BENT_STRIKE_EXTENSION:
            continue
        point = body[hit, effector]
        if limb == "foot" and point[1] < KICK_HEIGHT * stand:
            continue
        # Velocity direction over the last 0.1 s before impact, body frame.
        before = max(0, hit - round(0.1 * fps))
        travel = body[hit, effector] - body[before, effector]
        if np.linalg.norm(travel) < 1e-6:
            continue
        direction = travel / np.linalg.norm(travel)
        # The strike must go out from the body: forward or to the side at chest level.
        if direction[2] < -0.3 or point[2] < 0.1 * limb_len:
            continue
        # Both hands mirroring each other (jumping jacks, stretches) is not a punch.
        if limb == "hand":
            other = joints.right_hand if side == 0 else joints.left_hand
            other_speed = _speed(body[:, other] - hips, fps)
            if other_speed[peak] > 0.8 * speed[peak]:
                continue
        score = float(speed[peak] / speed_limit)
        if score <= best_score:
            continue
        lateral, up, forward = abs(direction[0]), direction[1], direction[2]
        if limb == "hand":
            bent = reach_ext < STRIKE_EXTENSION
            # An uppercut dips first and rises into the target.
            rel_y = rel[: hit + 1, 1]
            lowest = int(np.argmin(rel_y))
            dip = float(rel_y[0] - rel_y[lowest]) / stand
            rise = float(rel_y[-1] - rel_y[lowest]) / stand
            scoops = dip > UPPERCUT_DIP and rise > 0.5 * UPPERCUT_DIP and hit - lowest >= 2
            # Sideways share of the horizontal travel: a hook to the body drops as it sweeps.
            sideways = lateral / max(float(np.hypot(direction[0], direction[2])), 1e-6)
            if scoops or (up > 0.4 and up >= lateral):
                label, arrive = "uppercut", "upwards"
                margin = max(rise / UPPERCUT_DIP - 0.5, up - 0.4)
            elif lateral > 0.55 or (bent and lateral >= 0.3) or (
                    sideways > 0.45 and reach_ext < HOOK_MAX_EXTENSION):
                label, margin = "hook", lateral - 0.3
                arrive = "right" if direction[0] < 0 else "left"
            elif not bent:
                label = "jab" if side == features.lead_side else "straight"
                margin = forward - max(lateral, up)
                arrive = "middle"
            else:  # a bent arm driving forward: a short punch, hook or uppercut by its lean
                label = "uppercut" if up > lateral else "hook"
                arrive = "upwards" if label == "uppercut" else (
                    "right" if direction[0] < 0 else "left")
                margin = -0.15  # a guess between two labels: below the unknown line
            rng = "short" if label in ("hook", "uppercut") else "long"
        else:
            if lateral > forward:
                label, margin = "roundKick", lateral - forward
                arrive = "right" if direction[0] < 0 else "left"
            else:
                label, margin, arrive = "frontKick", forward - lateral, "middle"
            rng = "long"
        world_speed = _speed(features.gpos[:, effector][start:start + len(body)], fps)
        confidence = float(np.clip(min(_margin(score, 1.0) + 0.25, 0.5 + margin), 0.0, 1.0))
        best_score = score
        best = {"kind": "attack", "label": label,
                "height": _height_class(float(point[1]), stand, limb == "foot"),
                    "direction": arrive, "range": rng, "effector": skeleton.names[effector],
                    "hit_frame": int(hit), "reach_m": float(np.hypot(point[0], point[2])),
                    "impact_speed": float(world_speed[hit]), "confidence": confidence}
    return best


def _head_or_hands(features: TakeFeatures, joints: JointMap, body: np.ndarray, start: int,
                   end: int, heading0: float) -> dict | None:
    """A reaction (head snap, body hit, stagger) or a defense (duck, sway, slip, parry, block)
    as Classification fields, or ``None``. Distances are in standing heights."""
    fps, stand = features.fps, features.stand_height
    if len(body) < 4:
        return None
    hips = body[:, joints.hips]
    head = (body[:, joints.head] - body[0, joints.head]) / stand
    head_on_hips = ((body[:, joints.head] - hips) - (body[0, joints.head] - hips[0])) / stand
    hands = {side: (body[:, hand] - body[0, hand]) / stand
             for side, hand in (("left", joints.left_hand), ("right", joints.right_hand))}
    hands_drop = min(-float(h[:, 1].min()) for h in hands.values())
    hips_back = -float((hips[:, 2] - hips[0, 2]).min()) / stand
    tilt_back = 0.0
    if features.head_up is not None:
        up = to_body_frame(features.head_up[start:end + 1], np.zeros(3), heading0)
        tilt = np.arctan2(-up[:, 2], up[:, 1])
        tilt_back = float(np.max(tilt - tilt[0]))

    drop = -float(head[:, 1].min())
    # Sways and slips move the head on the hips (a step moves both together).
    back = -float(head_on_hips[:, 2].min())
    lateral = float(head_on_hips[np.argmax(np.abs(head_on_hips[:, 0])), 0])
    if tilt_back > HEAD_SNAP_TILT:
        return {"kind": "reaction", "label": "headSnap", "height": "high", "direction": "middle",
                    "effector": _name(features, joints.head), "confidence": _margin(tilt_back, HEAD_SNAP_TILT)}
    if hips_back > STAGGER_BACK and float(head_on_hips[:, 2].min()) < -0.03:
        return {"kind": "reaction", "label": "stagger", "height": "high", "direction": "middle",
                    "confidence": _margin(hips_back, STAGGER_BACK)}
    if drop > DUCK_DROP:
        lowest = int(np.argmin(head[:, 1]))
        return {"kind": "defense", "label": "duck", "height": "high",
                    "direction": "right" if head[lowest, 0] > 0 else "left",
                    "effector": _name(features, joints.head), "confidence": _margin(drop, DUCK_DROP),
                    "protect": _interval_above(-head[:, 1], 0.5 * drop, fps)}
    if hands_drop > BODY_HIT_HANDS_DROP and drop > 0.5 * BODY_HIT_HANDS_DROP * 0.5:
        return {"kind": "reaction", "label": "bodyHit", "height": "middle", "direction": "middle",
                    "confidence": _margin(hands_drop, BODY_HIT_HANDS_DROP)}
    if back > HEAD_SHIFT and back > abs(lateral):
        return {"kind": "defense", "label": "swayBack", "height": "high", "direction": "middle",
                    "effector": _name(features, joints.head), "confidence": _margin(back, HEAD_SHIFT),
                    "protect": _interval_above(-head_on_hips[:, 2], 0.5 * back, fps)}
    if abs(lateral) > HEAD_SHIFT:
        amount = head_on_hips[:, 0] * np.sign(lateral)
        return {"kind": "defense", "label": "slipLeft" if lateral > 0 else "slipRight",
                    "height": "high", "direction": "middle", "effector": _name(features, joints.head),
                    "confidence": _margin(abs(lateral), HEAD_SHIFT),
                    "protect": _interval_above(amount, 0.5 * abs(lateral), fps)}
    # Hands: how far each moved from its start, and for how long it stayed out.
    reach = {side: np.linalg.norm(h, axis=-1) for side, h in hands.items()}
    moved = {side: float(r.max()) for side, r in reach.items()}
    main = max(moved, key=moved.get)
    other = "right" if main == "left" else "left"
    if moved[main] < HAND_MOVE:
        return None
    out_frames = reach[main] >= 0.5 * moved[main]
    held = float(out_frames.sum()) / fps
    peak = hands[main][int(np.argmax(reach[main]))]
    hand_joint = joints.left_hand if main == "left" else joints.right_hand
    protect = _interval_mask(out_frames, fps)
    if moved[other] >= HAND_MOVE and float(min(hands["left"][:, 1].max(),
                                                 hands["right"][:, 1].max())) > 0.5 * HAND_MOVE:
        return {"kind": "defense", "label": "block", "height": "high", "direction": "middle",
                    "effector": _name(features, hand_joint), "confidence": _margin(held, BLOCK_HOLD),
                    "protect": protect}
    toward_midline = (peak[0] < 0) if main == "left" else (peak[0] > 0)
    if held < BLOCK_HOLD and toward_midline and abs(peak[0]) > 0.6 * moved[main]:
        return {"kind": "defense", "label": "parry", "height": "high", "direction": "middle",
                    "effector": _name(features, hand_joint),
                    "confidence": _margin(abs(peak[0]), HAND_MOVE), "protect": protect}
    if held >= BLOCK_HOLD and moved[other] < 0.5 * HAND_MOVE:
        return {"kind": "defense", "label": "block",
                    "height": "middle" if peak[1] < -0.5 * HAND_MOVE else "high", "direction": main,
                    "effector": _name(features, hand_joint), "confidence": _margin(held, BLOCK_HOLD),
                    "protect": protect}
    return None


def _name(features: TakeFeatures, joint: int) -> str:
    """Name of joint index ``joint`` for effector fields (``""`` when names are unknown)."""
    return features.joint_names[joint] if joint < len(features.joint_names) else ""


def _interval_above(amount: np.ndarray, level: float, fps: float) -> tuple[float, float]:
    """Seconds from the first to the last frame where ``amount`` is at least ``level``."""
    return _interval_mask(amount >= level, fps)


def _interval_mask(mask: np.ndarray, fps: float) -> tuple[float, float]:
    """Seconds of the first and last True frame of ``mask`` (``(0, 0)`` when none)."""
    frames = np.flatnonzero(mask)
    if frames.size == 0:
        return (0.0, 0.0)
    return (float(frames[0] / fps), float(frames[-1] / fps))


def smooth_positions(gpos: np.ndarray, fps: float, seconds: float = 0.015) -> np.ndarray:
    """``(F, J, 3)`` positions Gaussian-smoothed over ``seconds`` (sigma) against capture noise."""
    return gaussian_filter1d(gpos, max(seconds * fps, 1e-3), axis=0, mode="nearest")
