"""The ``camcal`` command: calibrate, detect, undistort, board, convert, demo.

Run ``camcal --help`` or see ``docs/cli.md``. Every subcommand checks its
outputs before doing any work, writes atomically and exits with one of the
codes below; errors are one line (``--debug`` shows the traceback).

Example
-------
>>> main(["calibrate", "photos/", "--pattern", "9x6", "--square", "25mm",
...       "-o", "camera.json", "--report", "report.html"])   # doctest: +SKIP
0
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io as _io
import math
import os
import signal
import re
import sys
from pathlib import Path

from . import _files
from ._names import DIST_NAMES, DIST_ORDER, FISHEYE_MODELS, MODEL_PARAMETERS, PARAMETER_NAMES, pattern_too_large

# numpy and the numeric modules are imported where they are used (for
# ``camcal calibrate``: while the photos are being read, see cmd_calibrate).

__all__ = ["main", "run", "build_parser", "parse_pattern", "parse_square", "parse_fix", "find_images", "CliError",
           "EXIT_OK", "EXIT_FAILURE", "EXIT_USAGE", "EXIT_INPUT", "EXIT_EXISTS", "EXIT_INTERRUPTED"]

EXIT_OK = 0        #: success
EXIT_FAILURE = 1   #: calibration or detection failed
EXIT_USAGE = 2     #: bad arguments
EXIT_INPUT = 3     #: files: none found, unreadable, not a calibration, output not writable
EXIT_EXISTS = 4    #: an output exists (pass --force)
EXIT_INTERRUPTED = 130  #: Ctrl-C (SIGINT); SIGTERM and SIGHUP give 128 + the signal number
#: The exit codes of a command stopped by a signal: SIGINT, SIGTERM, SIGHUP.
EXIT_STOPPED = (EXIT_INTERRUPTED, 128 + 15, 128 + 1)

#: Photo formats camcal does not read, named when a folder holds them.
OTHER_PHOTO_SUFFIXES = (".webp", ".heic", ".heif", ".gif", ".jp2", ".jxl", ".avif", ".dng", ".cr2", ".cr3", ".nef",
                        ".arw", ".orf", ".rw2", ".raf")
#: Below this square size (mm) ``camcal board`` warns: print quality and
#: the working distance start to matter.
MIN_PRINTED_SQUARE_MM = 5.0
#: Below this many pixels a square (``camcal board`` PNG output) it warns:
#: the squares' edges print as visible steps.
MIN_SQUARE_PIXELS = 40
#: The file ``camcal undistort`` writes beside the images: their camera.
UNDISTORTED_CAMERA = "undistorted_camera.json"
#: How far (px, at the image's corners) a ROS file's projection_matrix may
#: be from the view `undistort` uses before it says that image_proc's differs
#: (ROS's calibrator's alpha 0, from cv2.getOptimalNewCameraMatrix, which
#: samples the border coarser, is a few tenths of a pixel from camcal's).
VIEW_GAP_PX = 1.0

#: How that file's ``stop_reason`` begins (``compare`` tells it from a calibration).
UNDISTORTED_PREFIX = "the camera of images undistorted from"
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp")
#: Files given among the photos that are camcal's (or OpenCV's) text files.
TEXT_SUFFIXES = (".json", ".yaml", ".yml", ".xml", ".txt", ".csv")
UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}
_UNIT_ALIASES = {"inch": "in", "inches": "in", "millimetre": "mm", "millimeter": "mm"}
MIN_VIEWS = 3
CHUNK = 8

EPILOG = """\
exit codes:
  0  success
  1  calibration or detection failed (e.g. board found in too few images);
     compare: the calibrations differ by more than their noise explains,
     or differ while their noise is unknown (OpenCV / ROS files)
  2  usage error (bad arguments)
  3  files problem (no images found, no image readable, or none of the
     calibration's size to undistort; not a calibration file; an output
     location that is not writable); a single unreadable photo is skipped
     with a warning
  4  an output file exists (pass --force to overwrite)
  130  interrupted (Ctrl-C); 143 terminated (SIGTERM), 129 hang-up (SIGHUP);
     no output is left half-written

conventions: pixel (0, 0) is the centre of the top-left pixel; distortion
coefficients are in OpenCV order; lengths are in the unit of --square.
"""


class CliError(Exception):
    """An error to report in one line, with the exit code to use."""

    def __init__(self, message: str, code: int = EXIT_FAILURE):
        super().__init__(message)
        self.code = code


# --------------------------------------------------------------------------
# argument types
# --------------------------------------------------------------------------

def _count(n: int, noun: str) -> str:
    """``"1 image"``, ``"3 images"``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def parse_pattern(text: str) -> tuple[int, int]:
    """``"9x6"`` -> ``(9, 6)``: inner corners (columns, rows).

    Example
    -------
    >>> parse_pattern("9x6")
    (9, 6)
    """
    m = re.fullmatch(r"\s*(\d+)\s*[xX×*]\s*(\d+)\s*", str(text))
    if not m:
        raise argparse.ArgumentTypeError(
            f"pattern {text!r} is not COLSxROWS of inner corners, e.g. 9x6 (a 10x7-square board)")
    cols, rows = int(m.group(1)), int(m.group(2))
    if cols < 2 or rows < 2:
        raise argparse.ArgumentTypeError(f"pattern {text!r}: need at least 2x2 inner corners")
    if (why := pattern_too_large(cols, rows)) is not None:
        raise argparse.ArgumentTypeError(why)
    return cols, rows


#: The square sizes ``--square`` takes, in mm (a printed micro-target to a
#: wall-sized board, with margin either side).
SQUARE_RANGE_MM = (0.01, 100_000.0)


def parse_square(text: str) -> tuple[float, str]:
    """``"25mm"`` -> ``(25.0, "mm")``; units mm, cm, m, in. A bare number is
    an error (the unit travels with the data).

    Example
    -------
    >>> parse_square("2.5 cm")
    (2.5, 'cm')
    """
    m = re.fullmatch(r"\s*([-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?\d+)?)\s*([^\W\d_]*)\s*", str(text))
    if not m:
        raise argparse.ArgumentTypeError(f"square size {text!r} is not a length; write e.g. 25mm, 2.5cm, 1in")
    value, unit = float(m.group(1)), m.group(2).lower()
    unit = _UNIT_ALIASES.get(unit, unit)
    if not unit:
        raise argparse.ArgumentTypeError(
            f"square size {text!r} has no unit; add one, e.g. {value:g}mm (mm, cm, m or in; no space, or "
            f"quote it: '{value:g} mm')")
    if unit not in UNITS_MM:
        raise argparse.ArgumentTypeError(f"unknown unit {m.group(2)!r} in square size {text!r}; use mm, cm, m or in")
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"square size {text!r} is too large to be a number")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"square size {text!r} must be greater than zero")
    if not SQUARE_RANGE_MM[0] <= value * UNITS_MM[unit] <= SQUARE_RANGE_MM[1]:
        raise argparse.ArgumentTypeError(f"square size {text!r} is not a board's: give one between "
                                         f"{SQUARE_RANGE_MM[0]:g} mm and {SQUARE_RANGE_MM[1] / 1000:g} m")
    return value, unit


#: Every name a dist entry has in some model (a bare ``--fix NAME`` means 0).
_DIST_ANY = frozenset(DIST_ORDER).union(*DIST_NAMES.values())


def _dist_names(calib) -> tuple[str, ...]:
    """Names of the entries of ``calib.dist`` (``DIST_NAMES`` of its model)."""
    names = DIST_NAMES.get(calib.model)
    return tuple(names) if names is not None else tuple(DIST_ORDER[: len(calib.dist)])


def parse_fix(text: str) -> dict[str, float]:
    """``"k3=0,p1=0"`` -> ``{"k3": 0.0, "p1": 0.0}``; a bare distortion
    coefficient means 0 (``"k3"`` is ``"k3=0"``); fx, fy, cx, cy and the
    double sphere's xi and alpha need a value.

    Example
    -------
    >>> parse_fix("k3=0, fx=800")
    {'k3': 0.0, 'fx': 800.0}
    """
    out: dict[str, float] = {}
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            continue
        name, eq, value = item.partition("=")
        name = name.strip().lower()
        if name not in PARAMETER_NAMES:
            raise argparse.ArgumentTypeError(
                f"--fix {item!r}: unknown parameter {name!r}; parameters are {', '.join(PARAMETER_NAMES)}")
        if not eq:
            if name in ("xi", "alpha"):  # 0 is not "no effect" for these: another form of the model
                raise argparse.ArgumentTypeError(f"--fix {item!r}: give the value to hold {name} at, e.g. {name}=0.5")
            if name not in _DIST_ANY and name != "skew":
                raise argparse.ArgumentTypeError(f"--fix {item!r}: give the value to hold {name} at, e.g. {name}=800")
            v = 0.0
        else:
            try:
                v = float(value)
            except ValueError:
                raise argparse.ArgumentTypeError(f"--fix {item!r}: {value.strip()!r} is not a number") from None
            if not math.isfinite(v):
                raise argparse.ArgumentTypeError(f"--fix {item!r}: the value must be finite")
        if out.get(name, v) != v:
            raise argparse.ArgumentTypeError(
                f"--fix {name}: given twice with different values ({out[name]:g} and {v:g}); keep one")
        out[name] = v
    if not out:
        raise argparse.ArgumentTypeError("--fix needs NAME=VALUE[,NAME=VALUE...], e.g. k3=0,p1=0")
    return out


def _alpha(text: str) -> float:
    try:
        a = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--alpha {text!r} is not a number between 0 and 1") from None
    if not 0.0 <= a <= 1.0:
        raise argparse.ArgumentTypeError(f"--alpha {text}: must be between 0 (only valid pixels) and 1 (all pixels)")
    return a


def find_images(paths, warn=None, *, copies: bool = True) -> list[Path]:
    """Image files among ``paths``: files as given, folders listed
    (not recursively, sorted) for .jpg .jpeg .png .tif .tiff .bmp (any case;
    not macOS's ``._`` metadata files).
    A file reached twice (the same path, a link to it, or with ``copies``
    a byte-identical copy) counts once, so that no photo weighs double;
    ``warn(message)`` is told which, and about photos in formats camcal does
    not read (.webp, .heic, raw files...).

    Raises :class:`CliError` (exit 3) naming where it looked if there are none.

    Example
    -------
    >>> find_images(["photos/"])   # doctest: +SKIP
    [PosixPath('photos/001.jpg'), PosixPath('photos/002.jpg')]
    """
    found: list[Path] = []
    missing, unread, texts, broken = [], [], [], []
    for p in map(Path, paths):
        if p.is_dir():  # (not macOS's "._name" files beside each photo copied from a Mac: its metadata)
            entries = sorted(f for f in p.iterdir() if not f.name.startswith("._"))
            listed = [f for f in entries if f.is_file()]
            found += [f for f in listed if f.suffix.lower() in IMAGE_SUFFIXES]
            unread += [f for f in listed if f.suffix.lower() in OTHER_PHOTO_SUFFIXES]
            broken += [f for f in entries if f.suffix.lower() in IMAGE_SUFFIXES + OTHER_PHOTO_SUFFIXES
                       and f.is_symlink() and not f.exists()]
        elif p.is_file() and p.suffix.lower() in TEXT_SUFFIXES:  # a calibration, corners (a shell glob over a folder)
            texts.append(p)
        elif p.is_file():
            found.append(p)
        elif p.exists():  # a device, a pipe
            raise CliError(f"{p}: not a regular file or folder; give image files or folders of them", EXIT_INPUT)
        elif p.is_symlink():
            missing.append(f"{p} (a link to {os.readlink(p)}, which does not exist)")
        else:
            missing.append(str(p))
    if missing:
        raise CliError(f"no such file or folder: {', '.join(missing)}", EXIT_INPUT)
    if broken and warn is not None:
        names = ", ".join(f.name for f in broken[:5]) + (f" and {len(broken) - 5} more" if len(broken) > 5 else "")
        warn(f"not read: {names} (a link to a file that does not exist)")
    if texts:
        names = ", ".join(f.name for f in texts[:5]) + (f" and {len(texts) - 5} more" if len(texts) > 5 else "")
        what = "text files (calibrations, corners), not photos"
        if not found:
            raise CliError(f"{names}: {what}: give the photos (JPEG, PNG, TIFF, BMP) or their folder", EXIT_INPUT)
        if warn is not None:
            warn(f"not read: {names} ({what})")
    if unread and warn is not None:
        names = ", ".join(f.name for f in unread[:5]) + (f" and {len(unread) - 5} more" if len(unread) > 5 else "")
        warn(f"not read: {names} (camcal reads JPEG, PNG, TIFF and BMP; convert these to use them)")
    unnamed = [f for f in found if not _files.utf8_path(f)]
    if unnamed:
        found = [f for f in found if _files.utf8_path(f)]
        if warn is not None:
            names = ", ".join(_files.printable_path(f.name) for f in unnamed[:5]) + (
                f" and {len(unnamed) - 5} more" if len(unnamed) > 5 else "")
            warn(f"not read: {names} (the file name is not valid UTF-8; rename it to use it)")
    if not found:
        where = ", ".join(str(p) for p in paths)
        raise CliError(f"no images found in {where} (looked for {' '.join(IMAGE_SUFFIXES)}, any case; "
                       "folders are not searched recursively)", EXIT_INPUT)
    unique, again = _distinct_files(found, copies)
    if warn is not None and again:
        shown = "; ".join(_repeat(f, first) for f, first in again[:5])
        more = f" and {len(again) - 5} more" if len(again) > 5 else ""
        kinds = "the same path, a link or a byte-identical copy" if copies else "the same path or a link"
        are = "is" if len(again) == 1 else "are"
        warn(f"{len(again)} of the {len(found)} image paths {are} a file already listed ({kinds}: {shown}{more}); "
             f"each photo is used once: {_count(len(unique), 'image')}")
    return unique


