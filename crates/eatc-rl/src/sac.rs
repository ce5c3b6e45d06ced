//! Soft Actor-Critic for continuous actions (Haarnoja et al. 2018b).
//!
//! Twin Q critics with Polyak-averaged targets, a tanh-squashed Gaussian
//! actor with the exact log-likelihood correction, automatic entropy tuning
//! of `log α` towards `H̄ = −dim(A)`.
//!
//! ## One update
//! All three losses are computed from the parameters *before* the update
//! (rlkit's order; SB3 computes the actor loss after the critic step):
//!
//! 1. `ã' , log π(ã'|s') = actor(s')` and `ã, log π(ã|s) = actor(s)`;
//! 2. `y = r + γ (1 − done) (min_i Q̄_i(s', ã') − α log π(ã'|s'))`;
//! 3. critic `i` minimises `½ mean (Q_i(s, a) − y)²`;
//! 4. the actor minimises `mean(α log π(ã|s) − min_i Q_i(s, ã))`;
//! 5. `log α` minimises `−log α · mean(log π(ã|s) + H̄)`;
//! 6. `Q̄_i ← (1 − τ) Q̄_i + τ Q_i` every `target_update_interval` updates.
//!
//! Because nothing waits on another loss's optimiser step, the work runs as
//! four parallel phases on two threads: the actor on `s'` beside the actor
//! on the two halves of `s`; the two target/critic forward passes; the two
//! `∂Q_i/∂ã` passes; then four tasks — the two critic steps (each with its
//! target's Polyak update) and the actor's backward pass on the two halves.
//! Each network's GEMMs stay single-threaded, so results are identical for
//! every thread count.
//!
//! Speed (see `docs/perf-notes.md`): frozen layers read their
//! weights in place and compute no weight gradient; the tanh-Gaussian head
//! (`ã`, `log π` and their gradients) is one fused kernel off the tape
//! ([`crate::math::squash_forward`]).
//!
//! `done` is the *terminal* flag: truncated transitions bootstrap (see
//! [`crate::replay`]).

use crate::checkpoint::{self, ReplayCursor, ReplaySave};
use crate::common::{add_shadow_grads, guard, guard_param, join, make_pool, ActMode};
use crate::config::{EntropyCoef, SacConfig};
use crate::math::{
    bound_targets, fill_standard_normal, sac_targets, squash_backward, squash_forward,
};
use crate::nets::{linear_row, mlp_infer, relu_mlp};
use crate::optim::{adam_step, ScalarAdam};
use crate::replay::{Batch, ReplayBuffer, Transition};
use crate::RlError;
use eatc_core::{Rng, Space};
use eatc_tensor::{Activation, Adam, AdamConfig, Graph, Linear, Mlp, ParamStore, Threads, Var};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::path::Path;

const LEARNER: &str = "sac";
const FORMAT: &str = "eatc-rl-sac";
const VERSION: u32 = 1;

/// Statistics of one SAC update.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SacStats {
    /// Mean of the two critics' losses `½ mean (Q_i − y)²`.
    pub critic_loss: f32,
    /// Actor loss `mean(α log π − min Q)`.
    pub actor_loss: f32,
    /// α used in this update.
    pub alpha: f32,
    /// Entropy-coefficient loss (0 with a fixed α).
    pub alpha_loss: f32,
    /// Policy entropy estimate `−mean log π(ã|s)`.
    pub entropy: f32,
    /// Mean of `Q_1(s, a)` over the batch.
    pub q_mean: f32,
    /// Largest `|Q_1(s, a)|` over the batch: a critic starting to
    /// overestimate shows here before it does in the mean.
    pub q_max: f32,
    /// Largest soft target `y` of the batch before
    /// [`SacConfig::critic_target_bound`] clamps it, so that it shows what
    /// the bound caught.
    pub target_max: f32,
}

/// The actor: a ReLU trunk with a mean head and a log-σ head (SB3's layout:
/// `actor.latent_pi.*`, `actor.mu.*`, `actor.log_std.*`).
#[derive(Debug, Clone)]
pub(crate) struct Actor {
    pub store: ParamStore,
    trunk: Mlp,
    mu: Linear,
    log_std: Linear,
    act_dim: usize,
    log_std_min: f32,
    log_std_max: f32,
}

