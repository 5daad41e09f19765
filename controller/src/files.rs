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

/// The largest file the readers take (bytes): far beyond any model, URDF, path or setup file, and a bound
/// on what a special file (`/dev/zero`, a pipe) can make a reader hold.
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// The text of the file at `path`, of at most [`MAX_FILE_BYTES`]; a larger file (or an endless one) is an
/// error of kind `InvalidData` that says so, as is one that is not UTF-8.
pub fn read_text_file(path: &Path) -> std::io::Result<String> {
    use std::io::{Error, ErrorKind, Read};
    let mut bytes = Vec::new();
    std::fs::File::open(path)?
        .take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)?;
    // The size first: a cut through a multi-byte character at the limit is not the file's fault.
    if bytes.len() as u64 > MAX_FILE_BYTES {
        let msg = format!("larger than {} MiB", MAX_FILE_BYTES >> 20);
        return Err(Error::new(ErrorKind::InvalidData, msg));
    }
    String::from_utf8(bytes).map_err(|e| Error::new(ErrorKind::InvalidData, e))
}

/// The name of a file as the errors show it (`path.display()`) and its text; a read that fails is
/// `err(name, the io error)`.
fn read_text<E>(
    path: impl AsRef<Path>,
    err: impl FnOnce(String, std::io::Error) -> E,
) -> Result<(String, String), E> {
    let path = path.as_ref();
    let file = path.display().to_string();
    match read_text_file(path) {
        Ok(text) => Ok((file, text)),
        Err(e) => Err(err(file, e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An endless file (`/dev/zero`) and an oversized one are refused with a size error, not read to the
    /// end of memory; a file at the limit is read.
    #[test]
    fn a_file_beyond_the_size_limit_is_an_error() {
        if Path::new("/dev/zero").exists() {
            let e = read_text_file(Path::new("/dev/zero")).unwrap_err();
            assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
            assert!(e.to_string().contains("larger than 16 MiB"), "{e}");
            let e = read_setup::<crate::setup::NoTable, crate::setup::NoTable>("/dev/zero")
                .unwrap_err()
                .to_string();
            assert!(e.contains("/dev/zero") && e.contains("larger than"), "{e}");
        }
        let dir = std::env::temp_dir().join(format!("tspvc-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let at_limit = dir.join("at_limit.toml");
        std::fs::write(&at_limit, vec![b'#'; MAX_FILE_BYTES as usize]).unwrap();
        assert_eq!(
            read_text_file(&at_limit).unwrap().len() as u64,
            MAX_FILE_BYTES
        );
        let latin1 = dir.join("latin1.toml");
        std::fs::write(&latin1, b"name = \"caf\xe9\"\n").unwrap();
        let e = read_text_file(&latin1).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("utf-8"), "{e}");
        let over = dir.join("over.toml");
        std::fs::write(&over, vec![b'#'; MAX_FILE_BYTES as usize + 1]).unwrap();
        let e = read_path(&over).unwrap_err();
        let cause = std::error::Error::source(&e).map(|c| c.to_string());
        assert!(e.to_string().contains("over.toml"), "{e}");
        assert_eq!(cause.as_deref(), Some("larger than 16 MiB"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
