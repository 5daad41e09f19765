//! TOPP-RA on the closed-form two-link arm along a cubic joint path (docs/equations.md §6.10): torques
//! recomputed by inverse dynamics stay within the limits at the constraint points, the profile is bang-bang,
//! T converges as N grows, reversal symmetry, infeasibility where the limits drop, velocity and acceleration
//! limits; and the JSON dumps for the toppra cross-check.

use tspvc_controller::topp::toy::{double_integrator, CubicPath2, TwoLinkArm};
use tspvc_controller::topp::{dump, solve, Profile, Scheme, ToppError, ToppProblem};

const SCHEMES: [Scheme; 2] = [Scheme::Collocation, Scheme::Interpolation];

fn setup(n: usize, scheme: Scheme) -> (TwoLinkArm, CubicPath2, ToppProblem) {
    let arm = TwoLinkArm::default();
    let path = CubicPath2::default();
    let p = arm
        .problem(&path, ToppProblem::uniform_grid(n), scheme)
        .unwrap();
    (arm, path, p)
}

/// Every (scheme, N) of `ns` with its problem and the solved profile.
fn solved(ns: &[usize]) -> Vec<(Scheme, usize, TwoLinkArm, CubicPath2, ToppProblem, Profile)> {
    let mut out = Vec::new();
    for scheme in SCHEMES {
        for &n in ns {
            let (arm, path, p) = setup(n, scheme);
            let pr = solve(&p).unwrap();
            out.push((scheme, n, arm, path, p, pr));
        }
    }
    out
}

/// (q, q̇, q̈) of the path at s with ṡ² = x and s̈ = u.
fn joint_state(path: &CubicPath2, s: f64, u: f64, x: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let (q, dq, ddq) = path.eval(s);
    let v = x.max(0.0).sqrt();
    (
        q,
        [dq[0] * v, dq[1] * v],
        [dq[0] * u + ddq[0] * x, dq[1] * u + ddq[1] * x],
    )
}

/// The torque by inverse dynamics at s with (u, x).
fn torque(arm: &TwoLinkArm, path: &CubicPath2, s: f64, u: f64, x: f64) -> [f64; 2] {
    let (q, qd, qdd) = joint_state(path, s, u, x);
    arm.inverse_dynamics(q, qd, qdd)
}

/// The constraint points of interval i: (s, u, x) at s_i and, with interpolation, at s_{i+1}.
fn constraint_points(pr: &Profile, scheme: Scheme, i: usize) -> Vec<(usize, f64, f64)> {
    let mut v = vec![(i, pr.u[i], pr.x[i])];
    if scheme == Scheme::Interpolation {
        v.push((i + 1, pr.u[i], pr.x[i + 1]));
    }
    v
}

