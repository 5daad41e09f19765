//! An FMU, unpacked and loaded: its model description, its variables by name, and the 34 functions of its
//! shared object.

use crate::api::{Api, Vr};
use crate::archive::{file_uri, unzip};
use crate::description::{attr_of, parse_variables, Var};
use crate::error::HostError;
use crate::instance::{Instance, Instantiate, LogRecord};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// What an [`Fmu`] shares with its instances: they keep it (and so the shared object) alive.
pub(crate) struct Loaded {
    pub(crate) dir: PathBuf,
    pub(crate) model_description: String,
    pub(crate) guid: String,
    pub(crate) model_identifier: String,
    pub(crate) vars: Vec<Var>,
    by_name: HashMap<String, usize>,
    pub(crate) api: Api,
    /// The folder is a temporary unpacking of ours, removed on drop (never a folder the caller gave).
    unpacked: bool,
    /// Dropped last: the function pointers of `api` point into it.
    _lib: libloading::Library,
}

impl Drop for Loaded {
    fn drop(&mut self) {
        if self.unpacked {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// An unpacked and loaded FMU. Cloning it is cheap (the loaded library is shared); instances keep it alive.
///
/// Loading runs the shared object's initialisers and every call runs its code in this process: an FMU is
/// trusted code by the design of FMI, as a library is. Everything else is checked: a function that does not
/// resolve, a model description without what the importer needs, a variable that is not there.
#[derive(Clone)]
pub struct Fmu {
    pub(crate) inner: Arc<Loaded>,
}

impl std::fmt::Debug for Fmu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fmu")
            .field("model_identifier", &self.inner.model_identifier)
            .field("dir", &self.inner.dir)
            .finish_non_exhaustive()
    }
}

static UNPACKED: AtomicUsize = AtomicUsize::new(0);

impl Fmu {
    /// Loads an `.fmu` file (unpacked into a temporary folder) or an unpacked FMU folder.
    pub fn open(path: &Path) -> Result<Fmu, HostError> {
        if path.is_dir() {
            Self::load_unpacked(path.to_path_buf())
        } else if path.is_file() {
            Self::load(path)
        } else {
            Err(HostError::NotFound {
                path: path.to_path_buf(),
            })
        }
    }

