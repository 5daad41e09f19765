//! A minimal FMI 2.0 Co-Simulation importer, and an FMU as a TS-PVC control law. It knows only the FMI
//! standard: any FMU that follows it loads, whoever built it.
//!
//! - [`Fmu`]: unpacks an `.fmu` (or takes an unpacked folder), reads the variables of its
//!   `modelDescription.xml`, `dlopen`s `binaries/linux64/<modelIdentifier>.so` with `libloading` and resolves
//!   all 34 functions ([`Api`]; a missing one is an error);
//! - [`Instance`]: one instance, driven through the C ABI with checked calls (the FMU's logger is the C
//!   function of `src/logger_shim.c`, which formats the variadic message and hands it to the instance's log);
//! - [`law::FmuLaw`]: an FMU whose variables are named as the `tspvc_controller` FMU's, as a
//!   [`tspvc_controller::law::ControlLaw`] (the bridge's `controller --fmu FILE`).
//!
//! Nothing here panics on a bad FMU or a bad call: every failure is a [`HostError`] naming the file, the
//! variable or the call, with what the FMU logged.

#![deny(unsafe_op_in_unsafe_fn)]
#![allow(non_camel_case_types)]

mod api;
mod archive;
mod description;
mod error;
mod fmu;
mod instance;
pub mod law;

pub use api::{
    status_name, Api, Component, FmuState, Status, Vr, DISCARD, ERROR, FATAL, FUNCTIONS, OK,
    WARNING,
};
pub use archive::file_uri;
pub use description::{parse_variables, DescriptionError, Var};
pub use error::HostError;
pub use fmu::Fmu;
pub use instance::{Instance, LogRecord};
