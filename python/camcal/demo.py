"""``camcal demo``: a calibration of a built-in camera, end to end.

Renders a set of chessboard views with :data:`camcal.synth.DEMO_CAMERA`
(known exactly), writes them as PNG files, and calibrates that folder with
the very command a user runs on real photos (``camcal calibrate``: the same
file reading, detection, calibration, report and file writing). Then it
compares the recovered parameters with the truth, in units of their
reported standard deviations.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .board import write_png
from .calibration import Calibration
from .report import fmt_estimate
from .synth import DEMO_CAMERA, render_dataset

PATTERN = (9, 6)
SQUARE_M = 0.03


def run(out_dir, *, force=False, views=14, seed=7, quiet=False, written=None, debug=False):
    """Runs the demo into ``out_dir``; returns the exit code of the
    calibration (0 on success). ``written``: a list to which each file is
    added as it is complete (for the message of a stopped run). Folders it
    creates and leaves empty (stopped before the first image) are removed.
    ``debug``: the calibration's errors with their traceback."""
    from . import _files, cli, io

    out = Path(out_dir)
    images = out / "images"
    written = [] if written is None else written
    say = (lambda *a: None) if quiet else print
    say(f"rendering {views} views of a {PATTERN[0]}x{PATTERN[1]} board (30 mm squares) "
        f"with a known {DEMO_CAMERA['image_size'][0]}x{DEMO_CAMERA['image_size'][1]} camera")
    made = _files.NewFolders()
    try:
        data = render_dataset(views, PATTERN, SQUARE_M, seed=seed)
        rendered = [images / f"view_{i + 1:02d}.png" for i in range(len(data["images"]))]
        made.make(images)
        for path, img in zip(rendered, data["images"]):
            write_png(path, img)
            written.append(str(path))
        io.save(truth(data), out / "truth.json", force=True)
        written.append(str(out / "truth.json"))
    except BaseException:
        made.remove_empty()
        raise

    camera = out / "camera.json"
    # the rendered files, not the folder: other files there (an earlier run's, or the user's) are not views
    argv = ["calibrate", *map(str, rendered), "--pattern", f"{PATTERN[0]}x{PATTERN[1]}", "--square", "30mm",
            "--model", DEMO_CAMERA["model"], "-o", str(camera), "--report", str(out / "report.html")]
    if force or camera.exists():
        argv.append("--force")
    if quiet:
        argv.append("--quiet")
    if debug:
        argv.append("--debug")
    code = cli.main(argv, report_sections=report_sections())
    if code != 0:
        return code
    cal = io.load(camera)
    say("")
    say(compare(cal))
    return 0


def truth(data) -> Calibration:
    """The true camera of a rendered set (``data`` of
    :func:`camcal.synth.render_dataset`) as a calibration, exact: the
    demo camera and the true poses (in mm, as ``camcal calibrate --square
    30mm`` gives them), no residuals and no free parameters. ``camcal
    compare camera.json truth.json`` compares the recovered camera with it."""
    n = len(data["rvecs"])
    return Calibration(
        model=DEMO_CAMERA["model"], image_size=tuple(DEMO_CAMERA["image_size"]), K=DEMO_CAMERA["K"].copy(),
        dist=DEMO_CAMERA["dist"].copy(), rvecs=np.asarray(data["rvecs"], dtype=float).reshape(n, 3),
        tvecs=1000.0 * np.asarray(data["tvecs"], dtype=float).reshape(n, 3), rms=0.0, per_view_rms=np.zeros(n),
        residuals=[], std={}, std_rvecs=np.zeros((n, 3)), std_tvecs=np.zeros((n, 3)), covariance=np.zeros((0, 0)),
        free_parameters=[], sigma=0.0, iterations=0, stop_reason="the true camera of camcal demo (rendered)",
        meta={"unit": "mm", "square": 1000.0 * SQUARE_M, "pattern": list(PATTERN)})


def _truth_rows(cal):
    """``(name, true, recovered, std, z)`` of every parameter of the demo
    camera, ``z = (recovered - true) / std``."""
    K, d = DEMO_CAMERA["K"], DEMO_CAMERA["dist"]
    true = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
    true.update(zip(("k1", "k2", "p1", "p2", "k3"), d))
    got = cal.parameters()
    rows = []
    for name, t in true.items():
        s = cal.std.get(name, math.nan)
        z = (got[name] - t) / s if s and np.isfinite(s) else math.nan
        rows.append((name, float(t), float(got[name]), float(s), float(z)))
    return rows


def _worst(rows) -> float:
    return max((abs(z) for *_, z in rows if np.isfinite(z)), default=0.0)


def compare(cal) -> str:
    """A table of true against recovered parameters, with the deviation in
    standard deviations."""
    rows = _truth_rows(cal)
    lines = ["recovered against true camera:", f"  {'':4} {'true':>12} {'recovered':>12} {'std':>10} {'z':>6}"]
    lines += [f"  {name:4} {t:12.6g} {fmt_estimate(g, s):>12} {s:10.3g} {z:6.2f}" for name, t, g, s, z in rows]
    worst = _worst(rows)
    verdict = "within" if worst <= 3 else "NOT within"
    lines.append(f"every parameter is {verdict} 3 standard deviations of the truth (worst |z| = {worst:.2f})")
    return "\n".join(lines)


def truth_section(ctx) -> str:
    """The report section of the demo: the recovered camera against the
    true one (rows with ``|z| > 3`` marked)."""
    import html

    rows = _truth_rows(ctx.calibration)
    high = " class='hi'"
    body = "".join(
        f"<tr{high if np.isfinite(z) and abs(z) > 3 else ''}><td>{html.escape(name)}</td>"
        f"<td class='num'>{t:.6g}</td><td class='num'>{fmt_estimate(g, s)}</td><td class='num'>{s:.3g}</td>"
        f"<td class='num'>{f'{z:+.2f}' if np.isfinite(z) else '—'}</td></tr>" for name, t, g, s, z in rows)
    worst = _worst(rows)
    verdict = "within" if worst <= 3 else "NOT within"
    return (f"<p>The views were rendered with a known camera (<code>camcal.synth.DEMO_CAMERA</code>); every "
            f"parameter is {verdict} 3 standard deviations of the truth (worst |z| = {worst:.2f}).</p>"
            "<table class='views'><thead><tr><th>parameter</th><th>true</th><th>recovered</th><th>std</th>"
            "<th>z = (recovered − true) / std</th></tr></thead><tbody>" + body + "</tbody></table>")


def report_sections():
    """The report's sections with :func:`truth_section` after the parameters."""
    from .report import SECTIONS, Section

    sections = list(SECTIONS)
    at = [s.id for s in sections].index("parameters") + 1
    sections.insert(at, Section("truth", "Recovered against the truth", truth_section))
    return sections
