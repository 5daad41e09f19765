//! `tspvc`: the command-line tool of the TS-PVC project.

use clap::{Parser, Subcommand};
use tspvc_app::cli;

#[derive(Parser)]
#[command(
    name = "tspvc",
    version,
    about = "Task-space path-velocity control for torque-limited redundant manipulators"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate the rigid-body model (pose, Jacobian, J̇q̇, B, g, n, τ) at one state.
    Model(cli::model_cmd::ModelArgs),
    /// Plan a path: IK joint path and time-optimal parameterization (TOPP-RA) on the controller's model.
    Plan(cli::plan_cmd::PlanCmdArgs),
    /// The paper's simulation study (Tables I-II, Figures 1-3): the main job.
    Study(cli::study_cmd::StudyArgs),
    /// The paper's experiment (Table III, Figures 4-5) in simulation: the robot's limits on the plant, the
    /// paper's PVC and ours.
    Experiment(cli::experiment_cmd::ExperimentArgs),
    /// One closed-loop run of the controller against the simulated Panda.
    Run(Box<cli::run_cmd::RunArgs>),
    /// The paper's tuning of k_gamma for one controller and scenario.
    Tune(cli::tune_cmd::TuneArgs),
    /// A sweep of model errors, plant masses, end-effector loads and friction for Controllers 2 and 3 with
    /// the paper's PVC and the robust one.
    Robustness(cli::robustness_cmd::RobustnessArgs),
}

fn main() -> std::process::ExitCode {
    let args = match Cli::try_parse() {
        Ok(a) => a,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => {
            // One line, like every other usage error: clap's first line without its hint.
            let text = e.to_string();
            eprintln!("{}", text.lines().next().unwrap_or("error: bad arguments"));
            return std::process::ExitCode::from(2);
        }
    };
    let result = match &args.command {
        Command::Model(a) => cli::model_cmd::run(a),
        Command::Plan(a) => cli::plan_cmd::run(a),
        Command::Study(a) => cli::study_cmd::run(a),
        Command::Experiment(a) => cli::experiment_cmd::run(a),
        Command::Run(a) => cli::run_cmd::run_cmd(a),
        Command::Tune(a) => cli::tune_cmd::run(a),
        Command::Robustness(a) => cli::robustness_cmd::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", tspvc_cli::one_line(&e));
            std::process::ExitCode::from(e.exit_code())
        }
    }
}
