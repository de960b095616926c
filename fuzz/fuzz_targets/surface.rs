//! Fuzz target: see `fuzz/harness/surface.rs`.
#![no_main]

#[path = "../harness/surface.rs"]
mod harness;

libfuzzer_sys::fuzz_target!(|data: &[u8]| harness::run(data));
