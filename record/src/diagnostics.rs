//! The one JSON form of a tick's diagnostics (schema `tspvc.Diagnostics`): what the MCAP recordings write on
//! their diagnostics channel and what the bridge's controller node publishes on `diagnostics`, from the
//! same struct. ±∞ bounds are `null`; the quaternion is (x, y, z, w) with w ≥ 0.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use tspvc_controller::controller::{Command, Phase, StepStatus};
use tspvc_controller::geometry::xyzw;

/// What the controller is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Moving in joint space from where the arm is to the planned start (against a plant that refused reset).
    Approach,
    /// Following the path (the controller's own settling, path and done phases).
    Path,
}

/// A time as Foxglove's JSON schemas write it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct JsonTime {
    pub sec: i64,
    pub nsec: u32,
}

impl JsonTime {
    /// From nanoseconds (negative values count back from 0).
    pub fn from_ns(ns: i64) -> JsonTime {
        JsonTime {
            sec: ns.div_euclid(1_000_000_000),
            nsec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
}

/// `{x, y, z}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Xyz {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<&Vector3<f64>> for Xyz {
    fn from(v: &Vector3<f64>) -> Xyz {
        Xyz {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

impl From<&Xyz> for Vector3<f64> {
    fn from(v: &Xyz) -> Vector3<f64> {
        Vector3::new(v.x, v.y, v.z)
    }
}

/// `{x, y, z, w}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Xyzw {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl From<[f64; 4]> for Xyzw {
    fn from(q: [f64; 4]) -> Xyzw {
        Xyzw {
            x: q[0],
            y: q[1],
            z: q[2],
            w: q[3],
        }
    }
}

impl Xyzw {
    /// The unit quaternion of a rotation matrix, w ≥ 0.
    pub fn of_rotation(r: &Matrix3<f64>) -> Xyzw {
        Xyzw::from(xyzw(r))
    }

    pub fn to_array(self) -> [f64; 4] {
        [self.x, self.y, self.z, self.w]
    }
}

/// The diagnostics of one controller tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticsMsg {
    /// The instant of the tick: in a recording the run time, on the network the stamp of the state the tick
    /// answers (= the command's stamp).
    pub timestamp: JsonTime,
    pub stage: Stage,
    /// The controller's phase (settling, path, done); `settling` during the approach.
    pub phase: Phase,
    /// "ok", or why the tick failed.
    pub status: Cow<'static, str>,
    /// Path clock (s), 0 while settling.
    pub t: f64,
    pub s: f64,
    pub s_dot: f64,
    pub s_ddot: f64,
    pub gamma: f64,
    /// Bounds of s̈ from the torque limits; null when unbounded (no PVC, or outside the path phase).
    pub s_ddot_min: Option<f64>,
    pub s_ddot_max: Option<f64>,
    /// The look-ahead's cap on s̈; null when none.
    pub s_ddot_cap: Option<f64>,
    pub feasible: bool,
    pub s_dot_r: f64,
    pub s_ddot_r: f64,
    /// Desired TCP position (m) and orientation R_d(s) (unit quaternion), base frame.
    pub p_d: Xyz,
    pub q_d: Xyzw,
    pub position_error: f64,
    pub angle_error: f64,
    pub torque_excess: f64,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The text of a tick's status (allocated only for a failed tick).
pub fn status_text(s: &StepStatus) -> Cow<'static, str> {
    match s {
        StepStatus::Ok => Cow::Borrowed("ok"),
        StepStatus::InvalidMeasurement(f) => Cow::Owned(format!("invalid measurement: {f}")),
        StepStatus::Singular => Cow::Borrowed("singular"),
    }
}

impl DiagnosticsMsg {
    /// The diagnostics of a command at `stamp_ns`; `r_d` is the desired orientation R_d(s).
    pub fn new(stamp_ns: i64, stage: Stage, cmd: &Command, r_d: &Matrix3<f64>) -> DiagnosticsMsg {
        let d = &cmd.diag;
        DiagnosticsMsg {
            timestamp: JsonTime::from_ns(stamp_ns),
            stage,
            phase: d.phase,
            status: status_text(&cmd.status),
            t: d.t,
            s: d.s,
            s_dot: d.s_dot,
            s_ddot: d.s_ddot,
            gamma: d.gamma,
            s_ddot_min: finite(d.s_ddot_min),
            s_ddot_max: finite(d.s_ddot_max),
            s_ddot_cap: finite(d.s_ddot_cap),
            feasible: d.feasible,
            s_dot_r: d.s_dot_r,
            s_ddot_r: d.s_ddot_r,
            p_d: Xyz::from(&d.p_d),
            q_d: Xyzw::of_rotation(r_d),
            position_error: d.position_error,
            angle_error: d.angle_error,
            torque_excess: d.torque_excess,
        }
    }

    /// Writes the JSON form into `buf` (cleared first). With a buffer of enough capacity (1 KiB is) this
    /// allocates nothing: the bridge's controller node does it every tick.
    pub fn write_json(&self, buf: &mut Vec<u8>) -> Result<(), serde_json::Error> {
        buf.clear();
        serde_json::to_writer(buf, self)
    }
}
