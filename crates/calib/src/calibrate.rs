//! Calibration from correspondences: validate, initialise, refine, judge.
//!
//! The pipeline, in the order of the lecture and of Zhang's paper:
//!
//! 1. a homography per view ([`crate::homography`], planar targets on `Z = 0`);
//! 2. closed-form intrinsics from `V b = 0` and the extrinsics of each view
//!    ([`crate::closed_form`]), with held parameters put in and the skew
//!    at 0 (freed by the refinement: a free skew in the closed form takes
//!    up the lens distortion);
//! 3. maximum-likelihood refinement of everything by sparse
//!    Levenberg-Marquardt ([`crate::refine`]); for the models beyond
//!    Brown-Conrady (rational, thin prism, fisheye) first with the lens
//!    terms other than `k1, k2` held (a robust start), then with the whole
//!    model;
//! 4. residuals, RMS and the covariance of the estimate ([`crate::covariance`]);
//! 5. the checks that the views determine the intrinsics: not all boards
//!    parallel ([`MIN_TILT_SPREAD_DEG`]; also from the homographies where
//!    the closed form fails and before the fisheye models' start), and each
//!    free `fx`,
//!    `fy`, `cx`, `cy`, `skew` must have a standard deviation of at most
//!    [`MAX_RELATIVE_STD`] of the focal length, otherwise the result is a
//!    [`camcal_geom::ErrorKind::Degenerate`] error, never a calibration. A
//!    rational model that leaves one of its lens terms free is judged by
//!    `brown5` on the same views (a witness).
//!
//! Zhang's closed form needs `B = K^-T K^-1` positive definite, which noise
//! and lens distortion break when the boards are tilted little (below
//! about 20 degrees). The start then falls back to the fisheye models' own
//! ([`crate::fisheye_init`]): the principal point at the image centre and a
//! search over one focal length. The refinement frees everything again, and
//! step 5 judges the result.
//!
//! With an initial guess of the camera ([`Options::guess`]), step 2 is
//! replaced by a pose from each view's own points (homography or, for a
//! non-planar target, the DLT of `[R | t]`), so non-planar targets work too.

use camcal_geom::rotation::nearest_rotation;
use camcal_geom::{
    parameter_index, Camera, DistortionModel, Error, ErrorKind, Intrinsics, Pose, Result, MAX_DECOMPOSITION_ITERATIONS,
    NUM_PARAMETERS, PARAMETER_NAMES,
};
use nalgebra::{DMatrix, Matrix3, Vector3};
use rayon::prelude::*;

use crate::closed_form::{
    extrinsics_from_homography, intrinsics_from_homographies, require_views, views_needed, Constraints,
};
use crate::covariance::{covariance, covariance_from_blocks, Covariance};
use crate::fisheye_init::fisheye_start;
use crate::homography::{fit_homography, spread_ratio};
use crate::refine::{ill_conditioned, refine, Parameterization, RefineOptions, StopReason, View};

/// The largest standard deviation of a free `fx`, `fy`, `cx`, `cy` or skew, as a
/// fraction of the focal length, that [`calibrate`] returns (`0.2`: the focal
/// length to 20 %, the optical axis to about 11 degrees). Beyond it the views
/// do not determine the intrinsics: the boards are (nearly) parallel to each
/// other, or too few. Typical calibrations are at 0.001-0.01.
pub const MAX_RELATIVE_STD: f64 = 0.2;

/// [`MAX_RELATIVE_STD`] for a fit that started from the focal-length search
/// because the closed form failed: there the views are weak by definition,
/// and a lens model can mimic tilts that are not there (boards facing a
/// wide-angle lens fit with a pinhole model at `fx` far off, to 13-19 %).
pub const MAX_RELATIVE_STD_FALLBACK: f64 = 0.05;

/// The largest focal length, in pixels, that a held `fx` or `fy` may have.
pub const MAX_FOCAL: f64 = 1e9;

/// The largest held aspect ratio `fx / fy` (and the smallest, its inverse).
pub const MAX_ASPECT: f64 = 1e3;

/// The smallest largest angle between two boards' normals, in degrees,
/// that [`calibrate`] accepts while a focal length is free.
pub const MIN_TILT_SPREAD_DEG: f64 = 3.0;

/// A held aspect ratio `fx / fy` within [`MAX_ASPECT`] either way.
fn check_aspect(a: f64) -> Result<()> {
    if (1.0 / MAX_ASPECT..=MAX_ASPECT).contains(&a) {
        return Ok(());
    }
    Err(Error::invalid(format!("aspect ratio fx/fy must be between {} and {MAX_ASPECT}, got {a:?}", 1.0 / MAX_ASPECT)))
}

/// Settings of [`calibrate`].
#[derive(Clone, Debug)]
pub struct Options {
    /// The distortion model to estimate.
    pub model: DistortionModel,
    /// Parameters held at a value: `(index into PARAMETER_NAMES, value)`.
    pub fixed: Vec<(usize, f64)>,
    /// Estimate the skew (otherwise held at its fixed value, default 0).
    pub estimate_skew: bool,
    /// Hold `fx / fy` at this ratio.
    pub aspect_ratio: Option<f64>,
    /// An initial camera (required for non-planar targets).
    pub guess: Option<Camera>,
    /// Levenberg-Marquardt settings.
    pub refine: RefineOptions,
}

impl Options {
    /// Default options for a model: nothing held but the skew, at 0.
    pub fn new(model: DistortionModel) -> Options {
        Options {
            model,
            fixed: Vec::new(),
            estimate_skew: false,
            aspect_ratio: None,
            guess: None,
            refine: RefineOptions::default(),
        }
    }

