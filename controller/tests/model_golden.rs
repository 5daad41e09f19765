//! Every quantity of every case of the Pinocchio golden file (tests/data/panda_golden.json) to 1e-9.

use nalgebra::DMatrix;
use serde_json::Value;
use tspvc_controller::model::*;

const TOL: f64 = 1e-9;

fn golden() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/panda_golden.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("golden file")).expect("json")
}

fn vec7(v: &Value) -> Vector7 {
    Vector7::from_column_slice(&floats(v))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn mat(v: &Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn check(case: &str, what: &str, ours: &[f64], theirs: &[f64]) {
    assert_eq!(ours.len(), theirs.len(), "{case}: {what}: length");
    let err = ours
        .iter()
        .zip(theirs)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        err <= TOL,
        "{case}: {what}: max abs error {err:e} > {TOL:e}\nours   {ours:?}\ntheirs {theirs:?}"
    );
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    m.transpose().iter().copied().collect()
}

#[test]
fn every_golden_case_matches_pinocchio() {
    let g = golden();
    let model = Model::panda();
    let mut data = Data::new();
    let cases = g["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 5);
    for c in cases {
        let name = c["name"].as_str().unwrap();
        let q = vec7(&c["q"]);
        let qd = vec7(&c["qd"]);
        let qdd = vec7(&c["qdd"]);

        // Ours against the case's entry of the same name: a rows×cols matrix (ours column-major as nalgebra
        // stores it, the file's row by row), or a vector.
        let matrix = |what: &str, rows: usize, cols: usize, ours: &[f64]| {
            check(
                name,
                what,
                &row_major(&DMatrix::from_column_slice(rows, cols, ours)),
                &row_major(&mat(&c[what])),
            )
        };
        let vector = |what: &str, ours: &[f64]| check(name, what, ours, &floats(&c[what]));

        let tcp = forward_kinematics(&model, &mut data, &q);
        matrix("T_tcp", 4, 4, tcp.to_homogeneous().as_slice());
        matrix("T_flange", 4, 4, data.flange.to_homogeneous().as_slice());

        let j = tcp_jacobian(&model, &mut data, &q);
        matrix("J_tcp", 6, 7, j.as_slice());

        let jd = tcp_jdot_qdot(&model, &mut data, &q, &qd);
        vector("Jdot_qd_tcp", jd.as_slice());

        let k = tcp_kinematics(&model, &mut data, &q, &qd);
        check(
            name,
            "tcp_kinematics.jacobian",
            k.jacobian.as_slice(),
            j.as_slice(),
        );
        check(
            name,
            "tcp_kinematics.jdot_qdot",
            k.jdot_qdot.as_slice(),
            jd.as_slice(),
        );

        let b = crba(&model, &mut data, &q);
        matrix("M", 7, 7, b.as_slice());
        vector("g", gravity(&model, &mut data, &q).as_slice());
        vector(
            "n",
            nonlinear_effects(&model, &mut data, &q, &qd).as_slice(),
        );
        vector(
            "tau_rnea",
            rnea(&model, &mut data, &q, &qd, &qdd).as_slice(),
        );
        let qdd0 = forward_dynamics(&model, &mut data, &q, &qd, &Vector7::zeros()).unwrap();
        vector("qdd_aba_zero_torque", qdd0.as_slice());
        check(
            name,
            "kinetic_energy",
            &[kinetic_energy(&model, &mut data, &q, &qd)],
            &[c["kinetic_energy"].as_f64().unwrap()],
        );
        check(
            name,
            "potential_energy",
            &[potential_energy(&model, &mut data, &q)],
            &[c["potential_energy"].as_f64().unwrap()],
        );
        vector("tau_friction", friction_torque(&model, &qd).as_slice());
    }
}

#[test]
fn gravity_sanity_pose_matches() {
    let g = golden();
    let s = &g["sanity_checks"]["gravity_at_elbow90"];
    let model = Model::panda();
    let mut data = Data::new();
    check(
        "elbow90",
        "g",
        gravity(&model, &mut data, &vec7(&s["q"])).as_slice(),
        vec7(&s["g"]).as_slice(),
    );
}
