//! Instantiation, the experiment, Initialization Mode, the step, termination, reset and freeing.

use super::{c_str, slice, with};
use crate::error::FmuError;
use crate::fmi2::log::{Category, Logger};
use crate::fmi2::panic::guard;
use crate::fmi2::types::*;
use crate::fmi2::uri::file_uri_to_path;
use crate::fmi2::{mask, Instance, State};
use crate::model::{FmuModel, StepOk};
use crate::xml;
use std::ffi::CStr;
use std::path::PathBuf;
use std::ptr;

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
        // SAFETY: non-null, and by the FMI contract a valid `fmi2CallbackFunctions` during this call; the
        // struct is copied (the FMU keeps the logger and the environment, not the struct).
        let f = unsafe { *functions };
        // SAFETY: the three string arguments are NULL or NUL-terminated strings valid during the call.
        let (name, guid, location) = unsafe {
            (
                c_str(instance_name),
                c_str(fmu_guid),
                c_str(fmu_resource_location),
            )
        };
        let name = name
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let log = Logger::new(
            f.logger,
            f.componentEnvironment,
            &name,
            logging_on != fmi2False,
        );
        let expected = xml::guid::<M>();
        match check_arguments::<M>(&name, fmu_type, guid, &expected, location) {
            Ok(resources) => {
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
            }
            Err(e) => {
                log.log(Category::Error, &format!("fmi2Instantiate: {e}"));
                ptr::null_mut()
            }
        }
    });
    made.unwrap_or(ptr::null_mut())
}

/// The arguments of `fmi2Instantiate` checked; the resources folder of the URI, if one was given.
fn check_arguments<M: FmuModel>(
    name: &str,
    fmu_type: fmi2Type,
    guid: Option<&CStr>,
    expected: &str,
    location: Option<&CStr>,
) -> Result<Option<PathBuf>, FmuError> {
    let model = M::info().model_identifier;
    if name.trim().is_empty() {
        return Err(FmuError::EmptyInstanceName);
    }
    if fmu_type != fmi2CoSimulation {
        return Err(FmuError::NotCoSimulation { model, fmu_type });
    }
    let got = guid
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    if got != expected {
        return Err(FmuError::WrongGuid {
            model,
            got,
            expected: expected.to_owned(),
        });
    }
    match location.map(CStr::to_str) {
        None | Some(Ok("")) => Ok(None),
        Some(Ok(uri)) => file_uri_to_path(uri).map(Some),
        Some(Err(_)) => Err(FmuError::NotUtf8("fmuResourceLocation")),
    }
}

pub unsafe fn free_instance<M: FmuModel>(c: fmi2Component) {
    let _ = guard(|| {
        // SAFETY: the FMI contract: `c` is null or an instance of `instantiate::<M>`.
        if let Some(inst) = unsafe { Instance::<M>::from_ptr(c) } {
            inst.invalidate();
            // SAFETY: `c` is the `Box::into_raw` of `instantiate`, released once: its magic number is
            // cleared above, so a second `fmi2FreeInstance` of it is refused by `from_ptr` (as long as the
            // memory is not reused); `inst` is not used after this.
            drop(unsafe { Box::from_raw(c as *mut Instance<M>) });
        }
    });
}

pub unsafe fn set_debug_logging<M: FmuModel>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n_categories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        let on = logging_on != fmi2False;
        if n_categories == 0 {
            inst.log.set_all(on);
            return Ok(Status::Ok);
        }
        // SAFETY: the FMI contract: `categories` holds `n_categories` strings.
        let names = unsafe { slice(categories, n_categories, "categories")? };
        let mut cats = Vec::with_capacity(names.len());
        for &p in names {
            // SAFETY: each is NULL or a NUL-terminated string valid during the call.
            let name = unsafe { c_str(p) }.ok_or(FmuError::Null("a category name"))?;
            let cat =
                Category::from_name(name.to_bytes()).ok_or_else(|| FmuError::UnknownCategory {
                    name: name.to_string_lossy().into_owned(),
                    known: Category::ALL
                        .map(|c| c.name().to_string_lossy().into_owned())
                        .join(", "),
                })?;
            cats.push(cat);
        }
        for cat in cats {
            inst.log.set(cat, on);
        }
        Ok(Status::Ok)
    };
    // SAFETY: the FMI contract of the caller is `with`'s.
    unsafe { with::<M>(c, "fmi2SetDebugLogging", mask::ALL, body) }
}

