//! Value-disagreement curriculum (VDS; Zhang, Abbeel & Pinto 2020,
//! "Automatic Curriculum Learning through Value Disagreement"), a
//! [`Teacher`] of the flat or the EAT-C trainer.
//!
//! An ensemble of Q-networks `Q_m(x, a)` over the agent's input `x` (see
//! [`agent_input`]) and its action `a` is trained by TD on the transitions the
//! trainer shows the teacher. Their standard deviation at a task's start is
//! the *value disagreement*: high where the agent's value is uncertain, i.e.
//! at the frontier of what it can solve. Each task choice samples
//! [`VdsConfig::candidates`] training tasks, evaluates the disagreement of
//! `Q(s0, π(s0))` at each (the agent's deterministic action toward the first
//! phase target) and picks one with probability proportional to it.
//!
//! The trainer's [`Teacher::observe`] hands over single transitions; the
//! ensemble learns SARSA-style: a transition `(s, a, r, s')` is completed with
//! the action `a'` of the next transition when that one starts at `s'`
//! (`y = r + γ Q'_m(s', a')`), a true terminal needs no `a'` (`y = r`), and a
//! transition whose successor is not observed (a sub-task cut by its budget,
//! the horizon, or a sub-goal switch) is dropped. See
//! `docs/baselines/hrl-vds.md`.

use eatc_core::trainer::{agent_input, Teacher};
use eatc_core::{
    ActMode, Agent, GoalEnv, Persist, PersistError, Rng, Split, Stats, TaskRef, TrainError,
    Transition,
};
use eatc_tensor::{Activation, Adam, AdamConfig, Graph, InferBuffers, Mlp, ParamStore, Threads};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;

/// Settings of the value-disagreement curriculum. The VDS paper's values
/// where it gives them (ensemble of 3), documented choices elsewhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VdsConfig {
    /// Q-networks in the ensemble. Default 3 (VDS paper).
    pub ensemble_size: usize,
    /// Training tasks sampled as candidates per choice. Default 50.
    pub candidates: usize,
    /// Hidden layer sizes of each Q-network (ReLU). Default `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Adam learning rate. Default 1e-3.
    pub lr: f32,
    /// Minibatch size (each member trains on its own bootstrap of it). Default 128.
    pub batch_size: usize,
    /// Discount γ of the TD targets. Default 0.99 (the agent's).
    pub gamma: f32,
    /// Polyak rate of each member's target network. Default 0.05.
    pub tau: f32,
    /// Capacity of the ring buffer of SARSA transitions (oldest dropped
    /// first). Default 20 000.
    pub buffer_capacity: usize,
    /// Gradient updates per member per [`Teacher::train`] call (the trainer
    /// calls it whenever the agent trains). Default 20.
    pub updates_per_train: usize,
}

impl Default for VdsConfig {
    fn default() -> Self {
        VdsConfig {
            ensemble_size: 3,
            candidates: 50,
            hidden: vec![64, 64],
            lr: 1e-3,
            batch_size: 128,
            gamma: 0.99,
            tau: 0.05,
            buffer_capacity: 20_000,
            updates_per_train: 20,
        }
    }
}

impl VdsConfig {
    /// Check value ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), String> {
        if self.ensemble_size < 2 {
            return Err(format!(
                "vds.ensemble_size = {} (at least 2: disagreement needs two members)",
                self.ensemble_size
            ));
        }
        if self.candidates == 0 {
            return Err("vds.candidates = 0 (at least 1)".into());
        }
        if let Some(h) = self.hidden.iter().find(|&&h| h == 0) {
            return Err(format!("vds.hidden = {:?} (layer size {h})", self.hidden));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(format!("vds.lr = {} (finite, > 0)", self.lr));
        }
        if self.batch_size == 0 {
            return Err("vds.batch_size = 0 (at least 1)".into());
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(format!("vds.gamma = {} (in [0, 1])", self.gamma));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return Err(format!("vds.tau = {} (in (0, 1])", self.tau));
        }
        if self.buffer_capacity < self.batch_size {
            return Err(format!(
                "vds.buffer_capacity = {} (at least vds.batch_size = {})",
                self.buffer_capacity, self.batch_size
            ));
        }
        Ok(())
    }
}

