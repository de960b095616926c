//! `gisd_stage`, `gisd_progress_fn` and `gisd_analysis`: running the pipeline and reading
//! its results.

use std::ffi::{c_int, c_void};
use std::sync::{Arc, OnceLock};

use nalgebra::{Point3, Vector3};

use super::curvature::gisd_curvature;
use super::features::{gisd_feature_edge, gisd_feature_vertex, FeatureArrays};
use super::matching::{gisd_match_edge, InstanceArrays, MatchArrays};
use super::params::{gisd_params, read_params};
use super::status::gisd_status;
use super::surface::gisd_surface;
use super::{
    copy_triples, free_handle, handle_mut, handle_ref, input_array, into_handle, Handle, Out,
};
use crate::curvature::Curvature;
use crate::error::{ensure_arg, Error, Result};
use crate::pipeline::{Analysis, Symmetry};
use crate::progress::{ProgressFn, Stage};

/// The pipeline's stages, in order; `gisd_analysis_run` runs every stage up to the one
/// given.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum gisd_stage {
    /// Sampling (Poisson disk for meshes), normals, resampling and the topology graph.
    Samples = 0,
    /// MLS curvature per sample and per caller vertex.
    Curvature = 1,
    /// Feature lines (or Gaussian-curvature peaks for `GISD_PRESET_INTRINSIC`) and the
    /// feature graph.
    Features = 2,
    /// Graph matching: discrete symmetries.
    Matching = 3,
    /// Deformable alignment and region growing: dense symmetries.
    Symmetries = 4,
}

/// The C value of a `gisd_stage` argument, received as a plain integer so that a value
/// outside the enumeration is reported instead of being undefined behaviour. Declared as
/// `gisd_stage` in the header.
pub type RawStage = c_int;

impl From<Stage> for gisd_stage {
    fn from(s: Stage) -> Self {
        match s {
            Stage::Samples => gisd_stage::Samples,
            Stage::Curvature => gisd_stage::Curvature,
            Stage::Features => gisd_stage::Features,
            Stage::Matching => gisd_stage::Matching,
            Stage::Symmetries => gisd_stage::Symmetries,
        }
    }
}

/// The library's stage for a C value, or `InvalidArgument`.
fn stage_from_raw(raw: RawStage) -> Result<Stage> {
    Stage::ALL
        .into_iter()
        .find(|&s| gisd_stage::from(s) as RawStage == raw)
        .ok_or_else(|| {
            Error::InvalidArgument(format!(
                "unknown gisd_stage {raw} (expected GISD_STAGE_SAMPLES .. GISD_STAGE_SYMMETRIES)"
            ))
        })
}

/// Progress callback of `gisd_analysis_run`: receives the stage being run, the fraction of
/// it done (in [0, 1], non-decreasing within a stage, 1.0 when the stage ends) and the
/// caller's `user_data`. Returning non-zero cancels the run, which then returns
/// `GISD_STATUS_CANCELLED`.
///
/// It is called on the thread that called `gisd_analysis_run`, never concurrently; it must
/// not unwind (C++ exceptions, longjmp) through gisd and must not call gisd functions on the
/// analysis being run. `gisd_analysis_transfer_with_progress` takes it too (see there).
#[allow(non_camel_case_types)]
pub type gisd_progress_fn =
    Option<unsafe extern "C" fn(stage: gisd_stage, fraction: f64, user_data: *mut c_void) -> c_int>;

/// One analysis of one surface with one parameter set: owns the results of the stages run
/// so far. Opaque; created by `gisd_analysis_new`, freed by `gisd_analysis_free`.
#[allow(non_camel_case_types)]
#[repr(C, align(8))]
pub struct gisd_analysis {
    tag: u64,
    analysis: Analysis,
    /// C copies of the curvature results, made on first access and kept until freed.
    sample_curvature: OnceLock<Vec<gisd_curvature>>,
    vertex_curvature: OnceLock<Vec<gisd_curvature>>,
    /// C copy of the feature graph, made on first access and kept until freed.
    features: OnceLock<FeatureArrays>,
    /// C copy of the discrete symmetries, made on first access and kept until freed.
    matches: OnceLock<MatchArrays>,
}

// SAFETY: `#[repr(C)]` with the `u64` tag first, set to `TAG` on construction.
unsafe impl Handle for gisd_analysis {
    const NAME: &'static str = "gisd_analysis";
    const TAG: u64 = u64::from_be_bytes(*b"gisdANLS");
}

// Concurrent reads of one analysis from several threads are documented as safe.
const _: () = {
    const fn shareable<T: Send + Sync>() {}
    shareable::<gisd_analysis>();
};

