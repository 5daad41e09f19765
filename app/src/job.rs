//! What every long job of the application shares: its worker threads and its progress lines.

use std::sync::Arc;
use tspvc_controller::config::ControllerConfig;
use tspvc_controller::model::Model;
use tspvc_controller::plan::{Plan, PlanError};
use tspvc_plant_sim::plant::PlantConfig;
use tspvc_plant_sim::run::RunError;
use tspvc_plant_sim::tune::{tune, TuneResult};

/// A failure of the study or the experiment: the plan, or a run.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Run(#[from] RunError),
}

/// The worker threads and the progress output of a job (the study, the experiment, the sweep).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Job {
    pub threads: usize,
    /// Print progress on stderr.
    pub progress: bool,
}

impl Default for Job {
    fn default() -> Self {
        Job {
            threads: tspvc_plant_sim::parallel::default_threads(),
            progress: true,
        }
    }
}

impl Job {
    /// No progress output, the available cores.
    pub fn quiet() -> Self {
        Job {
            progress: false,
            ..Job::default()
        }
    }

    /// A progress line on stderr, unless quiet.
    pub fn say(&self, msg: &str) {
        if self.progress {
            eprintln!("{msg}");
        }
    }

    /// Tunes k_γ of `ctrl` against `plant` ([`tune`]) and says "  {label}: k_gamma = …{note}".
    pub fn tune(
        &self,
        (plan, nominal): (&Arc<Plan>, &Model),
        ctrl: &ControllerConfig,
        plant: &PlantConfig,
        (label, note): (&str, &str),
    ) -> Result<TuneResult, RunError> {
        let r = tune(plan, nominal, ctrl, plant, self.threads)?;
        let k = r
            .k_gamma
            .map_or("none <= 3000".into(), |k| format!("{k:.1}"));
        self.say(&format!("  {label}: k_gamma = {k}{note}"));
        Ok(r)
    }
}
