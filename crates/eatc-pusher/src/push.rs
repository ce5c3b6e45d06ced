//! The geometry of a push, shared by the rewards, the key-step rule, the
//! observation and the scripted controller.
//!
//! A push toward a target moves the object along `u = (target − object)/‖·‖`,
//! so the end effector must be on the object's far side from the target: the
//! **pre-push point** `P = object − PRE_PUSH_OFFSET · u`. The end effector
//! cannot enter the disc of radius [`CONTACT_RADIUS`] around the object's
//! centre (object radius + link radius), so distances to `P` are measured
//! around that disc ([`around_object`]): going round the object to its pushing
//! side is progress, not a detour that the shaping punishes.
//!
//! **Key step** (phase 0 → 1, [`on_pushing_side`]): the end effector within the
//! goal tolerance of the object's centre *and* within [`PUSHING_SIDE_DEG`] of the
//! direction straight behind it (`(ee − object) · u ≤ −cos(60°) ‖ee − object‖`).

use crate::geometry::dist;
use crate::world::{LINK_RADIUS, OBJECT_RADIUS};

/// Radius of the disc around the object's centre that the end effector (a
/// link capsule's tip) cannot enter: object radius + link radius (m).
pub const CONTACT_RADIUS: f32 = OBJECT_RADIUS + LINK_RADIUS;
/// Distance of the pre-push point behind the object's centre (m): 5 mm of
/// clearance beyond contact.
pub const PRE_PUSH_OFFSET: f32 = CONTACT_RADIUS + 0.005;
/// Half-angle of the pushing side (degrees): the end effector is on the
/// pushing side when it lies within this angle of the direction straight
/// behind the object (seen from the target).
pub const PUSHING_SIDE_DEG: f32 = 60.0;
/// Weight of the end effector → pre-push point distance in phase 1's shaping
/// potential (besides the object → goal distance).
pub const PHASE1_CONTACT_WEIGHT: f32 = 1.0;

/// Unit push direction from `object` toward `target` (+x when they coincide).
pub fn push_direction(object: [f32; 2], target: [f32; 2]) -> [f32; 2] {
    let d = [target[0] - object[0], target[1] - object[1]];
    let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if n < 1e-9 {
        [1.0, 0.0]
    } else {
        [d[0] / n, d[1] / n]
    }
}

/// The pre-push point behind `object` for a push toward `target`.
pub fn pre_push_point(object: [f32; 2], target: [f32; 2]) -> [f32; 2] {
    let u = push_direction(object, target);
    [
        object[0] - PRE_PUSH_OFFSET * u[0],
        object[1] - PRE_PUSH_OFFSET * u[1],
    ]
}

/// Whether the end effector `ee` completes the key step for a push of
/// `object` toward `target`: within `tolerance` of the object's centre and on
/// its pushing side (module docs).
pub fn on_pushing_side(ee: [f32; 2], object: [f32; 2], target: [f32; 2], tolerance: f32) -> bool {
    let r = [ee[0] - object[0], ee[1] - object[1]];
    let d = (r[0] * r[0] + r[1] * r[1]).sqrt();
    if d > tolerance {
        return false;
    }
    let u = push_direction(object, target);
    r[0] * u[0] + r[1] * u[1] <= -PUSHING_SIDE_DEG.to_radians().cos() * d
}

/// Shortest path length from `a` to `b` that keeps out of the disc of radius
/// `r` around `c` (points inside the disc count as on its rim): the straight
/// line when it clears the disc, else tangent, arc, tangent.
pub fn around_disc(a: [f32; 2], b: [f32; 2], c: [f32; 2], r: f32) -> f32 {
    let (da, db) = (dist(a, c).max(r), dist(b, c).max(r));
    let straight = dist(a, b);
    if crate::geometry::point_segment_distance(c, a, b) >= r || straight < 1e-9 {
        return straight;
    }
    let ta = (da * da - r * r).max(0.0).sqrt();
    let tb = (db * db - r * r).max(0.0).sqrt();
    let (va, vb) = ([a[0] - c[0], a[1] - c[1]], [b[0] - c[0], b[1] - c[1]]);
    let cross = va[0] * vb[1] - va[1] * vb[0];
    let dot = va[0] * vb[0] + va[1] * vb[1];
    let angle = cross.atan2(dot).abs();
    let arc = angle - (r / da).clamp(-1.0, 1.0).acos() - (r / db).clamp(-1.0, 1.0).acos();
    if arc <= 0.0 {
        straight
    } else {
        ta + tb + r * arc
    }
}

