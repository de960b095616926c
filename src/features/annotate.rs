//! Edge annotation: end tangents by finite differences and mean signed geodesic curvature
//! from the turning of local quadratic curve fits' tangents in the tangent plane (paper §4.1 "Feature line graph").

use nalgebra::{Matrix3, Point3, Vector3};

use super::{Context, FeatureEdge, FeatureOptions};

/// Fewest polyline points a curve fit uses.
const MIN_FIT_POINTS: usize = 4;

/// The geometry of an edge: sample indices, positions and unit normals along it (parallel,
/// not empty).
pub(super) struct Line {
    pub path: Vec<u32>,
    pub polyline: Vec<Point3<f64>>,
    pub normals: Vec<Vector3<f64>>,
}

impl Line {
    /// The part from point `a` to point `b` (inclusive).
    pub fn slice(&self, a: usize, b: usize) -> Line {
        Line {
            path: self.path[a..=b].to_vec(),
            polyline: self.polyline[a..=b].to_vec(),
            normals: self.normals[a..=b].to_vec(),
        }
    }

    /// The line of `edge`, walked backwards when `reverse`.
    pub fn of(edge: &FeatureEdge, reverse: bool) -> Line {
        let mut line = Line {
            path: edge.path.clone(),
            polyline: edge.polyline.clone(),
            normals: edge.normals.clone(),
        };
        if reverse {
            line.path.reverse();
            line.polyline.reverse();
            line.normals.reverse();
        }
        line
    }

    /// Appends `other`, skipping its first `skip` points.
    pub fn extend(&mut self, other: &Line, skip: usize) {
        self.path.extend_from_slice(&other.path[skip..]);
        self.polyline.extend_from_slice(&other.polyline[skip..]);
        self.normals.extend_from_slice(&other.normals[skip..]);
    }
}

/// An edge from `from` to `to` along `line`, with its length (model units) and the
/// annotation computed from the line.
pub(super) fn edge(
    ctx: &Context,
    opts: &FeatureOptions,
    [from, to]: [u32; 2],
    line: Line,
    length: f64,
) -> FeatureEdge {
    let Line {
        path,
        polyline,
        normals,
    } = line;
    let arc = arc_lengths(&polyline);
    let reach = opts.tangent_length * ctx.scale;
    let n = polyline.len();
    let forwards: Vec<usize> = (0..n).collect();
    let backwards: Vec<usize> = (0..n).rev().collect();
    let start = tangent(&polyline, &arc, reach, &forwards, &normals[0]);
    let end = tangent(&polyline, &arc, reach, &backwards, &normals[n - 1]);
    let curvature = mean_geodesic_curvature(ctx, opts, &normals, &polyline, &arc);
    FeatureEdge {
        from,
        to,
        length,
        curvature,
        tangents: [start, end],
        path,
        polyline,
        normals,
    }
}

/// Cumulative arc length at every polyline point (0 at the first).
pub(super) fn arc_lengths(polyline: &[Point3<f64>]) -> Vec<f64> {
    let mut s = 0.0;
    let mut out = Vec::with_capacity(polyline.len());
    out.push(0.0);
    for w in polyline.windows(2) {
        s += (w[1] - w[0]).norm();
        out.push(s);
    }
    out
}

/// Unit tangent at the polyline point `order[0]`, towards the first point of `order` at
/// arc distance ≥ `reach` (or the farthest one), in the tangent plane of `normal`.
fn tangent(
    polyline: &[Point3<f64>],
    arc: &[f64],
    reach: f64,
    order: &[usize],
    normal: &Vector3<f64>,
) -> Vector3<f64> {
    let o = order[0];
    let target = order
        .iter()
        .copied()
        .find(|&k| (arc[k] - arc[o]).abs() >= reach)
        .unwrap_or(order[order.len() - 1]);
    let d = polyline[target] - polyline[o];
    let t = d - normal * d.dot(normal);
    let len = t.norm();
    if len > 0.0 {
        t / len
    } else {
        any_perpendicular(normal)
    }
}

