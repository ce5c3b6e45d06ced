//! [`PathPlanner`]: π_p and c_φ on eatc-tensor.

use crate::error::PlannerError;
use crate::{PlannerBaseline, PlannerCharge, PlannerConfig};
use eatc_core::{
    ActMode, MidpointSample, Persist, PersistError, Planner, Rng, SegmentRecord, Space, Stats,
    TrainError,
};
use eatc_tensor::{
    Activation, Adam, AdamConfig, Graph, Mlp, ParamId, ParamStore, SaveLayout, Threads,
};
use rand::Rng as _;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::path::Path;

/// Counters and baselines saved with the weights.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Bookkeeping {
    /// Running-mean cost baseline per layer (index = layer).
    baselines: Vec<Option<f32>>,
    /// Cost-model gradient steps taken.
    cost_updates: u64,
    /// Policy gradient steps taken.
    policy_updates: u64,
}

/// The path planner: a Gaussian sub-goal policy and a learned cost model.
pub struct PathPlanner {
    cfg: PlannerConfig,
    low: Vec<f32>,
    high: Vec<f32>,
    ctx_dim: usize,
    steps_per_unit: f32,
    pi: ParamStore,
    pi_net: Mlp,
    log_std: ParamId,
    pi_opt: Adam,
    cost: ParamStore,
    cost_net: Mlp,
    cost_opt: Adam,
    book: Bookkeeping,
    graph: Graph,
    query: RefCell<Graph>,
    feats: Vec<f32>,
    /// Proposals since the last `train` call, and how many of them the
    /// guard ([`PlannerConfig::guard`]) moved to the midpoint.
    proposed: u64,
    guarded: u64,
}

impl std::fmt::Debug for PathPlanner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PathPlanner")
            .field("cfg", &self.cfg)
            .field("book", &self.book)
            .finish_non_exhaustive()
    }
}

impl PathPlanner {
    /// A planner for goals in `goal_space` (a finite box), environment
    /// contexts of `ctx_dim` values and goal tolerance `eps` (for the
    /// Euclidean prior).
    pub fn new(
        cfg: PlannerConfig,
        goal_space: &Space,
        ctx_dim: usize,
        eps: f32,
        rng: &mut Rng,
    ) -> Result<Self, PlannerError> {
        cfg.validate()?;
        let Some((low, high)) = goal_space.bounds() else {
            return Err(PlannerError::GoalSpace(format!("{goal_space:?}")));
        };
        if low.iter().chain(high).any(|v| !v.is_finite())
            || low.iter().zip(high).any(|(l, h)| h <= l)
        {
            return Err(PlannerError::GoalSpace(format!("{goal_space:?}")));
        }
        if cfg.hidden.is_empty() || cfg.hidden.contains(&0) {
            return Err(PlannerError::Config(format!(
                "planner.hidden = {:?} (non-empty, no zero)",
                cfg.hidden
            )));
        }
        if cfg.min_log_std > cfg.max_log_std {
            return Err(PlannerError::Config(format!(
                "planner.min_log_std = {} > planner.max_log_std = {}",
                cfg.min_log_std, cfg.max_log_std
            )));
        }
        let gd = low.len();
        let input = 2 * gd + ctx_dim;
        let sizes = |out: usize| {
            let mut s = vec![input];
            s.extend(&cfg.hidden);
            s.push(out);
            s
        };
        let mut pi = ParamStore::new();
        let pi_net = Mlp::with_activations(
            &mut pi,
            "planner.policy",
            &sizes(gd),
            Activation::Relu,
            Activation::Identity,
            rng,
        );
        // start close to the geometric midpoint: shrink the last layer
        let last = pi_net.layers()[pi_net.layers().len() - 1];
        pi.value_mut(last.weight)
            .iter_mut()
            .for_each(|w| *w *= 0.01);
        pi.value_mut(last.bias).fill(0.0);
        let log_std = pi.add(
            "planner.log_std",
            1,
            gd,
            SaveLayout::Vector,
            &vec![cfg.init_log_std; gd],
        );
        let pi_opt = Adam::new(&pi, AdamConfig::with_lr(cfg.lr));
        let mut cost = ParamStore::new();
        let cost_net = Mlp::with_activations(
            &mut cost,
            "planner.cost",
            &sizes(1),
            Activation::Relu,
            Activation::Identity,
            rng,
        );
        let cost_opt = Adam::new(&cost, AdamConfig::with_lr(cfg.cost_lr));
        let steps_per_unit = if cfg.prior_steps_per_unit > 0.0 {
            cfg.prior_steps_per_unit
        } else {
            1.0 / eps.max(1e-6)
        };
        Ok(PathPlanner {
            low: low.to_vec(),
            high: high.to_vec(),
            ctx_dim,
            steps_per_unit,
            pi,
            pi_net,
            log_std,
            pi_opt,
            cost,
            cost_net,
            cost_opt,
            book: Bookkeeping::default(),
            graph: Graph::new(Threads::Single),
            query: RefCell::new(Graph::new(Threads::Single)),
            feats: Vec::new(),
            proposed: 0,
            guarded: 0,
            cfg,
        })
    }

    fn gd(&self) -> usize {
        self.low.len()
    }

    fn norm(&self, i: usize, x: f32) -> f32 {
        2.0 * (x - self.low[i]) / (self.high[i] - self.low[i]) - 1.0
    }

    fn denorm(&self, i: usize, x: f32) -> f32 {
        self.low[i] + 0.5 * (x + 1.0) * (self.high[i] - self.low[i])
    }

    /// Append the normalised features (â, b̂, ctx) of one row to `out`.
    fn features(&self, a: &[f32], b: &[f32], ctx: &[f32], out: &mut Vec<f32>) {
        assert_eq!(ctx.len(), self.ctx_dim, "planner: context length");
        out.extend(a.iter().enumerate().map(|(i, v)| self.norm(i, *v)));
        out.extend(b.iter().enumerate().map(|(i, v)| self.norm(i, *v)));
        out.extend_from_slice(ctx);
    }

