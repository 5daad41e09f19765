//! The look-ahead on the path-acceleration bounds (ours; the paper's PVC has none).
//!
//! PVC saturates s̈ to the bounds of the current tick only. Near a point where the maximum-velocity curve
//! (MVC) of the *true* robot dips, a state that rides the upper bound can arrive above that curve, and then
//! no s̈ keeps every torque inside its limit (an infeasible tick). The nominal profile brakes in time for the
//! model's MVC, but the torque map of the closed loop (state errors, feedback, model error) differs from the
//! model's along the nominal joint path, by tens of N m on a gravity-loaded joint.
//!
//! The look-ahead predicts the torque map over the next H ticks as the plan's torque coefficients
//! `a(s) u + b(s) x + c(s)` (u = s̈, x = ṡ²) plus the discrepancy the current tick measures,
//! `δ1 = β1 − a(s)` and `δ2 = β2 − b(s) x − c(s)`, held constant. Over the points s_k = s + kΔ, k = 1..H,
//! Δ = ṡΔt (one tick of travel each), it runs TOPP-RA's backward pass of controllable sets (docs/equations.md §6.7) from
//! the predicted maximum-velocity curve at s_H, and caps s̈ so that the next state stays in the predicted
//! controllable set: s̈ ≤ (√K_1 − ṡ)/Δt (exact for the zero-order hold). The bounds of the current tick
//! keep precedence: the cap never goes below s̈_min.
//!
//! Cost control (the tick budget is 2 µs): joints whose s̈ bound now lies more than max|s̈_r| beyond the
//! current bounds are left out; the braking rows (the next set against every joint's lower bound of u)
//! enter at every point, the joint-against-joint pairs that make the MVC at every other point counted from
//! s_H. An MVC feature narrower than about two ticks of path travel can therefore be under-predicted.
//!
//! With the velocity limits ([`VelocityLimit`], `velocity_bounds`), every point also bounds x by the joint
//! velocities the joint path predicts there, x ≤ ((q̇_max − |δ|)/|q̂'(s_k)|)² per joint, δ = q̇ − q̂'(s)ṡ the
//! discrepancy measured now (TOPP-RA's x bounds, so the cap brakes for a velocity limit ahead in time).
//!
//! Per point the projection is the exact Fourier–Motzkin elimination of u specialised to two-sided joint
//! rows, with the bounds compared by cross-multiplication (one division per point). No allocation, no
//! panic.

use crate::model::NJ;
use crate::topp::{grid_segment, ToppProblem};

/// Per grid point the torque coefficients of the seven joints (a, b, c), flat, for the online look-ahead.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TorqueTable {
    pub grid: Vec<f64>,
    /// `[a_1..a_7, b_1..b_7, c_1..c_7]` per grid point.
    pub coeffs: Vec<[f64; 3 * NJ]>,
    /// The joint path's q'(s) per grid point, for the velocity rows (empty: none).
    pub dq: Vec<[f64; NJ]>,
}

impl TorqueTable {
    /// The first seven rows of every stage of a problem made by [`ToppProblem::from_joint_path`] (the joint
    /// torques). `None` when a stage has fewer than seven rows.
    pub fn from_problem(p: &ToppProblem) -> Option<TorqueTable> {
        let mut coeffs = Vec::with_capacity(p.stages.len());
        for st in &p.stages {
            if st.len() < NJ {
                return None;
            }
            let mut c = [0.0; 3 * NJ];
            for k in 0..NJ {
                c[k] = st.a[k];
                c[NJ + k] = st.b[k];
                c[2 * NJ + k] = st.c[k];
            }
            coeffs.push(c);
        }
        Some(TorqueTable {
            grid: p.grid.clone(),
            coeffs,
            dq: Vec::new(),
        })
    }

    /// The interval i and weight w ∈ [0, 1] of s (clamped to the grid): the coefficients at s are
    /// `coeffs[i] + w (coeffs[i + 1] − coeffs[i])` ([`grid_segment`], O(1) on the planner's uniform grid).
    /// Needs a grid of at least two points.
    #[inline]
    pub fn locate(&self, s: f64) -> (usize, f64) {
        let n = self.grid.len().min(self.coeffs.len());
        let g = &self.grid[..n];
        if n < 2 || !(s > g[0]) {
            return (0, 0.0);
        }
        if s >= g[n - 1] {
            return (n - 2, 1.0);
        }
        let i = grid_segment(g, s);
        (i, (s - g[i]) / (g[i + 1] - g[i]))
    }

