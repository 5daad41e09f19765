//! Opening the zenoh session of a node: peer mode, explicit TCP endpoints, loopback only by default,
//! multicast scouting always off. A `--zenoh-config` file (JSON5, zenoh's own format) is the base for anything
//! else zenoh supports; `--listen`/`--connect` override its endpoints.

use crate::error::NodeError;
use std::path::PathBuf;
use zenoh::Wait;

/// The default endpoint of the plant (or gateway): nodes connect to it.
pub const DEFAULT_PLANT_ENDPOINT: &str = "tcp/127.0.0.1:7447";
/// Where the other nodes listen by default (a loopback port chosen by the OS), so that gossip can link them
/// into a mesh.
pub const DEFAULT_NODE_LISTEN: &str = "tcp/127.0.0.1:0";

/// The options every node takes.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct CommonArgs {
    /// Robot name: keys are tspvc/<robot>/...
    #[arg(long, default_value = "panda")]
    pub robot: String,
    /// Endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447. Default: the plant listens on
    /// tcp/127.0.0.1:7447, the other nodes on tcp/127.0.0.1:0.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Endpoint to connect to (repeatable). Default: the plant connects nowhere, the other nodes to
    /// tcp/127.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A zenoh configuration file (JSON5) for anything else zenoh supports; --listen and --connect override its
    /// endpoints, and multicast scouting is always turned off.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

/// The node's place in the default topology.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Listens on the well-known endpoint.
    Plant,
    /// Connects to the plant.
    Client,
}

fn json_list(v: &[String]) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "[]".into())
}

/// The zenoh configuration of a node.
pub fn config(args: &CommonArgs, role: Role) -> Result<zenoh::Config, NodeError> {
    let from_file = args.zenoh_config.is_some();
    let mut c = match &args.zenoh_config {
        Some(p) => zenoh::Config::from_file(p)
            .map_err(|e| NodeError::argument(format!("--zenoh-config {}: {e}", p.display())))?,
        None => zenoh::Config::default(),
    };
    let set = |c: &mut zenoh::Config, key: &str, value: &str| {
        c.insert_json5(key, value)
            .map_err(|e| NodeError::argument(format!("zenoh configuration {key} = {value}: {e}")))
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
    let listen = if !args.listen.is_empty() {
        Some(args.listen.clone())
    } else if from_file {
        None
    } else {
        Some(vec![match role {
            Role::Plant => DEFAULT_PLANT_ENDPOINT.to_owned(),
            Role::Client => DEFAULT_NODE_LISTEN.to_owned(),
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
            Role::Client => vec![DEFAULT_PLANT_ENDPOINT.to_owned()],
        })
    };
    if let Some(l) = connect {
        set(&mut c, "connect/endpoints", &json_list(&l))?;
    }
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
