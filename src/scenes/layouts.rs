//! The base scenes: which motifs go where, how they are warped, how the plate is bent.

use nalgebra::Matrix2;

use super::motif::{gothic_window, leaf, star, wheel, Placement, Warp, V2};
use super::plate::{Bend, GroupSpec, Part, PlateSpec};
use super::GroupKind;

/// Ridge height: 1% of the relief plate's length.
const RIDGE_HEIGHT: f64 = 0.01;
/// Ridge half-width `w` of the profile `exp(−(d/w)²)`: 1.5 grid spacings at 40k vertices.
const RIDGE_WIDTH: f64 = 0.006;
/// Footprints extend this far beyond the creases: the ridge support, 3w.
const MARGIN: f64 = 3.0 * RIDGE_WIDTH;
/// Peak curvature of the relief plate's S-bend (1/model units): bend radius ≥ 1.1 (17° of
/// turn each way), so the ridge tops (1% high) stretch by at most 0.9% against the exactly
/// isometric mid-surface.
const RELIEF_BEND_CURVATURE: f64 = 0.9;

/// Degrees to radians.
fn deg(a: f64) -> f64 {
    a.to_radians()
}

/// The relief warps of `relief-general`, one per instance: anisotropic scale in 0.78–1.25,
/// shear, and one Gaussian bump each (|a|/σ ≤ 0.2).
fn relief_warps() -> [Warp; 3] {
    let warp = |linear: [f64; 4], c: [f64; 2], a: [f64; 2]| Warp {
        linear: Matrix2::new(linear[0], linear[1], linear[2], linear[3]),
        bumps: vec![(V2::new(c[0], c[1]), V2::new(a[0], a[1]), 0.05)],
    };
    [
        warp([1.25, 0.15, 0.0, 0.8], [0.04, 0.02], [0.006, -0.008]),
        warp([0.8, -0.12, 0.05, 1.25], [-0.05, 0.0], [-0.007, 0.006]),
        warp([1.1, 0.0, -0.2, 0.78], [0.0, -0.02], [0.005, 0.007]),
    ]
}

/// `relief-rigid`, `relief-bent`, `relief-general`: a 1 × 0.6 plate with three leaves (the
/// second one mirrored) and two distractors (a pentagram and a three-spoke wheel).
pub(crate) fn relief(kind: GroupKind) -> PlateSpec {
    let warps = relief_warps();
    let leaves = [
        ([0.23, 0.42], deg(15.0), false),
        ([0.50, 0.16], deg(-15.0), true),
        ([0.79, 0.41], deg(200.0), false),
    ];
    let mut placements: Vec<Placement> = leaves
        .iter()
        .zip(warps)
        .map(|(&(c, angle, mirrored), warp)| {
            let warp = (kind == GroupKind::General).then_some(warp);
            Placement::new(leaf(), V2::from(c), angle, mirrored, warp, MARGIN)
        })
        .collect();
    placements.push(Placement::new(
        star(),
        V2::new(0.52, 0.47),
        deg(10.0),
        false,
        None,
        MARGIN,
    ));
    placements.push(Placement::new(
        wheel(),
        V2::new(0.16, 0.15),
        deg(25.0),
        false,
        None,
        MARGIN,
    ));
    PlateSpec {
        size: [1.0, 0.6],
        ridge_height: RIDGE_HEIGHT,
        ridge_width: RIDGE_WIDTH,
        placements,
        groups: vec![GroupSpec {
            name: "leaf",
            kind,
            parts: (0..3).map(Part::Whole).collect(),
        }],
        distractors: vec![3, 4],
        warp: None,
        bend: match kind {
            GroupKind::Rigid => Bend::Flat,
            _ => Bend::S {
                kappa: RELIEF_BEND_CURVATURE,
                length: 1.0,
            },
        },
    }
}

/// Façade extent of the windows scenes.
const FACADE: [f64; 2] = [1.3, 0.6];

