//! The committed C header `include/gisd.h` is what cbindgen generates from `src/ffi/`, it
//! compiles on its own as strict C99 and as C++17, its layouts agree with Rust's, and the
//! shared library exports every function it declares.
//!
//! Regenerate the header after changing the C API:
//! `GISD_UPDATE_HEADER=1 cargo test --release --test header`.

use std::path::{Path, PathBuf};
use std::process::Command;

use gisd::ffi::curvature::gisd_curvature;
use gisd::ffi::params::gisd_params;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The version macros, from Cargo.toml, so they can never drift from the library.
fn version_macros() -> String {
    format!(
        "/** Version of this header (from Cargo.toml); compare with gisd_version() at run \
         time. */\n\
         #define GISD_VERSION_MAJOR {}\n\
         #define GISD_VERSION_MINOR {}\n\
         #define GISD_VERSION_PATCH {}\n\
         #define GISD_VERSION_STRING \"{}\"",
        env!("CARGO_PKG_VERSION_MAJOR"),
        env!("CARGO_PKG_VERSION_MINOR"),
        env!("CARGO_PKG_VERSION_PATCH"),
        env!("CARGO_PKG_VERSION"),
    )
}

/// The header as cbindgen generates it now.
fn generate() -> String {
    let mut config = cbindgen::Config::from_file(Path::new(ROOT).join("cbindgen.toml"))
        .expect("cbindgen.toml parses");
    config.after_includes = Some(version_macros());
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(Path::new(ROOT).join("src/ffi/mod.rs"))
        .generate()
        .expect("cbindgen generates the header");
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).expect("the header is UTF-8")
}

fn header_path() -> PathBuf {
    Path::new(ROOT).join("include/gisd.h")
}

#[test]
fn committed_header_is_generated() {
    let generated = generate();
    if std::env::var_os("GISD_UPDATE_HEADER").is_some_and(|v| v == "1") {
        std::fs::write(header_path(), &generated).expect("write include/gisd.h");
        return;
    }
    let committed = std::fs::read_to_string(header_path()).unwrap_or_default();
    assert!(
        committed == generated,
        "include/gisd.h is stale: run `GISD_UPDATE_HEADER=1 cargo test --release --test \
         header` and commit the result"
    );
}

#[test]
fn header_declares_the_version_of_cargo_toml() {
    let header = std::fs::read_to_string(header_path()).expect("read include/gisd.h");
    let major = format!(
        "#define GISD_VERSION_MAJOR {}\n",
        env!("CARGO_PKG_VERSION_MAJOR")
    );
    let string = format!(
        "#define GISD_VERSION_STRING \"{}\"\n",
        env!("CARGO_PKG_VERSION")
    );
    assert!(header.contains(&major) && header.contains(&string));
}

/// Names of the functions the committed header declares.
fn declared_functions() -> Vec<String> {
    let header = std::fs::read_to_string(header_path()).expect("read include/gisd.h");
    let mut names = Vec::new();
    for line in header.lines() {
        let code = line.trim_start();
        if code.starts_with('*') || code.starts_with("/*") || code.starts_with("typedef") {
            continue;
        }
        let Some(open) = code.find('(') else { continue };
        let name = code[..open].rsplit([' ', '*']).next().unwrap_or("");
        if name.starts_with("gisd_") {
            names.push(name.to_string());
        }
    }
    names
}

/// The shared library built next to this test binary (`target/<profile>/deps`).
fn shared_library() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    exe.parent().expect("deps directory").join("libgisd.so")
}

/// The shared library's SONAME, by the rule of build.rs: `libgisd.so.MAJOR`, or
/// `libgisd.so.0.MINOR` before 1.0.
fn soname() -> String {
    match env!("CARGO_PKG_VERSION_MAJOR") {
        "0" => format!("libgisd.so.0.{}", env!("CARGO_PKG_VERSION_MINOR")),
        major => format!("libgisd.so.{major}"),
    }
}

/// Runs `cmd`; `None` when the program is not installed.
fn run(cmd: &mut Command) -> Option<std::process::Output> {
    match cmd.output() {
        Ok(out) => Some(out),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => panic!("cannot run {cmd:?}: {e}"),
    }
}

#[test]
fn shared_library_exports_every_declared_function() {
    let functions = declared_functions();
    assert!(functions.len() >= 20, "parsed only {functions:?}");
    let lib = shared_library();
    if !lib.exists() {
        println!("skipped: {} not built", lib.display());
        return;
    }
    let Some(out) = run(Command::new("nm").args(["-D", "--defined-only"]).arg(&lib)) else {
        println!("skipped: nm is not installed");
        return;
    };
    assert!(out.status.success(), "nm failed: {out:?}");
    let symbols = String::from_utf8_lossy(&out.stdout);
    let exported: Vec<&str> = symbols
        .lines()
        .filter_map(|l| l.split_whitespace().nth(2))
        .collect();
    for f in &functions {
        assert!(
            exported.contains(&f.as_str()),
            "{f} is not exported by {}",
            lib.display()
        );
    }
}

