"""Geometry against independent computations: OpenCV, scipy, finite
differences, round trips."""

import warnings

import numpy as np
import pytest

import camcal

cv2 = pytest.importorskip("cv2")

rng = np.random.default_rng(1)


def random_rvecs(n, scale):
    v = rng.standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True) * scale


@pytest.mark.parametrize("scale", [1e-3, 0.1, 1.0, 2.5, 3.1])
def test_rodrigues_matches_opencv_values_and_jacobian(scale):
    for r in random_rvecs(10, scale):
        R, J = camcal.rodrigues(r, jacobian=True)
        Rcv, Jcv = cv2.Rodrigues(r)
        np.testing.assert_allclose(R, Rcv, atol=1e-12)
        np.testing.assert_allclose(J, Jcv, atol=1e-12)
        back, Jb = camcal.rotation_to_rodrigues(R, jacobian=True)
        bcv, Jbcv = cv2.Rodrigues(Rcv)
        np.testing.assert_allclose(back, bcv.ravel(), atol=1e-12)
        # Near pi camcal uses the tangent-space Jacobian (documented); below
        # theta ~ 0.1 OpenCV's own formula loses digits to cancellation
        # (sin t - t cos t), e.g. 2e-5 relative at theta = 1e-3, where
        # camcal's series agrees with a 50-digit evaluation.
        if 0.1 <= scale < 3.0:
            np.testing.assert_allclose(Jb, Jbcv, atol=1e-12)


def test_rodrigues_jacobian_matches_central_differences():
    h = 1e-6
    for r in random_rvecs(5, 1.3):
        _, J = camcal.rodrigues(r, jacobian=True)
        for m in range(3):
            e = np.zeros(3)
            e[m] = h
            fd = (camcal.rodrigues(r + e) - camcal.rodrigues(r - e)).ravel() / (2 * h)
            np.testing.assert_allclose(J[m], fd, atol=1e-7)


def test_rodrigues_is_accurate_near_zero_and_pi():
    tiny = np.array([1e-12, -2e-12, 3e-13])
    R = camcal.rodrigues(tiny)
    np.testing.assert_allclose(camcal.rotation_to_rodrigues(R), tiny, rtol=1e-9, atol=1e-24)
    k = np.array([1.0, 2.0, -2.0]) / 3.0
    for theta in [np.pi - 1e-9, np.pi - 1e-6, np.pi]:
        r = camcal.rotation_to_rodrigues(camcal.rodrigues(k * theta))
        assert min(np.linalg.norm(r - k * theta), np.linalg.norm(r + k * theta)) < 1e-12


def test_batched_rotations_keep_shapes():
    r = random_rvecs(7, 0.5)
    R = camcal.rodrigues(r)
    assert R.shape == (7, 3, 3)
    assert camcal.rotation_to_rodrigues(R).shape == (7, 3)
    assert camcal.rotation_2d(np.zeros((2, 3))).shape == (2, 3, 2, 2)
    np.testing.assert_allclose(camcal.rotation_2d(90, degrees=True), camcal.rotation_2d(np.pi / 2), atol=0)
    with pytest.raises(camcal.InvalidInputError, match="degrees must be True or False"):
        camcal.rotation_2d(90, degrees="yes")


def test_rodrigues_takes_opencv_column_vectors_one_or_stacked():
    r = random_rvecs(5, 0.7)
    R = camcal.rodrigues(r)
    np.testing.assert_array_equal(camcal.rodrigues(r[:, :, None]), R)  # np.array(rvecs) of cv2.calibrateCamera
    np.testing.assert_array_equal(camcal.rodrigues(r[2].reshape(3, 1)), R[2])
    np.testing.assert_allclose(camcal.rodrigues(r[:, :, None]), [cv2.Rodrigues(v)[0] for v in r], atol=1e-14)
    with pytest.raises(camcal.InvalidInputError, match=r"rvec must have shape \(3,\) or \(n, 3\)"):
        camcal.rodrigues(np.zeros((5, 1, 3)))


