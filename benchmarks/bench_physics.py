"""Contact physics on vs off: every figure of issue 7's "done when" list, side by side.

Input: two real CMU boxing takes (subjects 14 and 13, ../shared/mocap) staged face to face
``--gap`` metres apart (hips to hips; 0.6 m tangles their legs, 0.85 m is about the
planner's preferred distance), so the kinematic bodies pass through each other, with a
synthetic head hit every ``--hit-every`` seconds (alternately, 7 m/s). Run:

    /work/venv/bin/python benchmarks/bench_physics.py [--seconds 20] [--gap 0.6 0.85]

Figures are measured on the written joint arrays (forward kinematics of the output local
rotations and translations); the kinematic column is the staged input itself.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from usdfight.analysis.contacts import foot_contacts
from usdfight.analysis.joints import detect_joints
from usdfight.motion.bvh import read_bvh
from usdfight.motion.skeleton import fk
from usdfight.physics import metrics
from usdfight.physics.bodies import body_capsules, max_penetration
from usdfight.physics.solver import simulate_particles
from usdfight.physics.staging import face_to_face, head_hits

MOCAP = REPO.parent / "shared" / "mocap"
TAKES = ("cmu_14_01_boxing_subject14.bvh", "cmu_13_17_boxing_subject13.bvh")


def measure(sources, gap: float, seconds: float, hit_every: float) -> list[tuple]:
    """``(figure, off, on, goal)`` rows for the two takes staged ``gap`` metres apart."""
    fps = sources[0].fps
    frames = int(seconds * fps)
    joints = [detect_joints(c.skeleton) for c in sources]
    motions = face_to_face(sources[0].slice(0, frames), joints[0], sources[1].slice(0, frames),
                           joints[1], gap)
    times = list(np.arange(hit_every, seconds - 0.5, hit_every))
    events = head_hits(motions, times, fps)
    bodies = [body_capsules(m.skeleton, m.joints) for m in motions]
    planned = [fk(m.lrot, m.lpos, m.skeleton.parents)[1] for m in motions]
    support = [foot_contacts(g, fps, m.joints) for g, m in zip(planned, motions)]

    simulate_particles([m for m in motions], events[:1], fps, support)  # compile, warm caches
    start = time.process_time()
    physical, particles = simulate_particles(motions, events, fps, support)
    cpu = time.process_time() - start
    unstruck = simulate_particles(motions, [], fps, support)[0]
    written = [fk(m.lrot, m.lpos, m.skeleton.parents)[1] for m in physical]
    written_unstruck = [fk(m.lrot, m.lpos, m.skeleton.parents)[1] for m in unstruck]
    fighter_seconds = len(motions) * frames / fps
    rows = []

    def row(name, off, on, goal):
        rows.append((name, float(off), float(on), goal))

    pen_off = max_penetration(bodies, planned)
    pen_on = max_penetration(bodies, written)
    row("max capsule penetration, cm", 100 * pen_off.max(), 100 * pen_on.max(), "<= 2")
    row("frames with penetration > 2 cm", (pen_off > 0.02).sum(), (pen_on > 0.02).sum(), "0")
    row("written joints vs particles, max cm", np.nan,
        100 * max(np.linalg.norm(w - p, axis=-1).max() for w, p in zip(written, particles)),
        "<= 1")
    lengths = [np.linalg.norm(m.lpos[0], axis=-1) for m in motions]
    row("bone length error, max %",
        100 * max(metrics.bone_length_error(g, m.skeleton.parents, n)
                  for g, m, n in zip(planned, motions, lengths)),
        100 * max(metrics.bone_length_error(g, m.skeleton.parents, n)
                  for g, m, n in zip(written, motions, lengths)), "<= 0.5")
    for joint, label in (("toe", "ball of foot (pinned)"), ("ankle", "ankle (heel may roll)")):
        off = np.concatenate([metrics.support_drift(g, s, m.joints, joint)
                              for g, s, m in zip(planned, support, motions)])
        on = np.concatenate([metrics.support_drift(g, s, m.joints, joint)
                             for g, s, m in zip(written, support, motions)])
        row(f"support {label} drift/phase, max cm", 100 * off.max(), 100 * on.max(), "< 1")
        row(f"support {label} drift/phase, p95 cm", 100 * np.percentile(off, 95),
            100 * np.percentile(on, 95), "< 1")
        row(f"support {label} phases drifting >= 1 cm", (off >= 0.01).sum(),
            (on >= 0.01).sum(), f"0 of {off.size}")
    limits = []
    for source, before, after in zip(sources, motions, physical):
        every = metrics.angular_speeds(source.lrot, fps)
        keep = metrics.away_from_hits(frames, fps, events, before.fighter)[1:]
        limits.append((np.percentile(every, 99.9), every.max(),
                       metrics.angular_speeds(before.lrot, fps)[keep],
                       metrics.angular_speeds(after.lrot, fps)[keep]))
    row("joint speed samples > source p99.9 (off hits)",
        sum((off > p999).sum() for p999, _, off, _ in limits),
        sum((on > p999).sum() for p999, _, _, on in limits), "as kinematic")
    row("  of them where kinematic is under it (physics-made)", 0,
        sum(((on > p999) & (off <= p999)).sum() for p999, _, off, on in limits), "0")
    row("joint speed p99.9 / source p99.9 (off hits)",
        max(np.percentile(off, 99.9) / p999 for p999, _, off, _ in limits),
        max(np.percentile(on, 99.9) / p999 for p999, _, _, on in limits), "<= 1")
    row("joint speed max / source max (off hits)",
        max(off.max() / top for _, top, off, _ in limits),
        max(on.max() / top for _, top, _, on in limits), "<= 1")
    index = {m.fighter: i for i, m in enumerate(motions)}
    pushes = np.array([[metrics.head_push_along_impulse(g[index[e.target]],
                                                        motions[index[e.target]].joints, e, fps)
                        for e in events] for g in (planned, written)])
    row("head push along impulse in 0.1 s, mean cm", 100 * pushes[0].mean(),
        100 * pushes[1].mean(), "on > off")
    row("head hits where head moves more than kinematic", np.nan,
        (pushes[1] > pushes[0]).sum(), f"{len(events)} of {len(events)}")
    residual = []
    for event in events:
        target = index[event.target]
        k = min(round((event.time + 0.3) * fps), frames - 1)
        residual.append(np.linalg.norm(written[target][k] - written_unstruck[target][k],
                                       axis=-1).max())
    row("hit's own offset 0.3 s after it (vs no hit), max cm", 0.0, 100 * max(residual), "small")
    row("CPU ms per fighter-second", np.nan, 1000 * cpu / fighter_seconds, "<= 10")
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--gap", type=float, nargs="+", default=[0.6, 0.85])
    parser.add_argument("--hit-every", type=float, default=2.0)
    args = parser.parse_args()
    paths = [MOCAP / name for name in TAKES]
    if not all(p.is_file() for p in paths):
        print(f"CMU takes not found in {MOCAP}; nothing to measure", file=sys.stderr)
        return 2
    sources = [read_bvh(p) for p in paths]
    tables = [measure(sources, gap, args.seconds, args.hit_every) for gap in args.gap]
    print(f"CMU 14_01 vs 13_17 face to face, {args.seconds:g} s at {sources[0].fps:g} fps, "
          f"a 7 m/s head hit every {args.hit_every:g} s; off = kinematic, on = physics")
    header = "".join(f"{f'off @{g:g} m':>12s}{f'on @{g:g} m':>11s}" for g in args.gap)
    print(f"{'figure':52s}{header}  goal")
    for r, name in enumerate(t[0] for t in tables[0]):
        cells = "".join(f"{t[r][1]:12.3f}{t[r][2]:11.3f}" for t in tables)
        print(f"{name:52s}{cells}  {tables[0][r][3]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
