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
    tspvc_cli::non_negative("--dq-noise", dq_noise)?;
    let opts = ExperimentOptions {
        job,
        k_gamma: a.k_gamma,
        dq_noise,
        noise_seed: a.noise_seed.unwrap_or(d.noise_seed),
        record: true,
    };
    let mut result = run_experiment(&opts)?;
    let files = super::write_files_timed(
        a.no_files,
        a.job.quiet,
        "MCAP files and figures",
        &a.out,
        || Ok(write_files(&mut result, &a.out, job.threads)?),
    )?;
    result.json.timings.files = files;
    result.json.timings.total += files;
    write_reports(&result.json, &a.out)?;
    print!("{}", crate::experiment::terminal(&result.json));
    super::print_wrote(&a.out, "experiment.json");
    Ok(())
}