    fn clamped_log_std(&self) -> Vec<f32> {
        self.pi
            .value(self.log_std)
            .iter()
            .map(|v| v.clamp(self.cfg.min_log_std, self.cfg.max_log_std))
            .collect()
    }

    /// Mean log-std of the policy (for logging).
    pub fn mean_log_std(&self) -> f32 {
        let v = self.clamped_log_std();
        v.iter().sum::<f32>() / v.len() as f32
    }

    /// The length of segment (a, b) in the normalised goal box when the std
    /// is relative to it ([`crate::PlannerConfig::relative_std`]), else 1;
    /// at least 1e-3 so that a degenerate segment keeps a finite density.
    fn std_scale(&self, a: &[f32], b: &[f32]) -> f32 {
        if !self.cfg.relative_std {
            return 1.0;
        }
        let sq: f32 = (0..self.gd())
            .map(|i| {
                let d = self.norm(i, b[i]) - self.norm(i, a[i]);
                d * d
            })
            .sum();
        sq.sqrt().max(1e-3)
    }

    /// Whether the learned cost model is in use (enough data seen).
    pub fn cost_model_active(&self) -> bool {
        self.book.cost_updates >= self.cfg.cost_warmup_steps.max(1) as u64
    }

    /// The policy's mean for segment (a, b) in the normalised goal box.
    fn normalised_mean(&mut self, a: &[f32], b: &[f32], ctx: &[f32]) -> Vec<f32> {
        let mut x = std::mem::take(&mut self.feats);
        x.clear();
        self.features(a, b, ctx, &mut x);
        let g = &mut self.graph;
        g.clear();
        let xin = g.constant(&x, 1, x.len());
        let off = self.pi_net.forward(g, &self.pi, xin);
        let off = g.value(off).to_vec();
        self.feats = x;
        (0..self.gd())
            .map(|i| (self.pre_midpoint(i, a, b) + off[i]).tanh())
            .collect()
    }

    /// Coordinate `i` of the midpoint of (a, b) in the normalised goal box,
    /// before the squashing ([`pre_squash`]): the policy's mean is
    /// `tanh(pre_midpoint + offset)`.
    fn pre_midpoint(&self, i: usize, a: &[f32], b: &[f32]) -> f32 {
        pre_squash(0.5 * (self.norm(i, a[i]) + self.norm(i, b[i])))
    }

    /// The policy's mean at zero offset, the midpoint of (a, b), in the
    /// normalised goal box.
    fn normalised_midpoint(&self, a: &[f32], b: &[f32]) -> Vec<f32> {
        (0..self.gd())
            .map(|i| self.pre_midpoint(i, a, b).tanh())
            .collect()
    }

    /// Whether the cost model prices the split of segment (a, b) at `mean`
    /// below the split at `mid` (both normalised) by the guard's margin
    /// ([`PlannerConfig::guard`]). Before the cost model is in use its
    /// Euclidean prior decides, under which no split beats the midpoint.
    fn guard_passes(&self, a: &[f32], b: &[f32], ctx: &[f32], mean: &[f32], mid: &[f32]) -> bool {
        let via = |g: &[f32]| {
            let g: Vec<f32> = (0..self.gd()).map(|i| self.denorm(i, g[i])).collect();
            self.charge(self.segment_cost(a, &g, ctx), self.segment_cost(&g, b, ctx))
        };
        via(mean) < (1.0 - self.cfg.guard_margin) * via(mid)
    }

