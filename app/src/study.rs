//! The paper's simulation study (§VI): two scenarios × Controllers 1–3 × PVC off/on, the tuning of k_γ,
//! the metrics of Tables I and II beside the published ones, and the paper's findings checked against the
//! computed numbers.

use crate::job::{Job, JobError};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;
use tspvc_controller::config::{ControllerConfig, Nullspace, PvcMode};
use tspvc_controller::model::Model;
use tspvc_controller::paper::{self, published_row, PaperRow, SCENARIOS};
use tspvc_controller::path::PathDescription;
use tspvc_controller::plan::{Plan, PlanConfig, PlanError};
use tspvc_plant_sim::parallel::parallel_map;
use tspvc_plant_sim::plant::PlantConfig;
use tspvc_plant_sim::run::{run, RunLimits, RunMetrics, RunOutcome};
use tspvc_plant_sim::tune::TuneResult;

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
    pub job: Job,
    pub k_gamma: KGammaChoice,
    pub plan: PlanConfig,
    /// Keep every tick of every run (for MCAP files and plots).
    pub record: bool,
    /// The PVC look-ahead of every PVC run and of the tuning (ours; 0: the paper's PVC).
    pub lookahead_ticks: usize,
    /// An end-effector load the arm carries and the controller's model knows (none in the paper): added to
    /// the Panda before the scenarios' scales.
    pub payload: Option<tspvc_controller::model::PayloadDescription>,
    /// The robot's limits (`tspvc study --robot-limits`): the plant's torque-rate limiter and safety stop
    /// on every run, and the PVC runs with the torque-rate and velocity bounds.
    pub robot_limits: bool,
    /// Another robot than the bundled Panda (`--model`), and another path than the paper's circle
    /// (`--path`): the same scenarios and runs; the paper's published numbers are then left out.
    pub robot: Option<Model>,
    pub path: Option<PathDescription>,
}

impl Default for StudyOptions {
    fn default() -> Self {
        StudyOptions {
            job: Job::default(),
            k_gamma: KGammaChoice::Tuned,
            plan: PlanConfig::default(),
            record: true,
            lookahead_ticks: ControllerConfig::default().lookahead_ticks,
            payload: None,
            robot_limits: false,
            robot: None,
            path: None,
        }
    }
}

/// The gains of one run as `study.json` and `experiment.json` write them.
#[derive(Clone, Debug, Serialize)]
pub struct RunGains {
    /// The k_γ used (null without PVC).
    pub k_gamma: Option<f64>,
    /// The tuned k_γ (null without PVC, or when no k_γ ≤ 3000 removes the violations).
    pub k_gamma_tuned: Option<f64>,
    /// The paper's k_γ (null without PVC).
    pub k_gamma_paper: Option<f64>,
    pub alpha: f64,
    /// Null for Controller 2 (no stiffness).
    #[serde(rename = "K_q")]
    pub k_q: Option<f64>,
    #[serde(rename = "D_q")]
    pub d_q: f64,
}

impl RunGains {
    /// The gains `cfg` runs with; the tuned and the paper's k_γ are written only with PVC.
    pub fn of(cfg: &ControllerConfig, tuned: Option<f64>, paper: Option<f64>) -> Self {
        Self {
            k_gamma: cfg.pvc.then(|| cfg.k_gamma()),
            k_gamma_tuned: tuned.filter(|_| cfg.pvc),
            k_gamma_paper: paper.filter(|_| cfg.pvc),
            alpha: cfg.alpha,
            k_q: (cfg.controller != Nullspace::Damping).then(|| cfg.k_q()),
            d_q: cfg.d_q(),
        }
    }
}

