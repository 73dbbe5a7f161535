//! The closed form's subspaces (known aspect ratio, known principal point)
//! on exact homographies `H = K [r1 r2 t]` of a camera whose `fx / fy` is
//! not 1 and whose principal point is off the image centre: each must give
//! that camera back, and a wrong held value must not.

mod common;

use camcal_calib::closed_form::{intrinsics_from_homographies, Constraints};
use camcal_geom::{Intrinsics, Pose};
use common::poses;
use nalgebra::Matrix3;

const TRUE: Intrinsics = Intrinsics { fx: 800.0, fy: 700.0, cx: 301.25, cy: 262.5, skew: 0.0 };

fn homographies(n: usize) -> Vec<Matrix3<f64>> {
    poses(n, 7)
        .iter()
        .map(|p: &Pose| {
            let r = p.rotation();
            TRUE.matrix() * Matrix3::from_columns(&[r.column(0).into(), r.column(1).into(), p.tvec])
        })
        .collect()
}

fn error(k: &Intrinsics) -> f64 {
    [k.fx - TRUE.fx, k.fy - TRUE.fy, k.cx - TRUE.cx, k.cy - TRUE.cy, k.skew].iter().map(|d| d.abs()).fold(0.0, f64::max)
}

#[test]
fn every_subspace_recovers_an_anisotropic_off_centre_camera() {
    let hs = homographies(4);
    let a = TRUE.fx / TRUE.fy;
    let pp = Some([TRUE.cx, TRUE.cy]);
    // With the fewest views each needs: two rows of V a view, for the
    // unknowns of b less its scale.
    let cases = [
        (Constraints::default(), 2),
        (Constraints { estimate_skew: true, ..Default::default() }, 3),
        (Constraints { aspect_ratio: Some(a), ..Default::default() }, 2),
        (Constraints { principal_point: pp, ..Default::default() }, 1),
        (Constraints { aspect_ratio: Some(a), principal_point: pp, ..Default::default() }, 1),
        (Constraints { estimate_skew: true, principal_point: pp, ..Default::default() }, 3),
    ];
    for (c, fewest) in cases {
        for n in [fewest, hs.len()] {
            let k = intrinsics_from_homographies(&hs[..n], [640.0, 480.0], &c).unwrap();
            assert!(error(&k) < 1e-6, "{c:?}, {n} views: {k:?}");
        }
        assert!(intrinsics_from_homographies(&hs[..fewest - 1], [640.0, 480.0], &c).is_err(), "{c:?}");
    }
    // The tie is fx = a fy (B22 = a^2 B11): 1/a, 1 or sqrt(a) would not fit.
    for wrong in [1.0 / a, 1.0, a.sqrt()] {
        let c = Constraints { aspect_ratio: Some(wrong), principal_point: pp, ..Default::default() };
        let k = intrinsics_from_homographies(&hs, [640.0, 480.0], &c).unwrap();
        assert!(error(&k) > 1.0, "aspect {wrong}: {k:?}");
    }
}
