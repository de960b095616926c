//! One benchmark size in its own process: the parent writes the mesh to a PLY file and runs
//! this executable with `--child FILE ARGS…`; the child reads the file, measures, and prints
//! its numbers on one line. The child's peak memory is then the library's and the file
//! reader's, not the scene generator's or an earlier size's.

use std::path::{Path, PathBuf};
use std::process::Command;

use gisd::io::{write_ply, PlyOutput};
use nalgebra::Point3;

/// Runs children of this executable, with a temporary directory for their input files
/// (removed on drop).
pub struct Children {
    dir: PathBuf,
    exe: PathBuf,
}

impl Children {
    /// Creates the temporary directory.
    pub fn new() -> Self {
        let dir = std::env::temp_dir().join(format!("gisd-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let exe = std::env::current_exe().expect("own path");
        Children { dir, exe }
    }

    /// Writes the mesh to a PLY file, runs this executable with `--child FILE args…`,
    /// removes the file and returns the whitespace-separated numbers the child printed.
    /// Panics with the child's error output when it fails.
    pub fn run(
        &self,
        positions: &[Point3<f64>],
        triangles: &[[u32; 3]],
        args: &[String],
    ) -> Vec<f64> {
        let file = self.dir.join(format!("mesh-{}.ply", positions.len()));
        let out = PlyOutput {
            positions,
            triangles,
            ..Default::default()
        };
        write_ply(&file, &out).expect("write the mesh");
        let output = Command::new(&self.exe)
            .arg("--child")
            .arg(&file)
            .args(args)
            .output()
            .expect("child");
        std::fs::remove_file(&file).ok();
        assert!(
            output.status.success(),
            "child failed: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        String::from_utf8_lossy(&output.stdout)
            .split_whitespace()
            .map(|v| v.parse().expect("a number from the child"))
            .collect()
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.dir).ok();
    }
}

/// The child's input file and remaining arguments when `args` (without the program name)
/// start with `--child FILE`.
pub fn child_args(args: &[String]) -> Option<(&Path, &[String])> {
    match args {
        [flag, file, rest @ ..] if flag == "--child" => Some((Path::new(file), rest)),
        _ => None,
    }
}
