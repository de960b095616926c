//! Fuzzing's findings as regression tests (issue 10: every crash found becomes one): every
//! input under `fuzz/seeds/TARGET/` — the starting corpus and each input a fuzzing run
//! flagged (a panic, a timeout, a memory blow-up), copied there from `fuzz/artifacts/` —
//! replayed through the target's harness (`fuzz/harness/TARGET.rs`, the code the fuzz
//! target runs), and the findings that were slow held to a time limit.

#[path = "../fuzz/harness/analysis.rs"]
mod analysis;
#[path = "../fuzz/harness/read_mesh.rs"]
mod read_mesh;
#[allow(dead_code)]
#[path = "../examples/common/resources.rs"]
mod resources;
#[path = "../fuzz/harness/surface.rs"]
mod surface;

use std::path::PathBuf;
use std::time::Duration;

/// The inputs under `fuzz/seeds/<target>/`, sorted by name.
fn seeds(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/seeds")
        .join(target);
    let mut seeds: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| {
            let path = entry.expect("a readable directory entry").path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&path).expect("a readable seed"))
        })
        .collect();
    seeds.sort();
    seeds
}

/// CPU time of this process so far (this file's tests run one at a time, see below).
fn cpu() -> Duration {
    Duration::from_secs_f64(resources::cpu_ms() * 1e-3)
}

/// A fuzz target's harness: returns, or panics on a finding.
type Harness = fn(&[u8]);

/// One test, so that the process CPU time measured is the inputs' own (the analyses run
/// on one worker thread).
#[test]
fn every_seed_and_finding_passes_its_fuzz_target() {
    let targets: [(&str, Harness); 3] = [
        ("read_mesh", read_mesh::run),
        ("surface", surface::run),
        ("analysis", analysis::run),
    ];
    for (target, run) in targets {
        let seeds = seeds(target);
        assert!(!seeds.is_empty(), "no seeds for {target}");
        for (name, data) in seeds {
            let start = cpu();
            run(&data);
            // The fuzz runs' timeout is 10 s in the instrumented build; the release build
            // runs a capped analysis in about 0.1 s, so 2 s leaves room for a debug build.
            let took = cpu() - start;
            assert!(took < Duration::from_secs(2), "{target}/{name}: {took:?}");
        }
    }
    // The finding of the first analysis target, a timeout (15 s instrumented, 0.9 s in
    // release): 48 vertices whose dense stage, then at its defaults (5 ICP iterations of
    // up to 200 conjugate-gradient steps on a 2 ε grid, one domain growth), was slow. At
    // the defaults it must still finish, and within 10 s of CPU (the fuzz timeout; about
    // 10× the release time, for debug builds and slow machines).
    let slow = seeds("analysis")
        .into_iter()
        .find(|(name, _)| name == "slow-symmetries-48-vertices")
        .expect("the finding is kept among the seeds")
        .1;
    let start = cpu();
    analysis::run_with(&slow, false);
    let took = cpu() - start;
    assert!(
        took < Duration::from_secs(10),
        "default dense stage: {took:?}"
    );
}
