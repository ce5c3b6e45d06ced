//! The `eatc` binary: list, render and play the registered environments.
//!
//! `main.rs` holds only the command-line interface and the dispatch; the work
//! is in [`registry`] (environment names → constructors), [`draw`] (scenes →
//! PNG/SVG) and [`play`](mod@play) (the interactive terminal mode).
#![allow(
    clippy::print_stdout,
    reason = "a command-line tool prints its results"
)]

mod config;
mod draw;
mod overrides;
mod play;
mod registry;
mod resume;
mod run_dir;
mod tensorboard;
mod train;
mod wiring;

use anyhow::{bail, Context, Result};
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
    /// With `--out FILE.gif`, animate the start state and each of `--steps`
    /// random-policy steps (one frame per step). With a run folder, draw its
    /// last training episode's sub-goal tree, or with `--episode N --out
    /// FILE.gif` animate the trained agent's test episode N.
    Render(RenderArgs),
    /// Train EAT-C or an ablation on a registered environment. Writes the
    /// resolved config, metrics (JSON lines and CSV) at every evaluation
    /// point and learner statistics every `trainer.log_every` steps (JSON
    /// lines, TensorBoard), checkpoints and a final summary into the run
    /// folder; a killed
    /// run continues with `--resume RUN_DIR`. Config layers: the preset's
    /// defaults, then `--config FILE` (TOML), then `--set key=value`
    /// (e.g. `--set trainer.depth=3 --set sac.lr=1e-3`), then the flags.
    Train(TrainArgs),
    /// Evaluate a run folder's latest checkpoint with the test protocol
    /// (held-out environments and training environments with new tasks);
    /// prints the report as JSON.
    Eval(EvalArgs),
    /// Kinematics tools for any serial-chain URDF: forward kinematics of the
    /// tip, and position IK (clarabel differential-IK iterations).
    #[command(subcommand)]
    Arm(ArmCommand),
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
    env: Option<EnvName>,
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
    /// A run folder: draw the sub-goal tree of its last checkpointed episode
    /// over that episode's environment (every layer, or `--layer K`) instead
    /// of a fresh `--env` state.
    #[arg(conflicts_with = "env")]
    run: Option<PathBuf>,
    /// With a run folder: the tree layer to draw (default: all layers).
    #[arg(long, requires = "run")]
    layer: Option<usize>,
    /// With a run folder and `--out FILE.gif`: animate test episode N of
    /// the trained agent (the test protocol's episode N on the held-out
    /// environments, deterministic): the agent, the sub-goal tree and the
    /// sub-goal it pursues, one frame per step. With `--out FILE.jsonl`:
    /// the same frames as data, one JSON object per line (step, return,
    /// phases, the sub-goal pursued, the achieved goal and its distance to
    /// the phase's target), nothing drawn.
    #[arg(long, requires = "run", conflicts_with = "layer")]
    episode: Option<usize>,
    #[command(flatten)]
    env: EnvArgs,
    /// Output file; the extension (.png, .svg, .gif, or .jsonl for a test
    /// episode's trace) selects the format.
    #[arg(long)]
    out: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 900)]
    width: u32,
    /// Random-policy steps to take before drawing (0: the start state).
    #[arg(long, default_value_t = 0)]
    steps: usize,
    /// With `--episode`: record it with a config key changed, `key=value`
    /// as for `eval --set` (repeatable); nothing is written to the run folder.
    #[arg(long, value_name = "KEY=VALUE", requires = "episode")]
    set: Vec<String>,
}

