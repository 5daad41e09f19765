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
pub mod urdf;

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

/// A fixed placement written as URDF writes a joint's origin: the translation `xyz` (m), then the fixed-axis
/// roll-pitch-yaw rotation `R = Rz(yaw)·Ry(pitch)·Rx(roll)` (rad).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Origin {
    #[serde(default)]
    pub xyz: [f64; 3],
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl Origin {
    /// The placement as a pose in the parent frame.
    pub fn pose(&self) -> Pose {
        Pose {
            r: rpy_matrix(self.rpy),
            p: Vector3::from(self.xyz),
        }
    }
}

/// `Rz(yaw)·Ry(pitch)·Rx(roll)` of `[roll, pitch, yaw]`, the convention of URDF and of ROS.
pub fn rpy_matrix([r, p, y]: [f64; 3]) -> Matrix3<f64> {
    rot_z(y) * rot_y(p) * rot_x(r)
}

/// A fixed frame of the model file (the flange in the last link frame), in one of two forms: a row of
/// Craig's modified Denavit–Hartenberg table, `T = RotX(alpha) · TransX(a) · RotZ(theta_offset) · TransZ(d)`
/// (`a`, `d`, `alpha`), or a URDF-style `origin`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameDescription {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    #[serde(default)]
    pub theta_offset: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<Origin>,
}

impl FrameDescription {
    /// The frame's pose in its parent: the origin's, else the DH row's (its absent parts count as 0; the
    /// model's validation makes sure exactly one form is given).
    pub fn pose(&self) -> Pose {
        match &self.origin {
            Some(o) => o.pose(),
            None => {
                let [a, d, alpha] = [self.a, self.d, self.alpha].map(|v| v.unwrap_or(0.0));
                Pose {
                    r: rot_x(alpha) * rot_z(self.theta_offset),
                    p: dh_origin(a, d, alpha),
                }
            }
        }
    }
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

    /// The entries of a symmetric tensor (its upper triangle).
    pub fn from_matrix(m: &Matrix3<f64>) -> InertiaEntries {
        let e = |r: usize, c: usize| m[(r, c)];
        InertiaEntries::from_array([e(0, 0), e(0, 1), e(0, 2), e(1, 1), e(1, 2), e(2, 2)])
    }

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

/// One joint of the model file: its placement in the previous link frame, its axis, its limits, and the
/// link it moves. The placement is either a row of Craig's modified DH table (`a`, `d`, `alpha`,
/// `theta_offset`: the joint turns about the z axis of the frame it places) or a URDF-style `origin` with an
/// `axis` (a unit vector in the joint frame; +z when absent).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDescription {
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    #[serde(default)]
    pub theta_offset: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<Origin>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<[f64; 3]>,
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

impl JointDescription {
    /// The joint frame's placement in the previous link frame, as a fixed frame of the file.
    pub fn frame(&self) -> FrameDescription {
        let (a, d, alpha, origin) = (self.a, self.d, self.alpha, self.origin);
        let theta_offset = self.theta_offset;
        FrameDescription {
            a,
            d,
            alpha,
            theta_offset,
            origin,
        }
    }

    /// The joint frame's placement in the previous link frame (before the joint turns).
    pub fn placement(&self) -> Pose {
        self.frame().pose()
    }

    /// The unit axis the joint turns about, in its joint frame (+z when the file gives none).
    pub fn axis(&self) -> Vector3<f64> {
        self.axis
            .map(|a| Vector3::from(a).normalize())
            .unwrap_or_else(Vector3::z)
    }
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
    pub flange: FrameDescription,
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
    /// The fixed placement of each joint frame in the previous one; the joint turns about its z axis.
    pub(crate) joints: [JointFrame; NJ],
    /// The rotation from each link's frame in the file to its joint frame (z along the joint's axis):
    /// the identity for a joint about +z, a signed permutation for a joint about another coordinate axis.
    pub axis_frames: [Matrix3<f64>; NJ],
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

