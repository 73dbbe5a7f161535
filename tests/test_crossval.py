"""Cross-validation: consistent sets agree, a too-simple model is flagged."""

import math

import numpy as np
import pytest

import camcal
from camcal.crossval import fit_rotation, residual_structure
from judge_sets import DIST_TRUE, K_TRUE, SIZE, good_set, rendered_views

THIN_PRISM = np.array([-0.21, 0.09, 0.0006, -0.0004, -0.02, 0, 0, 0, 0.004, -0.002, 0.003, 0.001])


@pytest.mark.parametrize("seed", [0, 1])
def test_consistent_set_reports_no_model_error(seed):
    obj, img, _ = good_set(noise=0.2, seed=seed)
    res = camcal.cross_validate(obj, img, SIZE, model="brown5")
    assert res["consistent"], res["verdict"]
    assert res["verdict"].startswith("consistent")
    assert res["median_ratio"] < 3.0
    assert res["diff"].shape == (30, 40) and res["expected"].shape == (30, 40)
    assert res["halves"][0] == list(range(0, len(obj), 2))
    assert res["structure"] < 1.25
    assert res["rotation_deg"] < 0.5


@pytest.mark.parametrize("truth, model, fit", [(DIST_TRUE, "brown5", "none"), (THIN_PRISM, "thin_prism12", "radial3")])
def test_too_simple_model_is_flagged(truth, model, fit):
    obj, img, _ = good_set(noise=0.2, seed=1, dist=truth, model=model)
    res = camcal.cross_validate(obj, img, SIZE, model=fit)
    assert not res["consistent"]
    assert "too simple" in res["verdict"]
    good = camcal.cross_validate(obj, img, SIZE, model=model)
    assert good["consistent"], good["verdict"]


def test_compare_flags_a_different_camera(tmp_path):
    obj, img, _ = good_set(noise=0.2, seed=4)
    a = camcal.calibrate(obj[0::2], img[0::2], SIZE, model="brown5")
    b = camcal.calibrate(obj[1::2], img[1::2], SIZE, model="brown5")
    same = camcal.compare(a, b)
    assert same["consistent"]
    K2 = K_TRUE.copy()
    K2[:2, :2] *= 1.01                    # the other lens has a 1 % longer focal length: far beyond the noise
    obj2, img2, _ = good_set(noise=0.2, seed=5, K=K2)
    c = camcal.calibrate(obj2, img2, SIZE, model="brown5")
    diff = camcal.compare(a, c)
    assert not diff["consistent"] and "times larger than the noise explains" in diff["verdict"]
    # a shift of the principal point is almost a rotation of the camera
    # frame: the rotation fit takes it out
    import copy

    shifted = copy.deepcopy(a)
    shifted.K[0, 2] += 3.0
    res = camcal.compare(a, shifted)
    assert res["median_diff"] < 0.3 and 0.1 < res["rotation_deg"] < 0.3  # 3 px without the fit
    assert camcal.compare(a, a)["median_diff"] < 1e-9


def test_rotation_fit_recovers_a_rotation():
    rays = camcal.unproject_points(np.random.default_rng(0).uniform(0, 1000, (200, 2)), K_TRUE, DIST_TRUE)
    R = camcal.rodrigues([0.01, -0.02, 0.005])
    target = camcal.project_camera_points(rays @ R.T, K_TRUE, DIST_TRUE)

    def project(p):
        uv, _, jp = camcal.project_camera_points(p, K_TRUE, DIST_TRUE, jacobian=True)
        return uv, jp

    np.testing.assert_allclose(fit_rotation(rays, target, project), R, atol=1e-10)


def test_the_structure_limit_is_the_chi_square_test_at_a_thousandth():
    chi2 = pytest.importorskip("scipy.stats").chi2
    from camcal.crossval import STRUCTURE_RATIO, structure_limit

    for dof in (2, 6, 10, 20, 40, 60, 96, 500):
        limit = structure_limit(dof)
        # Wilson-Hilferty's quantile: the false-alarm rate within 0.07-0.13 % (0.35-1.7 % before, below 60 dof)
        exact = math.sqrt(chi2.ppf(0.999, dof) / dof)
        assert limit == max(STRUCTURE_RATIO, limit) and abs(limit - max(exact, STRUCTURE_RATIO)) < 0.02 * exact, dof
        if limit > STRUCTURE_RATIO:
            assert 7e-4 < chi2.sf(limit**2 * dof, dof) < 1.3e-3, dof
    assert math.isnan(structure_limit(0))


