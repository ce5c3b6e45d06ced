//! Pieces shared by the learners.

use crate::lanes::Lanes;
use crate::RlError;

/// How a policy acts: `Explore` samples (uniformly random during SAC's
/// warm-up), `Deterministic` takes `tanh(μ)` for SAC, the mean for a Gaussian
/// A2C policy, the arg-max for categorical policies (evaluation). The type is
/// `eatc-core`'s, so the learners plug into the trainer's traits directly.
pub use eatc_core::ActMode;

/// The accessors both SAC learners have alike (`alpha`, `target_entropy`,
/// `env_steps`, `updates`, `replay`, `learning_started`, `stores`), expanded
/// inside `impl $ty`: the fields they read have the same names in both.
macro_rules! sac_accessors {
    ($ty:ident) => {
        /// The current entropy coefficient α.
        pub fn alpha(&self) -> f32 {
            self.log_alpha.exp()
        }
        /// The target entropy H̄ in use.
        pub fn target_entropy(&self) -> f32 {
            self.target_entropy
        }
        /// Environment steps stored so far.
        pub fn env_steps(&self) -> u64 {
            self.env_steps
        }
        /// Gradient updates done so far.
        pub fn updates(&self) -> u64 {
            self.updates
        }
        /// The replay buffer.
        pub fn replay(&self) -> &ReplayBuffer {
            &self.replay
        }
        /// Whether warm-up is over (`env_steps >= learning_starts` and a
        /// transition stored): `act` uses the policy and
        #[doc = concat!("[`", stringify!($ty), "::update`]")]
        /// should be called.
        pub fn learning_started(&self) -> bool {
            self.env_steps >= self.config.learning_starts as u64 && !self.replay.is_empty()
        }
        /// Parameters of the actor, the critics and the target critics (for
        /// inspection and tests).
        pub fn stores(&self) -> [&ParamStore; 5] {
            [
                &self.actor.store,
                &self.critics[0].store,
                &self.critics[1].store,
                &self.targets[0].store,
                &self.targets[1].store,
            ]
        }
    };
}
pub(crate) use sac_accessors;

/// Run two closures, side by side on the two [`Lanes`] when given, else one
/// after the other. The results do not depend on which.
pub(crate) fn join<A, B, RA, RB>(par: Option<&Lanes>, a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    match par {
        Some(lanes) => lanes.join(a, b),
        None => {
            let ra = a();
            (ra, b())
        }
    }
}

/// The update's second lane for `threads >= 2` (an update has two lanes, so
/// more threads than two add nothing), or `None` for one thread.
pub(crate) fn make_pool(threads: usize) -> Result<Option<Lanes>, RlError> {
    if threads <= 1 {
        return Ok(None);
    }
    Lanes::new().map(Some).map_err(|e| RlError::Config {
        field: "threads",
        value: format!("{threads} ({e})"),
        reason: "could not start the update's second thread",
    })
}

/// The NaN guard on a loss value.
pub(crate) fn guard(
    learner: &'static str,
    what: &'static str,
    value: f32,
    step: u64,
) -> Result<(), RlError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(RlError::NonFiniteLoss {
            learner,
            what,
            value,
            step,
        })
    }
}

/// The NaN guard on parameters after an optimiser step.
pub(crate) fn guard_param(
    learner: &'static str,
    bad: Option<String>,
    step: u64,
) -> Result<(), RlError> {
    match bad {
        None => Ok(()),
        Some(name) => Err(RlError::NonFiniteParam {
            learner,
            name,
            step,
        }),
    }
}

/// Map an `eatc-tensor` file error into a checkpoint error.
pub(crate) fn tensor_err(path: &std::path::Path, e: eatc_tensor::TensorError) -> RlError {
    RlError::ckpt(path, e.to_string())
}

/// Add the gradients of `shadow` (a copy of `main`'s parameters, with the
/// same ids, that recorded the second half of a batch) into `main`'s.
pub(crate) fn add_shadow_grads(
    main: &mut eatc_tensor::ParamStore,
    shadow: &eatc_tensor::ParamStore,
) {
    for id in shadow.ids() {
        if shadow.has_grad(id) {
            let src = shadow.grad(id);
            for (d, s) in main.grad_mut(id).iter_mut().zip(src) {
                *d += *s;
            }
        }
    }
}
