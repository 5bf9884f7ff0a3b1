"""Blended transitions benchmark (issue 16): how much of a set of short clips survives ingest,
and how good the blends ingest adds are, measured with code independent of the project.

Run: ``python benchmarks/bench_transitions.py [--seeds 0 1 2] [--clip-seconds 8]``. Libraries:

- **studio clips** (per seed): ``usdfight synth --clip`` style short clips of one performer,
  punches at 30 fps, a run at 60 fps, side steps at 30, 60 and 120 fps, ingested together;
- **CMU subject 14 as clips** (when ``../shared/mocap`` is present): takes 14_01 and 14_02
  (boxing) and 14_06 (warm-up, jog, squats) cut into clips of ``--clip-seconds``, ingested
  together, so the capture's own connections are cut as a studio's library would be.

The first table gives, per library, the share of segments in the largest strongly connected
component before repair, the share kept after it and the blends added. The second judges
every blend: each blend and its two source actions are written as BVH by the project and
read back by ``tests/reference_metrics.py`` (its own BVH reader and forward kinematics), so a
bug in the blending cannot also hide in the measurement:

- **foot slide**: per phase where a foot is planted (the reference definition: ankle or toe
  within 5 cm of its floor and slower than 0.5 m/s), the largest horizontal distance its toe
  moves from where the phase began, p95 and largest over the blends, against the same figure
  of the CMU takes themselves (their own planted-foot drift, p95);
- **joint speed**: the largest joint speed (world, central differences) over the blends'
  frames against the 99.9th percentile over the source actions' frames, and how many blend
  samples exceed that percentile;
- **bone length**: the largest relative change of any bone's length over the blends' frames.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

import reference_metrics
from conftest import CMU_TAKES, MOCAP_DIR

from usdfight.analysis.library import build_library
from usdfight.motion.bvh import read_bvh, write_bvh
from usdfight.synth import generate_take

STUDIO = (("energetic", "punches", 6.0, 30.0), ("runner", "run", 5.0, 60.0),
          ("runner", "sidestep", 3.0, 30.0), ("energetic", "sidestep", 4.0, 60.0),
          ("energetic", "sidestep", 4.0, 120.0))
"""Studio clips: performer, clip kind, seconds, fps."""


def studio_clips(seed: int) -> list:
    """The short sample clips of one seed."""
    clips = []
    for performer, kind, seconds, fps in STUDIO:
        clip, _ = generate_take(performer, seconds, seed, fps, clip_kind=kind)
        clip.name = f"{kind}_{fps:g}fps_{seed}"
        clips.append(clip)
    return clips


def cmu_clips(seconds: float) -> list:
    """CMU subject 14's takes cut into clips of ``seconds`` (the last piece of each take is
    kept when it is at least half that long)."""
    clips = []
    for key in ("14_01", "14_02", "14_06"):
        take = read_bvh(str(MOCAP_DIR / CMU_TAKES[key]))
        step = round(seconds * take.fps)
        for first in range(0, take.frame_count, step):
            stop = min(first + step, take.frame_count)
            if stop - first < step // 2:
                continue
            piece = take.slice(first, stop)
            piece.name = f"{key}_{first // step:02d}"
            clips.append(piece)
    return clips


def reference_positions(clip, folder: Path, name: str) -> reference_metrics.Take:
    """``clip`` written by the project as BVH and read back by the reference reader."""
    path = folder / f"{name}.bvh"
    write_bvh(str(path), clip)
    return reference_metrics.load_bvh(path)


def toe_drift(take: reference_metrics.Take, planted: np.ndarray) -> list[float]:
    """Per planted phase of either foot, the toe's largest horizontal move from its start, m."""
    drifts = []
    for side, name in enumerate(("LeftToeBase", "RightToeBase")):
        toe = take.joint(name)[:, [0, 2]]
        edges = np.diff(np.concatenate([[0], planted[:, side].astype(np.int8), [0]]))
        for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            if stop - start >= 2:
                drifts.append(float(np.linalg.norm(toe[start:stop] - toe[start], axis=-1).max()))
    return drifts


def speeds(take: reference_metrics.Take) -> np.ndarray:
    """``(F, J)`` joint speeds, m/s."""
    return np.linalg.norm(np.gradient(take.positions, axis=0), axis=-1) * take.fps


def bone_change(take: reference_metrics.Take, parents: np.ndarray,
                lengths: np.ndarray) -> float:
    """Largest relative bone length change against ``lengths`` (bones over 1 cm)."""
    bones = np.flatnonzero((parents >= 0) & (lengths > 0.01))
    measured = np.linalg.norm(take.positions[:, bones] - take.positions[:, parents[bones]],
                              axis=-1)
    return float(np.max(np.abs(measured - lengths[bones]) / lengths[bones]))


