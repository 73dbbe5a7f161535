//! A minimal chessboard renderer for the tests: a board seen through a
//! pinhole camera (homography), optional radial distortion, area-coverage
//! supersampling, Gaussian blur and Gaussian noise. The exact corner
//! positions come from the same mapping.
#![allow(dead_code)]

/// A seeded xorshift generator.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-12);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A scene: board with `cols x rows` inner corners at board coordinates
/// `(c, r)` (square units); squares span `-1 .. cols` by `-1 .. rows`;
/// square `(floor X, floor Y)` is dark when `floor X + floor Y` is even, so
/// the board's corner square at the origin is dark.
#[derive(Clone, Debug)]
pub struct Scene {
    pub w: usize,
    pub h: usize,
    pub cols: usize,
    pub rows: usize,
    /// Board (X, Y, 1) -> undistorted pixel.
    pub hom: [[f64; 3]; 3],
    /// Radial distortion k1 in normalized coordinates around the centre with
    /// focal length `f`.
    pub k1: f64,
    pub f: f64,
    pub dark: f64,
    pub bright: f64,
    pub background: f64,
    pub blur: f64,
    pub noise: f64,
    pub ss: usize,
    /// Linear illumination gradient: intensity scaled by `1 + shade * (u / w - 0.5)`.
    pub shade: f64,
}

fn inv3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let [[a, b, c], [d, e, f], [g, h, i]] = *m;
    let det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g);
    let s = 1.0 / det;
    [
        [(e * i - f * h) * s, (c * h - b * i) * s, (b * f - c * e) * s],
        [(f * g - d * i) * s, (a * i - c * g) * s, (c * d - a * f) * s],
        [(d * h - e * g) * s, (b * g - a * h) * s, (a * e - b * d) * s],
    ]
}

