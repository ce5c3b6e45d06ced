//! Planner hyperparameters.

use crate::error::PlannerError;
use serde::{Deserialize, Serialize};

/// Settings of [`crate::PathPlanner`]. The paper gives no planner
/// hyperparameters; these defaults are ours (docs/DECISIONS.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Hidden layer sizes of the policy and of the cost model. Default `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Policy learning rate (Adam). Default 3e-4. 0 freezes the policy at
    /// its start, about the bisecting tree (its offset network's last layer
    /// starts at a hundredth of its drawn scale, bias zero), with noise
    /// `exp(init_log_std)`: the planner then proposes geometric midpoints,
    /// projected onto free space, while its cost model still learns
    /// (docs/DECISIONS.md, "A frozen planner").
    pub lr: f32,
    /// Cost-model learning rate (Adam). Default 1e-3.
    pub cost_lr: f32,
    /// Initial log-std of the midpoint, in normalised goal units (the goal
    /// box mapped to [−1, 1]). Default −1.5.
    pub init_log_std: f32,
    /// Learn the log-std by the policy gradient (else it stays at
    /// `init_log_std`). Default false: with the few midpoints of one episode
    /// per update, a learned std drifts to its upper clamp.
    pub learn_log_std: bool,
    /// Scale the std by the segment: a midpoint of (a, b) is drawn with std
    /// `exp(log_std) · ‖b̂ − â‖`, the segment's length in the normalised goal
    /// box, so the noise of a sub-goal is a fraction of the segment it
    /// splits at every layer and on every map. With `false` the std is
    /// `exp(log_std)` box units whatever the segment. Default true: with the
    /// absolute std of −1.5 (11 cm on the pusher's 1 m map) the training
    /// tree's deeper sub-goals of 5–10 cm segments scattered around the
    /// path (docs/DECISIONS.md "Planner exploration").
    pub relative_std: bool,
    /// Lower clamp of the log-std. Default −4.
    pub min_log_std: f32,
    /// Upper clamp of the log-std. Default 0.
    pub max_log_std: f32,
    /// Decay of the per-layer running-mean baseline. Default 0.9.
    pub baseline_decay: f32,
    /// Policy gradient steps per `train` call. Default 1.
    pub policy_steps: usize,
    /// Cost-model gradient steps per `train` call. Default 2.
    pub cost_steps: usize,
    /// Cost-model minibatch size. Default 128.
    pub cost_batch: usize,
    /// Segments in D_p before the cost model is trained. Default 64.
    pub cost_min_data: usize,
    /// Gradient steps the cost model takes before its predictions replace
    /// the Euclidean prior. Default 100 (50 `train` calls at the default
    /// `cost_steps`): a regressor after its first couple of steps predicts
    /// about 0 steps for every segment, which made unexecuted segments look
    /// free to the planner's credit assignment.
    pub cost_warmup_steps: usize,
    /// Steps per unit of goal-space distance for the Euclidean prior; 0 means
    /// `1 / ε` (an agent covering ε per step). Default 0.
    pub prior_steps_per_unit: f32,
    /// Gradient-norm clip. Default 1.0.
    pub max_grad_norm: f32,
    /// Weight λ of the pull toward the bisecting prior: the policy loss adds
    /// `λ · mean ‖offset‖²`, the offset of the mean from the midpoint before
    /// the squashing (a KL penalty toward the untrained planner, whose
    /// Gaussians share the policy's std). Without it, REINFORCE with
    /// batch-normalised advantages under Adam takes steps of the same size
    /// whether the costs carry a signal or are noise, and the mean drifts off
    /// the path on noise alone (docs/DECISIONS.md). 0 turns it off. Default
    /// 0.1.
    pub prior_weight: f32,
    /// What the policy gradient subtracts from a midpoint's cost
    /// ([`PlannerBaseline`]). Default `layer_mean`.
    pub baseline: PlannerBaseline,
    /// Guard the proposals: the planner proposes (and explores around) its
    /// learned mean μ for segment (a, b) only where its cost model prices
    /// the split below the bisecting one by its charge
    /// ([`PlannerConfig::charge`], by default c_φ(a, μ) + c_φ(μ, b) <
    /// (1 − `guard_margin`) · (c_φ(a, m) + c_φ(m, b)), m the midpoint);
    /// elsewhere it proposes m. The policy still learns from every sample;
    /// the guard only decides where its mean is used, so a mean that drifts
    /// on noisy costs cannot send the agent to sub-goals its own cost model
    /// calls dearer than bisecting ones (docs/DECISIONS.md, "A guarded
    /// planner"). Default false.
    pub guard: bool,
    /// The relative gain over bisection that the cost model must price
    /// before [`PlannerConfig::guard`] lets the learned mean through, in
    /// [0, 1). Default 0.05.
    pub guard_margin: f32,
    /// What a midpoint is charged for its two child segments
    /// ([`PlannerCharge`]), in the policy gradient and in the guard.
    /// Default `sum`, the paper's time cost of the layer's path.
    pub charge: PlannerCharge,
}

/// How the planner charges a midpoint g of segment (a, b) for the two
/// segments it makes ([`eatc_core::Planner::charge`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerCharge {
    /// c(a, g) + c(g, b): the time cost of the layer's path (paper Eq. 3).
    /// Where the agent's cost of a segment grows slower than its length
    /// (a segment it fails costs its budget whatever its length), a
    /// midpoint next to one end is cheaper than one in the middle: one half
    /// is free, the other no dearer than the whole.
    #[default]
    Sum,
    /// 2 · max(c(a, g), c(g, b)): the harder half, twice (the same scale as
    /// the sum when the halves are equal). Minimised where the two halves
    /// cost the same and as little as possible: the midpoint under a cost
    /// proportional to distance, a detour round an obstacle where there is
    /// one, never a split that leaves one half as hard as the parent.
    Balanced,
}

