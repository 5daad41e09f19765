//! The PVC look-ahead (`tspvc_controller::lookahead`): the table lookup, the specialised projection against the
//! general one of the TOPP solver, and a closed loop that meets a dip of the maximum-velocity curve.

use tspvc_controller::lookahead::{sddot_cap, LookaheadInput, TorqueRows, TorqueTable};
use tspvc_controller::model::NJ;
use tspvc_controller::topp::{interval, project_x, Row, ToppProblem};

/// A table from coefficient functions f(s) → (a, b, c) per joint on `grid`.
fn table(grid: Vec<f64>, f: impl Fn(f64) -> ([f64; NJ], [f64; NJ], [f64; NJ])) -> TorqueTable {
    let (mut a, mut b, mut c) = (vec![], vec![], vec![]);
    for &s in &grid {
        let (ai, bi, ci) = f(s);
        a.push(ai.to_vec());
        b.push(bi.to_vec());
        c.push(ci.to_vec());
    }
    let p = ToppProblem::torque(grid, &a, &b, &c, &[-1.0; NJ], &[1.0; NJ]).unwrap();
    TorqueTable::from_problem(&p).unwrap()
}

#[test]
fn the_table_interpolates_linearly_and_clamps_on_uniform_and_other_grids() {
    let lin = |s: f64| {
        (
            std::array::from_fn(|k| k as f64 + s * (k + 1) as f64),
            std::array::from_fn(|k| 2.0 - s * k as f64),
            std::array::from_fn(|k| -(k as f64) * s),
        )
    };
    let uniform = ToppProblem::uniform_grid(10);
    let other = vec![0.0, 0.1, 0.3, 0.6, 1.0];
    for grid in [uniform, other] {
        let t = table(grid, lin);
        // Up, down, far jumps and outside the grid.
        for &s in &[0.05, 0.07, 0.31, 0.99, 0.2, 0.0, 1.0, 0.55, -0.5, 1.5] {
            let v = t.at(s);
            let sc = s.clamp(0.0, 1.0);
            let (a, b, c) = lin(sc);
            for k in 0..NJ {
                assert!((v[k] - a[k]).abs() < 1e-12, "a_{k}({s})");
                assert!((v[NJ + k] - b[k]).abs() < 1e-12, "b_{k}({s})");
                assert!((v[2 * NJ + k] - c[k]).abs() < 1e-12, "c_{k}({s})");
            }
        }
    }
}

/// Coefficients with every joint's s̈ bounds within reach, so that the look-ahead keeps all seven.
fn busy(s: f64) -> ([f64; NJ], [f64; NJ], [f64; NJ]) {
    (
        std::array::from_fn(|k| {
            (1.0 + 0.1 * k as f64 + 0.2 * s) * if k % 3 == 1 { -1.0 } else { 1.0 }
        }),
        std::array::from_fn(|k| 0.5 - 0.1 * k as f64 + 0.3 * s),
        std::array::from_fn(|k| 5.0 * (k as f64 + 3.0 * s).sin()),
    )
}

const TAU_MAX: [f64; NJ] = [20.0, 21.0, 22.0, 23.0, 24.0, 25.0, 26.0];

#[test]
fn the_cap_equals_the_general_fourier_motzkin_projection_of_the_predicted_stages() {
    let t = table(ToppProblem::uniform_grid(400), busy);
    let tau_min = TAU_MAX.map(|v| -v);
    let (dt, horizon, u_scale) = (1e-3, 10, 50.0);
    let mut checked = 0;
    for case in 0..40 {
        let s = 0.02 * case as f64 + 0.003;
        let sd = 1.0 + 0.07 * case as f64;
        let x0 = sd * sd;
        // The closed loop's map: the table's at (s, ṡ) plus a discrepancy.
        let here = t.at(s);
        let d1: [f64; NJ] = std::array::from_fn(|k| 0.05 * ((case * 7 + k) as f64).sin());
        let d2: [f64; NJ] = std::array::from_fn(|k| 2.0 * ((case * 3 + 2 * k) as f64).cos());
        let beta1: [f64; NJ] = std::array::from_fn(|k| here[k] + d1[k]);
        let beta2: [f64; NJ] =
            std::array::from_fn(|k| here[NJ + k] * x0 + here[2 * NJ + k] + d2[k]);
        let iv = interval(&beta1, &beta2, &tau_min, &TAU_MAX, u_scale);
        if iv.lo > iv.hi {
            continue;
        }
        let rows = TorqueRows::new(&beta1, &beta2, &tau_min, &TAU_MAX);
        let inp = LookaheadInput {
            horizon,
            ..LookaheadInput::new(&t, (s, sd, dt), rows, (iv.lo, iv.hi), u_scale)
        };
        let cap = sddot_cap(&inp);
        // The reference: at s + Δ, s + 2Δ, …, s + HΔ (Δ = ṡΔt) the next set x + 2Δu ≤ K and x ≥ 0, with the
        // joint rows α u + β x ≤ h of every joint; at every other point, counted from the farthest, the
        // joint rows enter only through their pairs with the next set (the MVC is sampled every two ticks,
        // braking every tick). Projected by the TOPP solver's general routine, the joint-only pairs dropped
        // by giving those points the braking rows alone: u ≥ l_i(x) paired with the next set.
        let delta = sd * dt;
        let mut k_next = f64::INFINITY;
        let mut any = false;
        for m in (0..horizon).rev() {
            let sk = s + (m + 1) as f64 * delta;
            if sk > 1.0 {
                continue;
            }
            let mvc = (horizon - 1 - m) % 2 == 0;
            let c = t.at(sk);
            let mut rows = vec![Row::new(0.0, -1.0, 0.0)];
            if k_next.is_finite() {
                rows.push(Row::new(2.0 * delta, 1.0, k_next));
            }
            for k in 0..NJ {
                let (al, be, off) = (c[k] + d1[k], c[NJ + k], c[2 * NJ + k] + d2[k]);
                let up = Row::new(al, be, TAU_MAX[k] - off);
                let down = Row::new(-al, -be, off - tau_min[k]);
                if mvc {
                    rows.push(up);
                    rows.push(down);
                } else {
                    // The lower bound of u only: the row with α < 0.
                    rows.push(if al > 0.0 { down } else { up });
                }
            }
            let x = project_x(&rows);
            k_next = if x.is_empty() {
                f64::INFINITY
            } else {
                any = true;
                x.hi
            };
        }
        let expect = (any && k_next.is_finite()).then(|| (k_next.max(0.0).sqrt() - sd) / dt);
        match (cap, expect) {
            (Some(a), Some(b)) => {
                assert!(
                    (a - b).abs() <= 1e-7 * b.abs().max(1.0),
                    "case {case}: cap {a} vs reference {b}"
                );
                checked += 1;
            }
            (a, b) => assert_eq!(a.is_some(), b.is_some(), "case {case}: {a:?} vs {b:?}"),
        }
    }
    assert!(checked >= 20, "only {checked} cases had a cap");
}

