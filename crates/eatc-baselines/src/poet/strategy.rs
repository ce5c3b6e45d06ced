//! The POET strategy: a population of environment–agent pairs (θ, SAC agent)
//! trained side by side, reproducing by mutation of θ under a minimal
//! criterion and novelty, and transferring agents between pairs.

use super::ops::{episode_score, minimal_criterion, mutate, novelty, Verdict};
use super::snapshot::Snapshot;
use super::PoetConfig;
use eatc_core::trainer::{
    evaluate_with, flat_episode, load_json, load_part, save_json, save_part, Counters, EvalEpisode,
    EvalReport, Strategy, TaskReport, TrainerConfig,
};
use eatc_core::{
    Agent, EnvParams, Persist, PersistError, Perturbable, Perturbation, Restore, Rng, Split,
    TaskRef, TrainError,
};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The agent factory: a fresh, untrained agent (its RNG drawn from the given one).
pub type MakeAgent<A> = Box<dyn FnMut(&mut Rng) -> Result<A, String>>;

/// Name of the strategy's own state file in a checkpoint.
const STATE_FILE: &str = "poet.json";

/// One environment–agent pair without its agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairMeta {
    /// Unique id (in order of creation).
    pub id: u64,
    /// The environment parameters θ (as applied: clipped, rounded by the environment).
    pub theta: Vec<f32>,
    /// The agent's latest deterministic score on its own θ (`[0, 150]`),
    /// from a reproduction or transfer round or, for a child, its
    /// minimal-criterion evaluation; `None` until the first.
    pub score: Option<f32>,
    /// Mean score of the pair's training (exploring) episodes in its latest iteration.
    pub train_score: Option<f32>,
    /// POET iteration at which the pair was created.
    pub created: u64,
}

impl PairMeta {
    /// The "recent score" used to pick the agent that is tested: the
    /// deterministic score when there is one, else the training score.
    pub fn recent_score(&self) -> f32 {
        self.score.or(self.train_score).unwrap_or(f32::NEG_INFINITY)
    }
}

/// Everything besides the agents that a checkpoint must carry.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PoetState {
    /// The strategy's RNG (tasks, mutations, exploration, agent creation).
    pub rng: Rng,
    /// POET iterations so far.
    pub iteration: u64,
    /// Environment steps so far (training episodes and, with
    /// `count_score_steps`, scoring episodes).
    pub env_steps: u64,
    /// Training episodes so far.
    pub episodes: u64,
    /// Id of the next pair.
    pub next_id: u64,
    /// Every θ ever admitted to the population (the novelty archive).
    pub archive: Vec<Vec<f32>>,
    /// The population, oldest first (agent `i` is saved in `agent-{i}/`).
    pub pairs: Vec<PairMeta>,
    /// Counters since the last [`Strategy::take_counters`].
    pub counters: Counters,
    /// Totals since the start: children admitted, pairs retired, agents
    /// transferred, children rejected as too easy / too hard / infeasible.
    pub totals: PoetTotals,
    /// The last training task.
    pub last_task: Option<TaskRef>,
}

/// Running totals of POET's population events.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoetTotals {
    /// Children admitted.
    pub admitted: u64,
    /// Pairs retired (oldest first beyond the capacity).
    pub retired: u64,
    /// Agents replaced by a better one in a transfer round.
    pub transfers: u64,
    /// Children rejected by the minimal criterion as too easy.
    pub too_easy: u64,
    /// Children rejected by the minimal criterion as too hard.
    pub too_hard: u64,
    /// Children whose θ no tried training task accepted.
    pub infeasible: u64,
}

/// What happened to one child of a reproduction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChildOutcome {
    /// θ was rejected by `set_params` on every tried training task.
    Infeasible,
    /// θ equals that of a pair in the population.
    Duplicate,
    /// The parent's agent scored below `mc_low`.
    TooHard,
    /// The parent's agent scored above `mc_high`.
    TooEasy,
    /// Passed the minimal criterion but was not among the most novel.
    NotAdmitted,
    /// Admitted with a copy of its parent's agent.
    Admitted,
}

/// One child of a reproduction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChildRecord {
    /// Id of the parent pair.
    pub parent: u64,
    /// The child's θ (as applied, when feasible).
    pub theta: Vec<f32>,
    /// Score of the parent's agent on the child.
    pub score: Option<f32>,
    /// Novelty against the archive (for children that passed the criterion).
    pub novelty: Option<f32>,
    /// What became of it.
    pub outcome: ChildOutcome,
}

