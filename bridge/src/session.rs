//! Opening the zenoh session of a node: peer mode, explicit TCP endpoints, loopback only by default,
//! multicast scouting always off. A `--zenoh-config` file (JSON5, zenoh's own format) is the base for anything
//! else zenoh supports; `--listen`/`--connect` override its endpoints.
//!
//! `--tls DIR` secures the session (docs/security.md): TLS links only, mutual authentication with the
//! certificates of `tspvc-bridge certs` in DIR (the node's role picks its certificate), and the access
//! control of bridge/acl/tspvc.json5 (compiled in; `--acl FILE` replaces it).

use crate::certs::{TlsRole, CA_FILE};
use crate::error::NodeError;
use std::path::{Path, PathBuf};
use zenoh::Wait;

/// The default endpoint of the plant (or gateway): nodes connect to it.
pub const DEFAULT_PLANT_ENDPOINT: &str = "tcp/127.0.0.1:7447";
/// Where the other nodes listen by default (a loopback port chosen by the OS), so that gossip can link them
/// into a mesh.
pub const DEFAULT_NODE_LISTEN: &str = "tcp/127.0.0.1:0";
/// The plant's default endpoint under `--tls`.
pub const DEFAULT_PLANT_ENDPOINT_TLS: &str = "tls/127.0.0.1:7447";
/// Where the other nodes listen by default under `--tls`.
pub const DEFAULT_NODE_LISTEN_TLS: &str = "tls/127.0.0.1:0";
/// The access control every node applies under `--tls` unless `--acl` names another file.
pub const BUILTIN_ACL: &str = include_str!("../acl/tspvc.json5");

/// The options every node takes.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct CommonArgs {
    /// Robot name: keys are tspvc/<robot>/...
    #[arg(long, default_value = "panda")]
    pub robot: String,
    /// Endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447. Default: the plant listens on
    /// tcp/127.0.0.1:7447, the other nodes on tcp/127.0.0.1:0 (tls/ under --tls).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Endpoint to connect to (repeatable). Default: the plant connects nowhere, the other nodes to
    /// tcp/127.0.0.1:7447 (tls/ under --tls).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A zenoh configuration file (JSON5) for anything else zenoh supports; --listen and --connect override its
    /// endpoints, and multicast scouting is always turned off.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Secure the session: TLS links only (tls/HOST:PORT endpoints), mutual authentication with the CA and
    /// the role's certificate in DIR (made by `tspvc-bridge certs`: ca.pem, <role>.pem, <role>-key.pem), and
    /// the built-in access control (bridge/acl/tspvc.json5) unless --acl.
    #[arg(long, value_name = "DIR")]
    pub tls: Option<PathBuf>,
    /// Under --tls, present this role's certificate instead of the node's own (plant, controller or
    /// recorder), e.g. observer.
    #[arg(long, value_enum, value_name = "ROLE", requires = "tls")]
    pub tls_role: Option<TlsRole>,
    /// Access control from FILE (JSON5, the `access_control` block of zenoh's configuration) instead of the
    /// built-in one of --tls; also without --tls (for TLS set up by --zenoh-config).
    #[arg(long, value_name = "FILE")]
    pub acl: Option<PathBuf>,
}

/// The node's place in the default topology, and whose certificate it presents under `--tls`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Listens on the well-known endpoint.
    Plant,
    /// Connects to the plant.
    Controller,
    /// Connects to the plant.
    Recorder,
}

impl Role {
    /// The certificate of the role, unless `--tls-role` names another.
    pub fn tls_role(self) -> TlsRole {
        match self {
            Role::Plant => TlsRole::Plant,
            Role::Controller => TlsRole::Controller,
            Role::Recorder => TlsRole::Recorder,
        }
    }
}

fn json_list(v: &[String]) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "[]".into())
}

fn json_str(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

fn set(c: &mut zenoh::Config, key: &str, value: &str) -> Result<(), NodeError> {
    c.insert_json5(key, value)
        .map_err(|e| NodeError::argument(format!("zenoh configuration {key} = {value}: {e}")))
}

/// Every string in a JSON value (an endpoint list, or one per mode).
fn strings(v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::String(s) => out.push(s.clone()),
        serde_json::Value::Array(a) => a.iter().for_each(|x| strings(x, out)),
        serde_json::Value::Object(o) => o.values().for_each(|x| strings(x, out)),
        _ => {}
    }
}

/// Under `--tls`: every endpoint `key` (listen/endpoints, connect/endpoints) is tls/; `source` names where
/// they came from.
fn check_tls_endpoints(c: &zenoh::Config, key: &str, source: &str) -> Result<(), NodeError> {
    let text = c.get_json(key).unwrap_or_default();
    let mut eps = Vec::new();
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) {
        strings(&v, &mut eps);
    }
    match eps.iter().find(|e| !e.starts_with("tls/")) {
        Some(e) => Err(NodeError::argument(format!(
            "{source} {e}: under --tls every endpoint is tls/HOST:PORT"
        ))),
        None => Ok(()),
    }
}

/// Warns when a private key file is readable by others than its owner.
fn warn_if_exposed(key: &Path) {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        if let Ok(m) = std::fs::metadata(key) {
            if m.permissions().mode() & 0o077 != 0 {
                eprintln!(
                    "tspvc-bridge: warning: {} is readable by other users (chmod 600 it)",
                    key.display()
                );
            }
        }
    }
    #[cfg(not(unix))]
    let _ = key;
}

