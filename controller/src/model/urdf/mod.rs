//! A model from a robot's URDF, and a URDF from a model.
//!
//! [`description_from_urdf`] takes the serial chain of moving joints from the root link to a tip link:
//! revolute and continuous joints with their origin (xyz, rpy) and axis; links hanging on fixed joints are
//! merged into the moving body they hang on (mass, centre of mass and inertia combined about the common
//! centre of mass, as Pinocchio's URDF parser does), each link's inertial rotated by its origin's rpy into the
//! link frame; the fixed joints between two moving joints are folded into the second one's placement, those
//! after the last moving joint into the flange (the tip link's frame). Limits (lower, upper, velocity, effort)
//! become the model's. Errors name the joint or link and its line in the file.
//!
//! [`to_urdf`] writes a model as URDF (one link per joint frame, inertials, limits, a fixed flange link, and
//! simple shapes to look at), so that a viewer such as Foxglove can draw an arm given as a DH table.

use super::{
    FrameDescription, InertiaEntries, JointDescription, Link, ModelDescription, ModelError, Origin,
    Pose, NJ,
};
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;

mod overlay;
mod write;
pub use overlay::{JointOverlay, UrdfOverlay};
pub use write::{link_names, to_urdf};

/// What to take from the URDF.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct UrdfOptions {
    /// The link whose frame is the flange; when absent, the end of the chain of moving joints followed on
    /// through fixed joints as long as it does not branch.
    pub tip_link: Option<String>,
    /// A link fixed to the last moving link whose frame is the TCP (e.g. a hand's `..._tcp` frame); the
    /// flange's frame when absent.
    pub tcp_frame: Option<String>,
}

/// Continuous joints have no position limits; the model takes ±this (rad).
pub const CONTINUOUS_RANGE: f64 = 4.0 * std::f64::consts::PI;

