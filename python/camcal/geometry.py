r"""The geometry of the method: rotations, intrinsics, poses, projection.

Conventions (one set, everywhere in camcal):

* pixels: ``(0, 0)`` is the centre of the top-left pixel, ``u`` right,
  ``v`` down (OpenCV's; :func:`convert_pixel_convention` converts);
* camera frame: ``x`` right, ``y`` down, ``z`` forward;
* poses map board to camera, :math:`X_c = R X_b + t`, ``R`` as a Rodrigues
  vector ``rvec``;
* ``K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]``; ``dist`` in OpenCV order.

The rotation functions take one item or a batch (leading axis) and return
the same. The point functions (projection, unprojection, undistortion,
back-projection) take ``(n, k)`` points, one ``(k,)`` point, or OpenCV's
``(n, 1, k)`` and ``(1, n, k)``, and return ``(n, m)`` float64 (one point:
``(m,)``), whatever the input's dtype; ``convert_pixel_convention`` keeps
any ``(..., 2)`` shape. The formulas are those of ``docs/math.md``. The
point functions map each point on its own, as numpy and
``cv2.projectPoints`` do: a point holding NaN or inf gives NaN and leaves
the others alone; a camera, pose or rotation holding one is refused.
"""

from __future__ import annotations

import math

import numpy as np

from . import _camcal
from ._arrays import (_float64, as_batch, as_camera_matrix, as_matrix3, as_pair, as_points, as_positive,
                      as_vector)
from ._flags import as_flag
from .errors import InvalidInputError
from .models import resolve


def _finite(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    return v


def _order(order) -> str:
    if not isinstance(order, str):
        raise InvalidInputError(f"order must be a string of three axes, e.g. 'xyz' or 'zyz', got {order!r}")
    return order


def _unbatch(a, single):
    return a[0] if single else a


def _single(arrays, points):
    """Drops the batch axis of every array when ``points`` was one point."""
    if np.ndim(points) == 1:
        return tuple(a[0] for a in arrays)
    return tuple(arrays)


def rotation_2d(theta, *, degrees=False):
    r"""The lecture's 2-D rotation (passive: axes turned by ``theta``).

    .. math:: R(\theta) = \begin{bmatrix} \cos\theta & \sin\theta \\ -\sin\theta & \cos\theta \end{bmatrix}

    Parameters
    ----------
    theta : float or (n,) array
        Angle(s) in radians (in degrees with ``degrees=True``).
    degrees : bool
        ``theta`` is in degrees (as scipy's ``degrees=``).

    Returns
    -------
    (2, 2) or (n, 2, 2) ndarray

    Examples
    --------
    >>> import camcal, numpy as np
    >>> camcal.rotation_2d(np.pi / 2).round(12)
    array([[ 0.,  1.],
           [-1.,  0.]])
    """
    try:
        t = _float64(theta).reshape(np.shape(theta))  # a 0-d angle stays 0-d
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"theta must be an angle (radians, degrees with degrees=True) or an array of them, "
                                f"got {theta!r}") from None
    if not np.isfinite(t).all():
        raise InvalidInputError(f"theta holds NaN or inf: {theta!r}")
    if as_flag(degrees, "degrees"):
        t = np.radians(t)
    out = _camcal.rotation_2d(np.ascontiguousarray(t.reshape(-1)))
    return out[0] if t.ndim == 0 else out.reshape(t.shape + (2, 2))


