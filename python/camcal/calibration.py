"""The result of a calibration: :class:`Calibration`.

A calibration is the camera model (``K``, ``dist`` in OpenCV order, the model
name and the image size) together with everything that says how good it is:
the pose of every view, the residuals, the standard deviation of every free
parameter and the covariance of the intrinsics.

Conventions (``docs/math.md`` §0): pixel (0, 0) is the centre of the top-left
pixel; poses map board to camera, ``X_cam = R(rvec) X_board + tvec``.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._names import (  # noqa: F401  (re-exported: camcal.calibration.X)
    DIST_LENGTH,
    DIST_NAMES,
    DIST_ORDER,
    DIST_ORDER_PINHOLE,
    FISHEYE_MODELS,
    MODEL_PARAMETERS,
    PARAMETER_NAMES,
)


@dataclass(eq=False)
class Calibration:
    """A calibrated camera and the evidence for it.

    Attributes
    ----------
    model : str
        Distortion model name (a key of :data:`MODEL_PARAMETERS`).
    image_size : tuple of int
        ``(width, height)`` in pixels.
    K : (3, 3) ndarray
        ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]``.
    dist : (n,) ndarray
        Distortion coefficients in OpenCV order, ``n = DIST_LENGTH[model]``.
    rvecs, tvecs : (V, 3) ndarray
        Pose of each view (board -> camera), Rodrigues vectors and
        translations in the board's unit.
    rms : float
        Root mean square reprojection error over all points, in pixels:
        ``sqrt(sum |r|^2 / N)`` with ``N`` the number of points.
    per_view_rms : (V,) ndarray
        The same per view.
    residuals : list of (N_i, 2) ndarray
        Observed minus projected pixel position of every point.
    std : dict
        Parameter name -> standard deviation (1 sigma) of every free
        intrinsic parameter; ``inf`` marks a parameter the data cannot
        determine. Fixed parameters are absent.
    std_rvecs, std_tvecs : (V, 3) ndarray
        Standard deviations of the pose parameters.
    covariance : (m, m) ndarray
        Covariance of the free intrinsic parameters, in the order of
        ``free_parameters`` (``sigma^2 (J^T J)^-1`` marginalised over the
        poses).
    free_parameters : list of str
        Names of the estimated intrinsic parameters.
    sigma : float
        Estimated noise of one coordinate of one point, in pixels:
        ``sqrt(sum r^2 / (2N - m - 6V))`` (``m`` free camera parameters,
        ``V`` views); ``inf`` when there are no degrees of freedom.
    iterations : int
        Levenberg-Marquardt iterations.
    stop_reason : str
        Why the refinement stopped.
    object_points, image_points : list of ndarray
        The correspondences the calibration was computed from.
    fixed : dict
        Parameter name -> value it was held at.
    meta : dict
        Free-form provenance. :func:`camcal.calibrate` stores its options
        and the solver's details; ``camcal calibrate`` (and
        :func:`camcal.reject_outliers`, :func:`camcal.select_model` under
        it) add ``pattern``, ``square``, ``unit``, ``files`` (one per view),
        ``outliers``, ``model_selection``, ``uncertainty`` and ``warnings``.
    pose_covariance : (V, 6, 6) ndarray or None
        Covariance of each view's ``(rvec, tvec)``.
    cross_covariance : (V, 19, 6) ndarray or None
        Covariance of all 19 camera parameters (``PARAMETER_NAMES`` order,
        zero rows for held ones) with each view's pose. The poses of
        different views are correlated too (through the camera); the full
        joint covariance is ``sigma^2`` times the blocks ``S^+``,
        ``-S^+ Y_i`` and ``V_i^-1 delta_ij + Y_i^T S^+ Y_j`` built from
        ``meta["joint"]`` (``schur_inverse``, ``pose_inverse``,
        ``coupling``; see ``docs/math.md``).

    Examples
    --------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)   # exact corners + 0.2 px noise
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model="brown5")
    >>> cal.model, cal.image_size, len(cal.rvecs), round(cal.sigma, 2)
    ('brown5', (1280, 960), 10, 0.2)
    >>> cal.free_parameters
    ['fx', 'fy', 'cx', 'cy', 'k1', 'k2', 'p1', 'p2', 'k3']
    >>> bool(abs(cal.K[0, 0] - 1050.0) < 3 * cal.std["fx"])        # the truth, within 3 sigma
    True
    """

    model: str
    image_size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray
    rvecs: np.ndarray
    tvecs: np.ndarray
    rms: float
    per_view_rms: np.ndarray
    residuals: list[np.ndarray]
    std: dict[str, float]
    std_rvecs: np.ndarray
    std_tvecs: np.ndarray
    covariance: np.ndarray
    free_parameters: list[str]
    sigma: float
    iterations: int
    stop_reason: str
    object_points: list[np.ndarray] = field(default_factory=list)
    image_points: list[np.ndarray] = field(default_factory=list)
    fixed: dict[str, float] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    pose_covariance: np.ndarray | None = None
    cross_covariance: np.ndarray | None = None

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def skew(self) -> float:
        return float(self.K[0, 1])

    def parameters(self) -> dict[str, float]:
        """All camera parameters by name (``PARAMETER_NAMES`` order; those
        the model does not have are 0)."""
        values = {name: 0.0 for name in PARAMETER_NAMES}
        values.update({"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy, "skew": self.skew})
        values.update({name: float(v) for name, v in zip(DIST_NAMES[self.model], self.dist)})
        return values

    def save(self, path, *, force: bool = False, format: str | None = None, projection=None) -> Path:
        """Write the calibration to ``path``, as :func:`camcal.io.save`: the
        format follows the suffix (camcal JSON, OpenCV YAML, ROS YAML) unless
        ``format`` (``"camcal"``, ``"opencv"``, ``"ros"``) names it.
        Returns the path written."""
        from .io import save

        return save(self, path, force=force, format=format, projection=projection)

    def __repr__(self) -> str:
        """The camera in a few lines (the residuals, poses and covariances
        are attributes: a complete listing runs to megabytes)."""
        with np.printoptions(precision=6, suppress=True):
            k = np.array2string(np.asarray(self.K, dtype=float), prefix="  K=")
            d = np.array2string(np.asarray(self.dist, dtype=float), prefix="  dist=", max_line_width=100)
        views = len(np.asarray(self.rvecs).reshape(-1, 3)) if self.rvecs is not None else 0
        points = sum(len(p) for p in (self.image_points or []))
        held = f", fixed {self.fixed}" if self.fixed else ""
        return (f"Calibration(model={self.model!r}, image_size={tuple(self.image_size)},\n  K={k},\n  dist={d},\n"
                f"  rms={self.rms:.4g} px, sigma={self.sigma:.4g} px, {views} views, {points} points{held})")

    def __eq__(self, other) -> bool:
        """Equal when every attribute holds the same values (arrays of one
        shape and equal entries, NaN equal to NaN): ``camcal.load`` of a
        file twice gives equal calibrations."""
        from ._arrays import same_fields

        return same_fields(self, other) if isinstance(other, Calibration) else NotImplemented

    def projection_uncertainty(self, points=None, *, distance=None, grid=(40, 30), full: bool = False):
        """1-sigma projection uncertainty in pixels (worst direction), as
        :func:`camcal.projection_uncertainty`: at ``points`` (n, 2), or a
        (rows, cols) map over a ``grid``; ``distance=None`` is infinity."""
        from .uncertainty import projection_uncertainty

        return projection_uncertainty(self, points, distance=distance, grid=grid, full=full)


def require_calibration(obj, name: str = "calibration", *, views: bool = True) -> Calibration:
    """``obj`` if it is a :class:`Calibration` whose per-view fields agree
    (:func:`views_problem`; unless not ``views``, for a reader of the
    corners alone), else an InvalidInputError naming the argument ``name``."""
    from .errors import InvalidInputError

    if not isinstance(obj, Calibration):
        raise InvalidInputError(f"{name} must be a Calibration (camcal.calibrate or camcal.load), got "
                                f"{type(obj).__name__}")
    if views and (why := views_problem(obj)) is not None:
        raise InvalidInputError(f"{name} is not a consistent calibration: {why} (edited by hand? calibrate "
                                "again, or camcal.load the file)")
    return obj


def views_problem(c: Calibration) -> str | None:
    """What makes the per-view fields of ``c`` disagree (the number of
    views, or of a view's points), or None: a view whose board points and
    corners differ in number cannot be re-solved, judged or drawn."""
    for name in ("std", "fixed", "meta"):
        if not isinstance(getattr(c, name), dict):
            return f"{name} is {type(getattr(c, name)).__name__}, not a dict"
    for name in ("object_points", "image_points", "residuals"):
        if not isinstance(getattr(c, name), (list, tuple)):
            return f"{name} is {type(getattr(c, name)).__name__}, not a list with one array per view"
    if not (isinstance(c.iterations, numbers.Integral) and not isinstance(c.iterations, bool) and c.iterations >= 0):
        return f"iterations {c.iterations!r} is not a count"
    n = len(c.rvecs)
    counts = {"rvecs": n, "tvecs": len(c.tvecs)}
    for name in ("object_points", "image_points", "residuals", "per_view_rms", "std_rvecs", "std_tvecs"):
        if len(getattr(c, name)):  # (each may be absent: a file without corners)
            counts[name] = len(getattr(c, name))
    if len(set(counts.values())) > 1:
        return "the views disagree in number: " + ", ".join(f"{k} {v}" for k, v in counts.items())
    points = [("object_points", c.object_points), ("image_points", c.image_points), ("residuals", c.residuals)]
    points = [(name, views) for name, views in points if len(views)]
    for i in range(n if len(points) > 1 else 0):
        sizes = {name: len(views[i]) for name, views in points}
        if len(set(sizes.values())) > 1:
            return f"view {i} has " + ", ".join(f"{v} {k}" for k, v in sizes.items()) + "; each corner needs its " \
                   "board point (and residual)"
    return None
