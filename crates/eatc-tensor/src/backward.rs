//! The reverse pass.

use crate::graph::{Bcast, Binary, Graph, Node, Op, Reduce, Unary};
use crate::kernels::{col_sums, gemm, sigmoid, Operand, Transpose};
use crate::{Activation, ParamStore};

/// Where the gradient of one input goes, and whether the first write must
/// overwrite (the buffer holds stale data) instead of add.
fn sink<'a>(
    nodes: &[Node],
    grads: &'a mut [Vec<f32>],
    live: &'a mut [bool],
    store: &'a mut ParamStore,
    v: usize,
) -> Option<(&'a mut [f32], bool)> {
    let n = nodes[v];
    if !n.requires_grad {
        return None;
    }
    if let Op::Param(id) = n.op {
        let (buf, ow) = store.grad_sink(id);
        assert_eq!(
            buf.len(),
            n.rows * n.cols,
            "backward: parameter {} has another shape in this store",
            id.index()
        );
        return Some((buf, ow));
    }
    let buf = &mut grads[v];
    buf.resize(n.rows * n.cols, 0.0);
    let ow = !live[v];
    live[v] = true;
    Some((buf.as_mut_slice(), ow))
}

/// `dst[k] (=|+=) expr` over `k in 0..len`, picking the loop once.
macro_rules! acc {
    ($dst:expr, $ow:expr, |$k:ident| $e:expr) => {{
        let dst: &mut [f32] = $dst;
        if $ow {
            for $k in 0..dst.len() {
                dst[$k] = $e;
            }
        } else {
            for $k in 0..dst.len() {
                dst[$k] += $e;
            }
        }
    }};
}

