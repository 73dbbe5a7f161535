r"""Cross-validation: do two calibrations of the same camera agree as well as
their uncertainties say they should?

:func:`compare` follows mrcal's projection difference. Two solutions put
the camera frame at slightly different orientations (each is tied to its
own boards), and a small common rotation is not a difference of the
lens model. So a rotation ``R`` is fitted first, minimising over the area
the corners covered

.. math:: \sum_q \| \pi_B(R\, v_A(q)) - q \|^2,\qquad v_A(q) = \pi_A^{-1}(q)

(directions, i.e. points at infinity), and then
``diff(q) = |pi_B(R v_A(q)) - q|`` over the whole image. The difference
expected from noise alone is ``expected(q) = sqrt(tr(C_A(q) + C_B(q)))``,
the RMS length of the difference of two independent projections with the
2 x 2 covariances of :func:`camcal.projection_uncertainty`, after the same
rotation fit is applied to the noise (the linearised projection ``J_c(q)``
of each calibration loses its least-squares rotational part over the fit
area, ``N_c = J_c - J_w (J_w^T J_w)^-1 sum J_w^T J_c``, and
``C_c = N_c Sigma_c N_c^T``; without it the rotational uncertainty of the
camera frame, which the fit removes, would inflate the expectation). Their ratio,
inside the covered area, is the verdict: near or below 1 the two agree;
much above it the model is too simple for the lens or the data are
inconsistent.

:func:`cross_validate` splits the views of one data set into two
interleaved halves, calibrates each and compares them.
:func:`residual_structure` tests the residuals of one solution for
structure (binned means against their noise expectation).
"""

from __future__ import annotations

import math

import numpy as np

from ._arrays import median
from .calibration import Calibration, require_calibration
from .errors import InvalidInputError
from .geometry import project_camera_points, unproject_points
from .uncertainty import (checked_distance, covered_polygon, grid_points, inside_polygon, joint_covariance,
                          projection_jacobian)

__all__ = ["compare", "cross_validate", "residual_structure", "fit_rotation", "CONSISTENT_RATIO", "STRUCTURE_RATIO",
           "structure_limit"]

#: A median ratio of difference to expected difference above this is
#: reported as a model error / inconsistent data. The ratio of two
#: consistent calibrations is dominated by a few modes (focal length,
#: distortion), so one comparison scatters widely: over 40 synthetic
#: consistent splits its median was 0.63, its 90th percentile 1.5 and its
#: largest value 2.4.
CONSISTENT_RATIO = 3.0

#: Residual structure (:func:`residual_structure` ratio) above this is a
#: model error (the floor of :func:`structure_limit`).
STRUCTURE_RATIO = 1.25


#: A residual pattern smaller than this (px, RMS of the binned means) is not
#: reported: no use of a calibration notices it, and at that level the
#: detector's sub-pixel biases, not the model, make it.
MISFIT_MIN_PX = 0.01


def misfit(structure: dict) -> bool:
    """Whether a :func:`residual_structure` result shows the model not
    fitting: its ratio above its limit, and its pattern (``rms_px``) at
    least :data:`MISFIT_MIN_PX`."""
    return bool(np.isfinite(structure["ratio"]) and structure["ratio"] > structure.get("limit", np.inf)
                and structure.get("rms_px", 0.0) >= MISFIT_MIN_PX)


#: What a residual pattern beyond the noise can mean.
MISFIT_CAUSES = ("the camera model does not fit the corners to their noise (a lens model too simple, a board that "
                 "is not flat, or biased corners)")


def structure_limit(dof: int) -> float:
    r"""The largest residual-structure ratio noise explains: the chi-square
    test at 0.1 %, :math:`\sqrt{\chi^2_{0.999}(\mathrm{dof}) / \mathrm{dof}}`
    (Wilson-Hilferty's quantile, :func:`_chi2_quantile`), at least
    :data:`STRUCTURE_RATIO`."""
    if dof <= 0:
        return math.nan
    return max(STRUCTURE_RATIO, math.sqrt(_chi2_quantile(dof) / dof))


