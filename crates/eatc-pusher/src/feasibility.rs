//! The feasibility (connectivity) check of docs/DESIGN.md §5 / paper D.5: rasterise the
//! map into an occupancy grid whose obstacles (and walls) are inflated by the
//! robot's radius, then search (4-connected BFS) from the object's cell; the
//! layout is feasible when both the robot's cell (robot → object) and the
//! goal's cell (object → goal) are reached.
//!
//! A cell is blocked when its centre is closer than `radius − cell/2` to an
//! obstacle or wall (half a cell of slack, so a disc that legally touches an
//! obstacle still stands in a free cell). The start and target cells are
//! always treated as free: their clearance is checked exactly elsewhere.
//!
//! [`Feasibility`] is the whole check used by the task sampler, the task
//! parameters and the environment generator: this connectivity test *and* the
//! push-feasibility check of [`crate::plan`] (a path along which the object can
//! be pushed to the goal with room behind it for the robot, and base paths to
//! every push's starting position).

use crate::geometry::{half_extents, point_box_distance, wall_clearance, Theta, HALF_MAP};
use crate::plan::PushPlanner;
use crate::world::BASE_RADIUS;

/// Occupancy grid with reusable scratch buffers (no allocation per query).
#[derive(Debug, Clone)]
pub struct OccupancyGrid {
    n: usize,
    cell: f32,
    blocked: Vec<bool>,
    seen: Vec<u32>,
    stamp: u32,
    queue: Vec<u32>,
}

impl OccupancyGrid {
    /// A grid of square cells of side ≈ `cell` covering the map.
    pub fn new(cell: f32) -> Self {
        let n = ((2.0 * HALF_MAP) / cell).round().max(4.0) as usize;
        OccupancyGrid {
            n,
            cell: 2.0 * HALF_MAP / n as f32,
            blocked: vec![false; n * n],
            seen: vec![0; n * n],
            stamp: 0,
            queue: Vec::with_capacity(n * n),
        }
    }

    /// Cells per side.
    pub fn cells_per_side(&self) -> usize {
        self.n
    }

    fn centre(&self, i: usize) -> f32 {
        -HALF_MAP + (i as f32 + 0.5) * self.cell
    }

    fn index(&self, p: [f32; 2]) -> usize {
        let f = |v: f32| (((v + HALF_MAP) / self.cell).floor().max(0.0) as usize).min(self.n - 1);
        f(p[1]) * self.n + f(p[0])
    }

    /// Rasterise walls and `obstacles` inflated by `radius`.
    pub fn rasterise(&mut self, obstacles: &[Theta], radius: f32) {
        let r = (radius - 0.5 * self.cell).max(0.0);
        let n = self.n;
        for iy in 0..n {
            let y = self.centre(iy);
            for ix in 0..n {
                let x = self.centre(ix);
                self.blocked[iy * n + ix] = wall_clearance([x, y], r) < 0.0;
            }
        }
        for t in obstacles {
            let h = half_extents(t);
            let lo = self.index([t[0] - h[0] - r, t[1] - h[1] - r]);
            let hi = self.index([t[0] + h[0] + r, t[1] + h[1] + r]);
            let (x0, y0, x1, y1) = (lo % n, lo / n, hi % n, hi / n);
            for iy in y0..=y1 {
                let y = self.centre(iy);
                for ix in x0..=x1 {
                    if point_box_distance([self.centre(ix), y], t) < r {
                        self.blocked[iy * n + ix] = true;
                    }
                }
            }
        }
    }

    /// Whether the cell containing `p` is blocked (after [`Self::rasterise`]).
    pub fn is_blocked(&self, p: [f32; 2]) -> bool {
        self.blocked[self.index(p)]
    }

