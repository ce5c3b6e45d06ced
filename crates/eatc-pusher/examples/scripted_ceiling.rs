//! The solvability ceiling: run the obstacle-aware scripted pusher on every
//! split of the default suite (and of an obstacle-free one) and report its
//! solve rate per split, the rate every learning result is read against.
//!
//! `cargo run --release -p eatc-pusher --example scripted_ceiling -- [train tasks] [seed] [noise]`
//!
//! `noise` (default 0) adds independent Gaussian noise of that standard
//! deviation to every action component before clipping: how much of the
//! ceiling survives an imprecise policy (a stochastic SAC policy's actions
//! scatter like this around their mean).
//!
//! Training tasks: the first `train tasks` (default 200) in (env, task) order
//! spread over all training environments (task k of env e for k = 0, 1, …);
//! held-out environments and held-out tasks: all of them.
#![allow(clippy::print_stdout, reason = "an example reports on stdout")]

use eatc_core::{rng_from_seed, Env, GoalEnv, Split, TaskRef};
use eatc_pusher::{PusherConfig, PusherEnv, ScriptedPusher};
use rand::Rng as _;
use std::time::Instant;

/// A standard normal sample (Box–Muller).
fn normal(rng: &mut eatc_core::Rng) -> f32 {
    let u: f32 = rng.random::<f32>().max(f32::MIN_POSITIVE);
    let v: f32 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
}

/// (solved, reached the pushing side, steps of the solved ones)
fn run(env: &mut PusherEnv, tasks: &[TaskRef], noise: f32) -> (usize, usize, usize) {
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    let mut ctl = ScriptedPusher::new();
    let (mut solved, mut reached, mut steps) = (0, 0, 0);
    for &t in tasks {
        env.reset(t, &mut rng, &mut obs);
        ctl.reset();
        let mut key = false;
        loop {
            ctl.act(env, &mut act);
            if noise > 0.0 {
                for a in &mut act {
                    *a = (*a + noise * normal(&mut rng)).clamp(-1.0, 1.0);
                }
            }
            let out = env.step(&act, &mut rng, &mut obs);
            key |= env.phase() >= 1;
            if out.success {
                solved += 1;
                steps += env.steps();
                break;
            }
            if out.truncated {
                if std::env::var_os("VERBOSE").is_some() {
                    let s = env.robot_state();
                    eprintln!(
                        "{t:?} failed: {} base {:?} ee {:?} object {:?} goal {:?} joints {:?}",
                        ctl.summary(),
                        s.base,
                        s.ee,
                        s.object,
                        env.goal(),
                        s.joints
                    );
                }
                break;
            }
        }
        reached += usize::from(key);
    }
    (solved, reached, steps)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n_train: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(200);
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0);
    let noise: f32 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0.0);
    println!("| obstacles | split | tasks | solved | rate | key step | mean steps (solved) |");
    println!("|---|---|---|---|---|---|---|");
    for n_obstacles in [6, 0] {
        let t0 = Instant::now();
        let config = PusherConfig {
            seed,
            n_obstacles,
            ..PusherConfig::default()
        };
        let mut env = PusherEnv::new(config).expect("valid config");
        let gen_s = t0.elapsed().as_secs_f64();
        let suite = env.spec().suite;
        let train: Vec<TaskRef> = (0..n_train.min(suite.train_envs * suite.tasks_per_train_env))
            .map(|i| TaskRef {
                split: Split::Train,
                env: i % suite.train_envs,
                task: i / suite.train_envs,
            })
            .collect();
        let envs: Vec<TaskRef> = (0..suite.test_envs * suite.tasks_per_test_env)
            .map(|i| suite.task(Split::HeldOutEnv, i))
            .collect();
        let new: Vec<TaskRef> = (0..suite.train_envs * suite.heldout_tasks_per_train_env)
            .map(|i| suite.task(Split::HeldOutTask, i))
            .collect();
        for (name, tasks) in [
            ("training tasks", train),
            ("held-out environments", envs),
            ("held-out tasks", new),
        ] {
            let (s, k, steps) = run(&mut env, &tasks, noise);
            println!(
                "| {n_obstacles} | {name} | {} | {s} | {:.1} % | {:.1} % | {:.0} |",
                tasks.len(),
                100.0 * s as f64 / tasks.len() as f64,
                100.0 * k as f64 / tasks.len() as f64,
                steps as f64 / s.max(1) as f64
            );
        }
        eprintln!("suite of {n_obstacles} obstacles generated in {gen_s:.1} s");
    }
}
