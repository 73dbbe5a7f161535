"""Bad input to the Python API: an error that names the argument and says
what to do (found by a user review of the API)."""

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import camcal
from judge_sets import SIZE, good_set


@pytest.fixture(scope="module")
def views():
    obj, img, _ = good_set(noise=0.2, seed=2, n_rounds=1)
    return obj, img


def test_image_size_given_as_height_width_is_refused(views):
    obj, img = views
    with pytest.raises(camcal.InvalidInputError, match=r"far outside image_size .*\(width, height\)"):
        camcal.calibrate(obj, img, (100, 100))
    with pytest.raises(camcal.InvalidInputError, match="whole pixels"):
        camcal.calibrate(obj, img, (SIZE[0] + 0.7, SIZE[1]))
    assert camcal.calibrate(obj, img, SIZE).image_size == SIZE
    # a size of another image or unit: the corners cover a speck of it (not blamed on the boards)
    with pytest.raises(camcal.InvalidInputError, match=r"span only u = .* less than 0\.1% of image_size 2147483647 x "
                                                       r"2147483647 each way: is image_size the image's size"):
        camcal.calibrate(obj, img, (2**31 - 1, 2**31 - 1))
    big = (100 * SIZE[0], 100 * SIZE[1])  # corners over 1 % of it each way: calibrated
    assert camcal.calibrate(obj, img, big).fx == pytest.approx(camcal.calibrate(obj, img, SIZE).fx, rel=1e-6)


def test_an_intrinsics_guess_no_lens_gives_is_refused_with_what_it_is(views):
    obj, img = views
    cal = camcal.calibrate(obj, img, SIZE)
    for K, said in (([[1e9, 0, 320], [0, 1e9, 240], [0, 0, 1]], "fx = 1e9 px is not a focal length"),
                    ([[cal.fx, 0, 320], [0, 3.5, 240], [0, 0, 1]], "fy = 3.5 px is not a focal length"),
                    ([[cal.fx, 0, 1e300], [0, cal.fy, 240], [0, 0, 1]], "cx = 1e300 px lies more than ten images")):
        with pytest.raises(camcal.InvalidInputError, match=rf"^intrinsics_guess: {re.escape(said)}"):
            camcal.calibrate(obj, img, SIZE, intrinsics_guess=K)
    near = camcal.calibrate(obj, img, SIZE, intrinsics_guess=[[2 * cal.fx, 0, 300], [0, 2 * cal.fy, 200], [0, 0, 1]])
    assert near.fx == pytest.approx(cal.fx, rel=1e-6)


def test_a_held_value_no_lens_gives_is_refused_with_what_it_is(views):
    # Before, a held cx of 1e9 was blamed on parallel boards or on points outside the view.
    obj, img = views
    for fix, said in (({"cx": 1e9}, "cx = 1e9 px lies more than ten images away from the 1280x960 image"),
                      ({"cy": -1e5}, "cy = -100000 px lies more than ten images"),
                      ({"fx": 1e-3}, "fx = 0.001 px is not a focal length of a 1280x960 image"),
                      ({"fy": 1e8}, "fy = 1e8 px is not a focal length")):
        with pytest.raises(camcal.InvalidInputError, match=rf"^fix: {re.escape(said)}.*or free it$"):
            camcal.calibrate(obj, img, SIZE, fix=fix)
    held = camcal.calibrate(obj, img, SIZE, fix={"cx": 330.0, "fx": 800.0})  # plausible holds are fitted around
    assert (held.cx, held.fx) == (330.0, 800.0)


def test_a_swapped_image_size_is_refused_where_the_corners_fit_the_other_way():
    # The Sony corners (640 x 480 photos) reach u = 600: within 25 % of a width of 480, inside 640 x 480.
    src = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "boofcv_sony_chess"
    if not src.is_dir():
        pytest.skip(f"{src} missing")
    found = [camcal.detect_chessboard(camcal.read_image(f), (4, 6)) for f in sorted(src.glob("*.jpg"))]
    obj = [d.object_points(30.0) for d in found]
    img = [d.corners for d in found]
    assert max(float(np.max(p[:, 0])) for p in img) > 1.02 * 480
    with pytest.raises(camcal.InvalidInputError, match=r"outside image_size 480 x 640, inside 640 x 480; pass "
                                                       r"\(width, height\)"):
        camcal.calibrate(obj, img, (480, 640))
    assert camcal.calibrate(obj, img, (640, 480)).image_size == (640, 480)


@pytest.mark.parametrize("model", ["brown5", "fisheye4", "double_sphere"])
def test_a_view_given_twice_is_refused_for_every_model(views, model):
    obj, img = views
    with pytest.raises(camcal.DegenerateError, match="views 0 and 3 are the same corners"):
        camcal.calibrate(obj[:3] + [obj[0]], img[:3] + [img[0]], SIZE, model=model)


def test_outlier_arguments_are_checked(views):
    obj, img = views
    with pytest.raises(camcal.InvalidInputError, match=r"alpha .* must be in \(0, 1\)"):
        camcal.reject_outliers(obj, img, SIZE, alpha=0)
    with pytest.raises(camcal.InvalidInputError, match="k .* must be positive"):
        camcal.reject_outliers(obj, img, SIZE, k=-1)
    with pytest.raises(camcal.InvalidInputError, match="view 1: object_points has 54 points, image_points 53"):
        camcal.reject_outliers(obj[:1] + [obj[1][:54]] + obj[2:], img[:1] + [img[1][:53]] + img[2:], SIZE)