    /// Holds the named parameter at `value`.
    pub fn fix(mut self, name: &str, value: f64) -> Result<Options> {
        let i = parameter_index(name)?;
        self.fixed.retain(|(j, _)| *j != i);
        self.fixed.push((i, value));
        Ok(self)
    }

    fn fixed_value(&self, index: usize) -> Option<f64> {
        self.fixed.iter().find(|(i, _)| *i == index).map(|(_, v)| *v)
    }
}

/// The result of [`calibrate`].
#[derive(Clone, Debug)]
pub struct Calibration {
    /// The calibrated camera.
    pub camera: Camera,
    /// The closed-form (or guessed) starting camera.
    pub initial: Camera,
    /// Pose of each view, board to camera.
    pub poses: Vec<Pose>,
    /// Observed minus projected pixel of every point, per view.
    pub residuals: Vec<Vec<[f64; 2]>>,
    /// `sqrt(sum |r|^2 / N)` over all points.
    pub rms: f64,
    /// The same per view.
    pub per_view_rms: Vec<f64>,
    /// Uncertainty of the estimate.
    pub covariance: Covariance,
    /// The parameterisation that was estimated.
    pub parameterization: Parameterization,
    /// Levenberg-Marquardt iterations.
    pub iterations: usize,
    /// Why the refinement stopped.
    pub stop_reason: StopReason,
}

fn validate(views: &[View], image_size: [f64; 2]) -> Result<()> {
    if !(image_size[0] > 0.0 && image_size[1] > 0.0) || !image_size.iter().all(|v| v.is_finite()) {
        return Err(Error::invalid(format!(
            "image_size must be (width, height) in pixels, both positive; got ({}, {})",
            image_size[0], image_size[1]
        )));
    }
    if views.is_empty() {
        return Err(Error::invalid("no views given; pass one array of points per image"));
    }
    for (i, v) in views.iter().enumerate() {
        if v.object.len() != v.image.len() {
            return Err(Error::invalid(format!(
                "view {i}: {} object points but {} image points; each object point needs its image point",
                v.object.len(),
                v.image.len()
            )));
        }
        if v.object.len() < 4 {
            return Err(Error::invalid(format!(
                "view {i}: {} points; each view needs at least 4 (drop the view or detect more corners)",
                v.object.len()
            )));
        }
        if let Some(j) = v.object.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(Error::invalid(format!("view {i}: object point {j} is not finite (NaN or inf); remove it")));
        }
        if let Some(j) = v.image.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(Error::invalid(format!("view {i}: image point {j} is not finite (NaN or inf); remove it")));
        }
    }
    Ok(())
}

/// The widest range of a starting guess's or a held focal length, in
/// multiples of the image's larger side: from a fisheye's (about a third)
/// with a wide margin to a long telephoto's on small pixels (a few
/// hundred). A value outside it is a mistake (a focal length in mm, a
/// wrong image size), from which the fit would wander to any answer.
pub const GUESS_FOCAL_RANGE: [f64; 2] = [1e-2, 1e3];

/// Where a range-checked value of `fx`, `fy`, `cx` or `cy` comes from.
#[derive(Clone, Copy)]
enum Given {
    /// The starting camera (`Options::guess`).
    Guess,
    /// A held value (`Options::fixed`).
    Held,
    /// A focal length the aspect-ratio tie sets from the other, held one.
    Tied,
}

/// Values `(index, value)` of `fx`, `fy` (indices 0, 1) outside
/// [`GUESS_FOCAL_RANGE`], of `cx`, `cy` (2, 3) more than ten images away
/// from the image, or of a skew (4) beyond the largest focal length, are
/// refused, with what they are; other indices, and
/// values that are not finite (refused elsewhere as such), are not judged
/// here.
fn check_plausible(given: Given, values: &[(usize, f64)], image_size: [f64; 2]) -> Result<()> {
    let side = image_size[0].max(image_size[1]);
    let [lo, hi] = GUESS_FOCAL_RANGE;
    let (what, to_do) = match given {
        Given::Guess => ("intrinsics_guess", ["give", "or no guess"]),
        Given::Held | Given::Tied => ("fix", ["hold", "or free it"]),
    };
    let [verb, other] = to_do;
    for &(i, v) in values.iter().filter(|(_, v)| v.is_finite()) {
        let (w, h) = (image_size[0], image_size[1]);
        let name = match (given, i) {
            (Given::Tied, 0) => "fx (the held fy times the held aspect ratio)",
            (Given::Tied, 1) => "fy (the held fx over the held aspect ratio)",
            _ => PARAMETER_NAMES.get(i).copied().unwrap_or("?"),
        };
        if i < 2 && !(v >= lo * side && v <= hi * side) {
            return Err(Error::invalid(format!(
                "{what}: {name} = {} px is not a focal length of a {w}x{h} image ({lo} to {hi} times its larger \
                 side): {verb} the focal length in pixels (focal length in mm / pixel pitch in mm), {other}",
                shown(v)
            )));
        }
        if i == 4 && v.abs() > hi * side {
            return Err(Error::invalid(format!(
                "{what}: skew = {} px is not a skew of a {w}x{h} image (at most {hi} times its larger side, as a \
                 focal length; a camera's is near 0): {verb} it in pixels, {other}",
                shown(v)
            )));
        }
        let size = if i == 2 { w } else { h };
        if (2..4).contains(&i) && !(v >= -10.0 * size && v <= 11.0 * size) {
            return Err(Error::invalid(format!(
                "{what}: {name} = {} px lies more than ten images away from the {w}x{h} image: {verb} the \
                 principal point in pixels (about the image's centre), {other}",
                shown(v)
            )));
        }
    }
    Ok(())
}

