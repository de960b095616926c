//! Weighted least-squares fit of a bivariate quadratic and the differential geometry of the
//! fitted height function (first and second fundamental forms, shape operator).
//!
//! All quantities here are in the scaled coordinates of the caller (model units / ε).

use nalgebra::Vector3;

/// An orthonormal frame: two tangents and a normal, `t1 × t2 = n`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame {
    pub t1: Vector3<f64>,
    pub t2: Vector3<f64>,
    pub n: Vector3<f64>,
}

impl Frame {
    /// A right-handed frame around the unit normal `n` (the branchless orthonormal basis of
    /// Duff et al. 2017: no division by a small number for any `n`).
    pub fn around(n: Vector3<f64>) -> Frame {
        let sign = 1.0f64.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let t1 = Vector3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t2 = Vector3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { t1, t2, n }
    }

    /// Coordinates of `d` in this frame: (along t1, along t2, along n).
    #[inline(always)]
    pub fn coords(&self, d: &Vector3<f64>) -> (f64, f64, f64) {
        (d.dot(&self.t1), d.dot(&self.t2), d.dot(&self.n))
    }
}

/// Accumulates the normal equations of the weighted fit
/// `f(u, v) = c0 + c1 u + c2 v + c3 u² + c4 uv + c5 v²`.
///
/// The 6×6 matrix only has 15 distinct entries (the weighted moments Σ w uⁱ vʲ, i + j ≤ 4),
/// so one neighbour costs 15 + 6 multiply-adds.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct QuadraticFit {
    /// Moments Σ w uⁱ vʲ in the order 1, u, v, u², uv, v², u³, u²v, uv², v³, u⁴, u³v,
    /// u²v², uv³, v⁴.
    m: [f64; 15],
    /// Right-hand side Σ w f φₖ for the basis φ = (1, u, v, u², uv, v²).
    r: [f64; 6],
    /// Number of points added.
    count: usize,
}

/// Index into the moment array of Σ w uⁱ vʲ for the product of basis functions k and l.
const MOMENT_OF: [[usize; 6]; 6] = {
    // Exponents (i, j) of the basis functions.
    const E: [(usize, usize); 6] = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)];
    // Position of uⁱ vʲ in the moment array, by total degree then by falling power of u.
    const fn slot(i: usize, j: usize) -> usize {
        let deg = i + j;
        deg * (deg + 1) / 2 + j
    }
    let mut t = [[0; 6]; 6];
    let mut k = 0;
    while k < 6 {
        let mut l = 0;
        while l < 6 {
            t[k][l] = slot(E[k].0 + E[l].0, E[k].1 + E[l].1);
            l += 1;
        }
        k += 1;
    }
    t
};

impl QuadraticFit {
    /// Adds the sample `f` at `(u, v)` with weight `w`.
    #[inline(always)]
    pub fn add(&mut self, u: f64, v: f64, f: f64, w: f64) {
        let wphi = self.add_point(u, v, w);
        for (r, x) in self.r.iter_mut().zip(&wphi) {
            *r += x * f;
        }
    }

    /// Adds the point `(u, v)` with weight `w` to the normal equations only (not to the
    /// right-hand side), for a fit whose data come later (see [`Ldlt::solve`]); returns
    /// w·φ(u, v).
    #[inline(always)]
    pub fn add_point(&mut self, u: f64, v: f64, w: f64) -> [f64; 6] {
        let (wu, wv) = (w * u, w * v);
        let (wu2, wuv, wv2) = (wu * u, wu * v, wv * v);
        // w·φₖ (φ = 1, u, v, u², uv, v²), then the higher moments; summed element-wise so
        // that the compiler can pair the additions.
        let wphi = [w, wu, wv, wu2, wuv, wv2];
        let high = [
            wu2 * u,
            wu2 * v,
            wv2 * u,
            wv2 * v,
            wu2 * u * u,
            wu2 * u * v,
            wu2 * v * v,
            wv2 * u * v,
            wv2 * v * v,
        ];
        for (m, x) in self.m[..6].iter_mut().zip(&wphi) {
            *m += x;
        }
        for (m, x) in self.m[6..].iter_mut().zip(&high) {
            *m += x;
        }
        self.count += 1;
        wphi
    }

