//! Panics never cross the C ABI: every exported function runs its body under `catch_unwind` ([`guard`]) and
//! turns a panic into `fmi2Error` with the panic's message logged.
//!
//! The default panic hook would print that message to stderr before it is caught, so the FMU binaries
//! replace it by [`install_quiet_hook`], which only keeps the message for the guard. A cdylib carries its
//! own copy of the standard library, so the hook applies to the FMU's own code only, never to the host's
//! panics. The rlib never installs it (a Rust host linking the layer directly keeps its own hook).

use crate::error::FmuError;
use std::any::Any;
use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Once;

thread_local! {
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Replaces the panic hook of this binary's standard library by one that prints nothing and keeps the
/// message (with its location) for [`guard`]. Idempotent.
pub fn install_quiet_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        std::panic::set_hook(Box::new(|info| {
            let msg = info.to_string().replace('\n', " ");
            LAST_PANIC.with(|p| *p.borrow_mut() = Some(msg));
        }));
    });
}

fn payload_message(p: &(dyn Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic with a non-string payload".into()
    }
}

/// Runs `f`; a panic becomes [`FmuError::Panic`] with its message.
pub fn guard<T>(f: impl FnOnce() -> T) -> Result<T, FmuError> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
        FmuError::Panic(
            LAST_PANIC
                .with(|p| p.borrow_mut().take())
                .unwrap_or_else(|| payload_message(payload.as_ref())),
        )
    })
}
