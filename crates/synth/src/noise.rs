//! Deterministic randomness: a seeded PRNG, counter-based hashing for
//! noise that does not depend on thread scheduling, Gaussian samples by
//! Box-Muller, and the procedural background texture.

/// One step of SplitMix64 (Steele, Lea & Flood 2014) applied to `x`:
/// `z = x + 0x9E3779B97F4A7C15; z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9;
/// z = (z ^ (z >> 27)) * 0x94D049BB133111EB; z ^ (z >> 31)`.
///
/// A bijective, well-mixing 64-bit hash.
#[inline]
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Hash of a seed and a counter: `splitmix64(seed ^ splitmix64(counter))`.
#[inline]
pub fn hash2(seed: u64, counter: u64) -> u64 {
    splitmix64(seed ^ splitmix64(counter))
}

/// The top 53 bits of `x` as a uniform number in `[0, 1)`:
/// `(x >> 11) * 2^-53`.
#[inline]
pub fn unit_f64(x: u64) -> f64 {
    (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Two independent standard normal samples from two uniform bit patterns
/// by Box-Muller: `r = sqrt(-2 ln u1)`, `(r cos 2 pi u2, r sin 2 pi u2)`,
/// with `u1 in (0, 1]` so the logarithm is finite.
#[inline]
pub fn box_muller(a: u64, b: u64) -> (f64, f64) {
    let u1 = 1.0 - unit_f64(a); // (0, 1]
    let u2 = unit_f64(b);
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
    (r * c, r * s)
}

/// Two independent standard normal samples from one 64-bit pattern, in
/// `f32`: Box-Muller on two 24-bit uniforms, `u1 = (hi24 + 1) / 2^24` in
/// `(0, 1]`, `u2 = lo24 / 2^24`. Cheaper than [`box_muller`]; for pixel
/// noise. Samples are bounded by `sqrt(2 ln 2^24) = 5.77`.
#[inline]
pub fn box_muller_f32(x: u64) -> (f32, f32) {
    const S: f32 = 1.0 / (1u32 << 24) as f32;
    let u1 = ((x >> 40) as f32 + 1.0) * S;
    let u2 = ((x >> 8) & 0xFF_FFFF) as f32 * S;
    let r = (-2.0 * u1.ln()).sqrt();
    let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
    (r * c, r * s)
}

/// A small seeded pseudo-random generator (SplitMix64 stream:
/// `state += 0x9E3779B97F4A7C15`, output = mix(state)). Deterministic for a
/// given seed on every platform.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng { state: seed }
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let out = splitmix64(self.state);
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        out
    }

    /// A uniform number in `[0, 1)`.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        unit_f64(self.next_u64())
    }

    /// A uniform number in `[lo, hi)` (`lo` when `hi <= lo`).
    #[inline]
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        if hi <= lo {
            lo
        } else {
            lo + (hi - lo) * self.uniform()
        }
    }

    /// A standard normal sample (Box-Muller; one of the pair is discarded).
    pub fn normal(&mut self) -> f64 {
        let a = self.next_u64();
        let b = self.next_u64();
        box_muller(a, b).0
    }
}

/// Procedural image-space background texture with values in `[0, 1]`:
/// `t(u, v) = 0.45 * blocks(u, v) + 0.55 * fbm(u, v)` where
///
/// * `blocks` is piecewise constant on axis-aligned cells of `BLOCK` px
///   (shifted by a seeded offset), each cell's value `hash(cell)` in
///   `[0, 1)`: hard edges and X-junctions, clutter for corner detectors;
/// * `fbm` is value noise, `sum_k w_k n(u / L_k, v / L_k)` with cell sizes
///   `L = (97, 31, 9)` px and weights `w = (0.5, 0.3, 0.2)`, each octave a
///   smoothstep-interpolated lattice of hashed values.
///
/// [`Texture::pixel`] integrates `blocks` exactly over the pixel footprint
/// and samples `fbm` (smooth) at the centre; [`Texture::point`] samples
/// both at a point.
#[derive(Clone, Debug)]
pub struct Texture {
    seed: u64,
    off_u: f64,
    off_v: f64,
    /// Cached lattice values: `[blocks, octave 0, octave 1, octave 2]`.
    tables: Vec<Table>,
}

