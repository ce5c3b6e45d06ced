//! Advantage actor-critic (Mnih et al. 2016) with a Gaussian policy
//! (continuous actions — the environment generator's `b_t`), a
//! categorical one, or a factored categorical one (the gridworld EG: one
//! independent 5-way choice per movable obstacle, stored as one joint index).
//!
//! The caller [`record`](A2c::record)s steps — each with its true next
//! observation and the terminal/truncated flags, like the replay buffer —
//! and calls [`update`](A2c::update), which does one gradient step on the
//! recorded rollout and clears it:
//!
//! - n-step returns `R_t` (stopping at episode ends, bootstrapping from
//!   `V(s')` unless terminal; [`crate::math::n_step_returns`]);
//! - advantage `A_t = R_t − V(s_t)` (detached);
//! - loss `−mean(A_t log π(a_t|s_t)) + c_v mean (V(s_t) − R_t)² − c_e H(π)`;
//! - Adam, with the global gradient norm clipped (SB3's 0.5 by default).
//!
//! A Gaussian policy has a state-independent learned `log σ`
//! (`policy.log_std`); [`act`](A2c::act) returns the *unclipped* sample
//! (clip it into the action space before applying it — `Perturbable::perturb`
//! does — and record the unclipped value, so the log-likelihood is exact).

use crate::checkpoint::{self, export_adam, import_adam, Arrays};
use crate::common::{guard, guard_param, tensor_err, ActMode};
use crate::config::A2cConfig;
use crate::math::{fill_standard_normal, n_step_returns, HALF_LN_2PI};
use crate::nets::{InferScratch, Net};
use crate::optim::adam_step;
use crate::RlError;
use eatc_core::{Rng, Space};
use eatc_tensor::{Adam, AdamConfig, Graph, ParamId, ParamStore, SaveLayout, Threads};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::path::Path;

const LEARNER: &str = "a2c";
const FORMAT: &str = "eatc-rl-a2c";
const VERSION: u32 = 1;

/// The policy's distribution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PolicyKind {
    /// Diagonal Gaussian over `dim` continuous actions.
    Gaussian {
        /// Action dimension.
        dim: usize,
    },
    /// Categorical over `n` actions (one `f32` index).
    Categorical {
        /// Number of actions.
        n: usize,
    },
    /// `factors` independent categoricals over `n` choices each (SB3's
    /// `MultiDiscrete` with equal sizes), stored as one `f32` joint index
    /// `Σ_i d_i n^i` so that it acts in `Space::Discrete(n^factors)`. The
    /// policy outputs `factors · n` logits; `log π(a) = Σ_i log π_i(d_i)` and
    /// the entropy is the sum of the factors'. Where a joint action is a
    /// product of separate choices (which way each of three obstacles moves)
    /// this learns each choice from every proposal that made it, where a
    /// `n^factors`-way categorical learns each joint action only from itself.
    Factored {
        /// Choices per factor.
        n: usize,
        /// Number of factors.
        factors: usize,
    },
}

impl PolicyKind {
    /// From an action space: a box gives a Gaussian, a discrete space a
    /// categorical policy.
    pub fn from_space(space: &Space) -> Self {
        match space {
            Space::Box { low, .. } => PolicyKind::Gaussian { dim: low.len() },
            Space::Discrete(n) => PolicyKind::Categorical { n: *n },
        }
    }
    fn action_dim(self) -> usize {
        match self {
            PolicyKind::Gaussian { dim } => dim,
            PolicyKind::Categorical { .. } | PolicyKind::Factored { .. } => 1,
        }
    }
    fn out_dim(self) -> usize {
        match self {
            PolicyKind::Gaussian { dim } => dim,
            PolicyKind::Categorical { n } => n,
            PolicyKind::Factored { n, factors } => n * factors,
        }
    }
    /// Number of distinct discrete actions (`None` for a Gaussian).
    pub fn discrete_actions(self) -> Option<usize> {
        match self {
            PolicyKind::Gaussian { .. } => None,
            PolicyKind::Categorical { n } => Some(n),
            PolicyKind::Factored { n, factors } => {
                n.checked_pow(u32::try_from(factors).unwrap_or(u32::MAX))
            }
        }
    }
}