/// The global deformation of `windows-general`: a stretch along x growing from 0.88 to 1.28,
/// a vertical scale shrinking from 1.12 to 0.82 with it, and a shear; the windows end up
/// with width/height ratios differing by up to 1.5×.
fn facade_warp(p: V2) -> V2 {
    let t = p.x / FACADE[0];
    let y = p.y - FACADE[1] / 2.0;
    V2::new(
        p.x * (0.88 + 0.2 * t) + 0.08 * y,
        y * (1.12 - 0.3 * t) + FACADE[1] / 2.0,
    )
}

/// `windows-folded`, `windows-general`: a 1.3 × 0.6 façade with four gothic windows. Groups:
/// the 4 windows, and the 8 window halves (left, right, left, … — every right half is the
/// mirror image of a left one).
pub(crate) fn windows(kind: GroupKind) -> PlateSpec {
    let placements: Vec<Placement> = [0.2, 0.5, 0.8, 1.1]
        .iter()
        .map(|&x| Placement::new(gothic_window(), V2::new(x, 0.3), 0.0, false, None, MARGIN))
        .collect();
    let general = kind == GroupKind::General;
    PlateSpec {
        size: FACADE,
        ridge_height: RIDGE_HEIGHT,
        ridge_width: RIDGE_WIDTH,
        placements,
        groups: vec![
            GroupSpec {
                name: "windows",
                kind,
                parts: (0..4).map(Part::Whole).collect(),
            },
            GroupSpec {
                name: "window halves",
                kind,
                parts: (0..8).map(|k| Part::Half(k / 2, k % 2 == 0)).collect(),
            },
        ],
        distractors: Vec::new(),
        warp: general.then_some(facade_warp as fn(V2) -> V2),
        bend: if general {
            // A cylinder of radius 1.4 over the whole (warped) façade.
            Bend::Uniform { kappa: 0.7 }
        } else {
            // The last window (x ∈ [0.98, 1.22] with its margin) and the façade beyond it
            // folded onto a cylinder of radius 0.25: 54° of turn across the window.
            Bend::Band {
                from: 0.98,
                to: FACADE[0],
                kappa: 4.0,
            }
        },
    }
}

/// Cells of the grid scene (columns × rows).
const GRID_CELLS: [usize; 2] = [7, 5];
/// Side of a grid-scene cell: the leaf with its footprint (0.32 long) fits any rotation.
const GRID_CELL: f64 = 0.34;
/// Cells of the grid scene that hold the distractors (star, wheel) instead of a leaf.
const GRID_DISTRACTOR_CELLS: [usize; 2] = [9, 25];

/// `grid`: a flat 2.38 × 1.7 plate with 33 leaves (rotated by multiples of the golden angle,
/// every third one mirrored) and two distractors, for scaling benchmarks.
pub(crate) fn grid() -> PlateSpec {
    let cell = GRID_CELL;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut placements = Vec::new();
    let mut leaves = Vec::new();
    let mut distractors = Vec::new();
    for k in 0..GRID_CELLS[0] * GRID_CELLS[1] {
        let (col, row) = (k % GRID_CELLS[0], k / GRID_CELLS[0]);
        let c = V2::new((col as f64 + 0.5) * cell, (row as f64 + 0.5) * cell);
        let angle = k as f64 * golden;
        let index = placements.len();
        let (motif, mirrored) = match GRID_DISTRACTOR_CELLS.iter().position(|&d| d == k) {
            Some(d) => {
                distractors.push(index);
                (if d == 0 { star() } else { wheel() }, false)
            }
            None => {
                leaves.push(index);
                (leaf(), leaves.len() % 3 == 0)
            }
        };
        placements.push(Placement::new(motif, c, angle, mirrored, None, MARGIN));
    }
    PlateSpec {
        size: [cell * GRID_CELLS[0] as f64, cell * GRID_CELLS[1] as f64],
        ridge_height: RIDGE_HEIGHT,
        ridge_width: RIDGE_WIDTH,
        placements,
        groups: vec![GroupSpec {
            name: "leaf",
            kind: GroupKind::Rigid,
            parts: leaves.into_iter().map(Part::Whole).collect(),
        }],
        distractors,
        warp: None,
        bend: Bend::Flat,
    }
}