def test_residual_structure():
    obj, img, _ = good_set(noise=0.2, seed=2)
    ok = residual_structure(camcal.calibrate(obj, img, SIZE, model="brown5"))
    bad = residual_structure(camcal.calibrate(obj, img, SIZE, model="none"))
    assert 0.7 < ok["ratio"] < ok["limit"] and bad["ratio"] > 3 * bad["limit"]
    assert ok["sigma"] == pytest.approx(0.2, rel=0.15)


def test_cli_compare(tmp_path, capsys):
    from camcal import cli, io

    obj, img, _ = good_set(noise=0.2, seed=6)
    io.save(camcal.calibrate(obj[0::2], img[0::2], SIZE, model="brown5"), tmp_path / "a.json")
    io.save(camcal.calibrate(obj[1::2], img[1::2], SIZE, model="brown5"), tmp_path / "b.json")
    assert cli.main(["compare", str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 0
    text = capsys.readouterr().out
    assert "verdict: consistent" in text and "rotation" in text
    io.save(camcal.calibrate(obj, img, SIZE, model="none"), tmp_path / "c.json")
    assert cli.main(["compare", str(tmp_path / "a.json"), str(tmp_path / "c.json")]) == 1
    assert "too simple" in capsys.readouterr().out
    # Photos both used (the same corners): the comparison says its noise test
    # is weaker; calibrations of different photos share none, even where the
    # file names repeat (left/img1.jpg and right/img1.jpg).
    io.save(camcal.calibrate(obj, img, SIZE, model="brown5"), tmp_path / "d.json")
    for name, views in (("a.json", range(0, len(obj), 2)), ("b.json", range(1, len(obj), 2)),
                        ("d.json", range(len(obj)))):
        cal = io.load(tmp_path / name)
        cal.meta["files"] = [str(tmp_path / f"p{i:02d}.jpg") for i in views]
        cal.save(tmp_path / name, force=True)
    assert cli.main(["compare", str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 0
    assert "share" not in capsys.readouterr().err
    cal = io.load(tmp_path / "b.json")
    cal.meta["files"] = [str(tmp_path / f"p{i:02d}.jpg") for i in range(0, len(obj), 2)][:len(cal.rvecs)]
    cal.save(tmp_path / "b.json", force=True)  # a's names, other photos
    assert cli.main(["compare", str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 0
    assert "share" not in capsys.readouterr().err
    cli.main(["compare", str(tmp_path / "d.json"), str(tmp_path / "b.json")])
    err = capsys.readouterr().err
    assert f"share {len(range(1, len(obj), 2))} photos (e.g. p01.jpg)" in err and "weaker than it says" in err
    assert cli.main(["compare", str(tmp_path / "d.json"), str(tmp_path / "d.json")]) == 0  # one file twice
    captured = capsys.readouterr()
    assert "verdict: identical" in captured.out and "share" not in captured.err
    # the camera of undistorted images is no calibration of the photos: said
    image = tmp_path / "photo.png"
    io.write_png(image, np.full((SIZE[1], SIZE[0]), 128, np.uint8))
    assert cli.main(["undistort", str(tmp_path / "d.json"), str(image), "-o", str(tmp_path / "u")]) == 0
    capsys.readouterr()
    assert cli.main(["compare", str(tmp_path / "d.json"), str(tmp_path / "u" / "undistorted_camera.json")]) == 1
    assert "undistorted_camera.json is the camera of undistorted images" in capsys.readouterr().err
    assert cli.main(["compare", str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 0
    assert "undistorted images" not in capsys.readouterr().err


def test_rendered_images():
    """Images rendered through the demo camera (brown5) and detected: brown5
    is consistent, models without enough distortion terms are flagged."""
    obj, img, size, _ = rendered_views(10, seed=11)
    assert camcal.cross_validate(obj, img, size, model="brown5")["consistent"]
    for fit in ("none", "radial3"):
        res = camcal.cross_validate(obj, img, size, model=fit)
        assert not res["consistent"] and "too simple" in res["verdict"], fit


def test_joint_test_is_calibrated():
    """Under consistency chi2 / k averages 1 and stays under the 0.1 % limit;
    a too-simple model exceeds it by far. The expected-difference map is the
    RMS of the difference: over the pairs, the mean of diff^2 over the
    covered area is that of expected^2 (one pair's ratio scatters from 0.01
    to 3, as a few modes dominate: the window is about 3 standard errors)."""
    chi, diff2, expected2 = [], 0.0, 0.0
    for seed in range(12):
        obj, img, _ = good_set(noise=0.2, seed=300 + seed)
        a = camcal.calibrate(obj[0::2], img[0::2], SIZE, model="brown5")
        b = camcal.calibrate(obj[1::2], img[1::2], SIZE, model="brown5")
        res = camcal.compare(a, b)
        assert res["joint_modes"] >= 5 and res["joint_ratio"] < res["joint_limit"]
        chi.append(res["joint_ratio"] ** 2)
        inside = res["inside"]
        diff2 += np.mean(res["diff"][inside] ** 2)
        expected2 += np.mean(res["expected"][inside] ** 2)
    assert 0.6 < np.mean(chi) < 1.5
    assert 0.45 < diff2 / expected2 < 1.6, diff2 / expected2
    obj, img, _ = good_set(noise=0.2, seed=1)
    bad = camcal.cross_validate(obj, img, SIZE, model="none")
    assert bad["joint_ratio"] > 2 * bad["joint_limit"]


def test_verdict_wording_follows_the_ratio():
    """A ratio above 1 is never worded "no more than their noise explains"."""
    from camcal.crossval import CONSISTENT_RATIO, _verdict

    assert "no more than" in _verdict(0.8)
    v = _verdict(2.25)
    assert v.startswith("consistent") and "no more than" not in v and "2.2" in v
    assert not _verdict(CONSISTENT_RATIO + 0.5).startswith("consistent")


def test_a_verdict_from_the_joint_test_names_it(monkeypatch):
    """"N times larger than the noise" is the median ratio only; where the
    median is within its tolerance and the joint test is not, the verdict
    names the joint test and its limit."""
    import camcal.crossval as cv

    obj, img, _ = good_set(noise=0.2, seed=4)
    a = camcal.calibrate(obj[0::2], img[0::2], SIZE, model="brown5")
    b = camcal.calibrate(obj[1::2], img[1::2], SIZE, model="brown5")
    real = cv._joint_test
    monkeypatch.setattr(cv, "_joint_test", lambda d, f: dict(real(d, f), ratio=20.9))
    res = camcal.compare(a, b)
    assert res["median_ratio"] <= cv.CONSISTENT_RATIO and not res["consistent"]
    assert res["verdict"].startswith(f"the difference is beyond what the noise explains: the joint (whitened) test "
                                     f"gives 20.90, above its limit {res['joint_limit']:.2f} (the median difference "
                                     f"is {res['median_ratio']:.1f} times the noise)")
    assert "20.9 times" not in res["verdict"]


def test_compare_with_a_file_without_covariance(tmp_path):
    """An OpenCV file has no covariance: the projection difference is still
    computed (0 px for a converted file), the verdict says identical and the
    noise part unavailable."""
    obj, img, _ = good_set(noise=0.2, seed=0)
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    from camcal import io

    io.save(cal, tmp_path / "a.json")
    io.save(cal, tmp_path / "c.yaml")
    res = camcal.compare(io.load(tmp_path / "a.json"), io.load(tmp_path / "c.yaml"))
    assert np.isfinite(res["median_diff"]) and res["worst_diff"] < 1e-3
    assert not res["noise_known"]
    assert res["verdict"].startswith("identical")
    assert "covariance and board poses, which the second does not hold" in res["verdict"], res["verdict"]
    assert res["consistent"]
    both = camcal.compare(io.load(tmp_path / "c.yaml"), io.load(tmp_path / "c.yaml"))
    assert "which the first and the second do not hold" in both["verdict"], both["verdict"]
    b = io.load(tmp_path / "a.json")
    b.sigma = float("nan")  # poses and covariance held, the noise not finite
    res = camcal.compare(io.load(tmp_path / "a.json"), b)
    assert not res["noise_known"] and "the noise comparison is undefined" in res["verdict"], res["verdict"]


def test_undetermined_parameters_make_the_noise_a_lower_bound(tmp_path, capsys):
    from camcal import cli, io
    from camcal.judge import uncertainty_line

    obj, img, _ = good_set(noise=0.2, seed=6)
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    io.save(cal, tmp_path / "a.json")
    cal.std["k3"] = float("inf")  # as a fit that cannot determine k3 reports it
    io.save(cal, tmp_path / "b.json")
    cli.main(["compare", str(tmp_path / "a.json"), str(tmp_path / "b.json")])
    err = capsys.readouterr().err
    assert "b.json: k3 undetermined" in err and "lower bound" in err and "a.json:" not in err
    line = uncertainty_line({"infinity": {"distance": None, "median": 0.1, "worst": 0.2}, "undetermined": ["k3"]})
    assert line.endswith("a lower bound: k3 undetermined, and the map leaves out what the data do not fix")
    assert "lower bound" not in uncertainty_line({"infinity": {"distance": None, "median": 0.1, "worst": 0.2}})


def test_identical_projections_are_consistent_whatever_the_fit(tmp_path, capsys):
    # A too-simple model compared with itself and with its OpenCV copy:
    # identical (exit 0), the residual pattern only a note.
    from camcal import cli, io

    obj, img, _ = good_set(noise=0.2, seed=6)
    io.save(camcal.calibrate(obj, img, SIZE, model="none"), tmp_path / "a.json")
    io.convert(tmp_path / "a.json", tmp_path / "a.yaml")
    for other in ("a.json", "a.yaml"):
        assert cli.main(["compare", str(tmp_path / "a.json"), str(tmp_path / other)]) == 0, other
        captured = capsys.readouterr()
        assert "verdict: identical: the projections differ by " in captured.out and "note: the residuals" in captured.out
        assert "RuntimeWarning" not in captured.err
    io.convert(tmp_path / "a.yaml", tmp_path / "b_ros.yaml")
    cli.main(["compare", str(tmp_path / "a.yaml"), str(tmp_path / "b_ros.yaml")])
    assert "over the whole image (neither file holds corners)" in capsys.readouterr().out


def test_calibrate_warns_when_the_residuals_keep_a_pattern():
    from camcal.crossval import MISFIT_MIN_PX
    from camcal.judge import _misfit_warning

    data = camcal.synth.correspondences(12, noise=0.1, seed=2)
    args = (data["object_points"], data["image_points"], data["image_size"])
    wrong = camcal.calibrate(*args, model="none")  # the demo camera has barrel distortion
    text = _misfit_warning(wrong, auto=False)
    assert text.startswith("the residuals have a pattern") and "--model auto compares the models" in text
    assert wrong.meta["structure"]["rms_px"] >= MISFIT_MIN_PX
    right = camcal.calibrate(*args, model="brown5")
    assert _misfit_warning(right, auto=False) == "" and "structure" not in right.meta


@pytest.mark.parametrize("ratio, limit, shown", [(6.43, 1.25, "6.4 times their noise (0.300 px RMS, binned over the "
                                                  "image; noise alone explains up to 1.25 times)"),
                                                 (1.3012, 1.2987, "1.301 times their noise (0.300 px RMS, binned over "
                                                  "the image; noise alone explains up to 1.299 times)")])
def test_the_misfit_warning_shows_the_ratio_above_its_limit(monkeypatch, ratio, limit, shown):
    # "1.3 times their noise ... noise alone explains up to 1.30 times" read as a contradiction
    from camcal import crossval, judge

    monkeypatch.setattr(crossval, "residual_structure", lambda c: {"ratio": ratio, "limit": limit, "rms_px": 0.3})
    monkeypatch.setattr(crossval, "misfit", lambda st: True)

    class Cal:
        meta = {}

    assert shown in judge._misfit_warning(Cal(), auto=False)


def test_the_misfit_warning_of_auto_says_what_richer_models_did():
    from camcal.judge import _richer_models_said

    def row(model, n, structure, chosen=False):
        return {"model": model, "hold": {}, "parameters": n, "structure": structure, "structure_limit": 1.25,
                "chosen": chosen}

    same = [row("radial3", 7, 6.9), row("fisheye4", 8, 6.8, True), row("rational8", 12, 6.6),
            row("thin_prism12", 16, 7.0)]
    assert _richer_models_said(same, 6.8).startswith("the richer candidate models leave the same pattern (6.6 to "
                                                     "7.0 times")
    lower = [row("radial3", 6, 2.0, True), row("brown5", 9, 1.7), row("thin_prism12", 16, 1.3)]
    assert _richer_models_said(lower, 2.0).startswith("richer candidate models lower it (to 1.3 times with "
                                                      "thin_prism12) without removing it")
    assert _richer_models_said(lower[:1] + [row("brown5", 9, 1.1)], 2.0) == ""  # a richer one fits
    assert _richer_models_said(same[3:] + [row("thin_prism12", 16, 7.0, True)], 7.0) == ""  # none richer
    assert _richer_models_said([row("brown5", 9, float("nan"), True), row("rational8", 12, float("nan"))], 2.0) == ""
    # a candidate that failed to fit (parameters and structure None once cleaned for the file) is left out
    failed = {"model": "thin_prism12", "hold": {}, "parameters": None, "structure": None, "note": "failed: x"}
    assert _richer_models_said([row("brown5", 9, 2.0, True), row("rational8", 12, 1.9), failed], 2.0) == \
        ("the richer candidate model leaves the same pattern (1.9 times with rational8, in the model comparison), "
         "so a richer lens model does not remove it: check the board's flatness and the detections (camcal detect "
         "--draw)")
    assert _richer_models_said([dict(failed, chosen=True), row("rational8", 12, 1.9)], 2.0) == ""


def test_the_structure_noise_does_not_depend_on_which_board_axis_comes_first():
    # Corner errors shared by the corners of a board row (along the row they
    # cancel in neighbour differences, across rows they do not): differences
    # of consecutive corners alone gave a sigma that depends on the order
    # (--pattern 4x6 against 6x4 on boofcv_sony_chess: 0.097 and 0.061 px).
    data = camcal.synth.correspondences(10, pattern=(9, 6), noise=0.0, seed=3)
    rng = np.random.default_rng(5)
    image = [p + rng.normal(0, 0.1, p.shape) + np.repeat(rng.normal(0, 0.3, (6, 2)), 9, axis=0)
             for p in data["image_points"]]
    transpose = np.arange(54).reshape(6, 9).T.reshape(-1)  # the same corners, named column by column
    obj_t = [o[transpose][:, [1, 0, 2]] for o in data["object_points"]]
    cal = camcal.calibrate(data["object_points"], image, data["image_size"], model="brown5")
    st = residual_structure(cal)
    st_t = residual_structure(camcal.calibrate(obj_t, [p[transpose] for p in image], data["image_size"],
                                               model="brown5"))
    assert st["sigma"] == pytest.approx(st_t["sigma"], rel=1e-6)
    assert st["ratio"] == pytest.approx(st_t["ratio"], rel=1e-6)
    # the neighbours are both axes' (8 x 6 + 9 x 5 pairs), so sigma lies between the two axes' own
    from camcal.crossval import _grid_neighbours

    assert len(_grid_neighbours(data["object_points"][0])) == 8 * 6 + 9 * 5
    res = [np.asarray(r).reshape(6, 9, 2) for r in cal.residuals]
    along, across = [np.diff(r, axis=1) for r in res], [np.diff(r, axis=0) for r in res]  # the row's error cancels
    mad = [1.4826 * np.median(np.abs(np.concatenate([d.reshape(-1) for d in x]))) / np.sqrt(2) for x in (along, across)]
    assert mad[0] < st["sigma"] < mad[1]


def test_the_structure_noise_of_points_off_a_grid_uses_consecutive_points():
    from camcal.crossval import _grid_neighbours

    rng = np.random.default_rng(1)
    assert _grid_neighbours(np.c_[rng.uniform(0, 1, (20, 2)), np.zeros(20)]) is None  # not a grid
    assert _grid_neighbours(np.c_[rng.uniform(0, 1, (20, 3))]) is None               # not planar
    assert _grid_neighbours(np.array([[0.0, 0, 0], [2.0, 2, 0]])) is None                 # no neighbours
    # measured object points (noise of 1e-7 of a 30 mm grid) are still a grid
    board = camcal.board_points((9, 6), 30.0)
    noisy = board + np.c_[rng.normal(0, 3e-6, (54, 2)), np.zeros(54)]
    assert len(_grid_neighbours(noisy)) == len(_grid_neighbours(board)) == 8 * 6 + 9 * 5
    # the noise off a grid: consecutive points; a board view without neighbouring corners adds nothing
    from camcal.crossval import _difference_sigma

    res = rng.normal(0, 0.2, (20, 2))
    off = np.c_[rng.uniform(0, 1, (20, 2)), np.zeros(20)]
    expected = 1.4826 * np.median(np.abs(np.diff(res, axis=0))) / np.sqrt(2)
    assert _difference_sigma([off], [res]) == pytest.approx(expected)
    apart = np.array([[0.0, 0, 0], [60.0, 60, 0]])  # corners 2 squares apart on both axes: no neighbours
    assert _difference_sigma([off, apart], [res, rng.normal(0, 5.0, (2, 2))]) == pytest.approx(expected)


def test_a_pattern_qualifies_a_consistent_difference_and_keeps_it(monkeypatch):
    """Both fits leave a pattern: the verdict still says what the difference
    is (within the noise) before the pattern, and does not count as a match."""
    import camcal.crossval as crossval

    obj, img, _ = good_set(noise=0.2, seed=4)
    a = camcal.calibrate(obj[0::2], img[0::2], SIZE, model="brown5")
    b = camcal.calibrate(obj[1::2], img[1::2], SIZE, model="brown5")
    assert camcal.compare(a, b)["verdict"].startswith("consistent")
    monkeypatch.setattr(crossval, "misfit", lambda structure: True)
    res = camcal.compare(a, b)
    assert not res["consistent"]
    assert res["verdict"].startswith("agreement not shown: the difference alone is consistent") and \
        "; but the residuals of both" in res["verdict"] and \
        res["verdict"].endswith("and a model error inflates the noise the difference is measured against")


def test_an_exact_camera_has_no_noise_in_the_comparison():
    """A calibration with nothing free and sigma 0 (camcal demo's truth.json)
    is exact: the expected difference is the other's noise alone."""
    from camcal import demo

    data = camcal.synth.correspondences(12, noise=0.2, seed=3)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    truth = demo.truth({"rvecs": data["rvecs"], "tvecs": data["tvecs"]})
    res = camcal.compare(cal, truth)
    assert res["noise_known"] and res["consistent"] and res["joint_modes"] > 0, res["verdict"]
    assert res["median_expected"] == pytest.approx(camcal.compare(cal, cal)["median_expected"] / np.sqrt(2), rel=0.01)


def test_two_exact_cameras_compare_without_noise():
    from camcal import demo

    data = camcal.synth.correspondences(4)
    truth = demo.truth({"rvecs": data["rvecs"], "tvecs": data["tvecs"]})
    same = camcal.compare(truth, truth)
    said = same["verdict"]
    assert same["consistent"]
    assert said == "identical: the projections differ by less than 1e-6 px (within 0.001 px; both exact)"
    other = demo.truth({"rvecs": data["rvecs"], "tvecs": data["tvecs"]})
    other.K = other.K.copy()
    other.K[0, 0] *= 1.01
    res = camcal.compare(truth, other)
    assert not res["consistent"] and res["verdict"].endswith("both calibrations are exact (no noise), so the "
                                                             "difference is real")
