//! `tspvc robustness`: a sweep of closed-loop runs over the errors a real arm has (model lengths, plant
//! masses, an end-effector load the model knows or not, friction), for Controllers 2 and 3, the paper's PVC
//! and the robust one, and two values of k_γ. Every run is checked against the acceptance criteria of the
//! robust PVC (docs/robustness.md).

use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;
use tspvc_controller::config::{ControllerConfig, Nullspace, PvcMode};
use tspvc_controller::model::{Model, PayloadDescription};
use tspvc_controller::paper::{self, SCENARIOS};
use tspvc_controller::plan::{Plan, PlanConfig, PlanError};
use tspvc_plant_sim::parallel::parallel_map;
use tspvc_plant_sim::plant::PlantConfig;
use tspvc_plant_sim::run::{run, RunError, RunLimits};

mod report;
pub use report::{cell_of, load_table, markdown, panel_title, panels, summary_table};

/// The controller model's length scales of the sweep.
pub const LENGTH_SCALES: [f64; 3] = [0.95, 1.0, 1.05];
/// The plant's mass scales of the sweep.
pub const MASS_SCALES: [f64; 4] = [0.9, 1.0, 1.1, 1.2];
/// The load masses of the sweep (kg), a point mass 0.1 m beyond the flange on its z axis.
pub const LOAD_MASSES: [f64; 2] = [0.5, 1.0];
/// Where the load's centre of mass lies (flange frame, m).
pub const LOAD_COM: [f64; 3] = [0.0, 0.0, 0.1];

/// The end-effector load of a run: none, or one the plant carries that the controller's model has
/// (modelled) or has not (unmodelled).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LoadCase {
    /// kg; 0 for none.
    pub mass: f64,
    pub modelled: bool,
}

impl LoadCase {
    pub fn all() -> Vec<LoadCase> {
        let mut v = vec![LoadCase {
            mass: 0.0,
            modelled: true,
        }];
        for m in LOAD_MASSES {
            for modelled in [true, false] {
                v.push(LoadCase { mass: m, modelled });
            }
        }
        v
    }

    pub fn payload(&self) -> Option<PayloadDescription> {
        (self.mass > 0.0)
            .then(|| PayloadDescription::NONE.with_parts(Some(self.mass), Some(LOAD_COM), None))
    }

    /// A short label: "none", "0.5 kg", "0.5 kg unmodelled".
    pub fn label(&self) -> String {
        match (self.mass > 0.0, self.modelled) {
            (false, _) => "none".into(),
            (true, true) => format!("{} kg", self.mass),
            (true, false) => format!("{} kg unmod.", self.mass),
        }
    }
}

/// Which k_γ a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KGammaCase {
    /// The paper's value for the controller (Table I).
    Paper,
    /// k_γ = 0: γ does not adapt to lag.
    Zero,
}

impl KGammaCase {
    pub fn value(&self, c: Nullspace) -> f64 {
        match self {
            KGammaCase::Paper => SCENARIOS[0].k_gamma(c),
            KGammaCase::Zero => 0.0,
        }
    }
}

/// One run of the sweep: its case and its numbers.
#[derive(Clone, Debug, Serialize)]
pub struct SweepRow {
    pub controller: u8,
    pub pvc_mode: PvcMode,
    pub k_gamma_case: KGammaCase,
    pub k_gamma: f64,
    pub length_scale: f64,
    pub mass_scale: f64,
    pub load: LoadCase,
    pub friction: bool,
    pub completed: bool,
    /// Ticks on which the law asked for a torque beyond a limit (the output was saturated).
    pub law_beyond_limits_ticks: u64,
    /// Plant steps that received a torque beyond a limit from the controller (must be 0).
    pub output_beyond_limits_steps: u64,
    pub infeasible_ticks: u64,
    pub rmse_pos_mm: f64,
    pub emax_pos_mm: f64,
    #[serde(rename = "dP")]
    pub dp: f64,
    pub min_gamma: f64,
    /// The load identification at the end of the settle phase (robust PVC with `identify_load`): the
    /// fitted load mass (kg; 0: no load), the fitted link-mass scale, and whether the plan was replaced.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub identified_load_kg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub identified_link_mass_scale: Option<f64>,
    pub replanned: bool,
    /// The acceptance criteria (robust PVC only; always computed): completed, no output beyond a limit,
    /// RMSE ≤ 5 mm (≤ 10 mm with an unmodelled load), e_max ≤ 20 mm, ΔP ≤ 40 %.
    pub passes: bool,
    /// Why not, when it does not pass.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub failed: Vec<String>,
}