/// TD targets `y_i = r_i + γ (1 − done_i) Q'(s'_i, a'_i)`.
pub fn td_targets(rewards: &[f32], next_q: &[f32], done: &[bool], gamma: f32, out: &mut [f32]) {
    assert!(
        rewards.len() == next_q.len() && rewards.len() == done.len() && rewards.len() == out.len(),
        "td_targets: lengths"
    );
    for (((y, r), q), d) in out.iter_mut().zip(rewards).zip(next_q).zip(done) {
        *y = r + if *d { 0.0 } else { gamma * q };
    }
}

/// Population standard deviation of `values`.
pub fn std_dev(values: &[f32]) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let n = values.len() as f32;
    let mean = values.iter().sum::<f32>() / n;
    (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n).sqrt()
}

/// Index drawn with probability proportional to `weights`; uniform when no
/// weight is positive or their sum is not finite. Negative or NaN weights count 0.
pub fn sample_proportional(weights: &[f32], rng: &mut Rng) -> usize {
    assert!(!weights.is_empty(), "sample_proportional: no weights");
    let w = |v: f32| if v > 0.0 && v.is_finite() { v } else { 0.0 };
    let total: f32 = weights.iter().map(|&v| w(v)).sum();
    if !(total > 0.0 && total.is_finite()) {
        return rng.random_range(0..weights.len());
    }
    let mut u = rng.random_range(0.0..total);
    let mut last = 0;
    for (i, &v) in weights.iter().enumerate() {
        let v = w(v);
        if v > 0.0 {
            if u < v {
                return i;
            }
            u -= v;
            last = i;
        }
    }
    last // rounding: the last positive weight
}

/// A transition waiting for its successor's action.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Pending {
    obs: Vec<f32>,
    action: Vec<f32>,
    reward: f32,
    next_obs: Vec<f32>,
}

/// One member of the ensemble.
#[derive(Debug, Clone)]
struct Member {
    net: Mlp,
    store: ParamStore,
    target: ParamStore,
    adam: Adam,
}

/// What `vds.json` holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Saved {
    config: VdsConfig,
    input_dim: usize,
    action_dim: usize,
    updates: u64,
    /// Rows `s ⊕ a ⊕ r ⊕ s' ⊕ a' ⊕ done`.
    buffer: VecDeque<Vec<f32>>,
    pending: Option<Pending>,
    last_choice: Option<(f32, f32)>,
}

/// The value-disagreement teacher (see the module docs).
#[derive(Debug)]
pub struct Vds {
    cfg: VdsConfig,
    input_dim: usize,
    action_dim: usize,
    members: Vec<Member>,
    /// Rows `s ⊕ a ⊕ r ⊕ s' ⊕ a' ⊕ done` (done = 1.0 for a true terminal).
    buffer: VecDeque<Vec<f32>>,
    pending: Option<Pending>,
    updates: u64,
    /// Mean and max disagreement of the last choice (for the logs).
    last_choice: Option<(f32, f32)>,
    graph: Graph,
    infer: InferBuffers,
}

fn persist_err(path: &Path, message: String) -> PersistError {
    PersistError::Format {
        path: path.display().to_string(),
        message,
    }
}

/// A tensor file of the ensemble that did not save or load; the tensor
/// error stays the source.
fn tensor_err(path: &Path, e: eatc_tensor::TensorError) -> PersistError {
    PersistError::Decode {
        path: path.display().to_string(),
        context: "the ensemble's tensors".into(),
        source: Box::new(e),
    }
}

