"""Glue between the judging modules and the command line / the report.

``cli.py`` calls :func:`calibrate_and_judge` (model choice, outlier
rejection, capture guidance, projection uncertainty, cross-validation) and
:func:`print_judgement`; ``report.py`` adds :func:`report_sections`. What
the report shows comes from ``Calibration.meta`` keys written here
(``uncertainty``, ``outliers``, ``cross_validation``, ``model_selection``,
``guidance``), so a calibration without them gets no extra sections.
"""

from __future__ import annotations

import html
import math
import re
from pathlib import Path

import numpy as np

from ._arrays import median
from ._files import FORMAT_NAMES, display_names
from ._names import FISHEYE_MODELS

__all__ = ["calibrate_and_judge", "print_judgement", "print_comparison", "report_sections", "cmd_compare",
           "uncertainty_line", "comparison_meta"]


def _clean(x):
    """JSON-safe copy: non-finite floats become None (files stay strict JSON)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _num(x, fmt=".2f"):
    return format(float(x), fmt) if _finite(x) else "—"


def _finite(x):
    return x is not None and isinstance(x, (int, float)) and math.isfinite(float(x))


def uncertainty_line(meta_unc: dict, unit: str = "", *, report: bool = False) -> str:
    """The one-line CLI summary of ``meta["uncertainty"]`` (``report``: as
    the report's sentence)."""
    parts = []
    for key, label in (("infinity", "at infinity"), ("board", "at the board distance")):
        s = meta_unc.get(key)
        if not s:
            continue
        where = label if key == "infinity" else f"at {s['distance']:.3g} {unit}".rstrip()
        if key == "board" and report:
            where += " (the boards' median distance)"
        parts.append(f"{where}: median {s['median']:.3f} px, worst {s['worst']:.3f} px")
    frac = meta_unc.get("covered_fraction")
    if report:
        area = f", {100 * frac:.0f} % of the image" if _finite(frac) else ""
        lead, area = f"Projection uncertainty (1 sigma) over the area the corners covered{area}", ""
    else:
        lead = "projection uncertainty (1 sigma)"
        area = f" (corner area, {100 * frac:.0f} % of the image)" if _finite(frac) else ""
    line = lead + area + ": " + "; ".join(parts)
    if meta_unc.get("undetermined"):
        line += (f"; a lower bound: {', '.join(meta_unc['undetermined'])} undetermined, and the map leaves out "
                 "what the data do not fix")
    return line


def undetermined(calib) -> list[str]:
    """Names of the parameters the data do not determine (infinite std)."""
    return [k for k, v in (calib.std or {}).items() if not _finite(v)]


def _uncertainty_meta(calib) -> dict:
    from .uncertainty import median_board_distance, uncertainty_summary

    out = {}
    inf = uncertainty_summary(calib, distance=None)
    out["infinity"] = {"distance": None, "median": inf["median"], "worst": inf["worst"]}
    out["covered_fraction"] = inf["covered_fraction"]
    out["undetermined"] = undetermined(calib)
    d = median_board_distance(calib)
    if _finite(d) and d > 0:
        b = uncertainty_summary(calib, distance=d)
        out["board"] = {"distance": d, "median": b["median"], "worst": b["worst"]}
    return out


def comparison_meta(res: dict) -> dict:
    """The scalar part of a :func:`camcal.compare` result (for files)."""
    keys = ("median_diff", "worst_diff", "median_expected", "median_ratio", "worst_ratio", "rotation_deg",
            "consistent", "verdict", "structure", "joint_ratio", "joint_limit", "joint_modes")
    out = {k: res[k] for k in keys if k in res}
    if "halves" in res:
        out["halves"] = [list(map(int, h)) for h in res["halves"]]
    return out


def _final_fit(api, obj, img, size, model, args, kw):
    """The reported fit of ``model``: with outlier rejection unless
    ``--keep-outliers``. Returns ``(calibration, kept view indices)``."""
    from .outliers import reject_outliers

    if getattr(args, "keep_outliers", False):
        return api.calibrate(obj, img, size, model=model, **kw), list(range(len(img)))
    calib, report = reject_outliers(obj, img, size, model=model, solver=api.calibrate, **kw)
    return calib, list(report.kept_views)


#: The share of the views (and at least 2) whose drop by the outlier
#: rejection is a warning: more than a bad photo or two.
DROPPED_VIEWS_SHARE = 0.2


#: A kept view whose RMS is this many times the median view's, and at least
#: this many pixels, is named: it fits as no other photo of the set does.
ODD_VIEW_RATIO, ODD_VIEW_MIN_PX = 4.0, 0.05


def _odd_views_warning(calib, names=None) -> str:
    """A warning for kept views that fit much worse than the others (another
    camera's photo of the same size whose corners stay below the outlier
    threshold, a moved board, blur): the outlier rejection judges corners
    against a noise floor and keeps them."""
    rms = [float(np.sqrt(np.mean(np.sum(np.asarray(r, dtype=float).reshape(-1, 2) ** 2, axis=1)))) if len(r) else 0.0
           for r in (calib.residuals or [])]
    if len(rms) < 3:
        return ""
    mid = float(median(np.asarray(rms)))
    if not mid > 0:  # (exact corners)
        return ""
    odd = sorted((i for i, v in enumerate(rms) if v > ODD_VIEW_RATIO * mid and v >= ODD_VIEW_MIN_PX),
                 key=lambda i: -rms[i])
    if not odd:
        return ""
    shown = display_names(names) if names is not None else []

    def name(i):
        return shown[i] if i < len(shown) else f"view {i + 1}"
    which = ", ".join(f"{name(i)} ({rms[i]:.3f} px)" for i in odd[:3]) + (f" and {len(odd) - 3} more"
                                                                         if len(odd) > 3 else "")
    one = len(odd) == 1
    return (f"{which} {'fits' if one else 'fit up to'} {rms[odd[0]] / mid:.0f} times worse than the median view "
            f"({mid:.3f} px RMS): a photo of another camera or setting, a board that moved or bent, or blur? Look "
            f"at {'it' if one else 'them'} (camcal detect --draw), and leave out what is not this camera's view "
            "of a flat board")


def _dropped_views_warning(dropped, n_views: int, names=None) -> str:
    """A warning when the outlier rejection dropped many of the views: they
    disagree with the rest as a whole (another camera or zoom setting), or
    the set has a problem the summary line alone would hide."""
    if len(dropped) < 2 or len(dropped) < DROPPED_VIEWS_SHARE * n_views:
        return ""
    shown = display_names(names) if names is not None else []

    def name(i):
        return shown[i] if i < len(shown) else f"view {i + 1}"
    which = ", ".join(name(d["view"]) for d in dropped[:5]) + (f" and {len(dropped) - 5} more" if len(dropped) > 5
                                                                else "")
    return (f"{len(dropped)} of {n_views} views were dropped as inconsistent with the rest ({which}): if they are "
            "photos of another camera, or of this one at another zoom or focus, calibrate each setting on its "
            "own; otherwise look at them (camcal detect --draw: blur, a moved or bent board)")


#: How the residual-structure warning (:func:`_misfit_warning`) begins; the
#: report does not show the RMS as good with it.
MISFIT_PREFIX = "the residuals have a pattern"


#: Names of the output formats in messages.
def calibrate_and_judge(api, out, obj, img, size, args, fix, names=None, ids=None):
    """The calibration of ``camcal calibrate`` with the judging steps
    (``names``: the views' names; ``ids``: each view's corner ids, which
    name the corners the outlier rejection removes).
    Returns ``(calibration, kept)`` where ``kept`` are the indices of the
    input views still in the calibration. Sets ``args.model`` to the model
    used (``auto`` resolved), and adds to ``fix`` (a dict) the lens term
    ``auto`` holds (:func:`camcal.select.select_model`)."""
    from .guidance import capture_guidance
    from .select import format_table, row_label, select_model

    kw = dict(fix=fix or None, estimate_skew=args.estimate_skew, fix_aspect_ratio=args.fix_aspect_ratio)
    given = set(fix or {})  # the user's holds (auto may add its own below)
    selection = None
    if args.model == "auto":
        out.info(f"choosing the model: fitting the candidates to {len(img)} views and cross-validating")
        from . import io
        from .calibration import MODEL_PARAMETERS
        from .select import DEFAULT_CANDIDATES

        try:
            fmt = io.format_for_path(args.output)
        except Exception:
            fmt = "camcal"
        cannot = {"opencv": {"double_sphere"}, "ros": {"double_sphere", "thin_prism12"}}.get(fmt, set())
        candidates = [m for m in DEFAULT_CANDIDATES if m in MODEL_PARAMETERS]
        # every model is judged; the choice is one the output can hold
        allowed = [m for m in candidates if m not in cannot]
        fits = {}

        def final_fit(model, hold=None):
            """The fit the table judges is the one reported (same outlier rejection)."""
            held = {**kw, "fix": {**(kw["fix"] or {}), **hold}} if hold else kw
            fits[model, tuple(sorted((hold or {}).items()))] = fit = _final_fit(api, obj, img, size, model, args, held)
            return fit[0]

        best, table = select_model(obj, img, size, candidates=candidates, fit=final_fit, allowed=allowed, **kw)
        for r in table:
            if r["model"] not in allowed:
                r["note"] = r["note"].replace("not allowed", f"{FORMAT_NAMES[fmt]} files cannot hold it")
        cols, rows = format_table(table)
        out.info()
        out.table("model comparison (* chosen; cv ratio: difference of two halves / noise, median over the "
                  "image, passes up to 3; cv joint: whitened test; structure: binned residuals / noise; each "
                  "passes up to its limit)", cols, rows, "lrrrrrrl")
        out.info()
        selection = _clean([{k: v for k, v in r.items() if k != "calibration"} for r in table])
        chosen = next(r for r in table if r["chosen"])
        args.model = best
        if chosen["hold"]:  # the weak last term held: the reported fit and the steps below hold it too
            fix.update(chosen["hold"])
            kw["fix"] = fix
        calib, kept = fits[best, tuple(sorted(chosen["hold"].items()))]
        out.info(f"using {row_label(chosen)}: the fit judged in the table ({len(kept)} views)")
    else:
        out.info(f"calibrating {args.model} from {len(img)} views ({sum(len(p) for p in img)} corners)")
        calib, kept = _final_fit(api, obj, img, size, args.model, args, kw)
    if names is not None and (calib.meta or {}).get("outliers") is not None:
        calib.meta["outliers"]["files"] = [str(n) for n in names]
    if ids is not None and (calib.meta or {}).get("outliers") is not None:
        for r in calib.meta["outliers"]["removed"]:  # the corner's col,row on the board, as detect shows it
            r["id"] = [int(v) for v in np.asarray(ids[r["view"]]).reshape(-1, 2)[r["index"]]]
    meta = dict(calib.meta or {})
    if selection is not None:
        meta["model_selection"] = selection
    hint = (meta.get("outliers") or {}).get("hint")
    if hint and selection is None:  # auto has compared the models already
        meta["warnings"] = list(meta.get("warnings") or []) + [hint]
    if selection is not None and not any(r.get("passes") and "not chosen" not in r.get("note", "")
                                         for r in selection):
        chosen = next(r for r in selection if r.get("chosen"))
        why = re.split(r" \(no (allowed )?model passed", chosen["note"])[0]
        which = "no model the output file can hold" if any(r.get("passes") for r in selection) else "no candidate model"
        meta["warnings"] = list(meta.get("warnings") or []) + [
            f"{which} passed the model comparison: {row_label(chosen)}, the simplest close to the best, "
            f"is used ({why}); it does not fit these corners to their noise either, so its standard deviations "
            "are too small (see the model comparison)"]
    dropped = _dropped_views_warning((meta.get("outliers") or {}).get("dropped_views") or [], len(img), names)
    if dropped:
        meta["warnings"] = list(meta.get("warnings") or []) + [dropped]
    odd = _odd_views_warning(calib, [names[i] for i in kept] if names is not None else None)
    if odd:
        meta["warnings"] = list(meta.get("warnings") or []) + [odd]
    if names is not None:
        meta["files"] = [str(names[i]) for i in kept]  # for the guidance's messages; the CLI sets the paths
    # (for the guidance's advice; the CLI stores all the options after)
    meta["options"] = {**(meta.get("options") or {}), "allow_partial": bool(getattr(args, "allow_partial", False))}
    calib.meta = meta
    capture_guidance(calib)
    misfit = _misfit_warning(calib, auto=selection is not None, selection=selection)
    if misfit:
        calib.meta["warnings"] = list(calib.meta.get("warnings") or []) + [misfit]
    fold = _fold_warning(calib)
    if fold:
        calib.meta["warnings"] = list(calib.meta.get("warnings") or []) + [fold]
    held = _held_values_warning(api, calib, obj, img, size, args, kw, mine=given)
    if held:  # first: what the user held explains the warnings after it
        calib.meta["warnings"] = [held] + list(calib.meta.get("warnings") or [])
    try:
        calib.meta["uncertainty"] = _clean(_uncertainty_meta(calib))
    except Exception as exc:  # never fail a calibration for its judgement
        out.warn(f"projection uncertainty not computed: {exc}")
    if getattr(args, "cross_validate", False):
        from .crossval import cross_validate

        try:
            res = cross_validate([obj[i] for i in kept], [img[i] for i in kept], size, model=args.model, **kw)
            calib.meta["cross_validation"] = _clean(comparison_meta(res))
        except Exception as exc:
            out.warn(f"cross-validation not possible: {exc}")
    return calib, kept


#: A held parameter is named when the photos put it this many standard
#: deviations away and holding it raises the RMS by this factor.
HELD_MAX_SIGMAS, HELD_MAX_RMS_RATIO = 5.0, 1.2


def _held_values_warning(api, calib, obj, img, size, args, kw, mine=None) -> str:
    """The warning for held parameters (``--fix``: intrinsics or lens
    terms) or a held aspect ratio fx/fy that the photos contradict: the
    same photos' corners (``obj``, ``img``: all of them, as given to the
    held fit) fitted the same way (the same outlier rejection) with them
    free put them beyond :data:`HELD_MAX_SIGMAS`, and holding them raises
    the RMS beyond :data:`HELD_MAX_RMS_RATIO`. Held intrinsics (and the tie)
    are judged by a fit that frees them and keeps the lens holds, held lens
    terms by one that frees those and keeps the intrinsics held: on a weak
    set, freeing both makes the focal length too loose to contradict a
    wrong one (where both are named, the message says that one wrong hold
    can make the other look wrong). ``mine``: the names the user held (``--model auto``'s own
    hold of a weak term is not judged); all of ``kw["fix"]`` by default.
    Empty where nothing is contradicted (and where a fit fails)."""
    fix = dict(kw.get("fix") or {})
    judged = {k: v for k, v in fix.items() if mine is None or k in mine}
    core = {k: v for k, v in judged.items() if k in ("fx", "fy", "cx", "cy", "skew")}
    lens = {k: v for k, v in judged.items() if k not in core}
    tied = kw.get("fix_aspect_ratio") not in (None, False)
    if not (core or lens or tied) or not calib.object_points:
        return ""
    from .cli import _count

    def refit(names, untie):
        rest = {k: v for k, v in fix.items() if k not in names}
        try:
            free, _ = _final_fit(api, obj, img, size, calib.model, args,
                                 {**kw, "fix": rest or None, **({"fix_aspect_ratio": False} if untie else {})})
        except Exception:  # the held values may be what makes these views calibrate at all
            return None
        return free if calib.rms > HELD_MAX_RMS_RATIO * free.rms else None

    def contradicted(free, held):
        out = []
        for k, v in held.items():
            value, std = free.parameters()[k], free.std.get(k, math.inf)
            if abs(v - value) > HELD_MAX_SIGMAS * std:
                shown = f"{value:.1f} ± {std:.2g}" if k in core else f"{value:.4g} ± {std:.2g}"
                out.append(f"{k} = {v:g} (the photos give {shown})")
        return out

    said = []
    for names, untie in ((core, tied), (lens, False)):
        if not (names or untie):
            continue
        free = refit(names, untie)
        if free is None:
            continue
        far = contradicted(free, names)
        remedy = ["drop it from --fix" if len(far) == 1 else "drop them from --fix"] if far else []
        if untie:
            ratio, free_ratio = calib.fx / calib.fy, free.fx / free.fy
            # (the std of the ratio from those of fx and fy, their correlation left out: an upper bound)
            std = free_ratio * math.hypot(free.std.get("fx", math.inf) / free.fx,
                                          free.std.get("fy", math.inf) / free.fy)
            if abs(ratio - free_ratio) > HELD_MAX_SIGMAS * std:
                far.append(f"the aspect ratio fx/fy = {ratio:.4g} (the photos give {free_ratio:.4f} ± {std:.2g})")
                remedy.append("drop --fix-aspect-ratio")
        if not far:
            continue
        one = len(far) == 1
        it = "it" if one else "them"
        lost = sum(len(p) for p in free.image_points) - sum(len(p) for p in calib.image_points)
        removed = f", and removes {_count(lost, 'more corner')} as outliers" if lost > 0 else ""
        said.append(f"held {', '.join(far)}: holding {it} raises the RMS from {free.rms:.3f} to {calib.rms:.3f} "
                    f"px{removed}; check {'the value' if one else 'the values'}, or leave {it} free "
                    f"({' and '.join(remedy)})")
    if len(said) == 2:
        said.append("each is judged with the other holds kept, so one wrong hold can make another look wrong: "
                    "check the one you are least sure of first")
    return "; ".join(said)


def _fold_warning(calib) -> str:
    """A warning when the lens model stops being valid inside the image (a
    pinhole polynomial that folds back before the corners): projections,
    undistortion and rays there are not the lens's."""
    from .undistort import border_beyond_model

    try:
        beyond = border_beyond_model(calib)
    except Exception:  # never fail a calibration for its judgement
        return ""
    if beyond <= 0:
        return ""
    better = "" if calib.model in FISHEYE_MODELS else "; for a wide lens, try --model fisheye4"
    return (f"the {calib.model} model stops being valid inside the image: its distortion folds back over "
            f"{max(1, round(100 * beyond))} % of the image border, so rays, undistortion and projections there "
            f"are not this lens's (camcal undistort cuts the view to the part it describes); views with corners "
            f"nearer the image corners fit the lens out there{better}")


#: Richer candidates whose residual structure stays above this share of the
#: chosen model's leave "the same pattern" (:func:`_misfit_warning`).
SAME_PATTERN_SHARE = 0.7


def _richer_models_said(selection, ratio: float) -> str:
    """What the model comparison (``selection``, its rows) shows of a
    residual pattern: whether the candidates richer than the chosen one
    leave it too; '' where it cannot tell."""
    from .select import row_label

    chosen = next((r for r in selection if r.get("chosen")), None)
    if chosen is None or not _finite(chosen.get("parameters")):
        return ""
    richer = [r for r in selection if _finite(r.get("parameters")) and r["parameters"] > chosen["parameters"]
              and _finite(r.get("structure")) and _finite(r.get("structure_limit"))]
    if not richer or any(r["structure"] <= r["structure_limit"] for r in richer):
        return ""
    low = min(richer, key=lambda r: r["structure"])
    high = max(r["structure"] for r in richer)
    if low["structure"] >= SAME_PATTERN_SHARE * ratio:
        span = (f"{low['structure']:.1f} to {high:.1f} times" if len(richer) > 1 else
                f"{high:.1f} times with {row_label(low)}")
        return (f"the richer candidate model{'s leave' if len(richer) > 1 else ' leaves'} the same pattern "
                f"({span}, in the model comparison), so a richer lens model does not remove it: check the "
                "board's flatness and the detections (camcal detect --draw)")
    return (f"richer candidate models lower it (to {low['structure']:.1f} times with {row_label(low)}) without "
            "removing it, with terms the data determine less well; if that is the lens, more views out to the "
            "image corners determine them better; else check the board's flatness and the detections (camcal "
            "detect --draw)")


def _misfit_warning(calib, *, auto: bool, selection=None) -> str:
    """The warning for residuals with a pattern beyond their noise (the
    residual-structure test of ``camcal.crossval``, :func:`~camcal.crossval.misfit`):
    the standard deviations assume the model fits,
    and are then too small; with ``selection`` (the rows of ``--model
    auto``'s comparison), what the richer candidates showed. Empty
    otherwise."""
    from .crossval import MISFIT_CAUSES, misfit, residual_structure

    st = residual_structure(calib)
    if not misfit(st):
        return ""
    size = st["rms_px"]
    calib.meta["structure"] = {"ratio": float(st["ratio"]), "limit": float(st["limit"]), "rms_px": size}
    compare = ("the model comparison compared the models" if auto else "--model auto compares the models")
    ratio, limit = float(st["ratio"]), float(st["limit"])
    d = 1  # digits of the ratio: as many as show it above the limit
    while d < 6 and float(f"{ratio:.{d}f}") <= float(f"{limit:.{max(2, d)}f}"):
        d += 1
    then = _richer_models_said(selection, ratio) if selection else ""
    if not then:
        then = (f"{compare}, and if richer ones leave the same pattern, check the board's flatness and the "
                "detections (camcal detect --draw)")
    return (f"{MISFIT_PREFIX} {ratio:.{d}f} times their noise ({size:.3f} px RMS, binned over "
            f"the image; noise alone explains up to {limit:.{max(2, d)}f} times): {MISFIT_CAUSES}, so the standard "
            f"deviations, which assume it does, are too small; {then}")


def print_judgement(out, calib, names=None, unit: str = "") -> None:
    """The judging lines of ``camcal calibrate`` (after the summary)."""
    meta = calib.meta or {}
    if names is None:
        names = (meta.get("outliers") or {}).get("files")
    out.info()
    unc = meta.get("uncertainty")
    if unc:
        out.info(uncertainty_line(unc, unit))
    rep = meta.get("outliers")
    if rep:
        from .outliers import OutlierReport

        r = OutlierReport(**{k: rep[k] for k in OutlierReport.__dataclass_fields__ if k in rep})
        out.info(r.summary())
        for line in r.lines(names)[:30]:
            out.info("  " + line)
        if len(r.lines(names)) > 30:
            out.info(f"  ... and {len(r.lines(names)) - 30} more (all of them in a camcal JSON's meta.outliers and "
                     "in the --report)")
    cv = meta.get("cross_validation")
    if cv:
        # (a verdict that does not show agreement is a warning: --quiet shows it too)
        say = out.info if cv.get("consistent") else out.warn
        say(f"cross-validation (two interleaved halves): median difference {cv['median_diff']:.3f} px, "
            f"{_num(cv.get('median_ratio'))} x the expected (joint test {_num(cv.get('joint_ratio'))}, "
            f"limit {_num(cv.get('joint_limit'))}); {cv['verdict']}")


def print_comparison(out, res: dict, name_a: str = "A", name_b: str = "B") -> None:
    """The output of ``camcal compare``."""
    out.info(f"projection difference {name_a} -> {name_b} over {res.get('area', 'the corner area')}, after fitting a "
             f"{res['rotation_deg']:.3g} degree rotation:")
    if res.get("noise_known", _finite(res.get("median_ratio"))):
        out.info(f"  median {res['median_diff']:.3f} px, worst {res['worst_diff']:.3f} px; "
                 f"expected from the noise {res['median_expected']:.3f} px (median)")
        out.info(f"  ratio: median {res['median_ratio']:.2f}, worst {res['worst_ratio']:.2f}; joint test "
                 f"{_num(res.get('joint_ratio'))} (limit {_num(res.get('joint_limit'))}, "
                 f"{res.get('joint_modes', 0)} noise modes)")
    else:
        out.info(f"  median {res['median_diff']:.3f} px, worst {res['worst_diff']:.3f} px; expected from the "
                 "noise: unavailable (a file without covariance, e.g. OpenCV or ROS)")
    out.info(f"verdict: {res['verdict']}")


def shared_photos(a, b) -> list[str]:
    """The views of ``a`` that are photos ``b`` used too, named by their
    file (else "view N"): a view at least half of whose corners are, to the
    last digit, corners of ``b`` (the same photo and detector give the same
    corners; two photos never do; file names can repeat across folders)."""
    theirs = {tuple(p) for v in b.image_points for p in np.asarray(v, dtype=float).reshape(-1, 2)}
    files = list((a.meta or {}).get("files") or [])
    shared = []
    for i, v in enumerate(a.image_points):
        pts = np.asarray(v, dtype=float).reshape(-1, 2)
        if len(pts) and 2 * sum(tuple(p) in theirs for p in pts) >= len(pts):
            shared.append(str(files[i]) if i < len(files) and files[i] else f"view {i + 1}")
    return shared


def cmd_compare(args, out) -> int:
    """``camcal compare A B``: exit 0 when consistent (without
    uncertainties: when the projections are identical), 1 when not, 3 when
    the two cannot be compared (other image sizes)."""
    from . import io
    from .crossval import compare

    from .cli import EXIT_INPUT, UNDISTORTED_CAMERA, UNDISTORTED_PREFIX, CliError, _count
    from .errors import InvalidInputError

    with out.warnings_shown():
        a, b = io.load(args.first), io.load(args.second)
    try:
        with np.errstate(invalid="ignore", divide="ignore"):  # NaN where a file has no uncertainty
            res = compare(a, b)
    except InvalidInputError as exc:  # not comparable (image sizes): a files problem, not "inconsistent"
        raise CliError(f"{args.first} and {args.second} cannot be compared: {exc}", EXIT_INPUT) from None
    print_comparison(out, res, str(args.first), str(args.second))
    shared = shared_photos(a, b) if not res["verdict"].startswith("identical") else []  # (the same file twice)
    if shared:
        out.warn(f"{args.first} and {args.second} share {_count(len(shared), 'photo')} (e.g. {Path(shared[0]).name}): "
                 "the expected difference assumes independent photos, and the noise of shared ones cancels, so it "
                 "is too large and a 'consistent' verdict is weaker than it says; the difference itself is that "
                 "of the models or settings. Compare calibrations of different photos to test the noise")
    rectified = [name for name, c in ((args.first, a), (args.second, b))
                 if str(c.stop_reason or "").startswith(UNDISTORTED_PREFIX)]
    if len(rectified) == 1 and not res["verdict"].startswith("identical"):
        out.warn(f"{rectified[0]} is the camera of undistorted images (as camcal undistort writes it, to "
                 f"{UNDISTORTED_CAMERA}: a pinhole without distortion, with the new camera matrix), not a calibration "
                 "of the photos: it "
                 "describes the undistorted images, so it differs from the photos' calibration by the lens "
                 "distortion and the chosen view")
    for name, c in ((args.first, a), (args.second, b)):
        und = undetermined(c)
        if und and res.get("noise_known", True):
            out.warn(f"{name}: {', '.join(und)} undetermined: the expected difference leaves out what the data do "
                     "not fix, so it is a lower bound")
    return 0 if res["consistent"] else 1


# --------------------------------------------------------------------------
# report sections
# --------------------------------------------------------------------------

#: Contour levels of the uncertainty maps (px), 1-2-5 steps.
_MAP_LEVELS = tuple(m * 10.0 ** e for e in range(-3, 3) for m in (1, 2, 5))


def _map_figure(ctx, maps, titles, polygon, label):
    """The maps side by side on one logarithmic colour scale (the values
    span decades, from the covered area to the extrapolated corners), with
    labelled contours at 1-2-5 steps."""
    from matplotlib.colors import LogNorm, Normalize

    from .report import _halo

    c = ctx.calibration
    w, h = c.image_size
    values = np.concatenate([m[np.isfinite(m) & (m > 0)].ravel() for m in maps])
    vmax = float(values.max()) if len(values) else 1.0
    vmin = max(float(values.min()), vmax / 1e3) if len(values) else 0.1
    norm = LogNorm(vmin, vmax) if vmax > 3 * vmin else Normalize(0.0, vmax)
    levels = [lv for lv in _MAP_LEVELS if vmin < lv < vmax]
    with ctx.style():
        fig = ctx.figure(4.2 * len(maps) + 0.6, 3.3 * h / w + 0.9)
        axes = fig.subplots(1, len(maps), squeeze=False)[0]
        for ax, m, title in zip(axes, maps, titles):
            ax.grid(False)
            im = ax.imshow(m, extent=(-0.5, w - 0.5, h - 0.5, -0.5), cmap="magma_r", norm=norm,
                           interpolation="bilinear", aspect="equal")
            if levels and np.isfinite(m).sum() >= 4:
                u = np.linspace(0.0, w - 1.0, m.shape[1])
                v = np.linspace(0.0, h - 1.0, m.shape[0])
                cs = ax.contour(u, v, np.where(np.isfinite(m), m, np.nan), levels=levels, colors="#334155",
                                linewidths=0.6)
                _halo(ax.clabel(cs, fmt=lambda x: f"{x:g}", fontsize=6, inline=True))
            if polygon is not None and len(polygon) >= 3:
                p = np.vstack([polygon, polygon[:1]])
                ax.plot(p[:, 0], p[:, 1], "-", color="#2563eb", lw=1.2)
            ax.set_xlim(-0.5, w - 0.5)
            ax.set_ylim(h - 0.5, -0.5)
            ax.set_title(title)
            ax.set_xlabel("u [px]")
        axes[0].set_ylabel("v [px]")
        from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

        bar = fig.colorbar(im, ax=list(axes), shrink=0.85)
        bar.set_label(label)
        if isinstance(norm, LogNorm):  # ticks at 1-2-5 steps, as the contours, and at both ends
            ticks = sorted({vmin, vmax, *levels})  # (the ends labelled to 2 digits)
            if len(ticks) >= 3:
                bar.set_ticks(ticks)
            else:
                bar.ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            bar.ax.yaxis.set_minor_formatter(NullFormatter())
        bar.ax.yaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:.2g}"))
        return ctx.img(fig, label)


