//! Hierarchical RL baseline (paper §5 "a hierarchical RL method (Zhang et al.,
//! 2021)", docs/DESIGN.md §6): a two-level goal-conditioned hierarchy in the style of
//! HIRO (Nachum 2018) and HRAC (Zhang et al. 2020).
//!
//! A high-level policy π_h(g | s, target) acts in the environment's goal space
//! every c steps; its raw action is projected with
//! [`GoalEnv::project_subgoal`] and handed to the goal-conditioned low-level
//! agent (the same SAC every method uses), which runs for up to c steps
//! toward it with [`run_subtask`] and stops early when it reaches it. The high
//! level's input is `obs ⊕ phase target ⊕ (phase target − achieved)`, built
//! by [`agent_input`], and its reward is the sum of the environment's rewards
//! over its c steps plus the phase-completion reward
//! ([`GoalEnv::subgoal_reward`] of layer 0) when the phase target was reached.
//!
//! HIRO corrects its off-policy high-level transitions by re-choosing the
//! sub-goal that maximises the low level's current log-likelihood of the
//! executed actions; [`Agent`] exposes no log-probabilities, so this module
//! uses HAC's hindsight action relabelling (Levy 2019) instead
//! ([`hindsight_subgoal`]): a sub-goal the low level did not reach is
//! replaced by the goal it did achieve. See `docs/baselines/hrl-vds.md`.

use eatc_core::trainer::{
    agent_input, evaluate_with, load_json, load_part, run_subtask, save_json, save_part,
    subtask_budget, Counters, EvalEpisode, EvalReport, Storage, Strategy, SubgoalReward, Subtask,
    TaskReport, TrainerConfig,
};
use eatc_core::{
    ActMode, Agent, EnvSpec, GoalEnv, Persist, PersistError, Perturbable, Restore, Rng, Split,
    TaskRef, TrainError, Transition,
};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How often the high level proposes a sub-goal (c).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SubgoalPeriod {
    /// Every this many environment steps (HIRO: 10).
    Steps(usize),
    /// Every τ_max steps: the environment's sub-task budget
    /// ([`EnvSpec::subtask_budget`]; gridworld 40, pusher 200, arm 50).
    SubtaskBudget,
}

impl SubgoalPeriod {
    /// The period in steps for an environment.
    pub fn steps(self, spec: &EnvSpec) -> usize {
        match self {
            SubgoalPeriod::Steps(c) => c,
            SubgoalPeriod::SubtaskBudget => spec.subtask_budget,
        }
        .max(1)
    }
}

/// Settings of the hierarchical baseline. The trainer-wide settings (budget,
/// episodes per task, low-level updates per step) come from
/// [`TrainerConfig`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HrlConfig {
    /// Sub-goal period c. Default `{ steps = 10 }` (HIRO's c = 10; the paper
    /// does not give one). `"subtask-budget"` uses the environment's τ_max.
    pub subgoal_period: SubgoalPeriod,
    /// HAC-style hindsight action relabelling of the high level's transitions.
    /// Default `true`.
    pub hindsight: bool,
    /// Tree layer whose sub-goal reward ([`GoalEnv::subgoal_reward`], 150 / 2^k)
    /// the low level receives for reaching a sub-goal. Default 3: the bottom
    /// layer of EAT-C's default tree (depth 3), whose sub-tasks are about as
    /// long as c. A sub-goal that is the phase target is rewarded like it too.
    /// This setting alone decides the low level's sub-goal reward
    /// (`trainer.subgoal_reward` does not apply to it).
    pub subgoal_reward_layer: usize,
    /// Gradient updates of the high level per high-level transition collected.
    /// Default 1.0 (HIRO trains the high level once per c low-level steps),
    /// so the high level gets about 1/c of the low level's updates.
    pub high_updates_per_transition: f32,
}

impl Default for HrlConfig {
    fn default() -> Self {
        HrlConfig {
            subgoal_period: SubgoalPeriod::Steps(10),
            hindsight: true,
            subgoal_reward_layer: 3,
            high_updates_per_transition: 1.0,
        }
    }
}

