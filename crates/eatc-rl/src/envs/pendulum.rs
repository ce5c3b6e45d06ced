//! Gymnasium's `Pendulum-v1`, exactly: the example and test environment of
//! continuous SAC.
//!
//! Dynamics (Gymnasium 1.x `pendulum.py`): `g = 10`, `m = 1`, `l = 1`,
//! `dt = 0.05`, `max_speed = 8`, `max_torque = 2`;
//! `u = clip(a, −2, 2)`, cost `θ_n² + 0.1 θ̇² + 0.001 u²` with
//! `θ_n = ((θ + π) mod 2π) − π`; `θ̇' = clip(θ̇ + (3g/(2l) sin θ + 3/(m l²) u) dt, ±8)`,
//! `θ' = θ + θ̇' dt`; reward `−cost`; reset `θ ~ U(−π, π)`, `θ̇ ~ U(−1, 1)`;
//! observation `[cos θ, sin θ, θ̇]`; truncation after 200 steps, never a
//! terminal. The physics runs in `f64` like NumPy and is rounded to `f32` at
//! the boundary.
//!
//! As a [`GoalEnv`] it has one phase whose goal space is the normalised angle
//! (target 0, upright); the phase never completes, and the trainer's goal
//! machinery is inert on it.

use eatc_core::{Env, EnvSpec, GoalEnv, Restore, Rng, Space, StepOutcome, SuiteSpec, TaskRef};
use rand::Rng as _;
use std::f64::consts::PI;

const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f64 = 2.0;
const DT: f64 = 0.05;
const G: f64 = 10.0;
const M: f64 = 1.0;
const L: f64 = 1.0;
/// Gymnasium's `TimeLimit` for Pendulum-v1.
pub const PENDULUM_HORIZON: usize = 200;

