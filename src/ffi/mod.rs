//! The C ABI (`include/gisd.h`, generated from this module by cbindgen).
//!
//! Thin by design: every entry point validates its arguments, translates C data into the
//! library's types and back, and holds no algorithm. One file per C type:
//! [`status`] (`gisd_status`, last error, panic boundary), [`surface`] (`gisd_surface`),
//! [`params`] (`gisd_preset`, `gisd_params`), [`analysis`] (`gisd_stage`,
//! `gisd_progress_fn`, `gisd_analysis`), [`curvature`] (`gisd_curvature`).
//!
//! Conventions shared by every entry point:
//! - the body runs inside `ffi_boundary!`: no panic crosses the boundary (it becomes
//!   `GISD_STATUS_INTERNAL` with the panic message), and the thread's last error message is
//!   set on failure; calls returning a `gisd_status` set it to "" on success, the others
//!   (`gisd_*_free`, counts) leave it alone then;
//! - NULL or misaligned pointers, unknown enumerator values and overflowing counts are
//!   `GISD_STATUS_INVALID_ARGUMENT`, checked before any work; enumerators are received as
//!   plain integers so an out-of-range value is an error, not undefined behaviour;
//! - handles carry a tag checked on entry, so a freed handle or one of another type is
//!   usually reported (best effort: it cannot catch every dangling pointer);
//! - output pointers are set to NULL / 0 on entry, so they hold nothing stale on failure.

/// Runs an entry point's body inside the panic boundary ([`status::guard`]).
///
/// `ffi_boundary!("name", { body })` — `body` evaluates to `Result<()>`; the macro yields the
/// `gisd_status`. `ffi_boundary!("name", default = v, { body })` — `body` evaluates to
/// `Result<T>`; the macro yields the value, or `v` on error or panic (for entry points that
/// return a count or nothing). Only the first form clears the last error message on
/// success: a host's destructor (`gisd_*_free`) or count query between a failing call and
/// `gisd_last_error_message` must not erase the reason.
macro_rules! ffi_boundary {
    ($function:expr, $body:block) => {
        $crate::ffi::status::status_of($crate::ffi::status::guard(
            $function,
            true,
            || -> $crate::error::Result<()> { $body },
        ))
    };
    ($function:expr, default = $default:expr, $body:block) => {
        $crate::ffi::status::guard($function, false, || $body).unwrap_or($default)
    };
}

// In the order of the header (cbindgen emits items in the order it reads them); blank lines
// keep rustfmt from sorting them.
pub mod status;

pub mod surface;

pub mod params;

pub mod curvature;

pub mod features;

pub mod matching;

pub mod analysis;

use std::ffi::c_char;
use std::ptr::NonNull;

use crate::error::{ensure_arg, Error, Result};

/// The library version from `Cargo.toml`, e.g. "0.1.0"; equal to `GISD_VERSION_STRING` of
/// the header the caller compiled against when both come from the same release.
///
/// Ownership and lifetime: a static string, never freed. Thread safety: callable from any
/// thread at any time.
#[no_mangle]
pub extern "C" fn gisd_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// An opaque heap-allocated handle type, tagged so that a freed handle or one of another
/// type is caught on entry (best effort).
///
/// Handle types are `#[repr(C, align(8))]` with a `u64` tag as their first field: every
/// handle's tag is then at offset 0, so the check reads in-bounds memory whatever kind of
/// handle the pointer really is; `align(8)` also makes cbindgen emit only a forward
/// declaration, keeping the type opaque in C.
///
/// # Safety
/// Implementors must be `#[repr(C)]` with a `u64` first field that holds [`Handle::TAG`]
/// from construction until [`free_handle`] clears it.
pub(crate) unsafe trait Handle: Sized {
    /// The C type name, for messages.
    const NAME: &'static str;
    /// The tag value of a live handle.
    const TAG: u64;
}

/// Moves `value` to the heap and returns the handle the caller owns.
pub(crate) fn into_handle<T: Handle>(value: T) -> *mut T {
    Box::into_raw(Box::new(value))
}

/// Checks `p` (argument `arg`): not NULL, aligned, and tagged as a live `T`.
///
/// # Safety
/// `p` must be NULL or point to memory that is readable for a `T` (documented contract:
/// a handle returned by gisd and not freed). The tag check catches double frees and
/// mixed-up handle types on a best-effort basis.
unsafe fn check_handle<T: Handle>(p: *const T, arg: &str) -> Result<()> {
    ensure_arg(!p.is_null(), || format!("`{arg}` is NULL"))?;
    ensure_arg(p.is_aligned(), || {
        format!("`{arg}` is misaligned: not a {} handle", T::NAME)
    })?;
    // SAFETY: `p` is non-NULL and aligned, and by the caller's contract points to a live
    // handle, whose first field is its `u64` tag (the `Handle` contract), valid for any bit
    // pattern.
    let tag = unsafe { p.cast::<u64>().read() };
    ensure_arg(tag == T::TAG, || {
        format!(
            "`{arg}` is not a live {} (freed already, or another kind of handle)",
            T::NAME
        )
    })
}