impl Graph {
    pub(crate) fn backward_impl(
        &mut self,
        out: crate::Var,
        seed: &mut [f32],
        store: &mut ParamStore,
    ) {
        let out = self.check(out);
        let Graph {
            nodes,
            values,
            grads,
            grad_live,
            var_args,
            idx_args,
            scratch,
            par,
            ..
        } = self;
        let par = *par;
        let nn = nodes.len();
        for l in grad_live[..nn].iter_mut() {
            *l = false;
        }
        if !nodes[out].requires_grad {
            return;
        }
        // Seed.
        if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, out) {
            acc!(dst, ow, |k| seed[k]);
        }
        if matches!(nodes[out].op, Op::Param(_)) {
            return;
        }
        let mut tmp = std::mem::take(scratch);
        for i in (0..=out).rev() {
            let node = nodes[i];
            if !node.requires_grad || !grad_live[i] {
                continue;
            }
            let g = std::mem::take(&mut grads[i]);
            let y = &values[i];
            match node.op {
                Op::Leaf | Op::Param(_) => {}
                Op::MatMul { a, ta, b, tb } => {
                    let (ai, bi) = (a.index(), b.index());
                    let (na, nb) = (nodes[ai], nodes[bi]);
                    let (m, n) = (node.rows, node.cols);
                    let gop = |t| Operand::new(&g, m, n, t);
                    let aop = |t| Operand::new(&values[ai], na.rows, na.cols, t);
                    let bop = |t| Operand::new(&values[bi], nb.rows, nb.cols, t);
                    let flip = |t| match t {
                        Transpose::No => Transpose::Yes,
                        Transpose::Yes => Transpose::No,
                    };
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, ai) {
                        // d op(A) = G · op(B)ᵀ; if A enters transposed,
                        // dA = (G · op(B)ᵀ)ᵀ = op(B) · Gᵀ.
                        match ta {
                            Transpose::No => gemm(
                                dst,
                                na.rows,
                                na.cols,
                                !ow,
                                gop(Transpose::No),
                                bop(flip(tb)),
                                par,
                            ),
                            Transpose::Yes => gemm(
                                dst,
                                na.rows,
                                na.cols,
                                !ow,
                                bop(tb),
                                gop(Transpose::Yes),
                                par,
                            ),
                        }
                    }
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, bi) {
                        // d op(B) = op(A)ᵀ · G; if B enters transposed,
                        // dB = Gᵀ · op(A).
                        match tb {
                            Transpose::No => gemm(
                                dst,
                                nb.rows,
                                nb.cols,
                                !ow,
                                aop(flip(ta)),
                                gop(Transpose::No),
                                par,
                            ),
                            Transpose::Yes => gemm(
                                dst,
                                nb.rows,
                                nb.cols,
                                !ow,
                                gop(Transpose::Yes),
                                aop(ta),
                                par,
                            ),
                        }
                    }
                }
                Op::Linear { x, w, b, act } => {
                    let (xi, wi) = (x.index(), w.index());
                    let (nx, nw) = (nodes[xi], nodes[wi]);
                    let (m, n) = (node.rows, node.cols);
                    // dz = g ⊙ act'(y), from the output alone.
                    let dz: &[f32] = match act {
                        Activation::Identity => &g,
                        _ => {
                            tmp.resize(g.len(), 0.0);
                            act_backward(act, y, &g, &mut tmp);
                            &tmp
                        }
                    };
                    if let Some(b) = b {
                        if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, b.index()) {
                            col_sums(dst, dz, m, n, ow);
                        }
                    }
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, wi) {
                        // dW = xᵀ · dz.
                        gemm(
                            dst,
                            nw.rows,
                            nw.cols,
                            !ow,
                            Operand::new(&values[xi], nx.rows, nx.cols, Transpose::Yes),
                            Operand::new(dz, m, n, Transpose::No),
                            par,
                        );
                    }
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, xi) {
                        // dx = dz · Wᵀ.
                        gemm(
                            dst,
                            nx.rows,
                            nx.cols,
                            !ow,
                            Operand::new(dz, m, n, Transpose::No),
                            Operand::new(&values[wi], nw.rows, nw.cols, Transpose::Yes),
                            par,
                        );
                    }
                }
                Op::LinearParam {
                    x,
                    w,
                    b,
                    act,
                    version,
                    frozen,
                } => {
                    assert_eq!(
                        store.version(),
                        version,
                        "backward: the parameters of a linear_param node changed since the \
                         forward pass (or this is another store)"
                    );
                    let xi = x.index();
                    let nx = nodes[xi];
                    let (m, n) = (node.rows, node.cols);
                    // dz = g ⊙ act'(y) and the bias gradient in one pass.
                    let dz: &[f32] = match (act, b.filter(|_| !frozen)) {
                        (Activation::Identity, None) => &g,
                        (Activation::Identity, Some(b)) => {
                            let (dst, ow) = store.grad_sink(b);
                            col_sums(dst, &g, m, n, ow);
                            &g
                        }
                        (_, None) => {
                            tmp.resize(g.len(), 0.0);
                            act_backward(act, y, &g, &mut tmp);
                            &tmp
                        }
                        (_, Some(b)) => {
                            tmp.resize(g.len(), 0.0);
                            let (dst, ow) = store.grad_sink(b);
                            act_backward_col_sums(act, y, &g, &mut tmp, dst, n, ow);
                            &tmp
                        }
                    };
                    let (wr, wc) = store.shape(w);
                    if !frozen {
                        // dW = xᵀ · dz.
                        let (dst, ow) = store.grad_sink(w);
                        gemm(
                            dst,
                            wr,
                            wc,
                            !ow,
                            Operand::new(&values[xi], nx.rows, nx.cols, Transpose::Yes),
                            Operand::new(dz, m, n, Transpose::No),
                            par,
                        );
                    }
                    if nx.requires_grad {
                        // dx = dz · Wᵀ; the weight is moved out of the store
                        // for the call (no copy) in case x is itself a
                        // parameter of the same store.
                        let wv = std::mem::take(&mut store.params[w.index()].value);
                        if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, xi) {
                            gemm(
                                dst,
                                nx.rows,
                                nx.cols,
                                !ow,
                                Operand::new(dz, m, n, Transpose::No),
                                Operand::new(&wv, wr, wc, Transpose::Yes),
                                par,
                            );
                        }
                        store.params[w.index()].value = wv;
                    }
                }
                Op::Unary { x, f } => {
                    let xi = x.index();
                    let xv = &values[xi];
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, xi) {
                        unary_backward(f, xv, y, &g, dst, ow);
                    }
                }
                Op::Binary { a, b, f } => {
                    let (ai, bi) = (a.index(), b.index());
                    let (na, nb) = (nodes[ai], nodes[bi]);
                    let sa = Bcast::new(na.rows, na.cols);
                    let sb = Bcast::new(nb.rows, nb.cols);
                    let (av, bv) = (&values[ai], &values[bi]);
                    let (rows, cols) = (node.rows, node.cols);
                    for side in [Side::A, Side::B] {
                        let (vi, s) = match side {
                            Side::A => (ai, sa),
                            Side::B => (bi, sb),
                        };
                        if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, vi) {
                            binary_backward(f, side, &g, rows, cols, av, sa, bv, sb, dst, s, ow);
                        }
                    }
                }
                Op::AddScalar { x } => {
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, x.index()) {
                        acc!(dst, ow, |k| g[k]);
                    }
                }
                Op::MulScalar { x, s } => {
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, x.index()) {
                        acc!(dst, ow, |k| g[k] * s);
                    }
                }
                Op::Clamp { x, lo, hi } => {
                    let xv = &values[x.index()];
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, x.index()) {
                        acc!(dst, ow, |k| if xv[k] >= lo && xv[k] <= hi {
                            g[k]
                        } else {
                            0.0
                        });
                    }
                }
                Op::Reduce { x, r } => {
                    let nx = nodes[x.index()];
                    let cols = nx.cols;
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, x.index()) {
                        match r {
                            Reduce::SumAll => acc!(dst, ow, |k| g[0]),
                            Reduce::MeanAll => {
                                let s = g[0] / (nx.rows * nx.cols).max(1) as f32;
                                acc!(dst, ow, |k| s)
                            }
                            Reduce::SumRow => acc!(dst, ow, |k| g[k / cols]),
                            Reduce::MeanRow => {
                                let inv = 1.0 / cols as f32;
                                acc!(dst, ow, |k| g[k / cols] * inv)
                            }
                            Reduce::SumCol => acc!(dst, ow, |k| g[k % cols]),
                            Reduce::MeanCol => {
                                let inv = 1.0 / nx.rows as f32;
                                acc!(dst, ow, |k| g[k % cols] * inv)
                            }
                        }
                    }
                }
                Op::Concat { start, n } => {
                    let (rows, cols) = (node.rows, node.cols);
                    let mut off = 0;
                    for p in &var_args[start as usize..(start + n) as usize] {
                        let pi = p.index();
                        let pc = nodes[pi].cols;
                        if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, pi) {
                            for r in 0..rows {
                                let src = &g[r * cols + off..r * cols + off + pc];
                                let d = &mut dst[r * pc..(r + 1) * pc];
                                acc!(d, ow, |k| src[k]);
                            }
                        }
                        off += pc;
                    }
                }
                Op::SliceCols { x, start } => {
                    let nx = nodes[x.index()];
                    let (start, w) = (start as usize, node.cols);
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, x.index()) {
                        if ow {
                            dst.fill(0.0);
                        }
                        for r in 0..nx.rows {
                            let d = &mut dst[r * nx.cols + start..r * nx.cols + start + w];
                            for (dd, gg) in d.iter_mut().zip(&g[r * w..(r + 1) * w]) {
                                *dd += gg;
                            }
                        }
                    }
                }
                Op::Gather { x, start } => {
                    let nx = nodes[x.index()];
                    let idx = &idx_args[start as usize..start as usize + nx.rows];
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, x.index()) {
                        if ow {
                            dst.fill(0.0);
                        }
                        for r in 0..nx.rows {
                            dst[r * nx.cols + idx[r] as usize] += g[r];
                        }
                    }
                }
                Op::Softmax { x } => {
                    let cols = node.cols;
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, x.index()) {
                        for r in 0..node.rows {
                            let yr = &y[r * cols..(r + 1) * cols];
                            let gr = &g[r * cols..(r + 1) * cols];
                            let dot: f32 = yr.iter().zip(gr).map(|(a, b)| a * b).sum();
                            let d = &mut dst[r * cols..(r + 1) * cols];
                            acc!(d, ow, |k| yr[k] * (gr[k] - dot));
                        }
                    }
                }
                Op::LogSoftmax { x } => {
                    let cols = node.cols;
                    if let Some((dst, ow)) = sink(nodes, grads, grad_live, store, x.index()) {
                        for r in 0..node.rows {
                            let yr = &y[r * cols..(r + 1) * cols];
                            let gr = &g[r * cols..(r + 1) * cols];
                            let s: f32 = gr.iter().sum();
                            let d = &mut dst[r * cols..(r + 1) * cols];
                            acc!(d, ow, |k| gr[k] - yr[k].exp() * s);
                        }
                    }
                }
            }
            grads[i] = g;
        }
        *scratch = tmp;
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    A,
    B,
}

