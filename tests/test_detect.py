"""Chessboard detection (``camcal.detect_chessboard``) against rendered ground
truth, negatives, bad input, input layouts, the batch API and real photos.

Rendered boards come from ``camcal.synth.render_chessboard`` (exact corner
positions). A detection is compared with the truth through its ids: the
detected ids must map every corner to its true position (within 1 px) by one
of the board symmetries the documented canonical order allows (crates/detect
lib.rs, "Canonical order"):

* exactly one of cols, rows even: the origin is fixed by the colours, the
  corner whose outer diagonal square is dark. The renderer's square at
  ``(-square, -square)`` is dark, so this is the identity;
* otherwise: the identity or the 180-degree rotation, whichever has its
  column axis pointing more to the right in the image (checked when the
  board's column axis is not close to vertical).

RMS bounds were set from measurement (December 2026) with a margin of about
2x; each case states its bound.
"""

import math

import numpy as np
import pytest

import camcal
from camcal import synth

SQUARE = 0.03


def camera(size, f_scale=0.9):
    w, h = size
    f = f_scale * w
    return np.array([[f, 0.0, (w - 1) / 2 + 3.3], [0.0, f, (h - 1) / 2 - 2.1], [0.0, 0.0, 1.0]])


def pose(pattern, size, K, tilt, roll, fill, tilt_axis=30.0, offset=(0.0, 0.0)):
    """Board pose: rolled by ``roll`` degrees in its plane, tilted by ``tilt``
    degrees about an in-plane axis at ``tilt_axis`` degrees, its centre on
    the optical axis (shifted by ``offset`` in units of the image size) at
    the distance where its diagonal spans ``fill`` of the image height."""
    cols, rows = pattern
    roll_R = camcal.rodrigues([0.0, 0.0, np.radians(roll)])
    a = np.radians(tilt_axis)
    tilt_R = camcal.rodrigues(np.radians(tilt) * np.array([np.cos(a), np.sin(a), 0.0]))
    R = tilt_R @ roll_R
    centre = np.array([(cols - 1) / 2 * SQUARE, (rows - 1) / 2 * SQUARE, 0.0])
    diag = np.hypot(cols + 3, rows + 3) * SQUARE  # board with its white margin
    z = K[1, 1] * diag / (fill * size[1])
    target = np.array([offset[0] * size[0] / K[0, 0] * z, offset[1] * size[1] / K[1, 1] * z, z])
    t = target - R @ centre
    return camcal.rotation_to_rodrigues(R), t


def render(pattern=(9, 6), size=(640, 480), tilt=20.0, roll=10.0, fill=0.8, dist=(-0.05, 0.0, 0.0, 0.0, 0.0),
           tilt_axis=30.0, offset=(0.0, 0.0), **look):
    K = camera(size)
    dist = np.asarray(dist, dtype=float)
    rvec, tvec = pose(pattern, size, K, tilt, roll, fill, tilt_axis, offset)
    img, truth = synth.render_chessboard(pattern, SQUARE, size, K, dist, rvec, tvec, **look)
    margin = 6
    assert truth[:, 0].min() > margin and truth[:, 0].max() < size[0] - 1 - margin, "test setup: board out of view"
    assert truth[:, 1].min() > margin and truth[:, 1].max() < size[1] - 1 - margin, "test setup: board out of view"
    return img, truth


def symmetries(pattern):
    """Index maps k -> true index for the labellings the canonical order allows."""
    cols, rows = pattern
    c, r = np.meshgrid(np.arange(cols), np.arange(rows))
    ident = (r * cols + c).ravel()
    rot = ((rows - 1 - r) * cols + (cols - 1 - c)).ravel()
    return ident, rot


