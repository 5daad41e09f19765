//! One instance of an FMU and the checked calls on it. Every method passes the FMU only pointers of its own
//! (this instance's component, buffers sized to the value references given), so the methods are safe; the
//! two that pass a caller's FMU-state pointer on are `unsafe fn`.

use crate::api::{
    tspvc_fmi2_logger, Api, CallbackFunctions, Component, FmuState, Status, Vr, ERROR, OK, WARNING,
};
use crate::error::HostError;
use crate::fmu::Fmu;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::ptr;
use std::sync::Mutex;

/// A message the FMU logged.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRecord {
    pub instance: String,
    pub status: Status,
    pub category: String,
    pub text: String,
}

type SetFn<T> = unsafe extern "C" fn(Component, *const Vr, usize, *const T) -> Status;
type GetFn<T> = unsafe extern "C" fn(Component, *const Vr, usize, *mut T) -> Status;

type SinkFn = unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// The component environment of an instance: the C logger calls `f` with the formatted text. `#[repr(C)]`
/// with `f` first, as `logger_shim.c` reads it.
#[repr(C)]
struct LogSink {
    f: SinkFn,
    records: Mutex<Vec<LogRecord>>,
}

/// Copies a C string the FMU gave (NULL allowed).
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string valid for the duration of the call.
unsafe fn text_of(p: *const c_char) -> String {
    if p.is_null() {
        String::from("<null>")
    } else {
        // SAFETY: non-null and NUL-terminated by the caller's contract.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// The sink function the C logger calls.
///
/// # Safety
/// `sink` is the `LogSink` of a live instance (the component environment we passed at instantiation); the
/// strings are NULL or valid NUL-terminated strings for the duration of the call (the FMI logger contract).
unsafe extern "C" fn sink_record(
    sink: *mut c_void,
    instance: *const c_char,
    status: c_int,
    category: *const c_char,
    text: *const c_char,
) {
    // SAFETY: the component environment is the instance's boxed `LogSink`, which outlives the instance.
    let sink = unsafe { &*(sink as *const LogSink) };
    // SAFETY: by the function's contract.
    let (instance, category, text) =
        unsafe { (text_of(instance), text_of(category), text_of(text)) };
    if let Ok(mut r) = sink.records.lock() {
        r.push(LogRecord {
            instance,
            status,
            category,
            text,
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
}

/// The arguments of `fmi2Instantiate` (the tests pass wrong ones on purpose).
pub(crate) struct Instantiate<'a> {
    pub name: &'a str,
    pub fmu_type: i32,
    pub guid: &'a str,
    pub resource_uri: Option<&'a str>,
    pub logging_on: bool,
}

/// One instance; `fmi2FreeInstance` on drop. It keeps its FMU loaded.
pub struct Instance {
    fmu: Fmu,
    c: Component,
    sink: Box<LogSink>,
}

fn cstrings(v: &[&str]) -> Option<Vec<CString>> {
    v.iter().map(|s| CString::new(*s).ok()).collect()
}

impl Instance {
    pub(crate) fn new(fmu: Fmu, args: Instantiate<'_>) -> Result<Instance, Vec<LogRecord>> {
        let Instantiate {
            name,
            fmu_type,
            guid,
            resource_uri,
            logging_on,
        } = args;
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
        // SAFETY: valid NUL-terminated strings and callbacks for the duration of the call, as the standard
        // requires; the component environment (the boxed sink) lives as long as the instance.
        let c = unsafe {
            (fmu.api().fmi2Instantiate)(
                name_c.as_ptr(),
                fmu_type as c_int,
                guid_c.as_ptr(),
                uri_c.as_ref().map_or(ptr::null(), |u| u.as_ptr()),
                &callbacks as *const CallbackFunctions as *const c_void,
                0,
                logging_on as c_int,
            )
        };
        if c.is_null() {
            return Err(std::mem::take(&mut *sink.lock()));
        }
        Ok(Instance { fmu, c, sink })
    }

    fn api(&self) -> &Api {
        self.fmu.api()
    }

    /// The FMU of this instance.
    pub fn fmu(&self) -> &Fmu {
        &self.fmu
    }

    /// The raw component, for calling [`Api`] functions directly (tests of bad use do); using it is
    /// `unsafe` and it must not outlive the instance.
    pub fn component(&self) -> Component {
        self.c
    }

    /// Everything logged so far.
    pub fn logs(&self) -> Vec<LogRecord> {
        self.sink.lock().clone()
    }

    /// Everything logged so far, emptying the log.
    pub fn take_logs(&self) -> Vec<LogRecord> {
        std::mem::take(&mut *self.sink.lock())
    }

    /// The text of the last message with status fmi2Error.
    pub fn last_error(&self) -> Option<String> {
        self.sink
            .lock()
            .iter()
            .rev()
            .find(|r| r.status == ERROR)
            .map(|r| r.text.clone())
    }

    /// The text of the last message with status fmi2Error or fmi2Fatal, or a note that none was logged.
    pub fn reason(&self) -> String {
        self.sink
            .lock()
            .iter()
            .rev()
            .find(|r| r.status >= ERROR)
            .map(|r| r.text.clone())
            .unwrap_or_else(|| "(the FMU logged no reason)".into())
    }

    pub fn setup(&self, start: f64, stop: Option<f64>) -> Status {
        // SAFETY: our live component; scalars only.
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
        // SAFETY: our live component.
        unsafe { (self.api().fmi2EnterInitializationMode)(self.c) }
    }

    pub fn exit_init(&self) -> Status {
        // SAFETY: our live component.
        unsafe { (self.api().fmi2ExitInitializationMode)(self.c) }
    }

    pub fn terminate(&self) -> Status {
        // SAFETY: our live component.
        unsafe { (self.api().fmi2Terminate)(self.c) }
    }

    pub fn reset(&self) -> Status {
        // SAFETY: our live component.
        unsafe { (self.api().fmi2Reset)(self.c) }
    }

    pub fn do_step(&self, t: f64, h: f64) -> Status {
        // SAFETY: our live component; scalars only.
        unsafe { (self.api().fmi2DoStep)(self.c, t, h, 1) }
    }

    /// One of the `fmi2Set<Type>` functions on `vr` and `v`; fmi2Error without calling the FMU when the
    /// lengths differ.
    fn set_values<T>(&self, f: SetFn<T>, vr: &[Vr], v: &[T]) -> Status {
        if vr.len() != v.len() {
            return ERROR;
        }
        // SAFETY: our live component; both arrays hold vr.len() entries.
        unsafe { f(self.c, vr.as_ptr(), vr.len(), v.as_ptr()) }
    }

    /// One of the `fmi2Get<Type>` functions into `out` (no allocation); fmi2Error without calling the FMU
    /// when the lengths differ.
    fn get_values<T>(&self, f: GetFn<T>, vr: &[Vr], out: &mut [T]) -> Status {
        if vr.len() != out.len() {
            return ERROR;
        }
        // SAFETY: our live component; both arrays hold vr.len() entries; `out` is writable.
        unsafe { f(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    pub fn set_real(&self, vr: &[Vr], v: &[f64]) -> Status {
        self.set_values(self.api().fmi2SetReal, vr, v)
    }

    pub fn get_real(&self, vr: &[Vr]) -> (Status, Vec<f64>) {
        let mut v = vec![f64::NAN; vr.len()];
        let s = self.get_real_into(vr, &mut v);
        (s, v)
    }

    /// Into a caller's buffer (no allocation).
    pub fn get_real_into(&self, vr: &[Vr], out: &mut [f64]) -> Status {
        self.get_values(self.api().fmi2GetReal, vr, out)
    }

    /// One Real, without allocating.
    pub fn get_real1(&self, vr: Vr) -> (Status, f64) {
        let mut v = [f64::NAN];
        let s = self.get_real_into(&[vr], &mut v);
        (s, v[0])
    }

    /// One Integer, without allocating.
    pub fn get_integer1(&self, vr: Vr) -> (Status, i32) {
        let mut v = [i32::MIN];
        let s = self.get_values(self.api().fmi2GetInteger, &[vr], &mut v);
        (s, v[0])
    }

    /// One Boolean, without allocating.
    pub fn get_boolean1(&self, vr: Vr) -> (Status, bool) {
        let mut v: [c_int; 1] = [-1];
        let s = self.get_values(self.api().fmi2GetBoolean, &[vr], &mut v);
        (s, v[0] != 0)
    }

    pub fn set_integer(&self, vr: &[Vr], v: &[i32]) -> Status {
        self.set_values(self.api().fmi2SetInteger, vr, v)
    }

    pub fn get_integer(&self, vr: &[Vr]) -> (Status, Vec<i32>) {
        let mut v = vec![i32::MIN; vr.len()];
        let s = self.get_values(self.api().fmi2GetInteger, vr, &mut v);
        (s, v)
    }

    pub fn set_boolean(&self, vr: &[Vr], v: &[bool]) -> Status {
        let b: Vec<c_int> = v.iter().map(|&x| x as c_int).collect();
        self.set_values(self.api().fmi2SetBoolean, vr, &b)
    }

    pub fn get_boolean(&self, vr: &[Vr]) -> (Status, Vec<bool>) {
        let mut v = vec![-1 as c_int; vr.len()];
        let s = self.get_values(self.api().fmi2GetBoolean, vr, &mut v);
        (s, v.into_iter().map(|x| x != 0).collect())
    }

    /// `fmi2SetString`; fmi2Error without calling the FMU when the lengths differ or a string has a NUL.
    pub fn set_string(&self, vr: &[Vr], v: &[&str]) -> Status {
        // The pointers point into `c`, alive until the call returns.
        let Some(c) = cstrings(v) else {
            return ERROR;
        };
        let p: Vec<*const c_char> = c.iter().map(|s| s.as_ptr()).collect();
        self.set_values(self.api().fmi2SetString, vr, &p)
    }

    pub fn get_string(&self, vr: &[Vr]) -> (Status, Vec<String>) {
        let mut p = vec![ptr::null::<c_char>(); vr.len()];
        // SAFETY: both arrays hold vr.len() entries; `p` is writable.
        let s =
            unsafe { (self.api().fmi2GetString)(self.c, vr.as_ptr(), vr.len(), p.as_mut_ptr()) };
        // SAFETY: the FMU returns NULL or strings valid until its next call on this instance; copied now.
        let v = p.into_iter().map(|q| unsafe { text_of(q) }).collect();
        (s, v)
    }

    pub fn set_debug_logging(&self, on: bool, categories: &[&str]) -> Status {
        let Some(c) = cstrings(categories) else {
            return ERROR;
        };
        let p: Vec<*const c_char> = c.iter().map(|s| s.as_ptr()).collect();
        let list = if p.is_empty() {
            ptr::null()
        } else {
            p.as_ptr()
        };
        // SAFETY: p.len() NUL-terminated strings (or NULL with 0), alive during the call.
        unsafe { (self.api().fmi2SetDebugLogging)(self.c, on as c_int, p.len(), list) }
    }

    /// `fmi2GetFMUstate`: the FMU writes a state pointer into `state` (a new one when it is NULL).
    pub fn get_fmu_state(&self, state: &mut FmuState) -> Status {
        // SAFETY: `state` is a valid, writable place for the pointer.
        unsafe { (self.api().fmi2GetFMUstate)(self.c, state) }
    }

    /// `fmi2SetFMUstate`.
    ///
    /// # Safety
    /// `state` is an FMU state this instance's FMU returned and did not free, or a pointer the FMU is
    /// documented to reject (tests of bad use pass such pointers on purpose).
    pub unsafe fn set_fmu_state(&self, state: FmuState) -> Status {
        // SAFETY: by the function's contract.
        unsafe { (self.api().fmi2SetFMUstate)(self.c, state) }
    }

    /// `fmi2FreeFMUstate`; the FMU sets `*state` to NULL.
    ///
    /// # Safety
    /// As [`Instance::set_fmu_state`], for the pointer in `state`.
    pub unsafe fn free_fmu_state(&self, state: &mut FmuState) -> Status {
        // SAFETY: by the function's contract; `state` is a valid, writable place.
        unsafe { (self.api().fmi2FreeFMUstate)(self.c, state) }
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`.
    pub fn last_successful_time(&self) -> (Status, f64) {
        let mut t = f64::NAN;
        // SAFETY: `t` is a valid, writable place.
        let s = unsafe { (self.api().fmi2GetRealStatus)(self.c, 2, &mut t) };
        (s, t)
    }

    /// Sets a parameter or input by name, by its type in the model description (value parsed from text).
    pub fn set(&self, name: &str, value: &str) -> Result<Status, HostError> {
        let v = self.fmu.var(name)?;
        let bad = |expected| HostError::BadValue {
            name: name.to_owned(),
            value: value.to_owned(),
            expected,
        };
        Ok(match v.ty.as_str() {
            "Real" => self.set_real(&[v.vr], &[value.parse().map_err(|_| bad("a number"))?]),
            "Integer" => {
                self.set_integer(&[v.vr], &[value.parse().map_err(|_| bad("an integer"))?])
            }
            "Boolean" => self.set_boolean(&[v.vr], &[value == "true" || value == "1"]),
            _ => self.set_string(&[v.vr], &[value]),
        })
    }

    /// `Ok` for fmi2OK and fmi2Warning; otherwise an error with the FMU's logged reason.
    pub fn check(&self, call: &str, s: Status) -> Result<(), HostError> {
        if s == OK || s == WARNING {
            Ok(())
        } else {
            Err(HostError::Call {
                call: call.to_owned(),
                status: crate::api::status_name(s),
                reason: crate::error::one_line(&self.reason()),
            })
        }
    }

    pub fn real(&self, name: &str) -> Result<f64, HostError> {
        let (s, v) = self.get_real(&[self.fmu.vr(name)?]);
        self.check(&format!("fmi2GetReal({name})"), s)?;
        Ok(v[0])
    }

    pub fn reals(&self, name: &str, n: usize) -> Result<Vec<f64>, HostError> {
        let (s, v) = self.get_real(&self.fmu.vrs(name, n)?);
        self.check(&format!("fmi2GetReal({name})"), s)?;
        Ok(v)
    }

    pub fn integer(&self, name: &str) -> Result<i32, HostError> {
        let (s, v) = self.get_integer(&[self.fmu.vr(name)?]);
        self.check(&format!("fmi2GetInteger({name})"), s)?;
        Ok(v[0])
    }

    pub fn boolean(&self, name: &str) -> Result<bool, HostError> {
        let (s, v) = self.get_boolean(&[self.fmu.vr(name)?]);
        self.check(&format!("fmi2GetBoolean({name})"), s)?;
        Ok(v[0])
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: our component, freed exactly once (the instance is dropped once); the sink it logs to is
        // dropped after this call.
        unsafe { (self.api().fmi2FreeInstance)(self.c) }
    }
}
