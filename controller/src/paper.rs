//! The paper's simulation study as data, in one place: its scenarios, the controller's model, the circle, the
//! gains and k_γ of Tables I and II, the controller configuration of a study run, and the published numbers
//! the study prints beside ours.
//!
//! Source: Z. Jia, Y. Karayiannidis, B. Olofsson, "A Study of Task-Space Path-Velocity Control for
//! Torque-Limited Redundant Manipulators under Uncertainties", Lund University, 2025, §VI, Table I (5 %
//! link-length error) and Table II (5 % length and 10 % mass error); T_nom = 0.586 s. Every CLI command, the
//! FMUs, the bridge, the tests and the benches take these presets from here.

use crate::config::{ControllerConfig, Nullspace, PvcMode};
use crate::model::{Model, ModelError};
use crate::path::PathDescription;
use crate::plan::{Plan, PlanConfig, PlanError};
use crate::setup::{Overrides, SetupFile};
use serde::Serialize;

/// The lengths of the controller's model: every length of the nominal model × 1.05 (both scenarios).
pub const MODEL_LENGTH_SCALE: f64 = 1.05;

/// The paper's T_nom of the circle on the +5 % length model (s).
pub const T_NOM: f64 = 0.586;

/// A scenario of §VI.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Scenario {
    /// 1 (Table I) or 2 (Table II).
    pub number: u8,
    pub name: &'static str,
    /// File-name friendly key.
    pub key: &'static str,
    /// The controller's model: every length × this.
    pub model_length_scale: f64,
    /// The plant: every mass and inertia × this.
    pub plant_mass_scale: f64,
}

/// Scenario 1 (Table I) and scenario 2 (Table II).
pub const SCENARIOS: [Scenario; 2] = [
    Scenario {
        number: 1,
        name: "length error 5%",
        key: "s1_length",
        model_length_scale: MODEL_LENGTH_SCALE,
        plant_mass_scale: 1.0,
    },
    Scenario {
        number: 2,
        name: "length error 5%, mass error 10%",
        key: "s2_length_mass",
        model_length_scale: MODEL_LENGTH_SCALE,
        plant_mass_scale: 1.1,
    },
];

/// An unknown scenario number.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown scenario {0} (use 1 or 2)")]
pub struct UnknownScenario(pub u8);

impl Scenario {
    /// Scenario 1 or 2.
    pub fn by_number(n: u8) -> Result<&'static Scenario, UnknownScenario> {
        SCENARIOS
            .iter()
            .find(|s| s.number == n)
            .ok_or(UnknownScenario(n))
    }

    /// The plant has the mass error (scenario 2).
    pub fn mass_error(&self) -> bool {
        self.plant_mass_scale != 1.0
    }

    /// The paper's k_γ of a controller in this scenario.
    pub fn k_gamma(&self, controller: Nullspace) -> f64 {
        k_gamma(controller, self.mass_error())
    }

    /// Fills what the scenario fixes where neither the setup file nor the overrides set it: k_γ of the
    /// controller in force and, for a tool with a plant, the plant's mass scale (`plant.mass_scale`).
    pub fn fill(&self, file: Option<&SetupFile>, overrides: &mut Overrides, plant: bool) {
        let given =
            |o: &Overrides, k: &str| o.get(k).is_some() || file.is_some_and(|f| f.get(k).is_some());
        if plant && !given(overrides, "plant.mass_scale") {
            overrides.set("plant.mass_scale", self.plant_mass_scale);
        }
        if !given(overrides, "controller.k_gamma") {
            let number = overrides
                .get("controller.controller")
                .or_else(|| file.and_then(|f| f.get("controller.controller")))
                .and_then(toml::Value::as_integer);
            let c = number
                .and_then(|n| Nullspace::from_number(n).ok())
                .unwrap_or(ControllerConfig::default().controller);
            overrides.set("controller.k_gamma", self.k_gamma(c));
        }
    }
}

/// The paper's k_γ (Table I; Controller 2 uses 2200 in the mass-error scenario, Table II).
pub fn k_gamma(controller: Nullspace, mass_error: bool) -> f64 {
    match (controller, mass_error) {
        (Nullspace::Equilibrium, _) => 3000.0,
        (Nullspace::Damping, false) => 750.0,
        (Nullspace::Damping, true) => 2200.0,
        (Nullspace::JointPath, _) => 12.0,
    }
}

/// The paper's nullspace gains (K_q, D_q): 100/20 for Controllers 1 and 3, D_q = 100 for Controller 2.
pub fn nullspace_gains(controller: Nullspace) -> (f64, f64) {
    match controller {
        Nullspace::Damping => (0.0, 100.0),
        _ => (100.0, 20.0),
    }
}

