"""The command's answers to arguments and outputs it cannot use: each is
refused before any work, with the option named and the exit code of
``camcal --help``."""

from __future__ import annotations

import argparse
import os
import re
import shutil
from pathlib import Path

import pytest

from camcal.cli import EXIT_FAILURE, EXIT_INPUT, EXIT_USAGE, main, parse_fix, parse_square

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SONY = DATA / "boofcv_sony_chess"


def _unwritable() -> Path:
    """A folder that does not accept new files (for root too)."""
    proc = Path("/proc")
    if not proc.is_dir():
        pytest.skip("needs /proc")
    try:
        (proc / "camcal-test").touch()
    except OSError:
        return proc
    pytest.skip("/proc accepts files here")


def _calibrate(tmp_path, *extra):
    if not SONY.is_dir():
        pytest.skip(f"{SONY} missing")
    return main(["calibrate", str(SONY), "--pattern", "4x6", "--square", "30mm", *extra])


@pytest.mark.parametrize("flag", ["-o", "--report"])
def test_unwritable_output_is_refused_before_any_work(tmp_path, capsys, flag):
    bad = _unwritable()
    good = tmp_path / "c.json"
    args = ["-o", str(bad / "c.json")] if flag == "-o" else ["-o", str(good), "--report", str(bad / "r.html")]
    assert _calibrate(tmp_path, *args) == EXIT_INPUT
    captured = capsys.readouterr()
    assert "detecting" not in captured.out  # before the photos are read
    assert f"cannot write {bad}" in captured.err and "choose another output location" in captured.err
    assert "this is a bug" not in captured.err
    assert not good.exists()


def test_unwritable_outputs_of_the_other_commands(tmp_path, capsys):
    bad = _unwritable()
    src = tmp_path / "in.json"
    assert main(["demo", "-o", str(tmp_path / "demo")]) == 0
    shutil.copy(tmp_path / "demo" / "camera.json", src)
    for argv in (["board", "--pattern", "9x6", "--square", "20mm", "-o", str(bad / "b.pdf")],
                 ["convert", str(src), str(bad / "c.yaml")],
                 ["demo", "-o", str(bad / "demo")]):
        assert main(argv) == EXIT_INPUT, argv
        assert "cannot write" in capsys.readouterr().err


def test_a_name_too_long_for_the_file_system_is_an_output_error(tmp_path, capsys):
    import camcal

    data = camcal.synth.correspondences(6)
    src = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"]).save(tmp_path / "in.json")
    long = str(tmp_path / ("a" * 300))
    for argv in (["convert", str(src), long + ".yaml"],
                 ["board", "--pattern", "9x6", "--square", "20mm", "-o", long + ".pdf"]):
        assert main(argv) == EXIT_INPUT, argv
        assert "File name too long" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.json"]


def test_atomic_write_names_the_file_not_its_temporary(tmp_path, monkeypatch):
    from camcal import _files

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(_files.OutputNotWritableError, match=r"cannot write .*c\.json: No space left on device"):
        _files.atomic_write(tmp_path / "c.json", b"{}")
    assert list(tmp_path.iterdir()) == []


def test_fix_values_are_checked_before_any_work(tmp_path, capsys):
    out = str(tmp_path / "c.json")
    for extra, message in ((["--fix", "fx=0"], "--fix fx=0: a focal length must be positive"),
                           (["--fix", "fy=-700"], "--fix fy=-700: a focal length must be positive"),
                           (["--fix", "k3=0", "--fix", "k3=1"], "--fix k3: given twice with different values"),
                           (["--fix", "skew=1", "--estimate-skew"], "--fix skew holds the skew"),
                           (["--model", "double_sphere", "--fix", "alpha=2"], "alpha is between 0 and 1")):
        assert _calibrate(tmp_path, "-o", out, *extra) == EXIT_USAGE, extra
        captured = capsys.readouterr()
        assert message in captured.err and "detecting" not in captured.out
        # one line, in the shape of argparse's own usage errors: the subcommand, and where its help is
        assert captured.err.startswith("camcal: error: calibrate: --fix ") and captured.err.count("\n") == 1
        assert captured.err.endswith(" (see camcal calibrate --help)\n")
    with pytest.raises(argparse.ArgumentTypeError, match="given twice"):
        parse_fix("k3=0,k3=1")
    with pytest.raises(argparse.ArgumentTypeError, match="given twice"):
        parse_fix("k3,k3=0.1")
    assert parse_fix("k3=0,k3") == {"k3": 0.0}


