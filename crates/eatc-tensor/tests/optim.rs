//! Adam/AdamW against a hand-computed reference, clipping, Polyak, copy.

use eatc_tensor::{Adam, AdamConfig, Graph, ParamStore, SaveLayout, Threads, WeightDecay};

/// PyTorch's Adam written out in f64 for one scalar.
fn reference(p0: f64, grads: &[f64], lr: f64, wd: WeightDecay) -> Vec<f64> {
    let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8f64);
    let (mut p, mut m, mut v) = (p0, 0.0, 0.0);
    let mut out = Vec::new();
    for (t, &g0) in grads.iter().enumerate() {
        let t = (t + 1) as i32;
        let mut g = g0;
        match wd {
            WeightDecay::None => {}
            WeightDecay::L2(w) => g += f64::from(w) * p,
            WeightDecay::Decoupled(w) => p *= 1.0 - lr * f64::from(w),
        }
        m = b1 * m + (1.0 - b1) * g;
        v = b2 * v + (1.0 - b2) * g * g;
        let mhat = m / (1.0 - b1.powi(t));
        let vhat = v / (1.0 - b2.powi(t));
        // PyTorch: p -= lr/c1 * m / (sqrt(v)/sqrt(c2) + eps); identical to
        // lr * mhat / (sqrt(vhat) + eps) in exact arithmetic.
        p -= lr * mhat / (vhat.sqrt() + eps);
        out.push(p);
    }
    out
}

#[test]
fn adam_matches_hand_computed_reference() {
    for wd in [
        WeightDecay::None,
        WeightDecay::L2(0.1),
        WeightDecay::Decoupled(0.01),
    ] {
        let init = [0.5f32, -1.5, 2.0];
        let mut store = ParamStore::new();
        let id = store.add("w", 1, 3, SaveLayout::Vector, &init);
        let cfg = AdamConfig {
            lr: 0.01,
            weight_decay: wd,
            ..AdamConfig::default()
        };
        let mut adam = Adam::new(&store, cfg);
        // Loss Σ c_k w_k² so the gradient 2 c_k w_k changes every step.
        let c = [1.0f32, 0.3, -2.0];
        let mut g = Graph::new(Threads::Single);
        let mut history = vec![Vec::new(); 3];
        let mut grads = vec![Vec::new(); 3];
        for _ in 0..6 {
            g.clear();
            let w = g.param(&store, id);
            let cc = g.constant(&c, 1, 3);
            let sq = g.square(w);
            let l = g.mul(sq, cc);
            let l = g.sum_all(l);
            store.zero_grad();
            g.backward(l, &mut store);
            for k in 0..3 {
                grads[k].push(f64::from(store.grad(id)[k]));
            }
            adam.step(&mut store);
            for k in 0..3 {
                history[k].push(f64::from(store.value(id)[k]));
            }
        }
        assert_eq!(adam.step_count(), 6);
        for k in 0..3 {
            let want = reference(f64::from(init[k]), &grads[k], 0.01, wd);
            for (t, (&got, &exp)) in history[k].iter().zip(&want).enumerate() {
                assert!(
                    (got - exp).abs() < 1e-6 * exp.abs().max(1.0),
                    "{wd:?} element {k} step {t}: {got} vs {exp}"
                );
            }
        }
    }
}

#[test]
fn adam_first_step_moves_by_lr() {
    // With bias correction the first update is lr · sign(g) (up to eps).
    let mut store = ParamStore::new();
    let id = store.add("w", 1, 2, SaveLayout::Vector, &[1.0, 1.0]);
    let mut adam = Adam::new(&store, AdamConfig::with_lr(0.1));
    store.grad_mut(id).copy_from_slice(&[3.0, -0.002]);
    adam.step(&mut store);
    let v = store.value(id);
    assert!(
        (v[0] - 0.9).abs() < 1e-6 && (v[1] - 1.1).abs() < 1e-5,
        "{v:?}"
    );
}

#[test]
fn adam_skips_absent_gradients() {
    let mut store = ParamStore::new();
    let a = store.add("a", 1, 1, SaveLayout::Vector, &[1.0]);
    let b = store.add("b", 1, 1, SaveLayout::Vector, &[1.0]);
    let mut adam = Adam::new(&store, AdamConfig::default());
    store.grad_mut(a)[0] = 1.0;
    adam.step(&mut store);
    assert_ne!(store.value(a)[0], 1.0);
    assert_eq!(store.value(b)[0], 1.0);
}