/// Lattice values `lattice(salt, i, j)` for `i0 <= i < i0 + nx`,
/// `j0 <= j < j0 + ny`, cached (pure speed: the hash defines them).
#[derive(Clone, Debug, Default)]
struct Table {
    i0: i64,
    j0: i64,
    nx: usize,
    ny: usize,
    vals: Vec<f64>,
}

const BLOCK: f64 = 23.0;

/// The widest row [`Texture::row`] tabulates.
const MAX_ROW: usize = 1 << 16;

/// A coordinate clamped to `±2^52`: the lattice indices (and their
/// neighbours) then fit an `i64`. (The texture repeats nothing there; the
/// clamp only keeps far-off points defined.)
fn plane(x: f64) -> f64 {
    x.clamp(-4.503_599_627_370_496e15, 4.503_599_627_370_496e15)
}
const OCTAVES: [(f64, f64); 3] = [(97.0, 0.5), (31.0, 0.3), (9.0, 0.2)];

impl Texture {
    /// The texture for `seed` (values anywhere in the plane; evaluation
    /// is fastest in the `width x height` image it is cached for).
    pub fn new(seed: u64, width: usize, height: usize) -> Texture {
        let s = splitmix64(seed ^ 0x7465_7874_7572_6521);
        let mut t = Texture {
            seed: s,
            off_u: unit_f64(splitmix64(s ^ 1)) * BLOCK,
            off_v: unit_f64(splitmix64(s ^ 2)) * BLOCK,
            tables: Vec::new(),
        };
        // Cache only for sane sizes; the hash is the fallback.
        let (w, h) = (width.min(1 << 16) as f64, height.min(1 << 16) as f64);
        let mut tables = Vec::with_capacity(1 + OCTAVES.len());
        let span = |l: f64, off: f64, n: f64| {
            let i0 = ((-1.0 + off) / l).floor() as i64 - 1;
            let i1 = ((n + 1.0 + off) / l).floor() as i64 + 2;
            (i0, (i1 - i0) as usize)
        };
        let build = |salt: u64, (i0, nx): (i64, usize), (j0, ny): (i64, usize)| {
            let mut vals = Vec::with_capacity(nx * ny);
            for j in 0..ny as i64 {
                for i in 0..nx as i64 {
                    vals.push(t.lattice_hash(salt, i0 + i, j0 + j));
                }
            }
            Table { i0, j0, nx, ny, vals }
        };
        tables.push(build(0xB10C, span(BLOCK, t.off_u, w), span(BLOCK, t.off_v, h)));
        for (k, &(l, _)) in OCTAVES.iter().enumerate() {
            tables.push(build(0xF00 + k as u64, span(l, 0.0, w), span(l, 0.0, h)));
        }
        t.tables = tables;
        t
    }

    /// The lattice value of `(i, j)` for `salt`: `unit(hash2(seed ^ salt,
    /// i * 0x1000000001B3 ^ j * 0x9E3779B9))`.
    #[inline]
    fn lattice_hash(&self, salt: u64, i: i64, j: i64) -> f64 {
        let k = (i as u64).wrapping_mul(0x1000_0000_01B3) ^ (j as u64).wrapping_mul(0x9E37_79B9);
        unit_f64(hash2(self.seed ^ salt, k))
    }

    /// [`Texture::lattice_hash`] through table `table` (0 blocks, 1.. octaves).
    #[inline]
    fn lattice(&self, table: usize, salt: u64, i: i64, j: i64) -> f64 {
        if let Some(t) = self.tables.get(table) {
            let (di, dj) = (i.wrapping_sub(t.i0), j.wrapping_sub(t.j0));
            if di >= 0 && dj >= 0 && (di as usize) < t.nx && (dj as usize) < t.ny {
                return t.vals[dj as usize * t.nx + di as usize];
            }
        }
        self.lattice_hash(salt, i, j)
    }

    #[inline]
    fn block(&self, i: i64, j: i64) -> f64 {
        self.lattice(0, 0xB10C, i, j)
    }

    fn fbm(&self, u: f64, v: f64) -> f64 {
        let mut acc = 0.0;
        for (k, &(l, w)) in OCTAVES.iter().enumerate() {
            let x = u / l;
            let y = v / l;
            let (i, j) = (x.floor(), y.floor());
            let (fx, fy) = (x - i, y - j);
            let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
            let (i, j) = (i as i64, j as i64);
            let salt = 0xF00 + k as u64;
            let a = self.lattice(k + 1, salt, i, j);
            let b = self.lattice(k + 1, salt, i + 1, j);
            let c = self.lattice(k + 1, salt, i, j + 1);
            let d = self.lattice(k + 1, salt, i + 1, j + 1);
            acc += w * (a + (b - a) * sx + (c - a) * sy + (a - b - c + d) * sx * sy);
        }
        acc
    }

