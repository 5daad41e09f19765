//! What to run, described once: the controller's model, the path, the planner, the controller and, for the
//! tools that own them, the plant and the run. One type ([`Setup`]) and one way of changing it, used by
//! `tspvc run --config`, the controller FMU's `config` parameter and the bridge's nodes.
//!
//! A setup is built from three layers, the later winning key by key:
//!
//! 1. the defaults: the paper's setting (every field of every table has one);
//! 2. a setup file ([`SetupFile`], TOML, every table and key optional), checked when it is read, with the
//!    line of a bad key in the error;
//! 3. [`Overrides`]: values given one at a time by the tool's user (command-line flags, parameters set with
//!    `fmi2Set*`, a node's options), each under the key it has in the file (`controller.k_gamma`,
//!    `model.length_scale`, `plan.seed`, `path.center.0`).
//!
//! Layers 2 and 3 are merged into one TOML document that is deserialised once ([`Setup::build`]), so every key
//! has one meaning and one check, whichever layer gave it, and a new option of any tool is one key.
//!
//! ```toml
//! [model]            # the controller's model (ModelSection)
//! file = "arm.toml"  # relative to the setup file; the bundled Panda when absent
//! length_scale = 1.05
//! [path]             # PathDescription; the paper's circle when absent
//! type = "circle"
//! [plan]             # PlanConfig
//! grid_intervals = 1000
//! [controller]       # ControllerConfig
//! controller = 3
//! k_gamma = 12.0
//! [plant]            # the plant's table, for the tools that have a plant (tspvc run, the bridge's plant)
//! [run]              # the run's limits (tspvc run)
//! ```

use crate::config::{ConfigError, ControllerConfig};
use crate::model::{Model, ModelError, PayloadDescription, Vector7};
use crate::paper;
use crate::path::PathDescription;
use crate::plan::{Plan, PlanConfig, PlanError, PlanStage};
use serde::de::{DeserializeOwned, IgnoredAny};
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// The `[model]` table: the controller's model and its perturbation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelSection {
    /// A model file; the bundled Panda when absent. Relative to the setup file's folder.
    pub file: Option<PathBuf>,
    /// Every length × this (the paper's controller model: 1.05).
    pub length_scale: f64,
    /// Every mass and inertia × this.
    pub mass_scale: f64,
    /// TCP offset along the flange z-axis (m), before length scaling; the model file's TCP when absent.
    pub tcp_offset: Option<f64>,
    /// The end-effector load (mass, centre of mass in the flange frame, inertia about it), replacing the
    /// model file's `[payload]`; before scaling. The model file's load when absent.
    pub payload: Option<PayloadDescription>,
    /// For a URDF model file (or a TOML file for one): the link whose frame is the flange, and a link fixed
    /// to the last moving link whose frame is the TCP ([`crate::model::urdf::UrdfOptions`]).
    pub tip_link: Option<String>,
    pub tcp_frame: Option<String>,
}

impl Default for ModelSection {
    fn default() -> Self {
        ModelSection {
            file: None,
            length_scale: paper::MODEL_LENGTH_SCALE,
            mass_scale: 1.0,
            tcp_offset: None,
            payload: None,
            tip_link: None,
            tcp_frame: None,
        }
    }
}

impl ModelSection {
    /// What to take from a URDF model file.
    pub fn urdf_options(&self) -> crate::model::urdf::UrdfOptions {
        crate::model::urdf::UrdfOptions {
            tip_link: self.tip_link.clone(),
            tcp_frame: self.tcp_frame.clone(),
        }
    }
}

/// The table of a tool that has none of that kind (the controller FMU has no `[plant]` and no `[run]`):
/// only an empty or absent table is accepted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoTable;

impl<'de> Deserialize<'de> for NoTable {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let m = BTreeMap::<String, IgnoredAny>::deserialize(d)?;
        match m.keys().next() {
            None => Ok(NoTable),
            Some(k) => Err(serde::de::Error::custom(format!(
                "key `{k}`: this program takes no such table"
            ))),
        }
    }
}

/// A whole setup. `P` and `R` are the `[plant]` and `[run]` tables of the tools that have them.
#[derive(Clone, Debug, Deserialize)]
#[serde(
    default,
    deny_unknown_fields,
    bound(deserialize = "P: Deserialize<'de> + Default, R: Deserialize<'de> + Default")
)]
pub struct Setup<P = NoTable, R = NoTable> {
    pub model: ModelSection,
    /// The path; the paper's circle when absent.
    pub path: Option<PathDescription>,
    pub plan: PlanConfig,
    pub controller: ControllerConfig,
    pub plant: P,
    pub run: R,
}

