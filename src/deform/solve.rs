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
//! The normal equations `A d = b`, `A = Σ_c Φ_cᵀ M_c Φ_c + w L ⊗ I₃ + δ I` (`δ` a 10⁻⁹
//! relative ridge that makes `A` positive definite on grid parts no constraint reaches), are
//! solved by conjugate gradients with a block-Jacobi preconditioner, warm-started from the
//! previous solution, without storing `A`: a product `A x` interpolates `x` at every
//! constraint point (`Φ_c x`, by the points' basis weights), applies the point's quadric, and
//! gathers the results at every node (by the same weights, transposed), plus `w L x` on the
//! regulariser's own small pattern (node pairs sharing a stencil). The constraint term's
//! node–node blocks would be far more: a Wendland support holds ~14 nodes, so 4M constraint
//! points on 867k nodes couple 35M node pairs (1.7 GB of symmetric blocks, assembled anew
//! for every solve), against 57M point weights stored once. Every parallel loop writes
//! its own outputs in a fixed order and every reduction is sequential, so the result does
//! not depend on the thread count.

use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;

use super::grid::{offsets_within, Basis, SparseGrid, MAX_SUPPORT};
use crate::error::{ensure_geometry, Result};
use crate::progress::Ticker;

/// Relative ridge added to the diagonal (see the module docs).
const RIDGE: f64 = 1e-9;
/// Points or nodes per parallel task of the matrix–vector product (each task checks for a
/// cancel first).
const CHUNK: usize = 1024;
/// Elements written between two cancellation checks when a large array is filled.
const FILL_CHUNK: usize = 1 << 16;
/// Grid nodes or constraint points processed between two cancellation checks (well under a
/// millisecond: a Wendland point's weights take about a microsecond).
const CHECK_EVERY: usize = 1 << 8;
/// Bits of a basis entry's slot within its point's support in a packed transposed entry
/// (`point << SLOT_BITS | slot`): a support has at most `MAX_SUPPORT` = 2⁶ nodes.
const SLOT_BITS: u32 = 6;
/// Constraint points at most: a packed transposed entry must fit in 32 bits.
const MAX_POINTS: usize = 1 << (32 - SLOT_BITS);

/// A symmetric 3×3 matrix, its upper triangle `[xx, xy, xz, yy, yz, zz]`: a constraint's
/// quadric, a diagonal block of the normal equations or its inverse.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Sym3([f64; 6]);

impl Sym3 {
    /// The zero matrix (a disabled constraint).
    pub(crate) const ZERO: Sym3 = Sym3([0.0; 6]);

    /// `s·I₃`.
    pub(crate) fn scaled_identity(s: f64) -> Self {
        Sym3([s, 0.0, 0.0, s, 0.0, s])
    }

    /// `n nᵀ` (a point-to-plane quadric for a unit normal `n`).
    pub(crate) fn outer(n: &Vector3<f64>) -> Self {
        Sym3([
            n.x * n.x,
            n.x * n.y,
            n.x * n.z,
            n.y * n.y,
            n.y * n.z,
            n.z * n.z,
        ])
    }

    /// The upper triangle of `m` (which should be symmetric).
    fn from_upper(m: &Matrix3<f64>) -> Self {
        Sym3([
            m[(0, 0)],
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 1)],
            m[(1, 2)],
            m[(2, 2)],
        ])
    }

    fn to_matrix(self) -> Matrix3<f64> {
        let [xx, xy, xz, yy, yz, zz] = self.0;
        Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
    }

    fn is_zero(&self) -> bool {
        *self == Sym3::ZERO
    }

    fn trace(&self) -> f64 {
        self.0[0] + self.0[3] + self.0[5]
    }

    /// `self += m·s`.
    fn add_scaled(&mut self, m: &Sym3, s: f64) {
        self.0.iter_mut().zip(&m.0).for_each(|(a, b)| *a += b * s);
    }

    /// `self · x`.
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
/// take hundreds of megabytes, and first touching that memory takes a while.
fn filled<T: Clone>(len: usize, value: T, ticker: &Ticker) -> Result<Vec<T>> {
    let mut out = Vec::with_capacity(len);
    while out.len() < len {
        ticker.check()?;
        let k = (len - out.len()).min(FILL_CHUNK);
        out.extend(std::iter::repeat_n(value.clone(), k));
    }
    Ok(out)
}

