//! Adam and AdamW with PyTorch's semantics.

use crate::ParamStore;

/// Weight decay of [`Adam`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum WeightDecay {
    /// None (PyTorch's default).
    #[default]
    None,
    /// L2 penalty added to the gradient (`torch.optim.Adam(weight_decay=λ)`).
    L2(f32),
    /// Decoupled decay `p ← p (1 − lr λ)` (`torch.optim.AdamW(weight_decay=λ)`).
    Decoupled(f32),
}

/// Configuration of [`Adam`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    /// Learning rate. Default 1e-3 (PyTorch); the paper's SAC uses 3e-4.
    pub lr: f32,
    /// First-moment decay. Default 0.9.
    pub beta1: f32,
    /// Second-moment decay. Default 0.999.
    pub beta2: f32,
    /// Denominator epsilon. Default 1e-8.
    pub eps: f32,
    /// Weight decay. Default none.
    pub weight_decay: WeightDecay,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: WeightDecay::None,
        }
    }
}

impl AdamConfig {
    /// Adam with learning rate `lr` and the other defaults.
    pub fn with_lr(lr: f32) -> Self {
        AdamConfig {
            lr,
            ..Self::default()
        }
    }

    /// AdamW with learning rate `lr` and decoupled decay `weight_decay`.
    pub fn adamw(lr: f32, weight_decay: f32) -> Self {
        AdamConfig {
            lr,
            weight_decay: WeightDecay::Decoupled(weight_decay),
            ..Self::default()
        }
    }
}

/// Adam / AdamW over every parameter of one [`ParamStore`], following
/// `torch.optim.Adam`'s single-tensor update: with bias corrections
/// `c1 = 1 − β1ᵗ`, `c2 = 1 − β2ᵗ` (in f64),
/// `p ← p − (lr / c1) · m / (√v / √c2 + eps)`. Parameters whose gradient is
/// absent are skipped (their moments are untouched), as PyTorch skips
/// `grad is None`. The update is one fused pass per parameter.
#[derive(Debug, Clone)]
pub struct Adam {
    config: AdamConfig,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    steps: Vec<u64>,
}

