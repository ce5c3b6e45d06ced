//! Pieces shared by the learners.

use crate::lanes::Lanes;
use crate::RlError;

/// How a policy acts: `Explore` samples (uniformly random during SAC's
/// warm-up), `Deterministic` takes `tanh(μ)` for SAC, the mean for a Gaussian
/// A2C policy, the arg-max for categorical policies (evaluation). The type is
/// `eatc-core`'s, so the learners plug into the trainer's traits directly.
pub use eatc_core::ActMode;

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
