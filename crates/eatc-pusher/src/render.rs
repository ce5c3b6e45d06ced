//! [`Render`]: the scene as simple shapes, in the style of the paper's Fig. 5/9.

use crate::geometry::{half_extents, Theta, HALF_MAP};
use crate::world::{BASE_RADIUS, LINK_RADIUS, OBJECT_RADIUS};
use crate::PusherEnv;
use eatc_core::{Color, Overlay, Render, Scene, Shape};

const WALL: Color = Color::rgb(90, 90, 90);
const OBSTACLE: Color = Color::rgb(60, 60, 70);
const PREVIOUS: Color = Color::rgb(220, 40, 40);
const GOAL: Color = Color::rgb(30, 160, 60);
const OBJECT: Color = Color::rgb(240, 150, 20);
const BASE: Color = Color::rgb(40, 90, 200);
const ARM: Color = Color::rgb(20, 40, 120);
const PATHS: [Color; 4] = [
    Color::rgb(150, 50, 200),
    Color::rgb(0, 150, 170),
    Color::rgb(200, 120, 0),
    Color::rgb(120, 120, 120),
];

fn rect(t: &Theta, fill: Option<Color>, stroke: Option<Color>) -> Shape {
    let h = half_extents(t);
    Shape::Rect {
        min: [t[0] - h[0], t[1] - h[1]],
        max: [t[0] + h[0], t[1] + h[1]],
        fill,
        stroke,
    }
}

impl Render for PusherEnv {
    /// Walls, obstacles (filled), the obstacles before the generator's change
    /// (`overlay.previous_params`, flat θ as [`eatc_core::EnvParams::params`],
    /// red outlines), the goal (tolerance circle and centre), the object, the
    /// base and arm, and each overlay path as a polyline with a dot per sub-goal.
    fn render(&self, overlay: &Overlay) -> Scene {
        let m = HALF_MAP;
        let w = 0.03;
        let mut shapes = vec![
            Shape::Rect {
                min: [-m - w, -m - w],
                max: [m + w, -m],
                fill: Some(WALL),
                stroke: None,
            },
            Shape::Rect {
                min: [-m - w, m],
                max: [m + w, m + w],
                fill: Some(WALL),
                stroke: None,
            },
            Shape::Rect {
                min: [-m - w, -m],
                max: [-m, m],
                fill: Some(WALL),
                stroke: None,
            },
            Shape::Rect {
                min: [m, -m],
                max: [m + w, m],
                fill: Some(WALL),
                stroke: None,
            },
        ];
        for t in &self.ep.theta {
            shapes.push(rect(t, Some(OBSTACLE), None));
        }
        if let Some(prev) = &overlay.previous_params {
            for c in prev.chunks_exact(4) {
                shapes.push(rect(&[c[0], c[1], c[2], c[3]], None, Some(PREVIOUS)));
            }
        }
        let goal = self.ep.task.goal;
        shapes.push(Shape::Circle {
            center: goal,
            radius: self.config.goal_tolerance,
            fill: None,
            stroke: Some(GOAL),
        });
        shapes.push(Shape::Circle {
            center: goal,
            radius: 0.008,
            fill: Some(GOAL),
            stroke: None,
        });
        for (p, path) in overlay.paths.iter().enumerate() {
            let color = PATHS[p % PATHS.len()];
            let points: Vec<[f32; 2]> = path
                .iter()
                .filter(|g| g.len() >= 2)
                .map(|g| [g[0], g[1]])
                .collect();
            if points.len() >= 2 {
                shapes.push(Shape::Line {
                    points: points.clone(),
                    color,
                    width: 2,
                });
            }
            for q in points {
                shapes.push(Shape::Circle {
                    center: q,
                    radius: 0.007,
                    fill: Some(color),
                    stroke: None,
                });
            }
        }
        let k = &self.ep.kin;
        shapes.push(Shape::Circle {
            center: k.object,
            radius: OBJECT_RADIUS,
            fill: Some(OBJECT),
            stroke: Some(Color::rgb(0, 0, 0)),
        });
        shapes.push(Shape::Circle {
            center: k.base,
            radius: BASE_RADIUS,
            fill: Some(BASE),
            stroke: Some(Color::rgb(0, 0, 0)),
        });
        let segs = self.world.link_segments();
        let mut arm = vec![segs[0][0]];
        arm.extend(segs.iter().map(|s| s[1]));
        shapes.push(Shape::Line {
            points: arm,
            color: ARM,
            width: 4,
        });
        shapes.push(Shape::Circle {
            center: k.ee,
            radius: LINK_RADIUS * 1.5,
            fill: Some(Color::rgb(255, 255, 255)),
            stroke: Some(ARM),
        });
        let t = self.ep.task_ref;
        Scene {
            bounds: [-m - w, -m - w, m + w, m + w],
            shapes,
            caption: format!(
                "pusher {:?} env {} task {} · step {} · phase {}/2",
                t.split, t.env, t.task, self.ep.steps, self.ep.phase
            ),
        }
    }
}
