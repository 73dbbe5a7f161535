"""Output files of every format: the format a path means, the existence
check, the atomic write. No numpy, so the command line checks its outputs
before the numeric modules load; :mod:`camcal.io` re-exports all of it."""

from __future__ import annotations

import os
import re
import signal
from pathlib import Path

#: Format names accepted by ``format=``.
FORMATS = ("camcal", "opencv", "ros")
#: How messages name the formats.
FORMAT_NAMES = {"camcal": "camcal JSON", "opencv": "OpenCV YAML", "ros": "ROS camera_info YAML"}


try:  # camcal's exception hierarchy, when the package provides it
    from ._flags import as_flag as _as_flag
    from .errors import CamcalError as _CamcalError, InvalidInputError as _InvalidInputError
except ImportError:  # pragma: no cover - source tree without camcal.errors
    class _CamcalError(Exception):
        pass

    class _InvalidInputError(_CamcalError, ValueError):
        pass

    def _as_flag(value, name):
        if not (isinstance(value, bool) or (type(value) is int and value in (0, 1))):
            raise _InvalidInputError(f"{name} must be True or False, got {value!r}")
        return bool(value)


class PathTypeError(_CamcalError, TypeError):
    """A file name argument is not a path (None, a number, bytes)."""


def as_path(value, name: str = "path") -> Path:
    """``value`` (str or os.PathLike) as a Path, else :class:`PathTypeError`
    naming the argument."""
    if isinstance(value, (bytes, bytearray)) or not isinstance(value, (str, os.PathLike)):
        raise PathTypeError(f"{name} must be a file name (str or pathlib.Path), got {type(value).__name__} "
                            f"{value!r:.60}")
    if not os.fspath(value):  # Path("") is the current folder
        raise _InvalidInputError(f"{name} is an empty file name; give the file's name")
    if "\0" in os.fspath(value):
        raise _InvalidInputError(f"{name} {os.fspath(value)!r:.80} holds a NUL character, which no file name can")
    return Path(value)


class FormatError(_CamcalError, ValueError):
    """A calibration file cannot be read or a calibration cannot be written
    in the requested format. The message names the file."""


class FormatWarning(UserWarning):
    """A calibration file was read, but part of it is ambiguous; the message
    names the file, how it was read and what makes it certain."""


class OutputExistsError(_CamcalError, FileExistsError):
    """The output file exists and ``force`` was not given."""


class OutputNotWritableError(_CamcalError, PermissionError):
    """An output cannot be written where it was asked for (read-only or
    missing permission, full disk). The message names the file."""


def format_for_path(path, format: str | None = None) -> str:
    """The format :func:`save` uses for ``path`` (``format`` overrides)."""
    path = Path(path)
    if format is not None:
        fmt = str(format).lower()
        if fmt not in FORMATS:
            raise FormatError(f"{path}: unknown format {format!r}; choose one of {', '.join(FORMATS)}")
        return fmt
    suffix = path.suffix.lower()
    if not suffix and path.name.lower() in (".json", ".yaml", ".yml"):  # Path takes ".json" for a hidden name
        raise FormatError(f"{path}: {path.name!r} is a suffix alone (a hidden file's name, without a suffix); give "
                          f"the file a name before it, e.g. {path.with_name('camera' + path.name)}")
    if suffix == ".json":
        return "camcal"
    if suffix in (".yaml", ".yml"):
        return "ros" if is_ros_name(path) else "opencv"
    xml = (" (camcal reads cv2.FileStorage's XML but writes its YAML, which cv2.FileStorage reads as it reads XML)"
           if suffix == ".xml" else "")
    raise FormatError(f"{path}: cannot tell the format from the suffix {suffix or '(none)'!r}; "
                      "use .json (camcal), .yaml/.yml (OpenCV; ROS if 'ros' is a word of the name) "
                      f"or pass format='camcal'|'opencv'|'ros'{xml}")


def is_ros_name(path) -> bool:
    """Whether ``ros``, ``ros1`` or ``ros2`` is a word of the file name:
    between non-alphanumerics or at a change of case (``cam_ros.yaml``,
    ``ros.yml``, ``left.ros2.yaml``, ``leftROS.yaml``, ``rosCamera.yaml``);
    not ``prosilica.yaml``, ``crosscheck.yaml`` or ``ros2cv.yaml`` (digits
    are part of a word)."""
    words = re.findall(r"[A-Z0-9]+(?![a-z])|[A-Z]?[a-z0-9]+", Path(path).stem)
    return any(w.lower() in ("ros", "ros1", "ros2") for w in words)


