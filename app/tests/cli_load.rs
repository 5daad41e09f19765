//! End-effector loads on the command line (`--payload*` for the controller's model, `--plant-payload*` for
//! the simulated robot), the PVC law switch, and `tspvc robustness`.

use std::process::Command;

fn tspvc(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tspvc"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .expect("run tspvc");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn run_json(args: &[&str]) -> serde_json::Value {
    let mut a = vec!["run", "--no-files", "--json"];
    a.extend_from_slice(args);
    let (code, out, err) = tspvc(&a);
    assert_eq!(code, 0, "tspvc {a:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

#[test]
fn an_unmodelled_hand_breaks_the_paper_pvc_and_not_the_robust_one() {
    let hand = [
        "--controller",
        "3",
        "--plant-payload",
        "controller/models/franka_hand.toml",
    ];
    let robust = run_json(&hand);
    let paper = run_json(&[&hand[..], &["--pvc-mode", "paper"]].concat());
    assert!(robust["completed"].as_bool().unwrap());
    assert!(f(&robust, "rmse_pos_mm") < 10.0, "{robust}");
    assert!(f(&paper, "rmse_pos_mm") > 20.0, "{paper}");
    // The same load in the controller's model as well (modelled): back to the no-load accuracy.
    let modelled = run_json(
        &[
            &hand[..],
            &["--payload", "controller/models/franka_hand.toml"],
        ]
        .concat(),
    );
    assert!(f(&modelled, "rmse_pos_mm") < 5.0, "{modelled}");
}

#[test]
fn a_load_by_parts_plans_a_slower_profile() {
    let (code, light, err) = tspvc(&["plan"]);
    assert_eq!(code, 0, "{err}");
    let (code, heavy, err) = tspvc(&["plan", "--payload-mass", "3", "--payload-com", "0,0,0.1"]);
    assert_eq!(code, 0, "{err}");
    let t_nom = |text: &str| -> f64 {
        let line = text
            .lines()
            .find(|l| l.starts_with("T_nom = "))
            .expect("T_nom line");
        line["T_nom = ".len()..]
            .split_whitespace()
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(
        t_nom(&heavy) > t_nom(&light) + 0.01,
        "T_nom {} with 3 kg, {} without",
        t_nom(&heavy),
        t_nom(&light)
    );
}

#[test]
fn bad_loads_are_usage_errors_that_name_the_flag_or_the_file() {
    let cases: &[(&[&str], &str)] = &[
        (&["--payload-mass", "-1"], "--payload-mass"),
        (
            &["--payload-com", "1,2"],
            "expected 3 comma-separated numbers",
        ),
        (
            &["--plant-payload-inertia", "1,0,0,1,0,NaN"],
            "--plant-payload-inertia",
        ),
        (
            &["--payload-inertia", "1,0,0,-1,0,1"],
            "not positive semi-definite",
        ),
        (
            &["--plant-payload", "no/such/load.toml"],
            "cannot read load file no/such/load.toml",
        ),
        (&["--pvc-mode", "fast"], "--pvc-mode"),
    ];
    for (args, want) in cases {
        let mut a = vec!["run", "--no-files"];
        a.extend_from_slice(args);
        let (code, _, err) = tspvc(&a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn robustness_sweep_writes_its_files_and_the_robust_pvc_meets_the_criteria() {
    let dir = std::env::temp_dir().join(format!("tspvc-robustness-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_str().unwrap();
    let (code, stdout, err) = tspvc(&["robustness", "--out", out, "--quiet"]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("| robust | C3 |"), "{stdout}");
    for f in [
        "robustness.json",
        "report.md",
        "robustness_success.png",
        "robustness_success.svg",
        "robustness_rmse.png",
        "robustness_rmse.svg",
    ] {
        let p = dir.join(f);
        assert!(
            p.metadata().map(|m| m.len() > 1000).unwrap_or(false),
            "{}",
            p.display()
        );
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("robustness.json")).unwrap())
            .unwrap();
    let rows = j["rows"].as_array().unwrap();
    // 3 lengths × 4 masses × 5 loads × 2 friction × 2 controllers × 2 laws × 2 k_γ.
    assert_eq!(rows.len(), 960);
    let mut robust = 0;
    for r in rows {
        // No torque beyond a limit ever reaches the plant, whatever the law.
        assert_eq!(r["output_beyond_limits_steps"].as_u64(), Some(0), "{r}");
        let unmodelled =
            r["load"]["mass"].as_f64().unwrap() > 0.0 && !r["load"]["modelled"].as_bool().unwrap();
        if r["pvc_mode"] == "robust" {
            robust += 1;
            assert_eq!(r["passes"].as_bool(), Some(true), "{r}");
            // The load identification ran; with a load the model lacks it replanned, on a mass within 10 %.
            let fitted = f(r, "identified_load_kg");
            if unmodelled {
                assert_eq!(r["replanned"].as_bool(), Some(true), "{r}");
                let m = r["load"]["mass"].as_f64().unwrap();
                assert!((fitted - m).abs() <= 0.1 * m, "{r}");
            }
        } else {
            assert!(r.get("identified_load_kg").is_none(), "{r}");
        }
        // The verdict follows from the numbers.
        let rmse_max = if unmodelled { 10.0 } else { 5.0 };
        let expect = r["completed"].as_bool().unwrap()
            && f(r, "rmse_pos_mm") <= rmse_max
            && f(r, "emax_pos_mm") <= 20.0
            && f(r, "dP") <= 0.4;
        assert_eq!(r["passes"].as_bool(), Some(expect), "{r}");
    }
    assert_eq!(robust, 480);
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("## By load case"), "{report}");
    // The paper's law fails somewhere without any load: what the robust mode is for.
    assert!(rows.iter().any(|r| r["pvc_mode"] == "paper"
        && r["load"]["mass"].as_f64() == Some(0.0)
        && r["passes"].as_bool() == Some(false)));
    assert!(report.contains("![robustness_rmse.png](robustness_rmse.png)"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_study_takes_a_load_for_the_model_and_the_plant() {
    let dir = std::env::temp_dir().join(format!("tspvc-study-load-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_str().unwrap();
    let (code, _, err) = tspvc(&[
        "study",
        "--no-files",
        "--quiet",
        "--out",
        out,
        "--payload",
        "controller/models/franka_hand.toml",
    ]);
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("study.json")).unwrap()).unwrap();
    assert_eq!(j["payload"]["mass"].as_f64(), Some(0.76));
    // The hand makes the time-optimal profile slower than the bare flange's 0.5804 s.
    let t_nom = j["scenarios"][0]["T_nom"].as_f64().unwrap();
    assert!(t_nom > 0.59, "T_nom {t_nom}");
    assert_eq!(j["findings_robust"].as_array().unwrap().len(), 6);
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(report.contains("With an end-effector load"), "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}
