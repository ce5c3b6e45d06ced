//! Random rollouts of the arm environment: episode returns, lengths, collisions.
//!
//! `cargo run --release -p eatc-arm --example arm_random_rollout -- [episodes] [seed]`
#![allow(clippy::print_stdout, reason = "an example prints its results")]

use eatc_arm::{ArmConfig, ArmEnv};
use eatc_core::{rng_from_seed, Env, Split};

fn main() -> Result<(), eatc_arm::ArmError> {
    let mut args = std::env::args().skip(1);
    let episodes: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(10);
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut env = ArmEnv::new(ArmConfig {
        seed,
        ..ArmConfig::default()
    })?;
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(seed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    let t0 = std::time::Instant::now();
    let mut total_steps = 0;
    for ep in 0..episodes {
        let task = spec
            .suite
            .task(Split::Train, ep % spec.suite.len(Split::Train));
        env.reset(task, &mut rng, &mut obs);
        let (mut ret, mut len) = (0.0, 0);
        loop {
            spec.action.sample(&mut rng, &mut act);
            let out = env.step(&act, &mut rng, &mut obs);
            ret += out.reward;
            len += 1;
            if out.terminated || out.truncated {
                println!(
                    "episode {ep}: task {:?}/{} return {ret:.3} length {len} collided {} success {}",
                    task.env,
                    task.task,
                    env.last_step_collided(),
                    out.success
                );
                break;
            }
        }
        total_steps += len;
    }
    let c = env.counters();
    println!(
        "{episodes} episodes, {total_steps} steps in {:.2} s (incl. task generation); collisions {} successes {}",
        t0.elapsed().as_secs_f64(),
        c.collisions,
        c.successes
    );
    Ok(())
}
