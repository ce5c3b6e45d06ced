//! Ecological RL (Co-Reyes et al. 2020, "Ecological Reinforcement Learning"),
//! adapted to EAT-C's benchmarks as the paper describes it (§5): non-episodic
//! training without resets of the initial state, in an environment that
//! changes dynamically.
//!
//! - **No resets.** A training "life" starts with a reset into a training task;
//!   when the horizon runs out the environment's step count is restarted
//!   ([`eatc_core::GoalEnv::extend_horizon`]) and the agent carries on from
//!   where it is, for up to [`EcologicalConfig::life_horizons`] horizons. Only a
//!   solved task, a true terminal (caught, collision) or the end of the life
//!   resets. Transitions at a horizon restart are truncations (bootstrapped),
//!   never terminals.
//! - **A dynamic environment.** Every [`EcologicalConfig::change_every`] steps
//!   the environment is perturbed at random through the same
//!   [`eatc_core::Perturbable`] interface (and feasibility check) as EAT-C's
//!   generator, with a uniformly random action of the generator's space: the
//!   world changes under the agent instead of being reset.
//! - The test protocol is the common one (episodic, no changes): reset, then
//!   the flat agent with deterministic actions
//!   ([`eatc_core::trainer::flat_episode`]).
//!
//! ```
//! use eatc_baselines::ecological::{Ecological, EcologicalConfig};
//! use eatc_core::testing::{GreedyAgent, PointEnv};
//! use eatc_baselines::Method;
//! use eatc_core::trainer::{Strategy, TrainerConfig};
//!
//! let components = Method::Ecological.components();
//! let trainer = TrainerConfig { components, total_env_steps: 500, ..Default::default() };
//! let mut eco = Ecological::new(PointEnv::new(1), GreedyAgent::default(),
//!                               EcologicalConfig::default(), trainer, 7).unwrap();
//! while !eco.done() {
//!     eco.train_task().unwrap();
//! }
//! assert!(eco.env_steps() >= 500);
//! let report = eco.evaluate(5).unwrap();
//! assert!(report.heldout_task.success_rate > 0.5); // the greedy agent walks to the goal
//! ```

use eatc_core::trainer::{
    evaluate_with, flat_episode, load_json, load_part, run_subtask, save_json, save_part,
    subtask_budget, Counters, EvalReport, Strategy, Subtask, TaskReport, TrainerConfig,
};
use eatc_core::{
    Agent, Persist, PersistError, Perturbable, Perturbation, Restore, Rng, Split, TaskRef,
    TrainError,
};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Settings of Ecological RL.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EcologicalConfig {
    /// Environment steps between two random changes of the environment.
    /// Default 50.
    pub change_every: usize,
    /// Horizons one life lasts without a reset. Default 4.
    pub life_horizons: usize,
}

impl Default for EcologicalConfig {
    fn default() -> Self {
        EcologicalConfig {
            change_every: 50,
            life_horizons: 4,
        }
    }
}

impl EcologicalConfig {
    /// Check value ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), String> {
        if self.change_every == 0 {
            return Err("ecological.change_every = 0 (at least 1)".into());
        }
        if self.life_horizons == 0 {
            return Err("ecological.life_horizons = 0 (at least 1)".into());
        }
        Ok(())
    }
}

/// The life in progress.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Life {
    task: TaskRef,
    /// Horizons used so far (a restart adds one).
    horizons: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct State {
    rng: Rng,
    env_steps: u64,
    episodes: u64,
    /// Lives started: each samples a training task.
    #[serde(default)]
    tasks: u64,
    counters: Counters,
    /// The environment's state when the last call stopped mid-life (the
    /// simulator is not serialisable otherwise, so a resumed run restarts the
    /// life from its task).
    life: Option<Life>,
}

/// Ecological RL (see the module docs).
pub struct Ecological<E, A> {
    /// The environment.
    pub env: E,
    /// The agent.
    pub agent: A,
    cfg: EcologicalConfig,
    trainer: TrainerConfig,
    state: State,
    seed: u64,
}

impl<E, A> Ecological<E, A>
where
    E: Perturbable + Restore,
    A: Agent + Persist,
{
    /// A fresh run seeded by `seed`. Fails if the configuration is invalid
    /// or the environment cannot restart its horizon without a reset.
    pub fn new(
        mut env: E,
        agent: A,
        cfg: EcologicalConfig,
        trainer: TrainerConfig,
        seed: u64,
    ) -> Result<Self, String> {
        cfg.validate()?;
        if !env.extend_horizon() {
            return Err(format!(
                "ecological: environment `{}` cannot continue past its horizon without a reset \
                 (GoalEnv::extend_horizon is not implemented)",
                env.spec().name
            ));
        }
        Ok(Ecological {
            env,
            agent,
            cfg,
            trainer,
            state: State {
                rng: eatc_core::rng_from_seed(seed ^ 0xec01_0000_0000_0001),
                env_steps: 0,
                episodes: 0,
                tasks: 0,
                counters: Counters::default(),
                life: None,
            },
            seed,
        })
    }

    /// Perturb the environment with a uniformly random generator action.
    fn change(&mut self) {
        let space = self.env.perturbation_space().clone();
        let mut b = vec![0.0; space.flat_dim()];
        space.sample(&mut self.state.rng, &mut b);
        self.state.counters.proposals += 1;
        if self.env.perturb(&b) == Perturbation::RevertedInfeasible {
            self.state.counters.infeasible += 1;
        }
    }
}

