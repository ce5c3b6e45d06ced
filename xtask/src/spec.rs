//! Sweep files (`experiments/*.toml`): parsing and validation.
//!
//! A sweep is methods × benchmarks × seeds at one preset, with `--set`
//! overrides for every run, per benchmark and per method. Every mistake is
//! reported with the file and the entry before anything runs.

use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Benchmarks the `eatc` binary knows (`eatc train --env`).
pub const BENCHMARKS: &[&str] = &[
    "gridworld-hunting",
    "gridworld-scavenging",
    "gridworld-salad",
    "pusher",
    "arm",
];

/// Methods implemented by the current `eatc` build (trainer switches).
pub const CORE_METHODS: &[&str] = &["eatc", "no-eg", "no-planner", "sac"];

/// Baselines of the paper that a later `eatc` build implements. Accepted in
/// sweep files; a build that rejects them reports "not implemented".
pub const LATER_METHODS: &[&str] = &[
    "alp-gmm",
    "poet",
    "ecological",
    "hrl",
    "vds",
    "sgt-pg",
    "eatc-eg-poet",
    "alp-gmm-all",
];

/// Presets of `eatc train --preset`.
pub const PRESETS: &[&str] = &["smoke", "small", "paper"];

/// Whether `m` is a method name a sweep file may use.
pub fn known_method(m: &str) -> bool {
    CORE_METHODS.contains(&m) || LATER_METHODS.contains(&m)
}

/// The paper's display name of a method.
pub fn method_label(m: &str) -> String {
    match m {
        "eatc" => "EAT-C",
        "no-eg" => "EAT-C (no EG)",
        "no-planner" => "EAT-C (no Planner)",
        "sac" => "SAC",
        "alp-gmm" => "ALP-GMM",
        "poet" => "POET",
        "ecological" => "Ecological RL",
        "hrl" => "Hierarchical RL",
        "vds" => "VDS",
        "sgt-pg" => "SGT-PG",
        "eatc-eg-poet" => "EAT-C (EG → POET)",
        "alp-gmm-all" => "ALP-GMM (control all)",
        other => other,
    }
    .to_string()
}

/// The display name of a benchmark.
pub fn benchmark_label(b: &str) -> String {
    match b {
        "gridworld-hunting" => "Hunting",
        "gridworld-scavenging" => "Scavenging",
        "gridworld-salad" => "Salad-making",
        "pusher" => "2D Pusher",
        "arm" => "7DoF Arm",
        other => other,
    }
    .to_string()
}

/// One `--set key=value` override: the key and the value as a TOML literal.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Override {
    /// Dotted key into the resolved config, e.g. `trainer.total_env_steps`.
    pub key: String,
    /// The value, written as a TOML literal (strings quoted).
    pub value: String,
}

impl Override {
    /// The argument of `--set`.
    pub fn arg(&self) -> String {
        format!("{}={}", self.key, self.value)
    }
}

/// Slurm settings of a sweep (`[slurm]`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SlurmConfig {
    /// `--time` per array task. Default `48:00:00`.
    pub time: String,
    /// `--mem` per array task. Default `8G`.
    pub mem: String,
    /// `--cpus-per-task`; also passed to `eatc train --threads`. Default: the
    /// sweep's `threads`.
    pub cpus_per_task: Option<usize>,
    /// `--partition`, if any.
    pub partition: Option<String>,
    /// `--account`, if any.
    pub account: Option<String>,
    /// At most this many array tasks at once (`--array=0-N%max`), if set.
    pub max_parallel: Option<usize>,
    /// Extra `#SBATCH` lines (without the prefix), e.g. `"--qos=long"`.
    pub extra: Vec<String>,
    /// Shell lines run before `eatc` (e.g. `module load rust`).
    pub setup: Vec<String>,
}

impl Default for SlurmConfig {
    fn default() -> Self {
        SlurmConfig {
            time: "48:00:00".into(),
            mem: "8G".into(),
            cpus_per_task: None,
            partition: None,
            account: None,
            max_parallel: None,
            extra: Vec::new(),
            setup: Vec::new(),
        }
    }
}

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
    /// The metrics.jsonl key drawn against `env_steps`.
    pub metric: String,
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

