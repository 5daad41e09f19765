//! `tspvc robustness`: the sweep of [`crate::robustness`], its JSON, report and heat maps.

use crate::plots::robustness_figures;
use crate::robustness::{load_table, markdown, run_sweep, summary_table, SweepOptions};
use anyhow::Context;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct RobustnessArgs {
    /// Output folder for robustness.json, report.md and the heat maps.
    #[arg(long, default_value = "robustness-out")]
    pub out: PathBuf,
    #[command(flatten)]
    pub job: super::JobArgs,
    /// Skip the heat maps.
    #[arg(long)]
    pub no_plots: bool,
    /// The robust PVC's load identification at the end of the settle phase (false: to see what it buys).
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set)]
    pub identify_load: bool,
}

pub fn run(a: &RobustnessArgs) -> Result<(), super::CliError> {
    let job = a.job.job()?;
    let opts = SweepOptions {
        job,
        identify_load: a.identify_load,
        ..SweepOptions::default()
    };
    let j = run_sweep(&opts).map_err(anyhow::Error::from)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("creating the output folder {}", a.out.display()))?;
    let json_path = a.out.join("robustness.json");
    let text = serde_json::to_string_pretty(&j).context("serialising robustness.json")?;
    std::fs::write(&json_path, text).with_context(|| format!("writing {}", json_path.display()))?;
    let mut figures = Vec::new();
    if !a.no_plots {
        for p in robustness_figures(&j, &a.out)? {
            if let Some(name) = p.file_name() {
                figures.push(name.to_string_lossy().into_owned());
            }
        }
    }
    let report = a.out.join("report.md");
    std::fs::write(&report, markdown(&j, &figures))
        .with_context(|| format!("writing {}", report.display()))?;
    print!("{}", summary_table(&j));
    println!();
    print!("{}", load_table(&j));
    let robust_fail = j
        .rows
        .iter()
        .filter(|r| r.pvc_mode == tspvc_controller::config::PvcMode::Robust && !r.passes)
        .count();
    println!(
        "\n{} runs in {:.1} s on {} threads; robust-PVC runs that fail a criterion: {robust_fail}",
        j.rows.len(),
        j.wall_time,
        j.threads
    );
    println!(
        "wrote {}, {} and {} figure files",
        json_path.display(),
        report.display(),
        figures.len()
    );
    Ok(())
}
