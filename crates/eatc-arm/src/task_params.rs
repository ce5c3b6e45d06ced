//! The task parameters a curriculum may control besides θ (ALP-GMM "control
//! all", paper Table 11): `[q_0, …, q_{dof−1}, goal x, goal y, goal z]`, the
//! start joint configuration and the goal of the end effector. A placement is
//! valid under the rules of the suite's task generator
//! ([`ArmEnv::task_feasible`]); a valid one restarts the episode from the new
//! start, an invalid one leaves the state unchanged.

use crate::env::ArmEnv;
use crate::state::ArmStepInfo;
use eatc_core::Perturbation;

impl ArmEnv {
    /// Clip `p` into the task-parameter bounds, check the placement
    /// ([`ArmEnv::task_feasible`]) and, when valid, rebuild the episode with
    /// it; otherwise leave the state unchanged.
    pub(crate) fn apply_task_params(&mut self, p: &[f32]) -> Perturbation {
        let n = self.chain.dof();
        assert_eq!(
            p.len(),
            n + 3,
            "set_task_params: p must have {} values (dof + 3)",
            n + 3
        );
        let mut v = p.to_vec();
        self.task_param_space.clip(&mut v);
        let start: Vec<f64> = v[..n].iter().map(|&x| f64::from(x)).collect();
        let goal = [f64::from(v[n]), f64::from(v[n + 1]), f64::from(v[n + 2])];
        let Some((start_ee, goal_q)) = self.task_feasible(&start, goal) else {
            self.counters.infeasible_proposals += 1;
            tracing::trace!(?start, ?goal, "arm: infeasible task placement rejected");
            return Perturbation::RevertedInfeasible;
        };
        let s = &mut self.state;
        s.q.copy_from_slice(&start);
        s.start_q = start;
        s.qdot.fill(0.0);
        s.goal = goal;
        s.goal_q = goal_q;
        s.start_ee = start_ee;
        s.ee = start_ee;
        s.phase = 0;
        s.done = false;
        s.last_step_collided = false;
        self.info = ArmStepInfo {
            collided: false,
            qp: None,
        };
        self.counters.accepted_proposals += 1;
        Perturbation::Accepted
    }

    /// Write the current task parameters into `out`.
    pub(crate) fn write_task_params(&self, out: &mut [f32]) {
        let n = self.chain.dof();
        assert_eq!(
            out.len(),
            n + 3,
            "task_params: out must have {} values (dof + 3)",
            n + 3
        );
        for (o, q) in out.iter_mut().zip(&self.state.start_q) {
            *o = *q as f32;
        }
        for i in 0..3 {
            out[n + i] = self.state.goal[i] as f32;
        }
    }
}
