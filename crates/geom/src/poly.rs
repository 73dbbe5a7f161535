//! Real polynomials: evaluation, products and the real roots in an
//! interval, isolated exactly (used for the ends of the lens models' valid
//! regions).

/// `c[0] + c[1] t + c[2] t^2 + ...` by Horner's rule.
pub(crate) fn poly(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * t + ci)
}

/// The real roots of the polynomial `c` (lowest order first) in
/// `(lo, hi]`, ascending; roots where `c` only touches zero count too.
pub(crate) fn roots_in(c: &[f64], lo: f64, hi: f64) -> Vec<f64> {
    let degree = c.iter().rposition(|&x| x != 0.0).unwrap_or(0);
    let c = &c[..=degree];
    if degree == 0 {
        return Vec::new();
    }
    if degree == 1 {
        let t = -c[0] / c[1];
        return if t > lo && t <= hi { vec![t] } else { Vec::new() };
    }
    let derivative: Vec<f64> = (1..=degree).map(|i| i as f64 * c[i]).collect();
    let mut ends = vec![lo];
    ends.extend(roots_in(&derivative, lo, hi).into_iter().filter(|&t| t < hi));
    ends.push(hi);
    let mut roots = Vec::new();
    for w in ends.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (fa, fb) = (poly(c, a), poly(c, b));
        if fa == 0.0 && a > lo {
            roots.push(a);
        } else if fa * fb < 0.0 {
            let (mut x, mut y) = (a, b);
            for _ in 0..200 {
                let mid = 0.5 * (x + y);
                if mid <= x || mid >= y {
                    break;
                }
                if (poly(c, mid) > 0.0) == (fa > 0.0) {
                    x = mid;
                } else {
                    y = mid;
                }
            }
            roots.push(y);
        } else if fb == 0.0 && b == hi {
            roots.push(b);
        }
    }
    roots.dedup();
    roots
}

/// The product of two polynomials (coefficients lowest order first).
pub(crate) fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}