#[test]
fn closed_form_dynamics_is_consistent_and_gives_the_coefficients() {
    let arm = TwoLinkArm::default();
    let path = CubicPath2::default();
    // Lagrange: τ = d/dt(B q̇) − ½ ∂(q̇ᵀ B q̇)/∂q + ∂V/∂q, by central differences along q(t) = q + q̇t + ½q̈t².
    let energy_v = |q: [f64; 2]| {
        arm.g * ((arm.m1 + arm.m2) * arm.l1 * q[0].sin() + arm.m2 * arm.l2 * (q[0] + q[1]).sin())
    };
    let quad = |q: [f64; 2], v: [f64; 2]| {
        let b = arm.mass_matrix(q);
        v[0] * (b[0][0] * v[0] + b[0][1] * v[1]) + v[1] * (b[1][0] * v[0] + b[1][1] * v[1])
    };
    let (q, qd, qdd) = ([0.3, -0.7], [1.2, -0.4], [2.0, 3.0]);
    let h = 1e-5;
    let bq = |t: f64, j: usize| {
        let qt = [
            q[0] + qd[0] * t + 0.5 * qdd[0] * t * t,
            q[1] + qd[1] * t + 0.5 * qdd[1] * t * t,
        ];
        let vt = [qd[0] + qdd[0] * t, qd[1] + qdd[1] * t];
        let b = arm.mass_matrix(qt);
        b[j][0] * vt[0] + b[j][1] * vt[1]
    };
    let tau = arm.inverse_dynamics(q, qd, qdd);
    for j in 0..2 {
        let mut e = [0.0; 2];
        e[j] = h;
        let plus = [q[0] + e[0], q[1] + e[1]];
        let minus = [q[0] - e[0], q[1] - e[1]];
        let lag = (bq(h, j) - bq(-h, j)) / (2.0 * h)
            - 0.5 * (quad(plus, qd) - quad(minus, qd)) / (2.0 * h)
            + (energy_v(plus) - energy_v(minus)) / (2.0 * h);
        assert!(
            (lag - tau[j]).abs() < 1e-6,
            "joint {j}: Lagrange {lag} vs RNEA-like {}",
            tau[j]
        );
    }
    // a u + b x + c = ID(q, q'ṡ, q'u + q''x) for any (u, x ≥ 0).
    for k in 0..50 {
        let s = k as f64 / 49.0;
        let (u, x) = (-20.0 + 0.8 * k as f64, 0.3 * k as f64);
        let (q, dq, ddq) = path.eval(s);
        let [a, b, c] = arm.coefficients(q, dq, ddq);
        let tau = torque(&arm, &path, s, u, x);
        for j in 0..2 {
            let lin = a[j] * u + b[j] * x + c[j];
            assert!(
                (lin - tau[j]).abs() < 1e-12 * (1.0 + tau[j].abs()),
                "s={s} joint {j}"
            );
        }
    }
}

#[test]
fn recomputed_torques_stay_within_the_limits_at_the_constraint_points() {
    for (scheme, n, arm, path, p, pr) in solved(&[100, 1000]) {
        let mut worst: f64 = 0.0;
        for i in 0..n {
            for (j, u, x) in constraint_points(&pr, scheme, i) {
                let tau = torque(&arm, &path, pr.s[j], u, x);
                for (t, l) in tau.iter().zip(arm.tau_max) {
                    worst = worst.max((t.abs() - l) / l);
                }
                // The stored rows agree with the closed form.
                assert!(p.stages[j].max_relative_violation(u, x) <= 1e-9);
            }
        }
        assert!(
            worst <= 1e-9,
            "{scheme:?} N={n}: relative violation {worst:e}"
        );
        // And the profile is not trivially slow: the limit is reached.
        assert!(
            worst > -1e-9,
            "{scheme:?} N={n}: no joint reaches its limit ({worst:e})"
        );
    }
}

#[test]
fn the_profile_is_bang_bang() {
    for (scheme, n, arm, path, _, pr) in solved(&[100, 400]) {
        let mut k_only = 0;
        let (mut at_upper, mut at_lower) = (0, 0);
        for i in 0..n {
            let mut active = false;
            for (j, u, x) in constraint_points(&pr, scheme, i) {
                let tau = torque(&arm, &path, pr.s[j], u, x);
                for (t, l) in tau.iter().zip(arm.tau_max) {
                    if (t.abs() - l).abs() <= 1e-9 * l {
                        active = true;
                        if pr.u[i] >= 0.0 {
                            at_upper += 1;
                        } else {
                            at_lower += 1;
                        }
                    }
                }
            }
            if !active {
                // Then the next controllable set must be what limits u_i.
                let khi = pr.controllable[i + 1].1;
                assert!(
                    (pr.x[i + 1] - khi).abs() <= 1e-12 * khi.max(1.0),
                    "{scheme:?} N={n}: interval {i} has no active joint and x_(i+1) = {} < K.hi = {khi}",
                    pr.x[i + 1]
                );
                k_only += 1;
            }
        }
        // Only the switch from acceleration to deceleration is limited by K alone.
        assert!(
            k_only <= 2,
            "{scheme:?} N={n}: {k_only} intervals limited only by K"
        );
        assert!(
            at_upper > n / 4 && at_lower > n / 4,
            "{at_upper} {at_lower}"
        );
    }
}

