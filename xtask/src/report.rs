//! `cargo xtask report runs/<sweep>`: mean ± std over seeds, as Markdown
//! tables in the paper's layouts and plotters figures (PNG and SVG).
//!
//! The layout comes from the `[report]` section of the sweep file (copied to
//! `runs/<sweep>/sweep.toml` by the sweep). Only finished runs (those with
//! `summary.json`) count unless `--include-unfinished` is given. Std is the
//! sample standard deviation over seeds (n − 1; 0 for a single seed).

use crate::spec::{
    benchmark_label, method_label, CurveSpec, Source, StepPoints, Sweep, TableKind, TableSpec,
    CORE_METHODS, LATER_METHODS,
};
use anyhow::{anyhow, bail, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// The embedded font for bitmap text (DejaVu Sans Mono, licence beside it).
const FONT: &[u8] = include_bytes!("../../crates/eatc/assets/fonts/DejaVuSansMono.ttf");

fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // the font is a constant of the binary: failing to parse it is a build defect
        if register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            panic!("embedded font crates/eatc/assets/fonts/DejaVuSansMono.ttf does not parse");
        }
    });
}

/// One run's data.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Method.
    pub method: String,
    /// Benchmark.
    pub benchmark: String,
    /// Seed.
    pub seed: u64,
    /// The metrics.jsonl rows, in file order.
    pub metrics: Vec<Map<String, Value>>,
    /// summary.json, when the run finished.
    pub summary: Option<Value>,
    /// `trainer.total_env_steps` of its config.toml, when readable.
    pub budget: Option<f64>,
}

/// A metric value of a row: the flat key (`charts/success_heldout_env`) or,
/// failing that, the key split on `/` as a nested path.
fn row_get(row: &Map<String, Value>, key: &str) -> Option<f64> {
    if let Some(v) = row.get(key) {
        return v.as_f64();
    }
    let mut parts = key.split('/');
    let mut cur = row.get(parts.next()?)?;
    for p in parts {
        cur = cur.get(p)?;
    }
    cur.as_f64()
}

/// A dotted path into a JSON value.
fn path_get(v: &Value, path: &str) -> Option<f64> {
    let mut cur = v;
    for p in path.split('.') {
        cur = cur.get(p)?;
    }
    cur.as_f64()
}

impl RunData {
    /// Load a run folder (metrics.jsonl required, summary.json optional).
    pub fn load(dir: &Path, method: &str, benchmark: &str, seed: u64) -> Result<RunData> {
        let mpath = dir.join("metrics.jsonl");
        let text =
            fs::read_to_string(&mpath).with_context(|| format!("reading {}", mpath.display()))?;
        let mut metrics = Vec::new();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let v: Value = serde_json::from_str(line)
                .with_context(|| format!("{} line {}: not JSON", mpath.display(), i + 1))?;
            match v {
                Value::Object(m) => metrics.push(m),
                _ => bail!("{} line {}: not a JSON object", mpath.display(), i + 1),
            }
        }
        let spath = dir.join("summary.json");
        let summary = match fs::read_to_string(&spath) {
            Ok(t) => Some(
                serde_json::from_str(&t)
                    .with_context(|| format!("{}: not JSON", spath.display()))?,
            ),
            Err(_) => None,
        };
        let budget = fs::read_to_string(dir.join("config.toml"))
            .ok()
            .and_then(|t| toml::from_str::<toml::Table>(&t).ok())
            .and_then(|t| {
                let n = t.get("trainer")?.get("total_env_steps")?;
                n.as_integer().map(|x| x as f64).or_else(|| n.as_float())
            });
        Ok(RunData {
            method: method.into(),
            benchmark: benchmark.into(),
            seed,
            metrics,
            summary,
            budget,
        })
    }

    /// (env_steps, value) of every row that has `key`.
    pub fn series(&self, key: &str) -> Vec<(f64, f64)> {
        self.metrics
            .iter()
            .filter_map(|r| Some((row_get(r, "env_steps")?, row_get(r, key)?)))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect()
    }

    /// The env steps the run reached (summary, else the last row).
    pub fn final_steps(&self) -> Option<f64> {
        self.summary
            .as_ref()
            .and_then(|s| path_get(s, "env_steps"))
            .or_else(|| {
                self.metrics
                    .iter()
                    .rev()
                    .find_map(|r| row_get(r, "env_steps"))
            })
    }

    /// The final value of a source: a summary path, or the metric's last value.
    pub fn final_value(&self, src: &Source) -> Option<f64> {
        match src {
            Source::Summary(p) => self.summary.as_ref().and_then(|s| path_get(s, p)),
            Source::Metric(k) => self.series(k).last().map(|p| p.1),
        }
    }

    /// The metric at `step`: linearly interpolated between the evaluation
    /// points around it; past the last evaluation, that evaluation's value if
    /// it is within 5% of `step` (runs end a little short or long of a
    /// budget); otherwise None.
    pub fn value_at(&self, key: &str, step: f64) -> Option<f64> {
        let s = self.series(key);
        let last = *s.last()?;
        if step > last.0 {
            return (last.0 >= 0.95 * step).then_some(last.1);
        }
        interp(&s, step)
    }
}

