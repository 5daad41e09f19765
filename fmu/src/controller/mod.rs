//! The `tspvc_controller` FMU: the TS-PVC controller of [`tspvc::controller`] on a plan of
//! [`tspvc::plan`], one controller tick per communication step.
//!
//! - `fmi2ExitInitializationMode` plans (IK + TOPP) the path on the controller's model (the bundled Panda,
//!   lengths × `model_length_scale`, masses × `model_mass_scale`); so does the first get of an output or a
//!   calculated parameter (`T_nom`, `q_start`) in Initialization Mode, so that they are known there.
//! - `fmi2DoStep(t, h)` reads the inputs set before it (the plant's state at t), runs one tick and holds the
//!   command on the outputs over [t, t + h]. h must equal the control interval `dt` (1 ms by default): the
//!   controller is a sampled system with one tick per step, and any other h is rejected with the reason.
//! - Parameters take, in this order of precedence: a value set through `fmi2Set*`, the `config` file, the
//!   paper's default. `k_gamma`, `K_q` and `D_q` default to the paper's values of the chosen controller
//!   (C1: 3000, 100, 20; C2: 750, 0, 100; C3: 12, 100, 20); a get returns the value in force.
//! - `s_ddot_min`, `s_ddot_max` and `s_ddot_cap` are ±1e300 where the bound is ±∞ (no PVC, settling, done,
//!   no look-ahead).

use crate::model::{Ctx, FmuModel, ModelInfo, StepOk};
use crate::variables::*;
use crate::{finite_or_1e300, load_nominal, quat};
use nalgebra::Vector3;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tspvc::config::{ControllerConfig, Nullspace};
use tspvc::controller::{Command, Controller, Measurement, Phase, StepStatus, TcpMeasurement};
use tspvc::model::{Model, Vector7, NJ};
use tspvc::path::PathDescription;
use tspvc::plan::{Plan, PlanConfig};

/// The variables of the controller FMU (the key of each table entry).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    // Parameters.
    Controller,
    Pvc,
    Alpha,
    KGamma,
    KQ,
    DQ,
    KP,
    DP,
    KO,
    DO,
    Dt,
    ModelLengthScale,
    ModelMassScale,
    TcpOffset,
    MeasuredPose,
    LookaheadTicks,
    CircleCenter(usize),
    CircleRadius,
    Config,
    // Calculated parameters.
    TNom,
    QStart(usize),
    /// Inputs: index into the measurement vector (q, dq, p_e, quat_e, v_e, w_e; offsets [`IN_Q`] ...).
    In(usize),
    // Outputs.
    Tau(usize),
    S,
    SDot,
    SDdot,
    Gamma,
    SDdotMin,
    SDdotMax,
    SDdotCap,
    Feasible,
    Phase,
    Pd(usize),
    QuatD(usize),
    TorqueExcess,
    TEnd,
}

/// Offsets of the inputs in the measurement vector of 27 values.
pub const IN_Q: usize = 0;
pub const IN_DQ: usize = 7;
pub const IN_PE: usize = 14;
pub const IN_QUAT: usize = 17;
pub const IN_VE: usize = 21;
pub const IN_WE: usize = 24;
pub const IN_LEN: usize = 27;

/// The `[model]` table of a configuration file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelSection {
    /// A model file, relative to the configuration file's folder; the bundled Panda when absent.
    pub file: Option<PathBuf>,
    pub length_scale: f64,
    pub mass_scale: f64,
    /// TCP offset along the flange z-axis (m) before length scaling; the model file's when absent.
    pub tcp_offset: Option<f64>,
}

impl Default for ModelSection {
    fn default() -> Self {
        ModelSection {
            file: None,
            length_scale: 1.05,
            mass_scale: 1.0,
            tcp_offset: None,
        }
    }
}

/// The `config` file of the controller FMU: every table optional, every key of a table optional.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConfigFile {
    /// The controller's model and its perturbation.
    pub model: ModelSection,
    /// The controller (the keys of `tspvc::config::ControllerConfig`, as in `tspvc run --config`).
    pub controller: ControllerConfig,
    /// The planner (`tspvc::plan::PlanConfig`).
    pub plan: PlanConfig,
    /// The path (`type = "circle" | "line" | "poses"`); the paper's circle when absent.
    pub path: Option<PathDescription>,
}

