//! Deterministic generation of layouts (walls, trees, stones) and tasks (the
//! agent and the task's objects) from the suite seed.
//!
//! A layout depends on `(seed, family, env)` where the family is `train` for
//! [`Split::Train`] and [`Split::HeldOutTask`] (same layouts, new tasks) and
//! `test` for [`Split::HeldOutEnv`]. A task depends on `(seed, split, env, task)`.

use crate::cell::{Cell, Dir, Pos, CELLS, MAX_OBSTACLES, SIZE};
use crate::config::{GridConfig, GridError, TaskKind};
use crate::feasibility::{distances, feasible, reach, walkable};
use crate::state::{GridState, Status};
use eatc_core::{rng_from_seed, Rng, Split, TaskRef};
use rand::Rng as _;

const ATTEMPTS: usize = 1000;

/// Hash a tuple of integers into one seed.
pub(crate) fn mix(parts: &[u64]) -> u64 {
    eatc_core::hash_seed(0x4752_4944_574F_524C, parts)
}

/// A layout: border and interior walls plus the movable obstacles.
#[derive(Debug, Clone)]
pub(crate) struct Layout {
    pub grid: [Cell; CELLS],
    pub obstacles: [Pos; MAX_OBSTACLES],
    pub n_obstacles: u8,
}

fn random_empty_interior(grid: &[Cell; CELLS], rng: &mut Rng) -> Option<Pos> {
    let free: Vec<Pos> = (0..CELLS)
        .map(Pos::from_index)
        .filter(|p| p.interior() && grid[p.index()] == Cell::Empty)
        .collect();
    (!free.is_empty()).then(|| free[rng.random_range(0..free.len())])
}

/// The layout of environment `env` of a family (0 train, 1 test).
pub(crate) fn layout(cfg: &GridConfig, family: u64, env: usize) -> Result<Layout, GridError> {
    let mut rng = rng_from_seed(mix(&[cfg.seed, 0x1A70, family, env as u64]));
    for _ in 0..ATTEMPTS {
        let mut grid = [Cell::Empty; CELLS];
        for (i, c) in grid.iter_mut().enumerate() {
            if !Pos::from_index(i).interior() {
                *c = Cell::Wall;
            }
        }
        for _ in 0..cfg.wall_segments {
            let horizontal = rng.random_bool(0.5);
            let (lx, ly) = if horizontal { (3, 1) } else { (1, 3) };
            let x0 = rng.random_range(1..=(SIZE - 1 - lx));
            let y0 = rng.random_range(1..=(SIZE - 1 - ly));
            for k in 0..3 {
                let (x, y) = if horizontal {
                    (x0 + k, y0)
                } else {
                    (x0, y0 + k)
                };
                grid[y * SIZE + x] = Cell::Wall;
            }
        }
        let mut obstacles = [Pos::new(0, 0); MAX_OBSTACLES];
        let n = cfg.trees + cfg.stones;
        let mut ok = true;
        for (k, slot) in obstacles.iter_mut().enumerate().take(n) {
            let Some(p) = random_empty_interior(&grid, &mut rng) else {
                ok = false;
                break;
            };
            grid[p.index()] = if k < cfg.trees {
                Cell::Tree
            } else {
                Cell::Stone
            };
            *slot = p;
        }
        if !ok {
            continue;
        }
        // the free interior must be one connected region
        let free = walkable(&grid);
        let Some(first) = (0..CELLS).find(|i| free >> i & 1 == 1) else {
            continue;
        };
        if reach(Pos::from_index(first), free) == free && free.count_ones() >= 20 {
            return Ok(Layout {
                grid,
                obstacles,
                n_obstacles: n as u8,
            });
        }
    }
    Err(GridError::Generation {
        what: "layout",
        seed: cfg.seed,
        index: env,
    })
}

/// Split tag of a task seed.
const fn split_tag(s: Split) -> u64 {
    match s {
        Split::Train => 1,
        Split::HeldOutEnv => 2,
        Split::HeldOutTask => 3,
    }
}

/// The layout family of a split.
pub(crate) const fn family(s: Split) -> u64 {
    match s {
        Split::Train | Split::HeldOutTask => 0,
        Split::HeldOutEnv => 1,
    }
}

