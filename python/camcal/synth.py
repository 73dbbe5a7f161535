r"""Rendered chessboards with exact ground truth (``camcal-synth``).

Each pixel's footprint ``[u - 1/2, u + 1/2] x [v - 1/2, v + 1/2]`` is
traced through the camera (the lens distortion inverted exactly) onto the
board plane and the covered area of dark and light squares averaged
(adaptive supersampling); optional Gaussian blur, noise, an illumination
gradient and a textured background follow. The true corner pixels are the
projections of the board's inner corners through the same camera, so they
are exact to the sampling of the area integral.
"""

from __future__ import annotations

import contextlib
import math
import re

import numpy as np

from . import _camcal
from ._arrays import as_count, as_matrix3, as_number, as_positive, as_size, as_vector
from .calib import _pattern, board_points
from .geometry import project_points
from .errors import CamcalError, InvalidInputError
from .models import resolve

__all__ = ["DEMO_CAMERA", "render_chessboard", "random_poses", "correspondences", "render_dataset", "board_points"]

#: The built-in camera of the demo and of the tests: a 1280 x 960 camera
#: with moderate barrel distortion (brown5).
DEMO_CAMERA = {
    "image_size": (1280, 960),
    "K": np.array([[1050.0, 0.0, 643.2], [0.0, 1047.5, 477.9], [0.0, 0.0, 1.0]]),
    "dist": np.array([-0.21, 0.09, 0.0006, -0.0004, -0.02]),
    "model": "brown5",
}

#: The most poses :func:`random_poses` draws in one call.
MAX_POSES = 1_000_000

#: The most image bytes :func:`render_dataset` renders in one call (4 GB).
MAX_DATASET_BYTES = 4_000_000_000


def render_chessboard(
    pattern, square, image_size, K, dist, rvec, tvec, *, model=None, margin=1.0, supersample=4,
    blur=0.0, noise=0.0, gradient=0.0, gradient_angle=0.0, black=20, white=235, background=128, seed=0,
):
    """Renders a chessboard seen by a camera.

    Parameters
    ----------
    pattern : (cols, rows)
        Inner corners; the board has ``(cols + 1) x (rows + 1)`` squares
        (the one at the outer corner ``(-square, -square)`` is dark) and a
        white margin of ``margin`` squares.
    square : float
        Square size (the unit of ``tvec``).
    image_size : (width, height)
    K, dist, model : camera (as :func:`camcal.project_points`)
    rvec, tvec : pose of the board, board to camera.
    blur : float
        Gaussian blur sigma, pixels.
    noise : float
        Gaussian noise sigma, gray levels.
    gradient, gradient_angle : float
        Illumination falloff ``0..1`` and its direction (radians).
    background : int or "texture"
        Gray level off the board, or a cluttered procedural texture.

    Returns
    -------
    image : (H, W) uint8 ndarray
    corners : (cols * rows, 2) ndarray
        Exact pixel of every inner corner, row-major.

    Examples
    --------
    >>> import camcal
    >>> cam = camcal.synth.DEMO_CAMERA
    >>> img, corners = camcal.synth.render_chessboard((9, 6), 0.03, cam["image_size"], cam["K"], cam["dist"],
    ...                                               [0.2, -0.1, 0.0], [-0.12, -0.08, 0.6])
    >>> img.shape, corners.shape
    ((960, 1280), (54, 2))
    """
    cols, rows = _pattern(pattern)
    d, model = resolve(dist, model)
    square = as_positive(square, "square")
    for name, level in (("black", black), ("white", white)):
        as_count(level, name, 0, 255)
    if not isinstance(background, str):
        as_count(background, "background", 0, 255)
    as_count(supersample, "supersample", 1, 32)
    as_count(seed, "seed", 0)
    if isinstance(background, str):
        if background != "texture":
            raise InvalidInputError(f"background must be a gray level or 'texture', got {background!r}")
        level = None
    else:
        level = int(background)
    w, h = as_size(image_size)
    rv, tv = as_vector(rvec, 3, "rvec"), as_vector(tvec, 3, "tvec")
    for name, v in (("rvec", rv), ("tvec", tv)):
        if not np.isfinite(v).all():
            raise InvalidInputError(f"{name} holds NaN or inf: {v}")
    look = {
        "supersample": int(supersample), "blur_sigma": float(blur), "noise_sigma": float(noise),
        "gradient": float(gradient), "gradient_angle": float(gradient_angle), "black": int(black),
        "white": int(white), "background": level, "seed": int(seed),
    }
    with _python_names():
        return _camcal.render_chessboard(
            (cols, rows), float(square), float(margin), (w, h), as_matrix3(K, "K"), d, model,
            rv, tv, _Look(look),
        )


class _Look(dict):
    """Render settings passed to Rust by attribute."""

    def __getattr__(self, name):
        return self[name]


