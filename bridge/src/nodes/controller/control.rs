//! The controller node's loop: the approach move when there is one, then the path, one tick per complete
//! state, until the stop rule (s = 1 plus a tail, `--duration`) or a fault.
//!
//! The work of a path tick is [`PathTick::tick`]: the control law, the clamp, the encoded command and
//! diagnostics, the metrics, the recording and the CSV line. It allocates nothing (with `--ticks-out` the
//! lines go to a buffer reserved for the longest run; a counting-allocator test in
//! `bridge/tests/tick_alloc.rs` checks the tick), so the loop's time goes to the law and the transport.

use super::inputs::Sample;
use super::outputs::{Encoder, TickLine};
use super::report::Abort;
use crate::util::Window;
use std::sync::Arc;
use std::time::Instant;
use tspvc_controller::controller::{Command, Diagnostics, PathState, Phase, StepStatus};
use tspvc_controller::law::ControlLaw;
use tspvc_controller::model::Limits;
use tspvc_controller::plan::Plan;
use tspvc_plant_sim::run::{MetricsAccumulator, RunMetrics, TickRecord};
use tspvc_record::{DiagnosticsMsg, Stage, TickSender};

/// Step times kept for the statistics (the most recent ones).
pub const STEP_WINDOW: usize = 1 << 16;

/// What a path tick produced besides the encoded outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PathOut {
    /// τ was clamped to the torque limits before sending.
    pub clamped: bool,
    /// The stop rule says this was the last tick.
    pub finished: bool,
}

/// Everything a path tick needs, made before the first one.
pub struct PathTick {
    law: Box<dyn ControlLaw>,
    plan: Arc<Plan>,
    limits: Limits,
    acc: MetricsAccumulator,
    pub enc: Encoder,
    recorder: Option<TickSender>,
    /// The record of the last tick, completed with the applied torque the next state reports.
    pending: Option<TickRecord>,
    lines: Option<Vec<TickLine>>,
    pub step_us: Window,
    /// The stamp of the first path tick and when it ran.
    pub path_start: Option<(i64, Instant)>,
    /// Run this long (s of state time) instead of the stop rule.
    duration: Option<f64>,
    dt_ns: i64,
    /// The torque of the last command sent.
    pub last_tau: tspvc_controller::model::Vector7,
}

/// The options of a path run.
pub struct PathOptions {
    /// Where each tick is recorded (`--record`).
    pub recorder: Option<TickSender>,
    /// Keep a CSV line per tick (`--ticks-out`), reserved for this many ticks.
    pub lines: Option<usize>,
    /// Run this long (s of state time) instead of the stop rule (`--duration`).
    pub duration: Option<f64>,
    /// The control interval (s).
    pub dt: f64,
}

impl PathTick {
    pub fn new(
        law: Box<dyn ControlLaw>,
        plan: Arc<Plan>,
        acc: MetricsAccumulator,
        enc: Encoder,
        opts: PathOptions,
    ) -> PathTick {
        PathTick {
            limits: plan.model.limits,
            law,
            plan,
            acc,
            enc,
            recorder: opts.recorder,
            pending: None,
            lines: opts.lines.map(Vec::with_capacity),
            step_us: Window::new(STEP_WINDOW),
            path_start: None,
            duration: opts.duration,
            dt_ns: (opts.dt * 1e9).round() as i64,
            last_tau: Default::default(),
        }
    }

    /// Whether the law has work between ticks now.
    pub fn work_pending(&self) -> bool {
        self.law.work_pending()
    }

    /// The law's work between ticks (the load identification after the settle phase), after the command
    /// is sent; a line to report when it did something.
    pub fn between_ticks(&mut self) -> Result<Option<String>, Abort> {
        self.law
            .between_ticks()
            .map_err(|e| Abort::Law(e.to_string()))
    }

    /// One path tick on the state `s`; the command and diagnostics are then in `self.enc`.
    pub fn tick(&mut self, s: &Sample) -> Result<PathOut, Abort> {
        if let Some(mut p) = self.pending.take() {
            p.tau_applied = s.effort;
            if let Some(tx) = &self.recorder {
                let _ = tx.send(&p);
            }
        }
        let base = self.path_start.get_or_insert((s.stamp, Instant::now())).0;
        let t_step = Instant::now();
        let cmd = self.law.step(&s.m).map_err(|e| Abort::Law(e.to_string()))?;
        self.step_us.push(t_step.elapsed().as_secs_f64() * 1e6);
        if cmd.status != StepStatus::Ok {
            return Err(Abort::Status(format!("{:?}", cmd.status)));
        }
        let r_d = self.plan.path.eval(cmd.diag.s).r;
        let mut tau = cmd.tau;
        let clamped = self.limits.clamp_torque(&mut tau);
        self.last_tau = tau;
        self.enc.command(s.stamp, &tau);
        self.enc
            .diagnostics(&DiagnosticsMsg::new(s.stamp, Stage::Path, &cmd, &r_d));
        self.acc.push(&s.m, &s.p_e, &s.r_e, &cmd, &r_d);
        if let Some(lines) = &mut self.lines {
            lines.push(TickLine {
                stamp: s.stamp,
                stage: Stage::Path,
                phase: cmd.diag.phase,
                q: s.m.q,
                dq: s.m.dq,
                effort: s.effort,
                tau_cmd: cmd.diag.tau_law,
                tau_sent: tau,
            });
        }
        if self.recorder.is_some() {
            self.pending = Some(TickRecord {
                time: (s.stamp - base) as f64 * 1e-9,
                q: s.m.q,
                dq: s.m.dq,
                tau_applied: tau,
                command: cmd,
                p_e: s.p_e,
                r_e: s.r_e,
                r_d,
            });
        }
        let finished = match self.duration {
            Some(d) => (s.stamp - base + self.dt_ns) as f64 * 1e-9 >= d,
            None => self.acc.should_stop(self.law.phase()),
        };
        Ok(PathOut { clamped, finished })
    }

    /// Ends the path: the metrics, the recorder (its last record sent), the CSV lines.
    pub fn finish(mut self) -> (RunMetrics, Option<TickSender>, Vec<TickLine>) {
        if let (Some(p), Some(tx)) = (self.pending.take(), &self.recorder) {
            let _ = tx.send(&p);
        }
        let metrics = self
            .acc
            .finish(self.law.t_end(), self.law.infeasible_ticks());
        (metrics, self.recorder, self.lines.unwrap_or_default())
    }
}

/// The diagnostics of an approach tick: at rest at the path start, the reference `p_d(0)`, R_d(0).
pub fn approach_diagnostics(
    stamp: i64,
    tau: &tspvc_controller::model::Vector7,
    plan: &Plan,
    position_error: f64,
) -> DiagnosticsMsg {
    let start = plan.path.eval(0.0);
    let mut cmd = Command {
        tau: *tau,
        status: StepStatus::Ok,
        diag: Diagnostics::of_state(&PathState::start(), 0.0),
    };
    cmd.diag.p_d = start.p;
    let mut d = DiagnosticsMsg::new(stamp, Stage::Approach, &cmd, &start.r);
    d.position_error = position_error;
    d.phase = Phase::Settling;
    d
}
