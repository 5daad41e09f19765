//! The 34 functions of FMI 2.0 Co-Simulation, generic over the model. The export shells
//! (`fmu/cdylib/exports.rs`) forward each `#[no_mangle]` symbol to one of these.
//!
//! - [`lifecycle`]: instantiation, the experiment, the modes, the step, termination and reset;
//! - [`values`]: `fmi2Get*` and `fmi2Set*`, one loop each for the four types;
//! - [`state`]: the FMU state (get, set, free) and the unsupported serialization functions;
//! - [`status`]: the `fmi2Get*Status` family and the other unsupported functions.
//!
//! Each function with an instance runs under [`with`]: null and foreign pointers are rejected, the state is
//! checked against the function's allowed states, the body runs under `catch_unwind`, and an error or a
//! panic is logged and puts the instance in the Error state. Pointer arguments are checked for null before
//! use; `nvr == 0` is accepted with null arrays.
//!
//! # Safety
//! Every function here has the contract of the FMI 2.0 function it implements: pointers are null or valid
//! for the sizes passed, and a component is null or was returned by `instantiate` of the same model and
//! is not used by another thread during the call.

// The contract above is that of every function of the module; it is not repeated on each.
#![allow(clippy::missing_safety_doc)]

mod lifecycle;
mod state;
mod status;
mod values;

pub use lifecycle::*;
pub use state::*;
pub use status::*;
pub use values::*;

use super::panic::guard;
use super::types::*;
use super::{mask, mask_names, Instance};
use crate::error::FmuError;
use crate::model::FmuModel;
use std::ffi::{c_char, CStr};

/// Runs `body` on the instance behind `c` if `c` is one of ours and its state is in `allowed`; an error
/// (a panic included) is logged as `func: message` and puts the instance in the Error state.
///
/// # Safety
/// `c` is null or an instance of `instantiate::<M>` (the FMI contract of the caller).
unsafe fn with<M: FmuModel>(
    c: fmi2Component,
    func: &'static str,
    allowed: u8,
    body: impl FnOnce(&mut Instance<M>) -> Result<Status, FmuError>,
) -> fmi2Status {
    // SAFETY: the function's contract.
    let Some(inst) = (unsafe { Instance::<M>::from_ptr(c) }) else {
        // Without an instance there is no logger to report through.
        return fmi2Error;
    };
    let state = inst.core.state;
    let result = if allowed & state.bit() == 0 {
        Err(FmuError::NotAllowed {
            state: state.name(),
            allowed: mask_names(allowed),
        })
    } else {
        guard(|| body(&mut *inst)).and_then(|r| r)
    };
    match result {
        Ok(s) => s.code(),
        Err(e) => {
            inst.fail(&format!("{func}: {e}"));
            fmi2Error
        }
    }
}

/// An unsupported function: logged, `fmi2Error`, Error state.
///
/// # Safety
/// As [`with`].
unsafe fn unsupported<M: FmuModel>(
    c: fmi2Component,
    func: &'static str,
    why: &'static str,
) -> fmi2Status {
    // SAFETY: the function's contract is `with`'s.
    unsafe { with::<M>(c, func, mask::ALL, |_| Err(FmuError::NotSupported(why))) }
}

/// A C string argument.
///
/// # Safety
/// `p` is null or a NUL-terminated string that stays valid and unchanged for `'a` (the FMI contract of a
/// string argument, for the duration of the call).
unsafe fn c_str<'a>(p: *const c_char) -> Option<&'a CStr> {
    // SAFETY: non-null, and NUL-terminated and valid by the contract.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) })
}

/// An array argument of `n` values; NULL is accepted only with `n == 0`.
///
/// # Safety
/// `p` is null or valid for reads of `n` values of `T` for `'a`, and not written during it (the FMI
/// contract of an input array, for the duration of the call).
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &'static str) -> Result<&'a [T], FmuError> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(FmuError::NullArray { what, n });
    }
    // SAFETY: non-null, and valid for `n` reads by the contract.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// An output array argument of `n` values; NULL is accepted only with `n == 0`.
///
/// # Safety
/// `p` is null or valid for reads and writes of `n` values of `T` for `'a`, and not accessed otherwise
/// during it (the FMI contract of an output array, for the duration of the call).
unsafe fn slice_mut<'a, T>(
    p: *mut T,
    n: usize,
    what: &'static str,
) -> Result<&'a mut [T], FmuError> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(FmuError::NullArray { what, n });
    }
    // SAFETY: non-null, valid for `n` writes and not aliased, by the contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

pub fn get_types_platform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

pub fn get_version() -> *const c_char {
    VERSION.as_ptr()
}
