//! The exact small LPs of `tspvc_controller::topp::lp` against brute force (docs/equations.md §6.10): the 1-D interval
//! against dense sampling, the Fourier–Motzkin projection and the u-range at fixed x against vertex
//! enumeration.

use tspvc_controller::testing::Rng;
use tspvc_controller::topp::lp::EPS_SKIP;
use tspvc_controller::topp::{interval, project_x, u_max_at, u_min_at, u_range_at, Row};

// ---------------------------------------------------------------------------------------------------
// 1-D interval
// ---------------------------------------------------------------------------------------------------

struct Rows1 {
    b1: Vec<f64>,
    b2: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// Row k has a tiny β1 and must be skipped.
    tiny: Vec<bool>,
}

fn random_rows1(rng: &mut Rng) -> Rows1 {
    let m = 1 + rng.int(7);
    let mut r = Rows1 {
        b1: vec![],
        b2: vec![],
        lo: vec![],
        hi: vec![],
        tiny: vec![],
    };
    for _ in 0..m {
        let kind = rng.int(10);
        let (b1, tiny) = match kind {
            0 => (0.0, true),
            1 => (1e-14 * rng.signed(), true),
            _ => (rng.signed() * rng.range(0.5, 3.0), false),
        };
        let b2 = rng.range(-3.0, 3.0);
        let (mut lo, mut hi) = (rng.range(-5.0, 1.0), rng.range(-1.0, 5.0));
        if lo > hi {
            std::mem::swap(&mut lo, &mut hi);
        }
        match rng.int(6) {
            0 => lo = f64::NEG_INFINITY,
            1 => hi = f64::INFINITY,
            2 => {
                // A narrow band, so that several rows often conflict (an infeasible set).
                let c = rng.range(-2.0, 2.0);
                lo = c - 0.05;
                hi = c + 0.05;
            }
            _ => {}
        }
        r.b1.push(b1);
        r.b2.push(b2);
        r.lo.push(lo);
        r.hi.push(hi);
        r.tiny.push(tiny);
    }
    r
}

fn feasible1(r: &Rows1, u: f64, slack: f64) -> bool {
    (0..r.b1.len()).all(|k| {
        if r.tiny[k] {
            return true;
        }
        let v = r.b1[k] * u + r.b2[k];
        v >= r.lo[k] - slack && v <= r.hi[k] + slack
    })
}

#[test]
fn interval_matches_dense_sampling_on_random_rows() {
    let mut rng = Rng(11);
    let (l, samples) = (40.0, 80_001);
    let step = 2.0 * l / (samples - 1) as f64;
    let (mut empty, mut flagged, mut unbounded) = (0, 0, 0);
    for case in 0..3000 {
        let r = random_rows1(&mut rng);
        let iv = interval(&r.b1, &r.b2, &r.lo, &r.hi, 1.0);
        // The u-independent flag: a skipped row with β2 outside its bounds.
        let want_flag =
            (0..r.b1.len()).any(|k| r.tiny[k] && !(r.lo[k] <= r.b2[k] && r.b2[k] <= r.hi[k]));
        assert_eq!(iv.independent_violation, want_flag, "case {case}");
        flagged += want_flag as usize;
        // Dense sampling of [−L, L].
        let feas: Vec<f64> = (0..samples)
            .map(|j| -l + j as f64 * step)
            .filter(|&u| feasible1(&r, u, 0.0))
            .collect();
        if feas.is_empty() {
            // Either empty, or narrower than one sample step, or outside [−L, L].
            assert!(
                iv.is_empty() || iv.hi - iv.lo < step || iv.lo > l || iv.hi < -l,
                "case {case}: sampling finds nothing but the interval is {iv:?}"
            );
            empty += iv.is_empty() as usize;
            continue;
        }
        assert!(!iv.is_empty(), "case {case}: {iv:?}");
        let (smin, smax) = (feas[0], feas[feas.len() - 1]);
        assert!(
            iv.lo <= smin + 1e-12 && iv.hi >= smax - 1e-12,
            "case {case}"
        );
        if iv.lo > -l {
            assert!(
                smin - iv.lo < step + 1e-12,
                "case {case}: lo {} vs {smin}",
                iv.lo
            );
            // The end point is feasible (to round-off) and tight: a little below is not.
            assert!(feasible1(&r, iv.lo, 1e-12), "case {case}");
            assert!(!feasible1(&r, iv.lo - 1e-6, 0.0), "case {case}");
        } else {
            assert_eq!(smin, -l, "case {case}");
            unbounded += iv.lo.is_infinite() as usize;
        }
        if iv.hi < l {
            assert!(
                iv.hi - smax < step + 1e-12,
                "case {case}: hi {} vs {smax}",
                iv.hi
            );
            assert!(feasible1(&r, iv.hi, 1e-12), "case {case}");
            assert!(!feasible1(&r, iv.hi + 1e-6, 0.0), "case {case}");
        } else {
            assert_eq!(smax, l, "case {case}");
            unbounded += iv.hi.is_infinite() as usize;
        }
    }
    // The generator covers every case.
    assert!(
        empty > 100 && flagged > 100 && unbounded > 100,
        "{empty} {flagged} {unbounded}"
    );
}

