//! Rasterise an [`eatc_core::Scene`] to PNG or SVG with plotters.
//!
//! World coordinates (y up) map to pixels with a uniform scale so the scene's
//! bounds fill `width` pixels; the caption (one line per `\n`) is printed
//! below the scene. Text in bitmaps uses the DejaVu Sans Mono font embedded
//! from `assets/fonts/` (licence next to it), so nothing system-wide is needed.

use anyhow::{anyhow, bail, Context, Result};
use eatc_core::{Color, Scene, Shape};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, Color as _, FontStyle, RGBAColor};
use std::path::Path;
use std::sync::Once;

/// The embedded font (DejaVu Sans Mono, Bitstream Vera licence).
const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSansMono.ttf");
const FONT_NAME: &str = "sans-serif";
const MARGIN: i32 = 12;

fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // the font is a constant of the binary: failing to parse it is a build defect
        if register_font(FONT_NAME, FontStyle::Normal, FONT).is_err() {
            panic!("embedded font assets/fonts/DejaVuSansMono.ttf does not parse");
        }
    });
}

/// Image format, chosen from the output file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.png`
    Png,
    /// `.svg`
    Svg,
    /// `.gif`: an animation, one frame per scene ([`save_gif`])
    Gif,
}

impl Format {
    /// The format of `path`, or an error naming the supported extensions.
    pub fn of(path: &Path) -> Result<Format> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("png") => Ok(Format::Png),
            Some("svg") => Ok(Format::Svg),
            Some("gif") => Ok(Format::Gif),
            _ => bail!(
                "cannot tell the image format of `{}`: use a file name ending in .png, .svg or .gif (or .jsonl for a test episode's trace)",
                path.display()
            ),
        }
    }
}

/// Pixel geometry of a scene drawn `width` pixels wide.
#[derive(Debug, Clone, Copy)]
struct Frame {
    x0: f32,
    y1: f32,
    scale: f32,
    scene_h: i32,
    line_h: i32,
}

impl Frame {
    fn new(scene: &Scene, width: u32) -> (Frame, u32, u32) {
        let [x0, y0, x1, y1] = scene.bounds;
        let w = (x1 - x0).max(1e-6);
        let h = (y1 - y0).max(1e-6);
        let scale = (width as f32 - 2.0 * MARGIN as f32) / w;
        let scene_h = (h * scale).round() as i32;
        let line_h = ((width as f32) / 45.0).clamp(12.0, 28.0) as i32;
        let lines = if scene.caption.is_empty() {
            0
        } else {
            scene.caption.lines().count() as i32
        };
        let height = 2 * MARGIN + scene_h + lines * line_h + if lines > 0 { MARGIN } else { 0 };
        (
            Frame {
                x0,
                y1,
                scale,
                scene_h,
                line_h,
            },
            width,
            height as u32,
        )
    }

    fn px(&self, p: [f32; 2]) -> (i32, i32) {
        (
            MARGIN + ((p[0] - self.x0) * self.scale).round() as i32,
            MARGIN + ((self.y1 - p[1]) * self.scale).round() as i32,
        )
    }
}

fn rgba(c: Color) -> RGBAColor {
    RGBAColor(c.0, c.1, c.2, f64::from(c.3) / 255.0)
}

