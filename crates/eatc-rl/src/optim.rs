//! Adam with exportable state (for exact checkpoint resume).
//!
//! `eatc_tensor::Adam` keeps its moments private, so a checkpoint could not
//! restore them. This is the same update — PyTorch's `_single_tensor_adam`
//! in the same operation order as `eatc-tensor`'s kernel — over the public
//! [`ParamStore`] API, with its state saved and loaded, and a fused
//! finiteness check of the updated parameters (the NaN guard costs one add
//! per scalar).

use crate::checkpoint::Arrays;
use crate::RlError;
use eatc_tensor::{AdamConfig, ParamStore};

/// Run `f` compiled for the best SIMD level detected at run time (pulp's
/// dispatch, as faer and `eatc-tensor` do), so the plain loop inside
/// auto-vectorises for AVX2/AVX-512.
#[inline(always)]
fn simd<R>(f: impl FnOnce() -> R) -> R {
    faer::traits::pulp::Arch::new().dispatch(f)
}

/// Adam over every parameter of one store.
#[derive(Debug, Clone)]
pub struct AdamState {
    config: AdamConfig,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
    steps: Vec<u64>,
    scratch: Vec<f32>,
}

impl AdamState {
    /// Zero moments for `store`'s parameters.
    pub fn new(store: &ParamStore, config: AdamConfig) -> Self {
        let m: Vec<Vec<f32>> = store
            .ids()
            .map(|id| vec![0.0; store.value(id).len()])
            .collect();
        AdamState {
            config,
            v: m.clone(),
            steps: vec![0; m.len()],
            m,
            scratch: Vec::new(),
        }
    }

    /// Per-parameter step counts.
    pub fn steps(&self) -> &[u64] {
        &self.steps
    }

    /// One update of every parameter with a present gradient. Returns the
    /// name of the first parameter that became non-finite, if any.
    pub fn step(&mut self, store: &mut ParamStore) -> Option<String> {
        let c = self.config;
        let ids: Vec<_> = store.ids().collect();
        assert_eq!(ids.len(), self.m.len(), "AdamState::step: store changed");
        let mut bad = None;
        for (k, id) in ids.into_iter().enumerate() {
            if !store.has_grad(id) {
                continue;
            }
            self.scratch.clear();
            self.scratch.extend_from_slice(store.grad(id));
            self.steps[k] += 1;
            let t = self.steps[k] as i32;
            let bc1 = 1.0 - f64::from(c.beta1).powi(t);
            let bc2 = 1.0 - f64::from(c.beta2).powi(t);
            let step_size = (f64::from(c.lr) / bc1) as f32;
            let bc2_sqrt = bc2.sqrt() as f32;
            let (ob1, ob2) = (1.0 - c.beta1, 1.0 - c.beta2);
            let (b2, eps) = (c.beta2, c.eps);
            let p = store.value_mut(id);
            let (m, v, g) = (&mut self.m[k], &mut self.v[k], &self.scratch);
            let finite = simd(|| {
                let mut ok = true;
                for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                    *m += ob1 * (g - *m);
                    *v = *v * b2 + ob2 * (g * g);
                    let denom = v.sqrt() / bc2_sqrt + eps;
                    *p += -step_size * (*m / denom);
                    ok &= p.is_finite();
                }
                ok
            });
            if !finite && bad.is_none() {
                bad = Some(store.name(id).to_string());
            }
        }
        bad
    }

    /// The moments as named arrays `"{prefix}.m.{param}"`, `"{prefix}.v.{param}"`.
    pub(crate) fn export<'a>(
        &'a self,
        store: &ParamStore,
        prefix: &str,
        out: &mut Vec<(String, Vec<usize>, &'a [f32])>,
    ) {
        for (k, id) in store.ids().enumerate() {
            let n = self.m[k].len();
            out.push((
                format!("{prefix}.m.{}", store.name(id)),
                vec![n],
                &self.m[k],
            ));
            out.push((
                format!("{prefix}.v.{}", store.name(id)),
                vec![n],
                &self.v[k],
            ));
        }
    }

    /// Restore moments (from `arrays`) and step counts.
    pub(crate) fn import(
        &mut self,
        store: &ParamStore,
        prefix: &str,
        arrays: &mut Arrays,
        steps: &[u64],
        meta: &std::path::Path,
    ) -> Result<(), RlError> {
        if steps.len() != self.steps.len() {
            return Err(RlError::ckpt(
                meta,
                format!(
                    "`{prefix}` has {} step counts, expected {}",
                    steps.len(),
                    self.steps.len()
                ),
            ));
        }
        for (k, id) in store.ids().enumerate() {
            let n = self.m[k].len();
            self.m[k] = arrays.take(&format!("{prefix}.m.{}", store.name(id)), &[n])?;
            self.v[k] = arrays.take(&format!("{prefix}.v.{}", store.name(id)), &[n])?;
        }
        self.steps.copy_from_slice(steps);
        Ok(())
    }
}

