//! The bridge over zenoh on loopback: each test spawns the built `tspvc-bridge` binary as separate processes
//! on 127.0.0.1 with its own ports, bounds every wait, and kills its children on the way out (also on a
//! panic). No timing is asserted.

mod common;

use common::*;
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};

use std::sync::Arc;
use std::time::{Duration, Instant};
use tspvc_bridge::msgs::JointState;
use tspvc_controller::config::Nullspace;
use tspvc_controller::model::Model;
use tspvc_controller::paper;
use tspvc_controller::plan::{Plan, PlanConfig};
use tspvc_plant_sim::plant::PlantConfig;
use tspvc_plant_sim::run::{run, RunLimits, RunMetrics};
use zenoh::Wait;

/// A plant and a controller on `port`, the controller on the path: `(plant, controller)`.
fn on_the_path(
    dir: &Path,
    port: u16,
    plant_args: &[&str],
    controller_args: &[&str],
) -> (Node, Node) {
    let p = plant(dir, port, plant_args);
    let mut c = controller(dir, port, controller_args);
    assert!(
        c.wait_for("path controller started", LONG),
        "controller:\n{}",
        c.stderr()
    );
    (p, c)
}

/// A plant with `plant_args` and a controller with `controller_args` on `port`, both with 20 s timeouts, the
/// controller run to a successful exit: `(plant, controller, the controller's report)`.
fn run_to_the_end(
    dir: &Path,
    port: u16,
    plant_args: &[&str],
    controller_args: &[&str],
) -> (Node, Node, Value) {
    let p = plant(
        dir,
        port,
        &[plant_args, &["--command-timeout-ms", "20000"]].concat(),
    );
    let mut c = controller(
        dir,
        port,
        &[controller_args, &["--state-timeout-ms", "20000"]].concat(),
    );
    let r = c.success_report(LONG);
    (p, c, r)
}

/// The number after `"key":` in JSON text, parsed by Rust (correctly rounded: the bits the writer had).
fn exact_number(text: &str, key: &str) -> f64 {
    let pat = format!("\"{key}\":");
    let i = text
        .find(&pat)
        .unwrap_or_else(|| panic!("no {key} in {text}"))
        + pat.len();
    let tok: String = text[i..]
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '-' | '+' | '.' | 'e' | 'E'))
        .collect();
    tok.parse()
        .unwrap_or_else(|_| panic!("{key}: {tok} is not a number"))
}

/// The in-process reference: `tspvc_plant_sim::run::run` of Controller 3 + PVC (k_γ 12), scenario 1.
fn reference() -> (Arc<Plan>, tspvc_plant_sim::run::RunOutcome) {
    let nominal = Model::panda();
    let plan = Arc::new(paper::plan(&nominal, PlanConfig::default()).unwrap());
    // The node's default law: the robust PVC.
    let cfg = tspvc_controller::config::ControllerConfig {
        pvc_mode: tspvc_controller::config::PvcMode::Robust,
        ..paper::controller_config(Nullspace::JointPath, true, Some(12.0))
    };
    let o = run(
        &plan,
        &nominal,
        &cfg,
        &PlantConfig::default(),
        &RunLimits::default(),
        true,
    )
    .unwrap();
    (plan, o)
}

struct Tick {
    phase: String,
    q: Vec<f64>,
    dq: Vec<f64>,
    effort: Vec<f64>,
    tau_cmd: Vec<f64>,
    tau_sent: Vec<f64>,
}