pub unsafe fn setup_experiment<M: FmuModel>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    let body = |inst: &mut Instance<M>| {
        if !start_time.is_finite() {
            return Err(FmuError::StartTime(start_time));
        }
        let stop = if stop_time_defined != fmi2False {
            if !(stop_time.is_finite() && stop_time >= start_time) {
                return Err(FmuError::StopTime {
                    start: start_time,
                    stop: stop_time,
                });
            }
            Some(stop_time)
        } else {
            None
        };
        inst.core.start_time = start_time;
        inst.core.time = start_time;
        inst.core.stop_time = stop;
        Ok(Status::Ok)
    };
    // SAFETY: the FMI contract of the caller is `with`'s.
    unsafe { with::<M>(c, "fmi2SetupExperiment", mask::I, body) }
}

pub unsafe fn enter_initialization_mode<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: the FMI contract of the caller is `with`'s.
    unsafe {
        with::<M>(c, "fmi2EnterInitializationMode", mask::I, |inst| {
            inst.core.state = State::InitializationMode;
            inst.core.time = inst.core.start_time;
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn exit_initialization_mode<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: the FMI contract of the caller is `with`'s.
    unsafe {
        with::<M>(c, "fmi2ExitInitializationMode", mask::IM, |inst| {
            let p = inst.parts();
            p.core.model.initialize(&p.ctx)?;
            p.core.state = State::StepComplete;
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn terminate<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: the FMI contract of the caller is `with`'s.
    unsafe {
        with::<M>(c, "fmi2Terminate", mask::SC, |inst| {
            inst.core.state = State::Terminated;
            inst.log
                .event(|| format!("fmi2Terminate at t = {}", inst.core.time));
            Ok(Status::Ok)
        })
    }
}

pub unsafe fn reset<M: FmuModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: the FMI contract of the caller is `with`'s.
    unsafe {
        with::<M>(c, "fmi2Reset", mask::ALL, |inst| {
            inst.reset();
            inst.log
                .event(|| "fmi2Reset: back to Instantiated with the start values".into());
            Ok(Status::Ok)
        })
    }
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
    let body = |inst: &mut Instance<M>| {
        if !(h.is_finite() && h > 0.0) {
            return Err(FmuError::StepSize(h));
        }
        if !t.is_finite() {
            return Err(FmuError::PointNotFinite(t));
        }
        let now = inst.core.time;
        let tol = 1e-6 * h + 4.0 * f64::EPSILON * t.abs().max(now.abs());
        if (t - now).abs() > tol {
            return Err(FmuError::WrongPoint { t, now });
        }
        if let Some(stop) = inst.core.stop_time {
            if t + h > stop + tol {
                return Err(FmuError::PastStop {
                    t,
                    end: t + h,
                    stop,
                });
            }
        }
        let p = inst.parts();
        let r = p.core.model.do_step(t, h, &p.ctx)?;
        p.core.time = t + h;
        Ok(match r {
            StepOk::Ok => Status::Ok,
            StepOk::Warning(msg) => {
                p.ctx
                    .log
                    .log(Category::Warning, &format!("fmi2DoStep: {msg}"));
                Status::Warning
            }
        })
    };
    // SAFETY: the FMI contract of the caller is `with`'s.
    unsafe { with::<M>(c, "fmi2DoStep", mask::SC, body) }
}