/// RMSE bound with no load or a modelled one (mm).
pub const RMSE_MODELLED_MM: f64 = 5.0;
/// RMSE bound with an unmodelled load (mm).
pub const RMSE_UNMODELLED_MM: f64 = 10.0;
/// e_max bound (mm).
pub const EMAX_MM: f64 = 20.0;
/// ΔP bound.
pub const DP_MAX: f64 = 0.40;

impl SweepRow {
    fn judge(&mut self) {
        // A NaN (a run that left the path numerically) fails every bound.
        let within = |v: f64, max: f64| v <= max;
        let mut f = Vec::new();
        if !self.completed {
            f.push("did not complete".to_string());
        }
        if self.output_beyond_limits_steps > 0 {
            f.push(format!(
                "{} output torques beyond a limit",
                self.output_beyond_limits_steps
            ));
        }
        let rmse_max = if self.load.mass > 0.0 && !self.load.modelled {
            RMSE_UNMODELLED_MM
        } else {
            RMSE_MODELLED_MM
        };
        if !within(self.rmse_pos_mm, rmse_max) {
            f.push(format!("RMSE {:.2} mm > {rmse_max} mm", self.rmse_pos_mm));
        }
        if !within(self.emax_pos_mm, EMAX_MM) {
            f.push(format!("e_max {:.2} mm > {EMAX_MM} mm", self.emax_pos_mm));
        }
        if !within(self.dp, DP_MAX) {
            f.push(format!(
                "dP {:.1}% > {:.0}%",
                self.dp * 100.0,
                DP_MAX * 100.0
            ));
        }
        self.passes = f.is_empty();
        self.failed = f;
    }
}

/// One (PVC law, controller, k_γ) group of the sweep, summarised.
#[derive(Clone, Debug, Serialize)]
pub struct GroupSummary {
    pub controller: u8,
    pub pvc_mode: PvcMode,
    pub k_gamma_case: KGammaCase,
    pub runs: usize,
    pub completed: usize,
    pub passed: usize,
    pub with_law_beyond_limits: usize,
    pub output_beyond_limits_steps: u64,
    pub worst_rmse_mm: f64,
    pub worst_emax_mm: f64,
    #[serde(rename = "worst_dP")]
    pub worst_dp: f64,
}

/// `robustness.json`.
#[derive(Clone, Debug, Serialize)]
pub struct SweepJson {
    pub length_scales: Vec<f64>,
    pub mass_scales: Vec<f64>,
    pub loads: Vec<LoadCase>,
    pub load_com: [f64; 3],
    pub summary: Vec<GroupSummary>,
    pub rows: Vec<SweepRow>,
    /// The robust PVC ran with its load identification.
    pub identify_load: bool,
    pub threads: usize,
    /// Wall time of the whole sweep (s).
    pub wall_time: f64,
}

/// Options of the sweep.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    pub job: crate::job::Job,
    pub plan: PlanConfig,
    /// The robust PVC's load identification (`ControllerConfig::identify_load`); on by default.
    pub identify_load: bool,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            job: crate::job::Job::default(),
            plan: PlanConfig::default(),
            identify_load: true,
        }
    }
}

