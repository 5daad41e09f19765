//! What a model provides to the generic layer: its description, its variable table, variable access by key,
//! initialisation and the step. Everything about the FMI protocol (states, checks, value references, strings,
//! logging, panics) is the layer's; a model is only its data and maths, as in the Reference FMUs' `model.c`.

use crate::error::FmuError;
use crate::fmi2::log::Logger;
use crate::fmi2::State;
use crate::variables::Variable;
use std::path::Path;

/// The fixed facts of a model, written to `modelDescription.xml`.
#[derive(Clone, Copy, Debug)]
pub struct ModelInfo {
    /// `modelIdentifier`, also the `modelName` and the shared object's file name
    /// (`binaries/linux64/<id>.so`).
    pub model_identifier: &'static str,
    pub description: &'static str,
    /// `canHandleVariableCommunicationStepSize`.
    pub variable_step: bool,
    /// `<DefaultExperiment startTime="0" stopTime stepSize>`.
    pub default_stop: f64,
    pub default_step: f64,
}

/// What a model sees of its instance during a call.
pub struct Ctx<'a> {
    pub log: &'a Logger,
    /// The unpacked FMU's `resources/` folder, when the importer gave a `file:` URI.
    pub resources: Option<&'a Path>,
    /// The instance's state when the call was made.
    pub state: State,
}

/// A step that succeeded, possibly with a warning (logged by the layer).
#[derive(Clone, Debug, PartialEq)]
pub enum StepOk {
    Ok,
    Warning(String),
}

/// A model on the generic layer. Errors are [`FmuError`]s: the layer logs them (category `logStatusError`,
/// prefixed with the function name), returns `fmi2Error` and puts the instance in its Error state.
///
/// Keys passed to the accessors come from the model's own table and have been checked by the layer for
/// type, causality and the state (a Real accessor only ever gets keys of Real variables, a setter only keys
/// that may be set now, and Real values are finite), so an accessor may treat any other key as unreachable.
pub trait FmuModel: Clone + 'static {
    type Key: Copy + std::fmt::Debug + 'static;

    fn info() -> ModelInfo;

    /// The variable table; value reference = position.
    fn variables() -> Vec<Variable<Self::Key>>;

    /// A model with every parameter and input at its start value (at `fmi2Instantiate` and `fmi2Reset`).
    fn new() -> Self;

    fn get_real(&mut self, key: Self::Key, ctx: &Ctx) -> Result<f64, FmuError>;
    fn set_real(&mut self, key: Self::Key, value: f64, ctx: &Ctx) -> Result<(), FmuError>;

    fn get_integer(&mut self, key: Self::Key, _ctx: &Ctx) -> Result<i32, FmuError> {
        Err(FmuError::not_of_type(key, "Integer"))
    }
    fn set_integer(&mut self, key: Self::Key, _value: i32, _ctx: &Ctx) -> Result<(), FmuError> {
        Err(FmuError::not_of_type(key, "Integer"))
    }
    fn get_boolean(&mut self, key: Self::Key, _ctx: &Ctx) -> Result<bool, FmuError> {
        Err(FmuError::not_of_type(key, "Boolean"))
    }
    fn set_boolean(&mut self, key: Self::Key, _value: bool, _ctx: &Ctx) -> Result<(), FmuError> {
        Err(FmuError::not_of_type(key, "Boolean"))
    }
    fn get_string(&mut self, key: Self::Key, _ctx: &Ctx) -> Result<String, FmuError> {
        Err(FmuError::not_of_type(key, "String"))
    }
    fn set_string(&mut self, key: Self::Key, _value: &str, _ctx: &Ctx) -> Result<(), FmuError> {
        Err(FmuError::not_of_type(key, "String"))
    }

    /// `fmi2ExitInitializationMode`: build whatever the parameters describe.
    fn initialize(&mut self, ctx: &Ctx) -> Result<(), FmuError>;

    /// `fmi2DoStep(t, h)`, after the layer checked t against the previous step and the stop time and h > 0.
    fn do_step(&mut self, t: f64, h: f64, ctx: &Ctx) -> Result<StepOk, FmuError>;
}
