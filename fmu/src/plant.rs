//! The `panda_plant` FMU: the simulated Panda of [`tspvc_plant_sim::plant`] (forward dynamics, RK4, actuator
//! saturation, optional friction), with the controller FMU's names for its signals so that a master wires
//! outputs to inputs by name.
//!
//! `fmi2DoStep(t, h)` applies the input `tau` (clipped at the actuator limits when `saturate_torque`) over
//! [t, t + h] with ceil(h / `integrator_step`) RK4 steps of equal length, then publishes the state at t + h
//! and `tau_applied`. h may vary from step to step. Outputs in Initialization Mode are those of `q0`, `dq0`.
//! As the real robot behaves, each off by default: the torque-rate limiter (`torque_rate_limit`), the safety stop
//! (`safety_stop`, output `stopped`, a warning from the `fmi2DoStep` that stopped), noise on `dq`
//! (`dq_noise_std`, `noise_seed`).

use crate::error::FmuError;
use crate::load_nominal;
use crate::model::{Ctx, FmuModel, ModelInfo, StepOk};
use crate::variables::*;
use tspvc_controller::geometry;
use tspvc_controller::model::{InertiaEntries, Model, PayloadDescription, Vector7, NJ};
use tspvc_plant_sim::plant::{Plant, PlantConfig};

/// The variables of the plant FMU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    ModelFile,
    Q0(usize),
    Dq0(usize),
    MassScale,
    LengthScale,
    TcpOffset,
    /// The load the robot carries: mass, centre of mass (flange frame), inertia entries about it.
    PayloadMass,
    PayloadCom(usize),
    PayloadInertia(usize),
    SaturateTorque,
    Friction,
    TorqueRateLimit,
    SafetyStop,
    DqNoiseStd,
    NoiseSeed,
    IntegratorStep,
    Stopped,
    Tau(usize),
    Q(usize),
    Dq(usize),
    Pe(usize),
    QuatE(usize),
    Ve(usize),
    We(usize),
    TauApplied(usize),
}

/// The published outputs.
#[derive(Clone, Copy, Debug)]
struct Outputs {
    q: [f64; NJ],
    dq: [f64; NJ],
    p_e: [f64; 3],
    quat_e: [f64; 4],
    v_e: [f64; 3],
    w_e: [f64; 3],
    tau_applied: [f64; NJ],
    stopped: bool,
}

impl Outputs {
    fn of(plant: &mut Plant) -> Result<Outputs, FmuError> {
        let m = plant.measure();
        let tcp = m.tcp.ok_or(FmuError::NoTcp)?;
        Ok(Outputs {
            q: std::array::from_fn(|i| m.q[i]),
            dq: std::array::from_fn(|i| m.dq[i]),
            p_e: [tcp.p.x, tcp.p.y, tcp.p.z],
            quat_e: geometry::wxyz(&tcp.r),
            v_e: [tcp.v.x, tcp.v.y, tcp.v.z],
            w_e: [tcp.w.x, tcp.w.y, tcp.w.z],
            tau_applied: std::array::from_fn(|i| plant.tau_applied[i]),
            stopped: plant.stopped.is_some(),
        })
    }
}

#[derive(Clone, Debug)]
struct Sim {
    plant: Plant,
    out: Outputs,
}

/// The plant FMU's model.
#[derive(Clone, Debug)]
pub struct PlantFmu {
    q0: [f64; NJ],
    dq0: [f64; NJ],
    mass_scale: f64,
    length_scale: f64,
    /// None: the model file's.
    tcp_offset: Option<f64>,
    /// None: the model file's load (scaled with the robot); set: this load, as given.
    payload: Option<PayloadDescription>,
    saturate_torque: bool,
    friction: bool,
    torque_rate_limit: bool,
    safety_stop: bool,
    dq_noise_std: f64,
    noise_seed: u64,
    integrator_step: f64,
    /// The `model_file` parameter ("": the bundled Panda).
    model_file: String,
    tau: [f64; NJ],
    sim: Option<Sim>,
}

