//! `tspvc plan`: IK joint path and TOPP-RA profile of a path on a (perturbed) model.

use super::{usage, CliError};
use crate::timing::{timed_plan, PlanTimings};
use anyhow::Context;
use clap::Args;
use serde::de::DeserializeOwned;
use serde_json::json;
use std::path::PathBuf;
use tspvc_cli::{positive, LoadArgs};
use tspvc_controller::files;
use tspvc_controller::model::{forward_kinematics, Data, Model, Vector7, NJ};
use tspvc_controller::options::parse_name;
use tspvc_controller::plan::Plan;
use tspvc_controller::setup::{Overrides, Setup};
use tspvc_controller::topp::Scheme;

/// Options shared by the commands that plan: the setup file, and flags that override it (each under the
/// setup key named in its help).
#[derive(Args, Debug, Clone, Default)]
pub struct PlanArgs {
    /// Setup file (TOML with optional [model], [path], [plan], [controller] tables, and for `run` [plant]
    /// and [run]); the flags below override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Path file (TOML with a [path] table); the paper's circle when neither this nor the setup gives one.
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// Model file of the robot: TOML, or its URDF (.urdf) [model.file]; the bundled Panda when absent.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// For a URDF model: the link whose frame is the flange [model.tip_link; default: the end of the chain].
    #[arg(long, value_name = "LINK")]
    pub tip_link: Option<String>,
    /// For a URDF model: a link fixed to the last moving link whose frame is the TCP [model.tcp_frame].
    #[arg(long, value_name = "LINK")]
    pub tcp_frame: Option<String>,
    /// The TCP this far along the TCP frame's (or the flange's) z axis, m [model.tcp_offset; default: the
    /// model file's].
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub tcp_offset: Option<f64>,
    /// Lengths of the controller's model × this [model.length_scale; default 1.05, the paper's].
    #[arg(long, allow_hyphen_values = true)]
    pub length_scale: Option<f64>,
    /// Masses and inertias of the controller's model × this [model.mass_scale; default 1].
    #[arg(long, allow_hyphen_values = true)]
    pub mass_scale: Option<f64>,
    /// Number of TOPP intervals N on the uniform grid [plan.grid_intervals; default 1000].
    #[arg(long)]
    pub grid: Option<usize>,
    /// TOPP discretization: collocation or interpolation [plan.scheme; default collocation].
    #[arg(long, value_parser = parse_scheme)]
    pub scheme: Option<Scheme>,
    /// Number of IK samples along the path [plan.ik.samples; default 201].
    #[arg(long)]
    pub ik_samples: Option<usize>,
    /// IK seed at s = 0, seven numbers [plan.seed; default: the model's ready pose].
    #[arg(long, allow_hyphen_values = true)]
    pub seed: Option<String>,
    /// Add the joint velocity limits to the TOPP [plan.velocity_limits].
    #[arg(long)]
    pub velocity_limits: bool,
    /// Add joint acceleration limits to the TOPP: seven numbers (rad/s²), or `model` for the model file's
    /// qdd_max [plan.acceleration_limits].
    #[arg(long, allow_hyphen_values = true)]
    pub acceleration_limits: Option<String>,
    /// Path speed ṡ at s = 0 (1/s) [plan.sdot_start; default 0].
    #[arg(long, allow_hyphen_values = true)]
    pub sdot_start: Option<f64>,
    /// Path speed ṡ at s = 1 (1/s) [plan.sdot_end; default 0].
    #[arg(long, allow_hyphen_values = true)]
    pub sdot_end: Option<f64>,
    #[command(flatten)]
    pub payload: LoadArgs,
    /// Fraction of each torque limit held back from the nominal profile (the controller keeps the full
    /// limits) [plan.torque_margin; default 0, the paper's setting].
    #[arg(long, allow_hyphen_values = true)]
    pub torque_margin: Option<f64>,
}

fn parse_scheme(s: &str) -> Result<Scheme, String> {
    parse_name(
        "scheme",
        s,
        &[
            ("collocation", Scheme::Collocation),
            ("interpolation", Scheme::Interpolation),
        ],
    )
}

