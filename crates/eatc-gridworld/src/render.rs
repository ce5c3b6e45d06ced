//! The gridworld as an [`eatc_core::Scene`]: cell `(x, y)` is the unit square
//! `[x, x + 1] × [y, y + 1]` (y up); a legend column sits right of the grid.

use crate::cell::{Cell, Pos, CELLS, SIZE};
use crate::env::GridEnv;
use crate::state::Status;
use eatc_core::{Color, Overlay, Render, Scene, Shape};

/// Fill colour of a cell kind (`None` for empty floor).
pub const fn cell_color(c: Cell) -> Option<Color> {
    Some(match c {
        Cell::Empty => return None,
        Cell::Wall => Color::rgb(70, 70, 78),
        Cell::Tree => Color::rgb(34, 120, 40),
        Cell::Stone => Color::rgb(150, 150, 150),
        Cell::Wood => Color::rgb(150, 100, 50),
        Cell::Metal => Color::rgb(90, 115, 150),
        Cell::Axe => Color::rgb(235, 150, 30),
        Cell::Deer => Color::rgb(205, 160, 105),
        Cell::Food => Color::rgb(215, 45, 45),
        Cell::Predator => Color::rgb(120, 40, 150),
        Cell::Lettuce => Color::rgb(130, 210, 80),
        Cell::Tomato => Color::rgb(245, 95, 60),
        Cell::Salad => Color::rgb(200, 235, 90),
        Cell::Plate => Color::rgb(240, 240, 250),
    })
}

/// Whether the glyph on a cell of this colour should be dark.
const fn dark_text(c: Cell) -> bool {
    matches!(
        c,
        Cell::Stone | Cell::Deer | Cell::Lettuce | Cell::Salad | Cell::Plate | Cell::Axe
    )
}

const FLOOR: Color = Color::rgb(250, 250, 245);
const GRID_LINE: Color = Color::rgb(205, 205, 200);
const AGENT: Color = Color::rgb(30, 90, 220);
const VIEW_OUTLINE: Color = Color::rgb(255, 190, 0);
const PATH: Color = Color::rgb(230, 0, 160);
const PREVIOUS: Color = Color::rgb(220, 0, 0);
const BLACK: Color = Color::rgb(20, 20, 20);
const WHITE: Color = Color::rgb(255, 255, 255);

fn center(p: Pos) -> [f32; 2] {
    [p.x as f32 + 0.5, p.y as f32 + 0.5]
}

fn glyph_shape(c: Cell, x: f32, y: f32, size: f32) -> Shape {
    let g = c.glyph();
    let w = 0.6 * size * g.len() as f32;
    Shape::Text {
        pos: [x + 0.5 - w / 2.0, y + 0.5 + size / 2.0],
        text: g.to_string(),
        color: if dark_text(c) { BLACK } else { WHITE },
        size,
    }
}

impl GridEnv {
    /// A one-line-per-fact text description of the episode (used as the
    /// scene caption and by the terminal mode).
    pub fn status_lines(&self) -> Vec<String> {
        let s = &self.state;
        let k = self.kind;
        let mut lines = vec![format!(
            "{} | {:?} env {} task {} | step {}/{} | return {:.3}",
            k.env_name(),
            s.task.split,
            s.task.env,
            s.task.task,
            s.steps,
            self.config.horizon,
            s.episode_return
        )];
        let inv = match s.inventory {
            Cell::Empty => "nothing".to_string(),
            c => c.name().to_string(),
        };
        lines.push(format!(
            "inventory: {inv} | facing {} | key steps {}/{}",
            s.facing.name(),
            s.phase,
            k.key_steps()
        ));
        let next = match s.status {
            Status::Running => format!("next: {}", k.key_step_name(s.phase as usize)),
            Status::Solved => "SOLVED".to_string(),
            Status::Caught => "CAUGHT by the predator".to_string(),
            Status::Truncated => "TIME UP (horizon)".to_string(),
        };
        lines.push(next);
        lines
    }
}

