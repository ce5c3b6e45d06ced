//! POET's building blocks as pure functions: the mutation of θ, the novelty
//! score, the minimal criterion and the `[0, 150]` episode score.

use eatc_core::trainer::EvalEpisode;
use eatc_core::{GoalEnv, Rng};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

/// What the minimal criterion says about a child environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Verdict {
    /// Score below `mc_low`: the parent's agent cannot make progress there.
    TooHard,
    /// Score within `[mc_low, mc_high]`: admissible.
    Pass,
    /// Score above `mc_high`: nothing left to learn.
    TooEasy,
}

/// The minimal criterion on a `[0, 150]` score: `[low, high]` passes.
pub fn minimal_criterion(score: f32, low: f32, high: f32) -> Verdict {
    if score.is_nan() || score < low {
        Verdict::TooHard
    } else if score > high {
        Verdict::TooEasy
    } else {
        Verdict::Pass
    }
}

/// A POET mutation of `parent` inside the box `[low, high]`: every parameter
/// independently moves by `−step_i`, `0` or `+step_i` (uniformly, redrawn
/// until at least one moves), `step_i = step · (high_i − low_i)`, then the
/// result is clipped into the bounds.
pub fn mutate(parent: &[f32], low: &[f32], high: &[f32], step: f32, rng: &mut Rng) -> Vec<f32> {
    assert_eq!(parent.len(), low.len(), "mutate: θ/bounds length mismatch");
    assert_eq!(parent.len(), high.len(), "mutate: θ/bounds length mismatch");
    let mut dirs = vec![0i8; parent.len()];
    if !dirs.is_empty() {
        while dirs.iter().all(|&d| d == 0) {
            for d in dirs.iter_mut() {
                *d = rng.random_range(-1i8..=1);
            }
        }
    }
    parent
        .iter()
        .zip(&dirs)
        .zip(low.iter().zip(high))
        .map(|((&p, &d), (&l, &h))| (p + f32::from(d) * step * (h - l)).clamp(l, h))
        .collect()
}

/// Distance of two θ with every parameter scaled by its range (so that
/// positions and sizes weigh alike); a zero-width range counts as width 1.
pub fn scaled_distance(a: &[f32], b: &[f32], low: &[f32], high: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .zip(low.iter().zip(high))
        .map(|((x, y), (l, h))| {
            let w = if h > l { h - l } else { 1.0 };
            let d = (x - y) / w;
            d * d
        })
        .sum::<f32>()
        .sqrt()
}

/// POET's novelty: the mean [`scaled_distance`] from `theta` to its `k`
/// nearest entries of `archive` (all of them when fewer than `k`); infinite
/// for an empty archive.
pub fn novelty(theta: &[f32], archive: &[Vec<f32>], k: usize, low: &[f32], high: &[f32]) -> f32 {
    if archive.is_empty() {
        return f32::INFINITY;
    }
    let mut d: Vec<f32> = archive
        .iter()
        .map(|a| scaled_distance(theta, a, low, high))
        .collect();
    d.sort_by(f32::total_cmp);
    let k = k.clamp(1, d.len());
    d[..k].iter().sum::<f32>() / k as f32
}

/// The score of one episode on POET's `[0, 150]` scale (the scale of the
/// paper's Table 4 thresholds): 150 when the task is solved, otherwise
/// `150 · (phases completed + progress in the current phase) / phases`, where
/// progress = `1 − d(achieved, target) / d(start, target)` clipped to
/// `[0, 1]` (start and target of the phase as known at reset). Call right
/// after the episode, before any reset.
pub fn episode_score<E: GoalEnv + ?Sized>(env: &E, episode: &EvalEpisode) -> f32 {
    if episode.success {
        return 150.0;
    }
    let phases = env.phases().max(1);
    let done = env.phase().min(phases);
    if done >= phases {
        return 150.0;
    }
    let gd = env.spec().goal.flat_dim();
    let (mut start, mut target, mut achieved) = (vec![0.0; gd], vec![0.0; gd], vec![0.0; gd]);
    env.phase_endpoints(done, &mut start, &mut target);
    env.achieved_goal(&mut achieved);
    let d0 = env
        .goal_distance(&start, &target)
        .max(env.spec().goal_tolerance)
        .max(f32::EPSILON);
    let progress = (1.0 - env.goal_distance(&achieved, &target) / d0).clamp(0.0, 1.0);
    let progress = if progress.is_finite() { progress } else { 0.0 };
    150.0 * (done as f32 + progress) / phases as f32
}
