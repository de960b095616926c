"""gisd — generalized intrinsic symmetry detection (Berner et al.) from Python.

A thin layer over the C library ``libgisd`` (through ctypes), with numpy arrays in and out::

    import gisd
    c = gisd.curvature(points)                 # (N, 3) points -> per-point curvature
    a = gisd.Analysis(vertices, triangles, preset="isometric", scale=0.01)
    a.run("features", progress=lambda stage, fraction: print(stage.name, fraction))
    a.vertex_curvature.k1                      # (V,) principal curvature, 1/model units
    a.feature_graph.edges                      # (E, 2) feature-graph edges
    a.run("symmetries"); a.symmetries[0].instances[1].vertices  # dense symmetries

Conventions (those of ``gisd.h``): coordinates are float64 in model units; triangles are
0-based vertex indices, counter-clockwise seen from outside; normals point outward;
curvature is positive where the surface bends away from its normal (+1/R on a sphere), with
|k1| >= |k2|. Lengths in the parameters marked "in ε" are multiples of the analysis scale.

Errors raise :class:`GisdError` subclasses carrying the library's message. Arrays the
library returns are read-only views into the analysis (no copy); they keep the analysis
alive. The library's work runs without the GIL, parallelised over ``threads`` workers.

The shared library is found through ``$GISD_LIBRARY``, next to this package, in this source
tree's ``target/release``, or on the system's library path.
"""

import ctypes
import enum
import threading
from dataclasses import dataclass
from typing import Callable, List, Optional

import numpy as np

from . import _lib

_c = _lib.lib

#: Version of the loaded library, e.g. "0.1.0".
__version__ = _c.gisd_version().decode()

__all__ = [
    "Analysis",
    "Cancelled",
    "FeatureGraph",
    "FeatureKind",
    "GisdError",
    "InternalError",
    "InvalidArgument",
    "InvalidGeometry",
    "Instance",
    "NotReady",
    "OutOfMemory",
    "Preset",
    "Stage",
    "Symmetry",
    "curvature",
    "default_params",
]


class Stage(enum.IntEnum):
    """The pipeline's stages, in order (``gisd_stage``)."""

    SAMPLES = 0  #: sampling, normals, resampling, topology graph
    CURVATURE = 1  #: MLS curvature per sample and per input vertex
    FEATURES = 2  #: feature lines (or curvature peaks) and the feature graph
    MATCHING = 3  #: graph matching: discrete symmetries
    SYMMETRIES = 4  #: deformable alignment and region growing: dense symmetries


class Preset(enum.IntEnum):
    """Parameter presets (``gisd_preset``)."""

    GENERALIZED = 0  #: crease features, general smooth deformations
    ISOMETRIC = 1  #: crease features, strict tolerances: rigid and near-isometric parts
    INTRINSIC = 2  #: Gaussian-curvature peaks, strict tolerances: purely intrinsic


class FeatureKind(enum.IntEnum):
    """What a feature-graph vertex is (``gisd_feature_kind``)."""

    CROSSING = 0  #: three or more crease lines meet
    DEAD_END = 1  #: a crease line ends
    PEAK = 2  #: a Gaussian-curvature peak (the intrinsic preset)


# ---- errors -----------------------------------------------------------------------------


class GisdError(Exception):
    """A failed gisd call: ``status`` is the ``gisd_status`` value, the message the
    library's (``gisd_last_error_message``)."""

    status = None

    def __init__(self, message, status=None):
        super().__init__(message)
        if status is not None:
            self.status = status


class InvalidArgument(GisdError, ValueError):
    """GISD_STATUS_INVALID_ARGUMENT: a bad argument, parameter or stage."""

    status = 1


class InvalidGeometry(GisdError, ValueError):
    """GISD_STATUS_INVALID_GEOMETRY: NaN/Inf, too few points, degenerate input."""

    status = 2


class Cancelled(GisdError):
    """GISD_STATUS_CANCELLED: the progress callback cancelled the run."""

    status = 3


class OutOfMemory(GisdError, MemoryError):
    """GISD_STATUS_OUT_OF_MEMORY."""

    status = 4


class InternalError(GisdError):
    """GISD_STATUS_INTERNAL: a bug in gisd (e.g. a caught panic)."""

    status = 5


class NotReady(GisdError):
    """GISD_STATUS_NOT_READY: a result read before the stage producing it ran."""

    status = 6


_ERRORS = {
    e.status: e
    for e in (InvalidArgument, InvalidGeometry, Cancelled, OutOfMemory, InternalError, NotReady)
}


