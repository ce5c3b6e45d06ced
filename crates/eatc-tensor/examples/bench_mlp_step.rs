//! One MLP training step (forward, MSE, backward, Adam) at the paper's
//! sizes, batch 256:
//! - `--variant sac-critic`: 38 → 400 → 400 → 1 (the SAC critic),
//! - `--variant grid`: 316 → 256 → 256 → 256 → 7.
//!
//! Prints steps/s, achieved GFLOP/s (forward MACs + backward MACs: weight
//! gradients for every layer, input gradients for every layer but the
//! first, 2 FLOP per MAC) and the fraction of the GEMM ceiling
//! (256×400·400×400 measured in the same run, same threads, alternating
//! with the timed steps).
//!
//! `cargo xtask bench mlp-step --variant sac-critic --threads 1 [--reps R]
//! [--steps N]`; the last
//! stdout line is the docs/DESIGN.md §8 JSON record (value: steps/s).
#![allow(clippy::print_stdout, reason = "a benchmark reports on stdout")]

use std::time::Instant;

use eatc_tensor::{Activation, Adam, AdamConfig, Graph, Mlp, ParamStore, Threads};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::Rng as _;

fn arg<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(String::as_str)
}

fn gemm_ceiling(par: Par) -> f64 {
    let (m, k, n) = (256, 400, 400);
    let a = vec![0.5f32; m * k];
    let b = vec![0.25f32; k * n];
    let mut c = vec![0.0f32; m * n];
    let mut run = |iters: usize| {
        let t = Instant::now();
        for _ in 0..iters {
            matmul(
                MatMut::from_row_major_slice_mut(&mut c, m, n),
                Accum::Replace,
                MatRef::from_row_major_slice(&a, m, k),
                MatRef::from_row_major_slice(&b, k, n),
                1.0f32,
                par,
            );
        }
        t.elapsed().as_secs_f64()
    };
    run(10);
    // About as long as one timed batch of steps (0.1-0.3 s).
    let iters = 300;
    2.0 * (m * k * n) as f64 * iters as f64 / run(iters) / 1e9
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let variant = arg(&args, "--variant").unwrap_or("sac-critic");
    let threads = Threads::from_count(
        arg(&args, "--threads")
            .map(|t| {
                t.parse()
                    .unwrap_or_else(|_| panic!("--threads takes a number, got `{t}`"))
            })
            .unwrap_or(1),
    );
    let reps: usize = arg(&args, "--reps")
        .and_then(|r| r.parse().ok())
        .unwrap_or(7);
    // PyTorch's steps/s for the same step at one thread and MKL's
    // 256×400·400×400 GFLOP/s on this machine kind (reference figures: docs/PERFORMANCE.md).
    const MKL_CEILING: f64 = 152.0;
    let (sizes, pytorch): (&[usize], f64) = match variant {
        "sac-critic" => (&[38, 400, 400, 1], 300.0),
        "grid" => (&[316, 256, 256, 256, 7], 264.0),
        other => panic!("unknown --variant `{other}` (sac-critic | grid)"),
    };
    let batch = 256;
    let mut rng = eatc_tensor::rng_from_seed(0);
    let mut store = ParamStore::new();
    let net = Mlp::with_activations(
        &mut store,
        "net",
        sizes,
        Activation::Relu,
        Activation::Identity,
        &mut rng,
    );
    let mut adam = Adam::new(&store, AdamConfig::with_lr(3e-4));
    let input = sizes[0];
    let output = sizes[sizes.len() - 1];
    let x: Vec<f32> = (0..batch * input)
        .map(|_| rng.random::<f32>() * 2.0 - 1.0)
        .collect();
    let y: Vec<f32> = (0..batch * output).map(|_| rng.random::<f32>()).collect();
    let mut g = Graph::new(threads);

    let mut step = || {
        g.clear();
        let xv = g.constant(&x, batch, input);
        let yv = g.constant(&y, batch, output);
        let q = net.forward(&mut g, &store, xv);
        let loss = g.mse_loss(q, yv);
        store.zero_grad();
        g.backward(loss, &mut store);
        adam.step(&mut store);
        g.scalar(loss)
    };
    let mut time = |n: usize| {
        let t = Instant::now();
        for _ in 0..n {
            std::hint::black_box(step());
        }
        t.elapsed().as_secs_f64()
    };
    let fixed: Option<usize> = arg(&args, "--steps").and_then(|r| r.parse().ok());
    let warm = time(20) / 20.0;
    let per_rep = fixed.unwrap_or(((0.3 / warm) as usize).max(5));
    // Alternate the GEMM ceiling and the steps so that both see the same
    // machine load; the fraction is the median of the paired ratios.
    let par = threads.par();
    let mut rates = Vec::new();
    let mut ceilings = Vec::new();
    let mut fractions = Vec::new();
    for _ in 0..reps {
        let c = gemm_ceiling(par);
        let r = per_rep as f64 / time(per_rep);
        rates.push(r);
        ceilings.push(c);
        fractions.push(r / c);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let steps_per_s = median(&mut rates);
    let ceiling = median(&mut ceilings);

    let fwd = net.forward_macs(batch);
    let first = batch * sizes[0] * sizes[1];
    let macs = fwd + fwd + (fwd - first);
    let flop_per_step = 2.0 * macs as f64;
    let gflops = flop_per_step * steps_per_s / 1e9;
    let fraction = median(&mut fractions) * flop_per_step / 1e9;
    // Machines here are shared and noisy: compare with PyTorch at equal GEMM
    // ceilings (our fraction of faer's ceiling over PyTorch's fraction of
    // MKL's, both measured single-threaded).
    let pytorch_fraction = pytorch * flop_per_step / 1e9 / MKL_CEILING;
    // The anchors are single-threaded; with more threads there is no
    // comparison (reported as null).
    let speedup = fraction / pytorch_fraction;
    let speedup_json = if threads.count() == 1 {
        format!("{speedup:.2}")
    } else {
        "null".to_string()
    };
    println!(
        "{variant}: {steps_per_s:.1} steps/s, {:.3} GFLOP per step, {gflops:.1} GFLOP/s, \
         ceiling {ceiling:.1} GFLOP/s, {:.0}% ({} threads); PyTorch anchor {pytorch} steps/s \
         = {:.0}% of MKL, est. speedup at equal ceiling {speedup:.2}x",
        2.0 * macs as f64 / 1e9,
        fraction * 100.0,
        threads.count(),
        pytorch_fraction * 100.0
    );
    println!(
        "{{\"bench\": \"mlp-step\", \"value\": {steps_per_s:.2}, \"unit\": \"steps/s\", \"variant\": \"{variant}\", \"threads\": {}, \"batch\": {batch}, \"gflops\": {gflops:.2}, \"gemm_ceiling_gflops\": {ceiling:.2}, \"fraction_of_ceiling\": {fraction:.3}, \"pytorch_anchor_steps_per_s\": {pytorch}, \"est_speedup_vs_pytorch_at_equal_ceiling\": {speedup_json}}}",
        threads.count()
    );
}
