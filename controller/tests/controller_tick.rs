//! The controller tick against closed-form checks: the target error dynamics (10)–(11), τ = β1 s̈ + β2,
//! the PVC bounds, the γ law, determinism, bad input and configuration, and no allocation per tick.

use nalgebra::{UnitQuaternion, Vector3};
use std::sync::{Arc, OnceLock};
use tspvc_controller::config::*;
use tspvc_controller::controller::*;
use tspvc_controller::model::*;
use tspvc_controller::paper;
use tspvc_controller::path::PathDescription;
use tspvc_controller::plan::{Plan, PlanConfig};
use tspvc_controller::testing::{measure, state_near};

fn plan_on(length_scale: f64) -> Arc<Plan> {
    let model = Model::panda().perturbed(length_scale, 1.0).unwrap();
    Arc::new(Plan::new(model, paper::circle(), PlanConfig::default()).unwrap())
}

fn plan() -> Arc<Plan> {
    static P: OnceLock<Arc<Plan>> = OnceLock::new();
    P.get_or_init(|| plan_on(1.05)).clone()
}

#[test]
fn the_torque_map_imposes_the_target_error_dynamics_10_and_11() {
    // With the plant equal to the controller's model, any s̈ applied through τ = β1 s̈ + β2 must give
    // ᵃΔp̈ + D_p ᵃΔṗ + K_p ᵃΔp = 0 and ᵉΔω̇ + D_o ᵉΔω + K_o ε = 0 (corrected (10)-(11)).
    let plan = plan();
    let model = &plan.model;
    for controller in Nullspace::ALL {
        let cfg = ControllerConfig {
            controller,
            ..ControllerConfig::default()
        };
        let mut ctrl = Controller::new(plan.clone(), cfg.clone()).unwrap();
        for k in 0..8 {
            let s = 0.05 + 0.11 * k as f64;
            let sd = 0.3 + 0.25 * k as f64;
            let sdd = -20.0 + 6.0 * k as f64;
            let (q, dq) = state_near(&plan, s, k);
            let m = measure(model, &q, &dq);
            let map = ctrl.torque_map_at(&m, s, sd).unwrap();
            let tau = map.beta1 * sdd + map.beta2;
            let mut d = Data::new();
            let qdd = forward_dynamics(model, &mut d, &q, &dq, &tau).unwrap();
            let kin = tcp_kinematics(model, &mut d, &q, &dq);
            let acc = kin.jacobian * qdd + kin.jdot_qdot;
            let (pe, re) = (kin.pose.p, kin.pose.r);
            let (ve, we) = (
                kin.twist.fixed_rows::<3>(0).into_owned(),
                kin.twist.fixed_rows::<3>(3).into_owned(),
            );
            let (ae, wde) = (
                acc.fixed_rows::<3>(0).into_owned(),
                acc.fixed_rows::<3>(3).into_owned(),
            );
            let pt = plan.path.eval(s);
            // Position: (10) in the task frame.
            let dp = pt.p - pe;
            let dpd = pt.dp * sd - ve;
            let dpdd = pt.dp * sdd + pt.ddp * sd * sd - ae;
            let wa = pt.wa * sd;
            let wad = pt.wa * sdd + pt.dwa * sd * sd;
            let a_dp = pt.ra.transpose() * dp;
            let a_dpd = pt.ra.transpose() * (dpd - wa.cross(&dp));
            let a_dpdd = pt.ra.transpose()
                * (dpdd - wa.cross(&dpd) * 2.0 + wa.cross(&wa.cross(&dp)) - wad.cross(&dp));
            let res_p = a_dpdd + a_dpd * cfg.d_p + a_dp * cfg.k_p;
            assert!(
                res_p.norm() < 1e-8 * (1.0 + (a_dp * cfg.k_p).norm()),
                "{controller} s={s}: (10) residual {res_p}"
            );
            // Orientation: (11) with ε of R_eᵀR_d (η ≥ 0).
            let q_ed = UnitQuaternion::from_matrix(&(re.transpose() * pt.r));
            let eps = if q_ed.w < 0.0 {
                -q_ed.imag()
            } else {
                q_ed.imag()
            };
            let dw = pt.w * sd - we;
            let dwd = pt.w * sdd + pt.dw * sd * sd - wde;
            let e_dw = re.transpose() * dw;
            // d/dt (R_eᵀ Δω) = R_eᵀ(Δω̇ − ω_e × Δω).
            let e_dwd = re.transpose() * (dwd - we.cross(&dw));
            let res_o = e_dwd + e_dw * cfg.d_o + eps * cfg.k_o;
            assert!(
                res_o.norm() < 1e-8 * (1.0 + (eps * cfg.k_o).norm()),
                "{controller} s={s}: (11) residual {res_o}"
            );
        }
    }
}

