//! The learner-side traits the orchestrator composes: the goal-conditioned
//! [`Agent`], the sub-goal [`Planner`] and the [`EnvGenerator`]. Concrete
//! learners live in other crates (`eatc-rl`, `eatc-planner`, `eatc-envgen`);
//! `eatc-core` only names the contracts and the data that crosses them.

use crate::Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// Whether a policy explores (samples) or acts deterministically (evaluation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ActMode {
    /// Sample from the policy (training).
    Explore,
    /// The policy's mode / mean (evaluation).
    Deterministic,
}

/// One agent transition. `obs`/`next_obs` are the agent's full inputs
/// (environment observation ⊕ sub-goal features, see [`crate::trainer::agent_input`]).
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    /// Input before the action.
    pub obs: &'a [f32],
    /// The action taken (a discrete index is one `f32`).
    pub action: &'a [f32],
    /// Reward (environment reward plus sub-goal reward).
    pub reward: f32,
    /// The true next input (also at a truncation or reset: never the reset's).
    pub next_obs: &'a [f32],
    /// True terminal (sub-goal reached, task solved, failure): no bootstrap.
    pub terminated: bool,
    /// Cut by a budget or the horizon: bootstrap from `next_obs`.
    pub truncated: bool,
    /// The sub-goal the transition was collected for (already part of
    /// `obs`/`next_obs`; a learner may store it beside them, e.g. for
    /// relabelling). The trainer always fills it; empty when there is none.
    pub goal: &'a [f32],
}

/// Scalar training statistics of one learner update, by name: plain names
/// such as `critic_loss`, `alpha` or `policy_loss` (a learner may group its
/// own with a `/`, e.g. `poet/iteration`). The caller files them under the
/// component, e.g. the `eatc` binary's metrics columns
/// `losses/agent_critic_loss` and `agent/alpha` (docs/RUNS.md, "Metric keys").
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats(pub Vec<(String, f64)>);

impl Stats {
    /// Add or overwrite a named value.
    pub fn set(&mut self, key: &str, value: f64) {
        match self.0.iter_mut().find(|(k, _)| k == key) {
            Some(slot) => slot.1 = value,
            None => self.0.push((key.to_string(), value)),
        }
    }
    /// Look a value up.
    pub fn get(&self, key: &str) -> Option<f64> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }
}

/// A learner failed (NaN/inf in a loss or parameter, bad data).
#[derive(Debug, Clone, thiserror::Error)]
#[error("{component}: {message}")]
pub struct TrainError {
    /// Which component (`agent`, `planner`, `envgen`).
    pub component: String,
    /// What went wrong, naming the loss and step.
    pub message: String,
    /// The learner's own error behind it, when there is one (kept as the
    /// [`source`](std::error::Error::source), so `anyhow`'s `{:#}` prints it).
    #[source]
    pub source: Option<Arc<dyn std::error::Error + Send + Sync>>,
}

impl TrainError {
    /// A failure of `component` with no underlying error.
    pub fn new(component: impl Into<String>, message: impl Into<String>) -> Self {
        TrainError {
            component: component.into(),
            message: message.into(),
            source: None,
        }
    }

    /// A failure of `component` caused by `source`; `message` says what was
    /// being done.
    pub fn caused_by(
        component: impl Into<String>,
        message: impl Into<String>,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        TrainError {
            component: component.into(),
            message: message.into(),
            source: Some(Arc::new(source)),
        }
    }
}

/// Equal when component and message are (the sources are compared by text).
impl PartialEq for TrainError {
    fn eq(&self, other: &Self) -> bool {
        self.component == other.component
            && self.message == other.message
            && self.source.as_ref().map(|e| e.to_string())
                == other.source.as_ref().map(|e| e.to_string())
    }
}

