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


def _new_modules(code: str, names: tuple[str, ...]) -> list[str]:
    """Which of `names` running `code` imports, beyond what the interpreter
    had loaded at startup (a site .pth file may import tempfile or shutil
    itself: that cost is not camcal's)."""
    out = _run(f"import sys; _before = set(sys.modules)\n{code}\n"
               f"print(' '.join(n for n in {names!r} if n in sys.modules and n not in _before))")
    return out.split()


def test_import_camcal_and_cli_load_no_numpy():
    # (nor tempfile: its imports cost milliseconds before the detection starts; camcal._files.new_temp)
    assert _new_modules("import camcal, camcal.cli", ("numpy", "tempfile")) == []
    assert _run("import camcal; print(camcal.__version__)").split() == [camcal.__version__]
    # nor does parsing a command line import shutil (argparse's help formatter would, for the width)
    parse = ("import camcal.cli as c; c.build_parser(only='calibrate').parse_args(['calibrate', 'x', "
             "'--pattern', '9x6', '--square', '25mm'])")
    assert _new_modules(parse, ("shutil",)) == []
    # the check sees what it looks for
    assert _new_modules("import numpy", ("numpy", "tempfile")) == ["numpy"]


def test_the_help_width_follows_the_terminal_as_shutil_finds_it(monkeypatch):
    import shutil

    from camcal.cli import _terminal_columns

    for columns in ("57", "200"):
        monkeypatch.setenv("COLUMNS", columns)
        assert _terminal_columns() == shutil.get_terminal_size().columns == int(columns)
    monkeypatch.setenv("COLUMNS", "junk")
    assert _terminal_columns() == shutil.get_terminal_size().columns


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
    for (s1, v1, z1, o1), (s2, v2, z2, o2) in zip(raw, direct):
        assert (z1, o1) == (z2, o2)
        if s1 == "ok" and v1 is not None:
            np.testing.assert_array_equal(v1["corners"], v2["corners"])
            np.testing.assert_array_equal(v1["ids"], v2["ids"])
        else:
            assert v1 == v2
    images = job.images()
    assert images[-1] is None
    for f, im in zip(files[:-1], images):
        np.testing.assert_array_equal(im, camcal.read_image(f))


@pytest.mark.skipif(not hasattr(camcal._camcal, "start_detect_chessboard_files"), reason="old build")
def test_background_job_cancel_and_odd_timeouts(tmp_path):
    # 400 noise images (a few ms each to read and search): cancelled after
    # the first one finishes, most are never started.
    noise = np.random.default_rng(0).integers(0, 256, (480, 640), dtype=np.uint8)
    first = tmp_path / "noise0.png"
    camcal.io.write_png(first, noise)
    files = [str(first)]
    for k in range(1, 400):
        path = tmp_path / f"noise{k}.png"
        path.write_bytes(first.read_bytes())
        files.append(str(path))
    job = camcal._camcal.start_detect_chessboard_files(files, (9, 6), False)
    assert job.wait(0, float("nan")) >= 0  # NaN waits not at all, and does not panic
    assert job.wait(0, -1.0) >= 0
    job.wait(0, 60.0)
    job.cancel()
    raw = job.results()
    assert len(raw) == len(files)
    skipped = [(path, r) for path, r in zip(files, raw) if r[0] != "ok"]
    assert len(skipped) > len(files) // 2
    for path, (_, message, _, _) in skipped:
        assert "cancelled" in message and path in message


