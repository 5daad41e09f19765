//! `tspvc-bridge controller`: the TS-PVC controller as a zenoh node. It subscribes to the state
//! (joint_states, and tcp_pose + tcp_twist in measured-pose mode), publishes effort_command (stamped with the
//! state it answers) and diagnostics, and stops after s = 1 plus a tail (or `--duration`).
//!
//! Start-up ([`startup`]): it asks the plant's reset queryable to put the arm at the planned start q̂_d(0). A
//! plant that refuses (a real robot's gateway, or `plant --refuse-reset`), or that serves no reset queryable
//! at all, gets the library's approach move first (`tspvc_controller::approach`): a quintic in joint space
//! tracked with computed torque, then the path.
//!
//! `--fmu FILE` runs any FMI 2.0 Co-Simulation FMU as the path controller instead of the built-in one
//! (`tspvc_fmi_host::law::FmuLaw`): its variables are mapped to the state and the command by name.
//!
//! Faults: no new complete state within `--state-timeout-ms` (stale) or, in lockstep, a state that skips
//! ahead of the command just sent (out of sequence) stops the commands, is reported on stderr and on
//! status/controller, and ends the node with exit code 3 ([`report::Abort`]). Older and malformed states are
//! dropped and counted.
//!
//! - [`args`]: the options and the setup they build; [`inputs`]: the input assembly; [`startup`]: reset or
//!   approach; [`control`]: the per-tick work of the path; [`outputs`]: encoders, publishers, CSV;
//!   [`report`]: what the node did.

pub mod args;
pub mod control;
pub mod hold;
pub mod inputs;
pub mod outputs;
pub mod report;
pub mod startup;

pub use args::{ControllerArgs, TcpSource};
pub use report::{Abort, ControllerReport};

use self::args::{load_fmu, Settings};
use self::control::{approach_diagnostics, PathOptions, PathTick};
use self::inputs::{Inbox, Inputs, Kind, Next, SlotReader, Source, StateSlots};
use self::outputs::{write_ticks, Encoder, Handoff, Publishers, TickLine};
use self::report::{ApproachReport, ControllerCounters};
use self::startup::{start, Start, StartupCtx};
use crate::error::NodeError;
use crate::msgs::TYPE_JOINT_STATE;
use crate::protocol::{cdr_encoding, json_encoding, Keys};
use crate::rt;
use crate::session::{self, Role};
use crate::util::LatencyStats;
use std::sync::atomic::AtomicBool;
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};
use tspvc_controller::approach::{Approach, ApproachConfig};
use tspvc_controller::controller::{Controller, Phase};
use tspvc_controller::files;
use tspvc_controller::law::ControlLaw;
use tspvc_controller::model::Data;
use tspvc_fmi_host::law::FmuLaw;
use tspvc_plant_sim::run::{MetricsAccumulator, RunLimits};
use tspvc_record::{join_tick_writer, spawn_tick_writer_drawing, Stage};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

const NODE: &str = "tspvc-bridge controller";

/// Runs the controller node; the report says how it went (`aborted` is set on a fault or SIGINT).
pub fn run(a: &ControllerArgs, stop: &AtomicBool) -> Result<ControllerReport, NodeError> {
    crate::rt::check(&a.rt).map_err(NodeError::argument)?;
    let s = a.settings()?;
    let fmu = load_fmu(a, &s)?;
    if let Some(f) = &fmu {
        eprintln!(
            "{NODE}: FMU {}: parameters set: {}",
            f.name,
            if f.parameters_set().is_empty() {
                "none".to_string()
            } else {
                f.parameters_set().join(", ")
            }
        );
    }
    let session = session::open(&a.common, Role::Controller)?;
    let r = drive(a, &session, &s, stop, fmu);
    session::close(session);
    r
}

/// The node's zenoh subscriptions: every state message goes into the inbox.
struct Subscriptions {
    subs: Vec<zenoh::pubsub::Subscriber<()>>,
}

