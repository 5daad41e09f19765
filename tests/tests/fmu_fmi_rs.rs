//! A second, independent importer on the same FMUs: the `fmi-rs` crate (CATIA-Systems, the engine of
//! fmusim) unpacks them, validates their model descriptions against the FMI 2.0 rules and steps the
//! controller against the plant; the torques must be the in-process run's.

use fmi_rs::fmi2::builder::FMU2Builder;
use fmi_rs::fmi2::types::{fmi2Status, fmi2StatusKind};
use fmi_rs::model_description::fmi2::ModelDescription;
use tspvc_controller::model::NJ;
use tspvc_tests::paths::{fmu, CONTROLLER, PLANT};
use tspvc_tests::reference::{max_abs_diff, torques, Scenario, MEASUREMENT};

fn vrs(md: &ModelDescription, name: &str, n: usize) -> Vec<u32> {
    (1..=n)
        .map(|i| {
            md.variable_by_name(&format!("{name}[{i}]"))
                .unwrap_or_else(|_| panic!("{name}[{i}]"))
                .valueReference
        })
        .collect()
}

#[test]
fn fmi_rs_finds_no_problem_in_either_model_description() {
    for id in [CONTROLLER, PLANT] {
        let b = FMU2Builder::new(&fmu(id)).expect("fmi-rs unpacks and parses the FMU");
        let md = &b.model_description;
        let problems: Vec<String> = md.validate().into_iter().map(|p| p.message).collect();
        assert!(problems.is_empty(), "{id}: {problems:?}");
        assert_eq!(md.coSimulation.as_ref().unwrap().modelIdentifier, id);
        assert!(md.modelVariables.len() > 50);
    }
}

#[test]
fn fmi_rs_steps_the_controller_against_the_plant_like_the_in_process_run() {
    let sc = Scenario::study_c3_pvc_s1();
    let want = torques(&sc.run());
    let cb = FMU2Builder::new(&fmu(CONTROLLER)).unwrap();
    let pb = FMU2Builder::new(&fmu(PLANT)).unwrap();
    let (cmd, pmd) = (&cb.model_description, &pb.model_description);
    let c = cb.instantiate_cs("controller").expect("instantiates");
    let p = pb.instantiate_cs("plant").expect("instantiates");

    assert_eq!(c.getVersion(), "2.0");
    assert_eq!(c.getTypesPlatform(), "default");
    assert_eq!(c.setupExperiment(None, 0.0, None), fmi2Status::Ok);
    assert_eq!(c.enterInitializationMode(), fmi2Status::Ok);
    assert_eq!(c.exitInitializationMode(), fmi2Status::Ok);
    let mut q0 = [0.0; NJ];
    assert_eq!(c.getReal(&vrs(cmd, "q_start", NJ), &mut q0), fmi2Status::Ok);
    assert_eq!(q0.to_vec(), sc.q_start().to_vec());

    assert_eq!(p.setupExperiment(None, 0.0, None), fmi2Status::Ok);
    assert_eq!(p.setReal(&vrs(pmd, "q0", NJ), &q0), fmi2Status::Ok);
    assert_eq!(p.enterInitializationMode(), fmi2Status::Ok);
    assert_eq!(p.exitInitializationMode(), fmi2Status::Ok);

    let y_vrs: Vec<u32> = MEASUREMENT
        .iter()
        .flat_map(|(n, k)| vrs(pmd, n, *k))
        .collect();
    let u_vrs: Vec<u32> = MEASUREMENT
        .iter()
        .flat_map(|(n, k)| vrs(cmd, n, *k))
        .collect();
    let (tau_out, tau_in) = (vrs(cmd, "tau", NJ), vrs(pmd, "tau", NJ));
    let mut y = vec![0.0; y_vrs.len()];
    let mut got = Vec::with_capacity(want.len());
    let h = 1e-3;
    let mut t = 0.0;
    for _ in 0..want.len() {
        assert_eq!(p.getReal(&y_vrs, &mut y), fmi2Status::Ok);
        assert_eq!(c.setReal(&u_vrs, &y), fmi2Status::Ok);
        assert_eq!(c.doStep(t, h, 0), fmi2Status::Ok);
        let mut tau = [0.0; NJ];
        assert_eq!(c.getReal(&tau_out, &mut tau), fmi2Status::Ok);
        assert_eq!(p.setReal(&tau_in, &tau), fmi2Status::Ok);
        assert_eq!(p.doStep(t, h, 0), fmi2Status::Ok);
        got.push(tau);
        t += h;
    }
    let d = max_abs_diff(&got, &want);
    println!(
        "fmi-rs co-simulation: max |d tau| = {d:e} N m over {} ticks",
        want.len()
    );
    assert!(d <= 1e-9, "{d:e}");

    let mut last = 0.0;
    assert_eq!(
        c.getRealStatus(&fmi2StatusKind::LastSuccessfulTime, &mut last),
        fmi2Status::Ok
    );
    assert_eq!(last, t);
    let mut phase = [0];
    assert_eq!(
        c.getInteger(
            &[cmd.variable_by_name("phase").unwrap().valueReference],
            &mut phase
        ),
        fmi2Status::Ok
    );
    assert_eq!(phase[0], 2, "the path is done");
    // Bad use through fmi-rs: a step that does not start at the current time.
    assert_eq!(c.doStep(t + 1.0, h, 0), fmi2Status::Error);
    assert_eq!(c.reset(), fmi2Status::Ok);
    assert_eq!(
        c.terminate(),
        fmi2Status::Error,
        "Terminate is not allowed in Instantiated"
    );
    assert_eq!(p.terminate(), fmi2Status::Ok);
}