impl HrlConfig {
    /// Check value ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), String> {
        if self.subgoal_period == SubgoalPeriod::Steps(0) {
            return Err("hrl.subgoal_period = { steps = 0 } (at least 1 step)".into());
        }
        if self.subgoal_reward_layer > 62 {
            return Err(format!(
                "hrl.subgoal_reward_layer = {} (at most 62)",
                self.subgoal_reward_layer
            ));
        }
        let u = self.high_updates_per_transition;
        if !(u.is_finite() && u >= 0.0) {
            return Err(format!(
                "hrl.high_updates_per_transition = {u} (finite, >= 0)"
            ));
        }
        Ok(())
    }
}

/// HAC's hindsight action: the sub-goal the high level is credited with
/// having proposed. A reached sub-goal is kept; an unreached one is replaced
/// by the goal the low level actually achieved. Writes into `out`.
pub fn hindsight_subgoal(proposed: &[f32], achieved: &[f32], reached: bool, out: &mut [f32]) {
    assert_eq!(proposed.len(), achieved.len(), "hindsight_subgoal: lengths");
    out.copy_from_slice(if reached { proposed } else { achieved });
}

/// Everything the hierarchy carries across a checkpoint besides its two
/// learners.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HrlState {
    /// The run's RNG (task sampling, exploration, environment stochasticity).
    pub rng: Rng,
    /// Environment steps of training so far.
    pub env_steps: u64,
    /// Training episodes so far.
    pub episodes: u64,
    /// Tasks sampled so far.
    pub tasks: u64,
    /// High-level transitions stored so far.
    pub high_transitions: u64,
    /// Counters since the last [`Strategy::take_counters`].
    pub counters: Counters,
    /// The task of the last training episode.
    pub last_task: Option<TaskRef>,
}

/// What one hierarchical episode did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct EpisodeLog {
    ret: f32,
    steps: usize,
    success: bool,
    collided: bool,
    subtasks: u64,
    subtasks_reached: u64,
    high_transitions: usize,
}

/// The hierarchical RL baseline: a high level `H` proposing sub-goals to a
/// goal-conditioned low level `A` (see the module docs). Fields are public so
/// the caller can inspect the components.
pub struct Hrl<E, H, A> {
    /// The environment (and its task suite).
    pub env: E,
    /// The high-level policy: a continuous agent whose action space is the
    /// environment's goal space.
    pub high: H,
    /// The goal-conditioned low-level agent.
    pub low: A,
    cfg: HrlConfig,
    trainer: TrainerConfig,
    state: HrlState,
    seed: u64,
}

impl<E, H, A> Hrl<E, H, A>
where
    E: Perturbable + Restore,
    H: Agent + Persist,
    A: Agent + Persist,
{
    /// A fresh hierarchy seeded by `seed`. Fails (naming the field) on an
    /// invalid configuration or a goal space without finite bounds.
    pub fn new(
        env: E,
        high: H,
        low: A,
        cfg: HrlConfig,
        trainer: TrainerConfig,
        seed: u64,
    ) -> Result<Self, String> {
        cfg.validate()?;
        trainer.validate()?;
        let spec = env.spec();
        let bounded = spec.goal.bounds().is_some_and(|(lo, hi)| {
            lo.iter()
                .zip(hi)
                .all(|(l, h)| l.is_finite() && h.is_finite())
        });
        if !bounded {
            return Err(format!(
                "hrl: environment `{}` has a goal space without finite bounds; the high level acts in it",
                spec.name
            ));
        }
        Ok(Hrl {
            env,
            high,
            low,
            cfg,
            trainer,
            state: HrlState {
                rng: eatc_core::rng_from_seed(seed ^ 0x4872_6c00_0000_0001),
                env_steps: 0,
                episodes: 0,
                tasks: 0,
                high_transitions: 0,
                counters: Counters::default(),
                last_task: None,
            },
            seed,
        })
    }

    /// The hierarchy's settings.
    pub fn hrl_config(&self) -> &HrlConfig {
        &self.cfg
    }

    /// The run seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The hierarchy's own state.
    pub fn state(&self) -> &HrlState {
        &self.state
    }

    /// Train both levels after an episode of `steps` environment steps and
    /// `high` high-level transitions.
    fn learn(&mut self, steps: usize, high: usize) -> Result<(), TrainError> {
        let low_updates = (steps as f32 * self.trainer.updates_per_step).round() as usize;
        let mut stats = self.low.train(low_updates, &mut self.state.rng)?;
        let high_updates = (high as f32 * self.cfg.high_updates_per_transition).round() as usize;
        let hs = self
            .high
            .train(high_updates, &mut self.state.rng)
            .map_err(|e| TrainError {
                component: format!("hrl high level ({})", e.component),
                ..e
            })?;
        for (k, v) in hs.0 {
            stats.set(&format!("high/{k}"), v);
        }
        if !stats.0.is_empty() {
            self.state.counters.agent_stats = stats;
        }
        Ok(())
    }
}

