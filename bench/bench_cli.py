"""Whole-command benchmark: `camcal calibrate` against an OpenCV script doing
the same job (read, findChessboardCorners + cornerSubPix, calibrateCamera,
write the model), on the same folder of photos, in one run.

Both run as fresh processes (interpreter start-up included), alternately,
several times, after one untimed run of each (it fills the file cache and
Python's bytecode cache: the children run without PYTHONDONTWRITEBYTECODE,
as an installed package has its bytecode, or camcal's time would include
compiling its modules from an editable install); the medians and their ratio
are printed with the machine and its load average (the machine has 2 cores:
compare only figures of one run).
``--split`` adds where camcal's time goes, from one more run with its stages
timed in-process (the median of ``--repeat`` such runs).

    python3 bench/bench_cli.py [--data ../shared/data/gopro_wide] [--pattern 8x6] [--repeat 3] [--split]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

OPENCV_SCRIPT = r'''
import sys, glob, os
import cv2, numpy as np
folder, cols, rows, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
files = sorted(f for f in glob.glob(os.path.join(folder, "*")) if f.lower().endswith((".jpg", ".jpeg", ".png")))
board = np.zeros((cols * rows, 3), np.float32)
board[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * 25.0
obj, img, size = [], [], None
crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
for f in files:
    g = cv2.imread(f, cv2.IMREAD_GRAYSCALE)
    size = g.shape[::-1]
    ok, c = cv2.findChessboardCorners(g, (cols, rows), cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok:
        c = cv2.cornerSubPix(g, c, (11, 11), (-1, -1), crit)
        obj.append(board)
        img.append(c)
rms, K, d, r, t = cv2.calibrateCamera(obj, img, size, None, None)
fs = cv2.FileStorage(out, cv2.FILE_STORAGE_WRITE)
fs.write("camera_matrix", K)
fs.write("distortion_coefficients", d)
fs.write("avg_reprojection_error", rms)
fs.release()
print(f"opencv: {len(obj)}/{len(files)} boards, rms {rms:.4f}, fx {K[0,0]:.2f}")
'''


# camcal calibrate with its stages timed: the functions of camcal.cli and
# camcal.judge wrapped, marks relative to the interpreter's start (taken
# from the parent's clock: argv[1] is the spawn time).
SPLIT_SCRIPT = r'''
import sys, time
spawn = float(sys.argv.pop(1))
marks = {"python start-up (interpreter, site)": time.time()}
import camcal.cli as cli
marks["camcal.cli imported"] = time.time()

def wrap(mod, name, key):
    f = getattr(mod, name)
    def g(*a, **k):
        marks.setdefault("> " + key, time.time())
        r = f(*a, **k)
        marks["< " + key] = time.time()
        return r
    setattr(mod, name, g)

imports = cli._calibrate_imports
def calibrate_imports(**k):
    imports(**k)
    import camcal.judge as judge, camcal.io as io, camcal.outliers as outliers
    wrap(judge, "calibrate_and_judge", "judge")
    wrap(outliers, "reject_outliers", "outliers")
    wrap(io, "save", "save")
cli._calibrate_imports = calibrate_imports
wrap(cli, "_calibrate_imports", "imports")
wrap(cli, "_detect", "detect")
code = cli.main(sys.argv[1:])
end = time.time()
t = {k: v - spawn for k, v in marks.items()}
print(repr({
    "start-up": t["python start-up (interpreter, site)"],
    "cli import, arguments": t["> detect"] - t["python start-up (interpreter, site)"],
    "reading + detecting (2 threads)": t["< detect"] - t["> detect"],
    "  of which numpy + camcal imports (main thread, overlapped)": t["< imports"] - t["> imports"],
    "calibration with outlier rejection": t["< outliers"] - t["> outliers"],
    "uncertainty, guidance, summary": (t["< judge"] - t["> judge"]) - (t["< outliers"] - t["> outliers"]),
    "writing the JSON": t["< save"] - t["> save"],
    "end of main": end - spawn,
}))
sys.stdout.flush()
import os
os._exit(code)
'''


def split(data, pattern, model, out, repeat):
    """Median over ``repeat`` runs of each stage of ``camcal calibrate`` (s)."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "split.py"
        script.write_text(SPLIT_SCRIPT)
        for _ in range(repeat):
            t0 = time.time()
            p = subprocess.run([sys.executable, str(script), repr(t0), "calibrate", data, "--pattern", pattern,
                                "--square", "25mm", "--model", model, "-o", out, "--force", "--quiet"],
                               capture_output=True, text=True, env=CHILD_ENV)
            total = time.time() - t0
            if p.returncode != 0:
                raise SystemExit(f"split run failed:\n{p.stdout}\n{p.stderr}")
            row = eval(p.stdout.strip().splitlines()[-1])
            row["exit (os._exit)"] = total - row.pop("end of main")
            row["total"] = total
            rows.append(row)
    return {k: statistics.median(r[k] for r in rows) for k in rows[0]}


