//! `tspvc experiment`: the paper's experiment (§VII, Table III, Figures 4-5) in simulation.

use crate::experiment::{run_experiment, write_files, write_reports, ExperimentOptions};
use crate::study::KGammaChoice;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Output folder for experiment.json, report.md, the MCAP files and the figures.
    #[arg(long, default_value = "experiment-out")]
    pub out: PathBuf,
    #[command(flatten)]
    pub job: super::JobArgs,
    /// k_gamma of the PVC runs: "paper" (Table III, the default) or "tuned" (the study's procedure on the
    /// experiment's plant).
    #[arg(long, default_value = "paper", value_parser = super::study_cmd::parse_choice)]
    pub k_gamma: KGammaChoice,
    /// Noise on the measured joint velocity, standard deviation (rad/s) [default 0.001].
    #[arg(long, value_name = "RAD_PER_S", allow_hyphen_values = true)]
    pub dq_noise: Option<f64>,
    /// Seed of that noise [default 1].
    #[arg(long)]
    pub noise_seed: Option<u64>,
    /// Skip the MCAP files and figures (experiment.json and report.md are still written).
    #[arg(long)]
    pub no_files: bool,
}

pub fn run(a: &ExperimentArgs) -> Result<(), super::CliError> {
    let job = a.job.job()?;
    let d = ExperimentOptions::default();
    let dq_noise = a.dq_noise.unwrap_or(d.dq_noise);
    if !(dq_noise.is_finite() && dq_noise >= 0.0) {
        return Err(super::usage(format!(
            "--dq-noise: must be a finite non-negative number, got {dq_noise}"
        )));
    }
    let opts = ExperimentOptions {
        job,
        k_gamma: a.k_gamma,
        dq_noise,
        noise_seed: a.noise_seed.unwrap_or(d.noise_seed),
        record: true,
    };
    let mut result = run_experiment(&opts)?;
    if !a.no_files {
        if !a.job.quiet {
            eprintln!("writing MCAP files and figures to {} ...", a.out.display());
        }
        let t0 = std::time::Instant::now();
        write_files(&mut result, &a.out, job.threads)?;
        result.json.timings.files = t0.elapsed().as_secs_f64();
        result.json.timings.total += result.json.timings.files;
    }
    write_reports(&result.json, &a.out)?;
    print!("{}", crate::experiment::terminal(&result.json));
    println!(
        "wrote {} and {}",
        a.out.join("experiment.json").display(),
        a.out.join("report.md").display()
    );
    Ok(())
}
