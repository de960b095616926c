//! The sparse regular grid the deformation lives on, its two bases, and the deformation
//! itself.
//!
//! Grid nodes sit at `origin + h·(i, j, k)`. The *active cells* are the cells holding at least
//! one of the points the grid is built from, plus one layer of neighbouring cells around
//! them (26-neighbourhood), so every point has all its basis functions and the field extends
//! a little into the surrounding volume (paper §6). The nodes are the corners of the active
//! cells, stored as sorted packed keys (z, then y, then x), so neighbouring nodes are close in
//! memory and every lookup is a binary search (deterministic, no hashing).

use std::fmt;
use std::sync::Arc;

use nalgebra::{Matrix4, Point3, Vector3, Vector4};

use crate::error::{ensure_geometry, Result};
use crate::progress::{Progress, Ticker};
use crate::spatial::{radix_sort_by_key, PointIndex};

/// Bits per axis of a packed node key.
const BITS: u32 = 21;
/// Largest node coordinate per axis.
const MAX_COORD: i64 = (1 << BITS) - 1;
/// Cells of padding between the points' bounding box and the grid origin (the extra layer
/// plus one, so every dilated cell and its corners have non-negative coordinates).
const PAD: f64 = 2.0;
/// Points or cells processed between two cancellation checks.
const CHECK_CELLS: usize = 1 << 16;
/// Support radius of the Wendland basis, in cells: the nodes within it of any point of an
/// active cell exist (the extra layer reaches one cell beyond every point's cell).
pub(crate) const WENDLAND_SUPPORT: f64 = 1.5;
/// Smallest accepted ratio of the extreme squared Cholesky pivots of the moving-least-squares
/// moment matrix (below it the linear correction falls back to normalised weights).
const MIN_CONDITION: f64 = 1e-6;
/// Largest radial distance, in support radii, at which a Wendland weight is kept: weights
/// below (10⁻⁹)⁴ = 10⁻³⁶ of the largest are dropped (they change no sum), so that two
/// nodes of one point's support lie less than 3 cells apart even after rounding, the reach
/// of the system's block pattern.
const WENDLAND_CUTOFF: f64 = 1.0 - 1e-9;
/// Most basis functions non-zero at one point (the 4×4×4 candidate nodes of the Wendland
/// basis).
pub(crate) const MAX_SUPPORT: usize = 64;

/// Which basis functions interpolate the nodal displacements.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Basis {
    /// Trilinear interpolation over the 8 corners of a point's cell (C⁰, cheap): used during
    /// the ICP iterations.
    Trilinear,
    /// Wendland C² radial functions `ψ(r) = (1 − r)⁴(4r + 1)` of radius 1.5 cells as the
    /// weights of a moving-least-squares fit with linear precision (smooth, and affine maps
    /// stay exact): used in the final pass.
    Wendland,
}

/// The basis functions non-zero at one point: `(node, weight)` by ascending node, weights
/// summing to 1.
#[derive(Clone)]
pub(crate) struct Weights {
    len: usize,
    items: [(u32, f64); MAX_SUPPORT],
}

impl Weights {
    fn new() -> Self {
        Weights {
            len: 0,
            items: [(0, 0.0); MAX_SUPPORT],
        }
    }

    fn push(&mut self, node: u32, w: f64) {
        self.items[self.len] = (node, w);
        self.len += 1;
    }

    /// The `(node, weight)` pairs.
    pub(crate) fn as_slice(&self) -> &[(u32, f64)] {
        &self.items[..self.len]
    }

    /// Turns the radial weights `w_n` at node offsets `rel[n]` (in cells, node minus point)
    /// into moving-least-squares shape functions of linear precision,
    /// `φ_n = w_n bₙᵀ M⁻¹ e₁` with `bₙ = (1, rel[n])` and `M = Σ w_n bₙ bₙᵀ`, which reproduce
    /// every affine function exactly. False (weights untouched) when `M` is singular or
    /// badly conditioned (nodes missing around the point).
    fn linear_correction(&mut self, rel: &[Vector3<f64>]) -> bool {
        let basis = |v: &Vector3<f64>| Vector4::new(1.0, v.x, v.y, v.z);
        let m: Matrix4<f64> = self
            .as_slice()
            .iter()
            .zip(rel)
            .map(|(&(_, w), v)| basis(v) * basis(v).transpose() * w)
            .sum();
        let Some(chol) = m.cholesky() else {
            return false;
        };
        let diag = chol.l_dirty().diagonal();
        if diag.min() * diag.min() < MIN_CONDITION * diag.max() * diag.max() {
            return false;
        }
        let a = chol.solve(&Vector4::x());
        for ((_, w), v) in self.items[..self.len].iter_mut().zip(rel) {
            *w *= basis(v).dot(&a);
        }
        true
    }

    /// Scales the weights to sum to 1 (no-op when they sum to 0).
    fn normalise(&mut self) {
        let sum: f64 = self.as_slice().iter().map(|&(_, w)| w).sum();
        if sum > 0.0 {
            self.items[..self.len]
                .iter_mut()
                .for_each(|(_, w)| *w /= sum);
        }
    }
}

