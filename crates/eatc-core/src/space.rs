//! Spaces: what a flat `f32` slice crossing a crate boundary means.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// A space of observations, actions, goals or perturbations.
///
/// Data crosses crate boundaries as flat `f32` slices; a `Space` says how to read
/// them. A [`Space::Discrete`] value is stored as **one** `f32` holding the index
/// (exact for indices below 2^24); use [`Space::discrete_index`] to read it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Space {
    /// A box `low[i] <= x[i] <= high[i]`; bounds may be infinite for observations.
    Box {
        /// Lower bound per dimension.
        low: Vec<f32>,
        /// Upper bound per dimension.
        high: Vec<f32>,
    },
    /// `n` choices `0..n`, stored as one `f32`.
    Discrete(usize),
}

impl Space {
    /// A box with the same bounds in every one of `dim` dimensions.
    pub fn uniform_box(dim: usize, low: f32, high: f32) -> Self {
        assert!(low <= high, "uniform_box: low {low} > high {high}");
        Space::Box {
            low: vec![low; dim],
            high: vec![high; dim],
        }
    }

    /// An unbounded box of `dim` dimensions (for observations).
    pub fn unbounded(dim: usize) -> Self {
        Self::uniform_box(dim, f32::NEG_INFINITY, f32::INFINITY)
    }

    /// Length of the flat slice that holds one value of this space
    /// (`1` for a discrete space).
    pub fn flat_dim(&self) -> usize {
        match self {
            Space::Box { low, .. } => low.len(),
            Space::Discrete(_) => 1,
        }
    }

    /// Number of choices of a discrete space; `None` for a box.
    pub fn discrete_n(&self) -> Option<usize> {
        match self {
            Space::Discrete(n) => Some(*n),
            Space::Box { .. } => None,
        }
    }

    /// Whether `x` lies in the space (finite, within bounds, integral index).
    pub fn contains(&self, x: &[f32]) -> bool {
        if x.len() != self.flat_dim() {
            return false;
        }
        match self {
            Space::Box { low, high } => x
                .iter()
                .zip(low.iter().zip(high))
                .all(|(v, (l, h))| !v.is_nan() && *v >= *l && *v <= *h),
            Space::Discrete(n) => x[0] >= 0.0 && x[0].fract() == 0.0 && (x[0] as usize) < *n,
        }
    }

    /// Clip `x` into the space in place (a discrete index is rounded and clamped).
    pub fn clip(&self, x: &mut [f32]) {
        assert_eq!(x.len(), self.flat_dim(), "Space::clip: length mismatch");
        match self {
            Space::Box { low, high } => {
                for ((v, l), h) in x.iter_mut().zip(low).zip(high) {
                    *v = if v.is_nan() {
                        0.5 * (l + h)
                    } else {
                        v.clamp(*l, *h)
                    };
                }
            }
            Space::Discrete(n) => x[0] = x[0].round().clamp(0.0, (*n as f32) - 1.0),
        }
    }

    /// Read a discrete value's index. Panics on a box space (contract violation).
    pub fn discrete_index(&self, x: &[f32]) -> usize {
        match self {
            Space::Discrete(n) => {
                let i = x[0] as usize;
                assert!(i < *n, "discrete index {i} out of range 0..{n}");
                i
            }
            Space::Box { .. } => panic!("discrete_index called on a box space"),
        }
    }

    /// Sample uniformly into `out`. Infinite bounds are replaced by ±1.
    pub fn sample(&self, rng: &mut impl Rng, out: &mut [f32]) {
        assert_eq!(out.len(), self.flat_dim(), "Space::sample: length mismatch");
        match self {
            Space::Box { low, high } => {
                for ((o, l), h) in out.iter_mut().zip(low).zip(high) {
                    let l = if l.is_finite() { *l } else { -1.0 };
                    let h = if h.is_finite() { *h } else { 1.0 };
                    *o = if h > l { rng.random_range(l..=h) } else { l };
                }
            }
            Space::Discrete(n) => out[0] = rng.random_range(0..*n) as f32,
        }
    }

    /// Lower and upper bounds of a box space; `None` for a discrete space.
    pub fn bounds(&self) -> Option<(&[f32], &[f32])> {
        match self {
            Space::Box { low, high } => Some((low, high)),
            Space::Discrete(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn clip_then_contains() {
        let s = Space::Box {
            low: vec![-1.0, 0.0],
            high: vec![1.0, 2.0],
        };
        let mut x = [5.0, -3.0];
        s.clip(&mut x);
        assert_eq!(x, [1.0, 0.0]);
        assert!(s.contains(&x));
        let d = Space::Discrete(4);
        let mut i = [7.4];
        d.clip(&mut i);
        assert_eq!(d.discrete_index(&i), 3);
    }

    #[test]
    fn samples_lie_in_space() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let s = Space::uniform_box(3, -0.5, 0.5);
        let mut x = [0.0; 3];
        for _ in 0..100 {
            s.sample(&mut rng, &mut x);
            assert!(s.contains(&x));
        }
    }
}