def _skew(p):
    z = np.zeros(p.shape[:-1])
    return np.stack([np.stack([z, -p[..., 2], p[..., 1]], -1),
                     np.stack([p[..., 2], z, -p[..., 0]], -1),
                     np.stack([-p[..., 1], p[..., 0], z], -1)], -2)


def _rotation(w):
    th = float(np.linalg.norm(w))
    W = _skew(np.asarray(w, dtype=float))
    if th < 1e-12:
        return np.eye(3) + W
    return np.eye(3) + math.sin(th) / th * W + (1 - math.cos(th)) / th ** 2 * W @ W


def fit_rotation(rays, target, project, iterations: int = 20) -> np.ndarray:
    """The rotation ``R`` minimising ``sum |project(R rays) - target|^2``
    (Gauss-Newton on ``R <- exp([w]x) R``). ``project(points) -> (uv,
    d_point (n, 2, 3))``."""
    R = np.eye(3)
    for _ in range(int(iterations)):
        p = rays @ R.T
        uv, Jp = project(p)
        e = (uv - target).reshape(-1)
        J = np.einsum("nij,njk->nik", Jp, -_skew(p)).reshape(-1, 3)
        ok = np.isfinite(e) & np.all(np.isfinite(J), axis=1)
        if ok.sum() < 3:
            break
        step = np.linalg.lstsq(J[ok], -e[ok], rcond=None)[0]
        R = _rotation(step) @ R
        if np.linalg.norm(step) < 1e-14:
            break
    return R


def _corners(cal):
    return [np.asarray(p, dtype=float).reshape(-1, 2) for p in (cal.image_points or [])]


#: Two calibrations whose projections differ by at most this many pixels
#: everywhere in the covered area are reported identical, with or without
#: uncertainties (OpenCV / ROS files round the coefficients).
IDENTICAL_PX = 1e-3


def _verdict(ratio: float) -> str:
    """Plain-words verdict of a median ratio (difference / expected).

    ``consistent`` up to :data:`CONSISTENT_RATIO`; between 1 and that
    threshold the wording says the difference exceeds the noise estimate
    but lies within the scatter of one comparison, so the verdict never
    claims "no more than the noise" for a ratio above 1."""
    if not math.isfinite(ratio):
        return "unknown: the uncertainty of one of the calibrations is not defined"
    if ratio <= 1.0:
        return "consistent: the two calibrations differ by no more than their noise explains"
    if ratio <= CONSISTENT_RATIO:
        return (f"consistent within the tolerance: the difference is {ratio:.1f} times what the noise explains, "
                f"within the factor {CONSISTENT_RATIO:g} by which one comparison scatters (look at the maps and "
                "the joint test)")
    return (f"the difference is {ratio:.1f} times larger than the noise explains: the model is too simple or "
            "the data inconsistent")


def _chi2_quantile(k: int, z: float = 3.09) -> float:
    """Upper quantile of chi-square with ``k`` dof (Wilson-Hilferty; z =
    3.09: p = 0.001)."""
    a = 2.0 / (9.0 * k)
    return k * (1.0 - a + z * math.sqrt(a)) ** 3


def _identical(worst: float, also: str = "") -> str:
    """The verdict on projections that differ by at most ``worst`` px
    (within :data:`IDENTICAL_PX`; ``also``: more for the brackets)."""
    by = "less than 1e-6 px" if worst < 1e-6 else f"at most {worst:.2g} px"  # (not rounding's digits)
    return f"identical: the projections differ by {by} (within {IDENTICAL_PX:g} px{'; ' + also if also else ''})"


def _joint_test(d, factors, tol: float = 1e-3):
    """Whitened test of the post-fit difference ``d`` (stacked over the fit
    area) against its noise ``Cov = sum_c L_c L_c^T``: with ``L = U s W^T``
    and the modes ``s > tol * s_max``, ``chi2 = |s^-1 U^T d|^2`` has ``k``
    degrees of freedom under consistency. Returns ``ratio = sqrt(chi2 / k)``
    and its 0.1 % ``limit``."""
    L = np.hstack(factors)
    ok = np.all(np.isfinite(L), axis=1) & np.isfinite(d)
    if ok.sum() < 3:
        return None
    U, s, _ = np.linalg.svd(L[ok], full_matrices=False)
    keep = s > tol * s[0] if s.size and s[0] > 0 else np.zeros(0, dtype=bool)
    k = int(keep.sum())
    if k == 0:
        return None
    z = (U[:, keep].T @ d[ok]) / s[keep]
    return {"ratio": math.sqrt(float(z @ z) / k), "limit": math.sqrt(_chi2_quantile(k) / k), "modes": k}


