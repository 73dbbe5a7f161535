r"""Chessboard detection: :func:`detect_chessboard` and friends.

camcal's own detector (Rust): saddle-point candidates on a working level of
the image pyramid, a grid grown from seed quadruples with colour checks,
sub-pixel refinement at full resolution, and a canonical corner order (see
the ``camcal-detect`` crate docs). Corners are row-major, column index
fastest; pixels in camcal's convention (``(0, 0)`` = centre of the top-left
pixel).

The origin, corner ``(0, 0)``, is fixed by the board's colours where one
of ``cols``, ``rows`` is even (the corner whose outer diagonal square is
dark), not by where the board lies in the image. OpenCV's detectors number
from the corner they meet first, so the board poses (``rvecs``, ``tvecs``)
of one photo may differ from a cv2 pipeline's by the board's symmetry; the
camera (``K``, ``dist``) does not. Corners are float64: for
``cv2.drawChessboardCorners``, pass ``corners.astype(np.float32)``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from . import _camcal
from ._arrays import as_positive
from ._files import as_path, printable_path, utf8_path
from ._flags import as_flag
from .calib import _pattern
from .errors import ImageError, InvalidInputError


@dataclass(eq=False)
class Detection:
    """The corners of one detected board.

    Attributes
    ----------
    corners : (N, 2) ndarray
        Sub-pixel corner positions, row-major (column index fastest).
    ids : (N, 2) ndarray of int
        ``(col, row)`` of each corner on the board.
    complete : bool
        All ``cols * rows`` corners were found.
    quality : (N,) ndarray
        Contrast-to-noise ratio of each corner's local fit (above ~20:
        clean; below ~5: doubtful).
    image_size : (width, height)
        Of the image the board was found in (the ``image_size`` of
        :func:`camcal.calibrate`).
    orientation : int
        The file's EXIF orientation, 1 (none) to 8 (see
        :func:`read_orientation`); the corners are in the stored pixels
        either way. Set by :func:`detect_chessboard_files`; 1 for arrays.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> img = np.kron((np.indices((5, 6)).sum(0) % 2) * 200 + 30, np.ones((20, 20))).astype(np.uint8)
    >>> img = np.pad(img, 20, constant_values=230)      # 6 x 5 squares of 20 px: 5 x 4 inner corners
    >>> d = camcal.detect_chessboard(img, (5, 4))
    >>> d.ids[:2].tolist(), d.corners[:2].round(1).tolist()   # square edges lie between pixels
    ([[0, 0], [1, 0]], [[39.5, 39.5], [59.5, 39.5]])
    >>> d.object_points(0.03)[1]
    array([0.03, 0.  , 0.  ])
    >>> d
    Detection(20 corners, complete, image_size=(160, 140))
    """

    corners: np.ndarray
    ids: np.ndarray
    complete: bool
    quality: np.ndarray
    image_size: tuple[int, int] | None = None
    orientation: int = 1

    def __repr__(self) -> str:
        """A line, not every array (``d.corners`` and ``d.ids`` print them)."""
        where = f", image_size={tuple(self.image_size)}" if self.image_size is not None else ""
        turned = f", orientation={self.orientation}" if self.orientation != 1 else ""
        return (f"Detection({len(np.asarray(self.corners).reshape(-1, 2))} corners, "
                f"{'complete' if self.complete else 'partial'}{where}{turned})")

    def __eq__(self, other) -> bool:
        """Equal when every attribute holds the same values (arrays of one
        shape and equal entries)."""
        from ._arrays import same_fields

        return same_fields(self, other) if isinstance(other, Detection) else NotImplemented

    def object_points(self, square=1.0):
        """Board coordinates ``(col * square, row * square, 0)`` of the
        detected corners, in the order of ``corners``."""
        square = as_positive(square, "square")
        ids = np.asarray(self.ids, dtype=np.float64)
        if ids.size and not np.isfinite(square * ids.max()):
            raise InvalidInputError(f"square {square:g}: this board of it reaches infinity; give the square in a "
                                    "unit the board fits")
        return np.column_stack([ids[:, 0] * square, ids[:, 1] * square, np.zeros(len(ids))])


def _detection(d, image=None):
    if d is None:
        return None
    size = None if image is None else (int(image.shape[1]), int(image.shape[0]))
    return Detection(corners=d["corners"], ids=d["ids"], complete=bool(d["complete"]), quality=d["quality"],
                     image_size=size)


def _image(image, name="image"):
    if image is None or isinstance(image, (str, bytes, os.PathLike)):
        raise InvalidInputError(f"{name} must be an image array, got {type(image).__name__} {image!r}; read a file "
                                "with camcal.read_image(path), or pass the paths to detect_chessboard_files")
    try:
        a = np.asarray(image)
    except ValueError as exc:  # a ragged list
        raise InvalidInputError(f"{name} must be an image array (H, W) or (H, W, 3): {exc}") from None
    if a.ndim == 3 and a.shape[2] == 1:  # (H, W, 1): gray
        a = a[:, :, 0]
    elif a.ndim == 3 and a.shape[2] == 4:  # RGBA (read_image_native's, PIL's): its colours
        a = a[:, :, :3]
    if a.dtype != np.uint8:
        if a.dtype.kind == "f":
            how = ("np.clip(img * 255, 0, 255).astype(np.uint8) for floats in 0..1, "
                   "np.clip(img, 0, 255).astype(np.uint8) for 0..255")
        else:
            how = ("for 16-bit data keep the significant bits: (img >> max(0, int(img.max()).bit_length() - "
                   "8)).astype(np.uint8); camcal.read_image does this")
        raise InvalidInputError(f"{name} has dtype {a.dtype}; pass uint8 ({how})")
    return a


def detect_chessboard(image, pattern, *, allow_partial=False):
    """Finds the inner corners of a chessboard.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8 array
        Gray or colour (RGB; BGR works too with slightly different luma),
        any strides; RGBA ``(H, W, 4)`` is its colours (alpha ignored).
    pattern : (cols, rows)
        Inner corners per row and per column (a 10 x 7-square board is 9 x 6).
    allow_partial : bool
        Also return boards that are partly outside the image or occluded
        (``complete=False``, consistent ids), with at least 30 % of the
        pattern's corners (and at least 6).

    Returns
    -------
    Detection or None
        None when no board is found (:func:`find_pattern` tells which
        pattern an image shows, when it is another).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> img = np.kron((np.indices((5, 6)).sum(0) % 2) * 200 + 30, np.ones((20, 20))).astype(np.uint8)
    >>> img = np.pad(img, 20, constant_values=230)
    >>> d = camcal.detect_chessboard(img, (5, 4))
    >>> d.corners.shape, d.complete, d.image_size
    ((20, 2), True, (160, 140))
    """
    cols, rows = _pattern(pattern)
    a = _image(image)
    return _detection(_camcal.detect_chessboard(a, (cols, rows), as_flag(allow_partial, "allow_partial")), a)


def _images(images):
    """The uint8 arrays of a list of images (a single image is refused)."""
    if isinstance(images, np.ndarray) and (images.ndim == 2 or (images.ndim == 3 and images.shape[-1] in (3, 4))):
        raise InvalidInputError(
            f"images is one image of shape {images.shape}; pass a list of images (or use detect_chessboard)"
        )
    if images is None or isinstance(images, (str, bytes, os.PathLike)) or not hasattr(images, "__iter__"):
        raise InvalidInputError(f"images must be a list of image arrays, got {type(images).__name__} "
                                f"{images!r:.60}; for files use detect_chessboard_files(paths, pattern)")
    return [_image(im, f"images[{i}]") for i, im in enumerate(images)]


def _fits(image, pattern) -> bool:
    """Whether ``pattern`` fits into ``image`` with squares of 2 pixels (the
    detector refuses it otherwise)."""
    h, w = image.shape[:2]
    big, small = 2 * (max(pattern) + 1), 2 * (min(pattern) + 1)
    return big <= max(w, h) and small <= min(w, h)


def detect_chessboards(images, pattern, *, allow_partial=False):
    """:func:`detect_chessboard` over many images, in parallel (the GIL is
    released). Returns one Detection or None per image.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> img = np.kron((np.indices((5, 6)).sum(0) % 2) * 200 + 30, np.ones((20, 20))).astype(np.uint8)
    >>> img = np.pad(img, 20, constant_values=230)      # 6 x 5 squares of 20 px: 5 x 4 inner corners
    >>> [d is None for d in camcal.detect_chessboards([img, np.zeros_like(img)], (5, 4))]
    [False, True]
    """
    cols, rows = _pattern(pattern)
    arrays = _images(images)
    found = _camcal.detect_chessboards(arrays, (cols, rows), as_flag(allow_partial, "allow_partial"))
    return [_detection(d, a) for d, a in zip(found, arrays)]


#: The probe patterns of :func:`find_pattern`: squares ``s x s`` and
#: halves ``s x s/2``, ``s`` growing by about a third. A board of ``c x r``
#: inner corners is found, as a partial board, by a probe that holds it and
#: whose corners it fills to 30 % (the detector's limit for partial boards).
FIND_PROBES = tuple((s, s) for s in (4, 5, 7, 9, 12, 16, 22, 30)) + tuple((s, s // 2) for s in (9, 12, 16, 22, 30))


def find_pattern(images):
    r"""The inner-corner pattern ``(cols, rows)`` of the chessboard the
    images show, or None: for when :func:`detect_chessboard` finds nothing
    with the pattern given.

    Each image is searched for part of a board with the square probe
    patterns :data:`FIND_PROBES` (partial boards allowed); the extent of a
    grid found, :math:`(\max c - \min c + 1,\ \max r - \min r + 1)` of its
    corner ids, is a candidate. Candidates are tried from the most corners
    down, and the first that some image shows complete is returned (a board
    partly outside every image is not). The order is the detector's, so
    ``(6, 4)`` may come back for a ``4x6`` board: both find it. Boards of
    6 corners or more, up to 30 corners long and up to about 6 times as
    long as wide, are found.

    Parameters
    ----------
    images : list of (H, W) or (H, W, 3) uint8 arrays
        A few images that should show the board (each probe searches all),
        as for :func:`detect_chessboards`.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> img = np.kron((np.indices((5, 6)).sum(0) % 2) * 200 + 30, np.ones((20, 20))).astype(np.uint8)
    >>> img = np.pad(img, 20, constant_values=230)      # 6 x 5 squares
    >>> camcal.detect_chessboard(img, (9, 6)) is None, camcal.find_pattern([img])
    (True, (5, 4))
    """
    from collections import Counter

    arrays = _images(images)
    for i, a in enumerate(arrays):  # (a probe that fits no image would not check them)
        if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] != 3):
            raise InvalidInputError(f"images[{i}] has shape {a.shape}; pass gray (H, W) or colour (H, W, 3) "
                                    "uint8 images (drop alpha first)")
        if a.size == 0:
            raise InvalidInputError(f"images[{i}] is empty (shape {a.shape})")
    seen = Counter()
    for probe in FIND_PROBES:
        fits = [a for a in arrays if _fits(a, probe)]
        for d in (_camcal.detect_chessboards(fits, probe, True) if fits else []):
            if d is not None:
                ids = np.asarray(d["ids"]).reshape(-1, 2)
                c, r = (int(v) for v in ids.max(0) - ids.min(0) + 1)
                if min(c, r) >= 2:
                    seen[(c, r)] += 1
    for pattern in sorted(seen, key=lambda p: (-p[0] * p[1], -seen[p], p)):
        fits = [a for a in arrays if _fits(a, pattern)]
        if any(d is not None for d in _camcal.detect_chessboards(fits, pattern, False)):
            return pattern
    return None


def detect_chessboard_files(paths, pattern, *, allow_partial=False):
    """Reads and detects image files in parallel (Rust: decode + detect).

    Returns, per path, a :class:`Detection`, ``None`` (no board), an
    :class:`~camcal.errors.ImageError` instance (unreadable file) or an
    :class:`~camcal.errors.InvalidInputError` instance (an image too small
    to hold the pattern; one under 8 pixels a side holds no board: ``None``)
    — errors are returned, not raised, so one bad file
    does not stop a batch. When every file read is too small for the
    pattern, the pattern is what is wrong: InvalidInputError is raised.
    Each Detection has an ``image_size`` attribute ``(width, height)`` and
    the file's EXIF ``orientation`` (:func:`read_orientation`).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> img = np.kron((np.indices((5, 6)).sum(0) % 2) * 200 + 30, np.ones((20, 20))).astype(np.uint8)
    >>> img = np.pad(img, 20, constant_values=230)      # 6 x 5 squares of 20 px: 5 x 4 inner corners
    >>> path = camcal.board.write_png("board.png", img)
    >>> found, missing = camcal.detect_chessboard_files([path, "no/such.jpg"], (5, 4))
    >>> found.corners.shape, found.image_size, type(missing).__name__
    ((20, 2), (160, 140), 'ImageError')
    >>> views = [d for d in [found, missing] if isinstance(d, camcal.Detection)]   # the boards found
    >>> len(views)
    1
    """
    cols, rows = _pattern(pattern)
    if isinstance(paths, (str, os.PathLike)):  # one path, not its characters
        paths = [paths]
    if not hasattr(paths, "__iter__"):
        raise InvalidInputError(f"paths must be a list of file names, got {type(paths).__name__} {paths!r:.60}")
    names = [str(as_path(p, "each of paths")) for p in paths]
    ok = [n for n in names if utf8_path(n)]
    partial = as_flag(allow_partial, "allow_partial")
    found = iter(_file_results(_camcal.detect_chessboard_files(ok, (cols, rows), partial)))
    return [next(found) if utf8_path(n) else ImageError(_not_utf8(n)) for n in names]


def _not_utf8(path) -> str:
    return f"{printable_path(path)}: cannot read it: the file name is not valid UTF-8; rename the file"


def path_text(path) -> str:
    """``path`` as the compiled reader's UTF-8 text, else an ImageError
    naming it."""
    text = str(as_path(path))
    if not utf8_path(text):
        raise ImageError(_not_utf8(text))
    return text


def _file_results(raw):
    """The compiled per-file results as :func:`detect_chessboard_files` returns them."""
    out = []
    for status, value, size, orientation in raw:
        if status == "error":
            out.append(ImageError(value))
            continue
        if status == "misfit":
            out.append(InvalidInputError(value))
            continue
        d = _detection(value)
        if d is not None:
            d.image_size, d.orientation = tuple(size), int(orientation)
        out.append(d)
    return out


def read_image(path):
    """Reads an image file (JPEG, PNG, TIFF, BMP; 8 or 16 bit; gray or
    colour) as an (H, W) uint8 gray array, the detector's input.

    Colour is converted to BT.601 luma ``0.299 R + 0.587 G + 0.114 B`` (a
    JPEG's Y). 16-bit samples keep their significant bits: they are shifted
    right by ``max(0, bit_length(max) - 8)``, so 10-bit data (0..1023) by 2
    and 12-bit data by 4; full-range 16-bit data is divided by 257
    (rounded). Raises :class:`~camcal.errors.ImageError` naming the file if
    it is missing, corrupt or truncated. For the image at its own channels
    and bit depth (to undistort it), see :func:`camcal.read_image_native`.

    Example
    -------
    >>> import camcal, numpy as np
    >>> path = camcal.board.write_png("gray.png", np.zeros((4, 5), np.uint8))
    >>> gray = camcal.read_image(path)
    >>> gray.dtype, gray.shape
    (dtype('uint8'), (4, 5))
    """
    return _camcal.read_image(path_text(path))


#: What each EXIF orientation asks a viewer to do with the stored pixels.
ORIENTATIONS = {1: "none", 2: "mirror left to right", 3: "turn by 180 degrees", 4: "mirror top to bottom",
                5: "mirror about the main diagonal (transpose)", 6: "turn 90 degrees clockwise",
                7: "mirror about the other diagonal", 8: "turn 90 degrees counter-clockwise"}


def read_orientation(path):
    """The EXIF orientation of an image file: how a viewer, and
    ``cv2.imread`` by default, turns the stored pixels to show them.

    camcal reads, detects and undistorts the pixels as stored (the
    sensor's grid; for JPEG and PNG files as ``cv2.imread(path, flags |
    cv2.IMREAD_IGNORE_ORIENTATION)`` reads them, while OpenCV turns a TIFF
    by its tag even then), so a calibration fits the stored images, not
    turned ones.
    For a phone photo taken upright, the stored pixel ``(u, v)`` of a
    ``W x H`` image is shown (orientation 6, turned clockwise) at
    ``(H - 1 - v, u)``.

    Returns 1 to 8 as EXIF defines them (``camcal.detect.ORIENTATIONS``):
    1 none, 2 mirrored left to right, 3 turned by 180 degrees, 4 mirrored
    top to bottom, 5 transposed, 6 turned 90 degrees clockwise, 7 mirrored
    about the other diagonal, 8 turned 90 degrees counter-clockwise. 1 for
    a file without the tag (PNG, BMP, most TIFFs), or with a damaged one.
    Read from a JPEG's Exif segment, a PNG's ``eXIf`` chunk or a TIFF's
    first directory. Raises :class:`~camcal.errors.ImageError` naming the
    file if it cannot be opened.

    Example
    -------
    >>> import camcal, numpy as np
    >>> path = camcal.board.write_png("gray.png", np.zeros((4, 5), np.uint8))
    >>> camcal.read_orientation(path)
    1
    """
    return int(_camcal.read_orientation(path_text(path)))