def check_ids(det, truth, pattern, tol=1.0):
    """The detection's ids map its corners onto the truth by an allowed symmetry."""
    cols, rows = pattern
    ids = np.asarray(det.ids)
    k = ids[:, 1] * cols + ids[:, 0]
    assert ids[:, 0].min() >= 0 and ids[:, 0].max() < cols and ids[:, 1].min() >= 0 and ids[:, 1].max() < rows
    assert len(set(k.tolist())) == len(k), "duplicate ids"
    ident, rot = symmetries(pattern)
    one_even = (cols % 2) != (rows % 2)
    allowed = [ident] if one_even else [ident, rot]
    hits = [m for m in allowed if np.all(np.linalg.norm(det.corners - truth[m[k]], axis=1) < tol)]
    assert hits, f"ids do not map to the truth by an allowed symmetry (one even dimension: {one_even})"
    if not one_even:
        m = hits[0]
        grid = truth[m].reshape(rows, cols, 2)
        du = float(np.mean(grid[:, -1, 0] - grid[:, 0, 0]))
        dv = float(np.mean(grid[:, -1, 1] - grid[:, 0, 1]))
        if abs(du) > 0.3 * np.hypot(du, dv):  # rule 4 is decidable: column axis not near vertical
            assert du > 0, "column axis should point to the right (canonical order rule 4)"
    return hits[0]


def rms_error(det, truth, pattern):
    m = check_ids(det, truth, pattern)
    cols, _ = pattern
    k = det.ids[:, 1] * cols + det.ids[:, 0]
    e = np.linalg.norm(det.corners - truth[m[k]], axis=1)
    return float(np.sqrt(np.mean(e ** 2)))


def assert_found(img, truth, pattern, bound):
    det = camcal.detect_chessboard(img, pattern)
    assert det is not None, "board not found"
    assert det.complete and det.corners.shape == (pattern[0] * pattern[1], 2)
    assert det.quality.shape == (len(det.corners),) and np.all(det.quality > 0)
    rms = rms_error(det, truth, pattern)
    assert rms < bound, f"RMS {rms:.4f} px above {bound}"
    return det


# --- rendered boards over a grid of conditions -----------------------------------------------

GEOMETRY = [  # tilt, roll, tilt axis (degrees)
    (0, 0, 0), (0, 90, 0), (0, 180, 0), (0, 270, 0),
    (20, 45, 0), (30, 135, 60), (40, 225, 120), (45, 315, 10),
    (50, 20, 80), (55, 160, 150), (60, 300, 45), (60, 100, 0),
]


@pytest.mark.parametrize("tilt,roll,axis", GEOMETRY)
def test_tilt_and_roll(tilt, roll, axis):
    pattern = (9, 6)
    # An edge exactly along a pixel row or column is anti-aliased in steps of
    # 1 / supersample px: at the default 4 the *truth* is off by up to 0.1 px
    # RMS (all detectors see it); 16 brings that below 0.03 px.
    supersample = 16 if tilt == 0 and roll % 90 == 0 else 4
    img, truth = render(pattern, tilt=tilt, roll=roll, tilt_axis=axis, fill=0.75, blur=0.8, noise=1.5,
                        background="texture", seed=tilt + roll, supersample=supersample)
    assert_found(img, truth, pattern, 0.05)  # measured 0.008-0.026


CONDITIONS = {  # name: render keyword arguments, RMS bound (px); measured RMS in the comment
    "clean": (dict(blur=0.5, noise=1.0), 0.025),  # 0.010
    "barrel": (dict(dist=(-0.35, 0.12, 0.0, 0.0, -0.02), fill=0.85, tilt=25, blur=0.7, noise=1.5), 0.03),  # 0.011
    "pincushion": (dict(dist=(0.2, 0.05, 0.0, 0.0, 0.0), fill=0.7, tilt=25, blur=0.7, noise=1.5), 0.03),  # 0.012
    "blur 2 px": (dict(blur=2.0, noise=1.5), 0.03),  # 0.011
    "noise 6": (dict(blur=0.8, noise=6.0), 0.05),  # 0.024
    "gradient": (dict(blur=0.8, noise=2.0, gradient=0.6, gradient_angle=0.7), 0.035),  # 0.016
    "low contrast": (dict(blur=0.8, noise=2.0, black=100, white=160), 0.05),  # 0.025
    "texture": (dict(blur=1.0, noise=2.0, background="texture", tilt=35, roll=200), 0.03),  # 0.012
    "small": (dict(fill=0.3, blur=0.6, noise=1.0, background="texture", offset=(0.2, -0.15)), 0.035),  # 0.014
    "large": (dict(fill=0.98, tilt=10, blur=1.0, noise=2.0), 0.03),  # 0.013
    "1600x1200": (dict(size=(1600, 1200), tilt=40, roll=70, blur=1.2, noise=3.0, background="texture"), 0.035),  # 0.015
}


