//! The `[report]` section of a sweep file: which curves and tables
//! `cargo xtask report` draws, validated against the sweep's methods and
//! benchmarks.

use anyhow::{bail, Result};
use serde::Deserialize;

/// Where a table column or bar takes its value from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A dotted path into `summary.json`, e.g. `eval.heldout_env.success_rate`.
    Summary(String),
    /// A key of `metrics.jsonl` (its last value, or the value at given steps).
    Metric(String),
}

/// One column of a table (`[[report.table]]` `columns`).
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Column header.
    pub header: String,
    /// Where the value comes from.
    pub source: Source,
}

/// What a table shows.
#[derive(Debug, Clone, PartialEq)]
pub enum TableKind {
    /// Final values: one column per metric (Tables 1, 2).
    Final {
        /// The columns.
        columns: Vec<Column>,
    },
    /// One metric at several env-step points (Tables 9–11).
    AtSteps {
        /// The metrics.jsonl key.
        metric: String,
        /// The env-step points.
        at: StepPoints,
    },
}

/// Env-step points of an `AtSteps` table.
#[derive(Debug, Clone, PartialEq)]
pub enum StepPoints {
    /// Absolute env steps.
    Steps(Vec<u64>),
    /// Fractions of the longest run's final env steps (for presets whose
    /// budget the sweep file does not fix).
    Fractions(Vec<f64>),
}

/// A table of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct TableSpec {
    /// File stem of the outputs and anchor, e.g. `table2`.
    pub id: String,
    /// Caption.
    pub title: String,
    /// Header of the first column (`Methods`, `Test Setting`, `Env. Steps`).
    pub corner: String,
    /// What the table shows.
    pub kind: TableKind,
    /// Multiply values by this (100 for percentages). Default 1.
    pub scale: f64,
    /// Decimals shown. Default 3.
    pub decimals: usize,
    /// Unit appended to each cell (e.g. `%`). Default none.
    pub unit: String,
    /// Benchmarks (default: all of the sweep, one table each).
    pub benchmarks: Vec<String>,
    /// Methods as rows (default: all of the sweep, in sweep order).
    pub methods: Vec<String>,
    /// Also draw a grouped bar chart of it (only for `Final` tables).
    pub bars: bool,
}

/// A success-vs-steps figure of the report (`[[report.curve]]`).
#[derive(Debug, Clone, PartialEq)]
pub struct CurveSpec {
    /// File stem of the outputs, e.g. `fig3a`.
    pub id: String,
    /// Caption.
    pub title: String,
    /// The metrics.jsonl key drawn against `x`.
    pub metric: String,
    /// The metrics.jsonl key of the x axis: `env_steps` (default) or e.g.
    /// `charts/tasks_seen` (learning against the number of tasks sampled).
    pub x: String,
    /// Y-axis label.
    pub y_label: String,
    /// Multiply values by this. Default 1.
    pub scale: f64,
    /// Benchmarks (default: all of the sweep, one figure each).
    pub benchmarks: Vec<String>,
    /// Methods as lines (default: all of the sweep).
    pub methods: Vec<String>,
}