def _section_uncertainty(ctx):
    c = ctx.calibration
    unc = (c.meta or {}).get("uncertainty")
    if not unc or len(c.rvecs) == 0:
        return None
    from .uncertainty import uncertainty_summary

    try:
        inf = uncertainty_summary(c, distance=None)
        maps, titles = [inf["map"]], ["at infinity"]
        board = unc.get("board")
        if board:
            b = uncertainty_summary(c, distance=board["distance"])
            maps.append(b["map"])
            titles.append(f"at {board['distance']:.3g} {ctx.unit} (the boards' median distance)")
        img = _map_figure(ctx, maps, titles, inf["polygon"], "1-sigma projection uncertainty [px]")
    except Exception as exc:
        return f"<p class='note'>The uncertainty could not be computed: {html.escape(str(exc))}</p>"
    line = html.escape(uncertainty_line(unc, ctx.unit, report=True))
    return (f"<p>{line}.</p><figure>{img}<figcaption>How far the projection of a fixed point can move if the "
            "calibration were repeated with new noise (1 sigma, worst direction), including the uncertainty of "
            "the camera's own pose relative to the boards. The colour scale is logarithmic, the contours are "
            "labelled in px. The blue outline is the area the corners covered; outside it the model is "
            "extrapolated.</figcaption></figure>")


