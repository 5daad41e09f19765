//! The plant node's one loop, with one of two clocks:
//!
//! - **lockstep**: a command that answers the current state steps the plant at once; between commands
//!   simulated time stands still, the state is re-published every `republish` so that a late controller finds
//!   it, and after the command timeout the safe command runs the plant at 1 kHz of wall clock;
//! - **realtime**: the plant steps every millisecond of wall clock with the latest command held (or the safe
//!   command), and counts late and missed commands and overruns.
//!
//! Both wait for the next deadline on the inbox, take what comes (commands, resets), then do what the clock
//! says is due; the safe command, the status and the stop rule are the same.

use super::{Inbox, Node, STATUS_PERIOD};
use crate::error::NodeError;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};
use tspvc_controller::model::Vector7;

/// The control period of the simulated robot.
pub const PERIOD: Duration = Duration::from_millis(1);

/// When the plant steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Clock {
    /// On each command answering the current state; `republish` the state while none comes.
    Lockstep { republish: Duration },
    /// Every [`PERIOD`] of wall clock, the latest command held.
    Realtime,
}

/// What the loop carries between iterations.
struct Ticker {
    /// The next 1 kHz tick (realtime; lockstep in safe mode).
    next: Instant,
    /// When the state was last published (lockstep's re-publication).
    last_pub: Instant,
    /// Realtime: the command held and the stamp it answers.
    held: Vector7,
    held_stamp: Option<i64>,
}

/// Runs the node until `stop` or `duration` (s of wall clock).
pub fn serve_loop(
    n: &mut Node,
    rx: &Receiver<Inbox>,
    clock: Clock,
    duration: Option<f64>,
    stop: &AtomicBool,
) -> Result<(), NodeError> {
    let start = Instant::now();
    n.publish_state()?;
    n.publish_status();
    let now = Instant::now();
    let mut tk = Ticker {
        next: match clock {
            Clock::Realtime => now + PERIOD,
            Clock::Lockstep { .. } => now,
        },
        last_pub: now,
        held: n.core.safe_torque(),
        held_stamp: None,
    };
    loop {
        if stop.load(Ordering::SeqCst)
            || duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d)
        {
            return Ok(());
        }
        let now = Instant::now();
        let deadline = match clock {
            Clock::Realtime => tk.next,
            Clock::Lockstep { .. } if n.safe => tk.next,
            Clock::Lockstep { republish } if n.flowing => {
                (n.last_command + n.timeout).min(tk.last_pub + republish)
            }
            Clock::Lockstep { republish } => tk.last_pub + republish,
        }
        .min(now + Duration::from_millis(50))
        .min(n.last_status + STATUS_PERIOD);
        // Until the deadline: take what comes. Lockstep acts on one message at a time (a command steps at
        // once); realtime takes everything until its tick.
        loop {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            match rx.recv_timeout(deadline - now) {
                Ok(Inbox::Command(b)) => {
                    if let Some((stamp, tau, age)) = n.core.accept_command(&b) {
                        match clock {
                            Clock::Lockstep { .. } => {
                                n.command_arrived();
                                n.step(&tau)?;
                                tk.last_pub = Instant::now();
                            }
                            Clock::Realtime => {
                                if age > 0 {
                                    n.core.c.late += 1;
                                }
                                if tk.held_stamp.map_or(true, |h| stamp > h) {
                                    tk.held = tau;
                                    tk.held_stamp = Some(stamp);
                                    n.command_arrived();
                                }
                            }
                        }
                    }
                }
                Ok(Inbox::Reset(q)) => {
                    n.handle_reset(q)?;
                    tk.held_stamp = None;
                    tk.last_pub = Instant::now();
                }
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => return Ok(()),
            }
            if matches!(clock, Clock::Lockstep { .. }) {
                break;
            }
        }
        let now = Instant::now();
        match clock {
            Clock::Realtime if now >= tk.next => realtime_tick(n, &mut tk, now)?,
            Clock::Realtime => {}
            Clock::Lockstep { republish } => lockstep_due(n, &mut tk, now, republish)?,
        }
        if now >= n.last_status + STATUS_PERIOD {
            n.publish_status();
        }
    }
}

/// A realtime tick: counts an overrun or a missed command, engages the safe command after the timeout, steps
/// with the held (or safe) torque.
fn realtime_tick(n: &mut Node, tk: &mut Ticker, now: Instant) -> Result<(), NodeError> {
    if now >= tk.next + PERIOD {
        n.core.c.overruns += 1;
    }
    if n.flowing && !n.safe {
        if tk.held_stamp != Some(n.core.stamp_ns) {
            n.core.c.missed += 1;
        }
        if now >= n.last_command + n.timeout {
            let ms = n.timeout.as_secs_f64() * 1e3;
            n.engage_safe(&format!("no command for {ms:.0} ms"));
        }
    }
    let tau = if n.safe {
        n.core.c.safe_steps += 1;
        n.core.safe_torque()
    } else {
        tk.held
    };
    n.step(&tau)?;
    tk.next += PERIOD;
    if now > tk.next + PERIOD * 100 {
        // A long stall (the process was stopped): resynchronise instead of catching up.
        tk.next = now + PERIOD;
    }
    Ok(())
}

/// Lockstep between commands: the safe command at 1 kHz once engaged, engaging it after the timeout, or
/// re-publishing the state.
fn lockstep_due(
    n: &mut Node,
    tk: &mut Ticker,
    now: Instant,
    republish: Duration,
) -> Result<(), NodeError> {
    if n.safe {
        while now >= tk.next {
            let tau = n.core.safe_torque();
            n.step(&tau)?;
            n.core.c.safe_steps += 1;
            tk.next += PERIOD;
            if now > tk.next + PERIOD * 10 {
                tk.next = now + PERIOD;
            }
        }
        tk.last_pub = now;
    } else if n.flowing && now >= n.last_command + n.timeout {
        let ms = n.timeout.as_secs_f64() * 1e3;
        n.engage_safe(&format!("no command for {ms:.0} ms"));
        tk.next = now;
    } else if now >= tk.last_pub + republish {
        n.publish_state()?;
        n.core.c.republished += 1;
        tk.last_pub = now;
    }
    Ok(())
}