fn rodrigues(r: [f64; 3]) -> [[f64; 3]; 3] {
    let t = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    if t < 1e-12 {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    let k = [r[0] / t, r[1] / t, r[2] / t];
    let (s, c) = t.sin_cos();
    let v = 1.0 - c;
    [
        [c + k[0] * k[0] * v, k[0] * k[1] * v - k[2] * s, k[0] * k[2] * v + k[1] * s],
        [k[1] * k[0] * v + k[2] * s, c + k[1] * k[1] * v, k[1] * k[2] * v - k[0] * s],
        [k[2] * k[0] * v - k[1] * s, k[2] * k[1] * v + k[0] * s, c + k[2] * k[2] * v],
    ]
}

impl Scene {
    /// A board of `cols x rows` inner corners seen by a camera of focal
    /// length `0.9 w` px: tilted by `tilt` degrees about an axis in the board
    /// plane at angle `axis` (radians), rotated in-plane by `roll` radians,
    /// filling roughly `fill` of the image width.
    #[allow(clippy::too_many_arguments)]
    pub fn new(w: usize, h: usize, cols: usize, rows: usize, tilt: f64, axis: f64, roll: f64, fill: f64) -> Scene {
        let f = 0.9 * w as f64;
        let a = tilt.to_radians();
        let rt = rodrigues([a * axis.cos(), a * axis.sin(), 0.0]);
        let rz = rodrigues([0.0, 0.0, roll]);
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = (0..3).map(|k| rt[i][k] * rz[k][j]).sum();
            }
        }
        let span = (cols + 1).max(rows + 1) as f64;
        // Square size s at distance z covers fill * w / span pixels.
        let z = 1000.0;
        let s = fill * w as f64 / span * z / f;
        let k = [[f, 0.0, (w as f64 - 1.0) / 2.0], [0.0, f, (h as f64 - 1.0) / 2.0], [0.0, 0.0, 1.0]];
        // Board point (X, Y) -> camera: R [s (X - cx), s (Y - cy), 0] + t.
        let cx = (cols as f64 - 1.0) / 2.0;
        let cy = (rows as f64 - 1.0) / 2.0;
        let t = [0.0, 0.0, z];
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            m[i][0] = r[i][0] * s;
            m[i][1] = r[i][1] * s;
            m[i][2] = t[i] - r[i][0] * s * cx - r[i][1] * s * cy;
        }
        let mut hom = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                hom[i][j] = (0..3).map(|q| k[i][q] * m[q][j]).sum();
            }
        }
        Scene {
            w,
            h,
            cols,
            rows,
            hom,
            k1: 0.0,
            f,
            dark: 40.0,
            bright: 210.0,
            background: 170.0,
            blur: 1.0,
            noise: 2.0,
            ss: 4,
            shade: 0.0,
        }
    }

    fn distort(&self, u: f64, v: f64) -> (f64, f64) {
        if self.k1 == 0.0 {
            return (u, v);
        }
        let (cx, cy) = ((self.w as f64 - 1.0) / 2.0, (self.h as f64 - 1.0) / 2.0);
        let x = (u - cx) / self.f;
        let y = (v - cy) / self.f;
        let s = 1.0 + self.k1 * (x * x + y * y);
        (x * s * self.f + cx, y * s * self.f + cy)
    }

    fn undistort(&self, u: f64, v: f64) -> (f64, f64) {
        if self.k1 == 0.0 {
            return (u, v);
        }
        let (cx, cy) = ((self.w as f64 - 1.0) / 2.0, (self.h as f64 - 1.0) / 2.0);
        let xd = (u - cx) / self.f;
        let yd = (v - cy) / self.f;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let s = 1.0 + self.k1 * (x * x + y * y);
            x = xd / s;
            y = yd / s;
        }
        (x * self.f + cx, y * self.f + cy)
    }

    /// The true pixel position of board corner `(c, r)`.
    pub fn corner(&self, c: usize, r: usize) -> [f64; 2] {
        let h = &self.hom;
        let (x, y) = (c as f64, r as f64);
        let q = [
            h[0][0] * x + h[0][1] * y + h[0][2],
            h[1][0] * x + h[1][1] * y + h[1][2],
            h[2][0] * x + h[2][1] * y + h[2][2],
        ];
        let (u, v) = self.distort(q[0] / q[2], q[1] / q[2]);
        [u, v]
    }

    /// Renders the scene (noise from `rng`).
    pub fn render(&self, rng: &mut Rng) -> Vec<u8> {
        let hi = inv3(&self.hom);
        let (w, h, ss) = (self.w, self.h, self.ss.max(1));
        let mut img = vec![0f64; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..ss {
                    for sx in 0..ss {
                        let u = x as f64 - 0.5 + (sx as f64 + 0.5) / ss as f64;
                        let v = y as f64 - 0.5 + (sy as f64 + 0.5) / ss as f64;
                        let (u, v) = self.undistort(u, v);
                        let z = hi[2][0] * u + hi[2][1] * v + hi[2][2];
                        let bx = (hi[0][0] * u + hi[0][1] * v + hi[0][2]) / z;
                        let by = (hi[1][0] * u + hi[1][1] * v + hi[1][2]) / z;
                        let inside =
                            z > 0.0 && bx > -1.0 && by > -1.0 && bx < self.cols as f64 && by < self.rows as f64;
                        acc += if !inside {
                            self.background
                        } else if (bx.floor() as i64 + by.floor() as i64).rem_euclid(2) == 0 {
                            self.dark
                        } else {
                            self.bright
                        };
                    }
                }
                img[y * w + x] = acc / (ss * ss) as f64 * (1.0 + self.shade * (x as f64 / w as f64 - 0.5));
            }
        }
        let img = blur(&img, w, h, self.blur);
        img.iter().map(|&p| (p + self.noise * rng.normal()).round().clamp(0.0, 255.0) as u8).collect()
    }
}

