"""Fisheye lenses through the whole pipeline: fisheye4 (Kannala-Brandt, cv::fisheye) and double_sphere.

Agreement with cv2.fisheye (projection, point and image undistortion), recovery of rendered cameras within
the statistical error, the real wide-angle sets, files (OpenCV fisheye YAML, ROS equidistant, camcal JSON),
the report and the command line.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import warnings

import numpy as np
import pytest
import yaml

import camcal
from camcal import io
from camcal.calibration import DIST_NAMES, Calibration
from camcal.cli import main
from conftest import synthetic_views

cv2 = pytest.importorskip("cv2")

# a GoPro-like fisheye4 camera (the gopro_wide calibration), and its parameters by name
K_GOPRO = np.array([[563.6, 0.0, 651.3], [0.0, 564.7, 499.2], [0.0, 0.0, 1.0]])
D_GOPRO = np.array([0.0713, -0.0186, 0.0187, -0.0063])

# rendered cameras: fisheye4 (about 140 degrees across the image corners) and a 194-degree double sphere
FE_SIZE = (960, 720)
FE_K = np.array([[300.0, 0.0, 482.5], [0.0, 301.0, 357.5], [0.0, 0.0, 1.0]])
FE_D = np.array([0.05, -0.01, 0.003, -0.0005])
DS_SIZE = (800, 800)
DS_K = np.array([[190.0, 0.0, 401.5], [0.0, 191.0, 398.0], [0.0, 0.0, 1.0]])
DS_D = np.array([-0.2, 0.59])
PATTERN, SQUARE = (9, 6), 0.03


def _rays(n, max_deg, seed=0):
    """Camera points at angles up to ``max_deg`` from the axis, at varied distances."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, math.radians(max_deg), n)
    ph = rng.uniform(0, 2 * math.pi, n)
    r = rng.uniform(0.5, 3.0, n)
    return np.c_[np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)] * r[:, None], th


def _theta_d(th, d):
    t2 = th * th
    return th * (1 + t2 * (d[0] + t2 * (d[1] + t2 * (d[2] + t2 * d[3]))))


# --------------------------------------------------------------------------
# agreement with cv2.fisheye
# --------------------------------------------------------------------------

@pytest.mark.parametrize("skew", [0.0, 0.8])
def test_projection_matches_cv2_fisheye(skew):
    X, _ = _rays(3000, 89.5)
    rvec, tvec = np.array([0.1, -0.2, 0.05]), np.array([0.02, -0.01, 0.03])
    R = cv2.Rodrigues(rvec)[0]
    board = (X - tvec) @ R  # R board + t = X
    K = K_GOPRO.copy()
    K[0, 1] = skew
    ours = camcal.project_points(board, rvec, tvec, K, D_GOPRO, model="fisheye4")
    theirs, _ = cv2.fisheye.projectPoints(board.reshape(-1, 1, 3), rvec, tvec, K, D_GOPRO, alpha=skew / K[0, 0])
    np.testing.assert_allclose(ours, theirs.reshape(-1, 2), rtol=0, atol=1e-9)


def test_undistort_points_matches_cv2_fisheye():
    # cv2.fisheye.undistortPoints ignores the skew and clamps theta_d to pi/2: compare with skew 0, where
    # theta_d < pi/2 (here up to about 81 degrees)
    X, th = _rays(3000, 89.0, seed=1)
    keep = _theta_d(th, D_GOPRO) < math.pi / 2 - 1e-6
    X = X[keep]
    uv = camcal.project_points(X, [0, 0, 0], [0, 0, 0], K_GOPRO, D_GOPRO, model="fisheye4")
    theirs = cv2.fisheye.undistortPoints(uv.reshape(-1, 1, 2), K_GOPRO, D_GOPRO).reshape(-1, 2)
    rays = camcal.unproject_points(uv, K_GOPRO, D_GOPRO, model="fisheye4")
    ours = rays[:, :2] / rays[:, 2:]
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours, X[:, :2] / X[:, 2:], rtol=0, atol=1e-9)
    unit = camcal.unproject_points(uv, K_GOPRO, D_GOPRO, model="fisheye4", normalize=True)
    np.testing.assert_allclose(unit, X / np.linalg.norm(X, axis=1, keepdims=True), rtol=0, atol=1e-12)


def ds_project(X, K, xi, alpha):
    """Usenko, Demmel and Cremers (3DV 2018), eq. 40-45, written out here."""
    d1 = np.linalg.norm(X, axis=1)
    w = xi * d1 + X[:, 2]
    d2 = np.sqrt(X[:, 0] ** 2 + X[:, 1] ** 2 + w ** 2)
    den = alpha * d2 + (1 - alpha) * w
    x, y = X[:, 0] / den, X[:, 1] / den
    return np.c_[K[0, 0] * x + K[0, 1] * y + K[0, 2], K[1, 1] * y + K[1, 2]]