impl Vds {
    /// A fresh ensemble for agent inputs of `input_dim`
    /// ([`eatc_core::trainer::agent_input_dim`]) and actions of `action_dim`,
    /// initialised from `rng`.
    pub fn new(
        cfg: VdsConfig,
        input_dim: usize,
        action_dim: usize,
        rng: &mut Rng,
    ) -> Result<Vds, String> {
        cfg.validate()?;
        if input_dim == 0 || action_dim == 0 {
            return Err(format!(
                "vds: input_dim = {input_dim}, action_dim = {action_dim} (both at least 1)"
            ));
        }
        let mut sizes = vec![input_dim + action_dim];
        sizes.extend(&cfg.hidden);
        sizes.push(1);
        let members = (0..cfg.ensemble_size)
            .map(|_| {
                let mut store = ParamStore::new();
                let net = Mlp::with_activations(
                    &mut store,
                    "q",
                    &sizes,
                    Activation::Relu,
                    Activation::Identity,
                    rng,
                );
                let adam = Adam::new(&store, AdamConfig::with_lr(cfg.lr));
                Member {
                    net,
                    target: store.clone_values(),
                    store,
                    adam,
                }
            })
            .collect();
        Ok(Vds {
            cfg,
            input_dim,
            action_dim,
            members,
            buffer: VecDeque::new(),
            pending: None,
            updates: 0,
            last_choice: None,
            graph: Graph::new(Threads::Single),
            infer: InferBuffers::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &VdsConfig {
        &self.cfg
    }

    /// SARSA transitions in the buffer.
    pub fn buffered(&self) -> usize {
        self.buffer.len()
    }

    /// Gradient updates (per member) so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    fn row_len(&self) -> usize {
        2 * (self.input_dim + self.action_dim) + 2
    }

    fn push_row(&mut self, s: &[f32], a: &[f32], r: f32, s2: &[f32], a2: &[f32], done: bool) {
        let mut row = Vec::with_capacity(self.row_len());
        row.extend_from_slice(s);
        row.extend_from_slice(a);
        row.push(r);
        row.extend_from_slice(s2);
        row.extend_from_slice(a2);
        row.push(if done { 1.0 } else { 0.0 });
        if self.buffer.len() >= self.cfg.buffer_capacity {
            self.buffer.pop_front();
        }
        self.buffer.push_back(row);
    }

    /// Each member's `Q(x ⊕ a)` for `rows` rows of `xa` (row-major, each
    /// `input_dim + action_dim` long): `out[m * rows + i]`.
    fn ensemble_q(&mut self, xa: &[f32], rows: usize, out: &mut Vec<f32>) {
        out.clear();
        for m in &self.members {
            out.extend_from_slice(m.net.infer(&m.store, xa, rows, &mut self.infer));
        }
    }

    /// The ensemble's disagreement (standard deviation of the members' Q) at
    /// each of `rows` rows of `xa` (each `input ⊕ action`).
    pub fn disagreement(&mut self, xa: &[f32], rows: usize) -> Vec<f32> {
        let mut q = Vec::new();
        self.ensemble_q(xa, rows, &mut q);
        let m = self.members.len();
        let mut col = vec![0.0; m];
        (0..rows)
            .map(|i| {
                for (k, c) in col.iter_mut().enumerate() {
                    *c = q[k * rows + i];
                }
                std_dev(&col)
            })
            .collect()
    }

    /// One TD update of every member on its own bootstrap of a minibatch;
    /// returns the mean loss over members.
    fn update(&mut self, rng: &mut Rng) -> f32 {
        let n = self.buffer.len();
        let b = self.cfg.batch_size;
        let xa_dim = self.input_dim + self.action_dim;
        let batch: Vec<usize> = (0..b).map(|_| rng.random_range(0..n)).collect();
        let (mut x, mut x2) = (vec![0.0; b * xa_dim], vec![0.0; b * xa_dim]);
        let (mut r, mut done, mut y) = (vec![0.0; b], vec![false; b], vec![0.0; b]);
        let mut loss_sum = 0.0;
        for mi in 0..self.members.len() {
            for i in 0..b {
                let row = &self.buffer[batch[rng.random_range(0..b)]];
                x[i * xa_dim..(i + 1) * xa_dim].copy_from_slice(&row[..xa_dim]);
                r[i] = row[xa_dim];
                x2[i * xa_dim..(i + 1) * xa_dim].copy_from_slice(&row[xa_dim + 1..2 * xa_dim + 1]);
                done[i] = row[2 * xa_dim + 1] > 0.5;
            }
            let m = &mut self.members[mi];
            let next_q = m.net.infer(&m.target, &x2, b, &mut self.infer);
            td_targets(&r, next_q, &done, self.cfg.gamma, &mut y);
            let g = &mut self.graph;
            g.clear();
            let xv = g.constant(&x, b, xa_dim);
            let yv = g.constant(&y, b, 1);
            let q = m.net.forward(g, &m.store, xv);
            let loss = g.mse_loss(q, yv);
            loss_sum += g.scalar(loss);
            m.store.zero_grad();
            g.backward(loss, &mut m.store);
            m.adam.step(&mut m.store);
            m.target.polyak_update(&m.store, self.cfg.tau);
        }
        self.updates += 1;
        loss_sum / self.members.len() as f32
    }

    /// Member `m`'s TD targets on buffered rows `idx`.
    #[cfg(test)]
    fn targets_of(&mut self, m: usize, idx: &[usize]) -> Vec<f32> {
        let xa_dim = self.input_dim + self.action_dim;
        let mut x2 = Vec::with_capacity(idx.len() * xa_dim);
        let (mut r, mut done) = (Vec::new(), Vec::new());
        for &i in idx {
            let row = &self.buffer[i];
            x2.extend_from_slice(&row[xa_dim + 1..2 * xa_dim + 1]);
            r.push(row[xa_dim]);
            done.push(row[2 * xa_dim + 1] > 0.5);
        }
        let mm = &self.members[m];
        let next_q = mm.net.infer(&mm.target, &x2, idx.len(), &mut self.infer);
        let mut y = vec![0.0; idx.len()];
        td_targets(&r, next_q, &done, self.cfg.gamma, &mut y);
        y
    }
}

impl<E: GoalEnv> Teacher<E> for Vds {
    fn name(&self) -> &'static str {
        "vds"
    }

    /// Uniform (`None`) until the ensemble has trained; then a candidate
    /// drawn with probability proportional to its value disagreement
    /// (uniform among the candidates when every disagreement is 0).
    fn choose_task(
        &mut self,
        env: &mut E,
        agent: &mut dyn Agent,
        rng: &mut Rng,
    ) -> Result<Option<TaskRef>, TrainError> {
        if self.updates == 0 {
            return Ok(None);
        }
        let spec = env.spec();
        let suite = spec.suite;
        let n = suite.len(Split::Train);
        let (od, gd, ad) = (
            spec.observation.flat_dim(),
            spec.goal.flat_dim(),
            spec.action.flat_dim(),
        );
        if od + 2 * gd != self.input_dim || ad != self.action_dim {
            return Err(TrainError::new(
                "teacher",
                format!(
                    "vds: built for input_dim {} and action_dim {}, but `{}` has {} and {}",
                    self.input_dim,
                    self.action_dim,
                    spec.name,
                    od + 2 * gd,
                    ad
                ),
            ));
        }
        if n == 0 {
            return Ok(None);
        }
        let k = self.cfg.candidates;
        let xa_dim = self.input_dim + self.action_dim;
        let mut xa = vec![0.0; k * xa_dim];
        let mut obs = vec![0.0; od];
        let (mut start, mut target, mut achieved) = (vec![0.0; gd], vec![0.0; gd], vec![0.0; gd]);
        let mut tasks = Vec::with_capacity(k);
        for row in xa.chunks_exact_mut(xa_dim) {
            let task = suite.task(Split::Train, rng.random_range(0..n));
            env.reset(task, rng, &mut obs);
            env.phase_endpoints(0, &mut start, &mut target);
            env.achieved_goal(&mut achieved);
            let (input, action) = row.split_at_mut(self.input_dim);
            agent_input(&obs, &target, &achieved, input);
            agent.act(input, ActMode::Deterministic, rng, action);
            tasks.push(task);
        }
        let d = self.disagreement(&xa, k);
        let mean = d.iter().sum::<f32>() / k as f32;
        let max = d.iter().copied().fold(0.0f32, f32::max);
        self.last_choice = Some((mean, max));
        Ok(Some(tasks[sample_proportional(&d, rng)]))
    }

    /// Store SARSA transitions (see the module docs).
    fn observe(&mut self, t: &Transition<'_>) {
        assert!(
            t.obs.len() == self.input_dim && t.action.len() == self.action_dim,
            "vds: transition of input {} / action {}, built for {} / {}",
            t.obs.len(),
            t.action.len(),
            self.input_dim,
            self.action_dim
        );
        if let Some(p) = self.pending.take() {
            if p.next_obs == t.obs {
                self.push_row(&p.obs, &p.action, p.reward, &p.next_obs, t.action, false);
            }
        }
        if t.terminated {
            let zeros = vec![0.0; self.action_dim];
            self.push_row(t.obs, t.action, t.reward, t.next_obs, &zeros, true);
        } else {
            self.pending = Some(Pending {
                obs: t.obs.to_vec(),
                action: t.action.to_vec(),
                reward: t.reward,
                next_obs: t.next_obs.to_vec(),
            });
        }
    }

    /// `updates_per_train` TD updates of every member once the buffer holds a
    /// minibatch.
    fn train(&mut self, rng: &mut Rng) -> Result<Stats, TrainError> {
        let mut stats = Stats::default();
        if self.buffer.len() < self.cfg.batch_size {
            return Ok(stats);
        }
        let mut loss = 0.0;
        for _ in 0..self.cfg.updates_per_train {
            let l = self.update(rng);
            if !l.is_finite() {
                return Err(TrainError::new(
                    "teacher",
                    format!("vds: Q-ensemble TD loss is {l} at update {}", self.updates),
                ));
            }
            loss += l;
        }
        if self.cfg.updates_per_train > 0 {
            stats.set(
                "vds_q_loss",
                (loss / self.cfg.updates_per_train as f32) as f64,
            );
        }
        stats.set("vds_buffer", self.buffer.len() as f64);
        if let Some((mean, max)) = self.last_choice {
            stats.set("vds_disagreement_mean", mean as f64);
            stats.set("vds_disagreement_max", max as f64);
        }
        Ok(stats)
    }
}

impl Persist for Vds {
    /// `vds.json` (config, dimensions, buffer, pending transition, counters)
    /// and per member `q{m}.safetensors`, `q{m}_target.safetensors`,
    /// `q{m}_adam.safetensors`.
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        let saved = Saved {
            config: self.cfg.clone(),
            input_dim: self.input_dim,
            action_dim: self.action_dim,
            updates: self.updates,
            buffer: self.buffer.clone(),
            pending: self.pending.clone(),
            last_choice: self.last_choice,
        };
        eatc_core::trainer::save_json(dir, "vds.json", &saved)?;
        for (i, m) in self.members.iter().enumerate() {
            let p = dir.join(format!("q{i}.safetensors"));
            m.store.save(&p).map_err(|e| tensor_err(&p, e))?;
            let p = dir.join(format!("q{i}_target.safetensors"));
            m.target.save(&p).map_err(|e| tensor_err(&p, e))?;
            let p = dir.join(format!("q{i}_adam.safetensors"));
            m.adam.save_state(&p).map_err(|e| tensor_err(&p, e))?;
        }
        Ok(())
    }

