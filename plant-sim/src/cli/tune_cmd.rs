//! `tspvc tune`: the paper's tuning of k_gamma for one controller and scenario.

use super::plan_cmd::PlanArgs;
use crate::plant::PlantConfig;
use crate::study::study_controller;
use crate::tune::tune;
use clap::Args;
use std::sync::Arc;
use tspvc::config::Nullspace;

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
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: &TuneArgs) -> anyhow::Result<()> {
    let c = Nullspace::try_from(a.controller)
        .map_err(|m| super::usage(format!("--controller: {m}")))?;
    let mass_scale = match a.scenario {
        1 => 1.0,
        2 => 1.1,
        n => {
            return Err(super::usage(format!(
                "--scenario: unknown scenario {n} (use 1 or 2)"
            )))
        }
    };
    let threads = a
        .threads
        .unwrap_or_else(crate::parallel::default_threads)
        .max(1);
    let nominal = super::load_model(a.plan.model.as_deref(), 1.0, 1.0)?;
    let plan = Arc::new(a.plan.plan()?);
    let plant = PlantConfig {
        mass_scale,
        ..PlantConfig::default()
    };
    let t0 = std::time::Instant::now();
    let mut cfg = study_controller(c, true, None);
    if let Some(v) = a.lookahead {
        cfg.lookahead_ticks = v;
    }
    let r = tune(&plan, &nominal, &cfg, &plant, threads)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!(
        "{c} + PVC, scenario {} (plant masses x {mass_scale}), {} candidates in {:.2} s:",
        a.scenario,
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
            c.paper_k_gamma(a.scenario == 2)
        ),
        None => println!(
            "no k_gamma in [0, 3000] removes the torque violations (paper: {})",
            c.paper_k_gamma(a.scenario == 2)
        ),
    }
    Ok(())
}