def test_one_name_or_path_is_not_its_letters(views, tmp_path):
    obj, img = views
    best, table = camcal.select_model(obj, img, SIZE, "brown5")
    assert best == "brown5" and [r["model"] for r in table] == ["brown5"]
    missing = tmp_path / "x.jpg"
    (result,) = camcal.detect_chessboard_files(str(missing), (9, 6))
    assert isinstance(result, camcal.ImageError) and "x.jpg" in str(result)
    with pytest.raises(camcal.InvalidInputError, match="pass a list of images"):
        camcal.detect_chessboards(np.zeros((48, 64, 4), np.uint8), (9, 6))


def test_compare_checks_its_arguments_and_warns_nothing(views, tmp_path):
    obj, img = views
    cal = camcal.calibrate(obj, img, SIZE)
    with pytest.raises(camcal.InvalidInputError, match="cal_b must be a Calibration"):
        camcal.compare(cal, "b.json")
    cal.save(tmp_path / "b_ros.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = camcal.compare(cal, camcal.load(tmp_path / "b_ros.yaml"))
    assert not res["noise_known"]


def test_renderer_errors_name_the_python_arguments():
    K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    with pytest.raises(camcal.InvalidInputError, match=r"^max_tilt must"):
        camcal.synth.random_poses((9, 6), 0.03, (640, 480), K, np.zeros(5), 5, max_tilt=-5)
    with pytest.raises(camcal.InvalidInputError, match=r"^margin must"):
        camcal.synth.random_poses((9, 6), 0.03, (640, 480), K, np.zeros(5), 5, margin=-3)


@pytest.mark.parametrize("call", [
    lambda: camcal.rodrigues([np.nan, 0, 0]),
    lambda: camcal.rotation_to_rodrigues(np.full((3, 3), np.inf)),
    lambda: camcal.euler_to_matrix([0, np.nan, 0]),
    lambda: camcal.matrix_to_euler(np.full((3, 3), np.nan)),
    lambda: camcal.nearest_rotation(np.full((3, 3), np.nan)),
    lambda: camcal.rotation_2d(np.inf),
])
def test_rotations_of_nan_are_refused(call):
    with pytest.raises(camcal.InvalidInputError, match="NaN or inf"):
        call()


def test_rotation_to_rodrigues_refuses_a_non_rotation():
    for M in (np.zeros((3, 3)), np.diag([1.0, 1.0, -1.0]), 2 * np.eye(3)):
        with pytest.raises(camcal.InvalidInputError, match="not a rotation.*nearest_rotation"):
            camcal.rotation_to_rodrigues(M)
    R = camcal.rodrigues([0.1, -0.2, 0.3])
    np.testing.assert_allclose(camcal.rotation_to_rodrigues(camcal.nearest_rotation(R + 1e-3)), [0.1, -0.2, 0.3],
                               atol=2e-3)


def test_opencv_point_shapes_are_taken(views):
    obj, img = views
    a = camcal.calibrate(obj, img, SIZE)
    b = camcal.calibrate([o.reshape(-1, 1, 3) for o in obj], [p.reshape(-1, 1, 2) for p in img], SIZE)
    np.testing.assert_array_equal(a.K, b.K)
    c = camcal.calibrate([o[None] for o in obj], [p[None] for p in img], SIZE)  # (1, n, 3): cv2.calibrateCamera's too
    np.testing.assert_array_equal(a.K, c.K)
    with pytest.raises(camcal.InvalidInputError, match=r"must have shape \(n, 3\), got \(3, 1, 1, 3\)"):
        camcal.calibrate([o[:3].reshape(3, 1, 1, 3) for o in obj], img, SIZE)
    bad = [o[:4].reshape(2, 2, 3) for o in obj]  # neither a list of points nor OpenCV's
    with pytest.raises(camcal.InvalidInputError, match=r"must have shape \(n, 3\), got \(2, 2, 3\)"):
        camcal.calibrate(bad, img, SIZE)
    uv = camcal.project_points(obj[0].reshape(-1, 1, 3), a.rvecs[0], a.tvecs[0], a.K, a.dist)
    np.testing.assert_allclose(uv, camcal.project_points(obj[0], a.rvecs[0], a.tvecs[0], a.K, a.dist))


def test_uncertainty_distance_nan_is_refused(views):
    obj, img = views
    cal = camcal.calibrate(obj, img, SIZE)
    with pytest.raises(camcal.InvalidInputError, match="distance is NaN"):
        cal.projection_uncertainty(grid=(4, 3), distance=float("nan"))
    np.testing.assert_array_equal(cal.projection_uncertainty(grid=(4, 3), distance=float("inf")),
                                  cal.projection_uncertainty(grid=(4, 3)))


@pytest.mark.parametrize("n", [1, 2, 3, 6, 7, 9, 13])
def test_pinhole_dist_of_an_ambiguous_length_is_refused(n):
    K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    for model in ("brown5", "radial3", None):
        with pytest.raises(camcal.InvalidInputError, match=rf"dist has {n} coefficients"):
            camcal.project_points([[0.0, 0.0, 1.0]], np.zeros(3), np.zeros(3), K, np.full(n, 0.01), model=model)
    # fisheye4's k1..k4 are unambiguous: a shorter vector is padded with zeros.
    short = camcal.project_points([[0.1, 0.0, 1.0]], np.zeros(3), np.zeros(3), K, [0.01], model="fisheye4")
    full = camcal.project_points([[0.1, 0.0, 1.0]], np.zeros(3), np.zeros(3), K, [0.01, 0, 0, 0], model="fisheye4")
    np.testing.assert_array_equal(short, full)


def test_a_calibration_stands_for_its_camera():
    # A fisheye4 result passed as K, dist without its model would be read as
    # brown5; passed as K it carries its model.
    data = camcal.synth.render_dataset(8, seed=3)
    found = [d for d in camcal.detect_chessboards(data["images"], (9, 6)) if d is not None]
    cal = camcal.calibrate([d.object_points(0.03) for d in found], [d.corners for d in found], (1280, 960),
                           model="fisheye4")
    obj = found[0].object_points(0.03)
    want = camcal.project_points(obj, cal.rvecs[0], cal.tvecs[0], cal.K, cal.dist, model="fisheye4")
    np.testing.assert_array_equal(camcal.project_points(obj, cal.rvecs[0], cal.tvecs[0], cal), want)
    px = found[0].corners
    np.testing.assert_array_equal(camcal.undistort_points(px, cal),
                                  camcal.undistort_points(px, cal.K, cal.dist, model="fisheye4"))
    np.testing.assert_array_equal(camcal.unproject_points(px, cal),
                                  camcal.unproject_points(px, cal.K, cal.dist, model="fisheye4"))
    with pytest.raises(camcal.InvalidInputError, match="K is a Calibration"):
        camcal.project_points(obj, cal.rvecs[0], cal.tvecs[0], cal, cal.dist)


def test_undistortion_takes_a_calibration():
    data = camcal.synth.render_dataset(8, seed=4)
    found = [d for d in camcal.detect_chessboards(data["images"], (9, 6)) if d is not None]
    cal = camcal.calibrate([d.object_points(0.03) for d in found], [d.corners for d in found], (1280, 960),
                           model="fisheye4")
    P = camcal.new_camera_matrix(cal, alpha=0.5)
    np.testing.assert_array_equal(P, camcal.new_camera_matrix(cal.K, cal.dist, (1280, 960), 0.5, model="fisheye4"))
    mu, mv = camcal.undistort_map(cal, new_K=P)
    ru, rv = camcal.undistort_map(cal.K, cal.dist, (1280, 960), model="fisheye4", new_K=P)
    np.testing.assert_array_equal(mu, ru)
    img = data["images"][0]
    np.testing.assert_array_equal(camcal.undistort_image(img, cal, new_K=P),
                                  camcal.undistort_image(img, cal.K, cal.dist, model="fisheye4", new_K=P))
    with pytest.raises(camcal.InvalidInputError, match="image_size is needed"):
        camcal.undistort_map(cal.K, cal.dist, model="fisheye4")


def test_double_sphere_alpha_outside_its_range_is_refused():
    K = np.array([[300.0, 0, 320], [0, 300, 240], [0, 0, 1]])
    with pytest.raises(camcal.InvalidInputError, match="alpha is 1.5; it lies in \\[0, 1\\]"):
        camcal.project_points([[0.0, 0.0, 1.0]], [0, 0, 0], [0, 0, 0], K, [0.1, 1.5], model="double_sphere")
    assert np.isfinite(camcal.project_points([[0.1, 0, 1.0]], [0, 0, 0], [0, 0, 0], K, [0.1, 1.0],
                                             model="double_sphere")).all()
    data = camcal.synth.correspondences(4)
    with pytest.raises(camcal.InvalidInputError, match="alpha lies in"):
        camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model="double_sphere",
                         fix={"alpha": 1.5})