impl Actor {
    fn new(obs_dim: usize, act_dim: usize, cfg: &SacConfig, rng: &mut Rng) -> Self {
        let mut store = ParamStore::new();
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(&cfg.hidden);
        let trunk = Mlp::with_activations(
            &mut store,
            "actor.latent_pi",
            &sizes,
            Activation::Relu,
            Activation::Relu,
            rng,
        );
        let h = *cfg.hidden.last().unwrap_or(&obs_dim);
        let mu = Linear::new(&mut store, "actor.mu", h, act_dim, rng);
        let log_std = Linear::new(&mut store, "actor.log_std", h, act_dim, rng);
        Actor {
            store,
            trunk,
            mu,
            log_std,
            act_dim,
            log_std_min: cfg.log_std_min,
            log_std_max: cfg.log_std_max,
        }
    }

    /// Record the two heads `[μ | log σ]` (`[B, 2A]`, log σ not yet
    /// clamped) on `g`, the parameters read from `s` (the actor's store or
    /// its shadow copy, which has the same ids); the squashed sample and its
    /// log-prob are computed from them by [`squash_forward`], off the tape.
    fn heads_with(&self, s: &ParamStore, g: &mut Graph, obs: Var, frozen: bool) -> Var {
        let (mu, ls) = if frozen {
            let h = self.trunk.forward_frozen(g, s, obs);
            (
                self.mu.forward_frozen(g, s, h, Activation::Identity),
                self.log_std.forward_frozen(g, s, h, Activation::Identity),
            )
        } else {
            let h = self.trunk.forward(g, s, obs);
            (
                self.mu.forward(g, s, h, Activation::Identity),
                self.log_std.forward(g, s, h, Activation::Identity),
            )
        };
        g.concat(mu, ls)
    }

    /// `ã = tanh(μ + σ ε)` and `log π(ã)` (`[B, A]`, `[B]`) from the heads'
    /// values.
    fn squash(&self, heads: &[f32], eps: &[f32], a: &mut [f32], logp: &mut [f32]) {
        squash_forward(
            heads,
            eps,
            self.act_dim,
            self.log_std_min,
            self.log_std_max,
            a,
            logp,
        );
    }

    #[cfg(test)]
    fn trunk_infer(&self, x: &[f32], s: &mut crate::nets::InferScratch, out: &mut [f32]) {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let _ = s;
        mlp_infer(&self.trunk, &self.store, x, &mut a, &mut b, out);
    }

    /// Tape-free action for one observation (in `[−1, 1]`).
    fn act_row(&self, obs: &[f32], eps: Option<&[f32]>, scratch: &mut ActScratch, out: &mut [f32]) {
        let ActScratch { a, b, h, mu, ls } = scratch;
        h.resize(self.trunk.out_features(), 0.0);
        mlp_infer(&self.trunk, &self.store, obs, a, b, h);
        mu.resize(self.act_dim, 0.0);
        linear_row(&self.mu, &self.store, h, Activation::Identity, mu);
        match eps {
            None => {
                for (o, m) in out.iter_mut().zip(mu.iter()) {
                    *o = m.tanh();
                }
            }
            Some(eps) => {
                ls.resize(self.act_dim, 0.0);
                linear_row(&self.log_std, &self.store, h, Activation::Identity, ls);
                for k in 0..self.act_dim {
                    let l = ls[k].clamp(self.log_std_min, self.log_std_max);
                    out[k] = (mu[k] + l.exp() * eps[k]).tanh();
                }
            }
        }
    }
}

#[derive(Debug, Clone, Default)]
struct ActScratch {
    a: Vec<f32>,
    b: Vec<f32>,
    h: Vec<f32>,
    mu: Vec<f32>,
    ls: Vec<f32>,
}

/// One critic `Q(s, a)`: a ReLU MLP on `[obs | action]` (`critic.qf{i}.*`).
#[derive(Debug, Clone)]
pub(crate) struct Critic {
    pub store: ParamStore,
    net: Mlp,
}

/// Per-critic work buffers (one set per thread).
#[derive(Debug)]
struct CriticLane {
    /// Target forward and `Q(s, ã)` with the actor's action as a leaf.
    g_eval: Graph,
    /// Critic training pass.
    g_train: Graph,
    tq: Vec<f32>,
    qpi: Vec<f32>,
    d_action: Vec<f32>,
    seed: Vec<f32>,
}

