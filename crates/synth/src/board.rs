//! The chessboard target: geometry, colours and ground-truth corners.

use crate::error::{check_nonneg, Error};

/// The most inner corners a board may have (2^24).
pub const MAX_CORNERS: usize = 1 << 24;

/// A planar chessboard target.
///
/// # Geometry (board frame, in the user's unit)
///
/// Inner corner `(i, j)` (column `i`, row `j`) lies at
/// `X = i * square`, `Y = j * square`, `Z = 0`, for `0 <= i < cols`,
/// `0 <= j < rows`. The checker squares extend one square beyond the inner
/// corners on every side, so the board has `(cols + 1) x (rows + 1)` squares
/// covering `[-square, cols * square] x [-square, rows * square]`.
///
/// Square `(a, b)` (`0 <= a <= cols`, `0 <= b <= rows`) covers
/// `[(a - 1) s, a s) x [(b - 1) s, b s)` and is **black iff `a + b` is
/// even**: the square whose corner of smallest `X` and `Y` is the outer
/// corner `(-square, -square)` is black. Around the squares runs a white
/// border `margin * square` wide. Everything outside the border (and every
/// ray that misses the plane) shows the background
/// ([`crate::Background`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Board {
    /// Number of inner corners per row (along `X`), `>= 1`.
    pub cols: usize,
    /// Number of inner corners per column (along `Y`), `>= 1`.
    pub rows: usize,
    /// Side of a square, in the user's unit, finite and `> 0`.
    pub square: f64,
    /// Width of the white border around the squares, in squares, finite
    /// and `>= 0`.
    pub margin: f64,
}

/// What a point of the board plane shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Cell {
    /// A black checker square.
    Black,
    /// A white checker square or the white border.
    White,
    /// Off the board: the background shows.
    Off,
}

/// A region of the board plane that is convex and of one [`Cell`]; two
/// points with the same region id see the same colour, and so does every
/// point of the segment between them.
pub(crate) type RegionId = u64;

/// Region id of rays that miss the plane.
pub(crate) const REGION_MISS: RegionId = u64::MAX;
const REGION_BG_LEFT: RegionId = u64::MAX - 1;
const REGION_BG_RIGHT: RegionId = u64::MAX - 2;
const REGION_BG_TOP: RegionId = u64::MAX - 3;
const REGION_BG_BOTTOM: RegionId = u64::MAX - 4;
const REGION_MARGIN_LEFT: RegionId = u64::MAX - 5;
const REGION_MARGIN_RIGHT: RegionId = u64::MAX - 6;
const REGION_MARGIN_TOP: RegionId = u64::MAX - 7;
const REGION_MARGIN_BOTTOM: RegionId = u64::MAX - 8;

impl Board {
    /// A board with `cols x rows` inner corners of side `square` and a
    /// border of one square.
    pub fn new(cols: usize, rows: usize, square: f64) -> Board {
        Board { cols, rows, square, margin: 1.0 }
    }

    /// Checks the documented domain of every field (and at most 2^24
    /// inner corners).
    pub fn validate(&self) -> Result<(), Error> {
        if self.cols == 0 || self.rows == 0 {
            return Err(Error::invalid(format!(
                "board must have at least 1x1 inner corners, got {}x{}",
                self.cols, self.rows
            )));
        }
        if self.cols.saturating_mul(self.rows) > MAX_CORNERS {
            return Err(Error::invalid(format!(
                "board of {}x{} inner corners exceeds the limit of 2^24 corners",
                self.cols, self.rows
            )));
        }
        if !(self.square.is_finite() && self.square > 0.0) {
            return Err(Error::invalid(format!("board square must be finite and > 0, got {}", self.square)));
        }
        check_nonneg("board margin", self.margin)
    }

    /// Number of inner corners, `cols * rows` (saturating).
    pub fn corner_count(&self) -> usize {
        self.cols.saturating_mul(self.rows)
    }

    /// Outer extent of the white border:
    /// `(x_min, y_min, x_max, y_max)` =
    /// `(-(1 + margin) s, -(1 + margin) s, (cols + margin) s, (rows + margin) s)`.
    pub fn extent(&self) -> (f64, f64, f64, f64) {
        let s = self.square;
        let m = self.margin * s;
        (-s - m, -s - m, self.cols as f64 * s + m, self.rows as f64 * s + m)
    }

    /// The colour at board point `(x, y)`.
    pub fn cell(&self, x: f64, y: f64) -> Cell {
        cell_of(self, self.region(x, y))
    }