#: How this command's input files are named in its tables and messages
#: (:func:`_set_labels`; :func:`_label`).
_LABELS: dict[str, str] = {}


def _set_labels(files) -> None:
    """Names for this command's ``files`` (:func:`camcal._files.display_names`)."""
    _LABELS.clear()
    _LABELS.update(zip(map(str, files), _files.display_names(files)))


def _label(f) -> str:
    """How the file ``f`` is named in tables and messages."""
    return _LABELS.get(str(f)) or Path(f).name


def _repeat(f: Path, first: Path) -> str:
    """How a repeated path is named: by file name in one folder, else by
    the paths (``day2/b.jpg is day1/a.jpg``)."""
    if f == first:
        return f"{f} given twice"
    return f"{f.name} is {first.name}" if f.parent == first.parent and f.name != first.name else f"{f} is {first}"


def _distinct_files(files, copies: bool = True):
    """(files without repeats, [(repeat, the file it repeats)]): the same
    file (device and inode, so also through hard and symbolic links) or,
    with ``copies``, the same bytes. Contents are compared only between
    files of equal size (photos of one camera often have equal sizes:
    uncompressed formats always) and equal first and last 64 KiB, so a file
    is read at most once in part unless it has a likely twin. A file that
    cannot be read here is kept (the decoder names it)."""
    again, by_inode, kept = [], {}, []
    for f in files:
        try:
            st = f.stat()
        except OSError:
            kept.append((f, None))
            continue
        # (an inode of 0 is no identity: some network and FUSE file systems)
        first = by_inode.setdefault((st.st_dev, st.st_ino), f) if st.st_ino else f
        if first is not f:
            again.append((f, first))
        else:
            kept.append((f, st.st_size))
    if not copies:
        return [f for f, _ in kept], again
    sizes = {}
    for f, size in kept:
        sizes[size] = sizes.get(size, 0) + 1
    unique, seen = [], {}
    for f, size in kept:
        if size is None or sizes[size] < 2:
            unique.append(f)
            continue
        try:
            same = seen.setdefault((size, _head_and_tail(f, size)), [])
            twin = next((g for g in same if _same_bytes(f, g)), None)
        except OSError:
            unique.append(f)
            continue
        if twin is not None:
            again.append((f, twin))
        else:
            same.append(f)
            unique.append(f)
    return unique, again


def _head_and_tail(path: Path, size: int, n: int = 1 << 16) -> bytes:
    """A digest of the first and last ``n`` bytes of a file."""
    import hashlib

    with open(path, "rb") as fh:
        h = hashlib.blake2b(fh.read(n), digest_size=16)
        if size > n:
            fh.seek(max(n, size - n))
            h.update(fh.read(n))
    return h.digest()


def _same_bytes(a: Path, b: Path, chunk: int = 1 << 20) -> bool:
    with open(a, "rb") as fa, open(b, "rb") as fb:
        while True:
            x, y = fa.read(chunk), fb.read(chunk)
            if x != y:
                return False
            if not x:
                return True


# --------------------------------------------------------------------------
# output (rich when available, plain text otherwise)
# --------------------------------------------------------------------------

#: Characters that are not text: controls (C0, DEL, C1), line and paragraph
#: separators, and the bidirectional overrides and isolates (which can make
#: a name display as another).
_NOT_TEXT = re.compile("[\x00-\x1f\x7f-\x9f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def _printable(text, keep: str = "") -> str:
    """``text`` with its control characters (a newline in a file name, a
    terminal escape, a bidirectional override) as escapes, so that a table
    row stays one line and a name cannot drive the terminal; other
    characters (no-break spaces, accents, CJK, emoji) stay as they are.
    ``keep``: characters left as they are (a message's own line breaks)."""
    text = str(text)
    return _NOT_TEXT.sub(lambda m: m.group() if m.group() in keep else repr(m.group())[1:-1], text)


class Output:
    """Messages to stdout, warnings and errors to stderr; rich tables and a
    progress bar when rich is installed and the stream is a terminal."""

    def __init__(self, quiet: bool = False):
        self.quiet = quiet
        self.written = []  # the outputs written so far (an interrupt names them)
        import importlib.util

        self.rich = importlib.util.find_spec("rich") is not None  # imported only when used

    def _console(self, stderr=False):
        from rich.console import Console

        stream = sys.stderr if stderr else sys.stdout
        return Console(file=stream, highlight=False, soft_wrap=not stream.isatty())

    def info(self, msg: str = "") -> None:
        if not self.quiet:
            print(_printable(msg, keep="\n"), file=sys.stdout)

    def warn(self, msg: str) -> None:
        print("warning: " + _printable(msg, keep="\n"), file=sys.stderr)

    @contextlib.contextmanager
    def warnings_shown(self):
        """camcal's FormatWarnings raised inside (a calibration file read in
        an ambiguous way) become this output's warnings, also when the block
        fails; other warnings are shown as Python shows them."""
        import warnings

        from ._files import FormatWarning

        with warnings.catch_warnings(record=True) as caught:
            try:
                yield
            finally:
                for w in caught:
                    if issubclass(w.category, FormatWarning):
                        self.warn(str(w.message))
                    else:
                        warnings.showwarning(w.message, w.category, w.filename, w.lineno)

    def error(self, msg: str) -> None:
        print("camcal: error: " + _printable(msg, keep="\n"), file=sys.stderr)

    def table(self, title: str, columns: list[str], rows: list[list[str]], align: str | None = None) -> None:
        """``align``: one letter per column, l or r. Cells print as text (a
        file name's control characters escaped, no rich markup)."""
        if self.quiet:
            return
        align = align or "l" * len(columns)
        rows = [[_printable(x) for x in r] for r in rows]
        if self.rich and sys.stdout.isatty():
            from rich.table import Table
            from rich.text import Text

            # (the title printed as a line of its own: a table's title wraps at the table's width)
            t = Table(box=None, header_style="bold")
            for c, a in zip(columns, align):
                t.add_column(c, justify="right" if a == "r" else "left")
            for r in rows:
                t.add_row(*(Text(x) for x in r))
            console = self._console()
            console.print(Text(title, style="italic"))
            console.print(t)
            return
        widths = [max(len(str(x)) for x in [c] + [r[i] for r in rows]) for i, c in enumerate(columns)]

        def line(cells):
            return "  ".join(str(x).rjust(w) if a == "r" else str(x).ljust(w)
                             for x, w, a in zip(cells, widths, align)).rstrip()

        print(title)
        print("  " + line(columns))
        for r in rows:
            print("  " + line(r))

    @contextlib.contextmanager
    def progress(self, description: str, total: int):
        """Yields ``advance(n)``; a bar on a terminal, silent otherwise."""
        if self.rich and sys.stderr.isatty() and not self.quiet:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                          console=self._console(stderr=True), transient=True) as bar:
                task = bar.add_task(description, total=total)
                yield lambda n=1: bar.advance(task, n)
        else:
            yield lambda n=1: None


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def _api():
    """The camcal package (for the compiled functions)."""
    return importlib.import_module(__package__ or "camcal")


def _exception(api, name: str):
    """camcal's exception class ``name`` (camcal.X or camcal.errors.X), or None."""
    cls = getattr(api, name, None) if api is not None else None
    if cls is None:
        try:
            cls = getattr(importlib.import_module(f"{__package__ or 'camcal'}.errors"), name, None)
        except ImportError:
            cls = None
    return cls if isinstance(cls, type) and issubclass(cls, BaseException) else None


def _need(api, *names):
    for name in names:
        if not hasattr(api, name):
            raise CliError(f"this camcal build has no camcal.{name} (is the compiled extension built?)")


def _not_a_folder(path, option: str) -> None:
    """A folder where an output file goes is exit 3, before its suffix is
    judged (a folder has none); so is a name that ends with a slash (a
    folder to be, which ``Path`` would quietly drop)."""
    text = str(path)
    path = Path(path)
    try:
        folder = path.is_dir()
    except OSError as exc:  # a name too long for the file system
        raise _files.OutputNotWritableError(f"{option} {path}: {exc.strerror or exc}") from None
    if folder:
        example = path / ("report.html" if option == "--report" else "camera.json")
        raise _files.OutputNotWritableError(f"{option} {path}: it is a folder; give a file name in it, e.g. "
                                            f"{example}")
    if text.endswith(("/", os.sep)):
        raise _files.OutputNotWritableError(f"{option} {text}: ends with a slash, so it names a folder; give the "
                                            f"file name without it, e.g. {path}")


def _check_outputs(paths, force: bool, *, in_new_dir: bool = False) -> None:
    """Refuse existing outputs (exit 4) before any work; ``in_new_dir``: the
    folder will be created, so only existence is checked."""
    probed = set()
    for p in paths:
        if p is None:
            continue
        if in_new_dir:
            if p.is_dir():
                raise _files.OutputNotWritableError(f"cannot write {p}: it is a folder; move it or choose another "
                                                    "output folder")
            if p.exists() and not force:
                raise _files.OutputExistsError(f"{p} exists; pass --force to overwrite it")
            if p.parent not in probed:  # the folder may not exist yet: its nearest parent is probed
                _files.check_directory(p.parent, for_path=p)
        else:
            _files.check_writable(p, force=force, probe=p.parent not in probed)
        probed.add(p.parent)


def _background_start(api):
    """The compiled pipeline's ``start_detect_chessboard_files``, unless
    ``api.detect_chessboard_files`` was replaced (tests) or the build has none."""
    fn = vars(api).get("detect_chessboard_files")
    if fn is not None:
        genuine = sys.modules.get(f"{api.__name__}.detect")
        if genuine is None or fn is not getattr(genuine, "detect_chessboard_files", None):
            return None
    return getattr(getattr(api, "_camcal", None), "start_detect_chessboard_files", None)


def _detect(api, out: Output, files, pattern, allow_partial: bool, while_reading=None, sizes=None):
    """:func:`_detect_files`, where a pattern that fits none of the images
    (the only error the detection raises rather than returns) is a usage
    error (exit 2): --pattern is what is wrong.

    Without ``allow_partial``, the photos without a board are searched
    again for part of one, so that a photo showing only part of the board
    is named as such (:func:`_classify`), not as one without a board. (Not
    in one pass: looking for partial boards can find part of a board that
    the complete-board search finds whole.)"""
    misfit = _exception(api, "InvalidInputError") or ()
    try:
        results = _detect_files(api, out, files, pattern, allow_partial, while_reading, sizes)
    except misfit as exc:  # (the library's words, in the command line's)
        c, r = int(pattern[0]), int(pattern[1])
        message = str(exc).replace(f"pattern ({c}, {r}) cannot fit", f"a {c}x{r} board cannot fit")
        message = message.replace("check that pattern counts inner corners (cols, rows)",
                                  "--pattern counts inner corners, COLSxROWS")
        raise CliError(f"--pattern {c}x{r}: {message}", EXIT_USAGE) from None
    missing = [i for i, r in enumerate(results) if r is None]
    if missing and not allow_partial and hasattr(api, "detect_chessboard_files"):
        try:
            again = _detect_files(api, out, [files[i] for i in missing], pattern, True,
                                  label="looking for part of the board")
        except Exception:  # noqa: BLE001 - a better reason only; "no board found" stands
            again = []
        for i, r in zip(missing, again):
            if r is not None and not isinstance(r, BaseException) and not getattr(r, "complete", True):
                results[i] = r  # named as partial, not used
    return results


def _detect_files(api, out: Output, files, pattern, allow_partial: bool, while_reading=None, sizes=None,
                  label: str = "detecting corners"):
    """Detections: Detection, None or an error instance per file.

    The compiled pipeline reads and detects in the background, one task per
    file (decode and detection of an image together) on every core, while
    ``while_reading()`` runs here (the numeric imports); the progress bar
    follows file by file. Without it (or with ``detect_chessboard_files``
    replaced), chunks of files for the progress bar. ``sizes``: a list to
    receive each file's ``(width, height)`` (None:
    unreadable; left empty without the pipeline); ``label``: the progress
    bar's."""
    start = _background_start(api)
    if start is not None:
        job = start([str(f) for f in files], (int(pattern[0]), int(pattern[1])), bool(allow_partial), False)
        try:
            if while_reading is not None:
                while_reading()
            with out.progress(label, len(files)) as advance:
                seen, total = 0, job.total()
                while seen < total and job.running():
                    n = job.wait(seen, 0.5)  # the GIL is released while waiting
                    advance(n - seen)
                    seen = n
                raw = job.results()
        finally:
            job.cancel()  # an interrupt or error here: stop the files not started
        if sizes is not None:
            sizes[:] = [size for _, _, size, _ in raw]
        from .detect import _file_results

        return _file_results(raw)
    if while_reading is not None:
        while_reading()
    _need(api, "detect_chessboard_files")
    results = []
    with out.progress(label, len(files)) as advance:
        for i in range(0, len(files), CHUNK):
            chunk = [str(f) for f in files[i: i + CHUNK]]
            results += list(api.detect_chessboard_files(chunk, pattern, allow_partial=allow_partial))
            advance(len(chunk))
    return results


