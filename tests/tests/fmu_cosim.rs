//! The two FMUs loaded with libloading and stepped through their C ABI: against each other, against the
//! plant-sim library and the controller library directly, each compared tick by tick with the in-process
//! run of the study (C3 + PVC, scenario 1). Also: two controller instances stepped alternately, FMU
//! states, values in Initialization Mode, effective parameter values, a variable plant step.
//!
//! Needs `scripts/build-fmus.sh` first (the test command runs it).

#![deny(unsafe_op_in_unsafe_fn, clippy::undocumented_unsafe_blocks)]

use std::ffi::CStr;
use tspvc_controller::model::NJ;
use tspvc_tests::host::{Fmu, Instance, FUNCTIONS, OK, WARNING};
use tspvc_tests::paths::{fmu, CONTROLLER, PLANT};
use tspvc_tests::reference::*;

const TOL: f64 = 1e-9;

fn load(id: &str) -> Fmu {
    Fmu::load(&fmu(id)).unwrap_or_else(|e| panic!("{id}: {e}"))
}

/// max |a_i − b_i|.
fn largest_difference(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn both_fmus_export_the_34_functions_and_the_version_strings() {
    for id in [CONTROLLER, PLANT] {
        let f = load(id);
        assert_eq!(f.model_identifier(), id);
        // Fmu::load resolved every one of FUNCTIONS; check the count of the standard's list too.
        assert_eq!(FUNCTIONS.len(), 25 + 9);
        // SAFETY: the two functions take no arguments and return static NUL-terminated strings.
        let (tp, v) = unsafe {
            (
                CStr::from_ptr((f.api().fmi2GetTypesPlatform)()),
                CStr::from_ptr((f.api().fmi2GetVersion)()),
            )
        };
        assert_eq!(tp.to_str().unwrap(), "default");
        assert_eq!(v.to_str().unwrap(), "2.0");
    }
}

/// Runs the in-process reference and `cosim` for as many ticks; asserts every torque within [`TOL`].
fn assert_reproduces_the_run(what: &str, cosim: impl FnOnce(&Scenario, usize) -> Vec<[f64; NJ]>) {
    let sc = Scenario::study_c3_pvc_s1();
    let reference = sc.run();
    assert!(reference.metrics.completed);
    let want = torques(&reference);
    let got = cosim(&sc, want.len());
    let d = max_abs_diff(&got, &want);
    println!(
        "{what} over {} ticks: max |tau - tau_in_process| = {d:e} N m",
        want.len()
    );
    assert!(d <= TOL, "{what}: max torque difference {d:e} > {TOL:e}");
}

#[test]
fn controller_and_plant_fmus_reproduce_the_in_process_run() {
    let (c, p) = (load(CONTROLLER), load(PLANT));
    assert_reproduces_the_run("FMU + FMU", |sc, n| cosim_fmus(&c, &p, n, sc.ctrl.dt));
}

#[test]
fn controller_fmu_against_the_plant_library_reproduces_the_run() {
    let c = load(CONTROLLER);
    assert_reproduces_the_run("controller FMU + plant library", |sc, n| {
        cosim_fmu_with_plant_library(&c, sc, n)
    });
}

#[test]
fn controller_library_against_the_plant_fmu_reproduces_the_run() {
    let p = load(PLANT);
    assert_reproduces_the_run("controller library + plant FMU", |sc, n| {
        cosim_controller_library_with_plant_fmu(&p, sc, n)
    });
}

#[test]
fn planned_values_are_known_in_initialization_mode() {
    let sc = Scenario::study_c3_pvc_s1();
    let f = load(CONTROLLER);
    let c = f.initializing("c");
    // Planned on this first get, before fmi2ExitInitializationMode.
    assert_eq!(c.real("T_nom"), sc.plan.t_nom());
    assert_eq!(c.reals("q_start", NJ), sc.q_start().to_vec());
    assert_eq!(c.reals("tau", NJ), vec![0.0; NJ]);
    assert_eq!(c.integer("phase"), 0);
    assert_eq!(c.real("s_ddot_max"), 1e300);
    assert_eq!(c.real("s_ddot_min"), -1e300);
    let p0 = sc.plan.path.eval(0.0).p;
    assert_eq!(c.reals("p_d", 3), vec![p0.x, p0.y, p0.z]);
    assert_eq!(c.exit_init(), OK);
    assert_eq!(c.real("T_nom"), sc.plan.t_nom());
    // The plant's outputs in Initialization Mode are those of q0.
    let pf = load(PLANT);
    let p = pf.instantiate("p", false);
    assert_eq!(p.setup(0.0, None), OK);
    assert_eq!(p.set_real(&pf.vrs("q0", NJ), &sc.q_start()), OK);
    assert_eq!(p.enter_init(), OK);
    assert_eq!(p.reals("q", NJ), sc.q_start().to_vec());
    assert_eq!(p.reals("dq", NJ), vec![0.0; NJ]);
    let quat = p.reals("quat_e", 4);
    let n: f64 = quat.iter().map(|x| x * x).sum();
    assert!((n - 1.0).abs() < 1e-15 && quat[0] >= 0.0);
}

#[test]
fn two_controller_instances_stepped_alternately_match_one_at_a_time() {
    let sc = Scenario::study_c3_pvc_s1();
    let n = 900;
    let f = load(CONTROLLER);
    let pf = load(PLANT);
    let port = ControllerPort::new(&f);
    let plant_out = measurement_vrs(&pf);
    let plant_tau = pf.vrs("tau", NJ);
    let h = sc.ctrl.dt;
    // One at a time (each with its own plant).
    let alone: Vec<Vec<[f64; NJ]>> = (0..2).map(|_| cosim_fmus(&f, &pf, n, h)).collect();
    assert_eq!(alone[0], alone[1]);
    // Alternately: two controllers (the second on another circle radius) and two plants, interleaved.
    let c1 = init_controller(&f, "c1");
    let c2 = init_controller_with(&f, "c2", &[("circle_radius", "0.15")]);
    let q1: [f64; NJ] = c1.reals("q_start", NJ).try_into().unwrap();
    let q2: [f64; NJ] = c2.reals("q_start", NJ).try_into().unwrap();
    let p1 = init_plant(&pf, "p1", &q1);
    let p2 = init_plant(&pf, "p2", &q2);
    let mut y = vec![0.0; MEASUREMENT_LEN];
    let (mut tau1, mut tau2) = (Vec::new(), Vec::new());
    let mut t = 0.0;
    for _ in 0..n {
        assert_eq!(p1.get_real_into(&plant_out, &mut y), OK);
        let a = port.tick(&c1, t, h, &y);
        assert_eq!(p2.get_real_into(&plant_out, &mut y), OK);
        let b = port.tick(&c2, t, h, &y);
        assert_eq!(p1.set_real(&plant_tau, &a), OK);
        assert_eq!(p2.set_real(&plant_tau, &b), OK);
        assert_eq!(p2.do_step(t, h), OK);
        assert_eq!(p1.do_step(t, h), OK);
        tau1.push(a);
        tau2.push(b);
        t += h;
    }
    assert_eq!(
        tau1, alone[0],
        "the interleaved instance differs from the lone one"
    );
    assert_ne!(tau2, alone[0], "the second instance has another circle");
}

#[test]
fn an_fmu_state_replays_the_same_steps() {
    let f = load(CONTROLLER);
    let pf = load(PLANT);
    let c = init_controller(&f, "c");
    let q0: [f64; NJ] = c.reals("q_start", NJ).try_into().unwrap();
    let p = init_plant(&pf, "p", &q0);
    let port = ControllerPort::new(&f);
    let out = measurement_vrs(&pf);
    let tau_in = pf.vrs("tau", NJ);
    let h = 1e-3;
    let mut y = vec![0.0; MEASUREMENT_LEN];
    let mut t = 0.0;
    let mut run = |t: &mut f64, n: usize| -> Vec<[f64; NJ]> {
        let mut v = Vec::new();
        for _ in 0..n {
            assert_eq!(p.get_real_into(&out, &mut y), OK);
            let tau = port.tick(&c, *t, h, &y);
            assert_eq!(p.set_real(&tau_in, &tau), OK);
            assert_eq!(p.do_step(*t, h), OK);
            v.push(tau);
            *t += h;
        }
        v
    };
    run(&mut t, 600);
    let (mut sc, mut sp) = (std::ptr::null_mut(), std::ptr::null_mut());
    assert_eq!(c.get_fmu_state(&mut sc), OK);
    assert_eq!(p.get_fmu_state(&mut sp), OK);
    let t_saved = t;
    let first = run(&mut t, 300);
    // SAFETY: the states the two FMUs returned above, not freed.
    unsafe {
        assert_eq!(c.set_fmu_state(sc), OK);
        assert_eq!(p.set_fmu_state(sp), OK);
    }
    assert_eq!(c.last_successful_time(), (OK, t_saved));
    let mut t2 = t_saved;
    let again = run(&mut t2, 300);
    assert_eq!(first, again);
    // Reusing a state object overwrites it; freeing sets it to NULL.
    assert_eq!(c.get_fmu_state(&mut sc), OK);
    // SAFETY: the same states, each freed once.
    unsafe {
        assert_eq!(c.free_fmu_state(&mut sc), OK);
        assert!(sc.is_null());
        assert_eq!(p.free_fmu_state(&mut sp), OK);
    }
}

#[test]
fn parameters_report_the_values_in_force() {
    let f = load(CONTROLLER);
    let c = f.initializing("c");
    // The paper's k_gamma, K_q, D_q of the chosen controller unless set.
    assert_eq!((c.integer("controller"), c.real("k_gamma")), (3, 12.0));
    for (ctrl, k, kq, dq) in [
        (1, 3000.0, 100.0, 20.0),
        (2, 750.0, 0.0, 100.0),
        (3, 12.0, 100.0, 20.0),
    ] {
        assert_eq!(c.set_integer(&[f.vr("controller")], &[ctrl]), OK);
        assert_eq!(
            (c.real("k_gamma"), c.real("K_q"), c.real("D_q")),
            (k, kq, dq),
            "controller {ctrl}"
        );
    }
    assert_eq!(c.set("k_gamma", "40"), OK);
    assert_eq!(c.set_integer(&[f.vr("controller")], &[1]), OK);
    assert_eq!(c.real("k_gamma"), 40.0);
    assert!(c.boolean("pvc") && c.boolean("measured_pose"));
    assert_eq!(c.real("tcp_offset"), 0.1034);
    assert_eq!(c.real("dt"), 1e-3);
    assert_eq!(c.get_string(&[f.vr("config")]), (OK, vec![String::new()]));
}

#[test]
fn measured_pose_false_uses_the_controllers_own_kinematics() {
    // Without the TCP inputs (left at their start values) the controller computes the pose from q, dq
    // with its model: the run still follows the path to s = 1.
    let f = load(CONTROLLER);
    let pf = load(PLANT);
    let c = init_controller_with(&f, "c", &[("measured_pose", "false")]);
    let q0: [f64; NJ] = c.reals("q_start", NJ).try_into().unwrap();
    let p = init_plant(&pf, "p", &q0);
    let (qv, dqv) = (f.vrs("q", NJ), f.vrs("dq", NJ));
    let (pq, pdq, ptau) = (pf.vrs("q", NJ), pf.vrs("dq", NJ), pf.vrs("tau", NJ));
    let tau_vr = f.vrs("tau", NJ);
    let mut t = 0.0;
    let h = 1e-3;
    for _ in 0..4000 {
        let (_, q) = p.get_real(&pq);
        let (_, dq) = p.get_real(&pdq);
        assert_eq!(c.set_real(&qv, &q), OK);
        assert_eq!(c.set_real(&dqv, &dq), OK);
        assert_eq!(c.do_step(t, h), OK, "{:?}", c.last_error());
        let (_, tau) = c.get_real(&tau_vr);
        assert_eq!(p.set_real(&ptau, &tau), OK);
        assert_eq!(p.do_step(t, h), OK);
        t += h;
        if c.integer("phase") == 2 {
            break;
        }
    }
    assert_eq!(c.integer("phase"), 2, "s did not reach 1");
    assert!(c.real("t_end") > 0.5);
}

#[test]
fn the_plant_takes_any_step_size() {
    // h = 2 ms with a 1 ms integrator step: two RK4 steps of 1 ms, the same as two 1 ms communication steps.
    let pf = load(PLANT);
    let q0 = [0.1, -0.4, 0.2, -2.0, 0.1, 1.8, 0.7];
    let tau = [1.0, -2.0, 0.5, 3.0, -0.2, 0.1, 0.05];
    let a = init_plant(&pf, "a", &q0);
    let b = init_plant(&pf, "b", &q0);
    let tv = pf.vrs("tau", NJ);
    assert_eq!(a.set_real(&tv, &tau), OK);
    assert_eq!(b.set_real(&tv, &tau), OK);
    assert_eq!(a.do_step(0.0, 2e-3), OK);
    assert_eq!(b.do_step(0.0, 1e-3), OK);
    assert_eq!(b.do_step(1e-3, 1e-3), OK);
    let (qa, qb) = (a.reals("q", NJ), b.reals("q", NJ));
    let d = largest_difference(&qa, &qb);
    assert!(d < 1e-15, "{d:e}");
    assert_eq!(a.reals("tau_applied", NJ), tau.to_vec());
    // Saturation: a torque beyond the limit is clipped in tau_applied.
    assert_eq!(
        a.set_real(&tv, &[1000.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1000.0]),
        OK
    );
    assert_eq!(a.do_step(2e-3, 1e-3), OK);
    let ta = a.reals("tau_applied", NJ);
    assert_eq!((ta[0], ta[6]), (87.0, -12.0));
}

/// The controller FMU with `set` against the plant FMU (at rest at the controller's q_start, `configure`d before
/// its initialization), 1 ms steps, at most `ticks` of them: after each step, `each(c, p, t, tau)` with t at
/// its start and the torque the plant was given says whether to stop. Whether it stopped.
fn closed_loop(
    set: &[(&str, &str)],
    configure: impl FnOnce(&Fmu, &Instance),
    ticks: usize,
    mut each: impl FnMut(&Instance, &Instance, f64, &[f64; NJ]) -> bool,
) -> bool {
    let (f, pf) = (load(CONTROLLER), load(PLANT));
    let c = init_controller_with(&f, "c", set);
    let q0: [f64; NJ] = c.reals("q_start", NJ).try_into().unwrap();
    let p = pf.instantiate("p", false);
    assert_eq!(p.setup(0.0, None), OK);
    assert_eq!(p.set_real(&pf.vrs("q0", NJ), &q0), OK);
    configure(&pf, &p);
    assert_eq!(p.enter_init(), OK);
    assert_eq!(p.exit_init(), OK, "{:?}", p.last_error());
    let port = ControllerPort::new(&f);
    let (plant_out, plant_tau) = (measurement_vrs(&pf), pf.vrs("tau", NJ));
    let mut y = vec![0.0; MEASUREMENT_LEN];
    let (mut t, h) = (0.0, 1e-3);
    for _ in 0..ticks {
        assert_eq!(p.get_real_into(&plant_out, &mut y), OK);
        let tau = port.tick(&c, t, h, &y);
        assert_eq!(p.set_real(&plant_tau, &tau), OK);
        assert_eq!(p.do_step(t, h), OK, "{:?}", p.last_error());
        if each(&c, &p, t, &tau) {
            return true;
        }
        t += h;
    }
    false
}

/// Controller FMU with `set` against the plant FMU carrying `load` (mass, centre of mass) until s = 1: the
/// number of ticks with `saturated`, after checking every `tau` against the Panda's limits.
fn saturated_ticks_against_a_loaded_plant(set: &[(&str, &str)], payload: (f64, [f64; 3])) -> usize {
    let lim = tspvc_controller::model::Model::panda().limits;
    let mut saturated = 0;
    let configure = |pf: &Fmu, p: &Instance| {
        assert_eq!(p.set("payload_mass", &payload.0.to_string()), OK);
        assert_eq!(p.set_real(&pf.vrs("payload_com", 3), &payload.1), OK);
    };
    let reached_the_end = closed_loop(set, configure, 5000, |c, _, t, tau| {
        for (i, v) in tau.iter().enumerate() {
            assert!(
                *v >= lim.tau_min[i] && *v <= lim.tau_max[i],
                "t = {t}: tau[{}] = {v} outside the limits",
                i + 1
            );
        }
        saturated += c.boolean("saturated") as usize;
        c.integer("phase") == 2
    });
    assert!(reached_the_end, "s did not reach 1 with {set:?}");
    saturated
}

#[test]
fn tau_stays_inside_the_limits_against_an_unmodelled_load_and_the_payload_parameters_model_it() {
    let one_kg = (1.0, [0.0, 0.0, 0.1]);
    let unmodelled = saturated_ticks_against_a_loaded_plant(&[("identify_load", "false")], one_kg);
    let identified = saturated_ticks_against_a_loaded_plant(&[], one_kg);
    let paper = saturated_ticks_against_a_loaded_plant(&[("pvc_mode", "paper")], one_kg);
    let modelled = saturated_ticks_against_a_loaded_plant(
        &[
            ("payload_mass", "1.0"),
            ("payload_com[3]", "0.1"),
            ("identify_load", "false"),
        ],
        one_kg,
    );
    println!(
        "saturated ticks: robust {unmodelled}, with its load identification {identified}, paper {paper}, \
         robust with the load modelled {modelled}"
    );
    // The identification (the FMU's default) does what modelling the load does.
    assert!(
        identified * 4 < unmodelled,
        "identified {identified}, unmodelled {unmodelled}"
    );
    assert!(
        unmodelled > 0 && paper > 0,
        "the case must saturate to test anything"
    );
    assert!(
        modelled * 4 < unmodelled,
        "modelled {modelled}, unmodelled {unmodelled}"
    );
}

#[test]
fn pvc_mode_and_observer_gain_report_their_values_and_refuse_bad_ones() {
    let f = load(CONTROLLER);
    let c = f.initializing("c");
    let vr = f.vr("pvc_mode");
    assert_eq!(
        c.get_string(&[vr]),
        (OK, vec!["robust".to_string()]),
        "{:?}",
        c.last_error()
    );
    assert_eq!(c.real("observer_gain"), 200.0);
    assert_eq!(c.set("pvc_mode", "paper"), OK);
    assert_eq!(c.get_string(&[vr]), (OK, vec!["paper".to_string()]));
    // The paper's law has no observer unless one is set.
    assert_eq!(c.real("observer_gain"), 0.0);
    assert_eq!(c.set("observer_gain", "50"), OK);
    assert_eq!(c.real("observer_gain"), 50.0);
    assert_ne!(c.set("pvc_mode", "fast"), OK);
    let e = c.last_error().unwrap_or_default();
    assert!(e.contains("pvc_mode") && e.contains("\"fast\""), "{e}");
}

/// The plant FMU as the real robot behaves: the torque-rate limiter moves `tau_applied` 1 N m per 1 ms step
/// from the holding torque (also across a change of the step size), and the safety stop freezes the arm
/// with a warning from the `fmi2DoStep` that stopped and `stopped` = true.
#[test]
fn the_plant_fmu_limits_the_torque_rate_and_stops_on_a_velocity_limit() {
    let pf = load(PLANT);
    let q0 = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785];
    let p = pf.instantiate("p", false);
    assert_eq!(p.setup(0.0, None), OK);
    assert_eq!(p.set_real(&pf.vrs("q0", NJ), &q0), OK);
    assert_eq!(p.set("torque_rate_limit", "true"), OK);
    assert_eq!(p.set("safety_stop", "true"), OK);
    assert_eq!(p.set("noise_seed", "5"), OK);
    assert_eq!(p.enter_init(), OK);
    assert_eq!(p.exit_init(), OK, "{:?}", p.last_error());
    assert!(!p.boolean("stopped"));
    let g = {
        let m = tspvc_controller::model::Model::panda();
        tspvc_controller::model::gravity(
            &m,
            &mut tspvc_controller::model::Data::new(),
            &tspvc_controller::model::Vector7::from(q0),
        )
    };
    let tv = pf.vrs("tau", NJ);
    let mut tau: [f64; NJ] = std::array::from_fn(|i| g[i]);
    tau[0] += 87.0 - g[0];
    assert_eq!(p.set_real(&tv, &tau), OK);
    let mut t = 0.0;
    for k in 1..=5 {
        assert_eq!(p.do_step(t, 1e-3), OK);
        t += 1e-3;
        let ta = p.reals("tau_applied", NJ);
        assert!(
            (ta[0] - (g[0] + k as f64)).abs() < 1e-9,
            "step {k}: {}",
            ta[0]
        );
    }
    // A 2 ms step: 2 N m more, the limiter's state kept.
    assert_eq!(p.do_step(t, 2e-3), OK);
    t += 2e-3;
    assert!((p.reals("tau_applied", NJ)[0] - (g[0] + 7.0)).abs() < 1e-9);
    // Joint 1 accelerates until it passes 2.175 rad/s: the safety stop.
    let mut warned = false;
    for _ in 0..5000 {
        let s = p.do_step(t, 1e-3);
        t += 1e-3;
        if s == WARNING {
            warned = true;
            break;
        }
        assert_eq!(s, OK);
    }
    assert!(warned && p.boolean("stopped"), "no safety stop by t = {t}");
    let q = p.reals("q", NJ);
    assert_eq!(p.do_step(t, 1e-3), OK);
    assert_eq!(p.reals("q", NJ), q);
    assert!(p.reals("dq", NJ).iter().all(|v| *v == 0.0));
    // A negative seed is refused with a status, not a panic.
    let p2 = pf.instantiate("p2", false);
    assert_eq!(p2.setup(0.0, None), OK);
    assert_ne!(p2.set("noise_seed", "-1"), OK);
}