#[test]
fn traversal_time_converges_as_the_grid_is_refined() {
    let ns = [100, 200, 400, 800, 1600];
    let t = |scheme| -> Vec<f64> {
        ns.iter()
            .map(|&n| solve(&setup(n, scheme).2).unwrap().t_nom())
            .collect()
    };
    let (tc, ti) = (t(Scheme::Collocation), t(Scheme::Interpolation));
    // Interpolation is conservative: T decreases monotonically, the differences halve (first order).
    for w in ti.windows(2) {
        assert!(w[1] < w[0], "interpolation T not decreasing: {ti:?}");
    }
    for w in ti.windows(3) {
        let r = (w[1] - w[2]) / (w[0] - w[1]);
        assert!(
            (0.4..0.6).contains(&r),
            "interpolation convergence ratio {r}: {ti:?}"
        );
    }
    // Richardson extrapolation of the first-order scheme.
    let t_inf = 2.0 * ti[4] - ti[3];
    for (k, &n) in ns.iter().enumerate() {
        assert!(ti[k] > t_inf, "{ti:?}");
        // Both schemes are within O(Δs) of the limit.
        let bound = 1.0 / n as f64;
        assert!(
            (ti[k] - t_inf).abs() < bound,
            "interpolation N={n}: {} vs {t_inf}",
            ti[k]
        );
        assert!(
            (tc[k] - t_inf).abs() < 0.1 * bound,
            "collocation N={n}: {} vs {t_inf}",
            tc[k]
        );
    }
    // The two schemes approach each other.
    for k in 1..ns.len() {
        assert!((tc[k] - ti[k]).abs() < (tc[k - 1] - ti[k - 1]).abs());
    }
}

#[test]
fn reversing_the_path_gives_the_same_time() {
    // τ(q, −q̇, q̈) = τ(q, q̇, q̈): the reversed motion uses the same torques. The interpolation scheme keeps the
    // symmetry exactly (constraints at both ends of every interval); collocation to O(Δs).
    let arm = TwoLinkArm::default();
    let path = CubicPath2::default();
    for n in [100, 1000] {
        let grid = ToppProblem::uniform_grid(n);
        for scheme in SCHEMES {
            let fwd = solve(&arm.problem(&path, grid.clone(), scheme).unwrap()).unwrap();
            let rev = solve(&arm.problem(&path.reversed(), grid.clone(), scheme).unwrap()).unwrap();
            let (a, b) = (fwd.t_nom(), rev.t_nom());
            if scheme == Scheme::Interpolation {
                assert!((a - b).abs() < 1e-12 * a, "N={n}: {a} vs {b}");
                for i in 0..=n {
                    let (x, y) = (fwd.x[i], rev.x[n - i]);
                    assert!(
                        (x - y).abs() <= 1e-9 * x.max(1.0),
                        "N={n} i={i}: {x} vs {y}"
                    );
                }
            } else {
                assert!((a - b).abs() < 1.0 / n as f64 * a, "N={n}: {a} vs {b}");
            }
        }
    }
}

