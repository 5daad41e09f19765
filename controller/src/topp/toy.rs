//! Closed-form test problems for TOPP: the double integrator (docs/equations.md §6.10) and a planar two-link
//! arm with point masses at the link tips under gravity (docs/equations.md §6.10). Both are written so that the
//! same problem can be rebuilt in Python with `toppra`: the arm's path is a cubic polynomial per joint, which a
//! not-a-knot cubic spline through [`CubicPath2::waypoints`] reproduces exactly.

use super::problem::{Scheme, ToppProblem};
use super::ToppError;
use serde::{Deserialize, Serialize};

/// Rows `−A ≤ s̈ ≤ A` at every point of `grid`: the double integrator. Rest to rest over [0, 1] its time is
/// T = 2√(1/A), with x(s) = 2A·min(s, 1 − s) (docs/equations.md §6.10).
pub fn double_integrator(grid: Vec<f64>, accel: f64, scheme: Scheme) -> ToppProblem {
    let mut p = ToppProblem::new(grid).with_scheme(scheme);
    for st in &mut p.stages {
        st.push(1.0, 0.0, 0.0, -accel, accel);
    }
    p
}

/// A planar arm in a vertical plane: joint 1 at the origin, link lengths l1, l2, point masses m1 at the tip of
/// link 1 and m2 at the tip of link 2, q measured from the horizontal, gravity g along −y.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TwoLinkArm {
    pub m1: f64,
    pub m2: f64,
    pub l1: f64,
    pub l2: f64,
    pub g: f64,
    pub tau_max: [f64; 2],
}

impl Default for TwoLinkArm {
    fn default() -> Self {
        TwoLinkArm {
            m1: 2.0,
            m2: 1.0,
            l1: 0.5,
            l2: 0.5,
            g: 9.81,
            tau_max: [40.0, 15.0],
        }
    }
}

impl TwoLinkArm {
    /// The mass matrix B(q).
    pub fn mass_matrix(&self, q: [f64; 2]) -> [[f64; 2]; 2] {
        let c2 = q[1].cos();
        let m2l2 = self.m2 * self.l2 * self.l2;
        let k = self.m2 * self.l1 * self.l2 * c2;
        let b11 = (self.m1 + self.m2) * self.l1 * self.l1 + m2l2 + 2.0 * k;
        let b12 = m2l2 + k;
        [[b11, b12], [b12, m2l2]]
    }

    /// The Coriolis and centrifugal torques C(q, q̇) q̇.
    pub fn coriolis(&self, q: [f64; 2], qd: [f64; 2]) -> [f64; 2] {
        let h = self.m2 * self.l1 * self.l2 * q[1].sin();
        [
            -h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
            h * qd[0] * qd[0],
        ]
    }

    /// The gravity torques g(q).
    pub fn gravity(&self, q: [f64; 2]) -> [f64; 2] {
        let c1 = q[0].cos();
        let c12 = (q[0] + q[1]).cos();
        let g2 = self.m2 * self.g * self.l2 * c12;
        [(self.m1 + self.m2) * self.g * self.l1 * c1 + g2, g2]
    }

    /// τ = B(q) q̈ + C(q, q̇) q̇ + g(q).
    pub fn inverse_dynamics(&self, q: [f64; 2], qd: [f64; 2], qdd: [f64; 2]) -> [f64; 2] {
        let b = self.mass_matrix(q);
        let c = self.coriolis(q, qd);
        let g = self.gravity(q);
        [
            b[0][0] * qdd[0] + b[0][1] * qdd[1] + c[0] + g[0],
            b[1][0] * qdd[0] + b[1][1] * qdd[1] + c[1] + g[1],
        ]
    }

    /// The TOPP coefficients in closed form (docs/equations.md §6.2): a = B q', b = B q'' + C(q, q') q', c = g.
    pub fn coefficients(&self, q: [f64; 2], dq: [f64; 2], ddq: [f64; 2]) -> [[f64; 2]; 3] {
        let bm = self.mass_matrix(q);
        let cq = self.coriolis(q, dq);
        let a = [
            bm[0][0] * dq[0] + bm[0][1] * dq[1],
            bm[1][0] * dq[0] + bm[1][1] * dq[1],
        ];
        let b = [
            bm[0][0] * ddq[0] + bm[0][1] * ddq[1] + cq[0],
            bm[1][0] * ddq[0] + bm[1][1] * ddq[1] + cq[1],
        ];
        [a, b, self.gravity(q)]
    }

    /// The torque-limited problem along `path` on `grid`, limits ±`tau_max`.
    pub fn problem(
        &self,
        path: &CubicPath2,
        grid: Vec<f64>,
        scheme: Scheme,
    ) -> Result<ToppProblem, ToppError> {
        let mut a = Vec::with_capacity(grid.len());
        let mut b = Vec::with_capacity(grid.len());
        let mut c = Vec::with_capacity(grid.len());
        for &s in &grid {
            let (q, dq, ddq) = path.eval(s);
            let [ai, bi, ci] = self.coefficients(q, dq, ddq);
            a.push(ai);
            b.push(bi);
            c.push(ci);
        }
        let lo = [-self.tau_max[0], -self.tau_max[1]];
        Ok(ToppProblem::torque(grid, &a, &b, &c, &lo, &self.tau_max)?.with_scheme(scheme))
    }
}

/// A joint path with a cubic polynomial per joint, `q_j(s) = Σ_k coef[j][k] s^k`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CubicPath2 {
    pub coef: [[f64; 4]; 2],
}

impl Default for CubicPath2 {
    /// q1 from 0 to 1.5 rad, q2 from 0.5 to −1 rad, neither monotone-free nor at rest at the ends:
    /// q1 = 1.5 s + 0.6 s² − 0.6 s³, q2 = 0.5 − 2.5 s + 1.5 s² − 0.5 s³.
    fn default() -> Self {
        CubicPath2 {
            coef: [[0.0, 1.5, 0.6, -0.6], [0.5, -2.5, 1.5, -0.5]],
        }
    }
}

impl CubicPath2 {
    /// (q, q', q'') at s.
    pub fn eval(&self, s: f64) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let f = |c: &[f64; 4]| {
            (
                c[0] + s * (c[1] + s * (c[2] + s * c[3])),
                c[1] + s * (2.0 * c[2] + s * 3.0 * c[3]),
                2.0 * c[2] + 6.0 * s * c[3],
            )
        };
        let (a, b) = (f(&self.coef[0]), f(&self.coef[1]));
        ([a.0, b.0], [a.1, b.1], [a.2, b.2])
    }

    /// The path with s reversed, q̃(s) = q(1 − s).
    pub fn reversed(&self) -> CubicPath2 {
        let r = |c: &[f64; 4]| {
            // q(1 − s) expanded in powers of s.
            [
                c[0] + c[1] + c[2] + c[3],
                -(c[1] + 2.0 * c[2] + 3.0 * c[3]),
                c[2] + 3.0 * c[3],
                -c[3],
            ]
        };
        CubicPath2 {
            coef: [r(&self.coef[0]), r(&self.coef[1])],
        }
    }

    /// Five waypoints (s, q) at s = 0, 0.25, 0.5, 0.75, 1; a not-a-knot cubic spline through them (toppra's
    /// `SplineInterpolator` default) is this path exactly.
    pub fn waypoints(&self) -> Vec<(f64, [f64; 2])> {
        (0..5)
            .map(|k| {
                let s = k as f64 / 4.0;
                (s, self.eval(s).0)
            })
            .collect()
    }
}