#[derive(Debug, Args)]
struct TrainArgs {
    /// Registered environment name (see `eatc envs`); required unless --resume.
    #[arg(long, value_parser = parse_env)]
    env: Option<EnvName>,
    /// Method (see the README's "Methods"); one of `Method::ALL`.
    #[arg(long, value_parser = parse_method, help = method_help())]
    method: Option<eatc_baselines::Method>,
    /// Size preset: smoke (seconds), small (minutes), medium (1M steps, about 20 minutes a run), paper (the paper's budgets).
    #[arg(long, value_enum, default_value = "small")]
    preset: config::Preset,
    /// A TOML file of config overrides (sections as in a run's config.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override one config key, e.g. `--set trainer.depth=3`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// The run's seed (drives every RNG of the run).
    #[arg(long, value_parser = parse_seed)]
    seed: Option<u64>,
    /// Learner threads (1: deterministic run to run).
    #[arg(long)]
    threads: Option<usize>,
    /// Run folder (default runs/<env>/<method>/seed-<seed>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the killed or unfinished run in this folder from its checkpoint.
    #[arg(long, conflicts_with_all = ["env", "method", "config", "set", "seed", "out", "force"])]
    resume: Option<PathBuf>,
    /// Overwrite an existing run folder.
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, Subcommand)]
enum ArmCommand {
    /// Print the tip pose for joint values as JSON (`position` xyz in metres,
    /// `quaternion` xyzw).
    Fk {
        /// The URDF file (any serial chain: revolute, continuous, prismatic, fixed joints).
        #[arg(long)]
        urdf: PathBuf,
        /// Tip link (default: the chain's last link).
        #[arg(long)]
        tip: Option<String>,
        /// Joint values in radians (metres for prismatic joints), e.g. '[0,0.3,0,-1.5,0,1.8,0.8]'.
        #[arg(long, allow_hyphen_values = true)]
        joints: String,
    },
    /// Solve position IK for a tip position and print the joints and the
    /// residual as JSON.
    Ik {
        /// The URDF file.
        #[arg(long)]
        urdf: PathBuf,
        /// Tip link (default: the chain's last link).
        #[arg(long)]
        tip: Option<String>,
        /// Target position `x,y,z` in metres (robot base frame).
        #[arg(long, allow_hyphen_values = true)]
        target: String,
    },
}

#[derive(Debug, Args)]
struct EvalArgs {
    /// The run folder.
    run: PathBuf,
    /// Tasks per split (default: the run's trainer.eval_tasks).
    #[arg(long)]
    episodes: Option<usize>,
    /// Test with a sub-goal tree of this depth instead of the run's
    /// `trainer.depth` (methods with a planner only). `--depth 0` is the
    /// flat protocol: the agent is given each phase's goal directly, as SAC
    /// is — it separates what the agent learnt from what the sub-goals add.
    #[arg(long)]
    depth: Option<usize>,
    /// Where the test tree comes from: `planner` (its mean, the paper's
    /// protocol; default), `bisect` (geometric midpoints: the untrained
    /// planner's tree, to compare a trained planner with its prior on the
    /// same agent) or `cheaper` (at each midpoint the planner's mean or the
    /// geometric midpoint, whichever its cost model prices lower); methods
    /// with a planner only.
    #[arg(long, value_parser = parse_test_tree)]
    tree: Option<eatc_core::trainer::TestTree>,
    /// How the agent acts: `mean` (its deterministic action, the paper's
    /// protocol; default) or `sample` (sampled as in training, nothing
    /// stored: a diagnostic of what the stochastic policy solves where its
    /// mean stalls). Methods evaluated by the EAT-C trainer's test protocol
    /// only (not hrl, ecological or poet).
    #[arg(long, value_parser = parse_test_actions)]
    actions: Option<eatc_core::trainer::TestActions>,
    /// Evaluate with a config key changed, `key=value` as for `train --set`
    /// (repeatable), applied over the run's `config.toml`, e.g.
    /// `--set trainer.subgoal_phases=[]` (a test tree in no phase) or
    /// `--set pusher.observe_pursued_goal=false`. Nothing is written to the
    /// run folder. A key that changes a network's shape fails when the
    /// checkpoint is loaded.
    #[arg(long, value_name = "KEY=VALUE")]
    set: Vec<String>,
}

fn parse_test_actions(s: &str) -> Result<eatc_core::trainer::TestActions, String> {
    use eatc_core::trainer::TestActions;
    [TestActions::Mean, TestActions::Sample]
        .into_iter()
        .find(|t| t.name() == s)
        .ok_or_else(|| format!("unknown test actions `{s}`: `mean` or `sample`"))
}

fn parse_test_tree(s: &str) -> Result<eatc_core::trainer::TestTree, String> {
    use eatc_core::trainer::TestTree;
    [TestTree::Planner, TestTree::Bisect, TestTree::Cheaper]
        .into_iter()
        .find(|t| t.name() == s)
        .ok_or_else(|| format!("unknown test tree `{s}`: `planner`, `bisect` or `cheaper`"))
}

#[derive(Debug, Args)]
struct PlayArgs {
    #[command(flatten)]
    env: EnvArgs,
}

fn parse_env(s: &str) -> Result<EnvName, String> {
    s.parse()
}

fn parse_method(s: &str) -> Result<eatc_baselines::Method, String> {
    s.parse()
}

