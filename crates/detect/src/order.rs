//! Canonical corner order.
//!
//! A detected grid can be labelled in up to eight ways (the symmetries of a
//! rectangle); the labelling returned is fixed by three rules, in order:
//!
//! 1. **Shape**: it must have `cols` columns and `rows` rows of the given
//!    pattern (a board seen rotated by 90 degrees is relabelled).
//! 2. **Handedness**: the column axis (towards increasing column id) turned
//!    by +90 degrees in the image (u right, v down) must point along the row
//!    axis: `cross(P(c+1, r) - P(c, r), P(c, r+1) - P(c, r)) > 0`, as for the
//!    image axes themselves. Any view of the board's front face has this
//!    property in exactly half of the labellings, and mirrored labellings are
//!    thereby excluded.
//! 3. **Origin**: if exactly one of `cols`, `rows` is even, the four corner
//!    squares of the board are not all of one colour and the origin is the
//!    corner whose outer diagonal square (the board's corner square, which
//!    has the same colour as the square between corners (0,0), (1,0),
//!    (0,1), (1,1)) is **dark**; then the square between `(c, r)` and
//!    `(c + 1, r + 1)` is dark exactly when `c + r` is even (partial
//!    detections are shifted to follow this too). Otherwise (both odd, both even, or a partial
//!    detection) the origin is chosen so that the column axis points most to
//!    the right in the image (largest u component of the unit direction from
//!    the first to the last corner of the rows, summed).

use crate::image::Plane;

/// One labelling: output `(row i, col j)` -> grid `(r, c)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Labelling {
    transpose: bool,
    flip_r: bool,
    flip_c: bool,
    /// Output shape (rows, cols).
    pub rows: usize,
    pub cols: usize,
}

impl Labelling {
    /// Grid index `(r, c)` of output `(i, j)`, for a grid of `gr x gc`.
    #[inline]
    pub fn map(&self, i: usize, j: usize, gr: usize, gc: usize) -> (usize, usize) {
        let (r0, c0) = if self.transpose { (j, i) } else { (i, j) };
        let r = if self.flip_r { gr - 1 - r0 } else { r0 };
        let c = if self.flip_c { gc - 1 - c0 } else { c0 };
        (r, c)
    }
}

/// Chooses the labelling of a `gr x gc` grid of positions `pts` (row-major,
/// `None` for missing) for pattern `(cols, rows)`. `complete` selects the
/// exact-shape rule (else the output must only fit into the pattern).
/// `work` and `to_work` sample square colours on the working level.
pub(crate) fn choose(
    pts: &[Option<[f64; 2]>],
    gr: usize,
    gc: usize,
    pattern: (usize, usize),
    complete: bool,
    work: &Plane,
    to_work: impl Fn([f64; 2]) -> [f32; 2],
) -> Option<Labelling> {
    let (pc, pr) = pattern;
    let mut ok: Vec<Labelling> = Vec::new();
    for m in 0..8u8 {
        let transpose = m & 4 != 0;
        let l = Labelling {
            transpose,
            flip_r: m & 2 != 0,
            flip_c: m & 1 != 0,
            rows: if transpose { gc } else { gr },
            cols: if transpose { gr } else { gc },
        };
        let shape_ok = if complete { l.rows == pr && l.cols == pc } else { l.rows <= pr && l.cols <= pc };
        if !shape_ok {
            continue;
        }
        let at = |i: usize, j: usize| {
            let (r, c) = l.map(i, j, gr, gc);
            pts[r * gc + c]
        };
        let mut cross = 0.0;
        for i in 0..l.rows.saturating_sub(1) {
            for j in 0..l.cols.saturating_sub(1) {
                if let (Some(p), Some(a), Some(b)) = (at(i, j), at(i, j + 1), at(i + 1, j)) {
                    let u = [a[0] - p[0], a[1] - p[1]];
                    let v = [b[0] - p[0], b[1] - p[1]];
                    cross += u[0] * v[1] - u[1] * v[0];
                }
            }
        }
        if cross > 0.0 {
            ok.push(l);
        }
    }
    if ok.is_empty() {
        return None;
    }
    let colour_rule = complete && (pc % 2 == 0) != (pr % 2 == 0);
    let score = |l: &Labelling| -> f64 {
        let at = |i: usize, j: usize| {
            let (r, c) = l.map(i, j, gr, gc);
            pts[r * gc + c]
        };
        if colour_rule {
            // Darkness of the origin cell minus that of the opposite cell.
            let cell = |i: usize, j: usize| -> Option<f64> {
                let (a, b, c, d) = (at(i, j)?, at(i, j + 1)?, at(i + 1, j)?, at(i + 1, j + 1)?);
                let m = [(a[0] + b[0] + c[0] + d[0]) / 4.0, (a[1] + b[1] + c[1] + d[1]) / 4.0];
                let q = to_work(m);
                Some(work.bilinear(q[0], q[1]) as f64)
            };
            match (cell(0, 0), cell(l.rows - 2, l.cols - 2)) {
                (Some(o), Some(f)) => f - o,
                _ => 0.0,
            }
        } else {
            let (mut ax, mut ay) = (0.0, 0.0);
            for i in 0..l.rows {
                if let (Some(a), Some(b)) = (at(i, 0), at(i, l.cols - 1)) {
                    ax += b[0] - a[0];
                    ay += b[1] - a[1];
                }
            }
            let n = (ax * ax + ay * ay).sqrt();
            if n > 0.0 {
                ax / n
            } else {
                0.0
            }
        }
    };
    let mut best = ok[0];
    let mut bs = score(&best);
    for l in &ok[1..] {
        let s = score(l);
        if s > bs + 1e-9 {
            best = *l;
            bs = s;
        }
    }
    Some(best)
}
