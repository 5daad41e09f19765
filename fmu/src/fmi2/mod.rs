//! The generic FMI 2.0 Co-Simulation layer: the instance, its state machine, the guard every exported
//! function runs under, and the implementations of the 34 functions ([`api`]) for any [`FmuModel`].
//!
//! # State machine
//!
//! States: Instantiated (I), InitializationMode (IM), stepComplete (SC), Terminated (T), Error (E).
//! stepFailed, stepCanceled and stepInProgress are never entered: `fmi2DoStep` is synchronous and never
//! returns `fmi2Discard`. A call outside its states returns `fmi2Error` with the reason logged. Any
//! `fmi2Error` puts the instance in E, where only what the standard allows is accepted (the getters, for
//! debugging; `fmi2SetDebugLogging`; the FMU-state functions; `fmi2Reset`; `fmi2FreeInstance`).
//!
//! | function | I | IM | SC | T | E | transition |
//! |---|:-:|:-:|:-:|:-:|:-:|---|
//! | `fmi2GetTypesPlatform`, `fmi2GetVersion` | any | any | any | any | any | — (no instance needed) |
//! | `fmi2SetDebugLogging` | ✓ | ✓ | ✓ | ✓ | ✓ | — |
//! | `fmi2SetupExperiment` | ✓ | | | | | — |
//! | `fmi2EnterInitializationMode` | ✓ | | | | | I → IM |
//! | `fmi2ExitInitializationMode` | | ✓ | | | | IM → SC (the model initialises) |
//! | `fmi2SetReal/Integer/Boolean/String` | params, inputs | params, inputs | inputs | | | — |
//! | `fmi2GetReal/Integer/Boolean/String` | | ✓ | ✓ | ✓ | ✓ | — |
//! | `fmi2DoStep` | | | ✓ | | | SC → SC |
//! | `fmi2Terminate` | | | ✓ | | | SC → T |
//! | `fmi2Reset` | ✓ | ✓ | ✓ | ✓ | ✓ | → I (start values) |
//! | `fmi2FreeInstance` | ✓ | ✓ | ✓ | ✓ | ✓ | → freed |
//! | `fmi2Get/Set/FreeFMUstate` | ✓ | ✓ | ✓ | ✓ | ✓ | SetFMUstate → the saved state |
//! | `fmi2GetStatus` family | | | ✓ | ✓ | | — |
//! | unsupported: `fmi2SerializedFMUstateSize`, `fmi2SerializeFMUstate`, `fmi2DeSerializeFMUstate`, `fmi2GetDirectionalDerivative`, `fmi2SetRealInputDerivatives`, `fmi2GetRealOutputDerivatives`, `fmi2CancelStep` | E | E | E | E | E | → E |
//!
//! Setting a variable is further checked per variable: an output or calculated parameter never, a fixed
//! parameter only in I and IM, and a Real only to a finite value.

pub mod api;
pub mod log;
pub mod panic;
pub mod types;
pub mod uri;

#[cfg(test)]
mod tests;

use crate::error::FmuError;
use crate::model::{Ctx, FmuModel};
use crate::variables::{Causality, Type, Variable};
use log::{Category, Logger};
use std::ffi::CString;
use std::path::PathBuf;
use types::*;

/// The state of an instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    Terminated,
    Error,
}

impl State {
    pub const fn bit(self) -> u8 {
        1 << self as u8
    }

    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::StepComplete => "stepComplete",
            State::Terminated => "Terminated",
            State::Error => "Error",
        }
    }

    const ALL: [State; 5] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::Terminated,
        State::Error,
    ];
}

/// Sets of states (bit masks of [`State::bit`]).
pub mod mask {
    use super::State;
    pub const I: u8 = State::Instantiated.bit();
    pub const IM: u8 = State::InitializationMode.bit();
    pub const SC: u8 = State::StepComplete.bit();
    pub const T: u8 = State::Terminated.bit();
    pub const E: u8 = State::Error.bit();
    pub const ALL: u8 = I | IM | SC | T | E;
    pub const SET: u8 = I | IM | SC;
    pub const GET: u8 = IM | SC | T | E;
    pub const STATUS: u8 = SC | T;
}