/// Separable Gaussian blur, replicated borders.
pub fn blur(img: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 {
        return img.to_vec();
    }
    let r = (3.5 * sigma).ceil() as isize;
    let k: Vec<f64> = (-r..=r).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let s: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / s).collect();
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut a = 0.0;
            for (i, kv) in k.iter().enumerate() {
                let sx = (x as isize + i as isize - r).clamp(0, w as isize - 1) as usize;
                a += kv * img[y * w + sx];
            }
            tmp[y * w + x] = a;
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut a = 0.0;
            for (i, kv) in k.iter().enumerate() {
                let sy = (y as isize + i as isize - r).clamp(0, h as isize - 1) as usize;
                a += kv * tmp[sy * w + x];
            }
            out[y * w + x] = a;
        }
    }
    out
}

/// A board seen by a double-sphere fisheye camera (Usenko et al. 2018:
/// focal lengths `fx, fy`, centre `cx, cy`, parameters `xi, alpha`), so
/// that boards far off-axis (beyond 90 degrees) can be rendered. Board
/// coordinates as in [`Scene`] (square units, squares `-1 .. cols` by
/// `-1 .. rows`, the corner square at the origin dark) with a white margin
/// of `margin` squares around the squares (as camcal.synth); board point
/// `(X, Y)` is at `R (square X, square Y, 0) + t` in the camera frame.
#[derive(Clone, Debug)]
pub struct FisheyeScene {
    pub w: usize,
    pub h: usize,
    pub cols: usize,
    pub rows: usize,
    pub k: [f64; 4],
    pub xi: f64,
    pub alpha: f64,
    pub rot: [[f64; 3]; 3],
    pub t: [f64; 3],
    pub square: f64,
    pub margin: f64,
    pub dark: f64,
    pub bright: f64,
    pub background: f64,
    pub blur: f64,
    pub noise: f64,
    pub ss: usize,
}

