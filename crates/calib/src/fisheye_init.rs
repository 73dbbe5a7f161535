//! A starting point for the fisheye models, where Zhang's closed form (a
//! pinhole assumption) does not apply, and for the pinhole models where the
//! closed form fails (boards tilted too little for `B` to come out positive
//! definite; [`crate::calibrate()`]).
//!
//! # Method
//!
//! The lens is first taken as its model with neutral coefficients
//! (`fisheye4` with `k = 0`: the equidistant projection `r = f theta`;
//! `double_sphere` with `xi = 0, alpha = 1/2`; the pinhole models without
//! distortion), the principal point at the
//! image centre (or its held value) and one unknown focal length `f`. For a
//! trial `f`, every corner is unprojected to its ray; the rays within 78
//! degrees of the axis give, per view, a homography between the board and
//! the plane `z = 1` (normalised DLT) and from it the pose (Zhang's
//! extrinsics with `K = I`). The reprojection cost of all corners through
//! that camera and those poses scores `f`. `f` is searched on a logarithmic
//! grid from `0.1 w` to `4 w` (`w` the image width), then refined by
//! golden-section search. No per-dataset setting is involved; the
//! maximum-likelihood refinement starts from the best `f`.

use camcal_geom::{Camera, Error, Intrinsics, Pose, Result, NUM_PARAMETERS};
use rayon::prelude::*;

use crate::closed_form::extrinsics_from_homography;
use crate::homography::{homography_dlt, spread_ratio};
use crate::refine::View;

/// Poses of all views for a trial camera, and the cost; `None` if a view
/// cannot be posed.
fn poses_for(camera: &Camera, views: &[View], penalty: f64) -> (f64, Option<Vec<Pose>>) {
    let identity = Intrinsics { fx: 1.0, fy: 1.0, cx: 0.0, cy: 0.0, skew: 0.0 };
    let results: Vec<(f64, Option<Pose>)> = views
        .par_iter()
        .map(|v| {
            let mut obj = Vec::with_capacity(v.object.len());
            let mut img = Vec::with_capacity(v.object.len());
            for (x, m) in v.object.iter().zip(&v.image) {
                if let Some(r) = camera.unproject_ray(*m) {
                    if r.z > 0.2 * r.norm() {
                        obj.push([x.x, x.y]);
                        img.push([r.x / r.z, r.y / r.z]);
                    }
                }
            }
            let all_bad = penalty * v.object.len() as f64;
            if obj.len() < 4 || spread_ratio(&img) < 1e-6 {
                return (all_bad, None);
            }
            let Ok(h) = homography_dlt(&obj, &img, "view") else { return (all_bad, None) };
            let Ok(pose) = extrinsics_from_homography(&identity, &h) else { return (all_bad, None) };
            let cost: f64 = v
                .object
                .iter()
                .zip(&v.image)
                .map(|(x, m)| match camera.project_board_point(&pose, x) {
                    Some(p) => ((p[0] - m[0]).powi(2) + (p[1] - m[1]).powi(2)).min(penalty),
                    None => penalty,
                })
                .sum();
            (cost, Some(pose))
        })
        .collect();
    let cost = results.iter().map(|r| r.0).sum();
    let poses: Option<Vec<Pose>> = results.into_iter().map(|r| r.1).collect();
    (cost, poses)
}

/// The start of the refinement for a fisheye model (module docs).
pub fn fisheye_start(views: &[View], image_size: [f64; 2], base: &Camera) -> Result<(Camera, Vec<Pose>)> {
    let w = image_size[0];
    let penalty = (image_size[0] * image_size[1]).max(1.0);
    let trial = |f: f64| {
        let mut c = *base;
        c.params[0] = f;
        c.params[1] = f;
        c
    };
    let score = |f: f64| poses_for(&trial(f), views, penalty).0;
    let (lo, hi, steps) = ((0.1 * w).ln(), (4.0 * w).ln(), 60);
    let grid: Vec<f64> = (0..=steps).map(|i| (lo + (hi - lo) * i as f64 / steps as f64).exp()).collect();
    let scores: Vec<f64> = grid.iter().map(|f| score(*f)).collect();
    let best = (0..grid.len()).min_by(|a, b| scores[*a].total_cmp(&scores[*b])).unwrap_or(0);
    // Golden-section search on log f around the best grid point.
    let (mut a, mut b) = (grid[best.saturating_sub(1)].ln(), grid[(best + 1).min(steps)].ln());
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (score(c.exp()), score(d.exp()));
    for _ in 0..40 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = score(c.exp());
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = score(d.exp());
        }
    }
    let f = (0.5 * (a + b)).exp();
    let camera = trial(f);
    let (_, poses) = poses_for(&camera, views, penalty);
    let poses = poses.ok_or_else(|| {
        Error::degenerate(
            "a view's corners are all more than 78 degrees off the optical axis or collinear, so no \
             start for the fisheye model could be found; drop that view or add views nearer the centre",
        )
    })?;
    debug_assert_eq!(camera.params.len(), NUM_PARAMETERS);
    Ok((camera, poses))
}
