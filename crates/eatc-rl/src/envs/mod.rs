//! Example and test environments. They implement `eatc-core`'s [`Env`] and
//! [`GoalEnv`](eatc_core::GoalEnv) like every simulator of the workspace; the
//! learners never see them except through slices.
//!
//! [`Env`]: eatc_core::Env

mod grid_nav;
mod pendulum;

pub use grid_nav::GridNav;
pub use pendulum::{angle_normalize, Pendulum, PendulumState, PENDULUM_HORIZON};