/// Some unit vector perpendicular to the unit vector `n`.
fn any_perpendicular(n: &Vector3<f64>) -> Vector3<f64> {
    let axis = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    n.cross(&axis).normalize()
}

/// Mean signed geodesic curvature (1/model units) of the edge's interior: the total turning
/// of the line's tangent between the points `margin` = min(`sphere_radius`·ε, a quarter of
/// the edge) of arc length from either end, over the arc length between them.
///
/// The tangent at every interior point is that of a least-squares quadratic fitted in its
/// tangent plane to the points within `curve_window`·ε of arc length ([`fit_tangent`]); the
/// turning is the sum of the signed angles between consecutive tangents, each measured in
/// the later point's tangent plane. The sum telescopes: the line's sub-ε wobble cancels
/// except at the two end tangents, whatever the point spacing (a per-point mean of fitted
/// curvatures does not: through the 4–5 points a window holds, each fit's curvature is
/// dominated by the wobble). The margin keeps out the bend of the line into its end
/// vertices, which reaches about a sphere radius along each branch. 0 when fewer than two
/// tangents can be fitted.
fn mean_geodesic_curvature(
    ctx: &Context,
    opts: &FeatureOptions,
    normals: &[Vector3<f64>],
    polyline: &[Point3<f64>],
    arc: &[f64],
) -> f64 {
    let window = opts.curve_window * ctx.scale;
    let total = arc[arc.len() - 1];
    let margin = (opts.sphere_radius * ctx.scale).min(total / 4.0);
    let (mut lo, mut hi) = (0, 0);
    let mut turning = 0.0;
    // The first fitted tangent's arc length, and the last one with its arc length.
    let mut first = None;
    let mut last: Option<(Vector3<f64>, f64)> = None;
    for k in 0..polyline.len() {
        while arc[k] - arc[lo] > window {
            lo += 1;
        }
        while hi + 1 < polyline.len() && arc[hi + 1] - arc[k] <= window {
            hi += 1;
        }
        if arc[k] < margin || total - arc[k] < margin || hi + 1 - lo < MIN_FIT_POINTS {
            continue;
        }
        let n = &normals[k];
        let Some(t) = fit_tangent(&polyline[lo..=hi], &polyline[k], n, ctx.scale) else {
            continue;
        };
        if let Some((previous, _)) = last {
            let u = previous - n * previous.dot(n);
            turning += n.dot(&u.cross(&t)).atan2(u.dot(&t));
        } else {
            first = Some(arc[k]);
        }
        last = Some((t, arc[k]));
    }
    match (first, last) {
        (Some(a), Some((_, b))) if b > a => turning / (b - a),
        _ => 0.0,
    }
}

/// Unit tangent at `centre` of the quadratic `y = a + b s + c s²` fitted by least squares
/// to `points` in the tangent plane of `n` (s along the window's chord `c`, y towards `n × c`;
/// coordinates scaled by 1/`scale`); `None` when the fit is degenerate.
fn fit_tangent(
    points: &[Point3<f64>],
    centre: &Point3<f64>,
    n: &Vector3<f64>,
    scale: f64,
) -> Option<Vector3<f64>> {
    let chord = points[points.len() - 1] - points[0];
    let t = chord - n * chord.dot(n);
    if t.norm() <= 0.0 {
        return None;
    }
    let t = t.normalize();
    let left = n.cross(&t);
    let inv = 1.0 / scale;
    let mut a = Matrix3::zeros();
    let mut r = Vector3::zeros();
    for p in points {
        let d = (p - centre) * inv;
        let (s, y) = (d.dot(&t), d.dot(&left));
        let phi = Vector3::new(1.0, s, s * s);
        a += phi * phi.transpose();
        r += phi * y;
    }
    let c = a.cholesky()?.solve(&r);
    let tangent = (t + left * c[1]).normalize();
    tangent.iter().all(|x| x.is_finite()).then_some(tangent)
}