def check_writable(path, *, force: bool = False, probe: bool = False) -> None:
    """Raise :class:`OutputNotWritableError` if ``path`` is a folder,
    :class:`OutputExistsError` if it exists and not ``force``, and
    :class:`FileNotFoundError` if its directory does not exist. With
    ``probe``, also :class:`OutputNotWritableError` unless a file can be
    created in that directory (:func:`check_directory`)."""
    path = Path(path)
    _as_flag(force, "force")  # "no" would overwrite
    try:
        _check_writable(path, force, probe)
    except (OutputExistsError, OutputNotWritableError, FileNotFoundError):
        raise
    except OSError as exc:  # a name too long for the file system, a folder that cannot be read
        raise OutputNotWritableError(f"cannot write {path}: {exc.strerror or exc}") from None


def _check_writable(path: Path, force, probe) -> None:
    if path.is_dir():
        raise OutputNotWritableError(f"cannot write {path}: it is a folder; give a file name (in it, or "
                                     "another)")
    if os.path.lexists(path) and not force:  # a dangling link too: the write would not replace it
        raise OutputExistsError(f"{path} exists; pass force=True to overwrite it (on the command line: --force)")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        above = parent
        while not above.exists() and above.parent != above:
            above = above.parent
        if above.exists() and not above.is_dir():
            raise OutputNotWritableError(f"cannot write {path}: {above} is a file, not a folder")
        import shlex

        raise FileNotFoundError(f"{path}: the directory {parent} does not exist (create it first: mkdir -p "
                                f"{shlex.quote(str(parent))})")
    if probe:
        check_directory(parent, for_path=path)


def check_directory(directory, *, for_path=None) -> None:
    """Raise :class:`OutputNotWritableError` unless a file can be created in
    ``directory``, by creating and removing an empty temporary file there
    (the only test that sees read-only mounts, ACLs and special file
    systems). A folder still to be created is probed at its nearest
    existing parent."""
    target = Path(for_path) if for_path is not None else Path(directory)
    d = Path(directory) if str(directory) else Path(".")
    while not d.exists() and d.parent != d:
        d = d.parent
    if not d.is_dir():
        raise OutputNotWritableError(f"cannot write {target}: {d} is a file, not a folder")
    try:
        fd, tmp = new_temp(d, ".camcal-probe.")
    except OSError as exc:
        raise OutputNotWritableError(
            f"cannot write {target}: {d} does not accept new files ({exc.strerror or exc}); "
            "choose another output location") from None
    try:
        os.close(fd)
    finally:
        os.unlink(tmp)


class NewFolders:
    """Output folders a command creates (and their missing parents), so
    that a stopped or failed run removes those it left empty: it made
    them, and nothing was written into them.

    >>> made = NewFolders()
    >>> made.make(Path("out_of_a_run") / "images")
    >>> made.remove_empty()
    >>> Path("out_of_a_run").exists()
    False
    """

    def __init__(self):
        self._made: list[Path] = []

    def make(self, folder) -> None:
        """``mkdir -p folder``, recording the folders that did not exist."""
        folder = Path(folder)
        missing = []
        above = folder
        while not os.path.lexists(above) and above.parent != above:
            missing.append(above)
            above = above.parent
        for level in reversed(missing):  # (each recorded once made: a later level may fail)
            level.mkdir()
            self._made.append(level)
        if not folder.is_dir():
            raise OutputNotWritableError(f"cannot write into {folder}: it is a file, not a folder; remove it or "
                                         "give another folder")

    def remove_empty(self) -> None:
        """Remove the folders made that are still empty, deepest first."""
        for folder in reversed(self._made):
            try:
                folder.rmdir()  # only if empty
            except OSError:
                pass
        self._made = []


