//! The thin-plate-spline system on the sparse grid (paper §6) and its conjugate-gradient
//! solver.
//!
//! Unknowns: the nodal displacements `dₙ ∈ R³`, all three coordinates solved together
//! (rank-one point-to-plane quadrics couple them). Energy:
//!
//! `E(d) = Σ_c (f(x_c) − y_c)ᵀ M_c (f(x_c) − y_c) + w Σ_s |Σₙ a_sn dₙ|²`
//!
//! where the stencils `s` are the finite-difference second derivatives of adjacent nodes:
//! `d₋ − 2d₀ + d₊` along each axis (centred at a node whose two axis neighbours exist) and
//! the mixed `d₀₀ − d₁₀ − d₀₁ + d₁₁` on every face of a cell (counted twice, for `∂ᵢ∂ⱼ` and
//! `∂ⱼ∂ᵢ`), so `Σ_s` is the squared Frobenius norm of the discrete Hessian summed over the
//! grid. Both vanish for affine displacement fields: an affine map costs nothing.
//!
//! The regulariser weight is `w = λ_reg · (Σ_c tr M_c) / #nodes`: `λ_reg` weighs the mean
//! stencil energy per node against the mean constraint weight per node, so one value works at
//! every sampling density (a constraint's weight is the trace of its quadric: 3 for identity
//! quadrics, 1 for unit point-to-plane ones).
//!
//! The normal equations `A d = b` (`A = Σ_c Φ_cᵀ M_c Φ_c + w L ⊗ I₃ + δ I`, `δ` a 10⁻⁹
//! relative ridge that makes `A` positive definite on grid parts no constraint reaches) are
//! stored as compressed sparse rows of 3×3 blocks, over the node pairs that can interact
//! (offsets within 2 cells for the trilinear basis, 3 for the Wendland one), and solved by
//! conjugate gradients with a block-Jacobi preconditioner, warm-started from the previous
//! solution. Everything is sequential or row-parallel, so the result does not depend on the
//! thread count.

use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;

use super::grid::{offsets_within, Basis, SparseGrid};
use crate::error::{ensure_geometry, Result};
use crate::progress::Ticker;

/// Relative ridge added to the diagonal (see the module docs).
const RIDGE: f64 = 1e-9;
/// Rows per parallel task of the matrix–vector product.
const ROW_CHUNK: usize = 1024;
/// Pattern blocks updated between two cancellation checks.
const BLOCK_CHUNK: usize = 1 << 16;
/// Grid nodes, stencils or constraint points processed between two cancellation checks (a
/// few ms at most: one Wendland point's assembly updates 64² blocks).
const CHECK_EVERY: usize = 1 << 8;

/// The basis weights of a fixed list of points, in compressed rows (nodes and weights in
/// separate arrays: 12 bytes per entry instead of a padded 16).
struct PointBasis {
    offsets: Vec<usize>,
    nodes: Vec<u32>,
    weights: Vec<f64>,
}

impl PointBasis {
    /// The basis weights at every point; `Err(Cancelled)` soon after `ticker` is cancelled.
    fn new(
        grid: &SparseGrid,
        points: &[Point3<f64>],
        basis: Basis,
        ticker: &Ticker,
    ) -> Result<Self> {
        let mut offsets = Vec::with_capacity(points.len() + 1);
        let (mut nodes, mut weights) = (Vec::new(), Vec::new());
        offsets.push(0);
        for (i, p) in points.iter().enumerate() {
            if i.is_multiple_of(CHECK_EVERY) {
                ticker.check()?;
            }
            let w = grid.weights(p, basis);
            debug_assert!(w.as_slice().windows(2).all(|p| p[0].0 < p[1].0));
            nodes.extend(w.as_slice().iter().map(|&(n, _)| n));
            weights.extend(w.as_slice().iter().map(|&(_, w)| w));
            offsets.push(nodes.len());
        }
        Ok(PointBasis {
            offsets,
            nodes,
            weights,
        })
    }

