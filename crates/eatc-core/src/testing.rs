//! Small reference implementations of every trait, for tests, examples and
//! documentation: a 2-D point environment with one movable box obstacle, a
//! greedy agent, a midpoint planner and a generator that counts its calls.
//! They are deliberately simple and fully deterministic.

use crate::{
    ActMode, Agent, Color, Env, EnvGenerator, EnvParams, EnvSpec, GoalEnv, MidpointSample, Overlay,
    Perturbable, Perturbation, Planner, Render, Restore, Rng, Scene, SegmentRecord, Shape, Space,
    Split, Stats, StepOutcome, SuiteSpec, TaskRef, TrainError, Transition,
};
use rand::{Rng as _, SeedableRng};

const STEP: f32 = 0.05;

/// State of [`PointEnv`].
#[derive(Debug, Clone, PartialEq)]
pub struct PointState {
    pos: [f32; 2],
    goal: [f32; 2],
    start: [f32; 2],
    /// Obstacle centre and half extents.
    obstacle: [f32; 4],
    t: usize,
    solved: bool,
}

/// A point in the unit square that moves by at most 0.05 per step toward an
/// action direction, blocked by one axis-aligned box obstacle. One phase:
/// reach the goal (ε = 0.05).
#[derive(Debug, Clone)]
pub struct PointEnv {
    spec: EnvSpec,
    seed: u64,
    s: PointState,
    pspace: Space,
    params: Space,
}

impl PointEnv {
    /// A suite of 4 × 2 training tasks, 2 held-out environments, seeded.
    pub fn new(seed: u64) -> Self {
        let spec = EnvSpec {
            name: "point".into(),
            observation: Space::unbounded(8),
            action: Space::uniform_box(2, -1.0, 1.0),
            goal: Space::uniform_box(2, 0.0, 1.0),
            goal_tolerance: STEP,
            context_dim: 4,
            horizon: 200,
            subtask_budget: 20,
            suite: SuiteSpec {
                train_envs: 4,
                tasks_per_train_env: 2,
                test_envs: 2,
                tasks_per_test_env: 1,
                heldout_tasks_per_train_env: 1,
            },
        };
        let s = PointState {
            pos: [0.1; 2],
            goal: [0.9; 2],
            start: [0.1; 2],
            obstacle: [0.5, 0.5, 0.1, 0.1],
            t: 0,
            solved: false,
        };
        PointEnv {
            spec,
            seed,
            s,
            pspace: Space::uniform_box(2, -1.0, 1.0),
            params: Space::Box {
                low: vec![0.1, 0.1, 0.02, 0.02],
                high: vec![0.9, 0.9, 0.2, 0.2],
            },
        }
    }

    fn inside(o: &[f32; 4], p: [f32; 2], margin: f32) -> bool {
        (p[0] - o[0]).abs() <= o[2] + margin && (p[1] - o[1]).abs() <= o[3] + margin
    }

    fn feasible(&self, o: &[f32; 4]) -> bool {
        !Self::inside(o, self.s.pos, STEP) && !Self::inside(o, self.s.goal, STEP)
    }
}

impl Env for PointEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, task: TaskRef, _rng: &mut Rng, obs: &mut [f32]) {
        assert!(self.spec.suite.contains(task), "unknown task {task:?}");
        let split = match task.split {
            Split::Train | Split::HeldOutTask => 0u64,
            Split::HeldOutEnv => 1,
        };
        let mut layout = Rng::seed_from_u64(self.seed ^ (split << 40) ^ task.env as u64);
        let obstacle = [
            layout.random_range(0.4..0.6),
            layout.random_range(0.4..0.6),
            layout.random_range(0.05..0.15),
            layout.random_range(0.05..0.15),
        ];
        let task_salt = match task.split {
            Split::HeldOutTask => 1000 + task.task as u64,
            _ => task.task as u64,
        };
        let mut t = Rng::seed_from_u64(
            self.seed ^ (split << 40) ^ ((task.env as u64) << 20) ^ task_salt ^ 0xabc,
        );
        let sample = |t: &mut Rng| loop {
            let p = [t.random_range(0.05..0.95), t.random_range(0.05..0.95)];
            if !Self::inside(&obstacle, p, STEP) {
                return p;
            }
        };
        let start = sample(&mut t);
        let goal = sample(&mut t);
        self.s = PointState {
            pos: start,
            goal,
            start,
            obstacle,
            t: 0,
            solved: false,
        };
        self.observe(obs);
    }

    fn step(&mut self, action: &[f32], _rng: &mut Rng, obs: &mut [f32]) -> StepOutcome {
        let mut a = [action[0], action[1]];
        self.spec.action.clip(&mut a);
        let next = [
            (self.s.pos[0] + STEP * a[0]).clamp(0.0, 1.0),
            (self.s.pos[1] + STEP * a[1]).clamp(0.0, 1.0),
        ];
        if !Self::inside(&self.s.obstacle, next, 0.0) {
            self.s.pos = next;
        }
        self.s.t += 1;
        let d = crate::euclidean(&self.s.pos, &self.s.goal);
        let success = d <= STEP;
        self.s.solved |= success;
        self.observe(obs);
        StepOutcome {
            reward: if success { 1.0 } else { 0.0 },
            terminated: success,
            truncated: !success && self.s.t >= self.spec.horizon,
            success,
        }
    }

    fn observe(&self, obs: &mut [f32]) {
        obs[..2].copy_from_slice(&self.s.pos);
        obs[2..4].copy_from_slice(&self.s.goal);
        obs[4..8].copy_from_slice(&self.s.obstacle);
    }
}

