"""Printable chessboard targets: SVG, PDF and PNG, at exact scale.

The board follows camcal's convention: ``pattern = (cols, rows)`` counts
the *inner* corners, so the board has ``(cols + 1) x (rows + 1)`` squares;
the top-left square is black (the square whose corner is the board
frame's outer corner ``(-square, -square)``), matching
``camcal-synth``. The board is centred on the page with a white margin,
and a label below it states the pattern, the square size, that the page
must be printed at 100 % scale, and what a ruler should then read between
the first and the last inner corner of a line of corners along the board's
long side (the longest straight line of corners, so that a printer's scale
error shows best). On a page too narrow for its first line, "Print at
100 % scale" goes on a line of its own (three lines).

Page geometry is in millimetres with ``y`` down from the top of the page.
PDF output is vector at exact scale (1 mm = 72 / 25.4 pt) and asks viewers
not to scale it when printing (``/PrintScaling /None``); PNG output has
square edges on whole pixels (each square is ``square_mm / 25.4 * dpi``
pixels, within 1 pixel) and records its resolution in a ``pHYs`` chunk.

This module depends only on the standard library, numpy and camcal's
atomic write (``_files``).

Examples
--------
>>> from camcal.board import board_svg, write_board
>>> svg = board_svg((9, 6), 25.0)            # 10 x 7 squares of 25 mm on A4
>>> svg.count('class="black"')
35
>>> write_board("board.pdf", "9x6", "25mm")
PosixPath('board.pdf')
"""

from __future__ import annotations

import math
import numbers
import operator
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._files import atomic_write
from ._png import png_bytes
from .errors import InvalidInputError

__all__ = [
    "PAGES",
    "BoardLayout",
    "board_layout",
    "largest_square_mm",
    "board_svg",
    "board_pdf",
    "board_png",
    "write_png",
    "write_board",
]

#: Page sizes, portrait ``(width, height)`` in mm.
PAGES = {"A4": (210.0, 297.0), "letter": (215.9, 279.4)}

#: White space kept between the left/right page edges and the board, mm.
MARGIN_MM = 10.0
#: White space kept between the top/bottom page edges and the board, mm:
#: the two label lines sit 4.5 and 8.5 mm below the board, leaving at least
#: 5 mm to the page edge.
MARGIN_V_MM = 15.0
#: Points per millimetre.
PT_PER_MM = 72.0 / 25.4
#: Label font size, points (cap height about 2.3 mm).
FONT_PT = 9.0

#: The smallest square side a board may have, mm: a printer's dot (squares
#: under a few mm are drawn, with a warning that they print poorly).
MIN_SQUARE_MM = 0.01

_UNITS_MM = {"mm": 1.0, "cm": 10.0, "in": 25.4, "inch": 25.4, "m": 1000.0}


# ---------------------------------------------------------------- arguments


def _parse_pattern(pattern) -> tuple[int, int]:
    """``(cols, rows)`` of inner corners from a pair of ints or ``"9x6"``."""
    if isinstance(pattern, str):
        m = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*", pattern)
        if not m:
            raise InvalidInputError(
                f"pattern={pattern!r} is not of the form 'COLSxROWS' "
                "(inner corners), e.g. '9x6'"
            )
        cols, rows = int(m.group(1)), int(m.group(2))
    else:
        try:
            cols, rows = pattern
            if isinstance(cols, bool) or isinstance(rows, bool):
                raise TypeError
            cols, rows = operator.index(cols), operator.index(rows)
        except (TypeError, ValueError):
            raise InvalidInputError(
                f"pattern={pattern!r} must be (cols, rows) of inner corners "
                "as two integers, or a string like '9x6'"
            ) from None
    if cols < 2 or rows < 2:
        raise InvalidInputError(
            f"pattern={pattern!r}: a board needs at least 2 inner corners "
            f"per side, got {cols}x{rows}"
        )
    if cols > 1000 or rows > 1000:
        raise InvalidInputError(f"pattern={pattern!r}: at most 1000 inner corners per side")
    return cols, rows


