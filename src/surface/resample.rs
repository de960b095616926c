//! Resampling of point clouds (paper §4.1): points closer than the minimum spacing to an
//! already kept point are dropped.

use nalgebra::Point3;

use super::grid::SpacingGrid;
use super::input::bounding_box;
use crate::error::Result;
use crate::progress::Progress;

/// Points tested between two progress reports (a few ms).
const REPORT_EVERY: usize = 1 << 14;

/// Greedy thinning in input order: point `i` is kept when no point kept before it lies
/// closer than `spacing`. Returns the indices of the kept points, ascending. Deterministic,
/// O(n) with a hash grid. Afterwards every dropped point lies within `spacing` of a kept one,
/// and kept points are at least `spacing` apart.
pub(crate) fn thin(
    points: &[Point3<f64>],
    spacing: f64,
    progress: &mut Progress,
) -> Result<Vec<u32>> {
    let (lo, hi) = bounding_box(points);
    let mut grid = SpacingGrid::new(lo, hi, spacing, points.len())?;
    let mut kept = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        if !grid.conflicts(p) {
            grid.insert(*p);
            kept.push(i as u32);
        }
        if i % REPORT_EVERY == REPORT_EVERY - 1 {
            progress.report(i as f64 / points.len() as f64)?;
        }
    }
    progress.report(1.0)?;
    Ok(kept)
}
