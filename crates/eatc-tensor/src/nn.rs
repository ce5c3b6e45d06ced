//! Layers: [`Linear`] and [`Mlp`], with PyTorch's default initialisation.

use crate::graph::{bias_act_inplace, Activation};
use crate::kernels::{gemm, Operand, Transpose};
use crate::{Graph, ParamId, ParamStore, Rng, SaveLayout, Threads, Var};

/// A fully connected layer `y = x · W + b`.
///
/// The weight is stored `[in_features, out_features]` row-major (so the
/// forward pass is one GEMM without transposes) and saved as PyTorch's
/// `nn.Linear` `weight` `[out_features, in_features]`; the bias is stored
/// `[1, out_features]` and saved as `[out_features]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Linear {
    /// The weight parameter (`{prefix}.weight`).
    pub weight: ParamId,
    /// The bias parameter (`{prefix}.bias`).
    pub bias: ParamId,
    /// Input features.
    pub in_features: usize,
    /// Output features.
    pub out_features: usize,
}

impl Linear {
    /// Add `{prefix}.weight` and `{prefix}.bias` to `store`, initialised like
    /// PyTorch's `nn.Linear`: weights Kaiming-uniform with `a = √5`, i.e.
    /// `U(−1/√in, 1/√in)`, and the bias `U(−1/√in, 1/√in)`.
    pub fn new(
        store: &mut ParamStore,
        prefix: &str,
        in_features: usize,
        out_features: usize,
        rng: &mut Rng,
    ) -> Self {
        // kaiming_uniform_(a=√5): gain = √(2 / (1 + 5)), bound = gain·√(3 / fan_in)
        // = 1/√fan_in; the bias bound is 1/√fan_in too.
        let bound = if in_features > 0 {
            1.0 / (in_features as f32).sqrt()
        } else {
            0.0
        };
        let weight = store.add_uniform(
            format!("{prefix}.weight"),
            in_features,
            out_features,
            SaveLayout::Transposed,
            bound,
            rng,
        );
        let bias = store.add_uniform(
            format!("{prefix}.bias"),
            1,
            out_features,
            SaveLayout::Vector,
            bound,
            rng,
        );
        Linear {
            weight,
            bias,
            in_features,
            out_features,
        }
    }

    /// `act(x · W + b)` as one fused node reading the weights in place
    /// ([`Graph::linear_param`]), with gradients into the store.
    pub fn forward(&self, g: &mut Graph, store: &ParamStore, x: Var, act: Activation) -> Var {
        g.linear_param(store, x, self.weight, Some(self.bias), act)
    }

    /// Like [`forward`](Self::forward) with the parameters frozen
    /// ([`Graph::linear_param_frozen`]): the weights are read in place,
    /// gradients reach `x` but not the store, and the backward pass computes
    /// no weight gradient. If gradients flow through `x`, pass this `store`
    /// (unchanged) to the backward pass.
    pub fn forward_frozen(
        &self,
        g: &mut Graph,
        store: &ParamStore,
        x: Var,
        act: Activation,
    ) -> Var {
        g.linear_param_frozen(store, x, self.weight, Some(self.bias), act)
    }
}

/// A multilayer perceptron: linear layers, each followed by its own
/// activation.
///
/// Parameter names follow PyTorch's `nn.Sequential` numbering under
/// `prefix`: layer modules and activation modules each take an index, so
/// `[38, 400, 400, 1]` with ReLU, ReLU, Identity under `critic.net` gives
/// `critic.net.0.*`, `critic.net.2.*`, `critic.net.4.*` — loadable into
/// `nn.Sequential(Linear, ReLU, Linear, ReLU, Linear)`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mlp {
    layers: Vec<Linear>,
    activations: Vec<Activation>,
}

impl Mlp {
    /// An MLP with layer sizes `sizes` (input first, output last) and one
    /// activation per layer (`activations.len() == sizes.len() - 1`).
    ///
    /// # Panics
    /// If the lengths do not match or `sizes.len() < 2`.
    pub fn new(
        store: &mut ParamStore,
        prefix: &str,
        sizes: &[usize],
        activations: &[Activation],
        rng: &mut Rng,
    ) -> Self {
        assert!(
            sizes.len() >= 2,
            "Mlp::new: need at least input and output sizes"
        );
        assert_eq!(
            activations.len(),
            sizes.len() - 1,
            "Mlp::new: one activation per layer"
        );
        let mut layers = Vec::with_capacity(activations.len());
        let mut index = 0;
        for (l, act) in activations.iter().enumerate() {
            let name = format!("{prefix}.{index}");
            layers.push(Linear::new(store, &name, sizes[l], sizes[l + 1], rng));
            index += 1 + usize::from(*act != Activation::Identity);
        }
        Mlp {
            layers,
            activations: activations.to_vec(),
        }
    }

