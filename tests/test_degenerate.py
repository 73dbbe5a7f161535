"""Views that do not determine the camera are an error for every model, and
views that do (however weakly) are calibrated, even where Zhang's closed
form fails on them."""

import numpy as np
import pytest

import camcal

K = np.array([[1000.0, 0, 640], [0, 1000, 480], [0, 0, 1]])
BOARD = camcal.board_points((9, 6), 0.03)
SIZE = (1280, 960)
MODELS = ("none", "brown5", "rational8", "thin_prism12", "fisheye4", "double_sphere")


def _noisy(poses, noise, seed):
    rng = np.random.default_rng(seed)
    return [camcal.project_points(BOARD, r, t, K) + rng.normal(0, noise, (len(BOARD), 2)) for r, t in poses]


FACING = [([0, 0, 0], [-0.1 + 0.01 * k, -0.08 + 0.005 * k, 0.5 + 0.05 * k]) for k in range(10)]
SAME_TILT = [([0.3, 0.0, 0.0], [-0.1 + 0.01 * k, -0.08, 0.5 + 0.05 * k]) for k in range(8)]
TURNED = [([0, 0, a], [-0.1, -0.08, z]) for a, z in ((0, 0.5), (0.5, 0.6), (1.0, 0.7), (-0.4, 0.55))]


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("poses", [FACING, SAME_TILT, TURNED], ids=["facing", "same_tilt", "turned_in_plane"])
def test_parallel_boards_are_an_error_for_every_model(model, poses):
    # Before: noisy parallel boards gave fx = 5809 (true 1000) "converged",
    # and every fisheye fit returned; the closed form only caught exact data.
    for seed in range(3):
        img = _noisy(poses, 0.2, seed)
        with pytest.raises(camcal.DegenerateError, match="parallel|do not determine"):
            camcal.calibrate([BOARD] * len(poses), img, SIZE, model=model)


def test_model_auto_fails_when_no_model_is_determined():
    img = _noisy(TURNED, 0.2, 0)
    with pytest.raises(camcal.DegenerateError, match=r"no candidate model could be calibrated: none \(and alike: radial3, brown5, "):
        camcal.select_model([BOARD] * len(TURNED), img, SIZE)


def test_the_error_says_what_is_free_and_what_to_do():
    d = camcal.synth.correspondences(3, max_tilt=5, noise=1.0, seed=0)
    with pytest.raises(camcal.DegenerateError) as info:
        camcal.calibrate(d["object_points"], d["image_points"], d["image_size"], model="brown5")
    msg = str(info.value)
    assert "the 3 views do not determine the intrinsics" in msg and "tilt the board" in msg
    assert "% of the focal length" in msg or "no bound" in msg


@pytest.mark.parametrize("model", ["radial3", "brown5"])
def test_weakly_tilted_sets_calibrate_where_the_closed_form_fails(model):
    # Boards tilted at most 10 degrees: with distortion and noise, B of the
    # closed form is not positive definite in most of these sets (they were
    # all a DegenerateError). The focal-length search starts them, and the
    # standard deviations of what is returned are honest.
    z, refused = [], 0
    for count in (4, 6, 10):
        for seed in range(6):
            d = camcal.synth.correspondences(count, max_tilt=10, noise=0.3, seed=seed)
            try:
                cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"], model=model)
            except camcal.DegenerateError:
                refused += 1
                continue
            z += [(cal.K[0, 0] - d["K"][0, 0]) / cal.std["fx"], (cal.K[1, 2] - d["K"][1, 2]) / cal.std["cy"]]
            assert max(cal.std[p] for p in ("fx", "fy", "cx", "cy")) <= 0.2 * cal.K[0, 0]
    assert len(z) >= 2 * 12 and refused <= 6
    assert np.max(np.abs(z)) < 4.0 and 0.4 < np.sqrt(np.mean(np.square(z))) < 1.6


@pytest.mark.parametrize("kw, match", [
    (dict(fix_aspect_ratio=1e200), "aspect ratio"),
    (dict(fix_aspect_ratio=0.0), "aspect ratio"),
    (dict(fix_aspect_ratio="yes"), "fix_aspect_ratio"),
    (dict(fix={"fx": 800.0, "fy": 0.0}), "fy = 0 px is not a focal length"),
    (dict(fix={"fx": -800.0}), "fx = -800 px is not a focal length"),
    (dict(fix={"fx": 1e300, "fy": 1e-300}), "not a focal length"),
    (dict(fix={"fx": 1e6, "fy": 20.0}), "fx/fy"),
    (dict(fix={"fy": 2000.0}, fix_aspect_ratio=900.0), r"fx \(the held fy times the held aspect ratio\) = 1800000 px"),
])
def test_held_values_a_camera_cannot_have_are_refused(kw, match):
    # Before: a held fx/fy of inf or NaN made the closed form's SVD loop for
    # ever (the GIL released, Ctrl-C ignored); fx = -800 was returned.
    d = camcal.synth.correspondences(5, noise=0.1)
    with pytest.raises(camcal.InvalidInputError, match=match):
        camcal.calibrate(d["object_points"], d["image_points"], d["image_size"], **kw)


@pytest.mark.parametrize("size", [(float("inf"), 960), (1280.7, 960), (1280, float("nan"))])
def test_image_sizes_are_whole_finite_pixels(size):
    d = camcal.synth.correspondences(5)
    with pytest.raises(camcal.InvalidInputError, match="image_size"):
        camcal.calibrate(d["object_points"], d["image_points"], size)
    with pytest.raises(camcal.InvalidInputError, match="image_size"):
        camcal.undistort_map(d["K"], d["dist"], size)


