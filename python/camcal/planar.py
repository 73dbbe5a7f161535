r"""Zhang's method step by step: the homography of a view, the closed-form
intrinsics, the pose of a view; and the pose of a planar board seen by a
known camera (``cv2.solvePnP`` for a board).

:func:`camcal.calibrate` runs these steps and then the maximum-likelihood
refinement; here each is a plain function, to check or reuse one step
(``docs/math.md`` §7).

**Homography.** A board point :math:`(X, Y, 0)` and its pixel :math:`(u, v)`
satisfy :math:`s\,(u, v, 1)^T = H\,(X, Y, 1)^T` with
:math:`H = K\,[r_1\ r_2\ t]` (no distortion). :math:`H` comes from the
normalised DLT and is refined to the maximum-likelihood estimate, the
minimum of :math:`\sum_j |u_j - \pi_H(X_j, Y_j)|^2`; it is scaled to
:math:`H_{33} = 1`.

**Closed form.** With :math:`B = K^{-T} K^{-1}` (symmetric, 6 unknowns
:math:`b`), the columns :math:`h_1, h_2` of each view's :math:`H` give two
rows of :math:`V b = 0`, :math:`v_{12}^T b = 0` and :math:`(v_{11} -
v_{22})^T b = 0`; :math:`b` is the right singular vector of the smallest
singular value of :math:`V` (in pixel coordinates normalised by the image
size), and :math:`K` follows from :math:`B` by the Cholesky-like formulas
of the lecture (with its known errors corrected, ``docs/math.md`` §7.3).

**Extrinsics.** :math:`\lambda = 1 / |K^{-1} h_1|`, :math:`r_1 = \lambda
K^{-1} h_1`, :math:`r_2 = \lambda K^{-1} h_2`, :math:`r_3 = r_1 \times
r_2`, :math:`t = \lambda K^{-1} h_3` (the sign of :math:`\lambda` puts the
board in front of the camera), and :math:`R = [r_1\ r_2\ r_3]` projected
onto the nearest rotation.
"""

from __future__ import annotations

import numpy as np

from . import _camcal
from ._arrays import _float64, as_camera_matrix, as_count, as_points, as_size
from .errors import InvalidInputError, NotConvergedError
from ._flags import as_flag

__all__ = ["find_homography", "homography_rms", "closed_form_intrinsics", "extrinsics_from_homography", "solve_pnp"]

#: The board's plane, ``Z = 0``, to this tolerance (in the board's unit,
#: relative to its extent).
PLANE_TOLERANCE = 1e-9


def _board_xy(object_points, name="object_points") -> np.ndarray:
    """``(n, 2)`` board coordinates from ``(n, 2)`` or ``(n, 3)`` points with
    ``Z = 0``."""
    try:
        width = 2 if np.shape(object_points)[-1:] == (2,) else 3
    except ValueError:  # ragged: as_points says what it must be
        width = 3
    pts = as_points(object_points, width, name)
    if not np.isfinite(pts).all():
        raise InvalidInputError(f"{name} holds NaN or inf")
    if width == 3:
        extent = max(1.0, float(np.abs(pts[:, :2]).max(initial=0.0)))
        if not np.all(np.abs(pts[:, 2]) <= PLANE_TOLERANCE * extent):
            raise InvalidInputError(f"{name}: a planar board's points have Z = 0 (the board frame); these have Z "
                                    f"up to {float(np.abs(pts[:, 2]).max()):.3g}: give (X, Y) or (X, Y, 0)")
        pts = pts[:, :2]
    return np.ascontiguousarray(pts)


def _pixels(image_points, n, name="image_points") -> np.ndarray:
    pts = as_points(image_points, 2, name)
    if len(pts) != n:
        raise InvalidInputError(f"object_points has {n} points, {name} {len(pts)}; each board point needs its pixel")
    if not np.isfinite(pts).all():
        raise InvalidInputError(f"{name} holds NaN or inf")
    return pts


