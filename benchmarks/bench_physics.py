"""Contact physics on vs off: every figure of issue 7's "done when" list, side by side.

Input: two real CMU boxing takes (subjects 14 and 13, ../shared/mocap) staged face to face
``--gap`` metres apart (hips to hips), so the kinematic bodies pass through each other,
with a synthetic head hit every ``--hit-every`` seconds (alternately, 7 m/s). Run:

    /work/venv/bin/python benchmarks/bench_physics.py [--seconds 20] [--gap 0.6]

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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--gap", type=float, default=0.6)
    parser.add_argument("--hit-every", type=float, default=2.0)
    args = parser.parse_args()
    paths = [MOCAP / name for name in TAKES]
    if not all(p.is_file() for p in paths):
        print(f"CMU takes not found in {MOCAP}; nothing to measure", file=sys.stderr)
        return 2
    sources = [read_bvh(p) for p in paths]
    fps = sources[0].fps
    frames = int(args.seconds * fps)
    joints = [detect_joints(c.skeleton) for c in sources]
    motions = face_to_face(sources[0].slice(0, frames), joints[0], sources[1].slice(0, frames),
                           joints[1], args.gap)
    times = list(np.arange(args.hit_every, args.seconds - 0.5, args.hit_every))
    events = head_hits(motions, times, fps)
    bodies = [body_capsules(m.skeleton, m.joints) for m in motions]
    planned = [fk(m.lrot, m.lpos, m.skeleton.parents)[1] for m in motions]
    support = [foot_contacts(g, fps, m.joints) for g, m in zip(planned, motions)]

    simulate_particles([m for m in motions], events[:1], fps, [s[:] for s in support])  # compile
    start = time.process_time()
    physical, particles = simulate_particles(motions, events, fps, support)
    cpu = time.process_time() - start
    written = [fk(m.lrot, m.lpos, m.skeleton.parents)[1] for m in physical]
    fighter_seconds = len(motions) * frames / fps

    rows = []

    def row(name, off, on, goal):
        rows.append((name, off, on, goal))

    row("max capsule penetration, cm", 100 * max_penetration(bodies, planned).max(),
        100 * max_penetration(bodies, written).max(), "<= 2")
    row("frames with penetration > 2 cm", float((max_penetration(bodies, planned) > 0.02).sum()),
        float((max_penetration(bodies, written) > 0.02).sum()), "0")
    row("written joints vs particles, max cm", float("nan"),
        100 * max(np.linalg.norm(w - p, axis=-1).max() for w, p in zip(written, particles)),
        "<= 1")
    lengths = [np.linalg.norm(m.lpos[0], axis=-1) for m in motions]
    row("bone length error, max %",
        100 * max(metrics.bone_length_error(g, m.skeleton.parents, n)
                  for g, m, n in zip(planned, motions, lengths)),
        100 * max(metrics.bone_length_error(g, m.skeleton.parents, n)
                  for g, m, n in zip(written, motions, lengths)), "<= 0.5")
    for joint in ("toe", "ankle"):
        off = np.concatenate([metrics.support_drift(g, s, m.joints, joint)
                              for g, s, m in zip(planned, support, motions)])
        on = np.concatenate([metrics.support_drift(g, s, m.joints, joint)
                             for g, s, m in zip(written, support, motions)])
        row(f"support {joint} drift per phase, max cm", 100 * off.max(), 100 * on.max(), "< 1")
        row(f"support {joint} drift per phase, p95 cm", 100 * np.percentile(off, 95),
            100 * np.percentile(on, 95), "< 1")
    limit_rows = []
    for source, before, after in zip(sources, motions, physical):
        limit = np.percentile(metrics.angular_speeds(source.lrot, fps), 99.9)
        keep = metrics.away_from_hits(frames, fps, events, before.fighter)[1:]
        off = metrics.angular_speeds(before.lrot, fps)[keep]
        on = metrics.angular_speeds(after.lrot, fps)[keep]
        limit_rows.append((limit, off, on))
    row("joint speed samples above source p99.9 (off hits)",
        float(sum((off > lim).sum() for lim, off, _ in limit_rows)),
        float(sum((on > lim).sum() for lim, _, on in limit_rows)), "~kinematic")
    row("joint speed p99.9 / source p99.9 (off hits)",
        max(np.percentile(off, 99.9) / lim for lim, off, _ in limit_rows),
        max(np.percentile(on, 99.9) / lim for lim, _, on in limit_rows), "<= 1")
    row("joint speed max / source max (off hits)",
        max(off.max() / metrics.angular_speeds(s.lrot, fps).max()
            for (_, off, _), s in zip(limit_rows, sources)),
        max(on.max() / metrics.angular_speeds(s.lrot, fps).max()
            for (_, _, on), s in zip(limit_rows, sources)), "<= 1")
    index = {m.fighter: i for i, m in enumerate(motions)}
    pushes_off, pushes_on = [], []
    for event in events:
        target = index[event.target]
        pushes_off.append(metrics.head_push_along_impulse(planned[target], motions[target].joints,
                                                          event, fps))
        pushes_on.append(metrics.head_push_along_impulse(written[target], motions[target].joints,
                                                         event, fps))
    gain = np.array(pushes_on) - np.array(pushes_off)
    row("head push along impulse in 0.1 s, mean cm", 100 * np.mean(pushes_off),
        100 * np.mean(pushes_on), "on > off")
    row("head hits where on > off", float("nan"), float((gain > 0).sum()),
        f"{len(events)} of {len(events)}")
    residual = []
    for event in events:
        target = index[event.target]
        k = min(int(round((event.time + 0.3) * fps)), frames - 1)
        residual.append(np.linalg.norm(written[target][k] - planned[target][k], axis=-1).max())
    row("struck body off its plan 0.3 s after a hit, max cm", 0.0, 100 * max(residual), "small")
    row("CPU ms per fighter-second", 0.0, 1000 * cpu / fighter_seconds, "<= 10")

    print(f"two CMU takes face to face {args.gap} m apart, {args.seconds:g} s at {fps:g} fps, "
          f"{len(events)} head hits")
    print(f"{'figure':52s} {'off':>9s} {'on':>9s}  goal")
    for name, off, on, goal in rows:
        print(f"{name:52s} {off:9.3f} {on:9.3f}  {goal}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
