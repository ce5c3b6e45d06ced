//! Finite-difference gradient checks for every op and for a whole MLP loss.
//!
//! The tape is f32. Each check contracts the output with fixed random
//! weights `R` (so every output element matters), accumulates that scalar in
//! f64 outside the graph, and compares the analytic gradient with central
//! differences (`h = 1e-3`). With these input magnitudes the f32 rounding
//! of the difference quotient is about 1e-4 and the truncation error 1e-6,
//! so the documented tolerance is `|a − n| ≤ 3e-3 + 1e-2 |n|`.

use eatc_tensor::{Activation, Graph, Mlp, ParamStore, Threads, Transpose, Var};
use rand::Rng as _;

const H: f32 = 1e-3;
const ATOL: f64 = 3e-3;
const RTOL: f64 = 1e-2;

struct Input {
    data: Vec<f32>,
    rows: usize,
    cols: usize,
}

/// Uniform in `[lo, hi)`, rejecting `|x| < gap` (keeps inputs off kinks).
fn input(
    rng: &mut eatc_tensor::Rng,
    rows: usize,
    cols: usize,
    lo: f32,
    hi: f32,
    gap: f32,
) -> Input {
    let data = (0..rows * cols)
        .map(|_| loop {
            let v = lo + (hi - lo) * rng.random::<f32>();
            if v.abs() >= gap {
                break v;
            }
        })
        .collect();
    Input { data, rows, cols }
}

fn contract(g: &Graph, out: Var, r: &[f32]) -> f64 {
    g.value(out)
        .iter()
        .zip(r)
        .map(|(&a, &b)| f64::from(a) * f64::from(b))
        .sum()
}

/// Check d(Σ R ⊙ build(inputs)) / d inputs against central differences.
fn check(name: &str, inputs: &[Input], build: impl Fn(&mut Graph, &[Var]) -> Var) {
    let mut rng = eatc_tensor::rng_from_seed(99);
    let mut g = Graph::new(Threads::Single);
    let mut store = ParamStore::new();
    let make = |g: &mut Graph, ins: &[Input]| -> Vec<Var> {
        ins.iter()
            .map(|i| g.variable(&i.data, i.rows, i.cols))
            .collect()
    };
    let vars = make(&mut g, inputs);
    let out = build(&mut g, &vars);
    let (r, c) = g.shape(out);
    let weights: Vec<f32> = (0..r * c)
        .map(|_| rng.random::<f32>() * 2.0 - 1.0)
        .collect();
    g.backward_with_seed(out, &weights, &mut store);
    let analytic: Vec<Vec<f32>> = vars
        .iter()
        .zip(inputs)
        .map(|(&v, i)| {
            g.grad(v)
                .map(<[f32]>::to_vec)
                .unwrap_or_else(|| vec![0.0; i.data.len()])
        })
        .collect();
    let mut perturbed: Vec<Input> = inputs
        .iter()
        .map(|i| Input {
            data: i.data.clone(),
            rows: i.rows,
            cols: i.cols,
        })
        .collect();
    for k in 0..inputs.len() {
        for e in 0..inputs[k].data.len() {
            let x0 = inputs[k].data[e];
            let mut f = [0.0f64; 2];
            for (s, sign) in [1.0f32, -1.0].iter().enumerate() {
                perturbed[k].data[e] = x0 + sign * H;
                g.clear();
                let vs = make(&mut g, &perturbed);
                let o = build(&mut g, &vs);
                f[s] = contract(&g, o, &weights);
            }
            perturbed[k].data[e] = x0;
            let numeric = (f[0] - f[1]) / (2.0 * f64::from(H));
            let a = f64::from(analytic[k][e]);
            assert!(
                (a - numeric).abs() <= ATOL + RTOL * numeric.abs(),
                "{name}: input {k} element {e}: analytic {a}, numeric {numeric}"
            );
        }
    }
}

fn rng() -> eatc_tensor::Rng {
    eatc_tensor::rng_from_seed(7)
}

