//! The library's TOML parsers against mutated and random text: the model file (`Model::from_toml_str`, and
//! the payload and URDF-overlay files of `files::read_model*`), the path file (`PathDescription::from_toml_str`
//! and `build`), the setup file (`SetupFile::parse` then `Setup::build`, as `tspvc run --config` and the
//! controller FMU's `config` do) with the override layer, and the controller configuration
//! (`ControllerConfig::from_toml_str`). 100,000 seeded cases per target (`common/text_fuzz.rs`: mutations of
//! the bundled files and of the documented examples), each accepted or refused with a named error, never a
//! panic; what is accepted must hold finite values (bounded: a few seconds per target in release).
//!
//! Nothing here plans: a setup is checked as far as the parse-only steps go (the merged document, the
//! controller configuration, the path's `build`, the controller's model); `[plan]` is checked by
//! `Plan::new`, which plans, and is only parsed here.

#[path = "common/setup_seeds.rs"]
mod setup_seeds;
#[path = "common/text_fuzz.rs"]
mod text_fuzz;

use nalgebra::{Matrix3, Vector3};
use setup_seeds::{fuzz_setup, paper_setup, CONTROLLER_ONLY};
use text_fuzz::{fuzz, Outcome, CASES};
use tspvc_controller::config::{ConfigError, ControllerConfig};
use tspvc_controller::model::urdf::{self, UrdfOptions, UrdfOverlay};
use tspvc_controller::model::{
    crba, forward_kinematics, gravity, rnea, Data, Model, ModelError, PayloadDescription, Vector7,
    FRANKA_HAND_TOML, NJ, PANDA_TOML,
};
use tspvc_controller::paper;
use tspvc_controller::path::{PathDescription, PathError};
use tspvc_controller::setup::{NoTable, Overrides, Setup, SetupError, SetupFile};

// --- Checks of what a parser returns ---------------------------------------------------------------------

/// Whether a file parser's rejection says what: the file, a message, and the field for a bad value.
fn says_what(file: &str, field: Option<&str>, message: &str) -> bool {
    !file.is_empty() && field.map_or(true, |f| !f.trim().is_empty()) && !message.trim().is_empty()
}

/// `e` rejected when it says what (`named`), else broken: "`kind` error that does not say what".
fn rejection(named: bool, e: &(impl std::fmt::Display + std::fmt::Debug), kind: &str) -> Outcome {
    if named {
        Outcome::Rejected(e.to_string())
    } else {
        Outcome::Broken(format!("a {kind} error that does not say what: {e:?}"))
    }
}

/// A rejection of a file parser whose error has `Parse { file, message }` and `Invalid { file, field,
/// message }` variants (the model's and the path's): it names the file, says what, and names the field of
/// a bad value.
macro_rules! file_error {
    ($e:expr, $error:ident, $kind:literal) => {{
        let e = $e;
        let named = match e {
            $error::Parse { file, message } => says_what(file, None, message),
            $error::Invalid {
                file,
                field,
                message,
            } => says_what(file, Some(field), message),
            _ => false,
        };
        rejection(named, e, $kind)
    }};
}

fn model_error(e: &ModelError) -> Outcome {
    file_error!(e, ModelError, "model")
}

fn finite_vec(what: &str, v: &[f64]) -> Result<(), String> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!("{what}[{i}] = {} is not finite", v[i])),
    }
}

fn finite_mat(what: &str, m: &Matrix3<f64>) -> Result<(), String> {
    finite_vec(what, m.as_slice())
}

/// Every value of an accepted model is finite (the optional limits `qdd_max` and `dtau_max` may be +∞, "none
/// given"), the limits are ordered, and the algorithms give finite results at the ready pose and mid-range.
fn check_model(m: &Model) -> Result<(), String> {
    let l = &m.limits;
    finite_vec("gravity", m.gravity.as_slice())?;
    finite_vec("q_min", l.q_min.as_slice())?;
    finite_vec("q_max", l.q_max.as_slice())?;
    finite_vec("qd_max", l.qd_max.as_slice())?;
    finite_vec("tau_min", l.tau_min.as_slice())?;
    finite_vec("tau_max", l.tau_max.as_slice())?;
    for i in 0..NJ {
        if l.q_min[i] > l.q_max[i] || l.qd_max[i] <= 0.0 || l.tau_min[i] >= l.tau_max[i] {
            return Err(format!("joint {} has disordered limits: {l:?}", i + 1));
        }
        for (name, v) in [("qdd_max", l.qdd_max[i]), ("dtau_max", l.dtau_max[i])] {
            if v.is_nan() || v <= 0.0 {
                return Err(format!("{name}[{i}] = {v} is not positive"));
            }
        }
        let link = &m.links[i];
        if !link.mass.is_finite() {
            return Err(format!("link {} mass {} is not finite", i + 1, link.mass));
        }
        finite_vec(&format!("link {} com", i + 1), link.com.as_slice())?;
        finite_mat(&format!("link {} inertia", i + 1), &link.inertia)?;
        finite_mat(&format!("axis frame {}", i + 1), &m.axis_frames[i])?;
    }
    finite_vec("ready", m.ready.as_slice())?;
    if let Some((i, v)) = m.first_outside_limits(&m.ready) {
        return Err(format!("ready[{i}] = {v} is outside the joint limits"));
    }
    let tcp = m.tcp_in_flange();
    finite_mat("tcp rotation", &tcp.r)?;
    finite_vec("tcp position", tcp.p.as_slice())?;
    if let Some(f) = &m.friction {
        for (i, f) in f.iter().enumerate() {
            finite_vec(&format!("friction {i}"), &[f.phi1, f.phi2, f.phi3])?;
        }
    }
    let mut data = Data::new();
    for q in [m.ready, m.q_mid()] {
        let pose = forward_kinematics(m, &mut data, &q);
        finite_mat("forward kinematics rotation", &pose.r)?;
        finite_vec("forward kinematics position", pose.p.as_slice())?;
        finite_vec("gravity torque", gravity(m, &mut data, &q).as_slice())?;
        finite_vec("mass matrix", crba(m, &mut data, &q).as_slice())?;
        let qd = Vector7::from_element(0.5);
        finite_vec("rnea", rnea(m, &mut data, &q, &qd, &qd).as_slice())?;
    }
    Ok(())
}

