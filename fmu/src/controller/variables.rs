//! The controller FMU's variables: the keys, the table (the single source of `modelDescription.xml`), and
//! which setup key each parameter is.

use crate::variables::*;
use tspvc_controller::config::{ControllerConfig, Nullspace, PvcMode};
use tspvc_controller::model::{Model, PayloadDescription, NJ};
use tspvc_controller::paper;
use tspvc_controller::path::PathDescription;
use tspvc_controller::setup::ModelSection;

/// The variables of the controller FMU (the key of each table entry).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Key {
    // Parameters.
    Controller,
    Pvc,
    Alpha,
    KGamma,
    KQ,
    DQ,
    KP,
    DP,
    KO,
    DO,
    Dt,
    ModelLengthScale,
    ModelMassScale,
    TcpOffset,
    /// The end-effector load of the controller's model: mass, centre of mass (flange frame), inertia
    /// entries xx, xy, xz, yy, yz, zz about it.
    PayloadMass,
    PayloadCom(usize),
    PayloadInertia(usize),
    MeasuredPose,
    LookaheadTicks,
    /// The PVC law, "robust" or "paper" (String).
    PvcMode,
    ObserverGain,
    IdentifyLoad,
    TorqueRateBounds,
    VelocityBounds,
    CircleCenter(usize),
    CircleRadius,
    Config,
    // Calculated parameters.
    TNom,
    QStart(usize),
    /// Inputs: index into the measurement vector (q, dq, p_e, quat_e, v_e, w_e; offsets [`IN_Q`] ...).
    In(usize),
    // Outputs.
    Tau(usize),
    S,
    SDot,
    SDdot,
    Gamma,
    SDdotMin,
    SDdotMax,
    SDdotCap,
    Feasible,
    Saturated,
    Phase,
    Pd(usize),
    QuatD(usize),
    TorqueExcess,
    TEnd,
}

/// Offsets of the inputs in the measurement vector of 27 values, each after the one before it: q and dq
/// (`NJ` each), p_e (3), quat_e (4), v_e (3), w_e (3).
pub const IN_Q: usize = 0;
pub const IN_DQ: usize = IN_Q + NJ;
pub const IN_PE: usize = IN_DQ + NJ;
pub const IN_QUAT: usize = IN_PE + 3;
pub const IN_VE: usize = IN_QUAT + 4;
pub const IN_WE: usize = IN_VE + 3;
pub const IN_LEN: usize = IN_WE + 3;

/// One input vector of the measurement: its variables `name[1]` .. `name[n]` at `offset` of the
/// measurement vector, with their attributes, start values (the measurement before the first set; `n` of
/// them) and description.
pub struct Input {
    pub name: &'static str,
    pub offset: usize,
    pub start: &'static [f64],
    pub attrs: Attrs,
    pub desc: &'static str,
}

const fn input(
    name: &'static str,
    offset: usize,
    start: &'static [f64],
    attrs: Attrs,
    desc: &'static str,
) -> Input {
    Input {
        name,
        offset,
        start,
        attrs,
        desc,
    }
}

/// The inputs in the measurement vector's order: the robot at rest, the TCP orientation the identity.
#[rustfmt::skip]
pub const INPUTS: [Input; 6] = [
    input("q", IN_Q, &[0.0; NJ], INPUT.unit("rad"), "Measured joint position"),
    input("dq", IN_DQ, &[0.0; NJ], INPUT.unit("rad/s"), "Measured joint velocity"),
    input("p_e", IN_PE, &[0.0; 3], INPUT.unit("m"), "Measured TCP position, base frame"),
    input("quat_e", IN_QUAT, &[1.0, 0.0, 0.0, 0.0], INPUT, "Measured TCP orientation, unit quaternion w, x, y, z"),
    input("v_e", IN_VE, &[0.0; 3], INPUT.unit("m/s"), "Measured TCP linear velocity, base frame"),
    input("w_e", IN_WE, &[0.0; 3], INPUT.unit("rad/s"), "Measured TCP angular velocity, base frame"),
];

