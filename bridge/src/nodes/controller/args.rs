//! The controller node's options, and the setup and plan they describe (the project's setup layer: the
//! `--config` file, then the options as overrides under the file's keys).

use crate::error::NodeError;
use crate::session::CommonArgs;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::Arc;
use tspvc_cli::{positive, LawArgs, LoadArgs};
use tspvc_controller::config::ControllerConfig;
use tspvc_controller::files;
use tspvc_controller::paper::Scenario;
use tspvc_controller::plan::Plan;
use tspvc_controller::setup::{NoTable, Overrides, Setup, SetupFile};
use tspvc_fmi_host::law::{FmuLaw, ParamValue};

/// Where the controller takes the TCP pose and twist from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TcpSource {
    /// The measured TCP: tcp_pose and tcp_twist of the same stamp as joint_states (the study's setting).
    Measured,
    /// The controller's own model from q, q̇ (`measured_pose = false`); only joint_states is needed.
    Model,
}

/// The controller node's options.
#[derive(Clone, Debug, clap::Args)]
pub struct ControllerArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    #[command(flatten)]
    pub rt: crate::rt::RtArgs,
    /// Setup file (TOML: [model], [path], [plan], [controller], as `tspvc run --config`); the options
    /// below override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub law: LawArgs,
    /// The paper's scenario (1 or 2): picks the paper's k_γ where nothing sets it; the plant's masses are the
    /// plant's option.
    #[arg(long)]
    pub scenario: Option<u8>,
    /// The robot's model file (TOML, a URDF, or a TOML file for a URDF) [model.file; default: the bundled
    /// Panda]; give the plant node the same.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Lengths of the controller's model x this [model.length_scale; default 1.05, the paper's].
    #[arg(long)]
    pub model_length_scale: Option<f64>,
    #[command(flatten)]
    pub load: LoadArgs,
    /// TCP source: measured (tcp_pose + tcp_twist) or model (from q, q̇ with the controller's model)
    /// [controller.measured_pose; default measured].
    #[arg(long, value_enum)]
    pub tcp: Option<TcpSource>,
    /// Ticks after s = 1 before stopping.
    #[arg(long, default_value_t = 100)]
    pub tail_ticks: u64,
    /// Give up when the path is not done within this many T_nom.
    #[arg(long, default_value_t = 5.0)]
    pub time_factor: f64,
    /// Run this long (s of state time after the path controller starts) instead of the stop rule.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Stop commanding when no new state arrives for this long (ms).
    #[arg(long, default_value_t = 200.0)]
    pub state_timeout_ms: f64,
    /// Give up when no plant answers for this long (s).
    #[arg(long, default_value_t = 60.0)]
    pub startup_timeout: f64,
    /// Print the report (run metrics and counters) as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Write every tick (stamp, q, q̇, reported effort, commanded and sent torque) as CSV.
    #[arg(long, value_name = "FILE")]
    pub ticks_out: Option<PathBuf>,
    /// Record the path run as MCAP with the study's tick channels (tspvc-record's recorder).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Host this FMI 2.0 Co-Simulation FMU (.fmu file or unpacked folder) as the path controller instead of
    /// the built-in one; its variables are mapped to the topics by name (q[1..7], dq, p_e, quat_e, v_e,
    /// w_e in; tau[1..7] and the diagnostics out), the setup sets its parameters of the same name.
    #[arg(long, value_name = "FILE")]
    pub fmu: Option<PathBuf>,
}

/// The setup, the plan and the controller configuration of the options.
pub struct Settings {
    pub setup: Setup,
    pub plan: Arc<Plan>,
}

impl Settings {
    pub fn cfg(&self) -> &ControllerConfig {
        &self.setup.controller
    }

    pub fn tcp(&self) -> TcpSource {
        if self.setup.controller.measured_pose {
            TcpSource::Measured
        } else {
            TcpSource::Model
        }
    }
}

