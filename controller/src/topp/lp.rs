//! The small exact linear programs of TOPP-RA and of the online s̈ bounds.
//!
//! - [`interval`]: the 1-D interval of u from two-sided rows `lo ≤ β1 u + β2 ≤ hi`, docs/equations.md §4.1. The online
//!   controller calls it every tick with the seven joint rows of (19)–(20); the forward pass of TOPP-RA
//!   performs the same intersection (docs/equations.md §6.8).
//! - [`project_x`]: the exact projection onto x of the polygon `{(u, x) : α u + β x ≤ h}` by
//!   Fourier–Motzkin elimination of u (docs/equations.md §6.6), the backward-pass step.
//! - [`u_range_at`]: the interval of u for a fixed x on the same rows, the forward-pass step.
//!
//! None of them allocates or panics, whatever the input (NaN included).

use serde::{Deserialize, Serialize};

/// Relative size below which a coefficient counts as zero after normalising its row by
/// `max(|α|, |β|)` (the "Z" rows of docs/equations.md §6.5) and below which a Fourier–Motzkin pair counts as
/// parallel (step 4, g ≈ 0).
pub const EPS_ZERO: f64 = 1e-12;

/// Relative threshold of the 1-D routine: row k is skipped when `|β1_k| · u_scale ≤ EPS_SKIP · r_k`,
/// with r_k the row's torque scale (docs/equations.md §4.2).
pub const EPS_SKIP: f64 = 1e-9;

/// A closed interval `[lo, hi]` of u, empty when `lo > hi` (or NaN), and whether some row that u cannot
/// influence is violated.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
    /// A skipped (u-independent) row has its value outside its bounds: the "s̈-independent violation" of
    /// docs/equations.md §4.2. Such rows never narrow `[lo, hi]`.
    pub independent_violation: bool,
}

impl Interval {
    /// The whole line, no violation.
    pub const FULL: Interval = Interval {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
        independent_violation: false,
    };

    /// True when no u satisfies the rows that depend on u (`lo > hi`, or a NaN bound).
    pub fn is_empty(&self) -> bool {
        self.lo > self.hi || self.lo.is_nan() || self.hi.is_nan()
    }

    /// True when u is inside `[lo, hi]`.
    pub fn contains(&self, u: f64) -> bool {
        self.lo <= u && u <= self.hi
    }

    /// `min(max(u, lo), hi)`: the textbook saturation, which returns `hi` when the interval is empty
    /// (docs/equations.md §4.5).
    pub fn saturate(&self, u: f64) -> f64 {
        u.max(self.lo).min(self.hi)
    }
}

/// The torque scale of a two-sided row used by the skip test: the width `hi − lo` when finite, otherwise
/// the largest finite magnitude among `lo`, `hi` and `β2`.
fn row_scale(beta2: f64, lo: f64, hi: f64) -> f64 {
    let w = hi - lo;
    if w.is_finite() {
        w.abs()
    } else {
        let f = |v: f64| if v.is_finite() { v.abs() } else { 0.0 };
        f(lo).max(f(hi)).max(f(beta2))
    }
}

/// The feasible interval of u for the rows `lo_k ≤ β1_k u + β2_k ≤ hi_k` (docs/equations.md §4.1).
///
/// - β1_k > 0 gives `[(lo_k − β2_k)/β1_k, (hi_k − β2_k)/β1_k]`; β1_k < 0 swaps the two bounds.
/// - Rows with `|β1_k| · u_scale ≤ 1e-9 · r_k` ([`EPS_SKIP`]) are skipped; r_k is the width `hi_k − lo_k`
///   (or, with an infinite bound, the largest finite magnitude of `lo_k`, `hi_k`, `β2_k`). A skipped row with
///   `β2_k ∉ [lo_k, hi_k]` sets [`Interval::independent_violation`]. `u_scale` is a typical |u|, such as
///   `max |s̈_r|`; when it is not finite and positive only rows with `β1_k = 0` are skipped.
/// - Bounds may be ±∞. A row with a NaN or infinite coefficient, or a NaN bound, makes the result empty
///   (`lo = +∞`, `hi = −∞`).
///
/// The slices are read up to the shortest length. No allocation: the controller calls it every tick.
pub fn interval(beta1: &[f64], beta2: &[f64], lo: &[f64], hi: &[f64], u_scale: f64) -> Interval {
    interval_with_skip(beta1, beta2, lo, hi, u_scale, EPS_SKIP)
}

