//! The controller FMU's parameters as the project's setup layers: the `config` parameter names a setup file
//! (layer 2, [`SetupFile`]), and every parameter set through `fmi2Set*` is one override under its setup key
//! (layer 3, [`Overrides`]; the keys are [`setup_key`]'s). The setup in force is
//! `Setup::build(file, overrides)` over the defaults, so a set value wins over the file, which wins over
//! the default, key by key; a get shows the value in force.

use super::variables::{is_payload, setup_key, Key, CIRCLE};
use crate::error::FmuError;
use crate::load_nominal;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use toml::Value;
use tspvc_controller::config::ControllerConfig;
use tspvc_controller::files;
use tspvc_controller::model::Model;
use tspvc_controller::paper;
use tspvc_controller::path::PathDescription;
use tspvc_controller::setup::{ModelSection, NoTable, Overrides, SetupFile};

/// The controller FMU's setup: no `[plant]`, no `[run]` table.
pub type Setup = tspvc_controller::setup::Setup<NoTable, NoTable>;

/// The parameters as set, and the nominal model of the last model file read.
#[derive(Clone, Debug, Default)]
pub struct Parameters {
    /// The `config` parameter as set ("" when none) and the setup file it names.
    config: String,
    file: Option<SetupFile>,
    /// The parameters set through `fmi2Set*`, under their setup keys.
    set: Overrides,
    /// The nominal model of the last model file read (the file, the model).
    nominal: Option<(Option<PathBuf>, Arc<Model>)>,
}

/// What the parameters show of a setup: its values in force, under the keys of the setup file.
#[derive(Serialize)]
struct InForce<'a> {
    model: &'a ModelSection,
    /// The path in force when it is a circle, else the paper's circle (what the circle parameters show).
    path: PathDescription,
    /// With k_γ, K_q and D_q in force (the chosen controller's defaults when unset).
    controller: ControllerConfig,
}

impl Parameters {
    /// The `config` parameter as set.
    pub fn config(&self) -> &str {
        &self.config
    }

    /// Sets the `config` parameter: "" for none, else a setup file, absolute or relative to the FMU's
    /// resources folder, read and checked now. Returns the file read.
    pub fn set_config(
        &mut self,
        v: &str,
        resources: Option<&Path>,
    ) -> Result<Option<PathBuf>, FmuError> {
        if v.is_empty() {
            self.file = None;
            self.config.clear();
            return Ok(None);
        }
        let p = Path::new(v);
        let path = if p.is_absolute() {
            p.to_path_buf()
        } else {
            resources
                .ok_or_else(|| FmuError::ConfigRelative(v.to_owned()))?
                .join(p)
        };
        let text = files::read_text_file(&path).map_err(|source| FmuError::ConfigUnreadable {
            path: path.clone(),
            source,
        })?;
        let origin = path.display().to_string();
        let file = SetupFile::parse::<NoTable, NoTable>(&text, &origin, path.parent())?;
        self.file = Some(file);
        self.config = v.to_owned();
        Ok(Some(path))
    }

    /// `fmi2Set*` of a payload parameter: the first one set puts the load in force (the setup file's
    /// `[model.payload]`, else the model file's `[payload]`, else none) under `model.payload`, so that each
    /// parameter replaces only its part of that load.
    pub fn set_payload(
        &mut self,
        key: Key,
        value: f64,
        resources: Option<&Path>,
    ) -> Result<(), FmuError> {
        if self.set.get("model.payload").is_none() {
            let setup = self.setup()?;
            let base = setup.payload_in_force(&*self.nominal(&setup, resources)?);
            self.set.set_serialized("model.payload", &base)?;
        }
        self.set(key, value)
    }

    /// `fmi2Set*` of a parameter: an override of its setup key.
    pub fn set(&mut self, key: Key, value: impl Into<Value>) -> Result<(), FmuError> {
        let k = setup_key(key).ok_or_else(|| FmuError::read_only(key))?;
        self.set.set(k, value);
        Ok(())
    }

