//! `tspvc-bridge bench`: the closed loop in process beside the same loop over zenoh on loopback.
//!
//! 1. In process: Controller 3 + PVC against the plant, `--lockstep-seconds` of simulated time (the path, then
//!    regulation at its end), timed: steps per second.
//! 2. Lockstep over zenoh: a plant child process (this binary, `plant --lockstep`) and the controller node in
//!    this process, the same simulated time: steps per second, the controller's step time, and the plant's
//!    round-trip time state published → command received (median, p99, max).
//! 3. Realtime: a plant child (`plant --realtime`, 1 kHz wall clock) and the controller node (`--realtime`)
//!    for `--realtime-seconds`: missed and late commands, overruns, and the round-trip times.
//!
//! CPU pinning is the caller's (e.g. `taskset -c 0 tspvc-bridge bench`; children inherit the affinity).

use crate::error::NodeError;
use crate::nodes::controller::{self, ControllerArgs};
use crate::util::LatencyStats;
use clap::Parser;
use serde::Serialize;
use serde_json::Value;
use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tspvc_controller::controller::Controller;
use tspvc_controller::model::Model;
use tspvc_plant_sim::plant::{Plant, PlantConfig};

/// The benchmark's options.
#[derive(Clone, Debug, clap::Args)]
pub struct BenchArgs {
    /// First loopback port to use (this one and the next).
    #[arg(long, default_value_t = 17447)]
    pub port: u16,
    /// Simulated seconds of the in-process and lockstep runs.
    #[arg(long, default_value_t = 10.0)]
    pub lockstep_seconds: f64,
    /// Wall-clock seconds of the realtime run.
    #[arg(long, default_value_t = 10.0)]
    pub realtime_seconds: f64,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Parser)]
struct ControllerCli {
    #[command(flatten)]
    a: ControllerArgs,
}

/// The figures.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    pub in_process_steps_per_second: f64,
    pub in_process_step_time: LatencyStats,
    pub lockstep_steps_per_second: f64,
    pub lockstep_controller_step_time: LatencyStats,
    pub lockstep_rtt: LatencyStats,
    pub lockstep_ticks: u64,
    pub realtime_seconds: f64,
    pub realtime_ticks: u64,
    pub realtime_commands: u64,
    pub realtime_missed: u64,
    pub realtime_late: u64,
    pub realtime_overruns: u64,
    pub realtime_safe_events: u64,
    pub realtime_rtt: LatencyStats,
    /// The CPU affinity the benchmark ran with (from /proc/self/status, Linux).
    pub cpus_allowed: String,
}

/// A child process that is interrupted (SIGINT), then killed, when dropped.
pub struct ChildGuard(pub Option<Child>);

