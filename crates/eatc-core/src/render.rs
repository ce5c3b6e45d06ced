//! The renderer hook: an environment describes what it looks like as a
//! [`Scene`] of simple shapes in world coordinates; the `eatc` binary rasterises
//! scenes to PNG/SVG. Simulators therefore need no drawing library.

use serde::{Deserialize, Serialize};

/// An RGBA colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Color(pub u8, pub u8, pub u8, pub u8);

impl Color {
    /// An opaque colour.
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Color(r, g, b, 255)
    }
}

/// One drawing primitive, in world coordinates (y up).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// Axis-aligned rectangle from `min` to `max`.
    Rect {
        /// Lower-left corner.
        min: [f32; 2],
        /// Upper-right corner.
        max: [f32; 2],
        /// Fill colour (`None`: outline only).
        fill: Option<Color>,
        /// Outline colour.
        stroke: Option<Color>,
    },
    /// Circle.
    Circle {
        /// Centre.
        center: [f32; 2],
        /// Radius in world units.
        radius: f32,
        /// Fill colour (`None`: outline only).
        fill: Option<Color>,
        /// Outline colour.
        stroke: Option<Color>,
    },
    /// Polyline through `points`.
    Line {
        /// Vertices.
        points: Vec<[f32; 2]>,
        /// Colour.
        color: Color,
        /// Width in pixels.
        width: u32,
    },
    /// Text whose top-left corner is at `pos`.
    Text {
        /// Anchor.
        pos: [f32; 2],
        /// The text.
        text: String,
        /// Colour.
        color: Color,
        /// Height in world units.
        size: f32,
    },
}

/// Shapes drawn in order over a world-coordinate viewport.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Scene {
    /// Viewport `[x_min, y_min, x_max, y_max]` in world coordinates.
    pub bounds: [f32; 4],
    /// Shapes, painted in order.
    pub shapes: Vec<Shape>,
    /// A caption for the figure (task, step, reward, ...).
    pub caption: String,
}

/// What to draw over the environment.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Overlay {
    /// Sub-goal paths to draw (each a sequence of goal-space points), e.g. the
    /// sub-goals of one tree layer.
    pub paths: Vec<Vec<Vec<f32>>>,
    /// Environment parameters θ before the generator's change, drawn outlined.
    pub previous_params: Option<Vec<f32>>,
}

/// An environment that can draw itself.
pub trait Render {
    /// Describe the current state plus `overlay` as a scene.
    fn render(&self, overlay: &Overlay) -> Scene;
}
