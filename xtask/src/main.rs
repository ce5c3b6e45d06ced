//! `cargo xtask`: the workspace's automation (CI, benchmarks, sweeps, reports).
//!
//! Benchmarks live next to the code they measure, as examples named
//! `bench_<name>` in the crate that owns the code; `cargo xtask bench <name>`
//! builds them in release mode and forwards the remaining arguments. Each
//! prints its figure as one JSON line, last (docs/DESIGN.md §8); `cargo xtask bench all`
//! runs them all into `target/bench/summary.json`.
//!
//! Experiments: `cargo xtask sweep experiments/F.toml` runs a sweep of
//! methods × benchmarks × seeds ([`spec`], [`sweep`]), `--emit slurm` writes a
//! job-array script instead ([`slurm`]), and `cargo xtask report runs/<sweep>`
//! aggregates it ([`report`]). See `docs/EXPERIMENTS.md`.
#![allow(clippy::print_stdout, reason = "xtask is a command-line tool")]

mod archive;
mod bench_all;
mod report;
mod slurm;
mod spec;
mod sweep;
#[cfg(test)]
mod testutil;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Benchmarks: (name, package, example, what it measures).
const BENCHES: &[bench_all::Bench] = &[
    (
        "gemm",
        "eatc-tensor",
        "bench_gemm",
        "faer GEMM ceiling (GFLOP/s)",
    ),
    (
        "mlp-step",
        "eatc-tensor",
        "bench_mlp_step",
        "one MLP training step (steps/s)",
    ),
    (
        "grid-step",
        "eatc-gridworld",
        "bench_grid_step",
        "gridworld env steps/s",
    ),
    (
        "sac-update",
        "eatc-rl",
        "bench_sac_update",
        "one SAC update (updates/s)",
    ),
    (
        "pusher-step",
        "eatc-pusher",
        "bench_pusher_step",
        "pusher env steps/s",
    ),
    (
        "arm",
        "eatc-arm",
        "bench_arm",
        "arm FK/Jacobian/collision/IK/step rates",
    ),
];

#[derive(Parser)]
#[command(name = "xtask", about = "EAT-C workspace automation")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run what CI runs, cheapest first: fmt, clippy, each library crate
    /// without default features, docs, tests.
    Ci,
    /// Run a benchmark (`cargo xtask bench --list` lists them); extra
    /// arguments go to the benchmark, e.g. `cargo xtask bench mlp-step --variant grid`.
    /// `cargo xtask bench all` runs every benchmark and writes
    /// `target/bench/summary.json` and `target/bench/summary.md`.
    Bench {
        /// Benchmark name, or `all`.
        name: Option<String>,
        /// List the benchmarks.
        #[arg(long)]
        list: bool,
        /// Arguments forwarded to the benchmark.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Run a sweep file (methods × benchmarks × seeds), N runs at a time,
    /// into `runs/<sweep>/<method>/<benchmark>/seed-<s>/`. Finished runs are
    /// skipped, interrupted ones resumed from their checkpoint.
    Sweep {
        /// The sweep file, e.g. `experiments/fig3a-pusher-small.toml`.
        file: PathBuf,
        /// Runs at once (default: the number of cores / the sweep's `threads`).
        #[arg(long, short)]
        jobs: Option<usize>,
        /// Write a scheduler script instead of running.
        #[arg(long, value_enum)]
        emit: Option<Emit>,
        /// Where `--emit slurm` writes the script (default
        /// `runs/<sweep>/slurm/<sweep>.sbatch`).
        #[arg(long)]
        script: Option<PathBuf>,
        /// The `eatc` binary (default: `target/release/eatc`, built first).
        #[arg(long)]
        eatc: Option<PathBuf>,
        /// Root of the run folders.
        #[arg(long, default_value = "runs")]
        runs_dir: PathBuf,
        /// Validate and list the runs with their state and command; run nothing.
        #[arg(long)]
        dry_run: bool,
        /// Do not build `eatc` first (use the existing binary).
        #[arg(long)]
        no_build: bool,
    },
    /// Copy a sweep folder's results without its checkpoints into an archive
    /// to commit (config.toml, meta.json, summary.json, metrics.jsonl
    /// gzipped), in the same layout, so `report <archive>` reads it; archiving
    /// into an existing archive adds and replaces runs.
    Archive {
        /// The sweep folder, e.g. `runs/table2-medium-salad-hunting`.
        dir: PathBuf,
        /// The archive (default `docs/runs/<sweep>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The sweep file to record as the archive's `sweep.toml` (default:
        /// keep the archive's, else copy the sweep folder's), e.g. the
        /// experiments file when the folder ran only part of it.
        #[arg(long)]
        spec: Option<PathBuf>,
        /// Also archive runs without `summary.json`.
        #[arg(long)]
        include_unfinished: bool,
    },
    /// Aggregate a sweep folder: mean ± std over seeds as Markdown tables and
    /// PNG/SVG figures in `runs/<sweep>/report/`.
    Report {
        /// The sweep folder, e.g. `runs/fig3a-pusher-small`.
        dir: PathBuf,
        /// Also use runs without `summary.json` (partial curves).
        #[arg(long)]
        include_unfinished: bool,
        /// Output folder (default `<dir>/report`), e.g. `docs/results/<sweep>`
        /// for results to commit.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// Scheduler scripts `sweep --emit` can write.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum Emit {
    /// An `sbatch` job array, one task per run.
    Slurm,
}

/// The workspace root (xtask lives in `<root>/xtask`).
fn workspace_root() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest.parent().unwrap_or(manifest).to_path_buf()
}