    /// Replace the state by a saved one with the same ensemble shape; the
    /// current configuration's other settings stay in force.
    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        let saved: Saved = eatc_core::trainer::load_json(dir, "vds.json")?;
        let json = dir.join("vds.json");
        if saved.input_dim != self.input_dim
            || saved.action_dim != self.action_dim
            || saved.config.ensemble_size != self.cfg.ensemble_size
            || saved.config.hidden != self.cfg.hidden
        {
            return Err(persist_err(
                &json,
                format!(
                    "saved ensemble (input {}, action {}, {} members, hidden {:?}) does not match \
                     this one (input {}, action {}, {} members, hidden {:?})",
                    saved.input_dim,
                    saved.action_dim,
                    saved.config.ensemble_size,
                    saved.config.hidden,
                    self.input_dim,
                    self.action_dim,
                    self.cfg.ensemble_size,
                    self.cfg.hidden
                ),
            ));
        }
        let row_len = self.row_len();
        if let Some(bad) = saved.buffer.iter().position(|r| r.len() != row_len) {
            return Err(persist_err(
                &json,
                format!("buffer row {bad} has the wrong length (expected {row_len})"),
            ));
        }
        let mut members = self.members.clone();
        for (i, m) in members.iter_mut().enumerate() {
            let p = dir.join(format!("q{i}.safetensors"));
            m.store.load(&p).map_err(|e| tensor_err(&p, e))?;
            let p = dir.join(format!("q{i}_target.safetensors"));
            m.target.load(&p).map_err(|e| tensor_err(&p, e))?;
            let p = dir.join(format!("q{i}_adam.safetensors"));
            m.adam.load_state(&p).map_err(|e| tensor_err(&p, e))?;
        }
        self.members = members;
        self.buffer = saved.buffer;
        self.pending = saved.pending;
        self.updates = saved.updates;
        self.last_choice = saved.last_choice;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eatc_core::testing::{GreedyAgent, PointEnv};
    use eatc_core::trainer::agent_input_dim;
    use eatc_core::Env;

