"""Tests of camcal.board: printable targets (PDF, SVG, PNG) at exact scale."""

import dataclasses
import importlib
import importlib.util
import math
import re
import struct
import sys
import types
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import numpy as np
import pytest


def _load_board():
    """``camcal.board``, or, if the package (its compiled extension) is not
    importable yet, board.py and the _files it uses loaded by path as a
    package of their own: they need only the standard library and numpy."""
    try:
        return importlib.import_module("camcal.board")
    except Exception:
        package = types.ModuleType("_camcal_by_path")
        package.__path__ = [str(Path(__file__).resolve().parents[1] / "python" / "camcal")]
        sys.modules[package.__name__] = package
        return importlib.import_module("_camcal_by_path.board")


board = _load_board()
MM_PT = 72.0 / 25.4


# ----------------------------------------------------------------- helpers


def parse_pdf(data: bytes):
    """Checks the PDF's structure; returns ``{obj number: body bytes}``."""
    assert data.startswith(b"%PDF-1.")
    assert data.rstrip().endswith(b"%%EOF")
    # startxref points at the xref keyword.
    m = re.search(rb"startxref\s+(\d+)\s+%%EOF\s*$", data)
    assert m, "no startxref"
    xref = int(m.group(1))
    assert data[xref : xref + 4] == b"xref"
    head = re.match(rb"xref\s+0 (\d+)\r?\n", data[xref:])
    assert head
    count = int(head.group(1))
    table = data[xref + head.end() :]
    entries = [table[20 * i : 20 * (i + 1)] for i in range(count)]
    assert entries[0] == b"0000000000 65535 f\r\n"
    objects = {}
    for num, entry in enumerate(entries[1:], start=1):
        assert len(entry) == 20 and entry.endswith(b" n\r\n"), entry
        off = int(entry[:10])
        # Each offset points exactly at "num 0 obj".
        assert data[off:].startswith(f"{num} 0 obj".encode()), (num, data[off : off + 20])
        end = data.index(b"endobj", off)
        objects[num] = data[off:end]
    trailer = data[xref + head.end() + 20 * count :]
    assert trailer.startswith(b"trailer")
    assert int(re.search(rb"/Size (\d+)", trailer).group(1)) == count
    root = int(re.search(rb"/Root (\d+) 0 R", trailer).group(1))
    assert b"/Type /Catalog" in objects[root]
    return objects


def pdf_content(objects):
    """The (only) content stream, its /Length checked."""
    for body in objects.values():
        m = re.search(rb"<< /Length (\d+) >>\nstream\n", body)
        if m:
            n = int(m.group(1))
            stream = body[m.end() : m.end() + n]
            assert body[m.end() + n :].startswith(b"endstream")
            return stream
    raise AssertionError("no content stream")