def _section_outliers(ctx):
    rep = (ctx.calibration.meta or {}).get("outliers")
    if not rep:
        return None
    from .outliers import OutlierReport

    r = OutlierReport(**{k: rep[k] for k in OutlierReport.__dataclass_fields__ if k in rep})
    files = rep.get("files")
    names = display_names(files) if files else None
    rows = "".join(f"<li>{html.escape(line)}</li>" for line in r.lines(names))
    body = f"<p>{html.escape(r.summary())}.</p>"
    if rows:
        body += f"<ul>{rows}</ul>"
    body += ("<p class='note'>A corner is removed when its residual exceeds k robust sigmas (from the median "
             "absolute deviation, at least 0.05 px), k chosen so that a clean set loses no corner with "
             "probability 0.999; the problem is re-solved until the set no longer changes. A view with more than "
             "a quarter of its corners outside the noise is dropped.</p>")
    return body + _outlier_crops(ctx, rep)


#: How many removed corners the report shows enlarged, and the half side of
#: each crop (pixels of the photo).
MAX_CROPS, CROP_HALF = 12, 20


def _outlier_crops(ctx, rep: dict) -> str:
    """The removed corners with the largest residuals, each in a crop of its
    photo at full resolution, with where the calibration projects it: a
    detection gone wrong, or a corner the model cannot fit, tells itself.
    Only where the photos can be read again (``meta["files"]``)."""
    from .detect import read_image
    from .errors import ImageError
    from .geometry import project_points
    from .report import BLUE, RED

    c = ctx.calibration
    files = list((c.meta or {}).get("files") or [])
    square = (c.meta or {}).get("square")
    kept = {int(v): i for i, v in enumerate(rep.get("kept_views") or [])}
    removed = [r for r in rep.get("removed") or [] if r.get("uv") is not None and r.get("reason") != "view dropped"
               and kept.get(int(r.get("view", -1)), len(files)) < len(files)]
    removed = sorted(removed, key=lambda r: -float(r.get("residual") or 0.0))[:MAX_CROPS]
    photos: dict = {}
    tiles = []
    with ctx.style():
        for r in removed:
            i = kept[int(r["view"])]
            if i not in photos:
                try:
                    photos[i] = read_image(files[i]) if files[i] else None
                except (ImageError, OSError):  # moved or changed since: no crop
                    photos[i] = None
            photo = photos[i]
            if photo is None:
                continue
            u, v = (float(x) for x in r["uv"])
            x0, y0 = int(round(u)) - CROP_HALF, int(round(v)) - CROP_HALF
            side = 2 * CROP_HALF + 1
            crop = np.zeros((side, side), dtype=np.uint8)  # (black beyond the photo's edge)
            ys = slice(max(y0, 0), min(y0 + side, photo.shape[0]))
            xs = slice(max(x0, 0), min(x0 + side, photo.shape[1]))
            crop[ys.start - y0:ys.stop - y0, xs.start - x0:xs.stop - x0] = photo[ys, xs]
            fig = ctx.figure(1.7, 1.7, layout=None)
            ax = fig.add_axes((0, 0, 1, 1))
            ax.set_axis_off()
            ax.imshow(crop, cmap="gray", vmin=0, vmax=255, interpolation="nearest",
                      extent=(x0 - 0.5, x0 + side - 0.5, y0 + side - 0.5, y0 - 0.5))
            ax.plot([u], [v], "x", color=RED, ms=9, mew=1.8)
            if r.get("id") is not None and square is not None and i < len(c.rvecs):
                X = np.array([[r["id"][0] * float(square), r["id"][1] * float(square), 0.0]])
                pu, pv = np.asarray(project_points(X, c.rvecs[i], c.tvecs[i], c), dtype=float).reshape(2)
                ax.plot([pu], [pv], "+", color=BLUE, ms=11, mew=1.8, clip_on=True)
            ax.set_xlim(x0 - 0.5, x0 + side - 0.5)
            ax.set_ylim(y0 + side - 0.5, y0 - 0.5)
            which = f"corner {r['id'][0]},{r['id'][1]}" if r.get("id") is not None else f"corner {r['index']}"
            img = ctx.img(fig, f"view {i + 1}, removed {which}", dpi=100, css_class="thumb")
            tiles.append(f"<figure class='tile'>{img}<figcaption><b>{i + 1}</b> {which}<span>"
                         f"{float(r.get('residual') or math.nan):.2f} px</span></figcaption></figure>")
    if not tiles:
        return ""
    return (f"<p class='note'>The removed corners with the largest residuals, each in a {2 * CROP_HALF + 1} px "
            "square of its photo at full resolution. Red ×: where the detector found the corner; blue +: where the "
            "calibration projects it, where that lies inside the square (col,row: the corner's column and row on the "
            "board). A red × on the board's "
            "corner is a detection the model cannot fit (a richer model may: --model auto); one off it is a "
            "detection gone wrong, rightly removed.</p>"
            f"<div class='grid crops'>{''.join(tiles)}</div>")


