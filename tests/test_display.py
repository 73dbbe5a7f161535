"""camcal._display: photos as 8-bit gray or RGB for drawings and thumbnails."""

import numpy as np
import pytest

import camcal
from camcal import io
from camcal._display import for_display, shrink
from camcal.errors import InvalidInputError


@pytest.mark.parametrize("top", [255, 1023, 4095, 40000, 65535])
def test_16_bit_gray_is_brought_to_8_bits_as_the_detector_does(tmp_path, top):
    # the detector's conversion (Rust, read_image) is the reference
    rng = np.random.default_rng(top)
    a = rng.integers(0, top + 1, (48, 64)).astype(np.uint16)
    a[0, 0] = top
    path = io.write_png(tmp_path / "g16.png", a)
    np.testing.assert_array_equal(for_display(camcal.read_image_native(path)), camcal.read_image(path))


def test_channels():
    rgb = np.random.default_rng(0).integers(0, 256, (8, 10, 3)).astype(np.uint8)
    np.testing.assert_array_equal(for_display(rgb), rgb)
    np.testing.assert_array_equal(for_display(np.dstack([rgb, np.zeros((8, 10), np.uint8)])), rgb)  # RGBA
    gray_alpha = np.dstack([rgb[..., 0], rgb[..., 1]])
    np.testing.assert_array_equal(for_display(gray_alpha), rgb[..., 0])
    np.testing.assert_array_equal(for_display(rgb[..., :1]), rgb[..., 0])
    assert for_display(np.full((2, 2), 300.4)).max() == 255 and for_display(np.full((2, 2), 7.6)).min() == 8
    for bad, match in ((np.zeros((2, 2), bool), "dtype bool"), (np.zeros((2, 2, 5), np.uint8), r"shape \(2, 2, 5\)"),
                       (np.zeros((0, 4), np.uint8), r"shape \(0, 4\)"), (np.array([[np.inf]]), "NaN or infinity")):
        with pytest.raises(InvalidInputError, match=match):
            for_display(bad, "photo")


def test_shrink_is_the_mean_of_boxes():
    # pixel (i, j) is the mean of rows [b_i, b_i+1) and columns [c_j, c_j+1), b_i = round(i n / n')
    rng = np.random.default_rng(1)
    a = rng.integers(0, 256, (97, 131, 3)).astype(np.uint8)
    s = shrink(a, 20)                                            # k = 7: 14 x 19
    assert s.shape == (14, 19, 3) and s.dtype == np.uint8
    rows, cols = (np.rint(np.arange(m + 1) * n / m).astype(int) for n, m in ((97, 14), (131, 19)))
    for i in range(14):
        for j in range(19):
            box = a[rows[i]:rows[i + 1], cols[j]:cols[j + 1]].reshape(-1, 3).mean(axis=0)
            assert np.abs(s[i, j] - box).max() <= 0.5
    even = rng.integers(0, 256, (960, 1280)).astype(np.uint8)   # k = 4 divides both sides: plain 4 x 4 boxes
    np.testing.assert_allclose(shrink(even, 320), even.reshape(240, 4, 320, 4).mean(axis=(1, 3)), atol=0.5)
    small = a[:20, :20]
    assert shrink(small, 20) is small


@pytest.mark.parametrize("shape,side", [((1000, 7), 480), ((3, 5000), 480), ((4001, 3001), 480), ((13, 17), 4)])
def test_shrink_spans_the_whole_image(shape, side):
    # every source pixel is in exactly one box; the boxes are k or k +- 1 wide
    a = np.ones(shape, np.uint8)
    s = shrink(a, side)
    k = -(-max(shape) // side)
    assert max(s.shape) <= side and s.shape == tuple(-(-n // k) for n in shape)
    assert (s == 1).all()
    ramp = np.tile(np.arange(shape[1]) % 256, (shape[0], 1)).astype(np.uint8)
    centres = shrink(ramp, side)[0].astype(float)
    bounds = np.rint(np.linspace(0, shape[1], s.shape[1] + 1))
    expect = [(ramp[0, int(lo):int(hi)]).mean() for lo, hi in zip(bounds[:-1], bounds[1:])]
    assert np.abs(centres - expect).max() <= 0.5