def _calibrate_imports(report: bool = False):
    """What ``camcal calibrate`` needs after the detection (imported while
    the photos are read)."""
    import numpy  # noqa: F401

    from . import calib, detect, guidance, io, judge, outliers, select, uncertainty  # noqa: F401

    if report:
        import matplotlib.figure  # noqa: F401

        from . import report as _report  # noqa: F401


def _classify(api, files, results, allow_partial: bool, pattern=(0, 0)):
    """(used [(file, detection)], rejected [(file, reason)], unreadable count)."""
    used, rejected, unreadable = [], [], 0
    misfit = _exception(api, "InvalidInputError") or ()
    other, whole = _other_grid(results, pattern), _any_complete(results)
    for f, r in zip(files, results):
        if isinstance(r, misfit):
            rejected.append((f, "image too small for the pattern"))
        elif isinstance(r, BaseException):
            rejected.append((f, f"unreadable: {r}"))
            unreadable += 1
        elif r is None:
            rejected.append((f, "no board found"))
        elif not getattr(r, "complete", True) and not allow_partial:
            rejected.append((f, _partial_reason(r, pattern, other, whole)))
        else:
            used.append((f, r))
    return used, rejected, unreadable


def _without_path(reason: str, f) -> str:
    """``reason`` without the file's name where it repeats it (an image
    error's message starts with the path; the table's first column has it)."""
    for name in (str(f), Path(f).name):
        if reason.startswith(f"unreadable: {name}: "):
            return "unreadable: " + reason[len(f"unreadable: {name}: "):]
    return reason


def _partial(r, allow_partial: bool) -> bool:
    """Whether ``r`` is a partial board that the command does not use."""
    return r is not None and not isinstance(r, BaseException) and not getattr(r, "complete", True) \
        and not allow_partial


def _cut_by_the_edge(r) -> bool:
    """Whether a partial board's corners come within two square spacings of
    the image border: part of the board out of view, not a board of
    another size."""
    import numpy as np

    c = np.asarray(r.corners, dtype=float).reshape(-1, 2)
    size = getattr(r, "image_size", None)
    if len(c) < 2 or size is None:
        return True
    d = np.hypot(*np.diff(c, axis=0).T)
    step = float(np.median(d[d > 0])) if np.any(d > 0) else 0.0
    w, h = size
    margin = min(c[:, 0].min(), c[:, 1].min(), w - 1 - c[:, 0].max(), h - 1 - c[:, 1].max())
    return margin < 2.0 * step


def _whole_grid(r):
    """``(cols, rows)`` of a detection whose corners fill a whole grid, else None."""
    import numpy as np

    ids = np.asarray(r.ids, dtype=int).reshape(-1, 2)
    if not len(ids):
        return None
    span = ids.max(axis=0) - ids.min(axis=0) + 1
    return (int(span[0]), int(span[1])) if len(ids) == int(span[0] * span[1]) else None


def _any_complete(results) -> bool:
    """Whether some photo shows the whole board."""
    return any(r is not None and not isinstance(r, BaseException) and getattr(r, "complete", True) for r in results)


def _other_grid(results, pattern):
    """The size of the whole grids of corners that the photos show instead
    of ``pattern``, where no photo shows the whole board and those away from
    the image's edge are all of one size; else None. (A whole grid away
    from the edge is not a board cut by it; the same grid by the edge in
    other photos is then that grid too.)"""
    found = [r for r in results if r is not None and not isinstance(r, BaseException)]
    if _any_complete(found):
        return None
    sizes = {_grid_shape(r) for r in found if not _cut_by_the_edge(r)}
    if len(sizes) != 1 or None in sizes:
        return None
    return _in_order_of(sizes.pop(), pattern)


def _grid_shape(r):
    """:func:`_whole_grid` with the longer side first (a photo taken the
    other way round shows the same grid), or None."""
    g = _whole_grid(r)
    return None if g is None else (max(g), min(g))


def _in_order_of(shape, pattern):
    """A grid ``(long, short)`` in the orientation of ``pattern``, or None
    when it is ``pattern``'s own."""
    if sorted(shape) == sorted(pattern):
        return None
    long, short = shape
    return (long, short) if pattern[0] >= pattern[1] else (short, long)


def _partial_reason(r, pattern, other=None, whole_seen: bool = False) -> str:
    """Why a partial board is not used: part of the board (--allow-partial
    uses it), or, where its corners form the whole grid of another size
    that the set shows (``other``, from :func:`_other_grid`), perhaps a
    --pattern too large; where other photos show the whole board
    (``whole_seen``), a whole grid away from the image's edge that lacks
    more than a row or a column of it (not a board partly covered or seen
    too steeply) is perhaps another board."""
    shape = _grid_shape(r)
    if other is not None and shape == (max(other), min(other)):
        c, rr = other
        return (f"a whole {c}x{rr} grid of corners, not {pattern[0]}x{pattern[1]} (--pattern {c}x{rr}? if the "
                "board is partly out of view, --allow-partial)")
    own = None if not whole_seen or shape is None or _cut_by_the_edge(r) else _in_order_of(shape, pattern)
    if own is not None and sum(p - g for p, g in zip(sorted(pattern), sorted(own))) > 1:
        c, rr = own
        return (f"a whole {c}x{rr} grid of corners away from the image's edge, not {pattern[0]}x{pattern[1]}: "
                "another board? (if it is part of this one, --allow-partial)")
    return f"partial board, {len(r.corners)} corners (use --allow-partial)"


def _only_other_grids(used, pattern) -> str:
    """With --allow-partial: the warning when every view used is the whole
    grid of one other size (a --pattern too large, not boards partly out of
    view); else ''."""
    grids = {_grid_shape(r) if not getattr(r, "complete", True) else None for _, r in used}
    if len(grids) != 1 or None in grids:
        return ""
    shape = _in_order_of(grids.pop(), pattern)
    if shape is None:
        return ""
    c, rr = shape
    return (f"every photo shows a whole {c}x{rr} grid of corners, none the {pattern[0]}x{pattern[1]} of --pattern: "
            f"is the board {c}x{rr} inner corners (--pattern {c}x{rr})? The views are used as parts of a "
            f"{pattern[0]}x{pattern[1]} board")


def _object_points(ids, square: float):
    import numpy as np

    ids = np.asarray(ids, dtype=float).reshape(-1, 2)
    return np.c_[ids[:, 0] * square, ids[:, 1] * square, np.zeros(len(ids))]


def _seen_pattern(api, files, results, pattern, allow_partial: bool = False):
    """The pattern that up to three photos without a board show, in the
    orientation of ``pattern``, when it is another one; else None."""
    # photos without a board, or, where no photo shows the whole board, with a
    # whole grid away from the border (of another pattern?); not part of this
    # board cut by the image's edge or covered
    complete = _any_complete(results)
    missing = [f for f, r in zip(files, results)
               if r is None or (_partial(r, allow_partial) and not complete and not _cut_by_the_edge(r))]
    if not missing or not hasattr(api, "find_pattern"):
        return None
    images = []
    for f in missing[:: max(1, len(missing) // 3)][:3]:  # spread over the set
        try:
            images.append(api.read_image(str(f)))
        except Exception:  # noqa: BLE001 - a hint only; the file's own error is reported elsewhere
            continue
    try:
        seen = api.find_pattern(images) if images else None
    except Exception:  # noqa: BLE001 - a hint only, never in the way of the error it adds to
        return None
    return None if seen is None else _in_order_of((max(seen), min(seen)), pattern)


def _too_few(n_found: int, n_total: int, pattern, seen=None, n_partial: int = 0, unreadable: int = 0) -> CliError:
    c, r = pattern
    found = f"board found in {n_found} of {n_total} images" + (f" ({unreadable} unreadable)" if unreadable else "")
    need = f"need at least {MIN_VIEWS}"
    if n_partial and seen is None:
        return CliError(f"{found}; {need}: {_count(n_partial, 'photo')} show{'s' if n_partial == 1 else ''} part of "
                        "it (cut by the image's edge, or covered): --allow-partial uses them; or add photos with the "
                        "whole board in view")
    if seen is not None and n_found == 0:
        return CliError(f"{found}; {need}: the photos show a board of {seen[0]}x{seen[1]} inner corners, not "
                        f"{c}x{r}: try --pattern {seen[0]}x{seen[1]}")
    if seen is not None:  # the pattern is right where it was found: other photos, of another board
        return CliError(f"{found}; {need}: add photos of this {c}x{r} board (the photos without it show a board of "
                        f"{seen[0]}x{seen[1]} inner corners: another target, perhaps another camera; calibrate with "
                        "one board at a time)")
    if n_found:  # the pattern is right where it was found
        missing = n_total - n_found - unreadable
        without = (f"; in {'the other' if missing == 1 else f'the {missing} others'} it was not found (lighting, "
                   "focus, the whole board in view?)") if missing else ""
        return CliError(f"{found}; {need}: add photos of this {c}x{r} board at other positions and tilts (8 or more "
                        f"give a reliable calibration){without}")
    hint = f" (a board of {c}x{r} squares is --pattern {c - 1}x{r - 1})" if min(c, r) > 2 else ""
    return CliError(f"{found}; {need}: check --pattern, which counts inner corners{hint}, lighting, focus")


def _one_size(used):
    """The views of the photos' common size, and (file, reason) for the
    others: one camera setting at a time (a thumbnail or a rotated photo
    in the folder is left out, not calibrated with the rest). Views without
    an ``image_size`` (a replaced detector) are all kept."""
    from collections import Counter

    sizes = [getattr(d, "image_size", None) for _, d in used]
    if None in sizes or len(set(map(tuple, sizes))) < 2:
        return used, []
    counts = Counter(map(tuple, sizes)).most_common()
    (common, n), (second, m) = counts[0], counts[1]
    if n == m:
        first = {tuple(sz): f for (f, _), sz in reversed(list(zip(used, sizes)))}
        raise CliError(f"as many photos are {common[0]}x{common[1]} (e.g. {_label(first[common])}) as "
                       f"{second[0]}x{second[1]} (e.g. {_label(first[second])}): calibrate one camera setting "
                       "at a time (one folder per size)", EXIT_INPUT)
    keep = [(f, d) for (f, d), sz in zip(used, sizes) if tuple(sz) == common]
    odd = [(f, f"image size {sz[0]}x{sz[1]} differs from the other photos' {common[0]}x{common[1]}"
               + (" (turned by 90 degrees: a portrait photo? calibrate one orientation)"
                  if tuple(sz) == tuple(common[::-1]) else ""))
           for (f, _), sz in zip(used, sizes) if tuple(sz) != common]
    return keep, odd


def _turned(used) -> str:
    """A warning when photos used carry an EXIF orientation (viewers show
    them turned or mirrored, but camcal works on the stored pixels); else
    ''."""
    from .detect import ORIENTATIONS

    marked = [(f, d.orientation) for f, d in used if getattr(d, "orientation", 1) != 1]
    if not marked:
        return ""
    how = "; ".join(f"{k}: {ORIENTATIONS[k]}" for k in sorted({o for _, o in marked}))
    more = f" and {len(marked) - 1} more of the {len(used)} photos used" if len(marked) > 1 else ""
    return (f"{_label(marked[0][0])}{more} {'are' if more else 'is'} marked by EXIF to be shown turned "
            f"(orientation {how}): camcal works on the pixels as stored, the sensor's grid (as camcal.read_image "
            "reads them, and for JPEG and PNG cv2.imread(path, flags | cv2.IMREAD_IGNORE_ORIENTATION)); use the "
            "result on images read that way, not on the turned images that viewers and cv2.imread's default show")


def _other_size_without_board(rejected, sizes, used):
    """``rejected`` with "no board found" saying so where the photo's size
    differs from the calibrated ones' (a photo of another camera in the
    folder: not a detection failure)."""
    common = getattr(used[0][1], "image_size", None) if used else None
    if common is None:
        return rejected
    out = []
    for f, reason in rejected:
        size = sizes.get(f)
        board = reason == "no board found" or reason.startswith(("partial board", "a whole "))
        if board and size is not None and tuple(size) != tuple(common):
            reason = re.sub(r" \([^()]*--allow-partial\)$", "", reason)  # (not used with it either)
            reason = (f"{reason}, and its image size {size[0]}x{size[1]} differs from the other photos' "
                      f"{common[0]}x{common[1]} (another camera or setting?)")
        out.append((f, reason))
    return out


def _one_shot_each(used):
    """The views whose corners differ from every earlier view's, and (file,
    reason) for the others: the same shot in another file (PNG and TIFF of
    one photo; byte-identical files are caught by name earlier). A repeated
    view adds nothing but makes the uncertainties look smaller, and
    ``calibrate`` refuses one."""
    import numpy as np

    keep, again, first = [], [], {}
    centres = np.zeros((len(used), 2))  # of the kept views' corners
    for f, d in used:
        corners = np.asarray(d.corners, dtype=float).reshape(-1, 2)
        key = np.ascontiguousarray(corners).tobytes()
        if key in first:
            again.append((f, f"the same corners as {_label(first[key])} (the same photo in another file); "
                             "each photo is used once"))
            continue
        turned = _turned_copy(corners, getattr(d, "image_size", None), keep, centres[:len(keep)])
        if turned is not None:
            g, how = turned
            again.append((f, f"its corners are those of {_label(g)} {how}: one photo is a turned or mirrored "
                             "copy of the other, not another view of the board (remove the copy); each photo is "
                             "used once"))
            continue
        first[key] = f
        centres[len(keep)] = corners.mean(axis=0) if len(corners) else np.nan
        keep.append((f, d))
    return keep, again


#: Corners this close (px, the median) to another view's, turned or
#: mirrored, are that view's, if none is beyond TURNED_COPY_MAX_PX (nor the
#: centroids, the quick test of which views to compare).
#: The detector's corners in turned pixels differ from the photo's by a
#: median of 0.001 px, and up to 0.1 px where the board is blurred (gopro_wide);
#: saved again as JPEG at quality 75, by a median of up to 0.03 and at most
#: 0.15 px. No other photo comes near.
TURNED_COPY_PX = 0.05
TURNED_COPY_MAX_PX = 0.25


def _turned_copy(p, size, kept, centres):
    """``(file, how)`` of a view of ``kept`` (whose corners' centroids are
    ``centres``) whose corners, turned by 180 degrees or mirrored in an
    image of ``size``, are the corners ``p`` (within
    :data:`TURNED_COPY_PX` and :data:`TURNED_COPY_MAX_PX`), or None."""
    import numpy as np

    if size is None or not kept or not len(p):
        return None
    w, h = size
    signs = np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0]])  # each move: (u, v) -> shift + sign * (u, v)
    shifts = np.where(signs < 0, [w - 1.0, h - 1.0], 0.0)
    # the moves are their own inverses: a copy's centroid is the moved centroid of p
    near = np.abs(centres[None, :, :] - (shifts + signs * p.mean(axis=0))[:, None, :]).max(axis=2) <= \
        TURNED_COPY_MAX_PX
    for m, k in zip(*np.nonzero(near)):  # (rarely more than the copy itself)
        f, e = kept[k]
        q = np.asarray(e.corners, dtype=float).reshape(-1, 2)
        if len(q) != len(p) or tuple(getattr(e, "image_size", ())) != tuple(size):
            continue
        t = shifts[m] + signs[m] * q
        off = np.sqrt(((t[:, None, :] - p[None, :, :]) ** 2).sum(axis=2).min(axis=1))
        if np.median(off) <= TURNED_COPY_PX and off.max() <= TURNED_COPY_MAX_PX:
            return f, ("turned by 180 degrees", "mirrored left to right", "mirrored top to bottom")[m]
    return None


