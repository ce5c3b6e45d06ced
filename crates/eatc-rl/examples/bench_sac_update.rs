//! Benchmark: one full SAC gradient update (critics, actor, α, targets) at
//! the paper's sizes, on batches sampled from a filled replay buffer.
//!
//! ```text
//! cargo xtask bench sac-update --variant continuous --threads 1
//! cargo run --release -p eatc-rl --example bench_sac_update -- --variant discrete --threads 2
//! ```
//!
//! - `continuous`: obs 32, action 6, 2 × 400 (paper Table 5), batch 256;
//! - `pendulum`: obs 3, action 1, 2 × 256 (the Pendulum example's update;
//!   no PyTorch anchor);
//! - `discrete`: obs 316 (5·5·12 view + 16 inventory), 7 actions, 3 × 256
//!   (Table 6), batch 256.
//!
//! Prints the median updates/s over several repetitions, the achieved
//! GFLOP/s (2 × the multiply-accumulates of the matrix products this
//! implementation performs), and as its last line the docs/DESIGN.md §8 JSON.
#![allow(clippy::print_stdout, reason = "a benchmark reports on stdout")]

use eatc_core::Space;
use eatc_rl::{ActMode, DiscreteSac, DiscreteSacConfig, Sac, SacConfig, Transition};
use rand::Rng as _;
use std::time::Instant;

struct Args {
    variant: String,
    threads: usize,
    reps: usize,
    updates: usize,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        variant: "continuous".into(),
        threads: 1,
        reps: 7,
        updates: 40,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut val = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--variant" => a.variant = val()?,
            "--threads" => a.threads = val()?.parse().map_err(|e| format!("--threads: {e}"))?,
            "--reps" => a.reps = val()?.parse().map_err(|e| format!("--reps: {e}"))?,
            "--updates" => a.updates = val()?.parse().map_err(|e| format!("--updates: {e}"))?,
            other => return Err(format!("unknown argument `{other}` (use --variant continuous|discrete, --threads N, --reps R, --updates U)")),
        }
    }
    Ok(a)
}

