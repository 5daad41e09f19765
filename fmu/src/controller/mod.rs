//! The `tspvc_controller` FMU: the TS-PVC controller of [`tspvc_controller::controller`] on a plan of
//! [`tspvc_controller::plan`], one controller tick per communication step.
//!
//! - `fmi2ExitInitializationMode` plans (IK + TOPP) the setup's path on the controller's model (the nominal
//!   robot with the `[model]` perturbation: lengths × `model_length_scale`, masses × `model_mass_scale`); so
//!   does the first get of an output or a calculated parameter (`T_nom`, `q_start`) in Initialization Mode,
//!   so that they are known there.
//! - `fmi2DoStep(t, h)` reads the inputs set before it (the plant's state at t), runs one tick and holds the
//!   command on the outputs over [t, t + h]. h must equal the control interval `dt` (1 ms by default): the
//!   controller is a sampled system with one tick per step, and any other h is rejected with the reason.
//! - The parameters are the project's setup ([`parameters`]): the `config` parameter names a setup file,
//!   the same file `tspvc run --config` takes, and each parameter set through `fmi2Set*` overrides its key
//!   of it ([`variables::setup_key`]). Precedence: a set value, the file, the default (the paper's
//!   setting; `k_gamma`, `K_q`, `D_q` those of the chosen controller). A get returns the value in force.
//! - `s_ddot_min`, `s_ddot_max` and `s_ddot_cap` are ±1e300 where the bound is ±∞ (no PVC, settling, done,
//!   no look-ahead).
//!
//! Files: [`variables`] (keys, table, setup keys), [`parameters`] (the setup layers), [`run`] (the plan,
//! the controller, the last command).

pub mod parameters;
pub mod run;
pub mod variables;

use crate::error::FmuError;
use crate::model::{Ctx, FmuModel, ModelInfo, StepOk};
use crate::variables::Variable;
use parameters::Parameters;
use run::Run;
use tspvc_controller::config::{ControllerConfig, Nullspace};
use variables::setup_key;
pub use variables::{Key, IN_DQ, IN_LEN, IN_PE, IN_Q, IN_QUAT, IN_VE, IN_WE};

/// The largest `lookahead_ticks`: the controller configuration's.
const MAX_LOOKAHEAD_TICKS: i32 = tspvc_controller::config::MAX_LOOKAHEAD_TICKS as i32;

/// The controller FMU's model.
#[derive(Clone, Debug)]
pub struct ControllerFmu {
    params: Parameters,
    /// The inputs: q, dq, p_e, quat_e, v_e, w_e (offsets `IN_*`).
    inputs: [f64; IN_LEN],
    /// Planned for the parameters in force; None after a parameter changed.
    run: Option<Run>,
}

impl ControllerFmu {
    /// The run, planned now unless already done for the current parameters.
    fn run(&mut self, ctx: &Ctx) -> Result<&mut Run, FmuError> {
        if self.run.is_none() {
            let setup = self.params.setup()?;
            let nominal = self.params.nominal(&setup, ctx.resources)?;
            self.run = Some(Run::new(&setup, &nominal, ctx.log)?);
        }
        self.run
            .as_mut()
            .ok_or(FmuError::NotInitialised("controller"))
    }

    /// A parameter set: the plan no longer holds.
    fn set(&mut self, key: Key, value: impl Into<toml::Value>) -> Result<(), FmuError> {
        self.params.set(key, value)?;
        self.run = None;
        Ok(())
    }
}

impl FmuModel for ControllerFmu {
    type Key = Key;

    fn info() -> ModelInfo {
        ModelInfo {
            model_identifier: "tspvc_controller",
            description: "TS-PVC: task-space path-velocity control of a torque-limited redundant arm \
                          (Jia, Karayiannidis, Olofsson 2025); plans at fmi2ExitInitializationMode, one \
                          controller tick per fmi2DoStep, h = dt",
            variable_step: false,
            default_stop: 3.0,
            default_step: ControllerConfig::default().dt,
        }
    }

    fn variables() -> Vec<Variable<Key>> {
        variables::table()
    }

