//! Bad use of the FMUs through their C ABI: every case returns fmi2Error (or NULL from fmi2Instantiate)
//! with the reason logged through the importer's logger, never crashes the host, and leaves the instance in
//! the Error state, where only the calls the standard allows are accepted until fmi2Reset brings it back.
//! Also: logging honours loggingOn and the categories, messages are passed as "%s" + text, the status
//! functions, and the unsupported functions.

#![deny(unsafe_op_in_unsafe_fn, clippy::undocumented_unsafe_blocks)]

use std::ffi::{c_char, CStr};
use std::ptr;
use tspvc_controller::model::NJ;
use tspvc_plant_sim::plant::Plant;
use tspvc_tests::host::{
    Api, Component, Fmu, HostInstance, Instance, LogRecord, Status, DISCARD, ERROR, OK, WARNING,
};
use tspvc_tests::paths::{fmu, CONTROLLER, PLANT};
use tspvc_tests::reference::{init_controller, measurement_values, measurement_vrs, Scenario};

fn load(id: &str) -> Fmu {
    Fmu::load(&fmu(id)).unwrap_or_else(|e| panic!("{id}: {e}"))
}

/// Asserts fmi2Error with a logged error containing `needle`.
#[track_caller]
fn expect_error(inst: &Instance, status: i32, needle: &str) {
    assert_eq!(status, ERROR, "expected fmi2Error; log: {:?}", inst.logs());
    let e = inst.last_error().expect("an error message was logged");
    assert!(
        e.contains(needle),
        "error {e:?} does not mention {needle:?}"
    );
}

/// [`expect_error`], then `fmi2Reset` back to Instantiated.
#[track_caller]
fn expect_error_and_reset(inst: &Instance, status: i32, needle: &str) {
    expect_error(inst, status, needle);
    assert_eq!(inst.reset(), OK);
}

/// The instance is in the Error state: a call it does not allow there is refused as such.
#[track_caller]
fn assert_in_error_state(inst: &Instance) {
    expect_error(inst, inst.do_step(0.0, 1e-3), "not allowed in state Error");
}

/// Sets the controller's inputs to the plant's measurement at rest at the planned start (with the inputs
/// at their start values the arm is stretched out, a singular pose where a step warns and holds the torque).
fn feed(c: &Instance) {
    let sc = Scenario::study_c3_pvc_s1();
    let mut plant = Plant::new(&sc.nominal, sc.plant.clone(), sc.plan.q_start()).unwrap();
    let y = measurement_values(&plant.measure());
    assert_eq!(c.set_real(&measurement_vrs(c.fmu()), &y), OK);
}

/// A controller initialised at t = 0 with a regular measurement on its inputs.
fn ready(f: &Fmu, name: &str) -> Instance {
    let c = init_controller(f, name);
    feed(&c);
    c
}

/// After fmi2Reset the instance runs normally again.
#[track_caller]
fn assert_reset_recovers(inst: &Instance) {
    assert_eq!(inst.reset(), OK);
    assert_eq!(inst.setup(0.0, None), OK);
    assert_eq!(inst.enter_init(), OK);
    assert_eq!(inst.exit_init(), OK, "{:?}", inst.last_error());
    feed(inst);
    assert_eq!(inst.do_step(0.0, 1e-3), OK, "{:?}", inst.last_error());
}

#[test]
fn a_singular_measurement_warns_and_holds_the_torque() {
    // The inputs' start values put the arm stretched out: the factorisation fails, fmi2Warning.
    let f = load(CONTROLLER);
    let c = f.instantiate("c", true);
    assert_eq!(c.enter_init(), OK);
    assert_eq!(c.exit_init(), OK);
    assert_eq!(c.do_step(0.0, 1e-3), WARNING);
    let logs = c.logs();
    let w = logs
        .iter()
        .find(|l| l.status == WARNING)
        .expect("a warning was logged");
    assert_eq!(w.category, "logStatusWarning");
    assert!(w.text.contains("the previous torque is held"), "{}", w.text);
    assert_eq!(c.reals("tau", NJ), vec![0.0; NJ]);
    feed(&c);
    assert_eq!(c.do_step(1e-3, 1e-3), OK);
}