    /// The setup in force. A circle parameter set overrides the centre or radius of the path: the file's
    /// circle, or the paper's when the file has no path (materialised as an override before the circle
    /// parameters, so that they win); a path that is not a circle is an error.
    pub fn setup(&self) -> Result<Setup, FmuError> {
        let file = self.file.as_ref();
        let keys = CIRCLE.map(setup_key);
        if !keys.iter().flatten().any(|k| self.set.get(k).is_some()) {
            return Ok(Setup::build(file, &self.set)?);
        }
        let base = match file.and_then(|f| f.get("path")) {
            None => Some(paper::circle()),
            // Checked when the file was read.
            Some(v) => v.clone().try_into::<PathDescription>().ok(),
        };
        let Some(circle @ PathDescription::Circle { .. }) = base else {
            return Err(FmuError::NotACircle);
        };
        let mut o = self.set.clone();
        o.set_serialized("path", &circle)?;
        for k in keys.iter().flatten() {
            if let Some(v) = self.set.get(k) {
                o.set(k, v.clone());
            }
        }
        Ok(Setup::build(file, &o)?)
    }

    /// The nominal robot of a setup: its `[model] file`, else `resources/panda.toml`, else the bundled
    /// Panda (read once per model file).
    pub fn nominal(
        &mut self,
        setup: &Setup,
        resources: Option<&Path>,
    ) -> Result<Arc<Model>, FmuError> {
        if let Some((f, m)) = &self.nominal {
            if *f == setup.model.file {
                return Ok(m.clone());
            }
        }
        let m = Arc::new(load_nominal(&setup.model, resources)?);
        self.nominal = Some((setup.model.file.clone(), m.clone()));
        Ok(m)
    }

    /// The value in force of a parameter (a setup key of [`setup_key`]).
    fn value(&mut self, key: Key, resources: Option<&Path>) -> Result<Value, FmuError> {
        let k = setup_key(key).ok_or_else(|| FmuError::not_of_type(key, "setup"))?;
        let setup = self.setup()?;
        let mut controller = setup.controller.clone();
        controller.k_gamma = Some(controller.k_gamma());
        controller.k_q = Some(controller.k_q());
        controller.d_q = Some(controller.d_q());
        controller.observer_gain = Some(controller.observer_gain());
        controller.identify_load = Some(controller.identify_load());
        let path = match setup.path() {
            c @ PathDescription::Circle { .. } => c,
            _ => paper::circle(),
        };
        let view = Value::try_from(InForce {
            model: &setup.model,
            path,
            controller,
        })?;
        match lookup(&view, k) {
            Some(v) => Ok(v.clone()),
            // Without `[model] tcp_offset`, the model file's.
            None if key == Key::TcpOffset => Ok(Value::Float(
                self.nominal(&setup, resources)?.description.tcp_offset,
            )),
            // Without `[model.payload]`, the model file's load (or none).
            None if is_payload(key) => {
                let load = setup.payload_in_force(&*self.nominal(&setup, resources)?);
                let doc = Value::try_from(load)?;
                lookup(&doc, k.strip_prefix("model.payload.").unwrap_or(k))
                    .cloned()
                    .ok_or(FmuError::NoValue { key: k, ty: "Real" })
            }
            None => Err(FmuError::NoValue { key: k, ty: "any" }),
        }
    }

    pub fn real(&mut self, key: Key, resources: Option<&Path>) -> Result<f64, FmuError> {
        match self.value(key, resources)? {
            Value::Float(x) => Ok(x),
            Value::Integer(i) => Ok(i as f64),
            _ => Err(no_value(key, "Real")),
        }
    }

    pub fn integer(&mut self, key: Key, resources: Option<&Path>) -> Result<i32, FmuError> {
        match self.value(key, resources)? {
            Value::Integer(i) => i32::try_from(i).map_err(|_| no_value(key, "Integer")),
            _ => Err(no_value(key, "Integer")),
        }
    }

    pub fn string(&mut self, key: Key, resources: Option<&Path>) -> Result<String, FmuError> {
        match self.value(key, resources)? {
            Value::String(s) => Ok(s),
            _ => Err(no_value(key, "String")),
        }
    }

