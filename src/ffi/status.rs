//! `gisd_status`, the thread-local last error message, and the panic boundary every entry
//! point runs inside.

use std::any::Any;
use std::cell::RefCell;
use std::ffi::{c_char, c_int, CString};
use std::panic::{self, AssertUnwindSafe};

use crate::error::{Error, Result};

/// Result of every fallible gisd call. The values are part of the ABI: they are explicit
/// and never renumbered; new codes are only ever appended.
///
/// Every function returning a `gisd_status` also sets the thread's last error message
/// (see `gisd_last_error_message`): empty on `GISD_STATUS_OK`, the reason otherwise.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum gisd_status {
    /// Success.
    Ok = 0,
    /// A required pointer is NULL or misaligned, a handle is not what the function expects
    /// (freed, or another handle type), a count overflows, an enumerator or parameter is out
    /// of range, or a stage is requested that this version does not implement.
    InvalidArgument = 1,
    /// The input geometry cannot be analysed: NaN/Inf coordinates, triangle indices out of
    /// range, too few points, all points coincident or on one line, zero total area, zero or
    /// non-finite normals.
    InvalidGeometry = 2,
    /// The progress callback returned non-zero.
    Cancelled = 3,
    /// Memory for the input copy could not be reserved, or a resource limit was exceeded.
    OutOfMemory = 4,
    /// A bug in gisd, for example a caught panic; the message says where.
    Internal = 5,
    /// A result was read before the stage producing it ran (see `gisd_analysis_run`).
    NotReady = 6,
}

/// The C value of a `gisd_status` argument, received as a plain integer so that a value
/// outside the enumeration is reported instead of being undefined behaviour. Declared as
/// `gisd_status` in the header.
pub type RawStatus = c_int;

impl gisd_status {
    /// Every status, in numeric order.
    const ALL: [gisd_status; 7] = [
        gisd_status::Ok,
        gisd_status::InvalidArgument,
        gisd_status::InvalidGeometry,
        gisd_status::Cancelled,
        gisd_status::OutOfMemory,
        gisd_status::Internal,
        gisd_status::NotReady,
    ];

    /// The enumerator's name as a NUL-terminated string.
    fn name(self) -> &'static std::ffi::CStr {
        match self {
            gisd_status::Ok => c"GISD_STATUS_OK",
            gisd_status::InvalidArgument => c"GISD_STATUS_INVALID_ARGUMENT",
            gisd_status::InvalidGeometry => c"GISD_STATUS_INVALID_GEOMETRY",
            gisd_status::Cancelled => c"GISD_STATUS_CANCELLED",
            gisd_status::OutOfMemory => c"GISD_STATUS_OUT_OF_MEMORY",
            gisd_status::Internal => c"GISD_STATUS_INTERNAL",
            gisd_status::NotReady => c"GISD_STATUS_NOT_READY",
        }
    }
}

impl From<&Error> for gisd_status {
    fn from(e: &Error) -> Self {
        match e {
            Error::InvalidArgument(_) => gisd_status::InvalidArgument,
            Error::InvalidGeometry(_) => gisd_status::InvalidGeometry,
            Error::NotReady(_) => gisd_status::NotReady,
            Error::Cancelled => gisd_status::Cancelled,
            Error::OutOfMemory(_) => gisd_status::OutOfMemory,
            Error::Internal(_) => gisd_status::Internal,
        }
    }
}

thread_local! {
    /// The message of the last failed call on this thread ("" after a successful one).
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Stores `message` as this thread's last error (interior NUL bytes are replaced).
pub(crate) fn set_last_error(message: &str) {
    let c = CString::new(message.replace('\0', "\u{FFFD}")).expect("NUL bytes were replaced above");
    LAST_ERROR.with(|slot| *slot.borrow_mut() = c);
}

/// Text of a caught panic's payload.
fn panic_text(payload: &(dyn Any + Send)) -> &str {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s
    } else {
        "(no message)"
    }
}

/// Runs `body` for the entry point `function`, catching any panic. Records a failure as the
/// thread's last error message ("`function`: reason"), a success as "" when
/// `clear_on_success` (entry points returning a `gisd_status`), and returns `Ok(value)` or
/// the error. Use it through [`ffi_boundary!`](crate::ffi).
pub(crate) fn guard<T>(
    function: &str,
    clear_on_success: bool,
    body: impl FnOnce() -> Result<T>,
) -> Result<T> {
    let outcome = panic::catch_unwind(AssertUnwindSafe(body)).unwrap_or_else(|payload| {
        Err(Error::Internal(format!(
            "panic inside gisd: {}",
            panic_text(payload.as_ref())
        )))
    });
    match &outcome {
        Ok(_) if clear_on_success => set_last_error(""),
        Ok(_) => {}
        Err(e) => set_last_error(&format!("{function}: {e}")),
    }
    outcome
}

/// The status of an entry point's outcome.
pub(crate) fn status_of(outcome: Result<()>) -> gisd_status {
    match outcome {
        Ok(()) => gisd_status::Ok,
        Err(e) => gisd_status::from(&e),
    }
}

/// The message of the last gisd call on this thread that failed, or "" when the last call
/// returning a `gisd_status` succeeded (or none was made yet).
///
/// Ownership: the string belongs to gisd; do not free it. Lifetime: valid until the next
/// gisd call on this thread. Thread safety: each thread has its own message; callable from
/// any thread.
#[no_mangle]
pub extern "C" fn gisd_last_error_message() -> *const c_char {
    LAST_ERROR.with(|slot| slot.borrow().as_ptr())
}

/// The name of a status value, e.g. "GISD_STATUS_OK"; "GISD_STATUS_UNKNOWN" for a value
/// that is not a `gisd_status` enumerator.
///
/// Ownership and lifetime: a static string, never freed. Thread safety: callable from any
/// thread at any time.
#[no_mangle]
pub extern "C" fn gisd_status_name(status: RawStatus) -> *const c_char {
    gisd_status::ALL
        .into_iter()
        .find(|&s| s as RawStatus == status)
        .map_or(c"GISD_STATUS_UNKNOWN", gisd_status::name)
        .as_ptr()
}

/// Panics inside gisd on purpose and returns `GISD_STATUS_INTERNAL`, with a last error
/// message containing "gisd_selftest_panic: deliberate panic". Lets a host check that no
/// panic crosses the C boundary in its build and process. (The Rust runtime may print the
/// panic to stderr.)
///
/// Thread safety: callable from any thread at any time.
#[no_mangle]
pub extern "C" fn gisd_selftest_panic() -> gisd_status {
    ffi_boundary!("gisd_selftest_panic", {
        panic!("gisd_selftest_panic: deliberate panic");
    })
}