#[test]
fn matmul_all_transposes() {
    let mut r = rng();
    // op(a) is 3x4, op(b) is 4x5.
    for (ta, tb) in [
        (Transpose::No, Transpose::No),
        (Transpose::Yes, Transpose::No),
        (Transpose::No, Transpose::Yes),
        (Transpose::Yes, Transpose::Yes),
    ] {
        let a = match ta {
            Transpose::No => input(&mut r, 3, 4, -1.0, 1.0, 0.0),
            Transpose::Yes => input(&mut r, 4, 3, -1.0, 1.0, 0.0),
        };
        let b = match tb {
            Transpose::No => input(&mut r, 4, 5, -1.0, 1.0, 0.0),
            Transpose::Yes => input(&mut r, 5, 4, -1.0, 1.0, 0.0),
        };
        check(&format!("matmul {ta:?} {tb:?}"), &[a, b], |g, v| {
            g.matmul_t(v[0], ta, v[1], tb)
        });
    }
}

#[test]
fn matmul_same_operand_twice() {
    let mut r = rng();
    check(
        "x · xᵀ",
        &[input(&mut r, 3, 4, -1.0, 1.0, 0.0)],
        |g, v| g.matmul_t(v[0], Transpose::No, v[0], Transpose::Yes),
    );
}

#[test]
fn fused_linear_every_activation() {
    let mut r = rng();
    for act in [
        Activation::Identity,
        Activation::Relu,
        Activation::Tanh,
        Activation::Sigmoid,
    ] {
        let ins = [
            input(&mut r, 5, 3, -1.0, 1.0, 0.0),
            input(&mut r, 3, 4, -1.0, 1.0, 0.0),
            input(&mut r, 1, 4, -1.0, 1.0, 0.0),
        ];
        check(&format!("linear {act:?}"), &ins, |g, v| {
            g.linear(v[0], v[1], Some(v[2]), act)
        });
        let ins = [
            input(&mut r, 5, 3, -1.0, 1.0, 0.0),
            input(&mut r, 3, 4, -1.0, 1.0, 0.0),
        ];
        check(&format!("linear {act:?} no bias"), &ins, |g, v| {
            g.linear(v[0], v[1], None, act)
        });
    }
}

#[test]
fn binary_ops_with_broadcasting() {
    let mut r = rng();
    let shapes = [
        ((4, 3), (4, 3)),
        ((4, 3), (1, 3)),
        ((4, 3), (4, 1)),
        ((4, 3), (1, 1)),
        ((1, 3), (4, 3)),
        ((4, 1), (1, 3)),
    ];
    for (name, op) in [
        ("add", 0),
        ("sub", 1),
        ("mul", 2),
        ("div", 3),
        ("minimum", 4),
        ("maximum", 5),
    ] {
        for &((ar, ac), (br, bc)) in &shapes {
            // Division: keep b away from zero; min/max: distinct values.
            let a = input(&mut r, ar, ac, -1.0, 1.0, 0.0);
            let b = if op == 3 {
                input(&mut r, br, bc, 0.5, 1.5, 0.0)
            } else {
                input(&mut r, br, bc, -1.0, 1.0, 0.0)
            };
            let a = if op >= 4 {
                // Keep every a away from every b: no ties within the FD step.
                let mut a = a;
                for x in &mut a.data {
                    while b.data.iter().any(|y| (*x - y).abs() < 0.02) {
                        *x = r.random::<f32>() * 2.0 - 1.0;
                    }
                }
                a
            } else {
                a
            };
            check(
                &format!("{name} {ar}x{ac} {br}x{bc}"),
                &[a, b],
                |g, v| match op {
                    0 => g.add(v[0], v[1]),
                    1 => g.sub(v[0], v[1]),
                    2 => g.mul(v[0], v[1]),
                    3 => g.div(v[0], v[1]),
                    4 => g.minimum(v[0], v[1]),
                    _ => g.maximum(v[0], v[1]),
                },
            );
        }
    }
}

#[test]
fn same_input_on_both_sides() {
    let mut r = rng();
    check("x * x", &[input(&mut r, 3, 3, -1.0, 1.0, 0.0)], |g, v| {
        g.mul(v[0], v[0])
    });
    check(
        "x / x + x",
        &[input(&mut r, 3, 3, 0.5, 1.5, 0.0)],
        |g, v| {
            let d = g.div(v[0], v[0]);
            g.add(d, v[0])
        },
    );
}

