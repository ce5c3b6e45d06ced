//! The registered environments: name → constructor.
//!
//! To add an environment: add a variant to [`EnvName`]
//! (and to [`EnvName::ALL`], [`EnvName::as_str`], [`EnvName::description`]),
//! a variant to [`LoadedEnv`], and a match arm in [`EnvName::build`].

use anyhow::{bail, Result};
use eatc_core::{Env, EnvParams, Render, Split, TaskRef};
use eatc_gridworld::{GridConfig, GridEnv, TaskKind};
use std::fmt;
use std::str::FromStr;

/// A registered environment name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EnvName {
    /// `gridworld-hunting`.
    GridworldHunting,
    /// `gridworld-scavenging`.
    GridworldScavenging,
    /// `gridworld-salad`.
    GridworldSalad,
    /// `pusher`: the rapier2d 2D pusher.
    Pusher,
    /// `arm`: the URDF-loaded 7-DoF arm.
    Arm,
}

impl EnvName {
    /// Every registered environment, in listing order.
    pub const ALL: [EnvName; 5] = [
        EnvName::GridworldHunting,
        EnvName::GridworldScavenging,
        EnvName::GridworldSalad,
        EnvName::Pusher,
        EnvName::Arm,
    ];

    /// Every registered environment.
    pub fn all() -> &'static [EnvName] {
        &Self::ALL
    }

    /// The registered name.
    pub const fn as_str(self) -> &'static str {
        match self {
            EnvName::GridworldHunting => "gridworld-hunting",
            EnvName::GridworldScavenging => "gridworld-scavenging",
            EnvName::GridworldSalad => "gridworld-salad",
            EnvName::Pusher => "pusher",
            EnvName::Arm => "arm",
        }
    }

    /// One line about the task.
    pub const fn description(self) -> &'static str {
        match self {
            EnvName::GridworldHunting => {
                "10x10 grid: pick up wood, place it on metal (axe), place the axe on the moving deer"
            }
            EnvName::GridworldScavenging => {
                "10x10 grid: eat 2 food items (2 points each) while a predator chases you"
            }
            EnvName::GridworldSalad => {
                "10x10 grid: pick up lettuce, place it on the tomato (salad), place the salad on the plate"
            }
            EnvName::Pusher => {
                "rapier2d: a mobile base with a 4-joint arm pushes a round object to the goal past 6 box obstacles"
            }
            EnvName::Arm => {
                "7-DoF Panda-kinematics arm (URDF): reach the goal past 5 cubes without colliding; clarabel differential IK"
            }
        }
    }

    /// The comma-separated list of known names (for error messages).
    pub fn known() -> String {
        Self::ALL.map(EnvName::as_str).join(", ")
    }

    /// Build the environment with suite seed `seed`.
    pub fn build(self, seed: u64) -> Result<LoadedEnv> {
        let grid = |kind| -> Result<LoadedEnv> {
            let env = GridEnv::new(
                kind,
                GridConfig {
                    seed,
                    ..GridConfig::default()
                },
            )?;
            Ok(LoadedEnv::Grid(Box::new(env)))
        };
        match self {
            EnvName::GridworldHunting => grid(TaskKind::Hunting),
            EnvName::GridworldScavenging => grid(TaskKind::Scavenging),
            EnvName::GridworldSalad => grid(TaskKind::Salad),
            EnvName::Pusher => {
                let env = eatc_pusher::PusherEnv::new(eatc_pusher::PusherConfig {
                    seed,
                    ..Default::default()
                })?;
                Ok(LoadedEnv::Pusher(Box::new(env)))
            }
            EnvName::Arm => {
                let env = eatc_arm::ArmEnv::new(eatc_arm::ArmConfig {
                    seed,
                    ..Default::default()
                })?;
                Ok(LoadedEnv::Arm(Box::new(env)))
            }
        }
    }
}

