"""Distortion models: names, parameter layouts, and the model of a ``dist``.

camcal's models, with their ``dist`` vectors in OpenCV's order
``(k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4)``:

=============== ====================================== ============
model           estimated                               len(dist)
=============== ====================================== ============
``none``        nothing (ideal pinhole)                 0
``radial3``     k1, k2, k3                              5 (p1 = p2 = 0)
``brown5``      k1, k2, p1, p2, k3                      5
``rational8``   k1..k6, p1, p2                          8
``thin_prism12`` k1..k6, p1, p2, s1..s4                 12
``fisheye4``    Kannala-Brandt k1..k4 (cv::fisheye)     4
``double_sphere`` xi, alpha (beyond 180 degrees)         2
=============== ====================================== ============

The fisheye models are never inferred from the length of ``dist``: pass
``model=`` for them.
"""

from __future__ import annotations

import numpy as np

from ._arrays import as_vector
from .calibration import DIST_LENGTH, MODEL_PARAMETERS
from .errors import AmbiguousModelWarning, InvalidInputError

#: The model that ``dist`` arrays of each OpenCV length mean.
#: The largest focal length a camera may have (px): calibrate's own limit
#: for a held one (``camcal_calib::MAX_FOCAL``), and a file's.
MAX_FOCAL_PX = 1e9

_MODEL_OF_LENGTH = {0: "none", 4: "brown5", 5: "brown5", 8: "rational8", 12: "thin_prism12", 14: "thin_prism12"}


#: The pinhole models (OpenCV's coefficient order and lengths).
_PINHOLE = ("none", "radial3", "brown5", "rational8", "thin_prism12")


def _warn_ambiguous(name: str) -> None:
    """An :class:`~camcal.errors.AmbiguousModelWarning` at the caller's line:
    four coefficients without a model (a fisheye calibration's, passed as
    ``K, dist`` the OpenCV way, would be read as a pinhole's)."""
    import warnings

    from .io import _caller_outside_camcal

    warnings.warn(f"{name} has 4 coefficients and no model: read as OpenCV's pinhole (k1, k2, p1, p2), as "
                  "cv2.calibrateCamera gives them; a fisheye camera's 4 (cv2.fisheye's, camcal's fisheye4) are "
                  "(k1, k2, k3, k4) and project elsewhere: pass model='fisheye4' (or the Calibration itself), or "
                  "model='brown5' to say it is a pinhole's", AmbiguousModelWarning, stacklevel=_caller_outside_camcal())


def resolve(dist, model: str | None, name: str = "dist") -> tuple[np.ndarray, str]:
    """The ``dist`` vector in the length of ``model`` and the model name.

    With ``model=None`` the model follows OpenCV's meaning of the length of
    ``dist`` (4 or 5: ``brown5``; 8: ``rational8``; 12: ``thin_prism12``;
    14 with zero tilt: ``thin_prism12``); 4 non-zero coefficients also give
    an :class:`~camcal.errors.AmbiguousModelWarning` (cv2.fisheye's 4 are
    another model's). ``None`` or an empty ``dist`` is no distortion.
    """
    d = np.zeros(0) if dist is None else as_vector(dist, None, name)
    if model is None and d.shape[0] == 4 and np.any(d != 0):
        _warn_ambiguous(name)
    if model is None:
        if d.shape[0] not in _MODEL_OF_LENGTH:
            raise InvalidInputError(
                f"{name} has {d.shape[0]} coefficients; OpenCV vectors have 0, 4, 5, 8, 12 or 14 "
                "(or pass model= explicitly)"
            )
        model = _MODEL_OF_LENGTH[d.shape[0]]
    if not isinstance(model, str) or model not in DIST_LENGTH:
        raise InvalidInputError(f"unknown model {model!r}; use one of {', '.join(DIST_LENGTH)}")
    n = DIST_LENGTH[model]
    if model in _PINHOLE and d.shape[0] not in _MODEL_OF_LENGTH:
        # OpenCV's order is k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]:
        # 3 coefficients could be (k1, k2, k3) or (k1, k2, p1); neither is guessed.
        raise InvalidInputError(
            f"{name} has {d.shape[0]} coefficients; in OpenCV's order (k1, k2, p1, p2, k3, k4, k5, k6, s1..s4) a "
            f"pinhole vector has 0, 4, 5, 8, 12 or 14 (radial only: [k1, k2, 0, 0, k3])")
    if d.shape[0] == 14:
        if np.any(d[12:] != 0):
            raise InvalidInputError(f"{name} has non-zero tilt coefficients (tau_x, tau_y); camcal has no tilted-sensor model")
        d = d[:12]
    if d.shape[0] > n:
        if np.any(d[n:] != 0):
            raise InvalidInputError(
                f"{name} has {d.shape[0]} coefficients with non-zero entries beyond the {n} of model {model!r}; "
                "choose a larger model"
            )
        d = d[:n]
    if d.shape[0] < n:
        d = np.concatenate([d, np.zeros(n - d.shape[0])])
    if not np.all(np.isfinite(d)):
        raise InvalidInputError(f"{name} contains NaN or inf; give finite coefficients")
    if model == "double_sphere" and not 0.0 <= d[1] <= 1.0:
        raise InvalidInputError(f"{name}: the double sphere's alpha is {d[1]:g}; it lies in [0, 1] ({name} is "
                                "[xi, alpha])")
    return np.ascontiguousarray(d), model


__all__ = ["resolve", "MODEL_PARAMETERS", "DIST_LENGTH"]
