//! When a task is a valid placement on an obstacle layout: base,
//! stretched-out arm, object and goal disc clear of the obstacles, walls and
//! each other (by [`CLEARANCE`]), neither phase already complete (end
//! effector or goal not already within the goal tolerance of the object),
//! and the feasibility check (`crate::feasibility::Feasibility`) passing. The
//! suite's task sampler and the task parameters both apply these rules.

use crate::feasibility::Feasibility;
use crate::geometry::{
    dist, point_box_distance, point_segment_distance, segment_box_distance, wall_clearance, Theta,
};
use crate::world::{
    arm_chain, BASE_RADIUS, LINK_LENGTH, LINK_RADIUS, N_JOINTS, OBJECT_RADIUS, START_JOINTS,
};
use serde::{Deserialize, Serialize};

/// Clearance kept between things that must not overlap (m).
pub const CLEARANCE: f32 = 0.002;

/// One task: where the robot's base starts, where the object lies, the goal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Base start position.
    pub robot: [f32; 2],
    /// Object start position.
    pub object: [f32; 2],
    /// Goal position of the object.
    pub goal: [f32; 2],
}

/// Does a robot at `p` with joints `q` keep clear of `t` (by `CLEARANCE`)?
pub fn robot_clear_of_box(p: [f32; 2], q: &[f32; N_JOINTS], t: &Theta) -> bool {
    if point_box_distance(p, t) < BASE_RADIUS + CLEARANCE {
        return false;
    }
    let (angles, origins, _) = arm_chain(p, q);
    (0..N_JOINTS).all(|i| {
        let a = origins[i];
        let b = [
            a[0] + LINK_LENGTH * angles[i].cos(),
            a[1] + LINK_LENGTH * angles[i].sin(),
        ];
        segment_box_distance(a, b, t) >= LINK_RADIUS + CLEARANCE
    })
}

/// Whether `task` is a valid placement on `obstacles` (the rules of the module
/// docs; the suite's sampler applies the same ones, its sampling ranges keeping
/// object and goal away from the walls).
pub(crate) fn placement_valid(
    task: &Task,
    obstacles: &[Theta],
    tolerance: f32,
    grid: &mut Feasibility,
) -> bool {
    let Task {
        robot,
        object,
        goal,
    } = *task;
    let (angles, origins, ee) = arm_chain(robot, &START_JOINTS);
    let arm_ok = (0..N_JOINTS).all(|i| {
        let a = origins[i];
        let b = [
            a[0] + LINK_LENGTH * angles[i].cos(),
            a[1] + LINK_LENGTH * angles[i].sin(),
        ];
        point_segment_distance(object, a, b) >= OBJECT_RADIUS + LINK_RADIUS + CLEARANCE
            && wall_clearance(b, LINK_RADIUS + CLEARANCE) >= 0.0
    });
    let ok = arm_ok
        && dist(robot, object) >= BASE_RADIUS + OBJECT_RADIUS + CLEARANCE
        && dist(ee, object) > tolerance
        && dist(object, goal) > tolerance
        && wall_clearance(robot, BASE_RADIUS + CLEARANCE) >= 0.0
        && wall_clearance(object, OBJECT_RADIUS + CLEARANCE) >= 0.0
        && wall_clearance(goal, OBJECT_RADIUS + CLEARANCE) >= 0.0
        && obstacles.iter().all(|t| {
            robot_clear_of_box(robot, &START_JOINTS, t)
                && point_box_distance(object, t) >= OBJECT_RADIUS + CLEARANCE
                && point_box_distance(goal, t) >= OBJECT_RADIUS + CLEARANCE
        });
    ok && grid.check(obstacles, robot, object, goal)
}