/// A sparse regular grid: the corners of the active cells.
#[derive(Clone)]
pub(crate) struct SparseGrid {
    origin: Point3<f64>,
    cell: f64,
    /// Packed node coordinates, ascending.
    keys: Vec<u64>,
    /// Node positions, for the nearest-node fallback far outside the grid.
    index: Arc<PointIndex>,
}

impl fmt::Debug for SparseGrid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SparseGrid")
            .field("origin", &self.origin)
            .field("cell", &self.cell)
            .field("nodes", &self.keys.len())
            .finish()
    }
}

fn pack(c: [i64; 3]) -> Option<u64> {
    c.iter()
        .all(|&x| (0..=MAX_COORD).contains(&x))
        .then(|| ((c[2] as u64) << (2 * BITS)) | ((c[1] as u64) << BITS) | c[0] as u64)
}

fn unpack(k: u64) -> [i64; 3] {
    let m = MAX_COORD as u64;
    [
        (k & m) as i64,
        ((k >> BITS) & m) as i64,
        (k >> (2 * BITS)) as i64,
    ]
}

impl SparseGrid {
    /// The grid of cell size `cell` (model units, > 0) around `points` (finite, at least
    /// one; iterated twice). Fails with `InvalidGeometry` when the points span more than
    /// 2²¹ − 8 cells along an axis, with `Cancelled` once `ticker` is cancelled (checked
    /// every 2¹⁶ points or cells).
    pub(crate) fn new(
        points: impl ExactSizeIterator<Item = Point3<f64>> + Clone,
        cell: f64,
        ticker: &Ticker,
    ) -> Result<Self> {
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for (i, p) in points.clone().enumerate() {
            if i.is_multiple_of(CHECK_CELLS) {
                ticker.check()?;
            }
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        let span = (hi - lo).max() / cell;
        ensure_geometry(span.is_finite() && span < (MAX_COORD - 8) as f64, || {
            format!(
                "the deformation domain spans {span:.0} grid cells along an axis (at most {} \
                 are supported); increase the grid spacing",
                MAX_COORD - 8
            )
        })?;
        let origin = Point3::from(lo - Vector3::repeat(PAD * cell));
        let cell_of = |p: &Point3<f64>| {
            let q = (p - origin) / cell;
            [q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64]
        };
        // Sorted and deduplicated by a radix sort that checks for cancellation as it goes
        // (a large domain has tens of millions of expanded keys).
        let sorted = |keys: Vec<u64>| -> Result<Vec<u64>> {
            let mut keys = radix_sort_by_key(keys, |&k| k, &mut Progress::polling(ticker))?;
            keys.dedup();
            Ok(keys)
        };
        let mut cells = Vec::with_capacity(points.len());
        for (i, p) in points.enumerate() {
            if i.is_multiple_of(CHECK_CELLS) {
                ticker.check()?;
            }
            cells.extend(pack(cell_of(&p)));
        }
        let cells = sorted(cells)?;
        let expand = |keys: &[u64], offsets: &[[i64; 3]]| -> Result<Vec<u64>> {
            let mut out = Vec::with_capacity(keys.len() * offsets.len());
            for chunk in keys.chunks(CHECK_CELLS) {
                ticker.check()?;
                out.extend(chunk.iter().flat_map(|&k| {
                    let c = unpack(k);
                    offsets
                        .iter()
                        .filter_map(move |o| pack([c[0] + o[0], c[1] + o[1], c[2] + o[2]]))
                }));
            }
            sorted(out)
        };
        let around: Vec<[i64; 3]> = offsets_within(3);
        let corners: Vec<[i64; 3]> = (0..8).map(|b| [b & 1, (b >> 1) & 1, b >> 2]).collect();
        let active = expand(&cells, &around)?;
        let keys = expand(&active, &corners)?;
        let positions: Vec<Point3<f64>> = keys
            .iter()
            .map(|&k| {
                let c = unpack(k);
                origin + Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64) * cell
            })
            .collect();
        Ok(SparseGrid {
            origin,
            cell,
            keys,
            index: Arc::new(PointIndex::with_progress(
                &positions,
                &mut Progress::polling(ticker),
            )?),
        })
    }

    /// Cell size, model units.
    pub(crate) fn cell(&self) -> f64 {
        self.cell
    }

    /// Number of nodes.
    pub(crate) fn len(&self) -> usize {
        self.keys.len()
    }

    /// Integer coordinates of node `n`.
    pub(crate) fn coords(&self, n: u32) -> [i64; 3] {
        unpack(self.keys[n as usize])
    }

    /// Position of node `n`, model units.
    pub(crate) fn position(&self, n: u32) -> Point3<f64> {
        let c = self.coords(n);
        self.origin + Vector3::new(c[0] as f64, c[1] as f64, c[2] as f64) * self.cell
    }

    /// The node at integer coordinates `c`, if it exists.
    pub(crate) fn find(&self, c: [i64; 3]) -> Option<u32> {
        let key = pack(c)?;
        self.keys.binary_search(&key).ok().map(|i| i as u32)
    }

