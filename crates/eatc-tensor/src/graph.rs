//! The tape: eager forward evaluation, recorded for reverse-mode autodiff.

use faer::Par;

use crate::kernels::{col_sums, gemm, sigmoid, softplus, Operand, Transpose};
use crate::{ParamId, ParamStore, Threads};

/// The activation after a layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Activation {
    /// No activation.
    #[default]
    Identity,
    /// `max(x, 0)`.
    Relu,
    /// `tanh(x)`.
    Tanh,
    /// Logistic sigmoid.
    Sigmoid,
}

/// A handle to a value recorded on a [`Graph`]. Valid until the next
/// [`Graph::clear`] (using a stale handle panics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Var {
    pub(crate) idx: u32,
    pub(crate) generation: u32,
}

impl Var {
    /// The node index on the tape.
    pub fn index(self) -> usize {
        self.idx as usize
    }
}

/// Elementwise one-input functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Unary {
    Relu,
    Tanh,
    Exp,
    Log,
    Softplus,
    Sigmoid,
    Square,
    Sqrt,
    Neg,
    Abs,
    /// `log(1 - tanh(x)^2)`, computed as `2 (log 2 - x - softplus(-2x))`.
    Log1mTanhSq,
}

/// Elementwise two-input functions (with broadcasting).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Binary {
    Add,
    Sub,
    Mul,
    Div,
    Min,
    Max,
}

/// Reductions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Reduce {
    SumAll,
    MeanAll,
    /// Per row: `[r, c] -> [r, 1]`.
    SumRow,
    MeanRow,
    /// Per column: `[r, c] -> [1, c]`.
    SumCol,
    MeanCol,
}

#[derive(Debug, Clone, Copy)]
pub(crate) enum Op {
    /// Constant input or trainable leaf.
    Leaf,
    /// A parameter of the store passed to backward.
    Param(ParamId),
    MatMul {
        a: Var,
        ta: Transpose,
        b: Var,
        tb: Transpose,
    },
    /// `act(x · w + b)`, `w` stored `[in, out]`, `b` `[1, out]`.
    Linear {
        x: Var,
        w: Var,
        b: Option<Var>,
        act: Activation,
    },
    /// `act(x · W + b)` reading `W`, `b` in place from the store whose
    /// version was `version` when recorded; with `frozen`, gradients reach
    /// `x` only.
    LinearParam {
        x: Var,
        w: ParamId,
        b: Option<ParamId>,
        act: Activation,
        version: u64,
        frozen: bool,
    },
    Unary {
        x: Var,
        f: Unary,
    },
    Binary {
        a: Var,
        b: Var,
        f: Binary,
    },
    AddScalar {
        x: Var,
    },
    MulScalar {
        x: Var,
        s: f32,
    },
    Clamp {
        x: Var,
        lo: f32,
        hi: f32,
    },
    Reduce {
        x: Var,
        r: Reduce,
    },
    /// Concatenation along features of `var_args[start..start + n]`.
    Concat {
        start: u32,
        n: u32,
    },
    SliceCols {
        x: Var,
        start: u32,
    },
    /// `out[i] = x[i, idx_args[start + i]]`.
    Gather {
        x: Var,
        start: u32,
    },
    Softmax {
        x: Var,
    },
    LogSoftmax {
        x: Var,
    },
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    pub op: Op,
    pub rows: usize,
    pub cols: usize,
    pub requires_grad: bool,
}

/// A tape of dense `f32` matrices with reverse-mode autodiff.
///
/// Every value is a row-major 2-D matrix `rows × cols`, rows being the batch
/// and columns the features; a row vector `[1, c]` is a bias, `[1, 1]` a
/// scalar. Operations are evaluated eagerly when recorded, so
/// [`value`](Self::value) is available at once; [`backward`](Self::backward)
/// then walks the tape in reverse.
///
/// Buffers are reused: [`clear`](Self::clear) forgets the nodes but keeps
/// every value and gradient buffer, so recording the same computation again
/// (the next training step) allocates nothing. A graph is `Send`: two
/// graphs with two [`ParamStore`]s can be driven from two threads at once.
///
/// Binary elementwise operations broadcast: each dimension of each operand
/// is either the output's or 1.
#[derive(Debug)]
pub struct Graph {
    pub(crate) nodes: Vec<Node>,
    pub(crate) values: Vec<Vec<f32>>,
    pub(crate) grads: Vec<Vec<f32>>,
    pub(crate) grad_live: Vec<bool>,
    pub(crate) var_args: Vec<Var>,
    pub(crate) idx_args: Vec<u32>,
    pub(crate) scalars: Vec<f32>,
    pub(crate) scratch: Vec<f32>,
    pub(crate) seed: Vec<f32>,
    pub(crate) threads: Threads,
    pub(crate) par: Par,
    pub(crate) generation: u32,
}

