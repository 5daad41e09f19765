//! The paper's simulation study (§VI): two scenarios × Controllers 1–3 × PVC off/on, the tuning of k_γ,
//! the metrics of Tables I and II beside the published ones, and the paper's findings checked against the
//! computed numbers.

use crate::paper::{paper_row, PaperRow, PAPER_T_NOM};
use crate::parallel::parallel_map;
use crate::plant::PlantConfig;
use crate::run::{run, RunError, RunLimits, RunMetrics, RunOutcome};
use crate::tune::{tune, TuneResult};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;
use tspvc::config::{ControllerConfig, Nullspace};
use tspvc::model::Model;
use tspvc::path::PathDescription;
use tspvc::plan::{Plan, PlanConfig, PlanError};

/// A scenario of §VI.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Scenario {
    pub name: &'static str,
    /// File-name friendly key.
    pub key: &'static str,
    /// The controller's model: every length × this.
    pub model_length_scale: f64,
    /// The plant: every mass and inertia × this.
    pub plant_mass_scale: f64,
}

/// Scenario 1 (Table I) and scenario 2 (Table II).
pub const SCENARIOS: [Scenario; 2] = [
    Scenario {
        name: "length error 5%",
        key: "s1_length",
        model_length_scale: 1.05,
        plant_mass_scale: 1.0,
    },
    Scenario {
        name: "length error 5%, mass error 10%",
        key: "s2_length_mass",
        model_length_scale: 1.05,
        plant_mass_scale: 1.1,
    },
];

/// Which k_γ the PVC runs use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum KGammaChoice {
    /// The paper's procedure on our simulator: the smallest k_γ ≤ 3000 without torque violations (3000
    /// when none is found).
    #[default]
    Tuned,
    /// The values printed in Tables I and II.
    Paper,
}

/// Options of the study.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    pub threads: usize,
    pub k_gamma: KGammaChoice,
    pub plan: PlanConfig,
    /// Keep every tick of every run (for MCAP files and plots).
    pub record: bool,
    /// Print progress on stderr.
    pub progress: bool,
    /// The PVC look-ahead of every PVC run and of the tuning (ours; 0: the paper's PVC).
    pub lookahead_ticks: usize,
}

impl Default for StudyOptions {
    fn default() -> Self {
        StudyOptions {
            threads: crate::parallel::default_threads(),
            k_gamma: KGammaChoice::Tuned,
            plan: PlanConfig::default(),
            record: true,
            progress: true,
            lookahead_ticks: ControllerConfig::default().lookahead_ticks,
        }
    }
}

/// One run of the study as written to `study.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunJson {
    pub controller: u8,
    pub pvc: bool,
    /// The k_γ used (null without PVC).
    pub k_gamma: Option<f64>,
    /// The tuned k_γ (null without PVC, or when no k_γ ≤ 3000 removes the violations).
    pub k_gamma_tuned: Option<f64>,
    pub k_gamma_paper: Option<f64>,
    pub alpha: f64,
    /// Null for Controller 2 (no stiffness).
    #[serde(rename = "K_q")]
    pub k_q: Option<f64>,
    #[serde(rename = "D_q")]
    pub d_q: f64,
    pub completed: bool,
    #[serde(rename = "T")]
    pub t: f64,
    #[serde(rename = "dP")]
    pub dp: f64,
    pub rmse_pos_mm: f64,
    pub rmse_angle_rad: f64,
    pub emax_pos_mm: f64,
    pub emax_angle_rad: f64,
    pub torque_violation_ticks: u64,
    #[serde(rename = "max_torque_excess_Nm")]
    pub max_torque_excess_nm: f64,
    pub infeasible_ticks: u64,
    pub min_gamma: f64,
    pub velocity_limit_ticks: u64,
    pub position_limit_ticks: u64,
    pub ticks: u64,
    pub settle_ticks: u64,
    pub paper: Option<PaperRow>,
    /// Files written for this run, relative to the output folder.
    pub files: Vec<String>,
}

/// One scenario of `study.json`.
#[derive(Clone, Debug, Serialize)]
pub struct ScenarioJson {
    pub name: String,
    pub model_length_scale: f64,
    pub plant_mass_scale: f64,
    #[serde(rename = "T_nom")]
    pub t_nom: f64,
    #[serde(rename = "T_nom_paper")]
    pub t_nom_paper: f64,
    pub runs: Vec<RunJson>,
    pub files: Vec<String>,
}

/// One of the paper's findings, checked on our numbers.
#[derive(Clone, Debug, Serialize)]
pub struct Finding {
    pub claim: String,
    pub reproduced: bool,
    /// The numbers the verdict rests on.
    pub evidence: String,
}