/// Mean, sample std (n − 1) and count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one value).
    pub std: f64,
    /// Number of values.
    pub n: usize,
}

/// Mean ± sample std of `xs` (None when empty).
pub fn mean_std(xs: &[f64]) -> Option<Stat> {
    if xs.is_empty() {
        return None;
    }
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let std = if n > 1 {
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    Some(Stat { mean, std, n })
}

/// One point of an aggregated curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Env steps.
    pub x: f64,
    /// Mean over seeds.
    pub mean: f64,
    /// Std over seeds.
    pub std: f64,
    /// Seeds.
    pub n: usize,
}

fn interp(s: &[(f64, f64)], x: f64) -> Option<f64> {
    let first = s.first()?;
    let last = s.last()?;
    if x < first.0 - 1e-9 || x > last.0 + 1e-9 {
        return None;
    }
    for w in s.windows(2) {
        let (a, b) = (w[0], w[1]);
        if x <= b.0 {
            if b.0 - a.0 <= 0.0 {
                return Some(b.1);
            }
            let t = ((x - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
            return Some(a.1 + t * (b.1 - a.1));
        }
    }
    Some(last.1)
}

/// Mean ± std over runs of `key` against env steps. When every run has the
/// same evaluation steps they are used as they are; otherwise each run is
/// linearly interpolated on 100 evenly spaced points over the range every
/// run covers.
pub fn aggregate_curve(runs: &[&RunData], key: &str, scale: f64) -> Vec<CurvePoint> {
    let series: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .map(|r| r.series(key))
        .filter(|s| !s.is_empty())
        .collect();
    if series.is_empty() {
        return Vec::new();
    }
    let xs0: Vec<f64> = series[0].iter().map(|p| p.0).collect();
    let aligned = series
        .iter()
        .all(|s| s.len() == xs0.len() && s.iter().zip(&xs0).all(|(p, x)| p.0 == *x));
    let grid: Vec<f64> = if aligned {
        xs0
    } else {
        let lo = series.iter().map(|s| s[0].0).fold(f64::MIN, f64::max);
        let hi = series
            .iter()
            .map(|s| s[s.len() - 1].0)
            .fold(f64::MAX, f64::min);
        if hi < lo {
            return Vec::new();
        }
        (0..100).map(|i| lo + (hi - lo) * i as f64 / 99.0).collect()
    };
    grid.iter()
        .filter_map(|&x| {
            let ys: Vec<f64> = series
                .iter()
                .filter_map(|s| interp(s, x))
                .map(|y| y * scale)
                .collect();
            mean_std(&ys).map(|st| CurvePoint {
                x,
                mean: st.mean,
                std: st.std,
                n: st.n,
            })
        })
        .collect()
}

/// Env steps as the paper writes them: `2.0 million`, `250k`, `400`.
pub fn fmt_steps(s: f64) -> String {
    if s >= 1e6 {
        format!("{:.1} million", s / 1e6)
    } else if s >= 1e3 {
        let k = s / 1e3;
        if (k - k.round()).abs() < 1e-9 {
            format!("{}k", k.round())
        } else {
            format!("{k:.1}k")
        }
    } else {
        format!("{}", s.round())
    }
}

/// A table cell: `m ± s unit`, `(n=k)` appended when seeds are missing.
pub fn fmt_cell(st: Option<Stat>, decimals: usize, unit: &str, expected_n: usize) -> String {
    match st {
        None => "—".into(),
        Some(st) => {
            let u = if unit.is_empty() {
                String::new()
            } else {
                format!(" {unit}")
            };
            let mut c = format!("{:.d$}{u} ± {:.d$}{u}", st.mean, st.std, d = decimals);
            if st.n < expected_n {
                let _ = write!(c, " (n={})", st.n);
            }
            c
        }
    }
}

/// The loaded sweep: its spec and its runs.
pub struct SweepData {
    /// The spec (from `sweep.toml`, or discovered from the folders).
    pub sweep: Sweep,
    /// The runs used.
    pub runs: Vec<RunData>,
    /// Runs of the spec missing or unfinished (labels).
    pub missing: Vec<String>,
}

fn discover_spec(dir: &Path) -> Result<Sweep> {
    let mut methods = Vec::new();
    let mut benches = Vec::new();
    let mut seeds = Vec::new();
    for m in sorted_dirs(dir)? {
        let mname = file_name(&m);
        if ["logs", "report", "slurm"].contains(&mname.as_str()) {
            continue;
        }
        for b in sorted_dirs(&m)? {
            for s in sorted_dirs(&b)? {
                if let Some(n) = file_name(&s)
                    .strip_prefix("seed-")
                    .and_then(|n| n.parse::<u64>().ok())
                {
                    if !methods.contains(&mname) {
                        methods.push(mname.clone());
                    }
                    if !benches.contains(&file_name(&b)) {
                        benches.push(file_name(&b));
                    }
                    if !seeds.contains(&n) {
                        seeds.push(n);
                    }
                }
            }
        }
    }
    if methods.is_empty() {
        bail!(
            "{}: no sweep.toml and no run folders <method>/<benchmark>/seed-<s>/",
            dir.display()
        );
    }
    seeds.sort_unstable();
    let q = |v: &[String]| {
        v.iter()
            .map(|s| format!("{s:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let text = format!(
        "description = \"discovered from the run folders (no sweep.toml)\"\npreset = \"small\"\n\
         methods = [{}]\nbenchmarks = [{}]\nseeds = {:?}\n",
        q(&methods),
        q(&benches),
        seeds
    );
    Sweep::parse(&text, &file_name(dir), dir)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default()
}

fn sorted_dirs(p: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = fs::read_dir(p)
        .with_context(|| format!("reading {}", p.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    v.sort();
    Ok(v)
}

/// Load the sweep folder `dir`.
pub fn load(dir: &Path, include_unfinished: bool) -> Result<SweepData> {
    let spec_path = dir.join("sweep.toml");
    let sweep = if spec_path.is_file() {
        let text = fs::read_to_string(&spec_path)?;
        Sweep::parse(&text, &file_name(dir), dir)
            .with_context(|| format!("invalid {}", spec_path.display()))?
    } else {
        discover_spec(dir)?
    };
    let mut runs = Vec::new();
    let mut missing = Vec::new();
    for r in sweep.runs() {
        let rd = r.dir(dir);
        let finished = rd.join("summary.json").is_file();
        if (finished || include_unfinished) && rd.join("metrics.jsonl").is_file() {
            runs.push(RunData::load(&rd, &r.method, &r.benchmark, r.seed)?);
        }
        if !finished {
            missing.push(r.label());
        }
    }
    Ok(SweepData {
        sweep,
        runs,
        missing,
    })
}

/// Default layout when the sweep file has no `[report]`: success on new
/// environments vs steps, and the final test success table.
fn default_report(sweep: &Sweep) -> (Vec<CurveSpec>, Vec<TableSpec>) {
    if !sweep.report.curves.is_empty() || !sweep.report.tables.is_empty() {
        return (sweep.report.curves.clone(), sweep.report.tables.clone());
    }
    (
        vec![CurveSpec {
            id: "success".into(),
            title: "Success rate on test tasks in new environments".into(),
            metric: "charts/success_heldout_env".into(),
            y_label: "success rate".into(),
            scale: 1.0,
            benchmarks: Vec::new(),
            methods: Vec::new(),
        }],
        vec![TableSpec {
            id: "final".into(),
            title: "Final success rate".into(),
            corner: "Methods".into(),
            kind: TableKind::Final {
                columns: vec![
                    crate::spec::Column {
                        header: "New environments".into(),
                        source: Source::Summary("eval.heldout_env.success_rate".into()),
                    },
                    crate::spec::Column {
                        header: "Training environments".into(),
                        source: Source::Summary("eval.heldout_task.success_rate".into()),
                    },
                ],
            },
            scale: 1.0,
            decimals: 3,
            unit: String::new(),
            benchmarks: Vec::new(),
            methods: Vec::new(),
            bars: false,
        }],
    )
}

fn or_all(list: &[String], all: &[String]) -> Vec<String> {
    if list.is_empty() {
        all.to_vec()
    } else {
        list.to_vec()
    }
}

/// A computed table: row labels × column headers of cells.
#[derive(Debug, Clone)]
pub struct Table {
    /// Output stem.
    pub stem: String,
    /// Caption.
    pub title: String,
    /// First header.
    pub corner: String,
    /// Column headers.
    pub headers: Vec<String>,
    /// (method, stats per column).
    pub rows: Vec<(String, Vec<Option<Stat>>)>,
    /// Format.
    pub decimals: usize,
    /// Unit.
    pub unit: String,
    /// Seeds expected per cell.
    pub expected_n: usize,
}

impl Table {
    /// The Markdown table.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "| {} | {} |", self.corner, self.headers.join(" | "));
        let _ = writeln!(
            s,
            "|---|{}",
            self.headers.iter().map(|_| "---|").collect::<String>()
        );
        for (m, cells) in &self.rows {
            let c: Vec<String> = cells
                .iter()
                .map(|c| fmt_cell(*c, self.decimals, &self.unit, self.expected_n))
                .collect();
            let _ = writeln!(s, "| {} | {} |", method_label(m), c.join(" | "));
        }
        s
    }
}

/// Compute a table spec for one benchmark.
pub fn compute_table(t: &TableSpec, bench: &str, data: &SweepData, multi_bench: bool) -> Table {
    let methods = or_all(&t.methods, &data.sweep.methods);
    let runs_of = |m: &str| -> Vec<&RunData> {
        data.runs
            .iter()
            .filter(|r| r.method == m && r.benchmark == bench)
            .collect()
    };
    let (headers, rows) = match &t.kind {
        TableKind::Final { columns } => {
            let headers = columns.iter().map(|c| c.header.clone()).collect();
            let rows = methods
                .iter()
                .map(|m| {
                    let rs = runs_of(m);
                    let cells = columns
                        .iter()
                        .map(|c| {
                            let xs: Vec<f64> = rs
                                .iter()
                                .filter_map(|r| r.final_value(&c.source))
                                .map(|x| x * t.scale)
                                .collect();
                            mean_std(&xs)
                        })
                        .collect();
                    (m.clone(), cells)
                })
                .collect();
            (headers, rows)
        }
        TableKind::AtSteps { metric, at } => {
            let steps: Vec<f64> = match at {
                StepPoints::Steps(s) => s.iter().map(|x| *x as f64).collect(),
                StepPoints::Fractions(f) => {
                    // of the configured budget, or of the steps reached when
                    // runs overshoot it (episodes end past the budget)
                    let rs: Vec<&RunData> = methods.iter().flat_map(|m| runs_of(m)).collect();
                    let max = rs
                        .iter()
                        .filter_map(|r| r.budget)
                        .chain(rs.iter().filter_map(|r| r.final_steps()))
                        .fold(0.0, f64::max);
                    f.iter().map(|x| (x * max).round()).collect()
                }
            };
            let headers = steps.iter().map(|s| fmt_steps(*s)).collect();
            let rows = methods
                .iter()
                .map(|m| {
                    let rs = runs_of(m);
                    let cells = steps
                        .iter()
                        .map(|s| {
                            let xs: Vec<f64> = rs
                                .iter()
                                .filter_map(|r| r.value_at(metric, *s))
                                .map(|x| x * t.scale)
                                .collect();
                            mean_std(&xs)
                        })
                        .collect();
                    (m.clone(), cells)
                })
                .collect();
            (headers, rows)
        }
    };
    let (stem, title) = if multi_bench {
        (
            format!("{}-{bench}", t.id),
            format!("{} — {}", t.title, benchmark_label(bench)),
        )
    } else {
        (t.id.clone(), t.title.clone())
    };
    Table {
        stem,
        title,
        corner: t.corner.clone(),
        headers,
        rows,
        decimals: t.decimals,
        unit: t.unit.clone(),
        expected_n: data.sweep.seeds.len(),
    }
}

/// A fixed colour per method, the same in every figure.
fn method_color(m: &str) -> RGBColor {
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
    let i = CORE_METHODS
        .iter()
        .chain(LATER_METHODS)
        .position(|x| *x == m)
        .unwrap_or(PALETTE.len() - 1);
    PALETTE[i % PALETTE.len()]
}

fn column_color(j: usize) -> RGBColor {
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

fn plot_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing: {e}")
}

fn trim_zeros(s: String) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn fmt_axis_steps(x: f64) -> String {
    if x.abs() >= 1e6 {
        format!("{}M", trim_zeros(format!("{:.2}", x / 1e6)))
    } else if x.abs() >= 1e3 {
        format!("{}k", trim_zeros(format!("{:.1}", x / 1e3)))
    } else {
        format!("{x:.0}")
    }
}

fn draw_curves_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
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
        .x_desc("env steps")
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

fn draw_bars_on<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, t: &Table) -> Result<()> {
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

const W: u32 = 900;
const H: u32 = 560;

/// Draw aggregated curves to `<stem>.png` and `<stem>.svg` in `out`.
pub fn draw_curves(
    out: &Path,
    stem: &str,
    title: &str,
    y_label: &str,
    scale: f64,
    series: &[(String, Vec<CurvePoint>)],
) -> Result<()> {
    ensure_font();
    let png = out.join(format!("{stem}.png"));
    draw_curves_on(
        BitMapBackend::new(&png, (W, H)).into_drawing_area(),
        title,
        y_label,
        scale,
        series,
    )
    .with_context(|| format!("writing {}", png.display()))?;
    let svg = out.join(format!("{stem}.svg"));
    draw_curves_on(
        SVGBackend::new(&svg, (W, H)).into_drawing_area(),
        title,
        y_label,
        scale,
        series,
    )
    .with_context(|| format!("writing {}", svg.display()))
}

/// Draw a table as grouped bars (one group per method) to PNG and SVG.
pub fn draw_bars(out: &Path, stem: &str, t: &Table) -> Result<()> {
    ensure_font();
    let png = out.join(format!("{stem}.png"));
    draw_bars_on(BitMapBackend::new(&png, (W, H)).into_drawing_area(), t)
        .with_context(|| format!("writing {}", png.display()))?;
    let svg = out.join(format!("{stem}.svg"));
    draw_bars_on(SVGBackend::new(&svg, (W, H)).into_drawing_area(), t)
        .with_context(|| format!("writing {}", svg.display()))
}

/// What [`generate`] wrote.
#[derive(Debug, Clone, Default)]
pub struct ReportFiles {
    /// The report folder.
    pub dir: PathBuf,
    /// Computed tables.
    pub tables: Vec<Table>,
    /// Figure stems (each as .png and .svg).
    pub figures: Vec<String>,
}

/// Aggregate the sweep folder `dir` into `out` (default `dir/report/`):
/// `README.md` with every table and figure, one `<table>.md` per table,
/// `<figure>.png`/`.svg`, and `aggregate.json` with the numbers.
pub fn generate(dir: &Path, out: Option<&Path>, include_unfinished: bool) -> Result<ReportFiles> {
    let data = load(dir, include_unfinished)?;
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| dir.join("report"));
    fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let sw = &data.sweep;
    let (curves, tables) = default_report(sw);
    let mut md = String::new();
    let _ = writeln!(md, "# Sweep `{}`\n", sw.name);
    if !sw.description.is_empty() {
        let _ = writeln!(md, "{}\n", sw.description);
    }
    let total = sw.runs().len();
    let _ = writeln!(
        md,
        "Preset `{}`; methods {}; benchmarks {}; seeds {:?}. {} of {} runs finished. \
         Values are mean ± sample std over seeds{}.\n",
        sw.preset,
        sw.methods.join(", "),
        sw.benchmarks.join(", "),
        sw.seeds,
        total - data.missing.len(),
        total,
        if include_unfinished {
            " (unfinished runs included)"
        } else {
            ""
        }
    );
    if !data.missing.is_empty() {
        let _ = writeln!(md, "Missing or unfinished: {}.\n", data.missing.join(", "));
    }
    let mut files = ReportFiles {
        dir: out.clone(),
        ..Default::default()
    };
    let mut json = BTreeMap::new();
    for c in &curves {
        let benches = or_all(&c.benchmarks, &sw.benchmarks);
        let methods = or_all(&c.methods, &sw.methods);
        for b in &benches {
            let stem = if benches.len() > 1 {
                format!("{}-{b}", c.id)
            } else {
                c.id.clone()
            };
            let title = if benches.len() > 1 {
                format!("{} — {}", c.title, benchmark_label(b))
            } else {
                c.title.clone()
            };
            let series: Vec<(String, Vec<CurvePoint>)> = methods
                .iter()
                .map(|m| {
                    let rs: Vec<&RunData> = data
                        .runs
                        .iter()
                        .filter(|r| &r.method == m && &r.benchmark == b)
                        .collect();
                    (m.clone(), aggregate_curve(&rs, &c.metric, c.scale))
                })
                .filter(|(_, p)| !p.is_empty())
                .collect();
            draw_curves(&out, &stem, &title, &c.y_label, c.scale, &series)?;
            let _ = writeln!(md, "## {title}\n");
            let _ = writeln!(md, "![{title}]({stem}.png) ([SVG]({stem}.svg))\n");
            let _ = writeln!(
                md,
                "`{}` vs env steps; line = mean, band = ± std over seeds.\n",
                c.metric
            );
            // the final point of each curve, as a table
            let _ = writeln!(
                md,
                "| Methods | env steps | final {} |\n|---|---|---|",
                c.metric
            );
            for (m, pts) in &series {
                if let Some(p) = pts.last() {
                    let _ = writeln!(
                        md,
                        "| {} | {} | {} |",
                        method_label(m),
                        fmt_steps(p.x),
                        fmt_cell(
                            Some(Stat {
                                mean: p.mean,
                                std: p.std,
                                n: p.n
                            }),
                            3,
                            "",
                            sw.seeds.len()
                        )
                    );
                }
            }
            md.push('\n');
            json.insert(
                stem.clone(),
                serde_json::json!(series
                    .iter()
                    .map(|(m, pts)| (m.clone(), pts.iter().map(|p| serde_json::json!({"env_steps": p.x, "mean": p.mean, "std": p.std, "n": p.n})).collect::<Vec<_>>()))
                    .collect::<BTreeMap<_, _>>()),
            );
            files.figures.push(stem);
        }
    }
    for t in &tables {
        let benches = or_all(&t.benchmarks, &sw.benchmarks);
        for b in &benches {
            let table = compute_table(t, b, &data, benches.len() > 1);
            let tmd = table.markdown();
            fs::write(out.join(format!("{}.md", table.stem)), &tmd)?;
            let _ = writeln!(md, "## {}\n\n{}", table.title, tmd);
            if t.bars {
                let stem = format!("{}-bars", table.stem);
                draw_bars(&out, &stem, &table)?;
                let _ = writeln!(md, "![{}]({stem}.png) ([SVG]({stem}.svg))\n", table.title);
                files.figures.push(stem);
            }
            json.insert(
                table.stem.clone(),
                serde_json::json!({
                    "title": table.title,
                    "columns": table.headers,
                    "rows": table.rows.iter().map(|(m, cells)| (m.clone(), cells.iter().map(|c| c.map(|s| serde_json::json!({"mean": s.mean, "std": s.std, "n": s.n}))).collect::<Vec<_>>())).collect::<BTreeMap<_, _>>(),
                }),
            );
            files.tables.push(table);
        }
    }
    json.insert(
        "runs".into(),
        serde_json::json!(data
            .runs
            .iter()
            .map(|r| serde_json::json!({
                "method": r.method,
                "benchmark": r.benchmark,
                "seed": r.seed,
                "env_steps": r.final_steps(),
                "finished": r.summary.is_some(),
            }))
            .collect::<Vec<_>>()),
    );
    fs::write(out.join("README.md"), md)?;
    fs::write(
        out.join("aggregate.json"),
        serde_json::to_string_pretty(&json)? + "\n",
    )?;
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{temp_dir, TempDir};

    /// Write a run with the given (env_steps, success) points and final
    /// summary values.
    fn write_run(
        root: &Path,
        m: &str,
        b: &str,
        seed: u64,
        pts: &[(u64, f64)],
        env: f64,
        coll: f64,
    ) {
        let d = root.join(m).join(b).join(format!("seed-{seed}"));
        fs::create_dir_all(&d).unwrap();
        let mut t = String::new();
        for (x, y) in pts {
            t.push_str(&format!(
                "{{\"env_steps\": {x}, \"charts/success_heldout_env\": {y}, \"eg/infeasible_rate\": {}}}\n",
                y / 10.0
            ));
        }
        fs::write(d.join("metrics.jsonl"), t).unwrap();
        fs::write(
            d.join("summary.json"),
            format!("{{\"env_steps\": {}, \"eval\": {{\"heldout_env\": {{\"success_rate\": {env}, \"collision_rate\": {coll}}}, \"heldout_task\": {{\"success_rate\": 0.9}}}}}}", pts.last().unwrap().0),
        )
        .unwrap();
    }

    const SPEC: &str = r#"
description = "fixture"
preset = "small"
methods = ["eatc", "sac"]
benchmarks = ["arm"]
seeds = [0, 1, 2]

[[report.curve]]
id = "fig"
title = "Success"
metric = "charts/success_heldout_env"
y_label = "success rate"

[[report.table]]
id = "table1"
title = "Table 1"
columns = [
  { header = "Average Collision Rate", summary = "eval.heldout_env.collision_rate" },
  { header = "Success Rate", summary = "eval.heldout_env.success_rate" },
]
bars = true

[[report.table]]
id = "table9"
title = "Table 9"
metric = "eg/infeasible_rate"
at_fractions = [0.5, 1.0]
scale = 100
decimals = 2
unit = "%"
"#;

    fn fixture(tag: &str) -> TempDir {
        let root = temp_dir(tag);
        fs::write(root.join("sweep.toml"), SPEC).unwrap();
        // eatc: success 0.8, 0.9, 1.0 → mean 0.9, std 0.1
        write_run(
            &root,
            "eatc",
            "arm",
            0,
            &[(0, 0.0), (1000, 0.4), (2000, 0.8)],
            0.8,
            0.2,
        );
        write_run(
            &root,
            "eatc",
            "arm",
            1,
            &[(0, 0.0), (1000, 0.5), (2000, 0.9)],
            0.9,
            0.3,
        );
        write_run(
            &root,
            "eatc",
            "arm",
            2,
            &[(0, 0.0), (1000, 0.6), (2000, 1.0)],
            1.0,
            0.1,
        );
        // sac: two seeds finished, one unfinished (no summary)
        write_run(
            &root,
            "sac",
            "arm",
            0,
            &[(0, 0.0), (1000, 0.1), (2000, 0.2)],
            0.2,
            0.5,
        );
        write_run(
            &root,
            "sac",
            "arm",
            1,
            &[(0, 0.0), (1000, 0.3), (2000, 0.4)],
            0.4,
            0.7,
        );
        write_run(&root, "sac", "arm", 2, &[(0, 0.0), (1000, 0.9)], 0.9, 0.9);
        fs::remove_file(root.join("sac/arm/seed-2/summary.json")).unwrap();
        root
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn mean_and_sample_std() {
        let s = mean_std(&[0.8, 0.9, 1.0]).unwrap();
        assert!(close(s.mean, 0.9) && close(s.std, 0.1) && s.n == 3);
        let s = mean_std(&[2.0]).unwrap();
        assert!(close(s.std, 0.0));
        assert!(mean_std(&[]).is_none());
    }

    #[test]
    fn the_report_on_fixture_metrics_gives_the_expected_means_and_stds() {
        let root = fixture("report");
        let files = generate(&root, None, false).unwrap();
        let t1 = &files.tables[0];
        assert_eq!(t1.headers, vec!["Average Collision Rate", "Success Rate"]);
        let (m, cells) = &t1.rows[0];
        assert_eq!(m, "eatc");
        let coll = cells[0].unwrap();
        assert!(close(coll.mean, 0.2) && close(coll.std, 0.1), "{coll:?}");
        let succ = cells[1].unwrap();
        assert!(close(succ.mean, 0.9) && close(succ.std, 0.1), "{succ:?}");
        // sac: only the two finished seeds count
        let sac = t1.rows[1].1[1].unwrap();
        assert_eq!(sac.n, 2);
        assert!(
            close(sac.mean, 0.3) && close(sac.std, 0.02f64.sqrt()),
            "{sac:?}"
        );
        let md = t1.markdown();
        assert!(
            md.contains("| Methods | Average Collision Rate | Success Rate |"),
            "{md}"
        );
        assert!(
            md.contains("| EAT-C | 0.200 ± 0.100 | 0.900 ± 0.100 |"),
            "{md}"
        );
        assert!(
            md.contains("| SAC | 0.600 ± 0.141 (n=2) | 0.300 ± 0.141 (n=2) |"),
            "{md}"
        );
        // Table 9: at 50% and 100% of the longest run (1000 and 2000 steps), in %
        let t9 = &files.tables[1];
        assert_eq!(t9.headers, vec!["1k", "2k"]);
        let at1k = t9.rows[0].1[0].unwrap();
        assert!(close(at1k.mean, 5.0) && close(at1k.std, 1.0), "{at1k:?}");
        let md9 = t9.markdown();
        assert!(md9.contains("| Env. Steps | 1k | 2k |"), "{md9}");
        assert!(
            md9.contains("| EAT-C | 5.00 % ± 1.00 % | 9.00 % ± 1.00 % |"),
            "{md9}"
        );
        // files
        let out = root.join("report");
        for f in [
            "README.md",
            "aggregate.json",
            "table1.md",
            "table9.md",
            "fig.png",
            "fig.svg",
            "table1-bars.png",
            "table1-bars.svg",
        ] {
            assert!(out.join(f).is_file(), "{f} missing");
        }
        let png = fs::read(out.join("fig.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = fs::read_to_string(out.join("fig.svg")).unwrap();
        assert!(
            svg.contains("EAT-C") && svg.contains("<polygon"),
            "legend and std band"
        );
        let readme = fs::read_to_string(out.join("README.md")).unwrap();
        assert!(readme.contains("5 of 6 runs finished"), "{readme}");
        assert!(
            readme.contains("Missing or unfinished: sac/arm/seed-2."),
            "{readme}"
        );
        assert!(readme.contains("![Success](fig.png)"), "{readme}");
        let agg: Value =
            serde_json::from_str(&fs::read_to_string(out.join("aggregate.json")).unwrap()).unwrap();
        let p = &agg["fig"]["eatc"][1];
        assert_eq!(p["env_steps"], 1000.0);
        assert!(close(p["mean"].as_f64().unwrap(), 0.5));
        assert!(close(p["std"].as_f64().unwrap(), 0.1));
    }

    #[test]
    fn fractions_are_of_the_configured_budget() {
        let root = fixture("report-budget");
        for seed in 0..3 {
            let d = root.join(format!("eatc/arm/seed-{seed}"));
            fs::write(d.join("config.toml"), "[trainer]\ntotal_env_steps = 4000\n").unwrap();
        }
        let data = load(&root, false).unwrap();
        let t9 = compute_table(&data.sweep.report.tables[1], "arm", &data, false);
        // 50% and 100% of 4000 steps (the runs stopped at 2000)
        assert_eq!(t9.headers, vec!["2k", "4k"]);
        let at2k = t9.rows[0].1[0].unwrap();
        assert!(close(at2k.mean, 9.0) && close(at2k.std, 1.0), "{at2k:?}");
        assert!(
            t9.rows[0].1[1].is_none(),
            "the runs did not reach 4000 steps"
        );
    }

    #[test]
    fn unfinished_runs_are_included_on_request() {
        let root = fixture("report-unfinished");
        let data = load(&root, true).unwrap();
        assert_eq!(data.runs.len(), 6);
        let rs: Vec<&RunData> = data.runs.iter().filter(|r| r.method == "sac").collect();
        // misaligned steps: resampled on the common range [0, 1000]
        let c = aggregate_curve(&rs, "charts/success_heldout_env", 1.0);
        assert_eq!(c.len(), 100);
        let last = c.last().unwrap();
        assert!(close(last.x, 1000.0));
        let s = mean_std(&[0.1, 0.3, 0.9]).unwrap();
        assert!(
            close(last.mean, s.mean) && close(last.std, s.std),
            "{last:?}"
        );
    }

    #[test]
    fn aligned_curves_keep_their_steps_and_scale() {
        let root = fixture("report-curve");
        let data = load(&root, false).unwrap();
        let rs: Vec<&RunData> = data.runs.iter().filter(|r| r.method == "eatc").collect();
        let c = aggregate_curve(&rs, "charts/success_heldout_env", 100.0);
        let xs: Vec<f64> = c.iter().map(|p| p.x).collect();
        assert_eq!(xs, vec![0.0, 1000.0, 2000.0]);
        assert!(close(c[2].mean, 90.0) && close(c[2].std, 10.0));
    }

    #[test]
    fn value_at_interpolates_and_tolerates_a_short_end() {
        let r = RunData {
            method: "eatc".into(),
            benchmark: "arm".into(),
            seed: 0,
            metrics: vec![
                serde_json::json!({"env_steps": 980, "charts": {"x": 1.0}})
                    .as_object()
                    .unwrap()
                    .clone(),
                serde_json::json!({"env_steps": 1990, "charts": {"x": 2.0}})
                    .as_object()
                    .unwrap()
                    .clone(),
            ],
            summary: None,
            budget: None,
        };
        assert!(close(
            r.value_at("charts/x", 1000.0).unwrap(),
            1.0 + 20.0 / 1010.0
        ));
        assert_eq!(r.value_at("charts/x", 2000.0), Some(2.0));
        assert!(close(r.value_at("charts/x", 1485.0).unwrap(), 1.5));
        assert_eq!(
            r.value_at("charts/x", 900.0),
            None,
            "before the first evaluation"
        );
        assert_eq!(
            r.value_at("charts/x", 2200.0),
            None,
            "well past the last evaluation"
        );
        assert_eq!(r.final_value(&Source::Metric("charts/x".into())), Some(2.0));
        assert_eq!(r.final_steps(), Some(1990.0));
    }

    #[test]
    fn a_sweep_folder_without_spec_is_discovered() {
        let root = fixture("report-discover");
        fs::remove_file(root.join("sweep.toml")).unwrap();
        let files = generate(&root, None, false).unwrap();
        assert_eq!(files.figures, vec!["success".to_string()]);
        assert_eq!(files.tables[0].rows.len(), 2);
    }

    #[test]
    fn step_formatting() {
        assert_eq!(fmt_axis_steps(1200.0), "1.2k");
        assert_eq!(fmt_axis_steps(2_500_000.0), "2.5M");
        assert_eq!(fmt_axis_steps(3000.0), "3k");
        assert_eq!(fmt_steps(2_000_000.0), "2.0 million");
        assert_eq!(fmt_steps(7_500_000.0), "7.5 million");
        assert_eq!(fmt_steps(20_000.0), "20k");
        assert_eq!(fmt_steps(2_500.0), "2.5k");
        assert_eq!(fmt_steps(400.0), "400");
    }
}