#: A length with an optional unit: ``"25mm"``, ``"2.5 cm"``, ``"1in"``.
_LENGTH = re.compile(r"\s*((?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?\d+)?)\s*([a-zA-Z]*)\s*")


def _square_as_given(square_mm, squares: int = 1) -> str:
    """How the label states ``squares`` squares' length: ``"25 mm"``, or
    for a string in another unit that length first, ``"1 in (25.4 mm)"``
    (a board of inch squares is measured with an inch ruler)."""
    mm = _fmt(squares * _parse_square(square_mm))
    m = _LENGTH.fullmatch(square_mm) if isinstance(square_mm, str) else None
    unit = m.group(2).lower() if m else ""
    if unit in ("", "mm"):
        return f"{mm} mm"
    value = repr(float(m.group(1)))  # every digit given: 1.0000001 in is not 1 in
    if squares != 1:  # a multiple, without the float's last-digit noise (8 x 0.1 in is 0.8 in)
        value = repr(float(f"{squares * float(m.group(1)):.12g}"))
    return f"{value.removesuffix('.0')} {'in' if unit == 'inch' else unit} ({mm} mm)"


def _parse_square(square_mm) -> float:
    """Square side in mm from a number (mm) or a string like ``"25mm"``."""
    value = square_mm
    if isinstance(square_mm, str):
        m = _LENGTH.fullmatch(square_mm)
        unit = m.group(2).lower() if m else None
        if not m or (unit and unit not in _UNITS_MM):
            raise InvalidInputError(
                f"square_mm={square_mm!r} is not a length; give a number of "
                "millimetres or a string like '25mm', '2.5cm', '1in'"
            )
        value = float(m.group(1)) * _UNITS_MM[unit or "mm"]
    elif isinstance(square_mm, bool) or not isinstance(square_mm, numbers.Real):
        raise InvalidInputError(f"square_mm={square_mm!r:.60} must be a number of millimetres")
    try:
        value = float(value)
    except OverflowError:
        value = math.inf
    if not math.isfinite(value) or value <= 0:
        raise InvalidInputError(f"square_mm={square_mm!r:.60} must be a finite length > 0 mm")
    if value < MIN_SQUARE_MM:
        raise InvalidInputError(
            f"square_mm={square_mm!r:.60} is {value:.3g} mm, under the {MIN_SQUARE_MM:g} mm of a printer's "
            "dot: no printer draws it; pass a larger square_mm (a few mm at least; for a target that small, "
            "use a lithographed one)")
    return value


def _parse_page(page) -> tuple[str, float, float]:
    """``(name, width_mm, height_mm)`` (portrait) of a page name or size."""
    if isinstance(page, str):
        for name, (w, h) in PAGES.items():
            if name.lower() == page.strip().lower():
                return name, w, h
        raise InvalidInputError(
            f"page={page!r} is unknown; use one of {', '.join(PAGES)} "
            "or a (width_mm, height_mm) pair"
        )
    try:
        w, h = (float(x) for x in page)
    except (TypeError, ValueError, OverflowError):
        raise InvalidInputError(
            f"page={page!r} must be one of {', '.join(PAGES)} or a "
            "(width_mm, height_mm) pair"
        ) from None
    if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
        raise InvalidInputError(f"page={page!r}: width and height must be finite and > 0 mm")
    return f"{_fmt(w)}x{_fmt(h)} mm", min(w, h), max(w, h)


def _fmt(x: float) -> str:
    """Shortest decimal of ``x`` with at most 4 decimals."""
    s = f"{x:.4f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


# ------------------------------------------------------------------- layout


