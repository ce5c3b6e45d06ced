//! Tables in the paper's layouts: computing the cells from the runs, and
//! formatting numbers and steps as the paper writes them.

use super::load::{RunData, SweepData};
use super::stats::{mean_std, Stat};
use crate::spec::{benchmark_label, method_label, StepPoints, TableKind, TableSpec};
use std::fmt::Write as _;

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

/// `list`, or `all` when `list` is empty (a report section that names no
/// benchmark or method covers all of them).
pub(super) fn or_all(list: &[String], all: &[String]) -> Vec<String> {
    if list.is_empty() {
        all.to_vec()
    } else {
        list.to_vec()
    }
}