/// `out = g ⊙ act'(y)` with the derivative written in terms of the output.
fn act_backward(act: Activation, y: &[f32], g: &[f32], out: &mut [f32]) {
    crate::kernels::simd(|| act_backward_impl(act, y, g, out));
}

/// [`act_backward`] row by row, adding each row of the result into the
/// column sums `db` (the bias gradient; overwritten if `ow`).
fn act_backward_col_sums(
    act: Activation,
    y: &[f32],
    g: &[f32],
    out: &mut [f32],
    db: &mut [f32],
    cols: usize,
    ow: bool,
) {
    crate::kernels::simd(|| {
        if ow {
            db.fill(0.0);
        }
        for ((o, yr), gr) in out
            .chunks_exact_mut(cols)
            .zip(y.chunks_exact(cols))
            .zip(g.chunks_exact(cols))
        {
            act_backward_impl(act, yr, gr, o);
            for (d, v) in db.iter_mut().zip(o.iter()) {
                *d += *v;
            }
        }
    });
}

#[inline(always)]
fn act_backward_impl(act: Activation, y: &[f32], g: &[f32], out: &mut [f32]) {
    match act {
        Activation::Identity => out.copy_from_slice(g),
        Activation::Relu => {
            for ((o, &yy), &gg) in out.iter_mut().zip(y).zip(g) {
                *o = if yy > 0.0 { gg } else { 0.0 };
            }
        }
        Activation::Tanh => {
            for ((o, &yy), &gg) in out.iter_mut().zip(y).zip(g) {
                *o = gg * (1.0 - yy * yy);
            }
        }
        Activation::Sigmoid => {
            for ((o, &yy), &gg) in out.iter_mut().zip(y).zip(g) {
                *o = gg * yy * (1.0 - yy);
            }
        }
    }
}

