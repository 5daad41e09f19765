//! TOPP-RA (Pham & Pham 2018): the backward pass of controllable sets and the greedy forward pass, each
//! stage LP solved exactly ([`super::lp`]; docs/equations.md §6.7–6.8).

use super::lp::{project_x_split, u_range_at, Class, Interval, Row};
use super::problem::{Scheme, ToppProblem};
use super::profile::Profile;
use super::ToppError;

/// Relative (and absolute, in x units) slack within which a set `[lo, hi]` with `lo > hi` counts as a single
/// point rather than as empty, and within which ṡ_0² may lie outside K_0. It only absorbs round-off of the
/// exact projection.
const SET_TOL_REL: f64 = 1e-9;
const SET_TOL_ABS: f64 = 1e-12;

/// Relative gap `lo − hi` of a forward-pass u-interval that counts as round-off (then u = the midpoint).
const GAP_TOL_REL: f64 = 1e-9;

/// Relative reductions of x_i tried when the forward-pass interval is empty by more than round-off
/// (toppra shrinks by 1e-4; we try the smallest reduction that works).
const SHRINK: [f64; 5] = [1e-12, 1e-10, 1e-8, 1e-6, 1e-4];

/// The rows `α u + β x ≤ h` of every interval i = 0..N−1 (docs/equations.md §6.5), without the two
/// next-set rows, flat and ordered per stage as [P rows, N rows, Z rows] (docs/equations.md §6.5), so that the
/// Fourier–Motzkin pairs are a plain double loop.
pub(crate) struct StageRows {
    rows: Vec<Row>,
    /// Per stage: start of the P, N and Z rows; `bounds[i + 1][0]` ends stage i.
    bounds: Vec<[usize; 3]>,
}

impl StageRows {
    pub(crate) fn build(p: &ToppProblem) -> StageRows {
        let n = p.grid.len() - 1;
        let mut rows = Vec::new();
        let mut bounds = Vec::with_capacity(n + 1);
        let mut stage = Vec::new();
        for i in 0..n {
            stage.clear();
            let d = p.grid[i + 1] - p.grid[i];
            push_two_sided(&mut stage, &p.stages[i], 0.0);
            stage.push(Row::new(0.0, -1.0, 0.0));
            if p.stages[i].x_max.is_finite() {
                stage.push(Row::new(0.0, 1.0, p.stages[i].x_max));
            }
            if p.scheme == Scheme::Interpolation {
                // Rows of point i+1 at (u, x + 2Δ_i u): α = a + 2Δ_i b, β = b.
                let next = &p.stages[i + 1];
                push_two_sided(&mut stage, next, 2.0 * d);
                if next.x_max.is_finite() {
                    stage.push(Row::new(2.0 * d, 1.0, next.x_max));
                }
            }
            let mut b = [0; 3];
            for (slot, class) in [Class::Pos, Class::Neg, Class::Zero]
                .into_iter()
                .enumerate()
            {
                b[slot] = rows.len();
                rows.extend(stage.iter().filter(|r| r.class() == class));
            }
            bounds.push(b);
        }
        bounds.push([rows.len(); 3]);
        StageRows { rows, bounds }
    }

    /// The (P, N, Z) rows of interval i.
    pub(crate) fn stage(&self, i: usize) -> (&[Row], &[Row], &[Row]) {
        let [p, n, z] = self.bounds[i];
        let end = self.bounds[i + 1][0];
        (&self.rows[p..n], &self.rows[n..z], &self.rows[z..end])
    }
}

/// `lo ≤ (a + t b) u + b x + c ≤ hi` as one or two one-sided rows (an infinite side gives none).
fn push_two_sided(rows: &mut Vec<Row>, st: &super::Stage, t: f64) {
    for k in 0..st.len() {
        let (alpha, beta) = (st.a[k] + t * st.b[k], st.b[k]);
        if st.hi[k].is_finite() {
            rows.push(Row::new(alpha, beta, st.hi[k] - st.c[k]));
        }
        if st.lo[k].is_finite() {
            rows.push(Row::new(-alpha, -beta, st.c[k] - st.lo[k]));
        }
    }
}

/// The stage's P and N rows followed by the next-set rows `x + 2Δ u ≤ K.hi` (a P row) and
/// `−x − 2Δ u ≤ −K.lo` (an N row), omitting an infinite side.
fn with_next_set(
    pos: &mut Vec<Row>,
    neg: &mut Vec<Row>,
    stage: (&[Row], &[Row]),
    d: f64,
    k: (f64, f64),
) {
    pos.clear();
    neg.clear();
    pos.extend_from_slice(stage.0);
    neg.extend_from_slice(stage.1);
    if k.1.is_finite() {
        pos.push(Row::new(2.0 * d, 1.0, k.1));
    }
    if k.0.is_finite() {
        neg.push(Row::new(-2.0 * d, -1.0, -k.0));
    }
}

fn set_tol(lo: f64, hi: f64) -> f64 {
    let f = |v: f64| if v.is_finite() { v.abs() } else { 0.0 };
    SET_TOL_REL * f(lo).max(f(hi)) + SET_TOL_ABS
}

