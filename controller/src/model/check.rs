//! The checks of a model description: every value finite, limits ordered, masses positive, inertia tensors
//! positive definite, the load and the TCP well formed. Each error names the file and the field.

use super::{FrameDescription, ModelDescription, ModelError, NJ};
use nalgebra::Vector3;

/// The largest length a model file may give (m): link offsets, centres of mass.
const MAX_LENGTH: f64 = 100.0;

/// A placement in exactly one form: the DH row `a`, `d`, `alpha` (with `theta_offset`), or `origin`; every
/// value finite. The error is (field, message), the field named by `at`.
fn check_placement(
    f: &FrameDescription,
    at: &dyn Fn(&str) -> String,
) -> Result<(), (String, String)> {
    let (a, d, alpha, theta_offset, origin) =
        (f.a, f.d, f.alpha, f.theta_offset, f.origin.as_ref());
    let finite = |name: &str, v: f64| {
        if !v.is_finite() {
            Err((at(name), format!("must be finite, got {v}")))
        } else if v.abs() > MAX_LENGTH
            && !name.contains("rpy")
            && name != "alpha"
            && name != "theta_offset"
        {
            Err((
                at(name),
                format!("{v} m is beyond what an arm has (at most {MAX_LENGTH} m)"),
            ))
        } else {
            Ok(())
        }
    };
    let dh = [("a", a), ("d", d), ("alpha", alpha)];
    match origin {
        Some(o) => {
            if let Some((name, _)) = dh.iter().find(|(_, v)| v.is_some()) {
                return Err((
                    at(name),
                    "give the placement either as a DH row (a, d, alpha) or as an origin, not both"
                        .into(),
                ));
            }
            if theta_offset != 0.0 {
                return Err((
                    at("theta_offset"),
                    "belongs to a DH row; an origin's rpy holds that rotation".into(),
                ));
            }
            for k in 0..3 {
                finite(&format!("origin.xyz[{k}]"), o.xyz[k])?;
                finite(&format!("origin.rpy[{k}]"), o.rpy[k])?;
            }
        }
        None => {
            for (name, v) in dh {
                match v {
                    None => {
                        return Err((
                            at(name),
                            "missing: give a DH row (a, d, alpha) or an origin (xyz, rpy)".into(),
                        ))
                    }
                    Some(v) => finite(name, v)?,
                }
            }
            finite("theta_offset", theta_offset)?;
        }
    }
    Ok(())
}

