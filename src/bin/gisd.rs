//! The `gisd` command-line tool.
fn main() {
    eprintln!("gisd {}", env!("CARGO_PKG_VERSION"));
}
