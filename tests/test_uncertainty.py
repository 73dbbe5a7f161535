"""Projection uncertainty (mrcal's definition) against Monte Carlo re-solves."""

import time

import numpy as np
import pytest

import camcal
from camcal import uncertainty as U
from judge_sets import DIST_TRUE, K_TRUE, SIZE, good_set, rendered_views


@pytest.fixture(scope="module")
def cal():
    obj, img, _ = good_set(noise=0.3, seed=3, n_rounds=1)
    return camcal.calibrate(obj, img, SIZE, model="brown5")


def _empirical(q):
    d = q - q.mean(axis=0)
    return np.einsum("kni,knj->nij", d, d) / (len(q) - 1)


@pytest.mark.parametrize("distance", [None, 0.6])
def test_monte_carlo_agrees_within_20_percent(cal, distance):
    """Re-noise around the fitted projections, re-solve, carry the same
    world points through the same mean-frame construction: the empirical
    worst-direction spread matches the prediction on a grid over the whole
    image (covered area and the extrapolated corners)."""
    _, _, pts = U.grid_points(SIZE, (8, 6))
    t0 = time.perf_counter()
    std, cov = U.projection_uncertainty(cal, pts, distance=distance, full=True)
    assert time.perf_counter() - t0 < 0.5
    q = U.monte_carlo_projection(cal, pts, distance=distance, trials=150, seed=1)
    emp = U.worst_direction(_empirical(q))
    ratio = emp / std
    assert np.all(np.isfinite(ratio))
    assert 0.8 < ratio.min() and ratio.max() < 1.2, (ratio.min(), ratio.max())
    # the full 2 x 2 covariance too: trace within 20 %
    tr = np.trace(_empirical(q), axis1=1, axis2=2) / np.trace(cov, axis1=1, axis2=2)
    assert 0.8 ** 2 < tr.min() and tr.max() < 1.2 ** 2


def test_closed_form_equals_full_joint_propagation(cal):
    _, _, pts = U.grid_points(SIZE, (7, 5))
    for distance in (None, 0.8):
        _, cov = U.projection_uncertainty(cal, pts, distance=distance, full=True)
        valid, J = U.projection_jacobian(cal, pts, distance=distance)
        full = np.einsum("nia,ab,njb->nij", J, U.joint_covariance(cal), J)
        np.testing.assert_allclose(cov, full, rtol=1e-9, atol=1e-14)


def test_camera_frame_uncertainty_matters(cal):
    """Intrinsics alone underestimate: the full propagation is larger than
    J_a Sigma_aa J_a^T at the image centre at infinity? Not necessarily; but
    it must differ from it (the poses are in the answer)."""
    pts = np.array([[640.0, 480.0], [50.0, 40.0]])
    _, cov = U.projection_uncertainty(cal, pts, full=True)
    valid, J = U.projection_jacobian(cal, pts)
    m = U.joint_covariance(cal).shape[0] - 6 * len(cal.rvecs)
    intr = np.einsum("nia,ab,njb->nij", J[:, :, :m], U.joint_covariance(cal)[:m, :m], J[:, :, :m])
    assert not np.allclose(cov, intr, rtol=0.05)


def test_aspect_ratio_tie(cal):
    obj, img = cal.object_points, cal.image_points
    tied = camcal.calibrate(obj, img, SIZE, model="brown5", fix_aspect_ratio=True)
    _, _, pts = U.grid_points(SIZE, (5, 4))
    _, cov = U.projection_uncertainty(tied, pts, full=True)
    valid, J = U.projection_jacobian(tied, pts)
    np.testing.assert_allclose(cov, np.einsum("nia,ab,njb->nij", J, U.joint_covariance(tied), J), rtol=1e-9)
    assert np.all(np.isfinite(cov))


def test_map_api_and_method(cal):
    m = camcal.projection_uncertainty(cal)
    assert m.shape == (30, 40) and np.all(np.isfinite(m)) and np.all(m > 0)
    m2, cov = cal.projection_uncertainty(grid=(8, 6), full=True)
    assert m2.shape == (6, 8) and cov.shape == (6, 8, 2, 2)
    one = cal.projection_uncertainty([[640.0, 480.0]], distance=1.0)
    assert one.shape == (1,)
    # nearer points are less certain than the covered centre at infinity? both finite and positive
    s = U.uncertainty_summary(cal)
    assert 0 < s["median"] <= s["worst"] and 0.3 < s["covered_fraction"] <= 1
    assert s["worst"] < m.max()  # the extrapolated corners are worse than anything inside the hull


def test_saved_and_reloaded_and_recomputed(cal, tmp_path):
    from camcal import io

    ref = cal.projection_uncertainty(grid=(6, 5))
    path = io.save(cal, tmp_path / "cam.json") or tmp_path / "cam.json"
    loaded = camcal.load(path)
    np.testing.assert_allclose(loaded.projection_uncertainty(grid=(6, 5)), ref, rtol=1e-9)
    loaded.meta.pop("joint", None)
    np.testing.assert_allclose(loaded.projection_uncertainty(grid=(6, 5)), ref, rtol=1e-4)
    assert "joint" in loaded.meta


