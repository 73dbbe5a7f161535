"""Read and write calibrations: camcal JSON, OpenCV YAML, ROS camera_info YAML.

Three formats, chosen by :func:`save` from the file name (or ``format=``) and
recognised by :func:`load` from the content:

``camcal`` (``.json``)
    Everything in a :class:`~camcal.calibration.Calibration`: the model, the
    standard deviations and covariance, the pose, RMS and correspondences of
    every view, the inputs (pattern, square size and unit, options, fixed
    parameters). Floats are written with ``repr`` precision, so a saved and
    re-loaded calibration is bit-for-bit the same. Non-finite numbers (an
    undetermined parameter has ``std = inf``) are written as the strings
    ``"Infinity"``, ``"-Infinity"``, ``"NaN"`` to keep the file standard JSON.
``opencv`` (``.yaml``, ``.yml``)
    What OpenCV's ``calibration.cpp`` sample writes (``%YAML:1.0``,
    ``!!opencv-matrix``), readable with ``cv2.FileStorage``. A ``fisheye4``
    calibration is what ``cv2.fisheye.calibrate`` gives: ``camera_matrix``
    and a 4x1 ``distortion_coefficients`` (k1, k2, k3, k4), with the key
    ``distortion_model: "fisheye"`` so that it reads back unambiguously (4
    coefficients alone mean OpenCV's pinhole (k1, k2, p1, p2)). On reading,
    4 coefficients are the fisheye model when ``distortion_model`` is
    ``fisheye`` (or ``equidistant``), ``camcal_model`` is ``fisheye4``,
    ``fisheye_model`` is 1 (OpenCV's ``camera_calibration`` sample), or
    the file name contains ``fisheye``; otherwise they are read as the
    pinhole's with a :class:`FormatWarning`. ``double_sphere`` has no OpenCV form.
    :func:`load` also reads ``cv2.FileStorage``'s XML and JSON (the same
    nodes in another syntax: ``camcal._filestorage``); camcal writes YAML.
``ros`` (``.yaml`` with ``ros`` a word of its name, or ``format="ros"``)
    A ROS ``camera_info`` file (``camera_calibration_parsers``); ``fisheye4``
    is ROS's ``equidistant`` (the same k1..k4 as cv::fisheye), and
    ``double_sphere`` has no ROS form. Its
    ``projection_matrix`` is ``[K' | 0]`` with the alpha-0 view
    (:func:`ros_projection`: that of ``camcal undistort``'s default and,
    for a pinhole model, of ROS's ``camera_calibration``); ``projection=``
    gives another.
    ``rectification_matrix`` is the identity (monocular camera), but for a
    calibration read from a ROS file whose ``rectification_matrix`` is not
    (a stereo pair's): that one is written back, with its
    ``projection_matrix`` as it was (baseline and all), unless
    ``projection`` is given. Reading such a file warns that camcal's
    undistortion does not apply the rotation.

Example
-------
>>> import camcal
>>> from camcal import io
>>> data = camcal.synth.correspondences(10, noise=0.2)   # exact corners + 0.2 px noise
>>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
>>> io.save(cal, "camera.json")
PosixPath('camera.json')
>>> io.convert("camera.json", "camera_ros.yaml")
PosixPath('camera_ros.yaml')
>>> io.load("camera_ros.yaml").K[:2].round(1)
array([[1049.8,    0. ,  641.1],
       [   0. , 1047.1,  478.4]])
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import numbers
import os
import re
import warnings
from pathlib import Path

import numpy as np

from .calib import UNITS
from .calibration import (DIST_LENGTH, DIST_NAMES, DIST_ORDER, FISHEYE_MODELS, MODEL_PARAMETERS, PARAMETER_NAMES,
                          Calibration, views_problem)
from . import _camcal
from ._arrays import _float64, as_camera_matrix
from ._filestorage import array as _arr, number as _num, opencv_array, parse_json, parse_xml
from ._png import png_bytes
from .errors import DegenerateError, InvalidInputError
from .models import MAX_FOCAL_PX, resolve  # noqa: F401  (MAX_FOCAL_PX: also camcal.io.MAX_FOCAL_PX)

__all__ = ["save", "load", "dumps", "convert", "detect_format", "not_kept", "write_png", "FormatError", "FormatWarning",
           "OutputExistsError", "OutputNotWritableError", "FORMATS"]

from ._files import (  # noqa: F401  (re-exported: camcal.io.X)
    FORMATS,
    FormatError,
    FormatWarning,
    OutputExistsError,
    OutputNotWritableError,
    PathTypeError,
    _umask,
    as_path,
    atomic_write,
    check_writable,
    format_for_path,
)

FORMAT_VERSION = 1


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------

def save(calibration: Calibration, path, *, force: bool = False, format: str | None = None,
         projection=None) -> Path:
    """Write a calibration to a file.

    Parameters
    ----------
    calibration : Calibration
        The calibration to write.
    path : str or Path
        Output file. ``.json`` writes camcal JSON; ``.yaml``/``.yml`` writes
        OpenCV YAML, or ROS camera_info YAML if ``ros`` (``ros2``) is a word of
        the file name (``cam_ros.yaml``, ``ros.yml``, ``left_ros2.yaml``; not
        ``prosilica.yaml``).
    force : bool, optional
        Overwrite an existing file.
    format : {None, "camcal", "opencv", "ros"}, optional
        Override the format chosen from the file name.
    projection : (3, 3) array, optional
        ROS only: the camera matrix ``K'`` of the rectified images, written
        as ``projection_matrix = [K' | 0]`` (default: the one of the ROS file
        the calibration was read from, else ``K``). With the
        ``K'`` of :func:`camcal.new_camera_matrix` (or ``camcal undistort``'s
        ``undistorted_camera.json``), ROS's image_proc rectifies as
        ``camcal undistort`` does.

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``force`` is false.
    FormatError
        The format is unknown or cannot express the model (ROS and
        ``thin_prism12``; OpenCV or ROS and ``double_sphere``), or the
        calibration holds what :func:`load` would refuse (NaN in ``K`` or
        ``dist``, a ``dist`` of the wrong length, a covariance of the wrong
        shape): nothing is written.

    Example
    -------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)   # exact corners + 0.2 px noise
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> camcal.io.save(cal, "saved.yaml")
    PosixPath('saved.yaml')
    >>> camcal.io.save(cal, "saved.yaml", force=True)   # replaces it (atomically)
    PosixPath('saved.yaml')
    """
    path = as_path(path)
    try:
        folder = path.is_dir()
    except OSError:  # a name too long for the file system: check_writable says so below
        folder = False
    if folder:  # before its suffix: "a folder", not "no suffix"
        check_writable(path, force=force)
    fmt = format_for_path(path, format)
    if projection is not None and fmt != "ros":
        raise FormatError(f"{path}: projection= is for ROS camera_info files only (this is {fmt})")
    check_writable(path, force=force)
    text = _text(calibration, fmt, path, projection)
    atomic_write(path, text.encode("utf-8"), force=force)
    return path


def dumps(calibration: Calibration, format: str = "camcal", *, projection=None) -> str:
    """The text :func:`save` writes, in ``format`` (``"camcal"`` JSON,
    ``"opencv"`` or ``"ros"`` YAML), for a pipe or a message rather than a
    file; ``projection`` as for :func:`save`. Raises :class:`FormatError`
    as :func:`save` does.

    Example
    -------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> camcal.io.dumps(cal, "ros").splitlines()[:2]
    ['image_width: 1280', 'image_height: 960']
    """
    if format not in FORMATS:
        raise FormatError(f"format={format!r}: use one of {', '.join(map(repr, FORMATS))}")
    if projection is not None and format != "ros":
        raise FormatError(f"projection= is for ROS camera_info only (this is {format})")
    return _text(calibration, format, "the text", projection)


def _text(calibration: Calibration, fmt: str, path, projection) -> str:
    """The file's text in ``fmt``; ``path`` names it in messages."""
    _checked(calibration, path, writing=True)
    if fmt == "camcal":
        text = _to_camcal_json(calibration)
    elif fmt == "opencv":
        text = _to_opencv_yaml(calibration, path)
    else:
        text = _to_ros_yaml(calibration, path, projection)
    if fmt != "camcal":
        _warn_ignored_skew(calibration, path)
    return text