impl ConfigFile {
    /// Reads and checks a configuration file; relative model files become relative to its folder.
    pub fn load(path: &Path) -> Result<ConfigFile, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read the configuration file {}: {e}", path.display()))?;
        let mut c: ConfigFile = toml::from_str(&text).map_err(|e| {
            format!(
                "configuration file {}: {}",
                path.display(),
                e.to_string().trim_end().replace('\n', " | ")
            )
        })?;
        c.controller
            .validate()
            .map_err(|e| format!("configuration file {}: {e}", path.display()))?;
        if let Some(f) = &c.model.file {
            if f.is_relative() {
                let dir = path.parent().unwrap_or(Path::new("."));
                c.model.file = Some(dir.join(f));
            }
        }
        Ok(c)
    }
}

/// Values set through `fmi2Set*` (None: not set, the file's or the default value holds).
#[derive(Clone, Debug, Default)]
struct Explicit {
    controller: Option<Nullspace>,
    pvc: Option<bool>,
    alpha: Option<f64>,
    k_gamma: Option<f64>,
    k_q: Option<f64>,
    d_q: Option<f64>,
    k_p: Option<f64>,
    d_p: Option<f64>,
    k_o: Option<f64>,
    d_o: Option<f64>,
    dt: Option<f64>,
    length_scale: Option<f64>,
    mass_scale: Option<f64>,
    tcp_offset: Option<f64>,
    measured_pose: Option<bool>,
    lookahead_ticks: Option<usize>,
    circle_center: [Option<f64>; 3],
    circle_radius: Option<f64>,
}

/// Everything a plan and a controller are built from, after precedence.
#[derive(Clone, Debug)]
struct Settings {
    ctrl: ControllerConfig,
    model_file: Option<PathBuf>,
    length_scale: f64,
    mass_scale: f64,
    tcp_offset: Option<f64>,
    path: PathDescription,
    plan: PlanConfig,
}

/// The outputs of the last tick.
#[derive(Clone, Copy, Debug)]
struct Outputs {
    tau: [f64; NJ],
    s: f64,
    s_dot: f64,
    s_ddot: f64,
    gamma: f64,
    s_ddot_min: f64,
    s_ddot_max: f64,
    s_ddot_cap: f64,
    feasible: bool,
    phase: Phase,
    p_d: [f64; 3],
    torque_excess: f64,
    t_end: f64,
}

impl Outputs {
    /// Before the first step: at rest at the path start, no torque.
    fn initial(plan: &Plan) -> Outputs {
        let p = plan.path.eval(0.0).p;
        Outputs {
            tau: [0.0; NJ],
            s: 0.0,
            s_dot: 0.0,
            s_ddot: 0.0,
            gamma: 1.0,
            s_ddot_min: f64::NEG_INFINITY,
            s_ddot_max: f64::INFINITY,
            s_ddot_cap: f64::INFINITY,
            feasible: true,
            phase: Phase::Settling,
            p_d: [p.x, p.y, p.z],
            torque_excess: 0.0,
            t_end: 0.0,
        }
    }

    fn of(cmd: &Command, t_end: Option<f64>) -> Outputs {
        let d = &cmd.diag;
        Outputs {
            tau: std::array::from_fn(|i| cmd.tau[i]),
            s: d.s,
            s_dot: d.s_dot,
            s_ddot: d.s_ddot,
            gamma: d.gamma,
            s_ddot_min: d.s_ddot_min,
            s_ddot_max: d.s_ddot_max,
            s_ddot_cap: d.s_ddot_cap,
            feasible: d.feasible,
            phase: d.phase,
            p_d: [d.p_d.x, d.p_d.y, d.p_d.z],
            torque_excess: d.torque_excess,
            t_end: t_end.unwrap_or(0.0),
        }
    }
}

/// A planned controller.
#[derive(Clone, Debug)]
struct Run {
    plan: Arc<Plan>,
    controller: Controller,
    q_start: [f64; NJ],
    dt: f64,
    measured_pose: bool,
    out: Outputs,
}

