//! The sub-goal tree (SGT, paper Eq. 2): `2^K + 1` points between a start and a
//! goal; layer `k` holds the points at multiples of `2^(K−k)`, i.e. `2^k − 1`
//! interior sub-goals and `2^k` sub-tasks.

use serde::{Deserialize, Serialize};

/// A sub-goal tree of depth `K` in a goal space of dimension `dim`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubgoalTree {
    dim: usize,
    depth: usize,
    /// `(2^K + 1) × dim`, row-major, in path order.
    points: Vec<f32>,
    /// Which points have been set (endpoints always).
    filled: Vec<bool>,
}

impl SubgoalTree {
    /// A tree of depth `depth` whose endpoints are `start` and `goal`; interior
    /// points are unset until [`SubgoalTree::set`].
    pub fn new(start: &[f32], goal: &[f32], depth: usize) -> Self {
        assert_eq!(start.len(), goal.len(), "SubgoalTree: endpoint dims differ");
        assert!(depth <= 16, "SubgoalTree: depth {depth} too large");
        let dim = start.len();
        let n = (1usize << depth) + 1;
        let mut points = vec![0.0; n * dim];
        points[..dim].copy_from_slice(start);
        points[(n - 1) * dim..].copy_from_slice(goal);
        let mut filled = vec![false; n];
        filled[0] = true;
        filled[n - 1] = true;
        SubgoalTree {
            dim,
            depth,
            points,
            filled,
        }
    }

    /// Depth K.
    pub fn depth(&self) -> usize {
        self.depth
    }

    /// Goal-space dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Index stride of layer `k` in the point array.
    fn stride(&self, k: usize) -> usize {
        assert!(k <= self.depth, "layer {k} > depth {}", self.depth);
        1 << (self.depth - k)
    }

    /// The point at array index `i`.
    pub fn point(&self, i: usize) -> &[f32] {
        &self.points[i * self.dim..(i + 1) * self.dim]
    }

    /// Set the point at array index `i`.
    pub fn set(&mut self, i: usize, g: &[f32]) {
        self.points[i * self.dim..(i + 1) * self.dim].copy_from_slice(g);
        self.filled[i] = true;
    }

    /// Whether layer `k` is fully constructed.
    pub fn layer_complete(&self, k: usize) -> bool {
        self.layer_indices(k).all(|i| self.filled[i])
    }

    /// Array indices of layer `k`'s points in path order (`2^k + 1` of them,
    /// endpoints included).
    pub fn layer_indices(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        let s = self.stride(k);
        (0..=(1usize << k)).map(move |j| j * s)
    }

    /// The midpoints inserted at layer `k ≥ 1`: `(left parent, midpoint, right
    /// parent)` array indices, `2^(k−1)` of them.
    pub fn layer_midpoints(&self, k: usize) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        assert!(k >= 1, "layer 0 has no midpoints");
        let s = self.stride(k);
        (0..(1usize << (k - 1))).map(move |j| {
            let m = (2 * j + 1) * s;
            (m - s, m, m + s)
        })
    }

    /// Layer `k`'s sub-tasks as `(from, to)` array indices, `2^k` of them.
    pub fn layer_segments(&self, k: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let s = self.stride(k);
        (0..(1usize << k)).map(move |j| (j * s, (j + 1) * s))
    }

    /// Layer `k`'s points copied out (for rendering and logging).
    pub fn layer_points(&self, k: usize) -> Vec<Vec<f32>> {
        self.layer_indices(k)
            .map(|i| self.point(i).to_vec())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layers_have_the_paper_sizes() {
        let t = SubgoalTree::new(&[0.0], &[8.0], 3);
        for k in 0..=3 {
            assert_eq!(t.layer_indices(k).count(), (1 << k) + 1);
            assert_eq!(t.layer_segments(k).count(), 1 << k);
            // 2^k - 1 interior sub-goals
            assert_eq!(t.layer_indices(k).count() - 2, (1 << k) - 1);
        }
        assert_eq!(t.layer_midpoints(1).collect::<Vec<_>>(), vec![(0, 4, 8)]);
        assert_eq!(
            t.layer_midpoints(2).collect::<Vec<_>>(),
            vec![(0, 2, 4), (4, 6, 8)]
        );
        assert_eq!(t.layer_midpoints(3).count(), 4);
        assert_eq!(
            t.layer_segments(2).collect::<Vec<_>>(),
            vec![(0, 2), (2, 4), (4, 6), (6, 8)]
        );
    }

    #[test]
    fn construction_fills_layers_top_down() {
        let mut t = SubgoalTree::new(&[0.0, 0.0], &[4.0, 4.0], 2);
        assert!(t.layer_complete(0));
        assert!(!t.layer_complete(1));
        let mids: Vec<_> = t.layer_midpoints(1).collect();
        for (a, m, b) in mids {
            let g: Vec<f32> = t
                .point(a)
                .iter()
                .zip(t.point(b))
                .map(|(x, y)| 0.5 * (x + y))
                .collect();
            t.set(m, &g);
        }
        assert!(t.layer_complete(1));
        assert_eq!(t.point(2), &[2.0, 2.0]);
        assert_eq!(
            t.layer_points(1),
            vec![vec![0.0, 0.0], vec![2.0, 2.0], vec![4.0, 4.0]]
        );
    }
}