def test_numeric_options_are_checked_not_turned_into_nan(views):
    # Found by a robustness review: these returned NaN or were ignored.
    obj, img = views
    cal = camcal.calibrate(obj, img, SIZE)
    for distance in (0, -1.0, float("nan"), "far"):
        with pytest.raises(camcal.InvalidInputError, match="distance"):
            camcal.compare(cal, cal, distance=distance)
    for kw, name in ((dict(view_fraction=0), "view_fraction"), (dict(view_fraction=2), "view_fraction"),
                     (dict(view_fraction=float("nan")), "view_fraction"), (dict(min_sigma=-1), "min_sigma"),
                     (dict(min_sigma=float("nan")), "min_sigma"), (dict(max_rounds=0), "max_rounds"),
                     (dict(max_iterations=0), "max_iterations")):
        with pytest.raises(camcal.InvalidInputError, match=name):
            camcal.reject_outliers(obj, img, SIZE, **kw)
    for call in (camcal.projection_uncertainty, camcal.capture_guidance):
        with pytest.raises(camcal.InvalidInputError, match="must be a Calibration"):
            call({"K": cal.K})


def test_counts_are_whole_numbers_and_bounded():
    K = camcal.synth.DEMO_CAMERA["K"]
    with pytest.raises(camcal.InvalidInputError, match="count must be between 0 and 1000000"):
        camcal.synth.random_poses((9, 6), 0.03, (1280, 960), K, None, 2**62)  # was a Rust panic
    with pytest.raises(camcal.InvalidInputError, match="whole number"):
        camcal.synth.random_poses((9, 6), 0.03, (1280, 960), K, None, 2.5)
    with pytest.raises(camcal.InvalidInputError, match="whole number"):
        camcal.synth.random_poses((9, 6), 0.03, (1280, 960), K, None, float("inf"))
    with pytest.raises(camcal.InvalidInputError, match="too large"):  # was an allocation abort
        camcal.synth.render_chessboard((100000, 100000), 0.03, (640, 480), K, None, [0, 0, 0], [0, 0, 1])