/// Wall-clock times of the study's stages (s).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct StudyTimings {
    pub planning: f64,
    pub tuning: f64,
    pub runs: f64,
    pub files: f64,
    pub total: f64,
}

/// `study.json`.
#[derive(Clone, Debug, Serialize)]
pub struct StudyJson {
    pub scenarios: Vec<ScenarioJson>,
    pub findings: Vec<Finding>,
    pub k_gamma_choice: KGammaChoice,
    /// The PVC look-ahead in ticks (ours; 0 = the paper's PVC).
    pub lookahead_ticks: usize,
    pub threads: usize,
    pub timings: StudyTimings,
}

/// A study failure.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Run(#[from] RunError),
    #[error("study: {0}")]
    Io(String),
}

/// The study's numbers and the recorded runs (scenario-major, then C1..C3 without PVC, then with PVC).
pub struct StudyResult {
    pub json: StudyJson,
    pub plan: Arc<Plan>,
    pub outcomes: Vec<Vec<RunOutcome>>,
}

/// The controller configuration of a study run: the paper's parameters (Table I/II).
pub fn study_controller(
    controller: Nullspace,
    pvc: bool,
    k_gamma: Option<f64>,
) -> ControllerConfig {
    let (k_q, d_q) = controller.paper_gains();
    ControllerConfig {
        controller,
        pvc,
        k_gamma: if pvc { k_gamma } else { None },
        k_q: Some(k_q),
        d_q: Some(d_q),
        ..ControllerConfig::default()
    }
}

fn say(opts: &StudyOptions, msg: &str) {
    if opts.progress {
        eprintln!("{msg}");
    }
}

/// Plans the paper's circle on the +5 % model and runs the whole study.
pub fn run_study(opts: &StudyOptions) -> Result<StudyResult, StudyError> {
    let t_start = Instant::now();
    let study_controller = |c: Nullspace, pvc: bool, k: Option<f64>| ControllerConfig {
        lookahead_ticks: opts.lookahead_ticks,
        ..study_controller(c, pvc, k)
    };
    let nominal = Model::panda();
    let model = nominal
        .perturbed(SCENARIOS[0].model_length_scale, 1.0)
        .map_err(|e| StudyError::Io(e.to_string()))?;
    say(
        opts,
        "planning the paper's circle on the controller model (lengths x 1.05) ...",
    );
    let plan = Arc::new(Plan::new(
        model,
        PathDescription::paper_circle(),
        opts.plan.clone(),
    )?);
    let t_plan = t_start.elapsed().as_secs_f64();
    say(
        opts,
        &format!(
            "  T_nom = {:.4} s (paper {PAPER_T_NOM} s); IK {:.2} ms, coefficients {:.2} ms, TOPP {:.2} ms",
            plan.t_nom(),
            plan.timings.ik * 1e3,
            plan.timings.coefficients * 1e3,
            plan.timings.topp * 1e3
        ),
    );

    // Tuning of k_γ per scenario and controller (PVC runs).
    let t_tune0 = Instant::now();
    let mut tuned: Vec<[Option<TuneResult>; 3]> = vec![[None, None, None], [None, None, None]];
    if opts.k_gamma == KGammaChoice::Tuned {
        say(
            opts,
            "tuning k_gamma (smallest value in [0, 3000] without torque violations) ...",
        );
        let jobs: Vec<(usize, Nullspace)> = (0..SCENARIOS.len())
            .flat_map(|s| Nullspace::ALL.into_iter().map(move |c| (s, c)))
            .collect();
        // The candidates of one tuning run in parallel already; tune the six problems one after another.
        for (si, c) in jobs {
            let sc = &SCENARIOS[si];
            let plant = PlantConfig {
                mass_scale: sc.plant_mass_scale,
                ..PlantConfig::default()
            };
            let r = tune(
                &plan,
                &nominal,
                &study_controller(c, true, None),
                &plant,
                opts.threads,
            )?;
            say(
                opts,
                &format!(
                    "  {} / {c}: k_gamma = {} (paper {})",
                    sc.name,
                    r.k_gamma
                        .map_or("none <= 3000".into(), |k| format!("{k:.1}")),
                    c.paper_k_gamma(si == 1)
                ),
            );
            tuned[si][c.number() as usize - 1] = Some(r);
        }
    }
    let t_tune = t_tune0.elapsed().as_secs_f64();

    // The twelve runs.
    let t_runs0 = Instant::now();
    let mut jobs = Vec::new();
    for (si, _) in SCENARIOS.iter().enumerate() {
        for pvc in [false, true] {
            for c in Nullspace::ALL {
                let tuned_k = tuned[si][c.number() as usize - 1]
                    .as_ref()
                    .and_then(|t| t.k_gamma);
                let k = match opts.k_gamma {
                    KGammaChoice::Tuned => tuned_k.unwrap_or(3000.0),
                    KGammaChoice::Paper => c.paper_k_gamma(si == 1),
                };
                jobs.push((si, c, pvc, k, tuned_k));
            }
        }
    }
    say(
        opts,
        &format!(
            "running {} closed-loop runs on {} threads ...",
            jobs.len(),
            opts.threads
        ),
    );
    let done = std::sync::atomic::AtomicUsize::new(0);
    let total = jobs.len();
    let results = parallel_map(&jobs, opts.threads, |&(si, c, pvc, k, _)| {
        let sc = &SCENARIOS[si];
        let plant = PlantConfig {
            mass_scale: sc.plant_mass_scale,
            ..PlantConfig::default()
        };
        let r = run(
            &plan,
            &nominal,
            &study_controller(c, pvc, Some(k)),
            &plant,
            &RunLimits::default(),
            opts.record,
        );
        let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if let Ok(o) = &r {
            say(
                opts,
                &format!(
                    "  [{n}/{total}] {} / {c}{}: T = {:.3} s, RMSE {:.2} mm, violations {}",
                    sc.name,
                    if pvc { " + PVC" } else { "" },
                    o.metrics.t,
                    o.metrics.rmse_pos_mm,
                    o.metrics.torque_violation_ticks
                ),
            );
        }
        r
    });
    let t_runs = t_runs0.elapsed().as_secs_f64();
    let mut outcomes: Vec<Vec<RunOutcome>> = vec![Vec::new(), Vec::new()];
    let mut scenarios: Vec<ScenarioJson> = SCENARIOS
        .iter()
        .map(|sc| ScenarioJson {
            name: sc.name.into(),
            model_length_scale: sc.model_length_scale,
            plant_mass_scale: sc.plant_mass_scale,
            t_nom: plan.t_nom(),
            t_nom_paper: PAPER_T_NOM,
            runs: Vec::new(),
            files: Vec::new(),
        })
        .collect();
    for ((si, c, pvc, k, tuned_k), r) in jobs.into_iter().zip(results) {
        let o = r?;
        let cfg = study_controller(c, pvc, Some(k));
        scenarios[si]
            .runs
            .push(run_json(&o.metrics, &cfg, si, tuned_k));
        outcomes[si].push(o);
    }
    let findings = findings(&scenarios, opts.k_gamma);
    Ok(StudyResult {
        json: StudyJson {
            scenarios,
            findings,
            k_gamma_choice: opts.k_gamma,
            lookahead_ticks: opts.lookahead_ticks,
            threads: opts.threads,
            timings: StudyTimings {
                planning: t_plan,
                tuning: t_tune,
                runs: t_runs,
                files: 0.0,
                total: t_start.elapsed().as_secs_f64(),
            },
        },
        plan,
        outcomes,
    })
}

