//! `tspvc run`: one closed-loop run with any controller, PVC setting, scenario, model, path and parameters.

use super::plan_cmd::{nominal, plan_of, PlanArgs};
use super::{usage, CliError};
use crate::artifacts::{reference_xy, write_mcap, write_signals, xy_of};
use crate::plots::{path_figure, PathRun};
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;
use std::sync::Arc;
use tspvc_cli::{load_flags, positive, BehaviourArgs, LawArgs};
use tspvc_controller::config::InfeasiblePolicy;
use tspvc_controller::controller::LoadIdentification;
use tspvc_controller::model::describe_load;
use tspvc_controller::setup::Setup;
use tspvc_plant_sim::plant::PlantConfig;
use tspvc_plant_sim::run::{run, RunLimits};

/// The setup of `tspvc run`: the library's setup with the plant's and the run's tables.
pub type RunSetup = Setup<PlantConfig, RunLimits>;

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub plan: PlanArgs,
    #[command(flatten)]
    pub law: LawArgs,
    /// Fit the load (and a common link-mass error) at the end of the settle phase and replan on it
    /// [controller.identify_load; default: on with the robust PVC's observer].
    #[arg(long, value_name = "BOOL")]
    pub identify_load: Option<bool>,
    /// Scenario of the paper: 1 (plant masses nominal) or 2 (plant masses x 1.1); fills plant.mass_scale and
    /// the paper's k_gamma where neither the setup file nor a flag sets them.
    #[arg(long)]
    pub scenario: Option<u8>,
    /// [controller.alpha; default 20]
    #[arg(long, allow_hyphen_values = true)]
    pub alpha: Option<f64>,
    /// [controller.k_q; default: the paper's value of the controller]
    #[arg(long, allow_hyphen_values = true)]
    pub k_q: Option<f64>,
    /// [controller.d_q; default: the paper's value of the controller]
    #[arg(long, allow_hyphen_values = true)]
    pub d_q: Option<f64>,
    /// What PVC does when the bounds cross: lower, upper or least [controller.infeasible_policy].
    #[arg(long)]
    pub policy: Option<String>,
    /// PVC look-ahead in ticks (ours, not in the paper; 0: the paper's PVC) [controller.lookahead_ticks].
    #[arg(long)]
    pub lookahead: Option<usize>,
    /// Plant masses and inertias x this [plant.mass_scale].
    #[arg(long, allow_hyphen_values = true)]
    pub plant_mass_scale: Option<f64>,
    /// Plant lengths x this [plant.length_scale].
    #[arg(long, allow_hyphen_values = true)]
    pub plant_length_scale: Option<f64>,
    /// The load the plant really carries, as a [payload] file (e.g. controller/models/franka_hand.toml);
    /// the controller's model keeps its own (--payload): an unmodelled or mismodelled load [plant.payload].
    #[arg(long, value_name = "FILE")]
    pub plant_payload: Option<PathBuf>,
    /// Plant load mass (kg); replaces that part of the plant's load in force [plant.payload.mass].
    #[arg(long, allow_hyphen_values = true)]
    pub plant_payload_mass: Option<f64>,
    /// Plant load centre of mass in the flange frame, x,y,z (m) [plant.payload.com].
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    pub plant_payload_com: Option<String>,
    /// Plant load inertia about its centre of mass, flange axes: xx,xy,xz,yy,yz,zz (kg m^2)
    /// [plant.payload.inertia].
    #[arg(long, allow_hyphen_values = true, value_name = "XX,XY,XZ,YY,YZ,ZZ")]
    pub plant_payload_inertia: Option<String>,
    #[command(flatten)]
    pub behaviour: BehaviourArgs,
    /// The true TCP offset along the flange z axis (m), for a tool other than the model's
    /// [plant.tcp_offset].
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub plant_tcp_offset: Option<f64>,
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

