//! The obstacle parameters θ: [`PARAMS_PER_OBSTACLE`] values per cube, and
//! the cubes they describe.

use crate::collision::Obstacle;

/// Parameters of one obstacle: θ_i = (x, y, z, s), a cube of edge `s` centred at (x, y, z).
pub const PARAMS_PER_OBSTACLE: usize = 4;

pub(crate) fn theta_to_obstacles(theta: &[f64], out: &mut Vec<Obstacle>) {
    out.clear();
    for t in theta.chunks_exact(PARAMS_PER_OBSTACLE) {
        out.push(Obstacle::cube([t[0], t[1], t[2]], t[3]));
    }
}

/// Whether point `p` keeps a clearance of `margin` from every cube (the TCP
/// carries no collision geometry, so the goal itself must not sit in a cube).
pub(crate) fn point_clear(p: [f64; 3], obstacles: &[Obstacle], margin: f64) -> bool {
    obstacles
        .iter()
        .all(|o| (0..3).any(|i| (p[i] - o.center[i]).abs() >= o.half_extents[i] + margin))
}
