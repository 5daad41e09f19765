//! The rigid-body model of a 7-joint serial arm, described by data.
//!
//! [`ModelDescription`] is the model file as written (TOML, read with serde); [`Model`] is the checked,
//! derived description the algorithms use; [`Data`] is the scratch space of one evaluation. The split
//! follows Pinocchio's `Model` / `Data`. The algorithms are free functions of both, named after the
//! textbook (Siciliano et al. 2009, Featherstone 2008):
//!
//! - [`forward_kinematics`], [`tcp_jacobian`], [`tcp_jdot_qdot`] ([`kinematics`] module);
//! - [`rnea`], [`nonlinear_effects`], [`gravity`], [`crba`], [`forward_dynamics`] ([`dynamics`] module).
//!
//! None of them allocates: every quantity is a fixed-size nalgebra type.

mod check;
pub mod dynamics;
pub mod kinematics;
pub mod load;

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

pub use dynamics::{
    crba, forward_dynamics, friction_torque, gravity, kinetic_energy, nonlinear_effects,
    potential_energy, rk4_increment, rnea, tick_terms,
};
pub use kinematics::{
    forward_kinematics, tcp_jacobian, tcp_jdot_qdot, tcp_kinematics, Pose, TcpKinematics,
};
pub use load::{PayloadDescription, TcpDescription};

/// Number of joints of the arm.
pub const NJ: usize = 7;
/// A joint-space vector.
pub type Vector7 = SVector<f64, NJ>;
/// A joint-space matrix (mass matrix).
pub type Matrix7 = SMatrix<f64, NJ, NJ>;
/// The geometric Jacobian of the TCP, rows [linear; angular] in the base frame.
pub type Matrix6x7 = SMatrix<f64, 6, NJ>;

/// The bundled Franka Emika Panda model file.
pub const PANDA_TOML: &str = include_str!("../../models/panda.toml");
/// The bundled Franka Hand load file (`[payload]`, flange frame).
pub const FRANKA_HAND_TOML: &str = include_str!("../../models/franka_hand.toml");

/// An error while reading or checking a model description. The message names the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read model file {file}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot read load file {file}")]
    LoadIo {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("model file {file}: {message}")]
    Parse { file: String, message: String },
    #[error("model file {file}: {field}: {message}")]
    Invalid {
        file: String,
        field: String,
        message: String,
    },
}

/// One row of Craig's modified Denavit–Hartenberg table:
/// `T = RotX(alpha) · TransX(a) · RotZ(q + theta_offset) · TransZ(d)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhRow {
    pub a: f64,
    pub d: f64,
    pub alpha: f64,
    #[serde(default)]
    pub theta_offset: f64,
}

/// Inertia tensor entries about the centre of mass, axes parallel to the link frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InertiaEntries {
    pub xx: f64,
    pub xy: f64,
    pub xz: f64,
    pub yy: f64,
    pub yz: f64,
    pub zz: f64,
}

impl InertiaEntries {
    /// No inertia (a point mass).
    pub const ZERO: InertiaEntries = InertiaEntries {
        xx: 0.0,
        xy: 0.0,
        xz: 0.0,
        yy: 0.0,
        yz: 0.0,
        zz: 0.0,
    };

    /// [`InertiaEntries::ZERO`], for serde defaults.
    pub fn zero() -> InertiaEntries {
        InertiaEntries::ZERO
    }

    /// From `[xx, xy, xz, yy, yz, zz]`.
    pub fn from_array(v: [f64; 6]) -> InertiaEntries {
        let [xx, xy, xz, yy, yz, zz] = v;
        InertiaEntries {
            xx,
            xy,
            xz,
            yy,
            yz,
            zz,
        }
    }

    /// `[xx, xy, xz, yy, yz, zz]`.
    pub fn to_array(&self) -> [f64; 6] {
        [self.xx, self.xy, self.xz, self.yy, self.yz, self.zz]
    }