fn read_ticks(path: &Path) -> Vec<Tick> {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("stamp_ns,stage,phase,q1,"));
    lines
        .filter(|l| l.split(',').nth(1) == Some("path"))
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let nums = |k: usize| -> Vec<f64> {
                f[3 + 7 * k..3 + 7 * (k + 1)]
                    .iter()
                    .map(|s| s.parse::<f64>().unwrap())
                    .collect()
            };
            Tick {
                phase: f[2].to_owned(),
                q: nums(0),
                dq: nums(1),
                effort: nums(2),
                tau_cmd: nums(3),
                tau_sent: nums(4),
            }
        })
        .collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn lockstep_run_is_bit_identical_to_the_in_process_run() {
    let dir = scratch("lockstep_identity");
    let port = 17101;
    // Plant first (the controller-first order is the next test); generous timeouts: a loaded machine must
    // not turn a slow tick into a fault here.
    let mut p = plant(&dir, port, &["--command-timeout-ms", "20000"]);
    std::thread::sleep(Duration::from_millis(300));
    let ticks_path = dir.join("ticks.csv");
    let tp = ticks_path.to_str().unwrap();
    let mut c = controller(
        &dir,
        port,
        &["--ticks-out", tp, "--state-timeout-ms", "20000"],
    );
    let (_, reference) = reference();
    let report = c.success_report(LONG);
    assert_eq!(report["start"], "reset", "{report}");
    assert!(report["aborted"].is_null(), "{report}");

    // Every tick: the same measurement and the same commanded torque, bit for bit.
    let ticks = read_ticks(&ticks_path);
    let recs = &reference.records;
    assert_eq!(ticks.len(), recs.len(), "number of ticks");
    let lim = Model::panda().limits;
    for (k, (t, r)) in ticks.iter().zip(recs.iter()).enumerate() {
        assert_eq!(bits(&t.q), bits(r.q.as_slice()), "q at tick {k}");
        assert_eq!(bits(&t.dq), bits(r.dq.as_slice()), "dq at tick {k}");
        // The law's torque (before saturation), and what was sent: the controller's saturated output.
        assert_eq!(
            bits(&t.tau_cmd),
            bits(r.command.diag.tau_law.as_slice()),
            "law tau at tick {k}"
        );
        let clamped: Vec<f64> = (0..7)
            .map(|i| r.command.diag.tau_law[i].clamp(lim.tau_min[i], lim.tau_max[i]))
            .collect();
        assert_eq!(
            bits(&clamped),
            bits(r.command.tau.as_slice()),
            "tau at tick {k}"
        );
        assert_eq!(bits(&t.tau_sent), bits(&clamped), "sent tau at tick {k}");
        assert_eq!(
            bits(&t.tau_sent),
            bits(r.tau_applied.as_slice()),
            "applied tau at tick {k}"
        );
        if k > 0 {
            // The state reports the torque applied in the previous step.
            assert_eq!(
                bits(&t.effort),
                bits(recs[k - 1].tau_applied.as_slice()),
                "effort at tick {k}"
            );
        }
        let phase = match r.command.diag.phase {
            tspvc_controller::controller::Phase::Settling => "settling",
            tspvc_controller::controller::Phase::Path => "path",
            tspvc_controller::controller::Phase::Done => "done",
        };
        assert_eq!(t.phase, phase, "phase at tick {k}");
    }

    // The same metrics: integers equal, every float equal to the bit (parsed from the JSON text by Rust).
    let m: RunMetrics = serde_json::from_value(report["metrics"].clone()).unwrap();
    let want = &reference.metrics;
    assert!(want.completed && m.completed);
    assert_eq!(
        (
            m.torque_violation_ticks,
            m.infeasible_ticks,
            m.velocity_limit_ticks,
            m.position_limit_ticks,
            m.ticks,
            m.settle_ticks
        ),
        (
            want.torque_violation_ticks,
            want.infeasible_ticks,
            want.velocity_limit_ticks,
            want.position_limit_ticks,
            want.ticks,
            want.settle_ticks
        )
    );
    let text = c.stdout();
    let metrics_text = &text[text.find("\"metrics\"").unwrap()..];
    for (key, v) in [
        ("T", want.t),
        ("dP", want.dp),
        ("rmse_pos_mm", want.rmse_pos_mm),
        ("rmse_angle_rad", want.rmse_angle_rad),
        ("emax_pos_mm", want.emax_pos_mm),
        ("emax_angle_rad", want.emax_angle_rad),
        ("max_torque_excess_Nm", want.max_torque_excess_nm),
        ("min_gamma", want.min_gamma),
    ] {
        assert_eq!(
            exact_number(metrics_text, key).to_bits(),
            v.to_bits(),
            "metric {key}: network {} vs in process {v}",
            exact_number(metrics_text, key)
        );
    }
    let ps = {
        assert!(p.stop().success(), "plant:\n{}", p.stderr());
        p.json()
    };
    assert_eq!(counter(&ps, "resets"), 1);
    assert_eq!(counter(&ps, "commands"), recs.len() as u64);
    assert_eq!(counter(&ps, "malformed"), 0);
}