    /// Number of points added so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The coefficients (c0..c5), or `None` when the system is singular or too badly
    /// conditioned to trust (see [`QuadraticFit::factor`]).
    #[inline(always)]
    pub fn solve(&self) -> Option<[f64; 6]> {
        self.factor().map(|f| f.solve(self.r))
    }

    /// The LDLᵀ factorisation of the normal equations, or `None` when they are singular or
    /// too badly conditioned to trust (a pivot below 1e-10 of its diagonal entry, e.g. all
    /// points on a line).
    #[inline(always)]
    pub fn factor(&self) -> Option<Ldlt> {
        let mut a = [[0.0; 6]; 6];
        for (k, row) in a.iter_mut().enumerate() {
            for (l, x) in row.iter_mut().enumerate().take(k + 1) {
                *x = self.m[MOMENT_OF[k][l]];
            }
        }
        // In place, one column at a time with the column index a constant, so that every
        // loop has a fixed length and is unrolled (their varying lengths were a mispredicted
        // branch each). LDLᵀ rather than LLᵀ: no square roots, and one division per column
        // (the pivot's reciprocal), which were the latency chain of the factorisation.
        let (mut d, mut inv_d) = ([0.0; 6], [0.0; 6]);
        let ok = factor_column::<0>(&mut a, &mut d, &mut inv_d)
            && factor_column::<1>(&mut a, &mut d, &mut inv_d)
            && factor_column::<2>(&mut a, &mut d, &mut inv_d)
            && factor_column::<3>(&mut a, &mut d, &mut inv_d)
            && factor_column::<4>(&mut a, &mut d, &mut inv_d)
            && factor_column::<5>(&mut a, &mut d, &mut inv_d);
        ok.then_some(Ldlt { l: a, inv_d })
    }
}

/// Column `J` of the in-place LDLᵀ factorisation of the lower triangle of `a` (columns
/// before it done: L's entries below the diagonal, the pivots in `d` and their reciprocals
/// in `inv_d`); false when the pivot is not positive or is below 1e-10 of its diagonal
/// entry (also for NaN, from non-finite input coordinates).
#[inline(always)]
fn factor_column<const J: usize>(
    a: &mut [[f64; 6]; 6],
    d: &mut [f64; 6],
    inv_d: &mut [f64; 6],
) -> bool {
    // L[J][k]·d[k], shared by the pivot and every entry of the column.
    let mut w = [0.0; J];
    for (k, x) in w.iter_mut().enumerate() {
        *x = a[J][k] * d[k];
    }
    let diag = a[J][J];
    let mut pivot = diag;
    for (p, q) in a[J][..J].iter().zip(&w) {
        pivot -= p * q;
    }
    if pivot.is_nan() || pivot <= 1e-10 * diag {
        return false;
    }
    d[J] = pivot;
    inv_d[J] = 1.0 / pivot;
    for row in &mut a[J + 1..] {
        let mut x = row[J];
        for (p, q) in row[..J].iter().zip(&w) {
            x -= p * q;
        }
        row[J] = x * inv_d[J];
    }
    true
}

/// The factorisation A = L·D·Lᵀ (L unit lower triangular, D diagonal) of the normal
/// equations of a [`QuadraticFit`], for solving them with any right-hand side.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ldlt {
    /// L below the diagonal (the diagonal and above are not used).
    l: [[f64; 6]; 6],
    /// 1/D.
    inv_d: [f64; 6],
}

