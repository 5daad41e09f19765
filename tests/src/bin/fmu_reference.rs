//! `fmu-reference [--out FILE] [--time N]`: the in-process reference of the FMU co-simulation — the study's
//! Controller 3 + PVC run of scenario 1 made by `tspvc_plant_sim::run::run` — as JSON: every tick's commanded
//! torque and phase, the run's metrics, T_nom and q_start. `--time N` also runs it N more times and
//! reports the median wall time of one whole closed-loop run (plan excluded).
//!
//! Used by the Python co-simulation test (`tests/python/test_fmu_cosim.py`) and the benchmark script.

use serde_json::json;
use std::process::ExitCode;
use std::time::Instant;
use tspvc_controller::paper;
use tspvc_tests::reference::{torques, Scenario};

fn main() -> ExitCode {
    let mut out: Option<String> = None;
    let mut repeat = 0usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--out" => out = args.next(),
            "--time" => match args.next().and_then(|n| n.parse().ok()) {
                Some(n) => repeat = n,
                None => {
                    eprintln!("fmu-reference: --time needs a number of runs");
                    return ExitCode::from(2);
                }
            },
            other => {
                eprintln!("fmu-reference: unknown argument {other} (use --out FILE, --time N)");
                return ExitCode::from(2);
            }
        }
    }
    let sc = Scenario::study_c3_pvc_s1();
    let run = sc.run();
    let mut times = Vec::new();
    for _ in 0..repeat {
        let t0 = Instant::now();
        let r = sc.run();
        times.push(t0.elapsed().as_secs_f64());
        assert_eq!(r.records.len(), run.records.len());
    }
    times.sort_by(f64::total_cmp);
    let median = (!times.is_empty()).then(|| times[times.len() / 2]);
    let doc = json!({
        "scenario": format!(
            "study scenario 1 (controller model lengths x {}), Controller 3 + PVC, k_gamma = {}",
            paper::MODEL_LENGTH_SCALE,
            sc.ctrl.k_gamma()
        ),
        "k_gamma": sc.ctrl.k_gamma(),
        "dt": sc.ctrl.dt,
        "t_nom": sc.plan.t_nom(),
        "q_start": sc.q_start(),
        "ticks": run.records.len(),
        "tau": torques(&run),
        "phase": run.records.iter().map(|r| r.command.diag.phase as i32).collect::<Vec<_>>(),
        "metrics": run.metrics,
        "timing": {"runs": times.len(), "median_run_s": median},
    });
    let text = serde_json::to_string(&doc).expect("JSON");
    match out {
        Some(p) => {
            if let Err(e) = std::fs::write(&p, text) {
                eprintln!("fmu-reference: cannot write {p}: {e}");
                return ExitCode::FAILURE;
            }
        }
        None => println!("{text}"),
    }
    ExitCode::SUCCESS
}