#[test]
fn add_bias_and_scalar_ops() {
    let mut r = rng();
    let ins = [
        input(&mut r, 4, 3, -1.0, 1.0, 0.0),
        input(&mut r, 1, 3, -1.0, 1.0, 0.0),
    ];
    check("add_bias", &ins, |g, v| g.add_bias(v[0], v[1]));
    check("scalars", &[input(&mut r, 4, 3, -1.0, 1.0, 0.0)], |g, v| {
        let a = g.add_scalar(v[0], 0.7);
        let b = g.mul_scalar(a, -1.3);
        g.scalar_sub(2.0, b)
    });
}

#[test]
fn unary_ops() {
    let mut r = rng();
    let general = |r: &mut eatc_tensor::Rng| input(r, 4, 3, -2.0, 2.0, 0.05);
    let positive = |r: &mut eatc_tensor::Rng| input(r, 4, 3, 0.2, 2.0, 0.0);
    check("relu", &[general(&mut r)], |g, v| g.relu(v[0]));
    check("tanh", &[general(&mut r)], |g, v| g.tanh(v[0]));
    check("exp", &[general(&mut r)], |g, v| g.exp(v[0]));
    check("log", &[positive(&mut r)], |g, v| g.log(v[0]));
    check("softplus", &[general(&mut r)], |g, v| g.softplus(v[0]));
    check("sigmoid", &[general(&mut r)], |g, v| g.sigmoid(v[0]));
    check("square", &[general(&mut r)], |g, v| g.square(v[0]));
    check("sqrt", &[positive(&mut r)], |g, v| g.sqrt(v[0]));
    check("neg", &[general(&mut r)], |g, v| g.neg(v[0]));
    check("abs", &[general(&mut r)], |g, v| g.abs(v[0]));
    check("log1m_tanh_sq", &[general(&mut r)], |g, v| {
        g.log1m_tanh_sq(v[0])
    });
    check("clamp", &[general(&mut r)], |g, v| {
        g.clamp(v[0], -0.73, 0.61)
    });
}

#[test]
fn reductions() {
    let mut r = rng();
    let x = || input(&mut eatc_tensor::rng_from_seed(3), 4, 3, -1.0, 1.0, 0.0);
    let _ = &mut r;
    check("sum_all", &[x()], |g, v| g.sum_all(v[0]));
    check("mean_all", &[x()], |g, v| g.mean_all(v[0]));
    check("sum_per_row", &[x()], |g, v| g.sum_per_row(v[0]));
    check("mean_per_row", &[x()], |g, v| g.mean_per_row(v[0]));
    check("sum_per_col", &[x()], |g, v| g.sum_per_col(v[0]));
    check("mean_per_col", &[x()], |g, v| g.mean_per_col(v[0]));
}

#[test]
fn structural_ops() {
    let mut r = rng();
    let ins = [
        input(&mut r, 3, 2, -1.0, 1.0, 0.0),
        input(&mut r, 3, 4, -1.0, 1.0, 0.0),
        input(&mut r, 3, 1, -1.0, 1.0, 0.0),
    ];
    check("concat", &ins[..2], |g, v| g.concat(v[0], v[1]));
    check("concat_many", &ins, |g, v| g.concat_many(v));
    check(
        "slice_cols",
        &[input(&mut r, 3, 5, -1.0, 1.0, 0.0)],
        |g, v| g.slice_cols(v[0], 1, 4),
    );
    check("gather", &[input(&mut r, 4, 3, -1.0, 1.0, 0.0)], |g, v| {
        g.gather(v[0], &[2, 0, 1, 2])
    });
    check("softmax", &[input(&mut r, 3, 4, -2.0, 2.0, 0.0)], |g, v| {
        g.softmax(v[0])
    });
    check(
        "log_softmax",
        &[input(&mut r, 3, 4, -2.0, 2.0, 0.0)],
        |g, v| g.log_softmax(v[0]),
    );
}