/// A starting camera is judged by [`check_plausible`]; values that `fixed`
/// holds (and so replace) are not.
fn check_guess(guess: &Camera, image_size: [f64; 2], fixed: &[(usize, f64)]) -> Result<()> {
    let values: Vec<(usize, f64)> =
        (0..4).filter(|i| !fixed.iter().any(|(j, _)| j == i)).map(|i| (i, guess.params[i])).collect();
    check_plausible(Given::Guess, &values, image_size)
}

/// A number in a message with `places` decimals, or in exponent form
/// where those would show none of its digits (`0.00` for 1e-5).
fn decimals(v: f64, places: usize) -> String {
    if v != 0.0 && v.abs() < 0.5 * 10f64.powi(-(places as i32)) {
        format!("{v:.2e}")
    } else {
        format!("{v:.places$}")
    }
}

/// A number in a message: as written (`4.2`, `640`) unless very large or
/// small (`1e9`, `1e-7`), where every digit would hide its size.
fn shown(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Whether a view's points lie on `Z = 0` (to rounding, relative to the
/// target's extent).
fn is_planar(view: &View) -> bool {
    let extent = view.object.iter().fold(0.0f64, |a, p| a.max(p.x.abs()).max(p.y.abs()));
    view.object.iter().all(|p| p.z.abs() <= 1e-9 * (1.0 + extent))
}

fn xy(view: &View) -> Vec<[f64; 2]> {
    view.object.iter().map(|p| [p.x, p.y]).collect()
}

/// With the aspect ratio held, a held `fx` (or `fy`) holds the other too.
fn with_tied_values(options: &Options) -> Result<Options> {
    let mut o = options.clone();
    if let Some(a) = o.aspect_ratio {
        check_aspect(a)?;
        match (o.fixed_value(0), o.fixed_value(1)) {
            (Some(fx), None) => o.fixed.push((1, fx / a)),
            (None, Some(fy)) => o.fixed.push((0, a * fy)),
            (Some(fx), Some(fy)) if (fx / fy - a).abs() > 1e-12 * a || (fx / fy).is_nan() => {
                return Err(Error::invalid(format!(
                    "fix: fx = {fx:?} and fy = {fy:?} give fx/fy = {:?}, but the aspect ratio is held at {a:?}: \
                     hold one of fx and fy, or do not hold the aspect ratio",
                    fx / fy
                )));
            }
            _ => {}
        }
    }
    Ok(o)
}

/// The parameterisation of `options`.
fn parameterization(options: &Options) -> Result<Parameterization> {
    let mut free = [false; NUM_PARAMETERS];
    for (i, f) in free.iter_mut().enumerate() {
        *f = match i {
            0..=3 => true,
            4 => options.estimate_skew,
            _ => options.model.estimates_param(i),
        };
    }
    for &(i, v) in &options.fixed {
        if i >= NUM_PARAMETERS {
            return Err(Error::invalid(format!(
                "fix: parameter index {i} does not exist; the parameters are 0..{NUM_PARAMETERS} (PARAMETER_NAMES)"
            )));
        }
        if !v.is_finite() {
            return Err(Error::invalid(format!("fix: {} = {v} is not finite", PARAMETER_NAMES[i])));
        }
        if i < 2 && !(v > 0.0 && v <= MAX_FOCAL) {
            return Err(Error::invalid(format!(
                "fix: {} = {v:?} is not a focal length; hold it at a value in (0, {MAX_FOCAL:e}] pixels",
                PARAMETER_NAMES[i]
            )));
        }
        if i >= 5 && !options.model.estimates_param(i) && v != 0.0 {
            return Err(Error::invalid(format!(
                "fix: model {:?} has no {}; it can only be held at 0 (choose a larger model)",
                options.model.name(),
                PARAMETER_NAMES[i]
            )));
        }
        free[i] = false;
    }
    if let (Some(fx), Some(fy)) = (options.fixed_value(0), options.fixed_value(1)) {
        if !(1.0 / MAX_ASPECT..=MAX_ASPECT).contains(&(fx / fy)) {
            return Err(Error::invalid(format!(
                "fix: fx = {fx:?} and fy = {fy:?} give fx/fy = {:?}; it must be between {} and {MAX_ASPECT}",
                fx / fy,
                1.0 / MAX_ASPECT
            )));
        }
    }
    let mut aspect = options.aspect_ratio;
    if let Some(a) = aspect {
        check_aspect(a)?;
        if !free[0] && !free[1] {
            aspect = None; // both held: nothing to tie
        } else {
            free[0] = false;
            if options.fixed_value(1).is_some() {
                free[1] = false;
            }
        }
    }
    Ok(Parameterization { free, aspect_ratio: aspect })
}

/// Pose of a view from its own points and a known camera: undistorted
/// normalised rays, then a homography (planar) or the DLT of `[R | t]`.
fn pose_from_camera(camera: &Camera, view: &View, index: usize) -> Result<Pose> {
    // Rays within 78 degrees of the axis, as points of the plane z = 1 (a
    // fisheye sees beyond 90 degrees; those rays have no such point).
    let mut object = Vec::with_capacity(view.object.len());
    let mut rays = Vec::with_capacity(view.object.len());
    let mut outside = 0;
    for (x, m) in view.object.iter().zip(&view.image) {
        match camera.unproject_ray(*m) {
            Some(r) if r.z > 0.2 * r.norm() => {
                object.push(*x);
                rays.push([r.x / r.z, r.y / r.z]);
            }
            Some(_) => {}
            None => outside += 1,
        }
    }
    let needed = if is_planar(view) { 4 } else { 6 };
    if rays.len() < needed {
        return Err(Error::invalid(format!(
            "view {index}: only {} of {} points can start a pose with the initial camera ({outside} outside its \
             valid region); check the initial camera or drop the view",
            rays.len(),
            view.object.len()
        )));
    }
    let identity = Intrinsics { fx: 1.0, fy: 1.0, cx: 0.0, cy: 0.0, skew: 0.0 };
    if is_planar(view) {
        let plane: Vec<[f64; 2]> = object.iter().map(|p| [p.x, p.y]).collect();
        let h = fit_homography(&plane, &rays, &format!("view {index}"))?;
        extrinsics_from_homography(&identity, &h)
    } else {
        pose_dlt(&object, &rays, index)
    }
}

/// `[R | t]` from 3-D points and normalised rays by the DLT (>= 6 points).
fn pose_dlt(object: &[Vector3<f64>], rays: &[[f64; 2]], index: usize) -> Result<Pose> {
    if object.len() < 6 {
        return Err(Error::invalid(format!(
            "view {index}: a non-planar target needs at least 6 points per view, got {}",
            object.len()
        )));
    }
    let n = object.len() as f64;
    let mean = object.iter().fold(Vector3::zeros(), |a, p| a + p) / n;
    let scale = object.iter().map(|p| (p - mean).norm()).sum::<f64>() / n;
    let s = if scale > 0.0 { 3f64.sqrt() / scale } else { 1.0 };
    let mut a = DMatrix::<f64>::zeros(2 * object.len().max(6), 12);
    for (k, (p, r)) in object.iter().zip(rays).enumerate() {
        let q = (p - mean) * s;
        let x = [q.x, q.y, q.z, 1.0];
        for c in 0..4 {
            a[(2 * k, c)] = x[c];
            a[(2 * k, 8 + c)] = -r[0] * x[c];
            a[(2 * k + 1, 4 + c)] = x[c];
            a[(2 * k + 1, 8 + c)] = -r[1] * x[c];
        }
    }
    let v_t = a
        .try_svd(false, true, f64::EPSILON, MAX_DECOMPOSITION_ITERATIONS)
        .and_then(|svd| svd.v_t.map(|v_t| (v_t, svd.singular_values)));
    let (v_t, singular_values) = v_t.ok_or_else(|| Error::degenerate(format!("view {index}: DLT failed")))?;
    let imin = singular_values.imin();
    // A second null direction: the points do not fix the 11 unknowns
    // (coplanar, as a flat target's points, collinear, or too few distinct).
    let second =
        (0..singular_values.len()).filter(|&i| i != imin).map(|i| singular_values[i]).fold(f64::INFINITY, f64::min);
    if !(second > 1e-9 * singular_values.max()) {
        return Err(Error::degenerate(format!(
            "view {index}: the 3-D points are coplanar or collinear; DLT is degenerate"
        )));
    }
    let h = v_t.row(imin);
    let m = Matrix3::new(h[0], h[1], h[2], h[4], h[5], h[6], h[8], h[9], h[10]);
    let t_n = Vector3::new(h[3], h[7], h[11]);
    let det = m.determinant();
    if !(det.abs() > 0.0) {
        return Err(Error::degenerate(format!(
            "view {index}: the 3-D points are coplanar or collinear; DLT is degenerate"
        )));
    }
    let sign = det.signum();
    let k = sign / det.abs().cbrt();
    let r = nearest_rotation(&(m * k));
    // Undo the normalisation: X_n = s (X - mean), so t = k t_n - R mean (in scaled units) / s.
    let t = (t_n * k) / s - r * mean;
    Ok(Pose::from_rotation(&r, t))
}

/// Calibrates a camera from per-view correspondences.
pub fn calibrate(views: &[View], image_size: [f64; 2], options: &Options) -> Result<Calibration> {
    validate(views, image_size)?;
    check_plausible(Given::Held, &options.fixed, image_size)?; // (first: the values as the user gave them)
    let given = options;
    let options = &with_tied_values(options)?;
    let par = parameterization(options)?;
    let tied: Vec<(usize, f64)> =
        options.fixed.iter().filter(|(i, _)| !given.fixed.iter().any(|(j, _)| j == i)).copied().collect();
    check_plausible(Given::Tied, &tied, image_size)?;
    for (i, v) in views.iter().enumerate() {
        if is_planar(v) && spread_ratio(&xy(v)) < 1e-9 {
            return Err(Error::degenerate(format!(
                "view {i}: the object points are collinear; a view must show the board's two directions"
            )));
        }
    }
    let mut fell_back = false; // to the focal-length search, from a failed closed form
    let (initial, poses) = match &options.guess {
        Some(guess) => {
            check_guess(guess, image_size, &options.fixed)?;
            let mut cam = *guess;
            cam.model = options.model;
            if !options.estimate_skew {
                cam.params[4] = 0.0; // held at 0 unless fixed below
            }
            for &(i, v) in &options.fixed {
                cam.params[i] = v;
            }
            let poses: Result<Vec<Pose>> =
                views.par_iter().enumerate().map(|(i, v)| pose_from_camera(&cam, v, i)).collect();
            (cam, poses?)
        }
        None if options.model.is_pinhole() => match closed_form_start(views, image_size, options, &par) {
            Err(e)
                if e.kind() == ErrorKind::Degenerate
                    && views.len() >= views_needed(&closed_form_constraints(options, &par)) =>
            {
                if let Ok(hs) = homographies(views) {
                    require_not_parallel(&nominal_normals(&hs, image_size), &par, "from the homographies")?;
                }
                fell_back = true;
                focal_search_start(views, image_size, options, &par).map_err(|_| e)?
            }
            start => start?,
        },
        None => {
            // As where the closed form fails: the fisheye models' fits can
            // tilt parallel boards apart (5 shifted copies of one photo:
            // 1.7 degrees here, 6.7 as fitted by fisheye4), and fit a
            // focal length to one view (the lens curve's shape alone).
            if views.iter().all(is_planar) {
                require_two_per_view(views.len(), &par)?;
                if let Ok(hs) = homographies(views) {
                    require_not_parallel(&nominal_normals(&hs, image_size), &par, "from the homographies")?;
                }
            }
            focal_search_start(views, image_size, options, &par)?
        }
    };
    // Stage 1: radial k1, k2 only, for a robust start of the larger models
    // (those with terms beyond Brown-Conrady's, and the fisheye models).
    let mut stage1 = par.clone();
    let large = matches!(
        options.model,
        DistortionModel::Rational8
            | DistortionModel::ThinPrism12
            | DistortionModel::Fisheye4
            | DistortionModel::DoubleSphere
    );
    let mut staged = false;
    for i in 5..NUM_PARAMETERS {
        if large && stage1.free[i] && !matches!(i, 5 | 6) {
            stage1.free[i] = false;
            staged = true;
        }
    }
    let mut iterations = 0;
    let (mut camera, mut poses) = (initial, poses);
    if staged {
        let r = refine(&camera, &poses, views, &stage1, &options.refine)?;
        iterations += r.iterations;
        camera = r.camera;
        poses = r.poses;
    }
    let r = refine(&camera, &poses, views, &par, &options.refine)?;
    iterations += r.iterations;
    let (camera, poses) = (r.camera, r.poses);
    let mut residuals = Vec::with_capacity(views.len());
    let mut per_view_rms = Vec::with_capacity(views.len());
    let mut total = 0.0;
    let mut count = 0usize;
    for (v, p) in views.iter().zip(&poses) {
        let rot = p.rotation();
        let res: Vec<[f64; 2]> = v
            .object
            .iter()
            .zip(&v.image)
            .map(|(x, m)| {
                let q = camera.project(&(rot * x + p.tvec)).unwrap_or([f64::INFINITY; 2]);
                [m[0] - q[0], m[1] - q[1]]
            })
            .collect();
        let ss: f64 = res.iter().map(|r| r[0] * r[0] + r[1] * r[1]).sum();
        per_view_rms.push((ss / res.len() as f64).sqrt());
        total += ss;
        count += res.len();
        residuals.push(res);
    }
    // The last iteration's blocks where the refinement kept them: in
    // square-root form as they are, in Gram form unless too ill-conditioned
    // for it at the solution. Otherwise (also where a step or decrease test
    // stopped it, which keeps none) `covariance` builds them at the
    // solution and chooses the form by its conditioning. Where both forms
    // are well-conditioned they give the same covariance to rounding.
    let cov = match &r.final_blocks {
        Some(blocks) if blocks.iter().all(|b| b.r.is_some()) || !ill_conditioned(blocks, &par) => {
            covariance_from_blocks(blocks, views, &par)?
        }
        _ => covariance(&camera, &poses, views, &par)?,
    };
    let fit = Fit { camera: &camera, poses: &poses, cov: &cov, fell_back };
    require_determined_views(&fit, views, image_size, options, &par)?;
    Ok(Calibration {
        camera,
        initial,
        poses,
        residuals,
        rms: (total / count as f64).sqrt(),
        per_view_rms,
        covariance: cov,
        parameterization: par,
        iterations,
        stop_reason: r.stop_reason,
    })
}

/// What step 5 judges.
struct Fit<'a> {
    camera: &'a Camera,
    poses: &'a [Pose],
    cov: &'a Covariance,
    /// The start was the focal-length search, the closed form having failed.
    fell_back: bool,
}