impl fmt::Display for EnvName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for EnvName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|n| n.as_str() == s)
            .ok_or_else(|| {
                format!(
                    "unknown environment `{s}`; known environments: {}",
                    Self::known()
                )
            })
    }
}

/// An environment that can be stepped and drawn, whatever its simulator.
pub trait RenderEnv: Env + Render + EnvParams {}
impl<T: Env + Render + EnvParams> RenderEnv for T {}

/// A constructed environment of any registered kind.
pub enum LoadedEnv {
    /// A gridworld task.
    Grid(Box<GridEnv>),
    /// The 2D pusher.
    Pusher(Box<eatc_pusher::PusherEnv>),
    /// The 7-DoF arm.
    Arm(Box<eatc_arm::ArmEnv>),
}

impl LoadedEnv {
    /// The environment through the generic traits.
    pub fn as_dyn(&mut self) -> &mut dyn RenderEnv {
        match self {
            LoadedEnv::Grid(g) => g.as_mut(),
            LoadedEnv::Pusher(p) => p.as_mut(),
            LoadedEnv::Arm(a) => a.as_mut(),
        }
    }
}

/// Which split a command-line `--split` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SplitArg {
    /// The training environments and their tasks.
    Train,
    /// The held-out test environments.
    Test,
    /// The training environments with new (held-out) tasks.
    HeldoutTask,
}

impl SplitArg {
    /// The core split.
    pub const fn split(self) -> Split {
        match self {
            SplitArg::Train => Split::Train,
            SplitArg::Test => Split::HeldOutEnv,
            SplitArg::HeldoutTask => Split::HeldOutTask,
        }
    }
}

/// Resolve `--split`/`--index`/`--task` into a task of `env`'s suite, with an
/// error naming the valid ranges.
pub fn task_ref(
    env: &dyn RenderEnv,
    split: SplitArg,
    index: usize,
    task: usize,
) -> Result<TaskRef> {
    let spec = env.spec();
    let suite = spec.suite;
    let t = TaskRef {
        split: split.split(),
        env: index,
        task,
    };
    if !suite.contains(t) {
        let (envs, per) = match t.split {
            Split::Train => (suite.train_envs, suite.tasks_per_train_env),
            Split::HeldOutEnv => (suite.test_envs, suite.tasks_per_test_env),
            Split::HeldOutTask => (suite.train_envs, suite.heldout_tasks_per_train_env),
        };
        bail!(
            "{}: no environment {index} / task {task} in split {split:?}; this split has environments 0..={} with tasks 0..={} (splits: train {}x{}, test {}x{}, heldout-task {}x{})",
            spec.name,
            envs - 1,
            per - 1,
            suite.train_envs,
            suite.tasks_per_train_env,
            suite.test_envs,
            suite.tasks_per_test_env,
            suite.train_envs,
            suite.heldout_tasks_per_train_env
        );
    }
    Ok(t)
}

impl EnvName {
    /// Build the environment with a run's environment sections.
    pub fn build_from(self, cfg: &crate::config::RunConfig) -> Result<LoadedEnv> {
        Ok(match self {
            EnvName::Pusher => {
                LoadedEnv::Pusher(Box::new(eatc_pusher::PusherEnv::new(cfg.pusher.clone())?))
            }
            EnvName::Arm => LoadedEnv::Arm(Box::new(eatc_arm::ArmEnv::new(cfg.arm.clone())?)),
            grid => {
                let kind = grid
                    .grid_kind()
                    .expect("the remaining names are gridworld tasks");
                LoadedEnv::Grid(Box::new(GridEnv::new(kind, cfg.gridworld.clone())?))
            }
        })
    }

    /// The gridworld task of a gridworld name.
    pub fn grid_kind(self) -> Option<TaskKind> {
        match self {
            EnvName::GridworldHunting => Some(TaskKind::Hunting),
            EnvName::GridworldScavenging => Some(TaskKind::Scavenging),
            EnvName::GridworldSalad => Some(TaskKind::Salad),
            EnvName::Pusher | EnvName::Arm => None,
        }
    }
}
