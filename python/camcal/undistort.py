r"""Undistortion of images and the choice of the ideal camera.

For every pixel :math:`(u', v')` of the ideal (distortion-free) camera
:math:`K'`, the source pixel is :math:`K\,\mathrm{distort}(K'^{-1}(u', v'))`
(OpenCV's ``initUndistortRectifyMap`` with ``R = I``); the image is
resampled bilinearly (``remap``), in Rust.
"""

from __future__ import annotations

import numpy as np

from . import _camcal
from ._arrays import as_matrix3
from .errors import InvalidInputError
from .models import resolve


def _size(image_size):
    try:
        w, h = (int(v) for v in image_size)
    except (TypeError, ValueError):
        raise InvalidInputError(f"image_size must be (width, height), got {image_size!r}") from None
    return w, h


def new_camera_matrix(K, dist, image_size, alpha=0.0, *, model=None):
    r"""The ideal camera for undistorted images (``getOptimalNewCameraMatrix``).

    ``alpha = 0``: the largest view in which every pixel comes from the
    source (no black borders); ``alpha = 1``: the view that keeps every
    source pixel; in between, linear interpolation of :math:`f'_x, f'_y,
    c'_x, c'_y`. The rectangles come from undistorting the image border
    densely (65 points a side).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[500.0, 0, 319.5], [0, 500, 239.5], [0, 0, 1]])
    >>> P = camcal.new_camera_matrix(K, [-0.3, 0.1, 0, 0, 0], (640, 480), alpha=0.0)
    >>> bool(P[0, 0] > K[0, 0])   # barrel: zoom in to hide the black corners
    True
    """
    d, model = resolve(dist, model)
    if not (0.0 <= float(alpha) <= 1.0):
        raise InvalidInputError(f"alpha must be between 0 and 1, got {alpha}")
    return _camcal.new_camera_matrix(as_matrix3(K, "K"), d, model, _size(image_size), float(alpha))


def undistort_map(K, dist, image_size, *, model=None, new_K=None):
    """Source pixel of every output pixel: ``(map_u, map_v)``, each
    ``(H, W)`` float32 (NaN where there is no source); usable with
    ``cv2.remap``."""
    d, model = resolve(dist, model)
    P = as_matrix3(K if new_K is None else new_K, "new_K")
    return _camcal.undistort_map(as_matrix3(K, "K"), d, model, _size(image_size), P)


def undistort_image(image, K, dist, *, model=None, new_K=None):
    """The image as the ideal camera ``new_K`` (default ``K``) would see it.

    Parameters
    ----------
    image : (H, W) or (H, W, C) uint8 array
    K, dist, model : the calibrated camera.
    new_K : (3, 3) array, optional
        From :func:`new_camera_matrix`.

    Returns
    -------
    ndarray of the shape of ``image``; pixels without source are 0.
    """
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise InvalidInputError(f"image has dtype {a.dtype}; pass a uint8 image")
    d, model = resolve(dist, model)
    P = as_matrix3(K if new_K is None else new_K, "new_K")
    return _camcal.undistort_image(a, as_matrix3(K, "K"), d, model, P)
