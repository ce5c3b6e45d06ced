//! The environment side of the design: goal-conditioned environments, their task
//! suites, perturbation by an environment generator, and save/restore.
//!
//! An environment instance *is* its suite: it is built from a config holding a
//! seed, and [`Env::reset`] loads any environment/task of the suite named by a
//! [`TaskRef`]. All data crosses as flat `f32` slices described by a
//! [`Space`](crate::Space). Buffers are passed in by the caller, so stepping
//! allocates nothing.

use crate::{Rng, Space};
use serde::{Deserialize, Serialize};

/// Which part of a suite a task comes from (paper §5, the two Table 2 columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Split {
    /// Training environments and their training tasks.
    Train,
    /// Held-out environments never used in training ("new random environments").
    HeldOutEnv,
    /// Training environments with new tasks not used in training.
    HeldOutTask,
}

/// One task of a suite: the `env`-th environment layout of `split` and its
/// `task`-th task (start state and goal).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct TaskRef {
    /// The split.
    pub split: Split,
    /// Environment (layout) index within the split.
    pub env: usize,
    /// Task index within that environment.
    pub task: usize,
}

/// How many environments and tasks each split of a suite holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SuiteSpec {
    /// Training environments (gridworld 250, pusher 50).
    pub train_envs: usize,
    /// Tasks per training environment (gridworld 1, pusher 80).
    pub tasks_per_train_env: usize,
    /// Held-out environments (gridworld 100, pusher 30, arm 100).
    pub test_envs: usize,
    /// Tasks per held-out environment (1 in the paper).
    pub tasks_per_test_env: usize,
    /// New tasks per training environment for [`Split::HeldOutTask`].
    pub heldout_tasks_per_train_env: usize,
}

impl SuiteSpec {
    /// Number of (env, task) pairs in a split.
    pub fn len(&self, split: Split) -> usize {
        match split {
            Split::Train => self.train_envs * self.tasks_per_train_env,
            Split::HeldOutEnv => self.test_envs * self.tasks_per_test_env,
            Split::HeldOutTask => self.train_envs * self.heldout_tasks_per_train_env,
        }
    }

    /// The `i`-th task of a split (row-major over environments then tasks).
    /// Panics if `i >= self.len(split)`.
    pub fn task(&self, split: Split, i: usize) -> TaskRef {
        let per_env = match split {
            Split::Train => self.tasks_per_train_env,
            Split::HeldOutEnv => self.tasks_per_test_env,
            Split::HeldOutTask => self.heldout_tasks_per_train_env,
        };
        assert!(
            i < self.len(split),
            "task index {i} out of range for {split:?}"
        );
        TaskRef {
            split,
            env: i / per_env,
            task: i % per_env,
        }
    }

    /// Whether `task` names an existing task of this suite.
    pub fn contains(&self, task: TaskRef) -> bool {
        let (envs, per_env) = match task.split {
            Split::Train => (self.train_envs, self.tasks_per_train_env),
            Split::HeldOutEnv => (self.test_envs, self.tasks_per_test_env),
            Split::HeldOutTask => (self.train_envs, self.heldout_tasks_per_train_env),
        };
        task.env < envs && task.task < per_env
    }
}

/// Static description of an environment instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    /// Registered name, e.g. `gridworld-hunting`, `pusher`, `arm`.
    pub name: String,
    /// Observation space (the agent additionally sees the current sub-goal; the
    /// environment's observation does not contain it).
    pub observation: Space,
    /// Action space.
    pub action: Space,
    /// Goal / sub-goal space: achieved goals, sub-goals and phase targets live here.
    /// Sub-goals proposed by a planner are clipped into its bounds.
    pub goal: Space,
    /// Goal tolerance ε: a sub-goal `g` is reached when `d(achieved, g) <= ε`.
    pub goal_tolerance: f32,
    /// Dimension of the planner's environment context ([`GoalEnv::context`]).
    pub context_dim: usize,
    /// Episode horizon in environment steps (truncation after this many steps).
    pub horizon: usize,
    /// τ_max: step budget of one sub-task.
    pub subtask_budget: usize,
    /// Sizes of the task suite.
    pub suite: SuiteSpec,
}

