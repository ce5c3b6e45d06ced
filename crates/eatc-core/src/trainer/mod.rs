//! The generic EAT-C orchestrator (paper Alg. 3–5, docs/DESIGN.md §2): generic over the
//! environment ([`GoalEnv`] + [`Perturbable`] + [`Restore`]), the [`Agent`], the
//! [`Planner`] and the [`EnvGenerator`]. Training and evaluation do no file
//! I/O: the caller (the `eatc` binary) drives [`Trainer::train_task`],
//! evaluates, logs and decides when to checkpoint. Checkpoints are the one
//! place this module touches files: [`Strategy::save`] / [`Strategy::load`]
//! write and read the trainer's state (`trainer.json`, with the helpers
//! [`save_json`], [`save_part`] and their `load_*` twins) and each
//! component's [`crate::Persist`] files under a folder the caller gives.
//!
//! Data flow of one episode on a task (s0, g):
//! 1. **top-down** (Alg. 4) per phase p: for k = 1..K train π_p on the previous
//!    episode's midpoints of layers ≤ k and D_p, then sample layer k's midpoints;
//! 2. **bottom-up** (Alg. 5) for k = K..0: restore E_0 and s0; for every
//!    sub-task (g_{t−1}, g_t) of layer k (all phases in order) the generator
//!    perturbs the environment (infeasible proposals are reverted and counted),
//!    the agent acts for up to the sub-task budget; REACH retries a failed
//!    sub-task from the state it started in, with a temporary midpoint
//!    (bounded by `max_replans`); after the layer the agent and the generator train;
//! 3. the midpoints are charged their child segments' costs (measured where
//!    executed, the planner's cost model elsewhere) for the next top-down pass.

mod config;
mod episode;
mod eval;
mod rollout;
mod strategy;
mod teacher;
#[cfg(test)]
mod tests;

pub use config::{
    Components, GeneratorPolicy, GeneratorReward, GeneratorSchedule, GoalSlots, LayerSchedule,
    SubgoalReward, TestActions, TestTree, TrainerConfig,
};
pub use eval::{eval_rng, evaluate_with, EvalEpisode, EvalReport, SplitReport, TestStep};
pub use rollout::{
    flat_episode, run_subtask, run_subtask_observed, NextGoal, Storage, Subtask, SubtaskResult,
};
pub use strategy::{load_json, load_part, save_json, save_part, Strategy};
pub use teacher::{EpisodeOutcome, Teacher};

use crate::{
    ActMode, Agent, EnvGenerator, GoalEnv, MidpointSample, Perturbable, Planner, Restore, Rng,
    SegmentRecord, Split, Stats, TrainError,
};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Length of the agent's input for an environment with [`GoalSlots::Shared`]:
/// observation ⊕ sub-goal ⊕ (sub-goal − achieved goal).
pub fn agent_input_dim<E: GoalEnv + ?Sized>(env: &E) -> usize {
    InputLayout::of(env, GoalSlots::Shared, false).dim()
}

/// Build the agent's input with [`GoalSlots::Shared`]:
/// `obs ⊕ goal ⊕ (goal − achieved)` into `out`.
pub fn agent_input(obs: &[f32], goal: &[f32], achieved: &[f32], out: &mut [f32]) {
    InputLayout {
        obs: obs.len(),
        goal: goal.len(),
        slots: 1,
        flag: false,
    }
    .write(obs, goal, achieved, 0, false, out);
}

/// The layout of the agent's input: the observation, then per goal slot
/// the sub-goal and the sub-goal minus the achieved goal
/// (`obs ⊕ [goal ⊕ (goal − achieved)] × slots`), each slot followed by the
/// target flag ([`super::TrainerConfig::target_flag`]: 1 for a phase
/// target, 0 for an interior sub-goal) when the layout has one. With
/// [`GoalSlots::Shared`] there is one slot; with [`GoalSlots::PerPhase`] one
/// per phase, and a goal of phase p fills slot p, the others zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputLayout {
    obs: usize,
    goal: usize,
    slots: usize,
    flag: bool,
}

impl InputLayout {
    /// The layout for `env` with `slots`, with the target flag if `flag`.
    pub fn of<E: GoalEnv + ?Sized>(env: &E, slots: GoalSlots, flag: bool) -> Self {
        let spec = env.spec();
        InputLayout {
            obs: spec.observation.flat_dim(),
            goal: spec.goal.flat_dim(),
            slots: match slots {
                GoalSlots::Shared => 1,
                GoalSlots::PerPhase => env.phases().max(1),
            },
            flag,
        }
    }

