"""A calibration report: one self-contained HTML file.

Figures are matplotlib PNGs inlined as base64, the CSS is inline and the only
script is a few inline lines: the file opens offline and can be mailed.

The report is a list of sections, :data:`SECTIONS`; each is a
:class:`Section` whose builder takes a :class:`ReportContext` and returns
the HTML body of the section. Add a section by appending (or inserting) a
``Section`` to :data:`SECTIONS`, or pass ``sections=`` to
:func:`write_report`.

Example
-------
>>> import camcal
>>> from camcal.report import write_report
>>> data = camcal.synth.render_dataset(4)                  # rendered photos
>>> found = camcal.detect_chessboards(data["images"], (9, 6))
>>> cal = camcal.calibrate([d.object_points(0.03) for d in found], [d.corners for d in found], (1280, 960))
>>> write_report(cal, "report.html", images=data["images"])   # thumbnails of the photos
PosixPath('report.html')
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import io as _io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ._files import display_names
from .calibration import DIST_NAMES, DIST_ORDER, FISHEYE_MODELS, MODEL_PARAMETERS, Calibration
from .errors import InvalidInputError

__all__ = ["write_report", "render_report", "Section", "ReportContext", "SECTIONS",
           "distort_normalized", "project_points", "rodrigues", "distortion_displacement",
           "radial_mapping", "fisheye_deviation"]

# One colour scheme for the page and the plots.
INK = "#1f2937"
MUTED = "#6b7280"
GRID = "#e5e7eb"
BLUE = "#2563eb"
ORANGE = "#ea580c"
GREEN = "#059669"
RED = "#dc2626"
VIEW_CMAP = "viridis"

#: A view's RMS below this is never flagged as "well above the rest" (px).
HIGH_VIEW_RMS_PX = 0.1

# --------------------------------------------------------------------------
# camera model in numpy (OpenCV order), for the plots
# --------------------------------------------------------------------------


def rodrigues(rvec) -> np.ndarray:
    """Rotation matrix of a Rodrigues vector:
    ``R = I + sin(t) K + (1 - cos(t)) K^2``, ``t = |rvec|``, ``K = [k]x``."""
    rvec = np.asarray(rvec, dtype=float).reshape(3)
    theta = np.linalg.norm(rvec)
    if theta < 1e-12:
        return np.eye(3)
    k = rvec / theta
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(theta) * Kx + (1 - math.cos(theta)) * (Kx @ Kx)


def distort_normalized(x, y, dist, *, model: str | None = None):
    """Apply lens distortion to normalised image coordinates.

    OpenCV's model (dist = k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4, shorter
    vectors padded with zeros)::

        x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
              + 2 p1 x y + p2 (r^2 + 2 x^2) + s1 r^2 + s2 r^4
        y_d = y (...) + p1 (r^2 + 2 y^2) + 2 p2 x y + s3 r^2 + s4 r^4

    For ``model="fisheye4"`` cv::fisheye's ``theta_d = theta (1 + k1 theta^2
    + ... + k4 theta^8)``, ``x_d = theta_d / r x``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    d = np.zeros(12)
    dist = np.asarray(dist, dtype=float).reshape(-1)
    r2 = x * x + y * y
    if model is not None and str(model).startswith("fisheye"):
        k = np.zeros(4)
        k[: min(4, len(dist))] = dist[:4]
        r = np.sqrt(r2)
        th = np.arctan(r)
        th2 = th * th
        thd = th * (1 + th2 * (k[0] + th2 * (k[1] + th2 * (k[2] + th2 * k[3]))))
        scale = np.where(r > 1e-12, thd / np.maximum(r, 1e-12), 1.0)
        return x * scale, y * scale
    d[: min(12, len(dist))] = dist[:12]
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = d
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r2 * r2
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r2 * r2
    return xd, yd


def double_sphere_normalized(Xc, dist):
    """Usenko et al.'s double sphere model: camera points -> ``(m_x, m_y)``
    with ``u = fx m_x + skew m_y + cx``; ``dist = (xi, alpha)``::

        d1 = |X|,  d2 = sqrt(x^2 + y^2 + (xi d1 + z)^2)
        m = (x, y) / (alpha d2 + (1 - alpha) (xi d1 + z))
    """
    Xc = np.asarray(Xc, dtype=float).reshape(-1, 3)
    xi, alpha = (list(np.asarray(dist, dtype=float).reshape(-1)) + [0.0, 0.0])[:2]
    x, y, z = Xc[:, 0], Xc[:, 1], Xc[:, 2]
    d1 = np.sqrt(x * x + y * y + z * z)
    zz = xi * d1 + z
    d2 = np.sqrt(x * x + y * y + zz * zz)
    den = alpha * d2 + (1 - alpha) * zz
    with np.errstate(divide="ignore", invalid="ignore"):
        return x / den, y / den


def project_points(object_points, rvec, tvec, K, dist, *, model: str | None = None) -> np.ndarray:
    """Project board points to pixels (numpy version of
    ``camcal.project_points``): ``u = fx x_d + skew y_d + cx``,
    ``v = fy y_d + cy``."""
    X = np.asarray(object_points, dtype=float).reshape(-1, 3)
    Xc = X @ rodrigues(rvec).T + np.asarray(tvec, dtype=float).reshape(3)
    if model == "double_sphere":
        xd, yd = double_sphere_normalized(Xc, dist)
    else:
        x, y = Xc[:, 0] / Xc[:, 2], Xc[:, 1] / Xc[:, 2]
        xd, yd = distort_normalized(x, y, dist, model=model)
    K = np.asarray(K, dtype=float)
    return np.c_[K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]]


def distortion_displacement(calibration: Calibration, *, step: float | None = None):
    """How far lens distortion moves each pixel of the photo from where an
    ideal pinhole camera with the same ``K`` images its ray.

    Returns ``(u, v, du, dv)`` on a grid over the image: the photo's pixel
    ``(u, v)`` sees the ray that the pinhole images at ``(u - du, v - dv)``
    (the undistorted pixel, :func:`camcal.undistort_points`); NaN where the
    model describes no ray (beyond a pinhole model's fold, where its
    distortion turns back), so the map covers the photo, its border too.
    """
    from .geometry import undistort_points

    c = calibration
    w, h = c.image_size
    if step is None:
        step = max(w, h) / 120
    u, v = np.meshgrid(np.arange(0, w + step / 2, step), np.arange(0, h + step / 2, step))
    ideal = np.asarray(undistort_points(np.c_[u.ravel(), v.ravel()], c.K, c.dist, model=c.model), dtype=float)
    return u, v, u - ideal[:, 0].reshape(u.shape), v - ideal[:, 1].reshape(u.shape)


# --------------------------------------------------------------------------
# sections
# --------------------------------------------------------------------------