def rodrigues(rvec, *, jacobian=False):
    r"""Rotation matrix of a Rodrigues vector (OpenCV's ``Rodrigues``).

    With :math:`\theta = |r|`, :math:`k = r/\theta` and :math:`[k]_\times`
    the cross-product matrix,

    .. math:: R = \cos\theta\, I + (1 - \cos\theta)\, k k^T + \sin\theta\, [k]_\times

    accurate for every :math:`\theta` (series as :math:`\theta \to 0`).

    Parameters
    ----------
    rvec : (3,), OpenCV's (3, 1), or a batch (n, 3) or (n, 3, 1) array
        (a (3, 3) array is three vectors; a rotation matrix warns: its
        vector is :func:`rotation_to_rodrigues`, where ``cv2.Rodrigues``
        goes both ways)
    jacobian : bool
        Also return :math:`\partial R / \partial r` in OpenCV's layout,
        (3, 9) per vector: row ``m`` is :math:`\partial\, \mathrm{vec}(R) /
        \partial r_m`, ``vec`` row-major.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> R = camcal.rodrigues([0, 0, np.pi / 2])
    >>> (R @ [1, 0, 0]).round(12)
    array([0., 1., 0.])
    """
    try:
        shape = np.shape(rvec)
    except ValueError:  # a ragged list: as_batch says so
        shape = ()
    if shape == (3, 1):  # OpenCV's column vector (cv2.Rodrigues, cv2.solvePnP)
        rvec = np.reshape(rvec, 3)
    elif len(shape) == 3 and shape[1:] == (3, 1):  # a stack of them: np.array(rvecs) of cv2.calibrateCamera
        rvec = np.reshape(rvec, (-1, 3))
    elif shape == (3, 3):
        _warn_if_rotation_matrix(rvec)
    r, single = as_batch(rvec, (3,), "rvec")
    R, J = _camcal.rodrigues(r)
    if as_flag(jacobian, "jacobian"):
        return _unbatch(R, single), _unbatch(J, single)
    return _unbatch(R, single)


def _rotations(R):
    """``R`` as a batch of rotations (``as_batch``), refused unless each is
    one to 1e-6."""
    m, single = as_batch(R, (3, 3), "R")
    err = np.abs(np.einsum("nji,njk->nik", m, m) - np.eye(3)).max(axis=(1, 2)) if len(m) else np.zeros(0)
    bad = (err > 1e-6) | (np.linalg.det(m) <= 0) if len(m) else np.zeros(0, bool)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InvalidInputError(f"R is not a rotation (item {i}: |R^T R - I| = {err[i]:.2g}, det "
                                f"{np.linalg.det(m[i]):.3g}); camcal.nearest_rotation gives the closest one")
    return m, single


def _warn_if_rotation_matrix(rvec) -> None:
    """Says so where three rotation vectors make a rotation matrix: most
    likely ``cv2.Rodrigues(R)`` ported, which goes the other way for a
    matrix."""
    try:
        m = np.asarray(rvec, dtype=np.float64)
    except (TypeError, ValueError):
        return
    if np.isfinite(m).all() and np.abs(m.T @ m - np.eye(3)).max() < 1e-6 and np.linalg.det(m) > 0:
        import warnings

        warnings.warn("rodrigues() of a 3 x 3 rotation matrix reads its rows as three rotation vectors and gives "
                      "three matrices; for the vector of a rotation matrix R (cv2.Rodrigues(R)) use "
                      "camcal.rotation_to_rodrigues(R)", UserWarning, stacklevel=3)


def rotation_to_rodrigues(R, *, jacobian=False):
    r"""Rodrigues vector of a rotation matrix, :math:`\theta \in [0, \pi]`.

    :math:`\theta = \operatorname{atan2}(|\mathrm{vee}(R - R^T)|/2,
    (\mathrm{tr} R - 1)/2)`; the axis from the antisymmetric part for
    :math:`\theta \le \pi/2`, from :math:`(R + R^T)/2 - \cos\theta\, I =
    (1 - \cos\theta) k k^T` beyond, so it stays accurate as
    :math:`\theta \to 0` and :math:`\theta \to \pi`. ``R`` must be a
    rotation to :math:`|R^T R - I| \le 10^{-6}` (else an InvalidInputError;
    :func:`nearest_rotation` gives the closest one).

    Parameters
    ----------
    R : (3, 3) or (n, 3, 3) array
    jacobian : bool
        Also return :math:`\partial r / \partial R` in OpenCV's layout,
        (9, 3): the derivative of :math:`\theta/(2\sin\theta)\,
        \mathrm{vee}(R - R^T)` with :math:`\theta = \arccos((\mathrm{tr}R -
        1)/2)`, entries independent (see ``docs/math.md`` for the
        behaviour near 0 and :math:`\pi`).

    Examples
    --------
    >>> import camcal
    >>> camcal.rotation_to_rodrigues(camcal.rodrigues([0.1, -0.2, 0.3])).round(12)
    array([ 0.1, -0.2,  0.3])
    """
    m, single = _rotations(R)
    r, J = _camcal.rotation_to_rodrigues(m)
    if as_flag(jacobian, "jacobian"):
        return _unbatch(r, single), _unbatch(J, single)
    return _unbatch(r, single)


