//! The paper's experiment (§VII, Table III, Figures 4–5) in simulation: the nominal Panda with the 103.4 mm
//! TCP as the controller's model, a plan with the model file's torque, velocity and acceleration limits,
//! and a plant that behaves like the robot (the real 185 mm tool, Gaz friction, noise on the measured q̇,
//! libfranka's torque-rate limiter, the safety stop on a joint limit). Controllers 1–3 run without PVC,
//! with the paper's PVC (torque bounds only) and with the PVC of the robot's limits (ours:
//! torque-rate and velocity bounds, docs/controller.md "The robot's limits").

use crate::job::{Job, JobError};
use crate::study::{Finding, KGammaChoice, RunGains};
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;
use tspvc_controller::config::{ControllerConfig, Nullspace, PvcMode};
use tspvc_controller::controller::Phase;
use tspvc_controller::model::Model;
use tspvc_controller::paper::{self, experiment_row, PaperRow};
use tspvc_controller::plan::{AccelerationLimits, LimitSource, Plan, PlanConfig};
use tspvc_plant_sim::parallel::parallel_map;
use tspvc_plant_sim::plant::{PlantConfig, StopKind};
use tspvc_plant_sim::run::{run, RunLimits, RunMetrics, RunOutcome};

mod output;
pub use output::{markdown, table, terminal, write_files, write_reports};

/// The measured joint velocity's noise of the experiment's plant (rad/s, standard deviation): an
/// assumption, the paper does not give one.
pub const DEFAULT_DQ_NOISE: f64 = 1e-3;

/// The cut-off of the velocity filter the robot-limit PVC runs use (Hz): the noise would otherwise eat the
/// torque-rate band through the observer and the damping terms.
pub const ROBOT_LIMITS_VELOCITY_FILTER_HZ: f64 = 100.0;

/// Which path-velocity control a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PvcVariant {
    /// No PVC: s̈ tracks the nominal profile.
    None,
    /// The paper's PVC: torque bounds only.
    Paper,
    /// Ours: the robust PVC with the torque-rate and joint-velocity bounds.
    RobotLimits,
}

impl PvcVariant {
    pub const ALL: [PvcVariant; 3] = [PvcVariant::None, PvcVariant::Paper, PvcVariant::RobotLimits];

    /// "", " + PVC", " + PVC (robot limits)".
    pub fn suffix(self) -> &'static str {
        match self {
            PvcVariant::None => "",
            PvcVariant::Paper => " + PVC",
            PvcVariant::RobotLimits => " + PVC (robot limits)",
        }
    }

    /// The file-name part: "", "_pvc", "_pvc_limits".
    pub fn stem(self) -> &'static str {
        match self {
            PvcVariant::None => "",
            PvcVariant::Paper => "_pvc",
            PvcVariant::RobotLimits => "_pvc_limits",
        }
    }
}

/// Options of the experiment.
#[derive(Clone, Debug)]
pub struct ExperimentOptions {
    pub job: Job,
    /// k_γ of the PVC runs: Table III's (the default) or tuned on this plant as in the study.
    pub k_gamma: KGammaChoice,
    /// Standard deviation of the noise on the measured q̇ (rad/s) and its seed.
    pub dq_noise: f64,
    pub noise_seed: u64,
    /// Keep every tick (for the MCAP files and the figures; the findings on γ need it too).
    pub record: bool,
}

impl Default for ExperimentOptions {
    fn default() -> Self {
        ExperimentOptions {
            job: Job::default(),
            k_gamma: KGammaChoice::Paper,
            dq_noise: DEFAULT_DQ_NOISE,
            noise_seed: 1,
            record: true,
        }
    }
}

/// One run of `experiment.json`.
#[derive(Clone, Debug, Serialize)]
pub struct ExperimentRun {
    pub controller: u8,
    pub pvc: PvcVariant,
    /// The k_γ used (null without PVC), the tuned one (with `--k-gamma tuned`) and Table III's.
    #[serde(flatten)]
    pub gains: RunGains,
    #[serde(flatten)]
    pub metrics: RunMetrics,
    /// γ at the end of the path and its spread (max − min) over the last quarter of the path ticks (null
    /// without a recording).
    pub gamma_end: Option<f64>,
    pub gamma_spread_last_quarter: Option<f64>,
    /// Table III's row (the paper's PVC runs only).
    pub paper: Option<PaperRow>,
    pub files: Vec<String>,
}