impl Default for Graph {
    fn default() -> Self {
        Graph::new(Threads::Single)
    }
}

impl Graph {
    /// An empty graph whose matrix products use `threads`.
    pub fn new(threads: Threads) -> Self {
        Graph {
            nodes: Vec::new(),
            values: Vec::new(),
            grads: Vec::new(),
            grad_live: Vec::new(),
            var_args: Vec::new(),
            idx_args: Vec::new(),
            scalars: Vec::new(),
            scratch: Vec::new(),
            seed: Vec::new(),
            threads,
            par: threads.par(),
            generation: 0,
        }
    }

    /// The thread setting.
    pub fn threads(&self) -> Threads {
        self.threads
    }

    /// Change the thread setting.
    pub fn set_threads(&mut self, threads: Threads) {
        self.threads = threads;
        self.par = threads.par();
    }

    /// Forget all nodes, keeping every buffer for reuse. Handles from before
    /// become invalid.
    pub fn clear(&mut self) {
        self.nodes.clear();
        self.var_args.clear();
        self.idx_args.clear();
        self.scalars.clear();
        self.generation = self.generation.wrapping_add(1);
    }

    /// Number of nodes on the tape.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the tape is empty.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    #[inline]
    pub(crate) fn check(&self, v: Var) -> usize {
        assert!(
            v.generation == self.generation && (v.idx as usize) < self.nodes.len(),
            "stale or foreign Var {v:?} (graph generation {})",
            self.generation
        );
        v.idx as usize
    }

    /// The shape `(rows, cols)` of a value.
    pub fn shape(&self, v: Var) -> (usize, usize) {
        let n = &self.nodes[self.check(v)];
        (n.rows, n.cols)
    }

    /// The value (row-major).
    pub fn value(&self, v: Var) -> &[f32] {
        &self.values[self.check(v)]
    }

    /// The single value of a `[1, 1]` node.
    pub fn scalar(&self, v: Var) -> f32 {
        let i = self.check(v);
        assert_eq!(self.values[i].len(), 1, "Graph::scalar on a non-scalar");
        self.values[i][0]
    }

    /// The gradient of the last backward pass with respect to `v` (a leaf
    /// made with [`Graph::variable`] or any intermediate value), or `None`
    /// if no gradient reached it. Parameters' gradients are in the
    /// [`ParamStore`].
    pub fn grad(&self, v: Var) -> Option<&[f32]> {
        let i = self.check(v);
        if self.grad_live.get(i).copied().unwrap_or(false) {
            Some(&self.grads[i])
        } else {
            None
        }
    }

    /// Whether gradients flow into `v`.
    pub fn requires_grad(&self, v: Var) -> bool {
        self.nodes[self.check(v)].requires_grad
    }

    /// Record a node whose value `fill` writes (the buffer is resized to
    /// `rows * cols` and holds stale data on entry).
    fn push(
        &mut self,
        op: Op,
        rows: usize,
        cols: usize,
        requires_grad: bool,
        fill: impl FnOnce(&Self, &mut [f32]),
    ) -> Var {
        let idx = self.nodes.len();
        if self.values.len() <= idx {
            self.values.push(Vec::new());
            self.grads.push(Vec::new());
            self.grad_live.push(false);
        }
        let mut buf = std::mem::take(&mut self.values[idx]);
        buf.resize(rows * cols, 0.0);
        fill(self, &mut buf);
        self.values[idx] = buf;
        self.grad_live[idx] = false;
        self.nodes.push(Node {
            op,
            rows,
            cols,
            requires_grad,
        });
        Var {
            idx: u32::try_from(idx).expect("graph too large"),
            generation: self.generation,
        }
    }

    fn node(&self, v: Var) -> Node {
        self.nodes[self.check(v)]
    }

    // ---------------------------------------------------------------- inputs

    /// A constant input `rows × cols` (row-major); no gradient flows into it.
    pub fn constant(&mut self, data: &[f32], rows: usize, cols: usize) -> Var {
        assert_eq!(data.len(), rows * cols, "Graph::constant: data length");
        self.push(Op::Leaf, rows, cols, false, |_, out| {
            out.copy_from_slice(data)
        })
    }

    /// A constant input filled with one value.
    pub fn full(&mut self, value: f32, rows: usize, cols: usize) -> Var {
        self.push(Op::Leaf, rows, cols, false, |_, out| out.fill(value))
    }

    /// A leaf that receives a gradient (read it with [`Graph::grad`]).
    pub fn variable(&mut self, data: &[f32], rows: usize, cols: usize) -> Var {
        assert_eq!(data.len(), rows * cols, "Graph::variable: data length");
        self.push(Op::Leaf, rows, cols, true, |_, out| {
            out.copy_from_slice(data)
        })
    }