    /// The layout a trainer with `cfg` builds its agent's inputs with
    /// ([`super::TrainerConfig::goal_slots`], [`super::TrainerConfig::target_flag`]).
    pub fn of_config<E: GoalEnv + ?Sized>(env: &E, cfg: &TrainerConfig) -> Self {
        Self::of(env, cfg.goal_slots, cfg.target_flag)
    }

    /// Values per goal slot: goal, goal − achieved, and the flag if any.
    fn slot_len(&self) -> usize {
        2 * self.goal + usize::from(self.flag)
    }

    /// Length of the input: what the agent's networks are built for.
    pub fn dim(&self) -> usize {
        self.obs + self.slot_len() * self.slots
    }

    /// Write the input for a goal of `phase` into `out` (`phase` past the
    /// last phase, as after the solving step, uses the last slot); `target`
    /// says whether the goal is the phase's target (the flag, if the layout
    /// has one).
    pub fn write(
        &self,
        obs: &[f32],
        goal: &[f32],
        achieved: &[f32],
        phase: usize,
        target: bool,
        out: &mut [f32],
    ) {
        debug_assert_eq!(obs.len(), self.obs);
        debug_assert_eq!(goal.len(), self.goal);
        debug_assert_eq!(out.len(), self.dim());
        let (o, rest) = out.split_at_mut(self.obs);
        o.copy_from_slice(obs);
        let slot = phase.min(self.slots - 1);
        for (i, pair) in rest.chunks_exact_mut(self.slot_len()).enumerate() {
            if i != slot {
                pair.fill(0.0);
                continue;
            }
            let (g, rest) = pair.split_at_mut(self.goal);
            let (d, flag) = rest.split_at_mut(self.goal);
            g.copy_from_slice(goal);
            for ((d, g), a) in d.iter_mut().zip(goal).zip(achieved) {
                *d = g - a;
            }
            if let Some(f) = flag.first_mut() {
                *f = if target { 1.0 } else { 0.0 };
            }
        }
    }
}

/// Length of the generator's state s_e: perturbation observation ⊕ g_{t−1} ⊕
/// g_t ⊕ achieved goal.
pub fn generator_state_dim<E: Perturbable + ?Sized>(env: &E) -> usize {
    env.perturbation_obs_dim() + 3 * env.spec().goal.flat_dim()
}

/// Step budget of one sub-task of layer `k` (documented in docs/DECISIONS.md):
/// `max(τ_max, horizon / (phases · 2^k))`, so that a layer-0 sub-task (the
/// whole phase) gets its share of the horizon and bottom-layer sub-tasks get τ_max.
pub fn subtask_budget<E: GoalEnv + ?Sized>(env: &E, layer: usize) -> usize {
    let spec = env.spec();
    let share = spec.horizon / (env.phases().max(1) * (1usize << layer.min(20)));
    spec.subtask_budget.max(share).max(1)
}

/// Counters accumulated since the last evaluation (reset by
/// [`Trainer::take_counters`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Environment-generator proposals.
    pub proposals: u64,
    /// Proposals reverted as infeasible (paper Table 9).
    pub infeasible: u64,
    /// Proposals reverted because they would have covered a pending
    /// sub-goal or a key object's neighbourhood.
    #[serde(default)]
    pub protected: u64,
    /// Tasks sampled since the start of the run (a snapshot taken by
    /// [`Trainer::take_counters`]): how many layouts the agent has seen.
    #[serde(default)]
    pub tasks_seen: u64,
    /// REACH re-plans.
    pub replans: u64,
    /// Environment steps of the unperturbed counterfactual sub-tasks of
    /// [`GeneratorReward::Counterfactual`] (not training steps).
    #[serde(default)]
    pub counterfactual_steps: u64,
    /// Sum of the generator's episode returns and their count.
    pub eg_return_sum: f64,
    /// Generator episodes (one per executed layer).
    pub eg_episodes: u64,
    /// Per layer: (measured cost sum, predicted cost sum, layers counted).
    pub layer_costs: Vec<(f64, f64, u64)>,
    /// Per layer: the cost model's price of the bisecting tree between the
    /// same endpoints (the untrained planner's plan), summed like
    /// `layer_costs`' predicted cost.
    #[serde(default)]
    pub bisect_costs: Vec<f64>,
    /// Interior sub-goals already within reach (`GoalEnv::subgoal_reached`)
    /// when their sub-task would start: run, and reached on their first
    /// step, or skipped with [`TrainerConfig::skip_reached_subgoals`].
    #[serde(default)]
    pub subgoals_already_reached: u64,
    /// Sub-tasks attempted and reached.
    pub subtasks: u64,
    /// Sub-tasks reached.
    pub subtasks_reached: u64,
    /// Training layers that ended with the task solved.
    pub layers_solved: u64,
    /// Training layers executed.
    pub layers: u64,
    /// Latest statistics of the learners.
    pub agent_stats: Stats,
    /// Latest planner statistics.
    pub planner_stats: Stats,
    /// Latest generator statistics.
    pub eg_stats: Stats,
}