/// The handle behind `p` as a shared reference, after [`check_handle`].
///
/// # Safety
/// As for [`check_handle`]; no `&mut` to the handle may exist for `'a` (the documented
/// rule that a handle is not read while it is being run or freed).
pub(crate) unsafe fn handle_ref<'a, T: Handle>(p: *const T, arg: &str) -> Result<&'a T> {
    // SAFETY: forwarded contract.
    unsafe { check_handle(p, arg)? };
    // SAFETY: checked above: non-NULL, aligned, tagged as a live `T`.
    Ok(unsafe { &*p })
}

/// The handle behind `p` as an exclusive reference, after [`check_handle`].
///
/// # Safety
/// As for [`check_handle`]; no other reference to the handle may exist for `'a` (the
/// documented rule that a handle is not used concurrently with a mutating call).
pub(crate) unsafe fn handle_mut<'a, T: Handle>(p: *mut T, arg: &str) -> Result<&'a mut T> {
    // SAFETY: forwarded contract.
    unsafe { check_handle(p, arg)? };
    // SAFETY: checked above: non-NULL, aligned, tagged as a live `T`; exclusivity is the
    // caller's contract.
    Ok(unsafe { &mut *p })
}

/// Frees a handle made by [`into_handle`]; NULL is a no-op. The tag is cleared first so a
/// second free of the same pointer is reported instead of freeing twice (best effort).
///
/// # Safety
/// `p` must be NULL or a handle from [`into_handle`] not used by anyone else.
pub(crate) unsafe fn free_handle<T: Handle>(p: *mut T, arg: &str) -> Result<()> {
    if p.is_null() {
        return Ok(());
    }
    // SAFETY: forwarded contract.
    unsafe { check_handle(p, arg)? };
    // SAFETY: `p` is a live, exclusively owned `T` allocated by `Box` in `into_handle`: the
    // tag may be overwritten and the box reclaimed.
    unsafe {
        p.cast::<u64>().write(0);
        drop(Box::from_raw(p));
    }
    Ok(())
}

/// A checked output pointer (non-NULL, aligned) of a C call.
pub(crate) struct Out<T>(NonNull<T>);

impl<T> Out<T> {
    /// Checks `p` (argument `arg`) and writes `initial` through it, so the output holds no
    /// stale value if the call fails later.
    ///
    /// # Safety
    /// `p` must be NULL or valid for writing a `T` for as long as the `Out` is used.
    pub(crate) unsafe fn new(p: *mut T, arg: &str, initial: T) -> Result<Self> {
        let p =
            NonNull::new(p).ok_or_else(|| Error::InvalidArgument(format!("`{arg}` is NULL")))?;
        ensure_arg(p.is_aligned(), || format!("`{arg}` is misaligned"))?;
        let out = Out(p);
        out.set(initial);
        Ok(out)
    }

    /// Writes the output.
    pub(crate) fn set(&self, value: T) {
        // SAFETY: non-NULL and aligned (checked in `new`), writable (contract of `new`);
        // `write` does not drop the possibly uninitialised old value.
        unsafe { self.0.as_ptr().write(value) }
    }
}

/// The caller's input array `p` of `n` records of `width` values each, as a slice of
/// `n * width` values.
///
/// # Safety
/// `p` must be NULL or point to `n * width` readable, initialised values of `T` that are
/// not written during the call.
pub(crate) unsafe fn input_array<'a, T>(
    p: *const T,
    n: usize,
    width: usize,
    arg: &str,
) -> Result<&'a [T]> {
    ensure_arg(!p.is_null(), || format!("`{arg}` is NULL"))?;
    ensure_arg(p.is_aligned(), || format!("`{arg}` is misaligned"))?;
    let len = n
        .checked_mul(width)
        .filter(|len| {
            len.checked_mul(size_of::<T>())
                .is_some_and(|b| b <= isize::MAX as usize)
        })
        .ok_or_else(|| {
            Error::InvalidArgument(format!(
                "`{arg}`: a count of {n} overflows the address space"
            ))
        })?;
    // SAFETY: `p` is non-NULL and aligned, `len` values fit in `isize::MAX` bytes, and the
    // caller guarantees they are readable and unchanged during the call.
    Ok(unsafe { std::slice::from_raw_parts(p, len) })
}

/// Copies `values` (consecutive triples) into a vector of `make(triple)`, reporting a failed
/// allocation as `OutOfMemory` instead of aborting the host.
pub(crate) fn copy_triples<T: Copy, U>(values: &[T], make: impl Fn([T; 3]) -> U) -> Result<Vec<U>> {
    let n = values.len() / 3;
    let mut out = Vec::new();
    out.try_reserve_exact(n).map_err(|_| {
        Error::OutOfMemory(format!(
            "cannot allocate {} bytes to copy {n} input records",
            n.saturating_mul(size_of::<U>())
        ))
    })?;
    out.extend(values.chunks_exact(3).map(|c| make([c[0], c[1], c[2]])));
    Ok(out)
}
