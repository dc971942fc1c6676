//! The C ABI of hzd-ndob's controller component (`hzd::runtime::AnyController` (the core crate `hzd-ndob`)): the
//! functions of `include/hzd_ndob.h`. Every entry point checks its pointers and lengths,
//! returns a code (or NULL) on error with the message kept for `hzd_controller_last_error`,
//! and catches panics so that none unwinds into C.

use hzd::runtime::{AnyController, ControllerOptions, Leg, RuntimeError};
use std::ffi::{c_char, c_int, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// `HZD_OK` and the error codes of the header.
pub const HZD_OK: c_int = 0;
/// A NULL pointer where one is needed.
pub const HZD_ERR_NULL: c_int = 1;
/// An array of the wrong length.
pub const HZD_ERR_SIZE: c_int = 2;
/// NaN or infinity in the state or the time.
pub const HZD_ERR_NOT_FINITE: c_int = 3;
/// The time did not increase.
pub const HZD_ERR_TIME: c_int = 4;
/// A touch-down of a swing foot behind the stance foot.
pub const HZD_ERR_SWITCH_BEHIND: c_int = 5;
/// Anything else.
pub const HZD_ERR_OTHER: c_int = 6;

/// The opaque controller of the header.
pub struct HzdController {
    inner: AnyController,
    last_error: CString,
}

fn code(e: &RuntimeError) -> c_int {
    match e {
        RuntimeError::WrongSize { .. } => HZD_ERR_SIZE,
        RuntimeError::NotFinite { .. } | RuntimeError::TorqueNotFinite { .. } => HZD_ERR_NOT_FINITE,
        RuntimeError::TimeNotIncreasing { .. } => HZD_ERR_TIME,
        RuntimeError::SwitchBehind { .. } => HZD_ERR_SWITCH_BEHIND,
        _ => HZD_ERR_OTHER,
    }
}

fn message(s: String) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

fn write_err(err: *mut c_char, len: usize, msg: &str) {
    if err.is_null() || len == 0 {
        return;
    }
    let bytes = msg.as_bytes();
    let n = bytes.len().min(len - 1);
    // SAFETY: the caller gives `len` writable bytes at `err`.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), err.cast::<u8>(), n);
        *err.add(n) = 0;
    }
}

/// # Safety
/// `p` is NULL or a NUL-terminated string.
unsafe fn text<'a>(p: *const c_char, what: &str) -> Result<&'a str, String> {
    if p.is_null() {
        return Err(format!("{what} is NULL"));
    }
    // SAFETY: as the function's contract says.
    unsafe { CStr::from_ptr(p) }
        .to_str()
        .map_err(|_| format!("{what} is not UTF-8"))
}

/// See `hzd_controller_new` in the header.
///
/// # Safety
/// `model`, `gait` are NUL-terminated strings, `options` one or NULL; `err` is NULL or has
/// `err_len` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn hzd_controller_new(
    model: *const c_char,
    gait: *const c_char,
    options: *const c_char,
    err: *mut c_char,
    err_len: usize,
) -> *mut HzdController {
    let r = catch_unwind(|| -> Result<HzdController, String> {
        // SAFETY: the caller's contract.
        let (model, gait) = unsafe { (text(model, "model")?, text(gait, "gait")?) };
        let options = if options.is_null() {
            ""
        } else {
            // SAFETY: the caller's contract.
            unsafe { text(options, "options")? }
        };
        let opts = ControllerOptions::parse(options).map_err(|e| e.to_string())?;
        let inner = AnyController::build(model, gait, &opts).map_err(|e| e.to_string())?;
        Ok(HzdController {
            inner,
            last_error: CString::default(),
        })
    });
    match r {
        Ok(Ok(c)) => Box::into_raw(Box::new(c)),
        Ok(Err(msg)) => {
            write_err(err, err_len, &msg);
            std::ptr::null_mut()
        }
        Err(_) => {
            write_err(
                err,
                err_len,
                "internal error (a panic) while building the controller",
            );
            std::ptr::null_mut()
        }
    }
}

/// See `hzd_controller_nq` in the header (0 for NULL).
///
/// # Safety
/// `c` is NULL or from `hzd_controller_new`.
#[no_mangle]
pub unsafe extern "C" fn hzd_controller_nq(c: *const HzdController) -> usize {
    // SAFETY: the caller's contract.
    unsafe { c.as_ref() }.map_or(0, |c| c.inner.nq())
}

/// # Safety
/// `p` is NULL or points to `n` readable doubles.
unsafe fn slice<'a>(p: *const f64, n: usize) -> Option<&'a [f64]> {
    // SAFETY: the function's contract.
    (!p.is_null()).then(|| unsafe { std::slice::from_raw_parts(p, n) })
}

