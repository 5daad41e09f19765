//! `controller --fmu FILE`: any FMI 2.0 Co-Simulation FMU as the node's control law, hosted with
//! this crate. Its inputs and outputs are mapped to the state and the command by variable name, so the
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

use crate::api::{status_name, Status, Vr, OK, WARNING};
use crate::description::Var;
use crate::error::{one_line, HostError};
use crate::fmu::Fmu;
use crate::instance::Instance;
use nalgebra::Vector3;
use std::path::Path;
use tspvc_controller::controller::{Command, Diagnostics, Measurement, Phase, StepStatus};
use tspvc_controller::geometry::{angle_between, rotation_from_wxyz, wxyz};
use tspvc_controller::law::{ControlLaw, LawError};
use tspvc_controller::model::{Vector7, NJ};

/// A parameter value from the node's options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamValue {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    /// For a String parameter only.
    Text(&'static str),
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
    inst: Option<Instance>,
    fmu: Fmu,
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
    /// The first warning of a step, until [`FmuLaw::take_warning`] takes it.
    first_warning: Option<String>,
    /// The parameters set at load, as `name = value`.
    parameters_set: Vec<String>,
    /// Initialised and not failed: fmi2Terminate is due before fmi2FreeInstance.
    running: bool,
    failed: Option<String>,
}

fn bad(s: Status) -> bool {
    s != OK && s != WARNING
}

