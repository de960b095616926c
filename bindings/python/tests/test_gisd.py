"""Tests of the Python binding against analytic shapes and the C header.

Run by scripts/test-python.sh (``python -m pytest bindings/python/tests``).
"""

import ctypes
import gc
import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

import gisd
from gisd import _lib

ROOT = Path(__file__).resolve().parents[3]
HEADER = ROOT / "include" / "gisd.h"


def fibonacci_sphere(n):
    """n nearly uniform points on the unit sphere (their own outward normals)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    t = np.pi * (1.0 + 5.0**0.5) * i
    return np.column_stack([r * np.cos(t), r * np.sin(t), z])


def torus(major, minor, nu, nv):
    """A closed torus mesh around z on an nu x nv grid, counter-clockwise from outside;
    also returns each vertex's tube angle v."""
    u = 2 * np.pi * np.arange(nu) / nu
    v = 2 * np.pi * np.arange(nv) / nv
    uu, vv = np.meshgrid(u, v, indexing="ij")
    rho = major + minor * np.cos(vv)
    xyz = np.stack([rho * np.cos(uu), rho * np.sin(uu), minor * np.sin(vv)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = i * nv + j
    b = (i + 1) % nu * nv + j
    c = (i + 1) % nu * nv + (j + 1) % nv
    d = i * nv + (j + 1) % nv
    triangles = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    return xyz, triangles, vv.reshape(-1)


@pytest.fixture(scope="module")
def torus_mesh():
    return torus(1.0, 0.3, 200, 64)


# ---- the binding agrees with the C library and its header ------------------------------


def test_version_is_cargo_toml_s():
    cargo = (ROOT / "Cargo.toml").read_text()
    version = re.search(r'^version = "([^"]+)"', cargo, re.MULTILINE).group(1)
    assert gisd.__version__ == version
    pyproject = (ROOT / "bindings" / "python" / "pyproject.toml").read_text()
    assert re.search(r'^version = "([^"]+)"', pyproject, re.MULTILINE).group(1) == version


C_TYPES = {
    "double": ctypes.c_double,
    "uint32_t": ctypes.c_uint32,
    "int32_t": ctypes.c_int32,
    "uint64_t": ctypes.c_uint64,
    "size_t": ctypes.c_size_t,
}


def header_struct(name):
    """The fields of `typedef struct name { ... } name;` in gisd.h as (name, ctype)."""
    text = HEADER.read_text()
    macros = dict(re.findall(r"#define (\w+) (\d+)", text))
    body = re.search(rf"typedef struct {name} \{{(.*?)\}} {name};", text, re.DOTALL).group(1)
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.DOTALL)
    fields = []
    for declaration in filter(None, (d.strip() for d in body.split(";"))):
        match = re.fullmatch(r"(?:enum )?(\w+) (\w+)(?:\[(\w+)\])?", " ".join(declaration.split()))
        type_name, field, length = match.groups()
        ctype = C_TYPES.get(type_name, ctypes.c_int)  # enums are ints
        if length:
            ctype = ctype * int(macros.get(length, length))
        fields.append((field, ctype))
    return fields


def same_fields(ours, theirs):
    def key(fields):
        return [(n, ctypes.sizeof(t), getattr(t, "_length_", 1)) for n, t in fields]

    return key(ours) == key(theirs)


@pytest.mark.skipif(not HEADER.exists(), reason="not in gisd's source tree")
@pytest.mark.parametrize(
    "c_name, struct",
    [
        ("gisd_curvature", _lib.Curvature),
        ("gisd_feature_vertex", _lib.FeatureVertex),
        ("gisd_feature_edge", _lib.FeatureEdge),
    ],
)
def test_records_match_the_header(c_name, struct):
    assert same_fields(struct._fields_, header_struct(c_name))


@pytest.mark.skipif(not HEADER.exists(), reason="not in gisd's source tree")
def test_params_are_a_version_of_the_header_s():
    # gisd_params only grows at its end, and a caller passes the size it knows: the
    # binding's fields must be a prefix of the header's.
    ours = _lib.Params._fields_
    assert same_fields(ours, header_struct("gisd_params")[: len(ours)])
    # The library's own size is at least the binding's.
    params = _lib.Params()
    assert gisd._c.gisd_params_default(0, ctypes.byref(params)) == 0
    assert params.struct_size >= ctypes.sizeof(_lib.Params)


def test_default_params_are_accepted_back():
    generalized = gisd.default_params()
    assert generalized == gisd.default_params(gisd.Preset.GENERALIZED)
    assert generalized["feature_scales"] == [1.0]
    unit = fibonacci_sphere(500)
    for preset in gisd.Preset:
        params = gisd.default_params(preset.name.lower())
        assert params.keys() == generalized.keys()
        params["scale"] = 0.3
        assert gisd.Analysis(unit, preset=preset, **params).scale == 0.3


# ---- numbers ----------------------------------------------------------------------------


@pytest.mark.parametrize("radius", [0.5, 2.0])
def test_curvature_of_a_sphere_is_one_over_its_radius(radius):
    unit = fibonacci_sphere(8000)
    c = gisd.curvature(radius * unit, normals=unit)
    assert c.shape == (8000,)
    # The fit's bias at the automatic scale (ε ≈ 0.1 R here) is about 0.7% of 1/R; 2%
    # allows for it on every point, 1% for the median.
    assert np.allclose(c.k1, 1 / radius, rtol=0.02)
    assert np.allclose(c.k2, 1 / radius, rtol=0.02)
    assert abs(np.median(c.k1) * radius - 1) < 0.01
    assert np.allclose(c.gaussian, 1 / radius**2, rtol=0.05)  # the second, coarser fit
    # Unit frames, with the outward normal (1e-9: normalisation rounding only).
    assert np.allclose(np.linalg.norm(c.dir1, axis=1), 1, atol=1e-9)
    assert np.allclose(np.cross(c.dir1, c.dir2), c.normal, atol=1e-9)
    assert np.all(np.einsum("ij,ij->i", c.normal, unit) > 0.999)


def test_curvature_without_normals_is_consistently_oriented():
    unit = fibonacci_sphere(8000)
    k1 = gisd.curvature(unit).k1
    # Estimated normals all point the same way (the spanning-tree propagation), so the
    # curvature has one sign everywhere; same 2% as above.
    assert np.allclose(np.abs(k1), 1, rtol=0.02)
    assert np.all(np.sign(k1) == np.sign(k1[0]))


def test_explicit_scale_is_used():
    unit = fibonacci_sphere(4000)
    analysis = gisd.Analysis(unit, normals=unit, scale=0.2, min_spacing=0.05).run("samples")
    assert analysis.scale == 0.2
    # A point cloud is its own sample set, less the points closer than min_spacing · ε =
    # 0.01 to a kept one: none, at a spacing of about 0.056.
    assert analysis.sample_count == 4000


def test_mesh_curvature_of_a_torus(torus_mesh):
    xyz, triangles, v = torus_mesh
    analysis = gisd.Analysis(xyz, triangles).run("curvature")
    c = analysis.vertex_curvature
    # Around the tube 1/r; along it cos v / (R + r cos v). The tube's is the larger in
    # magnitude everywhere. 5% of 1/r and 0.08 absolute for the other (at most 0.77): the
    # fit on Phong-sampled triangles at ε ≈ 0.06 stays well inside both (measured 3.5%,
    # 0.06); the median error is a tenth of that.
    assert np.allclose(c.k1, 1 / 0.3, rtol=0.05)
    assert np.allclose(c.k2, np.cos(v) / (1 + 0.3 * np.cos(v)), atol=0.08)
    assert np.median(np.abs(c.k2 - np.cos(v) / (1 + 0.3 * np.cos(v)))) < 0.01
    positions, normals = analysis.samples
    assert positions.shape == normals.shape == (analysis.sample_count, 3)
    # Samples lie on the torus (within the Phong tessellation's deviation from it, far
    # below the 200 x 64 grid's edge length of 0.03).
    rho = np.hypot(positions[:, 0], positions[:, 1])
    assert np.allclose(np.hypot(rho - 1, positions[:, 2]), 0.3, atol=1e-3)
    to_sample = analysis.vertex_to_sample
    assert to_sample.shape == (len(xyz),) and to_sample.max() < analysis.sample_count
    assert analysis.stage_time("samples") >= 0 and analysis.stage_time(gisd.Stage.CURVATURE) >= 0


def test_intrinsic_peaks_of_an_ellipsoid():
    axes = np.array([1.0, 0.6, 0.4])
    unit = fibonacci_sphere(20000)
    normals = unit / axes
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    analysis = gisd.Analysis(unit * axes, normals=normals, preset="intrinsic").run("features")
    g = analysis.feature_graph
    # Gaussian curvature a²/(b²c²) = 17 at (±a, 0, 0), its only maxima (the other axis
    # ends are a saddle and a minimum of K): two elliptic peaks there, 0.02 = two sample
    # spacings.
    assert list(g.kinds) == [gisd.FeatureKind.PEAK] * 2 and list(g.signs) == [1, 1]
    assert np.allclose(np.sort(g.positions[:, 0]), [-1, 1], atol=0.02)
    assert np.allclose(g.positions[:, 1:], 0, atol=0.02)
    # Joined by the geodesic over the thin side: half the (1, 0.4) ellipse, 2.301
    # (Ramanujan); 5% for the polyline through the samples.
    assert g.edges.tolist() == [[0, 1]]
    assert g.lengths[0] == pytest.approx(2.301, rel=0.05)
    line = g.polylines[0]
    assert np.allclose(line[[0, -1]], g.positions[g.edges[0]], atol=1e-12)
    # Unit end tangents in the tangent planes, whose normals are ±x there (0.1: the normal
    # of a peak's sample is within a few degrees of the axis).
    assert np.allclose(np.linalg.norm(g.tangents[0], axis=1), 1, atol=1e-9)
    assert np.all(np.abs(g.tangents[0][:, 0]) < 0.1)


def test_surfaces_without_features_have_an_empty_graph(torus_mesh):
    g = gisd.Analysis(*torus_mesh[:2]).run().feature_graph
    assert g.edges.shape == (0, 2) and g.positions.shape == (0, 3) and g.polylines == []


def test_results_do_not_depend_on_the_thread_count(torus_mesh):
    one = gisd.Analysis(*torus_mesh[:2], threads=1).run("curvature")
    two = gisd.Analysis(*torus_mesh[:2], threads=2).run("curvature")
    assert np.array_equal(one.samples[0], two.samples[0])
    assert np.array_equal(one.vertex_curvature, two.vertex_curvature)


def test_analyses_run_in_parallel_python_threads(torus_mesh):
    # The library runs without the GIL: two analyses on two Python threads at once give
    # what one gives alone.
    from concurrent.futures import ThreadPoolExecutor

    def curvature_k1(_):
        return gisd.Analysis(*torus_mesh[:2], threads=1).run("curvature").vertex_curvature.k1

    alone = curvature_k1(None)
    with ThreadPoolExecutor(max_workers=2) as pool:
        for k1 in pool.map(curvature_k1, range(2)):
            assert np.array_equal(k1, alone)


def test_views_are_read_only_and_keep_the_analysis_alive():
    unit = fibonacci_sphere(2000)
    analysis = gisd.Analysis(unit, normals=unit).run("curvature")
    c = analysis.vertex_curvature
    expected = c.k1.copy()
    with pytest.raises(ValueError):
        c.k1[0] = 0
    del analysis
    gc.collect()
    fibonacci_sphere(2000) * 2  # reuse freed memory, if the analysis had been freed
    assert np.array_equal(c.k1, expected)


# ---- errors -----------------------------------------------------------------------------


def raises(error, match):
    """pytest.raises for a gisd error whose message contains `match`."""
    return pytest.raises(error, match=re.escape(match))


def test_bad_geometry_is_reported_with_the_library_s_message():
    points = fibonacci_sphere(100)
    points[7, 1] = np.nan
    with raises(gisd.InvalidGeometry, "gisd_surface_from_points") as e:
        gisd.curvature(points)
    assert e.value.status == 2 and isinstance(e.value, ValueError)
    with raises(gisd.InvalidGeometry, "gisd_surface_from_points"):
        gisd.curvature(fibonacci_sphere(3))
    line = np.outer(np.arange(50.0), [1, 2, 3])
    with pytest.raises(gisd.InvalidGeometry):
        gisd.Analysis(line).run("samples")
    normals = fibonacci_sphere(100)
    normals[3] = 0
    with raises(gisd.InvalidGeometry, "normal"):
        gisd.curvature(fibonacci_sphere(100), normals=normals)


def test_bad_meshes(torus_mesh):
    xyz, triangles, _ = torus_mesh
    bad = triangles.copy()
    bad[5, 1] = len(xyz)
    with raises(gisd.InvalidGeometry, "gisd_surface_from_mesh"):
        gisd.Analysis(xyz, bad)
    with raises(gisd.InvalidArgument, "integer"):
        gisd.Analysis(xyz, triangles.astype(float))
    with raises(gisd.InvalidArgument, "[0, 2**32 - 1]"):
        gisd.Analysis(xyz, -triangles)
    with raises(gisd.InvalidGeometry, "gisd_surface_from_mesh"):
        gisd.Analysis(xyz, np.zeros((0, 3), dtype=np.uint32))
    with raises(gisd.InvalidArgument, "only for point clouds"):
        gisd.Analysis(xyz, triangles, normals=xyz)


def test_bad_shapes():
    with raises(gisd.InvalidArgument, "(N, 3)"):
        gisd.curvature(np.zeros((10, 2)))
    with raises(gisd.InvalidArgument, "(T, 3)"):
        gisd.Analysis(fibonacci_sphere(10), [0, 1, 2])
    with raises(gisd.InvalidArgument, "differs"):
        gisd.curvature(fibonacci_sphere(10), normals=fibonacci_sphere(11))


def test_bad_parameters():
    unit = fibonacci_sphere(200)
    with raises(gisd.InvalidArgument, "scale"):
        gisd.curvature(unit, scale=-1.0)
    with raises(gisd.InvalidArgument, "spacing"):
        gisd.Analysis(unit, sample_spacing=float("nan"))
    with raises(gisd.InvalidArgument, "topology_k"):
        gisd.Analysis(unit, topology_k=-3)
    with raises(gisd.InvalidArgument, "topology_k"):
        gisd.Analysis(unit, topology_k=2.5)
    with raises(gisd.InvalidArgument, "not a number"):
        gisd.Analysis(unit, scale="big")
    with raises(gisd.InvalidArgument, "feature_scales"):
        gisd.Analysis(unit, feature_scales=[1, 2, 3, 4, 5])
    with raises(gisd.InvalidArgument, "unknown preset"):
        gisd.Analysis(unit, preset="rigid")
    with raises(gisd.InvalidArgument, "unknown preset"):
        gisd.default_params(7)
    with pytest.raises(TypeError, match="unknown gisd parameter 'epsilon'"):
        gisd.Analysis(unit, epsilon=1)


# The README's bad-input table, the rows that can be passed from Python (files and
# pointer misuse have no Python form). Each error row: (input, status, message); each valid
# row runs the whole pipeline and checks every output is finite.
def _line_mesh():
    xyz = np.outer(np.arange(30.0), [1.0, 2.0, 3.0])
    return xyz, np.array([[i, i + 1, i + 2] for i in range(28)])


def _with_inf(points):
    points[7, 2] = np.inf
    return points


def _flat_triangles():
    xyz = fibonacci_sphere(60)
    return xyz, np.array([[i, i, i + 1] for i in range(59)])


BAD_INPUT_ERRORS = [
    ("Inf coordinate", lambda: gisd.Analysis(_with_inf(fibonacci_sphere(100))),
     gisd.InvalidGeometry, "non-finite"),
    ("all points coincident", lambda: gisd.Analysis(np.ones((100, 3))),
     gisd.InvalidGeometry, "coincident"),
    ("unit shape 1e20 from the origin", lambda: gisd.Analysis(fibonacci_sphere(100) + 1e20),
     gisd.InvalidGeometry, "coincident"),
    ("mesh over collinear vertices", lambda: gisd.Analysis(*_line_mesh()),
     gisd.InvalidGeometry, "one line"),
    ("every triangle degenerate", lambda: gisd.Analysis(*_flat_triangles()),
     gisd.InvalidGeometry, "zero total area"),
    ("scale NaN", lambda: gisd.Analysis(fibonacci_sphere(100), scale=float("nan")),
     gisd.InvalidArgument, "scale"),
    ("scale +Inf", lambda: gisd.Analysis(fibonacci_sphere(100), scale=float("inf")),
     gisd.InvalidArgument, "scale"),
    ("scale far larger than the model",
     lambda: gisd.Analysis(fibonacci_sphere(100), scale=1e3).run("samples"),
     gisd.InvalidArgument, "too large"),
    ("scale far below the mesh's extent",
     lambda: gisd.Analysis(*torus(1.0, 0.3, 20, 8)[:2], scale=1e-6).run("samples"),
     gisd.OutOfMemory, "max_samples"),
]


@pytest.mark.parametrize("case", BAD_INPUT_ERRORS, ids=[c[0] for c in BAD_INPUT_ERRORS])
def test_bad_input_table_errors(case):
    _, make, error, message = case
    with raises(error, message):
        make()


def _finite_everywhere(analysis):
    analysis.run("symmetries")
    c = analysis.vertex_curvature
    for name in ("k1", "k2", "gaussian", "crease"):
        assert np.isfinite(c[name]).all(), name
    for name in ("dir1", "dir2", "normal"):
        assert np.allclose(np.linalg.norm(c[name], axis=1), 1.0), name
    for s in analysis.symmetries:
        for i in s.instances:
            assert ((i.vertices >= 0) & (i.vertices < len(c))).all()
    return c


def test_bad_input_table_valid_rows(torus_mesh):
    xyz, triangles, _ = torus_mesh
    grid = np.stack(np.meshgrid(np.linspace(0, 1, 30), np.linspace(0, 1, 30)), -1).reshape(-1, 2)
    plane = np.column_stack([grid, np.zeros(len(grid))])
    # Coplanar, no features: valid, nothing found.
    assert gisd.Analysis(plane).run("symmetries").symmetries == []
    # Duplicate points: they fall under the sample spacing.
    _finite_everywhere(gisd.Analysis(np.concatenate([plane, plane])))
    # Inverted faces: normals point the other way, so κ1 changes sign (a torus's outer
    # equator has κ1 = 1/r > 0 outward).
    outward = _finite_everywhere(gisd.Analysis(xyz, triangles)).k1
    inward = _finite_everywhere(gisd.Analysis(xyz, triangles[:, ::-1])).k1
    assert np.median(outward) > 0 > np.median(inward)
    # Isolated vertex far from the mesh: valid, its curvature the documented fallback 0.
    lonely = _finite_everywhere(gisd.Analysis(np.vstack([xyz, [5.0, 5.0, 5.0]]), triangles))
    assert lonely.k1[-1] == 0 and lonely.k2[-1] == 0
    # Huge and tiny coordinates: ε and every length scale with the model, curvature as 1/s
    # (median of κ1 within 1e-6 relative: same sampling up to rounding).
    for s in (1e30, 1e-30):
        scaled = _finite_everywhere(gisd.Analysis(xyz * s, triangles)).k1
        assert np.isclose(np.median(scaled) * s, np.median(outward), rtol=1e-6)
    # ε = 0: the automatic scale.
    assert gisd.Analysis(xyz, triangles, scale=0.0).run("samples").scale > 0


def test_stages_and_results_out_of_order():
    unit = fibonacci_sphere(500)
    analysis = gisd.Analysis(unit, normals=unit)
    with raises(gisd.NotReady, "gisd_analysis_samples"):
        _ = analysis.samples
    with raises(gisd.NotReady, "gisd_analysis_stage_time"):
        analysis.stage_time("samples")
    analysis.run("samples")
    with raises(gisd.NotReady, "gisd_analysis_vertex_curvature"):
        _ = analysis.vertex_curvature
    with raises(gisd.NotReady, "gisd_analysis_feature_vertices"):
        _ = analysis.feature_graph
    with raises(gisd.InvalidArgument, "unknown stage"):
        analysis.run("everything")
    with raises(gisd.InvalidArgument, "unknown stage"):
        analysis.run(9)
    assert analysis.sample_count == 500  # the failed calls left the results alone


def test_a_surface_without_features_has_no_symmetries():
    unit = fibonacci_sphere(500)
    analysis = gisd.Analysis(unit, normals=unit)
    analysis.run(gisd.Stage.SYMMETRIES)
    assert analysis.symmetries == []
    assert analysis.sample_count == 500


def test_a_panic_in_the_library_is_an_internal_error():
    with raises(gisd.InternalError, "deliberate panic"):
        gisd._check(gisd._c.gisd_selftest_panic())


# ---- progress and cancellation ----------------------------------------------------------


def test_progress_reports_each_stage_in_order(torus_mesh):
    seen = []
    gisd.Analysis(*torus_mesh[:2]).run("features", progress=lambda s, f: seen.append((s, f)))
    stages = [s for s, _ in seen]
    assert all(isinstance(s, gisd.Stage) for s in stages)
    assert stages == sorted(stages)
    assert set(stages) == {gisd.Stage.SAMPLES, gisd.Stage.CURVATURE, gisd.Stage.FEATURES}
    for stage in set(stages):
        fractions = [f for s, f in seen if s == stage]
        assert all(0 <= f <= 1 for f in fractions)
        assert fractions == sorted(fractions) and fractions[-1] == 1.0


def test_a_progress_callback_that_cancels(torus_mesh):
    analysis = gisd.Analysis(*torus_mesh[:2])
    calls = []

    def cancel_in_curvature(stage, fraction):
        calls.append(stage)
        return stage == gisd.Stage.CURVATURE

    with raises(gisd.Cancelled, "cancelled") as e:
        analysis.run("features", progress=cancel_in_curvature)
    assert e.value.status == 3 and calls[-1] == gisd.Stage.CURVATURE
    # The samples stage finished before the cancellation and is kept; curvature is not.
    assert analysis.sample_count > 0
    with pytest.raises(gisd.NotReady):
        _ = analysis.vertex_curvature
    analysis.run("curvature")
    assert analysis.vertex_curvature.shape == (len(torus_mesh[0]),)


def test_an_exception_in_the_callback_cancels_and_propagates():
    unit = fibonacci_sphere(2000)
    analysis = gisd.Analysis(unit, normals=unit)

    class Stop(Exception):
        pass

    def fail(stage, fraction):
        raise Stop(stage)

    with pytest.raises(Stop):
        analysis.run("curvature", progress=fail)
    with pytest.raises(gisd.NotReady):
        _ = analysis.samples

    def reenter(stage, fraction):
        _ = analysis.vertex_curvature

    with pytest.raises(RuntimeError, match="own progress callback"):
        analysis.run("curvature", progress=reenter)
    analysis.run("curvature")  # still usable


# ---- dense symmetries on a generated scene ------------------------------------------------

CLI = ROOT / "target" / "release" / "gisd"
#: The relief-rigid scene's own analysis scale (the CLI prints it with the scene).
SCENE_SCALE = 0.004


def read_binary_ply(path):
    """(vertices (V, 3), triangles (T, 3)) of a binary little-endian PLY whose vertices
    are float properties and whose faces are one `list uchar uint` of triangles."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    assert "format binary_little_endian 1.0" in header
    counts = {l.split()[1]: int(l.split()[2]) for l in header if l.startswith("element")}
    properties = [l.split()[2] for l in header if l.startswith("property float")]
    assert "property list uchar uint vertex_indices" in header
    nv, nt = counts["vertex"], counts["face"]
    vertex = np.frombuffer(data, dtype="<f4", count=nv * len(properties), offset=end)
    vertex = vertex.reshape(nv, len(properties))
    xyz = vertex[:, [properties.index(c) for c in "xyz"]].astype(np.float64)
    face = np.dtype([("n", "u1"), ("v", "<u4", 3)])
    faces = np.frombuffer(data, dtype=face, count=nt, offset=end + vertex.nbytes)
    assert np.all(faces["n"] == 3), "triangles only"
    return xyz, faces["v"].astype(np.uint32)


@pytest.fixture(scope="module")
def rigid_scene(tmp_path_factory):
    """The relief-rigid scene (100 000 vertices) analysed through the symmetries stage, with
    its ground-truth instances (sets of vertex indices)."""
    if not CLI.exists():
        pytest.skip(f"{CLI} not built (cargo build --release --features cli)")
    folder = tmp_path_factory.mktemp("scene")
    ply, gt = folder / "s.ply", folder / "s.gt.json"
    subprocess.run(
        [CLI, "scene", "relief-rigid", "--vertices", "100000", "-o", ply, "--gt", gt],
        check=True,
        capture_output=True,
    )
    vertices, triangles = read_binary_ply(ply)
    truth = [set(i) for g in json.loads(gt.read_text())["groups"] for i in g["instances"]]
    analysis = gisd.Analysis(vertices, triangles, scale=SCENE_SCALE)
    analysis.run("symmetries")
    return analysis, vertices, truth


def coverage(found, truth):
    """Fraction of the ground-truth instance `truth` the best found instance covers."""
    return max((len(truth & set(i.vertices.tolist())) / len(truth) for i in found), default=0.0)


def test_detection_recall_on_the_rigid_scene(rigid_scene):
    analysis, _, truth = rigid_scene
    found = [i for s in analysis.symmetries for i in s.instances]
    recall = np.mean([coverage(found, t) >= 0.5 for t in truth])
    # Every leaf is an exact rigid copy: all should be found; 0.9 leaves room for one miss
    # in a scene with more leaves.
    assert recall >= 0.9


def test_found_symmetries_lie_on_the_ground_truth(rigid_scene):
    analysis, vertices, truth = rigid_scene
    symmetries = analysis.symmetries
    assert symmetries, "the scene's leaves are found at all"
    scores = [s.score for s in symmetries]
    assert scores == sorted(scores, reverse=True) and scores[-1] > 0
    inside = np.array(
        [
            max(len(t & set(i.vertices.tolist())) for t in truth) / len(i.vertices)
            for s in symmetries
            for i in s.instances
        ]
    )
    # Precision: most found instances lie (≥ 90% of their vertices) within one leaf; the
    # detection may add an instance elsewhere (measured: 15 of 17 at ≥ 90%), so 0.75 of them.
    assert np.mean(inside >= 0.9) >= 0.75, inside
    for s in symmetries:
        assert len(s.instances) >= 2
        assert s.instances[0].residual == 0.0 and all(i.residual >= 0 for i in s.instances)
        everything = np.concatenate([i.vertices for i in s.instances])
        assert len(np.unique(everything)) == len(everything), "instances are disjoint"
        urshape = vertices[s.instances[0].vertices]
        np.testing.assert_array_equal(analysis.deform(0, 0, urshape), urshape)


def test_deform_and_transfer_land_on_the_instances(rigid_scene):
    analysis, vertices, _ = rigid_scene
    best = analysis.symmetries[0]
    urshape = vertices[best.instances[0].vertices]
    eps = analysis.scale
    for j, instance in enumerate(best.instances[1:], start=1):
        mapped = analysis.deform(0, j, urshape)
        target = vertices[instance.vertices]
        gap = np.sqrt(((mapped[:, None, :] - target[None, :, :]) ** 2).sum(-1).min(1))
        # Mapped urshape points land on the instance's vertices: median within 1 ε
        # (measured 0.32-0.42 ε: about half the vertex spacing, plus the residual).
        assert np.median(gap) <= eps, (j, np.median(gap), instance.residual)
    positions = urshape.copy()
    np.testing.assert_array_equal(analysis.transfer(0, positions, target=0), positions)
    # Transferring the start instance's own positions to instance 1, then deforming them,
    # gives points on instance 1 near each target vertex: median within 1 ε (measured
    # 0.36 ε: the nearest-vertex lookup's half spacing plus the deformation's residual).
    carried = analysis.transfer(0, positions, target=1)
    target = vertices[best.instances[1].vertices]
    assert carried.shape == target.shape
    painted = ~np.isnan(carried[:, 0])
    # Only rim vertices beyond the deformed urshape stay unassigned (NaN rows).
    assert painted.mean() >= 0.9, painted.mean()
    assert np.isnan(carried[~painted]).all()
    distance = np.linalg.norm(analysis.deform(0, 1, carried[painted]) - target[painted], axis=1)
    assert np.median(distance) <= eps, np.median(distance)
    # Labels stay labels: every painted value is one of the source's, unchanged.
    back = analysis.transfer(0, np.arange(len(target)), target=0, source=1)
    assert back.shape == (len(urshape),) and back.dtype == np.float64
    labels = back[~np.isnan(back)]
    assert len(labels) >= 0.9 * len(back)
    assert np.all((labels >= 0) & (labels < len(target)) & (labels == np.round(labels)))
    # Trailing axes travel together: RGB rows of uint8.
    rgb = np.stack([np.arange(len(target)) % 256] * 3, axis=1).astype(np.uint8)
    colours = analysis.transfer(0, rgb.reshape(-1, 1, 3), target=0, source=1)
    assert colours.shape == (len(urshape), 1, 3)
    painted = ~np.isnan(colours[:, 0, 0])
    np.testing.assert_array_equal(colours[painted, 0, 0], back[painted] % 256)


def test_transfer_reports_progress_and_cancels(rigid_scene):
    analysis, vertices, _ = rigid_scene
    positions = vertices[analysis.symmetries[0].instances[0].vertices]
    plain = analysis.transfer(0, positions, target=1)
    seen = []
    carried = analysis.transfer(0, positions, target=1, progress=lambda *r: seen.append(r))
    np.testing.assert_array_equal(carried, plain)
    assert all(stage == gisd.Stage.SYMMETRIES for stage, _ in seen), seen
    fractions = [f for _, f in seen]
    assert fractions == sorted(fractions) and fractions[0] == 0.0 and fractions[-1] == 1.0
    # Cancelled half way (a true return), or by an exception, which propagates; the
    # analysis stays usable and gives the same transfer again.
    with raises(gisd.Cancelled, "gisd_analysis_transfer_with_progress"):
        analysis.transfer(0, positions, target=1, progress=lambda _, f: f >= 0.45)

    def fail(stage, fraction):
        raise KeyError("from the callback")

    with pytest.raises(KeyError, match="from the callback"):
        analysis.transfer(0, positions, target=1, progress=fail)
    np.testing.assert_array_equal(analysis.transfer(0, positions, target=1), plain)


def test_symmetry_calls_report_their_errors(rigid_scene):
    analysis, vertices, _ = rigid_scene
    fresh = gisd.Analysis(fibonacci_sphere(500), normals=fibonacci_sphere(500))
    assert fresh.symmetries == []
    with raises(gisd.NotReady, "gisd_analysis_instance_deform"):
        fresh.deform(0, 0, np.zeros((1, 3)))
    n = len(analysis.symmetries)
    with raises(gisd.InvalidArgument, "gisd_analysis_instance_deform"):
        analysis.deform(n, 0, np.zeros((1, 3)))
    with raises(gisd.InvalidArgument, "gisd_analysis_instance_deform"):
        analysis.deform(0, len(analysis.symmetries[0].instances), np.zeros((1, 3)))
    with raises(gisd.InvalidArgument, "must be >= 0"):
        analysis.deform(-1, 0, np.zeros((1, 3)))
    with raises(gisd.InvalidArgument, "expected an (N, 3) array"):
        analysis.deform(0, 0, np.zeros(3))
    with raises(gisd.InvalidArgument, "out of range"):
        analysis.transfer(n, np.zeros(1), target=0)
    with raises(gisd.InvalidArgument, "rows"):
        analysis.transfer(0, np.zeros(1), target=1)
    with raises(gisd.InvalidArgument, "must be >= 0"):
        analysis.transfer(0, np.zeros(1), target=-1)
    nan = np.zeros(len(analysis.symmetries[0].instances[0].vertices))
    nan[3] = np.nan
    with raises(gisd.InvalidArgument, "value 0 of source vertex 3 is NaN"):
        analysis.transfer(0, nan, target=1)
    inf = np.zeros((len(nan), 3))
    inf[5, 2] = -np.inf
    with raises(gisd.InvalidArgument, "value 2 of source vertex 5 is -inf"):
        analysis.transfer(0, inf, target=1)
    instances = len(analysis.symmetries[0].instances)
    with raises(gisd.InvalidArgument, f"instance {instances} out of range"):
        analysis.transfer(0, np.zeros(1), target=0, source=instances)
    with raises(gisd.InvalidArgument, f"instance {instances} out of range"):
        analysis.transfer(0, np.zeros(len(nan)), target=instances)
    with raises(gisd.InvalidArgument, "at least one number per vertex"):
        analysis.transfer(0, np.zeros((len(nan), 0)), target=1)
    with raises(gisd.NotReady, "gisd_analysis_instance_vertices"):
        fresh.transfer(0, np.zeros(1), target=0)
    assert analysis.deform(0, 1, np.zeros((0, 3))).shape == (0, 3)