/// One run of the study as written to `study.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunJson {
    pub controller: u8,
    pub pvc: bool,
    /// The PVC law ("paper" or "robust"; "paper" without PVC).
    pub pvc_mode: PvcMode,
    #[serde(flatten)]
    pub gains: RunGains,
    /// The metrics, flattened into the run's object (`completed`, `T`, `dP`, `rmse_pos_mm`, ...).
    #[serde(flatten)]
    pub metrics: RunMetrics,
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
    /// The paper's T_nom (null for another robot or path).
    #[serde(rename = "T_nom_paper")]
    pub t_nom_paper: Option<f64>,
    pub runs: Vec<RunJson>,
    /// Controllers 1–3 with the robust PVC, at the k_γ of the paper-PVC runs (not recorded).
    pub robust_runs: Vec<RunJson>,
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

impl StudyTimings {
    /// The stages' times of a job started at `start`, before its files are written.
    pub fn since(start: Instant, [planning, tuning, runs]: [f64; 3]) -> Self {
        StudyTimings {
            planning,
            tuning,
            runs,
            files: 0.0,
            total: start.elapsed().as_secs_f64(),
        }
    }

    /// "wall time: planning 0.004 s, tuning 0.813 s, runs 0.085 s, files 0.226 s, total 1.128 s (2 threads)".
    pub fn text(&self, threads: usize) -> String {
        format!(
            "wall time: planning {:.3} s, tuning {:.3} s, runs {:.3} s, files {:.3} s, total {:.3} s ({threads} threads)",
            self.planning, self.tuning, self.runs, self.files, self.total
        )
    }
}

/// `study.json`.
#[derive(Clone, Debug, Serialize)]
pub struct StudyJson {
    pub scenarios: Vec<ScenarioJson>,
    /// The paper's findings decided on the paper-PVC runs.
    pub findings: Vec<Finding>,
    /// The same findings decided with the robust PVC in place of the paper's (the runs without PVC are
    /// the same).
    pub findings_robust: Vec<Finding>,
    pub k_gamma_choice: KGammaChoice,
    /// The end-effector load of every run (null: none, the paper's setting).
    pub payload: Option<tspvc_controller::model::PayloadDescription>,
    /// The PVC look-ahead in ticks (ours; 0 = the paper's PVC).
    pub lookahead_ticks: usize,
    /// `--robot-limits`: the plant's rate limiter and safety stop, the PVC runs with the robot-limit bounds
    /// (left out when false, the paper's setting).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub robot_limits: bool,
    pub threads: usize,
    pub timings: StudyTimings,
}

/// The study's numbers and the recorded runs (scenario-major, then C1..C3 without PVC, then with PVC).
pub struct StudyResult {
    pub json: StudyJson,
    pub plan: Arc<Plan>,
    /// The robot without the controller model's errors (its MCAP files draw it).
    pub nominal: Model,
    pub outcomes: Vec<Vec<RunOutcome>>,
}

