r"""Projection uncertainty: how far a calibrated camera can be trusted, in
pixels, everywhere in the image (mrcal's definition).

The question answered is: *if the whole calibration were repeated with new
noise on the same corners, where would the pixel of a fixed world point
land?* The camera frame itself is estimated from the same data, so the
world point must be tied to something physical: the boards. For a pixel
``q`` and a distance ``d`` (``None``: infinity)

1. ``p = d * v``, ``v = unproject(q) / |unproject(q)|`` (or the direction
   ``v`` at infinity);
2. in every view ``i`` the point in the board's frame is
   ``x_i = T_i^{-1} p`` (``T_i``: board -> camera, ``X_cam = R_i X + t_i``);
3. a perturbed solution (intrinsics ``a'``, poses ``T'_i``) puts the
   camera frame at the mean of the boards' predictions,
   ``p' = (1/V) sum_i T'_i x_i`` (directions rotate only), and projects it:
   ``q' = project(p', a')``.

Linearised, ``q'(theta)`` over all parameters ``theta = (a, b_1..b_V)`` has
``dq/da = J_a`` (2 x m, all ``m = len(PARAMETER_NAMES)`` camera parameters)
and ``dq/db_j = G_j = (1/V) dq/dp * d(T_j x_j)/db_j`` (2 x 6), and with the joint covariance of the solve
``sigma^2 {S^+ ; -S^+ Y_j ; V_i^-1 delta_ij + Y_i^T S^+ Y_j}``

.. math::

    \operatorname{Var}(q) = J \Sigma J^T
       = \sigma^2 \Big( Z S^+ Z^T + \sum_j G_j V_j^{-1} G_j^T \Big),\qquad
    Z = J_a - \sum_j G_j Y_j^T

(expand ``J Sigma J^T`` with ``J = [J_a, G_1, ..., G_V]``: the cross terms
``-J_a S^+ Y_j G_j^T`` and the pose-pose terms ``G_i Y_i^T S^+ Y_j G_j^T``
complete the square). ``S^+`` is the (pseudo-)inverse of the Schur
complement of the poses, ``V_j^{-1}`` the inverse pose block and
``Y_j = W_j V_j^{-1}``, all from ``Calibration.meta["joint"]``.

See ``docs/judging.md``.
"""

from __future__ import annotations

import math

import numpy as np

from ._arrays import as_count, as_points, median
from .calibration import MODEL_PARAMETERS, PARAMETER_NAMES, Calibration, require_calibration
from ._flags import as_flag
from .errors import InvalidInputError
from .geometry import project_camera_points, project_points, rodrigues, unproject_points


def _einsum(subscripts, *operands):
    """``np.einsum`` with contraction-order optimisation (BLAS where it can)."""
    return np.einsum(subscripts, *operands, optimize=True)

__all__ = [
    "projection_uncertainty", "joint_blocks", "recalibrate", "calibration_options", "grid_points",
    "worst_direction", "covered_polygon", "inside_polygon", "polygon_area", "uncertainty_summary",
    "board_distances", "median_board_distance", "monte_carlo_projection", "joint_covariance", "projection_jacobian",
]


# --------------------------------------------------------------------------
# the solve's options and joint covariance
# --------------------------------------------------------------------------

def _views(cal: Calibration):
    obj = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in (cal.object_points or [])]
    img = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in (cal.image_points or [])]
    return obj, img


def _aspect_ratio(cal: Calibration):
    """``fx / fy`` when the aspect ratio was held, else None."""
    opts = (cal.meta or {}).get("options") or {}
    tie = opts.get("fix_aspect_ratio")
    if tie is None or tie is False:
        return None
    return float(cal.K[0, 0] / cal.K[1, 1])


def calibration_options(cal: Calibration) -> dict:
    """The keyword arguments of :func:`camcal.calibrate` that reproduce
    ``cal``'s model and held parameters (``model``, ``fix``,
    ``estimate_skew``, ``fix_aspect_ratio``)."""
    ratio = _aspect_ratio(cal)
    opts = (cal.meta or {}).get("options") or {}
    return {
        "model": cal.model,
        # (only the model's own: files from before calibrate refused other names may hold them)
        "fix": {k: v for k, v in cal.fixed.items() if k in ("fx", "fy", "cx", "cy", "skew")
                + tuple(MODEL_PARAMETERS.get(cal.model, ()))} or None,
        "estimate_skew": "skew" in (cal.free_parameters or []) or bool(opts.get("estimate_skew")),
        "fix_aspect_ratio": ratio if ratio is not None else False,
    }