/// A validated sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Name: the folder under the runs root. Default: the file stem.
    pub name: String,
    /// What the sweep reproduces.
    pub description: String,
    /// `smoke`, `small` or `paper`.
    pub preset: String,
    /// Methods, in display order.
    pub methods: Vec<String>,
    /// Benchmarks.
    pub benchmarks: Vec<String>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// `--threads` per run. Default 1.
    pub threads: usize,
    /// `--config` for every run, resolved against the sweep file's folder.
    pub config: Option<PathBuf>,
    /// Overrides of every run.
    pub overrides: Vec<Override>,
    /// Overrides per benchmark (after the global ones).
    pub benchmark_overrides: BTreeMap<String, Vec<Override>>,
    /// Overrides per method (last: they win).
    pub method_overrides: BTreeMap<String, Vec<Override>>,
    /// Slurm settings.
    pub slurm: SlurmConfig,
    /// Report layout.
    pub report: ReportSpec,
    /// The sweep file's text (copied next to the runs).
    pub source: String,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunSpec {
    /// Method.
    pub method: String,
    /// Benchmark.
    pub benchmark: String,
    /// Seed.
    pub seed: u64,
    /// Its overrides, in application order.
    pub overrides: Vec<Override>,
}

impl RunSpec {
    /// `<root>/<sweep>/<method>/<benchmark>/seed-<s>`.
    pub fn dir(&self, sweep_dir: &Path) -> PathBuf {
        sweep_dir
            .join(&self.method)
            .join(&self.benchmark)
            .join(format!("seed-{}", self.seed))
    }

    /// `method/benchmark/seed-s`, for messages.
    pub fn label(&self) -> String {
        format!("{}/{}/seed-{}", self.method, self.benchmark, self.seed)
    }

    /// The log file of the run: `<sweep_dir>/logs/<method>--<benchmark>--seed-<s>.log`
    /// (outside the run folder, which `--force` may wipe).
    pub fn log(&self, sweep_dir: &Path) -> PathBuf {
        sweep_dir.join("logs").join(format!(
            "{}--{}--seed-{}.log",
            self.method, self.benchmark, self.seed
        ))
    }
}

