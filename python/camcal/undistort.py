r"""Undistortion of images and the choice of the ideal camera.

For every pixel :math:`(u', v')` of the ideal (distortion-free) camera
:math:`K'`, the source pixel is :math:`K\,\mathrm{distort}(K'^{-1}(u', v'))`
(OpenCV's ``initUndistortRectifyMap`` with ``R = I``); the image is
resampled bilinearly (``remap``), in Rust. ``distort`` is any camcal model,
the fisheye ones included (``model="fisheye4"`` maps like OpenCV's
``cv2.fisheye.initUndistortRectifyMap``): the ray of the ideal pixel is
projected through the lens model.

The ideal camera: :func:`new_camera_matrix` (OpenCV's alpha, for lenses whose
undistorted border is finite) or :func:`rectify_camera_matrix` (a centred
pinhole of a chosen field of view: the way to view a fisheye lens, whose
border may reach or pass 180 degrees).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import _camcal
from ._arrays import as_camera_matrix, as_matrix3, as_number, as_size
from .calibration import FISHEYE_MODELS
from .detect import path_text
from .errors import DegenerateError, InvalidInputError
from .models import MAX_FOCAL_PX, resolve


def _size(image_size):
    return as_size(image_size)


def _camera_and_size(K, dist, model, image_size):
    """``(K, dist, model, image_size)`` from a Calibration passed as ``K``
    (its camera and image size unless ``image_size`` is given) or as given."""
    from .calibration import Calibration
    from .geometry import _camera

    size = K.image_size if isinstance(K, Calibration) and image_size is None else image_size
    if isinstance(K, Calibration) and image_size is not None:
        own = tuple(int(v) for v in K.image_size)
        try:
            given = tuple(as_size(image_size))
        except InvalidInputError:
            given = None  # (said below, by the size's own check)
        if given is not None and given != own and given == own[::-1]:
            raise InvalidInputError(f"image_size {given} is the calibration's image size {own} turned: pass "
                                    "(width, height), e.g. gray.shape[::-1] for a numpy image, or leave it out")
    K, dist, model = _camera(K, dist, model)
    if size is None:
        raise InvalidInputError("image_size is needed (width, height) when K is a matrix")
    return K, dist, model, size


def new_camera_matrix(K, dist=None, image_size=None, alpha=0.0, *, model=None):
    r"""The ideal camera for undistorted images (``getOptimalNewCameraMatrix``).

    ``alpha = 0``: the largest view in which every pixel comes from the
    source (no black borders); ``alpha = 1``: the view that keeps every
    source pixel; in between, linear interpolation of :math:`f'_x, f'_y,
    c'_x, c'_y`. The rectangles come from undistorting the image border
    densely (65 points a side). Source pixels are those the lens model
    describes: where its valid region ends inside the image (a polynomial
    that folds back before the corners, a fisheye whose
    :math:`\theta_d` turns), the edge of that region replaces the image
    border, so ``alpha = 0`` still has no black borders. For the fisheye
    models :math:`f'_y / f'_x` stays the camera's (squares stay square).

    ``K`` may be a :class:`~camcal.Calibration`: its K, dist, model and
    image size (``camcal.new_camera_matrix(cal, alpha=0.5)``).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[500.0, 0, 319.5], [0, 500, 239.5], [0, 0, 1]])
    >>> P = camcal.new_camera_matrix(K, [-0.3, 0.1, 0, 0, 0], (640, 480), alpha=0.0)
    >>> bool(P[0, 0] < K[0, 0])   # barrel: the valid undistorted view is wider than K's (as OpenCV's)
    True
    """
    K, dist, model, image_size = _camera_and_size(K, dist, model, image_size)
    d, model = resolve(dist, model)
    alpha = as_number(alpha, "alpha", "a number between 0 and 1")
    if not (0.0 <= alpha <= 1.0):
        raise InvalidInputError(f"alpha must be between 0 and 1, got {alpha}")
    try:
        return _camcal.new_camera_matrix(as_matrix3(K, "K"), d, model, _size(image_size), alpha)
    except DegenerateError as exc:
        if model not in FISHEYE_MODELS:
            raise
        inner = False  # the view without black borders stays inside the border: it may still exist
        if alpha > 0:
            try:
                _camcal.new_camera_matrix(as_matrix3(K, "K"), d, model, _size(image_size), 0.0)
                inner = True
            except DegenerateError:
                pass
        which = (f"only alpha = 0 (the largest view without black borders) is defined for it, not alpha = "
                 f"{alpha:g}, which keeps that border" if inner else "alpha is not defined for it")
        raise DegenerateError(
            f"{exc}. A {model} lens whose border reaches 90 degrees from the axis (a field of view of 180) has no "
            f"finite undistorted border, so {which}: for more of the view, choose a pinhole view of a given field "
            "of view with rectify_camera_matrix(K, dist, image_size, fov_deg, model=...) "
            "(command line: camcal undistort --fov DEG, e.g. --fov 120)"
        ) from None


def rectify_camera_matrix(K, dist=None, image_size=None, fov_deg=None, *, model=None):
    r"""A centred pinhole camera of horizontal field of view ``fov_deg``.

    :math:`f' = (w/2) / \tan(\mathrm{fov}/2)` for both axes (square
    pixels), principal point at the image centre :math:`((w-1)/2, (h-1)/2)`
    (pixel (0, 0) is the centre of the top-left pixel), no skew. Use it as
    ``new_K`` of :func:`undistort_image` / :func:`undistort_map` to view a
    fisheye (or any) lens as a pinhole camera of the same image size; output
    pixels whose ray the lens does not see are 0 (-1 in the map, or NaN).

    Parameters
    ----------
    K, dist, model : the calibrated camera (checked, and kept for symmetry
        with :func:`new_camera_matrix`; the result depends only on the size
        and field of view); ``K`` may be a :class:`~camcal.Calibration`
        (``camcal.rectify_camera_matrix(cal, fov_deg=120)``).
    image_size : (width, height) of the output (and source) image.
    fov_deg : float
        Horizontal field of view in degrees, ``0 < fov_deg < 180``; the
        vertical one follows from the aspect ratio.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[320.0, 0, 639.5], [0, 320, 479.5], [0, 0, 1]])
    >>> P = camcal.rectify_camera_matrix(K, [0.01, 0.0, 0.0, 0.0], (1280, 960), 90.0, model="fisheye4")
    >>> round(float(P[0, 0]), 9), float(P[0, 2])
    (640.0, 639.5)
    """
    K, dist, model, image_size = _camera_and_size(K, dist, model, image_size)
    as_camera_matrix(K, "K")
    resolve(dist, model)
    if fov_deg is None:
        raise InvalidInputError("fov_deg is needed: the horizontal field of view in degrees, 0 < fov_deg < 180")
    w, h = _size(image_size)
    if w <= 0 or h <= 0:
        raise InvalidInputError(f"image_size must be positive, got {image_size!r}")
    try:
        fov = float(fov_deg)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"fov_deg must be a number of degrees, got {fov_deg!r}") from None
    if not 0.0 < fov < 180.0:
        raise InvalidInputError(f"fov_deg must be between 0 and 180 degrees (exclusive) for a pinhole view, got {fov_deg}")
    f = (w / 2.0) / np.tan(np.radians(fov) / 2.0)
    if not 1.0 <= f <= MAX_FOCAL_PX:  # a pinhole of under a pixel, or one no file holds
        lo, hi = (np.degrees(2.0 * np.arctan(w / 2.0 / g)) for g in (MAX_FOCAL_PX, 1.0))
        raise InvalidInputError(f"fov_deg {fov_deg} gives a focal length of {f:.3g} px; a pinhole view of an image "
                                f"{w} px wide needs 1 to {MAX_FOCAL_PX:.0e} px: fov_deg from {lo:.2g} to {hi:.5g}")
    return np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])


def undistort_map(K, dist=None, image_size=None, *, model=None, new_K=None, invalid=-1.0):
    r"""Source pixel of every output pixel: ``(map_u, map_v)``, each
    ``(H, W)`` float32, for ``cv2.remap`` (the maps of
    ``cv2.initUndistortRectifyMap``). ``K`` may be a
    :class:`~camcal.Calibration` (its camera and image size).

    .. math:: (u, v) = \pi\big(K, d;\ K'^{-1} (u', v', 1)^T\big)

    with :math:`K'` = ``new_K`` (default ``K``) and :math:`\pi` the
    projection of :func:`camcal.project_camera_points`. An output pixel
    with no source (its ray beyond the fold of a pinhole model, or outside
    a fisheye's field) gets ``invalid`` in both maps: by default -1, outside
    the image, so that ``cv2.remap`` gives it the border value (0 with
    ``cv2.BORDER_CONSTANT``, as :func:`undistort_image` does); pass
    ``invalid=np.nan`` to mark those pixels (``cv2.remap`` reads NaN as an
    arbitrary pixel, not as the border).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[500.0, 0, 319.5], [0, 500, 239.5], [0, 0, 1]])
    >>> map_u, map_v = camcal.undistort_map(K, [-0.3, 0.1, 0, 0, 0], (640, 480))
    >>> map_u.shape, map_u.dtype, round(float(map_u[0, 0]), 3), round(float(map_v[0, 0]), 3)
    ((480, 640), dtype('float32'), 48.134, 36.082)
    >>> d = [-0.4, 0.05, 0, 0, 0]                      # folds back inside the image
    >>> wide = camcal.new_camera_matrix(K, d, (640, 480), alpha=1)
    >>> u, v = camcal.undistort_map(K, d, (640, 480), new_K=wide, invalid=np.nan)
    >>> round(float(np.isnan(u).mean()), 3), bool((np.isnan(u) == np.isnan(v)).all())
    (0.081, True)
    >>> u, v = camcal.undistort_map(K, d, (640, 480), new_K=wide)        # for cv2.remap
    >>> int((u == -1).sum()) == int((v == -1).sum()) == 24924
    True
    """
    K, dist, model, image_size = _camera_and_size(K, dist, model, image_size)
    d, model = resolve(dist, model)
    P = as_matrix3(K if new_K is None else new_K, "new_K")
    try:
        fill = float(invalid)
    except (TypeError, ValueError):
        raise InvalidInputError(f"invalid must be a number (the map value of pixels without a source), got "
                                f"{invalid!r}") from None
    map_u, map_v = _camcal.undistort_map(as_matrix3(K, "K"), d, model, _size(image_size), P)
    if not math.isnan(fill):
        none = ~(np.isfinite(map_u) & np.isfinite(map_v))
        map_u[none] = fill
        map_v[none] = fill
    return map_u, map_v


def valid_roi(K, dist=None, image_size=None, *, model=None, new_K=None):
    r"""The pixels of the undistorted image that all have a source pixel:
    ``(x, y, width, height)``, for ``out[y:y + height, x:x + width]``
    (``getOptimalNewCameraMatrix``'s ``validPixROI``). ``K`` may be a
    :class:`~camcal.Calibration` (its camera and image size), as in
    :func:`undistort_map`.

    With :math:`[x_0, x_1] \times [y_0, y_1]` the largest axis-aligned box
    in normalised coordinates inside the undistorted border (that of
    :func:`new_camera_matrix`), seen through :math:`K'` = ``new_K``
    (default ``K``), the rectangle holds the pixels whose centres lie in

    .. math:: f'_x x_0 + c'_x \le u' \le f'_x x_1 + c'_x, \qquad f'_y y_0 + c'_y \le v' \le f'_y y_1 + c'_y

    (with a skew, the part every row holds), within the image. OpenCV
    rounds the box to the nearest pixel, which can take a pixel beyond it;
    these are inside it, so that the crop has no black border. ``alpha =
    0`` keeps the whole image; ``(0, 0, 0, 0)`` where no pixel is valid.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[500.0, 0, 319.5], [0, 500, 239.5], [0, 0, 1]])
    >>> d = [-0.3, 0.1, 0, 0, 0]
    >>> camcal.valid_roi(K, d, (640, 480), new_K=camcal.new_camera_matrix(K, d, (640, 480), alpha=0))
    (0, 0, 640, 480)
    >>> camcal.valid_roi(K, d, (640, 480), new_K=camcal.new_camera_matrix(K, d, (640, 480), alpha=1))
    (25, 33, 590, 414)
    """
    K, dist, model, image_size = _camera_and_size(K, dist, model, image_size)
    d, model = resolve(dist, model)
    P = as_matrix3(K if new_K is None else new_K, "new_K")
    return _camcal.valid_roi(as_matrix3(K, "K"), d, model, _size(image_size), P)


def undistort_image(image, K, dist=None, *, model=None, new_K=None):
    """The image as the ideal camera ``new_K`` (default ``K``) would see it.

    Parameters
    ----------
    image : (H, W) or (H, W, C) uint8 or uint16 array, C <= 4
        Gray, gray + alpha, RGB (or BGR) or RGBA; every channel (alpha too)
        is resampled alike, bilinearly on a 1/32-pixel grid, at the image's
        own depth: the pixels of ``cv2.undistort`` (8-bit: equal; 16-bit:
        within 1 level) wherever the lens model is valid.
    K, dist, model : the calibrated camera (``K`` may be a
        :class:`~camcal.Calibration`, which holds all three; the image must
        then have its ``image_size``).
    new_K : (3, 3) array, optional
        From :func:`new_camera_matrix`.

    Returns
    -------
    ndarray of the shape and dtype of ``image``; pixels without source are 0.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[500.0, 0, 319.5], [0, 500, 239.5], [0, 0, 1]])
    >>> img = np.full((480, 640, 3), 4000, np.uint16)
    >>> out = camcal.undistort_image(img, K, [-0.3, 0.1, 0, 0, 0])
    >>> out.shape, out.dtype, int(out[240, 320, 0])
    ((480, 640, 3), dtype('uint16'), 4000)
    """
    a = np.asarray(image)
    if a.dtype not in (np.uint8, np.uint16):
        raise InvalidInputError(f"image has dtype {a.dtype}; pass a uint8 or uint16 image")
    from .calibration import Calibration
    from .geometry import _camera

    image_like = a.ndim == 2 or (a.ndim == 3 and 1 <= a.shape[2] <= 4)  # else the compiled check names the shape
    if isinstance(K, Calibration) and image_like and (a.shape[1], a.shape[0]) != tuple(K.image_size):
        raise InvalidInputError(f"image is {a.shape[1]}x{a.shape[0]} pixels, the calibration is for "
                                f"{K.image_size[0]}x{K.image_size[1]}: undistort images of the calibrated camera "
                                "at its resolution")
    K, dist, model = _camera(K, dist, model)
    d, model = resolve(dist, model)
    P = as_matrix3(K if new_K is None else new_K, "new_K")
    return _camcal.undistort_image(a, as_matrix3(K, "K"), d, model, P)


def read_image_native(path):
    """Reads an image file at its own channels and bit depth, for
    :func:`undistort_image` and :func:`camcal.io.write_png`.

    Returns an (H, W) array for gray files, (H, W, C) for gray + alpha
    (C = 2), RGB (3) or RGBA (4); uint8 for 8-bit files (JPEG, BMP, 8-bit
    PNG/TIFF), uint16 for 16-bit PNG/TIFF. A palette BMP or PNG is its
    colours, gray (+ alpha) where every pixel is gray (as OpenCV reads the
    gray BMPs ``cv2.imwrite`` writes). Floating-point RGB TIFFs become
    uint16 (0..1 scaled to the full range); floating-point gray TIFFs are
    not read (the decoder does not support them): convert them to 16 bit
    first. Other values are the file's, not rescaled (:func:`camcal.read_image` is the
    8-bit luma used for detection). JPEGs are decoded by libjpeg-turbo's
    decoder with its defaults, giving the pixels of ``cv2.imread`` with
    ``IMREAD_IGNORE_ORIENTATION`` (RGB where cv2 gives BGR; like detection,
    camcal does not turn a photo by its EXIF orientation). Raises :class:`~camcal.errors.ImageError`
    naming the file if it is missing or corrupt (a truncated JPEG too).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> path = camcal.io.write_png("rgb16.png", np.full((48, 64, 3), 4000, np.uint16))
    >>> img = camcal.read_image_native(path)
    >>> img.shape, img.dtype, int(img.max())
    ((48, 64, 3), dtype('uint16'), 4000)
    """
    return _camcal.read_image_native(path_text(path))


def _read_native_oriented(path):
    """``(read_image_native(path), read_orientation(path))`` from one read
    of the file (``camcal undistort``)."""
    return _camcal.read_image_native(path_text(path), True)


def border_beyond_model(calibration) -> float:
    """The fraction of the image border (every 4 pixels) that the lens
    model does not describe: where its distortion has folded back, no ray
    (:func:`camcal.unproject_points` gives NaN)."""
    from .geometry import unproject_points

    c = calibration
    w, h = c.image_size
    xs, ys = np.arange(0.0, w, 4.0), np.arange(0.0, h, 4.0)
    border = np.concatenate([np.c_[xs, np.zeros_like(xs)], np.c_[xs, np.full_like(xs, h - 1.0)],
                             np.c_[np.zeros_like(ys), ys], np.c_[np.full_like(ys, w - 1.0), ys]])
    rays = unproject_points(border, c.K, c.dist, model=c.model, normalize=True)
    return float(np.mean(~np.isfinite(rays).all(axis=1)))