@pytest.mark.parametrize("name", list(CONDITIONS))
def test_conditions(name):
    kw, bound = CONDITIONS[name]
    pattern = (9, 6)
    img, truth = render(pattern, seed=len(name), **kw)
    assert_found(img, truth, pattern, bound)


@pytest.mark.parametrize("pattern,roll", [((8, 6), 30), ((8, 6), 200), ((7, 5), 120), ((7, 5), 330),
                                          ((4, 6), 250), ((11, 8), 80), ((5, 4), 170)])
def test_patterns_and_canonical_order(pattern, roll):
    img, truth = render(pattern, tilt=30, roll=roll, blur=0.8, noise=1.5, background="texture", seed=roll)
    assert_found(img, truth, pattern, 0.04)  # measured 0.008-0.018


def test_colour_fixed_order_is_rotation_invariant():
    """9x6 (one even dimension): the same physical corner is (0, 0) at any roll."""
    pattern = (9, 6)
    for roll in (0, 100, 190, 280):
        img, truth = render(pattern, tilt=20, roll=roll, blur=0.7, noise=1.0, seed=roll)
        det = camcal.detect_chessboard(img, pattern)
        assert det is not None
        assert np.linalg.norm(det.corners[0] - truth[0]) < 0.5
        assert list(det.ids[1]) == [1, 0]


# --- negatives -------------------------------------------------------------------------------

def _texture(seed):
    K = camera((640, 480))
    img, _ = synth.render_chessboard((9, 6), SQUARE, (640, 480), K, np.zeros(5), [0, 0, 0], [50.0, 0, 1.0],
                                     background="texture", noise=2.0, blur=0.8, seed=seed)
    return img


def _blocks(seed):
    rng = np.random.default_rng(seed)
    img = np.full((480, 640), 128, np.uint8)
    for _ in range(300):
        x, y = rng.integers(0, 620), rng.integers(0, 460)
        w, h = rng.integers(5, 60, 2)
        img[y:y + h, x:x + w] = rng.integers(0, 256)
    return img


NEGATIVES = {
    "uniform noise": lambda: np.random.default_rng(1).integers(0, 256, (480, 640), dtype=np.uint8),
    "gaussian noise": lambda: np.clip(np.random.default_rng(2).normal(128, 40, (480, 640)), 0, 255).astype(np.uint8),
    "texture": lambda: _texture(3),
    "texture 2": lambda: _texture(4),
    "random blocks": lambda: _blocks(5),
    "random blocks 2": lambda: _blocks(6),
    "blank": lambda: np.full((480, 640), 128, np.uint8),
    "black": lambda: np.zeros((480, 640), np.uint8),
    "1x1": lambda: np.zeros((1, 1), np.uint8),
    "1x1 colour": lambda: np.full((1, 1, 3), 200, np.uint8),
}


@pytest.mark.parametrize("name", list(NEGATIVES))
def test_negatives_return_none(name):
    assert camcal.detect_chessboard(NEGATIVES[name](), (9, 6)) is None


def test_board_turned_by_90_degrees_is_the_same_board():
    """(6, 9) names the 9x6 board seen with its long side vertical (canonical
    order rule 1: ids follow the given (cols, rows))."""
    img, truth = render((9, 6), tilt=20, roll=15, blur=0.7, noise=1.0, seed=11)
    det = camcal.detect_chessboard(img, (6, 9))
    assert det is not None and det.complete and det.corners.shape == (54, 2)
    d = np.linalg.norm(det.corners[:, None] - truth[None], axis=2)
    assert len(set(d.argmin(1).tolist())) == 54 and d.min(1).max() < 0.5


