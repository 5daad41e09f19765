//! `tspvc model`: JSON output against the library, and every bad input's error and exit code.

use std::path::PathBuf;
use std::process::Command;
use tspvc_controller::model::*;

fn tspvc(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tspvc"))
        .args(args)
        .output()
        .expect("run tspvc");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn nums(v: &serde_json::Value) -> Vec<f64> {
    match v {
        serde_json::Value::Array(a) => a.iter().flat_map(nums).collect(),
        x => vec![x.as_f64().expect("number")],
    }
}

#[test]
fn json_output_has_exactly_the_keys_and_matches_the_library() {
    let q = "0.1,-0.3,0.2,-2.2,0.1,2.0,0.7";
    let dq = "0.3,0.2,-0.4,0.5,-0.1,0.2,0.6";
    let ddq = "1,-2,0.5,1.5,-1,2,0.3";
    let (code, out, err) = tspvc(&[
        "model",
        "--q",
        q,
        "--dq",
        dq,
        "--ddq",
        ddq,
        "--length-scale",
        "1.05",
        "--mass-scale",
        "1.1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("one JSON object");
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "gravity",
            "jacobian",
            "jdot_qdot",
            "mass_matrix",
            "nonlinear",
            "tau",
            "tcp_pose"
        ]
    );
    assert_eq!(v["tcp_pose"].as_array().unwrap().len(), 4);
    assert_eq!(v["jacobian"].as_array().unwrap().len(), 6);
    assert_eq!(v["jacobian"][0].as_array().unwrap().len(), 7);

    let p = |s: &str| Vector7::from_iterator(s.split(',').map(|x| x.parse::<f64>().unwrap()));
    let (q, qd, qdd) = (p(q), p(dq), p(ddq));
    let m = Model::panda().perturbed(1.05, 1.1).unwrap();
    let mut d = Data::new();
    let close = |key: &str, ours: Vec<f64>| {
        let theirs = nums(&v[key]);
        assert_eq!(ours.len(), theirs.len(), "{key}");
        for (a, b) in ours.iter().zip(&theirs) {
            assert!((a - b).abs() < 1e-12, "{key}: {a} vs {b}");
        }
    };
    let rm = |m: &dyn Fn(usize, usize) -> f64, r: usize, c: usize| -> Vec<f64> {
        (0..r)
            .flat_map(|i| (0..c).map(move |j| (i, j)))
            .map(|(i, j)| m(i, j))
            .collect()
    };
    let t = forward_kinematics(&m, &mut d, &q).to_homogeneous();
    close("tcp_pose", rm(&|i, j| t[(i, j)], 4, 4));
    let j = tcp_jacobian(&m, &mut d, &q);
    close("jacobian", rm(&|i, k| j[(i, k)], 6, 7));
    close(
        "jdot_qdot",
        tcp_jdot_qdot(&m, &mut d, &q, &qd).as_slice().to_vec(),
    );
    let b = crba(&m, &mut d, &q);
    close("mass_matrix", rm(&|i, k| b[(i, k)], 7, 7));
    close("gravity", gravity(&m, &mut d, &q).as_slice().to_vec());
    close(
        "nonlinear",
        nonlinear_effects(&m, &mut d, &q, &qd).as_slice().to_vec(),
    );
    close("tau", rnea(&m, &mut d, &q, &qd, &qdd).as_slice().to_vec());
}

#[test]
fn text_output_shows_every_quantity() {
    let (code, out, _) = tspvc(&["model", "--q", "0,-0.3,0,-2.2,0,2.0,0.785"]);
    assert_eq!(code, 0);
    for title in [
        "TCP pose",
        "Jacobian",
        "J̇q̇",
        "mass matrix",
        "gravity",
        "nonlinear",
        "tau",
    ] {
        assert!(out.contains(title), "missing {title} in\n{out}");
    }
}

#[test]
fn bad_inputs_give_one_line_errors_and_exit_code_2() {
    let good = "0,-0.3,0,-2.2,0,2.0,0.785";
    let cases: &[(&[&str], &str)] = &[
        (
            &["model", "--q", "0,1,2"],
            "--q: expected 7 comma-separated numbers (one per joint), got 3",
        ),
        (
            &["model", "--q", "0,x,0,-2,0,2,0"],
            "--q: value 2 (joint 2) is not a number: \"x\"",
        ),
        (
            &["model", "--q", "0,NaN,0,-2,0,2,0"],
            "--q: value 2 (joint 2) must be finite",
        ),
        (
            &["model", "--q", good, "--dq", "1,2,3,4,5,6,7,8"],
            "--dq: expected 7 comma-separated numbers",
        ),
        (
            &["model", "--q", good, "--ddq", "1,2,3,inf,5,6,7"],
            "--ddq: value 4 (joint 4) must be finite",
        ),
        (
            &["model", "--q", "0,0,0,0,0,0,0", "--strict"],
            "--q: joint 4 = 0 is outside its limits [-3.0718, -0.0698]",
        ),
        (
            &["model", "--q", good, "--length-scale", "-1"],
            "--length-scale: must be a finite positive number, got -1",
        ),
        (
            &["model", "--q", good, "--mass-scale", "0"],
            "--mass-scale: must be a finite positive number, got 0",
        ),
        (
            &["model", "--q", good, "--model", "no/such/file.toml"],
            "cannot read model file no/such/file.toml",
        ),
    ];
    for (args, expected) in cases {
        let (code, out, err) = tspvc(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?} printed {out}");
        assert_eq!(err.lines().count(), 1, "{args:?}: not one line: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(expected),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn outside_limits_without_strict_is_a_warning() {
    let (code, out, err) = tspvc(&["model", "--q", "0,0,0,0,0,0,0", "--json"]);
    assert_eq!(code, 0);
    assert!(
        err.starts_with("warning: --q: joint 4 = 0 is outside its limits"),
        "{err}"
    );
    serde_json::from_str::<serde_json::Value>(&out).unwrap();
}

#[test]
fn bad_model_file_is_reported_with_its_field() {
    let dir = std::env::temp_dir().join(format!("tspvc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.toml");
    std::fs::write(&f, PANDA_TOML.replacen("mass = 0.646926", "mass = 0.0", 1)).unwrap();
    let (code, _, err) = tspvc(&[
        "model",
        "--q",
        "0,-0.3,0,-2.2,0,2.0,0.785",
        "--model",
        f.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("joint 2 (panda_joint2).mass: must be positive, got 0"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_setup_file_is_layered_under_the_flags() {
    // The same setup file for `plan` and `run`: [model] and [plan] from the file, a flag wins over it.
    let dir = std::env::temp_dir().join(format!("tspvc-cli-setup-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("setup.toml");
    std::fs::write(
        &f,
        "[model]\nlength_scale = 1.0\n[plan]\ngrid_intervals = 400\n[controller]\ncontroller = 2\n\
         [plant]\nmass_scale = 1.1\n[run]\ntail_ticks = 0\n",
    )
    .unwrap();
    let f = f.to_str().unwrap();
    let t_nom = |args: &[&str]| -> f64 {
        let out = dir.join("plan.json");
        let mut a = vec!["plan", "--out", out.to_str().unwrap()];
        a.extend_from_slice(args);
        let (code, _, err) = tspvc(&a);
        assert_eq!(code, 0, "{args:?}: {err}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        assert!(v["s"].as_array().unwrap().len() > 1);
        v["T_nom"].as_f64().unwrap()
    };
    let default = t_nom(&[]);
    let exact = t_nom(&["--length-scale", "1.0"]);
    // `plan` takes [model] and [plan] of the file (the file's [plant] and [run] are for `run`, and plan
    // refuses them: it has no plant).
    let plan_only = dir.join("plan-only.toml");
    std::fs::write(&plan_only, "[model]\nlength_scale = 1.0\n").unwrap();
    let from_file = t_nom(&["--config", plan_only.to_str().unwrap()]);
    assert_eq!(from_file, exact, "[model] length_scale of the file");
    let flag_wins = t_nom(&[
        "--config",
        plan_only.to_str().unwrap(),
        "--length-scale",
        "1.05",
    ]);
    assert_eq!(flag_wins, default, "--length-scale over the file");
    let (code, _, err) = tspvc(&["plan", "--config", f]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("plant") && err.contains("no such table"),
        "{err}"
    );
    // `run` takes all of it: Controller 2 on the exact model, plant masses x 1.1, 400 TOPP intervals.
    let (code, out, err) = tspvc(&["run", "--config", f, "--no-files", "--json"]);
    assert_eq!(code, 0, "{err}");
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    for k in [
        "completed",
        "T",
        "dP",
        "rmse_pos_mm",
        "max_torque_excess_Nm",
        "settle_ticks",
    ] {
        assert!(m.get(k).is_some(), "run --json has {k}: {m}");
    }
    let (_, text, _) = tspvc(&["run", "--config", f, "--no-files"]);
    assert!(
        text.starts_with("Controller 2 + PVC") && text.contains("plant masses x 1.1"),
        "{text}"
    );
    assert!(text.contains("controller model lengths x 1"), "{text}");
    // A flag over the file, and a bad key of the file named with its line.
    let (_, text, _) = tspvc(&["run", "--config", f, "--no-files", "--controller", "3"]);
    assert!(text.starts_with("Controller 3 + PVC"), "{text}");
    std::fs::write(dir.join("bad.toml"), "[controller]\nk_gama = 1.0\n").unwrap();
    let bad = dir.join("bad.toml");
    let (code, _, err) = tspvc(&["run", "--config", bad.to_str().unwrap(), "--no-files"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("k_gama") && err.contains("line 2"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A fresh folder `name` in the target's scratch space with the bundled Panda written into it as URDF: the
/// folder and the file.
fn panda_urdf_in(name: &str) -> (PathBuf, PathBuf) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("panda_dh.urdf");
    std::fs::write(&file, urdf::to_urdf(&Model::panda())).unwrap();
    (dir, file)
}

#[test]
fn a_urdf_model_file_gives_the_same_arm_as_the_bundled_model() {
    let (dir, file) = panda_urdf_in("cli_model_urdf");
    let q = "0.1,-0.3,0.2,-2.2,0.1,2.0,0.7";
    let dq = "0.3,0.2,-0.4,0.5,-0.1,0.2,0.6";
    let run = |model: Option<&str>| {
        let mut args = vec!["model", "--q", q, "--dq", dq, "--json"];
        if let Some(m) = model {
            args.extend(["--model", m]);
        }
        let (code, out, err) = tspvc(&args);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()
    };
    let (bundled, from_urdf) = (run(None), run(Some(file.to_str().unwrap())));
    // The URDF carries no TCP (the bundled model's is 0.1034 m beyond the flange): the dynamics agree, the
    // TCP pose does not.
    for key in ["mass_matrix", "gravity", "nonlinear", "tau"] {
        let (a, b) = (nums(&bundled[key]), nums(&from_urdf[key]));
        let d = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-9, "{key}: {d}");
    }
    // A URDF that is not one: the error names the file.
    let bad = dir.join("bad.urdf");
    std::fs::write(&bad, "<robot name=\"x\"><link").unwrap();
    let (code, _, err) = tspvc(&["model", "--q", q, "--model", bad.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("bad.urdf") && err.contains("not a readable URDF"),
        "{err}"
    );
}

#[test]
fn the_urdf_flags_pick_the_tcp_and_the_chain_and_refuse_a_toml_model() {
    let (dir, file) = panda_urdf_in("cli_urdf_flags");
    let file = file.to_str().unwrap();
    let t_nom = |args: &[&str]| -> (i32, Option<f64>, String) {
        let out = dir.join("plan.json");
        let mut a = vec!["plan", "--out", out.to_str().unwrap()];
        a.extend_from_slice(args);
        let (code, _, err) = tspvc(&a);
        let t = (code == 0).then(|| {
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
            v["T_nom"].as_f64().unwrap()
        });
        (code, t, err)
    };
    // The URDF Panda with the bundled model's TCP and ready pose (a URDF has neither) plans the paper's
    // circle as the bundled model does.
    let (_, bundled, _) = t_nom(&[]);
    let seed = "0,-0.3,0,-2.2,0,2.0,0.7853981633974483";
    let (code, urdf_t, err) = t_nom(&["--model", file, "--tcp-offset", "0.1034", "--seed", seed]);
    assert_eq!(code, 0, "{err}");
    let (bundled, urdf_t) = (bundled.unwrap(), urdf_t.unwrap());
    assert!((bundled - urdf_t).abs() < 1e-9, "{bundled} vs {urdf_t}");
    // The tip link names the chain's end: 5 moving joints up to the 5th link.
    let (code, _, err) = t_nom(&["--model", file, "--tip-link", "panda_joint5_link"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("5 moving joints"), "{err}");
    // A TCP frame that is not fixed to the last link.
    let (code, _, err) = t_nom(&["--model", file, "--tcp-frame", "panda_joint2_link"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("tcp_frame") && err.contains("panda_joint2_link"),
        "{err}"
    );
    // The URDF flags on the bundled (TOML) model: named.
    let (code, _, err) = t_nom(&["--tip-link", "flange"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("tip_link") && err.contains("URDF"), "{err}");
}