impl Sweep {
    /// Load and validate a sweep file.
    pub fn load(path: &Path) -> Result<Sweep> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading sweep file {}", path.display()))?;
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("sweep")
            .to_string();
        let base = path.parent().unwrap_or(Path::new("."));
        let mut sweep = Sweep::parse(&text, &stem, base)
            .with_context(|| format!("invalid sweep file {}", path.display()))?;
        if let Some(c) = &sweep.config {
            if !c.is_file() {
                bail!(
                    "invalid sweep file {}: config = {:?}: no such file",
                    path.display(),
                    c.display().to_string()
                );
            }
            sweep.config = Some(std::fs::canonicalize(c).unwrap_or_else(|_| c.clone()));
        }
        Ok(sweep)
    }

    /// Parse and validate sweep text; `stem` is the default name, `base` the
    /// folder relative `config` paths are resolved against.
    pub fn parse(text: &str, stem: &str, base: &Path) -> Result<Sweep> {
        let raw: RawSweep = toml::from_str(text).context("not a valid sweep file")?;
        let name = raw.name.unwrap_or_else(|| stem.to_string());
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.')
            || name.starts_with('.')
        {
            bail!("name = {name:?}: use letters, digits, `-`, `_` and `.` only");
        }
        if !PRESETS.contains(&raw.preset.as_str()) {
            bail!(
                "preset = {:?}: unknown preset; known: {}",
                raw.preset,
                PRESETS.join(", ")
            );
        }
        check_names("methods", &raw.methods, known_method, &all_methods())?;
        check_names(
            "benchmarks",
            &raw.benchmarks,
            |b| BENCHMARKS.contains(&b),
            BENCHMARKS,
        )?;
        let seeds = parse_seeds(&raw.seeds)?;
        if raw.threads == Some(0) {
            bail!("threads = 0: at least 1");
        }
        let overrides = parse_overrides("overrides", &raw.overrides)?;
        let mut benchmark_overrides = BTreeMap::new();
        for (b, t) in &raw.benchmark_overrides {
            if !raw.benchmarks.contains(b) {
                bail!("benchmark_overrides.{b}: benchmark `{b}` is not in this sweep's benchmarks");
            }
            benchmark_overrides.insert(
                b.clone(),
                parse_overrides(&format!("benchmark_overrides.{b}"), t)?,
            );
        }
        let mut method_overrides = BTreeMap::new();
        for (m, t) in &raw.method_overrides {
            if !raw.methods.contains(m) {
                bail!("method_overrides.{m}: method `{m}` is not in this sweep's methods");
            }
            method_overrides.insert(
                m.clone(),
                parse_overrides(&format!("method_overrides.{m}"), t)?,
            );
        }
        if raw.slurm.cpus_per_task == Some(0) {
            bail!("slurm.cpus_per_task = 0: at least 1");
        }
        if raw.slurm.max_parallel == Some(0) {
            bail!("slurm.max_parallel = 0: at least 1");
        }
        let report = parse_report(&raw.report, &raw.methods, &raw.benchmarks)?;
        let config = raw.config.as_ref().map(|c| base.join(c));
        Ok(Sweep {
            name,
            description: raw.description,
            preset: raw.preset,
            methods: raw.methods,
            benchmarks: raw.benchmarks,
            seeds,
            threads: raw.threads.unwrap_or(1),
            config,
            overrides,
            benchmark_overrides,
            method_overrides,
            slurm: raw.slurm,
            report,
            source: text.to_string(),
        })
    }

    /// Every run, seed-major (all methods get seed 0 first, so a partial
    /// sweep already compares methods).
    pub fn runs(&self) -> Vec<RunSpec> {
        let mut out = Vec::new();
        for &seed in &self.seeds {
            for b in &self.benchmarks {
                for m in &self.methods {
                    let mut ov = self.overrides.clone();
                    ov.extend(self.benchmark_overrides.get(b).cloned().unwrap_or_default());
                    ov.extend(self.method_overrides.get(m).cloned().unwrap_or_default());
                    out.push(RunSpec {
                        method: m.clone(),
                        benchmark: b.clone(),
                        seed,
                        overrides: ov,
                    });
                }
            }
        }
        out
    }

    /// The arguments of `eatc` that define a run: `train --env … --method …
    /// --preset … --seed … [--config F] [--set k=v …]` (no output folder).
    pub fn run_args(&self, run: &RunSpec) -> Vec<String> {
        let mut a: Vec<String> = vec![
            "train".into(),
            "--env".into(),
            run.benchmark.clone(),
            "--method".into(),
            run.method.clone(),
            "--preset".into(),
            self.preset.clone(),
            "--seed".into(),
            run.seed.to_string(),
        ];
        if let Some(c) = &self.config {
            a.push("--config".into());
            a.push(c.display().to_string());
        }
        for o in &run.overrides {
            a.push("--set".into());
            a.push(o.arg());
        }
        a
    }

    /// Arguments of `eatc` for a fresh run into `dir` (`--force` when the
    /// folder already exists).
    pub fn train_args(&self, run: &RunSpec, dir: &Path, force: bool) -> Vec<String> {
        let mut a = self.run_args(run);
        a.push("--out".into());
        a.push(dir.display().to_string());
        a.push("--threads".into());
        a.push(self.threads.to_string());
        a.push("--quiet".into());
        if force {
            a.push("--force".into());
        }
        a
    }

    /// Arguments of `eatc` to continue the interrupted run in `dir`.
    pub fn resume_args(&self, dir: &Path) -> Vec<String> {
        vec![
            "train".into(),
            "--resume".into(),
            dir.display().to_string(),
            "--threads".into(),
            self.threads.to_string(),
            "--quiet".into(),
        ]
    }
}

fn all_methods() -> Vec<&'static str> {
    CORE_METHODS.iter().chain(LATER_METHODS).copied().collect()
}

