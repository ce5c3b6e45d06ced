//! The arm environment: the type, its construction, reset, step and the goal
//! interface. The suite's task generation is `suite.rs`, the feasibility
//! check `feasibility.rs`, the environment generator's interface and θ access
//! `perturb.rs`, the task parameters `task_params.rs`, the observations
//! `observation.rs`.

use crate::chain::Chain;
use crate::collision::{CollisionChecker, Obstacle};
use crate::config::{ActionMode, ArmConfig};
use crate::diffik::DiffIk;
use crate::ik::PositionIk;
use crate::observation::{obs_dim, write_obs};
use crate::pose::Iso;
use crate::rrt::{rrt_connect, RrtOutcome};
use crate::state::{ArmCounters, ArmState, ArmStepInfo, TaskData};
use crate::theta::{theta_to_obstacles, PARAMS_PER_OBSTACLE};
use crate::ArmError;
use eatc_core::{
    rng_from_seed, Env, EnvSpec, GoalEnv, Restore, Rng, Space, StepOutcome, SuiteSpec, TaskRef,
};
use glam::DVec3;
use std::collections::HashMap;

/// The 7-DoF arm reaching environment (docs/DESIGN.md §4.3, paper App. A.3).
///
/// Observation (length `2·dof + 9 + 4·obstacles`): joint angles, joint
/// velocities as fractions of their limits, end-effector position, goal, goal −
/// end effector, then per obstacle its centre relative to the end effector and
/// its edge length. (The trainer appends the current sub-goal.)
///
/// Reward per step: the goal-distance shaping
/// `goal_shaping_scale · (d_{t−1} − d_t) / goal_shaping_unit` (d = end effector
/// → goal, or → the pursued sub-goal, [`GoalEnv::pursue`]), the optional speed
/// term (`exploration_scale`, default off), plus
/// `success_reward` once on the step that reaches the goal or
/// `collision_reward` on the step that collides (both terminate the episode;
/// [`GoalEnv::collided`] reports the collision).
pub struct ArmEnv {
    pub(crate) cfg: ArmConfig,
    pub(crate) spec: EnvSpec,
    pub(crate) chain: Chain,
    pub(crate) checker: CollisionChecker,
    pub(crate) qp: DiffIk,
    pub(crate) ik: PositionIk,
    pub(crate) frames: Vec<Iso>,
    pub(crate) jac: Vec<f64>,
    pub(crate) rest: Vec<f64>,
    pub(crate) qdot_buf: Vec<f64>,
    pub(crate) q_buf: Vec<f64>,
    pub(crate) obstacles: Vec<Obstacle>,
    pub(crate) perturbation_space: Space,
    pub(crate) param_space: Space,
    pub(crate) task_param_space: Space,
    pub(crate) ranges: Vec<(f64, f64)>,
    pub(crate) cache: HashMap<TaskRef, TaskData>,
    pub(crate) state: ArmState,
    pub(crate) info: ArmStepInfo,
    pub(crate) counters: ArmCounters,
    pub(crate) scripted_rejections: u64,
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
            observation: Space::unbounded(obs_dim(n, k)),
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
            pursued: None,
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

    pub(crate) fn sync_obstacles(&mut self) {
        theta_to_obstacles(&self.state.theta, &mut self.obstacles);
    }

    pub(crate) fn ee_of(&mut self, q: &[f64]) -> [f64; 3] {
        self.chain.forward(q, &mut self.frames);
        self.frames[self.frames.len() - 1].translation.to_array()
    }

    /// Whether configuration `q` is collision-free among `obstacles`.
    pub(crate) fn free(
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

    pub(crate) fn in_workspace(&self, p: [f64; 3]) -> bool {
        let w = &self.cfg.workspace;
        (0..3).all(|i| p[i] >= w.low[i] && p[i] <= w.high[i])
    }

    /// Start an episode of `task` from its generated data.
    pub(crate) fn load(&mut self, task: TaskRef, data: TaskData) {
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
            pursued: None,
        };
        self.info = ArmStepInfo {
            collided: false,
            qp: None,
        };
        self.sync_obstacles();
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
        write_obs(&self.chain, &self.state, obs);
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
        let toward = self.state.pursued.map_or(goal, DVec3::from_array);
        let progress = (prev_ee - toward).length() - (ee - toward).length();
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
        write_obs(&self.chain, &self.state, obs);
        out
    }

    fn observe(&self, obs: &mut [f32]) {
        write_obs(&self.chain, &self.state, obs);
    }
}

impl GoalEnv for ArmEnv {
    fn phases(&self) -> usize {
        1
    }
    /// The goal-distance shaping measures progress toward `goal` (an interior
    /// end-effector sub-goal), or toward the task's goal with `None`.
    fn pursue(&mut self, goal: Option<&[f32]>) {
        self.state.pursued = goal.map(|g| [g[0] as f64, g[1] as f64, g[2] as f64]);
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