def find_homography(object_points, image_points) -> np.ndarray:
    r"""The homography :math:`H` of one view, board to pixels:
    :math:`s\,(u, v, 1)^T = H\,(X, Y, 1)^T`, by the normalised DLT refined
    to maximum likelihood (module docs); :math:`H_{33} = 1`.

    Parameters
    ----------
    object_points : (n, 2) or (n, 3) array
        Board points :math:`(X, Y)` (or :math:`(X, Y, 0)`), ``n >= 4``, not
        all on a line.
    image_points : (n, 2) array
        Their pixels, undistorted (the homography holds for a pinhole).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> H = np.array([[800.0, 20, 320], [-10, 790, 240], [0.1, 0.05, 1]])
    >>> board = camcal.board_points((9, 6), 0.03)           # (X, Y, 0)
    >>> uv = np.c_[board[:, :2], np.ones(len(board))] @ H.T
    >>> uv = uv[:, :2] / uv[:, 2:]
    >>> bool(np.allclose(camcal.find_homography(board, uv), H, rtol=1e-9, atol=1e-9))
    True
    """
    xy = _board_xy(object_points)
    uv = _pixels(image_points, len(xy))
    return _camcal.find_homography(xy, uv)


def homography_rms(object_points, image_points) -> float:
    r"""RMS (px) of the pixels about their homography (:func:`find_homography`),
    :math:`\sqrt{\frac{1}{n} \sum_j |u_j - \pi_H(X_j, Y_j)|^2}`: a few
    tenths of a pixel (plus the lens distortion's share) for a board view,
    many pixels for corners out of order; NaN where no homography fits
    (collinear points).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> data = camcal.synth.correspondences(2, noise=0.2)
    >>> obj, img = data["object_points"][0], data["image_points"][0]
    >>> round(camcal.planar.homography_rms(obj, img), 2)                 # the lens's bend and the noise
    0.65
    >>> round(camcal.planar.homography_rms(obj, np.roll(img, 9, axis=0)))  # out of order by a row
    75
    """
    from .errors import CamcalError

    xy = _board_xy(object_points)
    uv = _pixels(image_points, len(xy))
    try:
        H = _camcal.find_homography(xy, uv)
    except CamcalError:
        return float("nan")
    p = np.c_[xy, np.ones(len(xy))] @ H.T
    return float(np.sqrt(np.mean(np.sum((p[:, :2] / p[:, 2:] - uv) ** 2, axis=1))))


def closed_form_intrinsics(homographies, image_size, *, estimate_skew: bool = False) -> np.ndarray:
    r"""Zhang's closed-form :math:`K` from the homographies of the views:
    :math:`V b = 0` solved by SVD (module docs). Without ``estimate_skew``
    the skew is held at 0 (one unknown fewer: 2 views suffice; with it, 3).

    Parameters
    ----------
    homographies : list of (3, 3) arrays
        From :func:`find_homography`, one per view, the board tilted
        differently in each.
    image_size : (width, height)
        Sets the normalisation of the pixel coordinates.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> pinhole = {**camcal.synth.DEMO_CAMERA, "dist": np.zeros(5)}
    >>> data = camcal.synth.correspondences(6, camera=pinhole)   # exact corners of a known camera
    >>> Hs = [camcal.find_homography(o, p) for o, p in zip(data["object_points"], data["image_points"])]
    >>> K = camcal.closed_form_intrinsics(Hs, data["image_size"])
    >>> [round(float(K[i, j]), 6) for i, j in ((0, 0), (1, 1), (0, 2), (1, 2), (0, 1))]   # fx, fy, cx, cy, skew
    [1050.0, 1047.5, 643.2, 477.9, 0.0]
    """
    if isinstance(homographies, np.ndarray) and homographies.ndim == 2:
        homographies = [homographies]
    try:
        hs = [_float64(h) for h in homographies]
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"homographies must be a list of 3 x 3 arrays: {exc}") from None
    for i, h in enumerate(hs):
        if h.shape != (3, 3) or not np.isfinite(h).all():
            raise InvalidInputError(f"homographies[{i}] must be a finite 3 x 3 array, got shape {h.shape}")
    w, h = as_size(image_size, "image_size")
    stacked = np.stack(hs) if hs else np.zeros((0, 3, 3))
    return _camcal.closed_form_intrinsics(stacked, (float(w), float(h)), as_flag(estimate_skew, "estimate_skew"))


