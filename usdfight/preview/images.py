"""Preview images through OpenImageIO: PNG frames, half-float EXR frames, contact sheets.

Every file is written atomically (to a temporary beside the target, then renamed). Frame
files are named from the shot's time codes, ``preview.1001.png``. EXR frames hold linear
half-float RGB (the rendered sRGB decoded) with ZIP compression and carry the shot name,
frame (time code) and tool version in their header as ``usdfight:shot``, ``usdfight:frame``
and ``usdfight:version`` (and ``Software``); PNG frames carry the same as text chunks (the
frame as a string there, ``"1001"``, since PNG text holds strings only).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

import usdfight
from usdfight.errors import UnreadableFile
from usdfight.fileio import atomic_path

PNG_COMPRESSION = 3
"""zlib level for PNG frames: level 3 writes about twice as fast as 6 for 5-10 % more bytes."""
PNG_FILTER_NONE = 8
"""libpng's "no row filter": rendered frames (flat shaded areas) come out both smaller and
about twice as fast to write as with libpng's adaptive filtering."""


def frame_name(time_code: float, stem: str = "preview", extension: str = "png") -> str:
    """File name of the frame at ``time_code``: ``preview.1001.png`` (``preview.1001.500.png``
    for a fractional time code)."""
    if float(time_code).is_integer():
        number = f"{int(time_code):04d}"
    else:
        number = f"{time_code:08.3f}"
    return f"{stem}.{number}.{extension}"


def frame_metadata(shot_name: str, time_code: float) -> dict[str, object]:
    """Header attributes every preview frame carries."""
    return {"usdfight:shot": shot_name, "usdfight:frame": float(time_code),
            "usdfight:version": usdfight.__version__,
            "Software": f"usdfight {usdfight.__version__}"}


def srgb_to_linear(image: np.ndarray) -> np.ndarray:
    """``(H, W, C)`` uint8 sRGB to float32 linear values in [0, 1] (IEC 61966-2-1)."""
    values = np.asarray(image, dtype=np.float32) / 255.0
    return np.where(values <= 0.04045, values / 12.92,
                    ((values + 0.055) / 1.055) ** 2.4).astype(np.float32)