    fn train_policy(
        &mut self,
        mids: &[MidpointSample],
        stats: &mut Stats,
    ) -> Result<(), TrainError> {
        let gd = self.gd();
        let n = mids.len();
        let depth = mids.iter().map(|m| m.layer).max().unwrap_or(0);
        if self.book.baselines.len() <= depth {
            self.book.baselines.resize(depth + 1, None);
        }
        // advantages against the baseline: the cost model's price of the
        // current mean for the same segment, or the per-layer running mean
        // (before updating it)
        let by_model = self.cfg.baseline == PlannerBaseline::CostModel && self.cost_model_active();
        let mut adv: Vec<f32> = if by_model {
            let mut sum = 0.0;
            let adv = mids
                .iter()
                .map(|m| {
                    let mu: Vec<f32> = (self.normalised_mean(&m.a, &m.b, &m.ctx).into_iter())
                        .enumerate()
                        .map(|(i, v)| self.denorm(i, v))
                        .collect();
                    let base = self.charge(
                        self.segment_cost(&m.a, &mu, &m.ctx),
                        self.segment_cost(&mu, &m.b, &m.ctx),
                    );
                    sum += base;
                    m.cost - base
                })
                .collect();
            stats.set("baseline_model", (sum / n as f32) as f64);
            adv
        } else {
            mids.iter()
                .map(|m| m.cost - self.book.baselines[m.layer].unwrap_or(m.cost))
                .collect()
        };
        let mean = adv.iter().sum::<f32>() / n as f32;
        let var = adv.iter().map(|a| (a - mean) * (a - mean)).sum::<f32>() / n as f32;
        let scale = if n > 1 && var.sqrt() > 1e-6 {
            var.sqrt()
        } else {
            mids.iter().map(|m| m.cost.abs()).fold(1.0, f32::max)
        };
        adv.iter_mut().for_each(|a| *a /= scale);
        for m in mids {
            let d = self.cfg.baseline_decay;
            let b = &mut self.book.baselines[m.layer];
            *b = Some(b.map_or(m.cost, |b| d * b + (1.0 - d) * m.cost));
        }
        let mut x = std::mem::take(&mut self.feats);
        x.clear();
        let mut mid = Vec::with_capacity(n * gd);
        let mut sample = Vec::with_capacity(n * gd);
        // per row: 1 / std_scale and its log, so that the density is that of
        // std exp(log_std) · std_scale
        let mut inv_scale = Vec::with_capacity(n * gd);
        let mut log_scale = Vec::with_capacity(n * gd);
        for m in mids {
            self.features(&m.a, &m.b, &m.ctx, &mut x);
            let s = self.std_scale(&m.a, &m.b);
            for i in 0..gd {
                mid.push(self.pre_midpoint(i, &m.a, &m.b));
                sample.push(self.norm(i, m.sample[i]));
                inv_scale.push(1.0 / s);
                log_scale.push(s.ln());
            }
        }
        let mut loss_v = 0.0;
        let mut offset_sq = f32::NAN;
        for _ in 0..self.cfg.policy_steps {
            let g = &mut self.graph;
            g.clear();
            let xin = g.constant(&x, n, x.len() / n);
            let off = self.pi_net.forward(g, &self.pi, xin);
            let midv = g.constant(&mid, n, gd);
            let pre = g.add(midv, off);
            let mean = g.tanh(pre);
            let ls = if self.cfg.learn_log_std {
                g.param(&self.pi, self.log_std)
            } else {
                g.param_frozen(&self.pi, self.log_std)
            };
            let ls = g.clamp(ls, self.cfg.min_log_std, self.cfg.max_log_std);
            // log-density with the standardised residual clipped to ±3: the
            // samples come from the policy of the previous episode, and a
            // residual far outside the current policy would otherwise dominate
            // the gradient (a trust region on the mean)
            let s = g.constant(&sample, n, gd);
            let d = g.sub(s, mean);
            let nls = g.neg(ls);
            let inv = g.exp(nls);
            let z = g.mul(d, inv);
            let rel = g.constant(&inv_scale, n, gd);
            let z = g.mul(z, rel);
            let z = g.clamp(z, -3.0, 3.0);
            let z2 = g.square(z);
            let t = g.mul_scalar(z2, -0.5);
            let t = g.sub(t, ls);
            let lsc = g.constant(&log_scale, n, gd);
            let t = g.sub(t, lsc);
            let logp = g.sum_per_row(t);
            let a = g.constant(&adv, n, 1);
            let w = g.mul(a, logp);
            let pg = g.mean_all(w);
            // the pull toward the bisecting prior (PlannerConfig::prior_weight)
            let loss = if self.cfg.prior_weight > 0.0 {
                let o2 = g.square(off);
                let o2 = g.sum_per_row(o2);
                let reg = g.mean_all(o2);
                offset_sq = g.scalar(reg);
                let reg = g.mul_scalar(reg, self.cfg.prior_weight);
                g.add(pg, reg)
            } else {
                pg
            };
            loss_v = g.scalar(loss);
            check("policy loss", loss_v, self.book.policy_updates)?;
            if self.cfg.lr == 0.0 {
                // a frozen policy (`PlannerConfig::lr` = 0): its loss is still
                // reported, its weights never move
                continue;
            }
            self.pi.zero_grad();
            g.backward(loss, &mut self.pi);
            self.pi.clip_grad_norm(self.cfg.max_grad_norm);
            self.pi_opt.step(&mut self.pi);
            self.book.policy_updates += 1;
        }
        self.feats = x;
        stats.set("policy_loss", loss_v as f64);
        if offset_sq.is_finite() {
            stats.set("offset_sq", offset_sq as f64);
        }
        stats.set("log_std", self.mean_log_std() as f64);
        for (k, b) in self.book.baselines.iter().enumerate() {
            if let Some(b) = b {
                stats.set(&format!("baseline_l{k}"), *b as f64);
            }
        }
        Ok(())
    }

    fn train_cost(
        &mut self,
        segs: &[SegmentRecord],
        rng: &mut Rng,
        stats: &mut Stats,
    ) -> Result<(), TrainError> {
        let n = self.cfg.cost_batch.min(segs.len()).max(1);
        let mut loss_v = 0.0;
        for _ in 0..self.cfg.cost_steps {
            let mut x = std::mem::take(&mut self.feats);
            x.clear();
            let mut y = Vec::with_capacity(n);
            for _ in 0..n {
                let s = &segs[rng.random_range(0..segs.len())];
                self.features(&s.start, &s.end, &s.ctx, &mut x);
                y.push(s.cost.max(0.0).ln_1p());
            }
            let g = &mut self.graph;
            g.clear();
            let xin = g.constant(&x, n, x.len() / n);
            let pred = self.cost_net.forward(g, &self.cost, xin);
            let t = g.constant(&y, n, 1);
            let loss = g.mse_loss(pred, t);
            loss_v = g.scalar(loss);
            check("cost-model loss", loss_v, self.book.cost_updates)?;
            self.cost.zero_grad();
            g.backward(loss, &mut self.cost);
            self.cost.clip_grad_norm(self.cfg.max_grad_norm);
            self.cost_opt.step(&mut self.cost);
            self.book.cost_updates += 1;
            self.feats = x;
        }
        stats.set("cost_loss", loss_v as f64);
        Ok(())
    }
}

impl Planner for PathPlanner {
    fn propose(
        &mut self,
        a: &[f32],
        b: &[f32],
        ctx: &[f32],
        mode: ActMode,
        rng: &mut Rng,
        out: &mut [f32],
    ) {
        let mut mean = self.normalised_mean(a, b, ctx);
        if self.cfg.guard {
            self.proposed += 1;
            let mid = self.normalised_midpoint(a, b);
            if !self.guard_passes(a, b, ctx, &mean, &mid) {
                self.guarded += 1;
                mean = mid;
            }
        }
        let ls = self.clamped_log_std();
        let scale = self.std_scale(a, b);
        for (i, m) in mean.into_iter().enumerate() {
            let z = match mode {
                ActMode::Explore => rng.sample::<f32, _>(StandardNormal) * ls[i].exp() * scale,
                ActMode::Deterministic => 0.0,
            };
            // a sub-goal is a goal: it stays in the goal space
            out[i] = self.denorm(i, (m + z).clamp(-1.0, 1.0));
        }
    }

