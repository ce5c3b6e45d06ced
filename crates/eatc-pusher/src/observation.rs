//! The agent's observation and the environment generator's observation.
//!
//! Agent observation, `obs_dim(n_rays) = FIXED_DIM + n_rays + 4 · NEAREST`
//! values (33 + 16 + 12 = 61 by default). Positions and relative vectors are
//! divided by `POSITION_SCALE` = 0.5 m (the map's half side), so they lie in
//! [−1, 1] (relative vectors in [−2, 2]):
//!
//! | range | content | scale |
//! |---|---|---|
//! | 0..2 | base position x, y | ÷ 0.5 m |
//! | 2..4 | base velocity | ÷ `base_max_speed` |
//! | 4..8 | sin of the 4 relative joint angles | — |
//! | 8..12 | cos of the 4 relative joint angles | — |
//! | 12..16 | joint velocities | ÷ `joint_max_speed` |
//! | 16..18 | end-effector position | ÷ 0.5 m |
//! | 18..20 | object position | ÷ 0.5 m |
//! | 20..22 | object velocity | ÷ `base_max_speed` |
//! | 22..24 | goal (the final goal, or the pursued push sub-goal: `PusherEnv::observed_goal`) | ÷ 0.5 m |
//! | 24 | phase flag (0: reach the object, 1: push it) | — |
//! | 25..27 | end effector → object (`EE_TO_OBJECT`) | ÷ 0.5 m |
//! | 27..29 | object → goal (`OBJECT_TO_GOAL`) | ÷ 0.5 m |
//! | 29..31 | base → object (`BASE_TO_OBJECT`) | ÷ 0.5 m |
//! | 31..33 | end effector → pre-push point behind the object (`EE_TO_PRE_PUSH`, `crate::push`) | ÷ 0.5 m |
//! | 33..33+R | R range-finder rays from the base centre, angles 2πk/R, distance to the first obstacle or wall | ÷ `ray_range`, clipped to 1 |
//! | 33+R..45+R | the 3 obstacles nearest the base: ((x − base x)/0.5, (y − base y)/0.5, w/0.3, h/0.3), nearest first; zeros when absent | — |
//!
//! The current sub-goal is not part of it: the trainer appends it (EnvSpec).

use crate::geometry::{
    point_box_distance, ray_box, ray_walls, segment_box_distance, table3, Theta, HALF_MAP,
};
use crate::world::Kin;

/// Obstacles sensed individually (and perturbed by the generator).
pub const NEAREST: usize = 3;

/// Positions and relative vectors are divided by this (m): the map's half side.
pub const POSITION_SCALE: f32 = HALF_MAP;
/// Index of the end effector → object vector.
pub const EE_TO_OBJECT: usize = 25;
/// Index of the object → goal vector.
pub const OBJECT_TO_GOAL: usize = 27;
/// Index of the base → object vector.
pub const BASE_TO_OBJECT: usize = 29;
/// Index of the end effector → pre-push point vector.
pub const EE_TO_PRE_PUSH: usize = 31;
/// Values before the rays (everything but rays and nearest obstacles).
pub const FIXED_DIM: usize = 33;

/// Dimension of the agent's observation for `n_rays` rays.
pub const fn obs_dim(n_rays: usize) -> usize {
    FIXED_DIM + n_rays + 4 * NEAREST
}

/// Dimension of the generator's observation.
pub const PERTURBATION_OBS_DIM: usize = 7 + 4 * NEAREST;

/// Indices of the (up to) `NEAREST` obstacles nearest to `p`, nearest first
/// (ties by index); `usize::MAX` where there are fewer obstacles.
pub fn nearest_obstacles(p: [f32; 2], theta: &[Theta]) -> [usize; NEAREST] {
    nearest_by(theta, |t| point_box_distance(p, t))
}

/// Indices of the (up to) `NEAREST` obstacles nearest to the segment `a`–`b`
/// (0 for a box the segment crosses), nearest first, ties by index;
/// `usize::MAX` where there are fewer obstacles.
pub fn nearest_to_segment(a: [f32; 2], b: [f32; 2], theta: &[Theta]) -> [usize; NEAREST] {
    nearest_by(theta, |t| segment_box_distance(a, b, t))
}

/// The `NEAREST` obstacles of smallest `distance`, smallest first.
fn nearest_by(theta: &[Theta], distance: impl Fn(&Theta) -> f32) -> [usize; NEAREST] {
    let mut best = [(f32::INFINITY, usize::MAX); NEAREST];
    for (i, t) in theta.iter().enumerate() {
        let d = distance(t);
        let mut slot = (d, i);
        for b in best.iter_mut() {
            if slot.0 < b.0 {
                std::mem::swap(b, &mut slot);
            }
        }
    }
    best.map(|(_, i)| i)
}

/// Precomputed ray directions.
#[derive(Debug, Clone)]
pub struct Rays {
    dirs: Vec<[f32; 2]>,
    range: f32,
}