def extrinsics_from_homography(homography, K) -> tuple[np.ndarray, np.ndarray]:
    r"""The pose ``(rvec, tvec)`` of a view (board to camera) from its
    homography and :math:`K` (or a :class:`~camcal.Calibration`'s ``K``): :math:`r_1, r_2, t = \lambda K^{-1} (h_1, h_2,
    h_3)`, :math:`r_3 = r_1 \times r_2`, nearest rotation (module docs).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> R = camcal.rodrigues([0.2, -0.1, 0.05])
    >>> H = K @ np.c_[R[:, :2], [0.1, -0.05, 0.8]]
    >>> rvec, tvec = camcal.extrinsics_from_homography(H, K)
    >>> rvec.round(12), tvec.round(12)
    (array([ 0.2 , -0.1 ,  0.05]), array([ 0.1 , -0.05,  0.8 ]))
    """
    from .geometry import _camera

    K, _, _ = _camera(K, None, None)   # a Calibration stands for its K
    try:
        H = _float64(homography)
    except (TypeError, ValueError, OverflowError) as e:
        raise InvalidInputError(f"homography must be a finite 3 x 3 array: {e}") from None
    if H.shape != (3, 3) or not np.isfinite(H).all():
        raise InvalidInputError(f"homography must be a finite 3 x 3 array, got shape {H.shape}")
    return _camcal.extrinsics_from_homography(np.ascontiguousarray(H), as_camera_matrix(K))


def solve_pnp(object_points, image_points, K, dist=None, *, model=None, max_iterations: int = 50):
    r"""The pose ``(rvec, tvec)`` of a planar board seen by a known camera
    (``cv2.solvePnP`` for a board): the start from the homography of the
    undistorted points (:func:`find_homography`,
    :func:`extrinsics_from_homography` with :math:`K = I`), then
    Gauss-Newton on the reprojection error,

    .. math:: \min_{r, t} \sum_j |u_j - \pi(K, d;\ R(r) X_j + t)|^2 .

    Parameters
    ----------
    object_points : (n, 2) or (n, 3) array
        Board points with Z = 0, ``n >= 4``.
    image_points : (n, 2) array
        Their observed pixels (distorted, as detected).
    K, dist, model
        The camera, as :func:`camcal.project_points` takes it (``K`` may be
        a :class:`~camcal.Calibration`).
    max_iterations : int
        Gauss-Newton steps at most (it stops when a step changes the
        pixels by less than 1e-12 px).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> data = camcal.synth.correspondences(3)                 # exact corners of the demo camera
    >>> cam = camcal.synth.DEMO_CAMERA
    >>> rvec, tvec = camcal.solve_pnp(data["object_points"][1], data["image_points"][1], cam["K"], cam["dist"])
    >>> bool(np.allclose(rvec, data["rvecs"][1], atol=1e-9)), bool(np.allclose(tvec, data["tvecs"][1], atol=1e-9))
    (True, True)
    """
    from .geometry import _camera, project_points, undistort_points

    K, dist, model = _camera(K, dist, model)
    K = as_camera_matrix(K)
    max_iterations = as_count(max_iterations, "max_iterations", minimum=1, maximum=10_000)
    xy = _board_xy(object_points)
    uv = _pixels(image_points, len(xy))
    if len(xy) < 4:
        raise InvalidInputError(f"solve_pnp needs at least 4 points of the board, got {len(xy)}")
    normal = undistort_points(uv, K, dist, model=model, new_K=np.eye(3))   # (x, y) = (X_c / Z_c, Y_c / Z_c)
    ok = np.isfinite(normal).all(axis=1)
    if ok.sum() < 4:
        raise InvalidInputError(f"only {int(ok.sum())} of the {len(uv)} image points have a ray through this "
                                "camera (beyond its model's valid region): check K, dist and model")
    rvec, tvec = extrinsics_from_homography(find_homography(xy[ok], normal[ok]), np.eye(3))
    board = np.c_[xy, np.zeros(len(xy))]
    cost = np.inf
    for _ in range(max_iterations):
        proj, d_pose, _ = project_points(board, rvec, tvec, K, dist, model=model, jacobian=True)
        r = (uv - proj).reshape(-1)
        J = d_pose.reshape(-1, 6)
        if not (np.isfinite(r).all() and np.isfinite(J).all()):
            raise NotConvergedError("solve_pnp: the pose left the camera's valid region (a board behind the "
                                    "camera, or points that do not belong to this board)")
        step = np.linalg.lstsq(J, r, rcond=None)[0]
        rvec, tvec = rvec + step[:3], tvec + step[3:]
        cost = float(np.abs(J @ step).max())
        if cost < 1e-12:
            break
    else:
        if not cost < 1e-6:
            raise NotConvergedError(f"solve_pnp did not converge in {max_iterations} steps (last step moved the "
                                    f"pixels by {cost:.3g} px): check that the points correspond")
    return rvec, tvec
