//! The library crates composed through `eatc-core`'s traits, without the
//! `eatc` binary: what a user who depends on the crates one by one writes.
//! The real learners (`eatc-rl`'s SAC, `eatc-planner`, `eatc-envgen`) on the
//! real simulators (gridworld with discrete SAC, pusher with continuous
//! SAC), under EAT-C's trainer. Each test trains a few tasks, checkpoints
//! through [`Strategy::save`], builds a fresh trainer, loads, trains on, and
//! checks that the resumed run's final checkpoint equals, file for file and
//! byte for byte, the one of a run that was never interrupted.

use eatc_core::trainer::{
    agent_input_dim, generator_state_dim, Components, Strategy, Trainer, TrainerConfig,
};
use eatc_core::{Agent, Env, Persist, Perturbable, Restore, Rng};
use eatc_envgen::{AdversarialGenerator, EnvGenConfig};
use eatc_gridworld::{GridConfig, GridEnv, TaskKind};
use eatc_planner::{PathPlanner, PlannerConfig};
use eatc_pusher::{PusherConfig, PusherEnv};
use eatc_rl::{DiscreteSac, DiscreteSacConfig, Sac, SacConfig};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("eatc-compose-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Every file under `dir`, by relative path, with its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).expect("read_dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).expect("prefix").display().to_string();
                out.insert(rel, std::fs::read(&p).expect("read"));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn trainer_config() -> TrainerConfig {
    TrainerConfig {
        components: Components::EATC,
        depth: 2,
        episodes_per_task: 2,
        total_env_steps: u64::MAX,
        ..TrainerConfig::default()
    }
}

fn small_planner() -> PlannerConfig {
    PlannerConfig {
        hidden: vec![16, 16],
        cost_min_data: 16,
        ..PlannerConfig::default()
    }
}

fn small_generator() -> EnvGenConfig {
    let mut g = EnvGenConfig::default();
    g.a2c.hidden = vec![16, 16];
    g
}

/// EAT-C's trainer around `env` and an agent from `make_agent`; every
/// learner's initial weights come from `seed`.
fn eatc<E, A>(
    env: E,
    make_agent: &dyn Fn(&E, &mut Rng) -> A,
    seed: u64,
) -> Trainer<E, A, PathPlanner, AdversarialGenerator>
where
    E: Perturbable + Restore,
    A: Agent + Persist,
{
    let mut rng = eatc_core::rng_from_seed(seed);
    let agent = make_agent(&env, &mut rng);
    let spec = env.spec().clone();
    let planner = PathPlanner::new(
        small_planner(),
        &spec.goal,
        spec.context_dim,
        spec.goal_tolerance,
        &mut rng,
    )
    .expect("planner");
    let generator = AdversarialGenerator::new(
        small_generator(),
        generator_state_dim(&env),
        env.perturbation_space(),
        &mut rng,
    )
    .expect("generator");
    Trainer::new(env, agent, planner, generator, trainer_config(), seed)
}

/// Train `before + after` tasks straight through, and `before` tasks,
/// checkpoint, a fresh trainer, load, `after` tasks; both final checkpoints
/// must be the same bytes. Returns the environment steps trained.
fn resume_is_exact(
    name: &str,
    build: impl Fn() -> Box<dyn Strategy>,
    before: usize,
    after: usize,
) -> u64 {
    let straight = tmp(&format!("{name}-straight"));
    let mut s = build();
    for _ in 0..before + after {
        s.train_task().expect("train");
    }
    s.save(&straight).expect("save");
    let steps = s.env_steps();

    let mid = tmp(&format!("{name}-mid"));
    let resumed = tmp(&format!("{name}-resumed"));
    let mut first = build();
    for _ in 0..before {
        first.train_task().expect("train");
    }
    first.save(&mid).expect("save");
    drop(first);
    let mut second = build();
    second.load(&mid).expect("load");
    for _ in 0..after {
        second.train_task().expect("train");
    }
    second.save(&resumed).expect("save");
    assert_eq!(second.env_steps(), steps, "{name}: env steps");

    let (a, b) = (files(&straight), files(&resumed));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "{name}: checkpoint files"
    );
    for (k, v) in &a {
        assert!(v == &b[k], "{name}: {k} differs after resume");
    }
    for d in [straight, mid, resumed] {
        let _ = std::fs::remove_dir_all(d);
    }
    steps
}

#[test]
fn gridworld_with_discrete_sac_resumes_exactly() {
    let build = || -> Box<dyn Strategy> {
        let grid = GridConfig {
            seed: 3,
            train_envs: 2,
            tasks_per_train_env: 2,
            test_envs: 2,
            horizon: 80,
            subtask_budget: 20,
            ..GridConfig::default()
        };
        let env = GridEnv::new(TaskKind::Hunting, grid).expect("gridworld");
        let make = |env: &GridEnv, rng: &mut Rng| {
            let cfg = DiscreteSacConfig {
                hidden: vec![32, 32],
                batch_size: 16,
                learning_starts: 50,
                buffer_capacity: 5_000,
                ..DiscreteSacConfig::default()
            };
            let n = env.spec().action.discrete_n().expect("discrete actions");
            DiscreteSac::new(cfg, agent_input_dim(env), n, 0, rng).expect("agent")
        };
        Box::new(eatc(env, &make, 11))
    };
    let steps = resume_is_exact("grid", build, 3, 3);
    assert!(steps > 50, "the agent trained ({steps} env steps)");
}

#[test]
fn pusher_with_continuous_sac_resumes_exactly() {
    let build = || -> Box<dyn Strategy> {
        let cfg = PusherConfig {
            train_envs: 2,
            tasks_per_train_env: 2,
            ..PusherConfig::default()
        };
        let env = PusherEnv::new(cfg).expect("pusher");
        let make = |env: &PusherEnv, rng: &mut Rng| {
            let cfg = SacConfig {
                hidden: vec![32, 32],
                batch_size: 16,
                learning_starts: 50,
                buffer_capacity: 5_000,
                ..SacConfig::default()
            };
            Sac::new(cfg, agent_input_dim(env), &env.spec().action, 0, rng).expect("agent")
        };
        Box::new(eatc(env, &make, 12))
    };
    let steps = resume_is_exact("pusher", build, 2, 2);
    assert!(steps > 50, "the agent trained ({steps} env steps)");
}
