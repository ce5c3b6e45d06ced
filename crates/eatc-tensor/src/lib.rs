//! # eatc-tensor
//!
//! Dense `f32` 2-D tensors with tape-based reverse-mode autodiff, matrix
//! products through [faer](https://docs.rs/faer), and the small neural-network
//! toolkit EAT-C's learners need: [`Linear`], [`Mlp`], a [`ParamStore`] of
//! named parameters, [`Adam`]/AdamW, gradient clipping, Polyak updates and
//! safetensors checkpoints loadable by PyTorch.
//!
//! ```
//! use eatc_tensor::{Activation, Adam, AdamConfig, Graph, Mlp, ParamStore, Threads};
//!
//! // Fit y = 2x - 1 on 16 points with a tiny MLP.
//! let mut rng = eatc_tensor::rng_from_seed(0);
//! let mut store = ParamStore::new();
//! let net = Mlp::with_activations(
//!     &mut store, "net", &[1, 16, 1], Activation::Tanh, Activation::Identity, &mut rng,
//! );
//! let mut adam = Adam::new(&store, AdamConfig::with_lr(1e-2));
//! let xs: Vec<f32> = (0..16).map(|i| i as f32 / 8.0 - 1.0).collect();
//! let ys: Vec<f32> = xs.iter().map(|x| 2.0 * x - 1.0).collect();
//!
//! let mut g = Graph::new(Threads::Single);
//! let mut losses = Vec::new();
//! for _ in 0..200 {
//!     g.clear(); // keeps every buffer: steady-state steps do not allocate
//!     let x = g.constant(&xs, 16, 1);
//!     let y = g.constant(&ys, 16, 1);
//!     let pred = net.forward(&mut g, &store, x);
//!     let loss = g.mse_loss(pred, y);
//!     losses.push(g.scalar(loss));
//!     store.zero_grad();
//!     g.backward(loss, &mut store);
//!     adam.step(&mut store);
//! }
//! assert!(losses[199] < 0.05 * losses[0], "{} -> {}", losses[0], losses[199]);
//! ```
//!
//! ## Layout
//! Every value is a row-major matrix `rows × cols`: rows are the batch,
//! columns the features. A bias is a row vector `[1, c]`, a scalar `[1, 1]`.
//! Linear weights are stored `[in_features, out_features]` so that a layer
//! is `x · W` with no transpose; they are saved as PyTorch's
//! `[out_features, in_features]` ([`SaveLayout`]). Matrix products take
//! either side transposed as a faer view ([`Graph::matmul_t`]); nothing is
//! copied.
//!
//! ## Operations
//! All on [`Graph`], recorded and evaluated at once:
//! - inputs: [`constant`](Graph::constant), [`full`](Graph::full),
//!   [`variable`](Graph::variable) (a leaf with a gradient),
//!   [`param`](Graph::param) / [`param_frozen`](Graph::param_frozen),
//!   [`detach`](Graph::detach);
//! - products: [`matmul`](Graph::matmul), [`matmul_t`](Graph::matmul_t)
//!   (either side transposed), the fused layers [`linear`](Graph::linear)
//!   and [`linear_param`](Graph::linear_param) (`act(x·W + b)`, weights read
//!   in place from the store), [`linear_param_frozen`](Graph::linear_param_frozen)
//!   (the same, gradients to `x` only: no weight gradient is computed);
//! - elementwise, broadcasting: `add`, `sub`, `mul`, `div`, `minimum`,
//!   `maximum`, [`add_bias`](Graph::add_bias); with a scalar: `add_scalar`,
//!   `mul_scalar`, `scalar_sub`; unary: `relu`, `tanh`, `exp`, `log`,
//!   `softplus`, `sigmoid`, `square`, `sqrt`, `neg`, `abs`, `clamp`,
//!   [`log1m_tanh_sq`](Graph::log1m_tanh_sq);
//! - reductions: `sum_all`, `mean_all`, `sum_per_row`, `mean_per_row`,
//!   `sum_per_col`, `mean_per_col`;
//! - structure: [`concat`](Graph::concat), `concat_many`,
//!   [`slice_cols`](Graph::slice_cols), [`gather`](Graph::gather) (one
//!   column per row), `softmax`, `log_softmax` along features;
//! - composites: [`mse_loss`](Graph::mse_loss),
//!   [`gaussian_log_prob`](Graph::gaussian_log_prob),
//!   [`tanh_log_det_jacobian`](Graph::tanh_log_det_jacobian);
//! - reverse pass: [`backward`](Graph::backward) from a `[1, 1]` loss or
//!   [`backward_with_seed`](Graph::backward_with_seed) from any output.
//!
//! For acting, [`Mlp::infer`] runs a network without a tape.
//!
//! ## Buffers and allocation
//! [`Graph::clear`] forgets the nodes and keeps the buffers; the `i`-th node
//! of the next step reuses the `i`-th node's value and gradient buffers, so a
//! training step that records the same computation as the previous one
//! allocates nothing (tested with a counting allocator). Gradients are
//! written, not accumulated, on their first write after
//! [`ParamStore::zero_grad`] or a new backward pass, so no buffer is
//! zero-filled.
//!
//! ## Threads
//! A [`Graph`] holds a [`Threads`] setting for its GEMMs; [`Threads::Single`]
//! is deterministic. There is no global state: graphs, stores and optimisers
//! are `Send`, so independent networks train on separate threads.

mod backward;
mod error;
mod graph;
#[cfg(feature = "safetensors")]
mod io;
mod kernels;
mod nn;
mod optim;
mod param;
mod threads;

pub use error::TensorError;
pub use faer::Par;
pub use graph::{Activation, Graph, Var};
pub use kernels::Transpose;
pub use nn::{InferBuffers, Linear, Mlp};
pub use optim::{Adam, AdamConfig, WeightDecay};
pub use param::{ParamId, ParamStore, SaveLayout};
pub use threads::Threads;

/// The random-number generator every initialiser takes: ChaCha8, seeded with
/// [`rng_from_seed`]. The same type as `eatc_core::Rng`, so a caller passes
/// one generator to both crates; `eatc-tensor` names `rand_chacha` itself and
/// depends on no workspace crate.
pub type Rng = rand_chacha::ChaCha8Rng;

/// Make an [`Rng`] from a seed (`SeedableRng::seed_from_u64`, as
/// `eatc_core::rng_from_seed`).
pub fn rng_from_seed(seed: u64) -> Rng {
    use rand::SeedableRng;
    Rng::seed_from_u64(seed)
}

#[cfg(test)]
mod send_tests {
    fn assert_send<T: Send + Sync>() {}

    #[test]
    fn core_types_are_send_and_sync() {
        assert_send::<super::Graph>();
        assert_send::<super::ParamStore>();
        assert_send::<super::Adam>();
        assert_send::<super::Mlp>();
    }
}
