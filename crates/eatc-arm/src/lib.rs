//! # eatc-arm
//!
//! A URDF-loaded 7-DoF arm reaching among cube obstacles (docs/DESIGN.md §4.3, paper
//! App. A.3): a serial-chain URDF loader on `urdf-rs` ([`Chain`]), forward
//! kinematics and the geometric Jacobian with glam (allocation-free), collision
//! checking with parry3d ([`CollisionChecker`]), differential IK as a clarabel
//! QP ([`DiffIk`]), position IK ([`PositionIk`]), a bounded RRT-Connect
//! feasibility check ([`rrt_connect`]) and the environment ([`ArmEnv`]) with
//! every `eatc-core` environment trait.
//!
//! ```
//! use eatc_arm::{ArmConfig, ArmEnv, Chain};
//! use eatc_core::{rng_from_seed, Env, GoalEnv, Split};
//!
//! // kinematics of the bundled arm (Franka Emika Panda parameters)
//! let chain = Chain::arm7();
//! assert_eq!(chain.dof(), 7);
//! let q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
//! let tip = chain.tip_pose(&q).translation;
//! assert!((tip.x - 0.307).abs() < 0.01 && tip.y.abs() < 1e-6 && (tip.z - 0.487).abs() < 0.01);
//!
//! // one episode step of the environment
//! let mut env = ArmEnv::new(ArmConfig { train_envs: 2, tasks_per_train_env: 2, test_tasks: 2, ..ArmConfig::default() })?;
//! let mut rng = rng_from_seed(0);
//! let mut obs = vec![0.0; env.spec().observation.flat_dim()];
//! env.reset(env.spec().suite.task(Split::Train, 0), &mut rng, &mut obs);
//! let out = env.step(&[0.5, 0.0, -0.2], &mut rng, &mut obs);
//! assert!(out.reward.is_finite() && env.phase() <= env.phases());
//! # Ok::<(), eatc_arm::ArmError>(())
//! ```
//!
//! Modules: `chain` (URDF loading), `kinematics`, `collision`, `diffik`,
//! `ik`, `rrt`, and the environment in the layout of the other simulators:
//! `env` (construction, reset, step, goal interface), `state` (the
//! restorable state, step diagnostics, counters), `theta` (obstacle
//! parameters), `suite` (seeded layouts and tasks), `feasibility`, `perturb`
//! (environment generator and θ access), `task_params` (start and goal as
//! parameters for ALP-GMM "control all"), `observation`, `render`,
//! `scripted` (the RRT-following controller: the solvability ceiling).
//!
//! Design decisions (control period, ε, suite sizes, Eq. 5 steps, rewards) are
//! documented in `docs/benchmarks/arm.md` and on `ArmConfig`.
//!
//! ## Features
//! - `ik` (default): differential IK as a clarabel QP, position IK, and the
//!   environment built on them ([`ArmEnv`], its config, rendering, [`cli`]).
//!   Without it the crate is the URDF loader, kinematics, collision checking
//!   and RRT-Connect, and does not build clarabel.

mod chain;
#[cfg(feature = "ik")]
pub mod cli;
mod collision;
#[cfg(feature = "ik")]
mod config;
#[cfg(feature = "ik")]
mod diffik;
#[cfg(feature = "ik")]
mod env;
mod error;
#[cfg(feature = "ik")]
mod feasibility;
#[cfg(feature = "ik")]
mod ik;
mod kinematics;
#[cfg(feature = "ik")]
mod observation;
#[cfg(feature = "ik")]
mod perturb;
mod pose;
#[cfg(feature = "ik")]
mod render;
mod rrt;
#[cfg(feature = "ik")]
mod scripted;
#[cfg(feature = "ik")]
mod state;
#[cfg(feature = "ik")]
mod suite;
#[cfg(feature = "ik")]
mod task_params;
#[cfg(feature = "ik")]
mod theta;

pub use chain::{
    xml_depth, Chain, ChainJoint, JointKind, JointLimits, LinkGeometry, MeshPolicy, ShapeSpec,
    DEFAULT_VELOCITY_LIMIT, MAX_XML_DEPTH,
};
pub use collision::{CollisionChecker, CollisionPair, CollisionReport, Obstacle};
#[cfg(feature = "ik")]
pub use config::{ActionMode, ArmConfig, Bounds3, ObstacleRanges, TaskCheck};
#[cfg(feature = "ik")]
pub use diffik::{DiffIk, DiffIkConfig, QpInfo};
#[cfg(feature = "ik")]
pub use env::ArmEnv;
pub use error::ArmError;
#[cfg(feature = "ik")]
pub use ik::{IkConfig, IkSolution, PositionIk};
pub use pose::Iso;
pub use rrt::{rrt_connect, RrtConfig, RrtOutcome};
#[cfg(feature = "ik")]
pub use scripted::{RrtFollower, ScriptedConfig, ScriptedOutcome};
#[cfg(feature = "ik")]
pub use state::{ArmCounters, ArmState, ArmStepInfo};
#[cfg(feature = "ik")]
pub use theta::PARAMS_PER_OBSTACLE;

/// The bundled URDF text of `crates/eatc-arm/assets/arm7.urdf`.
pub const ARM7_URDF: &str = include_str!("../assets/arm7.urdf");
