//! The command-line options the project's programs share (`tspvc` of `tspvc-app`, `tspvc-bridge`), as
//! clap argument groups to `#[command(flatten)]`: each flag written once, with its help, the setup key it
//! overrides (in brackets in the help) and the check that names it when its value is bad. What a flag means
//! lives in the library (`tspvc_controller::setup`, `options`; `tspvc_plant_sim::plant`); this crate only
//! spells it for clap.
//!
//! - [`LoadArgs`]: the end-effector load (`--payload FILE`, `--payload-mass`, `-com`, `-inertia`);
//! - [`LawArgs`]: the control law's choices (`--controller`, `--pvc`, `--pvc-mode`, `--k-gamma`, the robot-limit
//!   bounds);
//! - [`BehaviourArgs`]: the simulated robot's behaviours (friction, the torque-rate limiter, the safety stop,
//!   velocity noise);
//! - [`positive`], [`one_line`]: the checks and the error format the programs share.

#![forbid(unsafe_code)]

use clap::Args;
use std::path::{Path, PathBuf};
use tspvc_controller::config::{Nullspace, PvcMode};
use tspvc_controller::files;
use tspvc_controller::options::{LoadFlags, UsageError};
use tspvc_controller::setup::Overrides;
use tspvc_plant_sim::plant::BehaviourFlags;

/// A usage error: `flag: message`.
fn usage(flag: &str, message: impl std::fmt::Display) -> UsageError {
    UsageError(format!("{flag}: {message}"))
}

/// `v` when it is finite and positive; otherwise an error naming `flag`.
pub fn positive(flag: &str, v: f64) -> Result<f64, UsageError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(usage(
            flag,
            format!("must be a finite positive number, got {v}"),
        ))
    }
}

/// `v` when it is finite and not negative; otherwise an error naming `flag`.
pub fn non_negative(flag: &str, v: f64) -> Result<f64, UsageError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(usage(
            flag,
            format!("must be a finite non-negative number, got {v}"),
        ))
    }
}

/// `--controller N` as the override `controller.controller`, N checked (1, 2 or 3).
pub fn set_controller(o: &mut Overrides, n: u8) -> Result<(), UsageError> {
    let c = Nullspace::try_from(n).map_err(|e| usage("--controller", e))?;
    o.set("controller.controller", c.number() as i64);
    Ok(())
}

/// An error and its causes on one line (`message: cause: cause`), a cause whose text the message already
/// holds left out, newlines folded.
pub fn one_line(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !msg.contains(&text) {
            msg.push_str(": ");
            msg.push_str(&text);
        }
        cause = c.source();
    }
    msg.replace('\n', " ")
}

/// The load options `<prefix>` (a `[payload]` file, read here), `<prefix>-mass`, `<prefix>-com` and
/// `<prefix>-inertia`, checked; errors name the option.
pub fn load_flags(
    prefix: &'static str,
    file: Option<&Path>,
    mass: Option<f64>,
    com: Option<&str>,
    inertia: Option<&str>,
) -> Result<LoadFlags, UsageError> {
    let file = file
        .map(|p| files::read_payload(p).map_err(|e| usage(prefix, one_line(&e))))
        .transpose()?;
    LoadFlags::parse(prefix, file, mass, com, inertia)
}

