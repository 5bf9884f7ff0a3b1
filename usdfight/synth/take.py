"""One sample take end to end: author the performance, solve the skeleton, label it.

``generate_take`` is the Python API. ``usdfight synth`` writes its clip as BVH (centimetres,
``usdfight.motion.bvh``) or a UsdSkel layer (``usdfight.usd.skel``, the only place that
imports ``pxr``) and the labels with :func:`write_labels` as ``<stem>.labels.json`` beside it.
"""

from __future__ import annotations

import json
import logging
import zlib
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from usdfight.errors import BadUsage
from usdfight.motion.skeleton import Clip
from usdfight.synth import boxing, running
from usdfight.synth.body import (
    LEG_LENGTHS,
    Performance,
    ankle_from_toe,
    sample_skeleton,
    solve_clip,
)

log = logging.getLogger(__name__)

PERFORMERS = ("energetic", "tired", "runner")
CLIPS = {
    "punches": {"energetic": ("jab", "straight", "hook", "uppercut"),
                "tired": ("jab", "straight", "hook", "uppercut")},
    "sidestep": {"energetic": ("step:stepLeft", "step:stepRight"),
                 "tired": ("step:stepLeft", "step:stepRight"), "runner": "side"},
    "run": {"runner": "run"},
}
"""Short studio-style clips (``usdfight synth --clip``): per clip, the performers that can
perform it and what they perform (boxing action makers, or the runner's movement)."""
_LEG_COMFORT = 0.95 * sum(LEG_LENGTHS)
"""Hip-to-ankle distance the hips are lowered to keep, metres (legs never lock straight)."""


def _keep_legs_bent(performance: Performance, fps: float) -> None:
    """Lower the hips (smoothly) wherever a leg would have to stretch past its comfort reach."""
    hips = performance.hips
    needed = np.zeros(hips.shape[0])
    yaw = performance.pelvis[:, 0]
    for k, side in enumerate((1.0, -1.0)):
        ankle, _ = ankle_from_toe(performance.toes[:, k], performance.foot_yaw[:, k],
                                  performance.foot_pitch[:, k])
        hip_x = hips[:, 0] + side * 0.09 * np.cos(yaw)
        hip_z = hips[:, 2] - side * 0.09 * np.sin(yaw)
        flat = np.hypot(hip_x - ankle[:, 0], hip_z - ankle[:, 2])
        vertical_room = np.sqrt(np.maximum(_LEG_COMFORT ** 2 - flat ** 2, 0.01))
        hip_joint_y = hips[:, 1] - 0.06
        # Only planted feet hold the hips down; a swinging foot that cannot be reached is
        # approached as far as the leg goes.
        planted = performance.contacts[:, k]
        needed = np.maximum(needed, np.where(planted, hip_joint_y - ankle[:, 1] - vertical_room,
                                             0.0))
    window = max(3, int(0.3 * fps) | 1)
    drop = maximum_filter1d(np.maximum(needed, 0.0), size=window)
    drop = gaussian_filter1d(drop, sigma=0.08 * fps, mode="nearest")
    drop = maximum_filter1d(drop, size=3)
    hips[:, 1] -= drop
    performance.hands[:, :, 1] -= drop[:, None]


def generate_take(performer: str, seconds: float, seed: int, fps: float = 60.0,
                  style: boxing.BoxerStyle | None = None,
                  clip_kind: str | None = None) -> tuple[Clip, list[dict]]:
    """A seeded sample take: the clip (metres, Y up) and its label segments (frames inclusive).

    Each segment is ``{"start", "end", "kind", "label", "height", "direction", "effector",
    "hit_frame"}`` in the vocabulary of ``usdfight.records``; segments tile the take, and
    every boundary lies at the centre of a double-support hold between actions (the runner's
    runs excepted: they are cut at the centre of each support phase, as a run has no double
    support). The clip's
    ``meta["contacts"]`` is the ``(F, 2)`` bool schedule of planted left and right feet.

    ``style`` replaces a boxing performer's :data:`usdfight.synth.boxing.STYLES` entry (for
    experiments such as ``benchmarks/bench_tired.py``); the random stream stays the named
    performer's. ``clip_kind`` (a :data:`CLIPS` key) makes a short clip of only punches, only
    side steps or one run, as studio libraries hold.
    """
    if performer not in PERFORMERS:
        raise BadUsage(f"unknown performer '{performer}'; choose one of {', '.join(PERFORMERS)}")
    if not seconds > 0 or not fps > 0:
        raise BadUsage(f"--seconds ({seconds}) and --fps ({fps}) must be positive")
    only = None
    if clip_kind is not None:
        if clip_kind not in CLIPS:
            raise BadUsage(f"unknown clip '{clip_kind}'; choose one of {', '.join(CLIPS)}")
        if performer not in CLIPS[clip_kind]:
            raise BadUsage(f"the {performer} performer has no {clip_kind} clip; use "
                           f"{' or '.join(CLIPS[clip_kind])}")
        only = CLIPS[clip_kind][performer]
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(performer.encode())])
    if performer == "runner":
        performance, segments = running.perform(seconds, fps, rng, only=only)
    else:
        performance, segments = boxing.perform(performer, seconds, fps, rng, style=style,
                                               only=only or ())
    _keep_legs_bent(performance, fps)
    clip = solve_clip(sample_skeleton(), performance, fps, name=f"{performer}_{seed}")
    clip.meta.update({"performer": performer, "seed": int(seed),
                      "contacts": performance.contacts.copy()})
    log.debug("synth %s seed %d: %d frames, %d segments", performer, seed, clip.frame_count,
              len(segments))
    return clip, segments


def labels_document(clip: Clip, segments: list[dict]) -> dict:
    """The ``take.labels.json`` content for a generated take."""
    return {"performer": clip.meta.get("performer", ""), "seed": clip.meta.get("seed", 0),
            "fps": clip.fps, "frames": clip.frame_count,
            "skeleton": list(clip.skeleton.names), "segments": segments}


def labels_path(take_path: str | Path) -> Path:
    """``take.labels.json`` beside ``take.bvh`` / ``take.usda``."""
    take_path = Path(take_path)
    return take_path.with_name(take_path.stem + ".labels.json")


TAKE_SUFFIXES = (".bvh", ".usda", ".usdc", ".usd")
"""File suffixes a sample take can be written as (BVH here, USD by ``usdfight.usd.skel``)."""


def write_labels(take_path: str | Path, clip: Clip, segments: list[dict]) -> Path:
    """Write ``<stem>.labels.json`` beside ``take_path`` atomically; returns its path."""
    from usdfight.fileio import atomic_write_text

    labels = labels_path(take_path)
    atomic_write_text(labels, json.dumps(labels_document(clip, segments), indent=1) + "\n")
    return labels
