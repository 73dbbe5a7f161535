r"""Capture guidance: can these views determine this model, and what to
capture next.

:func:`capture_guidance` checks a calibration for the usual observability
failures and says, in plain words, what is wrong and what to do:

``tilt``
    Fewer than :data:`MIN_TILTED_VIEWS` views turn the board by
    :data:`MIN_TILT_DEG` or more: the focal length and the board distance
    trade off and cannot be separated.
``coverage``
    The corners do not reach parts of the image (the cells of a 3 x 3 grid
    with (almost) no corners are named, :data:`MIN_CELL_CORNERS`; the covered area is the convex hull of all
    corners): distortion there is extrapolated.
``field_angle``
    Fisheye models: the corners stop more than
    :data:`MAX_FIELD_ANGLE_GAP_DEG` short of the field angle of the image
    corners, where a fisheye's distortion changes fastest: extrapolated.
``few_views``
    Fewer views than the model needs (:data:`MIN_VIEWS`; with lens terms
    held, a pinhole model counts as the smallest one holding its free terms).
``undetermined``
    A parameter the data cannot pin down: infinite standard deviation, or a
    focal length / principal point uncertain by more than
    :data:`MAX_RELATIVE_STD` of its scale.
``weak_term``
    The last radial term of the model (:data:`LAST_TERMS`: k3 of radial3
    and brown5, k4 of fisheye4) is free, within one standard deviation of
    0 (:math:`|k| < \sigma_k`) and correlated with the term before it
    beyond :data:`MAX_TERM_CORRELATION`: the data cannot tell it from 0,
    and free it inflates the uncertainty of that term. Holding it is the
    usual remedy. (Not a capture problem: no ``next_views`` for it alone.)
``correlated``
    Two intrinsics (at least one of fx, fy, cx, cy, skew) with
    ``|correlation| > 0.99`` (fx with fy: 0.998, they share the focal
    length): the views do not tell them apart. (The
    distortion coefficients of the rational model are always strongly
    correlated with each other, and so are the double sphere's fx, fy, xi
    and alpha; that alone is not a problem and is not reported.)
``principal_point``
    A free cx or cy outside the image (beyond its edge pixels' outer
    edges): real cameras have the principal point near the image centre;
    a held value far from the camera's (``--fix``), a board that is not
    flat or too few views pull it there.
``repeated``
    Two views show the board in the same pose: between them it moves less
    than :data:`MAX_REPEAT_PX` (RMS over the first view's corners, through
    ``K`` without distortion), as in a burst or a video with the board held
    still. A repeat adds no geometry, but the errors its shots share count
    twice, so the standard deviations come out too small. (Not a capture
    problem new views solve: no ``next_views`` for it alone.)
``next_views``
    Where in the image and at what tilt to take the next views (given
    whenever another warning is, but for the ones new views cannot change:
    ``weak_term``, ``repeated`` and the double sphere at xi = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._files import display_names
from ._flags import as_flag
from .calibration import FISHEYE_MODELS, MODEL_PARAMETERS, Calibration, require_calibration
from .errors import InvalidInputError
from .geometry import rodrigues, unproject_points
from .uncertainty import covered_polygon, polygon_area

__all__ = ["capture_guidance", "GuidanceWarning", "Warning", "observability", "weak_last_term", "MIN_TILT_DEG",
           "MIN_VIEWS", "MAX_RELATIVE_STD", "MAX_CORRELATION", "MAX_CORRELATION_FXFY", "MIN_COVERED_FRACTION",
           "LAST_TERMS", "MAX_TERM_CORRELATION", "MAX_REPEAT_PX"]

#: A view tilted less than this (board normal against the optical axis) does
#: not separate focal length from distance.
MIN_TILT_DEG = 15.0
#: At least this many views should be tilted by MIN_TILT_DEG.
MIN_TILTED_VIEWS = 2
#: Views a model needs, for a trustworthy result.
MIN_VIEWS = {"none": 3, "radial3": 6, "brown5": 8, "rational8": 12, "thin_prism12": 15,
             "fisheye4": 8, "double_sphere": 8}
#: fx, fy: std above this fraction of the value; cx, cy: of the image size.
MAX_RELATIVE_STD = 0.01
#: |correlation| above this between intrinsics is reported.
MAX_CORRELATION = 0.99
#: fx and fy share the focal length, so their correlation is about 0.98-0.99
#: in good calibrations too; only a tie closer than this is reported.
MAX_CORRELATION_FXFY = 0.998
#: |correlation| of fx and xi above which the double sphere is taken for
#: the unified model (xi = 0), where it cannot tell xi from fx, fy, alpha.
UNIFIED_CORRELATION = 0.999
#: The highest-order radial term of a model and the term before it: the
#: ``weak_term`` check.
LAST_TERMS = {"radial3": ("k3", "k2"), "brown5": ("k3", "k2"), "fisheye4": ("k4", "k3")}
#: ``weak_term`` needs the last term this correlated with the one before.
MAX_TERM_CORRELATION = 0.95
#: The convex hull of the corners should cover at least this fraction.
MIN_COVERED_FRACTION = 0.6
#: A ninth of the image counts as reached with at least this many corners
#: (and this share of all corners): a board edge grazing a cell does not
#: measure the distortion there.
MIN_CELL_CORNERS = 8
MIN_CELL_SHARE = 0.01

#: Where the coverage warning fires, an image edge whose nearest corner
#: stays this share of the image's width (left, right) or height (top,
#: bottom) away is named: the distortion grows fastest there.
MAX_EDGE_GAP_SHARE = 0.1

#: Two views whose board moves less than this between them (px RMS) are one
#: pose taken twice.
MAX_REPEAT_PX = 1.0

#: A fisheye's corners must reach within this many degrees of the field
#: angle of the image corners, else its distortion there is extrapolated
#: (corners spread over the image in pixels can still miss the outer
#: angles, where a fisheye's distortion changes fastest).
MAX_FIELD_ANGLE_GAP_DEG = 10.0

_CELL_NAMES = [["top-left", "top", "top-right"], ["left", "centre", "right"],
               ["bottom-left", "bottom", "bottom-right"]]
_CORE = ("fx", "fy", "cx", "cy", "skew")


@dataclass(frozen=True)
class GuidanceWarning:
    """One finding: ``code`` (``tilt``, ``coverage``, ``field_angle``, ``few_views``,
    ``undetermined``, ``weak_term``, ``principal_point``, ``repeated``, ``correlated``, ``next_views``) and a
    plain-language
    ``message``, as :func:`capture_guidance` returns them.

    Examples
    --------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)   # exact corners + 0.2 px noise
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> w = camcal.capture_guidance(cal)[0]
    >>> w.code, str(w)[:30]
    ('coverage', 'the corners cover 69 % of the ')
    """

    code: str
    message: str

    def __str__(self) -> str:
        return self.message


#: The name the issue uses; ``camcal.GuidanceWarning`` at the top level (a
#: top-level ``Warning`` would shadow Python's built-in).
Warning = GuidanceWarning  # noqa: A001


def observability(calibration: Calibration) -> dict:
    """The numbers the checks use: ``tilts_deg`` (per view),
    ``tilt_x_deg`` / ``tilt_y_deg`` (turn about the vertical / horizontal
    image axis), ``cells`` (3 x 3 corner counts, rows top to bottom),
    ``covered_fraction`` (convex hull / image), ``correlation`` and
    ``correlation_names`` (free intrinsics)."""
    c = calibration
    rv = np.asarray(c.rvecs, dtype=float).reshape(-1, 3)
    if len(rv):
        R = np.asarray(rodrigues(rv)).reshape(-1, 3, 3)
        n = R[:, :, 2]                                       # board normal in the camera frame
        nz = np.abs(n[:, 2])
        tilts = np.degrees(np.arccos(np.clip(nz, 0.0, 1.0)))
        tilt_x = np.degrees(np.arctan2(np.abs(n[:, 0]), nz))   # left/right edge nearer: turn about vertical axis
        tilt_y = np.degrees(np.arctan2(np.abs(n[:, 1]), nz))   # top/bottom edge nearer: turn about horizontal axis
    else:
        tilts = tilt_x = tilt_y = np.zeros(0)
    w, h = c.image_size
    img = [np.asarray(p, dtype=float).reshape(-1, 2) for p in (c.image_points or [])]
    pts = np.concatenate(img) if img else np.zeros((0, 2))
    ix = np.clip(((pts[:, 0] + 0.5) / w * 3).astype(int), 0, 2)
    iy = np.clip(((pts[:, 1] + 0.5) / h * 3).astype(int), 0, 2)
    cells = np.bincount(iy * 3 + ix, minlength=9).reshape(3, 3)
    frac = polygon_area(covered_polygon(pts)) / float(w * h) if len(pts) else 0.0
    # (pixel centres at integers: the image spans -0.5 .. w - 0.5)
    gaps = ({"left": float(pts[:, 0].min()) + 0.5, "right": w - 0.5 - float(pts[:, 0].max()),
             "top": float(pts[:, 1].min()) + 0.5, "bottom": h - 0.5 - float(pts[:, 1].max())} if len(pts) else {})
    names = list(c.free_parameters or [])
    cov = np.asarray(c.covariance, dtype=float)
    corr = np.full((len(names), len(names)), np.nan)
    if cov.shape == (len(names), len(names)) and names:
        d = np.sqrt(np.abs(np.diag(cov)))
        with np.errstate(invalid="ignore", divide="ignore"):
            corr = cov / np.outer(d, d)
    return {"tilts_deg": tilts, "tilt_x_deg": tilt_x, "tilt_y_deg": tilt_y, "cells": cells,
            "covered_fraction": float(frac), "edge_gaps": gaps, "correlation": corr, "correlation_names": names}


def weak_last_term(calibration: Calibration) -> tuple[str, str, float] | None:
    r"""The model's last radial term (:data:`LAST_TERMS`) where the data
    cannot tell it from 0: ``(term, before, correlation)`` when it is free,
    :math:`|k| < \sigma_k`, and its correlation with the term ``before`` it
    exceeds :data:`MAX_TERM_CORRELATION` in magnitude; None otherwise.

    Examples
    --------
    >>> import camcal
    >>> lens = {**camcal.synth.DEMO_CAMERA, "dist": [-0.21, 0.09, 0, 0, 0]}   # no k3
    >>> data = camcal.synth.correspondences(10, camera=lens, max_tilt=20, noise=0.2)
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model="radial3")
    >>> term, before, r = camcal.guidance.weak_last_term(cal)
    >>> term, before, abs(r) > 0.95
    ('k3', 'k2', True)
    """
    c = require_calibration(calibration, views=False)  # (the corners alone)
    term, before = LAST_TERMS.get(c.model, (None, None))
    names = list(c.free_parameters or [])
    s = (c.std or {}).get(term, math.nan)
    if term not in names or before not in names or not math.isfinite(s) or not abs(c.parameters()[term]) < s:
        return None
    cov = np.asarray(c.covariance, dtype=float)
    if cov.shape != (len(names), len(names)):
        return None
    i, j = names.index(term), names.index(before)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = float(cov[i, j] / math.sqrt(abs(cov[i, i] * cov[j, j])))
    return (term, before, r) if math.isfinite(r) and abs(r) > MAX_TERM_CORRELATION else None


def repeated_poses(calibration: Calibration) -> list[tuple[int, int, float]]:
    """``(i, j, moved)`` for the views ``i < j`` whose board moves ``moved <
    MAX_REPEAT_PX`` px between them: view ``i``'s target points under both
    poses, through ``K`` without distortion, RMS of the difference."""
    c = calibration
    rv = np.asarray(c.rvecs, dtype=float).reshape(-1, 3)
    tv = np.asarray(c.tvecs, dtype=float).reshape(-1, 3)
    obj = list(c.object_points or [])
    if len(rv) < 2 or len(obj) != len(rv) or len(tv) != len(rv):
        return []
    R = np.asarray(rodrigues(rv)).reshape(-1, 3, 3)
    J = np.asarray(c.K, dtype=float)[:2, :2]                    # normalised -> pixel offsets
    X = [np.asarray(o, dtype=float).reshape(-1, 3) for o in obj]
    with np.errstate(invalid="ignore", divide="ignore"):
        # First the centres of the corners, every view's under every pose: a board whose centre moves
        # 10 px has moved (a cheap filter; the RMS below is over the corners).
        centre = np.einsum("jab,ib->ija", R, np.array([x.mean(axis=0) for x in X])) + tv[None]
        uv = (centre[..., :2] / centre[..., 2:]) @ J.T
        shift = np.hypot(*np.moveaxis(uv - np.diagonal(uv, axis1=0, axis2=1).T[:, None], -1, 0))
        out = []
        for i, j in zip(*np.nonzero(np.triu(~(shift > 10 * MAX_REPEAT_PX), 1))):
            cam = X[i] @ R[[i, j]].transpose(0, 2, 1) + tv[[i, j], None, :]
            d = (cam[1, :, :2] / cam[1, :, 2:] - cam[0, :, :2] / cam[0, :, 2:]) @ J.T
            moved = float(np.sqrt(np.mean(np.sum(d ** 2, axis=-1))))
            if moved < MAX_REPEAT_PX:
                out.append((int(i), int(j), moved))
    return out


def _join(items):
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _correlated_pairs(names, corr) -> list:
    """``(a, b, correlation)`` of the intrinsics (one of them fx, fy, cx, cy
    or skew) tied beyond :data:`MAX_CORRELATION` (fx with fy:
    :data:`MAX_CORRELATION_FXFY`)."""
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            limit = MAX_CORRELATION_FXFY if {names[i], names[j]} == {"fx", "fy"} else MAX_CORRELATION
            if (names[i] in _CORE or names[j] in _CORE) and np.isfinite(corr[i, j]) and abs(corr[i, j]) > limit:
                pairs.append((names[i], names[j], float(corr[i, j])))
    return pairs


#: The pinhole models, each one's lens terms within the next's.
_PINHOLE_LADDER = ("none", "radial3", "brown5", "rational8", "thin_prism12")


def _views_needed(c: Calibration) -> tuple[int, str]:
    """(:data:`MIN_VIEWS`, the model it is of) for ``c``: a pinhole model
    with lens terms held counts as the smallest pinhole model holding its
    free ones (thin_prism12 with s1..s4 held: rational8's 12)."""
    own = MIN_VIEWS.get(c.model, max(3, len(c.free_parameters or [])))
    if c.model not in _PINHOLE_LADDER or not c.free_parameters:
        return own, c.model
    free = set(c.free_parameters) - {"fx", "fy", "cx", "cy", "skew"}
    smallest = next(m for m in _PINHOLE_LADDER if free <= set(MODEL_PARAMETERS.get(m, ())) or m == c.model)
    return MIN_VIEWS.get(smallest, own), smallest


def _field_angles(c: Calibration):
    """For the fisheye models, ``(largest field angle of a corner, that of
    the image corners)`` in degrees; None for the pinhole models or where
    it cannot be told."""
    if c.model not in FISHEYE_MODELS or not c.image_points:
        return None
    w, h = c.image_size
    corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])
    pts = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in c.image_points])

    def angles(uv):
        rays = unproject_points(uv, c.K, c.dist, model=c.model, normalize=True)
        z = rays[np.isfinite(rays).all(axis=1), 2]
        return np.degrees(np.arccos(np.clip(z, -1.0, 1.0)))

    seen, image = angles(pts), angles(corners)
    if not (len(seen) and len(image) == 4):  # an image corner beyond the model: its edge is not the image's
        return None
    return float(seen.max()), float(image.max())


