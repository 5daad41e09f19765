//! Criterion: one 1 ms plant step (RK4, four forward-dynamics evaluations) and one measurement.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use tspvc_controller::model::{Model, Vector7};
use tspvc_plant_sim::plant::{Plant, PlantConfig};

fn bench(c: &mut Criterion) {
    let nominal = Model::panda();
    let q0 = Vector7::from_column_slice(&[0.2, 0.1, -0.5, -1.9, 0.8, 1.7, -0.5]);
    let mut plant = Plant::new(&nominal, PlantConfig::default(), q0).unwrap();
    let mut g = c.benchmark_group("plant");
    g.warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    let tau = Vector7::from_column_slice(&[1.0, -25.0, 0.5, 20.0, 0.2, 1.5, 0.0]);
    g.bench_function("step", |b| {
        b.iter(|| {
            plant.reset(q0, Vector7::zeros());
            plant.step(black_box(&tau)).unwrap();
        })
    });
    g.bench_function("measure", |b| b.iter(|| black_box(plant.measure())));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
