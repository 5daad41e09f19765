//! The end-effector load and the TCP pose of a model file, against analytic expressions: a load changes the
//! gravity torque by Jᵀ of its weight at its centre of mass, and the kinetic energy by that of one rigid
//! body; the `[tcp]` table is the same frame as `tcp_offset`; the checks name the bad entry.

use nalgebra::Vector3;
use tspvc_controller::model::*;
use tspvc_controller::testing::Rng;

fn load() -> PayloadDescription {
    PayloadDescription {
        mass: 1.3,
        com: [0.02, -0.03, 0.11],
        inertia: InertiaEntries {
            xx: 0.004,
            xy: 0.0005,
            xz: -0.0003,
            yy: 0.006,
            yz: 0.0002,
            zz: 0.003,
        },
    }
}

/// The Panda with its TCP at the load's centre of mass, flange orientation kept.
fn tcp_at(p: &[f64; 3]) -> Model {
    let mut d = Model::panda().description.clone();
    d.tcp_offset = 0.0;
    d.tcp = Some(TcpDescription {
        position: *p,
        rpy: [0.0; 3],
    });
    Model::from_description(d, "test").unwrap()
}

/// The bare Panda, the load, the Panda carrying it, and the Panda whose TCP is at the load's centre of mass.
struct LoadedPanda {
    bare: Model,
    load: PayloadDescription,
    loaded: Model,
    at_com: Model,
}

/// Runs `check` on 100 random states from `Rng(seed)`, with the [`LoadedPanda`] and one `Data`.
fn on_random_states(seed: u64, mut check: impl FnMut(&LoadedPanda, &mut Data, &mut Rng)) {
    let bare = Model::panda();
    let load = load();
    let arm = LoadedPanda {
        loaded: bare.with_payload(Some(load)).unwrap(),
        at_com: tcp_at(&load.com),
        bare,
        load,
    };
    let mut d = Data::new();
    let mut rng = Rng(seed);
    for _ in 0..100 {
        check(&arm, &mut d, &mut rng);
    }
}

#[test]
fn a_load_adds_the_gravity_torque_of_its_weight_at_its_centre_of_mass() {
    on_random_states(7, |arm, d, rng| {
        let q = rng.q(&arm.bare);
        let dg = gravity(&arm.loaded, d, &q) - gravity(&arm.bare, d, &q);
        let j = tcp_jacobian(&arm.at_com, d, &q);
        // τ_g = ∂V/∂q with V = −m gᵀ p_c: −J_vᵀ m g.
        let expect = -(j.fixed_rows::<3>(0).transpose() * (arm.bare.gravity * arm.load.mass));
        assert!((dg - expect).abs().max() < 1e-10, "{dg} vs {expect}");
    });
}

#[test]
fn a_load_adds_the_kinetic_energy_of_one_rigid_body() {
    on_random_states(8, |arm, d, rng| {
        let (q, qd) = (rng.q(&arm.bare), rng.v(2.0));
        let de = kinetic_energy(&arm.loaded, d, &q, &qd) - kinetic_energy(&arm.bare, d, &q, &qd);
        let k = tcp_kinematics(&arm.at_com, d, &q, &qd);
        let v: Vector3<f64> = k.twist.fixed_rows::<3>(0).into_owned();
        let w: Vector3<f64> = k.twist.fixed_rows::<3>(3).into_owned();
        // Inertia about the centre of mass in base axes: R I Rᵀ with R the flange's (= this TCP's) rotation.
        let i_base = k.pose.r * arm.load.inertia.matrix() * k.pose.r.transpose();
        let expect = 0.5 * arm.load.mass * v.norm_squared() + 0.5 * w.dot(&(i_base * w));
        assert!(
            (de - expect).abs() < 1e-10 * (1.0 + expect),
            "{de} vs {expect}"
        );
    });
}

#[test]
fn no_load_and_a_zero_load_are_the_bare_robot() {
    let bare = Model::panda();
    let zero = bare.with_payload(Some(PayloadDescription::NONE)).unwrap();
    assert_eq!(zero.links, bare.links);
    let back = bare
        .with_payload(Some(load()))
        .unwrap()
        .with_payload(None)
        .unwrap();
    assert_eq!(back.links, bare.links);
}

