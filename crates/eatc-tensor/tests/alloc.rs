//! The steady state allocates nothing: a counting global allocator watches
//! whole training steps (forward, backward, clipping, Adam, Polyak) after a
//! warm-up step.
#![allow(unsafe_code, reason = "counting allocator for the allocation test")]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use eatc_tensor::{Activation, Adam, AdamConfig, Graph, Mlp, ParamStore, Threads};

struct Counting;

thread_local! {
    /// Allocations made by this thread (the test harness's other threads
    /// must not disturb the count).
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards every call to the system allocator unchanged; the only
// addition is a thread-local counter that itself never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    COUNT.with(Cell::get)
}

#[test]
fn the_counter_counts() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 10]);
    assert_eq!(allocations() - before, 1);
    drop(v);
}

#[test]
fn training_steps_do_not_allocate_after_warm_up() {
    // Small sizes, and the sizes of the SAC critic (where faer's GEMM takes
    // its packed, blocked path).
    steady_state(&[38, 64, 64, 1], 32);
    steady_state(&[38, 400, 400, 1], 256);
}

fn steady_state(sizes: &[usize], batch: usize) {
    let mut rng = eatc_tensor::rng_from_seed(1);
    let mut store = ParamStore::new();
    let net = Mlp::with_activations(
        &mut store,
        "critic.net",
        sizes,
        Activation::Relu,
        Activation::Identity,
        &mut rng,
    );
    let mut target = store.clone_values();
    let mut adam = Adam::new(&store, AdamConfig::with_lr(3e-4));
    let obs: Vec<f32> = (0..batch * 32)
        .map(|i| ((i * 7) % 13) as f32 / 13.0)
        .collect();
    let act: Vec<f32> = (0..batch * 6)
        .map(|i| ((i * 5) % 11) as f32 / 11.0 - 0.5)
        .collect();
    let y: Vec<f32> = (0..batch).map(|i| (i % 3) as f32).collect();
    let idx: Vec<usize> = (0..batch).map(|i| i % 2).collect();
    let seeds: Vec<f32> = (0..batch).map(|i| 1e-3 * i as f32).collect();
    let mut g = Graph::new(Threads::Single);
    let mut step = |g: &mut Graph, store: &mut ParamStore, target: &mut ParamStore| {
        g.clear();
        let o = g.constant(&obs, batch, 32);
        let a = g.constant(&act, batch, 6);
        let x = g.concat(o, a);
        let q = net.forward(g, store, x);
        let qt = net.forward_frozen(g, target, x);
        let both = g.concat(q, qt);
        let picked = g.gather(both, &idx);
        let m = g.minimum(q, qt);
        let sm = g.log_softmax(both);
        let s = g.sum_per_row(sm);
        let lp = g.gaussian_log_prob(q, m, s);
        let t = g.constant(&y, batch, 1);
        let l1 = g.mse_loss(picked, t);
        let l2 = g.mean_all(lp);
        let l2 = g.mul_scalar(l2, 1e-3);
        // The SAC actor's ops, on a slice of the critic features.
        let head = g.slice_cols(x, 0, 12);
        let mean = g.slice_cols(head, 0, 6);
        let log_std = g.slice_cols(head, 6, 12);
        let log_std = g.tanh(log_std);
        let log_std = g.clamp(log_std, -5.0, 2.0);
        let std = g.exp(log_std);
        let eps = g.constant(&act, batch, 6);
        let noise = g.mul(std, eps);
        let u = g.add(mean, noise);
        let a = g.tanh(u);
        let logp = g.gaussian_log_prob(u, mean, log_std);
        let corr = g.tanh_log_det_jacobian(u);
        let logp = g.sub(logp, corr);
        let sp = g.softplus(a);
        let sm = g.softmax(sp);
        let cm = g.mean_per_col(sm);
        let rm = g.mean_per_row(sm);
        let mx = g.maximum(rm, logp);
        let ab = g.abs(mx);
        let sq = g.add_scalar(ab, 1.0);
        let sq = g.sqrt(sq);
        let dv = g.div(sq, sq);
        let l3 = g.sum_all(cm);
        let l4 = g.mean_all(dv);
        let l34 = g.add(l3, l4);
        let l34 = g.mul_scalar(l34, 1e-3);
        let loss = g.add(l1, l2);
        let loss = g.add(loss, l34);
        store.zero_grad();
        g.backward(loss, store);
        // A non-scalar seed too (its buffer is reused).
        g.backward_with_seed(q, &seeds, store);
        store.clip_grad_norm(10.0);
        adam.step(store);
        target.polyak_update(store, 0.005);
        g.scalar(loss)
    };
    // Warm-up: buffers and faer's thread-local GEMM workspace are sized.
    for _ in 0..3 {
        step(&mut g, &mut store, &mut target);
    }
    let before = allocations();
    let mut last = 0.0;
    for _ in 0..4 {
        last = step(&mut g, &mut store, &mut target);
    }
    let after = allocations();
    assert!(last.is_finite());
    assert_eq!(
        after - before,
        0,
        "steady-state steps allocated {} times",
        after - before
    );
}