    /// Point `i`'s nodes (ascending) and their weights.
    fn get(&self, i: usize) -> (&[u32], &[f64]) {
        let range = self.offsets[i]..self.offsets[i + 1];
        (&self.nodes[range.clone()], &self.weights[range])
    }

    /// `Σₙ φₙ(x_i) dₙ`.
    fn interpolate(&self, i: usize, d: &[Vector3<f64>]) -> Vector3<f64> {
        let (nodes, weights) = self.get(i);
        nodes
            .iter()
            .zip(weights)
            .map(|(&n, &w)| d[n as usize] * w)
            .sum()
    }
}

/// A symmetric 3×3 block, its upper triangle `[xx, xy, xz, yy, yz, zz]`: every block of
/// the normal equations is symmetric (sums of symmetric quadrics and multiples of `I₃`
/// times scalars), so 6 numbers hold it exactly.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct SymBlock([f64; 6]);

impl SymBlock {
    /// `self += m·s` for a symmetric `m` (its upper triangle is read).
    fn add_scaled(&mut self, m: &Matrix3<f64>, s: f64) {
        let e = &mut self.0;
        e[0] += m[(0, 0)] * s;
        e[1] += m[(0, 1)] * s;
        e[2] += m[(0, 2)] * s;
        e[3] += m[(1, 1)] * s;
        e[4] += m[(1, 2)] * s;
        e[5] += m[(2, 2)] * s;
    }

    /// `self += v·I₃`.
    fn add_diagonal(&mut self, v: f64) {
        self.0[0] += v;
        self.0[3] += v;
        self.0[5] += v;
    }

    fn to_matrix(self) -> Matrix3<f64> {
        let [xx, xy, xz, yy, yz, zz] = self.0;
        Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
    }

    fn trace(&self) -> f64 {
        self.0[0] + self.0[3] + self.0[5]
    }

    /// `self · x`, each row summed left to right (the order of nalgebra's `Matrix3 ·
    /// Vector3`, so the result is that of the full block bit for bit).
    fn mul(&self, x: &Vector3<f64>) -> Vector3<f64> {
        let [xx, xy, xz, yy, yz, zz] = self.0;
        Vector3::new(
            xx * x.x + xy * x.y + xz * x.z,
            xy * x.x + yy * x.y + yz * x.z,
            xz * x.x + yz * x.y + zz * x.z,
        )
    }
}

/// A vector of `len` copies of `value`, filled in pieces with a cancellation check
/// (`Err(Cancelled)` once `ticker` is cancelled): on a large domain the system's arrays
/// take gigabytes, and first touching that memory takes seconds.
pub(crate) fn filled<T: Clone>(len: usize, value: T, ticker: &Ticker) -> Result<Vec<T>> {
    let mut out = Vec::with_capacity(len);
    while out.len() < len {
        ticker.check()?;
        let k = (len - out.len()).min(BLOCK_CHUNK);
        out.extend(std::iter::repeat_n(value.clone(), k));
    }
    Ok(out)
}

/// A finite-difference stencil: up to four nodes with coefficients, and a multiplicity.
struct Stencil {
    nodes: [u32; 4],
    coeffs: [f64; 4],
    len: usize,
    weight: f64,
}

/// The second-difference stencils of the grid (see the module docs); `Err(Cancelled)` soon
/// after `ticker` is cancelled.
fn stencils(grid: &SparseGrid, ticker: &Ticker) -> Result<Vec<Stencil>> {
    let axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
    let add =
        |c: [i64; 3], o: [i64; 3], s: i64| [c[0] + s * o[0], c[1] + s * o[1], c[2] + s * o[2]];
    let mut out = Vec::new();
    for n in 0..grid.len() as u32 {
        if (n as usize).is_multiple_of(CHECK_EVERY) {
            ticker.check()?;
        }
        let c = grid.coords(n);
        for e in axes {
            if let (Some(a), Some(b)) = (grid.find(add(c, e, -1)), grid.find(add(c, e, 1))) {
                out.push(Stencil {
                    nodes: [a, n, b, 0],
                    coeffs: [1.0, -2.0, 1.0, 0.0],
                    len: 3,
                    weight: 1.0,
                });
            }
        }
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            let (ei, ej) = (axes[i], axes[j]);
            let ci = add(c, ei, 1);
            if let (Some(a), Some(b), Some(d)) = (
                grid.find(ci),
                grid.find(add(c, ej, 1)),
                grid.find(add(ci, ej, 1)),
            ) {
                out.push(Stencil {
                    nodes: [n, a, b, d],
                    coeffs: [1.0, -1.0, -1.0, 1.0],
                    len: 4,
                    weight: 2.0,
                });
            }
        }
    }
    Ok(out)
}