def test_point_functions_take_opencv_layouts_and_return_n_by_m():
    r, t = np.array([0.3, 0.2, -0.1]), np.array([-0.1, -0.08, 0.6])
    dist = CAMERAS["brown5"]
    X = np.c_[rng.uniform(-0.2, 0.2, (6, 2)), np.zeros(6)]
    uv = camcal.project_points(X, r, t, K0, dist)
    calls = {  # name: (function of the points, the points, output width)
        "project_points": (lambda p: camcal.project_points(p, r, t, K0, dist), X, 2),
        "project_camera_points": (lambda p: camcal.project_camera_points(p, K0, dist), X + [0, 0, 1], 2),
        "unproject_points": (lambda p: camcal.unproject_points(p, K0, dist), uv, 3),
        "undistort_points": (lambda p: camcal.undistort_points(p, K0, dist), uv, 2),
        "back_project_to_plane": (lambda p: camcal.back_project_to_plane(p, r, t, K0, dist), uv, 3),
    }
    for name, (f, p, m) in calls.items():
        want = f(p)
        assert want.shape == (6, m) and want.dtype == np.float64, name
        p32 = p.astype(np.float32)
        for layout in (p32, p32[:, None, :], p32[None, :, :]):
            got = f(layout)
            assert got.shape == (6, m) and got.dtype == np.float64, (name, layout.shape)
            np.testing.assert_array_equal(got, f(p32.astype(np.float64)), err_msg=name)
        assert f(p[3]).shape == (m,) and np.array_equal(f(p[3]), want[3]), name
    assert camcal.convert_pixel_convention(uv[:, None, :]).shape == (6, 1, 2)


ORDERS = ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx", "xyx", "xzx", "yxy", "yzy", "zxz", "zyz"]


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("intrinsic", [True, False])
def test_euler_agrees_with_scipy(order, intrinsic):
    Rotation = pytest.importorskip("scipy.spatial.transform").Rotation
    angles = rng.uniform(-1.2, 1.2, (20, 3))
    seq = order.upper() if intrinsic else order
    want = Rotation.from_euler(seq, angles).as_matrix()
    active = camcal.euler_to_matrix(angles, order, intrinsic=intrinsic, active=True)
    np.testing.assert_allclose(active, want, atol=1e-14)
    passive = camcal.euler_to_matrix(angles, order, intrinsic=intrinsic)
    np.testing.assert_allclose(passive, np.transpose(want, (0, 2, 1)), atol=1e-14)
    back = camcal.matrix_to_euler(passive, order, intrinsic=intrinsic)
    np.testing.assert_allclose(camcal.euler_to_matrix(back, order, intrinsic=intrinsic), passive, atol=1e-13)
    # in degrees, as scipy's degrees=True
    deg = np.degrees(angles)
    want = Rotation.from_euler(seq, deg, degrees=True).as_matrix()
    np.testing.assert_allclose(camcal.euler_to_matrix(deg, order, intrinsic=intrinsic, active=True, degrees=True),
                               want, atol=1e-14)
    np.testing.assert_allclose(camcal.matrix_to_euler(passive, order, intrinsic=intrinsic, degrees=True),
                               np.degrees(back), rtol=1e-15, atol=0)


def test_euler_at_gimbal_lock_has_no_nan():
    R = camcal.euler_to_matrix([0.4, np.pi / 2, 0.3], "xyz")
    a = camcal.matrix_to_euler(R, "xyz")
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(camcal.euler_to_matrix(a, "xyz"), R, atol=1e-14)


def test_passive_ry_is_the_corrected_lecture_matrix():
    c, s = np.cos(0.3), np.sin(0.3)
    np.testing.assert_allclose(camcal.euler_to_matrix([0, 0.3, 0], "xyz"), [[c, 0, -s], [0, 1, 0], [s, 0, c]], atol=1e-15)


def test_intrinsic_matrix_and_pixel_plane():
    K = camcal.intrinsic_matrix(4.0, (0.005, 0.004), (320, 240), skew=0.5)
    np.testing.assert_allclose(K, [[800, 0.5, 320], [0, 1000, 240], [0, 0, 1]])
    f, dy = camcal.physical_parameters(K, 0.005)
    assert abs(f - 4.0) < 1e-15 and abs(dy - 0.004) < 1e-15
    uv = np.array([[10.0, 20.0], [320.0, 240.0]])
    xy = camcal.pixel_to_image_plane(uv, (0.005, 0.004), (320, 240))
    np.testing.assert_allclose(xy[1], [0, 0])
    np.testing.assert_allclose(camcal.image_plane_to_pixel(xy, (0.005, 0.004), (320, 240)), uv)
    np.testing.assert_allclose(camcal.convert_pixel_convention([[0.0, 0.0]], "opencv", "matlab"), [[1.0, 1.0]])