def ds_unproject(uv, K, xi, alpha):
    """The paper's closed-form unprojection (eq. 47-50), unit rays."""
    y = (uv[:, 1] - K[1, 2]) / K[1, 1]
    x = (uv[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    r2 = x * x + y * y
    mz = (1 - alpha ** 2 * r2) / (alpha * np.sqrt(1 - (2 * alpha - 1) * r2) + 1 - alpha)
    f = (mz * xi + np.sqrt(mz ** 2 + (1 - xi ** 2) * r2)) / (mz ** 2 + r2)
    P = f[:, None] * np.c_[x, y, mz] - [0.0, 0.0, xi]
    return P / np.linalg.norm(P, axis=1, keepdims=True)


def _ds_limit(xi, alpha):
    """The paper's valid region z > -w2 |P|, as the largest angle from the axis."""
    w1 = alpha / (1 - alpha) if alpha <= 0.5 else (1 - alpha) / alpha
    return math.acos(-(w1 + xi) / math.sqrt(2 * w1 * xi + xi * xi + 1))


@pytest.mark.parametrize("xi, alpha", [(-0.2, 0.59), (0.3, 0.6), (0.5, 0.8), (0.1, 0.4)])
def test_double_sphere_is_the_paper_s_projection_and_unprojection(xi, alpha):
    K = DS_K.copy()
    K[0, 1] = 0.7
    X, _ = _rays(3000, math.degrees(_ds_limit(xi, alpha)) - 0.5, seed=2)
    uv = camcal.project_camera_points(X, K, [xi, alpha], model="double_sphere")
    np.testing.assert_allclose(uv, ds_project(X, K, xi, alpha), rtol=1e-12, atol=1e-9)
    rays = camcal.unproject_points(uv, K, [xi, alpha], model="double_sphere", normalize=True)
    np.testing.assert_allclose(rays, ds_unproject(uv, K, xi, alpha), atol=1e-12)
    np.testing.assert_allclose(rays, X / np.linalg.norm(X, axis=1, keepdims=True), atol=1e-9)


@pytest.mark.parametrize("xi, alpha", [(0.0, 0.6), (0.0, 0.8), (0.0, 0.4), (-0.2, 0.59), (0.3, 0.6), (0.1, 0.4)])
def test_double_sphere_valid_region_ends_at_or_before_the_fold(xi, alpha):
    """Beyond the paper's limit angle the projection is refused (NaN); up to
    it, the image radius grows with the angle (one pixel per ray), and with
    xi = 0 the limit is exactly where it stops growing (alpha > 1/2: dr/dtheta
    = 0 at cos theta = -(1 - alpha)/alpha) or the denominator vanishes
    (alpha <= 1/2: cos theta = -alpha/(1 - alpha)). For xi != 0 the paper's
    region is smaller than that, by 0.3-2.4 degrees here."""
    limit = _ds_limit(xi, alpha)
    th = np.linspace(0.0, math.pi, 200001)
    X = np.c_[np.sin(th), np.zeros_like(th), np.cos(th)]
    uv = camcal.project_camera_points(X, DS_K, [xi, alpha], model="double_sphere")
    inside = th < limit - 1e-9
    assert np.isfinite(uv[inside]).all() and np.isnan(uv[th > limit + 1e-9]).all()
    assert (np.diff(uv[inside, 0]) > 0).all()
    w = xi + np.cos(th)
    den = alpha * np.sqrt(np.sin(th) ** 2 + w ** 2) + (1 - alpha) * w
    with np.errstate(divide="ignore"):
        r = np.sin(th) / den
    grows = (np.diff(r) > 0) & (den[1:] > 0)
    fold = th[np.argmin(grows)]                 # the first angle where r stops growing
    if xi == 0.0:
        want = math.acos(-(1 - alpha) / alpha) if alpha > 0.5 else math.acos(-alpha / (1 - alpha))
        assert abs(limit - want) < 1e-12 and abs(fold - limit) < 2e-4
    else:
        assert 0 < fold - limit < math.radians(3)


def _scene(w, h, sharp=False):
    rng = np.random.default_rng(0)
    img = rng.uniform(0, 255, (h // 8, w // 8)).astype(np.float32)
    img = cv2.resize(img, (w, h), interpolation=cv2.INTER_NEAREST if sharp else cv2.INTER_CUBIC)
    if not sharp:
        img = cv2.GaussianBlur(img, (0, 0), 2.0)
    return np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("view", ["fov100", "fov150", "alpha0", "alpha1"])
def test_undistort_image_matches_cv2_fisheye(view, shared_data_or_none):
    w, h = 1280, 960
    if view.startswith("fov"):
        P = camcal.rectify_camera_matrix(K_GOPRO, D_GOPRO, (w, h), float(view[3:]), model="fisheye4")
    else:
        P = camcal.new_camera_matrix(K_GOPRO, D_GOPRO, (w, h), float(view[5:]), model="fisheye4")
    # the maps: the same float32 numbers as OpenCV's
    mu, mv = camcal.undistort_map(K_GOPRO, D_GOPRO, (w, h), model="fisheye4", new_K=P)
    fu, fv = cv2.fisheye.initUndistortRectifyMap(K_GOPRO, D_GOPRO, np.eye(3), P, (w, h), cv2.CV_32FC1)
    inside = (fu >= 1) & (fu <= w - 2) & (fv >= 1) & (fv <= h - 2)
    assert inside.mean() > 0.2
    np.testing.assert_allclose(mu[inside], fu[inside], rtol=0, atol=1e-3)
    np.testing.assert_allclose(mv[inside], fv[inside], rtol=0, atol=1e-3)
    # the images: OpenCV's 1/32-pixel fixed-point bilinear remap is the CV_16SC2 map path (what
    # cv2.fisheye.undistortImage uses; OpenCV 5's remap of float maps interpolates in floating point)
    m1, m2 = cv2.fisheye.initUndistortRectifyMap(K_GOPRO, D_GOPRO, np.eye(3), P, (w, h), cv2.CV_16SC2)
    images = [_scene(w, h), _scene(w, h, sharp=True)]
    if shared_data_or_none is not None:
        images.append(camcal.read_image(str(shared_data_or_none / "gopro_wide" / "GOPR0032.jpg")))
    inner = np.zeros((h, w), bool)
    inner[10:-10, 10:-10] = True
    sel = inner & inside
    for img in images:
        ours = camcal.undistort_image(img, K_GOPRO, D_GOPRO, model="fisheye4", new_K=P).astype(float)
        theirs = cv2.remap(img, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT).astype(float)
        rms = math.sqrt(np.mean((ours[sel] - theirs[sel]) ** 2))
        assert rms <= 0.05, (view, rms)


@pytest.fixture
def shared_data_or_none():
    from conftest import SHARED

    return SHARED if SHARED.is_dir() else None


def test_rectify_camera_matrix():
    P = camcal.rectify_camera_matrix(K_GOPRO, D_GOPRO, (1280, 960), 90.0, model="fisheye4")
    np.testing.assert_allclose(P, [[640.0, 0, 639.5], [0, 640.0, 479.5], [0, 0, 1]], atol=1e-12)
    P = camcal.rectify_camera_matrix(DS_K, DS_D, DS_SIZE, 120.0, model="double_sphere")
    assert P[0, 0] == pytest.approx(400 / math.tan(math.radians(60)))
    for bad in (0.0, 180.0, -5.0, float("nan")):
        with pytest.raises(camcal.InvalidInputError, match="fov"):
            camcal.rectify_camera_matrix(K_GOPRO, D_GOPRO, (1280, 960), bad, model="fisheye4")
    # the view through a 100-degree pinhole: the centre ray lands at the centre, a 50-degree ray on the edge
    mu, mv = camcal.undistort_map(DS_K, DS_D, DS_SIZE, model="double_sphere",
                                  new_K=camcal.rectify_camera_matrix(DS_K, DS_D, DS_SIZE, 100.0,
                                                                     model="double_sphere"))
    ray = camcal.unproject_points(np.c_[mu[399, 799], mv[399, 799]], DS_K, DS_D, model="double_sphere", normalize=True)
    assert math.degrees(math.atan2(ray[0, 0], ray[0, 2])) == pytest.approx(50.0, abs=0.1)


def test_alpha_beyond_180_degrees_says_use_fov():
    with pytest.raises(camcal.DegenerateError, match="rectify_camera_matrix"):
        camcal.new_camera_matrix(DS_K, DS_D, DS_SIZE, 0.0, model="double_sphere")
    # where the undistorted border is finite, alpha works for fisheye models
    P0 = camcal.new_camera_matrix(K_GOPRO, D_GOPRO, (1280, 960), 0.0, model="fisheye4")
    P1 = camcal.new_camera_matrix(K_GOPRO, D_GOPRO, (1280, 960), 1.0, model="fisheye4")
    assert P1[0, 0] < P0[0, 0] < K_GOPRO[0, 0]
    # a lens that sees 90 degrees inside the image but not at the middle of its edges: alpha 0 exists, no other
    K = np.array([[450.0, 0, 639.5], [0, 450, 479.5], [0, 0, 1]])
    assert camcal.new_camera_matrix(K, np.zeros(4), (1280, 960), 0.0, model="fisheye4")[0, 0] > 0
    with pytest.raises(camcal.DegenerateError, match=r"so only alpha = 0 \(the largest view without black borders\) "
                                                     r"is defined for it, not alpha = 0.1, .*--fov DEG"):
        camcal.new_camera_matrix(K, np.zeros(4), (1280, 960), 0.1, model="fisheye4")
    with pytest.raises(camcal.DegenerateError, match="so alpha is not defined for it"):
        camcal.new_camera_matrix(DS_K, DS_D, DS_SIZE, 0.5, model="double_sphere")


# --------------------------------------------------------------------------
# rendered boards with known parameters: recovered within the statistical error
# --------------------------------------------------------------------------

def _facing_pose(theta_deg, phi_deg, distance, spin_deg=0.0):
    """A board facing the camera, its centre on the ray at ``theta_deg`` from the axis."""
    th, ph, s = np.radians([theta_deg, phi_deg, spin_deg])
    d = np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])
    r1 = np.cross([0.0, 0.0, 1.0] if abs(d[2]) < 0.9 else [1.0, 0.0, 0.0], d)
    r1 /= np.linalg.norm(r1)
    r2 = np.cross(d, r1)
    r1, r2 = np.cos(s) * r1 + np.sin(s) * r2, -np.sin(s) * r1 + np.cos(s) * r2
    R = np.c_[r1, r2, d]
    centre = np.array([(PATTERN[0] - 1) * SQUARE / 2, (PATTERN[1] - 1) * SQUARE / 2, 0.0])
    return np.ravel(camcal.rotation_to_rodrigues(R)), distance * d - R @ centre


def _render(model, size, K, dist, count, distance, seed, extra=()):
    rvecs, tvecs = camcal.synth.random_poses(PATTERN, SQUARE, size, K, dist, count, model=model, max_tilt=50.0,
                                             distance=distance, seed=seed)
    poses = list(zip(rvecs, tvecs)) + [_facing_pose(*e) for e in extra]
    views = []
    for i, (r, t) in enumerate(poses):
        image, corners = camcal.synth.render_chessboard(PATTERN, SQUARE, size, K, dist, r, t, model=model,
                                                        blur=0.7, noise=1.5, seed=seed * 1000 + i)
        views.append((image, corners))
    return views


@pytest.fixture(scope="module")
def fisheye4_views():
    return _render("fisheye4", FE_SIZE, FE_K, FE_D, 12, (0.2, 0.5), 3)


@pytest.fixture(scope="module")
def double_sphere_views():
    # random poses plus boards facing the camera at 88-95 degrees from the axis (corners up to 118)
    return _render("double_sphere", DS_SIZE, DS_K, DS_D, 12, (0.22, 0.5), 5,
                   extra=[(95, 225, 0.32, 225), (95, 315, 0.32, 315), (88, 315, 0.3, 0)])


def _recover(views, model, size, K, dist, min_views):
    found = camcal.detect_chessboards([im for im, _ in views], PATTERN)
    used = [(f, c) for f, (_, c) in zip(found, views) if f is not None]
    assert len(used) >= min_views
    for f, truth in used:  # the detector is right where it reports a board
        assert np.abs(f.corners - truth).max() < 0.25
    cal = camcal.calibrate([f.object_points(SQUARE) for f, _ in used], [f.corners for f, _ in used], size,
                           model=model)
    true = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], **dict(zip(DIST_NAMES[model], dist))}
    values = cal.parameters()
    z = {name: (values[name] - v) / cal.std[name] for name, v in true.items()}
    assert set(cal.std) >= set(true)
    assert all(abs(v) < 4 for v in z.values()), z
    assert cal.rms < 0.05  # rendered corners are detected to a few hundredths of a pixel
    rays = np.concatenate([camcal.unproject_points(c, K, dist, model=model, normalize=True) for _, c in used])
    return cal, z, float(np.degrees(np.arccos(rays[:, 2].min())))