impl FisheyeScene {
    /// The camcal repro camera (800 x 800, 194 degrees: f = 190, xi =
    /// -0.2, alpha = 0.59) with a board of `cols x rows` inner corners and
    /// 30 mm squares whose centre lies `theta` degrees off-axis at azimuth
    /// `phi` degrees, 0.32 m away, facing the camera, rolled by `spin`
    /// degrees.
    pub fn facing(cols: usize, rows: usize, theta: f64, phi: f64, spin: f64) -> FisheyeScene {
        let (th, ph, s) = (theta.to_radians(), phi.to_radians(), spin.to_radians());
        let d = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
        let cross = |a: [f64; 3], b: [f64; 3]| {
            [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
        };
        let up = if d[2].abs() < 0.9 { [0.0, 0.0, 1.0] } else { [1.0, 0.0, 0.0] };
        let mut r1 = cross(up, d);
        let n = (r1[0] * r1[0] + r1[1] * r1[1] + r1[2] * r1[2]).sqrt();
        r1 = [r1[0] / n, r1[1] / n, r1[2] / n];
        let r2 = cross(d, r1);
        let (ss, cs) = s.sin_cos();
        let a: [f64; 3] = std::array::from_fn(|i| cs * r1[i] + ss * r2[i]);
        let b: [f64; 3] = std::array::from_fn(|i| -ss * r1[i] + cs * r2[i]);
        let rot = [[a[0], b[0], d[0]], [a[1], b[1], d[1]], [a[2], b[2], d[2]]];
        let square = 0.03;
        let c = [(cols as f64 - 1.0) * square / 2.0, (rows as f64 - 1.0) * square / 2.0];
        let t: [f64; 3] = std::array::from_fn(|i| 0.32 * d[i] - rot[i][0] * c[0] - rot[i][1] * c[1]);
        FisheyeScene {
            w: 800,
            h: 800,
            cols,
            rows,
            k: [190.0, 191.0, 401.5, 398.0],
            xi: -0.2,
            alpha: 0.59,
            rot,
            t,
            square,
            margin: 1.0,
            dark: 20.0,
            bright: 235.0,
            background: 128.0,
            blur: 0.7,
            noise: 1.5,
            ss: 4,
        }
    }

    fn project(&self, p: [f64; 3]) -> [f64; 2] {
        let [fx, fy, cx, cy] = self.k;
        let d1 = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let zz = self.xi * d1 + p[2];
        let d2 = (p[0] * p[0] + p[1] * p[1] + zz * zz).sqrt();
        let den = self.alpha * d2 + (1.0 - self.alpha) * zz;
        [fx * p[0] / den + cx, fy * p[1] / den + cy]
    }

    /// The viewing ray of pixel position `(u, v)`, if inside the image circle.
    fn unproject(&self, u: f64, v: f64) -> Option<[f64; 3]> {
        let [fx, fy, cx, cy] = self.k;
        let (mx, my) = ((u - cx) / fx, (v - cy) / fy);
        let r2 = mx * mx + my * my;
        let a = self.alpha;
        let q = 1.0 - (2.0 * a - 1.0) * r2;
        if q < 0.0 {
            return None;
        }
        let mz = (1.0 - a * a * r2) / (a * q.sqrt() + 1.0 - a);
        let disc = mz * mz + (1.0 - self.xi * self.xi) * r2;
        if disc < 0.0 {
            return None;
        }
        let k = (mz * self.xi + disc.sqrt()) / (mz * mz + r2);
        Some([k * mx, k * my, k * mz - self.xi])
    }

    /// The true pixel position of board corner `(c, r)`.
    pub fn corner(&self, c: usize, r: usize) -> [f64; 2] {
        let (x, y) = (c as f64 * self.square, r as f64 * self.square);
        let p: [f64; 3] = std::array::from_fn(|i| self.rot[i][0] * x + self.rot[i][1] * y + self.t[i]);
        self.project(p)
    }

    /// Renders the scene (noise from `rng`).
    pub fn render(&self, rng: &mut Rng) -> Vec<u8> {
        let (w, h, ss) = (self.w, self.h, self.ss.max(1));
        // Board frame: X = R^T (P - t); the plane is X_z = 0.
        let rt = |p: [f64; 3]| -> [f64; 3] { std::array::from_fn(|j| (0..3).map(|i| self.rot[i][j] * p[i]).sum()) };
        let tb = rt(self.t);
        let mut img = vec![0f64; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for sy in 0..ss {
                    for sx in 0..ss {
                        let u = x as f64 - 0.5 + (sx as f64 + 0.5) / ss as f64;
                        let v = y as f64 - 0.5 + (sy as f64 + 0.5) / ss as f64;
                        let mut val = 0.0;
                        if let Some(ray) = self.unproject(u, v) {
                            let db = rt(ray);
                            let lam = if db[2].abs() > 1e-12 { tb[2] / db[2] } else { -1.0 };
                            val = self.background;
                            if lam > 0.0 {
                                let bx = (lam * db[0] - tb[0]) / self.square;
                                let by = (lam * db[1] - tb[1]) / self.square;
                                let m = self.margin;
                                if bx > -1.0 - m
                                    && by > -1.0 - m
                                    && bx < self.cols as f64 + m
                                    && by < self.rows as f64 + m
                                {
                                    val = self.bright;
                                }
                                if bx > -1.0 && by > -1.0 && bx < self.cols as f64 && by < self.rows as f64 {
                                    val = if (bx.floor() as i64 + by.floor() as i64).rem_euclid(2) == 0 {
                                        self.dark
                                    } else {
                                        self.bright
                                    };
                                }
                            }
                        }
                        acc += val;
                    }
                }
                img[y * w + x] = acc / (ss * ss) as f64;
            }
        }
        let img = blur(&img, w, h, self.blur);
        img.iter().map(|&p| (p + self.noise * rng.normal()).round().clamp(0.0, 255.0) as u8).collect()
    }
}
