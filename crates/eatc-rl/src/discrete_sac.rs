//! Soft Actor-Critic for discrete actions (Christodoulou 2019).
//!
//! A categorical policy `π(·|s) = softmax(logits)`, twin critics that output
//! `Q(s, ·)` for all actions, and the expectations over actions in every
//! loss (no sampling, no reparameterisation):
//!
//! - `V(s') = Σ_a π(a|s') (min_i Q̄_i(s', a) − α log π(a|s'))`,
//!   `y = r + γ (1 − done) V(s')`, where the `α log π` term is kept only
//!   with [`DiscreteSacConfig::backup_entropy`] (off by default: with it,
//!   α runs away on terminal goal rewards);
//! - critic `i`: the Huber loss of `Q_i(s, a_t) − y` with threshold
//!   [`DiscreteSacConfig::critic_huber_delta`] (1 by default; `inf` gives
//!   Christodoulou's `½ mean (Q_i(s, a_t) − y)²`);
//! - actor: `mean_s Σ_a π(a|s) (α log π(a|s) − min_i Q_i(s, a))` with the
//!   Q-values detached;
//! - `log α`: `log α · (H(π) − H̄)`, `H̄ = target_entropy_scale · ln |A|`
//!   by default (see [`DiscreteSacConfig::target_entropy`]).
//!
//! As for [`Sac`](crate::Sac), all losses use the pre-update parameters, the
//! two critics run on two threads when `threads > 1`, and results do not
//! depend on the thread count.

use crate::checkpoint::{self, ReplayCursor, ReplaySave};
use crate::common::{guard, guard_param, join, make_pool, ActMode};
use crate::config::{DiscreteSacConfig, EntropyCoef};
use crate::math::{bound_targets, discrete_sac_targets};
use crate::nets::{InferScratch, Net};
use crate::optim::{adam_step, ScalarAdam};
use crate::replay::{Batch, ReplayBuffer, Transition};
use crate::RlError;
use eatc_core::Rng;
use eatc_tensor::{Adam, AdamConfig, Graph, ParamStore, Threads};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::path::Path;

const LEARNER: &str = "discrete-sac";
const FORMAT: &str = "eatc-rl-discrete-sac";
const VERSION: u32 = 1;

/// Statistics of one discrete SAC update.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DiscreteSacStats {
    /// Mean of the two critics' losses.
    pub critic_loss: f32,
    /// Actor loss.
    pub actor_loss: f32,
    /// α used in this update.
    pub alpha: f32,
    /// Entropy-coefficient loss (0 with a fixed α).
    pub alpha_loss: f32,
    /// Mean policy entropy over the batch.
    pub entropy: f32,
    /// Mean `Q_1(s, a_t)`.
    pub q_mean: f32,
    /// Largest `|Q_1(s, a)|` over the batch and every action: a critic
    /// starting to diverge shows here long before in the mean.
    pub q_max: f32,
    /// Largest soft target `y` of the batch.
    pub target_max: f32,
}

#[derive(Debug, Clone)]
struct Model {
    store: ParamStore,
    net: Net,
}

