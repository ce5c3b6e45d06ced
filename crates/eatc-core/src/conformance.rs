//! A conformance suite every environment runs in its tests (in the spirit of
//! Stable-Baselines3's `check_env`): spaces, NaNs, reset determinism, horizon
//! truncation, goal/phase consistency, save/restore round-trip and perturbation
//! round-trip.
//!
//! ```
//! use eatc_core::conformance::{check_env, check_perturbable, check_restore};
//! let mut env = eatc_core::testing::PointEnv::new(3);
//! check_env(&mut env, &Default::default()).unwrap();
//! check_restore(&mut env, &Default::default()).unwrap();
//! check_perturbable(&mut env, &Default::default()).unwrap();
//! ```

use crate::{rng_from_seed, GoalEnv, Perturbable, Perturbation, Restore, Space, Split};
use rand::Rng as _;

/// Settings of the conformance checks.
#[derive(Debug, Clone)]
pub struct CheckConfig {
    /// Tasks tried per split.
    pub tasks: usize,
    /// Random-action steps per task (capped at the horizon + 1).
    pub steps: usize,
    /// Seed of the checks.
    pub seed: u64,
}

impl Default for CheckConfig {
    fn default() -> Self {
        CheckConfig {
            tasks: 4,
            steps: 200,
            seed: 7,
        }
    }
}

/// A violated environment contract.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConformanceError {
    /// The spec is inconsistent.
    #[error("spec of `{env}`: {what}")]
    Spec {
        /// Environment name.
        env: String,
        /// What is wrong.
        what: String,
    },
    /// A value that must be finite was not.
    #[error("`{env}`: non-finite {what} at step {step}")]
    NonFinite {
        /// Environment name.
        env: String,
        /// Which value.
        what: &'static str,
        /// Step index.
        step: usize,
    },
    /// Two runs that must be identical differed.
    #[error("`{env}`: not deterministic: {what}")]
    Nondeterministic {
        /// Environment name.
        env: String,
        /// What differed.
        what: String,
    },
    /// Another contract violation.
    #[error("`{env}`: {what}")]
    Contract {
        /// Environment name.
        env: String,
        /// What is wrong.
        what: String,
    },
}

fn all_finite(x: &[f32]) -> bool {
    x.iter().all(|v| v.is_finite())
}

fn random_action(space: &Space, rng: &mut crate::Rng, out: &mut [f32]) {
    space.sample(rng, out);
}

