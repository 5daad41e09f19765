//! `tspvc-bridge certs`: a throwaway certificate authority and one certificate per role (plant, controller,
//! recorder, observer) for the nodes' mutual TLS (`--tls DIR`, docs/security.md). The common name of each
//! certificate is its role's name: the access control recognises the peers by it.
//!
//! This is a test CA for a lab: its key lies beside the certificates it signed, and nothing revokes a
//! certificate. A site with its own PKI issues the same files (same names, CN = role) from it instead.

use crate::error::NodeError;
use rcgen::{
    BasicConstraints, CertificateParams, CertifiedIssuer, DnType, ExtendedKeyUsagePurpose, IsCa,
    KeyPair, KeyUsagePurpose,
};
use std::io::Write;
use std::net::IpAddr;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The CA's certificate: every node trusts it (`root_ca_certificate`).
pub const CA_FILE: &str = "ca.pem";
/// The CA's private key: only needed to sign more certificates; keep it off the nodes.
pub const CA_KEY_FILE: &str = "ca-key.pem";
/// The names every certificate carries besides `--host`.
pub const DEFAULT_HOSTS: [&str; 2] = ["localhost", "127.0.0.1"];
/// The common name of the CA.
const CA_NAME: &str = "tspvc test CA";
/// Validity starts this long before now, for clocks that differ a little between machines.
const BACKDATE_S: i64 = 3600;

/// Whose certificate a node presents; its common name is the role's name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TlsRole {
    /// Publishes the state, serves reset, applies commands.
    Plant,
    /// Commands the plant.
    Controller,
    /// Records everything (receives only).
    Recorder,
    /// Watches everything (receives only), e.g. a dashboard or a debugging session.
    Observer,
}

impl TlsRole {
    pub const ALL: [TlsRole; 4] = [
        TlsRole::Plant,
        TlsRole::Controller,
        TlsRole::Recorder,
        TlsRole::Observer,
    ];

    /// The certificate's common name, also the stem of its file names.
    pub fn name(self) -> &'static str {
        match self {
            TlsRole::Plant => "plant",
            TlsRole::Controller => "controller",
            TlsRole::Recorder => "recorder",
            TlsRole::Observer => "observer",
        }
    }

    /// `<role>.pem`.
    pub fn cert_file(self) -> String {
        format!("{}.pem", self.name())
    }

    /// `<role>-key.pem`.
    pub fn key_file(self) -> String {
        format!("{}-key.pem", self.name())
    }
}

/// The options of `tspvc-bridge certs`.
#[derive(Clone, Debug, clap::Args)]
pub struct CertsArgs {
    /// The folder to write ca.pem, ca-key.pem and <role>.pem, <role>-key.pem to (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Validity of the certificates, in days from now.
    #[arg(long, default_value_t = 365, value_parser = clap::value_parser!(u32).range(1..=36500))]
    pub days: u32,
    /// A further DNS name or IP address of the nodes (repeatable): every certificate names localhost,
    /// 127.0.0.1 and these. Give each address that an endpoint names (tls/HOST:PORT).
    #[arg(long = "host", value_name = "NAME_OR_IP")]
    pub hosts: Vec<String>,
    /// Overwrite files of an earlier run in DIR.
    #[arg(long)]
    pub force: bool,
}

/// One file written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Written {
    pub path: PathBuf,
    pub what: String,
    pub private: bool,
}

/// A DNS name (letters, digits, '-', '.', a leading "*." wildcard) or an IP address.
fn check_host(h: &str) -> Result<(), NodeError> {
    if h.parse::<IpAddr>().is_ok() {
        return Ok(());
    }
    let name = h.strip_prefix("*.").unwrap_or(h);
    let label_ok = |l: &str| {
        !l.is_empty()
            && l.len() <= 63
            && !l.starts_with('-')
            && !l.ends_with('-')
            && l.chars().all(|c| c.is_ascii_alphanumeric() || c == '-')
    };
    if name.len() > 253 || !name.split('.').all(label_ok) {
        return Err(NodeError::argument(format!(
            "--host {h:?}: not a DNS name or an IP address"
        )));
    }
    Ok(())
}

/// localhost, 127.0.0.1 and `hosts`, each once.
pub fn subject_names(hosts: &[String]) -> Result<Vec<String>, NodeError> {
    let mut names: Vec<String> = DEFAULT_HOSTS.iter().map(|s| (*s).to_owned()).collect();
    for h in hosts {
        check_host(h)?;
        if !names.iter().any(|n| n.eq_ignore_ascii_case(h)) {
            names.push(h.clone());
        }
    }
    Ok(names)
}

fn cert_error(what: impl Into<String>) -> impl FnOnce(rcgen::Error) -> NodeError {
    let what = what.into();
    move |source| NodeError::Certificate { what, source }
}

/// Not before (now less an hour) and not after (now plus `days`).
fn validity(days: u32) -> Result<(time::OffsetDateTime, time::OffsetDateTime), NodeError> {
    let now = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_err(|e| NodeError::Internal(format!("the system clock is before 1970: {e}")))?;
    let now = i64::try_from(now.as_secs())
        .map_err(|_| NodeError::Internal("the system clock is out of range".into()))?;
    let at = |t: i64| {
        time::OffsetDateTime::from_unix_timestamp(t)
            .map_err(|e| NodeError::Internal(format!("certificate validity: {e}")))
    };
    Ok((at(now - BACKDATE_S)?, at(now + i64::from(days) * 86_400)?))
}