/// A double integrator (joint 1: τ = s̈, |τ| ≤ 100) with a second joint, `|0.01 s̈ + ṡ² + c(s)| ≤ 4`, that
/// makes the maximum-velocity curve dip from ṡ² = 5 to 2.1 around s = 0.5, more steeply than braking at
/// s̈ = −100 can follow. The other joints cannot bind.
fn dip(s: f64) -> ([f64; NJ], [f64; NJ], [f64; NJ]) {
    let bump = (-((s - 0.5) / 0.01).powi(2)).exp();
    let mut a = [1.0; NJ];
    let mut b = [0.0; NJ];
    let mut c = [0.0; NJ];
    a[1] = 0.01;
    b[1] = 1.0;
    // With s̈ ≥ −100, τ_2 ≤ 4 gives ṡ² ≤ 4 − c(s) + 1.
    c[1] = 2.9 * bump;
    (a, b, c)
}

/// Runs the toy at full acceleration demand from (s, ṡ) = (0.3, 1.8); returns the number of ticks whose
/// bounds crossed, and the lowest ṡ on the way.
fn dip_run(horizon: usize) -> (usize, f64) {
    let t = table(ToppProblem::uniform_grid(1000), dip);
    let tau_max = [100.0, 4.0, 1e4, 1e4, 1e4, 1e4, 1e4];
    let tau_min = [-100.0, -4.0, -1e4, -1e4, -1e4, -1e4, -1e4];
    let dt = 1e-3;
    let (mut s, mut sd) = (0.3, 1.8);
    let (mut crossed, mut lowest) = (0, f64::INFINITY);
    while s < 0.7 {
        let c = t.at(s);
        let beta1: [f64; NJ] = std::array::from_fn(|k| c[k]);
        let beta2: [f64; NJ] = std::array::from_fn(|k| c[NJ + k] * sd * sd + c[2 * NJ + k]);
        let iv = interval(&beta1, &beta2, &tau_min, &tau_max, 100.0);
        let u = if iv.lo > iv.hi {
            crossed += 1;
            iv.lo
        } else {
            let rows = TorqueRows::new(&beta1, &beta2, &tau_min, &tau_max);
            let inp = LookaheadInput {
                horizon,
                ..LookaheadInput::new(&t, (s, sd, dt), rows, (iv.lo, iv.hi), 100.0)
            };
            let hi = match sddot_cap(&inp) {
                Some(cap) if horizon > 0 => iv.hi.min(cap).max(iv.lo),
                _ => iv.hi,
            };
            // The reference asks for more than the limits allow: u = s̈_max.
            hi
        };
        s += sd * dt + 0.5 * u * dt * dt;
        sd = (sd + u * dt).max(0.0);
        lowest = lowest.min(sd);
    }
    (crossed, lowest)
}

#[test]
fn the_look_ahead_brakes_before_a_dip_of_the_mvc_that_the_bounds_alone_run_into() {
    // Bounds of the current tick only: the state rides s̈_max into the dip and the bounds cross.
    let (crossed, lowest_without) = dip_run(0);
    assert!(crossed > 0, "the toy has no dip to run into");
    // With the look-ahead every tick stays feasible, and it does not brake below the speed the bounds
    // themselves lead to at the bottom of the dip.
    for horizon in [6, 10, 20] {
        let (crossed, lowest) = dip_run(horizon);
        assert_eq!(crossed, 0, "horizon {horizon}: {crossed} infeasible ticks");
        assert!(
            lowest > lowest_without - 0.02,
            "horizon {horizon}: braked down to ṡ = {lowest} (without look-ahead {lowest_without})"
        );
    }
}