/// Controller FMU with `set` against the plant FMU with its torque-rate limiter, 1500 steps: the largest
/// change of the controller's `tau` from one step to the next (N m), and the plant's `tau_applied` changes.
fn largest_torque_step(set: &[(&str, &str)]) -> (f64, f64) {
    let (mut prev, mut prev_applied): (Option<Vec<f64>>, Option<Vec<f64>>) = (None, None);
    let (mut worst, mut worst_applied) = (0.0f64, 0.0f64);
    let configure = |_: &Fmu, p: &Instance| assert_eq!(p.set("torque_rate_limit", "true"), OK);
    closed_loop(set, configure, 1500, |_, p, _, tau| {
        if let Some(pv) = &prev {
            worst = worst.max(largest_difference(pv, tau));
        }
        prev = Some(tau.to_vec());
        let applied = p.reals("tau_applied", NJ);
        if let Some(pa) = &prev_applied {
            worst_applied = worst_applied.max(largest_difference(pa, &applied));
        }
        prev_applied = Some(applied);
        false
    });
    (worst, worst_applied)
}

#[test]
fn the_torque_rate_bounds_parameter_keeps_every_step_of_tau_inside_the_robot_s_band() {
    // The paper's profile makes the controller's torque jump by tens of N m within a step; with
    // torque_rate_bounds every step of tau is within dtau_max * dt = 1 N m, and so is the plant's applied torque.
    let (plain, plain_applied) = largest_torque_step(&[]);
    assert!(
        plain > 5.0,
        "the plain controller's largest step is only {plain} N m"
    );
    assert!(
        plain_applied <= 1.0 + 1e-9,
        "the plant's limiter let {plain_applied} N m through"
    );
    let (bounded, _) =
        largest_torque_step(&[("torque_rate_bounds", "true"), ("velocity_bounds", "true")]);
    assert!(
        bounded <= 1.0 + 1e-9,
        "with the bounds tau moved {bounded} N m in one step"
    );
}