    /// A trainable parameter: its value is copied onto the tape and
    /// [`backward`](Self::backward) adds its gradient into `store`.
    pub fn param(&mut self, store: &ParamStore, id: ParamId) -> Var {
        let (rows, cols) = store.shape(id);
        let v = store.value(id);
        self.push(Op::Param(id), rows, cols, true, |_, out| {
            out.copy_from_slice(v)
        })
    }

    /// A parameter used as a constant: gradients flow through it to other
    /// inputs but not into the store (e.g. the critic inside the actor loss).
    pub fn param_frozen(&mut self, store: &ParamStore, id: ParamId) -> Var {
        let (rows, cols) = store.shape(id);
        self.constant(store.value(id), rows, cols)
    }

    /// A copy of `x` that stops gradients (`detach`).
    pub fn detach(&mut self, x: Var) -> Var {
        let n = self.node(x);
        let xi = x.index();
        self.push(Op::Leaf, n.rows, n.cols, false, |g, out| {
            out.copy_from_slice(&g.values[xi])
        })
    }

    // --------------------------------------------------------------- products

    /// Matrix product `a · b`.
    pub fn matmul(&mut self, a: Var, b: Var) -> Var {
        self.matmul_t(a, Transpose::No, b, Transpose::No)
    }

    /// Matrix product with either side transposed: `op(a) · op(b)`.
    pub fn matmul_t(&mut self, a: Var, ta: Transpose, b: Var, tb: Transpose) -> Var {
        let na = self.node(a);
        let nb = self.node(b);
        let oa = Operand::new(&[], na.rows, na.cols, ta);
        let ob = Operand::new(&[], nb.rows, nb.cols, tb);
        assert_eq!(
            oa.op_cols(),
            ob.op_rows(),
            "matmul: inner dimensions {}x{} · {}x{}",
            oa.op_rows(),
            oa.op_cols(),
            ob.op_rows(),
            ob.op_cols()
        );
        let (m, n) = (oa.op_rows(), ob.op_cols());
        let (ai, bi) = (a.index(), b.index());
        let rg = na.requires_grad || nb.requires_grad;
        self.push(Op::MatMul { a, ta, b, tb }, m, n, rg, |g, out| {
            let lhs = Operand::new(&g.values[ai], na.rows, na.cols, ta);
            let rhs = Operand::new(&g.values[bi], nb.rows, nb.cols, tb);
            gemm(out, m, n, false, lhs, rhs, g.par);
        })
    }

    /// A fused linear layer `act(x · w + b)`: `x` is `[n, in]`, `w` is
    /// `[in, out]` (the store's layout of linear weights), `b` is `[1, out]`.
    /// One GEMM and one pass for bias and activation; the backward pass
    /// applies the activation's derivative from the output (ReLU as a mask).
    pub fn linear(&mut self, x: Var, w: Var, b: Option<Var>, act: Activation) -> Var {
        let nx = self.node(x);
        let nw = self.node(w);
        assert_eq!(
            nx.cols, nw.rows,
            "linear: input has {} features, weight is {}x{}",
            nx.cols, nw.rows, nw.cols
        );
        let (m, n) = (nx.rows, nw.cols);
        let mut rg = nx.requires_grad || nw.requires_grad;
        let bi = b.map(|b| {
            let nb = self.node(b);
            assert!(
                nb.rows == 1 && nb.cols == n,
                "linear: bias is {}x{}, expected 1x{n}",
                nb.rows,
                nb.cols
            );
            rg |= nb.requires_grad;
            b.index()
        });
        let (xi, wi) = (x.index(), w.index());
        self.push(Op::Linear { x, w, b, act }, m, n, rg, |g, out| {
            let lhs = Operand::new(&g.values[xi], nx.rows, nx.cols, Transpose::No);
            let rhs = Operand::new(&g.values[wi], nw.rows, nw.cols, Transpose::No);
            gemm(out, m, n, false, lhs, rhs, g.par);
            let bias = bi.map(|i| g.values[i].as_slice());
            bias_act_inplace(out, n, bias, act);
        })
    }

    /// The fused linear layer `act(x · W + b)` with `W` (`[in, out]`) and
    /// `b` (`[1, out]`) read in place from `store`: nothing is copied onto
    /// the tape, and [`backward`](Self::backward) adds their gradients into
    /// the store. `store` must be the store passed to backward, with
    /// unchanged values (checked with [`ParamStore::version`]).
    pub fn linear_param(
        &mut self,
        store: &ParamStore,
        x: Var,
        weight: ParamId,
        bias: Option<ParamId>,
        act: Activation,
    ) -> Var {
        self.linear_param_impl(store, x, weight, bias, act, false)
    }