def recalibrate(cal: Calibration, object_points=None, image_points=None, **overrides) -> Calibration:
    """Re-runs :func:`camcal.calibrate` on ``cal``'s data (or the given
    points) with its model and held parameters, started at its camera
    (``intrinsics_guess=cal.K, dist_guess=cal.dist``): at the optimum it
    converges at once and returns the full result (joint covariance
    included). ``overrides`` replace calibrate's keyword arguments."""
    from .calib import calibrate

    obj, img = _views(cal)
    obj = obj if object_points is None else object_points
    img = img if image_points is None else image_points
    if not obj:
        raise InvalidInputError("this calibration holds no correspondences (object/image points); "
                                "it cannot be re-solved (was it loaded from an OpenCV/ROS file?)")
    kw = calibration_options(cal)
    kw.update(intrinsics_guess=np.asarray(cal.K, dtype=float), dist_guess=np.asarray(cal.dist, dtype=float))
    kw.update(overrides)
    return calibrate(obj, img, tuple(cal.image_size), **kw)


def joint_blocks(cal: Calibration) -> dict:
    """The unscaled joint-covariance blocks of a calibration as arrays:
    ``schur_inverse`` (m, m), ``pose_inverse`` (V, 6, 6), ``coupling``
    (V, m, 6) (``m = len(PARAMETER_NAMES)``). When ``cal.meta["joint"]`` is missing or does not match the
    views (e.g. a file written by another tool), they are recomputed with
    :func:`recalibrate` and stored back into ``cal.meta["joint"]`` (and a
    missing ``cal.sigma`` becomes the re-solve's)."""
    n_views = len(np.asarray(cal.rvecs).reshape(-1, 3))
    joint = (cal.meta or {}).get("joint") or {}
    try:
        S = np.asarray(joint["schur_inverse"], dtype=np.float64)
        S = S.reshape(S.shape[-1], S.shape[-1])
        Vi = np.asarray(joint["pose_inverse"], dtype=np.float64).reshape(-1, 6, 6)
        Y = np.asarray(joint["coupling"], dtype=np.float64).reshape(-1, S.shape[0], 6)
        if len(Vi) != n_views or len(Y) != n_views or n_views == 0:
            raise ValueError
    except (KeyError, TypeError, ValueError):
        if n_views == 0:
            raise InvalidInputError("this calibration holds no board poses, so its projection uncertainty is "
                                    "unknown (it was loaded from a format that stores only the camera model)") from None
        fresh = recalibrate(cal)
        if not math.isfinite(float(cal.sigma)):
            # A file that stores poses and corners but no noise estimate
            # (OpenCV's YAML): the re-solve's, as camcal would have reported.
            cal.sigma = float(fresh.sigma)
        S = np.asarray(fresh.meta["joint"]["schur_inverse"], dtype=np.float64)
        Vi = np.asarray(fresh.meta["joint"]["pose_inverse"], dtype=np.float64)
        Y = np.asarray(fresh.meta["joint"]["coupling"], dtype=np.float64)
        if cal.meta is None:
            cal.meta = {}
        cal.meta["joint"] = {"schur_inverse": S, "pose_inverse": Vi, "coupling": Y}
    return {"schur_inverse": S, "pose_inverse": Vi, "coupling": Y}


# --------------------------------------------------------------------------
# grids and areas
# --------------------------------------------------------------------------

#: The finest ``grid`` a map takes a side (a million points at most).
MAX_GRID = 1000


def grid_points(image_size, grid=(40, 30)):
    """An evenly spaced grid over the image, pixel centres ``0 .. w-1``:
    returns ``(u (nx,), v (ny,), points (ny * nx, 2))``, row-major (``u``
    fastest), so ``values.reshape(ny, nx)`` is a map."""
    w, h = (float(x) for x in image_size)
    try:
        nx, ny = (as_count(g, "grid", 2, MAX_GRID) for g in grid)
    except (TypeError, ValueError, InvalidInputError):
        raise InvalidInputError(f"grid must be (columns, rows), whole numbers from 2 to {MAX_GRID}, "
                                f"got {grid!r}") from None
    u = np.linspace(0.0, w - 1.0, nx)
    v = np.linspace(0.0, h - 1.0, ny)
    uu, vv = np.meshgrid(u, v)
    return u, v, np.column_stack([uu.ravel(), vv.ravel()])