    /// The texture at image point `(u, v)`.
    pub fn point(&self, u: f64, v: f64) -> f64 {
        if !(u.is_finite() && v.is_finite()) {
            return 0.5;
        }
        let (u, v) = (plane(u), plane(v));
        let bi = ((u + self.off_u) / BLOCK).floor() as i64;
        let bj = ((v + self.off_v) / BLOCK).floor() as i64;
        0.45 * self.block(bi, bj) + 0.55 * self.fbm(u, v)
    }

    /// The texture averaged over the footprint `[u - 1/2, u + 1/2] x
    /// [v - 1/2, v + 1/2]` of pixel `(u, v)` (exact for the blocks, centre
    /// sample for the smooth noise).
    pub fn pixel(&self, u: f64, v: f64) -> f64 {
        if !(u.is_finite() && v.is_finite()) {
            return 0.5;
        }
        let (u, v) = (plane(u), plane(v));
        // A 1-px footprint overlaps at most 2 cells per axis (BLOCK > 1).
        let x0 = (u - 0.5 + self.off_u) / BLOCK;
        let y0 = (v - 0.5 + self.off_v) / BLOCK;
        let (i0, j0) = (x0.floor(), y0.floor());
        // Fraction of the footprint in the first cell along each axis.
        let fu = ((i0 + 1.0 - x0) * BLOCK).min(1.0);
        let fv = ((j0 + 1.0 - y0) * BLOCK).min(1.0);
        let (i0, j0) = (i0 as i64, j0 as i64);
        let mut blocks = fu * fv * self.block(i0, j0);
        if fu < 1.0 {
            blocks += (1.0 - fu) * fv * self.block(i0 + 1, j0);
        }
        if fv < 1.0 {
            blocks += fu * (1.0 - fv) * self.block(i0, j0 + 1);
            if fu < 1.0 {
                blocks += (1.0 - fu) * (1.0 - fv) * self.block(i0 + 1, j0 + 1);
            }
        }
        0.45 * blocks + 0.55 * self.fbm(u, v)
    }

    /// [`Texture::pixel`] for the pixels `u = 0, 1, ..` of row `v`, with
    /// the vertical interpolation done once per lattice column (the same
    /// values up to rounding, several times faster).
    pub fn row(&self, v: f64, width: usize) -> TextureRow {
        let v = if v.is_finite() { plane(v) } else { 0.0 };
        let w = width.min(MAX_ROW) as f64; // (pixels beyond: evaluated directly)
                                           // Blocks: per column i, the footprint mean over rows.
        let y0 = (v - 0.5 + self.off_v) / BLOCK;
        let j0f = y0.floor();
        let fv = ((j0f + 1.0 - y0) * BLOCK).min(1.0);
        let j0 = j0f as i64;
        let bi0 = ((-0.5 + self.off_u) / BLOCK).floor() as i64;
        let bi1 = ((w - 0.5 + self.off_u) / BLOCK).floor() as i64 + 1;
        let blocks = (bi0..=bi1).map(|i| fv * self.block(i, j0) + (1.0 - fv) * self.block(i, j0 + 1)).collect();
        let octaves = OCTAVES
            .iter()
            .enumerate()
            .map(|(k, &(l, wk))| {
                let y = v / l;
                let jf = y.floor();
                let fy = y - jf;
                let sy = fy * fy * (3.0 - 2.0 * fy);
                let j = jf as i64;
                let i0 = (-1.0 / l).floor() as i64;
                let i1 = (w / l).floor() as i64 + 1;
                let salt = 0xF00 + k as u64;
                let cols = (i0..=i1)
                    .map(|i| {
                        let a = self.lattice(k + 1, salt, i, j);
                        let c = self.lattice(k + 1, salt, i, j + 1);
                        wk * (a + (c - a) * sy)
                    })
                    .collect();
                (i0, cols)
            })
            .collect();
        TextureRow { tex: self.clone_light(), bi0, blocks, octaves, v }
    }