pub(super) fn validate(desc: &ModelDescription, file: &str) -> Result<(), ModelError> {
    let err = |field: String, message: String| ModelError::Invalid {
        file: file.to_string(),
        field,
        message,
    };
    if desc.joint.len() != NJ {
        return Err(err(
            "joint".into(),
            format!(
                "expected {NJ} [[joint]] entries, found {}",
                desc.joint.len()
            ),
        ));
    }
    let finite = |field: String, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(err(field, format!("must be finite, got {v}")))
        }
    };
    let bounded = |field: String, v: f64, max: f64, unit: &str| {
        finite(field.clone(), v)?;
        if v.abs() > max {
            return Err(err(
                field,
                format!("{v} is beyond what an arm has (at most {max:e} {unit} here)"),
            ));
        }
        Ok(())
    };
    for (k, g) in desc.gravity.iter().enumerate() {
        bounded(format!("gravity[{k}]"), *g, 1e3, "m/s^2")?;
    }
    bounded("tcp_offset".into(), desc.tcp_offset, MAX_LENGTH, "m")?;
    if let Some(t) = &desc.tcp {
        for (k, v) in t.position.iter().enumerate() {
            bounded(format!("tcp.position[{k}]"), *v, MAX_LENGTH, "m")?;
        }
        for (k, v) in t.rpy.iter().enumerate() {
            finite(format!("tcp.rpy[{k}]"), *v)?;
        }
    }
    if let Some(p) = &desc.payload {
        p.check().map_err(|(field, message)| err(field, message))?;
    }
    check_placement(&desc.flange, &|name| format!("flange.{name}"))
        .map_err(|(field, message)| err(field, message))?;
    for (i, j) in desc.joint.iter().enumerate() {
        let at = |f: &str| {
            format!(
                "joint {} ({}).{f}",
                i + 1,
                j.name.as_deref().unwrap_or("unnamed")
            )
        };
        check_placement(&j.frame(), &at).map_err(|(field, message)| err(field, message))?;
        if let Some(a) = j.axis {
            let n = Vector3::from(a).norm();
            if a.iter().any(|v| !v.is_finite()) || (n - 1.0).abs() > 1e-6 {
                return Err(err(
                    at("axis"),
                    format!("must be a unit vector, got {a:?} (norm {n})"),
                ));
            }
        }
        // Finite, and within what an arm can have (a file with 1e300 kg loads, then overflows).
        let i = &j.inertia;
        for (name, v, max, unit) in [
            ("q_min", j.q_min, 100.0, "rad"),
            ("q_max", j.q_max, 100.0, "rad"),
            ("qd_max", j.qd_max, 1e3, "rad/s"),
            ("tau_max", j.tau_max, 1e6, "N m"),
            ("mass", j.mass, 1e4, "kg"),
            ("com[0]", j.com[0], MAX_LENGTH, "m"),
            ("com[1]", j.com[1], MAX_LENGTH, "m"),
            ("com[2]", j.com[2], MAX_LENGTH, "m"),
            ("inertia.xx", i.xx, 1e4, "kg m^2"),
            ("inertia.xy", i.xy, 1e4, "kg m^2"),
            ("inertia.xz", i.xz, 1e4, "kg m^2"),
            ("inertia.yy", i.yy, 1e4, "kg m^2"),
            ("inertia.yz", i.yz, 1e4, "kg m^2"),
            ("inertia.zz", i.zz, 1e4, "kg m^2"),
        ] {
            finite(at(name), v)?;
            if v.abs() > max {
                return Err(err(
                    at(name),
                    format!("{v} is beyond what an arm has (at most {max:e} {unit} here)"),
                ));
            }
        }
        if j.q_min > j.q_max {
            return Err(err(
                at("q_min"),
                format!("q_min = {} is greater than q_max = {}", j.q_min, j.q_max),
            ));
        }
        if j.qd_max <= 0.0 {
            return Err(err(
                at("qd_max"),
                format!("must be positive, got {}", j.qd_max),
            ));
        }
        if j.tau_max <= 0.0 {
            return Err(err(
                at("tau_max"),
                format!("must be positive, got {}", j.tau_max),
            ));
        }
        if let Some(tmin) = j.tau_min {
            finite(at("tau_min"), tmin)?;
            if tmin >= j.tau_max {
                return Err(err(
                    at("tau_min"),
                    format!("tau_min = {tmin} must be below tau_max = {}", j.tau_max),
                ));
            }
        }
        for (name, v) in [("qdd_max", j.qdd_max), ("dtau_max", j.dtau_max)] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    return Err(err(
                        at(name),
                        format!("must be a finite positive number, got {v}"),
                    ));
                }
            }
        }
        if j.mass <= 0.0 {
            return Err(err(at("mass"), format!("must be positive, got {}", j.mass)));
        }
        let m = j.inertia.matrix();
        if m.iter().any(|v| !v.is_finite()) {
            return Err(err(at("inertia"), "entries must be finite".into()));
        }
        if m.cholesky().is_none() {
            return Err(err(
                at("inertia"),
                format!(
                    "inertia tensor is not positive definite (eigenvalues {:?})",
                    m.symmetric_eigenvalues().as_slice()
                ),
            ));
        }
        if let Some(f) = j.friction {
            for (name, v) in [("phi1", f.phi1), ("phi2", f.phi2), ("phi3", f.phi3)] {
                finite(at(&format!("friction.{name}")), v)?;
            }
        }
    }
    if let Some(r) = &desc.ready {
        if r.len() != NJ {
            return Err(err(
                "ready".into(),
                format!("expected {NJ} joint angles, found {}", r.len()),
            ));
        }
        for (k, v) in r.iter().enumerate() {
            finite(format!("ready[{k}]"), *v)?;
            let j = &desc.joint[k];
            if *v < j.q_min || *v > j.q_max {
                return Err(err(
                    format!("ready[{k}]"),
                    format!(
                        "joint {} at {v} is outside its limits [{}, {}]",
                        k + 1,
                        j.q_min,
                        j.q_max
                    ),
                ));
            }
        }
    }
    Ok(())
}
