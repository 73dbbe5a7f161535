"""Capture guidance: each warning fires on a set built to trigger it, and
not on a good set."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import camcal
from camcal.guidance import MIN_TILT_DEG, observability, repeated_poses
from judge_sets import DIST_TRUE, K_TRUE, SIZE, good_set, good_targets, make_set, rendered_views


def codes(cal):
    return [w.code for w in camcal.capture_guidance(cal, store=False)]


def beyond_field_angle(found: dict) -> dict:
    """``found`` (code -> message) without the fisheye field-angle finding and
    a next-views hint that is only its."""
    rest = {k: v for k, v in found.items() if k != "field_angle"}
    if "field_angle" in found and rest.get("next_views", "").startswith("next views: put the board into the image "
                                                                         "corners, out to") and ";" not in rest["next_views"]:
        del rest["next_views"]
    return rest


@pytest.mark.parametrize("seed", [0, 1])
def test_good_set_gives_no_warning(seed):
    obj, img, _ = good_set(seed=seed)
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    assert camcal.capture_guidance(cal) == []
    g = cal.meta["guidance"]
    assert g["codes"] == [] and np.all(np.asarray(g["cells"]) > 0) and g["covered_fraction"] > 0.8
    assert "warnings" not in cal.meta or cal.meta["warnings"] == []
    corr = np.asarray(g["correlation"])
    assert corr.shape == (len(cal.free_parameters),) * 2 and np.allclose(np.diag(corr), 1)


def test_no_tilt():
    targets, _ = good_targets()
    small = [(0.2 * np.cos(a), 0.2 * np.sin(a), 0.05) for a in np.linspace(0, 2 * np.pi, len(targets), endpoint=False)]
    obj, img, _ = make_set(targets, small)
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    warnings = camcal.capture_guidance(cal)
    got = [w.code for w in warnings]
    assert "tilt" in got and "correlated" in got and got[-1] == "next_views"
    assert "focal length and the board distance cannot be separated" in warnings[got.index("tilt")].message
    assert "fx-fy" in warnings[got.index("correlated")].message
    hint = warnings[-1].message
    assert "vertical axis" in hint and "horizontal axis" in hint
    assert any("cannot be separated" in w for w in cal.meta["warnings"])
    assert observability(cal)["tilts_deg"].max() < MIN_TILT_DEG


def test_tilt_in_one_direction_only_is_hinted():
    targets, _ = good_targets()
    about_vertical = [(0.0, 0.5 * (-1) ** k, 0.05) for k in range(len(targets))]
    obj, img, _ = make_set(targets, about_vertical)
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    assert "tilt" not in codes(cal)


def test_poor_coverage_names_the_parts():
    _, rots = good_targets()
    centre = [(640 + 25 * np.cos(a), 480 + 25 * np.sin(a)) for a in range(len(rots))]
    obj, img, _ = make_set(centre, rots)
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    w = {x.code: x.message for x in camcal.capture_guidance(cal, store=False)}
    assert "coverage" in w and "tilt" not in w
    assert "% of the image" in w["coverage"] and "extrapolated" in w["coverage"]
    assert "next views" in w["next_views"]
    # each edge the corners stay far from is named with its distance (the nearest corner's, in px and per cent)
    pts = np.concatenate(cal.image_points)
    (u0, v0), (u1, v1) = pts.min(axis=0), pts.max(axis=0)
    gaps = [("left", u0 + 0.5, SIZE[0]), ("right", SIZE[0] - 0.5 - u1, SIZE[0]), ("top", v0 + 0.5, SIZE[1]),
            ("bottom", SIZE[1] - 0.5 - v1, SIZE[1])]
    said = "; the corners nearest the edges stay " + ", ".join(
        f"{g:.0f} px ({100 * g / n:.0f} %) from the {e}" for e, g, n in gaps[:3]) + \
        f" and {gaps[3][1]:.0f} px ({100 * gaps[3][1] / SIZE[1]:.0f} %) from the bottom: distortion"
    assert said in w["coverage"], w["coverage"]
    assert "bring the board's corners out to all four edges of the image (a board partly outside the frame " \
        "counts with allow_partial=True in detect_chessboard)" in w["next_views"]
    cal.meta = {"options": {"allow_partial": False}}  # the CLI's record: its flag
    assert "counts with --allow-partial)" in camcal.capture_guidance(cal, store=False)[-1].message
    cal.meta = {"options": {"allow_partial": True}}  # where partial boards are used already, not said
    assert "--allow-partial" not in {x.code: x.message for x in camcal.capture_guidance(cal, store=False)}["next_views"]
    # a set missing only the bottom row: says so, and where to put the board next
    targets, rots = good_targets()
    keep = [k for k, t in enumerate(targets) if t[1] < 700]
    obj, img, _ = make_set([targets[k] for k in keep], [rots[k] for k in keep])
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    w = {x.code: x.message for x in camcal.capture_guidance(cal, store=False)}
    assert "bottom" in w["coverage"] and "bottom" in w["next_views"]
    assert re.search(r"; the corner nearest the bottom edge stays \d+ px \(\d+ %\) from it: ", w["coverage"]), w
    assert "bring the board's corners out to the image's bottom edge (" in w["next_views"]
    # a set that leaves a ninth empty but reaches every edge names no edge
    obj, img, _ = good_set()
    cal = camcal.calibrate(obj, img, SIZE)
    corner = [(p[:, 0] > SIZE[0] * 2 / 3) & (p[:, 1] > SIZE[1] * 2 / 3) for p in cal.image_points]
    cal = dataclasses.replace(cal, image_points=[p[~c] for p, c in zip(cal.image_points, corner)])
    w = {x.code: x.message for x in camcal.capture_guidance(cal, store=False)}
    assert "bottom-right" in w["coverage"] and "edge" not in w["coverage"] and "edge" not in w["next_views"], w


def test_too_few_views():
    targets, rots = good_targets()
    obj, img, _ = make_set(targets[:9:2], rots[:9:2])
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    w = {x.code: x.message for x in camcal.capture_guidance(cal, store=False)}
    assert "few_views" in w and "needs at least 8" in w["few_views"]
    assert "more views" in w["next_views"]
    obj, img, _ = good_set()
    assert "few_views" not in codes(camcal.calibrate(obj, img, SIZE, model="brown5"))
    assert "few_views" in codes(camcal.calibrate(obj[:10], img[:10], SIZE, model="thin_prism12"))


def test_undetermined_parameter():
    targets, rots = good_targets()
    obj, img, _ = make_set(targets[:3], rots[:3])
    cal = camcal.calibrate(obj, img, SIZE, model="rational8")
    w = {x.code: x.message for x in camcal.capture_guidance(cal, store=False)}
    assert "undetermined" in w and "(undetermined)" in w["undetermined"]
    obj, img, _ = good_set()
    assert "undetermined" not in codes(camcal.calibrate(obj, img, SIZE, model="rational8"))


def test_last_radial_term_within_its_sigma_of_zero(shared_data):
    """Sony (BoofCV's set): k3 = 0.96 +- 1.29 in brown5, traded off against
    k2 (correlation -0.98); held, it goes."""
    files = sorted((shared_data / "boofcv_sony_chess").glob("*.jpg"))
    found = [d for d in camcal.detect_chessboard_files(files, (4, 6)) if isinstance(d, camcal.Detection)]
    obj, img = [d.object_points(30.0) for d in found], [d.corners for d in found]
    w = {x.code: x.message for x in camcal.capture_guidance(camcal.calibrate(obj, img, (640, 480)), store=False)}
    assert "k3 = 0.963 ± 1.29 is within 1 sigma of 0" in w["weak_term"]
    assert "trades off with k2 (correlation -0.98)" in w["weak_term"]
    assert "(--model brown5 --fix k3=0)" in w["weak_term"]
    held = camcal.calibrate(obj, img, (640, 480), fix={"k3": 0.0})
    assert "weak_term" not in codes(held)


def test_weak_term_alone_asks_for_no_new_views():
    camera = dict(camcal.synth.DEMO_CAMERA, dist=np.array([-0.21, 0.09, 0.0006, -0.0004, 0.0]))  # k3 = 0
    data = camcal.synth.correspondences(20, noise=0.3, seed=0, camera=camera)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    assert codes(cal) == ["weak_term"]  # well captured: nothing to add, a term to hold
    assert codes(camcal.calibrate(data["object_points"], data["image_points"], data["image_size"],
                                  fix={"k3": 0.0})) == []


def _shot_again(obj, img, poses, i, shift=(0.0, 0.0, 0.0), seed=5):
    """The set with view ``i`` taken once more (new 0.2 px noise), the board
    moved by ``shift`` (m) between the shots."""
    r, t = poses[i]
    q = camcal.project_points(obj[i], r, np.asarray(t) + shift, K_TRUE, DIST_TRUE)
    return obj + [obj[i]], img + [q + 0.2 * np.random.default_rng(seed).standard_normal(q.shape)]


def test_a_pose_taken_twice_is_named_and_asks_for_no_new_views():
    obj, img, poses = good_set()
    obj2, img2 = _shot_again(obj, img, poses, 2)
    cal = camcal.calibrate(obj2, img2, SIZE, model="brown5")
    (i, j, moved), = repeated_poses(cal)
    assert (i, j) == (2, len(obj)) and moved < 0.1             # the same pose to the fit's noise
    w = camcal.capture_guidance(cal, store=False)
    assert [x.code for x in w] == ["repeated"]                 # the remedy is to drop one: no next_views
    assert "1 pair of views shows the board in the same pose" in w[0].message
    assert f"view 3 and view {len(obj) + 1}" in w[0].message  # numbered from 1, as every message numbers views
    cal.meta["files"] = [f"/photos/v{k:02d}.png" for k in range(len(obj2))]
    assert f"v02.png and v{len(obj):02d}.png" in camcal.capture_guidance(cal, store=False)[0].message
    # moved by 4 mm at 0.5 m (about 6.5 px): another pose, however alike
    obj3, img3 = _shot_again(obj, img, poses, 2, shift=(0.004, 0.0, 0.0))
    far = camcal.calibrate(obj3, img3, SIZE, model="brown5")
    assert repeated_poses(far) == [] and codes(far) == []


def test_guidance_in_cli_warnings_survive_save(tmp_path):
    from camcal import io

    obj, img, _ = make_set(good_targets()[0][:5], good_targets()[1][:5])
    cal = camcal.calibrate(obj, img, SIZE, model="brown5")
    camcal.capture_guidance(cal)
    io.save(cal, tmp_path / "c.json")
    back = camcal.load(tmp_path / "c.json")
    assert any("needs at least" in w for w in back.meta["warnings"])
    assert "few_views" in back.meta["guidance"]["codes"]


def test_rendered_good_set_gives_no_warning_and_a_subset_does():
    obj, img, size, _ = rendered_views(10, seed=11)
    assert codes(camcal.calibrate(obj, img, size, model="brown5")) == []
    got = codes(camcal.calibrate(obj[:4], img[:4], size, model="brown5"))
    assert "few_views" in got and got[-1] == "next_views"


@pytest.mark.parametrize("seed", [0, 1])
def test_double_sphere_near_xi_zero_is_the_unified_model_not_a_capture_problem(seed):
    # A noisy fit of a unified-model lens does not land at xi = 0 exactly:
    # xi within its sigma of 0, or tied to fx, is the same degeneracy.
    camera = {"image_size": (1280, 960), "K": np.array([[450.0, 0, 640], [0, 450, 480], [0, 0, 1]]),
              "dist": np.array([0.0, 0.55]), "model": "double_sphere"}
    data = camcal.synth.correspondences(15, noise=0.1, seed=seed, camera=camera)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model="double_sphere")
    w = beyond_field_angle({x.code: x.message for x in camcal.capture_guidance(cal, store=False)})
    assert list(w) == ["undetermined"] and "unified camera model" in w["undetermined"]
    assert "--model fisheye4" in w["undetermined"]


def test_a_well_determined_double_sphere_gets_only_the_field_angle_finding():
    camera = {"image_size": (1280, 960), "K": np.array([[450.0, 0, 640], [0, 450, 480], [0, 0, 1]]),
              "dist": np.array([-0.25, 0.6]), "model": "double_sphere"}
    data = camcal.synth.correspondences(15, noise=0.1, seed=0, camera=camera)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model="double_sphere")
    # its fx, fy, xi, alpha correlate by the model's nature, not the views'; the
    # random poses reach 62 degrees from the axis, the image corners are at 81
    assert codes(cal) == ["field_angle", "next_views"]
    assert "the corners reach 62 degrees from the optical axis, the image corners lie at 81" in \
        capture_guidance_messages(cal)[0]


def capture_guidance_messages(cal):
    return [w.message for w in camcal.capture_guidance(cal, store=False)]


def test_the_field_angle_finding_is_about_the_outer_angles_only():
    # Random poses reach 50 of the image corners' 63 degrees: said. With
    # corners out to 5 degrees of the image corners (a view there), not.
    from camcal.guidance import _field_angles

    camera = {"image_size": (800, 600), "K": np.array([[450.0, 0, 400], [0, 450, 300], [0, 0, 1]]),
              "dist": np.array([0.02, -0.01, 0.001, 0.0]), "model": "fisheye4"}
    data = camcal.synth.correspondences(15, noise=0.1, seed=0, camera=camera)
    cal = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"], model="fisheye4")
    seen, image = _field_angles(cal)
    assert round(seen) == 50 and round(image) == 63
    assert "field_angle" in codes(cal)
    # pixels 5 degrees inside each image corner, as the corners of one more view
    corner = np.array([[0.0, 0.0], [799.0, 0.0], [0.0, 599.0], [799.0, 599.0]])
    rays = camcal.unproject_points(corner, cal.K, cal.dist, model="fisheye4", normalize=True)
    theta = np.arccos(rays[:, 2]) - np.radians(5.0)
    inward = np.c_[np.sin(theta) * rays[:, 0] / np.hypot(rays[:, 0], rays[:, 1]),
                   np.sin(theta) * rays[:, 1] / np.hypot(rays[:, 0], rays[:, 1]), np.cos(theta)]
    reached = camcal.project_camera_points(inward, cal.K, cal.dist, model="fisheye4")
    wide = dataclasses.replace(cal, image_points=list(cal.image_points) + [reached])
    assert _field_angles(wide)[0] == pytest.approx(image - 5.0)
    assert "field_angle" not in codes(wide)


def test_a_principal_point_outside_the_image_is_said():
    data = camcal.synth.correspondences(10, noise=0.2)
    good = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"])
    assert "principal_point" not in [w.code for w in camcal.capture_guidance(good, store=False)]
    w, h = good.image_size
    # a focal length held far from the camera's pulls the principal point out
    bad = camcal.calibrate(data["object_points"], data["image_points"], data["image_size"],
                           fix={"fx": 0.5 * good.fx, "fy": 1.5 * good.fy})
    outside = [n for n, v, s in (("cx", bad.cx, w), ("cy", bad.cy, h)) if not -0.5 <= v <= s - 0.5]
    found = [x for x in camcal.capture_guidance(bad, store=False) if x.code == "principal_point"]
    assert outside and found, (bad.cx, bad.cy)
    held = dataclasses.replace(good, K=good.K.copy(), std={k: v for k, v in good.std.items() if k != "cx"},
                               fixed={**good.fixed, "cx": -40.0})
    held.K[0, 2] = -40.0  # held there by the user: their choice, not a finding
    assert "principal_point" not in [x.code for x in camcal.capture_guidance(held, store=False)]
    moved = dataclasses.replace(good, K=good.K.copy())
    moved.K[1, 2] = h + 3.0
    found = [x for x in camcal.capture_guidance(moved, store=False) if x.code == "principal_point"]
    assert len(found) == 1 and f"cy = {h + 3.0:.1f} px lies outside the {w}x{h} image" in found[0].message


def test_held_values_the_photos_contradict_are_named_the_tie_too():
    from types import SimpleNamespace

    from camcal.judge import _held_values_warning

    K = np.array([[880.0, 0, 640], [0, 800, 480], [0, 0, 1]])
    cam = {"K": K, "dist": [-0.1, 0.02, 0, 0, 0], "image_size": (1280, 960), "model": "brown5"}
    d = camcal.synth.correspondences(12, noise=0.2, camera=cam)

    def warning(**kw):
        kw = {"estimate_skew": False, "fix_aspect_ratio": False, **kw}
        cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"], **kw)
        return _held_values_warning(camcal, cal, d["object_points"], d["image_points"], d["image_size"],
                                        SimpleNamespace(keep_outliers=True), kw)

    assert warning(fix={"fy": 800.0}) == ""  # the true value
    assert warning(fix={"fy": 700.0}).startswith("held fy = 700 (the photos give 799.")
    # a correct fy with a wrong tie: the tie is named, not fy
    tie = warning(fix={"fy": 800.0}, fix_aspect_ratio=True)
    assert tie.startswith("held the aspect ratio fx/fy = 1 (the photos give 1.10") and "fy = 800" not in tie
    assert tie.endswith("(drop --fix-aspect-ratio)")
    assert warning(fix={"cx": 640.0, "cy": 480.0}) == ""  # held at the true centre
    # lens terms too: a wrong k1 is named with what the photos give; the true one, or k3 = 0 (true), is not
    k1 = warning(fix={"k1": 0.3})
    assert k1.startswith("held k1 = 0.3 (the photos give -0.1") and k1.endswith("(drop it from --fix)"), k1
    assert warning(fix={"k1": -0.1, "k3": 0.0}) == ""
    # intrinsics are judged with the lens holds kept, and the lens holds with the intrinsics held: one wrong
    # hold bends the other group's fit, which the message says where both are named
    both = warning(fix={"fx": 700.0, "k2": 1.0})
    assert both.startswith("held fx = 700 (the photos give ") and "; held k2 = 1 (the photos give " in both, both
    assert both.endswith("one wrong hold can make another look wrong: check the one you are least sure of first")
    assert warning(fix={"fx": 880.0, "k2": 0.02}) == ""  # both right
    # only the user's holds are judged (--model auto's hold of a weak term is its own)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"], fix={"k1": 0.3})
    assert _held_values_warning(camcal, cal, d["object_points"], d["image_points"], d["image_size"],
                                SimpleNamespace(keep_outliers=True), {"fix": {"k1": 0.3}}, mine=set()) == ""


def test_a_held_intrinsic_is_judged_with_the_lens_holds_kept():
    # On 4 Sony views, freeing the held lens terms too leaves fy at 641 ± 44: too loose to contradict fy = 600.
    from types import SimpleNamespace

    from camcal.judge import _final_fit, _held_values_warning

    src = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "boofcv_sony_chess"
    if not src.is_dir():
        pytest.skip(f"{src} missing")
    found = camcal.detect_chessboard_files(sorted(src.glob("*.jpg"))[:4], (4, 6))
    obj, img = [f.object_points(30.0) for f in found], [f.corners for f in found]
    args = SimpleNamespace(keep_outliers=False)
    kw = {"estimate_skew": False, "fix_aspect_ratio": False,
          "fix": {"fy": 600.0, "k2": 0.0, "k3": 0.0, "p1": 0.0, "p2": 0.0}}
    cal, _ = _final_fit(camcal, obj, img, (640, 480), "brown5", args, kw)
    said = _held_values_warning(camcal, cal, obj, img, (640, 480), args, kw)
    assert said.startswith("held fy = 600 (the photos give 67"), said


def test_views_needed_count_the_free_lens_terms():
    from camcal.guidance import MIN_VIEWS, _views_needed

    d = camcal.synth.correspondences(13, noise=0.2)

    def needed(**kw):
        return _views_needed(camcal.calibrate(d["object_points"], d["image_points"], d["image_size"], **kw))

    assert needed(model="thin_prism12") == (MIN_VIEWS["thin_prism12"], "thin_prism12")
    assert needed(model="thin_prism12", fix={"s1": 0, "s2": 0, "s3": 0, "s4": 0}) == (MIN_VIEWS["rational8"], "rational8")
    assert needed(model="brown5", fix={"k3": 0, "p1": 0, "p2": 0}) == (MIN_VIEWS["radial3"], "radial3")
    assert needed(model="brown5", fix={"k3": 0}) == (MIN_VIEWS["brown5"], "brown5")
    assert needed(model="fisheye4", fix={"k4": 0}) == (MIN_VIEWS["fisheye4"], "fisheye4")


def test_a_kept_view_that_fits_much_worse_than_the_others_is_named():
    from camcal.judge import _odd_views_warning

    a = camcal.synth.correspondences(10, noise=0.02, seed=1)
    other = dict(camcal.synth.DEMO_CAMERA, dist=[-0.18, 0.09, 0.0006, -0.0004, -0.02])  # k1 -0.21 in the rest
    b = camcal.synth.correspondences(1, noise=0.02, seed=2, camera=other)
    cal = camcal.calibrate(a["object_points"] + b["object_points"], a["image_points"] + b["image_points"],
                           a["image_size"])
    names = [f"a{i}.png" for i in range(10)] + ["b0.png"]
    said = _odd_views_warning(cal, names)
    assert said.startswith("b0.png (0.") and " fits " in said and "times worse than the median view" in said, said
    assert "a1.png" not in said
    # a consistent set, and one whose views all fit to 0.01 px (a rendered set: below the floor), name none
    good = camcal.synth.correspondences(12, noise=0.3, seed=3)
    assert _odd_views_warning(camcal.calibrate(good["object_points"], good["image_points"], good["image_size"])) == ""
    tiny = [p + np.random.default_rng(k).normal(0, 0.002 if k else 0.03, p.shape) for k, p in enumerate(
        camcal.synth.correspondences(12, seed=3)["image_points"])]
    assert _odd_views_warning(camcal.calibrate(good["object_points"], tiny, good["image_size"])) == ""


def test_a_calibration_without_views_is_refused_not_judged(tmp_path):
    """A ROS file holds only the camera: no 'cover 0 %' and 'take 8 more views'."""
    d = camcal.synth.correspondences(10, noise=0.2)
    cal = camcal.calibrate(d["object_points"], d["image_points"], d["image_size"])
    cal.save(tmp_path / "cam_ros.yaml")
    camera_only = camcal.load(tmp_path / "cam_ros.yaml")
    with pytest.raises(camcal.InvalidInputError, match="holds no views .* nothing to judge the capture by"):
        camcal.capture_guidance(camera_only)
    assert "warnings" not in (camera_only.meta or {})
