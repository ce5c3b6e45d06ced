//! # eatc-rl
//!
//! The learners of EAT-C (docs/DESIGN.md §3, paper App. B), on `eatc-tensor`:
//! continuous [`Sac`] (twin Q, tanh-squashed Gaussian actor, automatic
//! entropy), [`DiscreteSac`] (Christodoulou 2019, by default without the
//! entropy term in the critic target and with a Huber critic loss, which
//! keep it stable on large terminal rewards), [`A2c`] with Gaussian or
//! categorical policies (the environment generator), the goal-conditioned
//! [`ReplayBuffer`], network builders ([`nets::GridNet`] for the gridworld
//! architecture), checkpoints that resume exactly, and NaN guards.
//!
//! ```
//! use eatc_core::{Env, Split, TaskRef};
//! use eatc_rl::envs::Pendulum;
//! use eatc_rl::{ActMode, Sac, SacConfig, Transition};
//!
//! let mut env = Pendulum::new();
//! let task = TaskRef { split: Split::Train, env: 0, task: 0 };
//! let cfg = SacConfig { hidden: vec![32, 32], batch_size: 32, learning_starts: 50, ..SacConfig::sb3() };
//! let mut rng = eatc_core::rng_from_seed(0);
//! let mut sac = Sac::new(cfg, 3, &env.spec().action, 0, &mut rng).unwrap();
//!
//! let (mut obs, mut next, mut action) = ([0.0f32; 3], [0.0f32; 3], [0.0f32]);
//! env.reset(task, &mut rng, &mut obs);
//! for _ in 0..100 {
//!     sac.act(&obs, ActMode::Explore, &mut rng, &mut action);
//!     let out = env.step(&action, &mut rng, &mut next);
//!     // `next` is the true final observation at a truncation.
//!     sac.store(&Transition {
//!         obs: &obs, action: &action, reward: out.reward, next_obs: &next,
//!         terminated: out.terminated, truncated: out.truncated, goal: &[],
//!     });
//!     if let Some(stats) = sac.train_step(&mut rng).unwrap() {
//!         assert!(stats.critic_loss.is_finite());
//!     }
//!     if out.terminated || out.truncated { env.reset(task, &mut rng, &mut obs) } else { obs = next }
//! }
//! assert_eq!(sac.updates(), 51);
//! ```
//!
//! ## Dependency direction
//! `eatc-rl` depends on `eatc-core` (the [`Env`](eatc_core::Env) /
//! [`GoalEnv`](eatc_core::GoalEnv) traits, [`Space`](eatc_core::Space), the
//! RNG) and `eatc-tensor` (autodiff, layers, safetensors); it knows no
//! simulator — learners see flat `f32` slices. Its own example/test
//! environments ([`envs::Pendulum`], [`envs::GridNav`]) implement
//! `eatc-core`'s traits like every simulator crate. Simulator crates never
//! depend on `eatc-rl`.
//!
//! ## Conventions
//! - Goal-conditioned learners get `obs ⊕ goal` from the caller; the
//!   sub-goal is also stored separately in the replay buffer.
//! - `terminated` cuts bootstrapping, `truncated` does not, and the true
//!   final observation is stored ([`replay`]).
//! - RNGs are explicit; `threads = 1` is sequential, and results do not
//!   depend on the thread count.
//! - A non-finite loss or parameter stops training with
//!   [`RlError::NonFiniteLoss`] / [`RlError::NonFiniteParam`] naming it and
//!   the update.

pub mod a2c;
mod agent;
pub mod checkpoint;
mod common;
pub mod config;
pub mod discrete_sac;
pub mod envs;
mod error;
// The one module with `unsafe`: a scoped hand-off of a closure to a
// persistent helper thread (lifetime erased; the caller waits for it), the
// pattern rayon's `join` uses inside. See its SAFETY comments and tests.
#[allow(unsafe_code)]
mod lanes;
pub mod math;
pub mod nets;
pub mod optim;
pub mod replay;
pub mod sac;

pub use a2c::{A2c, A2cStats, PolicyKind};
pub use checkpoint::ReplaySave;
pub use common::ActMode;
pub use config::{A2cConfig, DiscreteSacConfig, EntropyCoef, GridNetConfig, SacConfig};
pub use discrete_sac::{DiscreteSac, DiscreteSacStats};
pub use error::RlError;
pub use replay::{Batch, ReplayBuffer, StoredTransition, Transition};
pub use sac::{Sac, SacStats};