/// A sweep failure.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("robustness sweep: planning on the model with lengths x {length_scale} and load {load}: {source}")]
    Plan {
        length_scale: f64,
        load: String,
        #[source]
        source: PlanError,
    },
    #[error("robustness sweep: run {case}: {source}")]
    Run {
        case: String,
        #[source]
        source: RunError,
    },
}

#[derive(Clone, Copy)]
struct Job {
    controller: Nullspace,
    mode: PvcMode,
    kg: KGammaCase,
    length: usize,
    mass: f64,
    load: LoadCase,
    friction: bool,
}

fn plan_key(length: usize, load: &LoadCase) -> (usize, u64) {
    (
        length,
        if load.modelled {
            load.mass.to_bits()
        } else {
            0
        },
    )
}

/// Runs the whole sweep.
pub fn run_sweep(opts: &SweepOptions) -> Result<SweepJson, SweepError> {
    let t0 = Instant::now();
    let nominal = Model::panda();
    let loads = LoadCase::all();
    // One plan per controller model: lengths × the modelled loads.
    let mut keys: Vec<(usize, LoadCase)> = Vec::new();
    for li in 0..LENGTH_SCALES.len() {
        for l in &loads {
            if l.modelled
                && !keys
                    .iter()
                    .any(|(k, m)| *k == li && plan_key(li, m) == plan_key(li, l))
            {
                keys.push((li, *l));
            }
        }
    }
    let plans = parallel_map(&keys, opts.job.threads, |(li, load)| {
        let err = |source: PlanError| SweepError::Plan {
            length_scale: LENGTH_SCALES[*li],
            load: load.label(),
            source,
        };
        let model = nominal
            .with_payload(load.payload())
            .and_then(|m| m.perturbed(LENGTH_SCALES[*li], 1.0))
            .map_err(|e| err(PlanError::from(e)))?;
        Plan::new(model, paper::circle(), opts.plan.clone())
            .map(Arc::new)
            .map_err(err)
    });
    let mut by_key = BTreeMap::new();
    for ((li, load), p) in keys.iter().zip(plans) {
        by_key.insert(plan_key(*li, load), p?);
    }
    let mut jobs = Vec::new();
    for mode in [PvcMode::Paper, PvcMode::Robust] {
        for controller in [Nullspace::Damping, Nullspace::JointPath] {
            for kg in [KGammaCase::Paper, KGammaCase::Zero] {
                for length in 0..LENGTH_SCALES.len() {
                    for mass in MASS_SCALES {
                        for load in &loads {
                            for friction in [false, true] {
                                jobs.push(Job {
                                    controller,
                                    mode,
                                    kg,
                                    length,
                                    mass,
                                    load: *load,
                                    friction,
                                });
                            }
                        }
                    }
                }
            }
        }
    }
    let total = jobs.len();
    if opts.job.progress {
        eprintln!(
            "robustness sweep: {} plans, {total} closed-loop runs on {} threads ...",
            keys.len(),
            opts.job.threads
        );
    }
    let done = AtomicUsize::new(0);
    let step = (total / 10).max(1);
    let rows = parallel_map(&jobs, opts.job.threads, |j| {
        let plan = &by_key[&plan_key(j.length, &j.load)];
        let k_gamma = j.kg.value(j.controller);
        let cfg = ControllerConfig {
            pvc_mode: j.mode,
            identify_load: Some(j.mode == PvcMode::Robust && opts.identify_load),
            ..paper::controller_config(j.controller, true, Some(k_gamma))
        };
        let plant = PlantConfig {
            mass_scale: j.mass,
            friction: j.friction,
            payload: j.load.payload(),
            ..PlantConfig::default()
        };
        let r = run(plan, &nominal, &cfg, &plant, &RunLimits::default(), false);
        let n = done.fetch_add(1, Ordering::Relaxed) + 1;
        if opts.job.progress && (n % step == 0 || n == total) {
            eprintln!("  {n}/{total} runs");
        }
        let o = r.map_err(|source| SweepError::Run {
            case: describe(j),
            source,
        })?;
        let m = &o.metrics;
        let identified = match &o.identification {
            Some(Ok(id)) => id.fit,
            _ => None,
        };
        let mut row = SweepRow {
            controller: j.controller.number(),
            pvc_mode: j.mode,
            k_gamma_case: j.kg,
            k_gamma,
            length_scale: LENGTH_SCALES[j.length],
            mass_scale: j.mass,
            load: j.load,
            friction: j.friction,
            completed: m.completed,
            law_beyond_limits_ticks: m.torque_violation_ticks,
            output_beyond_limits_steps: o.counters.saturated_steps,
            infeasible_ticks: m.infeasible_ticks,
            rmse_pos_mm: m.rmse_pos_mm,
            emax_pos_mm: m.emax_pos_mm,
            dp: m.dp,
            min_gamma: m.min_gamma,
            identified_load_kg: identified.map(|f| f.payload.map_or(0.0, |p| p.mass)),
            identified_link_mass_scale: identified.map(|f| f.link_mass_scale),
            replanned: matches!(&o.identification, Some(Ok(id)) if id.replanned),
            passes: false,
            failed: Vec::new(),
        };
        row.judge();
        Ok(row)
    });
    let rows = rows.into_iter().collect::<Result<Vec<_>, SweepError>>()?;
    Ok(SweepJson {
        length_scales: LENGTH_SCALES.to_vec(),
        mass_scales: MASS_SCALES.to_vec(),
        loads,
        load_com: LOAD_COM,
        summary: summarise(&rows),
        identify_load: opts.identify_load,
        rows,
        threads: opts.job.threads,
        wall_time: t0.elapsed().as_secs_f64(),
    })
}