/// Sample from (or take the arg-max of) the softmax of `logits`.
fn pick_categorical(logits: &[f32], mode: ActMode, rng: &mut Rng) -> usize {
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    match mode {
        ActMode::Deterministic => logits.iter().position(|&v| v == m).unwrap_or(0),
        ActMode::Explore => {
            let s: f32 = logits.iter().map(|v| (v - m).exp()).sum();
            let u: f32 = rng.random::<f32>() * s;
            let mut acc = 0.0;
            for (k, v) in logits.iter().enumerate() {
                acc += (v - m).exp();
                if u < acc {
                    return k;
                }
            }
            logits.len() - 1
        }
    }
}

/// Statistics of one A2C update.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct A2cStats {
    /// `−mean(A log π)`.
    pub policy_loss: f32,
    /// `mean (V − R)²`.
    pub value_loss: f32,
    /// Mean policy entropy.
    pub entropy: f32,
    /// Global gradient norm before clipping.
    pub grad_norm: f32,
    /// Mean n-step return of the rollout.
    pub mean_return: f32,
    /// Steps in the rollout.
    pub steps: usize,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Rollout {
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Meta {
    format: String,
    version: u32,
    config: A2cConfig,
    obs_dim: usize,
    kind: PolicyKind,
    updates: u64,
    adam_steps: Vec<u64>,
    rollout: Rollout,
    rng: Rng,
}

/// A2C (see the module docs).
#[derive(Debug)]
pub struct A2c {
    config: A2cConfig,
    obs_dim: usize,
    kind: PolicyKind,
    store: ParamStore,
    policy: Net,
    value: Net,
    log_std: Option<ParamId>,
    opt: Adam,
    rollout: Rollout,
    g: Graph,
    scratch: InferScratch,
    out: Vec<f32>,
    noise: Vec<f32>,
    next_values: Vec<f32>,
    returns: Vec<f32>,
    adv: Vec<f32>,
    idx: Vec<usize>,
    updates: u64,
}

impl A2c {
    /// A new learner for `obs_dim` observation features and the policy
    /// `kind` (see [`PolicyKind::from_space`]).
    pub fn new(
        config: A2cConfig,
        obs_dim: usize,
        kind: PolicyKind,
        rng: &mut Rng,
    ) -> Result<Self, RlError> {
        config.validate()?;
        let bad_discrete = match kind {
            PolicyKind::Gaussian { .. } => false,
            PolicyKind::Categorical { n } => n < 2,
            PolicyKind::Factored { n, factors } => {
                n < 2 || factors == 0 || kind.discrete_actions().is_none_or(|total| total > 1 << 24)
            }
        };
        if kind.out_dim() == 0 || bad_discrete {
            return Err(RlError::Config {
                field: "policy",
                value: format!("{kind:?}"),
                reason: "needs >= 1 continuous or >= 2 discrete actions \
                         (at most 2^24 joint actions, exact as an f32 index)",
            });
        }
        let mut store = ParamStore::new();
        let grid = config.grid_net.as_ref();
        let policy = Net::build(
            &mut store,
            "policy",
            obs_dim,
            &config.hidden,
            grid,
            kind.out_dim(),
            rng,
        );
        if config.policy_init_scale != 1.0 {
            let out = policy.output_layer();
            for id in [out.weight, out.bias] {
                for v in store.value_mut(id) {
                    *v *= config.policy_init_scale;
                }
            }
        }
        let value = Net::build(&mut store, "value", obs_dim, &config.hidden, grid, 1, rng);
        let log_std = match kind {
            PolicyKind::Gaussian { dim } => Some(store.add(
                "policy.log_std",
                1,
                dim,
                SaveLayout::Vector,
                &vec![config.log_std_init; dim],
            )),
            PolicyKind::Categorical { .. } | PolicyKind::Factored { .. } => None,
        };
        let opt = Adam::new(&store, AdamConfig::with_lr(config.lr));
        Ok(A2c {
            obs_dim,
            kind,
            store,
            policy,
            value,
            log_std,
            opt,
            rollout: Rollout::default(),
            g: Graph::new(Threads::Single),
            scratch: InferScratch::default(),
            out: vec![0.0; kind.out_dim()],
            noise: vec![0.0; kind.out_dim()],
            next_values: Vec::new(),
            returns: Vec::new(),
            adv: Vec::new(),
            idx: Vec::new(),
            updates: 0,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &A2cConfig {
        &self.config
    }
    /// The policy kind.
    pub fn kind(&self) -> PolicyKind {
        self.kind
    }
    /// Updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }
    /// Steps recorded since the last update.
    pub fn recorded(&self) -> usize {
        self.rollout.rewards.len()
    }
    /// The parameters (`policy.*`, `value.*`).
    pub fn store(&self) -> &ParamStore {
        &self.store
    }

    /// The value estimate `V(obs)`.
    pub fn value(&mut self, obs: &[f32]) -> f32 {
        let mut v = [0.0f32];
        self.value
            .infer(&self.store, obs, &mut self.scratch, &mut v);
        v[0]
    }

    /// Write an action for `obs`: a Gaussian sample `μ + σ ε` (unclipped) or
    /// its mean; a categorical sample or the arg-max (one `f32` index).
    pub fn act(&mut self, obs: &[f32], mode: ActMode, rng: &mut Rng, action_out: &mut [f32]) {
        assert_eq!(obs.len(), self.obs_dim, "A2c::act: obs length");
        assert_eq!(
            action_out.len(),
            self.kind.action_dim(),
            "A2c::act: action length"
        );
        self.policy
            .infer(&self.store, obs, &mut self.scratch, &mut self.out);
        match self.kind {
            PolicyKind::Gaussian { dim } => {
                if mode == ActMode::Explore {
                    fill_standard_normal(rng, &mut self.noise);
                }
                let ls = self.log_std.map(|id| self.store.value(id)).unwrap_or(&[]);
                for k in 0..dim {
                    action_out[k] = match mode {
                        ActMode::Explore => self.out[k] + ls[k].exp() * self.noise[k],
                        ActMode::Deterministic => self.out[k],
                    };
                }
            }
            PolicyKind::Categorical { .. } => {
                action_out[0] = pick_categorical(&self.out, mode, rng) as f32;
            }
            PolicyKind::Factored { n, .. } => {
                let (mut code, mut place) = (0usize, 1usize);
                for logits in self.out.chunks_exact(n) {
                    code += place * pick_categorical(logits, mode, rng);
                    place *= n;
                }
                action_out[0] = code as f32;
            }
        }
    }

    /// Record one step: `next_obs` is the true next observation (the final
    /// one at a truncation), `terminated` cuts bootstrapping, `truncated`
    /// ends the episode but bootstraps.
    pub fn record(
        &mut self,
        obs: &[f32],
        action: &[f32],
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
        truncated: bool,
    ) {
        assert_eq!(obs.len(), self.obs_dim, "A2c::record: obs length");
        assert_eq!(next_obs.len(), self.obs_dim, "A2c::record: next_obs length");
        assert_eq!(
            action.len(),
            self.kind.action_dim(),
            "A2c::record: action length"
        );
        if let Some(n) = self.kind.discrete_actions() {
            assert!(
                action[0] >= 0.0 && (action[0] as usize) < n,
                "A2c::record: action {} out of range",
                action[0]
            );
        }
        let r = &mut self.rollout;
        r.obs.extend_from_slice(obs);
        r.actions.extend_from_slice(action);
        r.rewards.push(reward);
        r.next_obs.extend_from_slice(next_obs);
        r.terminated.push(terminated);
        r.truncated.push(truncated);
    }

    /// One gradient step on the recorded rollout, which is then cleared.
    pub fn update(&mut self) -> Result<A2cStats, RlError> {
        let n = self.rollout.rewards.len();
        if n == 0 {
            return Err(RlError::EmptyRollout);
        }
        let step = self.updates + 1;
        let od = self.obs_dim;
        let cfg = self.config.clone();
        let A2c {
            store,
            policy,
            value,
            log_std,
            opt,
            rollout,
            g,
            next_values,
            returns,
            adv,
            idx,
            kind,
            ..
        } = self;
        g.clear();
        let o = g.constant(&rollout.obs, n, od);
        let no = g.constant(&rollout.next_obs, n, od);
        let vn = value.forward_frozen(g, store, no);
        next_values.clear();
        next_values.extend_from_slice(g.value(vn));
        returns.resize(n, 0.0);
        n_step_returns(
            &rollout.rewards,
            &rollout.terminated,
            &rollout.truncated,
            next_values,
            cfg.gamma,
            cfg.n_steps,
            returns,
        );
        let v = value.forward(g, store, o);
        adv.clear();
        adv.extend(returns.iter().zip(g.value(v)).map(|(r, v)| r - v));
        if cfg.normalize_advantage && n > 1 {
            let mean = adv.iter().sum::<f32>() / n as f32;
            let var = adv.iter().map(|a| (a - mean) * (a - mean)).sum::<f32>() / (n - 1) as f32;
            let inv = 1.0 / (var.sqrt() + 1e-8);
            for a in adv.iter_mut() {
                *a = (*a - mean) * inv;
            }
        }
        let out = policy.forward(g, store, o);
        let (logp, entropy) = match *kind {
            PolicyKind::Gaussian { dim } => {
                let ls = g.param(store, log_std.expect("gaussian policy has log_std"));
                let a = g.constant(&rollout.actions, n, dim);
                let lp = g.gaussian_log_prob(a, out, ls);
                let s = g.sum_all(ls);
                let ent = g.add_scalar(s, dim as f32 * (0.5 + HALF_LN_2PI));
                (lp, ent)
            }
            PolicyKind::Categorical { n: k } => {
                idx.clear();
                idx.extend(rollout.actions.iter().map(|&a| (a as usize).min(k - 1)));
                let lsm = g.log_softmax(out);
                let lp = g.gather(lsm, idx);
                let p = g.exp(lsm);
                let pl = g.mul(p, lsm);
                let s = g.sum_all(pl);
                let ent = g.mul_scalar(s, -1.0 / n as f32);
                (lp, ent)
            }
            PolicyKind::Factored { n: k, factors } => {
                let mut lp_sum: Option<eatc_tensor::Var> = None;
                let mut pl_sum: Option<eatc_tensor::Var> = None;
                let mut place = 1usize;
                for f in 0..factors {
                    idx.clear();
                    idx.extend(rollout.actions.iter().map(|&a| ((a as usize) / place) % k));
                    place *= k;
                    let logits = g.slice_cols(out, f * k, (f + 1) * k);
                    let lsm = g.log_softmax(logits);
                    let lp = g.gather(lsm, idx);
                    let p = g.exp(lsm);
                    let pl = g.mul(p, lsm);
                    let s = g.sum_all(pl);
                    lp_sum = Some(match lp_sum {
                        Some(acc) => g.add(acc, lp),
                        None => lp,
                    });
                    pl_sum = Some(match pl_sum {
                        Some(acc) => g.add(acc, s),
                        None => s,
                    });
                }
                let (lp, s) = (
                    lp_sum.expect("at least one factor"),
                    pl_sum.expect("at least one factor"),
                );
                let ent = g.mul_scalar(s, -1.0 / n as f32);
                (lp, ent)
            }
        };
        let at = g.constant(adv, n, 1);
        let pa = g.mul(logp, at);
        let pm = g.mean_all(pa);
        let policy_loss = g.neg(pm);
        let rt = g.constant(returns, n, 1);
        let value_loss = g.mse_loss(v, rt);
        let vl = g.mul_scalar(value_loss, cfg.vf_coef);
        let el = g.mul_scalar(entropy, -cfg.ent_coef);
        let l = g.add(policy_loss, vl);
        let loss = g.add(l, el);
        let stats = A2cStats {
            policy_loss: g.scalar(policy_loss),
            value_loss: g.scalar(value_loss),
            entropy: g.scalar(entropy),
            grad_norm: 0.0,
            mean_return: returns.iter().sum::<f32>() / n as f32,
            steps: n,
        };
        guard(LEARNER, "policy loss", stats.policy_loss, step)?;
        guard(LEARNER, "value loss", stats.value_loss, step)?;
        guard(LEARNER, "entropy", stats.entropy, step)?;
        store.zero_grad();
        g.backward(loss, store);
        let grad_norm = match cfg.max_grad_norm {
            Some(m) => store.clip_grad_norm(m),
            None => store.grad_norm(),
        };
        guard(LEARNER, "gradient norm", grad_norm, step)?;
        let bad = adam_step(opt, store);
        guard_param(LEARNER, bad, step)?;
        *rollout = Rollout::default();
        self.updates = step;
        Ok(A2cStats { grad_norm, ..stats })
    }

    /// Save a checkpoint: `a2c.safetensors` (weights), `optim.safetensors`,
    /// `meta.json` (config, counters, the pending rollout, `rng`).
    pub fn save(&self, dir: impl AsRef<Path>, rng: &Rng) -> Result<(), RlError> {
        let dir = dir.as_ref();
        checkpoint::create_dir(dir)?;
        let p = dir.join("a2c.safetensors");
        self.store.save(&p).map_err(|e| tensor_err(&p, e))?;
        let mut arrays = Vec::new();
        export_adam(&self.opt, &self.store, "a2c", &mut arrays);
        checkpoint::save_arrays(&dir.join("optim.safetensors"), &arrays)?;
        checkpoint::write_json(
            &dir.join("meta.json"),
            &Meta {
                format: FORMAT.into(),
                version: VERSION,
                config: self.config.clone(),
                obs_dim: self.obs_dim,
                kind: self.kind,
                updates: self.updates,
                adam_steps: self.opt.steps().to_vec(),
                rollout: self.rollout.clone(),
                rng: rng.clone(),
            },
        )
    }

    /// Load a checkpoint written by [`A2c::save`]; returns the learner and
    /// the saved RNG.
    pub fn load(dir: impl AsRef<Path>) -> Result<(Self, Rng), RlError> {
        let dir = dir.as_ref();
        let meta_path = dir.join("meta.json");
        let meta: Meta = checkpoint::read_json(&meta_path)?;
        if meta.format != FORMAT || meta.version != VERSION {
            return Err(RlError::ckpt(
                &meta_path,
                format!(
                    "format `{}` v{}, expected `{FORMAT}` v{VERSION}",
                    meta.format, meta.version
                ),
            ));
        }
        let mut init = eatc_core::rng_from_seed(0);
        let mut a2c = A2c::new(meta.config, meta.obs_dim, meta.kind, &mut init)
            .map_err(|e| RlError::ckpt(&meta_path, e.to_string()))?;
        let p = dir.join("a2c.safetensors");
        a2c.store.load(&p).map_err(|e| tensor_err(&p, e))?;
        let mut arrays = Arrays::load(&dir.join("optim.safetensors"))?;
        import_adam(
            &mut a2c.opt,
            &a2c.store,
            "a2c",
            &mut arrays,
            &meta.adam_steps,
            &meta_path,
        )?;
        arrays.finish()?;
        a2c.rollout = meta.rollout;
        a2c.updates = meta.updates;
        Ok((a2c, meta.rng))
    }
}