def compare(cal_a: Calibration, cal_b: Calibration, *, grid=(40, 30), distance=None) -> dict:
    r"""Projection difference of two calibrations against the difference
    their uncertainties explain (mrcal's diff with the rotation fit).

    At each pixel :math:`q` of the grid, with :math:`\pi_A^{-1}` A's unit
    ray (:func:`camcal.unproject_points`) and :math:`\pi_B` B's projection,

    .. math::

        d(q) = \lVert \pi_B(R\, \pi_A^{-1}(q)) - q \rVert, \qquad
        R = \arg\min_R \sum_{q\ \mathrm{covered}} \lVert \pi_B(R\, \pi_A^{-1}(q)) - q \rVert^2,

    the rotation absorbing a turn of the camera frame that the two sets
    cannot tell apart; the expected :math:`d` is that of both
    calibrations' noise (:func:`camcal.projection_uncertainty`) left after
    the same fit, and ``ratio`` is :math:`d` over it.

    Parameters
    ----------
    cal_a, cal_b : Calibration
        Same image size; their poses and corners give the uncertainties
        (without them the expected difference is NaN). A calibration with
        no free parameters and ``sigma == 0`` is exact (the true camera of a
        rendered set, ``camcal demo``'s ``truth.json``): no uncertainty.
    grid : (columns, rows)
    distance : float, optional
        Distance for the uncertainty (``None``: infinity, as the diff).

    Returns
    -------
    dict with ``diff``, ``expected``, ``ratio`` (rows, cols maps, px),
    ``inside`` (the covered-area mask), ``u``, ``v``, ``rotation`` (3 x 3,
    A's camera frame to B's), ``rotation_deg``, ``median_diff``,
    ``worst_diff``, ``median_expected``, ``median_ratio``, ``worst_ratio``
    (inside the covered area), ``joint_ratio``, ``joint_limit`` and
    ``joint_modes`` (the whitened test below), ``structure`` (the larger
    :func:`residual_structure` ratio of the two, when they hold residuals),
    ``noise_known`` (whether both hold the uncertainty: a ROS file, or an
    OpenCV file without poses, corners and the board's size, carries none;
    an OpenCV file with them, as ``camcal calibrate`` writes it, gets it by
    re-solving; then the difference is still given, the ratios are NaN, and
    the two count as consistent only when their projections are identical
    to :data:`IDENTICAL_PX`), ``consistent`` (bool) and ``verdict`` (plain
    words). A ratio above
    :data:`CONSISTENT_RATIO`; a joint test above its limit (the post-fit
    difference over the covered area whitened by its full covariance,
    ``sqrt(chi2 / k)`` over the ``k`` noise modes, against the 0.1 %
    chi-square quantile: one number per comparison, which does not scatter
    with the few dominant modes the way the per-pixel ratio does); or a
    residual structure above its limit (:func:`structure_limit`: each
    solve's sigma, and so its uncertainty, is inflated by a model error, so
    the ratios alone can miss one) makes the verdict a model error.

    Examples
    --------
    >>> import camcal
    >>> a, b = (camcal.synth.correspondences(10, noise=0.2, seed=s) for s in (1, 2))
    >>> cal_a = camcal.calibrate(a["object_points"], a["image_points"], a["image_size"])
    >>> cal_b = camcal.calibrate(b["object_points"], b["image_points"], b["image_size"])
    >>> camcal.compare(cal_a, cal_b)["verdict"].startswith("consistent")
    True
    """
    require_calibration(cal_a, "cal_a")
    require_calibration(cal_b, "cal_b")
    checked_distance(distance)
    with np.errstate(divide="ignore", invalid="ignore"):  # NaN where a file has no uncertainty
        return _compare(cal_a, cal_b, grid, distance)


