//! The 34 functions of FMI 2.0 Co-Simulation, generic over the model. The export shells
//! (`fmu/cdylib/exports.rs`) forward each `#[no_mangle]` symbol to one of these.
//!
//! Each function with an instance runs under [`with`]: null and foreign pointers are rejected, the state is
//! checked against the function's allowed states, the body runs under `catch_unwind`, and an error or a
//! panic is logged and puts the instance in the Error state. Pointer arguments are checked for null before
//! use; `nvr == 0` is accepted with null arrays.
//!
//! # Safety
//! Every function here has the contract of the FMI 2.0 function it implements: pointers are null or valid
//! for the sizes passed, and a component is null or was returned by `instantiate` of the same model.

// The contract above is that of every function of the module; it is not repeated on each.
#![allow(clippy::missing_safety_doc)]

use super::log::{Category, Logger};
use super::panic::guard;
use super::types::*;
use super::uri::file_uri_to_path;
use super::{check_settable, mask, mask_names, var, Instance, Snapshot, State, SNAPSHOT_MAGIC};
use crate::model::{Ctx, FmuModel, StepOk};
use crate::variables::Type;
use crate::xml;
use std::ffi::{c_char, CStr};
use std::ptr;

/// Runs `body` on the instance behind `c` if `c` is one of ours and its state is in `allowed`.
unsafe fn with<M: FmuModel>(
    c: fmi2Component,
    func: &'static str,
    allowed: u8,
    body: impl FnOnce(&mut Instance<M>) -> Result<Status, String>,
) -> fmi2Status {
    let Some(inst) = Instance::<M>::from_ptr(c) else {
        // Without an instance there is no logger to report through.
        return fmi2Error;
    };
    let state = inst.core.state;
    if allowed & state.bit() == 0 {
        let msg = if allowed == 0 {
            format!("{func}: not supported by this FMU")
        } else {
            format!(
                "{func}: not allowed in state {} (allowed in: {})",
                state.name(),
                mask_names(allowed)
            )
        };
        inst.fail(&msg);
        return fmi2Error;
    }
    match guard(|| body(&mut *inst)) {
        Ok(Ok(s)) => s.code(),
        Ok(Err(msg)) => {
            inst.fail(&format!("{func}: {msg}"));
            fmi2Error
        }
        Err(panic) => {
            inst.fail(&format!("{func}: internal error (caught panic: {panic})"));
            fmi2Error
        }
    }
}

/// An unsupported function: logged, `fmi2Error`, Error state.
unsafe fn unsupported<M: FmuModel>(c: fmi2Component, func: &'static str, why: &str) -> fmi2Status {
    with::<M>(c, func, mask::ALL, |_| {
        Err(format!("not supported by this FMU ({why})"))
    })
}

unsafe fn c_str<'a>(p: fmi2String) -> Option<&'a CStr> {
    (!p.is_null()).then(|| CStr::from_ptr(p))
}

unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], String> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL with {n} entries"));
    }
    Ok(std::slice::from_raw_parts(p, n))
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], String> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL with {n} entries"));
    }
    Ok(std::slice::from_raw_parts_mut(p, n))
}

pub fn get_types_platform() -> *const c_char {
    TYPES_PLATFORM.as_ptr()
}

pub fn get_version() -> *const c_char {
    VERSION.as_ptr()
}

