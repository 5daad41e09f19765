//! Properties of the model algorithms on random states, perturbations, and model-file checks.

use tspvc_controller::model::*;
use tspvc_controller::testing::Rng;

/// Random states per property.
const STATES: usize = 200;

/// Runs `check` on STATES random Panda states drawn from `Rng(seed)`, with one `Data` for all of them.
fn on_random_states(seed: u64, mut check: impl FnMut(&Model, &mut Data, &mut Rng)) {
    let m = Model::panda();
    let mut d = Data::new();
    let mut rng = Rng(seed);
    for _ in 0..STATES {
        check(&m, &mut d, &mut rng);
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    on_random_states(1, |m, d, rng| {
        let q = rng.q(m);
        let b = crba(m, d, &q);
        assert!((b - b.transpose()).abs().max() < 1e-14);
        let eig = b.symmetric_eigenvalues();
        assert!(eig.min() > 1e-4, "eigenvalues {eig} at q = {q}");
    });
}

#[test]
fn rnea_is_b_qdd_plus_n_and_forward_dynamics_inverts_it() {
    on_random_states(2, |m, d, rng| {
        let (q, qd, qdd) = (rng.q(m), rng.v(2.0), rng.v(10.0));
        let tau = rnea(m, d, &q, &qd, &qdd);
        let b = crba(m, d, &q);
        let n = nonlinear_effects(m, d, &q, &qd);
        assert!((tau - (b * qdd + n)).abs().max() < 1e-10);
        let back = forward_dynamics(m, d, &q, &qd, &tau).unwrap();
        assert!((back - qdd).abs().max() < 1e-8, "{back} vs {qdd}");
        // g = RNEA(q, 0, 0)
        let g = gravity(m, d, &q);
        let g2 = rnea(m, d, &q, &Vector7::zeros(), &Vector7::zeros());
        assert!((g - g2).abs().max() < 1e-12);
    });
}

#[test]
fn jacobian_matches_finite_differences_of_forward_kinematics() {
    let h = 1e-6;
    on_random_states(3, |m, d, rng| {
        let q = rng.q(m);
        let j = tcp_jacobian(m, d, &q);
        for k in 0..NJ {
            let mut qp = q;
            qp[k] += h;
            let mut qm = q;
            qm[k] -= h;
            let tp = forward_kinematics(m, d, &qp);
            let tm = forward_kinematics(m, d, &qm);
            let dp = (tp.p - tm.p) / (2.0 * h);
            // Angular velocity from Ṙ Rᵀ = S(ω).
            let t0 = forward_kinematics(m, d, &q);
            let s = (tp.r - tm.r) / (2.0 * h) * t0.r.transpose();
            let w = nalgebra::Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)]);
            for r in 0..3 {
                assert!((j[(r, k)] - dp[r]).abs() < 1e-8, "linear row {r} col {k}");
                assert!(
                    (j[(r + 3, k)] - w[r]).abs() < 1e-8,
                    "angular row {r} col {k}"
                );
            }
        }
    });
}

#[test]
fn jdot_qdot_matches_directional_difference_of_the_jacobian() {
    let h = 1e-6;
    on_random_states(4, |m, d, rng| {
        let (q, qd) = (rng.q(m), rng.v(2.0));
        let jd = tcp_jdot_qdot(m, d, &q, &qd);
        let jp = tcp_jacobian(m, d, &(q + qd * h));
        let jm = tcp_jacobian(m, d, &(q - qd * h));
        let fd = (jp - jm) / (2.0 * h) * qd;
        assert!((jd - fd).abs().max() < 1e-7, "{jd} vs {fd}");
    });
}

#[test]
fn energy_of_a_free_swing_without_gravity_is_conserved_by_rk4() {
    let mut desc = ModelDescription::from_toml_str(PANDA_TOML, "panda").unwrap();
    desc.gravity = [0.0; 3];
    let m = Model::from_description(desc, "panda").unwrap();
    let mut d = Data::new();
    let mut q = Vector7::from_column_slice(&[0.3, -0.4, 0.2, -2.0, 0.5, 1.8, 0.4]);
    let mut qd = Vector7::from_column_slice(&[0.8, -0.6, 1.0, 0.7, -1.2, 0.9, 1.5]);
    let e0 = kinetic_energy(&m, &mut d, &q, &qd);
    let dt = 1e-3;
    let zero = Vector7::zeros();
    for _ in 0..1000 {
        let f = |q: &Vector7, v: &Vector7| forward_dynamics(&m, &mut d, q, v, &zero);
        let (dq, dqd) = rk4_increment(&q, &qd, dt, f).unwrap();
        q += dq;
        qd += dqd;
    }
    let mut d2 = Data::new();
    let e1 = kinetic_energy(&m, &mut d2, &q, &qd);
    assert!(e0 > 0.1);
    assert!(((e1 - e0) / e0).abs() < 1e-8, "energy drift {e0} -> {e1}");
}

