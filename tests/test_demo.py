"""`camcal demo` recovers its built-in camera within the statistical error."""

import json

import numpy as np

import camcal
from camcal import demo


def test_demo_recovers_the_known_camera(tmp_path):
    assert demo.run(tmp_path, quiet=True) == 0
    cal = camcal.load(tmp_path / "camera.json")
    truth = json.loads((tmp_path / "truth.json").read_text())
    K, d = np.array(truth["K"]), np.array(truth["dist"])
    true = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], **dict(zip(("k1", "k2", "p1", "p2", "k3"), d))}
    got = cal.parameters()
    for name, t in true.items():
        z = (got[name] - t) / cal.std[name]
        assert abs(z) < 4.0, (name, got[name], t, cal.std[name])
    assert (tmp_path / "report.html").stat().st_size > 10_000
    assert len(list((tmp_path / "images").glob("*.png"))) == 14
    assert cal.rms < 0.1