def _fmt(x: float, digits: int = 6) -> str:
    if x is None:
        return ""
    x = float(x)
    return "inf" if math.isinf(x) else f"{x:.{digits}g}"


# --------------------------------------------------------------------------
# subcommands
# --------------------------------------------------------------------------

def cmd_calibrate(args, out: Output) -> int:
    square, unit = args.square
    fix = {}
    allowed = ("fx", "fy", "cx", "cy", "skew") + tuple(MODEL_PARAMETERS.get(args.model, DIST_ORDER))
    for f in args.fix or []:
        for k, v in f.items():
            if fix.get(k, v) != v:
                raise CliError(f"--fix {k}: given twice with different values ({fix[k]:g} and {v:g}); keep one",
                               EXIT_USAGE)
            fix[k] = v
    if args.model == "auto":
        lens = [k for k in fix if k not in ("fx", "fy", "cx", "cy", "skew")]
        if lens:
            raise CliError(f"--fix {', '.join(lens)} with --model auto: only fx, fy, cx, cy and skew can be held "
                           "across the candidate models (a distortion coefficient means different things in "
                           "different models); choose the model with --model to hold it", EXIT_USAGE)
    bad = [k for k in fix if k not in allowed]
    if bad:
        raise CliError(f"--fix {', '.join(bad)}: not a parameter of model {args.model} "
                       f"(its parameters: {', '.join(allowed)})", EXIT_USAGE)
    for k in ("fx", "fy"):
        if k in fix and not fix[k] > 0:
            raise CliError(f"--fix {k}={fix[k]:g}: a focal length must be positive (pixels)", EXIT_USAGE)
    if args.fix_aspect_ratio and "fx" in fix and "fy" in fix and fix["fx"] != fix["fy"]:
        raise CliError(f"--fix-aspect-ratio holds fx = fy, but --fix holds fx={fix['fx']:g} and fy={fix['fy']:g}: "
                       "hold one of them, or drop --fix-aspect-ratio", EXIT_USAGE)
    if "alpha" in fix and not 0 <= fix["alpha"] <= 1:
        raise CliError(f"--fix alpha={fix['alpha']:g}: the double sphere's alpha is between 0 and 1", EXIT_USAGE)
    if "skew" in fix and args.estimate_skew:
        raise CliError("--fix skew holds the skew, --estimate-skew estimates it; give one of them", EXIT_USAGE)
    _not_a_folder(args.output, "-o")
    output = Path(args.output)
    if args.report is not None:
        _not_a_folder(args.report, "--report")
    try:
        fmt = _files.format_for_path(output)
    except _files.FormatError as exc:
        raise CliError(str(exc), EXIT_USAGE) from None
    if fmt in ("ros", "opencv") and args.model == "double_sphere":
        raise CliError(f"-o {output}: OpenCV and ROS files cannot hold the double_sphere model; write .json "
                       "(camcal), or use --model fisheye4 for an OpenCV fisheye / ROS equidistant file", EXIT_USAGE)
    if fmt == "ros" and args.model == "thin_prism12" and any(fix.get(k) != 0 for k in ("s1", "s2", "s3", "s4")):
        raise CliError(f"-o {output}: a ROS camera_info cannot hold the thin_prism12 model (its s1..s4); write "
                       ".json or OpenCV .yaml, or use --model rational8", EXIT_USAGE)
    report_path = Path(args.report) if args.report is not None else None
    if report_path is not None:
        if report_path.suffix.lower() not in (".html", ".htm"):
            raise CliError(f"--report {report_path}: the report is an HTML file; use a name ending in .html",
                           EXIT_USAGE)
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise CliError("--report needs matplotlib: pip install 'camcal[report]'", EXIT_USAGE) from None
    _check_outputs([output, report_path], args.force)
    files = find_images(args.paths, out.warn)
    _set_labels(files)

    api = _api()
    out.info(f"detecting a {args.pattern[0]}x{args.pattern[1]} chessboard in {_count(len(files), 'image')}")
    sizes = []
    results = _detect(api, out, files, args.pattern, args.allow_partial,
                      while_reading=lambda: _calibrate_imports(report=report_path is not None), sizes=sizes)
    _need(api, "calibrate")
    used, rejected, unreadable = _classify(api, files, results, args.allow_partial, args.pattern)
    for f, reason in rejected:
        if reason.startswith("unreadable"):
            out.warn(f"skipping {reason[len('unreadable: '):]}")
    if unreadable == len(files):
        first = rejected[0][1].removeprefix("unreadable: ")
        raise CliError(f"none of the {len(files)} images could be read (the first: {first})", EXIT_INPUT)
    used, odd = _one_size(used)
    rejected = _other_size_without_board(rejected, dict(zip(files, sizes)), used)
    used, again = _one_shot_each(used)
    for f, reason in odd + again:
        out.warn(f"skipping {_label(f)}: {reason}")
    warned = [(f, r) for f, r in rejected if r.startswith("unreadable")] + odd + again  # (said: "skipping ...")
    rejected += odd + again
    turned = _turned(used)  # (printed with the calibration's warnings)
    if again and len(used) < MIN_VIEWS:
        raise CliError(f"the board was found in {len(used) + len(again) + len(odd)} images, but {len(again)} of them "
                       f"{'is' if len(again) == 1 else 'are'} the same shot as another (the same corners), leaving "
                       f"{len(used)}; need at least "
                       f"{MIN_VIEWS} different views: add photos of the board at other positions and tilts")
    if odd and len(used) < MIN_VIEWS:
        w, h = used[0][1].image_size
        raise CliError(f"the board was found in {len(used)} photos of {w}x{h} and {len(odd)} of other sizes; need at "
                       f"least {MIN_VIEWS} of one size: calibrate one camera setting at a time", EXIT_INPUT)
    if len(used) < MIN_VIEWS:
        raise _too_few(len(used), len(files), args.pattern,
                       _seen_pattern(api, files, results, args.pattern, args.allow_partial),
                       sum(_partial(r, args.allow_partial) for r in results), unreadable)

    size = getattr(used[0][1], "image_size", None)
    if size is None:  # (a detector that does not give it: the first photo's)
        _need(api, "read_image")
        first = api.read_image(str(used[0][0]))
        size = (first.shape[1], first.shape[0])
    size = (int(size[0]), int(size[1]))

    import numpy as np

    from . import io
    from .judge import calibrate_and_judge, print_judgement  # model choice, outliers, uncertainty, guidance

    obj = [_object_points(d.ids, square) for _, d in used]
    img = [np.asarray(d.corners, dtype=float).reshape(-1, 2) for _, d in used]

    try:
        calib, kept = calibrate_and_judge(api, out, obj, img, size, args, fix, names=[_label(f) for f, _ in used],
                                          ids=[d.ids for _, d in used])
    except _fit_failures(api) as exc:
        held = {k: v for k, v in fix.items() if k in ("fx", "fy", "cx", "cy", "skew")}
        if not held:
            raise
        named = ",".join(f"{k}={v:g}" for k, v in held.items())
        raise type(exc)(f"{exc} (held --fix {named}: if these are far from this camera's, the fit fails; check "
                        "them, or calibrate without them)") from exc
    except (_exception(api, "InvalidInputError") or ()) as exc:
        if not str(exc).startswith("fix: "):
            raise
        # a held value no lens gives, known once the photos' size is: a usage error, as --fix's own checks
        raise CliError(f"--fix {str(exc).removeprefix('fix: ')}", EXIT_USAGE) from None
    used = [used[i] for i in kept]
    meta = dict(calib.meta or {})
    warnings = list(meta.get("warnings") or [])
    warnings += [f"{_label(f)}: {reason}" for f, reason in rejected] + ([turned] if turned else [])
    grids = _only_other_grids(used, args.pattern) if args.allow_partial else ""
    warnings = ([grids] if grids else []) + warnings  # first: the rest follows from it
    meta.update(pattern=list(args.pattern), square=square, unit=unit, files=[str(f) for f, _ in used],
                options={"model": args.model, "fix": fix, "estimate_skew": args.estimate_skew,
                         "fix_aspect_ratio": args.fix_aspect_ratio, "allow_partial": args.allow_partial},
                rejected=[{"file": str(f), "reason": reason} for f, reason in rejected], warnings=warnings)
    calib.meta = meta
    if args.camera_name is not None:
        meta["camera_name"] = args.camera_name
    _print_summary(out, calib, used, rejected, unit)
    print_judgement(out, calib, unit=unit)
    # after the outliers and uncertainty they may refer to; without the rejected photos that the table
    # (not printed under --quiet) or a "skipping" warning named
    _print_warnings(out, calib, warned if out.quiet else rejected)
    with out.warnings_shown():  # a skew OpenCV's functions ignore
        io.save(calib, output, force=args.force)
    out.written.append(str(output))
    kind = io.format_for_path(output)
    lengths = "" if kind == "ros" else f", lengths in {'inches' if unit == 'in' else unit}"  # (ROS holds none)
    out.info(f"wrote {output} ({_files.FORMAT_NAMES[kind]}{lengths})")
    _say_not_kept(out, calib, output)
    if report_path is not None:
        from ._display import read_thumbnails
        from .report import THUMB_SIDE, write_report

        photos = read_thumbnails([f for f, _ in used], THUMB_SIDE)  # (their colours: detected in luma)
        write_report(calib, report_path, images=photos, force=args.force,
                     sections=getattr(args, "report_sections", None))
        out.written.append(str(report_path))
        out.info(f"wrote {report_path}")
    return EXIT_OK


def _fit_failures(api) -> tuple:
    """The exception classes of a calibration that ran and failed."""
    return tuple(e for e in (_exception(api, "DegenerateError"), _exception(api, "NotConvergedError")) if e)