    /// [`linear_param`](Self::linear_param) with the parameters frozen:
    /// the weights are read in place (nothing is copied onto the tape) and
    /// gradients reach `x` only — the backward pass computes no weight or
    /// bias gradient. If gradients flow through it, `store` (unchanged) must
    /// be the store passed to backward.
    pub fn linear_param_frozen(
        &mut self,
        store: &ParamStore,
        x: Var,
        weight: ParamId,
        bias: Option<ParamId>,
        act: Activation,
    ) -> Var {
        self.linear_param_impl(store, x, weight, bias, act, true)
    }

    fn linear_param_impl(
        &mut self,
        store: &ParamStore,
        x: Var,
        weight: ParamId,
        bias: Option<ParamId>,
        act: Activation,
        frozen: bool,
    ) -> Var {
        let nx = self.node(x);
        let (wr, wc) = store.shape(weight);
        assert_eq!(
            nx.cols,
            wr,
            "linear_param: input has {} features, `{}` is {wr}x{wc}",
            nx.cols,
            store.name(weight)
        );
        let bv = bias.map(|b| {
            let (br, bc) = store.shape(b);
            assert!(
                br == 1 && bc == wc,
                "linear_param: bias `{}` is {br}x{bc}, expected 1x{wc}",
                store.name(b)
            );
            store.value(b)
        });
        let (m, n) = (nx.rows, wc);
        let xi = x.index();
        let wv = store.value(weight);
        let op = Op::LinearParam {
            x,
            w: weight,
            b: bias,
            act,
            version: store.version(),
            frozen,
        };
        let rg = !frozen || nx.requires_grad;
        self.push(op, m, n, rg, |g, out| {
            let lhs = Operand::new(&g.values[xi], nx.rows, nx.cols, Transpose::No);
            let rhs = Operand::new(wv, wr, wc, Transpose::No);
            gemm(out, m, n, false, lhs, rhs, g.par);
            bias_act_inplace(out, n, bv, act);
        })
    }

    // ------------------------------------------------------------ elementwise

    fn unary(&mut self, x: Var, f: Unary) -> Var {
        let nx = self.node(x);
        let xi = x.index();
        self.push(
            Op::Unary { x, f },
            nx.rows,
            nx.cols,
            nx.requires_grad,
            |g, out| unary_forward(f, &g.values[xi], out),
        )
    }

