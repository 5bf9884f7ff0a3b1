"""A take at another frame rate: local rotations slerped, translations interpolated linearly.

Used by ingest to bring takes of different frame rates (30, 60, 120 fps captured together)
to one library rate. The resampled clip spans the same time (its last frame is at or just
before the source's last instant, never after it), so an action cut from it lasts as long
as in the capture.
"""

from __future__ import annotations

import numpy as np

from usdfight.motion.rotations import quat_slerp, quat_unroll
from usdfight.motion.skeleton import Clip


def resample(clip: Clip, fps: float) -> Clip:
    """``clip`` sampled at ``fps`` frames per second (the same clip when the rate matches).

    Frame ``k`` is the source at time ``k / fps``: rotations slerped between the two nearest
    source frames (signs unrolled along time first), translations interpolated linearly.
    """
    if abs(clip.fps - fps) <= 1e-9 * fps or clip.frame_count < 2:
        return clip
    count = int(np.floor(clip.duration * fps + 1e-6)) + 1
    source = np.arange(count) * (clip.fps / fps)
    below = np.minimum(np.floor(source).astype(np.int64), clip.frame_count - 2)
    share = np.clip(source - below, 0.0, 1.0)
    lrot = quat_unroll(clip.lrot)
    rotations = quat_slerp(lrot[below], lrot[below + 1], np.broadcast_to(
        share[:, None], (count, clip.skeleton.joint_count)))
    positions = (clip.lpos[below] * (1.0 - share)[:, None, None]
                 + clip.lpos[below + 1] * share[:, None, None])
    meta = dict(clip.meta)
    meta["resampled_from_fps"] = float(clip.fps)
    meta.pop("contacts", None)  # a per-frame schedule of the source rate
    return Clip(clip.skeleton, rotations, positions, float(fps), clip.name, meta)