/// `fmi2Instantiate`: checks the arguments (a non-empty name, Co-Simulation, the GUID of this binary, a
/// `file:` resource URI or none) and returns a new instance, or NULL with the reason logged.
pub unsafe fn instantiate<M: FmuModel>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    fmu_guid: fmi2String,
    fmu_resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let made = guard(|| {
        if functions.is_null() {
            return ptr::null_mut();
        }
        // The struct is valid only during this call: copy what is kept.
        let f = *functions;
        let name = c_str(instance_name)
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let log = Logger::new(
            f.logger,
            f.componentEnvironment,
            &name,
            logging_on != fmi2False,
        );
        let fail = |msg: String| -> fmi2Component {
            log.log(Category::Error, &format!("fmi2Instantiate: {msg}"));
            ptr::null_mut()
        };
        if name.trim().is_empty() {
            return fail("instanceName must be a non-empty string".into());
        }
        if fmu_type != fmi2CoSimulation {
            return fail(format!(
                "{} implements FMI 2.0 Co-Simulation only (fmuType = {fmu_type}, fmi2CoSimulation = 1)",
                M::info().model_identifier
            ));
        }
        let expected = xml::guid::<M>();
        let got = c_str(fmu_guid)
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        if got != expected {
            return fail(format!(
                "wrong GUID \"{got}\": this binary of {} is \"{expected}\" (modelDescription.xml and \
                 binary do not belong together)",
                M::info().model_identifier
            ));
        }
        let resources = match c_str(fmu_resource_location).map(|s| s.to_str()) {
            None => None,
            Some(Ok("")) => None,
            Some(Ok(uri)) => match file_uri_to_path(uri) {
                Ok(p) => Some(p),
                Err(e) => return fail(e),
            },
            Some(Err(_)) => return fail("fmuResourceLocation is not valid UTF-8".into()),
        };
        let inst = Box::new(Instance::<M>::new(log, resources));
        inst.log.event(|| {
            format!(
                "fmi2Instantiate: {} {} (GUID {expected}), resources {}",
                M::info().model_identifier,
                name,
                inst.resources
                    .as_ref()
                    .map_or("none".into(), |p| p.display().to_string())
            )
        });
        Box::into_raw(inst) as fmi2Component
    });
    made.unwrap_or(ptr::null_mut())
}

pub unsafe fn free_instance<M: FmuModel>(c: fmi2Component) {
    let _ = guard(|| {
        if let Some(inst) = Instance::<M>::from_ptr(c) {
            inst.invalidate();
            drop(Box::from_raw(inst as *mut Instance<M>));
        }
    });
}

pub unsafe fn set_debug_logging<M: FmuModel>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n_categories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    with::<M>(c, "fmi2SetDebugLogging", mask::ALL, |inst| {
        let on = logging_on != fmi2False;
        if n_categories == 0 {
            inst.log.set_all(on);
            return Ok(Status::Ok);
        }
        let names = slice(categories, n_categories, "categories")?;
        let mut cats = Vec::with_capacity(names.len());
        for &p in names {
            let name = c_str(p).ok_or("a category name is NULL")?;
            let cat = Category::from_name(name.to_bytes()).ok_or_else(|| {
                format!(
                    "unknown log category \"{}\" (the categories are {})",
                    name.to_string_lossy(),
                    Category::ALL
                        .map(|c| c.name().to_string_lossy().into_owned())
                        .join(", ")
                )
            })?;
            cats.push(cat);
        }
        for cat in cats {
            inst.log.set(cat, on);
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn setup_experiment<M: FmuModel>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    with::<M>(c, "fmi2SetupExperiment", mask::I, |inst| {
        if !start_time.is_finite() {
            return Err(format!("startTime = {start_time} is not finite"));
        }
        let stop = if stop_time_defined != fmi2False {
            if !(stop_time.is_finite() && stop_time >= start_time) {
                return Err(format!(
                    "stopTime = {stop_time} must be finite and not before startTime = {start_time}"
                ));
            }
            Some(stop_time)
        } else {
            None
        };
        inst.core.start_time = start_time;
        inst.core.time = start_time;
        inst.core.stop_time = stop;
        Ok(Status::Ok)
    })
}

pub unsafe fn enter_initialization_mode<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, "fmi2EnterInitializationMode", mask::I, |inst| {
        inst.core.state = State::InitializationMode;
        inst.core.time = inst.core.start_time;
        Ok(Status::Ok)
    })
}

pub unsafe fn exit_initialization_mode<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, "fmi2ExitInitializationMode", mask::IM, |inst| {
        let Instance {
            log,
            resources,
            core,
            ..
        } = inst;
        let ctx = Ctx {
            log,
            resources: resources.as_deref(),
            state: core.state,
        };
        core.model.initialize(&ctx)?;
        core.state = State::StepComplete;
        Ok(Status::Ok)
    })
}

pub unsafe fn terminate<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, "fmi2Terminate", mask::SC, |inst| {
        inst.core.state = State::Terminated;
        inst.log
            .event(|| format!("fmi2Terminate at t = {}", inst.core.time));
        Ok(Status::Ok)
    })
}

pub unsafe fn reset<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    with::<M>(c, "fmi2Reset", mask::ALL, |inst| {
        inst.reset();
        inst.log
            .event(|| "fmi2Reset: back to Instantiated with the start values".into());
        Ok(Status::Ok)
    })
}

