//! The importer's errors: each names the file, the variable or the call, and what went wrong.

use std::path::PathBuf;

/// A failure of the FMI importer or of a hosted FMU.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    #[error("{}: no such FMU file or folder", path.display())]
    NotFound { path: PathBuf },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {source}", path.display())]
    Zip {
        path: PathBuf,
        #[source]
        source: zip::result::ZipError,
    },
    #[error("unsafe path {name:?} in {}", path.display())]
    UnsafeEntry { path: PathBuf, name: String },
    /// The model description lacks something or cannot be read.
    #[error("{}: {message}", path.display())]
    Description { path: PathBuf, message: String },
    #[error("dlopen {}: {source}", path.display())]
    Dlopen {
        path: PathBuf,
        #[source]
        source: libloading::Error,
    },
    #[error("{}: symbol {name} is missing: {source}", path.display())]
    Symbol {
        path: PathBuf,
        name: &'static str,
        #[source]
        source: libloading::Error,
    },
    #[error("{model} has no variable {name}")]
    NoVariable { model: String, name: String },
    #[error("{model} has {name}[..] but no variable {name}[{index}]")]
    MissingElement {
        model: String,
        name: String,
        index: usize,
    },
    #[error("{name} is {ty}, expected {expected}")]
    WrongType {
        name: String,
        ty: String,
        expected: &'static str,
    },
    #[error("{name}: {value:?} is not {expected}")]
    BadValue {
        name: String,
        value: String,
        expected: &'static str,
    },
    #[error("the {what} contains a NUL character")]
    Nul { what: &'static str },
    #[error("fmi2Instantiate of {model} failed: {reason}")]
    Instantiate { model: String, reason: String },
    /// An FMI call returned fmi2Discard, fmi2Error or fmi2Fatal; `reason` is what the FMU logged.
    #[error("{call} returned {status}: {reason}")]
    Call {
        call: String,
        status: &'static str,
        reason: String,
    },
    /// A value the FMU returned that a control law cannot use.
    #[error("{what} is not finite{at}")]
    NotFinite { what: String, at: String },
    #[error("the FMU takes the measured TCP, but the state has none")]
    NoTcp,
    #[error("the FMU is not instantiated")]
    NotInstantiated,
    /// An error of the hosted FMU `name`, as the control law reports it; once failed, it stays failed.
    #[error("FMU {name}: {source}")]
    Law {
        name: String,
        #[source]
        source: Box<HostError>,
    },
    #[error("FMU {name} failed earlier: {message}")]
    Failed { name: String, message: String },
}

/// Whitespace (newlines of a logged message included) folded to single spaces.
pub(crate) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
