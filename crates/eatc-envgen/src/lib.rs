//! # eatc-envgen
//!
//! The adversarial environment generator π_e(b | s_e) of EAT-C (paper §3.2.2),
//! an [`eatc_core::EnvGenerator`] on [`eatc_rl::A2c`]: a Gaussian policy for a
//! box perturbation space (pusher, arm), a categorical one for a discrete
//! space (gridworld). One generator step is one sub-task: it observes
//! s_e = (environment near the agent, g_{t−1}, g_t, agent's achieved goal),
//! proposes b_t, and is rewarded r_e = −1 when the agent then completes the
//! sub-task, else 0 (the trainer's default grades it by the time taken); the
//! last sub-task of a layer ends its episode. A fraction
//! ([`EnvGenConfig::probe_rate`], default 0.1) of proposals are uniform
//! "probes" that are measured but not learned from: `probe_advantage` tells
//! whether the policy perturbs more adversarially than random. Clipping
//! (Eq. 5) and feasibility are the environment's: the generator never bypasses
//! [`eatc_core::Perturbable::perturb`].
//!
//! ```
//! use eatc_core::{ActMode, EnvGenerator, Space};
//! use eatc_envgen::{AdversarialGenerator, EnvGenConfig};
//!
//! let mut rng = eatc_core::rng_from_seed(0);
//! let space = Space::uniform_box(2, -1.0, 1.0);
//! let mut eg = AdversarialGenerator::new(EnvGenConfig::default(), 6, &space, &mut rng).unwrap();
//! let mut b = [0.0f32; 2];
//! for t in 0..4 {
//!     eg.propose(&[0.0; 6], ActMode::Explore, &mut rng, &mut b);
//!     eg.reward(-1.0, t == 3); // the agent completed every sub-task
//! }
//! let stats = eg.train(&mut rng).unwrap();
//! // the learned-from proposals (the others were probes)
//! assert!(stats.get("steps").unwrap_or(0.0) <= 4.0);
//! ```

mod generator;

pub use generator::{AdversarialGenerator, EnvGenConfig, EnvGenError};
