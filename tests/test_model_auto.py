"""--model auto: the model is chosen by cross-validation and residual
structure, not by RMS; and the whole judging path through the CLI."""

import json

import numpy as np
import pytest

import camcal
from camcal.select import format_table, select_model
from judge_sets import SIZE, good_set, rendered_views

THIN_PRISM = np.array([-0.21, 0.09, 0.0006, -0.0004, -0.02, 0, 0, 0, 0.004, -0.002, 0.003, 0.001])
TANGENTIAL = np.array([-0.21, 0.09, 0.004, -0.003, -0.02])


def test_select_tangential_lens():
    obj, img, _ = good_set(dist=TANGENTIAL, model="brown5", seed=2)
    best, table = select_model(obj, img, SIZE)
    assert best == "brown5"
    rows = {r["model"]: r for r in table}
    assert set(rows) >= {"none", "radial3", "brown5", "rational8", "thin_prism12"}
    assert set(camcal.MODEL_PARAMETERS) <= set(rows)            # fisheye models too, when built
    assert not rows["none"]["passes"] and not rows["radial3"]["passes"]
    # not by RMS: the richest model has the lowest RMS but is not chosen
    assert rows["thin_prism12"]["rms"] < rows["brown5"]["rms"] and rows["brown5"]["chosen"]
    cols, cells = format_table(table)
    assert cols[0] == "model" and any(c[0] == "* brown5" for c in cells)


def test_select_thin_prism_lens():
    obj, img, _ = good_set(dist=THIN_PRISM, model="thin_prism12", seed=1)
    best, table = select_model(obj, img, SIZE, candidates=["none", "radial3", "brown5", "rational8", "thin_prism12"])
    assert best == "thin_prism12"
    assert [r["model"] for r in table] == ["none", "radial3", "brown5", "rational8", "thin_prism12"]


def test_select_reports_failures():
    obj, img, _ = good_set(seed=3)

    def fit(model):
        if model == "rational8":
            raise camcal.DegenerateError("the views do not determine it")
        return camcal.calibrate(obj[:6], img[:6], SIZE, model=model)

    best, table = select_model(obj[:6], img[:6], SIZE, candidates=["brown5", "thin_prism12", "rational8"], fit=fit)
    row = {r["model"]: r for r in table}
    assert row["rational8"]["note"].startswith("failed") and "do not determine it" in row["rational8"]["note"]
    assert best in ("brown5", "thin_prism12")
    # a name that is no model is a mistake in the call, not a failed fit
    with pytest.raises(camcal.InvalidInputError, match=r"candidates: unknown model 'no_such_model'; use names of "
                                                       r"none, radial3, "):
        select_model(obj[:6], img[:6], SIZE, candidates=["brown5", "no_such_model"])


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    from camcal import io

    folder = tmp_path_factory.mktemp("photos")
    data = rendered_views(10, seed=11)[3]
    for i, im in enumerate(data["images"]):
        io.write_png(folder / f"view_{i:02d}.png", im)
    return folder


def test_cli_calibrate_judges_the_result(rendered, tmp_path, capsys):
    from camcal import cli, io

    out, report = tmp_path / "camera.json", tmp_path / "report.html"
    code = cli.main(["calibrate", str(rendered), "--pattern", "9x6", "--square", "30mm", "--model", "auto",
                     "--cross-validate", "-o", str(out), "--report", str(report)])
    text = capsys.readouterr()
    assert code == 0, text.err
    assert "model comparison" in text.out and "* " in text.out
    assert "projection uncertainty (1 sigma)" in text.out and "worst" in text.out
    assert "outliers: none" in text.out
    assert "cross-validation (two interleaved halves)" in text.out
    c = io.load(out)
    assert c.model in camcal.MODEL_PARAMETERS and c.meta["options"]["model"] == c.model
    assert c.meta["outliers"]["removed"] == [] and "uncertainty" in c.meta
    assert c.meta["cross_validation"]["consistent"], c.meta["cross_validation"]["verdict"]  # rendered, consistent
    json.dumps(c.meta["uncertainty"])
    html = report.read_text()
    for sid in ("uncertainty", "outliers", "cross-validation", "model-choice", "guidance"):
        assert f'<section id="{sid}">' in html, sid
    # the chosen model's row is highlighted, its numbers right-aligned, the card says how it was chosen
    table = html[html.index('<section id="model-choice">'):]
    table = table[:table.index("</section>")]
    assert table.count("<tr class='hi'>") == 1 and f"<tr class='hi'><td class='name'>{c.model}" in table
    assert "<td class='num'>" in table and "(passes up to 3)" in table
    assert "chosen by --model auto (see Model choice)" in html
    assert "Projection uncertainty (1 sigma) over the area the corners covered" in html
    # a saved model keeps what the uncertainty needs
    assert np.all(np.isfinite(c.projection_uncertainty(grid=(6, 5))))