    /// Every entry × k.
    pub fn scaled(&self, k: f64) -> InertiaEntries {
        InertiaEntries::from_array(self.to_array().map(|v| v * k))
    }

    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.xx, self.xy, self.xz, self.xy, self.yy, self.yz, self.xz, self.yz, self.zz,
        )
    }
}

/// Gaz et al. (2019) joint friction: `τ_f = φ1/(1+e^{−φ2(q̇+φ3)}) − φ1/(1+e^{−φ2 φ3})`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionEntries {
    pub phi1: f64,
    pub phi2: f64,
    pub phi3: f64,
}

/// One joint of the model file: its DH row, its limits, and the link it moves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDescription {
    #[serde(default)]
    pub name: Option<String>,
    pub a: f64,
    pub d: f64,
    pub alpha: f64,
    #[serde(default)]
    pub theta_offset: f64,
    pub q_min: f64,
    pub q_max: f64,
    pub qd_max: f64,
    pub tau_max: f64,
    /// Lower torque limit; `-tau_max` when absent.
    #[serde(default)]
    pub tau_min: Option<f64>,
    /// Joint acceleration limit (rad/s²), optional: a plan may take it (`acceleration_limits = "model"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub qdd_max: Option<f64>,
    /// Joint torque-rate limit (N m/s), optional: what the robot's interface enforces (the Panda: 1000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dtau_max: Option<f64>,
    pub mass: f64,
    /// Centre of mass in the link frame.
    pub com: [f64; 3],
    /// Inertia about the centre of mass, axes parallel to the link frame.
    pub inertia: InertiaEntries,
    #[serde(default)]
    pub friction: Option<FrictionEntries>,
}

/// The model file as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelDescription {
    pub name: String,
    /// Gravity vector in the base frame (m/s²).
    pub gravity: [f64; 3],
    /// Offset of the tool centre point along the flange z-axis (m), flange orientation kept; 0 when absent.
    /// Exclusive with `[tcp]`.
    #[serde(default)]
    pub tcp_offset: f64,
    /// The TCP as a full pose in the flange frame; exclusive with a nonzero `tcp_offset`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tcp: Option<TcpDescription>,
    /// An end-effector load fixed to the flange (mass, centre of mass in the flange frame, inertia about the
    /// centre of mass with flange axes), merged into the last link.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload: Option<PayloadDescription>,
    /// Fixed transform from frame 7 to the flange.
    pub flange: DhRow,
    /// The ready pose (rad, one per joint): the default IK seed at s = 0 and the default start of a plant;
    /// the middle of the joint ranges when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ready: Option<Vec<f64>>,
    pub joint: Vec<JointDescription>,
}

impl ModelDescription {
    /// Parses a TOML model description; `file` names the source in error messages.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ModelError> {
        toml::from_str(text).map_err(|e| ModelError::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', " | "),
        })
    }
}

/// A rigid link: mass, centre of mass and inertia about it, in the link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

/// Joint limits of the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub q_min: Vector7,
    pub q_max: Vector7,
    pub qd_max: Vector7,
    pub tau_min: Vector7,
    pub tau_max: Vector7,
    /// Joint acceleration limits (rad/s²); +∞ where the model file gives none.
    pub qdd_max: Vector7,
    /// Joint torque-rate limits (N m/s); +∞ where the model file gives none.
    pub dtau_max: Vector7,
}

impl Limits {
    /// Clamps τ to [τ_min, τ_max] in place; true when something was clipped.
    pub fn clamp_torque(&self, tau: &mut Vector7) -> bool {
        let mut clipped = false;
        for i in 0..NJ {
            let c = tau[i].clamp(self.tau_min[i], self.tau_max[i]);
            if c != tau[i] {
                clipped = true;
                tau[i] = c;
            }
        }
        clipped
    }

    /// The largest amount by which a torque leaves its limit (N m; 0 when every torque is inside).
    pub fn torque_excess(&self, tau: &Vector7) -> f64 {
        (0..NJ)
            .map(|i| (tau[i] - self.tau_max[i]).max(self.tau_min[i] - tau[i]))
            .fold(0.0, f64::max)
    }
}