impl<P: Default, R: Default> Default for Setup<P, R> {
    fn default() -> Self {
        Setup {
            model: ModelSection::default(),
            path: None,
            plan: PlanConfig::default(),
            controller: ControllerConfig::default(),
            plant: P::default(),
            run: R::default(),
        }
    }
}

/// A setup that cannot be read or built. The message names the file or the key, and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    /// The file is not TOML, or a key or value of it is wrong (with its line).
    #[error("setup file {origin}: {message}")]
    File { origin: String, message: String },
    /// An override key that does not name a place in the document.
    #[error("setting {key}: {message}")]
    Key { key: String, message: String },
    /// The merged document is not a setup (an override of the wrong type, for example).
    #[error("setup{}: {message}", origin.as_ref().map(|o| format!(" of {o}")).unwrap_or_default())]
    Invalid {
        origin: Option<String>,
        message: String,
    },
    #[error("setup: {0}")]
    Config(#[from] ConfigError),
    #[error("setup: {0}")]
    Value(String),
    /// A bad option value (a flag, a node's option), named in the message.
    #[error(transparent)]
    Usage(#[from] UsageError),
}

fn one_line(e: impl std::fmt::Display) -> String {
    e.to_string().trim_end().replace('\n', " | ")
}

/// A setup file, read and checked: the document of layer 2.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SetupFile {
    doc: Table,
    /// What the file is called in messages.
    origin: String,
}

impl SetupFile {
    /// Parses and checks a setup text as the setup of `Setup<P, R>`; `origin` names it in messages. A
    /// relative `[model] file` is made relative to `base` (the file's folder) when given.
    pub fn parse<P, R>(
        text: &str,
        origin: &str,
        base: Option<&Path>,
    ) -> Result<SetupFile, SetupError>
    where
        P: DeserializeOwned + Default,
        R: DeserializeOwned + Default,
    {
        let file_err = |message: String| SetupError::File {
            origin: origin.to_owned(),
            message,
        };
        // Deserialised as text first, so that an error names its line.
        let typed: Setup<P, R> = toml::from_str(text).map_err(|e| file_err(one_line(e)))?;
        typed
            .controller
            .validate()
            .map_err(|e| file_err(e.to_string()))?;
        let mut doc: Table = text.parse().map_err(|e| file_err(one_line(e)))?;
        if let (Some(base), Some(Value::Table(m))) = (base, doc.get_mut("model")) {
            if let Some(Value::String(f)) = m.get_mut("file") {
                if Path::new(f.as_str()).is_relative() {
                    *f = base.join(f.as_str()).to_string_lossy().into_owned();
                }
            }
        }
        Ok(SetupFile {
            doc,
            origin: origin.to_owned(),
        })
    }

    /// The name the file has in messages.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// The value the file gives at a dotted key, if any.
    pub fn get(&self, key: &str) -> Option<&Value> {
        let mut parts = key.split('.');
        let mut here = self.doc.get(parts.next()?)?;
        for p in parts {
            here = match here {
                Value::Table(t) => t.get(p)?,
                Value::Array(a) => a.get(p.parse::<usize>().ok()?)?,
                _ => return None,
            };
        }
        Some(here)
    }
}

/// Layer 3: values set one by one under their keys, the later winning.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overrides {
    entries: Vec<(String, Value)>,
}

impl Overrides {
    pub fn new() -> Self {
        Overrides::default()
    }

    /// Sets `key` (dotted: `controller.k_gamma`; a number indexes an array: `path.center.2`).
    pub fn set(&mut self, key: &str, value: impl Into<Value>) {
        let value = value.into();
        self.entries.retain(|(k, _)| k != key);
        self.entries.push((key.to_owned(), value));
    }

    /// Sets a whole table (or any serialisable value) under `key`.
    pub fn set_serialized<T: Serialize>(&mut self, key: &str, value: &T) -> Result<(), SetupError> {
        let v = Value::try_from(value).map_err(|e| SetupError::Value(one_line(e)))?;
        self.set(key, v);
        Ok(())
    }

    /// A joint vector as an array of seven numbers.
    pub fn set_joints(&mut self, key: &str, q: &Vector7) {
        self.set(
            key,
            Value::Array(q.iter().map(|&v| Value::Float(v)).collect()),
        );
    }

