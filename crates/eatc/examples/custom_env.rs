//! Bring your own simulator: a 2-D point-mass maze defined here, outside the
//! workspace's simulator crates, trained with EAT-C through the public API
//! alone (the traits of `eatc-core`, SAC from `eatc-rl`, the planner and the
//! generator). See docs/EXTENDING.md for a walk-through.
//!
//! `cargo run --release -p eatc --example custom_env` trains at a smoke-sized
//! budget (under a minute) and prints the evaluation; `-- --steps N` trains longer.
#![allow(clippy::print_stdout, reason = "an example prints its results")]

use eatc_core::trainer::{agent_input_dim, Trainer, TrainerConfig};
use eatc_core::{
    Env, EnvSpec, GoalEnv, Perturbable, Perturbation, Restore, Rng, Space, Split, StepOutcome,
    SuiteSpec, TaskRef,
};
use eatc_envgen::{AdversarialGenerator, EnvGenConfig};
use eatc_planner::{PathPlanner, PlannerConfig};
use eatc_rl::{Sac, SacConfig};
use rand::{Rng as _, SeedableRng};

/// Boxes: centre x, y and half extents w, h.
const N_BOXES: usize = 3;
const SPEED: f32 = 0.04;
const EPS: f32 = 0.06;

/// The maze's whole state (positions, boxes, step counter).
#[derive(Debug, Clone, PartialEq)]
struct MazeState {
    pos: [f32; 2],
    start: [f32; 2],
    goal: [f32; 2],
    boxes: [[f32; 4]; N_BOXES],
    t: usize,
    solved: bool,
}

/// A point mass in the unit square with box obstacles; one phase: reach the goal.
struct PointMaze {
    spec: EnvSpec,
    seed: u64,
    s: MazeState,
    pspace: Space,
}

impl PointMaze {
    fn new(seed: u64) -> Self {
        let obs_dim = 4 + 4 * N_BOXES;
        let spec = EnvSpec {
            name: "point-maze".into(),
            observation: Space::unbounded(obs_dim),
            action: Space::uniform_box(2, -1.0, 1.0),
            goal: Space::uniform_box(2, 0.0, 1.0),
            goal_tolerance: EPS,
            context_dim: 4 * N_BOXES,
            horizon: 120,
            subtask_budget: 25,
            suite: SuiteSpec {
                train_envs: 20,
                tasks_per_train_env: 4,
                test_envs: 10,
                tasks_per_test_env: 1,
                heldout_tasks_per_train_env: 1,
            },
        };
        let s = MazeState {
            pos: [0.0; 2],
            start: [0.0; 2],
            goal: [0.0; 2],
            boxes: [[0.5, 0.5, 0.05, 0.05]; N_BOXES],
            t: 0,
            solved: false,
        };
        // the generator nudges the 3 boxes' centres by at most 0.03 (Eq. 5 with β·range)
        PointMaze {
            spec,
            seed,
            s,
            pspace: Space::uniform_box(2 * N_BOXES, -1.0, 1.0),
        }
    }

    fn blocked(boxes: &[[f32; 4]], p: [f32; 2], margin: f32) -> bool {
        boxes
            .iter()
            .any(|b| (p[0] - b[0]).abs() <= b[2] + margin && (p[1] - b[1]).abs() <= b[3] + margin)
    }
}

impl Env for PointMaze {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, task: TaskRef, _rng: &mut Rng, obs: &mut [f32]) {
        let split = match task.split {
            Split::HeldOutEnv => 1u64,
            _ => 0,
        };
        let mut layout = Rng::seed_from_u64(self.seed ^ (split << 32) ^ task.env as u64);
        let mut boxes = [[0.0; 4]; N_BOXES];
        for b in &mut boxes {
            *b = [
                layout.random_range(0.25..0.75),
                layout.random_range(0.25..0.75),
                layout.random_range(0.03..0.12),
                layout.random_range(0.03..0.12),
            ];
        }
        let salt = if task.split == Split::HeldOutTask {
            1 << 20
        } else {
            0
        };
        let mut t = Rng::seed_from_u64(
            self.seed ^ (split << 32) ^ ((task.env as u64) << 8) ^ (task.task as u64 + salt) ^ 0x77,
        );
        let free = |t: &mut Rng| loop {
            let p = [t.random_range(0.05..0.95), t.random_range(0.05..0.95)];
            if !Self::blocked(&boxes, p, 0.02) {
                return p;
            }
        };
        let start = free(&mut t);
        let goal = free(&mut t);
        self.s = MazeState {
            pos: start,
            start,
            goal,
            boxes,
            t: 0,
            solved: false,
        };
        self.observe(obs);
    }

    fn step(&mut self, action: &[f32], _rng: &mut Rng, obs: &mut [f32]) -> StepOutcome {
        let next = [
            (self.s.pos[0] + SPEED * action[0].clamp(-1.0, 1.0)).clamp(0.0, 1.0),
            (self.s.pos[1] + SPEED * action[1].clamp(-1.0, 1.0)).clamp(0.0, 1.0),
        ];
        if !Self::blocked(&self.s.boxes, next, 0.0) {
            self.s.pos = next;
        }
        self.s.t += 1;
        let success = eatc_core::euclidean(&self.s.pos, &self.s.goal) <= EPS;
        self.s.solved |= success;
        self.observe(obs);
        StepOutcome {
            reward: if success { 150.0 } else { 0.0 },
            terminated: success,
            truncated: !success && self.s.t >= self.spec.horizon,
            success,
        }
    }

    fn observe(&self, obs: &mut [f32]) {
        obs[..2].copy_from_slice(&self.s.pos);
        obs[2..4].copy_from_slice(&self.s.goal);
        for (i, b) in self.s.boxes.iter().enumerate() {
            obs[4 + 4 * i..8 + 4 * i].copy_from_slice(b);
        }
    }
}