/// The fixed part of the system of one grid, basis and constraint-point list: the block
/// sparsity pattern (the matrix is symmetric: only its upper triangle is stored), the
/// regulariser values on it, and the points' basis weights.
pub(crate) struct System<'g> {
    grid: &'g SparseGrid,
    /// Upper triangle of the pattern (columns ≥ row), compressed rows; every row starts
    /// with its diagonal block.
    offsets: Vec<usize>,
    cols: Vec<u32>,
    /// The strict lower triangle, as references into the upper one.
    lower: Lower,
    /// Scalar regulariser matrix `L` on the upper pattern (times `I₃` in the blocks).
    laplace: Vec<f64>,
    points: Vec<Point3<f64>>,
    basis: PointBasis,
}

/// Outcome of one conjugate-gradient solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CgReport {
    /// Iterations run.
    pub iterations: usize,
    /// Final `|r| / |b|`.
    pub relative_residual: f64,
}

impl<'g> System<'g> {
    /// The system for constraint points `points` (fixed source positions) on `grid`;
    /// `Err(Cancelled)` soon after `ticker` is cancelled, `InvalidGeometry` when the
    /// pattern would exceed 2³² blocks.
    pub(crate) fn new(
        grid: &'g SparseGrid,
        basis: Basis,
        points: Vec<Point3<f64>>,
        ticker: &Ticker,
    ) -> Result<Self> {
        // Squared node offsets that interact: a stencil spans 2 cells along an axis; two
        // nodes of one point's support are less than 3 cells apart (see
        // `grid::WENDLAND_CUTOFF`), so at most 8 in squared integer offsets.
        let reach = match basis {
            Basis::Trilinear => 4,
            Basis::Wendland => 8,
        };
        // Offsets to nodes of larger packed keys (z, then y, then x): the upper triangle.
        let candidates: Vec<[i64; 3]> = offsets_within(reach)
            .into_iter()
            .filter(|&[x, y, z]| (z, y, x) >= (0, 0, 0))
            .collect();
        let mut offsets = Vec::with_capacity(grid.len() + 1);
        let mut cols = Vec::new();
        offsets.push(0);
        for n in 0..grid.len() as u32 {
            if (n as usize).is_multiple_of(CHECK_EVERY) {
                ticker.check()?;
            }
            let c = grid.coords(n);
            let start = cols.len();
            cols.extend(
                candidates
                    .iter()
                    .filter_map(|o| grid.find([c[0] + o[0], c[1] + o[1], c[2] + o[2]])),
            );
            cols[start..].sort_unstable();
            offsets.push(cols.len());
        }
        ensure_geometry(u32::try_from(cols.len()).is_ok(), || {
            format!(
                "the deformation system would have {} blocks (at most 2^32 are supported); \
                 increase the grid spacing",
                cols.len()
            )
        })?;
        let lower = Lower::new(&offsets, &cols, ticker)?;
        let point_basis = PointBasis::new(grid, &points, basis, ticker)?;
        ticker.check()?;
        let mut system = System {
            grid,
            laplace: filled(cols.len(), 0.0, ticker)?,
            offsets,
            cols,
            lower,
            basis: point_basis,
            points,
        };
        for (i, s) in stencils(grid, ticker)?.into_iter().enumerate() {
            if i.is_multiple_of(CHECK_EVERY) {
                ticker.check()?;
            }
            for a in 0..s.len {
                for b in 0..s.len {
                    if s.nodes[a] <= s.nodes[b] {
                        let k = system.slot(s.nodes[a], s.nodes[b]);
                        system.laplace[k] += s.weight * s.coeffs[a] * s.coeffs[b];
                    }
                }
            }
        }
        Ok(system)
    }

