//! `gisd_surface`: the caller's point cloud or triangle mesh, validated and copied.

use std::sync::Arc;

use nalgebra::{Point3, Vector3};

use super::status::gisd_status;
use super::{copy_triples, free_handle, handle_ref, input_array, into_handle, Handle, Out};
use crate::error::{ensure_arg, Result};
use crate::surface::SurfaceInput;

/// A surface given by the caller: a point cloud (with or without normals) or a triangle
/// mesh. Opaque; created by `gisd_surface_from_points` or `gisd_surface_from_mesh`, freed by
/// `gisd_surface_free`. Immutable once created.
#[allow(non_camel_case_types)]
#[repr(C, align(8))]
pub struct gisd_surface {
    tag: u64,
    /// Shared with every analysis made from this surface.
    pub(crate) input: Arc<SurfaceInput>,
}

// SAFETY: `#[repr(C)]` with the `u64` tag first, set to `TAG` on construction.
unsafe impl Handle for gisd_surface {
    const NAME: &'static str = "gisd_surface";
    const TAG: u64 = u64::from_be_bytes(*b"gisdSURF");
}

/// Checks a caller vertex count against the `uint32_t` indices used throughout.
fn check_vertex_count(n: usize, arg: &str) -> Result<()> {
    ensure_arg(u32::try_from(n).is_ok(), || {
        format!(
            "`{arg}` is {n}; at most {} vertices are supported",
            u32::MAX
        )
    })
}

/// Hands a new surface to the caller.
fn emit(out: &Out<*mut gisd_surface>, input: SurfaceInput) {
    out.set(into_handle(gisd_surface {
        tag: <gisd_surface as Handle>::TAG,
        input: Arc::new(input),
    }));
}

/// Creates a surface from a point cloud.
///
/// - `xyz`: `n_points` × 3 doubles (x, y, z of each point, consecutive), model units.
/// - `normals_or_null`: NULL, or `n_points` × 3 doubles; the normals are used as given
///   (normalised), so they must point outward. Without them gisd estimates consistently
///   oriented normals (PCA, propagated over a spanning tree).
/// - `out`: receives the new surface (NULL on failure). The caller owns it and frees it with
///   `gisd_surface_free`.
///
/// The arrays are copied; the caller keeps ownership of them.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for NULL `xyz` or `out`, misaligned arrays,
/// more than `UINT32_MAX - 1` points;
/// `GISD_STATUS_INVALID_GEOMETRY` for fewer than 4 points, NaN/Inf coordinates or normals,
/// zero normals, all points coincident or on one line (a flat patch is valid);
/// `GISD_STATUS_OUT_OF_MEMORY` when the copy cannot be allocated.
///
/// Thread safety: may be called from any thread; the arrays must not be written during
/// the call.
///
/// # Safety
/// `xyz` (and `normals_or_null` when not NULL) must point to `3 * n_points` readable
/// doubles; `out` must be NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_surface_from_points(
    xyz: *const f64,
    normals_or_null: *const f64,
    n_points: usize,
    out: *mut *mut gisd_surface,
) -> gisd_status {
    ffi_boundary!("gisd_surface_from_points", {
        // SAFETY: `out` is NULL or writable (contract above).
        let out = unsafe { Out::new(out, "out", std::ptr::null_mut())? };
        check_vertex_count(n_points, "n_points")?;
        // SAFETY: `xyz` holds `3 * n_points` readable doubles (contract above).
        let xyz = unsafe { input_array(xyz, n_points, 3, "xyz")? };
        let normals = if normals_or_null.is_null() {
            None
        } else {
            // SAFETY: non-NULL `normals_or_null` holds `3 * n_points` readable doubles.
            let n = unsafe { input_array(normals_or_null, n_points, 3, "normals_or_null")? };
            Some(copy_triples(n, Vector3::from)?)
        };
        let input = SurfaceInput::from_points(copy_triples(xyz, Point3::from)?, normals)?;
        emit(&out, input);
        Ok(())
    })
}

