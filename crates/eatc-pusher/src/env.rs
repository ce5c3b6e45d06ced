//! [`PusherEnv`]: the [`Env`] and [`GoalEnv`] implementations — reset, step,
//! phases and rewards.
//!
//! Rewards (docs/DESIGN.md §4.2). The environment's own reward is the exploration term
//! plus 150 once, on the step the object first comes within ε = 0.05 of the
//! goal (`terminated = success = true`). The key step (phase 0 → 1) is the end
//! effector within ε of the object *on its pushing side* (`crate::push`); it
//! gives no environment reward: it is phase 0's target, and the trainer pays
//! the sub-goal reward for every reached sub-goal and phase target through
//! [`GoalEnv::subgoal_reward`] (kept at its default 150/2^k for layer k).
//!
//! Exploration term: potential-based shaping on the current phase's distance d
//! ([`crate::push::phase_distance`]: end effector → pre-push point around the
//! object in phase 0; object → goal plus that in phase 1):
//! `r_explore = exploration_scale · (d_{t−1} − d_t) / 0.05`, evaluated within
//! the phase the step started in (no jump when the phase changes). It sums to
//! `exploration_scale · (d_0 − d_T) / 0.05` over a phase, so it guides
//! exploration without changing which policies are optimal.

use crate::config::PusherConfig;
use crate::feasibility::Feasibility;
use crate::geometry::{dist, Theta};
use crate::observation::{obs_dim, write_obs, Rays};
use crate::suite::{Suite, Task};
use crate::world::{arm_clearance, wrap, Kin, Sets, World, JOINT_LIMITS, N_JOINTS, START_JOINTS};
use crate::PusherError;
use eatc_core::{EnvSpec, GoalEnv, Rng, Space, Split, StepOutcome, SuiteSpec, TaskRef};
use std::time::Instant;

/// Reward paid once when the object reaches the goal (paper A.1).
pub const GOAL_REWARD: f32 = 150.0;
/// Distance unit of the exploration term (the vicinity radius of paper A.1).
pub const EXPLORATION_UNIT: f32 = 0.05;
/// Action dimension: base velocity (2) + joint velocities (4).
pub const ACTION_DIM: usize = 2 + N_JOINTS;

/// Per-episode bookkeeping (everything besides the rapier sets).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Episode {
    pub task_ref: TaskRef,
    pub task: Task,
    pub theta: Vec<Theta>,
    /// θ of the layout the episode loaded (or `EnvParams::set_params` set):
    /// the centre of the generator's band under `EgBound::Layout`.
    pub layout: Vec<Theta>,
    pub phase: usize,
    pub steps: usize,
    pub prev_dist: f32,
    /// The interior sub-goal the agent pursues (`GoalEnv::pursue`), `None`
    /// for the phase's own target; cleared at reset and at a phase change.
    pub pursued: Option<[f32; 2]>,
    pub kin: Kin,
    pub servo: [f32; N_JOINTS],
    pub start_ee: [f32; 2],
}

/// Robot and object state, for controllers and tools.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Base position (m).
    pub base: [f32; 2],
    /// Base velocity (m/s).
    pub base_vel: [f32; 2],
    /// Relative joint angles (rad).
    pub joints: [f32; N_JOINTS],
    /// Joint velocities (rad/s).
    pub joint_vels: [f32; N_JOINTS],
    /// Absolute link angles (rad).
    pub link_angles: [f32; N_JOINTS],
    /// The joints' servo targets (rad), integrated from the joint actions.
    pub joint_targets: [f32; N_JOINTS],
    /// End-effector position (tip of the last link).
    pub ee: [f32; 2],
    /// Object position.
    pub object: [f32; 2],
    /// Object velocity.
    pub object_vel: [f32; 2],
}

/// Wall-clock split of one [`PusherEnv::step_timed`] call.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTimings {
    /// Inside rapier's `PhysicsPipeline::step` (all action repeats), ns.
    pub physics_ns: u64,
    /// Everything else of the step (action, reading state, phases, reward,
    /// ray casts, observation), ns.
    pub own_ns: u64,
}

/// Counts of environment-generator proposals since construction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PerturbationStats {
    /// Proposals applied.
    pub accepted: u64,
    /// Proposals reverted because they were infeasible (overlap or no path).
    pub reverted: u64,
    /// Proposals reverted because they covered a pending sub-goal.
    pub protected: u64,
}