    /// `max(x, 0)`.
    pub fn relu(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Relu)
    }
    /// `tanh(x)`.
    pub fn tanh(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Tanh)
    }
    /// `exp(x)`.
    pub fn exp(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Exp)
    }
    /// Natural logarithm.
    pub fn log(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Log)
    }
    /// `log(1 + exp(x))`, computed stably.
    pub fn softplus(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Softplus)
    }
    /// Logistic sigmoid.
    pub fn sigmoid(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Sigmoid)
    }
    /// `x²`.
    pub fn square(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Square)
    }
    /// `√x`.
    pub fn sqrt(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Sqrt)
    }
    /// `-x`.
    pub fn neg(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Neg)
    }
    /// `|x|`.
    pub fn abs(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Abs)
    }
    /// `log(1 - tanh(x)²)`, computed stably as `2 (log 2 - x - softplus(-2x))`
    /// (the tanh-squash correction of SAC, per element).
    pub fn log1m_tanh_sq(&mut self, x: Var) -> Var {
        self.unary(x, Unary::Log1mTanhSq)
    }

    /// `x + s`.
    pub fn add_scalar(&mut self, x: Var, s: f32) -> Var {
        let nx = self.node(x);
        let xi = x.index();
        self.push(
            Op::AddScalar { x },
            nx.rows,
            nx.cols,
            nx.requires_grad,
            |g, out| {
                for (o, v) in out.iter_mut().zip(&g.values[xi]) {
                    *o = v + s;
                }
            },
        )
    }

    /// `x · s`.
    pub fn mul_scalar(&mut self, x: Var, s: f32) -> Var {
        let nx = self.node(x);
        let xi = x.index();
        self.push(
            Op::MulScalar { x, s },
            nx.rows,
            nx.cols,
            nx.requires_grad,
            |g, out| {
                for (o, v) in out.iter_mut().zip(&g.values[xi]) {
                    *o = v * s;
                }
            },
        )
    }

    /// `s - x`.
    pub fn scalar_sub(&mut self, s: f32, x: Var) -> Var {
        let n = self.neg(x);
        self.add_scalar(n, s)
    }

    /// `min(max(x, lo), hi)`; the gradient passes where `lo <= x <= hi`.
    pub fn clamp(&mut self, x: Var, lo: f32, hi: f32) -> Var {
        assert!(lo <= hi, "clamp: lo {lo} > hi {hi}");
        let nx = self.node(x);
        let xi = x.index();
        self.push(
            Op::Clamp { x, lo, hi },
            nx.rows,
            nx.cols,
            nx.requires_grad,
            |g, out| {
                for (o, v) in out.iter_mut().zip(&g.values[xi]) {
                    *o = v.max(lo).min(hi);
                }
            },
        )
    }

    fn binary(&mut self, a: Var, b: Var, f: Binary) -> Var {
        let na = self.node(a);
        let nb = self.node(b);
        let rows = broadcast_dim(na.rows, nb.rows, "rows");
        let cols = broadcast_dim(na.cols, nb.cols, "cols");
        let (ai, bi) = (a.index(), b.index());
        let rg = na.requires_grad || nb.requires_grad;
        self.push(Op::Binary { a, b, f }, rows, cols, rg, |g, out| {
            let av = &g.values[ai];
            let bv = &g.values[bi];
            let sa = Bcast::new(na.rows, na.cols);
            let sb = Bcast::new(nb.rows, nb.cols);
            binary_forward(f, out, rows, cols, av, sa, bv, sb);
        })
    }

    /// `a + b` (broadcasting).
    pub fn add(&mut self, a: Var, b: Var) -> Var {
        self.binary(a, b, Binary::Add)
    }
    /// `a - b` (broadcasting).
    pub fn sub(&mut self, a: Var, b: Var) -> Var {
        self.binary(a, b, Binary::Sub)
    }
    /// `a ⊙ b` (broadcasting).
    pub fn mul(&mut self, a: Var, b: Var) -> Var {
        self.binary(a, b, Binary::Mul)
    }
    /// `a / b` (broadcasting).
    pub fn div(&mut self, a: Var, b: Var) -> Var {
        self.binary(a, b, Binary::Div)
    }
    /// Elementwise minimum (broadcasting); on ties the gradient goes to `a`.
    pub fn minimum(&mut self, a: Var, b: Var) -> Var {
        self.binary(a, b, Binary::Min)
    }
    /// Elementwise maximum (broadcasting); on ties the gradient goes to `a`.
    pub fn maximum(&mut self, a: Var, b: Var) -> Var {
        self.binary(a, b, Binary::Max)
    }
    /// Add a row-vector bias `[1, c]` to every row of `x` `[r, c]`.
    pub fn add_bias(&mut self, x: Var, bias: Var) -> Var {
        let nb = self.node(bias);
        let nx = self.node(x);
        assert!(
            nb.rows == 1 && nb.cols == nx.cols,
            "add_bias: bias is {}x{}, expected 1x{}",
            nb.rows,
            nb.cols,
            nx.cols
        );
        self.add(x, bias)
    }

    // ------------------------------------------------------------- reductions

    fn reduce(&mut self, x: Var, r: Reduce) -> Var {
        let nx = self.node(x);
        let (rows, cols) = match r {
            Reduce::SumAll | Reduce::MeanAll => (1, 1),
            Reduce::SumRow | Reduce::MeanRow => (nx.rows, 1),
            Reduce::SumCol | Reduce::MeanCol => (1, nx.cols),
        };
        let xi = x.index();
        self.push(
            Op::Reduce { x, r },
            rows,
            cols,
            nx.requires_grad,
            |g, out| reduce_forward(r, &g.values[xi], nx.rows, nx.cols, out),
        )
    }

    /// Sum of all elements → `[1, 1]`.
    pub fn sum_all(&mut self, x: Var) -> Var {
        self.reduce(x, Reduce::SumAll)
    }
    /// Mean of all elements → `[1, 1]`.
    pub fn mean_all(&mut self, x: Var) -> Var {
        self.reduce(x, Reduce::MeanAll)
    }
    /// Sum over the features of each row: `[r, c] → [r, 1]`.
    pub fn sum_per_row(&mut self, x: Var) -> Var {
        self.reduce(x, Reduce::SumRow)
    }
    /// Mean over the features of each row: `[r, c] → [r, 1]`.
    pub fn mean_per_row(&mut self, x: Var) -> Var {
        self.reduce(x, Reduce::MeanRow)
    }
    /// Sum over the batch of each column: `[r, c] → [1, c]`.
    pub fn sum_per_col(&mut self, x: Var) -> Var {
        self.reduce(x, Reduce::SumCol)
    }
    /// Mean over the batch of each column: `[r, c] → [1, c]`.
    pub fn mean_per_col(&mut self, x: Var) -> Var {
        self.reduce(x, Reduce::MeanCol)
    }

    // ------------------------------------------------------------- structure

    /// Concatenate along features: `[r, c1], [r, c2] → [r, c1 + c2]`.
    pub fn concat(&mut self, a: Var, b: Var) -> Var {
        self.concat_many(&[a, b])
    }

    /// Concatenate any number of `[r, c_k]` values along features.
    pub fn concat_many(&mut self, parts: &[Var]) -> Var {
        assert!(!parts.is_empty(), "concat: no inputs");
        let rows = self.node(parts[0]).rows;
        let mut cols = 0;
        let mut rg = false;
        for &p in parts {
            let n = self.node(p);
            assert_eq!(
                n.rows, rows,
                "concat: inputs have {} and {} rows",
                rows, n.rows
            );
            cols += n.cols;
            rg |= n.requires_grad;
        }
        let start = self.var_args.len();
        self.var_args.extend_from_slice(parts);
        let op = Op::Concat {
            start: start as u32,
            n: parts.len() as u32,
        };
        self.push(op, rows, cols, rg, |g, out| {
            let mut off = 0;
            for &p in &g.var_args[start..start + parts.len()] {
                let n = g.nodes[p.index()];
                let src = &g.values[p.index()];
                for r in 0..rows {
                    out[r * cols + off..r * cols + off + n.cols]
                        .copy_from_slice(&src[r * n.cols..(r + 1) * n.cols]);
                }
                off += n.cols;
            }
        })
    }

    /// Columns `start..end` of `x`: `[r, c] → [r, end - start]` (e.g. to
    /// split an actor head into mean and log-std).
    pub fn slice_cols(&mut self, x: Var, start: usize, end: usize) -> Var {
        let nx = self.node(x);
        assert!(
            start <= end && end <= nx.cols,
            "slice_cols: {start}..{end} of {} columns",
            nx.cols
        );
        let w = end - start;
        let xi = x.index();
        let op = Op::SliceCols {
            x,
            start: start as u32,
        };
        self.push(op, nx.rows, w, nx.requires_grad, |g, out| {
            let src = &g.values[xi];
            for r in 0..nx.rows {
                out[r * w..(r + 1) * w]
                    .copy_from_slice(&src[r * nx.cols + start..r * nx.cols + end]);
            }
        })
    }

    /// Row gather: `out[i] = x[i, indices[i]]`, `[r, c] → [r, 1]` (the Q
    /// value of the taken discrete action).
    ///
    /// # Panics
    /// If `indices.len() != r` or an index is `>= c`.
    pub fn gather(&mut self, x: Var, indices: &[usize]) -> Var {
        let nx = self.node(x);
        assert_eq!(indices.len(), nx.rows, "gather: one index per row");
        let start = self.idx_args.len();
        for &i in indices {
            assert!(i < nx.cols, "gather: index {i} >= {} columns", nx.cols);
            self.idx_args.push(i as u32);
        }
        let xi = x.index();
        let op = Op::Gather {
            x,
            start: start as u32,
        };
        self.push(op, nx.rows, 1, nx.requires_grad, |g, out| {
            let src = &g.values[xi];
            let idx = &g.idx_args[start..start + nx.rows];
            for r in 0..nx.rows {
                out[r] = src[r * nx.cols + idx[r] as usize];
            }
        })
    }

    /// Softmax along features (each row sums to 1).
    pub fn softmax(&mut self, x: Var) -> Var {
        let nx = self.node(x);
        let xi = x.index();
        self.push(
            Op::Softmax { x },
            nx.rows,
            nx.cols,
            nx.requires_grad,
            |g, out| {
                let src = &g.values[xi];
                for r in 0..nx.rows {
                    let row = &src[r * nx.cols..(r + 1) * nx.cols];
                    let o = &mut out[r * nx.cols..(r + 1) * nx.cols];
                    let m = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    let mut s = 0.0;
                    for (oo, &v) in o.iter_mut().zip(row) {
                        *oo = (v - m).exp();
                        s += *oo;
                    }
                    let inv = 1.0 / s;
                    for oo in o.iter_mut() {
                        *oo *= inv;
                    }
                }
            },
        )
    }

    /// Log-softmax along features, computed stably.
    pub fn log_softmax(&mut self, x: Var) -> Var {
        let nx = self.node(x);
        let xi = x.index();
        self.push(
            Op::LogSoftmax { x },
            nx.rows,
            nx.cols,
            nx.requires_grad,
            |g, out| {
                let src = &g.values[xi];
                for r in 0..nx.rows {
                    let row = &src[r * nx.cols..(r + 1) * nx.cols];
                    let o = &mut out[r * nx.cols..(r + 1) * nx.cols];
                    let m = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    let s: f32 = row.iter().map(|&v| (v - m).exp()).sum();
                    let lse = m + s.ln();
                    for (oo, &v) in o.iter_mut().zip(row) {
                        *oo = v - lse;
                    }
                }
            },
        )
    }

    // ------------------------------------------------------------- composites

    /// Mean squared error `mean((a - b)²)` → `[1, 1]`.
    pub fn mse_loss(&mut self, a: Var, b: Var) -> Var {
        let d = self.sub(a, b);
        let s = self.square(d);
        self.mean_all(s)
    }

    /// Huber loss `mean(h(a − b))` with `h(d) = ½d²` for `|d| ≤ δ` and
    /// `δ(|d| − ½δ)` beyond (PyTorch's `HuberLoss(delta)`) → `[1, 1]`. Its
    /// gradient is the error clipped to `±δ`.
    pub fn huber_loss(&mut self, a: Var, b: Var, delta: f32) -> Var {
        let d = self.sub(a, b);
        // With c = clamp(d, ±δ): c·(d − ½c) is ½d² inside and δ|d| − ½δ² outside.
        let c = self.clamp(d, -delta, delta);
        let half = self.mul_scalar(c, 0.5);
        let r = self.sub(d, half);
        let h = self.mul(c, r);
        self.mean_all(h)
    }

    /// Log-density of a diagonal Gaussian, summed over features:
    /// `Σ_j −½((x−μ)/σ)² − log σ − ½ log 2π` with `σ = exp(log_std)`,
    /// `[r, c] → [r, 1]`. `mean` and `log_std` broadcast against `x`.
    pub fn gaussian_log_prob(&mut self, x: Var, mean: Var, log_std: Var) -> Var {
        const HALF_LOG_2PI: f32 = 0.918_938_5;
        let d = self.sub(x, mean);
        let nls = self.neg(log_std);
        let inv_std = self.exp(nls);
        let z = self.mul(d, inv_std);
        let z2 = self.square(z);
        let t = self.mul_scalar(z2, -0.5);
        let t = self.sub(t, log_std);
        let t = self.add_scalar(t, -HALF_LOG_2PI);
        self.sum_per_row(t)
    }

    /// The tanh-squash correction of SAC summed over features:
    /// `Σ_j log(1 − tanh(u_j)²)`, `[r, c] → [r, 1]`; subtract it from the
    /// Gaussian log-prob of `u` to get the log-prob of `tanh(u)`.
    pub fn tanh_log_det_jacobian(&mut self, u: Var) -> Var {
        let l = self.log1m_tanh_sq(u);
        self.sum_per_row(l)
    }

    // --------------------------------------------------------------- backward

    /// Reverse pass from a `[1, 1]` loss: gradients of intermediate nodes are
    /// kept on the tape ([`Graph::grad`]); parameter gradients are added
    /// into `store` (overwriting absent ones, see [`ParamStore::zero_grad`]).
    ///
    /// # Panics
    /// If `loss` is not `[1, 1]`, or the tape holds parameters not in `store`.
    pub fn backward(&mut self, loss: Var, store: &mut ParamStore) {
        let n = self.node(loss);
        assert!(
            n.rows == 1 && n.cols == 1,
            "backward: loss is {}x{}, not a scalar (use backward_with_seed)",
            n.rows,
            n.cols
        );
        let mut seed = [1.0f32];
        self.backward_impl(loss, &mut seed, store);
    }

    /// Reverse pass from a non-scalar output with the given seed gradient
    /// (same shape as `out`).
    pub fn backward_with_seed(&mut self, out: Var, seed: &[f32], store: &mut ParamStore) {
        let n = self.node(out);
        assert_eq!(
            seed.len(),
            n.rows * n.cols,
            "backward_with_seed: seed length"
        );
        let mut s = std::mem::take(&mut self.seed);
        s.clear();
        s.extend_from_slice(seed);
        self.backward_impl(out, &mut s, store);
        self.seed = s;
    }
}

