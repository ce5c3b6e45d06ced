//! A random-policy rollout on each task, printed as text: the episode's
//! return, length and outcome, and the final state as an ASCII grid.
//!
//! `cargo run -p eatc-gridworld --example gridworld_random_rollout [-- SEED]`
#![allow(clippy::print_stdout, reason = "an example prints its result")]

use eatc_core::{rng_from_seed, Env, GoalEnv, Split, TaskRef};
use eatc_gridworld::{Cell, GridConfig, GridEnv, Pos, TaskKind, NUM_ACTIONS, OBS_DIM, SIZE};
use rand::Rng as _;

fn ascii(env: &GridEnv) -> String {
    let s = env.state();
    let mut out = String::new();
    for y in (0..SIZE as u8).rev() {
        for x in 0..SIZE as u8 {
            let p = Pos::new(x, y);
            let g = if p == s.agent() {
                "@"
            } else {
                s.cell(p).glyph()
            };
            out.push_str(&format!("{g:<3}"));
        }
        out.push('\n');
    }
    out
}

fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .map_or(0, |s| s.parse().expect("SEED must be an integer"));
    for kind in TaskKind::ALL {
        let mut env = GridEnv::new(
            kind,
            GridConfig {
                seed,
                ..GridConfig::default()
            },
        )
        .expect("default config is valid");
        let mut rng = rng_from_seed(seed);
        let mut obs = vec![0.0; OBS_DIM];
        env.reset(
            TaskRef {
                split: Split::Train,
                env: 0,
                task: 0,
            },
            &mut rng,
            &mut obs,
        );
        let mut ret = 0.0;
        let mut steps = 0;
        loop {
            let a = rng.random_range(0..NUM_ACTIONS) as f32;
            let out = env.step(&[a], &mut rng, &mut obs);
            ret += out.reward;
            steps += 1;
            if out.terminated || out.truncated {
                println!(
                    "{kind}: {steps} steps, return {ret:.3}, key steps {}/{}, success {}, status {:?}",
                    env.phase(),
                    env.phases(),
                    out.success,
                    env.state().status()
                );
                break;
            }
        }
        print!("{}", ascii(&env));
        let inv = env.state().inventory();
        println!(
            "inventory: {}\n",
            if inv == Cell::Empty {
                "nothing"
            } else {
                inv.name()
            }
        );
    }
}