@pytest.mark.parametrize("wrong", [(8, 6), (9, 5), (7, 4), (10, 6), (9, 7), (10, 7), (5, 8)])
def test_board_of_the_wrong_size(wrong):
    img, _ = render((9, 6), tilt=20, roll=15, blur=0.7, noise=1.0, seed=11)
    assert camcal.detect_chessboard(img, (9, 6)) is not None  # the right size is found
    assert camcal.detect_chessboard(img, wrong) is None


# --- bad input -------------------------------------------------------------------------------

BAD = {
    "empty": (lambda: np.zeros((0, 0), np.uint8), (9, 6), "image"),
    "empty rows": (lambda: np.zeros((0, 640), np.uint8), (9, 6), "image"),
    "float": (lambda: np.zeros((480, 640), np.float32), (9, 6), "image"),
    "float64": (lambda: np.zeros((480, 640)), (9, 6), "image"),
    "uint16": (lambda: np.zeros((480, 640), np.uint16), (9, 6), "image"),
    "3-d, 2 channels": (lambda: np.zeros((480, 640, 2), np.uint8), (9, 6), "image"),
    "1-d": (lambda: np.zeros(640, np.uint8), (9, 6), "image"),
    "pattern 1x5": (lambda: np.zeros((480, 640), np.uint8), (1, 5), "pattern"),
    "pattern 5x1": (lambda: np.zeros((480, 640), np.uint8), (5, 1), "pattern"),
    "pattern 0x0": (lambda: np.zeros((480, 640), np.uint8), (0, 0), "pattern"),
    "pattern too large": (lambda: np.zeros((40, 40), np.uint8), (30, 30), "pattern"),
    "pattern too large 2": (lambda: np.zeros((480, 640), np.uint8), (400, 300), "pattern"),
    "pattern 4.5x6": (lambda: np.zeros((480, 640), np.uint8), (4.5, 6), "whole numbers"),
    "pattern as text": (lambda: np.zeros((480, 640), np.uint8), "9x6", "pattern"),
}


def test_rgba_is_its_colours():
    img, _ = render((9, 6), tilt=20, roll=15, blur=0.7, noise=1.0, seed=11)
    rgba = np.dstack([img, img, img, np.zeros_like(img)])        # alpha (here all 0) is not the image
    np.testing.assert_array_equal(camcal.detect_chessboard(rgba, (9, 6)).corners,
                                  camcal.detect_chessboard(img, (9, 6)).corners)


@pytest.mark.parametrize("name", list(BAD))
def test_bad_input_raises(name):
    make, pattern, word = BAD[name]
    with pytest.raises(camcal.InvalidInputError) as info:
        camcal.detect_chessboard(make(), pattern)
    assert word in str(info.value).lower(), str(info.value)


def test_bad_input_in_batch_names_the_image():
    good = np.zeros((480, 640), np.uint8)
    with pytest.raises(camcal.InvalidInputError, match=r"images\[1\]"):
        camcal.detect_chessboards([good, good.astype(np.float32)], (9, 6))


# --- input layouts ---------------------------------------------------------------------------

def _same(a, b):
    assert (a is None) == (b is None)
    if a is not None:
        np.testing.assert_array_equal(a.corners, b.corners)
        np.testing.assert_array_equal(a.ids, b.ids)
        assert a.complete == b.complete


@pytest.fixture(scope="module")
def board():
    img, truth = render((9, 6), tilt=35, roll=40, blur=0.9, noise=2.0, background="texture", seed=21)
    return img, truth, camcal.detect_chessboard(img, (9, 6))


def test_colour_input_same_as_gray(board):
    img, _, ref = board
    assert ref is not None
    _same(camcal.detect_chessboard(np.dstack([img, img, img]), (9, 6)), ref)


