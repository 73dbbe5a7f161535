"""camcal's parameter and model names (plain tuples and dicts, no numpy), so
the command line can check its arguments before the numeric modules load.
:mod:`camcal.calibration` re-exports all of them."""

#: Intrinsic parameter names, in the order of camcal's parameter vector.
PARAMETER_NAMES = (
    "fx", "fy", "cx", "cy", "skew",
    "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4",
    "xi", "alpha",
)

#: OpenCV order of the distortion vector of the pinhole models.
DIST_ORDER = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4")
DIST_ORDER_PINHOLE = DIST_ORDER

#: Lens models: name -> the parameters the model estimates besides the
#: pinhole intrinsics.
#: ``dist`` arrays of the pinhole models follow OpenCV's order (k1, k2, p1,
#: p2, k3, k4, k5, k6, s1, s2, s3, s4) truncated to ``DIST_LENGTH[model]``;
#: ``fisheye4`` has cv::fisheye's (k1, k2, k3, k4), ``double_sphere`` (xi,
#: alpha).
MODEL_PARAMETERS = {
    "none": (),
    "radial3": ("k1", "k2", "k3"),
    "brown5": ("k1", "k2", "p1", "p2", "k3"),
    "rational8": ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
    "thin_prism12": ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4"),
    "fisheye4": ("k1", "k2", "k3", "k4"),
    "double_sphere": ("xi", "alpha"),
}

#: Length of the OpenCV-ordered ``dist`` vector of each model.
DIST_LENGTH = {"none": 0, "radial3": 5, "brown5": 5, "rational8": 8, "thin_prism12": 12, "fisheye4": 4,
               "double_sphere": 2}

#: Names of the ``dist`` entries of each model, in order.
DIST_NAMES = {
    **{m: DIST_ORDER_PINHOLE[:n] for m, n in (("none", 0), ("radial3", 5), ("brown5", 5), ("rational8", 8),
                                              ("thin_prism12", 12))},
    "fisheye4": ("k1", "k2", "k3", "k4"),
    "double_sphere": ("xi", "alpha"),
}

#: Models that are not a pinhole with distortion.
FISHEYE_MODELS = ("fisheye4", "double_sphere")

#: The largest chessboard pattern camcal takes: inner corners a side, and in
#: all (a printed board has tens a side; this only stops sizes that would
#: exhaust memory or overflow before any image is looked at).
MAX_PATTERN_SIDE = 10_000
MAX_PATTERN_CORNERS = 1_000_000


def pattern_too_large(cols: int, rows: int) -> str | None:
    """Why the pattern ``cols x rows`` is beyond :data:`MAX_PATTERN_SIDE` /
    :data:`MAX_PATTERN_CORNERS`, or None."""
    if max(cols, rows) > MAX_PATTERN_SIDE or cols * rows > MAX_PATTERN_CORNERS:
        return (f"pattern {cols} x {rows} is too large (at most {MAX_PATTERN_SIDE} inner corners a side and "
                f"{MAX_PATTERN_CORNERS} in all); give the inner corners (cols, rows) of the printed board")
    return None