def _section_cross_validation(ctx):
    cv = (ctx.calibration.meta or {}).get("cross_validation")
    if not cv:
        return None
    ok = cv.get("consistent")
    cls = "ok" if ok else "warnings"
    return (f"<p>Two calibrations from interleaved halves of the views differ by a median "
            f"{cv['median_diff']:.3f} px (worst {cv['worst_diff']:.3f} px) over the corner area after fitting a "
            f"common rotation of {cv['rotation_deg']:.3g}°; their uncertainties explain "
            f"{cv['median_expected']:.3f} px (ratio {cv['median_ratio']:.2f}). Whitened by the full covariance of "
            f"the difference, the joint test gives {_num(cv.get('joint_ratio'))} against a limit of "
            f"{_num(cv.get('joint_limit'))}.</p>"
            f"<p class='{cls}'>{html.escape(str(cv['verdict']))}</p>")


def _section_model_selection(ctx):
    rows = (ctx.calibration.meta or {}).get("model_selection")
    if not rows:
        return None
    from .select import format_table

    from .select import SELECT_CV_RATIO

    cols, cells = format_table([dict(r) for r in rows])
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    last = len(cols) - 1  # the verdict, in words; the others are numbers but the model's name

    def cell(k, x):
        text = html.escape(str(x).strip().removeprefix("* "))
        return f"<td class='name'>{text}</td>" if k in (0, last) else f"<td class='num'>{text}</td>"

    body = "".join(("<tr class='hi'>" if r.get("chosen") else "<tr>")
                   + "".join(cell(k, x) for k, x in enumerate(c)) + "</tr>" for r, c in zip(rows, cells))
    return (f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
            f"<p class='note'>The chosen model is highlighted. cv ratio: the projection difference of two "
            f"calibrations from interleaved halves of the views over the difference their noise explains, median "
            f"over the image (passes up to {SELECT_CV_RATIO:g}); cv joint: the same difference whitened by its "
            "covariance, against its chi-square limit; cv diff: the median difference itself; structure: the "
            "binned mean residuals over their noise expectation, against its limit. The simplest model that "
            "passes all of them is chosen, not the lowest RMS; where none passes, the simplest whose score (the "
            "larger of cv ratio and structure, each over its limit) and RMS are close to the best-scoring "
            "fit's.</p>")