def test_strided_inputs_same_as_contiguous(board):
    img, _, ref = board
    h, w = img.shape
    wide = np.zeros((h, 2 * w), np.uint8)
    wide[:, ::2] = img
    tall = np.zeros((2 * h, w), np.uint8)
    tall[::2] = img
    padded = np.zeros((h + 10, w + 30), np.uint8)
    padded[5:5 + h, 7:7 + w] = img
    rgba = np.zeros((h, w, 4), np.uint8)
    rgba[..., :3] = img[..., None]
    planar = np.ascontiguousarray(np.stack([img, img, img]))  # (3, h, w) -> transpose below
    views = {
        "column stride 2": wide[:, ::2],
        "row stride 2": tall[::2],
        "crop of a larger array": padded[5:5 + h, 7:7 + w],
        "fortran order": np.asfortranarray(img),
        "colour from rgba slice": rgba[..., :3],
        "planar colour transposed": planar.transpose(1, 2, 0),
    }
    for name, v in views.items():
        assert not v.flags.c_contiguous, name
        _same(camcal.detect_chessboard(v, (9, 6)), ref)


# --- batch -----------------------------------------------------------------------------------

def test_batch_equals_single_calls():
    images = [render((9, 6), tilt=t, roll=r, blur=0.8, noise=1.5, seed=t)[0] for t, r in [(10, 5), (35, 120), (50, 250)]]
    images += [NEGATIVES["uniform noise"](), NEGATIVES["blank"](), images[0][::-1, ::-1]]
    batch = camcal.detect_chessboards(images, (9, 6))
    assert len(batch) == len(images)
    for img, b in zip(images, batch):
        _same(b, camcal.detect_chessboard(img, (9, 6)))
    assert [b is not None for b in batch] == [True, True, True, False, False, True]
    assert camcal.detect_chessboards([], (9, 6)) == []


# --- real photos -----------------------------------------------------------------------------

REAL = [("boofcv_sony_chess", (4, 6), 13), ("gopro_wide", (8, 6), 35), ("wide_11x8", (11, 8), 18)]


@pytest.mark.parametrize("folder,pattern,minimum", REAL)
def test_real_photo_counts(shared_data, folder, pattern, minimum):
    d = shared_data / folder
    if not d.is_dir():
        pytest.skip(f"{d} absent")
    paths = sorted(p for p in d.iterdir() if p.suffix.lower() in (".jpg", ".png"))
    results = camcal.detect_chessboard_files(paths, pattern)
    assert not any(isinstance(r, Exception) for r in results)
    found = [r for r in results if r is not None]
    assert len(found) >= minimum, f"{folder}: {len(found)}/{len(paths)} boards, expected at least {minimum}"
    for r in found:
        assert r.complete and r.corners.shape == (pattern[0] * pattern[1], 2)
        ids = np.asarray(r.ids)
        np.testing.assert_array_equal(ids[:, 1] * pattern[0] + ids[:, 0], np.arange(len(ids)))


def leave_one_view_out_rms(obj, views, size, model, fix):
    """RMS (px) with which each view is predicted by the calibration from the
    other views (its pose fitted by cv2.solvePnP): corner noise and bias
    that the camera model cannot absorb show up here, without ground truth."""
    import cv2

    sq = []
    for v in range(len(views)):
        rest = [p for i, p in enumerate(views) if i != v]
        c = camcal.calibrate([obj] * len(rest), rest, size, model=model, fix=fix)
        ok, rvec, tvec = cv2.solvePnP(obj, views[v], c.K, c.dist)
        assert ok
        uv, _ = cv2.projectPoints(obj, rvec, tvec, c.K, c.dist)
        sq.append(((uv.reshape(-1, 2) - views[v]) ** 2).sum(1).mean())
    return float(np.sqrt(np.mean(sq)))