// Sample positions and normals are handed out as arrays of 3 doubles pointing straight into
// the library's vectors: nalgebra's points and vectors are `#[repr(C)]` over `[f64; 3]`.
const _: () = {
    assert!(size_of::<Point3<f64>>() == 3 * size_of::<f64>());
    assert!(align_of::<Point3<f64>>() == align_of::<f64>());
    assert!(size_of::<Vector3<f64>>() == 3 * size_of::<f64>());
    assert!(align_of::<Vector3<f64>>() == align_of::<f64>());
};

/// Creates an analysis of `surface` with `params`; no stage runs yet.
///
/// - `params`: NULL for the generalized defaults, or a struct filled by
///   `gisd_params_default` (only its first `params->struct_size` bytes are read; the rest
///   take the defaults of `params->preset`). It is copied.
/// - `out`: receives the new analysis (NULL on failure); the caller owns it and frees it
///   with `gisd_analysis_free`.
///
/// The analysis shares the surface's data, so the surface may be freed before the
/// analysis. ε is fixed here (explicit, or chosen from the input when `scale` is 0); read it
/// with `gisd_analysis_scale`.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for NULL `surface` or `out`, an invalid handle,
/// a `struct_size` that is not a multiple of the struct's alignment between
/// `offsetof(gisd_params, scale)` and `sizeof(gisd_params)`, an unknown preset, or a field
/// out of range (the message names it); `GISD_STATUS_INVALID_GEOMETRY` when no scale can be
/// chosen automatically.
///
/// Thread safety: `surface` may be used by other threads for reading (including other
/// `gisd_analysis_new` calls) at the same time.
///
/// # Safety
/// `surface` must be NULL or a live surface; `params` NULL or `params->struct_size`
/// readable bytes; `out` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_new(
    surface: *const gisd_surface,
    params: *const gisd_params,
    out: *mut *mut gisd_analysis,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_new", {
        // SAFETY: `out` is NULL or writable (contract above).
        let out = unsafe { Out::new(out, "out", std::ptr::null_mut())? };
        // SAFETY: `surface` is NULL or a live surface, only read here (contract above).
        let surface = unsafe { handle_ref(surface, "surface")? };
        // SAFETY: `params` is NULL or holds `struct_size` readable bytes (contract above).
        let params = unsafe { read_params(params)? };
        let analysis = Analysis::new(Arc::clone(&surface.input), params)?;
        out.set(into_handle(gisd_analysis {
            tag: <gisd_analysis as Handle>::TAG,
            analysis,
            sample_curvature: OnceLock::new(),
            vertex_curvature: OnceLock::new(),
            features: OnceLock::new(),
            matches: OnceLock::new(),
        }));
        Ok(())
    })
}

/// Runs every stage up to and including `until` that has not run yet; stages already run
/// are reused, so calling it again with a later stage continues the analysis.
///
/// - `progress_or_null`: NULL, or a callback receiving progress (see `gisd_progress_fn`);
///   a non-zero return cancels.
/// - `user_data`: passed unchanged to the callback. gisd keeps neither it nor the callback
///   once the call returns.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for NULL `analysis`, an invalid handle, an unknown
/// `until`, or a stage this version does not implement (currently none; nothing is run
/// then); `GISD_STATUS_INVALID_GEOMETRY` when the
/// input cannot be analysed at this scale; `GISD_STATUS_CANCELLED` when the callback
/// cancelled. After an error or a cancellation, the stages completed before it are kept and
/// the analysis may be run again or freed.
///
/// Thread safety: exclusive: no other call may use this analysis (not even for reading)
/// until this one returns. Distinct analyses may run on different threads at once. The
/// work is parallelised internally over `params.threads` threads; the callback is always
/// invoked on the calling thread.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `progress_or_null` NULL or a function
/// callable with `user_data` as described in `gisd_progress_fn`.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_run(
    analysis: *mut gisd_analysis,
    until: RawStage,
    progress_or_null: gisd_progress_fn,
    user_data: *mut c_void,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_run", {
        // SAFETY: `analysis` is NULL or a live analysis used by no one else during the run
        // (contract above).
        let a = unsafe { handle_mut(analysis, "analysis")? };
        let until = stage_from_raw(until)?;
        let mut bridge = progress_or_null.map(|callback| {
            move |stage: Stage, fraction: f64| {
                // SAFETY: the caller guarantees `callback` may be called with `user_data`
                // on this thread and does not unwind.
                unsafe { callback(stage.into(), fraction, user_data) == 0 }
            }
        });
        a.analysis
            .run(until, bridge.as_mut().map(|b| b as &mut ProgressFn))
    })
}