#[test]
fn the_scales_apply_to_the_load() {
    let loaded = Model::panda().with_payload(Some(load())).unwrap();
    let s = loaded.perturbed(1.05, 1.1).unwrap();
    let p = s.payload().unwrap();
    assert!((p.mass - 1.3 * 1.1).abs() < 1e-15);
    assert!((p.com[2] - 0.11 * 1.05).abs() < 1e-15);
    assert!((p.inertia.yy - 0.006 * 1.1).abs() < 1e-15);
    // with_payload takes a load as given, on the scaled robot.
    let again = s.with_payload(Some(load())).unwrap();
    assert_eq!(again.payload().unwrap().mass, 1.3);
    assert_eq!(again.length_scale, 1.05);
}

#[test]
fn the_bundled_hand_is_the_franka_hand_with_fingers() {
    let h = PayloadDescription::franka_hand();
    assert!((h.mass - 0.76).abs() < 1e-12);
    // About 3 cm beyond the flange, off-axis by the hand's −45° mounting.
    assert!((h.com[2] - 0.0311).abs() < 1e-4 && h.com[0] < 0.0 && h.com[1] > 0.0);
    h.check().unwrap();
    // In a model file, the same load.
    let text = format!(
        "{}\n{}",
        PANDA_TOML,
        FRANKA_HAND_TOML
            .lines()
            .filter(|l| !l.starts_with('#'))
            .collect::<Vec<_>>()
            .join("\n")
    );
    let m = Model::from_toml_str(&text, "panda+hand").unwrap();
    assert_eq!(m.payload(), Some(&h));
    let direct = Model::panda().with_payload(Some(h)).unwrap();
    assert_eq!(m.links, direct.links);
}

#[test]
fn a_tcp_table_is_the_frame_tcp_offset_gives() {
    let a = Model::panda();
    let b = tcp_at(&[0.0, 0.0, 0.1034]);
    let mut d = Data::new();
    let mut rng = Rng(9);
    for _ in 0..20 {
        let q = rng.q(&a);
        let (pa, pb) = (
            forward_kinematics(&a, &mut d, &q),
            forward_kinematics(&b, &mut d, &q),
        );
        assert!((pa.p - pb.p).norm() < 1e-15 && (pa.r - pb.r).abs().max() < 1e-15);
    }
    // rpy turns the TCP frame: yaw −π/4 turns x toward −y of the flange.
    let mut desc = a.description.clone();
    desc.tcp_offset = 0.0;
    desc.tcp = Some(TcpDescription {
        position: [0.0, 0.0, 0.1034],
        rpy: [0.0, 0.0, -std::f64::consts::FRAC_PI_4],
    });
    let c = Model::from_description(desc, "t").unwrap();
    let r = c.tcp_in_flange().r;
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert!((r[(0, 0)] - h).abs() < 1e-15 && (r[(1, 0)] + h).abs() < 1e-15);
}

