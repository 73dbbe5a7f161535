"""Zhang's steps one by one (camcal.find_homography, closed_form_intrinsics,
extrinsics_from_homography) and solve_pnp, against OpenCV and a second
implementation of the closed form."""

import numpy as np
import pytest

import camcal
from test_calibrate import _zhang

cv2 = pytest.importorskip("cv2")


def _noisy(seed=0, noise=0.3):
    """8 views of the demo camera (brown5) with Gaussian corner noise."""
    return camcal.synth.correspondences(8, noise=noise, seed=seed)


def _closed_form_by_hand(Hs, size, skew):
    """V b = 0 in numpy, conditioned as camcal's (pixels scaled by 2 / (w + h)
    about the image centre, each H to unit norm); B = K^-T K^-1 to K by
    Zhang's formulas."""
    w, h = size
    s = 2.0 / (w + h)
    N = np.array([[s, 0, -s * (w - 1) / 2], [0, s, -s * (h - 1) / 2], [0, 0, 1]])

    def v(H, i, j):
        a, b = H[:, i], H[:, j]
        return np.array([a[0] * b[0], a[0] * b[1] + a[1] * b[0], a[1] * b[1],
                         a[2] * b[0] + a[0] * b[2], a[2] * b[1] + a[1] * b[2], a[2] * b[2]])

    rows = []
    for H in Hs:
        Hn = N @ H
        Hn = Hn / np.linalg.norm(Hn)
        rows += [v(Hn, 0, 1), v(Hn, 0, 0) - v(Hn, 1, 1)]
    V = np.array(rows)
    if not skew:  # B12 = 0
        V = V[:, [0, 2, 3, 4, 5]]
    b = np.linalg.svd(V)[2][-1]
    if not skew:
        b = np.r_[b[0], 0.0, b[1:]]
    B11, B12, B22, B13, B23, B33 = b
    v0 = (B12 * B13 - B11 * B23) / (B11 * B22 - B12 ** 2)
    lam = B33 - (B13 ** 2 + v0 * (B12 * B13 - B11 * B23)) / B11
    alpha = np.sqrt(lam / B11)
    beta = np.sqrt(lam * B11 / (B11 * B22 - B12 ** 2))
    gamma = -B12 * alpha ** 2 * beta / lam
    u0 = gamma * v0 / beta - B13 * alpha ** 2 / lam
    Kn = np.array([[alpha, gamma, u0], [0, beta, v0], [0, 0, 1]])
    return np.linalg.inv(N) @ Kn


def test_homography_is_opencv_s_least_squares_fit():
    data = _noisy()
    for obj, img in zip(data["object_points"], data["image_points"]):
        ours = camcal.find_homography(obj, img)
        theirs, _ = cv2.findHomography(obj[:, :2], img, 0)
        board = np.c_[obj[:, :2], np.ones(len(obj))]
        a, b = board @ ours.T, board @ theirs.T
        # both minimise the reprojection error: the same mapping to far below the 0.3 px noise
        assert np.abs(a[:, :2] / a[:, 2:] - b[:, :2] / b[:, 2:]).max() < 1e-3
        assert ours[2, 2] == 1.0
    # (X, Y) and (X, Y, 0) are the same board
    np.testing.assert_array_equal(camcal.find_homography(obj[:, :2], img), camcal.find_homography(obj, img))


@pytest.mark.parametrize("skew", [False, True])
def test_closed_form_is_zhang_s_formulas(shared_data, skew):
    obj, img = _zhang(shared_data)                       # Zhang's own 5 views (no chessboard)
    Hs = [camcal.find_homography(o, p) for o, p in zip(obj, img)]
    K = camcal.closed_form_intrinsics(Hs, (640, 480), estimate_skew=skew)
    np.testing.assert_allclose(K, _closed_form_by_hand(Hs, (640, 480), skew), rtol=1e-9, atol=1e-9)
    assert (K[0, 1] != 0) == skew
    # the closed form lands near the maximum-likelihood result without distortion (867.3, 299.2, 218.7)
    assert abs(K[0, 0] - 867.3) < 15 and abs(K[0, 2] - 299.2) < 15 and abs(K[1, 2] - 218.7) < 15


def test_closed_form_and_extrinsics_are_exact_on_exact_data():
    pinhole = {**camcal.synth.DEMO_CAMERA, "dist": np.zeros(5)}
    data = camcal.synth.correspondences(5, camera=pinhole)
    Hs = [camcal.find_homography(o, p) for o, p in zip(data["object_points"], data["image_points"])]
    K = camcal.closed_form_intrinsics(Hs, data["image_size"], estimate_skew=True)
    np.testing.assert_allclose(K, pinhole["K"], atol=1e-6)
    for H, r, t in zip(Hs, data["rvecs"], data["tvecs"]):
        rvec, tvec = camcal.extrinsics_from_homography(H, K)
        np.testing.assert_allclose(rvec, r, atol=1e-9)
        np.testing.assert_allclose(tvec, t, atol=1e-9)
    # one view cannot determine the intrinsics
    with pytest.raises(camcal.DegenerateError, match="need at least"):
        camcal.closed_form_intrinsics(Hs[:1], data["image_size"])