/// Frees an analysis and every array it returned. NULL is a no-op.
///
/// Thread safety: no other call may use this analysis during or after this call. Freeing
/// twice is a bug; gisd reports it through the last error message when it can detect it
/// (best effort).
///
/// # Safety
/// `analysis` must be NULL or a live analysis used by no one else.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_free(analysis: *mut gisd_analysis) {
    ffi_boundary!("gisd_analysis_free", default = (), {
        // SAFETY: NULL or a live analysis used by no one else (contract above).
        unsafe { free_handle(analysis, "analysis") }
    })
}

/// `f` of a live analysis, or `fallback` for NULL (silently) or an invalid handle (with a
/// last error message).
///
/// # Safety
/// `analysis` must be NULL or a live analysis not being run or freed.
unsafe fn read<T>(
    analysis: *const gisd_analysis,
    function: &'static str,
    fallback: T,
    f: impl FnOnce(&Analysis) -> T,
) -> T {
    if analysis.is_null() {
        return fallback;
    }
    ffi_boundary!(function, default = fallback, {
        // SAFETY: a live analysis, not being run or freed (contract above).
        let a = unsafe { handle_ref(analysis, "analysis")? };
        Ok(f(&a.analysis))
    })
}

/// ε, the analysis scale, in model units (as given in the parameters, or chosen
/// automatically); 0 for NULL or an invalid handle (a valid analysis always has ε > 0).
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_scale(analysis: *const gisd_analysis) -> f64 {
    // SAFETY: NULL or a live analysis (contract above).
    unsafe { read(analysis, "gisd_analysis_scale", 0.0, Analysis::scale) }
}

/// Number of samples; 0 before `GISD_STAGE_SAMPLES` has run, for NULL, or for an invalid
/// handle.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_sample_count(analysis: *const gisd_analysis) -> usize {
    // SAFETY: NULL or a live analysis (contract above).
    unsafe {
        read(analysis, "gisd_analysis_sample_count", 0, |a| {
            a.samples().map_or(0, |s| s.positions.len())
        })
    }
}

/// Runs an array accessor: checks the output pointers (named `data_arg` and `count_arg`
/// in errors; set to NULL / 0 first) and the handle, then stores the address and length
/// (in records) of the slice `get` returns. A record `E` is handed to C as `T` (`E` is `T`,
/// or an array of `T` per the layout asserts above).
///
/// # Safety
/// `analysis` must be NULL or a live analysis not being run or freed; `data` and `count`
/// NULL or writable.
unsafe fn array<T, E>(
    analysis: *const gisd_analysis,
    data: *mut *const T,
    data_arg: &str,
    count: *mut usize,
    count_arg: &str,
    get: impl FnOnce(&gisd_analysis) -> Result<&[E]>,
) -> Result<()> {
    // SAFETY: NULL or writable (contract above).
    let data = unsafe { Out::new(data, data_arg, std::ptr::null())? };
    // SAFETY: NULL or writable (contract above).
    let count = unsafe { Out::new(count, count_arg, 0)? };
    // SAFETY: NULL or a live analysis, only read here (contract above).
    let values = get(unsafe { handle_ref(analysis, "analysis")? })?;
    data.set(values.as_ptr().cast());
    count.set(values.len());
    Ok(())
}

/// The samples: positions (`*xyz`, `*count` × 3 doubles, model units) and unit outward
/// normals (`*normals`, `*count` × 3 doubles).
///
/// Ownership and lifetime: the arrays belong to the analysis and stay valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument or an invalid handle;
/// `GISD_STATUS_NOT_READY` before `GISD_STAGE_SAMPLES` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `xyz`, `normals` and `count` NULL or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_samples(
    analysis: *const gisd_analysis,
    xyz: *mut *const f64,
    normals: *mut *const f64,
    count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_samples", {
        // SAFETY: NULL or writable (contract above).
        let normals = unsafe { Out::new(normals, "normals", std::ptr::null())? };
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, xyz, "xyz", count, "count", |a| {
                let s = a.analysis.samples()?;
                normals.set(s.normals.as_ptr().cast());
                Ok(&s.positions)
            })
        }
    })
}

/// For each caller vertex (mesh vertex or point, in input order), the index of its nearest
/// sample: `*count` (= the surface's vertex count) `uint32_t` values < the sample count.
///
/// Ownership and lifetime: the array belongs to the analysis and stays valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument or an invalid handle;
/// `GISD_STATUS_NOT_READY` before `GISD_STAGE_SAMPLES` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `map` and `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_vertex_to_sample(
    analysis: *const gisd_analysis,
    map: *mut *const u32,
    count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_vertex_to_sample", {
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, map, "map", count, "count", |a| {
                Ok(&a.analysis.samples()?.vertex_to_sample)
            })
        }
    })
}

/// The C copy of `values`, made on first use and cached in `cache`.
fn cached<'a>(
    cache: &'a OnceLock<Vec<gisd_curvature>>,
    values: &[Curvature],
) -> &'a [gisd_curvature] {
    cache.get_or_init(|| values.iter().map(gisd_curvature::from).collect())
}