impl PlantFmu {
    fn config(&self, dt: f64, substeps: usize) -> PlantConfig {
        PlantConfig {
            mass_scale: self.mass_scale,
            length_scale: self.length_scale,
            dt,
            substeps,
            saturate_torque: self.saturate_torque,
            friction: self.friction,
            payload: self.payload,
            torque_rate_limit: self.torque_rate_limit,
            safety_stop: self.safety_stop,
            dq_noise_std: self.dq_noise_std,
            noise_seed: self.noise_seed,
            // The TCP is the nominal model's (the `tcp_offset` parameter sets it there).
            tcp_offset: None,
        }
    }

    /// The load in force: the parameters' once one was set, else the model file's (unscaled), else none.
    fn payload_in_force(&self, ctx: &Ctx) -> Result<PayloadDescription, FmuError> {
        Ok(match self.payload {
            Some(p) => p,
            None => self
                .nominal(ctx)?
                .payload()
                .copied()
                .unwrap_or(PayloadDescription::NONE),
        })
    }

    /// The robot the plant simulates: the `model_file` parameter's, else `resources/panda.toml` (else the
    /// bundled Panda), with the parameter `tcp_offset` when set.
    fn nominal(&self, ctx: &Ctx) -> Result<Model, FmuError> {
        let section = tspvc_controller::setup::ModelSection {
            file: (!self.model_file.is_empty()).then(|| self.model_file.clone().into()),
            ..Default::default()
        };
        let m = load_nominal(&section, ctx.resources)?;
        Ok(match self.tcp_offset {
            Some(off) => m.with_tcp_offset(off)?,
            None => m,
        })
    }

    /// The simulation, built now unless already done for the current parameters.
    fn sim(&mut self, ctx: &Ctx) -> Result<&mut Sim, FmuError> {
        if self.sim.is_none() {
            let nominal = self.nominal(ctx)?;
            let cfg = self.config(self.integrator_step, 1);
            let mut plant = Plant::new(&nominal, cfg, Vector7::from(self.q0))?;
            plant.dq = Vector7::from(self.dq0);
            let out = Outputs::of(&mut plant)?;
            self.sim = Some(Sim { plant, out });
        }
        self.sim.as_mut().ok_or(FmuError::NotInitialised("plant"))
    }
}

impl FmuModel for PlantFmu {
    type Key = Key;

    fn info() -> ModelInfo {
        ModelInfo {
            model_identifier: "panda_plant",
            description:
                "Simulated Franka Emika Panda: rigid-body forward dynamics (Gaz et al. 2019 \
                          parameters), RK4 with the torque held over each step, actuator saturation",
            variable_step: true,
            default_stop: 3.0,
            default_step: PlantConfig::default().dt,
        }
    }

