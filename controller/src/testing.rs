//! Support for tests and benchmarks of control loops (the project's, and a user's who checks their own):
//! a global allocator that counts the allocations of the current thread, a small deterministic random
//! generator, and states near a planned path.
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: tspvc_controller::testing::CountingAllocator = tspvc_controller::testing::CountingAllocator;
//! let (n, cmd) = tspvc_controller::testing::allocations(|| controller.step(&m));
//! assert_eq!(n, 0);
//! ```

use crate::controller::Measurement;
use crate::model::{Data, Model, Vector7};
use crate::plan::Plan;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting each allocation and reallocation of the thread that makes it.
pub struct CountingAllocator;

// SAFETY: every method forwards to the system allocator with the caller's arguments unchanged; the count
// is a thread-local cell (`try_with`: no count while the thread's locals are being destroyed).
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's layout contract is passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System` with `layout` (every allocation here is the system's).
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: as for `dealloc`, and the caller's size contract is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns how many allocations this thread made in it (with [`CountingAllocator`] as the
/// global allocator; 0 otherwise).
pub fn allocations<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let count = || ALLOCATIONS.try_with(|c| c.get()).unwrap_or(0);
    let before = count();
    let r = f();
    (count() - before, r)
}

/// A small deterministic random generator (xorshift64*), for reproducible test inputs.
#[derive(Clone, Debug)]
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform in 0..n.
    pub fn int(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n.saturating_sub(1))
    }

    /// A magnitude in [0.1, 1) with a random sign.
    pub fn signed(&mut self) -> f64 {
        let v = self.range(0.1, 1.0);
        if self.uniform() < 0.5 {
            -v
        } else {
            v
        }
    }

    /// A configuration uniform inside the model's joint limits.
    pub fn q(&mut self, m: &Model) -> Vector7 {
        Vector7::from_fn(|i, _| self.range(m.limits.q_min[i], m.limits.q_max[i]))
    }

    /// A joint vector uniform in [−scale, scale).
    pub fn v(&mut self, scale: f64) -> Vector7 {
        Vector7::from_fn(|_, _| self.range(-scale, scale))
    }
}

/// The measurement a robot described by `model` reports at (q, q̇).
pub fn measure(model: &Model, q: &Vector7, dq: &Vector7) -> Measurement {
    Measurement::from_model(model, &mut Data::new(), q, dq)
}

/// A state near the planned joint path at s, perturbed deterministically by `k` (up to 0.02 rad, 0.3 rad/s).
pub fn state_near(plan: &Plan, s: f64, k: usize) -> (Vector7, Vector7) {
    let j = plan.joint_path.eval(s);
    let wiggle = Vector7::from_fn(|i, _| 0.02 * ((i + 3 * k) as f64 * 1.7).sin());
    let dq = Vector7::from_fn(|i, _| 0.3 * ((i * 5 + k) as f64 * 0.9).cos());
    (j.q + wiggle, dq)
}
