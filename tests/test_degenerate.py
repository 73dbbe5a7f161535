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
    img = _noisy(FACING, 0.2, 0)
    with pytest.raises(camcal.DegenerateError, match=r"no candidate model could be calibrated: none, radial3, brown5"):
        camcal.select_model([BOARD] * len(FACING), img, SIZE)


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
    (dict(fix={"fx": 800.0, "fy": 0.0}), "fy = 0.0 is not a focal length"),
    (dict(fix={"fx": -800.0}), "fx = -800.0 is not a focal length"),
    (dict(fix={"fx": 1e300, "fy": 1e-300}), "not a focal length"),
    (dict(fix={"fx": 1e8, "fy": 1e-2}), "fx/fy"),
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