    fn variables() -> Vec<Variable<Key>> {
        let d = PlantConfig::default();
        let panda = Model::panda();
        let tcp = panda.description.tcp_offset;
        let load = panda.payload().copied().unwrap_or(PayloadDescription::NONE);
        let mut t = Table::new();
        t.string(
            "model_file",
            Key::ModelFile,
            PARAMETER,
            Some(""),
            "The robot: a model file (TOML, a URDF, or a TOML file for a URDF), a path or a name in the \
             FMU's resources/ folder; empty: the bundled Panda. Setting it to another file sets q0 to its \
             ready pose: set q0, tcp_offset and the payload after it (their start values are the bundled \
             Panda's)",
        )
        .reals(
            "q0",
            NJ,
            Key::Q0,
            PARAMETER.unit("rad"),
            Some(panda.ready.as_slice()),
            "Initial joint position (default: the ready pose of the bundled model)",
        )
        .reals(
            "dq0",
            NJ,
            Key::Dq0,
            PARAMETER.unit("rad/s"),
            Some(&[0.0; NJ]),
            "Initial joint velocity",
        )
        .real(
            "mass_scale",
            Key::MassScale,
            PARAMETER,
            Some(d.mass_scale),
            "Masses and inertias of the true robot x this (the paper's scenario 2: 1.1)",
        )
        .real(
            "length_scale",
            Key::LengthScale,
            PARAMETER,
            Some(d.length_scale),
            "Lengths of the true robot x this",
        )
        .real(
            "tcp_offset",
            Key::TcpOffset,
            PARAMETER.unit("m"),
            Some(tcp),
            "TCP offset along the flange z-axis before length scaling (default: the model file's)",
        )
        .real(
            "payload_mass",
            Key::PayloadMass,
            PARAMETER.unit("kg"),
            Some(load.mass),
            "End-effector load the robot carries: mass (default: the model file's load, scaled with \
             the robot; once a payload parameter is set, the load as given)",
        )
        .reals(
            "payload_com",
            3,
            Key::PayloadCom,
            PARAMETER.unit("m"),
            Some(&load.com),
            "End-effector load: centre of mass in the flange frame",
        )
        .reals(
            "payload_inertia",
            6,
            Key::PayloadInertia,
            PARAMETER.unit("kg.m2"),
            Some(&load.inertia.to_array()),
            "End-effector load: inertia tensor entries xx, xy, xz, yy, yz, zz about its centre of \
             mass, flange axes",
        )
        .boolean(
            "saturate_torque",
            Key::SaturateTorque,
            PARAMETER,
            Some(d.saturate_torque),
            "Clip the applied torque at the actuator limits",
        )
        .boolean(
            "friction",
            Key::Friction,
            PARAMETER,
            Some(d.friction),
            "Add the Gaz et al. (2019) joint friction",
        )
        .boolean(
            "torque_rate_limit",
            Key::TorqueRateLimit,
            PARAMETER,
            Some(d.torque_rate_limit),
            "libfranka 0.9's rate limiter: the applied torque moves at most dtau_max*h per step from the last \
             applied one (the model file's dtau_max)",
        )
        .boolean(
            "safety_stop",
            Key::SafetyStop,
            PARAMETER,
            Some(d.safety_stop),
            "The robot's reflex: a step that ends with a joint beyond its velocity or position limit stops the \
             arm (it freezes at rest; the output stopped turns true and the stop is logged)",
        )
        .real(
            "dq_noise_std",
            Key::DqNoiseStd,
            PARAMETER.unit("rad/s"),
            Some(d.dq_noise_std),
            "Standard deviation of the Gaussian noise on the output dq; 0: none",
        )
        .integer(
            "noise_seed",
            Key::NoiseSeed,
            PARAMETER,
            Some(d.noise_seed as i32),
            "Seed of the dq noise (>= 0)",
        )
        .real(
            "integrator_step",
            Key::IntegratorStep,
            PARAMETER.unit("s"),
            Some(d.dt),
            "Largest RK4 step; a communication step h takes ceil(h / integrator_step) equal steps",
        )
        .reals(
            "tau",
            NJ,
            Key::Tau,
            INPUT_DISCRETE.unit("N.m"),
            Some(&[0.0; NJ]),
            "Commanded joint torque, held over the step",
        )
        .reals("q", NJ, Key::Q, OUTPUT.unit("rad"), None, "Joint position")
        .reals(
            "dq",
            NJ,
            Key::Dq,
            OUTPUT.unit("rad/s"),
            None,
            "Joint velocity",
        )
        .reals(
            "p_e",
            3,
            Key::Pe,
            OUTPUT.unit("m"),
            None,
            "TCP position (true kinematics), base frame",
        )
        .reals(
            "quat_e",
            4,
            Key::QuatE,
            OUTPUT,
            None,
            "TCP orientation, unit quaternion w, x, y, z (w >= 0)",
        )
        .reals(
            "v_e",
            3,
            Key::Ve,
            OUTPUT.unit("m/s"),
            None,
            "TCP linear velocity, base frame",
        )
        .reals(
            "w_e",
            3,
            Key::We,
            OUTPUT.unit("rad/s"),
            None,
            "TCP angular velocity, base frame",
        )
        .reals(
            "tau_applied",
            NJ,
            Key::TauApplied,
            OUTPUT_DISCRETE.unit("N.m"),
            None,
            "Torque applied over the last step, after actuator saturation",
        )
        .boolean(
            "stopped",
            Key::Stopped,
            OUTPUT_DISCRETE,
            None,
            "The safety stop happened (safety_stop): the arm is frozen",
        );
        t.build()
    }

