//! Low-level kernels: the faer GEMM wrapper and a few fused loops.

use faer::linalg::matmul::matmul;
use faer::traits::pulp::Arch;
use faer::{Accum, MatMut, MatRef, Par};

/// Whether an operand enters a product as stored or transposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transpose {
    /// Use the matrix as stored.
    No,
    /// Use its transpose (a view: nothing is copied).
    Yes,
}

/// A row-major matrix operand: `(data, rows, cols)` as stored, and whether
/// to transpose it.
#[derive(Clone, Copy)]
pub(crate) struct Operand<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub t: Transpose,
}

impl<'a> Operand<'a> {
    pub fn new(data: &'a [f32], rows: usize, cols: usize, t: Transpose) -> Self {
        Operand {
            data,
            rows,
            cols,
            t,
        }
    }

    fn view(self) -> MatRef<'a, f32> {
        let m = MatRef::from_row_major_slice(self.data, self.rows, self.cols);
        match self.t {
            Transpose::No => m,
            Transpose::Yes => m.transpose(),
        }
    }

    /// Rows after the transpose.
    pub fn op_rows(self) -> usize {
        match self.t {
            Transpose::No => self.rows,
            Transpose::Yes => self.cols,
        }
    }

    /// Columns after the transpose.
    pub fn op_cols(self) -> usize {
        match self.t {
            Transpose::No => self.cols,
            Transpose::Yes => self.rows,
        }
    }
}

/// `dst (m × n, row-major) = [dst +] lhs · rhs`.
pub(crate) fn gemm(
    dst: &mut [f32],
    m: usize,
    n: usize,
    accumulate: bool,
    lhs: Operand<'_>,
    rhs: Operand<'_>,
    par: Par,
) {
    assert_eq!(lhs.op_rows(), m, "gemm: lhs rows");
    assert_eq!(rhs.op_cols(), n, "gemm: rhs cols");
    assert_eq!(lhs.op_cols(), rhs.op_rows(), "gemm: inner dimensions");
    let k = lhs.op_cols();
    if k == 0 {
        if !accumulate {
            dst.fill(0.0);
        }
        return;
    }
    let d = MatMut::from_row_major_slice_mut(dst, m, n);
    let beta = if accumulate {
        Accum::Add
    } else {
        Accum::Replace
    };
    matmul(d, beta, lhs.view(), rhs.view(), 1.0f32, par);
    clear_upper_simd_state();
}

/// `vzeroupper` after faer's GEMM. Its AVX-512 micro-kernels (hand-written
/// assembly in `private-gemm-x86`) return with the upper halves of the
/// vector registers dirty; until they are cleared, every legacy-SSE
/// instruction — all scalar `f32` code compiled for baseline x86-64, ours
/// and libm's (`expf`, `log1pf`, `tanhf`) — runs many times slower. Measured:
/// SAC's tanh-Gaussian head on 256 × 6 values took 1.37 ms after a GEMM
/// against 0.11 ms without one, and 0.11–0.15 ms with this call
/// (docs/PERFORMANCE.md, "Method notes"). A no-op without AVX.
#[inline]
pub(crate) fn clear_upper_simd_state() {
    #[cfg(target_arch = "x86_64")]
    {
        use faer::traits::pulp::x86::V3;
        use std::sync::OnceLock;
        static SIMD: OnceLock<Option<V3>> = OnceLock::new();
        if let Some(simd) = SIMD.get_or_init(V3::try_new) {
            simd.avx._mm256_zeroupper();
        }
    }
}

/// Numerically stable `log(1 + exp(x))`.
#[inline]
pub(crate) fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// Logistic sigmoid.
#[inline]
pub(crate) fn sigmoid(x: f32) -> f32 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// Column sums of a row-major `rows × cols` matrix, written or added into
/// `dst` (length `cols`).
pub(crate) fn col_sums(dst: &mut [f32], src: &[f32], rows: usize, cols: usize, overwrite: bool) {
    simd(|| col_sums_impl(dst, src, rows, cols, overwrite));
}

#[inline(always)]
fn col_sums_impl(dst: &mut [f32], src: &[f32], rows: usize, cols: usize, overwrite: bool) {
    if overwrite {
        dst.copy_from_slice(&src[..cols]);
    }
    let start = usize::from(overwrite);
    for r in start..rows {
        let row = &src[r * cols..(r + 1) * cols];
        for (d, s) in dst.iter_mut().zip(row) {
            *d += *s;
        }
    }
}

/// Run `f` compiled with the best SIMD instruction set detected at run time
/// (pulp's dispatch, as faer does): plain loops inside auto-vectorise for
/// AVX2/AVX-512 although the crate is built for baseline x86-64.
#[inline(always)]
pub(crate) fn simd<R>(f: impl FnOnce() -> R) -> R {
    Arch::new().dispatch(f)
}