def random_poses(pattern, square, image_size, K, dist, count, *, model=None, max_tilt=50.0,
                 distance=None, margin=10.0, seed=0):
    """Draws ``count`` board poses that keep every inner corner at least
    ``margin`` pixels inside the image: tilt up to ``max_tilt`` degrees about
    a random in-plane axis, any roll, distance in ``distance`` (default:
    from 1.2 to 3 times the distance at which the board fills the image
    width). Returns ``(rvecs, tvecs)``, each ``(count, 3)``."""
    cols, rows = _pattern(pattern)
    d, model = resolve(dist, model)
    Km = as_matrix3(K, "K")
    image_size = as_size(image_size)
    count = as_count(count, "count", 0, MAX_POSES)
    seed = as_count(seed, "seed", 0)
    square = as_positive(square, "square")
    if distance is None:
        fill = Km[0, 0] * (cols + 1) * square / image_size[0]
        distance = (1.2 * fill, 3.0 * fill)
    w, h = image_size
    with _python_names():
        return _camcal.random_poses(
            (cols, rows), float(square), (w, h), Km, d, model, int(count), float(max_tilt),
            (float(distance[0]), float(distance[1])), float(margin), int(seed),
        )


#: The renderer's parameter names (in its messages) and this module's.
_NAMES = {"blur_sigma": "blur", "noise_sigma": "noise", "distance_range": "distance", "max_tilt_deg": "max_tilt",
          "margin_px": "margin"}


@contextlib.contextmanager
def _python_names():
    """Errors of the compiled renderer, with the arguments named as here."""
    try:
        yield
    except CamcalError as exc:
        message = str(exc)
        for rust, python in _NAMES.items():
            message = re.sub(rf"\b{rust}\b", python, message)
        if message == str(exc):
            raise
        raise type(exc)(message) from None


def correspondences(count=12, pattern=(9, 6), square=0.03, *, camera=None, max_tilt=45.0, noise=0.0, seed=0):
    r"""A calibration set without images: the exact corner pixels of
    ``count`` board views at random poses (as :func:`render_dataset`, whose
    arguments these are), plus Gaussian noise of ``noise`` pixels (1-sigma
    per coordinate).

    .. math:: u_{ij} = \pi(K, d;\ R_i X_j + t_i) + \epsilon_{ij},\quad
              \epsilon_{ij} \sim N(0, \sigma^2 I_2)

    Returns a dict with ``object_points`` and ``image_points`` (lists of
    (N, 3) and (N, 2) arrays, the arguments of :func:`camcal.calibrate`),
    ``rvecs``, ``tvecs``, ``pattern``, ``square`` and the camera (``K``,
    ``dist``, ``model``, ``image_size``; default :data:`DEMO_CAMERA`).

    Examples
    --------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10)
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> cal.K[:2].round(6)                      # DEMO_CAMERA's, exactly
    array([[1050. ,    0. ,  643.2],
           [   0. , 1047.5,  477.9]])
    """
    cam = dict(DEMO_CAMERA if camera is None else camera)
    noise = as_number(noise, "noise", "a pixel standard deviation >= 0")
    if not (math.isfinite(noise) and noise >= 0):
        raise InvalidInputError(f"noise must be a pixel standard deviation >= 0, got {noise}")
    rvecs, tvecs = random_poses(pattern, square, cam["image_size"], cam["K"], cam["dist"], count,
                                model=cam.get("model"), max_tilt=max_tilt, seed=seed)

    board = board_points(_pattern(pattern), square)
    rng = np.random.default_rng(as_count(seed, "seed", 0))
    image_points = [project_points(board, r, t, cam["K"], cam["dist"], model=cam.get("model"))
                    + float(noise) * rng.standard_normal((len(board), 2)) for r, t in zip(rvecs, tvecs)]
    return {"object_points": [board.copy() for _ in image_points], "image_points": image_points,
            "rvecs": rvecs, "tvecs": tvecs, "pattern": tuple(pattern), "square": square, **cam}


def render_dataset(count=12, pattern=(9, 6), square=0.03, *, camera=None, max_tilt=45.0, blur=0.7, noise=1.5,
                   seed=0, background="texture", **render):
    """A calibration set: ``count`` rendered views of a board at random poses.

    Returns a dict with ``images`` (list of uint8 arrays), ``corners``
    (list of exact (N, 2) corner pixels), ``rvecs``, ``tvecs``, and the
    camera (``K``, ``dist``, ``model``, ``image_size``); ``camera`` defaults
    to :data:`DEMO_CAMERA`.
    """
    cam = dict(DEMO_CAMERA if camera is None else camera)
    w, h = as_size(cam["image_size"])
    n = as_count(count, "count", 0, MAX_POSES)
    if n * w * h > MAX_DATASET_BYTES:
        raise InvalidInputError(f"count={n} images of {w}x{h} would take {n * w * h / 1e9:.1f} GB, more than "
                                f"render_dataset renders at once ({MAX_DATASET_BYTES / 1e9:.0f} GB): render at most "
                                f"{MAX_DATASET_BYTES // (w * h)} per call (vary seed), or one view at a time with "
                                "render_chessboard")
    rvecs, tvecs = random_poses(pattern, square, cam["image_size"], cam["K"], cam["dist"], count,
                                model=cam.get("model"), max_tilt=max_tilt, seed=seed)
    images, corners = [], []
    for i, (r, t) in enumerate(zip(rvecs, tvecs)):
        img, c = render_chessboard(pattern, square, cam["image_size"], cam["K"], cam["dist"], r, t,
                                   model=cam.get("model"), blur=blur, noise=noise, seed=seed * 1000 + i,
                                   background=background, **render)
        images.append(img)
        corners.append(c)
    return {"images": images, "corners": corners, "rvecs": rvecs, "tvecs": tvecs, "pattern": tuple(pattern),
            "square": square, **cam}