def capture_guidance(calibration: Calibration, *, store: bool = True) -> list[GuidanceWarning]:
    """Plain-language warnings about what these views cannot determine, and
    a hint for the next views.

    Parameters
    ----------
    calibration : Calibration
    store : bool
        Also append the messages to ``calibration.meta["warnings"]`` (the CLI
        and the report print them) and put the numbers of
        :func:`observability` into ``meta["guidance"]``.

    Returns
    -------
    list of GuidanceWarning (empty for a good set)

    Examples
    --------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)   # exact corners + 0.2 px noise
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> for w in camcal.capture_guidance(cal):
    ...     print(w.code, w.message)
    coverage the corners cover 69 % of the image (convex hull of all corners); (almost) no corners in the
    bottom-right of the image: distortion there is extrapolated, not measured
    next_views next views: put the board in the bottom-right of the image
    """
    c = require_calibration(calibration, views=False)  # (the corners alone)
    store = as_flag(store, "store")
    if len(np.asarray(c.rvecs).reshape(-1, 3)) == 0 or not c.image_points:
        raise InvalidInputError("this calibration holds no views (board poses and corners), so there is nothing to "
                                "judge the capture by (it was loaded from a format that stores only the camera "
                                "model, or the views were left out): give the calibration camcal calibrate made, or "
                                "its camcal JSON")
    obs = observability(c)
    out: list[GuidanceWarning] = []
    n_views = len(obs["tilts_deg"])
    tilted = int(np.count_nonzero(obs["tilts_deg"] >= MIN_TILT_DEG))
    if n_views and tilted < min(MIN_TILTED_VIEWS, n_views):
        out.append(GuidanceWarning(
            "tilt",
            f"only {tilted} of {n_views} views tilt the board by {MIN_TILT_DEG:.0f} degrees or more (largest "
            f"{math.floor(10 * float(np.max(obs['tilts_deg']))) / 10:.1f}): with the board facing the camera the focal length and the "
            "board distance cannot be separated; tilt the board 30-45 degrees in several views"))
    cells = obs["cells"]
    few = max(MIN_CELL_CORNERS, MIN_CELL_SHARE * float(cells.sum()))
    empty = [_CELL_NAMES[i][j] for i in range(3) for j in range(3) if cells[i, j] < few]
    frac = obs["covered_fraction"]
    far_edges = {}
    if empty or frac < MIN_COVERED_FRACTION:
        w, h = c.image_size
        far_edges = {e: g for e, g in obs["edge_gaps"].items()
                     if g > MAX_EDGE_GAP_SHARE * (w if e in ("left", "right") else h)}
        where = f"; (almost) no corners in the {_join(empty)} of the image" if empty else ""
        gaps = {e: f"{g:.0f} px ({100 * g / (w if e in ('left', 'right') else h):.0f} %)" for e, g in far_edges.items()}
        if len(gaps) == 1:
            (e, gap), = gaps.items()
            where += f"; the corner nearest the {e} edge stays {gap} from it"
        elif gaps:
            where += f"; the corners nearest the edges stay {_join(f'{gap} from the {e}' for e, gap in gaps.items())}"
        out.append(GuidanceWarning(
            "coverage",
            f"the corners cover {100 * frac:.0f} % of the image (convex hull of all corners){where}: distortion "
            "there is extrapolated, not measured"))
    reach = _field_angles(c)
    if reach is not None and reach[1] - reach[0] > MAX_FIELD_ANGLE_GAP_DEG:
        out.append(GuidanceWarning(
            "field_angle",
            f"the corners reach {reach[0]:.0f} degrees from the optical axis, the image corners lie at "
            f"{reach[1]:.0f}: the fisheye's distortion beyond {reach[0]:.0f} degrees is extrapolated, not "
            "measured"))
    need, like = _views_needed(c)
    if n_views < need:
        what = f"model {c.model}" + (f" with its free terms (those of {like})" if like != c.model else "")
        out.append(GuidanceWarning("few_views", f"{n_views} views for {what}, which needs at least {need}: add views"))
    bad, undetermined = [], []
    w, h = c.image_size
    scale = {"fx": abs(c.fx), "fy": abs(c.fy), "cx": float(w), "cy": float(h)}
    for name, s in (c.std or {}).items():
        if not math.isfinite(s):
            undetermined.append(name)
        elif name in scale and s > MAX_RELATIVE_STD * scale[name]:
            bad.append(f"{name} (1 sigma {s:.3g} px)")
    if undetermined:
        bad.insert(0, f"{_join(undetermined)} (undetermined)")
    names, corr = obs["correlation_names"], obs["correlation"]
    pairs = _correlated_pairs(names, corr)
    xi = c.parameters().get("xi", 0.0) if c.model == "double_sphere" and "xi" in (c.std or {}) else None  # free
    sxi = (c.std or {}).get("xi", math.inf)
    model_only = []  # findings that new views cannot change
    # Near xi = 0 the double sphere's xi is a combination of fx, fy and alpha
    # to first order (the unified model): no views can separate them.
    r_fx_xi = (abs(corr[names.index("fx"), names.index("xi")]) if xi is not None and "fx" in names
               and "xi" in names else 0.0)
    unified = xi is not None and (abs(xi) < 1e-3 or abs(xi) < sxi or r_fx_xi > UNIFIED_CORRELATION)
    # The double sphere's fx, fy, xi and alpha are tied by the model itself
    # (0.99-1.000 on a well-determined lens too), as rational coefficients
    # are: not a finding of the views; near the unified model, part of its
    # message.
    family = {"fx", "fy", "xi", "alpha"}
    own = [p for p in pairs if c.model == "double_sphere" and set(p[:2]) <= family]
    pairs = [p for p in pairs if p not in own]
    tied = own if unified else []
    if unified and (bad or tied):
        why = bad + [f"{a}-{b} {r:+.3f}" for a, b, r in tied]
        model_only.append(GuidanceWarning(
            "undetermined",
            f"xi = {xi:.2g} ± {sxi:.2g}: this lens fits the unified camera model (xi = 0), where the double sphere "
            f"cannot tell xi from fx, fy and alpha ({_join(why)}); calibrate with --model fisheye4 (or hold xi: "
            "--fix xi=0)"))
        out += model_only
    elif bad:
        out.append(GuidanceWarning(
            "undetermined",
            f"the data cannot pin down {_join(bad)}: vary the board's tilt and position, or hold the parameter "
            "(--fix)"))
    weak = weak_last_term(c)
    if weak is not None:
        term, before, r = weak
        model_only.append(GuidanceWarning(
            "weak_term",
            f"{term} = {c.parameters()[term]:.3g} ± {c.std[term]:.3g} is within 1 sigma of 0: the data cannot tell "
            f"it from 0, and free it trades off with {before} (correlation {r:+.2f}); hold it for a steadier "
            f"{before} (--model {c.model} --fix {term}=0)"))
        out.append(model_only[-1])
    outside = [f"{name} = {value:.1f} px" for name, value, size in (("cx", c.cx, w), ("cy", c.cy, h))
               if name in (c.std or {}) and not -0.5 <= value <= size - 0.5]
    if outside:
        out.append(GuidanceWarning(
            "principal_point",
            f"{' and '.join(outside)} lies outside the {w}x{h} image: real cameras have the principal point near "
            "the image centre; "
            + ("check the held values (--fix), " if set(c.fixed) & {"fx", "fy", "cx", "cy", "skew"} else "check ")
            + "the board's flatness, and add tilted views"))
    repeats = repeated_poses(c)
    if repeats:
        files = list((c.meta or {}).get("files") or [])
        shown = display_names(files) if len(files) == n_views else []
        label = (lambda i: shown[i]) if shown else (lambda i: f"view {i + 1}")
        listed = [f"{label(i)} and {label(j)} ({moved:.2g} px)" for i, j, moved in repeats[:3]]
        more = f", and {len(repeats) - 3} more pairs" if len(repeats) > 3 else ""
        model_only.append(GuidanceWarning(
            "repeated",
            f"{len(repeats)} pair{'s' if len(repeats) > 1 else ''} of views show{'' if len(repeats) > 1 else 's'} "
            f"the board in the same pose (it "
            f"moves less than {MAX_REPEAT_PX:g} px between them: {'; '.join(listed)}{more}): a repeated pose adds "
            "no geometry, but the errors its shots share count twice, so the standard deviations come out too "
            "small; move the board between shots, or drop one view of each pair"))
        out.append(model_only[-1])
    if pairs:
        pairs = [f"{a}-{b} {r:+.3f}" for a, b, r in pairs]
        out.append(GuidanceWarning(
            "correlated",
            f"strongly correlated intrinsics ({_join(pairs)}): these views do not tell them apart; add tilted "
            "views and views near the image corners"))
    if any(w not in model_only for w in out):  # something to capture
        hint = []
        if empty:
            hint.append(f"put the board in the {_join(empty)} of the image")
        if far_edges:
            edges = ("all four edges of the image" if len(far_edges) == 4 else
                     f"the image's {_join(far_edges)} edge{'s' if len(far_edges) > 1 else ''}")
            # (the CLI records its --allow-partial; a calibration from the API has no such record)
            partial = ((c.meta or {}).get("options") or {}).get("allow_partial")
            flag = "allow_partial=True in detect_chessboard" if partial is None else "--allow-partial"
            note = "" if partial else f" (a board partly outside the frame counts with {flag})"
            hint.append(f"bring the board's corners out to {edges}{note}")
        if reach is not None and reach[1] - reach[0] > MAX_FIELD_ANGLE_GAP_DEG:
            hint.append(f"put the board into the image corners, out to {reach[1]:.0f} degrees from the axis")
        tx, ty = obs["tilt_x_deg"], obs["tilt_y_deg"]
        turns = []
        if n_views and np.count_nonzero(tx >= MIN_TILT_DEG) < MIN_TILTED_VIEWS:
            turns.append("about the vertical axis (left or right edge farther away)")
        if n_views and np.count_nonzero(ty >= MIN_TILT_DEG) < MIN_TILTED_VIEWS:
            turns.append("about the horizontal axis (top or bottom edge farther away)")
        if turns:
            hint.append(f"turn the board 30-45 degrees {' and '.join(turns)}")
        if not hint:
            hint.append("take views with the board near every edge and corner of the image, tilted 30-45 degrees "
                        "in different directions")
        if n_views < need:
            hint.append(f"take at least {need - n_views} more views")
        out.append(GuidanceWarning("next_views", "next views: " + "; ".join(hint)))
    if store:
        meta = c.meta if c.meta is not None else {}
        warnings = list(meta.get("warnings") or [])
        warnings += [w.message for w in out if w.message not in warnings]
        meta["warnings"] = warnings
        meta["guidance"] = {
            "codes": [w.code for w in out],
            "tilts_deg": obs["tilts_deg"],
            "cells": obs["cells"],
            "covered_fraction": obs["covered_fraction"],
            "correlation": obs["correlation"],
            "correlation_names": obs["correlation_names"],
        }
        c.meta = meta
    return out
