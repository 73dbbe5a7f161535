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
    report = (tmp_path / "report.html").read_text()
    assert len(report) > 10_000
    # The report shows the comparison with the truth, as the terminal does.
    # fx to its standard deviation's second digit (1050.004 +- 0.05, not the 6 digits of 1050.00)
    fx = f"{got['fx']:.{1 - int(np.floor(np.log10(cal.std['fx'])))}f}"
    assert "<h2>Recovered against the truth</h2>" in report and f"<td class='num'>{fx}</td>" in report
    assert f" {fx} " in next(line for line in demo.compare(cal).splitlines() if line.strip().startswith("fx"))
    assert demo.compare(cal).splitlines()[-1].split("(")[1] in report  # "worst |z| = ..."
    assert len(list((tmp_path / "images").glob("*.png"))) == 14
    assert cal.rms < 0.1
    # The model is exact: no warning that it does not fit (its 0.007 px pattern is below the floor).
    assert not any("residuals have a pattern" in w for w in cal.meta.get("warnings", []))


def test_demo_truth_is_a_calibration_compare_reads_and_its_own_files_only(tmp_path, capsys):
    """truth.json is a camcal calibration (compare, convert read it); -q
    prints nothing; with --force, files in images/ that this run did not
    render are not views."""
    from camcal.cli import main

    out = tmp_path / "demo"
    assert main(["-q", "demo", "-o", str(out)]) == 0
    said = capsys.readouterr()
    assert said.out == "" and said.err == ""
    truth = camcal.load(out / "truth.json")
    assert truth.free_parameters == [] and truth.sigma == 0 and len(truth.rvecs) == 14
    np.testing.assert_array_equal(truth.K, camcal.synth.DEMO_CAMERA["K"])
    assert main(["compare", str(out / "camera.json"), str(out / "truth.json")]) == 0
    assert "verdict: consistent" in capsys.readouterr().out
    (out / "images" / "view_99.png").write_bytes((out / "images" / "view_01.png").read_bytes())
    assert main(["demo", "-o", str(out), "--force"]) == 0
    said = capsys.readouterr()
    assert "in 14 images" in said.out and "view_99" not in said.out + said.err
