"""Chessboard detection: camcal against OpenCV's two detectors, side by side.

All in one run, one process, on the same images:

* camcal: ``camcal.detect_chessboard`` (one call per image; single-threaded
  per image; ``RAYON_NUM_THREADS=1`` is set before the import all the same);
* OpenCV classic: ``cv2.findChessboardCorners`` with
  ``CALIB_CB_ADAPTIVE_THRESH | CALIB_CB_NORMALIZE_IMAGE``, then, when found,
  ``cv2.cornerSubPix`` (11x11 window, zero zone (-1, -1), EPS+COUNT 30 /
  0.001), timed together;
* OpenCV classic + FAST_CHECK: the same with ``CALIB_CB_FAST_CHECK`` added,
  as OpenCV users do to reject images without a board quickly;
* OpenCV SB: ``cv2.findChessboardCornersSB`` with
  ``CALIB_CB_EXHAUSTIVE | CALIB_CB_ACCURACY``.

OpenCV runs with ``cv2.setNumThreads(1)``. Input images are 8-bit gray.

Rendered sets (``camcal.synth.render_chessboard``, exact ground truth): a
9x6 board (30 mm squares) at random poses from ``camcal.synth.random_poses``
(tilt up to 50 degrees, any roll, board 1/3 to 5/6 of the image width), a
pinhole camera with f = 0.9 x width and mild barrel distortion (k1 = -0.10,
k2 = 0.02), Gaussian blur sigma 0.5-1.5 px, noise sigma 1-4 gray levels,
illumination gradient 0-0.3, textured background; 640x480 (20 images),
1920x1080 (10) and 4000x3000 (5; SB on the first 3 only, ~15 s each).
Negatives at 640x480: uniform noise, the renderer's textured background with
the board out of view, blank gray.

Timing: wall time of each call (``time.perf_counter``); for each image the
minimum over repetitions (3 at 640x480, 2 at 1080p and 12 MP; SB once),
detectors interleaved image by image so a change of the machine's load hits
all alike; then the median over images. Ratios are camcal's median over the
peer's median, over the images *both* found (positives) or over all images
(negatives).

Accuracy: each detection's corners are matched to the true corners by
nearest neighbour; a detection whose match is not one-to-one or has a corner
more than 2 px off counts as *wrong* (not found). RMS corner error is pooled
over the images that camcal, classic and SB all found. camcal's ids are also
checked against the truth (the documented canonical order: for a 9x6 board
the colour-fixed origin, here the identity).

Real photos (``../shared/data`` beside the checkout, skipped if absent):
detection counts of the three detectors, and the median distance between
camcal's and SB's corners on images both found.

Usage:  python3 bench/bench_detect.py [--quick]
Prints markdown tables (machine, date, load average) for docs/benchmarks.md.
"""

import os

os.environ.setdefault("RAYON_NUM_THREADS", "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import camcal  # noqa: E402
from camcal import synth  # noqa: E402

cv2.setNumThreads(1)

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
PATTERN = (9, 6)
SQUARE = 0.03
DIST = np.array([-0.10, 0.02, 0.0, 0.0, 0.0])
CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
SB_FLAGS = cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY
SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 0.001)
REAL_SETS = [("gopro_wide", (8, 6)), ("wide_11x8", (11, 8)), ("boofcv_sony_chess", (4, 6))]
DETECTORS = ["camcal", "classic", "classic+FC", "SB"]


def camera(size):
    w, h = size
    f = 0.9 * w
    return np.array([[f, 0.0, (w - 1) / 2 + 0.013 * w], [0.0, f, (h - 1) / 2 - 0.011 * h], [0.0, 0.0, 1.0]])


# --- detectors: each returns (N, 2) corners or None --------------------------------------

def run_camcal(img, pattern):
    d = camcal.detect_chessboard(img, pattern)
    return None if d is None else d


