//! The environment generator's interface ([`Perturbable`]) and whole-θ access
//! for ALP-GMM/POET-style generators ([`EnvParams`]).
//!
//! b_t ∈ [−1, 1]^{3×4}: row j is (Δx, Δy, Δw, Δh) of the j-th obstacle nearest
//! the base, or with [`EgSelect::Path`] nearest the object's straight line to
//! the goal (nearest first, the order of the generator's observation; with
//! fewer than 3 obstacles the extra rows are ignored, so EG moves 0–3
//! obstacles). Each component is scaled by Table 3's mutation step, clipped per
//! paper Eq. 5 to `±β·max(|min|, |max|)` of its Table 3 range (the paper's
//! `[β·x_min, β·x_max]` made symmetric so that sizes can shrink as well as grow),
//! then θ is clipped into Table 3's `[min, max]`. With
//! [`EgBound::Layout`] the same bound also limits the total change from the
//! episode's layout, so proposals cannot add up beyond it. The change is rejected and
//! reverted when a moved obstacle would overlap the robot (base or arm), the
//! object or the goal disc, or when the feasibility check fails; rejections are
//! counted in [`PusherEnv::perturbation_stats`].
//!
//! [`EnvParams`] also exposes the task (start, object, goal) as parameters for
//! ALP-GMM "control all" (paper Table 11); the rules are in `task_params.rs`.

use crate::geometry::{point_box_distance, segment_param, table3, Theta};
use crate::observation::{
    nearest_obstacles, nearest_to_segment, write_perturbation_obs, NEAREST, PERTURBATION_OBS_DIM,
};
use crate::placement::{robot_clear_of_box, CLEARANCE};
use crate::world::OBJECT_RADIUS;
use crate::{EgBound, EgSelect, PusherEnv};
use eatc_core::{EnvParams, Perturbable, Perturbation, Space};

impl PusherEnv {
    /// The obstacles the generator sees and moves, in the order of its
    /// observation and of the perturbation's rows ([`EgSelect`]); indices
    /// into [`PusherEnv::obstacles`], `usize::MAX` where there are fewer.
    pub fn generator_obstacles(&self) -> [usize; NEAREST] {
        match self.config.eg_select {
            EgSelect::Base => nearest_obstacles(self.ep.kin.base, &self.ep.theta),
            EgSelect::Path => {
                nearest_to_segment(self.ep.kin.object, self.ep.task.goal, &self.ep.theta)
            }
        }
    }

    /// The scripted adversary's proposal ([`Perturbable::scripted_proposal`]):
    /// each obstacle the generator moves goes one mutation step toward the
    /// nearest point of the object's straight line to the goal and grows by
    /// one step in width and height (rows of absent obstacles stay 0).
    pub fn blocker_proposal(&self, b: &mut [f32]) {
        let (a, g) = (self.ep.kin.object, self.ep.task.goal);
        b.fill(0.0);
        for (j, &i) in self.generator_obstacles().iter().enumerate() {
            let Some(t) = self.ep.theta.get(i) else {
                continue;
            };
            let u = segment_param([t[0], t[1]], a, g);
            let p = [a[0] + u * (g[0] - a[0]), a[1] + u * (g[1] - a[1])];
            let row = &mut b[4 * j..4 * j + 4];
            row.copy_from_slice(&[(p[0] - t[0]).signum(), (p[1] - t[1]).signum(), 1.0, 1.0]);
        }
    }

    /// Whether obstacle `t` keeps clear of the robot, the object and the goal.
    fn obstacle_clear(&self, t: &Theta) -> bool {
        let k = &self.ep.kin;
        robot_clear_of_box(k.base, &k.q, t)
            && point_box_distance(k.object, t) >= OBJECT_RADIUS + CLEARANCE
            && point_box_distance(self.ep.task.goal, t) >= OBJECT_RADIUS + CLEARANCE
    }

    /// Check a candidate θ (where `changed[i]` marks moved obstacles); apply it
    /// to the live world if valid.
    fn try_apply(&mut self, candidate: &[Theta], changed: &[bool]) -> Perturbation {
        let clear = candidate
            .iter()
            .zip(changed)
            .all(|(t, &c)| !c || self.obstacle_clear(t));
        let k = self.ep.kin;
        let ok = clear
            && self
                .grid
                .check(candidate, k.base, k.object, self.ep.task.goal);
        if !ok {
            self.stats.reverted += 1;
            tracing::trace!(
                reverted = self.stats.reverted,
                "pusher: infeasible perturbation reverted"
            );
            return Perturbation::RevertedInfeasible;
        }
        for (i, t) in candidate.iter().enumerate() {
            if changed[i] {
                self.ep.theta[i] = *t;
                self.world.set_obstacle(i, t);
            }
        }
        self.stats.accepted += 1;
        Perturbation::Accepted
    }
}

/// Eq. 5 bound of component `k`.
fn eq5_bound(beta: f32, k: usize) -> f32 {
    beta * table3::MIN[k].abs().max(table3::MAX[k].abs())
}

