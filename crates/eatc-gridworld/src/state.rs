//! The complete state of one gridworld episode, its step rules and the
//! observation builder.

use crate::action::Action;
use crate::cell::{recipe, Cell, Dir, Pos, CELLS, MAX_OBSTACLES, SIZE, VIEW_CHANNELS};
use crate::config::{GridConfig, TaskKind, EXPLORATION_UNIT};
use eatc_core::{Rng, TaskRef};
use rand::RngCore;

/// Side of the egocentric view.
pub const VIEW: usize = 5;
/// Length of the flattened one-hot view (`5 · 5 · 13`).
pub const VIEW_LEN: usize = VIEW * VIEW * VIEW_CHANNELS;
/// Length of the inventory one-hot (nothing, wood, axe, lettuce, salad).
pub const INVENTORY_LEN: usize = 5;
/// Length of the facing-direction one-hot (west, east, north, south).
pub const FACING_LEN: usize = 4;
/// Length of the key-step progress one-hot (0, 1, 2 or 3 key steps done).
pub const PROGRESS_LEN: usize = 4;
/// Observation length: view, inventory, facing, progress (`325 + 5 + 4 + 4`).
pub const OBS_DIM: usize = VIEW_LEN + INVENTORY_LEN + FACING_LEN + PROGRESS_LEN;

/// How an episode stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// Still running.
    Running,
    /// Every key step done (terminated, success).
    Solved,
    /// The predator caught the agent (terminated, no success).
    Caught,
    /// The horizon was reached (truncated).
    Truncated,
}

/// The whole state of an episode: grid, agent, moving animals, progress and
/// the RNG that drives the deer and the predator. [`eatc_core::Restore`]
/// saves and restores it whole.
#[derive(Debug, Clone, PartialEq)]
pub struct GridState {
    pub(crate) grid: [Cell; CELLS],
    pub(crate) agent: Pos,
    pub(crate) facing: Dir,
    pub(crate) inventory: Cell,
    pub(crate) phase: u8,
    pub(crate) steps: u32,
    pub(crate) visited: u128,
    pub(crate) status: Status,
    pub(crate) deer: Option<Pos>,
    pub(crate) deer_home: Pos,
    pub(crate) predator: Option<Pos>,
    pub(crate) obstacles: [Pos; MAX_OBSTACLES],
    pub(crate) n_obstacles: u8,
    pub(crate) start: Pos,
    pub(crate) targets: [Pos; 3],
    pub(crate) episode_return: f32,
    pub(crate) rng: Rng,
    pub(crate) task: TaskRef,
}

/// The inventory one-hot slot of a carried object.
const fn inventory_slot(c: Cell) -> usize {
    match c {
        Cell::Wood => 1,
        Cell::Axe => 2,
        Cell::Lettuce => 3,
        Cell::Salad => 4,
        _ => 0,
    }
}

/// `p` as a fixed-point threshold for a `u32` draw.
#[inline]
fn threshold(p: f32) -> u64 {
    (p as f64 * 4_294_967_296.0) as u64
}

