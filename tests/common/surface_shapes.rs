//! Test surfaces built from scratch: icosphere, grid patch, box, torus and sphere point
//! clouds. Triangles are counter-clockwise seen from outside.

#![allow(dead_code)]

use std::collections::HashMap;

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A triangle mesh as plain arrays.
pub struct Mesh {
    pub positions: Vec<Point3<f64>>,
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Total area.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| self.positions[v as usize]);
                0.5 * (b - a).cross(&(c - a)).norm()
            })
            .sum()
    }
}

/// Icosphere of radius `r` centred at the origin, `levels` loop subdivisions of an
/// icosahedron (20·4^levels triangles).
pub fn icosphere(r: f64, levels: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<Point3<f64>> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|c| Point3::from(Vector3::from(*c).normalize()))
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<Point3<f64>>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let m = (positions[a as usize].coords + positions[b as usize].coords).normalize();
                positions.push(Point3::from(m));
                positions.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(triangles.len() * 4);
        for [a, b, c] in triangles {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    for p in &mut positions {
        *p = Point3::from(p.coords * r);
    }
    Mesh {
        positions,
        triangles,
    }
}

/// The square `[0, size]²` in the plane z = 0, `n × n` quads split into triangles, normal +z.
pub fn grid(size: f64, n: u32) -> Mesh {
    let h = size / n as f64;
    let positions = (0..=n)
        .flat_map(|j| (0..=n).map(move |i| Point3::new(i as f64 * h, j as f64 * h, 0.0)))
        .collect();
    let id = |i: u32, j: u32| j * (n + 1) + i;
    let triangles = (0..n)
        .flat_map(|j| {
            (0..n).flat_map(move |i| {
                [
                    [id(i, j), id(i + 1, j), id(i + 1, j + 1)],
                    [id(i, j), id(i + 1, j + 1), id(i, j + 1)],
                ]
            })
        })
        .collect();
    Mesh {
        positions,
        triangles,
    }
}

/// Axis-aligned box `[0, sx] × [0, sy] × [0, sz]`, 12 triangles, outward winding.
pub fn cuboid(sx: f64, sy: f64, sz: f64) -> Mesh {
    let positions = (0..8)
        .map(|i| {
            Point3::new(
                if i & 1 != 0 { sx } else { 0.0 },
                if i & 2 != 0 { sy } else { 0.0 },
                if i & 4 != 0 { sz } else { 0.0 },
            )
        })
        .collect();
    let quads = [
        [0, 2, 3, 1], // z = 0, normal -z
        [4, 5, 7, 6], // z = sz
        [0, 1, 5, 4], // y = 0
        [2, 6, 7, 3], // y = sy
        [0, 4, 6, 2], // x = 0
        [1, 3, 7, 5], // x = sx
    ];
    let triangles = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    Mesh {
        positions,
        triangles,
    }
}

/// `n` uniform random points on the sphere of radius `r` about `centre`, in random order.
pub fn sphere_points(n: usize, r: f64, centre: Point3<f64>, seed: u64) -> Vec<Point3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let z: f64 = rng.random_range(-1.0..1.0);
            let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let s = (1.0 - z * z).sqrt();
            centre + Vector3::new(s * phi.cos(), s * phi.sin(), z) * r
        })
        .collect()
}

/// `n` random points on the torus with tube centre radius `big` and tube radius `small`
/// about the z axis (uniform in the two angles), in random order.
pub fn torus_points(n: usize, big: f64, small: f64, seed: u64) -> Vec<Point3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let u: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let v: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let ring = big + small * v.cos();
            Point3::new(ring * u.cos(), ring * u.sin(), small * v.sin())
        })
        .collect()
}

/// The nearest point of the torus's tube centre circle (radius `big`, z = 0) to `p`.
pub fn torus_tube_centre(p: &Point3<f64>, big: f64) -> Point3<f64> {
    let radial = Vector3::new(p.x, p.y, 0.0).normalize();
    Point3::from(radial * big)
}

/// Two [`rounded_box`]es, the second translated by 3a along x: a repeated part (one box
/// alone maps onto itself as a whole, which the dense stage does not report as a symmetry).
pub fn two_rounded_boxes(a: f64, r: f64, fine: usize) -> Mesh {
    let m = rounded_box(a, r, fine);
    let n = m.positions.len() as u32;
    let mut positions = m.positions.clone();
    positions.extend(
        m.positions
            .iter()
            .map(|p| p + Vector3::new(3.0 * a, 0.0, 0.0)),
    );
    let mut triangles = m.triangles.clone();
    triangles.extend(m.triangles.iter().map(|t| t.map(|v| v + n)));
    Mesh {
        positions,
        triangles,
    }
}

/// The box [−a, a]³ with edges and corners rounded by radius `r`, each face a grid that is
/// `fine` steps per rounding band and 24 steps in between: the cube point `p` maps to
/// `c + r·(p − c)/|p − c|`, `c` its clamp to [−(a − r), a − r]³. Faces share their border
/// vertices only geometrically (harmless for the triangle sampler).
pub fn rounded_box(a: f64, r: f64, fine: usize) -> Mesh {
    let band = r / a;
    let mut coords: Vec<f64> = (0..fine)
        .map(|i| -1.0 + band * i as f64 / fine as f64)
        .collect();
    coords.extend((0..24).map(|i| -1.0 + band + (2.0 - 2.0 * band) * i as f64 / 24.0));
    coords.extend((0..=fine).map(|i| 1.0 - band + band * i as f64 / fine as f64));
    let m = coords.len();
    let inner = a - r;
    let (mut positions, mut triangles) = (Vec::new(), Vec::new());
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            // Grid axes (u, v) with u × v = the outward normal.
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = positions.len() as u32;
            for &x in &coords {
                for &y in &coords {
                    let mut p = Vector3::zeros();
                    (p[axis], p[u], p[v]) = (sign * a, x * a, y * sign * a);
                    let c = p.map(|t| t.clamp(-inner, inner));
                    let d = p - c;
                    positions.push(Point3::from(c + d * (r / d.norm())));
                }
            }
            let at = |i: usize, j: usize| base + (i * m + j) as u32;
            for i in 0..m - 1 {
                for j in 0..m - 1 {
                    triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                    triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
                }
            }
        }
    }
    Mesh {
        positions,
        triangles,
    }
}