CAMERAS = {
    "none": np.zeros(0),
    "brown5": np.array([-0.25, 0.08, 0.001, -0.0008, -0.01]),
    "rational8": np.array([-0.25, 0.08, 0.001, -0.0008, -0.01, 0.02, -0.01, 0.005]),
    "thin_prism12": np.array([-0.25, 0.08, 0.001, -0.0008, -0.01, 0.02, -0.01, 0.005, 0.001, -0.0005, 0.0007, 0.0003]),
}
K0 = np.array([[810.0, 0.0, 321.5], [0.0, 790.0, 238.2], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("model", list(CAMERAS))
def test_projection_and_jacobians_match_opencv(model):
    dist = CAMERAS[model]
    pts = np.column_stack([rng.uniform(-0.2, 0.2, 50), rng.uniform(-0.15, 0.15, 50), rng.uniform(-0.05, 0.05, 50)])
    r, t = np.array([0.2, -0.3, 0.1]), np.array([-0.05, 0.02, 0.8])
    uv, dpose, dparams = camcal.project_points(pts, r, t, K0, dist, model=model, jacobian=True)
    uv_cv, J = cv2.projectPoints(pts, r, t, K0, dist if len(dist) else None)
    np.testing.assert_allclose(uv, uv_cv.reshape(-1, 2), atol=1e-9)
    # OpenCV's Jacobian columns: rvec(3), tvec(3), fx, fy, cx, cy, dist...
    J = J.reshape(-1, 2, J.shape[1])
    np.testing.assert_allclose(dpose, J[:, :, :6], rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(dparams[:, :, :4], J[:, :, 6:10], rtol=1e-9, atol=1e-9)
    if len(dist):
        np.testing.assert_allclose(dparams[:, :, 5:5 + len(dist)], J[:, :, 10:10 + len(dist)], rtol=1e-9, atol=1e-7)


@pytest.mark.parametrize("model", list(CAMERAS))
def test_unprojection_round_trips_and_matches_opencv(model):
    dist = CAMERAS[model]
    uv = np.column_stack([rng.uniform(0, 639, 300), rng.uniform(0, 479, 300)])
    r, t = np.array([0.3, 0.2, -0.1]), np.array([-0.1, -0.08, 0.6])
    X = camcal.back_project_to_plane(uv, r, t, K0, dist, model=model)
    np.testing.assert_allclose(X[:, 2], 0.0)
    back = camcal.project_points(X, r, t, K0, dist, model=model)
    assert np.max(np.linalg.norm(back - uv, axis=1)) < 1e-9
    rays = camcal.unproject_points(uv, K0, dist, model=model)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    cvu = cv2.undistortPoints(uv.reshape(-1, 1, 2), K0, dist if len(dist) else None, criteria=crit).reshape(-1, 2)
    np.testing.assert_allclose(rays[:, :2], cvu, atol=1e-8)
    np.testing.assert_allclose(camcal.undistort_points(uv, K0, dist, model=model), rays[:, :2] @ K0[:2, :2].T + K0[:2, 2])



def test_back_projection_is_nan_where_the_camera_lies_in_the_plane_or_the_ray_runs_along_it():
    K = np.array([[800.0, 0, 320], [0, 700, 240], [0, 0, 1]])
    # The optical axis in the board plane (rounding leaves C_z and d_z ~1e-17).
    X = camcal.back_project_to_plane([[320, 240], [320, 239.999], [320, 300]], [np.pi / 2, 0, 0], [0, 0, 1], K)
    assert np.isnan(X).all()
    # Looking down at the board from 1 m: the centre ray meets it at the origin.
    np.testing.assert_allclose(camcal.back_project_to_plane([[320, 240]], [0, 0, 0], [0, 0, 1], K), [[0, 0, 0]])


def test_poses_compose_and_invert():
    ra, ta = np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 3.0])
    ri, ti = camcal.invert_pose(ra, ta)
    r, t = camcal.compose_poses(ra, ta, ri, ti)
    assert np.linalg.norm(r) < 1e-15 and np.linalg.norm(t) < 1e-14


def test_compose_poses_is_composeRT_with_the_poses_swapped():
    ra, ta = np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 3.0])
    rb, tb = np.array([-0.4, 0.5, 0.1]), np.array([0.3, -0.2, 0.7])
    r, t = camcal.compose_poses(ra, ta, rb, tb)
    r_cv, t_cv = cv2.composeRT(rb, tb, ra, ta)[:2]
    assert np.allclose(r, r_cv.ravel(), atol=1e-12) and np.allclose(t, t_cv.ravel(), atol=1e-12)