#[test]
fn controller_started_before_the_plant_finds_it_and_completes() {
    let dir = scratch("controller_first");
    let port = 17102;
    let mut c = controller(&dir, port, &["--state-timeout-ms", "20000"]);
    assert!(c.wait_for("asking", Duration::from_secs(30)) || c.wait_for("T_nom", LONG));
    std::thread::sleep(Duration::from_millis(800));
    assert!(
        c.try_status().is_none(),
        "the controller gave up without a plant:\n{}",
        c.stderr()
    );
    let mut p = plant(&dir, port, &["--command-timeout-ms", "20000"]);
    let r = c.success_report(LONG);
    assert_eq!(r["start"], "reset");
    assert_eq!(r["metrics"]["completed"], true, "{r}");
    assert!(p.stop().success());
    assert_eq!(counter(&p.json(), "resets"), 1);
}

#[test]
fn plant_that_refuses_reset_gets_the_approach_move_then_the_path() {
    let dir = scratch("refuse_reset");
    let (mut p, c, r) = run_to_the_end(&dir, 17103, &["--refuse-reset"], &[]);
    assert_eq!(r["start"], "refused", "{r}");
    let ap = &r["approach"];
    assert!(ap["duration"].as_f64().unwrap() >= 1.0, "{ap}");
    assert!(ap["ticks"].as_u64().unwrap() as f64 >= ap["duration"].as_f64().unwrap() / 1e-3);
    // It started at the plant's ready pose and ended at the planned start.
    let from: Vec<f64> = serde_json::from_value(ap["from"].clone()).unwrap();
    assert!((from[3] + 2.2).abs() < 1e-9, "{from:?}");
    assert_eq!(r["path_started"], true);
    assert_eq!(r["metrics"]["completed"], true, "{r}");
    let err = c.stderr();
    let (i_ap, i_path) = (
        err.find("approach done").expect("approach finished"),
        err.find("path controller started").expect("path started"),
    );
    assert!(i_ap < i_path);
    assert!(p.stop().success());
    let ps = p.json();
    assert!(counter(&ps, "resets_refused") >= 1);
    assert_eq!(counter(&ps, "resets"), 0);
    assert_eq!(
        counter(&ps, "clamped"),
        0,
        "the approach stays inside the torque limits"
    );
}

/// The nodes of `test` on `port` with these timeouts (ms), 300 ms along a path of 600 s: `(plant, controller)`.
fn mid_run(test: &str, port: u16, command_timeout: &str, state_timeout: &str) -> (Node, Node) {
    let nodes = on_the_path(
        &scratch(test),
        port,
        &["--command-timeout-ms", command_timeout],
        &["--duration", "600", "--state-timeout-ms", state_timeout],
    );
    std::thread::sleep(Duration::from_millis(300));
    nodes
}

#[test]
fn killing_the_controller_mid_run_triggers_the_plant_safe_command() {
    let (mut p, mut c) = mid_run("kill_controller", 17104, "100", "20000");
    assert!(
        c.try_status().is_none(),
        "the controller ended early:\n{}",
        c.stderr()
    );
    c.kill();
    assert!(
        p.wait_for("safe command engaged", Duration::from_secs(30)),
        "plant:\n{}",
        p.stderr()
    );
    std::thread::sleep(Duration::from_millis(200));
    assert!(p.stop().success(), "the plant must stop cleanly on SIGINT");
    let ps = p.json();
    assert!(counter(&ps, "safe_events") >= 1);
    assert!(counter(&ps, "safe_steps") >= 1);
    assert!(counter(&ps, "commands") > 100);
}

#[test]
fn killing_the_plant_makes_the_controller_report_stale_state() {
    let (mut p, mut c) = mid_run("kill_plant", 17105, "20000", "300");
    p.kill();
    let status = c.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(3), "controller:\n{}", c.stderr());
    let r = c.json();
    let why = r["aborted"].as_str().unwrap_or("");
    assert!(why.starts_with("stale state"), "{r}");
    assert!(c.stderr().contains("commands stopped"));
    assert!(
        r["metrics"].is_object(),
        "the metrics of the partial run are reported"
    );
}

