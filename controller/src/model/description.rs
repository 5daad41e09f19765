//! The model file as written: its tables as serde types ([`ModelDescription`] and its parts), read from TOML
//! or built by the URDF loader; [`super::Model`] is the checked, derived form.

use super::placement::{dh_origin, rot_x, rot_y, rot_z};
use super::{ModelError, PayloadDescription, Pose, TcpDescription};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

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
    /// Offset of the tool centre point along the z axis of the TCP frame (`[tcp]`, else the flange) (m),
    /// orientation kept; 0 when absent.
    #[serde(default)]
    pub tcp_offset: f64,
    /// The TCP frame as a full pose in the flange frame; with a nonzero `tcp_offset` the TCP lies that far
    /// along this frame's z axis.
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
    /// The TCP in the flange frame: the `[tcp]` frame (the flange's when absent), moved `tcp_offset` along
    /// its z axis.
    pub fn tcp_pose(&self) -> Pose {
        let frame = self.tcp.map_or_else(Pose::default, |t| t.pose());
        Pose {
            r: frame.r,
            p: frame.p + frame.r.column(2) * self.tcp_offset,
        }
    }

    /// Parses a TOML model description; `file` names the source in error messages.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ModelError> {
        toml::from_str(text).map_err(|e| ModelError::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', " | "),
        })
    }
}