#[test]
fn torque_limits_below_gravity_are_infeasible_where_they_drop() {
    for scheme in SCHEMES {
        // Both joints limited to 2 % of their gravity torque on s ∈ [0.40, 0.45]: no (s̈, ṡ²) can hold the arm.
        let (arm, path, mut p) = setup(1000, scheme);
        for i in 400..=450 {
            let (q, _, _) = path.eval(p.grid[i]);
            let g = arm.gravity(q);
            for (k, gk) in g.iter().enumerate() {
                p.stages[i].lo[k] = -0.02 * gk.abs();
                p.stages[i].hi[k] = 0.02 * gk.abs();
            }
        }
        match solve(&p) {
            Err(ToppError::Infeasible { s, index }) => {
                assert!((400..=450).contains(&index), "{scheme:?}: index {index}");
                assert_eq!(s, p.grid[index]);
                let m = solve(&p).unwrap_err().to_string();
                assert!(m.starts_with("path is not traversable") && m.contains(&format!("{s:.4}")));
            }
            other => panic!("{scheme:?}: expected Infeasible, got {other:?}"),
        }

        // One joint below gravity is not enough: s̈ can cancel its torque (a_2 s̈ + b_2 ṡ² = −c_2 has
        // solutions), and the solution respects the lowered limit.
        let (arm, path, mut p) = setup(1000, scheme);
        let mut limit = vec![arm.tau_max[1]; 1001];
        for (i, l) in limit.iter_mut().enumerate().take(451).skip(400) {
            let (q, _, _) = path.eval(p.grid[i]);
            *l = 0.05 * arm.gravity(q)[1].abs();
            p.stages[i].lo[1] = -*l;
            p.stages[i].hi[1] = *l;
        }
        let pr = solve(&p).unwrap();
        for i in 0..1000 {
            for (j, u, x) in constraint_points(&pr, scheme, i) {
                let tau = torque(&arm, &path, pr.s[j], u, x);
                assert!(
                    tau[1].abs() <= limit[j] * (1.0 + 1e-9) + 1e-12,
                    "{scheme:?} i={i}"
                );
            }
        }

        // Joint 1 cannot hold the arm at rest at s = 0 (g_1 = 19.0 Nm > 17 Nm) and s̈ ≥ 0 from rest does not
        // help (a_1 > 0): only a moving start is controllable.
        let (_, _, mut p) = setup(1000, scheme);
        for st in &mut p.stages {
            st.lo[0] = -17.0;
            st.hi[0] = 17.0;
        }
        match solve(&p) {
            Err(ToppError::StartNotControllable { sdot, lo, .. }) => {
                assert!(sdot == 0.0 && lo > 0.0)
            }
            other => panic!("{scheme:?}: expected StartNotControllable, got {other:?}"),
        }
    }
}

/// The N = 500 arm problem solved with the limits `add` puts on it; the time must exceed the unlimited one by
/// more than 1 %.
fn solve_slower_with(
    scheme: Scheme,
    add: impl FnOnce(&CubicPath2, &mut ToppProblem),
) -> (TwoLinkArm, CubicPath2, Profile) {
    let (arm, path, mut p) = setup(500, scheme);
    let t_free = solve(&p).unwrap().t_nom();
    add(&path, &mut p);
    let pr = solve(&p).unwrap();
    assert!(
        pr.t_nom() > t_free * 1.01,
        "{scheme:?}: {} vs {t_free}",
        pr.t_nom()
    );
    (arm, path, pr)
}

/// More than 50 of the checked values were at their limit (`what` names them in the message).
fn assert_many_at_the_limit(at_limit: usize, scheme: Scheme, what: &str) {
    assert!(at_limit > 50, "{scheme:?}: only {at_limit} {what}");
}

#[test]
fn joint_velocity_limits_are_respected() {
    let qd_max = [4.0, 4.0];
    for scheme in SCHEMES {
        let (arm, path, pr) = solve_slower_with(scheme, |path, p| {
            let dq: Vec<[f64; 2]> = p.grid.iter().map(|&s| path.eval(s).1).collect();
            p.add_velocity_limits(&dq, &qd_max).unwrap();
        });
        let mut at_limit = 0;
        for (i, &x) in pr.x.iter().enumerate() {
            let (_, qd, _) = joint_state(&path, pr.s[i], 0.0, x);
            for k in 0..2 {
                assert!(
                    qd[k].abs() <= qd_max[k] * (1.0 + 1e-9),
                    "{scheme:?} i={i} joint {k}: {}",
                    qd[k]
                );
                at_limit += (qd[k].abs() >= qd_max[k] * (1.0 - 1e-9)) as usize;
            }
        }
        assert_many_at_the_limit(at_limit, scheme, "nodes at the velocity limit");
        // The torque limits still hold.
        for i in 0..500 {
            for (j, u, x) in constraint_points(&pr, scheme, i) {
                let tau = torque(&arm, &path, pr.s[j], u, x);
                assert!((0..2).all(|k| tau[k].abs() <= arm.tau_max[k] * (1.0 + 1e-9)));
            }
        }
    }
}

