"""ctypes declarations of the C API (``include/gisd.h``) and the loading of ``libgisd``.

The structures mirror the header field by field; ``tests/test_gisd.py`` checks them against
``include/gisd.h``. Everything here is private: the public API is in ``gisd/__init__.py``.
"""

import ctypes
import ctypes.util
import os
from ctypes import (
    CFUNCTYPE,
    POINTER,
    Structure,
    c_char_p,
    c_double,
    c_int,
    c_int32,
    c_size_t,
    c_uint32,
    c_uint64,
    c_void_p,
)
from pathlib import Path

#: Capacity of ``gisd_params.feature_scales`` (``GISD_MAX_FEATURE_SCALES``).
GISD_MAX_FEATURE_SCALES = 4
#: The former name of ``GISD_MAX_FEATURE_SCALES``.
MAX_FEATURE_SCALES = GISD_MAX_FEATURE_SCALES


class Params(Structure):
    """``gisd_params`` (the fields a caller of this version knows; see the header)."""

    _fields_ = [
        ("struct_size", c_size_t),
        ("preset", c_int),
        ("scale", c_double),
        ("seed", c_uint64),
        ("threads", c_uint32),
        ("sample_spacing", c_double),
        ("min_spacing", c_double),
        ("topology_k", c_uint32),
        ("topology_max_edge", c_double),
        ("normal_k", c_uint32),
        ("auto_scale_factor", c_double),
        ("crease_angle_degrees", c_double),
        ("mls_support", c_double),
        ("gaussian_window", c_double),
        ("min_neighbours", c_uint32),
        ("crease_threshold", c_double),
        ("shrink_radius", c_double),
        ("shrink_iterations", c_uint32),
        ("sphere_radius", c_double),
        ("crossing_merge", c_double),
        ("gap_extension", c_double),
        ("min_spur_length", c_double),
        ("tangent_length", c_double),
        ("curve_window", c_double),
        ("gaussian_threshold", c_double),
        ("peak_separation", c_double),
        ("peak_neighbours", c_uint32),
        ("feature_scales", c_double * GISD_MAX_FEATURE_SCALES),
        ("feature_scale_count", c_uint32),
        ("crease_seed_factor", c_double),
        ("match_lengths", c_uint32),
        ("sigma_length", c_double),
        ("match_geodesics", c_uint32),
        ("sigma_geodesic", c_double),
        ("geodesic_radius", c_double),
        ("match_angles", c_uint32),
        ("sigma_angle_degrees", c_double),
        ("curvature_criterion", c_int),
        ("sigma_curvature", c_double),
        ("match_structure", c_uint32),
        ("structure_penalty", c_double),
        ("min_edge_score", c_double),
        ("min_instance_vertices", c_uint32),
        ("max_skip", c_uint32),
        ("lambda", c_double),
        ("set_score", c_int),
        ("trials", c_uint32),
        ("min_instances", c_uint32),
        ("lambda_reg", c_double),
        ("grid_spacing", c_double),
        ("cg_tolerance", c_double),
        ("cg_max_iterations", c_uint32),
        ("icp_iterations", c_uint32),
        ("icp_tolerance", c_double),
        ("max_pair_distance", c_double),
        ("max_normal_angle_degrees", c_double),
        ("feature_weight", c_double),
        ("residual_threshold", c_double),
        ("collision_fraction", c_double),
        ("tight_margin", c_double),
        ("domain_margin", c_double),
        ("max_domain_growths", c_uint32),
        ("min_instance_fraction", c_double),
        ("max_samples", c_uint32),
        ("geodesic_product", c_uint32),
        ("min_relative_instance_size", c_double),
        ("relief_curvature", c_double),
        ("outlier_threshold", c_double),
        ("outlier_min_distance", c_double),
        ("outlier_radius", c_double),
        ("smoothing_noise_level", c_double),
        ("smoothing_window", c_double),
        ("clean_meshes", c_uint32),
        ("bridge_distance", c_double),
        ("mesh_vertex_samples", c_uint32),
        ("sigma_dispersion", c_double),
        ("feature_max_relative_noise", c_double),
        ("feature_max_noise_scale", c_double),
        ("auto_max_samples", c_uint64),
        ("min_feature_agreement", c_double),
    ]


class Curvature(Structure):
    """``gisd_curvature``."""

    _fields_ = [
        ("k1", c_double),
        ("k2", c_double),
        ("dir1", c_double * 3),
        ("dir2", c_double * 3),
        ("normal", c_double * 3),
        ("crease", c_double),
        ("gaussian", c_double),
    ]


class FeatureVertex(Structure):
    """``gisd_feature_vertex``."""

    _fields_ = [
        ("position", c_double * 3),
        ("normal", c_double * 3),
        ("kind", c_int),
        ("sign", c_int32),
        ("sample", c_uint32),
    ]


class FeatureEdge(Structure):
    """``gisd_feature_edge``."""

    _fields_ = [
        ("from", c_uint32),
        ("to", c_uint32),
        ("length", c_double),
        ("curvature", c_double),
        ("tangent_from", c_double * 3),
        ("tangent_to", c_double * 3),
        ("polyline_offset", c_size_t),
        ("polyline_count", c_size_t),
    ]


