//! The RRT-following scripted controller solves tasks through the Cartesian
//! action interface, and the suite keeps only tasks it solves.

use eatc_arm::{ArmConfig, ArmEnv, RrtFollower, ScriptedConfig, TaskCheck};
use eatc_core::{rng_from_seed, Env, GoalEnv, Split};

fn cfg(check: TaskCheck) -> ArmConfig {
    ArmConfig {
        train_envs: 2,
        tasks_per_train_env: 2,
        heldout_tasks_per_train_env: 1,
        test_tasks: 8,
        task_check: check,
        ..ArmConfig::default()
    }
}

/// Solve the first `n` held-out tasks; returns (successes, collisions).
fn solve(env: &mut ArmEnv, n: usize) -> (usize, usize) {
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let (mut ok, mut hit) = (0, 0);
    for i in 0..n {
        let task = env.spec().suite.task(Split::HeldOutEnv, i);
        let mut rng = rng_from_seed(i as u64);
        env.reset(task, &mut rng, &mut obs);
        let mut ctl = RrtFollower::new(env, ScriptedConfig::default(), 17 + i as u64);
        let out = ctl.run_episode(env, &mut rng);
        assert_eq!(out.success, env.phase() == env.phases());
        assert_eq!(out.collided, env.collided());
        ok += usize::from(out.success);
        hit += usize::from(out.collided);
    }
    (ok, hit)
}

#[test]
fn scripted_controller_solves_most_rrt_feasible_tasks() {
    // tasks checked by the RRT only: the controller must prove most of them
    // solvable with Cartesian velocity actions (measured: see docs/benchmarks/arm.md)
    let mut env = ArmEnv::new(cfg(TaskCheck::Rrt)).unwrap();
    let (ok, hit) = solve(&mut env, 8);
    assert!(
        ok >= 6,
        "scripted controller solved {ok}/8 (collided {hit})"
    );
    // the look-ahead counters do not leak into the environment's lifetime counters
    assert_eq!(env.counters().successes as usize, ok);
    assert_eq!(env.counters().collisions as usize, hit);
}

#[test]
fn suite_keeps_only_tasks_the_scripted_controller_solves() {
    let mut env = ArmEnv::new(cfg(TaskCheck::RrtAndScripted)).unwrap();
    let (ok, _) = solve(&mut env, 8);
    // the generation check ran the controller with another seed; it is
    // deterministic in its state, so a task it solved is solved again by most seeds
    assert!(
        ok >= 7,
        "scripted controller solved only {ok}/8 checked tasks"
    );
    let mut rrt_only = ArmEnv::new(cfg(TaskCheck::Rrt)).unwrap();
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut rng = rng_from_seed(0);
    for i in 0..8 {
        let t = env.spec().suite.task(Split::HeldOutEnv, i);
        env.reset(t, &mut rng, &mut obs);
        rrt_only.reset(t, &mut rng, &mut obs);
        // a rejected candidate makes the two suites differ on that task
        let same = env.state().goal == rrt_only.state().goal;
        assert!(same || env.scripted_rejections() > 0);
    }
    assert_eq!(rrt_only.scripted_rejections(), 0);
}