/// `--method`'s help: every name of `Method::ALL` (the list `xtask` reads too).
fn method_help() -> String {
    let names: Vec<&str> = eatc_baselines::Method::ALL
        .iter()
        .map(|m| m.name())
        .collect();
    format!(
        "Method: {} (default: the config's trainer.method, eatc)",
        names.join(", ")
    )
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

fn required_env(args: &EnvArgs) -> Result<EnvName> {
    args.env.ok_or_else(|| {
        anyhow::anyhow!(
            "--env is required; known environments: {}",
            EnvName::known()
        )
    })
}

fn render_run(args: &RenderArgs, run: &std::path::Path) -> Result<()> {
    let dir = run_dir::RunDir::open(run)?;
    let cfg = resume::read_config(&dir)?;
    let ck = dir
        .checkpoint()
        .ok_or_else(|| anyhow::anyhow!("{} has no complete checkpoint", run.display()))?;
    let path = ck.join("trainer.json");
    let state: eatc_core::trainer::TrainerState =
        serde_json::from_str(&std::fs::read_to_string(&path)?)
            .map_err(|e| anyhow::anyhow!("checkpoint file {} is corrupt: {e}", path.display()))?;
    let Some(task) = state.last_task else {
        bail!("{}: the run has not finished an episode yet", run.display());
    };
    let name: EnvName = cfg
        .run
        .env
        .parse()
        .map_err(|e: String| anyhow::anyhow!(e))?;
    let mut loaded = name.build_from(&cfg)?;
    let env = loaded.as_dyn();
    let mut rng = rng_from_seed(cfg.run.seed);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(task, &mut rng, &mut obs);
    let layers: Vec<usize> = match args.layer {
        Some(k) if k < state.last_tree.len() => vec![k],
        Some(k) => bail!(
            "layer {k} does not exist; the tree has layers 0..={}",
            state.last_tree.len().saturating_sub(1)
        ),
        None => (0..state.last_tree.len()).collect(),
    };
    // the generator's changes: draw the layout as the last drawn layer left
    // it, with E_0's obstacles outlined (paper Fig. 5/9)
    let after = layers
        .last()
        .and_then(|k| state.last_theta.get(*k).cloned().flatten());
    // A layer's θ was checked feasible from its sub-task's start state; from
    // the task's own start (where the scene is drawn) it may not be (say, an
    // obstacle moved onto a cell the agent had already left). Then only E_0
    // is drawn, and the message says why.
    let mut unfit = None;
    let previous_params = match (&after, &state.last_theta0) {
        (Some(theta), Some(theta0)) if theta != theta0 => {
            if env.set_params(theta) == eatc_core::Perturbation::RevertedInfeasible {
                unfit = layers.last().copied();
                None
            } else {
                Some(theta0.clone())
            }
        }
        _ => None,
    };
    let changed = previous_params.is_some();
    let moved = match (&after, &previous_params) {
        (Some(a), Some(b)) => a.iter().zip(b).filter(|(x, y)| x != y).count(),
        _ => 0,
    };
    let overlay = Overlay {
        paths: layers.iter().map(|k| state.last_tree[*k].clone()).collect(),
        previous_params,
    };
    let mut scene = env.render(&overlay);
    scene.caption = format!(
        "{}\nlast training episode {} | layers {:?}{}",
        scene.caption,
        state.episodes,
        layers,
        if changed {
            " | outlined: E_0 obstacles the generator moved"
        } else {
            ""
        }
    );
    draw::save(&scene, &args.out, args.width)?;
    if changed {
        println!(
            "wrote {} (the generator changed {moved} environment parameters in layer {}; E_0 outlined)",
            args.out.display(),
            layers.last().copied().unwrap_or(0)
        );
    } else if let Some(k) = unfit {
        println!(
            "wrote {} (the generator changed layer {k}'s environment, but that layout is \
             infeasible from the task's start state, where the scene is drawn: E_0 shown)",
            args.out.display()
        );
    } else {
        println!(
            "wrote {} (no generator changes recorded)",
            args.out.display()
        );
    }
    Ok(())
}

/// Run test episode `episode` of the run folder `run` through the test
/// protocol, collecting its frames into `frames`.
fn record_episode(
    run: &std::path::Path,
    episode: usize,
    sets: &[String],
    frames: wiring::Recording<'_>,
) -> Result<eatc_core::trainer::EvalEpisode> {
    let dir = run_dir::RunDir::open(run)?;
    let cfg = config_with_sets(&dir, sets)?;
    let job = wiring::Job::Record {
        dir: &dir,
        episode,
        frames,
    };
    let wiring::Outcome::Recorded(ep) = wiring::run(&cfg, job)? else {
        unreachable!("a recording job")
    };
    Ok(ep)
}

/// What `render --episode` prints once it wrote `frames` frames of `ep`.
fn wrote_episode(
    args: &RenderArgs,
    frames: usize,
    episode: usize,
    ep: &eatc_core::trainer::EvalEpisode,
) {
    println!(
        "wrote {} ({frames} frames; test episode {episode}: {}, {} steps, return {:.2})",
        args.out.display(),
        if ep.success { "solved" } else { "not solved" },
        ep.steps,
        ep.ret
    );
}

/// Animate the trained agent's test episode `episode` of the run folder `run`.
fn render_episode(args: &RenderArgs, run: &std::path::Path, episode: usize) -> Result<()> {
    let mut frames = Vec::new();
    let ep = record_episode(
        run,
        episode,
        &args.set,
        wiring::Recording::Scenes(&mut frames),
    )?;
    draw::save_gif(&frames, &args.out, args.width, 150)?;
    wrote_episode(args, frames.len(), episode, &ep);
    Ok(())
}

/// Write the trained agent's test episode `episode` of the run folder `run`
/// as one JSON line per frame ([`wiring::TraceRow`]).
fn trace_episode(args: &RenderArgs, run: &std::path::Path, episode: usize) -> Result<()> {
    let mut rows = Vec::new();
    let ep = record_episode(run, episode, &args.set, wiring::Recording::Trace(&mut rows))?;
    let mut text = String::new();
    for r in &rows {
        text.push_str(&serde_json::to_string(r).context("serialising a trace row")?);
        text.push('\n');
    }
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    wrote_episode(args, rows.len(), episode, &ep);
    Ok(())
}

/// `path` names a trace (`.jsonl`), not an image.
fn is_trace(path: &std::path::Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("jsonl"))
}