def _get(d, key, default):
    v = d.get(key)
    return default if v is None else v


def _section_guidance(ctx):
    g = (ctx.calibration.meta or {}).get("guidance")
    if not g:
        return None
    codes = list(_get(g, "codes", []))
    tilts = np.asarray(_get(g, "tilts_deg", []), dtype=float).reshape(-1)
    cells = np.asarray(_get(g, "cells", np.zeros((3, 3))), dtype=float).reshape(3, 3)
    parts = [f"<p>Covered area (convex hull of the corners): {100 * float(g.get('covered_fraction', 0)):.0f} % "
             f"of the image. Board tilts: median {median(tilts) if tilts.size else 0:.0f}°, largest "
             f"{np.max(tilts) if tilts.size else 0:.0f}°.</p>"]
    head = "<tr><th></th><th>left</th><th>centre</th><th>right</th></tr>"
    grid = "".join(f"<tr><th>{side}</th>" + "".join(f"<td class='num'>{int(v)}</td>" for v in row) + "</tr>"
                   for side, row in zip(("top", "middle", "bottom"), cells))
    parts.append(f"<p class='note'>Corners per ninth of the image:</p><table>{head}{grid}</table>")
    names = list(_get(g, "correlation_names", []))
    corr = np.asarray(_get(g, "correlation", []), dtype=float)
    core = [i for i, n in enumerate(names) if n in ("fx", "fy", "cx", "cy", "skew")]
    if core and corr.shape == (len(names), len(names)):
        head = "".join(f"<th>{html.escape(names[j])}</th>" for j in range(len(names)))
        body = "".join(f"<tr><td class='name'>{html.escape(names[i])}</td>" +
                       "".join(f"<td class='num'>{corr[i, j]:+.3f}</td>" for j in range(len(names))) + "</tr>"
                       for i in core)
        parts.append(f"<p class='note'>Correlation of the free intrinsics (rows: focal length and principal "
                     f"point):</p><table><thead><tr><th></th>{head}</tr></thead><tbody>{body}</tbody></table>")
    if codes:
        parts.append("<p class='note'>The findings are listed under Warnings in the summary.</p>")
    elif (ctx.calibration.meta or {}).get("warnings"):  # (the model's and the fit's, which can ask for views too)
        parts.append("<p class='note'>The capture checks (coverage, tilts, the number and spread of the views) "
                     "found no problem of their own; the warnings in the summary, about the model and the fit, "
                     "can still ask for other views.</p>")
    else:
        parts.append("<p class='ok'>No capture problems found.</p>")
    return "".join(parts)


def report_sections(Section) -> list:
    """The judging sections, built with report's ``Section`` class."""
    return [
        Section("model-choice", "Model choice", _section_model_selection),
        Section("uncertainty", "Projection uncertainty", _section_uncertainty),
        Section("outliers", "Outliers", _section_outliers),
        Section("cross-validation", "Cross-validation", _section_cross_validation),
        Section("guidance", "Capture guidance", _section_guidance),
    ]
