//! The FMI 2.0 Co-Simulation importer of the tests: [`tspvc_fmi_host`] (one importer for
//! `tspvc-bridge controller --fmu` and the tests), re-exported, with [`Fmu`] and [`Instance`] wrapped so
//! that a look-up by name or a typed get that fails panics with the host's message (what a test wants); the
//! wrappers dereference to the host's types, so every other method is the host's own.

use std::ops::Deref;
use std::path::{Path, PathBuf};

pub use tspvc_fmi_host::{
    file_uri, parse_variables as try_parse_variables, Api, Component, FmuState, HostError,
    LogRecord, Status, Var, Vr, DISCARD, ERROR, FATAL, FUNCTIONS, OK, WARNING,
};

/// The host's FMU type.
pub type HostFmu = tspvc_fmi_host::Fmu;
/// The host's instance type.
pub type HostInstance = tspvc_fmi_host::Instance;

/// A host result a test needs: the value, or a panic with the host's message.
fn must<T>(r: Result<T, HostError>) -> T {
    r.unwrap_or_else(|e| panic!("{e}"))
}

/// The ScalarVariables of a model description; panics on a malformed one.
pub fn parse_variables(xml: &str) -> Vec<Var> {
    try_parse_variables(xml).unwrap_or_else(|e| panic!("{e}"))
}

/// One of the host's values with the panicking methods a test wants added; it dereferences to the host's
/// value for all the others.
pub struct Panicking<T>(pub T);

impl<T> Deref for Panicking<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.0
    }
}

/// An unpacked and loaded FMU (the host's, with panicking look-ups; `instantiate_with`, the call with
/// wrong arguments on purpose, is the host's).
pub type Fmu = Panicking<HostFmu>;

/// One instance (the host's, with panicking typed gets); freed on drop.
pub type Instance = Panicking<HostInstance>;

impl Fmu {
    pub fn load(fmu: &Path) -> Result<Fmu, HostError> {
        HostFmu::load(fmu).map(Panicking)
    }

    pub fn load_unpacked(dir: PathBuf) -> Result<Fmu, HostError> {
        HostFmu::load_unpacked(dir).map(Panicking)
    }

    pub fn var(&self, name: &str) -> &Var {
        must(self.0.var(name))
    }

    pub fn vr(&self, name: &str) -> Vr {
        self.var(name).vr
    }

    /// The VRs of `name[1]` .. `name[n]`.
    pub fn vrs(&self, name: &str, n: usize) -> Vec<Vr> {
        must(self.0.vrs(name, n))
    }

    /// An instance with the FMU's own GUID and resources.
    pub fn instantiate(&self, name: &str, logging_on: bool) -> Instance {
        Panicking(must(self.0.instantiate(name, logging_on)))
    }

    /// An instance set up at t = 0 without a stop time and in initialization mode (no logging).
    pub fn initializing(&self, name: &str) -> Instance {
        let c = self.instantiate(name, false);
        assert_eq!(c.setup(0.0, None), OK, "{name}: setup");
        assert_eq!(c.enter_init(), OK, "{name}: enter initialization mode");
        c
    }
}

impl Instance {
    /// Sets a parameter or input by name, by its type in the model description (value parsed from text).
    pub fn set(&self, name: &str, value: &str) -> Status {
        must(self.0.set(name, value))
    }

    pub fn real(&self, name: &str) -> f64 {
        must(self.0.real(name))
    }

    pub fn reals(&self, name: &str, n: usize) -> Vec<f64> {
        must(self.0.reals(name, n))
    }

    pub fn integer(&self, name: &str) -> i32 {
        must(self.0.integer(name))
    }

    pub fn boolean(&self, name: &str) -> bool {
        must(self.0.boolean(name))
    }
}
