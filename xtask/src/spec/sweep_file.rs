//! The sweep itself: methods × benchmarks × seeds, `--set` overrides,
//! Slurm settings, and the `eatc` arguments of each run.

use super::names::{all_methods, check_names, known_method, BENCHMARKS, PRESETS};
use super::report_schema::{parse_report, RawReport, ReportSpec};
use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

pub(super) fn parse_seeds(v: &Option<toml::Value>) -> Result<Vec<u64>> {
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
pub(super) const RESERVED_KEYS: &[&str] = &[
    "run.env",
    "run.preset",
    "run.seed",
    "run.threads",
    "trainer.method",
];

pub(super) fn valid_key_part(p: &str) -> bool {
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

pub(super) fn flatten(
    section: &str,
    prefix: &str,
    t: &toml::Table,
    out: &mut Vec<Override>,
) -> Result<()> {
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
pub(super) fn literal(v: &toml::Value) -> Result<String> {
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
pub(super) struct RawSweep {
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