#[test]
fn grad_clipping_matches_pytorch() {
    let mut store = ParamStore::new();
    let a = store.add("a", 1, 2, SaveLayout::Vector, &[0.0, 0.0]);
    let b = store.add("b", 1, 1, SaveLayout::Vector, &[0.0]);
    store.grad_mut(a).copy_from_slice(&[3.0, 0.0]);
    store.grad_mut(b)[0] = 4.0;
    let norm = store.clip_grad_norm(1.0);
    assert!((norm - 5.0).abs() < 1e-6);
    let coef = 1.0 / (5.0 + 1e-6);
    assert!((store.grad(a)[0] - 3.0 * coef).abs() < 1e-7);
    assert!((store.grad(b)[0] - 4.0 * coef).abs() < 1e-7);
    // Below the threshold nothing changes.
    let before = store.grad(b)[0];
    store.clip_grad_norm(10.0);
    assert_eq!(store.grad(b)[0], before);
}

#[test]
fn polyak_and_copy() {
    let mut src = ParamStore::new();
    let s = src.add("w", 1, 2, SaveLayout::Vector, &[1.0, 2.0]);
    let mut dst = src.clone_values();
    dst.value_mut(s).copy_from_slice(&[0.0, 0.0]);
    dst.polyak_update(&src, 0.25);
    assert_eq!(dst.value(s), &[0.25, 0.5]);
    dst.copy_from(&src);
    assert_eq!(dst.value(s), &[1.0, 2.0]);
}

#[test]
#[should_panic(expected = "polyak_update")]
fn polyak_rejects_mismatched_stores() {
    let mut a = ParamStore::new();
    a.add("w", 1, 2, SaveLayout::Vector, &[1.0, 2.0]);
    let mut b = ParamStore::new();
    b.add("v", 1, 2, SaveLayout::Vector, &[1.0, 2.0]);
    a.polyak_update(&b, 0.5);
}

#[test]
#[cfg(feature = "safetensors")]
fn adam_state_roundtrip_resumes_identically() {
    let run = |resume_at: Option<usize>| -> Vec<u32> {
        let mut store = ParamStore::new();
        let id = store.add("w", 1, 3, SaveLayout::Vector, &[0.5, -1.5, 2.0]);
        let mut adam = Adam::new(&store, AdamConfig::with_lr(0.05));
        for step in 0..8 {
            if Some(step) == resume_at {
                // Restart from bytes: a fresh optimiser with the saved state.
                let bytes = adam.state_to_bytes().unwrap();
                let mut fresh = Adam::new(&store, AdamConfig::with_lr(0.05));
                fresh.load_state_bytes(&bytes, "state").unwrap();
                assert_eq!(fresh.step_count(), adam.step_count());
                adam = fresh;
            }
            let g: Vec<f32> = store.value(id).iter().map(|w| 2.0 * w).collect();
            store.grad_mut(id).copy_from_slice(&g);
            adam.step(&mut store);
        }
        store.value(id).iter().map(|v| v.to_bits()).collect()
    };
    assert_eq!(run(None), run(Some(4)));
    // A state for another parameter set is an error, not a panic.
    let mut a = ParamStore::new();
    a.add("w", 1, 3, SaveLayout::Vector, &[0.0; 3]);
    let bytes = Adam::new(&a, AdamConfig::default())
        .state_to_bytes()
        .unwrap();
    let mut b = ParamStore::new();
    b.add("w", 1, 4, SaveLayout::Vector, &[0.0; 4]);
    let mut adam_b = Adam::new(&b, AdamConfig::default());
    assert!(adam_b.load_state_bytes(&bytes, "state").is_err());
    assert!(adam_b
        .load_state_bytes(&bytes[..bytes.len() / 2], "state")
        .is_err());
}

/// A parameter whose gradient stays zero (a unit behind a dead ReLU) must
/// not leave subnormal moments behind: subnormal arithmetic is ~100× slower
/// on x86 and made Adam a fifth of a Pendulum run. The moments decay to
/// exactly zero instead of through the subnormal range.
#[test]
fn decaying_moments_never_become_subnormal() {
    let mut store = ParamStore::new();
    let id = store.add("w", 1, 2, SaveLayout::Vector, &[0.5, -0.5]);
    let mut adam = Adam::new(&store, AdamConfig::default());
    store.grad_mut(id).copy_from_slice(&[1e-3, -2e-2]);
    adam.step(&mut store);
    let mut reached_zero = false;
    for step in 2..=3000 {
        store.grad_mut(id).fill(0.0);
        adam.step(&mut store);
        let (m, v) = adam.moments(0);
        for x in m.iter().chain(v) {
            assert!(
                *x == 0.0 || x.is_normal(),
                "step {step}: moment {x:e} is subnormal"
            );
        }
        reached_zero |= m.iter().all(|x| *x == 0.0);
        assert!(store.value(id).iter().all(|x| x.is_finite()));
    }
    assert!(reached_zero, "the first moments decayed to zero");
}