def test_rendered_fisheye4_is_recovered(fisheye4_views):
    cal, z, widest = _recover(fisheye4_views, "fisheye4", FE_SIZE, FE_K, FE_D, 9)
    assert widest > 65


def test_rendered_double_sphere_beyond_180_degrees_is_recovered(double_sphere_views):
    cal, z, widest = _recover(double_sphere_views, "double_sphere", DS_SIZE, DS_K, DS_D, 11)
    assert widest > 110  # corners well behind the image plane: a field of view beyond 180 degrees


# --------------------------------------------------------------------------
# real wide-angle sets
# --------------------------------------------------------------------------

def _real_set(folder, pattern):
    files = sorted(folder.glob("*.jpg"))
    images = [camcal.read_image(str(f)) for f in files]
    found = [f for f in camcal.detect_chessboards(images, pattern) if f is not None]
    size = (images[0].shape[1], images[0].shape[0])
    return found, size


def _cv2_fisheye(found, size, square=1.0):
    obj = [f.object_points(square).reshape(-1, 1, 3) for f in found]
    img = [np.asarray(f.corners, float).reshape(-1, 1, 2) for f in found]
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    rms, K, D, _, _ = cv2.fisheye.calibrate(obj, img, size, None, None, flags=flags,
                                            criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12))
    return rms, K, D.ravel()