/// [`interval`] with the skip threshold `eps` in place of [`EPS_SKIP`]: row k is skipped when moving u over
/// `[−u_scale, u_scale]` shifts it by at most `eps` of its width. The online controller uses a larger
/// threshold than the planner (see `ControllerConfig::bound_skip_ratio`).
pub fn interval_with_skip(
    beta1: &[f64],
    beta2: &[f64],
    lo: &[f64],
    hi: &[f64],
    u_scale: f64,
    eps: f64,
) -> Interval {
    let scale_ok = u_scale.is_finite() && u_scale > 0.0;
    let mut out = Interval::FULL;
    for (((&b1, &b2), &l), &h) in beta1.iter().zip(beta2).zip(lo).zip(hi) {
        if !(b1.is_finite() && b2.is_finite()) || l.is_nan() || h.is_nan() {
            return Interval {
                lo: f64::INFINITY,
                hi: f64::NEG_INFINITY,
                independent_violation: out.independent_violation,
            };
        }
        let skip = if scale_ok {
            b1.abs() * u_scale <= eps * row_scale(b2, l, h)
        } else {
            b1 == 0.0
        };
        if skip {
            if !(l <= b2 && b2 <= h) {
                out.independent_violation = true;
            }
            continue;
        }
        let (r_lo, r_hi) = (l - b2, h - b2);
        let (ul, uh) = if b1 > 0.0 {
            (r_lo / b1, r_hi / b1)
        } else {
            (r_hi / b1, r_lo / b1)
        };
        if ul > out.lo {
            out.lo = ul;
        }
        if uh < out.hi {
            out.hi = uh;
        }
    }
    out
}

/// One inequality `α u + β x ≤ h` of a stage LP in u = s̈ and x = ṡ² (docs/equations.md §6.5).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub alpha: f64,
    pub beta: f64,
    pub h: f64,
}

impl Row {
    pub const fn new(alpha: f64, beta: f64, h: f64) -> Row {
        Row { alpha, beta, h }
    }

    /// `α u + β x − h`: positive when the row is violated.
    pub fn residual(&self, u: f64, x: f64) -> f64 {
        self.alpha * u + self.beta * x - self.h
    }

    /// The normalisation `max(|α|, |β|)` of docs/equations.md §6.5.
    fn norm(&self) -> f64 {
        self.alpha.abs().max(self.beta.abs())
    }

    fn is_finite(&self) -> bool {
        self.alpha.is_finite() && self.beta.is_finite() && !self.h.is_nan()
    }
}

/// A closed interval `[lo, hi]` of x, empty when `lo > hi`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct XInterval {
    pub lo: f64,
    pub hi: f64,
}

impl XInterval {
    /// The empty interval `[+∞, −∞]`.
    pub const EMPTY: XInterval = XInterval {
        lo: f64::INFINITY,
        hi: f64::NEG_INFINITY,
    };

    /// True when `lo > hi` (or a bound is NaN).
    pub fn is_empty(&self) -> bool {
        self.lo > self.hi || self.lo.is_nan() || self.hi.is_nan()
    }
}

/// Slack allowed on `0 ≤ d` for a row without x (and without u) before it counts as infeasible.
fn zero_row_infeasible(d: f64, scale: f64) -> bool {
    d < -EPS_ZERO * scale
}

/// The exact projection onto x of `{(u, x) : α_k u + β_k x ≤ h_k for all k}` by Fourier–Motzkin
/// elimination of u (docs/equations.md §6.6, without the final `max(0, ·)`: add the row `(0, −1, 0)` for
/// x ≥ 0).
///
/// - Rows with `|α| ≤ 1e-12 · max(|α|, |β|)` ([`EPS_ZERO`]) are the Z rows; each bounds x directly.
/// - Each pair (p, n) with α_p > 0 > α_n gives `(β_n α_p − β_p α_n) x ≤ h_n α_p − h_p α_n`. The sign of the
///   second product is the sign rule of docs/equations.md §6.6.
/// - A pair or a Z row with a (relatively) zero x coefficient and a negative right-hand side, a row with a
///   non-finite coefficient, or crossing bounds give an empty result.
///
/// The rows need not be normalised: a positive row scaling does not change any bound. O(m²), no
/// allocation.
pub fn project_x(rows: &[Row]) -> XInterval {
    project_x_split(rows, rows, rows)
}

