//! A control law as a node or a host runs it, one tick at a time: the built-in TS-PVC [`Controller`], or
//! anything else that takes a [`Measurement`] and returns a [`Command`] with its diagnostics (an FMU hosted
//! by `tspvc-fmi-host`, for example). The bridge's controller node, its start-up and metrics are written once
//! against this trait.

use crate::controller::{Command, Controller, Measurement, Phase};

/// Why a law could not compute a tick (an FMU that failed, with its reason); the caller stops commanding.
pub type LawError = Box<dyn std::error::Error + Send + Sync>;

/// One control law on a path.
pub trait ControlLaw {
    /// One tick.
    fn step(&mut self, m: &Measurement) -> Result<Command, LawError>;
    /// The phase after the last tick.
    fn phase(&self) -> Phase;
    /// The traversal time from the clock start to s = 1, once reached.
    fn t_end(&self) -> Option<f64>;
    /// Ticks so far with s̈_min > s̈_max.
    fn infeasible_ticks(&self) -> u64;
}

impl ControlLaw for Controller {
    fn step(&mut self, m: &Measurement) -> Result<Command, LawError> {
        Ok(Controller::step(self, m))
    }
    fn phase(&self) -> Phase {
        self.state().phase
    }
    fn t_end(&self) -> Option<f64> {
        self.state().t_end
    }
    fn infeasible_ticks(&self) -> u64 {
        self.state().infeasible_ticks
    }
}
