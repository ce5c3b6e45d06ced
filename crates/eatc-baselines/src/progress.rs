//! The part of [`eatc_core::trainer::Strategy`] that every baseline of this
//! crate implements alike.

/// Expands, inside an `impl Strategy for …` block, to `config`, `env_steps`,
/// `episodes`, `take_counters` and `counters` for a strategy that keeps its settings in
/// `self.trainer` (a [`eatc_core::trainer::TrainerConfig`]) and its progress
/// in `self.state.env_steps`, `self.state.episodes` and `self.state.counters`
/// (a [`eatc_core::trainer::Counters`], handed out and reset).
/// `strategy_progress!(tasks = field)` names the field of `self.state` that
/// counts the tasks sampled since the start of the run; it is handed out as
/// `Counters::tasks_seen` (the `charts/tasks_seen` curve).
macro_rules! strategy_progress {
    (tasks = $tasks:ident) => {
        fn config(&self) -> &eatc_core::trainer::TrainerConfig {
            &self.trainer
        }
        fn env_steps(&self) -> u64 {
            self.state.env_steps
        }
        fn episodes(&self) -> u64 {
            self.state.episodes
        }
        fn take_counters(&mut self) -> eatc_core::trainer::Counters {
            let mut counters = std::mem::take(&mut self.state.counters);
            counters.tasks_seen = self.state.$tasks;
            counters
        }
        fn counters(&self) -> &eatc_core::trainer::Counters {
            &self.state.counters
        }
    };
}
pub(crate) use strategy_progress;