/// The controller FMU's model.
#[derive(Clone, Debug)]
pub struct ControllerFmu {
    set: Explicit,
    /// The `config` parameter as set, and the file it names.
    config_text: String,
    config: Option<ConfigFile>,
    /// The inputs: q, dq, p_e, quat_e, v_e, w_e.
    inputs: [f64; IN_LEN],
    /// The nominal model of the last model file read (file, model).
    nominal: Option<(Option<PathBuf>, Arc<Model>)>,
    run: Option<Run>,
}

fn circle_defaults() -> ([f64; 3], f64) {
    match PathDescription::paper_circle() {
        PathDescription::Circle { center, radius, .. } => (center, radius),
        _ => ([0.384, 0.0, 0.413], 0.2),
    }
}

fn phase_name(p: Phase) -> &'static str {
    match p {
        Phase::Settling => "settling",
        Phase::Path => "path",
        Phase::Done => "done",
    }
}

impl ControllerFmu {
    fn settings(&self) -> Result<Settings, String> {
        let file = self.config.as_ref();
        let e = &self.set;
        let mut ctrl = file.map(|f| f.controller.clone()).unwrap_or_default();
        macro_rules! over {
            ($field:ident, $val:expr) => {
                if let Some(v) = $val {
                    ctrl.$field = v;
                }
            };
        }
        over!(controller, e.controller);
        over!(pvc, e.pvc);
        over!(alpha, e.alpha);
        over!(k_p, e.k_p);
        over!(d_p, e.d_p);
        over!(k_o, e.k_o);
        over!(d_o, e.d_o);
        over!(dt, e.dt);
        over!(measured_pose, e.measured_pose);
        over!(lookahead_ticks, e.lookahead_ticks);
        if e.k_gamma.is_some() {
            ctrl.k_gamma = e.k_gamma;
        }
        if e.k_q.is_some() {
            ctrl.k_q = e.k_q;
        }
        if e.d_q.is_some() {
            ctrl.d_q = e.d_q;
        }
        let model = file.map(|f| f.model.clone()).unwrap_or_default();
        let mut path = file
            .and_then(|f| f.path.clone())
            .unwrap_or_else(PathDescription::paper_circle);
        let circle_set = e.circle_center.iter().any(Option::is_some) || e.circle_radius.is_some();
        match &mut path {
            PathDescription::Circle { center, radius, .. } => {
                for (c, v) in center.iter_mut().zip(e.circle_center) {
                    if let Some(v) = v {
                        *c = v;
                    }
                }
                if let Some(r) = e.circle_radius {
                    *radius = r;
                }
            }
            _ if circle_set => return Err(
                "circle_center or circle_radius was set, but the path of the configuration file \
                     is not a circle"
                    .into(),
            ),
            _ => {}
        }
        Ok(Settings {
            ctrl,
            model_file: model.file,
            length_scale: e.length_scale.unwrap_or(model.length_scale),
            mass_scale: e.mass_scale.unwrap_or(model.mass_scale),
            tcp_offset: e.tcp_offset.or(model.tcp_offset),
            path,
            plan: file.map(|f| f.plan.clone()).unwrap_or_default(),
        })
    }

    /// The nominal model of the settings (read once per model file).
    fn nominal(&mut self, st: &Settings, ctx: &Ctx) -> Result<Arc<Model>, String> {
        if let Some((f, m)) = &self.nominal {
            if *f == st.model_file {
                return Ok(m.clone());
            }
        }
        let m = Arc::new(load_nominal(st.model_file.as_deref(), ctx.resources)?);
        self.nominal = Some((st.model_file.clone(), m.clone()));
        Ok(m)
    }

    /// Plans and builds the controller unless already done for the current parameters.
    fn ensure_run(&mut self, ctx: &Ctx) -> Result<&mut Run, String> {
        if self.run.is_none() {
            let run = self.build(ctx)?;
            self.run = Some(run);
        }
        Ok(self.run.as_mut().expect("built above"))
    }

