"""camcal: camera calibration by Zhang's method, done completely.

Plain functions on numpy arrays. Conventions: pixel ``(0, 0)`` is the centre
of the top-left pixel; poses map board to camera, ``X_cam = R X_board + t``
with ``R`` a Rodrigues vector; ``K = [[fx, skew, cx], [0, fy, cy], [0, 0,
1]]``; distortion in OpenCV order. See ``docs/math.md``.

>>> import camcal
>>> data = camcal.synth.render_dataset(10)                       # doctest: +SKIP
>>> found = camcal.detect_chessboards(data["images"], (9, 6))    # doctest: +SKIP
>>> cal = camcal.calibrate([camcal.board_points((9, 6), 0.03)] * 10,
...                        [d.corners for d in found], (1280, 960))  # doctest: +SKIP
"""

from . import _camcal
from . import synth
from .calib import board_points, calibrate
from .calibration import DIST_ORDER, MODEL_PARAMETERS, PARAMETER_NAMES, Calibration
from .detect import Detection, detect_chessboard, detect_chessboard_files, detect_chessboards, read_image
from .undistort import new_camera_matrix, rectify_camera_matrix, undistort_image, undistort_map
from .errors import CamcalError, DegenerateError, ImageError, InvalidInputError, NotConvergedError
from .uncertainty import projection_uncertainty
from .outliers import reject_outliers
from .crossval import compare, cross_validate
from .guidance import GuidanceWarning, capture_guidance
from .select import select_model
from .geometry import (
    back_project_to_plane,
    compose_poses,
    convert_pixel_convention,
    euler_to_matrix,
    image_plane_to_pixel,
    intrinsic_matrix,
    invert_pose,
    matrix_to_euler,
    nearest_rotation,
    physical_parameters,
    pixel_to_image_plane,
    project_camera_points,
    project_points,
    rodrigues,
    rotation_2d,
    rotation_to_rodrigues,
    undistort_points,
    unproject_points,
)

__version__ = _camcal.__version__


def load(path):
    """Reads a calibration file (camcal JSON, OpenCV YAML or ROS YAML)."""
    from .io import load as _load

    return _load(path)


__all__ = [name for name in dir() if not name.startswith("_")]
