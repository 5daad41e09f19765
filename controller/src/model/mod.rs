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
mod description;
pub mod dynamics;
pub mod kinematics;
pub mod load;
mod placement;
pub mod urdf;

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

pub use description::{
    rpy_matrix, FrameDescription, FrictionEntries, InertiaEntries, JointDescription,
    ModelDescription, Origin,
};
pub use dynamics::{
    crba, forward_dynamics, friction_torque, gravity, kinetic_energy, nonlinear_effects,
    potential_energy, rk4_increment, rnea, tick_terms,
};
pub use kinematics::{
    forward_kinematics, tcp_jacobian, tcp_jdot_qdot, tcp_kinematics, Pose, TcpKinematics,
};
pub use load::{describe_load, PayloadDescription, TcpDescription};
pub(crate) use placement::{axis_frame, FixedRotation};
pub use placement::{rot_x, rot_y, rot_z};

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
    pub(crate) rotations: [FixedRotation; NJ],
    pub(crate) translations: [Vector3<f64>; NJ],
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

    /// A copy with the TCP `offset` m along the z axis of the model's TCP frame (its `[tcp]` pose, e.g. a
    /// URDF's `tcp_frame`; the flange's when there is none), replacing the description's offset; not
    /// length-scaled.
    pub fn with_tcp_offset(&self, offset: f64) -> Result<Model, ModelError> {
        let mut d = self.description.clone();
        d.tcp_offset = offset;
        // The model file's checks: finite, and at most an arm's length.
        check::validate(&d, "<tcp offset>")?;
        Ok(Self::derive(d, self.length_scale, self.mass_scale))
    }

    /// The load on the flange, if any.
    pub fn payload(&self) -> Option<&PayloadDescription> {
        self.description.payload.as_ref()
    }

    /// The TCP's pose in the flange frame.
    pub fn tcp_in_flange(&self) -> Pose {
        self.description.tcp_pose()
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
        // The scaled values pass the model file's checks (a finite scale can still carry a length or a mass
        // beyond any arm's, or to ±∞).
        check::validate(&d, "<perturbation>")?;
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
        let placements: [(FixedRotation, Vector3<f64>); NJ] = std::array::from_fn(|i| {
            let p = j[i].placement();
            let (mut r, mut t) = (p.r, p.p);
            if i > 0 && !unturned(&axis_frames[i - 1]) {
                r = axis_frames[i - 1].transpose() * r;
                t = axis_frames[i - 1].transpose() * t;
            }
            if !unturned(&axis_frames[i]) {
                r *= axis_frames[i];
            }
            (FixedRotation::new(&r), t)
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
        let tcp = flange.compose(&desc.tcp_pose());
        Model {
            name: desc.name.clone(),
            gravity: Vector3::from(desc.gravity),
            links,
            limits,
            ready,
            friction,
            inertia_sqrt,
            rotations: placements.map(|p| p.0),
            translations: placements.map(|p| p.1),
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
