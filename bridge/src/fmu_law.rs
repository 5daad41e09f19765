//! `controller --fmu FILE`: any FMI 2.0 Co-Simulation FMU as the node's control law, hosted with
//! [`crate::fmu_host`]. Its inputs and outputs are mapped to the state and the command by variable name, so the
//! FMU that runs in fmpy runs on the network unchanged:
//!
//! - parameters, set where the FMU has them (others skipped): `controller`, `pvc`, `k_gamma`,
//!   `model_length_scale`, `measured_pose`, `dt`, from the node's options;
//! - after initialisation: `q_start[1..7]` (the reset request and the approach target) and `T_nom`, when
//!   present;
//! - inputs each tick, where present: `q[1..7]`, `dq[1..7]`, and with the measured TCP `p_e[1..3]`,
//!   `quat_e[1..4]` (w, x, y, z; w ≥ 0), `v_e[1..3]`, `w_e[1..3]`; then `fmi2DoStep(t, dt)`;
//! - outputs: `tau[1..7]` (required) and the diagnostics it has: `s`, `s_dot`, `s_ddot`, `gamma`,
//!   `s_ddot_min`, `s_ddot_max` (±1e300 or beyond = unbounded), `feasible`, `phase` (0 settling, 1 path,
//!   2 done), `p_d[1..3]`, `quat_d[1..4]`, `torque_excess`, `t_end` (0 = not yet), `s_dot_r`, `s_ddot_r`,
//!   `s_ddot_cap` (the look-ahead's cap, ±1e300 = none).
//!
//! A status fmi2Discard, fmi2Error or fmi2Fatal of any call is an error carrying the FMU's logged reason; the
//! node then stops commanding. Nothing here panics.

use crate::controller_node::ControlLaw;
use crate::fmu_host::{Fmu, Instance, Status, Var, Vr, OK, WARNING};
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};
use std::path::Path;
use tspvc::controller::{Command, Diagnostics, Measurement, Phase, StepStatus};
use tspvc::model::{Vector7, NJ};

/// A parameter value from the node's options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamValue {
    Real(f64),
    Integer(i64),
    Boolean(bool),
}

/// The diagnostics read (with τ, in one `fmi2GetReal`) when the FMU has them as Reals.
const DIAG_REALS: [&str; 11] = [
    "s",
    "s_dot",
    "s_ddot",
    "gamma",
    "s_ddot_min",
    "s_ddot_max",
    "torque_excess",
    "t_end",
    "s_dot_r",
    "s_ddot_r",
    "s_ddot_cap",
];

/// Where each output sits in the buffer of one `fmi2GetReal` call (None: the FMU lacks it).
#[derive(Default)]
struct Slots {
    diag: [Option<usize>; 11],
    p_d: Option<usize>,
    quat_d: Option<usize>,
}

/// The FMU as a [`ControlLaw`].
pub struct FmuLaw {
    /// Dropped before the FMU it borrows (see `Drop`).
    inst: Option<Instance<'static>>,
    fmu: *mut Fmu,
    /// What is hosted, for messages: the path and the model identifier.
    pub name: String,
    dt: f64,
    time: f64,
    measured_pose: bool,
    in_q: Option<Vec<Vr>>,
    in_dq: Option<Vec<Vr>>,
    in_tcp: [Option<Vec<Vr>>; 4],
    in_vrs: Vec<Vr>,
    in_buf: Vec<f64>,
    out_vrs: Vec<Vr>,
    out_buf: Vec<f64>,
    slots: Slots,
    /// `feasible` and `phase`, of any numeric type (usually Boolean and Integer), read one by one.
    feasible: Option<Var>,
    phase_var: Option<Var>,
    /// The planned start the FMU reports (`q_start[1..7]`), and its `T_nom`.
    pub q_start: Option<Vector7>,
    pub t_nom: Option<f64>,
    phase: Phase,
    t_end: Option<f64>,
    infeasible: u64,
    warned: bool,
    /// Initialised and not failed: fmi2Terminate is due before fmi2FreeInstance.
    running: bool,
    failed: Option<String>,
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn bad(s: Status) -> bool {
    s != OK && s != WARNING
}

/// The unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix.
fn wxyz(r: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

fn status_name(s: Status) -> &'static str {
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

impl FmuLaw {
    /// Loads the FMU (an `.fmu` file or an unpacked folder), instantiates it, sets the parameters it has by
    /// name, initialises it and reads `q_start` and `T_nom`; `dt` is the communication step size.
    pub fn load(
        path: &Path,
        params: &[(&str, ParamValue)],
        dt: f64,
        measured_pose: bool,
    ) -> Result<FmuLaw, String> {
        let fmu = Fmu::open(path).map_err(|e| one_line(&e))?;
        let name = format!("{} ({})", path.display(), fmu.model_identifier);
        let fmu = Box::into_raw(Box::new(fmu));
        let mut law = FmuLaw {
            inst: None,
            fmu,
            name,
            dt,
            time: 0.0,
            measured_pose,
            in_q: None,
            in_dq: None,
            in_tcp: [None, None, None, None],
            in_vrs: Vec::new(),
            in_buf: Vec::new(),
            out_vrs: Vec::new(),
            out_buf: Vec::new(),
            slots: Slots::default(),
            feasible: None,
            phase_var: None,
            q_start: None,
            t_nom: None,
            phase: Phase::Settling,
            t_end: None,
            infeasible: 0,
            warned: false,
            running: false,
            failed: None,
        };
        // On an error `law` is dropped, which frees the instance and then the FMU.
        law.init(params).map_err(|e| one_line(&e))?;
        Ok(law)
    }

    fn fmu(&self) -> &'static Fmu {
        // SAFETY: `self.fmu` comes from Box::into_raw in `load` and is freed only in `Drop`, after the
        // instance (the only other borrower) is gone; the reference never outlives `self` in use.
        unsafe { &*self.fmu }
    }

    fn inst(&self) -> Result<&Instance<'static>, String> {
        self.inst
            .as_ref()
            .ok_or_else(|| "the FMU is not instantiated".to_string())
    }

