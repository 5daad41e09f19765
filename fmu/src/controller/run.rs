//! A planned controller: the plan of the setup in force, the TS-PVC controller on it, and the command of the
//! last tick, which the outputs show (`cmd.tau`, `cmd.diag`; no copy of them).

use super::parameters::Setup;
use super::variables::*;
use crate::error::FmuError;
use crate::finite_or_1e300;
use crate::fmi2::log::{Category, Logger};
use crate::model::StepOk;
use nalgebra::Vector3;
use std::sync::Arc;
use std::time::Instant;
use tspvc_controller::controller::{
    Command, Controller, Diagnostics, LoadIdentification, Measurement, Phase, StepStatus,
    TcpMeasurement,
};
use tspvc_controller::geometry;
use tspvc_controller::model::{Model, Vector7, NJ};
use tspvc_controller::plan::Plan;

#[derive(Clone, Debug)]
pub struct Run {
    pub plan: Arc<Plan>,
    controller: Controller,
    dt: f64,
    measured_pose: bool,
    /// The command of the last tick; before the first, no torque at rest at the path start.
    last: Command,
}

fn phase_name(p: Phase) -> &'static str {
    match p {
        Phase::Settling => "settling",
        Phase::Path => "path",
        Phase::Done => "done",
    }
}

impl Run {
    /// Plans the setup's path on the controller's model of `nominal` and builds the controller.
    pub fn new(setup: &Setup, nominal: &Model, log: &Logger) -> Result<Run, FmuError> {
        // The duration of each planning stage, for the log (the library has no clock).
        let mut ms = [0.0; 3];
        let mut since = Instant::now();
        let plan = setup.plan_observed(nominal, &mut |stage| {
            ms[stage as usize] = since.elapsed().as_secs_f64() * 1e3;
            since = Instant::now();
        })?;
        let plan = Arc::new(plan);
        let ctrl = setup.controller.clone();
        let (dt, measured_pose) = (ctrl.dt, ctrl.measured_pose);
        let controller = Controller::new(plan.clone(), ctrl)?;
        log.event(|| {
            format!(
                "planned on {} (lengths x {}, masses x {}): T_nom = {:.6} s, q_start = {:?}; IK {:.2} ms, \
                 TOPP coefficients {:.2} ms, TOPP {:.2} ms",
                plan.model.name,
                setup.model.length_scale,
                setup.model.mass_scale,
                plan.t_nom(),
                plan.q_start().as_slice(),
                ms[0],
                ms[1],
                ms[2]
            )
        });
        let mut diag = Diagnostics::of_state(controller.state(), dt);
        diag.p_d = plan.path.eval(0.0).p;
        let last = Command {
            tau: Vector7::zeros(),
            status: StepStatus::Ok,
            diag,
        };
        Ok(Run {
            plan,
            controller,
            dt,
            measured_pose,
            last,
        })
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// A Real output or calculated parameter; None for any other key.
    #[inline]
    pub fn real(&self, key: Key) -> Option<f64> {
        let d = &self.last.diag;
        Some(match key {
            Key::Tau(i) => *self.last.tau.get(i)?,
            Key::TNom => self.plan.t_nom(),
            Key::QStart(i) => *self.plan.q_start().get(i)?,
            Key::S => d.s,
            Key::SDot => d.s_dot,
            Key::SDdot => d.s_ddot,
            Key::Gamma => d.gamma,
            Key::SDdotMin => finite_or_1e300(d.s_ddot_min),
            Key::SDdotMax => finite_or_1e300(d.s_ddot_max),
            Key::SDdotCap => finite_or_1e300(d.s_ddot_cap),
            Key::Pd(i) => *d.p_d.get(i)?,
            Key::QuatD(i) => *geometry::wxyz(&self.plan.path.eval(d.s).r).get(i)?,
            Key::TorqueExcess => d.torque_excess,
            Key::TEnd => self.controller.state().t_end.unwrap_or(0.0),
            _ => return None,
        })
    }

    /// The phase of the last tick (0 settling, 1 path, 2 done).
    pub fn phase(&self) -> i32 {
        self.last.diag.phase as i32
    }

    pub fn feasible(&self) -> bool {
        self.last.diag.feasible
    }

    pub fn saturated(&self) -> bool {
        self.last.diag.saturated
    }

    /// One tick on the measurement of the inputs (no allocation unless a message is logged, or on the one
    /// step where the settle phase ends and the load identification replans).
    pub fn step(
        &mut self,
        inputs: &[f64; IN_LEN],
        t: f64,
        h: f64,
        log: &Logger,
    ) -> Result<StepOk, FmuError> {
        let dt = self.dt;
        if (h - dt).abs() > 1e-9 * dt {
            return Err(FmuError::StepNotDt { h, dt });
        }
        let m = measurement(inputs, self.measured_pose)?;
        let before = self.controller.state().phase;
        self.last = self.controller.step(&m);
        if self.controller.identification_pending() {
            // Once, at the end of the settle phase: this doStep takes a few milliseconds longer.
            match self.controller.identify_load() {
                Ok(Some(id)) => {
                    if log.enabled(Category::Events) {
                        log.log(Category::Events, &format!("t = {t}: {}", id.describe()));
                    }
                }
                Ok(None) => {}
                Err(e) => {
                    if log.enabled(Category::Warning) {
                        log.log(
                            Category::Warning,
                            &format!("t = {t}: {}", LoadIdentification::failed(&e)),
                        );
                    }
                }
            }
        }
        let st = self.controller.state();
        if st.phase != before && log.enabled(Category::Events) {
            let msg = match st.phase {
                Phase::Path => format!(
                    "t = {t}: {} -> path, the path clock starts",
                    phase_name(before)
                ),
                Phase::Done => format!(
                    "t = {t}: s reached 1 after T = {:.6} s on the path clock",
                    st.t_end.unwrap_or(0.0)
                ),
                Phase::Settling => format!("t = {t}: -> settling"),
            };
            log.log(Category::Events, &msg);
        }
        match self.last.status {
            StepStatus::Ok => Ok(StepOk::Ok),
            StepStatus::Singular => Ok(StepOk::Warning(format!(
                "t = {t}: a factorisation of the mass matrix or of the operational-space inertia failed; \
                 the previous torque is held"
            ))),
            StepStatus::InvalidMeasurement(field) => Err(FmuError::Measurement { t, field }),
        }
    }
}

/// The measurement of the inputs q, dq and, when the controller takes it, the TCP's p_e, quat_e, v_e, w_e.
fn measurement(x: &[f64; IN_LEN], measured_pose: bool) -> Result<Measurement, FmuError> {
    let v3 = |o: usize| Vector3::new(x[o], x[o + 1], x[o + 2]);
    let tcp = if measured_pose {
        let q = [x[IN_QUAT], x[IN_QUAT + 1], x[IN_QUAT + 2], x[IN_QUAT + 3]];
        Some(TcpMeasurement {
            p: v3(IN_PE),
            r: geometry::rotation_from_wxyz(&q, "quat_e")?,
            v: v3(IN_VE),
            w: v3(IN_WE),
        })
    } else {
        None
    };
    Ok(Measurement {
        q: Vector7::from_column_slice(&x[IN_Q..IN_Q + NJ]),
        dq: Vector7::from_column_slice(&x[IN_DQ..IN_DQ + NJ]),
        tcp,
    })
}