impl PlanArgs {
    /// The overrides of these flags, each checked so that its error names the flag.
    pub fn overrides(&self) -> Result<Overrides, CliError> {
        let mut o = Overrides::new();
        if let Some(f) = &self.path {
            o.set_serialized("path", &files::read_path(f)?)?;
        }
        if let Some(f) = &self.model {
            o.set("model.file", f.to_string_lossy().into_owned());
        }
        for (key, v) in [
            ("model.tip_link", &self.tip_link),
            ("model.tcp_frame", &self.tcp_frame),
        ] {
            if let Some(v) = v {
                o.set(key, v.clone());
            }
        }
        if let Some(v) = self.tcp_offset {
            if !v.is_finite() {
                return Err(usage(format!(
                    "--tcp-offset: must be a finite length (m), got {v}"
                )));
            }
            o.set("model.tcp_offset", v);
        }
        if let Some(v) = self.length_scale {
            o.set("model.length_scale", positive("--length-scale", v)?);
        }
        if let Some(v) = self.mass_scale {
            o.set("model.mass_scale", positive("--mass-scale", v)?);
        }
        if let Some(n) = self.grid {
            if n < 2 {
                return Err(usage(format!("--grid: must be at least 2, got {n}")));
            }
            o.set("plan.grid_intervals", n as i64);
        }
        if let Some(sc) = self.scheme {
            o.set_serialized("plan.scheme", &sc)?;
        }
        if let Some(n) = self.ik_samples {
            if n < 4 {
                return Err(usage(format!("--ik-samples: must be at least 4, got {n}")));
            }
            o.set("plan.ik.samples", n as i64);
        }
        if let Some(t) = &self.seed {
            o.set_joints("plan.seed", &super::parse_joint_vector("--seed", t)?);
        }
        if self.velocity_limits {
            o.set("plan.velocity_limits", true);
        }
        if let Some(t) = self
            .acceleration_limits
            .as_deref()
            .filter(|t| t.trim() == "model")
        {
            o.set("plan.acceleration_limits", t.trim());
        } else if let Some(t) = &self.acceleration_limits {
            let v = super::parse_joint_vector("--acceleration-limits", t)?;
            if let Some(i) = (0..NJ).find(|&i| v[i] <= 0.0) {
                return Err(usage(format!(
                    "--acceleration-limits: joint {} limit must be positive, got {}",
                    i + 1,
                    v[i]
                )));
            }
            o.set_joints("plan.acceleration_limits", &v);
        }
        for (arg, key, v) in [
            ("--sdot-start", "plan.sdot_start", self.sdot_start),
            ("--sdot-end", "plan.sdot_end", self.sdot_end),
            ("--torque-margin", "plan.torque_margin", self.torque_margin),
        ] {
            if let Some(v) = v {
                o.set(key, tspvc_cli::non_negative(arg, v)?);
            }
        }
        Ok(o)
    }

    /// The setup of these options alone (no plant, no run): `tspvc plan`.
    pub fn setup(&self) -> Result<Setup, CliError> {
        Ok(self.build(self.overrides()?, None, false)?.0)
    }

    /// The setup of the `--config` file and the overrides `o` (these flags' and the command's), with the
    /// load flags applied on the load in force; also returns the overrides in force, for a command that
    /// adds more on top.
    pub fn build<P, R>(
        &self,
        mut o: Overrides,
        scenario: Option<u8>,
        has_plant: bool,
    ) -> Result<(Setup<P, R>, Overrides), CliError>
    where
        P: DeserializeOwned + Default,
        R: DeserializeOwned + Default,
    {
        let config = self.config.as_deref();
        let setup = super::build_setup(config, o.clone(), scenario, has_plant)?;
        let load = self.payload.flags()?;
        if load.is_empty() || !load.set_model_load(&mut o, &setup, &nominal(&setup)?)? {
            return Ok((setup, o));
        }
        Ok((
            super::build_setup(config, o.clone(), scenario, has_plant)?,
            o,
        ))
    }
}

/// The nominal robot of a setup: its model file, or the bundled Panda.
pub fn nominal<P, R>(setup: &Setup<P, R>) -> Result<Model, CliError> {
    Ok(files::read_nominal(&setup.model)?)
}

/// Plans a setup and checks the seed against the model's limits (an error naming `--seed`).
pub fn plan_of<P, R>(setup: &Setup<P, R>) -> Result<(Plan, PlanTimings), CliError> {
    let nominal = nominal(setup)?;
    if let Some(seed) = setup.plan.seed {
        let model = setup.controller_model(&nominal)?;
        super::check_limits(&model, "--seed", &Vector7::from(seed), true)?;
    }
    let (plan, t) = timed_plan(|done| setup.plan_observed(&nominal, done));
    Ok((plan?, t))
}

#[derive(Args, Debug)]
pub struct PlanCmdArgs {
    #[command(flatten)]
    pub plan: PlanArgs,
    /// Write the plan on the TOPP grid as JSON: T_nom, s, q, sdot, sddot, tcp_pose.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the TOPP coefficient tables a, b, c (τ = a s̈ + b ṡ² + c) and the IK samples as JSON.
    #[arg(long)]
    pub topp_coefficients: Option<PathBuf>,
}