/// Where the subscriptions put the state messages.
enum Sink {
    /// Lockstep: every message into the channel.
    Channel(mpsc::Sender<Inbox>),
    /// Realtime: the newest of each kind into the lock-free slots.
    Slots(Arc<StateSlots>),
}

impl Subscriptions {
    fn declare(
        session: &zenoh::Session,
        keys: &Keys,
        sink: Sink,
    ) -> Result<Subscriptions, NodeError> {
        let mut subs = Vec::new();
        for (key, kind) in [
            (&keys.joint_states, Kind::Joint),
            (&keys.tcp_pose, Kind::Pose),
            (&keys.tcp_twist, Kind::Twist),
        ] {
            let sink = match &sink {
                Sink::Channel(t) => Sink::Channel(t.clone()),
                Sink::Slots(s) => Sink::Slots(s.clone()),
            };
            let s = session
                .declare_subscriber(key.clone())
                .callback(move |s| match &sink {
                    Sink::Channel(t) => {
                        let b = s.payload().to_bytes().into_owned();
                        let _ = t.send(match kind {
                            Kind::Joint => Inbox::Joint(b),
                            Kind::Pose => {
                                Inbox::Pose(b, s.attachment().map(|a| a.to_bytes().into_owned()))
                            }
                            Kind::Twist => Inbox::Twist(b),
                        });
                    }
                    Sink::Slots(slots) => {
                        let att = s.attachment().map(|a| a.to_bytes());
                        slots.put(
                            kind,
                            &s.payload().to_bytes(),
                            att.as_deref().unwrap_or_default(),
                        );
                    }
                })
                .wait()
                .map_err(NodeError::zenoh(format!("subscribing to {key}")))?;
            subs.push(s);
        }
        Ok(Subscriptions { subs })
    }

    fn undeclare(self) {
        for s in self.subs {
            let _ = s.undeclare().wait();
        }
    }
}

/// The node's publishers. The command blocks on congestion in both modes: in realtime the publisher thread
/// is the one that may wait, never the 1 kHz thread.
fn publishers(session: &zenoh::Session, keys: &Keys) -> Result<Publishers, NodeError> {
    let cc = CongestionControl::Block;
    let json = |key: &String| {
        session
            .declare_publisher(key.clone())
            .encoding(json_encoding())
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(NodeError::zenoh(format!("declaring {key}")))
    };
    Ok(Publishers {
        command: session
            .declare_publisher(keys.effort_command.clone())
            .encoding(cdr_encoding(TYPE_JOINT_STATE))
            .priority(Priority::RealTime)
            .express(true)
            .congestion_control(cc)
            .wait()
            .map_err(NodeError::zenoh(format!(
                "declaring {}",
                keys.effort_command
            )))?,
        diagnostics: json(&keys.diagnostics)?,
        status: json(&keys.status_controller)?,
        handoff: None,
    })
}

