//! Arm benchmarks, one thread: FK, Jacobian, full collision checks, differential-IK
//! QP solves and environment steps per second. One JSON line each; the last is
//! the environment-steps line (`cargo xtask bench arm`).
//!
//! `cargo run --release -p eatc-arm --example bench_arm -- [reps]`
#![allow(clippy::print_stdout, reason = "a benchmark prints its results")]

use eatc_arm::{ArmConfig, ArmEnv, Chain, CollisionChecker, DiffIk, DiffIkConfig, Obstacle};
use eatc_core::{rng_from_seed, Env, Split};
use rand::Rng as _;
use std::hint::black_box;
use std::time::Instant;

/// Median rate (ops/s) of `reps` timed runs of `iters` calls of `f`, after a warm-up run.
fn rate(reps: usize, iters: usize, mut f: impl FnMut(usize)) -> f64 {
    for i in 0..iters / 4 + 1 {
        f(i);
    }
    let mut rates: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            for i in 0..iters {
                f(i);
            }
            iters as f64 / t.elapsed().as_secs_f64()
        })
        .collect();
    rates.sort_by(f64::total_cmp);
    rates[reps / 2]
}

fn line(name: &str, value: f64, unit: &str, extra: &str) {
    println!(
        "{{\"bench\": \"{name}\", \"value\": {value:.1}, \"unit\": \"{unit}\", \"us_per_op\": {:.3}, \"threads\": 1{extra}}}",
        1e6 / value
    );
}

fn main() -> Result<(), eatc_arm::ArmError> {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(7);
    let chain = Chain::arm7();
    let n = chain.dof();
    let mut rng = rng_from_seed(0);
    let configs: Vec<Vec<f64>> = (0..1024)
        .map(|_| {
            chain
                .limits()
                .iter()
                .map(|l| rng.random_range(l.lower..=l.upper))
                .collect()
        })
        .collect();
    let (mut frames, mut jac) = chain.buffers();

    let fk = rate(reps, 200_000, |i| {
        chain.forward(black_box(&configs[i % 1024]), &mut frames);
        black_box(&frames);
    });
    line("arm-fk", fk, "fk/s", ", \"links\": 11");

    let jr = rate(reps, 200_000, |i| {
        chain.forward(black_box(&configs[i % 1024]), &mut frames);
        chain.jacobian(&frames, &mut jac);
        black_box(&jac);
    });
    line("arm-jacobian", jr, "jacobians/s", ", \"includes_fk\": true");

    let mut cc = CollisionChecker::new(&chain, Some(0.0));
    let obstacles: Vec<Obstacle> = (0..5)
        .map(|_| {
            Obstacle::cube(
                [
                    rng.random_range(0.3..0.75),
                    rng.random_range(-0.45..0.45),
                    rng.random_range(0.1..0.7),
                ],
                0.1,
            )
        })
        .collect();
    let frames_all: Vec<_> = configs
        .iter()
        .map(|q| {
            let mut f = frames.clone();
            chain.forward(q, &mut f);
            f
        })
        .collect();
    let mut colliding = 0usize;
    let full = rate(reps, 20_000, |i| {
        let r = cc.check(black_box(&frames_all[i % 1024]), &obstacles);
        colliding += usize::from(r.colliding);
    });
    let boolean = rate(reps, 20_000, |i| {
        black_box(cc.in_collision(black_box(&frames_all[i % 1024]), &obstacles));
    });
    line(
        "arm-collision",
        full,
        "checks/s",
        &format!(
            ", \"query\": \"min distance, all pairs\", \"elements\": {}, \"obstacles\": 5, \"self_pairs\": {}, \"boolean_checks_per_s\": {boolean:.1}",
            cc.element_count(),
            cc.self_pair_count()
        ),
    );

    let mut qp = DiffIk::new(n, DiffIkConfig::default())?;
    let jacs: Vec<Vec<f64>> = frames_all
        .iter()
        .map(|f| {
            let mut j = vec![0.0; 6 * n];
            chain.jacobian(f, &mut j);
            j
        })
        .collect();
    let mut qdot = vec![0.0; n];
    let rest = vec![0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    let mut iters = 0u64;
    let mut solved = 0u64;
    let mut calls = 0u64;
    let qps = rate(reps, 5_000, |i| {
        let k = i % 1024;
        let v = [0.3 * ((i % 7) as f64 - 3.0) / 3.0, 0.2, -0.1];
        let info = qp.solve(
            &jacs[k],
            v,
            &configs[k],
            &rest,
            chain.limits(),
            0.05,
            1e-3,
            &mut qdot,
        );
        iters += u64::from(info.iterations);
        solved += u64::from(info.solved);
        calls += 1;
        black_box(&qdot);
    });
    line(
        "arm-qp",
        qps,
        "solves/s",
        &format!(
            ", \"mean_ipm_iterations\": {:.1}, \"solved_fraction\": {:.4}",
            iters as f64 / solved.max(1) as f64,
            solved as f64 / calls.max(1) as f64
        ),
    );

    let mut env = ArmEnv::new(ArmConfig::default())?;
    let spec = env.spec().clone();
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    let tasks = 8;
    for t in 0..tasks {
        env.reset(spec.suite.task(Split::Train, t), &mut rng, &mut obs); // generate + cache tasks
    }
    let mut episodes = 0usize;
    let steps = rate(reps, 20_000, |i| {
        spec.action.sample(&mut rng, &mut act);
        let out = env.step(&act, &mut rng, &mut obs);
        if out.terminated || out.truncated {
            episodes += 1;
            env.reset(spec.suite.task(Split::Train, i % tasks), &mut rng, &mut obs);
        }
    });
    line(
        "arm-step",
        steps,
        "steps/s",
        &format!(", \"action_mode\": \"CartesianVelocity\", \"policy\": \"uniform random\", \"episodes\": {episodes}, \"includes\": \"QP + FK + substep collision checks + observation\""),
    );
    Ok(())
}
