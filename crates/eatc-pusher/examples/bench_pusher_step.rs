//! Environment steps per second of the pusher with random actions, one thread
//! (action repeat included, observation built), plus a profile of where a
//! step's time goes (rapier vs the environment's own work).
//!
//! `cargo xtask bench pusher-step [steps] [reps]` or
//! `cargo run --release -p eatc-pusher --example bench_pusher_step -- [steps] [reps]`
#![allow(clippy::print_stdout, reason = "a benchmark reports on stdout")]

use eatc_core::{rng_from_seed, Env, Space, Split};
use eatc_pusher::{PusherConfig, PusherEnv};
use std::time::Instant;

fn run(env: &mut PusherEnv, steps: usize, seed: u64) -> f64 {
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(seed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    let n = spec.suite.len(Split::Train);
    let mut episode = 0;
    env.reset(spec.suite.task(Split::Train, 0), &mut rng, &mut obs);
    let t = Instant::now();
    for _ in 0..steps {
        spec.action.sample(&mut rng, &mut act);
        let out = env.step(&act, &mut rng, &mut obs);
        if out.terminated || out.truncated {
            episode += 1;
            env.reset(
                spec.suite.task(Split::Train, (episode * 7919) % n),
                &mut rng,
                &mut obs,
            );
        }
    }
    let secs = t.elapsed().as_secs_f64();
    std::hint::black_box(&obs);
    steps as f64 / secs
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let steps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(50_000);
    let reps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(5);
    let config = PusherConfig::default();
    let (dt, repeat) = (config.physics_dt, config.action_repeat);
    let mut env = PusherEnv::new(config).expect("default config is valid");

    run(&mut env, steps / 5, 99); // warm-up
    let sps: Vec<f64> = (0..reps).map(|r| run(&mut env, steps, r as u64)).collect();
    let sps = median(sps);

    // profile: physics vs own work, with the timed step (random actions)
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(1234);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    let (mut phys, mut own) = (0u64, 0u64);
    let n = spec.suite.len(Split::Train);
    let mut episode = 0;
    env.reset(spec.suite.task(Split::Train, 0), &mut rng, &mut obs);
    let t_profile = Instant::now();
    for _ in 0..steps {
        spec.action.sample(&mut rng, &mut act);
        let (out, tm) = env.step_timed(&act, &mut obs);
        phys += tm.physics_ns;
        own += tm.own_ns;
        if out.terminated || out.truncated {
            episode += 1;
            env.reset(
                spec.suite.task(Split::Train, (episode * 7919) % n),
                &mut rng,
                &mut obs,
            );
        }
    }
    let loop_us = t_profile.elapsed().as_secs_f64() / steps as f64 * 1e6;
    let phys_us = phys as f64 / steps as f64 / 1e3;
    let own_us = own as f64 / steps as f64 / 1e3;

    // micro-profile of the environment's own parts
    let theta = env.obstacles().to_vec();
    let rays = eatc_pusher::observation::Rays::new(16, 0.5);
    let mut out16 = [0.0f32; 16];
    let base = env.robot_state().base;
    let t = Instant::now();
    let reps_rays = 200_000;
    for i in 0..reps_rays {
        let o = [base[0] + (i % 7) as f32 * 1e-4, base[1]];
        rays.cast(o, &theta, &mut out16);
        std::hint::black_box(&out16);
    }
    let rays_us = t.elapsed().as_secs_f64() / reps_rays as f64 * 1e6;
    let t = Instant::now();
    for _ in 0..20_000 {
        env.observe(&mut obs);
        std::hint::black_box(&obs);
    }
    let observe_us = t.elapsed().as_secs_f64() / 20_000.0 * 1e6;
    let _ = Space::uniform_box(1, 0.0, 1.0);

    let anchor = 21_700.0;
    println!("pusher-step: {sps:.0} env steps/s ({:.2} µs/step), {:.2}x Gymnasium Pusher-v5 ({anchor} steps/s)", 1e6 / sps, sps / anchor);
    println!(
        "  simulated time per step: {repeat} x {dt} s = {:.3} s",
        dt * repeat as f32
    );
    println!(
        "  profile (timed steps): physics {phys_us:.2} µs, own work {own_us:.2} µs ({:.1}% of physics)",
        100.0 * own_us / phys_us
    );
    println!("    of the own work: observation {observe_us:.2} µs (16 ray casts {rays_us:.2} µs)");
    println!(
        "  timed loop {loop_us:.2} µs/step; the rest ({:.2} µs) is action sampling, resets and the clock reads",
        loop_us - phys_us - own_us
    );
    println!(
        "{{\"bench\": \"pusher-step\", \"value\": {sps:.0}, \"unit\": \"env steps/s\", \"us_per_step\": {:.3}, \"physics_us\": {phys_us:.3}, \"own_us\": {own_us:.3}, \"own_over_physics\": {:.4}, \"observation_us\": {observe_us:.3}, \"rays_us\": {rays_us:.3}, \"vs_pusher_v5\": {:.3}, \"physics_dt\": {dt}, \"action_repeat\": {repeat}}}",
        1e6 / sps,
        own_us / phys_us,
        sps / anchor
    );
}
