//! The FMI 2.0 Co-Simulation importer of the tests: the bridge's [`tspvc_bridge::fmu_host`] (one host for
//! `tspvc-bridge controller --fmu` and the tests), re-exported, with [`Fmu`] and [`Instance`] wrapped so
//! that a look-up by name or a typed get that fails panics with the host's message (what a test wants); the
//! wrappers dereference to the host's types, so every other method and field is the host's own.

use std::ffi::c_int;
use std::ops::Deref;
use std::path::{Path, PathBuf};

pub use tspvc_bridge::fmu_host::{
    file_uri, parse_variables as try_parse_variables, Api, Component, FmuState, LogRecord, LogSink,
    Status, Var, Vr, DISCARD, ERROR, FATAL, FUNCTIONS, OK, WARNING,
};

/// The host's FMU type.
pub type HostFmu = tspvc_bridge::fmu_host::Fmu;
/// The host's instance type.
pub type HostInstance<'a> = tspvc_bridge::fmu_host::Instance<'a>;

/// The ScalarVariables of a model description; panics on a malformed one.
pub fn parse_variables(xml: &str) -> Vec<Var> {
    try_parse_variables(xml).unwrap_or_else(|e| panic!("{e}"))
}

/// An unpacked and loaded FMU (the host's, with panicking look-ups).
pub struct Fmu(pub HostFmu);

impl Deref for Fmu {
    type Target = HostFmu;
    fn deref(&self) -> &HostFmu {
        &self.0
    }
}

impl Fmu {
    pub fn load(fmu: &Path) -> Result<Fmu, String> {
        HostFmu::load(fmu).map(Fmu)
    }

    pub fn load_unpacked(dir: PathBuf) -> Result<Fmu, String> {
        HostFmu::load_unpacked(dir).map(Fmu)
    }

    pub fn var(&self, name: &str) -> &Var {
        self.0.var(name).unwrap_or_else(|e| panic!("{e}"))
    }

    pub fn vr(&self, name: &str) -> Vr {
        self.var(name).vr
    }

    /// The VRs of `name[1]` .. `name[n]`.
    pub fn vrs(&self, name: &str, n: usize) -> Vec<Vr> {
        self.0.vrs(name, n).unwrap_or_else(|e| panic!("{e}"))
    }

    /// An instance with the FMU's own GUID and resources.
    pub fn instantiate(&self, name: &str, logging_on: bool) -> Instance<'_> {
        let guid = self.guid.clone();
        let uri = self.resource_uri();
        self.instantiate_with(name, 1, &guid, Some(&uri), logging_on)
            .unwrap_or_else(|logs| panic!("fmi2Instantiate failed: {logs:?}"))
    }

    /// `fmi2Instantiate` with the given arguments; Err holds the messages logged when it returned NULL.
    pub fn instantiate_with(
        &self,
        name: &str,
        fmu_type: c_int,
        guid: &str,
        resource_uri: Option<&str>,
        logging_on: bool,
    ) -> Result<Instance<'_>, Vec<LogRecord>> {
        self.0
            .instantiate_with(name, fmu_type, guid, resource_uri, logging_on)
            .map(Instance)
    }
}

/// One instance (the host's, with panicking typed gets); freed on drop.
pub struct Instance<'a>(pub HostInstance<'a>);

impl<'a> Deref for Instance<'a> {
    type Target = HostInstance<'a>;
    fn deref(&self) -> &HostInstance<'a> {
        &self.0
    }
}

impl Instance<'_> {
    /// Sets a parameter or input by name, by its type in the model description (value parsed from text).
    pub fn set(&self, name: &str, value: &str) -> Status {
        self.0.set(name, value).unwrap_or_else(|e| panic!("{e}"))
    }

    pub fn real(&self, name: &str) -> f64 {
        let (s, v) = self.get_real(&[self.fmu.vr(name).unwrap_or_else(|e| panic!("{e}"))]);
        assert_eq!(s, OK, "fmi2GetReal({name}): {:?}", self.last_error());
        v[0]
    }

    pub fn reals(&self, name: &str, n: usize) -> Vec<f64> {
        let (s, v) = self.get_real(&self.fmu.vrs(name, n).unwrap_or_else(|e| panic!("{e}")));
        assert_eq!(s, OK, "fmi2GetReal({name}): {:?}", self.last_error());
        v
    }

    pub fn integer(&self, name: &str) -> i32 {
        let (s, v) = self.get_integer(&[self.fmu.vr(name).unwrap_or_else(|e| panic!("{e}"))]);
        assert_eq!(s, OK, "fmi2GetInteger({name}): {:?}", self.last_error());
        v[0]
    }

    pub fn boolean(&self, name: &str) -> bool {
        let (s, v) = self.get_boolean(&[self.fmu.vr(name).unwrap_or_else(|e| panic!("{e}"))]);
        assert_eq!(s, OK, "fmi2GetBoolean({name}): {:?}", self.last_error());
        v[0]
    }
}
