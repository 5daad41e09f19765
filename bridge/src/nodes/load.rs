//! The end-effector load options both nodes take: the plant's is the load the simulated robot carries, the
//! controller's the load of its model.

use crate::error::NodeError;
use std::path::PathBuf;
use tspvc_controller::files;
use tspvc_controller::setup::LoadFlags;

/// `--payload FILE`, `--payload-mass`, `--payload-com`, `--payload-inertia`.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct LoadArgs {
    /// End-effector load file (a [payload] table, e.g. controller/models/franka_hand.toml)
    /// [plant.payload for the plant, model.payload for the controller].
    #[arg(long, value_name = "FILE")]
    pub payload: Option<PathBuf>,
    /// Load mass (kg); replaces that part of the load in force.
    #[arg(long, allow_hyphen_values = true)]
    pub payload_mass: Option<f64>,
    /// Load centre of mass in the flange frame, x,y,z (m).
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    pub payload_com: Option<String>,
    /// Load inertia about its centre of mass, flange axes: xx,xy,xz,yy,yz,zz (kg m^2).
    #[arg(long, allow_hyphen_values = true, value_name = "XX,XY,XZ,YY,YZ,ZZ")]
    pub payload_inertia: Option<String>,
}

/// An error and its causes on one line.
fn one_line(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        msg.push_str(": ");
        msg.push_str(&c.to_string());
        cause = c.source();
    }
    msg
}

impl LoadArgs {
    /// The options, the file read and every value checked; errors name the option.
    pub fn flags(&self) -> Result<LoadFlags, NodeError> {
        let file = match &self.payload {
            Some(p) => Some(
                files::read_payload(p)
                    .map_err(|e| NodeError::argument(format!("--payload: {}", one_line(&e))))?,
            ),
            None => None,
        };
        Ok(LoadFlags::parse(
            "--payload",
            file,
            self.payload_mass,
            self.payload_com.as_deref(),
            self.payload_inertia.as_deref(),
        )?)
    }
}
