//! The profile lookup of docs/equations.md §6.9: the nominal profile is a fixed point, the cursor agrees with binary
//! search, and out-of-range or NaN queries neither panic nor extrapolate.

use tspvc_controller::topp::toy::{double_integrator, CubicPath2, TwoLinkArm};
use tspvc_controller::topp::{solve, Profile, Scheme, ToppProblem};

fn arm_profile(n: usize, scheme: Scheme) -> Profile {
    let p = TwoLinkArm::default()
        .problem(&CubicPath2::default(), ToppProblem::uniform_grid(n), scheme)
        .unwrap();
    solve(&p).unwrap()
}

/// A non-uniform grid on [0, 1]: s_i = (i/n)^1.5 with jitter.
fn nonuniform_grid(n: usize) -> Vec<f64> {
    let mut g: Vec<f64> = (0..=n)
        .map(|i| {
            let t = i as f64 / n as f64;
            let j = if i == 0 || i == n {
                0.0
            } else {
                0.3 * ((i * 7919) % 13) as f64 / 13.0 / n as f64
            };
            (t + j).min(1.0).powf(1.5)
        })
        .collect();
    g.dedup();
    g
}

#[test]
fn the_nominal_profile_is_a_fixed_point() {
    for scheme in [Scheme::Collocation, Scheme::Interpolation] {
        let pr = arm_profile(500, scheme);
        let n = pr.intervals();
        assert_eq!(
            (pr.s.len(), pr.x.len(), pr.u.len(), pr.controllable.len()),
            (n + 1, n + 1, n, n + 1)
        );
        let mut c = pr.cursor();
        for i in 0..=n {
            // ṡ_r(s_i)² = x_i (to the rounding of one square root).
            let sd = pr.sdot_at(pr.s[i]);
            assert!(
                (sd * sd - pr.x[i]).abs() <= 4.0 * f64::EPSILON * pr.x[i],
                "i={i}: {} vs {}",
                sd * sd,
                pr.x[i]
            );
            assert_eq!(c.sdot_at(pr.s[i]), sd);
        }
        for i in 0..n {
            let d = pr.s[i + 1] - pr.s[i];
            let u = (pr.x[i + 1] - pr.x[i]) / (2.0 * d);
            // s̈_r is exactly (x_{i+1} − x_i)/(2Δ) on the whole segment, at the left node included.
            for f in [0.0, 0.25, 0.5, 0.999] {
                let s = pr.s[i] + f * d;
                assert_eq!(pr.sddot_at(s), u, "i={i} f={f}");
                // ṡ_r² is linear in s with slope 2u: ½ d(ṡ_r²)/ds = s̈_r (docs/equations.md §6.9).
                let sd = pr.sdot_at(s);
                let lin = (pr.x[i] + 2.0 * u * (s - pr.s[i])).max(0.0);
                assert!((sd * sd - lin).abs() <= 1e-14 * lin.max(1.0));
            }
            // Continuity at the right node, from inside the segment.
            let s_right = pr.s[i + 1] - 1e-12 * d;
            let sd = pr.sdot_at(s_right);
            assert!(
                (sd * sd - pr.x[i + 1]).abs() <= 1e-9 * pr.x[i + 1].max(1.0),
                "i={i}"
            );
        }
    }
}

#[test]
fn zero_order_hold_steps_stay_on_the_nominal_profile() {
    // Notes §2.5: with s̈ = s̈_r(s) held over a tick, s⁺ = s + ṡΔt + ½s̈Δt², ṡ⁺ = ṡ + s̈Δt. Inside one segment
    // this is exact: ṡ² stays equal to ṡ_r(s)² (the nominal profile is a fixed point).
    let pr = arm_profile(200, Scheme::Interpolation);
    let mut c = pr.cursor();
    for i in (0..200).step_by(7) {
        let (mut s, mut sd) = (pr.s[i], pr.x[i].sqrt());
        let dt = 1e-6;
        while s < pr.s[i + 1] - 1e-9 {
            let (sd_r, sdd_r) = c.eval(s);
            assert!(
                (sd * sd - sd_r * sd_r).abs() <= 1e-9 * pr.x[i].max(1.0),
                "i={i} s={s}"
            );
            let s_next = s + sd * dt + 0.5 * sdd_r * dt * dt;
            if s_next >= pr.s[i + 1] || sd + sdd_r * dt < 0.0 {
                break;
            }
            s = s_next;
            sd += sdd_r * dt;
        }
    }
    // Over the whole path, open loop at 1e-5 s ticks, ṡ² drifts only by the ticks that straddle nodes, and
    // the elapsed time approaches T_nom.
    let (dt, mut s, mut sd, mut t) = (1e-5, 0.0, 0.0_f64, 0.0);
    let xmax = pr.x.iter().cloned().fold(0.0, f64::max);
    let mut worst: f64 = 0.0;
    while s < 1.0 && t < 2.0 {
        let (sd_r, sdd_r) = c.eval(s);
        worst = worst.max((sd * sd - sd_r * sd_r).abs());
        s += sd * dt + 0.5 * sdd_r * dt * dt;
        sd = (sd + sdd_r * dt).max(0.0);
        t += dt;
        if sd == 0.0 && s > 0.99 {
            break;
        }
    }
    assert!(worst < 1e-3 * xmax, "largest |ṡ² − ṡ_r²| = {worst}");
    assert!(
        (t - pr.t_nom()).abs() < 0.01 * pr.t_nom(),
        "{t} vs {}",
        pr.t_nom()
    );
}

