//! POET's environment mutation as an environment generator, for the
//! `eatc-eg-poet` ablation (paper Table 10): EAT-C's trainer keeps its
//! planner and bottom-up curriculum, but the perturbation before each
//! sub-task comes from POET-style random mutation instead of a learned
//! adversary.
//!
//! **Adaptation.** The generator's action `b` is a local change of the
//! environment near the sub-task (Eq. 5), so what POET evolves here is a
//! population of *mutations* `b`, not of whole environments. An archive holds
//! the mutations that met the minimal criterion (it starts with the neutral
//! mutation: `b = 0` clipped into the space, or index 0 of a discrete space —
//! the gridworld's "every obstacle stays"). Reproduction picks parents among
//! the archived mutations whose score is at least the reproduction threshold
//! (all of them when none is), makes `max_children` children by a
//! [`super::mutate`] step (a discrete space: a different random index), and
//! queues them most novel first (novelty against the archive, k nearest).
//! Each queued child is proposed for `mutation_trials` consecutive sub-tasks;
//! its score is `150 ×` the fraction of those sub-tasks the agent reached
//! (`r_e = −1`). A child scoring within `[mc_low, mc_high]` joins the archive
//! (capacity `max_envs`, oldest dropped first); the others are discarded.
//! Nothing is learned: [`EnvGenerator::train`] only reports the archive.

use super::ops::{minimal_criterion, mutate, novelty, Verdict};
use super::PoetConfig;
use eatc_core::trainer::{load_json, save_json};
use eatc_core::{ActMode, EnvGenerator, Persist, PersistError, Rng, Space, Stats, TrainError};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;

const STATE_FILE: &str = "poet_mutation.json";

/// A mutation that met the minimal criterion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArchivedMutation {
    /// The generator action.
    pub b: Vec<f32>,
    /// `150 ×` the sub-task success rate it was admitted with.
    pub score: f32,
}

/// The child mutation being tried.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Trial {
    b: Vec<f32>,
    proposed: usize,
    rewarded: usize,
    reached: usize,
}

/// The serialisable state of [`PoetMutation`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MutationState {
    /// Mutations that met the minimal criterion, oldest first.
    pub archive: Vec<ArchivedMutation>,
    queue: VecDeque<Vec<f32>>,
    current: Option<Trial>,
    awaiting_reward: bool,
    /// Children admitted to the archive.
    pub admitted: u64,
    /// Children rejected as too easy.
    pub too_easy: u64,
    /// Children rejected as too hard.
    pub too_hard: u64,
}

/// POET's mutation as an [`EnvGenerator`] (see the module docs).
#[derive(Debug, Clone)]
pub struct PoetMutation {
    cfg: PoetConfig,
    space: Space,
    low: Vec<f32>,
    high: Vec<f32>,
    state: MutationState,
}

impl PoetMutation {
    /// A generator over `perturbation_space` whose archive holds the neutral
    /// mutation; `rng` draws the first children.
    pub fn new(cfg: PoetConfig, perturbation_space: &Space, rng: &mut Rng) -> Self {
        let (low, high) = match perturbation_space.bounds() {
            Some((l, h)) => (
                l.iter()
                    .map(|v| if v.is_finite() { *v } else { -1.0 })
                    .collect(),
                h.iter()
                    .map(|v| if v.is_finite() { *v } else { 1.0 })
                    .collect(),
            ),
            None => (vec![0.0], vec![0.0]),
        };
        let mut neutral = vec![0.0; perturbation_space.flat_dim()];
        perturbation_space.clip(&mut neutral);
        let mut g = PoetMutation {
            cfg,
            space: perturbation_space.clone(),
            low,
            high,
            state: MutationState {
                archive: vec![ArchivedMutation {
                    b: neutral,
                    score: 150.0,
                }],
                queue: VecDeque::new(),
                current: None,
                awaiting_reward: false,
                admitted: 0,
                too_easy: 0,
                too_hard: 0,
            },
        };
        g.reproduce(rng);
        g
    }

    /// The state (archive, counts).
    pub fn state(&self) -> &MutationState {
        &self.state
    }

    /// A child of `parent`: a mutation step in a box, a different random
    /// index in a discrete space.
    fn child(&self, parent: &[f32], rng: &mut Rng) -> Vec<f32> {
        match self.space.discrete_n() {
            Some(n) if n > 1 => {
                let p = parent[0] as usize;
                let mut i = rng.random_range(0..n - 1);
                if i >= p {
                    i += 1;
                }
                vec![i as f32]
            }
            Some(_) => parent.to_vec(),
            None => mutate(parent, &self.low, &self.high, self.cfg.mutation_step, rng),
        }
    }

    fn novelty_of(&self, b: &[f32]) -> f32 {
        let archive: Vec<Vec<f32>> = self.state.archive.iter().map(|a| a.b.clone()).collect();
        match self.space.discrete_n() {
            // no metric between indices: distance 0 to the same index, else 1
            Some(_) => {
                let mut d: Vec<f32> = archive
                    .iter()
                    .map(|a| if a[0] == b[0] { 0.0 } else { 1.0 })
                    .collect();
                d.sort_by(f32::total_cmp);
                let k = self.cfg.novelty_k.clamp(1, d.len().max(1));
                d.iter().take(k).sum::<f32>() / k as f32
            }
            None => novelty(b, &archive, self.cfg.novelty_k, &self.low, &self.high),
        }
    }