/// The setup key of each parameter that is one: `fmi2Set*` of the parameter is `Overrides::set(key, value)`
/// and a get shows the value in force there. The one place a parameter meets the setup: a new parameter
/// is a [`Key`], an entry of [`table`] and a line here.
pub fn setup_key(key: Key) -> Option<&'static str> {
    const CENTER: [&str; 3] = ["path.center.0", "path.center.1", "path.center.2"];
    Some(match key {
        Key::Controller => "controller.controller",
        Key::Pvc => "controller.pvc",
        Key::Alpha => "controller.alpha",
        Key::KGamma => "controller.k_gamma",
        Key::KQ => "controller.k_q",
        Key::DQ => "controller.d_q",
        Key::KP => "controller.k_p",
        Key::DP => "controller.d_p",
        Key::KO => "controller.k_o",
        Key::DO => "controller.d_o",
        Key::Dt => "controller.dt",
        Key::MeasuredPose => "controller.measured_pose",
        Key::LookaheadTicks => "controller.lookahead_ticks",
        Key::PvcMode => "controller.pvc_mode",
        Key::ObserverGain => "controller.observer_gain",
        Key::IdentifyLoad => "controller.identify_load",
        Key::TorqueRateBounds => "controller.torque_rate_bounds",
        Key::VelocityBounds => "controller.velocity_bounds",
        Key::ModelLengthScale => "model.length_scale",
        Key::ModelMassScale => "model.mass_scale",
        Key::TcpOffset => "model.tcp_offset",
        Key::PayloadMass => "model.payload.mass",
        Key::PayloadCom(i) => PAYLOAD_COM.get(i)?,
        Key::PayloadInertia(i) => PAYLOAD_INERTIA.get(i)?,
        Key::CircleCenter(i) => CENTER.get(i)?,
        Key::CircleRadius => "path.radius",
        _ => return None,
    })
}

/// The setup keys of `payload_com[1..3]` and `payload_inertia[1..6]`.
pub const PAYLOAD_COM: [&str; 3] = [
    "model.payload.com.0",
    "model.payload.com.1",
    "model.payload.com.2",
];
pub const PAYLOAD_INERTIA: [&str; 6] = [
    "model.payload.inertia.xx",
    "model.payload.inertia.xy",
    "model.payload.inertia.xz",
    "model.payload.inertia.yy",
    "model.payload.inertia.yz",
    "model.payload.inertia.zz",
];

/// Whether a key is one of the payload parameters.
pub fn is_payload(key: Key) -> bool {
    matches!(
        key,
        Key::PayloadMass | Key::PayloadCom(_) | Key::PayloadInertia(_)
    )
}

/// The circle parameters: they override the path's centre and radius, so the path must be a circle.
pub const CIRCLE: [Key; 4] = [
    Key::CircleCenter(0),
    Key::CircleCenter(1),
    Key::CircleCenter(2),
    Key::CircleRadius,
];

/// The centre and radius of the paper's circle: the start values of `circle_center` and `circle_radius`,
/// and what they show while the path in force is not a circle.
pub fn paper_circle() -> ([f64; 3], f64) {
    match paper::circle() {
        PathDescription::Circle { center, radius, .. } => (center, radius),
        // Not reached: the paper's path is a circle.
        _ => ([0.0; 3], 0.0),
    }
}

/// "C1 3000, C2 750, C3 12": a default of each controller, for a description.
fn per_controller(value: impl Fn(Nullspace) -> f64) -> String {
    Nullspace::ALL
        .map(|c| format!("C{} {}", c.number(), value(c)))
        .join(", ")
}

