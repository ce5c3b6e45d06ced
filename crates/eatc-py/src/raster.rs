//! Rasterise an [`eatc_core::Scene`] into an RGB image (height × width × 3,
//! y up in the world, row 0 at the top): filled and outlined rectangles and
//! circles, polylines, alpha blending. Text shapes and the caption are not
//! drawn (the `eatc render` command draws them with a font).

use eatc_core::{Color, Scene, Shape};

/// Background colour of a frame.
const BACKGROUND: [u8; 3] = [255, 255, 255];

/// An RGB image being drawn.
struct Canvas<'a> {
    w: i32,
    h: i32,
    px: &'a mut [u8],
}

impl Canvas<'_> {
    fn blend(&mut self, x: i32, y: i32, c: Color) {
        if x < 0 || y < 0 || x >= self.w || y >= self.h {
            return;
        }
        let i = 3 * (y as usize * self.w as usize + x as usize);
        let a = c.3 as u32;
        for (k, v) in [c.0, c.1, c.2].into_iter().enumerate() {
            let old = self.px[i + k] as u32;
            self.px[i + k] = ((v as u32 * a + old * (255 - a) + 127) / 255) as u8;
        }
    }

    fn disc(&mut self, cx: f32, cy: f32, r: f32, c: Color) {
        let (x0, x1) = ((cx - r).floor() as i32, (cx + r).ceil() as i32);
        let (y0, y1) = ((cy - r).floor() as i32, (cy + r).ceil() as i32);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                if dx * dx + dy * dy <= r * r {
                    self.blend(x, y, c);
                }
            }
        }
    }

    fn ring(&mut self, cx: f32, cy: f32, r: f32, c: Color) {
        let (x0, x1) = ((cx - r - 1.0).floor() as i32, (cx + r + 1.0).ceil() as i32);
        let (y0, y1) = ((cy - r - 1.0).floor() as i32, (cy + r + 1.0).ceil() as i32);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                let d = (dx * dx + dy * dy).sqrt();
                if (d - r).abs() <= 0.5 {
                    self.blend(x, y, c);
                }
            }
        }
    }

    fn segment(&mut self, a: (f32, f32), b: (f32, f32), width: f32, c: Color) {
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        let n = len.ceil().max(1.0) as usize;
        let r = (width / 2.0).max(0.5);
        for k in 0..=n {
            let t = k as f32 / n as f32;
            let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            if r <= 0.75 {
                self.put_opaque(x as i32, y as i32, c);
            } else {
                self.disc_opaque(x, y, r, c);
            }
        }
    }

    // lines paint opaquely so overlapping stamps of one line do not darken it
    fn put_opaque(&mut self, x: i32, y: i32, c: Color) {
        self.blend(x, y, Color(c.0, c.1, c.2, 255));
    }

    fn disc_opaque(&mut self, cx: f32, cy: f32, r: f32, c: Color) {
        self.disc(cx, cy, r, Color(c.0, c.1, c.2, 255));
    }
}

/// Image size of `scene` drawn `width` pixels wide: `(width, height)`.
pub fn frame_size(scene: &Scene, width: u32) -> (u32, u32) {
    let [x0, y0, x1, y1] = scene.bounds;
    let w = (x1 - x0).max(1e-6);
    let h = (y1 - y0).max(1e-6);
    let height = ((h / w) * width as f32).round().max(1.0) as u32;
    (width, height)
}

/// Draw `scene` `width` pixels wide into a fresh RGB buffer; returns
/// `(pixels, width, height)`.
pub fn rasterise(scene: &Scene, width: u32) -> (Vec<u8>, u32, u32) {
    let (w, h) = frame_size(scene, width);
    let mut px = vec![0u8; (w * h * 3) as usize];
    for p in px.chunks_exact_mut(3) {
        p.copy_from_slice(&BACKGROUND);
    }
    let [x0, _y0, x1, y1] = scene.bounds;
    let scale = w as f32 / (x1 - x0).max(1e-6);
    let to_px = |p: [f32; 2]| ((p[0] - x0) * scale, (y1 - p[1]) * scale);
    let mut c = Canvas {
        w: w as i32,
        h: h as i32,
        px: &mut px,
    };
    for shape in &scene.shapes {
        match shape {
            Shape::Rect {
                min,
                max,
                fill,
                stroke,
            } => {
                let (ax, ay) = to_px([min[0], max[1]]);
                let (bx, by) = to_px([max[0], min[1]]);
                let (ix0, iy0) = (ax.round() as i32, ay.round() as i32);
                let (ix1, iy1) = (bx.round() as i32, by.round() as i32);
                if let Some(f) = fill {
                    for y in iy0..iy1.max(iy0 + 1) {
                        for x in ix0..ix1.max(ix0 + 1) {
                            c.blend(x, y, *f);
                        }
                    }
                }
                if let Some(s) = stroke {
                    let (ex, ey) = ((ix1 - 1).max(ix0), (iy1 - 1).max(iy0));
                    for x in ix0..=ex {
                        c.put_opaque(x, iy0, *s);
                        c.put_opaque(x, ey, *s);
                    }
                    for y in iy0..=ey {
                        c.put_opaque(ix0, y, *s);
                        c.put_opaque(ex, y, *s);
                    }
                }
            }
            Shape::Circle {
                center,
                radius,
                fill,
                stroke,
            } => {
                let (cx, cy) = to_px(*center);
                let r = (radius * scale).max(0.5);
                if let Some(f) = fill {
                    c.disc(cx, cy, r, *f);
                }
                if let Some(s) = stroke {
                    c.ring(cx, cy, r, *s);
                }
            }
            Shape::Line {
                points,
                color,
                width,
            } => {
                for pair in points.windows(2) {
                    c.segment(to_px(pair[0]), to_px(pair[1]), *width as f32, *color);
                }
            }
            Shape::Text { .. } => {}
        }
    }
    (px, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rect_and_circle_land_where_the_world_says() {
        let scene = Scene {
            bounds: [0.0, 0.0, 10.0, 5.0],
            shapes: vec![
                Shape::Rect {
                    min: [0.0, 0.0],
                    max: [5.0, 5.0],
                    fill: Some(Color::rgb(255, 0, 0)),
                    stroke: None,
                },
                Shape::Circle {
                    center: [7.5, 2.5],
                    radius: 1.0,
                    fill: Some(Color::rgb(0, 0, 255)),
                    stroke: None,
                },
            ],
            caption: String::new(),
        };
        let (px, w, h) = rasterise(&scene, 100);
        assert_eq!((w, h), (100, 50));
        let at = |x: usize, y: usize| &px[3 * (y * 100 + x)..3 * (y * 100 + x) + 3];
        assert_eq!(at(10, 10), [255, 0, 0]);
        assert_eq!(at(75, 25), [0, 0, 255]);
        assert_eq!(at(95, 5), BACKGROUND);
        // y up: a rectangle in the lower half of the world is in the lower rows
        let scene2 = Scene {
            bounds: [0.0, 0.0, 4.0, 4.0],
            shapes: vec![Shape::Rect {
                min: [0.0, 0.0],
                max: [4.0, 1.0],
                fill: Some(Color::rgb(0, 0, 0)),
                stroke: None,
            }],
            caption: String::new(),
        };
        let (px2, _, _) = rasterise(&scene2, 40);
        assert_eq!(&px2[3 * (35 * 40 + 20)..3 * (35 * 40 + 20) + 3], [0, 0, 0]);
        assert_eq!(&px2[3 * (5 * 40 + 20)..3 * (5 * 40 + 20) + 3], BACKGROUND);
    }
}
