//! The agent's observation and the environment generator's observation.
//!
//! Agent observation (length [`obs_dim`] = `2·dof + 9 + 4·obstacles`): joint
//! angles, joint velocities as fractions of their limits, end-effector
//! position, goal, goal − end effector, then per obstacle its centre relative
//! to the end effector and its edge length. The trainer appends the current
//! sub-goal.

use crate::chain::Chain;
use crate::state::ArmState;
use crate::theta::PARAMS_PER_OBSTACLE;

/// Length of the agent's observation for a chain of `dof` joints among
/// `obstacles` cubes.
pub(crate) fn obs_dim(dof: usize, obstacles: usize) -> usize {
    2 * dof + 9 + PARAMS_PER_OBSTACLE * obstacles
}

/// Write the agent's observation of state `s` into `obs`.
pub(crate) fn write_obs(chain: &Chain, s: &ArmState, obs: &mut [f32]) {
    assert_eq!(
        obs.len(),
        obs_dim(chain.dof(), s.theta.len() / PARAMS_PER_OBSTACLE),
        "observation buffer has the wrong length"
    );
    let n = chain.dof();
    let mut k = 0;
    let mut put = |v: f64| {
        obs[k] = v as f32;
        k += 1;
    };
    for &q in &s.q {
        put(q);
    }
    for (qd, l) in s.qdot.iter().zip(chain.limits()) {
        put(qd / l.velocity);
    }
    for i in 0..3 {
        put(s.ee[i]);
    }
    for i in 0..3 {
        put(s.goal[i]);
    }
    for i in 0..3 {
        put(s.goal[i] - s.ee[i]);
    }
    for t in s.theta.chunks_exact(PARAMS_PER_OBSTACLE) {
        for i in 0..3 {
            put(t[i] - s.ee[i]);
        }
        put(t[3]);
    }
    debug_assert_eq!(k, 2 * n + 9 + s.theta.len());
}

/// The environment generator's observation: every obstacle relative to the
/// end effector, (Δx, Δy, Δz, s) each.
pub(crate) fn write_perturbation_obs(s: &ArmState, out: &mut [f32]) {
    for (o, t) in out
        .chunks_exact_mut(PARAMS_PER_OBSTACLE)
        .zip(s.theta.chunks_exact(PARAMS_PER_OBSTACLE))
    {
        for i in 0..3 {
            o[i] = (t[i] - s.ee[i]) as f32;
        }
        o[3] = t[3] as f32;
    }
}