/// The chain of a URDF as a model description (not yet checked: [`crate::model::Model::from_description`] does that).
pub fn description_from_urdf(
    text: &str,
    file: &str,
    opts: &UrdfOptions,
) -> Result<ModelDescription, ModelError> {
    // The XML parsers are not ours: a panic in them on some input becomes an error too.
    let parsed = std::panic::catch_unwind(|| urdf_rs::read_from_string(text)).map_err(|_| {
        ModelError::Parse {
            file: file.to_string(),
            message: "not a readable URDF (the XML parser failed on it)".into(),
        }
    })?;
    let robot = parsed.map_err(|e| ModelError::Parse {
        file: file.to_string(),
        message: format!("not a readable URDF: {e}"),
    })?;
    let err = |what: &str, name: &str, message: String| ModelError::Invalid {
        file: file.to_string(),
        field: match line_of(text, what, name) {
            Some(l) => format!("{what} {name} (line {l})"),
            None => format!("{what} {name}"),
        },
        message,
    };
    let mut links: HashMap<&str, &urdf_rs::Link> = HashMap::new();
    for l in &robot.links {
        if links.insert(l.name.as_str(), l).is_some() {
            return Err(err("link", &l.name, "is defined twice".into()));
        }
    }
    let mut joint_names = std::collections::HashSet::new();
    for j in &robot.joints {
        if !joint_names.insert(j.name.as_str()) {
            return Err(err("joint", &j.name, "is defined twice".into()));
        }
    }
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        for l in [&j.parent.link, &j.child.link] {
            if !links.contains_key(l.as_str()) {
                return Err(err(
                    "joint",
                    &j.name,
                    format!("names link {l}, which the file does not have"),
                ));
            }
        }
        if let Some(other) = parent_joint.insert(j.child.link.as_str(), j) {
            return Err(err(
                "link",
                &j.child.link,
                format!("is the child of two joints, {} and {}", other.name, j.name),
            ));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(invalid(
                file,
                "robot",
                "has no root link (the joints form a loop)".into(),
            ))
        }
        many => {
            return Err(invalid(
                file,
                "robot",
                format!(
                    "has {} root links ({}); a URDF is one tree",
                    many.len(),
                    many.join(", ")
                ),
            ))
        }
    };
    let moving = |j: &urdf_rs::Joint| {
        matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
        )
    };
    // A mimic joint moves with another: not a joint of its own. (One fixed in place is a fixed joint.)
    for j in &robot.joints {
        if j.mimic.is_some() && j.joint_type != urdf_rs::JointType::Fixed {
            return Err(err(
                "joint",
                &j.name,
                "mimic joints are not supported (fix it in place with type=\"fixed\")".into(),
            ));
        }
    }
    // Whether a moving joint lies below link `l` (walked with a stack: a deep chain cannot overflow it).
    let carries_moving = |l: &str| -> bool {
        let mut stack = vec![l];
        while let Some(at) = stack.pop() {
            for j in children.get(at).map(Vec::as_slice).unwrap_or(&[]) {
                if moving(j) {
                    return true;
                }
                stack.push(&j.child.link);
            }
        }
        false
    };
    // The path from the root: at each link the one child joint whose subtree moves, until none does (or the
    // tip link is reached).
    let tip_given = opts.tip_link.as_deref();
    if let Some(t) = tip_given {
        if !links.contains_key(t) {
            return Err(invalid(
                file,
                "tip_link",
                format!("the file has no link {t}"),
            ));
        }
    }
    let mut path: Vec<&urdf_rs::Joint> = Vec::new();
    let mut at = root;
    loop {
        if Some(at) == tip_given {
            break;
        }
        let cs = children.get(at).map(Vec::as_slice).unwrap_or(&[]);
        let next: Vec<&urdf_rs::Joint> = match tip_given {
            Some(t) => cs
                .iter()
                .copied()
                .filter(|j| j.child.link == t || is_above(&j.child.link, t, &children))
                .collect(),
            None => cs
                .iter()
                .copied()
                .filter(|j| moving(j) || carries_moving(&j.child.link))
                .collect(),
        };
        match next.as_slice() {
            [] => break,
            [j] => {
                path.push(j);
                at = &j.child.link;
            }
            [a, b, ..] => {
                return Err(err(
                    "link",
                    at,
                    format!(
                        "branches into moving joints ({} and {}); choose the chain's end with --tip-link",
                        a.name, b.name
                    ),
                ))
            }
        }
    }
    for j in &path {
        if !moving(j) && j.joint_type != urdf_rs::JointType::Fixed {
            return Err(err(
                "joint",
                &j.name,
                format!(
                    "is {}; only revolute, continuous and fixed joints are supported",
                    type_name(&j.joint_type)
                ),
            ));
        }
    }
    // Without a tip link, the chain goes on through fixed joints while it does not branch.
    if tip_given.is_none() {
        while let Some([j]) = children.get(at).map(Vec::as_slice) {
            if j.joint_type != urdf_rs::JointType::Fixed {
                break;
            }
            path.push(j);
            at = &j.child.link;
        }
    }
    let tip = at;
    let n_moving = path.iter().filter(|j| moving(j)).count();
    if n_moving != NJ {
        return Err(invalid(
            file,
            "chain",
            format!(
                "the chain from {root} to {tip} has {n_moving} moving joints; the model takes {NJ} \
                 (the crates are built for {NJ} joints)"
            ),
        ));
    }
    let on_path: Vec<&str> = path.iter().map(|j| j.name.as_str()).collect();
    // The body a moving joint moves: its child link and every link rigidly attached to it (fixed joints),
    // with their poses in the child link's frame. A moving joint off the chain is an error.
    let body = |top: &str| -> Result<Vec<(String, Pose)>, ModelError> {
        let mut out = vec![(top.to_string(), Pose::default())];
        let mut k = 0;
        while k < out.len() {
            let (l, pose) = out[k].clone();
            for j in children.get(l.as_str()).map(Vec::as_slice).unwrap_or(&[]) {
                if on_path.contains(&j.name.as_str()) && moving(j) {
                    continue;
                }
                if j.joint_type != urdf_rs::JointType::Fixed {
                    return Err(err(
                        "joint",
                        &j.name,
                        format!(
                            "is a {} joint off the chain from {root} to {tip}; fix it in place (type \
                             \"fixed\") or choose another --tip-link",
                            type_name(&j.joint_type)
                        ),
                    ));
                }
                out.push((j.child.link.clone(), pose.compose(&origin_pose(&j.origin))));
            }
            k += 1;
        }
        Ok(out)
    };
    let mut joints = Vec::with_capacity(NJ);
    let mut fixed = Pose::default();
    // The links of the last moving body, with their poses in its child link's frame (for the TCP frame).
    let mut last_body: Vec<(String, Pose)> = Vec::new();
    for j in &path {
        if !moving(j) {
            fixed = fixed.compose(&origin_pose(&j.origin));
            continue;
        }
        let placement = fixed.compose(&origin_pose(&j.origin));
        fixed = Pose::default();
        let axis = Vector3::from(j.axis.xyz.0);
        let n = axis.norm();
        if !(n.is_finite() && n > 1e-9) {
            return Err(err(
                "joint",
                &j.name,
                format!("axis {:?} is not a direction", j.axis.xyz.0),
            ));
        }
        let mut link = Link {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        };
        last_body = body(&j.child.link)?;
        for (name, pose) in &last_body {
            let name = name.as_str();
            let l = links[name];
            let i = &l.inertial;
            let inertia = InertiaEntries {
                xx: i.inertia.ixx,
                xy: i.inertia.ixy,
                xz: i.inertia.ixz,
                yy: i.inertia.iyy,
                yz: i.inertia.iyz,
                zz: i.inertia.izz,
            };
            let own = super::PayloadDescription {
                mass: i.mass.value,
                com: [0.0; 3],
                inertia,
            };
            own.check()
                .map_err(|(_, m)| err("link", name, format!("inertial: {m}")))?;
            let at = pose.compose(&origin_pose(&i.origin));
            link = super::load::merge_payload(&link, &at, &own);
        }
        let (lower, upper) = match j.joint_type {
            urdf_rs::JointType::Continuous => (-CONTINUOUS_RANGE, CONTINUOUS_RANGE),
            _ => (j.limit.lower, j.limit.upper),
        };
        if !(lower < upper) {
            return Err(err(
                "joint",
                &j.name,
                format!("<limit> lower {lower} is not below upper {upper} (a revolute joint needs its range)"),
            ));
        }
        if !(j.limit.velocity > 0.0 && j.limit.effort > 0.0) {
            return Err(err(
                "joint",
                &j.name,
                format!(
                    "needs <limit> with a positive velocity and effort (got velocity {}, effort {})",
                    j.limit.velocity, j.limit.effort
                ),
            ));
        }
        let i = &link.inertia;
        joints.push(JointDescription {
            name: Some(j.name.clone()),
            a: None,
            d: None,
            alpha: None,
            theta_offset: 0.0,
            origin: Some(pose_origin(&placement)),
            axis: Some((axis / n).into()),
            q_min: lower,
            q_max: upper,
            qd_max: j.limit.velocity,
            tau_max: j.limit.effort,
            tau_min: None,
            qdd_max: None,
            dtau_max: None,
            mass: link.mass,
            com: link.com.into(),
            inertia: InertiaEntries::from_matrix(i),
            friction: None,
        });
    }
    // `fixed` is now the flange (the tip link) in the last moving body's frame.
    let tcp = match &opts.tcp_frame {
        None => None,
        Some(t) => {
            let Some((_, at)) = last_body.iter().find(|(l, _)| l == t) else {
                return Err(invalid(
                    file,
                    "tcp_frame",
                    format!(
                        "{t} is not a link fixed to the last moving link {}",
                        path_end(&path)
                    ),
                ));
            };
            let inv = Pose {
                r: fixed.r.transpose(),
                p: -(fixed.r.transpose() * fixed.p),
            };
            let in_flange = inv.compose(at);
            Some(super::TcpDescription {
                position: in_flange.p.into(),
                rpy: rpy_of(&in_flange.r),
            })
        }
    };
    Ok(ModelDescription {
        name: robot.name.clone(),
        gravity: [0.0, 0.0, -9.81],
        tcp_offset: 0.0,
        tcp,
        payload: None,
        flange: FrameDescription {
            origin: Some(pose_origin(&fixed)),
            ..FrameDescription::default()
        },
        ready: None,
        joint: joints,
    })
}

