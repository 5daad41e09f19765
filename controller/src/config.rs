//! Controller configuration (TOML via serde). Defaults are the paper's values (§VI, Tables I and II).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The three nullspace designs of §VI.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub enum Nullspace {
    /// Controller 1, eq. (24): a fixed equilibrium at the middle of the joint range.
    Equilibrium,
    /// Controller 2, eq. (25): nullspace damping only.
    Damping,
    /// Controller 3, eq. (26) corrected: tracking the IK joint path q̂_d(s) in the nullspace.
    JointPath,
}

impl Nullspace {
    pub const ALL: [Nullspace; 3] = [
        Nullspace::Equilibrium,
        Nullspace::Damping,
        Nullspace::JointPath,
    ];

    /// The paper's number of the controller, 1..3.
    pub fn number(self) -> u8 {
        match self {
            Nullspace::Equilibrium => 1,
            Nullspace::Damping => 2,
            Nullspace::JointPath => 3,
        }
    }

    /// Controller 1, 2 or 3 from its number (any integer type a caller has).
    pub fn from_number(v: i64) -> Result<Self, UnknownController> {
        match v {
            1 => Ok(Nullspace::Equilibrium),
            2 => Ok(Nullspace::Damping),
            3 => Ok(Nullspace::JointPath),
            other => Err(UnknownController(other)),
        }
    }
}

/// A controller number other than 1, 2 or 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown controller {0}: use 1, 2 or 3")]
pub struct UnknownController(pub i64);

impl TryFrom<u8> for Nullspace {
    type Error = UnknownController;
    fn try_from(v: u8) -> Result<Self, UnknownController> {
        Self::from_number(v as i64)
    }
}

impl From<Nullspace> for u8 {
    fn from(n: Nullspace) -> u8 {
        n.number()
    }
}

impl std::fmt::Display for Nullspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Controller {}", self.number())
    }
}

/// What PVC does when the path-acceleration bounds cross (s̈_min > s̈_max, docs/equations.md §4.5). Such ticks are counted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InfeasiblePolicy {
    /// s̈ = s̈_min: keeps the joints that set the lower bound inside their limits (docs/equations.md §4.5).
    #[default]
    PreferLower,
    /// s̈ = s̈_max, what min(max(u, lo), hi) gives.
    PreferUpper,
    /// s̈ minimising the largest violation relative to each joint's torque range.
    LeastViolation,
}

/// Which path-velocity law PVC runs (docs/controller.md, "Robust PVC").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PvcMode {
    /// The paper's law (21)–(23): s̈ saturated to the bounds of the tick, the lower bound winning when they
    /// cross (by `infeasible_policy`), γ adapting only while the robot lags the reference.
    Paper,
    /// Ours: the same law with a speed ceiling that takes precedence over the lower bound (ṡ never runs above
    /// (1 + ε)γṡ_r because a bound pushes it), γ adapted only on ticks where the bounds hold s̈ below the
    /// reference and recovering otherwise, and the disturbance observer on by default.
    #[default]
    Robust,
}

impl PvcMode {
    /// The setup spelling: "paper" or "robust".
    pub fn name(&self) -> &'static str {
        match self {
            PvcMode::Paper => "paper",
            PvcMode::Robust => "robust",
        }
    }
}

impl std::str::FromStr for PvcMode {
    type Err = String;
    fn from_str(s: &str) -> Result<PvcMode, String> {
        crate::options::parse_name(
            "PVC mode",
            s,
            &[("robust", PvcMode::Robust), ("paper", PvcMode::Paper)],
        )
    }
}

/// The path-acceleration feedforward of the s-integration (docs/equations.md §4.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Feedforward {
    /// The secant of ṡ_r² over the span the tick covers: keeps the zero-order-hold integration on the
    /// nominal profile when a tick spans several TOPP intervals.
    #[default]
    Secant,
    /// s̈_r(s) at the tick's s, as (22) is printed. The zero-order hold then lags the profile: T drifts below
    /// T_nom without PVC, and with PVC on an exact model the lag carries ṡ above ṡ_r into the zero-inertia
    /// point near s = 0.47 of the paper's circle, where the bounds force acceleration (see docs/study.md).
    Pointwise,
}

/// The disturbance observer's gain (1/s) of the robust mode: a filter time constant of 5 ms.
pub const DEFAULT_OBSERVER_GAIN: f64 = 200.0;

