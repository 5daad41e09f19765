//! Time-optimal path parameterization (TOPP) by reachability analysis (TOPP-RA, Pham & Pham 2018), with
//! every stage LP solved exactly by two-variable Fourier–Motzkin elimination (docs/equations.md §6).
//!
//! Along a joint path q(s), s ∈ [0, 1], the constraints are linear in u = s̈ and x = ṡ²:
//! `lo ≤ a(s) u + b(s) x + c(s) ≤ hi` (joint torques: a = B q', b = B q'' + C(q, q') q', c = g; docs/equations.md §6.1),
//! with dx/ds = 2u.
//!
//! - [`lp`]: the 1-D interval of u ([`interval`], shared with the online s̈ bounds of docs/equations.md §4.1), the exact
//!   projection onto x ([`project_x`]) and the u-range at a fixed x ([`u_range_at`]);
//! - [`ToppProblem`]: grid, per-point rows, speed bounds, [`Scheme`], start and end speeds; the torque
//!   coefficients of the Panda model by three RNEA calls per point ([`torque_coefficients`]);
//! - [`solve`]: backward pass of controllable sets, greedy forward pass (docs/equations.md §6.7–6.8);
//! - [`Profile`]: nodes (s_i, ṡ_i²), s̈ per interval, T_nom, and the lookup ṡ_r(s), s̈_r(s) of docs/equations.md §6.9
//!   ([`ProfileCursor`] caches the segment);
//! - [`toy`]: a closed-form two-link arm and a double integrator, for tests and the toppra cross-check;
//!   [`dump`] writes a problem and its solution as JSON.

pub mod lp;
mod problem;
mod profile;
mod solve;
pub mod toy;

pub use lp::{
    interval, interval_with_skip, project_x, u_max_at, u_min_at, u_range_at, Interval, Row,
    XInterval, EPS_SKIP,
};
pub use problem::{torque_coefficients, Scheme, Stage, ToppProblem, TorqueCoefficients};
pub use profile::{grid_segment, Profile, ProfileCursor};
pub use solve::solve;

/// An error of problem set-up or of the solve. Each message names what is wrong and where.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ToppError {
    #[error("the TOPP grid needs at least 2 points, got {len}")]
    GridTooShort { len: usize },
    #[error("the TOPP grid is not finite at point {index}: s = {value}")]
    GridNotFinite { index: usize, value: f64 },
    #[error(
        "the TOPP grid is not strictly increasing at point {index}: s = {value} follows s = {prev}"
    )]
    GridNotIncreasing { index: usize, prev: f64, value: f64 },
    #[error("the TOPP problem has {stages} stages for {points} grid points")]
    StageCount { stages: usize, points: usize },
    #[error("{what}: expected {expected} entries, got {got}")]
    Dimension {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error(
        "grid point {index} (s = {s}): the row arrays differ in length (a {a}, b {b}, c {c}, lo {lo}, hi {hi})"
    )]
    RowLengths {
        index: usize,
        s: f64,
        a: usize,
        b: usize,
        c: usize,
        lo: usize,
        hi: usize,
    },
    #[error("grid point {index} (s = {s}), row {row}: coefficient {what} is not finite ({value})")]
    NotFinite {
        index: usize,
        s: f64,
        row: usize,
        what: &'static str,
        value: f64,
    },
    #[error("grid point {index} (s = {s}), row {row}: bounds [{lo}, {hi}] are NaN, crossed or the wrong infinity")]
    BadBound {
        index: usize,
        s: f64,
        row: usize,
        lo: f64,
        hi: f64,
    },
    #[error("grid point {index} (s = {s}): the speed bound x_max = {value} must be ≥ 0")]
    BadXMax { index: usize, s: f64, value: f64 },
    #[error("the {which} speed must be finite and ≥ 0, got {value}")]
    BadSpeed { which: &'static str, value: f64 },
    #[error(
        "path is not traversable: the controllable set is empty at s = {s:.4} (grid point {index})"
    )]
    Infeasible { s: f64, index: usize },
    #[error("the end speed ṡ_N = {sdot} exceeds the speed limit {max} at the last grid point")]
    EndSpeedTooHigh { sdot: f64, max: f64 },
    #[error(
        "the start speed ṡ_0 = {sdot} is not controllable: from s_0 the end can be reached only with ṡ_0 in [{lo}, {hi}]"
    )]
    StartNotControllable { sdot: f64, lo: f64, hi: f64 },
    #[error(
        "the profile is unbounded at s = {s:.4} (grid point {index}): no row bounds s̈ from above"
    )]
    Unbounded { s: f64, index: usize },
    #[error("numerical failure of the forward pass at s = {s:.4} (grid point {index}): no admissible s̈ at a controllable ṡ")]
    ForwardPass { s: f64, index: usize },
}

/// The problem and its solution as one JSON value, for cross-checks (e.g. against the Python package
/// `toppra`): `{"problem": {grid, stages: [{a, b, c, lo, hi, x_max}], scheme, sdot_start, sdot_end},
/// "profile": {s, x, u, controllable}, "sdot": [...], "times": [...], "t_nom": T}`. Infinite bounds are
/// written as `null` (lo: −∞; hi, x_max: +∞). Callers may insert more keys into the returned object.
pub fn dump(
    problem: &ToppProblem,
    profile: &Profile,
) -> Result<serde_json::Value, serde_json::Error> {
    Ok(serde_json::json!({
        "problem": serde_json::to_value(problem)?,
        "profile": serde_json::to_value(profile)?,
        "sdot": profile.sdot(),
        "times": profile.times(),
        "t_nom": profile.t_nom(),
    }))
}