    fn segment_cost(&self, a: &[f32], b: &[f32], ctx: &[f32]) -> f32 {
        if !self.cost_model_active() {
            return eatc_core::euclidean(a, b) * self.steps_per_unit;
        }
        let mut x = Vec::with_capacity(2 * self.gd() + self.ctx_dim);
        self.features(a, b, ctx, &mut x);
        let mut g = self.query.borrow_mut();
        g.clear();
        let xin = g.constant(&x, 1, x.len());
        let pred = self.cost_net.forward(&mut g, &self.cost, xin);
        g.scalar(pred).clamp(0.0, 30.0).exp_m1()
    }

    fn charge(&self, left: f32, right: f32) -> f32 {
        match self.cfg.charge {
            PlannerCharge::Sum => left + right,
            PlannerCharge::Balanced => 2.0 * left.max(right),
        }
    }

    fn train(
        &mut self,
        midpoints: &[MidpointSample],
        segments: &[SegmentRecord],
        rng: &mut Rng,
    ) -> Result<Stats, TrainError> {
        let mut stats = Stats::default();
        if self.proposed > 0 {
            stats.set("guarded_rate", self.guarded as f64 / self.proposed as f64);
            (self.proposed, self.guarded) = (0, 0);
        }
        if !midpoints.is_empty() {
            self.train_policy(midpoints, &mut stats)?;
        }
        if segments.len() >= self.cfg.cost_min_data {
            self.train_cost(segments, rng, &mut stats)?;
        }
        Ok(stats)
    }
}

/// The policy's mean is `tanh(atanh(m̂) + offset)` in the normalised goal
/// box, `m̂` the geometric midpoint: zero offset is the midpoint, and no
/// offset takes the mean out of the box. (A plain `m̂ + offset` ran away
/// outside the box on some seeds, where every sub-goal fails, every cost is
/// the same and REINFORCE has no signal to come back.) `m̂` on the box's
/// edge is pulled in by 1e-3 so that `atanh` stays finite.
fn pre_squash(mid: f32) -> f32 {
    mid.clamp(-0.999, 0.999).atanh()
}

/// The NaN/inf guard: a non-finite loss stops training with an error naming
/// the loss and the update.
fn check(what: &str, v: f32, step: u64) -> Result<(), TrainError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(TrainError::new(
            "planner",
            format!("{what} is {v} at update {step}"),
        ))
    }
}

/// A tensor or JSON file of the checkpoint could not be written or read;
/// the error is kept as the source.
fn io_err(path: &Path, e: impl std::error::Error + Send + Sync + 'static) -> PersistError {
    PersistError::decode(path, "the planner's checkpoint file", e)
}