/// The plan on its TOPP grid, as `--out` writes it.
pub fn plan_json(plan: &Plan) -> serde_json::Value {
    let p = &plan.profile;
    let mut d = Data::new();
    let q: Vec<Vec<f64>> =
        p.s.iter()
            .map(|&s| plan.joint_path.eval(s).q.as_slice().to_vec())
            .collect();
    let sdot: Vec<f64> = p.x.iter().map(|x| x.max(0.0).sqrt()).collect();
    // s̈ is constant on each interval; node i carries the value of the interval it starts (the last node
    // repeats the last interval's).
    let sddot: Vec<f64> = (0..p.s.len()).map(|i| p.u[i.min(p.u.len() - 1)]).collect();
    let poses: Vec<Vec<Vec<f64>>> =
        p.s.iter()
            .map(|&s| {
                let h = forward_kinematics(&plan.model, &mut d, &plan.joint_path.eval(s).q)
                    .to_homogeneous();
                (0..4)
                    .map(|r| (0..4).map(|c| h[(r, c)]).collect())
                    .collect()
            })
            .collect();
    json!({
        "T_nom": plan.t_nom(),
        "s": p.s,
        "q": q,
        "sdot": sdot,
        "sddot": sddot,
        "tcp_pose": poses,
    })
}

/// The TOPP tables and the IK samples, for cross-checking with toppra.
pub fn coefficients_json(plan: &Plan) -> serde_json::Value {
    let pb = &plan.problem;
    let rows = |f: &dyn Fn(&tspvc_controller::topp::Stage) -> &Vec<f64>| -> Vec<Vec<f64>> {
        pb.stages.iter().map(|st| f(st)[..NJ].to_vec()).collect()
    };
    let (knots, qs) = plan.joint_path.samples();
    let lim = &plan.model.limits;
    json!({
        "s": pb.grid,
        "a": rows(&|st| &st.a),
        "b": rows(&|st| &st.b),
        "c": rows(&|st| &st.c),
        "tau_min": lim.tau_min.as_slice(),
        "tau_max": lim.tau_max.as_slice(),
        "scheme": match pb.scheme { Scheme::Collocation => "collocation", Scheme::Interpolation => "interpolation" },
        "ik_s": knots,
        "ik_q": qs.iter().map(|q| q.as_slice().to_vec()).collect::<Vec<_>>(),
        "sdot": plan.profile.x.iter().map(|x| x.max(0.0).sqrt()).collect::<Vec<_>>(),
        "T_nom": plan.t_nom(),
        "model_length_scale": plan.model.length_scale,
        "model_mass_scale": plan.model.mass_scale,
    })
}

pub fn write_json(path: &std::path::Path, v: &serde_json::Value) -> Result<(), CliError> {
    let text = serde_json::to_string(v).context("serialising JSON")?;
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

pub fn run(a: &PlanCmdArgs) -> Result<(), CliError> {
    let t0 = std::time::Instant::now();
    let (plan, t) = plan_of(&a.plan.setup()?)?;
    let total = t0.elapsed().as_secs_f64();
    println!(
        "model: {} (length scale {}, mass scale {})",
        plan.model.name, plan.model.length_scale, plan.model.mass_scale
    );
    println!(
        "T_nom = {:.4} s on {} intervals ({:?})",
        plan.t_nom(),
        plan.profile.u.len(),
        plan.config.scheme
    );
    println!(
        "IK: {} samples, {} LM iterations, worst residual {:.2e} m / {:.2e} rad",
        plan.config.ik.samples,
        plan.joint_path.iterations,
        plan.joint_path.max_position_residual,
        plan.joint_path.max_orientation_residual
    );
    println!(
        "planning time: IK {:.3} ms, TOPP coefficients {:.3} ms, TOPP-RA {:.3} ms, total {:.3} ms",
        t.ik * 1e3,
        t.coefficients * 1e3,
        t.topp * 1e3,
        total * 1e3
    );
    println!(
        "start configuration q_start = {:.4?}",
        plan.q_start().as_slice()
    );
    if let Some(f) = &a.out {
        write_json(f, &plan_json(&plan))?;
        println!("wrote {}", f.display());
    }
    if let Some(f) = &a.topp_coefficients {
        write_json(f, &coefficients_json(&plan))?;
        println!("wrote {}", f.display());
    }
    Ok(())
}