fn model_outcome(r: Result<Model, ModelError>) -> Outcome {
    match r {
        Ok(m) => match check_model(&m) {
            Ok(()) => Outcome::Accepted,
            Err(why) => Outcome::Broken(format!("accepted a model with {why}")),
        },
        Err(e) => model_error(&e),
    }
}

fn path_error(e: &PathError) -> Outcome {
    file_error!(e, PathError, "path")
}

/// An accepted path is finite with a proper rotation at every s, its derivatives included.
fn check_path(d: &PathDescription, file: &str) -> Outcome {
    let path = match d.build(file) {
        Ok(p) => p,
        Err(e) => return path_error(&e),
    };
    for s in [0.0, 0.13, 0.5, 0.77, 1.0] {
        let p = path.eval(s);
        let all = [p.p, p.dp, p.ddp, p.w, p.dw, p.wa, p.dwa];
        if let Some(v) = all.iter().find(|v| v.iter().any(|x| !x.is_finite())) {
            return Outcome::Broken(format!(
                "accepted a path that is not finite at s = {s}: {v:?} in {p:?}"
            ));
        }
        for (what, r) in [("R_d", &p.r), ("R_a", &p.ra)] {
            let err = (r.transpose() * r - Matrix3::identity()).abs().max();
            if !(err < 1e-6 && r.determinant() > 0.0) {
                return Outcome::Broken(format!(
                    "accepted a path whose {what} at s = {s} is not a rotation: {r:?}"
                ));
            }
        }
    }
    Outcome::Accepted
}

fn config_error(e: &ConfigError) -> Outcome {
    let named = !e.field.trim().is_empty() && !e.message.trim().is_empty();
    rejection(named, e, "configuration")
}

fn setup_error(e: &SetupError) -> Outcome {
    let named = match e {
        SetupError::File { origin, message } => !origin.is_empty() && !message.trim().is_empty(),
        // The key may be empty: the message says so ("empty key segment").
        SetupError::Key { message, .. } => !message.trim().is_empty(),
        SetupError::Invalid { message, .. } => !message.trim().is_empty(),
        SetupError::Config(c) => !c.field.trim().is_empty() && !c.message.trim().is_empty(),
        SetupError::Value(m) => !m.trim().is_empty(),
        SetupError::Usage(u) => !u.to_string().trim().is_empty(),
    };
    rejection(named, e, "setup")
}

/// A built setup: its controller configuration valid, its path built and finite, the controller's model of
/// the bundled Panda (when the setup names no model file) finite.
fn check_setup(s: &Setup, panda: &Model) -> Outcome {
    if let Err(e) = s.controller.validate() {
        return Outcome::Broken(format!("built a setup whose controller is invalid: {e}"));
    }
    match check_path(&s.path(), "<setup path>") {
        Outcome::Accepted => {}
        other => return other,
    }
    if s.model.file.is_some() {
        return Outcome::Accepted;
    }
    match s.controller_model(panda) {
        Ok(m) => match check_model(&m) {
            Ok(()) => match s.controller.check_model(&m.limits) {
                Ok(()) => Outcome::Accepted,
                Err(e) => config_error(&e),
            },
            Err(why) => Outcome::Broken(format!(
                "built a setup whose controller model has {why} (model section {:?})",
                s.model
            )),
        },
        Err(e) => model_error(&e),
    }
}

// --- Seeds and fragments ---------------------------------------------------------------------------------

/// The bundled Panda in its other forms: with a `[tcp]` frame and a `[payload]`, and placed by URDF-style
/// origins and axes (the model of the Panda's URDF).
fn model_seeds() -> Vec<String> {
    let panda = Model::panda();
    let mut d = panda.description.clone();
    d.payload = Some(PayloadDescription::franka_hand());
    d.tcp = Some(tspvc_controller::model::TcpDescription {
        position: [0.0, 0.0, 0.05],
        rpy: [0.0, 0.0, -0.785],
    });
    let with_load = toml::to_string(&d).unwrap();
    let from_urdf = urdf::description_from_urdf(
        &urdf::to_urdf(&panda),
        "panda.urdf",
        &UrdfOptions::default(),
    )
    .unwrap();
    let by_origin = toml::to_string(&from_urdf).unwrap();
    vec![PANDA_TOML.to_owned(), with_load, by_origin]
}