/// What one reproduction did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReproductionReport {
    /// Ids of the pairs that were eligible parents.
    pub parents: Vec<u64>,
    /// Every child tried.
    pub children: Vec<ChildRecord>,
    /// Ids of the pairs retired to make room.
    pub retired: Vec<u64>,
}

/// What one transfer round did.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransferReport {
    /// `scores[i][j]`: score of agent `j` on θ of pair `i` (population order).
    pub scores: Vec<Vec<Option<f32>>>,
    /// `(target, source)` population indices of the replaced agents.
    pub replaced: Vec<(usize, usize)>,
}

/// POET (Wang et al. 2019) adapted to SAC (paper App. A.4–A.5): see the
/// module docs and docs/baselines/poet.md.
pub struct Poet<E, A> {
    env: E,
    make_agent: MakeAgent<A>,
    pub(super) agents: Vec<A>,
    cfg: PoetConfig,
    trainer: TrainerConfig,
    seed: u64,
    low: Vec<f32>,
    high: Vec<f32>,
    pub(super) state: PoetState,
}

fn train_error(message: String) -> TrainError {
    TrainError::new("poet", message)
}

fn finite_box(space: &eatc_core::Space, what: &str) -> Result<(Vec<f32>, Vec<f32>), String> {
    let (low, high) = space
        .bounds()
        .ok_or_else(|| format!("poet: the {what} is discrete; POET mutates a box of θ"))?;
    if let Some(i) = (0..low.len()).find(|&i| !(low[i].is_finite() && high[i].is_finite())) {
        return Err(format!(
            "poet: the {what} has an unbounded dimension {i} ([{}, {}]); mutation steps need finite ranges",
            low[i], high[i]
        ));
    }
    Ok((low.to_vec(), high.to_vec()))
}

/// Reset `env` into a random training task and apply θ; up to `tries` tasks
/// are tried. Returns the task and whether θ was applied (else the last task
/// keeps its own layout).
fn reset_with_theta<E: EnvParams + ?Sized>(
    env: &mut E,
    theta: &[f32],
    tries: usize,
    rng: &mut Rng,
    obs: &mut [f32],
) -> (TaskRef, bool) {
    let suite = env.spec().suite;
    let n = suite.len(Split::Train);
    let mut task = suite.task(Split::Train, 0);
    for _ in 0..tries.max(1) {
        task = suite.task(Split::Train, rng.random_range(0..n));
        env.reset(task, rng, obs);
        if env.set_params(theta) == Perturbation::Accepted {
            return (task, true);
        }
    }
    (task, false)
}

/// Score `agent` on θ: the mean [`episode_score`] of `episodes` deterministic
/// flat episodes on random training tasks that accept θ. Returns the score
/// (`None` when no tried task accepted θ) and the environment steps taken.
fn score_agent<E: EnvParams + eatc_core::GoalEnv, A: Agent>(
    env: &mut E,
    agent: &mut A,
    theta: &[f32],
    cfg: &PoetConfig,
    rng: &mut Rng,
) -> (Option<f32>, u64) {
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let (mut sum, mut n, mut steps) = (0.0f32, 0usize, 0u64);
    for _ in 0..cfg.score_episodes {
        let (_, applied) = reset_with_theta(env, theta, cfg.task_tries, rng, &mut obs);
        if !applied {
            continue;
        }
        let ep = flat_episode(env, agent, rng, None, &mut |_| {});
        steps += ep.steps as u64;
        sum += episode_score(env, &ep);
        n += 1;
    }
    ((n > 0).then(|| sum / n as f32), steps)
}