def test_gopro_wide_fisheye4(shared_data):
    # OpenCV's fisheye model reaches 0.42 px here with OpenCV's own corners; camcal's corners + fisheye4
    # reach the same (0.422 px), and cv2.fisheye.calibrate on camcal's corners finds the same optimum
    found, size = _real_set(shared_data / "gopro_wide", (8, 6))
    assert len(found) >= 34
    cal = camcal.calibrate([f.object_points(1.0) for f in found], [f.corners for f in found], size,
                           model="fisheye4")
    assert 0.38 < cal.rms < 0.46, cal.rms
    rms, K, D = _cv2_fisheye(found, size)
    assert cal.rms <= rms + 1e-4
    np.testing.assert_allclose(cal.K, K, atol=0.05)
    np.testing.assert_allclose(cal.dist, D, atol=2e-4)
    assert all(math.isfinite(cal.std[n]) for n in ("fx", "k1", "k2", "k3", "k4"))


def test_wide_11x8_fisheye4(shared_data):
    found, size = _real_set(shared_data / "wide_11x8", (11, 8))
    assert len(found) >= 18
    cal = camcal.calibrate([f.object_points(1.0) for f in found], [f.corners for f in found], size,
                           model="fisheye4")
    assert cal.rms < 0.1, cal.rms  # OpenCV: 0.12 px with its own corners (fisheye), 0.092 px (brown5)
    rms, K, D = _cv2_fisheye(found, size)
    assert cal.rms <= rms + 1e-4
    np.testing.assert_allclose(cal.K, K, atol=0.05)
    assert cal.fx == pytest.approx(715.8, abs=3)