    /// The convex region of one colour containing `(x, y)`: a checker
    /// square, one of four border strips, or one of four half-planes
    /// (or strips) of background.
    pub(crate) fn region(&self, x: f64, y: f64) -> RegionId {
        if !(x.is_finite() && y.is_finite()) {
            return REGION_MISS;
        }
        let (x0, y0, x1, y1) = self.extent();
        if x < x0 {
            return REGION_BG_LEFT;
        }
        if x >= x1 {
            return REGION_BG_RIGHT;
        }
        if y < y0 {
            return REGION_BG_TOP;
        }
        if y >= y1 {
            return REGION_BG_BOTTOM;
        }
        let s = self.square;
        let (sx0, sy0) = (-s, -s);
        let (sx1, sy1) = (self.cols as f64 * s, self.rows as f64 * s);
        if x < sx0 {
            return REGION_MARGIN_LEFT;
        }
        if x >= sx1 {
            return REGION_MARGIN_RIGHT;
        }
        if y < sy0 {
            return REGION_MARGIN_TOP;
        }
        if y >= sy1 {
            return REGION_MARGIN_BOTTOM;
        }
        let a = (((x - sx0) / s).floor() as u64).min(self.cols as u64);
        let b = (((y - sy0) / s).floor() as u64).min(self.rows as u64);
        // (saturating: a board beyond `validate`'s limit gets wrong ids, no overflow)
        a.saturating_add(b.saturating_mul((self.cols as u64).saturating_add(1)))
    }
}

/// The colour of a region.
pub(crate) fn cell_of(board: &Board, region: RegionId) -> Cell {
    match region {
        REGION_MISS | REGION_BG_LEFT | REGION_BG_RIGHT | REGION_BG_TOP | REGION_BG_BOTTOM => Cell::Off,
        REGION_MARGIN_LEFT | REGION_MARGIN_RIGHT | REGION_MARGIN_TOP | REGION_MARGIN_BOTTOM => Cell::White,
        id => {
            let n = (board.cols as u64).saturating_add(1);
            if (id % n + id / n).is_multiple_of(2) {
                Cell::Black
            } else {
                Cell::White
            }
        }
    }
}

/// The inner corners of `board` in the board frame, row-major (column
/// index fastest): element `j * cols + i` is `[i * square, j * square, 0]`.
///
/// Returns an empty vector for a board with no corners, or with more than
/// [`MAX_CORNERS`] (which [`Board::validate`] refuses).
pub fn board_corners(board: &Board) -> Vec<[f64; 3]> {
    if board.corner_count() > MAX_CORNERS {
        return Vec::new(); // beyond `Board::validate`'s limit
    }
    let mut out = Vec::with_capacity(board.corner_count());
    for j in 0..board.rows {
        for i in 0..board.cols {
            out.push([i as f64 * board.square, j as f64 * board.square, 0.0]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours() {
        let b = Board { cols: 3, rows: 2, square: 10.0, margin: 0.5 };
        assert_eq!(b.cell(-5.0, -5.0), Cell::Black);
        assert_eq!(b.cell(5.0, -5.0), Cell::White);
        assert_eq!(b.cell(5.0, 5.0), Cell::Black);
        assert_eq!(b.cell(25.0, 15.0), Cell::White); // a=3, b=2
        assert_eq!(b.cell(25.0, 5.0), Cell::Black); // a=3, b=1
        assert_eq!(b.cell(-12.0, 0.0), Cell::White);
        assert_eq!(b.cell(-16.0, 0.0), Cell::Off);
        assert_eq!(b.cell(0.0, 24.9), Cell::White);
        assert_eq!(b.cell(0.0, 25.0), Cell::Off);
        assert_eq!(b.cell(f64::NAN, 0.0), Cell::Off);
    }

    #[test]
    fn corners_row_major() {
        let b = Board::new(3, 2, 2.5);
        let c = board_corners(&b);
        assert_eq!(c.len(), 6);
        assert_eq!(c[1], [2.5, 0.0, 0.0]);
        assert_eq!(c[3], [0.0, 2.5, 0.0]);
        assert_eq!(c[5], [5.0, 2.5, 0.0]);
    }

    #[test]
    fn boards_beyond_the_limit_do_not_overflow() {
        let huge = Board { cols: usize::MAX, rows: 1, square: 1.0, margin: 1.0 };
        let _ = huge.cell(0.0, 0.0); // a colour, no division by zero
        let _ = huge.cell(1e300, 0.5);
        assert_eq!(huge.corner_count(), usize::MAX);
        assert!(board_corners(&huge).is_empty() && board_corners(&Board::new(100_000, 100_000, 1.0)).is_empty());
        assert!(huge.validate().is_err());
        assert_eq!(Board { cols: 1 << 40, rows: 1 << 40, ..huge }.corner_count(), usize::MAX);
    }
}
