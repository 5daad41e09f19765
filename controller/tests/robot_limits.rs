//! PVC with the robot's limits (`torque_rate_bounds`, `velocity_bounds`): the s̈ intervals against the
//! constraints they stand for, evaluated s̈ by s̈; the model's joint-acceleration map against the forward
//! dynamics; the look-ahead's velocity rows braking a double integrator in time; the configuration errors.

use std::sync::Arc;
use tspvc_controller::config::{ControllerConfig, Nullspace};
use tspvc_controller::controller::Controller;
use tspvc_controller::lookahead::{
    sddot_cap, LookaheadInput, TorqueRows, TorqueTable, VelocityLimit,
};
use tspvc_controller::model::{forward_dynamics, Data, Model, Vector7, NJ};
use tspvc_controller::paper;
use tspvc_controller::plan::{Plan, PlanConfig};
use tspvc_controller::testing::{measure, Rng};
use tspvc_controller::topp::ToppProblem;

fn plan() -> Arc<Plan> {
    Arc::new(paper::plan(&Model::panda(), PlanConfig::default()).unwrap())
}

fn config(controller: Nullspace) -> ControllerConfig {
    ControllerConfig {
        controller,
        torque_rate_bounds: true,
        velocity_bounds: true,
        // Every joint with β1 ≠ 0 enters the bounds, so that the constraint below is the whole story.
        bound_skip_ratio: 0.0,
        ..ControllerConfig::default()
    }
}

/// The feasible set of `ok` (an interval) is `[lo, hi]` to 1e-9 (relative to the magnitude): `ok` holds
/// at both ends and between them and fails just outside and at points scanned far outside; an empty
/// interval (lo > hi) has `ok` fail everywhere scanned.
fn assert_interval(what: &str, lo: f64, hi: f64, ok: &dyn Fn(f64) -> bool) {
    let tol = |u: f64| 1e-9 * u.abs().max(1.0);
    if lo > hi {
        for k in 0..=20_000 {
            let u = -2e3 + 0.2 * k as f64;
            assert!(
                !ok(u),
                "{what}: empty interval ({lo}, {hi}) but s̈ = {u} is feasible"
            );
        }
        assert!(
            !ok(lo) && !ok(hi),
            "{what}: empty interval but an end is feasible"
        );
        return;
    }
    for k in 0..=100 {
        let u = lo + (hi - lo) * k as f64 / 100.0;
        if u.is_finite() {
            assert!(ok(u), "{what}: s̈ = {u} inside ({lo}, {hi}) is infeasible");
        }
    }
    for (end, dir) in [(lo, -1.0), (hi, 1.0)] {
        if end.is_finite() {
            let out = end + dir * tol(end);
            assert!(
                !ok(out),
                "{what}: s̈ = {out} just outside ({lo}, {hi}) is feasible"
            );
            for k in 1..=50 {
                let far = end + dir * (k as f64).powi(3);
                assert!(
                    !ok(far),
                    "{what}: s̈ = {far} outside ({lo}, {hi}) is feasible"
                );
            }
        }
    }
}

