//! Named parameters with gradient buffers.

use std::sync::atomic::{AtomicU64, Ordering};

use rand::Rng as _;

use crate::Rng;

/// The source of [`ParamStore::version`] values: one counter for all stores,
/// so two stores share a version only if one is an unchanged copy of the
/// other (same names, shapes and values).
static VERSIONS: AtomicU64 = AtomicU64::new(1);

/// A fresh, never used version number.
pub(crate) fn next_version() -> u64 {
    VERSIONS.fetch_add(1, Ordering::Relaxed)
}

/// A handle to one parameter of a [`ParamStore`] (its index in insertion
/// order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ParamId(pub(crate) u32);

impl ParamId {
    /// The index of the parameter in its store (insertion order).
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// How a parameter stored as a row-major `rows × cols` matrix is written to
/// (and read from) a safetensors file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SaveLayout {
    /// As stored: shape `[rows, cols]`.
    AsIs,
    /// Transposed: shape `[cols, rows]`. Linear weights are stored
    /// `[in_features, out_features]` inside (so that a layer is `x · W`) and
    /// saved in PyTorch's `nn.Linear` layout `[out_features, in_features]`.
    Transposed,
    /// Flattened: shape `[rows * cols]` (biases, `log_alpha`).
    Vector,
}

#[derive(Debug, Clone)]
pub(crate) struct Param {
    pub name: String,
    pub rows: usize,
    pub cols: usize,
    pub layout: SaveLayout,
    pub value: Vec<f32>,
    pub grad: Vec<f32>,
    /// The gradient is logically absent (PyTorch's `grad is None`); the
    /// buffer holds stale data and the next write overwrites it.
    pub grad_stale: bool,
}

impl Param {
    /// The shape in the file's layout.
    #[cfg(feature = "safetensors")]
    pub fn saved_shape(&self) -> Vec<usize> {
        match self.layout {
            SaveLayout::AsIs => vec![self.rows, self.cols],
            SaveLayout::Transposed => vec![self.cols, self.rows],
            SaveLayout::Vector => vec![self.rows * self.cols],
        }
    }
}

/// A set of named `f32` parameters, each a row-major matrix with a
/// gradient buffer of the same shape.
///
/// Gradients follow PyTorch's semantics: [`Graph::backward`](crate::Graph::backward)
/// *adds* into them, [`ParamStore::zero_grad`] resets them. Resetting costs
/// nothing: it marks the gradients absent (like `set_to_none=True`) and the
/// next backward pass overwrites instead of adding, so no buffer is ever
/// zero-filled. An absent gradient reads as zeros and is skipped by
/// [`Adam`](crate::Adam), as PyTorch skips `grad is None`.
///
/// A store is `Send + Sync`; independent stores (two critics) can be trained
/// on two threads at once.
#[derive(Debug, Clone, Default)]
pub struct ParamStore {
    pub(crate) params: Vec<Param>,
    zeros: Vec<f32>,
    /// Bumped by every change of values (see [`ParamStore::version`]).
    pub(crate) version: u64,
}

impl ParamStore {
    /// An empty store.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add a parameter `rows × cols` (row-major) with the given values.
    ///
    /// # Panics
    /// If the name is already taken or `values.len() != rows * cols`.
    pub fn add(
        &mut self,
        name: impl Into<String>,
        rows: usize,
        cols: usize,
        layout: SaveLayout,
        values: &[f32],
    ) -> ParamId {
        let name = name.into();
        assert!(
            self.id(&name).is_none(),
            "ParamStore::add: duplicate parameter name `{name}`"
        );
        assert_eq!(
            values.len(),
            rows * cols,
            "ParamStore::add: `{name}` has {} values for shape {rows}x{cols}",
            values.len()
        );
        let n = rows * cols;
        if self.zeros.len() < n {
            self.zeros.resize(n, 0.0);
        }
        self.version = next_version();
        self.params.push(Param {
            name,
            rows,
            cols,
            layout,
            value: values.to_vec(),
            grad: vec![0.0; n],
            grad_stale: true,
        });
        let idx = u32::try_from(self.params.len() - 1).expect("too many parameters");
        ParamId(idx)
    }

    /// Add a parameter filled with zeros.
    pub fn add_zeros(
        &mut self,
        name: impl Into<String>,
        rows: usize,
        cols: usize,
        layout: SaveLayout,
    ) -> ParamId {
        self.add(name, rows, cols, layout, &vec![0.0; rows * cols])
    }

    /// Add a parameter drawn uniformly from `[-bound, bound)`.
    pub fn add_uniform(
        &mut self,
        name: impl Into<String>,
        rows: usize,
        cols: usize,
        layout: SaveLayout,
        bound: f32,
        rng: &mut Rng,
    ) -> ParamId {
        let values: Vec<f32> = (0..rows * cols)
            .map(|_| (rng.random::<f32>() * 2.0 - 1.0) * bound)
            .collect();
        self.add(name, rows, cols, layout, &values)
    }

    /// The id of the parameter with this name.
    pub fn id(&self, name: &str) -> Option<ParamId> {
        self.params
            .iter()
            .position(|p| p.name == name)
            .map(|i| ParamId(i as u32))
    }

