//! The metrics of a run over the network, tick by tick.
//!
//! This is a copy of the metric arithmetic of `tspvc_sim::run::run` (plant-sim/src/run.rs), which keeps it
//! inside its loop: the same sums, maxima, counts, stop rule and final formulas in the same order, so that a
//! lockstep run over zenoh gives the same `RunMetrics`, bit for bit. The test
//! `bridge/tests/network.rs::lockstep_run_is_bit_identical_to_the_in_process_run` compares the two; if run.rs
//! changes, that test fails until this file follows (or both use one function exported by run.rs).

use nalgebra::{Matrix3, Vector3};
use tspvc::controller::{Command, Measurement, Phase};
use tspvc::model::{Limits, NJ};
use tspvc_sim::run::{angle_between, RunLimits, RunMetrics};

/// The running sums of one run.
#[derive(Clone, Debug)]
pub struct MetricsAccumulator {
    lim: Limits,
    limits: RunLimits,
    t_nom: f64,
    dt: f64,
    max_path_ticks: u64,
    max_settle: u64,
    sum_p2: f64,
    sum_a2: f64,
    emax_p: f64,
    emax_a: f64,
    viol_ticks: u64,
    max_excess: f64,
    min_gamma: f64,
    path_ticks: u64,
    vel_ticks: u64,
    pos_ticks: u64,
    settle_ticks: u64,
    tail: u64,
}

impl MetricsAccumulator {
    /// `lim`: the controller model's limits; `t_nom`: the plan's T_nom; `dt`: the control interval;
    /// `settle_max_time`: the controller's.
    pub fn new(lim: Limits, limits: RunLimits, t_nom: f64, dt: f64, settle_max_time: f64) -> Self {
        MetricsAccumulator {
            lim,
            limits,
            t_nom,
            dt,
            max_path_ticks: (limits.time_factor * t_nom / dt).ceil() as u64,
            max_settle: (settle_max_time / dt).ceil() as u64 + 1,
            sum_p2: 0.0,
            sum_a2: 0.0,
            emax_p: 0.0,
            emax_a: 0.0,
            viol_ticks: 0,
            max_excess: 0.0,
            min_gamma: 1.0,
            path_ticks: 0,
            vel_ticks: 0,
            pos_ticks: 0,
            settle_ticks: 0,
            tail: 0,
        }
    }

    /// One tick: the measurement, the TCP it reported (p_e, R_e: the plant's truth), the command, and R_d(s).
    pub fn push(
        &mut self,
        m: &Measurement,
        p_e: &Vector3<f64>,
        r_e: &Matrix3<f64>,
        cmd: &Command,
        r_d: &Matrix3<f64>,
    ) {
        let lim = &self.lim;
        match cmd.diag.phase {
            Phase::Settling => self.settle_ticks += 1,
            Phase::Path => {
                self.path_ticks += 1;
                let ep = (cmd.diag.p_d - p_e).norm();
                let ea = angle_between(r_e, r_d);
                self.sum_p2 += ep * ep;
                self.sum_a2 += ea * ea;
                self.emax_p = self.emax_p.max(ep);
                self.emax_a = self.emax_a.max(ea);
                let excess = (0..NJ)
                    .map(|i| (cmd.tau[i] - lim.tau_max[i]).max(lim.tau_min[i] - cmd.tau[i]))
                    .fold(0.0, f64::max);
                if excess > 1e-9 {
                    self.viol_ticks += 1;
                }
                self.max_excess = self.max_excess.max(excess);
                self.min_gamma = self.min_gamma.min(cmd.diag.gamma);
                if (0..NJ).any(|i| m.dq[i].abs() > lim.qd_max[i]) {
                    self.vel_ticks += 1;
                }
                if (0..NJ).any(|i| m.q[i] < lim.q_min[i] || m.q[i] > lim.q_max[i]) {
                    self.pos_ticks += 1;
                }
            }
            Phase::Done => self.tail += 1,
        }
    }

    /// The stop rule of `run` after the command of a tick was applied; `phase_after` is the controller's
    /// phase after the tick.
    pub fn should_stop(&self, phase_after: Phase) -> bool {
        let stop = self.limits.stop_on_violation && self.viol_ticks > 0;
        let done = phase_after == Phase::Done && self.tail >= self.limits.tail_ticks;
        stop || done
            || self.path_ticks >= self.max_path_ticks
            || self.settle_ticks > self.max_settle
    }

    /// The metrics; `t_end` and `infeasible_ticks` come from the controller's state.
    pub fn finish(&self, t_end: Option<f64>, infeasible_ticks: u64) -> RunMetrics {
        let completed = t_end.is_some();
        let t = t_end.unwrap_or(self.path_ticks as f64 * self.dt);
        let n = self.path_ticks.max(1) as f64;
        RunMetrics {
            completed,
            t,
            dp: (t - self.t_nom) / self.t_nom,
            rmse_pos_mm: (self.sum_p2 / n).sqrt() * 1e3,
            rmse_angle_rad: (self.sum_a2 / n).sqrt(),
            emax_pos_mm: self.emax_p * 1e3,
            emax_angle_rad: self.emax_a,
            torque_violation_ticks: self.viol_ticks,
            max_torque_excess_nm: self.max_excess,
            infeasible_ticks,
            min_gamma: self.min_gamma,
            velocity_limit_ticks: self.vel_ticks,
            position_limit_ticks: self.pos_ticks,
            ticks: self.path_ticks,
            settle_ticks: self.settle_ticks,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use tspvc::config::Nullspace;
    use tspvc::controller::Controller;
    use tspvc::model::Model;
    use tspvc::path::PathDescription;
    use tspvc::plan::{Plan, PlanConfig};
    use tspvc_sim::plant::{Plant, PlantConfig};
    use tspvc_sim::run::run;
    use tspvc_sim::study::study_controller;

    /// The accumulator driven by an in-process loop gives exactly `run`'s metrics.
    #[test]
    fn accumulator_reproduces_run_metrics() {
        let nominal = Model::panda();
        let model = nominal.perturbed(1.05, 1.0).unwrap();
        let plan = Arc::new(
            Plan::new(
                model,
                PathDescription::paper_circle(),
                PlanConfig::default(),
            )
            .unwrap(),
        );
        let cfg = study_controller(Nullspace::Damping, true, Some(750.0));
        let pc = PlantConfig {
            mass_scale: 1.1,
            ..PlantConfig::default()
        };
        let reference = run(&plan, &nominal, &cfg, &pc, &RunLimits::default(), false).unwrap();
        let mut ctrl = Controller::new(plan.clone(), cfg.clone()).unwrap();
        let mut plant = Plant::new(&nominal, pc, plan.q_start()).unwrap();
        let mut acc = MetricsAccumulator::new(
            plan.model.limits,
            RunLimits::default(),
            plan.t_nom(),
            cfg.dt,
            cfg.settle_max_time,
        );
        loop {
            let m = plant.measure();
            let cmd = ctrl.step(&m);
            let tcp = m.tcp.unwrap();
            acc.push(&m, &tcp.p, &tcp.r, &cmd, &plan.path.eval(cmd.diag.s).r);
            plant.step(&cmd.tau).unwrap();
            if acc.should_stop(ctrl.state().phase) {
                break;
            }
        }
        let st = ctrl.state();
        assert_eq!(acc.finish(st.t_end, st.infeasible_ticks), reference.metrics);
    }
}
