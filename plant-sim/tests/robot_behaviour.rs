//! The plant's real-robot behaviours, each switchable: the torque-rate limiter (libfranka 0.9's
//! `limitRate`), the safety stop on a joint velocity or position limit, Gaussian noise on the measured
//! joint velocity, and a true TCP other than the model's.

use std::sync::Arc;
use tspvc_controller::config::Nullspace;
use tspvc_controller::model::{gravity, Data, Model, Vector7, NJ};
use tspvc_controller::paper;
use tspvc_controller::plan::PlanConfig;
use tspvc_plant_sim::plant::{Plant, PlantConfig, StopKind};
use tspvc_plant_sim::run::{run, RunLimits};

fn ready() -> Vector7 {
    Model::panda().ready
}

#[test]
fn the_rate_limiter_moves_the_applied_torque_one_newton_metre_per_tick_from_the_holding_torque() {
    let nominal = Model::panda();
    let cfg = PlantConfig {
        torque_rate_limit: true,
        ..PlantConfig::default()
    };
    let mut p = Plant::new(&nominal, cfg, ready()).unwrap();
    let g = gravity(&nominal, &mut Data::new(), &ready());
    // A jump of 50 N m on joint 1 above the holding torque, held for 60 ticks.
    let mut target = g;
    target[0] += 50.0;
    for k in 1..=60u64 {
        p.step(&target).unwrap();
        let want = g[0] + (k as f64).min(50.0);
        assert!(
            (p.tau_applied[0] - want).abs() < 1e-9,
            "tick {k}: {} vs {want}",
            p.tau_applied[0]
        );
    }
    // Clipped while it ramped: 49 steps (the 50th arrives at the target; the other joints are commanded
    // their constant holding torque, never clipped).
    assert_eq!(p.counters.rate_limited_steps, 49);
    // Without a dtau_max in the model the limiter is a configuration error naming the joint.
    let mut d = nominal.description.clone();
    d.joint[2].dtau_max = None;
    let bare = Model::from_description(d, "<test>").unwrap();
    let e = Plant::new(
        &bare,
        PlantConfig {
            torque_rate_limit: true,
            ..PlantConfig::default()
        },
        ready(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("dtau_max") && e.contains("joint 3"), "{e}");
}

#[test]
fn the_safety_stop_ends_the_run_where_a_joint_passes_its_velocity_limit() {
    // The study's nominal profile asks joint 1 for several times its velocity limit (docs/study.md): without
    // PVC the robot's reflex stops the path.
    let nominal = Model::panda();
    let plan = Arc::new(paper::plan(&nominal, PlanConfig::default()).unwrap());
    let cfg = paper::controller_config(Nullspace::JointPath, false, None);
    let go = |safety_stop: bool| {
        let plant = PlantConfig {
            safety_stop,
            ..PlantConfig::default()
        };
        run(&plan, &nominal, &cfg, &plant, &RunLimits::default(), false).unwrap()
    };
    let o = go(true);
    let st = o.metrics.stopped.clone().expect("a safety stop");
    assert!(!o.metrics.completed);
    assert_eq!(st.stop.kind, StopKind::Velocity);
    let j = st.stop.joint - 1;
    assert!(st.stop.value.abs() > nominal.limits.qd_max[j]);
    assert_eq!(st.stop.limit, nominal.limits.qd_max[j]);
    assert!(st.s > 0.0 && st.s < 1.0, "{st:?}");
    assert!(
        st.message
            .starts_with(&format!("stopped: joint {} velocity", j + 1))
            && st.message.contains("s = "),
        "{}",
        st.message
    );
    // Without the stop the same run completes (the simulator only counts the violations).
    let free = go(false);
    assert!(free.metrics.completed && free.metrics.stopped.is_none());
    assert!(free.metrics.velocity_limit_ticks > 0);
    // A stopped plant holds still.
    let mut p = Plant::new(
        &nominal,
        PlantConfig {
            safety_stop: true,
            ..PlantConfig::default()
        },
        ready(),
    )
    .unwrap();
    let mut tau = Vector7::zeros();
    tau[0] = 87.0;
    while p.stopped.is_none() {
        p.step(&tau).unwrap();
        assert!(p.t < 1.0);
    }
    let q = p.q;
    p.step(&tau).unwrap();
    assert_eq!(p.q, q);
    assert_eq!(p.dq, Vector7::zeros());
}

#[test]
fn the_velocity_noise_has_its_standard_deviation_and_its_seed() {
    let nominal = Model::panda();
    let noisy = |seed: u64| {
        Plant::new(
            &nominal,
            PlantConfig {
                dq_noise_std: 0.01,
                noise_seed: seed,
                ..PlantConfig::default()
            },
            ready(),
        )
        .unwrap()
    };
    let (mut a, mut b, mut c) = (noisy(7), noisy(7), noisy(8));
    let n = 20_000;
    let (mut sum, mut sum2) = (0.0, 0.0);
    let mut differ = false;
    for _ in 0..n {
        let (ma, mb, mc) = (a.measure(), b.measure(), c.measure());
        assert_eq!(ma.dq, mb.dq, "the same seed, the same noise");
        differ |= ma.dq != mc.dq;
        for i in 0..NJ {
            sum += ma.dq[i];
            sum2 += ma.dq[i] * ma.dq[i];
        }
        // The position is not noisy.
        assert_eq!(ma.q, ready());
    }
    assert!(differ);
    let m = (n * NJ) as f64;
    let mean = sum / m;
    let sd = (sum2 / m - mean * mean).sqrt();
    assert!(mean.abs() < 3e-4, "mean {mean}");
    assert!((sd - 0.01).abs() < 2e-4, "sd {sd}");
    let e = Plant::new(
        &nominal,
        PlantConfig {
            dq_noise_std: -1.0,
            ..PlantConfig::default()
        },
        ready(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("dq_noise_std"), "{e}");
}

#[test]
fn a_longer_true_tool_moves_the_measured_tcp_along_the_flange_axis() {
    let nominal = Model::panda();
    let mut p0 = Plant::new(&nominal, PlantConfig::default(), ready()).unwrap();
    let mut p1 = Plant::new(
        &nominal,
        PlantConfig {
            tcp_offset: Some(0.185),
            ..PlantConfig::default()
        },
        ready(),
    )
    .unwrap();
    let (t0, t1) = (p0.measure().tcp.unwrap(), p1.measure().tcp.unwrap());
    let along = t0.r.column(2) * (0.185 - 0.1034);
    assert!((t1.p - t0.p - along).norm() < 1e-12);
    assert_eq!(t1.r, t0.r);
}

/// The experiment's plan: the circle on the nominal Panda with its velocity and acceleration limits.
fn limited_plan(model: &Model) -> Arc<tspvc_controller::plan::Plan> {
    use tspvc_controller::plan::{AccelerationLimits, LimitSource, Plan};
    let cfg = PlanConfig {
        velocity_limits: true,
        acceleration_limits: Some(AccelerationLimits::From(LimitSource::Model)),
        ..PlanConfig::default()
    };
    Arc::new(Plan::new(model.clone(), paper::circle(), cfg).unwrap())
}

#[test]
fn with_the_rate_bounds_every_command_stays_in_the_band_of_the_last_even_when_the_band_is_too_narrow(
) {
    use tspvc_controller::config::ControllerConfig;
    // A robot with a torque-rate limit of 200 N m/s (0.2 N m per tick): too narrow for the path, so the
    // controller must drop the rate bound on some ticks (its policy) and clip its output. Every command,
    // from the first (against the model's holding torque) through the settle phase, the path and the end,
    // is within the band of the one before, and the plant's limiter, with the same limit, never clips.
    let mut d = Model::panda().description.clone();
    for j in d.joint.iter_mut() {
        j.dtau_max = Some(200.0);
    }
    let model = Model::from_description(d, "<test>").unwrap();
    let plan = limited_plan(&model);
    let ctrl = ControllerConfig {
        controller: Nullspace::JointPath,
        torque_rate_bounds: true,
        velocity_bounds: true,
        ..ControllerConfig::default()
    };
    let plant = PlantConfig {
        torque_rate_limit: true,
        ..PlantConfig::default()
    };
    let o = run(&plan, &model, &ctrl, &plant, &RunLimits::default(), true).unwrap();
    let m = &o.metrics;
    let band = 200.0 * ctrl.dt;
    let g0 = gravity(&model, &mut Data::new(), &plan.q_start());
    let mut prev = g0;
    for (k, r) in o.records.iter().enumerate() {
        let tau = r.command.tau;
        let step = (tau - prev).amax();
        assert!(
            step <= band * (1.0 + 1e-12) + 1e-12,
            "tick {k} ({:?}): the command moved {step} N m, the band is {band}",
            r.command.diag.phase
        );
        prev = tau;
    }
    assert!(
        m.rate_relaxed_ticks + m.velocity_relaxed_ticks > 0 && m.rate_clipped_ticks > 0,
        "the narrow band never made the policy act: {m:?}"
    );
    assert_eq!(m.plant_rate_limited_steps, 0, "{m:?}");
    assert!(o.records.iter().any(|r| r.command.diag.rate_clipped));
    assert_eq!(m.torque_violation_ticks, 0);
}