impl GridState {
    /// Content of a cell (the agent is not a content).
    pub fn cell(&self, p: Pos) -> Cell {
        self.grid[p.index()]
    }
    /// The whole grid, row-major from the south-west corner (`y * 10 + x`).
    pub fn grid(&self) -> &[Cell; CELLS] {
        &self.grid
    }
    /// The agent's cell.
    pub fn agent(&self) -> Pos {
        self.agent
    }
    /// The direction the agent faces (of its last move attempt).
    pub fn facing(&self) -> Dir {
        self.facing
    }
    /// The faced cell (always inside the grid: the agent is never on the border).
    pub fn faced(&self) -> Pos {
        self.agent.step(self.facing).unwrap_or(self.agent)
    }
    /// What the agent carries (`Cell::Empty`: nothing).
    pub fn inventory(&self) -> Cell {
        self.inventory
    }
    /// Key steps done so far.
    pub fn phase(&self) -> usize {
        self.phase as usize
    }
    /// Steps taken in this episode.
    pub fn steps(&self) -> usize {
        self.steps as usize
    }
    /// Episode status.
    pub fn status(&self) -> Status {
        self.status
    }
    /// Sum of the rewards of this episode so far.
    pub fn episode_return(&self) -> f32 {
        self.episode_return
    }
    /// Movable obstacles (trees and stones) in θ order.
    pub fn obstacles(&self) -> &[Pos] {
        &self.obstacles[..self.n_obstacles as usize]
    }
    /// The deer, if any.
    pub fn deer(&self) -> Option<Pos> {
        self.deer
    }
    /// The predator, if any.
    pub fn predator(&self) -> Option<Pos> {
        self.predator
    }
    /// The agent's start cell.
    pub fn start(&self) -> Pos {
        self.start
    }
    /// The key-step target cells as placed at reset.
    pub fn targets(&self) -> &[Pos; 3] {
        &self.targets
    }
    /// The task this episode runs.
    pub fn task(&self) -> TaskRef {
        self.task
    }

    /// Whether the agent visited `p` in this episode.
    pub fn visited(&self, p: Pos) -> bool {
        self.visited >> p.index() & 1 == 1
    }

    /// Write the observation into `obs[..OBS_DIM]`: the 5×5 view centred on
    /// the agent (row 0 = north, column 0 = west, not rotated; each cell
    /// [`VIEW_CHANNELS`] one-hot values, channel fastest; cells outside the
    /// grid read as walls), then the inventory, facing and progress one-hots.
    #[inline]
    pub fn observe(&self, obs: &mut [f32]) {
        let o = &mut obs[..OBS_DIM];
        o.fill(0.0);
        let ax = self.agent.x as i32;
        let ay = self.agent.y as i32;
        // Branch-free: a random walk makes every cell test unpredictable.
        // Cells outside the grid read grid[0], the (always wall) corner; an
        // empty cell writes 0.0 into its own channel 0 (a no-op).
        for r in 0..VIEW {
            let y = ay + 2 - r as i32;
            for c in 0..VIEW {
                let x = ax - 2 + c as i32;
                let inside = (x as u32) < SIZE as u32 && (y as u32) < SIZE as u32;
                let idx = if inside {
                    (y * SIZE as i32 + x) as usize
                } else {
                    0
                };
                let cell = self.grid[idx] as usize;
                let ch = cell.saturating_sub(1);
                o[(r * VIEW + c) * VIEW_CHANNELS + ch] = f32::from(u8::from(cell != 0));
            }
        }
        let tail = &mut o[VIEW_LEN..];
        tail[inventory_slot(self.inventory)] = 1.0;
        tail[INVENTORY_LEN + self.facing as usize] = 1.0;
        tail[INVENTORY_LEN + FACING_LEN + (self.phase as usize).min(PROGRESS_LEN - 1)] = 1.0;
    }