#[test]
fn instantiate_refuses_wrong_arguments_with_a_reason() {
    let f = load(CONTROLLER);
    let uri = f.resource_uri();
    let err = |r: Result<HostInstance, Vec<LogRecord>>| match r {
        Ok(_) => panic!("fmi2Instantiate returned an instance"),
        Err(logs) => {
            assert!(logs
                .iter()
                .all(|l| l.status == ERROR && l.category == "logStatusError"));
            logs.into_iter()
                .map(|l| l.text)
                .collect::<Vec<_>>()
                .join(" | ")
        }
    };
    let bad_guid = "{00000000-0000-0000-0000-000000000000}";
    let e = err(f.instantiate_with("c", 1, bad_guid, Some(&uri), false));
    assert!(e.contains("wrong GUID") && e.contains(f.guid()), "{e}");
    let e = err(f.instantiate_with("", 1, f.guid(), Some(&uri), false));
    assert!(e.contains("instanceName must be a non-empty string"), "{e}");
    let e = err(f.instantiate_with("c", 0, f.guid(), Some(&uri), false));
    assert!(e.contains("Co-Simulation only"), "{e}");
    let e = err(f.instantiate_with("c", 1, f.guid(), Some("http://example.org/r"), false));
    assert!(e.contains("scheme \"http\""), "{e}");
    let e = err(f.instantiate_with("c", 1, f.guid(), Some("file://server/share"), false));
    assert!(e.contains("not local"), "{e}");
    // No resource location: the model built into the binary (the same file) is used.
    let c = f
        .instantiate_with("c", 1, f.guid(), None, false)
        .expect("instantiates without resources");
    assert_eq!(c.setup(0.0, None), OK);
    assert_eq!(c.enter_init(), OK);
    assert_eq!(c.exit_init(), OK, "{:?}", c.last_error());
    // file:/path (one slash) is accepted too.
    let one_slash = uri.replacen("file://", "file:", 1);
    assert!(f
        .instantiate_with("c", 1, f.guid(), Some(&one_slash), false)
        .is_ok());
    // NULL callbacks: NULL, no crash.
    let name = c"x";
    let guid = std::ffi::CString::new(f.guid().to_owned()).unwrap();
    // SAFETY: NUL-terminated strings for the call; NULL callbacks, which the FMU must refuse.
    let r = unsafe {
        (f.api().fmi2Instantiate)(
            name.as_ptr(),
            1,
            guid.as_ptr(),
            ptr::null(),
            ptr::null(),
            0,
            0,
        )
    };
    assert!(r.is_null());
}

#[test]
fn null_and_freed_components_and_null_arrays_are_errors_not_crashes() {
    let f = load(CONTROLLER);
    // SAFETY: NULL components, which the FMU must refuse; scalars otherwise.
    unsafe {
        assert_eq!((f.api().fmi2DoStep)(ptr::null_mut(), 0.0, 1e-3, 0), ERROR);
        assert_eq!((f.api().fmi2Reset)(ptr::null_mut()), ERROR);
        (f.api().fmi2FreeInstance)(ptr::null_mut());
    }
    let c = f.instantiate("c", false);
    // SAFETY: a live component; NULL arrays with 3 entries, which the FMU must refuse.
    let s = unsafe { (f.api().fmi2SetReal)(c.component(), ptr::null(), 3, ptr::null()) };
    expect_error_and_reset(&c, s, "vr is NULL with 3 entries");
    // nvr = 0 with NULL arrays is fine.
    // SAFETY: a live component; NULL arrays with no entries.
    let s = unsafe { (f.api().fmi2SetReal)(c.component(), ptr::null(), 0, ptr::null()) };
    assert_eq!(s, OK);
    assert_eq!(c.enter_init(), OK);
    // SAFETY: a live component and one value reference; a NULL value array, which the FMU must refuse.
    let s = unsafe { (f.api().fmi2GetReal)(c.component(), [0u32].as_ptr(), 1, ptr::null_mut()) };
    expect_error(&c, s, "value is NULL");
}