/// Every setting of the controller. Unset fields take the paper's values; k_γ, K_q and D_q default per
/// controller (Table I).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Nullspace design: 1, 2 or 3.
    pub controller: Nullspace,
    /// Path-velocity control on (eqs. (21)–(23)) or off (s̈ = s̈_r + α/2 (ṡ_r² − ṡ²), γ ≡ 1).
    pub pvc: bool,
    /// The PVC law: `robust` (ours, the default) or `paper`.
    pub pvc_mode: PvcMode,
    /// Robust PVC: the rate (1/s) at which γ returns towards 1 on ticks where the reference acceleration
    /// lies inside the torque bounds and neither the look-ahead nor the ceiling holds s̈ below it (the
    /// paper's γ never rises).
    pub gamma_recovery: f64,
    /// Robust PVC: how far (a fraction of γṡ_r) the lower bound may push ṡ above the reference.
    pub speed_tolerance: f64,
    /// Gain (1/s) of the disturbance observer that estimates the joint torque the model does not explain
    /// (an unmodelled tool, model error, friction) and compensates it; 0: off. When absent: 200 with PVC in
    /// the robust mode, else 0.
    pub observer_gain: Option<f64>,
    /// Identify the end-effector load from the observer's residual at the end of the settle phase and, where
    /// it differs from the model's, put it in the model and replan the profile on it before the path starts
    /// ([`crate::identify`]; the owner of the controller calls [`crate::controller::Controller::identify_load`]).
    /// When absent: on whenever the observer is.
    pub identify_load: Option<bool>,
    /// Phase-plane feedback gain α of (22), per unit of s.
    pub alpha: f64,
    /// Adaptation gain k_γ of (23); the controller's Table I value when absent.
    pub k_gamma: Option<f64>,
    /// Nullspace stiffness K_q; the controller's Table I value when absent.
    pub k_q: Option<f64>,
    /// Nullspace damping D_q; the controller's Table I value when absent.
    pub d_q: Option<f64>,
    /// Position stiffness K_p (scalar times I₃), 64π².
    pub k_p: f64,
    /// Position damping D_p, 16π.
    pub d_p: f64,
    /// Orientation stiffness K_o, 36π².
    pub k_o: f64,
    /// Orientation damping D_o, 12π.
    pub d_o: f64,
    /// Control interval Δt (s).
    pub dt: f64,
    pub infeasible_policy: InfeasiblePolicy,
    /// Lower clamp of γ, so that the path cannot stall.
    pub gamma_min: f64,
    /// Use the measured TCP pose and twist of the measurement (workspace sensing); false: compute them from
    /// q, q̇ with the controller's own model.
    pub measured_pose: bool,
    /// Start phase: the position reference moves from the TCP's first measured position to p_d(0) along a
    /// quintic blend of this duration (s), then holds; the path clock starts once the blend is over, ‖Δp‖
    /// and the angle error are below these tolerances and the TCP is at rest, or after `settle_max_time`.
    /// The tolerances are loose on purpose: under model error a PD law leaves a steady-state error.
    pub settle_ramp_time: f64,
    pub settle_tol_position: f64,
    pub settle_tol_angle: f64,
    pub settle_tol_speed: f64,
    pub settle_max_time: f64,
    /// End rule: within `end_window` of s = 1, ṡ is kept at least `end_speed_fraction` × γṡ_r(s) where the
    /// torque bounds allow it, and at least `creep_speed` in any case, so the path ends: a state that lags
    /// the reference would otherwise come to rest just short of s = 1, where ṡ_r → 0.
    pub end_window: f64,
    pub creep_speed: f64,
    pub end_speed_fraction: f64,
    /// A joint enters the s̈ bounds only if moving s̈ over ±max|s̈_r| shifts its torque by more than this
    /// fraction of its torque range; otherwise s̈ cannot reasonably help it (near a zero-inertia point of the
    /// path) and its bound, hundreds of times the profile's largest |s̈|, would make the bounds cross
    /// spuriously. Such a joint is reported, not used (docs/equations.md §4.2).
    pub bound_skip_ratio: f64,
    /// The s̈_r feedforward of the PVC law and of the law without PVC: `secant` or `pointwise`.
    pub feedforward: Feedforward,
    /// Damping of the Λ⁻¹ = ĴB̂⁻¹Ĵᵀ factorisation near singularities (added to the diagonal).
    pub singular_damping: f64,
    /// PVC look-ahead (ours, not in the paper): the number of ticks H over which the torque map is predicted
    /// and s̈ capped so that the next state stays in the predicted controllable set ([`crate::lookahead`]).
    /// 0: the paper's PVC, bounds of the current tick only.
    pub lookahead_ticks: usize,
    /// PVC with the robot's torque-rate limit (ours, docs/controller.md "The robot's limits"): s̈ is kept where
    /// every joint torque stays within `dtau_max`·Δt of the last commanded one (the model file's `dtau_max`),
    /// and the output is clipped to that band. Needs `dtau_max` for every joint.
    pub torque_rate_bounds: bool,
    /// PVC with the joint velocity limits (ours): s̈ is kept where the joint velocity predicted after the
    /// tick through the controller's model stays inside (1 − `velocity_margin`)·q̇_max, and the look-ahead's
    /// controllable set takes the same limit as a bound on ṡ² along the path, so the path speed is braked in
    /// time. Needs finite `qd_max`.
    pub velocity_bounds: bool,
    /// The fraction of each joint's velocity limit kept free by `velocity_bounds` (for the measurement
    /// noise and the model's error).
    pub velocity_margin: f64,
    /// Cut-off (Hz) of a first-order low-pass filter on the measured joint velocity before the tick uses it
    /// (0: off, the default). A noisy q̇ reaches the torque through the damping terms and, amplified, the
    /// disturbance observer; under the torque-rate bounds that noise would eat the rate band.
    pub velocity_filter_hz: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            controller: Nullspace::JointPath,
            pvc: true,
            pvc_mode: PvcMode::Robust,
            gamma_recovery: 2.0,
            speed_tolerance: 0.05,
            observer_gain: None,
            identify_load: None,
            alpha: 20.0,
            k_gamma: None,
            k_q: None,
            d_q: None,
            k_p: 64.0 * PI * PI,
            d_p: 16.0 * PI,
            k_o: 36.0 * PI * PI,
            d_o: 12.0 * PI,
            dt: 1e-3,
            infeasible_policy: InfeasiblePolicy::PreferLower,
            gamma_min: 0.05,
            measured_pose: true,
            settle_ramp_time: 0.5,
            settle_tol_position: 5e-3,
            settle_tol_angle: 0.05,
            settle_tol_speed: 1e-3,
            settle_max_time: 2.0,
            end_window: 0.01,
            creep_speed: 1e-2,
            end_speed_fraction: 0.5,
            bound_skip_ratio: DEFAULT_BOUND_SKIP_RATIO,
            feedforward: Feedforward::Secant,
            singular_damping: 0.0,
            lookahead_ticks: DEFAULT_LOOKAHEAD_TICKS,
            torque_rate_bounds: false,
            velocity_bounds: false,
            velocity_margin: 0.03,
            velocity_filter_hz: 0.0,
        }
    }
}

