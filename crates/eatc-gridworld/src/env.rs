//! [`GridEnv`]: the suite, and the `eatc-core` environment traits.

use crate::action::{Action, NUM_ACTIONS};
use crate::cell::{Cell, Pos, CELLS, SIZE};
use crate::config::{GridConfig, GridError, TaskKind};
use crate::generate::{family, layout, task_state, Layout};
use crate::state::{GridState, Status, OBS_DIM};
use eatc_core::{
    rng_from_seed, Env, EnvSpec, GoalEnv, Restore, Rng, Space, Split, StepOutcome, SuiteSpec,
    TaskRef,
};
use rand::RngCore;

/// Dimension of the planner context: the 8×8 interior, 1 where a wall, tree or
/// stone stands (row-major from the south-west interior cell).
pub const CONTEXT_DIM: usize = 64;

/// Counters of the environment generator's proposals on this instance (not
/// part of the saved state).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PerturbStats {
    /// Proposals applied.
    pub accepted: u64,
    /// Proposals reverted by the feasibility check.
    pub reverted: u64,
    /// Proposals reverted because a pending sub-goal would have become
    /// unreachable ([`eatc_core::Perturbable::perturb_protecting`]).
    pub protected: u64,
}

/// One of the three gridworld tasks with its seeded suite of 250 training and
/// 100 test environments (by default).
#[derive(Debug, Clone)]
pub struct GridEnv {
    pub(crate) kind: TaskKind,
    pub(crate) config: GridConfig,
    pub(crate) spec: EnvSpec,
    /// Start states per split, indexed `env * tasks_per_env + task`.
    starts: [Vec<GridState>; 3],
    pub(crate) state: GridState,
    pub(crate) param_space: Space,
    pub(crate) stats: PerturbStats,
}

const fn split_slot(s: Split) -> usize {
    match s {
        Split::Train => 0,
        Split::HeldOutEnv => 1,
        Split::HeldOutTask => 2,
    }
}

impl GridEnv {
    /// Build the suite of `kind` from `config` (validated). Generates every
    /// layout and start state up front (a few milliseconds).
    pub fn new(kind: TaskKind, config: GridConfig) -> Result<Self, GridError> {
        config.validate()?;
        let suite = SuiteSpec {
            train_envs: config.train_envs,
            tasks_per_train_env: config.tasks_per_train_env,
            test_envs: config.test_envs,
            tasks_per_test_env: config.tasks_per_test_env,
            heldout_tasks_per_train_env: config.heldout_tasks_per_train_env,
        };
        let train: Vec<Layout> = (0..config.train_envs)
            .map(|e| layout(&config, family(Split::Train), e))
            .collect::<Result<_, _>>()?;
        let test: Vec<Layout> = (0..config.test_envs)
            .map(|e| layout(&config, family(Split::HeldOutEnv), e))
            .collect::<Result<_, _>>()?;
        let mut starts: [Vec<GridState>; 3] = Default::default();
        for split in [Split::Train, Split::HeldOutEnv, Split::HeldOutTask] {
            let layouts = if split == Split::HeldOutEnv {
                &test
            } else {
                &train
            };
            for i in 0..suite.len(split) {
                let t = suite.task(split, i);
                starts[split_slot(split)].push(task_state(&config, kind, &layouts[t.env], t, 0)?);
            }
        }
        let n_obst = config.trees + config.stones;
        let spec = EnvSpec {
            name: kind.env_name().to_string(),
            observation: Space::uniform_box(OBS_DIM, 0.0, 1.0),
            action: Space::Discrete(NUM_ACTIONS),
            goal: Space::uniform_box(2, 0.0, (SIZE - 1) as f32),
            goal_tolerance: 0.5,
            context_dim: CONTEXT_DIM,
            horizon: config.horizon,
            subtask_budget: config.subtask_budget,
            suite,
        };
        let state = starts[0][0].clone();
        tracing::debug!(env = %kind, seed = config.seed, "gridworld suite generated");
        Ok(GridEnv {
            kind,
            spec,
            starts,
            state,
            param_space: Space::uniform_box(2 * n_obst, 1.0, (SIZE - 2) as f32),
            stats: PerturbStats::default(),
            config,
        })
    }

    /// The task of this suite.
    pub fn kind(&self) -> TaskKind {
        self.kind
    }
    /// The configuration.
    pub fn config(&self) -> &GridConfig {
        &self.config
    }
    /// The current state (read-only).
    pub fn state(&self) -> &GridState {
        &self.state
    }
    /// Counters of accepted and reverted perturbations since construction.
    pub fn perturb_stats(&self) -> PerturbStats {
        self.stats
    }

    /// Reset to `task` with the deer/predator RNG seeded from `dyn_seed`
    /// (what [`Env::reset`] does with a seed drawn from its `rng`).
    /// Panics if `task` is not in the suite (contract violation).
    pub fn reset_with_seed(&mut self, task: TaskRef, dyn_seed: u64) {
        assert!(
            self.spec.suite.contains(task),
            "task {task:?} is not in the suite of {}",
            self.spec.name
        );
        let per = match task.split {
            Split::Train => self.config.tasks_per_train_env,
            Split::HeldOutEnv => self.config.tasks_per_test_env,
            Split::HeldOutTask => self.config.heldout_tasks_per_train_env,
        };
        self.state = self.starts[split_slot(task.split)][task.env * per + task.task].clone();
        self.state.rng = rng_from_seed(dyn_seed);
    }