fn mask_names(m: u8) -> String {
    let v: Vec<&str> = State::ALL
        .iter()
        .filter(|s| m & s.bit() != 0)
        .map(|s| s.name())
        .collect();
    if v.is_empty() {
        "no state".into()
    } else {
        v.join(", ")
    }
}

const INSTANCE_MAGIC: u64 = 0x7473_7076_635f_666d; // "tspvc_fm"
const SNAPSHOT_MAGIC: u64 = 0x7473_7076_635f_736e; // "tspvc_sn"

/// What an FMU state (`fmi2GetFMUstate`) saves: everything but the logger, the resources folder and the
/// string buffers.
#[derive(Clone)]
pub(crate) struct Core<M: FmuModel> {
    pub state: State,
    pub model: M,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// The current communication point: the start time, then the end of the last step.
    pub time: f64,
}

impl<M: FmuModel> Core<M> {
    fn fresh() -> Self {
        Core {
            state: State::Instantiated,
            model: M::new(),
            start_time: 0.0,
            stop_time: None,
            time: 0.0,
        }
    }
}

/// An `fmi2FMUstate`; `repr(C)`, so that the magic number is at the pointer.
#[repr(C)]
pub(crate) struct Snapshot<M: FmuModel> {
    magic: u64,
    core: Core<M>,
}

/// The hot-path view of a table entry: its key, type and the states in which it may be set (built once
/// per instance from the variable table; the full entry is read only to word an error).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Slot<K> {
    pub key: K,
    pub ty: Type,
    pub set_in: u8,
}

impl<K: Copy> Slot<K> {
    fn of(v: &Variable<K>) -> Slot<K> {
        let mut set_in = 0;
        if v.is_settable_before_init() {
            set_in |= mask::I | mask::IM;
        }
        if v.is_settable_in_step() {
            set_in |= mask::SC;
        }
        Slot {
            key: v.key,
            ty: v.ty,
            set_in,
        }
    }
}

/// One instance (`fmi2Component` points to it). No global state: several instances coexist in a process.
/// `repr(C)`, so that the magic number is at the pointer.
#[repr(C)]
pub struct Instance<M: FmuModel> {
    magic: u64,
    pub(crate) log: Logger,
    pub(crate) resources: Option<PathBuf>,
    pub(crate) vars: Vec<Variable<M::Key>>,
    pub(crate) slots: Vec<Slot<M::Key>>,
    pub(crate) core: Core<M>,
    /// The strings of the last `fmi2GetString` (valid until the next call that returns strings).
    pub(crate) strings: Vec<CString>,
}

impl<M: FmuModel> Instance<M> {
    pub(crate) fn new(log: Logger, resources: Option<PathBuf>) -> Self {
        let vars = M::variables();
        Instance {
            magic: INSTANCE_MAGIC,
            log,
            resources,
            slots: vars.iter().map(Slot::of).collect(),
            vars,
            core: Core::fresh(),
            strings: Vec::new(),
        }
    }