def euler_to_matrix(angles, order="xyz", *, intrinsic=True, active=False, degrees=False):
    r"""Rotation matrix of Euler angles, any of the 12 axis orders.

    The lecture's passive axis rotations (``active=False``, the default):

    .. math::

        R_x(a) = \begin{bmatrix}1&0&0\\0&c&s\\0&-s&c\end{bmatrix},\quad
        R_y(a) = \begin{bmatrix}c&0&-s\\0&1&0\\s&0&c\end{bmatrix},\quad
        R_z(a) = \begin{bmatrix}c&s&0\\-s&c&0\\0&0&1\end{bmatrix}

    For ``order = "ijk"`` and angles ``(a, b, c)``: intrinsic (each turn
    about the already-turned axes) :math:`R = R_k(c) R_j(b) R_i(a)`;
    extrinsic (fixed axes) :math:`R = R_i(a) R_j(b) R_k(c)`. A passive
    matrix maps coordinates in the original frame to the turned frame, the
    ``R`` of a pose. ``active=True`` returns the transpose, which equals
    ``scipy.spatial.transform.Rotation.from_euler`` (upper-case order for
    intrinsic).

    Parameters
    ----------
    angles : (3,) or (n, 3) array
        Radians (degrees with ``degrees=True``).
    order : str
        Three of ``x, y, z``, no axis twice in a row (``"xyz"``, ``"zyz"``, ...).
    degrees : bool
        ``angles`` are in degrees (as scipy's ``degrees=``).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> camcal.euler_to_matrix([0.0, 0.0, 0.5], "xyz").round(3)
    array([[ 0.878,  0.479,  0.   ],
           [-0.479,  0.878,  0.   ],
           [ 0.   ,  0.   ,  1.   ]])
    """
    a, single = as_batch(angles, (3,), "angles")
    flags = as_flag(intrinsic, "intrinsic"), as_flag(active, "active")
    if as_flag(degrees, "degrees"):
        a = np.radians(a)
    return _unbatch(_camcal.euler_to_matrix(a, _order(order), *flags), single)


def matrix_to_euler(R, order="xyz", *, intrinsic=True, active=False, degrees=False):
    r"""Euler angles of a rotation matrix, the inverse of
    :func:`euler_to_matrix`.

    Tait-Bryan orders give the middle angle in :math:`[-\pi/2, \pi/2]`,
    proper Euler orders in :math:`[0, \pi]`. Each angle is an ``atan2`` of
    entries not scaled by the cosine (sine) of the middle angle, so the
    matrix round trip is exact to rounding up to gimbal lock. At gimbal
    lock itself the first angle (intrinsic orders) or the third
    (extrinsic orders) is set to 0 and the other carries the turn; no NaN
    is ever returned. The angles are in radians, in degrees with
    ``degrees=True``.

    Examples
    --------
    >>> import camcal
    >>> R = camcal.euler_to_matrix([0.1, 0.2, 0.3], "zyx")
    >>> camcal.matrix_to_euler(R, "zyx").round(12)
    array([0.1, 0.2, 0.3])
    >>> camcal.matrix_to_euler(camcal.euler_to_matrix([10, 20, 30], degrees=True), degrees=True).round(9)
    array([10., 20., 30.])
    """
    m, single = _rotations(R)
    flags = as_flag(intrinsic, "intrinsic"), as_flag(active, "active")
    out = _camcal.matrix_to_euler(m, _order(order), *flags)
    return _unbatch(np.degrees(out) if as_flag(degrees, "degrees") else out, single)


