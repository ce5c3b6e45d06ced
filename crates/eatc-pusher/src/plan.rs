//! Push planning on a discretised map: the obstacle-aware scripted pusher's
//! planner and the push-feasibility check of the task sampler.
//!
//! **Object path.** The object is pushed by the end effector of a straight arm
//! from behind, so pushing it at `p` along the unit direction `u` needs the
//! object's disc clear (`object_fits`, object radius + [`MARGIN`]) and room
//! behind it for the robot (`pusher_fits`): the straight arm from the contact
//! point `p − CONTACT_RADIUS·u` back to the base, and the base disc between
//! its pushing position (`p − (CONTACT_RADIUS + 0.002 + ARM_BACK)·u`) and its
//! aligning position (`p − (APPROACH_OFFSET + ARM_BACK)·u`), each clear of
//! walls and obstacles by its radius + [`MARGIN`]. The path is an A* search
//! over (cell, last push direction) on a grid of [`PLAN_CELL`] with 8 push
//! directions, each change of direction costing [`TURN_COST`] (the robot must
//! go round the object to push the other way), into any cell within
//! [`GOAL_SLACK`] of the goal; the cell path is then shortened by string
//! pulling: a straight push between two of its points is kept when every
//! sample (every 5 mm) fits exactly (`pushable`). A straight push from the
//! object to the goal is tried first.
//!
//! **Base path.** The robot travels with the arm folded (joints 1–3 at
//! [`FOLD`], within [`FOLDED_RADIUS`] of the base centre). A* over 8-connected
//! cells: a cell is *hard* blocked when the base disc (radius + [`MARGIN`])
//! would touch a wall, an obstacle or the object; it is *soft* (5× cost) when
//! the folded robot's disc (+ 1 cm) would. Start and target cells are always
//! allowed.
//!
//! **Feasibility** ([`PushPlanner::feasible`]): an object path exists, the base
//! can reach the aligning position behind the object for the first push, and
//! at every corner of the path it can get from the old pushing position to
//! the new aligning one (with the object at the corner).

use crate::geometry::{
    dist, point_box_distance, segment_box_distance, wall_clearance, Theta, HALF_MAP,
};
use crate::push::{push_direction, CONTACT_RADIUS};
use crate::world::{BASE_RADIUS, LINK_LENGTH, LINK_RADIUS, N_JOINTS, OBJECT_RADIUS};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Cell side of the planning grid (m).
pub const PLAN_CELL: f32 = 0.01;
/// Clearance the plans keep from walls and obstacles beyond contact (m).
pub const MARGIN: f32 = 0.003;
/// End effector → base centre with the arm straight (m).
pub const ARM_BACK: f32 = N_JOINTS as f32 * LINK_LENGTH;
/// Distance of the end effector behind the object's centre while aligning
/// for a push (m): the arm unfolds there without touching the object.
pub const APPROACH_OFFSET: f32 = CONTACT_RADIUS + 0.012;
/// Joint angle of joints 1–3 when the arm is folded for travel (rad).
pub const FOLD: f32 = 2.45;
/// The folded arm stays within this distance of the base centre (m).
pub const FOLDED_RADIUS: f32 = 0.036;
/// Cost of a change of push direction in the object path search (m).
pub const TURN_COST: f32 = 0.15;
/// The object path search ends in any cell whose centre is this close to the goal (m).
pub const GOAL_SLACK: f32 = 0.02;
/// Distance of the base centre behind the object's centre while pushing.
pub const PUSH_BASE_BACK: f32 = CONTACT_RADIUS + 0.002 + ARM_BACK;
/// Distance of the base centre behind the object's centre while aligning.
pub const APPROACH_BASE_BACK: f32 = APPROACH_OFFSET + ARM_BACK;