    /// Unpacks `fmu` into a fresh folder under the system's temporary folder and loads it; every one of the
    /// 34 functions must resolve. The folder is removed when the last handle (or instance) is dropped.
    pub fn load(fmu: &Path) -> Result<Fmu, HostError> {
        let n = UNPACKED.fetch_add(1, Ordering::SeqCst);
        let dir = std::env::temp_dir().join(format!(
            "tspvc-fmu-host-{}-{n}-{}",
            std::process::id(),
            fmu.file_stem().unwrap_or_default().to_string_lossy()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|source| HostError::Io {
            path: dir.clone(),
            source,
        })?;
        match unzip(fmu, &dir).and_then(|()| Self::load_dir(dir.clone(), true)) {
            Ok(f) => Ok(f),
            Err(e) => {
                let _ = std::fs::remove_dir_all(&dir);
                Err(e)
            }
        }
    }

    /// Loads an unpacked FMU folder (left in place on drop).
    pub fn load_unpacked(dir: PathBuf) -> Result<Fmu, HostError> {
        Self::load_dir(dir, false)
    }

    fn load_dir(dir: PathBuf, unpacked: bool) -> Result<Fmu, HostError> {
        let md_path = dir.join("modelDescription.xml");
        let md = std::fs::read_to_string(&md_path).map_err(|source| HostError::Io {
            path: md_path.clone(),
            source,
        })?;
        let bad = |e: crate::description::DescriptionError| HostError::Description {
            path: md_path.clone(),
            message: e.0,
        };
        let guid = attr_of(&md, "fmiModelDescription", "guid").map_err(bad)?;
        let model_identifier = attr_of(&md, "CoSimulation", "modelIdentifier").map_err(bad)?;
        let vars = parse_variables(&md).map_err(bad)?;
        let so = dir
            .join("binaries/linux64")
            .join(format!("{model_identifier}.so"));
        // SAFETY: loading the FMU's shared object runs its initialisers; an FMU is trusted code by the
        // design of FMI (see the type's documentation). Nothing of ours runs before it returns.
        let lib = unsafe { libloading::Library::new(&so) }.map_err(|source| HostError::Dlopen {
            path: so.clone(),
            source,
        })?;
        let api = Api::resolve(&lib, &so)?;
        let by_name = vars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        Ok(Fmu {
            inner: Arc::new(Loaded {
                dir,
                model_description: md,
                guid,
                model_identifier,
                vars,
                by_name,
                api,
                unpacked,
                _lib: lib,
            }),
        })
    }

    /// The unpacked folder.
    pub fn dir(&self) -> &Path {
        &self.inner.dir
    }

    pub fn model_description(&self) -> &str {
        &self.inner.model_description
    }

    pub fn guid(&self) -> &str {
        &self.inner.guid
    }

    pub fn model_identifier(&self) -> &str {
        &self.inner.model_identifier
    }

    /// Every ScalarVariable, in the order of the model description.
    pub fn vars(&self) -> &[Var] {
        &self.inner.vars
    }

    /// The 34 functions (calling one directly is `unsafe`; the [`Instance`] methods are the checked way).
    pub fn api(&self) -> &Api {
        &self.inner.api
    }

    /// The variable `name`; None when the FMU has none of that name.
    pub fn find(&self, name: &str) -> Option<&Var> {
        self.inner.by_name.get(name).map(|&i| &self.inner.vars[i])
    }

    /// The variable `name`; an error naming it when the FMU has none.
    pub fn var(&self, name: &str) -> Result<&Var, HostError> {
        self.find(name).ok_or_else(|| HostError::NoVariable {
            model: self.inner.model_identifier.clone(),
            name: name.to_owned(),
        })
    }

    pub fn vr(&self, name: &str) -> Result<Vr, HostError> {
        Ok(self.var(name)?.vr)
    }

    /// The VRs of `name[1]` .. `name[n]`.
    pub fn vrs(&self, name: &str, n: usize) -> Result<Vec<Vr>, HostError> {
        (1..=n).map(|i| self.vr(&format!("{name}[{i}]"))).collect()
    }

    /// The VRs of `name[1]` .. `name[n]` when the FMU has all of them, None when it has none of them, an
    /// error naming the first missing one when it has only some.
    pub fn vrs_if_any(&self, name: &str, n: usize) -> Result<Option<Vec<Vr>>, HostError> {
        let found: Vec<Option<Vr>> = (1..=n)
            .map(|i| self.find(&format!("{name}[{i}]")).map(|v| v.vr))
            .collect();
        if found.iter().all(Option::is_none) {
            return Ok(None);
        }
        found
            .into_iter()
            .enumerate()
            .map(|(i, v)| {
                v.ok_or_else(|| HostError::MissingElement {
                    model: self.inner.model_identifier.clone(),
                    name: name.to_owned(),
                    index: i + 1,
                })
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    /// The `file:` URI of the unpacked `resources/` folder.
    pub fn resource_uri(&self) -> String {
        file_uri(&self.inner.dir.join("resources"))
    }

    /// An instance with the FMU's own GUID and resources; the error holds what the FMU logged.
    pub fn instantiate(&self, name: &str, logging_on: bool) -> Result<Instance, HostError> {
        let guid = self.inner.guid.clone();
        let uri = self.resource_uri();
        self.instantiate_with(name, 1, &guid, Some(&uri), logging_on)
            .map_err(|logs| {
                let texts: Vec<String> = logs.into_iter().map(|r| r.text).collect();
                HostError::Instantiate {
                    model: self.inner.model_identifier.clone(),
                    reason: if texts.is_empty() {
                        "(nothing logged)".to_string()
                    } else {
                        texts.join("; ")
                    },
                }
            })
    }

    /// `fmi2Instantiate` with the given arguments (the tests pass wrong ones on purpose); Err holds the
    /// messages logged when it returned NULL.
    pub fn instantiate_with(
        &self,
        name: &str,
        fmu_type: i32,
        guid: &str,
        resource_uri: Option<&str>,
        logging_on: bool,
    ) -> Result<Instance, Vec<LogRecord>> {
        let args = Instantiate {
            name,
            fmu_type,
            guid,
            resource_uri,
            logging_on,
        };
        Instance::new(self.clone(), args)
    }
}