/// The controller configuration of a study run: the paper's parameters (Tables I–II) for `controller`, PVC
/// on or off, and k_γ (ignored without PVC; the scenario-1 value when None), with the paper's PVC law.
pub fn controller_config(
    controller: Nullspace,
    pvc: bool,
    k_gamma: Option<f64>,
) -> ControllerConfig {
    let (k_q, d_q) = nullspace_gains(controller);
    ControllerConfig {
        controller,
        pvc,
        k_gamma: if pvc { k_gamma } else { None },
        k_q: Some(k_q),
        d_q: Some(d_q),
        pvc_mode: PvcMode::Paper,
        ..ControllerConfig::default()
    }
}

/// The paper's circle (§VI) with our reading of its orientation, rot(x, π)·rot(x, π/4): centre
/// (0.384, 0, 0.413) m, radius 0.2 m, in the base x–y plane (docs/equations.md §2.2).
pub fn circle() -> PathDescription {
    PathDescription::default()
}

/// The controller's model of both scenarios: `nominal` with every length × 1.05.
pub fn controller_model(nominal: &Model) -> Result<Model, ModelError> {
    nominal.perturbed(MODEL_LENGTH_SCALE, 1.0)
}

/// The study's plan: the circle on the controller's model of `nominal`, from its ready pose, with `cfg`.
pub fn plan(nominal: &Model, cfg: PlanConfig) -> Result<Plan, PlanError> {
    Plan::new(controller_model(nominal)?, circle(), cfg)
}

/// One row of Table I or II.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperRow {
    pub rmse_pos_mm: f64,
    pub rmse_angle_rad: f64,
    pub emax_pos_mm: f64,
    pub emax_angle_rad: f64,
    pub t: f64,
    /// ΔP as a fraction, as printed (Table II prints 0 for Controller 3 with T = 0.559).
    pub dp: f64,
    pub k_gamma: Option<f64>,
    pub k_q: Option<f64>,
    pub d_q: f64,
}

const fn row(v: [f64; 6], k_gamma: Option<f64>, k_q: Option<f64>, d_q: f64) -> PaperRow {
    PaperRow {
        rmse_pos_mm: v[0],
        rmse_angle_rad: v[1],
        emax_pos_mm: v[2],
        emax_angle_rad: v[3],
        t: v[4],
        dp: v[5],
        k_gamma,
        k_q,
        d_q,
    }
}

/// The results of Table I and Table II side by side, in the paper's row order: Controllers 1, 2, 3
/// without PVC, then with PVC; each row [RMSE position (mm), RMSE angle (rad), e_max position (mm), e_max
/// angle (rad), T (s), ΔP], Table I's then Table II's. The gains of the rows are [`nullspace_gains`]' and
/// [`k_gamma`]'s.
#[rustfmt::skip]
const TABLES_I_II: [[[f64; 6]; 2]; 6] = [
    [[11.792, 0.078, 37.852, 0.210, 0.586, 0.0], [8.732, 0.100, 23.757, 0.236, 0.586, 0.0]],
    [[1.136, 0.024, 3.349, 0.074, 0.586, 0.0], [2.504, 0.067, 7.696, 0.193, 0.586, 0.0]],
    [[30.468, 0.393, 69.540, 0.882, 0.586, 0.0], [22.373, 0.317, 54.840, 0.748, 0.559, 0.0]],
    [[24.686, 0.260, 70.016, 0.579, 0.767, 0.309], [26.252, 0.283, 72.520, 0.620, 0.779, 0.329]],
    [[0.562, 0.003, 0.871, 0.006, 0.642, 0.096], [0.648, 0.004, 0.996, 0.006, 0.674, 0.150]],
    [[0.598, 0.004, 0.995, 0.007, 0.625, 0.067], [0.677, 0.004, 1.073, 0.007, 0.669, 0.142]],
];

/// The published row of `scenario` (Table I or II), controller 1..3, with or without PVC.
pub fn published_row(scenario: &Scenario, controller: u8, pvc: bool) -> Option<PaperRow> {
    let table = (scenario.number as usize)
        .checked_sub(1)
        .filter(|&t| t < 2)?;
    let nullspace = Nullspace::try_from(controller).ok()?;
    let (k_q, d_q) = nullspace_gains(nullspace);
    let results = TABLES_I_II[controller as usize - 1 + if pvc { 3 } else { 0 }][table];
    Some(row(
        results,
        pvc.then(|| scenario.k_gamma(nullspace)),
        (nullspace != Nullspace::Damping).then_some(k_q),
        d_q,
    ))
}

/// The experiment of §VII (Table III): the Controllers 1–3 + PVC rows measured on the real Panda with a
/// 185 mm tool, planned with the 103.4 mm TCP. k_γ 50, 50, 5; K_q/D_q 100/20, –/40, 400/40; α = 20.
const TABLE_III: [PaperRow; 3] = [
    row(
        [11.88, 0.22, 16.58, 0.33, 2.43, 0.143],
        Some(50.0),
        Some(100.0),
        20.0,
    ),
    row(
        [13.71, 0.19, 22.93, 0.33, 2.32, 0.091],
        Some(50.0),
        None,
        40.0,
    ),
    row(
        [12.58, 0.21, 17.89, 0.34, 2.20, 0.035],
        Some(5.0),
        Some(400.0),
        40.0,
    ),
];

