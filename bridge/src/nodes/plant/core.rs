//! The plant node's work per tick, apart from the transport: checking a command against the states it
//! published, stepping the simulated robot, encoding the new state, the safe command. Nothing here
//! allocates after [`PlantCore::new`] (a counting-allocator test in `bridge/tests/tick_alloc.rs` checks it):
//! the decoders and encoders write into fixed arrays and reused buffers, the state history is a ring.

use super::PlantCountersJson;
use crate::cdr::CdrWriter;
use crate::error::NodeError;
use crate::msgs::{encode_pose, encode_twist, rotation_attachment, Joints7, Time};
use crate::protocol::FRAME_BASE;
use crate::util::{wall_ns, RateLog, Window};
use std::collections::VecDeque;
use std::time::Instant;
use tspvc_controller::model::{gravity, Data, Model, Vector7, NJ};
use tspvc_plant_sim::plant::Plant;

const NODE: &str = "tspvc-bridge plant";
/// How many published states are remembered to match commands to (RTT, lateness).
pub const HISTORY: usize = 2048;
/// Round-trip times kept for the statistics (the most recent ones).
pub const RTT_WINDOW: usize = 1 << 16;

/// How simulated time relates to the wall clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// One plant step per command that answers the current state; stamps are simulated time.
    Lockstep,
    /// One plant step per millisecond of wall clock; stamps are wall-clock time.
    Realtime,
}

/// The encoded messages of the current state.
pub struct StateBytes<'a> {
    pub joint_states: &'a [u8],
    pub tcp_pose: &'a [u8],
    /// R_e row-major, 9 little-endian float64 (the exact rotation, attached to tcp_pose).
    pub tcp_pose_attachment: &'a [u8; 72],
    pub tcp_twist: &'a [u8],
}

/// The simulated robot and what the node keeps about the states it published.
pub struct PlantCore {
    pub plant: Plant,
    /// The nominal model of the safe command's gravity compensation.
    nominal: Model,
    data: Data,
    names: Vec<String>,
    pub mode: Mode,
    /// The current state's stamp (ns).
    pub stamp_ns: i64,
    /// (stamp, when published) of recent states, oldest first.
    history: VecDeque<(i64, Instant)>,
    /// State published → command answering it received (µs).
    pub rtt: Window,
    pub c: PlantCountersJson,
    /// Joint damping D of the safe command (N m s/rad).
    damping: f64,
    log_bad: RateLog,
    log_seq: RateLog,
    js: CdrWriter,
    pose: CdrWriter,
    twist: CdrWriter,
    attachment: [u8; 72],
}

impl PlantCore {
    pub fn new(plant: Plant, nominal: Model, mode: Mode, damping: f64) -> PlantCore {
        let names = nominal.joint_names();
        let mut core = PlantCore {
            plant,
            nominal,
            data: Data::new(),
            names,
            mode,
            stamp_ns: match mode {
                Mode::Lockstep => 0,
                Mode::Realtime => wall_ns(),
            },
            history: VecDeque::with_capacity(HISTORY),
            rtt: Window::new(RTT_WINDOW),
            c: PlantCountersJson::default(),
            damping,
            log_bad: RateLog::new(20),
            log_seq: RateLog::new(20),
            js: CdrWriter::new(),
            pose: CdrWriter::new(),
            twist: CdrWriter::new(),
            attachment: [0; 72],
        };
        core.encode_state();
        core
    }

    /// The joint names of the robot (the order of every joint array on the wire).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The current state as a JointState of the arm.
    pub fn joints(&self) -> Joints7 {
        let v = |x: &Vector7| std::array::from_fn(|i| x[i]);
        Joints7 {
            stamp: Time::from_ns(self.stamp_ns),
            position: Some(v(&self.plant.q)),
            velocity: Some(v(&self.plant.dq)),
            effort: Some(v(&self.plant.tau_applied)),
        }
    }

    /// Encodes joint_states, tcp_pose (and its attachment) and tcp_twist of the current state.
    pub fn encode_state(&mut self) {
        let stamp = Time::from_ns(self.stamp_ns);
        self.joints().encode_into(&mut self.js, "", &self.names);
        let m = self.plant.measure();
        if let Some(tcp) = m.tcp {
            encode_pose(&mut self.pose, stamp, FRAME_BASE, &tcp.p, &tcp.r);
            self.attachment = rotation_attachment(&tcp.r);
            encode_twist(&mut self.twist, stamp, FRAME_BASE, &tcp.v, &tcp.w);
        }
    }