@dataclass
class ReportContext:
    """What a section builder sees: the calibration, the views' photos as
    8-bit thumbnails (gray or RGB, longer side at most :data:`THUMB_SIDE`;
    None for a view without one; ``images`` None without photos), and
    helpers to make figures consistent."""

    calibration: Calibration
    images: Sequence[np.ndarray] | None = None
    extra: dict = field(default_factory=dict)

    @property
    def n_views(self) -> int:
        return len(self.calibration.rvecs)

    @property
    def unit(self) -> str:
        return str((self.calibration.meta or {}).get("unit") or "board units")

    def file_name(self, i: int) -> str:
        """View ``i``'s photo as the tables name it (:func:`camcal._files.display_names`)."""
        files = [str(f) if f else "" for f in (self.calibration.meta or {}).get("files") or []]
        if not (i < len(files) and files[i]):
            return f"view {i + 1}"
        named = [f for f in files if f]
        if self.extra.get("_names", (None,))[0] != named:  # (computed once for the report's views)
            self.extra["_names"] = (named, display_names(named))
        return self.extra["_names"][1][sum(1 for f in files[:i] if f)]

    def figure(self, width: float = 7.0, height: float = 4.0, **kwargs):
        """A matplotlib Figure (no pyplot, no global state) in the report style."""
        from matplotlib.figure import Figure

        kwargs.setdefault("layout", "constrained")
        fig = Figure(figsize=(width, height), **kwargs)
        return fig

    def style(self):
        """A ``matplotlib.rc_context`` with the report's fonts and colours."""
        import matplotlib

        return matplotlib.rc_context({
            "font.family": "sans-serif",
            "font.size": 9,
            "axes.edgecolor": MUTED,
            "axes.labelcolor": INK,
            "axes.titlesize": 10,
            "axes.titleweight": "bold",
            "axes.grid": True,
            "grid.color": GRID,
            "grid.linewidth": 0.6,
            "axes.axisbelow": True,
            "axes.spines.top": False,
            "axes.spines.right": False,
            "xtick.color": MUTED,
            "ytick.color": MUTED,
            "text.color": INK,
            "figure.facecolor": "white",
            "savefig.facecolor": "white",
        })

    def img(self, fig, alt: str, *, dpi: int = 110, css_class: str = "fig", photo: bool = False) -> str:
        """The figure as an inline ``<img>``: base64 PNG, or JPEG for
        ``photo=True`` (thumbnails of photographs are 5-10x smaller)."""
        buf = _io.BytesIO()
        fmt = "png"
        if photo:
            try:
                fig.savefig(buf, format="jpeg", dpi=dpi, pil_kwargs={"quality": 82})
                fmt = "jpeg"
            except (ValueError, ImportError):  # no Pillow: PNG
                buf = _io.BytesIO()
        size = ""
        if fmt == "png":
            # twice the pixels, shown at the size of dpi: sharp on a high-density screen and when zoomed in
            scale = 1 if photo else 2
            fig.savefig(buf, format="png", dpi=dpi * scale, bbox_inches="tight" if not photo else None,
                        pad_inches=0.08)
            width = int.from_bytes(buf.getvalue()[16:20], "big")  # (the PNG's IHDR)
            size = f' width="{width // scale}"' if scale > 1 else ""
        data = base64.b64encode(buf.getvalue()).decode("ascii")
        return f'<img class="{css_class}" alt="{html.escape(alt)}" src="data:image/{fmt};base64,{data}"{size}>'


@dataclass
class Section:
    """A report section: ``<section id=id><h2>title</h2> builder(ctx)</section>``.
    A builder returning None leaves the section out."""

    id: str
    title: str
    build: Callable[[ReportContext], str | None]


def _fmt(x, digits: int = 4) -> str:
    """A number for people: ``digits`` significant digits, — for NaN."""
    x = float(x)
    if math.isnan(x):
        return "—"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.{digits}g}"


def fmt_estimate(x, std, digits: int = 6) -> str:
    """An estimate for people: ``digits`` significant digits, and as many
    decimals as its standard deviation ``std`` needs (down to std's second
    significant digit: 1050.004 ± 0.0495, not 1050), trailing zeros kept.
    Without a finite ``std``: ``digits`` significant digits.

    Examples
    --------
    >>> from camcal.report import fmt_estimate
    >>> fmt_estimate(1050.0035, 0.0495), fmt_estimate(1050.0, 0.0495), fmt_estimate(-0.21000003, 0.000128)
    ('1050.004', '1050.000', '-0.210000')
    >>> fmt_estimate(1050.0035, float("inf"))
    '1050'
    """
    x, std = float(x), float(std)
    if not (math.isfinite(x) and math.isfinite(std) and std > 0):
        return _fmt(x, digits)
    decimals = 1 - math.floor(math.log10(std))  # std's second significant digit
    if x != 0:
        decimals = max(decimals, digits - 1 - math.floor(math.log10(abs(x))))
    return f"{x:.{min(max(decimals, 0), 15)}f}"


def _rms(x) -> str:
    """An RMS in px, as the command line prints it (4 decimals), — for NaN."""
    x = float(x)
    return f"{x:.4f}" if math.isfinite(x) else "—"


def _px(x) -> str:
    x = float(x)
    return f"{x:.3f} px" if math.isfinite(x) else "—"


def _nice_down(x: float) -> float:
    """The largest 1-2-5 number not above ``x``."""
    if not x > 0 or not math.isfinite(x):
        return 1.0
    e = 10 ** math.floor(math.log10(x))
    return max(m * e for m in (1, 2, 5) if m * e <= x * (1 + 1e-12))


def _no_views(ctx: ReportContext) -> str | None:
    if ctx.n_views == 0 or not ctx.calibration.image_points:
        return '<p class="note">This calibration file holds no per-view data (it was loaded from a format that ' \
               'stores only the camera model).</p>'
    return None


def _model_terms(c: Calibration) -> str:
    """The model's lens terms, those held marked: ``k1, k2 (k3 held)``."""
    terms = MODEL_PARAMETERS.get(c.model, ())
    free = [t for t in terms if t not in (c.fixed or {})]
    held = [t for t in terms if t in (c.fixed or {})]
    text = ", ".join(free) if free else ("no distortion" if not terms else "none free")
    return text + (f" ({', '.join(held)} held)" if held else "")


def _summary(ctx: ReportContext) -> str:
    c = ctx.calibration
    meta = c.meta or {}
    n_points = sum(len(p) for p in c.image_points)
    pattern = meta.get("pattern")
    board_v, board_s = "—", ""
    if pattern is not None:
        board_v, board_s = f"{int(pattern[0])}×{int(pattern[1])}", "inner corners"
        if meta.get("square") is not None:
            board_s += f", {_fmt(meta['square'])} {html.escape(str(meta.get('unit', '')))} squares"
    rms_class = "good" if c.rms < 0.5 else ("warn" if c.rms < 1.5 else "bad") if math.isfinite(c.rms) else ""
    rms_note = "reprojection, all points"
    from .judge import MISFIT_PREFIX  # (a small RMS of a model that does not fit is not good)

    if rms_class == "good" and any(str(w).startswith(MISFIT_PREFIX) for w in meta.get("warnings") or []):
        rms_class, rms_note = "warn", "reprojection; the residuals have a pattern (see Warnings)"
    cards = [
        ("Model", html.escape(str(c.model)), _model_terms(c)
         + ("; chosen by --model auto (see Model choice)" if meta.get("model_selection") else "")),
        ("Image", f"{c.image_size[0]}×{c.image_size[1]}", "pixels"),
        ("RMS error", f'<span class="{rms_class}">{_rms(c.rms)} px</span>', rms_note),
        ("Noise sigma", _px(c.sigma), "per coordinate, dof-corrected"),
        ("Views", str(ctx.n_views), f"{n_points} corners"),
        ("Board", board_v, board_s),
        ("Iterations", str(c.iterations), html.escape(str(c.stop_reason or "—"))),
    ]
    out = ['<div class="cards">']
    for title, value, sub in cards:
        long = " long" if len(html.unescape(re.sub(r"<[^>]*>", "", value))) > 10 else ""  # "double_sphere"
        out.append(f'<div class="card"><div class="k">{title}</div><div class="v{long}">{value}</div>'
                   f'<div class="s">{sub}</div></div>')
    out.append("</div>")
    warnings = list(meta.get("warnings") or [])
    if warnings:
        out.append('<div class="warnings"><strong>Warnings</strong><ul>')
        out += [f"<li>{html.escape(str(w))}</li>" for w in warnings]
        out.append("</ul></div>")
    else:
        out.append('<p class="ok">No warnings.</p>')
    if c.fixed:
        fixed = ", ".join(f"{html.escape(k)} = {_fmt(v)}" for k, v in c.fixed.items())
        out.append(f'<p class="note">Held fixed: {fixed}.</p>')
    return "\n".join(out)