/// The basis weights of a fixed list of points, in compressed rows, and the same weights
/// transposed (by node). Weights are stored in single precision (the system's products
/// accumulate in double): rounding them moves the solution by about 10⁻⁷ of its
/// displacements, far below the conjugate-gradient tolerance, and the final deformation
/// evaluates its basis in double anyway.
struct PointBasis {
    /// Point `c`'s entries are `offsets[c]..offsets[c + 1]`.
    offsets: Vec<u32>,
    nodes: Vec<u32>,
    weights: Vec<f32>,
    /// Node `n`'s entries are `node_entries[node_offsets[n]..node_offsets[n + 1]]`, by
    /// ascending point, each `c << SLOT_BITS | j` for the `j`-th entry of point `c`.
    node_offsets: Vec<u32>,
    node_entries: Vec<u32>,
}

impl PointBasis {
    /// The basis weights at `points` (fewer than [`MAX_POINTS`]); `Err(Cancelled)` soon
    /// after `ticker` is cancelled.
    fn new(
        grid: &SparseGrid,
        points: impl ExactSizeIterator<Item = Point3<f64>>,
        basis: Basis,
        ticker: &Ticker,
    ) -> Result<Self> {
        let len = points.len();
        debug_assert!(len < MAX_POINTS && MAX_SUPPORT <= 1 << SLOT_BITS);
        let mut offsets = Vec::with_capacity(len + 1);
        let (mut nodes, mut weights) = (Vec::new(), Vec::new());
        offsets.push(0);
        let mut counts = filled(grid.len() + 1, 0u32, ticker)?;
        for (i, p) in points.enumerate() {
            if i.is_multiple_of(CHECK_EVERY) {
                ticker.check()?;
            }
            let w = grid.weights(&p, basis);
            debug_assert!(w.as_slice().windows(2).all(|p| p[0].0 < p[1].0));
            for &(n, wt) in w.as_slice() {
                nodes.push(n);
                weights.push(wt as f32);
                counts[n as usize + 1] += 1;
            }
            // Fewer than 2²⁶ points of at most 2⁶ entries: below 2³².
            offsets.push(nodes.len() as u32);
        }
        for n in 0..grid.len() {
            counts[n + 1] += counts[n];
        }
        let node_offsets = counts;
        let mut next = node_offsets.clone();
        let mut node_entries = filled(nodes.len(), 0u32, ticker)?;
        for c in 0..len {
            if c.is_multiple_of(CHECK_EVERY) {
                ticker.check()?;
            }
            let range = offsets[c] as usize..offsets[c + 1] as usize;
            for (j, &n) in nodes[range].iter().enumerate() {
                let slot = &mut next[n as usize];
                node_entries[*slot as usize] = ((c as u32) << SLOT_BITS) | j as u32;
                *slot += 1;
            }
        }
        Ok(PointBasis {
            offsets,
            nodes,
            weights,
            node_offsets,
            node_entries,
        })
    }

    /// Point `c`'s nodes (ascending) and their weights.
    fn get(&self, c: usize) -> (&[u32], &[f32]) {
        let range = self.offsets[c] as usize..self.offsets[c + 1] as usize;
        (&self.nodes[range.clone()], &self.weights[range])
    }

    /// Number of points.
    fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// `Σₙ φₙ(x_c) dₙ`.
    fn interpolate(&self, c: usize, d: &[Vector3<f64>]) -> Vector3<f64> {
        let (nodes, weights) = self.get(c);
        nodes
            .iter()
            .zip(weights)
            .map(|(&n, &w)| d[n as usize] * f64::from(w))
            .sum()
    }

    /// Node `n`'s `(point, weight)` pairs, by ascending point.
    fn at_node(&self, n: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let range = self.node_offsets[n] as usize..self.node_offsets[n + 1] as usize;
        self.node_entries[range].iter().map(|&e| {
            let c = (e >> SLOT_BITS) as usize;
            let j = (e & ((1 << SLOT_BITS) - 1)) as usize;
            (c, f64::from(self.weights[self.offsets[c] as usize + j]))
        })
    }