    pub fn boolean(&mut self, key: Key, resources: Option<&Path>) -> Result<bool, FmuError> {
        match self.value(key, resources)? {
            Value::Boolean(b) => Ok(b),
            _ => Err(no_value(key, "Boolean")),
        }
    }
}

fn no_value(key: Key, ty: &'static str) -> FmuError {
    FmuError::NoValue {
        key: setup_key(key).unwrap_or("(none)"),
        ty,
    }
}

/// The value at a dotted key (`controller.k_gamma`, `path.center.2`) of a document.
fn lookup<'a>(doc: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(doc, |here, part| match here {
        Value::Table(t) => t.get(part),
        Value::Array(a) => a.get(part.parse::<usize>().ok()?),
        _ => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::variables::paper_circle;

    #[test]
    fn set_values_win_over_the_file_which_wins_over_the_defaults() {
        let dir = std::env::temp_dir().join(format!("tspvc-fmu-params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = |name: &str, text: &str| {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            p.to_string_lossy().into_owned()
        };
        let f = file(
            "s.toml",
            "[controller]\ncontroller = 1\nalpha = 30.0\n[model]\nlength_scale = 1.02\n\
             [path]\ntype = \"circle\"\nradius = 0.15\n",
        );
        let mut p = Parameters::default();
        assert_eq!(p.set_config(&f, None).unwrap(), Some(PathBuf::from(&f)));
        p.set(Key::Alpha, 25.0).unwrap();
        p.set(Key::CircleCenter(2), 0.5).unwrap();
        assert_eq!(p.real(Key::Alpha, None).unwrap(), 25.0);
        assert_eq!(p.integer(Key::Controller, None).unwrap(), 1);
        // k_gamma of the file's controller, the paper's: neither set nor in the file.
        let c1 = tspvc_controller::config::Nullspace::Equilibrium;
        assert_eq!(
            p.real(Key::KGamma, None).unwrap(),
            paper::k_gamma(c1, false)
        );
        assert_eq!(p.real(Key::ModelLengthScale, None).unwrap(), 1.02);
        assert_eq!(p.real(Key::CircleRadius, None).unwrap(), 0.15);
        assert_eq!(p.real(Key::CircleCenter(2), None).unwrap(), 0.5);
        let (center, _) = paper_circle();
        assert_eq!(p.real(Key::CircleCenter(0), None).unwrap(), center[0]);
        assert_eq!(
            p.real(Key::TcpOffset, None).unwrap(),
            Model::panda().description.tcp_offset
        );
        assert!(p.boolean(Key::Pvc, None).unwrap());
        // The file's own circle stays, but for the parameter set.
        match p.setup().unwrap().path() {
            PathDescription::Circle { center, radius, .. } => {
                assert_eq!((center[2], radius), (0.5, 0.15));
            }
            other => panic!("{other:?}"),
        }
        // Without a file: the paper's circle with the parameter.
        p.set_config("", None).unwrap();
        assert_eq!(p.real(Key::CircleRadius, None).unwrap(), paper_circle().1);
        assert_eq!(p.real(Key::CircleCenter(2), None).unwrap(), 0.5);
        // A file whose path is a line, with a circle parameter set.
        let line = file(
            "line.toml",
            "[path]\ntype = \"line\"\nfrom = [0.4, -0.1, 0.4]\nto = [0.4, 0.1, 0.4]\n",
        );
        p.set_config(&line, None).unwrap();
        assert!(matches!(p.setup(), Err(FmuError::NotACircle)));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn lookups_follow_tables_and_arrays() {
        let doc: Value = "a = { b = [1, 2.5] }"
            .parse::<toml::Table>()
            .unwrap()
            .into();
        assert_eq!(lookup(&doc, "a.b.1"), Some(&Value::Float(2.5)));
        assert_eq!(lookup(&doc, "a.b.2"), None);
        assert_eq!(lookup(&doc, "a.c"), None);
        assert_eq!(lookup(&doc, "a.b.1.x"), None);
    }
}