    /// Apply one action and the animals' moves; returns `(reward, status)`.
    /// The caller has checked that the episode is running.
    pub(crate) fn step(&mut self, kind: TaskKind, cfg: &GridConfig, action: Action) -> f32 {
        debug_assert_eq!(self.status, Status::Running);
        let mut reward = 0.0;
        match action {
            Action::Move(d) => {
                self.facing = d;
                let t = self.faced();
                if self.grid[t.index()] == Cell::Empty {
                    self.agent = t;
                    let bit = 1u128 << t.index();
                    if self.visited & bit == 0 {
                        self.visited |= bit;
                        reward += cfg.exploration_scale * EXPLORATION_UNIT;
                    }
                }
            }
            Action::PickUp => {
                let t = self.faced().index();
                let c = self.grid[t];
                if c == Cell::Food {
                    self.grid[t] = Cell::Empty;
                    if kind == TaskKind::Scavenging {
                        reward += self.key_step(kind);
                    }
                } else if c.pickable() && self.inventory == Cell::Empty {
                    self.grid[t] = Cell::Empty;
                    self.inventory = c;
                    let key = matches!(
                        (kind, self.phase, c),
                        (TaskKind::Hunting, 0, Cell::Wood) | (TaskKind::Salad, 0, Cell::Lettuce)
                    );
                    if key {
                        reward += self.key_step(kind);
                    }
                }
            }
            Action::Place => {
                let t = self.faced().index();
                let c = self.grid[t];
                let carried = self.inventory;
                if carried != Cell::Empty {
                    if c == Cell::Empty {
                        self.grid[t] = carried;
                        self.inventory = Cell::Empty;
                    } else if let Some(result) = recipe(carried, c) {
                        self.grid[t] = result;
                        self.inventory = Cell::Empty;
                        if c == Cell::Deer {
                            self.deer = None;
                        }
                        let key = matches!(
                            (kind, self.phase, carried),
                            (TaskKind::Hunting, 1, Cell::Wood)
                                | (TaskKind::Hunting, 2, Cell::Axe)
                                | (TaskKind::Salad, 1, Cell::Lettuce)
                                | (TaskKind::Salad, 2, Cell::Salad)
                        );
                        if key {
                            reward += self.key_step(kind);
                        }
                    }
                }
            }
        }
        if self.phase as usize == kind.key_steps() {
            self.status = Status::Solved;
        } else {
            self.move_deer(cfg);
            self.move_predator(cfg);
        }
        self.steps += 1;
        if self.status == Status::Running && self.steps as usize >= cfg.horizon {
            self.status = Status::Truncated;
        }
        self.episode_return += reward;
        reward
    }

    fn key_step(&mut self, kind: TaskKind) -> f32 {
        self.phase += 1;
        kind.key_step_reward()
    }

    fn move_deer(&mut self, cfg: &GridConfig) {
        let Some(d) = self.deer else { return };
        let r = self.rng.next_u64();
        if (r >> 32) >= threshold(cfg.deer_move_prob) {
            return;
        }
        let dir = Dir::ALL[(r & 3) as usize];
        if let Some(t) = d.step(dir) {
            if self.grid[t.index()] == Cell::Empty
                && t != self.agent
                && t.manhattan(self.deer_home) <= cfg.deer_leash as u32
            {
                self.grid[d.index()] = Cell::Empty;
                self.grid[t.index()] = Cell::Deer;
                self.deer = Some(t);
            }
        }
    }

