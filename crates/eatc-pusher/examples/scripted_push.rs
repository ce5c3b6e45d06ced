//! Run the scripted controller on obstacle-free tasks and report how many it
//! solves within the horizon (the solvability check).
//!
//! `cargo run --release -p eatc-pusher --example scripted_push -- [tasks] [seed]`
#![allow(clippy::print_stdout, reason = "an example reports on stdout")]

use eatc_core::{rng_from_seed, Env, Split};
use eatc_pusher::{PusherConfig, PusherEnv, ScriptedPusher};

fn main() {
    let mut args = std::env::args().skip(1);
    let tasks: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(100);
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0);
    let config = PusherConfig {
        seed,
        n_obstacles: 0,
        train_envs: 1,
        tasks_per_train_env: tasks,
        ..PusherConfig::default()
    };
    let mut env = PusherEnv::new(config).expect("valid config");
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(seed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    let mut ctl = ScriptedPusher::new();
    let (mut solved, mut steps_solved, mut reach_steps) = (0usize, 0usize, 0usize);
    for i in 0..tasks {
        env.reset(spec.suite.task(Split::Train, i), &mut rng, &mut obs);
        ctl.reset();
        let mut reached = None;
        loop {
            ctl.act(&env, &mut act);
            let out = env.step(&act, &mut rng, &mut obs);
            if reached.is_none() && eatc_core::GoalEnv::phase(&env) >= 1 {
                reached = Some(env.steps());
            }
            if out.success {
                solved += 1;
                steps_solved += env.steps();
                reach_steps += reached.unwrap_or(0);
                break;
            }
            if out.truncated {
                let s = env.robot_state();
                println!(
                    "task {i}: not solved; object {:?} goal {:?} ee {:?}",
                    s.object,
                    env.goal(),
                    s.ee
                );
                break;
            }
        }
    }
    let rate = solved as f64 / tasks as f64;
    println!(
        "solved {solved}/{tasks} ({:.1}%), mean steps {:.0} (reach {:.0}) within horizon {}",
        100.0 * rate,
        steps_solved as f64 / solved.max(1) as f64,
        reach_steps as f64 / solved.max(1) as f64,
        spec.horizon
    );
    println!("{{\"bench\": \"pusher-scripted\", \"value\": {rate}, \"unit\": \"success rate\", \"tasks\": {tasks}}}");
}
