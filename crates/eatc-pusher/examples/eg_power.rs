//! How much can one environment-generator proposal before the push slow a
//! scripted pusher, with the generator moving the obstacles nearest the base
//! (`eg_select = "base"`) or nearest the object's line to the goal (`"path"`)?
//!
//! On each held-out environment the scripted pusher runs until the key step
//! (the end effector behind the object, phase 1), where EAT-C's pusher
//! generator makes its one proposal of a layer (`trainer.generator_phases =
//! [1]`). That state is branched: once with no proposal, `PROPOSALS` times
//! with a uniform proposal b ∈ [−1, 1]^12 (the generator's probes), and once
//! with the scripted blocker (`PusherEnv::blocker_proposal`: each selected
//! obstacle one mutation step toward the object's line and one step larger). From each branch the
//! controller replans and finishes the task. A failed branch counts the
//! steps it did not get to use as spent. Two controllers: the obstacle-aware
//! one (replans around the moved obstacles: a strong agent) and the
//! obstacle-blind one (pushes straight at the goal, as the learned agents
//! mostly do).
//!
//! Per controller and selection it prints the share of proposals accepted,
//! the mean extra steps and the failures a uniform proposal causes, the same
//! for the best of the uniform proposals (an oracle over them) and for the
//! blocker, counting only environments the unperturbed branch solves.
//!
//! `cargo run --release -p eatc-pusher --example pusher_eg_power [-- ENVS PROPOSALS]`
//! (default 30 held-out environments, 32 proposals each).
#![allow(clippy::print_stdout, reason = "an example prints its result")]

use eatc_core::{rng_from_seed, Env, GoalEnv, Perturbable, Perturbation, Restore, Split};
use eatc_pusher::{EgSelect, PusherConfig, PusherEnv, PusherState, ScriptedPusher};
use rand::Rng as _;

/// Steps to the end of the episode from the current state and whether the
/// task was solved (a failure spends the rest of the horizon).
fn finish(env: &mut PusherEnv, ctl: &mut ScriptedPusher, horizon: usize) -> (usize, bool) {
    let mut rng = rng_from_seed(1);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut act = vec![0.0; env.spec().action.flat_dim()];
    let start = env.steps();
    loop {
        ctl.act(env, &mut act);
        let out = env.step(&act, &mut rng, &mut obs);
        if out.success {
            return (env.steps() - start, true);
        }
        if out.terminated || out.truncated {
            return (horizon.saturating_sub(start), false);
        }
    }
}

#[derive(Default)]
struct Tally {
    envs: usize,
    proposals: usize,
    accepted: usize,
    uniform_extra: f64,
    uniform_failed: usize,
    best_extra: f64,
    best_failed: usize,
    blocker_accepted: usize,
    blocker_extra: f64,
    blocker_failed: usize,
}

fn branch(
    env: &mut PusherEnv,
    s: &PusherState,
    ctl: &ScriptedPusher,
    b: &[f32],
    horizon: usize,
) -> Option<(usize, bool)> {
    env.restore_state(s);
    if env.perturb(b) != Perturbation::Accepted {
        return None;
    }
    let mut c = ctl.clone();
    c.reset();
    Some(finish(env, &mut c, horizon))
}

fn measure(select: EgSelect, blind: bool, envs: usize, proposals: usize) -> Tally {
    let config = PusherConfig {
        eg_select: select,
        ..PusherConfig::default()
    };
    let horizon = config.horizon;
    let mut env = PusherEnv::new(config).expect("valid config");
    let suite = env.spec().suite;
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut act = vec![0.0; env.spec().action.flat_dim()];
    let mut tally = Tally::default();
    for e in 0..envs.min(suite.test_envs) {
        let task = suite.task(Split::HeldOutEnv, e);
        env.reset(task, &mut rng, &mut obs);
        let mut ctl = if blind {
            ScriptedPusher::obstacle_blind()
        } else {
            ScriptedPusher::new()
        };
        ctl.reset();
        let mut at_key = false;
        while env.steps() < horizon {
            ctl.act(&env, &mut act);
            let out = env.step(&act, &mut rng, &mut obs);
            if env.phase() >= 1 {
                at_key = !out.terminated && !out.truncated;
                break;
            }
            if out.terminated || out.truncated {
                break;
            }
        }
        if !at_key {
            continue;
        }
        let s = env.save_state();
        let mut c = ctl.clone();
        c.reset();
        let (base_steps, solved) = finish(&mut env, &mut c, horizon);
        if !solved {
            continue;
        }
        tally.envs += 1;
        let mut best = (0.0f64, false);
        for _ in 0..proposals {
            let b: Vec<f32> = (0..12).map(|_| rng.random_range(-1.0f32..=1.0)).collect();
            tally.proposals += 1;
            let Some((steps, ok)) = branch(&mut env, &s, &ctl, &b, horizon) else {
                continue;
            };
            tally.accepted += 1;
            let extra = steps as f64 - base_steps as f64;
            tally.uniform_extra += extra;
            tally.uniform_failed += usize::from(!ok);
            best = (best.0.max(extra), best.1 || !ok);
        }
        tally.best_extra += best.0;
        tally.best_failed += usize::from(best.1);
        env.restore_state(&s);
        let mut b = vec![0.0; 12];
        env.blocker_proposal(&mut b);
        if let Some((steps, ok)) = branch(&mut env, &s, &ctl, &b, horizon) {
            tally.blocker_accepted += 1;
            tally.blocker_extra += steps as f64 - base_steps as f64;
            tally.blocker_failed += usize::from(!ok);
        }
    }
    tally
}

fn main() {
    let mut args = std::env::args().skip(1);
    let envs: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(30);
    let proposals: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(32);
    println!(
        "| controller | generator moves | environments | proposals accepted | \
         uniform: extra steps, failed | best of {proposals}: extra steps, failed | \
         blocker: accepted, extra steps, failed |"
    );
    println!("|---|---|---|---|---|---|---|");
    for blind in [false, true] {
        for (select, name) in [
            (EgSelect::Base, "nearest the base"),
            (EgSelect::Path, "nearest the object's line"),
        ] {
            let t = measure(select, blind, envs, proposals);
            let acc = t.accepted.max(1) as f64;
            let n = t.envs.max(1) as f64;
            println!(
                "| {} | {name} | {} | {:.0} % | {:+.1}, {:.1} % | {:+.1}, {:.1} % | {}, {:+.1}, {} |",
                if blind { "obstacle-blind" } else { "obstacle-aware" },
                t.envs,
                100.0 * t.accepted as f64 / t.proposals.max(1) as f64,
                t.uniform_extra / acc,
                100.0 * t.uniform_failed as f64 / acc,
                t.best_extra / n,
                100.0 * t.best_failed as f64 / n,
                t.blocker_accepted,
                t.blocker_extra / t.blocker_accepted.max(1) as f64,
                t.blocker_failed,
            );
        }
    }
}