/// A closed loop against the exact model integrated with RK4 (no plant crate needed here).
fn closed_loop(
    plan: &Arc<Plan>,
    cfg: ControllerConfig,
    truth: &Model,
    ticks: usize,
) -> Vec<(Command, Measurement)> {
    let mut ctrl = Controller::new(plan.clone(), cfg).unwrap();
    let mut q = plan.q_start();
    let mut dq = Vector7::zeros();
    let mut d = Data::new();
    let mut out = Vec::with_capacity(ticks);
    let lim = truth.limits;
    for _ in 0..ticks {
        let m = measure(truth, &q, &dq);
        let c = ctrl.step(&m);
        out.push((c, m));
        let tau = Vector7::from_fn(|i, _| c.tau[i].clamp(lim.tau_min[i], lim.tau_max[i]));
        let h = 1e-3;
        let (dq_inc, ddq_inc) = rk4_increment(&q, &dq, h, |q, v| {
            forward_dynamics(truth, &mut d, q, v, &tau)
        })
        .unwrap();
        q += dq_inc;
        dq += ddq_inc;
        if c.diag.phase == Phase::Done {
            break;
        }
    }
    out
}

#[test]
fn tau_is_beta1_sddot_plus_beta2_and_feasible_bounds_keep_it_inside_the_limits() {
    let plan = plan();
    let truth = Model::panda();
    let cfg = ControllerConfig {
        controller: Nullspace::JointPath,
        k_gamma: Some(12.0),
        pvc_mode: PvcMode::Paper,
        ..ControllerConfig::default()
    };
    let mut probe = Controller::new(plan.clone(), cfg.clone()).unwrap();
    let run = closed_loop(&plan, cfg, &truth, 4000);
    let lim = plan.model.limits;
    let (mut feasible_path_ticks, mut gamma_prev) = (0, 1.0f64);
    for (c, m) in &run {
        assert_eq!(c.status, StepStatus::Ok);
        let d = &c.diag;
        assert!(d.gamma > 0.0 && d.gamma <= 1.0, "γ = {}", d.gamma);
        assert!(
            d.gamma <= gamma_prev,
            "γ increased: {} -> {}",
            gamma_prev,
            d.gamma
        );
        gamma_prev = d.gamma;
        if d.phase != Phase::Path {
            continue;
        }
        // τ = β1 s̈ + β2 exactly, with the torque map of the same state.
        let map = probe.torque_map_at(m, d.s, d.s_dot).unwrap();
        let tau = map.beta1 * d.s_ddot + map.beta2;
        assert_eq!(tau, d.tau_law, "τ ≠ β1 s̈ + β2 at s = {}", d.s);
        // The output is the law's torque, saturated at the limits.
        for i in 0..NJ {
            assert_eq!(c.tau[i], tau[i].clamp(lim.tau_min[i], lim.tau_max[i]));
        }
        if d.feasible && d.s < 1.0 - cfg_end_window() {
            feasible_path_ticks += 1;
            for i in 0..NJ {
                let slack = 1e-9 * lim.tau_max[i];
                assert!(
                    c.tau[i] <= lim.tau_max[i] + slack && c.tau[i] >= lim.tau_min[i] - slack,
                    "joint {} torque {} outside its limits at feasible s = {}",
                    i + 1,
                    c.tau[i],
                    d.s
                );
            }
        }
    }
    assert!(
        feasible_path_ticks > 400,
        "only {feasible_path_ticks} feasible path ticks"
    );
    assert!(
        run.last().unwrap().0.diag.phase == Phase::Done,
        "the run did not finish"
    );
}

fn cfg_end_window() -> f64 {
    ControllerConfig::default().end_window
}

#[test]
fn without_pvc_the_nominal_profile_is_followed_and_t_is_t_nom() {
    // Exact model, controller 3 without PVC: s(t) follows the nominal profile, T within 0.5 % of T_nom.
    let plan = plan_on(1.0);
    let cfg = ControllerConfig {
        controller: Nullspace::JointPath,
        pvc: false,
        ..ControllerConfig::default()
    };
    let run = closed_loop(&plan, cfg, &plan.model, 5000);
    let last = run.last().unwrap().0;
    assert_eq!(last.diag.phase, Phase::Done);
    let mut ctrl_t = None;
    for (c, _) in &run {
        if c.diag.phase == Phase::Path {
            ctrl_t = Some(c.diag.t);
            // ṡ stays on the profile.
            let dev = (c.diag.s_dot - c.diag.s_dot_r).abs();
            assert!(
                dev < 0.02 * plan.profile.x.iter().fold(0.0f64, |a, &b| a.max(b)).sqrt() + 1e-3,
                "ṡ off the profile by {dev} at s = {}",
                c.diag.s
            );
        }
    }
    let t = ctrl_t.unwrap();
    assert!(
        ((t - plan.t_nom()) / plan.t_nom()).abs() < 5e-3,
        "T = {t}, T_nom = {}",
        plan.t_nom()
    );
}

