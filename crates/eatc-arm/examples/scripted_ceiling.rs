//! Solvability of the arm's tasks through the Cartesian action interface: the
//! RRT-following scripted controller ([`RrtFollower`]), a greedy straight-line
//! P-controller and a uniform-random policy, on the held-out test tasks and on
//! training tasks.
//!
//! `cargo run --release -p eatc-arm --example scripted_ceiling -- [tasks] [seed] [rrt|scripted]`
//!
//! `tasks` (default 100) per split; the last argument picks the suite's task
//! check (`ArmConfig::task_check`; default: the config's default).
#![allow(clippy::print_stdout, reason = "an example prints its results")]

use eatc_arm::{ArmConfig, ArmEnv, RrtFollower, ScriptedConfig, TaskCheck};
use eatc_core::{rng_from_seed, Env, Split};
use glam::DVec3;

#[derive(Default)]
struct Tally {
    episodes: usize,
    success: usize,
    collided: usize,
    closest: Vec<f64>,
    steps: usize,
}

impl Tally {
    fn add(&mut self, success: bool, collided: bool, closest: f64, steps: usize) {
        self.episodes += 1;
        self.success += usize::from(success);
        self.collided += usize::from(collided);
        self.closest.push(closest);
        self.steps += steps;
    }
    fn line(&mut self, name: &str, split: &str) -> String {
        self.closest.sort_by(f64::total_cmp);
        let median = self
            .closest
            .get(self.closest.len() / 2)
            .copied()
            .unwrap_or(0.0);
        format!(
            "{{\"controller\": \"{name}\", \"split\": \"{split}\", \"episodes\": {}, \"success\": {}, \"collisions\": {}, \"median_closest_m\": {median:.3}, \"mean_steps\": {:.1}}}",
            self.episodes,
            self.success,
            self.collided,
            self.steps as f64 / self.episodes.max(1) as f64
        )
    }
}

fn greedy(env: &ArmEnv) -> [f32; 3] {
    let s = env.state();
    let d = DVec3::from_array(s.goal) - DVec3::from_array(s.ee);
    let v = d / (env.config().max_ee_speed * env.config().control_period);
    let v = if v.length() > 1.0 { v / v.length() } else { v };
    [v.x as f32, v.y as f32, v.z as f32]
}

fn main() -> Result<(), eatc_arm::ArmError> {
    let mut args = std::env::args().skip(1);
    let tasks: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(100);
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut cfg = ArmConfig {
        seed,
        ..ArmConfig::default()
    };
    match args.next().as_deref() {
        Some("rrt") => cfg.task_check = TaskCheck::Rrt,
        Some("scripted") => cfg.task_check = TaskCheck::RrtAndScripted,
        _ => {}
    }
    println!("task check: {:?}", cfg.task_check);
    let mut env = ArmEnv::new(cfg)?;
    let spec = env.spec().clone();
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    for (split, name) in [(Split::HeldOutEnv, "heldout_env"), (Split::Train, "train")] {
        let n = spec.suite.len(split);
        // training tasks: spread over the layouts
        let picks: Vec<usize> = (0..tasks.min(n)).map(|i| i * n / tasks.min(n)).collect();
        let t0 = std::time::Instant::now();
        for &i in &picks {
            env.reset(spec.suite.task(split, i), &mut rng_from_seed(0), &mut obs);
        }
        let gen = t0.elapsed().as_secs_f64();
        let (mut s, mut g, mut r) = (Tally::default(), Tally::default(), Tally::default());
        let mut plans = 0;
        let t0 = std::time::Instant::now();
        for &i in &picks {
            let task = spec.suite.task(split, i);
            let mut rng = rng_from_seed(i as u64);
            env.reset(task, &mut rng, &mut obs);
            let mut ctl = RrtFollower::new(&env, ScriptedConfig::default(), i as u64);
            let o = ctl.run_episode(&mut env, &mut rng);
            plans += o.plans;
            s.add(o.success, o.collided, o.closest, o.steps);
        }
        let scripted_s = t0.elapsed().as_secs_f64();
        for (tally, random) in [(&mut g, false), (&mut r, true)] {
            for &i in &picks {
                let mut rng = rng_from_seed(1000 + i as u64);
                env.reset(spec.suite.task(split, i), &mut rng, &mut obs);
                let goal = DVec3::from_array(env.state().goal);
                let mut closest = (DVec3::from_array(env.state().ee) - goal).length();
                let mut steps = 0;
                loop {
                    if random {
                        spec.action.sample(&mut rng, &mut act);
                    } else {
                        act.copy_from_slice(&greedy(&env));
                    }
                    let out = env.step(&act, &mut rng, &mut obs);
                    steps += 1;
                    closest = closest.min((DVec3::from_array(env.state().ee) - goal).length());
                    if out.terminated || out.truncated {
                        tally.add(out.success, env.last_step_collided(), closest, steps);
                        break;
                    }
                }
            }
        }
        println!("{}", s.line("rrt_follower", name));
        println!("{}", g.line("greedy", name));
        println!("{}", r.line("uniform_random", name));
        println!(
            "{name}: generation {:.1} ms/task, scripted {:.1} ms/episode, {:.2} plans/episode",
            gen * 1e3 / picks.len() as f64,
            scripted_s * 1e3 / picks.len() as f64,
            plans as f64 / picks.len() as f64
        );
    }
    Ok(())
}
