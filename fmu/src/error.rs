//! The one error type of the FMU layer and both models ([`FmuError`]). Each message says what was wrong
//! with which argument, variable, parameter or file; the layer logs it (category `logStatusError`) prefixed
//! with the name of the FMI function that failed, returns `fmi2Error` and puts the instance in its Error
//! state.

use std::path::PathBuf;
use tspvc_controller::config::{ConfigError, UnknownController};
use tspvc_controller::geometry::NotUnitQuaternion;
use tspvc_controller::model::ModelError;
use tspvc_controller::plan::PlanError;
use tspvc_controller::setup::SetupError;
use tspvc_plant_sim::plant::PlantError;

/// A failed call of the FMI layer or of a model.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    // --- The protocol: arguments and states of the FMI functions -------------------------------------------
    /// A function called in a state the state machine does not allow it in.
    #[error("not allowed in state {state} (allowed in: {allowed})")]
    NotAllowed {
        state: &'static str,
        allowed: String,
    },
    /// A function this FMU does not implement, with the capability flag that says so.
    #[error("not supported by this FMU ({0})")]
    NotSupported(&'static str),
    /// A panic of the model, caught before it reached the C ABI.
    #[error("internal error (caught panic: {0})")]
    Panic(String),
    #[error("{what} is NULL with {n} entries")]
    NullArray { what: &'static str, n: usize },
    #[error("{0} is NULL")]
    Null(&'static str),
    #[error("{0} is not valid UTF-8")]
    NotUtf8(&'static str),
    #[error("instanceName must be a non-empty string")]
    EmptyInstanceName,
    #[error("{model} implements FMI 2.0 Co-Simulation only (fmuType = {fmu_type}, fmi2CoSimulation = 1)")]
    NotCoSimulation { model: &'static str, fmu_type: i32 },
    #[error(
        "wrong GUID \"{got}\": this binary of {model} is \"{expected}\" (modelDescription.xml and binary do \
         not belong together)"
    )]
    WrongGuid {
        model: &'static str,
        got: String,
        expected: String,
    },
    #[error("fmuResourceLocation \"{uri}\": {why}")]
    ResourceUri { uri: String, why: String },
    #[error("unknown log category \"{name}\" (the categories are {known})")]
    UnknownCategory { name: String, known: String },
    #[error("startTime = {0} is not finite")]
    StartTime(f64),
    #[error("stopTime = {stop} must be finite and not before startTime = {start}")]
    StopTime { start: f64, stop: f64 },
    #[error("communicationStepSize = {0} must be a positive number")]
    StepSize(f64),
    #[error("currentCommunicationPoint = {0} is not finite")]
    PointNotFinite(f64),
    #[error(
        "currentCommunicationPoint = {t} does not match the instance's time {now} (the start time, or the \
         end of the previous step)"
    )]
    WrongPoint { t: f64, now: f64 },
    #[error("the step from {t} to {end} goes past stopTime = {stop}")]
    PastStop { t: f64, end: f64, stop: f64 },
    #[error("the pointer is not an FMU state of this FMU (or it was freed)")]
    NotFmuState,

    // --- Variables -----------------------------------------------------------------------------------------
    #[error("unknown value reference {0}")]
    UnknownVr(u32),
    #[error("value reference {vr} ({name}) is a {is} variable, not a {wanted} one")]
    WrongType {
        vr: u32,
        name: String,
        is: &'static str,
        wanted: &'static str,
    },
    #[error("{0} is an output and cannot be set")]
    SetOutput(String),
    #[error("{0} is a calculated parameter and cannot be set")]
    SetCalculated(String),
    #[error(
        "{name} is a fixed parameter: it can only be set before fmi2ExitInitializationMode (the instance is \
         in state {state}; fmi2Reset goes back to Instantiated)"
    )]
    SetFixed { name: String, state: &'static str },
    #[error("value reference {0} cannot be set now")]
    NotSettableNow(u32),
    #[error("{0} is not a finite number")]
    NotFinite(f64),
    /// What went wrong with one variable of a get or set: the variable's name (and value reference) first.
    #[error("{name}{}: {source}", vr.map(|r| format!(" (value reference {r})")).unwrap_or_default())]
    Variable {
        name: String,
        vr: Option<u32>,
        source: Box<FmuError>,
    },
    /// A key that the layer's checks never pass to this accessor (a defect of a model's table).
    #[error("{key} is not a {ty} variable")]
    NotOfType { key: String, ty: &'static str },
    #[error("{0} cannot be set")]
    ReadOnly(String),

    // --- The models ----------------------------------------------------------------------------------------
    #[error("the {0} is not initialised")]
    NotInitialised(&'static str),
    #[error("{name} must be in [{min}, {max}], got {got}")]
    OutOfRange {
        name: &'static str,
        min: i64,
        max: i64,
        got: i64,
    },
    #[error("{name} must be one of {choices}, got \"{got}\"")]
    UnknownChoice {
        name: &'static str,
        choices: &'static str,
        got: String,
    },
    #[error("{name} must be positive, got {got}")]
    NotPositive { name: &'static str, got: f64 },
    #[error(
        "communicationStepSize h = {h} s differs from the control interval dt = {dt} s: the controller runs \
         one tick per communication step, so use h = dt (or set the parameter dt)"
    )]
    StepNotDt { h: f64, dt: f64 },
    #[error("t = {t}: the measurement {field} is not finite")]
    Measurement { t: f64, field: &'static str },
    #[error("the plant measured no TCP pose")]
    NoTcp,
    #[error("circle_center or circle_radius was set, but the path of the configuration file is not a circle")]
    NotACircle,
    #[error(
        "\"{0}\" is relative to the FMU's resources folder, but the importer gave no fmuResourceLocation"
    )]
    ConfigRelative(String),
    #[error("cannot read the configuration file {}: {source}", path.display())]
    ConfigUnreadable {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A value of the setup in force that a parameter cannot show (a defect: every parameter has one).
    #[error("the setup in force has no {ty} value at {key}")]
    NoValue { key: &'static str, ty: &'static str },
    #[error("the setup in force cannot be written out: {0}")]
    Describe(#[from] toml::ser::Error),
    #[error(transparent)]
    Setup(#[from] SetupError),
    #[error("planning failed: {0}")]
    Plan(#[from] PlanError),
    /// A model file or a model built from the parameters (with the causes: the I/O error of a file).
    #[error("{}", with_causes(.0))]
    Model(#[from] ModelError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Plant(#[from] PlantError),
    #[error("t = {t}: {source}")]
    PlantStep { t: f64, source: PlantError },
    #[error(transparent)]
    Quaternion(#[from] NotUnitQuaternion),
    #[error(transparent)]
    UnknownController(#[from] UnknownController),
}

impl FmuError {
    /// This error as the failure of variable `name` (value reference `vr` when given).
    pub fn of_variable(self, name: &str, vr: Option<u32>) -> FmuError {
        FmuError::Variable {
            name: name.to_owned(),
            vr,
            source: Box::new(self),
        }
    }

    /// A key passed to an accessor of another type.
    pub fn not_of_type(key: impl std::fmt::Debug, ty: &'static str) -> FmuError {
        FmuError::NotOfType {
            key: format!("{key:?}"),
            ty,
        }
    }

    /// A key passed to a setter that has no such settable variable.
    pub fn read_only(key: impl std::fmt::Debug) -> FmuError {
        FmuError::ReadOnly(format!("{key:?}"))
    }
}

/// An error's message followed by those of its causes (`model file x: cannot read it: No such file`).
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        msg.push_str(&format!(": {c}"));
        cause = c.source();
    }
    msg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_what_was_wrong() {
        let e = FmuError::NotFinite(f64::NAN).of_variable("q[3]", Some(14));
        assert_eq!(
            e.to_string(),
            "q[3] (value reference 14): NaN is not a finite number"
        );
        let e = FmuError::Null("value").of_variable("tau[1]", None);
        assert_eq!(e.to_string(), "tau[1]: value is NULL");
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let e = FmuError::from(ModelError::Io {
            file: "arm.toml".into(),
            source: io,
        });
        assert_eq!(
            e.to_string(),
            "cannot read model file arm.toml: No such file"
        );
        let e = FmuError::from(tspvc_controller::config::Nullspace::from_number(7).unwrap_err());
        assert_eq!(e.to_string(), "unknown controller 7: use 1, 2 or 3");
    }
}
