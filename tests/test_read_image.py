"""camcal.read_image: JPEG luma by libjpeg-turbo's decoder, other formats and
broken files through the general decoder."""

import os
import re

import numpy as np
import pytest

import camcal
from camcal.errors import ImageError

cv2 = pytest.importorskip("cv2")


def _photo(colour):
    """A rendered board (blur, noise), optionally with colour."""
    K = np.array([[560.0, 0, 319.5], [0, 560, 239.5], [0, 0, 1]])
    image, _ = camcal.synth.render_chessboard((9, 6), 0.03, (640, 480), K, np.zeros(5), [0.2, -0.3, 0.1],
                                              [-0.12, -0.08, 0.5], blur=1.0, noise=2.0, seed=3)
    if colour:
        ramp = np.linspace(0, 60, image.shape[1]).astype(np.uint8)
        image = np.dstack([image, np.clip(image.astype(int) + ramp, 0, 255).astype(np.uint8), image[:, ::-1]])
    return image


@pytest.mark.parametrize("colour", [False, True])
@pytest.mark.parametrize("progressive", [False, True])
def test_jpeg_luma_is_what_cv2_reads(tmp_path, colour, progressive):
    path = tmp_path / "photo.jpg"
    params = [cv2.IMWRITE_JPEG_QUALITY, 85, cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)]
    assert cv2.imwrite(str(path), _photo(colour), params)
    ours = camcal.read_image(path)
    theirs = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    assert ours.shape == theirs.shape == (480, 640) and ours.dtype == np.uint8
    # Both are libjpeg's integer inverse DCT of the luma, bit for bit.
    np.testing.assert_array_equal(ours, theirs)


# Image sizes that end inside a block and inside an MCU, every chroma
# sampling cv2 writes, restart markers, optimised tables, extreme qualities.
JPEG_VARIANTS = [
    ((641, 479), []),
    ((7, 5), []),
    ((1, 1), []),
    ((333, 17), [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]),
    ((250, 131), [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_422]),
    ((250, 131), [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_440]),
    ((250, 131), [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_411]),
    ((300, 200), [cv2.IMWRITE_JPEG_RST_INTERVAL, 3]),
    ((300, 200), [cv2.IMWRITE_JPEG_OPTIMIZE, 1, cv2.IMWRITE_JPEG_PROGRESSIVE, 1]),
    ((300, 200), [cv2.IMWRITE_JPEG_QUALITY, 100]),
    ((300, 200), [cv2.IMWRITE_JPEG_QUALITY, 5, cv2.IMWRITE_JPEG_PROGRESSIVE, 1]),
]


@pytest.mark.parametrize("size, params", JPEG_VARIANTS)
@pytest.mark.parametrize("colour", [False, True])
def test_jpeg_variants_decode_as_cv2_does(tmp_path, size, params, colour):
    photo = cv2.resize(_photo(colour), size, interpolation=cv2.INTER_AREA)
    # High contrast at every scale (strong AC terms, pixels at 0 and 255).
    photo[::3, ::5] = 255
    photo[1::4, ::7] = 0
    path = tmp_path / "variant.jpg"
    assert cv2.imwrite(str(path), photo, params)
    ours, theirs = camcal.read_image(path), cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    assert ours.shape == theirs.shape == size[::-1]
    np.testing.assert_array_equal(ours, theirs)


def test_rgb_coded_jpeg_is_converted_to_luma(tmp_path):
    # An RGB-coded JPEG (no YCbCr transform): its first component is red,
    # not luma; libjpeg's own conversion gives cv2's gray.
    Image = pytest.importorskip("PIL.Image")
    rgb = np.zeros((40, 56, 3), np.uint8)
    rgb[:, :28] = [200, 30, 90]
    rgb[:, 28:] = [20, 220, 60]
    path = tmp_path / "rgb.jpg"
    Image.fromarray(rgb).save(path, keep_rgb=True, quality=95)
    ours, theirs = camcal.read_image(path), cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    np.testing.assert_array_equal(ours, theirs)
    assert abs(int(ours[20, 5]) - round(0.299 * 200 + 0.587 * 30 + 0.114 * 90)) <= 2