#[test]
fn joint_acceleration_limits_are_respected() {
    let qdd_max = [25.0, 25.0];
    for scheme in SCHEMES {
        let (arm, path, pr) = solve_slower_with(scheme, |path, p| {
            let (dq, ddq): (Vec<[f64; 2]>, Vec<[f64; 2]>) = p
                .grid
                .iter()
                .map(|&s| (path.eval(s).1, path.eval(s).2))
                .unzip();
            p.add_acceleration_limits(&dq, &ddq, &qdd_max).unwrap();
        });
        let mut at_limit = 0;
        for i in 0..500 {
            for (j, u, x) in constraint_points(&pr, scheme, i) {
                let (_, _, qdd) = joint_state(&path, pr.s[j], u, x);
                let tau = torque(&arm, &path, pr.s[j], u, x);
                for k in 0..2 {
                    assert!(
                        qdd[k].abs() <= qdd_max[k] * (1.0 + 1e-9),
                        "{scheme:?} i={i}: {}",
                        qdd[k]
                    );
                    assert!(tau[k].abs() <= arm.tau_max[k] * (1.0 + 1e-9));
                    at_limit += (qdd[k].abs() >= qdd_max[k] * (1.0 - 1e-9)) as usize;
                }
            }
        }
        assert_many_at_the_limit(at_limit, scheme, "points at the acceleration limit");
    }
}

#[test]
fn problems_and_profiles_are_dumped_for_the_toppra_cross_check() {
    // Written to <target>/tmp/topp_toppra/: the arm, its path (coefficients and the five not-a-knot
    // waypoints), the tabulated problem and our ṡ, for N = 100/500/1000 and both schemes, and the double
    // integrator.
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("topp_toppra");
    std::fs::create_dir_all(&dir).unwrap();
    for (scheme, n, arm, path, p, pr) in solved(&[100, 500, 1000]) {
        let mut v = dump(&p, &pr).unwrap();
        v["arm"] = serde_json::to_value(arm).unwrap();
        v["path"] = serde_json::to_value(path).unwrap();
        v["waypoints"] = serde_json::to_value(path.waypoints()).unwrap();
        let file = dir.join(format!("two_link_{scheme:?}_{n}.json").to_lowercase());
        std::fs::write(&file, serde_json::to_string(&v).unwrap()).unwrap();
        // Read back.
        let back: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        assert_eq!(back["problem"]["scheme"], format!("{scheme:?}"));
        assert_eq!(back["problem"]["grid"].as_array().unwrap().len(), n + 1);
        let st = &back["problem"]["stages"][7];
        assert_eq!(st["a"].as_array().unwrap().len(), 2);
        assert_eq!(st["hi"][0].as_f64(), Some(40.0));
        assert!(st["x_max"].is_null(), "no speed bound is written as null");
        let sd = back["sdot"].as_array().unwrap();
        assert_eq!(sd.len(), n + 1);
        assert!((sd[n / 2].as_f64().unwrap() - pr.x[n / 2].sqrt()).abs() < 1e-15);
        assert!((back["t_nom"].as_f64().unwrap() - pr.t_nom()).abs() < 1e-15);
        // serde_json's default float parsing may be off by one ulp (no `float_roundtrip` feature).
        let prof: Profile = serde_json::from_value(back["profile"].clone()).unwrap();
        let close = |a: &[f64], b: &[f64]| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| (x - y).abs() <= 1e-15 * x.abs().max(1.0))
        };
        assert!(close(&prof.s, &pr.s) && close(&prof.x, &pr.x) && close(&prof.u, &pr.u));
        assert_eq!(prof.controllable.len(), n + 1);
    }
    for scheme in SCHEMES {
        let p = double_integrator(ToppProblem::uniform_grid(100), 2.0, scheme);
        let pr = solve(&p).unwrap();
        let file = dir.join(format!("double_integrator_{scheme:?}_100.json").to_lowercase());
        std::fs::write(
            &file,
            serde_json::to_string(&dump(&p, &pr).unwrap()).unwrap(),
        )
        .unwrap();
    }
}