/// Plans the paper's circle on the +5 % model and runs the whole study.
pub fn run_study(opts: &StudyOptions) -> Result<StudyResult, JobError> {
    let t_start = Instant::now();
    let study_controller = |c: Nullspace, pvc: bool, k: Option<f64>| ControllerConfig {
        lookahead_ticks: opts.lookahead_ticks,
        torque_rate_bounds: pvc && opts.robot_limits,
        velocity_bounds: pvc && opts.robot_limits,
        ..paper::controller_config(c, pvc, k)
    };
    let study_plant = |sc: &paper::Scenario| PlantConfig {
        mass_scale: sc.plant_mass_scale,
        torque_rate_limit: opts.robot_limits,
        safety_stop: opts.robot_limits,
        ..PlantConfig::default()
    };
    if opts.robot_limits {
        opts.job.say("with the robot's limits: the plant's torque-rate limiter and safety stop on every run, the PVC runs with the torque-rate and velocity bounds",
        );
    }
    let paper_setup = opts.robot.is_none() && opts.path.is_none();
    let nominal = match &opts.robot {
        Some(m) => m.with_payload(opts.payload.or(m.payload().copied())),
        None => Model::panda().with_payload(opts.payload),
    }
    .map_err(PlanError::from)?;
    if !paper_setup {
        opts.job.say(&format!(
            "{} on {}: the paper's scenarios; its published numbers are for the Panda on its circle and are left out",
            nominal.name,
            if opts.path.is_some() { "the given path" } else { "the paper's circle" }
        ));
    }
    if let Some(p) = &opts.payload {
        opts.job.say(&format!(
                "with an end-effector load of {} kg at ({}, {}, {}) m (flange frame), in the model and on the plant",
                p.mass, p.com[0], p.com[1], p.com[2]
            ),
        );
    }
    opts.job.say(&format!(
        "planning {} on the controller model (lengths x 1.05) ...",
        if opts.path.is_some() {
            "the path"
        } else {
            "the paper's circle"
        }
    ));
    let model = paper::controller_model(&nominal).map_err(PlanError::from)?;
    let path = opts.path.clone().unwrap_or_else(paper::circle);
    let (plan, timings) =
        crate::timing::timed_plan(|done| Plan::new_observed(model, path, opts.plan.clone(), done));
    let plan = Arc::new(plan?);
    let t_plan = t_start.elapsed().as_secs_f64();
    opts.job.say(&format!(
        "  T_nom = {:.4} s{}; IK {:.2} ms, coefficients {:.2} ms, TOPP {:.2} ms",
        plan.t_nom(),
        if paper_setup {
            format!(" (paper {} s)", paper::T_NOM)
        } else {
            String::new()
        },
        timings.ik * 1e3,
        timings.coefficients * 1e3,
        timings.topp * 1e3
    ));

    // Tuning of k_γ per scenario and controller (PVC runs).
    let t_tune0 = Instant::now();
    let mut tuned: Vec<[Option<TuneResult>; 3]> = vec![[None, None, None], [None, None, None]];
    if opts.k_gamma == KGammaChoice::Tuned {
        opts.job
            .say("tuning k_gamma (smallest value in [0, 3000] without torque violations) ...");
        let jobs: Vec<(usize, Nullspace)> = (0..SCENARIOS.len())
            .flat_map(|s| Nullspace::ALL.into_iter().map(move |c| (s, c)))
            .collect();
        // The candidates of one tuning run in parallel already; tune the six problems one after another.
        for (si, c) in jobs {
            let sc = &SCENARIOS[si];
            let plant = study_plant(sc);
            let r = opts.job.tune(
                (&plan, &nominal),
                &study_controller(c, true, None),
                &plant,
                (
                    &format!("{} / {c}", sc.name),
                    &format!(" (paper {})", sc.k_gamma(c)),
                ),
            )?;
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
                    KGammaChoice::Paper => SCENARIOS[si].k_gamma(c),
                };
                jobs.push((si, c, pvc, PvcMode::Paper, k, tuned_k));
                if pvc {
                    jobs.push((si, c, pvc, PvcMode::Robust, k, tuned_k));
                }
            }
        }
    }
    opts.job.say(&format!(
        "running {} closed-loop runs on {} threads ...",
        jobs.len(),
        opts.job.threads
    ));
    let done = std::sync::atomic::AtomicUsize::new(0);
    let total = jobs.len();
    let results = parallel_map(&jobs, opts.job.threads, |&(si, c, pvc, mode, k, _)| {
        let sc = &SCENARIOS[si];
        let plant = study_plant(sc);
        let cfg = ControllerConfig {
            pvc_mode: mode,
            ..study_controller(c, pvc, Some(k))
        };
        let robust = mode == PvcMode::Robust;
        let r = run(
            &plan,
            &nominal,
            &cfg,
            &plant,
            &RunLimits::default(),
            opts.record && !robust,
        );
        let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if let Ok(o) = &r {
            opts.job.say(&format!(
                "  [{n}/{total}] {} / {c}{}: T = {:.3} s, RMSE {:.2} mm, violations {}{}",
                sc.name,
                match (pvc, robust) {
                    (false, _) => "",
                    (true, false) => " + PVC",
                    (true, true) => " + robust PVC",
                },
                o.metrics.t,
                o.metrics.rmse_pos_mm,
                o.metrics.torque_violation_ticks,
                o.metrics
                    .stopped
                    .as_ref()
                    .map_or(String::new(), |st| format!("; {}", st.message))
            ));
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
            t_nom_paper: paper_setup.then_some(paper::T_NOM),
            runs: Vec::new(),
            robust_runs: Vec::new(),
            files: Vec::new(),
        })
        .collect();
    for ((si, c, pvc, mode, k, tuned_k), r) in jobs.into_iter().zip(results) {
        let o = r?;
        let cfg = ControllerConfig {
            pvc_mode: mode,
            ..study_controller(c, pvc, Some(k))
        };
        let mut j = run_json(&o.metrics, &cfg, si, tuned_k);
        if !paper_setup {
            j.paper = None;
        }
        if mode == PvcMode::Robust {
            scenarios[si].robust_runs.push(j);
        } else {
            scenarios[si].runs.push(j);
            outcomes[si].push(o);
        }
    }
    let findings_paper = findings(&scenarios, opts.k_gamma);
    let with_robust: Vec<ScenarioJson> = scenarios
        .iter()
        .map(|sc| ScenarioJson {
            runs: sc
                .runs
                .iter()
                .filter(|r| !r.pvc)
                .chain(sc.robust_runs.iter())
                .cloned()
                .collect(),
            ..sc.clone()
        })
        .collect();
    let findings_robust = findings(&with_robust, opts.k_gamma);
    Ok(StudyResult {
        json: StudyJson {
            scenarios,
            findings: findings_paper,
            findings_robust,
            k_gamma_choice: opts.k_gamma,
            payload: opts.payload,
            lookahead_ticks: opts.lookahead_ticks,
            robot_limits: opts.robot_limits,
            threads: opts.job.threads,
            timings: StudyTimings::since(t_start, [t_plan, t_tune, t_runs]),
        },
        plan,
        nominal,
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
        pvc_mode: if cfg.pvc {
            cfg.pvc_mode
        } else {
            PvcMode::Paper
        },
        gains: RunGains::of(cfg, tuned, Some(SCENARIOS[scenario].k_gamma(c))),
        metrics: m.clone(),
        paper: (cfg.pvc_mode == PvcMode::Paper || !cfg.pvc)
            .then(|| published_row(&SCENARIOS[scenario], c.number(), cfg.pvc))
            .flatten(),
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
            ok &= off.metrics.torque_violation_ticks > 0 && on.metrics.torque_violation_ticks == 0;
            ev.push(format!(
                "C{c} violation ticks {} without PVC, {} with",
                off.metrics.torque_violation_ticks, on.metrics.torque_violation_ticks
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
            ok &= on.metrics.rmse_pos_mm < off.metrics.rmse_pos_mm
                && on.metrics.emax_pos_mm < off.metrics.emax_pos_mm;
            ev.push(format!(
                "C{c} RMSE {:.2} -> {:.2} mm, e_max {:.2} -> {:.2} mm",
                off.metrics.rmse_pos_mm,
                on.metrics.rmse_pos_mm,
                off.metrics.emax_pos_mm,
                on.metrics.emax_pos_mm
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
            let k = |c: u8| {
                find(s, c, true)
                    .gains
                    .k_gamma_tuned
                    .unwrap_or(f64::INFINITY)
            };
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
        let d = |c: u8| find(s, c, true).metrics.dp;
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
            r.metrics.torque_violation_ticks > 0,
            format!(
                "C1 + PVC (k_gamma {}) violation ticks {}, max excess {:.1} N m",
                r.gains.k_gamma.unwrap_or(f64::NAN),
                r.metrics.torque_violation_ticks,
                r.metrics.max_torque_excess_nm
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
        let (a, b) = (
            find(&sc[0], c, true).metrics.dp,
            find(&sc[1], c, true).metrics.dp,
        );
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