def _parameters(ctx: ReportContext) -> str:
    c = ctx.calibration
    params = c.parameters()
    names = ["fx", "fy", "cx", "cy", "skew"] + list(DIST_NAMES.get(c.model, DIST_ORDER[: len(c.dist)]))
    rows = []
    for name in names:
        value = params[name]
        std = c.std.get(name)
        unit = "px" if name in ("fx", "fy", "cx", "cy", "skew") else ""
        if name in c.fixed:
            status, std_s, rel = '<span class="tag fixed">fixed</span>', "", ""
        elif std is None:
            status, std_s, rel = '<span class="tag">not estimated</span>', "", ""
        elif not math.isfinite(std):
            status, std_s, rel = '<span class="tag bad">undetermined</span>', "∞", ""
        else:
            status, std_s = '<span class="tag free">free</span>', f"± {_fmt(std)}"
            pct = 100 * std / abs(value) if value != 0 else math.inf
            rel = "" if not math.isfinite(pct) else (f"{pct:.2g} %" if pct < 100 else "&gt; 100 %")
        rows.append(f"<tr><td class='name'>{name}</td><td class='num'>{fmt_estimate(value, std or math.nan)}</td>"
                    f"<td class='num'>{std_s}</td><td class='num muted'>{rel}</td><td>{unit}</td><td>{status}</td></tr>")
    table = ("<table class='params'><thead><tr><th>parameter</th><th>value</th><th>std (1σ)</th>"
             "<th>relative</th><th>unit</th><th></th></tr></thead><tbody>" + "".join(rows) + "</tbody></table>")
    K = np.asarray(c.K, dtype=float)
    kmat = "<br>".join("  ".join(f"{v:>12.4f}" for v in row) for row in K)
    dist = ", ".join(f"{v:.6g}" for v in np.asarray(c.dist).reshape(-1))
    side = (f"<div class='mat'><div class='k'>K</div><pre>{kmat}</pre>"
            f"<div class='k'>dist ({_dist_label(c.model)})</div><pre class='dist'>[{dist}]</pre></div>")
    corr = ""
    if c.free_parameters and np.size(c.covariance) == len(c.free_parameters) ** 2:
        corr = _correlation(ctx)
    return f"<div class='two'>{table}<div>{side}{corr}</div></div>"


def _dist_label(model: str) -> str:
    if model in FISHEYE_MODELS:
        return ", ".join(DIST_NAMES[model]) + (", cv::fisheye order" if model == "fisheye4" else "")
    return "OpenCV order"


def _luminance(rgb) -> float:
    """WCAG relative luminance of an sRGB colour (components 0..1)."""
    lin = [v / 12.92 if v <= 0.04045 else ((v + 0.055) / 1.055) ** 2.4 for v in rgb[:3]]
    return 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]


def _legible_on(rgb) -> str:
    """White or INK, whichever contrasts more with the background `rgb`
    (WCAG contrast ratio ``(L1 + 0.05) / (L2 + 0.05)``)."""
    back = _luminance(rgb)
    ink = _luminance([int(INK[k:k + 2], 16) / 255 for k in (1, 3, 5)])
    return "white" if (1.05 / (back + 0.05)) > ((back + 0.05) / (ink + 0.05)) else INK


def _correlation(ctx: ReportContext) -> str:
    c = ctx.calibration
    cov = np.asarray(c.covariance, dtype=float)
    d = np.sqrt(np.abs(np.diag(cov)))
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        return ""
    corr = cov / np.outer(d, d)
    n = len(c.free_parameters)
    with ctx.style():
        fig = ctx.figure(0.34 * n + 1.6, 0.31 * n + 0.9)
        ax = fig.add_subplot()
        ax.grid(False)
        im = ax.imshow(corr, cmap="RdBu_r", vmin=-1, vmax=1)
        ax.set_xticks(range(n), c.free_parameters, rotation=90, fontsize=7)
        ax.set_yticks(range(n), c.free_parameters, fontsize=7)
        for i in range(n):
            for j in range(n):
                if i != j and abs(corr[i, j]) >= 0.5:
                    ax.text(j, i, f"{corr[i, j]:.2f}".replace("-", "−"), ha="center", va="center", fontsize=5.5,
                            color=_legible_on(im.to_rgba(corr[i, j])))
        fig.colorbar(im, ax=ax, shrink=0.8)
        ax.set_title("Correlation", fontsize=9)
        img = ctx.img(fig, "parameter correlation", css_class="fig small")
    return (f"<figure class='corr'>{img}<figcaption>Correlations of 0.5 and above are printed: strongly "
            "correlated parameters are poorly separated by these views (vary the board's tilt and position)."
            "</figcaption></figure>")


def _per_view(ctx: ReportContext) -> str:
    c = ctx.calibration
    if ctx.n_views == 0 or len(c.per_view_rms) != ctx.n_views:
        return _no_views(ctx) or "<p class='note'>No per-view RMS in this calibration.</p>"
    rms = np.asarray(c.per_view_rms, dtype=float)
    n = len(rms)
    # well above the rest, and above what any detector's noise gives (0.1 px:
    # rendered sets have views at 0.01 and 0.04 px, none of them bad)
    high = rms > max(np.median(rms) * 2, c.rms * 1.5, HIGH_VIEW_RMS_PX)
    with ctx.style():
        fig = ctx.figure(min(max(4.5, 0.28 * n + 2), 10), 2.8)
        ax = fig.add_subplot()
        ax.bar(np.arange(n), rms, color=np.where(high, ORANGE, BLUE), width=0.75)
        ax.axhline(c.rms, color=INK, lw=1, ls="--", label=f"all views: {c.rms:.3f} px")
        ax.legend(frameon=False, fontsize=8, loc="lower right", bbox_to_anchor=(1.0, 1.0), borderaxespad=0.2)
        labels = [f"{i + 1} · {ctx.file_name(i)}" if ctx.file_name(i) != f"view {i + 1}" else str(i + 1)
                  for i in range(n)]  # (the view numbers of the poses and the thumbnails)
        if n <= 40:
            tilt = n > 8 or sum(len(s) for s in labels) > 60
            ax.set_xticks(np.arange(n), labels, rotation=50 if tilt else 0, ha="right" if tilt else "center",
                          fontsize=7, rotation_mode="anchor" if tilt else "default")
        ax.set_xlim(-0.6, n - 0.4)
        ax.set_ylabel("RMS reprojection error [px]")
        ax.grid(axis="x", visible=False)
        img = ctx.img(fig, "per-view RMS")
    from .uncertainty import board_distances, format_distances

    shown = format_distances(board_distances(c))
    rows = []
    for i in range(n):
        R = rodrigues(c.rvecs[i])
        tilt = math.degrees(math.acos(min(1.0, abs(R[2, 2]))))
        npts = len(c.image_points[i]) if i < len(c.image_points) else 0
        cls = " class='hi'" if high[i] else ""
        rows.append(f"<tr{cls}><td>{i + 1}</td><td>{html.escape(ctx.file_name(i))}</td>"
                    f"<td class='num'>{npts}</td><td class='num'>{_rms(rms[i])}</td><td class='num'>{shown[i]}</td>"
                    f"<td class='num'>{tilt:.1f}°</td></tr>")
    table = ("<details><summary>Per-view table</summary><table class='views'><thead><tr><th>#</th><th>file</th>"
             f"<th>corners</th><th>RMS [px]</th><th>distance [{html.escape(ctx.unit)}]</th><th>tilt</th></tr></thead>"
             "<tfoot><tr><td colspan='6'>distance: camera to the centre of the view's corners</td></tr></tfoot>"
             "<tbody>" + "".join(rows) + "</tbody></table></details>")
    note = ""
    if high.any():
        note = (f"<p class='note'>{int(high.sum())} view(s) in orange have an RMS well above the rest: check them "
                "for motion blur, a mis-detected board or a bent target.</p>")
    return f"<figure>{img}</figure>{note}{table}"


def _all_residuals(ctx: ReportContext):
    c = ctx.calibration
    res = [np.asarray(r, dtype=float).reshape(-1, 2) for r in c.residuals]
    view = np.concatenate([np.full(len(r), i) for i, r in enumerate(res)]) if res else np.zeros(0)
    return (np.concatenate(res) if res else np.zeros((0, 2))), view


def _halo(texts) -> None:
    """A white outline around contour labels, readable on any colour."""
    from matplotlib import patheffects

    for t in texts or []:
        t.set_path_effects([patheffects.withStroke(linewidth=2.2, foreground="white")])


