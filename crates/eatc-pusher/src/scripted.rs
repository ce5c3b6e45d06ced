//! A scripted controller for the pusher (the solvability check): hold
//! the arm straight along the object → goal direction, drive the end effector
//! to a point behind the object (going round it if needed), then push along the
//! line to the goal, re-aiming from the object's current position every step.
//! It ignores obstacles, so it is meant for obstacle-free tasks.

use crate::env::RobotState;
use crate::geometry::{dist, point_segment_distance};
use crate::world::{wrap, LINK_RADIUS, N_JOINTS, OBJECT_RADIUS};
use crate::PusherEnv;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Approach,
    Push,
}

/// The controller; stateful (approach / push mode), reset it per episode.
#[derive(Debug, Clone)]
pub struct ScriptedPusher {
    mode: Mode,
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

impl ScriptedPusher {
    /// A controller in approach mode.
    pub fn new() -> Self {
        ScriptedPusher {
            mode: Mode::Approach,
        }
    }

    /// Start a new episode.
    pub fn reset(&mut self) {
        self.mode = Mode::Approach;
    }

    /// Write the action for the current state of `env` into `action` (6 dims).
    pub fn act(&mut self, env: &PusherEnv, action: &mut [f32]) {
        let s: RobotState = env.robot_state();
        let goal = env.goal();
        let cfg = env.config();
        let to_goal = sub(goal, s.object);
        let dg = norm(to_goal).max(1e-6);
        let d = [to_goal[0] / dg, to_goal[1] / dg];
        let n = [-d[1], d[0]];
        let contact = OBJECT_RADIUS + LINK_RADIUS + 0.002;
        let rel = sub(s.ee, s.object);
        let along = rel[0] * d[0] + rel[1] * d[1];
        let lateral = rel[0] * n[0] + rel[1] * n[1];

        // arm: straight, pointing along d (joint 0 turns freely: wrapped error)
        let q_des = [d[1].atan2(d[0]), 0.0, 0.0, 0.0];
        let mut aligned = true;
        let per_step = cfg.joint_max_speed * cfg.step_seconds();
        for i in 0..N_JOINTS {
            // steer the servo target (open loop, so the arm's own swing is not fed back)
            let to_target = wrap(q_des[i] - s.joint_targets[i]);
            action[2 + i] = (to_target / per_step).clamp(-1.0, 1.0);
            aligned &= wrap(q_des[i] - s.joints[i]).abs() < 0.2;
        }

        let behind = [s.object[0] - d[0] * contact, s.object[1] - d[1] * contact];
        let far_off = contact + 0.04;
        let far = [s.object[0] - d[0] * far_off, s.object[1] - d[1] * far_off];
        if self.mode == Mode::Push && (lateral.abs() > 0.02 || along > -contact + 0.012) {
            self.mode = Mode::Approach;
        }
        let v_ee = match self.mode {
            Mode::Approach => {
                let target = if point_segment_distance(s.object, s.ee, far) < OBJECT_RADIUS + 0.02
                    && along > -far_off + 0.01
                {
                    // go round the object on the side the end effector is on
                    let side = if lateral >= 0.0 { 1.0 } else { -1.0 };
                    [
                        s.object[0] + side * n[0] * far_off - d[0] * 0.02,
                        s.object[1] + side * n[1] * far_off - d[1] * 0.02,
                    ]
                } else {
                    far
                };
                if dist(s.ee, far) < 0.01 && aligned {
                    self.mode = Mode::Push;
                }
                let e = sub(target, s.ee);
                let gain = 2.0 / cfg.step_seconds().max(1e-3) * 0.05; // reach in ~0.5 s
                [e[0] * gain, e[1] * gain]
            }
            Mode::Push => {
                let speed = cfg.base_max_speed * (dg / 0.05).clamp(0.3, 1.0);
                let e = sub(behind, s.ee);
                [d[0] * speed + 3.0 * e[0], d[1] * speed + 3.0 * e[1]]
            }
        };
        let v = cfg.base_max_speed;
        let scale = (norm(v_ee) / v).max(1.0);
        action[0] = v_ee[0] / (v * scale);
        action[1] = v_ee[1] / (v * scale);
    }
}
