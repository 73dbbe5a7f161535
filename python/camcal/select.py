r"""Model choice (``--model auto``): by cross-validation and residual
structure, not by RMS alone.

A richer model always lowers the RMS. What matters is whether a model is
*adequate* (it leaves no systematic error) and *determined* (the data pin
its parameters down). For each candidate :func:`select_model` computes

* the full calibration (RMS, sigma, undetermined parameters);
* the cross-validation ratio (:func:`camcal.cross_validate`): the
  projection difference of two interleaved halves against the difference
  their uncertainties explain;
* the residual structure (:func:`camcal.crossval.residual_structure`):
  binned mean residuals over the image against their noise expectation.

A candidate passes when its cross-validation ratio is at most
:data:`SELECT_CV_RATIO` and its joint (whitened) cross-validation test is
within its limit, its residual structure within the chi-square
limit (:func:`camcal.crossval.structure_limit`) and every parameter is
determined; the best model is the passing one with the fewest parameters
(ties: lower RMS), unless a richer passing model halves a
cross-validation ratio above 1 (then that one, and so on up the list).

Where the chosen model's last radial term cannot be told from 0
(:func:`camcal.guidance.weak_last_term`: :math:`|k_3| < \sigma_{k_3}` and
:math:`|\rho(k_3, k_2)| > 0.95` for radial3 and brown5, k4 and k3 for
fisheye4), the same model with that term held at 0 is judged too (the
row after it, ``radial3 k3=0``) and chosen instead when it is as good by
the same rule: the nested model with one parameter fewer, whose other
terms are then better determined.

If none passes, no model explains the data to the noise (a systematic
error the models do not hold: the detector, the board's flatness), and a
richer model lowers the score a little by fitting that remainder, with
poorly determined parameters (thin_prism12 on wide_11x8: cx ± 3.9 px,
25 px from the other models). The score is ``max(cv ratio /
SELECT_CV_RATIO, structure / limit)``; among the fits with every parameter
determined (all fits when none is), the one with the fewest parameters
whose score is within :data:`FALLBACK_SCORE` of the best and whose RMS is
within :data:`FALLBACK_RMS` of the best-scoring fit's is taken, and the
table says so.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

from ._flags import as_flag
from .calibration import MODEL_PARAMETERS
from .errors import DegenerateError, InvalidInputError
from .crossval import CONSISTENT_RATIO, cross_validate, residual_structure

#: Cross-validation ratio a candidate must not exceed to count as adequate
#: (that of the verdict of :func:`camcal.compare`).
SELECT_CV_RATIO = CONSISTENT_RATIO

#: When no candidate passes: how much worse than the best score
#: ``max(cv ratio / SELECT_CV_RATIO, structure / limit)``, and than its RMS,
#: a simpler fit may be and still be preferred.
FALLBACK_SCORE = 1.5
FALLBACK_RMS = 1.05

__all__ = ["select_model", "DEFAULT_CANDIDATES", "format_table", "row_label", "SELECT_CV_RATIO"]

#: Candidates in order of complexity; fisheye models join when this camcal
#: build has them (see :data:`camcal.MODEL_PARAMETERS`).
DEFAULT_CANDIDATES = ("none", "radial3", "brown5", "rational8", "thin_prism12", "fisheye4", "double_sphere")


def select_model(object_points, image_points, image_size, candidates=None, *, fit=None, allowed=None,
                 hold_weak_terms=True, **calibrate_kwargs):
    r"""Fits every candidate model and picks one by cross-validation and
    residual structure.

    A candidate passes when every parameter is determined and

    .. math::

        \rho_{cv} \le \rho_{max}, \qquad t_{joint} \le t_{limit}, \qquad
        s \le s_{limit},

    with :math:`\rho_{cv}` the median ratio of the two interleaved halves'
    projection difference to the one their noise explains
    (:func:`camcal.cross_validate`; :math:`\rho_{max}` =
    :data:`SELECT_CV_RATIO`), :math:`t_{joint}` its whitened joint test and
    :math:`s` the binned residual pattern over its noise
    (:func:`camcal.crossval.residual_structure`); the simplest passing
    candidate wins. When none passes, the score
    :math:`\max(\rho_{cv} / \rho_{max},\ s / s_{limit})` decides (the
    module's page gives both rules whole).

    Parameters
    ----------
    object_points, image_points, image_size
        As :func:`camcal.calibrate`.
    candidates : list of str, optional
        Model names; default :data:`DEFAULT_CANDIDATES` that exist in
        :data:`camcal.MODEL_PARAMETERS`.
    fit : callable, optional
        ``fit(model) -> Calibration``: the full-data fit of a candidate
        (default :func:`camcal.calibrate` with ``calibrate_kwargs``), and
        ``fit(model, hold)`` with ``hold`` a dict of lens terms to hold on
        top (``{"k3": 0.0}``) when ``hold_weak_terms`` (a ``fit`` of one
        argument gets no held row). The CLI passes its
        final fit (with outlier rejection), so the table judges exactly the
        calibration that is then reported.
    allowed : collection of str, optional
        The models the choice may fall on (default: every candidate), e.g.
        those an output format can hold. The others are still fitted and
        judged: when no model passes, the best of all sets the mark the
        choice is measured against, so leaving a model out of ``allowed``
        does not turn a poor fit into "the simplest close to the best".
    hold_weak_terms : bool, optional
        Also judge the chosen model with its last radial term held at 0 where
        the data cannot tell that term from 0, and choose it when it is as
        good (default True).
    **calibrate_kwargs
        Passed to :func:`camcal.calibrate` (not ``model``, which is the
        choice: an InvalidInputError, as is an option calibrate does not
        take; ``fix`` holds only ``fx, fy, cx, cy, skew``, which every
        candidate has).

    Returns
    -------
    (best_name, table)
        ``table``: one dict per candidate, ``model``, ``hold`` (the lens
        terms held at 0 beyond ``fix``: ``{}``, or the weak last term of the
        row after the model's own), ``parameters`` (free
        intrinsics), ``rms``, ``sigma``, ``cv_ratio``, ``cv_diff`` (median
        px), ``cv_joint`` and ``cv_joint_limit`` (the whitened test of
        :func:`camcal.compare`), ``structure``, ``undetermined`` (names),
        ``folds`` (the share of the image border the fit folds back over,
        :func:`camcal.undistort.border_beyond_model`; a folding fit is
        chosen only when the alternatives fold too), ``passes``,
        ``chosen``, ``note`` (why not, or the error); plus ``calibration``
        (the full-data fit, or None) and ``cv_error`` when the
        cross-validation was impossible (fewer than 6 views: the model is then
        judged by its residual structure alone). The chosen row's
        ``calibration`` is the fit to use; ``best_name`` is its model (with
        its ``hold``, if any, to pass as ``fix`` for a refit).

    Examples
    --------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)
    >>> best, table = camcal.select_model(data["object_points"], data["image_points"], data["image_size"],
    ...                                   ["none", "radial3", "brown5"])
    >>> best, [row["passes"] for row in table]   # the demo camera's p1, p2, k3 are below this noise
    ('radial3', [False, True, True])
    """
    from .calib import check_calibrate_kwargs

    if "model" in calibrate_kwargs:
        raise InvalidInputError(f"select_model chooses the model: give the models to choose from as candidates "
                                f"(e.g. candidates=[{calibrate_kwargs['model']!r}, ...]), not model=")
    check_calibrate_kwargs(calibrate_kwargs, "select_model")
    kw = dict(calibrate_kwargs)
    fix = kw.get("fix")
    lens = [k for k in fix if k not in ("fx", "fy", "cx", "cy", "skew")] if isinstance(fix, Mapping) else []
    if lens:
        raise InvalidInputError(f"fix {', '.join(lens)}: only fx, fy, cx, cy and skew can be held across the "
                                "candidate models (a distortion coefficient means different things in different "
                                "models); calibrate with one model to hold it")
    if isinstance(candidates, str):  # one name, not its letters
        candidates = [candidates]
    if candidates is None:
        candidates = [m for m in DEFAULT_CANDIDATES if m in MODEL_PARAMETERS]
        candidates += [m for m in MODEL_PARAMETERS if m not in candidates]
    allowed = set(candidates if allowed is None else ([allowed] if isinstance(allowed, str) else allowed))
    if not allowed & set(candidates):
        raise InvalidInputError(f"allowed: none of {sorted(allowed)} is a candidate ({', '.join(candidates)})")
    unknown = [m for m in candidates if m not in MODEL_PARAMETERS]
    if unknown:  # a typo, not a model that failed
        raise InvalidInputError(f"candidates: unknown model{'s' if len(unknown) > 1 else ''} "
                                f"{', '.join(map(repr, unknown))}; use names of {', '.join(MODEL_PARAMETERS)}")
    # a fit of one argument (a model) cannot hold a term: the held row needs fit(model, hold)
    hold_weak_terms = as_flag(hold_weak_terms, "hold_weak_terms") and (fit is None or _takes_hold(fit))
    table = []
    errors = {}  # model -> why it could not be calibrated

    def judge(model, hold=None):
        """The table's row for ``model``, with the lens terms ``hold`` held
        at their values on top of ``fix``."""
        row = _judged(model, hold, object_points, image_points, image_size, fit, kw, errors)
        if model not in allowed:
            row["note"] += " (judged, not chosen: not allowed)"
        return row

    for model in candidates:  # a loop over models
        table.append(judge(model))
    passing = sorted((r for r in table if r["passes"] and r["model"] in allowed),
                     key=lambda r: (r["parameters"], r["rms"]))
    whole = [r for r in passing if not r["folds"]]  # a model valid over the whole image first
    folding = [r for r in passing if r["folds"]] if whole else []
    passing = whole or passing
    if passing:
        best = passing[0]
        for r in passing[1:]:  # a richer model that halves a cross-validation ratio above 1 wins
            if best["cv_ratio"] > 1.0 and r["cv_ratio"] < 0.5 * best["cv_ratio"]:
                best = r
        if hold_weak_terms:
            best = _held_weak_term(best, judge, table, lambda r: r["passes"])
    else:
        scored = [r for r in table if r["calibration"] is not None]
        if not any(r["model"] in allowed for r in scored) and scored:
            raise InvalidInputError(f"none of the allowed models ({', '.join(m for m in candidates if m in allowed)}) "
                                    "could be calibrated; only " + ", ".join(r["model"] for r in scored) + " could")
        if not scored:
            # (both are ValueErrors, as this error was before it had a kind)
            kind = DegenerateError if any(isinstance(e, DegenerateError) for e in errors.values()) else InvalidInputError
            groups = {}  # the same failure (numbers aside) is said once, for all its models
            for m, e in errors.items():
                groups.setdefault(re.sub(r"[-+\d.]+", "#", str(e)), []).append((m, e))
            raise kind("no candidate model could be calibrated: " + "; ".join(
                f"{g[0][0]}{' (and alike: ' + ', '.join(m for m, _ in g[1:]) + ')' if len(g) > 1 else ''}: {g[0][1]}"
                for g in groups.values()))

        def score(r):
            cv = r["cv_ratio"] if math.isfinite(r["cv_ratio"]) else (0.0 if "cv_error" in r else math.inf)
            st = r["structure"] / r["structure_limit"] if math.isfinite(r["structure"]) else math.inf
            return max(cv / SELECT_CV_RATIO, st)

        # A fit with undetermined parameters never beats a determined one.
        pool = [r for r in scored if not r["undetermined"]] or scored
        def rms(r):
            return r["rms"] if math.isfinite(r["rms"]) else math.inf

        def least_of(rows):
            least = min(rows, key=lambda r: (score(r), len(r["undetermined"]), r["parameters"], rms(r)))
            if not math.isfinite(score(least)):  # nothing could be judged: the best fit
                least = min(rows, key=lambda r: (rms(r), r["parameters"]))
            return least

        # No model explains the data to the noise: parameters beyond the
        # simplest near-best fit only chase what is left (and are poorly
        # determined), so the fewest parameters among the allowed fits close
        # to the best of all in both the score and the RMS.
        least = least_of(pool)
        mine = [r for r in pool if r["model"] in allowed] or [r for r in scored if r["model"] in allowed]
        near = [r for r in mine if score(r) <= FALLBACK_SCORE * score(least) and rms(r) <= FALLBACK_RMS * rms(least)]
        whole = [r for r in near if not r["folds"]]  # a model valid over the whole image first
        folding = [r for r in near if r["folds"]] if whole else []
        near = whole or near
        best = min(near, key=lambda r: (r["parameters"], score(r))) if near else least_of(mine)
        if hold_weak_terms:
            best = _held_weak_term(best, judge, table, lambda r: (
                not r["undetermined"] and score(r) <= FALLBACK_SCORE * score(least)
                and rms(r) <= FALLBACK_RMS * rms(least)))
        passed_over = any(r["parameters"] < best["parameters"] for r in folding)
        others = any(r["passes"] for r in table if r["model"] not in allowed)
        if best["passes"]:  # the model with its weak term held passes where no candidate did
            passing = [best]
        else:
            best["note"] += (" (no allowed model passed; the simplest close to the best" if others
                             else " (no model passed; the simplest close to the best")
            best["note"] += ("; simpler ones fold back inside the image)" if passed_over else ")")
    best["chosen"] = True
    if passing:
        passed_over = any(r["parameters"] < best["parameters"] for r in folding)
        best["note"] = "chosen: the simplest adequate model" + (
            " that does not fold back inside the image" if passed_over else "") + (
            f" (no cross-validation: {_why_no_cv(best['cv_error'])})" if "cv_error" in best else "")
    return best["model"], table


def _why_no_cv(error: str) -> str:
    """Why a row has no cross-validation, short where it is the usual
    reason (fewer than 6 views)."""
    return "too few views" if error.startswith("cross-validation needs at least") else error


def _judged(model, hold, object_points, image_points, image_size, fit, kw, errors) -> dict:
    """A row of the table: ``model`` fitted (``fit``, or
    :func:`camcal.calibrate` with ``kw``; the lens terms ``hold`` held on
    top), cross-validated and judged. A fit that fails is a row with its
    error in ``note`` (and in ``errors``)."""
    from .calib import calibrate

    hold = dict(hold or {})
    row = {"model": model, "hold": hold, "parameters": math.nan, "rms": math.nan, "sigma": math.nan,
           "cv_ratio": math.nan, "cv_diff": math.nan, "cv_joint": math.nan, "cv_joint_limit": math.nan,
           "structure": math.nan, "undetermined": [], "passes": False, "chosen": False, "note": "",
           "calibration": None, "folds": 0.0}
    kw = {**kw, "fix": {**(kw.get("fix") or {}), **hold}} if hold else kw
    try:
        if fit is None:
            cal = calibrate(object_points, image_points, image_size, model=model, **kw)
        else:
            cal = fit(model, hold) if hold else fit(model)
        rs = residual_structure(cal)
        row.update(calibration=cal, parameters=len(cal.free_parameters), rms=cal.rms, sigma=cal.sigma,
                   undetermined=[n for n, s in cal.std.items() if not math.isfinite(s)],
                   structure=rs["ratio"], structure_limit=rs["limit"], folds=_folds(cal))
        try:
            cv = cross_validate(object_points, image_points, image_size, model=model, **kw)
            row.update(cv_ratio=cv["median_ratio"], cv_diff=cv["median_diff"], cv_joint=cv["joint_ratio"],
                       cv_joint_limit=cv["joint_limit"])
        except Exception as exc:  # too few views, or a half that cannot be solved
            row["cv_error"] = str(exc)
    except Exception as exc:
        row["note"] = f"failed: {exc}"
        errors[model] = exc
        return row
    problems = []
    if "cv_error" in row:  # judged by the residual structure alone
        pass
    elif not (row["cv_ratio"] <= SELECT_CV_RATIO):
        problems.append(f"halves differ {row['cv_ratio']:.1f}x the noise")
    elif row["cv_joint"] > row["cv_joint_limit"]:
        problems.append(f"halves differ beyond the noise (joint test {row['cv_joint']:.2f} > "
                        f"{row['cv_joint_limit']:.2f})")
    if not (row["structure"] <= row["structure_limit"]):
        problems.append(f"residual pattern {row['structure']:.1f}x the noise")
    if row["undetermined"]:
        problems.append("undetermined: " + ", ".join(row["undetermined"]))
    row["passes"] = not problems
    row["note"] = "; ".join(problems) if problems else "adequate"
    if row["folds"] > 0:
        row["note"] += f"; folds back over {max(1, round(100 * row['folds']))} % of the image border"
    if "cv_error" in row:
        row["note"] += f" (no cross-validation: {row['cv_error']})"
    return row


def _held_weak_term(best, judge, table, good) -> dict:
    """The row to choose instead of ``best`` when its model's last radial
    term cannot be told from 0 (:func:`camcal.guidance.weak_last_term`): the
    same model with that term held at 0, judged by ``judge(model, hold)``
    and inserted after ``best``, if it is ``good`` (as the choice among the
    candidates judges) and folds back no more than ``best``. Else ``best``."""
    from .guidance import weak_last_term

    cal = best["calibration"]
    try:
        weak = weak_last_term(cal) if cal is not None and not best["hold"] else None
    except InvalidInputError:  # not a Calibration (a stand-in fit)
        weak = None
    if weak is None:
        return best
    term, before, r = weak
    row = judge(best["model"], {term: 0.0})
    table.insert(table.index(best) + 1, row)
    if row["calibration"] is None or not good(row) or (row["folds"] and not best["folds"]):
        row["note"] += f" (holding {term} fits worse: not chosen)" if row["calibration"] is not None else ""
        return best
    best["note"] += (f"; {term} = {cal.parameters()[term]:.3g} ± {cal.std[term]:.2g} cannot be told from 0 and "
                     f"trades off with {before} (correlation {r:+.2f}): held at 0 in the next row")
    return row


def _takes_hold(fit) -> bool:
    """Whether ``fit`` can be called as ``fit(model, hold)``."""
    import inspect

    try:
        inspect.signature(fit).bind("model", {})
    except TypeError:
        return False
    except ValueError:  # no signature (a builtin): try it
        return True
    return True


def row_label(row) -> str:
    """A table row's model with its held lens terms: ``radial3 k3=0``."""
    hold = row.get("hold") or {}
    return str(row["model"]) + "".join(f" {k}={v:g}" for k, v in hold.items())


