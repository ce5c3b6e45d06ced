//! # eatc-gridworld
//!
//! The MiniGrid-style compositional gridworld of the EAT-C paper (App. A.2,
//! docs/DESIGN.md §4.1): a 10×10 walled grid, a 5×5 egocentric one-hot view plus the
//! inventory, move / pick-up / place actions, combining by placing a carried
//! object onto another, and three tasks with 2–3 key steps each —
//! `gridworld-hunting`, `gridworld-scavenging`, `gridworld-salad`. The exact
//! rules are in `docs/benchmarks/gridworld.md`.
//!
//! [`GridEnv`] implements the `eatc-core` traits [`eatc_core::Env`],
//! [`eatc_core::GoalEnv`], [`eatc_core::Perturbable`], [`eatc_core::EnvParams`],
//! [`eatc_core::Restore`] and [`eatc_core::Render`].
//!
//! ```
//! use eatc_core::{rng_from_seed, Env, GoalEnv, Split, TaskRef};
//! use eatc_gridworld::{Action, Dir, GridConfig, GridEnv, TaskKind, OBS_DIM};
//!
//! let mut env = GridEnv::new(TaskKind::Hunting, GridConfig::default()).unwrap();
//! let mut rng = rng_from_seed(0);
//! let mut obs = vec![0.0; OBS_DIM];
//! env.reset(TaskRef { split: Split::Train, env: 3, task: 0 }, &mut rng, &mut obs);
//! assert_eq!(env.phases(), 3); // pick up wood, make an axe, hunt the deer
//! let out = env.step(&Action::Move(Dir::North).to_f32(), &mut rng, &mut obs);
//! assert!(!out.terminated);
//! // the scripted BFS solver completes the task
//! let solved = eatc_gridworld::solver::solve(&mut env, TaskRef { split: Split::Train, env: 3, task: 0 }, 7);
//! assert!(solved.success);
//! ```

mod action;
mod cell;
mod config;
mod env;
mod feasibility;
mod generate;
mod perturb;
mod render;
pub mod solver;
mod state;
mod task_params;

pub use action::{Action, NUM_ACTIONS};
pub use cell::{recipe, Cell, Dir, Pos, CELLS, MAX_OBSTACLES, SIZE, VIEW_CHANNELS};
pub use config::{GridConfig, GridError, TaskKind, UnknownTask, EXPLORATION_UNIT};
pub use env::{GridEnv, PerturbStats, CONTEXT_DIM};
pub use perturb::{eg_digits, eg_index, EG_ACTIONS, EG_OBSTACLES, PERTURBATION_OBS_DIM};
pub use render::cell_color;
pub use state::{
    GridState, Status, FACING_LEN, INVENTORY_LEN, OBS_DIM, PROGRESS_LEN, VIEW, VIEW_LEN,
};