#[test]
fn garbage_on_the_command_and_state_keys_is_dropped_and_counted() {
    let dir = scratch("garbage");
    let (port, cport) = (17106, 17116);
    let cep = endpoint(cport);
    let (mut p, mut c) = on_the_path(
        &dir,
        port,
        &["--command-timeout-ms", "20000"],
        &[
            "--listen",
            cep.as_str(),
            "--duration",
            "20",
            "--state-timeout-ms",
            "20000",
        ],
    );
    // A zenoh session of our own, linked to both nodes.
    let s = peer_session(&[endpoint(port), cep.clone()]);
    // Wait until both links carry data: a state from the plant and diagnostics from the controller.
    let js = s
        .declare_subscriber("tspvc/panda/joint_states")
        .wait()
        .unwrap();
    let diag = s
        .declare_subscriber("tspvc/panda/diagnostics")
        .wait()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    assert!(js.recv_deadline(deadline).is_ok(), "no state");
    assert!(diag.recv_deadline(deadline).is_ok(), "no diagnostics");
    let garbage: [&[u8]; 4] = [
        b"",
        b"\x00\x01\x00\x00\xff\xff\xff\xff",
        b"not cdr at all",
        &[0u8, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 5, 0, 0, 0],
    ];
    for g in garbage {
        put_on_the_command_and_state_keys(&s, g);
    }
    // A well-formed command with seven torques but for no state the plant published.
    let bogus = JointState {
        effort: vec![1.0; 7],
        ..Default::default()
    };
    s.put("tspvc/panda/effort_command", bogus.encode())
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    drop(js);
    drop(diag);
    s.close().wait().unwrap();
    // The run goes on.
    let r = c.success_report(LONG);
    assert!(r["aborted"].is_null(), "{r}");
    assert!(counter(&r, "malformed") >= 4, "{r}");
    assert!(
        p.stop().success(),
        "the plant does not crash:\n{}",
        p.stderr()
    );
    let ps = p.json();
    assert!(counter(&ps, "malformed") >= 4, "{ps}");
    assert!(counter(&ps, "out_of_sequence") >= 1, "{ps}");
    assert!(p.stderr().contains("malformed command dropped"));
}

#[test]
fn plant_without_a_reset_service_gets_the_approach_move_then_the_path() {
    let dir = scratch("no_reset_service");
    let (mut p, _, r) = run_to_the_end(&dir, 17107, &["--no-reset-service"], &[]);
    assert_eq!(r["start"], "no_reset_service", "{r}");
    assert!(r["approach"]["ticks"].as_u64().unwrap() > 1000, "{r}");
    assert_eq!(r["metrics"]["completed"], true, "{r}");
    assert!(p.stop().success());
    let ps = p.json();
    assert_eq!(counter(&ps, "resets") + counter(&ps, "resets_refused"), 0);
}

/// The controller FMU of `scripts/build-fmus.sh` (in the target folder of this build).
fn controller_fmu() -> PathBuf {
    let target = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("the target folder")
        .to_path_buf();
    let f = target.join("fmu").join("tspvc_controller.fmu");
    assert!(
        f.is_file(),
        "{} is missing: build the FMUs with scripts/build-fmus.sh before cargo test",
        f.display()
    );
    f
}

#[test]
fn fmu_controller_commands_the_torques_of_the_built_in_controller_on_every_tick() {
    let fmu = controller_fmu();
    let dir = scratch("fmu_lockstep");
    let (port_b, port_f) = (17121, 17122);
    for sub in ["builtin", "fmu"] {
        fs::create_dir_all(dir.join(sub)).unwrap();
    }
    let mut pb = plant(
        &dir.join("builtin"),
        port_b,
        &["--command-timeout-ms", "20000"],
    );
    let mut pf = plant(&dir.join("fmu"), port_f, &["--command-timeout-ms", "20000"]);
    std::thread::sleep(Duration::from_millis(300));
    // Each controller writes its ticks beside its plant's files.
    let ticks = |sub: &str| dir.join(sub).join("ticks.csv");
    let start_controller = |sub: &str, port: u16, extra: &[&str]| {
        let t = ticks(sub);
        let args = [
            "--ticks-out",
            t.to_str().unwrap(),
            "--state-timeout-ms",
            "20000",
        ];
        controller(&dir.join(sub), port, &[&args[..], extra].concat())
    };
    let mut cb = start_controller("builtin", port_b, &[]);
    let mut cf = start_controller("fmu", port_f, &["--fmu", fmu.to_str().unwrap()]);
    let (rb, rf) = (cb.success_report(LONG), cf.success_report(LONG));
    assert!(
        cf.stderr().contains("hosting the FMU"),
        "the FMU was not hosted:\n{}",
        cf.stderr()
    );
    for r in [&rb, &rf] {
        assert_eq!(r["start"], "reset", "{r}");
        assert!(r["aborted"].is_null(), "{r}");
        assert_eq!(r["metrics"]["completed"], true, "{r}");
    }
    assert!(
        (rb["t_nom"].as_f64().unwrap() - rf["t_nom"].as_f64().unwrap()).abs() < 1e-9,
        "T_nom: built-in {} vs FMU {}",
        rb["t_nom"],
        rf["t_nom"]
    );
    let (b, f) = (read_ticks(&ticks("builtin")), read_ticks(&ticks("fmu")));
    assert_eq!(b.len(), f.len(), "number of path ticks");
    let mut worst = 0.0f64;
    for (k, (x, y)) in b.iter().zip(f.iter()).enumerate() {
        for i in 0..7 {
            let d = (x.tau_cmd[i] - y.tau_cmd[i]).abs();
            worst = worst.max(d);
            assert!(
                d <= 1e-9,
                "tau[{}] at tick {k}: built-in {} vs FMU {} (difference {d:e})",
                i + 1,
                x.tau_cmd[i],
                y.tau_cmd[i]
            );
        }
        assert_eq!(x.phase, y.phase, "phase at tick {k}");
    }
    eprintln!("{} ticks, largest torque difference {worst:e} N m", b.len());
    assert!(pb.stop().success(), "plant:\n{}", pb.stderr());
    assert!(pf.stop().success(), "plant:\n{}", pf.stderr());
}

