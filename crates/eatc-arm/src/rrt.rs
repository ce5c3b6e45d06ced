//! Bounded RRT-Connect (Kuffner & LaValle 2000) in joint space, used as the
//! feasibility check of an arm environment: is there a collision-free path from
//! the current configuration to the goal configuration?
//!
//! The search is bounded by an iteration count (not wall time), so it is
//! deterministic given the RNG.

use eatc_core::Rng;
use rand::Rng as _;

/// Settings of the RRT-Connect search.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RrtConfig {
    /// Iterations (extend + connect) before giving up (default 600).
    pub max_iters: usize,
    /// Largest extension per step, Euclidean in joint space (rad; default 0.4).
    pub step: f64,
    /// Edges are collision-checked every `resolution` rad of the largest joint
    /// motion (default 0.05).
    pub resolution: f64,
}

impl Default for RrtConfig {
    fn default() -> Self {
        RrtConfig {
            max_iters: 600,
            step: 0.4,
            resolution: 0.05,
        }
    }
}

/// Result of a search.
#[derive(Debug, Clone, PartialEq)]
pub struct RrtOutcome {
    /// The path from start to goal (waypoints; consecutive ones are connected by
    /// collision-free straight segments), if found.
    pub path: Option<Vec<Vec<f64>>>,
    /// Iterations used.
    pub iterations: usize,
    /// Configurations collision-checked.
    pub collision_checks: usize,
}

struct Tree {
    n: usize,
    nodes: Vec<f64>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: &[f64]) -> Tree {
        Tree {
            n: root.len(),
            nodes: root.to_vec(),
            parent: vec![usize::MAX],
        }
    }
    fn node(&self, i: usize) -> &[f64] {
        &self.nodes[i * self.n..(i + 1) * self.n]
    }
    fn len(&self) -> usize {
        self.parent.len()
    }
    fn nearest(&self, q: &[f64]) -> usize {
        let mut best = (f64::INFINITY, 0);
        for i in 0..self.len() {
            let d: f64 = self
                .node(i)
                .iter()
                .zip(q)
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }
    fn push(&mut self, q: &[f64], parent: usize) -> usize {
        self.nodes.extend_from_slice(q);
        self.parent.push(parent);
        self.len() - 1
    }
    fn path_to_root(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        loop {
            out.push(self.node(i).to_vec());
            if self.parent[i] == usize::MAX {
                return out;
            }
            i = self.parent[i];
        }
    }
}

enum Extend {
    Reached(usize),
    Advanced(usize),
    Trapped,
}

struct Search<'a, F: FnMut(&[f64]) -> bool> {
    cfg: &'a RrtConfig,
    free: F,
    checks: usize,
    buf: Vec<f64>,
}

impl<F: FnMut(&[f64]) -> bool> Search<'_, F> {
    /// Whether the straight segment a → b is free (b included, a assumed free).
    fn edge_free(&mut self, a: &[f64], b: &[f64]) -> bool {
        let span = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let steps = ((span / self.cfg.resolution).ceil() as usize).max(1);
        for s in 1..=steps {
            let t = s as f64 / steps as f64;
            for ((o, x), y) in self.buf.iter_mut().zip(a).zip(b) {
                *o = x + t * (y - x);
            }
            self.checks += 1;
            if !(self.free)(&self.buf) {
                return false;
            }
        }
        true
    }

    fn extend(&mut self, tree: &mut Tree, target: &[f64]) -> Extend {
        let near = tree.nearest(target);
        let from = tree.node(near).to_vec();
        let d: f64 = from
            .iter()
            .zip(target)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        let (new, reached) = if d <= self.cfg.step {
            (target.to_vec(), true)
        } else {
            let s = self.cfg.step / d;
            (
                from.iter()
                    .zip(target)
                    .map(|(a, b)| a + s * (b - a))
                    .collect::<Vec<_>>(),
                false,
            )
        };
        if !self.edge_free(&from, &new) {
            return Extend::Trapped;
        }
        let i = tree.push(&new, near);
        if reached {
            Extend::Reached(i)
        } else {
            Extend::Advanced(i)
        }
    }
}

/// Search a collision-free joint-space path from `start` to `goal`; samples are
/// drawn uniformly from `ranges` (one `(low, high)` per joint). `is_free` tells
/// whether a configuration is collision-free.
pub fn rrt_connect(
    start: &[f64],
    goal: &[f64],
    ranges: &[(f64, f64)],
    cfg: &RrtConfig,
    rng: &mut Rng,
    is_free: impl FnMut(&[f64]) -> bool,
) -> RrtOutcome {
    assert!(
        start.len() == goal.len() && goal.len() == ranges.len(),
        "rrt_connect: dimension mismatch"
    );
    let mut s = Search {
        cfg,
        free: is_free,
        checks: 0,
        buf: vec![0.0; start.len()],
    };
    let fail = |s: &Search<'_, _>, iterations| RrtOutcome {
        path: None,
        iterations,
        collision_checks: s.checks,
    };
    s.checks += 2;
    if !(s.free)(start) || !(s.free)(goal) {
        return fail(&s, 0);
    }
    if s.edge_free(start, goal) {
        return RrtOutcome {
            path: Some(vec![start.to_vec(), goal.to_vec()]),
            iterations: 0,
            collision_checks: s.checks,
        };
    }
    let mut a = Tree::new(start);
    let mut b = Tree::new(goal);
    let mut a_is_start = true;
    let mut sample = vec![0.0; start.len()];
    for it in 1..=cfg.max_iters {
        for (o, (lo, hi)) in sample.iter_mut().zip(ranges) {
            *o = if hi > lo {
                rng.random_range(*lo..=*hi)
            } else {
                *lo
            };
        }
        let new = match s.extend(&mut a, &sample) {
            Extend::Trapped => None,
            Extend::Reached(i) | Extend::Advanced(i) => Some(i),
        };
        if let Some(ia) = new {
            let qa = a.node(ia).to_vec();
            // connect: extend b toward qa until reached or trapped
            loop {
                match s.extend(&mut b, &qa) {
                    Extend::Advanced(_) => continue,
                    Extend::Trapped => break,
                    Extend::Reached(ib) => {
                        let mut pa = a.path_to_root(ia);
                        pa.reverse();
                        let pb = b.path_to_root(ib);
                        pa.extend(pb.into_iter().skip(1));
                        if !a_is_start {
                            pa.reverse();
                        }
                        return RrtOutcome {
                            path: Some(pa),
                            iterations: it,
                            collision_checks: s.checks,
                        };
                    }
                }
            }
        }
        std::mem::swap(&mut a, &mut b);
        a_is_start = !a_is_start;
    }
    fail(&s, cfg.max_iters)
}