fn drive(
    a: &ControllerArgs,
    session: &zenoh::Session,
    s: &Settings,
    stop: &AtomicBool,
    fmu: Option<FmuLaw>,
) -> Result<ControllerReport, NodeError> {
    let keys = Keys::new(&a.common.robot);
    let cfg = s.cfg();
    let (tx, rx) = mpsc::channel::<Inbox>();
    let slots = Arc::new(StateSlots::new());
    let sink = if a.rt.realtime {
        Sink::Slots(slots.clone())
    } else {
        Sink::Channel(tx)
    };
    let subs = Subscriptions::declare(session, &keys, sink)?;
    let mut out = publishers(session, &keys)?;
    if a.rt.realtime {
        out.handoff = Some(Handoff::default());
    }
    let names = s.plan.model.joint_names();
    let mut inp = Inputs::new(names.clone(), s.tcp() == TcpSource::Measured);
    let mut report = ControllerReport {
        node: "controller",
        robot: keys.robot.clone(),
        controller: cfg.controller.number(),
        pvc: cfg.pvc,
        k_gamma: cfg.k_gamma(),
        tcp: s.tcp(),
        t_nom: fmu.as_ref().and_then(|f| f.t_nom).unwrap_or(s.plan.t_nom()),
        start: String::new(),
        approach: None,
        path_started: false,
        metrics: None,
        counters: ControllerCounters::default(),
        step_time: LatencyStats::default(),
        path_steps_per_second: 0.0,
        aborted: None,
        scheduling: None,
    };
    let reader;
    let rx: &dyn Source = if a.rt.realtime {
        reader = SlotReader::new(&slots);
        &reader
    } else {
        &rx
    };
    let cx = StartupCtx {
        session,
        keys: &keys,
        rx,
        slots: a.rt.realtime.then_some(&*slots),
        stop,
        model: &s.plan.model,
        names: &names,
        startup_timeout: Duration::from_secs_f64(a.startup_timeout),
    };
    let r = if a.rt.realtime {
        // The 1 kHz work on this thread, switched to real time; the publisher on a thread of its own.
        let sched = rt::enter(&a.rt, NODE);
        eprintln!("{NODE}: 1 kHz thread: {}", sched.line());
        let r = std::thread::scope(|sc| {
            let publisher = std::thread::Builder::new()
                .name("controller-publisher".into())
                .spawn_scoped(sc, || {
                    rt::enter_helper(&a.rt);
                    out.publish_loop(&a.rt)
                })
                .map_err(NodeError::io("starting the publisher thread"))?;
            let r = control(a, s, &cx, &mut inp, &out, &mut report, fmu);
            if let Some(h) = &out.handoff {
                h.finish();
            }
            let _ = publisher.join();
            r
        });
        report.scheduling = Some(sched.clone());
        rt::leave(sched);
        inp.c.malformed += slots.refused();
        r
    } else {
        control(a, s, &cx, &mut inp, &out, &mut report, fmu)
    };
    subs.undeclare();
    report.counters = inp.c.clone();
    if let Err(e) = r {
        out.status("error", &e.to_string());
        return Err(e);
    }
    match &report.aborted {
        Some(why) => {
            eprintln!("{NODE}: {why}; commands stopped");
            out.status("stopped", &why.to_string());
        }
        None => {
            eprintln!("{NODE}: run finished");
            out.status("finished", "the run is over");
        }
    }
    Ok(report)
}

/// The path's control law: the FMU when there is one (taken from `fmu`), else TS-PVC in process.
fn make_law(s: &Settings, fmu: &mut Option<FmuLaw>) -> Result<Box<dyn ControlLaw>, NodeError> {
    if let Some(f) = fmu.take() {
        return Ok(Box::new(f));
    }
    let c =
        Controller::new(s.plan.clone(), s.cfg().clone()).map_err(|e| NodeError::Setup(e.into()))?;
    Ok(Box::new(c))
}