/// The 2D pusher environment (docs/DESIGN.md §4.2): a holonomic base with a 4-joint arm
/// must reach a round object and push it to a goal among box obstacles.
pub struct PusherEnv {
    pub(crate) config: PusherConfig,
    pub(crate) spec: EnvSpec,
    pub(crate) suite: Suite,
    pub(crate) template: Sets,
    pub(crate) world: World,
    pub(crate) ep: Episode,
    pub(crate) rays: Rays,
    /// The feasibility check (connectivity and push feasibility).
    pub(crate) grid: Feasibility,
    pub(crate) perturbation_space: Space,
    pub(crate) param_space: Space,
    pub(crate) stats: PerturbationStats,
}

impl std::fmt::Debug for PusherEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PusherEnv")
            .field("config", &self.config)
            .field("task", &self.ep.task_ref)
            .field("phase", &self.ep.phase)
            .field("steps", &self.ep.steps)
            .finish_non_exhaustive()
    }
}

impl PusherEnv {
    /// Validate `config`, generate the seeded suite and build the world; the
    /// environment starts reset to training task 0.
    pub fn new(config: PusherConfig) -> Result<Self, PusherError> {
        config.validate()?;
        let suite = Suite::generate(&config)?;
        let world = World::new(
            config.n_obstacles,
            config.physics_dt,
            config.solver_iterations,
        );
        let template = world.sets.clone();
        let n = config.n_obstacles;
        let spec = EnvSpec {
            name: "pusher".into(),
            observation: Space::unbounded(obs_dim(config.n_rays)),
            action: Space::uniform_box(ACTION_DIM, -1.0, 1.0),
            goal: Space::uniform_box(2, -crate::geometry::HALF_MAP, crate::geometry::HALF_MAP),
            goal_tolerance: config.goal_tolerance,
            context_dim: 4 * n,
            horizon: config.horizon,
            subtask_budget: config.subtask_budget,
            suite: SuiteSpec {
                train_envs: config.train_envs,
                tasks_per_train_env: config.tasks_per_train_env,
                test_envs: config.test_envs,
                tasks_per_test_env: config.tasks_per_test_env,
                heldout_tasks_per_train_env: config.heldout_tasks_per_train_env,
            },
        };
        let (lo, hi) = (crate::geometry::table3::MIN, crate::geometry::table3::MAX);
        let param_space = Space::Box {
            low: (0..n).flat_map(|_| lo).collect(),
            high: (0..n).flat_map(|_| hi).collect(),
        };
        let first = TaskRef {
            split: Split::Train,
            env: 0,
            task: 0,
        };
        let (layout, task) = suite.get(first);
        let ep = Episode {
            task_ref: first,
            task,
            theta: layout.to_vec(),
            layout: layout.to_vec(),
            phase: 0,
            steps: 0,
            prev_dist: 0.0,
            pursued: None,
            kin: Kin::default(),
            servo: START_JOINTS,
            start_ee: [0.0; 2],
        };
        let mut env = PusherEnv {
            rays: Rays::new(config.n_rays, config.ray_range),
            grid: Feasibility::new(config.grid_cell),
            perturbation_space: Space::uniform_box(4 * crate::observation::NEAREST, -1.0, 1.0),
            param_space,
            stats: PerturbationStats::default(),
            config,
            spec,
            suite,
            template,
            world,
            ep,
        };
        env.load(first);
        Ok(env)
    }

    /// The configuration.
    pub fn config(&self) -> &PusherConfig {
        &self.config
    }

    /// The current task.
    pub fn task_ref(&self) -> TaskRef {
        self.ep.task_ref
    }

    /// Start, object and goal of the current task (as at reset).
    pub fn task(&self) -> Task {
        self.ep.task
    }

    /// The goal of the current task.
    pub fn goal(&self) -> [f32; 2] {
        self.ep.task.goal
    }

    /// The current obstacle parameters θ (after any perturbation).
    pub fn obstacles(&self) -> &[Theta] {
        &self.ep.theta
    }

    /// The obstacle layout of `task`'s environment as generated (E_0).
    pub fn layout(&self, task: TaskRef) -> &[Theta] {
        self.suite.get(task).0
    }

    /// The task `task` of the suite.
    pub fn suite_task(&self, task: TaskRef) -> Task {
        self.suite.get(task).1
    }

    /// Steps taken since reset.
    pub fn steps(&self) -> usize {
        self.ep.steps
    }

