//! The controller node's start-up: ask the plant's reset queryable for the planned start q̂_d(0); a plant
//! that accepts is reset and its reset state is the first sample; one that refuses, or serves no reset at
//! all (a real robot's gateway), gets the approach move from wherever the arm is.

use super::inputs::{Inputs, Next, Sample, Source};
use super::report::Abort;
use crate::error::NodeError;
use crate::msgs::{Header, JointState, TYPE_JOINT_STATE};
use crate::protocol::{cdr_encoding, Keys};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use tspvc_controller::model::{Data, Model, Vector7, NJ};
use zenoh::Wait;

const NODE: &str = "tspvc-bridge controller";

/// How the run started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// The plant accepted the reset.
    Reset,
    /// The plant refused the reset: approach from where it is.
    Refused,
    /// The plant serves no reset: approach from where it is.
    NoResetService,
}

impl Start {
    /// The report's word for it.
    pub fn name(self) -> &'static str {
        match self {
            Start::Reset => "reset",
            Start::Refused => "refused",
            Start::NoResetService => "no_reset_service",
        }
    }
}

/// Asks `reset` for `q_start` at rest: Some(Ok(state)) when a plant reset, Some(Err(why)) when it refused,
/// None when no queryable answered.
fn ask_reset(
    session: &zenoh::Session,
    keys: &Keys,
    q_start: &Vector7,
    names: &[String],
) -> Result<Option<Result<JointState, String>>, NodeError> {
    let req = JointState {
        header: Header::default(),
        name: names.to_vec(),
        position: q_start.as_slice().to_vec(),
        velocity: vec![0.0; NJ],
        effort: vec![],
    }
    .encode();
    let replies = session
        .get(keys.reset.clone())
        .payload(req)
        .encoding(cdr_encoding(TYPE_JOINT_STATE))
        .timeout(Duration::from_millis(1000))
        .wait()
        .map_err(NodeError::zenoh(format!("querying {}", keys.reset)))?;
    let mut refused = None;
    while let Ok(reply) = replies.recv() {
        match reply.result() {
            Ok(sample) => match JointState::decode(&sample.payload().to_bytes()) {
                Ok(js) => return Ok(Some(Ok(js))),
                Err(e) => refused = Some(format!("unreadable reset reply: {e}")),
            },
            Err(err) => {
                let text = err
                    .payload()
                    .try_to_string()
                    .map(|s| s.into_owned())
                    .unwrap_or_else(|_| "(binary error payload)".into());
                refused = Some(text);
            }
        }
    }
    Ok(refused.map(Err))
}

/// What start-up needs of the node.
pub struct StartupCtx<'a> {
    pub session: &'a zenoh::Session,
    pub keys: &'a Keys,
    pub rx: &'a dyn Source,
    /// Realtime: the state slots (for a helper that holds the command while the law works between ticks).
    pub slots: Option<&'a super::inputs::StateSlots>,
    pub stop: &'a AtomicBool,
    pub model: &'a Model,
    pub names: &'a [String],
    pub startup_timeout: Duration,
}

/// Finds the plant, resets it (or finds out that it will not be) and returns the first complete state.
pub fn start(
    cx: &StartupCtx<'_>,
    inp: &mut Inputs,
    data: &mut Data,
    q_start: &Vector7,
) -> Result<Result<(Start, Sample), Abort>, NodeError> {
    let t0 = Instant::now();
    let mut states_seen_at: Option<Instant> = None;
    let (start, reset_state) = loop {
        if cx.stop.load(Ordering::SeqCst) {
            return Ok(Err(Abort::Interrupted { before_plant: true }));
        }
        if t0.elapsed() > cx.startup_timeout {
            return Ok(Err(Abort::NoPlant {
                timeout_s: cx.startup_timeout.as_secs_f64(),
            }));
        }
        match ask_reset(cx.session, cx.keys, q_start, cx.names)? {
            Some(Ok(js))
                if js.position.len() == NJ && js.position.iter().all(|v| v.is_finite()) =>
            {
                break (
                    Start::Reset,
                    Some((
                        js.header.stamp.ns(),
                        Vector7::from_column_slice(&js.position),
                    )),
                );
            }
            Some(Ok(js)) => eprintln!(
                "{NODE}: bad reset reply: position has {} entries or is not finite",
                js.position.len()
            ),
            Some(Err(why)) => {
                eprintln!("{NODE}: the plant refused the reset ({why}); approaching the start");
                break (Start::Refused, None);
            }
            None => {}
        }
        // No queryable answered: a gateway without reset, or no plant yet.
        cx.rx.drain(inp);
        if inp.any_state() {
            let since = *states_seen_at.get_or_insert_with(Instant::now);
            if since.elapsed() > Duration::from_secs(1) {
                eprintln!("{NODE}: the plant serves no reset; approaching the start");
                break (Start::NoResetService, None);
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let deadline = t0 + cx.startup_timeout;
    match reset_state {
        Some((stamp, q)) => {
            inp.clear(cx.rx);
            loop {
                match inp.next(cx.rx, deadline, cx.stop, cx.model, data) {
                    // The reset state itself (lockstep re-publishes it), or a later one (realtime).
                    Next::Got(s) if s.stamp > stamp || (s.stamp == stamp && s.m.q == q) => {
                        return Ok(Ok((start, s)))
                    }
                    // A state from before the reset: wait for the reset one (re-published).
                    Next::Got(_) => inp.forget_states(),
                    Next::Timeout => return Ok(Err(Abort::ResetStateNeverCame)),
                    Next::Stopped => {
                        return Ok(Err(Abort::Interrupted {
                            before_plant: false,
                        }))
                    }
                }
            }
        }
        None => match inp.next(cx.rx, deadline, cx.stop, cx.model, data) {
            Next::Got(s) => Ok(Ok((start, s))),
            Next::Timeout => Ok(Err(Abort::NoCompleteState)),
            Next::Stopped => Ok(Err(Abort::Interrupted {
                before_plant: false,
            })),
        },
    }
}
