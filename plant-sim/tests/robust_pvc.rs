//! The robust PVC against the paper's in the cases where the paper's law breaks: the exact model at every
//! k_γ, and an unmodelled Franka Hand; and the output torque saturated at the limits on every tick.

use std::sync::{Arc, OnceLock};
use tspvc_controller::config::{ControllerConfig, Nullspace, PvcMode};
use tspvc_controller::controller::Phase;
use tspvc_controller::model::{Model, PayloadDescription, NJ};
use tspvc_controller::paper;
use tspvc_controller::plan::{Plan, PlanConfig};
use tspvc_plant_sim::plant::PlantConfig;
use tspvc_plant_sim::run::{run, RunLimits, RunOutcome};

/// The circle planned on the exact model (no length error).
fn exact_plan() -> Arc<Plan> {
    static P: OnceLock<Arc<Plan>> = OnceLock::new();
    P.get_or_init(|| {
        Arc::new(Plan::new(Model::panda(), paper::circle(), PlanConfig::default()).unwrap())
    })
    .clone()
}

/// The study's plan (lengths × 1.05).
fn study_plan() -> Arc<Plan> {
    static P: OnceLock<Arc<Plan>> = OnceLock::new();
    P.get_or_init(|| Arc::new(paper::plan(&Model::panda(), PlanConfig::default()).unwrap()))
        .clone()
}

fn go(
    plan: &Arc<Plan>,
    c: Nullspace,
    mode: PvcMode,
    k_gamma: f64,
    plant: &PlantConfig,
    record: bool,
) -> RunOutcome {
    let cfg = ControllerConfig {
        pvc_mode: mode,
        ..paper::controller_config(c, true, Some(k_gamma))
    };
    run(
        plan,
        &Model::panda(),
        &cfg,
        plant,
        &RunLimits::default(),
        record,
    )
    .unwrap()
}

/// The acceptance criteria of the robust PVC (docs/robustness.md).
fn assert_passes(o: &RunOutcome, rmse_max: f64, what: &str) {
    let m = &o.metrics;
    assert!(m.completed, "{what}: did not complete");
    // The plant has the controller model's limits: a torque beyond them reaching it would mean the output
    // saturation is gone.
    assert_eq!(
        o.counters.saturated_steps, 0,
        "{what}: a torque beyond a limit reached the plant"
    );
    assert!(
        m.rmse_pos_mm <= rmse_max,
        "{what}: RMSE {} mm",
        m.rmse_pos_mm
    );
    assert!(m.emax_pos_mm <= 20.0, "{what}: e_max {} mm", m.emax_pos_mm);
    assert!(m.dp <= 0.40, "{what}: dP {}", m.dp);
}

/// The paper's law with Controller 3 at k_γ = 12 ends more than `rmse_min` mm (RMSE) off the path: this must
/// keep failing where the robust PVC is shown to pass, or that shows nothing.
fn assert_paper_pvc_leaves_the_path(
    plan: &Arc<Plan>,
    plant: &PlantConfig,
    rmse_min: f64,
    what: &str,
) {
    let o = go(
        plan,
        Nullspace::JointPath,
        PvcMode::Paper,
        12.0,
        plant,
        false,
    );
    assert!(
        o.metrics.rmse_pos_mm > rmse_min,
        "paper PVC, {what}, k_gamma 12: RMSE {} mm",
        o.metrics.rmse_pos_mm
    );
}

#[test]
fn exact_model_passes_for_every_k_gamma_with_the_robust_pvc_without_a_margin() {
    let plan = exact_plan();
    assert_eq!(plan.config.torque_margin, 0.0);
    for c in [Nullspace::Damping, Nullspace::JointPath] {
        for k in [0.0, 1.0, 12.0, 100.0, 750.0, 3000.0] {
            let o = go(&plan, c, PvcMode::Robust, k, &PlantConfig::default(), false);
            assert_passes(&o, 1.2, &format!("{c}, k_gamma {k}"));
        }
    }
    // The paper's law leaves the profile at the same k_γ of Controller 3 (Table I), which is why the
    // robust mode exists.
    assert_paper_pvc_leaves_the_path(&plan, &PlantConfig::default(), 10.0, "exact model, C3");
}

#[test]
fn an_unmodelled_franka_hand_keeps_controllers_2_and_3_on_the_path_with_the_robust_pvc() {
    let plan = study_plan();
    let plant = PlantConfig {
        payload: Some(PayloadDescription::franka_hand()),
        ..PlantConfig::default()
    };
    for c in [Nullspace::Damping, Nullspace::JointPath] {
        for k in [paper::SCENARIOS[0].k_gamma(c), 3000.0] {
            let o = go(&plan, c, PvcMode::Robust, k, &plant, false);
            assert_passes(&o, 10.0, &format!("hand, {c}, k_gamma {k}"));
        }
    }
    // The paper's law with the hand: far off the path (the report: RMSE 77-197 mm).
    assert_paper_pvc_leaves_the_path(&plan, &plant, 20.0, "with the hand, C3");
}