#[test]
fn the_rate_and_velocity_intervals_equal_their_constraints_on_random_states() {
    let plan = plan();
    let model = &plan.model;
    let lim = model.limits;
    let mut rng = Rng(0x5eed_1234);
    let mut data = Data::new();
    let (mut checked, mut nonempty_rate, mut nonempty_vel, mut finite_vel) = (0, 0, 0, 0);
    for case in 0..300 {
        let c = Nullspace::ALL[case % 3];
        let mut ctrl = Controller::new(plan.clone(), config(c)).unwrap();
        let dt = ctrl.config().dt;
        let margin = ctrl.config().velocity_margin;
        // Near the joint path (a state the controller meets; far from it the feedback alone leaves the
        // torque limits).
        let (s, sd) = (rng.range(0.02, 0.98), rng.range(0.0, 1.5));
        let q = plan.joint_path.eval(s).q + rng.v(0.02);
        let vmax = lim.qd_max * (1.0 - margin);
        // Joint velocities up to and a little beyond the bound on odd cases (the velocity interval binds),
        // moderate ones on even cases (the torques stay inside their limits, the rate interval binds).
        let scale = if case % 2 == 1 { 1.02 } else { 0.2 };
        let dq = Vector7::from_fn(|i, _| vmax[i] * rng.range(-scale, scale));
        let m = measure(model, &q, &dq);
        // τ_prev near the torque of some s̈, so that most rate intervals are not empty.
        let Some(map0) = ctrl.torque_map_at(&m, s, sd) else {
            continue;
        };
        let u0 = rng.range(-5.0, 5.0);
        let band = lim.dtau_max * dt;
        // Every fifth case further off, so that some intervals are empty.
        let spread = if case % 5 == 4 { 3.0 } else { 0.5 };
        let tau_prev = Vector7::from_fn(|i, _| {
            map0.beta1[i] * u0 + map0.beta2[i] + band[i] * rng.range(-spread, spread)
        });
        let (map, iv) = ctrl.robot_limit_intervals_at(&m, s, sd, &tau_prev).unwrap();
        let (rate, vel) = (iv.rate, iv.velocity);
        assert_eq!(map.beta1, map0.beta1);
        // The joint-acceleration map is the model's forward dynamics of the torque (d̂ = 0 here).
        for u in [-3.0, 0.0, 5.0] {
            let tau = map.beta1 * u + map.beta2;
            let qdd = forward_dynamics(model, &mut data, &q, &dq, &tau).unwrap();
            let pred = map.qdd1 * u + map.qdd2;
            assert!(
                (qdd - pred).amax() < 1e-9 * qdd.amax().max(1.0),
                "case {case}: q̈ map {pred:?} against forward dynamics {qdd:?}"
            );
        }
        let rate_ok = |u: f64| {
            (0..NJ).all(|i| {
                let t = map.beta1[i] * u + map.beta2[i];
                let (lo, hi) = (
                    (tau_prev[i] - band[i]).max(lim.tau_min[i]),
                    (tau_prev[i] + band[i]).min(lim.tau_max[i]),
                );
                let e = 1e-12 * t.abs().max(1.0);
                t >= lo - e && t <= hi + e
            })
        };
        let vel_ok = |u: f64| {
            (0..NJ).all(|i| {
                let v = dq[i] + dt * (map.qdd1[i] * u + map.qdd2[i]);
                v.abs() <= vmax[i] * (1.0 + 1e-14)
            })
        };
        assert_interval(&format!("case {case} rate"), rate.0, rate.1, &rate_ok);
        assert_interval(&format!("case {case} velocity"), vel.0, vel.1, &vel_ok);
        checked += 1;
        nonempty_rate += usize::from(rate.0 <= rate.1);
        nonempty_vel += usize::from(vel.0 <= vel.1);
        finite_vel += usize::from(vel.0 <= vel.1 && (vel.0.is_finite() || vel.1.is_finite()));
    }
    assert!(checked > 250, "only {checked} states had a torque map");
    // Both kinds of case occur: the test exercises non-empty intervals with finite ends and empty ones.
    assert!(
        nonempty_rate > checked / 5 && nonempty_rate < checked,
        "rate: {nonempty_rate}/{checked} non-empty"
    );
    assert!(
        nonempty_vel > checked / 4 && nonempty_vel < checked,
        "velocity: {nonempty_vel}/{checked} non-empty"
    );
    assert!(
        finite_vel > 10,
        "velocity: {finite_vel} non-empty intervals with a finite end"
    );
}

/// q_1'(s) of the integrator: 1 up to s = 0.45, rising linearly to 4 at s = 0.5, 4 beyond.
fn integrator_dq(s: f64) -> f64 {
    1.0 + 3.0 * ((s - 0.45) / 0.05).clamp(0.0, 1.0)
}

/// A double integrator on joint 1 of the table: τ_1 = s̈ (|τ_1| ≤ 10), with q_1'(s) of [`integrator_dq`],
/// so that the velocity limit |q̇_1| ≤ 1 caps ṡ at 1 and then, from s = 0.5, at 0.25. The other joints carry
/// nothing.
fn integrator_table() -> TorqueTable {
    let grid = ToppProblem::uniform_grid(1000);
    let (mut a, mut b, mut c) = (vec![], vec![], vec![]);
    for _ in &grid {
        let mut ai = vec![0.0; NJ];
        ai[0] = 1.0;
        a.push(ai);
        b.push(vec![0.0; NJ]);
        c.push(vec![0.0; NJ]);
    }
    let p = ToppProblem::torque(grid.clone(), &a, &b, &c, &[-10.0; NJ], &[10.0; NJ]).unwrap();
    let mut t = TorqueTable::from_problem(&p).unwrap();
    t.dq = grid
        .iter()
        .map(|&s| {
            let mut d = [0.0; NJ];
            d[0] = integrator_dq(s);
            d
        })
        .collect();
    t
}