/// Step 5: the views must determine the intrinsics (module docs), else a
/// Degenerate error.
fn require_determined_views(
    fit: &Fit,
    views: &[View],
    image_size: [f64; 2],
    options: &Options,
    par: &Parameterization,
) -> Result<()> {
    if views.iter().all(is_planar) {
        // (a view of a 3-D target determines K on its own)
        require_not_parallel(&normals_of(fit.poses), par, "as fitted")?;
    }
    if fit.fell_back {
        require_closed_form_without_lens(fit.camera, views, image_size, options, par)?;
    }
    let limit = if fit.fell_back { MAX_RELATIVE_STD_FALLBACK } else { MAX_RELATIVE_STD };
    require_determined_model(fit.camera, fit.poses, views, par, fit.cov, limit)?;
    require_witness(views, image_size, options, fit.cov)
}

/// The Degenerate error of step 5 for the first of `fx, fy, cx, cy, skew`
/// whose standard deviation exceeds [`MAX_RELATIVE_STD`] of the focal length.
/// Without degrees of freedom there is no noise estimate and nothing to
/// judge (the standard deviations are infinite, as reported).
fn require_determined(camera: &Camera, cov: &Covariance, views: usize, limit: f64) -> Result<()> {
    if !cov.sigma.is_finite() {
        return Ok(());
    }
    for i in 0..5 {
        let focal = camera.params[usize::from(i == 1 || i == 3)].abs(); // fy for fy and cy
        let std = cov.std[i];
        if std <= limit * focal {
            continue;
        }
        let spread = if std.is_finite() {
            format!("± {} px (1-sigma, {:.0} % of the focal length)", decimals(std, 3), 100.0 * std / focal)
        } else {
            "with no bound (the data leave it free)".to_string()
        };
        let cause = if cov.sigma > 1.0 {
            format!(
                "the residuals, {:.2} px (1-sigma), are far above a detector's noise, so the model may not \
                 fit this lens (try a richer one); else the boards are (nearly) parallel or too few",
                cov.sigma
            )
        } else {
            "the boards are (nearly) parallel to each other or to the image, or too few".to_string()
        };
        return Err(Error::degenerate(format!(
            "the {views} views do not determine the intrinsics: {} = {} {spread}; {cause}: tilt the board \
             by 20-45 degrees in different directions between views, or hold more parameters fixed",
            PARAMETER_NAMES[i],
            decimals(camera.params[i], 2)
        )));
    }
    Ok(())
}

