//! The feasibility check of docs/DESIGN.md §5 for the arm: the goal point
//! keeps ε from every cube, the configurations are collision-free, a
//! collision-free IK solution of the goal exists and the bounded RRT-Connect
//! connects start and goal configuration. Used by the environment generator
//! (θ changes) and the task parameters (task placements).

use crate::env::ArmEnv;
use crate::suite::hash_words;
use crate::theta::{point_clear, theta_to_obstacles};
use eatc_core::rng_from_seed;
use glam::DVec3;

impl ArmEnv {
    /// Feasibility of obstacle parameters `theta` for the current episode: the
    /// goal point is at least ε outside every cube, the current configuration is
    /// collision-free, a collision-free goal
    /// configuration exists (the stored one, or a new IK solution), and the
    /// bounded RRT-Connect connects them. Returns the goal configuration.
    pub(crate) fn feasible_with(&mut self, theta: &[f64]) -> Option<Vec<f64>> {
        let mut obstacles = Vec::with_capacity(self.cfg.obstacles);
        theta_to_obstacles(theta, &mut obstacles);
        let q = self.state.q.clone();
        if !point_clear(self.state.goal, &obstacles, self.cfg.goal_tolerance) {
            return None;
        }
        if !Self::free(
            &self.chain,
            &mut self.checker,
            &mut self.frames,
            &obstacles,
            &q,
        ) {
            return None;
        }
        let words: Vec<u64> = theta.iter().chain(&q).map(|v| v.to_bits()).collect();
        let seed = hash_words(&words);
        let mut goal_q = self.state.goal_q.clone();
        if !Self::free(
            &self.chain,
            &mut self.checker,
            &mut self.frames,
            &obstacles,
            &goal_q,
        ) {
            let mut rng = rng_from_seed(seed ^ 0x60a1);
            let (chain, checker, frames) = (&self.chain, &mut self.checker, &mut self.frames);
            let g = DVec3::from_array(self.state.goal);
            let sol = self.ik.solve(chain, g, &q, &mut rng, |c| {
                Self::free(chain, checker, frames, &obstacles, c)
            });
            if !sol.converged {
                return None;
            }
            goal_q = sol.q;
        }
        self.plan(&q, &goal_q, &obstacles, seed)
            .path
            .map(|_| goal_q)
    }

    /// Whether the current environment passes the feasibility check.
    pub fn is_feasible(&mut self) -> bool {
        let theta = self.state.theta.clone();
        self.feasible_with(&theta).is_some()
    }

    /// Feasibility of a task placement on the current obstacles, under the
    /// rules of the suite's task generator: the start configuration is
    /// collision-free with its tip in the workspace, the goal is at least ε
    /// outside every cube and at least `min_goal_distance` from the start tip,
    /// a collision-free IK solution of the goal exists (the stored one when the
    /// goal is unchanged and still free), and the bounded RRT-Connect connects
    /// start and goal configuration. Returns `(start tip, goal configuration)`.
    pub(crate) fn task_feasible(
        &mut self,
        start: &[f64],
        goal: [f64; 3],
    ) -> Option<([f64; 3], Vec<f64>)> {
        let obstacles = self.obstacles.clone();
        let start_ee = self.ee_of(start);
        if !self.in_workspace(start_ee) || !self.config_is_free(start) {
            return None;
        }
        let gv = DVec3::from_array(goal);
        if !point_clear(goal, &obstacles, self.cfg.goal_tolerance)
            || (gv - DVec3::from_array(start_ee)).length() < self.cfg.min_goal_distance
        {
            return None;
        }
        let words: Vec<u64> = self
            .state
            .theta
            .iter()
            .chain(start)
            .chain(&goal)
            .map(|v| v.to_bits())
            .collect();
        let seed = hash_words(&words);
        let stored = self.state.goal_q.clone();
        let goal_q = if goal == self.state.goal && self.config_is_free(&stored) {
            stored
        } else {
            let mut rng = rng_from_seed(seed ^ 0x60a1);
            let (chain, checker, frames) = (&self.chain, &mut self.checker, &mut self.frames);
            let sol = self.ik.solve(chain, gv, start, &mut rng, |c| {
                Self::free(chain, checker, frames, &obstacles, c)
            });
            if !sol.converged {
                return None;
            }
            sol.q
        };
        self.plan(start, &goal_q, &obstacles, seed)
            .path
            .map(|_| (start_ee, goal_q))
    }
}