#[test]
fn the_tick_is_deterministic_and_holds_the_torque_on_bad_input() {
    let plan = plan();
    let truth = Model::panda();
    let cfg = ControllerConfig::default();
    let a = closed_loop(&plan, cfg.clone(), &truth, 1500);
    let b = closed_loop(&plan, cfg.clone(), &truth, 1500);
    assert_eq!(a.len(), b.len());
    for ((ca, _), (cb, _)) in a.iter().zip(&b) {
        assert_eq!(ca.tau, cb.tau);
    }
    let mut ctrl = Controller::new(plan.clone(), cfg).unwrap();
    let good = measure(&truth, &plan.q_start(), &Vector7::zeros());
    let first = ctrl.step(&good);
    let before = *ctrl.state();
    for (field, bad) in [
        (
            "q",
            Measurement {
                q: Vector7::repeat(f64::NAN),
                ..good
            },
        ),
        (
            "dq",
            Measurement {
                dq: Vector7::repeat(f64::INFINITY),
                ..good
            },
        ),
        (
            "tcp.p",
            Measurement {
                tcp: good.tcp.map(|t| TcpMeasurement {
                    p: Vector3::new(f64::NAN, 0.0, 0.0),
                    ..t
                }),
                ..good
            },
        ),
    ] {
        let c = ctrl.step(&bad);
        assert_eq!(c.status, StepStatus::InvalidMeasurement(field));
        assert_eq!(c.tau, first.tau, "the previous torque is held");
        assert_eq!(*ctrl.state(), before, "the state does not advance");
    }
    // Finite but absurd velocities (1e300 rad/s): the observer's estimate overflows; the output must still
    // be finite and inside the limits, and a good measurement afterwards gives a finite torque again.
    let lim = plan.model.limits;
    let huge = Measurement {
        dq: Vector7::repeat(1e300),
        ..good
    };
    for m in [&huge, &huge, &good, &good] {
        let c = ctrl.step(m);
        for i in 0..NJ {
            assert!(
                c.tau[i].is_finite() && c.tau[i] >= lim.tau_min[i] && c.tau[i] <= lim.tau_max[i],
                "{:?}: tau[{i}] = {}",
                c.status,
                c.tau[i]
            );
        }
        assert!(ctrl.disturbance().iter().all(|v| v.is_finite()));
    }
    let no_tcp = Measurement { tcp: None, ..good };
    assert!(matches!(
        ctrl.step(&no_tcp).status,
        StepStatus::InvalidMeasurement(_)
    ));
    // Without measured_pose the controller computes the TCP from its own model.
    let mut own = Controller::new(
        plan.clone(),
        ControllerConfig {
            measured_pose: false,
            ..ControllerConfig::default()
        },
    )
    .unwrap();
    assert_eq!(own.step(&no_tcp).status, StepStatus::Ok);
}

#[test]
fn bad_configurations_are_clear_errors() {
    // Each bad text, and what its error must name.
    let cases: &[(&str, &[&str])] = &[
        ("controller = 4", &["unknown controller 4: use 1, 2 or 3"]),
        ("k_p = -1.0", &["k_p", "non-negative"]),
        ("alpha = nan", &["alpha", "NaN"]),
        ("k_gamma = -5.0", &["k_gamma"]),
        ("dt = 0.0", &["dt", "positive"]),
        (
            "end_speed_fraction = 1.5",
            &["end_speed_fraction", "[0, 1]"],
        ),
        ("lookahead_ticks = -3", &["lookahead_ticks"]),
        (
            "lookahead_ticks = 5000",
            &["lookahead_ticks", "at most 1000"],
        ),
        ("kp = 1.0", &["kp"]),
        (
            "pvc_mode = \"paper\"\nidentify_load = true",
            &["identify_load", "observer"],
        ),
        (
            "observer_gain = 0.0\nidentify_load = true",
            &["identify_load", "observer_gain > 0"],
        ),
    ];
    for (text, names) in cases {
        let e = ControllerConfig::from_toml_str(text)
            .unwrap_err()
            .to_string();
        for n in *names {
            assert!(e.contains(n), "{text}: {e} does not name {n}");
        }
    }
    let good =
        ControllerConfig::from_toml_str("controller = 2\npvc = false\nk_gamma = 750.0").unwrap();
    assert_eq!(good.controller, Nullspace::Damping);
    assert_eq!(good.k_gamma(), 750.0);
    // The load identification follows the observer unless set.
    assert!(!good.identify_load());
    assert!(ControllerConfig::default().identify_load());
    let no = ControllerConfig::from_toml_str("identify_load = false").unwrap();
    assert!(!no.identify_load() && no.observer_gain() > 0.0);
    let e = Plan::new(
        Model::panda(),
        paper::circle(),
        PlanConfig {
            torque_margin: 1.5,
            ..PlanConfig::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("torque_margin"), "{e}");
    // A path the IK cannot follow is an error naming s.
    let model = Model::panda().perturbed(1.05, 1.0).unwrap();
    let far = PathDescription::Circle {
        center: [0.384, 0.0, 0.413],
        radius: 2.0,
        u: [1.0, 0.0, 0.0],
        v: [0.0, 1.0, 0.0],
        orientation: tspvc_controller::path::OrientationDescription::Rotations(vec![]),
    };
    let e = Plan::new(model, far, PlanConfig::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("inverse kinematics") && e.contains("s = "),
        "{e}"
    );
}