impl CriticLane {
    fn new() -> Self {
        CriticLane {
            g_eval: Graph::new(Threads::Single),
            g_train: Graph::new(Threads::Single),
            tq: Vec::new(),
            qpi: Vec::new(),
            d_action: Vec::new(),
            seed: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct SacMeta {
    format: String,
    version: u32,
    config: SacConfig,
    obs_dim: usize,
    goal_dim: usize,
    action_low: Vec<f32>,
    action_high: Vec<f32>,
    env_steps: u64,
    updates: u64,
    log_alpha: f32,
    alpha_adam: ScalarAdam,
    actor_adam_steps: Vec<u64>,
    critic_adam_steps: [Vec<u64>; 2],
    rng: Rng,
    replay: Option<ReplayCursor>,
}

/// Continuous SAC (see the module docs).
#[derive(Debug)]
pub struct Sac {
    config: SacConfig,
    obs_dim: usize,
    act_dim: usize,
    goal_dim: usize,
    low: Vec<f32>,
    high: Vec<f32>,
    target_entropy: f32,
    actor: Actor,
    critics: [Critic; 2],
    targets: [Critic; 2],
    actor_opt: Adam,
    critic_opts: [Adam; 2],
    adam: AdamConfig,
    log_alpha: f32,
    alpha_opt: ScalarAdam,
    replay: ReplayBuffer,
    batch: Batch,
    eps_next: Vec<f32>,
    eps_cur: Vec<f32>,
    g_next: Graph,
    /// The actor on the two halves of the batch (rows `0..h` and `h..b`).
    g_actor: [Graph; 2],
    /// A copy of the actor's parameters that receives the second half's
    /// gradients, so both halves run their backward pass at once.
    shadow: ParamStore,
    a_pi: Vec<f32>,
    logp_pi: Vec<f32>,
    lanes: [CriticLane; 2],
    a_next: Vec<f32>,
    logp_next: Vec<f32>,
    y: Vec<f32>,
    grad_a: Vec<f32>,
    /// The seed `∂L/∂[μ | log σ]` of the actor's backward pass.
    seed_pi: Vec<f32>,
    act_scratch: ActScratch,
    act_eps: Vec<f32>,
    env_steps: u64,
    updates: u64,
    pool: Option<crate::lanes::Lanes>,
}

impl Sac {
    /// A new agent for observations of `obs_dim` floats and the box action
    /// space `action` (the policy's `tanh` output is scaled to its bounds);
    /// `goal_dim` is the width of the sub-goal stored beside each transition
    /// (0 for none). Parameters are initialised from `rng`.
    pub fn new(
        config: SacConfig,
        obs_dim: usize,
        action: &Space,
        goal_dim: usize,
        rng: &mut Rng,
    ) -> Result<Self, RlError> {
        config.validate()?;
        let (low, high) = match action.bounds() {
            Some((l, h))
                if l.iter().chain(h).all(|v| v.is_finite())
                    && l.iter().zip(h).all(|(a, b)| a < b) =>
            {
                (l.to_vec(), h.to_vec())
            }
            _ => {
                return Err(RlError::Config {
                    field: "action space",
                    value: format!("{action:?}"),
                    reason: "SAC needs a box action space with finite bounds, low < high",
                })
            }
        };
        let act_dim = low.len();
        let actor = Actor::new(obs_dim, act_dim, &config, rng);
        let shadow = actor.store.clone_values();
        let critics = [0, 1].map(|i| {
            let mut store = ParamStore::new();
            let net = relu_mlp(
                &mut store,
                &format!("critic.qf{i}"),
                obs_dim + act_dim,
                &config.hidden,
                1,
                rng,
            );
            Critic { store, net }
        });
        let targets = [0, 1].map(|i| Critic {
            store: critics[i].store.clone_values(),
            net: critics[i].net.clone(),
        });
        let adam = AdamConfig::with_lr(config.lr);
        let actor_opt = Adam::new(&actor.store, adam);
        let critic_opts = [0, 1].map(|i| Adam::new(&critics[i].store, adam));
        let log_alpha = match config.entropy_coef {
            EntropyCoef::Auto { initial } | EntropyCoef::Fixed(initial) => initial.ln(),
        };
        let target_entropy = config.target_entropy.unwrap_or(-(act_dim as f32));
        let replay = ReplayBuffer::new(config.buffer_capacity, obs_dim, act_dim, goal_dim)?;
        let b = config.batch_size;
        let batch = replay.new_batch(b);
        let pool = make_pool(config.threads)?;
        Ok(Sac {
            obs_dim,
            act_dim,
            goal_dim,
            low,
            high,
            target_entropy,
            actor,
            critics,
            targets,
            actor_opt,
            critic_opts,
            adam,
            log_alpha,
            alpha_opt: ScalarAdam::default(),
            replay,
            batch,
            eps_next: vec![0.0; b * act_dim],
            eps_cur: vec![0.0; b * act_dim],
            g_next: Graph::new(Threads::Single),
            g_actor: [Graph::new(Threads::Single), Graph::new(Threads::Single)],
            shadow,
            a_pi: vec![0.0; b * act_dim],
            logp_pi: vec![0.0; b],
            lanes: [CriticLane::new(), CriticLane::new()],
            a_next: vec![0.0; b * act_dim],
            logp_next: vec![0.0; b],
            y: vec![0.0; b],
            grad_a: vec![0.0; b * act_dim],
            seed_pi: vec![0.0; b * 2 * act_dim],
            act_scratch: ActScratch::default(),
            act_eps: vec![0.0; act_dim],
            env_steps: 0,
            updates: 0,
            pool,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SacConfig {
        &self.config
    }
    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.act_dim
    }
    crate::common::sac_accessors!(Sac);
    /// Mutable access to the replay buffer (relabelling, pre-filling). Rows
    /// pushed directly hold the action *normalised* to `[−1, 1]` (what
    /// [`Sac::store`] writes) and do not count as environment steps.
    pub fn replay_mut(&mut self) -> &mut ReplayBuffer {
        &mut self.replay
    }

    /// Mutable parameter stores in the order of [`Sac::stores`].
    pub fn stores_mut(&mut self) -> [&mut ParamStore; 5] {
        let [c0, c1] = &mut self.critics;
        let [t0, t1] = &mut self.targets;
        [
            &mut self.actor.store,
            &mut c0.store,
            &mut c1.store,
            &mut t0.store,
            &mut t1.store,
        ]
    }

    fn to_env(&self, a: &mut [f32]) {
        for k in 0..self.act_dim {
            a[k] = self.low[k] + 0.5 * (a[k] + 1.0) * (self.high[k] - self.low[k]);
        }
    }

    /// Write an action for `obs` into `action_out` (in the action space's
    /// bounds). `Explore` samples from the policy — or uniformly during the
    /// `learning_starts` warm-up —; `Deterministic` returns `tanh(μ)`.
    pub fn act(&mut self, obs: &[f32], mode: ActMode, rng: &mut Rng, action_out: &mut [f32]) {
        assert_eq!(obs.len(), self.obs_dim, "Sac::act: obs length");
        assert_eq!(action_out.len(), self.act_dim, "Sac::act: action length");
        match mode {
            ActMode::Explore if self.env_steps < self.config.learning_starts as u64 => {
                for a in action_out.iter_mut() {
                    *a = rng.random_range(-1.0f32..=1.0);
                }
            }
            ActMode::Explore => {
                fill_standard_normal(rng, &mut self.act_eps);
                self.actor
                    .act_row(obs, Some(&self.act_eps), &mut self.act_scratch, action_out);
            }
            ActMode::Deterministic => {
                self.actor
                    .act_row(obs, None, &mut self.act_scratch, action_out)
            }
        }
        self.to_env(action_out);
    }

    /// [`Sac::act`] for `n` observations at once (`obs` is `n × obs_dim`
    /// row-major, `actions_out` is `n × action_dim`).
    pub fn act_batch(
        &mut self,
        obs: &[f32],
        mode: ActMode,
        rng: &mut Rng,
        actions_out: &mut [f32],
    ) {
        let (o, a) = (self.obs_dim, self.act_dim);
        assert_eq!(
            obs.len() * a,
            actions_out.len() * o,
            "Sac::act_batch: shapes"
        );
        for (x, out) in obs.chunks_exact(o).zip(actions_out.chunks_exact_mut(a)) {
            self.act(x, mode, rng, out);
        }
    }

    /// Store a transition (its `action` in the environment's bounds, as
    /// returned by [`Sac::act`]); counts one environment step.
    pub fn store(&mut self, t: &Transition<'_>) {
        assert_eq!(t.action.len(), self.act_dim, "Sac::store: action length");
        let mut a = [0.0f32; 32];
        let mut heap;
        let norm: &mut [f32] = if self.act_dim <= 32 {
            &mut a[..self.act_dim]
        } else {
            heap = vec![0.0; self.act_dim];
            &mut heap
        };
        for k in 0..self.act_dim {
            let x = 2.0 * (t.action[k] - self.low[k]) / (self.high[k] - self.low[k]) - 1.0;
            norm[k] = x.clamp(-1.0, 1.0);
        }
        self.replay.push(&Transition { action: norm, ..*t });
        self.env_steps += 1;
    }

    /// The gradient updates due after one environment step:
    /// `updates_per_step` calls of [`Sac::update`] once warm-up is over,
    /// else none. Returns the last update's statistics.
    pub fn train_step(&mut self, rng: &mut Rng) -> Result<Option<SacStats>, RlError> {
        if !self.learning_started() {
            return Ok(None);
        }
        let mut last = None;
        for _ in 0..self.config.updates_per_step {
            last = Some(self.update(rng)?);
        }
        Ok(last)
    }

    /// One gradient update on a minibatch sampled from the replay buffer
    /// (critics, actor, α, targets). A non-finite loss or parameter stops
    /// with an error naming it and the update number; the agent must not be
    /// trained further after such an error.
    pub fn update(&mut self, rng: &mut Rng) -> Result<SacStats, RlError> {
        self.replay.sample_into(rng, &mut self.batch)?;
        fill_standard_normal(rng, &mut self.eps_next);
        fill_standard_normal(rng, &mut self.eps_cur);
        let lanes = self.pool.take();
        let r = self.update_inner(lanes.as_ref());
        self.pool = lanes;
        r
    }

    fn update_inner(&mut self, par: Option<&crate::lanes::Lanes>) -> Result<SacStats, RlError> {
        let step = self.updates + 1;
        let b = self.config.batch_size;
        let (od, ad) = (self.obs_dim, self.act_dim);
        let alpha = self.log_alpha.exp();
        let alpha_backup = if self.config.backup_entropy {
            alpha
        } else {
            0.0
        };
        let gamma = self.config.gamma;
        let Sac {
            actor,
            critics,
            targets,
            critic_opts,
            batch,
            eps_next,
            eps_cur,
            g_next,
            g_actor,
            shadow,
            a_pi,
            logp_pi,
            lanes,
            a_next,
            logp_next,
            y,
            grad_a,
            seed_pi,
            ..
        } = self;
        let actor_view = (actor.log_std_min, actor.log_std_max);

        // Phase 1: the actor on s' (frozen) and on the two halves of s
        // (recorded for backward; the second half reads the shadow copy).
        let h = b / 2;
        shadow.copy_from(&actor.store);
        let [ga0, ga1] = g_actor;
        let (a_pi0, a_pi1) = a_pi.split_at_mut(h * ad);
        let (lp_pi0, lp_pi1) = logp_pi.split_at_mut(h);
        let (_, (hd0, hd1)) = join(
            par,
            || {
                g_next.clear();
                let o = g_next.constant(&batch.next_obs, b, od);
                let heads = actor.heads_with(&actor.store, g_next, o, true);
                actor.squash(g_next.value(heads), eps_next, a_next, logp_next);
            },
            || {
                ga0.clear();
                let o = ga0.constant(&batch.obs[..h * od], h, od);
                let first = actor.heads_with(&actor.store, ga0, o, false);
                actor.squash(ga0.value(first), &eps_cur[..h * ad], a_pi0, lp_pi0);
                ga1.clear();
                let o = ga1.constant(&batch.obs[h * od..], b - h, od);
                let second = actor.heads_with(shadow, ga1, o, false);
                actor.squash(ga1.value(second), &eps_cur[h * ad..], a_pi1, lp_pi1);
                (first, second)
            },
        );

        // Phase 2: target critics on (s', ã') and critics on (s, ã).
        let a_pi_values = &*a_pi;
        let [lane0, lane1] = lanes;
        let [t0, t1] = &*targets;
        let [c0, c1] = &mut *critics;
        let eval = |lane: &mut CriticLane, target: &Critic, critic: &Critic| {
            let g = &mut lane.g_eval;
            g.clear();
            let no = g.constant(&batch.next_obs, b, od);
            let na = g.constant(a_next, b, ad);
            let x = g.concat(no, na);
            let tq = target.net.forward_frozen(g, &target.store, x);
            lane.tq.clear();
            lane.tq.extend_from_slice(g.value(tq));
            let o = g.constant(&batch.obs, b, od);
            let a = g.variable(a_pi_values, b, ad);
            let x = g.concat(o, a);
            let q = critic.net.forward_frozen(g, &critic.store, x);
            lane.qpi.clear();
            lane.qpi.extend_from_slice(g.value(q));
            (q, a)
        };
        let ((qpi0, av0), (qpi1, av1)) = join(par, || eval(lane0, t0, c0), || eval(lane1, t1, c1));

        // Targets and the actor's min-Q selection.
        sac_targets(
            &batch.rewards,
            &batch.dones,
            &lane0.tq,
            &lane1.tq,
            logp_next,
            alpha_backup,
            gamma,
            y,
        );
        let target_max = bound_targets(y, self.config.critic_target_bound);
        let mut min_q_pi_sum = 0.0f32;
        let inv = -1.0 / b as f32;
        lane0.seed.resize(b, 0.0);
        lane1.seed.resize(b, 0.0);
        for k in 0..b {
            // The gradient of min(Q1, Q2) flows into the smaller one.
            let first = lane0.qpi[k] <= lane1.qpi[k];
            lane0.seed[k] = if first { inv } else { 0.0 };
            lane1.seed[k] = if first { 0.0 } else { inv };
            min_q_pi_sum += lane0.qpi[k].min(lane1.qpi[k]);
        }
        let logp_mean = logp_pi.iter().sum::<f32>() / b as f32;
        let actor_loss = alpha * logp_mean - min_q_pi_sum / b as f32;
        guard(LEARNER, "actor loss", actor_loss, step)?;

        // Phase 3: dQ_i/dã (the input gradient only: the critic's layers are
        // frozen in that pass).
        let dq_da = |lane: &mut CriticLane, critic: &mut Critic, qpi: Var, av: Var| {
            lane.g_eval
                .backward_with_seed(qpi, &lane.seed, &mut critic.store);
            lane.d_action.clear();
            match lane.g_eval.grad(av) {
                Some(d) => lane.d_action.extend_from_slice(d),
                None => lane.d_action.resize(b * ad, 0.0),
            }
        };
        join(
            par,
            || dq_da(lane0, c0, qpi0, av0),
            || dq_da(lane1, c1, qpi1, av1),
        );
        for k in 0..b * ad {
            grad_a[k] = lane0.d_action[k] + lane1.d_action[k];
        }

        // Phase 4: the critic steps (each followed by its target's Polyak
        // update when due) and the actor's backward pass through ã and
        // log π on the two halves: four independent tasks on two threads.
        let [o0, o1] = critic_opts;
        let [t0, t1] = targets;
        let y = &*y;
        let polyak =
            (step % self.config.target_update_interval as u64 == 0).then_some(self.config.tau);
        let train =
            |lane: &mut CriticLane, critic: &mut Critic, opt: &mut Adam, target: &mut Critic| {
                let g = &mut lane.g_train;
                g.clear();
                let o = g.constant(&batch.obs, b, od);
                let a = g.constant(&batch.actions, b, ad);
                let x = g.concat(o, a);
                let q = critic.net.forward(g, &critic.store, x);
                let yt = g.constant(y, b, 1);
                let mse = g.mse_loss(q, yt);
                let loss = g.mul_scalar(mse, 0.5);
                let lv = g.scalar(loss);
                let qv = g.value(q);
                let q_mean = qv.iter().sum::<f32>() / b as f32;
                let q_max = qv.iter().fold(0.0f32, |m, q| m.max(q.abs()));
                if !lv.is_finite() {
                    return (lv, (q_mean, q_max), None);
                }
                critic.store.zero_grad();
                g.backward(loss, &mut critic.store);
                let bad = adam_step(opt, &mut critic.store);
                if let (None, Some(tau)) = (&bad, polyak) {
                    target.store.polyak_update(&critic.store, tau);
                }
                (lv, (q_mean, q_max), bad)
            };
        let (grad_a, a_pi, seed_pi) = (&*grad_a, &*a_pi, &mut *seed_pi);
        seed_pi.resize(b * 2 * ad, 0.0);
        let (seed0, seed1) = seed_pi.split_at_mut(h * 2 * ad);
        let gl = alpha / b as f32;
        let (ls_lo, ls_hi) = actor_view;
        let backward = |g: &mut Graph,
                        store: &mut ParamStore,
                        heads: Var,
                        seed: &mut [f32],
                        rows: std::ops::Range<usize>| {
            let k = rows.start * ad..rows.end * ad;
            squash_backward(
                g.value(heads),
                &eps_cur[k.clone()],
                &a_pi[k.clone()],
                &grad_a[k],
                gl,
                ad,
                ls_lo,
                ls_hi,
                seed,
            );
            store.zero_grad();
            g.backward_with_seed(heads, seed, store);
        };
        let main = &mut actor.store;
        let (((l0, (q_mean, q_max), bad0), ()), ((l1, _, bad1), ())) = join(
            par,
            || {
                join(
                    par,
                    || train(lane0, c0, o0, t0),
                    || backward(ga0, main, hd0, seed0, 0..h),
                )
            },
            || {
                join(
                    par,
                    || train(lane1, c1, o1, t1),
                    || backward(ga1, shadow, hd1, seed1, h..b),
                )
            },
        );
        guard(LEARNER, "critic loss", l0, step)?;
        guard(LEARNER, "critic loss", l1, step)?;
        guard_param(LEARNER, bad0.or(bad1), step)?;

        // The shadow's gradients are added in, then the actor steps.
        add_shadow_grads(main, shadow);
        let bad = adam_step(&mut self.actor_opt, &mut self.actor.store);
        guard_param(LEARNER, bad, step)?;

        // α.
        let mut alpha_loss = 0.0;
        if let EntropyCoef::Auto { .. } = self.config.entropy_coef {
            let gap = logp_mean + self.target_entropy;
            alpha_loss = -self.log_alpha * gap;
            guard(LEARNER, "alpha loss", alpha_loss, step)?;
            self.alpha_opt.step(&mut self.log_alpha, -gap, &self.adam);
            guard(LEARNER, "log alpha", self.log_alpha, step)?;
        }

        // (The targets were updated in phase 4.)
        self.updates = step;
        Ok(SacStats {
            critic_loss: 0.5 * (l0 + l1),
            actor_loss,
            alpha,
            alpha_loss,
            entropy: -logp_mean,
            q_mean,
            q_max,
            target_max,
        })
    }

    /// Save a checkpoint into directory `dir` (created if needed): weights,
    /// optimiser moments, α, counters, the caller's `rng` state and — with
    /// [`ReplaySave::Include`] — the replay buffer. See
    /// [`crate::checkpoint`] for the layout.
    pub fn save(
        &self,
        dir: impl AsRef<Path>,
        rng: &Rng,
        replay: ReplaySave,
    ) -> Result<(), RlError> {
        let meta = checkpoint::save_sac!(
            self,
            dir.as_ref(),
            rng,
            replay,
            SacMeta {
                format: FORMAT.into(),
                version: VERSION,
                config: self.config.clone(),
                obs_dim: self.obs_dim,
                goal_dim: self.goal_dim,
                action_low: self.low.clone(),
                action_high: self.high.clone(),
            }
        );
        checkpoint::write_json(&dir.as_ref().join("meta.json"), &meta)
    }

    /// Load a checkpoint written by [`Sac::save`]; returns the agent and the
    /// saved RNG, so that the resumed run continues exactly.
    pub fn load(dir: impl AsRef<Path>) -> Result<(Self, Rng), RlError> {
        let dir = dir.as_ref();
        let meta_path = dir.join("meta.json");
        let meta: SacMeta = checkpoint::read_json(&meta_path)?;
        if meta.format != FORMAT || meta.version != VERSION {
            return Err(RlError::ckpt(
                &meta_path,
                format!(
                    "format `{}` v{}, expected `{FORMAT}` v{VERSION}",
                    meta.format, meta.version
                ),
            ));
        }
        let space = Space::Box {
            low: meta.action_low.clone(),
            high: meta.action_high.clone(),
        };
        let mut init = eatc_core::rng_from_seed(0);
        let mut sac = Sac::new(
            meta.config.clone(),
            meta.obs_dim,
            &space,
            meta.goal_dim,
            &mut init,
        )
        .map_err(|e| RlError::ckpt(&meta_path, e.to_string()))?;
        checkpoint::restore_sac!(&mut sac, dir, &meta_path, &meta);
        Ok((sac, meta.rng))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::squashed_gaussian_log_prob;
    use crate::nets::InferScratch;

    #[test]
    fn tape_log_prob_matches_the_scalar_reference() {
        let mut rng = eatc_core::rng_from_seed(3);
        let cfg = SacConfig {
            hidden: vec![8],
            ..SacConfig::default()
        };
        let actor = Actor::new(4, 3, &cfg, &mut rng);
        let rows = 5;
        let mut obs = vec![0.0f32; rows * 4];
        let mut eps = vec![0.0f32; rows * 3];
        fill_standard_normal(&mut rng, &mut obs);
        fill_standard_normal(&mut rng, &mut eps);
        let mut g = Graph::new(Threads::Single);
        let o = g.constant(&obs, rows, 4);
        let heads = actor.heads_with(&actor.store, &mut g, o, false);
        let (mut a, mut lp) = (vec![0.0; rows * 3], vec![0.0; rows]);
        actor.squash(g.value(heads), &eps, &mut a, &mut lp);
        let mut s = InferScratch::default();
        for r in 0..rows {
            let x = &obs[r * 4..(r + 1) * 4];
            let mut h = vec![0.0; 8];
            actor.trunk_infer(x, &mut s, &mut h);
            let (mut mu, mut ls) = (vec![0.0; 3], vec![0.0; 3]);
            linear_row(&actor.mu, &actor.store, &h, Activation::Identity, &mut mu);
            linear_row(
                &actor.log_std,
                &actor.store,
                &h,
                Activation::Identity,
                &mut ls,
            );
            let e = &eps[r * 3..(r + 1) * 3];
            let want = squashed_gaussian_log_prob(&mu, &ls, e);
            assert!((lp[r] - want).abs() < 1e-4, "row {r}: {} vs {want}", lp[r]);
            for k in 0..3 {
                let ak = (mu[k] + ls[k].exp() * e[k]).tanh();
                assert!((a[r * 3 + k] - ak).abs() < 1e-5);
            }
        }
    }

    /// Mean Q (and the largest target) after `updates` on a state that loops
    /// onto itself with reward 1 (its true value 1 / (1 − γ) = 100), with
    /// target bound `bound`.
    fn q_on_a_self_loop(bound: Option<f32>, updates: usize) -> (f32, f32) {
        let cfg = SacConfig {
            hidden: vec![16],
            batch_size: 8,
            buffer_capacity: 64,
            learning_starts: 0,
            lr: 1e-2,
            backup_entropy: false,
            critic_target_bound: bound,
            ..SacConfig::default()
        };
        let mut rng = eatc_core::rng_from_seed(3);
        let mut sac = Sac::new(cfg, 2, &Space::uniform_box(1, -1.0, 1.0), 0, &mut rng).unwrap();
        let obs = [1.0f32, 0.5];
        for k in 0..16 {
            sac.store(&Transition {
                obs: &obs,
                action: &[k as f32 / 8.0 - 1.0],
                reward: 1.0,
                next_obs: &obs,
                terminated: false,
                truncated: false,
                goal: &[],
            });
        }
        let mut last = (0.0, 0.0);
        for _ in 0..updates {
            let s = sac.update(&mut rng).unwrap();
            last = (s.q_mean, s.target_max);
        }
        last
    }

    /// The target bound caps what the critics learn and the statistic shows
    /// the target before the clamp; a bound no target reaches changes
    /// nothing.
    #[test]
    fn the_target_bound_caps_the_critics() {
        let (free, _) = q_on_a_self_loop(None, 1500);
        let (bounded, target_max) = q_on_a_self_loop(Some(2.0), 1500);
        assert!(free > 6.0, "unbounded critic at {free}");
        assert!(bounded <= 2.5, "bounded critic at {bounded}");
        assert!(target_max > 2.0, "the clamped target was {target_max}");
        assert_eq!(
            q_on_a_self_loop(Some(1e6), 200),
            q_on_a_self_loop(None, 200)
        );
    }
}