/// The shared loop of the four getters.
unsafe fn get_values<M: FmuModel, T>(
    c: fmi2Component,
    func: &'static str,
    ty: Type,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut T,
    mut get: impl FnMut(&mut M, M::Key, &Ctx) -> Result<T, String>,
) -> fmi2Status {
    with::<M>(c, func, mask::GET, |inst| {
        let vrs = slice(vr, nvr, "vr")?;
        let out = slice_mut(value, nvr, "value")?;
        let Instance {
            log,
            resources,
            vars,
            slots,
            core,
            ..
        } = inst;
        let ctx = Ctx {
            log,
            resources: resources.as_deref(),
            state: core.state,
        };
        for (o, &r) in out.iter_mut().zip(vrs) {
            match slots.get(r as usize) {
                Some(s) if s.ty == ty => {
                    *o = get(&mut core.model, s.key, &ctx)
                        .map_err(|e| format!("{}: {e}", vars[r as usize].name))?
                }
                _ => return Err(var(vars, r, ty).err().unwrap_or_default()),
            }
        }
        Ok(Status::Ok)
    })
}

/// The shared loop of the four setters.
unsafe fn set_values<M: FmuModel, T: Copy>(
    c: fmi2Component,
    func: &'static str,
    ty: Type,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const T,
    mut set: impl FnMut(&mut M, M::Key, T, &Ctx) -> Result<(), String>,
) -> fmi2Status {
    with::<M>(c, func, mask::SET, |inst| {
        let vrs = slice(vr, nvr, "vr")?;
        let vals = slice(value, nvr, "value")?;
        let Instance {
            log,
            resources,
            vars,
            slots,
            core,
            ..
        } = inst;
        let ctx = Ctx {
            log,
            resources: resources.as_deref(),
            state: core.state,
        };
        let bit = core.state.bit();
        for (&r, &x) in vrs.iter().zip(vals) {
            match slots.get(r as usize) {
                Some(s) if s.ty == ty && s.set_in & bit != 0 => {
                    set(&mut core.model, s.key, x, &ctx).map_err(|e| {
                        format!("{} (value reference {r}): {e}", vars[r as usize].name)
                    })?
                }
                _ => {
                    // The reason, from the full table entry.
                    check_settable(core.state, var(vars, r, ty)?)?;
                    return Err(format!("value reference {r} cannot be set now"));
                }
            }
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn get_real<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    get_values::<M, f64>(c, "fmi2GetReal", Type::Real, vr, nvr, value, |m, k, ctx| {
        m.get_real(k, ctx)
    })
}

pub unsafe fn get_integer<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    get_values::<M, i32>(
        c,
        "fmi2GetInteger",
        Type::Integer,
        vr,
        nvr,
        value,
        |m, k, ctx| m.get_integer(k, ctx),
    )
}

pub unsafe fn get_boolean<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    get_values::<M, fmi2Boolean>(
        c,
        "fmi2GetBoolean",
        Type::Boolean,
        vr,
        nvr,
        value,
        |m, k, ctx| {
            m.get_boolean(k, ctx)
                .map(|b| if b { fmi2True } else { fmi2False })
        },
    )
}

/// `fmi2GetString`: the strings stay valid until the next `fmi2GetString` on the same instance (a
/// per-instance buffer).
pub unsafe fn get_string<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    with::<M>(c, "fmi2GetString", mask::GET, |inst| {
        let vrs = slice(vr, nvr, "vr")?;
        let out = slice_mut(value, nvr, "value")?;
        let Instance {
            log,
            resources,
            vars,
            core,
            strings,
            ..
        } = inst;
        let ctx = Ctx {
            log,
            resources: resources.as_deref(),
            state: core.state,
        };
        strings.clear();
        for &r in vrs {
            let v = var(vars, r, Type::String)?;
            let s = core
                .model
                .get_string(v.key, &ctx)
                .map_err(|e| format!("{}: {e}", v.name))?;
            strings.push(super::log::to_cstring(&s));
        }
        // Pointers into the CStrings' heap buffers, which do not move when the Vec grows.
        for (o, s) in out.iter_mut().zip(strings.iter()) {
            *o = s.as_ptr();
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn set_real<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    set_values::<M, f64>(
        c,
        "fmi2SetReal",
        Type::Real,
        vr,
        nvr,
        value,
        |m, k, x, ctx| {
            if !x.is_finite() {
                return Err(format!("{x} is not a finite number"));
            }
            m.set_real(k, x, ctx)
        },
    )
}

pub unsafe fn set_integer<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    set_values::<M, i32>(
        c,
        "fmi2SetInteger",
        Type::Integer,
        vr,
        nvr,
        value,
        |m, k, x, ctx| m.set_integer(k, x, ctx),
    )
}

pub unsafe fn set_boolean<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    set_values::<M, fmi2Boolean>(
        c,
        "fmi2SetBoolean",
        Type::Boolean,
        vr,
        nvr,
        value,
        |m, k, x, ctx| m.set_boolean(k, x != fmi2False, ctx),
    )
}

pub unsafe fn set_string<M: FmuModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    set_values::<M, fmi2String>(
        c,
        "fmi2SetString",
        Type::String,
        vr,
        nvr,
        value,
        |m, k, x, ctx| {
            // Copied before returning: the importer's string need not outlive the call.
            let s = c_str(x)
                .ok_or("the string is NULL")?
                .to_str()
                .map_err(|_| "the string is not valid UTF-8".to_string())?
                .to_owned();
            m.set_string(k, &s, ctx)
        },
    )
}