def _residuals(ctx: ReportContext) -> str:
    c = ctx.calibration
    r, view = _all_residuals(ctx)
    if len(r) == 0:
        return _no_views(ctx) or "<p class='note'>No residuals in this calibration.</p>"
    with ctx.style():
        fig = ctx.figure(9.0, 3.8)
        ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.25]})
        lim = max(np.percentile(np.abs(r), 99.5) * 1.15, 1e-6)
        out = np.any(np.abs(r) > lim, axis=1)  # drawn on the edge, as triangles
        rc = np.clip(r, -lim, lim)
        shown = np.random.default_rng(0).permutation(np.flatnonzero(~out))  # (no view drawn over all the others)
        sc = ax1.scatter(rc[shown, 0], rc[shown, 1], c=view[shown] + 1, cmap=VIEW_CMAP, s=5, alpha=0.7, lw=0,
                         vmin=1, vmax=max(int(view.max()) + 1, 2))
        if out.any():
            ax1.scatter(rc[out, 0], rc[out, 1], c=view[out] + 1, cmap=VIEW_CMAP, s=22, marker="^", lw=0.6,
                        edgecolors=INK, vmin=1, vmax=max(int(view.max()) + 1, 2), clip_on=False, zorder=3)
        ax1.set_xlim(-lim, lim)
        ax1.set_ylim(lim, -lim)
        ax1.set_aspect("equal")
        sigma = c.sigma if math.isfinite(c.sigma) else np.std(r)
        t = np.linspace(0, 2 * np.pi, 200)
        for k in (1, 2, 3):
            ax1.plot(k * sigma * np.cos(t), k * sigma * np.sin(t), color=INK, lw=0.6, alpha=0.5, ls=":")
        ax1.set_xlabel("Δu [px]")
        ax1.set_ylabel("Δv [px] (down, as in the image)")
        ax1.set_title("Residuals (observed − projected)")
        cb = fig.colorbar(sc, ax=ax1, shrink=0.8)
        cb.set_label("view")
        bins = np.linspace(-lim, lim, 41)
        ax2.hist(rc[:, 0], bins=bins, color=BLUE, histtype="step", lw=1.4, label="Δu", density=True)
        ax2.hist(rc[:, 1], bins=bins, color=ORANGE, histtype="step", lw=1.4, label="Δv", density=True)
        xs = np.linspace(-lim, lim, 300)
        ax2.plot(xs, np.exp(-0.5 * (xs / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi)), color=INK, lw=1.2,
                 label=f"N(0, σ={sigma:.3f})")
        ax2.set_xlabel("residual [px]")
        ax2.set_ylabel("density")
        ax2.set_title("Residual distribution")
        ax2.legend(frameon=False, fontsize=8)
        img = ctx.img(fig, "residuals")
    mag = np.hypot(r[:, 0], r[:, 1])
    edge = (f" {int(out.sum())} residual{'s' if out.sum() != 1 else ''} beyond ±{lim:.3g} px "
            f"(triangles, and the outer histogram bins) {'is' if out.sum() == 1 else 'are'} drawn on the edge."
            if out.any() else "")
    inside = ", ".join(f"{100 * np.mean(mag <= k * sigma):.0f}" for k in (1, 2, 3))
    return (f"<figure>{img}<figcaption>Dotted circles: 1, 2, 3 σ, σ = {sigma:.3g} px the noise of one "
            f"coordinate; they hold {inside} % of the residuals (39, 86, 99 % for Gaussian noise in two "
            f"coordinates).{edge} Median |r| {np.median(mag):.3f} px, "
            f"95th percentile {np.percentile(mag, 95):.3f} px, max {mag.max():.3f} px. "
            "A structured (non-round) cloud means the model does not fit: try a richer distortion model."
            "</figcaption></figure>")


def _coverage(ctx: ReportContext) -> str:
    c = ctx.calibration
    if not c.image_points:
        return _no_views(ctx) or ""
    pts = np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in c.image_points])
    w, h = c.image_size
    nx = 16
    ny = max(2, round(nx * h / w))
    H, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=[nx, ny], range=[[-0.5, w - 0.5], [-0.5, h - 0.5]])
    empty = float(np.mean(H == 0))
    with ctx.style():
        fig = ctx.figure(5.6, 5.0 * h / w + 0.5)
        ax = fig.add_subplot()
        ax.grid(False)
        import matplotlib

        cmap = matplotlib.colormaps["Blues"].with_extremes(bad="#fde2e2")  # empty cells: pink, not near-white
        im = ax.imshow(np.ma.masked_equal(H.T, 0), extent=(-0.5, w - 0.5, h - 0.5, -0.5), cmap=cmap,
                       interpolation="nearest", vmin=0)
        ax.scatter(pts[:, 0], pts[:, 1], s=1.2, color=ORANGE, alpha=0.6, lw=0)
        ax.set_xlim(-0.5, w - 0.5)
        ax.set_ylim(h - 0.5, -0.5)
        ax.set_xlabel("u [px]")
        ax.set_ylabel("v [px]")
        ax.set_title("Corners of all views over the image")
        fig.colorbar(im, ax=ax, shrink=0.8).set_label("corners per cell")
        img = ctx.img(fig, "coverage")
    advice = (" Distortion is extrapolated where there are no corners: add views with the board near the empty "
              "edges and corners." if empty > 0.15 else "")
    hull = ((ctx.calibration.meta or {}).get("guidance") or {}).get("covered_fraction")
    hull = (f" The convex hull of all corners covers {100 * float(hull):.0f} % of the image (Capture guidance): "
            "it counts the gaps inside it as covered, while a cell counts once one corner falls in it."
            if hull is not None else "")
    return (f"<figure>{img}<figcaption>{100 * (1 - empty):.0f} % of the {nx}×{ny} cells hold at least one "
            f"corner (empty cells in pink).{hull}{advice}</figcaption></figure>")


def _bar_for_both(fig, mappable, axes, label: str) -> None:
    """One colour bar, right of the last of ``axes``, for the map and the
    vectors coloured on its scale (between the panels it read as the next
    panel's axis)."""
    bar = fig.colorbar(mappable, ax=list(axes), shrink=0.8, pad=0.03, fraction=0.04)
    bar.set_label(label)


def _outline_covered(ctx: ReportContext, axes) -> str:
    """Draws the area the corners covered (their convex hull) on ``axes``;
    returns the caption's sentence for it ("" without corners)."""
    from .uncertainty import covered_polygon

    pts = [np.asarray(p, dtype=float).reshape(-1, 2) for p in (ctx.calibration.image_points or [])]
    pts = np.concatenate(pts) if pts else np.zeros((0, 2))
    if len(pts) < 3:
        return ""
    poly = covered_polygon(pts)
    if len(poly) < 3:
        return ""
    loop = np.vstack([poly, poly[:1]])
    for ax in axes:
        ax.plot(loop[:, 0], loop[:, 1], "--", color=BLUE, lw=1.1)
    return " The dashed blue outline is the area the corners covered; outside it the distortion is extrapolated."


