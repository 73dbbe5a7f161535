r"""Outlier rejection: corners whose residuals are far outside the noise.

The rule (``docs/judging.md``): with the current solution, every corner's
residual ``r = observed - projected`` is compared with a robust estimate of
the noise, ``sigma_robust = 1.4826 * MAD`` of the residual coordinates of
the current inliers. Under Gaussian noise ``|r|^2 / sigma^2`` is
chi-square with 2 degrees of freedom, ``P(|r| > k sigma) = exp(-k^2/2)``,
so the threshold ``k`` is chosen from the number of corners ``N`` and a
false-alarm probability ``alpha`` for the whole set,
``k = sqrt(2 ln(N / alpha))`` (``N = 1000``, ``alpha = 0.001``: ``k = 5.3``).
Corners beyond ``k * sigma_robust`` are removed and the problem re-solved;
all corners are re-tested against every new solution (a good corner pulled
away by an outlier comes back), until the set no longer changes. A view
with more than a quarter of its corners rejected (a moved board, a wrong
detection) is dropped whole. The robust sigma is floored at 0.05 px.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._arrays import as_count, as_number, median
from .errors import DegenerateError, InvalidInputError, NotConvergedError
from .geometry import project_points, rodrigues

__all__ = ["reject_outliers", "threshold_factor", "robust_sigma", "OutlierReport"]

#: Below this many corners a view cannot be solved reliably; it is dropped.
MIN_CORNERS = 6


def threshold_factor(n_points: int, alpha: float = 1e-3) -> float:
    """``k`` such that ``n_points`` clean corners with Gaussian noise lose
    any corner with probability about ``alpha``: ``k = sqrt(2 ln(N/alpha))``
    (the 2-dof chi-square tail ``exp(-k^2/2)``), at least 3."""
    n = max(int(n_points), 1)
    return max(3.0, math.sqrt(2.0 * math.log(n / float(alpha))))


def robust_sigma(residuals) -> float:
    """``1.4826 * median(|r - median(r)|)`` over all residual coordinates."""
    r = np.asarray(residuals, dtype=np.float64).reshape(-1)
    r = r[np.isfinite(r)]
    if r.size == 0:
        return math.nan
    return 1.4826 * median(np.abs(r - median(r)))


@dataclass
class OutlierReport:
    """What :func:`reject_outliers` removed and why.

    ``removed``: one dict per corner, ``{"view", "index", "residual",
    "reason"}`` (view and index in the input's numbering, residual norm in
    px; ``camcal calibrate`` adds ``"id"``, the corner's ``col, row``, which
    :meth:`lines` then names it by); ``dropped_views``: ``{"view", "reason", "rejected", "corners"}``;
    ``kept_views``: input indices of the views in the result;
    ``sigma_robust``: the sigma of the threshold, the residuals' robust
    sigma ``sigma_measured`` or its floor ``min_sigma``, whichever is larger.
    """

    removed: list = field(default_factory=list)
    dropped_views: list = field(default_factory=list)
    kept_views: list = field(default_factory=list)
    sigma_robust: float = math.nan
    sigma_measured: float = math.nan
    k: float = math.nan
    threshold: float = math.nan
    iterations: int = 0
    n_points: int = 0
    hint: str = ""

    def as_dict(self) -> dict:
        return {
            "removed": list(self.removed),
            "dropped_views": list(self.dropped_views),
            "kept_views": list(self.kept_views),
            "sigma_robust": self.sigma_robust,
            "sigma_measured": self.sigma_measured,
            "k": self.k,
            "threshold": self.threshold,
            "iterations": self.iterations,
            "n_points": self.n_points,
            "hint": self.hint,
        }

    def summary(self) -> str:
        """One line for people."""
        # (not the RMS line's sigma: this one is median-based, so that the outliers do not inflate it)
        if self.sigma_measured < self.sigma_robust:
            sigma = (f"robust sigma {self.sigma_robust:.3g} px (its floor; the residuals' median-based sigma per "
                     f"coordinate is {self.sigma_measured:.3g} px)")
        else:
            sigma = f"robust sigma {self.sigma_robust:.3g} px (the residuals' median-based sigma per coordinate)"
        if not self.removed and not self.dropped_views:
            return f"outliers: none (threshold {self.threshold:.3g} px = {self.k:.2f} x {sigma})"
        n_c = sum(1 for r in self.removed if r["reason"] != "view dropped")
        parts = [f"{n_c} corner{'s' if n_c != 1 else ''} removed"]
        if self.dropped_views:
            parts.append(f"{len(self.dropped_views)} view{'s' if len(self.dropped_views) != 1 else ''} dropped "
                         f"({', '.join(str(d['view'] + 1) for d in self.dropped_views)})")
        return f"outliers: {', '.join(parts)}; threshold {self.threshold:.3g} px = {self.k:.2f} x {sigma}"

    def lines(self, names=None) -> list[str]:
        """One line per dropped view and removed corner (``names``: view
        names in the input's order, e.g. file names)."""
        def name(i):
            return names[i] if names is not None and i < len(names) else f"view {i + 1}"

        def corner(r):  # by col,row where known (camcal calibrate), else by its index in the view
            return f"{r['id'][0]},{r['id'][1]}" if r.get("id") is not None else str(r["index"])

        out = [f"{name(d['view'])}: view dropped, {d['reason']}" for d in self.dropped_views]
        out += [f"{name(r['view'])}: corner {corner(r)} removed, residual {r['residual']:.2f} px ({r['reason']})"
                for r in self.removed if r["reason"] != "view dropped"]
        return out


#: Models a lens may need more than; the hint names richer ones.
_SIMPLE_MODELS = ("none", "radial3", "brown5")


def edge_hint(removed, image_size, model: str) -> str:
    """A note when at least half of the removed corners (and at least 2) lie far from the
    image centre (beyond 75% of the half-diagonal): where a
    lens model that is too simple fails first. Outlier rejection would
    otherwise hide the model's error as bad corners. Empty otherwise."""
    if model not in _SIMPLE_MODELS:
        return ""
    uv = np.array([r["uv"] for r in removed if "uv" in r], dtype=float).reshape(-1, 2)
    w, h = float(image_size[0]), float(image_size[1])
    radius = np.hypot(uv[:, 0] - 0.5 * (w - 1), uv[:, 1] - 0.5 * (h - 1)) / (0.5 * math.hypot(w, h))
    outer = int(np.count_nonzero(radius > 0.75))
    if outer < 2 or outer * 2 < len(uv):
        return ""
    return (f"{outer} of the {len(uv)} removed corners are far from the image centre (beyond 3/4 of the way to "
            "its corners), where a "
            "lens model that is too simple fails first: if they are detected right (camcal detect --draw), try "
            "--model rational8 or fisheye4 (--model auto compares them)")


def _residuals(obj, img, cal, views):
    """Reprojection error norms (px) of every corner of the input views
    ``views`` (``cal``'s views, in its order): {view: norms}, ``inf`` where
    a corner does not project. One projection of all the corners, in the
    camera frame (``R_j X + t_j``)."""
    R = rodrigues(np.asarray(cal.rvecs, dtype=float).reshape(-1, 3))  # (views, 3, 3), one call
    t = np.asarray(cal.tvecs, dtype=float).reshape(-1, 3)
    cam = [obj[i] @ R[j].T + t[j] for j, i in enumerate(views)]
    uv = project_points(np.concatenate(cam), np.zeros(3), np.zeros(3), cal.K, cal.dist, model=cal.model)
    r = np.linalg.norm(np.concatenate([img[i] for i in views]) - uv, axis=1)
    r = np.where(np.isfinite(r), r, np.inf)
    return dict(zip(views, np.split(r, np.cumsum([len(img[i]) for i in views])[:-1])))


def reject_outliers(object_points, image_points, image_size, *, alpha: float = 1e-3, k: float | None = None,
                    max_rounds: int = 10, view_fraction: float = 0.25, min_sigma: float = 0.05,
                    solver=None, **calibrate_kwargs):
    r"""Calibrates with robust outlier rejection.

    Each round calibrates the kept corners and judges every corner by its
    residual norm :math:`|r_j|` against

    .. math::

        \sigma_r = 1.4826\ \mathrm{median}\big|r - \mathrm{median}(r)\big|,\qquad
        k = \sqrt{2 \ln(N / \alpha)},\qquad
        |r_j| > k \max(\sigma_r, \sigma_{min})\ \Rightarrow\ \text{removed}

    (:math:`\sigma_r` over the coordinates of the kept corners'
    residuals; :math:`k` makes a clean set of :math:`N` corners lose any
    with probability :math:`\alpha`, the 2-dof chi-square tail
    :math:`e^{-k^2/2}`); a view losing more than ``view_fraction`` of its
    corners is dropped whole, and so, when the first solve fails, is a view
    whose corners fit no board pose (:func:`camcal.calib.unfit_views`).
    Until nothing changes, at most ``max_rounds`` times.

    Parameters
    ----------
    object_points, image_points, image_size
        As :func:`camcal.calibrate`.
    alpha : float
        Probability of losing any corner of a clean set (sets ``k``).
    k : float, optional
        Threshold in robust sigmas (overrides ``alpha``).
    max_rounds : int
        Re-solve at most this often (each round judges every corner against
        the last fit; ``max_iterations`` is calibrate's, passed on).
    view_fraction : float
        A view with more than this fraction of its corners rejected is
        dropped whole (a board that moved during the shot shows up as a
        view whose corners disagree with each other).
    min_sigma : float
        Floor of the robust sigma in px. Sub-pixel corner errors are not
        Gaussian below a few hundredths of a pixel (perspective, blur,
        rendering): on near noise-free images a 0.1 px corner is not a wrong
        detection. The floor keeps the threshold at least ``k * min_sigma``
        (about 0.26 px).
    solver : callable, optional
        The calibration function (default :func:`camcal.calibrate`), called
        as calibrate is.
    **calibrate_kwargs
        Passed to ``solver`` (``model``, ``fix``, ...): options of
        :func:`camcal.calibrate` only, else an InvalidInputError.

    Returns
    -------
    (Calibration, OutlierReport)
        The calibration of the kept corners (``meta["outliers"]`` holds the
        report as a dict) and the report.

    Examples
    --------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)
    >>> img = [p.copy() for p in data["image_points"]]
    >>> img[3][7] += [5.0, -4.0]                      # one corner 6.4 px off
    >>> cal, report = camcal.reject_outliers(data["object_points"], img, data["image_size"])
    >>> print(report.summary())
    outliers: 1 corner removed; threshold 0.982 px = 5.14 x robust sigma 0.191 px (the residuals' median-based
    sigma per coordinate)
    >>> [(r["view"], r["index"]) for r in report.removed]
    [(3, 7)]
    """
    from .calib import _views, calibrate, check_calibrate_kwargs

    check_calibrate_kwargs(calibrate_kwargs, "reject_outliers")
    calibrate = calibrate if solver is None else solver
    obj = _views(object_points, 3, "object_points")  # (X, Y): Z = 0
    img = _views(image_points, 2, "image_points")
    if len(obj) != len(img):
        raise InvalidInputError(f"object_points has {len(obj)} views, image_points {len(img)}")
    for i, (o, p) in enumerate(zip(obj, img)):
        if len(o) != len(p):
            raise InvalidInputError(f"view {i}: object_points has {len(o)} points, image_points {len(p)}; each "
                                    "corner needs its board point")
    alpha = as_number(alpha, "alpha", "the false-alarm probability for the whole set, in (0, 1)")
    if not (0.0 < alpha < 1.0):
        raise InvalidInputError(f"alpha (the false-alarm probability for the whole set) must be in (0, 1), got {alpha}")
    if k is not None:
        k = as_number(k, "k", "the threshold in robust sigmas, a positive number")
        if not (math.isfinite(k) and k > 0):
            raise InvalidInputError(f"k (the threshold in robust sigmas) must be positive, got {k}")
    view_fraction = as_number(view_fraction, "view_fraction", "a fraction in (0, 1]")
    if not 0.0 < view_fraction <= 1.0:
        raise InvalidInputError(f"view_fraction (the share of a view's corners that drops it) must be in (0, 1], "
                                f"got {view_fraction}")
    min_sigma = as_number(min_sigma, "min_sigma", "the floor of the robust sigma in px, 0 or more")
    if not (math.isfinite(min_sigma) and min_sigma >= 0):
        raise InvalidInputError(f"min_sigma (the floor of the robust sigma, px) must be 0 or more, got {min_sigma}")
    max_rounds = as_count(max_rounds, "max_rounds", minimum=1, maximum=1000)
    n_total = sum(len(p) for p in img)
    kk = threshold_factor(n_total, alpha) if k is None else float(k)
    masks = [np.ones(len(p), dtype=bool) for p in img]
    active = [len(p) >= MIN_CORNERS for p in img]
    dropped = {i: {"view": i, "reason": f"only {len(img[i])} corners (need {MIN_CORNERS})",
                   "rejected": 0, "corners": len(img[i])} for i in range(len(img)) if not active[i]}

    def solve():
        # (from scratch each time: a start from the previous, contaminated fit skipped the checks of
        # a failed closed form and stayed in its basin on weak sets)
        views = [i for i in range(len(img)) if active[i]]
        cal = calibrate([obj[i][masks[i]] for i in views], [img[i][masks[i]] for i in views], image_size,
                        **calibrate_kwargs)
        return cal, views

    try:
        cal, views = solve()
    except (DegenerateError, NotConvergedError):
        # a view whose corners fit no board pose (out of order, another board's) can stop the whole
        # solve before any corner is judged: drop it, as a wrong detection of the whole board
        from .calib import unfit_views

        views = [i for i in range(len(img)) if active[i]]
        odd = unfit_views([obj[i] for i in views], [img[i] for i in views])
        if not odd or len(views) - len(odd) < 3:
            raise
        for j, rms, mid in odd:
            i = views[j]
            active[i] = False
            dropped[i] = {"view": i, "reason": f"its corners fit no board pose ({rms:.3g} px RMS about their "
                                               f"homography, the median view {mid:.2g} px): out of order, or "
                                               "another board's", "rejected": len(img[i]), "corners": len(img[i])}
        cal, views = solve()
    sigma = measured = thr = math.nan
    it = 0
    for it in range(1, int(max_rounds) + 1):
        res = _residuals(obj, img, cal, views)
        inlier_res = np.concatenate([np.asarray(cal.residuals[j]).reshape(-1) for j in range(len(views))])
        measured = robust_sigma(inlier_res)
        sigma = max(measured, float(min_sigma))
        thr = kk * sigma
        changed = False
        for i in views:
            new = res[i] <= thr
            if np.count_nonzero(~new) > view_fraction * len(new) or np.count_nonzero(new) < MIN_CORNERS:
                active[i] = False
                dropped[i] = {"view": i, "reason": f"{np.count_nonzero(~new)} of {len(new)} corners outside the "
                                                   "noise (board moved, blurred or wrongly detected, or another camera "
                                                   "or zoom setting)",
                              "rejected": int(np.count_nonzero(~new)), "corners": int(len(new))}
                changed = True
            elif not np.array_equal(new, masks[i]):
                masks[i] = new
                changed = True
        if not changed:
            break
        if sum(active) < 3:
            raise InvalidInputError(f"outlier rejection left {sum(active)} usable views; the data are too "
                                    "inconsistent to calibrate (check the pattern size and the detections)")
        cal, views = solve()
    # final residual norms of every input corner, for the report
    report = OutlierReport(sigma_robust=float(sigma), sigma_measured=float(measured), k=float(kk), threshold=float(thr), iterations=it,
                           n_points=n_total, kept_views=list(views),
                           dropped_views=[dropped[i] for i in sorted(dropped)])
    final = _residuals(obj, img, cal, views)
    for i in range(len(img)):
        if not active[i]:
            continue
        for idx in np.flatnonzero(~masks[i]):
            report.removed.append({"view": int(i), "index": int(idx), "residual": float(final[i][idx]),
                                   "reason": f"> {kk:.2f} sigma", "uv": [float(v) for v in img[i][idx]]})
    report.hint = edge_hint(report.removed, image_size, cal.model)
    meta = dict(cal.meta or {})
    meta["outliers"] = report.as_dict()
    cal.meta = meta
    return cal, report