impl Perturbable for PusherEnv {
    fn params_snapshot(&self) -> Option<Vec<f32>> {
        Some(self.params_vec())
    }
    fn perturbation_space(&self) -> &Space {
        &self.perturbation_space
    }

    fn perturbation_obs(&self, out: &mut [f32]) {
        write_perturbation_obs(
            &self.ep.kin,
            self.ep.task.goal,
            self.ep.phase,
            &self.ep.theta,
            &self.generator_obstacles(),
            out,
        );
    }

    fn perturbation_obs_dim(&self) -> usize {
        PERTURBATION_OBS_DIM
    }

    fn perturb(&mut self, b: &[f32]) -> Perturbation {
        let (candidate, changed) = self.proposal(b);
        self.try_apply(&candidate, &changed)
    }

    fn has_scripted_proposal(&self) -> bool {
        true
    }

    /// [`PusherEnv::blocker_proposal`].
    fn scripted_proposal(&self, b: &mut [f32]) {
        self.blocker_proposal(b);
    }

    /// Also reverts ([`Perturbation::RevertedProtected`]) a proposal that
    /// moves an obstacle to within the object's radius plus the clearance of
    /// a protected point — a pending sub-goal (an end-effector position in
    /// phase 0, an object position in phase 1), given as `(x, y)` pairs.
    fn perturb_protecting(&mut self, b: &[f32], protected: &[f32]) -> Perturbation {
        let (candidate, changed) = self.proposal(b);
        let covers = candidate.iter().zip(&changed).any(|(t, &c)| {
            c && protected
                .chunks_exact(2)
                .any(|g| point_box_distance([g[0], g[1]], t) < OBJECT_RADIUS + CLEARANCE)
        });
        if covers {
            self.stats.protected += 1;
            tracing::trace!("pusher: perturbation covering a pending sub-goal reverted");
            return Perturbation::RevertedProtected;
        }
        self.try_apply(&candidate, &changed)
    }
}

impl PusherEnv {
    /// The θ a generator action `b` proposes (Eq. 5 clipping) and which
    /// obstacles it moves.
    fn proposal(&self, b: &[f32]) -> (Vec<Theta>, Vec<bool>) {
        assert_eq!(
            b.len(),
            4 * NEAREST,
            "pusher perturbation has {} dims",
            4 * NEAREST
        );
        let mut candidate = self.ep.theta.clone();
        let mut changed = vec![false; candidate.len()];
        for (j, &i) in self.generator_obstacles().iter().enumerate() {
            if i == usize::MAX {
                continue;
            }
            for k in 0..4 {
                let bj = b[4 * j + k];
                let bj = if bj.is_nan() {
                    0.0
                } else {
                    bj.clamp(-1.0, 1.0)
                };
                let bound = eq5_bound(self.config.eg_beta, k);
                let delta = (bj * table3::STEP[k]).clamp(-bound, bound);
                let mut v = candidate[i][k] + delta;
                if self.config.eg_bound == EgBound::Layout {
                    let centre = self.ep.layout[i][k];
                    v = v.clamp(centre - bound, centre + bound);
                }
                let v = v.clamp(table3::MIN[k], table3::MAX[k]);
                if v != candidate[i][k] {
                    changed[i] = true;
                }
                candidate[i][k] = v;
            }
        }
        (candidate, changed)
    }
}

impl EnvParams for PusherEnv {
    fn param_space(&self) -> &Space {
        &self.param_space
    }

    fn params(&self, out: &mut [f32]) {
        for (o, t) in out.chunks_exact_mut(4).zip(&self.ep.theta) {
            o.copy_from_slice(t);
        }
    }

    fn set_params(&mut self, theta: &[f32]) -> Perturbation {
        assert_eq!(theta.len(), self.param_space.flat_dim(), "pusher θ length");
        let mut flat = theta.to_vec();
        self.param_space.clip(&mut flat);
        let candidate: Vec<Theta> = flat
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        let changed: Vec<bool> = candidate
            .iter()
            .zip(&self.ep.theta)
            .map(|(a, b)| a != b)
            .collect();
        let outcome = self.try_apply(&candidate, &changed);
        if outcome == Perturbation::Accepted {
            // the environment a method set is the one a generator perturbs
            self.ep.layout.clone_from(&self.ep.theta);
        }
        outcome
    }

    /// `[base x, base y, object x, object y, goal x, goal y]` within the
    /// arena (see `task_params.rs`).
    fn task_param_space(&self) -> Option<&Space> {
        Some(crate::task_params::task_param_space())
    }

    fn task_params(&self, out: &mut [f32]) {
        crate::task_params::write_task(&self.ep.task, out);
    }

    /// Rejected (task unchanged, counted in
    /// [`PusherEnv::perturbation_stats`]) when the placement breaks the
    /// suite's rules on the current θ; otherwise the episode is rebuilt with
    /// the new start, object and goal.
    fn set_task_params(&mut self, p: &[f32]) -> Perturbation {
        self.apply_task_params(p)
    }
}