    /// Index of block `(row, col)`, `row ≤ col`, in the upper pattern. Every pair of nodes
    /// sharing a stencil or a point's support is in it by construction.
    fn slot(&self, row: u32, col: u32) -> usize {
        let lo = self.offsets[row as usize];
        let row_cols = &self.cols[lo..self.offsets[row as usize + 1]];
        lo + row_cols
            .binary_search(&col)
            .expect("interacting nodes lie within the pattern's reach")
    }

    /// The constraint points.
    pub(crate) fn points(&self) -> &[Point3<f64>] {
        &self.points
    }

    /// The constraint points, taking them out of the system (which is then dropped).
    pub(crate) fn into_points(self) -> Vec<Point3<f64>> {
        self.points
    }

    /// The deformed position of constraint point `c` under displacements `d`.
    pub(crate) fn deformed(&self, c: usize, d: &[Vector3<f64>]) -> Point3<f64> {
        self.points[c] + self.basis.interpolate(c, d)
    }

    /// Minimises the energy for constraint targets `targets[c]` with quadrics `quadrics[c]`
    /// (one per constraint point, symmetric; a zero quadric disables the point) and
    /// regulariser weight `lambda`; `d` holds the starting guess and receives the solution.
    /// CG stops at `|r| ≤ tolerance·|b|`, after `max_iterations`, or as soon as `ticker` is
    /// cancelled (also during assembly: then `d` is left as it was).
    pub(crate) fn solve(
        &self,
        targets: &[Point3<f64>],
        quadrics: &[Matrix3<f64>],
        lambda: f64,
        (tolerance, max_iterations): (f64, usize),
        d: &mut [Vector3<f64>],
        ticker: &Ticker,
    ) -> CgReport {
        let cancelled = CgReport {
            iterations: 0,
            relative_residual: f64::INFINITY,
        };
        let Some(normal) = self.assemble(targets, quadrics, lambda, ticker) else {
            return cancelled;
        };
        cg(
            |x, y| self.multiply(&normal.blocks, x, y, ticker),
            &normal.precond,
            &normal.rhs,
            d,
            (tolerance, max_iterations),
            ticker,
        )
    }