/// Start-up, the approach when needed, the path. A fault of the run ends in `report.aborted`.
fn control(
    a: &ControllerArgs,
    s: &Settings,
    cx: &StartupCtx<'_>,
    inp: &mut Inputs,
    out: &Publishers,
    report: &mut ControllerReport,
    mut fmu: Option<FmuLaw>,
) -> Result<(), NodeError> {
    let plan = &s.plan;
    let cfg = s.cfg();
    let model = &plan.model;
    // The FMU's planned start and T_nom where it reports them (it plans on its own model), else the plan's.
    let q_start = fmu
        .as_ref()
        .and_then(|f| f.q_start)
        .unwrap_or_else(|| plan.q_start());
    let t_nom = report.t_nom;
    if let Some(f) = &fmu {
        eprintln!("{NODE}: hosting the FMU {} as the path controller", f.name);
    }
    let mut data = Data::new();
    let state_timeout = Duration::from_secs_f64(a.state_timeout_ms * 1e-3);
    let dt_ns = (cfg.dt * 1e9).round() as i64;
    let lockstep = !a.rt.realtime;
    out.status(
        "starting",
        "asking the plant for a reset to the planned start",
    );
    eprintln!(
        "{NODE}: {}{} (k_gamma {}), T_nom = {:.4} s, q_start = {:?}",
        cfg.controller,
        if cfg.pvc { " + PVC" } else { "" },
        cfg.k_gamma(),
        t_nom,
        q_start
            .iter()
            .map(|v| (v * 1e4).round() / 1e4)
            .collect::<Vec<_>>()
    );
    let (how, first) = match start(cx, inp, &mut data, &q_start)? {
        Ok(v) => v,
        Err(abort) => {
            report.aborted = Some(abort);
            return Ok(());
        }
    };
    report.start = how.name().into();
    let mut approach = match how {
        Start::Reset => None,
        Start::Refused | Start::NoResetService => {
            let ap = Approach::plan(
                model,
                &mut data,
                &first.m.q,
                &q_start,
                ApproachConfig::default(),
                cfg.dt,
            )?;
            eprintln!(
                "{NODE}: approach move of {:.2} s to the planned start",
                ap.duration
            );
            out.status("approach", "moving to the planned start configuration");
            Some(ap)
        }
    };
    let limits = RunLimits {
        time_factor: a.time_factor,
        tail_ticks: a.tail_ticks,
        stop_on_violation: false,
    };
    let recorder = match &a.record {
        Some(p) => {
            // The file draws the robot without the controller model's errors (the plant's arm).
            let robot = files::read_nominal(&s.setup.model)
                .map_err(|e| NodeError::argument(e.to_string()))?;
            Some(spawn_tick_writer_drawing(
                p,
                &Default::default(),
                Some(&robot),
            )?)
        }
        None => None,
    };
    let (sender, writer) = match recorder {
        Some((tx, h)) => (Some(tx), Some(h)),
        None => (None, None),
    };
    let max_ticks = ((limits.time_factor * t_nom + cfg.settle_max_time) / cfg.dt) as usize
        + limits.tail_ticks as usize
        + 16;
    let mut sender = sender;
    let new_path = |fmu: &mut Option<FmuLaw>, sender: Option<_>| -> Result<PathTick, NodeError> {
        Ok(PathTick::new(
            make_law(s, fmu)?,
            plan.clone(),
            MetricsAccumulator::new(model.limits, limits, t_nom, cfg.dt, cfg.settle_max_time),
            Encoder::new(inp_names(model)),
            PathOptions {
                recorder: sender,
                lines: a.ticks_out.as_ref().map(|_| max_ticks),
                duration: a.duration,
                dt: cfg.dt,
            },
        ))
    };
    let mut path = match approach {
        None => Some(new_path(&mut fmu, sender.take())?),
        Some(_) => None,
    };
    let mut approach_enc = Encoder::new(inp_names(model));
    let mut approach_lines: Vec<TickLine> = Vec::new();
    let mut next_sample = Some(first);
    loop {
        let smp = match next_sample.take() {
            Some(x) => x,
            None => match inp.next(
                cx.rx,
                Instant::now() + state_timeout,
                cx.stop,
                model,
                &mut data,
            ) {
                Next::Got(x) => x,
                Next::Timeout => {
                    report.aborted = Some(Abort::Stale {
                        ms: a.state_timeout_ms,
                        last_ns: inp.last.unwrap_or(0),
                    });
                    break;
                }
                Next::Stopped => {
                    report.aborted = Some(Abort::Interrupted {
                        before_plant: false,
                    });
                    break;
                }
            },
        };
        if let Some(l) = inp.last {
            let gap = smp.stamp - l;
            if lockstep && gap > dt_ns + dt_ns / 2 {
                inp.c.out_of_sequence += 1;
                report.aborted = Some(Abort::OutOfSequence {
                    from_ns: l,
                    to_ns: smp.stamp,
                });
                break;
            }
            if !lockstep && dt_ns > 0 && gap > dt_ns + dt_ns / 2 {
                inp.c.skipped += (gap / dt_ns - 1).max(0) as u64;
            }
        }
        inp.last = Some(smp.stamp);
        inp.c.states += 1;
        if let Some(ap) = approach.as_mut() {
            let tick = ap.step(model, &mut data, &smp.m);
            approach_enc.command(smp.stamp, &tick.tau);
            approach_enc.diagnostics(&approach_diagnostics(
                smp.stamp,
                &tick.tau,
                plan,
                (smp.m.q - ap.q_to).amax(),
            ));
            out.send(&approach_enc)?;
            inp.c.commands += 1;
            if a.ticks_out.is_some() {
                approach_lines.push(TickLine {
                    stamp: smp.stamp,
                    stage: Stage::Approach,
                    phase: Phase::Settling,
                    q: smp.m.q,
                    dq: smp.m.dq,
                    effort: smp.effort,
                    tau_cmd: tick.tau,
                    tau_sent: tick.tau,
                });
            }
            if tick.done {
                report.approach = Some(ApproachReport {
                    from: ap.q_from.as_slice().to_vec(),
                    to: ap.q_to.as_slice().to_vec(),
                    duration: ap.duration,
                    ticks: ap.ticks(),
                });
                eprintln!(
                    "{NODE}: approach done after {} ticks; starting the path",
                    ap.ticks()
                );
                approach = None;
                path = Some(new_path(&mut fmu, sender.take())?);
            }
            continue;
        }
        let Some(p) = path.as_mut() else {
            break;
        };
        if !report.path_started {
            report.path_started = true;
            eprintln!("{NODE}: path controller started");
            out.status("path", "path controller started");
        }
        match p.tick(&smp) {
            Ok(o) => {
                out.send(&p.enc)?;
                inp.c.commands += 1;
                if o.clamped {
                    inp.c.clamped += 1;
                }
                if o.finished {
                    break;
                }
                let work = match cx.slots {
                    // Realtime: the states of those milliseconds answered by a helper.
                    Some(slots) if p.work_pending() => {
                        let (tau, last) = (p.last_tau, Some(smp.stamp));
                        let (r, held) = hold::hold_while(
                            slots,
                            out,
                            &inp_names(model),
                            tau,
                            last,
                            &a.rt,
                            || p.between_ticks(),
                        );
                        inp.c.held_during_work += held;
                        r
                    }
                    _ => p.between_ticks(),
                };
                match work {
                    Ok(Some(line)) => {
                        eprintln!("{NODE}: {line}");
                        out.status("path", &line);
                    }
                    Ok(None) => {}
                    Err(abort) => {
                        report.aborted = Some(abort);
                        break;
                    }
                }
            }
            Err(abort) => {
                report.aborted = Some(abort);
                break;
            }
        }
    }
    if let Some(p) = path {
        let started = p.path_start;
        report.step_time = p.step_us.stats();
        let ticks = p.step_us.total();
        let (metrics, sender, lines) = p.finish();
        if report.path_started {
            report.metrics = Some(metrics);
        }
        if let Some((_, t)) = started {
            let secs = t.elapsed().as_secs_f64();
            if secs > 0.0 {
                report.path_steps_per_second = ticks as f64 / secs;
            }
        }
        approach_lines.extend(lines);
        drop(sender);
    }
    drop(sender);
    if let (Some(h), Some(path)) = (writer, &a.record) {
        let stats = join_tick_writer(h, path)?;
        eprintln!(
            "{NODE}: recorded {} messages to {}{}",
            stats.total_messages,
            stats.path.display(),
            if stats.dropped > 0 {
                format!(" ({} ticks dropped: the writer fell behind)", stats.dropped)
            } else {
                String::new()
            }
        );
    }
    if let Some(p) = &a.ticks_out {
        write_ticks(p, &approach_lines)?;
    }
    Ok(())
}

fn inp_names(model: &tspvc_controller::model::Model) -> Vec<String> {
    model.joint_names()
}