fn draw_on<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, scene: &Scene, f: Frame) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing failed: {e}");
    area.fill(&WHITE).map_err(err)?;
    for shape in &scene.shapes {
        match shape {
            Shape::Rect {
                min,
                max,
                fill,
                stroke,
            } => {
                let a = f.px([min[0], max[1]]);
                let b = f.px([max[0], min[1]]);
                if let Some(c) = fill {
                    area.draw(&Rectangle::new([a, b], rgba(*c).filled()))
                        .map_err(err)?;
                }
                if let Some(c) = stroke {
                    area.draw(&Rectangle::new([a, b], rgba(*c).stroke_width(2)))
                        .map_err(err)?;
                }
            }
            Shape::Circle {
                center,
                radius,
                fill,
                stroke,
            } => {
                let c = f.px(*center);
                let r = (radius * f.scale).round().max(1.0) as i32;
                if let Some(col) = fill {
                    area.draw(&Circle::new(c, r, rgba(*col).filled()))
                        .map_err(err)?;
                }
                if let Some(col) = stroke {
                    area.draw(&Circle::new(c, r, rgba(*col).stroke_width(2)))
                        .map_err(err)?;
                }
            }
            Shape::Line {
                points,
                color,
                width,
            } => {
                let pts: Vec<(i32, i32)> = points.iter().map(|p| f.px(*p)).collect();
                area.draw(&PathElement::new(pts, rgba(*color).stroke_width(*width)))
                    .map_err(err)?;
            }
            Shape::Text {
                pos,
                text,
                color,
                size,
            } => {
                let px = (size * f.scale).round().max(6.0) as i32;
                let style = (FONT_NAME, px).into_font().color(&rgba(*color));
                area.draw(&Text::new(text.clone(), f.px(*pos), style))
                    .map_err(err)?;
            }
        }
    }
    let style = (FONT_NAME, f.line_h - 4).into_font().color(&BLACK);
    for (i, line) in scene.caption.lines().enumerate() {
        let y = 2 * MARGIN + f.scene_h + i as i32 * f.line_h;
        area.draw(&Text::new(line.to_string(), (MARGIN, y), style.clone()))
            .map_err(err)?;
    }
    Ok(())
}

/// The widest image `eatc render` draws (a 900-pixel default; 8192 pixels
/// is already a 200+ MB bitmap for a tall scene).
pub const MAX_WIDTH: u32 = 8192;

/// Write `scene` to `path` as PNG or SVG (by extension), `width` pixels wide.
pub fn save(scene: &Scene, path: &Path, width: u32) -> Result<()> {
    if width < 100 {
        bail!("image width {width} is too small (minimum 100 pixels)");
    }
    if width > MAX_WIDTH {
        bail!("image width {width} is too large (maximum {MAX_WIDTH} pixels)");
    }
    ensure_font();
    let (f, w, h) = Frame::new(scene, width);
    let ctx = || format!("writing {}", path.display());
    match Format::of(path)? {
        Format::Png => {
            let area = BitMapBackend::new(path, (w, h)).into_drawing_area();
            draw_on(&area, scene, f).with_context(ctx)?;
            area.present()
                .map_err(|e| anyhow!("{e}"))
                .with_context(ctx)?;
        }
        Format::Svg => {
            let area = SVGBackend::new(path, (w, h)).into_drawing_area();
            draw_on(&area, scene, f).with_context(ctx)?;
            area.present()
                .map_err(|e| anyhow!("{e}"))
                .with_context(ctx)?;
        }
        Format::Gif => return save_gif(std::slice::from_ref(scene), path, width, 200),
    }
    if !path.exists() {
        bail!("{}: nothing was written", path.display());
    }
    Ok(())
}

/// Write `scenes` to `path` as an animated GIF, one frame per scene shown for
/// `delay_ms` milliseconds, `width` pixels wide (the height fits the tallest
/// frame, e.g. the one with the longest caption).
pub fn save_gif(scenes: &[Scene], path: &Path, width: u32, delay_ms: u32) -> Result<()> {
    if width < 100 {
        bail!("image width {width} is too small (minimum 100 pixels)");
    }
    if scenes.is_empty() {
        bail!("{}: no frames to animate", path.display());
    }
    ensure_font();
    let frames: Vec<(Frame, u32, u32)> = scenes.iter().map(|s| Frame::new(s, width)).collect();
    let h = frames.iter().map(|f| f.2).max().unwrap_or(1);
    let ctx = || format!("writing {}", path.display());
    let backend = BitMapBackend::gif(path, (width, h), delay_ms)
        .map_err(|e| anyhow!("{e:?}"))
        .with_context(ctx)?;
    let area = backend.into_drawing_area();
    for (scene, (f, _, _)) in scenes.iter().zip(frames) {
        draw_on(&area, scene, f).with_context(ctx)?;
        area.present()
            .map_err(|e| anyhow!("{e:?}"))
            .with_context(ctx)?;
    }
    drop(area);
    if !path.exists() {
        bail!("{}: nothing was written", path.display());
    }
    Ok(())
}
