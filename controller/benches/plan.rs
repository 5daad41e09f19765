//! Criterion benchmarks of offline planning on the paper's circle (docs/equations.md §6.11): the Panda model with all
//! lengths × 1.05, `paper::circle()`, `PlanConfig::default()` (201 IK samples, N = 1000,
//! collocation, torque limits only, rest to rest).
//!
//! - `circle_ik_topp`: the whole `Plan::new` (IK, the not-a-knot joint spline, the torque coefficients and
//!   TOPP-RA);
//! - `circle_topp_setup_solve`: on the already-computed joint path sampled on the grid, the coefficients
//!   (`ToppProblem::from_joint_path`, 3(N+1) RNEA calls) and `topp::solve`; toppra's "setup +
//!   compute_parameterization" does the same work (`bench/toppra_bench.py`);
//! - `circle_topp_solve`: `topp::solve` on the tabulated problem only.
//!
//! `bench/plan_compare.sh` runs this next to `bench/toppra_bench.py` and prints the comparison.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use tspvc_controller::model::{Model, Vector7};
use tspvc_controller::paper;
use tspvc_controller::plan::{Plan, PlanConfig};
use tspvc_controller::topp::{self, ToppProblem};

fn controller_model() -> Model {
    Model::panda()
        .perturbed(1.05, 1.0)
        .expect("the paper's controller model (lengths × 1.05) is valid")
}

fn bench(c: &mut Criterion) {
    let cfg = PlanConfig::default();
    let plan = Plan::new(controller_model(), paper::circle(), cfg.clone())
        .expect("the paper's circle plans");
    let n = cfg.grid_intervals;
    eprintln!(
        "plan: N = {n}, {} IK samples, {:?}, T_nom = {:.6} s",
        cfg.ik.samples,
        cfg.scheme,
        plan.t_nom()
    );

    // The joint path on the TOPP grid, as `Plan::new` samples it.
    let grid = ToppProblem::uniform_grid(n);
    let pts: Vec<_> = grid.iter().map(|&s| plan.joint_path.eval(s)).collect();
    let q: Vec<Vector7> = pts.iter().map(|p| p.q).collect();
    let dq: Vec<Vector7> = pts.iter().map(|p| p.dq).collect();
    let ddq: Vec<Vector7> = pts.iter().map(|p| p.ddq).collect();
    let setup = |grid: Vec<f64>| {
        ToppProblem::from_joint_path(&plan.model, grid, &q, &dq, &ddq, cfg.velocity_limits)
            .expect("coefficients")
            .with_scheme(cfg.scheme)
            .with_speeds(cfg.sdot_start, cfg.sdot_end)
    };
    let problem = setup(grid.clone());
    assert_eq!(
        problem, plan.problem,
        "the benchmark's problem is the plan's problem"
    );
    let t = topp::solve(&problem).expect("solve").t_nom();
    assert!(
        (t - plan.t_nom()).abs() <= 1e-12 * plan.t_nom(),
        "T_nom {t} vs the plan's {}",
        plan.t_nom()
    );

    let mut g = c.benchmark_group("plan");
    g.warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(3));
    g.bench_function("circle_ik_topp", |b| {
        b.iter(|| {
            Plan::new(
                controller_model(),
                black_box(paper::circle()),
                black_box(cfg.clone()),
            )
            .unwrap()
        })
    });
    g.bench_function("circle_topp_setup_solve", |b| {
        b.iter(|| {
            let p = setup(black_box(grid.clone()));
            topp::solve(&p).unwrap()
        })
    });
    g.bench_function("circle_topp_solve", |b| {
        b.iter(|| topp::solve(black_box(&problem)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