    /// `out_n = Σ_c φₙ(x_c) u_c` for per-point values `u`, nodes in parallel; once `ticker`
    /// is cancelled the remaining chunks are skipped (the caller's check discards `out`).
    fn gather(&self, u: &[Vector3<f64>], out: &mut [Vector3<f64>], ticker: &Ticker) {
        par_update(out, ticker, |n, o| {
            *o = self.at_node(n).map(|(c, w)| u[c] * w).sum();
        });
    }
}

/// A finite-difference stencil: up to four nodes with integer coefficients, and a
/// multiplicity.
struct Stencil {
    nodes: [u32; 4],
    coeffs: [i8; 4],
    len: usize,
    weight: i8,
}

/// Calls `f` on every second-difference stencil of the grid (see the module docs), node by
/// node; `Err(Cancelled)` soon after `ticker` is cancelled.
fn for_each_stencil(grid: &SparseGrid, ticker: &Ticker, mut f: impl FnMut(&Stencil)) -> Result<()> {
    let axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]];
    let add =
        |c: [i64; 3], o: [i64; 3], s: i64| [c[0] + s * o[0], c[1] + s * o[1], c[2] + s * o[2]];
    for n in 0..grid.len() as u32 {
        if (n as usize).is_multiple_of(CHECK_EVERY) {
            ticker.check()?;
        }
        let c = grid.coords(n);
        for e in axes {
            if let (Some(a), Some(b)) = (grid.find(add(c, e, -1)), grid.find(add(c, e, 1))) {
                f(&Stencil {
                    nodes: [a, n, b, 0],
                    coeffs: [1, -2, 1, 0],
                    len: 3,
                    weight: 1,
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
                f(&Stencil {
                    nodes: [n, a, b, d],
                    coeffs: [1, -1, -1, 1],
                    len: 4,
                    weight: 2,
                });
            }
        }
    }
    Ok(())
}

/// The thin-plate regulariser `L = Σ_s weight_s a_s a_sᵀ` of a grid (scalar: `L ⊗ I₃` in the
/// system), in compressed full rows over the node pairs that can share a stencil (offsets
/// `±eᵢ`, `±2eᵢ`, `±eᵢ ± eⱼ` and the node itself). Its entries are small integers: a node
/// lies in at most 3 axis stencils as centre (4 each), 6 as an end (1 each) and 12 mixed
/// ones (2 each), so `|L_ab| ≤ √(L_aa L_bb) ≤ 42`; all the terms of one pair share a sign (−2
/// per axis stencil and per face of an edge, +1 across an axis stencil, +2 across a face
/// diagonal), so no partial sum exceeds the final value: they fit in an `i8` (8 times fewer
/// bytes than doubles).
pub(crate) struct Regulariser {
    offsets: Vec<u32>,
    cols: Vec<u32>,
    values: Vec<i8>,
}

impl Regulariser {
    /// The regulariser of `grid`; `Err(Cancelled)` soon after `ticker` is cancelled,
    /// `InvalidGeometry` when its pattern would exceed 2³² entries.
    pub(crate) fn new(grid: &SparseGrid, ticker: &Ticker) -> Result<Self> {
        let candidates: Vec<[i64; 3]> = offsets_within(4)
            .into_iter()
            .filter(|o| o.iter().filter(|&&x| x != 0).count() <= 2)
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
            ensure_geometry(u32::try_from(cols.len()).is_ok(), || {
                "the deformation grid has too many nodes; increase the grid spacing".into()
            })?;
            offsets.push(cols.len() as u32);
        }
        let mut values = filled(cols.len(), 0i8, ticker)?;
        for_each_stencil(grid, ticker, |s| {
            for a in 0..s.len {
                let row = offsets[s.nodes[a] as usize] as usize
                    ..offsets[s.nodes[a] as usize + 1] as usize;
                for b in 0..s.len {
                    let k = row.start
                        + cols[row.clone()]
                            .binary_search(&s.nodes[b])
                            .expect("nodes of one stencil lie within the pattern's reach");
                    values[k] += s.weight * s.coeffs[a] * s.coeffs[b];
                }
            }
        })?;
        Ok(Regulariser {
            offsets,
            cols,
            values,
        })
    }

    /// Row `r`: `(column, value)` pairs by ascending column.
    fn row(&self, r: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let range = self.offsets[r] as usize..self.offsets[r + 1] as usize;
        self.cols[range.clone()]
            .iter()
            .zip(&self.values[range])
            .map(|(&c, &v)| (c as usize, f64::from(v)))
    }

    /// `L_rr`.
    fn diagonal(&self, r: usize) -> f64 {
        self.row(r).find(|&(c, _)| c == r).map_or(0.0, |(_, v)| v)
    }
}

