//! Optimiser glue: [`eatc_tensor::Adam`] with the NaN guard and the
//! checkpoint layout of [`crate::checkpoint`], and Adam on one scalar
//! (`log α`).
//!
//! The learners use `eatc_tensor::Adam` directly; this module only adds the
//! parameter *name* to its fused finiteness check ([`adam_step`]) and keeps
//! the moments in `optim.safetensors` as `"{prefix}.m.{param}"`,
//! `"{prefix}.v.{param}"` with the step counts in `meta.json` (the layout
//! checkpoints have always had, so old checkpoints still load).

use crate::checkpoint::Arrays;
use crate::RlError;
use eatc_tensor::{Adam, AdamConfig, ParamStore};

/// One Adam update of every parameter of `store` with a present gradient;
/// returns the name of the first parameter that became non-finite.
pub fn adam_step(opt: &mut Adam, store: &mut ParamStore) -> Option<String> {
    opt.step_checked(store).map(|id| store.name(id).to_string())
}

/// The moments of `opt` as named arrays `"{prefix}.m.{param}"`,
/// `"{prefix}.v.{param}"`.
pub(crate) fn export_adam<'a>(
    opt: &'a Adam,
    store: &ParamStore,
    prefix: &str,
    out: &mut Vec<(String, Vec<usize>, &'a [f32])>,
) {
    for (k, id) in store.ids().enumerate() {
        let (m, v) = opt.moments(k);
        out.push((format!("{prefix}.m.{}", store.name(id)), vec![m.len()], m));
        out.push((format!("{prefix}.v.{}", store.name(id)), vec![v.len()], v));
    }
}

/// Restore the moments of `opt` (from `arrays`) and its step counts (from
/// `meta`).
pub(crate) fn import_adam(
    opt: &mut Adam,
    store: &ParamStore,
    prefix: &str,
    arrays: &mut Arrays,
    steps: &[u64],
    meta: &std::path::Path,
) -> Result<(), RlError> {
    if steps.len() != opt.steps().len() {
        return Err(RlError::ckpt(
            meta,
            format!(
                "`{prefix}` has {} step counts, expected {}",
                steps.len(),
                opt.steps().len()
            ),
        ));
    }
    let mut moments = Vec::with_capacity(steps.len());
    for (k, id) in store.ids().enumerate() {
        let n = opt.moments(k).0.len();
        let m = arrays.take(&format!("{prefix}.m.{}", store.name(id)), &[n])?;
        let v = arrays.take(&format!("{prefix}.v.{}", store.name(id)), &[n])?;
        moments.push((m, v));
    }
    opt.set_state(moments, steps.to_vec())
        .map_err(|e| RlError::ckpt(meta, format!("`{prefix}`: {e}")))
}

/// Adam on one scalar (`log α`), with `eatc_tensor::Adam`'s formulas.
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
    use eatc_tensor::SaveLayout;

    #[test]
    fn scalar_adam_matches_eatc_tensor_adam_bit_for_bit() {
        let cfg = AdamConfig::with_lr(1e-2);
        let mut s = ScalarAdam::default();
        let mut x = 0.0f32;
        let mut store = ParamStore::new();
        let sid = store.add("x", 1, 1, SaveLayout::Vector, &[0.0]);
        let mut adam = Adam::new(&store, cfg);
        for g in [0.3f32, -1.0, 2.0] {
            s.step(&mut x, g, &cfg);
            store.grad_mut(sid)[0] = g;
            assert!(adam_step(&mut adam, &mut store).is_none());
            assert_eq!(x, store.value(sid)[0]);
        }
    }

    #[test]
    fn reports_the_parameter_that_became_non_finite() {
        let mut a = ParamStore::new();
        a.add("ok", 1, 2, SaveLayout::AsIs, &[0.0, 0.0]);
        let bad = a.add("bad", 1, 2, SaveLayout::AsIs, &[0.0, f32::INFINITY]);
        let mut opt = Adam::new(&a, AdamConfig::default());
        a.grad_mut(bad).copy_from_slice(&[1.0, 1.0]);
        assert_eq!(adam_step(&mut opt, &mut a).as_deref(), Some("bad"));
    }

    #[test]
    fn moments_round_trip_through_the_checkpoint_arrays() {
        let dir = std::env::temp_dir().join(format!("eatc-rl-optim-{}", std::process::id()));
        crate::checkpoint::create_dir(&dir).unwrap();
        let mut store = ParamStore::new();
        let w = store.add("w", 2, 2, SaveLayout::AsIs, &[0.1, -0.2, 0.3, 0.4]);
        store.add("unused", 1, 1, SaveLayout::Vector, &[1.0]);
        let mut opt = Adam::new(&store, AdamConfig::with_lr(1e-2));
        for k in 0..3 {
            store.zero_grad();
            store.grad_mut(w).fill(0.5 - k as f32);
            adam_step(&mut opt, &mut store);
        }
        let mut arrays = Vec::new();
        export_adam(&opt, &store, "opt", &mut arrays);
        let path = dir.join("optim.safetensors");
        crate::checkpoint::save_arrays(&path, &arrays).unwrap();
        let mut back = Adam::new(&store, AdamConfig::with_lr(1e-2));
        let mut loaded = Arrays::load(&path).unwrap();
        import_adam(&mut back, &store, "opt", &mut loaded, opt.steps(), &path).unwrap();
        loaded.finish().unwrap();
        assert_eq!(back.steps(), &[3, 0]);
        assert_eq!(back.moments(0), opt.moments(0));
        // A wrong number of step counts names the optimiser.
        let mut loaded = Arrays::load(&path).unwrap();
        let e = import_adam(&mut back, &store, "opt", &mut loaded, &[1], &path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`opt` has 1 step counts"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
