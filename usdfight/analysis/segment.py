"""Segmentation of a take into actions (paper section 3).

The paper cuts "at the center of double support phase", except where "the sum of squares
of the acceleration of the joints is large", because the body is then mid-action. Here:

1. **Double-support cuts**: the centre frame of every double-support phase (both feet in
   contact, :func:`usdfight.analysis.contacts.foot_contacts`) is a candidate.
2. **Acceleration veto**: double-support frames where the body's motion energy (sum over
   joints of squared joint acceleration, positions smoothed over :data:`SMOOTH_SECONDS`)
   exceeds :data:`VETO_PER_MEDIAN` times the take's median energy are not cut: the body is
   mid-action. The threshold is relative to the take, so a calm and a frantic performer
   both cut where they are calmest. Frames whose pose (body frame) is far from the
   performer's guard (the median calm double-support pose of the take) are not cut either:
   a held block or a crouch is calm but mid-action (poses of the upper body: footwork
   between punches moves the legs, not the guard). "Far" is beyond the take's median
   distance of calm double-support poses from the guard, or :data:`GUARD_RMS_PER_HEIGHT`
   standing heights, whichever is larger. Each remaining stretch of double support is a
   candidate cut at its centre. Between the punches of a combination the body passes right
   through its guard (within :data:`GUARD_SNAP_PER_HEIGHT`) with the arms still
   braking; there the energy limit is :data:`COMBINATION_VETO` instead.
3. **Support cuts** (running): where the take goes :data:`RUN_GAP_SECONDS` or more without
   any double support while the hips travel (:data:`RUN_SPEED_PER_LEG`), the centre of each single-support phase (one foot down) in that
   stretch is a candidate instead, with no veto: a runner is never still.
4. **Spacing**: candidates are taken calmest first and kept when at least
   :data:`MIN_ACTION_SECONDS` from every kept cut.
5. **Maximum length**: a segment longer than :data:`MAX_ACTION_SECONDS` is split at the
   centre of its calmest hold (preferring double-support frames) at least the minimum length from its
   ends, until none is too long. Edge segments shorter than the minimum are trimmed.

Every time is in seconds and every speed-like figure per second, so the frame rate does not
change the answer. Consecutive actions share their boundary frame (the end pose of one is
the start pose of the next), which is what the action-level motion graph needs.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

SMOOTH_SECONDS = 0.025
"""Gaussian smoothing of joint positions before differentiating, seconds (sigma)."""
ENERGY_SMOOTH_SECONDS = 0.03
"""Gaussian smoothing of the energy curve, seconds (sigma)."""
VETO_PER_MEDIAN = 0.6
"""Double-support frames are not cut where the energy exceeds this times the take median."""
GUARD_RMS_PER_HEIGHT = 0.01
"""Poses within this RMS distance of the guard (in standing heights) are always near it."""
GUARD_SNAP_PER_HEIGHT = 0.008
"""Upper-body poses within this RMS distance of the guard (standing heights) are right in
the guard."""
COMBINATION_VETO = 3.0
"""Right in the guard, double support is cut up to this times the take's median energy."""
RUN_GAP_SECONDS = 0.6
"""Stretches this long without double support are cut at single-support centres, seconds."""
RUN_SPEED_PER_LEG = 1.5 / 0.9
"""... when the hips travel at least this fast on average over the stretch, leg lengths per
second (1.5 m/s for a 0.9 m leg), so a boxer bouncing on the spot is not a runner."""
HOLD_PER_MINIMUM = 3.0
"""Inside a cuttable stretch, the hold is where the energy is within this factor of the
stretch's minimum (plus :data:`HOLD_MARGIN` take medians); the cut is at its centre."""
HOLD_MARGIN = 0.05
"""Energy margin of the hold above the stretch's minimum, take medians."""
MIN_ACTION_SECONDS = 0.35
"""Shortest action and smallest spacing of cuts, seconds."""
MIN_RUN_ACTION_SECONDS = 0.25
"""Smallest spacing of support cuts while running, seconds (a stride is short)."""
MAX_ACTION_SECONDS = 2.9
"""Longest action before it is split at its calmest frame, seconds (below the 3 s limit)."""