# --------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def fisheye4_calibration():
    obj, img, _ = synthetic_views(K_GOPRO, D_GOPRO, "fisheye4", n_views=8, noise=0.2, seed=2, spread=1.0)
    cal = camcal.calibrate(obj, img, (1280, 960), model="fisheye4")
    cal.meta.update(pattern=[9, 6], square=0.03, unit="m", files=[f"v{i}.png" for i in range(8)])
    return cal


@pytest.fixture(scope="module")
def double_sphere_calibration():
    obj, img, _ = synthetic_views(DS_K, DS_D, "double_sphere", n_views=10, noise=0.05, seed=1, spread=0.6)
    return camcal.calibrate(obj, img, DS_SIZE, model="double_sphere")


def test_json_round_trip_is_exact(tmp_path, fisheye4_calibration, double_sphere_calibration):
    from test_io import assert_same

    for cal in (fisheye4_calibration, double_sphere_calibration):
        path = io.save(cal, tmp_path / f"{cal.model}.json")
        back = io.load(path)
        assert_same(cal, back)
        doc = json.loads(path.read_text())
        names = ("fx", "fy", "cx", "cy", "skew") + DIST_NAMES[cal.model]
        assert list(doc["parameters"]) == list(names)
        assert [doc["parameters"][n] for n in DIST_NAMES[cal.model]] == list(cal.dist)


def test_opencv_fisheye_yaml(tmp_path, fisheye4_calibration):
    cal = fisheye4_calibration
    path = io.save(cal, tmp_path / "camera.yaml")
    text = path.read_text()
    assert 'distortion_model: "fisheye"' in text
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.getNode("distortion_model").string() == "fisheye"
    D = fs.getNode("distortion_coefficients").mat()
    assert D.shape == (4, 1)
    np.testing.assert_array_equal(D.ravel(), cal.dist)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), cal.K)
    fs.release()
    back = io.load(path)
    assert back.model == "fisheye4"
    np.testing.assert_array_equal(back.K, cal.K)
    np.testing.assert_array_equal(back.dist, cal.dist)
    np.testing.assert_array_equal(back.rvecs, cal.rvecs)
    # and through ROS and back to JSON
    ros = io.convert(path, tmp_path / "camera_ros.yaml")
    assert "distortion_model: equidistant" in ros.read_text()
    again = io.load(io.convert(ros, tmp_path / "again.json"))
    assert again.model == "fisheye4"
    np.testing.assert_array_equal(again.dist, cal.dist)
    np.testing.assert_array_equal(again.K, cal.K)


def _cv_write(path, D, *, model=None, fisheye_model=None):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if fisheye_model is not None:  # as OpenCV's camera_calibration sample writes it
        fs.write("fisheye_model", int(fisheye_model))
    fs.write("image_width", 1280)
    fs.write("image_height", 960)
    fs.write("camera_matrix", K_GOPRO)
    fs.write("distortion_coefficients", np.asarray(D, float).reshape(-1, 1))
    if model is not None:
        fs.write("distortion_model", model)
    fs.release()


