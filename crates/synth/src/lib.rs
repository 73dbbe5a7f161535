/*!
Renders chessboard images with exact ground truth, for camcal's tests,
benchmarks and demos.

The camera is given as closures, so any lens model works and this crate
depends on no camera-model library: [`render`] takes `pixel_to_board(u, v)`,
the board-plane point seen by the ray of image point `(u, v)`, and
[`PoseSampler::random_pose`] takes `project(X_cam)`. An ideal [`Pinhole`] is
included for tests.

Conventions (camcal's): pixel `(0, 0)` is the **centre** of the top-left
pixel, `u` right, `v` down; poses map board to camera,
`X_cam = R(rvec) X_board + t`, with Rodrigues vectors; inner corner `(i, j)`
is at `(i * square, j * square, 0)`, row-major ([`board_corners`]). See
[`Board`] for which squares are black.

Rendering is area-coverage anti-aliasing: each pixel is the mean of the
board's colours over its footprint `[u - 1/2, u + 1/2] x [v - 1/2, v + 1/2]`,
estimated with `supersample^2` sub-samples where an edge crosses it (pixels
whose four corners fall in one square are filled directly), followed by an
optional illumination gradient, Gaussian blur and Gaussian noise; all of it
is deterministic for a seed, whatever the number of threads.

# Example

```
use camcal_synth::{board_corners, render, Board, Pinhole, PoseSampler, RenderOptions};

let board = Board::new(9, 6, 25.0); // 9x6 inner corners, 25 mm squares
let (w, h) = (640, 480);
let cam = Pinhole { fx: 600.0, fy: 600.0, cx: 319.5, cy: 239.5, skew: 0.0 };

let mut poses = PoseSampler::new(42);
let (rvec, t) = poses.random_pose(&board, w, h, &|p| cam.project(p), 40.0, (400.0, 700.0), 10.0)?;

let map = cam.plane_map(rvec, t)?;
let image = render(&board, w, h, &|u, v| map.map(u, v), &RenderOptions::default())?;
assert_eq!(image.len(), w * h);

// Ground truth: the corners' exact image positions.
let truth: Vec<[f64; 2]> = board_corners(&board)
    .iter()
    .map(|&x| cam.project(camcal_synth::transform_point(rvec, t, x)).unwrap())
    .collect();
assert!(truth.iter().all(|p| p[0] >= 9.5 && p[0] <= 629.5 && p[1] >= 9.5 && p[1] <= 469.5));
# Ok::<(), camcal_synth::Error>(())
```
*/

#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod board;
mod error;
pub mod noise;
mod pinhole;
mod pose;
mod render;

pub use board::{board_corners, Board, Cell, MAX_CORNERS};
pub use error::{Error, ErrorKind};
pub use pinhole::{Pinhole, PlaneMap};
pub use pose::{rotation_matrix, tilt_deg, transform_point, Mat3, PoseSampler};
pub use render::{illumination, render, render_f32, Background, RenderOptions};