/// Creates a surface from a triangle mesh.
///
/// - `xyz`: `n_vertices` × 3 doubles, model units.
/// - `triangles`: `n_triangles` × 3 vertex indices (0-based); counter-clockwise seen from
///   outside, so face normals point outward.
/// - `out`: receives the new surface (NULL on failure). The caller owns it and frees it with
///   `gisd_surface_free`.
///
/// The mesh is sampled later (Poisson disk, at a spacing derived from ε) by
/// `gisd_analysis_run`; every vertex is linked to its nearest sample. Individual zero-area
/// triangles (repeated or collinear corners) are accepted and receive no samples. The
/// arrays are copied; the caller keeps ownership of them.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for NULL `xyz`, `triangles` or `out`, misaligned
/// arrays, more than `UINT32_MAX - 1` vertices, overflowing counts;
/// `GISD_STATUS_INVALID_GEOMETRY` for fewer than 4 vertices, no triangles, NaN/Inf
/// coordinates, an index `>= n_vertices`, zero total area, all vertices coincident or on
/// one line; `GISD_STATUS_OUT_OF_MEMORY` when the copy cannot be allocated.
///
/// Thread safety: may be called from any thread; the arrays must not be written during
/// the call.
///
/// # Safety
/// `xyz` must point to `3 * n_vertices` readable doubles and `triangles` to
/// `3 * n_triangles` readable `uint32_t`; `out` must be NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_surface_from_mesh(
    xyz: *const f64,
    n_vertices: usize,
    triangles: *const u32,
    n_triangles: usize,
    out: *mut *mut gisd_surface,
) -> gisd_status {
    ffi_boundary!("gisd_surface_from_mesh", {
        // SAFETY: `out` is NULL or writable (contract above).
        let out = unsafe { Out::new(out, "out", std::ptr::null_mut())? };
        check_vertex_count(n_vertices, "n_vertices")?;
        // SAFETY: `xyz` holds `3 * n_vertices` readable doubles (contract above).
        let xyz = unsafe { input_array(xyz, n_vertices, 3, "xyz")? };
        // SAFETY: `triangles` holds `3 * n_triangles` readable indices (contract above).
        let triangles = unsafe { input_array(triangles, n_triangles, 3, "triangles")? };
        let input = SurfaceInput::from_mesh(
            copy_triples(xyz, Point3::from)?,
            copy_triples(triangles, |t| t)?,
        )?;
        emit(&out, input);
        Ok(())
    })
}

/// Frees a surface. NULL is a no-op. Analyses made from it stay valid (they share its
/// data), so it may be freed right after `gisd_analysis_new`.
///
/// Thread safety: no other call may use this surface during or after this call. Freeing
/// a surface twice is a bug; gisd reports it through the last error message when it can
/// detect it (best effort).
///
/// # Safety
/// `surface` must be NULL or a surface from gisd that is not freed yet.
#[no_mangle]
pub unsafe extern "C" fn gisd_surface_free(surface: *mut gisd_surface) {
    ffi_boundary!("gisd_surface_free", default = (), {
        // SAFETY: NULL or a live surface, used by no one else (contract above).
        unsafe { free_handle(surface, "surface") }
    })
}

/// Number of the caller's vertices (mesh vertices or points); 0 for NULL or an invalid
/// handle.
///
/// Thread safety: may be called from several threads at once on the same surface.
///
/// # Safety
/// `surface` must be NULL or a surface from gisd that is not freed yet.
#[no_mangle]
pub unsafe extern "C" fn gisd_surface_vertex_count(surface: *const gisd_surface) -> usize {
    // SAFETY: NULL or a live surface (contract above).
    unsafe { count(surface, "gisd_surface_vertex_count", |s| s.vertex_count()) }
}

/// Number of the caller's triangles; 0 for a point cloud, NULL or an invalid handle.
///
/// Thread safety: may be called from several threads at once on the same surface.
///
/// # Safety
/// `surface` must be NULL or a surface from gisd that is not freed yet.
#[no_mangle]
pub unsafe extern "C" fn gisd_surface_triangle_count(surface: *const gisd_surface) -> usize {
    // SAFETY: NULL or a live surface (contract above).
    unsafe {
        count(surface, "gisd_surface_triangle_count", |s| {
            s.triangles.len()
        })
    }
}

/// `f` of the surface behind `surface`; 0 for NULL (silently) or an invalid handle (with
/// a last error message).
///
/// # Safety
/// `surface` must be NULL or a live surface.
unsafe fn count(
    surface: *const gisd_surface,
    function: &'static str,
    f: impl FnOnce(&SurfaceInput) -> usize,
) -> usize {
    if surface.is_null() {
        return 0;
    }
    ffi_boundary!(function, default = 0, {
        // SAFETY: a live surface (contract above).
        let s = unsafe { handle_ref(surface, "surface")? };
        Ok(f(&s.input))
    })
}