    /// All ids in insertion order.
    pub fn ids(&self) -> impl Iterator<Item = ParamId> + '_ {
        (0..self.params.len()).map(|i| ParamId(i as u32))
    }

    /// Number of parameters (tensors).
    pub fn len(&self) -> usize {
        self.params.len()
    }

    /// Whether the store has no parameters.
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    /// Total number of scalars over all parameters.
    pub fn num_scalars(&self) -> usize {
        self.params.iter().map(|p| p.value.len()).sum()
    }

    fn p(&self, id: ParamId) -> &Param {
        self.params
            .get(id.index())
            .unwrap_or_else(|| panic!("ParamId {} not in this store", id.0))
    }

    fn p_mut(&mut self, id: ParamId) -> &mut Param {
        let n = self.params.len();
        self.params
            .get_mut(id.index())
            .unwrap_or_else(|| panic!("ParamId {} not in this store of {n}", id.0))
    }

    /// The parameter's name.
    pub fn name(&self, id: ParamId) -> &str {
        &self.p(id).name
    }

    /// The parameter's shape `(rows, cols)` as stored (row-major).
    pub fn shape(&self, id: ParamId) -> (usize, usize) {
        let p = self.p(id);
        (p.rows, p.cols)
    }

    /// The parameter's save layout.
    pub fn layout(&self, id: ParamId) -> SaveLayout {
        self.p(id).layout
    }

    /// The parameter's values (row-major).
    pub fn value(&self, id: ParamId) -> &[f32] {
        &self.p(id).value
    }

    /// Mutable access to the parameter's values.
    pub fn value_mut(&mut self, id: ParamId) -> &mut [f32] {
        self.version = next_version();
        &mut self.p_mut(id).value
    }

    /// A counter bumped by every change of parameter values (optimiser
    /// steps, [`value_mut`](Self::value_mut), Polyak updates, copies,
    /// loads), drawn from one process-wide counter: two stores have the same
    /// version only if one is an unchanged copy of the other. A backward pass
    /// checks that the values it reads in place are the ones its forward pass
    /// used.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The parameter's gradient (zeros if absent).
    pub fn grad(&self, id: ParamId) -> &[f32] {
        let p = self.p(id);
        if p.grad_stale {
            &self.zeros[..p.value.len()]
        } else {
            &p.grad
        }
    }

    /// Whether a backward pass has written a gradient since the last
    /// [`zero_grad`](Self::zero_grad).
    pub fn has_grad(&self, id: ParamId) -> bool {
        !self.p(id).grad_stale
    }

    /// Mutable access to the gradient buffer; marks the gradient present
    /// (zero-filling it first if it was absent).
    pub fn grad_mut(&mut self, id: ParamId) -> &mut [f32] {
        let p = self.p_mut(id);
        if p.grad_stale {
            p.grad.fill(0.0);
            p.grad_stale = false;
        }
        &mut p.grad
    }

    /// The gradient sink for a backward pass: the buffer and whether it must
    /// be overwritten (it was absent) rather than added to.
    pub(crate) fn grad_sink(&mut self, id: ParamId) -> (&mut [f32], bool) {
        let p = self.p_mut(id);
        let overwrite = p.grad_stale;
        p.grad_stale = false;
        (&mut p.grad, overwrite)
    }

    /// Reset all gradients (marks them absent; no memory is touched).
    pub fn zero_grad(&mut self) {
        for p in &mut self.params {
            p.grad_stale = true;
        }
    }

    /// The global L2 norm of all present gradients.
    pub fn grad_norm(&self) -> f32 {
        let mut sum = 0.0f64;
        for p in self.params.iter().filter(|p| !p.grad_stale) {
            let mut s = 0.0f32;
            for g in &p.grad {
                s += g * g;
            }
            sum += f64::from(s);
        }
        sum.sqrt() as f32
    }

    /// Clip the global gradient norm to `max_norm` (PyTorch's
    /// `clip_grad_norm_`: scale by `max_norm / (norm + 1e-6)` when that is
    /// below 1). Returns the norm before clipping.
    pub fn clip_grad_norm(&mut self, max_norm: f32) -> f32 {
        let norm = self.grad_norm();
        let coef = max_norm / (norm + 1e-6);
        if coef < 1.0 {
            for p in self.params.iter_mut().filter(|p| !p.grad_stale) {
                for g in &mut p.grad {
                    *g *= coef;
                }
            }
        }
        norm
    }

    fn assert_same_layout(&self, other: &ParamStore, what: &str) {
        assert_eq!(
            self.params.len(),
            other.params.len(),
            "{what}: stores have different numbers of parameters"
        );
        for (a, b) in self.params.iter().zip(&other.params) {
            assert!(
                a.name == b.name && a.rows == b.rows && a.cols == b.cols,
                "{what}: parameter `{}` ({}x{}) does not match `{}` ({}x{})",
                a.name,
                a.rows,
                a.cols,
                b.name,
                b.rows,
                b.cols
            );
        }
    }

    /// Soft (Polyak) target update: `self = (1 - tau) * self + tau * source`.
    ///
    /// # Panics
    /// If the stores do not hold the same names and shapes in the same order.
    pub fn polyak_update(&mut self, source: &ParamStore, tau: f32) {
        self.assert_same_layout(source, "polyak_update");
        self.version = next_version();
        let keep = 1.0 - tau;
        crate::kernels::simd(|| {
            for (t, s) in self.params.iter_mut().zip(&source.params) {
                for (tv, sv) in t.value.iter_mut().zip(&s.value) {
                    *tv = keep * *tv + tau * *sv;
                }
            }
        });
    }

    /// Copy all parameter values from `source` (hard target update).
    ///
    /// # Panics
    /// If the stores do not hold the same names and shapes in the same order.
    pub fn copy_from(&mut self, source: &ParamStore) {
        self.assert_same_layout(source, "copy_from");
        self.version = next_version();
        for (t, s) in self.params.iter_mut().zip(&source.params) {
            t.value.copy_from_slice(&s.value);
        }
    }

    /// A copy of the store (same names, shapes and values) with all
    /// gradients absent, e.g. to make a target network.
    pub fn clone_values(&self) -> ParamStore {
        let mut s = self.clone();
        s.zero_grad();
        s
    }
}
