//! `fmuResourceLocation`: an RFC 3986 / RFC 8089 `file:` URI of the unpacked `resources/` folder.
//!
//! Accepted: `file:///abs/path`, `file://localhost/abs/path`, `file:/abs/path`, with percent-encoded bytes
//! (`%20`, UTF-8 sequences) anywhere in the path; the scheme is case-insensitive. Rejected, with the
//! reason: another scheme, a host other than `localhost`, a relative path, a query or fragment, a bad
//! percent escape.

use crate::error::FmuError;
use std::path::PathBuf;

/// The folder a `file:` URI names; [`FmuError::ResourceUri`] with the reason when it names none.
pub fn file_uri_to_path(uri: &str) -> Result<PathBuf, FmuError> {
    let bad = |why: &str| FmuError::ResourceUri {
        uri: uri.to_owned(),
        why: why.to_owned(),
    };
    let Some(colon) = uri.find(':') else {
        return Err(bad("not a URI (expected file:///...)"));
    };
    let (scheme, rest) = (&uri[..colon], &uri[colon + 1..]);
    if !scheme.eq_ignore_ascii_case("file") {
        return Err(bad(&format!(
            "scheme \"{scheme}\" is not supported (only file:)"
        )));
    }
    if rest.contains('?') || rest.contains('#') {
        return Err(bad("a query or fragment is not allowed in a file URI"));
    }
    let path = if let Some(after) = rest.strip_prefix("//") {
        // Authority up to the next '/'.
        let slash = after.find('/').unwrap_or(after.len());
        let host = &after[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(bad(&format!(
                "host \"{host}\" is not local (only file:///path or file://localhost/path)"
            )));
        }
        &after[slash..]
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(bad("the path must be absolute"));
    }
    let bytes = percent_decode(path).map_err(|i| {
        bad(&format!(
            "bad percent escape at byte {i} (expected %XX with two hex digits)"
        ))
    })?;
    Ok(bytes_to_path(bytes))
}

/// The bytes of a percent-encoded path; the error is the position of a bad escape.
fn percent_decode(s: &str) -> Result<Vec<u8>, usize> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = |c: u8| (c as char).to_digit(16);
            match (
                b.get(i + 1).and_then(|&c| hex(c)),
                b.get(i + 2).and_then(|&c| hex(c)),
            ) {
                (Some(h), Some(l)) => {
                    out.push((h * 16 + l) as u8);
                    i += 3;
                }
                _ => return Err(i),
            }
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Ok(out)
}

#[cfg(unix)]
fn bytes_to_path(bytes: Vec<u8>) -> PathBuf {
    use std::os::unix::ffi::OsStringExt;
    PathBuf::from(std::ffi::OsString::from_vec(bytes))
}

#[cfg(not(unix))]
fn bytes_to_path(bytes: Vec<u8>) -> PathBuf {
    PathBuf::from(String::from_utf8_lossy(&bytes).into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepted_forms() {
        let p = |s: &str| file_uri_to_path(s).unwrap();
        assert_eq!(
            p("file:///tmp/x/resources"),
            PathBuf::from("/tmp/x/resources")
        );
        assert_eq!(
            p("file:/tmp/x/resources"),
            PathBuf::from("/tmp/x/resources")
        );
        assert_eq!(p("file://localhost/tmp/x"), PathBuf::from("/tmp/x"));
        assert_eq!(p("FILE:///tmp/x/"), PathBuf::from("/tmp/x/"));
        assert_eq!(p("file:///tmp/a%20b/c"), PathBuf::from("/tmp/a b/c"));
        // UTF-8, percent-encoded as pathlib.Path.as_uri() does it.
        assert_eq!(p("file:///tmp/%C3%A4%7B1%7D"), PathBuf::from("/tmp/ä{1}"));
        assert_eq!(p("file:///tmp/%25"), PathBuf::from("/tmp/%"));
    }

    #[test]
    fn rejected_forms_name_the_reason() {
        let e = |s: &str| file_uri_to_path(s).unwrap_err().to_string();
        assert!(e("/tmp/x").contains("not a URI"));
        assert!(e("http://example.org/x").contains("scheme"));
        assert!(e("file://server/share").contains("not local"));
        assert!(e("file:relative/x").contains("absolute"));
        assert!(e("file:///tmp/%2").contains("percent"));
        assert!(e("file:///tmp/%zz").contains("percent"));
        assert!(e("file:///tmp/x?y=1").contains("query"));
    }
}