#[test]
fn do_step_before_initialisation_is_refused() {
    let f = load(CONTROLLER);
    let c = f.instantiate("c", false);
    expect_error(
        &c,
        c.do_step(0.0, 1e-3),
        "fmi2DoStep: not allowed in state Instantiated (allowed in: stepComplete)",
    );
    assert_in_error_state(&c);
    assert_reset_recovers(&c);
    assert_eq!(c.reset(), OK);
    assert_eq!(c.enter_init(), OK);
    expect_error(
        &c,
        c.do_step(0.0, 1e-3),
        "not allowed in state InitializationMode",
    );
}

#[test]
fn step_sizes_must_be_positive_and_equal_to_dt() {
    let f = load(CONTROLLER);
    let c = ready(&f, "c");
    for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        expect_error(&c, c.do_step(0.0, h), "must be a positive number");
        assert_in_error_state(&c);
        assert_reset_recovers(&c);
        assert_eq!(c.reset(), OK);
        assert_eq!(c.enter_init(), OK);
        assert_eq!(c.exit_init(), OK);
    }
    expect_error(
        &c,
        c.do_step(0.0, 2e-3),
        "communicationStepSize h = 0.002 s differs from the control interval dt = 0.001 s",
    );
    // The plant takes any positive step, but not a non-positive one.
    let pf = load(PLANT);
    let p = pf.instantiate("p", false);
    assert_eq!(p.enter_init(), OK);
    assert_eq!(p.exit_init(), OK);
    assert_eq!(p.do_step(0.0, 5e-3), OK);
    expect_error(&p, p.do_step(5e-3, 0.0), "must be a positive number");
}

#[test]
fn the_communication_point_must_match() {
    let f = load(CONTROLLER);
    let c = f.instantiate("c", false);
    assert_eq!(c.setup(0.25, None), OK);
    assert_eq!(c.enter_init(), OK);
    assert_eq!(c.exit_init(), OK);
    feed(&c);
    expect_error(
        &c,
        c.do_step(0.0, 1e-3),
        "currentCommunicationPoint = 0 does not match the instance's time 0.25",
    );
    assert_reset_recovers(&c); // (the reset goes back to startTime 0)
    assert_eq!(c.do_step(1e-3, 1e-3), OK);
    // Accumulated rounding (t = n h vs. t += h) is accepted; a skipped step is not.
    let t = 2e-3 + 1e-15;
    assert_eq!(c.do_step(t, 1e-3), OK);
    expect_error(&c, c.do_step(5e-3, 1e-3), "does not match");
}

#[test]
fn stepping_past_the_stop_time_is_refused() {
    let f = load(CONTROLLER);
    let c = f.instantiate("c", false);
    assert_eq!(c.setup(0.0, Some(0.002)), OK);
    assert_eq!(c.enter_init(), OK);
    assert_eq!(c.exit_init(), OK);
    feed(&c);
    assert_eq!(c.do_step(0.0, 1e-3), OK);
    assert_eq!(c.do_step(1e-3, 1e-3), OK);
    expect_error(&c, c.do_step(2e-3, 1e-3), "goes past stopTime = 0.002");
    let c = f.instantiate("c2", false);
    expect_error(
        &c,
        c.setup(1.0, Some(0.5)),
        "must be finite and not before startTime",
    );
}