def nearest_rotation(M):
    r"""The rotation closest to ``M`` in the Frobenius norm (Zhang,
    appendix C): :math:`M = U S V^T \Rightarrow R = U \operatorname{diag}(1,
    1, \det(U V^T)) V^T`.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> R = camcal.nearest_rotation(camcal.rodrigues([0.1, 0.2, 0.3]) + 0.01)
    >>> np.allclose(R.T @ R, np.eye(3)), round(float(np.linalg.det(R)), 12)
    (True, 1.0)
    """
    m, single = as_batch(M, (3, 3), "M")
    s = np.linalg.svd(m, compute_uv=False) if len(m) else np.zeros((0, 3))
    flat = ~(s[:, 1] > 1e-12 * s[:, 0])
    if flat.any():
        raise InvalidInputError(f"M has rank below 2 (item {int(np.flatnonzero(flat)[0])}), so the rotation nearest "
                                "to it is not unique")
    return _unbatch(_camcal.nearest_rotation(m), single)


def intrinsic_matrix(focal_length, pixel_pitch, principal_point, skew=0.0):
    r"""The intrinsic matrix from physical parameters (the lecture's ``M1``):

    .. math:: K = \begin{bmatrix} f/d_x & \gamma & c \\ 0 & f/d_y & d \\ 0 & 0 & 1 \end{bmatrix}

    Parameters
    ----------
    focal_length : float
        ``f``, in the unit of ``pixel_pitch`` (e.g. mm).
    pixel_pitch : (dx, dy)
        Pixel width and height.
    principal_point : (c, d)
        In pixels.
    skew : float
        ``gamma``, in pixels.

    Examples
    --------
    >>> import camcal
    >>> camcal.intrinsic_matrix(4.0, (0.005, 0.005), (320, 240))
    array([[800.,   0., 320.],
           [  0., 800., 240.],
           [  0.,   0.,   1.]])
    """
    f = as_positive(focal_length, "focal_length")
    pitch = as_pair(pixel_pitch, "pixel_pitch", positive=True)
    centre = as_pair(principal_point, "principal_point")
    return _camcal.intrinsic_matrix(f, pitch, centre, _finite(skew, "skew"))


def physical_parameters(K, pixel_width):
    r"""Focal length and pixel height from ``K`` and the pixel width:
    :math:`f = f_x d_x`, :math:`d_y = f / f_y`, the inverse of
    :func:`intrinsic_matrix`. Returns ``(f, dy)``.

    Examples
    --------
    >>> import camcal
    >>> K = camcal.intrinsic_matrix(4.0, (0.005, 0.004), (320, 240))
    >>> camcal.physical_parameters(K, 0.005)
    (4.0, 0.004)
    """
    K, _, _ = _camera(K, None, None)   # a Calibration stands for its K
    return _camcal.physical_parameters(as_matrix3(K, "K"), as_positive(pixel_width, "pixel_width"))


def pixel_to_image_plane(pixels, pixel_pitch, principal_point):
    r"""Image-plane coordinates of pixels: :math:`x = (u - c) d_x`,
    :math:`y = (v - d) d_y` (the lecture's first transform, inverted).

    Examples
    --------
    >>> import camcal
    >>> camcal.pixel_to_image_plane([420, 240], (0.005, 0.005), (320, 240))
    array([0.5, 0. ])
    """
    p = as_points(pixels, 2, "pixels")
    out = _camcal.pixel_to_image_plane(p, as_pair(pixel_pitch, "pixel_pitch", positive=True),
                                       as_pair(principal_point, "principal_point"))
    return out[0] if np.ndim(pixels) == 1 else out


def image_plane_to_pixel(points, pixel_pitch, principal_point):
    r"""Pixels of image-plane points: :math:`u = x/d_x + c`,
    :math:`v = y/d_y + d`.

    Examples
    --------
    >>> import camcal
    >>> camcal.image_plane_to_pixel([0.5, -0.25], (0.005, 0.005), (320, 240))
    array([420., 190.])
    """
    p = as_points(points, 2, "points")
    out = _camcal.image_plane_to_pixel(p, as_pair(pixel_pitch, "pixel_pitch", positive=True),
                                       as_pair(principal_point, "principal_point"))
    return out[0] if np.ndim(points) == 1 else out


