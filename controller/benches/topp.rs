//! Criterion benchmarks of TOPP-RA on the Panda model (docs/equations.md §6.6): N = 1000 intervals along a
//! straight joint-space line between two configurations inside the joint limits, torque limits
//! ±[87, 87, 87, 87, 12, 12, 12] Nm from the model file plus the joint-speed limits.
//!
//! - `coefficients`: the tabulated a, b, c by 3(N+1) RNEA calls;
//! - `solve_collocation`, `solve_interpolation`: `solve` on the tabulated problem (validation, stage rows,
//!   backward and forward passes).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use tspvc_controller::model::{Model, Vector7};
use tspvc_controller::topp::{solve, torque_coefficients, Scheme, ToppProblem};

const N: usize = 1000;

fn line() -> (Vec<f64>, Vec<Vector7>, Vec<Vector7>, Vec<Vector7>) {
    let qa = Vector7::from([-1.0, -0.6, 0.3, -2.4, -0.5, 1.2, 0.4]);
    let qb = Vector7::from([1.2, 0.7, -0.4, -1.0, 0.8, 2.6, -0.9]);
    let grid = ToppProblem::uniform_grid(N);
    let q = grid.iter().map(|&s| qa + (qb - qa) * s).collect();
    let dq = vec![qb - qa; N + 1];
    let ddq = vec![Vector7::zeros(); N + 1];
    (grid, q, dq, ddq)
}

fn bench(c: &mut Criterion) {
    let m = Model::panda();
    let (grid, q, dq, ddq) = line();
    for qi in &q {
        assert_eq!(m.first_outside_limits(qi), None);
    }
    let mut g = c.benchmark_group("topp");
    g.warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    g.bench_function("coefficients", |b| {
        b.iter(|| torque_coefficients(&m, black_box(&q), black_box(&dq), black_box(&ddq)).unwrap())
    });
    let base = ToppProblem::from_joint_path(&m, grid, &q, &dq, &ddq, true).unwrap();
    for (name, scheme) in [
        ("solve_collocation", Scheme::Collocation),
        ("solve_interpolation", Scheme::Interpolation),
    ] {
        let p = base.clone().with_scheme(scheme);
        let t = solve(&p).unwrap().t_nom();
        eprintln!("topp/{name}: N = {N}, T_nom = {t:.6} s");
        g.bench_function(name, |b| b.iter(|| solve(black_box(&p)).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