/// A C program using the header: checks the version macros against `gisd_version()` and
/// prints the struct layouts for comparison with Rust's.
const PROGRAM: &str = r#"
#include "gisd.h"
#include "gisd.h" /* the include guard holds */
#include <stdio.h>
#include <string.h>

static int on_progress(gisd_stage stage, double fraction, void *user_data) {
    (void)stage; (void)fraction; (void)user_data;
    return 0;
}

int main(void) {
    gisd_progress_fn progress = on_progress;
    gisd_params params;
    gisd_status status = gisd_params_default(GISD_PRESET_GENERALIZED, &params);
    (void)progress;
    if (status != GISD_STATUS_OK || params.struct_size != sizeof(gisd_params)) return 1;
    if (strcmp(gisd_version(), GISD_VERSION_STRING) != 0) return 2;
    printf("%u %u %u %u\n", (unsigned)sizeof(gisd_params), (unsigned)sizeof(gisd_curvature),
           (unsigned)offsetof(gisd_params, min_neighbours), (unsigned)sizeof(gisd_status));
    return 0;
}
"#;

/// Compiles [`PROGRAM`] with `compiler` and `flags`, links it against the shared library
/// when it is built, runs it and checks what it prints; skipped when the compiler is missing.
fn compile_and_run(compiler: &str, flags: &[&str], source_name: &str) {
    let dir = std::env::temp_dir().join(format!("gisd-{}-{source_name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let source = dir.join(source_name);
    std::fs::write(&source, PROGRAM).expect("write test program");
    let exe = dir.join(format!("{source_name}.out"));
    let lib = shared_library();
    let mut cmd = Command::new(compiler);
    cmd.args(flags)
        .arg("-I")
        .arg(Path::new(ROOT).join("include"))
        .arg(&source);
    if lib.exists() {
        let lib_dir = lib.parent().expect("library directory");
        cmd.arg("-o").arg(&exe).arg("-L").arg(lib_dir).arg("-lgisd");
    } else {
        println!("{} not built: compiling only", lib.display());
        cmd.arg("-fsyntax-only");
    }
    let Some(out) = run(&mut cmd) else {
        println!("skipped: {compiler} is not installed");
        return;
    };
    assert!(
        out.status.success(),
        "{compiler} {flags:?} rejects gisd.h:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    if lib.exists() {
        // The program needs the library under its SONAME (see build.rs), which cargo does
        // not create: a symlink in the temp dir provides it. The loader's path is set
        // explicitly: cargo's own LD_LIBRARY_PATH may list a stale libgisd.so first.
        std::os::unix::fs::symlink(&lib, dir.join(soname())).expect("SONAME symlink");
        let out =
            run(Command::new(&exe).env("LD_LIBRARY_PATH", &dir)).expect("run the test program");
        assert!(out.status.success(), "test program failed: {out:?}");
        let expected = format!(
            "{} {} {} {}\n",
            size_of::<gisd_params>(),
            size_of::<gisd_curvature>(),
            std::mem::offset_of!(gisd_params, min_neighbours),
            size_of::<gisd::ffi::status::gisd_status>()
        );
        assert_eq!(
            String::from_utf8_lossy(&out.stdout),
            expected,
            "C and Rust layouts"
        );
    }
    std::fs::remove_dir_all(&dir).expect("remove the temp dir");
}

#[test]
fn header_compiles_as_strict_c99() {
    compile_and_run(
        "cc",
        &["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"],
        "t.c",
    );
}

#[test]
fn header_compiles_as_cpp17() {
    compile_and_run(
        "c++",
        &["-std=c++17", "-Wall", "-Wextra", "-Werror", "-pedantic"],
        "t.cpp",
    );
}

/// The defaults the header's comments state are those `gisd_params_default` writes.
#[test]
fn documented_defaults_are_the_real_ones() {
    use gisd::ffi::params::{gisd_params_default, gisd_preset};
    let mut p = std::mem::MaybeUninit::<gisd_params>::uninit();
    // SAFETY: a writable gisd_params; gisd_params_default writes every field.
    let p = unsafe {
        gisd_params_default(gisd_preset::Generalized as i32, p.as_mut_ptr());
        p.assume_init()
    };
    let actual = |field: &str| -> f64 {
        match field {
            "scale" => p.scale,
            "seed" => p.seed as f64,
            "threads" => p.threads.into(),
            "sample_spacing" => p.sample_spacing,
            "min_spacing" => p.min_spacing,
            "topology_k" => p.topology_k.into(),
            "topology_max_edge" => p.topology_max_edge,
            "normal_k" => p.normal_k.into(),
            "auto_scale_factor" => p.auto_scale_factor,
            "crease_angle_degrees" => p.crease_angle_degrees,
            "mls_support" => p.mls_support,
            "gaussian_window" => p.gaussian_window,
            "min_neighbours" => p.min_neighbours.into(),
            "crease_threshold" => p.crease_threshold,
            "shrink_radius" => p.shrink_radius,
            "shrink_iterations" => p.shrink_iterations.into(),
            "sphere_radius" => p.sphere_radius,
            "crossing_merge" => p.crossing_merge,
            "gap_extension" => p.gap_extension,
            "min_spur_length" => p.min_spur_length,
            "tangent_length" => p.tangent_length,
            "curve_window" => p.curve_window,
            "gaussian_threshold" => p.gaussian_threshold,
            "peak_separation" => p.peak_separation,
            "peak_neighbours" => p.peak_neighbours.into(),
            "feature_scale_count" => p.feature_scale_count.into(),
            "crease_seed_factor" => p.crease_seed_factor,
            "match_lengths" => p.match_lengths.into(),
            "sigma_length" => p.sigma_length,
            "match_geodesics" => p.match_geodesics.into(),
            "sigma_geodesic" => p.sigma_geodesic,
            "geodesic_radius" => p.geodesic_radius,
            "match_angles" => p.match_angles.into(),
            "sigma_angle_degrees" => p.sigma_angle_degrees,
            "sigma_curvature" => p.sigma_curvature,
            "match_structure" => p.match_structure.into(),
            "structure_penalty" => p.structure_penalty,
            "min_edge_score" => p.min_edge_score,
            "min_instance_vertices" => p.min_instance_vertices.into(),
            "max_skip" => p.max_skip.into(),
            "lambda" => p.lambda,
            "trials" => p.trials.into(),
            "min_instances" => p.min_instances.into(),
            "lambda_reg" => p.lambda_reg,
            "grid_spacing" => p.grid_spacing,
            "cg_tolerance" => p.cg_tolerance,
            "cg_max_iterations" => p.cg_max_iterations.into(),
            "icp_iterations" => p.icp_iterations.into(),
            "icp_tolerance" => p.icp_tolerance,
            "max_pair_distance" => p.max_pair_distance,
            "max_normal_angle_degrees" => p.max_normal_angle_degrees,
            "feature_weight" => p.feature_weight,
            "residual_threshold" => p.residual_threshold,
            "collision_fraction" => p.collision_fraction,
            "tight_margin" => p.tight_margin,
            "domain_margin" => p.domain_margin,
            "max_domain_growths" => p.max_domain_growths.into(),
            "min_instance_fraction" => p.min_instance_fraction,
            "max_samples" => p.max_samples.into(),
            "geodesic_product" => p.geodesic_product.into(),
            "min_relative_instance_size" => p.min_relative_instance_size,
            "relief_curvature" => p.relief_curvature,
            "outlier_threshold" => p.outlier_threshold,
            "outlier_min_distance" => p.outlier_min_distance,
            "outlier_radius" => p.outlier_radius,
            "smoothing_noise_level" => p.smoothing_noise_level,
            "smoothing_window" => p.smoothing_window,
            "clean_meshes" => p.clean_meshes.into(),
            "bridge_distance" => p.bridge_distance,
            "mesh_vertex_samples" => p.mesh_vertex_samples.into(),
            "sigma_dispersion" => p.sigma_dispersion,
            "feature_max_relative_noise" => p.feature_max_relative_noise,
            "feature_max_noise_scale" => p.feature_max_noise_scale,
            "auto_max_samples" => p.auto_max_samples as f64,
            "min_feature_agreement" => p.min_feature_agreement,
            other => panic!("field {other} has a documented default but no check here"),
        }
    };
    let header = std::fs::read_to_string(header_path()).expect("read include/gisd.h");
    let start = header
        .find("typedef struct gisd_params {")
        .expect("gisd_params");
    let end = start
        + header[start..]
            .find("} gisd_params;")
            .expect("end of gisd_params");
    let mut documented = None;
    let mut checked = 0;
    for line in header[start..end].lines().map(str::trim) {
        if let Some(i) = line.find("Default ") {
            let number: String = line[i + 8..]
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            let number = number.trim_end_matches('.');
            documented = Some(number.parse::<f64>().expect("a numeric default"));
        } else if !line.starts_with('*') && !line.starts_with("/*") && line.ends_with(';') {
            let field = line.trim_end_matches(';').rsplit(' ').next().unwrap();
            if let Some(value) = documented.take() {
                assert_eq!(actual(field), value, "documented default of {field}");
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 75, "every tunable field documents its default");
}