    /// The value set under `key`, if any.
    pub fn get(&self, key: &str) -> Option<&Value> {
        self.entries
            .iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v)
    }

    /// Whether `key` or a key below it was set.
    pub fn touches(&self, key: &str) -> bool {
        self.entries
            .iter()
            .any(|(k, _)| k == key || k.starts_with(&format!("{key}.")))
    }

    /// Removes every value set.
    pub fn clear(&mut self) {
        self.entries.clear();
    }
}

/// Puts `value` at the dotted `key` of `doc`, creating tables on the way.
fn insert(doc: &mut Table, key: &str, value: Value) -> Result<(), SetupError> {
    let bad = |message: String| SetupError::Key {
        key: key.to_owned(),
        message,
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(bad("empty key segment".into()));
    }
    let (last, path) = parts.split_last().ok_or_else(|| bad("empty key".into()))?;
    let mut here: &mut Value = doc
        .entry(path.first().copied().unwrap_or(last).to_owned())
        .or_insert_with(|| Value::Table(Table::new()));
    if path.is_empty() {
        *here = value;
        return Ok(());
    }
    for part in &path[1..] {
        here = step(here, part).map_err(&bad)?;
    }
    match here {
        Value::Table(t) => {
            t.insert((*last).to_owned(), value);
            Ok(())
        }
        Value::Array(a) => {
            let i: usize = last
                .parse()
                .map_err(|_| bad(format!("`{last}` is not an index of an array")))?;
            let n = a.len();
            let slot = a
                .get_mut(i)
                .ok_or_else(|| bad(format!("index {i} is beyond the array's {n} entries")))?;
            *slot = value;
            Ok(())
        }
        other => Err(bad(format!(
            "`{}` is a {}, not a table",
            path.join("."),
            other.type_str()
        ))),
    }
}

fn step<'a>(v: &'a mut Value, part: &str) -> Result<&'a mut Value, String> {
    match v {
        Value::Table(t) => Ok(t
            .entry(part.to_owned())
            .or_insert_with(|| Value::Table(Table::new()))),
        Value::Array(a) => {
            let i: usize = part
                .parse()
                .map_err(|_| format!("`{part}` is not an index of an array"))?;
            let n = a.len();
            a.get_mut(i)
                .ok_or_else(|| format!("index {i} is beyond the array's {n} entries"))
        }
        other => Err(format!(
            "`{part}` is inside a {}, not a table",
            other.type_str()
        )),
    }
}

impl<P, R> Setup<P, R>
where
    P: DeserializeOwned + Default,
    R: DeserializeOwned + Default,
{
    /// Merges the file (when given) and the overrides onto the defaults, and checks the result.
    pub fn build(file: Option<&SetupFile>, overrides: &Overrides) -> Result<Self, SetupError> {
        let mut doc = file.map(|f| f.doc.clone()).unwrap_or_default();
        for (k, v) in &overrides.entries {
            insert(&mut doc, k, v.clone())?;
        }
        let setup: Setup<P, R> = Value::Table(doc)
            .try_into()
            .map_err(|e| SetupError::Invalid {
                origin: file.map(|f| f.origin.clone()),
                message: one_line(e),
            })?;
        setup.controller.validate()?;
        Ok(setup)
    }
}

impl<P, R> Setup<P, R> {
    /// The path in force: the file's, or the paper's circle.
    pub fn path(&self) -> PathDescription {
        self.path.clone().unwrap_or_else(paper::circle)
    }

    /// The robot as the setup describes it, before the controller's perturbation: `nominal` (the model
    /// file's robot) with the `[model]` TCP offset and load. A simulated plant starts from this robot.
    pub fn robot(&self, nominal: &Model) -> Result<Model, ModelError> {
        let mut m = match self.model.tcp_offset {
            Some(off) => nominal.with_tcp_offset(off)?,
            None => nominal.clone(),
        };
        if let Some(p) = self.model.payload {
            m = m.with_payload(Some(p))?;
        }
        Ok(m)
    }

    /// The controller's model: [`Setup::robot`] with the section's scales (which scale the load too).
    pub fn controller_model(&self, nominal: &Model) -> Result<Model, ModelError> {
        self.robot(nominal)?
            .perturbed(self.model.length_scale, self.model.mass_scale)
    }

    /// The load in force of the `[model]` section: its own, else the model file's, else none.
    pub fn payload_in_force(&self, nominal: &Model) -> PayloadDescription {
        self.model
            .payload
            .or_else(|| nominal.payload().copied())
            .unwrap_or(PayloadDescription::NONE)
    }

    /// Plans the setup's path on the controller's model of `nominal`.
    pub fn plan(&self, nominal: &Model) -> Result<Plan, PlanError> {
        self.plan_observed(nominal, &mut |_| {})
    }