    /// The encoded current state.
    pub fn state(&self) -> StateBytes<'_> {
        StateBytes {
            joint_states: self.js.bytes(),
            tcp_pose: self.pose.bytes(),
            tcp_pose_attachment: &self.attachment,
            tcp_twist: self.twist.bytes(),
        }
    }

    /// Notes that the current state was just published (again): the round-trip time of its command counts
    /// from the latest publication.
    pub fn published(&mut self) {
        match self.history.back_mut() {
            Some(h) if h.0 == self.stamp_ns => h.1 = Instant::now(),
            _ => {
                if self.history.len() == HISTORY {
                    self.history.pop_front();
                }
                self.history.push_back((self.stamp_ns, Instant::now()));
            }
        }
    }

    /// A reset request applied: the plant at the requested state, a new stamp, the history forgotten. The
    /// position, or why the request was refused (counted malformed).
    pub fn apply_reset(&mut self, payload: &[u8]) -> Result<Vector7, String> {
        match parse_reset(payload, &self.plant.model, &self.names) {
            Ok((pos, vel)) => {
                self.plant.reset(pos, vel);
                self.c.resets += 1;
                self.advance_stamp();
                self.encode_state();
                self.forget_history();
                Ok(pos)
            }
            Err(e) => {
                self.c.malformed += 1;
                Err(format!("bad reset request: {e}"))
            }
        }
    }

    /// Forgets the published states (after a reset).
    pub fn forget_history(&mut self) {
        self.history.clear();
    }

    /// The safe command τ = ĝ(q) − D q̇ on the nominal model, clamped to the torque limits.
    pub fn safe_torque(&mut self) -> Vector7 {
        let mut tau =
            gravity(&self.nominal, &mut self.data, &self.plant.q) - self.plant.dq * self.damping;
        if tau.iter().any(|v| !v.is_finite()) {
            tau = Vector7::zeros();
        }
        self.nominal.limits.clamp_torque(&mut tau);
        tau
    }

    /// Steps the robot with `tau`, advances the stamp and encodes the new state.
    pub fn step(&mut self, tau: &Vector7) -> Result<(), NodeError> {
        self.plant.step(tau)?;
        self.c.steps += 1;
        self.c.saturated_steps = self.plant.counters.saturated_steps;
        self.c.rate_limited_steps = self.plant.counters.rate_limited_steps;
        self.advance_stamp();
        self.encode_state();
        Ok(())
    }

    /// The stamp of a new state: simulated time in lockstep, the wall clock (strictly increasing) in
    /// realtime.
    pub fn advance_stamp(&mut self) {
        self.stamp_ns = match self.mode {
            Mode::Lockstep => Time::from_secs(self.plant.t).ns(),
            Mode::Realtime => wall_ns().max(self.stamp_ns + 1),
        };
    }

    /// A command: decoded, matched to a published state, clamped. Returns the stamp it answers, τ in the
    /// plant's joint order and the age of that state in published states (0: the latest). Malformed and
    /// unmatched commands are counted (and the first 20 of each kind logged) and give None.
    pub fn accept_command(&mut self, bytes: &[u8]) -> Option<(i64, Vector7, usize)> {
        self.accept_command_at(bytes, Instant::now())
    }

    /// [`PlantCore::accept_command`] of a command that arrived at `arrived` (the round-trip time ends there).
    pub fn accept_command_at(
        &mut self,
        bytes: &[u8],
        arrived: Instant,
    ) -> Option<(i64, Vector7, usize)> {
        let (stamp, mut tau) = match parse_command(bytes, &self.names) {
            Ok(v) => v,
            Err(e) => {
                self.c.malformed += 1;
                self.log_bad
                    .log(NODE, || format!("malformed command dropped: {e}"));
                return None;
            }
        };
        let current = self.stamp_ns;
        let Some(pos) = self.history.iter().rposition(|h| h.0 == stamp) else {
            self.c.out_of_sequence += 1;
            self.log_seq.log(NODE, || {
                format!(
                    "command for stamp {stamp} ns dropped: it answers no recent state (current {current} ns)"
                )
            });
            return None;
        };
        let age = self.history.len() - 1 - pos;
        if self.mode == Mode::Lockstep && age != 0 {
            self.c.out_of_sequence += 1;
            self.log_seq.log(NODE, || {
                format!("command for stamp {stamp} ns dropped: the current state is {current} ns")
            });
            return None;
        }
        let published = self.history[pos].1;
        self.rtt
            .push(arrived.saturating_duration_since(published).as_secs_f64() * 1e6);
        if self.plant.model.limits.clamp_torque(&mut tau) {
            self.c.clamped += 1;
        }
        self.c.commands += 1;
        Some((stamp, tau, age))
    }
}

