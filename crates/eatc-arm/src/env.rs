//! The arm environment: reach a goal point with the end effector among cube
//! obstacles without colliding.

use crate::chain::Chain;
use crate::collision::{CollisionChecker, Obstacle};
use crate::config::{ActionMode, ArmConfig, TaskCheck};
use crate::diffik::{DiffIk, QpInfo};
use crate::ik::PositionIk;
use crate::pose::Iso;
use crate::rrt::{rrt_connect, RrtOutcome};
use crate::scripted::{RrtFollower, ScriptedConfig};
use crate::ArmError;
use eatc_core::{
    rng_from_seed, Env, EnvParams, EnvSpec, GoalEnv, Perturbable, Perturbation, Restore, Rng,
    Space, Split, StepOutcome, SuiteSpec, TaskRef,
};
use glam::DVec3;
use rand::Rng as _;
use std::collections::HashMap;

/// Parameters of one obstacle: θ_i = (x, y, z, s), a cube of edge `s` centred at (x, y, z).
pub const PARAMS_PER_OBSTACLE: usize = 4;

/// Extra steps of the task generator before it gives up on the feasibility check.
const MAX_TASK_ATTEMPTS: usize = 200;

/// Everything that determines the future of an episode (see [`Restore`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmState {
    /// The loaded task.
    pub task: Option<TaskRef>,
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint positions at the start of the task (the suite's, or the ones set
    /// by [`EnvParams::set_task_params`]).
    pub start_q: Vec<f64>,
    /// Joint velocities of the last step.
    pub qdot: Vec<f64>,
    /// Obstacle parameters θ (flat, `PARAMS_PER_OBSTACLE` per obstacle).
    pub theta: Vec<f64>,
    /// Goal end-effector position.
    pub goal: [f64; 3],
    /// A collision-free joint solution of the goal.
    pub goal_q: Vec<f64>,
    /// End-effector position at the start of the task.
    pub start_ee: [f64; 3],
    /// Current end-effector position.
    pub ee: [f64; 3],
    /// Steps taken in this episode.
    pub steps: usize,
    /// 0 while running, 1 once the goal is reached.
    pub phase: usize,
    /// The episode ended (success or collision).
    pub done: bool,
    /// The last step ended in a collision.
    pub last_step_collided: bool,
}

#[derive(Debug, Clone)]
struct TaskData {
    theta: Vec<f64>,
    start_q: Vec<f64>,
    goal: [f64; 3],
    goal_q: Vec<f64>,
}

/// Non-trait diagnostics of the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmStepInfo {
    /// The step ended in a collision (the episode terminated).
    pub collided: bool,
    /// The differential-IK QP of this step (Cartesian mode only).
    pub qp: Option<QpInfo>,
}

/// Counters over the environment's lifetime (not part of the restorable state).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ArmCounters {
    /// Episodes ended by a collision.
    pub collisions: u64,
    /// Episodes ended by reaching the goal.
    pub successes: u64,
    /// Generator / parameter proposals reverted as infeasible.
    pub infeasible_proposals: u64,
    /// Generator proposals reverted because a cube would have covered a
    /// pending sub-goal.
    pub protected_proposals: u64,
    /// Proposals accepted.
    pub accepted_proposals: u64,
}

/// The 7-DoF arm reaching environment (docs/DESIGN.md §4.3, paper App. A.3).
///
/// Observation (length `2·dof + 9 + 4·obstacles`): joint angles, joint
/// velocities as fractions of their limits, end-effector position, goal, goal −
/// end effector, then per obstacle its centre relative to the end effector and
/// its edge length. (The trainer appends the current sub-goal.)
///
/// Reward per step: the goal-distance shaping
/// `goal_shaping_scale · (d_{t−1} − d_t) / goal_shaping_unit` (d = end effector
/// → goal), the optional speed term (`exploration_scale`, default off), plus
/// `success_reward` once on the step that reaches the goal or
/// `collision_reward` on the step that collides (both terminate the episode;
/// [`GoalEnv::collided`] reports the collision).
pub struct ArmEnv {
    cfg: ArmConfig,
    spec: EnvSpec,
    chain: Chain,
    checker: CollisionChecker,
    qp: DiffIk,
    ik: PositionIk,
    frames: Vec<Iso>,
    jac: Vec<f64>,
    rest: Vec<f64>,
    qdot_buf: Vec<f64>,
    q_buf: Vec<f64>,
    obstacles: Vec<Obstacle>,
    perturbation_space: Space,
    param_space: Space,
    task_param_space: Space,
    ranges: Vec<(f64, f64)>,
    cache: HashMap<TaskRef, TaskData>,
    state: ArmState,
    info: ArmStepInfo,
    counters: ArmCounters,
    scripted_rejections: u64,
}