impl GoalEnv for PointMaze {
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
        for (i, b) in self.s.boxes.iter().enumerate() {
            out[4 * i..4 * i + 4].copy_from_slice(b);
        }
    }
}

impl Perturbable for PointMaze {
    fn perturbation_space(&self) -> &Space {
        &self.pspace
    }
    fn perturbation_obs(&self, out: &mut [f32]) {
        self.context(out);
    }
    fn perturbation_obs_dim(&self) -> usize {
        4 * N_BOXES
    }
    fn perturb(&mut self, b: &[f32]) -> Perturbation {
        let mut boxes = self.s.boxes;
        for (i, bx) in boxes.iter_mut().enumerate() {
            bx[0] = (bx[0] + 0.03 * b[2 * i].clamp(-1.0, 1.0)).clamp(0.1, 0.9);
            bx[1] = (bx[1] + 0.03 * b[2 * i + 1].clamp(-1.0, 1.0)).clamp(0.1, 0.9);
        }
        // feasible: the point and the goal stay outside every box
        if Self::blocked(&boxes, self.s.pos, 0.01) || Self::blocked(&boxes, self.s.goal, EPS) {
            return Perturbation::RevertedInfeasible;
        }
        self.s.boxes = boxes;
        Perturbation::Accepted
    }
}

impl Restore for PointMaze {
    type State = MazeState;
    fn save_state(&self) -> MazeState {
        self.s.clone()
    }
    fn restore_state(&mut self, state: &MazeState) {
        self.s = state.clone();
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let steps: u64 = std::env::args()
        .skip_while(|a| a != "--steps")
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(6_000);
    let seed = 0;
    let env = PointMaze::new(seed);
    let spec = env.spec().clone();
    let mut rng = eatc_core::rng_from_seed(seed);
    let sac = SacConfig {
        hidden: vec![64, 64],
        batch_size: 64,
        learning_starts: 200,
        buffer_capacity: 50_000,
        ..SacConfig::default()
    };
    let agent = Sac::new(sac, agent_input_dim(&env), &spec.action, 0, &mut rng)?;
    let planner = PathPlanner::new(
        PlannerConfig {
            hidden: vec![32, 32],
            ..Default::default()
        },
        &spec.goal,
        spec.context_dim,
        spec.goal_tolerance,
        &mut rng,
    )?;
    let generator = AdversarialGenerator::for_env(EnvGenConfig::default(), &env, &mut rng)?;
    let cfg = TrainerConfig {
        depth: 2,
        total_env_steps: steps,
        episodes_per_task: 2,
        ..TrainerConfig::default()
    };
    let mut trainer = Trainer::new(env, agent, planner, generator, cfg, seed);
    let before = trainer.evaluate(10)?;
    let t0 = std::time::Instant::now();
    while !trainer.done() {
        trainer.train_task()?;
    }
    let after = trainer.evaluate(10)?;
    let c = trainer.take_counters();
    println!(
        "point-maze: {} env steps in {:.1} s; success on new environments {:.2} -> {:.2}, on new tasks {:.2} -> {:.2}; generator proposals {} ({} infeasible), REACH re-plans {}",
        trainer.env_steps(),
        t0.elapsed().as_secs_f64(),
        before.heldout_env.success_rate,
        after.heldout_env.success_rate,
        before.heldout_task.success_rate,
        after.heldout_task.success_rate,
        c.proposals,
        c.infeasible,
        c.replans
    );
    Ok(())
}
