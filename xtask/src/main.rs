//! `cargo xtask`: the workspace's automation (CI, benchmarks, sweeps, reports).
//!
//! Benchmarks live next to the code they measure, as examples named
//! `bench_<name>` in the crate that owns the code; `cargo xtask bench <name>`
//! builds them in release mode and forwards the remaining arguments. Each
//! prints its figure as one JSON line, last (SPEC §8).
#![allow(clippy::print_stdout, reason = "xtask is a command-line tool")]

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use std::process::Command;

/// Benchmarks: (name, package, example, what it measures).
const BENCHES: &[(&str, &str, &str, &str)] = &[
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
    /// Run what CI runs, cheapest first: fmt, clippy, docs, tests.
    Ci,
    /// Run a benchmark (`cargo xtask bench --list` lists them); extra
    /// arguments go to the benchmark, e.g. `cargo xtask bench mlp-step --variant grid`.
    Bench {
        /// Benchmark name.
        name: Option<String>,
        /// List the benchmarks.
        #[arg(long)]
        list: bool,
        /// Arguments forwarded to the benchmark.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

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
            let mut doc = cargo();
            doc.args(["doc", "--workspace", "--no-deps"])
                .env("RUSTDOCFLAGS", "-D warnings");
            run(doc)?;
            let mut test = cargo();
            test.args(["test", "--workspace"]);
            run(test)
        }
        Cmd::Bench { name, list, args } => {
            if list || name.is_none() {
                for (n, _, _, what) in BENCHES {
                    println!("{n:12} {what}");
                }
                return Ok(());
            }
            let name = name.unwrap_or_default();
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
