//! The environment generator's interface ([`Perturbable`]) and whole-θ access
//! for ALP-GMM/POET-style generators ([`EnvParams`]).
//!
//! b = Δθ (metres), clipped per Eq. 5 to ±`step`, added to θ, clipped into
//! `[min, max]` and feasibility-checked (`feasibility.rs`); a change that
//! puts a cube within ε of a protected point is reverted. [`EnvParams`] also
//! exposes the task (start configuration, goal) as parameters; the rules are
//! in `task_params.rs`.

use crate::env::ArmEnv;
use crate::observation::write_perturbation_obs;
use crate::theta::{point_clear, theta_to_obstacles, PARAMS_PER_OBSTACLE};
use eatc_core::{EnvParams, GoalEnv, Perturbable, Perturbation, Space};

impl ArmEnv {
    fn apply_theta(&mut self, theta: Vec<f64>) -> Perturbation {
        self.apply_theta_protecting(theta, &[])
    }

    /// [`Self::apply_theta`], refusing θ whose cubes come within ε of a
    /// protected point (`(x, y, z)` triples: pending sub-goals of the tip).
    fn apply_theta_protecting(&mut self, mut theta: Vec<f64>, protected: &[f32]) -> Perturbation {
        let r = self.cfg.obstacle_ranges;
        for (i, v) in theta.iter_mut().enumerate() {
            let j = i % PARAMS_PER_OBSTACLE;
            *v = if v.is_nan() {
                self.state.theta[i]
            } else {
                v.clamp(r.min[j], r.max[j])
            };
        }
        if !protected.is_empty() {
            let mut cubes = Vec::new();
            theta_to_obstacles(&theta, &mut cubes);
            let covered = protected.chunks_exact(3).any(|g| {
                let p = [f64::from(g[0]), f64::from(g[1]), f64::from(g[2])];
                !point_clear(p, &cubes, self.cfg.goal_tolerance)
            });
            if covered {
                self.counters.protected_proposals += 1;
                return Perturbation::RevertedProtected;
            }
        }
        match self.feasible_with(&theta) {
            Some(goal_q) => {
                self.state.theta = theta;
                self.state.goal_q = goal_q;
                self.sync_obstacles();
                self.counters.accepted_proposals += 1;
                Perturbation::Accepted
            }
            None => {
                self.counters.infeasible_proposals += 1;
                Perturbation::RevertedInfeasible
            }
        }
    }
}

impl Perturbable for ArmEnv {
    fn params_snapshot(&self) -> Option<Vec<f32>> {
        Some(self.params_vec())
    }
    fn perturbation_space(&self) -> &Space {
        &self.perturbation_space
    }
    /// Every obstacle relative to the end effector: (Δx, Δy, Δz, s) each.
    fn perturbation_obs(&self, out: &mut [f32]) {
        write_perturbation_obs(&self.state, out);
    }
    fn perturbation_obs_dim(&self) -> usize {
        PARAMS_PER_OBSTACLE * self.cfg.obstacles
    }
    /// b = Δθ (metres): clipped per Eq. 5 to ±`step`, added to θ, clipped into
    /// `[min, max]`, then feasibility-checked.
    fn perturb(&mut self, b: &[f32]) -> Perturbation {
        self.perturb_protecting(b, &[])
    }

    /// Also reverts ([`Perturbation::RevertedProtected`]) a change that puts
    /// a cube within ε of a protected point (the pending sub-goals of the tip).
    fn perturb_protecting(&mut self, b: &[f32], protected: &[f32]) -> Perturbation {
        assert_eq!(
            b.len(),
            self.perturbation_space.flat_dim(),
            "perturb: b has the wrong length"
        );
        let mut delta = b.to_vec();
        self.perturbation_space.clip(&mut delta);
        let theta = self
            .state
            .theta
            .iter()
            .zip(&delta)
            .map(|(t, d)| t + f64::from(*d))
            .collect();
        self.apply_theta_protecting(theta, protected)
    }
}

impl EnvParams for ArmEnv {
    fn param_space(&self) -> &Space {
        &self.param_space
    }
    fn params(&self, out: &mut [f32]) {
        self.context(out);
    }
    fn set_params(&mut self, theta: &[f32]) -> Perturbation {
        assert_eq!(
            theta.len(),
            self.param_space.flat_dim(),
            "set_params: theta has the wrong length"
        );
        self.apply_theta(theta.iter().map(|&v| f64::from(v)).collect())
    }

    /// `[q_0, …, q_{dof−1}, goal x, goal y, goal z]`: the start joint
    /// configuration (rad, within the ranges the suite samples starts from)
    /// and the goal of the end effector (m, within the workspace).
    fn task_param_space(&self) -> Option<&Space> {
        Some(&self.task_param_space)
    }

    fn task_params(&self, out: &mut [f32]) {
        self.write_task_params(out);
    }

    /// Clipped into the bounds. Rejected (state unchanged, counted in
    /// [`ArmCounters::infeasible_proposals`]) when the start configuration
    /// collides or puts the tip outside the workspace, the goal lies within ε
    /// of a cube or nearer than `min_goal_distance` to the start tip, no
    /// collision-free IK solution of the goal exists or RRT-Connect finds no
    /// path; otherwise the episode restarts from the new start (step count
    /// kept: meant to be called right after a reset, which restores the
    /// suite's task).
    fn set_task_params(&mut self, p: &[f32]) -> Perturbation {
        self.apply_task_params(p)
    }
}