fn unary_backward(f: Unary, x: &[f32], y: &[f32], g: &[f32], dst: &mut [f32], ow: bool) {
    match f {
        Unary::Relu => acc!(dst, ow, |k| if y[k] > 0.0 { g[k] } else { 0.0 }),
        Unary::Tanh => acc!(dst, ow, |k| g[k] * (1.0 - y[k] * y[k])),
        Unary::Exp => acc!(dst, ow, |k| g[k] * y[k]),
        Unary::Log => acc!(dst, ow, |k| g[k] / x[k]),
        Unary::Softplus => acc!(dst, ow, |k| g[k] * sigmoid(x[k])),
        Unary::Sigmoid => acc!(dst, ow, |k| g[k] * y[k] * (1.0 - y[k])),
        Unary::Square => acc!(dst, ow, |k| g[k] * 2.0 * x[k]),
        Unary::Sqrt => acc!(dst, ow, |k| g[k] * 0.5 / y[k]),
        Unary::Neg => acc!(dst, ow, |k| -g[k]),
        Unary::Abs => acc!(dst, ow, |k| if x[k] > 0.0 {
            g[k]
        } else if x[k] < 0.0 {
            -g[k]
        } else {
            0.0
        }),
        Unary::Log1mTanhSq => acc!(dst, ow, |k| g[k] * -2.0 * x[k].tanh()),
    }
}

/// The partial derivative of `f(a, b)` with respect to one side.
#[inline(always)]
fn partial(f: Binary, side: Side, a: f32, b: f32) -> f32 {
    match (f, side) {
        (Binary::Add, _) => 1.0,
        (Binary::Sub, Side::A) => 1.0,
        (Binary::Sub, Side::B) => -1.0,
        (Binary::Mul, Side::A) => b,
        (Binary::Mul, Side::B) => a,
        (Binary::Div, Side::A) => 1.0 / b,
        (Binary::Div, Side::B) => -a / (b * b),
        (Binary::Min, Side::A) => f32::from(u8::from(a <= b)),
        (Binary::Min, Side::B) => f32::from(u8::from(a > b)),
        (Binary::Max, Side::A) => f32::from(u8::from(a >= b)),
        (Binary::Max, Side::B) => f32::from(u8::from(a < b)),
    }
}

fn binary_backward(
    f: Binary,
    side: Side,
    g: &[f32],
    rows: usize,
    cols: usize,
    av: &[f32],
    sa: Bcast,
    bv: &[f32],
    sb: Bcast,
    dst: &mut [f32],
    sd: Bcast,
    ow: bool,
) {
    let n = g.len();
    if sa.full(n) && sb.full(n) {
        acc!(dst, ow, |k| g[k] * partial(f, side, av[k], bv[k]));
        return;
    }
    if sd.full(n) {
        // This side is not broadcast: one write per element.
        for i in 0..rows {
            for j in 0..cols {
                let k = i * cols + j;
                let d = g[k]
                    * partial(
                        f,
                        side,
                        av[i * sa.rs + j * sa.cs],
                        bv[i * sb.rs + j * sb.cs],
                    );
                if ow {
                    dst[k] = d;
                } else {
                    dst[k] += d;
                }
            }
        }
        return;
    }
    if ow {
        dst.fill(0.0);
    }
    for i in 0..rows {
        for j in 0..cols {
            let k = i * cols + j;
            let d = g[k]
                * partial(
                    f,
                    side,
                    av[i * sa.rs + j * sa.cs],
                    bv[i * sb.rs + j * sb.cs],
                );
            dst[i * sd.rs + j * sd.cs] += d;
        }
    }
}