#[test]
fn interval_special_cases() {
    let inf = f64::INFINITY;
    // β1 < 0 swaps the bounds: −2 ≤ −u + 1 ≤ 4 ⇔ −3 ≤ u ≤ 3.
    let iv = interval(&[-1.0], &[1.0], &[-2.0], &[4.0], 1.0);
    assert_eq!((iv.lo, iv.hi, iv.independent_violation), (-3.0, 3.0, false));
    // ±∞ bounds.
    let iv = interval(&[2.0, -1.0], &[0.0, 0.0], &[-inf, -inf], &[4.0, inf], 1.0);
    assert_eq!((iv.lo, iv.hi), (-inf, 2.0));
    let iv = interval(&[2.0], &[0.0], &[-inf], &[inf], 1.0);
    assert_eq!((iv.lo, iv.hi), (-inf, inf));
    // A tiny β1 with an out-of-range β2 is flagged and does not poison the bounds (docs/equations.md §4.2).
    let iv = interval(
        &[1.0, 1e-15],
        &[0.0, 100.0],
        &[-1.0, -87.0],
        &[1.0, 87.0],
        10.0,
    );
    assert_eq!((iv.lo, iv.hi, iv.independent_violation), (-1.0, 1.0, true));
    // Just above the relative threshold the row counts: |β1| · u_scale = 2e-9 · width.
    let w = 174.0;
    let b1 = 2.0 * EPS_SKIP * w / 10.0;
    let iv = interval(&[b1], &[0.0], &[-87.0], &[87.0], 10.0);
    assert!((iv.hi - 87.0 / b1).abs() < 1e-6 * iv.hi);
    // Without a usable scale only exact zeros are skipped.
    let iv = interval(&[1e-15], &[0.0], &[-1.0], &[1.0], 0.0);
    assert!((iv.hi - 1e15).abs() < 1.0);
    let iv = interval(&[0.0], &[2.0], &[-1.0], &[1.0], f64::NAN);
    assert!(iv.independent_violation && iv.lo == -inf && iv.hi == inf);
    // Crossing rows: empty.
    let iv = interval(&[1.0, 1.0], &[0.0, 0.0], &[2.0, -inf], &[inf, 1.0], 1.0);
    assert!(iv.is_empty());
    // NaN anywhere gives an empty interval, without panicking.
    for (b1, b2, l, h) in [
        (f64::NAN, 0.0, -1.0, 1.0),
        (1.0, f64::NAN, -1.0, 1.0),
        (1.0, 0.0, f64::NAN, 1.0),
        (inf, 0.0, -1.0, 1.0),
    ] {
        assert!(interval(&[b1], &[b2], &[l], &[h], 1.0).is_empty());
    }
    // No rows: the whole line. Mismatched slices read the shortest length.
    let iv = interval(&[], &[], &[], &[], 1.0);
    assert_eq!((iv.lo, iv.hi), (-inf, inf));
    let iv = interval(&[1.0, 1.0], &[0.0], &[-1.0, -5.0], &[1.0, 5.0], 1.0);
    assert_eq!((iv.lo, iv.hi), (-1.0, 1.0));
    // Saturation.
    let iv = interval(&[1.0], &[0.0], &[-1.0], &[1.0], 1.0);
    assert_eq!(
        (iv.saturate(3.0), iv.saturate(-3.0), iv.saturate(0.5)),
        (1.0, -1.0, 0.5)
    );
}