/// The fixed part of the system of one grid, basis and constraint-point list: the
/// regulariser and the points' basis weights.
pub(crate) struct System<'g> {
    grid: &'g SparseGrid,
    regulariser: &'g Regulariser,
    basis: PointBasis,
}

/// The constraints of one solve, one per constraint point `c` of its [`System`], computed
/// on demand (a large alignment has millions of points: storing a target and a quadric for
/// each would take 72 bytes per point).
pub(crate) trait Constraints: Sync {
    /// The quadric `M_c` (symmetric positive semi-definite; zero disables the point).
    fn quadric(&self, c: usize) -> Sym3;
    /// The pull `y_c − x_c` from the point's source position to its target (only used
    /// where the quadric is non-zero).
    fn pull(&self, c: usize) -> Vector3<f64>;
}

/// Outcome of one conjugate-gradient solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CgReport {
    /// Iterations run.
    pub iterations: usize,
    /// Final `|r| / |b|`.
    pub relative_residual: f64,
}

/// The report of a solve cancelled before its first iteration.
const CANCELLED: CgReport = CgReport {
    iterations: 0,
    relative_residual: f64::INFINITY,
};

/// The per-solve parts of the normal equations (see [`System::solve`]).
struct Normal {
    /// Regulariser weight `w`.
    weight: f64,
    /// Ridge `δ`.
    ridge: f64,
    rhs: Vec<Vector3<f64>>,
    /// Block-Jacobi preconditioner: the inverse diagonal blocks.
    precond: Vec<Sym3>,
}

impl<'g> System<'g> {
    /// The system for the constraint points `points` (fixed source positions) on `grid`,
    /// with `grid`'s `regulariser`; `Err(Cancelled)` soon after `ticker` is cancelled,
    /// `InvalidGeometry` for 2²⁶ points or more.
    pub(crate) fn new(
        grid: &'g SparseGrid,
        regulariser: &'g Regulariser,
        basis: Basis,
        points: impl ExactSizeIterator<Item = Point3<f64>>,
        ticker: &Ticker,
    ) -> Result<Self> {
        ensure_geometry(points.len() < MAX_POINTS, || {
            format!(
                "the deformation has {} constraint points (fewer than 2^{} are supported)",
                points.len(),
                32 - SLOT_BITS
            )
        })?;
        let basis = PointBasis::new(grid, points, basis, ticker)?;
        Ok(System {
            grid,
            regulariser,
            basis,
        })
    }

    /// The displacement `Σₙ φₙ(x_c) dₙ` of constraint point `c` under nodal displacements
    /// `d`.
    pub(crate) fn displacement(&self, c: usize, d: &[Vector3<f64>]) -> Vector3<f64> {
        self.basis.interpolate(c, d)
    }

    /// Minimises the energy for `constraints` (one per constraint point) and regulariser
    /// weight `lambda`; `d` holds the starting guess and receives the solution. CG stops at
    /// `|r| ≤ tolerance·|b|`, after `max_iterations`, or as soon as `ticker` is cancelled
    /// (also while setting up: then `d` is left as it was).
    pub(crate) fn solve(
        &self,
        constraints: &impl Constraints,
        lambda: f64,
        (tolerance, max_iterations): (f64, usize),
        d: &mut [Vector3<f64>],
        ticker: &Ticker,
    ) -> CgReport {
        let Ok(mut per_point) = filled(self.basis.len(), Vector3::zeros(), ticker) else {
            return CANCELLED;
        };
        let Some(normal) = self.normal(constraints, lambda, &mut per_point, ticker) else {
            return CANCELLED;
        };
        cg(
            |x, y| self.multiply(constraints, &normal, x, y, &mut per_point, ticker),
            &normal.precond,
            &normal.rhs,
            d,
            (tolerance, max_iterations),
            ticker,
        )
    }

