"""Photos made ready to draw on: 8-bit gray or RGB, and shrunk for thumbnails.

:func:`for_display` converts an array, :func:`shrink` makes it small,
:func:`read_thumbnail` reads a file small (for the report's views: a JPEG
decoded at a fraction of its size, 5-20 times faster than whole).

A photo as :func:`camcal.read_image_native` reads it (gray, gray + alpha,
RGB or RGBA; 8 or 16 bit) becomes an 8-bit ``(H, W)`` gray or
``(H, W, 3)`` RGB array. Alpha is dropped. 16-bit samples are brought to 8
bits as the detector does: shifted right by the significant bits of the
largest sample less 8, so 10- and 12-bit data in a 16-bit file are not
drawn black; full-range data is ``round(v / 257)``.

Shrinking averages boxes of whole source pixels. With ``k = ceil(max(H, W)
/ max_side)`` and ``n' = ceil(n / k)`` pixels along an axis of ``n``, output
pixel ``i`` averages source pixels ``[b_i, b_{i+1})``, ``b_i = round(i n /
n')`` (halves up): the thumbnail spans the whole image, each of its pixels
within half a source pixel of its place on a uniform grid, and a
chessboard does not alias.
"""

from __future__ import annotations

import os

import numpy as np

from . import _camcal
from .detect import path_text
from .errors import InvalidInputError


def for_display(image, name: str = "image") -> np.ndarray:
    """``image`` as 8-bit gray ``(H, W)`` or RGB ``(H, W, 3)``; ``name``
    is the argument the error names.

    >>> twelve_bit = np.array([[0, 1000, 4095]], np.uint16)   # shifted by 12 - 8 = 4
    >>> for_display(twelve_bit)
    array([[  0,  62, 255]], dtype=uint8)
    """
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
            raise InvalidInputError(f"{name} holds NaN or infinity; pass an image of finite gray levels")
        return np.clip(np.rint(f), 0, 255).astype(np.uint8)
    raise InvalidInputError(f"{name} has dtype {a.dtype}; pass uint8 or uint16 gray levels")


def shrink(image, max_side: int) -> np.ndarray:
    """An 8-bit image whose longer side is at most ``max_side`` pixels: the
    box means of the module docs, rounded (compiled); unchanged if already
    small.

    >>> shrink(np.arange(12, dtype=np.uint8).reshape(3, 4), 2)   # boxes of 2 x 2, the last row alone
    array([[ 3,  5],
           [ 9, 11]], dtype=uint8)
    """
    a = np.asarray(image)
    if a.dtype != np.uint8 or a.ndim not in (2, 3):
        raise InvalidInputError(f"image has dtype {a.dtype} and shape {a.shape}; pass uint8 (H, W) or (H, W, C) "
                                "(for_display makes one)")
    _check_side(max_side)
    if max(a.shape[:2]) <= max_side:
        return a
    return _camcal.shrink_image(a, max_side)


def read_thumbnail(path, max_side: int) -> np.ndarray:
    """The photo at ``path`` as an 8-bit gray or RGB thumbnail whose longer
    side is at most ``max_side``: read small (a JPEG at ``m / 8`` of its size
    by libjpeg's scaled inverse DCT, the largest ``m`` that fits, then
    :func:`shrink`), 16-bit samples and alpha as :func:`for_display` does.
    Raises :class:`~camcal.errors.ImageError` naming the file if it cannot
    be read.

    >>> import camcal
    >>> path = camcal.io.write_png("wide.png", np.zeros((48, 1000), np.uint8))
    >>> read_thumbnail(path, 480).shape   # boxes of 3 x 3
    (16, 334)
    """
    _check_side(max_side)
    return _camcal.read_thumbnail(path_text(path), max_side)


def _check_side(max_side) -> None:
    if isinstance(max_side, bool) or not isinstance(max_side, int) or not 1 <= max_side <= 1 << 20:
        raise InvalidInputError(f"max_side={max_side!r}: pass a whole number of pixels, 1 to 2**20")


def read_thumbnails(paths, max_side: int) -> list:
    """:func:`read_thumbnail` of each file, a few at a time (at most 4
    threads: the decoding releases the GIL); None for a file that cannot be
    read (for the report: a blank tile, not a failed report)."""
    from concurrent.futures import ThreadPoolExecutor

    from .errors import ImageError

    def thumbnail(path):
        try:
            return read_thumbnail(path, max_side)
        except (ImageError, OSError):  # changed or gone since it was detected in
            return None

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    with ThreadPoolExecutor(max_workers=max(1, min(4, cores))) as pool:
        return list(pool.map(thumbnail, paths))
