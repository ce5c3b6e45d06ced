//! [`Render`] for the arm: two orthographic views side by side — top (x–y,
//! left) and side (x–z, right) — with the arm's links, obstacles, the goal, the
//! start and sub-goal overlay paths.

use crate::env::ArmEnv;
use crate::theta::PARAMS_PER_OBSTACLE;
use eatc_core::{Color, GoalEnv, Overlay, Render, Scene, Shape};
use glam::DVec3;

/// Scene-y offset of the top view (world y + this).
const TOP_Y_OFFSET: f64 = 0.65;
/// Scene-x offset of the side view (world x + this).
const SIDE_X_OFFSET: f64 = 1.55;
/// World extent of each view along its horizontal axis (x).
const X_RANGE: (f64, f64) = (-0.4, 1.0);

fn top(p: [f64; 3]) -> [f32; 2] {
    [p[0] as f32, (p[1] + TOP_Y_OFFSET) as f32]
}

fn side(p: [f64; 3]) -> [f32; 2] {
    [(p[0] + SIDE_X_OFFSET) as f32, p[2] as f32]
}

fn rect(a: [f32; 2], b: [f32; 2], fill: Option<Color>, stroke: Option<Color>) -> Shape {
    Shape::Rect {
        min: [a[0].min(b[0]), a[1].min(b[1])],
        max: [a[0].max(b[0]), a[1].max(b[1])],
        fill,
        stroke,
    }
}

const PATH_COLORS: [Color; 4] = [
    Color::rgb(230, 120, 20),
    Color::rgb(150, 60, 200),
    Color::rgb(20, 150, 160),
    Color::rgb(200, 40, 90),
];