impl ControllerArgs {
    /// The overrides of the options.
    fn overrides(&self) -> Result<Overrides, NodeError> {
        let mut o = Overrides::new();
        self.law.set(&mut o)?;
        if let Some(v) = self.model_length_scale {
            o.set("model.length_scale", positive("--model-length-scale", v)?);
        }
        if let Some(f) = &self.model {
            o.set("model.file", f.to_string_lossy().into_owned());
        }
        if let Some(t) = self.tcp {
            o.set("controller.measured_pose", t == TcpSource::Measured);
        }
        Ok(o)
    }

    /// Checks the options, builds the setup and plans it.
    pub fn settings(&self) -> Result<Settings, NodeError> {
        for (name, v) in [
            ("--state-timeout-ms", self.state_timeout_ms),
            ("--startup-timeout", self.startup_timeout),
            ("--time-factor", self.time_factor),
        ] {
            positive(name, v)?;
        }
        let mut o = self.overrides()?;
        let file: Option<SetupFile> = match &self.config {
            Some(p) => Some(files::read_setup::<NoTable, NoTable>(p)?),
            None => None,
        };
        let n = self.scenario.unwrap_or(1);
        let scenario =
            Scenario::by_number(n).map_err(|e| NodeError::argument(format!("--scenario: {e}")))?;
        scenario.fill(file.as_ref(), &mut o, false);
        let mut setup: Setup = Setup::build(file.as_ref(), &o)?;
        let nominal =
            files::read_nominal(&setup.model).map_err(|e| NodeError::argument(e.to_string()))?;
        if self
            .load
            .flags()?
            .set_model_load(&mut o, &setup, &nominal)?
        {
            setup = Setup::build(file.as_ref(), &o)?;
        }
        let plan = Arc::new(setup.plan(&nominal)?);
        Ok(Settings { setup, plan })
    }
}

/// The parameters the setup gives an FMU (set where it has them by name).
pub fn fmu_params(s: &Settings) -> Vec<(&'static str, ParamValue)> {
    let cfg = s.cfg();
    let mut params = vec![
        (
            "controller",
            ParamValue::Integer(cfg.controller.number() as i64),
        ),
        ("pvc", ParamValue::Boolean(cfg.pvc)),
        ("pvc_mode", ParamValue::Text(cfg.pvc_mode.name())),
        ("observer_gain", ParamValue::Real(cfg.observer_gain())),
        ("k_gamma", ParamValue::Real(cfg.k_gamma())),
        (
            "model_length_scale",
            ParamValue::Real(s.setup.model.length_scale),
        ),
        ("measured_pose", ParamValue::Boolean(cfg.measured_pose)),
        (
            "torque_rate_bounds",
            ParamValue::Boolean(cfg.torque_rate_bounds),
        ),
        ("velocity_bounds", ParamValue::Boolean(cfg.velocity_bounds)),
        ("dt", ParamValue::Real(cfg.dt)),
    ];
    // The load of the controller's model, when the setup gives one.
    if let Some(p) = &s.setup.model.payload {
        const COM: [&str; 3] = ["payload_com[1]", "payload_com[2]", "payload_com[3]"];
        const INERTIA: [&str; 6] = [
            "payload_inertia[1]",
            "payload_inertia[2]",
            "payload_inertia[3]",
            "payload_inertia[4]",
            "payload_inertia[5]",
            "payload_inertia[6]",
        ];
        params.push(("payload_mass", ParamValue::Real(p.mass)));
        params.extend(
            COM.iter()
                .zip(p.com)
                .map(|(n, v)| (*n, ParamValue::Real(v))),
        );
        params.extend(
            INERTIA
                .iter()
                .zip(p.inertia.to_array())
                .map(|(n, v)| (*n, ParamValue::Real(v))),
        );
    }
    params
}

/// Loads `--fmu FILE` (instantiated, parameters set, initialised).
pub fn load_fmu(a: &ControllerArgs, s: &Settings) -> Result<Option<FmuLaw>, NodeError> {
    let Some(p) = &a.fmu else {
        return Ok(None);
    };
    let cfg = s.cfg();
    FmuLaw::load(p, &fmu_params(s), cfg.dt, cfg.measured_pose)
        .map(Some)
        .map_err(|source| NodeError::Fmu {
            path: p.display().to_string(),
            source,
        })
}