# Sets whose lens the model fits (residuals are corner error, not model
# error); gopro_wide is left out: there the model error decides the ranking.
SELF_CONSISTENCY = [("boofcv_sony_chess", (4, 6), dict(p1=0, p2=0, k3=0)), ("wide_11x8", (11, 8), None)]


@pytest.mark.parametrize("folder,pattern,fix", SELF_CONSISTENCY)
def test_real_corners_predict_held_out_views_best(shared_data, folder, pattern, fix):
    # Real photos have no ground truth; the next best check is prediction:
    # calibrate from all views but one and predict the held-out view's
    # corners. camcal's corners must do this better than OpenCV's SB
    # (ACCURACY) and classic + cornerSubPix (11 x 11) corners on the same
    # images (measured: boofcv 0.161 / 0.166 / 0.176 px, wide_11x8 0.058 /
    # 0.229 / 0.285 px).
    import cv2

    d = shared_data / folder
    if not d.is_dir():
        pytest.skip(f"{d} absent")
    obj = np.zeros((pattern[0] * pattern[1], 3))
    obj[:, :2] = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2)
    sets = {"camcal": [], "SB": [], "classic": []}
    for path in sorted(d.glob("*.jpg")):
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found = camcal.detect_chessboard(gray, pattern)
        ok_sb, sb = cv2.findChessboardCornersSB(gray, pattern, flags=cv2.CALIB_CB_ACCURACY)
        ok_cl, cl = cv2.findChessboardCorners(gray, pattern)
        if found is None or not ok_sb or not ok_cl:
            continue
        cl = cv2.cornerSubPix(gray, cl, (11, 11), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-5))
        ours = np.asarray(found.corners, float)

        def same_order(other):
            other = other.reshape(-1, 2).astype(float)
            nearest = [int(np.argmin(((other - p) ** 2).sum(1))) for p in ours]
            assert len(set(nearest)) == len(ours), f"{path.name}: corner sets do not match"
            return other[nearest]

        sets["camcal"].append(ours)
        sets["SB"].append(same_order(sb))
        sets["classic"].append(same_order(cl))
    assert len(sets["camcal"]) >= 10
    size = gray.shape[::-1]
    rms = {k: leave_one_view_out_rms(obj, v, size, "brown5", fix) for k, v in sets.items()}
    assert rms["camcal"] < min(rms["SB"], rms["classic"]), rms


# Photos cut by a circular fisheye-like mask (black beyond `radius` times the
# width, about the image centre) or by an occluding rectangle (centre, half
# sizes, gray): each of these once gave a board with a corner 1.3 to 14 px
# off, mostly a hole filled by a fit that settled on the cut.
CUTS = [
    ("gopro_wide/GOPR0061.jpg", (8, 6), ("circle", 0.45)),
    ("gopro_wide/GOPR0053.jpg", (8, 6), ("circle", 0.35)),
    ("gopro_wide/GOPR0052.jpg", (8, 6), ("circle", 0.35)),
    ("gopro_wide/GOPR0032.jpg", (8, 6), ("circle", 0.35)),
    ("gopro_wide/GOPR0066.jpg", (8, 6), ("rect", 739, 356, 66, 79, 26)),
    ("wide_11x8/018.jpg", (11, 8), ("rect", 562, 422, 100, 95, 113)),
    ("wide_11x8/011.jpg", (11, 8), ("rect", 626, 398, 81, 214, 150)),
    ("wide_11x8/004.jpg", (11, 8), ("rect", 605, 480, 90, 89, 166)),  # a matched corner, 2 px off
]