/// What one environment step returned (the observation is written into the
/// caller's buffer).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StepOutcome {
    /// Environment reward: key-step rewards plus the exploration term. Sub-goal
    /// rewards are added by the trainer ([`GoalEnv::subgoal_reward`]).
    pub reward: f32,
    /// A true terminal (task solved, agent caught, collision): do not bootstrap.
    pub terminated: bool,
    /// Cut by the horizon (bootstrap from the final observation).
    pub truncated: bool,
    /// The whole task is solved (all phases complete).
    pub success: bool,
}

/// A goal-conditioned environment with a seeded task suite.
pub trait Env {
    /// The static description.
    fn spec(&self) -> &EnvSpec;
    /// Load `task` of the suite and reset to its start state; writes the first
    /// observation into `obs` (length `spec().observation.flat_dim()`).
    /// `rng` drives any stochasticity of the start (may be unused).
    fn reset(&mut self, task: TaskRef, rng: &mut Rng, obs: &mut [f32]);
    /// Apply `action` (length `spec().action.flat_dim()`), write the next
    /// observation into `obs`.
    fn step(&mut self, action: &[f32], rng: &mut Rng, obs: &mut [f32]) -> StepOutcome;
    /// Write the current observation into `obs` without stepping.
    fn observe(&self, obs: &mut [f32]);
}

/// The goal structure of a task: phases (key steps) with targets in the goal
/// space, and the achieved goal.
///
/// A task has `phases()` phases. Phase `p` runs from `phase_endpoints(p).start`
/// to its target; the planner plans sub-goals between them. Interior sub-goals
/// are reached by distance (`d(achieved, g) <= ε`); a phase target is reached
/// when the environment itself advances `phase()` (so a key step that needs an
/// action — pick up, place — counts only when done). `phase() == phases()`
/// means the task is solved.
pub trait GoalEnv: Env {
    /// Number of phases of the current task (gridworld 2–3, pusher 2, arm 1).
    fn phases(&self) -> usize;
    /// The current phase, `0..=phases()`.
    fn phase(&self) -> usize;
    /// Write the achieved goal of the current phase into `out` (length
    /// `spec().goal.flat_dim()`): e.g. the pusher's end effector in phase 0 and
    /// the object in phase 1.
    fn achieved_goal(&self, out: &mut [f32]);
    /// Start and target of phase `p` of the current task as known at reset
    /// (`start`, `target` each of the goal dimension).
    fn phase_endpoints(&self, p: usize, start: &mut [f32], target: &mut [f32]);
    /// Move the current phase's `target` (as [`GoalEnv::phase_endpoints`]
    /// wrote it) to where the target is now. A phase whose key object moves
    /// overrides it — the gridworld's hunting deer — so that the agent's goal
    /// follows the object instead of pointing at the cell it left. The
    /// trainer and the test protocol call it before the first step of a
    /// sub-task aimed at the phase target and after every step of it.
    /// Default: targets stay where `phase_endpoints` put them.
    fn track_target(&self, target: &mut [f32]) {
        let _ = target;
    }
    /// Environment context for the planner (length `spec().context_dim`), e.g.
    /// obstacle parameters.
    fn context(&self, out: &mut [f32]);
    /// Distance in the goal space; Euclidean unless overridden.
    fn goal_distance(&self, a: &[f32], b: &[f32]) -> f32 {
        euclidean(a, b)
    }
    /// Whether the agent, with achieved goal `achieved`, has reached the
    /// interior sub-goal `goal` in its current state. Default: `d(achieved,
    /// goal) <= ε`. An environment whose phases need more than a position
    /// overrides it — the gridworld also requires the object the current phase
    /// must carry (docs/benchmarks/gridworld.md), so walking to a sub-goal cell
    /// after dropping the wood is no success.
    fn subgoal_reached(&self, achieved: &[f32], goal: &[f32]) -> bool {
        self.goal_distance(achieved, goal) <= self.spec().goal_tolerance
    }
    /// Reward for reaching a sub-goal of layer `layer` (paper: 150 / 2^k).
    /// The trainer asks for layer 0 at every layer unless
    /// `trainer.subgoal_reward` is `halving`
    /// ([`crate::trainer::SubgoalReward`]).
    fn subgoal_reward(&self, layer: usize) -> f32 {
        150.0 / (1u64 << layer.min(62)) as f32
    }
    /// The part of the environment's own reward paid on the step that solves
    /// the task (pusher and arm: 150). On that step the trainer adds only what
    /// the layer's sub-goal reward exceeds it by, so the final success is paid
    /// once: `max(success_reward, subgoal_reward(k))`, never their sum.
    /// Default: 0 (the environment pays nothing for success itself).
    fn success_reward(&self) -> f32 {
        0.0
    }
    /// Whether the last step ended in a collision (the arm's collision-rate
    /// metric, paper Table 1). Default: never.
    fn collided(&self) -> bool {
        false
    }
    /// Project a proposed sub-goal into the feasible part of the goal space
    /// (clip to bounds, push out of obstacles). Default: clip to bounds.
    fn project_subgoal(&self, g: &mut [f32]) {
        self.spec().goal.clip(g);
    }
    /// The goal the agent pursues from now on: `Some(g)` an interior sub-goal
    /// of the current phase, `None` the phase's own target (the default after
    /// a reset and after a phase change). An environment whose reward has a
    /// shaping term measures its progress toward this goal, so a sub-task's
    /// dense reward points at the sub-task's goal, not past it at the phase
    /// target (the pusher and the arm; docs/DECISIONS.md "Shaping toward the
    /// pursued goal"). The trainer calls it before every sub-task. Default:
    /// ignored.
    fn pursue(&mut self, goal: Option<&[f32]>) {
        let _ = goal;
    }
    /// Restart the horizon's step count without touching the state, so that a
    /// non-episodic method (Ecological RL) can keep acting past the horizon
    /// without a reset. Returns `false` (and does nothing) when the
    /// environment does not support it. Default: unsupported.
    fn extend_horizon(&mut self) -> bool {
        false
    }
}