/// The baseline of the planner's REINFORCE: what is subtracted from the
/// cost c(a, g) + c(g, b) of a sampled midpoint g before it weights the
/// sample's log-probability. Neither depends on the sample, so both leave
/// the gradient unbiased; they differ in how much of the cost's spread they
/// remove.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerBaseline {
    /// The running mean of the layer's midpoint costs
    /// ([`PlannerConfig::baseline_decay`]). It does not know the segment:
    /// a midpoint of a long parent segment looks worse than one of a short
    /// segment whatever it does.
    #[default]
    LayerMean,
    /// The cost model's price of the policy's own mean μ for the same
    /// segment, charged as the samples are (by default c_φ(a, μ) + c_φ(μ, b)):
    /// the advantage says whether the sample
    /// did better than the planner's current choice for *this* segment.
    /// Until the cost model is in use (`cost_warmup_steps`), the layer mean.
    CostModel,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            hidden: vec![64, 64],
            lr: 3e-4,
            cost_lr: 1e-3,
            init_log_std: -1.5,
            learn_log_std: false,
            relative_std: true,
            min_log_std: -4.0,
            max_log_std: 0.0,
            baseline_decay: 0.9,
            policy_steps: 1,
            cost_steps: 2,
            cost_batch: 128,
            cost_min_data: 64,
            cost_warmup_steps: 100,
            prior_steps_per_unit: 0.0,
            max_grad_norm: 1.0,
            prior_weight: 0.1,
            baseline: PlannerBaseline::LayerMean,
            guard: false,
            guard_margin: 0.05,
            charge: PlannerCharge::Sum,
        }
    }
}

impl PlannerConfig {
    /// Check every field; the error names the field (`planner.KEY`) and its
    /// value. [`crate::PathPlanner::new`]'s own checks are a subset.
    pub fn validate(&self) -> Result<(), PlannerError> {
        fn bad(key: &str, v: impl std::fmt::Display, why: &str) -> Result<(), PlannerError> {
            Err(PlannerError::Config(format!("planner.{key} = {v} ({why})")))
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return bad("hidden", format!("{:?}", self.hidden), "non-empty, no zero");
        }
        if !(self.cost_lr.is_finite() && self.cost_lr > 0.0) {
            return bad("cost_lr", self.cost_lr, "must be finite and > 0");
        }
        for (key, v) in [
            ("init_log_std", self.init_log_std),
            ("min_log_std", self.min_log_std),
            ("max_log_std", self.max_log_std),
        ] {
            if !v.is_finite() {
                return bad(key, v, "must be finite");
            }
        }
        if self.min_log_std > self.max_log_std {
            return bad(
                "min_log_std",
                self.min_log_std,
                &format!("must be <= planner.max_log_std = {}", self.max_log_std),
            );
        }
        if !(0.0..1.0).contains(&self.guard_margin) {
            return bad("guard_margin", self.guard_margin, "must be in [0, 1)");
        }
        if !(0.0..1.0).contains(&self.baseline_decay) {
            return bad("baseline_decay", self.baseline_decay, "must be in [0, 1)");
        }
        if self.policy_steps == 0 {
            return bad("policy_steps", 0, "must be >= 1");
        }
        if self.cost_batch == 0 {
            return bad("cost_batch", 0, "must be >= 1");
        }
        for (key, v, zero) in [
            ("lr", self.lr, "0 freezes the policy"),
            (
                "prior_steps_per_unit",
                self.prior_steps_per_unit,
                "0: 1 / goal tolerance",
            ),
            (
                "prior_weight",
                self.prior_weight,
                "0: no pull toward the midpoint",
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, v, &format!("must be finite and >= 0; {zero}"));
            }
        }
        if !(self.max_grad_norm.is_finite() && self.max_grad_norm > 0.0) {
            return bad(
                "max_grad_norm",
                self.max_grad_norm,
                "must be finite and > 0",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bad_value_is_named() {
        PlannerConfig::default().validate().unwrap();
        type Case = (&'static str, fn(&mut PlannerConfig));
        let cases: [Case; 13] = [
            ("planner.lr = NaN", |c| c.lr = f32::NAN),
            ("planner.lr = -0.001", |c| c.lr = -1e-3),
            ("planner.cost_lr = -1", |c| c.cost_lr = -1.0),
            ("planner.max_grad_norm = NaN", |c| {
                c.max_grad_norm = f32::NAN
            }),
            ("planner.cost_batch = 0", |c| c.cost_batch = 0),
            ("planner.prior_weight = -1", |c| c.prior_weight = -1.0),
            ("planner.hidden = []", |c| c.hidden.clear()),
            ("planner.policy_steps = 0", |c| c.policy_steps = 0),
            ("planner.baseline_decay = 1", |c| c.baseline_decay = 1.0),
            ("planner.init_log_std = inf", |c| {
                c.init_log_std = f32::INFINITY
            }),
            ("planner.min_log_std = 1", |c| c.min_log_std = 1.0),
            ("planner.guard_margin = 1", |c| c.guard_margin = 1.0),
            ("planner.guard_margin = NaN", |c| c.guard_margin = f32::NAN),
        ];
        for (want, set) in cases {
            let mut c = PlannerConfig::default();
            set(&mut c);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(want), "{want}: {e}");
        }
    }
}
