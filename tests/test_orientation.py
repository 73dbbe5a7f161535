"""EXIF orientation: read from JPEG, PNG and TIFF structures, never applied,
and named where photos used carry one (the calibration fits the stored
pixels, not the turned image a viewer shows)."""

import json
import struct
import zlib

import numpy as np
import pytest

import camcal
from camcal.cli import main

cv2 = pytest.importorskip("cv2")


def exif(value: int, big: bool = False) -> bytes:
    """A TIFF structure whose first directory holds Orientation = value."""
    e = ">" if big else "<"
    entries = [(271, 2, 4, b"cam\0"), (274, 3, 1, struct.pack(e + "H", value) + b"\0\0")]
    ifd = struct.pack(e + "H", len(entries)) + b"".join(
        struct.pack(e + "HHI", tag, kind, n) + data for tag, kind, n, data in entries) + b"\0\0\0\0"
    return (b"MM\0*" if big else b"II*\0") + struct.pack(e + "I", 8) + ifd


def tag_jpeg(src, dst, value, big=False):
    """``src`` with an Exif APP1 segment (orientation ``value``) after its SOI."""
    data = src.read_bytes()
    app1 = b"Exif\0\0" + exif(value, big)
    dst.write_bytes(data[:2] + b"\xff\xe1" + struct.pack(">H", len(app1) + 2) + app1 + data[2:])
    return dst


def tag_png(src, dst, value):
    """``src`` with an eXIf chunk (orientation ``value``) after its IHDR."""
    data = src.read_bytes()
    body = exif(value, big=True)
    chunk = struct.pack(">I", len(body)) + b"eXIf" + body + struct.pack(">I", zlib.crc32(b"eXIf" + body))
    dst.write_bytes(data[:33] + chunk + data[33:])  # signature 8 + IHDR 25
    return dst


@pytest.fixture
def sony(shared_data):
    return sorted((shared_data / "boofcv_sony_chess").glob("*.jpg"))


def test_the_tag_is_read_as_opencv_reads_it_and_never_applied(sony, tmp_path):
    for value, big in [(6, False), (8, True), (3, False)]:
        path = tag_jpeg(sony[0], tmp_path / f"o{value}.jpg", value, big)
        assert camcal.read_orientation(path) == value
        shown = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)  # turned by OpenCV: the tag is a real one
        stored = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_IGNORE_ORIENTATION)
        turn = {6: cv2.ROTATE_90_CLOCKWISE, 8: cv2.ROTATE_90_COUNTERCLOCKWISE, 3: cv2.ROTATE_180}[value]
        np.testing.assert_array_equal(shown, cv2.rotate(stored, turn))
        np.testing.assert_array_equal(camcal.read_image(path), stored)
    assert camcal.read_orientation(sony[0]) == 1


def test_where_other_writers_put_the_tag(sony, tmp_path):
    # A stray byte between JPEG segments (libjpeg skips it), the eXIf chunk after the image data: cv2 turns both.
    data = tag_jpeg(sony[0], tmp_path / "t.jpg", 6).read_bytes()
    junk = tmp_path / "junk.jpg"
    junk.write_bytes(data[:2] + b"\0" + data[2:])
    img = (np.arange(12 * 16).reshape(12, 16) % 251).astype(np.uint8)
    assert cv2.imwrite(str(tmp_path / "plain.png"), img)
    late = tmp_path / "late.png"
    plain = (tmp_path / "plain.png").read_bytes()
    body = exif(6, big=True)
    chunk = struct.pack(">I", len(body)) + b"eXIf" + body + struct.pack(">I", zlib.crc32(b"eXIf" + body))
    late.write_bytes(plain[:-12] + chunk + plain[-12:])  # before IEND
    for path in (junk, late):
        assert camcal.read_orientation(path) == 6, path.name
        shown = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        stored = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_IGNORE_ORIENTATION)
        np.testing.assert_array_equal(shown, cv2.rotate(stored, cv2.ROTATE_90_CLOCKWISE), err_msg=path.name)


