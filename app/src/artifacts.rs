//! Files of a run or of the study: one MCAP recording per run, Figure 1-style path plots, Figure 2/3-style
//! signal plots, `study.json` and `report.md`. Everything is written after the runs, off the control loop.

use crate::plots::{path_figure, signals_figure, PathRun};
use crate::study::StudyResult;
use std::path::{Path, PathBuf};
use tspvc_controller::controller::Phase;
use tspvc_controller::model::{Limits, Model, NJ};
use tspvc_controller::paper::SCENARIOS;
use tspvc_controller::path::PosePath;
use tspvc_plant_sim::parallel::parallel_map;
use tspvc_plant_sim::run::{RunEvent, RunOutcome, TickRecord};
use tspvc_record::TickRecorder;

/// A failure while writing files; names the file.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {message}")]
pub struct ArtifactError {
    pub path: String,
    pub message: String,
}

/// The error of writing `path`.
pub(crate) fn err(path: &Path, e: impl std::fmt::Display) -> ArtifactError {
    ArtifactError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes every tick of a run to an MCAP file, with `robot` drawn (its URDF on `/robot_description`, its
/// links on `/tf`).
pub fn write_mcap(
    path: &Path,
    records: &[TickRecord],
    events: &[RunEvent],
    robot: &Model,
) -> Result<(), ArtifactError> {
    let mut rec = TickRecorder::create(path)
        .and_then(|r| r.with_robot(robot))
        .map_err(|e| err(path, e))?;
    for r in records {
        rec.write_tick(r).map_err(|e| err(path, e))?;
    }
    for e in events {
        rec.write_event(e.time, e.level, "tspvc run", &e.message)
            .map_err(|x| err(path, x))?;
    }
    rec.finish().map_err(|e| err(path, e))?;
    Ok(())
}

fn limits_arrays(l: &Limits) -> ([f64; NJ], [f64; NJ]) {
    let mut lo = [0.0; NJ];
    let mut hi = [0.0; NJ];
    lo.copy_from_slice(l.tau_min.as_slice());
    hi.copy_from_slice(l.tau_max.as_slice());
    (lo, hi)
}

/// The TCP path in the x–y plane while on the path.
pub fn xy_of(records: &[TickRecord]) -> Vec<(f64, f64)> {
    records
        .iter()
        .filter(|r| r.command.diag.phase == Phase::Path)
        .map(|r| (r.p_e.x, r.p_e.y))
        .collect()
}

/// The reference path in the x–y plane.
pub fn reference_xy(path: &dyn PosePath) -> Vec<(f64, f64)> {
    (0..=400)
        .map(|k| {
            let p = path.eval(k as f64 / 400.0).p;
            (p.x, p.y)
        })
        .collect()
}

/// Writes the signals plot of one run; returns the files written.
pub fn write_signals(
    base: &Path,
    title: &str,
    records: &[TickRecord],
    limits: &Limits,
) -> Result<Vec<PathBuf>, ArtifactError> {
    let (lo, hi) = limits_arrays(limits);
    signals_figure(base, title, records, &lo, &hi).map_err(|e| err(base, e))
}

/// `p` relative to `out` (as `files` lists name them).
pub(crate) fn rel(out: &Path, p: &Path) -> String {
    p.strip_prefix(out).unwrap_or(p).display().to_string()
}

/// The file stem of a study run.
pub fn run_stem(scenario_key: &str, controller: u8, pvc: bool) -> String {
    format!(
        "{scenario_key}_c{controller}{}",
        if pvc { "_pvc" } else { "" }
    )
}

/// Writes one run's `{stem}.mcap` and its signals plot `{stem}_signals` (titled `title`) into `out`; the
/// files written, relative to `out`.
pub(crate) fn write_run_files(
    out: &Path,
    stem: &str,
    title: &str,
    o: &RunOutcome,
    robot: &Model,
) -> Result<Vec<String>, ArtifactError> {
    let limits = &robot.limits;
    let mcap = out.join(format!("{stem}.mcap"));
    write_mcap(&mcap, &o.records, &o.events, robot)?;
    let mut files = vec![rel(out, &mcap)];
    let signals = write_signals(
        &out.join(format!("{stem}_signals")),
        title,
        &o.records,
        limits,
    )?;
    files.extend(signals.iter().map(|f| rel(out, f)));
    Ok(files)
}

/// Writes the study's MCAP files and plots into `out`, filling the `files` lists of the JSON.
pub fn write_study_files(
    result: &mut StudyResult,
    out: &Path,
    threads: usize,
) -> Result<(), ArtifactError> {
    std::fs::create_dir_all(out).map_err(|e| err(out, e))?;
    let reference = reference_xy(result.plan.path.as_ref());
    // (scenario, run index) jobs; each writes its MCAP file and its signals plot.
    let jobs: Vec<(usize, usize)> = result
        .outcomes
        .iter()
        .enumerate()
        .flat_map(|(si, runs)| (0..runs.len()).map(move |ri| (si, ri)))
        .collect();
    let outcomes = &result.outcomes;
    let json = &result.json;
    let nominal = &result.nominal;
    let written = parallel_map(
        &jobs,
        threads,
        |&(si, ri)| -> Result<Vec<String>, ArtifactError> {
            let o: &RunOutcome = &outcomes[si][ri];
            let r = &json.scenarios[si].runs[ri];
            let stem = run_stem(SCENARIOS[si].key, r.controller, r.pvc);
            let title = format!(
                "{}: Controller {}{}",
                SCENARIOS[si].name,
                r.controller,
                if r.pvc { " + PVC" } else { "" }
            );
            write_run_files(out, &stem, &title, o, nominal)
        },
    );
    for (&(si, ri), files) in jobs.iter().zip(written) {
        result.json.scenarios[si].runs[ri].files = files?;
    }
    for (si, sc) in SCENARIOS.iter().enumerate() {
        let runs: Vec<PathRun> = result.outcomes[si]
            .iter()
            .zip(&result.json.scenarios[si].runs)
            .map(|(o, r)| PathRun {
                label: format!(
                    "Controller {}{}",
                    r.controller,
                    if r.pvc { " + PVC" } else { "" }
                ),
                controller: r.controller,
                pvc: r.pvc,
                xy: xy_of(&o.records),
            })
            .collect();
        let base = out.join(format!("{}_path", sc.key));
        let title = format!("Figure 1 ({}): TCP paths in the x-y plane", sc.name);
        let files = path_figure(&base, &title, &reference, &runs).map_err(|e| err(&base, e))?;
        result.json.scenarios[si].files = files.iter().map(|f| rel(out, f)).collect();
    }
    Ok(())
}

/// Writes `study.json` and `report.md`.
pub fn write_study_reports(result: &StudyResult, out: &Path) -> Result<(), ArtifactError> {
    std::fs::create_dir_all(out).map_err(|e| err(out, e))?;
    let json_path = out.join("study.json");
    let text = serde_json::to_string_pretty(&result.json).map_err(|e| err(&json_path, e))?;
    std::fs::write(&json_path, text).map_err(|e| err(&json_path, e))?;
    let md = out.join("report.md");
    std::fs::write(&md, crate::report::markdown(&result.json)).map_err(|e| err(&md, e))?;
    Ok(())
}
