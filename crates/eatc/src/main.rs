//! The `eatc` binary: list, render and play the registered environments.
//!
//! `main.rs` holds only the command-line interface and the dispatch; the work
//! is in [`registry`] (environment names → constructors), [`draw`] (scenes →
//! PNG/SVG) and [`play`](mod@play) (the interactive terminal mode).
#![allow(
    clippy::print_stdout,
    reason = "a command-line tool prints its results"
)]

mod draw;
mod play;
mod registry;

use anyhow::{bail, Result};
use clap::{Args, Parser, Subcommand};
use eatc_core::{rng_from_seed, Overlay};
use registry::{EnvName, LoadedEnv, SplitArg};
use std::path::PathBuf;

/// EAT-C: environment-adversarial sub-task curriculum — environments, training
/// and evaluation tools.
#[derive(Debug, Parser)]
#[command(name = "eatc", version, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the registered environments with their spaces and suite sizes.
    Envs,
    /// Draw one state of an environment to an image file (.png or .svg):
    /// the grid, objects by colour and letter, the agent with its facing
    /// arrow and its 5x5 view, inventory and key-step progress in the caption.
    Render(RenderArgs),
    /// Play a gridworld task by hand in the terminal (arrows or w/a/s and D/e
    /// move, p picks up, d drops/places, r restarts, q quits); shows the grid,
    /// reward, inventory and key-step progress after every key.
    Play(PlayArgs),
}

/// Which environment and task.
#[derive(Debug, Args)]
struct EnvArgs {
    /// Registered environment name (see `eatc envs`).
    #[arg(long, value_parser = parse_env)]
    env: EnvName,
    /// Suite seed: every layout and task of the suite is generated from it
    /// (an unsigned 64-bit integer). It also seeds the moving animals.
    #[arg(long, default_value_t = 0, value_parser = parse_seed, allow_hyphen_values = true)]
    seed: u64,
    /// Which split of the suite.
    #[arg(long, value_enum, default_value = "train")]
    split: SplitArg,
    /// Environment (layout) index within the split.
    #[arg(long, default_value_t = 0)]
    index: usize,
    /// Task index within that environment.
    #[arg(long, default_value_t = 0)]
    task: usize,
}

#[derive(Debug, Args)]
struct RenderArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Output file; the extension (.png or .svg) selects the format.
    #[arg(long)]
    out: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 900)]
    width: u32,
    /// Random-policy steps to take before drawing (0: the start state).
    #[arg(long, default_value_t = 0)]
    steps: usize,
}

#[derive(Debug, Args)]
struct PlayArgs {
    #[command(flatten)]
    env: EnvArgs,
}

fn parse_env(s: &str) -> Result<EnvName, String> {
    s.parse()
}

fn parse_seed(s: &str) -> Result<u64, String> {
    s.trim().parse().map_err(|_| {
        format!(
            "seed must be an unsigned integer in 0..={}, got `{s}`",
            u64::MAX
        )
    })
}

fn envs() -> Result<()> {
    println!(
        "{:<22} {:>7} {:>8} {:>8} {:>13}  description",
        "name", "obs", "actions", "horizon", "train/test"
    );
    for name in EnvName::all() {
        let mut env = name.build(0)?;
        let spec = env.as_dyn().spec().clone();
        let actions = match spec.action.discrete_n() {
            Some(n) => format!("{n}"),
            None => format!("box {}", spec.action.flat_dim()),
        };
        println!(
            "{:<22} {:>7} {:>8} {:>8} {:>13}  {}",
            name.as_str(),
            spec.observation.flat_dim(),
            actions,
            spec.horizon,
            format!("{}/{}", spec.suite.train_envs, spec.suite.test_envs),
            name.description()
        );
    }
    Ok(())
}

fn render(args: &RenderArgs) -> Result<()> {
    draw::Format::of(&args.out)?;
    let mut loaded = args.env.env.build(args.env.seed)?;
    let env = loaded.as_dyn();
    let task = registry::task_ref(env, args.env.split, args.env.index, args.env.task)?;
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(args.env.seed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    env.reset(task, &mut rng, &mut obs);
    for _ in 0..args.steps {
        spec.action.sample(&mut rng, &mut act);
        let out = env.step(&act, &mut rng, &mut obs);
        if out.terminated || out.truncated {
            break;
        }
    }
    let scene = env.render(&Overlay::default());
    draw::save(&scene, &args.out, args.width)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

fn play(args: &PlayArgs) -> Result<()> {
    let mut loaded = args.env.env.build(args.env.seed)?;
    let task = registry::task_ref(
        loaded.as_dyn(),
        args.env.split,
        args.env.index,
        args.env.task,
    )?;
    match &mut loaded {
        LoadedEnv::Grid(env) => play::run(env, task, args.env.seed),
        #[allow(
            unreachable_patterns,
            reason = "other simulators join the registry later"
        )]
        _ => bail!("`eatc play` supports the gridworld environments only"),
    }
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Envs => envs(),
        Command::Render(a) => render(a),
        Command::Play(a) => play(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