/// See `hzd_controller_step` in the header.
///
/// # Safety
/// `c` from `hzd_controller_new`; `q`, `qd` point to `n` doubles, `u` to `m` writable ones,
/// `foot_speed` and `normal_force` to 2 doubles or are NULL.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn hzd_controller_step(
    c: *mut HzdController,
    t: f64,
    q: *const f64,
    qd: *const f64,
    n: usize,
    touchdown: c_int,
    foot_speed: *const f64,
    normal_force: *const f64,
    u: *mut f64,
    m: usize,
) -> c_int {
    // SAFETY: the caller's contract.
    let Some(c) = (unsafe { c.as_mut() }) else {
        return HZD_ERR_NULL;
    };
    // SAFETY: the caller's contract.
    let (q, qd) = match unsafe { (slice(q, n), slice(qd, n)) } {
        (Some(q), Some(qd)) if !u.is_null() => (q, qd),
        _ => {
            c.last_error = message("q, qd or u is NULL".into());
            return HZD_ERR_NULL;
        }
    };
    // SAFETY: the caller's contract.
    let (fs, nf) = unsafe { (slice(foot_speed, 2), slice(normal_force, 2)) };
    let pair = |s: Option<&[f64]>| s.map(|s| [s[0], s[1]]);
    // SAFETY: the caller gives `m` writable doubles at `u`.
    let out = unsafe { std::slice::from_raw_parts_mut(u, m) };
    let inner = &mut c.inner;
    let r = catch_unwind(AssertUnwindSafe(|| {
        inner.step_slices(t, q, qd, touchdown != 0, pair(fs), pair(nf), out)
    }));
    match r {
        Ok(Ok(())) => HZD_OK,
        Ok(Err(e)) => {
            c.last_error = message(e.to_string());
            code(&e)
        }
        Err(_) => {
            c.last_error = message("internal error (a panic) in the control step".into());
            HZD_ERR_OTHER
        }
    }
}

/// See `hzd_controller_status` in the header.
///
/// # Safety
/// `c` from `hzd_controller_new`; each output pointer NULL or writable (`dhat`: `n` doubles).
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn hzd_controller_status(
    c: *const HzdController,
    stance: *mut c_int,
    switched: *mut c_int,
    holding: *mut c_int,
    theta: *mut f64,
    s: *mut f64,
    dhat: *mut f64,
    n: usize,
) -> c_int {
    // SAFETY: the caller's contract.
    let Some(c) = (unsafe { c.as_ref() }) else {
        return HZD_ERR_NULL;
    };
    let (leg, sw, hold, th, ph) = c.inner.status_flags();
    // SAFETY: the caller's contract, for each pointer.
    unsafe {
        if let Some(p) = stance.as_mut() {
            *p = match leg {
                Leg::First => 0,
                Leg::Second => 1,
            };
        }
        if let Some(p) = switched.as_mut() {
            *p = sw as c_int;
        }
        if let Some(p) = holding.as_mut() {
            *p = hold as c_int;
        }
        if let Some(p) = theta.as_mut() {
            *p = th;
        }
        if let Some(p) = s.as_mut() {
            *p = ph;
        }
        if !dhat.is_null()
            && c.inner
                .dhat_into(std::slice::from_raw_parts_mut(dhat, n))
                .is_err()
        {
            return HZD_ERR_SIZE;
        }
    }
    HZD_OK
}

/// See `hzd_controller_reset` in the header.
///
/// # Safety
/// `c` from `hzd_controller_new`.
#[no_mangle]
pub unsafe extern "C" fn hzd_controller_reset(c: *mut HzdController, stance: c_int) -> c_int {
    // SAFETY: the caller's contract.
    let Some(c) = (unsafe { c.as_mut() }) else {
        return HZD_ERR_NULL;
    };
    let leg = match stance {
        0 => Leg::First,
        1 => Leg::Second,
        other => {
            c.last_error = message(format!("stance = {other}: 0 (first leg) or 1 (second)"));
            return HZD_ERR_OTHER;
        }
    };
    c.inner.reset(leg);
    HZD_OK
}

/// See `hzd_controller_last_error` in the header.
///
/// # Safety
/// `c` is NULL or from `hzd_controller_new`.
#[no_mangle]
pub unsafe extern "C" fn hzd_controller_last_error(c: *const HzdController) -> *const c_char {
    static NULL_MSG: &CStr = c"the controller is NULL";
    // SAFETY: the caller's contract.
    match unsafe { c.as_ref() } {
        Some(c) => c.last_error.as_ptr(),
        None => NULL_MSG.as_ptr(),
    }
}

/// See `hzd_controller_free` in the header.
///
/// # Safety
/// `c` is NULL or from `hzd_controller_new`, and not used after.
#[no_mangle]
pub unsafe extern "C" fn hzd_controller_free(c: *mut HzdController) {
    if !c.is_null() {
        // SAFETY: from Box::into_raw in hzd_controller_new.
        drop(unsafe { Box::from_raw(c) });
    }
}