def test_reads_files_written_by_cv2_filestorage(tmp_path, capsys):
    _cv_write(tmp_path / "camera.yaml", D_GOPRO, model="fisheye")
    c = io.load(tmp_path / "camera.yaml")
    assert c.model == "fisheye4"
    np.testing.assert_array_equal(c.dist, D_GOPRO)
    np.testing.assert_array_equal(c.K, K_GOPRO)
    _cv_write(tmp_path / "gopro_fisheye.yaml", D_GOPRO)  # no key: the file name says fisheye
    assert io.load(tmp_path / "gopro_fisheye.yaml").model == "fisheye4"
    _cv_write(tmp_path / "plain.yaml", D_GOPRO)  # no hint: OpenCV's pinhole (k1, k2, p1, p2), with a warning
    with pytest.warns(io.FormatWarning, match="plain.yaml: 4 distortion coefficients read as OpenCV's pinhole"):
        c = io.load(tmp_path / "plain.yaml")
    assert c.model == "brown5" and any("distortion_model: fisheye" in w for w in c.meta["warnings"])
    _cv_write(tmp_path / "sample.yaml", D_GOPRO, fisheye_model=1)
    assert io.load(tmp_path / "sample.yaml").model == "fisheye4"
    _cv_write(tmp_path / "sample_pinhole.yaml", D_GOPRO, fisheye_model=0)  # the pinhole, said: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert io.load(tmp_path / "sample_pinhole.yaml").model == "brown5"
        five = tmp_path / "radial3.yaml"  # camcal's own file with the sample's key added
        data = camcal.synth.correspondences(8)
        camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model="radial3").save(five)
        five.write_text(five.read_text() + "fisheye_model: 0\n")
        assert io.load(five).model == "radial3"
    _cv_write(tmp_path / "both.yaml", D_GOPRO, model="fisheye", fisheye_model=0)
    with pytest.raises(io.FormatError, match="fisheye_model 0"):
        io.load(tmp_path / "both.yaml")
    assert main(["convert", str(tmp_path / "plain.yaml"), str(tmp_path / "plain.json")]) == 0
    assert "warning: plain.yaml: 4 distortion coefficients read as OpenCV's pinhole" in capsys.readouterr().err
    _cv_write(tmp_path / "odd.yaml", D_GOPRO, model="kannala_brandt")
    assert io.load(tmp_path / "odd.yaml").model == "fisheye4"
    path = tmp_path / "contradiction.yaml"
    path.write_text(path.parent.joinpath("camera.yaml").read_text() + 'camcal_model: "brown5"\n')
    with pytest.raises(io.FormatError, match="the model fields disagree"):
        io.load(path)
    _cv_write(tmp_path / "unknown.yaml", D_GOPRO, model="scaramuzza")
    with pytest.raises(io.FormatError, match="scaramuzza"):
        io.load(tmp_path / "unknown.yaml")


def test_ros_equidistant_file(tmp_path):
    path = tmp_path / "cam_ros.yaml"
    path.write_text("image_width: 1280\nimage_height: 960\ncamera_name: gopro\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
                    f"  data: {K_GOPRO.ravel().tolist()}\ndistortion_model: equidistant\n"
                    f"distortion_coefficients:\n  rows: 1\n  cols: 4\n  data: {D_GOPRO.tolist()}\n")
    c = io.load(path)
    assert c.model == "fisheye4"
    np.testing.assert_array_equal(c.dist, D_GOPRO)
    path.write_text(path.read_text().replace("equidistant", "kannala_brandt"))  # the other names, as in OpenCV files
    assert io.load(path).model == "fisheye4"
    path.write_text(path.read_text().replace("kannala_brandt", "scaramuzza"))
    with pytest.raises(io.FormatError, match="'scaramuzza' is not one camcal reads"):
        io.load(path)


def test_double_sphere_is_camcal_json_only(tmp_path, double_sphere_calibration):
    for name in ("camera.yaml", "camera_ros.yaml"):
        with pytest.raises(io.FormatError, match="double_sphere.*json"):
            io.save(double_sphere_calibration, tmp_path / name)
        assert not (tmp_path / name).exists()


# --------------------------------------------------------------------------
# the report
# --------------------------------------------------------------------------

