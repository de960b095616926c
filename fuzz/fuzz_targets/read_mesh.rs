//! The file readers: any bytes as PLY, OBJ or OFF (the first byte picks the format), then
//! the surface validation of whatever parsed. Must return an error or a surface, never
//! panic, hang or allocate beyond the input's size.
#![no_main]

use gisd::io::{parse_mesh, MeshFormat};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&selector, bytes)) = data.split_first() else {
        return;
    };
    let format = [MeshFormat::Ply, MeshFormat::Obj, MeshFormat::Off][selector as usize % 3];
    if let Ok(mesh) = parse_mesh(bytes, format) {
        let _ = mesh.into_surface();
    }
});