// ---------------------------------------------------------------------------------------------------
// Two-variable projection and u-range
// ---------------------------------------------------------------------------------------------------

/// The brute-force box: the true region is intersected with |u| ≤ U_BOX, |x| ≤ X_BOX.
const U_BOX: f64 = 1e7;
const X_BOX: f64 = 1e3;

fn feasible2(rows: &[Row], u: f64, x: f64) -> bool {
    rows.iter().all(|r| {
        let scale = 1.0 + r.alpha.abs() * u.abs() + r.beta.abs() * x.abs() + r.h.abs();
        r.residual(u, x) <= 1e-10 * scale
    })
}

/// All vertices of `rows ∩ box`: pairwise intersections that satisfy every row.
fn vertices(rows: &[Row]) -> Vec<(f64, f64)> {
    let mut all: Vec<Row> = rows.to_vec();
    all.extend([
        Row::new(1.0, 0.0, U_BOX),
        Row::new(-1.0, 0.0, U_BOX),
        Row::new(0.0, 1.0, X_BOX),
        Row::new(0.0, -1.0, X_BOX),
    ]);
    let mut out = vec![];
    for i in 0..all.len() {
        for j in i + 1..all.len() {
            let (p, q) = (all[i], all[j]);
            let det = p.alpha * q.beta - p.beta * q.alpha;
            if det.abs() < 1e-12 * (p.alpha.abs() + p.beta.abs()) * (q.alpha.abs() + q.beta.abs()) {
                continue;
            }
            let u = (p.h * q.beta - p.beta * q.h) / det;
            let x = (p.alpha * q.h - p.h * q.alpha) / det;
            if feasible2(&all, u, x) {
                out.push((u, x));
            }
        }
    }
    out
}

fn random_rows2(rng: &mut Rng) -> Vec<Row> {
    let m = 1 + rng.int(9);
    let mut rows: Vec<Row> = vec![];
    for _ in 0..m {
        let kind = rng.int(10);
        let row = match kind {
            // A zero-alpha row: a bound on x alone.
            0 | 1 => Row::new(0.0, rng.signed(), rng.range(-1.0, 1.0)),
            // A row parallel (or anti-parallel) to an earlier one, with another h.
            2 | 3 if !rows.is_empty() => {
                let base = rows[rng.int(rows.len())];
                let f = if kind == 2 {
                    rng.range(0.5, 2.0)
                } else {
                    -rng.range(0.5, 2.0)
                };
                Row::new(f * base.alpha, f * base.beta, rng.range(-1.0, 1.0))
            }
            // An exactly opposite row: an equality band of random width.
            4 if !rows.is_empty() => {
                let base = rows[rng.int(rows.len())];
                Row::new(-base.alpha, -base.beta, -base.h + rng.range(-0.1, 0.5))
            }
            _ => Row::new(rng.signed(), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)),
        };
        rows.push(row);
    }
    rows
}

/// The smallest and the largest of the values.
fn extent(values: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    (
        values.clone().fold(f64::INFINITY, f64::min),
        values.fold(f64::NEG_INFINITY, f64::max),
    )
}

/// [lo, hi] clipped to [−bound, bound].
fn clipped((lo, hi): (f64, f64), bound: f64) -> (f64, f64) {
    (lo.max(-bound), hi.min(bound))
}

/// Whether [lo, hi] is [min, max] to `tol` relative to 1 + |end|.
fn same_range((lo, hi): (f64, f64), (min, max): (f64, f64), tol: f64) -> bool {
    (lo - min).abs() <= tol * (1.0 + min.abs()) && (hi - max).abs() <= tol * (1.0 + max.abs())
}