/// The table. The start values of the parameters are the setup's defaults (the paper's setting of
/// `tspvc_controller::paper`) and the bundled Panda's TCP offset; the inputs start at rest.
pub fn table() -> Vec<Variable<Key>> {
    let d = ControllerConfig::default();
    let m = ModelSection::default();
    let (center, radius) = paper_circle();
    let panda = Model::panda();
    let tcp = panda.description.tcp_offset;
    let load = panda.payload().copied().unwrap_or(PayloadDescription::NONE);
    let fixed_real = PARAMETER;
    let mut t = Table::new();
    t.integer(
        "controller",
        Key::Controller,
        PARAMETER,
        Some(d.controller.number() as i32),
        "Nullspace design: 1 equilibrium (eq. 24), 2 damping (25), 3 joint path (26)",
    )
    .boolean(
        "pvc",
        Key::Pvc,
        PARAMETER,
        Some(d.pvc),
        "Path-velocity control on (eqs. 21-23) or off",
    )
    .real(
        "alpha",
        Key::Alpha,
        fixed_real,
        Some(d.alpha),
        "Phase-plane feedback gain alpha of eq. (22)",
    )
    .real(
        "k_gamma",
        Key::KGamma,
        fixed_real,
        Some(d.k_gamma()),
        &format!(
            "Adaptation gain k_gamma of eq. (23); default: the paper's value of the chosen controller \
             ({})",
            per_controller(|c| paper::k_gamma(c, false))
        ),
    )
    .real(
        "K_q",
        Key::KQ,
        fixed_real.unit("1/s2"),
        Some(d.k_q()),
        &format!(
            "Nullspace stiffness; default per controller ({})",
            per_controller(|c| paper::nullspace_gains(c).0)
        ),
    )
    .real(
        "D_q",
        Key::DQ,
        fixed_real.unit("1/s"),
        Some(d.d_q()),
        &format!(
            "Nullspace damping; default per controller ({})",
            per_controller(|c| paper::nullspace_gains(c).1)
        ),
    )
    .real(
        "K_p",
        Key::KP,
        fixed_real.unit("1/s2"),
        Some(d.k_p),
        "Position stiffness (64 pi^2)",
    )
    .real(
        "D_p",
        Key::DP,
        fixed_real.unit("1/s"),
        Some(d.d_p),
        "Position damping (16 pi)",
    )
    .real(
        "K_o",
        Key::KO,
        fixed_real.unit("1/s2"),
        Some(d.k_o),
        "Orientation stiffness (36 pi^2)",
    )
    .real(
        "D_o",
        Key::DO,
        fixed_real.unit("1/s"),
        Some(d.d_o),
        "Orientation damping (12 pi)",
    )
    .real(
        "dt",
        Key::Dt,
        fixed_real.unit("s"),
        Some(d.dt),
        "Control interval; the communication step size must equal it",
    )
    .real(
        "model_length_scale",
        Key::ModelLengthScale,
        fixed_real,
        Some(m.length_scale),
        "Lengths of the controller's model x this (the paper's model error)",
    )
    .real(
        "model_mass_scale",
        Key::ModelMassScale,
        fixed_real,
        Some(m.mass_scale),
        "Masses and inertias of the controller's model x this",
    )
    .real(
        "tcp_offset",
        Key::TcpOffset,
        fixed_real.unit("m"),
        Some(tcp),
        "TCP offset along the flange z-axis before length scaling (default: the model file's)",
    )
    .real(
        "payload_mass",
        Key::PayloadMass,
        fixed_real.unit("kg"),
        Some(load.mass),
        "End-effector load of the controller's model: mass (default: the model file's load; a set \
         payload parameter replaces that part of the load in force)",
    )
    .reals(
        "payload_com",
        3,
        Key::PayloadCom,
        fixed_real.unit("m"),
        Some(&load.com),
        "End-effector load: centre of mass in the flange frame",
    )
    .reals(
        "payload_inertia",
        6,
        Key::PayloadInertia,
        fixed_real.unit("kg.m2"),
        Some(&load.inertia.to_array()),
        "End-effector load: inertia tensor entries xx, xy, xz, yy, yz, zz about its centre of mass, \
         flange axes",
    )
    .boolean(
        "measured_pose",
        Key::MeasuredPose,
        PARAMETER,
        Some(d.measured_pose),
        "Use the measured TCP pose and twist inputs; false: compute them from q, dq with the \
         controller's model",
    )
    .integer(
        "lookahead_ticks",
        Key::LookaheadTicks,
        PARAMETER,
        Some(d.lookahead_ticks as i32),
        "PVC look-ahead (not in the paper): ticks over which the torque map is predicted and the path \
         acceleration capped to stay in the predicted controllable set; 0: the paper's PVC",
    )
    .string(
        "pvc_mode",
        Key::PvcMode,
        PARAMETER,
        Some(match d.pvc_mode {
            PvcMode::Robust => "robust",
            PvcMode::Paper => "paper",
        }),
        "The PVC law: \"robust\" (speed ceiling, gamma adapted only where the torque bounds limit the \
         path acceleration, disturbance observer; docs/controller.md) or \"paper\" (eqs. 21-23 as printed)",
    )
    .real(
        "observer_gain",
        Key::ObserverGain,
        fixed_real.unit("1/s"),
        Some(d.observer_gain()),
        "Gain of the disturbance observer that estimates the joint torque the model does not explain; 0: \
         off; default 200 in the robust mode, 0 in the paper's",
    )
    .boolean(
        "identify_load",
        Key::IdentifyLoad,
        PARAMETER,
        Some(d.identify_load()),
        "Fit the end-effector load (and a common link-mass error) to the observer's residual at the end of \
         the settle phase and replan the profile on it (that doStep takes a few ms longer); default: on \
         whenever the observer is",
    )
    .boolean(
        "torque_rate_bounds",
        Key::TorqueRateBounds,
        PARAMETER,
        Some(d.torque_rate_bounds),
        "PVC keeps every torque within dtau_max*dt of the last output and clips the output to that band \
         (ours; the model needs dtau_max; docs/controller.md, \"The robot's limits\")",
    )
    .boolean(
        "velocity_bounds",
        Key::VelocityBounds,
        PARAMETER,
        Some(d.velocity_bounds),
        "PVC keeps the joint velocities the model predicts after the step inside (1 - velocity_margin) of \
         their limits and brakes the path for them in time (ours)",
    )
    .reals(
        "circle_center",
        3,
        Key::CircleCenter,
        fixed_real.unit("m"),
        Some(&center),
        "Centre of the circle (base frame)",
    )
    .real(
        "circle_radius",
        Key::CircleRadius,
        fixed_real.unit("m"),
        Some(radius),
        "Radius of the circle",
    )
    .string(
        "config",
        Key::Config,
        PARAMETER,
        Some(""),
        "Setup file, as `tspvc run --config` takes it (absolute, or relative to the FMU's \
         resources folder), with optional [model], [path], [plan] and [controller] tables; set \
         parameters override it",
    )
    .real(
        "T_nom",
        Key::TNom,
        CALCULATED.unit("s"),
        None,
        "Nominal traversal time of the planned path",
    )
    .reals(
        "q_start",
        NJ,
        Key::QStart,
        CALCULATED.unit("rad"),
        None,
        "Planned start configuration, for initialising a plant",
    )
    ;
    for inp in &INPUTS {
        t.reals(
            inp.name,
            inp.start.len(),
            |i| Key::In(inp.offset + i),
            inp.attrs,
            Some(inp.start),
            inp.desc,
        );
    }
    t.reals(
        "tau",
        NJ,
        Key::Tau,
        OUTPUT_DISCRETE.unit("N.m"),
        None,
        "Commanded joint torque, held over the step; always inside the model's limits",
    )
    .real(
        "s",
        Key::S,
        OUTPUT_DISCRETE,
        None,
        "Path parameter s at the step start",
    )
    .real(
        "s_dot",
        Key::SDot,
        OUTPUT_DISCRETE.unit("1/s"),
        None,
        "Path speed",
    )
    .real(
        "s_ddot",
        Key::SDdot,
        OUTPUT_DISCRETE.unit("1/s2"),
        None,
        "Path acceleration chosen by PVC",
    )
    .real(
        "gamma",
        Key::Gamma,
        OUTPUT_DISCRETE,
        None,
        "Speed scaling gamma of eq. (23)",
    )
    .real(
        "s_ddot_min",
        Key::SDdotMin,
        OUTPUT_DISCRETE.unit("1/s2"),
        None,
        "Lower path-acceleration bound of the torque limits (-1e300: none)",
    )
    .real(
        "s_ddot_max",
        Key::SDdotMax,
        OUTPUT_DISCRETE.unit("1/s2"),
        None,
        "Upper path-acceleration bound of the torque limits (1e300: none)",
    )
    .real(
        "s_ddot_cap",
        Key::SDdotCap,
        OUTPUT_DISCRETE.unit("1/s2"),
        None,
        "Cap on the path acceleration from the look-ahead (1e300: none)",
    )
    .boolean(
        "feasible",
        Key::Feasible,
        OUTPUT_DISCRETE,
        None,
        "s_ddot_min <= s_ddot_max",
    )
    .boolean(
        "saturated",
        Key::Saturated,
        OUTPUT_DISCRETE,
        None,
        "The law's torque left a limit: tau is saturated (torque_excess says by how much)",
    )
    .integer(
        "phase",
        Key::Phase,
        OUTPUT_DISCRETE,
        None,
        "0 settling at the path start, 1 on the path, 2 done",
    )
    .reals(
        "p_d",
        3,
        Key::Pd,
        OUTPUT_DISCRETE.unit("m"),
        None,
        "Desired TCP position (the reference of this tick), base frame",
    )
    .reals(
        "quat_d",
        4,
        Key::QuatD,
        OUTPUT_DISCRETE,
        None,
        "Desired TCP orientation R_d(s), unit quaternion w, x, y, z",
    )
    .real(
        "torque_excess",
        Key::TorqueExcess,
        OUTPUT_DISCRETE.unit("N.m"),
        None,
        "Largest amount by which the law's torque left its limit before saturation (0 inside)",
    )
    .real(
        "t_end",
        Key::TEnd,
        OUTPUT_DISCRETE.unit("s"),
        None,
        "Traversal time from the path clock's start to s = 1 (0 until then)",
    );
    t.build()
}