/// T_nom of the experiment's profile implied by Table III, T / (1 + ΔP), the same for all three rows to
/// 2 ms (the paper does not print it).
pub const EXPERIMENT_T_NOM: f64 = 2.126;

/// Where the paper's experiments without PVC were stopped by a joint velocity limit (§VII: s ≈ 0.34).
pub const EXPERIMENT_STOP_S: f64 = 0.34;

/// The experiment's TCP of the real tool along the flange z axis (m); the plan uses the model's 0.1034 m.
pub const EXPERIMENT_TOOL_TCP: f64 = 0.185;

/// Table III's row of Controller 1..3 + PVC.
pub fn experiment_row(controller: u8) -> Option<PaperRow> {
    let c = (controller as usize).checked_sub(1).filter(|&c| c < 3)?;
    Some(TABLE_III[c])
}

/// The controller of an experiment run: Table III's parameters for `controller`, PVC on or off, the
/// paper's PVC law (`k_gamma` None: Table III's value).
pub fn experiment_controller_config(
    controller: Nullspace,
    pvc: bool,
    k_gamma: Option<f64>,
) -> ControllerConfig {
    let row = TABLE_III[controller.number() as usize - 1];
    ControllerConfig {
        controller,
        pvc,
        alpha: 20.0,
        k_gamma: if pvc { k_gamma.or(row.k_gamma) } else { None },
        k_q: Some(row.k_q.unwrap_or(0.0)),
        d_q: Some(row.d_q),
        pvc_mode: PvcMode::Paper,
        ..ControllerConfig::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::{NoTable, Setup};

    #[test]
    fn table_iii_implies_one_nominal_time() {
        for c in 1..=3 {
            let r = experiment_row(c).unwrap();
            let t_nom = r.t / (1.0 + r.dp);
            assert!((t_nom - EXPERIMENT_T_NOM).abs() < 3e-3, "C{c}: {t_nom}");
        }
        assert!(experiment_row(0).is_none());
        let c2 = experiment_controller_config(Nullspace::Damping, true, None);
        assert_eq!((c2.k_gamma(), c2.k_q(), c2.d_q()), (50.0, 0.0, 40.0));
    }

    #[derive(Debug, Default, serde::Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct Plant {
        mass_scale: f64,
    }

    #[test]
    fn a_scenario_fills_only_what_nothing_else_sets() {
        let sc2 = Scenario::by_number(2).unwrap();
        assert!(sc2.mass_error());
        assert!(Scenario::by_number(3).is_err());
        // Controller 2 in scenario 2: the paper's 2200, and the plant's masses x 1.1.
        let mut o = Overrides::new();
        o.set("controller.controller", 2);
        sc2.fill(None, &mut o, true);
        let s: Setup<Plant, NoTable> = Setup::build(None, &o).unwrap();
        assert_eq!(s.controller.k_gamma(), 2200.0);
        assert_eq!(s.plant.mass_scale, 1.1);
        // A value the file sets wins over the scenario; an override over both.
        let f = SetupFile::parse::<Plant, NoTable>(
            "[plant]\nmass_scale = 1.2\n[controller]\ncontroller = 2\nk_gamma = 5.0\n",
            "s.toml",
            None,
        )
        .unwrap();
        let mut o = Overrides::new();
        sc2.fill(Some(&f), &mut o, true);
        let s: Setup<Plant, NoTable> = Setup::build(Some(&f), &o).unwrap();
        assert_eq!((s.controller.k_gamma(), s.plant.mass_scale), (5.0, 1.2));
        // Without a plant only k_gamma is filled (a controller-only tool has no [plant] table).
        let mut o = Overrides::new();
        sc2.fill(None, &mut o, false);
        let s: Setup = Setup::build(None, &o).unwrap();
        assert_eq!(s.controller.k_gamma(), 12.0, "Controller 3 by default");
    }

    #[test]
    fn the_published_tables_have_every_run() {
        for sc in &SCENARIOS {
            for c in 1..=3 {
                for pvc in [false, true] {
                    let r = published_row(sc, c, pvc).unwrap();
                    assert!(r.rmse_pos_mm > 0.0 && r.t > 0.5);
                    assert_eq!(r.k_gamma.is_some(), pvc);
                }
            }
        }
        assert!(published_row(&SCENARIOS[0], 4, true).is_none());
        let sc2 = &SCENARIOS[1];
        assert_eq!(published_row(sc2, 2, true).unwrap().k_gamma, Some(2200.0));
        assert_eq!(sc2.k_gamma(Nullspace::Damping), 2200.0);
    }
}
