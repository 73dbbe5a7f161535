"""Calibration from correspondences: Zhang's table, OpenCV, statistics,
bad input."""

import numpy as np
import pytest

import camcal
from conftest import synthetic_views

K_TRUE = np.array([[812.5, 0.0, 318.4], [0.0, 808.25, 243.7], [0.0, 0.0, 1.0]])
DIST_TRUE = {
    "none": np.zeros(0),
    "radial3": np.array([-0.21, 0.07, 0.0, 0.0, -0.02]),
    "brown5": np.array([-0.21, 0.07, 0.0011, -0.0007, -0.02]),
    "rational8": np.array([-0.21, 0.07, 0.0011, -0.0007, -0.02, 0.05, -0.02, 0.01]),
    "thin_prism12": np.array([-0.21, 0.07, 0.0011, -0.0007, -0.02, 0.05, -0.02, 0.01, 0.0012, -0.0004, 0.0009, 0.0003]),
}


def _zhang(shared_data):
    d = shared_data / "zhang"
    model = np.loadtxt(d / "Model.txt").reshape(-1, 2)
    obj = np.column_stack([model, np.zeros(len(model))])
    img = [np.loadtxt(d / f"data{i}.txt").reshape(-1, 2) for i in range(1, 6)]
    return [obj] * 5, img


def test_zhang_published_table_with_distortion(shared_data):
    obj, img = _zhang(shared_data)
    cal = camcal.calibrate(obj, img, (640, 480), model="radial3", fix={"k3": 0.0}, estimate_skew=True)
    alpha, gamma, beta, u0, v0 = cal.K[0, 0], cal.K[0, 1], cal.K[1, 1], cal.K[0, 2], cal.K[1, 2]
    for got, want in [(alpha, 832.50), (beta, 832.53), (u0, 303.959), (v0, 206.585)]:
        assert abs(got - want) <= 0.01
    assert abs(gamma - 0.204494) <= 1e-4
    assert abs(cal.dist[0] - -0.228601) <= 1e-5 and abs(cal.dist[1] - 0.190353) <= 1e-5
    assert abs(cal.rms - 0.336) < 1e-3
    assert set(cal.std) == {"fx", "fy", "cx", "cy", "skew", "k1", "k2"}
    assert all(np.isfinite(v) and v > 0 for v in cal.std.values())


def test_zhang_published_table_without_distortion(shared_data):
    obj, img = _zhang(shared_data)
    cal = camcal.calibrate(obj, img, (640, 480), model="none", estimate_skew=True)
    got = [cal.K[0, 0], cal.K[0, 1], cal.K[1, 1], cal.K[0, 2], cal.K[1, 2]]
    for k, (g, w) in enumerate(zip(got, [867.307, 0.05411, 867.194, 299.159, 218.676])):
        assert abs(g - w) <= (1e-4 if k == 1 else 0.01)


def _wide_11x8(shared_data):
    files = sorted((shared_data / "wide_11x8").glob("*.jpg"))
    images = [camcal.read_image(str(f)) for f in files]
    found = [f for f in camcal.detect_chessboards(images, (11, 8)) if f is not None]
    return [f.object_points(1.0) for f in found], [f.corners for f in found], images[0].shape[1::-1]


@pytest.mark.parametrize("model", ["radial3", "brown5"])
def test_a_free_skew_fits_at_least_as_well_as_a_held_one(shared_data, model):
    # Freeing the skew nests the held model, so its optimum cannot cost more. A closed-form start
    # with a free skew turned wide_11x8's distortion into gamma = -160 px and stopped at RMS 3.18
    # px (radial3), against 0.061 px with the skew held.
    obj, img, size = _wide_11x8(shared_data)
    held = camcal.calibrate(obj, img, size, model=model)
    free = camcal.calibrate(obj, img, size, model=model, estimate_skew=True)
    assert free.rms <= held.rms + 1e-6
    assert abs(free.skew) < 4 * free.std["skew"] + 1.0
    np.testing.assert_allclose(free.K[[0, 1, 0, 1], [0, 1, 2, 2]], held.K[[0, 1, 0, 1], [0, 1, 2, 2]], atol=2.0)