/// Distance from the end effector to the pre-push point, around the object
/// ([`around_disc`] with [`CONTACT_RADIUS`]).
pub fn around_object(ee: [f32; 2], object: [f32; 2], target: [f32; 2]) -> f32 {
    around_disc(ee, pre_push_point(object, target), object, CONTACT_RADIUS)
}

/// The shaping distance of `phase` (0: reach; else: push), whose decrease the
/// exploration term pays: phase 0 `around_object(ee)`, phase 1
/// `‖object − goal‖ + PHASE1_CONTACT_WEIGHT · around_object(ee)`.
pub fn phase_distance(phase: usize, ee: [f32; 2], object: [f32; 2], goal: [f32; 2]) -> f32 {
    let reach = around_object(ee, object, goal);
    match phase {
        0 => reach,
        _ => dist(object, goal) + PHASE1_CONTACT_WEIGHT * reach,
    }
}

/// The shaping distance toward an interior sub-goal `g` of `phase` (the
/// trainer's pursued goal, `GoalEnv::pursue`): phase 0 (g an end-effector
/// point) the path from the end effector to g around the object
/// ([`around_disc`]); phase 1 (g an object position) [`phase_distance`] with g
/// in place of the goal: the object's distance to g plus the end effector's
/// distance to the pre-push point for g.
pub fn subgoal_distance(phase: usize, ee: [f32; 2], object: [f32; 2], g: [f32; 2]) -> f32 {
    match phase {
        0 => around_disc(ee, g, object, CONTACT_RADIUS),
        _ => phase_distance(1, ee, object, g),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn around_disc_goes_round_the_object() {
        let c = [0.0, 0.0];
        // clear line: straight
        assert!((around_disc([-1.0, 0.5], [1.0, 0.5], c, 0.1) - 2.0).abs() < 1e-6);
        // straight through the centre between opposite rim points: half the circumference
        let d = around_disc([-0.1, 0.0], [0.1, 0.0], c, 0.1);
        assert!((d - std::f32::consts::PI * 0.1).abs() < 1e-5, "{d}");
        // from outside to the far rim point: tangent + arc, longer than the line
        let d = around_disc([0.3, 0.0], [-0.1, 0.0], c, 0.1);
        let t = (0.09f32 - 0.01).sqrt();
        let arc = std::f32::consts::PI - (0.1f32 / 0.3).acos();
        assert!((d - (t + 0.1 * arc)).abs() < 1e-5, "{d}");
    }

    #[test]
    fn pushing_side_is_the_far_side_from_the_target() {
        let (obj, goal) = ([0.0, 0.0], [-0.3, 0.0]);
        // the goal lies at −x: the pushing side is +x
        assert!(on_pushing_side([0.04, 0.0], obj, goal, 0.05));
        assert!(on_pushing_side([0.03, 0.02], obj, goal, 0.05), "33.7° off");
        assert!(!on_pushing_side([0.0, 0.04], obj, goal, 0.05), "beside");
        assert!(!on_pushing_side([-0.04, 0.0], obj, goal, 0.05), "in front");
        assert!(!on_pushing_side([0.06, 0.0], obj, goal, 0.05), "too far");
        let p = pre_push_point(obj, goal);
        assert!((p[0] - PRE_PUSH_OFFSET).abs() < 1e-7 && p[1] == 0.0);
    }
}