@dataclass(frozen=True)
class BoardLayout:
    """Where everything goes on the page (mm, ``y`` down from the top).

    Attributes
    ----------
    cols, rows : int
        Inner corners; the board has ``(cols + 1) x (rows + 1)`` squares.
    square_mm : float
        Side of a square.
    page_name : str
        ``"A4"``, ``"letter"`` or ``"W x H mm"``.
    page_w_mm, page_h_mm : float
        Page size in the chosen orientation.
    landscape : bool
        Whether the page is used in landscape orientation.
    turned : bool
        Whether the board is drawn turned by 90 degrees on the page (its
        ``rows + 1`` squares across, ``cols + 1`` down), when only that fits
        the square: the same board, for the detector, as the unturned one.
    x0_mm, y0_mm : float
        Top-left corner of the top-left (black) square.
    label : tuple of str
        The label lines.
    label_x_mm, label_y_mm : float
        Baseline start of the first label line; lines are ``4`` mm apart.
    """

    cols: int
    rows: int
    square_mm: float
    page_name: str
    page_w_mm: float
    page_h_mm: float
    landscape: bool
    x0_mm: float
    y0_mm: float
    label: tuple
    label_x_mm: float
    label_y_mm: float
    turned: bool = False

    @property
    def squares_across(self) -> int:
        """Squares along the page's width: ``cols + 1`` (``rows + 1`` turned)."""
        return (self.rows if self.turned else self.cols) + 1

    @property
    def squares_down(self) -> int:
        """Squares along the page's height: ``rows + 1`` (``cols + 1`` turned)."""
        return (self.cols if self.turned else self.rows) + 1

    @property
    def board_w_mm(self) -> float:
        """Width of the squares on the page, ``squares_across * square_mm``."""
        return self.squares_across * self.square_mm

    @property
    def board_h_mm(self) -> float:
        """Height of the squares on the page, ``squares_down * square_mm``."""
        return self.squares_down * self.square_mm

    def black_squares(self):
        """``(x, y, w, h)`` in mm of each black square, row by row.

        Square ``(a, b)`` (column ``a``, row ``b``) is black iff ``a + b``
        is even.
        """
        s = self.square_mm
        return [
            (self.x0_mm + a * s, self.y0_mm + b * s, s, s)
            for b in range(self.squares_down)
            for a in range(self.squares_across)
            if (a + b) % 2 == 0
        ]


def _max_square(cols, rows, w, h):
    return min((w - 2 * MARGIN_MM) / (cols + 1), (h - 2 * MARGIN_V_MM) / (rows + 1))


def largest_square_mm(pattern, page="A4") -> float:
    """The largest square (mm) with which ``pattern`` fits on ``page``.

    Parameters
    ----------
    pattern : (int, int) or str
        Inner corners ``(cols, rows)``, or ``"9x6"``.
    page : str or (float, float)
        ``"A4"``, ``"letter"`` or ``(width_mm, height_mm)``.

    Returns
    -------
    float
        Over both page orientations, the board turned or not, keeping ``MARGIN_MM`` (10 mm) to the left and
        right page edges and ``MARGIN_V_MM`` (15 mm, room for the label) to
        the top and bottom.

    Examples
    --------
    >>> round(largest_square_mm((9, 6), "A4"), 2)   # turned on a portrait page: 7 x 10 squares of 26.7 mm
    26.7
    """
    cols, rows = _parse_pattern(pattern)
    _, w, h = _parse_page(page)
    return max(square for square, *_ in _placements(cols, rows, w, h))


def _placements(cols, rows, pw, ph):
    """``(largest square, landscape, turned)`` of each way to put the board
    on the page, in the order preferred on a tie."""
    return [(_max_square(c, r, w, h), landscape, turned)
            for turned, (c, r) in ((False, (cols, rows)), (True, (rows, cols)))
            for landscape, (w, h) in ((False, (pw, ph)), (True, (ph, pw)))]