    /// Reads a robot's URDF ([`urdf::description_from_urdf`]) and checks it.
    pub fn from_urdf_str(
        text: &str,
        file: &str,
        opts: &urdf::UrdfOptions,
    ) -> Result<Model, ModelError> {
        Self::from_description(urdf::description_from_urdf(text, file, opts)?, file)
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
        let scale = |v: &mut Option<f64>| *v = v.map(|v| v * length_scale);
        let scale_origin = |o: &mut Option<Origin>| {
            if let Some(o) = o {
                o.xyz = o.xyz.map(|v| v * length_scale);
            }
        };
        scale(&mut d.flange.a);
        scale(&mut d.flange.d);
        scale_origin(&mut d.flange.origin);
        for j in &mut d.joint {
            scale(&mut j.a);
            scale(&mut j.d);
            scale_origin(&mut j.origin);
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
        // Each joint frame is turned so that its z axis is the joint's axis (the identity for a joint about
        // +z, as every DH joint): placement_i = A_{i-1}ᵀ · P_i · A_i, the link's inertial quantities rotated
        // by A_iᵀ into it.
        let axis_frames: [Matrix3<f64>; NJ] = std::array::from_fn(|i| axis_frame(&j[i].axis()));
        let unturned = |a: &Matrix3<f64>| *a == Matrix3::identity();
        let joints = std::array::from_fn(|i| {
            let p = j[i].placement();
            let (mut r, mut t) = (p.r, p.p);
            if i > 0 && !unturned(&axis_frames[i - 1]) {
                r = axis_frames[i - 1].transpose() * r;
                t = axis_frames[i - 1].transpose() * t;
            }
            if !unturned(&axis_frames[i]) {
                r *= axis_frames[i];
            }
            JointFrame {
                rotation: FixedRotation::new(&r),
                translation: t,
            }
        });
        let last = &axis_frames[NJ - 1];
        let mut flange = desc.flange.pose();
        if !unturned(last) {
            flange = Pose {
                r: last.transpose() * flange.r,
                p: last.transpose() * flange.p,
            };
        }
        let mut links: [Link; NJ] = std::array::from_fn(|i| {
            let a = &axis_frames[i];
            let (com, inertia) = (Vector3::from(j[i].com), j[i].inertia.matrix());
            Link {
                mass: j[i].mass,
                com: if unturned(a) {
                    com
                } else {
                    a.transpose() * com
                },
                inertia: if unturned(a) {
                    inertia
                } else {
                    a.transpose() * inertia * a
                },
            }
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
            joints,
            axis_frames,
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

/// The fixed placement of a joint frame in the previous one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct JointFrame {
    pub(crate) rotation: FixedRotation,
    pub(crate) translation: Vector3<f64>,
}

/// A fixed rotation. Most arms (the Panda among them) place their joints with rotations that are signed
/// permutations (DH twists of 0 and ±π/2, URDF rpy of multiples of π/2): then `r · R` picks and negates
/// columns of `r`, no multiplication.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum FixedRotation {
    /// Column k of `R` is `sign[k]` times the basis vector `from[k]`.
    SignedPermutation {
        from: [usize; 3],
        sign: [f64; 3],
    },
    General(Matrix3<f64>),
}

impl FixedRotation {
    /// A rotation within 1e-12 of a signed permutation becomes that permutation exactly.
    fn new(m: &Matrix3<f64>) -> FixedRotation {
        let mut from = [0; 3];
        let mut sign = [0.0; 3];
        for k in 0..3 {
            let c = m.column(k);
            let Some(i) = (0..3).find(|&i| (c[i].abs() - 1.0).abs() < 1e-12) else {
                return FixedRotation::General(*m);
            };
            if (0..3).any(|l| l != i && c[l].abs() > 1e-12) {
                return FixedRotation::General(*m);
            }
            from[k] = i;
            sign[k] = c[i].signum();
        }
        FixedRotation::SignedPermutation { from, sign }
    }

    /// `r · R`.
    #[inline(always)]
    pub(crate) fn right_mul(&self, r: &Matrix3<f64>) -> Matrix3<f64> {
        match self {
            FixedRotation::SignedPermutation { from, sign } => {
                let col = |k: usize| {
                    let c = r.column(from[k]);
                    if sign[k] > 0.0 {
                        c.into_owned()
                    } else {
                        -c
                    }
                };
                Matrix3::from_columns(&[col(0), col(1), col(2)])
            }
            FixedRotation::General(m) => r * m,
        }
    }
}

/// A rotation whose third column is the unit `axis`: a signed permutation when the axis is a coordinate
/// axis (the identity for +z), else a frame built about the axis.
pub(crate) fn axis_frame(axis: &Vector3<f64>) -> Matrix3<f64> {
    let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
    let near = |v: &Vector3<f64>| (axis - v).norm() < 1e-12;
    let cols = if near(&z) {
        return Matrix3::identity();
    } else if near(&-z) {
        [x, -y, -z]
    } else if near(&x) {
        [y, z, x]
    } else if near(&-x) {
        [-y, z, -x]
    } else if near(&y) {
        [z, x, y]
    } else if near(&-y) {
        [-z, x, -y]
    } else {
        let helper = if axis.x.abs() < 0.9 { x } else { y };
        let u = helper.cross(axis).normalize();
        [u, axis.cross(&u), *axis]
    };
    Matrix3::from_columns(&cols)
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
