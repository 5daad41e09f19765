//! Criterion: one controller tick for each controller with PVC, on the paper's circle mid-path.
//! `bench/compare.py --group tick` puts Pinocchio's C++ time of the tick's model terms beside it.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::hint::black_box;
use std::sync::Arc;
use tspvc::config::{ControllerConfig, Nullspace};
use tspvc::controller::{Controller, Measurement, Phase};
use tspvc::model::*;
use tspvc::path::PathDescription;
use tspvc::plan::{Plan, PlanConfig};

fn measure(model: &Model, q: &Vector7, dq: &Vector7) -> Measurement {
    Measurement::from_model(model, &mut Data::new(), q, dq)
}

/// A controller advanced to the middle of the path by feeding it the planned joint path.
fn mid_path(plan: &Arc<Plan>, controller: Nullspace, truth: &Model) -> (Controller, Measurement) {
    let cfg = ControllerConfig {
        controller,
        settle_max_time: 0.0,
        ..ControllerConfig::default()
    };
    let mut c = Controller::new(plan.clone(), cfg).unwrap();
    let mut m = measure(truth, &plan.q_start(), &Vector7::zeros());
    while c.state().phase != Phase::Path || c.state().s < 0.5 {
        let s = c.state().s;
        let j = plan.joint_path.eval(s);
        m = measure(truth, &j.q, &(j.dq * c.state().s_dot));
        c.step(&m);
    }
    (c, m)
}

fn bench(cr: &mut Criterion) {
    let model = Model::panda().perturbed(1.05, 1.0).unwrap();
    let plan = Arc::new(
        Plan::new(
            model,
            PathDescription::paper_circle(),
            PlanConfig::default(),
        )
        .unwrap(),
    );
    let truth = Model::panda();
    let mut g = cr.benchmark_group("tick");
    for (name, c) in [
        ("c1_pvc", Nullspace::Equilibrium),
        ("c2_pvc", Nullspace::Damping),
        ("c3_pvc", Nullspace::JointPath),
    ] {
        let (ctrl, m) = mid_path(&plan, c, &truth);
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || ctrl.clone(),
                |c| black_box(c.step(black_box(&m))),
                BatchSize::SmallInput,
            )
        });
    }
    // The model terms of the tick alone (FK, Jacobian, J̇q̇, CRBA, n), as Pinocchio's "tick_terms" minus the
    // factorisations.
    let (_, m) = mid_path(&plan, Nullspace::JointPath, &truth);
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

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