#[track_caller]
fn broadcast_dim(a: usize, b: usize, what: &str) -> usize {
    if a == b || b == 1 {
        a
    } else if a == 1 {
        b
    } else {
        panic!("cannot broadcast {what}: {a} vs {b}")
    }
}

/// Strides of a broadcast operand: element `(i, j)` is at `i * rs + j * cs`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Bcast {
    pub rs: usize,
    pub cs: usize,
    pub len: usize,
}

impl Bcast {
    pub fn new(rows: usize, cols: usize) -> Self {
        Bcast {
            rs: if rows == 1 { 0 } else { cols },
            cs: usize::from(cols != 1),
            len: rows * cols,
        }
    }
    /// Whether the operand has the output's full shape (no broadcasting).
    pub fn full(self, out_len: usize) -> bool {
        self.len == out_len
    }
}

#[inline(always)]
fn bin(f: Binary, a: f32, b: f32) -> f32 {
    match f {
        Binary::Add => a + b,
        Binary::Sub => a - b,
        Binary::Mul => a * b,
        Binary::Div => a / b,
        Binary::Min => a.min(b),
        Binary::Max => a.max(b),
    }
}

fn binary_forward(
    f: Binary,
    out: &mut [f32],
    rows: usize,
    cols: usize,
    av: &[f32],
    sa: Bcast,
    bv: &[f32],
    sb: Bcast,
) {
    let n = out.len();
    if sa.full(n) && sb.full(n) {
        macro_rules! go {
            ($e:expr) => {
                for ((o, &a), &b) in out.iter_mut().zip(av).zip(bv) {
                    *o = $e(a, b);
                }
            };
        }
        match f {
            Binary::Add => go!(|a: f32, b: f32| a + b),
            Binary::Sub => go!(|a: f32, b: f32| a - b),
            Binary::Mul => go!(|a: f32, b: f32| a * b),
            Binary::Div => go!(|a: f32, b: f32| a / b),
            Binary::Min => go!(|a: f32, b: f32| a.min(b)),
            Binary::Max => go!(|a: f32, b: f32| a.max(b)),
        }
        return;
    }
    for i in 0..rows {
        for j in 0..cols {
            out[i * cols + j] = bin(f, av[i * sa.rs + j * sa.cs], bv[i * sb.rs + j * sb.cs]);
        }
    }
}

