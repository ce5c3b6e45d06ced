//! Optimiser glue: [`eatc_tensor::Adam`] with the NaN guard, and Adam on
//! one scalar (`log α`).
//!
//! The learners use `eatc_tensor::Adam` directly; this module only adds the
//! parameter *name* to its fused finiteness check ([`adam_step`]). Saving and
//! restoring the moments is checkpoint code ([`crate::checkpoint`]); this
//! module depends on no other module of the crate.

use eatc_tensor::{Adam, AdamConfig, ParamStore};

/// One Adam update of every parameter of `store` with a present gradient;
/// returns the name of the first parameter that became non-finite.
pub fn adam_step(opt: &mut Adam, store: &mut ParamStore) -> Option<String> {
    opt.step_checked(store).map(|id| store.name(id).to_string())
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
}
