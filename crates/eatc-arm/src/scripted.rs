//! A scripted controller that solves arm tasks through the agent's own action
//! interface (Cartesian end-effector velocity): it follows the joint-space
//! RRT-Connect path of the feasibility check in Cartesian space.
//!
//! It proves a task solvable by the interface a learner has — the feasibility
//! check connects joint configurations, but the agent commands only the
//! end-effector velocity, and the differential-IK QP chooses the null-space
//! motion itself, so a joint-space path is not necessarily followable.
//!
//! The controller:
//! 1. plans with RRT-Connect from the current configuration to the stored goal
//!    configuration, shortcuts the path (random pairs of waypoints joined when
//!    the straight joint-space segment is collision-free) and densifies it to
//!    `waypoint_resolution` rad;
//! 2. maps every configuration to its end-effector position by forward
//!    kinematics: the Cartesian waypoints, the last one the goal;
//! 3. each step, skips waypoints already within `advance_radius` of the end
//!    effector and commands the P-control velocity
//!    `(w − p_ee) / (max_ee_speed · dt)`, norm-clipped to 1, toward the next;
//! 4. looks one step ahead on a saved state ([`Restore`]): an action whose
//!    step would collide is not taken; it re-plans from the current
//!    configuration (new seed) and, when the new plan's action collides too,
//!    takes the first collision-free of a few escape directions (away from the
//!    nearest cube first); it also re-plans after `stuck_steps` steps without
//!    passing a waypoint.
//!
//! Everything is deterministic given the environment state and the seed.

use crate::collision::Obstacle;
use crate::env::ArmEnv;
use crate::pose::Iso;
use crate::ActionMode;
use eatc_core::{rng_from_seed, Env, Restore, Rng, StepOutcome};
use glam::DVec3;
use rand::Rng as _;

/// Settings of the [`RrtFollower`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedConfig {
    /// Shortcut attempts on each RRT path (default 60).
    pub shortcut_iters: usize,
    /// Joint-space spacing of the densified path (rad, largest joint; default 0.05).
    pub waypoint_resolution: f64,
    /// A waypoint this near the end effector counts as passed (m; default 0.02).
    pub advance_radius: f64,
    /// Re-plan after this many steps without passing a waypoint (default 15).
    pub stuck_steps: usize,
    /// Re-plans per episode before the controller keeps its current path (default 12).
    pub max_replans: usize,
}

impl Default for ScriptedConfig {
    fn default() -> Self {
        ScriptedConfig {
            shortcut_iters: 60,
            waypoint_resolution: 0.05,
            advance_radius: 0.02,
            stuck_steps: 15,
            max_replans: 12,
        }
    }
}

/// What a scripted episode did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedOutcome {
    /// The task was solved.
    pub success: bool,
    /// The episode ended in a collision (only when every candidate action of
    /// a step collided).
    pub collided: bool,
    /// Steps taken.
    pub steps: usize,
    /// RRT plans made (the first included).
    pub plans: usize,
    /// Closest approach of the end effector to the goal (m).
    pub closest: f64,
    /// Sum of the environment rewards.
    pub ret: f64,
}

/// The RRT-following Cartesian controller (see the module docs).
#[derive(Debug, Clone)]
pub struct RrtFollower {
    cfg: ScriptedConfig,
    frames: Vec<Iso>,
    waypoints: Vec<DVec3>,
    idx: usize,
    since_advance: usize,
    plans: usize,
    rng: Rng,
}

impl RrtFollower {
    /// A controller for `env`'s chain; `seed` drives the RRT and shortcut samples.
    pub fn new(env: &ArmEnv, cfg: ScriptedConfig, seed: u64) -> RrtFollower {
        let (frames, _) = env.chain().buffers();
        RrtFollower {
            cfg,
            frames,
            waypoints: Vec::new(),
            idx: 0,
            since_advance: 0,
            plans: 0,
            rng: rng_from_seed(seed),
        }
    }

    fn tip(&mut self, env: &ArmEnv, q: &[f64]) -> DVec3 {
        env.chain().forward(q, &mut self.frames);
        self.frames[self.frames.len() - 1].translation
    }

    fn edge_free(env: &mut ArmEnv, a: &[f64], b: &[f64], res: f64, buf: &mut [f64]) -> bool {
        let span = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let n = ((span / res).ceil() as usize).max(1);
        (1..=n).all(|s| {
            let t = s as f64 / n as f64;
            for ((o, x), y) in buf.iter_mut().zip(a).zip(b) {
                *o = x + t * (y - x);
            }
            env.config_is_free(buf)
        })
    }

    /// Plan from the current configuration to the goal configuration and
    /// rebuild the Cartesian waypoints. Returns whether a path was found (the
    /// old waypoints are kept otherwise).
    fn replan(&mut self, env: &mut ArmEnv) -> bool {
        self.plans += 1;
        let q = env.state().q.clone();
        let goal_q = env.state().goal_q.clone();
        let obstacles: Vec<Obstacle> = env.obstacles().to_vec();
        let seed = self.rng.random();
        let Some(mut path) = env.plan(&q, &goal_q, &obstacles, seed).path else {
            return false;
        };
        let res = env.config().feasibility.resolution;
        let mut buf = vec![0.0; q.len()];
        for _ in 0..self.cfg.shortcut_iters {
            if path.len() <= 2 {
                break;
            }
            let i = self.rng.random_range(0..path.len() - 2);
            let j = self.rng.random_range(i + 2..path.len());
            if Self::edge_free(env, &path[i], &path[j], res, &mut buf) {
                path.drain(i + 1..j);
            }
        }
        self.waypoints.clear();
        let first = self.tip(env, &path[0]);
        self.waypoints.push(first);
        for w in path.windows(2) {
            let span = w[0]
                .iter()
                .zip(&w[1])
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            let n = ((span / self.cfg.waypoint_resolution).ceil() as usize).max(1);
            for s in 1..=n {
                let t = s as f64 / n as f64;
                for ((o, x), y) in buf.iter_mut().zip(&w[0]).zip(&w[1]) {
                    *o = x + t * (y - x);
                }
                let p = self.tip(env, &buf);
                self.waypoints.push(p);
            }
        }
        // the goal point itself (the IK solution is within 0.1 mm of it)
        let last = self.waypoints.len() - 1;
        self.waypoints[last] = DVec3::from_array(env.state().goal);
        self.idx = 0;
        self.since_advance = 0;
        true
    }