impl Adam {
    /// State for `store`'s parameters (moments start at zero).
    pub fn new(store: &ParamStore, config: AdamConfig) -> Self {
        let m: Vec<Vec<f32>> = store
            .params
            .iter()
            .map(|p| vec![0.0; p.value.len()])
            .collect();
        Adam {
            config,
            v: m.clone(),
            steps: vec![0; m.len()],
            m,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &AdamConfig {
        &self.config
    }

    /// Change the learning rate (schedules).
    pub fn set_lr(&mut self, lr: f32) {
        self.config.lr = lr;
    }

    /// Number of updates applied to the parameter with index 0 (all
    /// parameters that always get gradients share it).
    pub fn step_count(&self) -> u64 {
        self.steps.first().copied().unwrap_or(0)
    }

    /// Per-parameter update counts, in the store's parameter order.
    pub fn steps(&self) -> &[u64] {
        &self.steps
    }

    /// The first and second moments of the parameter with index `index`.
    ///
    /// # Panics
    /// If `index` is out of range.
    pub fn moments(&self, index: usize) -> (&[f32], &[f32]) {
        (&self.m[index], &self.v[index])
    }

    /// Replace the whole state: one `(m, v)` pair and one step count per
    /// parameter. On error (wrong number of parameters or a moment of the
    /// wrong length, named by index) nothing is changed.
    pub fn set_state(
        &mut self,
        moments: Vec<(Vec<f32>, Vec<f32>)>,
        steps: Vec<u64>,
    ) -> Result<(), String> {
        if moments.len() != self.m.len() || steps.len() != self.m.len() {
            return Err(format!(
                "{} moment pairs and {} step counts for {} parameters",
                moments.len(),
                steps.len(),
                self.m.len()
            ));
        }
        for (k, (m, v)) in moments.iter().enumerate() {
            let n = self.m[k].len();
            if m.len() != n || v.len() != n {
                return Err(format!(
                    "parameter {k}: moments of {} and {} values, expected {n}",
                    m.len(),
                    v.len()
                ));
            }
        }
        (self.m, self.v) = moments.into_iter().unzip();
        self.steps = steps;
        Ok(())
    }

    /// One update of every parameter with a present gradient.
    ///
    /// # Panics
    /// If `store` does not have the parameter shapes this state was made for.
    pub fn step(&mut self, store: &mut ParamStore) {
        self.step_impl(store);
    }

    /// [`step`](Self::step), also checking the updated parameters: returns
    /// the first parameter that holds a NaN or an infinity after the update
    /// (the check is fused into the update loop).
    ///
    /// # Panics
    /// As [`step`](Self::step).
    pub fn step_checked(&mut self, store: &mut ParamStore) -> Option<crate::ParamId> {
        self.step_impl(store).map(|k| crate::ParamId(k as u32))
    }

    fn step_impl(&mut self, store: &mut ParamStore) -> Option<usize> {
        assert_eq!(
            store.params.len(),
            self.m.len(),
            "Adam::step: store has another number of parameters"
        );
        let c = self.config;
        let mut bad = None;
        store.version = crate::param::next_version();
        for (k, p) in store.params.iter_mut().enumerate() {
            if p.grad_stale {
                continue;
            }
            assert_eq!(
                p.value.len(),
                self.m[k].len(),
                "Adam::step: shape of `{}`",
                p.name
            );
            self.steps[k] += 1;
            let t = self.steps[k] as i32;
            let bc1 = 1.0 - f64::from(c.beta1).powi(t);
            let bc2 = 1.0 - f64::from(c.beta2).powi(t);
            let step_size = (f64::from(c.lr) / bc1) as f32;
            let bc2_sqrt = bc2.sqrt() as f32;
            let (l2, decay) = match c.weight_decay {
                WeightDecay::None => (0.0, 1.0),
                WeightDecay::L2(w) => (w, 1.0),
                WeightDecay::Decoupled(w) => (0.0, 1.0 - c.lr * w),
            };
            let finite = adam_kernel(
                &mut p.value,
                &p.grad,
                &mut self.m[k],
                &mut self.v[k],
                c.beta1,
                c.beta2,
                c.eps,
                step_size,
                bc2_sqrt,
                l2,
                decay,
            );
            if !finite && bad.is_none() {
                bad = Some(k);
            }
        }
        bad
    }
}

#[inline]
fn adam_kernel(
    p: &mut [f32],
    g: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    b1: f32,
    b2: f32,
    eps: f32,
    step_size: f32,
    bc2_sqrt: f32,
    l2: f32,
    decay: f32,
) -> bool {
    // The same operations, in the same order, as PyTorch's
    // `_single_tensor_adam`: `m.lerp_(g, 1 − β1)`, `v.mul_(β2).addcmul_(g, g,
    // 1 − β2)`, `denom = √v / √c2 + eps`, `p.addcdiv_(m, denom, −lr / c1)`.
    let (ob1, ob2) = (1.0 - b1, 1.0 - b2);
    // Compiled for the best instruction set available at run time (AVX-512
    // here): the loop auto-vectorises, sqrt and division included.
    // The finiteness flag costs one compare per element.
    crate::kernels::simd(|| {
        let mut ok = true;
        for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
            let g = g + l2 * *p;
            *p *= decay;
            // Moments that decay into the subnormal range (a parameter
            // whose gradient stays zero, e.g. behind a dead ReLU) are set
            // to zero: subnormal arithmetic costs ~100 cycles per lane on
            // x86 and made Adam a fifth of a Pendulum run. Values below
            // f32::MIN_POSITIVE (1.2e-38) change an update by less than
            // one part in 1e30 of the learning rate.
            let mn = *m + ob1 * (g - *m);
            *m = if mn.abs() < f32::MIN_POSITIVE {
                0.0
            } else {
                mn
            };
            let vn = *v * b2 + ob2 * (g * g);
            *v = if vn < f32::MIN_POSITIVE { 0.0 } else { vn };
            let denom = v.sqrt() / bc2_sqrt + eps;
            *p += -step_size * (*m / denom);
            ok &= p.is_finite();
        }
        ok
    })
}

// ------------------------------------------------------------------------
// Optimiser state persistence (exact checkpoint resume), with the
// `safetensors` feature.

#[cfg(feature = "safetensors")]
mod state_io {
    use super::Adam;

    /// One moment buffer prepared for safetensors.
    struct MomentBlob {
        shape: [usize; 1],
        bytes: Vec<u8>,
    }

    impl safetensors::tensor::View for &MomentBlob {
        fn dtype(&self) -> safetensors::tensor::Dtype {
            safetensors::tensor::Dtype::F32
        }
        fn shape(&self) -> &[usize] {
            &self.shape
        }
        fn data(&self) -> std::borrow::Cow<'_, [u8]> {
            std::borrow::Cow::Borrowed(&self.bytes)
        }
        fn data_len(&self) -> usize {
            self.bytes.len()
        }
    }