def _distortion(ctx: ReportContext) -> str:
    c = ctx.calibration
    if c.model in FISHEYE_MODELS:
        return _fisheye_distortion(ctx)
    w, h = c.image_size
    u, v, du, dv = distortion_displacement(c)
    mag = np.hypot(du, dv)
    beyond = ~np.isfinite(mag)  # (no ray: beyond the fold)
    if not np.any(np.isfinite(mag)):
        return "<p class='note'>The distortion model cannot be evaluated over this image.</p>"
    with ctx.style():
        fig = ctx.figure(10.0, 10.0 * 0.5 * h / w + 0.7)
        ax1, ax2 = fig.subplots(1, 2)
        vmax = float(np.nanmax(mag))
        if vmax > 0:
            levels = np.unique(np.r_[0, _nice_levels(vmax)])
            cs = ax1.contourf(u, v, mag, levels=levels, cmap="magma_r",
                              extend="max" if levels[-1] < vmax else "neither")
            lines = ax1.contour(u, v, mag, levels=levels[1:], colors=INK, linewidths=0.5)
            _halo(ax1.clabel(lines, fontsize=7, fmt="%g"))
        else:
            ax1.text(w / 2, h / 2, "no distortion", ha="center", va="center", color=MUTED)
        ax1.plot([c.cx], [c.cy], "+", color=BLUE, ms=10, mew=1.5)
        ax1.set_title("Distortion magnitude")
        step = max(1, u.shape[1] // 16)
        qu, qv, qdu, qdv = (a[::step, ::step] for a in (u, v, du, dv))
        spacing = (u[0, 1] - u[0, 0]) * step
        qmag = np.hypot(qdu, qdv)
        ok = np.isfinite(qmag)  # (no arrow where the pixel has no ray)
        qmax = float(np.max(qmag[ok])) if ok.any() else 0.0
        gain = 1.0 if qmax == 0 or qmax > 0.6 * spacing else 0.9 * spacing / qmax
        ax2.quiver(qu[ok], qv[ok], qdu[ok] * gain, qdv[ok] * gain, qmag[ok], cmap="magma_r", angles="xy",
                   scale_units="xy", scale=1, width=0.004, **({"norm": cs.norm} if vmax > 0 else {}))
        ax2.plot([c.cx], [c.cy], "+", color=BLUE, ms=10, mew=1.5)
        ax2.set_title("Displacement vectors" + (f" (×{gain:.3g})" if gain != 1 else " (to scale)"))
        for ax in (ax1, ax2):
            ax.set_xlim(0, w)
            ax.set_ylim(h, 0)
            ax.set_aspect("equal")
            ax.set_xlabel("u [px]")
            ax.grid(False)
        ax1.set_ylabel("v [px]")
        if vmax > 0:
            _bar_for_both(fig, cs, (ax1, ax2), "|displacement| [px]")
        if beyond.any():
            for ax in (ax1, ax2):
                ax.contourf(u, v, beyond.astype(float), levels=[0.5, 1.5], colors=["#d9d9d9"])
        covered = _outline_covered(ctx, (ax1, ax2))
        img = ctx.img(fig, "distortion")
    fold = (f" Gray ({100 * beyond.mean():.0f} % of the image): beyond the model's valid region, where its "
            "distortion folds back (the polynomial turns there, and these pixels have no ray), so the model does "
            "not describe this lens there." if beyond.any() else "")
    return (f"<figure>{img}<figcaption>How far the lens moves each pixel of the photo from where an ideal pinhole "
            f"camera with the same K would image its ray (the arrows point away from there): largest displacement "
            f"{np.nanmax(mag):.1f} px{' where the model is valid' if beyond.any() else ''}, "
            f"+ marks the principal point.{fold}{covered}</figcaption></figure>")


def _mean_focal(c: Calibration) -> float:
    K = np.asarray(c.K, dtype=float)
    return float(0.5 * (K[0, 0] + K[1, 1]))


def _angles_of_pixels(c: Calibration, u, v) -> np.ndarray:
    """Angle of the ray of each pixel to the optical axis (radians), NaN
    outside the model's valid region."""
    from .geometry import unproject_points

    uv = np.c_[np.ravel(u), np.ravel(v)].astype(float)
    rays = np.asarray(unproject_points(uv, c.K, c.dist, model=c.model, normalize=True), dtype=float)
    with np.errstate(invalid="ignore"):
        theta = np.arccos(np.clip(rays[:, 2], -1.0, 1.0))
    return theta.reshape(np.shape(u)), rays


def radial_mapping(calibration: Calibration, *, samples: int = 400):
    """The radial mapping of a fisheye calibration over its field of view.

    Returns ``(theta, r, theta_max)``: incidence angles ``theta`` (radians,
    from 0 to the largest angle the image sees, or the model's limit) and the
    image radius ``r = f m(theta)`` in pixels of a ray at that angle (``f``
    the mean focal length, ``m`` the model's normalised radius: ``theta_d``
    for fisheye4, the double-sphere radius for double_sphere). The ideal
    equidistant lens has ``r = f theta``, a pinhole ``r = f tan(theta)``.
    """
    c = calibration
    w, h = c.image_size
    n = 65
    t = np.linspace(0, 1, n)
    border = np.r_[np.c_[t * (w - 1), np.zeros(n)], np.c_[t * (w - 1), np.full(n, h - 1.0)],
                   np.c_[np.zeros(n), t * (h - 1)], np.c_[np.full(n, w - 1.0), t * (h - 1)]]
    theta_b, _ = _angles_of_pixels(c, border[:, 0], border[:, 1])
    theta_max = float(np.nanmax(theta_b)) if np.any(np.isfinite(theta_b)) else math.pi / 2
    if not np.all(np.isfinite(theta_b)):  # part of the border lies outside the valid region
        theta_max = max(theta_max, _model_limit(c))
    theta = np.linspace(0.0, theta_max, samples)
    f = _mean_focal(c)
    return theta, f * _normalized_radius(c, theta), theta_max


def _normalized_radius(c: Calibration, theta) -> np.ndarray:
    theta = np.asarray(theta, dtype=float)
    d = np.asarray(c.dist, dtype=float).reshape(-1)
    if c.model == "fisheye4":
        k = np.zeros(4)
        k[: min(4, len(d))] = d[:4]
        t2 = theta * theta
        return theta * (1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))
    X = np.c_[np.sin(theta), np.zeros_like(theta), np.cos(theta)]
    mx, _ = double_sphere_normalized(X, d)
    return mx


def _model_limit(c: Calibration) -> float:
    """The largest angle (radians) up to which the model's radius grows."""
    theta = np.linspace(0, math.pi, 2001)
    with np.errstate(invalid="ignore"):
        r = _normalized_radius(c, theta)
        ok = np.isfinite(r) & (np.diff(np.r_[-1.0, r]) > 0)
    bad = np.flatnonzero(~ok)
    if not len(bad):
        return float(theta[-1])
    return float(theta[max(bad[0] - 1, 0)])


