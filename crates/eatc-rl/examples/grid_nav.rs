//! Discrete SAC on the goal-conditioned 8×8 navigation grid.
//!
//! ```text
//! cargo run --release -p eatc-rl --example grid_nav -- --steps 8000 --seed 3
//! ```
#![allow(clippy::print_stdout, reason = "an example reports on stdout")]

use eatc_core::{Env, Split, TaskRef};
use eatc_rl::envs::GridNav;
use eatc_rl::{ActMode, DiscreteSac, DiscreteSacConfig, Transition};

const TASK: TaskRef = TaskRef {
    split: Split::Train,
    env: 0,
    task: 0,
};

fn input(env: &GridNav, obs: &[f32], out: &mut [f32]) {
    let (gx, gy) = env.goal_cell();
    out[..2].copy_from_slice(obs);
    env.encode_goal(&[gx as f32, gy as f32], &mut out[2..]);
}

fn evaluate(sac: &mut DiscreteSac, episodes: usize, seed: u64) -> f32 {
    let mut env = GridNav::default();
    let mut rng = eatc_core::rng_from_seed(seed);
    let (mut obs, mut x, mut a) = ([0.0f32; 2], [0.0f32; 4], [0.0f32]);
    let mut wins = 0;
    for _ in 0..episodes {
        env.reset(TASK, &mut rng, &mut obs);
        loop {
            input(&env, &obs, &mut x);
            sac.act(&x, ActMode::Deterministic, &mut rng, &mut a);
            let out = env.step(&a, &mut rng, &mut obs);
            wins += usize::from(out.success);
            if out.terminated || out.truncated {
                break;
            }
        }
    }
    wins as f32 / episodes as f32
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut steps = 8000usize;
    let mut seed = 3u64;
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let v = it.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--steps" => steps = v.parse()?,
            "--seed" => seed = v.parse()?,
            other => return Err(format!("unknown argument `{other}`").into()),
        }
    }
    let cfg = DiscreteSacConfig {
        hidden: vec![128, 128],
        batch_size: 64,
        buffer_capacity: 50_000,
        learning_starts: 500,
        lr: 1e-3,
        target_entropy_scale: 0.3,
        entropy_coef: eatc_rl::EntropyCoef::Auto { initial: 0.01 },
        ..DiscreteSacConfig::default()
    };
    let mut rng = eatc_core::rng_from_seed(seed);
    let mut env_rng = eatc_core::rng_from_seed(seed + 1);
    let mut sac = DiscreteSac::new(cfg, 4, 4, 2, &mut rng)?;
    let mut env = GridNav::default();
    let (mut obs, mut next, mut x, mut xn, mut a) =
        ([0.0f32; 2], [0.0f32; 2], [0.0f32; 4], [0.0f32; 4], [0.0f32]);
    env.reset(TASK, &mut env_rng, &mut obs);
    let mut wins = 0;
    let mut eps = 0;
    for t in 0..steps {
        input(&env, &obs, &mut x);
        sac.act(&x, ActMode::Explore, &mut rng, &mut a);
        let out = env.step(&a, &mut env_rng, &mut next);
        input(&env, &next, &mut xn);
        let (gx, gy) = env.goal_cell();
        sac.store(&Transition {
            obs: &x,
            action: &a,
            reward: out.reward,
            next_obs: &xn,
            terminated: out.terminated,
            truncated: out.truncated,
            goal: &[gx as f32, gy as f32],
        });
        let stats = sac.train_step(&mut rng)?;
        if out.terminated || out.truncated {
            eps += 1;
            wins += usize::from(out.success);
            env.reset(TASK, &mut env_rng, &mut obs);
        } else {
            obs = next;
        }
        if (t + 1) % 1000 == 0 {
            let s = stats.unwrap_or_default();
            println!(
                "step {:>6}  train success {:.2}  eval success {:.2}  alpha {:.4}  entropy {:.3}  q {:.3}  critic {:.4}",
                t + 1,
                wins as f32 / eps.max(1) as f32,
                evaluate(&mut sac, 100, 99),
                s.alpha,
                s.entropy,
                s.q_mean,
                s.critic_loss
            );
            wins = 0;
            eps = 0;
        }
    }
    let success = evaluate(&mut sac, 200, 99);
    println!("{{\"bench\": \"grid-nav\", \"value\": {success:.3}, \"unit\": \"success rate\", \"steps\": {steps}, \"seed\": {seed}}}");
    Ok(())
}
