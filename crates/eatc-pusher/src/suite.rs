//! The seeded task suite: obstacle layouts per environment and tasks
//! (robot start, object, goal) per layout, exactly as docs/DESIGN.md §4.2.
//!
//! Layouts: θ_i drawn uniformly from Table 3's initial range (obstacles may
//! overlap each other). Tasks: goal x, y ~ U(−0.35, −0.2), object x, y ~
//! U(−0.15, 0.1), robot x, y ~ U(−0.05, 0.3), resampled until nothing overlaps
//! (base, stretched-out arm, object and the goal disc are clear of obstacles,
//! walls and each other), neither phase is already complete, and the
//! feasibility check passes (base connectivity and
//! push feasibility, `crate::feasibility::Feasibility`; the rules are
//! `crate::placement`). Training and held-out-task splits share the
//! training layouts; every (split, env, task) has its own RNG stream.

use crate::feasibility::Feasibility;
use crate::geometry::{table3, Theta};
use crate::placement::placement_valid;
use crate::PusherError;
use eatc_core::{rng_from_seed, splitmix64, Rng, Split};
use rand::Rng as _;

pub use crate::placement::{robot_clear_of_box, Task, CLEARANCE};

const LAYOUT_ATTEMPTS: usize = 1000;
const TASK_ATTEMPTS: usize = 10_000;
const PROBE_ATTEMPTS: usize = 200;

fn stream(seed: u64, tag: u64, a: u64, b: u64) -> Rng {
    let mix = splitmix64;
    rng_from_seed(mix(
        mix(mix(seed ^ mix(tag)) ^ a) ^ b.wrapping_mul(0x2545_f491_4f6c_dd1d)
    ))
}

fn split_tag(split: Split) -> u64 {
    match split {
        Split::Train => 1,
        Split::HeldOutEnv => 2,
        Split::HeldOutTask => 3,
    }
}

fn uniform2(rng: &mut Rng, lo: f32, hi: f32) -> [f32; 2] {
    [rng.random_range(lo..hi), rng.random_range(lo..hi)]
}

/// Draw one obstacle layout from Table 3's initial range.
pub fn draw_layout(rng: &mut Rng, n: usize) -> Vec<Theta> {
    (0..n)
        .map(|_| {
            let mut t = [0.0; 4];
            for k in 0..4 {
                t[k] = rng.random_range(table3::INIT_LOW[k]..table3::INIT_HIGH[k]);
            }
            t
        })
        .collect()
}

/// Try up to `attempts` times to draw a valid task on `obstacles`.
pub fn draw_task(
    rng: &mut Rng,
    obstacles: &[Theta],
    tolerance: f32,
    grid: &mut Feasibility,
    attempts: usize,
) -> Option<Task> {
    for _ in 0..attempts {
        let goal = uniform2(rng, -0.35, -0.2);
        let object = uniform2(rng, -0.15, 0.1);
        let robot = uniform2(rng, -0.05, 0.3);
        let task = Task {
            robot,
            object,
            goal,
        };
        if placement_valid(&task, obstacles, tolerance, grid) {
            return Some(task);
        }
    }
    None
}

/// All layouts and tasks of a suite.
#[derive(Debug, Clone)]
pub struct Suite {
    /// Training layouts (shared by [`Split::Train`] and [`Split::HeldOutTask`]).
    pub train_layouts: Vec<Vec<Theta>>,
    /// Held-out layouts.
    pub test_layouts: Vec<Vec<Theta>>,
    /// Tasks per split, indexed `[env][task]`.
    pub train_tasks: Vec<Vec<Task>>,
    /// Held-out environment tasks.
    pub test_tasks: Vec<Vec<Task>>,
    /// New tasks on the training layouts.
    pub heldout_tasks: Vec<Vec<Task>>,
}

/// The layouts of environments `envs` of `split`'s stream (an index is the
/// environment's place in the stream, not in the split).
fn layouts(
    seed: u64,
    split: Split,
    envs: std::ops::Range<usize>,
    n: usize,
    tolerance: f32,
    grid: &mut Feasibility,
) -> Result<Vec<Vec<Theta>>, PusherError> {
    envs.map(|e| {
        for attempt in 0..LAYOUT_ATTEMPTS {
            let mut rng = stream(seed, 100 + split_tag(split), e as u64, attempt as u64);
            let layout = draw_layout(&mut rng, n);
            // a layout is kept if a probe task can be drawn on it quickly
            if draw_task(&mut rng, &layout, tolerance, grid, PROBE_ATTEMPTS).is_some() {
                return Ok(layout);
            }
        }
        Err(PusherError::SamplingFailed {
            what: "layout",
            split: format!("{split:?}"),
            env: e,
            attempts: LAYOUT_ATTEMPTS,
        })
    })
    .collect()
}

/// `per_env` tasks on each of `layouts`, the first of which is environment
/// `first` of `split`'s stream.
fn tasks(
    seed: u64,
    split: Split,
    layouts: &[Vec<Theta>],
    first: usize,
    per_env: usize,
    tolerance: f32,
    grid: &mut Feasibility,
) -> Result<Vec<Vec<Task>>, PusherError> {
    layouts
        .iter()
        .enumerate()
        .map(|(i, layout)| {
            let e = first + i;
            (0..per_env)
                .map(|k| {
                    let mut rng = stream(seed, split_tag(split), e as u64, k as u64);
                    draw_task(&mut rng, layout, tolerance, grid, TASK_ATTEMPTS).ok_or_else(|| {
                        PusherError::SamplingFailed {
                            what: "task",
                            split: format!("{split:?}"),
                            env: e,
                            attempts: TASK_ATTEMPTS,
                        }
                    })
                })
                .collect()
        })
        .collect()
}

impl Suite {
    /// Generate the whole suite of `config` (deterministic in the seed).
    pub fn generate(config: &crate::PusherConfig) -> Result<Self, PusherError> {
        let mut grid = Feasibility::new(config.grid_cell);
        let (s, n, tol) = (config.seed, config.n_obstacles, config.goal_tolerance);
        let first = config.first_train_env;
        let train_range = first..first + config.train_envs;
        let train_layouts = layouts(s, Split::Train, train_range, n, tol, &mut grid)?;
        let test_layouts = layouts(s, Split::HeldOutEnv, 0..config.test_envs, n, tol, &mut grid)?;
        let train_tasks = tasks(
            s,
            Split::Train,
            &train_layouts,
            first,
            config.tasks_per_train_env,
            tol,
            &mut grid,
        )?;
        let test_tasks = tasks(
            s,
            Split::HeldOutEnv,
            &test_layouts,
            0,
            config.tasks_per_test_env,
            tol,
            &mut grid,
        )?;
        let heldout_tasks = tasks(
            s,
            Split::HeldOutTask,
            &train_layouts,
            first,
            config.heldout_tasks_per_train_env,
            tol,
            &mut grid,
        )?;
        Ok(Suite {
            train_layouts,
            test_layouts,
            train_tasks,
            test_tasks,
            heldout_tasks,
        })
    }

    /// Layout and task of `task` (which must lie in the suite).
    pub fn get(&self, task: eatc_core::TaskRef) -> (&[Theta], Task) {
        match task.split {
            Split::Train => (
                &self.train_layouts[task.env],
                self.train_tasks[task.env][task.task],
            ),
            Split::HeldOutEnv => (
                &self.test_layouts[task.env],
                self.test_tasks[task.env][task.task],
            ),
            Split::HeldOutTask => (
                &self.train_layouts[task.env],
                self.heldout_tasks[task.env][task.task],
            ),
        }
    }
}