def _print_summary(out: Output, calib, used, rejected, unit: str) -> None:
    params = calib.parameters()
    names = ["fx", "fy", "cx", "cy", "skew"] + list(_dist_names(calib))
    rows = []
    for name in names:
        if name in calib.fixed:
            std = "fixed"
        elif name in calib.std:
            std = "± " + _fmt(calib.std[name], 3)
        else:
            std = "not estimated"  # as the report says: the skew by default, p1 p2 of radial3
        is_px = name in ("fx", "fy", "cx", "cy", "skew")
        value = f"{params[name]:.3f}" if is_px else _fmt(params[name], 6)
        rows.append([name, value, std, "px" if is_px else ""])
    out.info()
    out.table(f"camera model {calib.model}, image {calib.image_size[0]}x{calib.image_size[1]}",
              ["parameter", "value", "std (1 sigma)", ""], rows, "lrrl")
    out.info()
    n_corners = sum(len(p) for p in calib.image_points)
    out.info(f"RMS reprojection error {calib.rms:.4f} px over {n_corners} corners, sigma {calib.sigma:.4f} px "
             f"(noise per coordinate), {calib.iterations} iterations ({calib.stop_reason})")
    from .uncertainty import board_distances, format_distances

    distances = format_distances(board_distances(calib))
    rows = [[str(i + 1), _label(f), str(len(calib.image_points[i])), f"{calib.per_view_rms[i]:.4f}",
             distances[i]]
            for i, (f, d) in enumerate(used) if i < min(len(calib.per_view_rms), len(calib.image_points))]
    out.info()
    rejection = "corners after outlier rejection; " if (calib.meta or {}).get("outliers") is not None else ""
    out.table(f"{len(used)} views used ({rejection}distance: camera to the centre of the view's corners)",
              ["#", "file", "corners", "RMS px", f"distance {unit}"], rows, "rlrrr")
    if rejected:
        out.info()
        out.table(f"{_count(len(rejected), 'image')} rejected", ["file", "reason"],
                  [[_label(f), _without_path(reason, f)] for f, reason in rejected])


def _print_warnings(out: Output, calib, said) -> None:
    """The calibration's warnings, but those of the rejected images ``said``
    ((file, reason) pairs) already named."""
    for w in (calib.meta or {}).get("warnings", []):
        if not any(str(w).endswith(reason) for _, reason in said):
            out.warn(str(w))


def cmd_compare(args, out: Output) -> int:
    from .judge import cmd_compare as run

    return run(args, out)


def cmd_detect(args, out: Output) -> int:
    import numpy as np

    from . import io

    output = Path(args.output) if args.output else None
    if output is not None and output.suffix.lower() != ".json":
        raise CliError(f"-o {output}: detect writes the corners as JSON (camcal-corners); give a .json name",
                       EXIT_USAGE)
    draw = Path(args.draw) if args.draw else None
    files = find_images(args.paths, out.warn)
    _set_labels(files)
    drawn = []
    if draw is not None:
        if draw.exists() and not draw.is_dir():
            raise CliError(f"--draw {draw}: exists and is not a folder; give a folder for the drawings", EXIT_INPUT)
        drawn = [draw / f"{f.stem}.png" for f in files]
        _no_collisions(files, drawn)
        _not_the_input_folder(draw, files, "--draw", "drawings")
    _check_outputs([output], args.force)
    _check_outputs(drawn, args.force, in_new_dir=True)
    api = _api()
    _need(api, "detect_chessboard_files")
    results = _detect(api, out, files, args.pattern, args.allow_partial)
    used, rejected, unreadable = _classify(api, files, results, args.allow_partial, args.pattern)
    rows = []
    records = []
    misfit = _exception(api, "InvalidInputError") or ()
    other, whole = _other_grid(results, args.pattern), _any_complete(results)
    for f, r in zip(files, results):
        if _partial(r, args.allow_partial):
            rows.append([_label(f), "not used: " + _partial_reason(r, args.pattern, other, whole), str(len(r.corners))])
            records.append({"file": str(f), "found": False, "error": None, "partial": True})
            continue
        if r is None or isinstance(r, BaseException):
            status = "too small" if isinstance(r, misfit) else "unreadable" if r is not None else "no board"
            rows.append([_label(f), status, "0"])
            records.append({"file": str(f), "found": False, "error": str(r) if r is not None else None})
            continue
        rows.append([_label(f), "complete" if r.complete else "partial", str(len(r.corners))])
        records.append({"file": str(f), "found": True, "complete": bool(r.complete),
                        "corners": np.asarray(r.corners, dtype=float).tolist(),
                        "ids": np.asarray(r.ids).astype(int).tolist(),
                        "quality": np.asarray(getattr(r, "quality", np.zeros(len(r.corners))), dtype=float).tolist(),
                        "orientation": getattr(r, "orientation", 1)})
    for f, reason in rejected:
        if reason.startswith("unreadable"):
            out.warn(f"skipping {reason[len('unreadable: '):]}")
    out.table(f"{args.pattern[0]}x{args.pattern[1]} chessboard: found in {len(used)} of {len(files)} images",
              ["file", "board", "corners"], rows, "llr")
    seen = None if used else _seen_pattern(api, files, results, args.pattern, args.allow_partial)
    if seen is not None:
        out.warn(f"the photos show a board of {seen[0]}x{seen[1]} inner corners, not "
                 f"{args.pattern[0]}x{args.pattern[1]}: try --pattern {seen[0]}x{seen[1]}")
    grids = _only_other_grids(used, args.pattern) if args.allow_partial else ""
    if grids:
        out.warn(grids)
    turned = _turned(used)
    if turned:
        out.warn(turned)
    if output is not None:
        doc = {"format": "camcal-corners", "format_version": 1, "pattern": list(args.pattern), "images": records}
        import json

        io.atomic_write(output, (json.dumps(doc, indent=1) + "\n").encode(), force=args.force)
        out.written.append(str(output))
        out.info(f"wrote {output}")
    if draw is not None:
        # every board found, the ones not used too (marked with why: a partial board, a grid of another size)
        todo = [(f, r, target) for f, r, target in zip(files, results, drawn)
                if r is not None and not isinstance(r, BaseException)]
        if todo:
            _need(api, "read_image_native")
        from ._display import for_display

        made = _files.NewFolders()
        try:
            for f, r, target in todo:
                note = ("not used: " + _partial_reason(r, args.pattern, other, whole)) \
                    if _partial(r, args.allow_partial) else ""
                image = for_display(api.read_image_native(str(f)))
                made.make(draw)  # with the first drawing: a stopped run leaves no empty folder
                _draw_detection(image, r, target, force=args.force, note=note)
                out.written.append(str(target))
        except BaseException:
            made.remove_empty()
            raise
        unused = len(todo) - len(used)
        out.info(f"drew {_count(len(todo), 'image')} into {draw}/"
                 + (f" ({unused} with a board not used, marked so)" if unused else "") if todo
                 else f"drew nothing: no image shows a board ({draw}/ not created)")
    if unreadable == len(files):
        return EXIT_INPUT
    return EXIT_OK if used else EXIT_FAILURE


def _draw_detection(image, det, path, *, force: bool, note: str = "") -> None:
    """The image (8-bit gray or RGB) with its corners, rows joined in order,
    and ids, as PNG; ``note`` (why the board is not used) written across
    its top in red."""
    import io as _bytes

    import numpy as np
    from matplotlib.figure import Figure

    from . import io

    h, w = image.shape[:2]
    fig = Figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    ax.imshow(image, cmap="gray" if image.ndim == 2 else None, vmin=0, vmax=255, interpolation="nearest")
    corners = np.asarray(det.corners, dtype=float).reshape(-1, 2)
    ids = np.asarray(det.ids).astype(int).reshape(-1, 2)
    rows = np.unique(ids[:, 1])
    import matplotlib

    cmap = matplotlib.colormaps["turbo"]
    order = np.lexsort((ids[:, 0], ids[:, 1]))
    ax.plot(corners[order, 0], corners[order, 1], "-", color="white", lw=0.6, alpha=0.5)
    for k, row in enumerate(rows):
        sel = order[ids[order, 1] == row]
        col = cmap(k / max(1, len(rows) - 1))
        ax.plot(corners[sel, 0], corners[sel, 1], "-o", color=col, ms=4, lw=1.5, mfc="none", mew=1.5)
    size = max(5, min(9, w / 150))
    for (u, v), (i, j) in zip(corners, ids):
        ax.text(u + 3, v - 3, f"{i},{j}", color="yellow", fontsize=size, ha="left", va="bottom")
    if note:
        ax.text(0.01, 0.99, note, transform=ax.transAxes, color="white", fontsize=max(8, min(14, w / 80)),
                ha="left", va="top", bbox={"facecolor": "red", "alpha": 0.8, "edgecolor": "none"})
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    buf = _bytes.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    io.atomic_write(path, buf.getvalue(), force=force)