impl std::fmt::Debug for ArmEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArmEnv")
            .field("cfg", &self.cfg)
            .field("chain", &self.chain.robot_name())
            .field("state", &self.state)
            .finish_non_exhaustive()
    }
}

fn mix(mut x: u64) -> u64 {
    // splitmix64 finaliser
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

fn hash_words(words: &[u64]) -> u64 {
    words.iter().fold(0x5151_aaaa_u64, |h, w| mix(h ^ mix(*w)))
}

fn split_id(s: Split) -> u64 {
    match s {
        Split::Train => 1,
        Split::HeldOutEnv => 2,
        Split::HeldOutTask => 3,
    }
}

fn theta_to_obstacles(theta: &[f64], out: &mut Vec<Obstacle>) {
    out.clear();
    for t in theta.chunks_exact(PARAMS_PER_OBSTACLE) {
        out.push(Obstacle::cube([t[0], t[1], t[2]], t[3]));
    }
}

/// Whether point `p` keeps a clearance of `margin` from every cube (the TCP
/// carries no collision geometry, so the goal itself must not sit in a cube).
fn point_clear(p: [f64; 3], obstacles: &[Obstacle], margin: f64) -> bool {
    obstacles
        .iter()
        .all(|o| (0..3).any(|i| (p[i] - o.center[i]).abs() >= o.half_extents[i] + margin))
}

impl ArmEnv {
    /// The environment on the bundled arm (`crates/eatc-arm/assets/arm7.urdf`).
    pub fn new(cfg: ArmConfig) -> Result<ArmEnv, ArmError> {
        Self::with_chain(cfg, Chain::arm7())
    }

    /// The environment on any serial chain (e.g. one loaded with
    /// [`Chain::from_urdf_file`]).
    pub fn with_chain(cfg: ArmConfig, chain: Chain) -> Result<ArmEnv, ArmError> {
        cfg.validate()?;
        let n = chain.dof();
        if n == 0 {
            return Err(ArmError::Config {
                field: "chain",
                value: "0 dof".into(),
                reason: "the chain needs a moving joint",
            });
        }
        let rest = match &cfg.rest_posture {
            Some(r) => {
                chain.check_dof(r)?;
                if !chain.within_limits(r, 1e-9) {
                    return Err(ArmError::Config {
                        field: "rest_posture",
                        value: format!("{r:?}"),
                        reason: "must lie within the joint limits",
                    });
                }
                r.clone()
            }
            None => {
                let mut r = vec![0.0; n];
                chain.mid_configuration(&mut r);
                r
            }
        };
        let checker = CollisionChecker::new(&chain, cfg.floor.then_some(0.0));
        let qp = DiffIk::new(n, cfg.diffik)?;
        let ik = PositionIk::new(&chain, cfg.ik)?;
        let (frames, jac) = chain.buffers();
        let k = cfg.obstacles;
        let act_dim = match cfg.action_mode {
            ActionMode::CartesianVelocity => 3,
            ActionMode::JointVelocity => n,
        };
        let w = cfg.workspace;
        let r = cfg.obstacle_ranges;
        let tile = |v: [f64; 4], sign: f64| -> Vec<f32> {
            (0..k)
                .flat_map(|_| v.iter().map(move |x| (sign * x) as f32))
                .collect()
        };
        let spec = EnvSpec {
            name: "arm".into(),
            observation: Space::unbounded(2 * n + 9 + PARAMS_PER_OBSTACLE * k),
            action: Space::uniform_box(act_dim, -1.0, 1.0),
            goal: Space::Box {
                low: w.low.iter().map(|&v| v as f32).collect(),
                high: w.high.iter().map(|&v| v as f32).collect(),
            },
            goal_tolerance: cfg.goal_tolerance as f32,
            context_dim: PARAMS_PER_OBSTACLE * k,
            horizon: cfg.horizon,
            subtask_budget: cfg.subtask_budget,
            suite: SuiteSpec {
                train_envs: cfg.train_envs,
                tasks_per_train_env: cfg.tasks_per_train_env,
                test_envs: cfg.test_tasks,
                tasks_per_test_env: 1,
                heldout_tasks_per_train_env: cfg.heldout_tasks_per_train_env,
            },
        };
        let perturbation_space = Space::Box {
            low: tile(r.step, -1.0),
            high: tile(r.step, 1.0),
        };
        let param_space = Space::Box {
            low: tile(r.min, 1.0),
            high: tile(r.max, 1.0),
        };
        let ranges: Vec<(f64, f64)> = chain.limits().iter().map(|l| l.sample_range()).collect();
        // start joints (the suite's sampling ranges), then the goal (the workspace)
        let task_param_space = Space::Box {
            low: ranges
                .iter()
                .map(|r| r.0 as f32)
                .chain(w.low.iter().map(|&v| v as f32))
                .collect(),
            high: ranges
                .iter()
                .map(|r| r.1 as f32)
                .chain(w.high.iter().map(|&v| v as f32))
                .collect(),
        };
        let state = ArmState {
            task: None,
            q: rest.clone(),
            start_q: rest.clone(),
            qdot: vec![0.0; n],
            theta: vec![0.0; PARAMS_PER_OBSTACLE * k],
            goal: [0.0; 3],
            goal_q: rest.clone(),
            start_ee: [0.0; 3],
            ee: [0.0; 3],
            steps: 0,
            phase: 0,
            done: false,
            last_step_collided: false,
        };
        let mut env = ArmEnv {
            cfg,
            spec,
            chain,
            checker,
            qp,
            ik,
            frames,
            jac,
            rest,
            qdot_buf: vec![0.0; n],
            q_buf: vec![0.0; n],
            obstacles: Vec::with_capacity(k),
            perturbation_space,
            param_space,
            task_param_space,
            ranges,
            cache: HashMap::new(),
            state,
            info: ArmStepInfo {
                collided: false,
                qp: None,
            },
            counters: ArmCounters::default(),
            scripted_rejections: 0,
        };
        // park obstacles outside the workspace until a task is loaded
        let mut theta = Vec::with_capacity(PARAMS_PER_OBSTACLE * k);
        for i in 0..k {
            theta.extend_from_slice(&[-10.0 - i as f64, 0.0, 0.0, r.min[3]]);
        }
        env.state.theta = theta;
        env.sync_obstacles();
        let ee = env.ee_of(&env.state.q.clone());
        env.state.ee = ee;
        env.state.start_ee = ee;
        Ok(env)
    }

    /// The configuration.
    pub fn config(&self) -> &ArmConfig {
        &self.cfg
    }
    /// The kinematic chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }
    /// The current state.
    pub fn state(&self) -> &ArmState {
        &self.state
    }
    /// The current obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }
    /// Whether the last step ended in a collision (for the collision-rate metric).
    pub fn last_step_collided(&self) -> bool {
        self.state.last_step_collided
    }
    /// Diagnostics of the last step.
    pub fn last_step_info(&self) -> ArmStepInfo {
        self.info
    }
    /// Lifetime counters (collisions, successes, proposals).
    pub fn counters(&self) -> ArmCounters {
        self.counters
    }
    /// Put back counters saved by [`ArmEnv::counters`] (a look-ahead step of
    /// the scripted controller is not part of the environment's lifetime).
    pub(crate) fn set_counters(&mut self, c: ArmCounters) {
        self.counters = c;
    }
    /// The rest posture of the QP's posture term.
    pub fn rest_posture(&self) -> &[f64] {
        &self.rest
    }

    fn sync_obstacles(&mut self) {
        theta_to_obstacles(&self.state.theta, &mut self.obstacles);
    }

    fn ee_of(&mut self, q: &[f64]) -> [f64; 3] {
        self.chain.forward(q, &mut self.frames);
        self.frames[self.frames.len() - 1].translation.to_array()
    }

    /// Whether configuration `q` is collision-free among `obstacles`.
    fn free(
        chain: &Chain,
        checker: &mut CollisionChecker,
        frames: &mut [Iso],
        obstacles: &[Obstacle],
        q: &[f64],
    ) -> bool {
        chain.forward(q, frames);
        !checker.in_collision(frames, obstacles)
    }

    /// Whether configuration `q` is collision-free among the current obstacles.
    pub fn config_is_free(&mut self, q: &[f64]) -> bool {
        Self::free(
            &self.chain,
            &mut self.checker,
            &mut self.frames,
            &self.obstacles,
            q,
        )
    }

    /// The bounded RRT-Connect search from `from` to `to` among `obstacles`,
    /// seeded by `seed` (deterministic).
    pub fn plan(
        &mut self,
        from: &[f64],
        to: &[f64],
        obstacles: &[Obstacle],
        seed: u64,
    ) -> RrtOutcome {
        let mut rng = rng_from_seed(seed);
        let (chain, checker, frames) = (&self.chain, &mut self.checker, &mut self.frames);
        rrt_connect(
            from,
            to,
            &self.ranges,
            &self.cfg.feasibility,
            &mut rng,
            |q| Self::free(chain, checker, frames, obstacles, q),
        )
    }

    fn in_workspace(&self, p: [f64; 3]) -> bool {
        let w = &self.cfg.workspace;
        (0..3).all(|i| p[i] >= w.low[i] && p[i] <= w.high[i])
    }

    fn sample_theta(&self, rng: &mut Rng) -> Vec<f64> {
        let r = &self.cfg.obstacle_ranges;
        let mut theta = Vec::with_capacity(PARAMS_PER_OBSTACLE * self.cfg.obstacles);
        for _ in 0..self.cfg.obstacles {
            for j in 0..PARAMS_PER_OBSTACLE {
                let (lo, hi) = (r.init_low[j], r.init_high[j]);
                theta.push(if hi > lo {
                    rng.random_range(lo..=hi)
                } else {
                    lo
                });
            }
        }
        theta
    }

    /// Generate task `task` of the suite (deterministic in the config seed).
    fn generate(&mut self, task: TaskRef) -> TaskData {
        let seed = self.cfg.seed;
        // held-out tasks of a training environment share its layout
        let layout_split = match task.split {
            Split::HeldOutTask => Split::Train,
            s => s,
        };
        let mut layout_rng = rng_from_seed(hash_words(&[
            seed,
            0x1a40_u64,
            split_id(layout_split),
            task.env as u64,
        ]));
        let theta = self.sample_theta(&mut layout_rng);
        let mut obstacles = Vec::new();
        theta_to_obstacles(&theta, &mut obstacles);
        let n = self.chain.dof();
        let mut last = None;
        for attempt in 0..MAX_TASK_ATTEMPTS {
            let mut rng = rng_from_seed(hash_words(&[
                seed,
                0x7a5c,
                split_id(task.split),
                task.env as u64,
                task.task as u64,
                attempt as u64,
            ]));
            // start: a random collision-free configuration with the tip in the workspace
            let mut start = vec![0.0; n];
            let mut found = false;
            for _ in 0..500 {
                for (v, (lo, hi)) in start.iter_mut().zip(&self.ranges) {
                    *v = if hi > lo {
                        rng.random_range(*lo..=*hi)
                    } else {
                        *lo
                    };
                }
                let ee = self.ee_of(&start);
                if self.in_workspace(ee)
                    && Self::free(
                        &self.chain,
                        &mut self.checker,
                        &mut self.frames,
                        &obstacles,
                        &start,
                    )
                {
                    found = true;
                    break;
                }
            }
            if !found {
                continue;
            }
            let start_ee = DVec3::from_array(self.ee_of(&start));
            // goal: a workspace point, reachable by IK with a collision-free solution
            let w = self.cfg.workspace;
            let mut goal = None;
            for _ in 0..30 {
                let g = DVec3::new(
                    rng.random_range(w.low[0]..=w.high[0]),
                    rng.random_range(w.low[1]..=w.high[1]),
                    rng.random_range(w.low[2]..=w.high[2]),
                );
                if (g - start_ee).length() < self.cfg.min_goal_distance
                    || !point_clear(g.to_array(), &obstacles, self.cfg.goal_tolerance)
                {
                    continue;
                }
                let (chain, checker, frames) = (&self.chain, &mut self.checker, &mut self.frames);
                let sol = self.ik.solve(chain, g, &start, &mut rng, |q| {
                    Self::free(chain, checker, frames, &obstacles, q)
                });
                if sol.converged {
                    goal = Some((g, sol.q));
                    break;
                }
            }
            let Some((g, goal_q)) = goal else { continue };
            let data = TaskData {
                theta: theta.clone(),
                start_q: start.clone(),
                goal: g.to_array(),
                goal_q: goal_q.clone(),
            };
            let plan = self.plan(&start, &goal_q, &obstacles, rng.random());
            if plan.path.is_some() {
                let check = match (self.cfg.task_check, self.cfg.action_mode) {
                    (TaskCheck::Rrt, _) | (_, ActionMode::JointVelocity) => true,
                    (TaskCheck::RrtAndScripted, ActionMode::CartesianVelocity) => {
                        self.scripted_solves(task, &data, rng.random())
                    }
                };
                if check {
                    return data;
                }
                self.scripted_rejections += 1;
            }
            last = Some(data);
        }
        tracing::warn!(
            ?task,
            "no task passed the feasibility check; using the last candidate"
        );
        last.unwrap_or_else(|| TaskData {
            theta,
            start_q: self.rest.clone(),
            goal: self.ee_of(&self.rest.clone()),
            goal_q: self.rest.clone(),
        })
    }

    /// Whether the scripted controller solves the candidate task `data` (run
    /// on a scratch episode; the state, step info and counters are put back).
    fn scripted_solves(&mut self, task: TaskRef, data: &TaskData, seed: u64) -> bool {
        let (state, info, counters) = (self.state.clone(), self.info, self.counters);
        self.load(task, data.clone());
        let mut ctl = RrtFollower::new(self, ScriptedConfig::default(), seed);
        let out = ctl.run_episode(self, &mut rng_from_seed(seed));
        self.state = state;
        self.info = info;
        self.counters = counters;
        self.sync_obstacles();
        out.success
    }

    /// Candidate tasks the scripted controller failed (RRT path found) and
    /// that were resampled, over the environment's lifetime.
    pub fn scripted_rejections(&self) -> u64 {
        self.scripted_rejections
    }

    /// Start an episode of `task` from its generated data.
    fn load(&mut self, task: TaskRef, data: TaskData) {
        let ee = self.ee_of(&data.start_q);
        let n = self.chain.dof();
        self.state = ArmState {
            task: Some(task),
            q: data.start_q.clone(),
            start_q: data.start_q,
            qdot: vec![0.0; n],
            theta: data.theta,
            goal: data.goal,
            goal_q: data.goal_q,
            start_ee: ee,
            ee,
            steps: 0,
            phase: 0,
            done: false,
            last_step_collided: false,
        };
        self.info = ArmStepInfo {
            collided: false,
            qp: None,
        };
        self.sync_obstacles();
    }

    /// Feasibility of obstacle parameters `theta` for the current episode: the
    /// goal point is at least ε outside every cube, the current configuration is
    /// collision-free, a collision-free goal
    /// configuration exists (the stored one, or a new IK solution), and the
    /// bounded RRT-Connect connects them. Returns the goal configuration.
    fn feasible_with(&mut self, theta: &[f64]) -> Option<Vec<f64>> {
        let mut obstacles = Vec::with_capacity(self.cfg.obstacles);
        theta_to_obstacles(theta, &mut obstacles);
        let q = self.state.q.clone();
        if !point_clear(self.state.goal, &obstacles, self.cfg.goal_tolerance) {
            return None;
        }
        if !Self::free(
            &self.chain,
            &mut self.checker,
            &mut self.frames,
            &obstacles,
            &q,
        ) {
            return None;
        }
        let words: Vec<u64> = theta.iter().chain(&q).map(|v| v.to_bits()).collect();
        let seed = hash_words(&words);
        let mut goal_q = self.state.goal_q.clone();
        if !Self::free(
            &self.chain,
            &mut self.checker,
            &mut self.frames,
            &obstacles,
            &goal_q,
        ) {
            let mut rng = rng_from_seed(seed ^ 0x60a1);
            let (chain, checker, frames) = (&self.chain, &mut self.checker, &mut self.frames);
            let g = DVec3::from_array(self.state.goal);
            let sol = self.ik.solve(chain, g, &q, &mut rng, |c| {
                Self::free(chain, checker, frames, &obstacles, c)
            });
            if !sol.converged {
                return None;
            }
            goal_q = sol.q;
        }
        self.plan(&q, &goal_q, &obstacles, seed)
            .path
            .map(|_| goal_q)
    }

    /// Whether the current environment passes the feasibility check.
    pub fn is_feasible(&mut self) -> bool {
        let theta = self.state.theta.clone();
        self.feasible_with(&theta).is_some()
    }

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

    /// Feasibility of a task placement on the current obstacles, under the
    /// rules of the suite's task generator: the start configuration is
    /// collision-free with its tip in the workspace, the goal is at least ε
    /// outside every cube and at least `min_goal_distance` from the start tip,
    /// a collision-free IK solution of the goal exists (the stored one when the
    /// goal is unchanged and still free), and the bounded RRT-Connect connects
    /// start and goal configuration. Returns `(start tip, goal configuration)`.
    fn task_feasible(&mut self, start: &[f64], goal: [f64; 3]) -> Option<([f64; 3], Vec<f64>)> {
        let obstacles = self.obstacles.clone();
        let start_ee = self.ee_of(start);
        if !self.in_workspace(start_ee) || !self.config_is_free(start) {
            return None;
        }
        let gv = DVec3::from_array(goal);
        if !point_clear(goal, &obstacles, self.cfg.goal_tolerance)
            || (gv - DVec3::from_array(start_ee)).length() < self.cfg.min_goal_distance
        {
            return None;
        }
        let words: Vec<u64> = self
            .state
            .theta
            .iter()
            .chain(start)
            .chain(&goal)
            .map(|v| v.to_bits())
            .collect();
        let seed = hash_words(&words);
        let stored = self.state.goal_q.clone();
        let goal_q = if goal == self.state.goal && self.config_is_free(&stored) {
            stored
        } else {
            let mut rng = rng_from_seed(seed ^ 0x60a1);
            let (chain, checker, frames) = (&self.chain, &mut self.checker, &mut self.frames);
            let sol = self.ik.solve(chain, gv, start, &mut rng, |c| {
                Self::free(chain, checker, frames, &obstacles, c)
            });
            if !sol.converged {
                return None;
            }
            sol.q
        };
        self.plan(start, &goal_q, &obstacles, seed)
            .path
            .map(|_| (start_ee, goal_q))
    }

    /// Clip `p` into the task-parameter bounds, check the placement
    /// ([`ArmEnv::task_feasible`]) and, when valid, rebuild the episode with
    /// it; otherwise leave the state unchanged.
    fn apply_task_params(&mut self, p: &[f32]) -> Perturbation {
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

    fn write_obs(&self, obs: &mut [f32]) {
        assert_eq!(
            obs.len(),
            self.spec.observation.flat_dim(),
            "observation buffer has the wrong length"
        );
        let n = self.chain.dof();
        let s = &self.state;
        let mut k = 0;
        let mut put = |v: f64| {
            obs[k] = v as f32;
            k += 1;
        };
        for &q in &s.q {
            put(q);
        }
        for (qd, l) in s.qdot.iter().zip(self.chain.limits()) {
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
}

impl Env for ArmEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, task: TaskRef, _rng: &mut Rng, obs: &mut [f32]) {
        assert!(
            self.spec.suite.contains(task),
            "reset: {task:?} is not in the suite"
        );
        if !self.cache.contains_key(&task) {
            let data = self.generate(task);
            self.cache.insert(task, data);
        }
        let data = self.cache[&task].clone();
        self.load(task, data);
        self.write_obs(obs);
    }

    fn step(&mut self, action: &[f32], _rng: &mut Rng, obs: &mut [f32]) -> StepOutcome {
        assert_eq!(
            action.len(),
            self.spec.action.flat_dim(),
            "step: action has the wrong length"
        );
        let n = self.chain.dof();
        let dt = self.cfg.control_period;
        let a = |i: usize| {
            let v = f64::from(action[i]);
            if v.is_nan() {
                0.0
            } else {
                v.clamp(-1.0, 1.0)
            }
        };
        let mut qp_info = None;
        match self.cfg.action_mode {
            ActionMode::CartesianVelocity => {
                let mut v = DVec3::new(a(0), a(1), a(2)) * self.cfg.max_ee_speed;
                let norm = v.length();
                if norm > self.cfg.max_ee_speed {
                    v *= self.cfg.max_ee_speed / norm;
                }
                self.chain.forward(&self.state.q, &mut self.frames);
                self.chain.jacobian(&self.frames, &mut self.jac);
                let info = self.qp.solve(
                    &self.jac,
                    v.to_array(),
                    &self.state.q,
                    &self.rest,
                    self.chain.limits(),
                    dt,
                    self.cfg.diffik.rest_weight,
                    &mut self.qdot_buf,
                );
                qp_info = Some(info);
            }
            ActionMode::JointVelocity => {
                for (j, l) in self.chain.limits().iter().enumerate() {
                    let q = self.state.q[j];
                    self.qdot_buf[j] =
                        (a(j) * l.velocity).clamp((l.lower - q) / dt, (l.upper - q) / dt);
                }
            }
        }
        // integrate, collision-checking along the motion
        let span = self
            .qdot_buf
            .iter()
            .map(|v| (v * dt).abs())
            .fold(0.0, f64::max);
        let subs = ((span / self.cfg.feasibility.resolution).ceil() as usize).max(1);
        let mut collided = false;
        for s in 1..=subs {
            let t = dt * s as f64 / subs as f64;
            for j in 0..n {
                self.q_buf[j] = self.state.q[j] + self.qdot_buf[j] * t;
            }
            self.chain.clamp_to_limits(&mut self.q_buf);
            self.chain.forward(&self.q_buf, &mut self.frames);
            if self.checker.in_collision(&self.frames, &self.obstacles) {
                collided = true;
                break;
            }
        }
        let prev_ee = DVec3::from_array(self.state.ee);
        self.state.q.copy_from_slice(&self.q_buf);
        self.state.qdot.copy_from_slice(&self.qdot_buf);
        let ee = DVec3::from_array(self.frames[self.frames.len() - 1].translation.to_array());
        self.state.ee = ee.to_array();
        self.state.steps += 1;
        let goal = DVec3::from_array(self.state.goal);
        let moved = (ee - prev_ee).length() / (self.cfg.max_ee_speed * dt);
        let progress = (prev_ee - goal).length() - (ee - goal).length();
        let mut reward = self.cfg.goal_shaping_scale * progress / self.cfg.goal_shaping_unit
            + self.cfg.exploration_scale * 0.01 * moved.min(1.0);
        let mut out = StepOutcome::default();
        if collided {
            reward += self.cfg.collision_reward;
            out.terminated = true;
            self.state.done = true;
            self.counters.collisions += 1;
        } else if (ee - goal).length() <= self.cfg.goal_tolerance {
            reward += self.cfg.success_reward;
            out.terminated = true;
            out.success = true;
            self.state.phase = 1;
            self.state.done = true;
            self.counters.successes += 1;
        }
        out.truncated = !out.terminated && self.state.steps >= self.cfg.horizon;
        out.reward = reward as f32;
        self.state.last_step_collided = collided;
        self.info = ArmStepInfo {
            collided,
            qp: qp_info,
        };
        self.write_obs(obs);
        out
    }

    fn observe(&self, obs: &mut [f32]) {
        self.write_obs(obs);
    }
}

impl GoalEnv for ArmEnv {
    fn phases(&self) -> usize {
        1
    }
    fn phase(&self) -> usize {
        self.state.phase
    }
    fn achieved_goal(&self, out: &mut [f32]) {
        for i in 0..3 {
            out[i] = self.state.ee[i] as f32;
        }
    }
    fn phase_endpoints(&self, p: usize, start: &mut [f32], target: &mut [f32]) {
        assert_eq!(p, 0, "the arm task has one phase");
        for i in 0..3 {
            start[i] = self.state.start_ee[i] as f32;
            target[i] = self.state.goal[i] as f32;
        }
    }
    /// The last step ended in a collision (which also terminated the episode);
    /// cleared by `reset` and by a new task placement.
    fn collided(&self) -> bool {
        self.state.last_step_collided
    }
    /// The environment pays `success_reward` (150) on the solving step; the
    /// trainer adds no second 150 on top.
    fn success_reward(&self) -> f32 {
        self.cfg.success_reward as f32
    }
    fn context(&self, out: &mut [f32]) {
        for (o, t) in out.iter_mut().zip(&self.state.theta) {
            *o = *t as f32;
        }
    }
    /// Clip into the workspace, then push the point out of any obstacle
    /// (inflated by ε) through its nearest face.
    fn project_subgoal(&self, g: &mut [f32]) {
        self.spec.goal.clip(g);
        let margin = self.cfg.goal_tolerance;
        for o in &self.obstacles {
            let h = o.half_extents[0] + margin;
            let d: [f64; 3] = std::array::from_fn(|i| f64::from(g[i]) - o.center[i]);
            if d.iter().all(|v| v.abs() < h) {
                let (i, _) = d
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (i, h - v.abs()))
                    .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b });
                let sign = if d[i] >= 0.0 { 1.0 } else { -1.0 };
                g[i] = (o.center[i] + sign * h) as f32;
            }
        }
        self.spec.goal.clip(g);
    }

    /// Restarts the horizon's step count (Ecological RL).
    fn extend_horizon(&mut self) -> bool {
        self.state.steps = 0;
        true
    }
}

impl Perturbable for ArmEnv {
    fn params_snapshot(&self) -> Option<Vec<f32>> {
        let mut theta = vec![0.0; self.param_space().flat_dim()];
        self.params(&mut theta);
        Some(theta)
    }
    fn perturbation_space(&self) -> &Space {
        &self.perturbation_space
    }
    /// Every obstacle relative to the end effector: (Δx, Δy, Δz, s) each.
    fn perturbation_obs(&self, out: &mut [f32]) {
        for (o, t) in out
            .chunks_exact_mut(PARAMS_PER_OBSTACLE)
            .zip(self.state.theta.chunks_exact(PARAMS_PER_OBSTACLE))
        {
            for i in 0..3 {
                o[i] = (t[i] - self.state.ee[i]) as f32;
            }
            o[3] = t[3] as f32;
        }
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

impl Restore for ArmEnv {
    type State = ArmState;
    fn save_state(&self) -> ArmState {
        self.state.clone()
    }
    fn restore_state(&mut self, state: &ArmState) {
        assert_eq!(
            state.q.len(),
            self.chain.dof(),
            "restore_state: state of another chain"
        );
        self.state.clone_from(state);
        self.sync_obstacles();
    }
}