/// `experiment.json`.
#[derive(Clone, Debug, Serialize)]
pub struct ExperimentJson {
    #[serde(rename = "T_nom")]
    pub t_nom: f64,
    #[serde(rename = "T_nom_paper")]
    pub t_nom_paper: f64,
    pub plan: PlanConfig,
    pub plant: PlantConfig,
    /// The TCP offsets of the controller's model and of the plant's tool (m).
    pub model_tcp: f64,
    pub plant_tcp: f64,
    /// The paper's stop without PVC (s ≈ 0.34).
    pub paper_stop_s: f64,
    /// The model file's torque-rate limit (N m/s; the largest over the joints).
    pub dtau_max: f64,
    pub runs: Vec<ExperimentRun>,
    /// The paper's findings of §VII decided with the paper's PVC, then with ours in its place.
    pub findings: Vec<Finding>,
    pub findings_robot_limits: Vec<Finding>,
    /// The acceptance of the robot-limit PVC: no stop, no torque beyond a limit, no infeasible tick
    /// of the extended bounds, no tick clipped to the rate limit.
    pub checks: Vec<Finding>,
    pub k_gamma_choice: KGammaChoice,
    pub threads: usize,
    pub timings: crate::study::StudyTimings,
}

/// The experiment's numbers and the recorded runs (C1..C3 × [`PvcVariant::ALL`], controller-major).
pub struct ExperimentResult {
    pub json: ExperimentJson,
    pub plan: Arc<Plan>,
    /// The robot (its MCAP files draw it).
    pub nominal: Model,
    pub outcomes: Vec<RunOutcome>,
}

/// The plant of the experiment: the real tool, friction, velocity noise, the rate limiter, the safety stop.
pub fn experiment_plant(opts: &ExperimentOptions) -> PlantConfig {
    PlantConfig {
        friction: true,
        dq_noise_std: opts.dq_noise,
        noise_seed: opts.noise_seed,
        torque_rate_limit: true,
        safety_stop: true,
        tcp_offset: Some(paper::EXPERIMENT_TOOL_TCP),
        ..PlantConfig::default()
    }
}

/// The plan of the experiment: the torque, velocity and acceleration limits of the model file.
pub fn experiment_plan_config() -> PlanConfig {
    PlanConfig {
        velocity_limits: true,
        acceleration_limits: Some(AccelerationLimits::From(LimitSource::Model)),
        ..PlanConfig::default()
    }
}

/// The controller of a run: Table III's parameters, and for [`PvcVariant::RobotLimits`] the robust PVC with
/// the torque-rate and velocity bounds and the velocity filter.
pub fn experiment_controller(
    c: Nullspace,
    v: PvcVariant,
    k_gamma: Option<f64>,
) -> ControllerConfig {
    let base = paper::experiment_controller_config(c, v != PvcVariant::None, k_gamma);
    match v {
        PvcVariant::RobotLimits => ControllerConfig {
            pvc_mode: PvcMode::Robust,
            torque_rate_bounds: true,
            velocity_bounds: true,
            velocity_filter_hz: ROBOT_LIMITS_VELOCITY_FILTER_HZ,
            ..base
        },
        _ => base,
    }
}

/// γ at the end and its spread over the last quarter of the path ticks.
fn gamma_settling(o: &RunOutcome) -> (Option<f64>, Option<f64>) {
    let g: Vec<f64> = o
        .records
        .iter()
        .filter(|r| r.command.diag.phase == Phase::Path)
        .map(|r| r.command.diag.gamma)
        .collect();
    if g.len() < 8 {
        return (None, None);
    }
    let tail = &g[g.len() * 3 / 4..];
    let (lo, hi) = tail
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    (g.last().copied(), Some(hi - lo))
}

