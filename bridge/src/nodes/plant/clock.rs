//! The plant node's lockstep loop: a command that answers the current state steps the plant at once;
//! between commands simulated time stands still, the state is re-published every `republish` so that a late
//! controller finds it, and after the command timeout the safe command runs the plant at 1 kHz of wall
//! clock. (Realtime runs on a thread of its own: [`super::realtime`].)
//!
//! The loop waits for the next deadline on the inbox, takes one message (a command steps at once, a reset),
//! then does what is due.

use super::{Inbox, Node, STATUS_PERIOD};
use crate::error::NodeError;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// The control period of the simulated robot.
pub const PERIOD: Duration = Duration::from_millis(1);

/// What the loop carries between iterations.
struct Ticker {
    /// The next 1 kHz tick of the safe command.
    next: Instant,
    /// When the state was last published (the re-publication).
    last_pub: Instant,
}

/// Runs the node until `stop` or `duration` (s of wall clock); the state re-published every `republish`
/// while no command comes.
pub fn serve_loop(
    n: &mut Node,
    rx: &Receiver<Inbox>,
    republish: Duration,
    duration: Option<f64>,
    stop: &AtomicBool,
) -> Result<(), NodeError> {
    let start = Instant::now();
    n.publish_state()?;
    n.publish_status();
    let now = Instant::now();
    let mut tk = Ticker {
        next: now,
        last_pub: now,
    };
    loop {
        if stop.load(Ordering::SeqCst)
            || duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d)
        {
            return Ok(());
        }
        let now = Instant::now();
        let deadline = if n.safe {
            tk.next
        } else if n.flowing {
            (n.last_command + n.timeout).min(tk.last_pub + republish)
        } else {
            tk.last_pub + republish
        }
        .min(now + Duration::from_millis(50))
        .min(n.last_status + STATUS_PERIOD);
        // Until the deadline: one message (a command steps at once).
        let now = Instant::now();
        if now < deadline {
            match rx.recv_timeout(deadline - now) {
                Ok(Inbox::Command(b)) => {
                    if let Some((_, tau, _)) = n.core.accept_command(&b) {
                        n.command_arrived();
                        n.step(&tau)?;
                        tk.last_pub = Instant::now();
                    }
                }
                Ok(Inbox::Reset(q)) => {
                    n.handle_reset(q)?;
                    tk.last_pub = Instant::now();
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Ok(()),
            }
        }
        let now = Instant::now();
        lockstep_due(n, &mut tk, now, republish)?;
        if now >= n.last_status + STATUS_PERIOD {
            n.publish_status();
        }
    }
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