impl Render for GridEnv {
    fn render(&self, overlay: &Overlay) -> Scene {
        let s = &self.state;
        let mut shapes = Vec::with_capacity(2 * CELLS + 40);
        let n = SIZE as f32;
        shapes.push(Shape::Rect {
            min: [0.0, 0.0],
            max: [n, n],
            fill: Some(FLOOR),
            stroke: None,
        });
        for i in 0..CELLS {
            let p = Pos::from_index(i);
            let c = s.grid[i];
            let (x, y) = (p.x as f32, p.y as f32);
            shapes.push(Shape::Rect {
                min: [x, y],
                max: [x + 1.0, y + 1.0],
                fill: cell_color(c),
                stroke: Some(GRID_LINE),
            });
            if !matches!(c, Cell::Empty | Cell::Wall) {
                shapes.push(glyph_shape(c, x, y, 0.5));
            }
        }
        // previous obstacle positions (EG overlay), outlined
        if let Some(prev) = &overlay.previous_params {
            for (k, pair) in prev.chunks_exact(2).enumerate() {
                let (px, py) = (pair[0].round(), pair[1].round());
                let moved = s
                    .obstacles()
                    .get(k)
                    .is_none_or(|p| p.x as f32 != px || p.y as f32 != py);
                if moved {
                    shapes.push(Shape::Rect {
                        min: [px + 0.08, py + 0.08],
                        max: [px + 0.92, py + 0.92],
                        fill: None,
                        stroke: Some(PREVIOUS),
                    });
                }
            }
        }
        // the agent's 5×5 view
        let (ax, ay) = (s.agent.x as f32, s.agent.y as f32);
        shapes.push(Shape::Rect {
            min: [(ax - 2.0).max(0.0), (ay - 2.0).max(0.0)],
            max: [(ax + 3.0).min(n), (ay + 3.0).min(n)],
            fill: None,
            stroke: Some(VIEW_OUTLINE),
        });
        // the agent with a facing arrow
        let c = center(s.agent);
        shapes.push(Shape::Circle {
            center: c,
            radius: 0.36,
            fill: Some(AGENT),
            stroke: Some(BLACK),
        });
        let (dx, dy) = s.facing.delta();
        let (dx, dy) = (dx as f32, dy as f32);
        let tip = [c[0] + 0.3 * dx, c[1] + 0.3 * dy];
        let base = [c[0] - 0.25 * dx, c[1] - 0.25 * dy];
        let (px, py) = (-dy, dx);
        shapes.push(Shape::Line {
            points: vec![base, tip],
            color: WHITE,
            width: 4,
        });
        shapes.push(Shape::Line {
            points: vec![
                [
                    tip[0] - 0.18 * dx + 0.16 * px,
                    tip[1] - 0.18 * dy + 0.16 * py,
                ],
                tip,
                [
                    tip[0] - 0.18 * dx - 0.16 * px,
                    tip[1] - 0.18 * dy - 0.16 * py,
                ],
            ],
            color: WHITE,
            width: 4,
        });
        if s.inventory != Cell::Empty {
            // what the agent carries, as a small badge
            shapes.push(Shape::Circle {
                center: [c[0] - 0.28, c[1] - 0.28],
                radius: 0.17,
                fill: cell_color(s.inventory),
                stroke: Some(BLACK),
            });
        }
        // sub-goal paths
        for path in &overlay.paths {
            let pts: Vec<[f32; 2]> = path
                .iter()
                .filter(|g| g.len() >= 2)
                .map(|g| [g[0] + 0.5, g[1] + 0.5])
                .collect();
            for p in &pts {
                shapes.push(Shape::Circle {
                    center: *p,
                    radius: 0.1,
                    fill: Some(PATH),
                    stroke: None,
                });
            }
            if pts.len() >= 2 {
                shapes.push(Shape::Line {
                    points: pts,
                    color: PATH,
                    width: 2,
                });
            }
        }
        // legend of the kinds present (plus walls and the agent)
        let mut present = [false; 14];
        for c in s.grid.iter() {
            present[*c as usize] = true;
        }
        present[s.inventory as usize] = true;
        let mut y = n - 0.2;
        let lx = n + 0.3;
        shapes.push(Shape::Circle {
            center: [lx + 0.3, y - 0.3],
            radius: 0.25,
            fill: Some(AGENT),
            stroke: Some(BLACK),
        });
        shapes.push(Shape::Text {
            pos: [lx + 0.8, y - 0.05],
            text: "agent".into(),
            color: BLACK,
            size: 0.45,
        });
        y -= 0.7;
        for c in Cell::ALL {
            if c == Cell::Empty || !present[c as usize] {
                continue;
            }
            shapes.push(Shape::Rect {
                min: [lx + 0.05, y - 0.55],
                max: [lx + 0.55, y - 0.05],
                fill: cell_color(c),
                stroke: Some(BLACK),
            });
            shapes.push(Shape::Text {
                pos: [lx + 0.8, y - 0.05],
                text: if c == Cell::Wall {
                    "wall".to_string()
                } else {
                    format!("{} {}", c.glyph(), c.name())
                },
                color: BLACK,
                size: 0.45,
            });
            y -= 0.7;
        }
        shapes.push(Shape::Rect {
            min: [lx + 0.05, y - 0.55],
            max: [lx + 0.55, y - 0.05],
            fill: None,
            stroke: Some(VIEW_OUTLINE),
        });
        shapes.push(Shape::Text {
            pos: [lx + 0.8, y - 0.05],
            text: "5x5 view".into(),
            color: BLACK,
            size: 0.45,
        });
        if overlay.previous_params.is_some() {
            y -= 0.7;
            shapes.push(Shape::Rect {
                min: [lx + 0.05, y - 0.55],
                max: [lx + 0.55, y - 0.05],
                fill: None,
                stroke: Some(PREVIOUS),
            });
            shapes.push(Shape::Text {
                pos: [lx + 0.8, y - 0.05],
                text: "moved by EG".into(),
                color: BLACK,
                size: 0.45,
            });
        }
        Scene {
            bounds: [0.0, 0.0, n + 4.0, n],
            shapes,
            caption: self.status_lines().join("\n"),
        }
    }
}