    /// The common case: `hidden` activation after every hidden layer and
    /// `output` after the last.
    pub fn with_activations(
        store: &mut ParamStore,
        prefix: &str,
        sizes: &[usize],
        hidden: Activation,
        output: Activation,
        rng: &mut Rng,
    ) -> Self {
        assert!(
            sizes.len() >= 2,
            "Mlp: need at least input and output sizes"
        );
        let mut acts = vec![hidden; sizes.len() - 1];
        acts[sizes.len() - 2] = output;
        Self::new(store, prefix, sizes, &acts, rng)
    }

    /// The layers.
    pub fn layers(&self) -> &[Linear] {
        &self.layers
    }

    /// The activation after each layer.
    pub fn activations(&self) -> &[Activation] {
        &self.activations
    }

    /// Input features.
    pub fn in_features(&self) -> usize {
        self.layers[0].in_features
    }

    /// Output features.
    pub fn out_features(&self) -> usize {
        self.layers[self.layers.len() - 1].out_features
    }

    /// Multiply-accumulates of one forward pass for `batch` rows.
    pub fn forward_macs(&self, batch: usize) -> usize {
        self.layers
            .iter()
            .map(|l| batch * l.in_features * l.out_features)
            .sum()
    }

    /// Forward pass, gradients into the store.
    pub fn forward(&self, g: &mut Graph, store: &ParamStore, x: Var) -> Var {
        let mut h = x;
        for (l, act) in self.layers.iter().zip(&self.activations) {
            h = l.forward(g, store, h, *act);
        }
        h
    }

    /// Graph-free forward pass for acting: reads the weights in place (no
    /// tape, no parameter copies) and returns the `[batch, out]` output,
    /// row-major. `buffers` is reused across calls, so steady-state calls do
    /// not allocate.
    ///
    /// # Panics
    /// If `input.len() != batch * in_features`.
    pub fn infer<'b>(
        &self,
        store: &ParamStore,
        input: &[f32],
        batch: usize,
        buffers: &'b mut InferBuffers,
    ) -> &'b [f32] {
        assert_eq!(
            input.len(),
            batch * self.in_features(),
            "Mlp::infer: input has {} values, expected {batch} x {}",
            input.len(),
            self.in_features()
        );
        let par = buffers.threads.par();
        let InferBuffers { a, b, .. } = buffers;
        for (l, (layer, act)) in self.layers.iter().zip(&self.activations).enumerate() {
            let (src, dst): (&[f32], &mut Vec<f32>) = match l {
                0 => (input, a),
                _ if l % 2 == 1 => (a.as_slice(), b),
                _ => (b.as_slice(), a),
            };
            let n = layer.out_features;
            dst.resize(batch * n, 0.0);
            gemm(
                dst,
                batch,
                n,
                false,
                Operand::new(src, batch, layer.in_features, Transpose::No),
                Operand::new(
                    store.value(layer.weight),
                    layer.in_features,
                    n,
                    Transpose::No,
                ),
                par,
            );
            bias_act_inplace(dst, n, Some(store.value(layer.bias)), *act);
        }
        if self.layers.len() % 2 == 1 {
            a
        } else {
            b
        }
    }

    /// Forward pass with the parameters frozen (gradients reach `x` only).
    pub fn forward_frozen(&self, g: &mut Graph, store: &ParamStore, x: Var) -> Var {
        let mut h = x;
        for (l, act) in self.layers.iter().zip(&self.activations) {
            h = l.forward_frozen(g, store, h, *act);
        }
        h
    }
}

/// Reusable buffers (and the thread setting) for [`Mlp::infer`]. The
/// default is one thread.
#[derive(Debug, Clone)]
pub struct InferBuffers {
    a: Vec<f32>,
    b: Vec<f32>,
    threads: Threads,
}

impl InferBuffers {
    /// Empty buffers whose GEMMs use `threads`.
    pub fn new(threads: Threads) -> Self {
        InferBuffers {
            a: Vec::new(),
            b: Vec::new(),
            threads,
        }
    }
}

impl Default for InferBuffers {
    fn default() -> Self {
        InferBuffers::new(Threads::Single)
    }
}