fn describe(j: &Job) -> String {
    format!(
        "{} + {:?} PVC, k_gamma {:?}, lengths x {}, masses x {}, load {}, friction {}",
        j.controller,
        j.mode,
        j.kg,
        LENGTH_SCALES[j.length],
        j.mass,
        j.load.label(),
        if j.friction { "on" } else { "off" }
    )
}

/// The groups of the sweep, in the order of the rows.
pub fn summarise(rows: &[SweepRow]) -> Vec<GroupSummary> {
    let mut out: Vec<GroupSummary> = Vec::new();
    for r in rows {
        let g = match out.iter_mut().find(|g| {
            g.controller == r.controller
                && g.pvc_mode == r.pvc_mode
                && g.k_gamma_case == r.k_gamma_case
        }) {
            Some(g) => g,
            None => {
                out.push(GroupSummary {
                    controller: r.controller,
                    pvc_mode: r.pvc_mode,
                    k_gamma_case: r.k_gamma_case,
                    runs: 0,
                    completed: 0,
                    passed: 0,
                    with_law_beyond_limits: 0,
                    output_beyond_limits_steps: 0,
                    worst_rmse_mm: 0.0,
                    worst_emax_mm: 0.0,
                    worst_dp: f64::NEG_INFINITY,
                });
                out.last_mut().expect("just pushed")
            }
        };
        g.runs += 1;
        g.completed += r.completed as usize;
        g.passed += r.passes as usize;
        g.with_law_beyond_limits += (r.law_beyond_limits_ticks > 0) as usize;
        g.output_beyond_limits_steps += r.output_beyond_limits_steps;
        // NaN (a run that left the path numerically) counts as the worst.
        let worst = |a: f64, b: f64| if b.is_nan() || b > a { b } else { a };
        g.worst_rmse_mm = worst(g.worst_rmse_mm, r.rmse_pos_mm);
        g.worst_emax_mm = worst(g.worst_emax_mm, r.emax_pos_mm);
        g.worst_dp = worst(g.worst_dp, r.dp);
    }
    out
}