    /// The joint path's q̂'(s) (linear interpolation, clamped to the grid; zeros unless [`TorqueTable::dq`]
    /// has a row per grid point).
    pub fn dq_at(&self, s: f64) -> [f64; NJ] {
        let n = self.grid.len().min(self.coeffs.len());
        if n < 2 || self.dq.len() != self.grid.len() {
            return [0.0; NJ];
        }
        // `locate` gives i ≤ n − 2 < dq.len() − 1.
        let (i, w) = self.locate(s);
        let (d0, d1) = (&self.dq[i], &self.dq[i + 1]);
        std::array::from_fn(|k| d0[k] + w * (d1[k] - d0[k]))
    }

    /// The coefficients at s (linear interpolation, clamped to the grid); see [`TorqueTable::locate`].
    pub fn at(&self, s: f64) -> [f64; 3 * NJ] {
        if self.grid.len().min(self.coeffs.len()) < 2 {
            return self.coeffs.first().copied().unwrap_or([0.0; 3 * NJ]);
        }
        let (i, w) = self.locate(s);
        let (c0, c1) = (&self.coeffs[i], &self.coeffs[i + 1]);
        let mut out = [0.0; 3 * NJ];
        for k in 0..3 * NJ {
            out[k] = c0[k] + w * (c1[k] - c0[k]);
        }
        out
    }
}

/// The torque rows of one tick: τ = β1 s̈ + β2 must stay within [τ_min, τ_max].
#[derive(Clone, Copy, Debug)]
pub struct TorqueRows<'a> {
    pub beta1: &'a [f64; NJ],
    pub beta2: &'a [f64; NJ],
    pub tau_min: &'a [f64; NJ],
    pub tau_max: &'a [f64; NJ],
}

impl<'a> TorqueRows<'a> {
    pub fn new(
        beta1: &'a [f64; NJ],
        beta2: &'a [f64; NJ],
        tau_min: &'a [f64; NJ],
        tau_max: &'a [f64; NJ],
    ) -> Self {
        TorqueRows {
            beta1,
            beta2,
            tau_min,
            tau_max,
        }
    }
}

/// The inputs of one look-ahead.
#[derive(Clone, Copy, Debug)]
pub struct LookaheadInput<'a> {
    pub table: &'a TorqueTable,
    /// Current s, ṡ and Δt.
    pub s: f64,
    pub s_dot: f64,
    pub dt: f64,
    /// The current torque map and limits.
    pub rows: TorqueRows<'a>,
    /// The bounds of the current tick, s̈_min ≤ s̈_max.
    pub lo: f64,
    pub hi: f64,
    /// The scale of s̈ (max |s̈_r| of the profile). A joint whose |β1| · u_scale is at most `skip_ratio` of its
    /// torque range is left out, as in the online bounds (`ControllerConfig::bound_skip_ratio`); so is a joint
    /// whose bound on s̈ now lies more than u_scale beyond the current bounds (it cannot come to bind
    /// within a few ticks).
    pub u_scale: f64,
    pub skip_ratio: f64,
    /// Number of ticks H looked ahead.
    pub horizon: usize,
    /// The joint velocity limits, when the controllable set is to respect them (`velocity_bounds`).
    pub velocity: Option<VelocityLimit<'a>>,
}

impl<'a> LookaheadInput<'a> {
    /// The look-ahead at `(s, ṡ, Δt)` from the tick's torque rows and their bounds `[lo, hi]` on s̈, with the
    /// default skip ratio and horizon ([`crate::config::DEFAULT_BOUND_SKIP_RATIO`],
    /// [`crate::config::DEFAULT_LOOKAHEAD_TICKS`]) and no velocity rows; set the fields for others.
    pub fn new(
        table: &'a TorqueTable,
        (s, s_dot, dt): (f64, f64, f64),
        rows: TorqueRows<'a>,
        (lo, hi): (f64, f64),
        u_scale: f64,
    ) -> Self {
        LookaheadInput {
            table,
            s,
            s_dot,
            dt,
            rows,
            lo,
            hi,
            u_scale,
            skip_ratio: crate::config::DEFAULT_BOUND_SKIP_RATIO,
            horizon: crate::config::DEFAULT_LOOKAHEAD_TICKS,
            velocity: None,
        }
    }
}

