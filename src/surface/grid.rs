//! A sparse hash grid that answers "is any stored point closer than `spacing`?" in O(1),
//! shared by Poisson-disk sampling and resampling.

use std::collections::hash_map::Entry;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use nalgebra::Point3;

use crate::error::{ensure_arg, Result};

/// Cells per axis are packed into 21 bits each of a `u64` key.
const MAX_CELLS_PER_AXIS: f64 = (1u64 << 21) as f64 - 2.0;

/// Marks the end of a cell's list.
const NONE: u32 = u32::MAX;

/// The 27 cells around a point's cell as offsets + 1 per axis, nearest first (the cell
/// itself, then faces, edges and corners), so a conflict is usually found early.
const NEIGHBOUR_OFFSETS: [[usize; 3]; 27] = {
    let mut out = [[1; 3]; 27];
    let mut n = 0;
    let mut ring = 0;
    while ring <= 3 {
        let mut i = 0;
        while i < 27 {
            let o = [i / 9, (i / 3) % 3, i % 3];
            let dist = (o[0] != 1) as usize + (o[1] != 1) as usize + (o[2] != 1) as usize;
            if dist == ring {
                out[n] = o;
                n += 1;
            }
            i += 1;
        }
        ring += 1;
    }
    out
};

/// Grid of cubic cells of edge `spacing` over a bounding box. Two points in cells two or
/// more apart along some axis are at least `spacing` apart, so a query visits at most
/// 3 × 3 × 3 cells, skipping those farther than `spacing` from the point.
pub(crate) struct SpacingGrid {
    origin: Point3<f64>,
    spacing: f64,
    cells: HashMap<u64, Cell, BuildHasherDefault<CellHasher>>,
    /// Points beyond the first of their cell, each with the index of the next one.
    overflow: Vec<(Point3<f64>, u32)>,
    /// Every stored point, in insertion order.
    points: Vec<Point3<f64>>,
}

/// One occupied cell: most cells hold a single point, stored inline so that a query costs
/// one memory access per cell.
struct Cell {
    first: Point3<f64>,
    /// Head of the cell's further points in `overflow`.
    more: u32,
}

impl SpacingGrid {
    /// A grid over the box `[lo, hi]` (points outside are clamped onto its border cells).
    /// Fails when the box spans more than about two million cells per axis, i.e. when
    /// `spacing` is absurdly small for the model.
    pub fn new(lo: Point3<f64>, hi: Point3<f64>, spacing: f64, capacity: usize) -> Result<Self> {
        let cells = (hi - lo).max() / spacing;
        ensure_arg(cells.is_finite() && cells < MAX_CELLS_PER_AXIS, || {
            format!(
                "the spacing {spacing:e} is too small for a model of extent {:e}; \
                 increase the scale",
                (hi - lo).max()
            )
        })?;
        let mut map = HashMap::default();
        map.reserve(capacity);
        Ok(SpacingGrid {
            origin: lo,
            spacing,
            cells: map,
            overflow: Vec::new(),
            points: Vec::with_capacity(capacity),
        })
    }

    /// Integer cell coordinates of `p`.
    pub fn cell(&self, p: &Point3<f64>) -> [u64; 3] {
        let d = (p - self.origin) / self.spacing;
        [d.x, d.y, d.z].map(|c| c.clamp(0.0, MAX_CELLS_PER_AXIS) as u64)
    }

    /// The hash key of cell `c`.
    pub fn key(c: [u64; 3]) -> u64 {
        (c[0] << 42) | (c[1] << 21) | c[2]
    }

    /// True when a stored point is strictly closer than `spacing` to `p`.
    pub fn conflicts(&self, p: &Point3<f64>) -> bool {
        let r2 = self.spacing * self.spacing;
        let c = self.cell(p);
        let d = (p - self.origin) / self.spacing;
        // Squared gap (in cells) between `p` and the neighbouring cell at offset -1, 0, +1
        // along each axis; cells whose total gap reaches `spacing` are skipped.
        let gaps = [0, 1, 2].map(|a| {
            let f = d[a] - c[a] as f64;
            [f * f, 0.0, (1.0 - f) * (1.0 - f)]
        });
        for offset in NEIGHBOUR_OFFSETS {
            let gap: f64 = (0..3).map(|a| gaps[a][offset[a]]).sum();
            if gap >= 1.0 || (0..3).any(|a| c[a] + offset[a] as u64 == 0) {
                continue;
            }
            let cell = [0, 1, 2].map(|a| c[a] + offset[a] as u64 - 1);
            let Some(cell) = self.cells.get(&Self::key(cell)) else {
                continue;
            };
            if (cell.first - p).norm_squared() < r2 {
                return true;
            }
            let mut i = cell.more;
            while i != NONE {
                let (q, next) = &self.overflow[i as usize];
                if (q - p).norm_squared() < r2 {
                    return true;
                }
                i = *next;
            }
        }
        false
    }

    /// Stores `p`.
    pub fn insert(&mut self, p: Point3<f64>) {
        let key = Self::key(self.cell(&p));
        match self.cells.entry(key) {
            Entry::Occupied(mut cell) => {
                let cell = cell.get_mut();
                self.overflow.push((p, cell.more));
                cell.more = self.overflow.len() as u32 - 1;
            }
            Entry::Vacant(slot) => {
                slot.insert(Cell {
                    first: p,
                    more: NONE,
                });
            }
        }
        self.points.push(p);
    }

    /// The stored points, in insertion order.
    pub fn into_points(self) -> Vec<Point3<f64>> {
        self.points
    }
}

/// Hasher for packed cell keys that keeps neighbouring cells close in the table: the
/// 4 × 4 × 4 block of a cell is hashed (a 64-bit finaliser; keys are not adversarial) and
/// the cell's position inside the block fills the low 6 bits, so the 27 lookups of a query
/// touch a few cache lines instead of 27.
#[derive(Default)]
pub(crate) struct CellHasher(u64);

impl Hasher for CellHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 << 8) | u64::from(b);
        }
    }

    fn write_u64(&mut self, key: u64) {
        const LOW: u64 = (3 << 42) | (3 << 21) | 3;
        let local = ((key >> 38) & 0x30) | ((key >> 19) & 0xc) | (key & 0x3);
        let mut h = key & !LOW;
        h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        h ^= h >> 31;
        self.0 = (h & !0x3f) | local;
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn conflicts_match_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut point = || Point3::new(rng.random(), rng.random(), rng.random::<f64>() * 0.3);
        let spacing = 0.07;
        let lo = Point3::origin();
        let hi = Point3::new(1.0, 1.0, 0.3);
        let mut grid = SpacingGrid::new(lo, hi, spacing, 0).unwrap();
        let mut stored: Vec<Point3<f64>> = Vec::new();
        for _ in 0..3000 {
            let p = point();
            let brute = stored.iter().any(|q| (q - p).norm() < spacing);
            assert_eq!(grid.conflicts(&p), brute, "at {p:?}");
            // Insert regardless of conflicts, so cells hold several points.
            grid.insert(p);
            stored.push(p);
        }
        assert_eq!(grid.into_points(), stored);
    }

    #[test]
    fn absurd_spacing_is_rejected() {
        let hi = Point3::new(1.0, 1.0, 1.0);
        assert!(SpacingGrid::new(Point3::origin(), hi, 1e-9, 0).is_err());
        assert!(SpacingGrid::new(Point3::origin(), hi, 1e-3, 0).is_ok());
    }
}