/// Curvature at each caller vertex (in input order), fitted at the vertex position itself:
/// `*count` (= the surface's vertex count) records. Conventions: see `gisd_curvature`.
///
/// Ownership and lifetime: the array belongs to the analysis and stays valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument or an invalid handle;
/// `GISD_STATUS_NOT_READY` before `GISD_STAGE_CURVATURE` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `out` and `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_vertex_curvature(
    analysis: *const gisd_analysis,
    out: *mut *const gisd_curvature,
    count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_vertex_curvature", {
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, out, "out", count, "count", |a| {
                let c = a.analysis.curvature()?;
                Ok(cached(&a.vertex_curvature, &c.vertices))
            })
        }
    })
}

/// Curvature at each sample (in sample order, see `gisd_analysis_samples`): `*count`
/// (= the sample count) records. Conventions: see `gisd_curvature`.
///
/// Ownership and lifetime: the array belongs to the analysis and stays valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument or an invalid handle;
/// `GISD_STATUS_NOT_READY` before `GISD_STAGE_CURVATURE` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `out` and `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_sample_curvature(
    analysis: *const gisd_analysis,
    out: *mut *const gisd_curvature,
    count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_sample_curvature", {
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, out, "out", count, "count", |a| {
                let c = a.analysis.curvature()?;
                Ok(cached(&a.sample_curvature, &c.samples))
            })
        }
    })
}

/// Wall-clock time `stage` took when it ran, in milliseconds (`*milliseconds`, 0 on
/// failure).
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument, an invalid handle or an
/// unknown stage; `GISD_STATUS_NOT_READY` when `stage` has not run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `milliseconds` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_stage_time(
    analysis: *const gisd_analysis,
    stage: RawStage,
    milliseconds: *mut f64,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_stage_time", {
        // SAFETY: NULL or writable (contract above).
        let milliseconds = unsafe { Out::new(milliseconds, "milliseconds", 0.0)? };
        // SAFETY: NULL or a live analysis, only read here (contract above).
        let a = unsafe { handle_ref(analysis, "analysis")? };
        let stage = stage_from_raw(stage)?;
        let time = a
            .analysis
            .timings()
            .get(&stage)
            .ok_or_else(|| Error::NotReady(format!("stage '{}' has not run", stage.name())))?;
        milliseconds.set(time.as_secs_f64() * 1e3);
        Ok(())
    })
}

/// The C copy of the feature graph, made on first use and cached in the analysis, or
/// `NotReady` before the feature stage has run.
fn feature_arrays(a: &gisd_analysis) -> Result<&FeatureArrays> {
    let graph = a.analysis.features()?;
    Ok(a.features.get_or_init(|| FeatureArrays::from(graph)))
}

/// The feature graph's vertices: `*count` records, indexed by `gisd_feature_edge.from` and
/// `.to`. Crease-line crossings and dead ends, or Gaussian-curvature peaks for
/// `GISD_PRESET_INTRINSIC`; a surface without features (a plane, a sphere) has none.
///
/// Ownership and lifetime: the array belongs to the analysis and stays valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument or an invalid handle;
/// `GISD_STATUS_NOT_READY` before `GISD_STAGE_FEATURES` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `out` and `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_feature_vertices(
    analysis: *const gisd_analysis,
    out: *mut *const gisd_feature_vertex,
    count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_feature_vertices", {
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, out, "out", count, "count", |a| {
                Ok(&feature_arrays(a)?.vertices)
            })
        }
    })
}

/// The feature graph's edges: `*count` records; each edge's polyline is the range
/// [`polyline_offset`, `polyline_offset + polyline_count`) of the points of
/// `gisd_analysis_feature_polylines`.
///
/// Ownership and lifetime: the array belongs to the analysis and stays valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument or an invalid handle;
/// `GISD_STATUS_NOT_READY` before `GISD_STAGE_FEATURES` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `out` and `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_feature_edges(
    analysis: *const gisd_analysis,
    out: *mut *const gisd_feature_edge,
    count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_feature_edges", {
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, out, "out", count, "count", |a| {
                Ok(&feature_arrays(a)?.edges)
            })
        }
    })
}

/// The points of every feature edge's polyline, edge after edge in edge order:
/// `*point_count` × 3 doubles (x, y, z), model units. Each edge's points run from its
/// `from` vertex to its `to` vertex.
///
/// Ownership and lifetime: the array belongs to the analysis and stays valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument or an invalid handle;
/// `GISD_STATUS_NOT_READY` before `GISD_STAGE_FEATURES` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `xyz` and `point_count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_feature_polylines(
    analysis: *const gisd_analysis,
    xyz: *mut *const f64,
    point_count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_feature_polylines", {
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, xyz, "xyz", point_count, "point_count", |a| {
                Ok(&feature_arrays(a)?.points)
            })
        }
    })
}

