//! The `fmi2Get*Status` family (`fmi2DoStep` is synchronous: only `fmi2LastSuccessfulTime` and
//! `fmi2Terminated` have values; the other kinds are `fmi2Discard`, logged) and the unsupported
//! derivative and cancel functions.

use super::{unsupported, with};
use crate::error::FmuError;
use crate::fmi2::log::Category;
use crate::fmi2::types::*;
use crate::fmi2::{mask, Instance};
use crate::model::FmuModel;

/// The shape of the five status functions: `value` checked, then the value `answer` gives, or
/// `fmi2Discard` with `none` logged when it gives none.
///
/// # Safety
/// The FMI contract: `c` as in [`with`], `value` null or a valid, writable place for one `T`.
unsafe fn status<M: FmuModel, T>(
    c: fmi2Component,
    func: &'static str,
    value: *mut T,
    answer: impl FnOnce(&Instance<M>) -> Option<T>,
    none: &'static str,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if value.is_null() {
            return Err(FmuError::Null("value"));
        }
        match answer(inst) {
            Some(v) => {
                // SAFETY: non-null, and writable by the contract.
                unsafe { value.write(v) };
                Ok(Status::Ok)
            }
            None => {
                inst.log.log(Category::Discard, &format!("{func}: {none}"));
                Ok(Status::Discard)
            }
        }
    };
    // SAFETY: the function's contract is `with`'s for `c`.
    unsafe { with::<M>(c, func, mask::STATUS, body) }
}

pub unsafe fn get_status<M: FmuModel>(
    c: fmi2Component,
    _s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    let none = "no asynchronous step is running (fmi2DoStep is synchronous)";
    // SAFETY: the FMI contract of the caller is `status`'.
    unsafe { status::<M, _>(c, "fmi2GetStatus", value, |_| None, none) }
}

pub unsafe fn get_real_status<M: FmuModel>(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    let answer = |inst: &Instance<M>| (s == fmi2LastSuccessfulTime).then_some(inst.core.time);
    let none = "only fmi2LastSuccessfulTime is available";
    // SAFETY: the FMI contract of the caller is `status`'.
    unsafe { status(c, "fmi2GetRealStatus", value, answer, none) }
}

pub unsafe fn get_integer_status<M: FmuModel>(
    c: fmi2Component,
    _s: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    let none = "no Integer status is defined";
    // SAFETY: the FMI contract of the caller is `status`'.
    unsafe { status::<M, _>(c, "fmi2GetIntegerStatus", value, |_| None, none) }
}

pub unsafe fn get_boolean_status<M: FmuModel>(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    let answer = |_: &Instance<M>| (s == fmi2Terminated).then_some(fmi2False);
    let none = "only fmi2Terminated is available";
    // SAFETY: the FMI contract of the caller is `status`'.
    unsafe { status(c, "fmi2GetBooleanStatus", value, answer, none) }
}

pub unsafe fn get_string_status<M: FmuModel>(
    c: fmi2Component,
    _s: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    let none = "no asynchronous step is pending";
    // SAFETY: the FMI contract of the caller is `status`'.
    unsafe { status::<M, _>(c, "fmi2GetStringStatus", value, |_| None, none) }
}

pub unsafe fn get_directional_derivative<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    let why = "providesDirectionalDerivative=\"false\"";
    // SAFETY: the FMI contract of the caller is `unsupported`'s.
    unsafe { unsupported::<M>(c, "fmi2GetDirectionalDerivative", why) }
}

pub unsafe fn set_real_input_derivatives<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    let why = "canInterpolateInputs=\"false\"";
    // SAFETY: the FMI contract of the caller is `unsupported`'s.
    unsafe { unsupported::<M>(c, "fmi2SetRealInputDerivatives", why) }
}

pub unsafe fn get_real_output_derivatives<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    let why = "maxOutputDerivativeOrder=\"0\"";
    // SAFETY: the FMI contract of the caller is `unsupported`'s.
    unsafe { unsupported::<M>(c, "fmi2GetRealOutputDerivatives", why) }
}

pub unsafe fn cancel_step<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    let why = "fmi2DoStep is synchronous, canRunAsynchronuously=\"false\"";
    // SAFETY: the FMI contract of the caller is `unsupported`'s.
    unsafe { unsupported::<M>(c, "fmi2CancelStep", why) }
}
