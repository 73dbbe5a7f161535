"""Outlier rejection: planted wrong corners and a moved board are found;
a clean set loses nothing."""

import numpy as np
import pytest

import camcal
from camcal.outliers import robust_sigma, threshold_factor
from judge_sets import DIST_TRUE, K_TRUE, SIZE, good_set, rendered_views


def test_threshold_from_the_chi_square_tail():
    k = threshold_factor(1000)
    assert k == pytest.approx(np.sqrt(2 * np.log(1e6)))
    assert 1000 * np.exp(-k * k / 2) == pytest.approx(1e-3)
    assert robust_sigma(np.random.default_rng(0).normal(0, 0.3, 20000)) == pytest.approx(0.3, rel=0.05)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clean_set_loses_nothing(seed):
    obj, img, _ = good_set(noise=0.2, seed=seed, n_rounds=2)
    assert sum(len(p) for p in img) > 700
    cal, rep = camcal.reject_outliers(obj, img, SIZE, model="brown5")
    assert rep.removed == [] and rep.dropped_views == []
    assert rep.kept_views == list(range(len(img)))
    assert cal.meta["outliers"]["removed"] == []
    assert "none" in rep.summary()


def _planted(seed=7, n=12):
    obj, img, poses = good_set(noise=0.2, seed=seed, n_rounds=2)
    img = [p.copy() for p in img]
    rng = np.random.default_rng(seed)
    planted = set()
    while len(planted) < n:
        v = int(rng.integers(0, len(img) - 1))
        i = int(rng.integers(0, len(img[v])))
        if (v, i) in planted:
            continue
        a = rng.uniform(0, 2 * np.pi)
        img[v][i] += rng.uniform(2.0, 10.0) * np.array([np.cos(a), np.sin(a)])
        planted.add((v, i))
    # the last view: the board moved during the shot, the second half of the
    # corners comes from a slightly different pose
    last = len(img) - 1
    r, t = poses[last]
    moved = camcal.project_points(obj[last], np.asarray(r) + [0.01, -0.006, 0.0], np.asarray(t) + [0.003, 0, 0],
                                  K_TRUE, DIST_TRUE)
    half = len(img[last]) // 2
    img[last][half:] = moved[half:] + 0.2 * rng.standard_normal(moved[half:].shape)
    return obj, img, planted, last


def test_planted_corners_and_moved_board_are_found():
    obj, img, planted, last = _planted()
    cal, rep = camcal.reject_outliers(obj, img, SIZE, model="brown5")
    found = {(r["view"], r["index"]) for r in rep.removed}
    assert found == planted                                    # all found, no good corner lost
    assert [d["view"] for d in rep.dropped_views] == [last]
    assert "corners outside the noise" in rep.dropped_views[0]["reason"]
    assert len(cal.rvecs) == len(img) - 1 and last not in rep.kept_views
    assert all(r["residual"] > rep.threshold for r in rep.removed)
    clean = camcal.calibrate(*good_set(noise=0.2, seed=7, n_rounds=2)[:2], SIZE, model="brown5")
    assert cal.rms == pytest.approx(clean.rms, rel=0.1)
    np.testing.assert_allclose(cal.K, clean.K, atol=3 * max(clean.std["fx"], clean.std["cx"]))
    meta = cal.meta["outliers"]
    assert len(meta["removed"]) == len(planted) and meta["dropped_views"][0]["view"] == last
    lines = rep.lines([f"img{i}.png" for i in range(len(img))])
    assert lines[0].startswith(f"img{last}.png: view dropped")
    assert "12 corners removed, 1 view dropped" in rep.summary()


def test_rendered_images_with_wrong_corners():
    """The full path: rendered photos, detection, planted wrong detections."""
    obj, img, size, _ = rendered_views(10, seed=11)
    assert len(obj) >= 8
    img = [p.copy() for p in img]
    img[1][10] += [3.0, -2.0]
    img[4][30] += [-4.0, 0.0]
    cal, rep = camcal.reject_outliers(obj, img, size, model="brown5")
    assert {(r["view"], r["index"]) for r in rep.removed} == {(1, 10), (4, 30)}
    assert rep.dropped_views == []


def test_corners_removed_at_the_image_corners_suggest_a_richer_model():
    from camcal.outliers import edge_hint

    size = (1280, 960)
    outer = [{"uv": [10.0, 12.0]}, {"uv": [1270.0, 950.0]}, {"uv": [5.0, 940.0]}]
    inner = [{"uv": [640.0, 480.0]}, {"uv": [700.0, 300.0]}]
    assert "3 of the 5 removed corners are far from the image centre" in edge_hint(outer + inner, size, "brown5")
    assert "--model rational8 or fisheye4" in edge_hint(outer, size, "radial3")
    assert edge_hint(outer[:1], size, "brown5") == ""            # one corner proves nothing
    assert edge_hint(outer[:2] + inner * 2, size, "brown5") == ""  # most removed corners are inside
    assert edge_hint(outer, size, "fisheye4") == ""              # already a richer model


