//! # eatc-core
//!
//! The hub of the EAT-C workspace: the traits the pieces compose through —
//! goal-conditioned environments ([`Env`], [`GoalEnv`]), environment
//! perturbation ([`Perturbable`], [`EnvParams`], [`Restore`]), rendering
//! ([`Render`]) — and a conformance suite every environment runs
//! ([`conformance::check_env`]). `eatc-core` depends on no simulator, no learner
//! and no numerics crate.
//!
//! ```
//! use eatc_core::{Space, SuiteSpec, Split};
//!
//! let actions = Space::uniform_box(2, -1.0, 1.0);
//! let mut a = [3.0, -0.25];
//! actions.clip(&mut a);
//! assert_eq!(a, [1.0, -0.25]);
//!
//! let suite = SuiteSpec {
//!     train_envs: 50, tasks_per_train_env: 80,
//!     test_envs: 30, tasks_per_test_env: 1,
//!     heldout_tasks_per_train_env: 1,
//! };
//! assert_eq!(suite.len(Split::Train), 4000);
//! let t = suite.task(Split::Train, 81);
//! assert_eq!((t.env, t.task), (1, 1));
//! ```

pub mod conformance;
mod env;
mod policy;
mod render;
mod space;
pub mod testing;
pub mod trainer;
mod tree;

pub use env::{
    euclidean, midpoint, Env, EnvParams, EnvSpec, GoalEnv, Perturbable, Perturbation, Restore,
    Split, StepOutcome, SuiteSpec, TaskRef,
};
pub use policy::{
    ActMode, Agent, EnvGenerator, MidpointSample, Persist, PersistError, Planner, SegmentRecord,
    Stats, TrainError, Transition,
};
pub use render::{Color, Overlay, Render, Scene, Shape};
pub use space::Space;
pub use tree::SubgoalTree;

/// The one RNG type of the workspace: seeded, portable, serialisable
/// (ChaCha8). Every component takes `&mut Rng` explicitly; there is no global RNG.
pub type Rng = rand_chacha::ChaCha8Rng;

/// Make an [`Rng`] from a seed.
pub fn rng_from_seed(seed: u64) -> Rng {
    use rand::SeedableRng;
    Rng::seed_from_u64(seed)
}

/// The splitmix64 finaliser: a bijective mix of 64 bits, the building block
/// of the simulators' per-(split, environment, task) seed streams.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Hash a tuple of integers into one seed: starting from `init`, each word
/// `w` folds in as `h = splitmix64(h ^ splitmix64(w))`. Different `init`s
/// give unrelated streams for the same words.
pub fn hash_seed(init: u64, words: &[u64]) -> u64 {
    words
        .iter()
        .fold(init, |h, w| splitmix64(h ^ splitmix64(*w)))
}

#[cfg(test)]
mod seed_tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // the first outputs of Vigna's splitmix64 generator seeded with 0
        // (state advanced by the golden gamma before each finalisation)
        assert_eq!(splitmix64(0), 0xe220_a839_7b1d_cdaf);
        assert_eq!(
            hash_seed(7, &[1, 2]),
            splitmix64(splitmix64(7 ^ splitmix64(1)) ^ splitmix64(2))
        );
    }
}