    const IN: usize = 12; // PointEnv: obs 8 ⊕ goal 2 ⊕ (goal − achieved) 2
    const ACT: usize = 2;

    fn small() -> VdsConfig {
        VdsConfig {
            batch_size: 32,
            buffer_capacity: 500,
            updates_per_train: 10,
            ..VdsConfig::default()
        }
    }

    fn transition<'a>(
        s: &'a [f32],
        a: &'a [f32],
        r: f32,
        s2: &'a [f32],
        terminated: bool,
    ) -> Transition<'a> {
        Transition {
            obs: s,
            action: a,
            reward: r,
            next_obs: s2,
            terminated,
            truncated: false,
            goal: &[],
        }
    }

    fn as_teacher(v: &mut Vds) -> &mut dyn Teacher<PointEnv> {
        v
    }

    #[test]
    fn config_validation_names_the_field() {
        assert!(VdsConfig::default().validate().is_ok());
        let bad = VdsConfig {
            ensemble_size: 1,
            ..VdsConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("ensemble_size = 1"));
        let bad = VdsConfig {
            gamma: 1.5,
            ..VdsConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("gamma = 1.5"));
        assert!(serde_json::from_str::<VdsConfig>(r#"{"ensemble": 3}"#).is_err());
        let c: VdsConfig = serde_json::from_str(r#"{"candidates": 7}"#).expect("parses");
        assert_eq!((c.candidates, c.ensemble_size), (7, 3));
    }

    #[test]
    fn td_target_on_a_hand_made_batch() {
        let mut y = [0.0; 3];
        td_targets(
            &[1.0, 2.0, -1.0],
            &[10.0, 20.0, 30.0],
            &[false, true, false],
            0.9,
            &mut y,
        );
        assert_eq!(y, [1.0 + 9.0, 2.0, -1.0 + 27.0]);

        // through the buffer and a member's target network set to Q' ≡ 5
        let mut rng = eatc_core::rng_from_seed(1);
        let mut v = Vds::new(small(), IN, ACT, &mut rng).expect("valid");
        let m = &mut v.members[0];
        for id in m.target.ids().collect::<Vec<_>>() {
            m.target.value_mut(id).fill(0.0);
        }
        let last_bias = m.net.layers().last().expect("layers").bias;
        m.target.value_mut(last_bias).fill(5.0);
        let s0 = [0.1; IN];
        let s1 = [0.2; IN];
        let s2 = [0.3; IN];
        let (a0, a1) = ([0.5, -0.5], [1.0, 0.0]);
        let t = as_teacher(&mut v);
        t.observe(&transition(&s0, &a0, 1.0, &s1, false));
        t.observe(&transition(&s1, &a1, 2.0, &s2, true));
        assert_eq!(v.buffered(), 2, "SARSA row and terminal row");
        // the first row carries the successor's action
        let row = &v.buffer[0];
        assert_eq!(&row[2 * IN + ACT + 1..2 * (IN + ACT) + 1], &a1);
        let y = v.targets_of(0, &[0, 1]);
        assert!((y[0] - (1.0 + 0.99 * 5.0)).abs() < 1e-5, "{y:?}");
        assert_eq!(y[1], 2.0, "terminal: no bootstrap");
    }

    #[test]
    fn transitions_without_an_observed_successor_are_dropped() {
        let mut rng = eatc_core::rng_from_seed(2);
        let mut v = Vds::new(small(), IN, ACT, &mut rng).expect("valid");
        let (s0, s1, s9) = ([0.0; IN], [1.0; IN], [9.0; IN]);
        let a = [0.0; ACT];
        let t = as_teacher(&mut v);
        t.observe(&transition(&s0, &a, 0.0, &s1, false));
        // next transition starts elsewhere (new sub-goal): s0's row is dropped
        t.observe(&transition(&s9, &a, 0.0, &s1, false));
        t.observe(&transition(&s1, &a, 0.0, &s0, false));
        assert_eq!(v.buffered(), 1, "only (s9, s1) → (s1, ·) chains");
        assert_eq!(&v.buffer[0][..IN], &s9);
    }

    /// Member outputs `c_m · relu(x_0 − cut) + base_m` with every other
    /// weight zero: the members disagree by `|c|`-spread on inputs whose
    /// first feature exceeds `cut`, and by the `base`-spread elsewhere.
    fn hand_built(v: &mut Vds, cut: f32, c: &[f32], base: &[f32]) {
        for (mi, m) in v.members.iter_mut().enumerate() {
            for id in m.store.ids().collect::<Vec<_>>() {
                m.store.value_mut(id).fill(0.0);
            }
            let l = m.net.layers().to_vec();
            // layer 0: unit 0 = relu(x_0 - cut), unit 1 = relu(1)
            let w0 = m.store.value_mut(l[0].weight); // [in, out] row-major
            w0[0] = 1.0;
            let b0 = m.store.value_mut(l[0].bias);
            b0[0] = -cut;
            b0[1] = 1.0;
            // layer 1: pass both units through
            let h = l[1].out_features;
            let w1 = m.store.value_mut(l[1].weight);
            w1[0] = 1.0;
            w1[h + 1] = 1.0;
            // output
            let w2 = m.store.value_mut(l[2].weight);
            w2[0] = c[mi];
            w2[1] = base[mi];
        }
    }

    #[test]
    fn sampling_concentrates_on_the_task_with_high_disagreement() {
        let mut env = PointEnv::new(5);
        let mut rng = eatc_core::rng_from_seed(3);
        let dim = agent_input_dim(&env);
        assert_eq!(dim, IN);
        let mut v = Vds::new(small(), IN, ACT, &mut rng).expect("valid");
        // the start's x coordinate (input feature 0) of every training task
        let suite = env.spec().suite;
        let mut obs = vec![0.0; 8];
        let xs: Vec<f32> = (0..suite.len(Split::Train))
            .map(|i| {
                env.reset(suite.task(Split::Train, i), &mut rng, &mut obs);
                obs[0]
            })
            .collect();
        let mut sorted = xs.clone();
        sorted.sort_by(f32::total_cmp);
        let top = xs
            .iter()
            .position(|&x| x == sorted[sorted.len() - 1])
            .expect("max");
        let cut = 0.5 * (sorted[sorted.len() - 1] + sorted[sorted.len() - 2]);
        // disagreement ≈ 8.2 on the top task, 0.082 on every other
        let spread = sorted[sorted.len() - 1] - cut;
        assert!(spread > 0.0, "tasks' starts differ: {xs:?}");
        let c = [0.0, 10.0 / spread, -10.0 / spread];
        hand_built(&mut v, cut, &c, &[1.0, 1.1, 0.9]);
        let mut agent = GreedyAgent::default();
        let t = as_teacher(&mut v);
        assert_eq!(
            t.choose_task(&mut env, &mut agent, &mut rng).expect("ok"),
            None,
            "uniform before any training"
        );
        v.updates = 1;
        let trials = 300;
        let mut hits = 0;
        for _ in 0..trials {
            let task = as_teacher(&mut v)
                .choose_task(&mut env, &mut agent, &mut rng)
                .expect("ok")
                .expect("a choice");
            assert!(suite.contains(task));
            hits += (task == suite.task(Split::Train, top)) as usize;
        }
        // uniform would give 1/8; with ≈ 6 copies of the top task among 50
        // candidates its probability is ≈ 6·8.2 / (6·8.2 + 44·0.082) ≈ 0.93
        let f = hits as f32 / trials as f32;
        assert!(f > 0.8, "top task chosen {hits}/{trials}");
        // all disagreements 0 → uniform among candidates
        hand_built(&mut v, cut, &[1.0; 3], &[1.0; 3]);
        let mut seen = std::collections::HashSet::new();
        for _ in 0..100 {
            let task = as_teacher(&mut v)
                .choose_task(&mut env, &mut agent, &mut rng)
                .expect("ok")
                .expect("a choice");
            seen.insert(task);
        }
        assert!(seen.len() >= 6, "uniform over 8 tasks: saw {}", seen.len());
    }

    /// Terminal transitions with reward 1 in the region x ∈ [0, 0.2]^IN.
    fn feed_region(v: &mut Vds, rng: &mut Rng, n: usize) {
        for _ in 0..n {
            let s: Vec<f32> = (0..IN).map(|_| rng.random_range(0.0..0.2)).collect();
            let a: Vec<f32> = (0..ACT).map(|_| rng.random_range(-1.0..1.0)).collect();
            as_teacher(v).observe(&transition(&s, &a, 1.0, &s, true));
        }
    }

    fn region_probe(rng: &mut Rng, rows: usize) -> Vec<f32> {
        (0..rows * (IN + ACT))
            .map(|i| {
                if i % (IN + ACT) < IN {
                    rng.random_range(0.0..0.2)
                } else {
                    rng.random_range(-1.0..1.0)
                }
            })
            .collect()
    }

    #[test]
    fn disagreement_falls_on_a_region_the_ensemble_is_trained_on() {
        let mut rng = eatc_core::rng_from_seed(4);
        let mut v = Vds::new(small(), IN, ACT, &mut rng).expect("valid");
        let probe = region_probe(&mut rng, 64);
        let before: f32 = v.disagreement(&probe, 64).iter().sum::<f32>() / 64.0;
        let stats = as_teacher(&mut v).train(&mut rng).expect("trains");
        assert!(
            stats.0.is_empty(),
            "no update before a minibatch is buffered"
        );
        feed_region(&mut v, &mut rng, 400);
        let mut last = Stats::default();
        for _ in 0..30 {
            last = as_teacher(&mut v).train(&mut rng).expect("trains");
        }
        assert_eq!(v.updates(), 300);
        let after: f32 = v.disagreement(&probe, 64).iter().sum::<f32>() / 64.0;
        assert!(
            after < 0.25 * before,
            "disagreement {before} → {after} ({last:?})"
        );
        assert!(last.get("vds_q_loss").expect("loss") < 0.05, "{last:?}");
    }

    #[test]
    fn drives_the_flat_trainer_as_a_teacher() {
        use eatc_core::testing::{CountingGenerator, MidpointPlanner};
        use eatc_core::trainer::{Trainer, TrainerConfig};
        let env = PointEnv::new(8);
        let mut rng = eatc_core::rng_from_seed(9);
        let v = Vds::new(small(), agent_input_dim(&env), ACT, &mut rng).expect("valid");
        let cfg = TrainerConfig {
            components: crate::Method::Vds.components(),
            episodes_per_task: 2,
            ..TrainerConfig::default()
        };
        let mut tr = Trainer::new(
            env,
            GreedyAgent::default(),
            MidpointPlanner::default(),
            CountingGenerator::default(),
            cfg,
            1,
        )
        .with_teacher(Box::new(v));
        let mut trained = false;
        for _ in 0..12 {
            let report = tr.train_task().expect("trains");
            assert!(tr.env.spec().suite.contains(report.task));
            let c = tr.take_counters();
            trained |= c.agent_stats.get("teacher/vds_q_loss").is_some();
        }
        assert!(trained, "the ensemble trained on the trainer's transitions");
    }

    #[test]
    fn save_load_round_trip() {
        let dir = std::env::temp_dir().join(format!("eatc-vds-roundtrip-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp dir");
        let mut rng = eatc_core::rng_from_seed(6);
        let mut a = Vds::new(small(), IN, ACT, &mut rng).expect("valid");
        feed_region(&mut a, &mut rng, 100);
        let (s0, s1) = ([0.5; IN], [0.6; IN]);
        as_teacher(&mut a).observe(&transition(&s0, &[0.0; ACT], 0.0, &s1, false));
        as_teacher(&mut a).train(&mut rng).expect("trains");
        as_teacher(&mut a).save(&dir).expect("saves");
        let mut other = eatc_core::rng_from_seed(99);
        let mut b = Vds::new(small(), IN, ACT, &mut other).expect("valid");
        let probe = region_probe(&mut rng, 16);
        assert_ne!(a.disagreement(&probe, 16), b.disagreement(&probe, 16));
        as_teacher(&mut b).load(&dir).expect("loads");
        assert_eq!(a.disagreement(&probe, 16), b.disagreement(&probe, 16));
        assert_eq!(a.buffer, b.buffer);
        assert_eq!(a.pending, b.pending);
        assert_eq!(a.updates(), b.updates());
        // training continues identically (weights, targets and Adam restored)
        let (mut ra, mut rb) = (eatc_core::rng_from_seed(7), eatc_core::rng_from_seed(7));
        let sa = as_teacher(&mut a).train(&mut ra).expect("trains");
        let sb = as_teacher(&mut b).train(&mut rb).expect("trains");
        assert_eq!(sa, sb);
        assert_eq!(a.disagreement(&probe, 16), b.disagreement(&probe, 16));
        // a differently shaped ensemble refuses the checkpoint
        let mut wide = Vds::new(
            VdsConfig {
                hidden: vec![32],
                ..small()
            },
            IN,
            ACT,
            &mut other,
        )
        .expect("valid");
        let err = as_teacher(&mut wide).load(&dir).expect_err("mismatch");
        assert!(err.to_string().contains("hidden"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
