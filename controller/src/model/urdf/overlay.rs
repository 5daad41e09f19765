//! A TOML model file for a URDF: the URDF and what it lacks.

use super::{description_from_urdf, invalid, UrdfOptions};
use crate::model::{ModelDescription, ModelError};

/// A model file for a URDF: the URDF's path and what a URDF does not hold. It is a TOML model file with a
/// `urdf` key:
///
/// ```toml
/// urdf = "xarm7.urdf"          # relative to this file
/// tip_link = "link7"            # optional (UrdfOptions)
/// tcp_frame = "link_tcp"        # optional (UrdfOptions)
/// tcp_offset = 0.05             # optional: along the TCP frame's z axis (m)
/// ready = [0, 0, 0, 1, 0, 1, 0] # optional: the ready pose
/// gravity = [0, 0, -9.81]       # optional
/// [payload]                     # optional: a load on the flange, as in a model file
/// [[joint]]                     # optional, per joint by its URDF name: what URDF lacks
/// name = "joint1"
/// qdd_max = 10.0
/// dtau_max = 1000.0
/// friction = { phi1 = 0.5, phi2 = 5.0, phi3 = 0.1 }
/// ```
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrdfOverlay {
    pub urdf: String,
    #[serde(default)]
    pub name: Option<String>,
    #[serde(default)]
    pub tip_link: Option<String>,
    #[serde(default)]
    pub tcp_frame: Option<String>,
    #[serde(default)]
    pub tcp_offset: f64,
    #[serde(default)]
    pub gravity: Option<[f64; 3]>,
    #[serde(default)]
    pub ready: Option<Vec<f64>>,
    #[serde(default)]
    pub payload: Option<crate::model::PayloadDescription>,
    #[serde(default)]
    pub joint: Vec<JointOverlay>,
}

/// What an overlay adds to (or changes in) one joint of the URDF, found by its name.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointOverlay {
    pub name: String,
    #[serde(default)]
    pub qdd_max: Option<f64>,
    #[serde(default)]
    pub dtau_max: Option<f64>,
    #[serde(default)]
    pub friction: Option<crate::model::FrictionEntries>,
    /// Replace the URDF's limits.
    #[serde(default)]
    pub q_min: Option<f64>,
    #[serde(default)]
    pub q_max: Option<f64>,
    #[serde(default)]
    pub qd_max: Option<f64>,
    #[serde(default)]
    pub tau_max: Option<f64>,
}

impl UrdfOverlay {
    /// Whether a TOML text is an overlay (it has a top-level `urdf` key).
    pub fn is_overlay(text: &str) -> bool {
        // Only the `urdf` key is read: a value elsewhere that a `toml::Table` cannot hold but a float field
        // takes (an integer beyond i64) must not make an overlay a TOML model file.
        #[derive(serde::Deserialize)]
        struct Probe {
            urdf: Option<serde::de::IgnoredAny>,
        }
        toml::from_str::<Probe>(text).is_ok_and(|p| p.urdf.is_some())
    }

    /// Parses an overlay; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<UrdfOverlay, ModelError> {
        toml::from_str(text).map_err(|e| ModelError::Parse {
            file: file.to_string(),
            message: e.to_string().trim_end().replace('\n', " | "),
        })
    }

    /// The model description of the URDF `urdf_text` (read from `urdf_file`) with this overlay applied;
    /// `file` names the overlay in errors.
    pub fn apply(
        &self,
        urdf_text: &str,
        urdf_file: &str,
        file: &str,
    ) -> Result<ModelDescription, ModelError> {
        let opts = UrdfOptions {
            tip_link: self.tip_link.clone(),
            tcp_frame: self.tcp_frame.clone(),
        };
        let mut d = description_from_urdf(urdf_text, urdf_file, &opts)?;
        if let Some(n) = &self.name {
            d.name = n.clone();
        }
        if let Some(g) = self.gravity {
            d.gravity = g;
        }
        // Along the TCP frame's z axis (ModelDescription::tcp_pose): the flange's when no frame is named.
        d.tcp_offset = self.tcp_offset;
        d.ready = self.ready.clone().or(d.ready);
        d.payload = self.payload.or(d.payload);
        for o in &self.joint {
            let Some(j) = d
                .joint
                .iter_mut()
                .find(|j| j.name.as_deref() == Some(o.name.as_str()))
            else {
                let names: Vec<&str> = d.joint.iter().filter_map(|j| j.name.as_deref()).collect();
                return Err(invalid(
                    file,
                    &format!("joint {}", o.name),
                    format!(
                        "the URDF's chain has no such joint (it has {})",
                        names.join(", ")
                    ),
                ));
            };
            j.qdd_max = o.qdd_max.or(j.qdd_max);
            j.dtau_max = o.dtau_max.or(j.dtau_max);
            j.friction = o.friction.or(j.friction);
            j.q_min = o.q_min.unwrap_or(j.q_min);
            j.q_max = o.q_max.unwrap_or(j.q_max);
            j.qd_max = o.qd_max.unwrap_or(j.qd_max);
            j.tau_max = o.tau_max.unwrap_or(j.tau_max);
        }
        Ok(d)
    }
}