const MODEL_FRAGMENTS: &[&str] = &[
    "[payload]\nmass = 0.76\ncom = [0.0, 0.0, 0.03]\ninertia = { xx = 0.001, xy = 0.0, xz = 0.0, yy = 0.001, yz = 0.0, zz = 0.001 }",
    "[payload]\nmass = 1.0\ninertia = { xx = 1.0, xy = 0.0, xz = 0.0, yy = 0.0, yz = 0.0, zz = 0.0 }",
    "[payload]\nmass = 0.0\ncom = [1e308, 0.0, 0.0]",
    "[tcp]\nposition = [0.0, 0.0, 0.1]\nrpy = [0.0, 0.0, 1.0]",
    "[tcp]\nposition = [1e308, 0.0, 0.1]\nrpy = [nan, 0.0, 1.0]",
    "axis = [1.0, 0.0, 0.0]",
    "axis = [0.0, -1.0, 0.0]",
    "axis = [0.6, 0.8, 0.0]",
    "axis = [0.0, 0.0, 0.0]",
    "axis = [1e308, 1e308, 1e308]",
    "origin = { xyz = [0.0, 0.0, 0.333], rpy = [0.0, 0.0, 0.0] }",
    "origin = { xyz = [0.0, 0.0, 1e3], rpy = [1e308, 0.0, 0.0] }",
    "tau_min = -87.0",
    "tau_min = 1e308",
    "qdd_max = 0.0",
    "dtau_max = -1.0",
    "ready = [0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0]",
    "ready = []",
    "ready = [0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.0]",
    "friction = { phi1 = 0.5, phi2 = 5.0, phi3 = 0.0 }",
    "inertia = { xx = 1.0, xy = 2.0, xz = 0.0, yy = 1.0, yz = 0.0, zz = 1.0 }",
    "inertia = { xx = 1e-300, xy = 0.0, xz = 0.0, yy = 1e-300, yz = 0.0, zz = 1e-300 }",
    "mass = 1e-300",
    "com = [100.0, -100.0, 100.0]",
    "[[joint]]\nname = \"extra\"\na = 0.0\nd = 0.0\nalpha = 0.0\nq_min = -1.0\nq_max = 1.0\nqd_max = 1.0\ntau_max = 1.0\nmass = 1.0\ncom = [0.0, 0.0, 0.0]\ninertia = { xx = 1.0, xy = 0.0, xz = 0.0, yy = 1.0, yz = 0.0, zz = 1.0 }",
    "[flange]\norigin = { xyz = [0.0, 0.0, 0.107] }",
    "tcp_offset = -100.0",
    "gravity = [0.0, 0.0, 1e3]",
    "name = \"\"",
    "urdf = \"panda.urdf\"",
];

/// A URDF overlay for the Panda's URDF (joint names `panda_joint1..7`), every key given.
const OVERLAY_SEED: &str = r#"urdf = "panda.urdf"
name = "Panda from its URDF"
tip_link = "flange"
tcp_offset = 0.1034
gravity = [0.0, 0.0, -9.81]
ready = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.7853981633974483]

[payload]
mass = 0.76
com = [-0.0067919, 0.0067919, 0.0311211]
inertia = { xx = 0.0017747, xy = 0.0007514, xz = -0.0000058, yy = 0.0017747, yz = 0.0000058, zz = 0.0017029 }

[[joint]]
name = "panda_joint1"
qdd_max = 15.0
dtau_max = 1000.0
friction = { phi1 = 0.54615, phi2 = 5.1181, phi3 = 0.039533 }

[[joint]]
name = "panda_joint4"
q_min = -3.0
q_max = -0.1
qd_max = 2.0
tau_max = 80.0
"#;

const OVERLAY_FRAGMENTS: &[&str] = &[
    "tcp_frame = \"flange\"",
    "tip_link = \"panda_joint7_link\"",
    "tip_link = \"base\"",
    "tip_link = \"nowhere\"",
    "[[joint]]\nname = \"nowhere\"",
    "[[joint]]\nname = \"panda_joint2\"\nq_min = 2.0\nq_max = -2.0",
    "[[joint]]\nname = \"panda_joint7\"\nqd_max = nan",
    "ready = [0.0, 0.0, 0.0]",
];

/// The paper's circle as the docs write it (docs/planning.md), the xArm 7 example, a line, a list of poses
/// with every orientation form, and the paper's circle as serialised.
fn path_seeds() -> Vec<String> {
    let paper = r#"[path]                       # the default: the paper's circle (paper::circle())
type = "circle"
center = [0.384, 0.0, 0.413] # m
radius = 0.2
u = [1.0, 0.0, 0.0]          # the circle starts at center + radius·u and turns toward v
v = [0.0, 1.0, 0.0]
orientation = [{ axis = "x", deg = 180 }, { axis = "x", deg = 45 }]   # R_d, constant
"#;
    let xarm = include_str!("../../examples/xarm7/path.toml");
    let line = include_str!("data/line.toml");
    // The four poses of the path tests, and a fifth with a rotation matrix.
    let poses = format!(
        "{}[[path.pose]]\nposition = [0.4, 0.05, 0.4]\n\
         orientation = {{ matrix = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]] }}\n",
        include_str!("data/poses.toml")
    );
    #[derive(serde::Serialize)]
    struct File {
        path: PathDescription,
    }
    let serialised = toml::to_string(&File {
        path: paper::circle(),
    })
    .unwrap();
    vec![
        paper.to_owned(),
        xarm.to_owned(),
        line.to_owned(),
        poses,
        serialised,
    ]
}