    /// Robot and object state.
    pub fn robot_state(&self) -> RobotState {
        let k = &self.ep.kin;
        RobotState {
            base: k.base,
            base_vel: k.base_vel,
            joints: k.q,
            joint_vels: k.qd,
            link_angles: k.link_angle,
            joint_targets: self.ep.servo,
            ee: k.ee,
            object: k.object,
            object_vel: k.object_vel,
        }
    }

    /// Generator proposals accepted and reverted since construction (not part
    /// of the saved state).
    pub fn perturbation_stats(&self) -> PerturbationStats {
        self.stats
    }

    /// The shaping distance of `phase`: toward the pursued sub-goal
    /// ([`crate::push::subgoal_distance`]) or the phase's target
    /// ([`crate::push::phase_distance`]).
    fn phase_distance(&self, phase: usize) -> f32 {
        let k = &self.ep.kin;
        match self.ep.pursued {
            Some(g) => crate::push::subgoal_distance(phase, k.ee, k.object, g),
            None => crate::push::phase_distance(phase, k.ee, k.object, self.ep.task.goal),
        }
    }

    /// The goal the observation describes: the pursued interior sub-goal of
    /// the push phase with [`PusherConfig::observe_pursued_goal`], else the
    /// final goal. Reaching (phase 0) always shows the final goal: the key
    /// step's pushing side is measured for it whatever the agent pursues.
    pub fn observed_goal(&self) -> [f32; 2] {
        match self.ep.pursued {
            Some(g) if self.ep.phase == 1 && self.config.observe_pursued_goal => g,
            _ => self.ep.task.goal,
        }
    }

    /// Whether the end effector is within the goal tolerance of the object and
    /// on its pushing side for the goal (the key step, `crate::push`).
    pub fn on_pushing_side(&self) -> bool {
        let k = &self.ep.kin;
        crate::push::on_pushing_side(
            k.ee,
            k.object,
            self.ep.task.goal,
            self.config.goal_tolerance,
        )
    }

    /// Load `task`: restore the pristine world, set the layout, place robot and
    /// object.
    fn load(&mut self, task: TaskRef) {
        assert!(
            self.spec.suite.contains(task),
            "task {task:?} is not in the pusher suite {:?}",
            self.spec.suite
        );
        let (layout, t) = self.suite.get(task);
        self.ep.theta.clear();
        self.ep.theta.extend_from_slice(layout);
        self.ep.layout.clear();
        self.ep.layout.extend_from_slice(layout);
        self.ep.task = t;
        self.ep.task_ref = task;
        self.world.sets = self.template.clone();
        for (i, th) in self.ep.theta.iter().enumerate() {
            self.world.set_obstacle(i, th);
        }
        self.world.place(t.robot, &START_JOINTS, t.object);
        self.ep.servo = START_JOINTS;
        self.ep.phase = 0;
        self.ep.steps = 0;
        self.ep.kin = self.world.kin(&START_JOINTS, &[0.0; N_JOINTS]);
        self.ep.start_ee = self.ep.kin.ee;
        self.ep.pursued = None;
        self.ep.prev_dist = self.phase_distance(0);
    }

    /// Turn the action into a base velocity and new joint angles. An arm
    /// link may not move into a wall or obstacle (or deeper into one); the
    /// part of the motion that is free goes ahead, as a compliant arm in
    /// contact would let it: the base tries its commanded velocity, then each
    /// axis component alone (sliding along an axis-aligned box or wall), then
    /// standing still; at the first base motion the current arm allows, the
    /// commanded joint angles are taken if they fit, else each joint's new
    /// angle in turn where it keeps the clearance (the blocked joints hold).
    /// Stopping the whole robot on one blocked link would leave a
    /// deterministic policy that presses against an obstacle frozen there
    /// for the rest of the episode (docs/benchmarks/pusher.md).
    fn plan_action(&self, action: &[f32]) -> ([f32; 2], [f32; N_JOINTS]) {
        assert_eq!(
            action.len(),
            ACTION_DIM,
            "pusher action has {ACTION_DIM} dims"
        );
        let clip = |v: f32| if v.is_nan() { 0.0 } else { v.clamp(-1.0, 1.0) };
        let dt = self.config.step_seconds();
        let w = self.config.joint_max_speed;
        let q0 = self.ep.servo;
        let mut q1 = q0;
        for i in 0..N_JOINTS {
            let a = clip(action[2 + i]) * w * dt;
            let [lo, hi] = JOINT_LIMITS[i];
            q1[i] = if i == 0 {
                wrap(q0[0] + a)
            } else {
                (q0[i] + a).clamp(lo, hi)
            };
        }
        let s = self.config.base_max_speed;
        let v = [clip(action[0]) * s, clip(action[1]) * s];
        let p = self.ep.kin.base;
        let theta = &self.ep.theta;
        let floor = arm_clearance(p, &q0, theta).min(0.0) - 1e-6;
        let ok = |v: [f32; 2], q: &[f32; N_JOINTS]| {
            arm_clearance([p[0] + v[0] * dt, p[1] + v[1] * dt], q, theta) >= floor
        };
        for vb in [v, [v[0], 0.0], [0.0, v[1]], [0.0; 2]] {
            if ok(vb, &q1) {
                return (vb, q1);
            }
            if !ok(vb, &q0) {
                continue;
            }
            let mut q = q0;
            for i in 0..N_JOINTS {
                let mut t = q;
                t[i] = q1[i];
                if ok(vb, &t) {
                    q = t;
                }
            }
            return (vb, q);
        }
        ([0.0; 2], q0)
    }