    fn build(&mut self, ctx: &Ctx) -> Result<Run, String> {
        let st = self.settings()?;
        let nominal = self.nominal(&st, ctx)?;
        let base = match st.tcp_offset {
            Some(off) => {
                let mut d = nominal.description.clone();
                d.tcp_offset = off;
                Model::from_description(d, "parameter tcp_offset").map_err(|e| e.to_string())?
            }
            None => (*nominal).clone(),
        };
        let model = base
            .perturbed(st.length_scale, st.mass_scale)
            .map_err(|e| format!("the controller's model: {e}"))?;
        let plan = Plan::new(model, st.path.clone(), st.plan.clone())
            .map_err(|e| format!("planning failed: {e}"))?;
        let plan = Arc::new(plan);
        let dt = st.ctrl.dt;
        let measured_pose = st.ctrl.measured_pose;
        let controller = Controller::new(plan.clone(), st.ctrl).map_err(|e| e.to_string())?;
        let q0 = plan.q_start();
        ctx.log.event(|| {
            format!(
                "planned on {} (lengths x {}, masses x {}): T_nom = {:.6} s, q_start = {:?}; IK {:.2} ms, \
                 TOPP coefficients {:.2} ms, TOPP {:.2} ms",
                plan.model.name,
                st.length_scale,
                st.mass_scale,
                plan.t_nom(),
                q0.as_slice(),
                plan.timings.ik * 1e3,
                plan.timings.coefficients * 1e3,
                plan.timings.topp * 1e3
            )
        });
        Ok(Run {
            out: Outputs::initial(&plan),
            q_start: std::array::from_fn(|i| q0[i]),
            plan,
            controller,
            dt,
            measured_pose,
        })
    }

    fn measurement(&self, measured_pose: bool) -> Result<Measurement, String> {
        let x = &self.inputs;
        let v3 = |o: usize| Vector3::new(x[o], x[o + 1], x[o + 2]);
        let tcp = if measured_pose {
            Some(TcpMeasurement {
                p: v3(IN_PE),
                r: quat::rotation(&[x[IN_QUAT], x[IN_QUAT + 1], x[IN_QUAT + 2], x[IN_QUAT + 3]])?,
                v: v3(IN_VE),
                w: v3(IN_WE),
            })
        } else {
            None
        };
        Ok(Measurement {
            q: Vector7::from_column_slice(&x[IN_Q..IN_Q + NJ]),
            dq: Vector7::from_column_slice(&x[IN_DQ..IN_DQ + NJ]),
            tcp,
        })
    }

    /// The parameter tcp_offset in force (the model file's when neither set nor in the file).
    fn tcp_offset(&mut self, ctx: &Ctx) -> Result<f64, String> {
        let st = self.settings()?;
        match st.tcp_offset {
            Some(v) => Ok(v),
            None => Ok(self.nominal(&st, ctx)?.description.tcp_offset),
        }
    }

    fn invalidate(&mut self) {
        self.run = None;
    }
}

impl FmuModel for ControllerFmu {
    type Key = Key;

    fn info() -> ModelInfo {
        ModelInfo {
            model_identifier: "tspvc_controller",
            model_name: "tspvc_controller",
            description: "TS-PVC: task-space path-velocity control of a torque-limited redundant arm \
                          (Jia, Karayiannidis, Olofsson 2025); plans at fmi2ExitInitializationMode, one \
                          controller tick per fmi2DoStep, h = dt",
            variable_step: false,
            default_start: 0.0,
            default_stop: 3.0,
            default_step: ControllerConfig::default().dt,
        }
    }