/// The default `bound_skip_ratio`.
pub const DEFAULT_BOUND_SKIP_RATIO: f64 = 1e-2;
/// The default `lookahead_ticks` (ours; 0 is the paper's PVC).
pub const DEFAULT_LOOKAHEAD_TICKS: usize = 8;

/// The longest PVC look-ahead a configuration may ask for (ticks).
pub const MAX_LOOKAHEAD_TICKS: usize = 1000;

/// A configuration error, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("controller configuration: {field}: {message}")]
pub struct ConfigError {
    pub field: String,
    pub message: String,
}

impl ControllerConfig {
    /// k_γ in force (the controller's default when unset, scenario without mass error).
    pub fn k_gamma(&self) -> f64 {
        self.k_gamma
            .unwrap_or_else(|| crate::paper::k_gamma(self.controller, false))
    }
    /// The disturbance observer's gain in force: the set value, else 200 1/s with PVC in the robust mode,
    /// and 0 (off) in the paper's mode or without PVC (the paper's controller).
    pub fn observer_gain(&self) -> f64 {
        self.observer_gain
            .unwrap_or(match (self.pvc, self.pvc_mode) {
                (true, PvcMode::Robust) => DEFAULT_OBSERVER_GAIN,
                _ => 0.0,
            })
    }
    /// The robot's limits of PVC, torque rate or joint velocity, are on.
    pub fn robot_limit_bounds(&self) -> bool {
        self.torque_rate_bounds || self.velocity_bounds
    }
    /// Checks that `model` gives what the robot-limit bounds in force need: `dtau_max` (torque rate) and a
    /// finite `qd_max` (velocity) for every joint.
    pub fn check_model(&self, limits: &crate::model::Limits) -> Result<(), ConfigError> {
        for i in 0..crate::model::NJ {
            let joint = i + 1;
            let d = limits.dtau_max[i];
            need_limit(self.torque_rate_bounds, "torque_rate_bounds", d, || {
                format!("the model gives no torque-rate limit for joint {joint} (dtau_max = {d}); add dtau_max to that [[joint]] of the model file")
            })?;
            let v = limits.qd_max[i];
            need_limit(self.velocity_bounds, "velocity_bounds", v, || {
                format!("the model gives no finite velocity limit for joint {joint} (qd_max = {v})")
            })?;
        }
        Ok(())
    }
    /// Load identification in force: the set value, else on whenever the observer is.
    pub fn identify_load(&self) -> bool {
        self.identify_load.unwrap_or(self.observer_gain() > 0.0)
    }
    pub fn k_q(&self) -> f64 {
        self.k_q
            .unwrap_or_else(|| crate::paper::nullspace_gains(self.controller).0)
    }
    pub fn d_q(&self) -> f64 {
        self.d_q
            .unwrap_or_else(|| crate::paper::nullspace_gains(self.controller).1)
    }