def judge(library, folder: Path) -> dict:
    """The blend figures of one library (module docstring)."""
    by_name = {action.name: action for action in library.actions}
    blends = [action for action in library.actions if action.label == "blend"]
    slide, blend_speeds, source_speeds, bones = [], [], [], []
    parents = library.skeleton.parents
    for number, blend in enumerate(blends):
        clip = library.takes[blend.take]
        take = reference_positions(clip, folder, f"blend{number}")
        # The planted test needs a floor: the blend's own feet over the two source actions.
        sources = [by_name[name] for name in blend.blend_sources if name in by_name]
        pieces = [library.takes[a.take].slice(a.start, a.end + 1) for a in sources]
        source_takes = [reference_positions(p, folder, f"source{number}_{k}")
                        for k, p in enumerate(pieces)]
        joined = reference_metrics.Take(take.names, np.concatenate(
            [take.positions] + [s.positions for s in source_takes]), take.fps)
        planted = reference_metrics.feet_planted(joined)[:take.positions.shape[0]]
        slide += toe_drift(take, planted)
        blend_speeds.append(speeds(take).ravel())
        source_speeds += [speeds(s).ravel() for s in source_takes]
        first = source_takes[0].positions[0] if source_takes else take.positions[0]
        lengths = np.linalg.norm(first - first[np.maximum(parents, 0)], axis=-1)
        bones.append(bone_change(take, parents, lengths))
    if not blends:
        return {"blends": 0}
    source = np.concatenate(source_speeds)
    p999 = float(np.percentile(source, 99.9))
    blend = np.concatenate(blend_speeds)
    return {"blends": len(blends), "slide_p95": float(np.percentile(slide, 95)) if slide else 0.0,
            "slide_max": max(slide, default=0.0), "speed_max": float(blend.max()),
            "source_p999": p999, "above": int(np.sum(blend > p999)), "samples": int(blend.size),
            "bone": max(bones)}


def cmu_own_drift() -> float:
    """p95 of the CMU takes' own planted-foot toe drift (the same measure), metres."""
    drifts = []
    for key in ("14_01", "14_02", "13_17"):
        take = reference_metrics.load_bvh(MOCAP_DIR / CMU_TAKES[key])
        drifts += toe_drift(take, reference_metrics.feet_planted(take))
    return float(np.percentile(drifts, 95))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--clip-seconds", type=float, default=8.0)
    args = parser.parse_args(argv)
    libraries = [(f"studio clips, seed {seed}", studio_clips(seed)) for seed in args.seeds]
    have_cmu = all((MOCAP_DIR / CMU_TAKES[k]).is_file() for k in ("14_01", "14_02", "14_06"))
    if have_cmu:
        libraries.append((f"CMU 14 in {args.clip_seconds:g} s clips", cmu_clips(args.clip_seconds)))
    rows = []
    print(f"{'library':<28} {'clips':>5} {'segments':>8} {'LSCC before':>11} {'kept after':>10} "
          f"{'blends':>6}")
    with tempfile.TemporaryDirectory() as tmp:
        for title, clips in libraries:
            library, report = build_library(clips, "bench", "bench")
            segments = sum(take["segments"] for take in report["takes"])
            kept = sum(take["kept"] for take in report["takes"])
            print(f"{title:<28} {len(clips):>5} {segments:>8} "
                  f"{report['lscc_share_before_repair']:>11.0%} {kept / segments:>10.1%} "
                  f"{report['blends']:>6}")
            rows.append((title, judge(library, Path(tmp))))
    own = cmu_own_drift() if have_cmu else float("nan")
    print()
    print(f"blend quality (reference_metrics; CMU takes' own planted toe drift p95 "
          f"{own * 100:.2f} cm)")
    print(f"{'library':<28} {'blends':>6} {'slide p95 cm':>12} {'/CMU':>5} {'slide max cm':>12} "
          f"{'speed max/src p99.9':>19} {'above p99.9':>11} {'bone change':>11}")
    for title, row in rows:
        if not row["blends"]:
            print(f"{title:<28} {0:>6}")
            continue
        print(f"{title:<28} {row['blends']:>6} {row['slide_p95'] * 100:>12.2f} "
              f"{row['slide_p95'] / own:>5.2f} {row['slide_max'] * 100:>12.2f} "
              f"{row['speed_max'] / row['source_p999']:>19.2f} "
              f"{row['above']:>4} of {row['samples']:<5} {row['bone']:>10.4%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