    /// BFS from `from`; true when every point of `to` is reached.
    pub fn connected(&mut self, from: [f32; 2], to: &[[f32; 2]]) -> bool {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.seen.iter_mut().for_each(|s| *s = 0);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        let n = self.n;
        let start = self.index(from);
        let mut targets: [usize; 4] = [usize::MAX; 4];
        assert!(to.len() <= targets.len(), "at most 4 targets");
        for (t, p) in targets.iter_mut().zip(to) {
            *t = self.index(*p);
        }
        let targets = &targets[..to.len()];
        let mut remaining = targets.iter().filter(|&&t| t != start).count();
        if remaining == 0 {
            return true;
        }
        self.queue.clear();
        self.queue.push(start as u32);
        self.seen[start] = stamp;
        let mut head = 0;
        while head < self.queue.len() {
            let c = self.queue[head] as usize;
            head += 1;
            let (cx, cy) = (c % n, c / n);
            let visit = |nb: usize, this: &mut Self| {
                if this.seen[nb] == stamp {
                    return false;
                }
                let is_target = targets.contains(&nb);
                if this.blocked[nb] && !is_target {
                    return false;
                }
                this.seen[nb] = stamp;
                this.queue.push(nb as u32);
                is_target
            };
            let mut hits = 0;
            if cx > 0 && visit(c - 1, self) {
                hits += 1;
            }
            if cx + 1 < n && visit(c + 1, self) {
                hits += 1;
            }
            if cy > 0 && visit(c - n, self) {
                hits += 1;
            }
            if cy + 1 < n && visit(c + n, self) {
                hits += 1;
            }
            // several targets may share a cell: count distinct cells reached
            if hits > 0 {
                remaining = targets
                    .iter()
                    .filter(|&&t| t != start && self.seen[t] != stamp)
                    .count();
                if remaining == 0 {
                    return true;
                }
            }
        }
        false
    }

    /// The whole check: robot → object → goal through free space inflated by
    /// `radius`.
    pub fn feasible(
        &mut self,
        obstacles: &[Theta],
        radius: f32,
        robot: [f32; 2],
        object: [f32; 2],
        goal: [f32; 2],
    ) -> bool {
        self.rasterise(obstacles, radius);
        self.connected(object, &[robot, goal])
    }
}

/// The full feasibility check: base connectivity ([`OccupancyGrid::feasible`]
/// with the base radius) and push feasibility ([`PushPlanner::feasible`]).
#[derive(Debug, Clone)]
pub struct Feasibility {
    /// The connectivity grid.
    pub grid: OccupancyGrid,
    /// The push planner.
    pub planner: PushPlanner,
}

impl Feasibility {
    /// A check with a connectivity grid of cell ≈ `cell`.
    pub fn new(cell: f32) -> Self {
        Feasibility {
            grid: OccupancyGrid::new(cell),
            planner: PushPlanner::new(),
        }
    }

    /// Whether robot → object → goal is connected for the base and the
    /// object can be pushed from `object` to `goal`.
    pub fn check(
        &mut self,
        obstacles: &[Theta],
        robot: [f32; 2],
        object: [f32; 2],
        goal: [f32; 2],
    ) -> bool {
        self.grid
            .feasible(obstacles, BASE_RADIUS, robot, object, goal)
            && self.planner.feasible(obstacles, robot, object, goal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_across_the_map_disconnects() {
        let mut g = OccupancyGrid::new(0.01);
        // a full-height wall at x = 0
        let wall = [[0.0, 0.0, 0.02, 1.0]];
        assert!(!g.feasible(&wall, 0.03, [0.3, 0.0], [-0.3, 0.0], [-0.4, 0.0]));
        assert!(g.feasible(&wall, 0.03, [-0.2, 0.2], [-0.3, 0.0], [-0.4, 0.0]));
        // a wall with a gap of 0.1 at the top lets a robot of radius 0.03 through ...
        let gapped = [[0.0, -0.05, 0.02, 0.9]];
        assert!(g.feasible(&gapped, 0.03, [0.3, 0.0], [-0.3, 0.0], [-0.4, 0.0]));
        // ... but not one of radius 0.06
        assert!(!g.feasible(&gapped, 0.06, [0.3, 0.0], [-0.3, 0.0], [-0.4, 0.0]));
        assert!(g.is_blocked([0.0, 0.0]));
        assert!(!g.is_blocked([0.2, 0.2]));
    }
}
