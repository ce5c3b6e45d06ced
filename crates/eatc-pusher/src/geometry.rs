//! Plain 2-D geometry of the map: obstacle parameters θ, Table 3's ranges, and
//! the exact point/segment/ray queries against axis-aligned boxes used by the
//! observation, the task sampler and the feasibility check.

/// Half side of the square map: the map is `(−HALF_MAP, HALF_MAP)²`.
pub const HALF_MAP: f32 = 0.5;

/// Smallest half-extent a box obstacle is given in the physics and in every
/// geometric test, so that a θ with `w = 0` (Table 3's minimum) is still a
/// well-defined thin box rather than a degenerate shape.
pub const MIN_HALF_EXTENT: f32 = 0.0025;

/// Table 3 of the paper: per obstacle parameter (x, y, w, h) the initial
/// sampling range, the mutation step and the valid range.
pub mod table3 {
    /// Initial range, lower bounds (x, y, w, h).
    pub const INIT_LOW: [f32; 4] = [-0.3, -0.3, 0.0, 0.0];
    /// Initial range, upper bounds (x, y, w, h).
    pub const INIT_HIGH: [f32; 4] = [0.3, 0.3, 0.1, 0.1];
    /// Mutation step (x, y, w, h).
    pub const STEP: [f32; 4] = [0.02, 0.02, 0.05, 0.05];
    /// Minimal values (x, y, w, h).
    pub const MIN: [f32; 4] = [-0.5, -0.5, 0.0, 0.0];
    /// Maximal values (x, y, w, h).
    pub const MAX: [f32; 4] = [0.5, 0.5, 0.3, 0.3];
}

/// An axis-aligned box obstacle θ_i = (x, y, w, h): centre (x, y), width w and
/// height h.
pub type Theta = [f32; 4];

/// The box's effective half extents (never below [`MIN_HALF_EXTENT`]).
#[inline]
pub fn half_extents(t: &Theta) -> [f32; 2] {
    [
        (0.5 * t[2]).max(MIN_HALF_EXTENT),
        (0.5 * t[3]).max(MIN_HALF_EXTENT),
    ]
}

/// Distance from point `p` to the box (0 inside).
#[inline]
pub fn point_box_distance(p: [f32; 2], t: &Theta) -> f32 {
    let h = half_extents(t);
    let dx = ((p[0] - t[0]).abs() - h[0]).max(0.0);
    let dy = ((p[1] - t[1]).abs() - h[1]).max(0.0);
    (dx * dx + dy * dy).sqrt()
}

/// Where on segment `a`–`b` the point nearest `p` lies: `s` ∈ [0, 1] with
/// the point `a + s·(b − a)` (0 for a segment of zero length).
#[inline]
pub fn segment_param(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    if len2 > 0.0 {
        (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Distance from point `p` to segment `a`–`b`.
#[inline]
pub fn point_segment_distance(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let s = segment_param(p, a, b);
    let d = [ap[0] - s * ab[0], ap[1] - s * ab[1]];
    (d[0] * d[0] + d[1] * d[1]).sqrt()
}

/// Distance between segment `a`–`b` and the box (0 if they intersect); exact.
pub fn segment_box_distance(a: [f32; 2], b: [f32; 2], t: &Theta) -> f32 {
    let dir = [b[0] - a[0], b[1] - a[1]];
    if ray_box(a, dir, t).is_some_and(|s| s <= 1.0) || point_box_distance(a, t) == 0.0 {
        return 0.0;
    }
    let h = half_extents(t);
    let corners = [
        [t[0] - h[0], t[1] - h[1]],
        [t[0] + h[0], t[1] - h[1]],
        [t[0] + h[0], t[1] + h[1]],
        [t[0] - h[0], t[1] + h[1]],
    ];
    let mut d = point_box_distance(a, t).min(point_box_distance(b, t));
    for c in corners {
        d = d.min(point_segment_distance(c, a, b));
    }
    d
}

/// Ray `o + s·dir` (s ≥ 0) against the box: the smallest `s` of entry, or `None`
/// if missed. A ray starting inside returns `Some(0.0)`.
#[inline]
pub fn ray_box(o: [f32; 2], dir: [f32; 2], t: &Theta) -> Option<f32> {
    let h = half_extents(t);
    let mut s_min = 0.0f32;
    let mut s_max = f32::INFINITY;
    for k in 0..2 {
        let lo = t[k] - h[k];
        let hi = t[k] + h[k];
        if dir[k].abs() < 1e-12 {
            if o[k] < lo || o[k] > hi {
                return None;
            }
        } else {
            let inv = 1.0 / dir[k];
            let (mut s0, mut s1) = ((lo - o[k]) * inv, (hi - o[k]) * inv);
            if s0 > s1 {
                std::mem::swap(&mut s0, &mut s1);
            }
            s_min = s_min.max(s0);
            s_max = s_max.min(s1);
            if s_min > s_max {
                return None;
            }
        }
    }
    Some(s_min)
}

/// Ray from a point inside the map to the map's boundary (the inner face of the
/// walls) along unit direction `dir`.
#[inline]
pub fn ray_walls(o: [f32; 2], dir: [f32; 2]) -> f32 {
    let mut s = f32::INFINITY;
    for k in 0..2 {
        if dir[k] > 1e-12 {
            s = s.min((HALF_MAP - o[k]) / dir[k]);
        } else if dir[k] < -1e-12 {
            s = s.min((-HALF_MAP - o[k]) / dir[k]);
        }
    }
    s.max(0.0)
}

/// Distance of a disc of radius `r` at `p` to the inside of the map's walls
/// (negative if it pokes into a wall).
#[inline]
pub fn wall_clearance(p: [f32; 2], r: f32) -> f32 {
    (HALF_MAP - p[0].abs()).min(HALF_MAP - p[1].abs()) - r
}

/// Euclidean distance of two points.
#[inline]
pub fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1])).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_queries() {
        let t = [0.0, 0.0, 0.2, 0.1];
        assert_eq!(point_box_distance([0.05, 0.0], &t), 0.0);
        assert!((point_box_distance([0.2, 0.0], &t) - 0.1).abs() < 1e-6);
        assert!((ray_box([-0.4, 0.0], [1.0, 0.0], &t).unwrap() - 0.3).abs() < 1e-6);
        assert!(ray_box([-0.4, 0.2], [1.0, 0.0], &t).is_none());
        assert_eq!(segment_box_distance([-0.4, 0.0], [0.4, 0.0], &t), 0.0);
        assert!((segment_box_distance([-0.4, 0.1], [0.4, 0.1], &t) - 0.05).abs() < 1e-6);
        assert!((ray_walls([0.0, 0.0], [0.0, -1.0]) - 0.5).abs() < 1e-6);
    }
}
