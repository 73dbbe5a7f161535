"""camcal: camera calibration by Zhang's method, done completely.

Plain functions on numpy arrays. Conventions: pixel ``(0, 0)`` is the centre
of the top-left pixel; poses map board to camera, ``X_cam = R X_board + t``
with ``R`` a Rodrigues vector; ``K = [[fx, skew, cx], [0, fy, cy], [0, 0,
1]]``; distortion in OpenCV order. See ``docs/math.md``.

>>> import camcal
>>> data = camcal.synth.render_dataset(6)                  # rendered photos of a known camera
>>> found = camcal.detect_chessboards(data["images"], (9, 6))
>>> cal = camcal.calibrate([d.object_points(0.03) for d in found], [d.corners for d in found], (1280, 960))
>>> bool(abs(cal.K - data["K"]).max() < 1.0), bool(cal.rms < 0.05)   # within 1 px of the truth
(True, True)
"""

from . import _camcal

__version__ = _camcal.__version__

# The public names and the submodule each comes from. They are imported on
# first use (PEP 562), so ``import camcal`` and the ``camcal`` command load
# only what they use (numpy and the judging modules when a command needs
# them, never the renderer or the report for ``camcal calibrate``);
# ``camcal.X`` and ``from camcal import X`` work as for eager imports.
_LAZY = {
    "calib": ("board_points", "calibrate"),
    "calibration": ("DIST_ORDER", "MODEL_PARAMETERS", "PARAMETER_NAMES", "Calibration"),
    "detect": ("Detection", "detect_chessboard", "detect_chessboard_files", "detect_chessboards", "find_pattern",
               "read_image", "read_orientation"),
    "undistort": ("new_camera_matrix", "read_image_native", "rectify_camera_matrix", "undistort_image",
                  "undistort_map", "valid_roi"),
    "errors": ("CamcalError", "DegenerateError", "ImageError", "InvalidInputError", "NotConvergedError"),
    "uncertainty": ("projection_uncertainty",),
    "outliers": ("reject_outliers",),
    "crossval": ("compare", "cross_validate"),
    "guidance": ("GuidanceWarning", "capture_guidance"),
    "select": ("select_model",),
    "planar": ("closed_form_intrinsics", "extrinsics_from_homography", "find_homography", "solve_pnp"),
    "geometry": (
        "back_project_to_plane",
        "compose_poses",
        "convert_pixel_convention",
        "euler_to_matrix",
        "image_plane_to_pixel",
        "intrinsic_matrix",
        "invert_pose",
        "matrix_to_euler",
        "nearest_rotation",
        "physical_parameters",
        "pixel_to_image_plane",
        "project_camera_points",
        "project_points",
        "rodrigues",
        "rotation_2d",
        "rotation_to_rodrigues",
        "undistort_points",
        "unproject_points",
    ),
}
_ORIGIN = {name: module for module, names in _LAZY.items() for name in names}
#: Submodules that were attributes of the package when it imported them eagerly.
_SUBMODULES = ("synth", "models") + tuple(_LAZY)
#: Further public submodules, loaded on attribute access (``camcal.io.load``)
#: but not by ``from camcal import *`` (the report would load matplotlib).
_ON_ACCESS = ("io", "judge", "board", "report", "demo", "cli")


def load(path, *, model=None):
    """Reads a calibration file (camcal JSON, OpenCV YAML or ROS YAML); the
    format is told by the file's content, not its name. ``model``: how an
    OpenCV file's coefficients are read where it does not say
    (``"fisheye4"`` for ``cv2.fisheye.calibrate``'s 4; :func:`camcal.io.load`).

    Examples
    --------
    >>> import camcal, numpy as np
    >>> data = camcal.synth.correspondences(10, noise=0.2)   # exact corners + 0.2 px noise
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> cal.save("camera.yaml")                  # OpenCV YAML
    PosixPath('camera.yaml')
    >>> back = camcal.load("camera.yaml")
    >>> back.model, np.allclose(back.K, cal.K), np.allclose(back.dist, cal.dist)
    ('brown5', True, True)
    """
    from .io import load as _load

    return _load(path, model=model)


def save(calibration, path, *, force=False, format=None, projection=None):
    """Writes a calibration file: camcal JSON (``.json``), OpenCV YAML
    (``.yaml``) or ROS camera_info (``ros`` a word of the name), as
    :func:`camcal.io.save` (``Calibration.save`` does the same).

    Examples
    --------
    >>> import camcal
    >>> data = camcal.synth.correspondences(10, noise=0.2)
    >>> cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    >>> camcal.save(cal, "left_ros.yaml")        # ROS camera_info
    PosixPath('left_ros.yaml')
    """
    from .io import save as _save

    return _save(calibration, path, force=force, format=format, projection=projection)


def __getattr__(name):
    import importlib

    module = _ORIGIN.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES or name in _ON_ACCESS:
        return importlib.import_module(f"{__name__}.{name}")  # sets the attribute
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_ORIGIN) | set(_SUBMODULES) | set(_ON_ACCESS))


__all__ = sorted({"load", "save", *_ORIGIN, *_SUBMODULES})
