//! Wiring: the only place that names concrete simulators and learners. Builds
//! the environment, agent, planner and generator for a run and hands them to
//! the generic trainer.

use crate::config::RunConfig;
use crate::registry::EnvName;
use crate::run_dir::RunDir;
use crate::train::{self, LoopState, Summary};
use anyhow::{anyhow, bail, Context, Result};
use eatc_baselines::alp_gmm::AlpGmm;
use eatc_baselines::ecological::Ecological;
use eatc_baselines::hrl::Hrl;
use eatc_baselines::poet::{Poet, PoetMutation};
use eatc_baselines::vds::Vds;
use eatc_baselines::Method;
use eatc_core::trainer::{
    agent_input_dim, EvalEpisode, EvalReport, InputLayout, Strategy, Trainer,
};
use eatc_core::{
    Agent, Env, EnvGenerator, EnvParams, Overlay, Persist, Perturbable, Render, Restore, Scene,
    Split,
};
use eatc_envgen::AdversarialGenerator;
use eatc_planner::PathPlanner;
use eatc_rl::{DiscreteSac, Sac};

/// What to do with the built trainer.
pub enum Job<'a> {
    /// Train into `dir` (resuming from its checkpoint when `resume`).
    Train {
        /// The run folder.
        dir: &'a RunDir,
        /// Continue from the folder's checkpoint.
        resume: bool,
        /// No progress bar.
        quiet: bool,
    },
    /// Load the checkpoint at `dir` and evaluate on `tasks` tasks per split.
    Eval {
        /// The run folder.
        dir: &'a RunDir,
        /// Tasks per split.
        tasks: usize,
    },
    /// Load the checkpoint at `dir` and record test episode `episode` of the
    /// held-out environments (the test protocol's episode of that index at
    /// `trainer.eval_tasks` tasks): one entry per frame into `frames`.
    Record {
        /// The run folder.
        dir: &'a RunDir,
        /// The test episode's index.
        episode: usize,
        /// The frames: the start state, then one per environment step.
        frames: Recording<'a>,
    },
}

/// What [`Job::Record`] collects at every frame of the test episode.
pub enum Recording<'a> {
    /// The scene drawn (for an animation).
    Scenes(&'a mut Vec<Scene>),
    /// The frame as data ([`TraceRow`]), nothing drawn.
    Trace(&'a mut Vec<TraceRow>),
}

/// One frame of a recorded test episode as data: what `eatc render RUN
/// --episode N --out FILE.jsonl` writes, one JSON object per line.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TraceRow {
    /// Environment steps so far (0: the start state).
    pub step: usize,
    /// Environment return so far (without sub-goal rewards).
    pub ret: f32,
    /// The environment's phase: key steps completed.
    pub env_phase: usize,
    /// The phase of the sub-goal the agent pursues.
    pub phase: usize,
    /// That sub-goal is the phase's target (the key step).
    pub target: bool,
    /// The sub-goal pursued, in goal-space units (a phase target where the
    /// environment has it at this frame).
    pub goal: Vec<f32>,
    /// The achieved goal ([`eatc_core::GoalEnv::achieved_goal`]: the pusher's
    /// end effector in phase 0 and its object afterwards).
    pub achieved: Vec<f32>,
    /// The current phase's target where the environment has it at this
    /// frame ([`eatc_core::GoalEnv::track_target`]); zeros once the task is
    /// solved.
    pub phase_target: Vec<f32>,
    /// [`TraceRow::achieved`]'s distance to [`TraceRow::phase_target`]
    /// ([`eatc_core::GoalEnv::goal_distance`]); 0 once the task is solved.
    pub target_distance: f32,
    /// The environment's observation ([`eatc_core::Env::observe`]; the
    /// sub-goal the agent is given is [`TraceRow::goal`]).
    pub obs: Vec<f32>,
}