def test_rejection_records_where_the_corners_were():
    obj, img, _ = good_set(noise=0.2, seed=4)
    img = [p.copy() for p in img]
    img[2][5] += [6.0, -4.0]
    cal, report = camcal.reject_outliers(obj, img, SIZE, model="brown5")
    (r,) = [r for r in report.removed if r["view"] == 2]
    assert r["index"] == 5
    np.testing.assert_allclose(r["uv"], img[2][5])
    assert cal.meta["outliers"]["hint"] == ""


def test_views_of_another_camera_are_dropped_and_said():
    # 10 views of the demo camera and 4 of one with fx = 800 (same image
    # size): the 4 are dropped, and so many drops are a warning that names
    # another camera or zoom setting (the summary line alone said nothing).
    from camcal.judge import _dropped_views_warning

    a = camcal.synth.correspondences(10, noise=0.1, seed=1)
    other = dict(camcal.synth.DEMO_CAMERA, K=np.array([[800.0, 0, 640], [0, 800, 480], [0, 0, 1]]))
    b = camcal.synth.correspondences(4, noise=0.1, seed=2, camera=other)
    cal, report = camcal.reject_outliers(a["object_points"] + b["object_points"],
                                         a["image_points"] + b["image_points"], a["image_size"])
    assert [d["view"] for d in report.dropped_views] == [10, 11, 12, 13]
    assert abs(cal.K[0, 0] - 1050) < 1
    assert "another camera or zoom setting" in report.dropped_views[0]["reason"]
    names = [f"p{i}.jpg" for i in range(14)]
    warning = _dropped_views_warning(report.dropped_views, 14, names)
    assert warning.startswith("4 of 14 views were dropped as inconsistent with the rest (p10.jpg, p11.jpg")
    assert "another zoom or focus, calibrate each setting on its own" in warning
    assert _dropped_views_warning(report.dropped_views[:1], 14) == ""  # one bad photo: its line says enough


def test_a_view_whose_corners_are_out_of_order_is_named_and_dropped(shared_data):
    """The Sony set with the last view's corners shifted by a row: the
    solve cannot start; calibrate names the view, reject_outliers drops it
    as a wrong detection of the whole board (and a reversed order, the
    board turned by 180 degrees, is a valid view)."""
    files = sorted((shared_data / "boofcv_sony_chess").glob("*.jpg"))
    found = [camcal.detect_chessboard(camcal.read_image(str(f)), (4, 6)) for f in files]
    obj = [d.object_points(30.0) for d in found]
    img = [np.asarray(d.corners, float) for d in found]
    shifted = img[:12] + [img[12][np.r_[4:24, 0:4]]]
    with pytest.raises(camcal.DegenerateError, match=r"; view 12 \(\d+(\.\d+)? px\) fits no board pose: .* in the "
                                                     r"order of its object points"):
        camcal.calibrate(obj, shifted, (640, 480))
    cal, report = camcal.reject_outliers(obj, shifted, (640, 480))
    assert report.kept_views == list(range(12)) and [d["view"] for d in report.dropped_views] == [12]
    assert "fit no board pose" in report.dropped_views[0]["reason"]
    clean = camcal.calibrate(obj[:12], img[:12], (640, 480))
    np.testing.assert_allclose(cal.K, clean.K, rtol=1e-9)
    camcal.calibrate(obj, img[:12] + [img[12][::-1]], (640, 480))       # reversed: the board turned, fine


def test_boards_as_x_y_and_views_without_a_homography():
    """(X, Y) boards are taken as calibrate takes them; a view whose board
    points are collinear is not called out of order (it has its own error)."""
    from camcal.calib import unfit_views

    d = camcal.synth.correspondences(8, noise=0.2)
    flat = [o[:, :2] for o in d["object_points"]]
    cal, _ = camcal.reject_outliers(flat, d["image_points"], d["image_size"])
    full, _ = camcal.reject_outliers(d["object_points"], d["image_points"], d["image_size"])
    np.testing.assert_array_equal(cal.K, full.K)
    obj = list(d["object_points"])
    obj[5] = obj[5].copy()
    obj[5][:, 1] = 0.0                                                   # one row: no homography
    assert unfit_views(obj, d["image_points"]) == []