pub(crate) fn unary_forward(f: Unary, x: &[f32], out: &mut [f32]) {
    macro_rules! go {
        ($e:expr) => {
            for (o, &v) in out.iter_mut().zip(x) {
                *o = $e(v);
            }
        };
    }
    match f {
        Unary::Relu => go!(|v: f32| v.max(0.0)),
        Unary::Tanh => go!(f32::tanh),
        Unary::Exp => go!(f32::exp),
        Unary::Log => go!(f32::ln),
        Unary::Softplus => go!(softplus),
        Unary::Sigmoid => go!(sigmoid),
        Unary::Square => go!(|v: f32| v * v),
        Unary::Sqrt => go!(f32::sqrt),
        Unary::Neg => go!(|v: f32| -v),
        Unary::Abs => go!(f32::abs),
        Unary::Log1mTanhSq => {
            go!(|v: f32| 2.0 * (std::f32::consts::LN_2 - v - softplus(-2.0 * v)))
        }
    }
}

fn reduce_forward(r: Reduce, x: &[f32], rows: usize, cols: usize, out: &mut [f32]) {
    match r {
        Reduce::SumAll | Reduce::MeanAll => {
            // Pairwise-ish: sum rows in f32, accumulate rows in f64.
            let mut s = 0.0f64;
            for row in x.chunks(cols.max(1)) {
                s += f64::from(row.iter().sum::<f32>());
            }
            if r == Reduce::MeanAll {
                s /= (rows * cols).max(1) as f64;
            }
            out[0] = s as f32;
        }
        Reduce::SumRow | Reduce::MeanRow => {
            let scale = if r == Reduce::MeanRow {
                1.0 / cols.max(1) as f32
            } else {
                1.0
            };
            for i in 0..rows {
                out[i] = x[i * cols..(i + 1) * cols].iter().sum::<f32>() * scale;
            }
        }
        Reduce::SumCol | Reduce::MeanCol => {
            if rows == 0 {
                out.fill(0.0);
                return;
            }
            col_sums(out, x, rows, cols, true);
            if r == Reduce::MeanCol {
                let inv = 1.0 / rows as f32;
                for o in out.iter_mut() {
                    *o *= inv;
                }
            }
        }
    }
}

