//! `tspvc study`: the paper's simulation study in one command.

use crate::artifacts::{write_study_files, write_study_reports};
use crate::study::{run_study, KGammaChoice, StudyOptions};
use clap::Args;
use std::path::PathBuf;
use tspvc_controller::options::parse_name;

#[derive(Args, Debug)]
pub struct StudyArgs {
    /// Output folder for study.json, report.md, the MCAP files and the plots.
    #[arg(long, default_value = "study-out")]
    pub out: PathBuf,
    #[command(flatten)]
    pub job: super::JobArgs,
    /// k_gamma of the PVC runs: "tuned" (the paper's procedure on this simulator) or "paper" (Tables I-II).
    #[arg(long, default_value = "tuned", value_parser = parse_choice)]
    pub k_gamma: KGammaChoice,
    /// PVC look-ahead in ticks (ours, not in the paper; 0: the paper's PVC, bounds of the current tick only).
    #[arg(long)]
    pub lookahead: Option<usize>,
    #[command(flatten)]
    pub payload: tspvc_cli::LoadArgs,
    /// The robot's limits: the plant's torque-rate limiter (libfranka 0.9) and safety stop on a joint
    /// limit on every run, and the PVC runs with the torque-rate and velocity bounds (ours).
    #[arg(long)]
    pub robot_limits: bool,
    /// Skip the MCAP files and plots (study.json and report.md are still written).
    #[arg(long)]
    pub no_files: bool,
    /// Another robot: its model file (TOML, a URDF, or a TOML file for a URDF); the same scenarios and
    /// runs, without the paper's published numbers.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Another path (a TOML file with a [path] table) than the paper's circle.
    #[arg(long, value_name = "FILE")]
    pub path: Option<PathBuf>,
}

pub(super) fn parse_choice(s: &str) -> Result<KGammaChoice, String> {
    parse_name(
        "choice",
        s,
        &[
            ("tuned", KGammaChoice::Tuned),
            ("paper", KGammaChoice::Paper),
        ],
    )
}

pub fn run(a: &StudyArgs) -> Result<(), super::CliError> {
    let job = a.job.job()?;
    let load = a.payload.flags()?;
    let payload = if load.is_empty() {
        None
    } else {
        Some(load.on(tspvc_controller::model::PayloadDescription::NONE)?)
    };
    let opts = StudyOptions {
        job,
        payload,
        k_gamma: a.k_gamma,
        record: !a.no_files,
        robot_limits: a.robot_limits,
        robot: a
            .model
            .as_ref()
            .map(tspvc_controller::files::read_model)
            .transpose()?,
        path: a
            .path
            .as_ref()
            .map(tspvc_controller::files::read_path)
            .transpose()?,
        ..StudyOptions::default()
    };
    let opts = StudyOptions {
        lookahead_ticks: a.lookahead.unwrap_or(opts.lookahead_ticks),
        ..opts
    };
    let mut result = run_study(&opts)?;
    let files = super::write_files_timed(
        a.no_files,
        a.job.quiet,
        "MCAP files and plots",
        &a.out,
        || Ok(write_study_files(&mut result, &a.out, job.threads)?),
    )?;
    result.json.timings.files = files;
    result.json.timings.total += files;
    write_study_reports(&result, &a.out)?;
    print!("{}", crate::report::terminal(&result.json));
    super::print_wrote(&a.out, "study.json");
    Ok(())
}
