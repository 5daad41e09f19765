//! What the arm carries: an end-effector load (payload) rigidly fixed to the flange, and the tool centre
//! point (TCP) the controller tracks.
//!
//! The load is given as a robot's control interface takes it (libfranka's end-effector load: mass, centre
//! of mass in the flange frame, inertia tensor about that centre of mass with flange axes). The model merges
//! it into the last link: the combined mass, centre of mass and inertia about the combined centre of mass
//! (parallel-axis theorem), so every algorithm sees one rigid body and none pays for the load.

use super::{rot_x, rot_y, rot_z, InertiaEntries, Link, Pose};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// "no load", or "0.760 kg at (x, y, z) m" (the centre of mass in the flange frame): a load on one line, for
/// a log.
pub fn describe_load(p: Option<&PayloadDescription>) -> String {
    match p {
        Some(p) if p.mass > 0.0 => format!(
            "{:.3} kg at ({:.4}, {:.4}, {:.4}) m",
            p.mass, p.com[0], p.com[1], p.com[2]
        ),
        _ => "no load".into(),
    }
}

/// An end-effector load fixed to the flange (the model file's `[payload]` table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadDescription {
    /// Mass (kg), ≥ 0; 0 is no load.
    pub mass: f64,
    /// Centre of mass in the flange frame (m).
    #[serde(default)]
    pub com: [f64; 3],
    /// Inertia tensor entries about the load's centre of mass, flange axes (kg m²); a point mass when absent.
    #[serde(default = "InertiaEntries::zero")]
    pub inertia: InertiaEntries,
}

impl PayloadDescription {
    /// No load.
    pub const NONE: PayloadDescription = PayloadDescription {
        mass: 0.0,
        com: [0.0; 3],
        inertia: InertiaEntries::ZERO,
    };

    /// The bundled Franka Hand with its fingers (`franka_hand.toml`).
    pub fn franka_hand() -> PayloadDescription {
        // The bundled file is checked by the test suite; a failure here is a build defect.
        Self::from_toml_str(super::FRANKA_HAND_TOML, "<bundled franka_hand.toml>")
            .expect("the bundled Franka Hand load is valid")
    }

    /// A copy with the given parts replaced (the parts a user set one by one on top of a base load).
    pub fn with_parts(
        &self,
        mass: Option<f64>,
        com: Option<[f64; 3]>,
        inertia: Option<[f64; 6]>,
    ) -> PayloadDescription {
        PayloadDescription {
            mass: mass.unwrap_or(self.mass),
            com: com.unwrap_or(self.com),
            inertia: inertia
                .map(InertiaEntries::from_array)
                .unwrap_or(self.inertia),
        }
    }

    /// Parses a file whose only table is `[payload]` (such as the bundled `franka_hand.toml`) and checks the
    /// load; `file` names the source in error messages.
    pub fn from_toml_str(text: &str, file: &str) -> Result<PayloadDescription, super::ModelError> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct PayloadFile {
            payload: PayloadDescription,
        }
        let f: PayloadFile = toml::from_str(text).map_err(|e| super::ModelError::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', " | "),
        })?;
        f.payload
            .check()
            .map_err(|(field, message)| super::ModelError::Invalid {
                file: file.to_string(),
                field,
                message,
            })?;
        Ok(f.payload)
    }

    /// The centre of mass as a vector.
    pub fn com(&self) -> Vector3<f64> {
        Vector3::from(self.com)
    }

    /// Checks the load: finite values, mass ≥ 0, a positive semi-definite inertia tensor that a rigid body
    /// can have (each principal moment at most the sum of the other two). The error names the entry.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |f: &str, m: String| Err((format!("payload.{f}"), m));
        if !(self.mass.is_finite() && (0.0..=1e4).contains(&self.mass)) {
            return bad(
                "mass",
                format!("must be a finite mass from 0 to 1e4 kg, got {}", self.mass),
            );
        }
        for (k, c) in self.com.iter().enumerate() {
            if !(c.is_finite() && c.abs() <= 100.0) {
                return bad(
                    &format!("com[{k}]"),
                    format!("must be finite and at most 100 m, got {c}"),
                );
            }
        }
        let m = self.inertia.matrix();
        if m.iter().any(|v| !(v.is_finite() && v.abs() <= 1e4)) {
            return bad(
                "inertia",
                "entries must be finite and at most 1e4 kg m^2".into(),
            );
        }
        let mut ev = m.symmetric_eigenvalues();
        let scale = m.abs().max().max(1e-12);
        if ev.iter().any(|&e| e < -1e-9 * scale) {
            return bad(
                "inertia",
                format!(
                    "the tensor is not positive semi-definite (eigenvalues {:?})",
                    ev.as_slice()
                ),
            );
        }
        ev.as_mut_slice()
            .sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
        if ev[2] > ev[0] + ev[1] + 1e-9 * scale {
            return bad(
                "inertia",
                format!(
                    "principal moments {:?} break the triangle inequality (no rigid body has them)",
                    ev.as_slice()
                ),
            );
        }
        Ok(())
    }
}

/// The TCP as a pose in the flange frame (the model file's `[tcp]` table; exclusive with `tcp_offset`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TcpDescription {
    /// Position in the flange frame (m).
    pub position: [f64; 3],
    /// Orientation as roll, pitch, yaw (rad) about the flange's x, y, z axes: R = Rz(yaw)·Ry(pitch)·Rx(roll),
    /// the convention of URDF and of ROS.
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl TcpDescription {
    /// The pose in the flange frame.
    pub fn pose(&self) -> Pose {
        let [r, p, y] = self.rpy;
        Pose {
            r: rot_z(y) * rot_y(p) * rot_x(r),
            p: Vector3::from(self.position),
        }
    }
}

/// The last link with a load merged in. `flange` is the flange pose in the link frame; the load's centre of
/// mass and inertia are moved into the link frame, then both bodies are combined about their common centre
/// of mass.
pub(crate) fn merge_payload(link: &Link, flange: &Pose, load: &PayloadDescription) -> Link {
    if load.mass <= 0.0 && load.inertia.matrix() == Matrix3::zeros() {
        return *link;
    }
    let c_load = flange.p + flange.r * load.com();
    let i_load = flange.r * load.inertia.matrix() * flange.r.transpose();
    let mass = link.mass + load.mass;
    if mass <= 0.0 {
        // Two massless bodies (a URDF link with inertia but no mass): no centre of mass to combine about.
        return Link {
            mass,
            com: link.com,
            inertia: link.inertia + i_load,
        };
    }
    let com = (link.com * link.mass + c_load * load.mass) / mass;
    // Parallel axis: I_about_c = I_own + m (|d|² E − d dᵀ), d from c to the body's own centre of mass.
    let shift =
        |m: f64, d: Vector3<f64>| (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m;
    let inertia =
        link.inertia + shift(link.mass, link.com - com) + i_load + shift(load.mass, c_load - com);
    Link {
        mass,
        com,
        inertia: (inertia + inertia.transpose()) * 0.5,
    }
}