    fn new() -> Self {
        let mut inputs = [0.0; IN_LEN];
        for inp in &variables::INPUTS {
            inputs[inp.offset..inp.offset + inp.start.len()].copy_from_slice(inp.start);
        }
        ControllerFmu {
            params: Parameters::default(),
            inputs,
            run: None,
        }
    }

    #[inline]
    fn get_real(&mut self, key: Key, ctx: &Ctx) -> Result<f64, FmuError> {
        // The hot path: the outputs of the last tick.
        if let Some(v) = self.run.as_ref().and_then(|r| r.real(key)) {
            return Ok(v);
        }
        match key {
            Key::In(i) => Ok(self.inputs[i]),
            _ if setup_key(key).is_some() => self.params.real(key, ctx.resources),
            // Outputs and calculated parameters: planned on first use.
            _ => self
                .run(ctx)?
                .real(key)
                .ok_or_else(|| FmuError::not_of_type(key, "Real")),
        }
    }

    #[inline]
    fn set_real(&mut self, key: Key, v: f64, ctx: &Ctx) -> Result<(), FmuError> {
        match key {
            Key::In(i) => {
                self.inputs[i] = v;
                Ok(())
            }
            _ if variables::is_payload(key) => {
                self.params.set_payload(key, v, ctx.resources)?;
                self.run = None;
                Ok(())
            }
            _ => self.set(key, v),
        }
    }

    fn get_integer(&mut self, key: Key, ctx: &Ctx) -> Result<i32, FmuError> {
        match key {
            Key::Phase => Ok(self.run(ctx)?.phase()),
            _ => self.params.integer(key, ctx.resources),
        }
    }

    fn set_integer(&mut self, key: Key, v: i32, _ctx: &Ctx) -> Result<(), FmuError> {
        match key {
            Key::Controller => {
                Nullspace::from_number(v.into())?;
            }
            Key::LookaheadTicks if !(0..=MAX_LOOKAHEAD_TICKS).contains(&v) => {
                return Err(FmuError::OutOfRange {
                    name: "lookahead_ticks",
                    min: 0,
                    max: MAX_LOOKAHEAD_TICKS.into(),
                    got: v.into(),
                })
            }
            _ => {}
        }
        self.set(key, i64::from(v))
    }

    fn get_boolean(&mut self, key: Key, ctx: &Ctx) -> Result<bool, FmuError> {
        match key {
            Key::Feasible => Ok(self.run(ctx)?.feasible()),
            Key::Saturated => Ok(self.run(ctx)?.saturated()),
            _ => self.params.boolean(key, ctx.resources),
        }
    }

    fn set_boolean(&mut self, key: Key, v: bool, _ctx: &Ctx) -> Result<(), FmuError> {
        self.set(key, v)
    }

    fn get_string(&mut self, key: Key, _ctx: &Ctx) -> Result<String, FmuError> {
        match key {
            Key::Config => Ok(self.params.config().to_owned()),
            Key::PvcMode => self.params.string(key, _ctx.resources),
            other => Err(FmuError::not_of_type(other, "String")),
        }
    }

    fn set_string(&mut self, key: Key, v: &str, ctx: &Ctx) -> Result<(), FmuError> {
        if key == Key::PvcMode {
            if !matches!(v, "robust" | "paper") {
                return Err(FmuError::UnknownChoice {
                    name: "pvc_mode",
                    choices: "\"robust\", \"paper\"",
                    got: v.to_owned(),
                });
            }
            return self.set(key, v);
        }
        if key != Key::Config {
            return Err(FmuError::read_only(key));
        }
        self.run = None;
        if let Some(path) = self.params.set_config(v, ctx.resources)? {
            ctx.log.event(|| format!("config: read {}", path.display()));
        }
        Ok(())
    }

    fn initialize(&mut self, ctx: &Ctx) -> Result<(), FmuError> {
        let run = self.run(ctx)?;
        let (t, dt) = (run.plan.t_nom(), run.dt());
        ctx.log
            .event(|| format!("fmi2ExitInitializationMode: ready, T_nom = {t:.6} s, dt = {dt} s"));
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, ctx: &Ctx) -> Result<StepOk, FmuError> {
        let run = self
            .run
            .as_mut()
            .ok_or(FmuError::NotInitialised("controller"))?;
        run.step(&self.inputs, t, h, ctx.log)
    }
}