    /// Parses a TOML text; unknown keys and bad values are errors naming the key.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let c: ControllerConfig = toml::from_str(text).map_err(|e| ConfigError {
            field: "(file)".into(),
            message: e.to_string().trim_end().replace('\n', " | "),
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every value: finite, and non-negative (gains) or positive (Δt, tolerances) where it must be.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |field: &str, message: String| ConfigError {
            field: field.into(),
            message,
        };
        let nonneg = [
            ("alpha", Some(self.alpha)),
            ("gamma_recovery", Some(self.gamma_recovery)),
            ("speed_tolerance", Some(self.speed_tolerance)),
            ("observer_gain", self.observer_gain),
            ("k_gamma", self.k_gamma),
            ("k_q", self.k_q),
            ("d_q", self.d_q),
            ("k_p", Some(self.k_p)),
            ("d_p", Some(self.d_p)),
            ("k_o", Some(self.k_o)),
            ("d_o", Some(self.d_o)),
            ("settle_max_time", Some(self.settle_max_time)),
            ("settle_ramp_time", Some(self.settle_ramp_time)),
            ("end_window", Some(self.end_window)),
            ("creep_speed", Some(self.creep_speed)),
            ("singular_damping", Some(self.singular_damping)),
            ("bound_skip_ratio", Some(self.bound_skip_ratio)),
            ("velocity_filter_hz", Some(self.velocity_filter_hz)),
        ];
        for (name, v) in nonneg {
            if let Some(v) = v {
                if !v.is_finite() || v < 0.0 {
                    return Err(err(
                        name,
                        format!("must be a finite non-negative number, got {v}"),
                    ));
                }
            }
        }
        let positive = [
            ("dt", self.dt),
            ("settle_tol_position", self.settle_tol_position),
            ("settle_tol_angle", self.settle_tol_angle),
            ("settle_tol_speed", self.settle_tol_speed),
        ];
        for (name, v) in positive {
            if !v.is_finite() || v <= 0.0 {
                return Err(err(
                    name,
                    format!("must be a finite positive number, got {v}"),
                ));
            }
        }
        if !(self.gamma_min.is_finite() && self.gamma_min > 0.0 && self.gamma_min <= 1.0) {
            return Err(err(
                "gamma_min",
                format!("must be in (0, 1], got {}", self.gamma_min),
            ));
        }
        if !(self.end_speed_fraction.is_finite() && (0.0..=1.0).contains(&self.end_speed_fraction))
        {
            return Err(err(
                "end_speed_fraction",
                format!("must be in [0, 1], got {}", self.end_speed_fraction),
            ));
        }
        if !(self.velocity_margin.is_finite() && (0.0..0.5).contains(&self.velocity_margin)) {
            return Err(err(
                "velocity_margin",
                format!("must be in [0, 0.5), got {}", self.velocity_margin),
            ));
        }
        if self.lookahead_ticks > MAX_LOOKAHEAD_TICKS {
            return Err(err(
                "lookahead_ticks",
                format!(
                    "must be at most {MAX_LOOKAHEAD_TICKS}, got {}",
                    self.lookahead_ticks
                ),
            ));
        }
        if self.identify_load == Some(true) && self.observer_gain() <= 0.0 {
            return Err(err(
                "identify_load",
                "needs the disturbance observer (observer_gain > 0, the default with PVC in the robust mode)"
                    .into(),
            ));
        }
        if self.dt > 0.1 {
            return Err(err(
                "dt",
                format!("{} s is not a control interval (at most 0.1 s)", self.dt),
            ));
        }
        Ok(())
    }
}

/// [`ControllerConfig::check_model`]'s check of one joint's limit `v` for the bound `field`: while the bound
/// is on (`on`), a limit that is not finite and positive is the error `message()`.
fn need_limit(
    on: bool,
    field: &str,
    v: f64,
    message: impl FnOnce() -> String,
) -> Result<(), ConfigError> {
    if on && !(v.is_finite() && v > 0.0) {
        return Err(ConfigError {
            field: field.into(),
            message: message(),
        });
    }
    Ok(())
}
