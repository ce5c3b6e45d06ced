//! Random-action rollouts of the pusher: episode returns, lengths, phases.
//!
//! `cargo run --release -p eatc-pusher --example pusher_random_rollout -- [episodes] [seed]`
#![allow(clippy::print_stdout, reason = "an example reports on stdout")]

use eatc_core::{rng_from_seed, Env, GoalEnv, Split};
use eatc_pusher::{PusherConfig, PusherEnv};

fn main() {
    let mut args = std::env::args().skip(1);
    let episodes: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(10);
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0);
    let mut env = PusherEnv::new(PusherConfig {
        seed,
        ..PusherConfig::default()
    })
    .expect("valid config");
    let spec = env.spec().clone();
    println!(
        "pusher: obs {} dims, action {} dims, goal {} dims, context {} dims, horizon {}, τ_max {}",
        spec.observation.flat_dim(),
        spec.action.flat_dim(),
        spec.goal.flat_dim(),
        spec.context_dim,
        spec.horizon,
        spec.subtask_budget
    );
    let mut rng = rng_from_seed(seed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    let n = spec.suite.len(Split::Train);
    for e in 0..episodes {
        let task = spec.suite.task(Split::Train, (e * 7919) % n);
        env.reset(task, &mut rng, &mut obs);
        let (mut ret, mut len, mut max_phase) = (0.0f32, 0usize, 0usize);
        loop {
            spec.action.sample(&mut rng, &mut act);
            let out = env.step(&act, &mut rng, &mut obs);
            ret += out.reward;
            len += 1;
            max_phase = max_phase.max(env.phase());
            if out.terminated || out.truncated {
                break;
            }
        }
        let s = env.robot_state();
        println!(
            "episode {e} ({:?} env {} task {}): return {ret:.3}, {len} steps, phase reached {max_phase}/2, object {:.3?} goal {:.3?}",
            task.split,
            task.env,
            task.task,
            s.object,
            env.goal()
        );
    }
}
