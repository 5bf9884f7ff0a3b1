"""Frame ranges as the command line writes them (``1001:1240``, inclusive time codes) and
as the API takes them (a ``(first, last)`` pair); no ``pxr``.

>>> parse_frames("1001:1240")
(1001.0, 1240.0)
>>> format_frames((1001.0, 1240.0))
'1001:1240'
"""

from __future__ import annotations

import numpy as np

from usdfight.errors import BadInput

FrameRange = tuple[float, float]
"""First and last time code, inclusive."""


def parse_frames(text: str) -> FrameRange:
    """``"1001:1240"`` as ``(1001.0, 1240.0)``; raises :class:`BadInput` otherwise."""
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError(text)
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise BadInput(f"--frames {text!r}: give START:END time codes such as 1001:1240") from None


def format_frames(frames: FrameRange) -> str:
    """``(1001.0, 1240.0)`` as ``"1001:1240"`` (whole time codes without a decimal point)."""
    return ":".join(_time_code_text(float(value)) for value in frames)


def frame_range(frames: FrameRange | str | None) -> FrameRange | None:
    """A range given either way as ``(first, last)`` floats; ``None`` stays ``None``."""
    if frames is None:
        return None
    if isinstance(frames, str):
        return parse_frames(frames)
    try:
        first, last = frames
        return float(first), float(last)
    except (TypeError, ValueError):
        raise BadInput(f"frames {frames!r}: give (first, last) time codes such as (1001, 1240)"
                       ) from None


def in_range(time_codes: np.ndarray, frames: FrameRange) -> np.ndarray:
    """``(F,)`` bool: which of ``time_codes`` ``(F,)`` lie in ``frames`` (inclusive, give or
    take a millionth of a time code)."""
    first, last = frames
    return (time_codes >= first - 1e-6) & (time_codes <= last + 1e-6)


def _time_code_text(value: float) -> str:
    return str(int(value)) if value.is_integer() else repr(value)