#[test]
fn unknown_value_references_and_wrong_types_are_refused() {
    let f = load(CONTROLLER);
    let c = ready(&f, "c");
    let (s, _) = c.get_real(&[99_999]);
    expect_error(&c, s, "unknown value reference 99999");
    assert_reset_recovers(&c);
    expect_error_and_reset(
        &c,
        c.set_real(&[12_345], &[1.0]),
        "unknown value reference 12345",
    );
    let s = c.set_integer(&[f.vr("alpha")], &[1]);
    expect_error_and_reset(&c, s, "(alpha) is a Real variable, not a Integer one");
    assert_eq!(c.enter_init(), OK);
    let (s, _) = c.get_real(&[f.vr("controller")]);
    expect_error(&c, s, "(controller) is a Integer variable, not a Real one");
}

#[test]
fn fixed_parameters_outputs_and_calculated_parameters_cannot_be_set_when_not_allowed() {
    let f = load(CONTROLLER);
    let c = ready(&f, "c");
    expect_error(
        &c,
        c.set("k_gamma", "20"),
        "k_gamma is a fixed parameter: it can only be set before fmi2ExitInitializationMode",
    );
    assert_in_error_state(&c);
    assert_eq!(c.reset(), OK);
    expect_error_and_reset(
        &c,
        c.set("tau[1]", "1"),
        "tau[1] is an output and cannot be set",
    );
    expect_error_and_reset(&c, c.set("T_nom", "1"), "T_nom is a calculated parameter");
    assert_eq!(c.enter_init(), OK);
    assert_eq!(c.exit_init(), OK);
    expect_error_and_reset(&c, c.set("config", ""), "config is a fixed parameter");
    assert_eq!(c.enter_init(), OK);
    assert_eq!(c.exit_init(), OK);
    expect_error(&c, c.set("pvc", "false"), "pvc is a fixed parameter");
    // Inputs may be set in stepComplete.
    assert_reset_recovers(&c);
    assert_eq!(c.set("q[1]", "0.1"), OK);
}

#[test]
fn nan_and_infinite_values_are_refused() {
    let f = load(CONTROLLER);
    let c = ready(&f, "c");
    for (name, v) in [
        ("q[3]", f64::NAN),
        ("dq[1]", f64::INFINITY),
        ("p_e[2]", f64::NEG_INFINITY),
    ] {
        expect_error(
            &c,
            c.set_real(&[f.vr(name)], &[v]),
            "is not a finite number",
        );
        assert!(c.last_error().unwrap().contains(name));
        assert_in_error_state(&c);
        assert_reset_recovers(&c);
    }
    expect_error(&c, c.set_real(&[f.vr("alpha")], &[f64::NAN]), "alpha");
    // A quaternion that is not a unit one is a wiring error, reported at the step.
    assert_reset_recovers(&c);
    assert_eq!(c.set_real(&f.vrs("quat_e", 4), &[0.5, 0.0, 0.0, 0.0]), OK);
    expect_error(
        &c,
        c.do_step(1e-3, 1e-3),
        "is not a unit quaternion (norm 0.5)",
    );
    let pf = load(PLANT);
    let p = pf.instantiate("p", false);
    expect_error_and_reset(&p, p.set_real(&[pf.vr("tau[4]")], &[f64::NAN]), "tau[4]");
    expect_error_and_reset(&p, p.set("mass_scale", "0"), "mass_scale must be positive");
    expect_error(
        &p,
        p.set("integrator_step", "-1"),
        "integrator_step must be positive",
    );
}

