//! Messages go only through the importer's logger, always as `logger(env, instance, status, category, "%s",
//! text)` so that a `%` in the text is never read as a format. Nothing is printed to stdout or stderr.
//!
//! Categories (the `<LogCategories>` of both FMUs): `logEvents` (planning done, phase changes, resets),
//! `logStatusWarning`, `logStatusDiscard` and `logStatusError`. `loggingOn` at `fmi2Instantiate` enables
//! all of them, `fmi2SetDebugLogging` switches all (no category given) or the named ones. Errors are
//! always reported, whatever the switches: every `fmi2Error` comes with its reason.

use super::types::*;
use std::ffi::{CStr, CString};

/// A log category of `<LogCategories>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    Events = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
}

impl Category {
    pub const ALL: [Category; 4] = [
        Category::Events,
        Category::Warning,
        Category::Discard,
        Category::Error,
    ];

    pub fn name(self) -> &'static CStr {
        match self {
            Category::Events => c"logEvents",
            Category::Warning => c"logStatusWarning",
            Category::Discard => c"logStatusDiscard",
            Category::Error => c"logStatusError",
        }
    }

    pub fn description(self) -> &'static str {
        match self {
            Category::Events => "Events: planning done, phase changes, resets",
            Category::Warning => "Messages of calls that return fmi2Warning",
            Category::Discard => "Messages of calls that return fmi2Discard",
            Category::Error => "Messages of calls that return fmi2Error (always reported)",
        }
    }

    pub fn status(self) -> fmi2Status {
        match self {
            Category::Events => fmi2OK,
            Category::Warning => fmi2Warning,
            Category::Discard => fmi2Discard,
            Category::Error => fmi2Error,
        }
    }

    pub fn from_name(name: &[u8]) -> Option<Category> {
        Category::ALL
            .into_iter()
            .find(|c| c.name().to_bytes() == name)
    }
}

/// The logger of one instance: the importer's callback and environment (copied out of the callback struct,
/// which is only valid during `fmi2Instantiate`), the instance name and the category switches.
#[derive(Clone)]
pub struct Logger {
    callback: Option<fmi2CallbackLogger>,
    env: fmi2ComponentEnvironment,
    instance_name: CString,
    enabled: [bool; 4],
}

impl Logger {
    pub fn new(
        callback: Option<fmi2CallbackLogger>,
        env: fmi2ComponentEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        Logger {
            callback,
            env,
            instance_name: to_cstring(instance_name),
            enabled: [logging_on; 4],
        }
    }

    /// A logger that drops everything (tests of models without an importer).
    pub fn silent() -> Logger {
        Logger::new(None, std::ptr::null_mut(), "", false)
    }

    pub fn instance_name(&self) -> &CStr {
        &self.instance_name
    }

    pub fn set_all(&mut self, on: bool) {
        self.enabled = [on; 4];
    }

    pub fn set(&mut self, c: Category, on: bool) {
        self.enabled[c as usize] = on;
    }

    /// Whether a message of this category is delivered (errors always are).
    pub fn enabled(&self, c: Category) -> bool {
        self.callback.is_some() && (c == Category::Error || self.enabled[c as usize])
    }

    pub fn log(&self, c: Category, msg: &str) {
        if !self.enabled(c) {
            return;
        }
        if let Some(cb) = self.callback {
            let text = to_cstring(msg);
            // SAFETY: the importer's logger with the arguments of fmi2CallbackLogger; the format "%s" takes
            // exactly the one NUL-terminated string passed after it.
            unsafe {
                cb(
                    self.env,
                    self.instance_name.as_ptr(),
                    c.status(),
                    c.name().as_ptr(),
                    c"%s".as_ptr(),
                    text.as_ptr(),
                )
            }
        }
    }

    /// An event, formatted only when `logEvents` is on.
    pub fn event(&self, msg: impl FnOnce() -> String) {
        if self.enabled(Category::Events) {
            self.log(Category::Events, &msg());
        }
    }
}

/// A C string of `s`, with any NUL replaced (a message is never dropped for containing one).
pub fn to_cstring(s: &str) -> CString {
    CString::new(s.replace('\0', "\u{2400}")).unwrap_or_default()
}