CUT_RULES = ("doubleSupport", "support", "maxLength", "takeStart", "takeEnd")
"""Why a boundary is where it is."""


@dataclass(frozen=True)
class Segmentation:
    """Cuts of one take and why each was made."""

    cuts: np.ndarray
    """``(K,)`` boundary frames, increasing; action i runs from ``cuts[i]`` to ``cuts[i+1]``."""
    rules: tuple[str, ...]
    """Rule of each cut, from :data:`CUT_RULES`."""
    energy: np.ndarray
    """``(F,)`` motion energy per frame (sum of squared joint accelerations), m^2/s^4."""

    def segments(self) -> list[tuple[int, int]]:
        """``(start, end)`` frames of each action, inclusive, sharing boundaries."""
        return [(int(a), int(b)) for a, b in zip(self.cuts[:-1], self.cuts[1:])]

    def rule_counts(self) -> dict[str, int]:
        """How many cuts each rule made."""
        return {rule: self.rules.count(rule) for rule in CUT_RULES if rule in self.rules}


def motion_energy(gpos: np.ndarray, fps: float) -> np.ndarray:
    """``(F,)`` sum over joints of squared acceleration of ``(F, J, 3)`` positions, m^2/s^4."""
    if gpos.shape[0] < 3:
        return np.zeros(gpos.shape[0])
    smooth = gaussian_filter1d(gpos, SMOOTH_SECONDS * fps, axis=0, mode="nearest")
    accel = np.gradient(np.gradient(smooth, axis=0), axis=0) * fps * fps
    energy = np.sum(accel * accel, axis=(1, 2))
    return gaussian_filter1d(energy, ENERGY_SMOOTH_SECONDS * fps, mode="nearest")


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` frames, inclusive, of each run of True in a ``(F,)`` bool mask."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist()))


def guard_distance(poses: np.ndarray, candidates: np.ndarray,
                   stand_height: float) -> tuple[np.ndarray, float]:
    """RMS distance ``(F,)`` of poses ``(F, J, 3)`` (body frame, metres) from the guard pose,
    and the distance within which a pose counts as near the guard, metres.

    The guard is the median of the ``candidates`` poses (calm double support); near is
    within the median candidate distance or :data:`GUARD_RMS_PER_HEIGHT` standing heights.
    """
    if not candidates.any():
        return np.zeros(poses.shape[0]), 0.0
    guard = np.median(poses[candidates], axis=0)
    distance = np.sqrt(np.mean(np.sum((poses - guard) ** 2, axis=-1), axis=-1))
    limit = max(float(np.median(distance[candidates])), GUARD_RMS_PER_HEIGHT * stand_height)
    return distance, limit


def segment_take(gpos: np.ndarray, fps: float, contacts: np.ndarray, hips: int = 0,
                 leg_m: float = 0.9, poses: np.ndarray | None = None,
                 stand_height: float = 1.7) -> Segmentation:
    """Cut a take into actions: positions ``(F, J, 3)`` metres, ``contacts`` ``(F, 2)`` bool.

    ``hips`` is the hips joint index and ``leg_m`` the leg length in metres (for the running
    test); ``poses`` ``(F, K, 3)`` the body-frame poses of the joints the guard is judged on
    (the upper body) and ``stand_height`` metres (for the guard test, skipped when ``poses``
    is ``None``).
    """
    frame_count = gpos.shape[0]
    energy = motion_energy(gpos, fps)
    median = float(np.median(energy)) if frame_count else 0.0
    # A take that is still most of the time has a zero median: fall back to a share of the mean.
    scale = max(median, 1e-3 * float(np.mean(energy)) if frame_count else 0.0, 1e-12)
    calm = energy / scale
    double = np.all(contacts, axis=1)
    single = np.any(contacts, axis=1) & ~double

    candidates: dict[int, str] = {}
    # The double-support phase with its high-acceleration frames taken out: each remaining
    # calm stretch of double support is cut at its centre.
    cuttable = double & (calm <= VETO_PER_MEDIAN)
    if poses is not None:
        distance, limit = guard_distance(poses, cuttable, stand_height)
        # Combinations: between two punches the body passes back through its guard with the
        # arms still braking, so a pose right in the guard is cut at a higher energy.
        in_guard = double & (distance <= GUARD_SNAP_PER_HEIGHT * stand_height) & \
            (calm <= COMBINATION_VETO)
        cuttable = (cuttable & (distance <= limit)) | in_guard
    for first, last in runs(cuttable):
        # The stillest part of the stretch (the hold), not the settling end of an action.
        stretch = calm[first:last + 1]
        hold = stretch <= HOLD_PER_MINIMUM * float(stretch.min()) + HOLD_MARGIN
        hold_first, hold_last = max(runs(hold), key=lambda r: (r[1] - r[0], -r[0]))
        candidates[first + (hold_first + hold_last) // 2] = "doubleSupport"
    run_gap = round(RUN_GAP_SECONDS * fps)
    hips_speed = np.zeros(frame_count)
    if frame_count > 1:
        hips_speed = np.linalg.norm(np.gradient(gpos[:, hips, [0, 2]], axis=0), axis=-1) * fps
    for first, last in runs(~double):
        if last - first + 1 < run_gap:
            continue
        if np.mean(hips_speed[first:last + 1]) < RUN_SPEED_PER_LEG * leg_m:
            continue
        for s_first, s_last in runs(single[first:last + 1]):
            candidates.setdefault(first + (s_first + s_last) // 2, "support")

    min_gap = MIN_ACTION_SECONDS * fps
    run_min_gap = MIN_RUN_ACTION_SECONDS * fps
    kept: list[int] = []
    for frame in sorted(candidates, key=lambda f: (calm[f], f)):
        gap = run_min_gap if candidates[frame] == "support" else min_gap
        if frame < gap or frame > frame_count - 1 - gap:
            continue
        if all(abs(frame - other) >= (run_min_gap if candidates[other] == "support"
                                      and candidates[frame] == "support" else gap)
               for other in kept):
            kept.append(frame)
    cuts = {0: "takeStart", frame_count - 1: "takeEnd"}
    cuts.update({frame: candidates[frame] for frame in kept})
    cuts = _split_long(cuts, calm, double, fps)
    frames = np.array(sorted(cuts), dtype=np.int64)
    return Segmentation(frames, tuple(cuts[int(f)] for f in frames), energy)


def _split_long(cuts: dict[int, str], calm: np.ndarray, double: np.ndarray,
                fps: float) -> dict[int, str]:
    """Add ``maxLength`` cuts until no segment is longer than :data:`MAX_ACTION_SECONDS`."""
    max_len = MAX_ACTION_SECONDS * fps
    min_len = round(MIN_ACTION_SECONDS * fps)
    # Frames outside double support cost more than any calm double-support frame.
    cost = calm + np.where(double, 0.0, 1.0 + float(np.max(calm, initial=0.0)))
    pending = sorted(cuts)
    out = dict(cuts)
    while True:
        frames = sorted(out)
        long_pairs = [(a, b) for a, b in itertools.pairwise(frames) if b - a > max_len]
        if not long_pairs:
            return out
        for a, b in long_pairs:
            inner = np.arange(a + min_len, b - min_len + 1)
            if inner.size == 0:
                continue
            # The centre of the calmest hold (a knockdown cut while lying still), not
            # wherever the sway happens to be least.
            inner_cost = cost[inner]
            lowest = float(inner_cost.min())
            hold = inner_cost <= HOLD_PER_MINIMUM * lowest + HOLD_MARGIN
            hold_first, hold_last = max(runs(hold), key=lambda r: (r[1] - r[0], -r[0]))
            out[int(inner[(hold_first + hold_last) // 2])] = "maxLength"
        if pending == sorted(out):
            return out
        pending = sorted(out)