fn run_json(
    m: &RunMetrics,
    cfg: &ControllerConfig,
    scenario: usize,
    tuned: Option<f64>,
) -> RunJson {
    let c = cfg.controller;
    RunJson {
        controller: c.number(),
        pvc: cfg.pvc,
        k_gamma: cfg.pvc.then(|| cfg.k_gamma()),
        k_gamma_tuned: if cfg.pvc { tuned } else { None },
        k_gamma_paper: cfg.pvc.then(|| c.paper_k_gamma(scenario == 1)),
        alpha: cfg.alpha,
        k_q: (c != Nullspace::Damping).then(|| cfg.k_q()),
        d_q: cfg.d_q(),
        completed: m.completed,
        t: m.t,
        dp: m.dp,
        rmse_pos_mm: m.rmse_pos_mm,
        rmse_angle_rad: m.rmse_angle_rad,
        emax_pos_mm: m.emax_pos_mm,
        emax_angle_rad: m.emax_angle_rad,
        torque_violation_ticks: m.torque_violation_ticks,
        max_torque_excess_nm: m.max_torque_excess_nm,
        infeasible_ticks: m.infeasible_ticks,
        min_gamma: m.min_gamma,
        velocity_limit_ticks: m.velocity_limit_ticks,
        position_limit_ticks: m.position_limit_ticks,
        ticks: m.ticks,
        settle_ticks: m.settle_ticks,
        paper: paper_row(scenario, c.number(), cfg.pvc),
        files: Vec::new(),
    }
}

fn find(sc: &ScenarioJson, controller: u8, pvc: bool) -> &RunJson {
    sc.runs
        .iter()
        .find(|r| r.controller == controller && r.pvc == pvc)
        .expect("every controller ran with and without PVC")
}