def test_report_fisheye_models(tmp_path, fisheye4_calibration, double_sphere_calibration):
    pytest.importorskip("matplotlib")
    from camcal import report

    bare = io.load(io.save(double_sphere_calibration, tmp_path / "bare.json"))
    bare.rvecs, bare.residuals, bare.image_points = np.zeros((0, 3)), [], []  # only the camera model
    quick = [s for s in report.SECTIONS if s.id in ("summary", "parameters", "distortion", "poses")]
    for cal, sections in ((fisheye4_calibration, None), (double_sphere_calibration, None), (bare, quick)):
        text = report.render_report(cal, sections=sections)
        section = text.split('<section id="distortion">')[1].split("</section>")[0]
        assert "data:image/png;base64," in section and "equidistant" in section
        params = text.split('<section id="parameters">')[1].split("</section>")[0]
        for name in DIST_NAMES[cal.model]:
            assert f"<td class='name'>{name}</td>" in params
        assert "<td class='name'>p1</td>" not in params
    # the figures' numbers: an ideal equidistant lens deviates by nothing, and the mapping starts at 0
    ideal = Calibration(**{**fisheye4_calibration.__dict__, "dist": np.zeros(4)})
    u, v, du, dv, theta = report.fisheye_deviation(ideal, step=40)
    assert np.nanmax(np.hypot(du, dv)) < 1e-6 and np.all(np.isfinite(theta))
    theta, r, theta_max = report.radial_mapping(double_sphere_calibration)
    assert r[0] == 0 and math.degrees(theta_max) > 100 and np.all(np.diff(r) > 0)


def test_report_numpy_projection_matches_camcal(double_sphere_calibration, fisheye4_calibration):
    from camcal import report

    for cal in (double_sphere_calibration, fisheye4_calibration):
        for obj, r, t in zip(cal.object_points, cal.rvecs, cal.tvecs):
            ours = report.project_points(obj, r, t, cal.K, cal.dist, model=cal.model)
            np.testing.assert_allclose(ours, camcal.project_points(obj, r, t, cal.K, cal.dist, model=cal.model),
                                       atol=1e-8)


# --------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------

def test_cli_fisheye4_end_to_end(tmp_path, capsys, fisheye4_views):
    photos = tmp_path / "photos"
    photos.mkdir()
    for i, (image, _) in enumerate(fisheye4_views):
        io.write_png(photos / f"view{i:02d}.png", image)
    out = tmp_path / "camera.yaml"
    code = main(["calibrate", str(photos), "--pattern", "9x6", "--square", "30mm", "--model", "fisheye4",
                 "--fix", "k4=0", "-o", str(out), "--report", str(tmp_path / "report.html")])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    table = captured.out.split("camera model fisheye4")[1].split("RMS")[0]
    assert " k3 " in table and " k4 " in table and "fixed" in table and " p1 " not in table
    c = io.load(out)
    assert c.model == "fisheye4" and c.dist[3] == 0
    assert c.fx == pytest.approx(FE_K[0, 0], abs=1.5)
    # convert: OpenCV YAML -> camcal JSON -> ROS and back, values unchanged
    assert main(["convert", str(out), str(tmp_path / "camera.json")]) == 0
    assert main(["convert", str(tmp_path / "camera.json"), str(tmp_path / "camera_ros.yaml")]) == 0
    for name in ("camera.json", "camera_ros.yaml"):
        again = io.load(tmp_path / name)
        assert again.model == "fisheye4"
        np.testing.assert_array_equal(again.dist, c.dist)
        np.testing.assert_array_equal(again.K, c.K)
    # undistort to a 120-degree pinhole view, and with alpha
    assert main(["undistort", str(out), str(photos / "view00.png"), "-o", str(tmp_path / "fov"), "--fov", "120"]) == 0
    captured = capsys.readouterr()
    assert "120 degrees" in captured.out and "warning" not in captured.err  # inside what the lens sees
    assert (tmp_path / "fov" / "view00.png").stat().st_size > 1000
    assert main(["undistort", str(out), str(photos / "view00.png"), "-o", str(tmp_path / "f170"), "--fov", "170"]) == 0
    assert re.search(r"this 170 degree view is \d+ % black: \d+ % beyond the photos' edge; --fov [\d.]+ or less "
                     r"keeps it inside the photos\n", capsys.readouterr().err)
    # This lens sees 104 degrees from the axis in the image corners: alpha 0
    # (only valid pixels) exists, alpha 1 (every pixel) would be infinite.
    assert main(["undistort", str(out), str(photos / "view00.png"), "-o", str(tmp_path / "a0"), "--alpha", "0"]) == 0
    capsys.readouterr()
    assert main(["undistort", str(out), str(photos / "view00.png"), "-o", str(tmp_path / "a1"), "--alpha", "1"]) == 2  # choose --fov: a usage error
    assert "--fov" in capsys.readouterr().err
    assert main(["undistort", str(out), str(photos / "view00.png"), "-o", str(tmp_path / "x"), "--fov", "180"]) == 2
    capsys.readouterr()
    # A field of view no pinhole has (under 1 px of focal length, or beyond any file's): refused before any image
    # is written (an image was written, then its camera refused as "not usable", with exit 3).
    for fov in ("1e-09", "179.9999"):
        assert main(["undistort", str(out), str(photos / "view00.png"), "-o", str(tmp_path / "y"), "--fov", fov]) == 2
        assert f"--fov {fov} gives a focal length of" in capsys.readouterr().err
        assert not (tmp_path / "y").exists()


