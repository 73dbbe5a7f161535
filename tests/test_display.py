"""camcal._display: photos as 8-bit gray or RGB for drawings and thumbnails."""

import numpy as np
import pytest

import camcal
from camcal import io
from camcal._display import for_display, read_thumbnail, shrink
from camcal.errors import InvalidInputError


def _luma(rgb):
    """The detector's BT.601 luma of 8-bit RGB (fixed point, as in Rust)."""
    r, g, b = (rgb[..., k].astype(np.uint32) for k in range(3))
    return ((299 * r + 587 * g + 114 * b + 500) // 1000).astype(np.uint8)


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
@pytest.mark.parametrize("top", [255, 1023, 4095, 40000, 65535])
def test_16_bit_is_brought_to_8_bits_as_the_detector_does(tmp_path, top, channels):
    # the detector's conversion (Rust, read_image) is the reference: the shift is taken over the colour
    # channels (not alpha); its luma of the 8-bit colours is the detector's image
    rng = np.random.default_rng(top)
    a = rng.integers(0, top + 1, (48, 64, channels)).astype(np.uint16)
    a[0, 0, 0] = top
    if channels in (2, 4):
        a[..., -1] = 65535                                    # alpha: not counted in the shift
    path = io.write_png(tmp_path / "deep.png", a.squeeze())
    shown = for_display(camcal.read_image_native(path))
    assert shown.shape == ((48, 64) if channels < 3 else (48, 64, 3))
    np.testing.assert_array_equal(shown if channels < 3 else _luma(shown), camcal.read_image(path))
    np.testing.assert_array_equal(read_thumbnail(path, 64), shown)   # read whole: the same conversion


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


def _bounds(n, m):
    """b_i = round(i n / m), halves up."""
    return [(2 * i * n + m) // (2 * m) for i in range(m + 1)]


def test_shrink_is_the_mean_of_boxes():
    # pixel (i, j) is the mean of rows [b_i, b_i+1) and columns [c_j, c_j+1), b_i = round(i n / n')
    rng = np.random.default_rng(1)
    a = rng.integers(0, 256, (97, 131, 3)).astype(np.uint8)
    s = shrink(a, 20)                                            # k = 7: 14 x 19
    assert s.shape == (14, 19, 3) and s.dtype == np.uint8
    rows, cols = (_bounds(n, m) for n, m in ((97, 14), (131, 19)))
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
    bounds = _bounds(shape[1], s.shape[1])
    expect = [(ramp[0, lo:hi]).mean() for lo, hi in zip(bounds[:-1], bounds[1:])]
    assert np.abs(centres - expect).max() <= 0.5


def test_shrink_checks_its_arguments():
    for image, side, match in ((np.zeros((4, 4), np.uint16), 2, "dtype uint16"), (np.zeros(4, np.uint8), 2, r"\(4,\)"),
                               (np.zeros((4, 4), np.uint8), 0, "max_side=0"),
                               (np.zeros((4, 4), np.uint8), 2.5, "max_side=2.5"),
                               (np.zeros((4, 4), np.uint8), 2 ** 64, "max_side=1844")):
        with pytest.raises(InvalidInputError, match=match):
            shrink(image, side)
    strided = np.arange(40 * 60, dtype=np.uint32).astype(np.uint8).reshape(40, 60)[::2, ::-1]  # not contiguous
    np.testing.assert_array_equal(shrink(strided, 10), shrink(np.ascontiguousarray(strided), 10))
    one = np.full((1, 1000, 3), 9, np.uint8)
    assert shrink(one, 100).shape == (1, 100, 3) and (shrink(one, 100) == 9).all()


def test_a_jpeg_thumbnail_is_decoded_small(tmp_path, shared_data):
    # libjpeg's scaled inverse DCT (3/8 of 1280 x 960: 480 x 360) is close to an area-average of the
    # whole decode; a 1/8 decode that is still too large is shrunk after it
    cv2 = pytest.importorskip("cv2")
    photo = sorted((shared_data / "gopro_wide").glob("*.jpg"))
    thumb = read_thumbnail(photo[0], 480)
    whole = cv2.imread(str(photo[0]))[..., ::-1]
    assert thumb.shape == (360, 480, 3)
    area = cv2.resize(whole, (480, 360), interpolation=cv2.INTER_AREA).astype(int)
    assert np.abs(thumb.astype(int) - area).mean() < 2.0
    assert read_thumbnail(photo[0], 100).shape == (60, 80, 3)    # 1/8: 160 x 120, then boxes of 2
    gray = tmp_path / "gray.jpg"
    assert cv2.imwrite(str(gray), cv2.cvtColor(np.ascontiguousarray(whole[..., ::-1]), cv2.COLOR_BGR2GRAY))
    assert read_thumbnail(gray, 480).shape == (360, 480)
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(photo[0].read_bytes()[:5000])
    with pytest.raises(camcal.ImageError, match="cut.jpg"):
        read_thumbnail(cut, 480)


def test_read_thumbnails_leaves_out_only_what_cannot_be_read(tmp_path):
    good = io.write_png(tmp_path / "a.png", np.full((40, 60), 7, np.uint8))
    (tmp_path / "bad.png").write_bytes(b"not a png")
    thumbs = camcal._display.read_thumbnails([good, tmp_path / "bad.png", tmp_path / "gone.png"], 30)
    assert thumbs[0].shape == (20, 30) and (thumbs[0] == 7).all() and thumbs[1:] == [None, None]
    with pytest.raises(InvalidInputError):                       # not a file problem: raised
        camcal._display.read_thumbnails([good], -1)
