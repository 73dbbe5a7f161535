"""Whole-command benchmark: `camcal calibrate` against an OpenCV script doing
the same job (read, findChessboardCorners + cornerSubPix, calibrateCamera,
write the model), on the same folder of photos, in one run.

Both run as fresh processes (interpreter start-up included), alternately,
several times; the medians and their ratio are printed with the machine.

    python3 bench/bench_cli.py [--data ../shared/data/gopro_wide] [--pattern 8x6] [--repeat 3]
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


def run(cmd):
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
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
    a = ap.parse_args()
    cols, rows = (int(v) for v in a.pattern.split("x"))
    n = len([f for f in os.listdir(a.data) if f.lower().endswith((".jpg", ".jpeg", ".png"))])
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "opencv_calibrate.py"
        script.write_text(OPENCV_SCRIPT)
        ours, theirs, out_ours, out_theirs = [], [], "", ""
        for _ in range(a.repeat):
            dt, out_theirs = run([sys.executable, str(script), a.data, str(cols), str(rows), str(Path(tmp) / "cv.yaml")])
            theirs.append(dt)
            dt, out_ours = run([sys.executable, "-m", "camcal", "calibrate", a.data, "--pattern", a.pattern,
                                "--square", "25mm", "--model", a.model, "-o", str(Path(tmp) / "camera.json"),
                                "--force", "--quiet"])
            ours.append(dt)
        import cv2
        import numpy as np

        import camcal

        cal = camcal.load(Path(tmp) / "camera.json")
    mo, mt = statistics.median(ours), statistics.median(theirs)
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "?")
    print(f"# camcal calibrate vs OpenCV script, {Path(a.data).name} ({n} images, {a.pattern}, {a.model})")
    print(f"machine: {os.cpu_count()} cores, {cpu}; Python {platform.python_version()}, numpy {np.__version__}, "
          f"OpenCV {cv2.__version__}, camcal {camcal.__version__}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(out_theirs.strip())
    print(f"camcal: {len(cal.rvecs)}/{n} boards, rms {cal.rms:.4f}, fx {cal.fx:.2f}")
    print()
    print("| command | median wall time | runs |")
    print("|---|---:|---:|")
    print(f"| OpenCV script (findChessboardCorners + cornerSubPix + calibrateCamera) | {mt:.2f} s | {a.repeat} |")
    print(f"| `camcal calibrate` | {mo:.2f} s | {a.repeat} |")
    print(f"\nOpenCV / camcal: {mt / mo:.1f}x (target >= 5x: {'met' if mt / mo >= 5 else 'missed'})")


if __name__ == "__main__":
    main()