impl Render for ArmEnv {
    fn render(&self, overlay: &Overlay) -> Scene {
        let mut shapes = Vec::new();
        let frame_c = Color::rgb(120, 120, 120);
        let (x0, x1) = X_RANGE;
        // panels
        shapes.push(rect(
            top([x0, -0.7, 0.0]),
            top([x1, 0.7, 0.0]),
            Some(Color::rgb(250, 250, 250)),
            Some(frame_c),
        ));
        shapes.push(rect(
            side([x0, 0.0, -0.05]),
            side([x1, 0.0, 1.35]),
            Some(Color::rgb(250, 250, 250)),
            Some(frame_c),
        ));
        // floor in the side view
        shapes.push(Shape::Line {
            points: vec![side([x0, 0.0, 0.0]), side([x1, 0.0, 0.0])],
            color: Color::rgb(90, 70, 50),
            width: 2,
        });
        // workspace (goal space) outline
        let w = self.config().workspace;
        let ws = Color::rgb(180, 180, 220);
        shapes.push(rect(top(w.low), top(w.high), None, Some(ws)));
        shapes.push(rect(side(w.low), side(w.high), None, Some(ws)));
        // obstacles before the generator's change
        if let Some(prev) = &overlay.previous_params {
            for t in prev.chunks_exact(PARAMS_PER_OBSTACLE) {
                let (c, h) = (
                    [f64::from(t[0]), f64::from(t[1]), f64::from(t[2])],
                    0.5 * f64::from(t[3]),
                );
                let (lo, hi) = (
                    [c[0] - h, c[1] - h, c[2] - h],
                    [c[0] + h, c[1] + h, c[2] + h],
                );
                shapes.push(rect(top(lo), top(hi), None, Some(Color::rgb(0, 90, 110))));
                shapes.push(rect(side(lo), side(hi), None, Some(Color::rgb(0, 90, 110))));
            }
        }
        // obstacles (cyan, as the paper's Fig. 2)
        let cyan = Color(0, 200, 220, 200);
        for o in self.obstacles() {
            let c = DVec3::from_array(o.center);
            let h = DVec3::from_array(o.half_extents);
            let (lo, hi) = ((c - h).to_array(), (c + h).to_array());
            shapes.push(rect(
                top(lo),
                top(hi),
                Some(cyan),
                Some(Color::rgb(0, 120, 140)),
            ));
            shapes.push(rect(
                side(lo),
                side(hi),
                Some(cyan),
                Some(Color::rgb(0, 120, 140)),
            ));
        }
        let s = self.state();
        let eps = self.spec_goal_tolerance();
        // start and goal
        for (p, col) in [
            (s.start_ee, Color::rgb(230, 100, 160)),
            (s.goal, Color::rgb(20, 160, 60)),
        ] {
            for v in [top(p), side(p)] {
                shapes.push(Shape::Circle {
                    center: v,
                    radius: eps,
                    fill: Some(col),
                    stroke: Some(Color::rgb(0, 0, 0)),
                });
            }
        }
        // sub-goal paths
        for (k, path) in overlay.paths.iter().enumerate() {
            let col = PATH_COLORS[k % PATH_COLORS.len()];
            let pts: Vec<[f64; 3]> = path
                .iter()
                .filter(|g| g.len() >= 3)
                .map(|g| [f64::from(g[0]), f64::from(g[1]), f64::from(g[2])])
                .collect();
            for proj in [top as fn([f64; 3]) -> [f32; 2], side] {
                shapes.push(Shape::Line {
                    points: pts.iter().map(|&p| proj(p)).collect(),
                    color: col,
                    width: 2,
                });
                for &p in &pts {
                    shapes.push(Shape::Circle {
                        center: proj(p),
                        radius: 0.5 * eps,
                        fill: None,
                        stroke: Some(col),
                    });
                }
            }
        }
        // the arm: polyline through the link origins
        let chain = self.chain();
        let (mut frames, _) = chain.buffers();
        chain.forward(&s.q, &mut frames);
        let mut pts: Vec<[f64; 3]> = Vec::with_capacity(frames.len());
        for f in &frames {
            let p = f.translation.to_array();
            if pts
                .last()
                .is_none_or(|l| DVec3::from_array(*l).distance(f.translation) > 1e-6)
            {
                pts.push(p);
            }
        }
        let arm_c = if s.last_step_collided {
            Color::rgb(220, 30, 30)
        } else {
            Color::rgb(60, 60, 70)
        };
        for proj in [top as fn([f64; 3]) -> [f32; 2], side] {
            shapes.push(Shape::Line {
                points: pts.iter().map(|&p| proj(p)).collect(),
                color: arm_c,
                width: 5,
            });
            for &p in &pts {
                shapes.push(Shape::Circle {
                    center: proj(p),
                    radius: 0.015,
                    fill: Some(Color::rgb(240, 240, 240)),
                    stroke: Some(arm_c),
                });
            }
            shapes.push(Shape::Circle {
                center: proj(s.ee),
                radius: 0.02,
                fill: Some(Color::rgb(240, 60, 40)),
                stroke: None,
            });
        }
        // labels
        let label = Color::rgb(40, 40, 40);
        shapes.push(Shape::Text {
            pos: top([x0 + 0.02, 0.68, 0.0]),
            text: "top (x-y)".into(),
            color: label,
            size: 0.05,
        });
        shapes.push(Shape::Text {
            pos: side([x0 + 0.02, 0.0, 1.33]),
            text: "side (x-z)".into(),
            color: label,
            size: 0.05,
        });
        let task = s
            .task
            .map(|t| format!("{:?} env {} task {}", t.split, t.env, t.task))
            .unwrap_or_else(|| "no task".into());
        let dist = DVec3::from_array(s.ee).distance(DVec3::from_array(s.goal));
        Scene {
            bounds: [
                (x0 - 0.05) as f32,
                -0.1,
                (x1 + SIDE_X_OFFSET + 0.05) as f32,
                1.4,
            ],
            shapes,
            caption: format!(
                "arm: {task}, step {}, phase {}/{}, |ee-goal| = {dist:.3} m{}",
                s.steps,
                self.phase(),
                self.phases(),
                if s.last_step_collided {
                    ", COLLISION"
                } else {
                    ""
                }
            ),
        }
    }
}

impl ArmEnv {
    fn spec_goal_tolerance(&self) -> f32 {
        self.config().goal_tolerance as f32
    }
}
