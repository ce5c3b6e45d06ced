//! A scripted breadth-first-search policy with full state access: it walks to
//! the object of the next key step, faces it and picks it up / places onto
//! it. In scavenging it keeps out of the predator's reach (cells within
//! Manhattan distance 1 of it) when it can. It is a reference that the tasks are
//! solvable (tests require ≥ 95 % of the test environments solved), not a
//! learner.
//!
//! ```
//! use eatc_gridworld::{solver, GridConfig, GridEnv, TaskKind};
//! use eatc_core::{Split, TaskRef};
//! let mut env = GridEnv::new(TaskKind::Salad, GridConfig::default()).unwrap();
//! let out = solver::solve(&mut env, TaskRef { split: Split::HeldOutEnv, env: 0, task: 0 }, 1);
//! assert!(out.success);
//! ```

use crate::action::Action;
use crate::cell::{Cell, Dir, Pos, CELLS};
use crate::config::TaskKind;
use crate::env::GridEnv;
use crate::feasibility::{dilate, mask_of};
use crate::state::Status;
use eatc_core::TaskRef;

/// What [`solve`] achieved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOutcome {
    /// All key steps done.
    pub success: bool,
    /// Steps taken.
    pub steps: usize,
    /// Sum of rewards.
    pub episode_return: f32,
    /// How the episode ended.
    pub status: Status,
}

/// The object kind to walk to and the action to apply on it, given the task
/// and what the agent carries. `None`: carrying something useless (drop it).
fn wanted(kind: TaskKind, env: &GridEnv) -> Option<(Cell, Action)> {
    let s = env.state();
    let on_grid = |c: Cell| s.grid.contains(&c);
    match (kind, s.inventory) {
        (TaskKind::Scavenging, _) => Some((Cell::Food, Action::PickUp)),
        (TaskKind::Hunting, Cell::Empty) => Some(if on_grid(Cell::Axe) {
            (Cell::Axe, Action::PickUp)
        } else {
            (Cell::Wood, Action::PickUp)
        }),
        (TaskKind::Hunting, Cell::Wood) => Some((Cell::Metal, Action::Place)),
        (TaskKind::Hunting, Cell::Axe) => Some((Cell::Deer, Action::Place)),
        (TaskKind::Salad, Cell::Empty) => Some(if on_grid(Cell::Salad) {
            (Cell::Salad, Action::PickUp)
        } else {
            (Cell::Lettuce, Action::PickUp)
        }),
        (TaskKind::Salad, Cell::Lettuce) => Some((Cell::Tomato, Action::Place)),
        (TaskKind::Salad, Cell::Salad) => Some((Cell::Plate, Action::Place)),
        _ => None,
    }
}

/// Multi-source BFS distances over `passable` from the cells of `sources`.
fn distances_from(sources: u128, passable: u128) -> [u16; CELLS] {
    let mut dist = [u16::MAX; CELLS];
    let mut queue = [0u8; CELLS];
    let (mut head, mut tail) = (0, 0);
    for (i, d) in dist.iter_mut().enumerate() {
        if sources >> i & 1 == 1 {
            *d = 0;
            queue[tail] = i as u8;
            tail += 1;
        }
    }
    while head < tail {
        let i = queue[head] as usize;
        head += 1;
        for d in Dir::ALL {
            if let Some(n) = Pos::from_index(i).step(d) {
                let j = n.index();
                if dist[j] == u16::MAX && passable >> j & 1 == 1 {
                    dist[j] = dist[i] + 1;
                    queue[tail] = j as u8;
                    tail += 1;
                }
            }
        }
    }
    dist
}

/// An action that changes nothing in the current state.
fn wait(env: &GridEnv) -> Action {
    let s = env.state();
    if s.inventory == Cell::Empty {
        Action::Place
    } else if s.grid[s.faced().index()] != Cell::Food {
        Action::PickUp
    } else {
        Action::Place
    }
}

/// The solver's next action in the current state.
pub fn next_action(env: &GridEnv) -> Action {
    let s = env.state();
    let agent = s.agent;
    let Some((target, act)) = wanted(env.kind(), env) else {
        // drop what is carried on a free faced cell, else turn to a free one
        if s.grid[s.faced().index()] == Cell::Empty {
            return Action::Place;
        }
        return Dir::ALL
            .into_iter()
            .find(|d| {
                agent
                    .step(*d)
                    .is_some_and(|p| s.grid[p.index()] == Cell::Empty)
            })
            .map_or_else(|| wait(env), Action::Move);
    };
    let targets = mask_of(&s.grid, |c| c == target);
    if targets == 0 {
        return wait(env);
    }
    // the predator catches the agent when it acts this step and the agent
    // ends the step next to it
    let acting = s.predator.is_some() && (s.steps + 1) % env.config().predator_period == 0;
    let unsafe_at = |c: Pos| acting && s.predator.is_some_and(|p| c.manhattan(p) <= 1);
    // adjacent to a target: face it, then act
    if !unsafe_at(agent) {
        for d in Dir::ALL {
            if let Some(p) = agent.step(d) {
                if targets >> p.index() & 1 == 1 {
                    return if s.facing == d { act } else { Action::Move(d) };
                }
            }
        }
    }
    let empty = mask_of(&s.grid, |c| c == Cell::Empty);
    let near_predator = s.predator.map_or(0, |p| dilate(1u128 << p.index()));
    for passable in [empty & !near_predator, empty] {
        let goals = dilate(targets) & passable;
        let dist = distances_from(goals, passable);
        let best = Dir::ALL
            .into_iter()
            .filter_map(|d| agent.step(d).map(|p| (dist[p.index()], d, p)))
            .filter(|(dd, _, p)| *dd != u16::MAX && !unsafe_at(*p))
            .map(|(dd, d, _)| (dd, d))
            .min();
        if let Some((_, d)) = best {
            return Action::Move(d);
        }
    }
    // no safe path now (the deer or the predator blocks the way): step away
    // from the predator if there is one, else wait
    if let Some(p) = s.predator {
        let away = Dir::ALL
            .into_iter()
            .filter_map(|d| agent.step(d).map(|n| (n, d)))
            .filter(|(n, _)| s.grid[n.index()] == Cell::Empty)
            .max_by_key(|(n, _)| n.manhattan(p));
        if let Some((n, d)) = away {
            if n.manhattan(p) > agent.manhattan(p) || unsafe_at(agent) {
                return Action::Move(d);
            }
        }
    }
    wait(env)
}

/// Reset to `task` (deer/predator RNG seeded with `dyn_seed`) and run the
/// solver until the episode ends.
pub fn solve(env: &mut GridEnv, task: TaskRef, dyn_seed: u64) -> SolveOutcome {
    env.reset_with_seed(task, dyn_seed);
    loop {
        let a = next_action(env);
        let out = env.act(a);
        if out.terminated || out.truncated {
            let s = env.state();
            return SolveOutcome {
                success: out.success,
                steps: s.steps(),
                episode_return: s.episode_return(),
                status: s.status(),
            };
        }
    }
}
