//! Offline planning on the controller's (imperfect) model: the IK joint path q̂_d(s) of the desired pose
//! path, and its time-optimal torque-limited parameterization ṡ_r(s), s̈_r(s) by TOPP-RA.

use crate::ik::{IkConfig, IkError, JointPath};
use crate::lookahead::TorqueTable;
use crate::model::{Model, Vector7, NJ};
use crate::options::within;
use crate::path::{PathDescription, PathError, PosePath};
use crate::topp::{self, Profile, Scheme, ToppError, ToppProblem};
use serde::{Deserialize, Serialize};

/// The largest `grid_intervals` a plan takes (the grid and its tables are allocated up front: a larger
/// number is a typo, and one beyond the address space a panic).
pub const MAX_GRID_INTERVALS: usize = 1_000_000;

/// Settings of the planner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanConfig {
    pub ik: IkConfig,
    /// IK seed at s = 0; the model's ready pose when absent.
    pub seed: Option<[f64; NJ]>,
    /// Number of TOPP intervals N on the uniform grid s_i = i/N.
    pub grid_intervals: usize,
    pub scheme: Scheme,
    /// Add the model's joint velocity limits to the TOPP (the paper's simulation used torque limits only).
    pub velocity_limits: bool,
    /// Joint acceleration limits to add: seven values (rad/s²), or `"model"` for the model file's `qdd_max`;
    /// none by default.
    pub acceleration_limits: Option<AccelerationLimits>,
    /// Path speed at s = 0 and s = 1 (rest to rest by default).
    pub sdot_start: f64,
    pub sdot_end: f64,
    /// Fraction of every torque limit held back from the nominal profile (the TOPP plans on limits × (1 −
    /// margin); the controller's bounds keep the full limits), so that feedback and discretization have room.
    /// 0, the paper's setting, by default.
    pub torque_margin: f64,
}

/// Where a plan's joint acceleration limits come from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AccelerationLimits {
    /// Seven values (rad/s²).
    Values([f64; NJ]),
    /// The model's `qdd_max` (TOML: `acceleration_limits = "model"`).
    From(LimitSource),
}

/// A named source of limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitSource {
    Model,
}

impl AccelerationLimits {
    /// The limits in force on `model`; an error naming the first joint whose model has no `qdd_max` or whose
    /// value is not positive.
    pub fn resolve(&self, model: &Model) -> Result<[f64; NJ], PlanError> {
        let v = match self {
            AccelerationLimits::Values(v) => *v,
            AccelerationLimits::From(LimitSource::Model) => {
                let a = model.limits.qdd_max;
                if let Some(i) = (0..NJ).find(|&i| !a[i].is_finite()) {
                    return Err(PlanError::Config(format!(
                        "acceleration_limits = \"model\": the model ({}) gives no qdd_max for joint {} ({})",
                        model.name,
                        i + 1,
                        model.joint_names()[i]
                    )));
                }
                std::array::from_fn(|i| a[i])
            }
        };
        if let Some(i) = (0..NJ).find(|&i| !(v[i].is_finite() && v[i] > 0.0)) {
            return Err(PlanError::Config(format!(
                "acceleration_limits: joint {} must be a finite positive number, got {}",
                i + 1,
                v[i]
            )));
        }
        Ok(v)
    }
}

impl Default for PlanConfig {
    fn default() -> Self {
        PlanConfig {
            ik: IkConfig::default(),
            seed: None,
            grid_intervals: 1000,
            scheme: Scheme::Collocation,
            velocity_limits: false,
            acceleration_limits: None,
            sdot_start: 0.0,
            sdot_end: 0.0,
            torque_margin: 0.0,
        }
    }
}

/// A planning failure.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Path(#[from] PathError),
    #[error(transparent)]
    Ik(#[from] IkError),
    #[error("time-optimal parameterization: {0}")]
    Topp(#[from] ToppError),
    #[error("plan configuration: {0}")]
    Config(String),
    /// The profile does not traverse the path in a finite, positive time (a path that barely moves the
    /// joints, or a speed bound of zero somewhere on it).
    #[error("the time-optimal profile has no finite traversal time (T_nom = {t_nom} s): does the path move the robot?")]
    NoFiniteTime { t_nom: f64 },
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
}

/// The stages of planning, in order, as [`Plan::new_observed`] reports them when each is done (a caller that
/// wants timings takes the clock; the library has none).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanStage {
    /// Inverse kinematics and the joint spline q̂_d(s).
    JointPath,
    /// The torque coefficients a, b, c of the TOPP on its grid.
    Coefficients,
    /// TOPP-RA's backward and forward passes: the profile.
    Topp,
}

/// A planned path: what the controller follows.
#[derive(Debug)]
pub struct Plan {
    /// The controller's model the plan was made on.
    pub model: Model,
    pub path_description: PathDescription,
    pub path: Box<dyn PosePath>,
    pub joint_path: JointPath,
    pub problem: ToppProblem,
    pub profile: Profile,
    pub config: PlanConfig,
    /// max |s̈_r| over the profile: the scale of the PVC bound threshold (docs/equations.md §4.2).
    pub sddot_scale: f64,
    /// The joint-torque coefficients per grid point, for the controller's look-ahead.
    pub torque_table: TorqueTable,
}