def test_bad_arguments_raise_camcal_errors():
    with pytest.raises(camcal.InvalidInputError, match="rvec"):
        camcal.rodrigues(np.zeros((2, 4)))
    with pytest.raises(camcal.InvalidInputError, match="order"):
        camcal.euler_to_matrix([0, 0, 0], "xxy")
    with pytest.raises(camcal.InvalidInputError, match="dist has 3"):
        camcal.project_points(np.zeros((1, 3)), [0, 0, 0], [0, 0, 1], K0, [0.1, 0.0, 0.0])
    with pytest.raises(camcal.InvalidInputError, match="K"):
        camcal.project_points(np.zeros((1, 3)), [0, 0, 0], [0, 0, 1], np.eye(2), None)
    with pytest.raises(camcal.InvalidInputError, match="non-finite"):
        camcal.project_points(np.zeros((1, 3)), [np.nan, 0, 0], [0, 0, 1], K0, None)
    assert np.all(np.isnan(camcal.project_points([[0, 0, -1.0]], [0, 0, 0], [0, 0, 0], K0)))


def test_rodrigues_of_a_vector_whose_square_overflows_is_a_rotation():
    # |r|^2 overflowed: NaN rotations, and NaN pixels from project_points
    c, s = np.cos(1e300), np.sin(1e300)
    np.testing.assert_allclose(camcal.rodrigues([1e300, 0, 0]), [[1, 0, 0], [0, c, -s], [0, s, c]], atol=1e-12)
    R, J = camcal.rodrigues([0, 0, -1e200], jacobian=True)
    assert np.isfinite(J).all() and np.allclose(R @ R.T, np.eye(3))
    board = camcal.board_points((3, 3), 1.0)
    assert np.isfinite(camcal.project_points(board, [1e300, 0, 0], [0, 0, 5], np.eye(3))).all()


def test_camera_points_without_the_jacobian_are_the_same_pixels():
    K = np.array([[800.0, 0, 320], [0, 790, 240], [0, 0, 1]])
    pts = np.random.default_rng(1).uniform([-1, -1, -0.2], [1, 1, 2], (500, 3))  # some behind the camera
    for dist, model in [([-0.2, 0.05, 1e-3, -1e-3, 0.01], "brown5"), ([0.1, -0.02, 0.003, 0], "fisheye4"),
                        ([0.6, 0.58], "double_sphere")]:
        uv, d_params, d_point = camcal.project_camera_points(pts, K, dist, model=model, jacobian=True)
        plain = camcal.project_camera_points(pts, K, dist, model=model)
        np.testing.assert_allclose(plain, uv, rtol=1e-12, atol=1e-9, err_msg=model)  # NaN where uv is
        assert d_params.shape == (500, 2, 19) and d_point.shape == (500, 2, 3)
        one = camcal.project_camera_points(pts[3], K, dist, model=model, jacobian=True)
        assert [a.shape for a in one] == [(2,), (2, 19), (2, 3)]