    /// Queue `max_children` children of eligible archived mutations, most novel first.
    fn reproduce(&mut self, rng: &mut Rng) {
        let eligible: Vec<usize> = {
            let e: Vec<usize> = (0..self.state.archive.len())
                .filter(|&i| self.state.archive[i].score >= self.cfg.reproduction_threshold)
                .collect();
            if e.is_empty() {
                (0..self.state.archive.len()).collect()
            } else {
                e
            }
        };
        let mut children: Vec<(f32, Vec<f32>)> = (0..self.cfg.max_children)
            .map(|_| {
                let p = eligible[rng.random_range(0..eligible.len())];
                let c = self.child(&self.state.archive[p].b, rng);
                (self.novelty_of(&c), c)
            })
            .collect();
        // stable: equal novelty keeps the order of creation
        children.sort_by(|a, b| b.0.total_cmp(&a.0));
        self.state
            .queue
            .extend(children.into_iter().map(|(_, c)| c));
    }

    /// Close the current trial: admit it when it meets the minimal criterion.
    fn finish_trial(&mut self) {
        let Some(t) = self.state.current.take() else {
            return;
        };
        let score = 150.0 * t.reached as f32 / t.rewarded.max(1) as f32;
        match minimal_criterion(score, self.cfg.mc_low, self.cfg.mc_high) {
            Verdict::Pass => {
                self.state.archive.push(ArchivedMutation { b: t.b, score });
                self.state.admitted += 1;
                while self.state.archive.len() > self.cfg.max_envs.max(1) {
                    self.state.archive.remove(0);
                }
            }
            Verdict::TooEasy => self.state.too_easy += 1,
            Verdict::TooHard => self.state.too_hard += 1,
        }
    }
}

impl EnvGenerator for PoetMutation {
    /// Exploring: the next proposal of the child under trial (a new child
    /// from the queue, refilled by reproduction, once a trial is complete).
    /// Deterministic: the newest archived mutation, without bookkeeping.
    fn propose(&mut self, _state: &[f32], mode: ActMode, rng: &mut Rng, b: &mut [f32]) {
        if mode == ActMode::Deterministic {
            if let Some(a) = self.state.archive.last() {
                b.copy_from_slice(&a.b);
            }
            return;
        }
        if self
            .state
            .current
            .as_ref()
            .is_some_and(|t| t.proposed >= self.cfg.mutation_trials)
        {
            // a trial whose last reward never came (cannot happen with the
            // trainer, which rewards every proposal): close it as it stands
            self.finish_trial();
        }
        if self.state.current.is_none() {
            if self.state.queue.is_empty() {
                self.reproduce(rng);
            }
            let next = self.state.queue.pop_front().unwrap_or_else(|| {
                // max_children >= 1 is validated, so the queue is refilled;
                // fall back to the neutral mutation all the same
                let mut z = vec![0.0; self.space.flat_dim()];
                self.space.clip(&mut z);
                z
            });
            self.state.current = Some(Trial {
                b: next,
                proposed: 0,
                rewarded: 0,
                reached: 0,
            });
        }
        if let Some(t) = self.state.current.as_mut() {
            t.proposed += 1;
            b.copy_from_slice(&t.b);
        }
        self.state.awaiting_reward = true;
    }

    fn reward(&mut self, r_e: f32, _last: bool) {
        if !self.state.awaiting_reward {
            return;
        }
        self.state.awaiting_reward = false;
        let trials = self.cfg.mutation_trials;
        let done = match self.state.current.as_mut() {
            Some(t) => {
                t.rewarded += 1;
                if r_e < 0.0 {
                    t.reached += 1;
                }
                t.rewarded >= trials
            }
            None => false,
        };
        if done {
            self.finish_trial();
        }
    }

    fn train(&mut self, _rng: &mut Rng) -> Result<Stats, TrainError> {
        let s = &self.state;
        let mut stats = Stats::default();
        stats.set("poet/archive", s.archive.len() as f64);
        stats.set("poet/admitted", s.admitted as f64);
        stats.set("poet/mc_too_easy", s.too_easy as f64);
        stats.set("poet/mc_too_hard", s.too_hard as f64);
        stats.set("poet/queue", s.queue.len() as f64);
        Ok(stats)
    }
}

impl Persist for PoetMutation {
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        save_json(dir, STATE_FILE, &self.state)
    }

    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        let state: MutationState = load_json(dir, STATE_FILE)?;
        let dim = self.space.flat_dim();
        let bad = state
            .archive
            .iter()
            .map(|a| &a.b)
            .chain(state.queue.iter())
            .chain(state.current.iter().map(|t| &t.b))
            .find(|b| b.len() != dim);
        if let Some(b) = bad {
            return Err(PersistError::Format {
                path: dir.join(STATE_FILE).display().to_string(),
                message: format!(
                    "a mutation of {} values, the perturbation space has {dim}",
                    b.len()
                ),
            });
        }
        if state.archive.is_empty() {
            return Err(PersistError::Format {
                path: dir.join(STATE_FILE).display().to_string(),
                message: "empty archive of mutations".into(),
            });
        }
        self.state = state;
        Ok(())
    }
}