    /// The normal equations (see [`System::solve`]); `None` once `ticker` is cancelled.
    fn assemble(
        &self,
        targets: &[Point3<f64>],
        quadrics: &[Matrix3<f64>],
        lambda: f64,
        ticker: &Ticker,
    ) -> Option<Normal> {
        let n = self.grid.len();
        let mut blocks = filled(self.cols.len(), SymBlock::default(), ticker).ok()?;
        let mut rhs = filled(n, Vector3::zeros(), ticker).ok()?;
        let mut total_weight = 0.0;
        for (c, (m, (x, y))) in quadrics
            .iter()
            .zip(self.points.iter().zip(targets))
            .enumerate()
        {
            if c.is_multiple_of(CHECK_EVERY) && ticker.is_cancelled() {
                return None;
            }
            if *m == Matrix3::zeros() {
                continue;
            }
            total_weight += m.trace();
            let mr = m * (y - x);
            let (nodes, weights) = self.basis.get(c);
            for (i, (&a, &wa)) in nodes.iter().zip(weights).enumerate() {
                rhs[a as usize] += mr * wa;
                // The support's nodes ascend, and so does row `a`: one forward scan finds
                // the slots of its blocks `(a, b)`, `b ≥ a`.
                let (mut k, end) = (self.offsets[a as usize], self.offsets[a as usize + 1]);
                for (&b, &wb) in nodes[i..].iter().zip(&weights[i..]) {
                    k += self.cols[k..end]
                        .iter()
                        .position(|&col| col == b)
                        .expect("interacting nodes lie within the pattern's reach");
                    blocks[k].add_scaled(m, wa * wb);
                }
            }
        }
        let w = lambda * total_weight / n.max(1) as f64;
        // In pieces with a cancellation check: a large domain's Wendland pattern has tens of
        // millions of blocks.
        for (blocks, laplace) in blocks
            .chunks_mut(BLOCK_CHUNK)
            .zip(self.laplace.chunks(BLOCK_CHUNK))
        {
            if ticker.is_cancelled() {
                return None;
            }
            for (block, &l) in blocks.iter_mut().zip(laplace) {
                if l != 0.0 {
                    block.add_diagonal(w * l);
                }
            }
        }
        // Row `r`'s diagonal block is its first (scattered over the whole block array,
        // hence again in pieces).
        let mut trace_sum = 0.0;
        for (r, &k) in self.offsets[..n].iter().enumerate() {
            if r.is_multiple_of(BLOCK_CHUNK) && ticker.is_cancelled() {
                return None;
            }
            trace_sum += blocks[k].trace();
        }
        let mean_diag = trace_sum / (3 * n.max(1)) as f64;
        let ridge = RIDGE * mean_diag.max(f64::MIN_POSITIVE);
        let mut precond = Vec::with_capacity(n);
        for (r, &k) in self.offsets[..n].iter().enumerate() {
            if r.is_multiple_of(BLOCK_CHUNK) && ticker.is_cancelled() {
                return None;
            }
            blocks[k].add_diagonal(ridge);
            let m = blocks[k].to_matrix();
            precond.push(
                m.try_inverse()
                    .unwrap_or_else(|| Matrix3::identity() / m.trace().max(ridge)),
            );
        }
        Some(Normal {
            blocks,
            rhs,
            precond,
        })
    }

    /// `y = A x`, rows in parallel (row `r` sums its lower blocks, as the transposes of the
    /// stored `(c, r)`, then its upper ones: by ascending column, as a full row would);
    /// once `ticker` is cancelled the remaining chunks are skipped (the caller's
    /// cancellation check discards `y`), since one product over a large domain in the
    /// Wendland basis takes seconds.
    fn multiply(
        &self,
        blocks: &[SymBlock],
        x: &[Vector3<f64>],
        y: &mut [Vector3<f64>],
        ticker: &Ticker,
    ) {
        y.par_chunks_mut(ROW_CHUNK)
            .enumerate()
            .for_each(|(chunk, out)| {
                if ticker.is_cancelled() {
                    return;
                }
                for (i, yi) in out.iter_mut().enumerate() {
                    let r = chunk * ROW_CHUNK + i;
                    let upper = self.offsets[r]..self.offsets[r + 1];
                    *yi = self
                        .lower
                        .row(r)
                        .iter()
                        .map(|&(c, k)| blocks[k as usize].mul(&x[c as usize]))
                        .chain(
                            self.cols[upper.clone()]
                                .iter()
                                .zip(&blocks[upper])
                                .map(|(&c, m)| m.mul(&x[c as usize])),
                        )
                        .sum();
                }
            });
    }
}

/// The strict lower triangle of a symmetric block pattern stored by its upper one, as
/// references into it: row `r`'s columns `c < r`, ascending, each with the slot of block
/// `(c, r)`.
struct Lower {
    offsets: Vec<usize>,
    entries: Vec<(u32, u32)>,
}