@pytest.mark.parametrize("call, match", [
    (lambda: camcal.matrix_to_euler(np.zeros((3, 3))), "R is not a rotation"),
    (lambda: camcal.matrix_to_euler(np.arange(9.0).reshape(3, 3)), "R is not a rotation"),
    (lambda: camcal.nearest_rotation(np.zeros((3, 3))), "rank below 2"),
    (lambda: camcal.image_plane_to_pixel([[1, 2]], (0, 0), (0, 0)), "pixel_pitch must be positive"),
    (lambda: camcal.pixel_to_image_plane([[1, 2]], (-0.005, 0.005), (0, 0)), "pixel_pitch must be positive"),
    (lambda: camcal.pixel_to_image_plane([[1, 2]], (float("nan"), 1), (0, 0)), "pixel_pitch"),
    (lambda: camcal.intrinsic_matrix(4.0, 0.005, (320, 240)), "pixel_pitch must be a pair"),
    (lambda: camcal.intrinsic_matrix(-4.0, (0.005, 0.005), (320, 240)), "focal_length"),
    (lambda: camcal.rectify_camera_matrix(np.full((3, 3), np.nan), None, (640, 480), 90), "K holds NaN"),
    (lambda: camcal.board_points((9, 6), "25mm"), "square must be a positive number"),
    (lambda: camcal.euler_to_matrix([0.1, 0.2, 0.3], None), "order must be a string"),
])
def test_geometry_helpers_refuse_what_they_cannot_answer(call, match):
    # Found by a robustness review: these returned angles of a non-rotation,
    # an arbitrary rotation, inf, NaN, or numpy's own error.
    with pytest.raises(camcal.InvalidInputError, match=match):
        call()


def test_detection_object_points_need_a_square():
    found = camcal.detect_chessboards(camcal.synth.render_dataset(3)["images"][:1], (9, 6))[0]
    for square in (0, float("nan"), "25mm"):
        with pytest.raises(camcal.InvalidInputError, match="square"):
            found.object_points(square)


def test_find_pattern_refuses_an_empty_image_as_detection_does():
    with pytest.raises(camcal.InvalidInputError, match="empty"):
        camcal.find_pattern([np.zeros((0, 0), np.uint8)])


def test_a_board_point_listed_twice_in_a_view_is_refused(views):
    # every point twice: the same fit, but standard deviations sqrt(2) too small
    obj, img = views
    twice_obj = [np.r_[o, o] for o in obj]
    twice_img = [np.r_[p, p] for p in img]
    with pytest.raises(camcal.InvalidInputError, match=r"object_points view 0 lists the point \(.*\) more than once"):
        camcal.calibrate(twice_obj, twice_img, SIZE)
    one = [o.copy() for o in obj]
    one[2][5] = one[2][7]
    with pytest.raises(camcal.InvalidInputError, match="view 2 lists the point"):
        camcal.calibrate(one, img, SIZE)


def test_complex_arrays_are_refused_not_cut_to_their_real_part():
    K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    with pytest.raises(camcal.InvalidInputError, match="object_points .* complex"):
        camcal.project_points(np.array([[0.1 + 1j, 0, 0]]), [0, 0, 0], [0, 0, 1.0], K)
    with pytest.raises(camcal.InvalidInputError, match="K .* complex"):
        camcal.project_camera_points([[0.1, 0, 1.0]], K + 0j)
    with pytest.raises(camcal.InvalidInputError, match="rvec .* complex"):
        camcal.rodrigues(np.array([0.1j, 0, 0]))
    assert camcal.project_points(np.array([[0.1 + 0j, 0, 0]]).real, [0, 0, 0], [0, 0, 1.0], K).shape == (1, 2)


def test_undistortion_checks_its_image_and_new_camera():
    data = camcal.synth.correspondences(6, noise=0.2)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    w, h = cal.image_size
    with pytest.raises(camcal.InvalidInputError, match=rf"image is {h}x{w} pixels, the calibration is for {w}x{h}"):
        camcal.undistort_image(np.zeros((w, h), np.uint8), cal)  # transposed
    assert camcal.undistort_image(np.zeros((h, w), np.uint8), cal).shape == (h, w)
    with pytest.raises(camcal.InvalidInputError, match="new_K holds NaN"):
        camcal.undistort_points([[100.0, 100.0]], cal, new_K=np.full((3, 3), np.nan))
    normalised = camcal.undistort_points([[100.0, 100.0]], cal, new_K=np.eye(3))
    np.testing.assert_allclose(normalised, camcal.unproject_points([[100.0, 100.0]], cal)[:, :2], rtol=1e-12)


@pytest.mark.parametrize("image", [None, "frame01.jpg", b"frame01.jpg"])
def test_a_path_for_an_image_says_how_to_read_it(image):
    with pytest.raises(camcal.InvalidInputError, match="must be an image array, got .* camcal.read_image"):
        camcal.detect_chessboard(image, (9, 6))