#[derive(Debug)]
struct Lane {
    g_eval: Graph,
    g_train: Graph,
    tq: Vec<f32>,
    q: Vec<f32>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Meta {
    format: String,
    version: u32,
    config: DiscreteSacConfig,
    obs_dim: usize,
    goal_dim: usize,
    n_actions: usize,
    env_steps: u64,
    updates: u64,
    log_alpha: f32,
    alpha_adam: ScalarAdam,
    actor_adam_steps: Vec<u64>,
    critic_adam_steps: [Vec<u64>; 2],
    rng: Rng,
    replay: Option<ReplayCursor>,
}

/// Discrete SAC (see the module docs).
#[derive(Debug)]
pub struct DiscreteSac {
    config: DiscreteSacConfig,
    obs_dim: usize,
    n: usize,
    goal_dim: usize,
    target_entropy: f32,
    actor: Model,
    critics: [Model; 2],
    targets: [Model; 2],
    actor_opt: Adam,
    critic_opts: [Adam; 2],
    adam: AdamConfig,
    log_alpha: f32,
    alpha_opt: ScalarAdam,
    replay: ReplayBuffer,
    batch: Batch,
    idx: Vec<usize>,
    g_next: Graph,
    g_actor: Graph,
    lanes: [Lane; 2],
    p_next: Vec<f32>,
    lp_next: Vec<f32>,
    y: Vec<f32>,
    min_q: Vec<f32>,
    scratch: InferScratch,
    logits: Vec<f32>,
    env_steps: u64,
    updates: u64,
    pool: Option<crate::lanes::Lanes>,
}

impl DiscreteSac {
    /// A new agent for `obs_dim` observation features and `n_actions`
    /// actions (an action is one `f32` holding the index, as
    /// [`eatc_core::Space::Discrete`]); `goal_dim` is the width of the
    /// sub-goal stored beside each transition.
    pub fn new(
        config: DiscreteSacConfig,
        obs_dim: usize,
        n_actions: usize,
        goal_dim: usize,
        rng: &mut Rng,
    ) -> Result<Self, RlError> {
        config.validate()?;
        if n_actions < 2 {
            return Err(RlError::Config {
                field: "n_actions",
                value: n_actions.to_string(),
                reason: "discrete SAC needs at least 2 actions",
            });
        }
        if let Some(g) = &config.grid_net {
            if obs_dim <= g.view_dim {
                return Err(RlError::Config {
                    field: "grid_net.view_dim",
                    value: g.view_dim.to_string(),
                    reason: "must be smaller than the observation width",
                });
            }
        }
        let build = |prefix: &str, rng: &mut Rng| {
            let mut store = ParamStore::new();
            let net = Net::build(
                &mut store,
                prefix,
                obs_dim,
                &config.hidden,
                config.grid_net.as_ref(),
                n_actions,
                rng,
            );
            Model { store, net }
        };
        let actor = build("actor", rng);
        let critics = [build("critic.qf0", rng), build("critic.qf1", rng)];
        let targets = [0, 1].map(|i| Model {
            store: critics[i].store.clone_values(),
            net: critics[i].net.clone(),
        });
        let adam = AdamConfig::with_lr(config.lr);
        let target_entropy = config
            .target_entropy
            .unwrap_or(config.target_entropy_scale * (n_actions as f32).ln());
        let log_alpha = match config.entropy_coef {
            EntropyCoef::Auto { initial } | EntropyCoef::Fixed(initial) => initial.ln(),
        };
        let replay = ReplayBuffer::new(config.buffer_capacity, obs_dim, 1, goal_dim)?;
        let b = config.batch_size;
        Ok(DiscreteSac {
            obs_dim,
            n: n_actions,
            goal_dim,
            target_entropy,
            actor_opt: Adam::new(&actor.store, adam),
            critic_opts: [0, 1].map(|i| Adam::new(&critics[i].store, adam)),
            actor,
            critics,
            targets,
            adam,
            log_alpha,
            alpha_opt: ScalarAdam::default(),
            batch: replay.new_batch(b),
            replay,
            idx: vec![0; b],
            g_next: Graph::new(Threads::Single),
            g_actor: Graph::new(Threads::Single),
            lanes: [0, 1].map(|_| Lane {
                g_eval: Graph::new(Threads::Single),
                g_train: Graph::new(Threads::Single),
                tq: Vec::new(),
                q: Vec::new(),
            }),
            p_next: vec![0.0; b * n_actions],
            lp_next: vec![0.0; b * n_actions],
            y: vec![0.0; b],
            min_q: vec![0.0; b * n_actions],
            scratch: InferScratch::default(),
            logits: vec![0.0; n_actions],
            env_steps: 0,
            updates: 0,
            pool: make_pool(config.threads)?,
            config,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DiscreteSacConfig {
        &self.config
    }
    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.n
    }
    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    crate::common::sac_accessors!(DiscreteSac);
    /// Mutable replay buffer.
    pub fn replay_mut(&mut self) -> &mut ReplayBuffer {
        &mut self.replay
    }
    /// The policy's probabilities for one observation.
    pub fn probs(&mut self, obs: &[f32], out: &mut [f32]) {
        assert_eq!(out.len(), self.n, "DiscreteSac::probs: out length");
        self.actor
            .net
            .infer(&self.actor.store, obs, &mut self.scratch, out);
        let m = out.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut s = 0.0;
        for o in out.iter_mut() {
            *o = (*o - m).exp();
            s += *o;
        }
        for o in out.iter_mut() {
            *o /= s;
        }
    }

    /// Write an action index (as one `f32`) for `obs` into `action_out[0]`:
    /// a sample of `π(·|s)` (uniform during warm-up) or the arg-max.
    pub fn act(&mut self, obs: &[f32], mode: ActMode, rng: &mut Rng, action_out: &mut [f32]) {
        assert_eq!(obs.len(), self.obs_dim, "DiscreteSac::act: obs length");
        assert_eq!(action_out.len(), 1, "DiscreteSac::act: action length");
        let a = match mode {
            ActMode::Explore if self.env_steps < self.config.learning_starts as u64 => {
                rng.random_range(0..self.n)
            }
            ActMode::Explore => {
                let mut p = std::mem::take(&mut self.logits);
                self.probs(obs, &mut p);
                let u: f32 = rng.random();
                let mut acc = 0.0;
                let mut pick = self.n - 1;
                for (k, &pk) in p.iter().enumerate() {
                    acc += pk;
                    if u < acc {
                        pick = k;
                        break;
                    }
                }
                self.logits = p;
                pick
            }
            ActMode::Deterministic => {
                let mut p = std::mem::take(&mut self.logits);
                self.actor
                    .net
                    .infer(&self.actor.store, obs, &mut self.scratch, &mut p);
                let mut best = 0;
                for k in 1..self.n {
                    if p[k] > p[best] {
                        best = k;
                    }
                }
                self.logits = p;
                best
            }
        };
        action_out[0] = a as f32;
    }

    /// Store a transition (`action` = one `f32` index); counts one env step.
    pub fn store(&mut self, t: &Transition<'_>) {
        assert_eq!(t.action.len(), 1, "DiscreteSac::store: action length");
        let a = t.action[0];
        assert!(
            a >= 0.0 && (a as usize) < self.n && a.fract() == 0.0,
            "DiscreteSac::store: action {a} is not an index below {}",
            self.n
        );
        self.replay.push(t);
        self.env_steps += 1;
    }

    /// `updates_per_step` updates once warm-up is over; the last stats.
    pub fn train_step(&mut self, rng: &mut Rng) -> Result<Option<DiscreteSacStats>, RlError> {
        if !self.learning_started() {
            return Ok(None);
        }
        let mut last = None;
        for _ in 0..self.config.updates_per_step {
            last = Some(self.update(rng)?);
        }
        Ok(last)
    }

    /// One gradient update (critics, actor, α, targets) on a sampled batch.
    pub fn update(&mut self, rng: &mut Rng) -> Result<DiscreteSacStats, RlError> {
        self.replay.sample_into(rng, &mut self.batch)?;
        let lanes = self.pool.take();
        let r = self.update_inner(lanes.as_ref());
        self.pool = lanes;
        r
    }

    fn update_inner(
        &mut self,
        par: Option<&crate::lanes::Lanes>,
    ) -> Result<DiscreteSacStats, RlError> {
        let step = self.updates + 1;
        let b = self.config.batch_size;
        let (od, n) = (self.obs_dim, self.n);
        let alpha = self.log_alpha.exp();
        let alpha_backup = if self.config.backup_entropy {
            alpha
        } else {
            0.0
        };
        let gamma = self.config.gamma;
        for k in 0..b {
            self.idx[k] = self.batch.actions[k] as usize;
        }
        let DiscreteSac {
            actor,
            critics,
            targets,
            actor_opt,
            critic_opts,
            batch,
            idx,
            g_next,
            g_actor,
            lanes,
            p_next,
            lp_next,
            y,
            min_q,
            ..
        } = self;

        // Phase 1: π(·|s') (frozen) and π(·|s) (recorded).
        let (_, (logp, probs)) = join(
            par,
            || {
                g_next.clear();
                let o = g_next.constant(&batch.next_obs, b, od);
                let logits = actor.net.forward_frozen(g_next, &actor.store, o);
                let lp = g_next.log_softmax(logits);
                lp_next.copy_from_slice(g_next.value(lp));
                for (p, l) in p_next.iter_mut().zip(lp_next.iter()) {
                    *p = l.exp();
                }
            },
            || {
                g_actor.clear();
                let o = g_actor.constant(&batch.obs, b, od);
                let logits = actor.net.forward(g_actor, &actor.store, o);
                let lp = g_actor.log_softmax(logits);
                let p = g_actor.exp(lp);
                (lp, p)
            },
        );

        // Phase 2: target Q(s', ·) and the recorded Q(s, ·).
        let [lane0, lane1] = lanes;
        let [t0, t1] = &*targets;
        let [c0, c1] = &mut *critics;
        let eval = |lane: &mut Lane, target: &Model, critic: &Model| {
            let g = &mut lane.g_eval;
            g.clear();
            let no = g.constant(&batch.next_obs, b, od);
            let tq = target.net.forward_frozen(g, &target.store, no);
            lane.tq.clear();
            lane.tq.extend_from_slice(g.value(tq));
            let g = &mut lane.g_train;
            g.clear();
            let o = g.constant(&batch.obs, b, od);
            let q = critic.net.forward(g, &critic.store, o);
            lane.q.clear();
            lane.q.extend_from_slice(g.value(q));
            q
        };
        let (q0, q1) = join(par, || eval(lane0, t0, c0), || eval(lane1, t1, c1));

        // Soft targets and the detached min-Q of the actor loss.
        discrete_sac_targets(
            &batch.rewards,
            &batch.dones,
            &lane0.tq,
            &lane1.tq,
            p_next,
            lp_next,
            n,
            alpha_backup,
            gamma,
            y,
        );
        let target_max = bound_targets(y, self.config.critic_target_bound);
        for j in 0..b * n {
            min_q[j] = lane0.q[j].min(lane1.q[j]);
        }
        let q_max = lane0.q.iter().fold(0.0f32, |m, q| m.max(q.abs()));
        let (lpv, pv) = (g_actor.value(logp), g_actor.value(probs));
        let mut entropy = 0.0;
        let mut actor_loss = 0.0;
        for j in 0..b * n {
            entropy -= pv[j] * lpv[j];
            actor_loss += pv[j] * (alpha * lpv[j] - min_q[j]);
        }
        entropy /= b as f32;
        actor_loss /= b as f32;
        guard(LEARNER, "actor loss", actor_loss, step)?;

        // Phase 3: the critic steps and the actor step, side by side.
        let [o0, o1] = critic_opts;
        let (y, idx, min_q) = (&*y, &*idx, &*min_q);
        let polyak =
            (step % self.config.target_update_interval as u64 == 0).then_some(self.config.tau);
        let [t0, t1] = targets;
        let huber = self.config.critic_huber_delta;
        let train = |lane: &mut Lane, critic: &mut Model, opt: &mut Adam, target: &mut Model, q| {
            let g = &mut lane.g_train;
            let qa = g.gather(q, idx);
            let yt = g.constant(y, b, 1);
            let loss = if huber.is_finite() {
                g.huber_loss(qa, yt, huber)
            } else {
                let mse = g.mse_loss(qa, yt);
                g.mul_scalar(mse, 0.5)
            };
            let lv = g.scalar(loss);
            let q_mean = g.value(qa).iter().sum::<f32>() / b as f32;
            if !lv.is_finite() {
                return (lv, q_mean, None);
            }
            critic.store.zero_grad();
            g.backward(loss, &mut critic.store);
            let bad = adam_step(opt, &mut critic.store);
            // The target's Polyak update right after its critic's step.
            if let (None, Some(tau)) = (&bad, polyak) {
                target.store.polyak_update(&critic.store, tau);
            }
            (lv, q_mean, bad)
        };
        let actor_step = || {
            let mq = g_actor.constant(min_q, b, n);
            let al = g_actor.mul_scalar(logp, alpha);
            let d = g_actor.sub(al, mq);
            let e = g_actor.mul(probs, d);
            let s = g_actor.sum_all(e);
            let loss = g_actor.mul_scalar(s, 1.0 / b as f32);
            actor.store.zero_grad();
            g_actor.backward(loss, &mut actor.store);
            adam_step(actor_opt, &mut actor.store)
        };
        let (((l0, qm0, bad0), bad_a), (l1, _, bad1)) = join(
            par,
            || join(par, || train(lane0, c0, o0, t0, q0), actor_step),
            || train(lane1, c1, o1, t1, q1),
        );
        guard(LEARNER, "critic loss", l0, step)?;
        guard(LEARNER, "critic loss", l1, step)?;
        guard_param(LEARNER, bad0.or(bad1).or(bad_a), step)?;

        let mut alpha_loss = 0.0;
        if let EntropyCoef::Auto { .. } = self.config.entropy_coef {
            let grad = entropy - self.target_entropy;
            alpha_loss = self.log_alpha * grad;
            guard(LEARNER, "alpha loss", alpha_loss, step)?;
            self.alpha_opt.step(&mut self.log_alpha, grad, &self.adam);
            guard(LEARNER, "log alpha", self.log_alpha, step)?;
        }
        self.updates = step;
        Ok(DiscreteSacStats {
            critic_loss: 0.5 * (l0 + l1),
            actor_loss,
            alpha,
            alpha_loss,
            entropy,
            q_mean: qm0,
            q_max,
            target_max,
        })
    }

    /// Save a checkpoint (layout in [`crate::checkpoint`]).
    pub fn save(
        &self,
        dir: impl AsRef<Path>,
        rng: &Rng,
        replay: ReplaySave,
    ) -> Result<(), RlError> {
        let dir = dir.as_ref();
        let meta = checkpoint::save_sac!(
            self,
            dir,
            rng,
            replay,
            Meta {
                format: FORMAT.into(),
                version: VERSION,
                config: self.config.clone(),
                obs_dim: self.obs_dim,
                goal_dim: self.goal_dim,
                n_actions: self.n,
            }
        );
        checkpoint::write_json(&dir.join("meta.json"), &meta)
    }

    /// Load a checkpoint written by [`DiscreteSac::save`]; returns the agent
    /// and the saved RNG.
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
        let mut sac = DiscreteSac::new(
            meta.config.clone(),
            meta.obs_dim,
            meta.n_actions,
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
    use crate::GridNetConfig;

    #[test]
    fn grid_network_agent_updates_on_gridworld_sized_inputs() {
        // 5·5·12 one-hot view + 16 inventory features, 7 actions (paper App. B).
        let cfg = DiscreteSacConfig {
            grid_net: Some(GridNetConfig::default()),
            batch_size: 8,
            buffer_capacity: 64,
            learning_starts: 0,
            ..DiscreteSacConfig::default()
        };
        let mut rng = eatc_core::rng_from_seed(0);
        let mut sac = DiscreteSac::new(cfg, 316, 7, 2, &mut rng).unwrap();
        let names: Vec<String> = {
            let s = sac.stores()[0];
            s.ids().map(|id| s.name(id).to_string()).collect()
        };
        // view (64, 64, 32), inventory (16, 16, 16), head (16, 7).
        assert!(
            names.contains(&"actor.view.4.weight".to_string()),
            "{names:?}"
        );
        assert!(names.contains(&"actor.inventory.4.bias".to_string()));
        assert!(names.contains(&"actor.head.2.weight".to_string()));
        assert_eq!(
            sac.stores()[0].shape(sac.stores()[0].id("actor.head.0.weight").unwrap()),
            (48, 16)
        );
        let mut obs = vec![0.0f32; 316];
        let mut a = [0.0f32];
        for k in 0..16 {
            obs.fill(0.0);
            obs[k * 7 % 300] = 1.0;
            obs[300 + k % 16] = 1.0;
            sac.act(&obs, ActMode::Explore, &mut rng, &mut a);
            sac.store(&Transition {
                obs: &obs,
                action: &a,
                reward: 0.0,
                next_obs: &obs,
                terminated: false,
                truncated: true,
                goal: &[1.0, 2.0],
            });
        }
        let s = sac.update(&mut rng).unwrap();
        assert!(s.critic_loss.is_finite() && s.entropy > 1.5);
        // Invalid: the view would swallow the whole input.
        let bad = DiscreteSacConfig {
            grid_net: Some(GridNetConfig {
                view_dim: 316,
                ..GridNetConfig::default()
            }),
            ..DiscreteSacConfig::default()
        };
        let e = DiscreteSac::new(bad, 316, 7, 0, &mut rng)
            .unwrap_err()
            .to_string();
        assert!(e.contains("view_dim"), "{e}");
    }

    /// Mean Q after `updates` on a state that loops onto itself with reward
    /// 1 (its true value 1 / (1 − γ) = 100), with target bound `bound`.
    fn q_on_a_self_loop(bound: Option<f32>, updates: usize) -> f32 {
        let cfg = DiscreteSacConfig {
            hidden: vec![16],
            batch_size: 8,
            buffer_capacity: 64,
            learning_starts: 0,
            lr: 1e-2,
            critic_huber_delta: f32::INFINITY,
            critic_target_bound: bound,
            ..DiscreteSacConfig::default()
        };
        let mut rng = eatc_core::rng_from_seed(3);
        let mut sac = DiscreteSac::new(cfg, 2, 2, 0, &mut rng).unwrap();
        let obs = [1.0f32, 0.5];
        for k in 0..16 {
            sac.store(&Transition {
                obs: &obs,
                action: &[(k % 2) as f32],
                reward: 1.0,
                next_obs: &obs,
                terminated: false,
                truncated: false,
                goal: &[],
            });
        }
        let mut q = 0.0;
        for _ in 0..updates {
            q = sac.update(&mut rng).unwrap().q_mean;
        }
        q
    }

    /// The target bound caps what the critics learn; within it nothing
    /// changes (the unbounded critic climbs toward the loop's value 100).
    #[test]
    fn the_target_bound_caps_the_critics() {
        let free = q_on_a_self_loop(None, 1500);
        let bounded = q_on_a_self_loop(Some(2.0), 1500);
        assert!(free > 6.0, "unbounded critic at {free}");
        assert!(bounded <= 2.5, "bounded critic at {bounded}");
        assert_eq!(
            q_on_a_self_loop(Some(1e6), 200),
            q_on_a_self_loop(None, 200)
        );
    }
}