# The children cache their bytecode, as an installed package has it.
CHILD_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def run(cmd):
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=CHILD_ENV)
    dt = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return dt, p.stdout


def main():
    here = Path(__file__).resolve().parents[1]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(here.parent / "shared" / "data" / "gopro_wide"))
    ap.add_argument("--pattern", default="8x6")
    ap.add_argument("--model", default="brown5")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--split", action="store_true", help="also time camcal's stages")
    a = ap.parse_args()
    cols, rows = (int(v) for v in a.pattern.split("x"))
    n = len([f for f in os.listdir(a.data) if f.lower().endswith((".jpg", ".jpeg", ".png"))])
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "opencv_calibrate.py"
        script.write_text(OPENCV_SCRIPT)
        opencv = [sys.executable, str(script), a.data, str(cols), str(rows), str(Path(tmp) / "cv.yaml")]
        camcal_cmd = [sys.executable, "-m", "camcal", "calibrate", a.data, "--pattern", a.pattern, "--square", "25mm",
                      "--model", a.model, "-o", str(Path(tmp) / "camera.json"), "--force", "--quiet"]
        run(opencv), run(camcal_cmd)  # untimed: file and bytecode caches
        ours, theirs, out_ours, out_theirs = [], [], "", ""
        for _ in range(a.repeat):
            dt, out_theirs = run(opencv)
            theirs.append(dt)
            dt, out_ours = run(camcal_cmd)
            ours.append(dt)
        import cv2
        import numpy as np

        import camcal

        cal = camcal.load(Path(tmp) / "camera.json")
        stages = split(a.data, a.pattern, a.model, str(Path(tmp) / "split.json"), a.repeat) if a.split else None
    load = os.getloadavg()
    mo, mt = statistics.median(ours), statistics.median(theirs)
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "?")
    print(f"# camcal calibrate vs OpenCV script, {Path(a.data).name} ({n} images, {a.pattern}, {a.model})")
    print(f"machine: {os.cpu_count()} cores, {cpu}; Python {platform.python_version()}, numpy {np.__version__}, "
          f"OpenCV {cv2.__version__}, camcal {camcal.__version__}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (1, 5, 15 min)")
    print(out_theirs.strip())
    print(f"camcal: {len(cal.rvecs)}/{n} boards, rms {cal.rms:.4f}, fx {cal.fx:.2f}")
    print()
    print("| command | median wall time | runs |")
    print("|---|---:|---:|")
    print(f"| OpenCV script (findChessboardCorners + cornerSubPix + calibrateCamera) | {mt:.2f} s | {a.repeat} |")
    print(f"| `camcal calibrate` | {mo:.2f} s | {a.repeat} |")
    print(f"\nruns (s): OpenCV {', '.join(f'{x:.2f}' for x in theirs)}; camcal {', '.join(f'{x:.2f}' for x in ours)}")
    print(f"\nOpenCV / camcal: {mt / mo:.1f}x (target >= 5x: {'met' if mt / mo >= 5 else 'missed'})")
    if stages:
        print(f"\ncamcal's time by stage (median of {a.repeat} timed runs):\n")
        print("| stage | time |")
        print("|---|---:|")
        for k, v in stages.items():
            print(f"| {k} | {v * 1e3:.0f} ms |")


if __name__ == "__main__":
    main()