/// The C copy of the discrete symmetries, made on first use and cached in the analysis, or
/// `NotReady` before the matching stage has run.
fn match_arrays(a: &gisd_analysis) -> Result<&MatchArrays> {
    let found = a.analysis.matches()?;
    Ok(a.matches.get_or_init(|| MatchArrays::from(found)))
}

/// Instance `instance` of set `set`, or `InvalidArgument` when out of range.
fn match_instance(
    a: &gisd_analysis,
    set: usize,
    instance: usize,
) -> Result<(f64, &InstanceArrays)> {
    let sets = &match_arrays(a)?.sets;
    let (score, instances) = sets.get(set).ok_or_else(|| {
        Error::InvalidArgument(format!("set {set} out of range ({} sets)", sets.len()))
    })?;
    let i = instances.get(instance).ok_or_else(|| {
        Error::InvalidArgument(format!(
            "instance {instance} out of range (set {set} has {} instances)",
            instances.len()
        ))
    })?;
    Ok((*score, i))
}

/// Number of instance sets found by the graph matching (best first); 0 before
/// `GISD_STAGE_MATCHING` has run, for NULL, or for an invalid handle.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_match_set_count(analysis: *const gisd_analysis) -> usize {
    // SAFETY: NULL or a live analysis (contract above).
    unsafe {
        read(analysis, "gisd_analysis_match_set_count", 0, |a| {
            a.matches().map_or(0, |m| m.sets.len())
        })
    }
}

/// Number of instances of set `set` (at least 2; instance 0 is the start instance); 0 before
/// `GISD_STAGE_MATCHING` has run, for a set out of range, for NULL, or for an invalid
/// handle.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_match_instance_count(
    analysis: *const gisd_analysis,
    set: usize,
) -> usize {
    // SAFETY: NULL or a live analysis (contract above).
    unsafe {
        read(analysis, "gisd_analysis_match_instance_count", 0, |a| {
            a.matches()
                .ok()
                .and_then(|m| m.sets.get(set))
                .map_or(0, |s| s.instances.len())
        })
    }
}

/// Instance `instance` of set `set`: `*mirrored` = 1 when it maps the start instance with
/// reversed orientation (a reflection), else 0; `*score` = the set's score (> 0; higher is
/// more significant). Outputs are 0 on failure.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument, an invalid handle, or a set
/// or instance out of range; `GISD_STATUS_NOT_READY` before `GISD_STAGE_MATCHING` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `mirrored` and `score` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_match_instance(
    analysis: *const gisd_analysis,
    set: usize,
    instance: usize,
    mirrored: *mut u32,
    score: *mut f64,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_match_instance", {
        // SAFETY: NULL or writable (contract above).
        let mirrored = unsafe { Out::new(mirrored, "mirrored", 0)? };
        // SAFETY: NULL or writable (contract above).
        let score = unsafe { Out::new(score, "score", 0.0)? };
        // SAFETY: NULL or a live analysis, only read here (contract above).
        let a = unsafe { handle_ref(analysis, "analysis")? };
        let (s, i) = match_instance(a, set, instance)?;
        mirrored.set(u32::from(i.mirrored));
        score.set(s);
        Ok(())
    })
}

/// The vertex correspondences of instance `instance` of set `set`: `*count` pairs of
/// `uint32_t` (`*count` × 2 values), each (start-instance feature vertex, this instance's
/// feature vertex), indices into `gisd_analysis_feature_vertices`, ascending by the first.
/// For instance 0 (the start instance) both are equal.
///
/// Ownership and lifetime: the array belongs to the analysis and stays valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument, an invalid handle, or a set
/// or instance out of range; `GISD_STATUS_NOT_READY` before `GISD_STAGE_MATCHING` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `pairs` and `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_match_vertices(
    analysis: *const gisd_analysis,
    set: usize,
    instance: usize,
    pairs: *mut *const u32,
    count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_match_vertices", {
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, pairs, "pairs", count, "count", |a| {
                Ok(&match_instance(a, set, instance)?.1.vertices)
            })
        }
    })
}

/// The edge correspondences of instance `instance` of set `set`: `*count` records,
/// ascending by (`start_edge`, `edge`). Feature skipping may pair one edge with several
/// (a line broken by a spurious junction in one instance).
///
/// Ownership and lifetime: the array belongs to the analysis and stays valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument, an invalid handle, or a set
/// or instance out of range; `GISD_STATUS_NOT_READY` before `GISD_STAGE_MATCHING` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `edges` and `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_match_edges(
    analysis: *const gisd_analysis,
    set: usize,
    instance: usize,
    edges: *mut *const gisd_match_edge,
    count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_match_edges", {
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, edges, "edges", count, "count", |a| {
                Ok(&match_instance(a, set, instance)?.1.edges)
            })
        }
    })
}

