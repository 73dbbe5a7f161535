"""camcal's exceptions.

Every error camcal raises on bad input or bad data is a
:class:`CamcalError`; its message names the argument or file at fault and
says what to do. The subclasses also derive from the matching built-in
exception, so ``except ValueError`` keeps working.
"""


class CamcalError(Exception):
    """Base class of camcal's errors."""


class InvalidInputError(CamcalError, ValueError):
    """An argument is malformed: shape, length, NaN/inf, unknown name."""


class DegenerateError(CamcalError, ValueError):
    """The data are well formed but do not determine the answer: too few
    views, collinear points, boards that are all parallel."""


class NotConvergedError(CamcalError, RuntimeError):
    """An iterative method did not reach its tolerance."""


class ImageError(CamcalError, OSError):
    """An image file is missing, unreadable or corrupt."""
