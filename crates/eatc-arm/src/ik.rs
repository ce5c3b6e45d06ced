//! Position IK: iterate the differential-IK QP toward a target point.
//!
//! Each iteration is one QP of [`DiffIk`] with a virtual step `dt = 1`, the
//! desired tip motion equal to the whole remaining error, a per-iteration
//! joint-step cap (a trust region) as the "velocity" bound and the true joint
//! position limits, so every iterate stays inside the limits. Attempts that
//! stall restart from random in-limit configurations drawn from the caller's RNG.

use crate::chain::{Chain, JointLimits};
use crate::diffik::{DiffIk, DiffIkConfig};
use crate::pose::Iso;
use crate::ArmError;
use eatc_core::Rng;
use glam::DVec3;
use rand::Rng as _;

/// Settings of the position IK.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IkConfig {
    /// Converged when the tip is within this distance of the target (m; default 1e-4).
    pub tolerance: f64,
    /// Iterations per attempt (default 60).
    pub max_iters: usize,
    /// Attempts (the first from the seed configuration, the rest random; default 20).
    pub attempts: usize,
    /// Largest joint step per iteration (rad or m; default 0.3).
    pub max_step: f64,
    /// Damping λ of the QP (default 1e-4).
    pub damping: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        IkConfig {
            tolerance: 1e-4,
            max_iters: 60,
            attempts: 20,
            max_step: 0.3,
            damping: 1e-4,
        }
    }
}

/// The result of a position-IK query.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// The best joint vector found (inside the limits).
    pub q: Vec<f64>,
    /// Distance from its tip to the target (m).
    pub residual: f64,
    /// Whether `residual <= tolerance` and the solution was accepted.
    pub converged: bool,
    /// QP iterations used over all attempts.
    pub iterations: usize,
    /// Attempts used.
    pub attempts: usize,
}

/// A reusable position-IK solver for one chain.
#[derive(Debug)]
pub struct PositionIk {
    cfg: IkConfig,
    qp: DiffIk,
    limits: Vec<JointLimits>,
    frames: Vec<Iso>,
    jac: Vec<f64>,
    q: Vec<f64>,
    qdot: Vec<f64>,
    zeros: Vec<f64>,
}

impl PositionIk {
    /// Set up for `chain`.
    pub fn new(chain: &Chain, cfg: IkConfig) -> Result<PositionIk, ArmError> {
        if !(cfg.tolerance > 0.0 && cfg.max_step > 0.0 && cfg.attempts > 0 && cfg.max_iters > 0) {
            return Err(ArmError::Config {
                field: "ik",
                value: format!("{cfg:?}"),
                reason: "tolerance, max_step, attempts and max_iters must be > 0",
            });
        }
        let qp = DiffIk::new(
            chain.dof(),
            DiffIkConfig {
                damping: cfg.damping,
                rest_weight: 0.0,
                rest_gain: 0.0,
                max_iter: 50,
            },
        )?;
        let limits = chain
            .limits()
            .iter()
            .map(|l| JointLimits {
                velocity: cfg.max_step,
                ..*l
            })
            .collect();
        let (frames, jac) = chain.buffers();
        let n = chain.dof();
        Ok(PositionIk {
            cfg,
            qp,
            limits,
            frames,
            jac,
            q: vec![0.0; n],
            qdot: vec![0.0; n],
            zeros: vec![0.0; n],
        })
    }

    /// The settings.
    pub fn config(&self) -> &IkConfig {
        &self.cfg
    }

    /// Solve for the tip at `target`, starting from `seed` (clamped into the
    /// limits). `accept` may reject a converged solution (e.g. one in
    /// collision); the search then restarts. Returns the best solution found.
    pub fn solve(
        &mut self,
        chain: &Chain,
        target: DVec3,
        seed: &[f64],
        rng: &mut Rng,
        mut accept: impl FnMut(&[f64]) -> bool,
    ) -> IkSolution {
        let n = chain.dof();
        assert_eq!(
            seed.len(),
            n,
            "PositionIk::solve: seed has the wrong length"
        );
        let mut best = IkSolution {
            q: seed.to_vec(),
            residual: f64::INFINITY,
            converged: false,
            iterations: 0,
            attempts: 0,
        };
        chain.clamp_to_limits(&mut best.q);
        let mut iterations = 0;
        for attempt in 0..self.cfg.attempts {
            if attempt == 0 {
                self.q.copy_from_slice(seed);
                chain.clamp_to_limits(&mut self.q);
            } else {
                for (v, l) in self.q.iter_mut().zip(chain.limits()) {
                    let (lo, hi) = l.sample_range();
                    *v = if hi > lo {
                        rng.random_range(lo..=hi)
                    } else {
                        lo
                    };
                }
            }
            let mut residual = f64::INFINITY;
            for _ in 0..self.cfg.max_iters {
                chain.forward(&self.q, &mut self.frames);
                let err = target - self.frames[self.frames.len() - 1].translation;
                residual = err.length();
                if residual <= self.cfg.tolerance {
                    break;
                }
                chain.jacobian(&self.frames, &mut self.jac);
                iterations += 1;
                let info = self.qp.solve(
                    &self.jac,
                    err.to_array(),
                    &self.q,
                    &self.zeros,
                    &self.limits,
                    1.0,
                    0.0,
                    &mut self.qdot,
                );
                if !info.solved {
                    break;
                }
                for (qi, d) in self.q.iter_mut().zip(&self.qdot) {
                    *qi += d;
                }
                chain.clamp_to_limits(&mut self.q);
            }
            if residual > self.cfg.tolerance {
                chain.forward(&self.q, &mut self.frames);
                residual = (target - self.frames[self.frames.len() - 1].translation).length();
            }
            let converged = residual <= self.cfg.tolerance;
            let ok = converged && accept(&self.q);
            if ok || (!best.converged && residual < best.residual) {
                best.q.copy_from_slice(&self.q);
                best.residual = residual;
                best.converged = ok;
            }
            best.attempts = attempt + 1;
            if ok {
                break;
            }
        }
        best.iterations = iterations;
        best
    }
}
