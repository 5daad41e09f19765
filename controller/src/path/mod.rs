//! Desired pose paths H_d(s), s ∈ [0, 1] (eq. (5) of the paper), with the task frame {a} of §IV-A.
//!
//! A [`PosePath`] returns, at s, everything the controller and the planner need ([`PathPoint`]): the position
//! p_d and its s-derivatives, the orientation R_d with ω̄_d, ω̄_d' (R_d' = S(ω̄_d) R_d, base frame), and the
//! task frame R_a with ω̄_a, ω̄_a' (docs/equations.md §2.1). Paths are described in TOML ([`PathDescription`]).

mod orientation;
mod pose_spline;

pub use orientation::{
    exp_so3, log_so3, skew, ElementaryRotation, OrientationDescription, OrientationError,
};
pub use pose_spline::{PoseSpline, PoseSplineError};

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The desired pose and task frame at one s, with s-derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPoint {
    /// p_d(s) (m, base frame).
    pub p: Vector3<f64>,
    /// p_d'(s).
    pub dp: Vector3<f64>,
    /// p_d''(s).
    pub ddp: Vector3<f64>,
    /// R_d(s).
    pub r: Matrix3<f64>,
    /// ω̄_d(s), with R_d' = S(ω̄_d) R_d.
    pub w: Vector3<f64>,
    /// ω̄_d'(s).
    pub dw: Vector3<f64>,
    /// R_a(s), the task frame.
    pub ra: Matrix3<f64>,
    /// ω̄_a(s), with R_a' = S(ω̄_a) R_a.
    pub wa: Vector3<f64>,
    /// ω̄_a'(s).
    pub dwa: Vector3<f64>,
}

/// A desired pose path on s ∈ [0, 1]. Evaluation must not allocate: the controller calls it every tick.
pub trait PosePath: Send + Sync + std::fmt::Debug {
    /// The path at s; s outside [0, 1] is clamped.
    fn eval(&self, s: f64) -> PathPoint;
}

/// The paper's circle (§VI): centre c, radius ρ, in the plane spanned by unit axes u, v (normal n = u × v),
/// p_d(s) = c + ρ (cos 2πs u + sin 2πs v), constant orientation R_d, and a task frame turning with the
/// circle: R_a(s) = rot(n, 2πs) · [u v n].
#[derive(Clone, Debug, PartialEq)]
pub struct Circle {
    pub center: Vector3<f64>,
    pub radius: f64,
    pub u: Vector3<f64>,
    pub v: Vector3<f64>,
    pub orientation: Matrix3<f64>,
}

impl PosePath for Circle {
    fn eval(&self, s: f64) -> PathPoint {
        let s = clamp01(s);
        let th = 2.0 * PI * s;
        let (sn, cs) = th.sin_cos();
        let n = self.u.cross(&self.v);
        let k = 2.0 * PI;
        let radial = self.u * cs + self.v * sn;
        let tangent = -self.u * sn + self.v * cs;
        let ra0 = Matrix3::from_columns(&[self.u, self.v, n]);
        let ra = rotation_about(&n, th) * ra0;
        PathPoint {
            p: self.center + radial * self.radius,
            dp: tangent * (self.radius * k),
            ddp: -radial * (self.radius * k * k),
            r: self.orientation,
            w: Vector3::zeros(),
            dw: Vector3::zeros(),
            ra,
            wa: n * k,
            dwa: Vector3::zeros(),
        }
    }
}

/// A straight line from `from` to `to` with the orientation turning uniformly (geodesic) from `r_from` to
/// `r_to`; the task frame is the base frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    pub from: Vector3<f64>,
    pub to: Vector3<f64>,
    pub r_from: Matrix3<f64>,
    pub r_to: Matrix3<f64>,
}