/// The paper's findings (§VI), each decided from the computed numbers.
pub fn findings(sc: &[ScenarioJson], choice: KGammaChoice) -> Vec<Finding> {
    let mut out = Vec::new();
    let both = |f: &dyn Fn(&ScenarioJson) -> (bool, String)| {
        let (a, ea) = f(&sc[0]);
        let (b, eb) = f(&sc[1]);
        (a && b, format!("scenario 1: {ea}; scenario 2: {eb}"))
    };
    let (ok, ev) = both(&|s| {
        let mut ok = true;
        let mut ev = Vec::new();
        for c in [2u8, 3] {
            let (off, on) = (find(s, c, false), find(s, c, true));
            ok &= off.torque_violation_ticks > 0 && on.torque_violation_ticks == 0;
            ev.push(format!(
                "C{c} violation ticks {} without PVC, {} with",
                off.torque_violation_ticks, on.torque_violation_ticks
            ));
        }
        (ok, ev.join(", "))
    });
    out.push(Finding {
        claim: "PVC removes the torque violations of Controllers 2 and 3".into(),
        reproduced: ok,
        evidence: ev,
    });
    let (ok, ev) = both(&|s| {
        let mut ok = true;
        let mut ev = Vec::new();
        for c in [2u8, 3] {
            let (off, on) = (find(s, c, false), find(s, c, true));
            ok &= on.rmse_pos_mm < off.rmse_pos_mm && on.emax_pos_mm < off.emax_pos_mm;
            ev.push(format!(
                "C{c} RMSE {:.2} -> {:.2} mm, e_max {:.2} -> {:.2} mm",
                off.rmse_pos_mm, on.rmse_pos_mm, off.emax_pos_mm, on.emax_pos_mm
            ));
        }
        (ok, ev.join(", "))
    });
    out.push(Finding {
        claim: "PVC lowers the position errors of Controllers 2 and 3".into(),
        reproduced: ok,
        evidence: ev,
    });
    let (ok, ev) = if choice == KGammaChoice::Paper {
        (
            false,
            "not evaluated: the runs use the paper's k_gamma (--k-gamma paper); tuning decides this".to_string(),
        )
    } else {
        both(&|s| {
            let k = |c: u8| find(s, c, true).k_gamma_tuned.unwrap_or(f64::INFINITY);
            let ok = k(3) < k(1) && k(3) < k(2);
            let fmt = |v: f64| {
                if v.is_finite() {
                    format!("{v:.1}")
                } else {
                    "none".into()
                }
            };
            (
                ok,
                format!(
                    "tuned k_gamma C1 {}, C2 {}, C3 {}",
                    fmt(k(1)),
                    fmt(k(2)),
                    fmt(k(3))
                ),
            )
        })
    };
    out.push(Finding {
        claim: "Controller 3 + PVC needs the smallest k_gamma".into(),
        reproduced: ok,
        evidence: ev,
    });
    let (ok, ev) = both(&|s| {
        let d = |c: u8| find(s, c, true).dp;
        let ok = d(3) < d(1) && d(3) < d(2);
        (
            ok,
            format!(
                "dP C1 {:.1}%, C2 {:.1}%, C3 {:.1}%",
                d(1) * 100.0,
                d(2) * 100.0,
                d(3) * 100.0
            ),
        )
    });
    out.push(Finding {
        claim: "Controller 3 + PVC has the smallest dP".into(),
        reproduced: ok,
        evidence: ev,
    });
    let (ok, ev) = both(&|s| {
        let r = find(s, 1, true);
        (
            r.torque_violation_ticks > 0,
            format!(
                "C1 + PVC (k_gamma {}) violation ticks {}, max excess {:.1} N m",
                r.k_gamma.unwrap_or(f64::NAN),
                r.torque_violation_ticks,
                r.max_torque_excess_nm
            ),
        )
    });
    out.push(Finding {
        claim: "Controller 1 + PVC still violates the torque limits".into(),
        reproduced: ok,
        evidence: ev,
    });
    let mut ok = true;
    let mut ev = Vec::new();
    for c in [2u8, 3] {
        let (a, b) = (find(&sc[0], c, true).dp, find(&sc[1], c, true).dp);
        ok &= b > a;
        ev.push(format!(
            "C{c} + PVC dP {:.1}% -> {:.1}%",
            a * 100.0,
            b * 100.0
        ));
    }
    out.push(Finding {
        claim: "The mass error increases dP (Controllers 2 and 3 with PVC)".into(),
        reproduced: ok,
        evidence: ev.join(", "),
    });
    out
}