/// One random rollout; returns the concatenated observations and rewards.
fn rollout<E: GoalEnv>(
    env: &mut E,
    task: crate::TaskRef,
    seed: u64,
    steps: usize,
) -> Result<Vec<f32>, ConformanceError> {
    let spec = env.spec().clone();
    let name = spec.name.clone();
    let mut rng = rng_from_seed(seed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    let mut goal = vec![0.0; spec.goal.flat_dim()];
    let mut trace = Vec::new();
    env.reset(task, &mut rng, &mut obs);
    if !all_finite(&obs) {
        return Err(ConformanceError::NonFinite {
            env: name,
            what: "reset observation",
            step: 0,
        });
    }
    trace.extend_from_slice(&obs);
    let steps = steps.min(spec.horizon + 1);
    for step in 0..steps {
        random_action(&spec.action, &mut rng, &mut act);
        let out = env.step(&act, &mut rng, &mut obs);
        let nonfinite = |what| ConformanceError::NonFinite {
            env: name.clone(),
            what,
            step,
        };
        if !all_finite(&obs) {
            return Err(nonfinite("observation"));
        }
        if !out.reward.is_finite() {
            return Err(nonfinite("reward"));
        }
        env.achieved_goal(&mut goal);
        if !all_finite(&goal) {
            return Err(nonfinite("achieved goal"));
        }
        if env.phase() > env.phases() {
            return Err(ConformanceError::Contract {
                env: name,
                what: format!("phase {} > phases {}", env.phase(), env.phases()),
            });
        }
        if out.success && (!out.terminated || env.phase() != env.phases()) {
            return Err(ConformanceError::Contract {
                env: name,
                what: format!(
                    "success at step {step} but terminated={} phase={}/{}",
                    out.terminated,
                    env.phase(),
                    env.phases()
                ),
            });
        }
        trace.extend_from_slice(&obs);
        trace.push(out.reward);
        if out.terminated || out.truncated {
            return Ok(trace);
        }
        if step + 1 > spec.horizon {
            return Err(ConformanceError::Contract {
                env: name,
                what: format!("no truncation after the horizon of {} steps", spec.horizon),
            });
        }
    }
    Ok(trace)
}

/// Spec consistency, finiteness, determinism, phases and truncation.
pub fn check_env<E: GoalEnv>(env: &mut E, cfg: &CheckConfig) -> Result<(), ConformanceError> {
    let spec = env.spec().clone();
    let bad = |what: String| ConformanceError::Spec {
        env: spec.name.clone(),
        what,
    };
    if spec.observation.flat_dim() == 0 {
        return Err(bad("empty observation space".into()));
    }
    if let Space::Box { low, high } = &spec.action {
        if !(all_finite(low) && all_finite(high)) {
            return Err(bad("action box bounds must be finite".into()));
        }
    }
    match &spec.goal {
        Space::Box { low, high } if all_finite(low) && all_finite(high) => {}
        _ => return Err(bad("goal space must be a box with finite bounds".into())),
    }
    if spec.goal_tolerance.is_nan() || spec.goal_tolerance <= 0.0 {
        return Err(bad(format!(
            "goal tolerance {} must be > 0",
            spec.goal_tolerance
        )));
    }
    if spec.horizon == 0 || spec.subtask_budget == 0 {
        return Err(bad("horizon and subtask budget must be > 0".into()));
    }
    for split in [Split::Train, Split::HeldOutEnv, Split::HeldOutTask] {
        if spec.suite.len(split) == 0 {
            return Err(bad(format!("split {split:?} is empty")));
        }
    }
    let gd = spec.goal.flat_dim();
    let mut ctx = vec![0.0; spec.context_dim];
    let (mut a, mut b) = (vec![0.0; gd], vec![0.0; gd]);
    for split in [Split::Train, Split::HeldOutEnv, Split::HeldOutTask] {
        let n = spec.suite.len(split);
        for i in 0..cfg.tasks.min(n) {
            // spread the tried tasks over the split
            let task = spec.suite.task(split, (i * n) / cfg.tasks.min(n).max(1));
            let seed = cfg.seed.wrapping_add(i as u64);
            let first = rollout(env, task, seed, cfg.steps)?;
            let second = rollout(env, task, seed, cfg.steps)?;
            if first != second {
                return Err(ConformanceError::Nondeterministic {
                    env: spec.name.clone(),
                    what: format!("two rollouts of {task:?} with seed {seed} differ"),
                });
            }
            let mut rng = rng_from_seed(seed);
            let mut obs = vec![0.0; spec.observation.flat_dim()];
            env.reset(task, &mut rng, &mut obs);
            if env.phases() == 0 || env.phase() != 0 {
                return Err(ConformanceError::Contract {
                    env: spec.name.clone(),
                    what: format!(
                        "after reset phase {}/{} (want 0 of >= 1)",
                        env.phase(),
                        env.phases()
                    ),
                });
            }
            env.context(&mut ctx);
            if !all_finite(&ctx) {
                return Err(ConformanceError::NonFinite {
                    env: spec.name.clone(),
                    what: "context",
                    step: 0,
                });
            }
            for p in 0..env.phases() {
                env.phase_endpoints(p, &mut a, &mut b);
                if !(all_finite(&a) && all_finite(&b)) {
                    return Err(ConformanceError::NonFinite {
                        env: spec.name.clone(),
                        what: "phase endpoint",
                        step: p,
                    });
                }
            }
            let mut o2 = vec![0.0; obs.len()];
            env.observe(&mut o2);
            if o2 != obs {
                return Err(ConformanceError::Contract {
                    env: spec.name.clone(),
                    what: "observe() after reset differs from reset's observation".into(),
                });
            }
        }
    }
    Ok(())
}

/// Save → step → restore → step reproduces the same trajectory.
pub fn check_restore<E: GoalEnv + Restore>(
    env: &mut E,
    cfg: &CheckConfig,
) -> Result<(), ConformanceError> {
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(cfg.seed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    env.reset(spec.suite.task(Split::Train, 0), &mut rng, &mut obs);
    for _ in 0..cfg.steps.min(spec.horizon) / 4 {
        random_action(&spec.action, &mut rng, &mut act);
        let o = env.step(&act, &mut rng, &mut obs);
        if o.terminated || o.truncated {
            break;
        }
    }
    let saved = env.save_state();
    let run = |env: &mut E, rng: &mut crate::Rng| {
        let mut trace = Vec::new();
        let mut obs = vec![0.0; spec.observation.flat_dim()];
        let mut act = vec![0.0; spec.action.flat_dim()];
        env.observe(&mut obs);
        trace.extend_from_slice(&obs);
        for _ in 0..cfg.steps.min(spec.horizon) / 2 {
            random_action(&spec.action, rng, &mut act);
            let o = env.step(&act, rng, &mut obs);
            trace.extend_from_slice(&obs);
            trace.push(o.reward);
            if o.terminated || o.truncated {
                break;
            }
        }
        trace
    };
    let mut r1 = rng.clone();
    let first = run(env, &mut r1);
    env.restore_state(&saved);
    let mut r2 = rng.clone();
    let second = run(env, &mut r2);
    if first != second {
        return Err(ConformanceError::Nondeterministic {
            env: spec.name,
            what: "trajectory after restore_state differs from the original".into(),
        });
    }
    Ok(())
}

/// Random perturbations: observation dims, finiteness, and a reverted proposal
/// leaves the environment exactly as it was.
pub fn check_perturbable<E: Perturbable + Restore>(
    env: &mut E,
    cfg: &CheckConfig,
) -> Result<(), ConformanceError>
where
    E::State: PartialEq,
{
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(cfg.seed ^ 0x5eed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let pspace = env.perturbation_space().clone();
    let mut b = vec![0.0; pspace.flat_dim()];
    let mut pobs = vec![0.0; env.perturbation_obs_dim()];
    let mut accepted = 0usize;
    for i in 0..cfg.tasks.max(1) {
        let n = spec.suite.len(Split::Train);
        env.reset(
            spec.suite.task(Split::Train, (i * 7919) % n),
            &mut rng,
            &mut obs,
        );
        for step in 0..cfg.steps.min(100) {
            // proposals well outside the space must be clipped, not rejected
            pspace.sample(&mut rng, &mut b);
            if rng.random_bool(0.2) {
                b.iter_mut().for_each(|v| *v *= 10.0);
            }
            let before = env.save_state();
            match env.perturb(&b) {
                Perturbation::Accepted => accepted += 1,
                Perturbation::RevertedInfeasible | Perturbation::RevertedProtected => {
                    if env.save_state() != before {
                        return Err(ConformanceError::Contract {
                            env: spec.name.clone(),
                            what: format!("reverted perturbation at step {step} changed the state"),
                        });
                    }
                }
            }
            env.perturbation_obs(&mut pobs);
            env.observe(&mut obs);
            if !(all_finite(&pobs) && all_finite(&obs)) {
                return Err(ConformanceError::NonFinite {
                    env: spec.name.clone(),
                    what: "observation after perturbation",
                    step,
                });
            }
        }
    }
    if accepted == 0 {
        return Err(ConformanceError::Contract {
            env: spec.name,
            what: "no random perturbation was ever accepted".into(),
        });
    }
    Ok(())
}

/// What [`check_collisions`] saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CollisionStats {
    /// Episodes rolled out.
    pub episodes: usize,
    /// Episodes that ended (terminated) in a collision by the witness.
    pub collision_ends: usize,
    /// Steps the witness reported a collision on.
    pub collision_steps: usize,
}

/// [`GoalEnv::collided`] agrees with the simulator's own collision test.
///
/// `in_collision` is that test, independent of `collided()` (the arm's
/// geometric check of its current configuration, say). Over random-action
/// episodes of the training tasks, after every step: a step the witness
/// says collided must have `collided() == true`, and `collided()` must not
/// report a collision the witness does not see. A simulator that ends
/// episodes in collision but keeps the default `collided()` (always
/// `false`) fails here — its collision-rate metric would read 0.
///
/// The returned counts let the caller assert the check was exercised
/// (`collision_ends > 0`): random actions that never collide prove nothing.
pub fn check_collisions<E: GoalEnv>(
    env: &mut E,
    cfg: &CheckConfig,
    mut in_collision: impl FnMut(&E) -> bool,
) -> Result<CollisionStats, ConformanceError> {
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(cfg.seed ^ 0xc011_1de5);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    let mut stats = CollisionStats::default();
    let n = spec.suite.len(Split::Train);
    for i in 0..cfg.tasks.max(1) {
        env.reset(
            spec.suite.task(Split::Train, (i * 7919) % n),
            &mut rng,
            &mut obs,
        );
        stats.episodes += 1;
        for step in 0..cfg.steps.min(spec.horizon + 1) {
            random_action(&spec.action, &mut rng, &mut act);
            let out = env.step(&act, &mut rng, &mut obs);
            let (witness, said) = (in_collision(env), env.collided());
            if witness != said {
                return Err(ConformanceError::Contract {
                    env: spec.name.clone(),
                    what: format!(
                        "episode {i}, step {step}: the simulator's collision test says {witness} \
                         but collided() says {said}{}",
                        if witness && out.terminated {
                            " although the episode ended in that collision \
                             (does the simulator override GoalEnv::collided?)"
                        } else {
                            ""
                        }
                    ),
                });
            }
            stats.collision_steps += usize::from(witness);
            if out.terminated || out.truncated {
                stats.collision_ends += usize::from(witness && out.terminated);
                break;
            }
        }
    }
    Ok(stats)
}

#[cfg(test)]
mod collision_tests {
    use super::*;
    use crate::testing::PointEnv;
    use crate::{Env, EnvSpec, Rng, StepOutcome, TaskRef};

    /// The point environment with walls near the left and bottom edges that
    /// end the episode on contact; `honest` decides whether `collided()`
    /// reports it (the arm's bug was the default `false`).
    struct Walled {
        inner: PointEnv,
        hit: bool,
        honest: bool,
    }

    impl Env for Walled {
        fn spec(&self) -> &EnvSpec {
            self.inner.spec()
        }
        fn reset(&mut self, task: TaskRef, rng: &mut Rng, obs: &mut [f32]) {
            self.hit = false;
            self.inner.reset(task, rng, obs);
        }
        fn step(&mut self, action: &[f32], rng: &mut Rng, obs: &mut [f32]) -> StepOutcome {
            let mut out = self.inner.step(action, rng, obs);
            let mut p = [0.0; 2];
            self.inner.achieved_goal(&mut p);
            self.hit = p[0] < 0.08 || p[1] < 0.08;
            out.terminated |= self.hit;
            out
        }
        fn observe(&self, obs: &mut [f32]) {
            self.inner.observe(obs);
        }
    }

    impl GoalEnv for Walled {
        fn phases(&self) -> usize {
            self.inner.phases()
        }
        fn phase(&self) -> usize {
            self.inner.phase()
        }
        fn achieved_goal(&self, out: &mut [f32]) {
            self.inner.achieved_goal(out);
        }
        fn phase_endpoints(&self, p: usize, start: &mut [f32], target: &mut [f32]) {
            self.inner.phase_endpoints(p, start, target);
        }
        fn context(&self, out: &mut [f32]) {
            self.inner.context(out);
        }
        fn collided(&self) -> bool {
            self.honest && self.hit
        }
    }

    fn walled(honest: bool) -> Walled {
        Walled {
            inner: PointEnv::new(1),
            hit: false,
            honest,
        }
    }

    #[test]
    fn a_simulator_that_ends_in_collision_must_say_so() {
        let cfg = CheckConfig::default();
        let stats = check_collisions(&mut walled(true), &cfg, |e| e.hit).unwrap();
        assert!(stats.collision_ends > 0, "{stats:?}");
        let e = check_collisions(&mut walled(false), &cfg, |e| e.hit).unwrap_err();
        assert!(e.to_string().contains("override GoalEnv::collided"), "{e}");
        // and collided() may not invent collisions
        let e = check_collisions(&mut walled(true), &cfg, |_| false).unwrap_err();
        assert!(e.to_string().contains("collided() says true"), "{e}");
    }
}