    fn variables() -> Vec<Variable<Key>> {
        let d = ControllerConfig::default();
        let (k_q, d_q) = d.controller.paper_gains();
        let (center, radius) = circle_defaults();
        let tcp = Model::panda().description.tcp_offset;
        let fixed_real = PARAMETER;
        let mut t = Table::new();
        t.integer(
            "controller",
            Key::Controller,
            PARAMETER,
            Some(d.controller.number() as i32),
            "Nullspace design: 1 equilibrium (eq. 24), 2 damping (25), 3 joint path (26)",
        )
        .boolean(
            "pvc",
            Key::Pvc,
            PARAMETER,
            Some(d.pvc),
            "Path-velocity control on (eqs. 21-23) or off",
        )
        .real(
            "alpha",
            Key::Alpha,
            fixed_real,
            Some(d.alpha),
            "Phase-plane feedback gain alpha of eq. (22)",
        )
        .real(
            "k_gamma",
            Key::KGamma,
            fixed_real,
            Some(d.controller.paper_k_gamma(false)),
            "Adaptation gain k_gamma of eq. (23); default: the paper's value of the chosen controller \
             (C1 3000, C2 750, C3 12)",
        )
        .real(
            "K_q",
            Key::KQ,
            fixed_real.unit("1/s2"),
            Some(k_q),
            "Nullspace stiffness; default per controller (C1, C3: 100, C2: 0)",
        )
        .real(
            "D_q",
            Key::DQ,
            fixed_real.unit("1/s"),
            Some(d_q),
            "Nullspace damping; default per controller (C1, C3: 20, C2: 100)",
        )
        .real(
            "K_p",
            Key::KP,
            fixed_real.unit("1/s2"),
            Some(d.k_p),
            "Position stiffness (64 pi^2)",
        )
        .real(
            "D_p",
            Key::DP,
            fixed_real.unit("1/s"),
            Some(d.d_p),
            "Position damping (16 pi)",
        )
        .real(
            "K_o",
            Key::KO,
            fixed_real.unit("1/s2"),
            Some(d.k_o),
            "Orientation stiffness (36 pi^2)",
        )
        .real(
            "D_o",
            Key::DO,
            fixed_real.unit("1/s"),
            Some(d.d_o),
            "Orientation damping (12 pi)",
        )
        .real(
            "dt",
            Key::Dt,
            fixed_real.unit("s"),
            Some(d.dt),
            "Control interval; the communication step size must equal it",
        )
        .real(
            "model_length_scale",
            Key::ModelLengthScale,
            fixed_real,
            Some(1.05),
            "Lengths of the controller's model x this (the paper's model error)",
        )
        .real(
            "model_mass_scale",
            Key::ModelMassScale,
            fixed_real,
            Some(1.0),
            "Masses and inertias of the controller's model x this",
        )
        .real(
            "tcp_offset",
            Key::TcpOffset,
            fixed_real.unit("m"),
            Some(tcp),
            "TCP offset along the flange z-axis before length scaling (default: the model file's)",
        )
        .boolean(
            "measured_pose",
            Key::MeasuredPose,
            PARAMETER,
            Some(d.measured_pose),
            "Use the measured TCP pose and twist inputs; false: compute them from q, dq with the \
             controller's model",
        )
        .integer(
            "lookahead_ticks",
            Key::LookaheadTicks,
            PARAMETER,
            Some(d.lookahead_ticks as i32),
            "PVC look-ahead (not in the paper): ticks over which the torque map is predicted and the path \
             acceleration capped to stay in the predicted controllable set; 0: the paper's PVC",
        )
        .reals(
            "circle_center",
            3,
            Key::CircleCenter,
            fixed_real.unit("m"),
            Some(&center),
            "Centre of the circle (base frame)",
        )
        .real(
            "circle_radius",
            Key::CircleRadius,
            fixed_real.unit("m"),
            Some(radius),
            "Radius of the circle",
        )
        .string(
            "config",
            Key::Config,
            PARAMETER,
            Some(""),
            "TOML configuration file (absolute, or relative to the FMU's resources folder) with optional \
             [model], [controller], [plan] and [path] tables; set parameters override it",
        )
        .real(
            "T_nom",
            Key::TNom,
            CALCULATED.unit("s"),
            None,
            "Nominal traversal time of the planned path",
        )
        .reals(
            "q_start",
            NJ,
            Key::QStart,
            CALCULATED.unit("rad"),
            None,
            "Planned start configuration, for initialising a plant",
        )
        .reals(
            "q",
            NJ,
            |i| Key::In(IN_Q + i),
            INPUT.unit("rad"),
            Some(&[0.0; NJ]),
            "Measured joint position",
        )
        .reals(
            "dq",
            NJ,
            |i| Key::In(IN_DQ + i),
            INPUT.unit("rad/s"),
            Some(&[0.0; NJ]),
            "Measured joint velocity",
        )
        .reals(
            "p_e",
            3,
            |i| Key::In(IN_PE + i),
            INPUT.unit("m"),
            Some(&[0.0; 3]),
            "Measured TCP position, base frame",
        )
        .reals(
            "quat_e",
            4,
            |i| Key::In(IN_QUAT + i),
            INPUT,
            Some(&[1.0, 0.0, 0.0, 0.0]),
            "Measured TCP orientation, unit quaternion w, x, y, z",
        )
        .reals(
            "v_e",
            3,
            |i| Key::In(IN_VE + i),
            INPUT.unit("m/s"),
            Some(&[0.0; 3]),
            "Measured TCP linear velocity, base frame",
        )
        .reals(
            "w_e",
            3,
            |i| Key::In(IN_WE + i),
            INPUT.unit("rad/s"),
            Some(&[0.0; 3]),
            "Measured TCP angular velocity, base frame",
        )
        .reals(
            "tau",
            NJ,
            Key::Tau,
            OUTPUT_DISCRETE.unit("N.m"),
            None,
            "Commanded joint torque, held over the step",
        )
        .real("s", Key::S, OUTPUT_DISCRETE, None, "Path parameter s at the step start")
        .real(
            "s_dot",
            Key::SDot,
            OUTPUT_DISCRETE.unit("1/s"),
            None,
            "Path speed",
        )
        .real(
            "s_ddot",
            Key::SDdot,
            OUTPUT_DISCRETE.unit("1/s2"),
            None,
            "Path acceleration chosen by PVC",
        )
        .real(
            "gamma",
            Key::Gamma,
            OUTPUT_DISCRETE,
            None,
            "Speed scaling gamma of eq. (23)",
        )
        .real(
            "s_ddot_min",
            Key::SDdotMin,
            OUTPUT_DISCRETE.unit("1/s2"),
            None,
            "Lower path-acceleration bound of the torque limits (-1e300: none)",
        )
        .real(
            "s_ddot_max",
            Key::SDdotMax,
            OUTPUT_DISCRETE.unit("1/s2"),
            None,
            "Upper path-acceleration bound of the torque limits (1e300: none)",
        )
        .real(
            "s_ddot_cap",
            Key::SDdotCap,
            OUTPUT_DISCRETE.unit("1/s2"),
            None,
            "Cap on the path acceleration from the look-ahead (1e300: none)",
        )
        .boolean(
            "feasible",
            Key::Feasible,
            OUTPUT_DISCRETE,
            None,
            "s_ddot_min <= s_ddot_max",
        )
        .integer(
            "phase",
            Key::Phase,
            OUTPUT_DISCRETE,
            None,
            "0 settling at the path start, 1 on the path, 2 done",
        )
        .reals(
            "p_d",
            3,
            Key::Pd,
            OUTPUT_DISCRETE.unit("m"),
            None,
            "Desired TCP position (the reference of this tick), base frame",
        )
        .reals(
            "quat_d",
            4,
            Key::QuatD,
            OUTPUT_DISCRETE,
            None,
            "Desired TCP orientation R_d(s), unit quaternion w, x, y, z",
        )
        .real(
            "torque_excess",
            Key::TorqueExcess,
            OUTPUT_DISCRETE.unit("N.m"),
            None,
            "Largest amount by which a commanded torque leaves its limit (0 inside)",
        )
        .real(
            "t_end",
            Key::TEnd,
            OUTPUT_DISCRETE.unit("s"),
            None,
            "Traversal time from the path clock's start to s = 1 (0 until then)",
        );
        t.build()
    }

