//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in `eatc-rl`.
#[derive(Debug, thiserror::Error)]
pub enum RlError {
    /// A loss or statistic became NaN or infinite: training stops rather than
    /// continue on garbage.
    #[error("non-finite {what} ({value}) at update {step} of {learner}")]
    NonFiniteLoss {
        /// Which learner (`sac`, `discrete-sac`, `a2c`).
        learner: &'static str,
        /// Which loss, e.g. `critic loss`, `actor loss`, `alpha loss`.
        what: &'static str,
        /// The offending value.
        value: f32,
        /// Update counter at which it happened (the update that failed).
        step: u64,
    },
    /// A parameter became NaN or infinite after an optimiser step.
    #[error("non-finite parameter `{name}` after update {step} of {learner}")]
    NonFiniteParam {
        /// Which learner.
        learner: &'static str,
        /// Parameter name, e.g. `critic1.net.1.weight`.
        name: String,
        /// Update counter.
        step: u64,
    },
    /// Sampling from an empty replay buffer.
    #[error("cannot sample from an empty replay buffer")]
    EmptyBuffer,
    /// `A2c::update` without recorded steps.
    #[error("A2C update without any recorded step")]
    EmptyRollout,
    /// A configuration value is invalid.
    #[error("invalid config: field `{field}` = {value}: {reason}")]
    Config {
        /// Field name.
        field: &'static str,
        /// The value as text.
        value: String,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// The replay buffer's arrays cannot be allocated: over
    /// [`MAX_REPLAY_BYTES`](crate::replay::MAX_REPLAY_BYTES), or refused by
    /// the allocator. The message starts with the config key
    /// (`buffer_capacity = …`) so a caller can prefix the section.
    #[error(
        "buffer_capacity = {capacity}: the replay buffer of {capacity} transitions × \
         {row_floats} floats needs {bytes} bytes, {reason}"
    )]
    ReplayTooLarge {
        /// The requested capacity (transitions).
        capacity: usize,
        /// Floats per transition (`2 × obs + action + goal + 3`).
        row_floats: usize,
        /// Bytes the arrays would need.
        bytes: u128,
        /// Why they cannot be allocated.
        reason: &'static str,
    },
    /// Reading or writing a file failed.
    #[error("I/O error on `{path}`: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A checkpoint file is malformed, truncated or does not match the learner.
    #[error("checkpoint file `{path}`: {what}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong (names the tensor or field).
        what: String,
    },
}

impl RlError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        RlError::Io {
            path: path.into(),
            source,
        }
    }
    pub(crate) fn ckpt(path: impl Into<PathBuf>, what: impl Into<String>) -> Self {
        RlError::Checkpoint {
            path: path.into(),
            what: what.into(),
        }
    }
}