impl Persist for PathPlanner {
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        let f = |n: &str| dir.join(n);
        self.pi
            .save(f("policy.safetensors"))
            .map_err(|e| io_err(&f("policy.safetensors"), e))?;
        self.cost
            .save(f("cost.safetensors"))
            .map_err(|e| io_err(&f("cost.safetensors"), e))?;
        self.pi_opt
            .save_state(f("policy_adam.safetensors"))
            .map_err(|e| io_err(&f("policy_adam.safetensors"), e))?;
        self.cost_opt
            .save_state(f("cost_adam.safetensors"))
            .map_err(|e| io_err(&f("cost_adam.safetensors"), e))?;
        let text = serde_json::to_string(&self.book).map_err(|e| io_err(&f("planner.json"), e))?;
        std::fs::write(f("planner.json"), text).map_err(|source| PersistError::Io {
            path: f("planner.json").display().to_string(),
            source,
        })
    }

    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        let f = |n: &str| dir.join(n);
        let text =
            std::fs::read_to_string(f("planner.json")).map_err(|source| PersistError::Io {
                path: f("planner.json").display().to_string(),
                source,
            })?;
        let book: Bookkeeping =
            serde_json::from_str(&text).map_err(|e| io_err(&f("planner.json"), e))?;
        // load into copies first so that a corrupt file changes nothing
        let (mut pi, mut cost) = (self.pi.clone_values(), self.cost.clone_values());
        let (mut pi_opt, mut cost_opt) = (self.pi_opt.clone(), self.cost_opt.clone());
        pi.load(f("policy.safetensors"))
            .map_err(|e| io_err(&f("policy.safetensors"), e))?;
        cost.load(f("cost.safetensors"))
            .map_err(|e| io_err(&f("cost.safetensors"), e))?;
        pi_opt
            .load_state(f("policy_adam.safetensors"))
            .map_err(|e| io_err(&f("policy_adam.safetensors"), e))?;
        cost_opt
            .load_state(f("cost_adam.safetensors"))
            .map_err(|e| io_err(&f("cost_adam.safetensors"), e))?;
        self.pi = pi;
        self.cost = cost;
        self.pi_opt = pi_opt;
        self.cost_opt = cost_opt;
        self.book = book;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn planner(seed: u64) -> (PathPlanner, Rng) {
        planner_with(
            PlannerConfig {
                lr: 3e-3,
                ..Default::default()
            },
            seed,
        )
    }

    /// A planner with `cfg` over the unit square, one context value,
    /// tolerance 0.05, built from (and returned with) the RNG of `seed`.
    fn planner_with(cfg: PlannerConfig, seed: u64) -> (PathPlanner, Rng) {
        let mut rng = eatc_core::rng_from_seed(seed);
        let p = PathPlanner::new(cfg, &Space::uniform_box(2, 0.0, 1.0), 1, 0.05, &mut rng).unwrap();
        (p, rng)
    }

    /// REINFORCE lowers the expected cost: with cost = distance of the midpoint
    /// from a fixed point (0.8, 0.2), the mean proposal moves toward it.
    #[test]
    fn policy_gradient_lowers_the_cost() {
        let (mut p, mut rng) = planner(1);
        let (a, b, ctx) = ([0.2f32, 0.2], [0.8f32, 0.8], [0.0f32]);
        let target = [0.8f32, 0.2];
        let cost = |g: &[f32]| 100.0 * eatc_core::euclidean(g, &target);
        let mut det = [0.0; 2];
        p.propose(&a, &b, &ctx, ActMode::Deterministic, &mut rng, &mut det);
        let before = cost(&det);
        for _ in 0..300 {
            let mut mids = Vec::new();
            for _ in 0..16 {
                let mut g = [0.0; 2];
                p.propose(&a, &b, &ctx, ActMode::Explore, &mut rng, &mut g);
                mids.push(MidpointSample {
                    a: a.to_vec(),
                    b: b.to_vec(),
                    ctx: ctx.to_vec(),
                    sample: g.to_vec(),
                    layer: 1,
                    cost: cost(&g),
                });
            }
            p.train(&mids, &[], &mut rng).unwrap();
        }
        p.propose(&a, &b, &ctx, ActMode::Deterministic, &mut rng, &mut det);
        let after = cost(&det);
        assert!(
            after < 0.5 * before,
            "cost {before} -> {after} (mean {det:?})"
        );
    }

    /// Standard deviation (per coordinate, in goal units) of exploring
    /// proposals for segment (a, b), over 4000 draws.
    fn spread(p: &mut PathPlanner, rng: &mut Rng, a: [f32; 2], b: [f32; 2]) -> f32 {
        let n = 4000;
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        let mut det = [0.0; 2];
        p.propose(&a, &b, &[0.0], ActMode::Deterministic, rng, &mut det);
        for _ in 0..n {
            let mut g = [0.0; 2];
            p.propose(&a, &b, &[0.0], ActMode::Explore, rng, &mut g);
            let d = (g[0] - det[0]) as f64;
            s1 += d;
            s2 += d * d;
        }
        let m = s1 / n as f64;
        (s2 / n as f64 - m * m).sqrt() as f32
    }

    /// With `relative_std` a midpoint's noise is a fraction of its segment's
    /// length (a sub-goal of a 5 cm segment is not scattered 11 cm away);
    /// without it every segment gets the same noise.
    #[test]
    fn relative_noise_scales_with_the_segment() {
        let (long, short) = (([0.1, 0.5], [0.9, 0.5]), ([0.45, 0.5], [0.55, 0.5]));
        let (mut p, mut rng) = planner_with(PlannerConfig::default(), 3);
        let (l, s) = (
            spread(&mut p, &mut rng, long.0, long.1),
            spread(&mut p, &mut rng, short.0, short.1),
        );
        // segment lengths 0.8 and 0.1 of the unit square: 1.6 and 0.2 box units
        let sigma = (-1.5f32).exp();
        assert!((l / (sigma * 1.6 * 0.5) - 1.0).abs() < 0.1, "long: {l}");
        assert!((s / (sigma * 0.2 * 0.5) - 1.0).abs() < 0.1, "short: {s}");
        let (mut p, mut rng) = planner_with(
            PlannerConfig {
                relative_std: false,
                ..Default::default()
            },
            3,
        );
        let (l, s) = (
            spread(&mut p, &mut rng, long.0, long.1),
            spread(&mut p, &mut rng, short.0, short.1),
        );
        assert!((l / s - 1.0).abs() < 0.1, "absolute: {l} vs {s}");
    }

    /// A layer-1 midpoint of (a, b) sampled by `p` (one context value 0),
    /// charged `cost(sample, rng)`.
    fn sampled_midpoint(
        p: &mut PathPlanner,
        a: &[f32],
        b: &[f32],
        rng: &mut Rng,
        cost: impl FnOnce(&[f32; 2], &mut Rng) -> f32,
    ) -> MidpointSample {
        let mut g = [0.0; 2];
        p.propose(a, b, &[0.0], ActMode::Explore, rng, &mut g);
        MidpointSample {
            a: a.to_vec(),
            b: b.to_vec(),
            ctx: vec![0.0],
            sample: g.to_vec(),
            layer: 1,
            cost: cost(&g, rng),
        }
    }

    /// Mean distance of the deterministic proposal from the midpoint after
    /// `updates` REINFORCE updates on costs that are pure noise (independent
    /// of the sub-goal), over a few segments, with the cost model trained on
    /// `data`.
    fn drift_on_noise_with(cfg: PlannerConfig, updates: usize, data: &[SegmentRecord]) -> f32 {
        let (mut p, mut rng) = planner_with(cfg, 7);
        let segs = [
            ([0.1f32, 0.1], [0.9f32, 0.9]),
            ([0.2, 0.8], [0.8, 0.2]),
            ([0.5, 0.1], [0.5, 0.9]),
        ];
        for _ in 0..updates {
            let mut mids = Vec::new();
            for (a, b) in &segs {
                mids.push(sampled_midpoint(&mut p, a, b, &mut rng, |_, rng| {
                    100.0 * rng.random::<f32>()
                }));
            }
            p.train(&mids, data, &mut rng).unwrap();
        }
        assert_eq!(p.cost_model_active(), !data.is_empty());
        let mut d = 0.0;
        for (a, b) in &segs {
            let (mut g, mut m) = ([0.0; 2], [0.0; 2]);
            p.propose(a, b, &[0.0], ActMode::Deterministic, &mut rng, &mut g);
            eatc_core::midpoint(a, b, &mut m);
            d += eatc_core::euclidean(&g, &m);
        }
        d / segs.len() as f32
    }

    /// [`drift_on_noise_with`] the default planner and pull `prior_weight`,
    /// the cost model untrained.
    fn drift_on_noise(prior_weight: f32, updates: usize) -> f32 {
        let cfg = PlannerConfig {
            prior_weight,
            ..Default::default()
        };
        drift_on_noise_with(cfg, updates, &[])
    }

    /// Costs that say nothing about the sub-goal must not walk the planner
    /// off the path: the pull toward the bisecting prior keeps its mean near
    /// the midpoint, where without it the same noise moves it far away.
    #[test]
    fn noise_costs_leave_the_planner_near_the_midpoint() {
        let with = drift_on_noise(PlannerConfig::default().prior_weight, 20_000);
        let without = drift_on_noise(0.0, 20_000);
        eprintln!(
            "drift from the midpoint on noise: {with} with the prior pull, {without} without"
        );
        assert!(with < 0.03, "drift {with} with the prior pull");
        assert!(
            without > 3.0 * with,
            "drift {without} without the pull, {with} with"
        );
    }

    /// [`drift_on_noise_with`] the guarded (or unguarded) planner and no
    /// pull toward the prior, while its cost model learns segment costs of
    /// 100 steps per unit of length (under which bisecting is as cheap as
    /// any split).
    fn guarded_drift_on_noise(guard: bool, updates: usize) -> f32 {
        let mut rng = eatc_core::rng_from_seed(11);
        let data: Vec<SegmentRecord> = (0..512)
            .map(|_| {
                let s = [rng.random::<f32>(), rng.random::<f32>()];
                let e = [rng.random::<f32>(), rng.random::<f32>()];
                SegmentRecord {
                    cost: 100.0 * eatc_core::euclidean(&s, &e),
                    start: s.to_vec(),
                    end: e.to_vec(),
                    ctx: vec![0.0],
                    success: true,
                    layer: 1,
                }
            })
            .collect();
        let cfg = PlannerConfig {
            prior_weight: 0.0,
            guard,
            ..Default::default()
        };
        drift_on_noise_with(cfg, updates, &data)
    }

    /// A mean that drifts on noise costs does not reach the agent through
    /// the guard: where the cost model prices no gain over bisecting, the
    /// guarded planner proposes the midpoint, while the unguarded one
    /// proposes its drifted mean.
    #[test]
    fn the_guard_keeps_the_midpoint_where_the_cost_model_sees_no_gain() {
        let guarded = guarded_drift_on_noise(true, 20_000);
        let unguarded = guarded_drift_on_noise(false, 20_000);
        eprintln!("drift from the midpoint on noise: guarded {guarded}, unguarded {unguarded}");
        assert!(guarded < 1e-3, "guarded drift {guarded}");
        assert!(unguarded > 0.01, "unguarded drift {unguarded}");
    }

    /// The guard does not freeze the planner: where the cost model does
    /// price a gain (a blob to route round), the guarded planner learns most
    /// of the detour. Over seeds 0-3 at 400 updates: untrained 342, guarded
    /// 287, unguarded 255 (at 1,000 updates 287 and 253; with a margin of 0
    /// the guarded planner reaches 260: the margin trades part of a real
    /// gain for tolerance of the cost model's error).
    #[test]
    fn the_guard_lets_a_learned_detour_through() {
        let mean = |guard: bool, updates: usize| {
            (0..4)
                .map(|s| blob_cost_after(PlannerBaseline::CostModel, guard, updates, s))
                .sum::<f32>()
                / 4.0
        };
        let start = mean(true, 0);
        let guarded = mean(true, 400);
        let unguarded = mean(false, 400);
        eprintln!("blob cost: untrained {start}, guarded {guarded}, unguarded {unguarded}");
        assert!(
            guarded < start - 40.0,
            "guarded planner {start} -> {guarded}"
        );
    }

    /// A segment cost that grows with length ever more slowly, 400 (1 −
    /// exp(−len / 0.2)) steps, as an agent's does when long segments fail at
    /// their budget.
    fn saturating_cost(s: &[f32], e: &[f32]) -> f32 {
        400.0 * (1.0 - (-eatc_core::euclidean(s, e) / 0.2).exp())
    }

    /// How evenly the planner's deterministic midpoint splits a segment
    /// (the shorter half's share of the two, 0.5 at the midpoint) after
    /// `updates` REINFORCE updates on saturating segment costs charged by
    /// `charge`.
    fn balance_after(charge: PlannerCharge, updates: usize) -> f32 {
        let (mut p, mut rng) = planner_with(
            PlannerConfig {
                lr: 3e-3,
                charge,
                ..Default::default()
            },
            5,
        );
        let (a, b) = ([0.1f32, 0.5], [0.9f32, 0.5]);
        for _ in 0..updates {
            let mids: Vec<MidpointSample> = (0..8)
                .map(|_| {
                    let mut m = sampled_midpoint(&mut p, &a, &b, &mut rng, |_, _| 0.0);
                    let g = m.sample.clone();
                    m.cost = p.charge(saturating_cost(&a, &g), saturating_cost(&g, &b));
                    m
                })
                .collect();
            p.train(&mids, &[], &mut rng).unwrap();
        }
        let mut g = [0.0; 2];
        p.propose(&a, &b, &[0.0], ActMode::Deterministic, &mut rng, &mut g);
        let (l, r) = (eatc_core::euclidean(&a, &g), eatc_core::euclidean(&g, &b));
        l.min(r) / (l + r)
    }

    /// Charged the sum of its halves' costs, a planner facing costs that
    /// saturate with length learns lopsided splits (one half free, the
    /// other about as hard as the parent); charged the harder half twice,
    /// it keeps the split even.
    #[test]
    fn the_balanced_charge_keeps_splits_even_where_the_sum_makes_them_lopsided() {
        let sum = balance_after(PlannerCharge::Sum, 600);
        let balanced = balance_after(PlannerCharge::Balanced, 600);
        eprintln!("shorter half's share after 600 updates: sum {sum}, balanced {balanced}");
        assert!(sum < 0.35, "sum charge: {sum}");
        assert!(balanced > 0.45, "balanced charge: {balanced}");
    }

    /// `lr = 0` freezes the policy: costs that favour one side move its
    /// proposals not at all (they do with the default rate), and the cost
    /// model still learns from the segments.
    #[test]
    fn a_zero_learning_rate_freezes_the_policy_but_not_the_cost_model() {
        let run = |lr: f32| {
            let (mut p, mut rng) = planner_with(
                PlannerConfig {
                    lr,
                    ..Default::default()
                },
                3,
            );
            let (a, b) = ([0.1f32, 0.5], [0.9f32, 0.5]);
            let mean = |p: &mut PathPlanner, rng: &mut Rng| {
                let mut g = [0.0; 2];
                p.propose(&a, &b, &[0.0], ActMode::Deterministic, rng, &mut g);
                g
            };
            let before = mean(&mut p, &mut rng);
            let cost_before = p.segment_cost(&a, &b, &[0.0]);
            let segs: Vec<SegmentRecord> = (0..128)
                .map(|_| SegmentRecord {
                    start: a.to_vec(),
                    end: b.to_vec(),
                    ctx: vec![0.0],
                    cost: 500.0,
                    success: true,
                    layer: 0,
                })
                .collect();
            for _ in 0..300 {
                let mut mids = Vec::new();
                for _ in 0..4 {
                    // sub-goals above the line are cheap
                    mids.push(sampled_midpoint(&mut p, &a, &b, &mut rng, |g, _| {
                        100.0 - 200.0 * (g[1] - 0.5)
                    }));
                }
                p.train(&mids, &segs, &mut rng).unwrap();
            }
            let moved = eatc_core::euclidean(&before, &mean(&mut p, &mut rng));
            let learnt = (p.segment_cost(&a, &b, &[0.0]) - cost_before).abs();
            (moved, learnt)
        };
        let (frozen, frozen_cost) = run(0.0);
        let (learning, _) = run(3e-3);
        assert_eq!(
            frozen, 0.0,
            "a frozen policy moved its midpoint by {frozen}"
        );
        assert!(learning > 0.01, "the learning policy moved only {learning}");
        assert!(frozen_cost > 1.0, "the cost model moved only {frozen_cost}");
    }

    /// Synthetic segment cost: 100 steps per unit of length, plus a blob of
    /// 60 steps around (0.5, 0.5) that a segment pays by how close it passes
    /// to it (an obstacle to go round), plus `hard` (the context's) 150 steps
    /// for every segment of a hard environment.
    fn blob_cost(s: &[f32], e: &[f32], hard: bool) -> f32 {
        let (d, c) = ([e[0] - s[0], e[1] - s[1]], [0.5 - s[0], 0.5 - s[1]]);
        let len2 = (d[0] * d[0] + d[1] * d[1]).max(1e-12);
        let t = ((c[0] * d[0] + c[1] * d[1]) / len2).clamp(0.0, 1.0);
        let (px, py) = (c[0] - t * d[0], c[1] - t * d[1]);
        let blob = 60.0 * (-(px * px + py * py) / 0.02).exp();
        100.0 * eatc_core::euclidean(s, e) + blob + if hard { 150.0 } else { 0.0 }
    }

    /// The mean true cost c(a, μ) + c(μ, b) of the planner's deterministic
    /// midpoints μ after `updates` REINFORCE updates with `baseline`, on two
    /// segments through the blob, one in an easy and one in a hard
    /// environment (the context flag).
    fn blob_cost_after(baseline: PlannerBaseline, guard: bool, updates: usize, seed: u64) -> f32 {
        let (mut p, mut rng) = planner_with(
            PlannerConfig {
                lr: 3e-3,
                baseline,
                guard,
                ..Default::default()
            },
            seed,
        );
        let cases = [
            ([0.2f32, 0.3], [0.8f32, 0.7], false),
            ([0.3, 0.8], [0.7, 0.2], true),
        ];
        let mut segs: Vec<SegmentRecord> = Vec::new();
        let det_cost = |p: &mut PathPlanner, rng: &mut Rng| {
            let mut total = 0.0;
            for (a, b, hard) in &cases {
                let mut g = [0.0; 2];
                let ctx = [if *hard { 1.0 } else { 0.0 }];
                p.propose(a, b, &ctx, ActMode::Deterministic, rng, &mut g);
                total += blob_cost(a, &g, *hard) + blob_cost(&g, b, *hard);
            }
            total / cases.len() as f32
        };
        for _ in 0..updates {
            let mut mids = Vec::new();
            for _ in 0..4 {
                for (a, b, hard) in &cases {
                    let ctx = vec![if *hard { 1.0 } else { 0.0 }];
                    let mut g = [0.0; 2];
                    p.propose(a, b, &ctx, ActMode::Explore, &mut rng, &mut g);
                    let (c1, c2) = (blob_cost(a, &g, *hard), blob_cost(&g, b, *hard));
                    for (s, e, c) in [(&a[..], &g[..], c1), (&g[..], &b[..], c2)] {
                        segs.push(SegmentRecord {
                            start: s.to_vec(),
                            end: e.to_vec(),
                            ctx: ctx.clone(),
                            cost: c,
                            success: true,
                            layer: 1,
                        });
                    }
                    mids.push(MidpointSample {
                        a: a.to_vec(),
                        b: b.to_vec(),
                        ctx,
                        sample: g.to_vec(),
                        layer: 1,
                        cost: c1 + c2,
                    });
                }
            }
            if segs.len() > 4096 {
                segs.drain(..segs.len() - 4096);
            }
            p.train(&mids, &segs, &mut rng).unwrap();
        }
        det_cost(&mut p, &mut rng)
    }

    /// Costs that differ by segment (here: a hard environment adds 150 steps
    /// to each of its segments) swamp a per-layer baseline: the advantage
    /// mostly says which segment a sample belonged to. Priced by the cost
    /// model for the policy's own mean on the same segment, the baseline
    /// removes that, and the planner learns to route round the blob in fewer
    /// updates. Measured over seeds 0-3 at 400 updates: untrained 342,
    /// layer mean 263-313 (mean 289), cost model 252-268 (mean 257); the
    /// optimum is about 252. Both reach it by 1,500 updates on seed 11.
    #[test]
    fn a_cost_model_baseline_learns_where_segment_costs_differ() {
        let mean = |b: PlannerBaseline, updates: usize| {
            (0..4)
                .map(|s| blob_cost_after(b, false, updates, s))
                .sum::<f32>()
                / 4.0
        };
        let start = mean(PlannerBaseline::LayerMean, 0);
        let layer = mean(PlannerBaseline::LayerMean, 400);
        let model = mean(PlannerBaseline::CostModel, 400);
        eprintln!("blob cost: untrained {start}, layer-mean baseline {layer}, cost-model {model}");
        assert!(
            model < start - 60.0,
            "cost-model baseline {start} -> {model}"
        );
        assert!(
            model < layer - 15.0,
            "cost-model {model} against layer mean {layer}"
        );
    }

    #[test]
    fn cost_model_fits_segment_costs() {
        let (mut p, mut rng) = planner(2);
        // the true cost is 50 × |Δx| + 5 (a horizontal wall of sorts)
        let mut segs = Vec::new();
        for _ in 0..512 {
            let s = [rng.random::<f32>(), rng.random::<f32>()];
            let e = [rng.random::<f32>(), rng.random::<f32>()];
            segs.push(SegmentRecord {
                start: s.to_vec(),
                end: e.to_vec(),
                ctx: vec![0.0],
                cost: 50.0 * (s[0] - e[0]).abs() + 5.0,
                success: true,
                layer: 1,
            });
        }
        assert!(
            (p.segment_cost(&[0.0, 0.0], &[0.0, 0.5], &[0.0]) - 10.0).abs() < 1e-4,
            "Euclidean prior first"
        );
        // a barely trained regressor does not replace the prior
        p.train(&[], &segs, &mut rng).unwrap();
        assert!(!p.cost_model_active());
        assert!(
            (p.segment_cost(&[0.0, 0.0], &[0.0, 0.5], &[0.0]) - 10.0).abs() < 1e-4,
            "the prior until the warm-up steps are done"
        );
        for _ in 0..399 {
            p.train(&[], &segs, &mut rng).unwrap();
        }
        assert!(p.cost_model_active());
        let near = p.segment_cost(&[0.1, 0.1], &[0.1, 0.9], &[0.0]);
        let far = p.segment_cost(&[0.1, 0.5], &[0.9, 0.5], &[0.0]);
        assert!(
            (near - 5.0).abs() < 3.0,
            "vertical segment ~5 steps, got {near}"
        );
        assert!(
            (far - 45.0).abs() < 12.0,
            "horizontal segment ~45 steps, got {far}"
        );
    }

    #[test]
    fn checkpoint_round_trip_gives_identical_proposals() {
        let (mut p, mut rng) = planner(3);
        let mids = vec![MidpointSample {
            a: vec![0.1, 0.1],
            b: vec![0.9, 0.9],
            ctx: vec![0.0],
            sample: vec![0.3, 0.6],
            layer: 1,
            cost: 12.0,
        }];
        p.train(&mids, &[], &mut rng).unwrap();
        let dir = std::env::temp_dir().join(format!("eatc-planner-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        p.save(&dir).unwrap();
        let (mut q, _) = planner(99);
        q.load(&dir).unwrap();
        let (mut r1, mut r2) = (eatc_core::rng_from_seed(5), eatc_core::rng_from_seed(5));
        let (mut g1, mut g2) = ([0.0; 2], [0.0; 2]);
        p.train(&mids, &[], &mut r1).unwrap();
        q.train(&mids, &[], &mut r2).unwrap();
        p.propose(
            &[0.2, 0.3],
            &[0.7, 0.1],
            &[0.0],
            ActMode::Explore,
            &mut r1,
            &mut g1,
        );
        q.propose(
            &[0.2, 0.3],
            &[0.7, 0.1],
            &[0.0],
            ActMode::Explore,
            &mut r2,
            &mut g2,
        );
        assert_eq!(g1, g2);
        // a truncated file is an error naming it, and changes nothing
        let f = dir.join("policy.safetensors");
        let bytes = std::fs::read(&f).unwrap();
        std::fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
        let err = q.load(&dir).unwrap_err().to_string();
        assert!(err.contains("policy.safetensors"), "{err}");
        let mut g3 = [0.0; 2];
        q.propose(
            &[0.2, 0.3],
            &[0.7, 0.1],
            &[0.0],
            ActMode::Deterministic,
            &mut r2,
            &mut g3,
        );
        assert!(g3.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn rejects_unbounded_goal_spaces() {
        let mut rng = eatc_core::rng_from_seed(0);
        let e = PathPlanner::new(
            PlannerConfig::default(),
            &Space::unbounded(2),
            0,
            0.1,
            &mut rng,
        )
        .unwrap_err();
        assert!(matches!(e, PlannerError::GoalSpace(_)));
    }
}
