//! Analytic point clouds with exact normals and exact curvature, for tests and benchmarks.
//!
//! Every generator is deterministic (seeded `ChaCha8Rng` jitter). Normals point outward
//! (away from the solid, or +z for height fields) and the curvature sign follows gisd's
//! convention: positive where the surface bends away from its normal.

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// Exact curvature at one sample.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    /// Principal curvature of largest magnitude.
    pub k1: f64,
    /// The other principal curvature.
    pub k2: f64,
    /// Unit direction of k1 (meaningful only when |k1| ≠ |k2|).
    pub dir1: Vector3<f64>,
}

impl Truth {
    /// Gaussian curvature k1·k2.
    pub fn gaussian(&self) -> f64 {
        self.k1 * self.k2
    }
}

/// Samples of an analytic surface.
#[derive(Debug, Clone, Default)]
pub struct Cloud {
    pub positions: Vec<Point3<f64>>,
    pub normals: Vec<Vector3<f64>>,
    pub truth: Vec<Truth>,
}

impl Cloud {
    fn push(&mut self, p: Point3<f64>, n: Vector3<f64>, t: Truth) {
        self.positions.push(p);
        self.normals.push(n.normalize());
        self.truth.push(t);
    }

    /// Length of the bounding-box diagonal.
    pub fn diagonal(&self) -> f64 {
        let mut lo = self.positions[0];
        let mut hi = self.positions[0];
        for p in &self.positions {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (hi - lo).norm()
    }

    /// Moves every sample along its normal by Gaussian noise of standard deviation
    /// `fraction` × the bounding-box diagonal (normals and truth stay exact).
    pub fn with_normal_noise(mut self, fraction: f64, seed: u64) -> Cloud {
        let sigma = fraction * self.diagonal();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for (p, n) in self.positions.iter_mut().zip(&self.normals) {
            *p += n * (gaussian(&mut rng) * sigma);
        }
        self
    }
}

/// A standard normal variate (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random::<f64>().max(1e-300);
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (2.0 * PI * v).cos()
}

/// Uniform jitter in [−a, a].
fn jitter(rng: &mut ChaCha8Rng, a: f64) -> f64 {
    (rng.random::<f64>() * 2.0 - 1.0) * a
}

/// `n` points on the sphere of radius `r` at the origin (Fibonacci lattice).
pub fn sphere(n: usize, r: f64) -> Cloud {
    let golden = PI * (3.0 - 5f64.sqrt());
    let mut c = Cloud::default();
    for i in 0..n {
        let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
        let s = (1.0 - z * z).sqrt();
        let phi = golden * i as f64;
        let dir = Vector3::new(s * phi.cos(), s * phi.sin(), z);
        let t = Truth {
            k1: 1.0 / r,
            k2: 1.0 / r,
            dir1: any_tangent(&dir),
        };
        c.push(Point3::from(dir * r), dir, t);
    }
    c
}

/// Some unit vector orthogonal to `n` (the sphere has no preferred direction).
fn any_tangent(n: &Vector3<f64>) -> Vector3<f64> {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    n.cross(&a).normalize()
}

/// Cylinder of radius `r` around the z axis, z in [−len/2, len/2], jittered grid of spacing
/// `h` (jitter ±0.3 h).
pub fn cylinder(r: f64, len: f64, h: f64, seed: u64) -> Cloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let around = (2.0 * PI * r / h).round() as usize;
    let along = (len / h).round() as usize;
    let mut c = Cloud::default();
    for j in 0..=along {
        for i in 0..around {
            let phi = (i as f64 + jitter(&mut rng, 0.3)) * 2.0 * PI / around as f64;
            let z = -len / 2.0 + (j as f64 + jitter(&mut rng, 0.3)) * h;
            let n = Vector3::new(phi.cos(), phi.sin(), 0.0);
            let t = Truth {
                k1: 1.0 / r,
                k2: 0.0,
                dir1: Vector3::new(-phi.sin(), phi.cos(), 0.0),
            };
            c.push(Point3::new(r * phi.cos(), r * phi.sin(), z), n, t);
        }
    }
    c
}