def decode_png(data: bytes):
    """Minimal PNG decoder (8-bit, filter type 0 only, as written by
    board.write_png); checks signature and CRCs."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, []
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n : pos + 12 + n])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF, kind
        chunks.append((kind, body))
        pos += 12 + n
    assert chunks[0][0] == b"IHDR" and chunks[-1][0] == b"IEND"
    w, h, depth, colour, _, _, _ = struct.unpack(">IIBBBBB", chunks[0][1])
    assert depth == 8
    channels = {0: 1, 4: 2, 2: 3, 6: 4}[colour]
    raw = zlib.decompress(b"".join(b for k, b in chunks if k == b"IDAT"))
    rows = np.frombuffer(raw, np.uint8).reshape(h, 1 + w * channels)
    assert (rows[:, 0] == 0).all()
    img = rows[:, 1:].reshape((h, w) if channels == 1 else (h, w, channels))
    return img, dict(chunks)


def runs(line):
    """Lengths of the runs of equal values in a 1-D array."""
    edges = np.flatnonzero(np.diff(line.astype(np.int16))) + 1
    bounds = np.concatenate([[0], edges, [len(line)]])
    return np.diff(bounds), line[bounds[:-1]]


# --------------------------------------------------------------------- SVG


@pytest.mark.parametrize(
    "pattern,square,page", [((9, 6), 25.0, "A4"), ((7, 5), 20.0, "letter"), ((4, 11), 15.5, "A4")]
)
def test_svg_is_valid_xml_with_the_right_squares(pattern, square, page):
    svg = board.board_svg(pattern, square, page)
    root = ET.fromstring(svg)
    ns = "{http://www.w3.org/2000/svg}"
    assert root.tag == ns + "svg"
    w, h = float(root.get("width")[:-2]), float(root.get("height")[:-2])
    assert root.get("width").endswith("mm") and root.get("height").endswith("mm")
    assert root.get("viewBox") == f"0 0 {board._fmt(w)} {board._fmt(h)}"
    assert sorted((w, h)) == sorted(board.PAGES[page])
    cols, rows = pattern
    blacks = [r for r in root.iter(ns + "rect") if r.get("class") == "black"]
    assert len(blacks) == math.ceil((cols + 1) * (rows + 1) / 2)
    xs = np.array([float(r.get("x")) for r in blacks])
    ys = np.array([float(r.get("y")) for r in blacks])
    for r in blacks:
        assert float(r.get("width")) == pytest.approx(square, abs=1e-4)
        assert float(r.get("height")) == pytest.approx(square, abs=1e-4)
    # Checker layout: square (a, b) black iff a + b even; top-left black.
    a = np.rint((xs - xs.min()) / square).astype(int)
    b = np.rint((ys - ys.min()) / square).astype(int)
    assert np.allclose(xs - xs.min(), a * square, atol=1e-3)
    assert set(zip(a, b)) == {(i, j) for j in range(rows + 1) for i in range(cols + 1) if (i + j) % 2 == 0}
    # Centred on the page, inside the margins.
    bw, bh = (cols + 1) * square, (rows + 1) * square
    assert xs.min() == pytest.approx((w - bw) / 2, abs=1e-3)
    assert ys.min() == pytest.approx((h - bh) / 2, abs=1e-3)
    assert xs.min() >= board.MARGIN_MM - 1e-9 and ys.min() >= board.MARGIN_V_MM - 1e-9
    text = " ".join(t.text for t in root.iter(ns + "text"))
    assert f"{cols}x{rows}" in text and f"{board._fmt(square)} mm" in text
    assert "100%" in text and "ruler" in text


@pytest.mark.parametrize("pattern,square,page,said", [
    ((9, 6), 25.0, "A4", "200 mm"), ((6, 9), 25.0, "A4", "200 mm"),
    ((9, 6), 26.5, "A4", "212 mm"),  # drawn turned
    ((4, 11), "0.5in", "letter", "5 in (127 mm)"), ((7, 5), "1.5cm", "A4", "9 cm (90 mm)"),
])
def test_the_label_gives_the_ruler_distance_between_the_end_corners(pattern, square, page, said):
    """The distance the label asks a ruler to check is the one between the
    end corners of the longest line of inner corners the SVG draws (the
    vertices where two black squares meet)."""
    root = ET.fromstring(board.board_svg(pattern, square, page))
    ns = "{http://www.w3.org/2000/svg}"
    vertices = {}
    for r in root.iter(ns + "rect"):
        if r.get("class") == "black":
            x, y, s = float(r.get("x")), float(r.get("y")), float(r.get("width"))
            for v in ((x, y), (x + s, y), (x, y + s), (x + s, y + s)):
                key = (round(v[0], 6), round(v[1], 6))
                vertices[key] = vertices.get(key, 0) + 1
    inner = np.array([v for v, n in vertices.items() if n == 2])
    assert len(inner) == pattern[0] * pattern[1]
    span = max(np.ptp(inner[:, 0]), np.ptp(inner[:, 1]))
    line = " ".join(t.text for t in root.iter(ns + "text"))  # (on a line of its own on a narrow page)
    assert f"Check with a ruler: {said} from the first to the last inner corner along the long side" in line
    assert span == pytest.approx(float(said.split("(")[-1].split()[0]) if "(" in said else float(said.split()[0]))


def test_orientation_fits_best():
    assert board.board_layout((9, 6), 25, "A4").landscape  # 250 x 175 mm
    assert not board.board_layout((6, 9), 25, "A4").landscape
    lay = board.board_layout((9, 6), 20, "letter")
    assert lay.landscape and (lay.page_w_mm, lay.page_h_mm) == (279.4, 215.9)


# --------------------------------------------------------------------- PDF


@pytest.mark.parametrize("page", ["A4", "letter"])
def test_pdf_structure_and_exact_scale(page):
    pattern, square = (9, 6), 24.0
    data = board.board_pdf(pattern, square, page)
    objects = parse_pdf(data)
    lay = board.board_layout(pattern, square, page)
    all_bodies = b"".join(objects.values())
    box = re.search(rb"/MediaBox \[0 0 ([\d.]+) ([\d.]+)\]", all_bodies)
    assert float(box.group(1)) == pytest.approx(lay.page_w_mm * MM_PT, abs=1e-3)
    assert float(box.group(2)) == pytest.approx(lay.page_h_mm * MM_PT, abs=1e-3)
    assert b"/BaseFont /Helvetica" in all_bodies
    assert b"/PrintScaling /None" in all_bodies
    content = pdf_content(objects).decode("latin-1")
    rects = [tuple(map(float, m.groups())) for m in re.finditer(r"([\d.-]+) ([\d.-]+) ([\d.-]+) ([\d.-]+) re", content)]
    assert len(rects) == 35
    side = square * MM_PT
    for x, y, w, h in rects:
        assert w == pytest.approx(side, abs=1e-3) and h == pytest.approx(side, abs=1e-3)
    xs = [r[0] for r in rects]
    ys = [r[1] for r in rects]
    page_w, page_h = float(box.group(1)), float(box.group(2))
    # Centred (PDF y is up; the squares span (cols+1) x (rows+1) sides).
    assert (min(xs) + max(xs) + side) / 2 == pytest.approx(page_w / 2, abs=1e-3)
    assert (min(ys) + max(ys) + side) / 2 == pytest.approx(page_h / 2, abs=1e-3)
    # Top-left square black: a rect at the minimum x and the maximum y.
    assert any(abs(x - min(xs)) < 1e-6 and abs(y - max(ys)) < 1e-6 for x, y, _, _ in rects)
    assert re.search(r"\bf\b", content)  # filled
    assert "/F1 9 Tf" in content
    assert ("(camcal chessboard 9x6 inner corners \\(10x7 squares\\), square 24 mm. Print at 100% scale "
            "\\(no fit-to-page\\).) Tj") in content
    assert "100% scale" in content and "ruler" in content


# --------------------------------------------------------------------- PNG


@pytest.mark.parametrize("dpi,square", [(300, 25.0), (150, 23.3), (96, 19.0)])
def test_png_decodes_with_square_size_from_dpi(tmp_path, dpi, square):
    img = board.board_png((9, 6), square, "A4", dpi=dpi)
    assert img.dtype == np.uint8 and img.ndim == 2
    assert set(np.unique(img)) <= {0, 255}
    assert img.shape == (round(210 / 25.4 * dpi), round(297 / 25.4 * dpi))
    path = board.write_board(tmp_path / "b.png", (9, 6), square, "A4", dpi=dpi)
    decoded, chunks = decode_png(path.read_bytes())
    assert np.array_equal(decoded, img)
    ppm = struct.unpack(">IIB", chunks[b"pHYs"])
    assert ppm == (round(dpi / 0.0254), round(dpi / 0.0254), 1)
    # Measure the squares along a row through the first square row and a
    # column through the first square column.
    want = square / 25.4 * dpi
    lay = board.board_layout((9, 6), square, "A4")
    px = dpi / 25.4
    v = int((lay.y0_mm + square / 2) * px)
    u = int((lay.x0_mm + square / 2) * px)
    bottom = round((lay.y0_mm + lay.board_h_mm + 1.0) * px)  # above the label
    for line, n in ((img[v], 10), (img[:bottom, u], 7)):
        lengths, values = runs(line)
        # Drop the page margins (white); a last white square merges into
        # the right/bottom margin.
        inner = lengths[1:-1]
        assert values[1] == 0  # first square is black
        complete = n if n % 2 == 1 else n - 1
        assert len(inner) == complete
        assert np.all(np.abs(inner - want) <= 1), (inner, want)
        assert abs(inner.sum() - complete * want) <= 1


def test_a_board_that_fits_only_turned_is_drawn_turned(tmp_path):
    # 9x6 at 26.5 mm on A4: 265 x 185.5 mm does not fit between the 15 mm
    # top/bottom margins of a landscape page, but fits turned on a portrait one.
    with pytest.raises(ValueError):
        board.board_layout((9, 6), 27, "A4")
    assert board.largest_square_mm((9, 6), "A4") == pytest.approx(267 / 10)
    assert not board.board_layout((9, 6), 25, "A4").turned
    lay = board.board_layout((9, 6), 26.5, "A4")
    assert lay.turned and not lay.landscape and (lay.squares_across, lay.squares_down) == (7, 10)
    assert (lay.board_w_mm, lay.board_h_mm) == pytest.approx((185.5, 265.0))
    assert lay.x0_mm >= board.MARGIN_MM and lay.y0_mm >= board.MARGIN_V_MM
    assert lay.y0_mm + lay.board_h_mm <= 297 - board.MARGIN_V_MM
    assert "9x6 inner corners" in lay.label[0]
    assert len(lay.black_squares()) == 35
    # the label states the square in the unit it was given in, and in mm
    for square, said in ((25, "square 25 mm"), ("25mm", "square 25 mm"), ("1in", "square 1 in (25.4 mm)"),
                         ("0.75 INCH", "square 0.75 in (19.05 mm)"), ("2.5cm", "square 2.5 cm (25 mm)"),
                         ("1.0000001in", "square 1.0000001 in (25.4 mm)"), ("25.mm", "square 25 mm"),
                         (".5in", "square 0.5 in (12.7 mm)")):
        assert said + ". Print at 100% scale" in board.board_layout((9, 6), square, "A4").label[0], square
    camcal = pytest.importorskip("camcal")
    img = board.board_png((9, 6), 26.5, "A4", dpi=100)
    found = camcal.detect_chessboard(img, (9, 6))
    assert found is not None and len(found.corners) == 54
    spacing = np.linalg.norm(np.diff(found.corners.reshape(6, 9, 2), axis=1), axis=2)
    assert np.allclose(spacing, 26.5 / 25.4 * 100, atol=1.0)  # square edges on whole pixels


def test_png_matches_cv2_if_available(tmp_path):
    cv2 = pytest.importorskip("cv2")
    path = board.write_board(tmp_path / "board.PNG", "7x5", "20mm", "letter", dpi=120)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(img, board.board_png((7, 5), 20, "letter", dpi=120))
    found, corners = cv2.findChessboardCorners(img, (7, 5))
    assert found and len(corners) == 35


def test_write_png_rgb_and_rgba(tmp_path):
    rng = np.random.default_rng(0)
    for shape in [(5, 7), (5, 7, 3), (3, 4, 4), (3, 4, 2)]:
        a = rng.integers(0, 256, shape, dtype=np.uint8)
        p = board.write_png(tmp_path / "x.png", a)
        decoded, chunks = decode_png(p.read_bytes())
        assert np.array_equal(decoded, a)
        assert b"pHYs" not in chunks
    with pytest.raises(ValueError, match="uint8"):
        board.write_png(tmp_path / "y.png", np.zeros((3, 3), np.float32))
    with pytest.raises(ValueError, match="shape"):
        board.write_png(tmp_path / "y.png", np.zeros((3, 3, 5), np.uint8))
    assert not (tmp_path / "y.png").exists()


# ------------------------------------------------------------- write_board


def test_write_board_formats_and_atomicity(tmp_path):
    for suffix in (".pdf", ".svg", ".png", ".PDF"):
        p = board.write_board(tmp_path / f"board{suffix}", (9, 6), 25.0, dpi=72)
        assert p.exists() and p.stat().st_size > 0
    assert (tmp_path / "board.pdf").read_bytes() == board.board_pdf((9, 6), 25.0)
    assert (tmp_path / "board.svg").read_text() == board.board_svg((9, 6), 25.0)
    parse_pdf((tmp_path / "board.PDF").read_bytes())
    # A failing write leaves the previous file untouched and no temp file.
    before = (tmp_path / "board.pdf").read_bytes()
    with pytest.raises(ValueError, match="square_mm"):
        board.write_board(tmp_path / "board.pdf", (9, 6), 80.0)
    assert (tmp_path / "board.pdf").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["board.PDF", "board.pdf", "board.png", "board.svg"]


def test_write_board_missing_directory(tmp_path):
    path = tmp_path / "nope" / "board.pdf"
    with pytest.raises(FileNotFoundError, match="nope"):
        board.write_board(path, (9, 6), 25.0)


@pytest.mark.parametrize("name", ["board.jpg", "board", "board.pdf.txt"])
def test_write_board_refuses_unknown_suffix(tmp_path, name):
    path = tmp_path / name
    with pytest.raises(ValueError) as e:
        board.write_board(path, (9, 6), 25.0)
    assert str(path) in str(e.value) and ".pdf" in str(e.value)
    assert not path.exists()


# ------------------------------------------------------------------ errors


def test_too_large_board_names_argument_and_largest_square():
    best = board.largest_square_mm((9, 6), "A4")
    assert best == pytest.approx(min(267 / 10, 190 / 7))  # the board turned on a portrait page
    board.board_layout((9, 6), best, "A4")  # the largest square fits
    with pytest.raises(ValueError) as e:
        board.board_pdf((9, 6), 30.0, "A4")
    msg = str(e.value)
    assert "square_mm=30" in msg and "largest square that fits is 26.7 mm" in msg
    assert "smaller square_mm" in msg
    with pytest.raises(ValueError, match="largest square"):
        board.board_svg((40, 40), 10, "letter")


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(pattern=(1, 6)), "at least 2"),
        (dict(pattern=(9,)), "pattern"),
        (dict(pattern="9 by 6"), "pattern"),
        (dict(pattern=(9.5, 6)), "pattern"),
        (dict(pattern=(True, 6)), "pattern"),
        (dict(square_mm=0), "square_mm"),
        (dict(square_mm=-3), "square_mm"),
        (dict(square_mm=float("nan")), "square_mm"),
        (dict(square_mm="25 furlongs"), "square_mm"),
        (dict(square_mm=None), "square_mm"),
        (dict(square_mm=1e-300), "under the 0.01 mm of a printer's dot"),
        (dict(square_mm="0.005mm"), "is 0.005 mm, under the 0.01 mm"),
        (dict(page="A5"), "page"),
        (dict(page=(100, -1)), "page"),
        (dict(dpi=0), "dpi"),
        (dict(dpi=float("inf")), "dpi"),
        (dict(dpi="300"), "dpi"),
        (dict(dpi=2400), "too high"),
    ],
)
def test_bad_arguments(kwargs, match):
    args = dict(pattern=(9, 6), square_mm=20.0, page="A4", dpi=50)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        board.board_png(**args)


def test_string_arguments():
    a = board.board_layout("9x6", "2.5cm", "a4")
    b = board.board_layout((9, 6), 25.0, "A4")
    assert a == dataclasses.replace(b, label=a.label)  # the same board; the label states the unit given
    assert a.label[0].replace("2.5 cm (25 mm)", "25 mm") == b.label[0]
    assert board.board_layout((9, 6), "1in", (300, 400)).square_mm == 25.4


def test_a_label_line_too_long_for_the_page_is_split():
    # the ruler's sentence goes on a line of its own where the two would run off the page
    for pattern in ((9, 6), (6, 9)):                               # landscape, portrait: two lines
        short = board.board_layout(pattern, 25, "A4").label
        assert len(short) == 2 and short[1].startswith("Check with a ruler: 200 mm from the first")
    lay = board.board_layout((6, 9), "1.3123456789012cm", "A4")   # portrait: 190 mm between the margins
    assert lay.label[0].endswith("square 1.3123456789012 cm (13.1235 mm).")
    assert lay.label[1] == "Print at 100% scale (no fit-to-page)."
    assert lay.label[2].startswith("Check with a ruler: 10.4987654312 cm (104.9877 mm) from the first")
    width = max(len(t) for t in lay.label) * 0.52 * board.FONT_PT / board.PT_PER_MM
    assert lay.label_x_mm + width <= lay.page_w_mm - board.MARGIN_MM
    svg = ET.fromstring(board.board_svg((6, 9), "1.3123456789012cm", "A4"))
    lines = [t for t in svg.iter("{http://www.w3.org/2000/svg}text")]
    assert [t.text for t in lines] == list(lay.label)
    assert float(lines[2].get("y")) <= lay.page_h_mm - 2.0   # on the page


@pytest.mark.parametrize("dpi", [60, 150, 300])
def test_png_label_stays_inside_the_margin(dpi):
    # the PNG's monospaced glyphs are wider than Helvetica's: they shrink to keep the line on the page
    for pattern, square in (((6, 9), 25), ((6, 9), "1.3123456789012cm"), ((9, 6), "0.51234567891234in")):
        lay = board.board_layout(pattern, square, "A4")
        img = board.board_png(pattern, square, "A4", dpi=dpi)
        px = dpi / 25.4
        rows = img[round((lay.y0_mm + lay.board_h_mm + 1) * px):]          # below the board: the label
        ink = np.flatnonzero((rows == 0).any(axis=0))
        assert len(ink) and ink.max() < (lay.page_w_mm - board.MARGIN_MM) * px, (pattern, square, dpi)