def _warn_ignored_skew(calibration: Calibration, path) -> None:
    """OpenCV's projection and undistortion (``projectPoints``,
    ``initUndistortRectifyMap``, also cv::fisheye's) and ROS read fx, fy, cx,
    cy from ``camera_matrix`` and not the skew ``K[0][1]``: warn when that
    moves pixels, by ``|skew| * max(cy, h - cy) / fy``, as much as 0.01 px."""
    K = np.asarray(calibration.K, dtype=float)
    skew, fy, cy = float(K[0, 1]), float(K[1, 1]), float(K[1, 2])
    shift = abs(skew) * max(abs(cy), abs(calibration.image_size[1] - cy)) / abs(fy) if fy else math.inf
    if skew != 0.0 and not shift < 0.01:
        if calibration.model in FISHEYE_MODELS:  # cv::fisheye takes it as an argument
            ignored = (f"cv2.fisheye.projectPoints reads it only as its alpha argument (pass alpha = skew / fx = "
                       f"{skew / K[0, 0]:.4g}), and cv2.fisheye's undistortion (and ROS) ignore it")
        else:
            ignored = "OpenCV's projectPoints and initUndistortRectifyMap (and ROS, which uses them) ignore it"
        warnings.warn(f"{Path(path).name}: the skew {skew:.4g} px is written as camera_matrix[0][1], but {ignored}: "
                      f"their pixels would be off by up to {shift:.2g} px. camcal reads it back; for those tools, "
                      f"calibrate without --estimate-skew", FormatWarning, stacklevel=_caller_outside_camcal())


def not_kept(calibration: Calibration, format: str, *, projection=None) -> list[str]:
    """What of ``calibration`` a file of ``format`` does not give back (nothing
    for ``"camcal"``), in words: the calibration is written in that format
    (``projection`` as :func:`save` takes it) and read back, and the two
    compared. For telling a user what a conversion drops.

    Example
    -------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> camcal.io.not_kept(cal, "opencv")
    ['the standard deviations and covariance']
    >>> camcal.io.not_kept(cal, "ros")
    ['the standard deviations and covariance', 'the 10 views (poses, per-view RMS and corners)', 'the RMS']
    """
    if format == "camcal":
        return []
    c, name = calibration, f"<{format} file>"
    if format == "opencv":
        back = _from_opencv(_parse_yaml(_to_opencv_yaml(c, name), name), name)
    else:
        back = _from_ros(_parse_yaml(_to_ros_yaml(c, name, projection), name), name)
    lost = []
    if (c.std or np.size(c.covariance)) and not back.std:
        lost.append("the standard deviations and covariance")
    if len(c.rvecs) > len(back.rvecs):
        lost.append(f"the {len(c.rvecs)} views (poses, per-view RMS and corners)")
    elif c.image_points and not back.image_points:
        lost.append("the corners" + (" (the views hold different numbers of them)"
                                     if len({len(p) for p in c.image_points}) > 1 else ""))
    if math.isfinite(c.rms) and not math.isfinite(back.rms):
        lost.append("the RMS")
    if c.meta.get("square") is not None and back.meta.get("square") is None:
        lost.append("the board and square size")
    if c.meta.get("files") and not back.meta.get("files"):
        lost.append("the image file names")
    held = [k for k in c.fixed if k not in back.fixed]
    if held:
        lost.append(f"that {', '.join(held)} {'was' if len(held) == 1 else 'were'} held")
    if "skew" in (c.free_parameters or []) and "skew" not in (back.free_parameters or []) and \
            not (back.meta.get("options") or {}).get("estimate_skew"):
        lost.append("that the skew was estimated")
    if _held_ratio(c) and not _held_ratio(back):
        lost.append("that the aspect ratio fx/fy was held")
    if c.meta.get("ros_projection") is not None and back.meta.get("ros_projection") is None:
        lost.append("the ROS projection_matrix (the rectified camera)")
    if c.meta.get("ros_rectification") is not None and back.meta.get("ros_rectification") is None:
        lost.append("the ROS rectification_matrix (a stereo rectification)")
    if back.model != c.model:
        lost.append(f"the model's name ({c.model}: read back as {back.model}, the same projection)")
    return lost


def _held_ratio(c: Calibration) -> bool:
    """Whether ``c`` holds its aspect ratio (``meta["options"]``)."""
    tie = (c.meta.get("options") or {}).get("fix_aspect_ratio")
    return tie is not None and tie is not False


def _caller_outside_camcal() -> int:
    """The ``stacklevel`` at which a warning issued by the calling function
    names the first caller outside the camcal package (the user's line)."""
    import sys

    here = os.path.dirname(os.path.abspath(__file__))
    level, frame = 1, sys._getframe(1)
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(here + os.sep):
        frame, level = frame.f_back, level + 1
    return level


def load(path, *, model: str | None = None) -> Calibration:
    """Read a calibration written by camcal, OpenCV or ROS.

    The format is recognised from the content. Files without per-view data
    (OpenCV, ROS) give a calibration with empty per-view arrays.

    Parameters
    ----------
    path : str or Path
        The file to read.
    model : str, optional
        How an OpenCV file's coefficients are read where the file does not
        say: ``"fisheye4"`` for 4 coefficients of ``cv2.fisheye.calibrate``
        (by default they are the pinhole's k1, k2, p1, p2, with a
        warning). A model the file contradicts is an error.

    Returns
    -------
    Calibration

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    FormatError
        The file is not a calibration camcal can read, or cannot be read
        (permissions); the message says why.

    Example
    -------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)   # exact corners + 0.2 px noise
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> cal.save("loaded.json")
    PosixPath('loaded.json')
    >>> camcal.io.load("loaded.json").rms == cal.rms
    True
    """
    path = as_path(path)
    if model is not None and (not isinstance(model, str) or model not in MODEL_PARAMETERS):
        raise InvalidInputError(f"model {model!r} is not a camcal model ({', '.join(MODEL_PARAMETERS)})")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if not path.is_file():
        raise FormatError(f"{path}: {'a folder' if path.is_dir() else 'not a regular file'}, not a calibration "
                          "file (give the camcal JSON, OpenCV YAML or ROS YAML file)")
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark is allowed
    except UnicodeDecodeError:
        raise FormatError(f"{path}: not a text file (expected camcal JSON, OpenCV YAML or ROS YAML)") from None
    except FileNotFoundError:  # removed since the check above
        raise FileNotFoundError(f"{path}: no such file") from None
    except OSError as exc:  # permission, I/O error
        raise FormatError(f"{path}: cannot be read ({exc.strerror or exc}); check that it is readable "
                          "(permissions, the disk)") from None
    if text.lstrip()[:14].lower().startswith(("<!doctype html", "<html")):
        raise FormatError(f"{path}: an HTML page (a --report?), not a calibration file; give the camcal JSON, "
                          "OpenCV YAML or ROS YAML file (camcal calibrate -o writes one)")
    fmt = detect_format(text)
    try:
        if fmt == "camcal":
            return _said_model(_checked(_from_camcal_json(text, path), path), model, path)
        syntax = {"<": parse_xml, "{": parse_json}.get(text.lstrip()[:1])  # cv2.FileStorage's XML or JSON
        data = _camera_mapping(syntax(text, path), path) if syntax else _parse_yaml(text, path)
        if fmt == "opencv" or _looks_opencv(data):
            calib = _checked(_from_opencv(data, path, model=model), path)
            for note in calib.meta.get("warnings", []):  # how an ambiguous part was read
                warnings.warn(note, FormatWarning, stacklevel=_caller_outside_camcal())
            return calib
        calib = _said_model(_checked(_from_ros(data, path), path), model, path)
        for note in calib.meta.get("warnings", []):
            warnings.warn(note, FormatWarning, stacklevel=_caller_outside_camcal())
        return calib
    except FormatError:
        raise
    except RecursionError:
        raise FormatError(f"{path}: nested too deeply to be a calibration file (camcal JSON, OpenCV or ROS "
                          "YAML)") from None
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError) as exc:
        raise FormatError(f"{path}: not a valid {fmt} calibration file ({_describe(exc)})") from exc