fn fill(
    obs_dim: usize,
    act: &mut dyn FnMut(&mut eatc_core::Rng) -> Vec<f32>,
    mut store: impl FnMut(&Transition<'_>),
    rng: &mut eatc_core::Rng,
) {
    let mut o = vec![0.0f32; obs_dim];
    let mut n = vec![0.0f32; obs_dim];
    for k in 0..20_000 {
        for v in o.iter_mut().chain(n.iter_mut()) {
            *v = rng.random_range(-1.0..1.0);
        }
        let a = act(rng);
        store(&Transition {
            obs: &o,
            action: &a,
            reward: rng.random_range(-1.0..1.0),
            next_obs: &n,
            terminated: k % 97 == 0,
            truncated: k % 200 == 199,
            goal: &[],
        });
    }
}

/// CPU seconds (user + system, all threads) from `/proc/self/stat` (Linux,
/// 100 ticks/s). On a shared, loaded machine `updates / CPU-s` shows what
/// one uncontended core would do (for `--threads 1`).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// One update of the benchmarked learner.
type Step = Box<dyn FnMut(&mut eatc_core::Rng) -> Result<(), eatc_rl::RlError>>;

/// The continuous update: returns the step, the MACs per update, and the
/// PyTorch anchor for the thread count.
fn continuous(
    threads: usize,
    rng: &mut eatc_core::Rng,
    sizes: (usize, usize, usize),
) -> Result<(Step, f64, f64), eatc_rl::RlError> {
    let b = 256usize;
    let (od, ad, h) = sizes;
    let cfg = SacConfig {
        hidden: vec![h, h],
        threads,
        buffer_capacity: 100_000,
        learning_starts: 0,
        ..SacConfig::default()
    };
    let mut sac = Sac::new(cfg, od, &Space::uniform_box(ad, -1.0, 1.0), 0, rng)?;
    let mut acts = vec![0.0f32; ad];
    fill(
        od,
        &mut |r| {
            for a in acts.iter_mut() {
                *a = r.random_range(-1.0..1.0);
            }
            acts.clone()
        },
        |t| sac.store(t),
        rng,
    );
    let mut probe = vec![0.0; ad];
    sac.act(&vec![0.0; od], ActMode::Explore, rng, &mut probe);
    // MACs of one forward pass of each network at batch b.
    let critic = (b * ((od + ad) * h + h * h + h)) as f64;
    let actor = (b * (od * h + h * h + 2 * h * ad)) as f64;
    // 2 actor forwards + 2 target forwards + 2 critic forwards on ã with
    // their input-gradient backward (≈ 1 forward each) + 2 critic training
    // passes (forward, weight and input gradients ≈ 3 forwards) + the actor
    // backward (≈ 2 forwards).
    let macs = 4.0 * actor + 12.0 * critic;
    let anchor = if threads >= 2 { 66.0 } else { 47.0 };
    Ok((Box::new(move |r| sac.update(r).map(|_| ())), macs, anchor))
}

/// The discrete update (same return values).
fn discrete(
    threads: usize,
    rng: &mut eatc_core::Rng,
) -> Result<(Step, f64, f64), eatc_rl::RlError> {
    let (b, od, na) = (256usize, 316usize, 7usize);
    let cfg = DiscreteSacConfig {
        threads,
        buffer_capacity: 100_000,
        learning_starts: 0,
        ..DiscreteSacConfig::default()
    };
    let mut sac = DiscreteSac::new(cfg, od, na, 0, rng)?;
    fill(
        od,
        &mut |r| vec![r.random_range(0..na) as f32],
        |t| sac.store(t),
        rng,
    );
    let net = (b * (od * 256 + 2 * 256 * 256 + 256 * na)) as f64;
    // 2 actor forwards + the actor backward (≈ 2) + 2 target forwards + 2
    // critic training passes (≈ 3 each).
    let macs = 12.0 * net;
    let anchor = if threads >= 2 { 81.0 } else { 55.0 };
    Ok((Box::new(move |r| sac.update(r).map(|_| ())), macs, anchor))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_args()?;
    let mut rng = eatc_core::rng_from_seed(0);
    let (mut run, macs, anchor) = match args.variant.as_str() {
        "continuous" => continuous(args.threads, &mut rng, (32, 6, 400))?,
        // The Pendulum example's update (obs 3, action 1, SB3's 2 × 256);
        // the PyTorch anchor does not apply to it.
        "pendulum" => continuous(args.threads, &mut rng, (3, 1, 256))?,
        "discrete" => discrete(args.threads, &mut rng)?,
        other => {
            return Err(format!("unknown variant `{other}` (continuous|discrete|pendulum)").into())
        }
    };
    for _ in 0..10 {
        run(&mut rng)?;
    }
    let mut rates = Vec::new();
    let cpu0 = cpu_seconds().unwrap_or(0.0);
    for _ in 0..args.reps {
        let t = Instant::now();
        for _ in 0..args.updates {
            run(&mut rng)?;
        }
        rates.push(args.updates as f64 / t.elapsed().as_secs_f64());
    }
    let ups = median(rates.clone());
    let cpu = cpu_seconds().map_or(f64::NAN, |c| c - cpu0);
    let per_cpu_s = (args.reps * args.updates) as f64 / cpu;
    let gflop = 2.0 * macs / 1e9;
    let gflops = ups * gflop;
    // faer's single-thread GEMM at 256×400·400×400 (reference figures: docs/PERFORMANCE.md),
    // times the threads used.
    let ceiling = 153.0 * args.threads.clamp(1, 2) as f64;
    println!(
        "variant {} threads {}: {ups:.1} updates/s (reps {rates:.1?})",
        args.variant, args.threads
    );
    println!(
        "{gflop:.3} GFLOP per update -> {gflops:.1} GFLOP/s; PyTorch {anchor} updates/s -> {:.2}x",
        ups / anchor
    );
    println!(
        "{{\"bench\": \"sac-update\", \"value\": {ups:.2}, \"unit\": \"updates/s\", \"variant\": \"{}\", \"threads\": {}, \"gflop_per_update\": {gflop:.4}, \"gflops\": {gflops:.1}, \"gemm_ceiling_fraction\": {:.3}, \"pytorch_updates_per_s\": {anchor}, \"speedup_vs_pytorch\": {:.3}, \"updates_per_cpu_s\": {per_cpu_s:.1}}}",
        args.variant,
        args.threads,
        gflops / ceiling,
        ups / anchor
    );
    Ok(())
}