const PATH_FRAGMENTS: &[&str] = &[
    "type = \"circle\"",
    "type = \"line\"",
    "type = \"poses\"",
    "type = \"spiral\"",
    "radius = 0.0",
    "radius = 1e308",
    "center = [1e308, -1e308, 1e308]",
    "u = [0.0, 0.0, 0.0]",
    "v = [1.0, 0.0, 0.0]",
    "u = [1e-300, 0.0, 0.0]",
    "v = [0.0, 1e308, 0.0]",
    "from = [1e308, 0.0, 0.0]",
    "to = [-1e308, 0.0, 0.0]",
    "orientation = []",
    "orientation = [{ axis = \"w\", deg = 1 }]",
    "orientation = [{ axis = \"x\", deg = 1, rad = 1 }]",
    "orientation = [{ axis = \"x\" }]",
    "orientation = [{ axis = \"x\", deg = 1e308 }]",
    "orientation = { quat = [1.0, 0.0, 0.0, 0.0] }",
    "orientation = { quat = [0.0, 0.0, 0.0, 0.0] }",
    "orientation = { quat = [1e308, 1e308, 0.0, 0.0] }",
    "orientation = { matrix = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] }",
    "orientation = { matrix = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] }",
    "orientation = { matrix = [[nan, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] }",
    "orientation_to = { quat = [0.0, 0.0, 0.0, 1.0] }",
    "[[path.pose]]\nposition = [0.4, 0.0, 0.4]\norientation = [{ axis = \"x\", deg = 180 }]",
    "[[path.pose]]\nposition = [1e308, 0.0, 0.4]\norientation = []",
    "[[path.pose]]\nposition = [0.45, 0.1, 0.42]\norientation = [{ axis = \"x\", deg = 540 }]",
    "pose = []",
    "[path]",
];

/// A setup file with every table the controller FMU takes (`[model]` with a load, `[path]`, `[plan]` with
/// `[plan.ik]`, `[controller]`), and the defaults as serialised.
fn setup_seeds() -> Vec<String> {
    let full = paper_setup(
        "What to run: the paper's setting, every table given.",
        r#"u = [1.0, 0.0, 0.0]
v = [0.0, 1.0, 0.0]

[plan]
grid_intervals = 1000
scheme = "Collocation"
seed = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.7853981633974483]
velocity_limits = false
acceleration_limits = "model"
sdot_start = 0.0
sdot_end = 0.0
torque_margin = 0.0

[plan.ik]
samples = 201
max_iterations = 200
tol_position = 1e-6
tol_orientation = 1e-6
lambda = 0.1
lambda_min = 1e-9
max_jump = 0.2
redundancy = { type = "posture", q = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.78], gain = 0.5 }
"#,
        r#"infeasible_policy = "prefer_lower"
feedforward = "secant"
velocity_bounds = true
velocity_margin = 0.03
"#,
    );
    #[derive(serde::Serialize)]
    struct Doc {
        model: tspvc_controller::setup::ModelSection,
        path: PathDescription,
        plan: tspvc_controller::plan::PlanConfig,
        controller: ControllerConfig,
    }
    let d: Setup = Setup::default();
    let serialised = toml::to_string(&Doc {
        model: d.model.clone(),
        path: d.path(),
        plan: d.plan.clone(),
        controller: d.controller.clone(),
    })
    .unwrap();
    vec![full, serialised, CONTROLLER_ONLY.to_owned()]
}

/// This reader's fragments beside the common ones.
const OWN_SETUP_FRAGMENTS: &[&str] = &[
    "[run]\ntime_factor = 5.0",
    "[model.payload]\nmass = 1e308",
    "file = \"arm.toml\"",
    "file = \"/\"",
    "length_scale = 1e-308",
    "mass_scale = 0.0",
    "tip_link = \"panda_link8\"",
    "tcp_frame = \"x\"",
    "controller = 0",
    "controller = -1",
    "controller = 256",
    "dt = 1.0",
    "gamma_min = 0.0",
    "lookahead_ticks = 18446744073709551615",
    "lookahead_ticks = -1",
    "grid_intervals = 0",
    "samples = 0",
    "acceleration_limits = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]",
    "acceleration_limits = \"none\"",
    "redundancy = { type = \"minimal_motion\" }",
    "redundancy = { type = \"other\" }",
    "scheme = \"interpolation\"",
    "path = { type = \"line\", from = [0.4, 0.0, 0.4], to = [0.5, 0.0, 0.4] }",
    "model = 1",
];

