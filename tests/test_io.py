"""camcal.io: camcal JSON, OpenCV YAML and ROS YAML, atomic writes."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

import camcal
from camcal import io
from camcal.calibration import DIST_LENGTH, MODEL_PARAMETERS, Calibration
from camcal.report import project_points


def fake_calibration(model: str = "brown5", *, n_views: int = 8, pattern=(9, 6), square: float = 25.0,
                     image_size=(1280, 960), seed: int = 0, noise: float = 0.15,
                     partial_last: bool = True) -> Calibration:
    """A plausible calibration built with numpy: a 9x6 board seen from
    varied poses by a 1280x960 camera, with noisy corners."""
    rng = np.random.default_rng(seed)
    w, h = image_size
    K = np.array([[900.0 + rng.normal(0, 5), 0.0, w / 2 + 3.2], [0.0, 902.0, h / 2 - 4.1], [0.0, 0.0, 1.0]])
    full = np.array([-0.31, 0.12, 0.0011, -0.0007, -0.021, 0.01, -0.004, 0.002, 1e-4, -2e-5, 3e-5, 1e-5])
    dist = full[: DIST_LENGTH[model]].copy()
    if model == "radial3":
        dist[2:4] = 0
    cols, rows = pattern
    jj, ii = np.mgrid[0:rows, 0:cols]
    obj = np.c_[ii.ravel() * square, jj.ravel() * square, np.zeros(cols * rows)]
    centre = np.array([(cols - 1) * square / 2, (rows - 1) * square / 2, 0])
    rvecs, tvecs, image_points, residuals, object_points = [], [], [], [], []
    for v in range(n_views):
        rvec = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.2, 0.2)])
        if v == 0:
            rvec = np.array([0.05, -0.03, 0.01])
        from camcal.report import rodrigues

        R = rodrigues(rvec)
        z = rng.uniform(450, 900)
        offset = np.array([rng.uniform(-0.25, 0.25) * z, rng.uniform(-0.2, 0.2) * z, z])
        tvec = offset - R @ centre
        ideal = project_points(obj, rvec, tvec, K, dist, model=model)
        n = obj.shape[0] - cols if partial_last and v == n_views - 1 else obj.shape[0]  # a partial board
        observed = ideal[:n] + rng.normal(0, noise, (n, 2))
        rvecs.append(rvec)
        tvecs.append(tvec)
        object_points.append(obj[:n].copy())
        image_points.append(observed)
        residuals.append(observed - ideal[:n])
    per_view = np.array([math.sqrt(np.mean(np.sum(r ** 2, axis=1))) for r in residuals])
    allr = np.concatenate(residuals)
    free = ["fx", "fy", "cx", "cy"] + list(MODEL_PARAMETERS[model])
    m = len(free)
    A = rng.normal(size=(m, m))
    cov = (A @ A.T + m * np.eye(m)) * 1e-3
    std = {name: float(math.sqrt(cov[i, i])) for i, name in enumerate(free)}
    n_points = len(allr)
    return Calibration(
        model=model, image_size=tuple(image_size), K=K, dist=dist,
        rvecs=np.array(rvecs), tvecs=np.array(tvecs),
        rms=float(math.sqrt(np.mean(np.sum(allr ** 2, axis=1)))), per_view_rms=per_view,
        residuals=residuals, std=std, std_rvecs=np.full((n_views, 3), 1e-3), std_tvecs=np.full((n_views, 3), 0.2),
        covariance=cov, free_parameters=free,
        sigma=float(math.sqrt(np.sum(allr ** 2) / (2 * n_points - m - 6 * n_views))),
        iterations=12, stop_reason="relative reduction of the cost below 1e-12",
        object_points=object_points, image_points=image_points, fixed={"skew": 0.0},
        meta={"pattern": list(pattern), "square": square, "unit": "mm",
              "files": [f"img{v:02d}.png" for v in range(n_views)],
              "options": {"model": model, "estimate_skew": False, "fix_aspect_ratio": False},
              "warnings": ["view 8: partial board (45 of 54 corners)"]},
    )


def assert_same(a: Calibration, b: Calibration) -> None:
    """Exact equality of every field (arrays bit for bit)."""
    for name in ("model", "iterations", "stop_reason", "free_parameters", "fixed", "std"):
        assert getattr(a, name) == getattr(b, name), name
    assert tuple(a.image_size) == tuple(b.image_size)
    for name in ("K", "dist", "rvecs", "tvecs", "per_view_rms", "std_rvecs", "std_tvecs", "covariance"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.rms == b.rms and (a.sigma == b.sigma or (math.isnan(a.sigma) and math.isnan(b.sigma)))
    for name in ("object_points", "image_points", "residuals"):
        la, lb = getattr(a, name), getattr(b, name)
        assert len(la) == len(lb), name
        for x, y in zip(la, lb):
            np.testing.assert_array_equal(x, y, err_msg=name)
    # the file records when the calibration was made (meta["created"], read back)
    def undated(meta):
        return {k: v for k, v in meta.items() if k != "created"}

    assert_same_tree(undated(a.meta), undated(b.meta))
    assert a.meta.get("created", b.meta.get("created")) == b.meta.get("created")
    for f in dataclasses.fields(a):  # optional fields added later (pose_covariance, ...)
        if f.name not in io._CORE_FIELDS:
            assert_same_tree(getattr(a, f.name), getattr(b, f.name))


def assert_same_tree(a, b):
    """Equality of nested meta values; tuples compare as lists, arrays exactly."""
    if isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(map(str, a)) == set(b)
        for k in a:
            assert_same_tree(a[k], b[str(k)])
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, list) and len(a) == len(b)
        for x, y in zip(a, b):
            assert_same_tree(x, y)
    else:
        assert a == b or (a != a and b != b), (a, b)


@pytest.mark.parametrize("model", ["none", "radial3", "brown5", "rational8", "thin_prism12"])
def test_camcal_json_round_trip_is_exact(tmp_path, model):
    c = fake_calibration(model)
    c.std["k1" if model != "none" else "fx"] = math.inf  # undetermined parameter
    c.meta["joint"] = {"schur_inverse": np.arange(12.0).reshape(3, 4) / 7, "ids": np.arange(3),
                       "empty": np.zeros((0, 6)), "pair": (1, 2.5)}
    if hasattr(c, "pose_covariance"):
        c.pose_covariance = np.random.default_rng(3).normal(size=(len(c.rvecs), 6, 6))
    path = io.save(c, tmp_path / "camera.json")
    text = path.read_text()
    doc = json.loads(text)  # standard JSON (no bare Infinity)
    assert doc["format"] == "camcal" and doc["format_version"] == 1
    assert doc["unit"] == "mm" and doc["square"] == 25.0 and doc["pattern"] == [9, 6]
    assert doc["views"][0]["file"] == "img00.png" and doc["views"][0]["n_corners"] == 54
    assert "Infinity" in text
    assert_same(c, io.load(path))


def test_json_numbers_read_back_bit_for_bit():
    # the writer formats float arrays in Rust; json's own writer (repr) is the independent check
    rng = np.random.default_rng(5)
    packed = np.zeros(5, dtype=[("id", "i4"), ("x", "f8")])  # x: an unaligned view, strides 12
    packed["x"] = [1.5, 2.5, 3.5, -0.25, 1e-300]
    odd = np.array([0.1, -0.0, 5e-324, 2.2250738585072014e-308, 1e-7, 1e16, 1.5e20, 1.7976931348623157e308,
                    123456789.123, -1e-300, 25.0, 2.0 ** 53 + 2])
    cases = [odd, rng.normal(size=(7, 3)) * 10.0 ** rng.integers(-12, 12, size=(7, 3)),
             rng.normal(size=(4, 6)).T, rng.normal(size=(3, 4, 5))[:, ::2, 1:], np.zeros((0, 2)),
             np.float32([0.1, 3.3]), np.arange(6).reshape(2, 3), packed["x"], packed["x"][::-2],
             np.zeros((2, 3)).astype(">f8") + 0.7]
    for a in cases:
        text = io._jarr(a)
        ref = np.asarray(a, dtype=float)
        assert json.loads(text) == json.loads(json.dumps(ref.tolist()))
        back = np.array(json.loads(text), dtype=float).reshape(ref.shape)
        assert np.array_equal(back.view(np.uint64), ref.view(np.uint64)), a
    assert json.loads(io._jarr([1.0, math.nan, math.inf, -math.inf])) == [1.0, "NaN", "Infinity", "-Infinity"]
    assert io._jarr(np.float64(2.5)) == 2.5 and io._jarr(math.nan) == "NaN"
    assert io._encode({"a": [1, True, None, "x\n", io._jarr([0.5])], "b": (2.0,)}) == \
        '{"a":[1,true,null,"x\\n",[0.5]],"b":[2.0]}'
    with pytest.raises(ValueError):
        io._encode([math.nan])  # scalars go through _jnum; a bare NaN would not be JSON


def test_json_without_views_loads_with_empty_arrays(tmp_path):
    c = fake_calibration()
    doc = json.loads(io._to_camcal_json(c))
    del doc["views"]
    path = tmp_path / "bare.json"
    path.write_text(json.dumps(doc))
    loaded = io.load(path)
    assert loaded.rvecs.shape == (0, 3) and loaded.per_view_rms.shape == (0,)
    assert loaded.image_points == [] and loaded.residuals == []
    np.testing.assert_array_equal(loaded.K, c.K)


def test_opencv_yaml_is_what_opencv_writes(tmp_path):
    c = fake_calibration("brown5")
    path = io.save(c, tmp_path / "camera.yaml")
    text = path.read_text()
    assert text.startswith("%YAML:1.0\n---\n")
    for key in ("calibration_time:", "image_width: 1280", "image_height: 960", "camera_matrix: !!opencv-matrix",
                "distortion_coefficients: !!opencv-matrix", "avg_reprojection_error:", "dt: d"):
        assert key in text
    loaded = io.load(path)
    assert loaded.model == "brown5" and loaded.image_size == (1280, 960)
    np.testing.assert_array_equal(loaded.K, c.K)
    np.testing.assert_array_equal(loaded.dist, c.dist)
    np.testing.assert_array_equal(loaded.rvecs, c.rvecs)
    np.testing.assert_array_equal(loaded.per_view_rms, c.per_view_rms)
    assert loaded.rms == c.rms
    assert loaded.meta["pattern"] == [9, 6] and loaded.meta["square"] == 25.0 and loaded.meta["unit"] == "mm"


@pytest.mark.parametrize("model", ["brown5", "rational8", "thin_prism12"])
def test_opencv_yaml_reads_in_cv2(tmp_path, model):
    cv2 = pytest.importorskip("cv2")
    c = fake_calibration(model)
    path = io.save(c, tmp_path / "camera.yml")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        assert fs.isOpened()
        np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), c.K)
        np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().ravel(), c.dist)
        assert fs.getNode("image_width").real() == 1280
        assert fs.getNode("image_height").real() == 960
        assert fs.getNode("avg_reprojection_error").real() == pytest.approx(c.rms, rel=1e-15)
        ext = fs.getNode("extrinsic_parameters").mat()
        np.testing.assert_array_equal(ext[:, :3], c.rvecs)
    finally:
        fs.release()


def test_opencv_image_points_in_cv2_and_back(tmp_path):
    cv2 = pytest.importorskip("cv2")
    c = fake_calibration("rational8", n_views=4, partial_last=False)
    path = io.save(c, tmp_path / "camera.yaml")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        pts = fs.getNode("image_points").mat()
    finally:
        fs.release()
    np.testing.assert_array_equal(pts.reshape(4, -1, 2), np.stack(c.image_points))
    loaded = io.load(path)  # corners back, and the board points rebuilt from pattern and square
    for a, b in zip(loaded.image_points, c.image_points):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(loaded.object_points, c.object_points):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("model", ["brown5", "fisheye4"])
def test_cv2_filestorage_xml_and_json_read_as_its_yaml(tmp_path, model):
    # OpenCV's calibration tutorial writes out_camera_data.xml; cv2.FileStorage
    # writes XML, JSON or YAML by the file name. Every node of camcal's
    # OpenCV YAML, written again by cv2 as XML and as JSON, reads back the same.
    cv2 = pytest.importorskip("cv2")
    c = fake_calibration(model)
    c.rms = math.nan  # (OpenCV's .Nan, in each syntax)
    yaml_path = io.save(c, tmp_path / "camera.yaml")
    fs = cv2.FileStorage(str(yaml_path), cv2.FILE_STORAGE_READ)
    try:
        for suffix in (".xml", ".json"):
            out = cv2.FileStorage(str(tmp_path / f"camera{suffix}"), cv2.FILE_STORAGE_WRITE)
            for key in fs.root().keys():
                node = fs.getNode(key)
                out.write(key, node.string() if node.isString() else int(node.real()) if node.isInt()
                          else node.real() if node.isReal() else node.mat())
            out.release()
    finally:
        fs.release()
    want = io.load(yaml_path)
    for suffix in (".xml", ".json"):
        assert io.detect_format((tmp_path / f"camera{suffix}").read_text()) == "opencv"
        got = io.load(tmp_path / f"camera{suffix}")
        assert got.stop_reason == f"loaded from camera{suffix}" and math.isnan(got.rms)
        got.stop_reason = want.stop_reason
        assert got == want, suffix
    # a sequence of structures (<_> elements), quoted strings, and camcal's own JSON still camcal's
    (tmp_path / "seq.xml").write_text(
        '<?xml version="1.0"?>\n<opencv_storage>\n<image_size>\n  640 480</image_size>\n<camera_name>"left cam"'
        '</camera_name>\n<views>\n  <_><n>1</n></_>\n  <_><n>2</n></_></views>\n<camera_matrix type_id="opencv-matrix">'
        '<rows>3</rows><cols>3</cols><dt>d</dt><data>500. 0. 319.5 0. 500. 239.5 0. 0. 1.</data></camera_matrix>\n'
        '<distortion_coefficients type_id="opencv-nd-matrix"><sizes>5</sizes><dt>d</dt><data>-.1 0 0 0 0</data>'
        '</distortion_coefficients>\n</opencv_storage>\n')
    from camcal._filestorage import parse_xml

    doc = parse_xml((tmp_path / "seq.xml").read_text(), "seq.xml")
    assert doc["image_size"] == [640, 480] and doc["camera_name"] == "left cam" and doc["views"] == [{"n": 1}, {"n": 2}]
    seq = io.load(tmp_path / "seq.xml")
    assert seq.image_size == (640, 480) and seq.K[0, 2] == 319.5 and seq.dist[0] == -0.1
    assert io.detect_format(io.dumps(c)) == "camcal"


def test_cv2_filestorage_xml_and_json_of_other_nodes(tmp_path):
    # Strings with spaces, quotes and ".Nan" in them, an empty matrix, a
    # NaN inside a matrix, sequences of maps and nested maps, as cv2 writes
    # them in each syntax (the YAML too: a NaN inside a matrix)
    cv2 = pytest.importorskip("cv2")
    from camcal._filestorage import parse_json, parse_xml

    note = 'say "hi" .Nan x: .nan'
    for suffix in (".xml", ".json", ".yaml"):
        path = tmp_path / f"odd{suffix}"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.write("camera_matrix", np.array([[500.0, 0, 319.5], [0, 501, 239.5], [0, 0, 1]]))
        fs.write("distortion_coefficients", np.array([[-0.2], [0.05], [0.001], [0.0], [0.01]]))
        fs.write("note", note)
        fs.write("empty", np.zeros((0, 0)))
        fs.write("per_view_reprojection_errors", np.array([[0.1], [np.nan], [0.3]]))
        fs.startWriteStruct("views", cv2.FILE_NODE_SEQ)
        for i in range(2):
            fs.startWriteStruct("", cv2.FILE_NODE_MAP)
            fs.write("n", i)
            fs.write("name", f"v {i}")
            fs.endWriteStruct()
        fs.endWriteStruct()
        fs.startWriteStruct("names", cv2.FILE_NODE_SEQ)
        for name in ("a b", "c", 'q"x'):
            fs.write("", name)
        fs.endWriteStruct()
        fs.release()
        c = io.load(path, model="brown5")
        assert c.K[0, 0] == 500.0 and c.dist[4] == 0.01 and c.image_size == (640, 480), suffix
        if suffix == ".yaml":
            continue
        doc = (parse_xml if suffix == ".xml" else parse_json)(path.read_text(), path)
        assert doc["note"] == note and doc["names"] == ["a b", "c", 'q"x'], suffix
        assert doc["empty"].size == 0 and doc["views"] == [{"n": 0, "name": "v 0"}, {"n": 1, "name": "v 1"}]
        pv = doc["per_view_reprojection_errors"].ravel()
        assert pv[0] == 0.1 and math.isnan(pv[1]), suffix
    # camcal's own YAML with a NaN in a matrix (the per-view RMS of a view with no corners left, say)
    c = fake_calibration("brown5")
    c.per_view_rms = np.asarray(c.per_view_rms, dtype=float).copy()
    c.per_view_rms[1] = math.nan
    back = io.load(io.save(c, tmp_path / "nan.yaml"))
    assert math.isnan(back.per_view_rms[1]) and back.per_view_rms[0] == c.per_view_rms[0]


@pytest.mark.parametrize("dist, model", [
    (np.array([[-0.2556, 0.0999, 1e-5, 0, 0]]), "brown5"),  # 1 x 5: !!opencv-matrix
    (np.array([-0.2556, 0.0999, 1e-5, 0, 0]), "brown5"),  # 1-D (camcal's dist): !!opencv-nd-matrix
    (np.array([-0.25, 0.09, 1e-5, 0, 0.01, 0.1, 0.02, 0.003]), "rational8"),
])
def test_reads_a_file_written_by_cv2(tmp_path, dist, model):
    cv2 = pytest.importorskip("cv2")
    K = np.array([[701.01, 0, 308.46], [0, 698.65, 246.84], [0, 0, 1.0]])
    path = tmp_path / "cv.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", dist)
    fs.write("avg_reprojection_error", 0.154)
    fs.release()
    c = io.load(path)
    assert c.model == model and c.image_size == (640, 480) and c.rms == 0.154
    np.testing.assert_array_equal(c.K, K)
    np.testing.assert_array_equal(c.dist, dist.ravel())
    assert c.rvecs.shape == (0, 3) and c.image_points == []
    if dist.ndim == 1:
        assert "opencv-nd-matrix" in path.read_text()
        bad = tmp_path / "bad.yml"
        bad.write_text(path.read_text().replace("sizes: [ %d ]" % len(dist), "sizes: [ 3 ]"))
        with pytest.raises(io.FormatError, match="bad.yml: an opencv-nd-matrix of sizes"):
            io.load(bad)


def test_ros_yaml(tmp_path):
    yaml = pytest.importorskip("yaml")
    c = fake_calibration("brown5")
    path = io.save(c, tmp_path / "camera_ros.yaml")
    doc = yaml.safe_load(path.read_text())
    assert doc["distortion_model"] == "plumb_bob"
    assert doc["camera_matrix"]["rows"] == 3 and doc["camera_matrix"]["cols"] == 3
    assert doc["distortion_coefficients"]["cols"] == 5
    assert doc["rectification_matrix"]["data"] == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    # P as ROS's camera_calibration writes it: its mono calibrator's alpha 0
    # (getOptimalNewCameraMatrix) for a pinhole, K for a fisheye; the view
    # of camcal undistort's default
    P = np.array(doc["projection_matrix"]["data"]).reshape(3, 4)
    np.testing.assert_array_equal(P[:, :3], camcal.new_camera_matrix(c, alpha=0.0))
    np.testing.assert_array_equal(P[:, 3], 0)
    assert "the largest view without black borders (alpha 0, as camcal undistort's default)" in path.read_text()
    cv2 = pytest.importorskip("cv2")
    ros, _ = cv2.getOptimalNewCameraMatrix(c.K, c.dist, tuple(c.image_size), 0.0)
    assert io.view_gap_px(P[:, :3], ros, c.image_size) < 0.5  # (ROS's calibrator's P; cv2 samples the border coarser)
    fish = fake_calibration("fisheye4")
    P = np.array(yaml.safe_load(io.dumps(fish, "ros"))["projection_matrix"]["data"]).reshape(3, 4)
    np.testing.assert_array_equal(P[:, :3], camcal.new_camera_matrix(fish, alpha=0.0))
    # A ROS file's own P is kept for writing back, [K | 0] too (camcal's
    # files before 2026-12-24); camcal's own P, and an all-zero P (a driver's,
    # not filled in), are not: written again, the file gets camcal's
    for own, kept in ((np.c_[c.K, np.zeros(3)], True), (np.zeros((3, 4)), False), (None, False)):
        text = path.read_text()
        if own is not None:
            text = text.replace(text[text.index("projection_matrix:"):],
                                f"projection_matrix:\n  rows: 3\n  cols: 4\n  data: {own.ravel().tolist()}\n")
        (tmp_path / "p_ros.yaml").write_text(text)
        back = io.load(tmp_path / "p_ros.yaml")
        assert (back.meta.get("ros_projection") is not None) == kept
        P = np.array(yaml.safe_load(io.dumps(back, "ros"))["projection_matrix"]["data"]).reshape(3, 4)
        np.testing.assert_array_equal(P, own if kept else np.c_[camcal.new_camera_matrix(c, alpha=0.0), np.zeros(3)])
    assert io.view_gap_px(c.K, np.zeros((3, 3)), c.image_size) == math.inf
    assert doc["camera_name"] == "camera" and doc["image_width"] == 1280
    loaded = io.load(path)
    np.testing.assert_array_equal(loaded.K, c.K)
    np.testing.assert_array_equal(loaded.dist, c.dist)
    assert loaded.model == "brown5" and loaded.rvecs.shape == (0, 3)
    r8 = io.save(fake_calibration("rational8"), tmp_path / "r8.yaml", format="ros")
    assert "distortion_model: rational_polynomial" in r8.read_text()
    assert io.load(r8).model == "rational8"


STEREO_RIGHT = """image_width: 640
image_height: 480
camera_name: right
camera_matrix:
  rows: 3
  cols: 3
  data: [702.1, 0, 310.2, 0, 700.4, 245.7, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.25, 0.1, 0, 0, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.9998, -0.0087, 0.0175, 0.0085, 0.99994, 0.0070, -0.017561, -0.0068489, 0.99982]
