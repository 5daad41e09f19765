//! TOPP on the Panda model (docs/equations.md §6.2 and §6.11): the three-RNEA coefficients reproduce inverse
//! dynamics, and the solved profile keeps the RNEA torques and the joint speeds within the limits.

use tspvc_controller::model::{rnea, Data, Model, Vector7};
use tspvc_controller::topp::{solve, torque_coefficients, Scheme, ToppError, ToppProblem};

/// q(s) = q_a + (q_b − q_a)s + w s(1 − s), inside the Panda limits.
fn path(n: usize) -> (Vec<f64>, Vec<Vector7>, Vec<Vector7>, Vec<Vector7>) {
    let qa = Vector7::from([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8]);
    let qb = Vector7::from([1.0, 0.3, -0.5, -1.2, 0.6, 2.2, -0.3]);
    let w = Vector7::from([0.4, -0.3, 0.5, 0.2, -0.4, 0.3, 0.6]);
    let grid = ToppProblem::uniform_grid(n);
    let q = grid
        .iter()
        .map(|&s| qa + (qb - qa) * s + w * (s * (1.0 - s)))
        .collect();
    let dq = grid
        .iter()
        .map(|&s| (qb - qa) + w * (1.0 - 2.0 * s))
        .collect();
    let ddq = grid.iter().map(|_| w * -2.0).collect();
    (grid, q, dq, ddq)
}

#[test]
fn coefficients_reproduce_rnea_for_any_path_speed_and_acceleration() {
    let m = Model::panda();
    let mut d = Data::new();
    let (grid, q, dq, ddq) = path(50);
    for qi in &q {
        assert_eq!(m.first_outside_limits(qi), None);
    }
    let co = torque_coefficients(&m, &q, &dq, &ddq).unwrap();
    assert_eq!((co.a.len(), co.b.len(), co.c.len()), (51, 51, 51));
    for i in 0..grid.len() {
        for (u, x) in [(0.0, 0.0), (3.0, 0.5), (-7.0, 2.0), (1.5, 10.0)] {
            let tau = rnea(
                &m,
                &mut d,
                &q[i],
                &(dq[i] * f64::sqrt(x)),
                &(dq[i] * u + ddq[i] * x),
            );
            let lin = co.a[i] * u + co.b[i] * x + co.c[i];
            assert!(
                (lin - tau).abs().max() < 1e-9 * (1.0 + tau.abs().max()),
                "i={i}: {lin} vs {tau}"
            );
        }
    }
    // Mismatched lengths are reported.
    assert_eq!(
        torque_coefficients(&m, &q, &dq[..10], &ddq).unwrap_err(),
        ToppError::Dimension {
            what: "dq (grid points)",
            expected: 51,
            got: 10
        }
    );
}

#[test]
fn panda_profile_respects_rnea_torques_and_joint_speeds() {
    let m = Model::panda();
    let mut d = Data::new();
    let lim = m.limits;
    let n = 300;
    for scheme in [Scheme::Collocation, Scheme::Interpolation] {
        let (grid, q, dq, ddq) = path(n);
        let p = ToppProblem::from_joint_path(&m, grid.clone(), &q, &dq, &ddq, true)
            .unwrap()
            .with_scheme(scheme);
        let pr = solve(&p).unwrap();
        let t = pr.t_nom();
        assert!(t.is_finite() && t > 0.1 && t < 10.0, "{scheme:?}: T = {t}");
        let mut worst: f64 = f64::NEG_INFINITY;
        let mut speed_bound = 0;
        for i in 0..n {
            let mut pts = vec![(i, pr.u[i], pr.x[i])];
            if scheme == Scheme::Interpolation {
                pts.push((i + 1, pr.u[i], pr.x[i + 1]));
            }
            for (j, u, x) in pts {
                let qd = dq[j] * x.sqrt();
                let tau = rnea(&m, &mut d, &q[j], &qd, &(dq[j] * u + ddq[j] * x));
                for k in 0..7 {
                    let scale = lim.tau_max[k] - lim.tau_min[k];
                    worst = worst
                        .max((tau[k] - lim.tau_max[k]) / scale)
                        .max((lim.tau_min[k] - tau[k]) / scale);
                    assert!(
                        qd[k].abs() <= lim.qd_max[k] * (1.0 + 1e-9),
                        "{scheme:?} i={i} joint {k}"
                    );
                }
                speed_bound += (x >= p.stages[j].x_max * (1.0 - 1e-9)) as usize;
            }
        }
        assert!(
            worst <= 1e-9,
            "{scheme:?}: relative torque violation {worst:e}"
        );
        // Either a torque or a joint speed is at its limit somewhere.
        assert!(
            worst > -1e-9 || speed_bound > 0,
            "{scheme:?}: nothing is at a limit"
        );
    }
}
