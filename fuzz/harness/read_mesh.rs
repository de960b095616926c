//! The file readers: any bytes as PLY, OBJ or OFF (the first byte picks the format), then
//! the surface validation of whatever parsed. Must return an error or a surface, never
//! panic, hang or allocate beyond the input's size.
//!
//! Shared by the fuzz target and `tests/fuzz_regressions.rs`, which replays every input of
//! `fuzz/seeds/` through it.

use gisd::io::{parse_mesh, MeshFormat};

/// One fuzz input: returns normally or panics (a finding).
pub fn run(data: &[u8]) {
    let Some((&selector, bytes)) = data.split_first() else {
        return;
    };
    let format = [MeshFormat::Ply, MeshFormat::Obj, MeshFormat::Off][selector as usize % 3];
    if let Ok(mesh) = parse_mesh(bytes, format) {
        let _ = mesh.into_surface();
    }
}