@pytest.mark.parametrize("name,pattern,cut", CUTS)
def test_a_board_cut_by_a_mask_or_an_occluder_keeps_only_true_corners(shared_data, name, pattern, cut):
    path = shared_data / name
    if not path.is_file():
        pytest.skip(f"{path} absent")
    image = camcal.read_image(path)
    whole = camcal.detect_chessboard(image, pattern)
    assert whole is not None and whole.complete
    h, w = image.shape
    y, x = np.mgrid[0:h, 0:w]
    if cut[0] == "circle":
        hidden, gray = (x - w / 2) ** 2 + (y - h / 2) ** 2 > (cut[1] * w) ** 2, 0
    else:
        _, cx, cy, hw, hh, gray = cut
        hidden = (abs(x - cx) < hw) & (abs(y - cy) < hh)
    cut_image = image.copy()
    cut_image[hidden] = gray
    d = camcal.detect_chessboard(cut_image, pattern, allow_partial=True)
    # most corners left in view are found (those beside the cut may go) ...
    visible = sum(not hidden[round(v), round(u)] for u, v in whole.corners)
    assert d is not None and len(d.corners) >= 0.85 * visible
    # ... each where the uncut photo has one, and neighbours on the board where their ids say so
    _same_board(d, whole, name)


# A straight shadow over part of the board (the side of the line through
# `point` with normal angle `angle` keeps `gain` of its contrast about its
# mean): each once gave a corner 2.4 to 8 px off, pulled by the shadow's
# edge a few pixels from it (widening the fitted edge, and with it the
# window of the second fit that was to catch it).
SHADOWS = [
    ("gopro_wide/GOPR0058.jpg", (8, 6), (2.0329, 847.3, 819.8, 0.15)),
    ("gopro_wide/GOPR0046.jpg", (8, 6), (2.5333, 223.3, 515.5, 0.15)),
    ("gopro_wide/GOPR0041.jpg", (8, 6), (0.0, 395.1, 0.0, 0.18)),
    ("boofcv_sony_chess/frame10.jpg", (4, 6), (1.1299, 408.3, 152.9, 0.15)),
    ("boofcv_sony_chess/frame11.jpg", (4, 6), (1.809, 264.5, 219.8, 0.15)),
    ("wide_11x8/010.jpg", (11, 8), (0.8189, 490.8, 217.1, 0.15)),
]


@pytest.mark.parametrize("name,pattern,shadow", SHADOWS)
def test_a_shadow_s_edge_does_not_pull_a_corner(shared_data, name, pattern, shadow):
    path = shared_data / name
    if not path.is_file():
        pytest.skip(f"{path} absent")
    image = camcal.read_image(path)
    whole = camcal.detect_chessboard(image, pattern)
    assert whole is not None and whole.complete
    angle, px, py, gain = shadow
    h, w = image.shape
    y, x = np.mgrid[0:h, 0:w]
    side = (x - px) * math.cos(angle) + (y - py) * math.sin(angle) > 0
    shaded = image.astype(float)
    mean = shaded[side].mean()
    shaded[side] = mean + gain * (shaded[side] - mean)
    shaded = np.clip(shaded, 0, 255).astype(np.uint8)
    for partial in (False, True):
        d = camcal.detect_chessboard(shaded, pattern, allow_partial=partial)
        if d is not None:
            _same_board(d, whole, name)
    d = camcal.detect_chessboard(shaded, pattern, allow_partial=True)
    assert d is not None and len(d.corners) >= 0.5 * len(whole.corners)


def _cover_row(image, whole, pattern, row, gray=128):
    """`image` with a gray band over board row `row` (from half-way to the
    row before to half-way to the row after, one square longer at each
    end), from the uncut photo's detection `whole`."""
    cols = pattern[0]
    grid = np.asarray(whole.corners).reshape(pattern[1], cols, 2)
    edges = []
    for a, b in ((row - 1, row), (row, row + 1)):
        line = (grid[a] + grid[b]) / 2
        line = np.vstack([2 * line[0] - line[1], line, 2 * line[-1] - line[-2]])
        edges.append(line[np.argsort(line[:, 0])])
    h, w = image.shape
    x = np.arange(w)
    top, bottom = (np.interp(x, e[:, 0], e[:, 1], left=np.nan, right=np.nan) for e in edges)
    y = np.arange(h)[:, None]
    out = image.copy()
    out[(y >= np.fmin(top, bottom)) & (y <= np.fmax(top, bottom))] = gray
    return out