def test_cli_keep_outliers_and_planted_corner(rendered, tmp_path, capsys):
    from camcal import cli, io

    out = tmp_path / "camera.json"
    code = cli.main(["calibrate", str(rendered), "--pattern", "9x6", "--square", "30mm", "--keep-outliers",
                     "-o", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "outliers:" not in text and "outlier rejection" not in text
    assert " views used (distance: camera to the centre of the view's corners)" in text
    assert "outliers" not in io.load(out).meta


def test_select_with_too_few_views_for_cross_validation():
    obj, img, _ = good_set(seed=3, dist=np.array([-0.21, 0.09, 0.004, -0.003, -0.02]))
    best, table = select_model(obj[:5], img[:5], SIZE, candidates=["none", "radial3", "brown5"])
    assert best in ("radial3", "brown5")                   # never "none" for a distorted lens
    assert all("cv_error" in r for r in table)


def test_least_bad_prefers_a_determined_fit(monkeypatch):
    """When no model passes, a fit with undetermined parameters is not
    chosen over a determined one, even with a better score."""
    import math
    from types import SimpleNamespace

    import camcal.calib
    import camcal.select as sel

    def fake_cal(model, **kw):
        inf = model == "thin_prism12"
        return SimpleNamespace(free_parameters=["fx", "fy"], rms=0.4, sigma=0.3,
                               std={"fx": math.inf if inf else 1.0, "fy": 1.0})

    monkeypatch.setattr(camcal.calib, "calibrate", lambda o, i, s, model, **kw: fake_cal(model))
    monkeypatch.setattr(sel, "residual_structure", lambda c: {"ratio": 2.0, "limit": 1.25})
    ratios = {"brown5": 5.0, "thin_prism12": 4.0}
    monkeypatch.setattr(sel, "cross_validate", lambda o, i, s, model, **kw: {
        "median_ratio": ratios[model], "median_diff": 1.0, "joint_ratio": 1.0, "joint_limit": 2.0})
    best, table = select_model([], [], (640, 480), candidates=["brown5", "thin_prism12"])
    assert best == "brown5"


def test_least_bad_is_the_simplest_close_to_the_best(monkeypatch):
    """When no model passes, a richer model that lowers the score a little
    is not taken over a simpler one (wide_11x8: thin_prism12 against
    radial3); a simpler one whose RMS is far worse is not taken either
    (gopro_wide: none against the rest)."""
    from types import SimpleNamespace

    import camcal.calib
    import camcal.select as sel

    #            rms     structure / 1.35, cv ratio
    fits = {"none": (14.12, 16.67, 0.1), "radial3": (0.0578, 1.62, 0.1), "brown5": (0.0576, 1.68, 0.1),
            "thin_prism12": (0.0558, 1.24, 0.2)}

    def fake_cal(model):
        n = {"none": 4, "radial3": 7, "brown5": 9, "thin_prism12": 16}[model]
        return SimpleNamespace(free_parameters=[f"p{k}" for k in range(n)], rms=fits[model][0], sigma=0.05,
                               std={"fx": 1.0}, model=model)

    monkeypatch.setattr(camcal.calib, "calibrate", lambda o, i, s, model, **kw: fake_cal(model))
    monkeypatch.setattr(sel, "residual_structure", lambda c: {"ratio": 1.35 * fits[c.model][1], "limit": 1.35})
    monkeypatch.setattr(sel, "cross_validate", lambda o, i, s, model, **kw: {
        "median_ratio": fits[model][2], "median_diff": 0.01, "joint_ratio": 1.0, "joint_limit": 2.0})
    best, table = select_model([], [], (1280, 960), candidates=list(fits))
    assert best == "radial3"
    assert "simplest close to the best" in next(r["note"] for r in table if r["chosen"])
    # A simpler fit close in score but far worse in RMS: not taken.
    fits["radial3"] = (0.0578 * sel.FALLBACK_RMS * 1.1, 1.3, 0.1)
    assert select_model([], [], (1280, 960), candidates=list(fits))[0] == "brown5"
    # A best fit without an RMS: still a choice, not a crash.
    nan = float("nan")
    saved, fits["thin_prism12"] = fits["thin_prism12"], (nan, 1.24, 0.2)
    assert select_model([], [], (1280, 960), candidates=list(fits))[0] in fits
    fits["thin_prism12"] = saved
    # A simpler fit further from the best score than FALLBACK_SCORE: the best.
    fits["radial3"] = (0.0578, 1.24 * sel.FALLBACK_SCORE * 1.01, 0.1)
    fits["brown5"] = (0.0576, 1.24 * sel.FALLBACK_SCORE * 1.01, 0.1)
    assert select_model([], [], (1280, 960), candidates=list(fits))[0] == "thin_prism12"


def test_a_model_the_output_cannot_hold_still_sets_the_mark(monkeypatch):
    """gopro_wide to a ROS file: thin_prism12 (which ROS cannot hold) is the
    best fit, fisheye4 the simplest close to it. Left out of the table,
    radial3 became the best of the rest and chose itself; judged but not
    allowed, it only sets the mark, and the choice is that of a JSON file."""
    from types import SimpleNamespace

    import camcal.calib
    import camcal.select as sel

    #              params  rms     structure (limit 1.25), cv ratio: gopro_wide's
    fits = {"radial3": (7, 0.4416, 6.276, 4.456), "brown5": (9, 0.4388, 6.353, 2.854),
            "rational8": (12, 0.4157, 6.460, 5.864), "thin_prism12": (16, 0.4056, 6.243, 6.141),
            "fisheye4": (8, 0.4203, 6.307, 6.081)}

    def fake_cal(model):
        return SimpleNamespace(free_parameters=[f"p{k}" for k in range(fits[model][0])], rms=fits[model][1],
                               sigma=0.3, std={"fx": 1.0}, model=model)

    monkeypatch.setattr(camcal.calib, "calibrate", lambda o, i, s, model, **kw: fake_cal(model))
    monkeypatch.setattr(sel, "residual_structure", lambda c: {"ratio": fits[c.model][2], "limit": 1.25})
    monkeypatch.setattr(sel, "cross_validate", lambda o, i, s, model, **kw: {
        "median_ratio": fits[model][3], "median_diff": 2.0, "joint_ratio": 1.0, "joint_limit": 2.0})
    everything = select_model([], [], (1280, 960), candidates=list(fits))[0]
    assert everything == "fisheye4"
    ros = [m for m in fits if m != "thin_prism12"]
    assert select_model([], [], (1280, 960), candidates=ros)[0] == "radial3"  # what leaving it out did
    best, table = select_model([], [], (1280, 960), candidates=list(fits), allowed=ros)
    assert best == everything
    assert not next(r for r in table if r["model"] == "thin_prism12")["chosen"]
    with pytest.raises(camcal.InvalidInputError, match="allowed"):
        select_model([], [], (1280, 960), candidates=list(fits), allowed=["double_sphere"])
    # Only a model the output cannot hold passes: the choice says so.
    fits["thin_prism12"] = (16, 0.4056, 1.0, 0.9)
    best, table = select_model([], [], (1280, 960), candidates=list(fits), allowed=ros)
    assert best != "thin_prism12"
    assert "(no allowed model passed; the simplest close to the best)" in next(r["note"] for r in table if r["chosen"])


def test_a_model_that_folds_back_inside_the_image_is_chosen_last(monkeypatch):
    """wide_11x8: radial3 and brown5 fold back over 79 % of the image border,
    fisheye4 not: among fits alike, the one valid over the whole image."""
    from types import SimpleNamespace

    import camcal.calib
    import camcal.select as sel

    #           params  rms    structure, cv ratio, fold
    fits = {"radial3": (7, 0.0578, 1.0, 0.28, 0.79), "fisheye4": (8, 0.0572, 1.0, 0.26, 0.0)}

    def fake_cal(model):
        return SimpleNamespace(free_parameters=[f"p{k}" for k in range(fits[model][0])], rms=fits[model][1],
                               sigma=0.05, std={"fx": 1.0}, model=model)

    monkeypatch.setattr(camcal.calib, "calibrate", lambda o, i, s, model, **kw: fake_cal(model))
    monkeypatch.setattr(sel, "residual_structure", lambda c: {"ratio": fits[c.model][2], "limit": 1.25})
    monkeypatch.setattr(sel, "cross_validate", lambda o, i, s, model, **kw: {
        "median_ratio": fits[model][3], "median_diff": 0.01, "joint_ratio": 1.0, "joint_limit": 2.0})
    monkeypatch.setattr(sel, "_folds", lambda c: fits[c.model][4])
    best, table = select_model([], [], (1280, 960), candidates=list(fits))
    assert best == "fisheye4"  # both pass; radial3 has fewer parameters but folds
    assert "folds back over 79 % of the image border" in table[0]["note"]
    assert table[1]["note"] == "chosen: the simplest adequate model that does not fold back inside the image"
    for m in fits:  # both fail: the same preference among the near-best
        fits[m] = fits[m][:2] + (2.0,) + fits[m][3:]
    best, table = select_model([], [], (1280, 960), candidates=list(fits))
    assert best == "fisheye4"
    assert table[1]["note"].endswith("(no model passed; the simplest close to the best; simpler ones fold back "
                                     "inside the image)")
    fits["fisheye4"] = fits["fisheye4"][:4] + (0.1,)  # both fold: the simplest
    assert select_model([], [], (1280, 960), candidates=list(fits))[0] == "radial3"
    # Only a richer model folds (boofcv_sony_chess: fisheye4): nothing simpler was passed over.
    fits["radial3"], fits["fisheye4"] = fits["radial3"][:4] + (0.0,), fits["fisheye4"][:4] + (0.4,)
    for structure, said in ((1.0, "chosen: the simplest adequate model"),
                            (2.0, "no model passed; the simplest close to the best)")):
        for m in fits:
            fits[m] = fits[m][:2] + (structure,) + fits[m][3:]
        best, table = select_model([], [], (1280, 960), candidates=list(fits))
        assert best == "radial3" and table[0]["note"].endswith(said), table[0]["note"]


def test_select_model_uses_the_given_fit():
    """select_model judges the fit it is given (the CLI's final fit)."""
    obj, img, _ = good_set(noise=0.2, seed=0)
    fits = {}

    def fit(model):
        fits[model] = camcal.calibrate(obj, img, SIZE, model=model)
        return fits[model]

    best, table = select_model(obj, img, SIZE, candidates=["radial3", "brown5"], fit=fit)
    for row in table:
        assert row["calibration"] is fits[row["model"]]


NO_K3 = {**camcal.synth.DEMO_CAMERA, "dist": np.array([-0.21, 0.09, 0.0, 0.0, 0.0])}


def test_a_weak_last_term_is_held_when_that_fits_as_well():
    """A lens without k3 seen at small tilts: radial3's k3 is within 1 sigma
    of 0 and tied to k2; the same model with k3 held is judged in the next
    row and chosen, with a better determined k2."""
    data = camcal.synth.correspondences(10, camera=NO_K3, max_tilt=20, noise=0.2)
    args = data["object_points"], data["image_points"], data["image_size"]
    best, table = select_model(*args, candidates=["none", "radial3", "brown5"])
    labels = [format_table([r])[1][0][0].strip("* ") for r in table]
    assert labels == ["none", "radial3", "radial3 k3=0", "brown5"]
    free, held = table[1], table[2]
    assert best == "radial3" and held["chosen"] and not free["chosen"] and held["hold"] == {"k3": 0.0}
    assert "k3 = " in free["note"] and "held at 0 in the next row" in free["note"]
    assert held["parameters"] == free["parameters"] - 1 and held["passes"]
    cal = held["calibration"]
    assert cal.fixed == {"k3": 0.0} and "k3" not in cal.std
    assert cal.std["k2"] < 0.5 * free["calibration"].std["k2"]
    assert abs(cal.dist[1] - 0.09) < 3 * cal.std["k2"]
    # the same data calibrated by hand with the hold: the same fit
    hand = camcal.calibrate(*args, model="radial3", fix={"k3": 0})
    np.testing.assert_allclose(cal.K, hand.K, rtol=1e-9)
    # asked not to: the table is the candidates alone
    best, table = select_model(*args, candidates=["none", "radial3", "brown5"], hold_weak_terms=False)
    assert best == "radial3" and [r["hold"] for r in table] == [{}, {}, {}] and table[1]["chosen"]


def test_a_determined_last_term_is_not_held():
    data = camcal.synth.correspondences(10, noise=0.2)             # k3 = -0.02, well seen at 45 degrees
    _, table = select_model(data["object_points"], data["image_points"], data["image_size"],
                            candidates=["radial3", "brown5"])
    assert [r["hold"] for r in table] == [{}, {}]


def test_a_held_term_that_fits_worse_is_not_chosen(monkeypatch):
    """The held row is judged by the same rule as the candidates: where it
    does not pass, the free model stays chosen and the row says why."""
    import camcal.select as select

    data = camcal.synth.correspondences(10, camera=NO_K3, max_tilt=20, noise=0.2)
    judged = select._judged

    def worse(model, hold, *a):
        row = judged(model, hold, *a)
        if hold:
            row.update(passes=False, note="residual pattern 9.0x the noise")
        return row

    monkeypatch.setattr(select, "_judged", worse)
    best, table = select_model(data["object_points"], data["image_points"], data["image_size"],
                               candidates=["none", "radial3"])
    assert [r["chosen"] for r in table] == [False, True, False] and best == "radial3"
    assert table[2]["note"].endswith("(holding k3 fits worse: not chosen)")


def test_a_fit_of_one_argument_gets_no_held_row():
    data = camcal.synth.correspondences(10, camera=NO_K3, max_tilt=20, noise=0.2)
    args = data["object_points"], data["image_points"], data["image_size"]

    def fit(model):
        return camcal.calibrate(*args, model=model)

    best, table = select_model(*args, candidates=["none", "radial3"], fit=fit)
    assert [r["hold"] for r in table] == [{}, {}] and not any("failed" in r["note"] for r in table)


def test_a_held_row_that_passes_where_no_candidate_did_is_chosen_as_adequate(monkeypatch):
    import camcal.select as select

    data = camcal.synth.correspondences(10, camera=NO_K3, max_tilt=20, noise=0.2)
    judged = select._judged

    def only_held_passes(model, hold, *a):
        row = judged(model, hold, *a)
        if not hold:
            worse = 3.0 if model == "none" else 1.5
            row.update(passes=False, structure=worse * row["structure_limit"], note="residual pattern")
        return row

    monkeypatch.setattr(select, "_judged", only_held_passes)
    best, table = select_model(data["object_points"], data["image_points"], data["image_size"],
                               candidates=["none", "radial3"])
    chosen = [r for r in table if r["chosen"]]
    assert [(r["model"], r["hold"], r["passes"]) for r in chosen] == [("radial3", {"k3": 0.0}, True)]
    assert chosen[0]["note"] == "chosen: the simplest adequate model", chosen[0]["note"]