def run_classic(img, pattern, fast=False):
    flags = CLASSIC_FLAGS | (cv2.CALIB_CB_FAST_CHECK if fast else 0)
    ok, c = cv2.findChessboardCorners(img, pattern, flags=flags)
    if not ok:
        return None
    c = cv2.cornerSubPix(img, c, (11, 11), (-1, -1), SUBPIX)
    return c.reshape(-1, 2).astype(np.float64)


def run_sb(img, pattern):
    ok, c = cv2.findChessboardCornersSB(img, pattern, flags=SB_FLAGS)
    return c.reshape(-1, 2).astype(np.float64) if ok else None


RUNNERS = {
    "camcal": run_camcal,
    "classic": run_classic,
    "classic+FC": lambda img, p: run_classic(img, p, fast=True),
    "SB": run_sb,
}


def timed(fn, img, pattern, reps):
    """Minimum wall time and minimum process CPU time over ``reps`` calls."""
    best, best_cpu, out = float("inf"), float("inf"), None
    for _ in range(reps):
        c = time.process_time()
        t = time.perf_counter()
        out = fn(img, pattern)
        best = min(best, time.perf_counter() - t)
        best_cpu = min(best_cpu, time.process_time() - c)
    return (best, best_cpu), out


def corners_of(result):
    if result is None:
        return None
    return result.corners if hasattr(result, "corners") else result


def match_errors(found, truth, tol=2.0):
    """Nearest-neighbour errors (N,) of a detection against the truth, or None
    if the match is not one-to-one or some corner is more than ``tol`` off."""
    if found is None or len(found) != len(truth):
        return None
    d = np.linalg.norm(found[:, None, :] - truth[None, :, :], axis=2)
    nn = d.argmin(axis=1)
    err = d[np.arange(len(found)), nn]
    if len(set(nn.tolist())) != len(truth) or err.max() > tol:
        return None
    return err


def ids_identity(det, truth, pattern, tol=1.0):
    """camcal ids map to the true corners by the identity (the colour-fixed
    canonical order for a board with exactly one even dimension)."""
    cols, _ = pattern
    k = det.ids[:, 1] * cols + det.ids[:, 0]
    return bool(np.all(np.linalg.norm(det.corners - truth[k], axis=1) < tol))


# --- data ---------------------------------------------------------------------------------