def cmd_undistort(args, out: Output) -> int:
    import numpy as np

    from . import io

    outdir = Path(args.output)
    if Path(args.calibration).suffix.lower() in IMAGE_SUFFIXES:  # the arguments swapped?
        raise CliError(f"{args.calibration} is an image, in the place of the calibration: the calibration comes "
                       "first (camcal undistort camera.json IMAGE... -o DIR)", EXIT_USAGE)
    if outdir.exists() and not outdir.is_dir():
        raise CliError(f"-o {outdir}: exists and is not a folder; give a folder for the undistorted images", EXIT_INPUT)
    files = find_images(args.images, out.warn, copies=False)  # a byte-identical copy gets its own output
    done = sorted({str(f.parent) for f in files if (f.parent / UNDISTORTED_CAMERA).is_file()})
    if done:  # an earlier undistort's output: its lens distortion is gone already
        out.warn(f"{' and '.join(done[:3])}{' and more' if len(done) > 3 else ''} "
                 f"hold{'s' if len(done) == 1 else ''} {UNDISTORTED_CAMERA}: "
                 f"{'its images are' if len(done) == 1 else 'their images are'} camcal undistort's output, already "
                 "without the lens distortion; undistorting them again distorts them the other way (give the "
                 "original photos)")
    targets = [outdir / f"{f.stem}.png" for f in files]
    _no_collisions(files, targets)
    _not_the_input_folder(outdir, files, "-o", "undistorted images")
    camera_file = outdir / UNDISTORTED_CAMERA
    if camera_file.resolve() == Path(args.calibration).resolve():
        raise CliError(f"-o {outdir}: {camera_file} is the calibration being applied, and the command writes the "
                       "undistorted images' camera there; choose another folder", EXIT_USAGE)
    _check_outputs(targets, args.force, in_new_dir=True)
    _check_outputs([camera_file], True, in_new_dir=True)  # may exist: checked against the new camera below
    with out.warnings_shown():
        calib = io.load(args.calibration, model=args.model)
    w, h = calib.image_size
    if w * h > UNDISTORT_MAX_PIXELS:
        raise CliError(f"{args.calibration}: its image size {w} x {h} is larger than the "
                       f"{UNDISTORT_MAX_PIXELS / 1e6:.0f} megapixels camcal undistorts: is the image size in the file "
                       "right?", EXIT_INPUT)
    api = _api()
    _need(api, "new_camera_matrix", "undistort_image", "read_image_native", "valid_roi")
    new_K, view = _undistorted_camera(api, calib, args)
    older = []  # images of the camera --force replaces (named once it is replaced)
    if camera_file.exists() and not _same_camera(io, camera_file, new_K, calib.image_size):
        if not args.force:
            raise _files.OutputExistsError(f"{camera_file} holds another camera (another calibration, --alpha or "
                                           "--fov); pass --force to replace it, or choose another -o")
        mine = {t.name for t in targets}
        older = sorted(p.name for p in outdir.iterdir() if p.suffix.lower() == ".png" and p.name not in mine)
    beyond = _border_beyond_model(api, calib)
    kept = (calib.meta or {}).get("ros_projection")  # a ROS file's own view
    if kept is not None and (calib.meta or {}).get("ros_rectification") is None and args.alpha is None and \
            getattr(args, "fov", None) is None:  # (the default view, not one asked for)
        P = np.asarray(kept, dtype=float)
        if io.view_gap_px(new_K, P, calib.image_size) > VIEW_GAP_PX:
            out.warn(f"{Path(args.calibration).name}'s projection_matrix (fx {P[0, 0]:.6g}, fy {P[1, 1]:.6g}, cx "
                     f"{P[0, 2]:.6g}, cy {P[1, 2]:.6g}) is another view than this one ({view}): ROS's image_proc "
                     "rectifies to that one")
    if getattr(args, "fov", None) is not None:
        zoom = float(new_K[0, 0]) / float(calib.K[0, 0])
        if args.fov <= 2 * math.pi and zoom > 10:  # a field of view in radians?
            out.warn(f"--fov {args.fov:g} is in degrees: a {args.fov:g} degree view is {zoom:.0f} times the "
                     f"calibration's focal length (fx {new_K[0, 0]:.0f} px); {args.fov:g} radians would be --fov "
                     f"{math.degrees(args.fov):.4g}")
        for warning in _fov_view_warnings(api, calib, new_K, args.fov):
            out.warn(warning)
    if beyond > 0 and getattr(args, "fov", None) is None:
        out.warn(f"the lens model stops being valid inside the image ({100 * beyond:.0f} % of the image border "
                 f"lies beyond it: its distortion folds back there), so the undistorted view is cut to the region "
                 f"it describes (fx {new_K[0, 0]:.1f} px against the calibration's {calib.K[0, 0]:.1f}); corners "
                 "that reach the image corners when calibrating"
                 + ("" if calib.model in FISHEYE_MODELS else ", or a fisheye model,") + " avoid this")
    # The undistorted images' camera: a pinhole without distortion (checked
    # before any image is written, as save will check it).
    pinhole = io._bare_calibration(args.calibration, model="none", image_size=tuple(calib.image_size),
                                   K=np.asarray(new_K, dtype=float), dist=np.zeros(0))
    pinhole.stop_reason = f"{UNDISTORTED_PREFIX} {Path(args.calibration).name} ({view})"
    try:
        roi = api.valid_roi(calib.K, calib.dist, calib.image_size, model=calib.model, new_K=new_K)
        pinhole.meta["valid_roi"] = list(roi)  # (x, y, width, height): the crop without black borders
    except _exception(api, "DegenerateError") or () as exc:  # (a --fov view of a lens with no valid box)
        roi = None
        out.warn(f"no rectangle of the undistorted view is known to be free of black border: {exc}")
    io._checked(pinhole, camera_file, writing=True)
    written, failed, turned = 0, 0, []
    from .undistort import _read_native_oriented

    unreadable = tuple(e for e in (_exception(api, "ImageError"), OSError) if e is not None)
    made = _files.NewFolders()
    try:
        with out.progress("undistorting", len(files)) as advance:
            for f, target in zip(files, targets):
                try:
                    image, orientation = _read_native_oriented(f)  # its own channels and depth, kept in the output
                except unreadable as exc:  # skip the file, say which
                    out.warn(f"skipping {exc}")
                    failed += 1
                    advance()
                    continue
                if (image.shape[1], image.shape[0]) != tuple(calib.image_size):
                    out.warn(f"skipping {f}: {image.shape[1]}x{image.shape[0]} image, the calibration is for "
                             f"{calib.image_size[0]}x{calib.image_size[1]}")
                    failed += 1
                    advance()
                    continue
                result = api.undistort_image(image, calib.K, calib.dist, model=calib.model, new_K=new_K)
                made.make(outdir)  # with the first image: a failed or stopped run leaves no empty folder
                io.write_png(target, result, force=args.force)
                out.written.append(str(target))
                written += 1
                if written == 1:  # the images' camera beside the first (an interrupted run leaves both)
                    io.save(pinhole, camera_file, force=True)  # absent, the same camera, or --force (checked above)
                    out.written.append(str(camera_file))
                if orientation != 1:
                    turned.append(f.name)
                advance()
    except BaseException:
        made.remove_empty()
        raise
    if turned:
        more = f" and {len(turned) - 1} more" if len(turned) > 1 else ""
        out.warn(f"{turned[0]}{more} {'are' if more else 'is'} marked by EXIF to be shown turned; the undistorted "
                 "PNGs hold the pixels as stored (as the calibration does), without that mark, so viewers show "
                 "them unturned")
    if written == 0:
        raise CliError(f"none of the {len(files)} images could be undistorted (see the warnings above)", EXIT_INPUT)
    out.info(f"wrote {_count(written, 'undistorted image')} to {outdir}/ ({view})")
    if older:
        out.warn(f"{outdir}/ holds {_count(len(older), 'image')} undistorted before ({', '.join(older[:3])}"
                 f"{' ...' if len(older) > 3 else ''}) with the camera {camera_file.name} held until now: "
                 "they no longer match it; undistort them again, or use another folder for this camera")
    skew = f", skew {new_K[0, 1]:.6f}" if new_K[0, 1] != 0 else ""
    out.info(f"new camera matrix (in {camera_file.name}): fx {new_K[0, 0]:.6f}, fy {new_K[1, 1]:.6f}, "
             f"cx {new_K[0, 2]:.6f}, cy {new_K[1, 2]:.6f}{skew} px")
    x, y, rw, rh = roi if roi is not None else (0, 0) + tuple(calib.image_size)
    if (rw, rh) != tuple(calib.image_size):
        out.info(f"the undistorted images have no black border in x {x}..{x + rw - 1}, y {y}..{y + rh - 1} "
                 f"(valid_roi in {camera_file.name}: x {x}, y {y}, width {rw}, height {rh})"
                 if rw and rh else "no rectangle of the undistorted view is free of black border")
    return EXIT_OK


def _same_camera(io, path: Path, K, image_size) -> bool:
    """Whether the undistorted-camera file at ``path`` holds this camera
    (so that more images can be undistorted into the same folder)."""
    import numpy as np

    try:
        old = io.load(path)
    except Exception:  # not a calibration: a different file, not to overwrite
        return False
    return (old.model == "none" and tuple(old.image_size) == tuple(image_size)
            and np.allclose(old.K, K, rtol=1e-12, atol=0.0))


def _no_collisions(files, targets) -> None:
    """Refuse inputs whose outputs (undistorted images, drawings) would have
    the same name (exit 2)."""
    seen = {}
    for f, t in zip(files, targets):
        if t in seen:
            raise CliError(f"{seen[t]} and {f} share the file name stem {t.stem!r}; their outputs ({t.name}) "
                           "would collide: run them separately or rename one", EXIT_USAGE)
        seen[t] = f


def _not_the_input_folder(folder: Path, files, option: str, what: str) -> None:
    """Refuse to write outputs into a folder that holds input images, even
    with --force (exit 2): they would replace PNG photos of the same name,
    or sit among the photos for the next run over the folder to read."""
    where = {Path(folder).resolve(), Path(os.path.abspath(folder))}
    # (a photo's folder as named, or where its link points)
    inside = [f for f in files if {Path(f).resolve().parent, Path(os.path.abspath(f)).parent} & where]
    if inside:
        raise CliError(f"{option} {folder}: the folder of the input images ({Path(inside[0]).name}"
                       f"{f' and {len(inside) - 1} more' if len(inside) > 1 else ''}); the {what} would replace or "
                       "mix with the photos (and a later run over the folder would read them): choose another "
                       "folder", EXIT_USAGE)


def _border_beyond_model(api, calib) -> float:
    """:func:`camcal.undistort.border_beyond_model`, where the API has it."""
    if not hasattr(api, "unproject_points"):
        return 0.0
    from .undistort import border_beyond_model

    return border_beyond_model(calib)


#: The share of black in a --fov view that is said.
FOV_BLACK_SHARE = 0.01


def _fov_view_warnings(api, calib, new_K, fov: float) -> list[str]:
    """What of a --fov view is black, where more than :data:`FOV_BLACK_SHARE`
    is: pixels whose ray the lens model does not describe (beyond the fold
    of a pinhole polynomial, outside a fisheye's field) and pixels beyond
    the photos' edge; with the largest --fov that has neither (the centred
    view scaled down to the nearest black pixel: exact where the good region
    is star-shaped about the centre, as a lens's is)."""
    import numpy as np

    if not hasattr(api, "undistort_map"):
        return []
    w, h = calib.image_size
    u, v = api.undistort_map(calib.K, calib.dist, calib.image_size, model=calib.model, new_K=new_K,
                             invalid=np.nan)
    none = np.isnan(u)
    outside = ~none & ((u < -0.5) | (u > w - 0.5) | (v < -0.5) | (v > h - 0.5))
    black = none | outside
    if black.mean() <= FOV_BLACK_SHARE:
        return []
    rows, cols = np.nonzero(black)
    cx, cy = float(new_K[0, 2]), float(new_K[1, 2])
    reach = np.maximum(np.abs(cols - cx) / (w / 2), np.abs(rows - cy) / (h / 2)).min()  # nearest black, box units
    inside = math.degrees(2 * math.atan(max(reach - 1.0 / w, 0.0) * math.tan(math.radians(fov) / 2)))

    def share(x):
        return "under 1" if x < 0.005 else f"{100 * x:.0f}"

    parts = []
    if none.mean() > 0:
        parts.append(f"{share(none.mean())} % where the lens model describes no ray (its distortion folds back "
                     "there, or the rays lie outside its field)")
    if outside.mean() > 0:
        parts.append(f"{share(outside.mean())} % beyond the photos' edge")
    fisheye = "" if calib.model in FISHEYE_MODELS or not none.any() else \
        " (a fisheye model describes the rays past a polynomial's fold)"
    return [f"this {fov:g} degree view is {share(black.mean())} % black: {' and '.join(parts)}; --fov "
            f"{math.floor(inside * 10) / 10:g} or less keeps it inside the photos{fisheye}"]


def _undistorted_camera(api, calib, args):
    """The pinhole camera of the undistorted images and a description:
    ``--fov`` (a centred pinhole of that horizontal field of view) or
    ``--alpha`` (default 0)."""
    import numpy as np

    fov = getattr(args, "fov", None)
    if fov is not None:
        _need(api, "rectify_camera_matrix")
        invalid = _exception(api, "InvalidInputError") or ()
        try:
            new_K = api.rectify_camera_matrix(calib.K, calib.dist, calib.image_size, fov, model=calib.model)
        except invalid as exc:
            raise CliError(str(exc).replace('fov_deg', '--fov'), EXIT_USAGE) from None
        return np.asarray(new_K, dtype=float), f"pinhole view, {fov:g} degrees horizontal field of view"
    alpha = 0.0 if args.alpha is None else args.alpha
    degenerate = _exception(api, "DegenerateError")
    try:
        new_K = api.new_camera_matrix(calib.K, calib.dist, calib.image_size, alpha, model=calib.model)
    except Exception as exc:
        if calib.model not in FISHEYE_MODELS or degenerate is None or not isinstance(exc, degenerate):
            raise
        raise CliError(f"--alpha {alpha:g}: {exc}", EXIT_USAGE) from None  # the message says to use --fov
    return np.asarray(new_K, dtype=float), f"alpha {alpha:g}"


def _camera_name(text: str) -> str:
    if not re.fullmatch(r"[A-Za-z0-9_]+", text):  # camera_info_manager's rule (it refuses other names)
        raise argparse.ArgumentTypeError(f"{text!r}: a ROS camera name holds letters, digits and '_' only "
                                         "(camera_info_manager's rule), e.g. the driver's camera name")
    return text


def _fov(text: str) -> float:
    try:
        fov = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--fov {text!r} is not a number of degrees") from None
    if not 0.0 < fov < 180.0:
        raise argparse.ArgumentTypeError(f"--fov {text}: a pinhole view's field of view is between 0 and 180 "
                                         "degrees (exclusive)")
    return fov


#: The largest image `undistort` maps (the Rust crate's limit).
UNDISTORT_MAX_PIXELS = 1 << 27


def _path_text(text: str) -> str:
    """An output path option's value; an empty one is a usage error (``Path("")``
    is the current folder, and ``--report ""`` would write no report)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("is empty: give a file or folder name")
    return text


def cmd_board(args, out: Output) -> int:
    square, unit = args.square
    output = Path(args.output)
    if output.suffix.lower() not in (".pdf", ".svg", ".png"):
        raise CliError(f"-o {output}: use a name ending in .pdf, .svg or .png", EXIT_USAGE)
    _check_outputs([output], args.force)
    from . import board

    png = output.suffix.lower() == ".png"
    if args.dpi is not None and not png:
        out.warn(f"--dpi applies to PNG output; {output.suffix.lower()[1:].upper()} is drawn in vectors at any "
                 "resolution")
    dpi = 300.0 if args.dpi is None else args.dpi
    try:
        # (the length as given: the label states it in its unit)
        board.write_board(output, args.pattern, f"{square:.17g}{unit}", page=args.page, dpi=dpi)
    except ValueError as exc:
        raise CliError(_in_flags(str(exc)), EXIT_USAGE) from exc
    c, r = args.pattern
    ruler = board._square_as_given(f"{square:.17g}{unit}", max(c, r) - 1)  # (as the label gives it)
    out.info(f"wrote {output}: {c}x{r} inner corners ({c + 1}x{r + 1} squares) of {square:g} {unit} on "
             f"{args.page}; print at 100 % scale and check with a ruler: {ruler} from the first to the last inner "
             "corner along the long side")
    mm = square * UNITS_MM[unit]
    if png and mm / 25.4 * dpi < MIN_SQUARE_PIXELS:
        need, most = math.ceil(MIN_SQUARE_PIXELS * 25.4 / mm), board.max_png_dpi(args.page)
        fix = (f"use --dpi {need} or more, or PDF/SVG output" if need <= most else
               f"no --dpi gives squares of {MIN_SQUARE_PIXELS} pixels on this page (at most {most} dpi): use PDF/SVG "
               "output")
        out.warn(f"a square is {mm / 25.4 * dpi:.3g} pixels at --dpi {dpi:g}: its edges print as steps, which "
                 f"move the corners; {fix}")
    if mm < MIN_PRINTED_SQUARE_MM:
        out.warn(f"squares of {mm:g} mm are small for a printed target: toner spread and paper texture are a "
                 f"larger part of them, and the camera must be close; {MIN_PRINTED_SQUARE_MM:g} mm or more is safer")
    if (c + r) % 2 == 0:
        turns = "90 or 180 degrees" if c == r else "180 degrees"
        out.warn(f"a {c}x{r} board looks the same turned by {turns}, so its corners cannot be numbered the same "
                 "way in every photo: harmless for one camera's intrinsics (each view's pose absorbs it), not for "
                 f"board poses compared across photos or cameras; {c}x{r - 1 if r > 2 else r + 1} inner corners "
                 "would be unambiguous")
    return EXIT_OK


def _in_flags(message: str) -> str:
    """A camcal.board message in the command's words (its keyword
    arguments as the options that set them)."""
    message = re.sub(r"\bsquare_mm=([^\s:]+)", r"--square \1 mm", message)
    message = re.sub(r"\bsquare_mm\b", "--square", message)
    message = message.replace(", a larger page, ", ", ")  # the command has only A4 and letter
    return re.sub(r"\b(dpi|page)=", r"--\1 ", message)


def _convert_input(io, args, out: Output):
    """``convert``'s IN, read as ``--model`` says, named as ``--camera-name``."""
    with out.warnings_shown():
        calib = io.load(args.input, model=args.model)
    if args.camera_name is not None:
        calib.meta["camera_name"] = args.camera_name
    return calib