/// The velocity rows of the look-ahead: |q'(s_k) ṡ + δ| ≤ q̇_max at every point, with δ = q̇ − q'(s)ṡ the
/// discrepancy measured now (held constant, as the torque map's), a bound x ≤ ((q̇_max − |δ|)/|q'(s_k)|)².
#[derive(Clone, Copy, Debug)]
pub struct VelocityLimit<'a> {
    /// The measured joint velocity.
    pub dq: &'a [f64; NJ],
    /// The limits in force (the margin already taken off).
    pub dq_max: [f64; NJ],
}

/// A row `α u + β x ≤ h` of a predicted stage.
#[derive(Clone, Copy, Default)]
struct Row {
    alpha: f64,
    beta: f64,
    h: f64,
}

/// The largest x of `{(u, x) : rows, x ≥ 0}` by Fourier–Motzkin elimination of u: `pos[j]` and `neg[j]` are
/// the rows of joint j with α > 0 and α < 0, `pos[used]` (if `next`) the next-set row. Each pair of a P and
/// an N row bounds x by `(β_n α_p − β_p α_n) x ≤ h_n α_p − h_p α_n`; the two rows of one joint bound nothing.
/// The bounds d/g are compared by cross-multiplication, so the only division is the final one. Without
/// `mvc` only the next set's pairs are taken (braking). `None` when the set is empty, `Some(∞)` when x is
/// unbounded.
#[inline]
fn x_max(pos: &[Row], neg: &[Row], used: usize, next: bool, mvc: bool) -> Option<f64> {
    // Upper bound dh/gh (gh > 0; gh = 0: none yet) and lower bound dl/gl (gl > 0), from x ≥ 0.
    let (mut dh, mut gh) = (1.0, 0.0);
    let (mut dl, mut gl) = (0.0, 1.0);
    let np = used + usize::from(next);
    // Without `mvc` only the next-set row's pairs.
    let first = if mvc { 0 } else { used };
    for (ip, p) in pos.iter().enumerate().take(np).skip(first) {
        for (jn, n) in neg.iter().enumerate().take(used) {
            if ip == jn {
                continue;
            }
            let (t1, t2) = (n.beta * p.alpha, p.beta * n.alpha);
            let g = t1 - t2;
            let d = n.h * p.alpha - p.h * n.alpha;
            let tol = 1e-12 * (t1.abs() + t2.abs());
            if g > tol {
                if gh == 0.0 || d * gh < dh * g {
                    dh = d;
                    gh = g;
                }
            } else if g < -tol {
                // x ≥ d/g = (−d)/(−g).
                if -d * gl > dl * -g {
                    dl = -d;
                    gl = -g;
                }
            } else if d < 0.0 {
                return None;
            }
        }
    }
    if gh == 0.0 {
        return Some(f64::INFINITY);
    }
    // Empty when lo > hi: dl/gl > dh/gh.
    if dl * gh > dh * gl {
        return None;
    }
    Some(dh / gh)
}

