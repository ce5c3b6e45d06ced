//! # eatc-baselines
//!
//! The methods EAT-C is compared against (paper §5, App. A.4–A.5, SPEC §6),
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
//! ([`eatc_core::trainer::Method`]).

pub mod alp_gmm;
pub mod ecological;
pub mod gmm;
pub mod hrl;
pub mod poet;
pub mod vds;