/// `--payload FILE`, `--payload-mass`, `--payload-com`, `--payload-inertia`: the end-effector load the
/// robot carries, in the controller's model (`tspvc plan`, `run`, `study`, the controller node) or on the
/// simulated robot (the plant node).
#[derive(Args, Clone, Debug, Default)]
pub struct LoadArgs {
    /// End-effector load file (a [payload] table, e.g. controller/models/franka_hand.toml)
    /// [model.payload; plant.payload on the plant node].
    #[arg(long = "payload", value_name = "FILE")]
    pub file: Option<PathBuf>,
    /// Load mass (kg); replaces that part of the load in force [model.payload.mass; plant.payload.mass on
    /// the plant node].
    #[arg(long = "payload-mass", allow_hyphen_values = true, value_name = "KG")]
    pub mass: Option<f64>,
    /// Load centre of mass in the flange frame, x,y,z (m) [model.payload.com; plant.payload.com on the
    /// plant node].
    #[arg(long = "payload-com", allow_hyphen_values = true, value_name = "X,Y,Z")]
    pub com: Option<String>,
    /// Load inertia about its centre of mass, flange axes: xx,xy,xz,yy,yz,zz (kg m^2)
    /// [model.payload.inertia; plant.payload.inertia on the plant node].
    #[arg(
        long = "payload-inertia",
        allow_hyphen_values = true,
        value_name = "XX,XY,XZ,YY,YZ,ZZ"
    )]
    pub inertia: Option<String>,
}

impl LoadArgs {
    /// The options, the file read and every value checked; errors name the option.
    pub fn flags(&self) -> Result<LoadFlags, UsageError> {
        load_flags(
            "--payload",
            self.file.as_deref(),
            self.mass,
            self.com.as_deref(),
            self.inertia.as_deref(),
        )
    }
}

/// The control law's choices (`tspvc run`, the controller node).
#[derive(Args, Clone, Debug, Default)]
pub struct LawArgs {
    /// Nullspace design: 1 (equilibrium), 2 (damping), 3 (joint path) [controller.controller; default 3].
    #[arg(long)]
    pub controller: Option<u8>,
    /// Path-velocity control on (true) or off (false) [controller.pvc; default true].
    #[arg(long)]
    pub pvc: Option<bool>,
    /// The PVC law: robust (ours) or paper [controller.pvc_mode; default robust].
    #[arg(long)]
    pub pvc_mode: Option<PvcMode>,
    /// k_γ [controller.k_gamma; default: the paper's value of the controller and scenario].
    #[arg(long, allow_hyphen_values = true)]
    pub k_gamma: Option<f64>,
    /// PVC keeps every torque within dtau_max·dt of the last command, and clips to it (ours)
    /// [controller.torque_rate_bounds].
    #[arg(long)]
    pub torque_rate_bounds: bool,
    /// PVC keeps the predicted joint velocities inside the limits, the look-ahead brakes for them (ours)
    /// [controller.velocity_bounds].
    #[arg(long)]
    pub velocity_bounds: bool,
}

impl LawArgs {
    /// Sets the overrides of the options given; `--controller` is checked here, so that its error names it.
    pub fn set(&self, o: &mut Overrides) -> Result<(), UsageError> {
        if let Some(n) = self.controller {
            set_controller(o, n)?;
        }
        if let Some(v) = self.pvc {
            o.set("controller.pvc", v);
        }
        if let Some(m) = self.pvc_mode {
            o.set("controller.pvc_mode", m.name());
        }
        if let Some(v) = self.k_gamma {
            o.set("controller.k_gamma", v);
        }
        for (key, on) in [
            ("controller.torque_rate_bounds", self.torque_rate_bounds),
            ("controller.velocity_bounds", self.velocity_bounds),
        ] {
            if on {
                o.set(key, true);
            }
        }
        Ok(())
    }
}

/// The simulated robot's behaviours (`tspvc run`, the plant node).
#[derive(Args, Clone, Debug, Default)]
pub struct BehaviourArgs {
    /// Add Gaz et al. joint friction to the plant [plant.friction].
    #[arg(long)]
    pub friction: bool,
    /// The torque-rate limiter of libfranka 0.9: the applied torque moves at most dtau_max·dt per step
    /// [plant.torque_rate_limit].
    #[arg(long)]
    pub torque_rate_limit: bool,
    /// The safety stop on a joint velocity or position limit: the arm stops there (the plant node reports it
    /// on status/plant and ends) [plant.safety_stop].
    #[arg(long)]
    pub safety_stop: bool,
    /// Gaussian noise on the measured joint velocity, standard deviation (rad/s) [plant.dq_noise_std].
    #[arg(long, value_name = "RAD_PER_S", allow_hyphen_values = true)]
    pub dq_noise: Option<f64>,
    /// Seed of the velocity noise [plant.noise_seed; default 1].
    #[arg(long)]
    pub noise_seed: Option<u64>,
}

