//! A minimal FMI 2.0 Co-Simulation importer (the host of `controller --fmu FILE`, and of the FMU tests in
//! `tests/`): unpacks an `.fmu` (or takes an unpacked folder), reads the variables of its
//! `modelDescription.xml`, `dlopen`s `binaries/linux64/<modelIdentifier>.so` with `libloading`, resolves all
//! 34 functions (a missing one is an error) and drives instances through the C ABI. Independent of the FMU
//! crate: it knows only the standard.
//!
//! Nothing here panics on a bad FMU or a bad call: loading, look-ups by name and typed gets return `Result`
//! with a message naming the file, variable or call; the thin wrappers of the FMI functions return the FMI
//! status (a length mismatch of the arguments is fmi2Error without calling the FMU).
//!
//! The logger is the C function of `src/fmi2_logger_shim.c` (C-variadic, formats with vsnprintf) whose
//! component environment is the instance's [`LogSink`]; every message is kept with its status and
//! category.

#![allow(non_snake_case, non_camel_case_types)]

use std::collections::HashMap;
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::ptr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

pub type Component = *mut c_void;
pub type Vr = c_uint;
pub type Status = c_int;
pub type FmuState = *mut c_void;

pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;

type Logger =
    unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, ...);

#[repr(C)]
struct CallbackFunctions {
    logger: Option<Logger>,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
    component_environment: *mut c_void,
}

extern "C" {
    fn tspvc_fmi2_logger(
        env: *mut c_void,
        instance: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    );
}

/// The 34 functions.
#[derive(Clone, Copy)]
pub struct Api {
    pub fmi2GetTypesPlatform: unsafe extern "C" fn() -> *const c_char,
    pub fmi2GetVersion: unsafe extern "C" fn() -> *const c_char,
    pub fmi2SetDebugLogging:
        unsafe extern "C" fn(Component, c_int, usize, *const *const c_char) -> Status,
    pub fmi2Instantiate: unsafe extern "C" fn(
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const c_void,
        c_int,
        c_int,
    ) -> Component,
    pub fmi2FreeInstance: unsafe extern "C" fn(Component),
    pub fmi2SetupExperiment: unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> Status,
    pub fmi2EnterInitializationMode: unsafe extern "C" fn(Component) -> Status,
    pub fmi2ExitInitializationMode: unsafe extern "C" fn(Component) -> Status,
    pub fmi2Terminate: unsafe extern "C" fn(Component) -> Status,
    pub fmi2Reset: unsafe extern "C" fn(Component) -> Status,
    pub fmi2GetReal: unsafe extern "C" fn(Component, *const Vr, usize, *mut f64) -> Status,
    pub fmi2GetInteger: unsafe extern "C" fn(Component, *const Vr, usize, *mut c_int) -> Status,
    pub fmi2GetBoolean: unsafe extern "C" fn(Component, *const Vr, usize, *mut c_int) -> Status,
    pub fmi2GetString:
        unsafe extern "C" fn(Component, *const Vr, usize, *mut *const c_char) -> Status,
    pub fmi2SetReal: unsafe extern "C" fn(Component, *const Vr, usize, *const f64) -> Status,
    pub fmi2SetInteger: unsafe extern "C" fn(Component, *const Vr, usize, *const c_int) -> Status,
    pub fmi2SetBoolean: unsafe extern "C" fn(Component, *const Vr, usize, *const c_int) -> Status,
    pub fmi2SetString:
        unsafe extern "C" fn(Component, *const Vr, usize, *const *const c_char) -> Status,
    pub fmi2GetFMUstate: unsafe extern "C" fn(Component, *mut FmuState) -> Status,
    pub fmi2SetFMUstate: unsafe extern "C" fn(Component, FmuState) -> Status,
    pub fmi2FreeFMUstate: unsafe extern "C" fn(Component, *mut FmuState) -> Status,
    pub fmi2SerializedFMUstateSize: unsafe extern "C" fn(Component, FmuState, *mut usize) -> Status,
    pub fmi2SerializeFMUstate:
        unsafe extern "C" fn(Component, FmuState, *mut c_char, usize) -> Status,
    pub fmi2DeSerializeFMUstate:
        unsafe extern "C" fn(Component, *const c_char, usize, *mut FmuState) -> Status,
    pub fmi2GetDirectionalDerivative: unsafe extern "C" fn(
        Component,
        *const Vr,
        usize,
        *const Vr,
        usize,
        *const f64,
        *mut f64,
    ) -> Status,
    pub fmi2SetRealInputDerivatives:
        unsafe extern "C" fn(Component, *const Vr, usize, *const c_int, *const f64) -> Status,
    pub fmi2GetRealOutputDerivatives:
        unsafe extern "C" fn(Component, *const Vr, usize, *const c_int, *mut f64) -> Status,
    pub fmi2DoStep: unsafe extern "C" fn(Component, f64, f64, c_int) -> Status,
    pub fmi2CancelStep: unsafe extern "C" fn(Component) -> Status,
    pub fmi2GetStatus: unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status,
    pub fmi2GetRealStatus: unsafe extern "C" fn(Component, c_int, *mut f64) -> Status,
    pub fmi2GetIntegerStatus: unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status,
    pub fmi2GetBooleanStatus: unsafe extern "C" fn(Component, c_int, *mut c_int) -> Status,
    pub fmi2GetStringStatus: unsafe extern "C" fn(Component, c_int, *mut *const c_char) -> Status,
}