def board_layout(pattern, square_mm, page="A4") -> BoardLayout:
    """Lay out a board on a page: orientation, position, label.

    The page orientation is the one that allows the larger square
    (portrait on a tie); where the square fits only with the board turned by
    90 degrees, it is drawn turned. The board is centred on the page.

    Parameters
    ----------
    pattern : (int, int) or str
        Inner corners ``(cols, rows)`` (each >= 2), or ``"9x6"``.
    square_mm : float or str
        Square side in mm, or a string with a unit: ``"25mm"``, ``"2.5cm"``,
        ``"1in"``.
    page : str or (float, float)
        ``"A4"`` (210 x 297 mm), ``"letter"`` (215.9 x 279.4 mm) or
        ``(width_mm, height_mm)``.

    Returns
    -------
    BoardLayout

    Raises
    ------
    InvalidInputError
        For a malformed argument, or when the board does not fit the page
        (the message gives the largest square that fits).

    Examples
    --------
    >>> lay = board_layout((9, 6), 25)
    >>> lay.landscape, lay.board_w_mm, lay.board_h_mm
    (True, 250.0, 175.0)
    """
    cols, rows = _parse_pattern(pattern)
    sq = _parse_square(square_mm)
    name, pw, ph = _parse_page(page)
    options = _placements(cols, rows, pw, ph)
    unturned = max(options[:2], key=lambda o: o[0])  # max keeps the first (portrait) on a tie
    fits = sq <= unturned[0] * (1 + 1e-12)
    # turned only where only that fits: unturned, the board reads as its pattern on the page
    best, use_landscape, turned = unturned if fits else max(options, key=lambda o: o[0])
    w, h = (ph, pw) if use_landscape else (pw, ph)
    bw, bh = (cols + 1) * sq, (rows + 1) * sq
    if sq > best * (1 + 1e-12):
        hint = (
            f"the largest square that fits is {math.floor(best * 10) / 10:g} mm"
            if best > 0
            else "no square size fits"
        )
        raise InvalidInputError(
            f"square_mm={_fmt(sq)}: a {cols}x{rows} board ({cols + 1}x{rows + 1} "
            f"squares) is {_fmt(bw)} x {_fmt(bh)} mm and does not fit on {name} "
            f"({_fmt(pw)} x {_fmt(ph)} mm, in portrait or landscape, the board turned or not) with "
            f"{MARGIN_MM:g} mm side and {MARGIN_V_MM:g} mm top/bottom margins; {hint}: pass a smaller square_mm, "
            "a larger page, or a pattern with fewer corners"
        )
    if turned:
        bw, bh = bh, bw
    x0, y0 = (w - bw) / 2, (h - bh) / 2
    span = max(cols, rows) - 1  # the squares between the end corners of the longest line of corners
    lines = (
        f"camcal chessboard {cols}x{rows} inner corners ({cols + 1}x{rows + 1} squares), "
        f"square {_square_as_given(square_mm)}. Print at 100% scale (no fit-to-page).",
        f"Check with a ruler: {_square_as_given(square_mm, span)} from the first to the last inner corner "
        "along the long side.",
    )
    width = lambda text: len(text) * 0.52 * FONT_PT / PT_PER_MM  # noqa: E731 - Helvetica's mean advance
    # a line wider than the page between its margins: its sentences on lines of their own
    label = tuple(part for line in lines for part in
                  (re.split(r"(?<=\.) (?=Print)", line) if width(line) > w - 2 * MARGIN_MM else [line]))
    est = max(width(s) for s in label)
    lx = max(MARGIN_MM, min(x0, w - MARGIN_MM - est))
    ly = y0 + bh + 4.5
    return BoardLayout(cols, rows, sq, name, w, h, use_landscape, x0, y0, label, lx, ly, turned)


# ---------------------------------------------------------------------- SVG