impl Lower {
    /// The lower triangle of the upper pattern `(offsets, cols)` (every row starting with
    /// its diagonal, every slot fitting in 32 bits); `Err(Cancelled)` soon after `ticker`
    /// is cancelled.
    fn new(offsets: &[usize], cols: &[u32], ticker: &Ticker) -> Result<Self> {
        let n = offsets.len() - 1;
        let mut lower_offsets = vec![0; n + 1];
        for r in 0..n {
            for &c in &cols[offsets[r] + 1..offsets[r + 1]] {
                lower_offsets[c as usize + 1] += 1;
            }
        }
        for r in 0..n {
            lower_offsets[r + 1] += lower_offsets[r];
        }
        let mut next = lower_offsets.clone();
        let mut entries = filled(lower_offsets[n], (0, 0), ticker)?;
        for r in 0..n {
            if r.is_multiple_of(CHECK_EVERY) {
                ticker.check()?;
            }
            let row = offsets[r] + 1..offsets[r + 1];
            for (k, &c) in row.clone().zip(&cols[row]) {
                entries[next[c as usize]] = (r as u32, k as u32);
                next[c as usize] += 1;
            }
        }
        Ok(Lower {
            offsets: lower_offsets,
            entries,
        })
    }

    /// Row `r`: `(column, slot)` pairs.
    fn row(&self, r: usize) -> &[(u32, u32)] {
        &self.entries[self.offsets[r]..self.offsets[r + 1]]
    }
}

/// The normal equations of one solve: blocks on the upper pattern, right-hand side and
/// block-Jacobi preconditioner (inverse diagonal blocks).
struct Normal {
    blocks: Vec<SymBlock>,
    rhs: Vec<Vector3<f64>>,
    precond: Vec<Matrix3<f64>>,
}

