//! Small shared pieces of the nodes: the SIGINT flag, wall-clock stamps, latency statistics, parsing.

use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{SystemTime, UNIX_EPOCH};
use tspvc::model::{Vector7, NJ};

static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// The process's stop flag, set by SIGINT (and SIGTERM); the handler is installed on first use.
pub fn stop_flag() -> Arc<AtomicBool> {
    STOP.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        if let Err(e) = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst)) {
            eprintln!("tspvc-bridge: cannot install the SIGINT handler: {e}");
        }
        flag
    })
    .clone()
}

/// Nanoseconds since the UNIX epoch.
pub fn wall_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

/// Sends SIGINT to a child process (the nodes stop cleanly on it).
pub fn interrupt(child: &std::process::Child) {
    if let Ok(pid) = libc::pid_t::try_from(child.id()) {
        // SAFETY: kill(2) has no memory effects; a stale pid is at worst an error return.
        unsafe {
            libc::kill(pid, libc::SIGINT);
        }
    }
}

/// Median, 99th percentile and maximum of a set of durations (µs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LatencyStats {
    pub n: usize,
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
}

impl LatencyStats {
    pub fn of(samples: &[f64]) -> LatencyStats {
        if samples.is_empty() {
            return LatencyStats::default();
        }
        let mut v = samples.to_vec();
        v.sort_by(|a, b| a.total_cmp(b));
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        LatencyStats {
            n: v.len(),
            median_us: q(0.5),
            p99_us: q(0.99),
            max_us: v[v.len() - 1],
            mean_us: v.iter().sum::<f64>() / v.len() as f64,
        }
    }
}

/// Seven comma-separated finite numbers.
pub fn parse_joints(text: &str, what: &str) -> Result<Vector7, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != NJ {
        return Err(format!(
            "{what}: expected {NJ} comma-separated numbers, got {} in \"{text}\"",
            parts.len()
        ));
    }
    let mut q = Vector7::zeros();
    for (i, p) in parts.iter().enumerate() {
        let v: f64 = p
            .parse()
            .map_err(|_| format!("{what}: \"{p}\" (joint {}) is not a number", i + 1))?;
        if !v.is_finite() {
            return Err(format!("{what}: joint {} is not finite ({v})", i + 1));
        }
        q[i] = v;
    }
    Ok(q)
}

/// Clamps τ to [τ_min, τ_max]; true when something was clipped.
pub fn clamp_torque(tau: &mut Vector7, lim: &tspvc::model::Limits) -> bool {
    let mut clipped = false;
    for i in 0..NJ {
        let c = tau[i].clamp(lim.tau_min[i], lim.tau_max[i]);
        if c != tau[i] {
            clipped = true;
            tau[i] = c;
        }
    }
    clipped
}

/// The joint names of a model (`joint<i>` where the model file names none).
pub fn joint_names(m: &tspvc::model::Model) -> Vec<String> {
    (0..NJ)
        .map(|i| {
            m.description
                .joint
                .get(i)
                .and_then(|j| j.name.clone())
                .unwrap_or_else(|| format!("joint{}", i + 1))
        })
        .collect()
}

/// Logs at most `limit` lines of one kind, then one line saying the rest is counted only.
#[derive(Debug, Clone)]
pub struct RateLog {
    left: u32,
}

impl RateLog {
    pub fn new(limit: u32) -> Self {
        RateLog { left: limit }
    }

    pub fn log(&mut self, node: &str, msg: &str) {
        match self.left {
            0 => {}
            1 => {
                eprintln!("{node}: {msg} (further such messages are counted, not logged)");
                self.left = 0;
            }
            _ => {
                eprintln!("{node}: {msg}");
                self.left -= 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles() {
        let v: Vec<f64> = (1..=100).map(|i| i as f64).collect();
        let s = LatencyStats::of(&v);
        assert_eq!(s.n, 100);
        assert_eq!(s.max_us, 100.0);
        assert_eq!(s.p99_us, 99.0);
        assert!((s.median_us - 50.0).abs() <= 1.0);
        assert_eq!(LatencyStats::of(&[]).n, 0);
    }

    #[test]
    fn joints_parse_or_name_the_problem() {
        assert!(parse_joints("0,1,2,3,4,5,6", "--q0").is_ok());
        assert!(parse_joints("0,1", "--q0")
            .unwrap_err()
            .contains("expected 7"));
        assert!(parse_joints("0,1,2,x,4,5,6", "--q0")
            .unwrap_err()
            .contains("joint 4"));
        assert!(parse_joints("0,1,2,inf,4,5,6", "--q0").is_err());
    }
}
