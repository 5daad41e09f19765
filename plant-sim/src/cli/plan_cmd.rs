//! `tspvc plan`: IK joint path and TOPP-RA profile of a path on a (perturbed) model.

use clap::Args;
use serde_json::json;
use std::path::PathBuf;
use tspvc::ik::PANDA_QR;
use tspvc::model::{forward_kinematics, Data, NJ};
use tspvc::path::PathDescription;
use tspvc::plan::{Plan, PlanConfig};
use tspvc::topp::Scheme;

/// Options shared by the commands that plan: path, model, perturbation, planner settings.
#[derive(Args, Debug, Clone)]
pub struct PlanArgs {
    /// Path file (TOML with a [path] table); the paper's circle when absent.
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// Model file (TOML); the bundled Panda when absent.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Lengths of the controller's model × this (the paper's controller model: 1.05).
    #[arg(long, default_value_t = 1.05, allow_hyphen_values = true)]
    pub length_scale: f64,
    /// Masses and inertias of the controller's model × this.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub mass_scale: f64,
    /// Number of TOPP intervals N on the uniform grid.
    #[arg(long, default_value_t = 1000)]
    pub grid: usize,
    /// TOPP discretization: collocation or interpolation.
    #[arg(long, default_value = "collocation", value_parser = parse_scheme)]
    pub scheme: Scheme,
    /// Number of IK samples along the path.
    #[arg(long, default_value_t = 201)]
    pub ik_samples: usize,
    /// IK seed at s = 0 (seven numbers); the Robotics Toolbox's `qr` when absent.
    #[arg(long, allow_hyphen_values = true)]
    pub seed: Option<String>,
    /// Add the joint velocity limits to the TOPP.
    #[arg(long)]
    pub velocity_limits: bool,
    /// Add joint acceleration limits (rad/s², seven numbers) to the TOPP.
    #[arg(long, allow_hyphen_values = true)]
    pub acceleration_limits: Option<String>,
    /// Path speed ṡ at s = 0 (1/s).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub sdot_start: f64,
    /// Path speed ṡ at s = 1 (1/s).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub sdot_end: f64,
    /// Fraction of each torque limit held back from the nominal profile (the controller keeps the full
    /// limits); 0 is the paper's setting.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub torque_margin: f64,
}

fn parse_scheme(s: &str) -> Result<Scheme, String> {
    match s {
        "collocation" => Ok(Scheme::Collocation),
        "interpolation" => Ok(Scheme::Interpolation),
        other => Err(format!(
            "unknown scheme \"{other}\" (use collocation or interpolation)"
        )),
    }
}

impl PlanArgs {
    /// Builds the plan these options describe.
    pub fn plan(&self) -> anyhow::Result<Plan> {
        let model = super::load_model(self.model.as_deref(), self.length_scale, self.mass_scale)?;
        let path = match &self.path {
            Some(f) => PathDescription::from_file(f)?,
            None => PathDescription::paper_circle(),
        };
        let seed = match &self.seed {
            Some(t) => {
                let v = super::parse_joint_vector("--seed", t)?;
                super::check_limits(&model, "--seed", &v, true)?;
                let mut a = [0.0; NJ];
                a.copy_from_slice(v.as_slice());
                a
            }
            None => PANDA_QR,
        };
        if self.grid < 2 {
            return Err(super::usage(format!(
                "--grid: must be at least 2, got {}",
                self.grid
            )));
        }
        if self.ik_samples < 4 {
            return Err(super::usage(format!(
                "--ik-samples: must be at least 4, got {}",
                self.ik_samples
            )));
        }
        let acceleration_limits = match &self.acceleration_limits {
            Some(t) => {
                let v = super::parse_joint_vector("--acceleration-limits", t)?;
                if let Some(i) = (0..NJ).find(|&i| v[i] <= 0.0) {
                    return Err(super::usage(format!(
                        "--acceleration-limits: joint {} limit must be positive, got {}",
                        i + 1,
                        v[i]
                    )));
                }
                let mut a = [0.0; NJ];
                a.copy_from_slice(v.as_slice());
                Some(a)
            }
            None => None,
        };
        for (arg, v) in [
            ("--sdot-start", self.sdot_start),
            ("--sdot-end", self.sdot_end),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(super::usage(format!(
                    "{arg}: must be a finite non-negative speed, got {v}"
                )));
            }
        }
        let mut cfg = PlanConfig {
            seed,
            grid_intervals: self.grid,
            scheme: self.scheme,
            velocity_limits: self.velocity_limits,
            acceleration_limits,
            sdot_start: self.sdot_start,
            sdot_end: self.sdot_end,
            torque_margin: self.torque_margin,
            ..PlanConfig::default()
        };
        cfg.ik.samples = self.ik_samples;
        Ok(Plan::new(model, path, cfg)?)
    }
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
    let rows = |f: &dyn Fn(&tspvc::topp::Stage) -> &Vec<f64>| -> Vec<Vec<f64>> {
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

pub fn write_json(path: &std::path::Path, v: &serde_json::Value) -> anyhow::Result<()> {
    let text = serde_json::to_string(v)?;
    std::fs::write(path, text).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}

pub fn run(a: &PlanCmdArgs) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let plan = a.plan.plan()?;
    let total = t0.elapsed().as_secs_f64();
    let t = &plan.timings;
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