    fn apply_and_advance(&mut self, action: &[f32], timings: Option<&mut StepTimings>) {
        let t0 = timings.is_some().then(Instant::now);
        let (v, q1) = self.plan_action(action);
        let q0 = self.ep.servo;
        self.ep.servo = q1;
        let t1 = timings.is_some().then(Instant::now);
        self.world.advance(v, &q0, &q1, self.config.action_repeat);
        if let (Some(tm), Some(t0), Some(t1)) = (timings, t0, t1) {
            let t2 = Instant::now();
            tm.own_ns += t1.duration_since(t0).as_nanos() as u64;
            tm.physics_ns += t2.duration_since(t1).as_nanos() as u64;
        }
        let dt = self.config.step_seconds();
        let mut qd = [0.0; N_JOINTS];
        for i in 0..N_JOINTS {
            let d = if i == 0 {
                wrap(q1[0] - q0[0])
            } else {
                q1[i] - q0[i]
            };
            qd[i] = d / dt;
        }
        self.ep.kin = self.world.kin(&q1, &qd);
    }

    fn finish_step(&mut self, obs: &mut [f32]) -> StepOutcome {
        self.ep.steps += 1;
        let already_done = self.ep.phase >= 2;
        let p = self.ep.phase.min(1);
        let d = self.phase_distance(p);
        let mut reward = if already_done {
            0.0
        } else {
            self.config.exploration_scale * (self.ep.prev_dist - d) / EXPLORATION_UNIT
        };
        let tol = self.config.goal_tolerance;
        if !already_done {
            let phase = self.ep.phase;
            if self.ep.phase == 0 && self.on_pushing_side() {
                self.ep.phase = 1;
            }
            // the success condition is the object at the goal, whichever body pushed it
            if dist(self.ep.kin.object, self.ep.task.goal) <= tol {
                self.ep.phase = 2;
                reward += GOAL_REWARD;
            }
            if self.ep.phase != phase {
                // a sub-goal of the finished phase is moot
                self.ep.pursued = None;
            }
        }
        self.ep.prev_dist = self.phase_distance(self.ep.phase.min(1));
        let success = self.ep.phase >= 2;
        self.write_observation(obs);
        StepOutcome {
            reward,
            terminated: success,
            truncated: !success && self.ep.steps >= self.config.horizon,
            success,
        }
    }

    fn write_observation(&self, obs: &mut [f32]) {
        assert_eq!(
            obs.len(),
            self.spec.observation.flat_dim(),
            "pusher observation length"
        );
        write_obs(
            &self.ep.kin,
            self.observed_goal(),
            self.ep.phase,
            &self.ep.theta,
            &self.rays,
            [self.config.base_max_speed, self.config.joint_max_speed],
            obs,
        );
    }

    /// [`Env::step`](eatc_core::Env::step) with a wall-clock split between rapier and the
    /// environment's own work (for profiling; costs two extra clock reads).
    pub fn step_timed(&mut self, action: &[f32], obs: &mut [f32]) -> (StepOutcome, StepTimings) {
        let mut tm = StepTimings::default();
        self.apply_and_advance(action, Some(&mut tm));
        let t2 = Instant::now();
        let out = self.finish_step(obs);
        tm.own_ns += t2.elapsed().as_nanos() as u64;
        (out, tm)
    }
}