/// A command decoded and checked: the stamp it answers and τ in the plant's joint order.
pub fn parse_command(bytes: &[u8], names: &[String]) -> Result<(i64, Vector7), CommandError> {
    let m = Joints7::decode(bytes, names)?;
    let effort = m.effort.ok_or(CommandError::NoEffort)?;
    let tau = Vector7::from(effort);
    if let Some(i) = (0..NJ).find(|&i| !tau[i].is_finite()) {
        return Err(CommandError::NotFinite {
            joint: i + 1,
            value: tau[i],
        });
    }
    Ok((m.stamp.ns(), tau))
}

/// A command that is not seven finite torques.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    #[error(transparent)]
    Joints(#[from] crate::msgs::JointsError),
    #[error("effort has 0 entries, expected {NJ}")]
    NoEffort,
    #[error("torque of joint {joint} is not finite ({value})")]
    NotFinite { joint: usize, value: f64 },
}

/// The reset request: position (7, inside the limits), velocity (empty or 7).
pub fn parse_reset(
    bytes: &[u8],
    model: &Model,
    names: &[String],
) -> Result<(Vector7, Vector7), ResetError> {
    let m = Joints7::decode(bytes, names)?;
    let q = Vector7::from(m.position.ok_or(ResetError::NoPosition)?);
    let dq = m.velocity.map_or(Vector7::zeros(), Vector7::from);
    if q.iter().chain(dq.iter()).any(|v| !v.is_finite()) {
        return Err(ResetError::NotFinite);
    }
    if let Some((i, v)) = model.first_outside_limits(&q) {
        return Err(ResetError::OutsideLimits {
            joint: i + 1,
            value: v,
        });
    }
    Ok((q, dq))
}

/// A reset request the plant cannot take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResetError {
    #[error(transparent)]
    Joints(#[from] crate::msgs::JointsError),
    #[error("position has 0 entries, expected {NJ}")]
    NoPosition,
    #[error("position and velocity must be finite")]
    NotFinite,
    #[error("joint {joint} at {value} rad is outside its limits")]
    OutsideLimits { joint: usize, value: f64 },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, JointState};

    fn names() -> Vec<String> {
        Model::panda().joint_names()
    }

    #[test]
    fn commands_are_checked_and_reordered_by_name() {
        let mut m = JointState {
            header: Header {
                stamp: Time::from_ns(5_000_000),
                frame_id: String::new(),
            },
            name: names(),
            effort: (0..7).map(|i| i as f64).collect(),
            ..Default::default()
        };
        let (stamp, tau) = parse_command(&m.encode(), &names()).unwrap();
        assert_eq!(stamp, 5_000_000);
        assert_eq!(tau[6], 6.0);
        m.name.reverse();
        let (_, tau) = parse_command(&m.encode(), &names()).unwrap();
        assert_eq!(tau[0], 6.0);
        m.name[0] = "elbow".into();
        assert!(parse_command(&m.encode(), &names())
            .unwrap_err()
            .to_string()
            .contains("elbow"));
        m.name.clear();
        m.effort[2] = f64::NAN;
        assert!(parse_command(&m.encode(), &names())
            .unwrap_err()
            .to_string()
            .contains("joint 3"));
        m.effort.pop();
        assert!(parse_command(&m.encode(), &names()).is_err());
        assert!(parse_command(b"\x00\x01\x00\x00garbage", &names()).is_err());
    }

    #[test]
    fn reset_requests_must_be_inside_the_limits() {
        let model = Model::panda();
        let mut m = JointState {
            position: model.ready.as_slice().to_vec(),
            ..Default::default()
        };
        assert!(parse_reset(&m.encode(), &model, &names()).is_ok());
        m.position[3] = 1.0;
        assert!(parse_reset(&m.encode(), &model, &names())
            .unwrap_err()
            .to_string()
            .contains("joint 4"));
        m.position.pop();
        assert!(parse_reset(&m.encode(), &model, &names()).is_err());
    }
}