/// Everything the trainer itself must carry across a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainerState {
    /// The trainer's RNG (task sampling, environment stochasticity, sampling
    /// of policies).
    pub rng: Rng,
    /// Environment steps so far.
    pub env_steps: u64,
    /// Episodes so far.
    pub episodes: u64,
    /// Tasks sampled so far.
    pub tasks: u64,
    /// D_p: executed segments (bounded ring).
    pub segments: VecDeque<SegmentRecord>,
    /// The previous episode's midpoints with their charged costs.
    pub midpoints: Vec<MidpointSample>,
    /// Counters since the last evaluation.
    pub counters: Counters,
    /// Sub-goal points of every layer of the last episode (all phases in
    /// order), per layer — for rendering.
    pub last_tree: Vec<Vec<Vec<f32>>>,
    /// The task of the last episode.
    #[serde(default)]
    pub last_task: Option<crate::TaskRef>,
    /// θ of the last episode's E_0 (before any generator change), where the
    /// environment exposes it ([`Perturbable::params_snapshot`]).
    #[serde(default)]
    pub last_theta0: Option<Vec<f32>>,
    /// θ at the end of each layer's pass of the last episode (after the
    /// generator's changes), per layer — for `eatc render RUN_DIR`.
    #[serde(default)]
    pub last_theta: Vec<Option<Vec<f32>>>,
}

/// What one [`Trainer::train_task`] call did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskReport {
    /// The task trained on.
    pub task: crate::TaskRef,
    /// Environment steps it took.
    pub env_steps: u64,
    /// Whether layer 0 of the last episode solved the task.
    pub solved: bool,
}

/// The orchestrator. Fields are public so the caller can persist and inspect
/// the components.
pub struct Trainer<E, A, P, G> {
    /// The environment (and its task suite).
    pub env: E,
    /// The agent π.
    pub agent: A,
    /// The planner π_p.
    pub planner: P,
    /// The environment generator π_e.
    pub generator: G,
    /// An optional curriculum teacher (ALP-GMM, VDS): picks tasks, sets θ,
    /// sees transitions and outcomes.
    pub teacher: Option<Box<dyn Teacher<E>>>,
    cfg: TrainerConfig,
    state: TrainerState,
    seed: u64,
}

