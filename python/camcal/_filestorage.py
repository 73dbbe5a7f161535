"""OpenCV's ``cv2.FileStorage`` files in XML and JSON, read into the mapping
the YAML reader gives (``opencv-matrix`` and ``opencv-nd-matrix`` nodes as
arrays), and the array of such a node, which the YAML reader shares.

The two syntaxes, as ``cv2.FileStorage`` writes them (OpenCV 4 and 5)::

    <opencv_storage>                          {
    <image_width>640</image_width>              "image_width": 640,
    <camera_matrix type_id="opencv-matrix">     "camera_matrix": {"type_id": "opencv-matrix",
      <rows>3</rows><cols>3</cols><dt>d</dt>        "rows": 3, "cols": 3, "dt": "d",
      <data>500. 0. 319.5 ...</data>                "data": [500.0, 0.0, 319.5, ...]},
    </camera_matrix>                            "avg_reprojection_error": .Nan
    <avg_reprojection_error>.Nan</...>        }
    <calibration_time>"Thu Dec 24"</...>
    </opencv_storage>

An XML element's text is a scalar, a quoted string, or a sequence of them
separated by spaces; a sequence of structures has ``<_>`` elements. The JSON
is JSON but for OpenCV's ``.Nan``, ``.Inf`` and ``-.Inf``.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np

from ._files import FormatError

#: OpenCV's names of non-finite numbers, as written in its files.
_SPECIAL = {".nan": math.nan, ".inf": math.inf, "-.inf": -math.inf, "+.inf": math.inf}


def opencv_array(node: dict, path) -> np.ndarray:
    """The array of an ``opencv-matrix`` (``rows``, ``cols``, ``dt``,
    ``data``) or ``opencv-nd-matrix`` (``sizes``, ``dt``, ``data``) node;
    ``dt`` ``"2f"`` has 2 channels, a last axis of 2."""
    data = np.asarray(node.get("data", []), dtype=np.float64).reshape(-1)
    channels = int(re.match(r"\d*", str(node.get("dt", "d")).strip('"')).group() or 1)
    if "sizes" in node:
        sizes = node.get("sizes") or []
        sizes = [int(v) for v in (sizes if isinstance(sizes, (list, tuple)) else [sizes])]
        if data.size != math.prod(sizes) * channels:
            raise FormatError(f"{path}: an opencv-nd-matrix of sizes {sizes} x {channels} channels holds "
                              f"{data.size} numbers")
        return data.reshape(*sizes, channels) if channels > 1 else data.reshape(sizes)
    rows, cols = int(node["rows"]), int(node["cols"])
    if data.size != rows * cols * channels:
        raise FormatError(f"{path}: an opencv-matrix of {rows}x{cols}x{channels} holds {data.size} numbers")
    return data.reshape(rows, cols * channels) if channels == 1 else data.reshape(rows, cols, channels)


def _typed(value, path):
    """Matrices (dicts with an OpenCV ``type_id``) as arrays, throughout."""
    if isinstance(value, dict):
        if value.get("type_id") in ("opencv-matrix", "opencv-nd-matrix"):
            return opencv_array(value, path)
        return {k: _typed(v, path) for k, v in value.items()}
    if isinstance(value, list):
        return [_typed(v, path) for v in value]
    return value


def parse_json(text: str, path) -> dict:
    """A ``cv2.FileStorage`` JSON file's top-level mapping."""
    # .Nan, .Inf, -.Inf as JSON's NaN, Infinity (a value: after ':', ',' or '[')
    text = re.sub(r"(?<=[:,\[\s])([-+]?)\.(?i:(nan|inf))\b",
                  lambda m: "NaN" if m.group(2).lower() == "nan" else f"{m.group(1).lstrip('+')}Infinity", text)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: invalid JSON at line {exc.lineno}: {exc.msg}") from None
    if not isinstance(doc, dict):
        raise FormatError(f"{path}: not a calibration file (expected a JSON object with camera_matrix)")
    return _typed(doc, path)


def _scalar(token: str):
    low = token.lower()
    if low in _SPECIAL:
        return _SPECIAL[low]
    try:
        return int(token)
    except ValueError:
        pass
    try:
        return float(token)
    except ValueError:
        return token


def _text_value(text: str):
    """An element's text: a quoted string, a scalar, or a sequence of them."""
    items = [m.group(1) if m.group(1) is not None else _scalar(m.group(2))
             for m in re.finditer(r'"((?:[^"\\]|\\.)*)"|(\S+)', text or "")]
    if not items:
        return ""
    return items[0] if len(items) == 1 else items


def _element(e, path):
    kids = list(e)
    if e.get("type_id") in ("opencv-matrix", "opencv-nd-matrix"):
        return opencv_array({k.tag: _text_value(k.text) for k in kids}, path)
    if not kids:
        return _text_value(e.text)
    if all(k.tag == "_" for k in kids):
        return [_element(k, path) for k in kids]
    out: dict = {}
    for k in kids:
        out.setdefault(k.tag, _element(k, path))  # (the first of a repeated key, as the YAML reader)
    return out


def parse_xml(text: str, path) -> dict:
    """A ``cv2.FileStorage`` XML file's ``<opencv_storage>`` mapping."""
    import xml.etree.ElementTree as ET

    if re.search(r"<!(DOCTYPE|ENTITY)", text[:4096], re.IGNORECASE):
        raise FormatError(f"{path}: an XML file with a DOCTYPE or entities, which cv2.FileStorage never writes; "
                          "camcal does not read them")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise FormatError(f"{path}: invalid XML ({exc})") from None
    if root.tag != "opencv_storage":
        raise FormatError(f"{path}: an XML file whose root is <{root.tag}>, not OpenCV's <opencv_storage>; camcal "
                          "reads cv2.FileStorage XML, camcal JSON, OpenCV YAML and ROS YAML")
    data = _element(root, path)
    return data if isinstance(data, dict) else {}
