//! The test protocol (paper §5, App. C): no generator, no learning; the
//! planner builds each phase's tree deterministically and the agent follows the
//! bottom layer with deterministic actions, moving on from an interior sub-goal
//! when it is reached or its budget is spent, and pursuing each phase target
//! until the environment advances the phase (never running ahead of it);
//! success is the task's own success within the horizon.

use super::{subtask_budget, Trainer};
use crate::{
    ActMode, Agent, EnvGenerator, Perturbable, Planner, Restore, Split, SuiteSpec, TaskRef,
    TrainError,
};
use serde::{Deserialize, Serialize};

/// Evaluation of one split.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SplitReport {
    /// Tasks evaluated.
    pub tasks: usize,
    /// Fraction of tasks solved.
    pub success_rate: f64,
    /// Mean environment return (without sub-goal rewards).
    pub mean_return: f64,
    /// Fraction of episodes that ended in a collision (arm).
    pub collision_rate: f64,
    /// Mean episode length.
    pub mean_steps: f64,
    /// Mean fraction of key steps (phases) completed.
    #[serde(default)]
    pub mean_progress: f64,
    /// Episodes that reached the last phase of a task of two or more phases
    /// (the pusher's push, the gridworld's final trip).
    #[serde(default)]
    pub last_phase_episodes: usize,
    /// Mean [`EvalEpisode::last_phase_closure`] over those episodes (0 when
    /// there are none): how much of the distance between where the last
    /// phase's achieved goal started and its target the agent closed — on
    /// the pusher, how far it pushed the object toward the goal once it had
    /// reached the pushing side.
    #[serde(default)]
    pub mean_last_phase_closure: f64,
}

/// The two Table 2 columns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// New random environments never used in training.
    pub heldout_env: SplitReport,
    /// Training environments with new tasks.
    pub heldout_task: SplitReport,
}

/// One test episode's outcome.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EvalEpisode {
    /// The task was solved within the horizon.
    pub success: bool,
    /// Environment return (without sub-goal rewards).
    pub ret: f32,
    /// The episode ended in a collision.
    pub collided: bool,
    /// Environment steps.
    pub steps: usize,
    /// Fraction of the task's phases (key steps) completed, in [0, 1]: a
    /// graded measure of progress where success is still rare.
    pub progress: f32,
    /// For a task of two or more phases whose last phase the episode
    /// reached: `(d₀ − d) / d₀`, where `d₀` is the goal distance from the
    /// last phase's start endpoint (the task's reset state: the pusher's
    /// object at reset) to its target where it is at the end of the episode
    /// (a moving target, [`crate::GoalEnv::track_target`], where it went) and
    /// `d` that of the achieved goal then. 1 = closed completely, 0 = no progress,
    /// negative = moved away. `None` when the last phase was not reached.
    pub last_phase_closure: Option<f32>,
}

impl EvalEpisode {
    /// Set [`EvalEpisode::progress`] from the environment's phase.
    pub fn with_progress_of<E: crate::GoalEnv + ?Sized>(mut self, env: &E) -> Self {
        let phases = env.phases().max(1);
        self.progress = (env.phase().min(phases) as f32) / phases as f32;
        self.last_phase_closure = last_phase_closure(env);
        self
    }
}

/// [`EvalEpisode::last_phase_closure`] of the environment's current state.
fn last_phase_closure<E: crate::GoalEnv + ?Sized>(env: &E) -> Option<f32> {
    let phases = env.phases();
    if phases < 2 || env.phase() + 1 < phases {
        return None;
    }
    let gd = env.spec().goal.flat_dim();
    let (mut start, mut target, mut achieved) = (vec![0.0; gd], vec![0.0; gd], vec![0.0; gd]);
    env.phase_endpoints(phases - 1, &mut start, &mut target);
    env.track_target(&mut target);
    env.achieved_goal(&mut achieved);
    let d0 = env.goal_distance(&start, &target);
    if d0 <= f32::EPSILON {
        return None;
    }
    Some((d0 - env.goal_distance(&achieved, &target)) / d0)
}