def rendered_set(size, count, seed):
    K = camera(size)
    rvecs, tvecs = synth.random_poses(PATTERN, SQUARE, size, K, DIST, count, max_tilt=50.0, seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        look = dict(blur=rng.uniform(0.5, 1.5), noise=rng.uniform(1.0, 4.0), gradient=rng.uniform(0.0, 0.3),
                    gradient_angle=rng.uniform(0, 2 * np.pi))
        img, c = synth.render_chessboard(PATTERN, SQUARE, size, K, DIST, rvecs[i], tvecs[i], background="texture",
                                         seed=seed * 100 + i, **look)
        out.append((img, c))
    return out


def negative_set(count, seed):
    size = (640, 480)
    K = camera(size)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        out.append(("noise", rng.integers(0, 256, (480, 640), dtype=np.uint8)))
    for i in range(count):
        img, _ = synth.render_chessboard(PATTERN, SQUARE, size, K, DIST, [0, 0, 0], [50.0, 0, 1.0],
                                         background="texture", noise=rng.uniform(1, 4), blur=rng.uniform(0.5, 1.5),
                                         seed=seed * 100 + i)
        out.append(("texture", img))
    for i in range(max(2, count // 2)):
        out.append(("blank", np.full((480, 640), int(rng.integers(40, 220)), np.uint8)))
    return out


# --- measurement --------------------------------------------------------------------------

def measure_positive(name, images, reps, sb_limit):
    rows = {k: [] for k in DETECTORS}  # per image: (time, errors or None)
    ids_ok = 0
    for i, (img, truth) in enumerate(images):
        for det in DETECTORS:
            if det == "SB" and i >= sb_limit:
                rows[det].append(None)
                continue
            t, res = timed(RUNNERS[det], img, PATTERN, 1 if det == "SB" else reps)
            err = match_errors(corners_of(res), truth)
            if det == "camcal" and err is not None and ids_identity(res, truth, PATTERN):
                ids_ok += 1
            rows[det].append((t[0], err, t[1]))
        sys.stderr.write(f"  {name} {i + 1}/{len(images)}\n")
    return rows, ids_ok


def median_ms(values):
    return 1000 * statistics.median(values) if values else float("nan")


def ratio(rows, a, b):
    """median time of a over median time of b, over images both found."""
    both = [i for i, (ra, rb) in enumerate(zip(rows[a], rows[b])) if ra and rb and ra[1] is not None and rb[1] is not None]
    if not both:
        return float("nan"), 0
    return statistics.median(rows[a][i][0] for i in both) / statistics.median(rows[b][i][0] for i in both), len(both)


def ratio_cpu(rows, a, b):
    """As :func:`ratio`, with process CPU time (one thread each: less disturbed by other jobs)."""
    both = [i for i, (ra, rb) in enumerate(zip(rows[a], rows[b])) if ra and rb and ra[1] is not None and rb[1] is not None]
    if not both:
        return float("nan")
    return statistics.median(rows[a][i][2] for i in both) / statistics.median(rows[b][i][2] for i in both)


def ratio_all(rows, a, b):
    """median time of a over median time of b, over all images b ran on."""
    idx = [i for i, rb in enumerate(rows[b]) if rb]
    return statistics.median(rows[a][i][0] for i in idx) / statistics.median(rows[b][i][0] for i in idx)


def pooled_rms(rows, det, common):
    e = np.concatenate([rows[det][i][1] for i in common]) if common else np.array([np.nan])
    return float(np.sqrt(np.mean(e ** 2)))


def fmt_ms(ms):
    return f"{ms / 1000:.2f} s" if ms >= 1000 else f"{ms:.1f} ms" if ms >= 10 else f"{ms:.2f} ms"


def real_counts():
    out = []
    for folder, pattern in REAL_SETS:
        d = SHARED / folder
        if not d.is_dir():
            continue
        paths = sorted(p for p in d.iterdir() if p.suffix.lower() in (".jpg", ".png"))
        n = {k: 0 for k in ["camcal", "classic", "SB"]}
        dists = []
        for p in paths:
            img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
            c = camcal.detect_chessboard(img, pattern)
            cl = run_classic(img, pattern)
            sb = run_sb(img, pattern)
            n["camcal"] += c is not None
            n["classic"] += cl is not None
            n["SB"] += sb is not None
            if c is not None and sb is not None:
                dd = np.linalg.norm(c.corners[:, None] - sb[None], axis=2).min(1)
                dists.append(float(np.median(dd)))
            sys.stderr.write(f"  {folder} {p.name}\n")
        out.append((folder, pattern, len(paths), n, statistics.median(dists) if dists else float("nan")))
    return out


def machine():
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True).stdout.strip()
    except OSError:
        commit = "?"
    try:
        built = datetime.datetime.fromtimestamp(Path(camcal._camcal.__file__).stat().st_mtime, datetime.timezone.utc)
        built = f"the build installed at {built:%H:%M} UTC"
    except (AttributeError, OSError):
        built = "installed build"
    return (f"{os.cpu_count()} cores (`nproc`), {cpu} (as /proc/cpuinfo names it), Python "
            f"{platform.python_version()}, numpy {np.__version__}, OpenCV {cv2.__version__}, camcal "
            f"{camcal.__version__} ({built}; checkout at commit {commit})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few images per set (smoke test)")
    args = ap.parse_args()
    t_start = time.perf_counter()
    info = machine()  # now: the build that is loaded (another job may reinstall camcal during the run)
    load0 = os.getloadavg()
    q = args.quick
    sets = [  # name, size, count, reps, SB images
        ("640x480", (640, 480), 4 if q else 20, 3, 4 if q else 20),
        ("1920x1080", (1920, 1080), 2 if q else 10, 2, 2 if q else 10),
        ("4000x3000", (4000, 3000), 1 if q else 5, 2, 1 if q else 3),
    ]
    results = []
    for name, size, count, reps, sb_limit in sets:
        t = time.perf_counter()
        images = rendered_set(size, count, seed=len(results) + 1)
        sys.stderr.write(f"rendered {name}: {count} images in {time.perf_counter() - t:.1f} s\n")
        rows, ids_ok = measure_positive(name, images, reps, sb_limit)
        results.append((name, count, sb_limit, rows, ids_ok))
        del images

    negs = negative_set(2 if q else 10, seed=7)
    neg_rows = {k: [] for k in DETECTORS}
    neg_false = {k: 0 for k in DETECTORS}
    neg_hits = {k: [] for k in DETECTORS}
    neg_cpu = {k: [] for k in DETECTORS}
    for kind, img in negs:
        for det in DETECTORS:
            t, res = timed(RUNNERS[det], img, PATTERN, 1 if det == "SB" else 3)
            neg_rows[det].append(t[0])
            neg_cpu[det].append(t[1])
            neg_false[det] += res is not None
            neg_hits[det].append(res is not None)
    real = real_counts()
    load1 = os.getloadavg()
    total = time.perf_counter() - t_start

    now = datetime.datetime.now(datetime.timezone.utc)
    print(f"Machine: {info}. Date: {now:%Y-%m-%d, %H:%M} UTC. 1-minute load average "
          f"{load0[0]:.1f} at the start, {load1[0]:.1f} at the end (2 cores; other jobs were running). "
          f"Total run time {total:.0f} s.\n")

    print("Median time per image (one thread each) and detection rate (found with the right corners / images; "
          "SB on fewer images at 12 MP):\n")
    print("| set | images | camcal | classic | classic+FC | SB | camcal / classic | camcal / classic+FC | "
          "camcal / SB | found camcal | found classic | found classic+FC | found SB |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    summary = {}
    for name, count, sb_limit, rows, ids_ok in results:
        med = {d: median_ms([r[0] for r in rows[d] if r]) for d in DETECTORS}
        found = {d: sum(1 for r in rows[d] if r and r[1] is not None) for d in DETECTORS}
        rat = {d: ratio(rows, "camcal", d) for d in ["classic", "classic+FC", "SB"]}
        summary[name] = (rat, rows)
        n = {d: (sb_limit if d == "SB" else count) for d in DETECTORS}
        print(f"| {name} | {count} | " + " | ".join(fmt_ms(med[d]) for d in DETECTORS) + " | "
              + " | ".join(f"{rat[d][0]:.3f}x" for d in ["classic", "classic+FC", "SB"]) + " | "
              + " | ".join(f"{found[d]}/{n[d]}" for d in DETECTORS) + " |")
    for kind in dict.fromkeys(k for k, _ in negs):
        idx = [i for i, (k, _) in enumerate(negs) if k == kind]
        mk = {d: median_ms([neg_rows[d][i] for i in idx]) for d in DETECTORS}
        fk = {d: sum(neg_hits[d][i] for i in idx) for d in DETECTORS}
        print(f"| no board: {kind}, 640x480 | {len(idx)} | " + " | ".join(fmt_ms(mk[d]) for d in DETECTORS) + " | "
              + " | ".join(f"{mk['camcal'] / mk[d]:.3f}x" for d in ["classic", "classic+FC", "SB"]) + " | "
              + " | ".join(f"{fk[d]}/{len(idx)} false" for d in DETECTORS) + " |")
    medn = {d: median_ms(neg_rows[d]) for d in DETECTORS}
    nneg = len(negs)
    print(f"| no board, all, 640x480 | {nneg} | " + " | ".join(fmt_ms(medn[d]) for d in DETECTORS) + " | "
          + " | ".join(f"{medn['camcal'] / medn[d]:.3f}x" for d in ["classic", "classic+FC", "SB"]) + " | "
          + " | ".join(f"{neg_false[d]}/{nneg} false" for d in DETECTORS) + " |")
    kinds = {}
    for kind, _ in negs:
        kinds[kind] = kinds.get(kind, 0) + 1
    print(f"\nNegatives: " + ", ".join(f"{v} {k}" for k, v in kinds.items()) + ". Ratios on positives over the "
          "images both detectors found; on negatives over all.\n")

    print("RMS corner error against ground truth (px), pooled over the images all of camcal, classic and SB "
          "found; camcal's ids checked against the truth:\n")
    print("| set | images (all found) | camcal | classic + cornerSubPix | SB + ACCURACY | camcal / SB | "
          "camcal / SB, images both found (n) | camcal ids = truth |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    rms_ratio = {}
    for name, count, sb_limit, rows, ids_ok in results:
        common = [i for i in range(count) if all(rows[d][i] and rows[d][i][1] is not None
                                                 for d in ["camcal", "classic", "SB"])]
        r = {d: pooled_rms(rows, d, common) for d in ["camcal", "classic", "SB"]}
        ncam = sum(1 for x in rows["camcal"] if x and x[1] is not None)
        both = [i for i in range(count) if all(rows[d][i] and rows[d][i][1] is not None for d in ["camcal", "SB"])]
        rb = pooled_rms(rows, "camcal", both) / pooled_rms(rows, "SB", both)
        rms_ratio[name] = rb
        print(f"| {name} | {len(common)} | {r['camcal']:.4f} | {r['classic']:.4f} | {r['SB']:.4f} | "
              f"{r['camcal'] / r['SB']:.2f}x | {rb:.2f}x ({len(both)}) | {ids_ok}/{ncam} |")

    if real:
        print("\nReal photos (`../shared/data`), boards found:\n")
        print("| set | pattern | images | camcal | classic | SB | camcal vs SB corners (median px) |")
        print("|---|---|---:|---:|---:|---:|---:|")
        for folder, pattern, n, c, dist in real:
            print(f"| {folder} | {pattern[0]}x{pattern[1]} | {n} | {c['camcal']} | {c['classic']} | {c['SB']} | "
                  f"{dist:.3f} |")

    def verdict(ok):
        return "**met**" if ok else "**missed**"

    print("\n| target (issue 3) | result |")
    print("|---|---|")
    for name in ["640x480", "4000x3000"]:
        if name in rms_ratio:
            print(f"| RMS <= 0.9x SB at {name} (images both found) | {verdict(rms_ratio[name] <= 0.9)}: "
                  f"{rms_ratio[name]:.2f}x |")
    for name, bound in [("640x480", 0.5), ("4000x3000", 0.1)]:
        if name in summary:
            rt, nboth = summary[name][0]["classic"]
            ra = ratio_all(summary[name][1], "camcal", "classic")
            rc = ratio_cpu(summary[name][1], "camcal", "classic")
            print(f"| time <= {bound}x classic at {name}, found | {verdict(rt <= bound)}: {rt:.3f}x over the {nboth} "
                  f"images both found ({ra:.3f}x over all images; CPU time {rc:.3f}x) |")
    rneg = medn["camcal"] / medn["classic"]
    rneg_fc = medn["camcal"] / medn["classic+FC"]
    rneg_cpu = median_ms(neg_cpu["camcal"]) / median_ms(neg_cpu["classic"])
    print(f"| time <= 0.05x classic, no board | {verdict(rneg <= 0.05)}: {rneg:.3f}x "
          f"(CPU time {rneg_cpu:.3f}x; against classic+FAST_CHECK: {rneg_fc:.3f}x) |")
    for folder, pattern, n, c, _ in real:
        best = max(c["classic"], c["SB"])
        print(f"| {folder}: camcal >= better OpenCV ({best}/{n}) | {verdict(c['camcal'] >= best)}: "
              f"{c['camcal']}/{n} |")


if __name__ == "__main__":
    main()