    /// The basis functions of `basis` non-zero at `p`. Inside the grid these are the
    /// trilinear corner weights or the linearly corrected Wendland weights; where some nodes are
    /// missing (the grid's outer layer) the present ones are renormalised; farther out,
    /// where none is present, the nearest node carries weight 1 (constant extrapolation).
    pub(crate) fn weights(&self, p: &Point3<f64>, basis: Basis) -> Weights {
        let q = (p - self.origin) / self.cell;
        let base = [q.x.floor(), q.y.floor(), q.z.floor()];
        let f = [q.x - base[0], q.y - base[1], q.z - base[2]];
        let base = base.map(|b| b as i64);
        let mut w = Weights::new();
        match basis {
            Basis::Trilinear => {
                for b in 0..8i64 {
                    let o = [b & 1, (b >> 1) & 1, b >> 2];
                    let Some(n) = self.find([base[0] + o[0], base[1] + o[1], base[2] + o[2]])
                    else {
                        continue;
                    };
                    let wt: f64 = (0..3)
                        .map(|a| if o[a] == 1 { f[a] } else { 1.0 - f[a] })
                        .product();
                    if wt > 0.0 {
                        w.push(n, wt);
                    }
                }
            }
            Basis::Wendland => {
                let mut rel = [Vector3::zeros(); MAX_SUPPORT];
                for b in 0..64i64 {
                    let o = [b % 4 - 1, (b / 4) % 4 - 1, b / 16 - 1];
                    let v =
                        Vector3::new(o[0] as f64 - f[0], o[1] as f64 - f[1], o[2] as f64 - f[2]);
                    let r = v.norm() / WENDLAND_SUPPORT;
                    if r >= WENDLAND_CUTOFF {
                        continue;
                    }
                    if let Some(n) = self.find([base[0] + o[0], base[1] + o[1], base[2] + o[2]]) {
                        rel[w.len] = v;
                        w.push(n, (1.0 - r).powi(4) * (4.0 * r + 1.0));
                    }
                }
                if w.linear_correction(&rel[..w.len]) {
                    return w;
                }
            }
        }
        if w.len == 0 {
            if let Some(nb) = self.index.nearest(p) {
                w.push(nb.index, 1.0);
            }
        }
        w.normalise();
        w
    }
}

/// Integer offsets `o` with `|o|² ≤ r2`, in a fixed order.
pub(crate) fn offsets_within(r2: i64) -> Vec<[i64; 3]> {
    let r = (r2 as f64).sqrt().floor() as i64;
    let mut out = Vec::new();
    for z in -r..=r {
        for y in -r..=r {
            for x in -r..=r {
                if x * x + y * y + z * z <= r2 {
                    out.push([x, y, z]);
                }
            }
        }
    }
    out
}

/// A deformation `f: R³ → R³`, `f(x) = x + Σₙ φₙ(x) dₙ`: nodal displacements `dₙ` on a
/// sparse grid, interpolated by a [`Basis`]. Displacement form keeps the identity exact in
/// both bases. Outside the grid it continues as described at [`Deformation::evaluate`].
#[derive(Debug, Clone)]
pub struct Deformation {
    /// `None` for the identity.
    grid: Option<SparseGrid>,
    displacements: Vec<Vector3<f64>>,
    basis: Basis,
}

impl Deformation {
    /// The identity map (the start instance's own deformation).
    pub fn identity() -> Self {
        Deformation {
            grid: None,
            displacements: Vec::new(),
            basis: Basis::Trilinear,
        }
    }

    pub(crate) fn new(grid: SparseGrid, displacements: Vec<Vector3<f64>>, basis: Basis) -> Self {
        debug_assert_eq!(grid.len(), displacements.len());
        Deformation {
            grid: Some(grid),
            displacements,
            basis,
        }
    }

    /// The deformed position `f(p)` of any point `p` (model units). Inside the domain Ω
    /// (the active grid cells) the basis interpolates the nodal displacements; near its
    /// border the present nodes' weights are renormalised; farther out the displacement of
    /// the nearest node is used (constant extrapolation).
    pub fn evaluate(&self, p: &Point3<f64>) -> Point3<f64> {
        match &self.grid {
            None => *p,
            Some(g) => p + self.displacement(&g.weights(p, self.basis)),
        }
    }

    /// The basis in use (trilinear during ICP, Wendland after the final pass).
    pub fn basis(&self) -> Basis {
        self.basis
    }

    /// True for the identity map.
    pub fn is_identity(&self) -> bool {
        self.grid.is_none()
    }

    /// Grid spacing in model units (0 for the identity).
    pub fn grid_spacing(&self) -> f64 {
        self.grid.as_ref().map_or(0.0, SparseGrid::cell)
    }

    /// Number of grid nodes (0 for the identity).
    pub fn node_count(&self) -> usize {
        self.displacements.len()
    }

    fn displacement(&self, w: &Weights) -> Vector3<f64> {
        w.as_slice()
            .iter()
            .map(|&(n, wt)| self.displacements[n as usize] * wt)
            .sum()
    }
}