    fn new() -> Self {
        let d = PlantConfig::default();
        PlantFmu {
            q0: std::array::from_fn(|i| Model::panda().ready[i]),
            dq0: [0.0; NJ],
            mass_scale: d.mass_scale,
            length_scale: d.length_scale,
            tcp_offset: None,
            payload: None,
            saturate_torque: d.saturate_torque,
            friction: d.friction,
            torque_rate_limit: d.torque_rate_limit,
            safety_stop: d.safety_stop,
            dq_noise_std: d.dq_noise_std,
            noise_seed: d.noise_seed,
            integrator_step: d.dt,
            model_file: String::new(),
            tau: [0.0; NJ],
            sim: None,
        }
    }

    fn get_real(&mut self, key: Key, ctx: &Ctx) -> Result<f64, FmuError> {
        use Key::*;
        match key {
            Q0(i) => return Ok(self.q0[i]),
            Dq0(i) => return Ok(self.dq0[i]),
            MassScale => return Ok(self.mass_scale),
            LengthScale => return Ok(self.length_scale),
            IntegratorStep => return Ok(self.integrator_step),
            DqNoiseStd => return Ok(self.dq_noise_std),
            Tau(i) => return Ok(self.tau[i]),
            TcpOffset => {
                return match self.tcp_offset {
                    Some(v) => Ok(v),
                    None => Ok(self.nominal(ctx)?.description.tcp_offset),
                }
            }
            PayloadMass => return Ok(self.payload_in_force(ctx)?.mass),
            PayloadCom(i) => return Ok(self.payload_in_force(ctx)?.com[i]),
            PayloadInertia(i) => return Ok(self.payload_in_force(ctx)?.inertia.to_array()[i]),
            _ => {}
        }
        let o = &self.sim(ctx)?.out;
        Ok(match key {
            Q(i) => o.q[i],
            Dq(i) => o.dq[i],
            Pe(i) => o.p_e[i],
            QuatE(i) => o.quat_e[i],
            Ve(i) => o.v_e[i],
            We(i) => o.w_e[i],
            TauApplied(i) => o.tau_applied[i],
            other => return Err(FmuError::not_of_type(other, "Real")),
        })
    }