    /// The right-hand side `Σ_c Φ_cᵀ M_c (y_c − x_c)`, the regulariser weight, the ridge and
    /// the preconditioner; `per_point` is scratch space (one value per point). `None` once
    /// `ticker` is cancelled.
    fn normal(
        &self,
        constraints: &impl Constraints,
        lambda: f64,
        per_point: &mut [Vector3<f64>],
        ticker: &Ticker,
    ) -> Option<Normal> {
        let n = self.grid.len();
        let mut total_weight = 0.0;
        for c in 0..self.basis.len() {
            if c.is_multiple_of(FILL_CHUNK) && ticker.is_cancelled() {
                return None;
            }
            total_weight += constraints.quadric(c).trace();
        }
        let weight = lambda * total_weight / n.max(1) as f64;
        quadric_times(constraints, per_point, ticker, |c| constraints.pull(c));
        let mut rhs = filled(n, Vector3::zeros(), ticker).ok()?;
        self.basis.gather(per_point, &mut rhs, ticker);
        // The diagonal blocks `Σ_c φₙ(x_c)² M_c + w L_nn I₃`, nodes in parallel.
        let mut diagonal = filled(n, Sym3::ZERO, ticker).ok()?;
        par_update(&mut diagonal, ticker, |r, block| {
            *block = Sym3::scaled_identity(weight * self.regulariser.diagonal(r));
            for (c, w) in self.basis.at_node(r) {
                block.add_scaled(&constraints.quadric(c), w * w);
            }
        });
        if ticker.is_cancelled() {
            return None;
        }
        let mean_diag = diagonal.iter().map(Sym3::trace).sum::<f64>() / (3 * n.max(1)) as f64;
        let ridge = RIDGE * mean_diag.max(f64::MIN_POSITIVE);
        let mut precond = diagonal;
        for (r, block) in precond.iter_mut().enumerate() {
            if r.is_multiple_of(FILL_CHUNK) && ticker.is_cancelled() {
                return None;
            }
            let m = block.to_matrix() + Matrix3::identity() * ridge;
            *block = Sym3::from_upper(
                &m.try_inverse()
                    .unwrap_or_else(|| Matrix3::identity() / m.trace().max(ridge)),
            );
        }
        Some(Normal {
            weight,
            ridge,
            rhs,
            precond,
        })
    }

    /// `y = A x` (see the module docs): first `M_c Φ_c x` at every point (into
    /// `per_point`), then every node gathers its points' values and adds its regulariser
    /// row and ridge, each pass in parallel chunks; once `ticker` is cancelled the remaining
    /// chunks are skipped (the caller's cancellation check discards `y`).
    fn multiply(
        &self,
        constraints: &impl Constraints,
        normal: &Normal,
        x: &[Vector3<f64>],
        y: &mut [Vector3<f64>],
        per_point: &mut [Vector3<f64>],
        ticker: &Ticker,
    ) {
        quadric_times(constraints, per_point, ticker, |c| {
            self.basis.interpolate(c, x)
        });
        self.basis.gather(per_point, y, ticker);
        par_update(y, ticker, |r, yi| {
            let lx: Vector3<f64> = self.regulariser.row(r).map(|(c, l)| x[c] * l).sum();
            *yi += lx * normal.weight + x[r] * normal.ridge;
        });
    }
}

/// `update(i, &mut out[i])` for every `i`, in parallel chunks of [`CHUNK`]; once `ticker`
/// is cancelled the remaining chunks are skipped.
fn par_update<T: Send>(out: &mut [T], ticker: &Ticker, update: impl Fn(usize, &mut T) + Sync) {
    out.par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(chunk, out)| {
            if ticker.is_cancelled() {
                return;
            }
            for (i, value) in out.iter_mut().enumerate() {
                update(chunk * CHUNK + i, value);
            }
        });
}

/// `per_point[c] = M_c v(c)` for every constraint point `c` (zero where `M_c` is), in
/// parallel (see [`par_update`]).
fn quadric_times(
    constraints: &impl Constraints,
    per_point: &mut [Vector3<f64>],
    ticker: &Ticker,
    v: impl Fn(usize) -> Vector3<f64> + Sync,
) {
    par_update(per_point, ticker, |c, u| {
        let m = constraints.quadric(c);
        *u = if m.is_zero() {
            Vector3::zeros()
        } else {
            m.mul(&v(c))
        };
    });
}

