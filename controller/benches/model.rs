//! Criterion benchmarks of the model algorithms on the five states of the golden file.
//! `bench/compare.py` runs this group beside Pinocchio's C++ functions on the same states.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use tspvc_controller::model::*;

fn states() -> Vec<(Vector7, Vector7, Vector7)> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/panda_golden.json"
    );
    let g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let v = |x: &serde_json::Value| {
        Vector7::from_iterator(x.as_array().unwrap().iter().map(|e| e.as_f64().unwrap()))
    };
    g["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| (v(&c["q"]), v(&c["qd"]), v(&c["qdd"])))
        .collect()
}

fn bench(c: &mut Criterion) {
    let m = Model::panda();
    let mut d = Data::new();
    let s = states();
    let mut g = c.benchmark_group("model");
    g.warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    macro_rules! cycle {
        ($name:literal, |$q:ident, $qd:ident, $qdd:ident| $body:expr) => {{
            let mut k = 0usize;
            g.bench_function($name, |b| {
                b.iter(|| {
                    let ($q, $qd, $qdd) = &s[k % s.len()];
                    k += 1;
                    black_box($body)
                })
            });
        }};
    }
    cycle!("fk", |q, _qd, _qdd| forward_kinematics(
        &m,
        &mut d,
        black_box(q)
    ));
    cycle!("jacobian", |q, _qd, _qdd| tcp_jacobian(
        &m,
        &mut d,
        black_box(q)
    ));
    cycle!("jdot_qdot", |q, qd, _qdd| tcp_jdot_qdot(
        &m,
        &mut d,
        black_box(q),
        black_box(qd)
    ));
    cycle!("rnea", |q, qd, qdd| rnea(
        &m,
        &mut d,
        black_box(q),
        black_box(qd),
        black_box(qdd)
    ));
    cycle!("nonlinear", |q, qd, _qdd| nonlinear_effects(
        &m,
        &mut d,
        black_box(q),
        black_box(qd)
    ));
    cycle!("gravity", |q, _qd, _qdd| gravity(&m, &mut d, black_box(q)));
    cycle!("crba", |q, _qd, _qdd| crba(&m, &mut d, black_box(q)));
    cycle!("forward_dynamics", |q, qd, qdd| forward_dynamics(
        &m,
        &mut d,
        black_box(q),
        black_box(qd),
        black_box(qdd)
    ));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