/// Torus around the z axis with centre-line radius `big_r` and tube radius `r` (< big_r),
/// rows of roughly equal spacing `h` (jittered ±0.3 h).
pub fn torus(big_r: f64, r: f64, h: f64, seed: u64) -> Cloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let rows = (2.0 * PI * r / h).round() as usize;
    let mut c = Cloud::default();
    for j in 0..rows {
        let theta = (j as f64 + jitter(&mut rng, 0.3)) * 2.0 * PI / rows as f64;
        let ring = big_r + r * theta.cos();
        let count = (2.0 * PI * ring / h).round() as usize;
        for i in 0..count {
            let phi = (i as f64 + jitter(&mut rng, 0.3)) * 2.0 * PI / count as f64;
            let n = Vector3::new(
                theta.cos() * phi.cos(),
                theta.cos() * phi.sin(),
                theta.sin(),
            );
            let p = Point3::new(ring * phi.cos(), ring * phi.sin(), r * theta.sin());
            let meridian = Vector3::new(
                -theta.sin() * phi.cos(),
                -theta.sin() * phi.sin(),
                theta.cos(),
            );
            let t = Truth {
                k1: 1.0 / r,
                k2: theta.cos() / ring,
                dir1: meridian,
            };
            c.push(p, n, t);
        }
    }
    c
}

/// Exact curvature of the height field z = f(x, y) with normal towards +z, from the
/// derivatives (fx, fy, fxx, fxy, fyy) at a point.
pub fn monge_truth(fx: f64, fy: f64, fxx: f64, fxy: f64, fyy: f64) -> Truth {
    let (e, f, g) = (1.0 + fx * fx, fx * fy, 1.0 + fy * fy);
    let w = (1.0 + fx * fx + fy * fy).sqrt();
    // Positive when bending away from the +z normal, i.e. for a cap z = −x².
    let (l, m, n) = (-fxx / w, -fxy / w, -fyy / w);
    let det = e * g - f * f;
    let k = (l * n - m * m) / det;
    let hm = (e * n - 2.0 * f * m + g * l) / (2.0 * det);
    let disc = (hm * hm - k).max(0.0).sqrt();
    let k1 = hm + disc.copysign(hm);
    let k2 = hm - disc.copysign(hm);
    // Eigenvector of (II − k1 I) x = 0 in parameter space, mapped to 3D.
    let r1 = (m - k1 * f, -(l - k1 * e));
    let r2 = (n - k1 * g, -(m - k1 * f));
    let (a, b) = if r1.0.hypot(r1.1) >= r2.0.hypot(r2.1) {
        r1
    } else {
        r2
    };
    let dir1 = (a * Vector3::new(1.0, 0.0, fx) + b * Vector3::new(0.0, 1.0, fy)).normalize();
    Truth { k1, k2, dir1 }
}

/// Samples of the height field `f` (returning value and derivatives fx, fy, fxx, fxy, fyy)
/// over [−half, half]², grid of spacing `h` jittered by ±`jit`·h.
pub fn height_field(
    half: f64,
    h: f64,
    jit: f64,
    seed: u64,
    f: impl Fn(f64, f64) -> [f64; 6],
) -> Cloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let steps = (2.0 * half / h).round() as usize;
    let mut c = Cloud::default();
    for j in 0..=steps {
        for i in 0..=steps {
            let x = -half + (i as f64 + jitter(&mut rng, jit)) * h;
            let y = -half + (j as f64 + jitter(&mut rng, jit)) * h;
            let [z, fx, fy, fxx, fxy, fyy] = f(x, y);
            c.push(
                Point3::new(x, y, z),
                Vector3::new(-fx, -fy, 1.0),
                monge_truth(fx, fy, fxx, fxy, fyy),
            );
        }
    }
    c
}

/// The saddle z = x² − y².
pub fn saddle(half: f64, h: f64, seed: u64) -> Cloud {
    height_field(half, h, 0.3, seed, |x, y| {
        [x * x - y * y, 2.0 * x, -2.0 * y, 2.0, 0.0, -2.0]
    })
}

/// The plane z = 0.
pub fn plane(half: f64, h: f64, seed: u64) -> Cloud {
    height_field(half, h, 0.3, seed, |_, _| [0.0; 6])
}

/// A straight extruded crease z = p(x), constant in y: a narrow Gaussian ridge of height
/// `a` and width `s` at x = −s and a groove of depth `a` at x = +1.5 s (K = 0 everywhere),
/// grid jittered by ±`jit`·h.
pub fn extruded_crease(half: f64, h: f64, jit: f64, a: f64, s: f64, seed: u64) -> Cloud {
    height_field(half, h, jit, seed, move |x, _| {
        let bump = |c: f64, amp: f64| {
            let t = (x - c) / s;
            let g = amp * (-0.5 * t * t).exp();
            (g, -g * t / s, g * (t * t - 1.0) / (s * s))
        };
        let (z1, d1, dd1) = bump(-s, a);
        let (z2, d2, dd2) = bump(1.5 * s, -a);
        [z1 + z2, d1 + d2, 0.0, dd1 + dd2, 0.0, 0.0]
    })
}
