//! The environment generator's action (paper App. A.2, docs/DESIGN.md §4.1) and the
//! environment parameters θ (paper App. A.4).
//!
//! **EG action.** `Space::Discrete(125)`: the index `b` encodes three base-5
//! digits `d_i = (b / 5^i) % 5`, `i = 0, 1, 2`, one per selected obstacle; the
//! digit means 0 stay, 1 west, 2 east, 3 north, 4 south. The selected
//! obstacles are the (up to) three trees/stones nearest the agent (Manhattan
//! distance, ties to the lower obstacle index), in that order. Moves are
//! applied in order `i = 0, 1, 2`; a move into a cell that is not empty floor
//! (wall, object, animal, another obstacle) or onto the agent is clipped to a
//! no-op. If the result fails the feasibility check, every move is undone and
//! [`Perturbation::RevertedInfeasible`] is returned.
//!
//! **θ.** The cells of all movable obstacles, `(x_0, y_0, x_1, y_1, ...)`, trees
//! first, each coordinate in `[1, 8]` (the interior).

use crate::cell::{Cell, Dir, Pos, MAX_OBSTACLES, SIZE};
use crate::env::GridEnv;
use crate::feasibility::{feasible, reach, walkable};
use crate::state::OBS_DIM;
use crate::task_params::task_param_space;
use eatc_core::{EnvParams, Perturbable, Perturbation, Space};

/// Obstacles one EG action may move.
pub const EG_OBSTACLES: usize = 3;
/// Size of the EG action space (`5^3`).
pub const EG_ACTIONS: usize = 125;
/// Dimension of [`Perturbable::perturbation_obs`]: the agent's observation
/// followed by `(dx / 9, dy / 9, present)` of each selected obstacle relative
/// to the agent.
pub const PERTURBATION_OBS_DIM: usize = OBS_DIM + 3 * EG_OBSTACLES;

/// The generator's action space: one of [`EG_ACTIONS`] joint moves.
static PERTURBATION_SPACE: Space = Space::Discrete(EG_ACTIONS);

/// Decode an EG action index into the three digits (0 stay, 1–4 W/E/N/S).
pub const fn eg_digits(b: usize) -> [usize; EG_OBSTACLES] {
    [b % 5, (b / 5) % 5, (b / 25) % 5]
}

/// Encode three digits into an EG action index.
pub const fn eg_index(digits: [usize; EG_OBSTACLES]) -> usize {
    digits[0] + 5 * digits[1] + 25 * digits[2]
}

impl GridEnv {
    /// Indices (into θ order) of the up to three obstacles nearest the agent.
    pub fn eg_selection(&self) -> [Option<usize>; EG_OBSTACLES] {
        let s = &self.state;
        let mut order: [(u32, usize); MAX_OBSTACLES] = [(u32::MAX, 0); MAX_OBSTACLES];
        let n = s.n_obstacles as usize;
        for (k, p) in s.obstacles[..n].iter().enumerate() {
            order[k] = (p.manhattan(s.agent), k);
        }
        order[..n].sort_unstable();
        let mut out = [None; EG_OBSTACLES];
        for (o, (_, k)) in out.iter_mut().zip(&order[..n]) {
            *o = Some(*k);
        }
        out
    }

    fn undo(&mut self, moved: &[(usize, Pos, Pos)]) {
        for &(k, from, to) in moved.iter().rev() {
            let c = self.state.grid[to.index()];
            self.state.grid[to.index()] = Cell::Empty;
            self.state.grid[from.index()] = c;
            self.state.obstacles[k] = from;
        }
    }
}

impl Perturbable for GridEnv {
    fn params_snapshot(&self) -> Option<Vec<f32>> {
        Some(self.params_vec())
    }
    fn perturbation_space(&self) -> &Space {
        &PERTURBATION_SPACE
    }
    /// Five moves for each of the three selected obstacles ([`eg_digits`]).
    fn perturbation_factors(&self) -> Option<(usize, usize)> {
        Some((5, EG_OBSTACLES))
    }

    fn perturbation_obs(&self, out: &mut [f32]) {
        self.state.observe(&mut out[..OBS_DIM]);
        let tail = &mut out[OBS_DIM..PERTURBATION_OBS_DIM];
        tail.fill(0.0);
        let a = self.state.agent;
        for (i, sel) in self.eg_selection().iter().enumerate() {
            if let Some(k) = sel {
                let p = self.state.obstacles[*k];
                tail[3 * i] = (p.x as f32 - a.x as f32) / 9.0;
                tail[3 * i + 1] = (p.y as f32 - a.y as f32) / 9.0;
                tail[3 * i + 2] = 1.0;
            }
        }
    }

    fn perturbation_obs_dim(&self) -> usize {
        PERTURBATION_OBS_DIM
    }

    fn perturb(&mut self, b: &[f32]) -> Perturbation {
        self.perturb_protecting(b, &[])
    }