def test_large_jpeg_streams_and_matches_cv2(tmp_path):
    # Beyond 16.7 MP the luma streams through libjpeg's own output (the
    # whole image's coefficients are not held); the pixels are the same.
    rng = np.random.default_rng(2)
    tile = cv2.resize(_photo(True), (512, 512))
    photo = np.tile(tile, (9, 9, 1))[:4200, :4100]
    photo[::97] = rng.integers(0, 256, photo[::97].shape, dtype=np.uint8)
    path = tmp_path / "large.jpg"
    assert cv2.imwrite(str(path), photo, [cv2.IMWRITE_JPEG_QUALITY, 90])
    ours, theirs = camcal.read_image(path), cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    assert ours.shape == (4200, 4100)
    np.testing.assert_array_equal(ours, theirs)


def test_a_batch_reuses_its_coefficient_store_exactly(tmp_path):
    # The batch reader keeps the coefficients of one file for the next on
    # the same thread: files of other sizes and codings, and a damaged one
    # between them, must come out as each file alone does.
    from camcal import _camcal

    paths = []
    for k, (size, params) in enumerate(JPEG_VARIANTS * 2):
        path = tmp_path / f"{k:02d}.jpg"
        assert cv2.imwrite(str(path), cv2.resize(_photo(k % 2 == 0), size), params)
        paths.append(str(path))
    ok, buf = cv2.imencode(".jpg", _photo(True))
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(buf.tobytes()[: len(buf) // 2])
    paths.insert(5, str(broken))
    job = _camcal.start_detect_chessboard_files(paths, (9, 6), False, True)
    results, images = job.results(), job.images()
    assert results[5][0] == "error" and "truncated" in results[5][1]
    for path, image in zip(paths, images):
        if path != str(broken):
            np.testing.assert_array_equal(image, cv2.imread(path, cv2.IMREAD_GRAYSCALE), err_msg=path)


def test_jpeg_photos_match_cv2(shared_data):
    photos = sorted(shared_data.glob("*/*.jpg"))
    assert len(photos) >= 60
    for f in photos:
        ours, theirs = camcal.read_image(f), cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        np.testing.assert_array_equal(ours, theirs, err_msg=str(f))


def test_broken_jpeg_names_the_file(tmp_path):
    good = tmp_path / "good.jpg"
    cv2.imwrite(str(good), _photo(False))
    data = good.read_bytes()
    garbled = tmp_path / "garbled.jpg"
    garbled.write_bytes(data[:600] + bytes(b ^ 0x5A for b in data[600:2000]) + data[2000:])
    header_only = tmp_path / "header_only.jpg"
    header_only.write_bytes(data[:2] + b"not a jpeg at all")
    for path in (garbled, header_only):
        try:
            image = camcal.read_image(path)
        except ImageError as e:
            assert path.name in str(e)
        else:  # a decoder may conceal damage; it must still be a whole image
            assert image.shape == (480, 640)


def test_an_empty_or_unknown_file_says_which_and_what(tmp_path):
    # Every reading error starts with the file ("skipping <file>: ..." in the CLI); an empty file says so
    # rather than "The image format could not be determined".
    (tmp_path / "empty.png").write_bytes(b"")
    (tmp_path / "note.jpg").write_text("not an image")
    for read in (camcal.read_image, camcal.read_image_native):
        with pytest.raises(ImageError, match=r"^.*empty\.png: the file is empty \(0 bytes\)"):
            read(tmp_path / "empty.png")
        with pytest.raises(ImageError, match=r"^.*note\.jpg: not an image camcal reads: its content is not JPEG, "
                                             r"PNG, TIFF or BMP"):
            read(tmp_path / "note.jpg")
        with pytest.raises(ImageError, match=r"^.*missing\.png: cannot open it: "):
            read(tmp_path / "missing.png")
    found = camcal.detect_chessboard_files([tmp_path / "empty.png"], (9, 6))
    assert isinstance(found[0], ImageError) and str(found[0]).startswith(str(tmp_path / "empty.png") + ": ")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs named pipes")
def test_a_pipe_a_device_a_folder_or_a_huge_file_is_refused_before_reading(tmp_path):
    # A read of a pipe would block for ever, /dev/zero never ends, and a
    # sparse 10 GB file would fill the memory: each is refused by what the
    # file is, before any byte is read.
    os.mkfifo(tmp_path / "pipe.jpg")
    (tmp_path / "zero.jpg").symlink_to("/dev/zero")
    (tmp_path / "folder.png").mkdir()
    with open(tmp_path / "huge.jpg", "wb") as f:
        f.truncate((1 << 30) + 1)  # sparse: no disk used
    cases = {"pipe.jpg": "not a regular file", "zero.jpg": "not a regular file", "folder.png": "it is a folder",
             "huge.jpg": "larger than 1 GiB"}
    for name, why in cases.items():
        for read in (camcal.read_image, camcal.read_image_native, camcal.read_orientation):
            with pytest.raises(ImageError, match=rf"^.*{re.escape(name)}: .*{why}"):
                read(tmp_path / name)
    found = camcal.detect_chessboard_files([tmp_path / n for n in cases], (9, 6))
    assert all(isinstance(f, ImageError) for f in found)


@pytest.mark.parametrize("ext", [".bmp", ".tiff"])
def test_a_truncated_bmp_or_tiff_says_so(tmp_path, ext):
    whole = tmp_path / f"whole{ext}"
    cv2.imwrite(str(whole), _photo(False))
    data = whole.read_bytes()
    cut = tmp_path / f"cut{ext}"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ImageError, match=rf"cut\{ext}: the image data ends early \(a truncated file\)"):
        camcal.read_image(cut)


def test_a_jpeg_cut_within_its_header_is_truncated(tmp_path):
    good = tmp_path / "good.jpg"
    cv2.imwrite(str(good), _photo(False))
    data = good.read_bytes()
    # an APP1 segment holding a whole small JPEG, as an EXIF thumbnail does (its own end marker)
    ok, thumb = cv2.imencode(".jpg", np.zeros((16, 16), np.uint8))
    app1 = b"\xff\xe1" + (len(thumb) + 2).to_bytes(2, "big") + thumb.tobytes()
    (tmp_path / "thumb.jpg").write_bytes(data[:2] + app1 + data[2:][:60])
    for cut in (10, 100, "thumb"):
        path = tmp_path / f"cut{cut}.jpg"
        path.write_bytes(good.read_bytes()[:cut] if cut != "thumb" else (tmp_path / "thumb.jpg").read_bytes())
        for read in (camcal.read_image, camcal.read_image_native):
            with pytest.raises(ImageError, match=rf"cut{cut}\.jpg: the JPEG data ends early \(a truncated file\)"):
                read(path)


def test_truncated_jpeg_does_not_crash(tmp_path):
    good = tmp_path / "good.jpg"
    cv2.imwrite(str(good), _photo(True))
    data = good.read_bytes()
    for cut in (3, 200, len(data) // 2, len(data) - 2):
        path = tmp_path / f"cut{cut}.jpg"
        path.write_bytes(data[:cut])
        try:
            image = camcal.read_image(path)
        except ImageError as e:
            assert path.name in str(e)
        else:
            assert image.shape == (480, 640)


@pytest.mark.parametrize("progressive", [False, True])
def test_cut_jpeg_is_an_error_that_says_so(tmp_path, progressive):
    # Decoders patch a cut-off JPEG with gray; those pixels are not the
    # photo's, so the file is refused with a message that says why.
    ok, buf = cv2.imencode(".jpg", _photo(True), [cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)])
    path = tmp_path / "cut.jpg"
    path.write_bytes(buf.tobytes()[: len(buf) // 2])
    with pytest.raises(ImageError, match=r"cut\.jpg: the JPEG data ends early \(a truncated file\)"):
        camcal.read_image(path)


def test_progressive_jpeg_cut_between_scans_is_truncated(tmp_path):
    # Cut right before a scan's marker, libjpeg sees no damage (it would
    # show the image at the precision received); the luma is incomplete,
    # so the file is refused as truncated.
    ok, buf = cv2.imencode(".jpg", _photo(True), [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
    data = buf.tobytes()
    starts = [i for i in range(len(data) - 1) if data[i:i + 2] == b"\xff\xda"]
    assert len(starts) >= 5
    for k, cut in enumerate(starts[1:]):
        path = tmp_path / f"cut{k}.jpg"
        path.write_bytes(data[:cut])
        with pytest.raises(ImageError, match=r"ends early \(a truncated file\)"):
            camcal.read_image(path)
    # With its end marker the same data is a complete file of fewer scans
    # (as an encoder may write): read as cv2 reads it.
    path = tmp_path / "fewer_scans.jpg"
    path.write_bytes(data[: starts[-2]] + b"\xff\xd9")
    np.testing.assert_array_equal(camcal.read_image(path), cv2.imread(str(path), cv2.IMREAD_GRAYSCALE))


@pytest.mark.parametrize("progressive", [False, True])
def test_jpeg_without_its_end_marker_reads(tmp_path, progressive):
    # Some grabbers leave off the final FF D9; the image data is complete.
    ok, buf = cv2.imencode(".jpg", _photo(True), [cv2.IMWRITE_JPEG_PROGRESSIVE, int(progressive)])
    path = tmp_path / "no_eoi.jpg"
    path.write_bytes(buf.tobytes()[:-2])
    whole = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    assert np.abs(camcal.read_image(path).astype(int) - whole).max() <= 1


def test_corrupt_jpeg_data_is_called_corrupt(tmp_path, shared_data):
    # 500 zero bytes in the middle of a photo's data: a bad Huffman code
    # (not every such change is detectable; this one is).
    ok, buf = cv2.imencode(".jpg", cv2.imread(str(shared_data / "boofcv_sony_chess" / "frame01.jpg")))
    data = buf.tobytes()
    path = tmp_path / "zeros.jpg"
    path.write_bytes(data[: len(data) // 2] + bytes(500) + data[len(data) // 2 + 500 :])
    with pytest.raises(ImageError, match=r"zeros\.jpg: the JPEG data is corrupt"):
        camcal.read_image(path)


def test_jpeg_with_harmless_warning_still_reads(tmp_path):
    # Junk bytes between the image data and the end marker (some cameras
    # write them): libjpeg warns, the pixels are intact, the file is read.
    ok, buf = cv2.imencode(".jpg", _photo(False))
    data = buf.tobytes()
    assert data.endswith(b"\xff\xd9")
    path = tmp_path / "junk.jpg"
    path.write_bytes(data[:-2] + b"\x00junk" * 4 + b"\xff\xd9")
    ours, theirs = camcal.read_image(path), cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    assert ours.shape == theirs.shape == (480, 640)
    assert np.abs(ours.astype(int) - theirs).max() <= 1


@pytest.mark.parametrize("ext", ["png", "bmp", "tiff"])
def test_colour_files_use_the_luma_of_cv2(tmp_path, ext):
    path = tmp_path / f"photo.{ext}"
    assert cv2.imwrite(str(path), _photo(True))
    ours, theirs = camcal.read_image(path), cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    # BT.601 weights, as a JPEG's Y and cv2's conversion (rounding apart).
    assert np.abs(ours.astype(int) - theirs).max() <= 1


def test_mutated_jpegs_decode_or_raise_image_error(tmp_path):
    # Random byte changes and truncations of a progressive JPEG: each file
    # is either decoded to an image of the right size or refused with an
    # ImageError; nothing else (no panic, no crash, no hang).
    rng = np.random.default_rng(1)
    ok, buf = cv2.imencode(".jpg", _photo(False), [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
    data = bytearray(buf.tobytes())
    path = tmp_path / "mutated.jpg"
    for k in range(200):
        m = bytearray(data)
        for _ in range(int(rng.integers(1, 20))):
            m[int(rng.integers(2, len(m)))] = int(rng.integers(0, 256))
        if k % 3 == 0:
            m = m[: int(rng.integers(2, len(m)))]
        path.write_bytes(bytes(m))
        try:
            image = camcal.read_image(path)
        except ImageError as e:
            assert path.name in str(e)
        else:
            assert image.dtype == np.uint8 and image.ndim == 2


@pytest.mark.parametrize("factor", [4, 16])
def test_10_and_12_bit_data_detect_like_8_bit(shared_data, tmp_path, factor):
    # Machine-vision cameras store 10- or 12-bit samples in 16-bit files;
    # read_image shifts by the significant bits (2 and 4 here), not by 8.
    frames = sorted((shared_data / "boofcv_sony_chess").glob("*.jpg"))
    assert len(frames) == 13
    paths = []
    for f in frames:
        gray = camcal.read_image(f)
        paths.append(tmp_path / f"{f.stem}.png")
        assert cv2.imwrite(str(paths[-1]), gray.astype(np.uint16) * factor)
        np.testing.assert_array_equal(camcal.read_image(paths[-1]), gray)
    eight = camcal.detect_chessboard_files(frames, (4, 6))
    deep = camcal.detect_chessboard_files(paths, (4, 6))
    assert all(d is not None and d.complete for d in deep)
    for a, b in zip(eight, deep):
        assert np.abs(a.corners - b.corners).max() <= 0.05


def test_full_range_16_bit_is_scaled_as_before(tmp_path):
    # Full-range data keeps the rounded division by 257; colour becomes luma.
    ramp = np.linspace(0, 65535, 640 * 4).astype(np.uint16).reshape(4, 640)
    cv2.imwrite(str(tmp_path / "g.png"), ramp)
    np.testing.assert_array_equal(camcal.read_image(tmp_path / "g.png"), (ramp.astype(int) + 128) // 257)
    cv2.imwrite(str(tmp_path / "c.png"), np.dstack([ramp, ramp, ramp]))
    np.testing.assert_array_equal(camcal.read_image(tmp_path / "c.png"), (ramp.astype(int) + 128) // 257)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("channels", [1, 3, 4])
def test_read_image_native_keeps_channels_and_depth(tmp_path, dtype, channels):
    rng = np.random.default_rng(1)
    img = rng.integers(0, np.iinfo(dtype).max, (30, 40, channels), endpoint=True).astype(dtype).squeeze()
    for suffix in (".png", ".tif"):
        path = tmp_path / f"img{suffix}"
        assert cv2.imwrite(str(path), img)
        ours = camcal.read_image_native(path)
        want = img if channels == 1 else cv2.cvtColor(img, cv2.COLOR_BGR2RGB if channels == 3 else cv2.COLOR_BGRA2RGBA)
        assert ours.dtype == dtype
        np.testing.assert_array_equal(ours, want)
        out = tmp_path / f"out{suffix}.png"
        camcal.io.write_png(out, ours)
        np.testing.assert_array_equal(camcal.read_image_native(out), ours)


@pytest.mark.parametrize("size, params", JPEG_VARIANTS)
def test_colour_jpeg_variants_read_natively_as_cv2_does(tmp_path, size, params):
    photo = cv2.resize(_photo(True), size, interpolation=cv2.INTER_AREA)
    photo[::3, ::5] = 255
    photo[1::4, ::7] = 0
    path = tmp_path / "variant.jpg"
    assert cv2.imwrite(str(path), photo, params)
    ours, theirs = camcal.read_image_native(path), cv2.imread(str(path))[..., ::-1]
    assert ours.shape == theirs.shape == (size[1], size[0], 3)
    np.testing.assert_array_equal(ours, theirs)


def test_colour_photos_read_natively_as_cv2_does(shared_data):
    for folder in ("boofcv_sony_chess", "gopro_wide", "wide_11x8"):
        for f in sorted((shared_data / folder).glob("*.jpg"))[:3]:
            np.testing.assert_array_equal(camcal.read_image_native(f), cv2.imread(str(f))[..., ::-1], err_msg=str(f))


def test_read_image_native_jpeg(tmp_path):
    path = tmp_path / "photo.jpg"
    assert cv2.imwrite(str(path), _photo(True), [cv2.IMWRITE_JPEG_QUALITY, 95])
    rgb = camcal.read_image_native(path)
    theirs = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
    assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb, theirs)  # libjpeg's RGB, as cv2.imread
    assert cv2.imwrite(str(path), _photo(False))
    np.testing.assert_array_equal(camcal.read_image_native(path), camcal.read_image(path))
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ImageError, match="cut.jpg"):
        camcal.read_image_native(cut)


@pytest.mark.parametrize("colour", [False, True])
def test_a_jpeg_header_claiming_a_huge_image_is_refused_before_allocating(tmp_path, colour):
    # A 640x480 JPEG whose frame header says 65500 x 65500. read_image_native
    # decoded it (12.9 GB of invented pixels, or an abort); now both readers
    # refuse it at the header, as read_image did.
    data = bytearray(cv2.imencode(".jpg", _photo(colour))[1].tobytes())
    sof = data.index(b"\xff\xc0")
    data[sof + 5:sof + 9] = (65500).to_bytes(2, "big") * 2  # height, width
    path = tmp_path / "huge.jpg"
    path.write_bytes(bytes(data))
    for read in (camcal.read_image, camcal.read_image_native):
        with pytest.raises(ImageError, match="huge.jpg: cannot decode it: its header claims more pixels than camcal "
                                             "decodes"):
            read(path)


def test_a_float_tiff_is_named_as_what_camcal_does_not_read(tmp_path):
    path = tmp_path / "depth.tif"
    assert cv2.imwrite(str(path), np.linspace(0, 1, 48 * 64, dtype=np.float32).reshape(48, 64))
    for read in (camcal.read_image, camcal.read_image_native):
        with pytest.raises(ImageError, match="depth.tif: cannot decode it: .*; camcal reads 8- and 16-bit gray or "
                                             r"colour .* \(convert it"):
            read(path)


def test_a_gray_palette_image_reads_as_gray(tmp_path):
    # cv2.imwrite stores a gray image as BMP with a gray palette; OpenCV reads it back gray, and so does
    # camcal (gray in, gray out of `camcal undistort`). A palette of colours stays colour.
    Image = pytest.importorskip("PIL.Image")  # (matplotlib's dependency)
    gray = cv2.resize(_photo(False), (64, 48), interpolation=cv2.INTER_AREA)
    assert cv2.imwrite(str(tmp_path / "g.bmp"), gray)
    assert cv2.imread(str(tmp_path / "g.bmp"), cv2.IMREAD_UNCHANGED).ndim == 2
    np.testing.assert_array_equal(camcal.read_image_native(tmp_path / "g.bmp"), gray)
    p = Image.fromarray(gray).convert("P", palette=Image.Palette.ADAPTIVE, colors=256)
    p.putpalette([v for k in range(256) for v in (k, k, k)])   # a gray palette: index k is gray k
    p.save(tmp_path / "g.png")
    assert camcal.read_image_native(tmp_path / "g.png").shape == (48, 64)
    np.testing.assert_array_equal(camcal.read_image_native(tmp_path / "g.png"), np.asarray(p))
    p.save(tmp_path / "ga.png", transparency=0)                  # index 0 transparent: gray + alpha
    ga = camcal.read_image_native(tmp_path / "ga.png")
    assert ga.shape == (48, 64, 2)
    np.testing.assert_array_equal(ga[..., 1], np.where(np.asarray(p) == 0, 0, 255))
    p.putpalette([v for k in range(256) for v in (k, 255 - k, 7)])  # colours: stays RGB
    p.save(tmp_path / "c.png")
    np.testing.assert_array_equal(camcal.read_image_native(tmp_path / "c.png"), np.asarray(p.convert("RGB")))
    colour = cv2.resize(_photo(True), (64, 48))
    assert cv2.imwrite(str(tmp_path / "c.bmp"), colour)        # 24-bit: no palette
    np.testing.assert_array_equal(camcal.read_image_native(tmp_path / "c.bmp"), colour[..., ::-1])


def test_a_damaged_png_is_named_in_plain_words(tmp_path):
    # a checksum that does not match: the PNG decoder's chunk named by its type, not as a Rust struct
    path = tmp_path / "crc.png"
    camcal.io.write_png(path, np.arange(48 * 64, dtype=np.uint32).reshape(48, 64).astype(np.uint8))
    data = bytearray(path.read_bytes())
    at = data.index(b"IDAT")
    length = int.from_bytes(data[at - 4:at], "big")
    data[at + 4 + length] ^= 0xFF                              # the chunk's CRC: it no longer matches
    path.write_bytes(bytes(data))
    for read in (camcal.read_image, camcal.read_image_native):
        with pytest.raises(ImageError) as e:
            read(path)
        assert "crc.png" in str(e.value) and "IDAT" in str(e.value) and "ChunkType {" not in str(e.value), e.value