/// The result of a job.
pub enum Outcome {
    /// A finished training run.
    Trained(Summary),
    /// An evaluation.
    Evaluated(EvalReport),
    /// A recorded test episode.
    Recorded(EvalEpisode),
}

/// Build everything for `cfg` and run `job`.
pub fn run(cfg: &RunConfig, job: Job<'_>) -> Result<Outcome> {
    let cfg = &population_memory(cfg);
    let name: EnvName = cfg.run.env.parse().map_err(|e: String| anyhow!(e))?;
    let mut rng = eatc_core::rng_from_seed(cfg.run.seed ^ 0xb01d_0000_0000_0001);
    match name {
        EnvName::GridworldHunting | EnvName::GridworldScavenging | EnvName::GridworldSalad => {
            let kind = name.grid_kind().expect("a gridworld name");
            let env = eatc_gridworld::GridEnv::new(kind, cfg.gridworld.clone())?;
            let sac_cfg = cfg.discrete_sac.clone();
            if let Some(g) = &sac_cfg.grid_net {
                // the view encoder reads the egocentric one-hot view; the rest
                // (inventory, facing, progress, sub-goal features) goes to the
                // inventory encoder
                if g.view_dim != eatc_gridworld::VIEW_LEN {
                    bail!(
                        "discrete_sac.grid_net.view_dim = {}: the gridworld's view has {} values",
                        g.view_dim,
                        eatc_gridworld::VIEW_LEN
                    );
                }
            }
            let n = env
                .spec()
                .action
                .discrete_n()
                .expect("discrete gridworld actions");
            let input = InputLayout::of_config(&env, &cfg.trainer).dim();
            let make = move |rng: &mut eatc_core::Rng| {
                DiscreteSac::new(sac_cfg.clone(), input, n, 0, rng)
                    .map_err(|e| agent_error("discrete_sac", "the discrete SAC agent", &e))
            };
            go(env, make, cfg, &mut rng, job)
        }
        EnvName::Pusher => continuous(
            eatc_pusher::PusherEnv::new(cfg.pusher.clone())?,
            cfg,
            &mut rng,
            job,
        ),
        EnvName::Arm => continuous(eatc_arm::ArmEnv::new(cfg.arm.clone())?, cfg, &mut rng, job),
    }
}

/// POET keeps a population of agents, each with its replay buffer: their
/// capacity is capped at `POET_REPLAY_CAPACITY` so that `poet.max_active`
/// agents fit in memory on one machine (docs/baselines/poet.md).
fn population_memory(cfg: &RunConfig) -> RunConfig {
    const POET_REPLAY_CAPACITY: usize = 200_000;
    let mut cfg = cfg.clone();
    if cfg.trainer.method() == Method::Poet {
        for cap in [
            &mut cfg.sac.buffer_capacity,
            &mut cfg.discrete_sac.buffer_capacity,
        ] {
            if *cap > POET_REPLAY_CAPACITY {
                tracing::info!(
                    from = *cap,
                    to = POET_REPLAY_CAPACITY,
                    "poet: replay capacity per agent capped"
                );
                *cap = POET_REPLAY_CAPACITY;
            }
        }
    }
    cfg
}

/// The message of an error building an agent: a replay buffer too large
/// for memory names its config key (`sac.buffer_capacity = …`).
fn agent_error(section: &str, what: &str, e: &eatc_rl::RlError) -> String {
    match e {
        eatc_rl::RlError::ReplayTooLarge { .. } => format!("{section}.{e}"),
        _ => format!("building {what}: {e}"),
    }
}

/// A continuous-action environment: SAC agent.
fn continuous<E: Perturbable + Restore + EnvParams + Render + 'static>(
    env: E,
    cfg: &RunConfig,
    rng: &mut eatc_core::Rng,
    job: Job<'_>,
) -> Result<Outcome> {
    let action = env.spec().action.clone();
    let input = InputLayout::of_config(&env, &cfg.trainer).dim();
    let sac = cfg.sac.clone();
    let make = move |rng: &mut eatc_core::Rng| {
        Sac::new(sac.clone(), input, &action, 0, rng)
            .map_err(|e| agent_error("sac", "the SAC agent", &e))
    };
    go(env, make, cfg, rng, job)
}