def _folds(cal) -> float:
    """:func:`camcal.undistort.border_beyond_model` of a candidate's fit (0
    where it cannot be told)."""
    from .undistort import border_beyond_model

    try:
        return border_beyond_model(cal)
    except Exception:  # noqa: BLE001 - a preference only
        return 0.0


def format_table(table) -> tuple[list[str], list[list[str]]]:
    """Columns and rows of the comparison table, for printing."""
    def f(x, fmt):
        if not isinstance(x, (int, float)) or isinstance(x, bool) or not math.isfinite(x):
            return "-"
        return format(x, fmt)

    def over(x, limit):  # a value and the limit it passes within
        return f(x, ".2f") if f(limit, ".2f") == "-" or f(x, ".2f") == "-" else f"{f(x, '.2f')}/{f(limit, '.2f')}"

    cols = ["model", "params", "RMS px", "cv ratio", "cv joint/limit", "cv diff px", "structure/limit", "verdict"]
    rows = []
    for r in table:
        n = r.get("parameters")
        rows.append([("* " if r.get("chosen") else "  ") + row_label(r), f(n, "d") if isinstance(n, int) else "-",
                     f(r.get("rms"), ".4f"), f(r.get("cv_ratio"), ".2f"),
                     over(r.get("cv_joint"), r.get("cv_joint_limit")), f(r.get("cv_diff"), ".3f"),
                     over(r.get("structure"), r.get("structure_limit")), str(r.get("note", ""))])
    return cols, rows