impl<E, A> Strategy for Ecological<E, A>
where
    E: Perturbable + Restore,
    A: Agent + Persist,
{
    crate::progress::strategy_progress!(tasks = tasks);

    /// One horizon of a life: start a life (reset into a random training task)
    /// if none is running, then act for up to one horizon with random changes
    /// every `change_every` steps, then train.
    fn train_task(&mut self) -> Result<TaskReport, TrainError> {
        let mut obs = vec![0.0; self.env.spec().observation.flat_dim()];
        let life = match self.state.life {
            Some(l) => l,
            None => {
                let suite = self.env.spec().suite;
                let i = self.state.rng.random_range(0..suite.len(Split::Train));
                let task = suite.task(Split::Train, i);
                self.env.reset(task, &mut self.state.rng, &mut obs);
                self.state.tasks += 1;
                Life { task, horizons: 0 }
            }
        };
        let gd = self.env.spec().goal.flat_dim();
        let horizon = self.env.spec().horizon;
        let budget = subtask_budget(&self.env, 0);
        let (mut start, mut target) = (vec![0.0; gd], vec![0.0; gd]);
        let (mut steps, mut solved, mut ended, mut terminal) = (0usize, false, false, false);
        // pursue the current phase's target in chunks of `change_every` steps
        while steps < horizon && !ended {
            let p = self.env.phase();
            if p >= self.env.phases() {
                solved = true;
                break;
            }
            self.env.phase_endpoints(p, &mut start, &mut target);
            let mut spent = 0usize;
            let mut reached = false;
            while spent < budget && steps < horizon {
                let chunk = self
                    .cfg
                    .change_every
                    .min(budget - spent)
                    .min(horizon - steps);
                let r = run_subtask(
                    &mut self.env,
                    &mut self.agent,
                    &mut self.state.rng,
                    &Subtask {
                        sample: false,
                        goal: &target,
                        target: true,
                        next_goal: None,
                        next_subgoal: None,
                        budget: chunk,
                        layer: 0,
                        learn: Some(self.trainer.storage()),
                        pursue: false,
                        goal_slots: eatc_core::trainer::GoalSlots::Shared,
                        target_flag: false,
                    },
                    &mut |_| {},
                );
                steps += r.steps;
                spent += r.steps;
                if r.solved {
                    solved = true;
                }
                if r.env_ended {
                    ended = true;
                    terminal = r.terminated;
                }
                if r.reached || r.env_ended {
                    reached = r.reached;
                    break;
                }
                // the world changes under the agent
                self.change();
            }
            self.state.counters.subtasks += 1;
            if reached {
                self.state.counters.subtasks_reached += 1;
            }
            if solved {
                break;
            }
        }
        self.state.env_steps += steps as u64;
        self.state.episodes += 1;
        self.state.counters.layers += 1;
        if solved {
            self.state.counters.layers_solved += 1;
        }
        // continue the life past the horizon unless it is over
        let next = Life {
            task: life.task,
            horizons: life.horizons + 1,
        };
        let over = solved || terminal || next.horizons >= self.cfg.life_horizons;
        self.state.life = if !over && self.env.extend_horizon() {
            Some(next)
        } else {
            None
        };
        let updates = (steps as f32 * self.trainer.updates_per_step).round() as usize;
        let stats = self.agent.train(updates, &mut self.state.rng)?;
        if !stats.0.is_empty() {
            self.state.counters.agent_stats = stats;
        }
        Ok(TaskReport {
            task: life.task,
            env_steps: steps as u64,
            solved,
        })
    }

    fn evaluate(&mut self, tasks: usize) -> Result<EvalReport, TrainError> {
        let suite = self.env.spec().suite;
        let saved = self.env.save_state();
        let (env, agent) = (&mut self.env, &mut self.agent);
        let report = evaluate_with(suite, self.seed, tasks, |task, rng| {
            let mut obs = vec![0.0; env.spec().observation.flat_dim()];
            env.reset(task, rng, &mut obs);
            Ok(flat_episode(env, agent, rng, None, &mut |_| {}))
        });
        // evaluation must not end the life in progress
        self.env.restore_state(&saved);
        report
    }
}