/// Plans and runs the experiment.
pub fn run_experiment(opts: &ExperimentOptions) -> Result<ExperimentResult, JobError> {
    let t_start = Instant::now();
    let nominal = Model::panda();
    opts.job.say("planning the paper's circle on the nominal Panda (TCP 103.4 mm) with its torque, velocity and acceleration limits ...",
    );
    let plan = Arc::new(Plan::new(
        nominal.clone(),
        paper::circle(),
        experiment_plan_config(),
    )?);
    let t_plan = t_start.elapsed().as_secs_f64();
    opts.job.say(&format!(
        "  T_nom = {:.4} s (Table III implies {} s)",
        plan.t_nom(),
        paper::EXPERIMENT_T_NOM
    ));
    let plant = experiment_plant(opts);
    let t_tune0 = Instant::now();
    // (controller, variant) → tuned k_γ.
    let mut tuned = [[None; 3]; 3];
    if opts.k_gamma == KGammaChoice::Tuned {
        opts.job.say("tuning k_gamma on the experiment's plant (smallest value in [0, 3000] without torque violations) ...",
        );
        for c in Nullspace::ALL {
            for (vi, v) in PvcVariant::ALL.into_iter().enumerate().skip(1) {
                let r = opts.job.tune(
                    (&plan, &nominal),
                    &experiment_controller(c, v, None),
                    &plant,
                    (&format!("{c}{}", v.suffix()), ""),
                )?;
                tuned[c.number() as usize - 1][vi] = r.k_gamma;
            }
        }
    }
    let t_tune = t_tune0.elapsed().as_secs_f64();
    let jobs: Vec<(Nullspace, usize, PvcVariant)> = Nullspace::ALL
        .into_iter()
        .flat_map(|c| {
            PvcVariant::ALL
                .into_iter()
                .enumerate()
                .map(move |(vi, v)| (c, vi, v))
        })
        .collect();
    let k_of = |c: Nullspace, vi: usize| match opts.k_gamma {
        KGammaChoice::Paper => None,
        KGammaChoice::Tuned => Some(tuned[c.number() as usize - 1][vi].unwrap_or(3000.0)),
    };
    opts.job.say(&format!(
        "running {} closed-loop runs on {} threads ...",
        jobs.len(),
        opts.job.threads
    ));
    let t_runs0 = Instant::now();
    let results = parallel_map(&jobs, opts.job.threads, |&(c, vi, v)| {
        let cfg = experiment_controller(c, v, k_of(c, vi));
        let r = run(
            &plan,
            &nominal,
            &cfg,
            &plant,
            &RunLimits::default(),
            opts.record,
        );
        if let Ok(o) = &r {
            let m = &o.metrics;
            let end = match &m.stopped {
                Some(st) => st.message.clone(),
                None if m.completed => format!("completed, T = {:.3} s", m.t),
                None => "not completed".into(),
            };
            opts.job.say(&format!(
                "  {c}{}: {end}, RMSE {:.2} mm",
                v.suffix(),
                m.rmse_pos_mm
            ));
        }
        r
    });
    let t_runs = t_runs0.elapsed().as_secs_f64();
    let mut runs = Vec::new();
    let mut outcomes = Vec::new();
    for ((c, vi, v), r) in jobs.into_iter().zip(results) {
        let o = r?;
        let cfg = experiment_controller(c, v, k_of(c, vi));
        let (gamma_end, spread) = gamma_settling(&o);
        runs.push(ExperimentRun {
            controller: c.number(),
            pvc: v,
            gains: RunGains::of(
                &cfg,
                tuned[c.number() as usize - 1][vi],
                experiment_row(c.number()).and_then(|r| r.k_gamma),
            ),
            metrics: o.metrics.clone(),
            gamma_end: if cfg.pvc { gamma_end } else { None },
            gamma_spread_last_quarter: if cfg.pvc { spread } else { None },
            paper: (v == PvcVariant::Paper)
                .then(|| experiment_row(c.number()))
                .flatten(),
            files: Vec::new(),
        });
        outcomes.push(o);
    }
    let findings_paper = findings(&runs, PvcVariant::Paper);
    let findings_ours = findings(&runs, PvcVariant::RobotLimits);
    let checks = checks(&runs);
    Ok(ExperimentResult {
        json: ExperimentJson {
            t_nom: plan.t_nom(),
            t_nom_paper: paper::EXPERIMENT_T_NOM,
            plan: plan.config.clone(),
            plant,
            model_tcp: nominal.description.tcp_offset,
            plant_tcp: paper::EXPERIMENT_TOOL_TCP,
            paper_stop_s: paper::EXPERIMENT_STOP_S,
            dtau_max: nominal.limits.dtau_max.max(),
            runs,
            findings: findings_paper,
            findings_robot_limits: findings_ours,
            checks,
            k_gamma_choice: opts.k_gamma,
            threads: opts.job.threads,
            timings: crate::study::StudyTimings::since(t_start, [t_plan, t_tune, t_runs]),
        },
        plan,
        nominal,
        outcomes,
    })
}

fn find(runs: &[ExperimentRun], controller: u8, v: PvcVariant) -> &ExperimentRun {
    runs.iter()
        .find(|r| r.controller == controller && r.pvc == v)
        .expect("every controller ran with every variant")
}

/// How a run ended, for evidence: "stopped at s = 0.078 (joint 4 velocity)" or "completed".
fn ending(r: &ExperimentRun) -> String {
    match &r.metrics.stopped {
        Some(st) => format!(
            "stopped at s = {:.3} (joint {} {})",
            st.s,
            st.stop.joint,
            match st.stop.kind {
                StopKind::Velocity => "velocity",
                StopKind::Position => "position",
            }
        ),
        None if r.metrics.completed => "completed".into(),
        None => "not completed".into(),
    }
}