def write_png(path: str | os.PathLike, image: np.ndarray,
              metadata: dict[str, object] | None = None) -> Path:
    """Write ``(H, W, 3)`` uint8 ``image`` as an 8-bit PNG with ``metadata`` text chunks."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    spec = oiio.ImageSpec(image.shape[1], image.shape[0], image.shape[2], oiio.UINT8)
    spec.attribute("png:compressionLevel", PNG_COMPRESSION)
    spec.attribute("png:filter", PNG_FILTER_NONE)
    # PNG text chunks hold strings only: OpenImageIO drops numeric attributes there.
    _set_attributes(spec, {key: value if isinstance(value, str) else f"{value:g}"
                           for key, value in (metadata or {}).items()})
    return _write(path, spec, image)


def write_exr(path: str | os.PathLike, image: np.ndarray,
              metadata: dict[str, object] | None = None) -> Path:
    """Write ``(H, W, 3)`` uint8 sRGB ``image`` as a linear half-float, ZIP-compressed EXR."""
    linear = srgb_to_linear(image)
    spec = oiio.ImageSpec(linear.shape[1], linear.shape[0], linear.shape[2], oiio.HALF)
    spec.attribute("compression", "zip")
    _set_attributes(spec, metadata)
    return _write(path, spec, linear)


def read_image(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, object]]:
    """Pixels ``(H, W, C)`` (uint8 for 8-bit files, float32 otherwise) and header attributes."""
    source = oiio.ImageInput.open(str(path))
    if source is None:
        raise UnreadableFile(f"{path}: OpenImageIO cannot read it ({oiio.geterror()})")
    try:
        spec = source.spec()
        pixel_type = oiio.UINT8 if spec.format == oiio.TypeDesc(oiio.UINT8) else oiio.FLOAT
        pixels = source.read_image(0, 0, 0, spec.nchannels, pixel_type)
        attributes = {item.name: item.value for item in spec.extra_attribs}
    finally:
        source.close()
    return np.asarray(pixels), attributes


def contact_sheet(tiles: list[tuple[np.ndarray, str]], target: str | os.PathLike,
                  columns: int = 4, tile_width: int = 320, title: str = "") -> Path:
    """Paste ``tiles`` (``(H, W, 3)`` uint8 image, caption) into a grid ``tile_width`` wide each.

    Tiles keep the images' aspect, are separated by a 4-pixel gutter and captioned in their
    lower right corner; ``title`` (when given) runs along a band at the top. The sheet is
    8-bit sRGB, written atomically in the format ``target``'s suffix names.
    """
    if not tiles:
        raise ValueError("a contact sheet needs at least one frame")
    first_height, first_width = tiles[0][0].shape[:2]
    tile_height = max(1, round(tile_width * first_height / first_width))
    gutter = 4
    columns = max(1, min(columns, len(tiles)))
    rows = -(-len(tiles) // columns)
    title_height = 28 if title else 0
    width = columns * tile_width + (columns + 1) * gutter
    height = title_height + rows * tile_height + (rows + 1) * gutter
    sheet = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, oiio.UINT8))
    oiio.ImageBufAlgo.fill(sheet, (0.08, 0.08, 0.09))
    if title:
        oiio.ImageBufAlgo.render_text(sheet, gutter + 4, 20, title, 18, "", (0.92, 0.92, 0.92))
    for index, (image, caption) in enumerate(tiles):
        source = oiio.ImageBuf(np.ascontiguousarray(image, dtype=np.uint8))
        tile = oiio.ImageBufAlgo.resize(source, roi=oiio.ROI(0, tile_width, 0, tile_height, 0, 1,
                                                             0, 3))
        row, column = divmod(index, columns)
        x = gutter + column * (tile_width + gutter)
        y = title_height + gutter + row * (tile_height + gutter)
        oiio.ImageBufAlgo.paste(sheet, x, y, 0, 0, tile)
        if caption:
            # Lower right: the frames' own caption (when drawn) sits lower left.
            extent = oiio.ImageBufAlgo.text_size(caption, 16, "")
            oiio.ImageBufAlgo.render_text(sheet, x + tile_width - extent.width - 8,
                                          y + tile_height - 8, caption, 16, "",
                                          (1.0, 1.0, 0.6))
    # One file, meant to be mailed or committed: squeeze it (PNG level 9, JPEG quality 85).
    sheet.specmod().attribute("png:compressionLevel", 9)
    sheet.specmod().attribute("compression", "jpeg:85")
    target = Path(target)
    with atomic_path(target) as temp:
        if not sheet.write(str(temp)):
            raise UnreadableFile(f"{target}: OpenImageIO could not write it ({sheet.geterror()})")
    return target


def _set_attributes(spec: oiio.ImageSpec, metadata: dict[str, object] | None) -> None:
    for key, value in (metadata or {}).items():
        if isinstance(value, bool):
            value = int(value)
        spec.attribute(key, value)


def _write(path: str | os.PathLike, spec: oiio.ImageSpec, pixels: np.ndarray) -> Path:
    path = Path(path)
    with atomic_path(path) as temp:
        output = oiio.ImageOutput.create(str(temp))
        if output is None:
            raise UnreadableFile(f"{path}: OpenImageIO has no writer for this format "
                                 f"({oiio.geterror()})")
        if not output.open(str(temp), spec):
            raise UnreadableFile(f"{path}: OpenImageIO could not open it for writing "
                                 f"({output.geterror()})")
        ok = output.write_image(pixels)
        output.close()
        if not ok:
            raise UnreadableFile(f"{path}: OpenImageIO could not write it ({output.geterror()})")
    return path
