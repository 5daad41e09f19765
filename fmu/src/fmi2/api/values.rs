//! `fmi2Get*` and `fmi2Set*` of the four types: one loop for the getters and one for the setters, with the
//! conversion of each type in its function.

use super::{c_str, slice, slice_mut, with};
use crate::error::FmuError;
use crate::fmi2::log::to_cstring;
use crate::fmi2::types::*;
use crate::fmi2::{check_settable, mask, var};
use crate::model::{Ctx, FmuModel};
use crate::variables::Type;
use std::ffi::CString;
use std::ptr;

/// The loop of the four getters: each value reference is checked for its type and read through the
/// model's key. `get` also sees the instance's string buffer (emptied first for `fmi2GetString`).
///
/// # Safety
/// The FMI contract of the getters: `c` as in [`with`], `vr` and `value` null or valid for `nvr` values.
unsafe fn get_values<M: FmuModel, T>(
    c: fmi2Component,
    func: &'static str,
    ty: Type,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut T,
    mut get: impl FnMut(&mut M, M::Key, &Ctx, &mut Vec<CString>) -> Result<T, FmuError>,
) -> fmi2Status {
    let body = |inst: &mut crate::fmi2::Instance<M>| {
        // SAFETY: by the contract, both arrays are null or hold `nvr` values; `value` is the importer's
        // buffer, not the instance's memory.
        let (vrs, out) = unsafe { (slice(vr, nvr, "vr")?, slice_mut(value, nvr, "value")?) };
        let p = inst.parts();
        if ty == Type::String {
            p.strings.clear();
        }
        for (o, &r) in out.iter_mut().zip(vrs) {
            let key = match p.slots.get(r as usize) {
                Some(s) if s.ty == ty => s.key,
                _ => return Err(var(p.vars, r, ty).err().unwrap_or(FmuError::UnknownVr(r))),
            };
            *o = get(&mut p.core.model, key, &p.ctx, p.strings)
                .map_err(|e| e.of_variable(&p.vars[r as usize].name, None))?;
        }
        Ok(Status::Ok)
    };
    // SAFETY: the function's contract is `with`'s for `c`.
    unsafe { with::<M>(c, func, mask::GET, body) }
}

/// The loop of the four setters: each value reference is checked for its type and for being settable in
/// the instance's state (the reason from the full table entry when it is not), then set through its key.
///
/// # Safety
/// The FMI contract of the setters: `c` as in [`with`], `vr` and `value` null or valid for `nvr` values.
unsafe fn set_values<M: FmuModel, T: Copy>(
    c: fmi2Component,
    func: &'static str,
    ty: Type,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const T,
    mut set: impl FnMut(&mut M, M::Key, T, &Ctx) -> Result<(), FmuError>,
) -> fmi2Status {
    let body = |inst: &mut crate::fmi2::Instance<M>| {
        // SAFETY: by the contract, both arrays are null or hold `nvr` values.
        let (vrs, vals) = unsafe { (slice(vr, nvr, "vr")?, slice(value, nvr, "value")?) };
        let p = inst.parts();
        let bit = p.core.state.bit();
        for (&r, &x) in vrs.iter().zip(vals) {
            match p.slots.get(r as usize) {
                Some(s) if s.ty == ty && s.set_in & bit != 0 => {
                    set(&mut p.core.model, s.key, x, &p.ctx)
                        .map_err(|e| e.of_variable(&p.vars[r as usize].name, Some(r)))?
                }
                _ => {
                    check_settable(p.core.state, var(p.vars, r, ty)?)?;
                    return Err(FmuError::NotSettableNow(r));
                }
            }
        }
        Ok(Status::Ok)
    };
    // SAFETY: the function's contract is `with`'s for `c`.
    unsafe { with::<M>(c, func, mask::SET, body) }
}

fn boolean(b: bool) -> fmi2Boolean {
    if b {
        fmi2True
    } else {
        fmi2False
    }
}

pub unsafe fn get_real<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    let get = |m: &mut M, k, ctx: &Ctx, _: &mut Vec<CString>| m.get_real(k, ctx);
    // SAFETY: the FMI contract of the caller is `get_values`'.
    unsafe { get_values(c, "fmi2GetReal", Type::Real, vr, nvr, value, get) }
}

pub unsafe fn get_integer<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    let get = |m: &mut M, k, ctx: &Ctx, _: &mut Vec<CString>| m.get_integer(k, ctx);
    // SAFETY: the FMI contract of the caller is `get_values`'.
    unsafe { get_values(c, "fmi2GetInteger", Type::Integer, vr, nvr, value, get) }
}

pub unsafe fn get_boolean<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    let get = |m: &mut M, k, ctx: &Ctx, _: &mut Vec<CString>| m.get_boolean(k, ctx).map(boolean);
    // SAFETY: the FMI contract of the caller is `get_values`'.
    unsafe { get_values(c, "fmi2GetBoolean", Type::Boolean, vr, nvr, value, get) }
}

/// `fmi2GetString`: the strings stay valid until the next `fmi2GetString` on the same instance (a
/// per-instance buffer).
pub unsafe fn get_string<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    let get = |m: &mut M, k, ctx: &Ctx, strings: &mut Vec<CString>| {
        strings.push(to_cstring(&m.get_string(k, ctx)?));
        // A pointer into the CString's heap buffer, which does not move when the Vec grows.
        Ok(strings.last().map_or(ptr::null(), |s| s.as_ptr()))
    };
    // SAFETY: the FMI contract of the caller is `get_values`'.
    unsafe { get_values(c, "fmi2GetString", Type::String, vr, nvr, value, get) }
}

pub unsafe fn set_real<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    let set = |m: &mut M, k, x: f64, ctx: &Ctx| {
        if !x.is_finite() {
            return Err(FmuError::NotFinite(x));
        }
        m.set_real(k, x, ctx)
    };
    // SAFETY: the FMI contract of the caller is `set_values`'.
    unsafe { set_values(c, "fmi2SetReal", Type::Real, vr, nvr, value, set) }
}

pub unsafe fn set_integer<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    let set = |m: &mut M, k, x, ctx: &Ctx| m.set_integer(k, x, ctx);
    // SAFETY: the FMI contract of the caller is `set_values`'.
    unsafe { set_values(c, "fmi2SetInteger", Type::Integer, vr, nvr, value, set) }
}

pub unsafe fn set_boolean<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    let set = |m: &mut M, k, x: fmi2Boolean, ctx: &Ctx| m.set_boolean(k, x != fmi2False, ctx);
    // SAFETY: the FMI contract of the caller is `set_values`'.
    unsafe { set_values(c, "fmi2SetBoolean", Type::Boolean, vr, nvr, value, set) }
}

pub unsafe fn set_string<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    let set = |m: &mut M, k, x: fmi2String, ctx: &Ctx| {
        // SAFETY: the FMI contract: each string is NULL or NUL-terminated and valid during the call; it is
        // copied before returning (the importer's string need not outlive the call).
        let s = unsafe { c_str(x) }.ok_or(FmuError::Null("the string"))?;
        let s = s.to_str().map_err(|_| FmuError::NotUtf8("the string"))?;
        m.set_string(k, s, ctx)
    };
    // SAFETY: the FMI contract of the caller is `set_values`'.
    unsafe { set_values(c, "fmi2SetString", Type::String, vr, nvr, value, set) }
}