/// The cap on s̈ from the look-ahead, or `None` when there is nothing to cap (no speed, no horizon, or
/// nothing predicted).
pub fn sddot_cap(inp: &LookaheadInput) -> Option<f64> {
    let (s, sd, dt) = (inp.s, inp.s_dot, inp.dt);
    if inp.horizon == 0 || !(sd > 0.0) || !(dt > 0.0) || !s.is_finite() {
        return None;
    }
    let t = inp.table;
    if t.grid.len() < 2 || t.coeffs.len() != t.grid.len() {
        return None;
    }
    let g_end = *t.grid.last()?;
    let delta = sd * dt;
    let x0 = sd * sd;
    let here = t.at(s);
    // The joints taken into account, and the measured discrepancy of their torque map.
    let mut joints = [0usize; NJ];
    let mut d1 = [0.0; NJ];
    let mut d2 = [0.0; NJ];
    let mut used = 0;
    for k in 0..NJ {
        let (b1, b2) = (inp.rows.beta1[k], inp.rows.beta2[k]);
        let range = inp.rows.tau_max[k] - inp.rows.tau_min[k];
        if !(b1.is_finite()
            && b2.is_finite()
            && range.is_finite()
            && b1.abs() * inp.u_scale > inp.skip_ratio * range)
        {
            continue;
        }
        let (l, h) = if b1 > 0.0 {
            (
                (inp.rows.tau_min[k] - b2) / b1,
                (inp.rows.tau_max[k] - b2) / b1,
            )
        } else {
            (
                (inp.rows.tau_max[k] - b2) / b1,
                (inp.rows.tau_min[k] - b2) / b1,
            )
        };
        if !(l >= inp.lo - inp.u_scale || h <= inp.hi + inp.u_scale) {
            continue;
        }
        joints[used] = k;
        d1[used] = b1 - here[k];
        d2[used] = b2 - (here[NJ + k] * x0 + here[2 * NJ + k]);
        used += 1;
    }
    // The velocity rows: the measured discrepancy of each joint's velocity from the joint path's.
    let vel = inp.velocity.as_ref().filter(|_| t.dq.len() == t.grid.len());
    let mut slack = [f64::INFINITY; NJ];
    if let Some(v) = vel {
        let (i, w) = t.locate(s);
        let (d0, d1) = (&t.dq[i], &t.dq[(i + 1).min(t.dq.len() - 1)]);
        for k in 0..NJ {
            let delta = v.dq[k] - (d0[k] + w * (d1[k] - d0[k])) * sd;
            let room = v.dq_max[k] - delta.abs();
            slack[k] = if room.is_nan() { 0.0 } else { room.max(0.0) };
        }
    }
    if used == 0 && vel.is_none() {
        return None;
    }

    // Backward pass over the points s + Δ, …, s + HΔ, from the farthest one inside the path.
    let mut k_next = f64::INFINITY;
    let mut pos = [Row::default(); NJ + 1];
    let mut neg = [Row::default(); NJ];
    let mut any = false;
    let stages = inp.horizon;
    for m in (0..stages).rev() {
        let ticks_ahead = m + 1;
        let sk = s + ticks_ahead as f64 * delta;
        if sk > g_end {
            continue;
        }
        // The spacing to the next point: one tick of travel.
        let spacing = delta;
        let (i, w) = t.locate(sk);
        let (c0, c1) = (&t.coeffs[i], &t.coeffs[(i + 1).min(t.coeffs.len() - 1)]);
        for j in 0..used {
            let k = joints[j];
            let lerp = |m: usize| c0[m] + w * (c1[m] - c0[m]);
            let alpha = lerp(k) + d1[j];
            let beta = lerp(NJ + k);
            let off = lerp(2 * NJ + k) + d2[j];
            // τ_min ≤ α u + β x + off ≤ τ_max as two rows.
            let up = Row {
                alpha,
                beta,
                h: inp.rows.tau_max[k] - off,
            };
            let down = Row {
                alpha: -alpha,
                beta: -beta,
                h: off - inp.rows.tau_min[k],
            };
            (pos[j], neg[j]) = if alpha > 0.0 { (up, down) } else { (down, up) };
        }
        let next = k_next.is_finite();
        if next {
            // The next set: x + 2·spacing·u ≤ K.
            pos[used] = Row {
                alpha: 2.0 * spacing,
                beta: 1.0,
                h: k_next,
            };
        }
        // The joint-against-joint pairs at every other point, counted from the farthest.
        let mvc = (stages - 1 - m) & 1 == 0;
        k_next = match x_max(&pos, &neg, used, next, mvc) {
            Some(x) => {
                any = true;
                x
            }
            None => f64::INFINITY,
        };
        if vel.is_some() {
            // x ≤ (slack / |q'(s_k)|)² per joint (TOPP-RA's x bounds).
            let (d0, d1) = (&t.dq[i], &t.dq[(i + 1).min(t.dq.len() - 1)]);
            for k in 0..NJ {
                let a = (d0[k] + w * (d1[k] - d0[k])).abs();
                if a * f64::MAX.sqrt() > slack[k] {
                    let r = slack[k] / a;
                    let xv = r * r;
                    if xv < k_next {
                        k_next = xv;
                        any = true;
                    }
                }
            }
        }
    }
    if !any || !k_next.is_finite() {
        return None;
    }
    Some((k_next.max(0.0).sqrt() - sd) / dt)
}
