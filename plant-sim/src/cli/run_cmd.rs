//! `tspvc run`: one closed-loop run with any controller, PVC setting, scenario, model, path and parameters.

use super::plan_cmd::PlanArgs;
use crate::artifacts::{reference_xy, write_mcap, write_signals, xy_of};
use crate::plant::PlantConfig;
use crate::plots::{path_figure, PathRun};
use crate::run::{run, RunLimits};
use clap::Args;
use serde::Deserialize;
use std::path::PathBuf;
use std::sync::Arc;
use tspvc::config::{ControllerConfig, InfeasiblePolicy, Nullspace};

/// A run file: optional `[controller]`, `[plant]` and `[run]` tables.
#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunFile {
    pub controller: ControllerConfig,
    pub plant: PlantConfig,
    pub run: RunLimits,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub plan: PlanArgs,
    /// A TOML file with [controller], [plant] and [run] tables; flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Nullspace design: 1 (equilibrium), 2 (damping), 3 (joint path).
    #[arg(long)]
    pub controller: Option<u8>,
    /// Path-velocity control on (true) or off (false).
    #[arg(long)]
    pub pvc: Option<bool>,
    /// Scenario of the paper: 1 (plant masses nominal) or 2 (plant masses x 1.1).
    #[arg(long)]
    pub scenario: Option<u8>,
    #[arg(long, allow_hyphen_values = true)]
    pub k_gamma: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    pub alpha: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    pub k_q: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    pub d_q: Option<f64>,
    /// What PVC does when the bounds cross: lower, upper or least.
    #[arg(long)]
    pub policy: Option<String>,
    /// PVC look-ahead in ticks (ours, not in the paper; 0: the paper's PVC).
    #[arg(long)]
    pub lookahead: Option<usize>,
    /// Plant masses and inertias x this (overrides --scenario).
    #[arg(long, allow_hyphen_values = true)]
    pub plant_mass_scale: Option<f64>,
    /// Plant lengths x this.
    #[arg(long, allow_hyphen_values = true)]
    pub plant_length_scale: Option<f64>,
    /// Add Gaz et al. joint friction to the plant.
    #[arg(long)]
    pub friction: bool,
    /// Output folder for the MCAP file and the plots.
    #[arg(long, default_value = "run-out")]
    pub out: PathBuf,
    /// Write no files.
    #[arg(long)]
    pub no_files: bool,
    /// Print the metrics as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The controller, plant and run settings of the file and the flags.
pub fn settings(a: &RunArgs) -> anyhow::Result<(ControllerConfig, PlantConfig, RunLimits)> {
    let mut f = match &a.config {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| super::usage(format!("--config: cannot read {}: {e}", p.display())))?;
            toml::from_str::<RunFile>(&text).map_err(|e| {
                super::usage(format!(
                    "--config {}: {}",
                    p.display(),
                    e.to_string().trim_end().replace('\n', " | ")
                ))
            })?
        }
        None => RunFile::default(),
    };
    let c = &mut f.controller;
    if let Some(n) = a.controller {
        c.controller =
            Nullspace::try_from(n).map_err(|m| super::usage(format!("--controller: {m}")))?;
    }
    if let Some(v) = a.pvc {
        c.pvc = v;
    }
    let mass_error = match a.scenario {
        None => false,
        Some(1) => false,
        Some(2) => true,
        Some(n) => {
            return Err(super::usage(format!(
                "--scenario: unknown scenario {n} (use 1 or 2)"
            )))
        }
    };
    if mass_error {
        f.plant.mass_scale = 1.1;
    }
    if c.k_gamma.is_none() {
        c.k_gamma = Some(c.controller.paper_k_gamma(mass_error));
    }
    if let Some(v) = a.k_gamma {
        c.k_gamma = Some(v);
    }
    if let Some(v) = a.alpha {
        c.alpha = v;
    }
    if let Some(v) = a.k_q {
        c.k_q = Some(v);
    }
    if let Some(v) = a.d_q {
        c.d_q = Some(v);
    }
    if let Some(v) = a.lookahead {
        c.lookahead_ticks = v;
    }
    if let Some(p) = &a.policy {
        c.infeasible_policy = match p.as_str() {
            "lower" => InfeasiblePolicy::PreferLower,
            "upper" => InfeasiblePolicy::PreferUpper,
            "least" => InfeasiblePolicy::LeastViolation,
            other => {
                return Err(super::usage(format!(
                    "--policy: unknown policy \"{other}\" (use lower, upper or least)"
                )))
            }
        };
    }
    c.validate()?;
    if let Some(v) = a.plant_mass_scale {
        f.plant.mass_scale = super::check_scale("--plant-mass-scale", v)?;
    }
    if let Some(v) = a.plant_length_scale {
        f.plant.length_scale = super::check_scale("--plant-length-scale", v)?;
    }
    if a.friction {
        f.plant.friction = true;
    }
    Ok((f.controller, f.plant, f.run))
}