/// The setup of the file and the flags.
pub fn settings(a: &RunArgs) -> Result<RunSetup, CliError> {
    let mut o = a.plan.overrides()?;
    a.law.set(&mut o)?;
    if let Some(v) = a.identify_load {
        o.set("controller.identify_load", v);
    }
    for (key, v) in [
        ("controller.alpha", a.alpha),
        ("controller.k_q", a.k_q),
        ("controller.d_q", a.d_q),
    ] {
        if let Some(v) = v {
            o.set(key, v);
        }
    }
    if let Some(v) = a.lookahead {
        o.set("controller.lookahead_ticks", v as i64);
    }
    if let Some(p) = &a.policy {
        let policy = match p.as_str() {
            "lower" => InfeasiblePolicy::PreferLower,
            "upper" => InfeasiblePolicy::PreferUpper,
            "least" => InfeasiblePolicy::LeastViolation,
            other => {
                return Err(usage(format!(
                    "--policy: unknown policy \"{other}\" (use lower, upper or least)"
                )))
            }
        };
        o.set_serialized("controller.infeasible_policy", &policy)?;
    }
    if let Some(v) = a.plant_mass_scale {
        o.set("plant.mass_scale", positive("--plant-mass-scale", v)?);
    }
    if let Some(v) = a.plant_length_scale {
        o.set("plant.length_scale", positive("--plant-length-scale", v)?);
    }
    a.behaviour.set(
        &mut o,
        a.plant_tcp_offset.map(|v| (v, "--plant-tcp-offset")),
    )?;
    let (setup, mut o): (RunSetup, _) = a.plan.build(o, Some(a.scenario.unwrap_or(1)), true)?;
    let flags = load_flags(
        "--plant-payload",
        a.plant_payload.as_deref(),
        a.plant_payload_mass,
        a.plant_payload_com.as_deref(),
        a.plant_payload_inertia.as_deref(),
    )?;
    if flags.is_empty() {
        return Ok(setup);
    }
    let base = match setup.plant.payload {
        Some(p) => p,
        None => setup.payload_in_force(&nominal(&setup)?),
    };
    o.set_serialized("plant.payload", &flags.on(base)?)?;
    Ok(a.plan.build(o, Some(a.scenario.unwrap_or(1)), true)?.0)
}

pub fn run_cmd(a: &RunArgs) -> Result<(), CliError> {
    let setup = settings(a)?;
    let (ctrl, plant, limits) = (&setup.controller, &setup.plant, &setup.run);
    let nominal = setup.robot(&nominal(&setup)?)?;
    let plan = Arc::new(plan_of(&setup)?.0);
    // What the controller's bounds need of the model, as a setup error (exit code 2) before the run.
    ctrl.check_model(&plan.model.limits)?;
    let t0 = std::time::Instant::now();
    let o = run(&plan, &nominal, ctrl, plant, limits, !a.no_files)?;
    let elapsed = t0.elapsed().as_secs_f64();
    let m = &o.metrics;
    let identified = match &o.identification {
        Some(Ok(id)) => Some(id.describe()),
        Some(Err(e)) => Some(LoadIdentification::failed(e)),
        None => None,
    };
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(m).context("serialising the metrics")?
        );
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
            "load: controller model {}, plant {}",
            describe_load(plan.model.payload()),
            describe_load(plant.payload.as_ref().or(nominal.payload()))
        );
        if let Some(line) = &identified {
            println!("{line}");
        }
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
        if plant.torque_rate_limit {
            println!(
                "torque-rate limiter: clipped on {} of {} plant steps",
                o.counters.rate_limited_steps, o.counters.steps
            );
        }
        if ctrl.robot_limit_bounds() {
            println!(
                "robot-limit bounds: torque clipped to the rate band on {} ticks; rate bound dropped on {}, velocity bound on {} path ticks",
                m.rate_clipped_ticks, m.rate_relaxed_ticks, m.velocity_relaxed_ticks
            );
        }
        if let Some(st) = &m.stopped {
            println!("{}", st.message);
        }
    }
    if !a.no_files {
        std::fs::create_dir_all(&a.out)
            .with_context(|| format!("cannot create {}", a.out.display()))?;
        let stem = format!(
            "run_c{}{}",
            ctrl.controller.number(),
            if ctrl.pvc { "_pvc" } else { "" }
        );
        let mcap = a.out.join(format!("{stem}.mcap"));
        write_mcap(&mcap, &o.records, &o.events, &nominal)?;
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
