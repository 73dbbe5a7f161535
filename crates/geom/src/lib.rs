/*!
Camera geometry for camcal: rotations, intrinsics, poses, lens distortion and
projection, each with analytic Jacobians.

Every formula here is one of the projection-and-calibration lecture that
camcal implements (`docs/math.md` lists them, with the lecture's errors and
their corrections). Conventions, everywhere:

* pixels: `(0, 0)` is the centre of the top-left pixel, `u` right, `v` down;
* camera frame: `x` right, `y` down, `z` forward;
* poses map board to camera, `X_cam = R X_board + t`; rotation vectors are
  Rodrigues vectors;
* `K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`; distortion coefficients
  in OpenCV's order.

# Example

Project a board corner and back-project the pixel onto the board plane:

```
use camcal_geom::{Camera, DistortionModel, Intrinsics, Pose};
use nalgebra::Vector3;

let k = Intrinsics { fx: 800.0, fy: 800.0, cx: 320.0, cy: 240.0, skew: 0.0 };
let camera = Camera::new(DistortionModel::Brown5, &k, &[-0.2, 0.05, 0.001, -0.001, 0.0])?;
let pose = Pose::new([0.1, -0.2, 0.05], [-0.1, -0.05, 1.0]);
let corner = Vector3::new(0.05, 0.025, 0.0);
let uv = camera.project_board_point(&pose, &corner).unwrap();
let back = camera.back_project_to_plane(&pose, uv).unwrap();
assert!((back - corner).norm() < 1e-12);
# Ok::<(), camcal_geom::Error>(())
```
*/

#![deny(missing_docs)]

pub mod distortion;
pub mod double_sphere;
pub mod error;
pub mod fisheye;
pub mod intrinsics;
mod poly;
pub mod pose;
pub mod projection;
pub mod rotation;

/// The iteration cap camcal gives nalgebra's SVD and symmetric
/// eigen-decomposition, whose own default is no cap (a matrix holding NaN
/// would iterate for ever). Well-posed 3 x 3 to 20 x 20 problems take tens.
pub const MAX_DECOMPOSITION_ITERATIONS: usize = 1000;

pub use crate::distortion::{DistortionModel, COEFFICIENT_NAMES, NUM_COEFFICIENTS};
pub use crate::error::{Error, ErrorKind, Result};
pub use crate::intrinsics::Intrinsics;
pub use crate::pose::{Pose, PreparedPose};
pub use crate::projection::{parameter_index, Camera, Projected, NUM_PARAMETERS, PARAMETER_NAMES};
