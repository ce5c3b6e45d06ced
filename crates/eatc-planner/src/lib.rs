//! # eatc-planner
//!
//! The EAT-C path planner π_p(g | g_i, g_j, ctx) (paper §3.2.1, Eq. 2–3,
//! App. C) and its segment-cost model c_φ(a, b, ctx), implementing
//! [`eatc_core::Planner`]. Applied recursively by the trainer it builds the
//! sub-goal tree (the tree itself is [`eatc_core::SubgoalTree`]).
//!
//! - **Policy**: a diagonal Gaussian over the midpoint in the goal space
//!   normalised to `[−1, 1]`, with mean = `tanh(atanh(midpoint of the two
//!   goals) + an MLP offset of (a, b, ctx))` — the midpoint at zero offset,
//!   and never outside the goal space — and a state-independent log-std;
//!   the context (obstacle parameters) lets it plan around obstacles.
//!   Sampled sub-goals are clamped to the goal space.
//! - **Training**: REINFORCE on the midpoints of the previous episode, each
//!   charged c(a, g) + c(g, b) by the trainer, with a baseline (the running
//!   mean per layer, or the cost model's price of the policy's own mean for
//!   the same segment: [`PlannerBaseline`]), batch-normalised advantages and
//!   a pull toward the bisecting prior.
//! - **Guard** (optional, [`PlannerConfig::guard`]): the learned mean is
//!   proposed only where the cost model prices its split below the
//!   bisecting one by a margin; elsewhere the midpoint is.
//! - **Cost model**: an MLP regressing `log(1 + τ)` on D_p's executed
//!   segments; before enough data, the Euclidean distance scaled to steps.
//!
//! ```
//! use eatc_core::{ActMode, Planner, SegmentRecord, Space};
//! use eatc_planner::{PathPlanner, PlannerConfig};
//!
//! let goal_space = Space::uniform_box(2, -0.5, 0.5);
//! let mut rng = eatc_core::rng_from_seed(0);
//! let mut p = PathPlanner::new(PlannerConfig::default(), &goal_space, 0, 0.05, &mut rng).unwrap();
//! let mut g = [0.0f32; 2];
//! p.propose(&[-0.4, -0.4], &[0.4, 0.4], &[], ActMode::Deterministic, &mut rng, &mut g);
//! // an untrained planner proposes (close to) the midpoint
//! assert!(g[0].abs() < 0.2 && g[1].abs() < 0.2, "{g:?}");
//! // before any data the cost is the Euclidean distance in steps (1 / ε per unit)
//! let c = p.segment_cost(&[0.0, 0.0], &[0.3, 0.4], &[]);
//! assert!((c - 10.0).abs() < 1e-4);
//! ```

mod config;
mod error;
mod planner;

pub use config::{PlannerBaseline, PlannerCharge, PlannerConfig};
pub use error::PlannerError;
pub use planner::PathPlanner;