@pytest.mark.parametrize("call, match", [
    (lambda K, cal: camcal.project_points([[0, 0, 1.0]], [0, 0, 0], [0, 0, 0], K, "abc"), "dist must be a numeric"),
    (lambda K, cal: camcal.project_points([[0, 0, 1.0]], [0, 0, 0], [0, 0, 0], K, np.array([0.1, 0, 0, 0, 0], complex)),
     "dist .* complex"),
    (lambda K, cal: camcal.new_camera_matrix(K, [0.1, 0, 0, 0, 0], (640, 480), alpha=None), "alpha must be a number"),
    (lambda K, cal: camcal.rotation_2d("abc"), "theta must be an angle"),
    (lambda K, cal: camcal.physical_parameters(K, None), "pixel_width must be a positive number"),
    (lambda K, cal: cal.projection_uncertainty(grid=(100000, 100000)), "grid must be .* from 2 to 1000"),
    (lambda K, cal: cal.projection_uncertainty(grid="x"), "grid must be"),
    (lambda K, cal: camcal.compare(cal, cal, grid=(1, 2, 3)), "grid must be"),
    (lambda K, cal: camcal.board_points((2**31, 6)), "pattern 2147483648 x 6 is too large"),
    (lambda K, cal: camcal.detect_chessboard(np.zeros((99, 99), np.uint8), (10**30, 6)), "too large"),
    (lambda K, cal: camcal.calibrate(cal.object_points, cal.image_points, cal.image_size, max_iterations=1e30),
     "max_iterations must be between 1 and 1000000"),
    (lambda K, cal: camcal.calibrate(cal.object_points, cal.image_points, cal.image_size, max_iterations=True),
     "max_iterations must be an integer"),
    (lambda K, cal: camcal.reject_outliers(cal.object_points, cal.image_points, cal.image_size, alpha="x"),
     "alpha must be the false-alarm probability"),
    (lambda K, cal: camcal.reject_outliers(cal.object_points, cal.image_points, cal.image_size, k="x"),
     "k must be the threshold"),
    (lambda K, cal: camcal.detect_chessboard_files(None, (4, 6)), "paths must be a list of file names"),
    (lambda K, cal: camcal.calibrate([np.zeros((0, 3))] * 3, [np.zeros((0, 2))] * 3, (640, 480)),
     "image_points view 0 has no points"),
    (lambda K, cal: camcal.project_points([[0, 0, 0.0]], [0, 0, 0], [0, 0, 1], None), "K must be a 3 x 3 matrix, got None"),
    (lambda K, cal: camcal.convert_pixel_convention(None),
     "points must be a numeric array of pixels .*: None; pass numbers"),
    (lambda K, cal: camcal.calibrate([o * 1e30 for o in cal.object_points], cal.image_points, cal.image_size),
     "object_points reach .*e\\+29: give them in a unit"),  # was fx 837 for 1049, "converged"
    (lambda K, cal: camcal.convert_pixel_convention([[1.0, 2.0, 3.0]]), r"shape \(..., 2\), got shape \(1, 3\)"),
    # Found by a second hostile-input review: TypeError, ValueError or OverflowError from deep inside.
    (lambda K, cal: camcal.calibrate(cal.object_points, cal.image_points, cal.image_size, model=[]),
     r"unknown model \[\]"),
    (lambda K, cal: camcal.convert_pixel_convention([[1.0, 2.0]], source={}), r"unknown pixel convention \{\}"),
    (lambda K, cal: camcal.extrinsics_from_homography("abc", K), "homography must be a finite 3 x 3 array"),
    (lambda K, cal: camcal.board_points((9, 6), 10**400), "square must be a positive number, got 1000"),
    (lambda K, cal: camcal.board_points((9, 6), 1e308), "a 9x6 board of it reaches infinity"),
    (lambda K, cal: camcal.rotation_2d(10**400), "theta must be an angle"),
    (lambda K, cal: camcal.intrinsic_matrix(10**400, (0.005, 0.005), (320, 240)), "focal_length"),
    (lambda K, cal: camcal.synth.render_chessboard((9, 6), None, (640, 480), K, None, [0, 0, 0], [0, 0, 1]),
     "square must be a positive number, got None"),
    (lambda K, cal: camcal.synth.random_poses((9, 6), [], (640, 480), K, None, 3), "square must be a positive"),
    (lambda K, cal: camcal.synth.render_chessboard((9, 6), 0.03, (640, 480), K, None, [0, 0, 0], [0, np.nan, 1]),
     "tvec holds NaN or inf"),
    (lambda K, cal: camcal.synth.render_dataset(10**6), r"would take 1228.8 GB.*render at most 3255 per call"),
    (lambda K, cal: camcal.detect_chessboards(None, (9, 6)), "images must be a list of image arrays"),
    (lambda K, cal: camcal.find_pattern(5), "images must be a list of image arrays"),
    (lambda K, cal: camcal.detect_chessboard(np.zeros((1, 48, 64), np.uint8), (4, 3)),
     r"must be \(H, W\) or \(H, W, 3\), got shape \[1, 48, 64\]"),
    (lambda K, cal: camcal.read_image(""), "path is an empty file name"),
    (lambda K, cal: camcal.board.board_layout((9, 6), -3), "square_mm"),
    # Strings where a flag goes: "no" would be true.
    (lambda K, cal: camcal.calibrate(cal.object_points, cal.image_points, cal.image_size, estimate_skew="yes"),
     "estimate_skew must be True or False, got 'yes'"),
    (lambda K, cal: camcal.calibrate(cal.object_points, cal.image_points, cal.image_size, fix_aspect_ratio="1"),
     "fix_aspect_ratio must be True, False or a ratio"),
    (lambda K, cal: camcal.detect_chessboard(np.zeros((48, 64), np.uint8), (4, 3), allow_partial="no"),
     "allow_partial must be True or False"),
    (lambda K, cal: camcal.project_points([[0, 0, 0.0]], [0, 0, 0], [0, 0, 1], K, jacobian="no"), "jacobian must be"),
    (lambda K, cal: camcal.projection_uncertainty(cal, full="no"), "full must be True or False"),
    (lambda K, cal: cal.save("never-written.json", force="no"), "force must be True or False"),
    (lambda K, cal: camcal.calibrate(cal.object_points, cal.image_points, cal.image_size, fix={"fx": 10**400}),
     "fix: fx = 1000.* is not a number"),
    (lambda K, cal: camcal.projection_uncertainty(cal, distance=10**400), "distance must be a number"),
    (lambda K, cal: camcal.rectify_camera_matrix(K, None, (640, 480), 10**400), "fov_deg must be a number"),
    (lambda K, cal: camcal.board.board_layout((9, 6), 10**400), "square_mm=1000.* must be a finite length"),
    (lambda K, cal: camcal.board.board_layout((9, 6), 25, (10**400, 297)), "page=.* must be one of"),
    # Found by a fuzzing of the API: accepted and misread, or numpy's errors.
    (lambda K, cal: camcal.reject_outliers(cal.object_points, [cal.image_points[0].T] + cal.image_points[1:],
                                           cal.image_size), r"image_points\[0\] must have shape \(n, 2\), got \(2, 54\)"),
    (lambda K, cal: camcal.reject_outliers([cal.object_points[0].ravel()] + cal.object_points[1:], cal.image_points,
                                           cal.image_size), r"object_points\[0\] must have shape \(n, 3\)"),
    (lambda K, cal: camcal.reject_outliers(cal.object_points, [cal.image_points[0] + 5j] + cal.image_points[1:],
                                           cal.image_size), "complex numbers"),
    (lambda K, cal: camcal.reject_outliers(None, cal.image_points, cal.image_size), "object_points must be a list"),
    (lambda K, cal: camcal.cross_validate(None, cal.image_points, cal.image_size), "object_points must be a list"),
    (lambda K, cal: camcal.cross_validate(cal.object_points, [cal.image_points[0].T] + cal.image_points[1:],
                                          cal.image_size), r"image_points\[0\] must have shape"),
    (lambda K, cal: camcal.new_camera_matrix(K, None, (1e300, 1e300)), "at most 2147483647 pixels a side"),
    (lambda K, cal: camcal.undistort_map(K, None, (1e300, 480)), "at most 2147483647 pixels a side"),
    (lambda K, cal: camcal.undistort_map(K, None, (10**400, 480)), r"got \(a 401-digit number, 480\)"),
    (lambda K, cal: camcal.calibrate(cal.object_points, cal.image_points, (2**31, 480)), r"got \(2147483648, 480\)"),
    (lambda K, cal: camcal.closed_form_intrinsics([np.eye(3) + 1j] * 3, (640, 480)), "complex numbers"),
    (lambda K, cal: camcal.rodrigues([[0.1], 0.2, 0.3]), "rvec must be numeric"),
    (lambda K, cal: camcal.rodrigues(np.array([True, False, True])), "rvec must be numeric: booleans"),
    (lambda K, cal: camcal.detect_chessboard([[0, 0], [0]], (4, 6)), r"image must be an image array"),
    (lambda K, cal: camcal.projection_uncertainty(cal, "abc"), r"points must be a numeric array of shape \(n, 2\)"),
    (lambda K, cal: camcal.projection_uncertainty(cal, {"a": 1}), "points must be a numeric array"),
    (lambda K, cal: camcal.synth.correspondences(5, noise=None), "noise must be a pixel standard deviation"),
    (lambda K, cal: camcal.synth.correspondences(5, noise=[1, 2]), "noise must be a pixel standard deviation"),
    (lambda K, cal: camcal.io.write_png("never-written.png", None), "image must be an array of numbers"),
    (lambda K, cal: camcal.calibrate(cal.object_points, cal.image_points, cal.image_size, fix={"k1": True}),
     "fix: k1 = True is not a number"),
    (lambda K, cal: cal.save("never\0written.json"), "holds a NUL character"),
    (lambda K, cal: camcal.board.board_layout((9, 6), 1e-300), "under the 0.01 mm of a printer's dot"),
])
def test_arguments_of_the_wrong_kind_are_named(call, match):
    # Found by a hostile-input review: numpy's or Python's own errors
    # (ValueError, TypeError, OverflowError, MemoryError) from deep inside.
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    data = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    with pytest.raises(camcal.InvalidInputError, match=match):
        call(K, cal)


