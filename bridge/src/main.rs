//! `tspvc-bridge`: the zenoh nodes of TS-PVC (plant, controller, record) and the benchmark.
//!
//! Exit codes: 0 done (also after SIGINT), 1 error, 2 bad arguments, 3 the controller stopped on a fault
//! (stale or out-of-sequence state, controller failure), 4 the controller found no plant.

use clap::{Parser, Subcommand};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use tspvc_bridge::bench;
use tspvc_bridge::certs;
use tspvc_bridge::error::NodeError;
use tspvc_bridge::nodes::{controller, plant, record};

#[derive(Parser)]
#[command(name = "tspvc-bridge", version, about = "The zenoh bridge of TS-PVC")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// The simulated Panda as a node: publishes its state, applies torque commands.
    Plant(plant::PlantArgs),
    /// The TS-PVC controller as a node: subscribes to the state, publishes commands and diagnostics.
    Controller(controller::ControllerArgs),
    /// Records everything under tspvc/<robot>/ to an MCAP file.
    Record(record::RecordArgs),
    /// Lockstep steps per second and round-trip times beside the in-process loop; 1 kHz realtime misses.
    Bench(bench::BenchArgs),
    /// Makes a test CA and a certificate per role (plant, controller, recorder, observer) for --tls.
    Certs(certs::CertsArgs),
}

/// The process's stop flag, set by SIGINT and SIGTERM.
fn install_stop_handler() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    if let Err(e) = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst)) {
        eprintln!("tspvc-bridge: cannot install the SIGINT handler: {e}");
    }
    flag
}

/// Runs the command; Ok(exit code) when it ran (a controller that stopped on a fault included).
fn run(cli: &Cli, stop: &AtomicBool) -> Result<u8, NodeError> {
    Ok(match &cli.cmd {
        Cmd::Plant(a) => {
            let s = plant::run(a, stop)?;
            u8::from(s.error.is_some())
        }
        Cmd::Record(a) => {
            record::run(a, stop)?;
            0
        }
        Cmd::Controller(a) => {
            let rep = controller::run(a, stop)?;
            if a.json {
                let text =
                    serde_json::to_string_pretty(&rep).map_err(|source| NodeError::Json {
                        what: "the report".into(),
                        source,
                    })?;
                println!("{text}");
            } else if let Some(m) = &rep.metrics {
                println!(
                    "completed {}, T = {:.4} s (T_nom {:.4} s), position RMSE {:.3} mm, angle RMSE {:.4} rad, \
                     torque violation ticks {}, min gamma {:.3}",
                    m.completed, m.t, rep.t_nom, m.rmse_pos_mm, m.rmse_angle_rad,
                    m.torque_violation_ticks, m.min_gamma
                );
            }
            rep.exit_code()
        }
        Cmd::Certs(a) => {
            let written = certs::run(a)?;
            certs::print(a, &written);
            0
        }
        Cmd::Bench(a) => {
            let r = bench::run(a, stop)?;
            if a.json {
                let text = serde_json::to_string_pretty(&r).map_err(|source| NodeError::Json {
                    what: "the figures".into(),
                    source,
                })?;
                println!("{text}");
            } else {
                bench::print(&r);
            }
            0
        }
    })
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let stop = install_stop_handler();
    let node = match &cli.cmd {
        Cmd::Plant(_) => "plant",
        Cmd::Controller(_) => "controller",
        Cmd::Record(_) => "record",
        Cmd::Bench(_) => "bench",
        Cmd::Certs(_) => "certs",
    };
    match run(&cli, &stop) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            let code = e.exit_code();
            let e = anyhow::Error::new(e).context(format!("tspvc-bridge {node}"));
            eprintln!("tspvc-bridge: error: {e:#}");
            ExitCode::from(code)
        }
    }
}
