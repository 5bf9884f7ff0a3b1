"""Contact physics on vs off: every figure of issue 7's "done when" list, side by side.

Section 1, the solved shots (issue 7 measures these): every ``stages/demo/*.usda`` and
``stages/scenarios/*.usda`` is planned once (:func:`usdfight.api.plan_shot`), simulated with
the physics policy of ``usdfight solve`` (:func:`usdfight.physics.shot.physics_inputs`), then
written twice through :func:`usdfight.api.write_solved`, kinematic (off) and with contact
physics (on), and
each written shot is read back through UsdSkel (:func:`usdfight.usd.solved.read_solved`); every figure
is measured on those read-back joints. The source capture is every take of the libraries the
fighters use.

Section 2, CMU stagings. Input: two real CMU boxing takes (subjects 14 and 13, ../shared/mocap) staged face to face
``--gap`` metres apart (hips to hips; 0.6 m tangles their legs, 0.85 m is about the
planner's preferred distance), so the kinematic bodies pass through each other, with a
synthetic head hit every ``--hit-every`` seconds (alternately, 7 m/s). Run:

    /work/venv/bin/python benchmarks/bench_physics.py [--shots GLOB ...] [--no-cmu]
        [--seconds 20] [--gap 0.6 0.85] [--no-speed-limit] [--crowd SHOT]

Section 3, a crowd shot (``--crowd stages/crowd/brawl.usda``, off by default): the shot is
solved by :func:`usdfight.api.solve_shot` with two workers (``usdfight solve --workers 2``)
with and without physics, read back through UsdSkel,
and the deepest capsule penetration between any two fighters is measured per frame (pairs
whose hips never come within :data:`CROWD_REACH_M` are skipped: their bodies cannot touch).

Figures are measured on the written joint arrays (forward kinematics of the output local
rotations and translations); the kinematic column is the staged input itself.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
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
from usdfight.physics.bodies import body_capsules, capsule_penetration, max_penetration
from usdfight.physics.solver import simulate_particles
from usdfight.physics.staging import face_to_face, head_hits

MOCAP = REPO.parent / "shared" / "mocap"
TAKES = ("cmu_14_01_boxing_subject14.bvh", "cmu_13_17_boxing_subject13.bvh")


def measure(sources, gap: float, seconds: float, hit_every: float,
            speed_limit: bool = True) -> list[tuple]:
    """``(figure, off, on, goal)`` rows for the two takes staged ``gap`` metres apart.

    With ``speed_limit``, physics gets each take's 99.9th percentile joint speed as limit.
    """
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

    limits = ([metrics.speed_percentile([c.lrot], fps) for c in sources] if speed_limit
              else None)
    simulate_particles([m for m in motions], events[:1], fps, support,
                       speed_limits=limits)  # compile, warm caches
    start = time.process_time()
    physical, particles = simulate_particles(motions, events, fps, support, speed_limits=limits)
    cpu = time.process_time() - start
    unstruck = simulate_particles(motions, [], fps, support, speed_limits=limits)[0]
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


SHOT_GLOBS = ("stages/demo/*.usda", "stages/scenarios/*.usda")
HEAD_PARTS = ("head", "neck")


def _struck_part(body, gpos_frame: np.ndarray, point: np.ndarray) -> str:
    """Body part of the capsule of ``body`` (posed at ``gpos_frame``) nearest ``point``."""
    from usdfight.physics.bodies import point_capsule_gaps, segment_ends

    gap, _ = point_capsule_gaps(*segment_ends(body, gpos_frame), body.radius, point)
    return body.part[int(np.argmin(gap))]


def measure_shot(shot: Path, work: Path, speed_limit: bool = True) -> dict:
    """Issue 7's figures for one solved shot, off and on, measured on the read-back USD.

    With ``speed_limit``, physics gets the source libraries' 99.9th percentile joint speeds.
    """
    from usdfight import api
    from usdfight.physics.shot import physics_inputs
    from usdfight.usd.solved import read_solved

    setup = api.read_shot(shot)
    fps = setup.fps
    kinematic = api.plan_shot(setup)
    motions = kinematic.motions
    bodies, source_limits = physics_inputs(motions, setup.fighters, setup.libraries)
    source_p999 = dict(zip((f.library for f in setup.fighters), source_limits))
    limits = source_limits if speed_limit else None
    simulate_particles(motions, kinematic.events, fps, bodies=bodies,
                       speed_limits=limits)  # compile, warm caches
    start = time.process_time()
    physical, particles = simulate_particles(motions, kinematic.events, fps, bodies=bodies,
                                             speed_limits=limits)
    cpu = time.process_time() - start
    written = {}
    for label, result in (("off", kinematic),
                          ("on", dataclasses.replace(kinematic, motions=physical))):
        out = work / shot.stem / label / "shot_solved.usda"
        out.parent.mkdir(parents=True, exist_ok=True)
        api.write_solved(out, shot, setup, result, ["bench"])
        fighters = {f.path: f for f in read_solved(out, local_rotations=True).fighters}
        written[label] = [fighters[m.fighter] for m in motions]
    gpos = {k: [w.gpos for w in v] for k, v in written.items()}
    frames = setup.frame_count
    fig: dict = {"fighter_seconds": len(motions) * frames / fps, "cpu": cpu}
    fig["pen"] = {k: max_penetration(bodies, g) for k, g in gpos.items()}
    fig["particles"] = max(np.linalg.norm(w - p, axis=-1).max()
                           for w, p in zip(gpos["on"], particles))
    lengths = [np.linalg.norm(m.lpos[0], axis=-1) for m in motions]
    fig["bones"] = {k: max(metrics.bone_length_error(x, m.skeleton.parents, n)
                           for x, m, n in zip(g, motions, lengths)) for k, g in gpos.items()}
    support = [foot_contacts(x, fps, m.joints) for x, m in zip(gpos["off"], motions)]
    fig["drift"] = {k: np.concatenate([metrics.support_drift(x, s, m.joints, "toe")
                                       for x, s, m in zip(g, support, motions)])
                    for k, g in gpos.items()}
    speeds = {"off": [], "on": []}
    for i, (fighter, motion) in enumerate(zip(setup.fighters, motions)):
        keep = metrics.away_from_hits(frames, fps, kinematic.events, motion.fighter)[1:]
        limit = source_p999[fighter.library]
        for k in ("off", "on"):
            speeds[k].append((metrics.angular_speeds(written[k][i].lrot, fps)[keep], limit))
    fig["speed_ratio"] = {k: max((np.percentile(v, 99.9) / lim if v.size else 0.0)
                                 for v, lim in rows) for k, rows in speeds.items()}
    fig["speed_over"] = {k: sum(int((v > lim).sum()) for v, lim in rows)
                         for k, rows in speeds.items()}
    fig["speed_made"] = sum(int(((on > lim) & (off <= lim)).sum())
                            for (off, lim), (on, _) in zip(speeds["off"], speeds["on"]))
    fig["speed_made_at"] = []
    for motion, (off, lim), (on, _) in zip(motions, speeds["off"], speeds["on"]):
        step = np.nonzero(metrics.away_from_hits(frames, fps, kinematic.events,
                                                 motion.fighter)[1:])[0]
        names = motion.skeleton.names
        for r, j in zip(*np.nonzero((on > lim) & (off <= lim))):
            fig["speed_made_at"].append((motion.fighter, names[j], int(step[r]) + 1,
                                         float(off[r, j]), float(on[r, j]), float(lim)))
    index = {m.fighter: i for i, m in enumerate(motions)}
    pushes = []
    for event in kinematic.events:
        if event.kind != "hit" or event.target not in index:
            continue
        target = index[event.target]
        k = min(round(event.time * fps), frames - 1)
        point = np.asarray(event.point, dtype=float)
        if _struck_part(bodies[target], gpos["off"][target][k], point) not in HEAD_PARTS:
            continue
        pushes.append([metrics.head_push_along_impulse(g[target], motions[target].joints,
                                                       event, fps)
                       for g in (gpos["off"], gpos["on"])])
    fig["pushes"] = np.asarray(pushes, dtype=float).reshape(-1, 2)
    fig["hits"] = sum(e.kind == "hit" for e in kinematic.events)
    return fig


def shot_table(figures: dict[str, dict]) -> list[tuple]:
    """``(figure, off, on, goal)`` rows over all measured shots (worst shot per figure)."""
    values = list(figures.values())
    pen = {k: np.concatenate([f["pen"][k] for f in values]) for k in ("off", "on")}
    drift = {k: np.concatenate([f["drift"][k] for f in values]) for k in ("off", "on")}
    pushes = np.concatenate([f["pushes"] for f in values])
    cpu = sum(f["cpu"] for f in values)
    seconds = sum(f["fighter_seconds"] for f in values)
    rows = [
        ("max capsule penetration, cm", 100 * pen["off"].max(), 100 * pen["on"].max(), "<= 2"),
        ("frames with penetration > 2 cm", (pen["off"] > 0.02).sum(),
         (pen["on"] > 0.02).sum(), "0"),
        ("written joints vs particles, max cm", np.nan,
         100 * max(f["particles"] for f in values), "<= 1"),
        ("bone length error, max %", 100 * max(f["bones"]["off"] for f in values),
         100 * max(f["bones"]["on"] for f in values), "<= 0.5"),
        ("support ball-of-foot drift/phase, max cm", 100 * drift["off"].max(),
         100 * drift["on"].max(), "< 1"),
        ("support phases drifting >= 1 cm", (drift["off"] >= 0.01).sum(),
         (drift["on"] >= 0.01).sum(), f"0 of {drift['off'].size}"),
        ("joint speed p99.9 / source p99.9 (off hits)",
         max(f["speed_ratio"]["off"] for f in values),
         max(f["speed_ratio"]["on"] for f in values), "<= 1"),
        ("joint speed samples > source p99.9 (off hits)",
         sum(f["speed_over"]["off"] for f in values),
         sum(f["speed_over"]["on"] for f in values), "as kinematic"),
        ("  of them where kinematic is under it (physics-made)", 0,
         sum(f["speed_made"] for f in values), "0"),
        ("head hits (of all hits)", pushes.shape[0], sum(f["hits"] for f in values), ""),
        ("head push along impulse in 0.1 s, mean cm",
         100 * pushes[:, 0].mean() if pushes.size else np.nan,
         100 * pushes[:, 1].mean() if pushes.size else np.nan, "on > off"),
        ("head hits where head moves more than kinematic", np.nan,
         (pushes[:, 1] > pushes[:, 0]).sum(), f"{pushes.shape[0]} of {pushes.shape[0]}"),
        ("CPU ms per fighter-second", np.nan, 1000 * cpu / seconds, "<= 10"),
    ]
    return rows


CROWD_REACH_M = 2.5
"""Hips farther apart than this (floor distance) leave two bodies no way to touch, metres."""


def measure_crowd(shot: Path, work: Path) -> dict:
    """Penetration between any two fighters of a crowd shot solved off and on (section 3)."""
    from usdfight import api
    from usdfight.usd.solved import read_solved

    setup = api.read_shot(shot)
    library_of = {f.path: setup.libraries[f.library] for f in setup.fighters}
    out = {}
    for label, physics in (("off", False), ("on", True)):
        target = work / shot.stem / label / "shot_solved.usda"
        start = time.perf_counter()
        api.solve_shot(shot, target, workers=2, physics=physics)
        wall = time.perf_counter() - start
        fighters = {f.path: f for f in read_solved(target).fighters}
        paths = sorted(fighters)
        bodies = [body_capsules(library_of[p].skeleton, library_of[p].joints) for p in paths]
        gpos = [fighters[p].gpos for p in paths]
        hips = [g[:, library_of[p].joints.hips] for g, p in zip(gpos, paths)]
        frames = gpos[0].shape[0]
        deepest = np.zeros(frames)
        worst = (0.0, "", "", 0)
        for i in range(len(paths)):
            for k in range(i + 1, len(paths)):
                floor = np.hypot(hips[i][:, 0] - hips[k][:, 0], hips[i][:, 2] - hips[k][:, 2])
                if floor.min() > CROWD_REACH_M:
                    continue
                depth = capsule_penetration(bodies[i], gpos[i], bodies[k], gpos[k])
                depth = depth.reshape(frames, -1).max(axis=1)
                deepest = np.maximum(deepest, depth)
                if depth.max() > worst[0]:
                    worst = (float(depth.max()), paths[i], paths[k], int(depth.argmax()))
        out[label] = {"deepest": deepest, "worst": worst, "wall": wall,
                      "fighters": len(paths)}
    return out


def print_rows(rows: list[tuple]) -> None:
    """Print ``(figure, off, on, goal)`` rows as a table."""
    print(f"{'figure':56s}{'off':>11s}{'on':>11s}  goal")
    for name, off, on, goal in rows:
        print(f"{name:56s}{float(off):11.3f}{float(on):11.3f}  {goal}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--gap", type=float, nargs="+", default=[0.6, 0.85])
    parser.add_argument("--hit-every", type=float, default=2.0)
    parser.add_argument("--shots", nargs="*", default=list(SHOT_GLOBS),
                        help="shot files or globs under the repository (default: demo and "
                             "scenarios); none skips the section")
    parser.add_argument("--no-cmu", action="store_true", help="skip the CMU staging section")
    parser.add_argument("--crowd", metavar="SHOT",
                        help="also measure a crowd shot (stages/crowd/brawl.usda, say)")
    parser.add_argument("--no-speed-limit", action="store_true",
                        help="simulate without the source's joint speed limit (diagnosis)")
    args = parser.parse_args()
    shots = sorted({p for pattern in args.shots for p in REPO.glob(pattern)})
    if shots:
        figures = {}
        with tempfile.TemporaryDirectory() as work:
            for shot in shots:
                figures[shot.stem] = fig = measure_shot(shot, Path(work), not args.no_speed_limit)
                print(f"{shot.relative_to(REPO)}: penetration {100 * fig['pen']['off'].max():.2f}"
                      f" -> {100 * fig['pen']['on'].max():.2f} cm, joints vs particles "
                      f"{100 * fig['particles']:.2f} cm, drift {100 * fig['drift']['on'].max():.2f}"
                      f" cm, speed p99.9 {fig['speed_ratio']['off']:.2f} -> "
                      f"{fig['speed_ratio']['on']:.2f}x source, "
                      f"{1000 * fig['cpu'] / fig['fighter_seconds']:.1f} ms/fighter-s",
                      flush=True)
                for fighter, joint, frame, off, on, lim in fig["speed_made_at"]:
                    print(f"  physics-made speed: {fighter} {joint} frame {frame}: "
                          f"{off:.1f} -> {on:.1f} rad/s (source p99.9 {lim:.1f})")
        print(f"\n{len(shots)} solved shots written and read back through UsdSkel; "
              "off = --no-physics, on = physics")
        print_rows(shot_table(figures))
        print()
    if args.crowd:
        shot = (REPO / args.crowd) if not Path(args.crowd).is_absolute() else Path(args.crowd)
        with tempfile.TemporaryDirectory() as work:
            crowd = measure_crowd(shot, Path(work))
        print(f"crowd {shot.name}: {crowd['on']['fighters']} fighters, "
              f"{len(crowd['on']['deepest'])} frames, usdfight solve --workers 2; wall "
              f"{crowd['off']['wall']:.1f} s off, {crowd['on']['wall']:.1f} s on")
        for label in ("off", "on"):
            deepest, (depth, a, b, frame) = crowd[label]["deepest"], crowd[label]["worst"]
            print(f"  {label}: largest penetration between two fighters {100 * depth:.2f} cm "
                  f"({a} and {b}, frame {frame}); frames over 2 cm "
                  f"{int((deepest > 0.02).sum())} of {len(deepest)}")
        print()
    if args.no_cmu:
        return 0
    paths = [MOCAP / name for name in TAKES]
    if not all(p.is_file() for p in paths):
        print(f"CMU takes not found in {MOCAP}; nothing to measure", file=sys.stderr)
        return 2
    sources = [read_bvh(p) for p in paths]
    tables = [measure(sources, gap, args.seconds, args.hit_every,
                      not args.no_speed_limit) for gap in args.gap]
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