/// Symmetry set `symmetry`, or `InvalidArgument` when out of range (`NotReady` before the
/// Symmetries stage).
fn symmetry(a: &Analysis, symmetry: usize) -> Result<&Symmetry> {
    let all = a.symmetries()?;
    all.get(symmetry).ok_or_else(|| {
        Error::InvalidArgument(format!(
            "symmetry {symmetry} out of range ({} symmetries)",
            all.len()
        ))
    })
}

/// Instance `instance` of symmetry `symmetry` with its caller vertices, or
/// `InvalidArgument` when out of range.
fn symmetry_instance(
    a: &Analysis,
    symmetry_index: usize,
    instance: usize,
) -> Result<(&crate::deform::DenseInstance, &[u32])> {
    let s = symmetry(a, symmetry_index)?;
    let inst = s.dense.instances.get(instance).ok_or_else(|| {
        Error::InvalidArgument(format!(
            "instance {instance} out of range (symmetry {symmetry_index} has {} instances)",
            s.dense.instances.len()
        ))
    })?;
    Ok((inst, &s.vertices[instance]))
}

/// Number of dense symmetries (best first); 0 before `GISD_STAGE_SYMMETRIES` has run, for
/// NULL, or for an invalid handle.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_symmetry_count(analysis: *const gisd_analysis) -> usize {
    // SAFETY: NULL or a live analysis (contract above).
    unsafe {
        read(analysis, "gisd_analysis_symmetry_count", 0, |a| {
            a.symmetries().map_or(0, <[Symmetry]>::len)
        })
    }
}

/// Number of instances of symmetry `symmetry` (at least 2; instance 0 is the start
/// instance, from which the urshape was cut); 0 before `GISD_STAGE_SYMMETRIES` has run, for
/// a symmetry out of range, for NULL, or for an invalid handle.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_instance_count(
    analysis: *const gisd_analysis,
    symmetry: usize,
) -> usize {
    // SAFETY: NULL or a live analysis (contract above).
    unsafe {
        read(analysis, "gisd_analysis_instance_count", 0, |a| {
            a.symmetries()
                .ok()
                .and_then(|s| s.get(symmetry))
                .map_or(0, |s| s.dense.instances.len())
        })
    }
}

/// `*score` = the score of the discrete match symmetry `symmetry` grew from (> 0; higher is
/// more significant); 0 on failure.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument, an invalid handle, or a
/// symmetry out of range; `GISD_STATUS_NOT_READY` before `GISD_STAGE_SYMMETRIES` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `score` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_symmetry_score(
    analysis: *const gisd_analysis,
    symmetry: usize,
    score: *mut f64,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_symmetry_score", {
        // SAFETY: NULL or writable (contract above).
        let score = unsafe { Out::new(score, "score", 0.0)? };
        // SAFETY: NULL or a live analysis, only read here (contract above).
        let a = unsafe { handle_ref(analysis, "analysis")? };
        score.set(self::symmetry(&a.analysis, symmetry)?.score);
        Ok(())
    })
}

/// Instance `instance` of symmetry `symmetry`: `*mirrored` = 1 when it is a mirror image of
/// the urshape, else 0; `*residual` = the RMS point-to-plane distance of the urshape
/// mapped onto it, model units (0 for the start instance). Outputs are 0 on failure.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument, an invalid handle, or a
/// symmetry or instance out of range; `GISD_STATUS_NOT_READY` before
/// `GISD_STAGE_SYMMETRIES` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `mirrored` and `residual` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_instance(
    analysis: *const gisd_analysis,
    symmetry: usize,
    instance: usize,
    mirrored: *mut u32,
    residual: *mut f64,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_instance", {
        // SAFETY: NULL or writable (contract above).
        let mirrored = unsafe { Out::new(mirrored, "mirrored", 0)? };
        // SAFETY: NULL or writable (contract above).
        let residual = unsafe { Out::new(residual, "residual", 0.0)? };
        // SAFETY: NULL or a live analysis, only read here (contract above).
        let a = unsafe { handle_ref(analysis, "analysis")? };
        let (inst, _) = symmetry_instance(&a.analysis, symmetry, instance)?;
        mirrored.set(u32::from(inst.mirrored));
        residual.set(inst.residual);
        Ok(())
    })
}