def _compare(cal_a, cal_b, grid, distance) -> dict:
    if tuple(cal_a.image_size) != tuple(cal_b.image_size):
        raise InvalidInputError(f"the calibrations have different image sizes ({cal_a.image_size[0]}x"
                                f"{cal_a.image_size[1]} and {cal_b.image_size[0]}x{cal_b.image_size[1]})")
    u, v, pts = grid_points(cal_a.image_size, grid)
    corners = _corners(cal_a) + _corners(cal_b)
    if corners:
        inside = inside_polygon(pts, covered_polygon(np.concatenate(corners)))
    else:
        inside = np.ones(len(pts), dtype=bool)
    rays = unproject_points(pts, cal_a.K, cal_a.dist, model=cal_a.model, normalize=True)
    ok = np.all(np.isfinite(rays), axis=1)
    rays = np.where(ok[:, None], rays, [0.0, 0.0, 1.0])
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)

    def project_b(p):
        uv, _, jp = project_camera_points(p, cal_b.K, cal_b.dist, model=cal_b.model, jacobian=True)
        return uv, jp

    fit = inside & ok
    if fit.sum() < 3:
        fit = ok
    R = fit_rotation(rays[fit], pts[fit], project_b)
    q = project_camera_points(rays @ R.T, cal_b.K, cal_b.dist, model=cal_b.model)
    diff = np.linalg.norm(q - pts, axis=1)
    diff[~ok] = np.nan

    # the rotation fit also absorbs the rotational part of the noise: the
    # expected difference is that of the noise left after the same fit
    p = rays @ R.T
    _, jp = project_b(p)
    jw = np.einsum("nij,njk->nik", jp, -_skew(p))
    jw = np.where(ok[:, None, None], jw, 0.0)
    fw = jw[fit].reshape(-1, 3)
    H = fw.T @ fw

    factors = []  # the noise of the post-fit difference over the fit area, as L with Cov = L L^T
    unknown = []  # which calibrations' noise is unknown (no poses or covariance)

    def cov(c, name):
        if _exact(c):  # a true camera (camcal demo's truth.json)
            factors.append(np.zeros((2 * int(fit.sum()), 1)))
            return np.zeros((len(pts), 2, 2))
        try:
            valid, M = projection_jacobian(c, pts, distance=distance)
            C = joint_covariance(c)
        except InvalidInputError:
            unknown.append(name)
            return np.full((len(pts), 2, 2), np.nan)
        M = np.where(valid[:, None, None], M, 0.0)
        A = np.linalg.solve(H, fw.T @ M[fit].reshape(-1, M.shape[2]))
        N = M - np.einsum("nik,kp->nip", jw, A)
        out = np.einsum("nia,ab,njb->nij", N, C, N)
        out[~valid] = np.nan
        if np.all(np.isfinite(C)):
            w, E = np.linalg.eigh(0.5 * (C + C.T))
            factors.append(N[fit].reshape(-1, N.shape[2]) @ (E * np.sqrt(np.clip(w, 0.0, None))))
        return out

    ca, cb = cov(cal_a, "the first"), cov(cal_b, "the second")
    expected = np.sqrt(np.trace(ca + cb, axis1=1, axis2=2))
    joint = _joint_test((q - pts)[fit].reshape(-1), factors) if len(factors) == 2 else None
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = diff / expected
    sel = inside & np.isfinite(ratio)

    # the projection difference needs no uncertainty: its statistics are
    # over the covered area wherever it is defined
    sel_diff = inside & np.isfinite(diff)

    def stat(f, x, where=None):
        where = sel if where is None else where
        return float(f(x[where])) if where.any() else math.nan

    median_ratio = stat(median, ratio)
    median_diff, worst_diff = stat(median, diff, sel_diff), stat(np.max, diff, sel_diff)
    noise_known = math.isfinite(median_ratio)
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2))))
    shape = (len(v), len(u))
    consistent = bool(math.isfinite(median_ratio) and median_ratio <= CONSISTENT_RATIO)
    verdict = _verdict(median_ratio)
    identical = bool(math.isfinite(worst_diff) and worst_diff <= IDENTICAL_PX)
    both_exact = _exact(cal_a) and _exact(cal_b) and math.isfinite(worst_diff)
    if both_exact:  # two true cameras: no noise at all
        noise_known, consistent = True, identical
        verdict = (_identical(worst_diff, "both exact") if identical else
                   f"the projections differ by a median {median_diff:.3f} px (worst {worst_diff:.3f} px); both "
                   "calibrations are exact (no noise), so the difference is real")
    elif not noise_known and math.isfinite(worst_diff):
        # no covariance (an OpenCV / ROS file): the difference is known, only
        # the noise comparison is not
        if unknown:
            need = (f"the noise comparison needs both calibrations' covariance and board poses, which "
                    f"{' and '.join(unknown)} {'do' if len(unknown) == 2 else 'does'} not hold (camcal "
                    "calibrate's JSON holds them; a ROS file, an OpenCV file without its corners, and files "
                    "converted from them, do not)")
        else:  # both hold them, but their noise is not finite where the difference is (sigma NaN, ...)
            need = "the noise comparison is undefined: the calibrations' noise is not finite where they are compared"
        if identical:
            consistent = True
            verdict = f"{_identical(worst_diff)}; {need}"
        else:
            verdict = (f"the projections differ by a median {median_diff:.3f} px (worst {worst_diff:.3f} px); "
                       f"whether the noise explains that is unknown: {need}")
    if joint is not None and joint["ratio"] > joint["limit"]:
        consistent = False
        if verdict.startswith("consistent"):  # the median is within its tolerance, the joint test is not
            verdict = (f"the difference is beyond what the noise explains: the joint (whitened) test gives "
                       f"{joint['ratio']:.2f}, above its limit {joint['limit']:.2f} (the median difference is "
                       f"{median_ratio:.1f} times the noise): the model is too simple or the data inconsistent")
    # the uncertainties scale with each solve's sigma, which a model error
    # inflates: the structure of the residuals tells a too-simple model apart
    rs = {name: residual_structure(c) for name, c in (("the first", cal_a), ("the second", cal_b))
          if c.residuals is not None and len(c.residuals)}
    bad = [name for name, r in rs.items() if misfit(r)]
    structure = max((r["ratio"] for r in rs.values()), default=math.nan)
    if identical and noise_known and not both_exact:
        verdict = _identical(worst_diff)
        consistent = True
    if bad:
        which = "both calibrations" if len(bad) == 2 else f"{bad[0]} calibration"
        worst = max(rs[name]["ratio"] for name in bad)
        extra = (f"the residuals of {which} have a pattern {'up to ' if len(bad) == 2 else ''}{worst:.1f} "
                 f"times their noise (binned over the image): {MISFIT_CAUSES}")
        if identical:
            # The same camera twice: consistent, whatever either fit's
            # quality; the pattern is still worth saying.
            verdict += f"; note: {extra}"
        else:
            consistent = False
            if verdict.startswith("consistent"):  # the difference's verdict stays; the pattern qualifies it
                verdict = (f"agreement not shown: the difference alone is {verdict}; but {extra}, and a model "
                           "error inflates the noise the difference is measured against")
            else:
                verdict += "; " + extra
    return {
        "diff": diff.reshape(shape),
        "expected": expected.reshape(shape),
        "ratio": ratio.reshape(shape),
        "inside": inside.reshape(shape),
        "u": u,
        "v": v,
        "rotation": R,
        "rotation_deg": angle,
        "median_diff": median_diff,
        "worst_diff": worst_diff,
        "noise_known": noise_known,
        "area": "the corner area" if corners else "the whole image (neither file holds corners)",
        "median_expected": stat(median, expected),
        "median_ratio": median_ratio,
        "worst_ratio": stat(np.max, ratio),
        "structure": structure,
        "joint_ratio": math.nan if joint is None else joint["ratio"],
        "joint_limit": math.nan if joint is None else joint["limit"],
        "joint_modes": 0 if joint is None else joint["modes"],
        "consistent": consistent,
        "verdict": verdict,
    }