/// A checked model with the derived constants the algorithms need. Build it with [`Model::from_description`],
/// [`Model::from_toml_str`] ([`crate::files::read_model`] for a file) or
/// [`Model::panda`]; perturb it with [`Model::perturbed`].
#[derive(Clone, Debug)]
pub struct Model {
    pub name: String,
    /// The description this model was built from, after perturbation.
    pub description: ModelDescription,
    pub length_scale: f64,
    pub mass_scale: f64,
    pub gravity: Vector3<f64>,
    pub links: [Link; NJ],
    pub limits: Limits,
    /// The ready pose: the model file's `ready`, or the middle of the joint ranges.
    pub ready: Vector7,
    /// Friction per joint, when every joint has one.
    pub friction: Option<[FrictionEntries; NJ]>,
    /// Lower Cholesky factor L of each link's inertia about its CoM (I_c = L Lᵀ), for the CRBA.
    pub(crate) inertia_sqrt: [Matrix3<f64>; NJ],
    /// `RotX(alpha_i)` of each joint row, with its special cases.
    pub(crate) rot_x: [RotX; NJ],
    /// Origin of frame i in frame i-1 (independent of q for modified DH).
    pub(crate) origin: [Vector3<f64>; NJ],
    pub(crate) theta_offset: [f64; NJ],
    /// Fixed pose of the flange in frame 7.
    pub(crate) flange: Pose,
    /// Fixed pose of the TCP in frame 7.
    pub(crate) tcp: Pose,
}

impl Model {
    /// The bundled Franka Emika Panda (Franka kinematics and limits, Gaz et al. 2019 dynamics).
    pub fn panda() -> Model {
        // The bundled file is checked by the test suite; a failure here is a build defect.
        Self::from_toml_str(PANDA_TOML, "<bundled panda.toml>")
            .expect("the bundled Panda model is valid")
    }

