"""Preview movies (H.264 MP4) through imageio and imageio-ffmpeg, the optional ``video`` extra.

OpenImageIO has no MP4 writer, so movies go through imageio's ffmpeg plugin, whose
``imageio-ffmpeg`` wheel carries its own ffmpeg binary (about 68 MB, hence an extra:
``pip install usdfight[video]``). The movie is written to a temporary file beside the target
and renamed when complete.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
from typing_extensions import Self

from usdfight.errors import MissingExtra, UnreadableFile
from usdfight.fileio import atomic_path

log = logging.getLogger(__name__)

VIDEO_EXTRA_HINT = "pip install 'usdfight[video]' (imageio and imageio-ffmpeg)"


def require_video(target: str | os.PathLike = "the movie") -> None:
    """Raise :class:`MissingExtra` naming the ``video`` extra unless imageio-ffmpeg is usable."""
    try:
        import imageio  # noqa: F401
        import imageio_ffmpeg
    except ImportError as exc:
        raise MissingExtra(f"{target}: writing an MP4 needs the 'video' extra, which is not "
                           f"installed ({exc.name} is missing); run {VIDEO_EXTRA_HINT}") from None
    imageio_ffmpeg.get_ffmpeg_exe()


class MovieWriter:
    """Append ``(H, W, 3)`` uint8 frames to an MP4; use as a context manager.

    Odd frame sizes are padded by one black row or column (H.264 in yuv420p needs even
    sizes). ``quality`` is imageio's 0-10 scale (8 is visually lossless for previews).
    """

    def __init__(self, target: str | os.PathLike, fps: float, quality: float = 8.0) -> None:
        require_video(target)
        import imageio.v2 as imageio

        self.target = Path(target)
        self._context = atomic_path(self.target)
        self._temp = self._context.__enter__()
        self._writer = imageio.get_writer(str(self._temp), format="FFMPEG", mode="I",
                                          fps=float(fps), codec="libx264", quality=quality,
                                          pixelformat="yuv420p", macro_block_size=1,
                                          ffmpeg_log_level="error")
        self.frames = 0

    def append(self, image: np.ndarray) -> None:
        """Add one frame."""
        image = np.asarray(image, dtype=np.uint8)
        pad_rows, pad_columns = image.shape[0] % 2, image.shape[1] % 2
        if pad_rows or pad_columns:
            image = np.pad(image, ((0, pad_rows), (0, pad_columns), (0, 0)))
        self._writer.append_data(image)
        self.frames += 1

    def close(self, failed: BaseException | None = None) -> None:
        """Finish the file and rename it into place, or remove it after ``failed``."""
        try:
            self._writer.close()
        except Exception as exc:
            self._context.__exit__(type(exc), exc, exc.__traceback__)
            raise UnreadableFile(f"{self.target}: ffmpeg could not finish the movie ({exc}); "
                                 "check the folder is writable") from exc
        if failed is None:
            self._context.__exit__(None, None, None)
        else:
            self._context.__exit__(type(failed), failed, failed.__traceback__)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self.close(value)