impl eatc_core::Env for PusherEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Deterministic: the start comes from the suite; `rng` is unused.
    fn reset(&mut self, task: TaskRef, _rng: &mut Rng, obs: &mut [f32]) {
        self.load(task);
        self.write_observation(obs);
    }

    fn step(&mut self, action: &[f32], _rng: &mut Rng, obs: &mut [f32]) -> StepOutcome {
        self.apply_and_advance(action, None);
        self.finish_step(obs)
    }

    fn observe(&self, obs: &mut [f32]) {
        self.write_observation(obs);
    }
}

impl GoalEnv for PusherEnv {
    fn phases(&self) -> usize {
        2
    }

    /// The exploration term measures progress toward `goal`, an interior
    /// sub-goal (end effector in phase 0, object in phase 1), or toward the
    /// phase's target with `None`. The potential is re-based here, so the
    /// switch itself pays nothing. In phase 1 the observation then describes
    /// `goal` as the goal ([`PusherEnv::observed_goal`]).
    fn pursue(&mut self, goal: Option<&[f32]>) {
        self.ep.pursued = goal.map(|g| [g[0], g[1]]);
        self.ep.prev_dist = self.phase_distance(self.ep.phase.min(1));
    }

    /// The environment pays [`GOAL_REWARD`] on the solving step; the trainer
    /// adds no second 150 on top.
    fn success_reward(&self) -> f32 {
        GOAL_REWARD
    }

    fn phase(&self) -> usize {
        self.ep.phase
    }

    /// End effector in phase 0, object afterwards.
    fn achieved_goal(&self, out: &mut [f32]) {
        let p = if self.ep.phase == 0 {
            self.ep.kin.ee
        } else {
            self.ep.kin.object
        };
        out.copy_from_slice(&p);
    }

    /// Phase 0: end effector at reset → the pre-push point behind the object
    /// at reset (`crate::push`); phase 1: object → goal.
    fn phase_endpoints(&self, p: usize, start: &mut [f32], target: &mut [f32]) {
        let t = &self.ep.task;
        let (s, g) = match p {
            0 => (
                self.ep.start_ee,
                crate::push::pre_push_point(t.object, t.goal),
            ),
            1 => (t.object, t.goal),
            _ => panic!("pusher has 2 phases, asked for phase {p}"),
        };
        start.copy_from_slice(&s);
        target.copy_from_slice(&g);
    }

    /// Phase 0's target is the pre-push point behind the object **where the
    /// object is now**: the arm often nudges the object on its way, and the
    /// key step (`on_pushing_side`) and the exploration term are measured
    /// against the moved object, so the agent's goal follows it. Phase 1's
    /// target, the goal, does not move.
    fn track_target(&self, target: &mut [f32]) {
        if self.ep.phase == 0 {
            target.copy_from_slice(&crate::push::pre_push_point(
                self.ep.kin.object,
                self.ep.task.goal,
            ));
        }
    }

    /// All n obstacles' θ, normalised (x, y ÷ 0.5; w, h ÷ 0.3), in index order.
    fn context(&self, out: &mut [f32]) {
        for (o, t) in out.chunks_exact_mut(4).zip(&self.ep.theta) {
            o.copy_from_slice(&crate::observation::normalise_theta(t));
        }
    }

    /// Clip into the map, then push a point lying within the object's radius
    /// of an obstacle out to that clearance along the shortest axis.
    fn project_subgoal(&self, g: &mut [f32]) {
        self.spec.goal.clip(g);
        let r = crate::world::OBJECT_RADIUS;
        let m = crate::geometry::HALF_MAP - r;
        for _ in 0..4 {
            let mut moved = false;
            for t in &self.ep.theta {
                let h = crate::geometry::half_extents(t);
                let (hx, hy) = (h[0] + r, h[1] + r);
                let (dx, dy) = (g[0] - t[0], g[1] - t[1]);
                if dx.abs() < hx && dy.abs() < hy {
                    if hx - dx.abs() < hy - dy.abs() {
                        g[0] = t[0] + hx.copysign(dx);
                    } else {
                        g[1] = t[1] + hy.copysign(dy);
                    }
                    moved = true;
                }
            }
            g[0] = g[0].clamp(-m, m);
            g[1] = g[1].clamp(-m, m);
            if !moved {
                break;
            }
        }
    }

    /// Restarts the horizon's step count (Ecological RL).
    fn extend_horizon(&mut self) -> bool {
        self.ep.steps = 0;
        true
    }
}
