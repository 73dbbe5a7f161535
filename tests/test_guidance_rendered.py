"""Capture guidance on rendered images (detector in the loop): each warning
is triggered by a set built to trigger it (a good rendered set gives none:
tests/test_guidance.py)."""

import numpy as np
import pytest

import camcal

CAM = camcal.synth.DEMO_CAMERA
PATTERN, SQUARE = (9, 6), 0.03


def _calibrate(images):
    found = [d for d in camcal.detect_chessboards(images, PATTERN) if d is not None]
    assert len(found) == len(images)
    return camcal.calibrate([d.object_points(SQUARE) for d in found], [d.corners for d in found], CAM["image_size"])


def _codes(cal):
    return {w.code for w in camcal.capture_guidance(cal)}


def test_rendered_views_without_enough_tilt_are_flagged():
    data = camcal.synth.render_dataset(8, PATTERN, SQUARE, max_tilt=12.0, seed=3, blur=0.7, noise=1.0)
    assert "tilt" in _codes(_calibrate(data["images"]))


def test_rendered_views_in_the_centre_only_are_flagged_for_coverage():
    rng = np.random.default_rng(5)
    images = []
    centre = np.array([-(PATTERN[0] - 1) * SQUARE / 2, -(PATTERN[1] - 1) * SQUARE / 2, 0.0])
    for k in range(8):
        axis = rng.normal(size=2)
        axis /= np.linalg.norm(axis)
        rvec = np.r_[axis * np.radians(rng.uniform(25, 40)), rng.uniform(-0.3, 0.3)]
        R = camcal.rodrigues(rvec)
        tvec = np.array([0.0, 0.0, 1.1]) + R @ centre  # board centre on the optical axis, far away
        img, _ = camcal.synth.render_chessboard(PATTERN, SQUARE, CAM["image_size"], CAM["K"], CAM["dist"], rvec, tvec,
                                                blur=0.7, noise=1.0, seed=k)
        images.append(img)
    codes = _codes(_calibrate(images))
    assert "coverage" in codes, codes


def test_rendered_few_views_for_a_large_model_are_flagged():
    data = camcal.synth.render_dataset(4, PATTERN, SQUARE, seed=8, blur=0.7, noise=1.0)
    found = [d for d in camcal.detect_chessboards(data["images"], PATTERN) if d is not None]
    cal = camcal.calibrate([d.object_points(SQUARE) for d in found], [d.corners for d in found],
                           CAM["image_size"], model="rational8")
    codes = _codes(cal)
    assert "few_views" in codes, codes
    assert "undetermined" in codes or "correlated" in codes, codes


def test_double_sphere_at_xi_zero_points_to_the_unified_model(shared_data):
    files = sorted((shared_data / "gopro_wide").glob("*.jpg"))
    found = [d for d in camcal.detect_chessboard_files(files, (8, 6)) if d is not None]
    obj, img = [d.object_points(25.0) for d in found], [d.corners for d in found]
    cal = camcal.calibrate(obj, img, (1280, 960), model="double_sphere")
    w = {x.code: x.message for x in camcal.capture_guidance(cal, store=False)}
    assert abs(cal.dist[0]) < 1e-3 and "unified camera model" in w["undetermined"]
    # covered in the image, so the model, not the capture, is what the
    # finding is about; the outer field angles (61 of 75 degrees) are not
    assert "the corners reach 61 degrees" in w["field_angle"]
    assert w["next_views"] == "next views: put the board into the image corners, out to 75 degrees from the axis"
    held = camcal.calibrate(obj, img, (1280, 960), model="double_sphere", fix={"xi": 0.0})
    assert all(np.isfinite(v) for v in held.std.values())
    assert not any("unified" in x.message for x in camcal.capture_guidance(held, store=False))  # held: said
