//! The setup-file texts the setup fuzz targets start from (`controller/tests/parsers_fuzz.rs`,
//! `fmu/tests/config_fuzz.rs`, `plant-sim/tests/run_setup_fuzz.rs`, which include this file): the paper's
//! setting table by table, the fragments every setup target gets inserted, and the loop of a setup reader's
//! target. Each target adds the tables and fragments of its own reader; it includes `text_fuzz.rs` beside
//! this file.

#![allow(dead_code)]

use super::text_fuzz::{fuzz, Outcome, Report, CASES};
use serde::de::DeserializeOwned;
use tspvc_controller::setup::{Overrides, Setup, SetupError, SetupFile};

/// `text` read as the tools read a setup file: parsed (file names relative to a folder that does not exist),
/// then built without overrides.
pub fn read_setup<P, R>(text: &str) -> Result<Setup<P, R>, SetupError>
where
    P: DeserializeOwned + Default,
    R: DeserializeOwned + Default,
{
    let base = std::path::Path::new("/nonexistent/tspvc-fuzz");
    let file = SetupFile::parse::<P, R>(text, "fuzz.toml", Some(base))?;
    Setup::build(Some(&file), &Overrides::new())
}

/// The controller's model: the paper's 1.05 lengths, the Panda's flange-to-TCP offset.
pub const MODEL: &str = "[model]
length_scale = 1.05
mass_scale = 1.0
tcp_offset = 0.1034
";

/// A `payload` line (the Franka Hand's parameters), for `[model]` or `[plant]`.
pub const HAND: &str = "payload = { mass = 0.76, com = [-0.0067919, 0.0067919, 0.0311211], inertia = { xx = 0.0017747, xy = 0.0007514, xz = -0.0000058, yy = 0.0017747, yz = 0.0000058, zz = 0.0017029 } }
";

/// The paper's circle.
pub const CIRCLE: &str = r#"
[path]
type = "circle"
center = [0.384, 0.0, 0.413]
radius = 0.2
orientation = [{ axis = "x", deg = 180 }, { axis = "x", deg = 45 }]
"#;

/// Controller 3 with the robust PVC, its observer, the load identification and the torque-rate bounds.
pub const CONTROLLER: &str = r#"
[controller]
controller = 3
pvc = true
pvc_mode = "robust"
k_gamma = 12.0
alpha = 20.0
dt = 0.001
lookahead_ticks = 8
observer_gain = 200.0
identify_load = true
torque_rate_bounds = true
"#;

/// A setup of the controller alone, with another k_γ.
pub const CONTROLLER_ONLY: &str = "[controller]\ncontroller = 1\nk_gamma = 3000.0\n";

/// `# comment`, then [`MODEL`] with the load, [`CIRCLE`], `plan` (a `[plan]` table with what follows it),
/// [`CONTROLLER`] and `rest` (more keys of `[controller]`, then other tables).
pub fn paper_setup(comment: &str, plan: &str, rest: &str) -> String {
    format!("# {comment}\n{MODEL}{HAND}{CIRCLE}\n{plan}{CONTROLLER}{rest}")
}

/// A setup reader's fuzz target: mutations of `seeds` with the common and the reader's `own` fragments, each
/// read with [`read_setup`]; a setup built is judged by `check`, a refusal by `refused`.
pub fn fuzz_setup<P, R>(
    name: &str,
    seeds: &[String],
    own: &[&'static str],
    seed: u64,
    check: &dyn Fn(&Setup<P, R>) -> Outcome,
    refused: &dyn Fn(&SetupError) -> Outcome,
) -> Report
where
    P: DeserializeOwned + Default,
    R: DeserializeOwned + Default,
{
    let run = |text: &str| match read_setup::<P, R>(text) {
        Ok(s) => check(&s),
        Err(e) => refused(&e),
    };
    fuzz(name, seeds, &setup_fragments(own), CASES, seed, &run)
}

/// Table headers and values every setup reader must refuse or take.
pub const SETUP_FRAGMENTS: &[&str] = &[
    "[model]",
    "[path]",
    "[plan]",
    "[plan.ik]",
    "[controller]",
    "[plant]",
    "[plant]\nmass_scale = 1.1",
    "[run]",
    "file = \"\"",
    "length_scale = 1e308",
    "mass_scale = 1e308",
    "tcp_offset = 1e308",
    "controller = 4",
    "pvc_mode = \"fast\"",
    "dt = 0.0",
    "identify_load = true\nobserver_gain = 0.0",
    "grid_intervals = 18446744073709551615",
    "seed = [nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
];

/// [`SETUP_FRAGMENTS`] and a target's own.
pub fn setup_fragments(own: &[&'static str]) -> Vec<&'static str> {
    [SETUP_FRAGMENTS, own].concat()
}