def convert_pixel_convention(points, source="opencv", target="corner"):
    r"""Converts pixel coordinates between conventions.

    * ``"opencv"`` (camcal's): ``(0, 0)`` is the centre of the top-left pixel;
    * ``"corner"``: ``(0, 0)`` is the top-left corner of the top-left pixel
      (OpenGL, many renderers): ``corner = opencv + 0.5``;
    * ``"matlab"``: ``(1, 1)`` is the centre of the top-left pixel:
      ``matlab = opencv + 1``.

    ``points`` is any array of pixels ``(..., 2)`` (``(n, 2)``, OpenCV's
    ``(n, 1, 2)``, one ``(2,)``); the result has its shape.

    Examples
    --------
    >>> import camcal
    >>> camcal.convert_pixel_convention([[0.0, 0.0]], "opencv", "matlab")
    array([[1., 1.]])
    """
    offsets = {"opencv": 0.0, "corner": 0.5, "matlab": 1.0}
    for name in (source, target):
        if not isinstance(name, str) or name not in offsets:
            raise InvalidInputError(f"unknown pixel convention {name!r}; use one of {', '.join(offsets)}")
    try:
        p = _float64(points)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"points must be a numeric array of pixels (..., 2): {e}") from None
    if p.ndim == 0 or p.shape[-1] != 2:
        raise InvalidInputError(f"points must be pixels (u, v), an array of shape (..., 2), got shape {p.shape}")
    return p + (offsets[target] - offsets[source])


def compose_poses(rvec_a, tvec_a, rvec_b, tvec_b):
    r"""The pose ``a * b`` (first ``b``, then ``a``): :math:`R = R_a R_b`,
    :math:`t = R_a t_b + t_a`. Returns ``(rvec, tvec)``. Note the order:
    OpenCV's ``composeRT(r1, t1, r2, t2)`` applies the first pose first, so
    it equals ``compose_poses(r2, t2, r1, t1)``.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> r, t = camcal.compose_poses([0, 0, np.pi / 2], [1, 0, 0], [0, 0, 0], [1, 0, 0])
    >>> r.round(6), t.round(12)
    (array([0.      , 0.      , 1.570796]), array([1., 1., 0.]))
    """
    return _camcal.compose_poses(
        as_vector(rvec_a, 3, "rvec_a"), as_vector(tvec_a, 3, "tvec_a"),
        as_vector(rvec_b, 3, "rvec_b"), as_vector(tvec_b, 3, "tvec_b"),
    )


def invert_pose(rvec, tvec):
    r"""The inverse pose, :math:`R^T`, :math:`-R^T t`. Returns ``(rvec, tvec)``.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> r, t = camcal.invert_pose([0, 0, np.pi / 2], [1, 0, 0])
    >>> r.round(6), t.round(12) + 0.0
    (array([ 0.      ,  0.      , -1.570796]), array([0., 1., 0.]))
    """
    return _camcal.invert_pose(as_vector(rvec, 3, "rvec"), as_vector(tvec, 3, "tvec"))


def _camera(K, dist, model):
    """``(K, dist, model)``, from a :class:`~camcal.Calibration` passed as
    ``K`` (its camera, the model included) or as given."""
    from .calibration import Calibration

    if isinstance(K, Calibration):
        if isinstance(dist, (int, float)) and not isinstance(dist, bool):  # f(cal, 0.5): alpha or fov_deg
            raise InvalidInputError(f"K is a Calibration, which holds dist and model too, so {dist!r} was read as "
                                    "dist: pass the other arguments by keyword (alpha=, fov_deg=, image_size=)")
        if dist is not None or model is not None:
            raise InvalidInputError("K is a Calibration, which holds dist and model too: pass dist= and model= "
                                    "only with a K matrix")
        return K.K, K.dist, K.model
    return K, dist, model


