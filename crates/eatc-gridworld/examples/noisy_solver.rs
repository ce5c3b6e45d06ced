//! How robust is each task to a clumsy agent? The scripted solver
//! ([`eatc_gridworld::solver`]) acts on every test environment, but with
//! probability ε each action is replaced by a uniformly random one.
//!
//! Per task and ε it prints the success rate, the mean steps each key step
//! took (from the previous key step), how often per episode a carried object
//! was put down without a key step (a random *place*, or a *place* aimed at a
//! deer that moved away) and how many episodes ended after 0, 1, 2 or 3 key
//! steps. A task on which a learner stays far below these figures is hard to
//! learn, not hard to solve.
//!
//! `cargo run --release -p eatc-gridworld --example gridworld_noisy_solver [-- EPISODES_PER_ENV]`
//! (default 5 episodes, each with its own animal seed, on each of the 100
//! test environments).
#![allow(clippy::print_stdout, reason = "an example prints its result")]

use eatc_core::{rng_from_seed, Split, TaskRef};
use eatc_gridworld::{solver, Action, Cell, GridConfig, GridEnv, TaskKind, NUM_ACTIONS};
use rand::Rng as _;

/// What a batch of noisy-solver episodes did.
#[derive(Default)]
struct Tally {
    episodes: usize,
    successes: usize,
    /// Steps and count of each key step `p` (steps since key step `p − 1`).
    key_steps: [(usize, usize); 3],
    drops: usize,
    /// Episodes ending after 0..=3 key steps.
    ended_after: [usize; 4],
}

fn main() {
    let per_env: u64 = match std::env::args().nth(1).map(|s| s.parse::<u64>()) {
        None => 5,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("EPISODES_PER_ENV must be a positive integer");
            std::process::exit(2);
        }
    };
    let config = GridConfig::default();
    let mut rng = rng_from_seed(0);
    for kind in TaskKind::ALL {
        let mut env = GridEnv::new(kind, config.clone()).expect("default config is valid");
        for eps in [0.0, 0.1, 0.2, 0.3, 0.5] {
            let mut t = Tally::default();
            for e in 0..config.test_envs {
                for dyn_seed in 0..per_env {
                    let task = TaskRef {
                        split: Split::HeldOutEnv,
                        env: e,
                        task: 0,
                    };
                    env.reset_with_seed(task, dyn_seed);
                    let (mut phase, mut since) = (0, 0);
                    loop {
                        let a = if rng.random_bool(eps) {
                            Action::ALL[rng.random_range(0..NUM_ACTIONS)]
                        } else {
                            solver::next_action(&env)
                        };
                        let carried = env.state().inventory();
                        let out = env.act(a);
                        let s = env.state();
                        if s.phase() != phase {
                            t.key_steps[phase].0 += s.steps() - since;
                            t.key_steps[phase].1 += 1;
                            (phase, since) = (s.phase(), s.steps());
                        } else if carried != Cell::Empty && s.inventory() == Cell::Empty {
                            t.drops += 1;
                        }
                        if out.terminated || out.truncated {
                            t.episodes += 1;
                            t.successes += usize::from(out.success);
                            t.ended_after[s.phase().min(3)] += 1;
                            break;
                        }
                    }
                }
            }
            let steps: Vec<String> = t
                .key_steps
                .iter()
                .filter(|(_, n)| *n > 0)
                .map(|(s, n)| format!("{:.1}", *s as f64 / *n as f64))
                .collect();
            println!(
                "{:<10} ε {eps:.1}: success {:.3}, steps per key step [{}], drops per episode {:.2}, \
                 episodes ending after 0/1/2/3 key steps {:?}",
                kind.env_name(),
                t.successes as f64 / t.episodes as f64,
                steps.join(", "),
                t.drops as f64 / t.episodes as f64,
                t.ended_after,
            );
        }
    }
}
