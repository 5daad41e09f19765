//! The discretized TOPP problem: a grid and, at each grid point, linear rows in (u, x) = (s̈, ṡ²)
//! (docs/equations.md §6.1).

use super::ToppError;
use crate::model::{rnea, Data, Model, Vector7};
use serde::{Deserialize, Serialize};

/// Where the constraints of interval i act (docs/equations.md §6.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Scheme {
    /// At s_i only, with (u_i, x_i).
    #[default]
    #[serde(alias = "collocation")]
    Collocation,
    /// At s_i with (u_i, x_i) and at s_{i+1} with (u_i, x_i + 2Δ_i u_i), as toppra's `Interpolation`.
    #[serde(alias = "interpolation")]
    Interpolation,
}

/// The constraints at one grid point: rows `lo_k ≤ a_k u + b_k x + c_k ≤ hi_k` (a bound may be ±∞) and
/// the speed bound `x ≤ x_max` (+∞ for none).
///
/// In JSON an infinite number is written as `null`: `lo` null is −∞, `hi` and `x_max` null are +∞.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stage {
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub c: Vec<f64>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub x_max: f64,
}

impl Default for Stage {
    fn default() -> Self {
        Stage {
            a: Vec::new(),
            b: Vec::new(),
            c: Vec::new(),
            lo: Vec::new(),
            hi: Vec::new(),
            x_max: f64::INFINITY,
        }
    }
}

impl Stage {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// Appends the row `lo ≤ a u + b x + c ≤ hi`.
    pub fn push(&mut self, a: f64, b: f64, c: f64, lo: f64, hi: f64) {
        self.a.push(a);
        self.b.push(b);
        self.c.push(c);
        self.lo.push(lo);
        self.hi.push(hi);
    }

    /// The value `a_k u + b_k x + c_k` of row k.
    pub fn value(&self, k: usize, u: f64, x: f64) -> f64 {
        self.a[k] * u + self.b[k] * x + self.c[k]
    }

    /// The largest violation of the rows at (u, x), relative to `max(1, |lo_k|, |hi_k|)` over the finite
    /// bounds; 0 when every row holds.
    pub fn max_relative_violation(&self, u: f64, x: f64) -> f64 {
        let mut worst: f64 = 0.0;
        for k in 0..self.len() {
            let v = self.value(k, u, x);
            let f = |t: f64| if t.is_finite() { t.abs() } else { 0.0 };
            let scale = 1f64.max(f(self.lo[k])).max(f(self.hi[k]));
            worst = worst
                .max((self.lo[k] - v) / scale)
                .max((v - self.hi[k]) / scale);
        }
        worst
    }
}

/// A TOPP problem: the grid `s_0 < … < s_N` (normally 0 and 1 at the ends), one [`Stage`] per grid point,
/// the discretization scheme and the start and end speeds ṡ_0, ṡ_N (rest to rest by default).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ToppProblem {
    pub grid: Vec<f64>,
    pub stages: Vec<Stage>,
    pub scheme: Scheme,
    pub sdot_start: f64,
    pub sdot_end: f64,
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), ToppError> {
    if expected == got {
        Ok(())
    } else {
        Err(ToppError::Dimension {
            what,
            expected,
            got,
        })
    }
}

impl ToppProblem {
    /// A problem on `grid` without constraints: collocation, rest to rest. The grid is checked by
    /// [`ToppProblem::validate`] (and by `solve`), not here.
    pub fn new(grid: Vec<f64>) -> ToppProblem {
        let n = grid.len();
        ToppProblem {
            grid,
            stages: vec![Stage::default(); n],
            scheme: Scheme::Collocation,
            sdot_start: 0.0,
            sdot_end: 0.0,
        }
    }

    /// The uniform grid `s_i = i/n`, i = 0..=n.
    pub fn uniform_grid(n: usize) -> Vec<f64> {
        let n = n.max(1);
        (0..=n).map(|i| i as f64 / n as f64).collect()
    }

    /// Joint-torque rows `τ_min ≤ a u + b x + c ≤ τ_max` (docs/equations.md §6.1) on `grid`: `a[i]`, `b[i]`, `c[i]` hold
    /// one entry per joint at grid point i (any number of joints; `Vector7`, `Vec<f64>` and arrays work).
    pub fn torque<V: AsRef<[f64]>>(
        grid: Vec<f64>,
        a: &[V],
        b: &[V],
        c: &[V],
        tau_min: &[f64],
        tau_max: &[f64],
    ) -> Result<ToppProblem, ToppError> {
        let mut p = ToppProblem::new(grid);
        p.add_linear_rows(a, b, c, tau_min, tau_max)?;
        Ok(p)
    }