    impl Adam {
        /// Serialise the optimiser state (first and second moments as tensors
        /// `m.<i>` / `v.<i>`, per-parameter step counts in the header metadata)
        /// to safetensors bytes.
        pub fn state_to_bytes(&self) -> Result<Vec<u8>, crate::TensorError> {
            let mut blobs = Vec::with_capacity(2 * self.m.len());
            for (i, (m, v)) in self.m.iter().zip(&self.v).enumerate() {
                for (tag, buf) in [("m", m), ("v", v)] {
                    let bytes: Vec<u8> = buf.iter().flat_map(|x| x.to_le_bytes()).collect();
                    blobs.push((
                        format!("{tag}.{i}"),
                        MomentBlob {
                            shape: [buf.len()],
                            bytes,
                        },
                    ));
                }
            }
            let steps: Vec<String> = self.steps.iter().map(|s| s.to_string()).collect();
            let meta = std::collections::HashMap::from([("steps".to_string(), steps.join(","))]);
            safetensors::serialize(blobs.iter().map(|(n, b)| (n.as_str(), b)), Some(meta)).map_err(
                |e| crate::TensorError::Format {
                    file: "<memory>".into(),
                    message: e.to_string(),
                },
            )
        }

        /// Restore a state written by [`Adam::state_to_bytes`]; `file` names the
        /// source in errors. The state must match this optimiser's parameters;
        /// on error nothing is changed.
        pub fn load_state_bytes(
            &mut self,
            bytes: &[u8],
            file: &str,
        ) -> Result<(), crate::TensorError> {
            use safetensors::tensor::SafeTensors;
            let fmt = |message: String| crate::TensorError::Format {
                file: file.to_string(),
                message,
            };
            let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| fmt(e.to_string()))?;
            let st = SafeTensors::deserialize(bytes).map_err(|e| fmt(e.to_string()))?;
            let steps_text = meta
                .metadata()
                .as_ref()
                .and_then(|m| m.get("steps").cloned())
                .ok_or_else(|| fmt("missing `steps` metadata".into()))?;
            let steps: Vec<u64> = if steps_text.is_empty() {
                Vec::new()
            } else {
                steps_text
                    .split(',')
                    .map(|s| s.parse::<u64>())
                    .collect::<Result<_, _>>()
                    .map_err(|e| fmt(format!("bad `steps`: {e}")))?
            };
            if steps.len() != self.steps.len() {
                return Err(fmt(format!(
                    "state for {} parameters, optimiser has {}",
                    steps.len(),
                    self.steps.len()
                )));
            }
            let mut m = self.m.clone();
            let mut v = self.v.clone();
            for i in 0..self.m.len() {
                for (tag, dst) in [("m", &mut m[i]), ("v", &mut v[i])] {
                    let name = format!("{tag}.{i}");
                    let view = st
                        .tensor(&name)
                        .map_err(|_| crate::TensorError::MissingTensor {
                            file: file.to_string(),
                            name: name.clone(),
                        })?;
                    if view.dtype() != safetensors::tensor::Dtype::F32 {
                        return Err(crate::TensorError::DtypeMismatch {
                            file: file.to_string(),
                            name,
                            found: format!("{:?}", view.dtype()),
                        });
                    }
                    if view.shape() != [dst.len()] {
                        return Err(crate::TensorError::ShapeMismatch {
                            file: file.to_string(),
                            name,
                            expected: vec![dst.len()],
                            found: view.shape().to_vec(),
                        });
                    }
                    for (d, c) in dst.iter_mut().zip(view.data().chunks_exact(4)) {
                        *d = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                    }
                }
            }
            self.m = m;
            self.v = v;
            self.steps = steps;
            Ok(())
        }

        /// Save the optimiser state to a safetensors file.
        pub fn save_state(
            &self,
            path: impl AsRef<std::path::Path>,
        ) -> Result<(), crate::TensorError> {
            let path = path.as_ref();
            let bytes = self.state_to_bytes()?;
            std::fs::write(path, bytes).map_err(|source| crate::TensorError::Io {
                path: path.to_path_buf(),
                source,
            })
        }

        /// Load the optimiser state from a safetensors file.
        pub fn load_state(
            &mut self,
            path: impl AsRef<std::path::Path>,
        ) -> Result<(), crate::TensorError> {
            let path = path.as_ref();
            let bytes = std::fs::read(path).map_err(|source| crate::TensorError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            self.load_state_bytes(&bytes, &path.display().to_string())
        }
    }
}