def fisheye_deviation(calibration: Calibration, *, step: float | None = None):
    """How a fisheye lens departs from the ideal equidistant lens.

    Returns ``(u, v, du, dv, theta)`` on a grid over the image: the pixel
    ``(u, v)`` sees the ray at angle ``theta`` (radians, NaN outside the
    valid region), which an ideal equidistant lens of the same ``K``
    (``r = f theta``) would image at ``(u - du, v - dv)``.
    """
    c = calibration
    w, h = c.image_size
    if step is None:
        step = max(w, h) / 120
    u, v = np.meshgrid(np.arange(0, w + step / 2, step), np.arange(0, h + step / 2, step))
    theta, rays = _angles_of_pixels(c, u, v)
    rho = np.hypot(rays[:, 0], rays[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(rho > 1e-15, theta.ravel() / rho, 1.0)
    x, y = rays[:, 0] * scale, rays[:, 1] * scale
    K = np.asarray(c.K, dtype=float)
    ui = (K[0, 0] * x + K[0, 1] * y + K[0, 2]).reshape(u.shape)
    vi = (K[1, 1] * y + K[1, 2]).reshape(u.shape)
    return u, v, u - ui, v - vi, theta


def _fisheye_distortion(ctx: ReportContext) -> str:
    c = ctx.calibration
    w, h = c.image_size
    try:
        theta, r, theta_max = radial_mapping(c)
        u, v, du, dv, th = fisheye_deviation(c)
    except Exception as exc:  # a broken or foreign model: say so, do not fail the report
        return f"<p class='note'>The {html.escape(c.model)} model cannot be evaluated over this image " \
               f"({html.escape(str(exc))}).</p>"
    mag = np.hypot(du, dv)
    if not np.any(np.isfinite(mag)):
        return "<p class='note'>The distortion model cannot be evaluated over this image.</p>"
    f = _mean_focal(c)
    deg = np.degrees(theta)
    with ctx.style():
        fig = ctx.figure(11.0, 3.9)
        ax0, ax1, ax2 = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1, 1.15, 1.15]})
        ax0.plot(deg, r, color=BLUE, lw=1.8, label=f"{c.model}")
        ax0.plot(deg, f * theta, color=INK, lw=1, ls="--", label="equidistant  f·θ")
        with np.errstate(invalid="ignore", divide="ignore"):
            pin = np.where(theta < math.radians(89), f * np.tan(theta), np.nan)
        top = float(np.nanmax(r)) * 1.25 if np.any(np.isfinite(r)) else 1.0
        ax0.plot(deg, np.where(pin <= top, pin, np.nan), color=ORANGE, lw=1, ls=":", label="pinhole  f·tan θ")
        ax0.set_ylim(0, top)
        ax0.set_xlim(0, max(deg[-1], 1e-6))
        corners = [np.asarray(p, dtype=float).reshape(-1, 2) for p in (c.image_points or [])]
        if corners:  # the angles the corners measured; beyond them the curve is extrapolated
            seen = np.concatenate(corners)
            measured = float(np.nanmax(np.degrees(_angles_of_pixels(c, seen[:, 0], seen[:, 1])[0]), initial=0.0))
            if 0 < measured < deg[-1]:
                ax0.axvspan(measured, deg[-1], color=GRID, alpha=0.6, lw=0)
                ax0.text(0.5 * (measured + deg[-1]), 0.5 * top, f"no corners beyond {measured:.0f}°", fontsize=7,
                         color=MUTED, rotation=90, ha="center", va="center")
        ax0.set_xlabel("angle to the optical axis θ [°]")
        ax0.set_ylabel("image radius [px]")
        ax0.set_title("Radial mapping")
        ax0.legend(frameon=False, fontsize=7, loc="upper left")
        vmax = float(np.nanmax(mag))
        masked = np.ma.masked_invalid(mag)
        if vmax > 0:
            levels = np.unique(np.r_[0, _nice_levels(vmax)])
            cs = ax1.contourf(u, v, masked, levels=levels, cmap="magma_r",
                              extend="max" if levels[-1] < vmax else "neither")
        iso = [a for a in (30, 60, 90, 120, 150) if a < math.degrees(np.nanmax(th))]
        if iso:
            lines = ax1.contour(u, v, np.ma.masked_invalid(np.degrees(th)), levels=iso, colors="#0f766e",
                                linewidths=0.8)  # (teal: the corner area's outline is blue)
            _halo(ax1.clabel(lines, fontsize=7, fmt="%g°"))
        invalid = ~np.isfinite(th)
        if invalid.any():
            ax1.contourf(u, v, invalid.astype(float), levels=[0.5, 1.5], colors=[GRID])
        ax1.plot([c.cx], [c.cy], "+", color=BLUE, ms=10, mew=1.5)
        ax1.set_title("Deviation from equidistant")
        step = max(1, u.shape[1] // 16)
        qu, qv, qdu, qdv = (a[::step, ::step] for a in (u, v, du, dv))
        spacing = (u[0, 1] - u[0, 0]) * step
        qmag = np.hypot(qdu, qdv)
        qmax = float(np.nanmax(qmag)) if np.any(np.isfinite(qmag)) else 0.0
        gain = 1.0 if qmax == 0 or qmax > 0.6 * spacing else 0.9 * spacing / qmax
        ok = np.isfinite(qmag)
        ax2.quiver(qu[ok], qv[ok], qdu[ok] * gain, qdv[ok] * gain, qmag[ok], cmap="magma_r", angles="xy",
                   scale_units="xy", scale=1, width=0.004, **({"norm": cs.norm} if vmax > 0 else {}))
        ax2.plot([c.cx], [c.cy], "+", color=BLUE, ms=10, mew=1.5)
        ax2.set_title("Deviation vectors" + (f" (×{gain:.3g})" if gain != 1 else " (to scale)"))
        for ax in (ax1, ax2):
            ax.set_xlim(0, w)
            ax.set_ylim(h, 0)
            ax.set_aspect("equal")
            ax.set_xlabel("u [px]")
            ax.grid(False)
        ax1.set_ylabel("v [px]")
        if vmax > 0:
            _bar_for_both(fig, cs, (ax1, ax2), "|deviation| [px]")
        covered = _outline_covered(ctx, (ax1, ax2))
        img = ctx.img(fig, "fisheye distortion")
    _, border_rays = _angles_of_pixels(c, np.array([0.0, w - 1.0, 0.0, w - 1.0]), np.array([0.0, 0.0, h - 1.0, h - 1.0]))
    where = ("the largest angle the image sees, at its farthest corner"
             if np.all(np.isfinite(border_rays)) else "where the model's valid region ends inside the image")
    return (f"<figure>{img}<figcaption>Left: image radius against the angle of the ray for this {html.escape(c.model)} "
            f"lens, the ideal equidistant lens (r = f θ, f = {f:.1f} px) and a pinhole (r = f tan θ), up to "
            f"θ = {math.degrees(theta_max):.1f}° ({where}; shaded beyond the largest angle a corner was seen "
            "at, where the curve is extrapolated). "
            f"Middle and right: where each pixel lies relative to the same ray through an ideal equidistant lens "
            f"with the same K; largest deviation {np.nanmax(mag):.1f} px. Teal contours: angle of the ray; "
            + ("gray: outside the model's valid region; " if invalid.any() else "")
            + f"+ marks the principal point.{covered}"
            "</figcaption></figure>")


def _nice_levels(vmax: float) -> np.ndarray:
    raw = vmax / 8
    mag = 10 ** math.floor(math.log10(raw))
    step = min((s * mag for s in (1, 2, 2.5, 5, 10) if s * mag >= raw), default=raw)
    return np.arange(step, vmax + step, step)


def _board_outline(ctx: ReportContext, i: int) -> np.ndarray:
    c = ctx.calibration
    if i < len(c.object_points) and len(c.object_points[i]):
        obj = np.asarray(c.object_points[i], dtype=float).reshape(-1, 3)
        x0, y0 = obj[:, 0].min(), obj[:, 1].min()
        x1, y1 = obj[:, 0].max(), obj[:, 1].max()
    else:
        meta = c.meta or {}
        pattern, square = meta.get("pattern") or (8, 6), float(meta.get("square") or 1)
        x0 = y0 = 0.0
        x1, y1 = (pattern[0] - 1) * square, (pattern[1] - 1) * square
    return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]])