/// Each view of a plane fixes two intrinsics (for a fisheye model as for a
/// pinhole; beyond that only the shape of the lens curve would): a
/// Degenerate error where the free ones among `fx`, `fy` (one when tied),
/// `cx`, `cy` and the skew outnumber twice the views. (The pinhole models
/// count the closed form's unknowns instead, [`require_views`].)
fn require_two_per_view(views: usize, par: &Parameterization) -> Result<()> {
    let focal = usize::from(par.free[0]) + usize::from(par.free[1]); // 1 when tied
    let free = focal + par.free[2..5].iter().filter(|f| **f).count();
    if free <= 2 * views {
        return Ok(());
    }
    Err(Error::degenerate(format!(
        "{views} view(s) cannot determine the {free} free intrinsics (each view of a plane fixes two, for a \
         fisheye model as for a pinhole; beyond that only the shape of the lens curve would): need at least {} \
         views (or hold more parameters fixed)",
        free.div_ceil(2)
    )))
}

/// Zhang's degenerate configuration: boards all parallel to each other
/// (every normal within [`MIN_TILT_SPREAD_DEG`] of every other) add no
/// constraint beyond the first view's two. It is refused wherever more than
/// two intrinsics are free (`fx`, `fy` as one when tied), twice:
///
/// - where the closed form fails, and before the fisheye models' start
///   (they have no closed form), from the homographies, as the normals of
///   the boards under a nominal camera (`f = (w + h) / 2`, the principal
///   point at the centre). Parallel planes share their vanishing line,
///   `H^-T (0, 0, 1)`, whatever the camera, so their normals agree under any
///   `K`, and noise cannot hide it as it hides the closed form's second null
///   direction. (Not where the closed form works: a nominal `f` far below
///   the true one shrinks the spread of tilted boards, and so does the
///   closed form's own `K` on weakly tilted boards.);
/// - after the fit, from the poses, for planar targets: a model whose
///   projection is not homogeneous in the distance (fisheye, double sphere)
///   can fit a focal length from the shape of its lens curve alone. (Not
///   instead of the first: such a fit can also tilt parallel boards apart.)
fn require_not_parallel(normals: &[Vector3<f64>], par: &Parameterization, how: &str) -> Result<()> {
    let focal = usize::from(par.free[0]) + usize::from(par.free[1]); // 1 when tied
    let free = focal + par.free[2..5].iter().filter(|f| **f).count();
    if focal == 0 || free <= 2 || normals.len() < 2 {
        return Ok(()); // one view's two constraints determine two unknowns
    }
    let cos_min = MIN_TILT_SPREAD_DEG.to_radians().cos();
    let mut least = 1.0f64; // cosine of the largest angle
    for (i, a) in normals.iter().enumerate() {
        for b in &normals[i + 1..] {
            least = least.min(a.dot(b).abs());
        }
        if least < cos_min {
            return Ok(());
        }
    }
    Err(Error::degenerate(format!(
        "the {} boards are all parallel to each other (their normals differ by at most {:.2} degrees, {how}), \
         which leaves the focal length free (Zhang's degenerate configuration): tilt the board by 20-45 \
         degrees in different directions between views",
        normals.len(),
        least.min(1.0).acos().to_degrees()
    )))
}