#[test]
fn detach_stops_gradients() {
    let mut r = rng();
    check(
        "x * detach(x)",
        &[input(&mut r, 3, 3, -1.0, 1.0, 0.0)],
        |g, v| {
            // Numerically d/dx (x * x) = 2x but the detached copy is a constant,
            // so the check compares against ... the full derivative; build a
            // function whose numeric derivative equals the detached gradient:
            // detach(x) * c + x with the detached path multiplied by zero.
            let d = g.detach(v[0]);
            let z = g.mul_scalar(d, 0.0);
            g.add(z, v[0])
        },
    );
    let mut g = Graph::new(Threads::Single);
    let x = g.variable(&[1.0, 2.0], 1, 2);
    let d = g.detach(x);
    assert!(!g.requires_grad(d));
    let y = g.mul(x, d);
    let s = g.sum_all(y);
    g.backward(s, &mut ParamStore::new());
    // Gradient is the detached value only (not 2x).
    assert_eq!(g.grad(x).unwrap(), &[1.0, 2.0]);
}

#[test]
fn sac_helpers() {
    let mut r = rng();
    let ins = [
        input(&mut r, 4, 3, -1.0, 1.0, 0.0),
        input(&mut r, 4, 3, -1.0, 1.0, 0.0),
        input(&mut r, 1, 3, -1.0, 0.5, 0.0),
    ];
    check("gaussian_log_prob (broadcast log_std)", &ins, |g, v| {
        g.gaussian_log_prob(v[0], v[1], v[2])
    });
    check(
        "tanh_log_det_jacobian",
        &[input(&mut r, 4, 3, -3.0, 3.0, 0.0)],
        |g, v| g.tanh_log_det_jacobian(v[0]),
    );
    let ins = [
        input(&mut r, 4, 3, -1.0, 1.0, 0.0),
        input(&mut r, 4, 3, -1.0, 1.0, 0.0),
    ];
    check("mse_loss", &ins, |g, v| g.mse_loss(v[0], v[1]));
    // differences up to 2 against δ = 0.5: both the square and the linear part
    check("huber_loss", &ins, |g, v| g.huber_loss(v[0], v[1], 0.5));
}

#[test]
fn huber_loss_values() {
    let mut g = Graph::new(Threads::Single);
    let a = g.constant(&[0.0, 0.0, 0.0, 0.0], 1, 4);
    let b = g.constant(&[0.5, -0.5, 3.0, -2.0], 1, 4);
    let l = g.huber_loss(a, b, 1.0);
    // ½·0.25, ½·0.25, 1·(3 − ½), 1·(2 − ½), averaged
    let want = (0.125 + 0.125 + 2.5 + 1.5) / 4.0;
    assert!((g.scalar(l) - want).abs() < 1e-6, "{}", g.scalar(l));
}

#[test]
fn sac_helper_values() {
    let mut g = Graph::new(Threads::Single);
    // log N(0.5; 0.1, σ = e^0.2) summed over two identical features.
    let x = g.constant(&[0.5, 0.5], 1, 2);
    let m = g.constant(&[0.1, 0.1], 1, 2);
    let ls = g.constant(&[0.2, 0.2], 1, 2);
    let lp = g.gaussian_log_prob(x, m, ls);
    let s = 0.2f64.exp();
    let one = -0.5 * ((0.4 / s) * (0.4 / s)) - 0.2 - 0.5 * (2.0 * std::f64::consts::PI).ln();
    assert!((f64::from(g.scalar(lp)) - 2.0 * one).abs() < 1e-5);
    // The stable tanh correction agrees with the naive formula where that is
    // accurate, and stays finite where it is not.
    let u = g.constant(&[-3.0, -0.5, 0.0, 0.7, 2.5, 30.0], 1, 6);
    let l = g.log1m_tanh_sq(u);
    let vals = g.value(l).to_vec();
    for (k, &u) in [-3.0f64, -0.5, 0.0, 0.7, 2.5].iter().enumerate() {
        let naive = (1.0 - u.tanh().powi(2)).ln();
        assert!((f64::from(vals[k]) - naive).abs() < 1e-5, "u = {u}");
    }
    assert!(vals[5].is_finite() && vals[5] < -50.0);
    // softmax rows sum to one; log_softmax = log(softmax).
    let z = g.constant(&[1.0, 2.0, 3.0, -1.0, 0.0, 100.0], 2, 3);
    let sm = g.softmax(z);
    let lsm = g.log_softmax(z);
    let (sv, lv) = (g.value(sm).to_vec(), g.value(lsm).to_vec());
    for row in 0..2 {
        let s: f32 = sv[row * 3..row * 3 + 3].iter().sum();
        assert!((s - 1.0).abs() < 1e-6);
    }
    for k in 0..6 {
        assert!((sv[k].max(1e-30).ln() - lv[k]).abs() < 1e-4 || sv[k] < 1e-30);
    }
}

