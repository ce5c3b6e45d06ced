//! The obstacle-aware scripted pusher (the solvability check and the ceiling
//! of every learning result). It acts only through the environment's public
//! action interface (6 values in [−1, 1]) and reads [`PusherEnv::robot_state`],
//! the goal and the obstacles.
//!
//! At the first step of an episode it plans the object's path to the goal
//! ([`PushPlanner::object_path`], `crate::plan`). It then works segment by
//! segment toward the current waypoint `w`, re-aiming `u = (w − object)/‖·‖`
//! from the object's current position every step:
//!
//! - **Approach**: the base follows a planned path (arm folded, around the
//!   object and the obstacles) to the aligning position behind the object,
//!   `object − (APPROACH_OFFSET + ARM_BACK)·u`; within 2 cm of it the arm
//!   straightens along `u` and the base settles there; once the end effector
//!   is behind the object and the arm aligned, it pushes.
//! - **Push**: drive along `u` at full speed (slower in the last 5 cm), with a
//!   correction that keeps the end effector on the contact point
//!   `object − contact·u`; the arm is held straight along `u`.
//!
//! A waypoint is done when the object comes within 1 cm of it or passes it;
//! when the end effector slips off the object's back (more than 2 cm sideways
//! or in front of the contact point) it approaches again (re-positioning), and
//! when the object has drifted more than 3 cm off its path segment the object
//! path is re-planned from where it is.

use crate::env::RobotState;
use crate::geometry::dist;
use crate::plan::{PushPlanner, APPROACH_BASE_BACK, FOLD};
use crate::push::{push_direction, CONTACT_RADIUS};
use crate::world::{wrap, N_JOINTS};
use crate::PusherEnv;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Approach,
    Push,
}

/// The controller; stateful (plan, mode), reset it per episode.
#[derive(Debug, Clone)]
pub struct ScriptedPusher {
    mode: Mode,
    planner: PushPlanner,
    waypoints: Vec<[f32; 2]>,
    next: usize,
    seg_start: [f32; 2],
    planned: bool,
    base_path: Vec<[f32; 2]>,
    base_target: [f32; 2],
    base_age: usize,
    replans: usize,
    blind: bool,
}

impl Default for ScriptedPusher {
    fn default() -> Self {
        Self::new()
    }
}

fn sub(a: [f32; 2], b: [f32; 2]) -> [f32; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f32; 2]) -> f32 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

fn dot(a: [f32; 2], b: [f32; 2]) -> f32 {
    a[0] * b[0] + a[1] * b[1]
}

/// Lateral distance of `p` from the line through `a` and `b`.
fn lateral(p: [f32; 2], a: [f32; 2], b: [f32; 2]) -> f32 {
    let u = push_direction(a, b);
    let r = sub(p, a);
    (r[0] * u[1] - r[1] * u[0]).abs()
}

impl ScriptedPusher {
    /// A controller that plans at its first step.
    pub fn new() -> Self {
        ScriptedPusher {
            mode: Mode::Approach,
            planner: PushPlanner::new(),
            waypoints: Vec::new(),
            next: 0,
            seg_start: [0.0; 2],
            planned: false,
            base_path: Vec::new(),
            base_target: [f32::INFINITY; 2],
            base_age: 0,
            replans: 0,
            blind: false,
        }
    }

    /// A controller that plans as if there were no obstacles (a straight push
    /// behind the object toward the goal): the naive baseline, and a way to
    /// shove the object into obstacles in tests.
    pub fn obstacle_blind() -> Self {
        ScriptedPusher {
            blind: true,
            ..Self::new()
        }
    }

