"""camcal.report: a self-contained HTML report, checked in headless Chromium."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from camcal import report  # noqa: E402
from camcal.report import SECTIONS, Section, distort_normalized, distortion_displacement, write_report  # noqa: E402
from test_io import fake_calibration  # noqa: E402

SECTION_IDS = ["summary", "parameters", "per-view", "residuals", "coverage", "distortion", "poses", "views"]


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _run_chromium(*args: str) -> subprocess.CompletedProcess:
    exe = _chromium()
    if exe is None:
        pytest.skip("headless Chromium is not installed (apt-get install chromium); CI installs it")
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr", "--v=0",
           "--hide-scrollbars", "--virtual-time-budget=10000", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _console_errors(stderr: str) -> list[str]:
    """Console output of the page (the report logs nothing, so any line is a
    problem) and uncaught exceptions. Chromium logs console.error as INFO."""
    return [line for line in stderr.splitlines() if ":CONSOLE" in line or "Uncaught" in line]


def test_console_errors_are_caught(tmp_path):
    page = tmp_path / "bad.html"
    page.write_text("<html><body><script>console.error('boom'); undefinedFn();</script></body></html>")
    errors = _console_errors(_run_chromium("--dump-dom", page.as_uri()).stderr)
    assert any("boom" in e for e in errors) and any("Uncaught" in e for e in errors)


def test_displacement_matches_the_opencv_formula():
    # each photo pixel (u, v) lies at the distorted image of the ideal pinhole pixel (u - du, v - dv)
    cv2 = pytest.importorskip("cv2")
    c = fake_calibration("thin_prism12")
    u, v, du, dv = distortion_displacement(c, step=97)
    assert np.all(np.isfinite(du)) and np.max(np.hypot(du, dv)) > 1
    K = c.K
    y = (v - dv - K[1, 2]) / K[1, 1]
    x = (u - du - K[0, 2]) / K[0, 0]
    pts = np.c_[x.ravel(), y.ravel(), np.ones(x.size)]
    proj, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, c.dist)
    np.testing.assert_allclose(proj.reshape(-1, 2), np.c_[u.ravel(), v.ravel()], atol=1e-6)
    xd, yd = distort_normalized(np.array([0.0]), np.array([0.0]), c.dist)
    assert xd[0] == pytest.approx(0) and yd[0] == pytest.approx(0)


def test_correlation_labels_take_the_more_legible_ink():
    # WCAG's published example: #767676 on white has a contrast ratio of 4.54
    assert 1.05 / (report._luminance((0x76 / 255,) * 3) + 0.05) == pytest.approx(4.54, abs=0.005)
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("RdBu_r")
    assert report._legible_on(cmap(1.0)) == "white"  # darkest red
    assert report._legible_on(cmap(0.75)) == report.INK  # correlation 0.5: light red
    assert report._legible_on((1.0, 1.0, 1.0)) == report.INK and report._legible_on((0.0, 0.0, 0.0)) == "white"


def test_report_has_every_section(tmp_path):
    c = fake_calibration("rational8", n_views=6)
    path = write_report(c, tmp_path / "report.html")
    text = path.read_text()
    for sid in SECTION_IDS:
        assert re.search(rf'<section id="{sid}"><h2>', text), sid
    assert "http://" not in text and "https://" not in text  # nothing fetched from the network
    assert text.count("data:image/png;base64,") == 6 + c.rvecs.shape[0]  # 6 figures + thumbnails
    assert "partial board (45 of 54 corners)" in text  # warnings are shown
    with pytest.raises(FileExistsError, match="--force"):
        write_report(c, path)
    write_report(c, path, force=True)


def test_report_with_images_and_without_views(tmp_path):
    c = fake_calibration("brown5", n_views=3, image_size=(640, 480))
    images = [np.full((480, 640), 90 + 40 * i, np.uint8) for i in range(3)]
    text = write_report(c, tmp_path / "r.html", images=images).read_text()
    assert "blank canvas" not in text
    assert text.count("data:image/") == 6 + 3
    from camcal import io

    bare = io.load(io.save(c, tmp_path / "camera_ros.yaml"))  # the camera model only, no views
    text = write_report(bare, tmp_path / "bare.html").read_text()
    assert "holds no per-view data" in text
    for sid in SECTION_IDS:
        assert f'<section id="{sid}">' in text


def test_sections_are_a_hook(tmp_path):
    extra = Section("outliers", "Outliers", lambda ctx: f"<p>{ctx.n_views} views checked</p>")
    path = write_report(fake_calibration(n_views=3), tmp_path / "r.html", sections=[SECTIONS[0], extra])
    text = path.read_text()
    assert '<section id="outliers"><h2>Outliers</h2>' in text and "3 views checked" in text
    assert '<section id="poses">' not in text


def test_report_renders_in_chromium(tmp_path):
    c = fake_calibration("brown5", n_views=10)
    rng = np.random.default_rng(1)
    images = [rng.integers(0, 255, (960, 1280), dtype=np.uint8) for _ in range(5)]  # thumbnails 6..10: blank
    path = write_report(c, tmp_path / "report.html", images=images)
    dom = _run_chromium("--dump-dom", path.as_uri())
    assert dom.returncode == 0, dom.stderr[-2000:]
    for sid in SECTION_IDS:
        assert f'<section id="{sid}">' in dom.stdout, sid
    body = re.search(r"<body[^>]*>", dom.stdout).group(0)
    n_images = int(re.search(r'data-image-count="(\d+)"', body).group(1))
    assert n_images == 6 + 10
    assert 'data-images="ok"' in body, body  # every <img> decoded (naturalWidth > 0)
    assert _console_errors(dom.stderr) == []
    shot = tmp_path / "report.png"
    run = _run_chromium(f"--screenshot={shot}", "--window-size=1280,4000", path.as_uri())
    assert run.returncode == 0 and shot.stat().st_size > 50_000
    assert _console_errors(run.stderr) == []


@pytest.mark.parametrize("model", ["brown5", "rational8", "thin_prism12"])
def test_numpy_projection_matches_camcal(model):
    import camcal

    if not hasattr(camcal, "project_points"):
        pytest.skip("camcal.project_points is not built yet")
    c = fake_calibration(model, n_views=3)
    for obj, r, t in zip(c.object_points, c.rvecs, c.tvecs):
        ours = report.project_points(obj, r, t, c.K, c.dist, model=model)
        theirs = camcal.project_points(obj, r, t, c.K, c.dist, model=model)
        np.testing.assert_allclose(ours, theirs, atol=1e-8)


@pytest.mark.parametrize("model, n_views", [("none", 3), ("thin_prism12", 1), ("radial3", 2)])
def test_report_edge_cases(tmp_path, model, n_views):
    c = fake_calibration(model, n_views=n_views)
    c.sigma = float("nan")          # not computed
    c.std["fx"] = float("inf")       # undetermined
    text = write_report(c, tmp_path / "r.html").read_text()
    assert "undetermined" in text
    for sid in SECTION_IDS:
        assert f'<section id="{sid}">' in text


def test_removed_corners_are_marked_on_their_view(tmp_path):
    import camcal

    data = camcal.synth.correspondences(10, noise=0.2)
    img = [p.copy() for p in data["image_points"]]
    img[3][7] += [5.0, -4.0]
    cal, rep = camcal.reject_outliers(data["object_points"], img, data["image_size"])
    assert [(r["view"], r["index"]) for r in rep.removed] == [(3, 7)]
    assert report._removed_corners(cal) == {3: [list(img[3][7])]}
    text = write_report(cal, tmp_path / "r.html").read_text()
    assert "Red crosses: corners removed as outliers." in text
    assert text.count(" removed</span>") == 1 and "53 corners · 1 removed" in text


def test_a_small_rms_of_a_model_that_does_not_fit_is_not_shown_as_good(tmp_path):
    from camcal.judge import MISFIT_PREFIX

    c = fake_calibration(n_views=3)
    assert '<span class="good">' in write_report(c, tmp_path / "a.html", sections=[SECTIONS[0]]).read_text()
    c.meta = dict(c.meta or {}, warnings=[f"{MISFIT_PREFIX} 6.3 times their noise (...)"])
    text = write_report(c, tmp_path / "b.html", sections=[SECTIONS[0]]).read_text()
    assert '<span class="warn">' in text and "the residuals have a pattern (see Warnings)" in text


def test_a_long_model_name_fits_its_tile(tmp_path):
    text = write_report(fake_calibration("double_sphere", n_views=3), tmp_path / "r.html", sections=[SECTIONS[0]])
    assert '<div class="v long">double_sphere</div>' in text.read_text()
    assert '<div class="v">brown5</div>' in write_report(fake_calibration(n_views=3), tmp_path / "b.html",
                                                         sections=[SECTIONS[0]]).read_text()


def test_the_model_card_marks_held_terms():
    c = fake_calibration("radial3")
    c.fixed = {"k3": 0.0}
    assert report._model_terms(c) == "k1, k2 (k3 held)"
    c.fixed = {"fx": 900.0}  # intrinsics are in "Held fixed", not among the lens terms
    assert report._model_terms(c) == "k1, k2, k3"
    c.fixed = {"k1": 0.0, "k2": 0.0, "k3": 0.0}
    assert report._model_terms(c) == "none free (k1, k2, k3 held)"
    assert report._model_terms(fake_calibration("none")) == "no distortion"


def test_views_are_named_as_the_command_names_them():
    c = fake_calibration(n_views=3)
    c.meta = dict(c.meta, files=["/p/day1/a.jpg", "/p/day2/a.jpg", "/p/day2/b.jpg"])
    ctx = report.ReportContext(c)
    assert [ctx.file_name(i) for i in range(3)] == ["day1/a.jpg", "day2/a.jpg", "day2/b.jpg"]
    c.meta = dict(c.meta, files=["/p/day1/a.jpg", "/q/b.jpg", None])
    ctx = report.ReportContext(c)
    assert [ctx.file_name(i) for i in range(3)] == ["a.jpg", "b.jpg", "view 3"]


def test_the_distortion_map_grays_out_what_lies_beyond_the_fold():
    # over the photo's pixels: those beyond the largest image radius the polynomial reaches have no ray
    c = fake_calibration("brown5")
    c.K = np.array([[500.0, 0, 639.5], [0, 500, 479.5], [0, 0, 1]])
    c.dist = np.array([-0.4, 0.05, 0, 0, 0.0])  # r (1 + k1 r^2 + k2 r^4) turns at r = 1.0360 (normalised)
    u, v, du, dv = distortion_displacement(c)
    beyond = ~np.isfinite(np.hypot(du, dv))
    fold = min(abs(x) for x in np.roots([5 * 0.05, 0, 3 * -0.4, 0, 1]) if abs(x.imag) < 1e-12)
    reach = fold * (1 - 0.4 * fold**2 + 0.05 * fold**4)  # the image radius at the fold
    r = np.hypot((u - 639.5) / 500, (v - 479.5) / 500)
    assert np.all(beyond[r > reach * (1 + 1e-6)]) and not np.any(beyond[r < reach * (1 - 1e-6)])
    assert 0.5 < beyond.mean() < 0.9  # (the image radius reaches only 0.65 f: most of the photo)
    html = report._distortion(report.ReportContext(c))
    assert f"Gray ({100 * beyond.mean():.0f} % of the image): beyond the model's valid region" in html
    assert "where the model is valid" in html
    mild = fake_calibration("brown5")
    assert "Gray" not in report._distortion(report.ReportContext(mild))





def _thumbnail(text: str, view: int) -> np.ndarray:
    """View ``view``'s thumbnail in a report, decoded as RGB (Pillow, which
    matplotlib needs)."""
    import base64
    import io as _bytes

    from PIL import Image

    m = re.search(rf'class="thumb" alt="view {view}" src="data:image/\w+;base64,([^"]+)"', text)
    return np.asarray(Image.open(_bytes.BytesIO(base64.b64decode(m.group(1)))).convert("RGB")).astype(int)


def test_thumbnails_show_each_photo_in_its_colours(tmp_path):
    """Colour photos keep their colours; 12-bit data in 16-bit arrays is
    brought to 8 bits as the detector does, not drawn black; a photo given
    shrunk is drawn over the whole image; fine detail is averaged, not
    aliased by taking every k-th pixel."""
    c = fake_calibration("brown5", n_views=5, image_size=(1280, 960))
    red = np.zeros((960, 1280, 3), np.uint8)
    red[...] = (200, 60, 40)
    twelve_bit = np.full((960, 1280), 3000, np.uint16)       # 3000 >> 4 = 187
    stripes = np.zeros((960, 1280), np.uint8)
    stripes[:, ::3] = 255                                    # mean 85; every 3rd column: all 255
    rgba_small = np.zeros((240, 320, 4), np.uint8)           # shrunk 4x, alpha ignored
    rgba_small[...] = (30, 60, 210, 0)
    text = write_report(c, tmp_path / "r.html", images=[red, twelve_bit, stripes, rgba_small, None]).read_text()
    for view, want in ((1, (200, 60, 40)), (2, (187, 187, 187)), (3, (85, 85, 85)), (4, (30, 60, 210))):
        thumb = _thumbnail(text, view)
        assert thumb.shape[1] == 330                         # a 3.3-inch tile at 100 dpi
        # the photo's pixels (the median over the tile: the corners are small dots)
        assert np.abs(np.median(thumb.reshape(-1, 3), axis=0) - want).max() <= 6, (view, want)
    blank = _thumbnail(text, 5)
    assert np.median(blank.reshape(-1, 3), axis=0).min() > 225  # no photo: the blank canvas


def test_thumbnail_images_are_checked():
    from camcal.errors import InvalidInputError

    c = fake_calibration("brown5", n_views=2, image_size=(640, 480))
    for images, match in (([np.zeros((480, 640), bool)], r"images\[0\] has dtype bool"),
                          ([np.zeros(4)], r"images\[0\] has shape \(4,\)"),
                          ([np.zeros((480, 640)), np.full((480, 640), np.nan)], r"images\[1\] holds NaN"),
                          (np.zeros((480, 640), np.uint8), "pass a list of images, one per view"),
                          (np.zeros((480, 640, 3), np.uint8), "images has 480 entries for 2 views"),  # a bare photo
                          (7, "images is of type int")):
        with pytest.raises(InvalidInputError, match=match):
            report.render_report(c, images=images)


def test_capture_guidance_says_no_problem_only_where_no_warning_says_one():
    # the capture checks can find nothing while the model's warnings (a
    # polynomial folding back before the corners, say) still ask for views
    import camcal
    from camcal.judge import _section_guidance

    c = fake_calibration("brown5")
    camcal.capture_guidance(c)
    c.meta["guidance"]["codes"] = []  # (the checks found nothing)
    c.meta["warnings"] = []
    assert "No capture problems found." in _section_guidance(report.ReportContext(c))
    c.meta["warnings"] = ["the lens model stops being valid inside the image: add views nearer the corners"]
    text = _section_guidance(report.ReportContext(c))
    assert "No capture problems found." not in text and "can still ask for other views" in text


def test_removed_corners_are_shown_in_crops_of_their_photos(tmp_path):
    # each removed corner in a square of its photo at full resolution, with
    # where the calibration projects it; a photo gone since: no crop
    from camcal.judge import _section_outliers
    from camcal.io import write_png

    c = fake_calibration("brown5", n_views=3)
    w, h = c.image_size
    photo = (np.indices((h, w)).sum(0) % 200).astype(np.uint8)
    files = [str(write_png(tmp_path / f"v{i}.png", photo)) for i in range(2)] + [str(tmp_path / "gone.png")]
    c.meta.update(files=files, square=25.0)
    removed = [{"view": v, "index": 0, "residual": res, "uv": [30.0 + v, 12.0], "id": [1, 1], "reason": "> 5 sigma"}
               for v, res in ((0, 3.5), (1, 9.0), (2, 4.0))]
    c.meta["outliers"] = {"removed": removed, "dropped_views": [], "kept_views": [0, 1, 2], "sigma_robust": 0.3,
                          "k": 5.0, "threshold": 1.5, "n_points": 100}
    text = _section_outliers(report.ReportContext(c))
    crops = re.findall(r'alt="view (\d), removed corner 1,1"', text)
    assert crops == ["2", "1"]  # the largest residual first; the view whose photo is gone has none
    assert "9.00 px" in text and "Red ×: where the detector found the corner" in text
    c.meta["files"] = []  # (a calibration from the Python API, without its photos)
    assert "removed corner" not in _section_outliers(report.ReportContext(c))