/// `target/release/eatc` under `CARGO_TARGET_DIR` (or `<root>/target`).
fn default_eatc(root: &Path) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|t| if t.is_absolute() { t } else { root.join(t) })
        .unwrap_or_else(|| root.join("target"));
    target.join("release").join("eatc")
}

fn absolute(p: &Path) -> Result<PathBuf> {
    if p.is_absolute() {
        Ok(p.to_path_buf())
    } else {
        Ok(std::env::current_dir()?.join(p))
    }
}

fn cmd_sweep(
    file: &Path,
    jobs: Option<usize>,
    emit: Option<Emit>,
    script: Option<PathBuf>,
    eatc: Option<PathBuf>,
    runs_dir: &Path,
    dry_run: bool,
    no_build: bool,
) -> Result<()> {
    let root = workspace_root();
    // validation first: nothing runs on a bad sweep file
    let sw = spec::Sweep::load(file)?;
    let runs_dir = absolute(runs_dir)?;
    let sdir = sweep::sweep_dir(&runs_dir, &sw);
    if dry_run {
        print!("{}", sweep::plan_text(&sw, &runs_dir));
        return Ok(());
    }
    if let Some(Emit::Slurm) = emit {
        let eatc = match eatc {
            Some(e) => absolute(&e)?,
            None => default_eatc(&root),
        };
        sweep::record_spec(&sdir, &sw)?;
        let path = match script {
            Some(p) => p,
            None => sdir.join("slurm").join(format!("{}.sbatch", sw.name)),
        };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(&path, slurm::script(&sw, &sdir, &eatc, &root))
            .with_context(|| format!("writing {}", path.display()))?;
        println!(
            "wrote {} ({} array tasks, {} cpus each); submit with: sbatch {}",
            path.display(),
            sw.runs().len(),
            slurm::cpus(&sw),
            path.display()
        );
        return Ok(());
    }
    let eatc = match eatc {
        Some(e) => absolute(&e)?,
        None => {
            let exe = default_eatc(&root);
            if !no_build {
                let mut b = cargo();
                b.args(["build", "--release", "-p", "eatc"])
                    .current_dir(&root);
                run(b)?;
            }
            exe
        }
    };
    if !eatc.is_file() {
        bail!(
            "the eatc binary {} does not exist (build it or pass --eatc)",
            eatc.display()
        );
    }
    // default: as many runs as the cores hold at `threads` each
    let jobs = jobs
        .unwrap_or_else(|| {
            let cores = std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1);
            cores / sw.threads.max(1)
        })
        .max(1);
    let runner = sweep::ProcessRunner { exe: eatc };
    let res = sweep::execute(
        &sw,
        &runs_dir,
        &runner,
        &sweep::ExecOptions {
            jobs,
            progress: true,
        },
    )?;
    eprint!("{}", sweep::summary_text(&sw, &res));
    let failed = res.failed().len();
    if failed > 0 {
        bail!("{failed} run(s) of sweep {} failed (logs above)", sw.name);
    }
    eprintln!("report: cargo xtask report {}", sdir.display());
    Ok(())
}