/// A controller configuration with every key given (the defaults, k_γ, K_q, D_q and the observer's settings
/// set), and a short one.
fn config_seeds() -> Vec<String> {
    let mut c = ControllerConfig {
        k_gamma: Some(12.0),
        k_q: Some(10.0),
        d_q: Some(5.0),
        observer_gain: Some(200.0),
        identify_load: Some(true),
        ..ControllerConfig::default()
    };
    let full = toml::to_string(&c).unwrap();
    c.controller = tspvc_controller::config::Nullspace::Damping;
    c.pvc_mode = tspvc_controller::config::PvcMode::Paper;
    c.identify_load = None;
    c.observer_gain = None;
    let other = toml::to_string(&c).unwrap();
    vec![
        full,
        other,
        "controller = 2\nk_gamma = 750.0\npvc = false\n".to_owned(),
    ]
}

const CONFIG_FRAGMENTS: &[&str] = &[
    "controller = 4",
    "controller = 0",
    "controller = 3.0",
    "pvc_mode = \"paper\"",
    "pvc_mode = \"Robust\"",
    "infeasible_policy = \"least_violation\"",
    "infeasible_policy = \"\"",
    "feedforward = \"pointwise\"",
    "dt = 0.1",
    "dt = 5e-324",
    "gamma_min = 1.0",
    "end_speed_fraction = 1.0",
    "velocity_margin = 0.5",
    "lookahead_ticks = 1000",
    "lookahead_ticks = 1001",
    "identify_load = false",
    "observer_gain = 0.0",
    "k_gamma = -0.0",
];

// --- The targets ------------------------------------------------------------------------------------------

#[test]
fn the_model_file_parser_survives_any_input() {
    fuzz(
        "model",
        &model_seeds(),
        MODEL_FRAGMENTS,
        CASES,
        11,
        &|text| model_outcome(Model::from_toml_str(text, "fuzz.toml")),
    );
}

#[test]
fn the_payload_and_urdf_overlay_parsers_survive_any_input() {
    let seeds = [FRANKA_HAND_TOML.to_owned()];
    fuzz("payload", &seeds, MODEL_FRAGMENTS, CASES, 12, &|text| {
        match PayloadDescription::from_toml_str(text, "fuzz.toml") {
            Ok(p) => match p.check() {
                Ok(()) => Outcome::Accepted,
                Err(why) => Outcome::Broken(format!("accepted a load its check refuses: {why:?}")),
            },
            Err(e) => model_error(&e),
        }
    });
    // The overlay, and for one overlay in 64 that parses, applied to the Panda's URDF as `files::read_model`
    // does (the URDF's own parser is not the target: its text is fixed, and it costs a millisecond a case).
    let urdf_text = urdf::to_urdf(&Model::panda());
    let parsed = std::cell::Cell::new(0usize);
    fuzz(
        "urdf overlay",
        &[OVERLAY_SEED.to_owned()],
        OVERLAY_FRAGMENTS,
        CASES,
        13,
        &|text| {
            if !UrdfOverlay::is_overlay(text) {
                return match UrdfOverlay::from_toml_str(text, "fuzz.toml") {
                    Ok(o) => Outcome::Broken(format!(
                        "not an overlay ({:?}), but parsed as one: {o:?}",
                        toml::from_str::<toml::Table>(text).err()
                    )),
                    Err(e) => model_error(&e),
                };
            }
            let overlay = match UrdfOverlay::from_toml_str(text, "fuzz.toml") {
                Ok(o) => o,
                Err(e) => return model_error(&e),
            };
            parsed.set(parsed.get() + 1);
            if parsed.get() % 64 != 1 {
                return Outcome::Accepted;
            }
            match overlay.apply(&urdf_text, "panda.urdf", "fuzz.toml") {
                Ok(d) => model_outcome(Model::from_description(d, "fuzz.toml")),
                Err(e) => model_error(&e),
            }
        },
    );
}

#[test]
fn the_path_file_parser_survives_any_input() {
    fuzz("path", &path_seeds(), PATH_FRAGMENTS, CASES, 21, &|text| {
        match PathDescription::from_toml_str(text, "fuzz.toml") {
            Ok(d) => check_path(&d, "fuzz.toml"),
            Err(e) => path_error(&e),
        }
    });
}

#[test]
fn the_setup_file_parser_survives_any_input() {
    let panda = Model::panda();
    fuzz_setup::<NoTable, NoTable>(
        "setup",
        &setup_seeds(),
        OWN_SETUP_FRAGMENTS,
        31,
        &|s| check_setup(s, &panda),
        &setup_error,
    );
}

