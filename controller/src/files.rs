//! The library's only file system access: reading a model file, a payload file, a path file or a setup file. Everything else
//! in the crate is maths on values; callers that have no files (an FMU with its resources, a test) use the
//! `from_toml_str` functions these wrap.

use crate::model::urdf::{UrdfOptions, UrdfOverlay};
use crate::model::{Model, ModelError, PayloadDescription};
use crate::path::{PathDescription, PathError};
use crate::setup::{SetupError, SetupFile};
use serde::de::DeserializeOwned;
use std::path::Path;

/// Reads and checks a model file: a robot's URDF (`.urdf`; the chain from its root link to the end of its
/// moving joints, [`crate::model::urdf`]), a TOML file with a `urdf` key (a URDF and what it lacks,
/// [`UrdfOverlay`]) or the project's TOML model file.
pub fn read_model(path: impl AsRef<Path>) -> Result<Model, ModelError> {
    let is_urdf = path
        .as_ref()
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"));
    let folder = path.as_ref().parent().map(Path::to_path_buf);
    let (file, text) = read_text(path, |file, source| ModelError::Io { file, source })?;
    if is_urdf {
        Model::from_urdf_str(&text, &file, &UrdfOptions::default())
    } else if UrdfOverlay::is_overlay(&text) {
        // A model file for a URDF: the URDF relative to it, then what the file adds.
        let overlay = UrdfOverlay::from_toml_str(&text, &file)?;
        let urdf = folder.unwrap_or_default().join(&overlay.urdf);
        let (urdf_file, urdf_text) =
            read_text(&urdf, |file, source| ModelError::Io { file, source })?;
        Model::from_description(overlay.apply(&urdf_text, &urdf_file, &file)?, &file)
    } else {
        Model::from_toml_str(&text, &file)
    }
}

/// Reads and checks a TOML file with a `[payload]` table (an end-effector load, e.g. `franka_hand.toml`).
pub fn read_payload(path: impl AsRef<Path>) -> Result<PayloadDescription, ModelError> {
    let (file, text) = read_text(path, |file, source| ModelError::LoadIo { file, source })?;
    PayloadDescription::from_toml_str(&text, &file)
}

/// The nominal robot of a setup: the model file when given, else the bundled Panda.
pub fn read_model_or_panda(file: Option<&Path>) -> Result<Model, ModelError> {
    match file {
        Some(f) => read_model(f),
        None => Ok(Model::panda()),
    }
}

/// Reads a TOML file with a `[path]` table.
pub fn read_path(path: impl AsRef<Path>) -> Result<PathDescription, PathError> {
    let (file, text) = read_text(path, |file, source| PathError::Io { file, source })?;
    PathDescription::from_toml_str(&text, &file)
}

/// Reads and checks a setup file as the setup of `Setup<P, R>`; a relative `[model] file` in it is relative
/// to the file's folder.
pub fn read_setup<P, R>(path: impl AsRef<Path>) -> Result<SetupFile, SetupError>
where
    P: DeserializeOwned + Default,
    R: DeserializeOwned + Default,
{
    let path = path.as_ref();
    let (origin, text) = read_text(path, |origin, e| SetupError::File {
        origin,
        message: format!("cannot read it: {e}"),
    })?;
    SetupFile::parse::<P, R>(
        &text,
        &origin,
        Some(path.parent().unwrap_or(Path::new("."))),
    )
}

/// The name of a file as the errors show it (`path.display()`) and its text; a read that fails is
/// `err(name, the io error)`.
fn read_text<E>(
    path: impl AsRef<Path>,
    err: impl FnOnce(String, std::io::Error) -> E,
) -> Result<(String, String), E> {
    let path = path.as_ref();
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((file, text)),
        Err(e) => Err(err(file, e)),
    }
}
