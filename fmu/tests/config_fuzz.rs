//! The controller FMU's `config` parameter against mutated and random input, through the model's Rust API
//! (`ControllerFmu::set_string(Key::Config, …)`, what `fmi2SetString` calls). The parameter names a setup
//! file (absolute, or relative to the FMU's resources folder) that is read and checked when it is set; the
//! setup in force is built when a parameter is read and planned at `fmi2ExitInitializationMode`.
//!
//! - the string: 100,000 mutations of file names (relative and absolute, missing, folders, NUL bytes, very
//!   long names, a model file instead of a setup file), with and without a resources folder;
//! - the file it names: 100,000 mutations of setup files (`controller/tests/common/text_fuzz.rs`), each set
//!   and, when accepted, read back through the parameters in force (the setup built, the nominal model
//!   loaded); one accepted file in 50, at most 200, is planned as well (`initialize`: IK and TOPP-RA, some
//!   milliseconds each), on a grid of at most 2000 intervals and at most 400 IK samples of at most 400
//!   iterations (beyond that a plan is merely slow; `regression_*` keep the bounds of what is refused).
//!
//! Every case is accepted or refused with a named error, never a panic (bounded: a few seconds per target in
//! release).

#[path = "../../controller/tests/common/setup_seeds.rs"]
mod setup_seeds;
#[path = "../../controller/tests/common/text_fuzz.rs"]
mod text_fuzz;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use setup_seeds::{paper_setup, setup_fragments, CONTROLLER_ONLY};
use std::cell::{Cell, RefCell};
use std::path::{Path, PathBuf};
use text_fuzz::{fuzz, guarded, Outcome, CASES};
use tspvc_controller::model::PANDA_TOML;
use tspvc_controller::setup::{NoTable, Overrides, Setup, SetupFile};
use tspvc_fmu::controller::{ControllerFmu, Key};
use tspvc_fmu::fmi2::log::Logger;
use tspvc_fmu::fmi2::State;
use tspvc_fmu::model::{Ctx, FmuModel};
use tspvc_fmu::FmuError;

