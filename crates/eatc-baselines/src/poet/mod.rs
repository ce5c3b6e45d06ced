//! POET (Wang et al. 2019, "Paired Open-Ended Trailblazer") adapted to SAC
//! as in the EAT-C paper (App. A.4–A.5, Tables 3–4), and POET's environment
//! mutation as an environment generator for the `eatc-eg-poet` ablation
//! (Table 10).
//!
//! [`Poet`] keeps a population of environment–agent pairs: θ (the
//! environment parameters of [`eatc_core::EnvParams`], applied with
//! `set_params` after each reset into a random training task) and a SAC agent
//! of its own. One [`eatc_core::trainer::Strategy::train_task`] call is one
//! POET iteration:
//!
//! 1. every `n_mutation` iterations, [`Poet::reproduce`]: pairs whose agent
//!    scores at least `reproduction_threshold` on their own θ make mutated
//!    children ([`mutate`]); feasible, new children that pass the
//!    [`minimal_criterion`] with the parent's agent are ranked by
//!    [`novelty`] against the archive of every θ ever admitted, and the most
//!    novel join with a copy of the parent's agent; the oldest pairs retire
//!    beyond `min(max_envs, max_active)`;
//! 2. every pair trains its agent on `episodes_per_iteration` flat episodes
//!    ([`eatc_core::trainer::flat_episode`]);
//! 3. every `n_transfer` iterations, [`Poet::transfer`]: each pair's θ is
//!    scored with every agent, and a strictly better agent is copied in.
//!
//! Scores are on the `[0, 150]` scale of Table 4's thresholds
//! ([`episode_score`]). Agents are copied through
//! [`eatc_core::Persist`] (saved into a temporary directory, loaded into a
//! fresh agent from the factory), so a copy carries the replay buffer too.
//! Decisions the paper leaves open are recorded in docs/baselines/poet.md.

mod config;
mod mutation;
mod ops;
mod snapshot;
mod strategy;
#[cfg(test)]
mod tests;

pub use config::PoetConfig;
pub use mutation::{ArchivedMutation, MutationState, PoetMutation};
pub use ops::{episode_score, minimal_criterion, mutate, novelty, scaled_distance, Verdict};
pub use strategy::{
    ChildOutcome, ChildRecord, MakeAgent, PairMeta, Poet, PoetState, PoetTotals,
    ReproductionReport, TransferReport,
};
