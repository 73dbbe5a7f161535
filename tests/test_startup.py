"""What the command's speed rests on: lazy package imports, and the
background detection job giving the same results as the direct call."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import camcal

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _run(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout


def test_import_camcal_and_cli_load_no_numpy():
    out = _run("import sys, camcal, camcal.cli; print('numpy' in sys.modules, camcal.__version__)")
    assert out.split()[0] == "False"
    assert out.split()[1] == camcal.__version__


def test_public_names_resolve_lazily():
    for name in camcal.__all__:
        assert getattr(camcal, name) is not None, name
    assert camcal.calibrate is camcal.calib.calibrate
    assert camcal.Calibration is camcal.calibration.Calibration
    assert camcal.MODEL_PARAMETERS is camcal._names.MODEL_PARAMETERS
    assert camcal.io.FormatError is camcal._files.FormatError
    assert set(camcal.__all__) <= set(dir(camcal))
    with pytest.raises(AttributeError):
        camcal.no_such_name  # noqa: B018
    ns = {}
    exec("from camcal import *", ns)
    assert "detect_chessboard_files" in ns and "synth" in ns


@pytest.mark.skipif(not hasattr(camcal._camcal, "start_detect_chessboard_files"), reason="old build")
def test_background_job_matches_direct_call(tmp_path):
    src = DATA / "boofcv_sony_chess"
    if not src.is_dir():
        pytest.skip(f"{src} missing")
    files = [str(f) for f in sorted(src.glob("*.jpg"))[:5]]
    (tmp_path / "broken.jpg").write_bytes(b"not a jpeg")
    files.append(str(tmp_path / "broken.jpg"))
    direct = camcal._camcal.detect_chessboard_files(files, (4, 6), False)
    job = camcal._camcal.start_detect_chessboard_files(files, (4, 6), False, True)
    assert job.total() == len(files)
    seen = 0
    while seen < job.total() and job.running():
        seen = job.wait(seen, 1.0)
    raw = job.results()
    assert job.done() == len(files)
    with pytest.raises(ValueError):
        job.results()
    assert [r[0] for r in raw] == [r[0] for r in direct]
    for (s1, v1, z1), (s2, v2, z2) in zip(raw, direct):
        assert z1 == z2
        if s1 == "ok" and v1 is not None:
            np.testing.assert_array_equal(v1["corners"], v2["corners"])
            np.testing.assert_array_equal(v1["ids"], v2["ids"])
        else:
            assert v1 == v2
    images = job.images()
    assert images[-1] is None
    for f, im in zip(files[:-1], images):
        np.testing.assert_array_equal(im, camcal.read_image(f))