#[test]
fn integer_parameters_outside_their_range_are_refused() {
    let f = load(CONTROLLER);
    let c = f.instantiate("c", false);
    type Case = (&'static str, &'static [i32], fn(i32) -> String, i32);
    let cases: [Case; 2] = [
        (
            "controller",
            &[0, 4, -1, 300],
            |v| format!("unknown controller {v}: use 1, 2 or 3"),
            2,
        ),
        (
            "lookahead_ticks",
            &[-1, 1001],
            |v| format!("lookahead_ticks must be in [0, 1000], got {v}"),
            0,
        ),
    ];
    for (name, bad, message, good) in cases {
        for &v in bad {
            expect_error_and_reset(&c, c.set_integer(&[f.vr(name)], &[v]), &message(v));
        }
        assert_eq!(c.set_integer(&[f.vr(name)], &[good]), OK);
        assert_eq!(c.enter_init(), OK);
        assert_eq!(c.integer(name), good);
        assert_eq!(c.reset(), OK);
    }
    // The default look-ahead, in a second instance.
    let d = f.instantiate("d", false);
    assert_eq!(d.enter_init(), OK);
    assert_eq!(d.integer("lookahead_ticks"), 8);
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn config_files_missing_malformed_or_invalid_are_refused_and_good_ones_apply() {
    let f = load(CONTROLLER);
    let dir = std::env::temp_dir().join(format!("tspvc-fmu-config-{}", std::process::id()));
    let c = f.instantiate("c", false);
    let missing = dir.join("absent 100%s.toml").to_string_lossy().into_owned();
    // The '%' reaches the log literally: messages are passed as "%s" + text.
    expect_error(
        &c,
        c.set("config", &missing),
        "cannot read the configuration file",
    );
    assert!(c.last_error().unwrap().contains("absent 100%s.toml"));
    assert_eq!(c.reset(), OK);
    // Refused when set, with the file and what is wrong: TOML syntax, an unknown key, a bad value, a table
    // the controller FMU does not take, a missing file relative to the resources folder.
    for (name, text, needle) in [
        ("bad.toml", "[controller\nalpha = 1", "bad.toml"),
        ("unknown.toml", "[controller]\nalpah = 1.0\n", "alpah"),
        (
            "invalid.toml",
            "[controller]\ndt = -1.0\n",
            "dt: must be a finite positive number",
        ),
        (
            "plant.toml",
            "[plant]\nmass_scale = 1.1\n",
            "takes no such table",
        ),
    ] {
        let file = write(&dir, name, text);
        expect_error_and_reset(&c, c.set("config", &file), needle);
    }
    expect_error_and_reset(
        &c,
        c.set("config", "no-such-config.toml"),
        "no-such-config.toml",
    );
    // A model file is relative to the setup file's folder: read when planning.
    let arm = write(&dir, "arm-setup.toml", "[model]\nfile = \"arm.toml\"\n");
    assert_eq!(c.set("config", &arm), OK, "{:?}", c.last_error());
    assert_eq!(c.enter_init(), OK);
    let want = format!("cannot read model file {}", dir.join("arm.toml").display());
    expect_error_and_reset(&c, c.exit_init(), &want);
    // A good file sets everything it names (the path included); set parameters override it.
    let good = write(
        &dir,
        "good.toml",
        "[model]\nlength_scale = 1.02\n[controller]\ncontroller = 1\nk_gamma = 2500.0\n\
         [plan]\ngrid_intervals = 400\n[path]\ntype = \"circle\"\nradius = 0.15\n",
    );
    assert_eq!(c.set("config", &good), OK, "{:?}", c.last_error());
    assert_eq!(c.set("alpha", "25"), OK);
    assert_eq!(c.enter_init(), OK);
    assert_eq!(c.integer("controller"), 1);
    assert_eq!(c.real("k_gamma"), 2500.0);
    assert_eq!(c.real("circle_radius"), 0.15);
    assert_eq!(c.real("model_length_scale"), 1.02);
    assert_eq!(c.real("alpha"), 25.0);
    assert_eq!(c.exit_init(), OK, "{:?}", c.last_error());
    assert_eq!(c.get_string(&[f.vr("config")]), (OK, vec![good.clone()]));
    // Relative to the resources folder of the unpacked FMU.
    write(
        &f.dir().join("resources"),
        "mine.toml",
        "[controller]\ncontroller = 2\n",
    );
    let c2 = f.instantiate("c2", false);
    assert_eq!(c2.set("config", "mine.toml"), OK, "{:?}", c2.last_error());
    assert_eq!(c2.enter_init(), OK);
    assert_eq!((c2.integer("controller"), c2.real("k_gamma")), (2, 750.0));
    // A circle parameter with a path that is not a circle.
    let line = write(
        &dir,
        "line.toml",
        "[path]\ntype = \"line\"\nfrom = [0.4, -0.1, 0.4]\nto = [0.4, 0.1, 0.4]\n",
    );
    let c3 = f.instantiate("c3", false);
    assert_eq!(c3.set("config", &line), OK);
    assert_eq!(c3.set("circle_radius", "0.1"), OK);
    assert_eq!(c3.enter_init(), OK);
    expect_error(
        &c3,
        c3.exit_init(),
        "the path of the configuration file is not a circle",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_infeasible_path_fails_initialisation_with_the_reason() {
    let f = load(CONTROLLER);
    let c = f.instantiate("c", false);
    assert_eq!(c.set("circle_radius", "2"), OK);
    assert_eq!(c.enter_init(), OK);
    expect_error(&c, c.exit_init(), "planning failed");
    assert_in_error_state(&c);
    assert_reset_recovers(&c);
    // A bad scale of the model is reported the same way.
    assert_eq!(c.reset(), OK);
    assert_eq!(c.set("model_length_scale", "-1"), OK);
    assert_eq!(c.enter_init(), OK);
    expect_error(&c, c.exit_init(), "length_scale");
}

#[test]
fn in_the_error_state_only_the_allowed_calls_are_accepted() {
    let f = load(CONTROLLER);
    let c = ready(&f, "c");
    assert_eq!(c.do_step(0.0, 1e-3), OK);
    expect_error(&c, c.do_step(0.0, 1e-3), "does not match");
    // Refused in Error:
    expect_error(
        &c,
        c.set("q[1]", "0"),
        "fmi2SetReal: not allowed in state Error",
    );
    expect_error(
        &c,
        c.enter_init(),
        "fmi2EnterInitializationMode: not allowed in state Error",
    );
    expect_error(&c, c.exit_init(), "not allowed in state Error");
    expect_error(&c, c.setup(0.0, None), "not allowed in state Error");
    expect_error(
        &c,
        c.terminate(),
        "fmi2Terminate: not allowed in state Error",
    );
    expect_error(
        &c,
        c.last_successful_time().0,
        "fmi2GetRealStatus: not allowed in state Error",
    );
    // Accepted in Error: the getters (for debugging), fmi2SetDebugLogging, the FMU state, fmi2Reset.
    assert_eq!(c.get_real(&f.vrs("tau", NJ)).0, OK);
    assert_eq!(c.get_integer(&[f.vr("phase")]).0, OK);
    assert_eq!(c.set_debug_logging(true, &[]), OK);
    let mut st = ptr::null_mut();
    assert_eq!(c.get_fmu_state(&mut st), OK);
    // SAFETY: the state the FMU just returned, freed once.
    assert_eq!(unsafe { c.free_fmu_state(&mut st) }, OK);
    assert_reset_recovers(&c);
    // Terminated: getters yes, steps no.
    assert_eq!(c.terminate(), OK);
    assert_eq!(c.get_real(&f.vrs("tau", NJ)).0, OK);
    expect_error(&c, c.do_step(1e-3, 1e-3), "not allowed in state Terminated");
}

#[test]
fn an_fmu_state_restores_an_instance_from_the_error_state() {
    let f = load(CONTROLLER);
    let c = ready(&f, "c");
    assert_eq!(c.do_step(0.0, 1e-3), OK);
    let mut st = ptr::null_mut();
    assert_eq!(c.get_fmu_state(&mut st), OK);
    expect_error(&c, c.do_step(7.0, 1e-3), "does not match");
    // SAFETY: the state the FMU returned above, not freed.
    assert_eq!(unsafe { c.set_fmu_state(st) }, OK);
    assert_eq!(c.do_step(1e-3, 1e-3), OK);
    // SAFETY: the same state, freed once.
    assert_eq!(unsafe { c.free_fmu_state(&mut st) }, OK);
    // A pointer that is not an FMU state: 64 readable bytes without its magic number, which the FMU reads
    // first and refuses.
    let mut junk = [0u64; 8];
    // SAFETY: see above; the FMU documents that it rejects such a pointer.
    let s = unsafe { c.set_fmu_state(junk.as_mut_ptr().cast()) };
    expect_error(&c, s, "not an FMU state of this FMU");
}

#[test]
fn unsupported_functions_log_and_return_fmi2error() {
    let f = load(CONTROLLER);
    type Call = (&'static str, fn(&Api, Component) -> Status);
    // Each is called on a live component with NULL arrays of no entries (or a writable place), arguments
    // the function must not read before it refuses the call.
    let calls: [Call; 7] = [
        ("fmi2SerializedFMUstateSize", |a, c| {
            let mut n = 0usize;
            // SAFETY: see above.
            unsafe { (a.fmi2SerializedFMUstateSize)(c, ptr::null_mut(), &mut n) }
        }),
        ("fmi2SerializeFMUstate", |a, c| {
            // SAFETY: see above.
            unsafe { (a.fmi2SerializeFMUstate)(c, ptr::null_mut(), ptr::null_mut(), 0) }
        }),
        ("fmi2DeSerializeFMUstate", |a, c| {
            let mut s = ptr::null_mut();
            // SAFETY: see above.
            unsafe { (a.fmi2DeSerializeFMUstate)(c, ptr::null(), 0, &mut s) }
        }),
        ("fmi2GetDirectionalDerivative", |a, c| {
            let (n, v) = (ptr::null(), ptr::null_mut());
            // SAFETY: see above.
            unsafe { (a.fmi2GetDirectionalDerivative)(c, n, 0, n, 0, ptr::null(), v) }
        }),
        ("fmi2SetRealInputDerivatives", |a, c| {
            // SAFETY: see above.
            unsafe { (a.fmi2SetRealInputDerivatives)(c, ptr::null(), 0, ptr::null(), ptr::null()) }
        }),
        ("fmi2GetRealOutputDerivatives", |a, c| {
            let (n, v) = (ptr::null(), ptr::null_mut());
            // SAFETY: see above.
            unsafe { (a.fmi2GetRealOutputDerivatives)(c, n, 0, ptr::null(), v) }
        }),
        ("fmi2CancelStep", |a, c| {
            // SAFETY: see above.
            unsafe { (a.fmi2CancelStep)(c) }
        }),
    ];
    for (name, call) in calls {
        let c = ready(&f, "c");
        expect_error(
            &c,
            call(f.api(), c.component()),
            &format!("{name}: not supported by this FMU"),
        );
        assert_in_error_state(&c);
    }
}

#[test]
fn the_status_functions() {
    let f = load(CONTROLLER);
    let c = f.instantiate("c", false);
    expect_error(
        &c,
        c.last_successful_time().0,
        "fmi2GetRealStatus: not allowed in state Instantiated",
    );
    let c = ready(&f, "c");
    assert_eq!(c.do_step(0.0, 1e-3), OK);
    assert_eq!(c.last_successful_time(), (OK, 1e-3));
    let (a, comp) = (f.api(), c.component());
    let (mut b, mut s, mut i, mut p) = (-1, -1, -1, ptr::null());
    // SAFETY: a live component and one writable value each.
    let got = unsafe {
        [
            (a.fmi2GetBooleanStatus)(comp, 3, &mut b),
            (a.fmi2GetStatus)(comp, 0, &mut s),
            (a.fmi2GetIntegerStatus)(comp, 0, &mut i),
            (a.fmi2GetStringStatus)(comp, 1, &mut p),
        ]
    };
    assert_eq!(got, [OK, DISCARD, DISCARD, DISCARD]);
    assert_eq!(b, 0);
    // Discard is not an error: the instance goes on.
    assert_eq!(c.do_step(1e-3, 1e-3), OK);
}

#[test]
fn logging_honours_logging_on_and_the_categories() {
    let f = load(CONTROLLER);
    // loggingOn = false: no events, errors still.
    let quiet = ready(&f, "quiet");
    assert!(quiet.logs().is_empty(), "{:?}", quiet.logs());
    expect_error(&quiet, quiet.do_step(3.0, 1e-3), "does not match");
    assert!(quiet.logs().iter().all(|l| l.status == ERROR));
    // loggingOn = true: events of instantiation, planning and phase changes, in logEvents.
    let loud = f.instantiate("loud", true);
    assert_eq!(loud.enter_init(), OK);
    assert_eq!(loud.exit_init(), OK);
    feed(&loud);
    let logs = loud.take_logs();
    assert!(logs
        .iter()
        .any(|l| l.text.contains("planned on") && l.text.contains("T_nom")));
    assert!(logs
        .iter()
        .all(|l| l.category == "logEvents" && l.status == OK && l.instance == "loud"));
    // All categories off, then logEvents alone on again.
    assert_eq!(loud.set_debug_logging(false, &[]), OK);
    assert_eq!(loud.do_step(0.0, 1e-3), OK);
    assert_eq!(loud.terminate(), OK);
    assert!(loud.take_logs().is_empty());
    assert_eq!(loud.set_debug_logging(true, &["logEvents"]), OK);
    assert_eq!(loud.reset(), OK);
    assert!(loud
        .take_logs()
        .iter()
        .any(|l| l.text.contains("fmi2Reset")));
    assert_eq!(loud.set_debug_logging(false, &["logEvents"]), OK);
    assert_eq!(loud.reset(), OK);
    assert!(loud.take_logs().is_empty());
    expect_error(
        &loud,
        loud.set_debug_logging(true, &["logEverything"]),
        "unknown log category \"logEverything\"",
    );
    // The declared categories are those of the model description.
    for cat in [
        "logEvents",
        "logStatusWarning",
        "logStatusDiscard",
        "logStatusError",
    ] {
        assert!(f
            .model_description()
            .contains(&format!("<Category name=\"{cat}\"")));
    }
}

#[test]
fn get_string_returns_per_instance_copies() {
    let f = load(CONTROLLER);
    let dir = std::env::temp_dir().join(format!("tspvc-fmu-strings-{}", std::process::id()));
    let a = write(&dir, "a.toml", "[controller]\nalpha = 21.0\n");
    let b = write(&dir, "b.toml", "[controller]\nalpha = 22.0\n");
    let c1 = f.instantiate("c1", false);
    let c2 = f.instantiate("c2", false);
    assert_eq!(c1.set("config", &a), OK);
    assert_eq!(c2.set("config", &b), OK);
    assert_eq!(c1.enter_init(), OK);
    assert_eq!(c2.enter_init(), OK);
    let vr = [f.vr("config")];
    let mut p1 = [ptr::null()];
    let mut p2 = [ptr::null()];
    let get = |c: &Instance, p: &mut [*const c_char; 1]| {
        // SAFETY: a live component, one value reference and one writable pointer.
        unsafe { (f.api().fmi2GetString)(c.component(), vr.as_ptr(), 1, p.as_mut_ptr()) }
    };
    assert_eq!(get(&c1, &mut p1), OK);
    assert_eq!(get(&c2, &mut p2), OK);
    // The first instance's string is still valid after a call on the second.
    // SAFETY: the strings the FMU returned, valid until the next fmi2GetString on their instance.
    let (s1, s2) = unsafe { (CStr::from_ptr(p1[0]), CStr::from_ptr(p2[0])) };
    assert_eq!(
        (s1.to_str().unwrap(), s2.to_str().unwrap()),
        (a.as_str(), b.as_str())
    );
    assert_eq!((c1.real("alpha"), c2.real("alpha")), (21.0, 22.0));
    let _ = std::fs::remove_dir_all(&dir);
}