    /// Also reverts ([`Perturbation::RevertedProtected`]) a change after
    /// which a protected cell — a pending sub-goal, given as `(x, y)` pairs
    /// — could no longer be walked to from the agent. Protected points that
    /// are not floor (a phase target is its object's cell) are covered by the
    /// feasibility check, which keeps a reachable neighbour of every object
    /// the task needs.
    fn perturb_protecting(&mut self, b: &[f32], protected: &[f32]) -> Perturbation {
        let mut v = [b[0]];
        PERTURBATION_SPACE.clip(&mut v);
        let code = if v[0].is_nan() { 0 } else { v[0] as usize };
        let digits = eg_digits(code);
        let sel = self.eg_selection();
        // floor cells that must stay reachable
        let mut keep = 0u128;
        for g in protected.chunks_exact(2) {
            let (x, y) = (g[0].round(), g[1].round());
            if (0.0..SIZE as f32).contains(&x) && (0.0..SIZE as f32).contains(&y) {
                let p = Pos::new(x as u8, y as u8);
                if self.state.grid[p.index()] == Cell::Empty {
                    keep |= 1u128 << p.index();
                }
            }
        }
        let mut moved = [(0usize, Pos::new(0, 0), Pos::new(0, 0)); EG_OBSTACLES];
        let mut n = 0;
        for (digit, k) in digits.iter().zip(sel) {
            let (Some(k), 1..=4) = (k, *digit) else {
                continue;
            };
            let from = self.state.obstacles[k];
            let Some(to) = from.step(Dir::ALL[digit - 1]) else {
                continue;
            };
            if !to.interior()
                || to == self.state.agent
                || self.state.grid[to.index()] != Cell::Empty
            {
                continue;
            }
            self.state.grid[to.index()] = self.state.grid[from.index()];
            self.state.grid[from.index()] = Cell::Empty;
            self.state.obstacles[k] = to;
            moved[n] = (k, from, to);
            n += 1;
        }
        if n == 0 {
            self.stats.accepted += 1;
            return Perturbation::Accepted;
        }
        if !feasible(&self.state.grid, self.state.agent, self.kind) {
            self.undo(&moved[..n]);
            self.stats.reverted += 1;
            tracing::trace!(code, "EG proposal reverted: infeasible");
            return Perturbation::RevertedInfeasible;
        }
        if keep != 0 {
            let a = self.state.agent;
            let r = reach(a, walkable(&self.state.grid) | 1u128 << a.index());
            if keep & !r != 0 {
                self.undo(&moved[..n]);
                self.stats.protected += 1;
                tracing::trace!(code, "EG proposal reverted: covers a pending sub-goal");
                return Perturbation::RevertedProtected;
            }
        }
        self.stats.accepted += 1;
        Perturbation::Accepted
    }
}

impl EnvParams for GridEnv {
    fn param_space(&self) -> &Space {
        &self.param_space
    }

    fn params(&self, out: &mut [f32]) {
        for (k, p) in self.state.obstacles().iter().enumerate() {
            out[2 * k] = p.x as f32;
            out[2 * k + 1] = p.y as f32;
        }
    }

    /// θ is clipped and rounded to cells. Rejected (environment unchanged) when
    /// two obstacles share a cell, an obstacle lands on a non-empty cell (other
    /// than a cell vacated by another obstacle) or on the agent, or the result
    /// is infeasible.
    fn set_params(&mut self, theta: &[f32]) -> Perturbation {
        let n = self.state.n_obstacles as usize;
        assert_eq!(
            theta.len(),
            2 * n,
            "set_params: θ must have {} values",
            2 * n
        );
        let mut t = theta.to_vec();
        self.param_space.clip(&mut t);
        let saved_grid = self.state.grid;
        let saved_obst = self.state.obstacles;
        let kinds: Vec<Cell> = self
            .state
            .obstacles()
            .iter()
            .map(|p| self.state.grid[p.index()])
            .collect();
        for p in &saved_obst[..n] {
            self.state.grid[p.index()] = Cell::Empty;
        }
        let mut ok = true;
        for k in 0..n {
            let p = Pos::new(t[2 * k].round() as u8, t[2 * k + 1].round() as u8);
            if self.state.grid[p.index()] != Cell::Empty || p == self.state.agent {
                ok = false;
                break;
            }
            self.state.grid[p.index()] = kinds[k];
            self.state.obstacles[k] = p;
        }
        if ok && feasible(&self.state.grid, self.state.agent, self.kind) {
            self.stats.accepted += 1;
            Perturbation::Accepted
        } else {
            self.state.grid = saved_grid;
            self.state.obstacles = saved_obst;
            self.stats.reverted += 1;
            Perturbation::RevertedInfeasible
        }
    }

    /// The agent's start cell, then the cells of the task's key-step objects
    /// (hunting: wood, metal, deer; salad: lettuce, tomato, plate; scavenging:
    /// the two foods), each coordinate in `[1, 8]` (see `task_params.rs`).
    fn task_param_space(&self) -> Option<&Space> {
        Some(task_param_space(self.kind))
    }

    /// The start cell and the key-step targets as placed (scavenging: the
    /// nearer food first).
    fn task_params(&self, out: &mut [f32]) {
        self.write_task_params(out);
    }

    /// Clipped and rounded to cells. Rejected (state unchanged, counted in
    /// [`GridEnv::perturb_stats`]) when a cell is not empty, two share a cell,
    /// the predator would start too near, or the task becomes infeasible;
    /// otherwise the episode is rebuilt with the new placement.
    fn set_task_params(&mut self, p: &[f32]) -> Perturbation {
        self.apply_task_params(p)
    }
}
