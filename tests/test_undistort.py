"""Undistortion against OpenCV, and the new camera matrix."""

import numpy as np
import pytest

import camcal

cv2 = pytest.importorskip("cv2")

K = np.array([[520.0, 0.0, 322.3], [0.0, 518.0, 237.9], [0.0, 0.0, 1.0]])
DIST = {
    "brown5": np.array([-0.28, 0.09, 0.0008, -0.0006, -0.01]),
    "rational8": np.array([-0.28, 0.09, 0.0008, -0.0006, -0.01, 0.02, -0.01, 0.005]),
}


def _scene(h=480, w=640):
    rng = np.random.default_rng(0)
    img = rng.uniform(0, 255, (h // 8, w // 8)).astype(np.float32)
    img = cv2.resize(img, (w, h), interpolation=cv2.INTER_CUBIC)
    return np.clip(cv2.GaussianBlur(img, (0, 0), 2.0), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("model", list(DIST))
@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_undistort_image_agrees_with_opencv(model, alpha):
    img = _scene()
    P = camcal.new_camera_matrix(K, DIST[model], (640, 480), alpha)
    ours = camcal.undistort_image(img, K, DIST[model], new_K=P).astype(float)
    theirs = cv2.undistort(img, K, DIST[model], None, P).astype(float)
    inner = (slice(10, -10), slice(10, -10))
    valid = (ours[inner] > 0) & (theirs[inner] > 0)
    rms = np.sqrt(np.mean((ours[inner][valid] - theirs[inner][valid]) ** 2))
    assert rms <= 0.05, rms
    # Pixel for pixel, on noise (every 1/32 step shows): the source pixels are
    # put on the 1/32 grid from double precision, as cv2.undistort's maps.
    noise = np.random.default_rng(1).integers(0, 256, (480, 640)).astype(np.uint8)
    np.testing.assert_array_equal(camcal.undistort_image(noise, K, DIST[model], new_K=P),
                                  cv2.undistort(noise, K, DIST[model], None, P))
    colour = np.dstack([img, img // 2, 255 - img])
    out = camcal.undistort_image(colour, K, DIST[model], new_K=P)
    assert out.shape == colour.shape
    np.testing.assert_array_equal(out[..., 0], ours.astype(np.uint8))


THIN_PRISM = np.r_[DIST["rational8"], 0.002, -0.001, 0.0015, 0.0004]


@pytest.mark.parametrize("model, dist", [*DIST.items(), ("thin_prism12", THIN_PRISM)])
def test_maps_match_opencv(model, dist):
    P = camcal.new_camera_matrix(K, dist, (640, 480), 0.3, model=model)
    mu, mv = camcal.undistort_map(K, dist, (640, 480), new_K=P, model=model)
    cu, cv = cv2.initUndistortRectifyMap(K, dist, None, P, (640, 480), cv2.CV_32FC1)
    assert np.max(np.abs(mu - cu)) < 1e-3 and np.max(np.abs(mv - cv)) < 1e-3


def test_maps_with_skew_are_the_documented_formula():
    """math.md 10 with a skewed camera and a skewed K' (OpenCV's maps ignore
    the camera's skew): (x, y) = K'^-1 (u', v'), then the brown5 projection
    written out in numpy."""
    Ks, Ps = K.copy(), K * [[0.9, 1, 1], [1, 0.9, 1], [1, 1, 1]]
    Ks[0, 1], Ps[0, 1] = 1.5, -0.8
    d = DIST["brown5"]
    mu, mv = camcal.undistort_map(Ks, d, (640, 480), new_K=Ps)
    v, u = np.mgrid[0:480, 0:640].astype(float)
    y = (v - Ps[1, 2]) / Ps[1, 1]
    x = (u - Ps[0, 2] - Ps[0, 1] * y) / Ps[0, 0]
    k1, k2, p1, p2, k3 = d
    r2 = x * x + y * y
    q = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * q + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * q + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    np.testing.assert_allclose(mu, Ks[0, 0] * xd + Ks[0, 1] * yd + Ks[0, 2], atol=1e-4)   # float32 maps
    np.testing.assert_allclose(mv, Ks[1, 1] * yd + Ks[1, 2], atol=1e-4)


def _border(size, n=65):
    """The image border at n points a side: left, right, top, bottom."""
    w, h = size
    xs, ys = np.linspace(0, w - 1, n), np.linspace(0, h - 1, n)
    return [np.c_[np.zeros(n), ys], np.c_[np.full(n, w - 1.0), ys], np.c_[xs, np.zeros(n)], np.c_[xs, np.full(n, h - 1.0)]]


def _documented_new_k(sides, size, alpha, fisheye=False, aspect=1.0):
    """math.md 10: K'_0 from the innermost point of each undistorted side,
    K'_1 from the bounding box, K' = (1 - alpha) K'_0 + alpha K'_1; for a
    fisheye, f'_y = a f'_x and the view centred, max / min of the two scales."""
    w, h = size
    left, right, top, bottom = sides
    everything = np.vstack(sides)
    inner = (left[:, 0].max(), right[:, 0].min(), top[:, 1].max(), bottom[:, 1].min())
    box = (everything[:, 0].min(), everything[:, 0].max(), everything[:, 1].min(), everything[:, 1].max())

    def k_of(rect, pick):
        l, r, t, b = rect
        if not fisheye:
            fx, fy = (w - 1) / (r - l), (h - 1) / (b - t)
            return np.array([[fx, 0, -fx * l], [0, fy, -fy * t], [0, 0, 1]])
        fx = pick((w - 1) / (r - l), (h - 1) / (aspect * (b - t)))
        fy = aspect * fx
        return np.array([[fx, 0, (w - 1) / 2 - fx * (l + r) / 2], [0, fy, (h - 1) / 2 - fy * (t + b) / 2], [0, 0, 1]])

    return (1 - alpha) * k_of(inner, max) + alpha * k_of(box, min)


@pytest.mark.parametrize("alpha", [0.0, 0.4, 1.0])
def test_new_camera_matrix_is_the_documented_rectangle_rule(alpha):
    """Every entry, at every alpha, with the border undistorted by OpenCV
    (cv2.undistortPoints, iterated to convergence); and OpenCV's own
    getOptimalNewCameraMatrix, which samples the border more coarsely,
    within 0.1 %."""
    d, size = DIST["brown5"], (640, 480)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    sides = [cv2.undistortPoints(s.reshape(-1, 1, 2), K, d, criteria=crit).reshape(-1, 2) for s in _border(size)]
    ours = camcal.new_camera_matrix(K, d, size, alpha)
    np.testing.assert_allclose(ours, _documented_new_k(sides, size, alpha), rtol=1e-9, atol=1e-9)
    theirs, _ = cv2.getOptimalNewCameraMatrix(K, d, size, alpha)
    np.testing.assert_allclose(ours, theirs, rtol=1e-3, atol=0.5)


@pytest.mark.parametrize("alpha", [0.0, 0.4, 1.0])
@pytest.mark.parametrize("model", ["fisheye4", "double_sphere"])
def test_fisheye_new_camera_matrix_is_the_documented_rule(model, alpha):
    """As above for the fisheye rule, the border unprojected by
    cv2.fisheye.undistortPoints (fisheye4) or the paper's closed form
    (double_sphere, written out in test_fisheye)."""
    from test_fisheye import ds_unproject

    Kf = np.array([[560.0, 0.0, 640.3], [0.0, 565.0, 478.9], [0.0, 0.0, 1.0]])
    size = (1280, 960)
    if model == "fisheye4":
        d = np.array([0.05, -0.01, 0.002, -0.0005])
        sides = [cv2.fisheye.undistortPoints(s.reshape(-1, 1, 2), Kf, d).reshape(-1, 2) for s in _border(size)]
    else:
        d = np.array([-0.2, 0.6])
        sides = [(lambda p: p[:, :2] / p[:, 2:])(ds_unproject(s, Kf, *d)) for s in _border(size)]
    ours = camcal.new_camera_matrix(Kf, d, size, alpha, model=model)
    want = _documented_new_k(sides, size, alpha, fisheye=True, aspect=Kf[1, 1] / Kf[0, 0])
    np.testing.assert_allclose(ours, want, rtol=1e-9, atol=1e-9)


def test_pixels_without_a_source_remap_to_the_border_in_cv2():
    """Beyond the fold (alpha 1 of a strong barrel lens) the maps hold -1 by
    default: cv2.remap gives those pixels the border value, as
    undistort_image does; NaN (invalid=np.nan) would be read as arbitrary
    pixels."""
    d = [-0.4, 0.05, 0, 0, 0]
    P = camcal.new_camera_matrix(K, d, (640, 480), 1.0)
    nan_u, nan_v = camcal.undistort_map(K, d, (640, 480), new_K=P, invalid=np.nan)
    none = np.isnan(nan_u)
    assert none.mean() > 0.01 and (none == np.isnan(nan_v)).all()         # the premise: pixels without a source
    mu, mv = camcal.undistort_map(K, d, (640, 480), new_K=P)
    assert (mu[none] == -1).all() and (mv[none] == -1).all() and np.isfinite(mu).all()
    np.testing.assert_array_equal(mu[~none], nan_u[~none])
    img = np.full((480, 640), 200, np.uint8)
    ours = camcal.undistort_image(img, K, d, new_K=P)
    theirs = cv2.remap(img, *cv2.convertMaps(mu, mv, cv2.CV_16SC2), cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    assert (theirs[none] == 0).all() and (ours[none] == 0).all()
    float_maps = cv2.remap(img, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    assert (float_maps[none] == 0).all()
    with pytest.raises(camcal.InvalidInputError, match="invalid must be a number"):
        camcal.undistort_map(K, d, (640, 480), invalid="nan please")


def test_new_camera_matrix_alpha_meaning():
    d = DIST["brown5"]
    for alpha, want_valid in [(0.0, True), (1.0, False)]:
        P = camcal.new_camera_matrix(K, d, (640, 480), alpha)
        white = np.full((480, 640), 255, np.uint8)
        out = camcal.undistort_image(white, K, d, new_K=P)
        if want_valid:  # alpha 0: no black pixels (one-pixel tolerance at the very edge)
            assert (out[1:-1, 1:-1] > 0).all()
        else:  # alpha 1: every source pixel kept, so black corners appear
            assert (out == 0).any()
            # and the undistorted source border lies inside the output image
            border = np.array([[0, 0], [639, 0], [0, 479], [639, 479], [320, 0], [0, 240]], float)
            uv = camcal.undistort_points(border, K, d, new_K=P)
            assert np.all(uv >= -0.5) and np.all(uv[:, 0] <= 639.5) and np.all(uv[:, 1] <= 479.5)
    Pcv, _ = cv2.getOptimalNewCameraMatrix(K, d, (640, 480), 0.0)
    P0 = camcal.new_camera_matrix(K, d, (640, 480), 0.0)
    np.testing.assert_allclose(P0[[0, 1], [0, 1]], Pcv[[0, 1], [0, 1]], rtol=0.02)


def test_undistort_rejects_bad_input():
    with pytest.raises(camcal.InvalidInputError, match="alpha"):
        camcal.new_camera_matrix(K, DIST["brown5"], (640, 480), 1.5)
    with pytest.raises(camcal.InvalidInputError, match="uint8 or uint16"):
        camcal.undistort_image(np.zeros((4, 4), np.float32), K, DIST["brown5"])
    with pytest.raises(camcal.InvalidInputError, match="image"):
        camcal.undistort_image(np.zeros((4, 4, 7), np.uint8), K, DIST["brown5"])


def _rms_inner(ours, theirs):
    """RMS difference away from the borders, over pixels both fill."""
    inner = (slice(10, -10), slice(10, -10))
    a, b = ours[inner].astype(float), theirs[inner].astype(float)
    valid = (a > 0) & (b > 0)
    return np.sqrt(np.mean((a[valid] - b[valid]) ** 2))


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("channels", [1, 3, 4])
def test_undistort_keeps_channels_and_depth(dtype, channels):
    g = _scene().astype(np.uint16)
    if dtype == np.uint16:  # full 16-bit range, low bits not zero
        g = g * 257 + (np.arange(640) % 251).astype(np.uint16)
    planes = [g, g[::-1], g[:, ::-1], np.full_like(g, np.iinfo(dtype).max)][:channels]
    img = (planes[0] if channels == 1 else np.dstack(planes)).astype(dtype)
    P = camcal.new_camera_matrix(K, DIST["brown5"], (640, 480), 0.5)
    ours = camcal.undistort_image(img, K, DIST["brown5"], new_K=P)
    assert ours.dtype == img.dtype and ours.shape == img.shape
    theirs = cv2.undistort(img, K, DIST["brown5"], None, P)
    # The same 1/32 positions; cv2 weighs 16-bit samples in floating point
    # (camcal in 15-bit integers, as cv2 does 8-bit ones): at most 1 of 65535.
    tolerance = 1 if dtype == np.uint16 else 0
    assert np.abs(ours.astype(int) - theirs.astype(int)).max() <= tolerance
    scale = 257 if dtype == np.uint16 else 1
    mu, mv = camcal.undistort_map(K, DIST["brown5"], (640, 480), new_K=P)
    # Fixed-point maps (1/32 pixel), as cv2.undistort uses and camcal resamples;
    # cv2.remap on float maps interpolates unquantised (0.3 gray levels away).
    remapped = cv2.remap(img, *cv2.convertMaps(mu, mv, cv2.CV_16SC2), cv2.INTER_LINEAR)
    assert _rms_inner(ours, remapped) <= 0.05 * scale


def test_gray_8bit_output_unchanged():
    img = _scene()
    ours = camcal.undistort_image(img, K, DIST["brown5"])
    assert ours.dtype == np.uint8 and ours.shape == img.shape
    # The same samples as the 16-bit path on the image scaled by 257.
    wide = camcal.undistort_image(img.astype(np.uint16) * 257, K, DIST["brown5"])
    assert np.abs(wide.astype(int) - ours.astype(int) * 257).max() <= 257


# Lenses whose model stops being valid inside the image: gopro_wide's brown5
# fit (the polynomial folds back before the corners) and boofcv_sony_chess's
# fisheye4 fit (theta_d turns at ~337 px from the centre).
FOLDING = [
    ("brown5", [[563.75, 0.0, 651.38], [0.0, 564.61, 500.25], [0, 0, 1]], [-0.24581, 0.07593, -0.0003, 0.00013, -0.01189],
     (1280, 960)),
    ("fisheye4", [[702.29, 0.0, 307.27], [0.0, 699.86, 246.52], [0, 0, 1]], [0.12591, -1.49302, 16.69855, -62.18118],
     (640, 480)),
    # k1 < 0, k2 > 0: the polynomial folds, then rises again on a third
    # branch that reaches the image corners.
    ("brown5", [[384.0, 0.0, 639.5], [0.0, 384.0, 479.5], [0, 0, 1]], [-0.4, 0.05, 0.0, 0.0, 0.0], (1280, 960)),
]


@pytest.mark.parametrize("model,K_,dist,size", FOLDING)
def test_alpha_on_a_lens_whose_model_ends_inside_the_image(model, K_, dist, size):
    K_ = np.array(K_, float)
    corners = np.array([[0, 0], [size[0] - 1, 0], [0, size[1] - 1], [size[0] - 1, size[1] - 1]], float)
    assert np.isnan(camcal.undistort_points(corners, K_, dist, model=model)).any()  # the premise
    w, h = size
    for alpha in (0.0, 0.5, 1.0):
        P = camcal.new_camera_matrix(K_, dist, size, alpha, model=model)
        mu, mv = camcal.undistort_map(K_, dist, size, model=model, new_K=P, invalid=np.nan)
        outside = np.isnan(mu) | (mu < -0.5) | (mu > w - 0.5) | (mv < -0.5) | (mv > h - 0.5)
        # Every output pixel with a source shows the content of its own ray,
        # from the first branch of the lens: for the pinhole model, its ray
        # lies inside the fold radius (found here by a dense scan of the
        # radial distortion), and undistorting the source pixel gives the
        # output pixel back.
        rows, cols = np.mgrid[0:h:7, 0:w:7]
        src = np.c_[mu[rows, cols].ravel(), mv[rows, cols].ravel()]
        has = np.isfinite(src).all(1)
        ray = np.c_[(cols.ravel() - P[0, 2]) / P[0, 0], (rows.ravel() - P[1, 2]) / P[1, 1]][has]
        if model == "brown5":
            r = np.linspace(1e-4, 4.0, 40000)
            radial = np.r_[dist[:2], 0.0, 0.0, dist[4]]
            rd = camcal.project_points(np.c_[r, 0 * r, 1 + 0 * r], np.zeros(3), np.zeros(3), np.eye(3), radial)[:, 0]
            falls = np.flatnonzero(np.diff(rd) <= 0)
            fold = r[falls[0]] if len(falls) else np.inf
            assert (np.hypot(*ray.T) < fold + 1e-3).all(), f"alpha {alpha}: a ray beyond the fold"
            bulk = np.hypot(*ray.T) < 0.9 * fold
        else:
            # fisheye4: the valid region ends where theta_d(theta) turns;
            # right at that edge the inversion is singular (dense scan).
            t = np.linspace(0.0, 1.5, 150001)
            k = dist
            td = t * (1 + k[0] * t**2 + k[1] * t**4 + k[2] * t**6 + k[3] * t**8)
            theta_max = t[np.flatnonzero(np.diff(td) <= 0)[0]]
            bulk = np.arctan(np.hypot(*ray.T)) < 0.999 * theta_max
        back = camcal.undistort_points(src[has][bulk], K_, dist, model=model, new_K=P)
        want = np.c_[cols.ravel(), rows.ravel()][has][bulk]
        assert np.abs(back - want).max() < 0.05, f"alpha {alpha}"  # (the map is float32)
        if alpha == 0.0:
            # Every output pixel comes from a source pixel the model describes.
            assert not outside.any(), f"alpha 0: {100 * outside.mean():.2f} % without a source pixel"
        if alpha == 1.0:
            # Every source pixel the model describes lands in the output.
            g = np.stack(np.meshgrid(np.linspace(0, w - 1, 41), np.linspace(0, h - 1, 31)), -1).reshape(-1, 2)
            uv = camcal.undistort_points(g, K_, dist, model=model, new_K=P)
            uv = uv[np.isfinite(uv).all(1)]
            u, v = uv[:, 0], uv[:, 1]
            assert len(uv) > 0
            # (within 0.2 px: the border is sampled at 65 points a side)
            assert (u > -0.7).all() and (u < w - 0.3).all() and (v > -0.7).all() and (v < h - 0.3).all()
    # alpha 0 crops more than alpha 1 (a longer focal length)
    assert camcal.new_camera_matrix(K_, dist, size, 0.0, model=model)[0, 0] > \
        camcal.new_camera_matrix(K_, dist, size, 1.0, model=model)[0, 0]


@pytest.mark.parametrize("model,dist", [("fisheye4", [-0.03, 0.01, -0.004, 0.0005]), ("double_sphere", [-0.2, 0.6])])
def test_fisheye_views_keep_square_pixels(model, dist):
    # The undistorted border of a fisheye is far from the image's 4:3; the
    # new camera keeps fy / fx (squares stay square) for every alpha, and
    # alpha 0 still has a source for every pixel.
    K_ = np.array([[560.0, 0, 639.5], [0, 565.0, 479.5], [0, 0, 1]])
    size = (1280, 960)
    for alpha in (0.0, 0.5, 1.0):
        P = camcal.new_camera_matrix(K_, dist, size, alpha, model=model)
        assert P[1, 1] / P[0, 0] == pytest.approx(565.0 / 560.0, rel=1e-12), alpha
        if alpha == 0.0:
            mu, mv = camcal.undistort_map(K_, dist, size, model=model, new_K=P)
            assert np.isfinite(mu).all() and (mu >= -0.5).all() and (mu <= size[0] - 0.5).all()
            assert (mv >= -0.5).all() and (mv <= size[1] - 0.5).all()


def test_calibrate_warns_where_the_model_folds_back_inside_the_image():
    # gopro_wide's brown5 fit folds back over 66 % of the image border; the
    # calibration says so (before, only camcal undistort did).
    import dataclasses

    from camcal.judge import _fold_warning

    data = camcal.synth.correspondences(6, noise=0.1)
    demo = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    assert _fold_warning(demo) == ""
    model, K_, dist, size = FOLDING[0]
    gopro = dataclasses.replace(demo, model=model, K=np.array(K_), dist=np.array(dist), image_size=size)
    warning = _fold_warning(gopro)
    assert warning.startswith("the brown5 model stops being valid inside the image: its distortion folds back over")
    assert "--model fisheye4" in warning


def test_a_calibration_s_size_turned_is_refused():
    # gray.shape (height, width) given for a Calibration's (width, height): said, not a wrong map
    from test_io import fake_calibration

    c = fake_calibration("brown5", image_size=(640, 480))
    for call in (lambda: camcal.new_camera_matrix(c, image_size=(480, 640)),
                 lambda: camcal.undistort_map(c, image_size=(480, 640)),
                 lambda: camcal.rectify_camera_matrix(c, image_size=(480, 640), fov_deg=60)):
        with pytest.raises(camcal.InvalidInputError, match=r"image_size \(480, 640\) is the calibration's image "
                                                           r"size \(640, 480\) turned: pass \(width, height\)"):
            call()
    assert camcal.undistort_map(c, image_size=(320, 240))[0].shape == (240, 320)  # another size: as asked


def _roi_sources(K_, dist, size, model, P):
    """The valid_roi of P, and how far outside the source's pixel centres
    (0 .. w - 1, 0 .. h - 1) each pixel of it and of the one-pixel strip
    beyond each side maps (inf: no source; None: no strip there)."""
    x, y, rw, rh = roi = camcal.valid_roi(K_, dist, size, model=model, new_K=P)
    mu, mv = camcal.undistort_map(K_, dist, size, model=model, new_K=P, invalid=np.nan)
    w, h = size
    beyond = np.fmax.reduce([-mu, mu - (w - 1), -mv, mv - (h - 1)])
    beyond[np.isnan(mu) | np.isnan(mv)] = np.inf
    strips = [(x > 0, np.s_[y:y + rh, x - 1]), (x + rw < w, np.s_[y:y + rh, x + rw]),
              (y > 0, np.s_[y - 1, x:x + rw]), (y + rh < h, np.s_[y + rh, x:x + rw])]
    return roi, beyond[y:y + rh, x:x + rw], [beyond[s].max() if there else None for there, s in strips]


@pytest.mark.parametrize("model", list(DIST))
@pytest.mark.parametrize("alpha", [0.0, 0.4, 1.0])
def test_valid_roi_is_the_black_border_free_crop_and_opencv_s_roi(model, alpha):
    size = (640, 480)
    P = camcal.new_camera_matrix(K, DIST[model], size, alpha)
    (x, y, rw, rh), inside, strips = _roi_sources(K, DIST[model], size, model, P)
    assert inside.max() < 0.01  # every pixel of it has a source (up to float rounding)
    if alpha == 0.0:
        assert (x, y, rw, rh) == (0, 0, 640, 480)
    else:  # and it is tight: a pixel more on any side has a pixel without one
        assert min(strips) > 0.05, strips
    _, (cx_, cy_, cw, ch) = cv2.getOptimalNewCameraMatrix(K, DIST[model], size, alpha)
    ours = np.array([x, y, x + rw, y + rh])  # (OpenCV rounds the same box: within a pixel)
    assert np.abs(ours - [cx_, cy_, cx_ + cw, cy_ + ch]).max() <= 1, (ours, (cx_, cy_, cw, ch))


@pytest.mark.parametrize("case", range(len(FOLDING) + 3))
def test_valid_roi_has_a_source_for_every_pixel_of_other_lenses_and_views(case):
    Kf = np.array([[560.0, 0, 639.5], [0, 565.0, 479.5], [0, 0, 1]])
    if case < len(FOLDING):  # the model ends inside the image
        model, K_, dist, size = FOLDING[case]
        K_ = np.array(K_, float)
        views = [camcal.new_camera_matrix(K_, dist, size, a, model=model) for a in (0.5, 1.0)]
    elif case < len(FOLDING) + 2:  # fisheye lenses, by alpha and by field of view
        model, dist = [("fisheye4", [-0.03, 0.01, -0.004, 0.0005]), ("double_sphere", [-0.2, 0.6])][case - len(FOLDING)]
        K_, size = Kf, (1280, 960)
        views = [camcal.new_camera_matrix(K_, dist, size, a, model=model) for a in (0.5, 1.0)]
        views.append(camcal.rectify_camera_matrix(K_, dist, size, 120, model=model))
    else:  # a new camera with skew: the rectangle every row of the leaning box holds
        model, K_, dist, size = "brown5", K, DIST["brown5"], (640, 480)
        views = [camcal.new_camera_matrix(K_, dist, size, 1.0).copy()]
        views[0][0, 1] = 30.0
    for P in views:
        roi, inside, _ = _roi_sources(K_, dist, size, model, P)
        assert roi[2] > 0.1 * size[0] and roi[3] > 0.1 * size[1], roi
        assert inside.max() < 0.01, (roi, inside.max())


def test_valid_roi_of_a_calibration_and_bad_arguments():
    data = camcal.synth.correspondences(8, noise=0.1)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    P = camcal.new_camera_matrix(cal, alpha=1.0)
    assert camcal.valid_roi(cal, new_K=P) == camcal.valid_roi(cal.K, cal.dist, cal.image_size, new_K=P)
    assert camcal.valid_roi(cal, new_K=camcal.new_camera_matrix(cal)) == (0, 0, *cal.image_size)
    with pytest.raises(camcal.InvalidInputError, match="new_K"):
        camcal.valid_roi(cal, new_K=np.diag([-1.0, 1.0, 1.0]))
    with pytest.raises(camcal.InvalidInputError, match="image_size"):
        camcal.valid_roi(cal.K, cal.dist, new_K=P)


def test_valid_roi_of_a_leaning_view_whose_box_reaches_beyond_the_image_rows():
    # The inner box of a wide fisheye reaches far above and below the rows
    # this view shows; the lean of a skew is taken over those rows only
    K_ = np.array([[400.0, 0, 479.5], [0, 400, 639.5], [0, 0, 1]])
    dist, size = [-0.03, 0.01, -0.004, 0.0005], (960, 1280)
    P = np.array([[150.0, 2.0, 479.5], [0, 150, 639.5], [0, 0, 1]])
    roi, inside, _ = _roi_sources(K_, dist, size, "fisheye4", P)
    assert roi[2] > 0.8 * size[0] and roi[3] == size[1], roi
    assert inside.max() < 0.01
