//! Unpacking an `.fmu` (a zip archive) and the `file:` URI of its resources.

use crate::error::HostError;
use std::path::Path;

/// Percent-encodes a path into a `file:///` URI (what `pathlib.Path.as_uri()` does).
pub fn file_uri(p: &Path) -> String {
    let mut s = String::from("file://");
    for &b in p.to_string_lossy().as_bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~".contains(&b) {
            s.push(b as char);
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    s
}

/// Unpacks the archive `fmu` into `dir`; entries that would leave `dir` are refused.
pub(crate) fn unzip(fmu: &Path, dir: &Path) -> Result<(), HostError> {
    let zip_err = |source| HostError::Zip {
        path: fmu.to_path_buf(),
        source,
    };
    let io_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| HostError::Io { path, source }
    };
    let f = std::fs::File::open(fmu).map_err(io_err(fmu))?;
    let mut z = zip::ZipArchive::new(f).map_err(zip_err)?;
    for i in 0..z.len() {
        let mut entry = z.by_index(i).map_err(zip_err)?;
        let Some(rel) = entry.enclosed_name() else {
            return Err(HostError::UnsafeEntry {
                path: fmu.to_path_buf(),
                name: entry.name().map(|n| n.into_owned()).unwrap_or_default(),
            });
        };
        let out = dir.join(rel);
        if entry.is_dir() {
            std::fs::create_dir_all(&out).map_err(io_err(&out))?;
            continue;
        }
        if let Some(p) = out.parent() {
            std::fs::create_dir_all(p).map_err(io_err(p))?;
        }
        let mut o = std::fs::File::create(&out).map_err(io_err(&out))?;
        std::io::copy(&mut entry, &mut o).map_err(io_err(&out))?;
    }
    Ok(())
}