    /// Sets the scheme.
    pub fn with_scheme(mut self, scheme: Scheme) -> ToppProblem {
        self.scheme = scheme;
        self
    }

    /// Sets the start and end speeds ṡ_0, ṡ_N.
    pub fn with_speeds(mut self, sdot_start: f64, sdot_end: f64) -> ToppProblem {
        self.sdot_start = sdot_start;
        self.sdot_end = sdot_end;
        self
    }

    /// Number of grid points N + 1.
    pub fn len(&self) -> usize {
        self.grid.len()
    }

    pub fn is_empty(&self) -> bool {
        self.grid.is_empty()
    }

    /// Appends, at every grid point i, the rows `lo_k ≤ a[i]_k u + b[i]_k x + c[i]_k ≤ hi_k` (the same
    /// bounds at every point).
    pub fn add_linear_rows<A: AsRef<[f64]>, B: AsRef<[f64]>, C: AsRef<[f64]>>(
        &mut self,
        a: &[A],
        b: &[B],
        c: &[C],
        lo: &[f64],
        hi: &[f64],
    ) -> Result<(), ToppError> {
        let n = self.grid.len();
        check_len("a (grid points)", n, a.len())?;
        check_len("b (grid points)", n, b.len())?;
        check_len("c (grid points)", n, c.len())?;
        let m = lo.len();
        check_len("upper bounds (rows)", m, hi.len())?;
        for i in 0..n {
            let (ai, bi, ci) = (a[i].as_ref(), b[i].as_ref(), c[i].as_ref());
            check_len("a (rows)", m, ai.len())?;
            check_len("b (rows)", m, bi.len())?;
            check_len("c (rows)", m, ci.len())?;
            let st = &mut self.stages[i];
            for k in 0..m {
                st.push(ai[k], bi[k], ci[k], lo[k], hi[k]);
            }
        }
        Ok(())
    }

    /// Joint-velocity limits |q'_k ṡ| ≤ q̇max_k as `x_i ≤ min_k (q̇max_k / |q'_k|)²` (docs/equations.md §6.3); joints
    /// with q'_k = 0 give no bound. Tightens any bound already set.
    pub fn add_velocity_limits<V: AsRef<[f64]>>(
        &mut self,
        dq: &[V],
        qd_max: &[f64],
    ) -> Result<(), ToppError> {
        check_len("dq (grid points)", self.grid.len(), dq.len())?;
        for (st, d) in self.stages.iter_mut().zip(dq) {
            let d = d.as_ref();
            check_len("dq (joints)", qd_max.len(), d.len())?;
            for (&dk, &vk) in d.iter().zip(qd_max) {
                if dk != 0.0 {
                    let xm = (vk / dk).powi(2);
                    if xm < st.x_max {
                        st.x_max = xm;
                    }
                }
            }
        }
        Ok(())
    }

    /// Joint-acceleration rows `−q̈max_k ≤ q'_k u + q''_k x ≤ q̈max_k` (docs/equations.md §6.3).
    pub fn add_acceleration_limits<V: AsRef<[f64]>>(
        &mut self,
        dq: &[V],
        ddq: &[V],
        qdd_max: &[f64],
    ) -> Result<(), ToppError> {
        let zeros = vec![0.0; qdd_max.len()];
        let zero_rows = vec![zeros.as_slice(); self.grid.len()];
        let lo: Vec<f64> = qdd_max.iter().map(|v| -v).collect();
        self.add_linear_rows(dq, ddq, &zero_rows, &lo, qdd_max)
    }

