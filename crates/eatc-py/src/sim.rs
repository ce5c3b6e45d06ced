//! One simulator of any registered kind behind the `eatc-core` traits, with
//! its own RNG and task selection: the unit both the single Gymnasium
//! environment and the vector environment step.

use eatc_core::{
    rng_from_seed, EnvParams, Perturbable, Render, Rng, Space, Split, StepOutcome, TaskRef,
};
use eatc_gridworld::{GridConfig, GridEnv, TaskKind};
use rand::Rng as _;

/// Every simulator the bindings drive implements these traits.
pub trait Sim: Perturbable + EnvParams + Render + Send + Sync {}
impl<T: Perturbable + EnvParams + Render + Send + Sync> Sim for T {}

/// The registered environment names (the Gymnasium ids are `eatc/<name>-v0`).
pub const NAMES: [&str; 5] = [
    "gridworld-hunting",
    "gridworld-scavenging",
    "gridworld-salad",
    "pusher",
    "arm",
];

/// Build the simulator `name` from a JSON object of config fields (the
/// simulator's own config struct; missing fields take their defaults,
/// unknown fields are an error).
pub fn build(name: &str, config_json: &str) -> Result<Box<dyn Sim>, String> {
    let bad = |e: serde_json::Error| format!("invalid config for `{name}`: {e}");
    match name {
        "gridworld-hunting" | "gridworld-scavenging" | "gridworld-salad" => {
            let kind: TaskKind = name.parse().map_err(|e| format!("{e}"))?;
            let cfg: GridConfig = serde_json::from_str(config_json).map_err(bad)?;
            let env = GridEnv::new(kind, cfg).map_err(|e| format!("{name}: {e}"))?;
            Ok(Box::new(env))
        }
        "pusher" => {
            let cfg: eatc_pusher::PusherConfig = serde_json::from_str(config_json).map_err(bad)?;
            let env = eatc_pusher::PusherEnv::new(cfg).map_err(|e| format!("{name}: {e}"))?;
            Ok(Box::new(env))
        }
        "arm" => {
            let cfg: eatc_arm::ArmConfig = serde_json::from_str(config_json).map_err(bad)?;
            let env = eatc_arm::ArmEnv::new(cfg).map_err(|e| format!("{name}: {e}"))?;
            Ok(Box::new(env))
        }
        _ => Err(format!(
            "unknown environment `{name}`; known: {}",
            NAMES.join(", ")
        )),
    }
}

/// Build `n` copies of `name` (a gridworld is built once and cloned: its
/// suite generation is the expensive part and the copies are identical).
pub fn build_n(name: &str, config_json: &str, n: usize) -> Result<Vec<Box<dyn Sim>>, String> {
    if n == 0 {
        return Err("num_envs must be at least 1".into());
    }
    if name.starts_with("gridworld-") {
        let kind: TaskKind = name.parse().map_err(|e| format!("{e}"))?;
        let cfg: GridConfig = serde_json::from_str(config_json)
            .map_err(|e| format!("invalid config for `{name}`: {e}"))?;
        let env = GridEnv::new(kind, cfg).map_err(|e| format!("{name}: {e}"))?;
        return Ok((0..n)
            .map(|_| Box::new(env.clone()) as Box<dyn Sim>)
            .collect());
    }
    (0..n).map(|_| build(name, config_json)).collect()
}

/// Parse a split name as the command line spells it.
pub fn parse_split(s: &str) -> Result<Split, String> {
    match s {
        "train" => Ok(Split::Train),
        "test" | "heldout-env" => Ok(Split::HeldOutEnv),
        "heldout-task" => Ok(Split::HeldOutTask),
        _ => Err(format!(
            "unknown split `{s}`; use \"train\", \"test\" (held-out environments) or \"heldout-task\""
        )),
    }
}

/// The command-line spelling of a split.
pub fn split_name(s: Split) -> &'static str {
    match s {
        Split::Train => "train",
        Split::HeldOutEnv => "test",
        Split::HeldOutTask => "heldout-task",
    }
}