/// Runs the integrator at full acceleration demand from (s, ṡ) = (0.3, 0.9) to s = 0.6; returns the largest
/// |q̇_1| = q_1'(s)ṡ reached and the final ṡ.
fn integrator_run(horizon: usize) -> (f64, f64) {
    integrator_run_with(horizon, 0.0, 0.9)
}

/// [`integrator_run`] from ṡ = `sd0`, with the measured joint velocity q_1'(s)ṡ + `delta` (a discrepancy the
/// look-ahead holds constant).
fn integrator_run_with(horizon: usize, delta: f64, sd0: f64) -> (f64, f64) {
    let t = integrator_table();
    let (tau_min, tau_max) = ([-10.0; NJ], [10.0; NJ]);
    let dq_max = [1.0; NJ];
    let dt = 1e-3;
    let (mut s, mut sd) = (0.3, sd0);
    let mut worst: f64 = 0.0;
    while s < 0.6 {
        let d1 = integrator_dq(s);
        let mut beta1 = [0.0; NJ];
        beta1[0] = 1.0;
        let beta2 = [0.0; NJ];
        let mut dq = [0.0; NJ];
        dq[0] = d1 * sd + delta;
        let (lo, hi) = (-10.0, 10.0);
        let rows = TorqueRows::new(&beta1, &beta2, &tau_min, &tau_max);
        let inp = LookaheadInput {
            horizon,
            velocity: Some(VelocityLimit { dq: &dq, dq_max }),
            ..LookaheadInput::new(&t, (s, sd, dt), rows, (lo, hi), 10.0)
        };
        let u = match sddot_cap(&inp) {
            Some(cap) if horizon > 0 => hi.min(cap).max(lo),
            _ => hi,
        };
        s += sd * dt + 0.5 * u * dt * dt;
        sd = (sd + u * dt).max(0.0);
        worst = worst.max(integrator_dq(s) * sd + delta);
    }
    (worst, sd)
}

/// A double-integrator run (worst |q̇_1|, final ṡ) kept |q̇_1| ≤ 1 and ended at ṡ = `end`, the most the limit
/// allows. The limit is checked at points one tick of travel apart: between them it may be passed by a hair.
fn assert_held_to_the_limit((worst, end_speed): (f64, f64), end: f64, what: &str) {
    assert!(worst <= 1.0 + 1e-4, "{what}: |q̇_1| reached {worst} > 1");
    assert!(
        (end_speed - end).abs() < 1e-3,
        "{what}: final ṡ {end_speed}, the limit allows {end}"
    );
}

#[test]
fn the_look_ahead_brakes_a_double_integrator_in_time_for_a_velocity_limit() {
    // Braking 0.9 -> 0.25 at s̈ = −10 takes (0.81 − 0.0625)/20 = 0.037 of path, about 45 ticks at this
    // speed: a horizon that sees it in time keeps |q̇_1| ≤ 1 everywhere, one too short does not.
    let (short, _) = integrator_run(10);
    assert!(
        short > 1.3,
        "a 10-tick horizon should run into the limit, reached {short}"
    );
    // A long enough one keeps the limit, and brakes no more than it must: ṡ rides the limit 0.25 at the end.
    assert_held_to_the_limit(integrator_run(80), 0.25, "an 80-tick horizon");
    // A measured velocity 0.2 above the path's (the arm off the joint path), from ṡ = 0.7 (|q̇_1| = 0.9): the
    // room is 0.8, so ṡ rises to 0.8 and ends at 0.8 / 4 = 0.2.
    assert_held_to_the_limit(integrator_run_with(80, 0.2, 0.7), 0.2, "with a discrepancy");
}