#[test]
fn bad_loads_and_tcps_are_errors_naming_the_entry() {
    let msg = |text: String| {
        Model::from_toml_str(&text, "m.toml")
            .unwrap_err()
            .to_string()
    };
    let with = |extra: &str| format!("{PANDA_TOML}\n{extra}\n");
    let e = msg(with("[payload]\nmass = -1.0\n"));
    assert!(e.contains("m.toml") && e.contains("payload.mass"), "{e}");
    let e = msg(with(
        "[payload]\nmass = 1.0\ninertia = { xx = 0.01, xy = 0.0, xz = 0.0, yy = 0.01, yz = 0.0, zz = -0.01 }\n",
    ));
    assert!(
        e.contains("payload.inertia") && e.contains("semi-definite"),
        "{e}"
    );
    let e = msg(with(
        "[payload]\nmass = 1.0\ninertia = { xx = 0.001, xy = 0.0, xz = 0.0, yy = 0.001, yz = 0.0, zz = 0.01 }\n",
    ));
    assert!(e.contains("triangle"), "{e}");
    let e = msg(with("[payload]\nmass = 1.0\ncom = [0.0, 0.0]\n"));
    assert!(e.contains("com"), "{e}");
    // A TCP, a load and gravity no arm has.
    let e = msg(with("[tcp]\nposition = [0.0, 0.0, 200.0]\n"));
    assert!(e.contains("tcp.position[2]") && e.contains("beyond"), "{e}");
    let e = msg(with("[payload]\nmass = 1e300\n"));
    assert!(e.contains("payload.mass") && e.contains("1e4"), "{e}");
    let e = msg(PANDA_TOML.replace("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, -1e9]"));
    assert!(e.contains("gravity[2]"), "{e}");
    let e = PayloadDescription::from_toml_str("[payload]\nmas = 1.0\n", "p.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("p.toml") && e.contains("mas"), "{e}");
    assert!(Model::panda()
        .with_payload(Some(PayloadDescription {
            mass: f64::NAN,
            ..load()
        }))
        .is_err());
}

/// `Plan::replanned` on the same kinematics with a load is `Plan::new` with that load, without the IK; a
/// model with other kinematics is refused.
#[test]
fn replanning_on_a_load_equals_planning_with_it() {
    use tspvc_controller::model::PayloadDescription;
    use tspvc_controller::paper;
    use tspvc_controller::plan::{Plan, PlanConfig};
    let model = Model::panda();
    let load = Some(PayloadDescription::franka_hand());
    let base = Plan::new(model.clone(), paper::circle(), PlanConfig::default()).unwrap();
    let again = base.replanned(model.with_payload(load).unwrap()).unwrap();
    let fresh = Plan::new(
        model.with_payload(load).unwrap(),
        paper::circle(),
        PlanConfig::default(),
    )
    .unwrap();
    assert!(again.t_nom() > base.t_nom());
    assert!((again.t_nom() - fresh.t_nom()).abs() < 1e-12 * fresh.t_nom());
    assert_eq!(again.profile.x, fresh.profile.x);
    let longer = model.perturbed(1.05, 1.0).unwrap();
    let e = base.replanned(longer).unwrap_err().to_string();
    assert!(e.contains("kinematics"), "{e}");
}

/// The model file's optional qdd_max and dtau_max: the bundled Panda has Franka's values, a bad value is an
/// error naming the joint, and a plan can take them (`acceleration_limits = "model"`).
#[test]
fn acceleration_and_torque_rate_limits_in_the_model_file() {
    use tspvc_controller::paper;
    use tspvc_controller::plan::{AccelerationLimits, LimitSource, Plan, PlanConfig};
    let m = Model::panda();
    assert_eq!(
        m.limits.qdd_max.as_slice(),
        &[15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]
    );
    assert!(m.limits.dtau_max.iter().all(|&v| v == 1000.0));
    let mut d = m.description.clone();
    d.joint[3].qdd_max = Some(-1.0);
    let e = Model::from_description(d, "arm.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("joint 4") && e.contains("qdd_max") && e.contains("arm.toml"),
        "{e}"
    );
    let mut d = m.description.clone();
    d.joint[5].dtau_max = Some(f64::NAN);
    let e = Model::from_description(d, "arm.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("joint 6") && e.contains("dtau_max"), "{e}");
    // Absent: +inf, and a plan that asks for the model's limits says which joint lacks one.
    let mut d = m.description.clone();
    d.joint[1].qdd_max = None;
    let bare = Model::from_description(d, "arm.toml").unwrap();
    assert!(bare.limits.qdd_max[1].is_infinite());
    let from_model = PlanConfig {
        acceleration_limits: Some(AccelerationLimits::From(LimitSource::Model)),
        velocity_limits: true,
        ..PlanConfig::default()
    };
    let e = Plan::new(bare, paper::circle(), from_model.clone())
        .unwrap_err()
        .to_string();
    assert!(e.contains("qdd_max") && e.contains("joint 2"), "{e}");
    // The model's limits are the seven numbers given by hand.
    let by_hand = PlanConfig {
        acceleration_limits: Some(AccelerationLimits::Values([
            15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0,
        ])),
        ..from_model.clone()
    };
    let a = Plan::new(m.clone(), paper::circle(), from_model).unwrap();
    let b = Plan::new(m.clone(), paper::circle(), by_hand).unwrap();
    assert_eq!(a.t_nom(), b.t_nom());
    // The paper's experiment: T_nom ≈ 2.126 s (Table III's T/(1 + ΔP)) on the exact model with the velocity
    // and acceleration limits.
    assert!(
        (a.t_nom() / 2.126 - 1.0).abs() < 0.03,
        "T_nom {}",
        a.t_nom()
    );
    // The TOML spelling.
    let cfg: PlanConfig = toml::from_str("acceleration_limits = \"model\"").unwrap();
    assert_eq!(
        cfg.acceleration_limits,
        Some(AccelerationLimits::From(LimitSource::Model))
    );
}
