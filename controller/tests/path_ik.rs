//! Pose paths, the not-a-knot spline, and IK along the paper's circle.

use nalgebra::{Matrix3, SVector, Vector3};
use tspvc_controller::ik::*;
use tspvc_controller::model::*;
use tspvc_controller::paper;
use tspvc_controller::path::*;
use tspvc_controller::spline::CubicSpline;

fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

/// Checks p', p'', ω̄, ω̄' and the task frame's ω̄_a, ω̄_a' against central differences.
fn check_derivatives(path: &dyn PosePath, tol: f64) {
    let h = 1e-5;
    for k in 1..40 {
        let s = k as f64 / 40.0;
        let (a, m, b) = (path.eval(s - h), path.eval(s), path.eval(s + h));
        let close = |what: &str, x: Vector3<f64>, y: Vector3<f64>| {
            assert!(
                (x - y).norm() < tol * (1.0 + y.norm()),
                "{what} at s = {s}: {x} vs {y}"
            );
        };
        close("p'", m.dp, (b.p - a.p) / (2.0 * h));
        close("p''", m.ddp, (b.dp - a.dp) / (2.0 * h));
        close("w", m.w, vee(&((b.r - a.r) / (2.0 * h) * m.r.transpose())));
        close("w'", m.dw, (b.w - a.w) / (2.0 * h));
        close(
            "wa",
            m.wa,
            vee(&((b.ra - a.ra) / (2.0 * h) * m.ra.transpose())),
        );
        close("wa'", m.dwa, (b.wa - a.wa) / (2.0 * h));
        assert!((m.r.transpose() * m.r - Matrix3::identity()).norm() < 1e-12);
    }
}

/// The path of a path file's text, its derivatives checked with `check_derivatives(_, tol)`.
fn built_and_checked(text: &str, file: &str, tol: f64) -> Box<dyn PosePath> {
    let path = PathDescription::from_toml_str(text, file)
        .unwrap()
        .build(file)
        .unwrap();
    check_derivatives(path.as_ref(), tol);
    path
}

#[test]
fn the_paper_circle_has_the_papers_geometry() {
    let c = paper::circle().build("default").unwrap();
    let two_pi = 2.0 * std::f64::consts::PI;
    for k in 0..=20 {
        let s = k as f64 / 20.0;
        let p = c.eval(s);
        let want = Vector3::new(
            0.384 + 0.2 * (two_pi * s).cos(),
            0.2 * (two_pi * s).sin(),
            0.413,
        );
        assert!((p.p - want).norm() < 1e-15);
        assert!((p.ra - rotation_about(&Vector3::z(), two_pi * s)).norm() < 1e-14);
        // R_d = rot(x, π)·rot(x, π/4) = rot(x, 5π/4): the tool z-axis points down and tilts toward +y.
        let rd = rotation_about(&Vector3::x(), 1.25 * std::f64::consts::PI);
        assert!((p.r - rd).norm() < 1e-14);
        assert!(p.r[(2, 2)] < -0.7);
    }
    check_derivatives(c.as_ref(), 1e-7);
}

#[test]
fn line_and_pose_list_paths_have_consistent_derivatives() {
    let text = include_str!("data/line.toml");
    let line = built_and_checked(text, "line.toml", 1e-7);
    assert!((line.eval(1.0).p - Vector3::new(0.5, 0.2, 0.4)).norm() < 1e-15);
    let text = include_str!("data/poses.toml");
    let poses = built_and_checked(text, "poses.toml", 1e-5);
    // Interpolates the given poses at the ends.
    assert!((poses.eval(0.0).p - Vector3::new(0.4, 0.0, 0.4)).norm() < 1e-14);
    assert!((poses.eval(1.0).p - Vector3::new(0.45, -0.1, 0.4)).norm() < 1e-14);
}

#[test]
fn bad_path_descriptions_are_clear_errors() {
    let err = |t: &str| match PathDescription::from_toml_str(t, "p.toml") {
        Err(e) => e.to_string(),
        Ok(d) => d.build("p.toml").expect_err("must fail").to_string(),
    };
    assert!(err("[path]\ntype = \"circle\"\nradius = -1").contains("radius: must be at least"));
    assert!(err("[path]\ntype = \"circle\"\nu = [1,0,0]\nv = [1,1,0]").contains("orthogonal"));
    assert!(err("[path]\ntype = \"spiral\"").contains("spiral"));
    assert!(
        err("[path]\ntype = \"circle\"\norientation = [{ axis = \"w\", deg = 3 }]")
            .contains("unknown rotation axis")
    );
    assert!(
        err("[path]\ntype = \"circle\"\norientation = { quat = [1, 1, 0, 0] }")
            .contains("not a unit quaternion")
    );
    assert!(
        err("[path]\ntype = \"poses\"\n[[path.pose]]\nposition=[0,0,0]\norientation=[]")
            .contains("at least 2 poses")
    );
}

