//! Small shared pieces of the nodes: wall-clock stamps, latency statistics over a bounded window, a rate
//! limited log, interrupting a child process.

use serde::Serialize;
use std::time::{SystemTime, UNIX_EPOCH};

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
        // SAFETY: kill(2) takes two integers and touches no memory of ours; a stale pid is at worst an
        // error return.
        unsafe {
            libc::kill(pid, libc::SIGINT);
        }
    }
}

/// Median, 99th and 99.9th percentiles and maximum of a set of durations (µs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
#[serde(default)]
pub struct LatencyStats {
    pub n: usize,
    pub median_us: f64,
    pub p99_us: f64,
    /// The 99.9th percentile.
    pub p999_us: f64,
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
            p999_us: q(0.999),
            max_us: v[v.len() - 1],
            mean_us: v.iter().sum::<f64>() / v.len() as f64,
        }
    }
}

/// The last `capacity` samples of a per-tick quantity, kept without allocating after creation (a ring):
/// statistics of a long run are those of its most recent window.
#[derive(Clone, Debug)]
pub struct Window {
    buf: Vec<f64>,
    next: usize,
    total: u64,
}

impl Window {
    /// Room for `capacity` samples (at least 1).
    pub fn new(capacity: usize) -> Window {
        Window {
            buf: Vec::with_capacity(capacity.max(1)),
            next: 0,
            total: 0,
        }
    }

    pub fn push(&mut self, v: f64) {
        self.total += 1;
        if self.buf.len() < self.buf.capacity() {
            self.buf.push(v);
        } else {
            self.buf[self.next] = v;
            self.next = (self.next + 1) % self.buf.len();
        }
    }

    /// Samples pushed in all.
    pub fn total(&self) -> u64 {
        self.total
    }

    pub fn stats(&self) -> LatencyStats {
        LatencyStats::of(&self.buf)
    }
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

    /// Logs the message `msg` builds unless the limit is reached (so a dropped message costs nothing).
    pub fn log(&mut self, node: &str, msg: impl FnOnce() -> String) {
        match self.left {
            0 => {}
            1 => {
                eprintln!(
                    "{node}: {} (further such messages are counted, not logged)",
                    msg()
                );
                self.left = 0;
            }
            _ => {
                eprintln!("{node}: {}", msg());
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
    fn a_window_keeps_the_most_recent_samples() {
        let mut w = Window::new(3);
        for v in 1..=5 {
            w.push(v as f64);
        }
        assert_eq!(w.total(), 5);
        let s = w.stats();
        assert_eq!((s.n, s.max_us, s.mean_us), (3, 5.0, 4.0));
    }
}