#[test]
fn projection_matches_vertex_enumeration_on_random_rows() {
    let mut rng = Rng(7);
    let (mut empty, mut unbounded_u, mut bounded, mut half) = (0, 0, 0, 0);
    for case in 0..20_000 {
        let rows = random_rows2(&mut rng);
        let fm = project_x(&rows);
        let v = vertices(&rows);
        if v.is_empty() {
            assert!(
                fm.is_empty() || fm.lo > X_BOX || fm.hi < -X_BOX,
                "case {case}: {fm:?} {rows:?}"
            );
            empty += 1;
            continue;
        }
        let (xmin, xmax) = extent(v.iter().map(|p| p.1));
        if xmax - xmin < 1e-9 {
            // A (numerically) single x: borderline, only require that FM does not exclude it by much.
            assert!(
                fm.lo <= xmax + 1e-7 && fm.hi >= xmin - 1e-7,
                "case {case}: {fm:?} vs {xmin}"
            );
            continue;
        }
        assert!(
            !fm.is_empty(),
            "case {case}: FM empty, vertices give [{xmin}, {xmax}]; {rows:?}"
        );
        let (lo, hi) = clipped((fm.lo, fm.hi), X_BOX);
        assert!(
            same_range((lo, hi), (xmin, xmax), 1e-8),
            "case {case}: FM [{}, {}] vs vertices [{xmin}, {xmax}]; {rows:?}",
            fm.lo,
            fm.hi
        );
        if fm.lo.is_finite() && fm.hi.is_finite() {
            bounded += 1;
        } else {
            half += 1;
        }
        if !rows.iter().any(|r| r.alpha > 0.0) || !rows.iter().any(|r| r.alpha < 0.0) {
            unbounded_u += 1;
        }

        // u-range at fixed x against the vertices of the line x = x0.
        for _ in 0..4 {
            let x0 = rng.range(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo));
            let ur = u_range_at(&rows, x0);
            let mut line = rows.clone();
            line.push(Row::new(0.0, 1.0, x0));
            line.push(Row::new(0.0, -1.0, -x0));
            let lv = vertices(&line);
            let inside = x0 >= lo && x0 <= hi;
            let margin = 1e-7 * (1.0 + x0.abs());
            if lv.is_empty() {
                assert!(
                    ur.is_empty()
                        || ur.independent_violation
                        || x0 < lo + margin
                        || x0 > hi - margin,
                    "case {case}: x0 {x0} outside, but {ur:?}"
                );
                continue;
            }
            if !(x0 > lo + margin && x0 < hi - margin) {
                continue;
            }
            assert!(
                inside && !ur.is_empty() && !ur.independent_violation,
                "case {case}: x0 {x0}: {ur:?}"
            );
            let (umin, umax) = extent(lv.iter().map(|p| p.0));
            assert!(
                same_range(clipped((ur.lo, ur.hi), U_BOX), (umin, umax), 1e-7),
                "case {case}: x0 {x0}: u-range [{}, {}] vs vertices [{umin}, {umax}]",
                ur.lo,
                ur.hi
            );
            assert_eq!(u_max_at(&rows, x0), Some(ur.hi));
            assert_eq!(u_min_at(&rows, x0), Some(ur.lo));
        }
    }
    assert!(
        empty > 1000 && bounded > 1000 && half > 1000 && unbounded_u > 500,
        "{empty} {bounded} {half} {unbounded_u}"
    );
}

#[test]
fn projection_sign_pitfall() {
    // u + x ≤ 2 and −u + x ≤ 0 (u ≥ x): u ∈ [x, 2 − x] is non-empty iff x ≤ 1. With the wrong sign in
    // (β_n α_p − β_p α_n) the pair gives no bound on x at all (docs/equations.md §6.6).
    let rows = [
        Row::new(1.0, 1.0, 2.0),
        Row::new(-1.0, 1.0, 0.0),
        Row::new(0.0, -1.0, 0.0),
    ];
    let p = project_x(&rows);
    assert_eq!((p.lo, p.hi), (0.0, 1.0));
    // Scaling rows by positive factors does not change the projection.
    let scaled = [
        Row::new(1e3, 1e3, 2e3),
        Row::new(-1e-3, 1e-3, 0.0),
        Row::new(0.0, -7.0, 0.0),
    ];
    let q = project_x(&scaled);
    assert!((q.lo - 0.0).abs() < 1e-15 && (q.hi - 1.0).abs() < 1e-15);
    // A TOPP-like stage: |u| ≤ 1, x + 0.2 u ≤ 0.3 (K_{i+1}.hi = 0.3, Δ = 0.1), x ≥ 0: x ≤ 0.5.
    let rows = [
        Row::new(1.0, 0.0, 1.0),
        Row::new(-1.0, 0.0, 1.0),
        Row::new(0.2, 1.0, 0.3),
        Row::new(-0.2, -1.0, 0.0),
        Row::new(0.0, -1.0, 0.0),
    ];
    let p = project_x(&rows);
    assert!(
        (p.lo - 0.0).abs() < 1e-15 && (p.hi - 0.5).abs() < 1e-15,
        "{p:?}"
    );
    assert!((u_max_at(&rows, 0.5).unwrap() + 1.0).abs() < 1e-12);
    assert!((u_max_at(&rows, 0.0).unwrap() - 1.0).abs() < 1e-12);
    // At x = 0 the lower next-set row −x − 0.2u ≤ 0 gives u ≥ 0; at x = 0.3, u ∈ [−1, 0].
    assert_eq!(u_min_at(&rows, 0.0), Some(0.0));
    assert_eq!(u_min_at(&rows, 0.3), Some(-1.0));
    assert!(u_max_at(&rows, 0.3).unwrap().abs() < 1e-15);
}