/// Sequential dot product (fixed summation order).
fn dot(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

/// Preconditioned conjugate gradients for an SPD operator `apply`, block-diagonal
/// preconditioner `precond` (inverse diagonal blocks), right-hand side `b`, start and
/// result `x`.
fn cg(
    apply: impl Fn(&[Vector3<f64>], &mut [Vector3<f64>]),
    precond: &[Matrix3<f64>],
    b: &[Vector3<f64>],
    x: &mut [Vector3<f64>],
    (tolerance, max_iterations): (f64, usize),
    ticker: &Ticker,
) -> CgReport {
    let n = b.len();
    let b_norm = dot(b, b).sqrt();
    if b_norm == 0.0 {
        x.iter_mut().for_each(|v| *v = Vector3::zeros());
        return CgReport {
            iterations: 0,
            relative_residual: 0.0,
        };
    }
    let mut ap = vec![Vector3::zeros(); n];
    apply(x, &mut ap);
    let mut r: Vec<Vector3<f64>> = b.iter().zip(&ap).map(|(b, a)| b - a).collect();
    let mut z: Vec<Vector3<f64>> = precond.iter().zip(&r).map(|(m, r)| m * r).collect();
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut iterations = 0;
    let mut rel = dot(&r, &r).sqrt() / b_norm;
    while rel > tolerance && iterations < max_iterations && !ticker.is_cancelled() {
        apply(&p, &mut ap);
        let pap = dot(&p, &ap);
        if pap <= 0.0 || !pap.is_finite() {
            break;
        }
        let alpha = rz / pap;
        for i in 0..n {
            x[i] += p[i] * alpha;
            r[i] -= ap[i] * alpha;
            z[i] = precond[i] * r[i];
        }
        let rz_next = dot(&r, &z);
        let beta = rz_next / rz;
        rz = rz_next;
        for i in 0..n {
            p[i] = z[i] + p[i] * beta;
        }
        iterations += 1;
        rel = dot(&r, &r).sqrt() / b_norm;
    }
    CgReport {
        iterations,
        relative_residual: rel,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Points on a wavy sheet over [0, 1]², seeded.
    fn sheet(n: usize, seed: u64) -> Vec<Point3<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let (x, y): (f64, f64) = (rng.random(), rng.random());
                Point3::new(x, y, 0.05 * (3.0 * x).sin())
            })
            .collect()
    }

    fn affine(p: &Point3<f64>) -> Point3<f64> {
        let a = Matrix3::new(1.1, 0.2, -0.1, -0.15, 0.9, 0.05, 0.3, 0.1, 1.2);
        Point3::from(a * p.coords + Vector3::new(0.3, -0.2, 0.1))
    }

    #[test]
    fn thin_plate_energy_vanishes_for_affine_maps_only() {
        let grid = SparseGrid::new(&sheet(400, 1), 0.1, &Ticker::default()).unwrap();
        let system = System::new(&grid, Basis::Trilinear, Vec::new(), &Ticker::default()).unwrap();
        // dᵀ L d over the upper pattern: off-diagonal blocks count twice.
        let energy = |d: &[Vector3<f64>]| -> f64 {
            (0..grid.len())
                .map(|r| {
                    let range = system.offsets[r]..system.offsets[r + 1];
                    system.cols[range.clone()]
                        .iter()
                        .zip(&system.laplace[range])
                        .map(|(&c, &l)| {
                            let twice = if c as usize == r { 1.0 } else { 2.0 };
                            twice * l * d[r].dot(&d[c as usize])
                        })
                        .sum::<f64>()
                })
                .sum()
        };
        let nodes: Vec<Point3<f64>> = (0..grid.len() as u32).map(|n| grid.position(n)).collect();
        let d_affine: Vec<Vector3<f64>> = nodes.iter().map(|p| affine(p) - p).collect();
        let d_bend: Vec<Vector3<f64>> = nodes
            .iter()
            .map(|p| Vector3::new(0.0, 0.0, p.x * p.x))
            .collect();
        let scale: f64 = d_affine.iter().map(|d| d.norm_squared()).sum();
        // An affine field has zero second differences: only rounding (relative 1e-12).
        assert!(
            energy(&d_affine).abs() <= 1e-12 * scale,
            "{}",
            energy(&d_affine)
        );
        // A bend z += x² has ∂²z/∂x² = 2: every x stencil gives (2h²)², so the energy is
        // positive and at least that times the number of x stencils along full rows.
        assert!(energy(&d_bend) > 1e-3 * 4.0 * 0.1f64.powi(4));
    }

    /// Solves for constraints `x → g(x)` at `points` (identity quadrics) and returns the
    /// largest error of the solution at `probe` points.
    fn reproduce(basis: Basis, g: impl Fn(&Point3<f64>) -> Point3<f64>, lambda: f64) -> f64 {
        let points = sheet(3000, 2);
        let grid = SparseGrid::new(&points, 0.1, &Ticker::default()).unwrap();
        let targets: Vec<Point3<f64>> = points.iter().map(&g).collect();
        let quadrics = vec![Matrix3::identity(); points.len()];
        let system = System::new(&grid, basis, points, &Ticker::default()).unwrap();
        let mut d = vec![Vector3::zeros(); grid.len()];
        let report = system.solve(
            &targets,
            &quadrics,
            lambda,
            (1e-10, 5000),
            &mut d,
            &Ticker::default(),
        );
        assert!(report.relative_residual <= 1e-10, "{report:?}");
        let f = super::super::Deformation::new(grid, d, basis);
        sheet(200, 3)
            .iter()
            .map(|p| (f.evaluate(p) - g(p)).norm())
            .fold(0.0, f64::max)
    }

    #[test]
    fn affine_maps_are_reproduced_exactly_by_both_bases() {
        // Both bases reproduce affine fields (trilinear interpolation, linear-precision
        // MLS) and the regulariser does not penalise them, so only CG's tolerance (1e-10
        // relative) remains.
        for basis in [Basis::Trilinear, Basis::Wendland] {
            let err = reproduce(basis, affine, 1.0);
            assert!(err <= 1e-6, "{basis:?}: {err}");
        }
    }

    #[test]
    fn a_smooth_bend_is_reproduced_by_both_bases() {
        // Bend the sheet around the y axis with radius 2: displacements up to 0.25. The
        // second differences of a circle of radius 2 at h = 0.1 are tiny, so a weak
        // regulariser (λ = 0.01) barely fights the constraints; the error left is the
        // bases' interpolation error, O(h²) for both (h²/8 · curvature ≈ 6e-4): below 0.4%
        // of the largest displacement.
        let bend = |p: &Point3<f64>| {
            let r = 2.0;
            let a = p.x / r;
            Point3::new((r - p.z) * a.sin(), p.y, r - (r - p.z) * a.cos())
        };
        for basis in [Basis::Trilinear, Basis::Wendland] {
            let err = reproduce(basis, bend, 0.01);
            assert!(err <= 1e-3, "{basis:?}: {err}");
        }
    }

    #[test]
    fn symmetric_blocks_multiply_as_full_ones_bit_for_bit() {
        // The symmetric storage must not change a single result: its product sums each row
        // in the order of nalgebra's `Matrix3 · Vector3`.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..1000 {
            let a = Matrix3::<f64>::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let m = a * a.transpose();
            let mut block = SymBlock::default();
            block.add_scaled(&m, 1.0);
            let x = Vector3::new(rng.random(), rng.random(), rng.random()) * 1e3;
            assert_eq!(block.to_matrix(), m);
            assert_eq!(block.mul(&x), m * x);
            assert_eq!(block.trace(), m.trace());
        }
    }

    #[test]
    fn the_lower_triangle_mirrors_the_upper_one() {
        let grid = SparseGrid::new(&sheet(300, 6), 0.1, &Ticker::default()).unwrap();
        let system = System::new(&grid, Basis::Wendland, Vec::new(), &Ticker::default()).unwrap();
        let mut upper = Vec::new();
        let mut lower = Vec::new();
        for r in 0..grid.len() {
            let range = system.offsets[r]..system.offsets[r + 1];
            assert_eq!(
                system.cols[range.start] as usize, r,
                "row {r} starts at its diagonal"
            );
            upper.extend(
                range
                    .clone()
                    .skip(1)
                    .map(|k| (system.cols[k], r as u32, k as u32)),
            );
            let row = system.lower.row(r);
            assert!(row.windows(2).all(|w| w[0].0 < w[1].0));
            lower.extend(row.iter().map(|&(c, k)| (r as u32, c, k)));
        }
        lower.sort_unstable();
        upper.sort_unstable();
        assert!(!lower.is_empty());
        assert_eq!(lower, upper);
    }

    #[test]
    fn conjugate_gradients_match_a_dense_solve() {
        // A random SPD block system of 20 nodes, solved densely by Cholesky as the oracle.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let n = 20;
        let m = nalgebra::DMatrix::<f64>::from_fn(3 * n, 3 * n, |_, _| rng.random_range(-1.0..1.0));
        let a = &m * m.transpose() + nalgebra::DMatrix::identity(3 * n, 3 * n);
        let b: Vec<Vector3<f64>> = (0..n)
            .map(|_| Vector3::new(rng.random(), rng.random(), rng.random()))
            .collect();
        let flat =
            nalgebra::DVector::from_iterator(3 * n, b.iter().flat_map(|v| v.iter().copied()));
        let exact = a.clone().cholesky().unwrap().solve(&flat);
        let apply = |x: &[Vector3<f64>], y: &mut [Vector3<f64>]| {
            let xv =
                nalgebra::DVector::from_iterator(3 * n, x.iter().flat_map(|v| v.iter().copied()));
            let yv = &a * xv;
            for (i, yi) in y.iter_mut().enumerate() {
                *yi = Vector3::new(yv[3 * i], yv[3 * i + 1], yv[3 * i + 2]);
            }
        };
        let precond: Vec<Matrix3<f64>> = (0..n)
            .map(|i| {
                a.fixed_view::<3, 3>(3 * i, 3 * i)
                    .into_owned()
                    .try_inverse()
                    .unwrap()
            })
            .collect();
        let mut x = vec![Vector3::zeros(); n];
        let report = cg(
            apply,
            &precond,
            &b,
            &mut x,
            (1e-12, 1000),
            &Ticker::default(),
        );
        assert!(report.relative_residual <= 1e-12);
        for i in 0..n {
            for c in 0..3 {
                assert!((x[i][c] - exact[3 * i + c]).abs() <= 1e-9);
            }
        }
    }
}