    /// Checks the grid (at least 2 finite, strictly increasing points), the stage count, the row lengths,
    /// every coefficient and bound, and the speeds. `solve` calls it first.
    pub fn validate(&self) -> Result<(), ToppError> {
        let g = &self.grid;
        if g.len() < 2 {
            return Err(ToppError::GridTooShort { len: g.len() });
        }
        for (i, &s) in g.iter().enumerate() {
            if !s.is_finite() {
                return Err(ToppError::GridNotFinite { index: i, value: s });
            }
            if i > 0 && s <= g[i - 1] {
                return Err(ToppError::GridNotIncreasing {
                    index: i,
                    prev: g[i - 1],
                    value: s,
                });
            }
        }
        if self.stages.len() != g.len() {
            return Err(ToppError::StageCount {
                stages: self.stages.len(),
                points: g.len(),
            });
        }
        for (i, st) in self.stages.iter().enumerate() {
            let s = g[i];
            let m = st.a.len();
            if [st.b.len(), st.c.len(), st.lo.len(), st.hi.len()] != [m; 4] {
                return Err(ToppError::RowLengths {
                    index: i,
                    s,
                    a: m,
                    b: st.b.len(),
                    c: st.c.len(),
                    lo: st.lo.len(),
                    hi: st.hi.len(),
                });
            }
            for k in 0..m {
                for (what, v) in [("a", st.a[k]), ("b", st.b[k]), ("c", st.c[k])] {
                    if !v.is_finite() {
                        return Err(ToppError::NotFinite {
                            index: i,
                            s,
                            row: k,
                            what,
                            value: v,
                        });
                    }
                }
                let (l, h) = (st.lo[k], st.hi[k]);
                if l.is_nan() || h.is_nan() || l == f64::INFINITY || h == f64::NEG_INFINITY || l > h
                {
                    return Err(ToppError::BadBound {
                        index: i,
                        s,
                        row: k,
                        lo: l,
                        hi: h,
                    });
                }
            }
            if st.x_max.is_nan() || st.x_max < 0.0 {
                return Err(ToppError::BadXMax {
                    index: i,
                    s,
                    value: st.x_max,
                });
            }
        }
        for (which, v) in [("start", self.sdot_start), ("end", self.sdot_end)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ToppError::BadSpeed { which, value: v });
            }
        }
        Ok(())
    }
}

/// The joint-torque coefficients `τ = a s̈ + b ṡ² + c` along a joint path (docs/equations.md §6.2), one entry per grid
/// point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TorqueCoefficients {
    pub a: Vec<Vector7>,
    pub b: Vec<Vector7>,
    pub c: Vec<Vector7>,
}

/// The torque coefficients of the joint path (q, q', q'') by three RNEA calls per grid point (docs/equations.md §6.2):
/// `c = ID(q, 0, 0)`, `a = ID(q, 0, q') − c`, `b = ID(q, q', q'') − c`. The three slices must have the same
/// length. Friction is not included.
pub fn torque_coefficients(
    model: &Model,
    q: &[Vector7],
    dq: &[Vector7],
    ddq: &[Vector7],
) -> Result<TorqueCoefficients, ToppError> {
    check_len("dq (grid points)", q.len(), dq.len())?;
    check_len("ddq (grid points)", q.len(), ddq.len())?;
    let mut data = Data::new();
    let z = Vector7::zeros();
    let mut out = TorqueCoefficients {
        a: Vec::with_capacity(q.len()),
        b: Vec::with_capacity(q.len()),
        c: Vec::with_capacity(q.len()),
    };
    for ((q, dq), ddq) in q.iter().zip(dq).zip(ddq) {
        let c = rnea(model, &mut data, q, &z, &z);
        out.a.push(rnea(model, &mut data, q, &z, dq) - c);
        out.b.push(rnea(model, &mut data, q, dq, ddq) - c);
        out.c.push(c);
    }
    Ok(out)
}

impl ToppProblem {
    /// The torque-limited problem of the model along the joint path (q, q', q'') sampled on `grid`
    /// ([`torque_coefficients`] and the model's `tau_min`, `tau_max`), plus the model's joint-velocity limits
    /// when `velocity_limits` is set.
    pub fn from_joint_path(
        model: &Model,
        grid: Vec<f64>,
        q: &[Vector7],
        dq: &[Vector7],
        ddq: &[Vector7],
        velocity_limits: bool,
    ) -> Result<ToppProblem, ToppError> {
        let co = torque_coefficients(model, q, dq, ddq)?;
        let lim = &model.limits;
        let mut p = ToppProblem::torque(
            grid,
            &co.a,
            &co.b,
            &co.c,
            lim.tau_min.as_slice(),
            lim.tau_max.as_slice(),
        )?;
        if velocity_limits {
            p.add_velocity_limits(dq, lim.qd_max.as_slice())?;
        }
        Ok(p)
    }
}
