//! Levenberg–Marquardt numerical inverse kinematics, and the joint path q̂_d(s) of a pose path.
//!
//! The step is Δq = (JᵀJ + (λE + λ_min) I)⁻¹ Jᵀ e with e = [p_d − p; log(R_d Rᵀ)] (base frame) and
//! E = ½ eᵀe, the error-scaled damping of Chan & Lawrence used by the Robotics Toolbox's `ik_LM`, which the
//! paper used. A step that does not lower E is rejected and λ grows. Joints are projected into their limits
//! after every step.
//!
//! **Redundancy.** The arm has one redundant degree of freedom. By default ([`Redundancy::MinimalMotion`]) the
//! damped steps start from the previous sample, so the solution moves as little as possible in joint space
//! from the seed: the start configuration chooses the redundant degree of freedom for the whole path.
//! [`Redundancy::Posture`] adds a nullspace step toward a preferred posture.

use crate::model::{forward_kinematics, tcp_jacobian, Data, Matrix7, Model, Pose, Vector7, NJ};
use crate::options::within;
use crate::path::{log_so3, PosePath};
use crate::spline::CubicSpline;
use nalgebra::{Matrix6, Vector6};
use serde::{Deserialize, Serialize};

/// How the redundant degree of freedom is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Redundancy {
    /// Continue from the previous sample with minimal joint motion (the seed fixes the redundancy).
    #[default]
    MinimalMotion,
    /// Pull toward a preferred posture in the nullspace of the Jacobian with the given gain (0..1 per step).
    Posture { q: [f64; NJ], gain: f64 },
}

/// The largest number of IK samples a joint path takes (they are allocated up front: a larger number is a
/// typo, and one beyond the address space a panic).
pub const MAX_IK_SAMPLES: usize = 1_000_000;
/// The most Newton iterations per IK sample (more is a typo, and a planner that never ends on an unreachable
/// path).
pub const MAX_IK_ITERATIONS: usize = 100_000;

/// Settings of the IK solver and of the joint path.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IkConfig {
    /// Number of IK samples along the path, s_k = k/(samples − 1).
    pub samples: usize,
    /// Iteration limit per sample.
    pub max_iterations: usize,
    /// Required position residual (m).
    pub tol_position: f64,
    /// Required orientation residual (rad).
    pub tol_orientation: f64,
    /// λ of the error-scaled damping λE.
    pub lambda: f64,
    /// Floor of the damping, keeps the step defined at singularities.
    pub lambda_min: f64,
    /// Largest allowed change of any joint between neighbouring samples (rad).
    pub max_jump: f64,
    pub redundancy: Redundancy,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            samples: 201,
            max_iterations: 200,
            tol_position: 1e-6,
            tol_orientation: 1e-6,
            lambda: 0.1,
            lambda_min: 1e-9,
            max_jump: 0.2,
            redundancy: Redundancy::MinimalMotion,
        }
    }
}

/// An IK failure, naming the path coordinate where it happened.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    #[error("inverse kinematics failed at s = {s:.4}: pose unreachable (residual {position:.3e} m, {orientation:.3e} rad after {iterations} iterations)")]
    Unreachable {
        s: f64,
        position: f64,
        orientation: f64,
        iterations: usize,
    },
    #[error("inverse kinematics at s = {s:.4}: joint {joint} at its limit ({value:.4} rad) and the pose is not reached (residual {position:.3e} m, {orientation:.3e} rad)")]
    JointLimit {
        s: f64,
        joint: usize,
        value: f64,
        position: f64,
        orientation: f64,
    },
    #[error("inverse kinematics: joint {joint} jumps by {delta:.3} rad between s = {s_prev:.4} and s = {s:.4} (more than {max_jump} rad): the solution changed branch")]
    Jump {
        s_prev: f64,
        s: f64,
        joint: usize,
        delta: f64,
        max_jump: f64,
    },
    #[error("inverse kinematics: the seed is invalid: {0}")]
    Seed(String),
    #[error("inverse kinematics: the joint spline: {0}")]
    Spline(#[from] crate::spline::SplineError),
    #[error("inverse kinematics: {0}")]
    Config(String),
}

