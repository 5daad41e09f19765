//! The cost of the FMU layer: one controller tick in process (`Controller::step`) beside one tick of the
//! controller FMU called from Rust through its C ABI (`fmi2SetReal` of the 27 measurement inputs,
//! `fmi2DoStep`, `fmi2GetReal` of the 7 torques), on the same measurements: those of the study's C3 + PVC
//! run of scenario 1, replayed in order (settling, path and the tail after s = 1). At the end of the
//! sequence the controller goes back to its state after initialisation (a clone in process, `fmi2SetFMUstate`
//! for the FMU), outside the timed region.
//!
//! `cargo bench -p tspvc-tests --bench fmu_tick` (needs `scripts/build-fmus.sh`); `tests/bench_fmu.sh`
//! runs it with the fmpy co-simulation and prints the ratios.

#![deny(unsafe_op_in_unsafe_fn, clippy::undocumented_unsafe_blocks)]

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::time::{Duration, Instant};
use tspvc_controller::controller::{Controller, Measurement};
use tspvc_controller::model::{Vector7, NJ};
use tspvc_plant_sim::plant::Plant;
use tspvc_tests::host::{Fmu, OK};
use tspvc_tests::paths::{fmu, CONTROLLER};
use tspvc_tests::reference::{
    init_controller, measurement_values, measurement_vrs, Scenario, MEASUREMENT_LEN,
};

/// The measurements of the closed-loop run, tick by tick.
fn measurements(sc: &Scenario) -> Vec<Measurement> {
    let ticks = sc.run().records.len();
    let mut c = Controller::new(sc.plan.clone(), sc.ctrl.clone()).unwrap();
    let mut p = Plant::new(&sc.nominal, sc.plant.clone(), sc.plan.q_start()).unwrap();
    (0..ticks)
        .map(|_| {
            let m = p.measure();
            let cmd = c.step(&m);
            p.step(&cmd.tau).unwrap();
            m
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let sc = Scenario::study_c3_pvc_s1();
    let ms = measurements(&sc);
    let ys: Vec<[f64; MEASUREMENT_LEN]> = ms.iter().map(measurement_values).collect();
    let n = ms.len();
    let mut g = c.benchmark_group("fmu_tick");
    g.sample_size(30).measurement_time(Duration::from_secs(6));

    let pristine = Controller::new(sc.plan.clone(), sc.ctrl.clone()).unwrap();
    g.bench_function("in_process", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut left = iters as usize;
            while left > 0 {
                let mut ctrl = pristine.clone();
                let k = left.min(n);
                let t0 = Instant::now();
                for m in &ms[..k] {
                    black_box(ctrl.step(black_box(m)).tau);
                }
                total += t0.elapsed();
                left -= k;
            }
            total
        })
    });

    let f = Fmu::load(&fmu(CONTROLLER)).expect("the controller FMU loads");
    let inst = init_controller(&f, "bench");
    let mut start = std::ptr::null_mut();
    assert_eq!(inst.get_fmu_state(&mut start), OK);
    let (u, tau_vr) = (measurement_vrs(&f), f.vrs("tau", NJ));
    let (api, comp) = (*f.api(), inst.component());
    let h = sc.ctrl.dt;
    g.bench_function("fmu_c_abi", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut left = iters as usize;
            let mut tau = [0.0; NJ];
            while left > 0 {
                // SAFETY: the state this instance's FMU returned above, freed only at the end.
                assert_eq!(unsafe { inst.set_fmu_state(start) }, OK);
                let k = left.min(n);
                let mut t = 0.0;
                let t0 = Instant::now();
                for y in &ys[..k] {
                    // SAFETY: a live instance and arrays of the sizes passed.
                    unsafe {
                        let s1 = (api.fmi2SetReal)(comp, u.as_ptr(), u.len(), y.as_ptr());
                        let s2 = (api.fmi2DoStep)(comp, t, h, 1);
                        let s3 = (api.fmi2GetReal)(comp, tau_vr.as_ptr(), NJ, tau.as_mut_ptr());
                        black_box((s1, s2, s3, &tau));
                    }
                    t += h;
                }
                total += t0.elapsed();
                left -= k;
            }
            total
        })
    });
    // The breakdown of the FMU tick: the two data transfers alone.
    g.bench_function("fmu_set_27_inputs", |b| {
        let y = ys[n / 2];
        // SAFETY: a live instance and arrays of the sizes passed.
        b.iter(|| unsafe { black_box((api.fmi2SetReal)(comp, u.as_ptr(), u.len(), y.as_ptr())) })
    });
    g.bench_function("fmu_get_7_torques", |b| {
        let mut tau = [0.0; NJ];
        // SAFETY: a live instance and arrays of the sizes passed.
        b.iter(|| unsafe {
            black_box((api.fmi2GetReal)(
                comp,
                tau_vr.as_ptr(),
                NJ,
                tau.as_mut_ptr(),
            ))
        })
    });
    g.finish();
    // The FMU ran the same ticks as the library: check the last torque of one full replay.
    // SAFETY: the state this instance's FMU returned above, not freed yet.
    assert_eq!(unsafe { inst.set_fmu_state(start) }, OK);
    let mut ctrl = pristine.clone();
    let mut t = 0.0;
    let mut d = 0.0f64;
    for (m, y) in ms.iter().zip(&ys) {
        let want = ctrl.step(m).tau;
        assert_eq!(inst.set_real(&u, y), OK);
        assert_eq!(inst.do_step(t, h), OK);
        let (_, got) = inst.get_real(&tau_vr);
        d = d.max((Vector7::from_column_slice(&got) - want).abs().max());
        t += h;
    }
    assert!(
        d < 1e-9,
        "the FMU's torques differ from the library's by {d:e}"
    );
    // SAFETY: the same state, freed once.
    assert_eq!(unsafe { inst.free_fmu_state(&mut start) }, OK);
}

criterion_group!(benches, bench);
criterion_main!(benches);