    fn clone_light(&self) -> Texture {
        Texture { tables: Vec::new(), ..*self }
    }
}

/// One row of [`Texture::pixel`] values, see [`Texture::row`].
#[derive(Clone, Debug)]
pub struct TextureRow {
    tex: Texture,
    bi0: i64,
    blocks: Vec<f64>,
    octaves: Vec<(i64, Vec<f64>)>,
    v: f64,
}

impl TextureRow {
    /// `Texture::pixel(u, v)` for `u` in `0..width` (other `u` fall back
    /// to the direct evaluation).
    #[inline]
    pub fn pixel(&self, u: f64) -> f64 {
        let t = &self.tex;
        let u = plane(u);
        let x0 = (u - 0.5 + t.off_u) / BLOCK;
        let i0f = x0.floor();
        let fu = ((i0f + 1.0 - x0) * BLOCK).min(1.0);
        let bi = (i0f as i64).wrapping_sub(self.bi0);
        let blocks = match usize::try_from(bi).ok().and_then(|i| self.blocks.get(i..i + 2)) {
            Some(&[a, b]) => fu * a + (1.0 - fu) * b,
            _ => return self.fallback(u),
        };
        let mut fbm = 0.0;
        for (k, (i0, cols)) in self.octaves.iter().enumerate() {
            let x = u / OCTAVES[k].0;
            let xf = x.floor();
            let fx = x - xf;
            let sx = fx * fx * (3.0 - 2.0 * fx);
            let i = (xf as i64).wrapping_sub(*i0);
            match usize::try_from(i).ok().and_then(|i| cols.get(i..i + 2)) {
                Some(&[a, b]) => fbm += a + (b - a) * sx,
                _ => return self.fallback(u),
            }
        }
        0.45 * blocks + 0.55 * fbm
    }

    #[cold]
    fn fallback(&self, u: f64) -> f64 {
        self.tex.pixel(u, self.v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_moments() {
        let mut r = Rng::new(7);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let m = xs.iter().sum::<f64>() / n as f64;
        let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n as f64;
        assert!(m.abs() < 0.01, "{}", m);
        assert!((v - 1.0).abs() < 0.02, "{}", v);
    }

    #[test]
    fn texture_in_range_and_pixel_is_footprint_mean() {
        let t = Texture::new(3, 60, 40);
        let h = Texture { tables: Vec::new(), ..t.clone() };
        let n = 64;
        for k in 0..200 {
            let u = k as f64 * 1.37 - 50.0;
            let v = k as f64 * 0.73 + 11.0;
            let p = t.pixel(u, v);
            assert_eq!(p, h.pixel(u, v), "cache changes the texture");
            let row = t.row(v, 60);
            assert!((row.pixel(u) - p).abs() < 1e-12, "row {} pixel {}", row.pixel(u), p);
            assert!((row.pixel(u.round().clamp(0.0, 59.0)) - t.pixel(u.round().clamp(0.0, 59.0), v)).abs() < 1e-12);
            assert!((0.0..=1.0).contains(&p));
            // Numerical footprint mean of the blocks + centre fbm.
            let mut acc = 0.0;
            for a in 0..n {
                for b in 0..n {
                    let su = u - 0.5 + (a as f64 + 0.5) / n as f64;
                    let sv = v - 0.5 + (b as f64 + 0.5) / n as f64;
                    acc += t.point(su, sv) - 0.55 * t.fbm(su, sv);
                }
            }
            let expect = acc / (n * n) as f64 + 0.55 * t.fbm(u, v);
            assert!((p - expect).abs() < 0.01, "{} {}", p, expect);
        }
    }

    #[test]
    fn far_points_and_wide_rows_are_defined() {
        let t = Texture::new(7, 640, 480);
        for x in [1e20, -1e20, 1e308, -1e308] {
            assert!(t.point(x, 3.0).is_finite() && t.point(3.0, x).is_finite());
            assert!(t.pixel(x, x).is_finite());
            assert!(t.row(x, 10).pixel(x).is_finite());
        }
        let wide = t.row(2.5, 1 << 40); // tabulates the first 2^16 pixels only
        assert!((wide.pixel(5.0) - t.pixel(5.0, 2.5)).abs() < 1e-12); // (tabulated: up to rounding)
        assert!((wide.pixel(1e9) - t.pixel(1e9, 2.5)).abs() < 1e-12);
    }
}