def _checked(c: Calibration, path, *, writing: bool = False) -> Calibration:
    """``c`` if it is a camera every function takes (model, image size,
    ``K``, ``dist``, standard deviations), else a FormatError naming the
    field: a file edited by hand or by another tool must not pass on NaN, a
    negative focal length or an unknown model to what reads it next; nor
    may :func:`save` write a file that :func:`load` refuses (``writing``)."""
    def bad(why: str) -> FormatError:
        if writing:
            return FormatError(f"cannot write {path}: the calibration is not usable: {why}; fix it before "
                               "saving (nothing was written)")
        return FormatError(f"{path}: {why}; not a usable calibration (write it again with camcal, OpenCV or ROS)")

    if c.model not in DIST_LENGTH:
        raise bad(f"unknown model {c.model!r} (camcal knows {', '.join(DIST_LENGTH)})")
    size = c.image_size
    if not (len(size) == 2 and all(isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))
                                   and 0 < v < 2**31 for v in size)):
        raise bad(f"image size {size!r} is not two positive whole numbers of pixels")
    try:
        K = as_camera_matrix(c.K, "K")
        resolve(c.dist, c.model, "dist")
    except InvalidInputError as exc:
        raise bad(str(exc)) from None
    if len(c.dist) != DIST_LENGTH[c.model]:
        raise bad(f"{len(c.dist)} distortion coefficients for model {c.model}, which has {DIST_LENGTH[c.model]}")
    if not max(K[0, 0], K[1, 1]) <= MAX_FOCAL_PX:
        raise bad(f"focal lengths fx = {K[0, 0]:g}, fy = {K[1, 1]:g} px, beyond any camera's ({MAX_FOCAL_PX:g})")
    if (why := views_problem(c)) is not None:
        raise bad(why)
    negative = [k for k, v in c.std.items() if v < 0]
    if negative:
        raise bad(f"negative standard deviation of {negative[0]}")
    own = ("fx", "fy", "cx", "cy", "skew") + tuple(MODEL_PARAMETERS[c.model])
    strange = [p for p in (c.free_parameters or []) if p not in own]
    if strange:
        raise bad(f"free parameter {strange[0]!r} is not one of model {c.model}'s ({', '.join(own)})")
    if not (math.isnan(c.rms) or 0 <= c.rms < math.inf):
        raise bad(f"RMS {c.rms!r} is not a reprojection error (a finite number of pixels, 0 or more)")
    n = len(c.free_parameters)
    if np.size(c.covariance) and np.shape(c.covariance) != (n, n):
        raise bad(f"a covariance of shape {np.shape(c.covariance)} for {n} free parameters")
    unit, square = c.meta.get("unit"), c.meta.get("square")
    pattern = c.meta.get("pattern")
    if pattern is not None and not (isinstance(pattern, (list, tuple)) and len(pattern) == 2
                                    and all(_whole_number(v) and v >= 2 for v in pattern)):
        raise bad(f"pattern {pattern!r} is not two inner-corner counts of at least 2")
    if unit is not None and unit not in UNITS:
        raise bad(f"unit {unit!r} is not one of {', '.join(UNITS)}")
    if square is not None and not (_real(square) and 0 < square < math.inf):
        raise bad(f"square size {square!r} is not a positive length")
    return c


def convert(in_path, out_path, *, force: bool = False, format: str | None = None) -> Path:
    """Read a calibration in any supported format and write it in another.

    Parameters
    ----------
    in_path : str or Path
        Input file (camcal JSON, OpenCV YAML, XML or JSON, or ROS YAML).
    out_path : str or Path
        Output file; the format follows its name as in :func:`save`.
    force : bool, optional
        Overwrite an existing output.
    format : {None, "camcal", "opencv", "ros"}, optional
        Output format override.

    Example
    -------
    >>> import camcal
    >>> data = camcal.synth.correspondences(8)
    >>> camcal.calibrate(data["object_points"], data["image_points"], data["image_size"]).save("cam.json")
    PosixPath('cam.json')
    >>> camcal.io.convert("cam.json", "cam.yaml")              # OpenCV YAML
    PosixPath('cam.yaml')
    """
    out_path = Path(out_path)
    format_for_path(out_path, format)
    check_writable(out_path, force=force)
    return save(load(in_path), out_path, force=force, format=format)


def detect_format(text: str) -> str:
    """Recognise a calibration file's format from its content:
    ``"camcal"``, ``"opencv"`` or ``"ros"``."""
    stripped = text.lstrip()
    if stripped.startswith("<"):  # cv2.FileStorage's XML (camcal reads no other)
        return "opencv"
    if stripped.startswith("{"):  # camcal's JSON, or cv2.FileStorage's
        return "opencv" if re.search(r'"type_id"\s*:\s*"opencv-', text) and not _is_camcal_json(text) else "camcal"
    if stripped.startswith("%YAML") or "opencv-matrix" in text or "opencv-nd-matrix" in text:
        return "opencv"
    return "ros"


def _is_camcal_json(text: str) -> bool:
    return re.search(r'"format"\s*:\s*"camcal"', text[:4096]) is not None


def write_png(path, image, *, force: bool = False) -> Path:
    """Write an 8- or 16-bit image ((H, W) gray, (H, W, 2) gray + alpha,
    (H, W, 3) RGB or (H, W, 4) RGBA) as PNG, atomically, with numpy and zlib
    only. uint16 images are written with 16 bits a sample; other numbers are
    rounded and clipped to uint8 (booleans are refused: scale them first).

    Example
    -------
    >>> import camcal, numpy as np
    >>> camcal.io.write_png("out.png", np.zeros((480, 640), np.uint16))
    PosixPath('out.png')
    """
    given = type(image).__name__
    try:
        image = np.asarray(image)
        if image.dtype not in (np.uint8, np.uint16):
            image = np.clip(np.rint(_float64(image)), 0, 255).astype(np.uint8)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"image must be an array of numbers (H, W), (H, W, 2), (H, W, 3) or (H, W, 4), "
                                f"got {given} ({exc})") from None
    png = png_bytes(image, name=str(path))
    atomic_write(path, png, force=force)
    return Path(path)


# --------------------------------------------------------------------------
# helpers shared by the formats
# --------------------------------------------------------------------------

def camcal_version() -> str:
    """The installed camcal version, or ``"unknown"``: the compiled
    extension's (maturin takes the package version from the same Cargo
    manifest), without the ~20 ms of ``importlib.metadata``."""
    import sys

    version = getattr(sys.modules.get(__package__ or "camcal"), "__version__", None)
    if version:
        return str(version)
    try:
        from importlib.metadata import version

        return version("camcal")
    except Exception:  # not installed (running from a source tree)
        return "unknown"


def _describe(exc: BaseException) -> str:
    if isinstance(exc, KeyError):
        return f"missing field {exc.args[0]!r}"
    return str(exc)


def _jnum(x):
    """A float as JSON: repr-precise, non-finite values as strings."""
    x = float(x)
    if math.isfinite(x):
        return x
    return "NaN" if math.isnan(x) else ("Infinity" if x > 0 else "-Infinity")


class _Raw(str):
    """JSON text, written by :func:`_encode` as it is."""


def _jarr(a):
    """A float array as JSON: nested lists, numbers repr-precise, non-finite
    values as strings (``_camcal.json_array``, some 15x faster than json's
    own float formatting: most of a calibration file's writing time)."""
    # aligned and C-ordered: a field of a packed structured array is an f8
    # view whose strides the binding cannot read
    a = np.require(a, dtype=np.float64, requirements="CA")
    if a.ndim == 0:
        return _jnum(a)
    return _Raw(_camcal.json_array(a))


def _jsonable(obj):
    """Meta values as JSON (tuples -> lists, numpy scalars -> Python; arrays
    -> ``{"__ndarray__": nested list, "dtype", "shape"}`` so that
    :func:`_unjson` gives them back exactly)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        data = _jarr(obj) if obj.dtype.kind == "f" else obj.tolist()
        return {"__ndarray__": data, "dtype": str(obj.dtype), "shape": list(obj.shape)}
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        return _jnum(obj)
    if isinstance(obj, (int, str)) or obj is None:
        return obj
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return str(obj)


def _unjson(obj):
    """Inverse of :func:`_jsonable` (arrays come back as arrays)."""
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            dtype = np.dtype(obj.get("dtype", "float64"))
            shape = tuple(obj.get("shape", ()))
            data = _arr(obj["__ndarray__"]) if dtype.kind == "f" else np.array(obj["__ndarray__"], dtype=dtype)
            return data.astype(dtype).reshape(shape)
        return {k: _unjson(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_unjson(v) for v in obj]
    return obj


def _whole_number(x) -> bool:
    """A number with a whole value (a JSON one, or numpy's; not a bool or
    a string)."""
    return _real(x) and math.isfinite(x) and x == int(x)


def _real(x) -> bool:
    """A real number: Python's or numpy's, not a bool or a string."""
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _empty_views() -> dict:
    return dict(rvecs=np.zeros((0, 3)), tvecs=np.zeros((0, 3)), per_view_rms=np.zeros(0), residuals=[],
                std_rvecs=np.zeros((0, 3)), std_tvecs=np.zeros((0, 3)))


#: ``distortion_model`` values (OpenCV fisheye files, ROS) that mean camcal's fisheye4.
_FISHEYE_NAMES = ("fisheye", "fisheye4", "equidistant", "kannala_brandt", "kannala-brandt", "kb4")

#: Models no OpenCV or ROS file can hold.
_CAMCAL_ONLY = ("double_sphere",)


def _dist_names(c: Calibration) -> tuple[str, ...]:
    names = DIST_NAMES.get(c.model)
    return tuple(names) if names is not None else tuple(DIST_ORDER[: len(c.dist)])


def _refuse_camcal_only(c: Calibration, path, fmt: str) -> None:
    if c.model in _CAMCAL_ONLY:
        raise FormatError(f"{path}: the {c.model} model has no {fmt} form ({fmt} files hold pinhole models and, "
                          "as fisheye4, the cv::fisheye / equidistant model); save it as .json (camcal), or "
                          "calibrate with model fisheye4 for an OpenCV or ROS file")


def _said_model(calib: Calibration, model: str | None, path) -> Calibration:
    """``calib``, unless ``load(model=)`` names another model than the
    file's own (camcal JSON and ROS files say theirs)."""
    if model is not None and calib.model != model:
        raise FormatError(f"{path}: holds a {calib.model} calibration, not {model}; model= tells how an OpenCV "
                          "file's coefficients are read where it does not say")
    return calib