/// The names of the 34 functions, in the order of [`Api`].
pub const FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// A variable of the model description.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    pub name: String,
    pub vr: Vr,
    /// Real, Integer, Boolean or String.
    pub ty: String,
    pub causality: String,
    pub variability: String,
    pub start: Option<String>,
}

/// An unpacked and loaded FMU.
pub struct Fmu {
    pub dir: PathBuf,
    pub model_description: String,
    pub guid: String,
    pub model_identifier: String,
    pub vars: Vec<Var>,
    by_name: HashMap<String, usize>,
    pub api: Api,
    /// The folder is a temporary unpacking of ours, removed on drop (never a folder the caller gave).
    unpacked: bool,
    _lib: libloading::Library,
}

static UNPACKED: AtomicUsize = AtomicUsize::new(0);

/// Reads `name="value"` attributes of the element text `tag` (a start tag without `<` and `>`).
fn attrs(tag: &str) -> HashMap<String, String> {
    let mut out = HashMap::new();
    let mut rest = tag;
    while let Some(eq) = rest.find("=\"") {
        let name = rest[..eq]
            .rsplit(|c: char| c.is_whitespace())
            .next()
            .unwrap_or("")
            .to_string();
        let after = &rest[eq + 2..];
        let Some(end) = after.find('"') else { break };
        let value = after[..end]
            .replace("&quot;", "\"")
            .replace("&apos;", "'")
            .replace("&lt;", "<")
            .replace("&gt;", ">")
            .replace("&amp;", "&");
        out.insert(name, value);
        rest = &after[end + 1..];
    }
    out
}

/// The ScalarVariables of a model description (name, VR, type, causality, variability, start).
pub fn parse_variables(xml: &str) -> Result<Vec<Var>, String> {
    let mut vars = Vec::new();
    let mut rest = xml;
    while let Some(i) = rest.find("<ScalarVariable") {
        let k = vars.len() + 1;
        rest = &rest[i + "<ScalarVariable".len()..];
        let end = rest
            .find('>')
            .ok_or_else(|| format!("ScalarVariable {k}: the start tag does not end"))?;
        let a = attrs(&rest[..end]);
        rest = &rest[end + 1..];
        let ty_start = rest
            .find('<')
            .ok_or_else(|| format!("ScalarVariable {k}: no type element follows"))?;
        let ty_end = rest[ty_start..]
            .find("/>")
            .ok_or_else(|| format!("ScalarVariable {k}: the type element is not empty"))?
            + ty_start;
        let ty_tag = &rest[ty_start + 1..ty_end];
        let ty = ty_tag.split_whitespace().next().unwrap_or("").to_string();
        let ta = attrs(ty_tag);
        let name = a
            .get("name")
            .cloned()
            .ok_or_else(|| format!("ScalarVariable {k} has no name"))?;
        let vr = a
            .get("valueReference")
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| {
                format!("ScalarVariable {name}: valueReference is missing or not a number")
            })?;
        vars.push(Var {
            name,
            vr,
            ty,
            causality: a
                .get("causality")
                .cloned()
                .unwrap_or_else(|| "local".into()),
            variability: a
                .get("variability")
                .cloned()
                .unwrap_or_else(|| "continuous".into()),
            start: ta.get("start").cloned(),
        });
    }
    Ok(vars)
}