def _poses(ctx: ReportContext) -> str:
    c = ctx.calibration
    if ctx.n_views == 0:
        return _no_views(ctx) or ""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: F401 - registers the 3d projection
    import matplotlib

    cmap = matplotlib.colormaps[VIEW_CMAP]
    boards = []
    for i in range(ctx.n_views):
        corners = _board_outline(ctx, i)
        boards.append(corners @ rodrigues(c.rvecs[i]).T + np.asarray(c.tvecs[i], dtype=float))
    allpts = np.concatenate(boards)
    depth = float(np.median(allpts[:, 2])) if len(allpts) else 1.0
    w, h = c.image_size
    Kinv = np.linalg.inv(np.asarray(c.K, dtype=float))
    z0 = 0.3 * abs(depth) if depth else 1.0
    fr = np.array([Kinv @ [u, v, 1.0] for u, v in ((0, 0), (w, 0), (w, h), (0, h))]) * z0

    def P(a):  # camera (x right, y down, z forward) -> plot (x, z, -y)
        a = np.asarray(a)
        return a[..., 0], a[..., 2], -a[..., 1]

    with ctx.style():
        fig = ctx.figure(10.0, 4.8)
        gs = fig.add_gridspec(1, 2, width_ratios=[1.25, 1])
        ax = fig.add_subplot(gs[0], projection="3d")
        ax.computed_zorder = False  # the camera is drawn over the (translucent) boards, not hidden by them
        for i, b in enumerate(boards):
            col = cmap(i / max(1, ctx.n_views - 1))
            ax.add_collection3d(Poly3DCollection([list(zip(*P(b)))], facecolor=col, alpha=0.25, edgecolor=col,
                                                 linewidth=1.0, zorder=1))
            centre = b.mean(axis=0)
            ax.text(*P(centre), str(i + 1), fontsize=6, color=INK, ha="center")
        for k in range(4):
            seg = np.array([[0, 0, 0], fr[k]])
            ax.plot(*P(seg), color=RED, lw=1.4, zorder=5)
        loop = np.vstack([fr, fr[:1]])
        ax.plot(*P(loop), color=RED, lw=1.4, zorder=5)
        ax.plot(*P(np.array([[0, 0, 0], [0, -z0 * 0.3, 0]])), color=GREEN, lw=1.5, zorder=5)  # "up" = -y
        pts = np.vstack([allpts, fr, [[0, 0, 0]]])
        X, Y, Z = P(pts)
        mins, maxs = np.array([X.min(), Y.min(), Z.min()]), np.array([X.max(), Y.max(), Z.max()])
        span = max(float((maxs - mins).max()), 1e-9)
        mid = (mins + maxs) / 2
        ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
        ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
        ax.set_zlim(mid[2] - span / 2, mid[2] + span / 2)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=22, azim=-62)
        u = html.escape(ctx.unit)
        ax.set_xlabel(f"x [{ctx.unit}]", fontsize=7)
        ax.set_ylabel(f"z, forward [{ctx.unit}]", fontsize=7)
        ax.set_zlabel(f"−y, up [{ctx.unit}]", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_title("Board poses (camera frame)")
        ax2 = fig.add_subplot(gs[1])
        for i, b in enumerate(boards):
            col = cmap(i / max(1, ctx.n_views - 1))
            loopb = np.vstack([b, b[:1]])
            ax2.fill(loopb[:, 0], loopb[:, 2], color=col, alpha=0.2)
            ax2.plot(loopb[:, 0], loopb[:, 2], color=col, lw=1)
            centre = b.mean(axis=0)
            ax2.text(centre[0], centre[2], str(i + 1), fontsize=6, color=INK, ha="center", va="center")
        if ctx.n_views > 1:  # the colours' key (the numbers of near boards can overlap)
            from matplotlib.cm import ScalarMappable
            from matplotlib.colors import Normalize

            key = ScalarMappable(Normalize(1, ctx.n_views), cmap)
            fig.colorbar(key, ax=ax2, shrink=0.8, pad=0.02).set_label("view", fontsize=8)
        ax2.plot([0, fr[0, 0], fr[1, 0], 0], [0, fr[0, 2], fr[1, 2], 0], color=RED, lw=1)
        ax2.plot([0], [0], "o", color=RED, ms=4)
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.set_xlabel(f"x [{ctx.unit}]")
        ax2.set_ylabel(f"z, forward [{ctx.unit}]")
        ax2.set_title("Top view")
        img = ctx.img(fig, "board poses", dpi=120)
    from .uncertainty import board_distances, format_distances

    dist = board_distances(c)
    near, far = format_distances([dist.min(), dist.max()]) if len(dist) else ("", "")  # (as the per-view table)
    span = f" Distances to the boards' centres {near}–{far} {u}." if len(dist) else ""
    return (f"<figure>{img}<figcaption>Camera (red frustum) at the origin, x right, y down, z forward; each board "
            f"outline is one view, numbered and coloured by its number.{span}</figcaption></figure>")


def _thumbnails(ctx: ReportContext) -> str:
    c = ctx.calibration
    if ctx.n_views == 0 or not c.image_points:
        return _no_views(ctx) or ""
    w, h = c.image_size
    res_all, _ = _all_residuals(ctx)
    ref = float(np.percentile(np.hypot(res_all[:, 0], res_all[:, 1]), 99)) if len(res_all) else 0.0
    gain = _nice_down(0.05 * max(w, h) / ref) if ref > 0 else 1.0
    tiles = []
    removed = _removed_corners(c)
    with ctx.style():
        for i in range(ctx.n_views):
            pts = np.asarray(c.image_points[i], dtype=float).reshape(-1, 2) if i < len(c.image_points) else None
            if pts is None:
                continue
            fig = ctx.figure(3.3, 3.3 * h / w, layout=None)
            ax = fig.add_axes((0, 0, 1, 1))
            ax.set_axis_off()
            image = ctx.images[i] if ctx.images is not None and i < len(ctx.images) else None
            if image is not None:  # (a gray or RGB thumbnail: _thumbnail_images)
                ax.imshow(image, cmap="gray" if image.ndim == 2 else None, vmin=0, vmax=255,
                          extent=(-0.5, w - 0.5, h - 0.5, -0.5), interpolation="bilinear")
            else:
                ax.add_patch(_rect(w, h))
            ax.plot(pts[:, 0], pts[:, 1], "o", ms=2.2, color="#22d3ee" if image is not None else BLUE, mew=0)
            if removed.get(i):
                out = np.asarray(removed[i], dtype=float).reshape(-1, 2)
                ax.plot(out[:, 0], out[:, 1], "x", ms=6, mew=1.6, color=RED)
            if i < len(c.residuals) and len(c.residuals[i]) == len(pts):
                r = np.asarray(c.residuals[i], dtype=float).reshape(-1, 2)
                ax.quiver(pts[:, 0], pts[:, 1], r[:, 0] * gain, r[:, 1] * gain, color=ORANGE, angles="xy",
                          scale_units="xy", scale=1, width=0.006, headwidth=3, headlength=3.5)
            ax.set_xlim(-0.5, w - 0.5)
            ax.set_ylim(h - 0.5, -0.5)
            img = ctx.img(fig, f"view {i + 1}", dpi=100, css_class="thumb", photo=image is not None)
            rms = c.per_view_rms[i] if i < len(c.per_view_rms) else float("nan")
            gone = f" · {len(removed[i])} removed" if removed.get(i) else ""
            tiles.append(f"<figure class='tile'>{img}<figcaption><b>{i + 1}</b> {html.escape(ctx.file_name(i))}"
                         f"<span>{_rms(rms)} px · {len(pts)} corners{gone}</span></figcaption></figure>")
    note = "" if ctx.images is not None else " (no images given: corners drawn on a blank canvas)"
    crosses = " Red crosses: corners removed as outliers." if removed else ""
    return (f"<p class='note'>Dots: detected corners. Orange: residual vectors magnified ×{gain:g}{note}.{crosses}</p>"
            f"<div class='grid'>{''.join(tiles)}</div>")


#: The longer side of a view's thumbnail, pixels (a tile is 330 pixels wide).
THUMB_SIDE = 480


def _thumbnail_images(images, n_views: int) -> list:
    """Each photo (gray or colour, 8 or 16 bit, any size of the image's
    aspect; None: none) as an 8-bit thumbnail (:mod:`camcal._display`);
    views beyond the list have none."""
    from ._display import for_display, shrink

    if isinstance(images, np.ndarray) and images.ndim < 3:
        raise InvalidInputError(f"images has shape {images.shape}; pass a list of images, one per view")
    try:
        images = list(images)  # (an array of 3 or 4 dimensions: a stack of images)
    except TypeError:
        raise InvalidInputError(f"images is of type {type(images).__name__}; pass a list of images, one per "
                                "view") from None
    if len(images) > n_views:  # (one colour photo given bare would be its rows)
        raise InvalidInputError(f"images has {len(images)} entries for {n_views} views; pass a list of images, "
                                "one per view (None for a view without one)")
    return [None if im is None else shrink(for_display(im, f"images[{i}]"), THUMB_SIDE)
            for i, im in enumerate(images)]


def _removed_corners(c: Calibration) -> dict:
    """View index in the calibration -> pixels of its corners that outlier
    rejection removed (``meta["outliers"]``, in the input's view numbering)."""
    rep = (c.meta or {}).get("outliers") or {}
    kept = {int(v): i for i, v in enumerate(rep.get("kept_views") or [])}
    out: dict = {}
    for r in rep.get("removed") or []:
        i = kept.get(int(r.get("view", -1)))
        if i is not None and r.get("uv") is not None and r.get("reason") != "view dropped":
            out.setdefault(i, []).append(r["uv"])
    return out


def _rect(w, h):
    from matplotlib.patches import Rectangle

    return Rectangle((-0.5, -0.5), w, h, facecolor="#f3f4f6", edgecolor="none")


#: The sections of the report, in order. Append or insert a :class:`Section`
#: to add one (e.g. uncertainty maps, outlier lists, cross-validation).
SECTIONS: list[Section] = [
    Section("summary", "Summary", _summary),
    Section("parameters", "Parameters", _parameters),
    Section("per-view", "Per-view error", _per_view),
    Section("residuals", "Residuals", _residuals),
    Section("coverage", "Coverage", _coverage),
    Section("distortion", "Distortion", _distortion),
    Section("poses", "Board poses", _poses),
    Section("views", "Views", _thumbnails),
]

# The judging sections (projection uncertainty, outliers, cross-validation,
# model choice, capture guidance; camcal.judge), before the poses. Each is
# left out when the calibration's meta holds no such result.
from .judge import report_sections as _judge_sections  # noqa: E402

_judging = _judge_sections(Section)
_at = [s.id for s in SECTIONS].index("poses")  # before the poses; the model choice after the parameters it chose
SECTIONS[_at:_at] = [s for s in _judging if s.id != "model-choice"]
_at = [s.id for s in SECTIONS].index("parameters") + 1
SECTIONS[_at:_at] = [s for s in _judging if s.id == "model-choice"]


# --------------------------------------------------------------------------
# the page
# --------------------------------------------------------------------------

_CSS = """
:root { --ink: #1f2937; --muted: #6b7280; --line: #e5e7eb; --bg: #f8fafc; --blue: #2563eb;
        --orange: #ea580c; --green: #059669; --red: #dc2626; }
* { box-sizing: border-box; }
body { margin: 0; background: var(--bg); color: var(--ink);
       font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
header { background: #111827; color: #f9fafb; padding: 22px 0 18px; }
header .wrap, main, nav .wrap { max-width: 1120px; margin: 0 auto; padding: 0 24px; }
header h1 { margin: 0; font-size: 22px; font-weight: 650; letter-spacing: .2px; }
header p { margin: 4px 0 0; color: #9ca3af; font-size: 13px; }
nav { position: sticky; top: 0; z-index: 5; background: rgba(255,255,255,.94); border-bottom: 1px solid var(--line);
      backdrop-filter: blur(4px); }
nav a { display: inline-block; padding: 9px 10px; color: var(--muted); text-decoration: none; font-size: 13px; }
nav a:hover { color: var(--blue); }
section { scroll-margin-top: 84px; }
section { background: #fff; border: 1px solid var(--line); border-radius: 10px; margin: 20px 0; padding: 6px 24px 18px;
          box-shadow: 0 1px 2px rgba(0,0,0,.03); }
h2 { font-size: 17px; margin: 14px 0 12px; padding-bottom: 6px; border-bottom: 2px solid var(--blue);
     display: inline-block; }
figure { margin: 8px 0; }
figcaption, .note { color: var(--muted); font-size: 13px; }
img.fig { max-width: 100%; height: auto; display: block; margin: 0 auto; }
img.fig.small { max-width: 440px; margin: 0; }
figure.corr { max-width: 360px; }
.cards { display: grid; grid-template-columns: repeat(auto-fill, minmax(150px, 1fr)); gap: 10px; }
.card { border: 1px solid var(--line); border-radius: 8px; padding: 10px 12px; background: #fcfcfd; }
.card .k { font-size: 11px; text-transform: uppercase; letter-spacing: .6px; color: var(--muted); }
.card .v { font-size: 19px; font-weight: 650; margin: 2px 0; white-space: nowrap; overflow: hidden;
           text-overflow: ellipsis; }
.card .v.long { font-size: 15px; line-height: 23px; }
.card .s { font-size: 12px; color: var(--muted); }
.good { color: var(--green); } .warn { color: #b45309; } .bad { color: var(--red); }
.warnings { margin-top: 14px; background: #fffbeb; border: 1px solid #fcd34d; border-radius: 8px; padding: 8px 14px; }
.warnings ul { margin: 4px 0; padding-left: 20px; }
p.ok { color: var(--green); font-size: 13px; margin: 12px 0 0; }
table { border-collapse: collapse; font-size: 13.5px; }
th { text-align: left; font-weight: 600; color: var(--muted); font-size: 12.5px; border-bottom: 1px solid var(--line); padding: 6px 10px; }
td { padding: 4px 10px; border-bottom: 1px solid #f1f5f9; }
td.num { text-align: right; font-variant-numeric: tabular-nums; font-family: ui-monospace, Menlo, Consolas, monospace;
         font-size: 12.5px; }
td.name { font-weight: 600; font-family: ui-monospace, Menlo, Consolas, monospace; }
td.muted { color: var(--muted); }
tr.hi td { background: #fff7ed; }
.tag { font-size: 11px; padding: 1px 7px; border-radius: 10px; background: #f3f4f6; color: var(--muted); }
.tag.free { background: #eff6ff; color: var(--blue); } .tag.fixed { background: #f3f4f6; color: var(--ink); }
.tag.bad { background: #fef2f2; color: var(--red); }
.two { display: flex; gap: 28px; flex-wrap: wrap; align-items: flex-start; }
.two > div { flex: 1 1 300px; min-width: 0; }
.mat pre.dist { white-space: pre-wrap; }
.mat pre { background: #f8fafc; border: 1px solid var(--line); border-radius: 6px; padding: 8px 10px; font-size: 12px;
           margin: 2px 0 10px; }
.mat .k { font-size: 12px; color: var(--muted); text-transform: uppercase; letter-spacing: .4px; }
details { margin-top: 10px; } summary { cursor: pointer; color: var(--blue); font-size: 13px; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(250px, 1fr)); gap: 12px; }
.grid.crops { grid-template-columns: repeat(auto-fill, minmax(150px, 1fr)); }
figure.tile { margin: 0; border: 1px solid var(--line); border-radius: 8px; overflow: hidden; background: #fff; }
img.thumb { width: 100%; height: auto; display: block; }
figure.tile figcaption { padding: 5px 9px; font-size: 12px; color: var(--ink); display: flex; flex-wrap: wrap;
                         column-gap: 6px; }
figure.tile figcaption span { margin-left: auto; color: var(--muted); white-space: nowrap; }
footer { color: var(--muted); font-size: 12px; text-align: center; padding: 10px 0 30px; }
"""

# Sets data-images on <body> once the page has loaded: "ok" if every <img>
# decoded, else "broken:N" (used by the tests; harmless otherwise).
_JS = """
window.addEventListener('load', function () {
  var imgs = document.images, bad = 0;
  for (var i = 0; i < imgs.length; i++) { if (!imgs[i].complete || imgs[i].naturalWidth === 0) bad++; }
  document.body.setAttribute('data-images', bad ? 'broken:' + bad : 'ok');
  document.body.setAttribute('data-image-count', String(imgs.length));
});
"""


def render_report(calibration: Calibration, *, images=None, sections: Sequence[Section] | None = None) -> str:
    """The report as an HTML string (see :func:`write_report`)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ImportError("the report needs matplotlib: pip install 'camcal[report]' (or matplotlib)") from None
    ctx = ReportContext(calibration, None if images is None else _thumbnail_images(images, len(calibration.rvecs)))
    parts = []
    nav = []
    for section in (SECTIONS if sections is None else sections):
        body = section.build(ctx)
        if body is None:
            continue
        sid = html.escape(section.id)
        nav.append(f'<a href="#{sid}">{html.escape(section.title)}</a>')
        parts.append(f'<section id="{sid}"><h2>{html.escape(section.title)}</h2>\n{body}\n</section>')
    from .io import camcal_version

    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    meta = calibration.meta or {}
    subtitle = f"{calibration.model} · {calibration.image_size[0]}×{calibration.image_size[1]} px · " \
               f"RMS {_rms(calibration.rms)} px · {len(calibration.rvecs)} views"
    if meta.get("source"):
        subtitle += f" · {html.escape(str(meta['source']))}"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>camcal calibration report</title>
<style>{_CSS}</style>
</head><body>
<header><div class="wrap"><h1>Camera calibration report</h1><p>{subtitle}</p></div></header>
<nav><div class="wrap">{''.join(nav)}</div></nav>
<main>
{chr(10).join(parts)}
</main>
<footer>camcal {html.escape(camcal_version())} · generated {now} · pixel (0, 0) is the centre of the top-left pixel
</footer>
<script>{_JS}</script>
</body></html>
"""


def write_report(calibration: Calibration, path, *, images=None, force: bool = False,
                 sections: Sequence[Section] | None = None) -> Path:
    """Write a self-contained HTML report of a calibration.

    Parameters
    ----------
    calibration : Calibration
        The calibration to report on.
    path : str or Path
        Output ``.html`` file.
    images : list of ndarray, optional
        One photo per view, for the thumbnails: gray ``(H, W)`` or colour
        ``(H, W, 3)`` (an alpha channel is ignored), uint8 or uint16, at
        full size or shrunk (any size of the image's aspect is drawn over
        the whole image); None for a view without one. Without them the
        corners are drawn on a blank canvas of the image size.
    force : bool, optional
        Overwrite an existing file.
    sections : list of Section, optional
        The sections to render (default :data:`SECTIONS`).

    Returns
    -------
    Path

    Example
    -------
    >>> import camcal
    >>> data = camcal.synth.correspondences(8, noise=0.2)
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> write_report(cal, "corners_only.html")       # corners drawn on blank thumbnails
    PosixPath('corners_only.html')
    >>> write_report(cal, "corners_only.html", force=True)
    PosixPath('corners_only.html')
    """
    from .io import atomic_write, check_writable

    path = Path(path)
    check_writable(path, force=force)
    text = render_report(calibration, images=images, sections=sections)
    atomic_write(path, text.encode("utf-8"), force=force)
    return path