def test_a_true_skew_is_recovered_through_strong_distortion():
    K = K_TRUE.copy()
    K[0, 1] = 3.0
    dist = np.array([-0.38, 0.15, 0.0, 0.0, -0.03])
    obj, img, _ = synthetic_views(K, dist, "radial3", n_views=12, noise=0.2, seed=4)
    cal = camcal.calibrate(obj, img, (640, 480), model="radial3", estimate_skew=True)
    assert abs(cal.skew - 3.0) < 4 * cal.std["skew"], (cal.skew, cal.std["skew"])
    assert abs(cal.fx - K[0, 0]) < 4 * cal.std["fx"] and abs(cal.cx - K[0, 2]) < 4 * cal.std["cx"]


@pytest.mark.parametrize("model", list(DIST_TRUE))
def test_exact_correspondences_recover_every_parameter(model):
    wide = model in ("rational8", "thin_prism12")
    K = K_TRUE.copy()
    if wide:  # the rational terms are identifiable only over a wide field
        K[0, 0], K[1, 1] = 400.0, 398.0
    obj, img, poses = synthetic_views(K, DIST_TRUE[model], model, n_views=20 if wide else 12, spread=0.45 if wide else 1.0)
    cal = camcal.calibrate(obj, img, (640, 480), model=model)
    np.testing.assert_allclose(cal.K, K, rtol=1e-8)
    np.testing.assert_allclose(cal.dist, DIST_TRUE[model], rtol=1e-8, atol=1e-10)
    for (r, t), re, te in zip(poses, cal.rvecs, cal.tvecs):
        np.testing.assert_allclose(re, r, atol=1e-9)
        np.testing.assert_allclose(te, t, atol=1e-9)
    assert cal.rms < 1e-8


OPENCV_FLAGS = {
    "none": "CALIB_FIX_K1 CALIB_FIX_K2 CALIB_FIX_K3 CALIB_ZERO_TANGENT_DIST",
    "radial3": "CALIB_ZERO_TANGENT_DIST",
    "brown5": "",
    "rational8": "CALIB_RATIONAL_MODEL",
    "thin_prism12": "CALIB_RATIONAL_MODEL CALIB_THIN_PRISM_MODEL",
}


def _cost(obj, img, K, dist, rvecs, tvecs):
    cost = 0.0
    for o, m, r, t in zip(obj, img, rvecs, tvecs):
        uv = camcal.project_points(o, np.ravel(r), np.ravel(t), K, dist)
        cost += np.sum((m - uv) ** 2)
    return cost


@pytest.mark.parametrize("model", list(DIST_TRUE))
def test_agrees_with_opencv_and_never_costs_more(model):
    cv2 = pytest.importorskip("cv2")
    wide = model in ("rational8", "thin_prism12")
    K = K_TRUE.copy()
    if wide:
        K[0, 0], K[1, 1] = 400.0, 398.0
    obj, img, _ = synthetic_views(K, DIST_TRUE[model], model, n_views=20, noise=0.3, seed=3, spread=0.45 if wide else 1.0)
    flags = 0
    for name in OPENCV_FLAGS[model].split():
        flags |= getattr(cv2, name)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 10000, 1e-16)
    o32 = [o.astype(np.float32) for o in obj]
    i32 = [m.astype(np.float32).reshape(-1, 1, 2) for m in img]
    # Same inputs for both: the float32 values OpenCV sees.
    obj64 = [o.astype(np.float64) for o in o32]
    img64 = [m.reshape(-1, 2).astype(np.float64) for m in i32]
    _, Kcv, dcv, rcv, tcv = cv2.calibrateCamera(o32, i32, (640, 480), None, None, flags=flags, criteria=crit)
    cal = camcal.calibrate(obj64, img64, (640, 480), model=model)
    n = len(cal.dist)
    dcv = dcv.ravel()[:n] if n else np.zeros(0)
    np.testing.assert_allclose(cal.K[[0, 1, 0, 1], [0, 1, 2, 2]], Kcv[[0, 1, 0, 1], [0, 1, 2, 2]], rtol=1e-6)
    np.testing.assert_allclose(cal.dist, dcv, atol=1e-5)
    ours = _cost(obj64, img64, cal.K, cal.dist, cal.rvecs, cal.tvecs)
    theirs = _cost(obj64, img64, Kcv, dcv, rcv, tcv)
    assert ours <= theirs * (1 + 1e-12), (ours, theirs)