impl Rays {
    /// `n` rays of range `range`.
    pub fn new(n: usize, range: f32) -> Self {
        let dirs = (0..n)
            .map(|k| {
                let a = std::f32::consts::TAU * k as f32 / n as f32;
                [a.cos(), a.sin()]
            })
            .collect();
        Rays { dirs, range }
    }

    /// Write the normalised readings from `o` into `out`.
    pub fn cast(&self, o: [f32; 2], theta: &[Theta], out: &mut [f32]) {
        // only obstacles whose box can be within range matter
        let inv = 1.0 / self.range;
        for (d, slot) in self.dirs.iter().zip(out.iter_mut()) {
            let mut s = ray_walls(o, *d).min(self.range);
            for t in theta {
                if let Some(hit) = ray_box(o, *d, t) {
                    s = s.min(hit);
                }
            }
            *slot = s * inv;
        }
    }
}

/// Write the agent's observation.
pub(crate) fn write_obs(
    k: &Kin,
    goal: [f32; 2],
    phase: usize,
    theta: &[Theta],
    rays: &Rays,
    scales: [f32; 2],
    out: &mut [f32],
) {
    let [inv_v, inv_w] = [1.0 / scales[0], 1.0 / scales[1]];
    let inv_p = 1.0 / POSITION_SCALE;
    let rel = |from: [f32; 2], to: [f32; 2]| [(to[0] - from[0]) * inv_p, (to[1] - from[1]) * inv_p];
    out[0] = k.base[0] * inv_p;
    out[1] = k.base[1] * inv_p;
    out[2] = k.base_vel[0] * inv_v;
    out[3] = k.base_vel[1] * inv_v;
    for i in 0..4 {
        let (s, c) = k.q[i].sin_cos();
        out[4 + i] = s;
        out[8 + i] = c;
        out[12 + i] = k.qd[i] * inv_w;
    }
    out[16] = k.ee[0] * inv_p;
    out[17] = k.ee[1] * inv_p;
    out[18] = k.object[0] * inv_p;
    out[19] = k.object[1] * inv_p;
    out[20] = k.object_vel[0] * inv_v;
    out[21] = k.object_vel[1] * inv_v;
    out[22] = goal[0] * inv_p;
    out[23] = goal[1] * inv_p;
    out[24] = phase.min(1) as f32;
    let pre = crate::push::pre_push_point(k.object, goal);
    out[EE_TO_OBJECT..EE_TO_OBJECT + 2].copy_from_slice(&rel(k.ee, k.object));
    out[OBJECT_TO_GOAL..OBJECT_TO_GOAL + 2].copy_from_slice(&rel(k.object, goal));
    out[BASE_TO_OBJECT..BASE_TO_OBJECT + 2].copy_from_slice(&rel(k.base, k.object));
    out[EE_TO_PRE_PUSH..EE_TO_PRE_PUSH + 2].copy_from_slice(&rel(k.ee, pre));
    let n_rays = out.len() - FIXED_DIM - 4 * NEAREST;
    rays.cast(k.base, theta, &mut out[FIXED_DIM..FIXED_DIM + n_rays]);
    let near = nearest_obstacles(k.base, theta);
    let tail = &mut out[FIXED_DIM + n_rays..];
    for (j, &i) in near.iter().enumerate() {
        let o = &mut tail[4 * j..4 * j + 4];
        if i == usize::MAX {
            o.fill(0.0);
        } else {
            let t = &theta[i];
            let r = rel(k.base, [t[0], t[1]]);
            o.copy_from_slice(&[r[0], r[1], t[2] / table3::MAX[2], t[3] / table3::MAX[3]]);
        }
    }
}

/// Normalise θ into roughly [−1, 1] (x, y ÷ 0.5; w, h ÷ Table 3's maximum).
pub fn normalise_theta(t: &Theta) -> [f32; 4] {
    [
        t[0] / HALF_MAP,
        t[1] / HALF_MAP,
        t[2] / table3::MAX[2],
        t[3] / table3::MAX[3],
    ]
}

/// Write the generator's observation: base, object, goal (metres), phase flag,
/// then the normalised θ of the obstacles `near` the generator moves (the
/// order of the perturbation's rows; zeros when absent).
pub(crate) fn write_perturbation_obs(
    k: &Kin,
    goal: [f32; 2],
    phase: usize,
    theta: &[Theta],
    near: &[usize; NEAREST],
    out: &mut [f32],
) {
    out[..7].copy_from_slice(&[
        k.base[0],
        k.base[1],
        k.object[0],
        k.object[1],
        goal[0],
        goal[1],
        phase.min(1) as f32,
    ]);
    for (j, &i) in near.iter().enumerate() {
        let o = &mut out[7 + 4 * j..11 + 4 * j];
        if i == usize::MAX {
            o.fill(0.0);
        } else {
            o.copy_from_slice(&normalise_theta(&theta[i]));
        }
    }
}
