//! `tspvc tune`: the paper's tuning of k_gamma for one controller and scenario.

use super::plan_cmd::{nominal, plan_of, PlanArgs};
use super::run_cmd::RunSetup;
use super::CliError;
use anyhow::Context;
use clap::Args;
use std::sync::Arc;
use tspvc_controller::paper::Scenario;
use tspvc_plant_sim::tune::tune;

#[derive(Args, Debug)]
pub struct TuneArgs {
    #[command(flatten)]
    pub plan: PlanArgs,
    /// Nullspace design: 1, 2 or 3.
    #[arg(long, default_value_t = 3)]
    pub controller: u8,
    /// Scenario of the paper: 1 (plant masses nominal) or 2 (plant masses x 1.1).
    #[arg(long, default_value_t = 1)]
    pub scenario: u8,
    /// Worker threads (default: the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// PVC look-ahead in ticks (ours, not in the paper; 0: the paper's PVC).
    #[arg(long)]
    pub lookahead: Option<usize>,
    /// The PVC law tuned: paper (the paper's procedure on its law, the default) or robust (ours)
    /// [controller.pvc_mode].
    #[arg(long, default_value = "paper")]
    pub pvc_mode: tspvc_controller::config::PvcMode,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: &TuneArgs) -> Result<(), CliError> {
    let threads = a
        .threads
        .unwrap_or_else(tspvc_plant_sim::parallel::default_threads)
        .max(1);
    let mut o = a.plan.overrides()?;
    tspvc_cli::set_controller(&mut o, a.controller)?;
    o.set("controller.pvc", true);
    o.set("controller.pvc_mode", a.pvc_mode.name());
    if let Some(v) = a.lookahead {
        o.set("controller.lookahead_ticks", v as i64);
    }
    let (setup, _): (RunSetup, _) = a.plan.build(o, Some(a.scenario), true)?;
    let (cfg, plant) = (&setup.controller, &setup.plant);
    let c = cfg.controller;
    let nominal = setup.robot(&nominal(&setup)?)?;
    let plan = Arc::new(plan_of(&setup)?.0);
    let t0 = std::time::Instant::now();
    let scenario = Scenario::by_number(a.scenario)?;
    let r = tune(&plan, &nominal, cfg, plant, threads)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).context("serialising")?
        );
        return Ok(());
    }
    println!(
        "{c} + PVC, scenario {} (plant masses x {}), {} candidates in {:.2} s:",
        a.scenario,
        plant.mass_scale,
        r.candidates.len(),
        t0.elapsed().as_secs_f64()
    );
    for k in &r.candidates {
        println!(
            "  k_gamma = {:>8.2}: {}",
            k.k_gamma,
            if k.violations == 0 && k.completed {
                "no violation"
            } else {
                "violates"
            }
        );
    }
    match r.k_gamma {
        Some(k) => println!(
            "smallest k_gamma without torque violations: {k:.2} (paper: {})",
            scenario.k_gamma(c)
        ),
        None => println!(
            "no k_gamma in [0, 3000] removes the torque violations (paper: {})",
            scenario.k_gamma(c)
        ),
    }
    Ok(())
}