#[test]
fn projection_degenerate_sets() {
    let inf = f64::INFINITY;
    // No rows: everything.
    let p = project_x(&[]);
    assert_eq!((p.lo, p.hi), (-inf, inf));
    // Only Z rows: their x-interval; crossing Z rows: empty.
    let p = project_x(&[Row::new(0.0, 2.0, 4.0), Row::new(0.0, -1.0, 1.0)]);
    assert_eq!((p.lo, p.hi), (-1.0, 2.0));
    assert!(project_x(&[Row::new(0.0, 1.0, -1.0), Row::new(0.0, -1.0, -1.0)]).is_empty());
    // Only P rows: u unbounded below, every x feasible.
    let p = project_x(&[Row::new(1.0, 5.0, 1.0), Row::new(2.0, -3.0, 0.0)]);
    assert_eq!((p.lo, p.hi), (-inf, inf));
    let r = u_range_at(&[Row::new(1.0, 5.0, 1.0), Row::new(2.0, -3.0, 0.0)], 1.0);
    assert_eq!((r.lo, r.hi), (-inf, -4.0));
    // 0·u + 0·x ≤ h: vacuous when h ≥ 0, infeasible when h < 0.
    let p = project_x(&[Row::new(0.0, 0.0, 0.0), Row::new(1.0, 1.0, 1.0)]);
    assert_eq!((p.lo, p.hi), (-inf, inf));
    assert!(project_x(&[Row::new(0.0, 0.0, -1e-3), Row::new(1.0, 1.0, 1.0)]).is_empty());
    // An equality pair u + x = 1 together with u = 0.25: x = 0.75 exactly.
    let rows = [
        Row::new(1.0, 1.0, 1.0),
        Row::new(-1.0, -1.0, -1.0),
        Row::new(1.0, 0.0, 0.25),
        Row::new(-1.0, 0.0, -0.25),
    ];
    let p = project_x(&rows);
    assert!(
        (p.lo - 0.75).abs() < 1e-15 && (p.hi - 0.75).abs() < 1e-15,
        "{p:?}"
    );
    // Parallel rows with an empty band: u + x ≤ 0 and u + x ≥ 1.
    assert!(project_x(&[Row::new(1.0, 1.0, 0.0), Row::new(-1.0, -1.0, -1.0)]).is_empty());
    // NaN or infinite coefficients: empty, no panic.
    assert!(project_x(&[Row::new(f64::NAN, 1.0, 0.0)]).is_empty());
    assert!(project_x(&[Row::new(1.0, inf, 0.0)]).is_empty());
    assert!(u_range_at(&[Row::new(1.0, 0.0, 1.0)], f64::NAN).is_empty());
    // A violated Z row at this x is reported, and does not narrow u.
    let r = u_range_at(&[Row::new(0.0, 1.0, 1.0), Row::new(1.0, 0.0, 3.0)], 2.0);
    assert!(r.independent_violation && r.hi == 3.0);
    assert_eq!(
        u_max_at(&[Row::new(0.0, 1.0, 1.0), Row::new(1.0, 0.0, 3.0)], 2.0),
        None
    );
}
