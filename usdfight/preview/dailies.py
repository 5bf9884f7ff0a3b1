"""Render a shot to dailies: numbered frames, an optional contact sheet and an optional movie.

:func:`render_preview` works on a :class:`~usdfight.records.SolvedShot` (arrays, read by
:func:`usdfight.usd.solved.read_solved`; :func:`usdfight.api.preview` does both, and this
package never opens USD). Frames are PNG (``preview.1001.png``), or EXR with ``exr=True``;
the contact sheet and the movie are made from the same rendered pixels.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usdfight.errors import BadUsage
from usdfight.frames import in_range
from usdfight.records import SolvedShot

log = logging.getLogger(__name__)

_WRITES_IN_FLIGHT = 4
"""Frames rendered ahead of the image writer at most (bounds the memory held)."""

Progress = Callable[[int, int], None]
"""Called as ``progress(frames_done, frames_total)`` after each frame."""


@dataclass(frozen=True)
class PreviewOptions:
    """What to render and write."""

    output_dir: Path
    """Folder for the frames (created when missing)."""
    frames: tuple[float, float] | None = None
    """First and last time code to render (inclusive); ``None`` for the shot's range."""
    every: int = 1
    """Render every N-th frame of the range."""
    size: tuple[int, int] = (960, 540)
    """Image width and height, pixels."""
    exr: bool = False
    """Write half-float EXR frames instead of PNG."""
    contact_sheet: Path | None = None
    """Where to write a contact sheet (``.png``/``.jpg``/``.exr``), or ``None``."""
    sheet_frames: int = 12
    """How many frames, evenly spread over those rendered, the contact sheet shows."""
    sheet_columns: int = 4
    """Tiles per row of the contact sheet."""
    mp4: Path | None = None
    """Where to write an H.264 movie (needs the ``video`` extra), or ``None``."""
    camera: str | None = None
    """Prim path of a UsdGeom.Camera to render through; ``None`` frames the fight automatically."""
    overlay: bool = True
    """Draw names, current actions, damage and the shot/frame caption."""
    anti_aliasing: bool = False
    """Smooth edges with FXAA (about twice the render time on a CPU rasteriser)."""
    stem: str = "preview"
    """File name stem of the frames."""


@dataclass
class PreviewOutputs:
    """What a preview wrote."""

    frames: list[Path] = field(default_factory=list)
    """Frame files in time order."""
    time_codes: list[float] = field(default_factory=list)
    """Time code of each frame file."""
    contact_sheet: Path | None = None
    """The contact sheet, when asked for."""
    movie: Path | None = None
    """The movie, when asked for."""
    seconds: float = 0.0
    """Wall-clock seconds spent rendering and writing."""


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` -> ``(1280, 720)``; raises :class:`BadUsage` for anything else."""
    parts = text.lower().split("x")
    try:
        width, height = (int(part) for part in parts)
    except ValueError:
        raise BadUsage(f"--size {text!r}: give WIDTHxHEIGHT in pixels, e.g. 1280x720") from None
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise BadUsage(f"--size {text}: width and height must be between 16 and 8192 pixels")
    return width, height


def select_frames(shot: SolvedShot, frames: tuple[float, float] | None, every: int) -> np.ndarray:
    """Frame indices of ``shot`` inside the time code range ``frames``, every ``every``-th."""
    if every < 1:
        raise BadUsage(f"--every {every}: give a whole number of frames, 1 or more")
    codes = shot.time_codes
    chosen = np.arange(shot.frame_count)
    if frames is not None:
        first, last = frames
        chosen = chosen[in_range(codes, frames)]
        if chosen.size == 0:
            raise BadUsage(f"--frames {first:g}:{last:g} selects no frame of shot {shot.name} "
                           f"(it spans {codes[0]:g}:{codes[-1]:g})")
    return chosen[::every]


def render_preview(shot: SolvedShot, options: PreviewOptions,
                   progress: Progress | None = None) -> PreviewOutputs:
    """Render ``shot`` as ``options`` say; returns the files written.

    The frames, sheet and movie are each written atomically; a movie is checked for its
    extra before anything renders.
    """
    from usdfight.preview.images import (
        contact_sheet,
        frame_metadata,
        frame_name,
        write_exr,
        write_png,
    )
    from usdfight.preview.render import FrameRenderer

    started = time.perf_counter()
    indices = select_frames(shot, options.frames, options.every)
    movie = None
    if options.mp4 is not None:
        from usdfight.preview.movie import MovieWriter, require_video

        require_video(options.mp4)
    output_dir = Path(options.output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    sheet_count = min(options.sheet_frames, indices.size) if options.contact_sheet else 0
    sheet_positions = set(np.unique(np.round(np.linspace(0, indices.size - 1, sheet_count))
                                    .astype(int)).tolist()) if sheet_count else set()
    sheet_tiles: list[tuple[np.ndarray, str]] = []
    outputs = PreviewOutputs()
    extension = "exr" if options.exr else "png"
    write = write_exr if options.exr else write_png
    renderer = FrameRenderer(shot, options.size, overlay=options.overlay,
                             anti_aliasing=options.anti_aliasing)
    # Image encoding (OpenImageIO releases the GIL) overlaps the next frame's render.
    writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="preview-write")
    pending: deque[Future] = deque()
    try:
        if options.mp4 is not None:
            movie = MovieWriter(options.mp4, shot.fps / options.every)
        for position, frame in enumerate(indices.tolist()):
            image = renderer.render(frame)
            time_code = float(shot.time_codes[frame])
            target = output_dir / frame_name(time_code, options.stem, extension)
            pending.append(writer.submit(write, target, image,
                                         frame_metadata(shot.name, time_code)))
            while len(pending) > _WRITES_IN_FLIGHT:
                pending.popleft().result()
            outputs.frames.append(target)
            outputs.time_codes.append(time_code)
            if movie is not None:
                movie.append(image)
            if position in sheet_positions:
                sheet_tiles.append((image, f"{time_code:g}"))
            if progress is not None:
                progress(position + 1, indices.size)
        while pending:
            pending.popleft().result()
    except BaseException as exc:
        for future in pending:
            future.cancel()
        if movie is not None:
            movie.close(exc)
        raise
    finally:
        writer.shutdown(wait=True)
        renderer.close()
    if movie is not None:
        movie.close()
        outputs.movie = movie.target
    if options.contact_sheet is not None:
        outputs.contact_sheet = contact_sheet(sheet_tiles, options.contact_sheet,
                                              columns=options.sheet_columns,
                                              title=f"{shot.name}  {outputs.time_codes[0]:g}-"
                                                    f"{outputs.time_codes[-1]:g}")
    outputs.seconds = time.perf_counter() - started
    log.info("preview of %s: %d frames in %.1f s", shot.name, len(outputs.frames), outputs.seconds)
    return outputs