impl<E, A> Poet<E, A>
where
    E: Perturbable + Restore + EnvParams,
    A: Agent + Persist,
{
    /// A population of one pair: θ of a random training task and a fresh agent.
    /// Errors name a bad setting of `cfg` or `trainer`, a θ space POET cannot
    /// mutate, or a failing agent factory.
    pub fn new(
        mut env: E,
        mut make_agent: MakeAgent<A>,
        cfg: PoetConfig,
        trainer: TrainerConfig,
        seed: u64,
    ) -> Result<Self, String> {
        cfg.validate()?;
        trainer.validate()?;
        let (low, high) = finite_box(env.param_space(), "parameter space θ")?;
        let suite = env.spec().suite;
        let n = suite.len(Split::Train);
        if n == 0 {
            return Err("poet: the suite has no training tasks".into());
        }
        let mut rng = eatc_core::rng_from_seed(seed ^ 0x9e7_0000_0000_0001);
        let task = suite.task(Split::Train, rng.random_range(0..n));
        let mut obs = vec![0.0; env.spec().observation.flat_dim()];
        env.reset(task, &mut rng, &mut obs);
        let mut theta = vec![0.0; low.len()];
        env.params(&mut theta);
        let agent = make_agent(&mut rng).map_err(|e| format!("poet: making an agent: {e}"))?;
        let state = PoetState {
            rng,
            iteration: 0,
            env_steps: 0,
            episodes: 0,
            next_id: 1,
            archive: vec![theta.clone()],
            pairs: vec![PairMeta {
                id: 0,
                theta,
                score: None,
                train_score: None,
                created: 0,
            }],
            counters: Counters::default(),
            totals: PoetTotals::default(),
            last_task: None,
        };
        Ok(Poet {
            env,
            make_agent,
            agents: vec![agent],
            cfg,
            trainer,
            seed,
            low,
            high,
            state,
        })
    }

    /// POET's settings.
    pub fn poet_config(&self) -> &PoetConfig {
        &self.cfg
    }

    /// The population (oldest first).
    pub fn pairs(&self) -> &[PairMeta] {
        &self.state.pairs
    }

    /// The agent of pair `i` (population order).
    pub fn agent(&self, i: usize) -> &A {
        &self.agents[i]
    }

    /// Every θ ever admitted.
    pub fn archive(&self) -> &[Vec<f32>] {
        &self.state.archive
    }

    /// The whole non-agent state.
    pub fn state(&self) -> &PoetState {
        &self.state
    }

    /// The environment.
    pub fn env(&self) -> &E {
        &self.env
    }

    /// Index of the pair whose agent is tested: the best
    /// [`PairMeta::recent_score`], ties to the oldest pair.
    pub fn best_pair(&self) -> usize {
        let mut best = 0;
        for (i, p) in self.state.pairs.iter().enumerate() {
            if p.recent_score() > self.state.pairs[best].recent_score() {
                best = i;
            }
        }
        best
    }

    /// Add a pair (θ as given, clipped into the parameter bounds) to the
    /// population and the archive, retiring the oldest pairs beyond the
    /// capacity; returns its id. For starting POET from several environments.
    pub fn add_pair(&mut self, theta: &[f32], agent: A) -> Result<u64, String> {
        if theta.len() != self.low.len() {
            return Err(format!(
                "poet: θ has {} values, the environment's parameter space {}",
                theta.len(),
                self.low.len()
            ));
        }
        let theta: Vec<f32> = theta
            .iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(v, (l, h))| v.clamp(*l, *h))
            .collect();
        let id = self.state.next_id;
        self.state.next_id += 1;
        self.state.archive.push(theta.clone());
        self.state.pairs.push(PairMeta {
            id,
            theta,
            score: None,
            train_score: None,
            created: self.state.iteration,
        });
        self.agents.push(agent);
        self.retire_oldest();
        Ok(id)
    }

    /// Retire the oldest pairs beyond the capacity (the population is kept
    /// in order of creation); returns their ids.
    fn retire_oldest(&mut self) -> Vec<u64> {
        let mut retired = Vec::new();
        while self.state.pairs.len() > self.cfg.capacity() {
            let old = self.state.pairs.remove(0);
            self.agents.remove(0);
            retired.push(old.id);
            self.state.totals.retired += 1;
        }
        retired
    }

    fn budget_spent(&self) -> bool {
        self.state.env_steps >= self.trainer.total_env_steps
    }

    /// Score agent `agent` on θ (see [`score_agent`]), counting the steps.
    fn score(&mut self, agent: usize, theta: &[f32]) -> Option<f32> {
        let (s, steps) = score_agent(
            &mut self.env,
            &mut self.agents[agent],
            theta,
            &self.cfg,
            &mut self.state.rng,
        );
        if self.cfg.count_score_steps {
            self.state.env_steps += steps;
        }
        s
    }

    /// A copy of agent `src` through [`Persist`] (replay buffer included),
    /// loaded into a fresh agent from the factory.
    fn copy_agent(&mut self, src: &Snapshot) -> Result<A, TrainError> {
        let mut fresh = (self.make_agent)(&mut self.state.rng)
            .map_err(|e| train_error(format!("making an agent: {e}")))?;
        src.restore_into(&mut fresh)
            .map_err(|e| train_error(format!("copying an agent: {e}")))?;
        Ok(fresh)
    }

    fn snapshot(&self, agent: usize) -> Result<Snapshot, TrainError> {
        Snapshot::take(&self.agents[agent])
            .map_err(|e| train_error(format!("saving agent {agent} for a copy: {e}")))
    }

    /// One training episode of pair `i` on a random training task with its θ;
    /// the agent then trains on the steps collected. Returns the task, the
    /// episode and its score.
    fn train_episode(&mut self, i: usize) -> Result<(TaskRef, EvalEpisode, f32), TrainError> {
        let mut obs = vec![0.0; self.env.spec().observation.flat_dim()];
        let theta = self.state.pairs[i].theta.clone();
        let (task, _) = reset_with_theta(
            &mut self.env,
            &theta,
            self.cfg.task_tries,
            &mut self.state.rng,
            &mut obs,
        );
        let ep = flat_episode(
            &mut self.env,
            &mut self.agents[i],
            &mut self.state.rng,
            Some(self.trainer.storage()),
            &mut |_| {},
        );
        let score = episode_score(&self.env, &ep);
        self.state.env_steps += ep.steps as u64;
        self.state.episodes += 1;
        let c = &mut self.state.counters;
        c.subtasks += 1;
        c.layers += 1;
        if ep.success {
            c.subtasks_reached += 1;
            c.layers_solved += 1;
        }
        let updates = (ep.steps as f32 * self.trainer.updates_per_step).round() as usize;
        let stats = self.agents[i].train(updates, &mut self.state.rng)?;
        if !stats.0.is_empty() {
            self.state.counters.agent_stats = stats;
        }
        self.state.last_task = Some(task);
        Ok((task, ep, score))
    }

    /// Reproduction (POET's `adjust_envs_niches`): score every pair on its own
    /// θ; pairs scoring at least the reproduction threshold are eligible
    /// parents; `max_children` children, each a [`mutate`] of a random eligible
    /// parent, are checked for feasibility (counted in the proposal counters),
    /// de-duplicated, scored with their parent's agent and filtered by the
    /// minimal criterion; the `max_admitted` most novel join the population
    /// with a copy of their parent's agent, and the oldest pairs are retired
    /// beyond the capacity.
    pub fn reproduce(&mut self) -> Result<ReproductionReport, TrainError> {
        let mut report = ReproductionReport::default();
        for i in 0..self.state.pairs.len() {
            let theta = self.state.pairs[i].theta.clone();
            let s = self.score(i, &theta);
            self.state.pairs[i].score = s;
        }
        let eligible: Vec<usize> = (0..self.state.pairs.len())
            .filter(|&i| {
                self.state.pairs[i]
                    .score
                    .is_some_and(|s| s >= self.cfg.reproduction_threshold)
            })
            .collect();
        report.parents = eligible.iter().map(|&i| self.state.pairs[i].id).collect();
        if eligible.is_empty() {
            return Ok(report);
        }
        let mut obs = vec![0.0; self.env.spec().observation.flat_dim()];
        let mut passed: Vec<(usize, usize)> = Vec::new(); // (record index, parent index)
        for _ in 0..self.cfg.max_children {
            let p = eligible[self.state.rng.random_range(0..eligible.len())];
            let parent_id = self.state.pairs[p].id;
            let mut child = mutate(
                &self.state.pairs[p].theta,
                &self.low,
                &self.high,
                self.cfg.mutation_step,
                &mut self.state.rng,
            );
            self.state.counters.proposals += 1;
            let (_, applied) = reset_with_theta(
                &mut self.env,
                &child,
                self.cfg.task_tries,
                &mut self.state.rng,
                &mut obs,
            );
            let mut record = ChildRecord {
                parent: parent_id,
                theta: child.clone(),
                score: None,
                novelty: None,
                outcome: ChildOutcome::Infeasible,
            };
            if !applied {
                self.state.counters.infeasible += 1;
                self.state.totals.infeasible += 1;
                report.children.push(record);
                continue;
            }
            self.env.params(&mut child);
            record.theta.clone_from(&child);
            let duplicate = self.state.pairs.iter().any(|q| q.theta == child)
                || passed
                    .iter()
                    .any(|&(r, _)| report.children[r].theta == child);
            if duplicate {
                record.outcome = ChildOutcome::Duplicate;
                report.children.push(record);
                continue;
            }
            record.score = self.score(p, &child);
            let score = record.score.unwrap_or(f32::NAN);
            record.outcome = match minimal_criterion(score, self.cfg.mc_low, self.cfg.mc_high) {
                Verdict::TooHard => {
                    self.state.totals.too_hard += 1;
                    ChildOutcome::TooHard
                }
                Verdict::TooEasy => {
                    self.state.totals.too_easy += 1;
                    ChildOutcome::TooEasy
                }
                Verdict::Pass => {
                    record.novelty = Some(novelty(
                        &child,
                        &self.state.archive,
                        self.cfg.novelty_k,
                        &self.low,
                        &self.high,
                    ));
                    passed.push((report.children.len(), p));
                    ChildOutcome::NotAdmitted
                }
            };
            report.children.push(record);
        }
        // most novel first; ties to the earlier child
        passed.sort_by(|a, b| {
            let (na, nb) = (
                report.children[a.0].novelty.unwrap_or(0.0),
                report.children[b.0].novelty.unwrap_or(0.0),
            );
            nb.total_cmp(&na).then(a.0.cmp(&b.0))
        });
        passed.truncate(self.cfg.max_admitted);
        // snapshot the parents before any retirement changes the indices
        let mut snaps: Vec<(usize, Snapshot)> = Vec::new();
        for &(r, p) in &passed {
            let snap = self.snapshot(p)?;
            snaps.push((r, snap));
        }
        for (r, snap) in snaps {
            let agent = self.copy_agent(&snap)?;
            let rec = &mut report.children[r];
            rec.outcome = ChildOutcome::Admitted;
            self.state.pairs.push(PairMeta {
                id: self.state.next_id,
                theta: rec.theta.clone(),
                score: rec.score,
                train_score: None,
                created: self.state.iteration,
            });
            self.state.next_id += 1;
            self.state.archive.push(rec.theta.clone());
            self.agents.push(agent);
            self.state.totals.admitted += 1;
        }
        report.retired = self.retire_oldest();
        Ok(report)
    }

    /// Transfer (POET's `transfer`): every agent is scored on every pair's θ;
    /// a pair's agent is replaced by a copy of the best other agent when that
    /// one scores strictly higher than the incumbent. All scores are taken
    /// before any replacement.
    pub fn transfer(&mut self) -> Result<TransferReport, TrainError> {
        let n = self.state.pairs.len();
        let mut report = TransferReport {
            scores: vec![vec![None; n]; n],
            replaced: Vec::new(),
        };
        if n < 2 {
            return Ok(report);
        }
        for i in 0..n {
            let theta = self.state.pairs[i].theta.clone();
            for j in 0..n {
                report.scores[i][j] = self.score(j, &theta);
            }
        }
        let val = |s: Option<f32>| s.unwrap_or(f32::NEG_INFINITY);
        for i in 0..n {
            let incumbent = val(report.scores[i][i]);
            let mut best: Option<usize> = None;
            for j in (0..n).filter(|&j| j != i) {
                if best.is_none_or(|b| val(report.scores[i][j]) > val(report.scores[i][b])) {
                    best = Some(j);
                }
            }
            match best {
                Some(j) if val(report.scores[i][j]) > incumbent => report.replaced.push((i, j)),
                _ => {}
            }
            self.state.pairs[i].score = report.scores[i][i];
        }
        let mut snaps = Vec::new();
        for &(i, j) in &report.replaced {
            snaps.push((i, j, self.snapshot(j)?));
        }
        for (i, j, snap) in snaps {
            self.agents[i] = self.copy_agent(&snap)?;
            self.state.pairs[i].score = report.scores[i][j];
            self.state.totals.transfers += 1;
        }
        Ok(report)
    }

    fn publish_stats(&mut self) {
        let t = self.state.totals.clone();
        let best = self.state.pairs[self.best_pair()].recent_score();
        let s = &mut self.state.counters.agent_stats;
        s.set("poet/iteration", self.state.iteration as f64);
        s.set("poet/population", self.state.pairs.len() as f64);
        s.set("poet/archive", self.state.archive.len() as f64);
        s.set("poet/admitted", t.admitted as f64);
        s.set("poet/retired", t.retired as f64);
        s.set("poet/transfers", t.transfers as f64);
        s.set("poet/mc_too_easy", t.too_easy as f64);
        s.set("poet/mc_too_hard", t.too_hard as f64);
        s.set("poet/best_score", best as f64);
    }
}