def _check(status):
    """Raises the exception of a non-OK ``gisd_status`` with the library's message."""
    if status != 0:
        message = _c.gisd_last_error_message().decode(errors="replace")
        raise _ERRORS.get(status, GisdError)(message, status)


# ---- parameters -------------------------------------------------------------------------

# The settable fields; feature_scale_count is set through feature_scales.
_PARAM_TYPES = {
    name: ctype
    for name, ctype in _lib.Params._fields_
    if name not in ("struct_size", "preset", "feature_scale_count")
}
_PARAM_NAMES = list(_PARAM_TYPES)


def _member(kind, value):
    """The member of the IntEnum ``kind`` given as a member, its value or its name
    (case-insensitive); :class:`InvalidArgument` otherwise."""
    try:
        return kind[value.upper()] if isinstance(value, str) else kind(value)
    except (KeyError, ValueError):
        names = ", ".join(m.name.lower() for m in kind)
        raise InvalidArgument(
            f"unknown {kind.__name__.lower()} {value!r} (expected one of {names})"
        ) from None


def _preset(preset):
    """A :class:`Preset` from a Preset, its value or its name."""
    return _member(Preset, preset)


def _stage(stage):
    """A :class:`Stage` from a Stage, its value or its name."""
    return _member(Stage, stage)


def _make_params(preset, overrides):
    """The C parameters of ``preset`` with ``overrides`` (field name -> value) applied."""
    params = _lib.Params()
    _check(_c.gisd_params_default(_preset(preset), ctypes.byref(params)))
    # The library writes its own struct size; this binding knows only its own fields, the
    # rest keep the preset's defaults (the struct's versioning rule).
    params.struct_size = ctypes.sizeof(_lib.Params)
    for name, value in overrides.items():
        if name not in _PARAM_NAMES:
            raise TypeError(f"unknown gisd parameter {name!r}")
        if name == "feature_scales":
            scales = np.asarray(value, dtype=np.float64).reshape(-1)
            if not 1 <= scales.size <= _lib.GISD_MAX_FEATURE_SCALES:
                raise InvalidArgument(
                    f"feature_scales: 1 to {_lib.GISD_MAX_FEATURE_SCALES} values, got {scales.size}"
                )
            params.feature_scales[:] = list(scales) + [0.0] * (
                _lib.GISD_MAX_FEATURE_SCALES - scales.size
            )
            params.feature_scale_count = scales.size
            continue
        setattr(params, name, _field_value(name, value))
    return params


def _field_value(name, value):
    """``value`` checked for the C field ``name``: integer fields take integers in their
    range (ctypes would wrap them silently), the others any real number (the library
    checks the ranges, and names the field in its message)."""
    ctype = _PARAM_TYPES[name]
    if issubclass(ctype, ctypes.c_double):
        try:
            return float(value)
        except (TypeError, ValueError):
            raise InvalidArgument(f"parameter {name}: {value!r} is not a number") from None
    bits = 8 * ctypes.sizeof(ctype)
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, np.integer))
        or not (0 <= value < 2**bits)
    ):
        raise InvalidArgument(
            f"parameter {name}: {value!r} is not an integer in [0, 2**{bits} - 1]"
        )
    return int(value)


def default_params(preset="generalized"):
    """The parameters of ``preset`` as a dict (field name -> default); every key may be
    passed to :class:`Analysis` and :func:`curvature` as a keyword argument. Units and
    meanings are those of ``gisd_params`` in ``gisd.h``."""
    params = _make_params(preset, {})
    out = {}
    for name in _PARAM_NAMES:
        value = getattr(params, name)
        if name == "feature_scales":
            value = list(value)[: params.feature_scale_count]
        out[name] = value
    return out


# ---- arrays -----------------------------------------------------------------------------