    /// [`Setup::plan`], reporting the end of each planning stage to `done`.
    pub fn plan_observed(
        &self,
        nominal: &Model,
        done: &mut dyn FnMut(PlanStage),
    ) -> Result<Plan, PlanError> {
        Plan::new_observed(
            self.controller_model(nominal)?,
            self.path(),
            self.plan.clone(),
            done,
        )
    }
}

pub use crate::options::{
    parse_joint_vector, parse_numbers, JointVectorError, LoadFlags, UsageError,
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Nullspace;

    #[derive(Debug, Default, Deserialize, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Plant {
        mass_scale: f64,
    }

    #[test]
    fn the_layers_win_key_by_key() {
        let text = "[controller]\ncontroller = 2\nk_gamma = 5.0\n[model]\nfile = \"arm.toml\"\n";
        let f =
            SetupFile::parse::<NoTable, NoTable>(text, "s.toml", Some(Path::new("/x"))).unwrap();
        let mut o = Overrides::new();
        o.set("controller.k_gamma", 7.0);
        o.set("model.length_scale", 1.0);
        let s: Setup = Setup::build(Some(&f), &o).unwrap();
        assert_eq!(s.controller.controller, Nullspace::Damping);
        assert_eq!(s.controller.k_gamma, Some(7.0));
        assert_eq!(s.model.length_scale, 1.0);
        assert_eq!(s.model.file, Some(PathBuf::from("/x/arm.toml")));
        let d: Setup = Setup::build(None, &Overrides::new()).unwrap();
        assert_eq!(d.model, ModelSection::default());
        assert_eq!(d.path(), paper::circle());
    }

    #[test]
    fn errors_name_the_file_line_and_key() {
        let e = SetupFile::parse::<NoTable, NoTable>("[controller]\nk_gama = 1\n", "s.toml", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.toml") && e.contains("k_gama") && e.contains("line 2"),
            "{e}"
        );
        let e = SetupFile::parse::<NoTable, NoTable>("[plant]\nmass_scale = 1\n", "s.toml", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no such table"), "{e}");
        let f =
            SetupFile::parse::<Plant, NoTable>("[plant]\nmass_scale = 1.1\n", "s", None).unwrap();
        let s: Setup<Plant> = Setup::build(Some(&f), &Overrides::new()).unwrap();
        assert_eq!(s.plant.mass_scale, 1.1);
        let mut o = Overrides::new();
        o.set("controller.k_gamma", -1.0);
        let e = Setup::<NoTable, NoTable>::build(None, &o)
            .unwrap_err()
            .to_string();
        assert!(e.contains("k_gamma"), "{e}");
        let mut o = Overrides::new();
        o.set("controller.alpha", "fast");
        assert!(Setup::<NoTable, NoTable>::build(None, &o).is_err());
        let mut o = Overrides::new();
        o.set("controller.alpha.x", 1.0);
        assert!(Setup::<NoTable, NoTable>::build(None, &o).is_err());
    }

    #[test]
    fn array_entries_can_be_overridden() {
        let mut o = Overrides::new();
        o.set_serialized("path", &paper::circle()).unwrap();
        o.set("path.center.2", 0.5);
        o.set("path.radius", 0.1);
        let s: Setup = Setup::build(None, &o).unwrap();
        match s.path() {
            PathDescription::Circle { center, radius, .. } => {
                assert_eq!(center, [0.384, 0.0, 0.5]);
                assert_eq!(radius, 0.1);
            }
            other => panic!("{other:?}"),
        }
        let mut o = Overrides::new();
        o.set_serialized("path", &paper::circle()).unwrap();
        o.set("path.center.3", 0.5);
        let e = Setup::<NoTable, NoTable>::build(None, &o)
            .unwrap_err()
            .to_string();
        assert!(e.contains("path.center.3") && e.contains("beyond"), "{e}");
    }

    #[test]
    fn joint_vectors_parse_or_name_the_joint() {
        assert_eq!(parse_joint_vector("0,1,2,3,4,5,6").unwrap()[6], 6.0);
        assert!(matches!(
            parse_joint_vector("0,1"),
            Err(JointVectorError::Count { count: 2, .. })
        ));
        assert!(matches!(
            parse_joint_vector("0,1,2,x,4,5,6"),
            Err(JointVectorError::NotANumber { joint: 4, .. })
        ));
        assert!(matches!(
            parse_joint_vector("0,1,2,inf,4,5,6"),
            Err(JointVectorError::NotFinite { joint: 4, .. })
        ));
    }
}
