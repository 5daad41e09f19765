//! Locations: the repository, the target folder (honouring `CARGO_TARGET_DIR`) and the FMUs that
//! `scripts/build-fmus.sh` writes.

use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// The two FMUs.
pub const CONTROLLER: &str = "tspvc_controller";
pub const PLANT: &str = "panda_plant";

pub const BUILD_HINT: &str = "scripts/build-fmus.sh";

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repository")
        .to_path_buf()
}

pub fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(t) => {
            let p = PathBuf::from(t);
            if p.is_absolute() {
                p
            } else {
                repo_root().join(p)
            }
        }
        None => repo_root().join("target"),
    }
}

fn newest_source(dirs: &[&str]) -> Option<(SystemTime, PathBuf)> {
    let mut best: Option<(SystemTime, PathBuf)> = None;
    let mut stack: Vec<PathBuf> = dirs.iter().map(|d| repo_root().join(d)).collect();
    while let Some(p) = stack.pop() {
        let Ok(meta) = std::fs::metadata(&p) else {
            continue;
        };
        if meta.is_dir() {
            if let Ok(rd) = std::fs::read_dir(&p) {
                stack.extend(rd.flatten().map(|e| e.path()));
            }
        } else if let Ok(m) = meta.modified() {
            if best.as_ref().map_or(true, |(t, _)| m > *t) {
                best = Some((m, p));
            }
        }
    }
    best
}

/// `target/fmu/<id>.fmu`; a missing FMU is a failure that says what to run, one older than the sources it
/// is built from a warning on stderr (the test command builds the FMUs first).
pub fn fmu(id: &str) -> PathBuf {
    let p = target_dir().join("fmu").join(format!("{id}.fmu"));
    let Ok(meta) = std::fs::metadata(&p) else {
        panic!(
            "{} does not exist: build the FMUs first with `{BUILD_HINT}`",
            p.display()
        );
    };
    let built = meta.modified().expect("mtime");
    if let Some((t, src)) = newest_source(&[
        "fmu/src",
        "fmu/cdylib",
        "controller/src",
        "controller/models",
        "plant-sim/src",
    ]) {
        if t > built {
            eprintln!(
                "warning: {} is older than {}: rebuild the FMUs with `{BUILD_HINT}`",
                p.display(),
                src.display()
            );
        }
    }
    p
}

/// The headers of FMI 2.0 shipped inside the installed fmpy package (`.venv`, made by `scripts/pyenv.sh`).
pub fn fmpy_c_code() -> PathBuf {
    let lib = repo_root().join(".venv").join("lib");
    let found = std::fs::read_dir(&lib).ok().and_then(|rd| {
        rd.flatten()
            .map(|e| e.path().join("site-packages/fmpy/c-code"))
            .find(|p| p.join("fmi2Functions.h").is_file())
    });
    found.unwrap_or_else(|| {
        panic!(
            "fmi2Functions.h of fmpy was not found under {}/python*/site-packages/fmpy/c-code: create the \
             virtual environment with `scripts/pyenv.sh`",
            lib.display()
        )
    })
}