impl<E, A> Strategy for Poet<E, A>
where
    E: Perturbable + Restore + EnvParams,
    A: Agent + Persist,
{
    // every training episode samples a task
    crate::progress::strategy_progress!(tasks = episodes);

    /// One POET iteration: reproduce (every `n_mutation` iterations), train
    /// every pair for `episodes_per_iteration` episodes, transfer (every
    /// `n_transfer` iterations). Stops early when the budget is spent.
    fn train_task(&mut self) -> Result<TaskReport, TrainError> {
        let before = self.state.env_steps;
        self.state.iteration += 1;
        let it = self.state.iteration;
        if it % self.cfg.n_mutation == 0 {
            let r = self.reproduce()?;
            tracing::debug!(
                iteration = it,
                children = r.children.len(),
                retired = r.retired.len(),
                "poet reproduction"
            );
        }
        let mut last: Option<(TaskRef, bool)> = None;
        'pairs: for i in 0..self.state.pairs.len() {
            let (mut sum, mut n) = (0.0f32, 0usize);
            for _ in 0..self.cfg.episodes_per_iteration {
                if self.budget_spent() {
                    if n > 0 {
                        self.state.pairs[i].train_score = Some(sum / n as f32);
                    }
                    break 'pairs;
                }
                let (task, ep, score) = self.train_episode(i)?;
                sum += score;
                n += 1;
                last = Some((task, ep.success));
            }
            if n > 0 {
                self.state.pairs[i].train_score = Some(sum / n as f32);
            }
        }
        if it % self.cfg.n_transfer == 0 && !self.budget_spent() {
            let r = self.transfer()?;
            tracing::debug!(iteration = it, replaced = r.replaced.len(), "poet transfer");
        }
        self.publish_stats();
        let (task, solved) = last.unwrap_or((self.env.spec().suite.task(Split::Train, 0), false));
        Ok(TaskReport {
            task,
            env_steps: self.state.env_steps - before,
            solved,
        })
    }

    /// The test protocol with the agent of [`Poet::best_pair`]: reset into
    /// the held-out task (no θ), one deterministic flat episode. Uses the
    /// evaluation RNGs only.
    fn evaluate(&mut self, tasks: usize) -> Result<EvalReport, TrainError> {
        let best = self.best_pair();
        let suite = self.env.spec().suite;
        let od = self.env.spec().observation.flat_dim();
        let (env, agent) = (&mut self.env, &mut self.agents[best]);
        evaluate_with(suite, self.seed, tasks, |task, rng| {
            let mut obs = vec![0.0; od];
            env.reset(task, rng, &mut obs);
            Ok(flat_episode(env, agent, rng, None, &mut |_| {}))
        })
    }
}

