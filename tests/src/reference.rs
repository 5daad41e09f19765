//! The in-process reference of the FMU co-simulation, and loops that step the FMUs against each other and
//! against the libraries.
//!
//! The reference is the study's Controller 3 + PVC run of scenario 1 with the robust PVC (the default of
//! the library and of the FMU), made by `tspvc_plant_sim::run::run` itself:
//! `paper::controller_config(Nullspace::JointPath, true, Some(paper::k_gamma(..)))` with
//! `pvc_mode = Robust` on the plan
//! `paper::plan(&Model::panda(), PlanConfig::default())` (the paper's circle on the Panda with lengths ×
//! 1.05), against `PlantConfig::default()`, from rest at `plan.q_start()`; each tick `m = plant.measure();
//! cmd = controller.step(&m); plant.step(&cmd.tau)`, with the load identification between the two ticks where
//! the settle phase ends, until 100 ticks after s = 1. The FMUs with their
//! default parameters are the same scenario, so the co-simulation must give the same torques tick by tick.

use crate::host::{Fmu, HostFmu, Instance, OK};
use std::sync::Arc;
use tspvc_controller::config::{ControllerConfig, Nullspace, PvcMode};
use tspvc_controller::controller::{Controller, Measurement, TcpMeasurement};
use tspvc_controller::geometry;
use tspvc_controller::model::{Model, Vector7, NJ};
use tspvc_controller::paper;
use tspvc_controller::plan::{Plan, PlanConfig};
use tspvc_plant_sim::plant::{Plant, PlantConfig};
use tspvc_plant_sim::run::{run, RunLimits, RunOutcome};

/// A closed-loop scenario.
pub struct Scenario {
    pub nominal: Model,
    pub plan: Arc<Plan>,
    pub ctrl: ControllerConfig,
    pub plant: PlantConfig,
    pub limits: RunLimits,
}

impl Scenario {
    /// The study's C3 + PVC run of scenario 1, robust PVC.
    pub fn study_c3_pvc_s1() -> Scenario {
        let nominal = Model::panda();
        let plan = paper::plan(&nominal, PlanConfig::default()).expect("the paper's circle plans");
        let c3 = Nullspace::JointPath;
        Scenario {
            nominal,
            plan: Arc::new(plan),
            ctrl: ControllerConfig {
                pvc_mode: PvcMode::Robust,
                ..paper::controller_config(c3, true, Some(paper::k_gamma(c3, false)))
            },
            plant: PlantConfig::default(),
            limits: RunLimits::default(),
        }
    }

    /// The in-process run (every tick recorded).
    pub fn run(&self) -> RunOutcome {
        run(
            &self.plan,
            &self.nominal,
            &self.ctrl,
            &self.plant,
            &self.limits,
            true,
        )
        .expect("the reference run succeeds")
    }

    pub fn q_start(&self) -> [f64; NJ] {
        let q = self.plan.q_start();
        std::array::from_fn(|i| q[i])
    }
}

/// The torques of every tick of a run.
pub fn torques(out: &RunOutcome) -> Vec<[f64; NJ]> {
    out.records
        .iter()
        .map(|r| std::array::from_fn(|i| r.command.tau[i]))
        .collect()
}

/// The largest |a − b| over all samples (lengths must match).
pub fn max_abs_diff(a: &[[f64; NJ]], b: &[[f64; NJ]]) -> f64 {
    assert_eq!(a.len(), b.len(), "different numbers of ticks");
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max)
}

/// The signals a plant gives a controller, with their widths: the same names on both FMUs.
pub const MEASUREMENT: [(&str, usize); 6] = [
    ("q", NJ),
    ("dq", NJ),
    ("p_e", 3),
    ("quat_e", 4),
    ("v_e", 3),
    ("w_e", 3),
];

/// Width of [`MEASUREMENT`].
pub const MEASUREMENT_LEN: usize = 27;

/// The VRs of the measurement signals on an FMU, in [`MEASUREMENT`] order (panics on a missing one).
pub fn measurement_vrs(fmu: &HostFmu) -> Vec<u32> {
    MEASUREMENT
        .iter()
        .flat_map(|(n, k)| fmu.vrs(n, *k).unwrap_or_else(|e| panic!("{e}")))
        .collect()
}

/// The measurement as the plant FMU publishes it: q, dq, p_e, quat_e (w, x, y, z), v_e, w_e.
pub fn measurement_values(m: &Measurement) -> [f64; MEASUREMENT_LEN] {
    let t = m.tcp.expect("a TCP measurement");
    let q = geometry::wxyz(&t.r);
    let mut v = [0.0; MEASUREMENT_LEN];
    v[..7].copy_from_slice(m.q.as_slice());
    v[7..14].copy_from_slice(m.dq.as_slice());
    v[14..17].copy_from_slice(t.p.as_slice());
    v[17..21].copy_from_slice(&q);
    v[21..24].copy_from_slice(t.v.as_slice());
    v[24..27].copy_from_slice(t.w.as_slice());
    v
}

/// A controller FMU instance with default parameters, initialised (planned) at t = 0.
pub fn init_controller(fmu: &Fmu, name: &str) -> Instance {
    init_controller_with(fmu, name, &[])
}

/// A controller FMU instance with the parameters `set` (name, value), initialised (planned) at t = 0.
pub fn init_controller_with(fmu: &Fmu, name: &str, set: &[(&str, &str)]) -> Instance {
    let c = fmu.instantiate(name, false);
    assert_eq!(c.setup(0.0, None), OK);
    for (k, v) in set {
        assert_eq!(c.set(k, v), OK, "{k} = {v}: {:?}", c.last_error());
    }
    assert_eq!(c.enter_init(), OK);
    assert_eq!(c.exit_init(), OK, "{:?}", c.last_error());
    c
}