    /// Parses and checks a TOML model description.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Model, ModelError> {
        let desc = ModelDescription::from_toml_str(text, file)?;
        Self::from_description(desc, file)
    }

    /// Checks a description and derives the model; `file` names the source in error messages.
    pub fn from_description(desc: ModelDescription, file: &str) -> Result<Model, ModelError> {
        check::validate(&desc, file)?;
        Ok(Self::derive(desc, 1.0, 1.0))
    }

    /// A copy carrying `payload` on the flange instead of the description's load (`None`: no load). The load
    /// is taken as given: the model's scales are not applied to it.
    pub fn with_payload(&self, payload: Option<PayloadDescription>) -> Result<Model, ModelError> {
        if let Some(p) = &payload {
            p.check().map_err(|(field, message)| ModelError::Invalid {
                file: "<payload>".into(),
                field,
                message,
            })?;
        }
        let mut d = self.description.clone();
        d.payload = payload;
        Ok(Self::derive(d, self.length_scale, self.mass_scale))
    }

    /// A copy with the TCP `offset` m along the flange z-axis (flange orientation kept), replacing the
    /// description's TCP; not length-scaled.
    pub fn with_tcp_offset(&self, offset: f64) -> Result<Model, ModelError> {
        if !offset.is_finite() {
            return Err(ModelError::Invalid {
                file: "<tcp offset>".into(),
                field: "tcp_offset".into(),
                message: format!("must be finite, got {offset}"),
            });
        }
        let mut d = self.description.clone();
        d.tcp_offset = offset;
        d.tcp = None;
        Ok(Self::derive(d, self.length_scale, self.mass_scale))
    }

    /// The load on the flange, if any.
    pub fn payload(&self) -> Option<&PayloadDescription> {
        self.description.payload.as_ref()
    }

    /// The TCP's pose in the flange frame.
    pub fn tcp_in_flange(&self) -> Pose {
        match &self.description.tcp {
            Some(t) => t.pose(),
            None => Pose {
                r: Matrix3::identity(),
                p: Vector3::new(0.0, 0.0, self.description.tcp_offset),
            },
        }
    }

    /// A copy with every length scaled by `length_scale` (DH `a` and `d` of every row, the flange included,
    /// the TCP, every centre-of-mass offset and the payload's; masses and inertias unchanged) and every mass
    /// and inertia tensor scaled by `mass_scale` (the payload's included). Scales compose with those already
    /// applied.
    pub fn perturbed(&self, length_scale: f64, mass_scale: f64) -> Result<Model, ModelError> {
        let bad = |field: &str, v: f64| ModelError::Invalid {
            file: "<perturbation>".into(),
            field: field.into(),
            message: format!("must be a finite positive number, got {v}"),
        };
        if !(length_scale.is_finite() && length_scale > 0.0) {
            return Err(bad("length_scale", length_scale));
        }
        if !(mass_scale.is_finite() && mass_scale > 0.0) {
            return Err(bad("mass_scale", mass_scale));
        }
        let mut d = self.description.clone();
        d.tcp_offset *= length_scale;
        if let Some(t) = &mut d.tcp {
            t.position = t.position.map(|v| v * length_scale);
        }
        if let Some(p) = &mut d.payload {
            p.com = p.com.map(|v| v * length_scale);
            p.mass *= mass_scale;
            p.inertia = p.inertia.scaled(mass_scale);
        }
        d.flange.a *= length_scale;
        d.flange.d *= length_scale;
        for j in &mut d.joint {
            j.a *= length_scale;
            j.d *= length_scale;
            for c in &mut j.com {
                *c *= length_scale;
            }
            j.mass *= mass_scale;
            let i = &mut j.inertia;
            for v in [
                &mut i.xx, &mut i.xy, &mut i.xz, &mut i.yy, &mut i.yz, &mut i.zz,
            ] {
                *v *= mass_scale;
            }
        }
        Ok(Self::derive(
            d,
            self.length_scale * length_scale,
            self.mass_scale * mass_scale,
        ))
    }

    fn derive(desc: ModelDescription, length_scale: f64, mass_scale: f64) -> Model {
        let j = &desc.joint;
        let rx = std::array::from_fn(|i| RotX::new(j[i].alpha));
        let origin = std::array::from_fn(|i| dh_origin(j[i].a, j[i].d, j[i].alpha));
        let theta_offset = std::array::from_fn(|i| j[i].theta_offset);
        let f = &desc.flange;
        let flange = Pose {
            r: rot_x(f.alpha) * rot_z(f.theta_offset),
            p: dh_origin(f.a, f.d, f.alpha),
        };
        let mut links: [Link; NJ] = std::array::from_fn(|i| Link {
            mass: j[i].mass,
            com: Vector3::from(j[i].com),
            inertia: j[i].inertia.matrix(),
        });
        if let Some(p) = &desc.payload {
            links[NJ - 1] = load::merge_payload(&links[NJ - 1], &flange, p);
        }
        // Checked positive definite by `validate`; a zero factor would only make the CRBA wrong, never panic.
        let inertia_sqrt = std::array::from_fn(|i| {
            links[i]
                .inertia
                .cholesky()
                .map(|c| c.l())
                .unwrap_or_else(Matrix3::zeros)
        });
        let v = |f: &dyn Fn(&JointDescription) -> f64| Vector7::from_fn(|i, _| f(&j[i]));
        let limits = Limits {
            q_min: v(&|j| j.q_min),
            q_max: v(&|j| j.q_max),
            qd_max: v(&|j| j.qd_max),
            tau_max: v(&|j| j.tau_max),
            tau_min: v(&|j| j.tau_min.unwrap_or(-j.tau_max)),
            qdd_max: v(&|j| j.qdd_max.unwrap_or(f64::INFINITY)),
            dtau_max: v(&|j| j.dtau_max.unwrap_or(f64::INFINITY)),
        };
        let ready = match &desc.ready {
            Some(r) if r.len() == NJ => Vector7::from_column_slice(r),
            _ => (limits.q_min + limits.q_max) * 0.5,
        };
        let friction = if j.iter().all(|j| j.friction.is_some()) {
            Some(std::array::from_fn(|i| {
                j[i].friction.unwrap_or(FrictionEntries {
                    phi1: 0.0,
                    phi2: 0.0,
                    phi3: 0.0,
                })
            }))
        } else {
            None
        };
        let tcp_local = match &desc.tcp {
            Some(t) => t.pose(),
            None => Pose {
                r: Matrix3::identity(),
                p: Vector3::new(0.0, 0.0, desc.tcp_offset),
            },
        };
        let tcp = flange.compose(&tcp_local);
        Model {
            name: desc.name.clone(),
            gravity: Vector3::from(desc.gravity),
            links,
            limits,
            ready,
            friction,
            inertia_sqrt,
            rot_x: rx,
            origin,
            theta_offset,
            flange,
            tcp,
            length_scale,
            mass_scale,
            description: desc,
        }
    }

    /// The joint positions at the middle of the joint range.
    pub fn q_mid(&self) -> Vector7 {
        (self.limits.q_min + self.limits.q_max) * 0.5
    }

    /// The joint names of the model file (`joint<i>` where it names none).
    pub fn joint_names(&self) -> Vec<String> {
        (0..NJ)
            .map(|i| {
                self.description
                    .joint
                    .get(i)
                    .and_then(|j| j.name.clone())
                    .unwrap_or_else(|| format!("joint{}", i + 1))
            })
            .collect()
    }

    /// Index and value of the first joint outside its position limits, if any.
    pub fn first_outside_limits(&self, q: &Vector7) -> Option<(usize, f64)> {
        (0..NJ)
            .find(|&i| q[i] < self.limits.q_min[i] || q[i] > self.limits.q_max[i])
            .map(|i| (i, q[i]))
    }
}