#[test]
fn perturbations_scale_what_they_should_and_nothing_else() {
    let m = Model::panda();
    let l = m.perturbed(1.05, 1.0).unwrap();
    let w = m.perturbed(1.0, 1.1).unwrap();
    let mut d = Data::new();
    let q = Vector7::from_column_slice(&[0.1, -0.3, 0.2, -2.2, 0.1, 2.0, 0.7]);
    let qd = Vector7::from_column_slice(&[0.3, 0.2, -0.4, 0.5, -0.1, 0.2, 0.6]);
    let qdd = Vector7::from_column_slice(&[1.0, -2.0, 0.5, 1.5, -1.0, 2.0, 0.3]);
    // Lengths: every position scales by 1.05 (all lengths scale), rotations unchanged.
    let t0 = forward_kinematics(&m, &mut d, &q);
    let frames0 = d.o_m;
    let t1 = forward_kinematics(&l, &mut d, &q);
    assert!((t1.p - t0.p * 1.05).norm() < 1e-14);
    assert!((t1.r - t0.r).norm() < 1e-14);
    for (now, before) in d.o_m.iter().zip(&frames0) {
        assert!((now.p - before.p * 1.05).norm() < 1e-14);
    }
    assert!((l.description.flange.d.unwrap() - 0.107 * 1.05).abs() < 1e-15);
    assert!((l.description.joint[0].d.unwrap() - 0.333 * 1.05).abs() < 1e-15);
    assert!((l.description.tcp_offset - 0.1034 * 1.05).abs() < 1e-15);
    for i in 0..NJ {
        assert_eq!(l.links[i].mass, m.links[i].mass);
        assert_eq!(l.links[i].inertia, m.links[i].inertia);
        assert!((l.links[i].com - m.links[i].com * 1.05).norm() < 1e-15);
        assert_eq!(w.links[i].com, m.links[i].com);
        assert!((w.links[i].mass - m.links[i].mass * 1.1).abs() < 1e-14);
        assert!((w.links[i].inertia - m.links[i].inertia * 1.1).norm() < 1e-14);
    }
    // Mass scale: kinematics unchanged, every dynamic term scales by 1.1.
    let tw = forward_kinematics(&w, &mut d, &q);
    assert_eq!(tw, t0);
    let tau0 = rnea(&m, &mut d, &q, &qd, &qdd);
    let tau1 = rnea(&w, &mut d, &q, &qd, &qdd);
    assert!((tau1 - tau0 * 1.1).abs().max() < 1e-12);
    // Limits are never perturbed.
    assert_eq!(l.limits, m.limits);
    assert_eq!(w.limits, m.limits);
    assert_eq!(l.length_scale, 1.05);
    assert_eq!(w.mass_scale, 1.1);
    assert!(m.perturbed(0.0, 1.0).is_err());
    assert!(m.perturbed(1.0, f64::NAN).is_err());
}

fn edited(f: impl Fn(&str) -> String) -> Result<Model, ModelError> {
    Model::from_toml_str(&f(PANDA_TOML), "edited.toml")
}