#: ``gisd_progress_fn``: int (*)(gisd_stage stage, double fraction, void *user_data).
PROGRESS_FN = CFUNCTYPE(c_int, c_int, c_double, c_void_p)

_P = POINTER
_PROTOTYPES = {
    "gisd_version": (c_char_p, []),
    "gisd_last_error_message": (c_char_p, []),
    "gisd_status_name": (c_char_p, [c_int]),
    "gisd_selftest_panic": (c_int, []),
    "gisd_surface_from_points": (c_int, [_P(c_double), _P(c_double), c_size_t, _P(c_void_p)]),
    "gisd_surface_from_mesh": (
        c_int,
        [_P(c_double), c_size_t, _P(c_uint32), c_size_t, _P(c_void_p)],
    ),
    "gisd_surface_free": (None, [c_void_p]),
    "gisd_surface_vertex_count": (c_size_t, [c_void_p]),
    "gisd_surface_triangle_count": (c_size_t, [c_void_p]),
    "gisd_params_default": (c_int, [c_int, _P(Params)]),
    "gisd_analysis_new": (c_int, [c_void_p, _P(Params), _P(c_void_p)]),
    "gisd_analysis_run": (c_int, [c_void_p, c_int, PROGRESS_FN, c_void_p]),
    "gisd_analysis_free": (None, [c_void_p]),
    "gisd_analysis_scale": (c_double, [c_void_p]),
    "gisd_analysis_sample_count": (c_size_t, [c_void_p]),
    "gisd_analysis_samples": (
        c_int,
        [c_void_p, _P(_P(c_double)), _P(_P(c_double)), _P(c_size_t)],
    ),
    "gisd_analysis_vertex_to_sample": (c_int, [c_void_p, _P(_P(c_uint32)), _P(c_size_t)]),
    "gisd_analysis_vertex_curvature": (c_int, [c_void_p, _P(_P(Curvature)), _P(c_size_t)]),
    "gisd_analysis_sample_curvature": (c_int, [c_void_p, _P(_P(Curvature)), _P(c_size_t)]),
    "gisd_analysis_stage_time": (c_int, [c_void_p, c_int, _P(c_double)]),
    "gisd_analysis_feature_vertices": (
        c_int,
        [c_void_p, _P(_P(FeatureVertex)), _P(c_size_t)],
    ),
    "gisd_analysis_feature_edges": (c_int, [c_void_p, _P(_P(FeatureEdge)), _P(c_size_t)]),
    "gisd_analysis_feature_polylines": (c_int, [c_void_p, _P(_P(c_double)), _P(c_size_t)]),
    "gisd_analysis_symmetry_count": (c_size_t, [c_void_p]),
    "gisd_analysis_instance_count": (c_size_t, [c_void_p, c_size_t]),
    "gisd_analysis_symmetry_score": (c_int, [c_void_p, c_size_t, _P(c_double)]),
    "gisd_analysis_instance": (
        c_int,
        [c_void_p, c_size_t, c_size_t, _P(c_uint32), _P(c_double)],
    ),
    "gisd_analysis_instance_vertices": (
        c_int,
        [c_void_p, c_size_t, c_size_t, _P(_P(c_uint32)), _P(c_size_t)],
    ),
    "gisd_analysis_instance_deform": (
        c_int,
        [c_void_p, c_size_t, c_size_t, _P(c_double), c_size_t, _P(c_double)],
    ),
    "gisd_analysis_transfer": (
        c_int,
        [c_void_p, c_size_t, c_size_t, c_size_t, _P(c_double), c_size_t, _P(c_double)],
    ),
    "gisd_analysis_transfer_with_progress": (
        c_int,
        [
            c_void_p,
            c_size_t,
            c_size_t,
            c_size_t,
            _P(c_double),
            c_size_t,
            _P(c_double),
            PROGRESS_FN,
            c_void_p,
        ],
    ),
}


def _candidates():
    """Where libgisd is looked for, in order."""
    explicit = os.environ.get("GISD_LIBRARY")
    if explicit:
        yield explicit
        return
    here = Path(__file__).resolve().parent
    # Shipped inside the package, or this source tree's cargo build.
    yield here / "libgisd.so"
    yield here.parents[2] / "target" / "release" / "libgisd.so"
    found = ctypes.util.find_library("gisd")
    if found:
        yield found


def load():
    """Loads libgisd and declares every function's prototype.

    Looks at ``$GISD_LIBRARY`` (a path; used alone when set), then ``libgisd.so`` inside
    this package, then this source tree's ``target/release/libgisd.so``, then the system's
    library path (``ctypes.util.find_library``).
    """
    tried = []
    for candidate in _candidates():
        path = str(candidate)
        if os.sep in path and not os.path.exists(path):
            tried.append(path)
            continue
        try:
            lib = ctypes.CDLL(path)
            break
        except OSError as e:
            tried.append(f"{path} ({e})")
    else:
        raise ImportError(
            "gisd: cannot load libgisd (set GISD_LIBRARY to its path); tried: " + ", ".join(tried)
        )
    for name, (restype, argtypes) in _PROTOTYPES.items():
        function = getattr(lib, name)
        function.restype = restype
        function.argtypes = argtypes
    return lib


lib = load()
