"""Synthetic calibration sets for the judging tests (uncertainty, outliers,
cross-validation, guidance, model choice): a board placed where asked in
the image, at a chosen tilt, projected through a known camera."""

import numpy as np

import camcal

K_TRUE = np.array([[1050.0, 0.0, 643.2], [0.0, 1047.5, 477.9], [0.0, 0.0, 1.0]])
DIST_TRUE = np.array([-0.21, 0.09, 0.0006, -0.0004, -0.02])
SIZE = (1280, 960)
PATTERN = (9, 6)
SQUARE = 0.03


def place(target_uv, distance, rvec, K=K_TRUE, dist=DIST_TRUE, model="brown5", pattern=PATTERN, square=SQUARE):
    """Pose putting the board centre on the ray of pixel ``target_uv`` at ``distance``."""
    board = camcal.board_points(pattern, square)
    centre = board.mean(axis=0)
    ray = camcal.unproject_points(np.asarray([target_uv], float), K, dist, model=model)[0]
    ray = ray / np.linalg.norm(ray)
    R = camcal.rodrigues(np.asarray(rvec, float))
    return np.asarray(rvec, float), distance * ray - R @ centre


def make_set(targets, tilts, *, distance=0.5, K=K_TRUE, dist=DIST_TRUE, model="brown5", noise=0.2, seed=0,
             size=SIZE, pattern=PATTERN, square=SQUARE):
    """Views with the board centre at each target pixel and the given
    rotation vectors; corners outside the image are dropped."""
    rng = np.random.default_rng(seed)
    board = camcal.board_points(pattern, square)
    obj, img, poses = [], [], []
    for uv, r in zip(targets, tilts):
        rvec, tvec = place(uv, distance, r, K, dist, model, pattern, square)
        q = camcal.project_points(board, rvec, tvec, K, dist, model=model)
        q = q + noise * rng.standard_normal(q.shape)
        keep = np.all(np.isfinite(q), axis=1) & (q[:, 0] >= 0) & (q[:, 0] <= size[0] - 1) \
            & (q[:, 1] >= 0) & (q[:, 1] <= size[1] - 1)
        if keep.sum() < 12:
            continue
        obj.append(board[keep])
        img.append(q[keep])
        poses.append((rvec, tvec))
    return obj, img, poses


def good_targets(size=SIZE, n_rounds=2):
    """A 3 x 3 grid of board positions (and the centre), tilts alternating
    about both axes by about 30 degrees."""
    w, h = size
    grid = [(fx * w, fy * h) for fy in (0.2, 0.5, 0.8) for fx in (0.2, 0.5, 0.8)]
    tilts = [(0.5, 0.0, 0.05), (-0.5, 0.0, -0.05), (0.0, 0.5, 0.1), (0.0, -0.5, -0.1), (0.35, 0.35, 0.0),
             (-0.35, 0.35, 0.0), (0.35, -0.35, 0.0), (-0.35, -0.35, 0.0), (0.2, -0.4, 0.2)]
    targets, rots = [], []
    for k in range(n_rounds):
        for i, t in enumerate(grid):
            targets.append(t)
            rots.append(tilts[(i + 3 * k) % len(tilts)])
    return targets, rots


def good_set(noise=0.2, seed=0, n_rounds=2, **kw):
    targets, rots = good_targets(kw.get("size", SIZE), n_rounds)
    return make_set(targets, rots, noise=noise, seed=seed, **kw)


_RENDERED = {}


def rendered_views(count=10, seed=11, **kw):
    """Rendered images (camcal.synth, the demo camera) run through camcal's
    detector: ``(object_points, image_points, image_size, data)``; cached
    for the session (rendering takes a few seconds)."""
    key = (count, seed, tuple(sorted(kw.items())))
    if key not in _RENDERED:
        data = camcal.synth.render_dataset(count, PATTERN, SQUARE, seed=seed, **kw)
        found = camcal.detect_chessboards(data["images"], PATTERN)
        views = [d for d in found if d is not None]
        _RENDERED[key] = ([d.object_points(SQUARE) for d in views], [np.asarray(d.corners, float) for d in views],
                          tuple(int(v) for v in data["image_size"]), data)
    return _RENDERED[key]