def _exact(c) -> bool:
    """A calibration without noise: nothing free and ``sigma == 0`` (the true
    camera of a rendered set)."""
    return not c.free_parameters and float(c.sigma) == 0.0


def cross_validate(object_points, image_points, image_size, *, grid=(40, 30), **calibrate_kwargs) -> dict:
    r"""Splits the views in two interleaved halves (0, 2, 4, ... and 1, 3,
    5, ...), calibrates each with ``calibrate_kwargs`` and compares them
    (:func:`compare`): over the image, after fitting a common rotation
    :math:`R`,

    .. math::

        \mathrm{ratio}(p) = \frac{|q_b(R\, \mathrm{ray}_a(p)) - p|}
                                  {\sqrt{\mathrm{tr}(\Sigma_a(p) + \Sigma_b(p))}}

    (the projection difference of the two halves over the difference their
    uncertainties explain; near or below 1 when the model fits, its median
    over the image about 0.7; compare's threshold is 3). Returns compare's
    dict plus ``calibrations`` (the two halves) and ``halves`` (their view
    indices).

    Examples
    --------
    >>> import camcal
    >>> data = camcal.synth.correspondences(12, noise=0.2)
    >>> res = camcal.cross_validate(data["object_points"], data["image_points"], data["image_size"], model="brown5")
    >>> res["consistent"], res["halves"]         # interleaved halves of the views
    (True, ([0, 2, 4, 6, 8, 10], [1, 3, 5, 7, 9, 11]))
    """
    from .calib import _views, calibrate, check_calibrate_kwargs

    check_calibrate_kwargs(calibrate_kwargs, "cross_validate")
    obj, img = _views(object_points, 3, "object_points"), _views(image_points, 2, "image_points")
    if len(obj) != len(img):
        raise InvalidInputError(f"object_points has {len(obj)} views, image_points {len(img)}")
    if len(obj) < 6:
        raise InvalidInputError(f"cross-validation needs at least 6 views (3 per half), got {len(obj)}")
    halves = (list(range(0, len(obj), 2)), list(range(1, len(obj), 2)))
    cals = tuple(calibrate([obj[i] for i in h], [img[i] for i in h], image_size, **calibrate_kwargs) for h in halves)
    res = compare(cals[0], cals[1], grid=grid)
    res["calibrations"] = cals
    res["halves"] = halves
    return res