impl<E, A> Persist for Poet<E, A>
where
    E: Perturbable + Restore + EnvParams,
    A: Agent + Persist,
{
    /// `poet.json` (θs, scores, archive, RNG, counters) and each agent in
    /// `agent-{i}/`, population order.
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        save_json(dir, STATE_FILE, &self.state)?;
        for (i, a) in self.agents.iter().enumerate() {
            save_part(dir, &format!("agent-{i}"), a)?;
        }
        Ok(())
    }

    /// Loads a population of any size: agents are made by the factory and
    /// loaded from their folders.
    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        let state: PoetState = load_json(dir, STATE_FILE)?;
        let path = dir.join(STATE_FILE).display().to_string();
        let format = |message: String| PersistError::Format {
            path: path.clone(),
            message,
        };
        if state.pairs.is_empty() {
            return Err(format("empty population".into()));
        }
        let dim = self.low.len();
        if let Some(p) = state.pairs.iter().find(|p| p.theta.len() != dim) {
            return Err(format(format!(
                "pair {} has a θ of {} values, the environment {dim}",
                p.id,
                p.theta.len()
            )));
        }
        let mut scratch = eatc_core::rng_from_seed(self.seed ^ 0x10ad);
        let mut agents = Vec::with_capacity(state.pairs.len());
        for i in 0..state.pairs.len() {
            let mut a = (self.make_agent)(&mut scratch)
                .map_err(|e| format(format!("making agent {i}: {e}")))?;
            load_part(dir, &format!("agent-{i}"), &mut a)?;
            agents.push(a);
        }
        self.agents = agents;
        self.state = state;
        Ok(())
    }
}