def _xml_escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def board_svg(pattern, square_mm, page="A4") -> str:
    """The board as an SVG document sized in millimetres.

    The user unit is 1 mm (``width="210mm"`` with ``viewBox="0 0 210
    297"``); each black square is one ``<rect class="black">``.

    Parameters
    ----------
    pattern, square_mm, page
        See :func:`board_layout`.

    Returns
    -------
    str
        The SVG text.

    Examples
    --------
    >>> svg = board_svg("4x3", 20)
    >>> svg.startswith("<?xml") and svg.count('class="black"') == 10
    True
    """
    lay = board_layout(pattern, square_mm, page)
    w, h = _fmt(lay.page_w_mm), _fmt(lay.page_h_mm)
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" '
        f'width="{w}mm" height="{h}mm" viewBox="0 0 {w} {h}">',
        f"<title>{_xml_escape(lay.label[0])}</title>",
        f'<rect class="page" x="0" y="0" width="{w}" height="{h}" fill="#ffffff"/>',
        '<g fill="#000000" shape-rendering="crispEdges">',
    ]
    for x, y, sw, sh in lay.black_squares():
        out.append(
            f'<rect class="black" x="{_fmt(x)}" y="{_fmt(y)}" width="{_fmt(sw)}" height="{_fmt(sh)}"/>'
        )
    out.append("</g>")
    size = _fmt(FONT_PT / PT_PER_MM)
    for i, line in enumerate(lay.label):
        out.append(
            f'<text x="{_fmt(lay.label_x_mm)}" y="{_fmt(lay.label_y_mm + 4.0 * i)}" '
            f'font-family="Helvetica, Arial, sans-serif" font-size="{size}" '
            f'fill="#000000">{_xml_escape(line)}</text>'
        )
    out.append("</svg>")
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------------- PDF


def _pdf_string(s: str) -> bytes:
    """A PDF literal string in WinAnsi (Latin-1 subset), escaped."""
    b = s.encode("latin-1", "replace")
    b = b.replace(b"\\", b"\\\\").replace(b"(", b"\\(").replace(b")", b"\\)")
    return b"(" + b + b")"