    fn new() -> Self {
        ControllerFmu {
            set: Explicit::default(),
            config_text: String::new(),
            config: None,
            inputs: {
                let mut x = [0.0; IN_LEN];
                x[IN_QUAT] = 1.0;
                x
            },
            nominal: None,
            run: None,
        }
    }

    #[inline]
    fn get_real(&mut self, key: Key, ctx: &Ctx) -> Result<f64, String> {
        use Key::*;
        // The hot path: the torque of the last step.
        if let (Tau(i), Some(run)) = (key, &self.run) {
            return Ok(run.out.tau[i]);
        }
        // Inputs and parameters.
        match key {
            In(i) => return Ok(self.inputs[i]),
            TcpOffset => return self.tcp_offset(ctx),
            Alpha | KGamma | KQ | DQ | KP | DP | KO | DO | Dt | ModelLengthScale
            | ModelMassScale | CircleCenter(_) | CircleRadius => {
                let st = self.settings()?;
                let c = &st.ctrl;
                let (center, radius) = match &st.path {
                    PathDescription::Circle { center, radius, .. } => (*center, *radius),
                    _ => circle_defaults(),
                };
                return Ok(match key {
                    Alpha => c.alpha,
                    KGamma => c.k_gamma(),
                    KQ => c.k_q(),
                    DQ => c.d_q(),
                    KP => c.k_p,
                    DP => c.d_p,
                    KO => c.k_o,
                    DO => c.d_o,
                    Dt => c.dt,
                    ModelLengthScale => st.length_scale,
                    ModelMassScale => st.mass_scale,
                    CircleCenter(i) => center[i],
                    _ => radius,
                });
            }
            _ => {}
        }
        // Outputs and calculated parameters: planned on first use.
        let run = self.ensure_run(ctx)?;
        let o = &run.out;
        Ok(match key {
            TNom => run.plan.t_nom(),
            QStart(i) => run.q_start[i],
            Tau(i) => o.tau[i],
            S => o.s,
            SDot => o.s_dot,
            SDdot => o.s_ddot,
            Gamma => o.gamma,
            SDdotMin => finite_or_1e300(o.s_ddot_min),
            SDdotMax => finite_or_1e300(o.s_ddot_max),
            SDdotCap => finite_or_1e300(o.s_ddot_cap),
            Pd(i) => o.p_d[i],
            QuatD(i) => quat::wxyz(&run.plan.path.eval(o.s).r)[i],
            TorqueExcess => o.torque_excess,
            TEnd => o.t_end,
            other => return Err(format!("{other:?} is not a Real variable")),
        })
    }