def test_reported_std_matches_spread_over_seeds():
    model = "brown5"
    runs, params = 200, []
    stds = []
    base_obj, _, poses = synthetic_views(K_TRUE, DIST_TRUE[model], model, n_views=12, seed=5)
    board = base_obj[0]
    rng = np.random.default_rng(42)
    clean = [camcal.project_points(board, r, t, K_TRUE, DIST_TRUE[model]) for r, t in poses]
    for _ in range(runs):
        img = [c + 0.5 * rng.standard_normal(c.shape) for c in clean]
        cal = camcal.calibrate(base_obj, img, (640, 480), model=model)
        params.append([cal.fx, cal.fy, cal.cx, cal.cy, *cal.dist])
        stds.append([cal.std[n] for n in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")])
    ratio = np.mean(stds, axis=0) / np.std(params, axis=0, ddof=1)
    assert np.all((ratio > 0.8) & (ratio < 1.2)), ratio


def test_fixed_parameters_aspect_ratio_and_result_fields():
    obj, img, _ = synthetic_views(K_TRUE, DIST_TRUE["brown5"], "brown5", noise=0.2)
    cal = camcal.calibrate(obj, img, (640, 480), fix={"k3": 0.0, "p1": 0.0, "p2": 0.0})
    assert cal.dist[2] == 0 and cal.dist[3] == 0 and cal.dist[4] == 0
    assert "k3" not in cal.std and "k1" in cal.std
    assert cal.rvecs.shape == (15, 3) and cal.per_view_rms.shape == (15,)
    assert len(cal.residuals) == 15 and cal.residuals[0].shape == (54, 2)
    assert cal.covariance.shape == (len(cal.free_parameters),) * 2
    assert cal.iterations > 0 and "converged" in cal.stop_reason
    r = np.concatenate(cal.residuals)
    assert abs(np.sqrt(np.mean(np.sum(r**2, 1))) - cal.rms) < 1e-12
    sq = camcal.calibrate(obj, img, (640, 480), fix_aspect_ratio=True)
    assert sq.fx == sq.fy and sq.std["fx"] == sq.std["fy"]


def test_a_tied_aspect_ratio_other_than_one_is_opencv_s():
    """fx = a fy with a = 8/7 (math.md 8.1): the tie, its closed-form
    subspace (B22 = a^2 B11) and std(fx) = a std(fy), against OpenCV's
    CALIB_FIX_ASPECT_RATIO (which takes a from the guess)."""
    cv2 = pytest.importorskip("cv2")
    K = np.array([[800.0, 0.0, 320.0], [0.0, 700.0, 240.0], [0.0, 0.0, 1.0]])
    obj, img, _ = synthetic_views(K, DIST_TRUE["brown5"], "brown5", n_views=10, noise=0.2, seed=3)
    a = 800.0 / 700.0
    cal = camcal.calibrate(obj, img, (640, 480), fix_aspect_ratio=a)
    guess = np.array([[a * 600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-15)
    _, Kcv, _, _, _, std_cv, _, _ = cv2.calibrateCameraExtended(
        [o.astype(np.float32) for o in obj], [m.astype(np.float32) for m in img], (640, 480), guess, None,
        flags=cv2.CALIB_FIX_ASPECT_RATIO | cv2.CALIB_USE_INTRINSIC_GUESS, criteria=crit)
    np.testing.assert_allclose([cal.fx, cal.fy, cal.cx, cal.cy], Kcv[[0, 1, 0, 1], [0, 1, 2, 2]], rtol=1e-6)
    assert abs(cal.fx / cal.fy - a) < 1e-12
    assert abs(cal.std["fx"] / cal.std["fy"] - a) < 1e-9
    np.testing.assert_allclose(cal.std["fy"], std_cv.ravel()[1], rtol=1e-3)   # OpenCV reports std(fx) = 0


def _jacobian_fd(cal):
    """The residuals' Jacobian by central differences, over the free camera
    parameters then each view's (rvec, tvec), projecting with camcal's
    projection only (no Jacobian code)."""
    names = camcal.PARAMETER_NAMES
    a0 = np.zeros(len(names))
    a0[:5] = [cal.fx, cal.fy, cal.cx, cal.cy, cal.skew]
    a0[5:5 + len(cal.dist)] = cal.dist
    free = [names.index(n) for n in cal.free_parameters]
    n_d = len(cal.dist)

    def residuals(p):
        a = a0.copy()
        a[free] = p[:len(free)]
        K = np.array([[a[0], a[4], a[2]], [0, a[1], a[3]], [0, 0, 1]])
        out = []
        for i, (o, m) in enumerate(zip(cal.object_points, cal.image_points)):
            q = p[len(free) + 6 * i:len(free) + 6 * i + 6]
            out.append((m - camcal.project_points(o, q[:3], q[3:], K, a[5:5 + n_d], model=cal.model)).ravel())
        return np.concatenate(out)

    p0 = np.concatenate([a0[free], np.column_stack([cal.rvecs, cal.tvecs]).ravel()])
    J = np.empty((len(residuals(p0)), len(p0)))
    for j in range(len(p0)):
        h = 1e-6 * max(1.0, abs(p0[j]))
        e = np.zeros(len(p0))
        e[j] = h
        J[:, j] = (residuals(p0 + e) - residuals(p0 - e)) / (2 * h)
    return J, residuals(p0), free


def test_pose_covariances_are_the_inverse_of_a_finite_difference_jacobian_and_opencv_s():
    """math.md 8.4, the pose blocks: sigma^2 (J^T J)^-1 from a Jacobian by
    central differences gives the camera block, each view's 6 x 6 block and
    the camera-pose cross blocks; std_rvecs, std_tvecs are OpenCV's
    stdDeviationsExtrinsics."""
    cv2 = pytest.importorskip("cv2")
    obj, img, _ = synthetic_views(K_TRUE, DIST_TRUE["brown5"], "brown5", n_views=8, noise=0.3, seed=2)
    cal = camcal.calibrate(obj, img, (640, 480), model="brown5")
    J, r, free = _jacobian_fd(cal)
    m, views = len(free), len(cal.rvecs)
    s2 = (r @ r) / (len(r) - m - 6 * views)
    C = s2 * np.linalg.inv(J.T @ J)
    np.testing.assert_allclose(cal.sigma ** 2, s2, rtol=1e-12)

    def close(ours, fd):  # central differences: about 1e-6 relative
        np.testing.assert_allclose(ours, fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())

    close(cal.covariance, C[:m, :m])
    for i in range(views):
        close(cal.pose_covariance[i], C[m + 6 * i:m + 6 * i + 6, m + 6 * i:m + 6 * i + 6])
        cross = np.zeros((len(camcal.PARAMETER_NAMES), 6))
        cross[free] = C[:m, m + 6 * i:m + 6 * i + 6]
        close(cal.cross_covariance[i], cross)
    np.testing.assert_allclose(np.column_stack([cal.std_rvecs, cal.std_tvecs]),
                               np.sqrt(np.diag(C)[m:]).reshape(views, 6), rtol=1e-6)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 1000, 1e-15)
    out = cv2.calibrateCameraExtended([o.astype(np.float32) for o in obj], [q.astype(np.float32) for q in img],
                                      (640, 480), None, None, criteria=crit)
    std_ext = out[6].reshape(views, 6)
    np.testing.assert_allclose(np.column_stack([cal.std_rvecs, cal.std_tvecs]), std_ext, rtol=2e-3)


def test_bad_input_names_the_problem():
    obj, img, _ = synthetic_views(K_TRUE, DIST_TRUE["brown5"], "brown5", n_views=4)
    E = camcal.CamcalError
    with pytest.raises(E, match="4 views but image_points has 3"):
        camcal.calibrate(obj, img[:3], (640, 480))
    with pytest.raises(E, match=r"view 1: 3 points"):
        camcal.calibrate(obj[:1] + [obj[1][:3]] + obj[2:], img[:1] + [img[1][:3]] + img[2:], (640, 480))
    bad = [m.copy() for m in img]
    bad[2][4, 0] = np.nan
    with pytest.raises(E, match="not finite"):
        camcal.calibrate(obj, bad, (640, 480))
    bad[2][4, 0] = np.inf
    with pytest.raises(E, match="not finite"):
        camcal.calibrate(obj, bad, (640, 480))
    line = np.column_stack([np.arange(10.0), np.zeros(10), np.zeros(10)])
    with pytest.raises(camcal.DegenerateError, match="collinear"):
        camcal.calibrate([line] + obj[1:], [np.column_stack([np.arange(10.0), np.arange(10.0)])] + img[1:], (640, 480))
    lifted = [o.copy() for o in obj]
    lifted[0][3, 2] = 0.05
    with pytest.raises(E, match="Z = 0"):
        camcal.calibrate(lifted, img, (640, 480))
    with pytest.raises(E, match="image_size"):
        camcal.calibrate(obj, img, (0, 480))
    with pytest.raises(E, match="image_size"):
        camcal.calibrate(obj, img, (640, -1))
    with pytest.raises(E, match="object_points\\[0\\] must have shape"):
        camcal.calibrate([o[:, :1] for o in obj], img, (640, 480))       # (X, Y) is a board: (X) is nothing
    with pytest.raises(E, match="unknown parameter"):
        camcal.calibrate(obj, img, (640, 480), fix={"focal": 1.0})
    # a hold the model has no parameter for, as the CLI's --fix (it was accepted at 0 and recorded)
    with pytest.raises(E, match=r"fix: k4 is not a parameter of model brown5 \(its parameters: fx, fy, cx, cy, "
                                r"skew, k1, k2, p1, p2, k3\)"):
        camcal.calibrate(obj, img, (640, 480), model="brown5", fix={"k4": 0.0})
    with pytest.raises(E, match="fix: p1 is not a parameter of model fisheye4"):
        camcal.calibrate(obj, img, (640, 480), model="fisheye4", fix={"p1": 0.0})
    with pytest.raises(E, match="fix k3: only fx, fy, cx, cy and skew can be held across the candidate models"):
        camcal.select_model(obj, img, (640, 480), fix={"k3": 0.0})
    with pytest.raises(E, match="unknown model"):
        camcal.calibrate(obj, img, (640, 480), model="fancy")
    with pytest.raises(camcal.DegenerateError, match="at least 2 views"):
        camcal.calibrate(obj[:1], img[:1], (640, 480))
    with pytest.raises(camcal.DegenerateError, match="at least 3 views"):
        camcal.calibrate(obj[:2], img[:2], (640, 480), estimate_skew=True)


def test_parallel_boards_are_degenerate():
    board = camcal.board_points((9, 6), 0.03)
    obj, img = [], []
    for i in range(6):
        t = [-0.12 + 0.01 * i, -0.08, 0.5 + 0.05 * i]
        obj.append(board)
        img.append(camcal.project_points(board, [0, 0, 0.2 * i], t, K_TRUE))
    with pytest.raises(camcal.DegenerateError, match="parallel"):
        camcal.calibrate(obj, img, (640, 480), model="none")


def test_non_planar_target_needs_and_uses_a_guess():
    rng = np.random.default_rng(0)
    obj, img = [], []
    for k in range(6):
        X = np.column_stack([rng.uniform(-0.1, 0.1, 40), rng.uniform(-0.1, 0.1, 40), rng.uniform(-0.05, 0.05, 40)])
        r, t = rng.uniform(-0.4, 0.4, 3), np.array([0.0, 0.0, 0.6])
        obj.append(X)
        img.append(camcal.project_points(X, r, t, K_TRUE, DIST_TRUE["brown5"]))
    with pytest.raises(camcal.InvalidInputError, match="guess"):
        camcal.calibrate(obj, img, (640, 480))
    guess = K_TRUE * [[1.03, 1, 0.98], [1, 0.97, 1.02], [1, 1, 1]]
    cal = camcal.calibrate(obj, img, (640, 480), intrinsics_guess=guess)
    np.testing.assert_allclose(cal.K, K_TRUE, rtol=1e-8)


def test_every_parameter_held_and_tied_aspect_ratio_hold_their_values():
    obj, img, _ = synthetic_views(K_TRUE, DIST_TRUE["none"], "none", n_views=4, noise=0.2)
    fix = {"fx": 812.5, "fy": 808.25, "cx": 318.4, "cy": 243.7}
    cal = camcal.calibrate(obj, img, (640, 480), model="none", fix=fix)
    assert cal.free_parameters == [] and cal.std == {} and np.isfinite(cal.rms)
    cal = camcal.calibrate(obj, img, (640, 480), model="none", fix={"fx": 800.0}, fix_aspect_ratio=1.0)
    assert cal.fx == 800.0 and cal.fy == 800.0
    cal = camcal.calibrate(obj, img, (640, 480), model="none", fix={"fy": 790.0}, fix_aspect_ratio=1.02)
    assert cal.fy == 790.0 and abs(cal.fx - 1.02 * 790.0) < 1e-9


def test_guess_skew_is_not_held_unless_asked():
    obj, img, _ = synthetic_views(K_TRUE, DIST_TRUE["brown5"], "brown5", noise=0.0)
    guess = K_TRUE.copy()
    guess[0, 1] = 5.0
    cal = camcal.calibrate(obj, img, (640, 480), intrinsics_guess=guess)
    assert cal.skew == 0.0 and cal.rms < 1e-6


def test_no_degrees_of_freedom_gives_infinite_uncertainty_not_nan():
    board = camcal.board_points((9, 6), 0.03)[[0, 8, 45, 53]]
    img = camcal.project_points(board, [0.2, 0.1, 0], [-0.1, -0.05, 0.5], K_TRUE)
    cal = camcal.calibrate([board], [img], (640, 480), model="none", fix={"cx": 318.4, "cy": 243.7})
    assert np.isinf(cal.sigma) and all(np.isinf(v) for v in cal.std.values())
    assert np.all(np.isinf(cal.covariance)) and np.all(np.isinf(cal.std_rvecs))


def test_sizes_and_counts_are_checked():
    with pytest.raises(camcal.InvalidInputError, match="image_size"):
        camcal.new_camera_matrix(K_TRUE, DIST_TRUE["brown5"], (-640, 480))
    with pytest.raises(camcal.InvalidInputError, match="max_iterations"):
        camcal.calibrate([np.zeros((4, 3))], [np.zeros((4, 2))], (640, 480), max_iterations=0)
    with pytest.raises(camcal.InvalidInputError, match="dist_guess"):
        camcal.calibrate([np.zeros((4, 3))], [np.zeros((4, 2))], (640, 480), intrinsics_guess=K_TRUE,
                         dist_guess=[np.nan, 0, 0, 0, 0])
    with pytest.raises(camcal.InvalidInputError, match="list of images"):
        camcal.detect_chessboards(np.zeros((100, 120, 3), np.uint8), (4, 3))
    with pytest.raises(camcal.InvalidInputError, match="new_K"):
        camcal.undistort_image(np.zeros((4, 4), np.uint8), K_TRUE, None, new_K=np.diag([-1.0, 1.0, 1.0]))


GOPRO = "/work/shared/data/gopro_wide"


def test_thin_prism_on_a_wide_lens_has_finite_std_like_opencv():
    """An ill-conditioned but determined fit (thin_prism12 on a GoPro set):
    the solver converges, no parameter is undetermined, the std match
    OpenCV's stdDeviationsIntrinsics on the same corners, and the stored
    covariance agrees with the reported std (it used to report inf for
    every parameter after 512 iterations)."""
    import glob
    import os

    cv2 = pytest.importorskip("cv2")
    files = sorted(glob.glob(os.path.join(GOPRO, "*.jpg")))
    if not files:
        pytest.skip("test data not available")
    dets = camcal.detect_chessboard_files(files, (8, 6))
    img = [np.asarray(d.corners, dtype=float).reshape(-1, 2) for d in dets
           if isinstance(d, camcal.Detection) and len(d.corners) == 48]
    board = camcal.board_points((8, 6), 25.0)
    obj = [board] * len(img)
    cal = camcal.calibrate(obj, img, (1280, 960), model="thin_prism12")
    assert cal.meta["converged"], cal.stop_reason
    assert cal.iterations < 500
    std = np.array([cal.std[n] for n in cal.free_parameters])
    assert np.all(np.isfinite(std))
    assert np.allclose(np.sqrt(np.diag(cal.covariance)), std, rtol=1e-9)
    flags = cv2.CALIB_RATIONAL_MODEL | cv2.CALIB_THIN_PRISM_MODEL
    r = cv2.calibrateCameraExtended([o.astype(np.float32) for o in obj], [i.astype(np.float32) for i in img],
                                    (1280, 960), None, None, flags=flags)
    cv_std = r[5].ravel()
    for i, name in enumerate(("fx", "fy", "cx", "cy")):
        assert cal.std[name] == pytest.approx(cv_std[i], rel=0.1)
    assert cal.rms == pytest.approx(r[0], rel=1e-3)


def test_synthetic_correspondences_are_projections_plus_the_stated_noise():
    exact = camcal.synth.correspondences(8, seed=4)
    noisy = camcal.synth.correspondences(8, seed=4, noise=0.5)
    cam = camcal.synth.DEMO_CAMERA
    for i, (obj, uv) in enumerate(zip(exact["object_points"], exact["image_points"])):
        truth = camcal.project_points(obj, exact["rvecs"][i], exact["tvecs"][i], cam["K"], cam["dist"], model="brown5")
        assert np.abs(uv - truth).max() < 1e-9
    diff = np.concatenate(noisy["image_points"]) - np.concatenate(exact["image_points"])
    assert abs(diff.std() - 0.5) < 0.03 and abs(diff.mean()) < 0.03  # 864 coordinates
    cal = camcal.calibrate(noisy["object_points"], noisy["image_points"], noisy["image_size"], model="brown5")
    assert abs(cal.sigma - 0.5) < 0.05
    with pytest.raises(camcal.InvalidInputError, match="noise"):
        camcal.synth.correspondences(8, noise=-1.0)
