//! `cargo xtask report runs/<sweep>`: mean ± std over seeds, as Markdown
//! tables in the paper's layouts and plotters figures (PNG and SVG).
//!
//! The layout comes from the `[report]` section of the sweep file (copied to
//! `runs/<sweep>/sweep.toml` by the sweep). Only finished runs (those with
//! `summary.json`) count unless `--include-unfinished` is given. Std is the
//! sample standard deviation over seeds (n − 1; 0 for a single seed).

//!
//! The code is split by concern: [`load`](mod@load) reads the run folders,
//! [`stats`] aggregates over seeds, [`table`] computes and formats tables,
//! [`plot`] draws figures; this module lays them out into the report.

mod load;
mod plot;
mod stats;
mod table;

pub use load::{file_name as dir_name, load, sorted_dirs, RunData};
pub use plot::{draw_bars, draw_curves};
pub use stats::{aggregate_curve_against, CurvePoint, Stat};
pub use table::{compute_table, fmt_cell, fmt_steps, Table};

use crate::spec::{benchmark_label, method_label, CurveSpec, Source, Sweep, TableKind, TableSpec};
use anyhow::{Context, Result};

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use table::or_all;

/// The axis label of a curve's x key: `env steps`, `tasks seen`, or the key.
fn x_label(key: &str) -> String {
    match key {
        "env_steps" => "env steps".into(),
        "charts/tasks_seen" => "tasks seen".into(),
        k => k.into(),
    }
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
            x: "env_steps".into(),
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
                    let pts = aggregate_curve_against(&rs, &c.x, &c.metric, c.scale);
                    (m.clone(), pts)
                })
                .filter(|(_, p)| !p.is_empty())
                .collect();
            let x_label = x_label(&c.x);
            draw_curves(&out, &stem, &title, &x_label, &c.y_label, c.scale, &series)?;
            let _ = writeln!(md, "## {title}\n");
            let _ = writeln!(md, "![{title}]({stem}.png) ([SVG]({stem}.svg))\n");
            let _ = writeln!(
                md,
                "`{}` vs {x_label}; line = mean, band = ± std over seeds.\n",
                c.metric
            );
            // the final point of each curve, as a table
            let _ = writeln!(
                md,
                "| Methods | {x_label} | final {} |\n|---|---|---|",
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
                    .map(|(m, pts)| (m.clone(), pts.iter().map(|p| serde_json::json!({c.x.as_str(): p.x, "mean": p.mean, "std": p.std, "n": p.n})).collect::<Vec<_>>()))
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
mod tests;