    #[inline]
    fn set_real(&mut self, key: Key, v: f64, _ctx: &Ctx) -> Result<(), String> {
        use Key::*;
        let e = &mut self.set;
        match key {
            In(i) => self.inputs[i] = v,
            _ => {
                match key {
                    Alpha => e.alpha = Some(v),
                    KGamma => e.k_gamma = Some(v),
                    KQ => e.k_q = Some(v),
                    DQ => e.d_q = Some(v),
                    KP => e.k_p = Some(v),
                    DP => e.d_p = Some(v),
                    KO => e.k_o = Some(v),
                    DO => e.d_o = Some(v),
                    Dt => e.dt = Some(v),
                    ModelLengthScale => e.length_scale = Some(v),
                    ModelMassScale => e.mass_scale = Some(v),
                    TcpOffset => e.tcp_offset = Some(v),
                    CircleCenter(i) => e.circle_center[i] = Some(v),
                    CircleRadius => e.circle_radius = Some(v),
                    other => return Err(format!("{other:?} cannot be set")),
                }
                self.invalidate();
            }
        }
        Ok(())
    }

    fn get_integer(&mut self, key: Key, ctx: &Ctx) -> Result<i32, String> {
        match key {
            Key::Controller => Ok(self.settings()?.ctrl.controller.number() as i32),
            Key::LookaheadTicks => Ok(self.settings()?.ctrl.lookahead_ticks as i32),
            Key::Phase => Ok(self.ensure_run(ctx)?.out.phase as i32),
            other => Err(format!("{other:?} is not an Integer variable")),
        }
    }

    fn set_integer(&mut self, key: Key, v: i32, _ctx: &Ctx) -> Result<(), String> {
        match key {
            Key::Controller => {
                let n = u8::try_from(v)
                    .map_err(|_| format!("unknown controller {v}: use 1, 2 or 3"))
                    .and_then(Nullspace::try_from)?;
                self.set.controller = Some(n);
                self.invalidate();
                Ok(())
            }
            Key::LookaheadTicks => {
                let n = usize::try_from(v)
                    .ok()
                    .filter(|&n| n <= 1000)
                    .ok_or_else(|| format!("lookahead_ticks must be in [0, 1000], got {v}"))?;
                self.set.lookahead_ticks = Some(n);
                self.invalidate();
                Ok(())
            }
            other => Err(format!("{other:?} cannot be set")),
        }
    }