/// The boards' unit normals in the camera frame.
fn normals_of(poses: &[Pose]) -> Vec<Vector3<f64>> {
    poses.iter().map(|p| p.rotation().column(2).into_owned()).collect()
}

/// The boards' unit normals from their homographies under the nominal
/// camera of [`require_not_parallel`] (none for a homography without one).
fn nominal_normals(homographies: &[Matrix3<f64>], image_size: [f64; 2]) -> Vec<Vector3<f64>> {
    let f = 0.5 * (image_size[0] + image_size[1]);
    let (cx, cy) = (0.5 * (image_size[0] - 1.0), 0.5 * (image_size[1] - 1.0));
    let k_inv = Matrix3::new(1.0 / f, 0.0, -cx / f, 0.0, 1.0 / f, -cy / f, 0.0, 0.0, 1.0);
    homographies
        .iter()
        .filter_map(|h| {
            let m = k_inv * h;
            let n = m.column(0).cross(&m.column(1));
            let len = n.norm();
            (len > 0.0 && len.is_finite()).then(|| n / len)
        })
        .collect()
}

/// Step 5 for the double sphere with a free `xi`: near `xi = 0` the model is
/// the unified one, whose `(f, xi, alpha)` have a direction the projection
/// does not depend on. That leaves `fx` free but not the camera, so the
/// intrinsics are judged with `xi` held where they fail with it free.
fn require_determined_model(
    camera: &Camera,
    poses: &[Pose],
    views: &[View],
    par: &Parameterization,
    cov: &Covariance,
    limit: f64,
) -> Result<()> {
    let xi = parameter_index("xi")?;
    match require_determined(camera, cov, views.len(), limit) {
        Err(e) if camera.model == DistortionModel::DoubleSphere && par.free[xi] => {
            let mut held = par.clone();
            held.free[xi] = false;
            let cov = covariance(camera, poses, views, &held).map_err(|_| e.clone())?;
            require_determined(camera, &cov, views.len(), limit).map_err(|_| e)
        }
        r => r,
    }
}