const DIRS: [(i32, i32); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

/// A disc of radius `r` at `p` is clear of the walls and obstacles.
pub fn disc_clear(p: [f32; 2], r: f32, obstacles: &[Theta]) -> bool {
    wall_clearance(p, r) >= 0.0 && obstacles.iter().all(|t| point_box_distance(p, t) >= r)
}

/// A capsule of radius `r` around segment `a`–`b` is clear of the walls and
/// obstacles.
pub fn capsule_clear(a: [f32; 2], b: [f32; 2], r: f32, obstacles: &[Theta]) -> bool {
    wall_clearance(a, r) >= 0.0
        && wall_clearance(b, r) >= 0.0
        && obstacles.iter().all(|t| segment_box_distance(a, b, t) >= r)
}

fn along(p: [f32; 2], u: [f32; 2], s: f32) -> [f32; 2] {
    [p[0] + s * u[0], p[1] + s * u[1]]
}

/// The object's disc at `p` is clear (by [`MARGIN`]).
pub fn object_fits(p: [f32; 2], obstacles: &[Theta]) -> bool {
    disc_clear(p, OBJECT_RADIUS + MARGIN, obstacles)
}

/// The robot fits behind an object at `p` to push it along `u` (module docs).
pub fn pusher_fits(p: [f32; 2], u: [f32; 2], obstacles: &[Theta]) -> bool {
    let contact = along(p, u, -CONTACT_RADIUS);
    let base_push = along(p, u, -PUSH_BASE_BACK);
    let base_app = along(p, u, -APPROACH_BASE_BACK);
    capsule_clear(base_push, base_app, BASE_RADIUS + MARGIN, obstacles)
        && capsule_clear(contact, base_push, LINK_RADIUS + MARGIN, obstacles)
}

/// A straight push of the object from `a` to `b` fits at every 5 mm.
pub fn pushable(a: [f32; 2], b: [f32; 2], obstacles: &[Theta]) -> bool {
    let u = push_direction(a, b);
    let len = dist(a, b);
    let n = (len / 0.005).ceil().max(1.0) as usize;
    (0..=n).all(|i| {
        let p = along(a, u, len * i as f32 / n as f32);
        object_fits(p, obstacles) && pusher_fits(p, u, obstacles)
    })
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Node {
    f: f32,
    state: u32,
}

impl Eq for Node {}

impl Ord for Node {
    fn cmp(&self, other: &Self) -> Ordering {
        // min-heap on f, ties by state for determinism
        other
            .f
            .total_cmp(&self.f)
            .then_with(|| other.state.cmp(&self.state))
    }
}

impl PartialOrd for Node {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Planner with its grids and scratch buffers (reused across queries; the
/// base grids are rasterised once per obstacle layout).
#[derive(Debug, Clone)]
pub struct PushPlanner {
    n: usize,
    layout: Option<Vec<Theta>>,
    base_hard: Vec<bool>,
    base_soft: Vec<bool>,
    /// memo per (cell, dir): 0 unknown, 1 fits, 2 blocked; per cell at index 8
    fits: Vec<u8>,
    g: Vec<f32>,
    parent: Vec<u32>,
    seen: Vec<u32>,
    stamp: u32,
    heap: BinaryHeap<Node>,
    cells: Vec<[f32; 2]>,
}

impl Default for PushPlanner {
    fn default() -> Self {
        Self::new()
    }
}

impl PushPlanner {
    /// A planner on the [`PLAN_CELL`] grid.
    pub fn new() -> Self {
        let n = (2.0 * HALF_MAP / PLAN_CELL).round() as usize;
        let states = n * n * 9;
        PushPlanner {
            n,
            layout: None,
            base_hard: vec![false; n * n],
            base_soft: vec![false; n * n],
            fits: vec![0; states],
            g: vec![0.0; states],
            parent: vec![0; states],
            seen: vec![0; states],
            stamp: 0,
            heap: BinaryHeap::new(),
            cells: Vec::new(),
        }
    }

    fn cell_size(&self) -> f32 {
        2.0 * HALF_MAP / self.n as f32
    }

    fn centre(&self, c: usize) -> [f32; 2] {
        let h = self.cell_size();
        let (ix, iy) = (c % self.n, c / self.n);
        [
            -HALF_MAP + (ix as f32 + 0.5) * h,
            -HALF_MAP + (iy as f32 + 0.5) * h,
        ]
    }

    fn index(&self, p: [f32; 2]) -> usize {
        let h = self.cell_size();
        let f = |v: f32| (((v + HALF_MAP) / h).floor().max(0.0) as usize).min(self.n - 1);
        f(p[1]) * self.n + f(p[0])
    }

    fn neighbour(&self, c: usize, k: usize) -> Option<usize> {
        let (dx, dy) = DIRS[k];
        let x = (c % self.n) as i32 + dx;
        let y = (c / self.n) as i32 + dy;
        let n = self.n as i32;
        (x >= 0 && y >= 0 && x < n && y < n).then(|| (y * n + x) as usize)
    }

    /// Rasterise the base grids and clear the memo when the layout changed.
    fn use_layout(&mut self, obstacles: &[Theta]) {
        if self.layout.as_deref() == Some(obstacles) {
            return;
        }
        self.layout = Some(obstacles.to_vec());
        self.fits.iter_mut().for_each(|f| *f = 0);
        for c in 0..self.n * self.n {
            let p = self.centre(c);
            self.base_hard[c] = !disc_clear(p, BASE_RADIUS + MARGIN, obstacles);
            self.base_soft[c] = !disc_clear(p, FOLDED_RADIUS + 0.01, obstacles);
        }
    }

    fn next_stamp(&mut self) -> u32 {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.seen.iter_mut().for_each(|s| *s = 0);
            self.stamp = 1;
        }
        self.stamp
    }

    fn object_cell_fits(&mut self, c: usize, obstacles: &[Theta]) -> bool {
        let i = c * 9 + 8;
        if self.fits[i] == 0 {
            self.fits[i] = if object_fits(self.centre(c), obstacles) {
                1
            } else {
                2
            };
        }
        self.fits[i] == 1
    }

    fn pusher_cell_fits(&mut self, c: usize, k: usize, obstacles: &[Theta]) -> bool {
        let i = c * 9 + k;
        if self.fits[i] == 0 {
            let (dx, dy) = DIRS[k];
            let l = ((dx * dx + dy * dy) as f32).sqrt();
            let u = [dx as f32 / l, dy as f32 / l];
            self.fits[i] = if pusher_fits(self.centre(c), u, obstacles) {
                1
            } else {
                2
            };
        }
        self.fits[i] == 1
    }

    /// Plan the object's path from `object` to `goal` (waypoints after the
    /// start, the last one the goal or a point within [`GOAL_SLACK`] of it)
    /// into `out`; false when there is none.
    pub fn object_path(
        &mut self,
        obstacles: &[Theta],
        object: [f32; 2],
        goal: [f32; 2],
        out: &mut Vec<[f32; 2]>,
    ) -> bool {
        out.clear();
        if pushable(object, goal, obstacles) {
            out.push(goal);
            return true;
        }
        self.use_layout(obstacles);
        let stamp = self.next_stamp();
        let h = self.cell_size();
        let start = self.index(object);
        let s0 = (start * 9 + 8) as u32;
        self.heap.clear();
        self.seen[s0 as usize] = stamp;
        self.g[s0 as usize] = 0.0;
        self.parent[s0 as usize] = u32::MAX;
        self.heap.push(Node {
            f: dist(self.centre(start), goal),
            state: s0,
        });
        let mut found = None;
        while let Some(Node { f, state }) = self.heap.pop() {
            let s = state as usize;
            let (c, k0) = (s / 9, s % 9);
            let g = self.g[s];
            if f > g + dist(self.centre(c), goal) + 1e-4 {
                continue; // stale entry
            }
            let p = if s == s0 as usize {
                object
            } else {
                self.centre(c)
            };
            if s != s0 as usize && dist(p, goal) <= GOAL_SLACK {
                found = Some(s);
                break;
            }
            for k in 0..8 {
                let Some(nc) = self.neighbour(c, k) else {
                    continue;
                };
                if !self.object_cell_fits(nc, obstacles) {
                    continue;
                }
                let fits = if s == s0 as usize {
                    let q = self.centre(nc);
                    pusher_fits(object, push_direction(object, q), obstacles)
                } else {
                    self.pusher_cell_fits(c, k, obstacles)
                };
                if !fits {
                    continue;
                }
                let (dx, dy) = DIRS[k];
                let step = h * ((dx * dx + dy * dy) as f32).sqrt();
                let turn = if k0 != 8 && k0 != k { TURN_COST } else { 0.0 };
                let ng = g + step + turn;
                let ns = nc * 9 + k;
                if self.seen[ns] != stamp || ng < self.g[ns] {
                    self.seen[ns] = stamp;
                    self.g[ns] = ng;
                    self.parent[ns] = state;
                    self.heap.push(Node {
                        f: ng + dist(self.centre(nc), goal),
                        state: ns as u32,
                    });
                }
            }
        }
        let Some(end) = found else {
            return false;
        };
        // cell path, start first
        self.cells.clear();
        let mut s = end as u32;
        while self.parent[s as usize] != u32::MAX {
            self.cells.push(self.centre(s as usize / 9));
            s = self.parent[s as usize];
        }
        self.cells.push(object);
        self.cells.reverse();
        let last = *self.cells.last().unwrap_or(&object);
        if pushable(last, goal, obstacles) {
            self.cells.push(goal);
        }
        // string pulling
        let pts = &self.cells;
        let mut i = 0;
        while i + 1 < pts.len() {
            let mut j = i + 1;
            while j + 1 < pts.len() && pushable(pts[i], pts[j + 1], obstacles) {
                j += 1;
            }
            out.push(pts[j]);
            i = j;
        }
        true
    }

    /// Plan the base's path from `from` to `to` avoiding the walls, the
    /// obstacles and (if given) the object at `object` (module docs); the
    /// waypoints after the start go into `out`. False when there is none.
    pub fn base_path(
        &mut self,
        obstacles: &[Theta],
        from: [f32; 2],
        to: [f32; 2],
        object: Option<[f32; 2]>,
        out: &mut Vec<[f32; 2]>,
    ) -> bool {
        out.clear();
        let soft_r = FOLDED_RADIUS + 0.01;
        let obj_clear = |a: [f32; 2], b: [f32; 2]| {
            object.is_none_or(|o| {
                crate::geometry::point_segment_distance(o, a, b) >= OBJECT_RADIUS + soft_r
            })
        };
        if capsule_clear(from, to, soft_r, obstacles) && obj_clear(from, to) {
            out.push(to);
            return true;
        }
        self.use_layout(obstacles);
        let stamp = self.next_stamp();
        let h = self.cell_size();
        let (start, target) = (self.index(from), self.index(to));
        let hard_obj = OBJECT_RADIUS + BASE_RADIUS + MARGIN;
        let soft_obj = OBJECT_RADIUS + soft_r;
        // states: cell * 9 + 8 (direction unused)
        let key = |c: usize| c * 9 + 8;
        self.heap.clear();
        self.seen[key(start)] = stamp;
        self.g[key(start)] = 0.0;
        self.parent[key(start)] = u32::MAX;
        self.heap.push(Node {
            f: dist(self.centre(start), to),
            state: key(start) as u32,
        });
        let mut found = false;
        while let Some(Node { f, state }) = self.heap.pop() {
            let c = state as usize / 9;
            let g = self.g[state as usize];
            if f > g + dist(self.centre(c), to) + 1e-4 {
                continue;
            }
            if c == target {
                found = true;
                break;
            }
            for k in 0..8 {
                let Some(nc) = self.neighbour(c, k) else {
                    continue;
                };
                let p = self.centre(nc);
                let d_obj = object.map_or(f32::INFINITY, |o| dist(p, o));
                if nc != target && (self.base_hard[nc] || d_obj < hard_obj) {
                    continue;
                }
                let soft = self.base_soft[nc] || d_obj < soft_obj;
                let (dx, dy) = DIRS[k];
                let step = h * ((dx * dx + dy * dy) as f32).sqrt() * if soft { 5.0 } else { 1.0 };
                let ng = g + step;
                let ns = key(nc);
                if self.seen[ns] != stamp || ng < self.g[ns] {
                    self.seen[ns] = stamp;
                    self.g[ns] = ng;
                    self.parent[ns] = state;
                    self.heap.push(Node {
                        f: ng + dist(p, to),
                        state: ns as u32,
                    });
                }
            }
        }
        if !found {
            return false;
        }
        let mut s = key(target) as u32;
        while self.parent[s as usize] != u32::MAX {
            out.push(self.centre(s as usize / 9));
            s = self.parent[s as usize];
        }
        out.reverse();
        if let Some(l) = out.last_mut() {
            *l = to;
        } else {
            out.push(to);
        }
        true
    }

    /// The push-feasibility check (module docs): an object path from `object`
    /// to `goal` and base paths from `robot` to every push's aligning position.
    pub fn feasible(
        &mut self,
        obstacles: &[Theta],
        robot: [f32; 2],
        object: [f32; 2],
        goal: [f32; 2],
    ) -> bool {
        let mut path = Vec::new();
        if !self.object_path(obstacles, object, goal, &mut path) {
            return false;
        }
        let mut scratch = Vec::new();
        let (mut from, mut at) = (robot, object);
        for &w in &path {
            let u = push_direction(at, w);
            let align = along(at, u, -APPROACH_BASE_BACK);
            if !self.base_path(obstacles, from, align, Some(at), &mut scratch) {
                return false;
            }
            from = along(w, u, -PUSH_BASE_BACK);
            at = w;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wall_between_object_and_goal_is_pushed_around() {
        let mut p = PushPlanner::new();
        // a wall at x = 0 from y = -0.5 up to y = 0.2: the object must go over it
        let wall = [[0.0, -0.15, 0.04, 0.7]];
        let (obj, goal) = ([0.25, -0.1], [-0.25, -0.1]);
        assert!(!pushable(obj, goal, &wall));
        let mut path = Vec::new();
        assert!(p.object_path(&wall, obj, goal, &mut path));
        assert!(path.len() >= 2, "{path:?}");
        assert!(dist(*path.last().unwrap(), goal) <= GOAL_SLACK);
        let mut prev = obj;
        for &w in &path {
            assert!(pushable(prev, w, &wall), "{prev:?} → {w:?}");
            prev = w;
        }
        assert!(p.feasible(&wall, [0.3, 0.3], obj, goal));
        // closing the gap makes it infeasible
        let closed = [[0.0, 0.0, 0.04, 1.0]];
        assert!(!p.feasible(&closed, [0.3, 0.3], obj, goal));
        // no room behind the object: against the right wall it can never be
        // pushed toward -x (the robot would have to stand beyond the wall)
        assert!(!p.feasible(&[], [0.0, 0.3], [0.44, 0.0], [0.2, 0.0]));
        assert!(p.feasible(&[], [0.0, 0.3], [0.2, 0.0], [0.0, 0.0]));
    }
}