@pytest.mark.parametrize("call", [
    lambda: camcal.read_image(None),
    lambda: camcal.read_image_native(5),
    lambda: camcal.load(None),
    lambda: camcal.detect_chessboard_files([b"frame01.jpg"], (4, 6)),
    lambda: camcal.io.save(None, 3.5),
])
def test_a_file_name_that_is_not_a_path_is_named(call):
    with pytest.raises(camcal.io.PathTypeError, match="must be a file name"):
        call()


def test_options_calibrate_does_not_take_are_refused_before_the_work():
    d = camcal.synth.correspondences(8, noise=0.2)
    args = d["object_points"], d["image_points"], d["image_size"]
    for call in (camcal.cross_validate, camcal.reject_outliers, camcal.select_model):
        with pytest.raises(camcal.InvalidInputError, match=r"'modle' is not an option of camcal.calibrate \(did you "
                                                           r"mean 'model'\?\); its options: model, fix, "):
            call(*args, modle="brown5")
    with pytest.raises(camcal.InvalidInputError, match="select_model chooses the model: .* candidates="):
        camcal.select_model(*args, model="brown5")
    # the outlier loop's rounds and the solver's iterations are two options
    cal, report = camcal.reject_outliers(*args, max_rounds=1, max_iterations=3)
    assert report.iterations == 1 and cal.iterations <= 3


def test_a_calibration_and_opencv_layouts_are_taken_where_their_siblings_take_them():
    d = camcal.synth.correspondences(8, noise=0.2)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    np.testing.assert_array_equal(camcal.rectify_camera_matrix(cal, fov_deg=90),
                                  camcal.rectify_camera_matrix(cal.K, cal.dist, cal.image_size, 90.0))
    with pytest.raises(camcal.InvalidInputError, match="fov_deg is needed"):
        camcal.rectify_camera_matrix(cal)
    assert camcal.physical_parameters(cal, 0.0015) == camcal.physical_parameters(cal.K, 0.0015)
    r = np.array([0.1, -0.2, 0.3])
    np.testing.assert_array_equal(camcal.rodrigues(r.reshape(3, 1)), camcal.rodrigues(r))   # cv2's column


