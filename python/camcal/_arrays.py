"""Argument normalisation shared by the public functions, and the median
and value equality they share."""

from __future__ import annotations

import math
import numbers
import operator

import numpy as np

from . import _camcal
from .errors import InvalidInputError

# numpy's C API, before any call that passes or returns arrays (a failure to
# load it later, such as a Ctrl-C at that moment, would be a Rust panic).
if _camcal.load_numpy_api():  # a signal stopped the first attempt: stop as it asked
    from ._files import check_terminated

    check_terminated()  # the executable's handler recorded it (SIGTERM, SIGHUP; Ctrl-C)
    raise KeyboardInterrupt


def _float64(a) -> np.ndarray:
    """``a`` as a C-contiguous float64 array; a complex array is a
    TypeError (numpy would drop its imaginary part with only a warning), a
    boolean one too (as :func:`as_number` refuses a bool), and so is None,
    alone or among the values (numpy would make it NaN)."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64:
        return np.ascontiguousarray(a)
    if a is None:
        raise TypeError("None; pass numbers")
    raw = np.asarray(a)
    if raw.dtype.kind == "c":
        raise TypeError("complex numbers; pass real ones")
    if raw.dtype.kind == "b":
        raise TypeError("booleans; pass numbers")
    if raw.dtype.kind == "O" and any(v is None for v in raw.reshape(-1)):
        raise TypeError("None among the values; pass numbers")
    return np.ascontiguousarray(raw, dtype=np.float64)


def as_points(a, width: int, name: str) -> np.ndarray:
    """``a`` as a C-contiguous float64 ``(n, width)`` array; a single point
    of shape ``(width,)`` becomes ``(1, width)``, and OpenCV's ``(n, 1,
    width)`` (cornerSubPix, findChessboardCorners) and ``(1, n, width)``
    ``(n, width)``."""
    try:
        arr = _float64(a)
    except (TypeError, ValueError, OverflowError) as e:
        raise InvalidInputError(f"{name} must be a numeric array of shape (n, {width}): {e}") from None
    if arr.ndim == 1 and arr.shape[0] == width:
        arr = arr.reshape(1, width)
    if arr.ndim == 3 and arr.shape[2] == width and 1 in arr.shape[:2]:
        arr = arr.reshape(-1, width)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise InvalidInputError(f"{name} must have shape (n, {width}), got {arr.shape}")
    return arr


def as_batch(a, shape: tuple[int, ...], name: str) -> tuple[np.ndarray, bool]:
    """``a`` as float64 ``(n, *shape)``, and whether it was a single item;
    NaN or inf entries are refused (a rotation of them is no rotation)."""
    try:
        arr = _float64(a)
    except (TypeError, ValueError, OverflowError) as e:
        raise InvalidInputError(f"{name} must be numeric: {e}") from None
    single = arr.shape == shape
    if single:
        arr = arr.reshape((1, *shape))
    if arr.shape[1:] != shape:
        raise InvalidInputError(f"{name} must have shape {shape} or (n, {', '.join(map(str, shape))}), got "
                                f"{arr.shape}")
    bad = ~np.isfinite(arr).all(axis=tuple(range(1, arr.ndim)))
    if bad.any():
        raise InvalidInputError(f"{name} holds NaN or inf (item {int(np.flatnonzero(bad)[0])})")
    return arr, single


def as_vector(a, length: int | None, name: str) -> np.ndarray:
    """``a`` as a float64 vector (of ``length`` entries if given)."""
    try:
        arr = _float64(a).reshape(-1)
    except (TypeError, ValueError, OverflowError) as e:
        raise InvalidInputError(f"{name} must be a numeric vector: {e}") from None
    if length is not None and arr.shape[0] != length:
        shape = np.shape(a)
        if shape == (3, 3) and length == 3 and name.startswith("rvec"):  # a rotation matrix, not a vector
            raise InvalidInputError(f"{name} must be a Rodrigues vector of 3 entries, got a 3 x 3 matrix: for a "
                                    f"rotation matrix R pass camcal.rotation_to_rodrigues(R) (as cv2.Rodrigues(R)[0])")
        several = (len(shape) == 2 and length in shape) or (len(shape) == 3 and shape[1:] == (length, 1))
        if several and arr.shape[0] % length == 0:  # (n, 3) as cal.rvecs, (n, 3, 1) as cv2's tuple of rvecs
            raise InvalidInputError(f"{name} must be one vector of {length} entries, got shape {shape} "
                                    f"({arr.shape[0] // length} of them): pass one at a time, e.g. {name}[i]")
        raise InvalidInputError(f"{name} must have {length} entries, got {arr.shape[0]}")
    return arr


def as_matrix3(a, name: str) -> np.ndarray:
    """``a`` as a float64 3 x 3 matrix."""
    if a is None:
        raise InvalidInputError(f"{name} must be a 3 x 3 matrix, got None")
    try:
        arr = _float64(a)
    except (TypeError, ValueError, OverflowError) as e:
        raise InvalidInputError(f"{name} must be a numeric 3 x 3 matrix: {e}") from None
    if arr.shape != (3, 3):
        raise InvalidInputError(f"{name} must be a 3 x 3 matrix, got shape {arr.shape}")
    return arr


def as_camera_matrix(a, name: str = "K") -> np.ndarray:
    """``a`` as an intrinsic matrix: finite, positive focal lengths, last
    row ``[0, 0, 1]`` and ``K[1, 0] = 0``."""
    K = as_matrix3(a, name)
    if not np.isfinite(K).all():
        raise InvalidInputError(f"{name} holds NaN or inf")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise InvalidInputError(f"{name} has focal lengths fx = {K[0, 0]:g}, fy = {K[1, 1]:g}; both must be positive")
    if not (K[1, 0] == 0 and np.allclose(K[2], [0, 0, 1], rtol=0, atol=1e-12)):
        raise InvalidInputError(f"{name}'s last row is not [0, 0, 1] or {name}[1, 0] is not 0 (not an intrinsic "
                                "matrix)")
    return K


def as_number(value, name: str, what: str = "a number") -> float:
    """``value`` as a float (``what`` it must be, for the message); a
    string, None, an array or a bool is an InvalidInputError. The caller
    checks the range."""
    refused = isinstance(value, (str, bytes, bool, np.bool_)) or np.iscomplexobj(value) or (
        isinstance(value, np.ndarray) and (value.ndim > 0 or value.dtype == bool))
    if refused:
        raise InvalidInputError(f"{name} must be {what}, got {value!r:.60}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be {what}, got {value!r:.60}") from None


def as_positive(value, name: str) -> float:
    """``value`` as a finite float greater than zero (:func:`as_number`)."""
    v = as_number(value, name, "a positive number")
    if not (math.isfinite(v) and v > 0):
        raise InvalidInputError(f"{name} must be a positive number, got {value!r:.60}")
    return v


def as_pair(value, name: str, *, positive: bool = False) -> tuple[float, float]:
    """``value`` as two finite floats (each greater than zero if ``positive``)."""
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be a pair of numbers, got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or (positive and not (a > 0 and b > 0)):
        raise InvalidInputError(f"{name} must be {'positive' if positive else 'finite'} numbers, got {value!r}")
    return a, b


def as_size(image_size, name: str = "image_size") -> tuple[int, int]:
    """``(width, height)`` as two positive ints, at most :data:`MAX_SIDE`."""
    try:
        w, h = image_size
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be (width, height) in pixels, got {image_size!r}") from None
    w, h = _whole(w, name), _whole(h, name)
    if w <= 0 or h <= 0:
        raise InvalidInputError(f"{name} must be positive, got ({w}, {h})")
    if max(w, h) > MAX_SIDE:
        def shown(v):
            return str(v) if v < 10**15 else f"a {len(str(v))}-digit number"

        raise InvalidInputError(f"{name} must be at most {MAX_SIDE} pixels a side, got ({shown(w)}, {shown(h)}): "
                                "pass the image's (width, height) in pixels")
    return w, h


#: The largest image side :func:`as_size` takes (the Rust side's 32-bit
#: pixel coordinates).
MAX_SIDE = 2**31 - 1


def _whole(value, name: str) -> int:
    """``value`` as an int: an integer, or a float with a whole value (never
    truncated)."""
    if isinstance(value, (bool, np.bool_)) or (isinstance(value, np.ndarray) and value.dtype == bool):
        raise InvalidInputError(f"{name} must be an integer, got {value!r}")
    try:
        return operator.index(value)
    except TypeError:
        pass
    try:
        f = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"{name} must be an integer, got {value!r}") from None
    if not (math.isfinite(f) and f == int(f)):
        raise InvalidInputError(f"{name} must be a whole number, got {value!r}")
    return int(f)


def as_count(value, name: str, minimum: int = 0, maximum: int | None = None) -> int:
    """An int in ``[minimum, maximum]``."""
    v = _whole(value, name)
    if v < minimum or (maximum is not None and v > maximum):
        bound = f"between {minimum} and {maximum}" if maximum is not None else f"at least {minimum}"
        raise InvalidInputError(f"{name} must be {bound}, got {v}")
    return v


def median(values) -> float:
    """The median of all entries of ``values`` in float64, as ``np.median``
    of a float64 array gives it (NaN if any entry is NaN; NaN for no
    entries).

    ``np.median`` imports ``numpy.ma`` on its first call (8-18 ms, most of a
    command's judging time); this partitions instead.

    >>> median([3.0, 1.0, 2.0, 10.0])
    2.5
    """
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    n = x.size
    if n == 0 or np.isnan(x).any():
        return math.nan
    k = n // 2
    if n % 2:
        return float(np.partition(x, k)[k])
    part = np.partition(x, (k - 1, k))
    return float((part[k - 1] + part[k]) / 2.0)


def same(a, b) -> bool:
    """Whether ``a`` and ``b`` hold the same values: arrays of one shape and
    equal entries (NaN equal to NaN), dicts of the same keys, sequences of
    the same length, each compared so, anything else by ``==``; the
    equality of :class:`camcal.Calibration` and :class:`camcal.Detection`.

    >>> same({"K": np.eye(3), "files": ["a.jpg"]}, {"K": np.eye(3), "files": ["a.jpg"]})
    True
    >>> same(np.array([1.0, np.nan]), np.array([1.0, np.nan])), same(np.zeros(2), np.zeros(3))
    (True, False)
    >>> same(np.float32("nan"), np.float32("nan")), same(np.zeros(2), [[1, 2], [3]])
    (True, False)
    """
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        try:
            a, b = np.asarray(a), np.asarray(b)
        except ValueError:  # a ragged list against an array
            return False
        if a.shape != b.shape:
            return False
        try:
            return bool(np.array_equal(a, b, equal_nan=True))
        except TypeError:  # (entries NaN has no meaning for)
            return bool(np.array_equal(a, b))
    if isinstance(a, dict) or isinstance(b, dict):
        return (isinstance(a, dict) and isinstance(b, dict) and a.keys() == b.keys()
                and all(same(a[k], b[k]) for k in a))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, numbers.Real) and isinstance(b, numbers.Real) and a != a and b != b:  # NaN, of any float type
        return True
    return bool(a == b)


def same_fields(a, b) -> bool:
    """Whether two dataclass instances of one class hold the same values in
    every field (:func:`same`)."""
    from dataclasses import fields

    return type(a) is type(b) and all(same(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))