/// Keys and values of the override layer (a tool's flags, the FMU's parameters) on top of a setup file.
#[test]
fn the_setup_overrides_survive_any_key_and_value() {
    use rand::{RngExt, SeedableRng};
    use toml::Value;
    const KEYS: &[&str] = &[
        "controller.k_gamma",
        "controller.controller",
        "controller.dt",
        "controller.lookahead_ticks",
        "controller",
        "model.length_scale",
        "model.mass_scale",
        "model.tcp_offset",
        "model.payload",
        "model.payload.mass",
        "model.payload.com.1",
        "model.payload.inertia.xx",
        "model.file",
        "path",
        "path.center.2",
        "path.center.3",
        "path.center.18446744073709551616",
        "path.center.-1",
        "path.radius",
        "path.pose.0.position.1",
        "path.orientation.0.deg",
        "plan.seed.6",
        "plan.ik.samples",
        "plan.grid_intervals",
        "plant",
        "run.time_factor",
        "",
        ".",
        "a..b",
        "controller.",
        ".controller",
        "controller.k_gamma.x",
        "path.radius.0",
        "x.y.z",
    ];
    let values = || -> Vec<Value> {
        vec![
            Value::Float(f64::NAN),
            Value::Float(f64::INFINITY),
            Value::Float(-1e308),
            Value::Float(-0.0),
            Value::Float(0.5),
            Value::Float(1.0),
            Value::Integer(i64::MAX),
            Value::Integer(i64::MIN),
            Value::Integer(-1),
            Value::Integer(3),
            Value::Integer(0),
            Value::Boolean(true),
            Value::String(String::new()),
            Value::String("robust".into()),
            Value::Array(vec![]),
            Value::Array(vec![Value::Float(0.1); 3]),
            Value::Table(toml::Table::new()),
            Value::try_from(paper::circle()).unwrap(),
            Value::try_from(PayloadDescription::franka_hand()).unwrap(),
        ]
    };
    let vals = values();
    let seeds = setup_seeds();
    let files: Vec<SetupFile> = seeds
        .iter()
        .map(|s| SetupFile::parse::<NoTable, NoTable>(s, "seed.toml", None).unwrap())
        .collect();
    let panda = Model::panda();
    let mut rng = rand::rngs::StdRng::seed_from_u64(41);
    let start = std::time::Instant::now();
    let (mut ok, mut err) = (0usize, 0usize);
    for case in 0..CASES {
        // A file (or none) and one to four overrides, a key now and then with a segment added.
        let file = rng.random_range(0..=files.len());
        let sets: Vec<(String, usize)> = (0..rng.random_range(1..5))
            .map(|_| {
                let mut k = KEYS[rng.random_range(0..KEYS.len())].to_owned();
                if rng.random_range(0..8) == 0 {
                    k.push_str(&format!(".{}", rng.random_range(0..12)));
                }
                (k, rng.random_range(0..vals.len()))
            })
            .collect();
        let mut o = Overrides::new();
        for (k, v) in &sets {
            o.set(k, vals[*v].clone());
        }
        let r =
            text_fuzz::guarded(
                || match Setup::<NoTable, NoTable>::build(files.get(file), &o) {
                    Ok(s) => check_setup(&s, &panda),
                    Err(e) => setup_error(&e),
                },
            );
        match r {
            Ok(Outcome::Accepted) => ok += 1,
            Ok(Outcome::Rejected(m)) if m.trim().len() > 8 => err += 1,
            other => panic!(
                "case {case}: file {file}, overrides {:?}: {other:?}",
                sets.iter()
                    .map(|(k, v)| format!("{k} = {}", vals[*v]))
                    .collect::<Vec<_>>()
            ),
        }
    }
    println!(
        "setup overrides: {CASES} cases, {ok} accepted, {err} rejected, {:.2} s",
        start.elapsed().as_secs_f64()
    );
    assert!(ok > 0 && err > CASES / 10, "{ok} accepted, {err} rejected");
}

#[test]
fn the_controller_configuration_parser_survives_any_input() {
    fuzz(
        "controller config",
        &config_seeds(),
        CONFIG_FRAGMENTS,
        CASES,
        51,
        &|text| match ControllerConfig::from_toml_str(text) {
            Ok(c) => match c.validate() {
                Ok(()) => {
                    let derived = [c.k_gamma(), c.k_q(), c.d_q(), c.observer_gain()];
                    match finite_vec("derived gains", &derived) {
                        Ok(()) => Outcome::Accepted,
                        Err(why) => Outcome::Broken(format!("accepted a configuration with {why}")),
                    }
                }
                Err(e) => {
                    Outcome::Broken(format!("accepted a configuration validate refuses: {e}"))
                }
            },
            Err(e) => config_error(&e),
        },
    );
}

// --- Regressions: what the fuzzing found, each kept as a named case --------------------------------------

fn path_of(text: &str) -> Result<Box<dyn tspvc_controller::path::PosePath>, String> {
    PathDescription::from_toml_str(text, "regression.toml")
        .and_then(|d| d.build("regression.toml"))
        .map_err(|e| e.to_string())
}

/// A rotation of a huge finite angle (`deg = 1.7976931348623157e308`) was accepted with a NaN R_d: its
/// rotation vector's norm overflowed in exp(S(φ)). It is a rotation by a finite angle, so a rotation now.
#[test]
fn regression_a_huge_rotation_angle_is_a_rotation_not_nan() {
    let p = path_of(
        "[path]\ntype = \"circle\"\norientation = [{ axis = \"x\", deg = 1.7976931348623157e308 }, \
         { axis = \"y\", rad = -1e200 }]\n",
    )
    .unwrap();
    assert!(matches!(
        check_path(
            &PathDescription::from_toml_str(
                "[path]\ntype = \"circle\"\norientation = [{ axis = \"z\", deg = 1e308 }]\n",
                "r.toml"
            )
            .unwrap(),
            "r.toml"
        ),
        Outcome::Accepted
    ));
    let r = p.eval(0.5).r;
    assert!(r.iter().all(|x| x.is_finite()), "{r:?}");
    // For every ordinary angle the rotation is exp(S(axis · angle)) to the bit, as before the fix.
    use tspvc_controller::path::{exp_so3, ElementaryRotation, OrientationDescription};
    for (axis, v) in [
        ('x', Vector3::x()),
        ('y', Vector3::y()),
        ('z', Vector3::z()),
    ] {
        for a in [
            0.0,
            -0.0,
            1e-10,
            -1e-10,
            0.25,
            -std::f64::consts::FRAC_PI_4,
            std::f64::consts::PI,
            -std::f64::consts::PI,
            3.7,
            -12.5,
            1e10,
            -1e150,
        ] {
            let e = ElementaryRotation {
                axis: axis.to_string(),
                deg: None,
                rad: Some(a),
            };
            let got = OrientationDescription::Rotations(vec![e]).matrix().unwrap();
            let want = exp_so3(&(v * a));
            let bits = |m: &Matrix3<f64>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "{axis} {a}: {got:?} vs {want:?}");
        }
    }
}

