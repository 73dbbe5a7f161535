"""Calibration from correspondences: camcal.calibrate against cv2.calibrateCamera.

Both run on the SAME synthetic point sets, side by side, in one process:
a 9x6 board (54 points a view), a brown5 camera, random well-conditioned
poses (tilts up to ~35 degrees, board filling a good part of the 640x480
image), Gaussian noise 0.3 px, with 10, 20, 100 and 1000 views.

For each size it reports the median wall time over several repetitions,
the ratio OpenCV / camcal, the final RMS of both, and camcal's 1000-view
time divided by its 100-view time. It prints a markdown table ready to paste
into docs/benchmarks.md, with the machine and the date.

OpenCV is timed with its default termination criteria (COUNT+EPS, 30
iterations, DBL_EPSILON). camcal runs with its default settings (up to 500
iterations per stage, relative cost tolerance 1e-13, step tolerance 1e-13),
i.e. to tighter convergence than OpenCV (it still takes fewer than 30 LM
iterations in total here, so an iteration cap of 30 changes nothing).
Repetitions of camcal and OpenCV are interleaved, so that a change of the
machine's load hits both alike; median and minimum are both reported.

OpenCV versions whose solver is dense in all 15 + 6n parameters take a very
long time at 1000 views (OpenCV 5.1 scaled about linearly here), so OpenCV
at 1000 views is measured last (up to 3 times), in a background
thread with a cap (``--cap``, default 150 s); past the cap it is reported as
"> cap s" and the process exits without waiting for it. ``--budget`` (default
150 s) bounds the rest of the run by cutting repetitions.

``--single-thread`` runs both on one thread (RAYON_NUM_THREADS=1,
cv2.setNumThreads(1)); then process CPU time is a measure that a busy machine
disturbs much less than wall time, and the table shows CPU-time ratios too.

Usage:  python3 bench/bench_calibrate.py [--cap SECONDS] [--budget SECONDS] [--single-thread] [--quick]
"""

import argparse
import datetime
import os
import platform
import statistics
import subprocess
import sys
import threading
import time

if "--single-thread" in sys.argv:
    # Must precede the first use of rayon's global pool (the camcal import).
    os.environ["RAYON_NUM_THREADS"] = "1"

import numpy as np
import cv2

import camcal

if "--single-thread" in sys.argv:
    cv2.setNumThreads(1)

K_TRUE = np.array([[812.5, 0.0, 318.4], [0.0, 808.25, 243.7], [0.0, 0.0, 1.0]])
DIST_TRUE = np.array([-0.21, 0.07, 0.0011, -0.0007, -0.02])
SIZE = (640, 480)
PATTERN = (9, 6)
SQUARE = 0.03
NOISE = 0.3
SIZES = (10, 20, 100, 1000)
# Repetitions per size (camcal, OpenCV); 1000 views: few, OpenCV once.
REPS = {10: (31, 31), 20: (31, 31), 100: (11, 11), 1000: (5, 3)}
OPENCV_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, np.finfo(float).eps)


def rot(axis, a):
    c, s = np.cos(a), np.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def random_views(n, rng, board):
    """n views of the board: tilt <= 35 deg, roll <= 20 deg, all corners at
    least 10 px inside the image, board spanning >= ~40% of the width."""
    centre = board.mean(axis=0)
    obj, img = [], []
    while len(obj) < n:
        tilt = np.deg2rad(rng.uniform(0, 35))
        phi = rng.uniform(0, 2 * np.pi)  # direction of the tilt axis
        R = rot("z", rng.uniform(-np.deg2rad(20), np.deg2rad(20)))
        R = rot("x", tilt * np.cos(phi)) @ rot("y", tilt * np.sin(phi)) @ R
        z = rng.uniform(0.28, 0.45)
        c_img = np.array([rng.uniform(200, 440), rng.uniform(160, 320)])
        ray = np.linalg.solve(K_TRUE, [c_img[0], c_img[1], 1.0])
        t = ray * z - R @ centre
        rvec = cv2.Rodrigues(R)[0].ravel()
        uv = camcal.project_points(board, rvec, t, K_TRUE, DIST_TRUE)
        if not np.all(np.isfinite(uv)):
            continue
        if (uv[:, 0].min() < 10 or uv[:, 1].min() < 10 or uv[:, 0].max() > SIZE[0] - 11
                or uv[:, 1].max() > SIZE[1] - 11):
            continue
        if uv[:, 0].max() - uv[:, 0].min() < 0.4 * SIZE[0]:
            continue
        obj.append(board)
        img.append(uv + rng.normal(0.0, NOISE, uv.shape))
    return obj, img