#[test]
fn the_plant_fmu_simulates_the_arm_of_its_model_file_a_urdf_too() {
    use tspvc_controller::model::{urdf, Model};
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("plant_fmu_urdf");
    std::fs::create_dir_all(&dir).unwrap();
    // The Panda written as URDF, its ready pose moved (so that q0 shows where it came from).
    let file = dir.join("arm.toml");
    std::fs::write(dir.join("arm.urdf"), urdf::to_urdf(&Model::panda())).unwrap();
    std::fs::write(
        &file,
        "urdf = \"arm.urdf\"\nname = \"arm\"\nready = [0, -0.5, 0, -2.0, 0, 1.5, 0]\n",
    )
    .unwrap();
    let f = load(PLANT);
    let p = f.instantiate("p", false);
    assert_eq!(p.set("model_file", file.to_str().unwrap()), OK);
    assert_eq!(p.setup(0.0, None), OK);
    assert_eq!(p.enter_init(), OK);
    assert_eq!(p.reals("q0", NJ), vec![0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.0]);
    assert_eq!(p.exit_init(), OK);
    // Gravity alone for 10 ms: the arm moves.
    assert_eq!(p.do_step(0.0, 0.01), OK);
    let q = p.reals("q", NJ);
    assert!((q[1] - (-0.5)).abs() > 1e-6, "the arm moved: {q:?}");
    // A file that is not there: an error naming it, and the parameter keeps its value.
    let bad = f.instantiate("bad", false);
    let s = bad.set("model_file", "no/such/arm.urdf");
    assert_ne!(s, OK);
    let e = bad.last_error().unwrap_or_default();
    assert!(e.contains("no/such/arm.urdf"), "{e}");
}