def _points(values, what):
    """``values`` as a C-contiguous float64 (N, 3) array."""
    array = np.ascontiguousarray(values, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise InvalidArgument(f"{what}: expected an (N, 3) array, got shape {array.shape}")
    return array


def _triangles(values):
    """``values`` as a C-contiguous uint32 (T, 3) array of non-negative integers."""
    array = np.asarray(values)
    if array.ndim != 2 or array.shape[1] != 3:
        raise InvalidArgument(f"triangles: expected a (T, 3) array, got shape {array.shape}")
    if array.size and not np.issubdtype(array.dtype, np.integer):
        raise InvalidArgument(f"triangles: expected integer indices, got {array.dtype}")
    if array.size and (array.min() < 0 or array.max() > np.iinfo(np.uint32).max):
        raise InvalidArgument("triangles: indices must be in [0, 2**32 - 1]")
    return np.ascontiguousarray(array, dtype=np.uint32)


def _as_ptr(array, ctype):
    return array.ctypes.data_as(ctypes.POINTER(ctype))


def _view(owner, pointer, count, ctype, shape):
    """A read-only numpy view of ``count`` records of ``ctype`` at ``pointer``, in
    ``shape``, that keeps ``owner`` alive."""
    if count == 0:
        return np.zeros(shape, dtype=np.dtype(ctype)).view(type=np.ndarray)
    buffer = (ctype * count).from_address(ctypes.addressof(pointer.contents))
    array = np.frombuffer(buffer, dtype=np.dtype(ctype)).reshape(shape)
    array.flags.writeable = False
    # np.frombuffer keeps `buffer` alive; `buffer` keeps the analysis alive.
    buffer._gisd_owner = owner
    return array


# ---- results ----------------------------------------------------------------------------


@dataclass(frozen=True)
class FeatureGraph:
    """The feature graph of an analysis (copies; index arrays are int64).

    Vertices ``i`` in ``range(len(kinds))``, edges ``e`` in ``range(len(edges))``."""

    #: (F, 3) vertex positions, model units.
    positions: np.ndarray
    #: (F, 3) unit outward surface normals at the vertices.
    normals: np.ndarray
    #: (F,) :class:`FeatureKind` values.
    kinds: np.ndarray
    #: (F,) +1 elliptic / -1 hyperbolic peaks, 0 for crossings and dead ends.
    signs: np.ndarray
    #: (F,) index of the sample each vertex sits at.
    samples: np.ndarray
    #: (E, 2) start and end vertex of each edge.
    edges: np.ndarray
    #: (E,) length along each edge's line, model units.
    lengths: np.ndarray
    #: (E,) mean signed geodesic curvature, 1/model units (positive = turning left).
    curvatures: np.ndarray
    #: (E, 2, 3) unit tangents at the start and end vertex, pointing into the edge.
    tangents: np.ndarray
    #: per edge, its polyline as an (n, 3) array from start to end vertex.
    polylines: List[np.ndarray]


@dataclass(frozen=True)
class Instance:
    """One instance of a dense symmetry."""

    #: (n,) int64 input-vertex indices, ascending.
    vertices: np.ndarray
    #: True when the instance is a mirror image of the urshape.
    mirrored: bool
    #: RMS point-to-plane distance of the urshape mapped onto it, model units (0 for the
    #: start instance).
    residual: float


@dataclass(frozen=True)
class Symmetry:
    """One dense symmetry: instances of one urshape (instance 0 is the start instance, from
    which the urshape was cut; the instances are disjoint)."""

    #: Score of the matched set it grew from (> 0; higher is more significant).
    score: float
    #: Its instances, at least 2.
    instances: List[Instance]


def _progress_fn(progress, error):
    """A ``gisd_progress_fn`` calling ``progress(stage, fraction)``: a true return cancels;
    an exception cancels too and is appended to ``error``, for re-raising after the C call
    returns. NULL when ``progress`` is None."""
    if progress is None:
        return _lib.PROGRESS_FN()

    def bridge(stage, fraction, _user_data):
        try:
            return 1 if progress(Stage(stage), fraction) else 0
        except BaseException as e:  # re-raised after the C call returns
            error.append(e)
            return 1

    return _lib.PROGRESS_FN(bridge)


class Analysis:
    """One analysis of one surface with one parameter set (``gisd_analysis``).

    ``vertices``: (V, 3) points or mesh vertices, model units. ``triangles``: (T, 3) vertex
    indices for a mesh, None for a point cloud. ``normals``: (V, 3) outward normals of a
    point cloud, or None (then estimated). ``preset``: a :class:`Preset` or its name.
    Keyword arguments override parameters by their ``gisd_params`` names (see
    :func:`default_params`), e.g. ``scale=0.02, threads=1``.

    The input is copied. Raises :class:`InvalidGeometry` or :class:`InvalidArgument` for
    bad input, with the library's message. One analysis may be read from several threads;
    :meth:`run` excludes every other use of it while it runs.
    """

    def __init__(self, vertices, triangles=None, *, normals=None, preset="generalized", **params):
        xyz = _points(vertices, "vertices")
        c_params = _make_params(preset, params)
        surface = ctypes.c_void_p()
        if triangles is None:
            n = None if normals is None else _points(normals, "normals")
            if n is not None and n.shape != xyz.shape:
                raise InvalidArgument(f"normals: shape {n.shape} differs from {xyz.shape}")
            _check(
                _c.gisd_surface_from_points(
                    _as_ptr(xyz, ctypes.c_double),
                    None if n is None else _as_ptr(n, ctypes.c_double),
                    xyz.shape[0],
                    ctypes.byref(surface),
                )
            )
        else:
            if normals is not None:
                raise InvalidArgument("normals: only for point clouds (meshes get their own)")
            tri = _triangles(triangles)
            _check(
                _c.gisd_surface_from_mesh(
                    _as_ptr(xyz, ctypes.c_double),
                    xyz.shape[0],
                    _as_ptr(tri, ctypes.c_uint32),
                    tri.shape[0],
                    ctypes.byref(surface),
                )
            )
        handle = ctypes.c_void_p()
        try:
            _check(_c.gisd_analysis_new(surface, ctypes.byref(c_params), ctypes.byref(handle)))
        finally:
            # The analysis shares the surface's data: the surface can go now.
            _c.gisd_surface_free(surface)
        self._handle = handle
        self._vertex_count = xyz.shape[0]
        self._lock = threading.RLock()
        self._running = False

    def __del__(self):
        handle = getattr(self, "_handle", None)
        if handle:
            _c.gisd_analysis_free(handle)

    def run(self, until="features", progress: Optional[Callable[[Stage, float], object]] = None):
        """Runs every stage up to and including ``until`` (a :class:`Stage` or its name)
        that has not run yet; returns ``self``.

        ``progress(stage, fraction)`` is called on this thread with the :class:`Stage` and
        the fraction of it done (0 to 1, 1.0 when a stage ends); returning a true value
        cancels the run, which then raises :class:`Cancelled`. An exception raised by
        ``progress`` cancels the run too and propagates from here. After a cancellation
        or an error the completed stages are kept, and ``run`` may be called again.
        Stages not implemented by the loaded library raise :class:`InvalidArgument`.
        """
        until = _stage(until)
        error = []
        callback = _progress_fn(progress, error)
        with self._lock:
            if self._running:
                raise RuntimeError("gisd.Analysis.run: called from its own progress callback")
            self._running = True
            try:
                status = _c.gisd_analysis_run(self._handle, until, callback, None)
            finally:
                self._running = False
        if error:
            raise error[0]
        _check(status)
        return self

    def _get(self, function, ctype, *outputs):
        """Calls an array accessor ``function(analysis, &data..., &count)``."""
        with self._lock:
            if self._running:
                raise RuntimeError("gisd.Analysis: results read from its own progress callback")
            pointers = [ctypes.POINTER(t)() for t in (ctype, *outputs)]
            count = ctypes.c_size_t()
            _check(
                function(self._handle, *(ctypes.byref(p) for p in pointers), ctypes.byref(count))
            )
        return pointers, count.value

    @property
    def scale(self) -> float:
        """ε, the analysis scale, model units (given, or chosen from the input)."""
        return _c.gisd_analysis_scale(self._handle)

    @property
    def vertex_count(self) -> int:
        """Number of input vertices (points)."""
        return self._vertex_count

    @property
    def sample_count(self) -> int:
        """Number of samples; 0 before the samples stage."""
        return _c.gisd_analysis_sample_count(self._handle)

    @property
    def samples(self):
        """``(positions, normals)``: two (S, 3) arrays, model units and unit outward
        normals. Raises :class:`NotReady` before the samples stage."""
        (xyz, normals), n = self._get(_c.gisd_analysis_samples, ctypes.c_double, ctypes.c_double)
        return (
            _view(self, xyz, 3 * n, ctypes.c_double, (n, 3)),
            _view(self, normals, 3 * n, ctypes.c_double, (n, 3)),
        )

    @property
    def vertex_to_sample(self) -> np.ndarray:
        """(V,) uint32: the nearest sample of each input vertex."""
        (p,), n = self._get(_c.gisd_analysis_vertex_to_sample, ctypes.c_uint32)
        return _view(self, p, n, ctypes.c_uint32, (n,))

    @property
    def vertex_curvature(self) -> np.recarray:
        """Curvature at each input vertex (fitted at the vertex itself), as a record array
        with fields ``k1``, ``k2`` (V,), 1/model units; ``dir1``, ``dir2``, ``normal``
        (V, 3) unit vectors; ``crease`` (V,) dimensionless; ``gaussian`` (V,), 1/model
        units². Raises :class:`NotReady` before the curvature stage."""
        return self._curvature(_c.gisd_analysis_vertex_curvature)

    @property
    def sample_curvature(self) -> np.recarray:
        """As :attr:`vertex_curvature`, at each sample."""
        return self._curvature(_c.gisd_analysis_sample_curvature)

    def _curvature(self, function):
        (p,), n = self._get(function, _lib.Curvature)
        return _view(self, p, n, _lib.Curvature, (n,)).view(np.recarray)

    @property
    def feature_graph(self) -> FeatureGraph:
        """The feature graph (:class:`FeatureGraph`). Raises :class:`NotReady` before the
        features stage."""
        (v,), nv = self._get(_c.gisd_analysis_feature_vertices, _lib.FeatureVertex)
        (e,), ne = self._get(_c.gisd_analysis_feature_edges, _lib.FeatureEdge)
        (p,), npts = self._get(_c.gisd_analysis_feature_polylines, ctypes.c_double)
        vertices = _view(self, v, nv, _lib.FeatureVertex, (nv,))
        edges = _view(self, e, ne, _lib.FeatureEdge, (ne,))
        points = _view(self, p, 3 * npts, ctypes.c_double, (npts, 3))
        offsets = edges["polyline_offset"].astype(np.int64)
        counts = edges["polyline_count"].astype(np.int64)
        return FeatureGraph(
            positions=vertices["position"].copy(),
            normals=vertices["normal"].copy(),
            kinds=vertices["kind"].astype(np.int64),
            signs=vertices["sign"].astype(np.int64),
            samples=vertices["sample"].astype(np.int64),
            edges=np.stack([edges["from"], edges["to"]], axis=1).astype(np.int64).reshape(-1, 2),
            lengths=edges["length"].copy(),
            curvatures=edges["curvature"].copy(),
            tangents=np.stack([edges["tangent_from"], edges["tangent_to"]], axis=1).reshape(
                -1, 2, 3
            ),
            polylines=[points[o : o + c].copy() for o, c in zip(offsets, counts)],
        )

    @property
    def symmetries(self) -> List[Symmetry]:
        """The dense symmetries, best first (:class:`Symmetry` with its :class:`Instance`
        s; copies). Empty before the symmetries stage or when none was found."""
        result = []
        with self._lock:
            if self._running:
                raise RuntimeError("gisd.Analysis: results read from its own progress callback")
            for s in range(_c.gisd_analysis_symmetry_count(self._handle)):
                score = ctypes.c_double()
                _check(_c.gisd_analysis_symmetry_score(self._handle, s, ctypes.byref(score)))
                instances = []
                for i in range(_c.gisd_analysis_instance_count(self._handle, s)):
                    mirrored = ctypes.c_uint32()
                    residual = ctypes.c_double()
                    _check(
                        _c.gisd_analysis_instance(
                            self._handle, s, i, ctypes.byref(mirrored), ctypes.byref(residual)
                        )
                    )
                    p = ctypes.POINTER(ctypes.c_uint32)()
                    n = ctypes.c_size_t()
                    _check(
                        _c.gisd_analysis_instance_vertices(
                            self._handle, s, i, ctypes.byref(p), ctypes.byref(n)
                        )
                    )
                    vertices = _view(self, p, n.value, ctypes.c_uint32, (n.value,))
                    instances.append(
                        Instance(vertices.astype(np.int64), bool(mirrored.value), residual.value)
                    )
                result.append(Symmetry(score.value, instances))
        return result

    def deform(self, symmetry: int, instance: int, points) -> np.ndarray:
        """The deformation mapping the urshape of ``symmetry`` onto its instance
        ``instance``, applied to ``points`` ((N, 3), model units): a new (N, 3) array.
        Defined everywhere (constant continuation far from the urshape); instance 0's is
        the identity. Raises :class:`NotReady` before the symmetries stage and
        :class:`InvalidArgument` for an index out of range or a bad shape."""
        xyz = _points(points, "points")
        if symmetry < 0 or instance < 0:
            raise InvalidArgument("deform: symmetry and instance must be >= 0")
        out = np.empty_like(xyz)
        with self._lock:
            if self._running:
                raise RuntimeError("gisd.Analysis: deform called from its own progress callback")
            _check(
                _c.gisd_analysis_instance_deform(
                    self._handle,
                    symmetry,
                    instance,
                    _as_ptr(xyz, ctypes.c_double),
                    xyz.shape[0],
                    _as_ptr(out, ctypes.c_double),
                )
            )
        return out

    def transfer(
        self,
        symmetry: int,
        values,
        target: int,
        source: int = 0,
        progress: Optional[Callable[[Stage, float], object]] = None,
    ) -> np.ndarray:
        """Carries per-vertex ``values`` of instance ``source`` of ``symmetry`` (an array
        whose first axis follows ``symmetries[symmetry].instances[source].vertices``; any
        further axes, e.g. RGB, travel together) over to instance ``target``: returns the
        values on the target's vertices, in their order, as a float64 array of shape
        ``(target vertices, *values.shape[1:])``.

        Computed by the library (``gisd_analysis_transfer``, k-d trees, O(n log n)): each
        target vertex is pulled back through the target's deformation into the urshape,
        pushed through the source's, and takes the values of the nearest source vertex
        unchanged (never a blend, so labels stay labels and ``source == target`` copies).
        Target vertices farther than ε from the deformed urshape, or whose spot lies farther
        than ε from every source vertex, get NaN. Raises :class:`NotReady` before the
        symmetries stage and :class:`InvalidArgument` for an index out of range, a row
        count other than the source's vertex count, or non-finite values.

        ``progress(stage, fraction)``, when given, is called on this thread with
        ``Stage.SYMMETRIES`` and the fraction of this transfer done (0 to 1.0)
        (``gisd_analysis_transfer_with_progress``); returning a true value, or raising,
        cancels the transfer as in :meth:`run` (:class:`Cancelled`; the analysis is
        unchanged).
        """
        if symmetry < 0 or source < 0 or target < 0:
            raise InvalidArgument("transfer: symmetry and instances must be >= 0")
        values = np.ascontiguousarray(values, dtype=np.float64)
        if values.ndim == 0:
            raise InvalidArgument("transfer: values must have one row per source vertex")
        dim = int(np.prod(values.shape[1:], dtype=np.int64))
        if dim == 0:
            raise InvalidArgument(
                f"transfer: values need at least one number per vertex, got shape {values.shape}"
            )
        with self._lock:
            if self._running:
                raise RuntimeError("gisd.Analysis: transfer called from its own progress callback")
            counts = []
            for instance in (source, target):
                p = ctypes.POINTER(ctypes.c_uint32)()
                n = ctypes.c_size_t()
                _check(
                    _c.gisd_analysis_instance_vertices(
                        self._handle, symmetry, instance, ctypes.byref(p), ctypes.byref(n)
                    )
                )
                counts.append(n.value)
            if values.shape[0] != counts[0]:
                raise InvalidArgument(
                    f"transfer: values have {values.shape[0]} rows, instance {source} has "
                    f"{counts[0]} vertices"
                )
            out = np.empty((counts[1],) + values.shape[1:], dtype=np.float64)
            arguments = (
                self._handle,
                symmetry,
                source,
                target,
                _as_ptr(values, ctypes.c_double),
                dim,
                _as_ptr(out, ctypes.c_double),
            )
            if progress is None:
                status = _c.gisd_analysis_transfer(*arguments)
            else:
                error = []
                callback = _progress_fn(progress, error)
                self._running = True
                try:
                    status = _c.gisd_analysis_transfer_with_progress(*arguments, callback, None)
                finally:
                    self._running = False
                if error:
                    raise error[0]
            _check(status)
        return out

    def stage_time(self, stage) -> float:
        """Wall-clock milliseconds ``stage`` took; :class:`NotReady` before it ran."""
        ms = ctypes.c_double()
        with self._lock:
            _check(_c.gisd_analysis_stage_time(self._handle, _stage(stage), ctypes.byref(ms)))
        return ms.value


def curvature(points, normals=None, scale=None, **params) -> np.recarray:
    """Curvature at each of ``points`` ((N, 3), model units), fitted on the point cloud
    itself at scale ``scale`` (model units; None = automatic, from the point spacing).

    ``normals``: (N, 3) outward normals, or None to estimate them (consistently oriented,
    but the global orientation then follows the estimate). Other keyword arguments override
    parameters (see :func:`default_params`). Returns a record array with fields ``k1``,
    ``k2``, ``dir1``, ``dir2``, ``normal``, ``crease``, ``gaussian`` (see
    :attr:`Analysis.vertex_curvature`).
    """
    if scale is not None:
        params["scale"] = scale
    analysis = Analysis(points, normals=normals, **params)
    return analysis.run(Stage.CURVATURE).vertex_curvature