/// Sequential dot product (fixed summation order).
fn dot(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x.dot(y)).sum()
}

/// Preconditioned conjugate gradients for an SPD operator `apply`, block-diagonal
/// preconditioner `precond` (inverse diagonal blocks), right-hand side `b`, start and
/// result `x`.
fn cg(
    mut apply: impl FnMut(&[Vector3<f64>], &mut [Vector3<f64>]),
    precond: &[Sym3],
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
    // Checks between the vectors: at 867k nodes each takes about 10 ms of work.
    let mut ap = vec![Vector3::zeros(); n];
    apply(x, &mut ap);
    if ticker.is_cancelled() {
        return CANCELLED;
    }
    let mut r: Vec<Vector3<f64>> = b.iter().zip(&ap).map(|(b, a)| b - a).collect();
    if ticker.is_cancelled() {
        return CANCELLED;
    }
    let mut z: Vec<Vector3<f64>> = precond.iter().zip(&r).map(|(m, r)| m.mul(r)).collect();
    if ticker.is_cancelled() {
        return CANCELLED;
    }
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
            z[i] = precond[i].mul(&r[i]);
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
    use nalgebra::{DMatrix, DVector};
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

    fn flat(v: &[Vector3<f64>]) -> DVector<f64> {
        DVector::from_iterator(3 * v.len(), v.iter().flat_map(|v| v.iter().copied()))
    }

    #[test]
    fn thin_plate_energy_vanishes_for_affine_maps_only() {
        let grid = SparseGrid::new(sheet(400, 1).into_iter(), 0.1, &Ticker::default()).unwrap();
        let l = Regulariser::new(&grid, &Ticker::default()).unwrap();
        // dᵀ L d over the full rows.
        let energy = |d: &[Vector3<f64>]| -> f64 {
            (0..grid.len())
                .map(|r| l.row(r).map(|(c, v)| v * d[r].dot(&d[c])).sum::<f64>())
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

    #[test]
    fn the_regulariser_sums_its_stencils() {
        // Oracle: L = Σ_s weight_s a_s a_sᵀ, dense, from the stencils themselves.
        let grid = SparseGrid::new(sheet(300, 7).into_iter(), 0.1, &Ticker::default()).unwrap();
        let l = Regulariser::new(&grid, &Ticker::default()).unwrap();
        let n = grid.len();
        let mut dense = DMatrix::<f64>::zeros(n, n);
        for_each_stencil(&grid, &Ticker::default(), |s| {
            for a in 0..s.len {
                for b in 0..s.len {
                    dense[(s.nodes[a] as usize, s.nodes[b] as usize)] +=
                        f64::from(s.weight * s.coeffs[a] * s.coeffs[b]);
                }
            }
        })
        .unwrap();
        let mut stored = DMatrix::<f64>::zeros(n, n);
        for r in 0..n {
            assert!(l.row(r).map(|(c, _)| c).is_sorted());
            for (c, v) in l.row(r) {
                stored[(r, c)] = v;
            }
            assert_eq!(l.diagonal(r), dense[(r, r)]);
        }
        // Integer sums: exact.
        assert_eq!(stored, dense);
        assert!(dense.amax() > 0.0);
    }

    /// Constraints stored per point.
    struct Stored {
        points: Vec<Point3<f64>>,
        targets: Vec<Point3<f64>>,
        quadrics: Vec<Sym3>,
    }

    impl Constraints for Stored {
        fn quadric(&self, c: usize) -> Sym3 {
            self.quadrics[c]
        }

        fn pull(&self, c: usize) -> Vector3<f64> {
            self.targets[c] - self.points[c]
        }
    }

    fn system<'a>(
        grid: &'a SparseGrid,
        l: &'a Regulariser,
        basis: Basis,
        points: &[Point3<f64>],
    ) -> System<'a> {
        System::new(grid, l, basis, points.iter().copied(), &Ticker::default()).unwrap()
    }

    /// A system on a small sheet with random quadrics (some zero, some point-to-plane, some
    /// full) and targets.
    fn random_system<'a>(
        grid: &'a SparseGrid,
        l: &'a Regulariser,
        basis: Basis,
    ) -> (System<'a>, Stored) {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let points = sheet(500, 9);
        let targets: Vec<Point3<f64>> = points
            .iter()
            .map(|p| p + Vector3::new(rng.random(), rng.random(), rng.random()) * 0.05)
            .collect();
        let quadrics: Vec<Sym3> = (0..points.len())
            .map(|k| match k % 3 {
                0 => Sym3::ZERO,
                1 => Sym3::outer(
                    &Vector3::new(rng.random_range(-1.0..1.0), 1.0, rng.random()).normalize(),
                ),
                _ => {
                    let a = Matrix3::<f64>::from_fn(|_, _| rng.random_range(-1.0..1.0));
                    Sym3::from_upper(&(a * a.transpose()))
                }
            })
            .collect();
        let system = system(grid, l, basis, &points);
        (
            system,
            Stored {
                points,
                targets,
                quadrics,
            },
        )
    }

    /// The normal equations assembled densely from the definition (the system's own
    /// weights, the regulariser's rows).
    fn dense_normal(
        system: &System,
        constraints: &Stored,
        normal: &Normal,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let n = system.grid.len();
        let mut a = DMatrix::<f64>::identity(3 * n, 3 * n) * normal.ridge;
        let mut b = DVector::<f64>::zeros(3 * n);
        for (c, m) in constraints.quadrics.iter().enumerate() {
            let m = m.to_matrix();
            let (nodes, weights) = system.basis.get(c);
            let mr = m * constraints.pull(c);
            for (&i, &wi) in nodes.iter().zip(weights) {
                let i = i as usize;
                let mut bi = b.fixed_rows_mut::<3>(3 * i);
                bi += mr * f64::from(wi);
                for (&j, &wj) in nodes.iter().zip(weights) {
                    let mut block = a.fixed_view_mut::<3, 3>(3 * i, 3 * j as usize);
                    block += m * f64::from(wi) * f64::from(wj);
                }
            }
        }
        for r in 0..n {
            for (c, v) in system.regulariser.row(r) {
                let mut block = a.fixed_view_mut::<3, 3>(3 * r, 3 * c);
                block += Matrix3::identity() * v * normal.weight;
            }
        }
        (a, b)
    }

    #[test]
    fn the_matrix_free_product_matches_the_assembled_matrix() {
        for basis in [Basis::Trilinear, Basis::Wendland] {
            let grid = SparseGrid::new(sheet(500, 9).into_iter(), 0.1, &Ticker::default()).unwrap();
            let l = Regulariser::new(&grid, &Ticker::default()).unwrap();
            let (system, constraints) = random_system(&grid, &l, basis);
            let ticker = Ticker::default();
            let mut per_point = vec![Vector3::zeros(); system.basis.len()];
            let normal = system
                .normal(&constraints, 0.7, &mut per_point, &ticker)
                .unwrap();
            let (a, b) = dense_normal(&system, &constraints, &normal);
            let n = grid.len();
            let mut rng = ChaCha8Rng::seed_from_u64(10);
            let x: Vec<Vector3<f64>> = (0..n)
                .map(|_| Vector3::new(rng.random(), rng.random(), rng.random()))
                .collect();
            let mut y = vec![Vector3::zeros(); n];
            system.multiply(&constraints, &normal, &x, &mut y, &mut per_point, &ticker);
            // Only the summation order differs: relative 1e-12 of the largest entries.
            let expected = &a * flat(&x);
            let tolerance = 1e-12 * expected.amax();
            assert!(
                (flat(&y) - expected).amax() <= tolerance,
                "{basis:?} product"
            );
            assert!(
                (flat(&normal.rhs) - &b).amax() <= 1e-12 * b.amax(),
                "{basis:?} rhs"
            );
            // The preconditioner inverts A's diagonal blocks.
            for r in 0..n {
                let block = a.fixed_view::<3, 3>(3 * r, 3 * r).into_owned();
                let e = (normal.precond[r].to_matrix() * block - Matrix3::identity()).amax();
                assert!(e <= 1e-9, "{basis:?} node {r}: {e}");
            }
        }
    }

    #[test]
    fn stored_weights_are_the_bases_rounded_to_single_precision() {
        let grid = SparseGrid::new(sheet(500, 9).into_iter(), 0.1, &Ticker::default()).unwrap();
        let l = Regulariser::new(&grid, &Ticker::default()).unwrap();
        for basis in [Basis::Trilinear, Basis::Wendland] {
            let (system, constraints) = random_system(&grid, &l, basis);
            let mut transposed = Vec::new();
            for (c, p) in constraints.points.iter().enumerate() {
                let exact = grid.weights(p, basis);
                let (nodes, weights) = system.basis.get(c);
                assert_eq!(nodes.len(), exact.as_slice().len());
                for ((&n, &w), &(m, v)) in nodes.iter().zip(weights).zip(exact.as_slice()) {
                    assert_eq!((n, w), (m, v as f32));
                    transposed.push((n, c));
                }
            }
            // The transposed entries list exactly the same (node, point) pairs, by point
            // within each node.
            let mut listed = Vec::new();
            for n in 0..grid.len() {
                let points: Vec<usize> = system.basis.at_node(n).map(|(c, _)| c).collect();
                assert!(points.is_sorted());
                listed.extend(points.into_iter().map(|c| (n as u32, c)));
            }
            transposed.sort_unstable();
            assert_eq!(listed, transposed);
        }
    }

    #[test]
    fn solutions_do_not_depend_on_the_thread_count() {
        let grid = SparseGrid::new(sheet(500, 9).into_iter(), 0.1, &Ticker::default()).unwrap();
        let l = Regulariser::new(&grid, &Ticker::default()).unwrap();
        let (system, constraints) = random_system(&grid, &l, Basis::Wendland);
        let solve = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut d = vec![Vector3::zeros(); grid.len()];
            pool.install(|| {
                system.solve(&constraints, 0.5, (1e-8, 500), &mut d, &Ticker::default())
            });
            d
        };
        let one = solve(1);
        assert!(one.iter().any(|v| v.norm() > 0.0));
        assert_eq!(one, solve(3));
    }

    /// Solves for constraints `x → g(x)` at `points` (identity quadrics) and returns the
    /// largest error of the solution at `probe` points.
    fn reproduce(basis: Basis, g: impl Fn(&Point3<f64>) -> Point3<f64>, lambda: f64) -> f64 {
        let points = sheet(3000, 2);
        let grid = SparseGrid::new(points.iter().copied(), 0.1, &Ticker::default()).unwrap();
        let l = Regulariser::new(&grid, &Ticker::default()).unwrap();
        let constraints = Stored {
            targets: points.iter().map(&g).collect(),
            quadrics: vec![Sym3::scaled_identity(1.0); points.len()],
            points,
        };
        let system = system(&grid, &l, basis, &constraints.points);
        let mut d = vec![Vector3::zeros(); grid.len()];
        let report = system.solve(
            &constraints,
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
        // relative) and the system's single-precision weights (which sum to 1 within
        // ~1e-7, times displacements below 1) remain.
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
    fn conjugate_gradients_match_a_dense_solve() {
        // A random SPD block system of 20 nodes, solved densely by Cholesky as the oracle.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let n = 20;
        let m = DMatrix::<f64>::from_fn(3 * n, 3 * n, |_, _| rng.random_range(-1.0..1.0));
        let a = &m * m.transpose() + DMatrix::identity(3 * n, 3 * n);
        let b: Vec<Vector3<f64>> = (0..n)
            .map(|_| Vector3::new(rng.random(), rng.random(), rng.random()))
            .collect();
        let exact = a.clone().cholesky().unwrap().solve(&flat(&b));
        let apply = |x: &[Vector3<f64>], y: &mut [Vector3<f64>]| {
            let yv = &a * flat(x);
            for (i, yi) in y.iter_mut().enumerate() {
                *yi = Vector3::new(yv[3 * i], yv[3 * i + 1], yv[3 * i + 2]);
            }
        };
        let precond: Vec<Sym3> = (0..n)
            .map(|i| {
                Sym3::from_upper(
                    &a.fixed_view::<3, 3>(3 * i, 3 * i)
                        .into_owned()
                        .try_inverse()
                        .unwrap(),
                )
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
