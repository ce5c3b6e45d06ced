//! The extension point for curriculum baselines that drive the flat (or the
//! EAT-C) trainer from outside: a [`Teacher`] picks the training task, may
//! change the environment after the reset (ALP-GMM sets θ), sees every
//! transition (VDS trains its Q-ensemble on them) and every episode's outcome
//! (ALP-GMM's learning progress). The trainer owns it as a boxed trait object,
//! so adding a teacher adds no type parameter.

use crate::{Agent, Persist, Perturbation, Rng, Stats, TaskRef, TrainError, Transition};

/// How one training episode went, as a teacher sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeOutcome {
    /// The task.
    pub task: TaskRef,
    /// Sum of environment rewards over the episode's last (layer-0) pass.
    pub ret: f32,
    /// Whether the task was solved.
    pub solved: bool,
    /// Environment steps of the whole episode.
    pub steps: usize,
}

/// A curriculum over tasks and environment parameters (see the module docs).
/// Every method has a default that does nothing, so a teacher implements only
/// the hooks it needs; its state is checkpointed through [`Persist`] (under
/// `teacher/` of the trainer's checkpoint).
pub trait Teacher<E: ?Sized>: Persist {
    /// The method's name (for errors and logs).
    fn name(&self) -> &'static str;
    /// Choose the next training task; `None` = uniform over the training split.
    fn choose_task(
        &mut self,
        env: &mut E,
        agent: &mut dyn Agent,
        rng: &mut Rng,
    ) -> Result<Option<TaskRef>, TrainError> {
        let _ = (env, agent, rng);
        Ok(None)
    }
    /// Called right after the reset into a training task, before E_0 is saved:
    /// change the environment (θ, start, goal). Returns the outcome of a
    /// proposed change (counted in the infeasible-proposal rate), or `None`.
    fn prepare(&mut self, env: &mut E, rng: &mut Rng) -> Option<Perturbation> {
        let _ = (env, rng);
        None
    }
    /// Every stored training transition.
    fn observe(&mut self, t: &Transition<'_>) {
        let _ = t;
    }
    /// The end of a training episode.
    fn episode_end(&mut self, outcome: &EpisodeOutcome) {
        let _ = outcome;
    }
    /// Train the teacher's own models (called when the agent trains).
    fn train(&mut self, rng: &mut Rng) -> Result<Stats, TrainError> {
        let _ = rng;
        Ok(Stats::default())
    }
}