    fn call(&self, what: &str, s: Status) -> Result<(), String> {
        if bad(s) {
            let reason = self.inst.as_ref().map(|i| i.reason()).unwrap_or_default();
            return Err(format!(
                "{what} returned {}: {}",
                status_name(s),
                one_line(&reason)
            ));
        }
        Ok(())
    }

    /// The VRs of an input vector, when the FMU has it; it must be Real.
    fn real_vrs(&self, name: &str, n: usize) -> Result<Option<Vec<Vr>>, String> {
        let fmu = self.fmu();
        let vrs = fmu.vrs_if_any(name, n)?;
        if vrs.is_some() {
            for i in 1..=n {
                let v = fmu.var(&format!("{name}[{i}]"))?;
                if v.ty != "Real" {
                    return Err(format!("{} is {}, expected Real", v.name, v.ty));
                }
            }
        }
        Ok(vrs)
    }

    fn set_param(&self, name: &str, value: ParamValue) -> Result<Option<String>, String> {
        let fmu = self.fmu();
        let Some(v) = fmu.find(name) else {
            return Ok(None);
        };
        if v.causality != "parameter" {
            return Ok(None);
        }
        let inst = self.inst()?;
        let (num, b) = match value {
            ParamValue::Real(x) => (x, x != 0.0),
            ParamValue::Integer(i) => (i as f64, i != 0),
            ParamValue::Boolean(b) => (if b { 1.0 } else { 0.0 }, b),
        };
        let s = match v.ty.as_str() {
            "Real" => inst.set_real(&[v.vr], &[num]),
            "Integer" => {
                if num.fract() != 0.0 || num.abs() > i32::MAX as f64 {
                    return Err(format!(
                        "parameter {name} is an Integer, but the option's value is {num}"
                    ));
                }
                inst.set_integer(&[v.vr], &[num as i32])
            }
            "Boolean" => inst.set_boolean(&[v.vr], &[b]),
            _ => return Ok(None),
        };
        self.call(&format!("fmi2Set{}({name})", v.ty), s)?;
        Ok(Some(match v.ty.as_str() {
            "Boolean" => format!("{name} = {b}"),
            _ => format!("{name} = {num}"),
        }))
    }

    /// A scalar as a number, whatever its type (Boolean: 0 or 1).
    fn get_number(&self, v: &Var) -> Result<f64, String> {
        let inst = self.inst()?;
        let what = format!("fmi2Get{}({})", v.ty, v.name);
        match v.ty.as_str() {
            "Real" => {
                let (s, x) = inst.get_real(&[v.vr]);
                self.call(&what, s)?;
                Ok(x[0])
            }
            "Integer" => {
                let (s, x) = inst.get_integer(&[v.vr]);
                self.call(&what, s)?;
                Ok(x[0] as f64)
            }
            "Boolean" => {
                let (s, x) = inst.get_boolean(&[v.vr]);
                self.call(&what, s)?;
                Ok(if x[0] { 1.0 } else { 0.0 })
            }
            other => Err(format!("{} is {other}, expected a number", v.name)),
        }
    }