/// Result of an environment generator's proposal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Perturbation {
    /// The (clipped) change was applied and the environment passed the
    /// feasibility check.
    Accepted,
    /// The change made the environment infeasible and was reverted.
    RevertedInfeasible,
    /// The change would have covered a protected point (a pending sub-goal or
    /// the neighbourhood of an object the task needs) and was reverted.
    RevertedProtected,
}

/// An environment an environment generator can perturb (paper §3.2.2, Eq. 5).
pub trait Perturbable: GoalEnv {
    /// Action space of the generator (b_t).
    fn perturbation_space(&self) -> &Space;
    /// How a discrete [`Perturbable::perturbation_space`] factors:
    /// `Some((n, k))` when it is `Space::Discrete(n^k)` and an index `b` is
    /// `k` independent choices of `n`, choice `i` being `(b / n^i) % n` (the
    /// gridworld: one move of five for each of three obstacles). A generator
    /// may then learn the choices separately. Default: `None` (no structure).
    fn perturbation_factors(&self) -> Option<(usize, usize)> {
        None
    }
    /// The generator's observation of the environment near the agent (length
    /// `perturbation_obs_dim()`); the trainer appends the sub-task's goals and
    /// the agent's achieved goal to build s_e.
    fn perturbation_obs(&self, out: &mut [f32]);
    /// Dimension of [`Perturbable::perturbation_obs`].
    fn perturbation_obs_dim(&self) -> usize;
    /// Clip `b` per Eq. 5, apply it, check feasibility; revert and report if
    /// infeasible. Never leaves an infeasible environment in place.
    fn perturb(&mut self, b: &[f32]) -> Perturbation;
    /// [`Perturbable::perturb`], refusing (and reverting) a change that would
    /// make any point of `protected` unreachable: `protected` holds goal-space
    /// points back to back (length a multiple of the goal dimension) — the
    /// trainer passes the sub-goals of the layer still ahead of the agent. An
    /// environment also protects what its task needs (the gridworld: the cells
    /// around the key objects). Default: no protection beyond `perturb`'s own
    /// feasibility check.
    fn perturb_protecting(&mut self, b: &[f32], protected: &[f32]) -> Perturbation {
        let _ = protected;
        self.perturb(b)
    }
    /// Whether the environment has a hand-written adversary
    /// ([`Perturbable::scripted_proposal`]). Default: `false`.
    fn has_scripted_proposal(&self) -> bool {
        false
    }
    /// Write the hand-written adversary's proposal for the current state
    /// into `b` (`trainer.generator_policy = "scripted"` uses it in place of
    /// the learned generator). Only called when
    /// [`Perturbable::has_scripted_proposal`] is `true`; the default writes
    /// the space's zero action.
    fn scripted_proposal(&self, b: &mut [f32]) {
        b.fill(0.0);
    }
    /// The current environment parameters θ (flat, as [`EnvParams::params`]
    /// writes them), so the trainer can record what the generator changed for
    /// `eatc render` (paper Fig. 5/9); `None` when not exposed. Default: `None`.
    fn params_snapshot(&self) -> Option<Vec<f32>> {
        None
    }
}

