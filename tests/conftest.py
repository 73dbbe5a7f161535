"""Shared fixtures: the shared data folder beside the checkout, and
synthetic correspondences."""

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


@pytest.fixture
def shared_data():
    """Path to ``../shared/data``; skips when it is absent."""
    if not SHARED.is_dir():
        pytest.skip(f"shared data not found at {SHARED}")
    return SHARED


def synthetic_views(K, dist, model, n_views=15, noise=0.0, seed=0, pattern=(9, 6), square=0.03, spread=1.0):
    """Noisy projections of a board at varied, well-conditioned poses."""
    import camcal

    rng = np.random.default_rng(seed)
    board = camcal.board_points(pattern, square)
    obj, img, poses = [], [], []
    for _ in range(n_views):
        r = rng.uniform(-0.6, 0.6, 3) * [1, 1, 0.7]
        z = rng.uniform(0.45, 0.7) * spread
        t = np.array([rng.uniform(-0.17, -0.07) * max(spread, 0.75), rng.uniform(-0.12, -0.04) * max(spread, 0.75), z])
        uv = camcal.project_points(board, r, t, K, dist, model=model)
        obj.append(board)
        img.append(uv + noise * rng.standard_normal(uv.shape))
        poses.append((r, t))
    return obj, img, poses
