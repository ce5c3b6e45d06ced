//! The interface the run loop (`eatc train`) drives: EAT-C's [`Trainer`] and
//! every baseline implement [`Strategy`], so all of them are trained,
//! evaluated, logged and checkpointed by the same code.

use super::{Counters, EvalReport, TaskReport, Trainer, TrainerConfig, TrainerState};
use crate::{
    Agent, EnvGenerator, Persist, PersistError, Perturbable, Planner, Restore, TrainError,
};
use serde::{de::DeserializeOwned, Serialize};
use std::path::Path;

/// A training method behind the common run loop. Its whole training state
/// is written and read through [`Persist`] (under a folder the caller
/// creates).
pub trait Strategy: Persist {
    /// The trainer settings (budget, evaluation and checkpoint periods).
    fn config(&self) -> &TrainerConfig;
    /// Environment steps of training so far.
    fn env_steps(&self) -> u64;
    /// Training episodes so far.
    fn episodes(&self) -> u64;
    /// Whether the step budget is spent.
    fn done(&self) -> bool {
        self.env_steps() >= self.config().total_env_steps
    }
    /// One unit of training (a sampled task and its episodes).
    fn train_task(&mut self) -> Result<TaskReport, TrainError>;
    /// The test protocol on `tasks` tasks of each held-out split; must not
    /// change the course of training.
    fn evaluate(&mut self, tasks: usize) -> Result<EvalReport, TrainError>;
    /// Counters since the last call (and reset them).
    fn take_counters(&mut self) -> Counters;
    /// The counters since the last [`Strategy::take_counters`], left as
    /// they are (for training-statistics rows between evaluations).
    fn counters(&self) -> &Counters;
}

/// Write `value` as JSON to `dir/name`.
pub fn save_json<T: Serialize + ?Sized>(
    dir: &Path,
    name: &str,
    value: &T,
) -> Result<(), PersistError> {
    let path = dir.join(name);
    let text = serde_json::to_string(value).map_err(|e| PersistError::Decode {
        path: path.display().to_string(),
        context: "serialising".into(),
        source: Box::new(e),
    })?;
    std::fs::write(&path, text).map_err(|source| PersistError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// Read JSON written by [`save_json`]; a corrupt file is an error naming it.
pub fn load_json<T: DeserializeOwned>(dir: &Path, name: &str) -> Result<T, PersistError> {
    let path = dir.join(name);
    let text = std::fs::read_to_string(&path).map_err(|source| PersistError::Io {
        path: path.display().to_string(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| PersistError::Decode {
        path: path.display().to_string(),
        context: "corrupt checkpoint file".into(),
        source: Box::new(e),
    })
}

/// Save a component into the subdirectory `dir/name`.
pub fn save_part<T: Persist + ?Sized>(
    dir: &Path,
    name: &str,
    part: &T,
) -> Result<(), PersistError> {
    let sub = dir.join(name);
    std::fs::create_dir_all(&sub).map_err(|source| PersistError::Io {
        path: sub.display().to_string(),
        source,
    })?;
    part.save(&sub)
}

/// Load a component from the subdirectory `dir/name`.
pub fn load_part<T: Persist + ?Sized>(
    dir: &Path,
    name: &str,
    part: &mut T,
) -> Result<(), PersistError> {
    part.load(&dir.join(name))
}

impl<E, A, P, G> Strategy for Trainer<E, A, P, G>
where
    E: Perturbable + Restore,
    A: Agent + Persist,
    P: Planner + Persist,
    G: EnvGenerator + Persist,
{
    fn config(&self) -> &TrainerConfig {
        Trainer::config(self)
    }
    fn env_steps(&self) -> u64 {
        Trainer::env_steps(self)
    }
    fn episodes(&self) -> u64 {
        self.state().episodes
    }
    fn train_task(&mut self) -> Result<TaskReport, TrainError> {
        Trainer::train_task(self)
    }
    fn evaluate(&mut self, tasks: usize) -> Result<EvalReport, TrainError> {
        Trainer::evaluate(self, tasks)
    }
    fn take_counters(&mut self) -> Counters {
        Trainer::take_counters(self)
    }
    fn counters(&self) -> &Counters {
        &self.state().counters
    }
}

/// The trainer's checkpoint: `trainer.json` (its state) and one folder per
/// component (`agent/`, `planner/`, `envgen/`, and `teacher/` when it has one).
impl<E, A, P, G> Persist for Trainer<E, A, P, G>
where
    E: Perturbable + Restore,
    A: Agent + Persist,
    P: Planner + Persist,
    G: EnvGenerator + Persist,
{
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        save_json(dir, "trainer.json", self.state())?;
        save_part(dir, "agent", &self.agent)?;
        save_part(dir, "planner", &self.planner)?;
        save_part(dir, "envgen", &self.generator)?;
        if let Some(t) = &self.teacher {
            save_part(dir, "teacher", &**t)?;
        }
        Ok(())
    }
    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        let state: TrainerState = load_json(dir, "trainer.json")?;
        load_part(dir, "agent", &mut self.agent)?;
        load_part(dir, "planner", &mut self.planner)?;
        load_part(dir, "envgen", &mut self.generator)?;
        if let Some(t) = self.teacher.as_mut() {
            load_part(dir, "teacher", &mut **t)?;
        }
        self.set_state(state);
        Ok(())
    }
}
