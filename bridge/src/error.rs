//! Why a node could not run. [`NodeError::exit_code`] is the process's exit code (`tspvc-bridge`'s
//! `main` uses it): 2 for a bad argument or setup, 1 for a failure while running. A run that stops on a
//! fault of the other side (stale state, a controller that finished) is not an error: it is the report's
//! `aborted` reason (`nodes::controller::Abort`), with its own exit code.

use tspvc_controller::approach::ApproachError;
use tspvc_controller::plan::PlanError;
use tspvc_controller::setup::{SetupError, UsageError};
use tspvc_fmi_host::HostError;
use tspvc_plant_sim::plant::PlantError;
use tspvc_record::RecorderError;

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// A bad command-line argument; the message names it.
    #[error(transparent)]
    Argument(#[from] UsageError),
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// `controller --fmu FILE` that does not load.
    #[error("--fmu {}", fmu_text(.path, .source))]
    Fmu {
        path: String,
        #[source]
        source: HostError,
    },
    #[error("planning the path: {0}")]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Approach(#[from] ApproachError),
    #[error(transparent)]
    Plant(#[from] PlantError),
    #[error(transparent)]
    Record(#[from] RecorderError),
    /// A zenoh call that failed (opening the session, declaring, publishing).
    #[error("{what}: {source}")]
    Zenoh {
        what: String,
        #[source]
        source: zenoh::Error,
    },
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{what}: {source}")]
    Json {
        what: String,
        #[source]
        source: serde_json::Error,
    },
    /// A certificate that could not be made (`certs`).
    #[error("{what}: {source}")]
    Certificate {
        what: String,
        #[source]
        source: rcgen::Error,
    },
    /// The benchmark could not run or read one of its children.
    #[error("bench: {0}")]
    Bench(String),
    /// The plant's safety stop (`--safety-stop`): a joint passed its velocity or position limit and the
    /// robot stopped, as the Panda's reflex does; the session ends.
    #[error("safety stop: {0}")]
    SafetyStop(String),
    /// A thread of the node ended unexpectedly (a defect).
    #[error("internal error: {0}")]
    Internal(String),
}

impl NodeError {
    /// A bad argument; `msg` names it.
    pub fn argument(msg: impl Into<String>) -> NodeError {
        NodeError::Argument(UsageError(msg.into()))
    }

    /// 2: a bad argument or setup (nothing ran); 1: a failure while running.
    pub fn exit_code(&self) -> u8 {
        match self {
            NodeError::Argument(_) | NodeError::Setup(_) | NodeError::Fmu { .. } => 2,
            _ => 1,
        }
    }

    /// A zenoh failure of `what`.
    pub fn zenoh(what: impl Into<String>) -> impl FnOnce(zenoh::Error) -> NodeError {
        let what = what.into();
        move |source| NodeError::Zenoh { what, source }
    }

    /// An I/O failure of `what`.
    pub fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> NodeError {
        let what = what.into();
        move |source| NodeError::Io { what, source }
    }
}

/// The FMU's error, prefixed with its path unless it names it already.
fn fmu_text(path: &str, source: &HostError) -> String {
    let e = source.to_string();
    if e.starts_with(path) {
        e
    } else {
        format!("{path}: {e}")
    }
}
