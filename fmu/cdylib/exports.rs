//! The 34 functions of FMI 2.0 Co-Simulation (25 common, 9 CS) under their plain names, written once and
//! included by each FMU's cdylib crate for its `Model`. Each forwards to the generic implementation in
//! `tspvc_fmu::fmi2::api`, which guards it (null checks, `catch_unwind`, the state machine).
//!
//! The signatures use the FMI type names so that the header cbindgen writes from this file uses the official
//! typedefs; the tests compile that header against `fmi2Functions.h`.
//!
//! # Safety
//! The contract of each function is the FMI 2.0 standard's.

#![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
#![deny(unsafe_op_in_unsafe_fn, clippy::undocumented_unsafe_blocks)]

use crate::Model;
use tspvc_fmu::fmi2::api;
use tspvc_fmu::fmi2::types::*;

// --- Common functions --------------------------------------------------------------------------------------

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const fmi2Char {
    api::get_types_platform()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const fmi2Char {
    api::get_version()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::set_debug_logging::<Model>(c, loggingOn, nCategories, categories) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    tspvc_fmu::fmi2::panic::install_quiet_hook();
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe {
        api::instantiate::<Model>(
            instanceName,
            fmuType,
            fmuGUID,
            fmuResourceLocation,
            functions,
            visible,
            loggingOn,
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::free_instance::<Model>(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe {
        api::setup_experiment::<Model>(
            c,
            toleranceDefined,
            tolerance,
            startTime,
            stopTimeDefined,
            stopTime,
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::enter_initialization_mode::<Model>(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::exit_initialization_mode::<Model>(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::terminate::<Model>(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::reset::<Model>(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_real::<Model>(c, vr, nvr, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_integer::<Model>(c, vr, nvr, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_boolean::<Model>(c, vr, nvr, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_string::<Model>(c, vr, nvr, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::set_real::<Model>(c, vr, nvr, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::set_integer::<Model>(c, vr, nvr, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::set_boolean::<Model>(c, vr, nvr, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::set_string::<Model>(c, vr, nvr, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_fmu_state::<Model>(c, FMUstate) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::set_fmu_state::<Model>(c, FMUstate) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::free_fmu_state::<Model>(c, FMUstate) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::serialized_fmu_state_size::<Model>(c, FMUstate, size) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::serialize_fmu_state::<Model>(c, FMUstate, serializedState, size) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::deserialize_fmu_state::<Model>(c, serializedState, size, FMUstate) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    let _ = (
        vUnknown_ref,
        nUnknown,
        vKnown_ref,
        nKnown,
        dvKnown,
        dvUnknown,
    );
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_directional_derivative::<Model>(c) }
}

// --- Co-Simulation functions ---------------------------------------------------------------------------------

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    let _ = (vr, nvr, order, value);
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::set_real_input_derivatives::<Model>(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    let _ = (vr, nvr, order, value);
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_real_output_derivatives::<Model>(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe {
        api::do_step::<Model>(
            c,
            currentCommunicationPoint,
            communicationStepSize,
            noSetFMUStatePriorToCurrentPoint,
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::cancel_step::<Model>(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_status::<Model>(c, s, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_real_status::<Model>(c, s, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_integer_status::<Model>(c, s, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_boolean_status::<Model>(c, s, value) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: the caller (the FMI importer) keeps the FMI 2.0 contract of this function, which is
    // the contract of the `api` function it forwards to.
    unsafe { api::get_string_status::<Model>(c, s, value) }
}