/// A joint type as URDF writes it.
fn type_name(t: &urdf_rs::JointType) -> String {
    format!("{t:?}").to_lowercase()
}

/// The child link of the last moving joint of a path.
fn path_end(path: &[&urdf_rs::Joint]) -> String {
    path.iter()
        .rev()
        .find(|j| j.joint_type != urdf_rs::JointType::Fixed)
        .map_or_else(String::new, |j| j.child.link.clone())
}

fn invalid(file: &str, field: &str, message: String) -> ModelError {
    ModelError::Invalid {
        file: file.to_string(),
        field: field.to_string(),
        message,
    }
}

/// Whether `target` lies below link `l`.
fn is_above(l: &str, target: &str, children: &HashMap<&str, Vec<&urdf_rs::Joint>>) -> bool {
    let mut stack = vec![l];
    while let Some(at) = stack.pop() {
        for j in children.get(at).map(Vec::as_slice).unwrap_or(&[]) {
            if j.child.link == target {
                return true;
            }
            stack.push(&j.child.link);
        }
    }
    false
}

fn origin_pose(o: &urdf_rs::Pose) -> Pose {
    Origin {
        xyz: o.xyz.0,
        rpy: o.rpy.0,
    }
    .pose()
}

/// The origin (xyz, rpy) of a pose.
pub fn pose_origin(p: &Pose) -> Origin {
    Origin {
        xyz: p.p.into(),
        rpy: rpy_of(&p.r),
    }
}

/// Roll, pitch, yaw of a rotation `R = Rz(yaw)·Ry(pitch)·Rx(roll)` (pitch in [−π/2, π/2]; yaw 0 at the
/// gimbal lock).
pub fn rpy_of(r: &Matrix3<f64>) -> [f64; 3] {
    let pitch = (-r[(2, 0)]).atan2(r[(0, 0)].hypot(r[(1, 0)]));
    if r[(0, 0)].hypot(r[(1, 0)]) < 1e-12 {
        [(-r[(1, 2)]).atan2(r[(1, 1)]), pitch, 0.0]
    } else {
        [
            r[(2, 1)].atan2(r[(2, 2)]),
            pitch,
            r[(1, 0)].atan2(r[(0, 0)]),
        ]
    }
}

/// The line (from 1) of `<tag ... name="name"`, if found.
fn line_of(text: &str, tag: &str, name: &str) -> Option<usize> {
    let open = format!("<{tag}");
    let mut from = 0;
    while let Some(k) = text[from..].find(&open) {
        let start = from + k;
        let end = text[start..].find('>').map_or(text.len(), |e| start + e);
        let head = &text[start..end];
        let named =
            head.contains(&format!("name=\"{name}\"")) || head.contains(&format!("name='{name}'"));
        // A robot's <joint> has a type; the <joint name=...> inside a <transmission> has none.
        if named && (tag != "joint" || head.contains("type=")) {
            return Some(text[..start].matches('\n').count() + 1);
        }
        from = start + open.len();
    }
    None
}