def project_points(object_points, rvec, tvec, K, dist=None, *, model=None, jacobian=False):
    r"""Pixels of 3-D points (OpenCV's ``projectPoints``).

    .. math::

        X_c = R X + t,\quad (x, y) = (X_c/Z_c, Y_c/Z_c),\quad
        (x_d, y_d) = \mathrm{distort}(x, y),\quad
        u = f_x x_d + \gamma y_d + c_x,\quad v = f_y y_d + c_y

    with the distortion of ``docs/math.md``. For the pinhole models, points
    behind the camera (:math:`Z_c \le 0`) give NaN. The fisheye models
    project them by their angle from the axis (``fisheye4``: θ beyond 90°,
    where ``cv2.fisheye.projectPoints``, which takes θ = atan(r / Z),
    mirrors them; ``double_sphere``: within its valid region, NaN beyond
    it). A pinhole model's radial polynomial folds
    back beyond its fold radius (``docs/math.md`` §6): a point that far off
    the axis is projected by the polynomial as OpenCV does, onto a pixel
    whose ray (:func:`unproject_points`, on the branch that holds the axis)
    is another, nearer the axis: the model describes that pixel as seen at
    another angle. A pixel beyond the largest radius the folding
    polynomial reaches has no ray (NaN). Pass ``model=`` with the calibration's model
    (``cal.model``): it says how ``dist`` is read (fisheye4's four terms are
    not brown5's k1 k2 p1 p2).

    Parameters
    ----------
    object_points : (n, 3) array
    rvec, tvec : (3,) arrays
        Pose, board to camera.
    K : (3, 3) array or Calibration
        A :class:`~camcal.Calibration` stands for its ``K``, ``dist`` and
        ``model`` (then give neither): the safe way to use a result.
    dist : array, optional
        OpenCV order; its length sets the model unless ``model`` is given.
    model : str, optional
        ``none``, ``radial3``, ``brown5``, ``rational8``, ``thin_prism12``,
        ``fisheye4``, ``double_sphere`` (the fisheye models must be named).
    jacobian : bool
        Return ``(uv, d_pose, d_params)`` instead of ``uv``: ``(n, 2, 6)`` w.r.t.
        ``(rvec, tvec)`` and ``(n, 2, 19)`` w.r.t. ``camcal.PARAMETER_NAMES``
        (``fx, fy, cx, cy, skew, k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3,
        s4, xi, alpha``). A pinhole model's columns are those of the general
        pinhole model (thin_prism12) at this one's coefficients, the terms it
        holds at 0 included (brown5's k4 column is :math:`\partial u /
        \partial k_4` at :math:`k_4 = 0`: what freeing k4 would do); the
        fisheye models' columns of terms they do not have are 0.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> camcal.project_points([[0.0, 0.0, 0.0]], [0, 0, 0], [0.1, 0, 1.0], K)
    array([[400., 240.]])
    """
    K, dist, model = _camera(K, dist, model)
    d, model = resolve(dist, model)
    pts = as_points(object_points, 3, "object_points")
    uv, jac = _camcal.project_points(
        pts, as_vector(rvec, 3, "rvec"), as_vector(tvec, 3, "tvec"), as_matrix3(K, "K"), d, model,
        as_flag(jacobian, "jacobian")
    )
    out = (uv, *jac) if jacobian else (uv,)
    out = _single(out, object_points)
    return out if jacobian else out[0]


def project_camera_points(points, K, dist=None, *, model=None, jacobian=False):
    r"""Pixels of points given in the camera frame (no pose):
    :math:`(u, v) = K\,\mathrm{distort}(X/Z, Y/Z)`; NaN where
    :math:`Z \le 0` for the pinhole models (the fisheye models: as in
    :func:`project_points`). With ``jacobian=True`` returns ``(uv,
    d_params, d_point)``: ``(n, 2, 19)`` and ``(n, 2, 3)``. ``K`` may be a
    :class:`~camcal.Calibration`, as in :func:`project_points`.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> camcal.project_camera_points([[0.1, 0.0, 1.0]], K)
    array([[400., 240.]])
    """
    K, dist, model = _camera(K, dist, model)
    d, model = resolve(dist, model)
    uv, jac = _camcal.project_camera_points(as_points(points, 3, "points"), as_matrix3(K, "K"), d, model,
                                            as_flag(jacobian, "jacobian"))
    return _single((uv, *jac), points) if jacobian else _single((uv,), points)[0]