impl<E, A> Persist for Ecological<E, A>
where
    E: Perturbable + Restore,
    A: Agent + Persist,
{
    /// `ecological.json` and `agent/`. The simulator state of a life in
    /// progress is not saved: a resumed run restarts that life from its task.
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        save_json(dir, "ecological.json", &self.state)?;
        save_part(dir, "agent", &self.agent)
    }

    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        let mut state: State = load_json(dir, "ecological.json")?;
        load_part(dir, "agent", &mut self.agent)?;
        if let Some(l) = state.life.take() {
            let mut obs = vec![0.0; self.env.spec().observation.flat_dim()];
            self.env.reset(l.task, &mut state.rng, &mut obs);
            state.life = Some(Life {
                task: l.task,
                horizons: 0,
            });
        }
        self.state = state;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Method;
    use eatc_core::testing::{GreedyAgent, PointEnv};
    use eatc_core::{ActMode, Env, GoalEnv, Stats, Transition};

    /// Stands still: never reaches anything, so lives run to their end.
    #[derive(Default)]
    struct Idle {
        seen: Vec<(bool, bool)>,
        updates: usize,
    }
    impl Agent for Idle {
        fn act(&mut self, _i: &[f32], _m: ActMode, _r: &mut Rng, a: &mut [f32]) {
            a.fill(0.0);
        }
        fn observe(&mut self, t: &Transition<'_>) {
            self.seen.push((t.terminated, t.truncated));
        }
        fn train(&mut self, steps: usize, _r: &mut Rng) -> Result<Stats, TrainError> {
            self.updates += steps;
            Ok(Stats::default())
        }
    }
    impl Persist for Idle {
        fn save(&self, _d: &Path) -> Result<(), PersistError> {
            Ok(())
        }
        fn load(&mut self, _d: &Path) -> Result<(), PersistError> {
            Ok(())
        }
    }

    fn cfg(total: u64) -> TrainerConfig {
        TrainerConfig {
            components: Method::Ecological.components(),
            total_env_steps: total,
            ..Default::default()
        }
    }

    #[test]
    fn a_life_spans_several_horizons_without_reset_and_the_world_changes() {
        let eco_cfg = EcologicalConfig {
            change_every: 25,
            life_horizons: 3,
        };
        let mut eco =
            Ecological::new(PointEnv::new(2), Idle::default(), eco_cfg, cfg(10_000), 3).unwrap();
        let horizon = eco.env.spec().horizon as u64;
        let mut pos = Vec::new();
        for _ in 0..3 {
            let before = {
                let mut a = vec![0.0; 2];
                if eco.state.life.is_some() {
                    eco.env.achieved_goal(&mut a);
                }
                a
            };
            let r = eco.train_task().unwrap();
            assert_eq!(r.env_steps, horizon, "one whole horizon per call");
            pos.push(before);
        }
        // the idle agent never moves: lives 2 and 3 start where life 1 stood
        assert_eq!(pos[1], pos[2]);
        assert!(eco.state.life.is_none(), "the life ends after 3 horizons");
        // no transition is a terminal; chunk ends and horizon ends are truncations
        assert!(eco.agent.seen.iter().all(|(term, _)| !term));
        let cuts = eco.agent.seen.iter().filter(|(_, tr)| *tr).count() as u64;
        assert!(cuts >= 3 * horizon / 25, "{cuts}");
        let c = eco.take_counters();
        assert_eq!(c.tasks_seen, 1, "three horizons of one life: one task");
        // one random change after every chunk that did not reach the target
        assert!(c.proposals >= 3 * (horizon / 25 - 1), "{}", c.proposals);
        assert_eq!(eco.agent.updates as u64, 3 * horizon);
    }

    #[test]
    fn a_solved_task_ends_the_life_and_evaluation_leaves_it_alone() {
        let mut eco = Ecological::new(
            PointEnv::new(1),
            GreedyAgent::default(),
            EcologicalConfig::default(),
            cfg(3_000),
            5,
        )
        .unwrap();
        let r = eco.train_task().unwrap();
        assert!(r.solved, "the greedy agent reaches the goal");
        assert!(eco.state.life.is_none());
        while !eco.done() {
            eco.train_task().unwrap();
        }
        let a = eco.evaluate(4).unwrap();
        let b = eco.evaluate(4).unwrap();
        assert_eq!(a, b, "evaluation is deterministic and independent");
        assert!(a.heldout_task.success_rate > 0.5);
    }

    #[test]
    fn save_load_continues_identically() {
        let dir = std::env::temp_dir().join(format!("eatc-eco-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mk = || {
            Ecological::new(
                PointEnv::new(1),
                GreedyAgent::default(),
                EcologicalConfig::default(),
                cfg(5_000),
                9,
            )
            .unwrap()
        };
        let mut a = mk();
        for _ in 0..3 {
            a.train_task().unwrap();
        }
        a.save(&dir).unwrap();
        let mut b = mk();
        b.load(&dir).unwrap();
        assert_eq!(a.env_steps(), b.env_steps());
        assert_eq!(a.agent.observed, b.agent.observed);
        // lives end on success with the greedy agent, so both continue from a reset
        if a.state.life.is_none() {
            for _ in 0..3 {
                let (ra, rb) = (a.train_task().unwrap(), b.train_task().unwrap());
                assert_eq!(ra, rb);
            }
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn bad_settings_name_the_field() {
        let e = EcologicalConfig {
            change_every: 0,
            ..Default::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.contains("ecological.change_every"), "{e}");
    }
}
