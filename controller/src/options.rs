//! The options the project's tools share, parsed once: joint vectors, fixed-length number lists, one of a
//! few names and an end-effector load given as options. Errors name the option ([`UsageError`]).

use crate::model::{Model, PayloadDescription, Vector7, NJ};
use crate::setup::{Overrides, Setup, SetupError};

/// A bad value of an option (a command-line flag, a node's option); the message names the option and what
/// is wrong, e.g. `--grid: must be at least 2, got 1`. The one usage error of the project's tools: they exit
/// with code 2 on it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// `Ok` when `min <= value <= max`; otherwise the message `<name> must be at least <min>, got <value>` (or
/// `at most <max>`). The bound check of a count in a configuration (a grid size, a number of samples or
/// ticks), for the configuration's own error type.
pub fn within<T: PartialOrd + std::fmt::Display>(
    name: &str,
    value: T,
    min: T,
    max: T,
) -> Result<(), String> {
    if value < min {
        Err(format!("{name} must be at least {min}, got {value}"))
    } else if value > max {
        Err(format!("{name} must be at most {max}, got {value}"))
    } else {
        Ok(())
    }
}

/// Parses `N` comma-separated finite numbers (a vector on a command line); the error names `arg`.
pub fn parse_numbers<const N: usize>(arg: &str, text: &str) -> Result<[f64; N], UsageError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(UsageError(format!(
            "{arg}: expected {N} comma-separated numbers, got {} in \"{text}\"",
            parts.len()
        )));
    }
    let mut out = [0.0; N];
    for (k, p) in parts.iter().enumerate() {
        out[k] = match p.parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => {
                return Err(UsageError(format!(
                    "{arg}: value {} must be a finite number, got \"{p}\"",
                    k + 1
                )))
            }
        };
    }
    Ok(out)
}

/// The value of the name `s` in `choices`, a table of (name, value) pairs; only those names, as written,
/// are accepted. Otherwise the error says what was wanted and lists the names in their order, e.g.
/// `unknown scheme "x" (use collocation or interpolation)` for `what` = "scheme".
pub fn parse_name<T: Copy>(what: &str, s: &str, choices: &[(&str, T)]) -> Result<T, String> {
    if let Some(&(_, value)) = choices.iter().find(|(name, _)| *name == s) {
        return Ok(value);
    }
    let names: Vec<&str> = choices.iter().map(|&(name, _)| name).collect();
    let names = match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} or {last}", rest.join(", ")),
        _ => names.concat(),
    };
    Err(format!("unknown {what} \"{s}\" (use {names})"))
}

/// An end-effector load as a tool's options give it (`tspvc`'s flags, the bridge nodes' options): a
/// `[payload]` file and parts that replace its values, or those of the load in force when no file is given.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadFlags {
    /// How the options are spelled, for errors: `--payload` or `--plant-payload`.
    pub prefix: &'static str,
    pub file: Option<PayloadDescription>,
    pub mass: Option<f64>,
    pub com: Option<[f64; 3]>,
    pub inertia: Option<[f64; 6]>,
}

impl LoadFlags {
    /// The options `<prefix>` (the file, read by the caller), `<prefix>-mass`, `<prefix>-com` (x,y,z) and
    /// `<prefix>-inertia` (xx,xy,xz,yy,yz,zz); errors name the option.
    pub fn parse(
        prefix: &'static str,
        file: Option<PayloadDescription>,
        mass: Option<f64>,
        com: Option<&str>,
        inertia: Option<&str>,
    ) -> Result<LoadFlags, UsageError> {
        if let Some(m) = mass {
            if !(m.is_finite() && m >= 0.0) {
                return Err(UsageError(format!(
                    "{prefix}-mass: must be a finite mass >= 0 kg, got {m}"
                )));
            }
        }
        Ok(LoadFlags {
            prefix,
            file,
            mass,
            com: com
                .map(|t| parse_numbers::<3>(&format!("{prefix}-com"), t))
                .transpose()?,
            inertia: inertia
                .map(|t| parse_numbers::<6>(&format!("{prefix}-inertia"), t))
                .transpose()?,
        })
    }

    /// No option was given.
    pub fn is_empty(&self) -> bool {
        self.file.is_none() && self.mass.is_none() && self.com.is_none() && self.inertia.is_none()
    }

    /// The load of the options on `base` (the load in force), checked; the error names the option.
    pub fn on(&self, base: PayloadDescription) -> Result<PayloadDescription, UsageError> {
        let p = self
            .file
            .unwrap_or(base)
            .with_parts(self.mass, self.com, self.inertia);
        p.check().map_err(|(field, message)| {
            let part = match field.as_str() {
                "payload.mass" => "-mass",
                "payload.inertia" => "-inertia",
                _ => "-com",
            };
            UsageError(format!("{}{part}: {field}: {message}", self.prefix))
        })?;
        Ok(p)
    }

    /// Puts the load of the options, on the `[model]` load in force of `setup` (`nominal`: the model file's
    /// robot), under `model.payload`. False when no option was given.
    pub fn set_model_load<P, R>(
        &self,
        o: &mut Overrides,
        setup: &Setup<P, R>,
        nominal: &Model,
    ) -> Result<bool, SetupError> {
        if self.is_empty() {
            return Ok(false);
        }
        let load = self.on(setup.payload_in_force(nominal))?;
        o.set_serialized("model.payload", &load)?;
        Ok(true)
    }
}

/// A text that should be seven comma-separated finite numbers (a joint vector on a command line or in a
/// message) and is not: says what is wrong and with which joint.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JointVectorError {
    #[error("expected {NJ} comma-separated numbers (one per joint), got {count} in \"{text}\"")]
    Count { count: usize, text: String },
    #[error("value {joint} (joint {joint}) is not a number: \"{text}\"")]
    NotANumber { joint: usize, text: String },
    #[error("value {joint} (joint {joint}) must be finite, got \"{text}\"")]
    NotFinite { joint: usize, text: String },
}

/// Parses `q1,...,q7`.
pub fn parse_joint_vector(text: &str) -> Result<Vector7, JointVectorError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != NJ {
        return Err(JointVectorError::Count {
            count: parts.len(),
            text: text.to_owned(),
        });
    }
    let mut v = Vector7::zeros();
    for (i, p) in parts.iter().enumerate() {
        let x: f64 = p.parse().map_err(|_| JointVectorError::NotANumber {
            joint: i + 1,
            text: (*p).to_owned(),
        })?;
        if !x.is_finite() {
            return Err(JointVectorError::NotFinite {
                joint: i + 1,
                text: (*p).to_owned(),
            });
        }
        v[i] = x;
    }
    Ok(v)
}
