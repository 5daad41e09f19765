//! The setup file of `tspvc run --config` (`Setup<PlantConfig, RunLimits>`: the controller's tables and the
//! `[plant]` and `[run]` tables) against mutated and random text: `SetupFile::parse` and `Setup::build` as
//! `files::read_setup` and the command do, then what the command checks before it plans: the controller's
//! model, the path, and the plant of the setup's robot (`Plant::new`, one step at the gravity torque).
//! 100,000 seeded cases (`controller/tests/common/text_fuzz.rs`), each accepted or refused with a named error,
//! never a panic (bounded: a few seconds in release). Nothing here plans.

#[path = "../../controller/tests/common/setup_seeds.rs"]
mod setup_seeds;
#[path = "../../controller/tests/common/text_fuzz.rs"]
mod text_fuzz;

use setup_seeds::{fuzz_setup, paper_setup, HAND};
use text_fuzz::Outcome;
use tspvc_controller::model::{gravity, Data, Model};
use tspvc_controller::setup::{Setup, SetupError};
use tspvc_plant_sim::plant::{Plant, PlantConfig, PlantError};
use tspvc_plant_sim::run::RunLimits;

type RunSetup = Setup<PlantConfig, RunLimits>;

fn named(e: &dyn std::fmt::Display) -> Outcome {
    Outcome::Rejected(e.to_string())
}

fn setup_error(e: &SetupError) -> Outcome {
    let m = e.to_string();
    let body = m.split_once(": ").map_or("", |(_, b)| b);
    if body.trim().is_empty() {
        return Outcome::Broken(format!("a setup error that does not say what: {e:?}"));
    }
    Outcome::Rejected(m)
}

fn plant_error(e: &PlantError) -> Outcome {
    match e {
        PlantError::Config(m) if m.trim().is_empty() => {
            Outcome::Broken(format!("a plant error that does not say what: {e:?}"))
        }
        _ => named(e),
    }
}

/// The plant sizes a case steps (time, not validity: up to `tspvc_plant_sim::plant::MAX_SUBSTEPS` are valid,
/// and slow to step).
const MAX_SUBSTEPS: usize = 64;

fn check(s: &RunSetup, panda: &Model) -> Outcome {
    if let Err(e) = s.run.validate() {
        return named(&e);
    }
    if let Err(e) = s.controller.validate() {
        return Outcome::Broken(format!("built a setup whose controller is invalid: {e}"));
    }
    if let Err(e) = s.path().build("<setup path>") {
        return named(&e);
    }
    if s.model.file.is_some() {
        return Outcome::Accepted;
    }
    if let Err(e) = s.controller_model(panda) {
        return named(&e);
    }
    let robot = match s.robot(panda) {
        Ok(r) => r,
        Err(e) => return named(&e),
    };
    let mut plant = match Plant::new(&robot, s.plant.clone(), robot.ready) {
        Ok(p) => p,
        Err(e) => return plant_error(&e),
    };
    let m = &plant.model;
    let values = [
        m.links.iter().map(|l| l.mass).sum::<f64>(),
        m.tcp_in_flange().p.norm(),
    ];
    if values.iter().any(|v| !v.is_finite()) {
        return Outcome::Broken(format!(
            "built a plant whose model is not finite: {values:?} (plant {:?})",
            s.plant
        ));
    }
    if s.plant.substeps > MAX_SUBSTEPS {
        return Outcome::Accepted;
    }
    let tau = gravity(&plant.model.clone(), &mut Data::new(), &robot.ready);
    match plant.step(&tau) {
        Ok(()) => {
            let meas = plant.measure();
            // `dq_noise_std` is bounded (it once took 1e308 and gave an infinite measured q̇).
            if meas.q.iter().all(|x| x.is_finite()) && meas.dq.iter().all(|x| x.is_finite()) {
                Outcome::Accepted
            } else {
                Outcome::Broken(format!(
                    "a step of the plant gave {meas:?} (plant {:?})",
                    s.plant
                ))
            }
        }
        Err(e) => plant_error(&e),
    }
}

fn seeds() -> Vec<String> {
    let full = paper_setup(
        "tspvc run --config: every table.",
        "[plan]\ngrid_intervals = 1000\ntorque_margin = 0.0\n",
        &format!(
            "
[plant]
mass_scale = 1.1
length_scale = 1.0
dt = 0.001
substeps = 2
saturate_torque = true
friction = true
torque_rate_limit = true
safety_stop = true
dq_noise_std = 0.01
noise_seed = 7
tcp_offset = 0.11
{HAND}
[run]
time_factor = 5.0
tail_ticks = 100
stop_on_violation = false
"
        ),
    );
    // The plant's and the run's keys one by one, as a tool's flags would set them.
    let short = "[plant]\nmass_scale = 1.0\nsubsteps = 1\nsaturate_torque = false\n\
                 [run]\ntime_factor = 2.0\ntail_ticks = 0\nstop_on_violation = true\n";
    vec![full, short.to_owned()]
}

/// This reader's fragments beside the common ones: the plant's and the run's keys.
const OWN_FRAGMENTS: &[&str] = &[
    "[plant.payload]\nmass = 1.0",
    "dt = 0.0",
    "dt = 1e308",
    "dt = 5e-324",
    "substeps = 0",
    "substeps = 18446744073709551615",
    "length_scale = 1e-308",
    "dq_noise_std = -1.0",
    "dq_noise_std = 1e308",
    "substeps = 1000000",
    "noise_seed = 0",
    "noise_seed = -1",
    "payload = { mass = -1.0 }",
    "payload = { mass = 1.0, inertia = { xx = 1.0, xy = 0.0, xz = 0.0, yy = 0.0, yz = 0.0, zz = 0.0 } }",
    "time_factor = -1.0",
    "time_factor = nan",
    "tail_ticks = 18446744073709551615",
    "tail_ticks = -1",
    "stop_on_violation = 1",
];

#[test]
fn the_run_setup_file_survives_any_input() {
    let panda = Model::panda();
    fuzz_setup::<PlantConfig, RunLimits>(
        "run setup",
        &seeds(),
        OWN_FRAGMENTS,
        71,
        &|s| check(s, &panda),
        &setup_error,
    );
}

/// Regression cases of what the fuzz target found: values that passed and then hung a run or gave an
/// infinite measurement are named errors.
#[test]
fn regression_run_limits_substeps_and_noise_are_bounded() {
    use tspvc_plant_sim::plant::Plant;
    let panda = Model::panda();
    let cfg = |f: &dyn Fn(&mut PlantConfig)| {
        let mut c = PlantConfig::default();
        f(&mut c);
        Plant::new(&panda, c, panda.ready)
            .err()
            .map(|e| e.to_string())
    };
    assert!(cfg(&|c| c.substeps = 1_000_000)
        .unwrap()
        .contains("substeps"));
    assert!(cfg(&|c| c.dq_noise_std = 1e308)
        .unwrap()
        .contains("dq_noise_std"));
    assert!(cfg(&|c| c.substeps = 4).is_none());
    let lim = |time_factor: f64, tail_ticks: u64| {
        RunLimits {
            time_factor,
            tail_ticks,
            stop_on_violation: false,
        }
        .validate()
        .err()
        .map(|e| e.to_string())
    };
    assert!(lim(f64::NAN, 0).unwrap().contains("time_factor"));
    assert!(lim(0.0, 0).unwrap().contains("time_factor"));
    assert!(lim(5.0, u64::MAX).unwrap().contains("tail_ticks"));
    assert_eq!(lim(5.0, 100), None);
}