pub fn run_cmd(a: &RunArgs) -> anyhow::Result<()> {
    let (ctrl, plant, limits) = settings(a)?;
    let nominal = super::load_model(a.plan.model.as_deref(), 1.0, 1.0)?;
    let plan = Arc::new(a.plan.plan()?);
    let t0 = std::time::Instant::now();
    let o = run(&plan, &nominal, &ctrl, &plant, &limits, !a.no_files)?;
    let elapsed = t0.elapsed().as_secs_f64();
    let m = &o.metrics;
    if a.json {
        println!("{}", serde_json::to_string_pretty(m)?);
    } else {
        println!(
            "{}{} on {} (plant masses x {}, lengths x {}; controller model lengths x {})",
            ctrl.controller,
            if ctrl.pvc { " + PVC" } else { "" },
            plan.model.name,
            plant.mass_scale,
            plant.length_scale,
            plan.model.length_scale
        );
        println!(
            "T_nom = {:.4} s, T = {:.4} s, dP = {:.1}%, completed: {}",
            plan.t_nom(),
            m.t,
            m.dp * 100.0,
            m.completed
        );
        println!(
            "position RMSE {:.3} mm, e_max {:.3} mm; angle RMSE {:.4} rad, e_max {:.4} rad",
            m.rmse_pos_mm, m.emax_pos_mm, m.rmse_angle_rad, m.emax_angle_rad
        );
        println!(
            "torque violation ticks {} (max excess {:.2} N m), infeasible ticks {}, min gamma {:.3}",
            m.torque_violation_ticks, m.max_torque_excess_nm, m.infeasible_ticks, m.min_gamma
        );
        println!(
            "velocity-limit ticks {}, position-limit ticks {}, path ticks {}, settle ticks {} ({:.1} ms wall)",
            m.velocity_limit_ticks, m.position_limit_ticks, m.ticks, m.settle_ticks, elapsed * 1e3
        );
    }
    if !a.no_files {
        std::fs::create_dir_all(&a.out)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", a.out.display()))?;
        let stem = format!(
            "run_c{}{}",
            ctrl.controller.number(),
            if ctrl.pvc { "_pvc" } else { "" }
        );
        let mcap = a.out.join(format!("{stem}.mcap"));
        write_mcap(&mcap, &o.records)?;
        let title = format!(
            "Controller {}{}",
            ctrl.controller.number(),
            if ctrl.pvc { " + PVC" } else { "" }
        );
        let mut files = vec![mcap];
        files.extend(write_signals(
            &a.out.join(format!("{stem}_signals")),
            &title,
            &o.records,
            &plan.model.limits,
        )?);
        let runs = [PathRun {
            label: title.clone(),
            controller: ctrl.controller.number(),
            pvc: ctrl.pvc,
            xy: xy_of(&o.records),
        }];
        files.extend(path_figure(
            a.out.join(format!("{stem}_path")),
            &title,
            &reference_xy(plan.path.as_ref()),
            &runs,
        )?);
        for f in files {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}
