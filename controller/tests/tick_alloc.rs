//! The controller tick allocates nothing (its own test binary: the counting allocator sees every thread).

use nalgebra::Vector3;
use std::sync::Arc;
use tspvc_controller::config::*;
use tspvc_controller::controller::*;
use tspvc_controller::model::*;
use tspvc_controller::paper;
use tspvc_controller::plan::{Plan, PlanConfig};

fn measure(model: &Model, q: &Vector7, dq: &Vector7) -> Measurement {
    Measurement::from_model(model, &mut Data::new(), q, dq)
}

fn state_near(plan: &Plan, s: f64, k: usize) -> (Vector7, Vector7) {
    let j = plan.joint_path.eval(s);
    let wiggle = Vector7::from_fn(|i, _| 0.02 * ((i + 3 * k) as f64 * 1.7).sin());
    let dq = Vector7::from_fn(|i, _| 0.3 * ((i * 5 + k) as f64 * 0.9).cos());
    (j.q + wiggle, dq)
}

mod alloc_count {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::sync::atomic::{AtomicUsize, Ordering};
    pub struct Counting;
    pub static ALLOCS: AtomicUsize = AtomicUsize::new(0);
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, l: Layout) -> *mut u8 {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
            unsafe { System.alloc(l) }
        }
        unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
            unsafe { System.dealloc(p, l) }
        }
    }
}

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

#[test]
fn the_tick_does_not_allocate() {
    let plan = Arc::new(paper::plan(&Model::panda(), PlanConfig::default()).unwrap());
    let truth = Model::panda();
    let _ = Vector3::<f64>::zeros();
    for controller in Nullspace::ALL {
        for policy in [
            InfeasiblePolicy::PreferLower,
            InfeasiblePolicy::PreferUpper,
            InfeasiblePolicy::LeastViolation,
        ] {
            let cfg = ControllerConfig {
                controller,
                infeasible_policy: policy,
                settle_max_time: 0.01,
                ..ControllerConfig::default()
            };
            let mut ctrl = Controller::new(plan.clone(), cfg).unwrap();
            let ms: Vec<Measurement> = (0..200)
                .map(|k| {
                    let (q, dq) = state_near(&plan, k as f64 / 200.0, k);
                    measure(&truth, &q, &dq)
                })
                .collect();
            let before = alloc_count::ALLOCS.load(std::sync::atomic::Ordering::Relaxed);
            let mut sink = 0.0;
            for m in &ms {
                sink += ctrl.step(m).tau[0];
            }
            let after = alloc_count::ALLOCS.load(std::sync::atomic::Ordering::Relaxed);
            assert!(sink.is_finite());
            assert_eq!(
                after - before,
                0,
                "{controller} {policy:?}: the tick allocated"
            );
        }
    }
}
