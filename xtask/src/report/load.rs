//! Reading a sweep folder: the spec (`sweep.toml`, or discovered from the
//! `<method>/<benchmark>/seed-<n>` folders) and each run's metrics,
//! summary and budget.

use super::stats::interp;
use crate::spec::{Source, Sweep};
use anyhow::{bail, Context, Result};
use serde_json::{Map, Value};
use std::fs;
use std::path::{Path, PathBuf};

/// One run's data.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Method.
    pub method: String,
    /// Benchmark.
    pub benchmark: String,
    /// Seed.
    pub seed: u64,
    /// The metrics.jsonl rows, in file order: evaluation rows and
    /// training-statistics rows (without evaluation metrics), each with the
    /// current key names added for keys written under older names.
    pub metrics: Vec<Map<String, Value>>,
    /// summary.json, when the run finished.
    pub summary: Option<Value>,
    /// `trainer.total_env_steps` of its config.toml, when readable.
    pub budget: Option<f64>,
}

/// A metric value of a row: the flat key (`charts/success_heldout_env`) or,
/// failing that, the key split on `/` as a nested path.
pub(super) fn row_get(row: &Map<String, Value>, key: &str) -> Option<f64> {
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

/// The current name of a metric key that runs written before the one key
/// scheme (docs/RUNS.md, "Metric keys") used, or `None` for a current key:
/// `train/…` → `charts/train_…`, `reach/replans` → `planner/replans`,
/// `<component>/…_loss` → `losses/<component>_…_loss`, a teacher's or
/// POET's statistics (`agent/teacher_…`, `agent/poet_…`, `eg/eg_…`) →
/// `eg/…`.
pub(super) fn current_key(old: &str) -> Option<String> {
    let (component, name) = old.split_once('/')?;
    let (component, name) = match component {
        "train" => return Some(format!("charts/train_{name}")),
        "reach" if name == "replans" => return Some("planner/replans".into()),
        "agent" => match (name.strip_prefix("teacher_"), name.starts_with("poet_")) {
            (Some(rest), _) => ("eg", rest),
            (None, true) => ("eg", name),
            (None, false) if name.ends_with("_loss") => ("agent", name),
            _ => return None,
        },
        "eg" => match name.strip_prefix("eg_") {
            Some(rest) => return Some(format!("eg/poet_{rest}")),
            None if name.ends_with("_loss") => ("eg", name),
            None => return None,
        },
        "planner" if name.ends_with("_loss") => ("planner", name),
        _ => return None,
    };
    Some(if name.ends_with("_loss") {
        format!("losses/{component}_{name}")
    } else {
        format!("{component}/{name}")
    })
}

/// Give a row written under the old key names its values under the current
/// names too (`current_key`); a key already present is left as it is.
fn add_current_keys(row: &mut Map<String, Value>) {
    let renamed: Vec<(String, Value)> = row
        .iter()
        .filter_map(|(k, v)| Some((current_key(k)?, v.clone())))
        .collect();
    for (k, v) in renamed {
        row.entry(k).or_insert(v);
    }
}

/// A dotted path into a JSON value.
pub(super) fn path_get(v: &Value, path: &str) -> Option<f64> {
    let mut cur = v;
    for p in path.split('.') {
        cur = cur.get(p)?;
    }
    cur.as_f64()
}

impl RunData {
    /// Load a run folder (metrics.jsonl, or an archive's metrics.jsonl.gz,
    /// required; summary.json optional).
    pub fn load(dir: &Path, method: &str, benchmark: &str, seed: u64) -> Result<RunData> {
        let (mpath, text) = read_metrics(dir)?;
        let mut metrics = Vec::new();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let v: Value = serde_json::from_str(line)
                .with_context(|| format!("{} line {}: not JSON", mpath.display(), i + 1))?;
            match v {
                Value::Object(mut m) => {
                    add_current_keys(&mut m);
                    metrics.push(m)
                }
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

    /// (env_steps, value) of every row that has `key` (a training-statistics
    /// row has no evaluation metric and is skipped for one).
    pub fn series(&self, key: &str) -> Vec<(f64, f64)> {
        self.series_against("env_steps", key)
    }

    /// (x, value) of every row that has both the key `x` and `key`.
    pub fn series_against(&self, x: &str, key: &str) -> Vec<(f64, f64)> {
        self.metrics
            .iter()
            .filter_map(|r| Some((row_get(r, x)?, row_get(r, key)?)))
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

/// Whether `dir` holds a run's metrics (plain, or gzipped by `xtask archive`).
fn has_metrics(dir: &Path) -> bool {
    dir.join("metrics.jsonl").is_file() || dir.join("metrics.jsonl.gz").is_file()
}

/// The path and text of a run folder's metrics: `metrics.jsonl`, else
/// `metrics.jsonl.gz`.
fn read_metrics(dir: &Path) -> Result<(PathBuf, String)> {
    let plain = dir.join("metrics.jsonl");
    if plain.is_file() {
        let text =
            fs::read_to_string(&plain).with_context(|| format!("reading {}", plain.display()))?;
        return Ok((plain, text));
    }
    let gz = dir.join("metrics.jsonl.gz");
    let file = fs::File::open(&gz)
        .with_context(|| format!("reading {} (or {})", plain.display(), gz.display()))?;
    let mut text = String::new();
    std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(file), &mut text)
        .with_context(|| format!("{}: not a gzipped text file", gz.display()))?;
    Ok((gz, text))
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

pub(super) fn discover_spec(dir: &Path) -> Result<Sweep> {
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

/// The last component of `p` (empty when it has none).
pub fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default()
}

/// The sub-folders of `p`, sorted.
pub fn sorted_dirs(p: &Path) -> Result<Vec<PathBuf>> {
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
        if (finished || include_unfinished) && has_metrics(&rd) {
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
