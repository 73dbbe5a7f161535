"""The PNG encoder of :func:`camcal.io.write_png` and
:func:`camcal.board.write_png` (numpy, zlib and struct: no imaging
library). Each public function keeps its own policy for dtypes and
overwriting; the bytes come from here."""

from __future__ import annotations

import struct
import zlib

import numpy as np

from .errors import InvalidInputError

#: PNG colour type by number of channels: gray, gray + alpha, RGB, RGBA.
_COLOUR_TYPES = {1: 0, 2: 4, 3: 2, 4: 6}


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


def png_bytes(image, dpi=None, name: str = "image") -> bytes:
    """A ``uint8`` or ``uint16`` image, ``(H, W)`` or ``(H, W, C)`` with ``C``
    from 1 to 4 (gray, gray + alpha, RGB, RGBA), as the bytes of a PNG file
    (8 or 16 bits a sample, filter 0, zlib level 6); ``dpi``, if given, as a
    ``pHYs`` chunk so that the image prints at scale. Other dtypes or
    shapes are an InvalidInputError naming ``name``."""
    a = np.asarray(image)
    if a.dtype not in (np.uint8, np.uint16):
        raise InvalidInputError(f"{name} must be uint8 or uint16 to be written as PNG, got dtype {a.dtype}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in _COLOUR_TYPES:
        raise InvalidInputError(f"{name} of shape {a.shape} cannot be written as PNG: it must be (H, W) or "
                                "(H, W, C) with C = 1 (gray), 2 (gray + alpha), 3 (RGB) or 4 (RGBA)")
    h, w, c = a.shape
    if not (1 <= h < 2**31 and 1 <= w < 2**31):
        raise InvalidInputError(f"{name} of shape {a.shape} cannot be a PNG image (1 to 2^31 - 1 pixels a side)")
    depth = 8 * a.dtype.itemsize
    rows = np.ascontiguousarray(a, dtype=">u2" if depth == 16 else np.uint8).reshape(h, -1).view(np.uint8)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows], axis=1).tobytes()  # filter 0 on every row
    out = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, depth, _COLOUR_TYPES[c], 0, 0, 0))
    if dpi is not None:
        ppm = round(float(dpi) / 0.0254)  # pixels a metre
        out += _chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1))
    return out + _chunk(b"IDAT", zlib.compress(raw, 6)) + _chunk(b"IEND", b"")