/// One hierarchical episode from the environment's current (just reset)
/// state. Per phase the high level proposes a sub-goal every c steps and the
/// low level runs toward it; a phase ends when the environment advances it,
/// the episode when the task is solved, the environment ends it (terminal or
/// horizon) or the phase's step budget is spent. With `learn` the levels
/// explore and store transitions (the low level inside [`run_subtask`], the
/// high level here); otherwise both act deterministically and store nothing.
fn episode<E, H, A>(
    env: &mut E,
    high: &mut H,
    low: &mut A,
    rng: &mut Rng,
    cfg: &HrlConfig,
    learn: Option<Storage>,
) -> EpisodeLog
where
    E: GoalEnv + ?Sized,
    H: Agent + ?Sized,
    A: Agent + ?Sized,
{
    let spec = env.spec();
    let (od, gd) = (spec.observation.flat_dim(), spec.goal.flat_dim());
    let (eps, horizon) = (spec.goal_tolerance, spec.horizon);
    let c = cfg.subgoal_period.steps(spec);
    let goal_space = spec.goal.clone();
    let mode = if learn.is_some() {
        ActMode::Explore
    } else {
        ActMode::Deterministic
    };
    // the flat method's per-phase budget; evaluation gives every phase the
    // rest of the horizon (as `flat_episode` and the EAT-C test protocol do:
    // never run ahead of the environment's phase)
    let budget = subtask_budget(env, 0);
    let phases = env.phases();
    let mut obs = vec![0.0; od];
    let mut achieved = vec![0.0; gd];
    let (mut start, mut target) = (vec![0.0; gd], vec![0.0; gd]);
    let mut s = vec![0.0; od + 2 * gd];
    let mut s2 = vec![0.0; od + 2 * gd];
    let mut g = vec![0.0; gd];
    let mut end = vec![0.0; gd];
    let mut label = vec![0.0; gd];
    let mut log = EpisodeLog::default();
    for p in 0..phases {
        if env.phase() > p {
            continue;
        }
        env.phase_endpoints(p, &mut start, &mut target);
        let phase_budget = if learn.is_none() { horizon } else { budget };
        let mut used = 0usize;
        loop {
            env.observe(&mut obs);
            env.achieved_goal(&mut achieved);
            agent_input(&obs, &target, &achieved, &mut s);
            high.act(&s, mode, rng, &mut g);
            if g.iter().any(|v| !v.is_finite()) {
                // a diverged high level must not poison the low level
                g.copy_from_slice(&target);
            }
            env.project_subgoal(&mut g);
            // a sub-goal at the phase target is the phase target: reached when
            // the environment advances the phase (a key step may need an action)
            let aim_target = env.goal_distance(&g, &target) <= eps;
            if aim_target {
                g.copy_from_slice(&target);
            }
            let k = c.min(phase_budget - used);
            let mut last_terminated = false;
            let r = run_subtask(
                env,
                low,
                rng,
                &Subtask {
                    sample: false,
                    goal: &g,
                    target: aim_target,
                    next_goal: None,
                    next_subgoal: None,
                    budget: k,
                    layer: cfg.subgoal_reward_layer,
                    learn,
                    // the environment's shaping stays on the phase target,
                    // the reward the baseline's low level is specified with
                    pursue: false,
                    goal_slots: eatc_core::trainer::GoalSlots::Shared,
                    target_flag: false,
                },
                &mut |t: &Transition<'_>| last_terminated = t.terminated,
            );
            used += r.steps;
            log.steps += r.steps;
            log.ret += r.reward;
            log.collided |= r.collided;
            log.subtasks += 1;
            let advanced = env.phase() > p;
            let reached = if aim_target {
                advanced
            } else {
                r.reached && !advanced
            };
            log.subtasks_reached += reached as u64;
            if let Some(store) = learn {
                // the achieved goal of this phase at the end of the sub-task;
                // once the phase advanced the environment reports the next
                // phase's achieved goal, and this phase's ended at its target
                if advanced {
                    end.copy_from_slice(&target);
                } else {
                    env.achieved_goal(&mut end);
                }
                if cfg.hindsight {
                    hindsight_subgoal(&g, &end, reached, &mut label);
                } else {
                    label.copy_from_slice(&g);
                }
                goal_space.clip(&mut label);
                let reward = store.reward_scale
                    * (r.reward + if advanced { env.subgoal_reward(0) } else { 0.0 });
                env.observe(&mut obs);
                env.achieved_goal(&mut achieved);
                agent_input(&obs, &target, &achieved, &mut s2);
                // the environment truncates only at its horizon; there a low-level
                // terminal that is not the sub-goal's is the environment's own
                let env_terminal =
                    r.env_ended && (log.steps < horizon || (last_terminated && !reached));
                let terminated = advanced || env_terminal;
                let truncated = !terminated && (r.env_ended || used >= phase_budget);
                high.observe(&Transition {
                    obs: &s,
                    action: &label,
                    reward,
                    next_obs: &s2,
                    terminated,
                    truncated,
                    goal: &target,
                });
                log.high_transitions += 1;
            }
            if r.solved {
                log.success = true;
                return log;
            }
            if r.env_ended || (!advanced && used >= phase_budget) {
                return log;
            }
            if advanced {
                break;
            }
        }
    }
    log
}