fn check_names(
    field: &str,
    names: &[String],
    known: impl Fn(&str) -> bool,
    all: &[&str],
) -> Result<()> {
    if names.is_empty() {
        bail!("{field} = []: the list is empty");
    }
    for (i, n) in names.iter().enumerate() {
        if !known(n) {
            bail!("{field}[{i}] = {n:?}: unknown; known: {}", all.join(", "));
        }
        if names[..i].contains(n) {
            bail!("{field}[{i}] = {n:?}: listed twice");
        }
    }
    Ok(())
}

fn parse_seeds(v: &Option<toml::Value>) -> Result<Vec<u64>> {
    let Some(v) = v else {
        bail!("seeds: missing (a list like [0, 1, 2] or {{ start = 0, count = 6 }})");
    };
    let seeds: Vec<u64> = match v {
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .map(|(i, s)| match s {
                toml::Value::Integer(n) if *n >= 0 => Ok(*n as u64),
                other => bail!("seeds[{i}] = {other}: seeds are integers >= 0"),
            })
            .collect::<Result<_>>()?,
        toml::Value::Table(t) => {
            for k in t.keys() {
                if k != "start" && k != "count" {
                    bail!("seeds.{k}: unknown key (use `start` and `count`)");
                }
            }
            let get = |k: &str, default: Option<i64>| -> Result<u64> {
                match t.get(k) {
                    Some(toml::Value::Integer(n)) if *n >= 0 => Ok(*n as u64),
                    None => match default {
                        Some(d) => Ok(d as u64),
                        None => bail!("seeds.{k}: missing"),
                    },
                    Some(other) => bail!("seeds.{k} = {other}: an integer >= 0"),
                }
            };
            let start = get("start", Some(0))?;
            let count = get("count", None)?;
            (start..start + count).collect()
        }
        other => bail!("seeds = {other}: a list like [0, 1, 2] or {{ start = 0, count = 6 }}"),
    };
    if seeds.is_empty() {
        bail!("seeds: the seed list is empty");
    }
    for (i, s) in seeds.iter().enumerate() {
        if seeds[..i].contains(s) {
            bail!("seeds[{i}] = {s}: listed twice");
        }
    }
    Ok(seeds)
}

/// Keys a sweep sets itself; overriding them would desynchronise the run
/// folder from its contents.
const RESERVED_KEYS: &[&str] = &[
    "run.env",
    "run.preset",
    "run.seed",
    "run.threads",
    "trainer.method",
];

fn valid_key_part(p: &str) -> bool {
    !p.is_empty()
        && p.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// Flatten an override table (nested tables become dotted keys) into
/// `--set` arguments, checking keys and values.
pub fn parse_overrides(section: &str, t: &toml::Table) -> Result<Vec<Override>> {
    let mut out = Vec::new();
    flatten(section, "", t, &mut out)?;
    Ok(out)
}

fn flatten(section: &str, prefix: &str, t: &toml::Table, out: &mut Vec<Override>) -> Result<()> {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        if !key.split('.').all(valid_key_part) {
            bail!(
                "{section}: bad override key {key:?} (dotted names of letters, digits, `_`, `-`)"
            );
        }
        match v {
            toml::Value::Table(inner) => flatten(section, &key, inner, out)?,
            other => {
                if RESERVED_KEYS.contains(&key.as_str()) {
                    bail!(
                        "{section}.{key}: set by the sweep itself (use `methods`, `benchmarks`, `seeds`, `preset`)"
                    );
                }
                let value = literal(other)
                    .with_context(|| format!("{section}.{key} = {other}: bad override value"))?;
                out.push(Override { key, value });
            }
        }
    }
    Ok(())
}