#[test]
fn whole_mlp_loss_wrt_parameters_and_input() {
    let mut rng = rng();
    let mut store = ParamStore::new();
    let net = Mlp::new(
        &mut store,
        "net",
        &[3, 6, 5, 2],
        &[Activation::Tanh, Activation::Relu, Activation::Identity],
        &mut rng,
    );
    let x = input(&mut rng, 4, 3, -1.0, 1.0, 0.0);
    let y = input(&mut rng, 4, 2, -1.0, 1.0, 0.0);
    let loss_of = |g: &mut Graph, store: &ParamStore, xv: &[f32]| -> (Var, Var) {
        let xi = g.variable(xv, 4, 3);
        let t = g.constant(&y.data, 4, 2);
        let p = net.forward(g, store, xi);
        (g.mse_loss(p, t), xi)
    };
    let mut g = Graph::new(Threads::Single);
    let (loss, xi) = loss_of(&mut g, &store, &x.data);
    store.zero_grad();
    g.backward(loss, &mut store);
    let dx = g.grad(xi).unwrap().to_vec();
    let grads: Vec<Vec<f32>> = store.ids().map(|id| store.grad(id).to_vec()).collect();
    let ids: Vec<_> = store.ids().collect();
    let mut probe = store.clone();
    let eval = |g: &mut Graph, s: &ParamStore, xv: &[f32]| -> f64 {
        g.clear();
        let (l, _) = loss_of(g, s, xv);
        f64::from(g.scalar(l))
    };
    let mut checked = 0;
    for (k, &id) in ids.iter().enumerate() {
        for e in 0..probe.value(id).len() {
            let v0 = probe.value(id)[e];
            probe.value_mut(id)[e] = v0 + H;
            let fp = eval(&mut g, &probe, &x.data);
            probe.value_mut(id)[e] = v0 - H;
            let fm = eval(&mut g, &probe, &x.data);
            probe.value_mut(id)[e] = v0;
            let numeric = (fp - fm) / (2.0 * f64::from(H));
            let a = f64::from(grads[k][e]);
            // The loss is a mean of 8 terms (~0.5), so f32 rounding in the
            // quotient is ~1e-5: a tighter tolerance than the op checks.
            assert!(
                (a - numeric).abs() <= 1e-3 + 1e-2 * numeric.abs(),
                "{} [{e}]: analytic {a}, numeric {numeric}",
                store.name(id)
            );
            checked += 1;
        }
    }
    assert_eq!(checked, store.num_scalars());
    let mut xp = x.data.clone();
    for e in 0..xp.len() {
        let v0 = xp[e];
        xp[e] = v0 + H;
        let fp = eval(&mut g, &store, &xp);
        xp[e] = v0 - H;
        let fm = eval(&mut g, &store, &xp);
        xp[e] = v0;
        let numeric = (fp - fm) / (2.0 * f64::from(H));
        assert!((f64::from(dx[e]) - numeric).abs() <= 1e-3 + 1e-2 * numeric.abs());
    }
}