impl Ldlt {
    /// A⁻¹ b, by forward substitution, scaling by 1/D and backward substitution.
    #[inline(always)]
    pub fn solve(&self, b: [f64; 6]) -> [f64; 6] {
        let mut x = b;
        // Row by row with constant indices, as in the factorisation.
        self.forward::<1>(&mut x);
        self.forward::<2>(&mut x);
        self.forward::<3>(&mut x);
        self.forward::<4>(&mut x);
        self.forward::<5>(&mut x);
        for (x, s) in x.iter_mut().zip(&self.inv_d) {
            *x *= s;
        }
        self.backward::<4>(&mut x);
        self.backward::<3>(&mut x);
        self.backward::<2>(&mut x);
        self.backward::<1>(&mut x);
        self.backward::<0>(&mut x);
        x
    }

    /// Row `I` of L y = b (rows before it done).
    #[inline(always)]
    fn forward<const I: usize>(&self, x: &mut [f64; 6]) {
        for k in 0..I {
            x[I] -= self.l[I][k] * x[k];
        }
    }

    /// Row `I` of Lᵀ x = y (rows after it done).
    #[inline(always)]
    fn backward<const I: usize>(&self, x: &mut [f64; 6]) {
        for k in I + 1..6 {
            x[I] -= self.l[k][I] * x[k];
        }
    }
}

/// Principal curvatures, directions and normal of the graph `h(u, v)` of a fitted quadratic
/// at `(0, 0)`, expressed in 3D through `frame` (whose normal is the graph's "up").
#[derive(Debug, Clone, Copy)]
pub(crate) struct Principal {
    /// Curvature of largest magnitude (scaled units), positive where the surface bends away
    /// from its normal like a sphere with outward normals.
    pub k1: f64,
    /// The other principal curvature.
    pub k2: f64,
    /// Unit principal direction of `k1`.
    pub t1: Vector3<f64>,
    /// Unit principal direction of `k2`, `normal × t1`.
    pub t2: Vector3<f64>,
    /// Unit normal of the fitted surface, on the side of `frame.n`.
    pub normal: Vector3<f64>,
}

impl Principal {
    /// The frame (t1, t2, normal).
    pub fn frame(&self) -> Frame {
        Frame {
            t1: self.t1,
            t2: self.t2,
            n: self.normal,
        }
    }
}

/// Gaussian curvature det(II)/det(I) of the graph of the quadratic `c` at `(0, 0)`.
pub(crate) fn gaussian_curvature(c: &[f64; 6]) -> f64 {
    let g = 1.0 + c[1] * c[1] + c[2] * c[2];
    (4.0 * c[3] * c[5] - c[4] * c[4]) / (g * g)
}