def unproject_points(image_points, K, dist=None, *, model=None, normalize=False):
    r"""Viewing rays of pixels.

    :math:`(x', y') = K^{-1}(u, v)`, then the lens model inverted to full
    precision: the distortion by Newton's method (pinhole models), the
    Kannala-Brandt polynomial by Newton's method (``fisheye4``), the closed
    form (``double_sphere``). Returns ``(x, y, 1)`` (``normalize=False``,
    NaN beyond 90 degrees from the axis) or the rays' unit vectors
    :math:`\mathbf{r} / \lVert \mathbf{r} \rVert` (``normalize=True``, as
    mrcal's ``unproject(..., normalize=True)``; for fisheye lenses that see
    behind the image plane, where :math:`r_z \le 0`). NaN where the pixel
    lies outside the model's valid region (where the distortion folds
    back). ``K`` may be a :class:`~camcal.Calibration`, as in
    :func:`project_points`.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> camcal.unproject_points([[400.0, 240.0]], K)
    array([[0.1, 0. , 1. ]])
    >>> camcal.unproject_points([[400.0, 240.0]], K, [-0.2, 0.05, 0, 0, 0]).round(6)
    array([[0.100201, 0.      , 1.      ]])
    >>> camcal.unproject_points([[400.0, 240.0]], K, normalize=True).round(4)
    array([[0.0995, 0.    , 0.995 ]])
    """
    K, dist, model = _camera(K, dist, model)
    d, model = resolve(dist, model)
    rays = _camcal.unproject_points(as_points(image_points, 2, "image_points"), as_matrix3(K, "K"), d, model,
                                    as_flag(normalize, "normalize"))
    return _single((rays,), image_points)[0]


def undistort_points(image_points, K, dist=None, *, model=None, new_K=None):
    r"""Undistorted pixels: the rays of :func:`unproject_points` projected
    by ``new_K`` (default ``K``) without distortion,
    :math:`u' = f'_x x + \gamma' y + c'_x`, :math:`v' = f'_y y + c'_y`
    (OpenCV's ``undistortPoints`` with ``P=new_K``). ``K`` may be a
    :class:`~camcal.Calibration`, as in :func:`project_points`.

    Returns ``(n, 2)`` pixels (a single point: ``(2,)``); NaN where
    :func:`unproject_points` has no ray (beyond a pinhole model's fold
    radius, beyond 90° for ``fisheye4``). Note the default: these are pixels
    of ``K``, while ``cv2.undistortPoints(p, K, D)`` without ``P`` gives
    normalised coordinates, which are ``new_K=np.eye(3)`` here. There is no
    ``R`` (stereo rectification): rotate the rays of :func:`unproject_points`
    and project them with :func:`project_camera_points`.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> dist = [-0.2, 0.05, 0, 0, 0]
    >>> uv = camcal.project_camera_points([[0.3, 0.2, 1.0]], K, dist)
    >>> uv.round(4), camcal.undistort_points(uv, K, dist).round(9)
    (array([[553.9628, 395.9752]]), array([[560., 400.]]))
    """
    K, dist, model = _camera(K, dist, model)
    P = as_matrix3(K, "K") if new_K is None else as_camera_matrix(new_K, "new_K")
    rays = np.atleast_2d(unproject_points(image_points, K, dist, model=model))
    return _single((rays[:, :2] @ P[:2, :2].T + P[:2, 2],), image_points)[0]


def back_project_to_plane(image_points, rvec, tvec, K, dist=None, *, model=None):
    r"""Board points (on :math:`Z = 0` of the pose) seen at pixels: the ray
    :math:`d` of each pixel meets the plane at :math:`C + \lambda R^T d`,
    :math:`C = -R^T t`, :math:`\lambda = -C_z / (R^T d)_z`. NaN where the
    ray misses the plane in front of the camera, runs along it, or the
    camera lies in it. ``K`` may be a
    :class:`~camcal.Calibration`, as in :func:`project_points`.

    Examples
    --------
    >>> import camcal, numpy as np
    >>> K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    >>> camcal.back_project_to_plane([[400.0, 240.0]], [0, 0, 0], [0, 0, 1.0], K)
    array([[0.1, 0. , 0. ]])
    """
    K, dist, model = _camera(K, dist, model)
    d, model = resolve(dist, model)
    X = _camcal.back_project_to_plane(
        as_points(image_points, 2, "image_points"), as_vector(rvec, 3, "rvec"), as_vector(tvec, 3, "tvec"),
        as_matrix3(K, "K"), d, model,
    )
    return _single((X,), image_points)[0]
