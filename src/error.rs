//! The library's error type. Each variant maps one-to-one onto a `gisd_status` code of the
//! C ABI, so a Rust caller and a C caller see the same classification and message.

/// What went wrong, with a human-readable message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// A parameter is out of range, a required pointer is NULL, or a call came in the wrong
    /// order.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// The input geometry cannot be analysed: NaN/Inf coordinates, face indices out of
    /// range, too few points, all points coincident or on a line, zero area.
    #[error("invalid geometry: {0}")]
    InvalidGeometry(String),
    /// A result was requested from a stage that has not been run yet.
    #[error("not ready: {0}")]
    NotReady(String),
    /// The progress callback asked to stop.
    #[error("cancelled")]
    Cancelled,
    /// An allocation failed or a configured resource limit was exceeded.
    #[error("out of memory: {0}")]
    OutOfMemory(String),
    /// A bug in gisd (for example a caught panic).
    #[error("internal error: {0}")]
    Internal(String),
}

/// Shorthand for results of gisd's fallible functions.
pub type Result<T> = std::result::Result<T, Error>;

/// Returns `InvalidArgument(msg)` unless `cond` holds.
pub fn ensure_arg(cond: bool, msg: impl FnOnce() -> String) -> Result<()> {
    if cond {
        Ok(())
    } else {
        Err(Error::InvalidArgument(msg()))
    }
}

/// Returns `InvalidGeometry(msg)` unless `cond` holds.
pub fn ensure_geometry(cond: bool, msg: impl FnOnce() -> String) -> Result<()> {
    if cond {
        Ok(())
    } else {
        Err(Error::InvalidGeometry(msg()))
    }
}
