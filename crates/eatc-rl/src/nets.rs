//! Network builders on `eatc-tensor`: plain ReLU MLPs and the grid
//! architecture of docs/DESIGN.md §3 / paper App. B.
//!
//! A [`Net`] records its forward pass on a [`Graph`] (with gradients into
//! its [`ParamStore`], or frozen) and also has a tape-free
//! [`Net::infer`] for acting on a handful of rows without recording
//! anything.

use crate::config::GridNetConfig;
use eatc_core::Rng;
use eatc_tensor::{Activation, Graph, Linear, Mlp, ParamStore, Var};

/// A ReLU MLP `in → hidden… → out` with an identity output layer.
pub fn relu_mlp(
    store: &mut ParamStore,
    prefix: &str,
    input: usize,
    hidden: &[usize],
    output: usize,
    rng: &mut Rng,
) -> Mlp {
    let mut sizes = Vec::with_capacity(hidden.len() + 2);
    sizes.push(input);
    sizes.extend_from_slice(hidden);
    sizes.push(output);
    Mlp::with_activations(
        store,
        prefix,
        &sizes,
        Activation::Relu,
        Activation::Identity,
        rng,
    )
}

/// The grid network: the input's first `view_dim` features go through the
/// view encoder (default widths 64, 64, 32), the rest (inventory one-hot
/// and any appended goal features) through the inventory encoder (16, 16,
/// 16); both with ReLU after every layer. Their codes are concatenated and
/// the head (16, out) maps them to logits or Q-values (ReLU inside, identity
/// at the output).
///
/// Parameter names: `{prefix}.view.*`, `{prefix}.inventory.*`,
/// `{prefix}.head.*` (PyTorch `nn.Sequential` numbering).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GridNet {
    /// View encoder.
    pub view: Mlp,
    /// Inventory (+ goal) encoder.
    pub inventory: Mlp,
    /// Head on the concatenated codes.
    pub head: Mlp,
    view_dim: usize,
    input: usize,
}

impl GridNet {
    /// Build the network for inputs of `input` features (`input >
    /// cfg.view_dim`) and `output` outputs.
    ///
    /// # Panics
    /// If `input <= cfg.view_dim` (there must be an inventory part) or a
    /// width list is empty (validate the config first).
    pub fn new(
        store: &mut ParamStore,
        prefix: &str,
        cfg: &GridNetConfig,
        input: usize,
        output: usize,
        rng: &mut Rng,
    ) -> Self {
        assert!(
            input > cfg.view_dim,
            "GridNet: input {input} must exceed view_dim {}",
            cfg.view_dim
        );
        let enc =
            |store: &mut ParamStore, name: &str, i: usize, widths: &[usize], rng: &mut Rng| {
                let mut sizes = vec![i];
                sizes.extend_from_slice(widths);
                Mlp::with_activations(store, name, &sizes, Activation::Relu, Activation::Relu, rng)
            };
        let view = enc(
            store,
            &format!("{prefix}.view"),
            cfg.view_dim,
            &cfg.view_hidden,
            rng,
        );
        let inventory = enc(
            store,
            &format!("{prefix}.inventory"),
            input - cfg.view_dim,
            &cfg.inventory_hidden,
            rng,
        );
        let code = view.out_features() + inventory.out_features();
        let head = relu_mlp(
            store,
            &format!("{prefix}.head"),
            code,
            &cfg.head_hidden,
            output,
            rng,
        );
        GridNet {
            view,
            inventory,
            head,
            view_dim: cfg.view_dim,
            input,
        }
    }

    /// Number of leading view features.
    pub fn view_dim(&self) -> usize {
        self.view_dim
    }

    /// The concatenated encoder codes `[view code | inventory code]` (the
    /// part of the network the agent and the EG share in App. B).
    pub fn encode(&self, g: &mut Graph, store: &ParamStore, x: Var, frozen: bool) -> Var {
        let v = g.slice_cols(x, 0, self.view_dim);
        let i = g.slice_cols(x, self.view_dim, self.input);
        let (hv, hi) = if frozen {
            (
                self.view.forward_frozen(g, store, v),
                self.inventory.forward_frozen(g, store, i),
            )
        } else {
            (
                self.view.forward(g, store, v),
                self.inventory.forward(g, store, i),
            )
        };
        g.concat(hv, hi)
    }
}

/// A network: a plain MLP or the grid architecture.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Net {
    /// ReLU MLP.
    Mlp(Mlp),
    /// Grid network.
    Grid(GridNet),
}

impl Net {
    /// A ReLU MLP or, with `grid = Some(cfg)`, a [`GridNet`].
    pub fn build(
        store: &mut ParamStore,
        prefix: &str,
        input: usize,
        hidden: &[usize],
        grid: Option<&GridNetConfig>,
        output: usize,
        rng: &mut Rng,
    ) -> Self {
        match grid {
            None => Net::Mlp(relu_mlp(store, prefix, input, hidden, output, rng)),
            Some(cfg) => Net::Grid(GridNet::new(store, prefix, cfg, input, output, rng)),
        }
    }

    /// Input features.
    pub fn in_features(&self) -> usize {
        match self {
            Net::Mlp(m) => m.in_features(),
            Net::Grid(g) => g.input,
        }
    }

    /// The output layer.
    pub fn output_layer(&self) -> &Linear {
        let mlp = match self {
            Net::Mlp(m) => m,
            Net::Grid(g) => &g.head,
        };
        mlp.layers().last().expect("a net has an output layer")
    }