/// What a recorded test episode shows its observer at every frame
/// ([`Trainer::eval_task_recorded`]).
#[derive(Debug, Clone, Copy)]
pub struct TestStep<'a> {
    /// Environment steps of the episode so far (0: the start state).
    pub step: usize,
    /// Environment return so far.
    pub ret: f32,
    /// The sub-goal the agent pursues (the phase target for a key step,
    /// where the environment has it at this frame: [`crate::GoalEnv::track_target`]).
    pub goal: &'a [f32],
    /// `goal` is the phase's target (a key step), not an interior sub-goal.
    pub target: bool,
    /// The phase the sub-goal belongs to.
    pub phase: usize,
    /// The sub-goal tree of every phase, per layer: layer k's points of all
    /// phases in order (as [`super::TrainerState::last_tree`]); the agent
    /// follows the last layer.
    pub tree: &'a [Vec<Vec<f32>>],
}

/// The evaluation RNG of test episode `salt` of a run seeded `seed`: every
/// method evaluates the same tasks with the same randomness, independent of
/// the training RNG.
pub fn eval_rng(seed: u64, salt: u64) -> crate::Rng {
    crate::rng_from_seed(seed ^ 0xe7a1_0000 ^ salt.wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// The test protocol's bookkeeping, shared by every method: `tasks` tasks
/// spread evenly over each held-out split, each run by `episode` with its own
/// RNG ([`eval_rng`]), averaged into the two Table 2 columns.
pub fn evaluate_with(
    suite: SuiteSpec,
    seed: u64,
    tasks: usize,
    mut episode: impl FnMut(TaskRef, &mut crate::Rng) -> Result<EvalEpisode, TrainError>,
) -> Result<EvalReport, TrainError> {
    let mut report = EvalReport::default();
    for split in [Split::HeldOutEnv, Split::HeldOutTask] {
        let n = suite.len(split);
        let m = tasks.min(n).max(1);
        let mut r = SplitReport {
            tasks: m,
            ..Default::default()
        };
        for i in 0..m {
            let task = suite.task(split, i * n / m);
            let mut rng = eval_rng(seed, i as u64);
            let e = episode(task, &mut rng)?;
            r.success_rate += e.success as u8 as f64;
            r.mean_return += e.ret as f64;
            r.collision_rate += e.collided as u8 as f64;
            r.mean_steps += e.steps as f64;
            r.mean_progress += e.progress as f64;
            if let Some(c) = e.last_phase_closure {
                r.last_phase_episodes += 1;
                r.mean_last_phase_closure += c as f64;
            }
        }
        if r.last_phase_episodes > 0 {
            r.mean_last_phase_closure /= r.last_phase_episodes as f64;
        }
        for v in [
            &mut r.success_rate,
            &mut r.mean_return,
            &mut r.collision_rate,
            &mut r.mean_steps,
            &mut r.mean_progress,
        ] {
            *v /= m as f64;
        }
        match split {
            Split::HeldOutEnv => report.heldout_env = r,
            _ => report.heldout_task = r,
        }
    }
    Ok(report)
}

impl<E, A, P, G> Trainer<E, A, P, G>
where
    E: Perturbable + Restore,
    A: Agent,
    P: Planner,
    G: EnvGenerator,
{
    /// Evaluate on `tasks` tasks of each held-out split. Uses its own RNG
    /// (seeded from the run seed and the task), so evaluating does not change
    /// the course of training.
    pub fn evaluate(&mut self, tasks: usize) -> Result<EvalReport, TrainError> {
        let suite = self.env.spec().suite;
        let seed = self.seed;
        evaluate_with(suite, seed, tasks, |task, rng| {
            let train_rng = std::mem::replace(&mut self.state.rng, rng.clone());
            let result = self
                .eval_task_inner(task, &mut |_, _| {})
                .map(|e| e.with_progress_of(&self.env));
            self.state.rng = train_rng;
            result
        })
    }

    /// One test episode of the test protocol on `task`, with evaluation RNG `salt`.
    pub fn eval_task(&mut self, task: TaskRef, salt: u64) -> Result<EvalEpisode, TrainError> {
        self.eval_task_recorded(task, salt, &mut |_, _| {})
    }

    /// [`Trainer::eval_task`] showing the environment to `on_step` at the
    /// start state and after every step, with the sub-goal pursued and the
    /// tree ([`TestStep`]): the test protocol itself, recorded (the
    /// evaluation of split index `i` uses `salt = i`, as
    /// [`Trainer::evaluate`] does).
    pub fn eval_task_recorded(
        &mut self,
        task: TaskRef,
        salt: u64,
        on_step: &mut dyn FnMut(&E, &TestStep<'_>),
    ) -> Result<EvalEpisode, TrainError> {
        let train_rng = std::mem::replace(&mut self.state.rng, eval_rng(self.seed, salt));
        let result = self
            .eval_task_inner(task, on_step)
            .map(|e| e.with_progress_of(&self.env));
        self.state.rng = train_rng;
        result
    }

    fn eval_task_inner(
        &mut self,
        task: TaskRef,
        on_step: &mut dyn FnMut(&E, &TestStep<'_>),
    ) -> Result<EvalEpisode, TrainError> {
        let spec = self.env.spec().clone();
        let gd = spec.goal.flat_dim();
        let mut obs = vec![0.0; spec.observation.flat_dim()];
        self.env.reset(task, &mut self.state.rng, &mut obs);
        let mut ctx = vec![0.0; spec.context_dim];
        self.env.context(&mut ctx);
        let depth = self.cfg.effective_depth();
        let (mut start, mut target) = (vec![0.0; gd], vec![0.0; gd]);
        let mut trees = Vec::new();
        let mut pending = Vec::new();
        for p in 0..self.env.phases() {
            self.env.phase_endpoints(p, &mut start, &mut target);
            trees.push(self.build_tree(
                &start,
                &target,
                &ctx,
                ActMode::Deterministic,
                false,
                &mut pending,
                p,
            )?);
        }
        let seq = Self::layer_items(&trees, depth, |p| self.cfg.plans_phase(p));
        let budget = subtask_budget(&self.env, depth);
        let mut ep = EvalEpisode::default();
        let tree: Vec<Vec<Vec<f32>>> = (0..=depth)
            .map(|k| trees.iter().flat_map(|t| t.layer_points(k)).collect())
            .collect();
        let mut achieved = vec![0.0; gd];
        for item in &seq {
            if self.env.phase() > item.phase {
                continue; // the phase is done: its remaining sub-goals are moot
            }
            if self.cfg.skip_reached_subgoals && self.already_reached(item, &mut achieved) {
                continue; // already reached: not a sub-task
            }
            // an interior sub-goal that times out is skipped; the phase target
            // (the key step) is pursued until the environment advances the
            // phase or the horizon ends it, so the agent is never sent on to
            // the next phase's sub-goals while the environment still waits
            let b = if item.target { spec.horizon } else { budget };
            let (steps0, ret0) = (ep.steps, ep.ret);
            let mut k = 0;
            if steps0 == 0 {
                // the start frame shows the goal as the sub-task's first
                // input holds it (a phase target where it is now)
                let mut shown = item.goal.clone();
                if item.target {
                    self.env.track_target(&mut shown);
                }
                on_step(
                    &self.env,
                    &TestStep {
                        step: 0,
                        ret: 0.0,
                        goal: &shown,
                        target: item.target,
                        phase: item.phase,
                        tree: &tree,
                    },
                );
            }
            let r = super::run_subtask_observed(
                &mut self.env,
                &mut self.agent,
                &mut self.state.rng,
                &super::Subtask {
                    sample: self.cfg.test_actions == super::TestActions::Sample,
                    goal: &item.goal,
                    target: item.target,
                    next_goal: None,
                    next_subgoal: None,
                    budget: b,
                    layer: depth,
                    learn: None,
                    pursue: self.cfg.subgoal_shaping,
                    goal_slots: self.cfg.goal_slots,
                    target_flag: self.cfg.target_flag,
                },
                &mut |_| {},
                &mut |env, ret, goal| {
                    k += 1;
                    on_step(
                        env,
                        &TestStep {
                            step: steps0 + k,
                            ret: ret0 + ret,
                            goal,
                            target: item.target,
                            phase: item.phase,
                            tree: &tree,
                        },
                    )
                },
            );
            ep.ret += r.reward;
            ep.steps += r.steps;
            ep.collided |= r.collided;
            if r.solved {
                ep.success = true;
                break;
            }
            if r.env_ended || (item.target && !r.reached) {
                break;
            }
        }
        Ok(ep)
    }
}