/// `fmi2GetFMUstate`: a copy of the instance's state (model, state-machine state and time); `*state` not
/// NULL reuses that FMU state.
pub unsafe fn get_fmu_state<M: FmuModel>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    with::<M>(c, "fmi2GetFMUstate", mask::ALL, |inst| {
        if state.is_null() {
            return Err("the FMUstate pointer is NULL".into());
        }
        if (*state).is_null() {
            let snap = Box::new(Snapshot {
                magic: SNAPSHOT_MAGIC,
                core: inst.core.clone(),
            });
            *state = Box::into_raw(snap) as fmi2FMUstate;
        } else {
            Snapshot::<M>::from_ptr(*state)?.core = inst.core.clone();
        }
        Ok(Status::Ok)
    })
}

pub unsafe fn set_fmu_state<M: FmuModel>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    with::<M>(c, "fmi2SetFMUstate", mask::ALL, |inst| {
        let snap = Snapshot::<M>::from_ptr(state)?;
        inst.core = snap.core.clone();
        Ok(Status::Ok)
    })
}

pub unsafe fn free_fmu_state<M: FmuModel>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    with::<M>(c, "fmi2FreeFMUstate", mask::ALL, |_| {
        if state.is_null() {
            return Err("the FMUstate pointer is NULL".into());
        }
        if (*state).is_null() {
            return Ok(Status::Ok);
        }
        let snap = Snapshot::<M>::from_ptr(*state)?;
        snap.magic = 0;
        drop(Box::from_raw(snap as *mut Snapshot<M>));
        *state = ptr::null_mut();
        Ok(Status::Ok)
    })
}

pub unsafe fn serialized_fmu_state_size<M: FmuModel>(
    c: fmi2Component,
    _state: fmi2FMUstate,
    _size: *mut usize,
) -> fmi2Status {
    unsupported::<M>(
        c,
        "fmi2SerializedFMUstateSize",
        "canSerializeFMUstate=\"false\"",
    )
}

pub unsafe fn serialize_fmu_state<M: FmuModel>(
    c: fmi2Component,
    _state: fmi2FMUstate,
    _bytes: *mut fmi2Byte,
    _size: usize,
) -> fmi2Status {
    unsupported::<M>(c, "fmi2SerializeFMUstate", "canSerializeFMUstate=\"false\"")
}

pub unsafe fn deserialize_fmu_state<M: FmuModel>(
    c: fmi2Component,
    _bytes: *const fmi2Byte,
    _size: usize,
    _state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsupported::<M>(
        c,
        "fmi2DeSerializeFMUstate",
        "canSerializeFMUstate=\"false\"",
    )
}

pub unsafe fn get_directional_derivative<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    unsupported::<M>(
        c,
        "fmi2GetDirectionalDerivative",
        "providesDirectionalDerivative=\"false\"",
    )
}

pub unsafe fn set_real_input_derivatives<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    unsupported::<M>(
        c,
        "fmi2SetRealInputDerivatives",
        "canInterpolateInputs=\"false\"",
    )
}

pub unsafe fn get_real_output_derivatives<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    unsupported::<M>(
        c,
        "fmi2GetRealOutputDerivatives",
        "maxOutputDerivativeOrder=\"0\"",
    )
}