/// The workspace's library crates (each is checked alone with
/// `--no-default-features` by `cargo xtask ci`, as `.ci/run` does).
const LIBRARY_CRATES: [&str; 9] = [
    "eatc-core",
    "eatc-tensor",
    "eatc-rl",
    "eatc-planner",
    "eatc-envgen",
    "eatc-baselines",
    "eatc-gridworld",
    "eatc-pusher",
    "eatc-arm",
];

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

fn run(mut cmd: Command) -> Result<()> {
    let shown = format!("{cmd:?}");
    eprintln!("$ {shown}");
    let status = cmd.status().with_context(|| format!("starting {shown}"))?;
    if !status.success() {
        bail!("{shown} failed with {status}");
    }
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Ci => {
            let mut fmt = cargo();
            fmt.args(["fmt", "--all", "--check"]);
            run(fmt)?;
            let mut clippy = cargo();
            clippy.args([
                "clippy",
                "--workspace",
                "--all-targets",
                "--",
                "-D",
                "warnings",
            ]);
            run(clippy)?;
            // every library crate builds alone without its default features
            for krate in LIBRARY_CRATES {
                let mut check = cargo();
                check.args(["check", "-p", krate, "--no-default-features"]);
                run(check)?;
            }
            let mut doc = cargo();
            doc.args(["doc", "--workspace", "--no-deps"])
                .env("RUSTDOCFLAGS", "-D warnings");
            run(doc)?;
            let mut test = cargo();
            test.args(["test", "--workspace"]);
            run(test)
        }
        Cmd::Sweep {
            file,
            jobs,
            emit,
            script,
            eatc,
            runs_dir,
            dry_run,
            no_build,
        } => cmd_sweep(
            &file, jobs, emit, script, eatc, &runs_dir, dry_run, no_build,
        ),
        Cmd::Archive {
            dir,
            out,
            spec,
            include_unfinished,
        } => {
            let out = out.unwrap_or_else(|| {
                workspace_root()
                    .join("docs/runs")
                    .join(report::dir_name(&dir))
            });
            let a = archive::archive(&dir, &out, spec.as_deref(), include_unfinished)?;
            for r in &a.runs {
                println!("archived {r}");
            }
            for r in &a.unfinished {
                println!("left out (unfinished; --include-unfinished adds it) {r}");
            }
            println!("wrote {} ({} runs)", out.display(), a.runs.len());
            Ok(())
        }
        Cmd::Report {
            dir,
            include_unfinished,
            out,
        } => {
            let files = report::generate(&dir, out.as_deref(), include_unfinished)?;
            for t in &files.tables {
                println!("## {}\n\n{}", t.title, t.markdown());
            }
            println!(
                "wrote {} ({} tables, {} figures as PNG and SVG; index README.md)",
                files.dir.display(),
                files.tables.len(),
                files.figures.len()
            );
            Ok(())
        }
        Cmd::Bench { name, list, args } => {
            if list || name.is_none() {
                for (n, _, _, what) in BENCHES {
                    println!("{n:12} {what}");
                }
                println!(
                    "{:12} every benchmark above, summary in target/bench/",
                    "all"
                );
                return Ok(());
            }
            let name = name.unwrap_or_default();
            if name == "all" {
                let root = workspace_root();
                let results = bench_all::run_all(BENCHES, || {
                    let mut c = cargo();
                    c.current_dir(&root);
                    c
                });
                let dir = root.join("target").join("bench");
                bench_all::write(&results, &root, &dir)?;
                print!("{}", bench_all::markdown(&results));
                println!(
                    "wrote {} and {}",
                    dir.join("summary.json").display(),
                    dir.join("summary.md").display()
                );
                let failed: Vec<_> = results
                    .iter()
                    .filter(|r| r.result.is_err())
                    .map(|r| r.name.as_str())
                    .collect();
                if !failed.is_empty() {
                    bail!("benchmarks failed: {}", failed.join(", "));
                }
                return Ok(());
            }
            let Some((_, pkg, example, _)) = BENCHES.iter().find(|b| b.0 == name) else {
                let names: Vec<_> = BENCHES.iter().map(|b| b.0).collect();
                bail!("unknown benchmark `{name}`; known: {}", names.join(", "));
            };
            let mut cmd = cargo();
            cmd.args([
                "run",
                "--release",
                "-q",
                "-p",
                pkg,
                "--example",
                example,
                "--",
            ])
            .args(&args);
            run(cmd)
        }
    }
}