/// The key-step target cells of a task whose objects were placed at `placed`
/// (in [`task_state`]'s object order) with the agent at `agent`: the placed
/// cells themselves, except in scavenging, where the food nearer the agent
/// (BFS steps to a neighbour of it, ties to the first placed) comes first and
/// the third slot repeats the second food.
pub(crate) fn phase_targets(
    kind: TaskKind,
    grid: &[Cell; CELLS],
    agent: Pos,
    placed: [Pos; 3],
) -> [Pos; 3] {
    let mut targets = placed;
    if kind == TaskKind::Scavenging {
        let dist = distances(agent, walkable(grid) | 1u128 << agent.index());
        let near = |p: Pos| {
            Dir::ALL
                .iter()
                .filter_map(|d| p.step(*d))
                .map(|n| dist[n.index()])
                .min()
                .unwrap_or(u16::MAX)
        };
        if near(placed[1]) < near(placed[0]) {
            targets.swap(0, 1);
        }
        targets[2] = targets[1];
    }
    targets
}

/// The objects [`task_state`] places for `kind`, in order (the third of
/// scavenging is the predator, not a key-step object).
pub(crate) const fn task_objects(kind: TaskKind) -> [Cell; 3] {
    match kind {
        TaskKind::Hunting => [Cell::Wood, Cell::Metal, Cell::Deer],
        TaskKind::Scavenging => [Cell::Food, Cell::Food, Cell::Predator],
        TaskKind::Salad => [Cell::Lettuce, Cell::Tomato, Cell::Plate],
    }
}

/// The start state of `task` on `layout`; the dynamics RNG is seeded from `dyn_seed`.
pub(crate) fn task_state(
    cfg: &GridConfig,
    kind: TaskKind,
    layout: &Layout,
    task: TaskRef,
    dyn_seed: u64,
) -> Result<GridState, GridError> {
    let mut rng = rng_from_seed(mix(&[
        cfg.seed,
        0x7A5C,
        split_tag(task.split),
        task.env as u64,
        task.task as u64,
        kind as u64,
    ]));
    for _ in 0..ATTEMPTS {
        let mut grid = layout.grid;
        let Some(agent) = random_empty_interior(&grid, &mut rng) else {
            break;
        };
        // keep the agent's cell free while placing objects
        grid[agent.index()] = Cell::Wall;
        let objects = task_objects(kind);
        let mut placed = [agent; 3];
        let mut ok = true;
        for (k, obj) in objects.iter().enumerate() {
            let p = if *obj == Cell::Predator {
                let far: Vec<Pos> = (0..CELLS)
                    .map(Pos::from_index)
                    .filter(|p| {
                        p.interior()
                            && grid[p.index()] == Cell::Empty
                            && p.manhattan(agent) >= cfg.predator_min_distance
                    })
                    .collect();
                (!far.is_empty()).then(|| far[rng.random_range(0..far.len())])
            } else {
                random_empty_interior(&grid, &mut rng)
            };
            let Some(p) = p else {
                ok = false;
                break;
            };
            grid[p.index()] = *obj;
            placed[k] = p;
        }
        grid[agent.index()] = Cell::Empty;
        if !ok || !feasible(&grid, agent, kind) {
            continue;
        }
        let targets = phase_targets(kind, &grid, agent, placed);
        let (deer, predator) = match kind {
            TaskKind::Hunting => (Some(placed[2]), None),
            TaskKind::Scavenging => (None, Some(placed[2])),
            TaskKind::Salad => (None, None),
        };
        return Ok(GridState {
            grid,
            agent,
            facing: Dir::North,
            inventory: Cell::Empty,
            phase: 0,
            steps: 0,
            visited: 1u128 << agent.index(),
            status: Status::Running,
            deer,
            deer_home: deer.unwrap_or(agent),
            predator,
            obstacles: layout.obstacles,
            n_obstacles: layout.n_obstacles,
            start: agent,
            targets,
            episode_return: 0.0,
            rng: rng_from_seed(dyn_seed),
            task,
        });
    }
    Err(GridError::Generation {
        what: "task",
        seed: cfg.seed,
        index: task.env,
    })
}
