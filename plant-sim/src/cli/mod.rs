//! Command implementations of the `tspvc` binary and their shared argument parsing.

pub mod model_cmd;
pub mod plan_cmd;
pub mod run_cmd;
pub mod study_cmd;
pub mod tune_cmd;

use tspvc::model::{Model, Vector7, NJ};

/// A command-line usage error: printed as one line, exit code 2.
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for UsageError {}

pub fn usage(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(UsageError(msg.into()))
}

/// Parses `N1,...,N7` into a joint vector; errors name the argument and the offending value.
pub fn parse_joint_vector(arg: &str, text: &str) -> anyhow::Result<Vector7> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != NJ {
        return Err(usage(format!(
            "{arg}: expected {NJ} comma-separated numbers (one per joint), got {} in \"{text}\"",
            parts.len()
        )));
    }
    let mut v = Vector7::zeros();
    for (i, p) in parts.iter().enumerate() {
        let x: f64 = p.parse().map_err(|_| {
            usage(format!(
                "{arg}: value {} (joint {}) is not a number: \"{p}\"",
                i + 1,
                i + 1
            ))
        })?;
        if !x.is_finite() {
            return Err(usage(format!(
                "{arg}: value {} (joint {}) must be finite, got \"{p}\"",
                i + 1,
                i + 1
            )));
        }
        v[i] = x;
    }
    Ok(v)
}

/// Checks a finite positive scale factor.
pub fn check_scale(arg: &str, v: f64) -> anyhow::Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(usage(format!(
            "{arg}: must be a finite positive number, got {v}"
        )))
    }
}

/// Loads the model file (or the bundled Panda) and applies the perturbation.
pub fn load_model(
    file: Option<&std::path::Path>,
    length_scale: f64,
    mass_scale: f64,
) -> anyhow::Result<Model> {
    let length_scale = check_scale("--length-scale", length_scale)?;
    let mass_scale = check_scale("--mass-scale", mass_scale)?;
    let base = match file {
        Some(f) => Model::from_file(f)?,
        None => Model::panda(),
    };
    Ok(base.perturbed(length_scale, mass_scale)?)
}

/// Checks q against the joint limits: an error with `strict`, a warning on stderr otherwise.
pub fn check_limits(model: &Model, arg: &str, q: &Vector7, strict: bool) -> anyhow::Result<()> {
    if let Some((i, v)) = model.first_outside_limits(q) {
        let msg = format!(
            "{arg}: joint {} = {v} is outside its limits [{}, {}]",
            i + 1,
            model.limits.q_min[i],
            model.limits.q_max[i]
        );
        if strict {
            return Err(usage(msg));
        }
        eprintln!("warning: {msg}");
    }
    Ok(())
}