/// `out[r, :] = act(out[r, :] + bias)` in place.
pub(crate) fn bias_act_inplace(
    out: &mut [f32],
    cols: usize,
    bias: Option<&[f32]>,
    act: Activation,
) {
    crate::kernels::simd(|| bias_act_impl(out, cols, bias, act));
}

#[inline(always)]
fn bias_act_impl(out: &mut [f32], cols: usize, bias: Option<&[f32]>, act: Activation) {
    match (bias, act) {
        (None, Activation::Identity) => {}
        (Some(b), Activation::Identity) => {
            for row in out.chunks_exact_mut(cols) {
                for (o, &bb) in row.iter_mut().zip(b) {
                    *o += bb;
                }
            }
        }
        (Some(b), Activation::Relu) => {
            for row in out.chunks_exact_mut(cols) {
                for (o, &bb) in row.iter_mut().zip(b) {
                    *o = (*o + bb).max(0.0);
                }
            }
        }
        (b, act) => {
            if let Some(b) = b {
                for row in out.chunks_exact_mut(cols) {
                    for (o, &bb) in row.iter_mut().zip(b) {
                        *o += bb;
                    }
                }
            }
            match act {
                Activation::Identity => {}
                Activation::Relu => out.iter_mut().for_each(|o| *o = o.max(0.0)),
                Activation::Tanh => out.iter_mut().for_each(|o| *o = o.tanh()),
                Activation::Sigmoid => out.iter_mut().for_each(|o| *o = sigmoid(*o)),
            }
        }
    }
}
