//! `tspvc-bridge bench`: the closed loop in process beside the same loop over zenoh on loopback.
//!
//! 1. In process: Controller 3 + PVC against the plant, `--lockstep-seconds` of simulated time (the path, then
//!    regulation at its end), timed: steps per second.
//! 2. Lockstep over zenoh: a plant child process (this binary, `plant --lockstep`) and the controller node in
//!    this process, the same simulated time: steps per second, the controller's step time, and the plant's
//!    round-trip time state published → command received (median, p99, max).
//! 3. Realtime: a plant child (`plant --realtime`, 1 kHz wall clock) and the controller node (`--realtime`)
//!    for `--realtime-seconds`, on an idle machine and again with a busy-loop process on every CPU: missed
//!    ticks, the longest run of them, the robot's communication errors, the round-trip times and the plant
//!    thread's wake-up jitter.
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
    /// Wall-clock seconds of each realtime run (idle, then loaded).
    #[arg(long, default_value_t = 10.0)]
    pub realtime_seconds: f64,
    /// Skip the realtime run with a busy-loop process on every CPU.
    #[arg(long)]
    pub no_load: bool,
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
    /// The realtime run on an idle machine.
    pub realtime_idle: RealtimeFigures,
    /// The realtime run with a busy-loop process on every CPU (absent with --no-load).
    pub realtime_loaded: Option<RealtimeFigures>,
    /// The CPU affinity the benchmark ran with (from /proc/self/status, Linux).
    pub cpus_allowed: String,
}

/// The figures of one realtime run (the plant's summary).
#[derive(Clone, Debug, Default, Serialize, serde::Deserialize)]
pub struct RealtimeFigures {
    pub ticks: u64,
    pub commands: u64,
    pub missed: u64,
    pub missed_percent: f64,
    pub longest_miss_run: u32,
    pub communication_errors: u64,
    pub late: u64,
    pub overruns: u64,
    pub safe_events: u64,
    pub rtt: LatencyStats,
    pub tick_jitter: LatencyStats,
    /// The scheduling each node's 1 kHz thread obtained.
    pub plant_scheduling: String,
    pub controller_scheduling: String,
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
    let json = |source| NodeError::Json {
        what: "the plant's summary".into(),
        source,
    };
    let v: Value = serde_json::from_str(line).map_err(json)?;
    let c = &v["counters"];
    let n = |k: &str| c[k].as_u64().unwrap_or(0);
    let stats = |k: &str| -> Result<LatencyStats, NodeError> {
        Ok(match v.get(k) {
            Some(x) => serde_json::from_value(x.clone()).map_err(json)?,
            None => LatencyStats::default(),
        })
    };
    let rt = &v["realtime"];
    Ok(PlantStatusJson {
        steps: n("steps"),
        commands: n("commands"),
        missed: n("missed"),
        late: n("late"),
        overruns: n("overruns"),
        safe_events: n("safe_events"),
        longest_miss_run: rt["longest_miss_run"].as_u64().unwrap_or(0) as u32,
        communication_errors: rt["communication_errors"].as_u64().unwrap_or(0),
        rtt: stats("rtt")?,
        tick_jitter: stats("tick_jitter")?,
        scheduling: v["scheduling"]["fifo_priority"]
            .as_i64()
            .map_or("normal scheduling".into(), |p| format!("SCHED_FIFO {p}")),
    })
}

struct PlantStatusJson {
    steps: u64,
    commands: u64,
    missed: u64,
    late: u64,
    overruns: u64,
    safe_events: u64,
    longest_miss_run: u32,
    communication_errors: u64,
    rtt: LatencyStats,
    tick_jitter: LatencyStats,
    scheduling: String,
}

/// Busy-loop processes, one per CPU, stopped when dropped.
fn load_processes() -> Result<Vec<ChildGuard>, NodeError> {
    let n = std::thread::available_parallelism().map_or(1, |n| n.get());
    (0..n)
        .map(|_| {
            Command::new("sh")
                .args(["-c", "while :; do :; done"])
                .stdout(Stdio::null())
                .spawn()
                .map(|c| ChildGuard(Some(c)))
                .map_err(NodeError::io("starting a load process (sh)"))
        })
        .collect()
}

/// One realtime run: a plant child and the controller node here, both --realtime.
fn realtime_run(a: &BenchArgs, port: u16, stop: &AtomicBool) -> Result<RealtimeFigures, NodeError> {
    let mut plant_rt = spawn_plant(&["--realtime"], port)?;
    let ca = controller_args(
        port,
        &[
            "--realtime".into(),
            "--duration".into(),
            format!("{}", a.realtime_seconds),
        ],
    )?;
    let rep = controller::run(&ca, stop)?;
    if let Some(why) = &rep.aborted {
        eprintln!("bench: realtime run stopped: {why}");
    }
    let rs = plant_status(&plant_rt.interrupt_and_collect(Duration::from_secs(5))?)?;
    Ok(RealtimeFigures {
        ticks: rs.steps,
        commands: rs.commands,
        missed: rs.missed,
        missed_percent: 100.0 * rs.missed as f64 / rs.steps.max(1) as f64,
        longest_miss_run: rs.longest_miss_run,
        communication_errors: rs.communication_errors,
        late: rs.late,
        overruns: rs.overruns,
        safe_events: rs.safe_events,
        rtt: rs.rtt,
        tick_jitter: rs.tick_jitter,
        plant_scheduling: rs.scheduling,
        controller_scheduling: rep
            .scheduling
            .map_or("normal scheduling".into(), |r| r.line()),
    })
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

    // 3. Realtime, 1 kHz: idle, then with a busy loop on every CPU.
    eprintln!("bench: realtime, idle machine, {} s", a.realtime_seconds);
    let idle = realtime_run(a, a.port + 1, stop)?;
    let loaded = if a.no_load {
        None
    } else {
        eprintln!(
            "bench: realtime, a busy-loop process on every CPU, {} s",
            a.realtime_seconds
        );
        let load = load_processes()?;
        let r = realtime_run(a, a.port + 1, stop);
        drop(load);
        Some(r?)
    };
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
        realtime_idle: idle,
        realtime_loaded: loaded,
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
    let rt = |name: &str, f: &RealtimeFigures| {
        println!(
            "realtime 1 kHz, {name}, {:.0} s: {} plant ticks, {} missed ({:.3} %), longest run {} (the robot \
             stops at 20), {} communication errors, {} late, {} overruns",
            r.realtime_seconds,
            f.ticks,
            f.missed,
            f.missed_percent,
            f.longest_miss_run,
            f.communication_errors,
            f.late,
            f.overruns
        );
        println!(
            "  RTT state -> command: median {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs (n = {})",
            f.rtt.median_us, f.rtt.p99_us, f.rtt.p999_us, f.rtt.max_us, f.rtt.n
        );
        println!(
            "  plant tick jitter: p99 {:.1} µs, max {:.1} µs; plant {}, controller {}",
            f.tick_jitter.p99_us, f.tick_jitter.max_us, f.plant_scheduling, f.controller_scheduling
        );
    };
    rt("idle", &r.realtime_idle);
    if let Some(f) = &r.realtime_loaded {
        rt("loaded (a busy loop on every CPU)", f);
    }
}