/// The caller vertices of instance `instance` of symmetry `symmetry`: `*count` indices into
/// the input's vertices (mesh vertices or points), ascending. The instances of one symmetry
/// are disjoint; instances of different symmetries may overlap.
///
/// Ownership and lifetime: the array belongs to the analysis and stays valid and unchanged
/// until it is freed. On failure the outputs are set to NULL and 0.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument, an invalid handle, or a
/// symmetry or instance out of range; `GISD_STATUS_NOT_READY` before
/// `GISD_STAGE_SYMMETRIES` has run.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `indices` and `count` NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_instance_vertices(
    analysis: *const gisd_analysis,
    symmetry: usize,
    instance: usize,
    indices: *mut *const u32,
    count: *mut usize,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_instance_vertices", {
        // SAFETY: forwarded contract.
        unsafe {
            array(analysis, indices, "indices", count, "count", |a| {
                Ok(symmetry_instance(&a.analysis, symmetry, instance)?.1)
            })
        }
    })
}

/// Evaluates the deformation of instance `instance` of symmetry `symmetry`, which maps the
/// urshape onto the instance, at `count` points: `xyz` holds `count` × 3 doubles (model
/// units), `out` receives `count` × 3 doubles, `f(p)` for each point. Defined everywhere:
/// near the urshape it is the thin-plate deformation, farther out it continues constantly
/// (see `Deformation::evaluate`); instance 0's is the identity. `out` may equal `xyz`
/// (in place) but must not overlap it otherwise. `count` 0 is valid (pointers may then be
/// NULL). Non-finite points give non-finite results.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument (with `count` > 0), an
/// invalid handle, a symmetry or instance out of range, or a count overflowing the
/// address space; `GISD_STATUS_NOT_READY` before `GISD_STAGE_SYMMETRIES` has run. On
/// failure `out` is left unchanged.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `xyz` NULL or `count` × 3 readable doubles;
/// `out` NULL or `count` × 3 writable doubles.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_instance_deform(
    analysis: *const gisd_analysis,
    symmetry: usize,
    instance: usize,
    xyz: *const f64,
    count: usize,
    out: *mut f64,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_instance_deform", {
        // SAFETY: NULL or a live analysis, only read here (contract above).
        let a = unsafe { handle_ref(analysis, "analysis")? };
        let (inst, _) = symmetry_instance(&a.analysis, symmetry, instance)?;
        if count == 0 {
            return Ok(());
        }
        // SAFETY: NULL or `count` × 3 readable doubles (contract above); the slice is
        // dropped before `out` is written, so `out == xyz` is fine.
        let points = unsafe { input_array(xyz, count, 3, "xyz")? };
        let mapped = copy_triples(points, |p| inst.deformation.evaluate(&Point3::from(p)))?;
        // `input_array` checked that `count` × 3 doubles fit the address space.
        ensure_arg(!out.is_null(), || "`out` is NULL".to_string())?;
        ensure_arg(out.is_aligned(), || "`out` is misaligned".to_string())?;
        for (k, p) in mapped.iter().enumerate() {
            // SAFETY: `out` is non-NULL, aligned and holds `count` × 3 writable doubles
            // (contract above).
            unsafe {
                out.add(3 * k).write(p.x);
                out.add(3 * k + 1).write(p.y);
                out.add(3 * k + 2).write(p.z);
            }
        }
        Ok(())
    })
}

/// Attribute transfer ("painting"): carries per-vertex values from instance `source` of
/// symmetry `symmetry` to instance `target`. `values` holds `dim` doubles per source vertex,
/// in the order of `gisd_analysis_instance_vertices` for `source`; `out` receives `dim`
/// doubles per target vertex, in the order of `gisd_analysis_instance_vertices` for
/// `target`. Any per-vertex quantity works (colours, labels, coordinates; units are the
/// caller's): each target vertex takes the values of one source vertex unchanged, never a
/// blend, so labels stay labels. That vertex is the one at the same spot of the urshape: the
/// target vertex's preimage under the target's deformation, mapped by the source's
/// deformation, nearest source vertex. A target vertex farther than ε from the deformed
/// urshape, or whose spot lies farther than ε from every source vertex, is unassigned: its
/// `dim` outputs are NaN (the inputs are finite, so NaN marks exactly these). With `source`
/// equal to `target` the values are copied. Runs on `params.threads` threads; the result
/// does not depend on their number. Cost O(n log n) in the urshape's and instances' sizes.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for a NULL argument (`values` may be NULL when the
/// source has no vertices, `out` when the target has none), an invalid handle, a symmetry
/// or instance out of range, `dim` 0, a non-finite value (the message names it), or counts
/// overflowing the address space; `GISD_STATUS_NOT_READY` before `GISD_STAGE_SYMMETRIES` has
/// run. On failure `out` is left unchanged.
///
/// Thread safety: may be called from several threads at once, but not while the analysis
/// is being run or freed.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `values` NULL or `dim` × (source vertices)
/// readable doubles; `out` NULL or `dim` × (target vertices) writable doubles not
/// overlapping `values`.
#[no_mangle]
pub unsafe extern "C" fn gisd_analysis_transfer(
    analysis: *const gisd_analysis,
    symmetry: usize,
    source: usize,
    target: usize,
    values: *const f64,
    dim: usize,
    out: *mut f64,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_transfer", {
        // SAFETY: forwarded under this function's contract, which is `transfer_into`'s.
        unsafe { transfer_into(analysis, [symmetry, source, target], values, dim, out, None) }
    })
}