impl GoalEnv for PointEnv {
    fn phases(&self) -> usize {
        1
    }
    fn phase(&self) -> usize {
        self.s.solved as usize
    }
    fn achieved_goal(&self, out: &mut [f32]) {
        out.copy_from_slice(&self.s.pos);
    }
    fn phase_endpoints(&self, _p: usize, start: &mut [f32], target: &mut [f32]) {
        start.copy_from_slice(&self.s.start);
        target.copy_from_slice(&self.s.goal);
    }
    fn context(&self, out: &mut [f32]) {
        out.copy_from_slice(&self.s.obstacle);
    }
    fn extend_horizon(&mut self) -> bool {
        self.s.t = 0;
        true
    }
}

impl Perturbable for PointEnv {
    fn params_snapshot(&self) -> Option<Vec<f32>> {
        let mut theta = vec![0.0; self.param_space().flat_dim()];
        self.params(&mut theta);
        Some(theta)
    }
    fn perturbation_space(&self) -> &Space {
        &self.pspace
    }
    fn perturbation_obs(&self, out: &mut [f32]) {
        out.copy_from_slice(&self.s.obstacle);
    }
    fn perturbation_obs_dim(&self) -> usize {
        4
    }
    fn perturb(&mut self, b: &[f32]) -> Perturbation {
        let mut b = [b[0], b[1]];
        self.pspace.clip(&mut b);
        let mut o = self.s.obstacle;
        o[0] = (o[0] + STEP * b[0]).clamp(0.1, 0.9);
        o[1] = (o[1] + STEP * b[1]).clamp(0.1, 0.9);
        if self.feasible(&o) {
            self.s.obstacle = o;
            Perturbation::Accepted
        } else {
            Perturbation::RevertedInfeasible
        }
    }
    fn has_scripted_proposal(&self) -> bool {
        true
    }
    /// Moves the obstacle up and to the right as far as one proposal can.
    fn scripted_proposal(&self, b: &mut [f32]) {
        b.fill(1.0);
    }
}

impl EnvParams for PointEnv {
    fn param_space(&self) -> &Space {
        &self.params
    }
    fn params(&self, out: &mut [f32]) {
        out.copy_from_slice(&self.s.obstacle);
    }
    fn set_params(&mut self, theta: &[f32]) -> Perturbation {
        let mut o = [theta[0], theta[1], theta[2], theta[3]];
        self.params.clip(&mut o);
        if self.feasible(&o) {
            self.s.obstacle = o;
            Perturbation::Accepted
        } else {
            Perturbation::RevertedInfeasible
        }
    }
}

impl Restore for PointEnv {
    type State = PointState;
    fn save_state(&self) -> PointState {
        self.s.clone()
    }
    fn restore_state(&mut self, state: &PointState) {
        self.s = state.clone();
    }
}

impl Render for PointEnv {
    fn render(&self, overlay: &Overlay) -> Scene {
        let o = self.s.obstacle;
        let mut shapes = vec![Shape::Rect {
            min: [o[0] - o[2], o[1] - o[3]],
            max: [o[0] + o[2], o[1] + o[3]],
            fill: Some(Color::rgb(90, 90, 90)),
            stroke: None,
        }];
        if let Some(p) = &overlay.previous_params {
            shapes.push(Shape::Rect {
                min: [p[0] - p[2], p[1] - p[3]],
                max: [p[0] + p[2], p[1] + p[3]],
                fill: None,
                stroke: Some(Color::rgb(200, 0, 0)),
            });
        }
        for path in &overlay.paths {
            shapes.push(Shape::Line {
                points: path.iter().map(|p| [p[0], p[1]]).collect(),
                color: Color::rgb(0, 120, 255),
                width: 2,
            });
        }
        shapes.push(Shape::Circle {
            center: self.s.goal,
            radius: STEP,
            fill: Some(Color::rgb(0, 180, 0)),
            stroke: None,
        });
        shapes.push(Shape::Circle {
            center: self.s.pos,
            radius: 0.02,
            fill: Some(Color::rgb(220, 120, 0)),
            stroke: None,
        });
        Scene {
            bounds: [0.0, 0.0, 1.0, 1.0],
            shapes,
            caption: format!("point t={}", self.s.t),
        }
    }
}