/// A plant FMU instance at rest at `q0`, initialised at t = 0.
pub fn init_plant(fmu: &Fmu, name: &str, q0: &[f64; NJ]) -> Instance {
    let p = fmu.instantiate(name, false);
    assert_eq!(p.setup(0.0, None), OK);
    assert_eq!(p.set_real(&fmu.vrs("q0", NJ), q0), OK);
    assert_eq!(p.enter_init(), OK);
    assert_eq!(p.exit_init(), OK, "{:?}", p.last_error());
    p
}

/// One tick of the controller FMU: set the measurement, step, read tau.
pub struct ControllerPort {
    pub inputs: Vec<u32>,
    pub tau: Vec<u32>,
}

impl ControllerPort {
    pub fn new(fmu: &Fmu) -> Self {
        ControllerPort {
            inputs: measurement_vrs(fmu),
            tau: fmu.vrs("tau", NJ),
        }
    }

    pub fn tick(&self, c: &Instance, t: f64, h: f64, y: &[f64]) -> [f64; NJ] {
        assert_eq!(c.set_real(&self.inputs, y), OK, "{:?}", c.last_error());
        assert_eq!(c.do_step(t, h), OK, "t = {t}: {:?}", c.last_error());
        let mut tau = [0.0; NJ];
        assert_eq!(c.get_real_into(&self.tau, &mut tau), OK);
        tau
    }
}

/// Controller FMU + plant FMU for `ticks` ticks of h: the torques.
pub fn cosim_fmus(ctrl_fmu: &Fmu, plant_fmu: &Fmu, ticks: usize, h: f64) -> Vec<[f64; NJ]> {
    let c = init_controller(ctrl_fmu, "controller");
    let q0: [f64; NJ] = c.reals("q_start", NJ).try_into().unwrap();
    let p = init_plant(plant_fmu, "plant", &q0);
    let port = ControllerPort::new(ctrl_fmu);
    let plant_out = measurement_vrs(plant_fmu);
    let plant_tau = plant_fmu.vrs("tau", NJ);
    let mut y = vec![0.0; MEASUREMENT_LEN];
    let mut out = Vec::with_capacity(ticks);
    let mut t = 0.0;
    for _ in 0..ticks {
        assert_eq!(p.get_real_into(&plant_out, &mut y), OK);
        let tau = port.tick(&c, t, h, &y);
        assert_eq!(p.set_real(&plant_tau, &tau), OK);
        assert_eq!(p.do_step(t, h), OK, "{:?}", p.last_error());
        out.push(tau);
        t += h;
    }
    out
}

/// Controller FMU against the plant library (`tspvc_plant_sim::plant::Plant`) of the scenario.
pub fn cosim_fmu_with_plant_library(ctrl_fmu: &Fmu, sc: &Scenario, ticks: usize) -> Vec<[f64; NJ]> {
    let c = init_controller(ctrl_fmu, "controller");
    let mut plant = Plant::new(&sc.nominal, sc.plant.clone(), sc.plan.q_start()).unwrap();
    let port = ControllerPort::new(ctrl_fmu);
    let h = sc.ctrl.dt;
    let mut out = Vec::with_capacity(ticks);
    let mut t = 0.0;
    for _ in 0..ticks {
        let y = measurement_values(&plant.measure());
        let tau = port.tick(&c, t, h, &y);
        plant.step(&Vector7::from(tau)).unwrap();
        out.push(tau);
        t += h;
    }
    out
}

/// The controller library of the scenario against the plant FMU.
pub fn cosim_controller_library_with_plant_fmu(
    plant_fmu: &Fmu,
    sc: &Scenario,
    ticks: usize,
) -> Vec<[f64; NJ]> {
    let mut ctrl = Controller::new(sc.plan.clone(), sc.ctrl.clone()).unwrap();
    let p = init_plant(plant_fmu, "plant", &sc.q_start());
    let plant_out = measurement_vrs(plant_fmu);
    let plant_tau = plant_fmu.vrs("tau", NJ);
    let h = sc.ctrl.dt;
    let mut y = vec![0.0; MEASUREMENT_LEN];
    let mut out = Vec::with_capacity(ticks);
    let mut t = 0.0;
    for _ in 0..ticks {
        assert_eq!(p.get_real_into(&plant_out, &mut y), OK);
        let r = geometry::rotation_from_wxyz(&[y[17], y[18], y[19], y[20]], "quat_e").unwrap();
        let m = Measurement {
            q: Vector7::from_column_slice(&y[0..7]),
            dq: Vector7::from_column_slice(&y[7..14]),
            tcp: Some(TcpMeasurement {
                p: nalgebra::Vector3::from_column_slice(&y[14..17]),
                r,
                v: nalgebra::Vector3::from_column_slice(&y[21..24]),
                w: nalgebra::Vector3::from_column_slice(&y[24..27]),
            }),
        };
        let cmd = ctrl.step(&m);
        // Between two ticks, as `tspvc_plant_sim::run::run` does: the load identification once the settle
        // phase is over.
        if ctrl.identification_pending() {
            ctrl.identify_load().unwrap();
        }
        let tau: [f64; NJ] = std::array::from_fn(|i| cmd.tau[i]);
        assert_eq!(p.set_real(&plant_tau, &tau), OK);
        assert_eq!(p.do_step(t, h), OK, "{:?}", p.last_error());
        out.push(tau);
        t += h;
    }
    out
}