/// The EAT-C planner for `env`'s goal space and context.
fn path_planner<E: Env + ?Sized>(
    env: &E,
    cfg: &RunConfig,
    rng: &mut eatc_core::Rng,
) -> Result<PathPlanner> {
    let spec = env.spec();
    Ok(PathPlanner::new(
        cfg.planner.clone(),
        &spec.goal,
        spec.context_dim,
        spec.goal_tolerance,
        rng,
    )?)
}

/// The trainer with the EAT-C planner and adversarial generator; the
/// components in `tcfg` decide which of them run (a flat method runs neither).
fn flat_trainer<E, A>(
    env: E,
    agent: A,
    cfg: &RunConfig,
    rng: &mut eatc_core::Rng,
    tcfg: eatc_core::trainer::TrainerConfig,
    seed: u64,
) -> Result<Trainer<E, A, PathPlanner, AdversarialGenerator>>
where
    E: Perturbable + Restore,
    A: Agent,
{
    let planner = path_planner(&env, cfg, rng)?;
    let generator = AdversarialGenerator::for_env(cfg.envgen.clone(), &env, rng)?;
    Ok(Trainer::new(env, agent, planner, generator, tcfg, seed))
}

/// Build the method's strategy around `env` and agents from `make_agent`, then run `job`.
fn go<E, A>(
    env: E,
    mut make_agent: impl FnMut(&mut eatc_core::Rng) -> std::result::Result<A, String> + 'static,
    cfg: &RunConfig,
    rng: &mut eatc_core::Rng,
    job: Job<'_>,
) -> Result<Outcome>
where
    E: Perturbable + Restore + EnvParams + Render + 'static,
    A: Agent + Persist + 'static,
{
    let method = cfg.trainer.method();
    let seed = cfg.run.seed;
    // the settings with the method's components
    let tcfg = cfg.trainer.config().clone();
    tcfg.validate_for_env(&env.spec().name, env.phases())
        .map_err(|e| anyhow!(e))?;
    if tcfg.generator_policy == eatc_core::trainer::GeneratorPolicy::Scripted
        && !env.has_scripted_proposal()
    {
        bail!(
            "trainer.generator_policy = \"scripted\": the {} environment has no scripted \
             adversary (the pusher has one); use \"learned\"",
            env.spec().name
        );
    }
    let agent = make_agent(rng).map_err(|e| anyhow!(e))?;
    if let Job::Record {
        dir,
        episode,
        frames,
    } = job
    {
        // the test protocol needs the agent, planner and the trainer's state
        // only: a teacher's checkpoint is not loaded, and the generator's
        // type only has to read its own files
        let ck = dir.checkpoint().ok_or_else(|| {
            anyhow!(
                "{} has no complete checkpoint to record",
                dir.path().display()
            )
        })?;
        return match method {
            Method::Eatc
            | Method::NoEg
            | Method::NoPlanner
            | Method::Sac
            | Method::SgtPg
            | Method::AlpGmm
            | Method::AlpGmmAll
            | Method::Vds => record(
                flat_trainer(env, agent, cfg, rng, tcfg, seed)?,
                &ck,
                episode,
                frames,
            ),
            Method::EatcEgPoet => {
                let planner = path_planner(&env, cfg, rng)?;
                let generator = PoetMutation::new(cfg.poet.clone(), env.perturbation_space(), rng);
                let trainer = Trainer::new(env, agent, planner, generator, tcfg, seed);
                record(trainer, &ck, episode, frames)
            }
            Method::Poet | Method::Hrl | Method::Ecological => {
                let supported: Vec<&str> = Method::ALL
                    .iter()
                    .filter(|m| !m.own_protocol())
                    .map(|m| m.name())
                    .collect();
                bail!(
                    "recording a test episode of method `{method}` is not supported: it runs its \
                     own test protocol, not the trainer's (supported: the trainer's methods {})",
                    supported.join(", ")
                )
            }
        };
    }
    let mut strategy: Box<dyn Strategy> = match method {
        Method::Eatc | Method::NoEg | Method::NoPlanner | Method::Sac | Method::SgtPg => {
            Box::new(flat_trainer(env, agent, cfg, rng, tcfg, seed)?)
        }
        Method::AlpGmm | Method::AlpGmmAll => {
            let teacher = AlpGmm::new(cfg.alp_gmm, method == Method::AlpGmmAll, &env, rng)
                .map_err(|e| anyhow!(e))?;
            let trainer = flat_trainer(env, agent, cfg, rng, tcfg, seed)?;
            Box::new(trainer.with_teacher(Box::new(teacher)))
        }
        Method::EatcEgPoet => {
            cfg.poet.validate().map_err(|e| anyhow!(e))?;
            let planner = path_planner(&env, cfg, rng)?;
            let generator = PoetMutation::new(cfg.poet.clone(), env.perturbation_space(), rng);
            Box::new(Trainer::new(env, agent, planner, generator, tcfg, seed))
        }
        Method::Poet => {
            // the first pair's agent is made by the strategy itself
            drop(agent);
            Box::new(
                Poet::new(env, Box::new(make_agent), cfg.poet.clone(), tcfg, seed)
                    .map_err(|e| anyhow!(e))?,
            )
        }
        Method::Vds => {
            let spec = env.spec().clone();
            let teacher = Vds::new(
                cfg.vds.clone(),
                agent_input_dim(&env),
                spec.action.flat_dim(),
                rng,
            )
            .map_err(|e| anyhow!(e))?;
            let trainer = flat_trainer(env, agent, cfg, rng, tcfg, seed)?;
            Box::new(trainer.with_teacher(Box::new(teacher)))
        }
        Method::Hrl => {
            // the high level: a continuous SAC acting in the goal space
            let goal = env.spec().goal.clone();
            let high = Sac::new(cfg.sac.clone(), agent_input_dim(&env), &goal, 0, rng)
                .context("building the high-level SAC")?;
            Box::new(
                Hrl::new(env, high, agent, cfg.hrl.clone(), tcfg, seed).map_err(|e| anyhow!(e))?,
            )
        }
        Method::Ecological => Box::new(
            Ecological::new(env, agent, cfg.ecological.clone(), tcfg, seed)
                .map_err(|e| anyhow!(e))?,
        ),
    };
    let tr = &mut *strategy;
    match job {
        Job::Train { dir, resume, quiet } => {
            let ls = if resume {
                let ck = dir.checkpoint().ok_or_else(|| {
                    anyhow!(
                        "{} has no complete checkpoint to resume from",
                        dir.path().display()
                    )
                })?;
                let ls = train::load_checkpoint(&ck, tr)?;
                dir.truncate_metrics(tr.env_steps())?;
                ls
            } else {
                LoopState::default()
            };
            Ok(Outcome::Trained(train::run(dir, tr, ls, quiet)?))
        }
        Job::Record { .. } => unreachable!("recorded above"),
        Job::Eval { dir, tasks } => {
            let ck = dir.checkpoint().ok_or_else(|| {
                anyhow!(
                    "{} has no complete checkpoint to evaluate",
                    dir.path().display()
                )
            })?;
            train::load_checkpoint(&ck, tr)?;
            Ok(Outcome::Evaluated(
                tr.evaluate(tasks).context("evaluation failed")?,
            ))
        }
    }
}