/// A converged IK solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolution {
    pub q: Vector7,
    pub iterations: usize,
    pub position_residual: f64,
    pub orientation_residual: f64,
}

fn pose_error(target: &Pose, pose: &Pose) -> Vector6<f64> {
    let dp = target.p - pose.p;
    let dr = log_so3(&(target.r * pose.r.transpose()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

fn project(model: &Model, q: &mut Vector7) {
    for i in 0..NJ {
        q[i] = q[i].clamp(model.limits.q_min[i], model.limits.q_max[i]);
    }
}

/// Damped LM iterations from `q` until the residual is far below the tolerances or no step helps.
/// Returns (q, error, iterations).
fn lm(
    model: &Model,
    data: &mut Data,
    target: &Pose,
    mut q: Vector7,
    cfg: &IkConfig,
) -> (Vector7, Vector6<f64>, usize) {
    project(model, &mut q);
    let mut e = pose_error(target, &forward_kinematics(model, data, &q));
    let mut energy = 0.5 * e.norm_squared();
    let mut lambda = cfg.lambda;
    // Converge well below the required residuals, so the check after the loop has margin.
    let goal_p = cfg.tol_position * 1e-3;
    let goal_r = cfg.tol_orientation * 1e-3;
    let mut iterations = 0;
    while iterations < cfg.max_iterations {
        if e.fixed_rows::<3>(0).norm() <= goal_p && e.fixed_rows::<3>(3).norm() <= goal_r {
            break;
        }
        iterations += 1;
        let j = tcp_jacobian(model, data, &q);
        let a: Matrix7 =
            j.transpose() * j + Matrix7::identity() * (lambda * energy + cfg.lambda_min);
        let Some(chol) = a.cholesky() else { break };
        let mut q_new = q + chol.solve(&(j.transpose() * e));
        project(model, &mut q_new);
        let e_new = pose_error(target, &forward_kinematics(model, data, &q_new));
        let energy_new = 0.5 * e_new.norm_squared();
        if energy_new < energy {
            q = q_new;
            e = e_new;
            energy = energy_new;
            lambda = (lambda * 0.5).max(1e-6);
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    (q, e, iterations)
}

/// Solves for q with TCP pose `target`, starting at `seed`. `s` only labels errors.
pub fn solve(
    model: &Model,
    data: &mut Data,
    target: &Pose,
    seed: &Vector7,
    cfg: &IkConfig,
    s: f64,
) -> Result<IkSolution, IkError> {
    let (mut q, mut e, mut iterations) = lm(model, data, target, *seed, cfg);
    if let Redundancy::Posture { q: qp, gain } = cfg.redundancy {
        // A few nullspace steps toward the preferred posture, each followed by LM to return onto the pose.
        for _ in 0..3 {
            let j = tcp_jacobian(model, data, &q);
            let jjt: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * 1e-9;
            let Some(c6) = jjt.cholesky() else { break };
            let toward = (Vector7::from(qp) - q) * gain;
            let step = toward - j.transpose() * c6.solve(&(j * toward));
            let (q2, e2, it2) = lm(model, data, target, q + step, cfg);
            iterations += it2;
            q = q2;
            e = e2;
        }
    }
    let (ep, er) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
    if ep <= cfg.tol_position && er <= cfg.tol_orientation {
        return Ok(IkSolution {
            q,
            iterations,
            position_residual: ep,
            orientation_residual: er,
        });
    }
    let at_limit = (0..NJ).find(|&i| {
        let span = (model.limits.q_max[i] - model.limits.q_min[i]).max(1.0);
        (q[i] - model.limits.q_min[i]).abs() < 1e-9 * span
            || (q[i] - model.limits.q_max[i]).abs() < 1e-9 * span
    });
    Err(match at_limit {
        Some(i) => IkError::JointLimit {
            s,
            joint: i + 1,
            value: q[i],
            position: ep,
            orientation: er,
        },
        None => IkError::Unreachable {
            s,
            position: ep,
            orientation: er,
            iterations,
        },
    })
}

/// The joint path q̂_d(s): IK samples along a pose path and the not-a-knot cubic spline through them.
#[derive(Clone, Debug)]
pub struct JointPath {
    pub spline: CubicSpline<NJ>,
    /// Worst residuals over the samples.
    pub max_position_residual: f64,
    pub max_orientation_residual: f64,
    /// Total LM iterations over all samples.
    pub iterations: usize,
}

/// q̂_d, q̂_d', q̂_d'' at one s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointPathPoint {
    pub q: Vector7,
    pub dq: Vector7,
    pub ddq: Vector7,
}

impl JointPath {
    /// Solves IK at `cfg.samples` points of `path`, warm-started sample to sample from `seed` at s = 0.
    pub fn from_path(
        model: &Model,
        path: &dyn PosePath,
        seed: &Vector7,
        cfg: &IkConfig,
    ) -> Result<JointPath, IkError> {
        within("samples", cfg.samples, 2, MAX_IK_SAMPLES).map_err(IkError::Config)?;
        within("max_iterations", cfg.max_iterations, 0, MAX_IK_ITERATIONS)
            .map_err(IkError::Config)?;
        if seed.iter().any(|x| !x.is_finite()) {
            return Err(IkError::Seed(format!("not finite: {:?}", seed.as_slice())));
        }
        if let Some((i, v)) = model.first_outside_limits(seed) {
            return Err(IkError::Seed(format!(
                "joint {} = {v} is outside its limits [{}, {}]",
                i + 1,
                model.limits.q_min[i],
                model.limits.q_max[i]
            )));
        }
        let mut data = Data::new();
        let n = cfg.samples;
        let mut knots = Vec::with_capacity(n);
        let mut qs: Vec<Vector7> = Vec::with_capacity(n);
        let (mut max_p, mut max_r, mut iters) = (0.0f64, 0.0f64, 0);
        let mut prev = *seed;
        for k in 0..n {
            let s = k as f64 / (n - 1) as f64;
            let pt = path.eval(s);
            let target = Pose { r: pt.r, p: pt.p };
            let sol = solve(model, &mut data, &target, &prev, cfg, s)?;
            if k > 0 {
                let d = sol.q - prev;
                if let Some(i) = (0..NJ).max_by(|&a, &b| d[a].abs().total_cmp(&d[b].abs())) {
                    if d[i].abs() > cfg.max_jump {
                        return Err(IkError::Jump {
                            s_prev: knots[k - 1],
                            s,
                            joint: i + 1,
                            delta: d[i].abs(),
                            max_jump: cfg.max_jump,
                        });
                    }
                }
            }
            max_p = max_p.max(sol.position_residual);
            max_r = max_r.max(sol.orientation_residual);
            iters += sol.iterations;
            prev = sol.q;
            knots.push(s);
            qs.push(sol.q);
        }
        let spline = CubicSpline::new(&knots, &qs)?;
        Ok(JointPath {
            spline,
            max_position_residual: max_p,
            max_orientation_residual: max_r,
            iterations: iters,
        })
    }

    /// q̂_d(s), q̂_d'(s), q̂_d''(s).
    pub fn eval(&self, s: f64) -> JointPathPoint {
        let p = self.spline.eval(s);
        JointPathPoint {
            q: p.y,
            dq: p.dy,
            ddq: p.ddy,
        }
    }

    /// The IK samples (s_k, q_k).
    pub fn samples(&self) -> (&[f64], &[Vector7]) {
        (self.spline.knots(), self.spline.values())
    }
}