fn attr_of(xml: &str, element: &str, name: &str) -> Result<String, String> {
    let i = xml
        .find(&format!("<{element}"))
        .ok_or_else(|| format!("no <{element}> in the model description"))?;
    let end = xml[i..]
        .find('>')
        .ok_or_else(|| format!("the <{element}> tag does not end"))?
        + i;
    attrs(&xml[i + element.len() + 1..end])
        .remove(name)
        .ok_or_else(|| format!("<{element}> has no {name}"))
}

/// Percent-encodes a path into a `file:///` URI (what `pathlib.Path.as_uri()` does).
pub fn file_uri(p: &Path) -> String {
    let mut s = String::from("file://");
    for &b in p.to_string_lossy().as_bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    s
}

fn unzip(fmu: &Path, dir: &Path) -> Result<(), String> {
    let f = std::fs::File::open(fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut z = zip::ZipArchive::new(f).map_err(|e| format!("{}: {e}", fmu.display()))?;
    for i in 0..z.len() {
        let mut entry = z
            .by_index(i)
            .map_err(|e| format!("{}: {e}", fmu.display()))?;
        let Some(rel) = entry.enclosed_name() else {
            return Err(format!(
                "unsafe path {:?} in {}",
                entry.name(),
                fmu.display()
            ));
        };
        let out = dir.join(rel);
        if entry.is_dir() {
            std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
            continue;
        }
        if let Some(p) = out.parent() {
            std::fs::create_dir_all(p).map_err(|e| e.to_string())?;
        }
        let mut o = std::fs::File::create(&out).map_err(|e| e.to_string())?;
        std::io::copy(&mut entry, &mut o).map_err(|e| e.to_string())?;
    }
    Ok(())
}

impl Fmu {
    /// Loads an `.fmu` file (unpacked into a temporary folder) or an unpacked FMU folder.
    pub fn open(path: &Path) -> Result<Fmu, String> {
        if path.is_dir() {
            Self::load_unpacked(path.to_path_buf())
        } else if path.is_file() {
            Self::load(path)
        } else {
            Err(format!("{}: no such FMU file or folder", path.display()))
        }
    }

    /// Unpacks `fmu` into a fresh folder under the system's temporary folder and loads it; every one of the
    /// 34 functions must resolve.
    pub fn load(fmu: &Path) -> Result<Fmu, String> {
        let n = UNPACKED.fetch_add(1, Ordering::SeqCst);
        let dir = std::env::temp_dir().join(format!(
            "tspvc-fmu-host-{}-{n}-{}",
            std::process::id(),
            fmu.file_stem().unwrap_or_default().to_string_lossy()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let r = unzip(fmu, &dir).and_then(|()| Self::load_unpacked(dir.clone()));
        match r {
            Ok(mut f) => {
                f.unpacked = true;
                Ok(f)
            }
            Err(e) => {
                let _ = std::fs::remove_dir_all(&dir);
                Err(e)
            }
        }
    }

    /// Loads an unpacked FMU folder (left in place on drop).
    pub fn load_unpacked(dir: PathBuf) -> Result<Fmu, String> {
        let md_path = dir.join("modelDescription.xml");
        let md =
            std::fs::read_to_string(&md_path).map_err(|e| format!("{}: {e}", md_path.display()))?;
        let bad = |e: String| format!("{}: {e}", md_path.display());
        let guid = attr_of(&md, "fmiModelDescription", "guid").map_err(bad)?;
        let model_identifier = attr_of(&md, "CoSimulation", "modelIdentifier").map_err(bad)?;
        let so = dir
            .join("binaries/linux64")
            .join(format!("{model_identifier}.so"));
        // SAFETY: loading the FMU's shared object runs no initialisers of ours beyond Rust's runtime.
        let lib = unsafe { libloading::Library::new(&so) }
            .map_err(|e| format!("dlopen {}: {e}", so.display()))?;
        macro_rules! sym {
            ($name:ident) => {{
                // SAFETY: the symbol has the type of the FMI 2.0 function of that name.
                let s: libloading::Symbol<_> =
                    unsafe { lib.get(concat!(stringify!($name), "\0").as_bytes()) }.map_err(
                        |e| {
                            format!(
                                "{}: symbol {} is missing: {e}",
                                so.display(),
                                stringify!($name)
                            )
                        },
                    )?;
                *s
            }};
        }
        let api = Api {
            fmi2GetTypesPlatform: sym!(fmi2GetTypesPlatform),
            fmi2GetVersion: sym!(fmi2GetVersion),
            fmi2SetDebugLogging: sym!(fmi2SetDebugLogging),
            fmi2Instantiate: sym!(fmi2Instantiate),
            fmi2FreeInstance: sym!(fmi2FreeInstance),
            fmi2SetupExperiment: sym!(fmi2SetupExperiment),
            fmi2EnterInitializationMode: sym!(fmi2EnterInitializationMode),
            fmi2ExitInitializationMode: sym!(fmi2ExitInitializationMode),
            fmi2Terminate: sym!(fmi2Terminate),
            fmi2Reset: sym!(fmi2Reset),
            fmi2GetReal: sym!(fmi2GetReal),
            fmi2GetInteger: sym!(fmi2GetInteger),
            fmi2GetBoolean: sym!(fmi2GetBoolean),
            fmi2GetString: sym!(fmi2GetString),
            fmi2SetReal: sym!(fmi2SetReal),
            fmi2SetInteger: sym!(fmi2SetInteger),
            fmi2SetBoolean: sym!(fmi2SetBoolean),
            fmi2SetString: sym!(fmi2SetString),
            fmi2GetFMUstate: sym!(fmi2GetFMUstate),
            fmi2SetFMUstate: sym!(fmi2SetFMUstate),
            fmi2FreeFMUstate: sym!(fmi2FreeFMUstate),
            fmi2SerializedFMUstateSize: sym!(fmi2SerializedFMUstateSize),
            fmi2SerializeFMUstate: sym!(fmi2SerializeFMUstate),
            fmi2DeSerializeFMUstate: sym!(fmi2DeSerializeFMUstate),
            fmi2GetDirectionalDerivative: sym!(fmi2GetDirectionalDerivative),
            fmi2SetRealInputDerivatives: sym!(fmi2SetRealInputDerivatives),
            fmi2GetRealOutputDerivatives: sym!(fmi2GetRealOutputDerivatives),
            fmi2DoStep: sym!(fmi2DoStep),
            fmi2CancelStep: sym!(fmi2CancelStep),
            fmi2GetStatus: sym!(fmi2GetStatus),
            fmi2GetRealStatus: sym!(fmi2GetRealStatus),
            fmi2GetIntegerStatus: sym!(fmi2GetIntegerStatus),
            fmi2GetBooleanStatus: sym!(fmi2GetBooleanStatus),
            fmi2GetStringStatus: sym!(fmi2GetStringStatus),
        };
        let vars = parse_variables(&md).map_err(bad)?;
        let by_name = vars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        Ok(Fmu {
            dir,
            model_description: md,
            guid,
            model_identifier,
            vars,
            by_name,
            api,
            unpacked: false,
            _lib: lib,
        })
    }

    /// The variable `name`; None when the FMU has none of that name.
    pub fn find(&self, name: &str) -> Option<&Var> {
        self.by_name.get(name).map(|&i| &self.vars[i])
    }

    /// The variable `name`; an error naming it when the FMU has none.
    pub fn var(&self, name: &str) -> Result<&Var, String> {
        self.find(name)
            .ok_or_else(|| format!("{} has no variable {name}", self.model_identifier))
    }

    pub fn vr(&self, name: &str) -> Result<Vr, String> {
        Ok(self.var(name)?.vr)
    }

    /// The VRs of `name[1]` .. `name[n]`.
    pub fn vrs(&self, name: &str, n: usize) -> Result<Vec<Vr>, String> {
        (1..=n).map(|i| self.vr(&format!("{name}[{i}]"))).collect()
    }

    /// The VRs of `name[1]` .. `name[n]` when the FMU has all of them, None when it has none of them, an
    /// error naming the first missing one when it has only some.
    pub fn vrs_if_any(&self, name: &str, n: usize) -> Result<Option<Vec<Vr>>, String> {
        let found: Vec<Option<Vr>> = (1..=n)
            .map(|i| self.find(&format!("{name}[{i}]")).map(|v| v.vr))
            .collect();
        if found.iter().all(Option::is_none) {
            return Ok(None);
        }
        found
            .into_iter()
            .enumerate()
            .map(|(i, v)| {
                v.ok_or_else(|| {
                    format!(
                        "{} has {name}[..] but no variable {name}[{}]",
                        self.model_identifier,
                        i + 1
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    pub fn resource_uri(&self) -> String {
        file_uri(&self.dir.join("resources"))
    }

    /// An instance with the FMU's own GUID and resources; the error holds what the FMU logged.
    pub fn instantiate(&self, name: &str, logging_on: bool) -> Result<Instance<'_>, String> {
        let guid = self.guid.clone();
        let uri = self.resource_uri();
        self.instantiate_with(name, 1, &guid, Some(&uri), logging_on)
            .map_err(|logs| {
                let texts: Vec<String> = logs.into_iter().map(|r| r.text).collect();
                format!(
                    "fmi2Instantiate of {} failed: {}",
                    self.model_identifier,
                    if texts.is_empty() {
                        "(nothing logged)".to_string()
                    } else {
                        texts.join("; ")
                    }
                )
            })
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
        let sink = Box::new(LogSink::new());
        let callbacks = CallbackFunctions {
            logger: Some(tspvc_fmi2_logger),
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: &*sink as *const LogSink as *mut c_void,
        };
        let nul = |what: &str| {
            vec![LogRecord {
                instance: name.replace('\0', ""),
                status: ERROR,
                category: "host".into(),
                text: format!("the {what} contains a NUL character"),
            }]
        };
        let name_c = CString::new(name).map_err(|_| nul("instance name"))?;
        let guid_c = CString::new(guid).map_err(|_| nul("GUID"))?;
        let uri_c = match resource_uri {
            Some(u) => Some(CString::new(u).map_err(|_| nul("resource URI"))?),
            None => None,
        };
        // SAFETY: valid strings and callbacks for the duration of the call, as the standard requires.
        let c = unsafe {
            (self.api.fmi2Instantiate)(
                name_c.as_ptr(),
                fmu_type,
                guid_c.as_ptr(),
                uri_c.as_ref().map_or(ptr::null(), |u| u.as_ptr()),
                &callbacks as *const CallbackFunctions as *const c_void,
                0,
                logging_on as c_int,
            )
        };
        if c.is_null() {
            return Err(sink.take());
        }
        Ok(Instance { fmu: self, c, sink })
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if self.unpacked {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// A message the FMU logged.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRecord {
    pub instance: String,
    pub status: Status,
    pub category: String,
    pub text: String,
}

type SinkFn = unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// The component environment of an instance: the C logger calls `f` with the formatted text.
#[repr(C)]
pub struct LogSink {
    f: SinkFn,
    records: Mutex<Vec<LogRecord>>,
}

unsafe extern "C" fn sink_record(
    sink: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    text: *const c_char,
) {
    let s = |p: *const c_char| {
        if p.is_null() {
            String::from("<null>")
        } else {
            CStr::from_ptr(p).to_string_lossy().into_owned()
        }
    };
    let sink = &*(sink as *const LogSink);
    if let Ok(mut r) = sink.records.lock() {
        r.push(LogRecord {
            instance: s(instance),
            status,
            category: s(category),
            text: s(text),
        });
    }
}

impl LogSink {
    fn new() -> LogSink {
        LogSink {
            f: sink_record,
            records: Mutex::new(Vec::new()),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<LogRecord>> {
        self.records.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn take(&self) -> Vec<LogRecord> {
        std::mem::take(&mut *self.lock())
    }

    pub fn records(&self) -> Vec<LogRecord> {
        self.lock().clone()
    }
}

/// One instance; freed on drop.
pub struct Instance<'a> {
    pub fmu: &'a Fmu,
    pub c: Component,
    pub sink: Box<LogSink>,
}

impl<'a> Instance<'a> {
    fn api(&self) -> &Api {
        &self.fmu.api
    }

    pub fn logs(&self) -> Vec<LogRecord> {
        self.sink.records()
    }

    pub fn take_logs(&self) -> Vec<LogRecord> {
        self.sink.take()
    }

    /// The text of the last message with status fmi2Error.
    pub fn last_error(&self) -> Option<String> {
        self.logs()
            .into_iter()
            .rev()
            .find(|r| r.status == ERROR)
            .map(|r| r.text)
    }

    /// The text of the last message with status fmi2Error or fmi2Fatal, or a note that none was logged.
    pub fn reason(&self) -> String {
        self.logs()
            .into_iter()
            .rev()
            .find(|r| r.status >= ERROR)
            .map(|r| r.text)
            .unwrap_or_else(|| "(the FMU logged no reason)".into())
    }

    pub fn setup(&self, start: f64, stop: Option<f64>) -> Status {
        unsafe {
            (self.api().fmi2SetupExperiment)(
                self.c,
                0,
                0.0,
                start,
                stop.is_some() as c_int,
                stop.unwrap_or(0.0),
            )
        }
    }

    pub fn enter_init(&self) -> Status {
        unsafe { (self.api().fmi2EnterInitializationMode)(self.c) }
    }

    pub fn exit_init(&self) -> Status {
        unsafe { (self.api().fmi2ExitInitializationMode)(self.c) }
    }

    pub fn terminate(&self) -> Status {
        unsafe { (self.api().fmi2Terminate)(self.c) }
    }

    pub fn reset(&self) -> Status {
        unsafe { (self.api().fmi2Reset)(self.c) }
    }

    pub fn do_step(&self, t: f64, h: f64) -> Status {
        unsafe { (self.api().fmi2DoStep)(self.c, t, h, 1) }
    }

    pub fn set_real(&self, vr: &[Vr], v: &[f64]) -> Status {
        if vr.len() != v.len() {
            return ERROR;
        }
        unsafe { (self.api().fmi2SetReal)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    pub fn get_real(&self, vr: &[Vr]) -> (Status, Vec<f64>) {
        let mut v = vec![f64::NAN; vr.len()];
        let s = unsafe { (self.api().fmi2GetReal)(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v)
    }

    /// Into a caller's buffer (no allocation).
    pub fn get_real_into(&self, vr: &[Vr], out: &mut [f64]) -> Status {
        if vr.len() != out.len() {
            return ERROR;
        }
        unsafe { (self.api().fmi2GetReal)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    pub fn set_integer(&self, vr: &[Vr], v: &[i32]) -> Status {
        if vr.len() != v.len() {
            return ERROR;
        }
        unsafe { (self.api().fmi2SetInteger)(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    pub fn get_integer(&self, vr: &[Vr]) -> (Status, Vec<i32>) {
        let mut v = vec![i32::MIN; vr.len()];
        let s =
            unsafe { (self.api().fmi2GetInteger)(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v)
    }

    pub fn set_boolean(&self, vr: &[Vr], v: &[bool]) -> Status {
        if vr.len() != v.len() {
            return ERROR;
        }
        let b: Vec<c_int> = v.iter().map(|&x| x as c_int).collect();
        unsafe { (self.api().fmi2SetBoolean)(self.c, vr.as_ptr(), vr.len(), b.as_ptr()) }
    }

    pub fn get_boolean(&self, vr: &[Vr]) -> (Status, Vec<bool>) {
        let mut v = vec![-1 as c_int; vr.len()];
        let s =
            unsafe { (self.api().fmi2GetBoolean)(self.c, vr.as_ptr(), vr.len(), v.as_mut_ptr()) };
        (s, v.into_iter().map(|x| x != 0).collect())
    }

    pub fn set_string(&self, vr: &[Vr], v: &[&str]) -> Status {
        if vr.len() != v.len() {
            return ERROR;
        }
        let Ok(c) = v
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<Vec<CString>, _>>()
        else {
            return ERROR;
        };
        let p: Vec<*const c_char> = c.iter().map(|s| s.as_ptr()).collect();
        unsafe { (self.api().fmi2SetString)(self.c, vr.as_ptr(), vr.len(), p.as_ptr()) }
    }

    pub fn get_string(&self, vr: &[Vr]) -> (Status, Vec<String>) {
        let mut p = vec![ptr::null::<c_char>(); vr.len()];
        let s =
            unsafe { (self.api().fmi2GetString)(self.c, vr.as_ptr(), vr.len(), p.as_mut_ptr()) };
        let v = p
            .into_iter()
            .map(|q| {
                if q.is_null() {
                    String::from("<null>")
                } else {
                    unsafe { CStr::from_ptr(q) }.to_string_lossy().into_owned()
                }
            })
            .collect();
        (s, v)
    }

    pub fn set_debug_logging(&self, on: bool, categories: &[&str]) -> Status {
        let Ok(c) = categories
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<Vec<CString>, _>>()
        else {
            return ERROR;
        };
        let p: Vec<*const c_char> = c.iter().map(|s| s.as_ptr()).collect();
        unsafe {
            (self.api().fmi2SetDebugLogging)(
                self.c,
                on as c_int,
                p.len(),
                if p.is_empty() {
                    ptr::null()
                } else {
                    p.as_ptr()
                },
            )
        }
    }

    pub fn get_fmu_state(&self, state: &mut FmuState) -> Status {
        unsafe { (self.api().fmi2GetFMUstate)(self.c, state) }
    }

    /// The FMU checks the pointer (the tests pass bad ones on purpose).
    #[allow(clippy::not_unsafe_ptr_arg_deref)]
    pub fn set_fmu_state(&self, state: FmuState) -> Status {
        unsafe { (self.api().fmi2SetFMUstate)(self.c, state) }
    }

    pub fn free_fmu_state(&self, state: &mut FmuState) -> Status {
        unsafe { (self.api().fmi2FreeFMUstate)(self.c, state) }
    }

    pub fn last_successful_time(&self) -> (Status, f64) {
        let mut t = f64::NAN;
        let s = unsafe { (self.api().fmi2GetRealStatus)(self.c, 2, &mut t) };
        (s, t)
    }

    /// Sets a parameter or input by name, by its type in the model description (value parsed from text).
    pub fn set(&self, name: &str, value: &str) -> Result<Status, String> {
        let v = self.fmu.var(name)?;
        let parse_err = |what: &str| format!("{name}: {value:?} is not {what}");
        Ok(match v.ty.as_str() {
            "Real" => self.set_real(
                &[v.vr],
                &[value.parse().map_err(|_| parse_err("a number"))?],
            ),
            "Integer" => self.set_integer(
                &[v.vr],
                &[value.parse().map_err(|_| parse_err("an integer"))?],
            ),
            "Boolean" => self.set_boolean(&[v.vr], &[value == "true" || value == "1"]),
            _ => self.set_string(&[v.vr], &[value]),
        })
    }

    fn check(&self, what: &str, name: &str, s: Status) -> Result<(), String> {
        if s == OK || s == WARNING {
            Ok(())
        } else {
            Err(format!(
                "{what}({name}) returned status {s}: {}",
                self.reason()
            ))
        }
    }

    pub fn real(&self, name: &str) -> Result<f64, String> {
        let (s, v) = self.get_real(&[self.fmu.vr(name)?]);
        self.check("fmi2GetReal", name, s)?;
        Ok(v[0])
    }

    pub fn reals(&self, name: &str, n: usize) -> Result<Vec<f64>, String> {
        let (s, v) = self.get_real(&self.fmu.vrs(name, n)?);
        self.check("fmi2GetReal", name, s)?;
        Ok(v)
    }

    pub fn integer(&self, name: &str) -> Result<i32, String> {
        let (s, v) = self.get_integer(&[self.fmu.vr(name)?]);
        self.check("fmi2GetInteger", name, s)?;
        Ok(v[0])
    }

    pub fn boolean(&self, name: &str) -> Result<bool, String> {
        let (s, v) = self.get_boolean(&[self.fmu.vr(name)?]);
        self.check("fmi2GetBoolean", name, s)?;
        Ok(v[0])
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        unsafe { (self.fmu.api.fmi2FreeInstance)(self.c) }
    }
}