#[test]
fn cursor_and_binary_search_agree() {
    let p = double_integrator(nonuniform_grid(300), 1.5, Scheme::Collocation);
    let pr = solve(&p).unwrap();
    let n = pr.intervals();
    // Deterministic sequence: mostly small forward steps, sometimes jumps forward or back, and exact nodes.
    let mut state = 12345u64;
    let mut rnd = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut c = pr.cursor();
    let mut s = -0.01;
    for k in 0..200_000 {
        let r = rnd();
        s = if r < 0.01 {
            rnd() * 1.2 - 0.1
        } else if r < 0.02 {
            pr.s[(rnd() * n as f64) as usize]
        } else {
            s + rnd() * 2e-4
        };
        if s > 1.1 {
            s = -0.05;
        }
        let (a, b) = (c.eval(s), pr.eval(s));
        assert_eq!(a, b, "step {k}, s = {s}");
        assert_eq!(c.index(), pr.segment(s).unwrap());
        let i = c.index();
        assert!(i < n);
        if (0.0..1.0).contains(&s) {
            assert!(pr.s[i] <= s && s < pr.s[i + 1], "s = {s} in segment {i}");
        }
    }
}

#[test]
fn lookups_out_of_range_or_nan_do_not_panic() {
    let pr = arm_profile(100, Scheme::Collocation);
    let n = pr.intervals();
    let mut c = pr.cursor();
    // Below s_0: clamped to s_0.
    for s in [-1.0, -1e-300, f64::NEG_INFINITY] {
        assert_eq!(pr.sdot_at(s), pr.x[0].sqrt());
        assert_eq!(pr.sddot_at(s), pr.u[0]);
        assert_eq!(c.eval(s), pr.eval(s));
    }
    // At and above s_N: ṡ_r = √x_N exactly (0 at rest), s̈_r of the last interval.
    for s in [1.0, 1.0 + 1e-12, 2.0, f64::INFINITY] {
        assert_eq!(pr.sdot_at(s), pr.x[n].sqrt());
        assert_eq!(pr.sddot_at(s), pr.u[n - 1]);
        assert_eq!(c.eval(s), pr.eval(s));
    }
    assert_eq!(pr.sdot_at(1.0), 0.0);
    // NaN: zeros, and the cursor keeps working afterwards.
    assert_eq!(pr.eval(f64::NAN), (0.0, 0.0));
    assert_eq!(c.eval(f64::NAN), (0.0, 0.0));
    assert_eq!(pr.segment(f64::NAN), None);
    assert_eq!(c.eval(0.5), pr.eval(0.5));
    // Degenerate profiles built by hand.
    for bad in [
        Profile {
            s: vec![],
            x: vec![],
            u: vec![],
            controllable: vec![],
        },
        Profile {
            s: vec![0.0],
            x: vec![1.0],
            u: vec![],
            controllable: vec![],
        },
        Profile {
            s: vec![0.0, 1.0],
            x: vec![0.0],
            u: vec![1.0],
            controllable: vec![],
        },
        Profile {
            s: vec![0.0, 1.0, 2.0],
            x: vec![0.0, 1.0, 0.0],
            u: vec![0.5],
            controllable: vec![],
        },
    ] {
        let mut c = bad.cursor();
        for s in [-1.0, 0.0, 0.5, 1.0, 3.0, f64::NAN] {
            let _ = (bad.eval(s), c.eval(s), bad.segment(s));
        }
        let _ = (bad.t_nom(), bad.times(), bad.sdot());
    }
}

#[test]
fn time_map_of_the_double_integrator() {
    // t(s) = √(2s/A) while accelerating, T = 2√(1/A).
    let acc = 2.0;
    let pr = solve(&double_integrator(
        ToppProblem::uniform_grid(200),
        acc,
        Scheme::Collocation,
    ))
    .unwrap();
    let t = pr.times();
    assert_eq!(t.len(), 201);
    assert_eq!(t[0], 0.0);
    for w in t.windows(2) {
        assert!(w[1] > w[0]);
    }
    for (i, &s) in pr.s.iter().enumerate().take(101) {
        assert!((t[i] - (2.0 * s / acc).sqrt()).abs() < 1e-12, "i={i}");
    }
    assert_eq!(*t.last().unwrap(), pr.t_nom());
    assert!((pr.t_nom() - 2.0 * (1.0 / acc).sqrt()).abs() < 1e-12);
    // A profile that stops inside the path takes forever.
    let stall = Profile::from_nodes(vec![0.0, 0.5, 1.0], vec![1.0, 0.0, 0.0], vec![]);
    assert_eq!(stall.t_nom(), f64::INFINITY);
}

#[test]
fn profile_serializes_to_json() {
    let pr = arm_profile(50, Scheme::Interpolation);
    let j = serde_json::to_value(&pr).unwrap();
    assert_eq!(j["s"].as_array().unwrap().len(), 51);
    assert_eq!(j["u"].as_array().unwrap().len(), 50);
    assert_eq!(j["controllable"][0].as_array().unwrap().len(), 2);
    let back: Profile = serde_json::from_value(j).unwrap();
    assert_eq!(back.intervals(), 50);
    assert!((back.t_nom() - pr.t_nom()).abs() < 1e-14);
}
