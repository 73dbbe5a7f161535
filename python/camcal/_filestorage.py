"""OpenCV's ``cv2.FileStorage`` files in XML and JSON, read into the mapping
the YAML reader gives (``opencv-matrix`` and ``opencv-nd-matrix`` nodes as
arrays); and what the YAML reader shares: the array of such a node, and
numbers in OpenCV's spellings (:func:`number`).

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

#: The spellings of non-finite numbers in OpenCV's files (``.Nan``), in
#: JSON and elsewhere, lower case.
_SPECIAL = {"nan": math.nan, ".nan": math.nan, "infinity": math.inf, "inf": math.inf, ".inf": math.inf,
            "-infinity": -math.inf, "-inf": -math.inf, "-.inf": -math.inf}


def number(x) -> float:
    """``x`` as a float: a number, or a string of one (OpenCV's ``.Nan``,
    ``.Inf``, ``-.Inf`` too, which YAML readers leave as strings)."""
    if isinstance(x, str):
        s = x.strip().lower().lstrip("+")
        if s in _SPECIAL:
            return _SPECIAL[s]
    return float(x)


def array(x, shape=None) -> np.ndarray:
    """Nested lists of :func:`number` values as a float64 array."""
    def conv(v):
        return [conv(u) for u in v] if isinstance(v, (list, tuple)) else number(v)

    a = np.array(conv(x), dtype=float)
    return a if shape is None else a.reshape(shape)


def opencv_array(node: dict, path) -> np.ndarray:
    """The array of an ``opencv-matrix`` (``rows``, ``cols``, ``dt``,
    ``data``) or ``opencv-nd-matrix`` (``sizes``, ``dt``, ``data``) node;
    ``dt`` ``"2f"`` has 2 channels, a last axis of 2."""
    data = node.get("data", [])
    data = array(data if isinstance(data, (list, tuple)) else [data]).reshape(-1)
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
    # .Nan, .Inf, -.Inf as JSON's NaN, Infinity: outside strings (each string
    # matched first, and kept as it is)
    def special(m):
        if m.group(1) is not None:
            return m.group(1)
        return "NaN" if m.group(3).lower() == "nan" else f"{m.group(2).lstrip('+')}Infinity"

    text = re.sub(r'("(?:[^"\\]|\\.)*")|(?<=[:,\[\s])([-+]?)\.(?i:(nan|inf))\b', special, text)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: invalid JSON at line {exc.lineno}: {exc.msg}") from None
    if not isinstance(doc, dict):
        raise FormatError(f"{path}: not a calibration file (expected a JSON object with camera_matrix)")
    return _typed(doc, path)


def _scalar(token: str):
    try:
        return int(token)
    except ValueError:
        pass
    try:
        return number(token)
    except ValueError:
        return token


def _text_value(text: str):
    """An element's text: a string in quotes (a quote inside it written
    ``\\"``: :func:`parse_xml`), a scalar, or a sequence of them; ``""`` for
    none."""
    t = (text or "").strip()
    if len(t) >= 2 and t[0] == t[-1] == '"' and re.fullmatch(r'"(?:[^"\\]|\\.)*"', t):
        return t[1:-1].replace('\\"', '"')  # one string (the usual case)
    items = [m.group(1).replace('\\"', '"') if m.group(1) is not None else _scalar(m.group(2))
             for m in re.finditer(r'"((?:[^"\\]|\\.)*)"|(\S+)', t)]
    if not items:
        return ""
    return items[0] if len(items) == 1 else items


def _matrix_part(tag: str, text: str):
    """A matrix element's ``data`` is numbers, however many (none for an
    empty matrix); the others are as any element's."""
    if tag == "data":
        return [_scalar(v) for v in (text or "").split()]
    return _text_value(text)


def _element(e, path):
    kids = list(e)
    if e.get("type_id") in ("opencv-matrix", "opencv-nd-matrix"):
        return opencv_array({k.tag: _matrix_part(k.tag, k.text) for k in kids}, path)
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
    try:  # (a quote inside a string is &quot;: as \" it stays inside the string's quotes, as in the JSON)
        root = ET.fromstring(text.replace("&quot;", '\\"'))
    except ET.ParseError as exc:
        raise FormatError(f"{path}: invalid XML ({exc})") from None
    if root.tag != "opencv_storage":
        raise FormatError(f"{path}: an XML file whose root is <{root.tag}>, not OpenCV's <opencv_storage>; camcal "
                          "reads cv2.FileStorage XML, camcal JSON, OpenCV YAML and ROS YAML")
    data = _element(root, path)
    return data if isinstance(data, dict) else {}