/// Scratch space of one evaluation (Pinocchio's `Data`): the frames of the last forward kinematics.
/// Make one per thread and reuse it; it holds no heap memory.
#[derive(Clone, Copy, Debug, Default)]
pub struct Data {
    /// Pose of link frame i+1 in the base frame (`oMi`).
    pub o_m: [Pose; NJ],
    /// Pose of the flange in the base frame.
    pub flange: Pose,
    /// Pose of the TCP in the base frame.
    pub tcp: Pose,
}

impl Data {
    pub fn new() -> Data {
        Data::default()
    }
}

/// `RotX(alpha)` of a DH row. The angles 0 and ±π/2 of most arms (all of the Panda's) make it a signed
/// permutation, which forward kinematics applies without multiplications.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum RotX {
    Identity,
    PlusHalfPi,
    MinusHalfPi,
    General(Matrix3<f64>),
}

impl RotX {
    fn new(alpha: f64) -> RotX {
        use std::f64::consts::FRAC_PI_2;
        if alpha == 0.0 {
            RotX::Identity
        } else if alpha == FRAC_PI_2 {
            RotX::PlusHalfPi
        } else if alpha == -FRAC_PI_2 {
            RotX::MinusHalfPi
        } else {
            RotX::General(rot_x(alpha))
        }
    }

    /// `r · RotX(alpha)`.
    #[inline(always)]
    pub(crate) fn right_mul(&self, r: &Matrix3<f64>) -> Matrix3<f64> {
        match self {
            RotX::Identity => *r,
            RotX::PlusHalfPi => Matrix3::from_columns(&[
                r.column(0).into_owned(),
                r.column(2).into_owned(),
                -r.column(1),
            ]),
            RotX::MinusHalfPi => Matrix3::from_columns(&[
                r.column(0).into_owned(),
                -r.column(2),
                r.column(1).into_owned(),
            ]),
            RotX::General(m) => r * m,
        }
    }
}

/// Rotation about x.
pub fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Rotation about y.
pub fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Rotation about z.
pub fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Origin of frame i in frame i-1: `RotX(alpha)·[a, 0, d]`.
fn dh_origin(a: f64, d: f64, alpha: f64) -> Vector3<f64> {
    let (s, c) = alpha.sin_cos();
    Vector3::new(a, -s * d, c * d)
}