/// Moves straight toward the sub-goal: reads `goal − achieved` from the tail of
/// its input (the trainer's input layout). Counts its calls.
#[derive(Debug, Clone, Default)]
pub struct GreedyAgent {
    /// Transitions observed.
    pub observed: usize,
    /// Gradient updates requested.
    pub updates: usize,
    /// Terminal transitions observed.
    pub terminals: usize,
}

impl Agent for GreedyAgent {
    fn act(&mut self, input: &[f32], _mode: ActMode, _rng: &mut Rng, action: &mut [f32]) {
        let d = &input[input.len() - action.len()..];
        for (a, d) in action.iter_mut().zip(d) {
            *a = (d / STEP).clamp(-1.0, 1.0);
        }
    }
    fn observe(&mut self, t: &Transition<'_>) {
        self.observed += 1;
        self.terminals += t.terminated as usize;
    }
    fn train(&mut self, steps: usize, _rng: &mut Rng) -> Result<Stats, TrainError> {
        self.updates += steps;
        Ok(Stats(vec![("losses/critic".into(), 0.0)]))
    }
}

/// Its counters, as `greedy.json`.
impl crate::Persist for GreedyAgent {
    fn save(&self, dir: &std::path::Path) -> Result<(), crate::PersistError> {
        crate::trainer::save_json(
            dir,
            "greedy.json",
            &(self.observed, self.updates, self.terminals),
        )
    }
    fn load(&mut self, dir: &std::path::Path) -> Result<(), crate::PersistError> {
        let (o, u, t) = crate::trainer::load_json(dir, "greedy.json")?;
        (self.observed, self.updates, self.terminals) = (o, u, t);
        Ok(())
    }
}

/// Proposes the midpoint of its two goals, optionally with uniform noise; cost
/// model = Euclidean distance / 0.05. Counts its calls.
#[derive(Debug, Clone, Default)]
pub struct MidpointPlanner {
    /// Uniform noise amplitude added to exploring proposals.
    pub noise: f32,
    /// Proposals made.
    pub proposals: usize,
    /// Training calls and the midpoints they were given.
    pub trained: Vec<Vec<MidpointSample>>,
}

impl Planner for MidpointPlanner {
    fn propose(
        &mut self,
        a: &[f32],
        b: &[f32],
        _ctx: &[f32],
        mode: ActMode,
        rng: &mut Rng,
        out: &mut [f32],
    ) {
        self.proposals += 1;
        for ((o, a), b) in out.iter_mut().zip(a).zip(b) {
            let n = if mode == ActMode::Explore && self.noise > 0.0 {
                rng.random_range(-self.noise..self.noise)
            } else {
                0.0
            };
            *o = 0.5 * (a + b) + n;
        }
    }
    fn segment_cost(&self, a: &[f32], b: &[f32], _ctx: &[f32]) -> f32 {
        crate::euclidean(a, b) / STEP
    }
    fn train(
        &mut self,
        midpoints: &[MidpointSample],
        _segments: &[SegmentRecord],
        _rng: &mut Rng,
    ) -> Result<Stats, TrainError> {
        self.trained.push(midpoints.to_vec());
        Ok(Stats::default())
    }
}

/// A generator proposing random perturbations; counts its calls and rewards.
#[derive(Debug, Clone, Default)]
pub struct CountingGenerator {
    /// Proposals made.
    pub proposals: usize,
    /// Rewards received, with the `last` flag.
    pub rewards: Vec<(f32, bool)>,
    /// Training calls.
    pub updates: usize,
    /// The state of every proposal, in order.
    pub states: Vec<Vec<f32>>,
}

impl EnvGenerator for CountingGenerator {
    fn propose(&mut self, state: &[f32], _mode: ActMode, rng: &mut Rng, b: &mut [f32]) {
        self.proposals += 1;
        self.states.push(state.to_vec());
        for v in b.iter_mut() {
            *v = rng.random_range(-1.0..1.0);
        }
    }
    fn reward(&mut self, r_e: f32, last: bool) {
        self.rewards.push((r_e, last));
    }
    fn train(&mut self, _rng: &mut Rng) -> Result<Stats, TrainError> {
        self.updates += 1;
        Ok(Stats::default())
    }
}