/// Saving or loading a component's checkpoint failed.
#[derive(Debug, thiserror::Error)]
pub enum PersistError {
    /// File system error on `path`.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file exists but is corrupt, truncated or does not match the model.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// Encoding or decoding `path` failed in another layer (JSON, safetensors,
    /// a learner's own checkpoint code); that error is kept as the
    /// [`source`](std::error::Error::source), so a caller printing the chain
    /// (`anyhow`'s `{:#}`) shows the cause.
    #[error("{path}: {context}")]
    Decode {
        /// The file or folder.
        path: String,
        /// What was being done, e.g. `corrupt checkpoint file`.
        context: String,
        /// The cause.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl PersistError {
    /// [`PersistError::Decode`]: `context` on `path` failed because of `source`.
    pub fn decode(
        path: &Path,
        context: impl Into<String>,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        PersistError::Decode {
            path: path.display().to_string(),
            context: context.into(),
            source: Box::new(source),
        }
    }
}

/// A component whose whole training state can be written to and read from a
/// checkpoint directory (weights, optimiser state, counters, RNG, buffers).
pub trait Persist {
    /// Write the state into files under `dir` (which exists).
    fn save(&self, dir: &Path) -> Result<(), PersistError>;
    /// Replace the state by the one saved under `dir`.
    fn load(&mut self, dir: &Path) -> Result<(), PersistError>;
}

/// A goal-conditioned agent π(a | s, g) (SAC in EAT-C).
pub trait Agent {
    /// Choose an action for `input` into `action`.
    fn act(&mut self, input: &[f32], mode: ActMode, rng: &mut Rng, action: &mut [f32]);
    /// Store a transition (in the replay buffer).
    fn observe(&mut self, t: &Transition<'_>);
    /// Run `steps` gradient updates (none before the warm-up is over).
    fn train(&mut self, steps: usize, rng: &mut Rng) -> Result<Stats, TrainError>;
}

/// A midpoint the planner sampled during top-down construction, with the cost
/// it is charged (docs/DESIGN.md §2 credit assignment: its two child segments).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MidpointSample {
    /// Left parent sub-goal.
    pub a: Vec<f32>,
    /// Right parent sub-goal.
    pub b: Vec<f32>,
    /// Environment context.
    pub ctx: Vec<f32>,
    /// The raw sample (before clipping/projection) whose log-prob is trained.
    pub sample: Vec<f32>,
    /// Tree layer the midpoint belongs to (1..=K).
    pub layer: usize,
    /// [`Planner::charge`] of c(a, g) and c(g, b) (by default their sum),
    /// each measured where executed, else the cost model's.
    pub cost: f32,
}

/// One executed segment (an entry of D_p): start, end, time cost.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentRecord {
    /// Achieved goal where the segment started.
    pub start: Vec<f32>,
    /// The sub-goal it aimed at.
    pub end: Vec<f32>,
    /// Environment context.
    pub ctx: Vec<f32>,
    /// Steps taken; on failure the budget plus the failure penalty.
    pub cost: f32,
    /// Whether the sub-goal was reached.
    pub success: bool,
    /// Tree layer.
    pub layer: usize,
}

/// The path planner π_p(g | g_i, g_j, ctx) and its cost model.
pub trait Planner {
    /// Sample (or, deterministically, take the mean of) a midpoint between `a`
    /// and `b` into `out` (raw: the trainer clips and projects it).
    fn propose(
        &mut self,
        a: &[f32],
        b: &[f32],
        ctx: &[f32],
        mode: ActMode,
        rng: &mut Rng,
        out: &mut [f32],
    );
    /// Predicted time cost of going from `a` to `b` (Euclidean, scaled to
    /// steps, before any data; then the learned c_φ).
    fn segment_cost(&self, a: &[f32], b: &[f32], ctx: &[f32]) -> f32;
    /// The cost charged to a midpoint whose two child segments cost `left`
    /// and `right` (docs/DESIGN.md §2 credit assignment). The default is
    /// their sum, the time cost of the layer's path (paper Eq. 3); a planner
    /// may charge otherwise (eatc-planner's `balanced` charge prices the
    /// harder half twice).
    fn charge(&self, left: f32, right: f32) -> f32 {
        left + right
    }
    /// Update π_p on midpoints (with their charged costs) and the cost model on
    /// D_p's segments.
    fn train(
        &mut self,
        midpoints: &[MidpointSample],
        segments: &[SegmentRecord],
        rng: &mut Rng,
    ) -> Result<Stats, TrainError>;
}

/// The adversarial environment generator π_e(b | s_e).
pub trait EnvGenerator {
    /// Propose a perturbation `b` for state `state`.
    fn propose(&mut self, state: &[f32], mode: ActMode, rng: &mut Rng, b: &mut [f32]);
    /// Reward of the last proposal (r_e = −1 if the agent completed the
    /// sub-task, else 0); `last` ends the generator's episode (end of a layer).
    fn reward(&mut self, r_e: f32, last: bool);
    /// Update from the collected D_e (A2C) and clear it.
    fn train(&mut self, rng: &mut Rng) -> Result<Stats, TrainError>;
}