/// Which task a reset loads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Select {
    /// A task of this split drawn uniformly with the slot's RNG.
    Split(Split),
    /// Always this task.
    Task(TaskRef),
}

/// A simulator, its RNG, its task selection and whether its episode ended.
pub struct Slot {
    /// The simulator.
    pub env: Box<dyn Sim>,
    /// The RNG of resets and stochastic dynamics.
    pub rng: Rng,
    /// Which task the next reset loads.
    pub select: Select,
    /// The task loaded by the last reset.
    pub task: TaskRef,
    /// The last step terminated or truncated (the vector env resets it next).
    pub done: bool,
    /// Scratch for a clipped action (no allocation per step).
    action: Vec<f32>,
}

impl Slot {
    /// Wrap `env`; the RNG starts from seed 0 until the first seeded reset.
    pub fn new(env: Box<dyn Sim>) -> Self {
        let action = vec![0.0; env.spec().action.flat_dim()];
        Slot {
            env,
            rng: rng_from_seed(0),
            select: Select::Split(Split::Train),
            task: TaskRef {
                split: Split::Train,
                env: 0,
                task: 0,
            },
            done: false,
            action,
        }
    }

    /// Observation length.
    pub fn obs_dim(&self) -> usize {
        self.env.spec().observation.flat_dim()
    }

    /// Action length (1 for a discrete action).
    pub fn act_dim(&self) -> usize {
        self.env.spec().action.flat_dim()
    }

    /// Check that `t` names a task of the suite, with an error naming the ranges.
    pub fn check_task(&self, t: TaskRef) -> Result<(), String> {
        let suite = self.env.spec().suite;
        if suite.contains(t) {
            return Ok(());
        }
        let (envs, per) = match t.split {
            Split::Train => (suite.train_envs, suite.tasks_per_train_env),
            Split::HeldOutEnv => (suite.test_envs, suite.tasks_per_test_env),
            Split::HeldOutTask => (suite.train_envs, suite.heldout_tasks_per_train_env),
        };
        Err(format!(
            "task (split \"{}\", env {}, task {}) is not in the suite: split \"{}\" has envs 0..{envs} with tasks 0..{per} each",
            split_name(t.split),
            t.env,
            t.task,
            split_name(t.split)
        ))
    }

    /// Reseed (when `seed` is given), pick the task per [`Slot::select`] and
    /// reset into `obs`.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) {
        if let Some(s) = seed {
            self.rng = rng_from_seed(s);
        }
        let task = match self.select {
            Select::Task(t) => t,
            Select::Split(split) => {
                let suite = self.env.spec().suite;
                let i = self.rng.random_range(0..suite.len(split));
                suite.task(split, i)
            }
        };
        self.task = task;
        self.done = false;
        self.env.reset(task, &mut self.rng, obs);
    }

    /// Step with `action` (a box action is clipped into its bounds, a
    /// discrete index must be valid: the caller checks with
    /// [`Slot::check_action`]).
    pub fn step(&mut self, action: &[f32], obs: &mut [f32]) -> StepOutcome {
        self.action.copy_from_slice(action);
        self.env.spec().action.clip(&mut self.action);
        let out = self.env.step(&self.action, &mut self.rng, obs);
        self.done = out.terminated || out.truncated;
        out
    }

    /// Whether `action` can be applied: right length, finite, and a valid
    /// index for a discrete action.
    pub fn check_action(space: &Space, action: &[f32]) -> Result<(), String> {
        if action.len() != space.flat_dim() {
            return Err(format!(
                "action has {} values, the action space needs {}",
                action.len(),
                space.flat_dim()
            ));
        }
        if let Some(bad) = action.iter().find(|v| !v.is_finite()) {
            return Err(format!("action value {bad} is not finite"));
        }
        if let Space::Discrete(n) = space {
            let a = action[0];
            if a < 0.0 || a.fract() != 0.0 || a as usize >= *n {
                return Err(format!("action {a} is not in Discrete({n}) (0..{n})"));
            }
        }
        Ok(())
    }
}