def _difference_sigma(object_points, residuals) -> float:
    """The corner noise sigma (px) from differences of the residuals of
    neighbouring corners, robust (1.4826 median |d| / sqrt 2 over the
    differences d, of median 0 under noise): a systematic error is smooth over a
    board and cancels in them, the noise does not (``Var(r_i - r_j) = 2
    sigma^2``). Neighbours are the pairs one square apart along either of
    the board's axes, so that the estimate does not depend on which axis
    the pattern names first (the detector's errors of neighbours along a
    row and along a column differ); for points that are not on a planar
    grid, consecutive points of each view (a view on a grid without
    neighbouring corners adds none). NaN without any pair."""
    steps, known = [], {}  # (the views of a whole board share their object points: found once)
    for obj, r in zip(object_points, residuals):
        if len(r) < 2:
            continue
        obj = np.ascontiguousarray(obj, dtype=float).reshape(-1, 3)
        key = obj.tobytes()
        if key not in known:
            known[key] = (_grid_neighbours(obj), _on_a_grid(obj))
        pairs, grid = known[key]
        if pairs is not None:
            steps.append(r[pairs[:, 1]] - r[pairs[:, 0]])
        elif not grid:  # (a view of a board without neighbouring corners adds nothing)
            steps.append(np.diff(r, axis=0))
    steps = np.concatenate(steps).reshape(-1) if steps else np.zeros(0)
    return 1.4826 * median(np.abs(steps)) / math.sqrt(2.0) if steps.size else math.nan


