//! # eatc-pusher
//!
//! The 2D pusher benchmark of EAT-C (docs/DESIGN.md §4.2, paper App. A.1) on rapier2d: a
//! holonomic mobile base carrying a planar 4-joint arm must first bring its end
//! effector to a round object (phase 0) and then push the object to a goal
//! (phase 1), among n axis-aligned box obstacles θ_i = (x, y, w, h) that an
//! environment generator may move and resize (paper Eq. 5, Table 3).
//!
//! [`PusherEnv`] implements every environment trait of `eatc-core`:
//! [`Env`](eatc_core::Env), [`GoalEnv`](eatc_core::GoalEnv),
//! [`Perturbable`](eatc_core::Perturbable), [`EnvParams`](eatc_core::EnvParams),
//! [`Restore`](eatc_core::Restore) and [`Render`](eatc_core::Render).
//!
//! ```
//! use eatc_core::{rng_from_seed, Env, GoalEnv, Split, TaskRef};
//! use eatc_pusher::{PusherConfig, PusherEnv};
//!
//! let config = PusherConfig { train_envs: 2, tasks_per_train_env: 3, test_envs: 1, ..PusherConfig::default() };
//! let mut env = PusherEnv::new(config).unwrap();
//! let mut rng = rng_from_seed(0);
//! let mut obs = vec![0.0; env.spec().observation.flat_dim()];
//! env.reset(TaskRef { split: Split::Train, env: 1, task: 2 }, &mut rng, &mut obs);
//! assert_eq!(env.phase(), 0);
//! let out = env.step(&[0.5, -0.5, 0.0, 0.0, 0.0, 0.0], &mut rng, &mut obs);
//! assert!(!out.terminated && obs.iter().all(|v| v.is_finite()));
//! ```
//!
//! Simulation: each environment step is `action_repeat` rapier steps of
//! `physics_dt` (defaults 2 × 0.025 s = 0.05 s, as Gymnasium's Pusher-v5), with
//! `solver_iterations` TGS substeps each. Actions in [−1, 1]^6: base velocity
//! (× `base_max_speed`) and joint velocities (× `joint_max_speed`), integrated
//! into the joint angles of ideal position servos (the links are kinematic
//! bodies; a motion into an obstacle stalls). See `docs/benchmarks/pusher.md`
//! for every rule and why the timestep is accurate enough.
//!
//! Modules: `config` ([`PusherConfig`]), `env` (reset, step, phases, rewards),
//! `world` (the rapier scene), [`suite`] (seeded layouts and tasks),
//! [`feasibility`] (occupancy grid + BFS, and the push-feasibility check),
//! [`push`] (pre-push point, pushing-side key step, shaping distances),
//! `placement` (when a task is a valid placement on a layout: the rules the
//! suite's sampler and the task parameters share), [`plan`] (object and base
//! path planning), [`observation`], `perturb`
//! (environment generator and θ access), `task_params` (start, object and
//! goal as parameters for ALP-GMM "control all"), `state` (save/restore), `render`,
//! [`scripted`] (the obstacle-aware scripted pusher: the solvability ceiling).

mod config;
mod env;
mod error;
pub mod feasibility;
pub mod geometry;
pub mod observation;
mod perturb;
mod placement;
pub mod plan;
pub mod push;
mod render;
pub mod scripted;
mod state;
pub mod suite;
mod task_params;
mod world;

pub use config::{EgBound, EgSelect, PusherConfig};
pub use env::{
    PerturbationStats, PusherEnv, RobotState, StepTimings, ACTION_DIM, EXPLORATION_UNIT,
    GOAL_REWARD,
};
pub use error::PusherError;
pub use scripted::ScriptedPusher;
pub use state::PusherState;
pub use suite::Task;
pub use world::{
    arm_chain, arm_clearance, wrap, BASE_RADIUS, JOINT_LIMITS, LINK_LENGTH, LINK_RADIUS, N_JOINTS,
    OBJECT_RADIUS, REACH, START_JOINTS,
};