    fn init(&mut self, params: &[(&str, ParamValue)]) -> Result<(), String> {
        let fmu = self.fmu();
        // The outputs and inputs first: a missing tau is reported before any work.
        let tau = fmu.vrs("tau", NJ)?;
        for i in 1..=NJ {
            let v = fmu.var(&format!("tau[{i}]"))?;
            if v.ty != "Real" {
                return Err(format!("{} is {}, expected Real", v.name, v.ty));
            }
        }
        self.out_vrs = tau;
        for (k, name) in DIAG_REALS.iter().enumerate() {
            if let Some(v) = fmu.find(name).filter(|v| v.ty == "Real") {
                self.slots.diag[k] = Some(self.out_vrs.len());
                self.out_vrs.push(v.vr);
            }
        }
        if let Some(vrs) = self.real_vrs("p_d", 3)? {
            self.slots.p_d = Some(self.out_vrs.len());
            self.out_vrs.extend(vrs);
        }
        if let Some(vrs) = self.real_vrs("quat_d", 4)? {
            self.slots.quat_d = Some(self.out_vrs.len());
            self.out_vrs.extend(vrs);
        }
        self.out_buf = vec![0.0; self.out_vrs.len()];
        self.feasible = fmu.find("feasible").cloned();
        self.phase_var = fmu.find("phase").cloned();
        self.in_q = self.real_vrs("q", NJ)?;
        self.in_dq = self.real_vrs("dq", NJ)?;
        if self.measured_pose {
            self.in_tcp = [
                self.real_vrs("p_e", 3)?,
                self.real_vrs("quat_e", 4)?,
                self.real_vrs("v_e", 3)?,
                self.real_vrs("w_e", 3)?,
            ];
        }
        for g in [&self.in_q, &self.in_dq]
            .into_iter()
            .chain(self.in_tcp.iter())
            .flatten()
        {
            self.in_vrs.extend_from_slice(g);
        }
        self.in_buf = vec![0.0; self.in_vrs.len()];

        let inst = fmu.instantiate("controller", false)?;
        self.inst = Some(inst);
        let mut set = Vec::new();
        for &(name, value) in params {
            if let Some(s) = self.set_param(name, value)? {
                set.push(s);
            }
        }
        let inst = self.inst()?;
        self.call("fmi2SetupExperiment", inst.setup(0.0, None))?;
        self.call("fmi2EnterInitializationMode", inst.enter_init())?;
        self.call("fmi2ExitInitializationMode", inst.exit_init())?;
        if let Some(vrs) = fmu.vrs_if_any("q_start", NJ)? {
            let (s, v) = inst.get_real(&vrs);
            self.call("fmi2GetReal(q_start)", s)?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err(format!("q_start = {v:?} is not finite"));
            }
            self.q_start = Some(Vector7::from_column_slice(&v));
        }
        if let Some(v) = fmu.find("T_nom") {
            let t = self.get_number(v)?;
            self.t_nom = (t.is_finite() && t > 0.0).then_some(t);
        }
        self.running = true;
        eprintln!(
            "tspvc-bridge controller: FMU {}: parameters set: {}",
            self.name,
            if set.is_empty() {
                "none".to_string()
            } else {
                set.join(", ")
            }
        );
        Ok(())
    }

    fn tick(&mut self, m: &Measurement) -> Result<Command, String> {
        let mut k = 0;
        let mut put = |buf: &mut Vec<f64>, vals: &[f64]| {
            buf[k..k + vals.len()].copy_from_slice(vals);
            k += vals.len();
        };
        if self.in_q.is_some() {
            put(&mut self.in_buf, m.q.as_slice());
        }
        if self.in_dq.is_some() {
            put(&mut self.in_buf, m.dq.as_slice());
        }
        if self.in_tcp.iter().any(Option::is_some) {
            let Some(t) = &m.tcp else {
                return Err("the FMU takes the measured TCP, but the state has none".into());
            };
            let q = wxyz(&t.r);
            let groups: [&[f64]; 4] = [t.p.as_slice(), &q, t.v.as_slice(), t.w.as_slice()];
            for (g, vals) in self.in_tcp.iter().zip(groups) {
                if g.is_some() {
                    put(&mut self.in_buf, vals);
                }
            }
        }
        let inst = self
            .inst
            .as_ref()
            .ok_or_else(|| "the FMU is not instantiated".to_string())?;
        self.call(
            "fmi2SetReal(inputs)",
            inst.set_real(&self.in_vrs, &self.in_buf),
        )?;
        let t = self.time;
        let s = inst.do_step(t, self.dt);
        self.call(&format!("fmi2DoStep(t = {t})"), s)?;
        if s == WARNING && !self.warned {
            self.warned = true;
            let w = inst
                .logs()
                .into_iter()
                .rev()
                .find(|r| r.status == WARNING)
                .map(|r| one_line(&r.text))
                .unwrap_or_default();
            eprintln!("tspvc-bridge controller: FMU warning (reported once): {w}");
        }
        self.time = t + self.dt;
        let s = inst.get_real_into(&self.out_vrs, &mut self.out_buf);
        self.call("fmi2GetReal(outputs)", s)?;
        let feasible = match &self.feasible {
            Some(f) => self.get_number(f)? != 0.0,
            None => true,
        };
        let phase_code = match &self.phase_var {
            Some(p) => Some(self.get_number(p)?),
            None => None,
        };
        // The log is kept only for the reason of a failure: drop what the step logged.
        let _ = inst.take_logs();
        let o = &self.out_buf;
        let d = |k: usize, default: f64| self.slots.diag[k].map_or(default, |i| o[i]);
        let bound = |x: f64| {
            if x >= 1e300 {
                f64::INFINITY
            } else if x <= -1e300 {
                f64::NEG_INFINITY
            } else {
                x
            }
        };
        let t_end = d(7, 0.0);
        let t_end = (t_end > 0.0).then_some(t_end);
        let phase = match phase_code.map(|c| c.round() as i64) {
            Some(0) => Phase::Settling,
            Some(2) => Phase::Done,
            Some(_) => Phase::Path,
            None if t_end.is_some() => Phase::Done,
            None => Phase::Path,
        };
        let p_d = self
            .slots
            .p_d
            .map_or(Vector3::zeros(), |i| Vector3::new(o[i], o[i + 1], o[i + 2]));
        let (position_error, angle_error) = match &m.tcp {
            Some(tcp) => {
                let ep = if self.slots.p_d.is_some() {
                    (p_d - tcp.p).norm()
                } else {
                    0.0
                };
                let ea = self.slots.quat_d.map_or(0.0, |i| {
                    let qd = UnitQuaternion::from_quaternion(Quaternion::new(
                        o[i],
                        o[i + 1],
                        o[i + 2],
                        o[i + 3],
                    ));
                    let qe = UnitQuaternion::from_rotation_matrix(
                        &Rotation3::from_matrix_unchecked(tcp.r),
                    );
                    let e = qd.inverse() * qe;
                    2.0 * e.imag().norm().atan2(e.w.abs())
                });
                (ep, ea)
            }
            None => (0.0, 0.0),
        };
        let tau = Vector7::from_column_slice(&o[..NJ]);
        if tau.iter().any(|x| !x.is_finite()) {
            return Err(format!("the FMU's tau is not finite at t = {t}: {tau:?}"));
        }
        if !feasible {
            self.infeasible += 1;
        }
        self.phase = phase;
        self.t_end = t_end;
        Ok(Command {
            tau,
            status: StepStatus::Ok,
            diag: Diagnostics {
                t,
                s: d(0, 0.0),
                s_dot: d(1, 0.0),
                s_ddot: d(2, 0.0),
                gamma: d(3, 1.0),
                s_ddot_min: bound(d(4, f64::NEG_INFINITY)),
                s_ddot_max: bound(d(5, f64::INFINITY)),
                feasible,
                phase,
                s_dot_r: d(8, 0.0),
                s_ddot_r: d(9, 0.0),
                p_d,
                position_error,
                angle_error,
                torque_excess: d(6, 0.0),
                s_ddot_cap: bound(d(10, f64::INFINITY)),
            },
        })
    }
}

impl ControlLaw for FmuLaw {
    fn step(&mut self, m: &Measurement) -> Result<Command, String> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        self.tick(m).map_err(|e| {
            let e = format!("FMU {}: {}", self.name, one_line(&e));
            self.failed = Some(e.clone());
            self.running = false;
            e
        })
    }
    fn phase(&self) -> Phase {
        self.phase
    }
    fn t_end(&self) -> Option<f64> {
        self.t_end
    }
    fn infeasible_ticks(&self) -> u64 {
        self.infeasible
    }
}

impl Drop for FmuLaw {
    fn drop(&mut self) {
        if let Some(inst) = self.inst.take() {
            if self.running {
                let _ = inst.terminate();
            }
            // fmi2FreeInstance.
            drop(inst);
        }
        // SAFETY: from Box::into_raw in `load`; the instance that borrowed it is gone.
        drop(unsafe { Box::from_raw(self.fmu) });
    }
}