    fn obstacles<'a>(&self, env: &'a PusherEnv) -> &'a [crate::geometry::Theta] {
        if self.blind {
            &[]
        } else {
            env.obstacles()
        }
    }

    /// Start a new episode.
    pub fn reset(&mut self) {
        self.mode = Mode::Approach;
        self.planned = false;
        self.waypoints.clear();
        self.next = 0;
        self.base_path.clear();
        self.base_target = [f32::INFINITY; 2];
        self.replans = 0;
    }

    /// Whether the last plan found an object path (false: it pushes straight
    /// at the goal).
    pub fn has_plan(&self) -> bool {
        self.planned && !self.waypoints.is_empty()
    }

    /// A one-line summary of the controller's state (mode, waypoint, plan),
    /// for diagnostics.
    pub fn summary(&self) -> String {
        format!(
            "{:?} waypoint {}/{} replans {} next {:?}",
            self.mode,
            self.next,
            self.waypoints.len(),
            self.replans,
            self.waypoints.get(self.next)
        )
    }

    fn plan(&mut self, env: &PusherEnv, object: [f32; 2]) {
        let goal = env.goal();
        if !self
            .planner
            .object_path(self.obstacles(env), object, goal, &mut self.waypoints)
        {
            self.waypoints.clear();
            self.waypoints.push(goal);
        }
        self.planned = true;
        self.next = 0;
        self.seg_start = object;
    }

    /// Write the action for the current state of `env` into `action` (6 dims).
    pub fn act(&mut self, env: &PusherEnv, action: &mut [f32]) {
        let s: RobotState = env.robot_state();
        let cfg = env.config();
        if !self.planned {
            self.plan(env, s.object);
        }
        // advance past reached waypoints; re-plan when the object drifted off
        while self.next + 1 < self.waypoints.len() {
            let w = self.waypoints[self.next];
            let u = push_direction(self.seg_start, w);
            if dist(s.object, w) < 0.01 || dot(sub(s.object, w), u) > 0.0 {
                self.seg_start = w;
                self.next += 1;
            } else {
                break;
            }
        }
        let w = self.waypoints[self.next];
        if self.replans < 20 && lateral(s.object, self.seg_start, w) > 0.03 {
            self.replans += 1;
            self.plan(env, s.object);
            self.mode = Mode::Approach;
        }
        let w = self.waypoints[self.next];
        let final_leg = self.next + 1 == self.waypoints.len();
        let u = push_direction(s.object, w);
        let dw = dist(s.object, w);
        let contact = CONTACT_RADIUS + 0.002;
        let rel = sub(s.ee, s.object);
        let along = dot(rel, u);
        let side = rel[0] * u[1] - rel[1] * u[0];
        let per_step = cfg.joint_max_speed * cfg.step_seconds();
        let straight = [u[1].atan2(u[0]), 0.0, 0.0, 0.0];

        if self.mode == Mode::Push && (side.abs() > 0.02 || along > -contact + 0.012) {
            self.mode = Mode::Approach;
        }
        let align = [
            s.object[0] - u[0] * APPROACH_BASE_BACK,
            s.object[1] - u[1] * APPROACH_BASE_BACK,
        ];
        let (q_des, v): ([f32; N_JOINTS], [f32; 2]) = match self.mode {
            Mode::Push => {
                let slow = if final_leg {
                    (dw / 0.05).clamp(0.3, 1.0)
                } else {
                    1.0
                };
                let speed = cfg.base_max_speed * slow;
                let behind = [s.object[0] - u[0] * contact, s.object[1] - u[1] * contact];
                let e = sub(behind, s.ee);
                (
                    straight,
                    [u[0] * speed + 3.0 * e[0], u[1] * speed + 3.0 * e[1]],
                )
            }
            Mode::Approach => {
                let to_align = dist(s.base, align);
                if to_align > 0.02 {
                    // travel folded along a planned path
                    self.base_age += 1;
                    if dist(self.base_target, align) > 0.01
                        || self.base_age > 20
                        || self.base_path.is_empty()
                    {
                        self.base_age = 0;
                        self.base_target = align;
                        let obstacles = self.obstacles(env);
                        if !self.planner.base_path(
                            obstacles,
                            s.base,
                            align,
                            Some(s.object),
                            &mut self.base_path,
                        ) {
                            self.base_path.clear();
                            self.base_path.push(align);
                        }
                    }
                    // drop waypoints already reached; aim a few cells ahead
                    while self.base_path.len() > 1 && dist(s.base, self.base_path[0]) < 0.015 {
                        self.base_path.remove(0);
                    }
                    let aim = self.base_path[0];
                    let e = sub(aim, s.base);
                    let ne = norm(e).max(1e-6);
                    let speed = cfg.base_max_speed * (ne / 0.01).min(1.0);
                    let fold = [s.joint_targets[0], FOLD, FOLD, FOLD];
                    (fold, [e[0] / ne * speed, e[1] / ne * speed])
                } else {
                    let aligned =
                        (0..N_JOINTS).all(|i| wrap(straight[i] - s.joints[i]).abs() < 0.1);
                    if aligned && to_align < 0.006 && side.abs() < 0.01 && along < -contact {
                        self.mode = Mode::Push;
                    }
                    let e = sub(align, s.base);
                    (straight, [e[0] * 2.0, e[1] * 2.0])
                }
            }
        };
        for i in 0..N_JOINTS {
            // steer the servo target (open loop, so the arm's own swing is not fed back)
            let to_target = wrap(q_des[i] - s.joint_targets[i]);
            action[2 + i] = (to_target / per_step).clamp(-1.0, 1.0);
        }
        let vmax = cfg.base_max_speed;
        let scale = (norm(v) / vmax).max(1.0);
        action[0] = v[0] / (vmax * scale);
        action[1] = v[1] / (vmax * scale);
    }
}
