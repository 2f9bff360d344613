"""A PNG encoder for rendered figures: the pixels Pillow would store, in a third of its time.

matplotlib saves a PNG through Pillow, whose encoder picks one of the five PNG row
filters for every row by trying all of them, then deflates at zlib level 6.  On the
figures of a reproduction (white background, thin lines, text) that costs about
45 ms per figure, more than any single stage of drawing it except the layout.  Here
the rows are stored unfiltered (filter type 0) and deflated at :data:`ZLIB_LEVEL`:
measured on the 30 figures of a reproduction, 0.29 s instead of 1.37 s of CPU for
3.25 instead of 2.88 MB (``docs/speed-reproduce.md``, session 5).

The file holds the same image: 8-bit RGBA, non-interlaced, the same pixel values
(``tests/unit/test_reproduce_figures.py`` decodes both with Pillow and compares), the
resolution in a ``pHYs`` chunk as Pillow writes it, and the metadata as ``tEXt``
chunks.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

__all__ = ["ZLIB_LEVEL", "encode_png", "text_chunks_ok"]

#: zlib level of the image data: levels 1-3 are zlib's fast deflate (0.28-0.29 s for the
#: 30 figures), 4-6 its lazy one (0.66-0.80 s); 3 gives the smallest files of the fast ones
ZLIB_LEVEL = 3

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: bytes of an 8-bit RGBA pixel, and of the filter-type byte that starts each stored row
_PIXEL_BYTES = 4
_FILTER_BYTES = 1


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def text_chunks_ok(metadata: Mapping[str, str | None]) -> bool:
    """Whether :func:`encode_png` stores ``metadata`` as Pillow does (Latin-1 ``tEXt``).

    Pillow writes a key or value outside Latin-1 as ``iTXt``; such metadata is left to it.
    """
    for k, v in metadata.items():
        if v is None:
            continue
        if not isinstance(k, str) or not isinstance(v, str) or not 1 <= len(k) <= 79:
            return False
        try:
            k.encode("latin-1")
            v.encode("latin-1")
        except UnicodeEncodeError:
            return False
    return True


def encode_png(
    rgba: NDArray[np.uint8],
    dpi: float,
    metadata: Mapping[str, str | None] | None = None,
    level: int = ZLIB_LEVEL,
) -> bytes:
    """The PNG file of an ``(height, width, 4)`` uint8 RGBA image.

    Parameters
    ----------
    rgba : ndarray of uint8, shape (height, width, 4)
        The pixels, top row first (as ``FigureCanvasAgg.buffer_rgba`` gives them).
    dpi : float
        Resolution, stored in pixels per metre as Pillow stores it.
    metadata : mapping, optional
        ``tEXt`` entries (``None`` values are skipped, as matplotlib skips them); keys
        and values must be Latin-1 (:func:`text_chunks_ok`).
    level : int
        zlib level of the image data.

    Returns
    -------
    bytes
    """
    img = np.asarray(rgba)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != _PIXEL_BYTES:
        raise ValueError(f"need an (height, width, 4) uint8 image, got {img.dtype} {img.shape}")
    height, width = int(img.shape[0]), int(img.shape[1])
    # every row starts with filter type 0 (none)
    rows = np.zeros((height, _PIXEL_BYTES * width + _FILTER_BYTES), dtype=np.uint8)
    rows[:, _FILTER_BYTES:] = img.reshape(height, _PIXEL_BYTES * width)
    ppm = int(dpi / 0.0254 + 0.5)
    parts = [
        _SIGNATURE,
        _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)),
        _chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)),
    ]
    for k, v in (metadata or {}).items():
        if v is not None:
            parts.append(_chunk(b"tEXt", k.encode("latin-1") + b"\0" + v.encode("latin-1")))
    parts.append(_chunk(b"IDAT", zlib.compress(rows.data, level)))
    parts.append(_chunk(b"IEND", b""))
    return b"".join(parts)