def test_jacobians_too_large_for_memory_are_a_memory_error(tmp_path):
    import subprocess
    import sys

    script = (
        "import resource, numpy as np, camcal\n"
        "pts = np.tile([[0.1, 0.2, 1.0]], (10_000_000, 1))\n"
        "K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])\n"
        "camcal.project_camera_points(pts[:2], K, jacobian=True)\n"
        "used = int(next(l for l in open('/proc/self/status') if l.startswith('VmSize')).split()[1]) * 1024\n"
        "resource.setrlimit(resource.RLIMIT_AS, (used + 1_500_000_000, resource.RLIM_INFINITY))\n"
        "try:\n"
        "    camcal.project_camera_points(pts, K, jacobian=True)\n"
        "except MemoryError as e:\n"
        "    print('MemoryError:', e)\n"
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "MemoryError: not enough memory for the parameter Jacobians (3.0 GB)" in p.stdout


def test_four_coefficients_without_a_model_are_said_to_be_read_as_a_pinholes():
    # a fisheye calibration passed the OpenCV way (K, dist) projected elsewhere by 84 px, silently
    import warnings

    from camcal.errors import AmbiguousModelWarning

    K = np.array([[300.0, 0, 320], [0, 300, 240], [0, 0, 1]])
    fisheye = [0.01, 0.002, -0.001, 0.0005]
    with pytest.warns(AmbiguousModelWarning, match=r"model='fisheye4'") as caught:
        camcal.project_camera_points([[0.1, 0.2, 1.0]], K, fisheye)
    assert caught[0].filename == __file__  # at the caller's line
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        camcal.project_camera_points([[0.1, 0.2, 1.0]], K, fisheye, model="fisheye4")
        camcal.project_camera_points([[0.1, 0.2, 1.0]], K, fisheye, model="brown5")
        camcal.project_camera_points([[0.1, 0.2, 1.0]], K, fisheye + [0.0])  # 5: OpenCV's, no doubt
        camcal.project_camera_points([[0.1, 0.2, 1.0]], K, [0.0] * 4)


def test_a_rotation_matrix_given_as_rvec_is_named_with_the_conversion():
    K = np.array([[300.0, 0, 320], [0, 300, 240], [0, 0, 1]])
    with pytest.raises(camcal.InvalidInputError, match=r"rvec must be a Rodrigues vector .* got a 3 x 3 matrix: "
                                                       r"for a rotation matrix R pass camcal.rotation_to_rodrigues"):
        camcal.project_points(camcal.board_points((3, 3), 1.0), np.eye(3), [0, 0, 5], K)
    np.testing.assert_array_equal(camcal.rotation_to_rodrigues(np.eye(3)), np.zeros(3))
    # rodrigues() of a (3, 3) array is three vectors, as documented; of a
    # rotation matrix (cv2.Rodrigues(R) ported) it says so
    R = camcal.rodrigues([0.1, 0.2, 0.3])
    with pytest.warns(UserWarning, match=r"for the vector of a rotation matrix R \(cv2.Rodrigues\(R\)\) use "
                                         r"camcal.rotation_to_rodrigues\(R\)"):
        assert camcal.rodrigues(R).shape == (3, 3, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert camcal.rodrigues(random_rvecs(3, 0.5)).shape == (3, 3, 3)  # three vectors: nothing said


def test_a_models_jacobian_columns_of_held_terms_are_the_general_models():
    # brown5's k4 column is what freeing k4 would do (rational8's derivative
    # at k4 = 0); the fisheye models' columns of terms they lack are 0.
    X = np.c_[rng.uniform(-0.2, 0.2, (5, 2)), np.zeros(5)]
    r, t = np.array([0.1, 0.2, 0.0]), np.array([0.0, 0.0, 1.0])
    d = np.array([-0.2, 0.05, 0.001, -0.0005, 0.01])
    _, _, jk = camcal.project_points(X, r, t, K0, d, model="brown5", jacobian=True)
    h = 1e-6
    step = [camcal.project_points(X, r, t, K0, np.r_[d, s, 0, 0], model="rational8") for s in (-h, h)]
    k4 = camcal.PARAMETER_NAMES.index("k4")
    np.testing.assert_allclose(jk[:, :, k4], (step[1] - step[0]) / (2 * h), rtol=1e-6, atol=1e-6)
    _, _, jf = camcal.project_points(X, r, t, K0, [0.1, 0.01, 0, 0], model="fisheye4", jacobian=True)
    lacks = [camcal.PARAMETER_NAMES.index(n) for n in ("p1", "p2", "k5", "k6", "s1", "s2", "s3", "s4", "xi", "alpha")]
    assert not jf[:, :, lacks].any()