/// Gymnasium's `angle_normalize`: into `[−π, π)`.
pub fn angle_normalize(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

/// The inverted pendulum swing-up task.
#[derive(Debug, Clone)]
pub struct Pendulum {
    spec: EnvSpec,
    theta: f64,
    theta_dot: f64,
    start_theta: f64,
    steps: usize,
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

impl Pendulum {
    /// A pendulum with the standard 200-step horizon.
    pub fn new() -> Self {
        Pendulum {
            spec: EnvSpec {
                name: "pendulum".into(),
                observation: Space::Box {
                    low: vec![-1.0, -1.0, -MAX_SPEED as f32],
                    high: vec![1.0, 1.0, MAX_SPEED as f32],
                },
                action: Space::uniform_box(1, -MAX_TORQUE as f32, MAX_TORQUE as f32),
                goal: Space::uniform_box(1, -std::f32::consts::PI, std::f32::consts::PI),
                goal_tolerance: 0.1,
                context_dim: 0,
                horizon: PENDULUM_HORIZON,
                subtask_budget: PENDULUM_HORIZON,
                suite: SuiteSpec {
                    train_envs: 1,
                    tasks_per_train_env: 1,
                    test_envs: 1,
                    tasks_per_test_env: 1,
                    heldout_tasks_per_train_env: 1,
                },
            },
            theta: 0.0,
            theta_dot: 0.0,
            start_theta: 0.0,
            steps: 0,
        }
    }

    /// Current `(θ, θ̇)`.
    pub fn state(&self) -> (f64, f64) {
        (self.theta, self.theta_dot)
    }

    /// Set `(θ, θ̇)` directly (tests, and comparison against Gymnasium).
    pub fn set_state(&mut self, theta: f64, theta_dot: f64) {
        self.theta = theta;
        self.theta_dot = theta_dot;
    }
}

impl Env for Pendulum {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, _task: TaskRef, rng: &mut Rng, obs: &mut [f32]) {
        self.theta = rng.random_range(-PI..=PI);
        self.theta_dot = rng.random_range(-1.0..=1.0);
        self.start_theta = self.theta;
        self.steps = 0;
        self.observe(obs);
    }

    fn step(&mut self, action: &[f32], _rng: &mut Rng, obs: &mut [f32]) -> StepOutcome {
        assert_eq!(action.len(), 1, "Pendulum::step: action length");
        let a = f64::from(action[0]);
        let u = if a.is_nan() {
            0.0
        } else {
            a.clamp(-MAX_TORQUE, MAX_TORQUE)
        };
        let (th, thdot) = (self.theta, self.theta_dot);
        let cost = angle_normalize(th).powi(2) + 0.1 * thdot * thdot + 0.001 * u * u;
        let new_thdot = (thdot + (3.0 * G / (2.0 * L) * th.sin() + 3.0 / (M * L * L) * u) * DT)
            .clamp(-MAX_SPEED, MAX_SPEED);
        self.theta = th + new_thdot * DT;
        self.theta_dot = new_thdot;
        self.steps += 1;
        self.observe(obs);
        StepOutcome {
            reward: (-cost) as f32,
            terminated: false,
            truncated: self.steps >= self.spec.horizon,
            success: false,
        }
    }

    fn observe(&self, obs: &mut [f32]) {
        obs[0] = self.theta.cos() as f32;
        obs[1] = self.theta.sin() as f32;
        obs[2] = self.theta_dot as f32;
    }
}

impl GoalEnv for Pendulum {
    fn phases(&self) -> usize {
        1
    }
    fn phase(&self) -> usize {
        0
    }
    fn achieved_goal(&self, out: &mut [f32]) {
        out[0] = angle_normalize(self.theta) as f32;
    }
    fn phase_endpoints(&self, _p: usize, start: &mut [f32], target: &mut [f32]) {
        start[0] = angle_normalize(self.start_theta) as f32;
        target[0] = 0.0;
    }
    fn context(&self, _out: &mut [f32]) {}
}

/// The complete simulator state of a [`Pendulum`]: `(θ, θ̇, θ at reset,
/// steps since reset)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendulumState(pub f64, pub f64, pub f64, pub usize);

impl Restore for Pendulum {
    type State = PendulumState;
    fn save_state(&self) -> PendulumState {
        PendulumState(self.theta, self.theta_dot, self.start_theta, self.steps)
    }
    fn restore_state(&mut self, s: &PendulumState) {
        self.theta = s.0;
        self.theta_dot = s.1;
        self.start_theta = s.2;
        self.steps = s.3;
    }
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
    fn one_step_matches_hand_computed_gymnasium_update() {
        let mut env = Pendulum::new();
        let mut rng = eatc_core::rng_from_seed(0);
        let mut obs = [0.0; 3];
        env.reset(TASK, &mut rng, &mut obs);
        env.set_state(1.0, 0.5);
        let out = env.step(&[3.0], &mut rng, &mut obs); // clipped to 2
        let cost = 1.0 + 0.1 * 0.25 + 0.001 * 4.0;
        assert!((f64::from(out.reward) + cost).abs() < 1e-6);
        let thdot = 0.5 + (15.0 * 1.0f64.sin() + 3.0 * 2.0) * 0.05;
        let th = 1.0 + thdot * 0.05;
        let (t, td) = env.state();
        assert!((t - th).abs() < 1e-12 && (td - thdot).abs() < 1e-12);
        assert!((obs[0] - th.cos() as f32).abs() < 1e-7);
        assert!((obs[2] - thdot as f32).abs() < 1e-7);
        assert!(!out.terminated && !out.truncated);
    }

    #[test]
    fn speed_is_clipped_and_angle_normalised_in_cost() {
        let mut env = Pendulum::new();
        let mut rng = eatc_core::rng_from_seed(0);
        let mut obs = [0.0; 3];
        env.reset(TASK, &mut rng, &mut obs);
        env.set_state(2.0 * PI + 0.1, 7.9);
        let out = env.step(&[2.0], &mut rng, &mut obs);
        assert_eq!(env.state().1, MAX_SPEED);
        let cost = 0.1f64.powi(2) + 0.1 * 7.9 * 7.9 + 0.004;
        assert!((f64::from(out.reward) + cost).abs() < 1e-5);
    }

    #[test]
    fn truncates_at_200_and_never_terminates() {
        let mut env = Pendulum::new();
        let mut rng = eatc_core::rng_from_seed(1);
        let mut obs = [0.0; 3];
        env.reset(TASK, &mut rng, &mut obs);
        for t in 1..=PENDULUM_HORIZON {
            let out = env.step(&[0.3], &mut rng, &mut obs);
            assert!(!out.terminated);
            assert_eq!(out.truncated, t == PENDULUM_HORIZON);
        }
    }

    #[test]
    fn passes_the_conformance_suite() {
        let mut env = Pendulum::new();
        eatc_core::conformance::check_env(&mut env, &Default::default()).unwrap();
        eatc_core::conformance::check_restore(&mut env, &Default::default()).unwrap();
    }
}