#[test]
fn the_output_torque_is_the_law_saturated_at_the_limits_and_the_excess_is_counted() {
    // An unmodelled 1 kg load 0.1 m beyond the flange: the paper's law asks for far more than the limits.
    let plan = study_plan();
    let plant = PlantConfig {
        payload: Some(PayloadDescription::NONE.with_parts(Some(1.0), Some([0.0, 0.0, 0.1]), None)),
        ..PlantConfig::default()
    };
    for mode in [PvcMode::Paper, PvcMode::Robust] {
        let o = go(&plan, Nullspace::Damping, mode, 750.0, &plant, true);
        let lim = plan.model.limits;
        let (mut saturated, mut max_excess) = (0u64, 0.0f64);
        for r in &o.records {
            let (tau, d) = (&r.command.tau, &r.command.diag);
            let mut beyond = false;
            for i in 0..NJ {
                assert!(
                    tau[i] >= lim.tau_min[i] && tau[i] <= lim.tau_max[i],
                    "{mode:?}: joint {} torque {} outside [{}, {}] at t = {}",
                    i + 1,
                    tau[i],
                    lim.tau_min[i],
                    lim.tau_max[i],
                    r.time
                );
                assert_eq!(tau[i], d.tau_law[i].clamp(lim.tau_min[i], lim.tau_max[i]));
                beyond |= d.tau_law[i] > lim.tau_max[i] || d.tau_law[i] < lim.tau_min[i];
            }
            assert_eq!(
                d.saturated, beyond,
                "{mode:?}: saturated flag at t = {}",
                r.time
            );
            assert_eq!(d.torque_excess > 0.0, beyond);
            // The run's metric counts the path phase (the paper's).
            if d.phase == Phase::Path {
                saturated += (d.torque_excess > 1e-9) as u64;
                max_excess = max_excess.max(d.torque_excess);
            }
        }
        assert!(
            saturated > 0,
            "{mode:?}: the case must saturate to test anything"
        );
        assert_eq!(o.metrics.torque_violation_ticks, saturated);
        assert_eq!(o.metrics.max_torque_excess_nm, max_excess);
        assert_eq!(
            o.counters.saturated_steps, 0,
            "{mode:?}: the plant clipped a torque"
        );
    }
}

/// The case the load identification is for: 1 kg 0.1 m beyond the flange, unmodelled, on the exact-length
/// model, C2 with k_γ = 0 (the sweep's worst). Without the identification the bounds cross where the load
/// lowers the maximum-velocity curve and e_max passes 20 mm; with it the fit finds the load, the profile is
/// replanned before the path starts, and the run meets the criteria.
#[test]
fn the_load_identification_replans_on_an_unmodelled_1_kg_load() {
    let plant = PlantConfig {
        payload: Some(PayloadDescription::NONE.with_parts(Some(1.0), Some([0.0, 0.0, 0.1]), None)),
        ..PlantConfig::default()
    };
    let with = |identify: bool| {
        let cfg = ControllerConfig {
            pvc_mode: PvcMode::Robust,
            identify_load: Some(identify),
            ..paper::controller_config(Nullspace::Damping, true, Some(0.0))
        };
        run(
            &exact_plan(),
            &Model::panda(),
            &cfg,
            &plant,
            &RunLimits::default(),
            false,
        )
        .unwrap()
    };
    let off = with(false);
    assert!(off.identification.is_none());
    assert!(
        off.metrics.emax_pos_mm > 20.0,
        "without the identification: {:?}",
        off.metrics
    );
    let on = with(true);
    let id = on.identification.clone().unwrap().unwrap();
    assert!(id.replanned && id.kept_because.is_none(), "{id:?}");
    let fit = id.fit.unwrap();
    let p = fit.payload.unwrap();
    // The exact model and nominal masses: the fit finds the load itself, on the flange axis.
    assert!((p.mass - 1.0).abs() < 0.02, "{id:?}");
    assert!(
        (p.com[2] - 0.1).abs() < 0.005 && p.com[0].abs() < 1e-3,
        "{id:?}"
    );
    assert!((fit.link_mass_scale - 1.0).abs() < 0.02, "{id:?}");
    assert!(!fit.axis_vertical);
    assert!(id.t_nom_after > id.t_nom_before, "{id:?}");
    assert_passes(&on, 10.0, "with the identification");
    // ΔP counts against the first plan's T_nom.
    let t_nom = exact_plan().t_nom();
    assert!((on.metrics.dp - (on.metrics.t / t_nom - 1.0)).abs() < 1e-9);
}

/// Velocity noise on the measurement (0.01 rad/s, several times a Panda's): the identification fits the
/// settle phase's average of the observer's estimate, so the load is still found within 10 % and the run
/// passes.
#[test]
fn the_load_identification_survives_velocity_noise() {
    let plant = PlantConfig {
        payload: Some(PayloadDescription::NONE.with_parts(Some(1.0), Some([0.0, 0.0, 0.1]), None)),
        dq_noise_std: 0.01,
        noise_seed: 3,
        ..PlantConfig::default()
    };
    let o = go(
        &study_plan(),
        Nullspace::JointPath,
        PvcMode::Robust,
        12.0,
        &plant,
        false,
    );
    let id = o.identification.clone().unwrap().unwrap();
    let p = id.fit.unwrap().payload.unwrap();
    assert!(id.replanned && (p.mass - 1.0).abs() < 0.1, "{id:?}");
    assert_passes(&o, 10.0, "1 kg unmodelled with velocity noise");
}
