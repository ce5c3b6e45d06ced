//! # eatc-baselines
//!
//! ```
//! use eatc_baselines::alp_gmm::{AlpGmm, AlpGmmConfig};
//! use eatc_core::testing::{CountingGenerator, GreedyAgent, MidpointPlanner, PointEnv};
//! use eatc_baselines::Method;
//! use eatc_core::trainer::{Trainer, TrainerConfig};
//!
//! // ALP-GMM as a teacher of the flat trainer: it sets the environment
//! // parameters θ after every reset and learns where progress is fastest
//! let env = PointEnv::new(1);
//! let mut rng = eatc_core::rng_from_seed(0);
//! let teacher = AlpGmm::new(AlpGmmConfig::default(), false, &env, &mut rng).unwrap();
//! let components = Method::AlpGmm.components(); // the flat trainer: no planner, no generator
//! let cfg = TrainerConfig { components, total_env_steps: 600, ..Default::default() };
//! let mut run = Trainer::new(env, GreedyAgent::default(), MidpointPlanner::default(),
//!                            CountingGenerator::default(), cfg, 0)
//!     .with_teacher(Box::new(teacher));
//! while !run.done() {
//!     run.train_task().unwrap();
//! }
//! assert!(run.take_counters().proposals > 0); // one θ per training episode
//! let report = run.evaluate(4).unwrap();
//! assert!(report.heldout_env.tasks > 0 && report.heldout_env.success_rate <= 1.0);
//! ```
//!
//! The methods EAT-C is compared against (paper §5, App. A.4–A.5, docs/DESIGN.md §6),
//! each behind the same traits as EAT-C so that `eatc train --method <name>`
//! trains, evaluates, logs and checkpoints them with the same code:
//!
//! - [`alp_gmm`]: ALP-GMM (Portelas 2019), a [`eatc_core::trainer::Teacher`]
//!   over the environment parameters θ (and, for `alp-gmm-all`, the task);
//! - [`poet`]: POET (Wang 2019) adapted to SAC, a
//!   [`eatc_core::trainer::Strategy`] over a population of environment–agent
//!   pairs, and its mutation as an [`eatc_core::EnvGenerator`] (`eatc-eg-poet`);
//! - [`ecological`]: Ecological RL (Co-Reyes 2020), non-episodic training in a
//!   changing environment;
//! - [`hrl`]: hierarchical RL, a high-level policy proposing sub-goals every c steps;
//! - [`vds`]: the value-disagreement goal curriculum (Zhang et al. 2020), a teacher.
//!
//! SGT-PG and the Table 2 ablations are switches of `eatc-core`'s trainer
//! ([`eatc_core::trainer::Components`]). [`Method`] names every method —
//! the list `eatc train --method` accepts — with the switches it runs the
//! trainer with ([`Method::components`]).

pub mod alp_gmm;
pub mod ecological;
pub mod gmm;
pub mod hrl;
pub mod method;
pub mod poet;
mod progress;
pub mod vds;

pub use method::Method;