/// TLS only, mutual authentication with the CA and `role`'s certificate in `dir`.
fn tls_settings(c: &mut zenoh::Config, dir: &Path, role: TlsRole) -> Result<(), NodeError> {
    let file = |name: &str| -> Result<String, NodeError> {
        let p = dir.join(name);
        if !p.is_file() {
            return Err(NodeError::argument(format!(
                "--tls {}: {} is missing (tspvc-bridge certs --out {} makes it)",
                dir.display(),
                p.display(),
                dir.display()
            )));
        }
        p.to_str().map(str::to_owned).ok_or_else(|| {
            NodeError::argument(format!("--tls: {} is not a UTF-8 path", p.display()))
        })
    };
    let ca = file(CA_FILE)?;
    let cert = file(&role.cert_file())?;
    let key = file(&role.key_file())?;
    warn_if_exposed(Path::new(&key));
    set(c, "transport/link/protocols", "[\"tls\"]")?;
    let tls = "transport/link/tls";
    set(c, &format!("{tls}/root_ca_certificate"), &json_str(&ca))?;
    set(c, &format!("{tls}/enable_mtls"), "true")?;
    set(c, &format!("{tls}/verify_name_on_connect"), "true")?;
    set(c, &format!("{tls}/close_link_on_expiration"), "true")?;
    for side in ["listen", "connect"] {
        set(c, &format!("{tls}/{side}_certificate"), &json_str(&cert))?;
        set(c, &format!("{tls}/{side}_private_key"), &json_str(&key))?;
    }
    Ok(())
}

/// The `access_control` block: `--acl FILE`, else the built-in one under `--tls`, else none.
fn access_control(c: &mut zenoh::Config, args: &CommonArgs) -> Result<(), NodeError> {
    if let Some(f) = &args.acl {
        let text =
            std::fs::read_to_string(f).map_err(NodeError::io(format!("--acl {}", f.display())))?;
        c.insert_json5("access_control", &text)
            .map_err(|e| NodeError::argument(format!("--acl {}: {e}", f.display())))?;
    } else if args.tls.is_some() {
        c.insert_json5("access_control", BUILTIN_ACL)
            .map_err(|e| NodeError::Internal(format!("the built-in access control: {e}")))?;
    }
    // zenoh would refuse an enabled block without its three lists only when opening; name the file now.
    if let Some(f) = &args.acl {
        let get = |k: &str| {
            c.get_json(&format!("access_control/{k}"))
                .unwrap_or_default()
        };
        let missing = ["rules", "subjects", "policies"]
            .into_iter()
            .find(|k| matches!(get(k).as_str(), "" | "null"));
        if let (true, Some(k)) = (get("enabled") == "true", missing) {
            return Err(NodeError::argument(format!(
                "--acl {}: enabled access control needs rules, subjects and policies ({k} is missing)",
                f.display()
            )));
        }
    }
    Ok(())
}

/// The zenoh configuration of a node.
pub fn config(args: &CommonArgs, role: Role) -> Result<zenoh::Config, NodeError> {
    let from_file = args.zenoh_config.is_some();
    let tls = args.tls.is_some();
    let mut c = match &args.zenoh_config {
        Some(p) => zenoh::Config::from_file(p)
            .map_err(|e| NodeError::argument(format!("--zenoh-config {}: {e}", p.display())))?,
        None => zenoh::Config::default(),
    };
    set(&mut c, "scouting/multicast/enabled", "false")?;
    if !from_file {
        set(&mut c, "mode", "\"peer\"")?;
        // Fast reconnects: nodes may start in any order.
        set(
            &mut c,
            "connect/retry",
            "{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2}",
        )?;
    }
    let (plant_ep, node_listen) = if tls {
        (DEFAULT_PLANT_ENDPOINT_TLS, DEFAULT_NODE_LISTEN_TLS)
    } else {
        (DEFAULT_PLANT_ENDPOINT, DEFAULT_NODE_LISTEN)
    };
    let listen = if !args.listen.is_empty() {
        Some(args.listen.clone())
    } else if from_file {
        None
    } else {
        Some(vec![match role {
            Role::Plant => plant_ep.to_owned(),
            Role::Controller | Role::Recorder => node_listen.to_owned(),
        }])
    };
    if let Some(l) = listen {
        set(&mut c, "listen/endpoints", &json_list(&l))?;
    }
    let connect = if !args.connect.is_empty() {
        Some(args.connect.clone())
    } else if from_file {
        None
    } else {
        Some(match role {
            Role::Plant => vec![],
            Role::Controller | Role::Recorder => vec![plant_ep.to_owned()],
        })
    };
    if let Some(l) = connect {
        set(&mut c, "connect/endpoints", &json_list(&l))?;
    }
    if let Some(dir) = &args.tls {
        for (key, flag, given) in [
            ("listen/endpoints", "--listen", !args.listen.is_empty()),
            ("connect/endpoints", "--connect", !args.connect.is_empty()),
        ] {
            let source = match &args.zenoh_config {
                Some(p) if !given => format!(
                    "--zenoh-config {} (or zenoh's default where it names none): {key}",
                    p.display()
                ),
                _ => flag.to_owned(),
            };
            check_tls_endpoints(&c, key, &source)?;
        }
        tls_settings(&mut c, dir, args.tls_role.unwrap_or(role.tls_role()))?;
    }
    access_control(&mut c, args)?;
    Ok(c)
}

/// Opens the session (sync API: no application runtime).
pub fn open(args: &CommonArgs, role: Role) -> Result<zenoh::Session, NodeError> {
    crate::protocol::check_robot_name(&args.robot)
        .map_err(|e| NodeError::argument(e.to_string()))?;
    let c = config(args, role)?;
    zenoh::open(c)
        .wait()
        .map_err(NodeError::zenoh("opening the zenoh session"))
}

/// Closes the session explicitly (never from a destructor at process exit).
pub fn close(session: zenoh::Session) {
    if let Err(e) = session.close().wait() {
        eprintln!("tspvc-bridge: closing the zenoh session: {e}");
    }
}
