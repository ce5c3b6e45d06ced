//! The learners behind `eatc-core`'s traits: [`Sac`] and [`DiscreteSac`] are
//! [`eatc_core::Agent`]s, and all three learners are [`eatc_core::Persist`]
//! (their checkpoint directories, replay buffer included).

use crate::{DiscreteSac, ReplaySave, Sac};
use eatc_core::{ActMode, Agent, Persist, PersistError, Rng, Stats, TrainError};
use std::path::Path;

fn train_err(e: crate::RlError) -> TrainError {
    TrainError::caused_by("agent", "the SAC update failed", e)
}

fn persist_err(dir: &Path, e: crate::RlError) -> PersistError {
    PersistError::Decode {
        path: dir.display().to_string(),
        context: "the learner's checkpoint".into(),
        source: Box::new(e),
    }
}

/// The trainer owns the run's RNG (it is in the trainer's checkpoint); the
/// learner's own RNG slot in its checkpoint is unused by the trainer.
fn unused_rng() -> Rng {
    eatc_core::rng_from_seed(0)
}

/// `Agent` and `Persist` for a SAC learner (`Sac`, `DiscreteSac`: the same
/// inherent API); the named fields of its update statistics are added to the
/// stats under their own names.
macro_rules! sac_agent {
    ($ty:ty $(, $field:ident)*) => {
        impl Agent for $ty {
            fn act(&mut self, input: &[f32], mode: ActMode, rng: &mut Rng, action: &mut [f32]) {
                <$ty>::act(self, input, mode, rng, action);
            }

            fn observe(&mut self, t: &eatc_core::Transition<'_>) {
                self.store(t);
            }

            fn train(&mut self, steps: usize, rng: &mut Rng) -> Result<Stats, TrainError> {
                let mut stats = Stats::default();
                if !self.learning_started() {
                    return Ok(stats);
                }
                let mut last = None;
                for _ in 0..steps {
                    last = Some(self.update(rng).map_err(train_err)?);
                }
                if let Some(s) = last {
                    stats.set("critic_loss", s.critic_loss as f64);
                    stats.set("actor_loss", s.actor_loss as f64);
                    stats.set("alpha", s.alpha as f64);
                    stats.set("entropy", s.entropy as f64);
                    $(stats.set(stringify!($field), s.$field as f64);)*
                }
                Ok(stats)
            }
        }

        impl Persist for $ty {
            fn save(&self, dir: &Path) -> Result<(), PersistError> {
                <$ty>::save(self, dir, &unused_rng(), ReplaySave::Include).map_err(|e| persist_err(dir, e))
            }

            fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
                let (loaded, _) = <$ty>::load(dir).map_err(|e| persist_err(dir, e))?;
                *self = loaded;
                Ok(())
            }
        }
    };
}

sac_agent!(Sac, q_mean, q_max, target_max);
sac_agent!(DiscreteSac, q_mean, q_max, target_max);
