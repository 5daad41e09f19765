//! A control law as a node or a host runs it, one tick at a time: the built-in TS-PVC [`Controller`], or
//! anything else that takes a [`Measurement`] and returns a [`Command`] with its diagnostics (an FMU hosted
//! by `tspvc-fmi-host`, for example). The bridge's controller node, its start-up and metrics are written once
//! against this trait.

use crate::controller::{Command, Controller, LoadIdentification, Measurement, Phase};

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
    /// Work that is not a tick, done between two ticks once the command is sent: the built-in controller's
    /// load identification and replanning after the settle phase (a few milliseconds, once). Returns a line
    /// to report when it did something.
    fn between_ticks(&mut self) -> Result<Option<String>, LawError> {
        Ok(None)
    }
    /// Whether [`ControlLaw::between_ticks`] has work to do now (a caller with a deadline hands the
    /// ticks to someone else meanwhile).
    fn work_pending(&self) -> bool {
        false
    }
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
    fn work_pending(&self) -> bool {
        self.identification_pending()
    }
    fn between_ticks(&mut self) -> Result<Option<String>, LawError> {
        if !self.identification_pending() {
            return Ok(None);
        }
        Ok(match self.identify_load() {
            Ok(id) => id.map(|id| id.describe()),
            // The controller keeps the plan it has: report, do not stop.
            Err(e) => Some(LoadIdentification::failed(&e)),
        })
    }
}