def test_png_and_tiff_tags(tmp_path):
    img = (np.arange(12 * 16).reshape(12, 16) % 251).astype(np.uint8)
    assert cv2.imwrite(str(tmp_path / "plain.png"), img)
    png = tag_png(tmp_path / "plain.png", tmp_path / "tagged.png", 8)
    assert camcal.read_orientation(png) == 8
    np.testing.assert_array_equal(camcal.read_image(png), img)  # the PNG still decodes, unturned
    assert camcal.read_orientation(tmp_path / "plain.png") == 1
    tiff = tmp_path / "bare.tif"
    tiff.write_bytes(exif(5))  # the structure alone: the tag is read, the file is no image
    assert camcal.read_orientation(tiff) == 5
    with pytest.raises(camcal.ImageError, match="no/such.jpg"):
        camcal.read_orientation("no/such.jpg")


def test_the_undistort_read_gives_the_image_and_its_tag_from_one_read(sony, tmp_path):
    from camcal.undistort import _read_native_oriented

    for path, value in ((tag_jpeg(sony[0], tmp_path / "turned.jpg", 3), 3), (sony[0], 1)):
        image, orientation = _read_native_oriented(path)
        assert orientation == value == camcal.read_orientation(path)
        np.testing.assert_array_equal(image, camcal.read_image_native(path))
    with pytest.raises(camcal.ImageError, match="no/such.jpg"):
        _read_native_oriented("no/such.jpg")


def test_detections_carry_it(sony, tmp_path):
    path = tag_jpeg(sony[0], tmp_path / "turned.jpg", 6)
    turned, plain = camcal.detect_chessboard_files([path, sony[0]], (4, 6))
    assert (turned.orientation, plain.orientation) == (6, 1)
    np.testing.assert_array_equal(turned.corners, plain.corners)  # found in the stored pixels
    assert camcal.detect_chessboard(camcal.read_image(path), (4, 6)).orientation == 1


def test_commands_say_when_photos_used_are_turned(sony, tmp_path, capsys):
    photos = tmp_path / "photos"
    photos.mkdir()
    for k, f in enumerate(sony):
        if k in (2, 5):
            tag_jpeg(f, photos / f.name, 6)
        else:
            (photos / f.name).write_bytes(f.read_bytes())
    assert main(["calibrate", str(photos), "--pattern", "4x6", "--square", "30mm", "--model", "radial3",
                 "-o", str(tmp_path / "cam.json")]) == 0
    err = capsys.readouterr().err
    assert f"{sony[2].name} and 1 more of the 13 photos used are marked by EXIF to be shown turned" in err
    assert err.count("marked by EXIF") == 1
    assert "orientation 6: turn 90 degrees clockwise" in err and "IMREAD_IGNORE_ORIENTATION" in err
    plain = tmp_path / "plain"
    plain.mkdir()
    for f in sony:
        (plain / f.name).write_bytes(f.read_bytes())
    assert main(["calibrate", str(plain), "--pattern", "4x6", "--square", "30mm", "--model", "radial3",
                 "-o", str(tmp_path / "plain.json")]) == 0
    assert "EXIF" not in capsys.readouterr().err
    a, b = camcal.load(tmp_path / "cam.json"), camcal.load(tmp_path / "plain.json")
    np.testing.assert_allclose(a.K, b.K, rtol=1e-12)  # the same pixels, the same calibration
    assert any("marked by EXIF" in w for w in a.meta["warnings"])  # the file says so too (and the report)
    assert not any("EXIF" in w for w in b.meta["warnings"])

    assert main(["detect", str(photos), "--pattern", "4x6", "-o", str(tmp_path / "corners.json")]) == 0
    assert capsys.readouterr().err.count("marked by EXIF") == 1
    images = json.loads((tmp_path / "corners.json").read_text())["images"]
    assert [im["orientation"] for im in images] == [6 if k in (2, 5) else 1 for k in range(len(sony))]

    assert main(["undistort", str(tmp_path / "cam.json"), str(photos / sony[2].name), str(photos / sony[0].name),
                 "-o", str(tmp_path / "flat")]) == 0
    assert f"{sony[2].name} is marked by EXIF to be shown turned" in capsys.readouterr().err