/// The rational models' extra terms can mimic tilts the boards do not have
/// (boards facing the camera fit a focal length far off, to 3 %), and they
/// are often undetermined on good sets too (a narrow lens). Where one of
/// them is, the intrinsics are judged by a witness: `brown5` on the same
/// views, whose Degenerate error is this fit's.
fn require_witness(views: &[View], image_size: [f64; 2], options: &Options, cov: &Covariance) -> Result<()> {
    let rational = matches!(options.model, DistortionModel::Rational8 | DistortionModel::ThinPrism12);
    let loose = cov.free.iter().zip(&cov.determined).find(|(i, d)| **i >= 5 && !**d);
    let Some((&term, _)) = loose.filter(|_| rational && cov.sigma.is_finite()) else {
        return Ok(());
    };
    let witness_model = DistortionModel::Brown5;
    let mut witness = options.clone();
    witness.model = witness_model;
    witness.fixed.retain(|&(i, _)| i < 5 || witness_model.estimates_param(i));
    if let Some(g) = witness.guess.as_mut() {
        g.model = witness_model;
        for (i, v) in g.params.iter_mut().enumerate().skip(5) {
            if !witness_model.estimates_param(i) {
                *v = 0.0;
            }
        }
    }
    match calibrate(views, image_size, &witness) {
        Err(e) if e.kind() == ErrorKind::Degenerate => Err(Error::degenerate(format!(
            "{} leaves {} free, and brown5 on the same views says: {}",
            options.model.name(),
            PARAMETER_NAMES[term],
            e.message()
        ))),
        _ => Ok(()),
    }
}

/// An error naming the first view whose points are not on `Z = 0`.
fn require_planar(views: &[View], start: &str) -> Result<()> {
    match views.iter().position(|v| !is_planar(v)) {
        None => Ok(()),
        Some(i) => Err(Error::invalid(format!(
            "view {i}: the object points are not on the plane Z = 0; {start} needs a planar target \
             (give board points with Z = 0), or pass an initial camera guess for a non-planar target"
        ))),
    }
}

/// The focal-length search start ([`crate::fisheye_init`]) with held values
/// put in: the fisheye models' start, and the pinhole models' where the
/// closed form fails.
fn focal_search_start(
    views: &[View],
    image_size: [f64; 2],
    options: &Options,
    par: &Parameterization,
) -> Result<(Camera, Vec<Pose>)> {
    require_planar(views, "the focal-length search start")?;
    let mut params = [0.0; NUM_PARAMETERS];
    params[2] = 0.5 * (image_size[0] - 1.0);
    params[3] = 0.5 * (image_size[1] - 1.0);
    if options.model == DistortionModel::DoubleSphere {
        params[18] = 0.5;
    }
    for &(i, v) in &options.fixed {
        params[i] = v;
    }
    let base = Camera { model: options.model, params };
    let (mut camera, poses) = fisheye_start(views, image_size, &base)?;
    for &(i, v) in &options.fixed {
        camera.params[i] = v;
    }
    if let Some(a) = par.aspect_ratio {
        camera.params[0] = a * camera.params[1];
    }
    Ok((camera, poses))
}

/// Step 1: the homography of every view.
fn homographies(views: &[View]) -> Result<Vec<Matrix3<f64>>> {
    views.par_iter().enumerate().map(|(i, v)| fit_homography(&xy(v), &v.image, &format!("view {i}"))).collect()
}

/// After a start from the focal-length search (the closed form failed):
/// the closed form must hold on the corners with the fitted lens
/// distortion removed (`K` of the fit applied to their undistorted rays).
/// Otherwise the fit rests on the lens model's shape alone: boards facing
/// a wide-angle camera give any focal length there with a lens curve to
/// match, and a standard deviation that looks fine.
fn require_closed_form_without_lens(
    camera: &Camera,
    views: &[View],
    image_size: [f64; 2],
    options: &Options,
    par: &Parameterization,
) -> Result<()> {
    let k = camera.intrinsics();
    let pinhole: Option<Vec<View>> = views
        .iter()
        .map(|v| {
            let image = v.image.iter().map(|m| {
                let r = camera.unproject_ray(*m).filter(|r| r.z > 0.0)?;
                let (x, y) = (r.x / r.z, r.y / r.z);
                Some([k.fx * x + k.skew * y + k.cx, k.fy * y + k.cy])
            });
            Some(View { object: v.object.clone(), image: image.collect::<Option<_>>()? })
        })
        .collect();
    let solved = pinhole
        .ok_or_else(|| Error::degenerate("a corner has no ray"))
        .and_then(|p| homographies(&p))
        .and_then(|hs| intrinsics_from_homographies(&hs, image_size, &closed_form_constraints(options, par)));
    solved.map(|_| ()).map_err(|_| {
        Error::degenerate(format!(
            "the {} views do not determine the intrinsics: Zhang's closed form fails on them even with the \
             fitted lens distortion removed, so the fit (fx = {:.2}) rests on the shape of the lens model \
             alone; tilt the board by 20-45 degrees in different directions between views",
            views.len(),
            k.fx
        ))
    })
}