    fn move_predator(&mut self, cfg: &GridConfig) {
        let Some(p) = self.predator else { return };
        if (self.steps + 1) % cfg.predator_period != 0 {
            return;
        }
        let r = self.rng.next_u64();
        let mut cands = [None; 2];
        if (r >> 32) < threshold(cfg.predator_random_prob) {
            cands[0] = Some(Dir::ALL[(r & 3) as usize]);
        } else {
            let dx = self.agent.x as i32 - p.x as i32;
            let dy = self.agent.y as i32 - p.y as i32;
            let hx = (dx != 0).then_some(if dx < 0 { Dir::West } else { Dir::East });
            let hy = (dy != 0).then_some(if dy < 0 { Dir::South } else { Dir::North });
            cands = if dx.abs() >= dy.abs() {
                [hx, hy]
            } else {
                [hy, hx]
            };
        }
        for d in cands.into_iter().flatten() {
            let Some(t) = p.step(d) else { continue };
            if t == self.agent {
                self.status = Status::Caught;
                return;
            }
            if self.grid[t.index()] == Cell::Empty {
                self.grid[p.index()] = Cell::Empty;
                self.grid[t.index()] = Cell::Predator;
                self.predator = Some(t);
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::GridEnv;
    use eatc_core::{Split, TaskRef};

    /// An env whose state is an empty interior with the agent at (2, 2)
    /// facing east; `place` puts objects.
    fn blank(kind: TaskKind, cfg: GridConfig, place: &[(u8, u8, Cell)]) -> GridEnv {
        let mut env = GridEnv::new(kind, cfg).unwrap();
        env.reset_with_seed(
            TaskRef {
                split: Split::Train,
                env: 0,
                task: 0,
            },
            0,
        );
        let s = &mut env.state;
        for i in 0..CELLS {
            if Pos::from_index(i).interior() {
                s.grid[i] = Cell::Empty;
            }
        }
        s.n_obstacles = 0;
        s.deer = None;
        s.predator = None;
        s.agent = Pos::new(2, 2);
        s.facing = Dir::East;
        s.visited = 1u128 << s.agent.index();
        for &(x, y, c) in place {
            let p = Pos::new(x, y);
            s.grid[p.index()] = c;
            match c {
                Cell::Deer => {
                    s.deer = Some(p);
                    s.deer_home = p;
                }
                Cell::Predator => s.predator = Some(p),
                _ => {}
            }
        }
        env
    }

    fn quiet() -> GridConfig {
        GridConfig {
            deer_move_prob: 0.0,
            exploration_scale: 0.0,
            ..GridConfig::default()
        }
    }

    #[test]
    fn hunting_key_steps_in_order_with_rewards() {
        let mut env = blank(
            TaskKind::Hunting,
            quiet(),
            &[(3, 2, Cell::Wood), (5, 2, Cell::Metal), (5, 3, Cell::Deer)],
        );
        // placing with empty hands and picking nothing are no-ops
        assert_eq!(env.act(Action::Place).reward, 0.0);
        let r = env.act(Action::PickUp);
        assert_eq!(
            (r.reward, env.state.phase, env.state.inventory),
            (1.0, 1, Cell::Wood)
        );
        // wood on the deer: no recipe, no-op
        env.act(Action::Move(Dir::East)); // to (3, 2)
        env.act(Action::Move(Dir::North)); // to (3, 3)
        env.act(Action::Move(Dir::East)); // to (4, 3), next to the deer
        env.act(Action::Move(Dir::East)); // blocked by the deer: only turns
        assert_eq!(env.state.agent, Pos::new(4, 3));
        assert_eq!(env.act(Action::Place).reward, 0.0);
        assert_eq!(env.state.inventory, Cell::Wood);
        // wood on metal → axe
        env.act(Action::Move(Dir::South)); // to (4, 2)
        env.act(Action::Move(Dir::East)); // faces the metal
        let r = env.act(Action::Place);
        assert_eq!((r.reward, env.state.phase), (1.0, 2));
        assert_eq!(env.state.cell(Pos::new(5, 2)), Cell::Axe);
        assert_eq!(
            env.act(Action::PickUp).reward,
            0.0,
            "picking up the axe is no key step"
        );
        env.act(Action::Move(Dir::North)); // to (4, 3)
        env.act(Action::Move(Dir::East)); // faces the deer
        let r = env.act(Action::Place);
        assert_eq!(r.reward, 1.0);
        assert!(r.terminated && r.success && !r.truncated);
        assert_eq!(env.state.cell(Pos::new(5, 3)), Cell::Food);
        assert_eq!(env.state.deer, None);
        // stepping a finished episode changes nothing
        let again = env.act(Action::Move(Dir::West));
        assert_eq!(again.reward, 0.0);
        assert!(again.terminated);
        assert_eq!(env.state.agent, Pos::new(4, 3));
    }

    #[test]
    fn salad_recipe_and_delivery() {
        let mut env = blank(
            TaskKind::Salad,
            quiet(),
            &[
                (3, 2, Cell::Lettuce),
                (2, 3, Cell::Tomato),
                (2, 1, Cell::Plate),
            ],
        );
        assert_eq!(env.act(Action::PickUp).reward, 1.0);
        env.act(Action::Move(Dir::North)); // faces the tomato
        assert_eq!(env.act(Action::Place).reward, 1.0);
        assert_eq!(env.state.cell(Pos::new(2, 3)), Cell::Salad);
        env.act(Action::PickUp);
        assert_eq!(env.state.inventory, Cell::Salad);
        env.act(Action::Move(Dir::South)); // faces the plate
        let r = env.act(Action::Place);
        assert!(r.success && r.reward == 1.0);
        assert_eq!(env.state.cell(Pos::new(2, 1)), Cell::Plate);
        assert_eq!(env.state.episode_return, 3.0);
    }

    #[test]
    fn tomato_and_metal_cannot_be_carried_and_drop_works() {
        let mut env = blank(TaskKind::Salad, quiet(), &[(3, 2, Cell::Tomato)]);
        assert_eq!(env.act(Action::PickUp).reward, 0.0);
        assert_eq!(env.state.inventory, Cell::Empty);
        let mut env = blank(TaskKind::Hunting, quiet(), &[(3, 2, Cell::Wood)]);
        env.act(Action::PickUp);
        env.act(Action::Move(Dir::West)); // to (1, 2)
        env.act(Action::Move(Dir::East)); // to (2, 2)
        env.act(Action::Place); // drop the wood on (3, 2)
        assert_eq!(env.state.cell(Pos::new(3, 2)), Cell::Wood);
        // picking it up again is not a second key step
        assert_eq!(env.act(Action::PickUp).reward, 0.0);
        assert_eq!(env.state.phase, 1);
    }

    #[test]
    fn scavenging_food_is_eaten_for_two_points() {
        let mut env = blank(
            TaskKind::Scavenging,
            quiet(),
            &[(3, 2, Cell::Food), (2, 3, Cell::Food)],
        );
        let r = env.act(Action::PickUp);
        assert_eq!(
            (r.reward, env.state.phase, env.state.inventory),
            (2.0, 1, Cell::Empty)
        );
        assert_eq!(env.state.cell(Pos::new(3, 2)), Cell::Empty);
        env.act(Action::Move(Dir::North));
        let r = env.act(Action::PickUp);
        assert!(r.success && r.reward == 2.0);
    }

    #[test]
    fn predator_catches_an_adjacent_agent() {
        let cfg = GridConfig {
            predator_period: 1,
            predator_random_prob: 0.0,
            ..quiet()
        };
        let mut env = blank(
            TaskKind::Scavenging,
            cfg,
            &[(2, 4, Cell::Predator), (7, 7, Cell::Food)],
        );
        let r = env.act(Action::Place);
        assert!(!r.terminated, "predator two cells away only approaches");
        assert_eq!(env.state.predator, Some(Pos::new(2, 3)));
        let r = env.act(Action::Place);
        assert!(r.terminated && !r.success);
        assert_eq!(env.state.status, Status::Caught);
    }

    #[test]
    fn exploration_reward_only_for_new_cells() {
        let mut env = blank(TaskKind::Salad, GridConfig::default(), &[]);
        let unit = 0.3 * EXPLORATION_UNIT;
        assert!((env.act(Action::Move(Dir::East)).reward - unit).abs() < 1e-7);
        assert_eq!(env.act(Action::Move(Dir::West)).reward, 0.0);
        assert!((env.act(Action::Move(Dir::West)).reward - unit).abs() < 1e-7);
    }

    #[test]
    fn deer_stays_on_its_leash() {
        let cfg = GridConfig {
            deer_move_prob: 1.0,
            ..quiet()
        };
        let mut env = blank(
            TaskKind::Hunting,
            cfg,
            &[(5, 5, Cell::Deer), (8, 8, Cell::Metal)],
        );
        let mut seen = std::collections::HashSet::new();
        for _ in 0..150 {
            env.act(Action::Place);
            let d = env.state.deer.unwrap();
            assert!(d.manhattan(Pos::new(5, 5)) <= 2);
            assert_eq!(env.state.cell(d), Cell::Deer);
            seen.insert(d);
        }
        assert!(seen.len() > 5, "the deer should wander: {seen:?}");
    }

    #[test]
    fn horizon_truncates() {
        let cfg = GridConfig {
            horizon: 5,
            ..quiet()
        };
        let mut env = blank(TaskKind::Salad, cfg, &[]);
        for i in 0..5 {
            let r = env.act(Action::Place);
            assert_eq!(r.truncated, i == 4);
            assert!(!r.terminated);
        }
    }
}