    fn get_boolean(&mut self, key: Key, ctx: &Ctx) -> Result<bool, String> {
        match key {
            Key::Pvc => Ok(self.settings()?.ctrl.pvc),
            Key::MeasuredPose => Ok(self.settings()?.ctrl.measured_pose),
            Key::Feasible => Ok(self.ensure_run(ctx)?.out.feasible),
            other => Err(format!("{other:?} is not a Boolean variable")),
        }
    }

    fn set_boolean(&mut self, key: Key, v: bool, _ctx: &Ctx) -> Result<(), String> {
        match key {
            Key::Pvc => self.set.pvc = Some(v),
            Key::MeasuredPose => self.set.measured_pose = Some(v),
            other => return Err(format!("{other:?} cannot be set")),
        }
        self.invalidate();
        Ok(())
    }

    fn get_string(&mut self, key: Key, _ctx: &Ctx) -> Result<String, String> {
        match key {
            Key::Config => Ok(self.config_text.clone()),
            other => Err(format!("{other:?} is not a String variable")),
        }
    }

    fn set_string(&mut self, key: Key, v: &str, ctx: &Ctx) -> Result<(), String> {
        if key != Key::Config {
            return Err(format!("{key:?} cannot be set"));
        }
        self.invalidate();
        if v.is_empty() {
            self.config = None;
            self.config_text.clear();
            return Ok(());
        }
        let p = Path::new(v);
        let path = if p.is_absolute() {
            p.to_path_buf()
        } else {
            ctx.resources
                .ok_or_else(|| {
                    format!(
                        "\"{v}\" is relative to the FMU's resources folder, but the importer gave no \
                         fmuResourceLocation"
                    )
                })?
                .join(p)
        };
        let file = ConfigFile::load(&path)?;
        ctx.log.event(|| format!("config: read {}", path.display()));
        self.config = Some(file);
        self.config_text = v.to_owned();
        Ok(())
    }

    fn initialize(&mut self, ctx: &Ctx) -> Result<(), String> {
        let run = self.ensure_run(ctx)?;
        let (t, dt) = (run.plan.t_nom(), run.dt);
        ctx.log
            .event(|| format!("fmi2ExitInitializationMode: ready, T_nom = {t:.6} s, dt = {dt} s"));
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, ctx: &Ctx) -> Result<StepOk, String> {
        let (dt, measured_pose) = match &self.run {
            Some(r) => (r.dt, r.measured_pose),
            None => return Err("the controller is not initialised".into()),
        };
        if (h - dt).abs() > 1e-9 * dt {
            return Err(format!(
                "communicationStepSize h = {h} s differs from the control interval dt = {dt} s: the \
                 controller runs one tick per communication step, so use h = dt (or set the parameter dt)"
            ));
        }
        let m = self.measurement(measured_pose)?;
        let run = self.run.as_mut().expect("checked above");
        let before = run.controller.state().phase;
        let cmd = run.controller.step(&m);
        let st = run.controller.state();
        run.out = Outputs::of(&cmd, st.t_end);
        let after = st.phase;
        if after != before && ctx.log.enabled(crate::fmi2::log::Category::Events) {
            let msg = match after {
                Phase::Path => format!(
                    "t = {t}: {} -> path, the path clock starts",
                    phase_name(before)
                ),
                Phase::Done => format!(
                    "t = {t}: s reached 1 after T = {:.6} s on the path clock",
                    st.t_end.unwrap_or(0.0)
                ),
                Phase::Settling => format!("t = {t}: -> settling"),
            };
            ctx.log.log(crate::fmi2::log::Category::Events, &msg);
        }
        match cmd.status {
            StepStatus::Ok => Ok(StepOk::Ok),
            StepStatus::Singular => Ok(StepOk::Warning(format!(
                "t = {t}: a factorisation of the mass matrix or of the operational-space inertia failed; \
                 the previous torque is held"
            ))),
            StepStatus::InvalidMeasurement(field) => {
                Err(format!("t = {t}: the measurement {field} is not finite"))
            }
        }
    }
}