/// The class of a row in the Fourier–Motzkin split (docs/equations.md §6.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Class {
    /// α > ε·max(|α|, |β|).
    Pos,
    /// α < −ε·max(|α|, |β|).
    Neg,
    /// |α| ≤ ε·max(|α|, |β|): a bound on x alone.
    Zero,
}

impl Row {
    pub(crate) fn class(&self) -> Class {
        let e = EPS_ZERO * self.norm();
        if self.alpha > e {
            Class::Pos
        } else if self.alpha < -e {
            Class::Neg
        } else {
            Class::Zero
        }
    }
}

/// [`project_x`] on rows already split: the P rows are taken from `pos`, the N rows from `neg` and the Z rows
/// from `zero` (rows of another class in a slice are ignored, so one slice may be passed three times).
pub(crate) fn project_x_split(pos: &[Row], neg: &[Row], zero: &[Row]) -> XInterval {
    let mut lo = f64::NEG_INFINITY;
    let mut hi = f64::INFINITY;
    // Fold `g x ≤ d`; the thresholds are relative to `gscale` and `dscale`.
    let mut fold = |g: f64, d: f64, gscale: f64, dscale: f64| -> bool {
        if g.abs() <= EPS_ZERO * gscale {
            !zero_row_infeasible(d, dscale)
        } else {
            let v = d / g;
            if g > 0.0 {
                if v < hi {
                    hi = v;
                }
            } else if v > lo {
                lo = v;
            }
            true
        }
    };
    for set in [pos, neg, zero] {
        if set.iter().any(|r| !r.is_finite()) {
            return XInterval::EMPTY;
        }
    }
    for r in zero {
        let n = r.norm();
        if r.class() == Class::Zero && !fold(r.beta, r.h, n, n.max(r.h.abs())) {
            return XInterval::EMPTY;
        }
    }
    for p in pos {
        if p.class() != Class::Pos {
            continue;
        }
        let np = p.norm();
        for n in neg {
            if n.class() != Class::Neg {
                continue;
            }
            let g = n.beta * p.alpha - p.beta * n.alpha;
            let (d1, d2) = (n.h * p.alpha, p.h * n.alpha);
            if !fold(g, d1 - d2, np * n.norm(), d1.abs().max(d2.abs())) {
                return XInterval::EMPTY;
            }
        }
    }
    if lo > hi {
        XInterval::EMPTY
    } else {
        XInterval { lo, hi }
    }
}

/// The interval of u for a fixed x on the rows `α u + β x ≤ h` (docs/equations.md §6.8: "every row with
/// α ≠ 0 bounds u given x = x_i"). `hi` is the largest and `lo` the smallest feasible u; either may be
/// infinite (u unbounded). Z rows (|α| ≤ 1e-12 · max(|α|, |β|)) do not bound u; if one is violated at this x
/// by more than 1e-9 relative, [`Interval::independent_violation`] is set. A non-finite row or a NaN x gives
/// an empty interval. No allocation.
pub fn u_range_at(rows: &[Row], x: f64) -> Interval {
    let mut out = Interval::FULL;
    if x.is_nan() {
        out.lo = f64::INFINITY;
        out.hi = f64::NEG_INFINITY;
        return out;
    }
    for r in rows {
        if !r.is_finite() {
            out.lo = f64::INFINITY;
            out.hi = f64::NEG_INFINITY;
            return out;
        }
        let n = r.norm();
        let rhs = r.h - r.beta * x;
        if r.alpha.abs() <= EPS_ZERO * n {
            if rhs < -EPS_SKIP * r.h.abs().max((r.beta * x).abs()) {
                out.independent_violation = true;
            }
            continue;
        }
        let v = rhs / r.alpha;
        if r.alpha > 0.0 {
            if v < out.hi {
                out.hi = v;
            }
        } else if v > out.lo {
            out.lo = v;
        }
    }
    out
}

/// The largest u with every row satisfied at this x, or `None` when there is none (empty, or a violated
/// u-independent row). `Some(+∞)` when u is unbounded above.
pub fn u_max_at(rows: &[Row], x: f64) -> Option<f64> {
    let r = u_range_at(rows, x);
    (!r.is_empty() && !r.independent_violation).then_some(r.hi)
}

/// The smallest u with every row satisfied at this x; see [`u_max_at`].
pub fn u_min_at(rows: &[Row], x: f64) -> Option<f64> {
    let r = u_range_at(rows, x);
    (!r.is_empty() && !r.independent_violation).then_some(r.lo)
}