impl<E, A, P, G> Trainer<E, A, P, G>
where
    E: Perturbable + Restore,
    A: Agent,
    P: Planner,
    G: EnvGenerator,
{
    /// A trainer with a fresh state seeded by `seed`.
    pub fn new(env: E, agent: A, planner: P, generator: G, cfg: TrainerConfig, seed: u64) -> Self {
        let state = TrainerState {
            rng: crate::rng_from_seed(seed ^ 0x7a5c_0e8a_11ce_0001),
            env_steps: 0,
            episodes: 0,
            tasks: 0,
            segments: VecDeque::new(),
            midpoints: Vec::new(),
            counters: Counters::default(),
            last_tree: Vec::new(),
            last_task: None,
            last_theta0: None,
            last_theta: Vec::new(),
        };
        Trainer {
            env,
            agent,
            planner,
            generator,
            teacher: None,
            cfg,
            state,
            seed,
        }
    }

    /// Attach a curriculum teacher.
    pub fn with_teacher(mut self, teacher: Box<dyn Teacher<E>>) -> Self {
        self.teacher = Some(teacher);
        self
    }

    /// The run seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The configuration.
    pub fn config(&self) -> &TrainerConfig {
        &self.cfg
    }

    /// The trainer's own state (serialise it into a checkpoint).
    pub fn state(&self) -> &TrainerState {
        &self.state
    }

    /// Replace the trainer's state by one from a checkpoint.
    pub fn set_state(&mut self, state: TrainerState) {
        self.state = state;
    }

    /// Environment steps so far.
    pub fn env_steps(&self) -> u64 {
        self.state.env_steps
    }

    /// Whether the step budget is spent.
    pub fn done(&self) -> bool {
        self.state.env_steps >= self.cfg.total_env_steps
    }

    /// Take (and reset) the counters accumulated since the last call.
    pub fn take_counters(&mut self) -> Counters {
        self.state.counters.tasks_seen = self.state.tasks;
        std::mem::take(&mut self.state.counters)
    }

    /// Alg. 3, one iteration: sample a training task and run n episodes of
    /// top-down planning and bottom-up traversal on it.
    pub fn train_task(&mut self) -> Result<TaskReport, TrainError> {
        let suite = self.env.spec().suite;
        let chosen = match self.teacher.as_mut() {
            Some(t) => t.choose_task(&mut self.env, &mut self.agent, &mut self.state.rng)?,
            None => None,
        };
        let task = match chosen {
            Some(t) if suite.contains(t) => t,
            Some(t) => {
                return Err(TrainError::new(
                    "teacher",
                    format!("chose task {t:?}, which is not in the suite"),
                ))
            }
            None => {
                let n = suite.len(Split::Train);
                let i = self.state.rng.random_range(0..n);
                suite.task(Split::Train, i)
            }
        };
        let before = self.state.env_steps;
        let mut solved = false;
        for _ in 0..self.cfg.episodes_per_task {
            solved = self.episode(task)?;
            self.state.episodes += 1;
            if self.done() {
                break;
            }
        }
        self.state.tasks += 1;
        Ok(TaskReport {
            task,
            env_steps: self.state.env_steps - before,
            solved,
        })
    }

    /// Top-down construction of one phase's tree (Alg. 4). `train` updates the
    /// planner before each layer (training); evaluation passes `false`.
    fn build_tree(
        &mut self,
        start: &[f32],
        target: &[f32],
        ctx: &[f32],
        mode: ActMode,
        train: bool,
        pending: &mut Vec<episode::Pending>,
        phase: usize,
    ) -> Result<crate::SubgoalTree, TrainError> {
        let depth = self.cfg.effective_depth();
        let mut tree = crate::SubgoalTree::new(start, target, depth);
        let mut raw = vec![0.0; start.len()];
        let mut g = vec![0.0; start.len()];
        for k in 1..=depth {
            if train && !self.state.midpoints.is_empty() {
                let upto: Vec<MidpointSample> = self
                    .state
                    .midpoints
                    .iter()
                    .filter(|m| m.layer <= k)
                    .cloned()
                    .collect();
                let segs = self.state.segments.make_contiguous();
                let stats = self.planner.train(&upto, segs, &mut self.state.rng)?;
                self.state.counters.planner_stats = stats;
            }
            let mids: Vec<_> = tree.layer_midpoints(k).collect();
            for (l, m, r) in mids {
                // a midpoint's parents are its layer-(k-1) neighbours l and r
                let (a, b) = (tree.point(l).to_vec(), tree.point(r).to_vec());
                if !train && self.cfg.test_tree == TestTree::Bisect {
                    crate::midpoint(&a, &b, &mut raw);
                } else {
                    self.planner
                        .propose(&a, &b, ctx, mode, &mut self.state.rng, &mut raw);
                }
                g.copy_from_slice(&raw);
                if g.iter().any(|v| !v.is_finite()) {
                    // a diverged planner must not poison the environment
                    crate::midpoint(&a, &b, &mut g);
                }
                self.env.project_subgoal(&mut g);
                if !train && self.cfg.test_tree == TestTree::Cheaper {
                    let mut m = vec![0.0; g.len()];
                    crate::midpoint(&a, &b, &mut m);
                    self.env.project_subgoal(&mut m);
                    let cost = |x: &[f32]| {
                        self.planner.charge(
                            self.planner.segment_cost(&a, x, ctx),
                            self.planner.segment_cost(x, &b, ctx),
                        )
                    };
                    if cost(&m) < cost(&g) {
                        g.copy_from_slice(&m);
                    }
                }
                tree.set(m, &g);
                pending.push((phase, k, l, m, raw.clone()));
            }
        }
        Ok(tree)
    }
}