def _model_from_dist(n: int, hint: str | None, path, *, name_hint: bool = False) -> str:
    """The model of ``n`` coefficients. ``hint``: the file's ``camcal_model``
    or ``distortion_model``; ``name_hint``: the file name says fisheye."""
    if hint:
        hint = str(hint).strip()
        if hint.lower() in _FISHEYE_NAMES:
            return "fisheye4"
        if hint not in MODEL_PARAMETERS:
            raise FormatError(f"{path}: unknown distortion model {hint!r}; "
                              f"camcal knows {', '.join(MODEL_PARAMETERS)} (and 'fisheye' for fisheye4)")
        return hint
    if n == 4 and name_hint:
        return "fisheye4"  # a cv::fisheye file named as such (cv2.fisheye.calibrate + FileStorage)
    for model in ("none", "brown5", "rational8", "thin_prism12"):
        if DIST_LENGTH[model] == n:
            return model
    if n == 4:
        return "brown5"  # OpenCV's (k1, k2, p1, p2): k3 = 0
    if n == 14:
        return "thin_prism12"  # OpenCV's tilted model (CALIB_TILTED_MODEL): with tau_x = tau_y = 0, this one
    raise FormatError(f"{path}: {n} distortion coefficients; camcal reads 0, 4, 5, 8, 12 or 14 (the last two "
                      "tilt terms 0) (OpenCV order k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 tau_x tau_y)")


def _fit_dist(dist: np.ndarray, model: str, path) -> np.ndarray:
    n = DIST_LENGTH.get(model, len(dist))
    if len(dist) > n:
        if len(dist) == 14 and n == 12 and np.any(dist[12:] != 0):
            raise FormatError(f"{path}: nonzero tilt terms (tau_x, tau_y = {dist[12]:g}, {dist[13]:g}): camcal "
                              "has no tilted-sensor model; calibrate the camera with camcal (thin_prism12 takes "
                              "the same lens terms)")
        if np.any(dist[n:] != 0):
            raise FormatError(f"{path}: {len(dist)} distortion coefficients with nonzero "
                              f"entries beyond the {n} of model {model}")
        return dist[:n].copy()
    out = np.zeros(n)
    out[: len(dist)] = dist
    return out


def _bare_calibration(path, *, model, image_size, K, dist, rms=math.nan, **views) -> Calibration:
    parts = _empty_views()
    parts.update(views)
    return Calibration(model=model, image_size=image_size, K=K, dist=dist, rms=float(rms), std={},
                       covariance=np.zeros((0, 0)), free_parameters=[], sigma=math.nan, iterations=0,
                       stop_reason=f"loaded from {Path(path).name}", **parts)


# --------------------------------------------------------------------------
# camcal JSON
# --------------------------------------------------------------------------

_META_TOP = ("pattern", "square", "unit", "options")
_CORE_FIELDS = {"model", "image_size", "K", "dist", "rvecs", "tvecs", "rms", "per_view_rms", "residuals", "std",
                "std_rvecs", "std_tvecs", "covariance", "free_parameters", "sigma", "iterations", "stop_reason",
                "object_points", "image_points", "fixed", "meta"}


def _to_camcal_json(c: Calibration) -> str:
    meta = dict(c.meta or {})
    files = list(meta.pop("files", []) or [])
    created = _created(meta.pop("created", None))
    n_views = len(c.rvecs)
    views = []
    for i in range(n_views):
        view = {"file": str(files[i]) if i < len(files) else None,
                "rvec": _jarr(c.rvecs[i]), "tvec": _jarr(c.tvecs[i])}
        if len(c.std_rvecs) > i:
            view["std_rvec"] = _jarr(c.std_rvecs[i])
        if len(c.std_tvecs) > i:
            view["std_tvec"] = _jarr(c.std_tvecs[i])
        if len(c.per_view_rms) > i:
            view["rms"] = _jnum(c.per_view_rms[i])
        if len(c.image_points) > i:
            view["n_corners"] = int(len(c.image_points[i]))
            view["image_points"] = _jarr(np.asarray(c.image_points[i]).reshape(-1, 2))
        if len(c.object_points) > i:
            view["object_points"] = _jarr(np.asarray(c.object_points[i]).reshape(-1, 3))
        if len(c.residuals) > i:
            view["residuals"] = _jarr(np.asarray(c.residuals[i]).reshape(-1, 2))
        views.append(view)
    doc = {
        "format": "camcal",
        "format_version": FORMAT_VERSION,
        "camcal_version": camcal_version(),
        "created": created.isoformat(timespec="seconds"),
        "model": c.model,
        "image_size": [int(c.image_size[0]), int(c.image_size[1])],
        "parameters": {k: _jnum(v) for k, v in c.parameters().items()
                       if k in ("fx", "fy", "cx", "cy", "skew") or k in _dist_names(c)},
        "K": _jarr(c.K),
        "dist": _jarr(c.dist),
        "std": {k: _jnum(v) for k, v in c.std.items()},
        "rms": _jnum(c.rms),
        "sigma": _jnum(c.sigma),
        "iterations": int(c.iterations),
        "stop_reason": c.stop_reason,
        "free_parameters": list(c.free_parameters),
        "covariance": _jarr(np.atleast_2d(np.asarray(c.covariance, dtype=float))) if np.size(c.covariance) else [],
        "fixed": {k: _jnum(v) for k, v in c.fixed.items()},
    }
    for key in _META_TOP:
        if key in meta:
            doc[key] = _jsonable(meta.pop(key))
    doc["meta"] = _jsonable(meta)
    # fields added to Calibration after format_version 1 (pose_covariance, ...)
    doc["extra"] = {f.name: _jsonable(getattr(c, f.name)) for f in dataclasses.fields(c)
                    if f.name not in _CORE_FIELDS}
    doc["views"] = views
    return _dump(doc)


def _encode(v) -> str:
    """Compact JSON of dicts, lists, strings, numbers, None and :class:`_Raw`
    text (as ``json.dumps(v, allow_nan=False, separators=(",", ":"))``)."""
    if isinstance(v, _Raw):
        return v
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dict):
        return "{" + ",".join(f"{json.dumps(str(k))}:{_encode(x)}" for k, x in v.items()) + "}"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(map(_encode, v)) + "]"
    return json.dumps(v, allow_nan=False)