def test_python_m_camcal_runs_and_importing_it_does_not(tmp_path):
    out = subprocess.run([sys.executable, "-m", "camcal", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "calibrate" in out.stdout
    code = "import camcal.__main__\nprint('still here')"
    assert _run(code).strip() == "still here"


def test_a_signal_during_the_executables_imports_ends_it_in_one_line():
    # Before: Python's KeyboardInterrupt traceback, from inside an import.
    code = ("import os, signal, time\nimport camcal._entry\nos.kill(os.getpid(), signal.SIGINT)\ntime.sleep(5)\n"
            "print('not stopped')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 130 and r.stdout == ""
    assert r.stderr == "camcal: error: interrupted before the command started (nothing was written)\n"
    ignored = ("import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nimport camcal._entry\n"
               "print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN)")
    assert _run(ignored).strip() == "True"  # nohup, `camcal ... &` in a script: stays ignored


def test_a_signal_while_the_arguments_are_parsed_ends_in_one_line():
    # Before: exit 143 and nothing on stderr (the command's own handler comes later).
    code = ("import os, signal, sys\nimport camcal.cli as cli\nparser = cli.build_parser\n"
            "def build(*a, **k):\n    os.kill(os.getpid(), signal.SIGTERM)\n    return parser(*a, **k)\n"
            "cli.build_parser = build\nsys.argv = ['camcal', 'board', '--help']\ncli.run()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 143 and r.stderr == "camcal: error: terminated by signal 15\n", r.stderr


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_executable_fails_when_its_output_cannot_be_written(tmp_path):
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONUNBUFFERED"}
    with open("/dev/full", "w") as full:
        r = subprocess.run([sys.executable, "-m", "camcal", "board", "--pattern", "4x3", "--square", "20mm",
                            "-o", str(tmp_path / "b.svg")], stdout=full, stderr=subprocess.PIPE, env=env)
    assert r.returncode != 0
    assert "cannot write the output" in r.stderr.decode()


def test_submodules_load_on_access_in_a_fresh_interpreter():
    out = _run("import camcal; print(camcal.io.load.__module__, camcal.judge.__name__, 'matplotlib' in "
               "__import__('sys').modules)")
    assert out.split() == ["camcal.io", "camcal.judge", "False"]


def test_calibrate_command_does_not_load_numpy_ma(tmp_path):
    # np.median and np.unique import numpy.ma on first use (8-18 ms of the
    # command); the command's path uses camcal's own median and distinct.
    src = DATA / "boofcv_sony_chess"
    if not src.is_dir():
        pytest.skip(f"{src} missing")
    code = ("import sys, camcal.cli\n"
            f"code = camcal.cli.main(['calibrate', {str(src)!r}, '--pattern', '4x6', '--square', '30mm', "
            f"'--model', 'auto', '-o', {str(tmp_path / 'c.json')!r}, '--quiet'])\n"
            "print(code, 'numpy.ma' in sys.modules)")
    assert _run(code).split() == ["0", "False"]


def test_median_is_numpys():
    from camcal._arrays import median

    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 10, 11, 1000):
        x = rng.normal(size=n)
        assert median(x) == np.median(x)
        assert median(x.reshape(-1, 1) if n % 2 else x.reshape(2, -1)) == np.median(x)
    assert median([1.0, np.inf, 2.0]) == 2.0
    assert np.isnan(median([])) and np.isnan(median([1.0, np.nan, 2.0]))
    assert median(np.array([3, 1, 2], dtype=np.int64)) == 2.0


def _copies(tmp_path, n):
    """``n`` copies of the Sony set in one folder (a run of a second or more)."""
    src = DATA / "boofcv_sony_chess"
    if not src.is_dir():
        pytest.skip(f"{src} missing")
    photos = tmp_path / "photos"
    photos.mkdir()
    for k in range(n):
        for f in sorted(src.glob("*.jpg")):
            (photos / f"{k:02d}_{f.name}").symlink_to(f)
    return photos


@pytest.mark.parametrize("name", ["SIGTERM", "SIGINT"])
def test_a_signal_leaves_no_file_behind(tmp_path, name):
    # The executable turns SIGTERM (and Ctrl-C) into an exception, so the
    # atomic writes remove their temporary files: whenever the signal comes,
    # the output folder holds nothing or complete files, and the exit code
    # says why.
    import json
    import signal
    import time

    sig = getattr(signal, name)
    photos = _copies(tmp_path, 8)
    for delay in (0.0, 0.6, 1.4):
        out = tmp_path / f"out{delay}"
        out.mkdir()
        p = subprocess.Popen([sys.executable, "-m", "camcal", "calibrate", str(photos), "--pattern", "4x6",
                              "--square", "30mm", "-o", str(out / "c.json"), "--report", str(out / "r.html")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # The first line comes after the handler is installed.
        assert p.stdout.readline().startswith("detecting")
        time.sleep(delay)
        p.send_signal(sig)
        err = p.communicate(timeout=60)[1]
        names = sorted(x.name for x in out.iterdir())
        assert set(names) <= {"c.json", "r.html"}, names
        if p.returncode == 128 + sig:
            assert ("interrupted" if sig == signal.SIGINT else "terminated by signal") in err
            assert "Traceback" not in err, err
        else:  # finished before the signal
            assert p.returncode == 0, err
        if "c.json" in names:
            assert json.loads((out / "c.json").read_text())["model"] == "brown5"


def test_closed_pipe_does_not_stop_the_work(tmp_path):
    # `camcal calibrate ... | head -1`: the reader goes away after one line;
    # the calibration is still written and the run succeeds.
    photos = _copies(tmp_path, 1)
    out = tmp_path / "c.json"
    p = subprocess.Popen([sys.executable, "-m", "camcal", "calibrate", str(photos), "--pattern", "4x6",
                          "--square", "30mm", "-o", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout.readline().startswith(b"detecting")
    p.stdout.close()
    err = p.communicate(timeout=60)[1].decode()
    assert p.returncode == 0, err
    assert "error" not in err and out.is_file()


def test_a_signal_a_library_swallows_still_stops_the_command(tmp_path, monkeypatch, capsys):
    # SIGTERM raised inside a callback that catches everything (matplotlib's
    # weakref callbacks): the command writes nothing more and exits 143.
    from camcal import _files, cli, io

    monkeypatch.setattr(_files, "_terminated_by", None)
    data = camcal.synth.correspondences(6, noise=0.2)
    src = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"]).save(tmp_path / "c.json")
    real = io._to_opencv_yaml

    def swallowing(*args, **kwargs):
        try:
            _files.terminate(15)
        except BaseException:  # noqa: BLE001 - what the library does
            pass
        return real(*args, **kwargs)

    monkeypatch.setattr(io, "_to_opencv_yaml", swallowing)
    capsys.readouterr()
    assert cli.main(["convert", str(src), str(tmp_path / "c.yaml")]) == 128 + 15
    assert "terminated by signal 15" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.json"]  # no output, no temporary file
    # an error the signal's exception caused downstream is reported as the signal
    def broken(*args, **kwargs):
        swallowing(*args, **kwargs)
        raise ValueError("broken state")

    monkeypatch.setattr(io, "_to_opencv_yaml", broken)
    assert cli.main(["convert", str(src), str(tmp_path / "d.yaml")]) == 128 + 15
    assert "this is a bug" not in capsys.readouterr().err
    # the next command of the same program starts afresh
    monkeypatch.setattr(io, "_to_opencv_yaml", real)
    assert cli.main(["convert", str(src), str(tmp_path / "e.yaml")]) == 0 and (tmp_path / "e.yaml").is_file()


def test_the_executable_hides_a_swallowed_signal_traceback():
    from camcal import cli

    seen = []
    hook = cli._quiet_unraisable(seen.append)
    hook(type("U", (), {"exc_value": cli._Terminated(15)})())
    hook(type("U", (), {"exc_value": ValueError("other")})())
    hook(type("U", (), {"exc_value": KeyboardInterrupt()})())  # not from the executable's handler: shown
    assert [type(u.exc_value) for u in seen] == [ValueError, KeyboardInterrupt]


def test_ctrl_c_a_library_swallows_still_stops_the_command(tmp_path, monkeypatch, capsys):
    # Ctrl-C inside a weakref callback during the report (Python prints and
    # drops the exception there): exit 130, nothing more written.
    import signal

    from camcal import _files, cli, io

    monkeypatch.setattr(_files, "_terminated_by", None)
    data = camcal.synth.correspondences(6, noise=0.2)
    src = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"]).save(tmp_path / "c.json")
    real = io._to_opencv_yaml
    seen = []
    hook = cli._quiet_unraisable(seen.append)

    def swallowing(*args, **kwargs):
        try:
            _files.terminate(signal.SIGINT)
        except KeyboardInterrupt as exc:
            hook(type("U", (), {"exc_value": exc})())  # what Python does in such a callback
        return real(*args, **kwargs)

    monkeypatch.setattr(io, "_to_opencv_yaml", swallowing)
    capsys.readouterr()
    assert cli.main(["convert", str(src), str(tmp_path / "c.yaml")]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert seen == []  # the traceback is hidden
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.json"]


def test_the_extension_loads_numpys_c_api_at_import():
    # numpy's Rust bindings load the C API on first use, running Python code
    # (numpy.lib.NumpyVersion), and panic if that raises: a Ctrl-C pending
    # after a long call with the GIL released (detection) did that. camcal
    # loads it when its modules import numpy, so a later failure there is
    # harmless.
    script = (
        "import camcal, numpy as np, numpy.lib\n"
        "camcal.detect_chessboard, camcal.rodrigues\n"
        "def stop(*a):\n"
        "    raise KeyboardInterrupt\n"
        "numpy.lib.NumpyVersion = stop\n"
        "img = np.kron((np.indices((5, 6)).sum(0) % 2) * 200 + 30, np.ones((20, 20))).astype(np.uint8)\n"
        "d = camcal.detect_chessboard(np.pad(img, 20, constant_values=230), (5, 4))\n"
        "print(d.corners.shape, camcal.rodrigues([0.1, 0, 0]).shape)\n"
    )
    assert _without_panic(script).strip() == "(20, 2) (3, 3)"


def _without_panic(script: str) -> str:
    """The output of ``python -c script``, which must not report a Rust panic."""
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert "panic" not in run.stderr, run.stderr
    return run.stdout


def test_ctrl_c_while_numpys_c_api_loads_is_a_keyboard_interrupt():
    # The load itself runs numpy's Python code: a Ctrl-C landing there (the
    # command line imports the numeric modules while detection runs) is
    # KeyboardInterrupt, without a panic message, and a later import works.
    script = (
        "import camcal, numpy.lib\n"
        "real = numpy.lib.NumpyVersion\n"
        "def once(*a):\n"
        "    numpy.lib.NumpyVersion = real\n"
        "    raise KeyboardInterrupt\n"
        "numpy.lib.NumpyVersion = once\n"
        "try:\n"
        "    import camcal._arrays\n"
        "except BaseException as exc:\n"
        "    print(type(exc).__name__)\n"
        "print(camcal.rodrigues([0.1, 0, 0]).shape)\n"
    )
    assert _without_panic(script).split("\n")[:2] == ["KeyboardInterrupt", "(3, 3)"]


def test_a_signal_the_parent_ignores_stays_ignored(tmp_path):
    # `camcal calibrate ... &` in a script (or nohup) starts with SIGINT
    # (SIGHUP) ignored: a Ctrl-C in the terminal must not stop it.
    import signal

    photos = _copies(tmp_path, 2)
    out = tmp_path / "c.json"
    p = subprocess.Popen([sys.executable, "-m", "camcal", "calibrate", str(photos), "--pattern", "4x6", "--square",
                          "30mm", "-o", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert p.stdout.readline().startswith("detecting")
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 0, err
    assert out.is_file()


def test_an_interrupt_after_the_model_is_written_says_so(tmp_path, monkeypatch, capsys):
    # Ctrl-C while the report is drawn: camera.json is complete, the report
    # was never written; the message says both, and that the next run needs --force.
    import camcal.report
    from camcal import cli

    photos = DATA / "boofcv_sony_chess"
    if not photos.is_dir():
        pytest.skip(f"{photos} missing")

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(camcal.report, "write_report", stopped)
    out, report = tmp_path / "camera.json", tmp_path / "report.html"
    capsys.readouterr()
    assert cli.main(["calibrate", str(photos), "--pattern", "4x6", "--square", "30mm", "-o", str(out),
                     "--report", str(report), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert f"interrupted after writing {out}, which is complete; the later outputs were not written (run again " \
           "with --force to replace it)" in err
    assert out.exists() and not report.exists()
    assert cli.main(["convert", str(out), str(tmp_path / "c.yaml"), "--quiet"]) == 0  # a fresh Output: none written


def test_an_interrupt_while_drawing_names_the_drawings_written(tmp_path, monkeypatch, capsys):
    from camcal import cli

    photos = DATA / "boofcv_sony_chess"
    if not photos.is_dir():
        pytest.skip(f"{photos} missing")
    real, calls = cli._draw_detection, []

    def second_stops(image, r, target, force=False, note=""):
        calls.append(target)
        if len(calls) == 2:
            raise KeyboardInterrupt
        real(image, r, target, force=force, note=note)

    monkeypatch.setattr(cli, "_draw_detection", second_stops)
    out = tmp_path / "c.json"
    capsys.readouterr()
    assert cli.main(["detect", *map(str, sorted(photos.glob("*.jpg"))[:3]), "--pattern", "4x6", "-o", str(out),
                     "--draw", str(tmp_path / "d"), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert f"interrupted after writing {out}, {calls[0]}, which are complete" in err, err
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == [Path(calls[0]).name]


def test_a_stopped_first_write_leaves_no_empty_folder(tmp_path, monkeypatch, capsys):
    # Ctrl-C while the first drawing or undistorted image is written: the folder made for them goes too
    from camcal import cli, io

    photos = DATA / "boofcv_sony_chess"
    if not photos.is_dir():
        pytest.skip(f"{photos} missing")
    files = [str(f) for f in sorted(photos.glob("*.jpg"))[:3]]

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(cli, "_draw_detection", stopped)
        assert cli.main(["detect", *files, "--pattern", "4x6", "--draw", str(tmp_path / "a" / "drawn"),
                         "--quiet"]) == 130
    assert not (tmp_path / "a").exists()                  # made for the drawings, empty: removed
    (tmp_path / "kept").mkdir()
    assert cli.main(["calibrate", str(photos), "--pattern", "4x6", "--square", "30mm", "-o",
                     str(tmp_path / "camera.json"), "--quiet"]) == 0
    with monkeypatch.context() as m:
        m.setattr(io, "write_png", stopped)
        for folder in (tmp_path / "b" / "und", tmp_path / "kept"):
            assert cli.main(["undistort", str(tmp_path / "camera.json"), files[0], "-o", str(folder),
                             "--quiet"]) == 130
    assert not (tmp_path / "b").exists()
    assert (tmp_path / "kept").is_dir()                   # there before the run: stays
    assert "interrupted" in capsys.readouterr().err


def test_a_stopped_demo_says_what_it_left(tmp_path, monkeypatch, capsys):
    from camcal import cli, demo

    def stopped(*args, **kwargs):
        raise KeyboardInterrupt

    # stopped while rendering: nothing written, no folder left
    with monkeypatch.context() as m:
        m.setattr(demo, "render_dataset", stopped)
        assert cli.main(["demo", "-o", str(tmp_path / "d1"), "--quiet"]) == 130
    assert not (tmp_path / "d1").exists()
    assert capsys.readouterr().err.strip() == "camcal: error: interrupted"
    # stopped while writing the third image: the two written are named, complete
    real, calls = demo.write_png, []

    def third_stops(path, img, *a, **k):
        calls.append(path)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(path, img, *a, **k)

    with monkeypatch.context() as m:
        m.setattr(demo, "write_png", third_stops)
        m.setattr(demo, "render_dataset", lambda *a, **k: {"images": [np.zeros((48, 64), np.uint8)] * 5})
        assert cli.main(["demo", "-o", str(tmp_path / "d2"), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert f"interrupted after writing {calls[0]}, {calls[1]}, which are complete" in err, err
    assert sorted(p.name for p in (tmp_path / "d2" / "images").iterdir()) == ["view_01.png", "view_02.png"]
    # stopped in the calibration: its message, then the demo's; not "demo written"; the signal said once
    with monkeypatch.context() as m:
        m.setattr(cli, "cmd_calibrate", lambda args, out: (_ for _ in ()).throw(KeyboardInterrupt()))
        assert cli.main(["demo", "-o", str(tmp_path / "d3"), "--quiet"]) == 130
    captured = capsys.readouterr()
    assert "demo written" not in captured.out
    lines = captured.err.strip().splitlines()
    assert lines[0] == "camcal: error: interrupted" and len(lines) == 2, lines
    assert lines[1].startswith("camcal: error: the demo was stopped before it finished: the files in "
                               f"{tmp_path / 'd3'}/")
    assert (tmp_path / "d3" / "truth.json").exists()


def test_new_folders_where_a_file_is(tmp_path):
    from camcal import _files

    (tmp_path / "f").write_text("")
    made = _files.NewFolders()
    with pytest.raises(_files.OutputNotWritableError, match="it is a file, not a folder"):
        made.make(tmp_path / "f")
    made.make(tmp_path / "a" / "b")
    (tmp_path / "a" / "keep.txt").write_text("")               # written into: stays; b (empty) goes
    made.remove_empty()
    assert (tmp_path / "a").is_dir() and not (tmp_path / "a" / "b").exists()


def test_the_demo_over_an_earlier_one(tmp_path, monkeypatch, capsys):
    from camcal import cli

    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "images").write_text("")
    assert cli.main(["demo", "-o", str(tmp_path / "d"), "--force", "--quiet"]) == 3   # before rendering
    assert "images is a file; the demo writes its images into a folder" in capsys.readouterr().err
    (tmp_path / "d" / "images").unlink()
    (tmp_path / "d" / "report.html").write_text("an earlier run's")
    with monkeypatch.context() as m:
        m.setattr(cli, "cmd_calibrate", lambda args, out: (_ for _ in ()).throw(KeyboardInterrupt()))
        assert cli.main(["demo", "-o", str(tmp_path / "d"), "--force", "--quiet"]) == 130
    assert "are complete, some of them an earlier run's (run camcal demo --force" in capsys.readouterr().err
