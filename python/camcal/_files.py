"""Output files of every format: the format a path means, the existence
check, the atomic write. No numpy, so the command line checks its outputs
before the numeric modules load; :mod:`camcal.io` re-exports all of it."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

#: Format names accepted by ``format=``.
FORMATS = ("camcal", "opencv", "ros")


try:  # camcal's exception hierarchy, when the package provides it
    from .errors import CamcalError as _CamcalError
except ImportError:  # pragma: no cover - source tree without camcal.errors
    class _CamcalError(Exception):
        pass


class FormatError(_CamcalError, ValueError):
    """A calibration file cannot be read or a calibration cannot be written
    in the requested format. The message names the file."""


class OutputExistsError(_CamcalError, FileExistsError):
    """The output file exists and ``force`` was not given."""


def format_for_path(path, format: str | None = None) -> str:
    """The format :func:`save` uses for ``path`` (``format`` overrides)."""
    path = Path(path)
    if format is not None:
        fmt = str(format).lower()
        if fmt not in FORMATS:
            raise FormatError(f"{path}: unknown format {format!r}; choose one of {', '.join(FORMATS)}")
        return fmt
    suffix = path.suffix.lower()
    if suffix == ".json":
        return "camcal"
    if suffix in (".yaml", ".yml"):
        return "ros" if "ros" in path.name.lower() else "opencv"
    raise FormatError(f"{path}: cannot tell the format from the suffix {suffix or '(none)'!r}; "
                      "use .json (camcal), .yaml/.yml (OpenCV; ROS if the name contains 'ros') "
                      "or pass format='camcal'|'opencv'|'ros'")


def check_writable(path, *, force: bool = False) -> None:
    """Raise :class:`OutputExistsError` if ``path`` exists and not ``force``,
    and :class:`FileNotFoundError` if its directory does not exist."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists; pass --force (force=True) to overwrite it")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise FileNotFoundError(f"{path}: the directory {parent} does not exist")


def atomic_write(path, data: bytes, *, force: bool = False) -> None:
    """Write ``data`` to ``path`` atomically: a temporary file in the same
    directory, fsync, then ``os.replace``. The temporary file is removed on
    any error, so ``path`` is either the old file or the complete new one."""
    path = Path(path)
    check_writable(path, force=force)
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=directory)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if not force and path.exists():  # appeared while we were writing
            raise OutputExistsError(f"{path} exists; pass --force (force=True) to overwrite it")
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
