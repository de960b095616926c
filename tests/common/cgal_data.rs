//! CGAL's data set for the tests: `scripts/test.sh` fetches it into `data/cgal` before
//! `cargo test` and sets `GISD_REQUIRE_CGAL_DATA`.

use std::path::PathBuf;

/// The data set's folder when it holds `file` (a path relative to it); otherwise `None`
/// after saying so on stderr (a bare `cargo test`), or a panic when `GISD_REQUIRE_CGAL_DATA`
/// is set (the test command: the data must be there).
pub fn cgal_data(file: &str) -> Option<PathBuf> {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/cgal");
    if data.join(file).exists() {
        return Some(data);
    }
    let message = format!(
        "no {} (run scripts/fetch-cgal-data.sh)",
        data.join(file).display()
    );
    assert!(
        std::env::var_os("GISD_REQUIRE_CGAL_DATA").is_none(),
        "{message}"
    );
    eprintln!("skipped: {message}");
    None
}