fn render(args: &RenderArgs) -> Result<()> {
    if is_trace(&args.out) {
        return match (&args.run, args.episode) {
            (Some(run), Some(n)) => trace_episode(args, run, n),
            _ => bail!(
                "--out {}: a .jsonl trace records a trained agent's test episode: give a run \
                 folder and `--episode N`",
                args.out.display()
            ),
        };
    }
    draw::Format::of(&args.out)?;
    if args.width > draw::MAX_WIDTH {
        bail!("--width {}: at most {} pixels", args.width, draw::MAX_WIDTH);
    }
    if let Some(run) = &args.run {
        let gif = draw::Format::of(&args.out)? == draw::Format::Gif;
        return match (args.episode, gif) {
            (Some(n), true) => render_episode(args, run, n),
            (Some(_), false) => bail!(
                "--episode animates a test episode: give an --out FILE.gif (not {})",
                args.out.display()
            ),
            (None, true) => bail!(
                "animating a run folder needs the test episode: `--episode N` (0 is the first); \
                 a .png/.svg draws the last training episode's tree"
            ),
            (None, false) => render_run(args, run),
        };
    }
    let mut loaded = required_env(&args.env)?.build(args.env.seed)?;
    let env = loaded.as_dyn();
    let task = registry::task_ref(env, args.env.split, args.env.index, args.env.task)?;
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(args.env.seed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    env.reset(task, &mut rng, &mut obs);
    // a .gif animates every step: the start state, then one frame per step
    let animate = draw::Format::of(&args.out)? == draw::Format::Gif;
    let mut frames = Vec::new();
    let frame = |env: &dyn registry::RenderEnv, step: usize, ret: f32| {
        let mut scene = env.render(&Overlay::default());
        scene.caption = format!("{}\nstep {step}  return {ret:.2}", scene.caption);
        scene
    };
    if animate {
        frames.push(frame(&*env, 0, 0.0));
    }
    let mut ret = 0.0;
    for t in 0..args.steps {
        spec.action.sample(&mut rng, &mut act);
        let out = env.step(&act, &mut rng, &mut obs);
        ret += out.reward;
        if animate {
            frames.push(frame(&*env, t + 1, ret));
        }
        if out.terminated || out.truncated {
            break;
        }
    }
    if animate {
        draw::save_gif(&frames, &args.out, args.width, 150)?;
        println!("wrote {} ({} frames)", args.out.display(), frames.len());
        return Ok(());
    }
    let scene = env.render(&Overlay::default());
    draw::save(&scene, &args.out, args.width)?;
    println!("wrote {}", args.out.display());
    Ok(())
}

fn play(args: &PlayArgs) -> Result<()> {
    let mut loaded = required_env(&args.env)?.build(args.env.seed)?;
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

/// The git revision this binary was built from (`build.rs`), `-dirty` when
/// tracked files differed from it, or `unknown` outside a git checkout.
fn git_revision() -> &'static str {
    env!("EATC_GIT_REVISION")
}

fn train_cmd(args: &TrainArgs) -> Result<()> {
    let (cfg, dir, resume) = if let Some(path) = &args.resume {
        let dir = run_dir::RunDir::open_locked(path)?;
        let mut cfg = resume::read_config(&dir)?;
        if let Some(t) = args.threads {
            cfg.set_threads(t);
        }
        cfg.validate()
            .with_context(|| format!("{}", dir.file("config.toml").display()))?;
        let ck = dir.checkpoint().ok_or_else(|| {
            anyhow::anyhow!(
                "{} has no complete checkpoint to resume from",
                dir.path().display()
            )
        })?;
        resume::check_config(&ck, &cfg, &dir.file("config.toml"))?;
        let ls = resume::loop_state(&ck)?;
        if let Some(steps) = resume::finished(&dir, &ls, &cfg) {
            println!(
                "{} is finished ({steps} env steps of trainer.total_env_steps = {}); nothing to do. \
                 To train longer, raise trainer.total_env_steps in {} and resume again.",
                dir.path().display(),
                cfg.trainer.total_env_steps,
                dir.file("config.toml").display()
            );
            return Ok(());
        }
        (cfg, dir, true)
    } else {
        let Some(env) = args.env else {
            bail!(
                "--env is required (or --resume RUN_DIR); known environments: {}",
                EnvName::known()
            );
        };
        let base = config::RunConfig::preset_for_env(args.preset, env.as_str());
        let mut cfg = overrides::resolve(&base, args.config.as_deref(), &args.set)?;
        cfg.run.env = env.as_str().to_string();
        if let Some(m) = args.method {
            cfg.trainer.set_method(m);
        }
        if let Some(s) = args.seed {
            cfg.run.seed = s;
        }
        if let Some(t) = args.threads {
            cfg.set_threads(t);
        } else {
            let t = cfg.run.threads;
            cfg.set_threads(t);
        }
        cfg.validate()?;
        let out = args.out.clone().unwrap_or_else(|| {
            PathBuf::from("runs")
                .join(env.as_str())
                .join(cfg.trainer.method().name())
                .join(format!("seed-{}", cfg.run.seed))
        });
        // checked and locked now; cleared and written only when the run
        // starts (`train::run`), after every component was built
        let dir = run_dir::RunDir::create(&out, args.force)?;
        dir.stage("config.toml", toml::to_string(&cfg)?)?;
        let meta = serde_json::json!({
            "eatc_version": env!("CARGO_PKG_VERSION"),
            "git_revision": git_revision(),
            "env": cfg.run.env,
            "method": cfg.trainer.method().name(),
            "preset": cfg.run.preset.name(),
            "seed": cfg.run.seed,
            "threads": cfg.run.threads,
            "command": std::env::args().collect::<Vec<_>>(),
        });
        dir.stage("meta.json", serde_json::to_string_pretty(&meta)?)?;
        (cfg, dir, false)
    };
    dir.set_config_snapshot(toml::to_string(&cfg)?);
    install_stop_handler()?;
    let job = wiring::Job::Train {
        dir: &dir,
        resume,
        quiet: args.quiet,
    };
    let wiring::Outcome::Trained(summary) = wiring::run(&cfg, job)? else {
        unreachable!("a training job")
    };
    println!(
        "{} {} seed {}: {} env steps in {:.1} s; success on new environments {:.2} (key steps {:.2}), on training environments with new tasks {:.2} (key steps {:.2}); results in {}",
        cfg.run.env,
        cfg.trainer.method(),
        cfg.run.seed,
        summary.env_steps,
        summary.wall_time,
        summary.eval.heldout_env.success_rate,
        summary.eval.heldout_env.mean_progress,
        summary.eval.heldout_task.success_rate,
        summary.eval.heldout_task.mean_progress,
        dir.path().display()
    );
    Ok(())
}

/// SIGINT (Ctrl-C) and SIGTERM ask the training loop to save a checkpoint
/// at its next safe point and stop (exit code 130); a second one ends the
/// process at once (exit code 130, no checkpoint).
fn install_stop_handler() -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = train::stop_flag();
    for sig in [SIGINT, SIGTERM] {
        // the conditional shutdown is registered first: it fires only when
        // the flag is already set, i.e. on the second signal
        signal_hook::flag::register_conditional_shutdown(sig, 130, std::sync::Arc::clone(flag))
            .context("installing the signal handler")?;
        signal_hook::flag::register(sig, std::sync::Arc::clone(flag))
            .context("installing the signal handler")?;
    }
    Ok(())
}