/// A scalar or an array of scalars as a TOML literal.
fn literal(v: &toml::Value) -> Result<String> {
    Ok(match v {
        // TOML's own spelling, which `--set` parses back (including `inf`
        // and `nan`: `critic_huber_delta = inf` means "no Huber threshold")
        toml::Value::String(_)
        | toml::Value::Integer(_)
        | toml::Value::Float(_)
        | toml::Value::Boolean(_) => v.to_string(),
        toml::Value::Array(a) => {
            let parts: Vec<String> = a
                .iter()
                .map(|x| match x {
                    toml::Value::Array(_) | toml::Value::Table(_) => {
                        bail!("nested arrays and tables are not allowed")
                    }
                    _ => literal(x),
                })
                .collect::<Result<_>>()?;
            format!("[{}]", parts.join(", "))
        }
        toml::Value::Datetime(_) => bail!("dates are not config values"),
        toml::Value::Table(_) => bail!("a table is not a value"),
    })
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    name: Option<String>,
    #[serde(default)]
    description: String,
    preset: String,
    methods: Vec<String>,
    benchmarks: Vec<String>,
    seeds: Option<toml::Value>,
    threads: Option<usize>,
    config: Option<PathBuf>,
    #[serde(default)]
    overrides: toml::Table,
    #[serde(default)]
    benchmark_overrides: BTreeMap<String, toml::Table>,
    #[serde(default)]
    method_overrides: BTreeMap<String, toml::Table>,
    #[serde(default)]
    slurm: SlurmConfig,
    #[serde(default)]
    report: RawReport,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawReport {
    #[serde(default)]
    curve: Vec<RawCurve>,
    #[serde(default)]
    table: Vec<RawTable>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCurve {
    id: String,
    title: String,
    metric: String,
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
struct RawColumn {
    header: String,
    summary: Option<String>,
    metric: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTable {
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

fn check_subset(field: &str, list: &[String], of: &[String], what: &str) -> Result<()> {
    for (i, x) in list.iter().enumerate() {
        if !of.contains(x) {
            bail!("{field}[{i}] = {x:?}: not one of this sweep's {what}");
        }
    }
    Ok(())
}

fn check_id(field: &str, id: &str, seen: &mut Vec<String>) -> Result<()> {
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

fn check_scale(field: &str, s: Option<f64>) -> Result<f64> {
    let s = s.unwrap_or(1.0);
    if !(s.is_finite() && s > 0.0) {
        bail!("{field}.scale = {s}: a positive number");
    }
    Ok(s)
}

fn parse_report(raw: &RawReport, methods: &[String], benchmarks: &[String]) -> Result<ReportSpec> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn override_literals_round_trip_through_toml() {
        for (v, want) in [
            (toml::Value::Float(f64::INFINITY), "inf"),
            (toml::Value::Float(f64::NEG_INFINITY), "-inf"),
            (toml::Value::Float(f64::NAN), "nan"),
            (toml::Value::Float(0.25), "0.25"),
            (toml::Value::Integer(3), "3"),
            (toml::Value::String("a\"b".into()), "'a\"b'"),
        ] {
            let lit = literal(&v).unwrap();
            assert_eq!(lit, want);
            // what `eatc --set key=LIT` parses back
            let back: toml::Table = format!("k = {lit}").parse().unwrap();
            match (&back["k"], &v) {
                (toml::Value::Float(a), toml::Value::Float(b)) => {
                    assert!(a == b || (a.is_nan() && b.is_nan()), "{a} vs {b}")
                }
                (a, b) => assert_eq!(a, b),
            }
        }
    }

    const GOOD: &str = r#"
description = "test"
preset = "smoke"
methods = ["eatc", "sac", "poet"]
benchmarks = ["pusher", "gridworld-salad"]
seeds = [0, 1]
threads = 2

[overrides]
trainer.total_env_steps = 2000
"trainer.eval_every" = 500

[benchmark_overrides.pusher]
env = { n_obstacles = 4 }

[method_overrides.sac]
agent.lr = 1e-3
agent.name = "x y"

[[report.curve]]
id = "fig"
title = "Success"
metric = "charts/success_heldout_env"

[[report.table]]
id = "t2"
title = "Table 2"
columns = [
  { header = "Random", summary = "eval.heldout_env.success_rate" },
  { header = "Train", metric = "charts/success_heldout_task" },
]
scale = 100
bars = true

[[report.table]]
id = "t9"
title = "Table 9"
metric = "eg/infeasible_rate"
at_fractions = [0.5, 1.0]
"#;

    fn parse(text: &str) -> Result<Sweep> {
        Sweep::parse(text, "stem", Path::new("/exp"))
    }

    fn err(text: &str) -> String {
        format!("{:#}", parse(text).unwrap_err())
    }

    #[test]
    fn parses_a_full_sweep_file() {
        let s = parse(GOOD).unwrap();
        assert_eq!(s.name, "stem");
        assert_eq!(s.preset, "smoke");
        assert_eq!(s.seeds, vec![0, 1]);
        assert_eq!(s.threads, 2);
        let keys: Vec<_> = s.overrides.iter().map(Override::arg).collect();
        assert_eq!(
            keys,
            vec!["trainer.total_env_steps=2000", "trainer.eval_every=500"]
        );
        assert_eq!(
            s.benchmark_overrides["pusher"],
            vec![Override {
                key: "env.n_obstacles".into(),
                value: "4".into()
            }]
        );
        let sac: Vec<_> = s.method_overrides["sac"]
            .iter()
            .map(Override::arg)
            .collect();
        assert_eq!(sac, vec!["agent.lr=0.001", "agent.name=\"x y\""]);
        assert_eq!(s.report.curves.len(), 1);
        assert_eq!(s.report.tables.len(), 2);
        assert_eq!(s.report.tables[0].scale, 100.0);
        assert_eq!(
            s.report.tables[1].kind,
            TableKind::AtSteps {
                metric: "eg/infeasible_rate".into(),
                at: StepPoints::Fractions(vec![0.5, 1.0])
            }
        );
    }

    #[test]
    fn runs_are_seed_major_with_layered_overrides() {
        let s = parse(GOOD).unwrap();
        let runs = s.runs();
        assert_eq!(runs.len(), 3 * 2 * 2);
        assert_eq!(runs[0].label(), "eatc/pusher/seed-0");
        assert_eq!(runs[1].label(), "sac/pusher/seed-0");
        assert_eq!(runs[6].label(), "eatc/pusher/seed-1");
        let sac_pusher = &runs[1];
        let keys: Vec<_> = sac_pusher
            .overrides
            .iter()
            .map(|o| o.key.as_str())
            .collect();
        assert_eq!(
            keys,
            vec![
                "trainer.total_env_steps",
                "trainer.eval_every",
                "env.n_obstacles",
                "agent.lr",
                "agent.name"
            ]
        );
        let salad_eatc = &runs[3];
        assert_eq!(salad_eatc.benchmark, "gridworld-salad");
        assert_eq!(salad_eatc.overrides.len(), 2);
    }

    #[test]
    fn run_folder_layout() {
        let s = parse(GOOD).unwrap();
        let r = &s.runs()[4];
        let sweep_dir = Path::new("runs").join(&s.name);
        assert_eq!(
            r.dir(&sweep_dir),
            Path::new("runs/stem/sac/gridworld-salad/seed-0")
        );
        assert_eq!(
            r.log(&sweep_dir),
            Path::new("runs/stem/logs/sac--gridworld-salad--seed-0.log")
        );
    }

    #[test]
    fn train_and_resume_arguments_follow_the_eatc_contract() {
        let s = parse(GOOD).unwrap();
        let r = &s.runs()[1];
        let a = s.train_args(r, Path::new("runs/x"), true);
        let joined = a.join(" ");
        assert_eq!(
            joined,
            "train --env pusher --method sac --preset smoke --seed 0 \
             --set trainer.total_env_steps=2000 --set trainer.eval_every=500 \
             --set env.n_obstacles=4 --set agent.lr=0.001 --set agent.name=\"x y\" \
             --out runs/x --threads 2 --quiet --force"
        );
        assert!(!s
            .train_args(r, Path::new("d"), false)
            .contains(&"--force".to_string()));
        assert_eq!(
            s.resume_args(Path::new("runs/x")).join(" "),
            "train --resume runs/x --threads 2 --quiet"
        );
    }

    #[test]
    fn seed_ranges_and_names() {
        let s = parse(&GOOD.replace(
            "seeds = [0, 1]",
            "seeds = { start = 3, count = 3 }\nname = \"my-sweep\"",
        ))
        .unwrap();
        assert_eq!(s.seeds, vec![3, 4, 5]);
        assert_eq!(s.name, "my-sweep");
    }

    #[test]
    fn unknown_method_is_an_error_naming_the_entry() {
        let e = err(&GOOD.replace("\"poet\"]", "\"poet\", \"dqn\"]"));
        assert!(e.contains("methods[3] = \"dqn\": unknown"), "{e}");
    }

    #[test]
    fn later_baselines_are_accepted() {
        let text = GOOD.replace(
            "[\"eatc\", \"sac\", \"poet\"]",
            "[\"alp-gmm\", \"poet\", \"ecological\", \"hrl\", \"vds\", \"sgt-pg\", \"eatc-eg-poet\", \"alp-gmm-all\", \"sac\"]",
        );
        assert_eq!(parse(&text).unwrap().methods.len(), 9);
    }

    #[test]
    fn unknown_benchmark_is_an_error_naming_the_entry() {
        let e = err(&GOOD.replace("\"gridworld-salad\"]", "\"gridworld-salat\"]"));
        assert!(
            e.contains("benchmarks[1] = \"gridworld-salat\": unknown"),
            "{e}"
        );
    }

    #[test]
    fn empty_lists_are_errors() {
        let e = err(&GOOD.replace("seeds = [0, 1]", "seeds = []"));
        assert!(e.contains("seeds: the seed list is empty"), "{e}");
        let e = err(&GOOD.replace("seeds = [0, 1]", "seeds = { count = 0 }"));
        assert!(e.contains("seed list is empty"), "{e}");
        let e = err(&GOOD.replace("seeds = [0, 1]\n", ""));
        assert!(e.contains("seeds: missing"), "{e}");
        let e = err(&GOOD.replace("methods = [\"eatc\", \"sac\", \"poet\"]", "methods = []"));
        assert!(e.contains("methods = []"), "{e}");
    }

    #[test]
    fn bad_seeds_are_errors() {
        let e = err(&GOOD.replace("seeds = [0, 1]", "seeds = [0, -1]"));
        assert!(e.contains("seeds[1] = -1"), "{e}");
        let e = err(&GOOD.replace("seeds = [0, 1]", "seeds = [2, 2]"));
        assert!(e.contains("seeds[1] = 2: listed twice"), "{e}");
    }

    #[test]
    fn bad_overrides_are_errors_naming_the_entry() {
        let e = err(&GOOD.replace("agent.lr = 1e-3", "agent.lr = { a = [[1]] }"));
        assert!(e.contains("method_overrides.sac.agent.lr.a"), "{e}");
        let e = err(&GOOD.replace("\"trainer.eval_every\" = 500", "\"trainer..x\" = 500"));
        assert!(e.contains("bad override key \"trainer..x\""), "{e}");
        let e = err(&GOOD.replace("\"trainer.eval_every\" = 500", "run.seed = 3"));
        assert!(
            e.contains("overrides.run.seed: set by the sweep itself"),
            "{e}"
        );
        let e = err(&GOOD.replace("\"trainer.eval_every\" = 500", "trainer.method = \"sac\""));
        assert!(
            e.contains("overrides.trainer.method: set by the sweep itself"),
            "{e}"
        );
        let e = err(&GOOD.replace("\"trainer.eval_every\" = 500", "x = 1979-05-27"));
        assert!(
            e.contains("overrides.x = 1979-05-27: bad override value"),
            "{e}"
        );
        let e = err(&GOOD.replace("[method_overrides.sac]", "[method_overrides.no-eg]"));
        assert!(
            e.contains("method_overrides.no-eg: method `no-eg` is not in"),
            "{e}"
        );
        let e = err(&GOOD.replace("[benchmark_overrides.pusher]", "[benchmark_overrides.arm]"));
        assert!(e.contains("benchmark_overrides.arm"), "{e}");
    }

    #[test]
    fn bad_top_level_entries_are_errors() {
        let e = err(&GOOD.replace("preset = \"smoke\"", "preset = \"huge\""));
        assert!(e.contains("preset = \"huge\": unknown preset"), "{e}");
        let e = err(&GOOD.replace("threads = 2", "threads = 2\nthreds = 3"));
        assert!(e.contains("threds"), "{e}");
        let e = err(&GOOD.replace("threads = 2", "threads = 0"));
        assert!(e.contains("threads = 0"), "{e}");
    }

    #[test]
    fn bad_report_entries_are_errors() {
        let e = err(&GOOD.replace("at_fractions = [0.5, 1.0]", "at_fractions = [1.5]"));
        assert!(e.contains("report.table[1].at_fractions: 1.5"), "{e}");
        let e = err(&GOOD.replace("id = \"t9\"", "id = \"t2\""));
        assert!(e.contains("report.table[1].id = \"t2\": used twice"), "{e}");
        let e = err(&GOOD.replace(
            "metric = \"charts/success_heldout_env\"\n",
            "metric = \"m\"\nmethods = [\"hrl\"]\n",
        ));
        assert!(e.contains("report.curve[0].methods[0] = \"hrl\""), "{e}");
        let e = err(&GOOD.replace(
            "{ header = \"Train\", metric = \"charts/success_heldout_task\" }",
            "{ header = \"Train\" }",
        ));
        assert!(e.contains("report.table[0].columns[1] (\"Train\")"), "{e}");
    }
}

#[cfg(test)]
mod shipped {
    use super::*;

    /// Every shipped sweep file is valid, and every paper result has a
    /// `small` and a `paper` variant with the same methods and benchmarks.
    #[test]
    fn every_shipped_sweep_file_is_valid_and_paired() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
        let mut names = Vec::new();
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                let s = Sweep::load(&p).unwrap_or_else(|e| panic!("{e:#}"));
                assert!(!s.description.is_empty(), "{}", p.display());
                names.push((s.name.clone(), s));
            }
        }
        names.sort_by(|a, b| a.0.cmp(&b.0));
        for result in [
            "fig3a-pusher",
            "fig3b-table2-ablation",
            "fig4-grid",
            "table1-arm",
            "table9-infeasible",
            "table10-eg-poet",
            "table11-alp-gmm-all",
        ] {
            let get = |preset: &str| {
                names
                    .iter()
                    .find(|(n, _)| *n == format!("{result}-{preset}"))
                    .map(|(_, s)| s)
                    .unwrap_or_else(|| panic!("experiments/{result}-{preset}.toml missing"))
            };
            let (small, paper) = (get("small"), get("paper"));
            assert_eq!(small.preset, "small");
            assert_eq!(paper.preset, "paper");
            assert_eq!(small.methods, paper.methods, "{result}");
            assert_eq!(small.benchmarks, paper.benchmarks, "{result}");
            assert!(!paper.report.tables.is_empty() || !paper.report.curves.is_empty());
        }
        let smoke = &names.iter().find(|(n, _)| n == "smoke").unwrap().1;
        assert_eq!(smoke.preset, "smoke");
    }
}

/// Random and mutated sweep files parse to an error, never a panic.
#[cfg(test)]
mod fuzz {
    use super::*;
    use crate::testutil::SMOKE;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

        #[test]
        fn a_mutated_sweep_file_is_an_error_or_a_sweep(
            edits in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..8),
            cut in any::<usize>(),
        ) {
            let mut b = SMOKE.as_bytes().to_vec();
            for (i, v) in edits {
                let n = b.len();
                b[i % n] = v;
            }
            if cut % 3 == 0 {
                let n = b.len();
                b.truncate(cut / 3 % (n + 1));
            }
            let text = String::from_utf8_lossy(&b);
            let _ = Sweep::parse(&text, "fuzz", Path::new("."));
        }

        #[test]
        fn random_text_is_an_error(text in "\\PC{0,200}") {
            let _ = Sweep::parse(&text, "fuzz", Path::new("."));
        }
    }
}
