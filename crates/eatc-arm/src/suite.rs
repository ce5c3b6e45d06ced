//! The seeded task suite: obstacle layouts per environment and tasks (start
//! configuration, goal) per layout. Every (split, env) layout and every
//! (split, env, task, attempt) candidate has its own RNG stream; held-out
//! tasks of a training environment share its layout. A candidate passes when
//! its start is collision-free with the tip in the workspace, its goal has a
//! collision-free IK solution, RRT-Connect connects them and (with
//! `TaskCheck::RrtAndScripted`) the scripted controller solves it.

use crate::config::{ActionMode, TaskCheck};
use crate::env::ArmEnv;
use crate::scripted::{RrtFollower, ScriptedConfig};
use crate::state::TaskData;
use crate::theta::{point_clear, theta_to_obstacles, PARAMS_PER_OBSTACLE};
use eatc_core::{rng_from_seed, Rng, Split, TaskRef};
use glam::DVec3;
use rand::Rng as _;

/// Extra steps of the task generator before it gives up on the feasibility check.
const MAX_TASK_ATTEMPTS: usize = 200;

/// The seed of a tuple of integers (the arm's stream of `eatc_core::hash_seed`).
pub(crate) fn hash_words(words: &[u64]) -> u64 {
    eatc_core::hash_seed(0x5151_aaaa, words)
}

fn split_id(s: Split) -> u64 {
    match s {
        Split::Train => 1,
        Split::HeldOutEnv => 2,
        Split::HeldOutTask => 3,
    }
}

impl ArmEnv {
    fn sample_theta(&self, rng: &mut Rng) -> Vec<f64> {
        let r = &self.cfg.obstacle_ranges;
        let mut theta = Vec::with_capacity(PARAMS_PER_OBSTACLE * self.cfg.obstacles);
        for _ in 0..self.cfg.obstacles {
            for j in 0..PARAMS_PER_OBSTACLE {
                let (lo, hi) = (r.init_low[j], r.init_high[j]);
                theta.push(if hi > lo {
                    rng.random_range(lo..=hi)
                } else {
                    lo
                });
            }
        }
        theta
    }

    /// Generate task `task` of the suite (deterministic in the config seed).
    pub(crate) fn generate(&mut self, task: TaskRef) -> TaskData {
        let seed = self.cfg.seed;
        // held-out tasks of a training environment share its layout
        let layout_split = match task.split {
            Split::HeldOutTask => Split::Train,
            s => s,
        };
        let mut layout_rng = rng_from_seed(hash_words(&[
            seed,
            0x1a40_u64,
            split_id(layout_split),
            task.env as u64,
        ]));
        let theta = self.sample_theta(&mut layout_rng);
        let mut obstacles = Vec::new();
        theta_to_obstacles(&theta, &mut obstacles);
        let n = self.chain.dof();
        let mut last = None;
        for attempt in 0..MAX_TASK_ATTEMPTS {
            let mut rng = rng_from_seed(hash_words(&[
                seed,
                0x7a5c,
                split_id(task.split),
                task.env as u64,
                task.task as u64,
                attempt as u64,
            ]));
            // start: a random collision-free configuration with the tip in the workspace
            let mut start = vec![0.0; n];
            let mut found = false;
            for _ in 0..500 {
                for (v, (lo, hi)) in start.iter_mut().zip(&self.ranges) {
                    *v = if hi > lo {
                        rng.random_range(*lo..=*hi)
                    } else {
                        *lo
                    };
                }
                let ee = self.ee_of(&start);
                if self.in_workspace(ee)
                    && Self::free(
                        &self.chain,
                        &mut self.checker,
                        &mut self.frames,
                        &obstacles,
                        &start,
                    )
                {
                    found = true;
                    break;
                }
            }
            if !found {
                continue;
            }
            let start_ee = DVec3::from_array(self.ee_of(&start));
            // goal: a workspace point, reachable by IK with a collision-free solution
            let w = self.cfg.workspace;
            let mut goal = None;
            for _ in 0..30 {
                let g = DVec3::new(
                    rng.random_range(w.low[0]..=w.high[0]),
                    rng.random_range(w.low[1]..=w.high[1]),
                    rng.random_range(w.low[2]..=w.high[2]),
                );
                if (g - start_ee).length() < self.cfg.min_goal_distance
                    || !point_clear(g.to_array(), &obstacles, self.cfg.goal_tolerance)
                {
                    continue;
                }
                let (chain, checker, frames) = (&self.chain, &mut self.checker, &mut self.frames);
                let sol = self.ik.solve(chain, g, &start, &mut rng, |q| {
                    Self::free(chain, checker, frames, &obstacles, q)
                });
                if sol.converged {
                    goal = Some((g, sol.q));
                    break;
                }
            }
            let Some((g, goal_q)) = goal else { continue };
            let data = TaskData {
                theta: theta.clone(),
                start_q: start.clone(),
                goal: g.to_array(),
                goal_q: goal_q.clone(),
            };
            let plan = self.plan(&start, &goal_q, &obstacles, rng.random());
            if plan.path.is_some() {
                let check = match (self.cfg.task_check, self.cfg.action_mode) {
                    (TaskCheck::Rrt, _) | (_, ActionMode::JointVelocity) => true,
                    (TaskCheck::RrtAndScripted, ActionMode::CartesianVelocity) => {
                        self.scripted_solves(task, &data, rng.random())
                    }
                };
                if check {
                    return data;
                }
                self.scripted_rejections += 1;
            }
            last = Some(data);
        }
        tracing::warn!(
            ?task,
            "no task passed the feasibility check; using the last candidate"
        );
        last.unwrap_or_else(|| TaskData {
            theta,
            start_q: self.rest.clone(),
            goal: self.ee_of(&self.rest.clone()),
            goal_q: self.rest.clone(),
        })
    }

    /// Whether the scripted controller solves the candidate task `data` (run
    /// on a scratch episode; the state, step info and counters are put back).
    fn scripted_solves(&mut self, task: TaskRef, data: &TaskData, seed: u64) -> bool {
        let (state, info, counters) = (self.state.clone(), self.info, self.counters);
        self.load(task, data.clone());
        let mut ctl = RrtFollower::new(self, ScriptedConfig::default(), seed);
        let out = ctl.run_episode(self, &mut rng_from_seed(seed));
        self.state = state;
        self.info = info;
        self.counters = counters;
        self.sync_obstacles();
        out.success
    }

    /// Candidate tasks the scripted controller failed (RRT path found) and
    /// that were resampled, over the environment's lifetime.
    pub fn scripted_rejections(&self) -> u64 {
        self.scripted_rejections
    }
}