impl ChildGuard {
    /// SIGINT, wait up to `wait`, then SIGKILL; returns the child's stdout.
    pub fn interrupt_and_collect(&mut self, wait: Duration) -> Result<String, NodeError> {
        let Some(mut c) = self.0.take() else {
            return Ok(String::new());
        };
        crate::util::interrupt(&c);
        let t0 = Instant::now();
        while t0.elapsed() < wait {
            if c.try_wait()
                .map_err(NodeError::io("waiting for a child"))?
                .is_some()
            {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        if c.try_wait()
            .map_err(NodeError::io("waiting for a child"))?
            .is_none()
        {
            let _ = c.kill();
        }
        let _ = c.wait();
        let mut out = String::new();
        if let Some(mut s) = c.stdout.take() {
            s.read_to_string(&mut out)
                .map_err(NodeError::io("reading a child's output"))?;
        }
        Ok(out)
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn spawn_plant(extra: &[&str], port: u16) -> Result<ChildGuard, NodeError> {
    let exe = std::env::current_exe().map_err(NodeError::io("finding this binary"))?;
    let child = Command::new(exe)
        .arg("plant")
        .args(extra)
        .args(["--listen", &format!("tcp/127.0.0.1:{port}")])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .map_err(NodeError::io("starting the plant child"))?;
    Ok(ChildGuard(Some(child)))
}

fn plant_status(out: &str) -> Result<PlantStatusJson, NodeError> {
    let line = out
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .ok_or_else(|| NodeError::Bench("the plant printed no summary".into()))?;
    let v: Value = serde_json::from_str(line).map_err(|source| NodeError::Json {
        what: "the plant's summary".into(),
        source,
    })?;
    let c = &v["counters"];
    let n = |k: &str| c[k].as_u64().unwrap_or(0);
    let r = &v["rtt"];
    let f = |k: &str| r[k].as_f64().unwrap_or(0.0);
    Ok(PlantStatusJson {
        steps: n("steps"),
        commands: n("commands"),
        missed: n("missed"),
        late: n("late"),
        overruns: n("overruns"),
        safe_events: n("safe_events"),
        rtt: LatencyStats {
            n: r["n"].as_u64().unwrap_or(0) as usize,
            median_us: f("median_us"),
            p99_us: f("p99_us"),
            max_us: f("max_us"),
            mean_us: f("mean_us"),
        },
    })
}

struct PlantStatusJson {
    steps: u64,
    commands: u64,
    missed: u64,
    late: u64,
    overruns: u64,
    safe_events: u64,
    rtt: LatencyStats,
}

fn controller_args(port: u16, extra: &[String]) -> Result<ControllerArgs, NodeError> {
    let mut v: Vec<String> = vec![
        "controller".into(),
        "--connect".into(),
        format!("tcp/127.0.0.1:{port}"),
        "--state-timeout-ms".into(),
        "5000".into(),
        "--startup-timeout".into(),
        "30".into(),
    ];
    v.extend_from_slice(extra);
    ControllerCli::try_parse_from(v)
        .map(|c| c.a)
        .map_err(|e| NodeError::Bench(format!("controller options: {e}")))
}

/// Runs the benchmark; `stop` (SIGINT) ends the network runs early.
pub fn run(a: &BenchArgs, stop: &AtomicBool) -> Result<BenchReport, NodeError> {
    // 1. In process, with the controller node's own settings.
    let nominal = Model::panda();
    let s = controller_args(a.port, &[])?.settings()?;
    let (plan, cfg) = (s.plan.clone(), s.cfg().clone());
    let n = (a.lockstep_seconds / cfg.dt).round().max(1.0) as usize;
    let mut ctrl =
        Controller::new(Arc::clone(&plan), cfg.clone()).map_err(|e| NodeError::Setup(e.into()))?;
    let mut plant = Plant::new(&nominal, PlantConfig::default(), plan.q_start())?;
    let mut step_us = Vec::with_capacity(n);
    let t0 = Instant::now();
    for _ in 0..n {
        let ts = Instant::now();
        let m = plant.measure();
        let cmd = ctrl.step(&m);
        plant.step(&cmd.tau)?;
        step_us.push(ts.elapsed().as_secs_f64() * 1e6);
    }
    let in_process = n as f64 / t0.elapsed().as_secs_f64();
    eprintln!("bench: in process {n} steps, {in_process:.0} steps/s");

    // 2. Lockstep over zenoh.
    let mut plant = spawn_plant(&["--lockstep", "--command-timeout-ms", "5000"], a.port)?;
    let ca = controller_args(
        a.port,
        &["--duration".into(), format!("{}", a.lockstep_seconds)],
    )?;
    let rep = controller::run(&ca, stop)?;
    if let Some(why) = &rep.aborted {
        return Err(NodeError::Bench(format!("lockstep run stopped: {why}")));
    }
    let ps = plant_status(&plant.interrupt_and_collect(Duration::from_secs(5))?)?;
    eprintln!(
        "bench: lockstep {} steps, {:.0} steps/s, RTT median {:.1} µs",
        rep.counters.commands, rep.path_steps_per_second, ps.rtt.median_us
    );

    // 3. Realtime, 1 kHz.
    let mut plant_rt = spawn_plant(&["--realtime"], a.port + 1)?;
    let ca = controller_args(
        a.port + 1,
        &[
            "--realtime".into(),
            "--duration".into(),
            format!("{}", a.realtime_seconds),
        ],
    )?;
    let rep_rt = controller::run(&ca, stop)?;
    if let Some(why) = &rep_rt.aborted {
        eprintln!("bench: realtime run stopped: {why}");
    }
    let rs = plant_status(&plant_rt.interrupt_and_collect(Duration::from_secs(5))?)?;
    let cpus = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Cpus_allowed_list"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_owned())
        })
        .unwrap_or_default();
    Ok(BenchReport {
        in_process_steps_per_second: in_process,
        in_process_step_time: LatencyStats::of(&step_us),
        lockstep_steps_per_second: rep.path_steps_per_second,
        lockstep_controller_step_time: rep.step_time,
        lockstep_rtt: ps.rtt,
        lockstep_ticks: ps.commands,
        realtime_seconds: a.realtime_seconds,
        realtime_ticks: rs.steps,
        realtime_commands: rs.commands,
        realtime_missed: rs.missed,
        realtime_late: rs.late,
        realtime_overruns: rs.overruns,
        realtime_safe_events: rs.safe_events,
        realtime_rtt: rs.rtt,
        cpus_allowed: cpus,
    })
}

/// The figures as text.
pub fn print(r: &BenchReport) {
    let l = |s: &LatencyStats| {
        format!(
            "median {:.1} µs, p99 {:.1} µs, max {:.1} µs (n = {})",
            s.median_us, s.p99_us, s.max_us, s.n
        )
    };
    println!("CPUs allowed: {}", r.cpus_allowed);
    println!(
        "in process:      {:>9.0} steps/s (controller + plant step {})",
        r.in_process_steps_per_second,
        l(&r.in_process_step_time)
    );
    println!(
        "lockstep zenoh:  {:>9.0} steps/s over {} ticks; controller step {}",
        r.lockstep_steps_per_second,
        r.lockstep_ticks,
        l(&r.lockstep_controller_step_time)
    );
    println!("  RTT state -> command: {}", l(&r.lockstep_rtt));
    println!(
        "realtime 1 kHz, {:.0} s: {} plant ticks, {} commands, {} missed, {} late, {} overruns, {} safe events",
        r.realtime_seconds,
        r.realtime_ticks,
        r.realtime_commands,
        r.realtime_missed,
        r.realtime_late,
        r.realtime_overruns,
        r.realtime_safe_events
    );
    println!("  RTT state -> command: {}", l(&r.realtime_rtt));
}
