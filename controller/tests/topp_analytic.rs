//! TOPP-RA on problems with a closed-form answer (docs/equations.md §6.10) and the error reports of `solve`.

use tspvc_controller::topp::toy::double_integrator;
use tspvc_controller::topp::{solve, Scheme, ToppError, ToppProblem};

const SCHEMES: [Scheme; 2] = [Scheme::Collocation, Scheme::Interpolation];

#[test]
fn double_integrator_rest_to_rest_matches_closed_form() {
    let acc = 2.0;
    let t_exact = 2.0 * (1.0_f64 / acc).sqrt();
    for scheme in SCHEMES {
        for n in [10, 11, 100, 101, 1000, 1001] {
            let p = double_integrator(ToppProblem::uniform_grid(n), acc, scheme);
            let pr = solve(&p).unwrap();
            let d = 1.0 / n as f64;
            let t = pr.t_nom();
            // T ≥ the continuous optimum, and within O(Δs) of it; with the peak on a node (even N) it is exact.
            assert!(t >= t_exact * (1.0 - 1e-12), "{scheme:?} N={n}: {t}");
            assert!(
                t - t_exact <= d * t_exact,
                "{scheme:?} N={n}: {t} vs {t_exact}"
            );
            if n % 2 == 0 {
                assert!((t - t_exact).abs() < 1e-12, "{scheme:?} N={n}: {t}");
            }
            for (i, (&s, &x)) in pr.s.iter().zip(&pr.x).enumerate() {
                let want = 2.0 * acc * s.min(1.0 - s);
                assert!(x <= want + 1e-12, "{scheme:?} N={n} i={i}: {x} > {want}");
                assert!(
                    want - x <= 2.0 * acc * d + 1e-12,
                    "{scheme:?} N={n} i={i}: {x} vs {want}"
                );
                if n % 2 == 0 {
                    assert!(
                        (x - want).abs() < 1e-12,
                        "{scheme:?} N={n} i={i}: {x} vs {want}"
                    );
                }
            }
            // Bang-bang: |u| = A except on the middle interval of an odd grid.
            let off = pr.u.iter().filter(|u| (u.abs() - acc).abs() > 1e-9).count();
            assert!(off <= n % 2, "{scheme:?} N={n}: {off} intervals not at ±A");
            // The controllable sets are K_i = [0, 2A(1 − s_i)].
            for (k, &s) in pr.controllable.iter().zip(&pr.s) {
                assert!(k.0 == 0.0 && (k.1 - 2.0 * acc * (1.0 - s)).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn double_integrator_with_given_end_speeds() {
    let (acc, v0, v1) = (2.0, 0.5, 1.0);
    // Accelerate from v0 to v_peak, then decelerate to v1; the switch is at s* = 0.59375 (a node of N = 64·k).
    let vp = ((v0 * v0 + v1 * v1 + 2.0 * acc) / 2.0_f64).sqrt();
    let t_exact = (2.0 * vp - v0 - v1) / acc;
    for scheme in SCHEMES {
        for n in [64, 640] {
            let p =
                double_integrator(ToppProblem::uniform_grid(n), acc, scheme).with_speeds(v0, v1);
            let pr = solve(&p).unwrap();
            assert!(
                (pr.t_nom() - t_exact).abs() < 1e-12,
                "{scheme:?} N={n}: {} vs {t_exact}",
                pr.t_nom()
            );
            for (&s, &x) in pr.s.iter().zip(&pr.x) {
                let want = (v0 * v0 + 2.0 * acc * s).min(v1 * v1 + 2.0 * acc * (1.0 - s));
                assert!((x - want).abs() < 1e-12, "s={s}: {x} vs {want}");
            }
            assert_eq!(pr.x[0], v0 * v0);
            assert_eq!(pr.x[n], v1 * v1);
        }
    }
    // A start speed from which the end speed cannot be reached: v0² > v1² + 2A.
    let p = double_integrator(ToppProblem::uniform_grid(100), acc, Scheme::Collocation)
        .with_speeds(2.5, 0.5);
    match solve(&p) {
        Err(ToppError::StartNotControllable { sdot, lo, hi }) => {
            assert_eq!(sdot, 2.5);
            assert!(
                lo == 0.0 && (hi - (0.25 + 2.0 * acc).sqrt()).abs() < 1e-12,
                "[{lo}, {hi}]"
            );
        }
        other => panic!("expected StartNotControllable, got {other:?}"),
    }
    let e = solve(&p).unwrap_err().to_string();
    assert!(e.contains("start speed") && e.contains("2.5"), "{e}");
}

#[test]
fn double_integrator_with_speed_limit_is_a_trapezoid() {
    let (acc, v) = (2.0, 1.0);
    let t_exact = 1.0 / v + v / acc;
    for scheme in SCHEMES {
        let mut p = double_integrator(ToppProblem::uniform_grid(100), acc, scheme);
        for st in &mut p.stages {
            st.x_max = v * v;
        }
        let pr = solve(&p).unwrap();
        assert!(
            (pr.t_nom() - t_exact).abs() < 1e-12,
            "{scheme:?}: {}",
            pr.t_nom()
        );
        assert!(pr.x.iter().all(|&x| x <= v * v));
        for (&s, &x) in pr.s.iter().zip(&pr.x) {
            let want = (2.0 * acc * s.min(1.0 - s)).min(v * v);
            assert!((x - want).abs() < 1e-12);
        }
        // The end speed cannot exceed the limit at s_N.
        let p = p.with_speeds(0.0, 1.5);
        match solve(&p) {
            Err(ToppError::EndSpeedTooHigh { sdot, max }) => assert!(sdot == 1.5 && max == 1.0),
            other => panic!("expected EndSpeedTooHigh, got {other:?}"),
        }
    }
}

#[test]
fn a_u_independent_infeasible_row_names_its_grid_point() {
    for scheme in SCHEMES {
        let mut p = double_integrator(ToppProblem::uniform_grid(1000), 2.0, scheme);
        // 0·u + 0·x + 1 ∈ [−0.5, 0.5] cannot hold at point 412.
        p.stages[412].push(0.0, 0.0, 1.0, -0.5, 0.5);
        let e = solve(&p).unwrap_err();
        // With interpolation the rows of point 412 also act on interval 411, but the backward pass meets
        // interval 412 first.
        assert_eq!(
            e,
            ToppError::Infeasible {
                s: p.grid[412],
                index: 412
            },
            "{scheme:?}"
        );
        assert_eq!(
            e.to_string(),
            "path is not traversable: the controllable set is empty at s = 0.4120 (grid point 412)"
        );
    }
}

#[test]
fn a_speed_floor_above_the_reachable_speed_is_not_traversable() {
    // x ≥ 3 on [0.5, 0.6] while |s̈| ≤ 1 allows x ≤ 2·0.5 = 1 at s = 0.5 from rest: K_0 excludes 0, and since
    // the end must be reached at rest the backward pass already fails where x ≥ 3 cannot decelerate to 0.
    let mut p = double_integrator(ToppProblem::uniform_grid(100), 1.0, Scheme::Collocation);
    for i in 50..=60 {
        p.stages[i].push(0.0, 1.0, 0.0, 3.0, f64::INFINITY);
    }
    // From x ≥ 3 at s = 0.6, stopping needs a length 3/2 > 0.4: the first empty set is at point 60.
    assert_eq!(
        solve(&p).unwrap_err(),
        ToppError::Infeasible { s: 0.6, index: 60 }
    );
    // With a free end speed large enough, the floor is reachable only from a fast start.
    let q = p.clone().with_speeds(0.0, 2.0);
    match solve(&q) {
        Err(ToppError::StartNotControllable { sdot, lo, .. }) => {
            // From s = 0 one must have x_0 + 2·0.5 ≥ 3, i.e. ṡ_0 ≥ √2.
            assert!(sdot == 0.0 && (lo - 2f64.sqrt()).abs() < 1e-9, "lo = {lo}");
        }
        other => panic!("expected StartNotControllable, got {other:?}"),
    }
    let ok = solve(&q.with_speeds(1.5, 2.0)).unwrap();
    assert!(ok.x[50..=60].iter().all(|&x| x >= 3.0 - 1e-12));
}

#[test]
fn bad_problems_are_rejected_with_what_and_where() {
    let good = || double_integrator(ToppProblem::uniform_grid(10), 1.0, Scheme::Collocation);
    let check = |p: ToppProblem, want: &str| {
        let e = solve(&p).unwrap_err();
        let m = e.to_string();
        assert!(m.contains(want), "{m:?} does not contain {want:?}");
        e
    };
    let e = check(
        double_integrator(vec![0.0], 1.0, Scheme::Collocation),
        "at least 2 points",
    );
    assert_eq!(e, ToppError::GridTooShort { len: 1 });
    let mut p = good();
    p.grid[4] = p.grid[3];
    let e = check(p, "not strictly increasing at point 4");
    assert!(matches!(e, ToppError::GridNotIncreasing { index: 4, .. }));
    let mut p = good();
    p.grid[7] = f64::NAN;
    assert!(matches!(
        check(p, "point 7"),
        ToppError::GridNotFinite { index: 7, .. }
    ));
    let mut p = good();
    p.stages[3].b[0] = f64::NAN;
    let e = check(
        p,
        "grid point 3 (s = 0.3), row 0: coefficient b is not finite",
    );
    assert!(matches!(
        e,
        ToppError::NotFinite {
            index: 3,
            row: 0,
            what: "b",
            ..
        }
    ));
    let mut p = good();
    p.stages[5].c[0] = f64::INFINITY;
    assert!(matches!(
        check(p, "coefficient c"),
        ToppError::NotFinite { index: 5, .. }
    ));
    let mut p = good();
    p.stages[2].lo[0] = 2.0;
    assert!(matches!(
        check(p, "grid point 2"),
        ToppError::BadBound { index: 2, .. }
    ));
    let mut p = good();
    p.stages[6].a.push(1.0);
    assert!(matches!(
        check(p, "grid point 6"),
        ToppError::RowLengths { index: 6, .. }
    ));
    let mut p = good();
    p.stages.pop();
    assert!(matches!(
        check(p, "10 stages for 11 grid points"),
        ToppError::StageCount { .. }
    ));
    let mut p = good();
    p.stages[1].x_max = -1.0;
    assert!(matches!(
        check(p, "x_max"),
        ToppError::BadXMax { index: 1, .. }
    ));
    check(good().with_speeds(f64::NAN, 0.0), "start speed");
    check(good().with_speeds(0.0, -1.0), "end speed");
    // Dimension checks of the constructors.
    let e = ToppProblem::torque(
        vec![0.0, 1.0],
        &[[1.0]],
        &[[0.0], [0.0]],
        &[[0.0], [0.0]],
        &[-1.0],
        &[1.0],
    );
    assert_eq!(
        e.unwrap_err(),
        ToppError::Dimension {
            what: "a (grid points)",
            expected: 2,
            got: 1
        }
    );
    let e = ToppProblem::torque(
        vec![0.0, 1.0],
        &[[1.0], [1.0]],
        &[[0.0], [0.0]],
        &[[0.0], [0.0]],
        &[-1.0, -1.0],
        &[1.0, 1.0],
    );
    assert!(matches!(
        e.unwrap_err(),
        ToppError::Dimension {
            what: "a (rows)",
            ..
        }
    ));
}

#[test]
fn a_problem_without_an_upper_bound_on_u_is_reported_unbounded() {
    // No rows at all: nothing bounds the speed.
    let p = ToppProblem::new(ToppProblem::uniform_grid(10));
    assert!(matches!(
        solve(&p),
        Err(ToppError::Unbounded { index: 0, .. })
    ));
    // Only s̈ ≥ −1: the end at rest bounds the speed, K_i = [0, 2(1 − s_i)], and the discrete optimum jumps
    // to the boundary of K_1 in one interval.
    let mut p = ToppProblem::new(ToppProblem::uniform_grid(10));
    for st in &mut p.stages {
        st.push(1.0, 0.0, 0.0, -1.0, f64::INFINITY);
    }
    let pr = solve(&p).unwrap();
    for (i, &x) in pr.x.iter().enumerate().skip(1) {
        assert!((x - 2.0 * (1.0 - pr.s[i])).abs() < 1e-12);
    }
}
