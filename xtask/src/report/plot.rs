//! Figures with plotters (PNG and SVG): curves with a ± std band, and
//! tables as grouped bars; bitmap text uses the embedded DejaVu font.

use super::stats::{CurvePoint, Stat};
use super::table::Table;
use crate::spec::{all_methods, method_label};
use anyhow::{anyhow, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};
use std::path::Path;
use std::sync::OnceLock;

/// The font for bitmap text (DejaVu Sans Mono, licence beside it), the one
/// the `eatc` binary embeds. `xtask` runs inside the workspace, so it reads the
/// file at run time instead of embedding a file outside its own crate.
const FONT_PATH: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../crates/eatc/assets/fonts/DejaVuSansMono.ttf"
);

/// Register the font once; an unreadable or unparsable font file is an error
/// naming it.
pub(super) fn ensure_font() -> Result<()> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let bytes = std::fs::read(FONT_PATH).map_err(|e| format!("reading {FONT_PATH}: {e}"))?;
        // plotters keeps the font for the life of the process
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("the font {FONT_PATH} does not parse"))
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// A fixed colour per method, the same in every figure.
pub(super) fn method_color(m: &str) -> RGBColor {
    const PALETTE: [RGBColor; 12] = [
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(0, 0, 0),
        RGBColor(255, 187, 120),
    ];
    let i = all_methods()
        .iter()
        .position(|x| *x == m)
        .unwrap_or(PALETTE.len() - 1);
    PALETTE[i % PALETTE.len()]
}

pub(super) fn column_color(j: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    C[j % C.len()]
}

pub(super) fn plot_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing: {e}")
}

pub(super) fn trim_zeros(s: String) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

pub(super) fn fmt_axis_steps(x: f64) -> String {
    if x.abs() >= 1e6 {
        format!("{}M", trim_zeros(format!("{:.2}", x / 1e6)))
    } else if x.abs() >= 1e3 {
        format!("{}k", trim_zeros(format!("{:.1}", x / 1e3)))
    } else {
        format!("{x:.0}")
    }
}

pub(super) fn draw_curves_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    scale: f64,
    series: &[(String, Vec<CurvePoint>)],
) -> Result<()> {
    root.fill(&WHITE).map_err(plot_err)?;
    let pts = series.iter().flat_map(|s| s.1.iter());
    let (mut x0, mut x1, mut lo, mut hi) = (f64::MAX, f64::MIN, 0.0f64, f64::MIN);
    for p in pts {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        lo = lo.min(p.mean - p.std);
        hi = hi.max(p.mean + p.std);
    }
    if x0 > x1 {
        (x0, x1, hi) = (0.0, 1.0, scale);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let y1 = if lo >= 0.0 && hi <= scale * 1.000_001 {
        scale
    } else {
        hi + 0.05 * (hi - lo).max(1e-9)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, lo..y1)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&|x| fmt_axis_steps(*x))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(plot_err)?;
    for (m, pts) in series {
        let c = method_color(m);
        let mut band: Vec<(f64, f64)> = pts.iter().map(|p| (p.x, p.mean + p.std)).collect();
        band.extend(pts.iter().rev().map(|p| (p.x, p.mean - p.std)));
        chart
            .draw_series(std::iter::once(Polygon::new(band, c.mix(0.18).filled())))
            .map_err(plot_err)?;
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.x, p.mean)),
                c.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label(method_label(m))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

pub(super) fn draw_bars_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    t: &Table,
) -> Result<()> {
    root.fill(&WHITE).map_err(plot_err)?;
    let n = t.rows.len().max(1);
    let k = t.headers.len().max(1);
    let mut hi = 0.0f64;
    for (_, cells) in &t.rows {
        for st in cells.iter().flatten() {
            hi = hi.max(st.mean + st.std);
        }
    }
    let hi = if hi <= 0.0 { 1.0 } else { hi * 1.1 };
    let names: Vec<String> = t.rows.iter().map(|r| method_label(&r.0)).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption(&t.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(-0.5f64..n as f64 - 0.5, 0.0..hi)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(if t.unit.is_empty() {
            "mean ± std over seeds".to_string()
        } else {
            format!("{} (mean ± std over seeds)", t.unit)
        })
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(plot_err)?;
    let w = 0.8 / k as f64;
    for (j, h) in t.headers.iter().enumerate() {
        let c = column_color(j);
        let bars: Vec<(f64, Stat)> = t
            .rows
            .iter()
            .enumerate()
            .filter_map(|(i, (_, cells))| cells[j].map(|st| (i as f64 - 0.4 + w * j as f64, st)))
            .collect();
        chart
            .draw_series(bars.iter().map(|(x, st)| {
                Rectangle::new([(*x + 0.05 * w, 0.0), (*x + 0.95 * w, st.mean)], c.filled())
            }))
            .map_err(plot_err)?
            .label(h.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
        // error bars: ± std, with caps
        for (x, st) in &bars {
            let xc = *x + 0.5 * w;
            let (lo, up) = ((st.mean - st.std).max(0.0), st.mean + st.std);
            let cap = 0.15 * w;
            for seg in [
                vec![(xc, lo), (xc, up)],
                vec![(xc - cap, lo), (xc + cap, lo)],
                vec![(xc - cap, up), (xc + cap, up)],
            ] {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        seg,
                        BLACK.stroke_width(1),
                    )))
                    .map_err(plot_err)?;
            }
        }
    }
    // method names under the groups, drawn on the whole area in pixels
    let style = ("sans-serif", 14)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for (i, name) in names.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64, 0.0));
        root.draw(&Text::new(name.clone(), (px, py + 8), style.clone()))
            .map_err(plot_err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

pub(super) const W: u32 = 900;
pub(super) const H: u32 = 560;

/// Draw aggregated curves to `<stem>.png` and `<stem>.svg` in `out`.
pub fn draw_curves(
    out: &Path,
    stem: &str,
    title: &str,
    x_label: &str,
    y_label: &str,
    scale: f64,
    series: &[(String, Vec<CurvePoint>)],
) -> Result<()> {
    ensure_font()?;
    let png = out.join(format!("{stem}.png"));
    draw_curves_on(
        BitMapBackend::new(&png, (W, H)).into_drawing_area(),
        title,
        x_label,
        y_label,
        scale,
        series,
    )
    .with_context(|| format!("writing {}", png.display()))?;
    let svg = out.join(format!("{stem}.svg"));
    draw_curves_on(
        SVGBackend::new(&svg, (W, H)).into_drawing_area(),
        title,
        x_label,
        y_label,
        scale,
        series,
    )
    .with_context(|| format!("writing {}", svg.display()))
}

/// Draw a table as grouped bars (one group per method) to PNG and SVG.
pub fn draw_bars(out: &Path, stem: &str, t: &Table) -> Result<()> {
    ensure_font()?;
    let png = out.join(format!("{stem}.png"));
    draw_bars_on(BitMapBackend::new(&png, (W, H)).into_drawing_area(), t)
        .with_context(|| format!("writing {}", png.display()))?;
    let svg = out.join(format!("{stem}.svg"));
    draw_bars_on(SVGBackend::new(&svg, (W, H)).into_drawing_area(), t)
        .with_context(|| format!("writing {}", svg.display()))
}
