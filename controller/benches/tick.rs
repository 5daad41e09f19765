//! Criterion: one controller tick for each controller with PVC, on the paper's circle mid-path.
//! `bench/compare.py --group tick` puts Pinocchio's C++ time of the tick's model terms beside it.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::hint::black_box;
use std::sync::Arc;
use tspvc_controller::config::{ControllerConfig, Nullspace, PvcMode};
use tspvc_controller::controller::{Controller, Measurement, Phase};
use tspvc_controller::lookahead::{sddot_cap, VelocityLimit};
use tspvc_controller::model::urdf::{description_from_urdf, to_urdf};
use tspvc_controller::model::*;
use tspvc_controller::paper;
use tspvc_controller::plan::{Plan, PlanConfig};
use tspvc_controller::testing::measure;

/// A controller advanced in closed loop to s = 0.6 (past the zero-inertia point) against the true model,
/// integrated here by semi-implicit Euler with the torque clipped (the plant crate's RK4 is not a
/// dependency of this crate): the benchmarked tick sees a realistic state with feasible bounds.
fn mid_path(
    plan: &Arc<Plan>,
    controller: Nullspace,
    lookahead_ticks: Option<usize>,
    mode: PvcMode,
    robot_limits: bool,
    truth: &Model,
) -> (Controller, Measurement) {
    let d = ControllerConfig::default();
    let cfg = ControllerConfig {
        controller,
        lookahead_ticks: lookahead_ticks.unwrap_or(d.lookahead_ticks),
        pvc_mode: mode,
        ..d
    };
    // With the robot's limits, a second controller with the bounds on follows the same measurements in
    // the shadow of the first (which drives the arm), so that both are benchmarked at the same state.
    let mut shadow = robot_limits.then(|| {
        let with_limits = ControllerConfig {
            torque_rate_bounds: true,
            velocity_bounds: true,
            ..cfg.clone()
        };
        Controller::new(plan.clone(), with_limits).unwrap()
    });
    let mut c = Controller::new(plan.clone(), cfg).unwrap();
    let mut data = Data::new();
    let (mut q, mut dq) = (plan.q_start(), Vector7::zeros());
    let lim = truth.limits;
    let substeps = 10;
    let h = c.config().dt / substeps as f64;
    loop {
        let m = measure(truth, &q, &dq);
        if c.state().phase == Phase::Path && c.state().s >= 0.6 {
            return (shadow.unwrap_or(c), m);
        }
        if let Some(sh) = shadow.as_mut() {
            sh.step(&m);
        }
        let mut tau = c.step(&m).tau;
        for i in 0..NJ {
            tau[i] = tau[i].clamp(lim.tau_min[i], lim.tau_max[i]);
        }
        for _ in 0..substeps {
            let ddq = forward_dynamics(truth, &mut data, &q, &dq, &tau).unwrap();
            dq += ddq * h;
            q += dq * h;
        }
    }
}

fn bench(cr: &mut Criterion) {
    let plan = Arc::new(paper::plan(&Model::panda(), PlanConfig::default()).unwrap());
    let truth = Model::panda();
    let mut g = cr.benchmark_group("tick");
    g.warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    // The default (robust PVC with the observer, look-ahead 8), C3 with the paper's law, C3 without the
    // look-ahead, and C3 with the robot's limits (torque-rate and velocity bounds, docs/controller.md) at
    // the state of c3_pvc.
    let robust = PvcMode::Robust;
    for (name, c, la, mode, limits) in [
        ("c1_pvc", Nullspace::Equilibrium, None, robust, false),
        ("c2_pvc", Nullspace::Damping, None, robust, false),
        ("c3_pvc", Nullspace::JointPath, None, robust, false),
        (
            "c3_paper_pvc",
            Nullspace::JointPath,
            None,
            PvcMode::Paper,
            false,
        ),
        (
            "c3_pvc_no_lookahead",
            Nullspace::JointPath,
            Some(0),
            robust,
            false,
        ),
        (
            "c3_pvc_robot_limits",
            Nullspace::JointPath,
            None,
            robust,
            true,
        ),
        (
            "c3_pvc_no_lookahead_robot_limits",
            Nullspace::JointPath,
            Some(0),
            robust,
            true,
        ),
    ] {
        let (ctrl, m) = mid_path(&plan, c, la, mode, limits, &truth);
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || ctrl.clone(),
                |c| black_box(c.step(black_box(&m))),
                BatchSize::SmallInput,
            )
        });
    }
    // The Panda read from its URDF (the bundled model written by `to_urdf`: every placement a signed
    // permutation, as the DH rows) and the same URDF with every joint origin's roll turned by 1e-6 rad (no
    // placement a permutation: the general 3×3 path of the forward kinematics), C3 + PVC.
    let panda_urdf = to_urdf(&Model::panda());
    for (name, turn) in [("c3_pvc_urdf_panda", 0.0), ("c3_pvc_urdf_general", 1e-6)] {
        let mut d = description_from_urdf(&panda_urdf, name, &Default::default()).unwrap();
        for j in &mut d.joint {
            if let Some(o) = &mut j.origin {
                o.rpy[0] += turn;
            }
        }
        let m = Model::from_description(d, name)
            .and_then(|m| m.with_tcp_offset(Model::panda().description.tcp_offset))
            .unwrap();
        let p = Arc::new(paper::plan(&m, PlanConfig::default()).unwrap());
        let (ctrl, meas) = mid_path(&p, Nullspace::JointPath, None, robust, false, &m);
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || ctrl.clone(),
                |c| black_box(c.step(black_box(&meas))),
                BatchSize::SmallInput,
            )
        });
    }
    // The look-ahead alone at the state of c3_pvc, without and with the velocity rows of the robot's limits
    // (the part of their cost the whole-tick entries cannot isolate: the shadow's path state differs).
    let (mut ctrl, m) = mid_path(&plan, Nullspace::JointPath, None, robust, false, &truth);
    let st = *ctrl.state();
    let map = ctrl.torque_map_at(&m, st.s, st.s_dot).unwrap();
    let lim = plan.model.limits;
    let iv = tspvc_controller::topp::interval_with_skip(
        map.beta1.as_slice(),
        map.beta2.as_slice(),
        lim.tau_min.as_slice(),
        lim.tau_max.as_slice(),
        plan.sddot_scale,
        ctrl.config().bound_skip_ratio,
    );
    for (name, velocity) in [("lookahead", false), ("lookahead_velocity_rows", true)] {
        let mut inp = ctrl.lookahead_input(&map, (st.s, st.s_dot), (iv.lo, iv.hi), &m.dq);
        if velocity {
            let dq_max = lim.qd_max * (1.0 - 2.0 * ctrl.config().velocity_margin);
            inp.velocity = Some(VelocityLimit {
                dq: m.dq.as_ref(),
                dq_max: dq_max.into(),
            });
        }
        g.bench_function(name, |b| b.iter(|| black_box(sddot_cap(black_box(&inp)))));
    }
    // The model terms of the tick alone (FK, Jacobian, J̇q̇, CRBA, n), as Pinocchio's "tick_terms" minus the
    // factorisations.
    let (_, m) = mid_path(&plan, Nullspace::JointPath, None, robust, false, &truth);
    let mut d = Data::new();
    g.bench_function("model_terms", |b| {
        b.iter(|| {
            black_box(tick_terms(
                &plan.model,
                &mut d,
                black_box(&m.q),
                black_box(&m.dq),
            ))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
