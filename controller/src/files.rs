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
    read_model_with(path, &UrdfOptions::default())
}

/// [`read_model`] with what to take from a URDF (`opts`; for a TOML file for a URDF, each option given
/// replaces the file's). Options for a TOML model file are an error naming them.
pub fn read_model_with(path: impl AsRef<Path>, opts: &UrdfOptions) -> Result<Model, ModelError> {
    let is_urdf = path
        .as_ref()
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"));
    let folder = path.as_ref().parent().map(Path::to_path_buf);
    let (file, text) = read_text(path, |file, source| ModelError::Io { file, source })?;
    if is_urdf {
        Model::from_urdf_str(&text, &file, opts)
    } else if UrdfOverlay::is_overlay(&text) {
        // A model file for a URDF: the URDF relative to it, then what the file adds.
        let mut overlay = UrdfOverlay::from_toml_str(&text, &file)?;
        overlay.tip_link = opts.tip_link.clone().or(overlay.tip_link);
        overlay.tcp_frame = opts.tcp_frame.clone().or(overlay.tcp_frame);
        let urdf = folder.unwrap_or_default().join(&overlay.urdf);
        let (urdf_file, urdf_text) =
            read_text(&urdf, |file, source| ModelError::Io { file, source })?;
        Model::from_description(overlay.apply(&urdf_text, &urdf_file, &file)?, &file)
    } else if *opts != UrdfOptions::default() {
        Err(ModelError::Invalid {
            file,
            field: if opts.tip_link.is_some() {
                "tip_link"
            } else {
                "tcp_frame"
            }
            .into(),
            message: "is for a URDF model file; this one is a TOML model file".into(),
        })
    } else {
        Model::from_toml_str(&text, &file)
    }
}

/// The nominal robot of a setup's `[model]` table: its file with its URDF options, else the bundled Panda
/// (URDF options without a file are an error).
pub fn read_nominal(section: &crate::setup::ModelSection) -> Result<Model, ModelError> {
    let opts = section.urdf_options();
    match &section.file {
        Some(f) => read_model_with(f, &opts),
        None if opts != UrdfOptions::default() => Err(ModelError::Invalid {
            file: "<setup>".into(),
            field: "model.tip_link / model.tcp_frame".into(),
            message: "need a URDF model file (model.file, --model)".into(),
        }),
        None => Ok(Model::panda()),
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