def covered_polygon(points, directions: int = 720) -> np.ndarray:
    """The convex hull of 2-D points as a counter-clockwise polygon
    (vertices (k, 2)): the points that are extreme along ``directions``
    evenly spaced directions (every hull vertex whose exterior angle
    exceeds ``2 pi / directions``; vectorised, no loop over points)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) < 3:
        return p.copy()
    # Akl-Toussaint: points strictly inside the octagon of the extremes in
    # 8 directions are not on the hull; drop them before the full search.
    ang8 = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    octagon = p[_distinct(np.argmax(p @ np.column_stack([np.cos(ang8), np.sin(ang8)]).T, axis=0))]
    if len(octagon) >= 3:
        c8 = octagon.mean(axis=0)
        octagon = octagon[np.argsort(np.arctan2(octagon[:, 1] - c8[1], octagon[:, 0] - c8[0]))]
        e = np.roll(octagon, -1, axis=0) - octagon
        cross = e[None, :, 0] * (p[:, None, 1] - octagon[None, :, 1]) - e[None, :, 1] * (p[:, None, 0] - octagon[None, :, 0])
        scale = np.max(np.abs(p)) + 1.0
        p = p[~np.all(cross > 1e-9 * scale * scale, axis=1)]
    ang = np.linspace(0.0, 2 * np.pi, int(directions), endpoint=False)
    n = np.column_stack([np.cos(ang), np.sin(ang)])
    idx = _distinct(np.argmax(p @ n.T, axis=0))
    verts = p[idx]
    c = verts.mean(axis=0)
    order = np.argsort(np.arctan2(verts[:, 1] - c[1], verts[:, 0] - c[0]))
    return verts[order]


def _distinct(indices) -> np.ndarray:
    """The distinct non-negative ints of ``indices``, ascending (as
    ``np.unique``, which imports ``numpy.ma`` on first use)."""
    return np.flatnonzero(np.bincount(indices))


def polygon_area(poly) -> float:
    """Area of a simple polygon (shoelace)."""
    p = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
    if len(p) < 3:
        return 0.0
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def inside_polygon(points, poly) -> np.ndarray:
    """Which points lie inside (or on) a convex counter-clockwise polygon."""
    q = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    p = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
    if len(p) < 3:
        return np.zeros(len(q), dtype=bool)
    a = p
    b = np.roll(p, -1, axis=0)
    e = b - a
    cross = e[None, :, 0] * (q[:, None, 1] - a[None, :, 1]) - e[None, :, 1] * (q[:, None, 0] - a[None, :, 0])
    scale = np.max(np.abs(p)) + 1.0
    return np.all(cross >= -1e-9 * scale * scale, axis=1)


def worst_direction(cov) -> np.ndarray:
    """``sqrt`` of the largest eigenvalue of each 2 x 2 covariance (n, 2, 2):
    the 1-sigma uncertainty in the worst direction."""
    c = np.asarray(cov, dtype=np.float64)
    a, b, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 1]
    lam = 0.5 * (a + d) + np.sqrt(np.maximum(0.25 * (a - d) ** 2 + b * b, 0.0))
    return np.sqrt(np.maximum(lam, 0.0))


def board_distances(cal: Calibration) -> np.ndarray:
    r"""Per view, the distance from the camera to the centre of the observed
    corners, :math:`\lVert R \bar X + t \rVert` (in the board's unit): the
    distance the CLI, the report and the uncertainty quote. Without the
    corners (a file that holds only poses), :math:`\lVert t \rVert`, the
    distance to the board's origin corner."""
    obj, _ = _views(cal)
    rv = np.asarray(cal.rvecs, dtype=np.float64).reshape(-1, 3)
    tv = np.asarray(cal.tvecs, dtype=np.float64).reshape(-1, 3)
    if len(obj) != len(rv):
        return np.linalg.norm(tv, axis=1)
    if len(rv) == 0:
        return np.zeros(0)
    R = rodrigues(rv).reshape(-1, 3, 3)
    centres = np.array([o.mean(axis=0) for o in obj])
    return np.linalg.norm(_einsum("vab,vb->va", R, centres) + tv, axis=1)


def format_distances(distances) -> list[str]:
    """The distances as a column: the same number of decimals for all, so
    that the largest has 4 significant digits (``622.8``, ``99.0``)."""
    d = np.asarray(distances, dtype=np.float64)
    top = float(np.max(d[np.isfinite(d)], initial=0.0))
    decimals = min(6, max(0, 3 - math.floor(math.log10(top)))) if top > 0 else 1
    return [f"{v:.{decimals}f}" for v in d]


def median_board_distance(cal: Calibration) -> float:
    """Median of :func:`board_distances` over the views (NaN without views)."""
    d = board_distances(cal)
    return median(d)


# --------------------------------------------------------------------------
# the propagation
# --------------------------------------------------------------------------

def _pixels(cal, points, grid):
    require_calibration(cal)
    if points is None:
        u, v, pts = grid_points(cal.image_size, grid)
        return pts, (len(v), len(u))
    return as_points(points, 2, "points"), None


def checked_distance(distance) -> float | None:
    """``distance`` as a positive float, or None for infinity (None, inf, or beyond :data:`FAR`);
    anything else is an InvalidInputError naming it."""
    if distance is None:
        return None
    try:
        d = float(distance)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(f"distance must be a number (or None for infinity), got {distance!r}") from None
    if math.isnan(d):
        raise InvalidInputError("distance is NaN; pass a positive distance, or None (or inf) for infinity")
    if not d > 0:
        raise InvalidInputError(f"distance must be positive (or None or inf for infinity), got {distance}")
    return None if d > FAR else d


#: Distances beyond this are infinity: the pose's share of the uncertainty
#: falls as 1/distance, so it is nothing in double precision there, and
#: the propagation's squares would overflow.
FAR = 1e100


def _geometry(cal: Calibration, pts, distance):
    """The pieces both propagations share: ``valid`` (n,), ``Ja`` (n, 2,
    m, with the aspect-ratio tie folded in), ``Jp`` (n, 2, 3) = dq/dp, the
    points ``p`` (n, 3) (directions at infinity), ``finite``, and per view
    ``R`` (V, 3, 3), ``dR`` (V, 3, 3, 3) [view, m, row, col], ``t`` (V, 3)."""
    K = np.asarray(cal.K, dtype=np.float64)
    dist = np.asarray(cal.dist, dtype=np.float64)
    rv = np.asarray(cal.rvecs, dtype=np.float64).reshape(-1, 3)
    tv = np.asarray(cal.tvecs, dtype=np.float64).reshape(-1, 3)
    n_views = len(rv)
    rays = unproject_points(pts, K, dist, model=cal.model, normalize=True)
    valid = np.all(np.isfinite(rays), axis=1)
    rays = np.where(valid[:, None], rays, np.array([0.0, 0.0, 1.0]))
    v = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    d = checked_distance(distance)
    finite = d is not None
    p = d * v if finite else v
    _, Ja, Jp = project_camera_points(p, K, dist, model=cal.model, jacobian=True)
    R, dR = rodrigues(rv, jacobian=True)
    R = np.asarray(R).reshape(n_views, 3, 3)
    dR = np.asarray(dR).reshape(n_views, 3, 3, 3)
    ratio = _aspect_ratio(cal)
    if ratio is not None:  # fx = ratio * fy: the fy column carries the tie
        Ja = Ja.copy()
        Ja[:, :, 1] += ratio * Ja[:, :, 0]
        Ja[:, :, 0] = 0.0
    return valid, Ja, Jp, p, finite, R, dR, tv


def _prepare(cal: Calibration, pts, distance):
    """Camera-frame points, their board-frame coordinates in every view and
    the Jacobians of the mean-frame projection: returns ``(valid, Ja, G)``
    with ``Ja`` (n, 2, m) and ``G`` (V, n, 2, 6)."""
    valid, Ja, Jp, p, finite, R, dR, tv = _geometry(cal, pts, distance)
    n_views, n = len(R), len(p)
    # x_j = R^T (p - t) (directions at infinity: R^T v), as (p - t) @ R
    X = np.matmul(p[None, :, :] - tv[:, None, :] if finite else p[None, :, :], R)
    # A[v, n, m, a] = d(R x)_a / dr_m = sum_b dR[v, m, a, b] x_b
    A = np.matmul(X, dR.reshape(n_views, 9, 3).transpose(0, 2, 1)).reshape(n_views, n, 3, 3)
    Jv = Jp / n_views
    G = np.empty((n_views, n, 2, 6))
    G[..., :3] = _einsum("nia,vnma->vnim", Jv, A)
    G[..., 3:] = Jv if finite else 0.0                       # d(R x + t)/dt = I
    return valid, Ja, G


def _pose_tensors(R, dR, tv, finite):
    """``P`` (V, 3, 6, 4) with ``d(R_j x_j + t_j)/db_j = P_j . (p, 1)`` (at
    infinity ``(v, 0)``): every entry of the per-view pose derivative is
    affine in the point, because ``x_j = R_j^T (p - t_j)``; so
    ``d(R x)_a/dr_m = sum_c Q[m, a, c] (p - t)_c`` with ``Q_m = dR_m R^T``."""
    n_views = len(R)
    Q = np.matmul(dR, np.swapaxes(R, 1, 2)[:, None])          # [v, m, a, c] = (dR_m R^T)[a, c]
    P = np.zeros((n_views, 3, 6, 4))
    P[:, :, :3, :3] = np.transpose(Q, (0, 2, 1, 3))           # [v, a, m, c]
    if finite:
        P[:, :, :3, 3] = -np.einsum("vmac,vc->vam", Q, tv)
        P[:, np.arange(3), 3 + np.arange(3), 3] = 1.0          # d t / d t = I, times the 1 of (p, 1)
    return P


#: Pixels evaluated at a time by :func:`_covariances` (its intermediate
#: arrays take about 1.2 kB a pixel).
CHUNK = 20_000


def _covariances(cal: Calibration, pts, distance):
    """The 2 x 2 projection covariances (n, 2, 2) of ``pts``, :data:`CHUNK`
    pixels at a time (the output, 32 bytes a pixel, is all that grows with
    their number)."""
    if len(pts) <= CHUNK:
        return _chunk_covariances(cal, pts, distance)
    return np.concatenate([_chunk_covariances(cal, pts[i:i + CHUNK], distance)
                           for i in range(0, len(pts), CHUNK)])


def _chunk_covariances(cal: Calibration, pts, distance):
    """The 2 x 2 projection covariances (n, 2, 2) of ``pts``.

    ``G_j = Jp/V . D_j`` with ``D_j = P_j . p~`` affine in the homogeneous
    point ``p~``, so the sums over the views collapse into small tensors
    computed once (``H``: (3, 4, m), ``W``: (3, 4, 3, 4)) and the work per
    pixel does not grow with the number of views:

    ``sum_j G_j Y_j^T = Jp/V . (p~ . H)`` and
    ``sum_j G_j V_j^-1 G_j^T = Jp/V . M . (Jp/V)^T``, ``M = p~ . W . p~``
    (the same quantities as the direct sums of :func:`_prepare`'s ``G``, to
    rounding)."""
    if len(np.asarray(cal.rvecs).reshape(-1, 3)) == 0:
        raise InvalidInputError("this calibration holds no board poses, so its projection uncertainty is "
                                "unknown (it was loaded from a format that stores only the camera model)")
    blocks = joint_blocks(cal)
    sigma = float(cal.sigma)  # after joint_blocks (which may re-solve a file's data)
    S, Vi, Y = blocks["schur_inverse"], blocks["pose_inverse"], blocks["coupling"]
    valid, Ja, Jp, p, finite, R, dR, tv = _geometry(cal, pts, distance)
    n_views = len(R)
    P = _pose_tensors(R, dR, tv, finite)
    pt = np.concatenate([p, np.full((len(p), 1), 1.0 if finite else 0.0)], axis=1)   # (n, 4)
    Jv = Jp / n_views
    H = np.einsum("vakc,vdk->acd", P, Y, optimize=True)                    # sum_j P_j Y_j^T
    Z = Ja - np.matmul(Jv, np.einsum("nc,acd->nad", pt, H, optimize=True))  # J_a - sum_j G_j Y_j^T
    cov = np.matmul(np.matmul(Z, S), np.swapaxes(Z, 1, 2))                  # Z S^+ Z^T
    W = np.einsum("vakc,vkl,vbld->acbd", P, Vi, P, optimize=True)          # sum_j P_j V_j^-1 P_j^T
    M = np.einsum("nc,acbd,nd->nab", pt, W, pt, optimize=True)             # (n, 3, 3)
    cov += np.matmul(np.matmul(Jv, M), np.swapaxes(Jv, 1, 2))               # + sum_j G_j V_j^-1 G_j^T
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    cov = cov * sigma * sigma if math.isfinite(sigma) else np.full_like(cov, np.inf)
    cov[~valid] = np.nan
    return cov


def joint_covariance(calibration: Calibration) -> np.ndarray:
    """The full joint covariance of ``[camera (m), pose_1 (6), ..., pose_V
    (6)]`` (camera in ``PARAMETER_NAMES`` order, ``m = len(PARAMETER_NAMES)``;
    poses ``(rvec, tvec)``), scaled by ``sigma^2``: blocks ``S^+``,
    ``-S^+ Y_j``, ``V_i^-1 delta_ij + Y_i^T S^+ Y_j``. Size ``m + 6V``;
    fine for the tens of views of a calibration."""
    b = joint_blocks(calibration)
    S, Vi, Y = b["schur_inverse"], b["pose_inverse"], b["coupling"]
    n, m = len(Vi), S.shape[0]
    C = np.zeros((m + 6 * n, m + 6 * n))
    C[:m, :m] = S
    cross = -_einsum("ab,vbk->vak", S, Y)                       # (V, m, 6)
    C[:m, m:] = np.transpose(cross, (1, 0, 2)).reshape(m, 6 * n)
    C[m:, :m] = C[:m, m:].T
    pp = _einsum("iak,ab,jbl->ikjl", Y, S, Y).reshape(6 * n, 6 * n)
    idx = np.arange(n)
    blocks = pp.reshape(n, 6, n, 6)
    blocks[idx, :, idx, :] += Vi
    C[m:, m:] = blocks.reshape(6 * n, 6 * n)
    s = float(calibration.sigma)
    return C * s * s if math.isfinite(s) else np.full_like(C, np.inf)


def projection_jacobian(calibration: Calibration, points, *, distance=None):
    """``(valid (n,), J (n, 2, m + 6V))``: the derivative of the
    mean-frame projection ``q'`` of each pixel's point with respect to
    ``[camera, pose_1, ..., pose_V]`` (the ``J`` of ``Var(q) = J Sigma
    J^T`` with :func:`joint_covariance`)."""
    pts, _ = _pixels(calibration, points, (40, 30))
    valid, Ja, G = _prepare(calibration, pts, distance)
    n_views = G.shape[0]
    J = np.concatenate([Ja, np.transpose(G, (1, 2, 0, 3)).reshape(len(pts), 2, 6 * n_views)], axis=2)
    return valid, J


def projection_uncertainty(calibration: Calibration, points=None, *, distance=None, grid=(40, 30),
                           full: bool = False):
    r"""The 1-sigma uncertainty of projecting a point, in pixels, in the
    worst direction (``sqrt`` of the largest eigenvalue of its 2 x 2
    covariance), mrcal's definition: the boards are the reference and the
    camera frame is the mean of the frames the views predict, so the
    uncertainty of the estimated camera pose is included.

    .. math::

        \mathrm{Var}(q) = J\, \Sigma\, J^T,\qquad
        \text{uncertainty} = \sqrt{\lambda_{max}(\mathrm{Var}(q))}

    with :math:`\Sigma` the joint covariance of the camera and all poses
    (:func:`joint_covariance`, :math:`\sigma^2` times the inverse of the
    normal matrix) and :math:`J` the derivative of the point's projection
    :math:`q` through the mean camera frame (:func:`projection_jacobian`;
    ``docs/judging.md`` §1).

    Parameters
    ----------
    calibration : Calibration
        Needs the poses and correspondences (any camcal calibration; a file
        without ``meta["joint"]`` is re-solved once at its optimum).
    points : (n, 2) array, optional
        Pixels at which to evaluate. ``None``: a ``grid`` over the image.
    distance : float, optional
        Distance of the observed point from the camera, in the board's
        unit; ``None`` means infinity (direction only), as do ``inf`` and
        distances beyond :data:`FAR` (1e100).
    grid : (columns, rows)
        Grid size for ``points=None`` (see :func:`grid_points`), 2 to
        :data:`MAX_GRID` (1000) a side; for a denser map pass ``points``
        (evaluated 20 000 at a time: memory beyond the output does not grow
        with their number).
    full : bool
        Also return the 2 x 2 covariances.

    Returns
    -------
    (n,) ndarray, or (rows, columns) map for ``points=None``; with
    ``full=True`` a tuple ``(std, cov)``, cov (n, 2, 2) or (rows, cols, 2, 2).
    NaN where the pixel is outside the model's valid region.

    Examples
    --------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)   # exact corners + 0.2 px noise
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> unc = camcal.projection_uncertainty(cal)
    >>> unc.shape                                                # (rows, cols)
    (30, 40)
    >>> camcal.projection_uncertainty(cal, [[640, 480]], distance=1.0).round(2)
    array([0.2])
    """
    full = as_flag(full, "full")
    pts, shape = _pixels(calibration, points, grid)
    cov = _covariances(calibration, pts, distance)
    std = worst_direction(cov)
    if shape is not None:
        std = std.reshape(shape)
        cov = cov.reshape(shape + (2, 2))
    return (std, cov) if full else std


def uncertainty_summary(calibration: Calibration, *, distance=None, grid=(40, 30)) -> dict:
    """Worst and median projection uncertainty inside the area the corners
    covered (the convex hull of all corners): ``{"worst", "median",
    "distance", "covered_fraction", "map", "inside", "u", "v"}``."""
    u, v, pts = grid_points(calibration.image_size, grid)
    std = projection_uncertainty(calibration, pts, distance=distance)
    _, img = _views(calibration)
    corners = np.concatenate(img) if img else np.zeros((0, 2))
    poly = covered_polygon(corners)
    inside = inside_polygon(pts, poly) & np.isfinite(std)
    w, h = calibration.image_size
    sel = std[inside] if inside.any() else std[np.isfinite(std)]
    return {
        "worst": float(np.max(sel)) if sel.size else math.nan,
        "median": median(sel),
        "distance": None if distance is None else float(distance),
        "covered_fraction": polygon_area(poly) / float(w * h),
        "map": std.reshape(len(v), len(u)),
        "inside": inside.reshape(len(v), len(u)),
        "u": u,
        "v": v,
        "polygon": poly,
    }


# --------------------------------------------------------------------------
# Monte Carlo check
# --------------------------------------------------------------------------

def monte_carlo_projection(calibration: Calibration, points, *, distance=None, trials=100, seed=0,
                           sigma=None) -> np.ndarray:
    """Empirical projections of the same world points through re-solved
    calibrations: the observations are re-noised around the fitted
    projections (Gaussian, ``sigma`` default ``calibration.sigma``), the
    problem re-solved, and each pixel's point ``p`` (as in
    :func:`projection_uncertainty`) is carried through the *same*
    mean-frame construction: ``q' = project((1/V) sum_i T'_i T_i^-1 p)``.
    Returns ``(trials, n, 2)`` pixels (re-solves that fail are skipped, up
    to 10 % of the trials)."""
    cal = calibration
    pts, _ = _pixels(cal, points, (40, 30))
    sigma = float(cal.sigma if sigma is None else sigma)
    obj, _ = _views(cal)
    K, dist = np.asarray(cal.K, dtype=float), np.asarray(cal.dist, dtype=float)
    rv = np.asarray(cal.rvecs, dtype=float).reshape(-1, 3)
    tv = np.asarray(cal.tvecs, dtype=float).reshape(-1, 3)
    fitted = [project_points(o, r, t, K, dist, model=cal.model) for o, r, t in zip(obj, rv, tv)]
    rays = unproject_points(pts, K, dist, model=cal.model, normalize=True)
    v = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    finite = distance is not None and math.isfinite(float(distance))
    p = float(distance) * v if finite else v
    R = rodrigues(rv).reshape(-1, 3, 3)
    X = _einsum("vba,vnb->vna", R, p[None] - tv[:, None]) if finite else _einsum("vba,nb->vna", R, p)
    from .errors import CamcalError

    rng = np.random.default_rng(seed)
    out = []
    failed = 0
    for _ in range(int(trials)):  # a loop over re-solves
        noisy = [f + sigma * rng.standard_normal(f.shape) for f in fitted]
        try:
            c = recalibrate(cal, obj, noisy)
        except CamcalError:  # e.g. a point outside a rich model's valid region
            failed += 1
            if failed > 0.1 * int(trials):
                raise
            continue
        R2 = rodrigues(np.asarray(c.rvecs).reshape(-1, 3)).reshape(-1, 3, 3)
        q = _einsum("vab,vnb->vna", R2, X)
        if finite:
            q = q + np.asarray(c.tvecs).reshape(-1, 3)[:, None, :]
        out.append(project_camera_points(q.mean(axis=0), c.K, c.dist, model=c.model))
    return np.asarray(out)


def _check_names():  # the 19-vector layout this module assumes
    assert PARAMETER_NAMES[:2] == ("fx", "fy")


_check_names()