def test_common_layouts_of_boards_and_images_are_taken():
    d = camcal.synth.correspondences(8, noise=0.2)
    full = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    flat = camcal.calibrate([o[:, :2] for o in d["object_points"]], d["image_points"], d["image_size"])
    np.testing.assert_array_equal(flat.K, full.K)                     # (X, Y) is the board's Z = 0
    assert flat.object_points[0].shape == (54, 3)
    img = np.kron((np.indices((5, 6)).sum(0) % 2) * 200 + 30, np.ones((20, 20))).astype(np.uint8)
    a, b = camcal.detect_chessboard(img[:, :, None], (5, 4)), camcal.detect_chessboard(img, (5, 4))
    np.testing.assert_array_equal(a.corners, b.corners)               # (H, W, 1) is gray
    with pytest.raises(camcal.InvalidInputError, match=r"dtype float64; pass uint8 \(np.clip\(img \* 255"):
        camcal.detect_chessboard(img / 255.0, (5, 4))


def test_several_poses_where_one_is_taken_are_named_so():
    with pytest.raises(camcal.InvalidInputError, match=r"rvec must be one vector of 3 entries, got shape \(13, 3\) "
                                                       r"\(13 of them\): pass one at a time"):
        camcal.invert_pose(np.zeros((13, 3)), np.ones((13, 3)))
    r, t = camcal.invert_pose(np.zeros((3, 1)), np.ones((3, 1)))        # OpenCV's columns: one pose
    np.testing.assert_array_equal(t, -np.ones(3))


def test_a_calibration_with_a_positional_number_says_to_use_keywords():
    d = camcal.synth.correspondences(8, noise=0.2)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    for call in (lambda: camcal.new_camera_matrix(cal, 0.5), lambda: camcal.rectify_camera_matrix(cal, 120)):
        with pytest.raises(camcal.InvalidInputError, match=r"was read as dist: pass the other arguments by keyword"):
            call()


def test_flags_take_numpy_bools_and_ints(views, tmp_path):
    obj, img = views
    cal = camcal.calibrate(obj, img, SIZE, estimate_skew=np.False_, fix_aspect_ratio=np.bool_(False))
    tied = camcal.calibrate(obj, img, SIZE, fix_aspect_ratio=np.array(True))
    assert tied.K[0, 0] == tied.K[1, 1]
    for force in (np.True_, np.int64(1), 1, np.array(True)):
        cal.save(tmp_path / "again.json", force=force)
    with pytest.raises(camcal.InvalidInputError, match="force must be True or False, got None"):
        cal.save(tmp_path / "again.json", force=None)
    assert camcal.detect_chessboard(np.zeros((48, 64), np.uint8), (4, 3), allow_partial=np.int8(0)) is None


def test_one_view_is_refused_for_every_model_with_four_intrinsics_free():
    # The fisheye models fitted a focal length to one view by the shape of
    # the lens curve alone (fisheye4: 1485 +- 226 for 1050 on a noisy one).
    d = camcal.synth.correspondences(3, seed=2)
    for model in ("brown5", "fisheye4", "double_sphere"):
        with pytest.raises(camcal.DegenerateError, match=r"1 view\(s\) cannot determine the 4 free intrinsic"):
            camcal.calibrate(d["object_points"][:1], d["image_points"][:1], d["image_size"], model=model)
        camcal.calibrate(d["object_points"][:2], d["image_points"][:2], d["image_size"], model=model)
    held = camcal.calibrate(d["object_points"][:1], d["image_points"][:1], d["image_size"], model="fisheye4",
                            fix={"cx": 643.2, "cy": 477.9}, fix_aspect_ratio=True)  # one unknown: one view
    assert abs(held.K[0, 0] - 1050) < 30
    focal = camcal.calibrate(d["object_points"][:1], d["image_points"][:1], d["image_size"], model="fisheye4",
                             fix={"fx": 1050.0, "fy": 1047.5})  # cx, cy: two unknowns, one view
    assert abs(focal.K[0, 2] - 643.2) < 30 and abs(focal.K[1, 2] - 477.9) < 30
    with pytest.raises(camcal.DegenerateError, match=r"1 view\(s\) cannot determine the 3 free intrinsics"):
        camcal.calibrate(d["object_points"][:1], d["image_points"][:1], d["image_size"], model="fisheye4",
                         fix_aspect_ratio=True)
    with pytest.raises(camcal.DegenerateError, match=r"1 view\(s\) cannot determine the 3 free intrinsics"):
        camcal.calibrate(d["object_points"][:1], d["image_points"][:1], d["image_size"], model="fisheye4",
                         fix={"fx": 1050.0, "fy": 1047.5}, estimate_skew=True)  # cx, cy, skew: three


def test_a_failed_fit_names_the_lens_terms_held_away_from_zero(views):
    obj, img = views
    with pytest.raises(camcal.DegenerateError, match=r"or the values held \(k1 = 1e\+06\) do not fit this lens"):
        camcal.calibrate(obj, img, SIZE, model="brown5", fix={"k1": 1e6, "k3": 0.0})
    with pytest.raises(camcal.DegenerateError, match=r"need at least 2 views \(or hold more parameters fixed\)$"):
        camcal.calibrate(obj[:1], img[:1], SIZE, model="brown5", fix={"k1": -0.2})  # not the fit's failure


