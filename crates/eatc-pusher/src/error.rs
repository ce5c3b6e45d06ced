//! The crate's error type.

/// What can go wrong when building a [`PusherEnv`](crate::PusherEnv).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PusherError {
    /// A configuration field holds a value outside its valid range.
    #[error("invalid pusher config: field `{field}` = {value}: {reason}")]
    InvalidConfig {
        /// The offending field of [`PusherConfig`](crate::PusherConfig).
        field: &'static str,
        /// Its value, formatted.
        value: String,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// No feasible environment layout or task could be drawn (e.g. far too many
    /// or too large obstacles for the map).
    #[error("could not sample a feasible {what} for {split} environment {env} after {attempts} attempts")]
    SamplingFailed {
        /// `layout` or `task`.
        what: &'static str,
        /// The split, formatted.
        split: String,
        /// Environment index.
        env: usize,
        /// Attempts made.
        attempts: usize,
    },
}