/// A rotation matrix with a NaN entry was accepted (`abs().max()` passes over NaN) and R_d was NaN.
#[test]
fn regression_a_rotation_matrix_with_nan_is_refused() {
    let e = path_of(
        "[path]\ntype = \"circle\"\norientation = { matrix = [[nan, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] }\n",
    )
    .unwrap_err();
    assert!(
        e.contains("orientation") && e.contains("not a rotation"),
        "{e}"
    );
}

/// A circle of radius 1.7976931348623157e308 m, a centre at 1e308 m, a line from 1e308 to -1e308 were
/// accepted with an infinite or NaN p' and p''; circle axes of 1e308 normalised to zero (the norm
/// overflowed) and were accepted with a task frame that is no rotation.
#[test]
fn regression_path_lengths_that_overflow_are_refused() {
    for (text, field) in [
        (
            "[path]\ntype = \"circle\"\nradius = 1.7976931348623157e308\n",
            "radius",
        ),
        (
            "[path]\ntype = \"circle\"\ncenter = [1.7976931348623157e308, 0.0, 0.413]\n",
            "center",
        ),
        ("[path]\ntype = \"circle\"\nu = [1e308, 1e308, 0.0]\n", "u"),
        ("[path]\ntype = \"circle\"\nv = [0.0, -1e308, 0.0]\n", "v"),
        (
            "[path]\ntype = \"line\"\nfrom = [1e308, 0.0, 0.0]\nto = [-1e308, 0.0, 0.0]\n",
            "from",
        ),
        (
            "[path]\ntype = \"poses\"\n[[path.pose]]\nposition = [0.4, 0.0, 0.4]\norientation = []\n\
             [[path.pose]]\nposition = [1e308, 0.0, 0.4]\norientation = []\n",
            "pose[1].position",
        ),
    ] {
        let e = path_of(text).unwrap_err();
        assert!(e.contains(field) && e.contains("at most"), "{text}: {e}");
    }
    // The paper's circle and a circle of 1 km stay.
    path_of("[path]\ntype = \"circle\"\n").unwrap();
    path_of("[path]\ntype = \"circle\"\nradius = 1e3\n").unwrap();
}

/// `[model] mass_scale = 1e308` or `length_scale = 1.7976931348623157e308` built a controller model with
/// infinite masses and NaN torques (`Model::perturbed` checked only the scale); a TCP offset of 1e308 m was
/// taken as well. The scaled model now passes the model file's checks, or the error names the field.
#[test]
fn regression_a_scale_or_offset_that_overflows_the_model_is_refused() {
    let panda = Model::panda();
    for (text, field) in [
        ("[model]\nmass_scale = 1e308\n", "mass"),
        ("[model]\nmass_scale = 1.7976931348623157e308\n", "mass"),
        (
            "[model]\nlength_scale = 1.7976931348623157e308\n",
            "tcp_offset",
        ),
        (
            "[model]\nlength_scale = 1e5\ntcp_offset = 0.0\n",
            "flange.d",
        ),
        ("[model]\ntcp_offset = 1e308\n", "tcp_offset"),
    ] {
        let f = SetupFile::parse::<NoTable, NoTable>(text, "r.toml", None).unwrap();
        let s = Setup::<NoTable, NoTable>::build(Some(&f), &Overrides::new()).unwrap();
        let e = s.controller_model(&panda).unwrap_err().to_string();
        assert!(e.contains(field), "{text}: {e}");
    }
    let e = panda.perturbed(1e308, 1.0).unwrap_err().to_string();
    assert!(e.contains("<perturbation>"), "{e}");
    let e = panda.with_tcp_offset(1e308).unwrap_err().to_string();
    assert!(e.contains("tcp_offset") && e.contains("at most"), "{e}");
    let e = panda.with_tcp_offset(f64::NAN).unwrap_err().to_string();
    assert!(e.contains("tcp_offset: must be finite"), "{e}");
    // The paper's perturbation stays.
    check_model(&panda.perturbed(1.05, 1.1).unwrap()).unwrap();
    check_model(&panda.with_tcp_offset(0.2).unwrap()).unwrap();
}