impl PosePath for Line {
    fn eval(&self, s: f64) -> PathPoint {
        let s = clamp01(s);
        // R_d(s) = exp(S(s φ)) R_from with φ = log(R_to R_fromᵀ) in the base frame: ω̄_d = φ, constant.
        let phi = log_so3(&(self.r_to * self.r_from.transpose()));
        PathPoint {
            p: self.from + (self.to - self.from) * s,
            dp: self.to - self.from,
            ddp: Vector3::zeros(),
            r: exp_so3(&(phi * s)) * self.r_from,
            w: phi,
            dw: Vector3::zeros(),
            ra: Matrix3::identity(),
            wa: Vector3::zeros(),
            dwa: Vector3::zeros(),
        }
    }
}

/// Rotation by angle `a` about the unit axis `n`.
pub fn rotation_about(n: &Vector3<f64>, a: f64) -> Matrix3<f64> {
    exp_so3(&(n * a))
}

pub(crate) fn clamp01(s: f64) -> f64 {
    if s.is_nan() {
        0.0
    } else {
        s.clamp(0.0, 1.0)
    }
}

/// An error in a path description.
#[derive(Debug, thiserror::Error)]
pub enum PathError {
    #[error("path {file}: {message}")]
    Parse { file: String, message: String },
    #[error("path {file}: {field}: {message}")]
    Invalid {
        file: String,
        field: String,
        message: String,
    },
    #[error("cannot read path file {file}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
}

/// A path as written in TOML (`type = "circle" | "line" | "poses"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum PathDescription {
    /// The paper's circle; defaults are the paper's values.
    Circle {
        #[serde(default = "default_center")]
        center: [f64; 3],
        #[serde(default = "default_radius")]
        radius: f64,
        /// First in-plane axis u (the circle starts at c + ρu).
        #[serde(default = "default_u")]
        u: [f64; 3],
        /// Second in-plane axis v (the circle turns from u toward v).
        #[serde(default = "default_v")]
        v: [f64; 3],
        #[serde(default = "default_orientation")]
        orientation: OrientationDescription,
    },
    /// A straight line with a uniform (geodesic) change of orientation.
    Line {
        from: [f64; 3],
        to: [f64; 3],
        #[serde(default = "default_orientation")]
        orientation: OrientationDescription,
        /// Orientation at s = 1; `orientation` when absent.
        #[serde(default)]
        orientation_to: Option<OrientationDescription>,
    },
    /// A smooth path through a list of poses (cubic splines in position and rotation vector).
    Poses { pose: Vec<PoseDescription> },
}

/// One pose of a `poses` path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseDescription {
    pub position: [f64; 3],
    pub orientation: OrientationDescription,
}

fn default_center() -> [f64; 3] {
    [0.384, 0.0, 0.413]
}
fn default_radius() -> f64 {
    0.2
}
fn default_u() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}
fn default_v() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}
/// The default desired orientation of the circle: rot(x, π)·rot(x, π/4), the tool pointing down and tilted by
/// π/4 (our reading of the paper's "rot(x, π/4)"; see docs/planning.md).
fn default_orientation() -> OrientationDescription {
    OrientationDescription::Rotations(vec![
        ElementaryRotation::deg('x', 180.0),
        ElementaryRotation::deg('x', 45.0),
    ])
}

impl Default for PathDescription {
    fn default() -> Self {
        PathDescription::Circle {
            center: default_center(),
            radius: default_radius(),
            u: default_u(),
            v: default_v(),
            orientation: default_orientation(),
        }
    }
}

/// The largest coordinate (m), radius (m) or axis entry a path description may give: far beyond any arm's
/// reach, and small enough that the path's derivatives stay finite (a radius of 1e308 m has an infinite p').
pub const MAX_COORDINATE: f64 = 1e6;

/// The shortest length (m) a path may move the TCP by: a line shorter (without a rotation) or a circle of a
/// smaller radius is refused, as a path that stands still (its time-optimal profile has no finite time).
pub const MIN_LENGTH: f64 = 1e-9;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PathFile {
    path: PathDescription,
}