projection_matrix:
  rows: 3
  cols: 4
  data: [690.0, 0, 305.0, -41.4, 0, 690.0, 240.0, 0, 0, 0, 1, 0]
"""


def test_a_stereo_rectification_is_kept_for_ros_and_said_elsewhere(tmp_path):
    """A ROS stereo camera's rectification_matrix (and its P with the
    baseline) is written back to ROS; reading it warns that camcal's
    undistortion does not rotate, and other formats name it as not kept."""
    yaml = pytest.importorskip("yaml")
    src = tmp_path / "right_ros.yaml"
    src.write_text(STEREO_RIGHT)
    with pytest.warns(io.FormatWarning, match=r"right_ros.yaml: its rectification_matrix turns the camera by 1.2 "
                                               r"degrees .* without that rotation"):
        cal = io.load(src)
    theirs = yaml.safe_load(STEREO_RIGHT)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", io.FormatWarning)
        io.convert(src, tmp_path / "back_ros.yaml")
        ours = yaml.safe_load((tmp_path / "back_ros.yaml").read_text())
        for key in ("rectification_matrix", "projection_matrix", "camera_matrix", "distortion_coefficients"):
            assert ours[key]["data"] == theirs[key]["data"], key
        assert io.not_kept(cal, "ros") == []
        lost = "the ROS rectification_matrix (a stereo rectification)"
        assert lost in io.not_kept(cal, "opencv")
        assert lost in io.not_kept(cal, "ros", projection=cal.K)       # another rectified camera: R = I
        io.save(cal, tmp_path / "mono_ros.yaml", projection=cal.K)
        assert yaml.safe_load((tmp_path / "mono_ros.yaml").read_text())["rectification_matrix"]["data"] == \
            [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        io.save(cal, tmp_path / "kept.json")
        assert io.not_kept(io.load(tmp_path / "kept.json"), "ros") == []
    (tmp_path / "bad_ros.yaml").write_text(STEREO_RIGHT.replace("0.99982]", "1.5]"))
    with pytest.raises(io.FormatError, match="rectification_matrix is not a rotation"):
        io.load(tmp_path / "bad_ros.yaml")


def _ros2_echo(K, dist, size, frame="right_camera"):
    """A sensor_msgs/CameraInfo as `ros2 topic echo --once` prints it."""
    def listed(key, values):
        return f"{key}:\n" + "".join(f"- {float(v)!r}\n" for v in values)

    R = np.eye(3).ravel()
    P = np.hstack([K, np.zeros((3, 1))]).ravel()
    return (f"header:\n  stamp:\n    sec: 1700000000\n    nanosec: 0\n  frame_id: {frame}\n"
            f"height: {size[1]}\nwidth: {size[0]}\ndistortion_model: plumb_bob\n"
            + listed("d", dist) + listed("k", K.ravel()) + listed("r", R) + listed("p", P)
            + "binning_x: 0\nbinning_y: 0\nroi:\n  x_offset: 0\n  y_offset: 0\n  height: 0\n  width: 0\n"
              "  do_rectify: false\n---\n")


def test_other_tools_layouts_are_read(tmp_path):
    """A ROS 2 CameraInfo echo, and OpenCV files under the names OpenCV's
    tutorials use (cameraMatrix, distCoeffs) or K and D, are read; what is
    missing is said with what to add."""
    cv2 = pytest.importorskip("cv2")
    c = fake_calibration("brown5")
    echo = tmp_path / "info.yaml"
    echo.write_text(_ros2_echo(c.K, c.dist, c.image_size) + _ros2_echo(2 * c.K, c.dist, c.image_size))
    got = io.load(echo)                                         # the first message
    np.testing.assert_array_equal(got.K, c.K)
    np.testing.assert_array_equal(got.dist, c.dist)
    assert got.image_size == c.image_size and got.meta["camera_name"] == "right_camera" and got.model == "brown5"
    for names in (("cameraMatrix", "distCoeffs"), ("K", "D")):
        path = tmp_path / f"{names[0]}.yaml"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write(names[0], c.K)
        fs.write(names[1], c.dist.reshape(1, -1))
        fs.release()
        with pytest.raises(io.FormatError, match=r"no image_width and image_height: .* add them to the file"):
            io.load(path)
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_APPEND)
        fs.write("image_width", c.image_size[0])
        fs.write("image_height", c.image_size[1])
        fs.release()
        got = io.load(path)
        np.testing.assert_array_equal(got.K, c.K)
        np.testing.assert_array_equal(got.dist, c.dist)
    (tmp_path / "bad_d.yaml").write_text("height: 480\nwidth: 640\nd: none\nk: [500, 0, 320, 0, 500, 240, 0, 0, 1]\n")
    with pytest.raises(io.FormatError, match="d \\(the distortion coefficients of a CameraInfo\\) must be a list"):
        io.load(tmp_path / "bad_d.yaml")
    (tmp_path / "other.yaml").write_text("intrinsics: [1, 2, 3, 4]\n")
    with pytest.raises(io.FormatError, match="no camera_matrix; .* cameraMatrix, K, .* CameraInfo message"):
        io.load(tmp_path / "other.yaml")
    (tmp_path / "corners.json").write_text('{"format": "camcal-corners", "images": []}')
    with pytest.raises(io.FormatError, match=r"the corners camcal detect found .* camcal calibrate PHOTOS"):
        io.load(tmp_path / "corners.json")


def test_ros_refuses_thin_prism(tmp_path):
    with pytest.raises(io.FormatError, match="thin prism.*ROS"):
        io.save(fake_calibration("thin_prism12"), tmp_path / "ros.yaml")
    assert list(tmp_path.iterdir()) == []


def test_format_from_name():
    assert io.format_for_path("a.json") == "camcal"
    assert io.format_for_path("a.YAML") == "opencv"
    assert io.format_for_path("a.yml") == "opencv"
    assert io.format_for_path("cam_ros.yaml") == "ros"
    for name in ("ROS.yml", "left.ros.yaml", "ros-camera.yaml", "x/ros_1.yaml", "cam_ros2.yaml", "ros2_left.yml",
                 "leftROS.yaml", "rosCamera.yaml", "ROSCamera.yaml", "leftROS2.yaml", "ROS1_cam.yaml"):
        assert io.format_for_path(name) == "ros", name
    for name in ("Prosilica_GT.yaml", "crosscheck_cam.yaml", "heros.yml", "ros/cam.yaml",  # a word of the name only
                 "ros2cv.yaml", "cam_ros2opencv.yaml", "cam2ros.yaml", "ros3.yaml", "roscam.yaml"):  # digits join
        assert io.format_for_path(name) == "opencv", name
    assert io.format_for_path("a.yaml", "ros") == "ros"
    with pytest.raises(io.FormatError, match="suffix"):
        io.format_for_path("a.txt")
    with pytest.raises(io.FormatError, match="unknown format"):
        io.format_for_path("a.json", "matlab")


def test_refuses_to_overwrite(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text("precious")
    with pytest.raises(FileExistsError, match=r"exists; pass force=True to overwrite it \(on the command line: "
                                              r"--force\)"):
        io.save(fake_calibration(), path)
    assert path.read_text() == "precious"
    io.save(fake_calibration(), path, force=True)
    assert io.load(path).model == "brown5"


def test_calibration_save_takes_the_format_and_a_folder_is_named(tmp_path):
    cal = fake_calibration()
    assert cal.save(tmp_path / "camera.yaml", format="ros") == tmp_path / "camera.yaml"
    assert "distortion_model: plumb_bob" in (tmp_path / "camera.yaml").read_text()
    with pytest.raises(io.FormatError, match="projection= is for ROS"):
        cal.save(tmp_path / "other.yaml", projection=np.eye(3))
    with pytest.raises(io.OutputNotWritableError, match="it is a folder"):
        cal.save(tmp_path)


def test_a_calibration_prints_in_a_few_lines():
    cal = fake_calibration(n_views=40)
    text = repr(cal)
    assert text.startswith("Calibration(model='brown5', image_size=(1280, 960),") and text.count("\n") < 10
    assert "40 views" in text and f"{sum(len(p) for p in cal.image_points)} points" in text
    assert "900." in text.split("K=")[1] and str(cal) == text


def test_calibrations_and_detections_compare_by_value(tmp_path):
    # (a dataclass's own == compares arrays with ==, whose truth numpy refuses)
    cal = fake_calibration()
    cal.std["k3"] = math.nan
    path = io.save(cal, tmp_path / "camera.json")
    a, b = io.load(path), io.load(path)
    assert a == b and not a != b and a == copy.deepcopy(a)
    b.K = b.K.copy()
    b.K[0, 2] += 1e-9
    assert a != b
    c = copy.deepcopy(a)
    c.residuals[-1] = c.residuals[-1][:-1]  # one shape differs
    assert a != c and a != "camera.json" and a != None  # noqa: E711
    img = np.kron((np.indices((5, 6)).sum(0) % 2) * 200 + 30, np.ones((20, 20))).astype(np.uint8)
    d = camcal.detect_chessboard(np.pad(img, 20, constant_values=230), (5, 4))
    e = copy.deepcopy(d)
    assert d == e
    e.ids = e.ids[::-1].copy()
    assert d != e
    with pytest.raises(TypeError):
        hash(d)  # mutable: equal by value, so not hashable


def test_atomic_write_cleans_up_on_error(tmp_path, monkeypatch):
    path = tmp_path / "camera.json"
    path.write_text("old")

    def boom(fd):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError, match="disk full"):
        io.save(fake_calibration(), path, force=True)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera.json"]


def test_temporary_files_are_new_private_and_distinct(tmp_path, monkeypatch):
    from camcal import _files

    made = [_files.new_temp(tmp_path, ".x.") for _ in range(50)]
    for fd, name in made:
        os.close(fd)
        assert Path(name).parent == tmp_path and Path(name).name.startswith(".x.") and name.endswith(".tmp")
        assert os.stat(name).st_mode & 0o777 == 0o600
    assert len({name for _, name in made}) == 50
    # a name that exists is never opened: another is drawn
    draws = iter([b"\0" * 4, b"\0" * 4, b"\1" * 4])
    monkeypatch.setattr(os, "urandom", lambda n: next(draws))
    Path(tmp_path / ".y.00000000.tmp").write_text("someone else's")
    fd, name = _files.new_temp(tmp_path, ".y.")
    os.close(fd)
    assert name.endswith(".y.01010101.tmp") and (tmp_path / ".y.00000000.tmp").read_text() == "someone else's"


@pytest.mark.parametrize("content, message", [
    ("{not json", "invalid JSON"),
    ('{"format": "other"}', "not a camcal calibration"),
    ('{"format": "camcal", "format_version": 99}', "format_version 99"),
    ('{"format": "camcal", "format_version": 1, "model": "brown5"}', "missing field"),
    ("%YAML:1.0\n---\nimage_width: 640\n", "no camera_matrix"),
    ("camera_matrix: {rows: 3, cols: 3, data: [1, 2]}\nimage_width: 1\nimage_height: 1\n", "9"),
    ("a: [unclosed\n", "invalid YAML"),
])
def test_errors_name_the_file(tmp_path, content, message):
    path = tmp_path / "bad.yaml"
    path.write_text(content)
    with pytest.raises(io.FormatError, match=message) as info:
        io.load(path)
    assert "bad.yaml" in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.json"):
        io.load(tmp_path / "nope.json")


@pytest.mark.parametrize("src, dst", [("a.json", "b.yaml"), ("a.json", "b_ros.yaml"), ("a.yaml", "b.json"),
                                      ("a_ros.yaml", "b.yaml"), ("a.yaml", "b_ros.yaml")])
def test_convert_between_formats(tmp_path, src, dst):
    c = fake_calibration("brown5")
    io.save(c, tmp_path / src)
    io.convert(tmp_path / src, tmp_path / dst)
    out = io.load(tmp_path / dst)
    np.testing.assert_array_equal(out.K, c.K)
    np.testing.assert_array_equal(out.dist, c.dist)
    assert out.image_size == c.image_size
    with pytest.raises(FileExistsError):
        io.convert(tmp_path / src, tmp_path / dst)


def test_write_png_round_trip(tmp_path):
    cv2 = pytest.importorskip("cv2")
    gray = (np.arange(60 * 80) % 251).astype(np.uint8).reshape(60, 80)
    rgb = np.dstack([gray, 255 - gray, gray // 2])
    io.write_png(tmp_path / "g.png", gray)
    io.write_png(tmp_path / "c.png", rgb)
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "g.png"), cv2.IMREAD_UNCHANGED), gray)
    np.testing.assert_array_equal(cv2.imread(str(tmp_path / "c.png"))[:, :, ::-1], rgb)
    with pytest.raises(FileExistsError):
        io.write_png(tmp_path / "g.png", gray)


def test_model_none_writes_zero_distortion_for_opencv(tmp_path):
    import sys

    import cv2

    import camcal

    sys.path.insert(0, str(Path(__file__).parent))
    from judge_sets import SIZE, good_set

    obj, img, _ = good_set(noise=0.2, seed=6)
    c = camcal.calibrate(obj, img, SIZE, model="none")
    io.save(c, tmp_path / "c.yaml")
    fs = cv2.FileStorage(str(tmp_path / "c.yaml"), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().ravel(), np.zeros(5))
    back = io.load(tmp_path / "c.yaml")
    assert back.model == "none" and back.dist.size == 0
    np.testing.assert_allclose(back.K, c.K, rtol=1e-12)


def test_unit_given_to_calibrate_is_written_and_read_back(tmp_path):
    data = camcal.synth.correspondences(8, noise=0.1)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], unit="m")
    assert cal.meta["unit"] == "m"
    cal.save(tmp_path / "c.json")
    cal.save(tmp_path / "c.yaml")
    assert io.load(tmp_path / "c.json").meta["unit"] == "m" and io.load(tmp_path / "c.yaml").meta["unit"] == "m"
    cleaned, _ = camcal.reject_outliers(data["object_points"], data["image_points"], data["image_size"], unit="mm")
    assert cleaned.meta["unit"] == "mm"
    with pytest.raises(camcal.InvalidInputError, match="unit 'metres' is not one of mm, cm, m, in"):
        camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], unit="metres")
    from camcal import calib, cli

    assert set(calib.UNITS) == set(cli.UNITS_MM)


def test_opencv_yaml_keeps_what_was_held_and_the_residuals(tmp_path):
    data = camcal.synth.correspondences(8, noise=0.2)
    args = (data["object_points"], data["image_points"], data["image_size"])
    for kw in ({"fix": {"p1": 0.0, "p2": 0.0, "k3": 0.0}}, {"fix_aspect_ratio": True, "fix": {"cx": 640.0, "cy": 480.0}},
               {"model": "rational8", "fix": {"k4": 0.0, "k5": 0.0, "k6": 0.0}}):
        cal = camcal.calibrate(*args, **kw)
        cal.meta.update(pattern=[9, 6], square=0.03)  # as the CLI records them: corners back from the file
        cal.save(tmp_path / "c.yaml", force=True)
        back = io.load(tmp_path / "c.yaml")
        assert back.fixed == pytest.approx(cal.fixed)
        got, want = camcal.uncertainty.calibration_options(back), camcal.uncertainty.calibration_options(cal)
        assert got["model"] == want["model"] and got["estimate_skew"] == want["estimate_skew"]
        assert got["fix_aspect_ratio"] == pytest.approx(want["fix_aspect_ratio"])
        assert max(np.abs(a - b).max() for a, b in zip(back.residuals, cal.residuals)) < 1e-9


@pytest.mark.parametrize("model", ["none", "radial3"])
def test_opencv_flags_hold_the_terms_a_smaller_model_lacks(tmp_path, model):
    # calibrateCamera run with the file's flags, from its camera, fits the same model: radial3's file
    # had no CALIB_ZERO_TANGENT_DIST, so p1 and p2 came free.
    cv2 = pytest.importorskip("cv2")
    data = camcal.synth.correspondences(10, noise=0.2)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model=model)
    cal.save(tmp_path / "c.yaml")
    fs = cv2.FileStorage(str(tmp_path / "c.yaml"), cv2.FILE_STORAGE_READ)
    flags, K, D = int(fs.getNode("flags").real()), fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat()
    assert flags & cv2.CALIB_ZERO_TANGENT_DIST
    obj = [np.asarray(o, np.float32).reshape(-1, 1, 3) for o in data["object_points"]]
    img = [np.asarray(p, np.float32).reshape(-1, 1, 2) for p in data["image_points"]]
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    rms, K2, D2, _, _ = cv2.calibrateCamera(obj, img, data["image_size"], K.copy(), D.copy(),
                                            flags=flags | cv2.CALIB_USE_INTRINSIC_GUESS, criteria=crit)
    D2 = D2.ravel()
    assert D2[2] == 0 and D2[3] == 0 and (model == "radial3" or not D2.any())
    assert rms == pytest.approx(cal.rms, abs=1e-4)
    np.testing.assert_allclose(K2, cal.K, atol=0.05)
    assert io.load(tmp_path / "c.yaml").fixed == cal.fixed  # the lacking terms are the model's, not held ones


def test_opencv_files_hold_what_calibrateCamera_held_without_a_flag(tmp_path):
    cv2 = pytest.importorskip("cv2")
    K = np.array([[800.0, 0, 640], [0, 802, 480], [0, 0, 1]])

    def write(name, dist, flags):
        fs = cv2.FileStorage(str(tmp_path / name), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 1280), fs.write("image_height", 960), fs.write("flags", flags)
        fs.write("camera_matrix", K), fs.write("distortion_coefficients", np.asarray(dist, float).reshape(-1, 1))
        fs.release()
        return tmp_path / name

    # OpenCV's samples pass an 8-vector without CALIB_RATIONAL_MODEL: k4..k6 stay 0, held.
    eight = io.load(write("eight.yaml", [-0.3, 0.1, 0.001, 0.0, 0.02, 0, 0, 0], 0))
    assert eight.model == "rational8" and eight.fixed == {"k4": 0.0, "k5": 0.0, "k6": 0.0}
    assert io.load(write("rational.yaml", [-0.3, 0.1, 0.001, 0.0, 0.02, 0.1, 0, 0], 16384)).fixed == {}
    with pytest.warns(io.FormatWarning):  # 4 coefficients: k3 could not move
        four = io.load(write("four.yaml", [-0.3, 0.1, 0.001, 0.0], 8))
    assert four.fixed == {"p1": 0.001, "p2": 0.0, "k3": 0.0}
    # The tilted model's 14 (CALIB_TILTED_MODEL | CALIB_FIX_TAUX_TAUY): with both tilts 0, the thin prism model.
    fourteen = [-0.3, 0.1, 0.001, 0.0, 0.02, 0.1, 0, 0, 0.001, 0, 0.002, 0, 0, 0]
    tilted = io.load(write("tilted.yaml", fourteen, 16384 | 32768 | 262144 | 524288))
    assert tilted.model == "thin_prism12" and list(tilted.dist) == fourteen[:12] and tilted.fixed == {}
    with pytest.raises(io.FormatError, match=r"nonzero tilt terms \(tau_x, tau_y = 0.01, 0\): camcal has no "
                                             "tilted-sensor model"):
        io.load(write("tilted2.yaml", fourteen[:12] + [0.01, 0], 262144))


def test_opencv_yaml_keeps_a_free_skew_and_refuses_a_board_that_is_not_its_own(tmp_path):
    data = camcal.synth.correspondences(8, noise=0.2)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], estimate_skew=True)
    cal.meta.update(pattern=[9, 6], square=0.03)
    with pytest.warns(io.FormatWarning, match="skew"):
        cal.save(tmp_path / "s.yaml")
    assert camcal.uncertainty.calibration_options(io.load(tmp_path / "s.yaml"))["estimate_skew"] is True
    text = (tmp_path / "s.yaml").read_text()
    (tmp_path / "swapped.yaml").write_text(text.replace("board_width: 9", "board_width: X").replace(
        "board_height: 6", "board_height: 9").replace("board_width: X", "board_width: 6"))
    with pytest.warns(io.FormatWarning, match=r"reproduce its corners to .* one of them was edited"):
        swapped = io.load(tmp_path / "swapped.yaml")
    assert swapped.object_points == [] and swapped.residuals == [] and len(swapped.image_points) == 8


def _edited(tmp_path, edit, name="edited.json"):
    """A valid camcal JSON with one field edited, as a hand or another tool might."""
    d = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    doc = json.loads(cal.save(tmp_path / "good.json").read_text())
    edit(doc)
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def _set(key, value):
    def edit(doc):
        doc[key] = value
    return edit


@pytest.mark.parametrize("edit, message", [
    (_set("image_size", "1280x960"), "image_size"),
    (_set("image_size", [0, 0]), "image size"),
    (_set("image_size", [-1280, 960]), "image size"),
    (_set("image_size", [1e30, 1e30]), "image size"),
    (_set("K", [[float("nan"), 0, 640], [0, 1000, 480], [0, 0, 1]]), "K holds NaN"),
    (_set("K", [[0, 0, 0], [0, 0, 0], [0, 0, 0]]), "focal lengths"),
    (_set("K", [[-1000, 0, 640], [0, 1000, 480], [0, 0, 1]]), "focal lengths"),
    (_set("K", [[1000, 0, 640], [0, 1000, 480], [0, 0, 2]]), "last row"),
    (_set("model", "bogus"), "unknown model 'bogus'"),
    (_set("model", None), "unknown model None"),
    (_set("dist", [0.1, 0.2]), "coefficients"),
    (_set("dist", [float("nan")] * 5), "NaN"),
    (_set("views", "x"), "views"),
    (lambda doc: doc["std"].update(fx=-1.0), "negative standard deviation of fx"),
    (_set("K", [[1e308, 0, 640], [0, 1e308, 480], [0, 0, 1]]), "beyond any camera's"),
    (_set("rms", -1.0), "RMS -1.0 is not a reprojection error"),
    (_set("rms", 1e400), "RMS inf is not a reprojection error"),
    (_set("free_parameters", ["fx", "zz"]), "free parameter 'zz' is not one of model brown5's"),
    (_set("pattern", [0, 6]), r"pattern \[0, 6\] is not two inner-corner counts"),
    (_set("covariance", [[1, 2], [3, 4]]), r"covariance of shape \(2, 2\) for \d+ free parameters"),
    (_set("unit", "furlong"), "unit 'furlong' is not one of mm, cm, m, in"),
    (_set("square", -30), "square size -30 is not a positive length"),
    (lambda doc: doc["K"][0].__setitem__(0, 600.0), r'"parameters" has fx = .*, but K and dist give 600.0'),
    (lambda doc: doc["dist"].__setitem__(0, 0.5), r'"parameters" has k1 = .*, but K and dist give 0.5'),
])
def test_an_edited_file_a_camera_cannot_come_from_is_refused(tmp_path, edit, message):
    # Before: all of these loaded, and convert wrote them out again (exit 0).
    path = _edited(tmp_path, edit)
    with pytest.raises(io.FormatError, match=message) as info:
        io.load(path)
    assert "edited.json" in str(info.value)


def test_yaml_sizes_are_whole_pixels_and_other_xml_is_named(tmp_path):
    d = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    for name in ("c.yaml", "c_ros.yaml"):
        text = cal.save(tmp_path / name).read_text()
        edited = tmp_path / f"edited_{name}"
        edited.write_text(text.replace(f"image_width: {cal.image_size[0]}", f"image_width: {cal.image_size[0]}.7"))
        with pytest.raises(io.FormatError, match=r"image_width .*\.7 and image_height .* must be whole numbers"):
            io.load(edited)
    xml = tmp_path / "c.xml"
    xml.write_text('<?xml version="1.0"?>\n<opencv_storage>\n<image_width>640</image_width>\n</opencv_storage>\n')
    with pytest.raises(io.FormatError, match="c.xml: no camera_matrix; not an OpenCV or ROS calibration file"):
        io.load(xml)
    xml.write_text('<?xml version="1.0"?>\n<svg xmlns="http://www.w3.org/2000/svg"></svg>\n')  # a board, say
    with pytest.raises(io.FormatError, match="c.xml: an XML file whose root is <.*svg>, not OpenCV's <opencv_storage>"):
        io.load(xml)
    xml.write_text('<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY a "aaaa">]>\n<opencv_storage>&a;</opencv_storage>')
    with pytest.raises(io.FormatError, match="a DOCTYPE or entities, which cv2.FileStorage never writes"):
        io.load(xml)
    xml.write_text('<?xml version="1.0"?>\n<opencv_storage><camera_matrix type_id="opencv-matrix"><rows>3</rows>'
                   '<cols>3</cols><dt>d</dt><data>1 2 3</data></camera_matrix></opencv_storage>')
    with pytest.raises(io.FormatError, match="an opencv-matrix of 3x3x1 holds 3 numbers"):
        io.load(xml)
    page = tmp_path / "report.html"  # the report given for the camera
    page.write_text("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>\n<title>x: y</title>")
    with pytest.raises(io.FormatError, match=r"report.html: an HTML page \(a --report\?\), not a calibration file"):
        io.load(page)


def test_yaml_files_are_checked_like_json(tmp_path):
    d = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    for name in ("cam.yaml", "cam_ros.yaml"):
        text = cal.save(tmp_path / name).read_text()
        bad = tmp_path / ("bad_" + name)
        bad.write_text(text.replace("image_width: 1280", "image_width: 0"))
        with pytest.raises(io.FormatError, match="image size"):
            io.load(bad)


def test_a_byte_order_mark_is_read_and_folders_are_not_files(tmp_path):
    path = _edited(tmp_path, lambda doc: None)
    bom = tmp_path / "bom.json"
    bom.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert io.load(bom).model == io.load(path).model
    with pytest.raises(io.FormatError, match="a folder, not a calibration file"):
        io.load(tmp_path)
    deep = tmp_path / "deep.json"
    deep.write_text('{"format": "camcal", "format_version": 1, "meta": ' + "[" * 100000 + "]" * 100000 + "}")
    with pytest.raises(io.FormatError, match="deep.json"):
        io.load(deep)


@pytest.mark.parametrize("name", ["c.json", "c.yaml", "c_ros.yaml"])
def test_save_refuses_what_load_would_and_writes_nothing(tmp_path, name):
    d = camcal.synth.correspondences(6, noise=0.1)
    good = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    edits = {
        "K holds NaN": lambda c: c.K.__setitem__((0, 0), np.nan),
        "distortion coefficients for model brown5": lambda c: setattr(c, "dist", c.dist[:4]),
        "image size": lambda c: setattr(c, "image_size", (0, 0)),
        "covariance of shape": lambda c: setattr(c, "covariance", np.eye(3)),
    }
    for why, edit in edits.items():
        cal = copy.deepcopy(good)
        edit(cal)
        with pytest.raises(io.FormatError, match=f"cannot write .*{name}: the calibration is not usable: .*{why}"):
            cal.save(tmp_path / name)
        assert list(tmp_path.iterdir()) == []
    assert camcal.load(good.save(tmp_path / name)).model == good.model
    # numpy's numbers are numbers (a Calibration built from arrays)
    cal = dataclasses.replace(good, image_size=tuple(np.array(good.image_size)),
                              meta={**good.meta, "square": np.float64(0.03), "unit": "m", "pattern": tuple(np.array([9, 6]))})
    back = camcal.load(cal.save(tmp_path / f"numpy_{name}"))
    assert back.image_size == good.image_size and tuple(back.image_size) == (1280, 960)


def test_concurrent_saves_without_force_write_once(tmp_path):
    # The existence check and the rename are one step (a hard link): of
    # several writers of a new file, exactly one succeeds.
    import threading

    d = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    for trial in range(10):
        path, results = tmp_path / f"new{trial}.json", []
        barrier = threading.Barrier(6)

        def save():
            barrier.wait()
            try:
                cal.save(path)
                results.append("written")
            except io.OutputExistsError:
                results.append("exists")

        threads = [threading.Thread(target=save) for _ in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert sorted(results) == ["exists"] * 5 + ["written"], results
    assert camcal.load(path).model == cal.model
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"new{i}.json" for i in range(10)]  # no temporary file


def test_a_dangling_link_as_the_output_is_refused_before_the_work(tmp_path):
    (tmp_path / "c.json").symlink_to(tmp_path / "nowhere.json")
    with pytest.raises(io.OutputExistsError, match="c.json exists"):
        io.check_writable(tmp_path / "c.json")
    io.check_writable(tmp_path / "c.json", force=True)  # replaced with --force


def test_an_unreadable_file_is_named_with_what_to_check(tmp_path, monkeypatch):
    path = _edited(tmp_path, lambda doc: None)

    def denied(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(type(path), "read_text", denied)  # chmod 000 does not stop root
    with pytest.raises(io.FormatError, match=r"cannot be read \(Permission denied\); check that it is readable"):
        io.load(path)


def test_a_file_removed_between_the_check_and_the_read_is_not_found(tmp_path, monkeypatch):
    path = _edited(tmp_path, lambda doc: None)

    def removed(self, *args, **kwargs):
        raise FileNotFoundError(2, "No such file or directory", str(self))

    monkeypatch.setattr(type(path), "read_text", removed)
    with pytest.raises(FileNotFoundError, match="no such file"):
        io.load(path)


def test_a_file_holding_a_parameter_its_model_lacks_still_re_solves(tmp_path):
    # Files from before calibrate refused such holds (brown5 with k4 held at 0) re-solve with the model's own.
    data = camcal.synth.correspondences(8, noise=0.2)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], fix={"k3": 0.0})
    cal.fixed = {"k3": 0.0, "k4": 0.0}
    cal.save(tmp_path / "old.json")
    old = io.load(tmp_path / "old.json")
    assert camcal.uncertainty.calibration_options(old)["fix"] == {"k3": 0.0}
    again = camcal.uncertainty.recalibrate(old)
    np.testing.assert_allclose(again.K, cal.K, atol=1e-6)


def test_a_skew_opencv_ignores_is_written_with_a_warning(tmp_path):
    data = camcal.synth.correspondences(8, noise=0.2)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], estimate_skew=True)
    cal.K[0, 1] = 1.5  # as a free skew of 1.5 px
    fy, cy, h = cal.K[1, 1], cal.K[1, 2], cal.image_size[1]
    shift = 1.5 * max(cy, h - cy) / fy
    for name in ("s.yaml", "s_ros.yaml"):
        with pytest.warns(io.FormatWarning, match=rf"{name}: the skew 1.5 px .* off by up to {shift:.2g} px"):
            cal.save(tmp_path / name)
        assert io.load(tmp_path / name).K[0, 1] == 1.5
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cal.save(tmp_path / "s.json")  # camcal's own file: no warning
        cal.K[0, 1] = 0.0
        cal.save(tmp_path / "t.yaml")
        cal.K[0, 1] = 1e-6  # moves pixels by far less than 0.01 px
        cal.save(tmp_path / "u.yaml")
    # cv::fisheye takes the skew as projectPoints' alpha = skew / fx
    fisheye = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model="fisheye4")
    fisheye.K[0, 1] = 1.5
    with pytest.warns(io.FormatWarning, match=rf"alpha argument \(pass alpha = skew / fx = {1.5 / fisheye.K[0, 0]:.4g}\)"):
        fisheye.save(tmp_path / "f.yaml")


def test_not_kept_names_what_each_format_drops(tmp_path):
    data = camcal.synth.correspondences(6, noise=0.2)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], fix={"k3": 0.0})
    cal.meta.update(pattern=[9, 6], square=0.03)
    assert io.not_kept(cal, "camcal") == []
    assert io.not_kept(cal, "opencv") == ["the standard deviations and covariance"]
    assert io.not_kept(cal, "ros") == ["the standard deviations and covariance",
                                       "the 6 views (poses, per-view RMS and corners)", "the RMS",
                                       "the board and square size", "that k3 was held"]
    for points in (cal.object_points, cal.image_points, cal.residuals):  # a view of a partial board
        points[0] = points[0][:-3]
    assert "the corners (the views hold different numbers of them)" in io.not_kept(cal, "opencv")
    back = io.load(cal.save(tmp_path / "c_ros.yaml"))
    assert io.not_kept(back, "ros") == []
    # what OpenCV's flags cannot hold: a single held cx
    held = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], fix={"cx": 640.0})
    assert io.not_kept(held, "opencv")[-1] == "that cx was held"
    # fisheye4's holds and free skew: in the flags camcal writes (OpenCV 5's bits), read back from its own
    # file; a fisheye file of another tool's is not read by them (OpenCV 4's bits differ)
    for kw, said in ((dict(fix={"k4": 0.0}), "that k4 was held"), (dict(estimate_skew=True), "the skew")):
        fisheye = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model="fisheye4",
                                   **kw)
        assert not any(said in x for x in io.not_kept(fisheye, "opencv")), io.not_kept(fisheye, "opencv")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", io.FormatWarning)  # (the skew that cv2.fisheye reads as alpha)
            path = fisheye.save(tmp_path / f"fe_{'k4' if 'fix' in kw else 'skew'}.yaml")
        back = io.load(path)
        assert back.fixed == dict(fisheye.fixed) and back.meta.get("options", {}).get("estimate_skew", False) == \
            bool(kw.get("estimate_skew"))
        foreign = tmp_path / "foreign.yaml"
        foreign.write_text("".join(line for line in path.read_text().splitlines(keepends=True)
                                   if not line.startswith("camcal_model")))
        theirs = io.load(foreign)
        assert theirs.model == "fisheye4" and theirs.fixed == {} and "options" not in theirs.meta


def test_the_calibration_time_survives_conversions(tmp_path):
    d = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    first = json.loads(cal.save(tmp_path / "a.json").read_text())["created"]
    cal.meta["created"] = "2020-01-02T03:04:05+00:00"  # as if read from an old file
    io.save(cal, tmp_path / "b.yaml")
    assert 'calibration_time: "Thu Jan 02 03:04:05 2020"' in (tmp_path / "b.yaml").read_text()
    back = io.load(tmp_path / "b.yaml")
    assert back.meta["created"] == "2020-01-02T03:04:05+00:00"
    doc = json.loads(io.save(back, tmp_path / "c.json").read_text())
    assert doc["created"] == "2020-01-02T03:04:05+00:00" and "created" not in doc["meta"]
    assert io.load(tmp_path / "c.json").meta["created"] == "2020-01-02T03:04:05+00:00"
    assert first.endswith("+00:00")  # a new calibration: now, in UTC


def test_not_kept_names_a_lost_aspect_ratio_projection_and_model_name(tmp_path):
    d = camcal.synth.correspondences(8, noise=0.2)
    tied = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"], model="fisheye4",
                            fix_aspect_ratio=True)
    assert "that the aspect ratio fx/fy was held" in io.not_kept(tied, "ros")
    assert "that the aspect ratio fx/fy was held" not in io.not_kept(tied, "opencv")  # (camcal's flags: read back)
    radial = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"], model="radial3")
    assert io.not_kept(radial, "ros")[-1] == "the model's name (radial3: read back as brown5, the same projection)"
    P = radial.K.copy()
    P[0, 0] *= 0.8
    ros = io.load(io.save(radial, tmp_path / "r_ros.yaml", projection=P))
    assert "the ROS projection_matrix (the rectified camera)" in io.not_kept(ros, "opencv")
    assert io.not_kept(ros, "ros") == []
    # the P camcal writes by itself is no loss: written from any file, it comes back
    own = io.load(io.save(radial, tmp_path / "own_ros.yaml"))
    assert "the ROS projection_matrix (the rectified camera)" not in io.not_kept(own, "opencv")


def test_calibration_times_are_utc_and_english_whatever_the_offset():
    meta = {"created": "2024-01-01T12:00:00+02:00"}
    assert io._opencv_time(io._created(meta["created"])) == "Mon Jan 01 10:00:00 2024"
    assert io._opencv_created({"calibration_time": "Mon Jan 01 10:00:00 2024"}) == "2024-01-01T10:00:00+00:00"
    assert io._opencv_created({"calibration_time": "Thu Feb  5 7:03:09 2015"}) == "2015-02-05T07:03:09+00:00"
    for bad in ("", "yesterday", "Mon Foo 01 10:00:00 2024", "Mon Feb 30 10:00:00 2024", None):
        assert io._opencv_created({"calibration_time": bad}) is None
    assert io._created("not a time").tzinfo is not None  # now, in UTC


def test_an_opencv_board_that_is_no_chessboard_is_dropped_not_the_camera(tmp_path):
    d = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    cal.meta.update(pattern=[9, 6], square=0.03)
    text = cal.save(tmp_path / "c.yaml").read_text().replace("board_width: 9", "board_width: 0")
    (tmp_path / "z.yaml").write_text(text)
    with pytest.warns(io.FormatWarning, match="board_width 0 and board_height 6 are no chessboard's"):
        back = io.load(tmp_path / "z.yaml")
    np.testing.assert_array_equal(back.K, cal.K)
    assert "pattern" not in back.meta and back.object_points == []


def test_load_reads_an_unlabelled_fisheye_file_with_model(tmp_path):
    """cv2.fisheye.calibrate's 4 coefficients written by cv2.FileStorage
    without a distortion_model: model="fisheye4" says how to read them."""
    cv2 = pytest.importorskip("cv2")
    K = np.array([[563.6, 0.0, 651.3], [0.0, 564.7, 499.2], [0.0, 0.0, 1.0]])
    D = np.array([0.0713, -0.0186, 0.0187, -0.0063])
    path = tmp_path / "lens.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    for key, value in (("image_width", 1280), ("image_height", 960), ("camera_matrix", K),
                       ("distortion_coefficients", D.reshape(1, 4))):
        fs.write(key, value)
    fs.release()
    with pytest.warns(io.FormatWarning, match="read as OpenCV's pinhole"):
        assert camcal.load(path).model == "brown5"
    with warnings.catch_warnings():
        warnings.simplefilter("error")                     # no warning: the model was said
        fish = camcal.load(path, model="fisheye4")
    assert fish.model == "fisheye4"
    np.testing.assert_array_equal(fish.dist, D)
    uv = np.array([[100.0, 80.0], [1200.0, 900.0], [640.0, 480.0]])
    theirs = cv2.fisheye.undistortPoints(uv.reshape(-1, 1, 2), K, D).reshape(-1, 2)
    np.testing.assert_allclose(camcal.undistort_points(uv, fish, new_K=np.eye(3)), theirs, atol=1e-6)
    with pytest.raises(io.FormatError, match="more than model none's 0"):
        camcal.load(path, model="none")
    labelled = tmp_path / "labelled.yaml"
    labelled.write_text(path.read_text() + "distortion_model: plumb_bob\n")
    with pytest.raises(io.FormatError, match="the file says its model is brown5, not fisheye4"):
        camcal.load(labelled, model="fisheye4")
    cal = fake_calibration("brown5")
    io.save(cal, tmp_path / "c.json")
    with pytest.raises(io.FormatError, match="holds a brown5 calibration, not fisheye4"):
        camcal.load(tmp_path / "c.json", model="fisheye4")
    with pytest.raises(camcal.InvalidInputError, match="model 'fish' is not a camcal model"):
        camcal.load(path, model="fish")


def test_ros_1_echo_zero_rectification_and_an_empty_model_field(tmp_path):
    c = fake_calibration("brown5")
    flat = ", ".join(repr(float(v)) for v in c.K.ravel())
    dist = ", ".join(repr(float(v)) for v in c.dist)
    echo = tmp_path / "info1.yaml"                    # ROS 1: rostopic echo -n 1 /camera_info
    echo.write_text(f"header:\n  seq: 3\n  frame_id: \"cam\"\nheight: 960\nwidth: 1280\ndistortion_model: "
                    f"\"plumb_bob\"\nD: [{dist}]\nK: [{flat}]\nR: [0, 0, 0, 0, 0, 0, 0, 0, 0]\n"
                    f"P: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\nbinning_x: 0\n---\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")                 # an all-zero R is "not filled in", not a rotation
        got = io.load(echo)
    np.testing.assert_array_equal(got.K, c.K)
    np.testing.assert_array_equal(got.dist, c.dist)
    ros = tmp_path / "zero_ros.yaml"
    io.save(c, ros)
    ros.write_text(ros.read_text().replace("data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]",
                                           "data: [0, 0, 0, 0, 0, 0, 0, 0, 0]"))
    assert "ros_rectification" not in io.load(ros).meta
    cv = tmp_path / "cv4.yaml"
    cv.write_text("%YAML:1.0\n---\nimage_width: 1280\nimage_height: 960\ndistortion_model: \"\"\ncamera_matrix: "
                  f"!!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [{flat}]\n"
                  "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n"
                  "   data: [0.07, -0.02, 0.02, -0.006]\n")
    assert io.load(cv, model="fisheye4").model == "fisheye4"      # an empty field says nothing
    cv.write_text(cv.read_text().replace('distortion_model: ""', "fisheye_model: 0"))
    with pytest.raises(io.FormatError, match="the file says its model is brown5, not fisheye4"):
        io.load(cv, model="fisheye4")                              # fisheye_model 0 says pinhole


def test_yaml_aliases_and_deep_nesting_are_refused_at_once(tmp_path):
    # Nine anchors, each nine times the one before: 9**9 numbers if expanded.
    text = "%YAML:1.0\n---\na: &a [1,1,1,1,1,1,1,1,1]\n"
    text += "".join(f"{chr(98 + i)}: &{chr(98 + i)} [{','.join([f'*{chr(97 + i)}'] * 9)}]\n" for i in range(8))
    (tmp_path / "bomb.yaml").write_text(text + "image_width: 640\nimage_height: 480\ncamera_matrix: *i\n")
    with pytest.raises(io.FormatError, match=r"bomb.yaml: holds more than 2,000,000 values \(YAML aliases expanded\)"):
        io.load(tmp_path / "bomb.yaml")
    # An alias as yaml.safe_dump writes one (a list used twice) is read.
    import yaml

    d = camcal.synth.correspondences(6, noise=0.1)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    doc = yaml.safe_load(cal.save(tmp_path / "c_ros.yaml").read_text())
    zeros = [0.0] * 5
    doc["distortion_coefficients"]["data"] = zeros
    doc["extra"] = zeros
    text = yaml.safe_dump(doc)
    assert "&id001" in text and "*id001" in text
    (tmp_path / "shared_ros.yaml").write_text(text)
    np.testing.assert_array_equal(io.load(tmp_path / "shared_ros.yaml").dist, np.zeros(5))
    (tmp_path / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(io.FormatError, match="deep.json: nested too deeply to be a calibration file"):
        io.load(tmp_path / "deep.json")


def test_display_names_tell_repeated_names_apart():
    from camcal._files import display_names

    assert display_names(["/x/a.jpg", "/y/b.jpg"]) == ["a.jpg", "b.jpg"]
    assert display_names(["/x/day1/a.jpg", "/x/day2/a.jpg", "/x/day2/b.jpg"]) == \
        ["day1/a.jpg", "day2/a.jpg", "day2/b.jpg"]
    assert display_names(["/a.jpg", "/x/a.jpg"]) == ["a.jpg", "x/a.jpg"]
    assert display_names([]) == []


def test_dumps_is_the_text_save_writes(tmp_path):
    c = fake_calibration("rational8")
    for fmt, name in (("camcal", "c.json"), ("opencv", "c.yaml"), ("ros", "c_ros.yaml")):
        text = io.dumps(c, fmt)
        path = tmp_path / f"from_text_{name}"
        path.write_text(text)
        np.testing.assert_array_equal(io.load(path).K, io.load(io.save(c, tmp_path / name)).K)
    with pytest.raises(io.FormatError, match="format='xml': use one of"):
        io.dumps(c, "xml")
    with pytest.raises(io.FormatError, match="projection= is for ROS camera_info only"):
        io.dumps(c, "opencv", projection=c.K)


@pytest.mark.parametrize("key", ["dist_coeffs", "D", "distCoeffs", "dist"])
def test_opencv_camera_matrix_with_coefficients_under_another_name(tmp_path, key):
    # cv2 scripts write camera_matrix with dist_coeffs (or D): the coefficients are read, not dropped
    cv2 = pytest.importorskip("cv2")
    K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    D = np.array([[-0.2, 0.05, 0.001, -0.002, 0.01]])
    path = str(tmp_path / "c.yaml")
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", K)
    fs.write(key, D)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.release()
    c = io.load(path)
    assert c.model == "brown5"
    np.testing.assert_array_equal(c.dist, D.ravel())


def test_opencv_camera_matrix_without_coefficients_says_so(tmp_path):
    cv2 = pytest.importorskip("cv2")
    path = str(tmp_path / "c.yaml")
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.eye(3) * [500, 500, 1])
    fs.write("coefficients", np.zeros((1, 5)))                   # a name camcal does not know
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.release()
    with pytest.warns(io.FormatWarning, match="no distortion coefficients .looked for distortion_coefficients, "
                                              "distCoeffs, dist_coeffs, D, dist.: read as a camera without"):
        assert io.load(path).model == "none"
