//! Fuzz target: see `fuzz/harness/read_mesh.rs`.
#![no_main]

#[path = "../harness/read_mesh.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::run(data));
