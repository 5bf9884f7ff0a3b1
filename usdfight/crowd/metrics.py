"""Figures of a solved crowd: how often fighters switch opponents, how long they wait, and
how close fighters of different groups come (they do not see each other).

These go into ``BoutResult.stats["crowd"]`` and the crowd benchmark. Every figure is
computed from the saved pieces and motions, so it is the same for any backend.
"""

from __future__ import annotations

import itertools

import numpy as np

from usdfight import records
from usdfight.rules import eligibility


def longest_run(flags: np.ndarray) -> int:
    """Length of the longest run of True along axis 0 of ``(F, ...)``, maximised over the
    other axes; 0 when none."""
    flags = np.asarray(flags, dtype=bool).reshape(flags.shape[0], -1)
    best = 0
    current = np.zeros(flags.shape[1], dtype=np.int64)
    for row in flags:
        current = np.where(row, current + 1, 0)
        best = max(best, int(current.max(initial=0)))
    return best


def out_of_reach_frames(motions: list[records.FighterMotion], fighters: list[records.Fighter],
                        radius: float, stride: int = 1) -> np.ndarray:
    """``(F', N)`` bool per sampled frame: the fighter has no opponent within ``radius``
    metres while some opponent of it is out of reach of everyone too (a free opponent it is
    not fighting). Frames are sampled every ``stride``."""
    allowed = eligibility(fighters)
    floor = np.stack([m.lpos[::stride, 0, :][:, [0, 2]] for m in motions], axis=1)  # (F', N, 2)
    out = np.zeros(floor.shape[:2], dtype=bool)
    for f in range(floor.shape[0]):
        gaps = np.linalg.norm(floor[f, :, None, :] - floor[f, None, :, :], axis=-1)
        in_reach = (gaps <= radius) & allowed
        alone = ~in_reach.any(axis=1)
        out[f] = alone & (allowed & alone[None, :]).any(axis=1)
    return out


BODY_CONTACT_M = 0.6
"""Hips closer than this belong to bodies that touch: fighters of different groups that come
this close pass through each other (no group's planner sees the other)."""


def closest_across_groups(window_pieces: list[list], motions: list[records.FighterMotion],
                          windows, stride: int = 1,
                          contact: float = BODY_CONTACT_M) -> tuple[float, float]:
    """How close fighters of different fight groups come: ``(smallest hips distance in
    metres, share of sampled frames with some such pair under contact metres)``, over frames
    sampled every ``stride`` (each window's groups, idle fighters counted apart)."""
    from usdfight.motion.skeleton import fk

    order = {m.fighter: i for i, m in enumerate(motions)}
    frames = np.arange(0, motions[0].lrot.shape[0], stride) if motions else np.zeros(0, int)
    if len(motions) < 2 or not len(frames):
        return float("inf"), 0.0
    hips = np.stack([fk(m.lrot[frames], m.lpos[frames], m.skeleton.parents)[1]
                     [:, m.joints.hips][:, [0, 2]] for m in motions], axis=1)  # (F', N, 2)
    group = np.full((len(frames), len(motions)), -1, dtype=np.int64)
    for pieces, window in zip(window_pieces, windows):
        rows = (frames >= window.start) & (frames <= window.stop)
        for g, piece in enumerate(pieces):
            for member in piece.members:
                group[rows, order[member]] = window.index * 100_000 + g
    closest = float("inf")
    touching = 0
    for f in range(len(frames)):
        gaps = np.linalg.norm(hips[f, :, None] - hips[f, None], axis=-1)
        apart = group[f, :, None] != group[f, None, :]
        if apart.any():
            nearest = float(gaps[apart].min())
            closest = min(closest, nearest)
            touching += nearest < contact
    return closest, touching / len(frames)


def crowd_figures(window_pieces: list[list], fighters: list[records.Fighter],
                  motions: list[records.FighterMotion], settings, windows) -> dict:
    """Figures of a crowd solve: windows, groups per window, opponent switches, the longest
    idle and out-of-reach times (seconds) while an opponent was free."""
    paths = [f.path for f in fighters]
    allowed = eligibility(fighters)
    index = {p: i for i, p in enumerate(paths)}
    groups_per_window = [sum(1 for piece in pieces if not piece.idle) for pieces in window_pieces]
    opponents_per_window = []
    idle_per_window = []
    for pieces in window_pieces:
        opponents: dict[str, frozenset] = {}
        idle = np.zeros(len(paths), dtype=bool)
        for piece in pieces:
            for member in piece.members:
                if piece.idle:
                    idle[index[member]] = True
                    continue
                opponents[member] = frozenset(
                    other for other in piece.members if allowed[index[member], index[other]])
        opponents_per_window.append(opponents)
        idle_per_window.append(idle)
    switches = 0
    switching = set()
    for before, after in itertools.pairwise(opponents_per_window):
        for path in sorted(set(before) & set(after)):
            if before[path] != after[path]:
                switches += 1
                switching.add(path)
    # Idle with a free opponent: idle in a window while an eligible opponent was idle too.
    idle_matrix = np.array(idle_per_window) if idle_per_window else np.zeros((0, len(paths)))
    waiting = idle_matrix & (idle_matrix[:, None, :] & allowed[None]).any(axis=2) \
        if idle_matrix.size else idle_matrix
    window_seconds = np.array([(w.stop - w.start) / settings.fps for w in windows])
    longest_idle = 0.0
    for i in range(len(paths)):
        run = 0.0
        for w in range(waiting.shape[0]):
            run = run + window_seconds[w] if waiting[w, i] else 0.0
            longest_idle = max(longest_idle, run)
    stride = max(round(settings.fps / 10), 1)
    reach = out_of_reach_frames(motions, fighters, settings.grouping_radius, stride)
    closest, touching = closest_across_groups(window_pieces, motions, windows, stride)
    return {
        "windows": len(window_pieces),
        "groups_per_window": groups_per_window,
        "opponent_switches": switches,
        "fighters_switching": len(switching),
        "longest_idle_with_free_opponent_s": round(float(longest_idle), 6),
        "longest_out_of_reach_with_free_opponent_s":
            round(longest_run(reach) * stride / settings.fps, 6),
        "closest_hips_across_groups_m": round(closest, 6) if np.isfinite(closest) else None,
        "share_frames_bodies_touch_across_groups": round(touching, 6),
    }
