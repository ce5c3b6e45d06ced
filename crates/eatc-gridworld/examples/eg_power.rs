//! How much can one environment-generator proposal slow an optimal agent?
//!
//! Along the scripted solver's trajectory on each test environment, every
//! state is branched 125 times, once per generator action
//! ([`eatc_gridworld::EG_ACTIONS`]: the three obstacles nearest the agent,
//! each moved one cell or left). From each branch the solver (full state
//! access, breadth-first search) finishes the task, and the extra steps it
//! needs against the unperturbed branch are recorded. Both branches share the
//! animals' random stream, so the difference is the proposal's alone. The
//! pending sub-goal is not protected here, so the numbers bound what the
//! trainer's generator can do from above. A layout's walk stops at the
//! first state from which the solver cannot finish the task (it never
//! happens on salad, and rarely when an animal blocks the way), so the
//! figures count only states that the solver can still finish from.
//!
//! Per task it prints, over all visited states: the mean extra steps of the
//! best proposal (an oracle adversary), of a uniformly drawn proposal (the
//! generator's probes) and the share of states where some proposal costs the
//! solver at least one or at least three steps.
//!
//! `cargo run --release -p eatc-gridworld --example gridworld_eg_power [-- ENVS]`
//! (default 100 test environments per task).
#![allow(clippy::print_stdout, reason = "an example prints its result")]

use eatc_core::{Perturbable, Perturbation, Restore, Split, TaskRef};
use eatc_gridworld::{solver, GridConfig, GridEnv, GridState, Status, TaskKind, EG_ACTIONS};

/// Steps the solver needs from the current state to the end of the episode,
/// and whether it solved the task.
fn finish(env: &mut GridEnv) -> (usize, bool) {
    let start = env.state().steps();
    loop {
        if env.state().status() != Status::Running {
            return (
                env.state().steps() - start,
                env.state().status() == Status::Solved,
            );
        }
        let out = env.act(solver::next_action(env));
        if out.terminated || out.truncated {
            return (env.state().steps() - start, out.success);
        }
    }
}

/// Extra solver steps from state `s` after generator action `b` (the steps a
/// failed branch did not get to use count as spent); `None` when the
/// proposal was clipped to a no-op or reverted.
fn extra_steps(env: &mut GridEnv, s: &GridState, base: usize, b: usize) -> Option<f64> {
    env.restore_state(s);
    let before = env.state().obstacles().to_vec();
    if env.perturb(&[b as f32]) != Perturbation::Accepted || env.state().obstacles() == before {
        return None;
    }
    let (steps, solved) = finish(env);
    let horizon_left = env.config().horizon - s.steps();
    let steps = if solved { steps } else { horizon_left };
    Some(steps as f64 - base as f64)
}

#[derive(Default)]
struct Tally {
    states: usize,
    best: f64,
    uniform: f64,
    any1: usize,
    any3: usize,
    changed: usize,
    proposals: usize,
}

fn main() {
    let envs: usize = std::env::args()
        .nth(1)
        .map_or(100, |s| s.parse().expect("ENVS must be an integer"));
    println!(
        "| task | states | extra steps, best proposal | extra steps, uniform proposal | states where some proposal costs >= 1 step | >= 3 steps | proposals that move an obstacle |"
    );
    println!("|---|---|---|---|---|---|---|");
    for kind in TaskKind::ALL {
        let mut env = GridEnv::new(kind, GridConfig::default()).expect("default config is valid");
        let n = envs.min(env.config().test_envs);
        let mut t = Tally::default();
        for i in 0..n {
            let task = TaskRef {
                split: Split::HeldOutEnv,
                env: i,
                task: 0,
            };
            env.reset_with_seed(task, i as u64);
            // along the solver's own path, until the episode ends
            while env.state().status() == Status::Running {
                let s = env.save_state();
                let (base, solved) = finish(&mut env);
                if !solved {
                    break;
                }
                let (mut best, mut sum) = (0.0f64, 0.0f64);
                for b in 0..EG_ACTIONS {
                    let d = extra_steps(&mut env, &s, base, b);
                    t.proposals += 1;
                    if let Some(d) = d {
                        t.changed += 1;
                        best = best.max(d);
                        sum += d;
                    }
                }
                t.states += 1;
                t.best += best;
                t.uniform += sum / EG_ACTIONS as f64;
                t.any1 += usize::from(best >= 1.0);
                t.any3 += usize::from(best >= 3.0);
                env.restore_state(&s);
                let out = env.act(solver::next_action(&env));
                if out.terminated || out.truncated {
                    break;
                }
            }
        }
        let per = |x: f64| x / t.states.max(1) as f64;
        println!(
            "| {kind} | {} | {:.2} | {:.2} | {:.1} % | {:.1} % | {:.1} % |",
            t.states,
            per(t.best),
            per(t.uniform),
            100.0 * per(t.any1 as f64),
            100.0 * per(t.any3 as f64),
            100.0 * t.changed as f64 / t.proposals.max(1) as f64,
        );
    }
}
