//! Benchmark: gridworld environment steps per second with a uniformly random
//! policy, one thread, including writing the observation (and the resets
//! when an episode ends). One JSON line per task, then a last line for the
//! slowest task. `value` is steps per second of on-CPU time of the benchmark
//! thread (Linux `/proc/thread-self/schedstat`; wall time elsewhere), i.e. the
//! per-core rate even on a shared machine; `wall_steps_per_s` is the
//! wall-clock rate.
//!
//! `cargo xtask bench grid-step [-- --steps N --reps R]`
#![allow(clippy::print_stdout, reason = "a benchmark reports on stdout")]

use eatc_core::{rng_from_seed, Env, Split};
use eatc_gridworld::{GridConfig, GridEnv, TaskKind, NUM_ACTIONS, OBS_DIM};
use rand::Rng as _;
use std::time::Instant;

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name} expects an integer, got {v}"))
        })
        .unwrap_or(default)
}

/// Nanoseconds this thread has spent on a CPU (Linux `schedstat`), if known.
/// On a shared machine wall time also counts the time other processes hold
/// the core; on-CPU time gives the per-core rate.
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// Steps per on-CPU second and per wall-clock second of one run of `steps` steps.
fn run(env: &mut GridEnv, steps: usize, seed: u64) -> (f64, f64, u64) {
    let mut rng = rng_from_seed(seed);
    let mut obs = vec![0.0f32; OBS_DIM];
    let suite = env.spec().suite;
    let n_tasks = suite.len(Split::Train);
    let mut next = 0;
    env.reset(suite.task(Split::Train, next), &mut rng, &mut obs);
    let mut episodes = 0u64;
    let c0 = thread_cpu_ns();
    let t0 = Instant::now();
    for _ in 0..steps {
        let a = rng.random_range(0..NUM_ACTIONS) as f32;
        let out = env.step(&[a], &mut rng, &mut obs);
        if out.terminated || out.truncated {
            next = (next + 1) % n_tasks;
            episodes += 1;
            env.reset(suite.task(Split::Train, next), &mut rng, &mut obs);
        }
        std::hint::black_box(&obs);
    }
    let wall = t0.elapsed().as_secs_f64();
    let cpu = match (c0, thread_cpu_ns()) {
        (Some(a), Some(b)) if b > a => (b - a) as f64 * 1e-9,
        _ => wall,
    };
    (steps as f64 / cpu, steps as f64 / wall, episodes)
}

fn main() {
    let steps = arg("--steps", 5_000_000);
    let reps = arg("--reps", 5).max(1);
    let mut slowest: Option<(f64, TaskKind)> = None;
    for kind in TaskKind::ALL {
        let mut env = GridEnv::new(kind, GridConfig::default()).expect("default config is valid");
        run(&mut env, steps / 10, 1); // warm-up
        let mut rates = Vec::with_capacity(reps);
        let mut walls = Vec::with_capacity(reps);
        let mut episodes = 0;
        for r in 0..reps {
            let (sps, wall, ep) = run(&mut env, steps, 2 + r as u64);
            rates.push(sps);
            walls.push(wall);
            episodes = ep;
        }
        rates.sort_by(f64::total_cmp);
        walls.sort_by(f64::total_cmp);
        let median = rates[reps / 2];
        println!(
            "{{\"bench\": \"grid-step\", \"task\": \"{}\", \"value\": {:.0}, \"unit\": \"steps/s\", \"ns_per_step\": {:.1}, \"wall_steps_per_s\": {:.0}, \"steps\": {steps}, \"reps\": {reps}, \"episodes_per_rep\": {episodes}, \"obs_dim\": {OBS_DIM}}}",
            kind.env_name(),
            median,
            1e9 / median,
            walls[reps / 2]
        );
        if slowest.is_none_or(|(v, _)| median < v) {
            slowest = Some((median, kind));
        }
    }
    let (v, kind) = slowest.expect("three tasks were run");
    println!(
        "{{\"bench\": \"grid-step\", \"value\": {v:.0}, \"unit\": \"steps/s\", \"slowest_task\": \"{}\", \"threads\": 1, \"policy\": \"uniform random\", \"includes\": \"step + observation + resets\"}}",
        kind.env_name()
    );
}
