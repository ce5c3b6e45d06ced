//! How accurate is the default physics timestep (2 × 0.025 s per 0.05 s
//! environment step)? Compares it with a fine reference (10 × 0.005 s) and with
//! a single 0.05 s step on the same tasks:
//! (1) open loop: the scripted controller's actions recorded under the
//!     reference are replayed; reports the mean and max deviation of the object
//!     and base positions over the first 150 steps (approach and first contact);
//! (2) closed loop: the scripted controller's success rate and mean steps.
//!
//! `cargo run --release -p eatc-pusher --example timestep_accuracy -- [tasks]`
#![allow(clippy::print_stdout, reason = "an example reports on stdout")]

use eatc_core::{rng_from_seed, Env, Split};
use eatc_pusher::{PusherConfig, PusherEnv, ScriptedPusher};

fn env(tasks: usize, dt: f32, repeat: usize) -> PusherEnv {
    PusherEnv::new(PusherConfig {
        n_obstacles: 0,
        train_envs: 1,
        tasks_per_train_env: tasks,
        physics_dt: dt,
        action_repeat: repeat,
        seed: 5,
        ..PusherConfig::default()
    })
    .expect("valid config")
}

fn main() {
    let tasks: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(30);
    let variants = [(0.005, 10), (0.025, 2), (0.05, 1)];
    let mut reference = env(tasks, 0.005, 10);
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; reference.spec().observation.flat_dim()];
    let mut act = [0.0f32; 6];
    let mut ctl = ScriptedPusher::new();
    // record reference actions and trajectories
    let mut recorded = Vec::new();
    for i in 0..tasks {
        let task = reference.spec().suite.task(Split::Train, i);
        reference.reset(task, &mut rng, &mut obs);
        ctl.reset();
        let (mut acts, mut traj) = (Vec::new(), Vec::new());
        for _ in 0..150 {
            ctl.act(&reference, &mut act);
            reference.step(&act, &mut rng, &mut obs);
            acts.push(act);
            let s = reference.robot_state();
            traj.push((s.base, s.object));
        }
        recorded.push((acts, traj));
    }
    for (dt, repeat) in variants {
        let mut e = env(tasks, dt, repeat);
        let (mut sum_obj, mut max_obj, mut sum_base, mut n) = (0.0f64, 0.0f32, 0.0f64, 0usize);
        for (i, (acts, traj)) in recorded.iter().enumerate() {
            e.reset(e.spec().suite.task(Split::Train, i), &mut rng, &mut obs);
            for (a, (b_ref, o_ref)) in acts.iter().zip(traj) {
                e.step(a, &mut rng, &mut obs);
                let s = e.robot_state();
                let d = |p: [f32; 2], q: [f32; 2]| {
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()
                };
                let (dob, dba) = (d(s.object, *o_ref), d(s.base, *b_ref));
                sum_obj += dob as f64;
                sum_base += dba as f64;
                max_obj = max_obj.max(dob);
                n += 1;
            }
        }
        // closed loop
        let (mut solved, mut steps) = (0usize, 0usize);
        for i in 0..tasks {
            e.reset(e.spec().suite.task(Split::Train, i), &mut rng, &mut obs);
            ctl.reset();
            loop {
                ctl.act(&e, &mut act);
                let out = e.step(&act, &mut rng, &mut obs);
                if out.success {
                    solved += 1;
                    steps += e.steps();
                    break;
                }
                if out.truncated {
                    break;
                }
            }
        }
        println!(
            "{repeat:>2} x {dt:.3} s: open loop vs 10 x 0.005 s: object mean {:.2} mm (max {:.2} mm), base mean {:.3} mm; scripted: {solved}/{tasks} solved, mean {:.0} steps",
            1e3 * sum_obj / n as f64,
            1e3 * max_obj,
            1e3 * sum_base / n as f64,
            steps as f64 / solved.max(1) as f64
        );
    }
}