    /// Forget the plan (call after a reset; [`RrtFollower::act`] plans anew).
    pub fn reset(&mut self) {
        self.waypoints.clear();
        self.idx = 0;
        self.since_advance = 0;
        self.plans = 0;
    }

    fn p_action(env: &ArmEnv, from: DVec3, to: DVec3) -> [f32; 3] {
        let c = env.config();
        let v = (to - from) / (c.max_ee_speed * c.control_period);
        let v = if v.length() > 1.0 { v / v.length() } else { v };
        [v.x as f32, v.y as f32, v.z as f32]
    }

    fn target_action(&mut self, env: &ArmEnv) -> [f32; 3] {
        let ee = DVec3::from_array(env.state().ee);
        let last = self.waypoints.len() - 1;
        let start = self.idx;
        while self.idx < last && (self.waypoints[self.idx] - ee).length() < self.cfg.advance_radius
        {
            self.idx += 1;
        }
        if self.idx > start {
            self.since_advance = 0;
        } else {
            self.since_advance += 1;
        }
        Self::p_action(env, ee, self.waypoints[self.idx])
    }

    /// Whether stepping `a` from the current state collides (the state is restored).
    fn collides(env: &mut ArmEnv, a: &[f32; 3], rng: &mut Rng, obs: &mut [f32]) -> bool {
        let saved = env.save_state();
        let counters = env.counters();
        env.step(a, rng, obs);
        let hit = env.last_step_collided();
        env.restore_state(&saved);
        env.set_counters(counters);
        hit
    }

    /// Escape directions: away from the nearest cube, then the six axes.
    fn escapes(env: &ArmEnv) -> Vec<[f32; 3]> {
        let ee = DVec3::from_array(env.state().ee);
        let mut out = Vec::with_capacity(7);
        if let Some(o) = env.obstacles().iter().min_by(|a, b| {
            let da = (DVec3::from_array(a.center) - ee).length();
            let db = (DVec3::from_array(b.center) - ee).length();
            da.total_cmp(&db)
        }) {
            let d = (ee - DVec3::from_array(o.center)).normalize_or_zero();
            out.push([d.x as f32, d.y as f32, d.z as f32]);
        }
        for (i, s) in [
            (0, 1.0),
            (0, -1.0),
            (1, 1.0),
            (1, -1.0),
            (2, 1.0),
            (2, -1.0),
        ] {
            let mut a = [0.0f32; 3];
            a[i] = s * 0.5;
            out.push(a);
        }
        out
    }

    /// The next action: toward the next waypoint, checked one step ahead (see
    /// the module docs). Plans on the first call after a reset.
    pub fn act(&mut self, env: &mut ArmEnv, rng: &mut Rng, obs: &mut [f32]) -> [f32; 3] {
        assert_eq!(
            env.config().action_mode,
            ActionMode::CartesianVelocity,
            "the scripted controller uses the Cartesian action interface"
        );
        if self.waypoints.is_empty() && !self.replan(env) {
            // no plan: head straight for the goal
            let g = DVec3::from_array(env.state().goal);
            self.waypoints.push(g);
        }
        if self.since_advance >= self.cfg.stuck_steps && self.plans <= self.cfg.max_replans {
            self.replan(env);
        }
        let a = self.target_action(env);
        if !Self::collides(env, &a, rng, obs) {
            return a;
        }
        if self.plans <= self.cfg.max_replans && self.replan(env) {
            let a = self.target_action(env);
            if !Self::collides(env, &a, rng, obs) {
                return a;
            }
        }
        for e in Self::escapes(env) {
            if !Self::collides(env, &e, rng, obs) {
                return e;
            }
        }
        [0.0; 3]
    }

    /// Run one episode from the environment's current state (right after a
    /// reset) to its end.
    pub fn run_episode(&mut self, env: &mut ArmEnv, rng: &mut Rng) -> ScriptedOutcome {
        self.reset();
        let mut obs = vec![0.0; env.spec().observation.flat_dim()];
        let goal = DVec3::from_array(env.state().goal);
        let mut closest = (DVec3::from_array(env.state().ee) - goal).length();
        let mut ret = 0.0;
        let mut steps = 0;
        loop {
            let a = self.act(env, rng, &mut obs);
            let out: StepOutcome = env.step(&a, rng, &mut obs);
            steps += 1;
            ret += f64::from(out.reward);
            closest = closest.min((DVec3::from_array(env.state().ee) - goal).length());
            if out.terminated || out.truncated {
                return ScriptedOutcome {
                    success: out.success,
                    collided: env.last_step_collided(),
                    steps,
                    plans: self.plans,
                    closest,
                    ret,
                };
            }
        }
    }
}