/// Adam on one scalar (`log α`), same formulas.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ScalarAdam {
    /// First moment.
    pub m: f32,
    /// Second moment.
    pub v: f32,
    /// Steps taken.
    pub t: u64,
}

impl ScalarAdam {
    /// Apply one update with gradient `g` to `x`.
    pub fn step(&mut self, x: &mut f32, g: f32, c: &AdamConfig) {
        self.t += 1;
        let t = self.t as i32;
        let bc1 = 1.0 - f64::from(c.beta1).powi(t);
        let bc2 = 1.0 - f64::from(c.beta2).powi(t);
        let step_size = (f64::from(c.lr) / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        self.m += (1.0 - c.beta1) * (g - self.m);
        self.v = self.v * c.beta2 + (1.0 - c.beta2) * (g * g);
        let denom = self.v.sqrt() / bc2_sqrt + c.eps;
        *x += -step_size * (self.m / denom);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eatc_tensor::{Adam, SaveLayout};

    #[test]
    fn matches_eatc_tensor_adam_bit_for_bit() {
        let mut a = ParamStore::new();
        let id = a.add(
            "w",
            2,
            3,
            SaveLayout::AsIs,
            &[0.1, -0.2, 0.3, 0.4, -0.5, 0.6],
        );
        let mut b = a.clone();
        let cfg = AdamConfig::with_lr(1e-2);
        let mut ours = AdamState::new(&a, cfg);
        let mut theirs = Adam::new(&b, cfg);
        for step in 0..5 {
            let g: Vec<f32> = (0..6).map(|i| ((i + step) as f32 * 0.7).sin()).collect();
            a.grad_mut(id).copy_from_slice(&g);
            b.grad_mut(id).copy_from_slice(&g);
            assert!(ours.step(&mut a).is_none());
            theirs.step(&mut b);
            assert_eq!(a.value(id), b.value(id));
        }
        let mut s = ScalarAdam::default();
        let mut x = 0.0f32;
        let mut store = ParamStore::new();
        let sid = store.add("x", 1, 1, SaveLayout::Vector, &[0.0]);
        let mut adam = Adam::new(&store, cfg);
        for g in [0.3f32, -1.0, 2.0] {
            s.step(&mut x, g, &cfg);
            store.grad_mut(sid)[0] = g;
            adam.step(&mut store);
            assert_eq!(x, store.value(sid)[0]);
        }
    }

    #[test]
    fn reports_the_parameter_that_became_non_finite() {
        let mut a = ParamStore::new();
        a.add("ok", 1, 2, SaveLayout::AsIs, &[0.0, 0.0]);
        let bad = a.add("bad", 1, 2, SaveLayout::AsIs, &[0.0, f32::INFINITY]);
        let mut ours = AdamState::new(&a, AdamConfig::default());
        a.grad_mut(bad).copy_from_slice(&[1.0, 1.0]);
        assert_eq!(ours.step(&mut a).as_deref(), Some("bad"));
    }
}