/// Load the checkpoint `ck` into `tr` and run test episode `episode` of the
/// held-out environments through the test protocol, drawing every frame
/// (the agent, every layer of the sub-goal tree and the sub-goal it pursues:
/// the last overlay path, a single point) or tracing it as data. The
/// generator does not act at test time, so no changes of it are drawn.
fn record<E, A, G>(
    mut tr: Trainer<E, A, PathPlanner, G>,
    ck: &std::path::Path,
    episode: usize,
    mut frames: Recording<'_>,
) -> Result<Outcome>
where
    E: Perturbable + Restore + Render,
    A: Agent + Persist,
    G: EnvGenerator + Persist,
{
    train::load_checkpoint(ck, &mut tr)?;
    let suite = tr.env.spec().suite;
    let n = suite.len(Split::HeldOutEnv);
    let m = tr.config().eval_tasks.min(n).max(1);
    if episode >= m {
        bail!(
            "--episode {episode}: the test protocol runs episodes 0..={} on the held-out \
             environments (trainer.eval_tasks = {})",
            m - 1,
            tr.config().eval_tasks
        );
    }
    let task = suite.task(Split::HeldOutEnv, episode * n / m);
    let ep = tr
        .eval_task_recorded(task, episode as u64, &mut |env, s| {
            let frames = match &mut frames {
                Recording::Scenes(f) => f,
                Recording::Trace(rows) => {
                    rows.push(trace_row(env, s));
                    return;
                }
            };
            let mut paths = s.tree.to_vec();
            paths.push(vec![s.goal.to_vec()]);
            let mut scene = env.render(&Overlay {
                paths,
                previous_params: None,
            });
            scene.caption = format!(
                "{}\ntest episode {episode} (held-out environment {}, task {}) | step {} | \
                 return {:.2} | {} of phase {}",
                scene.caption,
                task.env,
                task.task,
                s.step,
                s.ret,
                if s.target { "key step" } else { "sub-goal" },
                s.phase
            );
            frames.push(scene);
        })
        .map_err(|e| anyhow!("the test episode failed: {e}"))?;
    Ok(Outcome::Recorded(ep))
}

