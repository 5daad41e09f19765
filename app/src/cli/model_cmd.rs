//! `tspvc model`: evaluate the rigid-body model at one state.

use clap::Args;
use nalgebra::{Matrix, Storage};
use serde_json::json;
use std::path::PathBuf;
use tspvc_controller::model::*;

#[derive(Args, Debug)]
pub struct ModelArgs {
    /// Joint positions q (rad), seven comma-separated numbers.
    #[arg(long, allow_hyphen_values = true)]
    pub q: String,
    /// Joint velocities q̇ (rad/s); zero when absent.
    #[arg(long, allow_hyphen_values = true)]
    pub dq: Option<String>,
    /// Joint accelerations q̈ (rad/s²) for τ = RNEA(q, q̇, q̈); zero when absent.
    #[arg(long, allow_hyphen_values = true)]
    pub ddq: Option<String>,
    /// Model file: TOML, or the robot's URDF (.urdf); the bundled Panda when absent.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Multiply every length of the model (DH a, d, TCP offset, CoM offsets).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub length_scale: f64,
    /// Multiply every mass and inertia tensor of the model.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub mass_scale: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Treat q outside the joint limits as an error instead of a warning.
    #[arg(long)]
    pub strict: bool,
}

/// Everything `tspvc model` prints.
pub struct ModelReport {
    pub tcp_pose: nalgebra::Matrix4<f64>,
    pub jacobian: Matrix6x7,
    pub jdot_qdot: nalgebra::Vector6<f64>,
    pub mass_matrix: Matrix7,
    pub gravity: Vector7,
    pub nonlinear: Vector7,
    pub tau: Vector7,
}

pub fn evaluate(model: &Model, q: &Vector7, qd: &Vector7, qdd: &Vector7) -> ModelReport {
    let mut d = Data::new();
    let k = tcp_kinematics(model, &mut d, q, qd);
    ModelReport {
        tcp_pose: k.pose.to_homogeneous(),
        jacobian: k.jacobian,
        jdot_qdot: k.jdot_qdot,
        mass_matrix: crba(model, &mut d, q),
        gravity: gravity(model, &mut d, q),
        nonlinear: nonlinear_effects(model, &mut d, q, qd),
        tau: rnea(model, &mut d, q, qd, qdd),
    }
}

fn rows<R: nalgebra::Dim, C: nalgebra::Dim, S: Storage<f64, R, C>>(
    m: &Matrix<f64, R, C, S>,
) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

impl ModelReport {
    pub fn to_json(&self) -> serde_json::Value {
        let v = |x: &[f64]| x.to_vec();
        json!({
            "tcp_pose": rows(&self.tcp_pose),
            "jacobian": rows(&self.jacobian),
            "jdot_qdot": v(self.jdot_qdot.as_slice()),
            "mass_matrix": rows(&self.mass_matrix),
            "gravity": v(self.gravity.as_slice()),
            "nonlinear": v(self.nonlinear.as_slice()),
            "tau": v(self.tau.as_slice()),
        })
    }

    pub fn to_text(&self, model: &Model) -> String {
        let mut s = format!(
            "model: {} (length scale {}, mass scale {})\n",
            model.name, model.length_scale, model.mass_scale
        );
        let mat = |title: &str, r: Vec<Vec<f64>>, s: &mut String| {
            s.push_str(title);
            s.push('\n');
            for row in r {
                s.push_str("  ");
                for x in row {
                    s.push_str(&format!("{:>11.6}", x + 0.0)); // + 0.0 prints -0 as 0
                }
                s.push('\n');
            }
        };
        mat("TCP pose (4x4, base frame):", rows(&self.tcp_pose), &mut s);
        mat(
            "Jacobian (6x7, rows vx vy vz wx wy wz):",
            rows(&self.jacobian),
            &mut s,
        );
        mat("J̇q̇ (6):", vec![self.jdot_qdot.as_slice().to_vec()], &mut s);
        mat("mass matrix B (7x7):", rows(&self.mass_matrix), &mut s);
        mat(
            "gravity g (Nm):",
            vec![self.gravity.as_slice().to_vec()],
            &mut s,
        );
        mat(
            "nonlinear n = C q̇ + g (Nm):",
            vec![self.nonlinear.as_slice().to_vec()],
            &mut s,
        );
        mat(
            "tau = B q̈ + n (Nm):",
            vec![self.tau.as_slice().to_vec()],
            &mut s,
        );
        s
    }
}

pub fn run(a: &ModelArgs) -> Result<(), super::CliError> {
    let q = super::parse_joint_vector("--q", &a.q)?;
    let qd = match &a.dq {
        Some(t) => super::parse_joint_vector("--dq", t)?,
        None => Vector7::zeros(),
    };
    let qdd = match &a.ddq {
        Some(t) => super::parse_joint_vector("--ddq", t)?,
        None => Vector7::zeros(),
    };
    let model = super::load_model(a.model.as_deref(), a.length_scale, a.mass_scale)?;
    super::check_limits(&model, "--q", &q, a.strict)?;
    let r = evaluate(&model, &q, &qd, &qdd);
    if a.json {
        println!("{}", r.to_json());
    } else {
        print!("{}", r.to_text(&model));
    }
    Ok(())
}