def test_cli_options_per_model(tmp_path, capsys, double_sphere_calibration):
    photos = tmp_path / "none"
    photos.mkdir()
    # fisheye4 has no p1; double_sphere has no k1; neither goes to OpenCV/ROS files as double_sphere
    assert main(["calibrate", str(photos), "--pattern", "9x6", "--square", "30mm", "--model", "fisheye4",
                 "--fix", "p1=0", "-o", str(tmp_path / "c.json")]) == 2
    assert "not a parameter of model fisheye4" in capsys.readouterr().err
    assert main(["calibrate", str(photos), "--pattern", "9x6", "--square", "30mm", "--model", "double_sphere",
                 "--fix", "k1", "-o", str(tmp_path / "c.json")]) == 2
    assert main(["calibrate", str(photos), "--pattern", "9x6", "--square", "30mm", "--model", "double_sphere",
                 "--fix", "xi", "-o", str(tmp_path / "c.yaml")]) == 2
    assert "double_sphere" in capsys.readouterr().err
    # a double-sphere lens beyond 180 degrees: --alpha is refused with the way out, --fov works
    cam = io.save(double_sphere_calibration, tmp_path / "ds.json")
    image = np.full(DS_SIZE[::-1], 128, np.uint8)
    io.write_png(tmp_path / "ds.png", image)
    assert main(["undistort", str(cam), str(tmp_path / "ds.png"), "-o", str(tmp_path / "u")]) == 2  # choose --fov
    assert "--fov" in capsys.readouterr().err
    assert main(["undistort", str(cam), str(tmp_path / "ds.png"), "-o", str(tmp_path / "v"), "--fov", "150"]) == 0


def test_ros_projection_is_the_undistorted_camera(tmp_path):
    """A ROS camera_info written with the undistorted images' camera as its
    projection_matrix makes OpenCV (image_proc's maths) rectify as camcal does."""
    cam = Calibration(model="fisheye4", image_size=(1280, 960), K=K_GOPRO, dist=np.asarray(D_GOPRO, float),
                      rvecs=np.zeros((0, 3)), tvecs=np.zeros((0, 3)), rms=math.nan, per_view_rms=np.zeros(0),
                      residuals=[], std={}, std_rvecs=np.zeros((0, 3)), std_tvecs=np.zeros((0, 3)),
                      covariance=np.zeros((0, 0)), free_parameters=[], sigma=math.nan, iterations=0,
                      stop_reason="test")
    cam.save(tmp_path / "cam.json")
    new_K = camcal.new_camera_matrix(cam, alpha=0.0)
    pinhole = dataclasses.replace(cam, model="none", K=new_K, dist=np.zeros(0))
    pinhole.save(tmp_path / "undistorted_camera.json")
    assert main(["convert", str(tmp_path / "cam.json"), str(tmp_path / "cam_ros.yaml"),
                 "--projection", str(tmp_path / "undistorted_camera.json")]) == 0
    ros = yaml.safe_load((tmp_path / "cam_ros.yaml").read_text())
    P = np.array(ros["projection_matrix"]["data"]).reshape(3, 4)
    np.testing.assert_allclose(P[:, :3], new_K, rtol=1e-15)
    K = np.array(ros["camera_matrix"]["data"]).reshape(3, 3)
    D = np.array(ros["distortion_coefficients"]["data"])
    mu_cv, mv_cv = cv2.fisheye.initUndistortRectifyMap(K, D, np.eye(3), P[:, :3], (1280, 960), cv2.CV_32FC1)
    mu, mv = camcal.undistort_map(cam, new_K=new_K, invalid=np.nan)
    ok = np.isfinite(mu)
    assert np.abs(mu - mu_cv)[ok].max() < 0.01 and np.abs(mv - mv_cv)[ok].max() < 0.01
    assert main(["convert", str(tmp_path / "cam.json"), str(tmp_path / "c.yaml"),
                 "--projection", str(tmp_path / "undistorted_camera.json")]) == 2  # not a ROS output
    # Read back and written again (ROS to ROS), the file keeps its own projection_matrix.
    assert main(["convert", str(tmp_path / "cam_ros.yaml"), str(tmp_path / "again_ros.yaml")]) == 0
    again = yaml.safe_load((tmp_path / "again_ros.yaml").read_text())
    assert again["projection_matrix"]["data"] == ros["projection_matrix"]["data"]