def time_it(fn, reps):
    times, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, out


def machine():
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
    except OSError:
        nproc = str(os.cpu_count())
    return {
        "nproc": nproc,
        "cpu": cpu,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "camcal": getattr(camcal, "__version__", "?"),
        "cv_threads": cv2.getNumThreads(),
        "rayon": os.environ.get("RAYON_NUM_THREADS", f"unset (rayon default = {os.cpu_count()} logical CPUs)"),
        "blas_env": {k: os.environ[k] for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                                                 "OPENBLAS_CORETYPE") if k in os.environ},
    }


def fmt_t(t):
    if t >= 1.0:
        return f"{t:.2f} s"
    return f"{t * 1e3:.1f} ms"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cap", type=float, default=150.0, help="cap on the OpenCV 1000-view run, s")
    ap.add_argument("--budget", type=float, default=150.0,
                    help="soft limit on the whole run, s (fewer repetitions past it)")
    ap.add_argument("--single-thread", action="store_true",
                    help="camcal and OpenCV on one thread each; also report CPU-time ratios")
    ap.add_argument("--quick", action="store_true", help="sizes 10, 20, 100 only")
    args = ap.parse_args()
    sizes = SIZES[:3] if args.quick else SIZES
    m = machine()
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"# camcal.calibrate vs cv2.calibrateCamera ({date})")
    print(f"machine: nproc={m['nproc']}, CPU: {m['cpu']}; Python {m['python']}, numpy {m['numpy']}, "
          f"OpenCV {m['opencv']}, camcal {m['camcal']}")
    print(f"threads{' (--single-thread)' if args.single_thread else ''}: OpenCV cv2.getNumThreads()={m['cv_threads']}; camcal rayon RAYON_NUM_THREADS={m['rayon']}; "
          f"BLAS env {m['blas_env'] or 'none'} (neither library uses numpy's BLAS in its solver)")
    print("termination: OpenCV default criteria (COUNT+EPS, 30, DBL_EPSILON); camcal default settings "
          "(<= 500 LM iterations per stage, cost tol 1e-13, step tol 1e-13): camcal runs to tighter "
          "convergence by default.")
    sys.stdout.flush()

    load_before = os.getloadavg()
    rng = np.random.default_rng(20261214)
    board = np.asarray(camcal.board_points(PATTERN, SQUARE), dtype=np.float64)
    assert board.shape == (54, 3)
    data = {n: random_views(n, rng, board) for n in sizes}

    # Sanity: camcal's projection agrees with OpenCV's on the true camera.
    o, i = data[sizes[0]]
    R = rot("x", 0.3) @ rot("y", -0.2)
    rv, tv = cv2.Rodrigues(R)[0].ravel(), np.array([-0.1, -0.08, 0.4])
    uv_cc = camcal.project_points(board, rv, tv, K_TRUE, DIST_TRUE)
    uv_cv = cv2.projectPoints(board, rv, tv, K_TRUE, DIST_TRUE)[0].reshape(-1, 2)
    assert np.abs(uv_cc - uv_cv).max() < 1e-9, "projection conventions differ"

    def run_cc(n, **kw):
        o, i = data[n]
        return lambda: camcal.calibrate(o, i, SIZE, model="brown5", **kw)

    def run_cv(n):
        o, i = data[n]
        o32 = [x.astype(np.float32) for x in o]
        i32 = [x.astype(np.float32).reshape(-1, 1, 2) for x in i]
        return lambda: cv2.calibrateCamera(o32, i32, SIZE, None, None, criteria=OPENCV_CRITERIA)

    rows = {}
    # Warm up both (first-call overheads, thread-pool start).
    run_cc(sizes[0])()
    run_cv(sizes[0])()
    budget_end = time.perf_counter() + args.budget
    for n in sizes:
        rc, rv_ = REPS[n]
        cc, cv = run_cc(n), run_cv(n)
        t_cc, t_cv, cal, out = [], [], None, None
        c_cc, c_cv = [], []
        # Interleaved repetitions: a change of machine load hits both alike.
        for k in range(max(rc, rv_)):
            if k > 0 and time.perf_counter() > budget_end:
                break
            if k < rc:
                c0, t0 = time.process_time(), time.perf_counter()
                cal = cc()
                t_cc.append(time.perf_counter() - t0)
                c_cc.append(time.process_time() - c0)
            if k < rv_ and not (n == 1000):
                c0, t0 = time.process_time(), time.perf_counter()
                out = cv()
                t_cv.append(time.perf_counter() - t0)
                c_cv.append(time.process_time() - c0)
        rows[n] = {"cc": statistics.median(t_cc), "cc_min": min(t_cc), "cc_n": len(t_cc), "cc_rms": cal.rms,
                   "cc_cpu": statistics.median(c_cc),
                   "cc_it": cal.iterations, "cc_fx_err": abs(cal.K[0, 0] - K_TRUE[0, 0])}
        if t_cv:
            rows[n].update(cv=statistics.median(t_cv), cv_min=min(t_cv), cv_n=len(t_cv), cv_rms=out[0], cv_cpu=statistics.median(c_cv),
                           cv_capped=False, cv_fx_err=abs(out[1][0, 0] - K_TRUE[0, 0]))
        print(f"  {n:5d} views: camcal median {fmt_t(rows[n]['cc'])} min {fmt_t(rows[n]['cc_min'])} "
              f"(n={len(t_cc)}, {cal.iterations} LM it, rms {cal.rms:.6f}, |fx-true| {rows[n]['cc_fx_err']:.3f})"
              + (f"; OpenCV median {fmt_t(rows[n]['cv'])} min {fmt_t(rows[n]['cv_min'])} (n={len(t_cv)}, "
                 f"rms {rows[n]['cv_rms']:.6f}, |fx-true| {rows[n]['cv_fx_err']:.3f})" if t_cv else ""),
              flush=True)

    if 1000 in rows:
        # OpenCV 1000 views: last, nothing else running, each run capped; a
        # second and third run only if the first was quick.
        result = {"t": [], "c": []}
        fn = run_cv(1000)

        def worker():
            for k in range(3):
                c0, t0 = time.process_time(), time.perf_counter()
                out = fn()
                result["t"].append(time.perf_counter() - t0)
                result["c"].append(time.process_time() - c0)
                result["out"] = out
                if sum(result["t"]) > args.cap / 3 or time.perf_counter() > budget_end:
                    break
            result["done"] = True

        th = threading.Thread(target=worker, daemon=True)
        th.start()
        th.join(args.cap)
        if result["t"]:
            out = result["out"]
            rows[1000].update(cv=statistics.median(result["t"]), cv_min=min(result["t"]), cv_n=len(result["t"]),
                              cv_cpu=statistics.median(result["c"]), cv_rms=out[0], cv_capped=False, cv_fx_err=abs(out[1][0, 0] - K_TRUE[0, 0]))
        else:
            rows[1000].update(cv=args.cap, cv_min=args.cap, cv_n=0, cv_rms=float("nan"), cv_capped=True,
                              cv_fx_err=float("nan"))
        r = rows[1000]
        print("   1000 views: OpenCV " + (f"> {args.cap:.0f} s (capped)" if r["cv_capped"] else
              f"median {fmt_t(r['cv'])} min {fmt_t(r['cv_min'])} (n={r['cv_n']}, rms {r['cv_rms']:.6f}, "
              f"|fx-true| {r['cv_fx_err']:.3f})"), flush=True)
    load_after = os.getloadavg()

    print()
    print(f"Machine: {m['nproc']} cores (`nproc`), {m['cpu']}; Python {m['python']}, numpy {m['numpy']}, "
          f"OpenCV {m['opencv']} (cv2.getNumThreads() = {m['cv_threads']}), camcal rayon threads: "
          f"{m['rayon']}. Date: {date}.")
    print()
    cpu = args.single_thread
    print("| views | points | OpenCV (median) | camcal (median) | OpenCV / camcal (median) "
          "| OpenCV / camcal (min) |" + (" OpenCV / camcal (CPU time) |" if cpu else "")
          + " RMS OpenCV (px) | RMS camcal (px) | camcal LM iterations |")
    print("|---:|---:|---:|---:|---:|---:|" + ("---:|" if cpu else "") + "---:|---:|---:|")
    for n in sizes:
        r = rows[n]
        if r["cv_capped"]:
            cv_s, ratio, ratio_min, cv_rms = f"> {args.cap:.0f} s", f"> {args.cap / r['cc']:.0f}x", \
                f"> {args.cap / r['cc_min']:.0f}x", "n/a"
            ratio_cpu = "n/a"
        else:
            cv_s, ratio = fmt_t(r["cv"]), f"{r['cv'] / r['cc']:.1f}x"
            ratio_min = f"{r['cv_min'] / r['cc_min']:.1f}x"
            ratio_cpu = f"{r['cv_cpu'] / r['cc_cpu']:.1f}x"
            cv_rms = f"{r['cv_rms']:.6f}"
        print(f"| {n} | {54 * n} | {cv_s} | {fmt_t(r['cc'])} | {ratio} | {ratio_min} "
              + (f"| {ratio_cpu} " if cpu else "") + f"| {cv_rms} | {r['cc_rms']:.6f} | {r['cc_it']} |")
    print()
    if 100 in rows and 1000 in rows:
        s = rows[1000]["cc"] / rows[100]["cc"]
        print(f"camcal 1000-view time / 100-view time: {s:.1f}x median wall"
              + (f", {rows[1000]['cc_cpu'] / rows[100]['cc_cpu']:.1f}x CPU time" if cpu else "")
              + f" (target <= 12x: {'met' if s <= 12 else 'MISSED'})")
    if 20 in rows:
        r20 = rows[20]["cv"] / rows[20]["cc"]
        print(f"OpenCV / camcal at 20 views: {r20:.1f}x median wall"
              + (f", {rows[20]['cv_cpu'] / rows[20]['cc_cpu']:.1f}x CPU time" if cpu else "")
              + f" (target >= 5x: {'met' if r20 >= 5 else 'MISSED'})")
    print("Repetitions per size (camcal/OpenCV), interleaved: "
          + ", ".join(f"{n}: {rows[n]['cc_n']}/{rows[n].get('cv_n', 0)}" for n in sizes)
          + f". Load average (1 min) before/after: {load_before[0]:.2f}/{load_after[0]:.2f}. OpenCV: default criteria (COUNT+EPS, 30, DBL_EPSILON); camcal: default settings, which run "
            "to tighter convergence (and include the covariance of all parameters).")
    sys.stdout.flush()
    if 1000 in rows and rows[1000]["cv_capped"]:
        os._exit(0)  # do not wait for the capped OpenCV thread


if __name__ == "__main__":
    main()
