//! `tspvc-bridge`: the zenoh nodes of TS-PVC (plant, controller, record) and the benchmark.
//!
//! Exit codes: 0 done (also after SIGINT), 1 error, 2 bad arguments, 3 the controller stopped on a fault
//! (stale or out-of-sequence state, controller failure), 4 the controller found no plant.

use clap::{Parser, Subcommand};
use std::process::ExitCode;
use tspvc_bridge::{bench, controller_node, plant_node, record_node};

#[derive(Parser)]
#[command(name = "tspvc-bridge", version, about = "The zenoh bridge of TS-PVC")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// The simulated Panda as a node: publishes its state, applies torque commands.
    Plant(plant_node::PlantArgs),
    /// The TS-PVC controller as a node: subscribes to the state, publishes commands and diagnostics.
    Controller(controller_node::ControllerArgs),
    /// Records everything under tspvc/<robot>/ to an MCAP file.
    Record(record_node::RecordArgs),
    /// Lockstep steps per second and round-trip times beside the in-process loop; 1 kHz realtime misses.
    Bench(bench::BenchArgs),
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
    let r: anyhow::Result<u8> = match &cli.cmd {
        Cmd::Plant(a) => plant_node::run(a).map(|s| if s.error.is_some() { 1 } else { 0 }),
        Cmd::Record(a) => record_node::run(a).map(|_| 0),
        Cmd::Controller(a) => controller_node::run(a).and_then(|rep| {
            if a.json {
                println!("{}", serde_json::to_string_pretty(&rep)?);
            } else if let Some(m) = &rep.metrics {
                println!(
                    "completed {}, T = {:.4} s (T_nom {:.4} s), position RMSE {:.3} mm, angle RMSE {:.4} rad, \
                     torque violation ticks {}, min gamma {:.3}",
                    m.completed, m.t, rep.t_nom, m.rmse_pos_mm, m.rmse_angle_rad,
                    m.torque_violation_ticks, m.min_gamma
                );
            }
            Ok(match &rep.aborted {
                None => 0,
                Some(w) if w.starts_with("interrupted") => 0,
                Some(w) if w.starts_with("no plant") => 4,
                Some(_) => 3,
            })
        }),
        Cmd::Bench(a) => bench::run(a).and_then(|r| {
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                bench::print(&r);
            }
            Ok(0)
        }),
    };
    match r {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("tspvc-bridge: error: {e:#}");
            if e.downcast_ref::<controller_node::BadArgument>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