#[test]
fn not_a_knot_spline_reproduces_cubics_and_is_c2() {
    // A cubic polynomial is reproduced exactly by a not-a-knot spline on any knots.
    let f =
        |x: f64| SVector::<f64, 2>::new(1.0 - 2.0 * x + 3.0 * x * x - 4.0 * x * x * x, x * x * x);
    let df = |x: f64| SVector::<f64, 2>::new(-2.0 + 6.0 * x - 12.0 * x * x, 3.0 * x * x);
    let knots = [0.0, 0.1, 0.35, 0.4, 0.7, 1.0];
    let vals: Vec<_> = knots.iter().map(|&x| f(x)).collect();
    let sp = CubicSpline::new(&knots, &vals).unwrap();
    for k in 0..=50 {
        let x = k as f64 / 50.0;
        let p = sp.eval(x);
        assert!((p.y - f(x)).norm() < 1e-12, "value at {x}");
        assert!((p.dy - df(x)).norm() < 1e-10, "slope at {x}");
    }
    // With 4 and 3 knots too (single cubic / parabola).
    let sp4 = CubicSpline::new(&knots[..4], &vals[..4]).unwrap();
    assert!((sp4.eval(0.2).y - f(0.2)).norm() < 1e-12);
    let g = |x: f64| SVector::<f64, 1>::new(2.0 * x * x - x);
    let sp3 = CubicSpline::new(&[0.0, 0.3, 1.0], &[g(0.0), g(0.3), g(1.0)]).unwrap();
    assert!((sp3.eval(0.6).y - g(0.6)).norm() < 1e-12);
    // Continuity of the second derivative at interior knots for data that is not a cubic.
    let vals2: Vec<_> = knots
        .iter()
        .map(|&x| SVector::<f64, 1>::new((5.0 * x).sin()))
        .collect();
    let sp2 = CubicSpline::new(&knots, &vals2).unwrap();
    for &x in &knots[1..5] {
        let (a, b) = (
            sp2.eval_in(sp2.segment(x) - 1, x),
            sp2.eval_in(sp2.segment(x), x),
        );
        assert!(
            (a.ddy - b.ddy).norm() < 1e-10
                && (a.dy - b.dy).norm() < 1e-12
                && (a.y - b.y).norm() < 1e-14
        );
    }
    assert!(CubicSpline::<1>::new(&[0.0, 0.0], &[g(0.0), g(0.0)]).is_err());
}

#[test]
fn ik_along_the_paper_circle_on_the_105_model_reproduces_the_path() {
    let model = paper::controller_model(&Model::panda()).unwrap();
    let path = paper::circle().build("default").unwrap();
    let cfg = IkConfig::default();
    let jp = JointPath::from_path(&model, path.as_ref(), &Model::panda().ready, &cfg).unwrap();
    let (s, q) = jp.samples();
    assert_eq!(s.len(), cfg.samples);
    let mut d = Data::new();
    for (sk, qk) in s.iter().zip(q) {
        let t = forward_kinematics(&model, &mut d, qk);
        let want = path.eval(*sk);
        assert!((t.p - want.p).norm() <= 1e-6, "position at s = {sk}");
        assert!(
            log_so3(&(want.r * t.r.transpose())).norm() <= 1e-6,
            "orientation at s = {sk}"
        );
        assert!(
            model.first_outside_limits(qk).is_none(),
            "limits at s = {sk}"
        );
    }
    assert!(jp.max_position_residual <= 1e-6 && jp.max_orientation_residual <= 1e-6);
    // Between the samples the spline stays on the path to well below a micrometre.
    for k in 0..1000 {
        let sm = (k as f64 + 0.5) / 1000.0;
        let t = forward_kinematics(&model, &mut d, &jp.eval(sm).q);
        assert!(
            (t.p - path.eval(sm).p).norm() < 1e-6,
            "spline off the path at s = {sm}"
        );
    }
}

#[test]
fn unreachable_poses_and_jumps_name_the_s() {
    let model = Model::panda();
    let far = PathDescription::Line {
        from: [0.4, 0.0, 0.4],
        to: [1.6, 0.0, 0.4],
        orientation: OrientationDescription::Rotations(vec![ElementaryRotation::deg('x', 180.0)]),
        orientation_to: None,
    }
    .build("far")
    .unwrap();
    let cfg = IkConfig {
        samples: 51,
        ..IkConfig::default()
    };
    let e = JointPath::from_path(&model, far.as_ref(), &Model::panda().ready, &cfg).unwrap_err();
    match e {
        // Near full stretch the elbow either cannot follow (unreachable, at a limit) or moves so fast that
        // neighbouring samples are far apart; the Panda reaches about 0.855 m from its shoulder.
        IkError::Unreachable { s, .. }
        | IkError::JointLimit { s, .. }
        | IkError::Jump { s, .. } => {
            assert!(s > 0.2 && s < 0.9, "{e}");
        }
        other => panic!("unexpected {other}"),
    }
    assert!(e.to_string().contains("s = 0."), "{e}");
    let bad_seed = JointPath::from_path(&model, far.as_ref(), &Vector7::zeros(), &cfg).unwrap_err();
    assert!(
        bad_seed
            .to_string()
            .contains("joint 4 = 0 is outside its limits"),
        "{bad_seed}"
    );
    // Too coarse a sampling of the circle makes the joints jump more than allowed.
    let circle = paper::circle().build("c").unwrap();
    let coarse = IkConfig {
        samples: 5,
        max_jump: 0.1,
        ..IkConfig::default()
    };
    let e =
        JointPath::from_path(&model, circle.as_ref(), &Model::panda().ready, &coarse).unwrap_err();
    assert!(matches!(e, IkError::Jump { .. }), "{e}");
    assert!(
        e.to_string().contains("between s = 0.0000 and s = 0.2500"),
        "{e}"
    );
}