impl PathDescription {
    /// Parses a TOML text with a `[path]` table.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, PathError> {
        let f: PathFile = toml::from_str(text).map_err(|e| PathError::Parse {
            file: file.into(),
            message: e.to_string().trim_end().replace('\n', " | "),
        })?;
        Ok(f.path)
    }

    /// Checks the description and builds the path.
    pub fn build(&self, file: &str) -> Result<Box<dyn PosePath>, PathError> {
        let bad = |field: &str, message: String| PathError::Invalid {
            file: file.into(),
            field: field.into(),
            message,
        };
        let finite3 = |field: &str, v: &[f64; 3]| {
            if v.iter().all(|x| x.is_finite() && x.abs() <= MAX_COORDINATE) {
                Ok(Vector3::from(*v))
            } else {
                Err(bad(
                    field,
                    format!(
                        "must be finite and at most {MAX_COORDINATE:e} in magnitude, got {v:?}"
                    ),
                ))
            }
        };
        match self {
            PathDescription::Circle {
                center,
                radius,
                u,
                v,
                orientation,
            } => {
                let c = finite3("center", center)?;
                if !(radius.is_finite() && (MIN_LENGTH..=MAX_COORDINATE).contains(radius)) {
                    return Err(bad(
                        "radius",
                        format!(
                            "must be at least {MIN_LENGTH:e} m and at most {MAX_COORDINATE:e} m, \
                             got {radius}"
                        ),
                    ));
                }
                let u = finite3("u", u)?;
                let v = finite3("v", v)?;
                let (Some(u), Some(v)) = (u.try_normalize(1e-12), v.try_normalize(1e-12)) else {
                    return Err(bad("u, v", "axes must be non-zero".into()));
                };
                if u.dot(&v).abs() > 1e-9 {
                    return Err(bad(
                        "u, v",
                        format!("axes must be orthogonal, u·v = {}", u.dot(&v)),
                    ));
                }
                Ok(Box::new(Circle {
                    center: c,
                    radius: *radius,
                    u,
                    v,
                    orientation: orientation
                        .matrix()
                        .map_err(|e| bad("orientation", e.to_string()))?,
                }))
            }
            PathDescription::Line {
                from,
                to,
                orientation,
                orientation_to,
            } => {
                let a = finite3("from", from)?;
                let b = finite3("to", to)?;
                let r0 = orientation
                    .matrix()
                    .map_err(|e| bad("orientation", e.to_string()))?;
                let r1 = match orientation_to {
                    Some(o) => o
                        .matrix()
                        .map_err(|e| bad("orientation_to", e.to_string()))?,
                    None => r0,
                };
                if (b - a).norm() < MIN_LENGTH && log_so3(&(r1 * r0.transpose())).norm() < 1e-9 {
                    return Err(bad("to", "the line has zero length and no rotation".into()));
                }
                Ok(Box::new(Line {
                    from: a,
                    to: b,
                    r_from: r0,
                    r_to: r1,
                }))
            }
            PathDescription::Poses { pose } => {
                if pose.len() < 2 {
                    return Err(bad(
                        "pose",
                        format!("needs at least 2 poses, got {}", pose.len()),
                    ));
                }
                let mut p = Vec::with_capacity(pose.len());
                let mut r = Vec::with_capacity(pose.len());
                for (k, d) in pose.iter().enumerate() {
                    p.push(finite3(&format!("pose[{k}].position"), &d.position)?);
                    r.push(
                        d.orientation
                            .matrix()
                            .map_err(|e| bad(&format!("pose[{k}].orientation"), e.to_string()))?,
                    );
                }
                PoseSpline::new(&p, &r)
                    .map(|s| Box::new(s) as Box<dyn PosePath>)
                    .map_err(|e| bad("pose", e.to_string()))
            }
        }
    }
}