def _dump(doc: dict) -> str:
    """JSON with one top-level field a line (lists of records: one record a
    line), arrays kept compact: readable, and fast to write."""
    lines = []
    for key, value in doc.items():
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            body = "[\n" + ",\n".join("  " + _encode(v) for v in value) + "\n ]"
        else:
            body = _encode(value)
        lines.append(f" {json.dumps(key)}: {body}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def _from_camcal_json(text: str, path) -> Calibration:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from None
    if isinstance(doc, dict) and doc.get("format") == "camcal-corners":
        raise FormatError(f"{path}: the corners camcal detect found (\"format\": \"camcal-corners\"), not a "
                          "calibration; calibrate from the photos: camcal calibrate PHOTOS... --pattern ...")
    if not isinstance(doc, dict) or doc.get("format") != "camcal":
        raise FormatError(f"{path}: a JSON file but not a camcal calibration (no \"format\": \"camcal\")")
    version = doc.get("format_version")
    if version != FORMAT_VERSION:
        raise FormatError(f"{path}: camcal format_version {version!r}; this camcal reads version "
                          f"{FORMAT_VERSION} (upgrade camcal)")
    model = doc["model"]
    dist = _arr(doc["dist"]).reshape(-1)
    views = doc.get("views", []) or []
    if not (isinstance(views, list) and all(isinstance(v, dict) for v in views)):
        raise FormatError(f"{path}: \"views\" is not a list of views (objects with rvec, tvec, ...)")
    size = doc["image_size"]
    if not (isinstance(size, list) and len(size) == 2 and all(_whole_number(v) for v in size)):
        raise FormatError(f"{path}: image_size {size!r} is not [width, height] in whole pixels")

    def stack(key, width):
        rows = [_arr(v[key]).reshape(width) for v in views if key in v]
        return np.array(rows, dtype=float).reshape(-1, width) if len(rows) == len(views) else np.zeros((0, width))

    free = list(doc.get("free_parameters", []))
    cov = doc.get("covariance") or []
    meta = _unjson(dict(doc.get("meta") or {}))
    for key in _META_TOP:
        if key in doc:
            meta[key] = _unjson(doc[key])
    known = {f.name for f in dataclasses.fields(Calibration)}
    extra = {k: _unjson(v) for k, v in (doc.get("extra") or {}).items() if k in known and k not in _CORE_FIELDS}
    files = [v.get("file") for v in views]
    if any(f is not None for f in files):
        meta["files"] = files
    if isinstance(doc.get("created"), str):
        meta["created"] = doc["created"]
    pvr = [_num(v["rms"]) for v in views if "rms" in v]
    c = Calibration(
        model=model,
        image_size=(int(size[0]), int(size[1])),
        K=_arr(doc["K"], (3, 3)),
        dist=dist,
        rvecs=stack("rvec", 3),
        tvecs=stack("tvec", 3),
        rms=_num(doc["rms"]),
        per_view_rms=np.array(pvr if len(pvr) == len(views) else [], dtype=float),
        residuals=[_arr(v["residuals"]).reshape(-1, 2) for v in views if "residuals" in v],
        std={k: _num(v) for k, v in (doc.get("std") or {}).items()},
        std_rvecs=stack("std_rvec", 3),
        std_tvecs=stack("std_tvec", 3),
        covariance=_arr(cov) if len(cov) else np.zeros((0, 0)),
        free_parameters=free,
        sigma=_num(doc.get("sigma", "NaN")),
        iterations=int(doc.get("iterations", 0)),
        stop_reason=str(doc.get("stop_reason", "")),
        object_points=[_arr(v["object_points"]).reshape(-1, 3) for v in views if "object_points" in v],
        image_points=[_arr(v["image_points"]).reshape(-1, 2) for v in views if "image_points" in v],
        fixed={k: _num(v) for k, v in (doc.get("fixed") or {}).items()},
        meta=meta,
        **extra,
    )
    written = doc.get("parameters")
    if isinstance(written, dict):
        have = _checked(c, path).parameters()  # a K or dist camcal refuses, refused as that
        for name, value in written.items():
            if name in have and _num(value) != have[name]:
                raise FormatError(f"{path}: \"parameters\" has {name} = {_num(value)!r}, but K and dist give "
                                  f"{have[name]!r}: an edit of one and not the other; make them agree (camcal "
                                  "reads K and dist)")
    return c


# --------------------------------------------------------------------------
# YAML (OpenCV and ROS): written by hand, parsed with PyYAML
# --------------------------------------------------------------------------

def _yfloat(x) -> str:
    """A float as OpenCV and YAML 1.1 both read it, repr-precise."""
    x = float(x)
    if math.isnan(x):
        return ".Nan"
    if math.isinf(x):
        return ".Inf" if x > 0 else "-.Inf"
    s = repr(x)
    if "." not in s and "e" in s:
        mantissa, exp = s.split("e")
        s = f"{mantissa}.0e{exp}"
    elif "." not in s:
        s += ".0"
    return s


def _ylist(values, per_line: int = 6, indent: int = 9) -> str:
    items = [_yfloat(v) for v in np.asarray(values, dtype=float).reshape(-1)]
    if not items:
        return "[]"
    lines = [", ".join(items[i: i + per_line]) for i in range(0, len(items), per_line)]
    return "[ " + (",\n" + " " * indent).join(lines) + " ]"


def _ystr(s) -> str:
    return json.dumps(str(s))  # a double-quoted YAML scalar


def _opencv_matrix(name: str, a, dt: str = "d", cols: int | None = None) -> str:
    a = np.asarray(a, dtype=float)
    if cols is None:
        a2 = a.reshape(a.shape[0], -1) if a.ndim >= 2 else a.reshape(-1, 1)
        rows, cols = a2.shape
    else:
        rows = a.size // (cols * (2 if dt == "2d" else 1))
    dt_text = f'"{dt}"' if dt[0].isdigit() else dt  # OpenCV quotes "2d"
    return (f"{name}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: {dt_text}\n"
            f"   data: {_ylist(a, indent=10)}\n")


#: calibrateCamera's flags that hold parameters at their values, and the
#: parameters (``_opencv_flags`` writes them, ``_held_by_flags`` reads them).
_FLAG_HOLDS = ((4, ("cx", "cy")), (8, ("p1", "p2")), (16, ("fx", "fy")), (32, ("k1",)), (64, ("k2",)),
               (128, ("k3",)), (2048, ("k4",)), (4096, ("k5",)), (8192, ("k6",)),
               (65536, ("s1", "s2", "s3", "s4")))
#: CALIB_RATIONAL_MODEL and CALIB_THIN_PRISM_MODEL: without them
#: calibrateCamera leaves k4..k6 and s1..s4 where they are (held).
_FLAG_FREES = ((16384, ("k4", "k5", "k6")), (32768, ("s1", "s2", "s3", "s4")))
#: camcal's bit for a skew held at 0 (OpenCV 5's CALIB_FIX_SKEW value).
_FLAG_FIX_SKEW = 33554432


def _held_by_flags(flags: int, model: str, K, dist, n_file: int, ours: bool = False) -> tuple[dict, float | None]:
    """The parameters a pinhole OpenCV file's ``flags`` held, at their values
    in the file: those of the FIX flags, and those calibrateCamera holds
    without a flag (k4..k6 without CALIB_RATIONAL_MODEL, s1..s4 without
    CALIB_THIN_PRISM_MODEL, k3 of a 4-coefficient vector); and ``fx / fy``
    when CALIB_FIX_ASPECT_RATIO is set. cv::fisheye's bits differ between
    OpenCV versions (4's CALIB_FIX_K4 is 128, 5's 2048): of a fisheye file
    only those camcal wrote (``ours``: OpenCV 5's values, which it writes)
    are read, and only the FIX flags."""
    fisheye = model in FISHEYE_MODELS
    if fisheye and not ours:
        return {}, None
    values = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
    values.update(zip(DIST_NAMES[model], dist))
    free = set(MODEL_PARAMETERS[model]) | {"fx", "fy", "cx", "cy"}
    names = [n for bit, group in _FLAG_HOLDS if flags & bit for n in group]
    if not fisheye:
        names += [n for bit, group in _FLAG_FREES if not flags & bit for n in group]
    if n_file == 4 and not fisheye:
        names.append("k3")
    held = {name: float(values[name]) for name in names if name in free}
    ratio = float(K[0, 0] / K[1, 1]) if flags & 2 and "fx" not in held else None
    return held, ratio


def _opencv_flags(c: Calibration) -> int:
    fixed = dict(c.fixed)
    if c.model not in FISHEYE_MODELS:  # the terms a smaller model lacks are 0 in the file, and held there
        fixed.update({n: 0.0 for n in ("k1", "k2", "p1", "p2", "k3") if n not in MODEL_PARAMETERS[c.model]})
    flags = 0
    opts = (c.meta or {}).get("options", {}) or {}
    if opts.get("fix_aspect_ratio"):
        flags |= 2
    if "cx" in fixed and "cy" in fixed:
        flags |= 4
    if fixed.get("p1") == 0 and fixed.get("p2") == 0:
        flags |= 8
    if "fx" in fixed and "fy" in fixed:
        flags |= 16
    for name, bit in (("k1", 32), ("k2", 64), ("k3", 128), ("k4", 2048), ("k5", 4096), ("k6", 8192)):
        if name in fixed:
            flags |= bit
    if len(c.dist) >= 8:
        flags |= 16384
    if len(c.dist) >= 12:
        flags |= 32768
    if all(name in fixed for name in ("s1", "s2", "s3", "s4")):
        flags |= 65536
    if not opts.get("estimate_skew", "skew" in c.free_parameters):
        flags |= _FLAG_FIX_SKEW
    return flags


#: The English names of OpenCV's ``calibration_time`` (its sample's
#: ``asctime``: "Wed Dec 23 22:35:51 2026"), independent of the locale.
_DAYS = ("Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun")
_MONTHS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")


def _created(text) -> _dt.datetime:
    """When the calibration was made, in UTC: ``meta["created"]`` (ISO
    8601, kept from the file it was read from), else now."""
    if isinstance(text, str):
        try:
            t = _dt.datetime.fromisoformat(text)
            return (t if t.tzinfo else t.replace(tzinfo=_dt.timezone.utc)).astimezone(_dt.timezone.utc)
        except (ValueError, OverflowError):
            pass
    return _dt.datetime.now(_dt.timezone.utc)


def _opencv_time(t: _dt.datetime) -> str:
    """``t`` (UTC) as OpenCV's ``calibration_time``."""
    return f"{_DAYS[t.weekday()]} {_MONTHS[t.month - 1]} {t.day:02d} {t:%H:%M:%S} {t.year}"


def _opencv_created(data: dict):
    """``calibration_time`` of an OpenCV file as ISO 8601 (read as UTC:
    camcal writes UTC; OpenCV's sample writes local time), or None."""
    m = re.fullmatch(r"\s*[A-Za-z]{3}\s+([A-Za-z]{3})\s+(\d{1,2})\s+(\d{1,2}):(\d{2}):(\d{2})\s+(\d{4})\s*",
                     str(data.get("calibration_time", "")))
    if not m or m.group(1).title() not in _MONTHS:
        return None
    month = _MONTHS.index(m.group(1).title()) + 1
    day, hour, minute, second, year = (int(m.group(i)) for i in (2, 3, 4, 5, 6))
    try:
        t = _dt.datetime(year, month, day, hour, minute, second, tzinfo=_dt.timezone.utc)
    except ValueError:
        return None
    return t.isoformat(timespec="seconds")


def _to_opencv_yaml(c: Calibration, path="the file") -> str:
    _refuse_camcal_only(c, path, "OpenCV")
    meta = c.meta or {}
    when = _opencv_time(_created(meta.get("created")))
    out = ["%YAML:1.0", "---", f"calibration_time: {_ystr(when)}"]
    n_views = len(c.rvecs)
    out.append(f"nframes: {n_views}")
    out.append(f"image_width: {int(c.image_size[0])}")
    out.append(f"image_height: {int(c.image_size[1])}")
    pattern = meta.get("pattern")
    if pattern is not None and len(pattern) == 2:
        out.append(f"board_width: {int(pattern[0])}")
        out.append(f"board_height: {int(pattern[1])}")
    if meta.get("square") is not None:
        out.append(f"square_size: {_yfloat(meta['square'])}")
    if meta.get("unit"):  # the board's unit, which the translations share
        out.append(f"square_size_unit: {_ystr(meta['unit'])}")
    flags = _opencv_flags(c)
    out.append(f"flags: {flags}")
    out.append(f"camcal_model: {_ystr(c.model)}")
    if c.model == "fisheye4":
        # cv::fisheye's model (cv2.fisheye.calibrate): D = (k1, k2, k3, k4), 4x1
        out.append('distortion_model: "fisheye"')
    text = "\n".join(out) + "\n"
    text += _opencv_matrix("camera_matrix", c.K)
    dist = np.asarray(c.dist, dtype=float).reshape(-1, 1)
    if dist.size == 0:  # model none: OpenCV's readers expect 4, 5, 8, 12 or 14 coefficients
        dist = np.zeros((5, 1))
    text += _opencv_matrix("distortion_coefficients", dist)
    text += f"avg_reprojection_error: {_yfloat(c.rms)}\n"
    if len(c.per_view_rms) == n_views and n_views:
        text += _opencv_matrix("per_view_reprojection_errors", np.asarray(c.per_view_rms).reshape(-1, 1))
    if n_views:
        text += "# a set of 6-tuples (rotation vector + translation vector) for each view\n"
        text += _opencv_matrix("extrinsic_parameters", np.hstack([c.rvecs, c.tvecs]))
    counts = {len(p) for p in c.image_points}
    if len(c.image_points) == n_views and n_views and len(counts) == 1:
        n = counts.pop()
        text += _opencv_matrix("image_points", np.stack([np.asarray(p).reshape(-1, 2) for p in c.image_points]),
                               dt="2d", cols=n)
    return text


def _yaml_module():
    try:
        import yaml
    except ImportError:  # pragma: no cover - PyYAML is a dependency
        raise FormatError("reading YAML needs PyYAML: pip install pyyaml") from None
    return yaml


#: The most values (YAML nodes, aliases expanded) a calibration file may
#: hold: 2 million, some 20 000 views of 50 corners.
MAX_YAML_NODES = 2_000_000


def _expanded_size(node, sizes: dict) -> int:
    """The number of nodes of ``node`` with every alias expanded (each
    shared node counted where it is used; ``sizes`` by node, so that the
    count takes one visit per distinct node)."""
    key = id(node)
    if key in sizes:
        return sizes[key]
    sizes[key] = 1  # (a recursive alias counts once)
    size = 1
    if isinstance(node.value, list):
        children = (c for item in node.value for c in (item if isinstance(item, tuple) else (item,)))
        for child in children:
            size += _expanded_size(child, sizes)
            if size > MAX_YAML_NODES:  # enough to refuse: the rest need not be counted
                break
    sizes[key] = size
    return size


def _parse_yaml(text: str, path):
    yaml = _yaml_module()

    class Loader(yaml.SafeLoader):
        def compose_document(self):
            # Aliases are fine (yaml.safe_dump writes them for a list used
            # twice), but a few nested ones expand to gigabytes of numbers.
            node = super().compose_document()
            if _expanded_size(node, {}) > MAX_YAML_NODES:
                raise FormatError(f"{path}: holds more than {MAX_YAML_NODES:,} values (YAML aliases expanded), "
                                  "far beyond a calibration file; write the values out once each")
            return node

    def matrix(loader, node):  # opencv-matrix, and opencv-nd-matrix (cv2.FileStorage's 1-D array)
        return opencv_array(loader.construct_mapping(node, deep=True), path)

    for kind in ("opencv-matrix", "opencv-nd-matrix"):
        for tag in (f"tag:yaml.org,2002:{kind}", f"!{kind}", kind):
            Loader.add_constructor(tag, matrix)
    # OpenCV writes "%YAML:1.0" (PyYAML wants "%YAML 1.0") and numbers like "1e-05" or ".Nan"
    text = re.sub(r"^\s*%YAML:?\s*([0-9.]+)", "%YAML 1.1", text, count=1)
    try:  # documents after "---": a cv2.FileStorage APPEND adds keys, `ros2 topic echo` more messages
        docs = [d for d in yaml.load_all(text, Loader=Loader) if d is not None]  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise FormatError(f"{path}: invalid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if not docs or not all(isinstance(d, dict) for d in docs):
        raise FormatError(f"{path}: not a calibration file (expected a YAML mapping with camera_matrix)")
    data = {}
    for d in docs:  # the first value of a key counts (the first message)
        for k, v in d.items():
            data.setdefault(k, v)
    return _camera_mapping(data, path)


def _camera_mapping(data: dict, path) -> dict:
    """A file's top-level mapping, other tools' names read as OpenCV's;
    refused without a camera matrix."""
    data = _known_layout(data, path)
    if "camera_matrix" not in data:
        raise FormatError(f"{path}: no camera_matrix; not an OpenCV or ROS calibration file (camcal reads "
                          f"camera_matrix, or {', '.join(_CAMERA_MATRIX_KEYS[1:])} as !!opencv-matrix with "
                          f"distortion_coefficients or {', '.join(_DIST_KEYS[1:])}, and a CameraInfo message: k, d, "
                          "width, height (ROS 2) or K, D, width, height (ROS 1))")
    return data


#: The names other tools give the camera matrix and the distortion
#: coefficients in an OpenCV YAML (the first: OpenCV's calibration sample).
_CAMERA_MATRIX_KEYS = ("camera_matrix", "cameraMatrix", "K", "mtx", "intrinsic_matrix")
_DIST_KEYS = ("distortion_coefficients", "distCoeffs", "dist_coeffs", "D", "dist")


def _known_layout(data: dict, path) -> dict:
    """``data`` in the layout the readers know: a ROS 2 ``CameraInfo``
    message (``ros2 topic echo``: ``k``, ``d``, ``r``, ``p``, ``width``,
    ``height``) as a ROS camera_info file; an OpenCV matrix under another
    common name (``cameraMatrix``/``distCoeffs`` of OpenCV's tutorials,
    ``K``/``D``, ...) under OpenCV's sample's name."""
    if "camera_matrix" in data:
        if isinstance(data["camera_matrix"], np.ndarray) and "distortion_coefficients" not in data:
            # OpenCV's name for the matrix, another for the coefficients (cv2 scripts write dist_coeffs, D)
            found = next((k for k in _DIST_KEYS[1:] if isinstance(data.get(k), np.ndarray)), None)
            if found is not None:
                return {**{k: v for k, v in data.items() if k != found}, "distortion_coefficients": data[found]}
        return data
    if all(k in data for k in ("K", "D", "width", "height")) and not isinstance(data["K"], np.ndarray):
        data = {**data, **{k.lower(): data[k] for k in ("K", "D", "R", "P") if k in data}}  # ROS 1's rostopic echo
    if all(k in data for k in ("k", "d", "width", "height")):
        def block(key, rows, cols):
            values = list(data[key]) if isinstance(data[key], (list, tuple)) else data[key]
            return {"rows": rows, "cols": cols, "data": values}

        d = data["d"]
        if not isinstance(d, (list, tuple)) or not all(isinstance(v, (int, float)) for v in d):
            raise FormatError(f"{path}: d (the distortion coefficients of a CameraInfo) must be a list of numbers, "
                              f"got {d!r}")
        header = data.get("header")
        ros = {"image_width": data["width"], "image_height": data["height"],
               "camera_name": (header.get("frame_id") if isinstance(header, dict) else None) or "camera",
               "camera_matrix": block("k", 3, 3), "distortion_model": data.get("distortion_model") or "plumb_bob",
               "distortion_coefficients": {"rows": 1, "cols": len(d), "data": list(d)}}
        for key, name, rows, cols in (("r", "rectification_matrix", 3, 3), ("p", "projection_matrix", 3, 4)):
            if isinstance(data.get(key), (list, tuple)) and any(data[key]):  # an all-zero one: not calibrated
                ros[name] = block(key, rows, cols)
        return ros
    out = dict(data)
    for keys in (_CAMERA_MATRIX_KEYS, _DIST_KEYS):
        found = next((k for k in keys[1:] if isinstance(data.get(k), np.ndarray)), None)
        if found is not None and keys[0] not in data:
            out[keys[0]] = out.pop(found)
    return out


def _image_size(data: dict, path) -> tuple[int, int]:
    """``(image_width, image_height)`` of a YAML file, whole pixels (or
    ``width``/``height``, or an ``image_size``/``imageSize`` of two numbers,
    as other tools write them)."""
    other = next((data[k] for k in ("image_size", "imageSize") if np.size(data.get(k)) == 2), None)
    if "image_width" in data and "image_height" in data:
        size = (data["image_width"], data["image_height"])
    elif "width" in data and "height" in data:
        size = (data["width"], data["height"])
    elif other is not None:
        size = tuple(np.asarray(other, dtype=float).reshape(-1).tolist())
    else:
        raise FormatError(f"{path}: no image_width and image_height: camcal needs the size of the images the "
                          "camera was calibrated with; add them to the file (image_width: W and image_height: H, "
                          "in pixels)")
    if not all(_whole_number(v) for v in size):
        raise FormatError(f"{path}: image_width {size[0]!r} and image_height {size[1]!r} must be whole numbers "
                          "of pixels")
    return int(size[0]), int(size[1])


def _looks_opencv(data: dict) -> bool:
    return isinstance(data.get("camera_matrix"), np.ndarray)


def _from_opencv(data: dict, path, *, model: str | None = None) -> Calibration:
    K = np.asarray(data["camera_matrix"], dtype=float)
    if not isinstance(data["camera_matrix"], np.ndarray) or K.shape != (3, 3):
        raise FormatError(f"{path}: camera_matrix must be a 3x3 opencv-matrix")
    dist = np.asarray(data.get("distortion_coefficients", np.zeros((0, 1))), dtype=float).reshape(-1)
    n_file = len(dist)
    model, note = _opencv_model(data, len(dist), path, given=model)
    notes = [note] if note else []
    if "distortion_coefficients" not in data:  # (a camera without distortion, or coefficients under a name unknown)
        notes.append(f"{Path(path).name}: no distortion coefficients (looked for {', '.join(_DIST_KEYS)}): read as "
                     "a camera without distortion (model none)")
    dist = _fit_dist(dist, model, path)
    size = _image_size(data, path)
    views = {}
    ext = data.get("extrinsic_parameters")
    if isinstance(ext, np.ndarray) and ext.size:
        ext = ext.reshape(-1, 6)
        views.update(rvecs=ext[:, :3].copy(), tvecs=ext[:, 3:].copy())
        pvr = data.get("per_view_reprojection_errors")
        if isinstance(pvr, np.ndarray) and pvr.size == len(ext):
            views["per_view_rms"] = pvr.reshape(-1).astype(float)
    meta = {}
    if "board_width" in data and "board_height" in data:
        pattern = [data["board_width"], data["board_height"]]
        if all(_whole_number(v) and v >= 2 for v in pattern):
            meta["pattern"] = [int(v) for v in pattern]
        else:  # the camera is still good: only the board is not read
            notes.append(f"{Path(path).name}: board_width {pattern[0]!r} and board_height {pattern[1]!r} are no "
                         "chessboard's inner corners; the board is not read")
    if "square_size" in data:
        meta["square"] = _num(data["square_size"])
    if data.get("square_size_unit"):
        meta["unit"] = str(data["square_size_unit"])
    if _opencv_created(data):
        meta["created"] = _opencv_created(data)
    calib = _bare_calibration(path, model=model, image_size=size, K=K, dist=dist,
                              rms=_num(data.get("avg_reprojection_error", math.nan)), **views)
    pts = data.get("image_points")
    if isinstance(pts, np.ndarray) and "rvecs" in views and len(pts) == len(views["rvecs"]):
        calib.image_points = [p.reshape(-1, 2).astype(float) for p in pts.reshape(len(pts), -1, 2)]
        pattern, square = meta.get("pattern"), meta.get("square")
        if pattern and square and pattern[0] * pattern[1] == calib.image_points[0].shape[0]:
            cols, rows = pattern
            jj, ii = np.mgrid[0:rows, 0:cols]
            obj = np.c_[ii.ravel() * square, jj.ravel() * square, np.zeros(cols * rows)]
            calib.object_points = [obj.copy() for _ in calib.image_points]
            calib.residuals = _residuals_of(calib)
            rms = math.sqrt(np.mean(np.concatenate([np.sum(r ** 2, axis=1) for r in calib.residuals])))
            if math.isfinite(calib.rms) and not abs(rms - calib.rms) <= 0.05 * calib.rms + 1e-3:
                # the board in the file (size, square, a grid of circles) does not give its corners back
                notes.append(
                    f"{Path(path).name}: the file's camera (camera_matrix, distortion_coefficients), poses "
                    f"(extrinsic_parameters) and board (board_width, board_height, square_size) reproduce its "
                    f"corners to {rms:.3g} px, not its avg_reprojection_error {calib.rms:.3g} px: one of them was "
                    "edited, or the board is not a chessboard of that size; the corners are kept, the board "
                    "points and residuals are not")
                calib.object_points, calib.residuals = [], []
    flags = data.get("flags")
    if flags is not None:
        meta["opencv_flags"] = int(flags)
        ours = bool(data.get("camcal_model"))  # (camcal wrote it)
        calib.fixed, ratio = _held_by_flags(int(flags), model, K, dist, n_file, ours)
        options = {} if ratio is None else {"fix_aspect_ratio": ratio}
        if ours and not int(flags) & _FLAG_FIX_SKEW:
            options["estimate_skew"] = True  # with the skew free
        if options:
            meta["options"] = options
    if notes:
        meta["warnings"] = notes
    calib.meta = meta
    return calib


def _residuals_of(c: Calibration) -> list:
    """Observed minus projected corners of every view, from the file's poses."""
    from .geometry import project_points

    return [img - project_points(obj, r, t, c.K, c.dist, model=c.model)
            for obj, img, r, t in zip(c.object_points, c.image_points, c.rvecs, c.tvecs)]


def _opencv_model(data: dict, n: int, path, *, given: str | None = None) -> tuple[str, str | None]:
    """The model of an OpenCV file of ``n`` coefficients, and a note when
    4 coefficients were read as the pinhole (k1, k2, p1, p2) by default;
    ``given`` (``load(model=)``) where the file does not say."""
    if given is not None:
        said, _ = _opencv_model(data, n, path)
        stated = any(data.get(k) is not None and str(data[k]).strip()  # (fisheye_model: 0 says pinhole)
                     for k in ("camcal_model", "distortion_model", "fisheye_model"))
        if stated and said != given:
            raise FormatError(f"{path}: the file says its model is {said}, not {given} (model=)")
        if n > DIST_LENGTH[given]:
            raise FormatError(f"{path}: {n} distortion coefficients, more than model {given}'s "
                              f"{DIST_LENGTH[given]} (model=)")
        return given, None
    models = []
    if data.get("camcal_model"):
        models.append(_model_from_dist(n, data["camcal_model"], path))
    dm = data.get("distortion_model")
    if dm is not None and str(dm).strip():
        name = str(dm).strip().lower()
        if name in _FISHEYE_NAMES:
            models.append("fisheye4")
        elif name in MODEL_PARAMETERS:
            models.append(name)
        elif name in ("plumb_bob", "rational_polynomial", "pinhole", "radtan", "radial-tangential"):
            models.append(_model_from_dist(n, None, path))
        else:
            raise FormatError(f"{path}: distortion_model {dm!r} is not one camcal reads (fisheye, plumb_bob, "
                              f"rational_polynomial or a camcal model: {', '.join(MODEL_PARAMETERS)})")
    fm = data.get("fisheye_model")  # OpenCV's calibration sample (camera_calibration.cpp): 1 for cv::fisheye
    said = None if fm is None else str(fm).strip().lower()
    if said in ("1", "true"):
        models.append("fisheye4")
    elif said in ("0", "false") and "fisheye4" in models:
        raise FormatError(f"{path}: fisheye_model 0 (a pinhole camera) contradicts the fisheye model of its "
                          "other fields; keep the one that is right")
    if len(set(models)) > 1:
        raise FormatError(f"{path}: the model fields disagree (camcal_model {data.get('camcal_model')!r}, "
                          f"distortion_model {dm!r}, fisheye_model {fm!r}); keep the one that is right")
    if models:
        return models[0], None
    if said in ("0", "false"):  # the pinhole, said so: no ambiguity
        return _model_from_dist(n, None, path), None
    model = _model_from_dist(n, None, path, name_hint="fisheye" in Path(path).name.lower())
    note = None
    if n == 4 and model == "brown5":
        note = (f"{Path(path).name}: 4 distortion coefficients read as OpenCV's pinhole (k1, k2, p1, p2); if this "
                "is a cv::fisheye calibration (k1, k2, k3, k4), add the line 'distortion_model: fisheye' (or "
                "read it with camcal.load(path, model='fisheye4'), or camcal undistort/convert --model fisheye4)")
    return model, note


_ROS_MODELS = {"plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4, "fisheye": 4}


def _to_ros_yaml(c: Calibration, path, projection=None) -> str:
    _refuse_camcal_only(c, path, "ROS camera_info")
    dist = np.asarray(c.dist, dtype=float).reshape(-1)
    if str(c.model).startswith("fisheye"):
        ros_model, dist = "equidistant", dist[:4]
    elif len(dist) <= 5:
        ros_model, dist = "plumb_bob", np.r_[dist, np.zeros(5 - len(dist))]
    elif len(dist) <= 8 or not np.any(dist[8:] != 0):
        ros_model, dist = "rational_polynomial", np.r_[dist, np.zeros(8)][:8]
    else:
        raise FormatError(f"{path}: model {c.model} (thin prism s1..s4) cannot be expressed as a ROS "
                          "camera_info (plumb_bob or rational_polynomial); save it as .json (camcal) or "
                          "OpenCV .yaml, or calibrate with model rational8 (--model rational8)")
    name = str((c.meta or {}).get("camera_name") or "camera")
    kept = (c.meta or {}).get("ros_projection")  # a ROS file's own P read back
    rotation = (c.meta or {}).get("ros_rectification")  # and its R: a stereo rectification
    stereo = projection is None and rotation is not None
    given = "given" if projection is not None else None
    if projection is None and kept is not None and (stereo or not np.any(np.asarray(kept, dtype=float)[:, 3])):
        projection, given = np.asarray(kept, dtype=float)[:, :3], "the file read's"
    if projection is None:  # the view of ROS's own calibrator
        projection, given = ros_projection(c)
    try:
        Kp = _float64(projection)
    except (TypeError, ValueError, OverflowError):
        raise FormatError(f"{path}: projection must be a finite 3x3 camera matrix with last row [0, 0, 1], got "
                          f"{projection!r:.60}") from None
    if Kp.shape != (3, 3) or not np.all(np.isfinite(Kp)) or Kp[2].tolist() != [0.0, 0.0, 1.0]:
        raise FormatError(f"{path}: projection must be a finite 3x3 camera matrix with last row [0, 0, 1]")
    P = np.hstack([Kp, np.zeros((3, 1))])
    if stereo and kept is not None:  # the pair's P as it was, baseline and all
        P = np.asarray(kept, dtype=float)
    R = np.asarray(rotation, dtype=float) if stereo else np.eye(3)

    def block(key, a, rows, cols):
        return f"{key}:\n  rows: {rows}\n  cols: {cols}\n  data: {_ylist(a, per_line=12, indent=9)}\n"

    return (f"image_width: {int(c.image_size[0])}\n"
            f"image_height: {int(c.image_size[1])}\n"
            f"camera_name: {_ystr(name)}\n"
            + block("camera_matrix", c.K, 3, 3)
            + f"distortion_model: {ros_model}\n"
            + block("distortion_coefficients", dist, 1, len(dist))
            + block("rectification_matrix", R, 3, 3)
            + ("# rectification_matrix and projection_matrix: the stereo rectification of the file read\n" if stereo
               else f"# projection_matrix is [K' | 0]: the camera of the rectified (undistorted) images, {given}\n")
            + block("projection_matrix", P, 3, 4))


def view_gap_px(A, B, image_size) -> float:
    r"""How far apart two views of a camera (3 x 3 camera matrices, no
    distortion) put one ray: the largest :math:`\lVert B A^{-1} q - q
    \rVert` over the image's corners :math:`q`, in pixels (inf for a
    matrix that is no camera)."""
    A, B = np.asarray(A, dtype=float)[:3, :3], np.asarray(B, dtype=float)[:3, :3]
    if not (_is_camera(A) and _is_camera(B)):
        return math.inf
    w, h = (float(v) - 1.0 for v in image_size)
    q = np.array([[0.0, 0.0, 1.0], [w, 0.0, 1.0], [0.0, h, 1.0], [w, h, 1.0]])
    moved = (B @ np.linalg.solve(A, q.T)).T
    return float(np.max(np.hypot(*(moved[:, :2] / moved[:, 2:] - q[:, :2]).T)))


def _is_camera(M) -> bool:
    """A finite camera matrix: positive focal lengths, last row [0, 0, 1]."""
    return bool(np.all(np.isfinite(M)) and M[0, 0] > 0 and M[1, 1] > 0 and M[1, 0] == 0
                and M[2].tolist() == [0.0, 0.0, 1.0])


def ros_projection(c: Calibration) -> tuple[np.ndarray, str]:
    """The 3 x 3 part of the ROS ``projection_matrix`` written for ``c``
    without ``projection``, and what it is: the largest view without black
    borders (:func:`camcal.new_camera_matrix` at ``alpha = 0``), the view
    of ``camcal undistort``'s default and, for the pinhole models, of ROS's
    ``camera_calibration`` (its mono calibrator's alpha 0; for a fisheye
    that one writes ``K``); ``K`` where the lens model has no such view."""
    K = np.asarray(c.K, dtype=float)
    from .undistort import new_camera_matrix

    try:
        return (np.asarray(new_camera_matrix(c, alpha=0.0), dtype=float),
                "the largest view without black borders (alpha 0, as camcal undistort's default)")
    except (InvalidInputError, DegenerateError):  # no valid interior, or a border at 90 degrees
        return K, "K (the lens model has no largest view without black borders)"


def _from_ros(data: dict, path) -> Calibration:
    def matrix(key, rows, cols):
        m = data[key]
        if not isinstance(m, dict) or "data" not in m:
            raise FormatError(f"{path}: {key} must be a mapping with rows, cols and data")
        a = _arr(m["data"])
        if a.size != rows * cols:
            raise FormatError(f"{path}: {key} has {a.size} numbers; expected {rows * cols}")
        return a.reshape(rows, cols)

    K = matrix("camera_matrix", 3, 3)
    dist = _arr(data.get("distortion_coefficients", {}).get("data", [])).reshape(-1)
    ros_model = str(data.get("distortion_model", "plumb_bob")).strip()
    if ros_model not in _ROS_MODELS and ros_model.lower() not in _FISHEYE_NAMES:
        raise FormatError(f"{path}: distortion_model {ros_model!r} is not one camcal reads "
                          f"({', '.join(_ROS_MODELS)}, or another name of the fisheye model: "
                          f"{', '.join(n for n in _FISHEYE_NAMES if n not in _ROS_MODELS)})")
    if ros_model.lower() in _FISHEYE_NAMES:  # image_geometry's equidistant: cv::fisheye's k1..k4
        model = "fisheye4"
    elif ros_model == "rational_polynomial":
        model = "rational8"
    else:
        model = "brown5" if len(dist) else "none"
    dist = _fit_dist(dist, model, path) if model in DIST_LENGTH else dist
    calib = _bare_calibration(path, model=model, image_size=_image_size(data, path),
                              K=K, dist=dist)
    meta = {}
    if data.get("camera_name") is not None:
        meta["camera_name"] = str(data["camera_name"])
    if isinstance(data.get("projection_matrix"), dict):  # a rectified camera of its own: kept for writing back
        P = matrix("projection_matrix", 3, 4)
        # unless it is no camera (all zeros: not filled in), or the one camcal writes for this camera anyway
        default = not np.any(P[:, 3]) and view_gap_px(P, ros_projection(calib)[0], calib.image_size) < 1e-9
        if _is_camera(P[:, :3]) and not default:
            meta["ros_projection"] = P.tolist()
    if isinstance(data.get("rectification_matrix"), dict):  # a stereo camera's rotation: kept, not applied
        R = matrix("rectification_matrix", 3, 3)
        if np.all(np.isfinite(R)) and not R.any():  # all zeros: not filled in (an uncalibrated CameraInfo)
            R = np.eye(3)
        if not np.all(np.isfinite(R)) or abs(np.linalg.det(R) - 1.0) > 1e-3 or \
                not np.allclose(R @ R.T, np.eye(3), atol=1e-3):
            raise FormatError(f"{path}: rectification_matrix is not a rotation (R R^T = I, det R = 1)")
        if not np.array_equal(R, np.eye(3)):
            meta["ros_rectification"] = R.tolist()
            angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2))))
            meta["warnings"] = [
                f"{Path(path).name}: its rectification_matrix turns the camera by {angle:.3g} degree"
                f"{'' if f'{angle:.3g}' == '1' else 's'} (a stereo "
                "pair's rectification): it is kept for ROS files written from this calibration, but camcal's "
                "undistortion (camcal undistort, undistort_image) removes the lens distortion only, without "
                "that rotation: its images are not the stereo-rectified ones"]
    calib.meta = meta
    return calib

