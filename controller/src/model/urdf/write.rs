//! A model written as URDF (for viewers: Foxglove draws the arm from it).

use super::rpy_of;
use crate::model::{Model, NJ};
use nalgebra::{Matrix3, Vector3};
use std::fmt::Write;

/// The model as URDF: the base link, one link per joint frame (named after the joint: `<joint>_link`, or
/// `link<i>`) with its inertial (the loads merged), the joints with their placements about z, limits, a
/// fixed `flange` link, and cylinders along each link as visuals. The TCP is not written (a frame of the
/// model, not a link).
pub fn to_urdf(model: &Model) -> String {
    let names = model.joint_names();
    let links = link_names(model);
    let link_name = |i: usize| links[i].clone();
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(s, "<robot name=\"{}\">", xml_escape(&model.name));
    let _ = writeln!(s, "  <link name=\"base\"/>");
    let v = |v: &Vector3<f64>| format!("{:e} {:e} {:e}", v.x, v.y, v.z);
    let rpy = |r: &Matrix3<f64>| {
        let [a, b, c] = rpy_of(r);
        format!("{a:e} {b:e} {c:e}")
    };
    for (i, (l, joint_name)) in model.links.iter().zip(&names).enumerate() {
        let inertia = &l.inertia;
        let next = if i + 1 < NJ {
            model.translations[i + 1]
        } else {
            model.flange.p
        };
        let _ = writeln!(s, "  <link name=\"{}\">", xml_escape(&link_name(i)));
        let _ = writeln!(
            s,
            "    <inertial><origin xyz=\"{}\" rpy=\"0 0 0\"/><mass value=\"{:e}\"/>\
             <inertia ixx=\"{:e}\" ixy=\"{:e}\" ixz=\"{:e}\" iyy=\"{:e}\" iyz=\"{:e}\" izz=\"{:e}\"/></inertial>",
            v(&l.com),
            l.mass,
            inertia[(0, 0)],
            inertia[(0, 1)],
            inertia[(0, 2)],
            inertia[(1, 1)],
            inertia[(1, 2)],
            inertia[(2, 2)]
        );
        // A cylinder from this frame's origin to the next one's, to see the arm.
        let len = next.norm();
        if len > 1e-6 {
            let dir = next / len;
            let r = crate::model::axis_frame(&dir);
            let _ = writeln!(
                s,
                "    <visual><origin xyz=\"{}\" rpy=\"{}\"/><geometry><cylinder radius=\"0.04\" \
                 length=\"{len:e}\"/></geometry></visual>",
                v(&(next * 0.5)),
                rpy(&r)
            );
        }
        let _ = writeln!(s, "  </link>");
        let r = model.rotations[i].right_mul(&Matrix3::identity());
        let parent = if i == 0 {
            "base".to_string()
        } else {
            link_name(i - 1)
        };
        let lim = &model.limits;
        let _ = writeln!(
            s,
            "  <joint name=\"{}\" type=\"revolute\"><parent link=\"{}\"/><child link=\"{}\"/>\
             <origin xyz=\"{}\" rpy=\"{}\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"{:e}\" upper=\"{:e}\" velocity=\"{:e}\" effort=\"{:e}\"/></joint>",
            xml_escape(joint_name),
            xml_escape(&parent),
            xml_escape(&link_name(i)),
            v(&model.translations[i]),
            rpy(&r),
            lim.q_min[i],
            lim.q_max[i],
            lim.qd_max[i],
            lim.tau_max[i].min(-lim.tau_min[i])
        );
    }
    let _ = writeln!(s, "  <link name=\"{}\"/>", xml_escape(&links[NJ]));
    let _ = writeln!(
        s,
        "  <joint name=\"flange_joint\" type=\"fixed\"><parent link=\"{}\"/><child link=\"{}\"/>\
         <origin xyz=\"{}\" rpy=\"{}\"/></joint>",
        xml_escape(&link_name(NJ - 1)),
        xml_escape(&links[NJ]),
        v(&model.flange.p),
        rpy(&model.flange.r)
    );
    let _ = writeln!(s, "</robot>");
    s
}

/// The links [`to_urdf`] writes besides `base`: one per joint frame (`<joint name>_link`), then `flange`.
pub fn link_names(model: &Model) -> Vec<String> {
    let mut v: Vec<String> = model
        .joint_names()
        .iter()
        .map(|n| format!("{n}_link"))
        .collect();
    v.push("flange".into());
    v
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