@pytest.mark.parametrize("name", ["GOPR0046.jpg", "GOPR0054.jpg"])
def test_a_covered_row_does_not_join_the_rows_beyond_it(shared_data, name):
    # The growth once took two corners of the row below a covered row for
    # that row, a column over (where the lens bends the lines), and they
    # vouched for each other: right positions, wrong ids.
    path = shared_data / "gopro_wide" / name
    if not path.is_file():
        pytest.skip(f"{path} absent")
    image = camcal.read_image(path)
    whole = camcal.detect_chessboard(image, (8, 6))
    assert whole is not None and whole.complete
    d = camcal.detect_chessboard(_cover_row(image, whole, (8, 6), 3), (8, 6), allow_partial=True)
    assert d is not None and len(d.corners) >= 20  # rows 0-2, less any the photo hides
    _same_board(d, whole, name)


def _same_board(d, whole, name):
    """Every corner of detection `d` is within 0.3 px of one of the uncut
    photo's `whole`, and corners that `d`'s ids make neighbours are
    neighbours on the board (a partial board's ids may count from another
    corner)."""
    truth = {}
    for p, i in zip(d.corners, d.ids.tolist()):
        off = np.hypot(*(whole.corners - p).T)
        assert off.min() < 0.3, f"{name}: a corner {off.min():.2f} px from every true one"
        truth[tuple(i)] = tuple(whole.ids[int(np.argmin(off))].tolist())
    for (c, r), t in truth.items():
        for n in ((c + 1, r), (c, r + 1)):
            if n in truth:
                assert abs(truth[n][0] - t[0]) + abs(truth[n][1] - t[1]) == 1, f"{name}: {(c, r)} and {n}"


@pytest.mark.parametrize("pattern", [(3, 2), (3, 3), (4, 6), (9, 6), (13, 5), (20, 6)])
def test_find_pattern_names_the_board_in_the_images(pattern):
    data = camcal.synth.render_dataset(2, pattern, square=0.02, max_tilt=20, seed=1)
    assert all(camcal.detect_chessboard(im, (7, 7)) is None for im in data["images"])
    assert sorted(camcal.find_pattern(data["images"])) == sorted(pattern)


def test_find_pattern_without_a_board_is_none():
    rng = np.random.default_rng(0)
    assert camcal.find_pattern([np.full((480, 640), 90, np.uint8), rng.integers(0, 255, (48, 64), np.uint8)]) is None
    assert camcal.find_pattern([np.zeros((6, 6), np.uint8)]) is None  # too small for any probe
    assert camcal.find_pattern([]) is None


def test_find_pattern_checks_its_images_as_detection_does():
    board = camcal.synth.render_dataset(1, (4, 6), square=0.02, max_tilt=20)["images"][0]
    small = np.zeros((30, 40), np.uint8)  # the 4x6 board cannot fit: left out of that search
    assert sorted(camcal.find_pattern([small, board])) == [4, 6]
    with pytest.raises(camcal.InvalidInputError, match="one image"):
        camcal.find_pattern(board)
    with pytest.raises(camcal.InvalidInputError, match="drop alpha"):
        camcal.find_pattern([np.zeros((4, 4, 2), np.uint8)])  # (gray + alpha; RGBA is its colours)
    with pytest.raises(camcal.InvalidInputError, match="uint16"):
        camcal.find_pattern([board.astype(np.uint16)])


def test_every_detection_knows_its_image_size():
    data = camcal.synth.render_dataset(2, seed=3)
    for d in camcal.detect_chessboards(data["images"], (9, 6)):
        assert d.image_size == (1280, 960)
    assert camcal.detect_chessboard(data["images"][1], (9, 6)).image_size == (1280, 960)
    wide = np.pad(data["images"][0], ((0, 0), (0, 100)), mode="edge")
    assert camcal.detect_chessboard(wide, (9, 6)).image_size == (1380, 960)
    assert set(camcal.synth.__all__) >= {"render_dataset", "correspondences", "DEMO_CAMERA"}
    assert "np" not in camcal.synth.__all__