@pytest.mark.parametrize("flip", [False, True])
def test_nearest_rotation_is_the_closest_rotation(flip):
    """Zhang's appendix C against numpy's SVD, and against its definition:
    no rotation near it is closer to M (also for det M < 0, where the
    orthogonal polar factor is a reflection)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    for _ in range(20):
        M = camcal.rodrigues(rng.normal(size=3)) + 0.3 * rng.normal(size=(3, 3))
        if flip:
            M[:, 2] *= -1
        R = camcal.nearest_rotation(M)
        U, _, Vt = np.linalg.svd(M)
        np.testing.assert_allclose(R, U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt, atol=1e-12)
        best = np.linalg.norm(R - M)
        near = R @ Rotation.from_rotvec(1e-3 * rng.normal(size=(200, 3))).as_matrix()
        assert (np.linalg.norm(near - M, axis=(1, 2)) > best).all()
        assert abs(np.linalg.det(R) - 1) < 1e-12


def test_extrinsics_from_a_noisy_homography_are_zhang_s_section_3_1():
    """math.md 7.4 written out in numpy, on homographies of noisy corners
    (where r1, r2 are not orthonormal and the nearest rotation matters)."""
    data = _noisy(seed=5, noise=0.5)
    K = camcal.closed_form_intrinsics(
        [camcal.find_homography(o, p) for o, p in zip(data["object_points"], data["image_points"])], data["image_size"])
    for o, p in zip(data["object_points"], data["image_points"]):
        H = camcal.find_homography(o, p)
        m = np.linalg.solve(K, H)
        lam = np.sign(m[2, 2]) / np.linalg.norm(m[:, 0])
        r1, r2 = lam * m[:, 0], lam * m[:, 1]
        assert abs(r1 @ r2) > 1e-6        # the premise: noise leaves them non-orthogonal
        U, _, Vt = np.linalg.svd(np.column_stack([r1, r2, np.cross(r1, r2)]))
        R = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
        rvec, tvec = camcal.extrinsics_from_homography(H, K)
        np.testing.assert_allclose(camcal.rodrigues(rvec), R, atol=1e-12)
        np.testing.assert_allclose(tvec, lam * m[:, 2], rtol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_solve_pnp_is_opencv_s_on_noisy_corners(seed):
    data = _noisy(seed=seed)
    cam = camcal.synth.DEMO_CAMERA
    for obj, img in zip(data["object_points"], data["image_points"]):
        rvec, tvec = camcal.solve_pnp(obj, img, cam["K"], cam["dist"])
        ok, r_cv, t_cv = cv2.solvePnP(obj, img, cam["K"], cam["dist"], flags=cv2.SOLVEPNP_ITERATIVE)
        # both the minimum of the reprojection error; OpenCV stops at its own tolerance
        np.testing.assert_allclose(rvec, r_cv.ravel(), atol=1e-5)
        np.testing.assert_allclose(tvec, t_cv.ravel(), atol=1e-6)


def test_solve_pnp_takes_a_calibration_and_a_fisheye():
    data = camcal.synth.correspondences(10, noise=0.2)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    rvec, tvec = camcal.solve_pnp(data["object_points"][2], data["image_points"][2], cal)
    np.testing.assert_allclose(rvec, cal.rvecs[2], atol=1e-8)
    np.testing.assert_allclose(tvec, cal.tvecs[2], atol=1e-8)
    K = np.array([[400.0, 0, 640], [0, 400, 480], [0, 0, 1]])
    D = np.array([0.05, -0.01, 0.002, -0.0005])
    board = camcal.board_points((9, 6), 0.03)
    r_true, t_true = np.array([0.3, -0.4, 0.1]), np.array([-0.1, 0.05, 0.4])
    uv = camcal.project_points(board, r_true, t_true, K, D, model="fisheye4")
    rvec, tvec = camcal.solve_pnp(board, uv, K, D, model="fisheye4")
    np.testing.assert_allclose(rvec, r_true, atol=1e-9)
    np.testing.assert_allclose(tvec, t_true, atol=1e-9)


def test_bad_input_names_the_argument():
    board = camcal.board_points((9, 6), 0.03)
    uv = np.random.default_rng(0).uniform(0, 600, (len(board), 2))
    K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    with pytest.raises(camcal.InvalidInputError, match="object_points has 54 points, image_points 53"):
        camcal.find_homography(board, uv[:-1])
    bumpy = board.copy()
    bumpy[3, 2] = 0.01
    with pytest.raises(camcal.InvalidInputError, match="Z = 0"):
        camcal.solve_pnp(bumpy, uv, K)
    with pytest.raises(camcal.InvalidInputError, match="at least 4 points"):
        camcal.solve_pnp(board[:3], uv[:3], K)
    nan = uv.copy()
    nan[0, 0] = np.nan
    with pytest.raises(camcal.InvalidInputError, match="image_points holds NaN"):
        camcal.find_homography(board, nan)
    with pytest.raises(camcal.InvalidInputError, match=r"homographies\[1\] must be a finite 3 x 3"):
        camcal.closed_form_intrinsics([np.eye(3), np.eye(2)], (640, 480))
    with pytest.raises(camcal.InvalidInputError, match="homography must be a finite 3 x 3"):
        camcal.extrinsics_from_homography(np.eye(4), K)
    with pytest.raises(camcal.CamcalError, match="line|degenerate|collinear|spread"):
        camcal.find_homography(np.c_[np.arange(6.0), np.zeros(6)], uv[:6])
