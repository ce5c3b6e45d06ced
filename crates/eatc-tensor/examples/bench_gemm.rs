//! GEMM ceiling: faer's `matmul` on row-major views, exactly as the tape
//! calls it, at 256×400 · 400×400 (a SAC hidden layer at batch 256) and
//! 1024³.
//!
//! `cargo xtask bench gemm [--threads N] [--reps R]`; the last stdout line is
//! the docs/DESIGN.md §8 JSON record (value: GFLOP/s at 256×400·400×400).
#![allow(clippy::print_stdout, reason = "a benchmark reports on stdout")]

use std::time::Instant;

use eatc_tensor::Threads;
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

fn arg(args: &[String], name: &str, default: usize) -> usize {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name} takes a number, got `{v}`"))
        })
        .unwrap_or(default)
}

/// Median GFLOP/s of `reps` timed batches of `m × k · k × n`.
pub fn gemm_gflops(m: usize, k: usize, n: usize, par: Par, reps: usize) -> f64 {
    let a: Vec<f32> = (0..m * k).map(|i| ((i % 17) as f32) * 0.01).collect();
    let b: Vec<f32> = (0..k * n).map(|i| ((i % 13) as f32) * 0.01).collect();
    let mut c = vec![0.0f32; m * n];
    let flops = 2.0 * (m * k * n) as f64;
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
    // Calibrate to ~0.1 s per repetition.
    let once = run(1).max(1e-7);
    run(((0.05 / once) as usize).max(1));
    let iters = ((0.1 / once) as usize).max(1);
    let mut rates: Vec<f64> = (0..reps)
        .map(|_| flops * iters as f64 / run(iters) / 1e9)
        .collect();
    rates.sort_by(f64::total_cmp);
    std::hint::black_box(&c);
    rates[rates.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let threads = Threads::from_count(arg(&args, "--threads", 1));
    let reps = arg(&args, "--reps", 7);
    let par = threads.par();
    let small = gemm_gflops(256, 400, 400, par, reps);
    println!(
        "256x400 · 400x400: {small:.1} GFLOP/s ({} threads)",
        threads.count()
    );
    let big = gemm_gflops(1024, 1024, 1024, par, reps.min(5));
    println!(
        "1024³:             {big:.1} GFLOP/s ({} threads)",
        threads.count()
    );
    println!(
        "{{\"bench\": \"gemm\", \"value\": {small:.2}, \"unit\": \"GFLOP/s\", \"size\": \"256x400x400\", \"gflops_1024\": {big:.2}, \"threads\": {}}}",
        threads.count()
    );
}
