//! A small goal-conditioned navigation grid: the test environment of
//! discrete SAC.
//!
//! An open `size × size` grid (default 8 × 8, no walls inside). At reset the
//! start cell and a different goal cell are drawn uniformly from the `rng`.
//! Actions: `0` up, `1` down, `2` left, `3` right (a move into the border
//! stays). Reward `1` and a true terminal when the agent enters the goal
//! cell, else `0` (sparse); truncation after `horizon` steps (default 32).
//!
//! Observation: the agent cell's coordinates scaled to `[0, 1]`,
//! `[x/(size−1), y/(size−1)]`. The goal is not part of the observation (the
//! agent sees it as its sub-goal, like every [`GoalEnv`]): the goal space is
//! the cell coordinates `(x, y) ∈ [0, size−1]²`, tolerance 0.5, one phase
//! whose target is the goal cell. [`GridNav::encode_goal`] scales a goal
//! like the observation, for the agent to append to it.

use eatc_core::{Env, EnvSpec, GoalEnv, Rng, Space, StepOutcome, SuiteSpec, TaskRef};
use rand::Rng as _;

/// The navigation grid (see the module docs).
#[derive(Debug, Clone)]
pub struct GridNav {
    spec: EnvSpec,
    size: usize,
    pos: (usize, usize),
    start: (usize, usize),
    goal: (usize, usize),
    steps: usize,
    done: bool,
}

impl GridNav {
    /// A `size × size` grid with the given horizon. Panics on `size < 2`.
    pub fn new(size: usize, horizon: usize) -> Self {
        assert!(size >= 2, "GridNav: size must be >= 2");
        let hi = (size - 1) as f32;
        GridNav {
            spec: EnvSpec {
                name: "grid-nav".into(),
                observation: Space::uniform_box(2, 0.0, 1.0),
                action: Space::Discrete(4),
                goal: Space::uniform_box(2, 0.0, hi),
                goal_tolerance: 0.5,
                context_dim: 0,
                horizon,
                subtask_budget: horizon,
                suite: SuiteSpec {
                    train_envs: 1,
                    tasks_per_train_env: 1,
                    test_envs: 1,
                    tasks_per_test_env: 1,
                    heldout_tasks_per_train_env: 1,
                },
            },
            size,
            pos: (0, 0),
            start: (0, 0),
            goal: (size - 1, size - 1),
            steps: 0,
            done: false,
        }
    }

    /// Side length.
    pub fn size(&self) -> usize {
        self.size
    }
    /// Goal cell `(x, y)` of the current task.
    pub fn goal_cell(&self) -> (usize, usize) {
        self.goal
    }
    /// Agent cell `(x, y)`.
    pub fn agent_cell(&self) -> (usize, usize) {
        self.pos
    }

    /// Write goal `g = (x, y)` (cell coordinates) scaled like the
    /// observation into `out` (2 floats).
    pub fn encode_goal(&self, g: &[f32], out: &mut [f32]) {
        let s = (self.size - 1) as f32;
        out[0] = g[0] / s;
        out[1] = g[1] / s;
    }
}

impl Default for GridNav {
    fn default() -> Self {
        Self::new(8, 32)
    }
}

impl Env for GridNav {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, _task: TaskRef, rng: &mut Rng, obs: &mut [f32]) {
        let n = self.size * self.size;
        let s = rng.random_range(0..n);
        let mut g = rng.random_range(0..n - 1);
        if g >= s {
            g += 1;
        }
        self.start = (s % self.size, s / self.size);
        self.goal = (g % self.size, g / self.size);
        self.pos = self.start;
        self.steps = 0;
        self.done = false;
        self.observe(obs);
    }

    fn step(&mut self, action: &[f32], _rng: &mut Rng, obs: &mut [f32]) -> StepOutcome {
        let a = self.spec.action.discrete_index(action);
        let (x, y) = self.pos;
        let last = self.size - 1;
        self.pos = match a {
            0 => (x, y.saturating_sub(1)),
            1 => (x, (y + 1).min(last)),
            2 => (x.saturating_sub(1), y),
            _ => ((x + 1).min(last), y),
        };
        self.steps += 1;
        self.observe(obs);
        let reached = self.pos == self.goal;
        self.done = reached;
        StepOutcome {
            reward: f32::from(u8::from(reached)),
            terminated: reached,
            truncated: !reached && self.steps >= self.spec.horizon,
            success: reached,
        }
    }

    fn observe(&self, obs: &mut [f32]) {
        let s = (self.size - 1) as f32;
        obs[0] = self.pos.0 as f32 / s;
        obs[1] = self.pos.1 as f32 / s;
    }
}

impl GoalEnv for GridNav {
    fn phases(&self) -> usize {
        1
    }
    fn phase(&self) -> usize {
        usize::from(self.done)
    }
    fn achieved_goal(&self, out: &mut [f32]) {
        out[0] = self.pos.0 as f32;
        out[1] = self.pos.1 as f32;
    }
    fn phase_endpoints(&self, _p: usize, start: &mut [f32], target: &mut [f32]) {
        start[0] = self.start.0 as f32;
        start[1] = self.start.1 as f32;
        target[0] = self.goal.0 as f32;
        target[1] = self.goal.1 as f32;
    }
    fn context(&self, _out: &mut [f32]) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use eatc_core::Split;

    const TASK: TaskRef = TaskRef {
        split: Split::Train,
        env: 0,
        task: 0,
    };

    #[test]
    fn walking_to_the_goal_terminates_with_reward() {
        let mut env = GridNav::default();
        let mut rng = eatc_core::rng_from_seed(5);
        let mut obs = vec![0.0; 2];
        env.reset(TASK, &mut rng, &mut obs);
        let (gx, gy) = env.goal_cell();
        let mut out = StepOutcome::default();
        for _ in 0..20 {
            let (x, y) = env.agent_cell();
            let a = if x < gx {
                3
            } else if x > gx {
                2
            } else if y < gy {
                1
            } else {
                0
            };
            out = env.step(&[a as f32], &mut rng, &mut obs);
            if out.terminated {
                break;
            }
        }
        assert!(out.terminated && out.success && out.reward == 1.0);
        assert_eq!(env.phase(), 1);
        assert_eq!(obs, [gx as f32 / 7.0, gy as f32 / 7.0]);
    }

    #[test]
    fn border_moves_stay_and_horizon_truncates() {
        let mut env = GridNav::new(4, 5);
        let mut rng = eatc_core::rng_from_seed(0);
        let mut obs = vec![0.0; 2];
        env.reset(TASK, &mut rng, &mut obs);
        env.pos = (0, 0);
        env.goal = (3, 3);
        let mut last = StepOutcome::default();
        for _ in 0..5 {
            last = env.step(&[0.0], &mut rng, &mut obs);
            assert_eq!(env.agent_cell(), (0, 0));
        }
        assert!(last.truncated && !last.terminated);
    }

    #[test]
    fn passes_the_conformance_suite() {
        let mut env = GridNav::default();
        eatc_core::conformance::check_env(&mut env, &Default::default()).unwrap();
    }
}