/// A resources folder of this test's own: `panda.toml` (as an FMU ships it), `setup.toml` (the file the
/// cases write), a folder `sub/`. On tmpfs where there is one (`/dev/shm`): the file is written once a
/// case, which takes a millisecond on this project's disk.
fn resources(name: &str) -> PathBuf {
    let shm = Path::new("/dev/shm");
    let tmp = if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    };
    let dir = tmp.join(format!("tspvc-config-fuzz-{name}-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(dir.join("panda.toml"), PANDA_TOML).unwrap();
    std::fs::write(dir.join("setup.toml"), "[controller]\ncontroller = 2\n").unwrap();
    dir
}

/// The error of a set or get: its message, which must say something.
fn fmu_error(e: &FmuError) -> Outcome {
    let m = e.to_string();
    if matches!(e, FmuError::Panic(_)) {
        return Outcome::Broken(format!("a caught panic: {m}"));
    }
    if matches!(e, FmuError::NoValue { .. } | FmuError::NotOfType { .. }) {
        // Defects of the model's table, never an input's fault.
        return Outcome::Broken(format!("an error of the model's own table: {m}"));
    }
    Outcome::Rejected(m)
}

/// Paths the cases must not name: devices and kernel files (the readers stop after 16 MiB, but `/dev/zero`
/// would cost that much per case; `regression_an_endless_config_file_is_refused` checks it once).
fn is_special(p: &str) -> bool {
    p.starts_with("/proc")
        || p.starts_with("/sys")
        || Path::new(p).components().any(|c| {
            matches!(
                c.as_os_str().to_str(),
                Some(
                    "zero"
                        | "random"
                        | "urandom"
                        | "full"
                        | "stdin"
                        | "stdout"
                        | "tty"
                        | "fd"
                        | "console"
                        | "mem"
                        | "kmsg"
                        | "port"
                        | "self"
                )
            )
        })
}

/// After a set that was accepted: the parameters in force read back (the setup built, the nominal model
/// loaded). The values are the file's: a NaN radius or load is refused when the FMU plans, not when the file
/// is read (as a parameter set to one is), so only an error of the model's own table is wrong here.
fn read_back(fmu: &mut ControllerFmu, ctx: &Ctx, config: &str) -> Outcome {
    match fmu.get_string(Key::Config, ctx) {
        Ok(s) if s == config => {}
        other => return Outcome::Broken(format!("config reads back as {other:?}, not {config:?}")),
    }
    for key in [Key::Alpha, Key::TcpOffset] {
        if let Err(e) = fmu.get_real(key, ctx) {
            return fmu_error(&e);
        }
    }
    match fmu.get_integer(Key::Controller, ctx) {
        Ok(1..=3) => Outcome::Accepted,
        Ok(n) => Outcome::Broken(format!("controller in force is {n}")),
        Err(e) => fmu_error(&e),
    }
}

const STRING_SEEDS: &[&str] = &[
    "setup.toml",
    "./setup.toml",
    "sub/../setup.toml",
    "",
    "missing.toml",
    "sub",
    ".",
    "panda.toml",
    "setup.toml\0",
    "sub/\0/setup.toml",
    "setup.toml ",
    " setup.toml",
    "setup.toml\n",
    "file:///setup.toml",
    "~/setup.toml",
    "../setup.toml",
    "セットアップ.toml",
];

const STRING_PIECES: &[&str] = &[
    "/",
    "..",
    ".",
    "\0",
    "%20",
    "%00",
    "\\",
    "sub/",
    "setup.toml",
    "panda.toml",
    " ",
    "\n",
    "~",
    "*",
    "?",
    "\u{feff}",
    "é",
    "🦀",
];

fn mutate_string(base: &str, rng: &mut StdRng) -> String {
    let mut s: Vec<char> = base.chars().collect();
    for _ in 0..rng.random_range(1..4) {
        let n = s.len();
        match rng.random_range(0..6) {
            0 if n > 0 => {
                let i = rng.random_range(0..n);
                s[i] = char::from_u32((s[i] as u32) ^ (1 << rng.random_range(0..7))).unwrap_or('?');
            }
            1 if n > 0 => {
                let i = rng.random_range(0..n);
                let k = rng.random_range(1..4).min(n - i);
                s.drain(i..i + k);
            }
            2 | 3 => {
                let i = rng.random_range(0..=n);
                let p = STRING_PIECES[rng.random_range(0..STRING_PIECES.len())];
                s.splice(i..i, p.chars());
            }
            4 => {
                // A very long name (beyond NAME_MAX or PATH_MAX).
                let k = [255, 256, 4095, 4096, 10_000][rng.random_range(0..5)];
                s.extend(std::iter::repeat('a').take(k));
            }
            _ => s.truncate(rng.random_range(0..=n)),
        }
    }
    s.into_iter().collect()
}

#[test]
fn the_config_string_survives_any_input() {
    let dir = resources("string");
    let log = Logger::silent();
    let absolute = dir.join("setup.toml").to_string_lossy().into_owned();
    let mut seeds: Vec<String> = STRING_SEEDS.iter().map(|s| s.to_string()).collect();
    seeds.push(absolute.clone());
    seeds.push(dir.join("sub").to_string_lossy().into_owned());
    seeds.push(dir.join("panda.toml").to_string_lossy().into_owned());
    let mut rng = StdRng::seed_from_u64(61);
    let start = std::time::Instant::now();
    let (mut ok, mut err, mut skipped) = (0usize, 0usize, 0usize);
    let mut fmu = ControllerFmu::new();
    let mut kinds = std::collections::BTreeMap::new();
    for case in 0..CASES {
        let v = mutate_string(&seeds[case % seeds.len()], &mut rng);
        if is_special(&v) {
            skipped += 1;
            continue;
        }
        let with_resources = rng.random_bool(0.8);
        let res = with_resources.then_some(dir.as_path());
        let ctx = Ctx {
            log: &log,
            resources: res,
            state: State::Instantiated,
        };
        let r = guarded(|| match fmu.set_string(Key::Config, &v, &ctx) {
            Ok(()) => read_back(&mut fmu, &ctx, &v),
            Err(e) => fmu_error(&e),
        });
        match r {
            Ok(Outcome::Accepted) => ok += 1,
            Ok(Outcome::Rejected(m)) if m.trim().len() > 8 => {
                err += 1;
                if std::env::var_os("FUZZ_SHAPES").is_some() {
                    let kind: String = m
                        .replace(&*dir.to_string_lossy(), "<res>")
                        .chars()
                        .take(100)
                        .collect();
                    *kinds.entry(kind).or_insert(0usize) += 1;
                }
            }
            other => panic!(
                "case {case}: config {v:?} (resources {res:?}): {other:?}; the file: {:?}",
                std::fs::read_to_string(dir.join("setup.toml"))
            ),
        }
        if rng.random_range(0..64) == 0 {
            fmu = ControllerFmu::new();
        }
    }
    println!(
        "config string: {CASES} cases, {ok} accepted, {err} rejected, {skipped} skipped (device paths), {:.2} s",
        start.elapsed().as_secs_f64()
    );
    for (k, n) in &kinds {
        println!("  {n:7} {k}");
    }
    assert!(
        ok > CASES / 100 && err > CASES / 10,
        "{ok} accepted, {err} rejected"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Setup files as the FMU takes them (no `[plant]`, no `[run]`): every table, a model file of the resources
/// folder, a line path, the defaults.
fn setup_seeds() -> Vec<String> {
    let full = paper_setup(
        "The controller FMU's setup: the paper's setting, every table given.",
        r#"[plan]
grid_intervals = 400
scheme = "Collocation"
acceleration_limits = "model"
torque_margin = 0.05

[plan.ik]
samples = 101
max_iterations = 200
redundancy = { type = "posture", q = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.78], gain = 0.5 }
"#,
        "",
    );
    let line = r#"[model]
length_scale = 1.0
[path]
type = "line"
from = [0.4, -0.1, 0.4]
to = [0.4, 0.1, 0.45]
orientation = [{ axis = "x", deg = 180 }]
[plan]
grid_intervals = 200
velocity_limits = true
sdot_end = 0.0
[plan.ik]
samples = 51
[controller]
controller = 2
pvc_mode = "paper"
"#;
    vec![full, line.to_owned(), CONTROLLER_ONLY.to_owned()]
}

/// This reader's fragments beside the common ones: model files the resources hold or not, plan sizes.
const OWN_SETUP_FRAGMENTS: &[&str] = &[
    "[run]\ntail_ticks = 5",
    "file = \"panda.toml\"",
    "file = \"missing.toml\"",
    "file = \"sub\"",
    "file = \"setup.toml\"",
    "tip_link = \"flange\"",
    "radius = 1e308",
    "center = [nan, 0.0, 0.0]",
    "lookahead_ticks = 1001",
    "grid_intervals = 1",
    "samples = 18446744073709551615",
    "max_iterations = 0",
    "seed = [9.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
    "acceleration_limits = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0]",
    "sdot_start = -1.0",
    "sdot_end = 1e308",
    "torque_margin = 0.95",
    "path = { type = \"poses\", pose = [] }",
];

/// The plan sizes the sampled full applies keep to (time, not validity: bigger values plan, slowly).
fn small_plan(text: &str, dir: &Path) -> bool {
    let Ok(f) = SetupFile::parse::<NoTable, NoTable>(text, "x", Some(dir)) else {
        return false;
    };
    let Ok(s) = Setup::<NoTable, NoTable>::build(Some(&f), &Overrides::new()) else {
        return false;
    };
    let ik = &s.plan.ik;
    s.plan.grid_intervals <= 2000 && ik.samples <= 400 && ik.max_iterations <= 400
}

#[test]
fn the_config_file_survives_any_input() {
    let dir = resources("file");
    let log = Logger::silent();
    let file = dir.join("setup.toml");
    let absolute = file.to_string_lossy().into_owned();
    let fmu = RefCell::new(ControllerFmu::new());
    let accepted = Cell::new(0usize);
    let planned = Cell::new(0usize);
    let plan_time = Cell::new(std::time::Duration::ZERO);
    let report = fuzz(
        "config file",
        &setup_seeds(),
        &setup_fragments(OWN_SETUP_FRAGMENTS),
        CASES,
        62,
        &|text| {
            if let Err(e) = std::fs::write(&file, text) {
                panic!("cannot write {}: {e}", file.display());
            }
            let relative = accepted.get() % 2 == 0;
            let v = if relative { "setup.toml" } else { &absolute };
            let ctx = Ctx {
                log: &log,
                resources: Some(&dir),
                state: State::Instantiated,
            };
            let mut fmu = fmu.borrow_mut();
            if let Err(e) = fmu.set_string(Key::Config, v, &ctx) {
                return fmu_error(&e);
            }
            match read_back(&mut fmu, &ctx, v) {
                Outcome::Accepted => {}
                other => return other,
            }
            accepted.set(accepted.get() + 1);
            if accepted.get() % 50 != 1 || planned.get() >= 200 || !small_plan(text, &dir) {
                return Outcome::Accepted;
            }
            // The full apply: a fresh instance (as after fmi2Instantiate) set to the file and initialised.
            planned.set(planned.get() + 1);
            let t = std::time::Instant::now();
            let mut fresh = ControllerFmu::new();
            let r = fresh.set_string(Key::Config, v, &ctx).and_then(|()| {
                fresh.initialize(&Ctx {
                    state: State::InitializationMode,
                    ..ctx
                })
            });
            plan_time.set(plan_time.get() + t.elapsed());
            match r {
                Ok(()) => match fresh.get_real(Key::TNom, &ctx) {
                    Ok(t) if t.is_finite() && t > 0.0 => Outcome::Accepted,
                    other => Outcome::Broken(format!("planned, with T_nom {other:?}")),
                },
                Err(e) => fmu_error(&e),
            }
        },
    );
    println!(
        "config file: {} accepted sets read back, {} planned in {:.2} s",
        accepted.get(),
        planned.get(),
        plan_time.get().as_secs_f64()
    );
    assert!(planned.get() >= 100, "only {} full applies", planned.get());
    let _ = report;
    let _ = std::fs::remove_dir_all(&dir);
}

/// A config file with `[plan] grid_intervals = 9223372036854775807` (or `[plan.ik] samples` so) is read
/// and checked without complaint (the plan's sizes are the planner's to check), and
/// `fmi2ExitInitializationMode` panicked with "capacity overflow" (caught at the C ABI as "internal
/// error"). It is a named error of the plan now.
#[test]
fn regression_a_huge_plan_size_in_the_config_file_is_a_named_error() {
    let dir = resources("regression");
    let log = Logger::silent();
    for (text, key) in [
        (
            "[plan]\ngrid_intervals = 9223372036854775807\n",
            "grid_intervals",
        ),
        ("[plan.ik]\nsamples = 9223372036854775807\n", "samples"),
    ] {
        std::fs::write(dir.join("setup.toml"), text).unwrap();
        let ctx = Ctx {
            log: &log,
            resources: Some(&dir),
            state: State::Instantiated,
        };
        let mut fmu = ControllerFmu::new();
        fmu.set_string(Key::Config, "setup.toml", &ctx).unwrap();
        let r = guarded(|| {
            fmu.initialize(&Ctx {
                state: State::InitializationMode,
                ..ctx
            })
        });
        let e = r
            .unwrap_or_else(|p| panic!("{text}: panicked: {p}"))
            .unwrap_err()
            .to_string();
        assert!(e.contains(key) && e.contains("at most"), "{text}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `config = "/dev/zero"` (noted as a gap by the fuzz target, which keeps clear of special files) read
/// without end: the setup file is read up to `tspvc_controller::files::MAX_FILE_BYTES` and refused beyond,
/// naming the file, and the instance keeps its setup.
#[test]
fn regression_an_endless_config_file_is_refused() {
    if !Path::new("/dev/zero").exists() {
        return;
    }
    let log = Logger::silent();
    let ctx = Ctx {
        log: &log,
        resources: None,
        state: State::Instantiated,
    };
    let mut fmu = ControllerFmu::new();
    let e = fmu
        .set_string(Key::Config, "/dev/zero", &ctx)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/dev/zero") && e.contains("larger than 16 MiB"),
        "{e}"
    );
    assert_eq!(fmu.get_string(Key::Config, &ctx).unwrap(), "");
}
