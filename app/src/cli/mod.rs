//! Command implementations of the `tspvc` binary, the options they share and the one error type they return.
//!
//! The commands that plan (`plan`, `run`, `tune`) build a [`Setup`] the way every tool of the project does
//! (`tspvc_controller::setup`): defaults, then the `--config` file, then the flags as overrides under the
//! file's keys. A flag is checked here, so that its error names the flag; the setup then checks everything
//! again, whichever layer a value came from.

pub mod experiment_cmd;
pub mod model_cmd;
pub mod plan_cmd;
pub mod robustness_cmd;
pub mod run_cmd;
pub mod study_cmd;
pub mod tune_cmd;

use crate::artifacts::ArtifactError;
use crate::job::JobError;
use crate::plots::PlotError;
use serde::de::DeserializeOwned;
use tspvc_controller::config::ConfigError;
use tspvc_controller::files;
use tspvc_controller::model::{Model, ModelError, Vector7};
use tspvc_controller::paper::{Scenario, UnknownScenario};
use tspvc_controller::path::PathError;
use tspvc_controller::plan::PlanError;
use tspvc_controller::setup::{
    parse_joint_vector as parse_joints, Overrides, Setup, SetupError, SetupFile, UsageError,
};
use tspvc_plant_sim::run::RunError;

/// Why a command failed. [`CliError::exit_code`] gives the process's exit code: 2 for bad input (an
/// argument, a file, a setting), 1 for a job that failed on good input (an unreachable path, an infeasible
/// TOPP, a diverging plant, a file that cannot be written).
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A bad command-line argument; the message names it.
    #[error(transparent)]
    Usage(#[from] UsageError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Path(#[from] PathError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Setup(#[from] SetupError),
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Run(#[from] RunError),
    /// The study or the experiment.
    #[error(transparent)]
    Job(#[from] JobError),
    #[error(transparent)]
    Artifact(#[from] ArtifactError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error(transparent)]
    Failed(#[from] anyhow::Error),
}

impl CliError {
    /// 2: bad input; 1: the job failed.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Usage(_)
            | CliError::Model(_)
            | CliError::Path(_)
            | CliError::Config(_)
            | CliError::Setup(_) => 2,
            CliError::Plan(PlanError::Path(_) | PlanError::Model(_) | PlanError::Config(_)) => 2,
            CliError::Plan(_)
            | CliError::Run(_)
            | CliError::Job(_)
            | CliError::Artifact(_)
            | CliError::Plot(_)
            | CliError::Failed(_) => 1,
        }
    }
}

impl From<UnknownScenario> for CliError {
    fn from(e: UnknownScenario) -> Self {
        usage(format!("--scenario: {e}"))
    }
}

/// A usage error naming the argument.
/// The options of the long jobs (`study`, `experiment`, `robustness`): worker threads and progress.
#[derive(clap::Args, Debug)]
pub struct JobArgs {
    /// Worker threads (default: the available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress on stderr.
    #[arg(long)]
    pub quiet: bool,
}

impl JobArgs {
    /// The job of the flags: the worker threads (at least 1; the available cores without the flag), progress
    /// unless `--quiet`.
    pub fn job(&self) -> Result<crate::job::Job, CliError> {
        let threads = match self.threads {
            Some(0) => return Err(usage("--threads: must be at least 1, got 0")),
            Some(n) => n,
            None => tspvc_plant_sim::parallel::default_threads(),
        };
        Ok(crate::job::Job {
            threads,
            progress: !self.quiet,
        })
    }
}

/// A long job's files (MCAP files, plots) written by `write` unless `no_files`, announced on stderr unless
/// `quiet`; the seconds they took (0 when skipped).
pub fn write_files_timed(
    no_files: bool,
    quiet: bool,
    what: &str,
    out: &std::path::Path,
    write: impl FnOnce() -> Result<(), CliError>,
) -> Result<f64, CliError> {
    if no_files {
        return Ok(0.0);
    }
    if !quiet {
        eprintln!("writing {what} to {} ...", out.display());
    }
    let t0 = std::time::Instant::now();
    write()?;
    Ok(t0.elapsed().as_secs_f64())
}

/// The last line of a long job: the JSON file and the report it wrote.
pub fn print_wrote(out: &std::path::Path, json: &str) {
    println!(
        "wrote {} and {}",
        out.join(json).display(),
        out.join("report.md").display()
    );
}

pub fn usage(msg: impl Into<String>) -> CliError {
    CliError::Usage(UsageError(msg.into()))
}

/// Parses `N1,...,N7` into a joint vector; errors name the argument and the offending value.
pub fn parse_joint_vector(arg: &str, text: &str) -> Result<Vector7, CliError> {
    parse_joints(text).map_err(|e| usage(format!("{arg}: {e}")))
}

/// Loads the model file (or the bundled Panda) and applies the perturbation.
pub fn load_model(
    file: Option<&std::path::Path>,
    length_scale: f64,
    mass_scale: f64,
) -> Result<Model, CliError> {
    let length_scale = tspvc_cli::positive("--length-scale", length_scale)?;
    let mass_scale = tspvc_cli::positive("--mass-scale", mass_scale)?;
    Ok(files::read_model_or_panda(file)?.perturbed(length_scale, mass_scale)?)
}

/// Checks q against the joint limits: an error with `strict`, a warning on stderr otherwise.
pub fn check_limits(model: &Model, arg: &str, q: &Vector7, strict: bool) -> Result<(), CliError> {
    if let Some((i, v)) = model.first_outside_limits(q) {
        let msg = format!(
            "{arg}: joint {} = {v} is outside its limits [{}, {}]",
            i + 1,
            model.limits.q_min[i],
            model.limits.q_max[i]
        );
        if strict {
            return Err(usage(msg));
        }
        eprintln!("warning: {msg}");
    }
    Ok(())
}

/// The setup of a command: the `--config` file (when given) and the overrides the command's flags made,
/// with a scenario's presets filled in where neither sets them.
pub fn build_setup<P, R>(
    config: Option<&std::path::Path>,
    mut overrides: Overrides,
    scenario: Option<u8>,
    has_plant: bool,
) -> Result<Setup<P, R>, CliError>
where
    P: DeserializeOwned + Default,
    R: DeserializeOwned + Default,
{
    let file: Option<SetupFile> = match config {
        Some(p) => Some(files::read_setup::<P, R>(p)?),
        None => None,
    };
    if let Some(n) = scenario {
        Scenario::by_number(n)?.fill(file.as_ref(), &mut overrides, has_plant);
    }
    Ok(Setup::build(file.as_ref(), &overrides)?)
}