def test_what_the_checks_must_not_refuse():
    # Found by a review of the checks: each of these was refused by a first
    # version of them, and calibrates.
    rng = np.random.default_rng(1)
    board = camcal.board_points((9, 6), 0.03)
    # A telephoto lens (f = 20000 px on 640 x 480), boards tilted 30 degrees:
    # a nominal camera would shrink the tilts to 1.8 degrees.
    K = np.array([[20000.0, 0, 320], [0, 20000, 240], [0, 0, 1]])
    d = 20000 * 0.24 / 500
    poses = [(a := np.deg2rad(30) * np.array([np.cos(0.7 * k), np.sin(0.7 * k), 0]),
              -camcal.rodrigues(a) @ [0.12, 0.075, 0] + [0, 0, d]) for k in range(10)]
    img = [camcal.project_points(board, r, t, K) + rng.normal(0, 0.1, (54, 2)) for r, t in poses]
    cal = camcal.calibrate([board] * 10, img, (640, 480), model="none")
    assert abs(cal.K[0, 0] - 20000) < 4 * cal.std["fx"]
    # A 3-D rig seen twice with the same rotation: each view determines K.
    K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    b = camcal.board_points((8, 6), 0.03)
    rig = np.vstack([b, np.column_stack([b[:, 0], np.zeros(len(b)), b[:, 1] + 0.02])])
    img = [camcal.project_points(rig, [0.5, -0.4, 0.1], [-0.1 + 0.02 * k, -0.02, 0.7 + 0.05 * k], K)
           + rng.normal(0, 0.1, (len(rig), 2)) for k in range(2)]
    guess = np.array([[700.0, 0, 300], [0, 700, 250], [0, 0, 1]])
    cal = camcal.calibrate([rig] * 2, img, (640, 480), model="none", intrinsics_guess=guess)
    assert abs(cal.K[0, 0] - 800) < 4 * cal.std["fx"]
    # Parallel tilted boards with the principal point and aspect held: one
    # unknown, which one view's two constraints determine.
    img = [camcal.project_points(b, [0.5, 0, 0], [-0.1 + 0.02 * k, -0.08, 0.5 + 0.05 * k], K)
           + rng.normal(0, 0.1, (48, 2)) for k in range(3)]
    cal = camcal.calibrate([b] * 3, img, (640, 480), model="none", fix={"cx": 320, "cy": 240},
                           fix_aspect_ratio=True)
    assert abs(cal.K[0, 0] - 800) < 4 * cal.std["fx"]


def test_boards_facing_a_wide_angle_lens_are_refused_for_pinhole_models():
    # The closed form fails on these (B not positive definite); from the
    # focal-length search a pinhole model with radial terms mimicked the
    # tilts with its lens curve: fx 750-1300 (true 300) at 13-19 %.
    board = camcal.board_points((9, 6), 0.03)
    K = np.array([[300.0, 0, 640], [0, 300, 480], [0, 0, 1]])
    for seed in range(4):
        rng = np.random.default_rng(seed)
        img = []
        for x in (-0.5, -0.2, 0.1, 0.3):
            for y in (-0.35, -0.05, 0.2):
                t = [x + rng.uniform(-0.03, 0.03), y + rng.uniform(-0.03, 0.03), 0.35]
                p = camcal.project_points(board, [0, 0, 0], t, K, [0.05, -0.01, 0.002, 0.0], model="fisheye4")
                if (p > 0).all() and (p[:, 0] < 1280).all() and (p[:, 1] < 960).all():
                    img.append(p + rng.normal(0, 0.15, p.shape))
        for model in ("radial3", "brown5"):
            with pytest.raises(camcal.DegenerateError):
                camcal.calibrate([board] * len(img), img, SIZE, model=model)


@pytest.mark.parametrize("model", MODELS + ("auto",))
def test_shifted_copies_of_one_photo_are_an_error_for_every_model(shared_data, model):
    # Five copies of one Sony photo, shifted by a few pixels (a camera turned by a fraction of a degree): one
    # board pose. fisheye4 and double_sphere fitted them (fx 692 +- 4, the poses tilted 6.7 degrees apart by
    # the lens curve) and --model auto chose fisheye4.
    cv2 = pytest.importorskip("cv2")
    photo = cv2.imread(str(shared_data / "boofcv_sony_chess" / "frame10.jpg"), cv2.IMREAD_GRAYSCALE)
    shifts = [(0, 0), (4, 1), (-3, 2), (2, -4), (-1, -2)]
    images = [cv2.warpAffine(photo, np.float64([[1, 0, dx], [0, 1, dy]]), photo.shape[::-1]) for dx, dy in shifts]
    found = camcal.detect_chessboards(images, (4, 6))
    obj, img = [f.object_points(30.0) for f in found], [f.corners for f in found]
    with pytest.raises(camcal.DegenerateError, match="all parallel"):
        if model == "auto":
            camcal.select_model(obj, img, photo.shape[::-1])
        else:
            camcal.calibrate(obj, img, photo.shape[::-1], model=model)


def test_a_fisheye_model_on_a_3d_target_without_a_guess_says_what_it_needs():
    # (not "parallel boards": the homographies of a 3-D target mean nothing)
    X = np.random.default_rng(0).uniform(-0.1, 0.1, (40, 3))
    Kf = np.array([[500.0, 0, 640], [0, 500, 480], [0, 0, 1]])
    img = [camcal.project_points(X, [0.1 * k, 0.05, 0], [0, 0, 0.6], Kf, np.zeros(4), model="fisheye4")
           for k in range(4)]
    with pytest.raises(camcal.InvalidInputError, match="needs a planar target .* or pass an initial camera guess"):
        camcal.calibrate([X] * 4, img, SIZE, model="fisheye4")