    fn set_real(&mut self, key: Key, v: f64, ctx: &Ctx) -> Result<(), FmuError> {
        use Key::*;
        if let Tau(i) = key {
            self.tau[i] = v;
            return Ok(());
        }
        if matches!(key, PayloadMass | PayloadCom(_) | PayloadInertia(_)) {
            let mut p = self.payload_in_force(ctx)?;
            match key {
                PayloadMass => p.mass = v,
                PayloadCom(i) => p.com[i] = v,
                PayloadInertia(i) => {
                    let mut a = p.inertia.to_array();
                    a[i] = v;
                    p.inertia = InertiaEntries::from_array(a);
                }
                _ => {}
            }
            // Checked as a whole when the plant is built (a tensor is only valid once all its entries are).
            self.payload = Some(p);
            self.sim = None;
            return Ok(());
        }
        let positive = |name: &'static str| {
            if v > 0.0 {
                Ok(v)
            } else {
                Err(FmuError::NotPositive { name, got: v })
            }
        };
        match key {
            Q0(i) => self.q0[i] = v,
            Dq0(i) => self.dq0[i] = v,
            MassScale => self.mass_scale = positive("mass_scale")?,
            LengthScale => self.length_scale = positive("length_scale")?,
            IntegratorStep => self.integrator_step = positive("integrator_step")?,
            TcpOffset => self.tcp_offset = Some(v),
            DqNoiseStd => {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(FmuError::NotPositive {
                        name: "dq_noise_std",
                        got: v,
                    });
                }
                self.dq_noise_std = v
            }
            other => return Err(FmuError::read_only(other)),
        }
        self.sim = None;
        Ok(())
    }

    fn get_boolean(&mut self, key: Key, _ctx: &Ctx) -> Result<bool, FmuError> {
        match key {
            Key::SaturateTorque => Ok(self.saturate_torque),
            Key::Friction => Ok(self.friction),
            Key::TorqueRateLimit => Ok(self.torque_rate_limit),
            Key::SafetyStop => Ok(self.safety_stop),
            Key::Stopped => Ok(self.sim(_ctx)?.out.stopped),
            other => Err(FmuError::not_of_type(other, "Boolean")),
        }
    }

    fn get_integer(&mut self, key: Key, _ctx: &Ctx) -> Result<i32, FmuError> {
        match key {
            Key::NoiseSeed => Ok(self.noise_seed.min(i32::MAX as u64) as i32),
            other => Err(FmuError::not_of_type(other, "Integer")),
        }
    }

    fn set_integer(&mut self, key: Key, v: i32, _ctx: &Ctx) -> Result<(), FmuError> {
        match key {
            Key::NoiseSeed if v >= 0 => self.noise_seed = v as u64,
            Key::NoiseSeed => {
                return Err(FmuError::NotPositive {
                    name: "noise_seed",
                    got: v as f64,
                })
            }
            other => return Err(FmuError::read_only(other)),
        }
        self.sim = None;
        Ok(())
    }

    fn get_string(&mut self, key: Key, _ctx: &Ctx) -> Result<String, FmuError> {
        match key {
            Key::ModelFile => Ok(self.model_file.clone()),
            other => Err(FmuError::not_of_type(other, "String")),
        }
    }

    fn set_string(&mut self, key: Key, v: &str, ctx: &Ctx) -> Result<(), FmuError> {
        if key != Key::ModelFile {
            return Err(FmuError::not_of_type(key, "String"));
        }
        if v == self.model_file {
            return Ok(());
        }
        let before = std::mem::replace(&mut self.model_file, v.to_owned());
        // Read it now, so that a bad file is an error of this call.
        match self.nominal(ctx) {
            Ok(m) => {
                self.q0 = std::array::from_fn(|i| m.ready[i]);
                self.sim = None;
                ctx.log.event(|| format!("model_file: {} ({})", v, m.name));
                Ok(())
            }
            Err(e) => {
                self.model_file = before;
                Err(e)
            }
        }
    }

    fn set_boolean(&mut self, key: Key, v: bool, _ctx: &Ctx) -> Result<(), FmuError> {
        match key {
            Key::SaturateTorque => self.saturate_torque = v,
            Key::Friction => self.friction = v,
            Key::TorqueRateLimit => self.torque_rate_limit = v,
            Key::SafetyStop => self.safety_stop = v,
            other => return Err(FmuError::read_only(other)),
        }
        self.sim = None;
        Ok(())
    }

    fn initialize(&mut self, ctx: &Ctx) -> Result<(), FmuError> {
        self.sim(ctx)?;
        ctx.log.event(|| {
            format!(
                "fmi2ExitInitializationMode: plant ready at q0 = {:?}, masses x {}, lengths x {}",
                self.q0, self.mass_scale, self.length_scale
            )
        });
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, _ctx: &Ctx) -> Result<StepOk, FmuError> {
        let substeps = ((h / self.integrator_step) * (1.0 - 1e-12)).ceil().max(1.0) as usize;
        let tau = Vector7::from(self.tau);
        let sim = self.sim.as_mut().ok_or(FmuError::NotInitialised("plant"))?;
        let c = sim.plant.config();
        if c.dt != h || c.substeps != substeps {
            // Another step size: the same robot, state, rate limiter and noise with another integration step.
            sim.plant.set_step(h, substeps)?;
        }
        let was_stopped = sim.plant.stopped.is_some();
        sim.plant
            .step(&tau)
            .map_err(|source| FmuError::PlantStep { t, source })?;
        sim.out = Outputs::of(&mut sim.plant)?;
        if let (false, Some(st)) = (was_stopped, sim.plant.stopped) {
            return Ok(StepOk::Warning(format!(
                "t = {}: safety stop: {}; the arm is frozen",
                t + h,
                st.describe()
            )));
        }
        Ok(StepOk::Ok)
    }
}