def test_absurd_cameras_and_distances_give_no_inf_or_nan(tmp_path):
    """A map of a camera beyond float32's range marks its pixels as without a
    source (not -inf); a distance beyond 1e100 is infinity (not NaN); a save
    whose name the file system refuses says so as an output error."""
    data = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    K = cal.K.copy()
    K[0, 0] = 1e300
    d = cal.dist.copy()
    d[0] = 1e300
    for k, dist in ((K, cal.dist), (cal.K, d)):
        u, v = camcal.undistort_map(k, dist, (64, 48))
        assert (u == -1).all() and (v == -1).all()
        u, _ = camcal.undistort_map(k, dist, (64, 48), invalid=np.nan)
        assert np.isnan(u).all()
    far = camcal.projection_uncertainty(cal, [[640.0, 480.0]], distance=1e200)
    np.testing.assert_array_equal(far, camcal.projection_uncertainty(cal, [[640.0, 480.0]], distance=None))
    with pytest.raises(camcal.io.OutputNotWritableError, match="File name too long"):
        cal.save(tmp_path / ("a" * 300 + ".json"))
    assert list(tmp_path.iterdir()) == []


def test_a_file_whose_views_disagree_is_refused_naming_the_view(tmp_path):
    import dataclasses
    import json

    data = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    good = json.loads(cal.save(tmp_path / "good.json").read_text())
    edits = {
        "a corner fewer": (lambda g: g["views"][0]["image_points"].pop(), "view 0 has 54 object_points, 53 image_points"),
        "iterations": (lambda g: g.update(iterations=-5), "iterations -5 is not a count"),
    }
    for name, (edit, said) in edits.items():
        g = json.loads(json.dumps(good))
        edit(g)
        (tmp_path / "bad.json").write_text(json.dumps(g))
        with pytest.raises(camcal.io.FormatError, match=said):
            camcal.load(tmp_path / "bad.json")
    big = json.loads(json.dumps(good))
    big["image_size"] = [10**400, 960]
    (tmp_path / "big.json").write_text(json.dumps(big))
    with pytest.raises(camcal.io.FormatError, match="big.json: not a valid camcal calibration file"):
        camcal.load(tmp_path / "big.json")
    # a hand-edited Calibration is refused by save, naming what disagrees, and nothing is written
    for bad, said in ((dataclasses.replace(cal, rvecs=cal.rvecs[:2]), "the views disagree in number: rvecs 2, "
                       "tvecs 6"), (dataclasses.replace(cal, std=None), "std is NoneType, not a dict"),
                      (dataclasses.replace(cal, residuals=None), "residuals is NoneType, not a list")):
        with pytest.raises(camcal.io.FormatError, match=said):
            bad.save(tmp_path / "edited.json")
        assert not (tmp_path / "edited.json").exists()


def test_a_model_chosen_without_cross_validation_says_why():
    """Not "too few views" for 10 views: the halves' own error (here an image
    size a thousand times the photo's, that the corners cover a speck of)."""
    data = camcal.synth.correspondences(10, noise=0.2)
    _, table = camcal.select_model(data["object_points"], data["image_points"], (10**6, 10**6),
                                   candidates=["none", "brown5"])
    chosen = next(r for r in table if r["chosen"])
    assert "too few views" not in chosen["note"]
    assert "(no cross-validation: image_points span only" in chosen["note"], chosen["note"]
    _, table = camcal.select_model(data["object_points"][:5], data["image_points"][:5], data["image_size"],
                                   candidates=["none", "brown5"])
    assert "(no cross-validation: too few views)" in next(r for r in table if r["chosen"])["note"]


def test_a_hand_edited_calibration_is_refused_by_what_judges_it():
    import dataclasses

    data = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    cut = dataclasses.replace(cal, rvecs=cal.rvecs[:2])
    for call in (lambda: cut.projection_uncertainty(), lambda: camcal.compare(cut, cal)):
        with pytest.raises(camcal.InvalidInputError, match="is not a consistent calibration: the views disagree "
                                                            "in number: rvecs 2, tvecs 6"):
            call()


def test_opencv_shaped_inputs():
    # np.array of cv2's per-view (N, 1, k) float32 arrays: (V, N, 1, k), taken as V views
    d = camcal.synth.correspondences(8, noise=0.1)
    obj = np.array(d["object_points"], np.float32)[:, :, None, :]
    img = np.array(d["image_points"], np.float32)[:, :, None, :]
    a = camcal.calibrate(obj, img, d["image_size"])
    b = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    np.testing.assert_allclose(a.K, b.K, rtol=1e-6)                # (float32 rounding of the inputs)
    # cv2's tuple of (3, 1) rvecs passed whole: told to pass one
    rvecs = tuple(np.zeros((3, 1)) for _ in range(5))
    with pytest.raises(camcal.InvalidInputError, match=r"rvec must be one vector of 3 entries, got shape \(5, 3, 1\) "
                                                       r"\(5 of them\): pass one at a time"):
        camcal.project_points(d["object_points"][0], rvecs, np.zeros(3), b.K)


def test_detections_passed_whole_are_named():
    img = np.kron((np.indices((5, 6)).sum(0) % 2) * 200 + 30, np.ones((20, 20))).astype(np.uint8)
    found = [camcal.detect_chessboard(np.pad(img, 20, constant_values=230), (5, 4))] * 3
    with pytest.raises(camcal.InvalidInputError, match=r"image_points\[0\] is a Detection: pass \[d.corners for d "
                                                       r"in found\] as image_points"):
        camcal.calibrate([d.object_points(1.0) for d in found], found, (160, 140))
