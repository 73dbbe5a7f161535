"""Boolean options, checked without numpy (the command line's file checks
run before numpy is imported)."""

from __future__ import annotations

import operator

from .errors import InvalidInputError


def is_bool(value) -> bool:
    """Whether ``value`` is a bool: Python's or numpy's (``np.True_``,
    whose type is named ``bool_`` before numpy 2 and ``bool`` since)."""
    return isinstance(value, bool) or (type(value).__name__ in ("bool", "bool_")
                                       and type(value).__module__ == "numpy")


def as_flag(value, name: str) -> bool:
    """``value`` as a bool: True or False (Python's or numpy's, also as a
    0-d array), or an integer 0 or 1 (numpy's too); anything else, a string
    above all (``"no"`` would be true), or None, is an
    :class:`~camcal.errors.InvalidInputError` naming ``name``."""
    if type(value).__name__ == "ndarray" and getattr(value, "shape", None) == () and value.dtype.kind in "bi":
        value = value.item()
    if is_bool(value):
        return bool(value)
    if not isinstance(value, (str, bytes, float)) and value is not None:
        try:
            v = operator.index(value)
        except TypeError:
            pass
        else:
            if v in (0, 1):
                return bool(v)
    raise InvalidInputError(f"{name} must be True or False, got {value!r:.60}")