def display_names(paths) -> list[str]:
    """How each of ``paths`` is named in tables and messages: its file
    name, or, where some names repeat (``day1/IMG_0001.jpg``,
    ``day2/IMG_0001.jpg``), every path from the folder they share, so that
    each name is one file's."""
    paths = [Path(str(p)) for p in paths]
    names = [p.name for p in paths]
    if len(set(names)) == len(names):
        return names
    full = [os.path.abspath(p) for p in paths]
    try:
        base = os.path.commonpath(full)
    except ValueError:  # (different drives)
        return [str(p) for p in paths]
    if base in full:  # (one path is the shared folder itself: not a file list)
        return [str(p) for p in paths]
    return [os.path.relpath(f, base) for f in full]


def new_temp(directory, prefix: str) -> tuple[int, str]:
    """A new empty file ``directory/<prefix><random>.tmp`` (mode 0600) opened
    for writing: ``(fd, path)``, as ``tempfile.mkstemp`` makes it, without
    its imports (shutil, random: milliseconds before the detection starts)."""
    flags = os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)
    for _ in range(100):  # (8 random characters, as mkstemp's: a name as long)
        name = os.path.join(os.fspath(directory), f"{prefix}{os.urandom(4).hex()}.tmp")
        try:
            return os.open(name, flags, 0o600), name
        except FileExistsError:
            continue
    raise FileExistsError(f"no unused temporary name in {directory} after 100 attempts")


class Terminated(BaseException):
    """SIGTERM or SIGHUP arrived (raised by the executable's handler,
    :func:`terminate`, so that every ``finally`` runs and no temporary file
    stays behind), or, raised by :func:`check_terminated`, any stop signal
    (SIGINT too) that a library swallowed."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


#: The signal :func:`terminate` was called for (None: none yet).
_terminated_by: int | None = None


def terminate(signum, frame=None):
    """The executable's handler of SIGINT, SIGTERM and SIGHUP: remembers the
    signal and raises KeyboardInterrupt (SIGINT, as Python's own handler)
    or :class:`Terminated`. Code that catches every exception, or a callback
    Python cannot raise from (a weakref callback in matplotlib), may swallow
    it; :func:`check_terminated` then stops the command at its next file
    write or at its end."""
    global _terminated_by
    _terminated_by = signum
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


def terminated_by() -> int | None:
    """The signal that asked the command to stop, or None."""
    return _terminated_by


def clear_terminated() -> None:
    """Forget an earlier :func:`terminate` (a new command starts)."""
    global _terminated_by
    _terminated_by = None


def check_terminated() -> None:
    """Raise :class:`Terminated` again if a signal asked the command to stop."""
    if _terminated_by is not None:
        raise Terminated(_terminated_by)


def atomic_write(path, data: bytes, *, force: bool = False) -> None:
    """Write ``data`` to ``path`` atomically: a temporary file in the same
    directory, fsync, then ``os.replace`` (``force``) or a rename that fails
    if ``path`` exists (:func:`_rename_new`). The temporary file is removed
    on any error, so ``path`` is either the old file or the complete new
    one; after a :func:`terminate`, it is the old one."""
    path = Path(path)
    check_writable(path, force=force)
    directory = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = new_temp(directory, f".{path.name}.")
    except OSError as exc:
        raise OutputNotWritableError(f"cannot write {path}: {exc.strerror or exc}") from exc
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        check_terminated()  # a stop that the code building ``data`` swallowed: write nothing
        if force:
            os.replace(tmp, path)
        else:
            _rename_new(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and not isinstance(exc, _CamcalError):
            raise OutputNotWritableError(f"cannot write {path}: {exc.strerror or exc}") from exc
        raise


def _rename_new(tmp: str, path: Path) -> None:
    """Rename ``tmp`` to ``path`` unless ``path`` exists (it may have
    appeared while ``tmp`` was written): a hard link, which fails if it
    does, so two writers cannot both succeed; where the file system has no
    hard links (FAT, some network file systems), check, then rename."""
    try:
        os.link(tmp, path)
    except OSError as exc:
        if not (isinstance(exc, FileExistsError) or os.path.lexists(path)):
            os.replace(tmp, path)
            return
        raise OutputExistsError(f"{path} exists; pass force=True to overwrite it (on the command line: "
                                "--force)") from None
    os.unlink(tmp)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def utf8_path(path) -> bool:
    """Whether ``path`` can be passed to the compiled reader (UTF-8; a name
    in another encoding arrives from the OS with surrogate escapes)."""
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def printable_path(path) -> str:
    """``path`` as text that prints: undecodable bytes as U+FFFD."""
    return os.fsencode(str(path)).decode("utf-8", "replace")