#[test]
fn controller_with_a_bad_fmu_path_is_a_one_line_error_with_exit_code_2() {
    let dir = scratch("fmu_bad_path");
    let missing = dir.join("no-such.fmu");
    let mut c = controller(&dir, 17123, &["--fmu", missing.to_str().unwrap()]);
    let status = c.wait(LONG);
    assert_eq!(status.code(), Some(2), "stderr:\n{}", c.stderr());
    let err = c.stderr();
    assert_eq!(err.trim_end().lines().count(), 1, "stderr:\n{err}");
    assert!(
        err.contains("--fmu") && err.contains("no-such.fmu"),
        "stderr:\n{err}"
    );
}

#[test]
fn a_safety_stop_of_the_plant_is_reported_and_ends_its_session() {
    // The paper's torque-only profile asks joint velocities far beyond the limits: the robot's reflex
    // stops the arm, the plant reports it on status/plant and in its summary, and exits with 1.
    let dir = scratch("safety_stop");
    let port = 17123;
    let mut p = plant(
        &dir,
        port,
        &[
            "--safety-stop",
            "--torque-rate-limit",
            "--command-timeout-ms",
            "20000",
        ],
    );
    let _c = controller(&dir, port, &["--state-timeout-ms", "3000"]);
    let status = p.wait(LONG);
    assert_eq!(status.code(), Some(1), "plant:\n{}", p.stderr());
    let s = p.json();
    assert_eq!(s["state"], "stopped", "{s}");
    let stop = s["stopped"].as_str().expect("the stop in the summary");
    assert!(
        stop.contains("velocity") && stop.contains("rad/s"),
        "{stop}"
    );
    assert!(s["error"].as_str().unwrap().contains("safety stop"), "{s}");
    assert!(p.stderr().contains("stopped: joint"), "{}", p.stderr());
    // The controller's model is not the plant's (lengths x 1.05): its first torques differ from what holds
    // the arm by more than one tick of the rate limit, and the limiter clipped them.
    assert!(counter(&s, "rate_limited_steps") > 0, "{s}");
}

#[test]
fn both_nodes_run_an_arm_from_its_urdf_with_its_joint_names() {
    let dir = scratch("urdf_arm");
    let port = 17131;
    // The bundled Panda written as URDF, its joints renamed: the JointState names are the URDF's, and the
    // controller takes the plant's state only if they are its model's.
    let urdf =
        tspvc_controller::model::urdf::to_urdf(&Model::panda()).replace("panda_joint", "arm_joint");
    fs::write(dir.join("arm.urdf"), urdf).unwrap();
    let ready = Model::panda().ready;
    let q0: Vec<String> = ready.iter().map(|v| format!("{v:?}")).collect();
    fs::write(
        dir.join("setup.toml"),
        format!(
            "[model]\nfile = \"arm.urdf\"\ntcp_offset = 0.1034\n[plan]\nseed = [{}]\n",
            q0.join(", ")
        ),
    )
    .unwrap();
    let arm = dir.join("arm.urdf");
    let arm = arm.to_str().unwrap();
    let q0 = q0.join(",");
    let setup = dir.join("setup.toml");
    let (mut p, _, r) = run_to_the_end(
        &dir,
        port,
        &["--model", arm, "--tcp-offset", "0.1034", "--q0", &q0],
        &["--config", setup.to_str().unwrap()],
    );
    assert_eq!(r["metrics"]["completed"], true, "{r}");
    assert!(p.stop().success(), "plant:\n{}", p.stderr());
}