    /// Take one typed action (no observation written).
    pub fn act(&mut self, action: Action) -> StepOutcome {
        let reward = match self.state.status {
            Status::Running => self.state.step(self.kind, &self.config, action),
            _ => 0.0,
        };
        let status = self.state.status;
        StepOutcome {
            reward,
            terminated: matches!(status, Status::Solved | Status::Caught),
            truncated: status == Status::Truncated,
            success: status == Status::Solved,
        }
    }

    /// Whether the agent could stand on `p` (an empty cell).
    pub fn walkable(&self, p: Pos) -> bool {
        self.state.grid[p.index()] == Cell::Empty
    }
}

impl Env for GridEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Loads the start state of `task`; the deer/predator RNG is seeded with
    /// one `u64` drawn from `rng`.
    fn reset(&mut self, task: TaskRef, rng: &mut Rng, obs: &mut [f32]) {
        let seed = rng.next_u64();
        self.reset_with_seed(task, seed);
        self.state.observe(obs);
    }

    /// `action[0]` is the action index (`0..6`). Stepping a finished episode
    /// changes nothing and repeats its end flags with zero reward.
    fn step(&mut self, action: &[f32], _rng: &mut Rng, obs: &mut [f32]) -> StepOutcome {
        let a = Action::ALL[self.spec.action.discrete_index(action)];
        let out = self.act(a);
        self.state.observe(obs);
        out
    }

    fn observe(&self, obs: &mut [f32]) {
        self.state.observe(obs);
    }
}

impl GoalEnv for GridEnv {
    fn phases(&self) -> usize {
        self.kind.key_steps()
    }

    fn phase(&self) -> usize {
        self.state.phase as usize
    }

    /// The agent's cell `(x, y)`.
    fn achieved_goal(&self, out: &mut [f32]) {
        out[0] = self.state.agent.x as f32;
        out[1] = self.state.agent.y as f32;
    }

    /// Phase `p` runs from the agent's start cell (`p = 0`) or the previous
    /// key-step object's cell to the cell of key step `p`'s object as placed at
    /// reset (hunting: wood, metal, deer; salad: lettuce, tomato, plate;
    /// scavenging: the nearer food, then the other).
    fn phase_endpoints(&self, p: usize, start: &mut [f32], target: &mut [f32]) {
        assert!(p < self.phases(), "phase {p} out of range");
        let s = if p == 0 {
            self.state.start
        } else {
            self.state.targets[p - 1]
        };
        let t = self.state.targets[p];
        start[0] = s.x as f32;
        start[1] = s.y as f32;
        target[0] = t.x as f32;
        target[1] = t.y as f32;
    }

    /// Hunting's last phase aims at the deer where it stands now: it moves
    /// (within its leash), and the cell it started on is then empty floor the
    /// agent can stand on without hunting anything.
    fn track_target(&self, target: &mut [f32]) {
        let last = self.kind == TaskKind::Hunting && self.phase() + 1 == self.phases();
        if let (true, Some(deer)) = (last, self.state.deer) {
            target[0] = deer.x as f32;
            target[1] = deer.y as f32;
        }
    }

    fn context(&self, out: &mut [f32]) {
        let out = &mut out[..CONTEXT_DIM];
        for y in 1..SIZE - 1 {
            for x in 1..SIZE - 1 {
                let c = self.state.grid[y * SIZE + x];
                out[(y - 1) * (SIZE - 2) + (x - 1)] =
                    f32::from(u8::from(matches!(c, Cell::Wall | Cell::Tree | Cell::Stone)));
            }
        }
    }

    /// The agent stands on the sub-goal's cell **and** carries what the
    /// current phase needs ([`TaskKind::carried_in_phase`]): in phase 1 of
    /// hunting the wood, in phase 2 the axe. A sub-goal walked to after
    /// dropping (placing) the object on the floor is not reached.
    fn subgoal_reached(&self, achieved: &[f32], goal: &[f32]) -> bool {
        let carries = match self.kind.carried_in_phase(self.phase()) {
            Some(item) => self.state.inventory == item,
            None => true,
        };
        carries && self.goal_distance(achieved, goal) <= self.spec.goal_tolerance
    }

    /// Clip into `[0, 9]²`, round to a cell, and move to the nearest empty
    /// cell (squared Euclidean distance, ties to the lower cell index) if that
    /// cell is not empty.
    fn project_subgoal(&self, g: &mut [f32]) {
        self.spec.goal.clip(g);
        let (x, y) = (g[0].round() as i32, g[1].round() as i32);
        let mut best = (i32::MAX, self.state.agent);
        for i in 0..CELLS {
            let p = Pos::from_index(i);
            if self.state.grid[i] != Cell::Empty {
                continue;
            }
            let d = (p.x as i32 - x).pow(2) + (p.y as i32 - y).pow(2);
            if d < best.0 {
                best = (d, p);
            }
        }
        g[0] = best.1.x as f32;
        g[1] = best.1.y as f32;
    }

    /// Restarts the horizon's step count (Ecological RL): a truncated
    /// episode runs on from where it stopped.
    fn extend_horizon(&mut self) -> bool {
        if self.state.status == Status::Truncated {
            self.state.status = Status::Running;
        }
        self.state.steps = 0;
        true
    }
}

impl Restore for GridEnv {
    type State = GridState;
    fn save_state(&self) -> GridState {
        self.state.clone()
    }
    fn restore_state(&mut self, state: &GridState) {
        self.state = state.clone();
    }
}
