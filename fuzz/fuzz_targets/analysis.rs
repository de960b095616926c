//! Fuzz target: see `fuzz/harness/analysis.rs`.
#![no_main]

#[path = "../harness/analysis.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::run(data));