def board_pdf(pattern, square_mm, page="A4") -> bytes:
    """The board as a one-page vector PDF at exact scale.

    Squares are filled rectangles (``re f``) in points, 1 mm = 72 / 25.4 pt;
    the label is set in the standard Helvetica font. The catalog asks
    viewers not to scale the page when printing
    (``/ViewerPreferences << /PrintScaling /None >>``).

    Parameters
    ----------
    pattern, square_mm, page
        See :func:`board_layout`.

    Returns
    -------
    bytes
        A complete PDF file with a correct cross-reference table.

    Examples
    --------
    >>> pdf = board_pdf((9, 6), 25, "letter")
    >>> pdf[:8], pdf.rstrip().endswith(b"%%EOF")
    (b'%PDF-1.6', True)
    """
    lay = board_layout(pattern, square_mm, page)
    k = PT_PER_MM
    wpt, hpt = lay.page_w_mm * k, lay.page_h_mm * k
    ops = ["q", "0 g"]
    for x, y, sw, sh in lay.black_squares():
        # PDF's y axis points up from the bottom of the page.
        ops.append(f"{_fmt(x * k)} {_fmt(hpt - (y + sh) * k)} {_fmt(sw * k)} {_fmt(sh * k)} re")
    ops += ["f", "Q"]
    content = "\n".join(ops).encode("ascii") + b"\n"
    for i, line in enumerate(lay.label):
        x = lay.label_x_mm * k
        y = hpt - (lay.label_y_mm + 4.0 * i) * k
        content += (
            f"BT /F1 {_fmt(FONT_PT)} Tf 0 g {_fmt(x)} {_fmt(y)} Td ".encode("ascii")
            + _pdf_string(line)
            + b" Tj ET\n"
        )
    title = _pdf_string(lay.label[0])
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R /ViewerPreferences << /PrintScaling /None >> >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        (
            f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {_fmt(wpt)} {_fmt(hpt)}] "
            "/Resources << /Font << /F1 5 0 R >> >> /Contents 4 0 R >>"
        ).encode("ascii"),
        b"<< /Length " + str(len(content)).encode("ascii") + b" >>\nstream\n" + content + b"endstream",
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica /Encoding /WinAnsiEncoding >>",
        b"<< /Title " + title + b" /Producer (camcal) >>",
    ]
    out = bytearray(b"%PDF-1.6\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{i} 0 obj\n".encode("ascii") + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n".encode("ascii")
    out += b"0000000000 65535 f\r\n"
    for off in offsets:
        out += f"{off:010d} 00000 n\r\n".encode("ascii")
    out += (
        f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R /Info {len(objects)} 0 R >>\n"
        f"startxref\n{xref}\n%%EOF\n"
    ).encode("ascii")
    return bytes(out)


# ---------------------------------------------------------------------- PNG

# 5x7 bitmap font, row-major, 5 bits per row (MSB left); lower case is
# drawn as upper case, unknown characters as '?'.
_FONT = {
    "A": "0E 11 11 1F 11 11 11", "B": "1E 11 11 1E 11 11 1E", "C": "0E 11 10 10 10 11 0E",
    "D": "1C 12 11 11 11 12 1C", "E": "1F 10 10 1E 10 10 1F", "F": "1F 10 10 1E 10 10 10",
    "G": "0E 11 10 17 11 11 0F", "H": "11 11 11 1F 11 11 11", "I": "0E 04 04 04 04 04 0E",
    "J": "07 02 02 02 02 12 0C", "K": "11 12 14 18 14 12 11", "L": "10 10 10 10 10 10 1F",
    "M": "11 1B 15 15 11 11 11", "N": "11 11 19 15 13 11 11", "O": "0E 11 11 11 11 11 0E",
    "P": "1E 11 11 1E 10 10 10", "Q": "0E 11 11 11 15 12 0D", "R": "1E 11 11 1E 14 12 11",
    "S": "0F 10 10 0E 01 01 1E", "T": "1F 04 04 04 04 04 04", "U": "11 11 11 11 11 11 0E",
    "V": "11 11 11 11 11 0A 04", "W": "11 11 11 15 15 15 0A", "X": "11 11 0A 04 0A 11 11",
    "Y": "11 11 11 0A 04 04 04", "Z": "1F 01 02 04 08 10 1F",
    "0": "0E 11 13 15 19 11 0E", "1": "04 0C 04 04 04 04 0E", "2": "0E 11 01 02 04 08 1F",
    "3": "1F 02 04 02 01 11 0E", "4": "02 06 0A 12 1F 02 02", "5": "1F 10 1E 01 01 11 0E",
    "6": "06 08 10 1E 11 11 0E", "7": "1F 01 02 04 08 08 08", "8": "0E 11 11 0E 11 11 0E",
    "9": "0E 11 11 0F 01 02 0C",
    " ": "00 00 00 00 00 00 00", "(": "02 04 08 08 08 04 02", ")": "08 04 02 02 02 04 08",
    ",": "00 00 00 00 0C 04 08", ".": "00 00 00 00 00 0C 0C", "%": "18 19 02 04 08 13 03",
    ";": "00 0C 0C 00 0C 04 08", ":": "00 0C 0C 00 0C 0C 00", "-": "00 00 00 1F 00 00 00",
    "/": "00 01 02 04 08 10 00", "=": "00 00 1F 00 1F 00 00", "?": "0E 11 01 02 04 00 04",
    "!": "04 04 04 04 04 00 04", "'": "04 04 08 00 00 00 00", '"': "0A 0A 0A 00 00 00 00",
}


def _glyph(ch: str) -> np.ndarray:
    rows = _FONT.get(ch.upper(), _FONT["?"]).split()
    return np.array([[(int(r, 16) >> (4 - c)) & 1 for c in range(5)] for r in rows], dtype=bool)


def _draw_text(img: np.ndarray, text: str, x: int, baseline: int, scale: int) -> None:
    """Draws ``text`` in black with its baseline at row ``baseline``, clipped."""
    h, w = img.shape
    top = baseline - 7 * scale
    for i, ch in enumerate(text):
        g = np.kron(_glyph(ch), np.ones((scale, scale), dtype=bool))
        gx = x + i * 6 * scale
        y0, y1 = max(top, 0), min(top + g.shape[0], h)
        x0, x1 = max(gx, 0), min(gx + g.shape[1], w)
        if y0 < y1 and x0 < x1:
            sub = g[y0 - top : y1 - top, x0 - gx : x1 - gx]
            img[y0:y1, x0:x1][sub] = 0


#: The largest PNG page :func:`board_png` draws, in pixels.
MAX_PNG_PIXELS = 400_000_000


def _png_pixels(w_mm: float, h_mm: float, dpi: float) -> int:
    """The pixels of a ``w_mm x h_mm`` page drawn at ``dpi`` (as :func:`board_png` rounds them)."""
    px = float(dpi) / 25.4
    return round(w_mm * px) * round(h_mm * px)


def max_png_dpi(page="A4") -> int:
    """The highest whole resolution :func:`board_png` draws ``page`` at:
    2400 dpi, or less where the page would exceed ``MAX_PNG_PIXELS`` (0 for
    a page too large at any).

    >>> max_png_dpi("A4"), max_png_dpi("letter")
    (2034, 2068)
    """
    _, w_mm, h_mm = _parse_page(page)
    dpi = min(2400, math.floor(math.sqrt(MAX_PNG_PIXELS / (w_mm * h_mm)) * 25.4) + 1)
    while dpi > 0 and _png_pixels(w_mm, h_mm, dpi) > MAX_PNG_PIXELS:
        dpi -= 1
    return dpi


def board_png(pattern, square_mm, page="A4", dpi=300) -> np.ndarray:
    """The board as a grayscale page image at ``dpi``.

    Square edges are at ``round(x_mm / 25.4 * dpi)`` pixels, so every
    square is ``square_mm / 25.4 * dpi`` pixels wide within 1 pixel and the
    image is crisp (0 and 255 only). The label is drawn with a built-in
    5x7 bitmap font, in capitals.

    Parameters
    ----------
    pattern, square_mm, page
        See :func:`board_layout`.
    dpi : float
        Resolution, dots per inch, ``0 < dpi <= 2400``.

    Returns
    -------
    numpy.ndarray
        ``uint8`` array of shape ``(height_px, width_px)``, white 255, black 0.

    Examples
    --------
    >>> img = board_png((9, 6), 25, dpi=100)
    >>> img.shape, img.dtype
    ((827, 1169), dtype('uint8'))
    """
    lay = board_layout(pattern, square_mm, page)
    if isinstance(dpi, bool) or not isinstance(dpi, numbers.Real) or not 0 < dpi <= 2400 or not math.isfinite(dpi):
        raise InvalidInputError(f"dpi={dpi!r:.60} must be a number in (0, 2400]")
    px = float(dpi) / 25.4
    w, h = round(lay.page_w_mm * px), round(lay.page_h_mm * px)
    if w < 1 or h < 1:
        raise InvalidInputError(f"dpi={dpi:g} is too low: the page would be {w}x{h} pixels")
    if w * h > MAX_PNG_PIXELS:
        most = max_png_dpi(page)
        fix = f"use at most {most} dpi on this page, or PDF/SVG output" if most >= 1 else "use PDF/SVG output"
        raise InvalidInputError(
            f"dpi={dpi:g} is too high: the page would be {w}x{h} pixels (more than {MAX_PNG_PIXELS // 10**6} "
            f"megapixels); {fix} for vector quality"
        )
    img = np.full((h, w), 255, dtype=np.uint8)
    s = lay.square_mm
    xs = np.rint((lay.x0_mm + s * np.arange(lay.squares_across + 1)) * px).astype(np.int64)
    ys = np.rint((lay.y0_mm + s * np.arange(lay.squares_down + 1)) * px).astype(np.int64)
    # Column/row index of every pixel centre inside the board (-1 outside).
    col = np.searchsorted(xs, np.arange(w) + 0.5, side="right") - 1
    row = np.searchsorted(ys, np.arange(h) + 0.5, side="right") - 1
    # Black where row and column parities agree inside the board (outside:
    # 2 for columns, 3 for rows, never equal); one byte a pixel for the
    # mask (a 1200 dpi A4 page is 139 MP).
    col_parity = np.where((col >= 0) & (col < lay.squares_across), col % 2, 2).astype(np.uint8)
    row_parity = np.where((row >= 0) & (row < lay.squares_down), row % 2, 3).astype(np.uint8)
    np.putmask(img, row_parity[:, None] == col_parity[None, :], 0)
    # glyphs 7 pixels high (the label's cap height) and 6 wide, as large as keeps the longest line inside
    # the right margin (the monospaced glyphs are wider than Helvetica's mean)
    scale = max(1, round(FONT_PT / PT_PER_MM * 0.72 * px / 7))
    x = round(lay.label_x_mm * px)
    room = round((lay.page_w_mm - MARGIN_MM) * px) - x
    scale = max(1, min(scale, room // (6 * max(len(line) for line in lay.label))))
    lines = lay.label
    if 6 * max(len(line) for line in lines) > room:  # (under ~100 dpi: wrapped, lines 4 mm apart)
        import textwrap

        lines = [part for line in lines for part in textwrap.wrap(line, max(1, room // 6))]
    for i, line in enumerate(lines):
        _draw_text(img, line, x, round((lay.label_y_mm + 4.0 * i) * px), scale)
    return img


def _png_bytes(array, dpi=None) -> bytes:
    """A ``uint8`` (or bool: 0 and 255) image as PNG bytes (:mod:`camcal._png`)."""
    a = np.asarray(array)
    if a.dtype == np.bool_:
        a = a.astype(np.uint8) * 255
    if a.dtype != np.uint8:
        raise InvalidInputError(f"array must be uint8 (or bool), got dtype {a.dtype}")
    return png_bytes(a, dpi, name="array")


def _atomic_write(path, data: bytes) -> Path:
    """Writes ``data`` to ``path`` via a temporary file in the same
    directory and ``os.replace`` (:func:`camcal._files.atomic_write`), so
    readers never see a partial file; an existing file is replaced."""
    path = Path(path)
    atomic_write(path, data, force=True)
    return path


def write_png(path, array, dpi=None) -> Path:
    """Writes a ``uint8`` image as PNG (zlib + struct, no imaging library).

    Parameters
    ----------
    path : str or os.PathLike
        Destination; written atomically.
    array : numpy.ndarray
        ``uint8`` (or bool) of shape ``(H, W)`` (gray), ``(H, W, 2)`` (gray
        and alpha), ``(H, W, 3)`` (RGB) or ``(H, W, 4)`` (RGBA).
    dpi : float, optional
        If given, stored in a ``pHYs`` chunk so the image prints at scale.

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> import numpy as np
    >>> write_png("gray.png", np.zeros((4, 5), np.uint8))
    PosixPath('gray.png')
    """
    return _atomic_write(path, _png_bytes(array, dpi))


def write_board(path, pattern, square_mm, page="A4", dpi=300) -> Path:
    """Writes a printable board, the format chosen by the suffix of ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        Ends in ``.pdf``, ``.svg`` or ``.png`` (any case). Written
        atomically: a temporary file in the same directory, then
        ``os.replace``.
    pattern, square_mm, page
        See :func:`board_layout`.
    dpi : float
        Resolution of PNG output (ignored for PDF and SVG).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InvalidInputError
        For an unknown suffix (the message names the path), a malformed
        argument, or a board that does not fit the page.

    Examples
    --------
    >>> write_board("board.pdf", (9, 6), 25.0, page="A4")
    PosixPath('board.pdf')
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".pdf":
        data = board_pdf(pattern, square_mm, page)
    elif suffix == ".svg":
        data = board_svg(pattern, square_mm, page).encode("utf-8")
    elif suffix == ".png":
        data = _png_bytes(board_png(pattern, square_mm, page, dpi), dpi)
    else:
        raise InvalidInputError(
            f"cannot write a board to {str(path)!r}: unknown file type "
            f"{path.suffix or '(no suffix)'!r}; use a path ending in .pdf, .svg or .png"
        )
    return _atomic_write(path, data)