/// What the closed form may assume: the held values and the tied aspect.
fn closed_form_constraints(options: &Options, par: &Parameterization) -> Constraints {
    let fixed = |i: usize| options.fixed_value(i);
    let principal_point = match (fixed(2), fixed(3)) {
        (Some(cx), Some(cy)) => Some([cx, cy]),
        _ => None,
    };
    let aspect_ratio = par.aspect_ratio.or(match (fixed(0), fixed(1)) {
        (Some(fx), Some(fy)) => Some(fx / fy),
        _ => None,
    });
    Constraints { estimate_skew: par.free[4], principal_point, aspect_ratio }
}

/// Zhang's start: homographies, closed-form intrinsics with the held values
/// put in, extrinsics per view.
fn closed_form_start(
    views: &[View],
    image_size: [f64; 2],
    options: &Options,
    par: &Parameterization,
) -> Result<(Camera, Vec<Pose>)> {
    require_planar(views, "Zhang's closed form")?;
    let constraints = closed_form_constraints(options, par);
    require_views(views.len(), &constraints)?;
    let homographies = homographies(views)?;
    // The start holds the skew at 0 even where it is estimated: the closed
    // form with a free skew turns the lens distortion into skew (wide_11x8,
    // radial3: gamma = -160 px, and a local minimum at RMS 3.2 px), while
    // the refinement from gamma = 0 finds it where it is.
    let constraints = Constraints { estimate_skew: false, ..constraints };
    let k = intrinsics_from_homographies(&homographies, image_size, &constraints)?;
    let mut params = [0.0; NUM_PARAMETERS];
    params[..5].copy_from_slice(&[k.fx, k.fy, k.cx, k.cy, 0.0]);
    for &(i, v) in &options.fixed {
        params[i] = v;
    }
    if let Some(a) = par.aspect_ratio {
        params[0] = a * params[1];
    }
    let camera = Camera { model: options.model, params };
    let kk = camera.intrinsics();
    let poses: Result<Vec<Pose>> = homographies.iter().map(|h| extrinsics_from_homography(&kk, h)).collect();
    Ok((camera, poses?))
}

#[cfg(test)]
mod tests {
    use super::{decimals, pose_dlt, shown};
    use camcal_geom::Pose;
    use nalgebra::Vector3;

    /// The DLT of a non-planar target far from its origin, in a unit where
    /// its spread is small: the pose itself from exact rays (so the
    /// normalisation is undone exactly, and the sign of `M` is taken), and
    /// within the noise's reach from rays with 1e-4 of noise (0.1 px at
    /// f = 1000).
    #[test]
    fn pose_dlt_recovers_the_pose_of_a_3d_target() {
        let truth = Pose::new([0.3, -0.5, 0.2], [0.05, -0.02, 0.9]);
        let mut seed = 11u64;
        let mut uniform = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let offset = Vector3::new(3.0, -2.0, 1.5);
        let object: Vec<Vector3<f64>> =
            (0..40).map(|_| offset + Vector3::new(uniform(), uniform(), uniform()) * 0.2).collect();
        let shifted = Pose::from_rotation(&truth.rotation(), truth.tvec - truth.rotation() * offset);
        let rays: Vec<[f64; 2]> = object
            .iter()
            .map(|x| {
                let p = shifted.transform(x);
                [p.x / p.z, p.y / p.z]
            })
            .collect();
        let pose = pose_dlt(&object, &rays, 0).unwrap();
        assert!((pose.rotation() - shifted.rotation()).norm() < 1e-9, "{pose:?}");
        assert!((pose.tvec - shifted.tvec).norm() < 1e-9, "{pose:?}");
        let noisy: Vec<[f64; 2]> = rays.iter().map(|r| [r[0] + 1e-4 * uniform(), r[1] + 1e-4 * uniform()]).collect();
        let pose = pose_dlt(&object, &noisy, 0).unwrap();
        assert!((pose.rotation() - shifted.rotation()).norm() < 5e-3, "{pose:?}");
        assert!((pose.tvec - shifted.tvec).norm() < 5e-3 * shifted.tvec.norm(), "{pose:?}");
        // coplanar points are the homography's case, not the DLT's
        let flat: Vec<Vector3<f64>> = object.iter().map(|p| Vector3::new(p.x, p.y, 0.0)).collect();
        assert!(pose_dlt(&flat, &rays, 3).unwrap_err().to_string().contains("view 3"));
    }

    #[test]
    fn numbers_in_messages_keep_their_digits() {
        assert_eq!(decimals(702.6521, 2), "702.65");
        assert_eq!(decimals(0.0, 3), "0.000");
        assert_eq!(decimals(1.234e-5, 2), "1.23e-5");
        assert_eq!(decimals(0.004, 2), "4.00e-3");
        assert_eq!(shown(1e9), "1e9");
        assert_eq!(shown(4.2), "4.2");
        assert_eq!(shown(-100000.0), "-100000");
        assert_eq!(shown(1e-7), "1e-7");
    }
}
