//! The C types and the 34 functions of FMI 2.0 Co-Simulation as the importer calls them, resolved from the
//! FMU's shared object. The types follow `fmi2TypesPlatform.h` and `fmi2FunctionTypes.h` of the standard
//! (the copies the tests compile against are fmpy's, never vendored here).

#![allow(non_snake_case)]

use crate::error::HostError;
use std::ffi::{c_char, c_int, c_uint, c_void};
use std::path::Path;

/// `fmi2Component`: an instance of the FMU, owned by the FMU.
pub type Component = *mut c_void;
/// `fmi2ValueReference`.
pub type Vr = c_uint;
/// `fmi2Status`.
pub type Status = c_int;
/// `fmi2FMUstate`.
pub type FmuState = *mut c_void;

pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;

/// The name of a status, for messages.
pub fn status_name(s: Status) -> &'static str {
    match s {
        0 => "fmi2OK",
        1 => "fmi2Warning",
        2 => "fmi2Discard",
        3 => "fmi2Error",
        4 => "fmi2Fatal",
        5 => "fmi2Pending",
        _ => "an unknown status",
    }
}

/// `fmi2CallbackLogger`: C-variadic, so the importer's is the C function of `logger_shim.c`.
pub(crate) type Logger =
    unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, ...);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub(crate) struct CallbackFunctions {
    pub logger: Option<Logger>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
    pub component_environment: *mut c_void,
}

extern "C" {
    /// The logger of `logger_shim.c`: formats with `vsnprintf` and hands the text to the sink of the
    /// component environment.
    pub(crate) fn tspvc_fmi2_logger(
        env: *mut c_void,
        instance: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    );
}

macro_rules! api {
    ($($name:ident : $ty:ty,)*) => {
        /// The 34 functions of an FMU. Calling one is `unsafe`: the arguments must satisfy the FMI 2.0
        /// contract of that function (a component the FMU returned, pointers valid for the sizes passed).
        #[derive(Clone, Copy)]
        pub struct Api {
            $(pub $name: $ty,)*
        }

        /// The names of the 34 functions, in the order of [`Api`].
        pub const FUNCTIONS: [&str; 34] = [$(stringify!($name),)*];

        impl Api {
            /// Resolves every function from the loaded library; a missing one is an error naming it.
            pub(crate) fn resolve(lib: &libloading::Library, so: &Path) -> Result<Api, HostError> {
                Ok(Api {
                    $($name: {
                        // SAFETY: the symbol of this name in an FMU has the type of the FMI 2.0 function of
                        // the same name; the copied function pointer is used only while `lib` is loaded
                        // (the FMU keeps the library for as long as it keeps the Api).
                        let s: libloading::Symbol<$ty> =
                            unsafe { lib.get(concat!(stringify!($name), "\0").as_bytes()) }.map_err(
                                |source| HostError::Symbol {
                                    path: so.to_path_buf(),
                                    name: stringify!($name),
                                    source,
                                },
                            )?;
                        *s
                    },)*
                })
            }
        }
    };
}

api! {
    fmi2GetTypesPlatform: unsafe extern "C" fn() -> *const c_char,
    fmi2GetVersion: unsafe extern "C" fn() -> *const c_char,
    fmi2SetDebugLogging: unsafe extern "C" fn(Component, c_int, usize, *const *const c_char) -> Status,
    fmi2Instantiate: unsafe extern "C" fn(
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const c_void,
        c_int,
        c_int,
    ) -> Component,
    fmi2FreeInstance: unsafe extern "C" fn(Component),
    fmi2SetupExperiment: unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> Status,
    fmi2EnterInitializationMode: unsafe extern "C" fn(Component) -> Status,
    fmi2ExitInitializationMode: unsafe extern "C" fn(Component) -> Status,
    fmi2Terminate: unsafe extern "C" fn(Component) -> Status,
    fmi2Reset: unsafe extern "C" fn(Component) -> Status,
    fmi2GetReal: unsafe extern "C" fn(Component, *const Vr, usize, *mut f64) -> Status,
    fmi2GetInteger: unsafe extern "C" fn(Component, *const Vr, usize, *mut c_int) -> Status,
    fmi2GetBoolean: unsafe extern "C" fn(Component, *const Vr, usize, *mut c_int) -> Status,
    fmi2GetString: unsafe extern "C" fn(Component, *const Vr, usize, *mut *const c_char) -> Status,
    fmi2SetReal: unsafe extern "C" fn(Component, *const Vr, usize, *const f64) -> Status,
    fmi2SetInteger: unsafe extern "C" fn(Component, *const Vr, usize, *const c_int) -> Status,
    fmi2SetBoolean: unsafe extern "C" fn(Component, *const Vr, usize, *const c_int) -> Status,
    fmi2SetString: unsafe extern "C" fn(Component, *const Vr, usize, *const *const c_char) -> Status,
    fmi2GetFMUstate: unsafe extern "C" fn(Component, *mut FmuState) -> Status,
    fmi2SetFMUstate: unsafe extern "C" fn(Component, FmuState) -> Status,
    fmi2FreeFMUstate: unsafe extern "C" fn(Component, *mut FmuState) -> Status,
    fmi2SerializedFMUstateSize: unsafe extern "C" fn(Component, FmuState, *mut usize) -> Status,
    fmi2SerializeFMUstate: unsafe extern "C" fn(Component, FmuState, *mut c_char, usize) -> Status,
    fmi2DeSerializeFMUstate: unsafe extern "C" fn(Component, *const c_char, usize, *mut FmuState) -> Status,
    fmi2GetDirectionalDerivative: unsafe extern "C" fn(
        Component,
        *const Vr,
        usize,
        *const Vr,
        usize,
        *const f64,
        *mut f64,
    ) -> Status,
    fmi2SetRealInputDerivatives: unsafe extern "C" fn(Component, *const Vr, usize, *const c_int, *const f64) -> Status,
    fmi2GetRealOutputDerivatives: unsafe extern "C" fn(Component, *const Vr, usize, *const c_int, *mut f64) -> Status,
    fmi2DoStep: unsafe extern "C" fn(Component, f64, f64, c_int) -> Status,
    fmi2CancelStep: unsafe extern "C" fn(Component) -> Status,
    fmi2GetStatus: unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status,
    fmi2GetRealStatus: unsafe extern "C" fn(Component, c_int, *mut f64) -> Status,
    fmi2GetIntegerStatus: unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status,
    fmi2GetBooleanStatus: unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status,
    fmi2GetStringStatus: unsafe extern "C" fn(Component, c_int, *mut *const c_char) -> Status,
}