def _grid_cells(obj):
    """The grid cell ``(col, row)`` of each point of a planar board, counted
    in the smallest spacing of the points along x and along y (one square
    where two neighbouring corners are seen), or None when the points are
    not on such a grid. Tolerant to 1e-5 of the board's extent (measured
    object points)."""
    xy = obj[:, :2]
    if len(obj) < 2 or not np.all(np.isfinite(obj)) or np.ptp(obj[:, 2]) > 1e-5 * (np.ptp(xy) or 1.0):
        return None
    cells = []
    for k in range(2):
        values = np.sort(xy[:, k])  # (np.unique loads numpy.ma: 8 ms of the command)
        gaps = np.diff(values)
        gaps = gaps[gaps > 1e-5 * (np.ptp(values) or 1.0)]
        step = float(gaps.min()) if gaps.size else 1.0
        cell = np.rint((xy[:, k] - values[0]) / step)
        if np.max(np.abs((xy[:, k] - values[0]) / step - cell)) > 1e-3:
            return None  # not on a grid
        cells.append(cell.astype(np.int64))
    return cells


def _on_a_grid(obj) -> bool:
    return _grid_cells(obj) is not None


def _grid_neighbours(obj):
    """Index pairs ``(i, j)`` of the points of a planar board one grid step
    apart (:func:`_grid_cells`) along its x or its y axis, or None when the
    points are not on such a grid (or none are neighbours)."""
    cells = _grid_cells(obj)
    if cells is None:
        return None
    key = cells[0] * (int(cells[1].max()) + 2) + cells[1]  # unique per cell
    order = np.argsort(key)
    pairs = []
    for offset in (int(cells[1].max()) + 2, 1):  # the next column, the next row
        at = np.searchsorted(key[order], key + offset)
        found = (at < len(key)) & (key[order][np.minimum(at, len(key) - 1)] == key + offset)
        pairs.append(np.c_[np.nonzero(found)[0], order[at[found]]])
    pairs = np.concatenate(pairs)
    return pairs if len(pairs) else None


def residual_structure(cal: Calibration, cells=(8, 6), min_count: int = 5) -> dict:
    """Structure in the residuals: the image is cut into ``cells``; in each
    cell with at least ``min_count`` corners the mean residual vector
    ``m_c`` over its ``n_c`` corners is compared with its noise
    expectation, ``n_c |m_c|^2 / sigma^2 ~ chi2(2)``. Returns ``{"ratio":
    sqrt(chi2 / dof), "mean": (rows, cols, 2) map, "count", "sigma"}``;
    ``ratio`` is about 1 (a little less, the fit absorbs some noise) for
    residuals that are noise, and grows where a too-simple model leaves a
    systematic error."""
    img = _corners(cal)
    res = [np.asarray(r, dtype=float).reshape(-1, 2) for r in (cal.residuals or [])]
    nx, ny = (int(c) for c in cells)
    if not img or not res:
        return {"ratio": math.nan, "mean": np.full((ny, nx, 2), np.nan), "count": np.zeros((ny, nx)),
                "sigma": math.nan}
    p, r = np.concatenate(img), np.concatenate(res)
    w, h = cal.image_size
    ix = np.clip((p[:, 0] + 0.5) / w * nx, 0, nx - 1).astype(int)
    iy = np.clip((p[:, 1] + 0.5) / h * ny, 0, ny - 1).astype(int)
    cell = iy * nx + ix
    count = np.bincount(cell, minlength=nx * ny).astype(float)
    sums = np.stack([np.bincount(cell, weights=r[:, k], minlength=nx * ny) for k in range(2)], -1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = sums / count[:, None]
    sigma = _difference_sigma(cal.object_points or [], res)
    if not sigma > 0:
        sigma = float(np.std(r)) or 1e-12
    use = count >= min_count
    chi2 = float(np.sum(count[use] * np.sum(mean[use] ** 2, axis=1))) / max(sigma * sigma, 1e-300)
    dof = 2 * int(np.count_nonzero(use))
    return {
        "ratio": math.sqrt(chi2 / dof) if dof else math.nan,
        "limit": structure_limit(dof),
        "mean": mean.reshape(ny, nx, 2),
        "count": count.reshape(ny, nx),
        "sigma": sigma,
        "rms_px": float(np.sqrt(np.mean(np.sum(mean[use] ** 2, axis=1)))) if use.any() else 0.0,
    }