/// The frame `s` of `env` as a [`TraceRow`].
fn trace_row<E: eatc_core::GoalEnv + ?Sized>(
    env: &E,
    s: &eatc_core::trainer::TestStep<'_>,
) -> TraceRow {
    let gd = env.spec().goal.flat_dim();
    let mut achieved = vec![0.0; gd];
    env.achieved_goal(&mut achieved);
    let env_phase = env.phase();
    let mut phase_target = vec![0.0; gd];
    let target_distance = if env_phase < env.phases() {
        let mut start = vec![0.0; gd];
        env.phase_endpoints(env_phase, &mut start, &mut phase_target);
        env.track_target(&mut phase_target);
        env.goal_distance(&achieved, &phase_target)
    } else {
        0.0
    };
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.observe(&mut obs);
    TraceRow {
        obs,
        step: s.step,
        ret: s.ret,
        env_phase,
        phase: s.phase,
        target: s.target,
        goal: s.goal.to_vec(),
        achieved,
        phase_target,
        target_distance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eatc_core::Space;

    #[test]
    fn a_sac_replay_buffer_too_large_for_memory_names_the_sac_key() {
        // 1e8 transitions (the largest capacity the config accepts) of a
        // 200-float input: 162 GB, over the 64 GiB limit
        let cfg = eatc_rl::SacConfig {
            buffer_capacity: 100_000_000,
            ..Default::default()
        };
        let action = Space::Box {
            low: vec![-1.0; 2],
            high: vec![1.0; 2],
        };
        let mut rng = eatc_core::rng_from_seed(0);
        let e = Sac::new(cfg, 200, &action, 0, &mut rng).err().unwrap();
        let msg = agent_error("sac", "the SAC agent", &e);
        assert!(
            msg.starts_with("sac.buffer_capacity = 100000000: "),
            "{msg}"
        );
        assert!(msg.contains("405 floats needs 162000000000 bytes"), "{msg}");
    }
}
