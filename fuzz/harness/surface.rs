//! The surface constructors of the C API: the bytes become coordinates (f64), normals and
//! triangle indices (u32, often out of range) and a vertex count; `gisd_surface_from_mesh`
//! or `gisd_surface_from_points` must give OK with a surface or an error status with a
//! message, never crash.
//!
//! Shared by the fuzz target and `tests/fuzz_regressions.rs`, which replays every input of
//! `fuzz/seeds/` through it.

use std::ptr::{null, null_mut};

use gisd::ffi::status::gisd_status;
use gisd::ffi::surface::*;

/// One fuzz input: returns normally or panics (a finding).
pub fn run(data: &[u8]) {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let n = (mode >> 2) as usize % 32;
    let (coords, rest) = rest.split_at((n * 24).min(rest.len()));
    let xyz: Vec<f64> = coords
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let n = xyz.len() / 3;
    let mut surface = null_mut();
    // SAFETY: every array holds at least the counts passed; `surface` is writable.
    let status = unsafe {
        match mode & 3 {
            0 | 1 => {
                let triangles: Vec<u32> = rest
                    .chunks_exact(4)
                    .map(|c| u32::from_le_bytes(c.try_into().unwrap()) % (n as u32 + 2))
                    .collect();
                gisd_surface_from_mesh(
                    xyz.as_ptr(),
                    n,
                    triangles.as_ptr(),
                    triangles.len() / 3,
                    &mut surface,
                )
            }
            2 => gisd_surface_from_points(xyz.as_ptr(), null(), n, &mut surface),
            _ => {
                let normals: Vec<f64> = rest
                    .chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                    .chain(std::iter::repeat(1.0))
                    .take(3 * n)
                    .collect();
                gisd_surface_from_points(xyz.as_ptr(), normals.as_ptr(), n, &mut surface)
            }
        }
    };
    assert_eq!(status == gisd_status::Ok, !surface.is_null());
    // SAFETY: NULL or the surface just made, freed once.
    unsafe { gisd_surface_free(surface) };
}