impl FmuLaw {
    /// Loads the FMU (an `.fmu` file or an unpacked folder), instantiates it, sets the parameters it has by
    /// name, initialises it and reads `q_start` and `T_nom`; `dt` is the communication step size.
    pub fn load(
        path: &Path,
        params: &[(&str, ParamValue)],
        dt: f64,
        measured_pose: bool,
    ) -> Result<FmuLaw, HostError> {
        let fmu = Fmu::open(path)?;
        let name = format!("{} ({})", path.display(), fmu.model_identifier());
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
            first_warning: None,
            parameters_set: Vec::new(),
            running: false,
            failed: None,
        };
        // On an error `law` is dropped, which frees the instance (and then the FMU).
        law.init(params)?;
        Ok(law)
    }

    /// The parameters set at load, as `name = value` (those the FMU has of the ones given).
    pub fn parameters_set(&self) -> &[String] {
        &self.parameters_set
    }

    /// The first warning an `fmi2DoStep` returned, once (a node reports it; later ones are not kept).
    pub fn take_warning(&mut self) -> Option<String> {
        self.first_warning.take()
    }

    fn inst(&self) -> Result<&Instance, HostError> {
        self.inst.as_ref().ok_or(HostError::NotInstantiated)
    }

    /// `Ok` unless `s` is fmi2Discard, fmi2Error or fmi2Fatal; the call is named (`what`) only then, so a
    /// call that succeeds allocates nothing.
    fn call(&self, s: Status, what: impl FnOnce() -> String) -> Result<(), HostError> {
        if bad(s) {
            let reason = self.inst.as_ref().map(|i| i.reason()).unwrap_or_default();
            return Err(HostError::Call {
                call: what(),
                status: status_name(s),
                reason: one_line(&reason),
            });
        }
        Ok(())
    }

    /// The VRs of an input vector, when the FMU has it; it must be Real.
    fn real_vrs(&self, name: &str, n: usize) -> Result<Option<Vec<Vr>>, HostError> {
        let fmu = &self.fmu;
        let vrs = fmu.vrs_if_any(name, n)?;
        if vrs.is_some() {
            for i in 1..=n {
                let v = fmu.var(&format!("{name}[{i}]"))?;
                if v.ty != "Real" {
                    return Err(HostError::WrongType {
                        name: v.name.clone(),
                        ty: v.ty.clone(),
                        expected: "Real",
                    });
                }
            }
        }
        Ok(vrs)
    }

    fn set_param(&self, name: &str, value: ParamValue) -> Result<Option<String>, HostError> {
        let fmu = &self.fmu;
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
            ParamValue::Text(t) => {
                if v.ty != "String" {
                    return Ok(None);
                }
                let s = inst.set_string(&[v.vr], &[t]);
                self.call(s, || format!("fmi2SetString({name})"))?;
                return Ok(Some(format!("{name} = \"{t}\"")));
            }
        };
        let s = match v.ty.as_str() {
            "Real" => inst.set_real(&[v.vr], &[num]),
            "Integer" => {
                if num.fract() != 0.0 || num.abs() > i32::MAX as f64 {
                    return Err(HostError::BadValue {
                        name: format!("parameter {name}"),
                        value: num.to_string(),
                        expected: "an Integer",
                    });
                }
                inst.set_integer(&[v.vr], &[num as i32])
            }
            "Boolean" => inst.set_boolean(&[v.vr], &[b]),
            _ => return Ok(None),
        };
        self.call(s, || format!("fmi2Set{}({name})", v.ty))?;
        Ok(Some(match v.ty.as_str() {
            "Boolean" => format!("{name} = {b}"),
            _ => format!("{name} = {num}"),
        }))
    }

    /// A scalar as a number, whatever its type (Boolean: 0 or 1); allocates nothing unless it fails.
    fn get_number(&self, v: &Var) -> Result<f64, HostError> {
        let inst = self.inst()?;
        let what = || format!("fmi2Get{}({})", v.ty, v.name);
        match v.ty.as_str() {
            "Real" => {
                let (s, x) = inst.get_real1(v.vr);
                self.call(s, what)?;
                Ok(x)
            }
            "Integer" => {
                let (s, x) = inst.get_integer1(v.vr);
                self.call(s, what)?;
                Ok(x as f64)
            }
            "Boolean" => {
                let (s, x) = inst.get_boolean1(v.vr);
                self.call(s, what)?;
                Ok(if x { 1.0 } else { 0.0 })
            }
            other => Err(HostError::WrongType {
                name: v.name.clone(),
                ty: other.to_owned(),
                expected: "a number",
            }),
        }
    }

    fn init(&mut self, params: &[(&str, ParamValue)]) -> Result<(), HostError> {
        let fmu = self.fmu.clone();
        // The outputs and inputs first: a missing tau is reported before any work.
        let tau = match self.real_vrs("tau", NJ)? {
            Some(vrs) => vrs,
            None => fmu.vrs("tau", NJ)?,
        };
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
        self.call(inst.setup(0.0, None), || "fmi2SetupExperiment".to_owned())?;
        self.call(inst.enter_init(), || {
            "fmi2EnterInitializationMode".to_owned()
        })?;
        self.call(inst.exit_init(), || "fmi2ExitInitializationMode".to_owned())?;
        if let Some(vrs) = fmu.vrs_if_any("q_start", NJ)? {
            let (s, v) = inst.get_real(&vrs);
            self.call(s, || "fmi2GetReal(q_start)".to_owned())?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err(HostError::NotFinite {
                    what: format!("q_start = {v:?}"),
                    at: String::new(),
                });
            }
            self.q_start = Some(Vector7::from_column_slice(&v));
        }
        if let Some(v) = fmu.find("T_nom") {
            let t = self.get_number(v)?;
            self.t_nom = (t.is_finite() && t > 0.0).then_some(t);
        }
        self.running = true;
        self.parameters_set = set;
        Ok(())
    }

    fn tick(&mut self, m: &Measurement) -> Result<Command, HostError> {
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
                return Err(HostError::NoTcp);
            };
            let q = wxyz(&t.r);
            let groups: [&[f64]; 4] = [t.p.as_slice(), &q, t.v.as_slice(), t.w.as_slice()];
            for (g, vals) in self.in_tcp.iter().zip(groups) {
                if g.is_some() {
                    put(&mut self.in_buf, vals);
                }
            }
        }
        let inst = self.inst.as_ref().ok_or(HostError::NotInstantiated)?;
        self.call(inst.set_real(&self.in_vrs, &self.in_buf), || {
            "fmi2SetReal(inputs)".to_owned()
        })?;
        let t = self.time;
        let s = inst.do_step(t, self.dt);
        self.call(s, || format!("fmi2DoStep(t = {t})"))?;
        if s == WARNING && !self.warned {
            self.warned = true;
            self.first_warning = Some(
                inst.logs()
                    .into_iter()
                    .rev()
                    .find(|r| r.status == WARNING)
                    .map(|r| one_line(&r.text))
                    .unwrap_or_default(),
            );
        }
        self.time = t + self.dt;
        let s = inst.get_real_into(&self.out_vrs, &mut self.out_buf);
        self.call(s, || "fmi2GetReal(outputs)".to_owned())?;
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
                    rotation_from_wxyz(&[o[i], o[i + 1], o[i + 2], o[i + 3]], "quat_d")
                        .map_or(f64::NAN, |r_d| angle_between(&r_d, &tcp.r))
                });
                (ep, ea)
            }
            None => (0.0, 0.0),
        };
        let tau = Vector7::from_column_slice(&o[..NJ]);
        if tau.iter().any(|x| !x.is_finite()) {
            return Err(HostError::NotFinite {
                what: format!("the FMU's tau {:?}", tau.as_slice()),
                at: format!(" at t = {t}"),
            });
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
                // The FMU outputs the saturated torque and the law's excess, not the law's torque.
                saturated: d(6, 0.0) > 0.0,
                tau_law: tau,
                s_ddot_cap: bound(d(10, f64::INFINITY)),
                // Not among the FMU's outputs.
                rate_clipped: false,
            },
        })
    }
}

impl ControlLaw for FmuLaw {
    fn step(&mut self, m: &Measurement) -> Result<Command, LawError> {
        if let Some(e) = &self.failed {
            return Err(Box::new(HostError::Failed {
                name: self.name.clone(),
                message: e.clone(),
            }));
        }
        self.tick(m).map_err(|e| {
            self.failed = Some(e.to_string());
            self.running = false;
            Box::new(HostError::Law {
                name: self.name.clone(),
                source: Box::new(e),
            }) as LawError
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
    }
}