/// The PEM texts of one run: `(file name, description, is a private key, text)`.
type Pems = Vec<(String, String, bool, String)>;

/// Makes the CA and the four role certificates (nothing written).
fn make(days: u32, names: &[String]) -> Result<Pems, NodeError> {
    let (not_before, not_after) = validity(days)?;
    let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(cert_error("the CA"))?;
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.distinguished_name.push(DnType::CommonName, CA_NAME);
    ca.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    ca.not_before = not_before;
    ca.not_after = not_after;
    let ca_key = KeyPair::generate().map_err(cert_error("the CA's key"))?;
    let ca_key_pem = ca_key.serialize_pem();
    let issuer = CertifiedIssuer::self_signed(ca, ca_key).map_err(cert_error("the CA"))?;
    let mut out: Pems = vec![
        (
            CA_FILE.into(),
            format!("the CA's certificate (CN {CA_NAME}): every node trusts it"),
            false,
            issuer.pem(),
        ),
        (
            CA_KEY_FILE.into(),
            "the CA's key: signs certificates; keep it off the nodes".into(),
            true,
            ca_key_pem,
        ),
    ];
    for role in TlsRole::ALL {
        let what = format!("the {} certificate", role.name());
        let mut p = CertificateParams::new(names.to_vec()).map_err(cert_error(what.clone()))?;
        p.distinguished_name.push(DnType::CommonName, role.name());
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        p.use_authority_key_identifier_extension = true;
        p.not_before = not_before;
        p.not_after = not_after;
        let key = KeyPair::generate().map_err(cert_error(format!("the {} key", role.name())))?;
        let cert = p.signed_by(&key, &issuer).map_err(cert_error(what))?;
        out.push((
            role.cert_file(),
            format!("certificate of the {0} (CN {0})", role.name()),
            false,
            cert.pem(),
        ));
        out.push((
            role.key_file(),
            format!("private key of the {}", role.name()),
            true,
            key.serialize_pem(),
        ));
    }
    Ok(out)
}

/// Writes `text` to a new file `path` (mode 0600 when `private`, else 0644); an existing file is removed
/// first, so that the mode of a new key file is never wider than 0600.
fn write_new(path: &Path, text: &str, private: bool) -> Result<(), NodeError> {
    let what = || format!("writing {}", path.display());
    if path.exists() {
        std::fs::remove_file(path).map_err(NodeError::io(what()))?;
    }
    let mut o = std::fs::OpenOptions::new();
    o.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        o.mode(if private { 0o600 } else { 0o644 });
    }
    #[cfg(not(unix))]
    let _ = private;
    let mut f = o.open(path).map_err(NodeError::io(what()))?;
    f.write_all(text.as_bytes())
        .and_then(|()| f.sync_all())
        .map_err(NodeError::io(what()))
}

/// Makes and writes the files; refuses to replace existing ones without `force`.
pub fn run(a: &CertsArgs) -> Result<Vec<Written>, NodeError> {
    let names = subject_names(&a.hosts)?;
    let pems = make(a.days, &names)?;
    if !a.force {
        let existing: Vec<&str> = pems
            .iter()
            .map(|(f, ..)| f.as_str())
            .filter(|f| a.out.join(f).exists())
            .collect();
        if !existing.is_empty() {
            return Err(NodeError::argument(format!(
                "--out {}: {} of an earlier run in the way ({}); --force replaces them",
                a.out.display(),
                if existing.len() == 1 {
                    "a file"
                } else {
                    "files"
                },
                existing.join(", ")
            )));
        }
    }
    std::fs::create_dir_all(&a.out)
        .map_err(NodeError::io(format!("creating {}", a.out.display())))?;
    let mut written = Vec::with_capacity(pems.len());
    for (file, what, private, text) in pems {
        let path = a.out.join(file);
        write_new(&path, &text, private)?;
        written.push(Written {
            path,
            what,
            private,
        });
    }
    Ok(written)
}

/// What `run` wrote, for the terminal.
pub fn print(a: &CertsArgs, written: &[Written]) {
    for w in written {
        let mode = if w.private { " (mode 0600)" } else { "" };
        println!("{}  {}{mode}", w.path.display(), w.what);
    }
    let names = subject_names(&a.hosts).unwrap_or_default();
    println!(
        "names in every certificate: {}; valid {} days. Each node needs ca.pem and its role's two files \
         (tspvc-bridge <node> --tls DIR).",
        names.join(", "),
        a.days
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts_are_checked_and_deduplicated() {
        let n =
            subject_names(&["LOCALHOST".into(), "10.0.0.2".into(), "arm-1.lab".into()]).unwrap();
        assert_eq!(n, ["localhost", "127.0.0.1", "10.0.0.2", "arm-1.lab"]);
        assert!(subject_names(&["*.lab.example".into(), "fe80::1".into()]).is_ok());
        for bad in ["", "a b", "x/y", "-a.b", "a..b", "ü.de"] {
            let e = subject_names(&[bad.into()]).unwrap_err().to_string();
            assert!(e.contains("--host"), "{bad}: {e}");
        }
    }
}