pub unsafe fn cancel_step<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    unsupported::<M>(
        c,
        "fmi2CancelStep",
        "fmi2DoStep is synchronous, canRunAsynchronuously=\"false\"",
    )
}

/// `fmi2DoStep(t, h)`: t must be the current communication point (the start time, then the end of the
/// previous step, within 1e-6 h and a few ulps of t), h positive, t + h not past a defined stop time.
pub unsafe fn do_step<M: FmuModel>(
    c: fmi2Component,
    current_communication_point: fmi2Real,
    communication_step_size: fmi2Real,
    _no_set_fmu_state_prior_to_current_point: fmi2Boolean,
) -> fmi2Status {
    let (t, h) = (current_communication_point, communication_step_size);
    with::<M>(c, "fmi2DoStep", mask::SC, |inst| {
        if !(h.is_finite() && h > 0.0) {
            return Err(format!(
                "communicationStepSize = {h} must be a positive number"
            ));
        }
        if !t.is_finite() {
            return Err(format!("currentCommunicationPoint = {t} is not finite"));
        }
        let now = inst.core.time;
        let tol = 1e-6 * h + 4.0 * f64::EPSILON * t.abs().max(now.abs());
        if (t - now).abs() > tol {
            return Err(format!(
                "currentCommunicationPoint = {t} does not match the instance's time {now} (the start \
                 time, or the end of the previous step)"
            ));
        }
        if let Some(stop) = inst.core.stop_time {
            if t + h > stop + tol {
                return Err(format!(
                    "the step from {t} to {} goes past stopTime = {stop}",
                    t + h
                ));
            }
        }
        let Instance {
            log,
            resources,
            core,
            ..
        } = inst;
        let ctx = Ctx {
            log,
            resources: resources.as_deref(),
            state: core.state,
        };
        let r = core.model.do_step(t, h, &ctx)?;
        core.time = t + h;
        Ok(match r {
            StepOk::Ok => Status::Ok,
            StepOk::Warning(msg) => {
                log.log(Category::Warning, &format!("fmi2DoStep: {msg}"));
                Status::Warning
            }
        })
    })
}

fn discard(log: &Logger, func: &str, what: &str) -> Result<Status, String> {
    log.log(Category::Discard, &format!("{func}: {what}"));
    Ok(Status::Discard)
}

pub unsafe fn get_status<M: FmuModel>(
    c: fmi2Component,
    _s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    with::<M>(c, "fmi2GetStatus", mask::STATUS, |inst| {
        if value.is_null() {
            return Err("value is NULL".into());
        }
        discard(
            &inst.log,
            "fmi2GetStatus",
            "no asynchronous step is running (fmi2DoStep is synchronous)",
        )
    })
}

pub unsafe fn get_real_status<M: FmuModel>(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    with::<M>(c, "fmi2GetRealStatus", mask::STATUS, |inst| {
        if value.is_null() {
            return Err("value is NULL".into());
        }
        if s == fmi2LastSuccessfulTime {
            *value = inst.core.time;
            return Ok(Status::Ok);
        }
        discard(
            &inst.log,
            "fmi2GetRealStatus",
            "only fmi2LastSuccessfulTime is available",
        )
    })
}

pub unsafe fn get_integer_status<M: FmuModel>(
    c: fmi2Component,
    _s: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    with::<M>(c, "fmi2GetIntegerStatus", mask::STATUS, |inst| {
        if value.is_null() {
            return Err("value is NULL".into());
        }
        discard(
            &inst.log,
            "fmi2GetIntegerStatus",
            "no Integer status is defined",
        )
    })
}

pub unsafe fn get_boolean_status<M: FmuModel>(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    with::<M>(c, "fmi2GetBooleanStatus", mask::STATUS, |inst| {
        if value.is_null() {
            return Err("value is NULL".into());
        }
        if s == fmi2Terminated {
            *value = fmi2False;
            return Ok(Status::Ok);
        }
        discard(
            &inst.log,
            "fmi2GetBooleanStatus",
            "only fmi2Terminated is available",
        )
    })
}

pub unsafe fn get_string_status<M: FmuModel>(
    c: fmi2Component,
    _s: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    with::<M>(c, "fmi2GetStringStatus", mask::STATUS, |inst| {
        if value.is_null() {
            return Err("value is NULL".into());
        }
        discard(
            &inst.log,
            "fmi2GetStringStatus",
            "no asynchronous step is pending",
        )
    })
}