/// The run folder's config with the evaluation's `--set key=value`
/// overrides applied (nothing is written back). The `run` section is the
/// folder's identity and cannot be set.
fn config_with_sets(dir: &run_dir::RunDir, sets: &[String]) -> Result<config::RunConfig> {
    let cfg = resume::read_config(dir)?;
    if sets.is_empty() {
        return Ok(cfg);
    }
    if let Some(s) = sets.iter().find(|s| s.trim_start().starts_with("run.")) {
        bail!(
            "--set {s}: the `run` section (environment, seed, preset, threads) is the run \
             folder's own and cannot change at evaluation"
        );
    }
    let cfg = overrides::resolve(&cfg, None, sets)?;
    cfg.validate()
        .with_context(|| format!("--set over {}", dir.file("config.toml").display()))?;
    Ok(cfg)
}

fn eval_cmd(args: &EvalArgs) -> Result<()> {
    let dir = run_dir::RunDir::open(&args.run)?;
    let mut cfg = config_with_sets(&dir, &args.set)?;
    let tasks = args.episodes.unwrap_or(cfg.trainer.eval_tasks);
    if tasks == 0 {
        bail!(
            "{}: 0 evaluation tasks (at least 1 per split)",
            if args.episodes.is_some() {
                "--episodes 0".to_string()
            } else {
                format!(
                    "{}: trainer.eval_tasks = 0",
                    dir.file("config.toml").display()
                )
            }
        );
    }
    if let Some(depth) = args.depth {
        if !cfg.trainer.components.planner {
            anyhow::bail!(
                "--depth {depth}: method `{}` of {} has no planner to build a tree with",
                cfg.trainer.method(),
                args.run.display()
            );
        }
        cfg.trainer.depth = depth;
        cfg.trainer
            .validate()
            .map_err(|e| anyhow::anyhow!("--depth {depth}: {e}"))?;
    }
    if let Some(tree) = args.tree {
        if !cfg.trainer.components.planner {
            anyhow::bail!(
                "--tree {}: method `{}` of {} has no planner to build a tree with",
                tree.name(),
                cfg.trainer.method(),
                args.run.display()
            );
        }
        cfg.trainer.test_tree = tree;
    }
    if let Some(actions) = args.actions {
        let method = cfg.trainer.method();
        if method.own_protocol() {
            anyhow::bail!(
                "--actions {}: method `{method}` of {} evaluates with its own protocol, \
                 which always takes the deterministic action",
                actions.name(),
                args.run.display()
            );
        }
        cfg.trainer.test_actions = actions;
    }
    let wiring::Outcome::Evaluated(report) =
        wiring::run(&cfg, wiring::Job::Eval { dir: &dir, tasks })?
    else {
        unreachable!("an evaluation job")
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

fn arm_cmd(cmd: &ArmCommand) -> Result<()> {
    match cmd {
        ArmCommand::Fk { urdf, tip, joints } => {
            let q = eatc_arm::cli::parse_joints(joints)?;
            println!("{}", eatc_arm::cli::fk_json(urdf, tip.as_deref(), &q)?);
        }
        ArmCommand::Ik { urdf, tip, target } => {
            let t = eatc_arm::cli::parse_target(target)?;
            let text = eatc_arm::cli::ik_json(urdf, tip.as_deref(), t)?;
            println!("{text}");
            // an answer that misses the target is printed (it says how close
            // IK got) but is a failure
            let v: serde_json::Value = serde_json::from_str(&text)?;
            if v["converged"] != serde_json::Value::Bool(true) {
                bail!(
                    "IK did not reach the target {t:?}: the closest tip position found, {}, is {} m \
                     away after {} attempts; the target may be out of the arm's reach",
                    v["position"],
                    v["residual"],
                    v["attempts"]
                );
            }
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("EATC_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Envs => envs(),
        Command::Train(a) => train_cmd(a),
        Command::Eval(a) => eval_cmd(a),
        Command::Arm(c) => arm_cmd(c),
        Command::Render(a) => render(a),
        Command::Play(a) => play(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if e.is::<train::Interrupted>() => {
            eprintln!("{e}");
            std::process::ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