impl<E, H, A> Strategy for Hrl<E, H, A>
where
    E: Perturbable + Restore,
    H: Agent + Persist,
    A: Agent + Persist,
{
    crate::progress::strategy_progress!(tasks = tasks);

    /// A training task sampled uniformly, then `trainer.episodes_per_task`
    /// episodes on it, each followed by the updates of both levels.
    fn train_task(&mut self) -> Result<TaskReport, TrainError> {
        let suite = self.env.spec().suite;
        let n = suite.len(Split::Train);
        if n == 0 {
            return Err(TrainError::new("hrl", "the suite has no training tasks"));
        }
        let task = suite.task(Split::Train, self.state.rng.random_range(0..n));
        let mut obs = vec![0.0; self.env.spec().observation.flat_dim()];
        let before = self.state.env_steps;
        let mut solved = false;
        for _ in 0..self.trainer.episodes_per_task {
            self.env.reset(task, &mut self.state.rng, &mut obs);
            let log = episode(
                &mut self.env,
                &mut self.high,
                &mut self.low,
                &mut self.state.rng,
                &self.cfg,
                // the low level's sub-goal reward is `subgoal_reward_layer`'s
                Some(Storage {
                    subgoal_reward: SubgoalReward::Halving,
                    ..self.trainer.storage()
                }),
            );
            solved = log.success;
            self.state.env_steps += log.steps as u64;
            self.state.episodes += 1;
            self.state.high_transitions += log.high_transitions as u64;
            let c = &mut self.state.counters;
            c.subtasks += log.subtasks;
            c.subtasks_reached += log.subtasks_reached;
            c.layers += 1;
            c.layers_solved += log.success as u64;
            self.state.last_task = Some(task);
            self.learn(log.steps, log.high_transitions)?;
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

    /// The same hierarchical protocol with deterministic actions, nothing
    /// stored, and the evaluation RNG of [`evaluate_with`].
    fn evaluate(&mut self, tasks: usize) -> Result<EvalReport, TrainError> {
        let suite = self.env.spec().suite;
        let mut obs = vec![0.0; self.env.spec().observation.flat_dim()];
        let (env, high, low, cfg) = (&mut self.env, &mut self.high, &mut self.low, &self.cfg);
        evaluate_with(suite, self.seed, tasks, |task, rng| {
            env.reset(task, rng, &mut obs);
            let log = episode(env, high, low, rng, cfg, None);
            Ok(EvalEpisode {
                success: log.success,
                ret: log.ret,
                collided: log.collided,
                steps: log.steps,
                ..EvalEpisode::default()
            }
            .with_progress_of(&*env))
        })
    }
}

impl<E, H, A> Persist for Hrl<E, H, A>
where
    E: Perturbable + Restore,
    H: Agent + Persist,
    A: Agent + Persist,
{
    /// `hrl.json` (the hierarchy's state), `agent/` (the low level, named like
    /// every method's agent) and `high/` (the high level).
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        save_json(dir, "hrl.json", &self.state)?;
        save_part(dir, "agent", &self.low)?;
        save_part(dir, "high", &self.high)
    }

    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        let state: HrlState = load_json(dir, "hrl.json")?;
        load_part(dir, "agent", &mut self.low)?;
        load_part(dir, "high", &mut self.high)?;
        self.state = state;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eatc_core::testing::PointEnv;
    use eatc_core::Env;
    use eatc_core::Stats;
    use std::cell::RefCell;
    use std::rc::Rc;

    /// Who acted, in order: `'H'` for a high-level proposal, `'L'` for a
    /// low-level step.
    type Log = Rc<RefCell<Vec<char>>>;

    /// A stored transition (owned).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Stored {
        obs: Vec<f32>,
        action: Vec<f32>,
        reward: f32,
        next_obs: Vec<f32>,
        terminated: bool,
        truncated: bool,
    }

    impl Stored {
        fn of(t: &Transition<'_>) -> Self {
            Stored {
                obs: t.obs.to_vec(),
                action: t.action.to_vec(),
                reward: t.reward,
                next_obs: t.next_obs.to_vec(),
                terminated: t.terminated,
                truncated: t.truncated,
            }
        }
    }

    /// The persisted part of a test agent.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    struct Book {
        stored: Vec<Stored>,
        updates: usize,
        train_calls: usize,
    }

    /// Low level: moves greedily toward its sub-goal (like
    /// [`eatc_core::testing::GreedyAgent`]), records what it is given.
    #[derive(Default)]
    struct Low {
        book: Book,
        log: Log,
    }

    impl Agent for Low {
        fn act(&mut self, input: &[f32], _: ActMode, _: &mut Rng, action: &mut [f32]) {
            self.log.borrow_mut().push('L');
            let d = &input[input.len() - action.len()..];
            for (a, d) in action.iter_mut().zip(d) {
                *a = (d / 0.05).clamp(-1.0, 1.0);
            }
        }
        fn observe(&mut self, t: &Transition<'_>) {
            self.book.stored.push(Stored::of(t));
        }
        fn train(&mut self, steps: usize, _: &mut Rng) -> Result<Stats, TrainError> {
            self.book.updates += steps;
            self.book.train_calls += 1;
            Ok(Stats(vec![("critic_loss".into(), 1.0)]))
        }
    }

    /// High level: proposes a point at most `reach` from the achieved goal
    /// toward the phase target, plus `noise` when exploring.
    struct High {
        reach: f32,
        noise: f32,
        book: Book,
        log: Log,
    }

    impl Agent for High {
        fn act(&mut self, input: &[f32], mode: ActMode, rng: &mut Rng, action: &mut [f32]) {
            self.log.borrow_mut().push('H');
            let gd = action.len();
            let n = input.len();
            let (target, diff) = (&input[n - 2 * gd..n - gd], &input[n - gd..]);
            let dist = diff.iter().map(|d| d * d).sum::<f32>().sqrt();
            let f = if dist > self.reach {
                self.reach / dist
            } else {
                1.0
            };
            for k in 0..gd {
                let achieved = target[k] - diff[k];
                let noise = if mode == ActMode::Explore && self.noise > 0.0 {
                    rng.random_range(-self.noise..self.noise)
                } else {
                    0.0
                };
                action[k] = achieved + f * diff[k] + noise;
            }
        }
        fn observe(&mut self, t: &Transition<'_>) {
            self.book.stored.push(Stored::of(t));
        }
        fn train(&mut self, steps: usize, _: &mut Rng) -> Result<Stats, TrainError> {
            self.book.updates += steps;
            self.book.train_calls += 1;
            Ok(Stats(vec![("critic_loss".into(), 2.0)]))
        }
    }

    fn save_book(book: &Book, dir: &Path) -> Result<(), PersistError> {
        save_json(dir, "book.json", book)
    }

    impl Persist for Low {
        fn save(&self, dir: &Path) -> Result<(), PersistError> {
            save_book(&self.book, dir)
        }
        fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
            self.book = load_json(dir, "book.json")?;
            Ok(())
        }
    }

    impl Persist for High {
        fn save(&self, dir: &Path) -> Result<(), PersistError> {
            save_book(&self.book, dir)
        }
        fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
            self.book = load_json(dir, "book.json")?;
            Ok(())
        }
    }

    fn hrl(c: usize, reach: f32, noise: f32, episodes: usize) -> (Hrl<PointEnv, High, Low>, Log) {
        let log: Log = Rc::default();
        let high = High {
            reach,
            noise,
            book: Book::default(),
            log: log.clone(),
        };
        let low = Low {
            book: Book::default(),
            log: log.clone(),
        };
        let cfg = HrlConfig {
            subgoal_period: SubgoalPeriod::Steps(c),
            ..HrlConfig::default()
        };
        let trainer = TrainerConfig {
            episodes_per_task: episodes,
            updates_per_step: 0.5,
            total_env_steps: 100_000,
            ..TrainerConfig::default()
        };
        let h = Hrl::new(PointEnv::new(3), high, low, cfg, trainer, 11).expect("valid config");
        (h, log)
    }

    /// Goal part of a high-level input: (target, achieved).
    fn split_input(input: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let n = input.len();
        let target = input[n - 4..n - 2].to_vec();
        let achieved = target
            .iter()
            .zip(&input[n - 2..])
            .map(|(t, d)| t - d)
            .collect();
        (target, achieved)
    }

    #[test]
    fn hindsight_replaces_unreached_subgoals_and_keeps_reached_ones() {
        let mut out = [0.0; 2];
        hindsight_subgoal(&[0.5, 0.5], &[0.2, 0.3], false, &mut out);
        assert_eq!(out, [0.2, 0.3], "unreached: the achieved goal");
        hindsight_subgoal(&[0.5, 0.5], &[0.49, 0.51], true, &mut out);
        assert_eq!(out, [0.5, 0.5], "reached: the proposal");
    }

    #[test]
    fn config_validation_names_the_field() {
        let bad = HrlConfig {
            subgoal_period: SubgoalPeriod::Steps(0),
            ..HrlConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("subgoal_period"));
        let bad = HrlConfig {
            high_updates_per_transition: f32::NAN,
            ..HrlConfig::default()
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .contains("high_updates_per_transition = NaN"));
        let cfg: HrlConfig =
            serde_json::from_str(r#"{"subgoal_period": "subtask-budget"}"#).expect("parses");
        assert_eq!(cfg.subgoal_period.steps(PointEnv::new(0).spec()), 20);
        assert!(cfg.hindsight, "hindsight on by default");
        assert!(serde_json::from_str::<HrlConfig>(r#"{"period": 3}"#).is_err());
    }

    #[test]
    fn high_level_acts_every_c_steps_and_relabels_unreached_subgoals() {
        // sub-goals 0.3 away, approached by at most 0.05·√2 per step: c = 3
        // steps never get within ε = 0.05 of one, so every high-level step but
        // the last spans exactly c steps
        let (mut h, log) = hrl(3, 0.3, 0.0, 1);
        let (mut highs, mut lows, mut steps, mut solved) = (0, 0, 0, 0);
        let mut ends = Vec::new();
        for _ in 0..4 {
            log.borrow_mut().clear();
            let report = h.train_task().expect("trains");
            let events = log.borrow().clone();
            let hs = events.iter().filter(|&&e| e == 'H').count();
            let ls = events.iter().filter(|&&e| e == 'L').count();
            assert_eq!(ls as u64, report.env_steps, "steps counted");
            // H, then up to c low steps, repeated; only the last block may be shorter
            assert_eq!(events[0], 'H');
            let blocks: Vec<usize> = events
                .split(|&e| e == 'H')
                .skip(1)
                .map(|b| b.len())
                .collect();
            assert_eq!(blocks.len(), hs);
            for (i, &b) in blocks.iter().enumerate() {
                if i + 1 < blocks.len() {
                    assert_eq!(b, 3, "block {i} of {blocks:?}");
                } else {
                    assert!((1..=3).contains(&b), "last block {b}");
                }
            }
            highs += hs;
            lows += ls;
            steps += report.env_steps;
            solved += report.solved as u64;
            ends.push(highs);
        }
        assert!(highs >= 8, "several sub-goals: {highs}");
        assert_eq!(h.env_steps(), steps);
        let stored = &h.high.book.stored;
        assert_eq!(
            stored.len(),
            highs,
            "one high-level transition per sub-goal"
        );
        assert_eq!(h.state().high_transitions, highs as u64);
        assert_eq!(
            h.low.book.stored.len(),
            lows,
            "the low level stores every step"
        );
        for (i, t) in stored.iter().enumerate() {
            let (target, achieved_next) = split_input(&t.next_obs);
            let (target0, _) = split_input(&t.obs);
            assert_eq!(target, target0, "the high level sees its phase target");
            if !t.terminated {
                // unreached sub-goal relabelled with the achieved goal
                assert_eq!(t.action, achieved_next, "transition {i}");
            }
            // consecutive high-level transitions of an episode chain
            if !ends.contains(&(i + 1)) {
                assert_eq!(t.next_obs, stored[i + 1].obs);
                assert!(!t.terminated && !t.truncated);
            }
        }
        let mut completed = 0;
        // stored rewards are scaled (trainer.reward_scale): 150 becomes 150 × scale
        let full = 150.0 * h.trainer.reward_scale - 1e-6;
        for &e in &ends {
            let last = &stored[e - 1];
            assert!(
                last.terminated || last.truncated,
                "the episode's end is flagged"
            );
            completed += (last.terminated && last.reward >= full) as u64;
        }
        assert_eq!(
            completed, solved,
            "phase completion reward on solved episodes"
        );
        // updates: low = steps × 0.5 per episode, high = transitions × 1
        assert!(h.low.book.updates.abs_diff(steps as usize / 2) <= 4);
        assert_eq!(h.high.book.updates, highs);
        assert_eq!(h.low.book.train_calls, 4);
        let c = h.take_counters();
        assert_eq!(c.tasks_seen, h.state.tasks);
        assert!(c.tasks_seen > 0);
        assert_eq!(c.subtasks, highs as u64);
        assert_eq!(c.layers, 4);
        assert_eq!(c.layers_solved, solved);
        assert_eq!(c.agent_stats.get("high/critic_loss"), Some(2.0));
        assert_eq!(c.agent_stats.get("critic_loss"), Some(1.0));
    }

    #[test]
    fn reached_subgoals_are_kept_and_the_phase_target_completes_the_task() {
        // sub-goals 0.1 away with c = 10: the low level reaches each one early
        let (mut h, log) = hrl(10, 0.1, 0.0, 2);
        let mut solved = false;
        for _ in 0..4 {
            solved |= h.train_task().expect("trains").solved;
        }
        assert!(solved, "the greedy hierarchy solves some point task");
        let c = h.take_counters();
        assert!(c.subtasks_reached > 0);
        assert!(c.subtasks_reached <= c.subtasks);
        assert_eq!(c.layers, 8, "2 episodes per task");
        let events = log.borrow();
        assert!(
            events.split(|&e| e == 'H').skip(1).any(|b| b.len() < 10),
            "some sub-task stopped early"
        );
        let stored = &h.high.book.stored;
        let mut kept = 0;
        for t in stored {
            let (target, achieved) = split_input(&t.next_obs);
            let d = eatc_core::euclidean(&t.action, &achieved);
            if t.terminated && t.reward >= 150.0 {
                // phase completion: credited with the phase target
                assert_eq!(t.action, target);
            } else if d > 1e-6 {
                kept += 1;
                assert!(d <= 0.05 + 1e-6, "kept only when reached: {d}");
            }
        }
        assert!(kept > 0, "some reached sub-goal kept");
    }

    #[test]
    fn evaluation_is_deterministic_and_does_not_change_training() {
        let (mut a, _) = hrl(5, 0.3, 0.05, 1);
        let (mut b, _) = hrl(5, 0.3, 0.05, 1);
        let r1 = a.evaluate(2).expect("evaluates");
        assert_eq!(r1.heldout_env.tasks, 2);
        assert!(r1.heldout_env.mean_steps > 0.0);
        assert!(a.high.book.stored.is_empty() && a.low.book.stored.is_empty());
        assert_eq!(a.env_steps(), 0, "evaluation steps are not training steps");
        for _ in 0..2 {
            a.train_task().expect("trains");
            b.train_task().expect("trains");
            a.evaluate(2).expect("evaluates");
        }
        assert_eq!(a.env_steps(), b.env_steps());
        assert_eq!(a.high.book, b.high.book);
        let r2 = a.evaluate(2).expect("evaluates");
        let r3 = a.evaluate(2).expect("evaluates");
        assert_eq!(r2, r3);
        // the greedy hierarchy reaches open point goals within the horizon
        assert!(r3.heldout_env.success_rate + r3.heldout_task.success_rate > 0.0);
    }

    #[test]
    fn save_load_round_trip_continues_identically() {
        let dir = std::env::temp_dir().join(format!("eatc-hrl-roundtrip-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp dir");
        let (mut a, _) = hrl(4, 0.3, 0.05, 1);
        a.train_task().expect("trains");
        a.save(&dir).expect("saves");
        let (mut b, _) = hrl(4, 0.3, 0.05, 1);
        for _ in 0..2 {
            b.train_task().expect("trains");
        }
        assert_ne!(b.env_steps(), a.env_steps(), "b starts elsewhere");
        b.load(&dir).expect("loads");
        assert_eq!(b.env_steps(), a.env_steps());
        assert_eq!(b.episodes(), a.episodes());
        assert_eq!(b.high.book, a.high.book);
        assert_eq!(b.low.book, a.low.book);
        let ra = a.train_task().expect("trains");
        let rb = b.train_task().expect("trains");
        assert_eq!(ra, rb);
        assert_eq!(a.high.book, b.high.book);
        assert_eq!(a.take_counters(), b.take_counters());
        std::fs::write(dir.join("hrl.json"), "{").expect("write");
        let err = b.load(&dir).expect_err("corrupt");
        assert!(err.to_string().contains("hrl.json"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
