r"""Calibration from correspondences: :func:`calibrate`.

The method (``docs/math.md``): a homography per view (normalised DLT, then
the geometric error), Zhang's closed-form intrinsics from :math:`V b = 0`
by SVD, the extrinsics of each view with the nearest-rotation correction,
then the maximum-likelihood estimate of all parameters,

.. math:: \min_{K, d, \{R_i, t_i\}} \sum_i \sum_j \| m_{ij} - \pi(K, d, R_i, t_i, M_j) \|^2

by a sparse Levenberg-Marquardt (Schur complement over the poses, cost
linear in the number of views), and the covariance
:math:`\sigma^2 (J^T J)^{-1}` with :math:`\sigma^2 = F / (2N - m - 6V)`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping

import numpy as np

from . import _camcal
from ._arrays import as_count, as_matrix3, as_number, as_points, as_positive
from ._names import pattern_too_large
from ._flags import as_flag, is_bool
from .calibration import DIST_LENGTH, MODEL_PARAMETERS, PARAMETER_NAMES, Calibration
from .errors import DegenerateError, InvalidInputError, NotConvergedError
from .models import resolve


def board_points(pattern, square=1.0):
    """Inner-corner coordinates of a chessboard on its plane ``Z = 0``.

    Row-major, column index fastest: corner ``(col, row)`` is at
    ``(col * square, row * square, 0)``, index ``row * cols + col``.

    Parameters
    ----------
    pattern : (cols, rows)
        Inner corners per row and per column.
    square : float
        Square size, in the unit the poses should have.

    Examples
    --------
    >>> import camcal
    >>> camcal.board_points((3, 2), 25.0)[:4]
    array([[ 0.,  0.,  0.],
           [25.,  0.,  0.],
           [50.,  0.,  0.],
           [ 0., 25.,  0.]])
    """
    cols, rows = _pattern(pattern)
    square = as_positive(square, "square")
    if not math.isfinite(square * (max(cols, rows) - 1)):
        raise InvalidInputError(f"square {square:g}: a {cols}x{rows} board of it reaches infinity; give the "
                                "square in a unit the board fits")
    j, i = np.mgrid[0:rows, 0:cols]
    return np.column_stack([i.ravel() * square, j.ravel() * square, np.zeros(cols * rows)]).astype(np.float64)


def _whole(v) -> int:
    """An integer or an integral float as int; anything else is a TypeError."""
    if isinstance(v, numbers.Integral) and not isinstance(v, bool):
        return int(v)
    if isinstance(v, numbers.Real) and not isinstance(v, bool) and float(v).is_integer():
        return int(v)
    raise TypeError(v)


def _pattern(pattern):
    try:
        cols, rows = (_whole(v) for v in pattern)
    except (TypeError, ValueError):
        raise InvalidInputError(f"pattern must be (cols, rows), two whole numbers of inner corners, "
                                f"got {pattern!r}") from None
    if cols < 2 or rows < 2:
        raise InvalidInputError(f"pattern must have at least 2 x 2 inner corners, got {cols} x {rows}")
    if (why := pattern_too_large(cols, rows)) is not None:
        raise InvalidInputError(why)
    return cols, rows


def _views(points, width, name):
    if isinstance(points, np.ndarray) and (points.ndim == 3 or (points.ndim == 4 and points.shape[2] == 1)):
        points = list(points)  # (V, N, k), or OpenCV's (V, N, 1, k): one view a row
    if isinstance(points, np.ndarray) or not hasattr(points, "__len__"):
        raise InvalidInputError(f"{name} must be a list with one (N_i, {width}) array per view")
    found = next((i for i, p in enumerate(points) if hasattr(p, "corners") and hasattr(p, "object_points")), None)
    if found is not None:  # detections passed whole
        raise InvalidInputError(f"{name}[{found}] is a Detection: pass [d.corners for d in found] as image_points "
                                "and [d.object_points(square) for d in found] as object_points")
    if width == 3:
        points = [_planar(p) for p in points]
    return [as_points(p, width, f"{name}[{i}]") for i, p in enumerate(points)]


def _planar(p):
    """A board's ``(n, 2)`` points ``(X, Y)`` as ``(X, Y, 0)``; anything
    else as given (:func:`as_points` says what is wrong with it)."""
    try:
        q = np.asarray(p)
    except (TypeError, ValueError):
        return p
    if q.dtype.kind in "biuf" and q.ndim == 2 and q.shape[1] == 2:
        return np.c_[q, np.zeros(len(q))]
    return p


#: The length units a calibration can carry (``unit=``; the CLI's ``--square``).
UNITS = ("mm", "cm", "m", "in")


def calibrate(
    object_points,
    image_points,
    image_size,
    *,
    model="brown5",
    fix=None,
    estimate_skew=False,
    fix_aspect_ratio=False,
    intrinsics_guess=None,
    dist_guess=None,
    max_iterations=500,
    unit=None,
):
    r"""Calibrates a camera from point correspondences (Zhang's method).

    A homography per view, the closed-form intrinsics (:math:`V b = 0`) and
    poses (:mod:`camcal.planar`), then the maximum-likelihood estimate
    under Gaussian corner noise, by Levenberg-Marquardt over the camera's
    free parameters :math:`\theta` (``m`` of them) and every pose:

    .. math::

        \min_{\theta, r_i, t_i} \sum_{i=1}^{V} \sum_j
            |u_{ij} - \pi(\theta;\ R(r_i) X_{ij} + t_i)|^2,\qquad
        \sigma^2 = \frac{\sum r^2}{2N - m - 6V},\qquad
        \mathrm{Cov}(\theta) = \sigma^2 \big[(J^T J)^{-1}\big]_{\theta\theta}

    (:math:`N` points; the covariance is the camera block of the inverse,
    marginalised over the poses by the Schur complement; ``docs/math.md``
    §8).

    Parameters
    ----------
    object_points : list of (N_i, 3) arrays
        Target points of each view, in the target's unit; ``Z = 0`` for a
        planar board (required unless ``intrinsics_guess`` is given); an
        ``(N_i, 2)`` array is a board's ``(X, Y)``, with ``Z = 0``.
    image_points : list of (N_i, 2) arrays
        Their pixels (``(0, 0)`` = centre of the top-left pixel).
    image_size : (width, height)
        Refused when the corners lie far outside it, or outside it but
        inside ``(height, width)`` (a size given as ``gray.shape``).
    model : str
        Pinhole with distortion: ``none``, ``radial3``, ``brown5``,
        ``rational8``, ``thin_prism12``; fisheye: ``fisheye4``
        (Kannala-Brandt, as cv::fisheye), ``double_sphere`` (beyond 180
        degrees). The fisheye models start from a lens-aware search instead
        of Zhang's closed form (``docs/math.md``, section 8.3).
    fix : mapping, optional
        Parameter name -> value it is held at; names are ``fx, fy, cx, cy,
        skew, k1..k6, p1, p2, s1..s4`` (pinhole models), ``k1..k4``
        (fisheye4), ``xi, alpha`` (double_sphere): the model's own
        (:data:`camcal.MODEL_PARAMETERS`), else an InvalidInputError.
    estimate_skew : bool
        Estimate the skew ``gamma`` (otherwise held at 0 or its ``fix`` value).
    fix_aspect_ratio : bool or float
        Hold ``fx / fy``: at the given value, or (``True``) at that of
        ``intrinsics_guess``, else 1.
    intrinsics_guess, dist_guess : arrays, optional
        A starting camera; replaces the closed form (needed for non-planar
        targets).
    max_iterations : int
        Levenberg-Marquardt iteration limit.
    unit : str, optional
        The length unit of ``object_points`` (:data:`UNITS`: ``"mm"``,
        ``"cm"``, ``"m"``, ``"in"``), which the translations share. Kept in
        ``meta["unit"]`` and written to camcal JSON and OpenCV YAML
        (``square_size_unit``), as ``camcal calibrate`` does with its
        ``--square``; ROS camera_info has no field for it.

    Returns
    -------
    Calibration
        Its standard deviations hold when the model fits the lens: they
        cover the noise, not the bias of a model that is too simple, which
        looks as sure of itself. ``calibrate`` does not judge the model;
        :func:`camcal.crossval.residual_structure` and
        :func:`camcal.cross_validate` do (``camcal calibrate`` runs the
        first, and with ``--cross-validate`` the second).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[800.0, 0, 320], [0, 790, 240], [0, 0, 1]])
    >>> board = camcal.board_points((9, 6), 0.03)
    >>> poses = [([0.3, 0.1, 0.0], [-0.12, -0.08, 0.5]), ([-0.2, 0.3, 0.1], [-0.1, -0.1, 0.55]),
    ...          ([0.1, -0.3, -0.2], [-0.12, -0.06, 0.6])]
    >>> pixels = [camcal.project_points(board, r, t, K) for r, t in poses]
    >>> cal = camcal.calibrate([board] * 3, pixels, (640, 480), model="none")
    >>> np.allclose(cal.K, K)
    True
    """
    if unit is not None and unit not in UNITS:
        raise InvalidInputError(f"unit {unit!r} is not one of {', '.join(UNITS)} (the unit of object_points)")
    obj = _views(object_points, 3, "object_points")
    img = _views(image_points, 2, "image_points")
    try:
        w, h = (float(v) for v in image_size)
    except (TypeError, ValueError):
        raise InvalidInputError(f"image_size must be (width, height), got {image_size!r}") from None
    if not (1 <= w < 2**31 and 1 <= h < 2**31 and w == int(w) and h == int(h)):
        raise InvalidInputError(f"image_size must be (width, height) in whole pixels, got {image_size!r}")
    _check_views(img, w, h)
    _check_scale(obj)
    if not isinstance(model, str) or model not in DIST_LENGTH:
        raise InvalidInputError(f"unknown model {model!r}; use one of {', '.join(DIST_LENGTH)}")
    fixed = []
    if fix is not None:
        if not isinstance(fix, Mapping):
            raise InvalidInputError("fix must be a mapping from parameter name to value, e.g. {'k3': 0.0}")
        own = ("fx", "fy", "cx", "cy", "skew") + tuple(MODEL_PARAMETERS[model])
        for name, value in fix.items():
            if name not in PARAMETER_NAMES:
                raise InvalidInputError(f"fix: unknown parameter {name!r}; parameters are {', '.join(PARAMETER_NAMES)}")
            if name not in own:  # (as the CLI's --fix: a hold that does nothing is a mistake about the model)
                raise InvalidInputError(f"fix: {name} is not a parameter of model {model} (its parameters: "
                                        f"{', '.join(own)})")
            try:
                if isinstance(value, (bool, np.bool_, str, bytes)):  # True would hold it at 1, "0.1" is a typo
                    raise TypeError(value)
                fixed.append((name, float(value)))
            except (TypeError, ValueError, OverflowError):
                raise InvalidInputError(f"fix: {name} = {value!r} is not a number") from None
            if name == "alpha" and not 0.0 <= fixed[-1][1] <= 1.0:
                raise InvalidInputError(f"fix: alpha = {value!r}; the double sphere's alpha lies in [0, 1]")
    guess_k = None if intrinsics_guess is None else as_matrix3(intrinsics_guess, "intrinsics_guess")
    guess_d = None
    if guess_k is not None:
        guess_d, _ = resolve(dist_guess, model, "dist_guess")
    elif dist_guess is not None:
        raise InvalidInputError("dist_guess needs intrinsics_guess too (a starting camera is both)")
    ratio = None
    if np.ndim(fix_aspect_ratio) == 0 and isinstance(fix_aspect_ratio, np.ndarray):
        fix_aspect_ratio = fix_aspect_ratio.item()  # a 0-d array, as as_flag takes one
    if is_bool(fix_aspect_ratio):  # Python's or numpy's
        if fix_aspect_ratio:
            ratio = 1.0 if guess_k is None else guess_k[0, 0] / guess_k[1, 1]
    elif fix_aspect_ratio is not None:
        ratio = as_number(fix_aspect_ratio, "fix_aspect_ratio", "True, False or a ratio fx/fy")
    skew = as_flag(estimate_skew, "estimate_skew")
    iterations = as_count(max_iterations, "max_iterations", minimum=1, maximum=1_000_000)
    _check_points_once(obj)  # after the options: a data problem, once the call is well-formed
    try:
        r = _camcal.calibrate(obj, img, (w, h), model, fixed, skew, ratio, guess_k, guess_d,
                              iterations)
    except (DegenerateError, NotConvergedError) as exc:
        odd = unfit_views(obj, img)
        # A lens term held far from the lens drags the fit anywhere: said
        # where the fit itself failed (not converged, or residuals far above
        # a detector's noise), not where the views are too few or parallel.
        # (the phrase of camcal_calib's require_determined; a test fails if it changes)
        misfit = isinstance(exc, NotConvergedError) or "far above a detector's noise" in str(exc)
        held = [f"{k} = {v:g}" for k, v in fixed if v != 0 and k not in ("fx", "fy", "cx", "cy") and misfit]
        if not odd and not held:
            raise
        also = f"; {_say_unfit(odd)}" if odd else ""
        if held:
            also += f"; or the values held ({', '.join(held)}) do not fit this lens: try without them"
        raise type(exc)(f"{exc}{also}") from None
    cal = _to_calibration(r, model, (int(round(w)), int(round(h))), obj, img, dict(fixed), estimate_skew, ratio)
    if unit is not None:
        cal.meta["unit"] = unit
    return cal


def check_calibrate_kwargs(kwargs, who: str) -> None:
    """Refuse, before any work, keywords that :func:`calibrate` does not
    take (a misspelt option would otherwise fail after minutes, or, in
    ``select_model``, be dropped)."""
    import difflib
    import inspect

    options = [p.name for p in inspect.signature(calibrate).parameters.values() if p.kind is p.KEYWORD_ONLY]
    unknown = [k for k in kwargs if k not in options]
    if unknown:
        near = difflib.get_close_matches(unknown[0], options, n=1)
        raise InvalidInputError(f"{who}: {', '.join(map(repr, unknown))} is not an option of camcal.calibrate"
                                + (f" (did you mean {near[0]!r}?)" if near else "")
                                + f"; its options: {', '.join(options)}")


#: A view whose corners leave this many times the median view's RMS about
#: their homography, and at least this many pixels, fits no board pose.
UNFIT_RATIO, UNFIT_MIN_PX = 10.0, 3.0


def unfit_views(obj, img) -> list[tuple[int, float, float]]:
    """``(view, rms, median)`` of the views whose corners fit no plane seen
    by a pinhole: RMS about their homography (:func:`camcal.planar.homography_rms`)
    beyond :data:`UNFIT_RATIO` times the median view's and :data:`UNFIT_MIN_PX`
    (corners out of order, another board's object points). Empty for fewer
    than 3 views or boards not on Z = 0."""
    import numpy as np

    from ._arrays import median
    from .errors import CamcalError
    from .planar import homography_rms

    if len(obj) < 3:
        return []
    try:
        rms = np.array([homography_rms(o, p) for o, p in zip(obj, img)])
    except CamcalError:  # not a board on Z = 0 (or points no homography takes): nothing to judge by
        return []
    fits = np.isfinite(rms)  # (a view with no homography, collinear points, has its own error)
    if not fits.any():
        return []
    mid = float(median(rms[fits]))
    return [(i, float(v), mid) for i, v in enumerate(rms) if fits[i] and v > UNFIT_RATIO * mid and v > UNFIT_MIN_PX]


def _say_unfit(odd) -> str:
    """The message part naming :func:`unfit_views`."""
    views = ", ".join(f"view {i} ({v:.3g} px)" for i, v, _ in odd[:4]) + (" ..." if len(odd) > 4 else "")
    one = len(odd) == 1
    return (f"{views} {'fits' if one else 'fit'} no board pose: {'its' if one else 'their'} corners leave that "
            f"RMS about {'its' if one else 'their'} homography, the median view {odd[0][2]:.2g} px; check that "
            f"{'its' if one else 'their'} image points are in the order of {'its' if one else 'their'} object "
            "points (a wrong detection, or another board's points), or leave "
            f"{'it' if one else 'them'} out (camcal.reject_outliers does)")


#: Corners spanning less than this share of the image's width and of its
#: height are refused: an image size of another image or unit, not a view
#: (a board that small in a photo could not calibrate it).
COVER_MIN_SHARE = 1e-3


def _check_views(img, w: float, h: float) -> None:
    """Refuse corners far outside ``image_size`` (a size given as (height,
    width), e.g. ``gray.shape``), corners in a speck of it
    (:data:`COVER_MIN_SHARE`) and views given twice (a repeated view adds
    no information but makes the uncertainties look smaller)."""
    import numpy as np

    pts = np.concatenate(img) if img else np.zeros((0, 2))  # (one pass over all the views' points)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts):
        (u0, v0), (u1, v1) = pts.min(axis=0), pts.max(axis=0)
        if u0 < -0.25 * w or v0 < -0.25 * h or u1 > 1.25 * w or v1 > 1.25 * h:  # (synthetic sets may overhang)
            raise InvalidInputError(
                f"image_points reach u = {u0:.6g}..{u1:.6g}, v = {v0:.6g}..{v1:.6g}, far outside image_size "
                f"{w:g} x {h:g}: pass (width, height), e.g. gray.shape[::-1] for a numpy image")

        def inside(width, height, slack):
            return u0 >= -slack * width - 1 and v0 >= -slack * height - 1 and u1 <= (1 + slack) * width and \
                v1 <= (1 + slack) * height

        # (points all in one place are a degenerate view, said once the call is well-formed)
        if 0 < max(u1 - u0, v1 - v0) and u1 - u0 < COVER_MIN_SHARE * w and v1 - v0 < COVER_MIN_SHARE * h:
            raise InvalidInputError(
                f"image_points span only u = {u0:.6g}..{u1:.6g}, v = {v0:.6g}..{v1:.6g}, less than "
                f"{COVER_MIN_SHARE:.1%} of image_size {w:.0f} x {h:.0f} each way: is image_size the image's size "
                "in pixels (width, height)?")
        if w != h and not inside(w, h, 0.02) and inside(h, w, 0.0):  # a size given as (height, width)
            raise InvalidInputError(
                f"image_points reach u = {u0:.6g}..{u1:.6g}, v = {v0:.6g}..{v1:.6g}: outside image_size {w:g} x "
                f"{h:g}, inside {h:g} x {w:g}; pass (width, height), e.g. gray.shape[::-1] for a numpy image")
    seen = {}
    for i, p in enumerate(img):
        if len(p) == 0:
            raise InvalidInputError(f"image_points view {i} has no points: give each view its corners, or leave "
                                    "out a view where the board was not found")
        j = seen.setdefault(np.ascontiguousarray(p).tobytes(), i)
        if j != i:
            raise DegenerateError(f"image_points views {j} and {i} are the same corners: each view must show the "
                                  "board in another pose (drop the repeat)")


#: The extent of a board (largest |coordinate| of object_points) that the
#: solver's double precision handles: a 1 µm board in metres to a 1000 km
#: one in µm. Beyond it the fit loses digits silently.
BOARD_EXTENT = (1e-9, 1e12)


def _check_scale(obj) -> None:
    """Refuse object points whose size no unit gives (the fit would lose
    precision without saying so)."""
    pts = np.concatenate(obj) if obj else np.zeros((0, 3))
    pts = pts[np.isfinite(pts).all(axis=1)]
    extent = float(np.abs(pts).max()) if len(pts) else 0.0
    lo, hi = BOARD_EXTENT
    if extent and not lo <= extent <= hi:
        raise InvalidInputError(f"object_points reach {extent:.3g}: give them in a unit (mm, m, ...) in which the "
                                f"board's coordinates lie between {lo:g} and {hi:g}")


def _check_points_once(obj) -> None:
    """Refuse a view listing a board point twice (it would count as two
    measurements, and the standard deviations would come out too small).
    One sort of all the views' points, keyed by view."""
    import numpy as np

    if not obj:
        return
    keys = np.column_stack([np.repeat(np.arange(len(obj)), [len(o) for o in obj]), np.concatenate(obj)])
    rows = keys[np.lexsort(keys.T[::-1])]
    same = np.flatnonzero(np.all(rows[1:] == rows[:-1], axis=1))
    if same.size:
        i, x, y, z = rows[same[0]]
        raise InvalidInputError(f"object_points view {int(i)} lists the point ({x:g}, {y:g}, {z:g}) more than "
                                "once: give each board point once, with its corner")


def _to_calibration(r, model, image_size, obj, img, fixed, estimate_skew, ratio):
    p = r["params"]
    K = np.array([[p[0], p[4], p[2]], [0.0, p[1], p[3]], [0.0, 0.0, 1.0]])
    free = [PARAMETER_NAMES[i] for i in r["free"]]
    std = {PARAMETER_NAMES[i]: float(r["std"][i]) for i in r["free"]}
    if r["aspect_ratio"] is not None and "fy" in std:
        std["fx"] = float(r["std"][0])
    pose_std = r["pose_std"]
    meta = {
        "options": {
            "model": model,
            "estimate_skew": bool(estimate_skew),
            "fix_aspect_ratio": ratio,
        },
        "initial": {name: float(v) for name, v in zip(PARAMETER_NAMES, r["initial_params"])},
        "dof": int(r["dof"]),
        "converged": bool(r["converged"]),
        "joint": {
            "schur_inverse": np.asarray(r["schur_inverse"])[0],
            "pose_inverse": np.asarray(r["pose_inverse"]),
            "coupling": np.asarray(r["coupling"]),
        },
    }
    return Calibration(
        model=model,
        image_size=image_size,
        K=K,
        dist=np.asarray(r["dist"]),
        rvecs=np.asarray(r["rvecs"]).reshape(-1, 3),
        tvecs=np.asarray(r["tvecs"]).reshape(-1, 3),
        rms=float(r["rms"]),
        per_view_rms=np.asarray(r["per_view_rms"]),
        residuals=list(r["residuals"]),
        std=std,
        std_rvecs=np.asarray(pose_std)[:, :3].reshape(-1, 3),
        std_tvecs=np.asarray(pose_std)[:, 3:].reshape(-1, 3),
        covariance=np.asarray(r["covariance"])[0],
        free_parameters=free,
        sigma=float(r["sigma"]),
        iterations=int(r["iterations"]),
        stop_reason=str(r["stop_reason"]),
        object_points=obj,
        image_points=img,
        fixed=fixed,
        meta=meta,
        pose_covariance=np.asarray(r["pose_covariance"]),
        cross_covariance=np.asarray(r["cross_covariance"]),
    )