def test_too_few_views_says_what_to_do(tmp_path, capsys):
    if not SONY.is_dir():
        pytest.skip(f"{SONY} missing")
    files = [str(f) for f in sorted(SONY.glob("*.jpg"))[:2]]
    code = main(["calibrate", *files, "--pattern", "4x6", "--square", "30mm", "-o", str(tmp_path / "c.json")])
    assert code == EXIT_FAILURE
    assert "board found in 2 of 2 images; need at least 3: add photos of this 4x6 board at other positions" in capsys.readouterr().err


def test_messages_use_the_command_options(tmp_path, capsys):
    assert main(["board", "--pattern", "9x6", "--square", "40mm", "-o", str(tmp_path / "b.pdf")]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "--square 40 mm: a 9x6 board" in err and "pass a smaller --square" in err and "square_mm" not in err
    assert main(["board", "--pattern", "9x6", "--square", "20mm", "--dpi", "0", "-o", str(tmp_path / "b.png")]) == 2
    assert "--dpi 0" in capsys.readouterr().err
    (tmp_path / "file.json").write_text("{}")
    assert main(["demo", "-o", str(tmp_path / "file.json")]) == EXIT_INPUT
    assert "exists and is not a folder" in capsys.readouterr().err
    assert main(["undistort", str(tmp_path / "file.json"), str(tmp_path / "file.json"), "-o",
                 str(tmp_path / "file.json")]) == EXIT_INPUT
    assert "give a folder for the undistorted images" in capsys.readouterr().err
    for folder in ("c.json", "r.html"):
        (tmp_path / folder).mkdir()
    for args in (["-o", str(tmp_path / "c.json")], ["-o", str(tmp_path / "d.json"), "--report", str(tmp_path / "r.html")]):
        assert main(["calibrate", str(tmp_path), "--pattern", "4x6", "--square", "30mm", "--force", *args]) == EXIT_INPUT
        assert "it is a folder; give a file name" in capsys.readouterr().err
    assert not (tmp_path / "d.json").exists()
    with pytest.raises(argparse.ArgumentTypeError, match="too large"):
        parse_square("1e400mm")


def test_output_inside_a_file_is_named(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "afile" / "b.pdf"
    assert main(["board", "--pattern", "9x6", "--square", "20mm", "-o", str(out)]) == EXIT_INPUT
    assert "afile is a file, not a folder" in capsys.readouterr().err


def test_auto_holds_only_intrinsics(tmp_path, capsys):
    assert _calibrate(tmp_path, "-o", str(tmp_path / "c.json"), "--model", "auto", "--fix", "k4=0") == EXIT_USAGE
    assert "--fix k4 with --model auto" in capsys.readouterr().err


def test_messages_name_what_collides_and_what_is_in_the_way(tmp_path, capsys):
    (tmp_path / "f.json").write_text("x")
    assert main(["board", "--pattern", "9x6", "--square", "20mm", "-o", str(tmp_path / "f.json" / "s" / "b.pdf")]) \
        == EXIT_INPUT
    assert "f.json is a file, not a folder" in capsys.readouterr().err
    (tmp_path / "b.pdf").write_text("x")
    assert main(["board", "--pattern", "9x6", "--square", "20mm", "-o", str(tmp_path / "b.pdf")]) == 4
    err = capsys.readouterr().err
    assert "pass --force to overwrite it" in err and "force=True" not in err
    for name in ("a.jpg", "a.png"):
        (tmp_path / name).write_bytes(name.encode())
    assert main(["undistort", str(tmp_path / "c.json"), str(tmp_path / "a.jpg"), str(tmp_path / "a.png"),
                 "-o", str(tmp_path / "out")]) == EXIT_USAGE
    assert "a.jpg and" in capsys.readouterr().err


def test_outputs_never_go_into_the_folder_of_the_inputs(tmp_path, capsys):
    # with --force too: undistorted images or drawings among the photos
    # would replace PNG photos, or be read by the next run over the folder
    if not SONY.is_dir():
        pytest.skip(f"{SONY} missing")
    photos = tmp_path / "photos"
    photos.mkdir()
    for name in ("frame01.jpg", "frame02.jpg"):
        shutil.copy(SONY / name, photos / name)
    camera = tmp_path / "sony.json"
    assert _calibrate(tmp_path, "-o", str(camera), "--quiet") == 0
    capsys.readouterr()
    before = sorted(p.name for p in photos.iterdir())
    for argv in (["undistort", str(camera), str(photos), "-o", str(photos), "--force"],
                 ["undistort", str(camera), str(photos / "frame01.jpg"), "-o", str(photos) + "/"],
                 ["detect", str(photos), "--pattern", "4x6", "--draw", str(photos), "--force"]):
        assert main(argv) == EXIT_USAGE, argv
        err = capsys.readouterr().err
        assert f"{photos}: the folder of the input images (frame01.jpg" in err and "choose another folder" in err
    assert sorted(p.name for p in photos.iterdir()) == before
    links = tmp_path / "links"  # a folder of links to the photos is their folder too
    links.mkdir()
    (links / "a.jpg").symlink_to(photos / "frame01.jpg")
    assert main(["undistort", str(camera), str(links), "-o", str(links), "--force"]) == EXIT_USAGE
    assert "the folder of the input images (a.jpg)" in capsys.readouterr().err
    # the camera file the undistortion writes is not the calibration it applies
    out = tmp_path / "und"
    assert main(["undistort", str(camera), str(photos / "frame01.jpg"), "-o", str(out)]) == 0
    applied = (out / "undistorted_camera.json").read_bytes()
    assert main(["undistort", str(out / "undistorted_camera.json"), str(photos / "frame02.jpg"), "-o", str(out),
                 "--force"]) == EXIT_USAGE
    assert "is the calibration being applied" in capsys.readouterr().err
    assert (out / "undistorted_camera.json").read_bytes() == applied


def test_a_photo_reached_twice_counts_once_and_is_said(tmp_path):
    from camcal.cli import find_images

    (tmp_path / "a.png").write_bytes(b"x")
    (tmp_path / "link.png").symlink_to(tmp_path / "a.png")
    said = []
    assert find_images([tmp_path, tmp_path / "a.png"], said.append) == [tmp_path / "a.png"]
    assert said and "2 of the 3 image paths are a file already listed" in said[0]
    assert "link.png is a.png" in said[0] and "used once: 1 image" in said[0]
    said.clear()
    (tmp_path / "link.png").unlink()
    (tmp_path / "b.png").write_bytes(b"y")  # same size, other bytes: another photo
    assert len(find_images([tmp_path], said.append)) == 2 and not said
    # A hard link and a byte-identical copy weigh double too.
    import os

    os.link(tmp_path / "a.png", tmp_path / "hard.png")
    (tmp_path / "z copy.png").write_bytes(b"x")
    assert find_images([tmp_path], said.append) == [tmp_path / "a.png", tmp_path / "b.png"]
    assert "z copy.png is a.png" in said[0] and "hard.png is a.png" in said[0]
    said.clear()
    find_images([tmp_path / "b.png", tmp_path / "b.png"], said.append)
    assert f"{tmp_path / 'b.png'} given twice" in said[0]
    said.clear()
    (tmp_path / "day2").mkdir()
    (tmp_path / "day2" / "a.png").write_bytes(b"x")  # a copy in another folder: named by its path
    find_images([tmp_path, tmp_path / "day2"], said.append)
    assert f"{tmp_path / 'day2' / 'a.png'} is {tmp_path / 'a.png'}" in said[0]


def test_an_inode_of_zero_is_no_identity(tmp_path, monkeypatch):
    # Some network and FUSE file systems report st_ino 0 for every file.
    import os
    from pathlib import Path

    from camcal.cli import find_images

    for name in ("a.png", "b.png", "c.png"):
        (tmp_path / name).write_bytes(name.encode())
    real = Path.stat

    def zero_inode(self, **kw):
        st = real(self, **kw)
        return os.stat_result((st.st_mode, 0, st.st_dev) + tuple(st)[3:])

    monkeypatch.setattr(Path, "stat", zero_inode)
    assert len(find_images([tmp_path])) == 3


def test_photos_camcal_cannot_read_are_named(tmp_path):
    from camcal.cli import find_images

    (tmp_path / "a.png").write_bytes(b"x")
    (tmp_path / "b.webp").write_bytes(b"y")
    (tmp_path / "c.HEIC").write_bytes(b"z")
    (tmp_path / "notes.txt").write_bytes(b"z")
    said = []
    assert find_images([tmp_path], said.append) == [tmp_path / "a.png"]
    assert said == ["not read: b.webp, c.HEIC (camcal reads JPEG, PNG, TIFF and BMP; convert these to use them)"]


def test_compare_of_other_image_sizes_is_a_files_problem(tmp_path, capsys):
    import numpy as np

    import camcal
    from camcal import io
    from judge_sets import SIZE, good_set

    obj, img, _ = good_set(noise=0.2, seed=1, n_rounds=1)
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    io.save(cal, tmp_path / "a.json")
    cal.image_size = (SIZE[0] // 2, SIZE[1] // 2)
    cal.K = np.diag([0.5, 0.5, 1.0]) @ cal.K
    io.save(cal, tmp_path / "b.json")
    assert main(["compare", str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == EXIT_INPUT
    assert "cannot be compared" in capsys.readouterr().err


def test_version_and_messages_in_the_commands_words(tmp_path, capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.startswith("camcal 0.")
    assert main(["board", "--pattern", "30x20", "--square", "30mm", "-o", str(tmp_path / "b.pdf")]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "a larger page" not in err and "pass a smaller --square, or a pattern with fewer corners" in err
    with pytest.raises(argparse.ArgumentTypeError, match="quote it: '30 mm'"):
        parse_square("30")


def test_board_warns_about_tiny_squares_and_symmetric_patterns(tmp_path, capsys):
    assert main(["board", "--pattern", "5x5", "--square", "2mm", "-o", str(tmp_path / "a.svg")]) == 0
    err = capsys.readouterr().err
    assert "squares of 2 mm are small" in err and "turned by 90 or 180 degrees" in err
    assert main(["board", "--pattern", "4x6", "--square", "30mm", "-o", str(tmp_path / "b.svg")]) == 0
    err = capsys.readouterr().err
    assert "turned by 180 degrees" in err and "4x5 inner corners would be unambiguous" in err
    assert main(["board", "--pattern", "9x6", "--square", "25mm", "-o", str(tmp_path / "c.svg")]) == 0
    assert "warning" not in capsys.readouterr().err
    # --dpi: for PNG only, and a resolution whose squares print as steps is said
    assert main(["board", "--pattern", "9x6", "--square", "25mm", "--dpi", "600", "-o", str(tmp_path / "d.pdf")]) == 0
    assert "--dpi applies to PNG output; PDF is drawn in vectors" in capsys.readouterr().err
    assert main(["board", "--pattern", "9x6", "--square", "25mm", "--dpi", "20", "-o", str(tmp_path / "e.png")]) == 0
    assert "a square is 19.7 pixels at --dpi 20" in capsys.readouterr().err
    # the advice is a resolution that gives 40 pixels a square (1.6 mm: 635 dpi), or none where none can
    assert main(["board", "--pattern", "9x6", "--square", "1.6mm", "-o", str(tmp_path / "g.png")]) == 0
    assert "a square is 18.9 pixels at --dpi 300" in (err := capsys.readouterr().err) and "use --dpi 635 or more" in err
    assert main(["board", "--pattern", "9x6", "--square", "0.05mm", "-o", str(tmp_path / "h.png")]) == 0
    assert "a square is 0.591 pixels" in (err := capsys.readouterr().err) and "no --dpi gives squares of 40" in err
    assert main(["board", "--pattern", "9x6", "--square", "25mm", "--dpi", "2400", "-o", str(tmp_path / "i.png")]) \
        == EXIT_USAGE
    assert "use at most 2034 dpi on this page" in capsys.readouterr().err
    assert main(["board", "--pattern", "9x6", "--square", "25mm", "-o", str(tmp_path / "f.png")]) == 0
    assert "warning" not in capsys.readouterr().err



@pytest.mark.parametrize("flag", ["-o", "--report"])
def test_a_folder_as_output_file_is_exit_3_whatever_its_name(tmp_path, capsys, flag):
    folder = tmp_path / "out"  # no suffix: before, -o gave exit 2 "cannot tell the format"
    folder.mkdir()
    args = ["-o", str(folder)] if flag == "-o" else ["-o", str(tmp_path / "c.json"), "--report", str(folder)]
    assert _calibrate(tmp_path, *args) == EXIT_INPUT
    err = capsys.readouterr().err
    assert f"{flag} {folder}: it is a folder" in err
    assert ("report.html" if flag == "--report" else "camera.json") in err
    src = tmp_path / "in.json"
    assert main(["demo", "-o", str(tmp_path / "demo")]) == 0
    shutil.copy(tmp_path / "demo" / "camera.json", src)
    assert main(["convert", str(src), str(folder)]) == EXIT_INPUT
    # a name ending in a slash names a folder, though none exists yet (Path would drop the slash)
    slash = str(tmp_path / "new.json") + "/"
    args = ["-o", slash] if flag == "-o" else ["-o", str(tmp_path / "c.json"), "--report", slash]
    assert _calibrate(tmp_path, *args) == EXIT_INPUT
    assert f"{flag} {slash}: ends with a slash, so it names a folder" in capsys.readouterr().err
    assert main(["convert", str(src), slash]) == EXIT_INPUT
    assert not (tmp_path / "new.json").exists()
    # an empty name is not the current folder; a suffix alone is a hidden name without a suffix
    args = ["-o", ""] if flag == "-o" else ["-o", str(tmp_path / "c.json"), "--report", ""]
    assert _calibrate(tmp_path, *args) == EXIT_USAGE
    said = "argument -o/--output" if flag == "-o" else "argument --report"
    assert f"{said}: is empty: give a file or folder name" in capsys.readouterr().err
    if flag == "-o":
        for command in (["board", "--pattern", "9x6", "--square", "25mm"], ["detect", str(src)], ["demo"]):
            assert main(command + ["-o", ""]) == EXIT_USAGE
            assert "argument -o/--output: is empty" in capsys.readouterr().err
        assert main(["detect", str(src), "--pattern", "9x6", "--draw", " "]) == EXIT_USAGE
        assert main(["convert", str(src), ""]) == EXIT_USAGE
        assert main(["convert", str(src), str(tmp_path / ".yaml")]) != 0
        assert f"'.yaml' is a suffix alone (a hidden file's name, without a suffix); give the file a name before " \
               f"it, e.g. {tmp_path / 'camera.yaml'}" in capsys.readouterr().err


def test_an_option_given_twice_is_a_usage_error(tmp_path, capsys):
    # argparse keeps the last value: `-o a.yaml -o b_ros.yaml` wrote b_ros.yaml
    # alone, without a word, after the whole calibration.
    src = tmp_path / "photos"
    src.mkdir()
    a, b = tmp_path / "a.yaml", tmp_path / "b_ros.yaml"
    assert main(["calibrate", str(src), "--pattern", "9x6", "--square", "25mm", "-o", str(a), "-o", str(b)]) \
        == EXIT_USAGE
    assert f"argument -o/--output: given twice (-o {a}, then -o {b}): give it once" in capsys.readouterr().err
    assert not a.exists() and not b.exists()
    for command, option in ((["calibrate", str(src), "--square", "25mm"], ["--pattern", "9x6", "--pattern", "8x6"]),
                            (["board", "--pattern", "9x6", "--square", "25mm", "-o", str(tmp_path / "b.pdf")],
                             ["--dpi", "300", "--dpi", "200"]),
                            (["undistort", str(a), str(b), "-o", str(tmp_path / "u")],
                             ["--alpha", "0", "--alpha", "1"])):
        assert main(command + option) == EXIT_USAGE
        assert f"argument {option[0]}: given twice ({option[0]} {option[1]}, then {option[0]} {option[3]})" \
            in capsys.readouterr().err
    # options meant to repeat still do
    assert parse_fix("k3=0") and main(["calibrate", str(src), "--pattern", "9x6", "--square", "25mm", "--fix", "k3=0",
                                       "--fix", "p1=0", "-o", str(a)]) == EXIT_INPUT  # (no photos, not a usage error)


@pytest.mark.parametrize("text", ["1e308m", "1e-300mm", "0.001mm", "200m"])
def test_square_sizes_no_board_has_are_usage_errors(text):
    # Before: 1e308 m overflowed to "object point 2 is not finite" and
    # 1e-300 mm to "collinear", both exit 1 after the photos were read.
    with pytest.raises(argparse.ArgumentTypeError, match="between 0.01 mm and 100 m"):
        parse_square(text)


def test_convert_names_a_missing_input_before_an_existing_output(tmp_path, capsys):
    existing = tmp_path / "x.yaml"
    existing.write_text("kept")
    assert main(["convert", str(tmp_path / "nofile.json"), str(existing)]) == EXIT_INPUT
    assert "nofile.json: no such file" in capsys.readouterr().err
    assert existing.read_text() == "kept"


def test_convert_refuses_a_file_no_camera_has(tmp_path, capsys):
    assert main(["demo", "-o", str(tmp_path / "demo")]) == 0
    text = (tmp_path / "demo" / "camera.json").read_text()
    bad = tmp_path / "bad.json"
    bad.write_text(text.replace('"model": "brown5"', '"model": "bogus"', 1))
    assert main(["convert", str(bad), str(tmp_path / "out.yaml")]) == EXIT_INPUT
    assert "unknown model 'bogus'" in capsys.readouterr().err
    assert not (tmp_path / "out.yaml").exists()
    # an image size no undistortion can map is the file's problem, named before any photo is read
    import json

    doc = json.loads(text)
    doc["image_size"] = [1_000_000_000, 1_000_000_000]
    huge = tmp_path / "huge.json"
    huge.write_text(json.dumps(doc))
    photo = next((tmp_path / "demo").rglob("*.png"))
    assert main(["undistort", str(huge), str(photo), "-o", str(tmp_path / "u")]) == EXIT_INPUT
    assert f"{huge}: its image size 1000000000 x 1000000000 is larger than the 134 megapixels camcal undistorts" \
        in capsys.readouterr().err


def test_a_value_read_as_an_option_gets_a_hint(capsys):
    assert main(["calibrate", "x", "--pattern", "9x6", "--square", "-5mm", "-o", "c.json"]) == EXIT_USAGE
    assert "a value that starts with '-' needs '=': --square=VALUE" in capsys.readouterr().err


def test_a_file_name_that_is_not_utf8_is_skipped_and_named(tmp_path, capsys):
    # Before: "unexpected UnicodeEncodeError ... this is a bug".
    if not SONY.is_dir():
        pytest.skip(f"{SONY} missing")
    for f in sorted(SONY.glob("*.jpg"))[:4]:
        shutil.copy(f, tmp_path / f.name)
    bad = tmp_path / os.fsdecode(b"bad\xff.png")
    try:
        bad.write_bytes(b"not read")
    except (OSError, UnicodeEncodeError):
        pytest.skip("this file system refuses such names")
    assert main(["detect", str(tmp_path), "--pattern", "4x6"]) == 0
    err = capsys.readouterr().err
    assert "not read: bad\ufffd.png (the file name is not valid UTF-8; rename it to use it)" in err
    import camcal

    with pytest.raises(camcal.ImageError, match="not valid UTF-8"):
        camcal.read_image(bad)
    assert isinstance(camcal.detect_chessboard_files([bad], (4, 6))[0], camcal.ImageError)


def test_held_values_that_contradict_or_break_the_fit_are_named(tmp_path, capsys):
    out = str(tmp_path / "c.json")
    assert _calibrate(tmp_path, "--fix-aspect-ratio", "--fix", "fx=700,fy=600", "-o", out) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "--fix-aspect-ratio holds fx = fy, but --fix holds fx=700 and fy=600" in err
    assert _calibrate(tmp_path, "--fix", "cx=-5000", "-o", out, "--quiet") == EXIT_FAILURE
    err = capsys.readouterr().err
    assert "(held --fix cx=-5000: if these are far from this camera's, the fit fails" in err
    assert not Path(out).exists()
    # a held value no lens gives (known once the photos' size is) is a usage error, named as given
    assert _calibrate(tmp_path, "--fix", "cx=1e9", "-o", out, "--quiet") == EXIT_USAGE
    assert "camcal: error: calibrate: --fix cx = 1e9 px lies more than ten images away from the 640x480 image: " \
           "hold the principal point in pixels" in capsys.readouterr().err
    assert not Path(out).exists()
    # a held focal length the photos contradict is named, with what they give; a usual hold is not
    assert _calibrate(tmp_path, "--fix-aspect-ratio", "--fix", "fy=600", "-o", out, "--quiet", "--force") == 0
    err = capsys.readouterr().err
    from camcal import io

    # what the photos give is what calibrating them without the holds gives (all corners, the same rejection),
    # not a refit of the corners the wrong hold left
    assert _calibrate(tmp_path, "-o", str(tmp_path / "free.json"), "--quiet") == 0
    free = io.load(tmp_path / "free.json")
    said = re.search(r"warning: held fy = 600 \(the photos give ([\d.]+) ± [\d.]+\): holding it raises the RMS "
                     r"from ([\d.]+) to [\d.]+ px, and removes (\d+) more corners as outliers", err)
    assert said, err
    assert float(said[1]) == pytest.approx(free.fy, abs=0.05) and float(said[2]) == pytest.approx(free.rms, abs=5e-4)
    held = io.load(out)
    assert int(said[3]) == sum(map(len, free.image_points)) - sum(map(len, held.image_points)) > 0
    assert _calibrate(tmp_path, "--fix", "cx=319.5,cy=239.5", "-o", out, "--quiet", "--force") == 0
    assert "held " not in capsys.readouterr().err
    # so is a held lens term, first among the warnings (it explains the others)
    assert _calibrate(tmp_path, "--fix", "k1=0.5", "-o", out, "--quiet", "--force") == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning: ")]
    assert re.match(rf"warning: held k1 = 0.5 \(the photos give {free.dist[0]:.4g} ± [\d.]+\): holding it raises "
                    rf"the RMS from {free.rms:.3f} to ", warnings[0]), warnings
    # a lens-term hold is not blamed for a failure of the views
    assert main(["calibrate", str(SONY / "frame01.jpg"), str(SONY / "frame01.jpg"), str(SONY / "frame02.jpg"),
                 "--pattern", "4x6", "--square", "30mm", "--fix", "k3=0", "-o", out, "--quiet"]) != 0
    assert "held --fix" not in capsys.readouterr().err


def test_quiet_still_warns_of_each_photo_not_used(tmp_path, capsys):
    # --quiet prints no tables: the rejected photos, listed in one, become warnings (a second camera's
    # photos among the set were dropped silently before)
    if not SONY.is_dir():
        pytest.skip(f"{SONY} missing")
    import numpy as np

    from camcal import io

    for f in sorted(SONY.glob("*.jpg"))[:7]:
        shutil.copy(f, tmp_path / f.name)
    io.write_png(tmp_path / "wall.png", np.full((480, 640), 128, np.uint8))
    (tmp_path / "bad.jpg").write_bytes(b"not a photo")
    shutil.copy(SONY / "frame01.jpg", tmp_path / "copy.jpg")  # the same shot again (by its corners)
    out = tmp_path / "c.json"
    assert main(["calibrate", str(tmp_path), "--pattern", "4x6", "--square", "30mm", "--fix", "k3=0", "-q",
                 "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out == "" and "warning: wall.png: no board found" in captured.err.splitlines()
    # each photo once: those a "skipping" warning named are not named again
    for name in ("bad.jpg", "copy.jpg", "wall.png"):
        assert sum(name in line for line in captured.err.splitlines()) == 1, (name, captured.err)
    assert main(["calibrate", str(tmp_path), "--pattern", "4x6", "--square", "30mm", "--fix", "k3=0", "--force",
                 "-o", str(out)]) == 0
    captured = capsys.readouterr()  # without --quiet the table says it, once
    assert "wall.png: no board found" not in captured.err and "wall.png" in captured.out
