//! `tspvc`: the command-line tool of the TS-PVC project.

use clap::{Parser, Subcommand};
use tspvc_sim::cli::{self, UsageError};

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
}

fn main() {
    let args = Cli::parse();
    let result = match &args.command {
        Command::Model(a) => cli::model_cmd::run(a),
    };
    if let Err(e) = result {
        let usage = e.downcast_ref::<UsageError>().is_some()
            || e.downcast_ref::<tspvc::model::ModelError>().is_some();
        eprintln!("error: {e:#}");
        std::process::exit(if usage { 2 } else { 1 });
    }
}