/// Shape operator I⁻¹·II of the graph of the quadratic `c` at `(0, 0)`: eigenvalues sorted
/// by magnitude and eigenvectors mapped to 3D via X_u = t1 + c1·n, X_v = t2 + c2·n.
#[inline(always)]
pub(crate) fn principal(c: &[f64; 6], frame: &Frame) -> Principal {
    let (b, cc) = (c[1], c[2]);
    // First fundamental form.
    let e = 1.0 + b * b;
    let f = b * cc;
    let g = 1.0 + cc * cc;
    let det_i = 1.0 + b * b + cc * cc; // = e·g − f²
    let w = det_i.sqrt();
    // Second fundamental form against the normal (−b, −c, 1)/w, negated so that a surface
    // bending away from its normal (a sphere seen from outside) has positive curvature.
    let l = -2.0 * c[3] / w;
    let m = -c[4] / w;
    let n = -2.0 * c[5] / w;
    let gauss = (l * n - m * m) / det_i;
    let mean = (e * n - 2.0 * f * m + g * l) / (2.0 * det_i);
    let disc = (mean * mean - gauss).max(0.0).sqrt();
    let k1 = mean + disc.copysign(mean);
    let k2 = if k1 != 0.0 { gauss / k1 } else { 0.0 };
    // Eigenvector of (II − k1·I) x = 0 from the better-conditioned of its two rows.
    let r1 = (m - k1 * f, -(l - k1 * e));
    let r2 = (n - k1 * g, -(m - k1 * f));
    let n1 = r1.0 * r1.0 + r1.1 * r1.1;
    let n2 = r2.0 * r2.0 + r2.1 * r2.1;
    let (x, y) = if n1.max(n2) <= 1e-28 {
        (1.0, 0.0) // umbilic: every direction is principal
    } else if n1 >= n2 {
        r1
    } else {
        r2
    };
    let normal = (frame.n - b * frame.t1 - cc * frame.t2) / w;
    let xu = frame.t1 + b * frame.n;
    let xv = frame.t2 + cc * frame.n;
    let t1 = (x * xu + y * xv).normalize();
    let t2 = normal.cross(&t1);
    Principal {
        k1,
        k2,
        t1,
        t2,
        normal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_is_orthonormal_and_right_handed() {
        for n in [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.0, 0.0, -1.0),
            Vector3::new(0.3, -0.8, 0.2).normalize(),
            Vector3::new(-1.0, 0.0, 0.0),
        ] {
            let f = Frame::around(n);
            assert!((f.t1.norm() - 1.0).abs() < 1e-14);
            assert!((f.t2.norm() - 1.0).abs() < 1e-14);
            assert!(f.t1.dot(&f.n).abs() < 1e-14 && f.t2.dot(&f.n).abs() < 1e-14);
            assert!((f.t1.cross(&f.t2) - n).norm() < 1e-14);
        }
    }

    #[test]
    fn fit_reproduces_an_exact_quadratic() {
        let c = [0.1, -0.2, 0.3, 0.5, -0.4, 0.25];
        let mut fit = QuadraticFit::default();
        for i in -3..=3 {
            for j in -3..=3 {
                let (u, v) = (i as f64 * 0.3, j as f64 * 0.25 + 0.01 * i as f64);
                let h = c[0] + c[1] * u + c[2] * v + c[3] * u * u + c[4] * u * v + c[5] * v * v;
                fit.add(u, v, h, (-(u * u + v * v)).exp());
            }
        }
        let got = fit.solve().unwrap();
        for (g, e) in got.iter().zip(c.iter()) {
            assert!((g - e).abs() < 1e-12, "{got:?}");
        }
    }

    #[test]
    fn collinear_points_are_singular() {
        let mut fit = QuadraticFit::default();
        for i in 0..20 {
            let u = i as f64 * 0.1;
            fit.add(u, 0.5 * u, u * u, 1.0);
        }
        assert!(fit.solve().is_none());
    }

    #[test]
    fn tilted_graph_has_frame_independent_curvature() {
        // h = −(u² + 4v²)/2 has κ = (4, 1) at the origin, κ1 along v. Adding a tilt b u + c v
        // changes both fundamental forms: K must become det(II)/det(I) = 4/(1 + b² + c²)²,
        // not the Hessian's 4.
        let frame = Frame::around(Vector3::z());
        let p = principal(&[0.0, 0.0, 0.0, -0.5, 0.0, -2.0], &frame);
        assert!((p.k1 - 4.0).abs() < 1e-12 && (p.k2 - 1.0).abs() < 1e-12);
        assert!(p.t1.dot(&Vector3::y()).abs() > 1.0 - 1e-12);
        let (b, c) = (0.3, -0.2);
        let t = principal(&[0.0, b, c, -0.5, 0.0, -2.0], &frame);
        let det_i: f64 = 1.0 + b * b + c * c;
        let gauss = 4.0 / (det_i * det_i);
        assert!((t.k1 * t.k2 - gauss).abs() < 1e-12);
        assert!((gaussian_curvature(&[0.0, b, c, -0.5, 0.0, -2.0]) - gauss).abs() < 1e-12);
        assert!((t.normal.norm() - 1.0).abs() < 1e-14);
        assert!(t.t1.dot(&t.normal).abs() < 1e-14);
    }
}