impl Plan {
    /// Plans `path` on `model`: IK from the seed, the joint spline, the torque coefficients and TOPP-RA.
    pub fn new(model: Model, path: PathDescription, cfg: PlanConfig) -> Result<Plan, PlanError> {
        Self::new_observed(model, path, cfg, &mut |_| {})
    }

    /// [`Plan::new`], calling `done` at the end of each stage.
    pub fn new_observed(
        model: Model,
        path: PathDescription,
        cfg: PlanConfig,
        done: &mut dyn FnMut(PlanStage),
    ) -> Result<Plan, PlanError> {
        within("grid_intervals", cfg.grid_intervals, 2, MAX_GRID_INTERVALS)
            .map_err(PlanError::Config)?;
        if !(cfg.torque_margin.is_finite() && (0.0..0.9).contains(&cfg.torque_margin)) {
            return Err(PlanError::Config(format!(
                "torque_margin must be in [0, 0.9), got {}",
                cfg.torque_margin
            )));
        }
        let pose_path = path.build("path")?;
        let seed = cfg.seed.map_or(model.ready, Vector7::from);
        let joint_path = JointPath::from_path(&model, pose_path.as_ref(), &seed, &cfg.ik)?;
        done(PlanStage::JointPath);
        let (problem, profile, sddot_scale, torque_table) =
            Self::parameterize(&model, &joint_path, &cfg, done)?;
        Ok(Plan {
            torque_table,
            model,
            path_description: path,
            path: pose_path,
            joint_path,
            problem,
            profile,
            config: cfg,
            sddot_scale,
        })
    }

    /// The same joint path parameterized again on `model`, a model with this plan's kinematics and other
    /// dynamics (another load, say): the torque coefficients, TOPP-RA and the look-ahead's table, without
    /// the IK. Errors if the kinematics differ (the joint path would not be the model's).
    pub fn replanned(&self, model: Model) -> Result<Plan, PlanError> {
        let same = model.rotations == self.model.rotations
            && model.translations == self.model.translations
            && model.flange == self.model.flange
            && model.tcp_in_flange() == self.model.tcp_in_flange()
            && model.limits == self.model.limits
            && model.gravity == self.model.gravity;
        if !same {
            return Err(PlanError::Config(
                "replanning needs the plan's kinematics, limits and gravity (joints, lengths, TCP); plan anew \
                 instead"
                    .into(),
            ));
        }
        let (problem, profile, sddot_scale, torque_table) =
            Self::parameterize(&model, &self.joint_path, &self.config, &mut |_| {})?;
        Ok(Plan {
            torque_table,
            model,
            path_description: self.path_description.clone(),
            path: self.path_description.build("path")?,
            joint_path: self.joint_path.clone(),
            problem,
            profile,
            config: self.config.clone(),
            sddot_scale,
        })
    }

    /// The TOPP of a joint path on a model: the problem, the profile, max |s̈_r| and the torque table.
    fn parameterize(
        model: &Model,
        joint_path: &JointPath,
        cfg: &PlanConfig,
        done: &mut dyn FnMut(PlanStage),
    ) -> Result<(ToppProblem, Profile, f64, TorqueTable), PlanError> {
        let grid = ToppProblem::uniform_grid(cfg.grid_intervals);
        let pts: Vec<_> = grid.iter().map(|&s| joint_path.eval(s)).collect();
        let q: Vec<Vector7> = pts.iter().map(|p| p.q).collect();
        let dq: Vec<Vector7> = pts.iter().map(|p| p.dq).collect();
        let ddq: Vec<Vector7> = pts.iter().map(|p| p.ddq).collect();
        // The TOPP sees the limits less the margin; the plan keeps the model with its full limits.
        let mut reduced = model.clone();
        let keep = 1.0 - cfg.torque_margin;
        reduced.limits.tau_min *= keep;
        reduced.limits.tau_max *= keep;
        let mut problem =
            ToppProblem::from_joint_path(&reduced, grid, &q, &dq, &ddq, cfg.velocity_limits)?
                .with_scheme(cfg.scheme)
                .with_speeds(cfg.sdot_start, cfg.sdot_end);
        if let Some(a) = &cfg.acceleration_limits {
            problem.add_acceleration_limits(&dq, &ddq, &a.resolve(model)?)?;
        }
        done(PlanStage::Coefficients);
        let profile = topp::solve(&problem)?;
        let t_nom = profile.t_nom();
        if !(t_nom.is_finite() && t_nom > 0.0) {
            return Err(PlanError::NoFiniteTime { t_nom });
        }
        done(PlanStage::Topp);
        let sddot_scale = profile
            .u
            .iter()
            .fold(0.0f64, |m, u| m.max(u.abs()))
            .max(1e-9);
        let mut torque_table = TorqueTable::from_problem(&problem).ok_or_else(|| {
            PlanError::Config("the TOPP problem has fewer rows than joints".into())
        })?;
        torque_table.dq = dq.iter().map(|v| std::array::from_fn(|k| v[k])).collect();
        Ok((problem, profile, sddot_scale, torque_table))
    }

    /// The nominal traversal time T_nom of the profile.
    pub fn t_nom(&self) -> f64 {
        self.profile.t_nom()
    }

    /// The planned start configuration q̂_d(0).
    pub fn q_start(&self) -> Vector7 {
        self.joint_path.eval(0.0).q
    }
}