impl BehaviourArgs {
    /// Sets the overrides of the options given, with the true TCP offset of the program's own flag
    /// (`(value, flag name)`); a bad value is an error naming its flag.
    pub fn set(
        &self,
        o: &mut Overrides,
        tcp_offset: Option<(f64, &str)>,
    ) -> Result<(), UsageError> {
        BehaviourFlags {
            friction: self.friction,
            torque_rate_limit: self.torque_rate_limit,
            safety_stop: self.safety_stop,
            dq_noise: self.dq_noise,
            noise_seed: self.noise_seed,
            tcp_offset,
        }
        .set(o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        law: LawArgs,
        #[command(flatten)]
        behaviour: BehaviourArgs,
        #[command(flatten)]
        load: LoadArgs,
    }

    fn overrides(args: &[&str]) -> Result<Overrides, UsageError> {
        let cli = Cli::try_parse_from([&["x"], args].concat()).expect("parses");
        let mut o = Overrides::new();
        cli.law.set(&mut o)?;
        cli.behaviour.set(&mut o, Some((0.2, "--tcp-offset")))?;
        cli.load.flags()?;
        Ok(o)
    }

    #[test]
    fn each_flag_sets_its_key() {
        let o = overrides(&[
            "--controller",
            "2",
            "--pvc",
            "false",
            "--pvc-mode",
            "paper",
            "--k-gamma",
            "750",
            "--velocity-bounds",
            "--friction",
            "--dq-noise",
            "0.01",
            "--noise-seed",
            "7",
        ])
        .unwrap();
        let text = format!("{o:?}");
        for (key, value) in [
            ("controller.controller", "2"),
            ("controller.pvc", "false"),
            ("controller.pvc_mode", "\"paper\""),
            ("controller.k_gamma", "750.0"),
            ("controller.velocity_bounds", "true"),
            ("plant.friction", "true"),
            ("plant.dq_noise_std", "0.01"),
            ("plant.noise_seed", "7"),
            ("plant.tcp_offset", "0.2"),
        ] {
            assert_eq!(
                o.get(key).map(|v| v.to_string()).as_deref(),
                Some(value),
                "{key} in {text}"
            );
        }
        assert!(o.get("controller.torque_rate_bounds").is_none(), "{text}");
        assert!(o.get("plant.safety_stop").is_none(), "{text}");
    }

    #[test]
    fn bad_values_name_their_flag() {
        let err = |args: &[&str]| overrides(args).unwrap_err().to_string();
        assert!(err(&["--controller", "4"]).starts_with("--controller: "));
        assert!(err(&["--dq-noise", "-1"]).starts_with("--dq-noise: "));
        assert!(err(&["--payload-mass", "-1"]).starts_with("--payload-mass: "));
        assert!(err(&["--payload-com", "1,2"]).starts_with("--payload-com: "));
        let missing = err(&["--payload", "no/such/load.toml"]);
        assert!(
            missing.starts_with("--payload: ") && missing.contains("no/such/load.toml"),
            "{missing}"
        );
        assert_eq!(
            positive("--mass-scale", 0.0).unwrap_err().to_string(),
            "--mass-scale: must be a finite positive number, got 0"
        );
        assert_eq!(positive("--mass-scale", 1.1), Ok(1.1));
        assert_eq!(
            non_negative("--dq-noise", -0.5).unwrap_err().to_string(),
            "--dq-noise: must be a finite non-negative number, got -0.5"
        );
        assert_eq!(non_negative("--dq-noise", 0.0), Ok(0.0));
    }
}