def cmd_convert(args, out: Output) -> int:
    from . import io

    if args.output == "-":  # the text on stdout, for a pipe: nothing else is printed there
        fmt = args.format or "camcal"
        projection = io.load(args.projection).K if getattr(args, "projection", None) is not None else None
        calib = _convert_input(io, args, out)
        try:
            with out.warnings_shown():
                text = io.dumps(calib, fmt, projection=projection)
        except io.FormatError as exc:
            raise CliError(str(exc), EXIT_USAGE) from None
        sys.stdout.write(text)
        sys.stdout.flush()
        return EXIT_OK
    _not_a_folder(args.output, "OUT")
    src, dst = Path(args.input), Path(args.output)
    try:
        fmt = io.format_for_path(dst, args.format)
    except io.FormatError as exc:
        raise CliError(str(exc), EXIT_USAGE) from None
    suffix = dst.suffix.lower()
    says = "json" if suffix == ".json" else "yaml" if suffix in (".yaml", ".yml") else None
    json_name = says == "json"
    if args.format and says and json_name != (fmt == "camcal"):  # YAML in a .json, JSON in a .yaml
        out.warn(f"--format {args.format} writes {'YAML' if json_name else 'JSON'} into {dst.name}, whose name says "
                 f"{'JSON' if json_name else 'YAML'}: tools that go by the name will misread it; name it "
                 f"{dst.stem}{'.yaml' if json_name else '.json'}")
    projection = None
    if getattr(args, "projection", None) is not None:
        if io.format_for_path(dst, args.format) != "ros":
            raise CliError(f"--projection is for a ROS output (a .yaml name with the word 'ros', or --format ros), "
                           f"not {dst}", EXIT_USAGE)
        camera = io.load(args.projection)
        projection = camera.K
    calib = _convert_input(io, args, out)  # unreadable: exit 3, before an existing output's exit 4
    _check_outputs([dst], args.force)
    if projection is not None and tuple(camera.image_size) != tuple(calib.image_size):
        raise CliError(f"--projection {args.projection}: its images are {camera.image_size[0]}x"
                       f"{camera.image_size[1]}, {src}'s are {calib.image_size[0]}x{calib.image_size[1]}",
                       EXIT_USAGE)
    try:
        with out.warnings_shown():
            io.save(calib, dst, force=args.force, format=args.format, projection=projection)
    except io.FormatError as exc:  # the output's format cannot hold this model: choose another (as calibrate -o)
        raise CliError(str(exc), EXIT_USAGE) from None
    out.info(f"wrote {dst} ({_files.FORMAT_NAMES[fmt]})")
    try:  # the file is written: a comparison that fails only goes unsaid
        lost = io.not_kept(calib, fmt, projection=projection)
    except io.FormatError:
        lost = []
    if lost:
        out.info(f"  {dst.name} does not hold {', '.join(lost)} ({src.name} does)")
    if fmt == "camcal" and not calib.std:  # (a JSON that could hold them: say why it does not)
        out.info(f"  {src.name} holds no standard deviations or covariance, so {dst.name} has none either (the "
                 "JSON of camcal calibrate has them)")
    return EXIT_OK


def _say_not_kept(out: Output, calib, output) -> None:
    """What an OpenCV or ROS output of ``calibrate`` leaves out of the
    calibration (``compare`` and the uncertainty need it), and where it is
    kept."""
    from . import io

    try:  # the file is written: a comparison that fails only goes unsaid
        fmt = io.format_for_path(output)
        lost = io.not_kept(calib, fmt)
    except (io.FormatError, ValueError):
        return
    if lost:
        out.info(f"  {Path(output).name} does not hold {', '.join(lost)}: a camcal .json (-o "
                 f"{Path(output).with_suffix('.json').name}) keeps everything, and camcal convert writes this "
                 "format from it")


def cmd_demo(args, out: Output) -> int:
    outdir = Path(args.output)
    if outdir.exists() and not outdir.is_dir():
        raise CliError(f"-o {outdir}: exists and is not a folder; the demo writes a folder of files", EXIT_INPUT)
    earlier = outdir.exists() and any(outdir.iterdir())
    if earlier and not args.force:
        raise _files.OutputExistsError(f"{outdir} exists and is not empty; pass --force to write into it")
    if (outdir / "images").exists() and not (outdir / "images").is_dir():
        raise CliError(f"-o {outdir}: {outdir / 'images'} is a file; the demo writes its images into a folder "
                       "of that name (remove the file, or give another folder)", EXIT_INPUT)
    _files.check_directory(outdir)
    try:
        demo = importlib.import_module(f"{__package__ or 'camcal'}.demo")
    except ModuleNotFoundError:
        raise CliError("the demo is not available in this camcal build (no camcal.demo module)") from None
    written = []
    try:
        result = demo.run(outdir, force=args.force, quiet=out.quiet, written=written,
                          debug=getattr(args, "debug", False))
    finally:  # (a stopped run's message names the complete files)
        out.written[:0] = written
    code = int(result) if isinstance(result, int) and not isinstance(result, bool) else EXIT_OK
    if code in EXIT_STOPPED:
        # the calibration was stopped and has said so, naming what it wrote; the signal is handled, not
        # reported a second time
        _files.clear_terminated()
        left = "some of them an earlier run's" if earlier else "but not all there"
        out.error(f"the demo was stopped before it finished: the files in {outdir}/ are complete, {left} (run "
                  "camcal demo --force to write them all again)")
        return code
    if code == EXIT_OK:
        out.info(f"demo written to {outdir}/")
    return code


# --------------------------------------------------------------------------
# parser and main
# --------------------------------------------------------------------------

def _terminal_columns() -> int:
    """The terminal's width as ``shutil.get_terminal_size`` gives it
    (``COLUMNS``, else the terminal of stdout, else 80), without importing
    shutil (and its bz2, lzma: milliseconds before the detection starts)."""
    try:
        columns = int(os.environ.get("COLUMNS", "0"))
    except ValueError:
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns
        except (AttributeError, ValueError, OSError):
            columns = 0
    return columns if columns > 0 else 80


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """argparse's help layout, the width found without shutil."""

    def __init__(self, prog, indent_increment=2, max_help_position=24, width=None):
        super().__init__(prog, indent_increment, max_help_position,
                         width=_terminal_columns() - 2 if width is None else width)


class _Version(argparse.Action):
    """``--version``: the extension's version (loaded only when asked)."""

    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        from . import __version__

        print(f"camcal {__version__}")
        parser.exit()


class _Once(argparse._StoreAction):  # noqa: SLF001  (argparse's own "store", which keeps the last value)
    """An option's value, given once: a second ``-o`` would drop the first
    output without a word."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given", {})
        shown = f"{option_string} {_as_typed(values)}"
        if self.dest in given:
            raise argparse.ArgumentError(self, f"given twice ({given[self.dest]}, then {shown}): give it once")
        given[self.dest] = shown
        super().__call__(parser, namespace, values, option_string)


def _as_typed(value) -> str:
    """An option's value as a user would type it: 9x6, 25mm, 0.5."""
    if isinstance(value, tuple) and len(value) == 2 and all(isinstance(v, int) for v in value):
        return f"{value[0]}x{value[1]}"  # --pattern
    if isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], str):
        return f"{value[0]:g}{value[1]}"  # --square
    return f"{value:g}" if isinstance(value, float) else str(value)


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error on one line like every other error
    (``camcal: error: ...``, exit 2) and a pointer to the help; an option
    given twice is a usage error too (:class:`_Once`)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.register("action", None, _Once)
        self.register("action", "store", _Once)

    def error(self, message):
        command = self.prog.split(" ", 1)[1] + ": " if " " in self.prog else ""
        m = re.fullmatch(r"argument (--[\w-]+)(?:/\S+)?: expected one argument", message)
        if m:  # argparse reads a value that starts with '-' as an option
            message += f"; a value that starts with '-' needs '=': {m.group(1)}=VALUE"
        if message.endswith("required: COMMAND"):  # bare `camcal`: say what the commands are
            sub = next(a for a in self._actions if isinstance(a, argparse._SubParsersAction))  # noqa: SLF001
            message += f", one of {', '.join(sub.choices)}"
        self.exit(EXIT_USAGE, f"camcal: error: {command}{message} (see {self.prog} --help)\n")


def _subparser(parser, command):
    """The parser of subcommand ``command`` (``parser`` itself if none)."""
    for action in parser._actions:  # noqa: SLF001 - argparse keeps subparsers only there
        if isinstance(action, argparse._SubParsersAction) and command in action.choices:  # noqa: SLF001
            return action.choices[command]
    return parser