/// The report layout of a sweep (`[report]`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ReportSpec {
    /// Curves (Fig. 3/4 style).
    pub curves: Vec<CurveSpec>,
    /// Tables (Tables 1, 2, 9–11 style).
    pub tables: Vec<TableSpec>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct RawReport {
    #[serde(default)]
    curve: Vec<RawCurve>,
    #[serde(default)]
    table: Vec<RawTable>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCurve {
    id: String,
    title: String,
    metric: String,
    #[serde(default)]
    x: Option<String>,
    #[serde(default)]
    y_label: Option<String>,
    #[serde(default)]
    scale: Option<f64>,
    #[serde(default)]
    benchmarks: Vec<String>,
    #[serde(default)]
    methods: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawColumn {
    header: String,
    summary: Option<String>,
    metric: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTable {
    id: String,
    title: String,
    #[serde(default)]
    corner: Option<String>,
    #[serde(default)]
    columns: Vec<RawColumn>,
    metric: Option<String>,
    at_steps: Option<Vec<u64>>,
    at_fractions: Option<Vec<f64>>,
    #[serde(default)]
    scale: Option<f64>,
    #[serde(default)]
    decimals: Option<usize>,
    #[serde(default)]
    unit: String,
    #[serde(default)]
    benchmarks: Vec<String>,
    #[serde(default)]
    methods: Vec<String>,
    #[serde(default)]
    bars: bool,
}

pub(super) fn check_subset(field: &str, list: &[String], of: &[String], what: &str) -> Result<()> {
    for (i, x) in list.iter().enumerate() {
        if !of.contains(x) {
            bail!("{field}[{i}] = {x:?}: not one of this sweep's {what}");
        }
    }
    Ok(())
}

pub(super) fn check_id(field: &str, id: &str, seen: &mut Vec<String>) -> Result<()> {
    if id.is_empty()
        || !id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    {
        bail!("{field}.id = {id:?}: use letters, digits, `-` and `_`");
    }
    if seen.iter().any(|s| s == id) {
        bail!("{field}.id = {id:?}: used twice");
    }
    seen.push(id.to_string());
    Ok(())
}

pub(super) fn check_scale(field: &str, s: Option<f64>) -> Result<f64> {
    let s = s.unwrap_or(1.0);
    if !(s.is_finite() && s > 0.0) {
        bail!("{field}.scale = {s}: a positive number");
    }
    Ok(s)
}

pub(super) fn parse_report(
    raw: &RawReport,
    methods: &[String],
    benchmarks: &[String],
) -> Result<ReportSpec> {
    let mut ids = Vec::new();
    let mut curves = Vec::new();
    for (i, c) in raw.curve.iter().enumerate() {
        let f = format!("report.curve[{i}]");
        check_id(&f, &c.id, &mut ids)?;
        if c.metric.is_empty() {
            bail!("{f}.metric: empty");
        }
        check_subset(&format!("{f}.methods"), &c.methods, methods, "methods")?;
        check_subset(
            &format!("{f}.benchmarks"),
            &c.benchmarks,
            benchmarks,
            "benchmarks",
        )?;
        curves.push(CurveSpec {
            id: c.id.clone(),
            title: c.title.clone(),
            metric: c.metric.clone(),
            x: match c.x.as_deref() {
                None => "env_steps".into(),
                Some("") => bail!("{f}.x: empty"),
                Some(x) => x.into(),
            },
            y_label: c.y_label.clone().unwrap_or_else(|| c.metric.clone()),
            scale: check_scale(&f, c.scale)?,
            benchmarks: c.benchmarks.clone(),
            methods: c.methods.clone(),
        });
    }
    let mut tables = Vec::new();
    for (i, t) in raw.table.iter().enumerate() {
        let f = format!("report.table[{i}]");
        check_id(&f, &t.id, &mut ids)?;
        check_subset(&format!("{f}.methods"), &t.methods, methods, "methods")?;
        check_subset(
            &format!("{f}.benchmarks"),
            &t.benchmarks,
            benchmarks,
            "benchmarks",
        )?;
        let kind = match (&t.metric, &t.at_steps, &t.at_fractions, t.columns.is_empty()) {
            (None, None, None, false) => {
                let mut columns = Vec::new();
                for (j, c) in t.columns.iter().enumerate() {
                    let source = match (&c.summary, &c.metric) {
                        (Some(s), None) if !s.is_empty() => Source::Summary(s.clone()),
                        (None, Some(m)) if !m.is_empty() => Source::Metric(m.clone()),
                        _ => bail!(
                            "{f}.columns[{j}] ({:?}): give exactly one of `summary` or `metric`",
                            c.header
                        ),
                    };
                    columns.push(Column {
                        header: c.header.clone(),
                        source,
                    });
                }
                TableKind::Final { columns }
            }
            (Some(m), Some(s), None, true) => {
                if s.is_empty() {
                    bail!("{f}.at_steps = []: the list is empty");
                }
                TableKind::AtSteps {
                    metric: m.clone(),
                    at: StepPoints::Steps(s.clone()),
                }
            }
            (Some(m), None, Some(fr), true) => {
                if fr.is_empty() {
                    bail!("{f}.at_fractions = []: the list is empty");
                }
                if let Some(x) = fr.iter().find(|x| !(**x > 0.0 && **x <= 1.0)) {
                    bail!("{f}.at_fractions: {x} is not in (0, 1]");
                }
                TableKind::AtSteps {
                    metric: m.clone(),
                    at: StepPoints::Fractions(fr.clone()),
                }
            }
            _ => bail!(
                "{f} ({:?}): give either `columns`, or `metric` with one of `at_steps` / `at_fractions`",
                t.id
            ),
        };
        if t.bars && !matches!(kind, TableKind::Final { .. }) {
            bail!("{f}.bars: bar charts are drawn for `columns` tables only");
        }
        let decimals = t.decimals.unwrap_or(3);
        if decimals > 8 {
            bail!("{f}.decimals = {decimals}: at most 8");
        }
        let corner = t.corner.clone().unwrap_or_else(|| match &kind {
            TableKind::Final { .. } => "Methods".into(),
            TableKind::AtSteps { .. } => "Env. Steps".into(),
        });
        tables.push(TableSpec {
            id: t.id.clone(),
            title: t.title.clone(),
            corner,
            kind,
            scale: check_scale(&f, t.scale)?,
            decimals,
            unit: t.unit.clone(),
            benchmarks: t.benchmarks.clone(),
            methods: t.methods.clone(),
            bars: t.bars,
        });
    }
    Ok(ReportSpec { curves, tables })
}
