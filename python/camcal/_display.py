"""Photos made ready to draw on: 8-bit gray or RGB, and shrunk for thumbnails.

A photo as :func:`camcal.read_image_native` reads it (gray, gray + alpha,
RGB or RGBA; 8 or 16 bit) becomes an 8-bit ``(H, W)`` gray or
``(H, W, 3)`` RGB array. Alpha is dropped. 16-bit samples are brought to 8
bits as the detector does: shifted right by the significant bits of the
largest sample less 8, so 10- and 12-bit data in a 16-bit file are not
drawn black; full-range data is ``round(v / 257)``.

Shrinking averages boxes of whole source pixels. Output pixel ``i`` averages
source rows ``[b_i, b_{i+1})`` with ``b_i = round(i n / n')``, so the
thumbnail spans the whole image, each of its pixels within half a source
pixel of its place on a uniform grid, and a chessboard does not alias.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InvalidInputError


def for_display(image, name: str = "image") -> np.ndarray:
    """``image`` as 8-bit gray ``(H, W)`` or RGB ``(H, W, 3)``; ``name``
    is the argument the error names."""
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] in (1, 2):  # gray, gray + alpha
        a = a[:, :, 0]
    elif a.ndim == 3 and a.shape[2] in (3, 4):  # RGB, RGBA
        a = a[:, :, :3]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)) or min(a.shape[:2]) == 0:
        raise InvalidInputError(f"{name} has shape {a.shape}; pass an (H, W) gray or (H, W, 3) colour image")
    if a.dtype == np.uint8:
        return a
    if a.dtype == np.uint16:
        top = int(a.max())
        shift = max(0, top.bit_length() - 8)
        if shift >= 8:
            return ((a.astype(np.uint32) + 128) // 257).astype(np.uint8)
        return (a >> shift).astype(np.uint8)
    if a.dtype.kind in "fiu" and a.dtype != np.bool_:
        f = a.astype(np.float64)
        if not np.isfinite(f).all():
            raise InvalidInputError(f"{name} holds NaN or infinity; pass an image of finite grey levels")
        return np.clip(np.rint(f), 0, 255).astype(np.uint8)
    raise InvalidInputError(f"{name} has dtype {a.dtype}; pass uint8 or uint16 grey levels")


def shrink(image: np.ndarray, max_side: int) -> np.ndarray:
    """An 8-bit image whose longer side is at most ``max_side`` pixels: the
    mean of boxes of ``k = ceil(longer side / max_side)`` pixels a side (a
    pixel more or less at some), as uint8; unchanged if already small."""
    h, w = image.shape[:2]
    k = math.ceil(max(h, w) / max_side)
    if k <= 1:
        return image
    out = image
    for axis, n in ((0, h), (1, w)):
        bounds = np.rint(np.linspace(0, n, math.ceil(n / k) + 1)).astype(np.intp)
        sums = np.add.reduceat(out, bounds[:-1], axis=axis, dtype=np.float64)
        counts = np.diff(bounds).reshape((-1,) + (1,) * (out.ndim - 1 - axis))
        out = sums / counts
    return np.rint(out).astype(np.uint8)
