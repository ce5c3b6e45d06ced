//! Continuous SAC on Pendulum-v1 with Stable-Baselines3's SAC defaults, for a
//! like-for-like comparison with SB3 (reference figures: `docs/PERFORMANCE.md`).
//!
//! ```text
//! cargo run --release -p eatc-rl --example pendulum -- --steps 20000 --seed 0 --threads 2
//! ```
//!
//! Prints progress, the wall time and env-steps/s, and as its last line the
//! docs/DESIGN.md §8 JSON with the mean return of 10 deterministic evaluation episodes.
#![allow(clippy::print_stdout, reason = "an example reports on stdout")]

use eatc_core::{Env, Split, TaskRef};
use eatc_rl::envs::Pendulum;
use eatc_rl::{ActMode, Sac, SacConfig, Transition};
use std::time::Instant;

const TASK: TaskRef = TaskRef {
    split: Split::Train,
    env: 0,
    task: 0,
};

struct Args {
    steps: usize,
    seed: u64,
    threads: usize,
    eval_episodes: usize,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        steps: 20_000,
        seed: 0,
        threads: 2,
        eval_episodes: 10,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut val = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--steps" => a.steps = val()?.parse().map_err(|e| format!("--steps: {e}"))?,
            "--seed" => a.seed = val()?.parse().map_err(|e| format!("--seed: {e}"))?,
            "--threads" => a.threads = val()?.parse().map_err(|e| format!("--threads: {e}"))?,
            "--eval-episodes" => {
                a.eval_episodes = val()?
                    .parse()
                    .map_err(|e| format!("--eval-episodes: {e}"))?
            }
            other => {
                return Err(format!(
                    "unknown argument `{other}` (use --steps, --seed, --threads, --eval-episodes)"
                ))
            }
        }
    }
    Ok(a)
}

/// CPU seconds (user + system, all threads) of this process from
/// `/proc/self/stat` (Linux, 100 ticks/s); `None` elsewhere. On a shared
/// machine this is the fairer figure next to the wall time.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_args()?;
    let mut env = Pendulum::new();
    let obs_dim = env.spec().observation.flat_dim();
    let action_space = env.spec().action.clone();
    let config = SacConfig {
        threads: args.threads,
        ..SacConfig::sb3()
    };
    let mut rng = eatc_core::rng_from_seed(args.seed);
    let mut env_rng = eatc_core::rng_from_seed(args.seed.wrapping_add(0x9E37_79B9_7F4A_7C15));
    let mut sac = Sac::new(config, obs_dim, &action_space, 0, &mut rng)?;

    let mut obs = vec![0.0f32; obs_dim];
    let mut next = vec![0.0f32; obs_dim];
    let mut action = vec![0.0f32; 1];
    env.reset(TASK, &mut env_rng, &mut obs);
    let (mut ep_return, mut episodes) = (0.0f32, 0usize);
    let mut recent = Vec::new();
    let start = Instant::now();
    let cpu0 = cpu_seconds().unwrap_or(0.0);
    for t in 0..args.steps {
        sac.act(&obs, ActMode::Explore, &mut rng, &mut action);
        let out = env.step(&action, &mut env_rng, &mut next);
        ep_return += out.reward;
        sac.store(&Transition {
            obs: &obs,
            action: &action,
            reward: out.reward,
            next_obs: &next,
            terminated: out.terminated,
            truncated: out.truncated,
            goal: &[],
        });
        let stats = sac.train_step(&mut rng)?;
        if out.terminated || out.truncated {
            episodes += 1;
            recent.push(ep_return);
            if episodes % 10 == 0 {
                let mean = recent.iter().sum::<f32>() / recent.len() as f32;
                let s = stats.unwrap_or_default();
                println!(
                    "step {:>6}  episodes {episodes:>3}  train return (last 10) {mean:>8.1}  alpha {:.4}  critic {:.3}  actor {:.2}  {:.0} steps/s",
                    t + 1,
                    s.alpha,
                    s.critic_loss,
                    s.actor_loss,
                    (t + 1) as f64 / start.elapsed().as_secs_f64()
                );
                recent.clear();
            }
            ep_return = 0.0;
            env.reset(TASK, &mut env_rng, &mut obs);
        } else {
            obs.copy_from_slice(&next);
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let sps = args.steps as f64 / wall;
    let cpu = cpu_seconds().map_or(-1.0, |c| c - cpu0);

    let mut eval_rng = eatc_core::rng_from_seed(args.seed.wrapping_add(1_000_003));
    let mut returns = Vec::new();
    for _ in 0..args.eval_episodes {
        env.reset(TASK, &mut eval_rng, &mut obs);
        let mut ret = 0.0f32;
        loop {
            sac.act(&obs, ActMode::Deterministic, &mut eval_rng, &mut action);
            let out = env.step(&action, &mut eval_rng, &mut obs);
            ret += out.reward;
            if out.terminated || out.truncated {
                break;
            }
        }
        returns.push(ret);
    }
    let mean = returns.iter().sum::<f32>() / returns.len().max(1) as f32;
    println!("eval returns: {returns:?}");
    println!(
        "wall time {wall:.1} s, {sps:.1} env-steps/s, {} updates, {cpu:.1} CPU-s",
        sac.updates()
    );
    println!(
        "{{\"bench\": \"pendulum\", \"value\": {mean:.2}, \"unit\": \"mean eval return\", \"seed\": {}, \"steps\": {}, \"threads\": {}, \"wall_s\": {wall:.2}, \"env_steps_per_s\": {sps:.1}, \"cpu_s\": {cpu:.1}, \"eval_episodes\": {}}}",
        args.seed, args.steps, args.threads, args.eval_episodes
    );
    Ok(())
}