/// The findings of §VII, decided on the runs of `with` (the paper's PVC or ours) and those without PVC.
pub fn findings(runs: &[ExperimentRun], with: PvcVariant) -> Vec<Finding> {
    let mut out = Vec::new();
    let off: Vec<&ExperimentRun> = (1..=3).map(|c| find(runs, c, PvcVariant::None)).collect();
    let on: Vec<&ExperimentRun> = (1..=3).map(|c| find(runs, c, with)).collect();
    out.push(Finding {
        claim: format!(
            "Without PVC the runs stop on a joint velocity limit (paper: at s = {})",
            paper::EXPERIMENT_STOP_S
        ),
        reproduced: off.iter().all(|r| {
            r.metrics
                .stopped
                .as_ref()
                .is_some_and(|s| s.stop.kind == StopKind::Velocity)
        }),
        evidence: off
            .iter()
            .map(|r| format!("C{} {}", r.controller, ending(r)))
            .collect::<Vec<_>>()
            .join(", "),
    });
    out.push(Finding {
        claim: "With PVC the torque limits hold for all three controllers, Controller 1 included"
            .into(),
        reproduced: on.iter().all(|r| {
            r.metrics.completed
                && r.metrics.stopped.is_none()
                && r.metrics.torque_violation_ticks == 0
        }),
        evidence: on
            .iter()
            .map(|r| {
                format!(
                    "C{} {}, violation ticks {}",
                    r.controller,
                    ending(r),
                    r.metrics.torque_violation_ticks
                )
            })
            .collect::<Vec<_>>()
            .join(", "),
    });
    let dp = |r: &ExperimentRun| {
        if r.metrics.completed {
            r.metrics.dp
        } else {
            f64::INFINITY
        }
    };
    let fmt_dp = |r: &ExperimentRun| {
        if r.metrics.completed {
            format!("{:.1}%", r.metrics.dp * 100.0)
        } else {
            format!("not completed ({})", ending(r))
        }
    };
    out.push(Finding {
        claim: "Controller 3 + PVC has the smallest dP".into(),
        reproduced: dp(on[2]).is_finite() && dp(on[2]) < dp(on[0]) && dp(on[2]) < dp(on[1]),
        evidence: format!(
            "dP C1 {}, C2 {}, C3 {}",
            fmt_dp(on[0]),
            fmt_dp(on[1]),
            fmt_dp(on[2])
        ),
    });
    let settles = |r: &ExperimentRun| r.gamma_spread_last_quarter.is_some_and(|v| v < 1e-2);
    out.push(Finding {
        claim: "gamma settles to a constant (spread < 0.01 over the last quarter of the path)"
            .into(),
        reproduced: on.iter().filter(|r| r.metrics.completed).count() > 0
            && on
                .iter()
                .filter(|r| r.metrics.completed)
                .all(|r| settles(r)),
        evidence: on
            .iter()
            .map(|r| match (r.gamma_end, r.gamma_spread_last_quarter) {
                (Some(g), Some(d)) => format!(
                    "C{}: gamma_end {g:.3}, spread {d:.4}{}",
                    r.controller,
                    if r.metrics.completed {
                        ""
                    } else {
                        " (not completed)"
                    }
                ),
                _ => format!("C{}: not recorded", r.controller),
            })
            .collect::<Vec<_>>()
            .join(", "),
    });
    out
}

/// The acceptance of the robot-limit PVC per controller.
pub fn checks(runs: &[ExperimentRun]) -> Vec<Finding> {
    (1..=3)
        .map(|c| {
            let r = find(runs, c, PvcVariant::RobotLimits);
            let m = &r.metrics;
            let ok = m.completed
                && m.stopped.is_none()
                && m.torque_violation_ticks == 0
                && m.infeasible_ticks == 0
                && m.rate_relaxed_ticks == 0
                && m.velocity_relaxed_ticks == 0
                && m.rate_clipped_ticks == 0
                && m.plant_rate_limited_steps == 0;
            Finding {
                claim: format!(
                    "Controller {c} + PVC (robot limits) completes with no stop, no torque beyond a limit, no infeasible tick and no rate clipping"
                ),
                reproduced: ok,
                evidence: format!(
                    "{}; torque violation ticks {}, infeasible {}, rate bound dropped {}, velocity bound dropped {}, clipped to the rate band {} (controller) / {} (plant)",
                    ending(r),
                    m.torque_violation_ticks,
                    m.infeasible_ticks,
                    m.rate_relaxed_ticks,
                    m.velocity_relaxed_ticks,
                    m.rate_clipped_ticks,
                    m.plant_rate_limited_steps
                ),
            }
        })
        .collect()
}
