//! The per-tick routines do not allocate: the 1-D interval of docs/equations.md §4.1, the stage LPs, and the profile
//! lookup (binary search and cursor). A counting global allocator sees every allocation of this thread.

use tspvc_controller::testing::{allocations, CountingAllocator};
use tspvc_controller::topp::toy::{CubicPath2, TwoLinkArm};
use tspvc_controller::topp::{interval, project_x, solve, u_range_at, Row, Scheme, ToppProblem};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn per_tick_routines_do_not_allocate() {
    let p = TwoLinkArm::default()
        .problem(
            &CubicPath2::default(),
            ToppProblem::uniform_grid(1000),
            Scheme::Collocation,
        )
        .unwrap();
    let pr = solve(&p).unwrap();
    // The counter works.
    let (n, _) = allocations(|| vec![1.0_f64; 10]);
    assert!(n >= 1);

    let b1 = [1.0, -2.0, 0.5, 1e-15, 3.0, -0.7, 0.2];
    let b2 = [0.1, 0.2, -0.3, 5.0, 1.0, 0.0, -1.0];
    let lo = [-87.0, -87.0, -87.0, -87.0, -12.0, -12.0, -12.0];
    let hi = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
    let rows = [
        Row::new(1.0, 0.5, 3.0),
        Row::new(-1.0, 0.2, 1.0),
        Row::new(0.0, -1.0, 0.0),
        Row::new(0.002, 1.0, 4.0),
        Row::new(-0.002, -1.0, -1.0),
    ];
    let (n, acc) = allocations(|| {
        let mut acc = 0.0;
        let mut c = pr.cursor();
        for k in 0..10_000 {
            let s = k as f64 * 1.1e-4 - 0.05;
            let iv = interval(&b1, &b2, &lo, &hi, 10.0 + s);
            let px = project_x(&rows);
            let ur = u_range_at(&rows, 1.0 + s);
            let (a, b) = c.eval(s);
            acc += iv.hi + px.hi + ur.hi + a + b + pr.sdot_at(s) + pr.sddot_at(s);
        }
        acc + c.eval(f64::NAN).0
    });
    assert!(acc.is_finite());
    assert_eq!(n, 0, "{n} allocations in the per-tick routines");
}
