//! FMI 2.0 Co-Simulation for tspvc: one generic protocol layer and two models on it.
//!
//! - [`fmi2`]: the layer — C types, the instance and its state machine, the guard of every exported
//!   function (null checks, `catch_unwind`, the allowed states), logging through the importer's logger,
//!   the resource URI, and the 34 functions generic over the model ([`fmi2::api`]);
//! - [`variables`] and [`xml`]: a model's variable table, the single source of `modelDescription.xml` and
//!   of the value references the layer resolves;
//! - [`model`]: what a model implements ([`model::FmuModel`]); [`error`]: the one error type of the layer
//!   and the models ([`FmuError`]);
//! - [`controller`]: `tspvc_controller`, the TS-PVC controller (plans at `fmi2ExitInitializationMode`,
//!   one controller tick per `fmi2DoStep`; its parameters are the project's setup);
//! - [`plant`]: `panda_plant`, the simulated Panda of `tspvc_plant_sim::plant`.
//!
//! The FMU binaries are the cdylib example targets `tspvc_controller` and `panda_plant` (`fmu/cdylib/`): each
//! names its model and includes `cdylib/exports.rs`, the 34 `#[no_mangle]` functions. `scripts/build-fmus.sh`
//! packages them as `target/fmu/<modelIdentifier>.fmu`. The reference page: `docs/fmu.md`.

// NaN-aware comparisons such as `!(x > 0.0)` are deliberate: they treat NaN as failing the test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Every unsafe operation is in an `unsafe` block of its own with the reason it is sound.
#![deny(unsafe_op_in_unsafe_fn, clippy::undocumented_unsafe_blocks)]

pub mod controller;
pub mod error;
pub mod fmi2;
pub mod model;
pub mod plant;
pub mod variables;
pub mod xml;

pub use error::FmuError;

use std::path::Path;
use tspvc_controller::files;
use tspvc_controller::model::Model;

/// The file name of the bundled Panda model inside an FMU's `resources/` folder.
pub const PANDA_RESOURCE: &str = "panda.toml";

/// The nominal robot model of a setup's `[model]` table: its file (a TOML model file, a URDF or a TOML file
/// for one; a relative name found in the FMU's `resources/` folder is taken from there, else from the
/// working directory), else `resources/panda.toml` when the importer gave the resources folder, else the
/// copy built into the binary (the same file).
pub fn load_nominal(
    section: &tspvc_controller::setup::ModelSection,
    resources: Option<&Path>,
) -> Result<Model, FmuError> {
    let mut section = section.clone();
    section.file = match (&section.file, resources) {
        (Some(f), Some(r)) if f.is_relative() && r.join(f).is_file() => Some(r.join(f)),
        (Some(f), _) => Some(f.clone()),
        (None, Some(r)) => Some(r.join(PANDA_RESOURCE)),
        (None, None) => None,
    };
    Ok(files::read_nominal(&section)?)
}

/// ±inf as ±1e300 (FMI values must be finite for most importers' plots and CSV files).
pub fn finite_or_1e300(x: f64) -> f64 {
    if x == f64::INFINITY {
        1e300
    } else if x == f64::NEG_INFINITY {
        -1e300
    } else {
        x
    }
}

#[cfg(test)]
mod resource_tests {
    use super::load_nominal;
    use tspvc_controller::model::{urdf, Model};
    use tspvc_controller::setup::ModelSection;

    #[test]
    fn a_relative_model_file_is_found_in_the_resources_folder() {
        let dir = std::env::temp_dir().join(format!("tspvc-fmu-res-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("arm.urdf"), urdf::to_urdf(&Model::panda())).unwrap();
        let section = ModelSection {
            file: Some("arm.urdf".into()),
            ..ModelSection::default()
        };
        let m = load_nominal(&section, Some(&dir)).unwrap();
        assert_eq!(m.joint_names(), Model::panda().joint_names());
        // Not there and not in the working directory: the error names the file.
        let missing = ModelSection {
            file: Some("nowhere.urdf".into()),
            ..ModelSection::default()
        };
        let e = load_nominal(&missing, Some(&dir)).unwrap_err().to_string();
        assert!(e.contains("nowhere.urdf"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[cfg(test)]
mod tests {
    //! The two models' tables against their get/set code, without an importer.
    use crate::controller::ControllerFmu;
    use crate::fmi2::log::Logger;
    use crate::fmi2::State;
    use crate::model::{Ctx, FmuModel};
    use crate::plant::PlantFmu;
    use crate::variables::{Causality, Start, Type};
    use crate::xml;

    fn check<M: FmuModel>() {
        let vars = M::variables();
        let mut names: Vec<&str> = vars.iter().map(|v| v.name.as_str()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), vars.len(), "unique names");
        for v in &vars {
            let wants = matches!(v.causality, Causality::Parameter | Causality::Input);
            assert_eq!(
                v.start.is_some(),
                wants,
                "{}: a start exactly for parameters and inputs",
                v.name
            );
            if let Some(s) = &v.start {
                assert_eq!(s.ty(), v.ty, "{}", v.name);
                if let Start::Real(x) = s {
                    assert!(x.is_finite(), "{}", v.name);
                }
            }
            assert!(
                v.name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_[]".contains(c)),
                "{} is a structured name",
                v.name
            );
            assert!(v.ty == Type::Real || v.unit.is_none(), "{}", v.name);
        }
        let _ = xml::model_description::<M>(); // every unit has a definition, every start is finite
        let log = Logger::silent();
        let mut m = M::new();
        let ctx = |state| Ctx {
            log: &log,
            resources: None,
            state,
        };
        // Every settable variable takes its start value before initialisation ...
        for v in vars.iter().filter(|v| v.is_settable_before_init()) {
            let c = ctx(State::Instantiated);
            let r = match v.start.as_ref().unwrap() {
                Start::Real(x) => m.set_real(v.key, *x, &c),
                Start::Integer(i) => m.set_integer(v.key, *i, &c),
                Start::Boolean(b) => m.set_boolean(v.key, *b, &c),
                Start::String(s) => m.set_string(v.key, s, &c),
            };
            r.unwrap_or_else(|e| panic!("set {}: {e}", v.name));
        }
        m.initialize(&ctx(State::InitializationMode)).unwrap();
        // ... and every variable reads back through its key, starts as set.
        for v in &vars {
            let c = ctx(State::StepComplete);
            let got = match v.ty {
                Type::Real => m.get_real(v.key, &c).map(Start::Real),
                Type::Integer => m.get_integer(v.key, &c).map(Start::Integer),
                Type::Boolean => m.get_boolean(v.key, &c).map(Start::Boolean),
                Type::String => m.get_string(v.key, &c).map(Start::String),
            }
            .unwrap_or_else(|e| panic!("get {}: {e}", v.name));
            if let Some(s) = &v.start {
                assert_eq!(&got, s, "{}", v.name);
            }
        }
    }

    #[test]
    fn the_controller_table_matches_its_get_set_code() {
        check::<ControllerFmu>();
    }

    #[test]
    fn the_plant_table_matches_its_get_set_code() {
        check::<PlantFmu>();
    }
}