#[test]
fn reset_restores_a_fresh_controller_with_the_robot_limits_on() {
    // The velocity filter, the discrepancy filter, the rate reference and the counters all start again.
    let plan = plan();
    let cfg = ControllerConfig {
        velocity_filter_hz: 100.0,
        settle_max_time: 0.01,
        ..config(Nullspace::JointPath)
    };
    let ms: Vec<_> = (0..300)
        .map(|k| {
            let (q, dq) = tspvc_controller::testing::state_near(&plan, k as f64 / 300.0, k);
            measure(&plan.model, &q, &dq)
        })
        .collect();
    let mut used = Controller::new(plan.clone(), cfg.clone()).unwrap();
    for m in &ms {
        used.step(m);
    }
    assert!(used.state().path_ticks > 0);
    used.reset();
    let mut fresh = Controller::new(plan.clone(), cfg).unwrap();
    for (k, m) in ms.iter().enumerate() {
        let (a, b) = (used.step(m), fresh.step(m));
        assert_eq!(a.tau, b.tau, "tick {k}");
        assert_eq!(a.diag.s_ddot, b.diag.s_ddot, "tick {k}");
    }
    assert_eq!(used.state(), fresh.state());
}

#[test]
fn the_bounds_name_what_the_model_lacks() {
    let mut desc = Model::panda().description.clone();
    desc.joint[3].dtau_max = None;
    let model = Model::from_description(desc, "test").unwrap();
    assert_eq!(model.limits.dtau_max[3], f64::INFINITY);
    let plan = Arc::new(paper::plan(&model, PlanConfig::default()).unwrap());
    let Err(e) = Controller::new(plan.clone(), config(Nullspace::JointPath)) else {
        panic!("a model without dtau_max for joint 4 was accepted with torque_rate_bounds");
    };
    assert_eq!(e.field, "torque_rate_bounds");
    assert!(e.message.contains("joint 4"), "{e}");
    // Without the rate bounds the same plan is fine.
    let cfg = ControllerConfig {
        torque_rate_bounds: false,
        ..config(Nullspace::JointPath)
    };
    Controller::new(plan, cfg).unwrap();
    let bad = ControllerConfig {
        velocity_margin: 0.7,
        ..ControllerConfig::default()
    };
    assert_eq!(bad.validate().unwrap_err().field, "velocity_margin");
}

#[test]
fn the_nullspace_stiffness_yields_near_a_velocity_limit() {
    // Controller 1 with the velocity bounds: with every joint below 91 % of its limit the torque map is the
    // plain one; with a joint at 97 % or more it is the map without the stiffness term (K_q = 0).
    let plan = plan();
    let lim = plan.model.limits;
    let base = ControllerConfig {
        controller: Nullspace::Equilibrium,
        ..ControllerConfig::default()
    };
    let with = ControllerConfig {
        velocity_bounds: true,
        ..base.clone()
    };
    let no_k = ControllerConfig {
        k_q: Some(0.0),
        ..base.clone()
    };
    let s = 0.4;
    let q = plan.joint_path.eval(s).q;
    let mut rng = Rng(7);
    for (ratio, yielded) in [
        (0.5, 0.0),
        (0.9, 0.0),
        (0.97, 1.0),
        (0.99, 1.0),
        (0.94, 0.5),
    ] {
        let mut dq = rng.v(0.3).component_mul(&lim.qd_max);
        dq[2] = ratio * lim.qd_max[2];
        let m = measure(&plan.model, &q, &dq);
        let map = |cfg: &ControllerConfig| {
            Controller::new(plan.clone(), cfg.clone())
                .unwrap()
                .torque_map_at(&m, s, 0.5)
                .unwrap()
        };
        let (a, full, none) = (map(&with), map(&base), map(&no_k));
        // β2 is affine in K_q: the yielded map lies `yielded` of the way from the full one to none.
        let expect = full.beta2 + (none.beta2 - full.beta2) * yielded;
        assert!(
            (a.beta2 - expect).amax() < 1e-9 * full.beta2.amax().max(1.0),
            "ratio {ratio}: beta2 {:?}, expected {:?}",
            a.beta2,
            expect
        );
        assert_eq!(a.beta1, full.beta1, "Controller 1's beta1 has no K_q term");
    }
}