/// `gisd_analysis_transfer` reporting its progress to `progress_or_null`, which may cancel
/// it. The callback is called on the calling thread with `GISD_STAGE_SYMMETRIES` and the
/// fraction of this transfer done (from 0, non-decreasing, 1.0 at the end; about every
/// 20 ms of work); a non-zero return stops the transfer within about that much work and the
/// call returns `GISD_STATUS_CANCELLED`, leaving `out` unchanged and the analysis as it was
/// (usable for further calls, or freed). NULL `progress_or_null` makes it
/// `gisd_analysis_transfer`. `user_data` is passed unchanged to the callback; gisd keeps
/// neither once the call returns.
///
/// Errors: those of `gisd_analysis_transfer`, and `GISD_STATUS_CANCELLED`.
///
/// Thread safety: as `gisd_analysis_transfer` (concurrent calls on one analysis may each
/// have their own callback).
///
/// # Safety
/// As `gisd_analysis_transfer`; `progress_or_null` NULL or a function callable with
/// `user_data` as described in `gisd_progress_fn`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn gisd_analysis_transfer_with_progress(
    analysis: *const gisd_analysis,
    symmetry: usize,
    source: usize,
    target: usize,
    values: *const f64,
    dim: usize,
    out: *mut f64,
    progress_or_null: gisd_progress_fn,
    user_data: *mut c_void,
) -> gisd_status {
    ffi_boundary!("gisd_analysis_transfer_with_progress", {
        let mut bridge = progress_or_null.map(|callback| {
            move |stage: Stage, fraction: f64| {
                // SAFETY: the caller guarantees `callback` may be called with `user_data`
                // on this thread and does not unwind.
                unsafe { callback(stage.into(), fraction, user_data) == 0 }
            }
        });
        let callback = bridge.as_mut().map(|b| b as &mut ProgressFn);
        // SAFETY: forwarded under this function's contract, which is `transfer_into`'s.
        unsafe {
            transfer_into(
                analysis,
                [symmetry, source, target],
                values,
                dim,
                out,
                callback,
            )
        }
    })
}

/// The body of `gisd_analysis_transfer` and `gisd_analysis_transfer_with_progress`:
/// `[symmetry, source, target]` select the instances.
///
/// # Safety
/// `analysis` must be NULL or a live analysis; `values` NULL or `dim` × (source vertices)
/// readable doubles; `out` NULL or `dim` × (target vertices) writable doubles not
/// overlapping `values`.
unsafe fn transfer_into(
    analysis: *const gisd_analysis,
    [symmetry, source, target]: [usize; 3],
    values: *const f64,
    dim: usize,
    out: *mut f64,
    callback: Option<&mut ProgressFn>,
) -> Result<()> {
    // SAFETY: NULL or a live analysis, only read here (contract above).
    let a = &unsafe { handle_ref(analysis, "analysis")? }.analysis;
    let sources = symmetry_instance(a, symmetry, source)?.1.len();
    let targets = symmetry_instance(a, symmetry, target)?.1.len();
    ensure_arg(dim > 0, || "`dim` must be > 0".to_string())?;
    let values = if sources == 0 {
        &[]
    } else {
        // SAFETY: NULL or `dim` × `sources` readable doubles (contract above).
        unsafe { input_array(values, sources, dim, "values")? }
    };
    if targets == 0 {
        return Ok(());
    }
    ensure_arg(!out.is_null(), || "`out` is NULL".to_string())?;
    ensure_arg(out.is_aligned(), || "`out` is misaligned".to_string())?;
    ensure_arg(
        targets
            .checked_mul(dim)
            .and_then(|n| n.checked_mul(size_of::<f64>()))
            .is_some_and(|bytes| bytes <= isize::MAX as usize),
        || format!("`out`: {targets} × {dim} values overflow the address space"),
    )?;
    let carried = a.transfer_with_progress(symmetry, source, target, values, dim, callback)?;
    // SAFETY: `out` is non-NULL, aligned and holds `dim` × `targets` = `carried.len()`
    // writable doubles not overlapping `values` (contract above).
    unsafe { std::ptr::copy_nonoverlapping(carried.as_ptr(), out, carried.len()) };
    Ok(())
}