/// An overlay with an integer beyond i64 (`ready = [9223372036854775808, …]`, which the float field takes)
/// was not seen as an overlay (`toml::Table` refuses such an integer), so `files::read_model` read it as a
/// TOML model file and refused it with "unknown field `urdf`". It is an overlay: its own errors now.
#[test]
fn regression_an_overlay_with_a_huge_integer_is_an_overlay() {
    let text = OVERLAY_SEED.replace("ready = [0.0, -0.3,", "ready = [9223372036854775808, -0.3,");
    assert!(UrdfOverlay::is_overlay(&text));
    let o = UrdfOverlay::from_toml_str(&text, "r.toml").unwrap();
    let urdf_text = urdf::to_urdf(&Model::panda());
    let e = o
        .apply(&urdf_text, "panda.urdf", "r.toml")
        .and_then(|d| Model::from_description(d, "r.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ready[0]"), "{e}");
    assert!(!UrdfOverlay::is_overlay(
        "name = \"x\"\nmass = 9223372036854775808\n"
    ));
    assert!(!UrdfOverlay::is_overlay("urdf = "));
}

/// An override under the empty key is refused with a message that says so (the key itself prints empty:
/// `setting : empty key segment`).
#[test]
fn regression_an_empty_override_key_is_named() {
    let mut o = Overrides::new();
    o.set("", 1.0);
    let e = Setup::<NoTable, NoTable>::build(None, &o)
        .unwrap_err()
        .to_string();
    assert!(e.contains("empty key"), "{e}");
}

/// `[plan] grid_intervals = 9223372036854775807` and `[plan.ik] samples = 9223372036854775807` pass the
/// setup's checks (the plan's are `Plan::new`'s) and made planning panic with "capacity overflow" (a
/// number such as 1e10 would have tried to allocate 80 GB). Both are refused now, before any IK, naming the
/// key.
#[test]
fn regression_a_huge_plan_size_is_refused_not_a_panic() {
    use tspvc_controller::ik::{IkConfig, MAX_IK_SAMPLES};
    use tspvc_controller::plan::{Plan, PlanConfig, MAX_GRID_INTERVALS};
    let panda = Model::panda();
    for (text, key) in [
        (
            "[plan]\ngrid_intervals = 9223372036854775807\n",
            "grid_intervals",
        ),
        (
            "[plan]\ngrid_intervals = 2305843009213693952\n",
            "grid_intervals",
        ),
        ("[plan.ik]\nsamples = 9223372036854775807\n", "samples"),
        ("[plan.ik]\nsamples = 10000000000\n", "samples"),
        // Not a panic but a planner that never ends on an unreachable path.
        (
            "[plan.ik]\nmax_iterations = 10000000000\n",
            "max_iterations",
        ),
    ] {
        let f = SetupFile::parse::<NoTable, NoTable>(text, "r.toml", None).unwrap();
        let s = Setup::<NoTable, NoTable>::build(Some(&f), &Overrides::new()).unwrap();
        let r = text_fuzz::guarded(|| s.plan(&panda).map(|_| ()).map_err(|e| e.to_string()));
        let e = r
            .unwrap_or_else(|p| panic!("{text}: panicked: {p}"))
            .unwrap_err();
        assert!(e.contains(key) && e.contains("at most"), "{text}: {e}");
    }
    let m = paper::controller_model(&panda).unwrap();
    let cfg = PlanConfig {
        grid_intervals: MAX_GRID_INTERVALS + 1,
        ..PlanConfig::default()
    };
    assert!(Plan::new(m.clone(), paper::circle(), cfg).is_err());
    let cfg = PlanConfig {
        ik: IkConfig {
            samples: MAX_IK_SAMPLES + 1,
            ..IkConfig::default()
        },
        ..PlanConfig::default()
    };
    assert!(Plan::new(m, paper::circle(), cfg).is_err());
}

/// The FMU's config fuzz target found a circle of radius 1e-320 (subnormal, so positive): it planned, with
/// T_nom = inf. A circle below the shortest path length is refused as a path now, naming the radius, and a
/// profile without a finite time is a named error of the planner.
#[test]
fn regression_a_circle_that_does_not_move_is_refused() {
    use tspvc_controller::path::MIN_LENGTH;
    use tspvc_controller::plan::Plan;
    for radius in [1e-320, 0.5 * MIN_LENGTH] {
        let text = format!(
            "[path]\ntype = \"circle\"\ncenter = [0.384, 0.0, 0.413]\nradius = {radius:e}\n\
             orientation = [{{ axis = \"x\", deg = 180 }}]\n"
        );
        let e = path_of(&text).unwrap_err();
        assert!(
            e.contains("radius") && e.contains("must be at least"),
            "{e}"
        );
    }
    let text = format!(
        "[path]\ntype = \"circle\"\ncenter = [0.384, 0.0, 0.413]\nradius = {MIN_LENGTH:e}\n\
         orientation = [{{ axis = \"x\", deg = 180 }}]\n"
    );
    assert!(path_of(&text).is_ok());
    // At the shortest radius the circle plans, in a finite time of a fraction of a millisecond.
    let d = PathDescription::from_toml_str(&text, "tiny.toml").unwrap();
    let cfg = tspvc_controller::plan::PlanConfig {
        grid_intervals: 100,
        ..Default::default()
    };
    let t_nom = Plan::new(Model::panda(), d, cfg).unwrap().t_nom();
    assert!(t_nom.is_finite() && t_nom > 0.0 && t_nom < 1e-3, "{t_nom}");
}