#[test]
fn frozen_parameters_pass_gradients_to_inputs_only() {
    let mut rng = rng();
    let mut store = ParamStore::new();
    let net = Mlp::with_activations(
        &mut store,
        "q",
        &[2, 4, 1],
        Activation::Relu,
        Activation::Identity,
        &mut rng,
    );
    let mut g = Graph::new(Threads::Single);
    let x = g.variable(&[0.3, -0.2, 0.1, 0.9], 2, 2);
    let q = net.forward_frozen(&mut g, &store, x);
    let l = g.sum_all(q);
    store.zero_grad();
    g.backward(l, &mut store);
    assert!(g.grad(x).is_some());
    assert!(store.ids().all(|id| !store.has_grad(id)));
    // The frozen forward equals the trainable one, and so does the input
    // gradient (the weights are read in place in both).
    let dx_frozen = g.grad(x).unwrap().to_vec();
    g.clear();
    let x = g.variable(&[0.3, -0.2, 0.1, 0.9], 2, 2);
    let y = net.forward(&mut g, &store, x);
    let l = g.sum_all(y);
    store.zero_grad();
    g.backward(l, &mut store);
    assert_eq!(g.grad(x).unwrap(), dx_frozen.as_slice());
    let mut g2 = Graph::new(Threads::Single);
    let x2 = g2.constant(&[0.3, -0.2, 0.1, 0.9], 2, 2);
    let q2 = net.forward_frozen(&mut g2, &store, x2);
    assert_eq!(g.value(y), g2.value(q2));
}

#[test]
#[should_panic(expected = "changed since the forward pass")]
fn frozen_layers_reject_another_store_in_backward() {
    let mut rng = rng();
    let mut store = ParamStore::new();
    let net = Mlp::with_activations(
        &mut store,
        "q",
        &[2, 3, 1],
        Activation::Relu,
        Activation::Identity,
        &mut rng,
    );
    // Same names and shapes, other values: reading it would be wrong.
    let mut other = ParamStore::new();
    Mlp::with_activations(
        &mut other,
        "q",
        &[2, 3, 1],
        Activation::Relu,
        Activation::Identity,
        &mut rng,
    );
    let mut g = Graph::new(Threads::Single);
    let x = g.variable(&[0.3, -0.2], 1, 2);
    let q = net.forward_frozen(&mut g, &store, x);
    let l = g.sum_all(q);
    g.backward(l, &mut other);
}

#[test]
fn gradients_accumulate_until_zero_grad() {
    let mut store = ParamStore::new();
    let w = store.add("w", 1, 2, eatc_tensor::SaveLayout::AsIs, &[1.0, 2.0]);
    let mut g = Graph::new(Threads::Single);
    for round in 1..=2 {
        g.clear();
        let p = g.param(&store, w);
        let s = g.sum_all(p);
        g.backward(s, &mut store);
        assert_eq!(store.grad(w), &[round as f32, round as f32]);
    }
    store.zero_grad();
    assert_eq!(store.grad(w), &[0.0, 0.0]);
    assert!(!store.has_grad(w));
}

#[test]
#[should_panic(expected = "changed since the forward pass")]
fn backward_rejects_parameters_changed_after_forward() {
    let mut rng = rng();
    let mut store = ParamStore::new();
    let net = Mlp::with_activations(
        &mut store,
        "q",
        &[2, 3, 1],
        Activation::Relu,
        Activation::Identity,
        &mut rng,
    );
    let mut g = Graph::new(Threads::Single);
    let x = g.constant(&[0.1, 0.2], 1, 2);
    let q = net.forward(&mut g, &store, x);
    let l = g.sum_all(q);
    store.value_mut(net.layers()[0].weight)[0] += 1.0;
    g.backward(l, &mut store);
}

#[test]
fn linear_param_matches_linear_on_copied_parameters() {
    let mut rng = rng();
    let mut store = ParamStore::new();
    let lin = eatc_tensor::Linear::new(&mut store, "l", 3, 4, &mut rng);
    let x = input(&mut rng, 5, 3, -1.0, 1.0, 0.0);
    let mut g = Graph::new(Threads::Single);
    let xv = g.variable(&x.data, 5, 3);
    let a = g.linear_param(&store, xv, lin.weight, Some(lin.bias), Activation::Tanh);
    let w = g.param(&store, lin.weight);
    let b = g.param(&store, lin.bias);
    let c = g.linear(xv, w, Some(b), Activation::Tanh);
    assert_eq!(g.value(a), g.value(c));
    // Gradients through both paths: twice the single-path gradient.
    let sa = g.sum_all(a);
    let sc = g.sum_all(c);
    let both = g.sub(sa, sc);
    store.zero_grad();
    g.backward(both, &mut store);
    assert!(store.grad(lin.weight).iter().all(|v| v.abs() < 1e-6));
    assert!(g.grad(xv).unwrap().iter().all(|v| v.abs() < 1e-6));
}