def test_opencv_yaml_with_poses_gives_the_same_uncertainty(tmp_path):
    # OpenCV's YAML keeps the poses and corners but no noise estimate: the
    # uncertainty comes from re-solving them, as the calibration's own.
    from camcal import io
    from judge_sets import PATTERN, SQUARE

    obj, img, _ = good_set(noise=0.3, seed=3, n_rounds=1)
    whole = [i for i, p in enumerate(img) if len(p) == PATTERN[0] * PATTERN[1]]  # whole boards only
    cal = camcal.calibrate([obj[i] for i in whole], [img[i] for i in whole], SIZE, model="brown5")
    cal.meta = dict(cal.meta, pattern=list(PATTERN), square=SQUARE)
    ref = cal.projection_uncertainty(grid=(6, 5))
    path = tmp_path / "camera.yaml"
    io.save(cal, path)
    loaded = camcal.load(path)
    assert len(loaded.rvecs) == len(cal.rvecs) and not np.isfinite(loaded.sigma)
    got = loaded.projection_uncertainty(grid=(6, 5))
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, ref, rtol=1e-3)
    assert loaded.sigma == pytest.approx(cal.sigma, rel=1e-6)


def test_no_poses_is_a_clear_error(cal, tmp_path):
    from camcal import io

    path = tmp_path / "camera_ros.yaml"               # a ROS camera_info holds the camera model only
    io.save(cal, path)
    bare = camcal.load(path)
    assert len(bare.rvecs) == 0
    with pytest.raises(camcal.InvalidInputError, match="poses"):
        bare.projection_uncertainty(grid=(4, 3))


def test_hull_helpers():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 100, (500, 2))
    poly = U.covered_polygon(p)
    assert U.polygon_area(poly) == pytest.approx(100 * 100, rel=0.05)
    assert np.all(U.inside_polygon(p, poly))
    assert not U.inside_polygon(np.array([[150.0, 50.0]]), poly)[0]
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], float)
    assert U.polygon_area(U.covered_polygon(sq)) == pytest.approx(1.0)


def test_truth_is_inside_the_uncertainty():
    """Over several noisy sets, the projection error of the fitted camera
    (against the true one, aligned by the mean-frame construction) has
    about the predicted spread."""
    _, _, pts = U.grid_points(SIZE, (5, 4))
    errs, preds = [], []
    for seed in range(30):
        obj, img, poses = good_set(noise=0.3, seed=100 + seed, n_rounds=1)
        c = camcal.calibrate(obj, img, SIZE, model="brown5")
        rays = camcal.unproject_points(pts, K_TRUE, DIST_TRUE)
        v = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        R = camcal.rodrigues(np.array([p[0] for p in poses])).reshape(-1, 3, 3)
        X = np.einsum("vba,nb->vna", R, v)                     # true board-frame directions
        Rf = camcal.rodrigues(np.asarray(c.rvecs)).reshape(-1, 3, 3)
        q = camcal.project_camera_points(np.einsum("vab,vnb->vna", Rf, X).mean(axis=0), c.K, c.dist)
        errs.append(q - pts)
        preds.append(c.projection_uncertainty(pts))
    e = np.asarray(errs)
    emp = U.worst_direction(_empirical(e))
    ratio = emp / np.mean(preds, axis=0)
    assert 0.6 < np.median(ratio) < 1.5


@pytest.mark.parametrize("model", ["fisheye4"])
def test_monte_carlo_other_models(cal, model):
    if model not in camcal.MODEL_PARAMETERS:
        pytest.skip(f"{model} is not in this build")
    c = camcal.calibrate(cal.object_points, cal.image_points, SIZE, model=model)
    _, _, pts = U.grid_points(SIZE, (6, 5))
    std = U.projection_uncertainty(c, pts)
    ratio = U.worst_direction(_empirical(U.monte_carlo_projection(c, pts, trials=150, seed=4))) / std
    assert 0.8 < ratio.min() and ratio.max() < 1.2


def test_monte_carlo_on_rendered_images():
    """The full path: rendered photos, camcal's detector, the calibration;
    then re-noised re-solves around it."""
    obj, img, size, _ = rendered_views(10, seed=11)
    c = camcal.calibrate(obj, img, size, model="brown5")
    _, _, pts = U.grid_points(c.image_size, (8, 6))
    for distance in (None, 0.5):
        std = U.projection_uncertainty(c, pts, distance=distance)
        q = U.monte_carlo_projection(c, pts, distance=distance, trials=150, seed=6)
        ratio = U.worst_direction(_empirical(q)) / std
        assert 0.8 < ratio.min() and ratio.max() < 1.2, (distance, ratio.min(), ratio.max())


@pytest.mark.parametrize("kw", [dict(fix_aspect_ratio=True), dict(fix={"k3": 0.0}, estimate_skew=True),
                                dict(fix={"cx": 643.2, "cy": 477.9})])
def test_monte_carlo_tied_and_held_parameters(cal, kw):
    c = camcal.calibrate(cal.object_points, cal.image_points, SIZE, model="brown5", **kw)
    _, _, pts = U.grid_points(SIZE, (6, 5))
    std = U.projection_uncertainty(c, pts, distance=0.6)
    ratio = U.worst_direction(_empirical(U.monte_carlo_projection(c, pts, distance=0.6, trials=150, seed=8))) / std
    assert 0.8 < ratio.min() and ratio.max() < 1.2


def test_many_pixels_are_evaluated_in_pieces_with_the_same_result(cal, monkeypatch):
    pts = np.random.default_rng(0).uniform([0, 0], SIZE, (2500, 2))
    whole_std, whole_cov = camcal.projection_uncertainty(cal, pts, distance=0.6, full=True)
    monkeypatch.setattr(U, "CHUNK", 700)  # four pieces, the last a short one
    std, cov = camcal.projection_uncertainty(cal, pts, distance=0.6, full=True)
    np.testing.assert_allclose(std, whole_std, rtol=1e-13)  # (einsum's order may differ with the size)
    np.testing.assert_allclose(cov, whole_cov, rtol=1e-13, atol=1e-15 * np.abs(whole_cov).max())