    /// The instance behind a component pointer, if it is one of ours: null is caught, and so, usually, is a
    /// freed instance (its magic number is cleared before the memory is released); an arbitrary pointer
    /// cannot be.
    ///
    /// # Safety
    /// `c` is null or was returned by `fmi2Instantiate` of this library for model `M` (the FMI contract of
    /// every function taking an `fmi2Component`), and no other reference to that instance is alive.
    pub(crate) unsafe fn from_ptr<'a>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
        if c.is_null() {
            return None;
        }
        // SAFETY: by the contract, a non-null `c` points to an `Instance<M>` (the `Box::into_raw` of
        // `instantiate`), whose first field is the magic number (`repr(C)`): reading that u64 is valid, and
        // it is read before any reference to the instance is made.
        let magic = unsafe { (c as *const u64).read() };
        if magic != INSTANCE_MAGIC {
            return None;
        }
        // SAFETY: a live instance of ours (a freed one has its magic cleared by `free_instance` before the
        // memory is released), not borrowed elsewhere: the FMI functions of one instance are not called
        // concurrently, and each makes one reference for the duration of the call.
        Some(unsafe { &mut *(c as *mut Instance<M>) })
    }

    /// The instance split into what a model call sees ([`Ctx`]) and the rest, borrowed separately.
    pub(crate) fn parts(&mut self) -> Parts<'_, M> {
        let Instance {
            log,
            resources,
            vars,
            slots,
            core,
            strings,
            ..
        } = self;
        Parts {
            ctx: Ctx {
                log,
                resources: resources.as_deref(),
                state: core.state,
            },
            vars,
            slots,
            core,
            strings,
        }
    }

    pub(crate) fn invalidate(&mut self) {
        self.magic = 0;
    }

    /// Logs an error and enters the Error state.
    pub(crate) fn fail(&mut self, msg: &str) {
        self.core.state = State::Error;
        self.log.log(Category::Error, msg);
    }

    pub(crate) fn reset(&mut self) {
        self.core = Core::fresh();
        self.strings.clear();
    }
}

/// An instance, borrowed field by field: the context of a model call next to the model it is passed to.
pub(crate) struct Parts<'a, M: FmuModel> {
    pub ctx: Ctx<'a>,
    pub vars: &'a [Variable<M::Key>],
    pub slots: &'a [Slot<M::Key>],
    pub core: &'a mut Core<M>,
    pub strings: &'a mut Vec<CString>,
}

/// The variable of a value reference, checked for its type.
pub(crate) fn var<K>(
    vars: &[Variable<K>],
    vr: fmi2ValueReference,
    ty: Type,
) -> Result<&Variable<K>, FmuError> {
    let v = vars.get(vr as usize).ok_or(FmuError::UnknownVr(vr))?;
    if v.ty != ty {
        return Err(FmuError::WrongType {
            vr,
            name: v.name.clone(),
            is: v.ty.xml(),
            wanted: ty.xml(),
        });
    }
    Ok(v)
}

/// Whether the variable may be set in `state`.
pub(crate) fn check_settable<K>(state: State, v: &Variable<K>) -> Result<(), FmuError> {
    let ok = match state {
        State::Instantiated | State::InitializationMode => v.is_settable_before_init(),
        State::StepComplete => v.is_settable_in_step(),
        _ => false,
    };
    if ok {
        return Ok(());
    }
    let name = v.name.clone();
    Err(match v.causality {
        Causality::Output => FmuError::SetOutput(name),
        Causality::CalculatedParameter => FmuError::SetCalculated(name),
        _ => FmuError::SetFixed {
            name,
            state: state.name(),
        },
    })
}

impl<M: FmuModel> Snapshot<M> {
    /// The snapshot behind an FMU-state pointer, if it is one of ours (a freed one usually is caught: its
    /// magic number is cleared before the memory is released).
    ///
    /// # Safety
    /// `s` is null, an `fmi2FMUstate` of `fmi2GetFMUstate` of this model not yet freed, or a pointer to at
    /// least `size_of::<u64>()` readable, aligned bytes (what the importer passes by the FMI contract).
    unsafe fn from_ptr<'a>(s: fmi2FMUstate) -> Result<&'a mut Snapshot<M>, FmuError> {
        if s.is_null() {
            return Err(FmuError::Null("the FMU state"));
        }
        // SAFETY: by the contract, at least the u64 at `s` is readable; for a snapshot of ours it is the
        // magic number (the first field, `repr(C)`), read before any reference is made.
        let magic = unsafe { (s as *const u64).read() };
        if magic != SNAPSHOT_MAGIC {
            return Err(FmuError::NotFmuState);
        }
        // SAFETY: the `Box::into_raw` of a `Snapshot<M>` of `get_fmu_state`, not freed (freeing clears the
        // magic number first), used only during this call.
        Ok(unsafe { &mut *(s as *mut Snapshot<M>) })
    }
}
