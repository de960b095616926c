//! Gives the shared library its SONAME, so programs linked against it record the ABI they
//! were built for rather than the bare `libgisd.so`.
//!
//! The ABI version follows Cargo's semver rules: `MAJOR` from 1.0 on, `0.MINOR` before
//! (where every minor release may break the ABI). `cmake/GisdVersion.cmake` derives the
//! same name for the installed symlinks; the install test checks that they agree.

fn main() {
    let major = std::env::var("CARGO_PKG_VERSION_MAJOR").expect("set by cargo");
    let minor = std::env::var("CARGO_PKG_VERSION_MINOR").expect("set by cargo");
    let abi = if major == "0" {
        format!("0.{minor}")
    } else {
        major
    };
    let target_os = std::env::var("CARGO_CFG_TARGET_OS").expect("set by cargo");
    // ELF platforms; macOS uses install names and Windows import libraries instead.
    if !matches!(target_os.as_str(), "macos" | "ios" | "windows") {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libgisd.so.{abi}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