#[test]
fn model_file_errors_name_what_is_wrong_and_where() {
    let msg = |r: Result<Model, ModelError>| r.expect_err("must fail").to_string();
    // Missing field.
    let e = msg(edited(|s| s.replacen("mass = 0.646926", "", 1)));
    assert!(e.contains("edited.toml") && e.contains("mass"), "{e}");
    // A [tcp] frame with the file's tcp_offset: the TCP lies that far along the frame's z axis.
    let m = edited(|s| {
        format!("{s}\n[tcp]\nposition = [0.0, 0.0, 0.2]\nrpy = [1.5707963267948966, 0.0, 0.0]\n")
    })
    .unwrap();
    let t = m.tcp_in_flange();
    let want = nalgebra::Vector3::new(0.0, -0.1034, 0.2);
    assert!((t.p - want).norm() < 1e-12, "{:?}", t.p);
    // Wrong count.
    let e = msg(edited(|s| {
        let cut = s.rfind("[[joint]]").unwrap();
        s[..cut].to_string()
    }));
    assert!(e.contains("expected 7 [[joint]] entries, found 6"), "{e}");
    // Non-positive mass.
    let e = msg(edited(|s| s.replacen("mass = 0.646926", "mass = -0.6", 1)));
    assert!(
        e.contains("joint 2 (panda_joint2).mass") && e.contains("positive"),
        "{e}"
    );
    // Inertia not positive definite.
    let e = msg(edited(|s| s.replacen("xx = 0.007962", "xx = -0.007962", 1)));
    assert!(
        e.contains("joint 2 (panda_joint2).inertia") && e.contains("not positive definite"),
        "{e}"
    );
    // q_min > q_max.
    let e = msg(edited(|s| s.replacen("q_max = -0.0698", "q_max = -3.5", 1)));
    assert!(
        e.contains("joint 4 (panda_joint4).q_min") && e.contains("greater than q_max"),
        "{e}"
    );
    // Unknown field, syntax error.
    let e = msg(edited(|s| {
        s.replacen("mass = 4.970684", "mass = 4.970684\nmas = 1.0", 1)
    }));
    assert!(e.contains("mas"), "{e}");
    // The ready pose: one angle per joint, inside the limits.
    let e = msg(edited(|s| {
        s.replacen("ready = [0.0, -0.3,", "ready = [-0.3,", 1)
    }));
    assert!(
        e.contains("ready") && e.contains("expected 7 joint angles, found 6"),
        "{e}"
    );
    let e = msg(edited(|s| {
        s.replacen("-2.2, 0.0, 2.0,", "0.5, 0.0, 2.0,", 1)
    }));
    assert!(
        e.contains("ready[3]") && e.contains("joint 4 at 0.5 is outside its limits"),
        "{e}"
    );
    let e = msg(tspvc_controller::files::read_model("no/such/model.toml"));
    assert!(e.contains("no/such/model.toml"), "{e}");
}

#[test]
fn forward_kinematics_of_general_dh_angles_matches_the_product_of_transforms() {
    // The Panda's alphas are 0 and ±π/2 (a fast path); other angles take the general one.
    let mut desc = ModelDescription::from_toml_str(PANDA_TOML, "panda").unwrap();
    for (j, alpha) in
        desc.joint
            .iter_mut()
            .zip([0.3, -1.2, 2.5, 0.0, std::f64::consts::FRAC_PI_2, -0.7, 3.0])
    {
        j.alpha = Some(alpha);
        j.theta_offset = 0.1 * alpha;
    }
    let m = Model::from_description(desc.clone(), "general").unwrap();
    let mut d = Data::new();
    let mut rng = Rng(9);
    for _ in 0..50 {
        let q = rng.q(&m);
        let tcp = forward_kinematics(&m, &mut d, &q);
        let mut t = nalgebra::Matrix4::identity();
        let dh = |a: f64, dd: f64, alpha: f64, theta: f64| {
            let mut rx = nalgebra::Matrix4::identity();
            rx.fixed_view_mut::<3, 3>(0, 0).copy_from(&rot_x(alpha));
            let mut rz = nalgebra::Matrix4::identity();
            rz.fixed_view_mut::<3, 3>(0, 0).copy_from(&rot_z(theta));
            let tx = nalgebra::Matrix4::new_translation(&nalgebra::Vector3::new(a, 0.0, 0.0));
            let tz = nalgebra::Matrix4::new_translation(&nalgebra::Vector3::new(0.0, 0.0, dd));
            rx * tx * rz * tz
        };
        for (i, j) in desc.joint.iter().enumerate() {
            t *= dh(
                j.a.unwrap(),
                j.d.unwrap(),
                j.alpha.unwrap(),
                q[i] + j.theta_offset,
            );
            assert!(
                (t - d.o_m[i].to_homogeneous()).abs().max() < 1e-12,
                "frame {}",
                i + 1
            );
        }
        let f = &desc.flange;
        t *= dh(f.a.unwrap(), f.d.unwrap(), f.alpha.unwrap(), f.theta_offset);
        t *= nalgebra::Matrix4::new_translation(&nalgebra::Vector3::new(0.0, 0.0, desc.tcp_offset));
        assert!((t - tcp.to_homogeneous()).abs().max() < 1e-12);
    }
}

#[test]
fn the_ready_pose_comes_from_the_model_file_or_the_middle_of_the_ranges() {
    let m = Model::panda();
    let qr = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, std::f64::consts::FRAC_PI_4];
    assert_eq!(
        m.ready,
        Vector7::from(qr),
        "the bundled Panda's ready pose is qr"
    );
    let without = Model::from_toml_str(
        &PANDA_TOML.replacen("ready = [", "# ready = [", 1),
        "no-ready.toml",
    )
    .unwrap();
    assert_eq!(without.ready, without.q_mid());
    // Perturbations keep it.
    assert_eq!(m.perturbed(1.05, 1.1).unwrap().ready, m.ready);
}
