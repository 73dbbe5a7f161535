"""camcal's exceptions.

Every error camcal raises on bad input or bad data is a
:class:`CamcalError`; its message names the argument or file at fault and
says what to do. The subclasses also derive from the matching built-in
exception, so ``except ValueError`` keeps working.
"""


class CamcalError(Exception):
    """Base class of camcal's errors.

    Examples
    --------
    >>> import camcal
    >>> try:
    ...     camcal.calibrate([], [], (640, 480))
    ... except camcal.CamcalError as exc:          # any of camcal's errors
    ...     print(f"{type(exc).__name__}: {exc}")
    InvalidInputError: no views given; pass one array of points per image
    """


class InvalidInputError(CamcalError, ValueError):
    """An argument is malformed: shape, length, NaN/inf, unknown name.

    Examples
    --------
    >>> import camcal
    >>> try:
    ...     camcal.rodrigues([0, 0])
    ... except ValueError as exc:                  # an InvalidInputError is a ValueError too
    ...     print(exc)
    rvec must have shape (3,) or (n, 3), got (2,)
    """


class DegenerateError(CamcalError, ValueError):
    """The data are well formed but do not determine the answer: too few
    views, collinear points, boards that are all parallel.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> board = camcal.board_points((9, 6), 0.03)
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> parallel = [camcal.project_points(board, [0, 0, 0], [-0.1, -0.08, z], K) for z in (0.5, 0.6, 0.7)]
    >>> try:
    ...     camcal.calibrate([board] * 3, parallel, (640, 480))
    ... except camcal.DegenerateError as exc:
    ...     print(str(exc).split(" (")[0])
    the 3 boards are all parallel to each other
    """


class NotConvergedError(CamcalError, RuntimeError):
    """An iterative method did not reach its tolerance.

    Examples
    --------
    >>> import camcal
    >>> issubclass(camcal.NotConvergedError, RuntimeError), issubclass(camcal.NotConvergedError, camcal.CamcalError)
    (True, True)
    """


class ImageError(CamcalError, OSError):
    """An image file is missing, unreadable or corrupt.

    Examples
    --------
    >>> import camcal
    >>> try:
    ...     camcal.read_image("no/such.png")
    ... except OSError as exc:                     # an ImageError is an OSError too
    ...     print(type(exc).__name__, "|", str(exc).split(": ")[:2])
    ImageError | ['no/such.png', 'cannot open it']
    """


class AmbiguousModelWarning(UserWarning):
    """Distortion coefficients were given without their model, and their
    number means one camera model to OpenCV's calibrateCamera and another
    to cv2.fisheye: four coefficients are read as OpenCV's pinhole ones,
    ``(k1, k2, p1, p2)``; a fisheye camera's four are ``model="fisheye4"``.

    Examples
    --------
    >>> import warnings, camcal, numpy as np
    >>> K = np.array([[300.0, 0, 320], [0, 300, 240], [0, 0, 1]])
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = camcal.project_camera_points([[0.1, 0.2, 1.0]], K, [0.01, 0.002, 0.0, 0.0])
    >>> caught[0].category.__name__
    'AmbiguousModelWarning'
    >>> _ = camcal.project_camera_points([[0.1, 0.2, 1.0]], K, [0.01, 0.002, 0.0, 0.0], model="fisheye4")  # said
    """