#: The commands, in the order of ``camcal --help``.
COMMANDS = ("calibrate", "compare", "detect", "undistort", "board", "convert", "demo")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argparse parser of the ``camcal`` command; with ``only`` (a
    command name), with that command alone: what :func:`main` parses a
    command line with (building every command's arguments takes some 10 ms,
    before the photos are read)."""

    def want(command: str) -> bool:
        return only is None or command == only

    def read_as(p, what: str) -> None:
        p.add_argument("--model", choices=list(MODEL_PARAMETERS), default=None,
                       help=f"the camera model of {what}'s coefficients where the file does not say: fisheye4 for the "
                            "4 of cv2.fisheye.calibrate (otherwise read as OpenCV's pinhole k1 k2 p1 p2, with a "
                            "warning); a model the file contradicts is an error")

    def camera_name(p, default: str) -> None:
        p.add_argument("--camera-name", type=_camera_name, metavar="NAME", default=None,
                       help=f"the camera's name in a ROS file (camera_name: the driver's camera_info_manager "
                            f"checks it), kept in the JSON (default: {default})")

    def last(p, func, *, force: bool = True) -> None:
        """The options every command has, after its own (the usage line
        reads as docs/cli.md's), and the function that runs it."""
        if force:
            p.add_argument("--force", action="store_true", help="overwrite existing outputs")
        p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                       help="print only warnings and errors")
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the traceback of an error")
        p.set_defaults(func=func)

    board_args = _Parser(add_help=False, formatter_class=_Formatter)
    board_args.add_argument("--pattern", required=True, type=parse_pattern, metavar="COLSxROWS",
                            help="inner corners of the chessboard, e.g. 9x6 for a 10x7-square board")

    parser = _Parser(
        prog="camcal", formatter_class=_Formatter, epilog=EPILOG,
        description="Camera calibration from photos of a chessboard (Zhang's method).")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    parser.add_argument("-q", "--quiet", action="store_true", help="print only warnings and errors")
    parser.add_argument("--version", action=_Version, help="print camcal's version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    models = list(MODEL_PARAMETERS)
    if want("calibrate"):
        p = sub.add_parser("calibrate", parents=[board_args], formatter_class=_Formatter, epilog=EPILOG,
                           help="calibrate a camera from chessboard photos",
                           description="Detect the chessboard in every image, calibrate, print the result and write "
                                       "the camera model (and an HTML report).")
        p.add_argument("paths", nargs="+", metavar="PATH", help="image files or folders (jpg, png, tif, bmp)")
        p.add_argument("--square", required=True, type=parse_square, metavar="SIZE",
                       help="side of one square with its unit: 25mm, 2.5cm, 0.025m, 1in")
        p.add_argument("--model", default="brown5", choices=models + ["auto"],
                       help="distortion model (default: brown5); for fisheye lenses fisheye4 (Kannala-Brandt, "
                            "OpenCV's cv::fisheye) or double_sphere (fields of view beyond 180 degrees); auto: "
                            "fit them all and choose by cross-validation and residual structure, not by RMS")
        p.add_argument("--fix", type=parse_fix, action="append", metavar="NAME=VALUE,...",
                       help="hold parameters at values, e.g. k3=0,p1=0,p2=0 (repeatable)")
        p.add_argument("--estimate-skew", action="store_true", help="estimate the skew (default: skew = 0)")
        p.add_argument("--fix-aspect-ratio", action="store_true", help="hold fx = fy (square pixels)")
        p.add_argument("--allow-partial", action="store_true", help="use boards that are only partly visible")
        p.add_argument("-o", "--output", default="camera.json", type=_path_text, metavar="FILE",
                       help="camera model: .json (camcal), .yaml (OpenCV), cam_ros.yaml (ROS: 'ros' a word of the "
                            "name); "
                            "default camera.json")
        p.add_argument("--report", type=_path_text, metavar="FILE.html", help="also write an HTML report")
        p.add_argument("--keep-outliers", action="store_true",
                       help="keep every corner (default: remove corners far outside the noise, and views with more "
                            "than a quarter of their corners outside it, then re-solve)")
        p.add_argument("--cross-validate", action="store_true",
                       help="also calibrate two interleaved halves of the views and compare them against their noise")
        camera_name(p, "camera")
        last(p, cmd_calibrate)

    if want("compare"):
        p = sub.add_parser("compare", formatter_class=_Formatter, epilog=EPILOG,
                           help="compare two calibrations of one camera",
                           description="Projection difference of two calibrations (after fitting a common rotation) "
                                       "against the difference their uncertainties explain.")
        p.add_argument("first", metavar="A", help="calibration file (.json keeps what the uncertainty needs)")
        p.add_argument("second", metavar="B", help="calibration file")
        last(p, cmd_compare, force=False)

    if want("detect"):
        p = sub.add_parser("detect", parents=[board_args], formatter_class=_Formatter, epilog=EPILOG,
                           help="detect chessboard corners", description="Detect the chessboard in every image.")
        p.add_argument("paths", nargs="+", metavar="PATH", help="image files or folders")
        p.add_argument("--allow-partial", action="store_true", help="report boards that are only partly visible")
        p.add_argument("-o", "--output", type=_path_text, metavar="FILE.json", help="write the corners as JSON")
        p.add_argument("--draw", type=_path_text, metavar="DIR",
                       help="write each image as PNG with its corners and ids drawn")
        last(p, cmd_detect)

    if want("undistort"):
        p = sub.add_parser("undistort", formatter_class=_Formatter, epilog=EPILOG,
                           help="undistort images with a calibration",
                           description="Remove lens distortion; writes one PNG per image into DIR.")
        p.add_argument("calibration", metavar="CAMERA", help="calibration file (.json or .yaml)")
        p.add_argument("images", nargs="+", metavar="IMAGE", help="image files or folders")
        p.add_argument("-o", "--output", required=True, type=_path_text, metavar="DIR", help="output folder")
        view = p.add_mutually_exclusive_group()
        view.add_argument("--alpha", type=_alpha, default=None,
                          help="0: keep only valid pixels (crop, the default), 1: keep all source pixels (black "
                               "borders)")
        view.add_argument("--fov", type=_fov, metavar="DEG",
                          help="a centred pinhole view of this horizontal field of view in degrees, "
                               "f = (w/2)/tan(fov/2) "
                               "(for fisheye lenses, where --alpha 1 would need an infinite view)")
        read_as(p, "CAMERA")
        last(p, cmd_undistort)

    if want("board"):
        p = sub.add_parser("board", parents=[board_args], formatter_class=_Formatter, epilog=EPILOG,
                           help="write a printable chessboard",
                           description="Write a chessboard to print (PDF, SVG, PNG).")
        p.add_argument("--square", required=True, type=parse_square, metavar="SIZE", help="side of one square: 25mm")
        p.add_argument("--page", default="A4", choices=["A4", "letter"], help="paper size (default: A4; any case)",
                       type=lambda s: {"a4": "A4", "letter": "letter"}.get(s.strip().lower(), s))
        p.add_argument("--dpi", type=float, default=None, help="resolution of PNG output (default: 300)")
        p.add_argument("-o", "--output", required=True, type=_path_text, metavar="FILE",
                       help="board.pdf, board.svg or board.png")
        last(p, cmd_board)

    if want("convert"):
        p = sub.add_parser("convert", formatter_class=_Formatter, epilog=EPILOG,
                           help="convert a calibration between formats",
                           description="Read camcal JSON, OpenCV YAML (or cv2.FileStorage XML/JSON) or ROS YAML; "
                                       "write the format of OUT's name.")
        p.add_argument("input", metavar="IN", help="the calibration to read (its format is found from its content)")
        p.add_argument("output", type=_path_text, metavar="OUT",
                       help=".json camcal, .yaml OpenCV, cam_ros.yaml ROS ('ros' a word of the name); - for "
                            "stdout (camcal JSON unless --format)")
        p.add_argument("--format", choices=_files.FORMATS, help="output format (default: from OUT's name)")
        p.add_argument("--projection", metavar="CAMERA", default=None,
                       help="ROS output: take projection_matrix from this calibration file's K, e.g. the "
                            "undistorted_camera.json of camcal undistort (default: a ROS IN's own, else the alpha 0 "
                            "view, camcal undistort's default)")
        read_as(p, "IN")
        camera_name(p, "IN's, or camera")
        last(p, cmd_convert)

    if want("demo"):
        p = sub.add_parser("demo", formatter_class=_Formatter, epilog=EPILOG,
                           help="render a synthetic dataset and calibrate it",
                           description="Render synthetic chessboard images with a known camera, calibrate them and "
                                       "write the results and a report.")
        p.add_argument("-o", "--output", default="camcal-demo", type=_path_text, metavar="DIR",
                       help="output folder (default: camcal-demo)")
        last(p, cmd_demo)
    return parser


def _exit_code_of(exc: BaseException, api) -> int | None:
    if isinstance(exc, CliError):
        return exc.code
    if isinstance(exc, _files.OutputNotWritableError):
        return EXIT_INPUT
    if isinstance(exc, FileExistsError):
        return EXIT_EXISTS
    if isinstance(exc, (FileNotFoundError, IsADirectoryError, NotADirectoryError, _files.FormatError)):
        return EXIT_INPUT
    image_error = _exception(api, "ImageError")
    if image_error is not None and isinstance(exc, image_error):
        return EXIT_INPUT
    base = _exception(api, "CamcalError")
    if base is not None and isinstance(exc, base):
        return EXIT_FAILURE
    if isinstance(exc, OSError):  # a file the command read or wrote (permission, disk full, I/O error)
        return EXIT_INPUT
    return None


_Terminated = _files.Terminated
_terminate = _files.terminate


def _quiet_unraisable(hook):
    """``sys.unraisablehook`` that drops the :class:`_Terminated` a signal
    raised inside a callback Python cannot raise from (a weakref callback
    in matplotlib): the command stops at its next write or its end."""
    def quiet(unraisable):
        stop = isinstance(unraisable.exc_value, _Terminated) or (
            isinstance(unraisable.exc_value, KeyboardInterrupt) and _files.terminated_by() is not None)
        if not stop:
            hook(unraisable)
    return quiet


class _PipeSafe:
    """A text stream whose reader may go away (``camcal ... | head``): from
    then on its writes are dropped and the command's work goes on (the
    files it writes matter more than the lines nobody reads)."""

    def __init__(self, stream):
        self._stream = stream
        self._gone = False

    def write(self, text):
        if not self._gone:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._drop()
        return len(text)

    def flush(self):
        if not self._gone:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._drop()

    def _drop(self):
        self._gone = True
        # Point the descriptor at /dev/null: buffered text then flushes
        # there instead of failing again at exit.
        with contextlib.suppress(OSError, ValueError, AttributeError, _io.UnsupportedOperation):
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._stream.fileno())
            os.close(null)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def main(argv=None, *, report_sections=None) -> int:
    """Run the ``camcal`` command; returns the exit code.

    ``report_sections``: the sections of the report of ``calibrate
    --report`` (default :data:`camcal.report.SECTIONS`); ``camcal demo``
    adds its comparison with the true camera.

    Example
    -------
    >>> main(["board", "--pattern", "9x6", "--square", "25mm", "-o", "board.pdf"])
    wrote board.pdf: 9x6 inner corners (10x7 squares) of 25 mm on A4; print at 100 % scale and check with a
    ruler: 200 mm from the first to the last inner corner along the long side
    0
    """
    words = [a for a in (sys.argv[1:] if argv is None else argv) if not str(a).startswith("-")]
    parser = build_parser(only=words[0] if words and words[0] in COMMANDS else None)
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:  # reported by the subcommand's parser: its name and its --help
            _subparser(parser, getattr(args, "command", None)).error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # --help (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    args.report_sections = report_sections
    out = Output(quiet=getattr(args, "quiet", False))
    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _PipeSafe(sys.stdout), _PipeSafe(sys.stderr)
    try:
        return _run_command(args, out)
    finally:
        sys.stdout, sys.stderr = streams


def _run_command(args, out: Output) -> int:
    _files.clear_terminated()  # a program may run commands after catching a stop
    try:
        code = args.func(args, out)
        _files.check_terminated()  # a signal some library swallowed
        return code
    except KeyboardInterrupt:
        out.error("interrupted" + _written_before(out))
        return EXIT_INTERRUPTED
    except _Terminated as exc:
        return _terminated(out, exc.signum)
    except Exception as exc:
        if _files.terminated_by() is not None:  # raised by what the signal's exception broke
            return _terminated(out, _files.terminated_by())
        try:
            api = _api()
        except Exception:
            api = None
        code = _exit_code_of(exc, api)
        if getattr(args, "debug", False):  # the traceback, then the message and exit code as without it
            import traceback

            traceback.print_exc(file=sys.stderr)
        if code is None:
            out.error(f"unexpected {type(exc).__name__}: {exc} (this is a bug; please report it with the "
                      "traceback --debug shows)")
            return EXIT_FAILURE
        message = str(exc)
        if isinstance(exc, FileExistsError):  # the library's message names the keyword first
            message = message.replace("pass force=True to overwrite it (on the command line: --force)",
                                      "pass --force to overwrite it")
        message = message.replace(" or pass format='camcal'|'opencv'|'ros'", "")  # an io keyword, not an option
        command = getattr(args, "command", None)
        if code == EXIT_USAGE and command:  # as argparse's own usage errors
            message = f"{command}: {message} (see camcal {command} --help)"
        out.error(message)
        return code


def _terminated(out: Output, signum: int) -> int:
    with contextlib.suppress(OSError):  # SIGHUP: the terminal may be gone
        out.error(("interrupted" if signum == signal.SIGINT else f"terminated by signal {signum}")
                  + _written_before(out))
    return 128 + signum


def _written_before(out: Output) -> str:
    """What a stopped command had written (complete files; the rest is not
    written at all), for the message: the next run needs --force for them."""
    if not out.written:
        return ""
    names = ", ".join(out.written[:3]) + (f" and {len(out.written) - 3} more" if len(out.written) > 3 else "")
    one = len(out.written) == 1
    return (f" after writing {names}, which {'is' if one else 'are'} complete; the later outputs were not written "
            f"(run again with --force to replace {'it' if one else 'them'})")


def run() -> None:
    """The ``camcal`` executable (and ``python -m camcal``): :func:`main`,
    then the process ends without the interpreter's teardown (freeing every
    module and array: ~20 ms with numpy loaded, for nothing; every output
    is already written atomically and closed).

    A failed final write of the messages (disk full, I/O error) makes a
    successful run fail (exit 120, as Python's own shutdown does); a closed
    pipe (``camcal ... | head``) does not. SIGINT (Ctrl-C), SIGTERM and
    SIGHUP stop the command (exit 128 + the signal number), removing the
    temporary file of a write in progress, even where a library swallows
    the exception the signal raises (:func:`_files.terminate`)."""
    if "numpy" not in sys.modules:
        # The command's linear algebra is small (tens of views, 19 camera
        # parameters): OpenBLAS's threads cost more than they give there, and
        # on a busy machine many times more; the parallel work is in Rust.
        # Only for the executable: a program calling main() keeps its own.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    # (a signal the parent ignores stays ignored: `camcal ... &` in a
    # script, nohup)
    signals = [getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)]
    signals = [s for s in signals if signal.getsignal(s) is not signal.SIG_IGN]
    for sig in signals:
        signal.signal(sig, _terminate)
    sys.unraisablehook = _quiet_unraisable(sys.unraisablehook)
    try:
        code = main()
        for sig in signals:  # the work is done; only the exit is left
            signal.signal(sig, signal.SIG_IGN)
    except (_Terminated, KeyboardInterrupt) as exc:  # before the command or after its end: nothing half-written
        for sig in signals:
            signal.signal(sig, signal.SIG_IGN)
        code = 128 + exc.signum if isinstance(exc, _Terminated) else EXIT_INTERRUPTED
        what = f"terminated by signal {exc.signum}" if isinstance(exc, _Terminated) else "interrupted"
        with contextlib.suppress(OSError):
            os.write(2, f"camcal: error: {what}\n".encode())
    code = code if isinstance(code, int) else EXIT_FAILURE
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BrokenPipeError:  # the reader went away: nothing left to tell
            pass
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.write(2, f"camcal: error: cannot write the output ({exc})\n".encode())
            code = code or 120
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()