    /// Output features.
    pub fn out_features(&self) -> usize {
        match self {
            Net::Mlp(m) => m.out_features(),
            Net::Grid(g) => g.head.out_features(),
        }
    }

    /// Forward pass with gradients into the store.
    pub fn forward(&self, g: &mut Graph, store: &ParamStore, x: Var) -> Var {
        match self {
            Net::Mlp(m) => m.forward(g, store, x),
            Net::Grid(n) => {
                let c = n.encode(g, store, x, false);
                n.head.forward(g, store, c)
            }
        }
    }

    /// Forward pass with frozen parameters (gradients reach `x` only).
    pub fn forward_frozen(&self, g: &mut Graph, store: &ParamStore, x: Var) -> Var {
        match self {
            Net::Mlp(m) => m.forward_frozen(g, store, x),
            Net::Grid(n) => {
                let c = n.encode(g, store, x, true);
                n.head.forward_frozen(g, store, c)
            }
        }
    }

    /// Multiply-accumulates of one forward pass over `batch` rows.
    pub fn forward_macs(&self, batch: usize) -> usize {
        match self {
            Net::Mlp(m) => m.forward_macs(batch),
            Net::Grid(n) => {
                n.view.forward_macs(batch)
                    + n.inventory.forward_macs(batch)
                    + n.head.forward_macs(batch)
            }
        }
    }

    /// Tape-free forward pass of one row `x` into `out` (acting). `scratch`
    /// is reused between calls.
    pub fn infer(
        &self,
        store: &ParamStore,
        x: &[f32],
        scratch: &mut InferScratch,
        out: &mut [f32],
    ) {
        match self {
            Net::Mlp(m) => mlp_infer(m, store, x, &mut scratch.a, &mut scratch.b, out),
            Net::Grid(n) => {
                let (v, i) = x.split_at(n.view_dim);
                let mut code = std::mem::take(&mut scratch.code);
                code.resize(n.view.out_features() + n.inventory.out_features(), 0.0);
                let (cv, ci) = code.split_at_mut(n.view.out_features());
                mlp_infer(&n.view, store, v, &mut scratch.a, &mut scratch.b, cv);
                mlp_infer(&n.inventory, store, i, &mut scratch.a, &mut scratch.b, ci);
                mlp_infer(&n.head, store, &code, &mut scratch.a, &mut scratch.b, out);
                scratch.code = code;
            }
        }
    }
}

/// Reusable buffers of [`Net::infer`].
#[derive(Debug, Clone, Default)]
pub struct InferScratch {
    a: Vec<f32>,
    b: Vec<f32>,
    code: Vec<f32>,
}

pub(crate) fn linear_row(
    l: &Linear,
    store: &ParamStore,
    x: &[f32],
    act: Activation,
    out: &mut [f32],
) {
    let w = store.value(l.weight); // [in, out] row-major
    let b = store.value(l.bias);
    let n = l.out_features;
    out[..n].copy_from_slice(&b[..n]);
    for (i, &xi) in x.iter().enumerate().take(l.in_features) {
        if xi == 0.0 {
            continue;
        }
        let row = &w[i * n..(i + 1) * n];
        for (o, &wij) in out[..n].iter_mut().zip(row) {
            *o += xi * wij;
        }
    }
    for o in &mut out[..n] {
        *o = match act {
            Activation::Identity => *o,
            Activation::Relu => o.max(0.0),
            Activation::Tanh => o.tanh(),
            Activation::Sigmoid => 1.0 / (1.0 + (-*o).exp()),
        };
    }
}

pub(crate) fn mlp_infer(
    m: &Mlp,
    store: &ParamStore,
    x: &[f32],
    a: &mut Vec<f32>,
    b: &mut Vec<f32>,
    out: &mut [f32],
) {
    let layers = m.layers();
    let acts = m.activations();
    assert_eq!(x.len(), m.in_features(), "Net::infer: input length");
    assert_eq!(out.len(), m.out_features(), "Net::infer: output length");
    let last = layers.len() - 1;
    a.clear();
    a.extend_from_slice(x);
    for (k, (l, act)) in layers.iter().zip(acts).enumerate() {
        if k == last {
            linear_row(l, store, a, *act, out);
        } else {
            b.resize(l.out_features, 0.0);
            linear_row(l, store, a, *act, b);
            std::mem::swap(a, b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eatc_tensor::Threads;

    #[test]
    fn infer_matches_the_tape_for_mlp_and_grid_net() {
        let mut rng = eatc_core::rng_from_seed(2);
        let mut store = ParamStore::new();
        let cfg = GridNetConfig {
            view_dim: 10,
            ..GridNetConfig::default()
        };
        let nets = [
            Net::build(&mut store, "mlp", 14, &[32, 32], None, 5, &mut rng),
            Net::build(&mut store, "grid", 14, &[], Some(&cfg), 5, &mut rng),
        ];
        assert!(store.id("grid.view.4.weight").is_some());
        assert!(store.id("grid.head.2.bias").is_some());
        let x: Vec<f32> = (0..14).map(|i| (i as f32 * 0.37).sin()).collect();
        for net in &nets {
            let mut g = Graph::new(Threads::Single);
            let xv = g.constant(&x, 1, 14);
            let y = net.forward_frozen(&mut g, &store, xv);
            let mut out = vec![0.0; 5];
            net.infer(&store, &x, &mut InferScratch::default(), &mut out);
            for (a, b) in out.iter().zip(g.value(y)) {
                assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            }
        }
    }
}
