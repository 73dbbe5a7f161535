/*!
Zhang's planar camera calibration, done completely: per-view homographies,
the closed-form intrinsics from `V b = 0`, the extrinsics, and the
maximum-likelihood refinement of every parameter with lens distortion, by a
sparse Levenberg-Marquardt whose cost grows linearly with the number of
views. The result carries residuals and the covariance of every estimated
parameter.

# Example

Calibrate from exact synthetic correspondences:

```
use camcal_calib::{calibrate, Options, View};
use camcal_geom::{Camera, DistortionModel, Intrinsics, Pose};
use nalgebra::Vector3;

let k = Intrinsics { fx: 800.0, fy: 780.0, cx: 320.0, cy: 240.0, skew: 0.0 };
let truth = Camera::new(DistortionModel::Brown5, &k, &[-0.1, 0.02, 0.0, 0.0, 0.0])?;
let board: Vec<Vector3<f64>> = (0..6)
    .flat_map(|j| (0..9).map(move |i| Vector3::new(i as f64 * 0.03, j as f64 * 0.03, 0.0)))
    .collect();
let views: Vec<View> = [[0.3, 0.1, 0.0], [-0.2, 0.3, 0.1], [0.1, -0.3, -0.2], [0.25, 0.25, 0.3]]
    .iter()
    .map(|r| {
        let pose = Pose::new(*r, [-0.12, -0.08, 0.5]);
        let image = board.iter().map(|x| truth.project_board_point(&pose, x).unwrap()).collect();
        View { object: board.clone(), image }
    })
    .collect();
let options = Options::new(DistortionModel::Brown5);
let result = calibrate(&views, [640.0, 480.0], &options)?;
assert!((result.camera.params[0] - 800.0).abs() < 1e-6);
assert!(result.rms < 1e-8);
# Ok::<(), camcal_geom::Error>(())
```
*/

#![deny(missing_docs)]

pub mod calibrate;
pub mod closed_form;
pub mod covariance;
pub mod fisheye_init;
pub mod homography;
pub mod refine;

pub use crate::calibrate::{calibrate, Calibration, Options};
pub use crate::covariance::Covariance;
pub use crate::refine::{Parameterization, RefineOptions, StopReason, View};