/// Solves the problem by TOPP-RA (docs/equations.md §6.7–6.8):
///
/// 1. **Backward pass.** K_N = [ṡ_N², ṡ_N²]; for i = N−1 down to 0, K_i = proj_x(R_i ∪ {x_{i+1} ∈ K_{i+1}})
///    with x_{i+1} = x_i + 2Δ_i u_i, by [`super::project_x`]. The first empty set met (the largest such s) is
///    reported as [`ToppError::Infeasible`]; every K_j below it is then empty too.
/// 2. ṡ_0² must lie in K_0 ([`ToppError::StartNotControllable`]).
/// 3. **Forward pass.** u_i = the largest u with the stage rows and x_i + 2Δ_i u ∈ K_{i+1} ([`u_range_at`]);
///    x_{i+1} = clamp(x_i + 2Δ_i u_i, K_{i+1}). An interval that round-off made empty is taken at its midpoint
///    when the gap is within 1e-9 relative; otherwise x_i is reduced by 1e-12 … 1e-4 relative until it is not.
/// 4. u_i is recomputed as (x_{i+1} − x_i)/(2Δ_i) (docs/equations.md §6.9).
pub fn solve(p: &ToppProblem) -> Result<Profile, ToppError> {
    p.validate()?;
    let n = p.grid.len() - 1;
    let rows = StageRows::build(p);
    let cap = rows.rows.len() / n.max(1) + 8;
    let (mut pos, mut neg) = (Vec::with_capacity(cap), Vec::with_capacity(cap));

    // Backward pass.
    let x_end = p.sdot_end * p.sdot_end;
    let xmax_end = p.stages[n].x_max;
    if x_end > xmax_end + set_tol(x_end, xmax_end) {
        return Err(ToppError::EndSpeedTooHigh {
            sdot: p.sdot_end,
            max: xmax_end.sqrt(),
        });
    }
    let mut k = vec![(0.0, 0.0); n + 1];
    k[n] = (x_end, x_end);
    for i in (0..n).rev() {
        let d = p.grid[i + 1] - p.grid[i];
        let (sp, sn, sz) = rows.stage(i);
        with_next_set(&mut pos, &mut neg, (sp, sn), d, k[i + 1]);
        let r = project_x_split(&pos, &neg, sz);
        let (mut lo, mut hi) = (r.lo.max(0.0), r.hi.min(p.stages[i].x_max));
        if r.is_empty() || lo > hi + set_tol(lo, hi) {
            return Err(ToppError::Infeasible {
                s: p.grid[i],
                index: i,
            });
        }
        if lo > hi {
            let m = 0.5 * (lo + hi);
            lo = m;
            hi = m;
        }
        k[i] = (lo, hi);
    }

    // Start speed.
    let mut x0 = p.sdot_start * p.sdot_start;
    let (k0lo, k0hi) = k[0];
    let tol = set_tol(k0lo, k0hi);
    if x0 < k0lo - tol || x0 > k0hi + tol {
        return Err(ToppError::StartNotControllable {
            sdot: p.sdot_start,
            lo: k0lo.sqrt(),
            hi: k0hi.sqrt(),
        });
    }
    // max/min rather than clamp: never panics.
    x0 = x0.max(k0lo).min(k0hi);

    // Forward pass.
    let mut x = vec![0.0; n + 1];
    x[0] = x0;
    for i in 0..n {
        let d = p.grid[i + 1] - p.grid[i];
        let (sp, sn, sz) = rows.stage(i);
        with_next_set(&mut pos, &mut neg, (sp, sn), d, k[i + 1]);
        let u =
            forward_step([&pos, &neg, sz], &mut x[i], k[i].0, d).ok_or(ToppError::ForwardPass {
                s: p.grid[i],
                index: i,
            })?;
        if !u.is_finite() {
            return Err(ToppError::Unbounded {
                s: p.grid[i],
                index: i,
            });
        }
        let (lo, hi) = k[i + 1];
        x[i + 1] = (x[i] + 2.0 * d * u).max(lo).min(hi);
    }
    Ok(Profile::from_nodes(p.grid.clone(), x, k))
}

/// The greedy u of one forward step at x (which may be reduced, not below `x_lo`); `None` if no u is found.
fn forward_step(rows: [&[Row]; 3], x: &mut f64, x_lo: f64, d: f64) -> Option<f64> {
    let r = u_range3(rows, *x);
    if !r.is_empty() {
        return Some(r.hi);
    }
    // The next-set rows alone put u on a scale of x/(2Δ); include it so that a gap at u ≈ 0 is judged fairly.
    let scale = r.lo.abs().max(r.hi.abs()).max(x.abs() / (2.0 * d));
    if r.lo - r.hi <= GAP_TOL_REL * scale {
        return Some(0.5 * (r.lo + r.hi));
    }
    for f in SHRINK {
        let xs = (*x * (1.0 - f)).max(x_lo);
        let r = u_range3(rows, xs);
        if !r.is_empty() {
            *x = xs;
            return Some(r.hi);
        }
    }
    None
}

/// [`u_range_at`] over the union of three row sets.
fn u_range3(rows: [&[Row]; 3], x: f64) -> Interval {
    let mut out = Interval::FULL;
    for set in rows {
        let r = u_range_at(set, x);
        out.lo = out.lo.max(r.lo);
        out.hi = out.hi.min(r.hi);
        out.independent_violation |= r.independent_violation;
    }
    out
}