/// The environment parameters θ as a whole (for generators that sample whole
/// environments: ALP-GMM, POET; paper A.4).
pub trait EnvParams: Env {
    /// Bounds of θ (Table 3's min/max per parameter).
    fn param_space(&self) -> &Space;
    /// Write the current θ into `out`.
    fn params(&self, out: &mut [f32]);
    /// Set θ (clipped into bounds) on the current task. An infeasible θ is
    /// rejected and the environment is left unchanged.
    fn set_params(&mut self, theta: &[f32]) -> Perturbation;
    /// The current θ as a new vector (what an environment that exposes θ
    /// returns from [`Perturbable::params_snapshot`]).
    fn params_vec(&self) -> Vec<f32> {
        let mut theta = vec![0.0; self.param_space().flat_dim()];
        self.params(&mut theta);
        theta
    }
    /// Bounds of the task parameters (start, object and goal positions) a
    /// curriculum may also control (ALP-GMM "control all", paper Table 11), or
    /// `None` when the environment does not expose them. Default: `None`.
    fn task_param_space(&self) -> Option<&Space> {
        None
    }
    /// Write the current task parameters into `out` (length of
    /// [`EnvParams::task_param_space`]). Default: nothing.
    fn task_params(&self, out: &mut [f32]) {
        let _ = out;
    }
    /// Set the task parameters (clipped into bounds) after a reset; an
    /// infeasible setting is rejected and the task left unchanged. Default:
    /// rejected.
    fn set_task_params(&mut self, p: &[f32]) -> Perturbation {
        let _ = p;
        Perturbation::RevertedInfeasible
    }
}

/// Save and restore the whole simulator state (the bottom-up pass restores E_0
/// and s0 at every layer).
pub trait Restore {
    /// A complete copy of the state.
    type State: Clone;
    /// Save the state.
    fn save_state(&self) -> Self::State;
    /// Restore a state saved from this instance; stepping afterwards reproduces
    /// the original trajectory exactly.
    fn restore_state(&mut self, state: &Self::State);
}

/// The geometric midpoint of `a` and `b`, written to `out` (the bisecting
/// prior of the planner).
pub fn midpoint(a: &[f32], b: &[f32], out: &mut [f32]) {
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        *o = 0.5 * (x + y);
    }
}

/// Euclidean distance of two equal-length slices.
pub fn euclidean(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len(), "euclidean: length mismatch");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}
