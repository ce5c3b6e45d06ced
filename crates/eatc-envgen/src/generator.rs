//! [`AdversarialGenerator`].

use eatc_core::trainer::generator_state_dim;
use eatc_core::{
    ActMode, EnvGenerator, Persist, PersistError, Perturbable, Rng, Space, Stats, TrainError,
};
use eatc_rl::a2c::PolicyKind;
use eatc_rl::{A2c, A2cConfig, RlError};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;

/// Proposals of each kind (policy, probe) the running reward means cover.
const RECENT: usize = 256;

/// Settings of the generator: the A2C learner's (γ_e = 0.9, paper App. B).
///
/// The defaults differ from SB3's A2C where the generator's task needs it
/// (docs/DECISIONS.md, "The environment generator"): one update per executed
/// layer sees only a handful of proposals, and with SB3's rate (7e-4) and
/// entropy bonus (0.01) the 125-way gridworld policy stayed at its maximum
/// entropy for whole runs — domain randomisation, not an adversary. Rate
/// 3e-3, entropy bonus 0.003 and per-update advantage normalisation let it
/// commit to proposals: on a 125-way toy they find the 5 adversarial
/// proposals within 600 updates, where SB3's settings stay at maximum entropy
/// (the test `default_generator_commits_to_adversarial_proposals_where_sb3_settings_do_not`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvGenConfig {
    /// The A2C learner (policy and value MLPs, lr, γ_e, n-step, entropy bonus).
    pub a2c: A2cConfig,
    /// Fraction of training proposals drawn uniformly from the perturbation
    /// space instead of from the policy ("probes", default 0.1). A probe's
    /// outcome is not learned from (A2C is on-policy; the transition before
    /// it is cut as a truncation); it measures what a random perturbation
    /// does to the same agent at the same time, so `probe_advantage` (the
    /// policy's recent mean reward minus the probes') shows whether the
    /// generator is more adversarial than domain randomisation. Its raw
    /// return cannot show that: it falls as the agent gets faster.
    pub probe_rate: f32,
    /// Update only once this many proposals are recorded (default 1: once
    /// per executed layer, whatever it holds). A layer holds 1–8 proposals,
    /// too few for a policy-gradient step on normalised advantages; larger
    /// values pool several layers (and episodes) into one rollout.
    pub min_batch: usize,
    /// Where the environment declares that its discrete perturbation space
    /// factors ([`eatc_core::Perturbable::perturbation_factors`]; the
    /// gridworld's 125 joint moves are a move for each of three obstacles),
    /// learn one categorical per factor instead of one over the joint space
    /// (used by [`AdversarialGenerator::for_env`]). Default `false`: against
    /// the scripted agent of `tests/generator_learning.rs` on the 250
    /// training layouts of a run neither policy is measurably adversarial
    /// (docs/DECISIONS.md, "The environment generator"), so the paper's
    /// single categorical stays the default.
    pub factored: bool,
}

impl EnvGenConfig {
    /// Check the settings; the message names the field and value.
    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.probe_rate) {
            return Err(format!(
                "probe_rate = {} (must be in [0, 1])",
                self.probe_rate
            ));
        }
        if self.min_batch == 0 {
            return Err("min_batch = 0 (at least 1)".into());
        }
        self.a2c.validate().map_err(|e| format!("a2c: {e}"))
    }
}

impl Default for EnvGenConfig {
    fn default() -> Self {
        EnvGenConfig {
            a2c: A2cConfig {
                gamma: 0.9,
                lr: 3e-3,
                ent_coef: 0.003,
                normalize_advantage: true,
                ..A2cConfig::default()
            },
            probe_rate: 0.1,
            min_batch: 1,
            factored: false,
        }
    }
}

/// Constructing a generator failed.
#[derive(Debug, thiserror::Error)]
pub enum EnvGenError {
    /// The A2C learner rejected its config.
    #[error("environment generator: {0}")]
    Learner(#[from] RlError),
    /// The environment's declared factorisation does not match its space.
    #[error(
        "environment generator: perturbation_factors {factors:?} do not factor the \
         perturbation space {space:?} (need Discrete(n^k) for factors (n, k))"
    )]
    Factors {
        /// The declared `(n, k)`.
        factors: (usize, usize),
        /// The perturbation space.
        space: Space,
    },
}

/// The generator's policy for `space`: one categorical per factor where
/// `factors` is given (it must factor the space), else
/// [`PolicyKind::from_space`].
fn policy_kind(space: &Space, factors: Option<(usize, usize)>) -> Result<PolicyKind, EnvGenError> {
    let Some((n, k)) = factors else {
        return Ok(PolicyKind::from_space(space));
    };
    let kind = PolicyKind::Factored { n, factors: k };
    match (space, kind.discrete_actions()) {
        (Space::Discrete(total), Some(joint)) if *total == joint => Ok(kind),
        _ => Err(EnvGenError::Factors {
            factors: (n, k),
            space: space.clone(),
        }),
    }
}

/// A proposal waiting for its outcome: (s_e, b_t).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Pending {
    state: Vec<f32>,
    action: Vec<f32>,
    reward: Option<f32>,
    /// Drawn uniformly, not from the policy: measured, not learned from.
    #[serde(default)]
    probe: bool,
}

/// π_e: A2C over the environment's perturbation space.
#[derive(Debug)]
pub struct AdversarialGenerator {
    a2c: A2c,
    space: Space,
    probe_rate: f32,
    min_batch: usize,
    state_dim: usize,
    pending: Option<Pending>,
    steps: usize,
    return_sum: f32,
    /// The last [`RECENT`] rewards of policy proposals and of probes.
    recent_policy: VecDeque<f32>,
    recent_probe: VecDeque<f32>,
}

impl AdversarialGenerator {
    /// A generator observing `state_dim` values (see
    /// [`eatc_core::trainer::generator_state_dim`]) and acting in `space`.
    pub fn new(
        cfg: EnvGenConfig,
        state_dim: usize,
        space: &Space,
        rng: &mut Rng,
    ) -> Result<Self, EnvGenError> {
        Self::with_policy(cfg, state_dim, space, PolicyKind::from_space(space), rng)
    }

    /// The generator for `env`: its state is
    /// [`eatc_core::trainer::generator_state_dim`] values, its action space
    /// the environment's, and (with [`EnvGenConfig::factored`]) its policy one
    /// categorical per factor where the environment declares
    /// [`Perturbable::perturbation_factors`].
    pub fn for_env<E: Perturbable + ?Sized>(
        cfg: EnvGenConfig,
        env: &E,
        rng: &mut Rng,
    ) -> Result<Self, EnvGenError> {
        let space = env.perturbation_space();
        let factors = env.perturbation_factors().filter(|_| cfg.factored);
        let kind = policy_kind(space, factors)?;
        Self::with_policy(cfg, generator_state_dim(env), space, kind, rng)
    }

    fn with_policy(
        cfg: EnvGenConfig,
        state_dim: usize,
        space: &Space,
        kind: PolicyKind,
        rng: &mut Rng,
    ) -> Result<Self, EnvGenError> {
        let a2c = A2c::new(cfg.a2c, state_dim, kind, rng)?;
        Ok(AdversarialGenerator {
            a2c,
            space: space.clone(),
            probe_rate: cfg.probe_rate,
            min_batch: cfg.min_batch,
            state_dim,
            pending: None,
            steps: 0,
            return_sum: 0.0,
            recent_policy: VecDeque::new(),
            recent_probe: VecDeque::new(),
        })
    }

    /// Mean reward of the recent policy proposals minus that of the recent
    /// probes (`None` until each kind has 32); positive: the policy's
    /// perturbations cost the agent more than random ones.
    pub fn probe_advantage(&self) -> Option<f32> {
        let mean = |v: &VecDeque<f32>| v.iter().sum::<f32>() / v.len() as f32;
        (self.recent_policy.len() >= 32 && self.recent_probe.len() >= 32)
            .then(|| mean(&self.recent_policy) - mean(&self.recent_probe))
    }

    /// The underlying learner.
    pub fn learner(&self) -> &A2c {
        &self.a2c
    }

    /// Hand a finished proposal to the learner; `next` is the following
    /// generator state, or `None` at the end of an episode (terminal).
    /// `cut`: the next proposal is a probe, so the learner's episode is
    /// truncated here (it bootstraps from `next`). A probe itself is only
    /// measured.
    fn flush(&mut self, next: Option<&[f32]>, cut: bool) {
        let Some(p) = self.pending.take() else { return };
        let r = p.reward.unwrap_or(0.0);
        let recent = if p.probe {
            &mut self.recent_probe
        } else {
            &mut self.recent_policy
        };
        if recent.len() == RECENT {
            recent.pop_front();
        }
        recent.push_back(r);
        if p.probe {
            return;
        }
        match next {
            Some(n) => self.a2c.record(&p.state, &p.action, r, n, false, cut),
            None => self
                .a2c
                .record(&p.state, &p.action, r, &p.state, true, false),
        }
        self.steps += 1;
        self.return_sum += r;
    }
}

impl EnvGenerator for AdversarialGenerator {
    fn propose(&mut self, state: &[f32], mode: ActMode, rng: &mut Rng, b: &mut [f32]) {
        assert_eq!(state.len(), self.state_dim, "generator state length");
        // no probes when acting deterministically; no RNG draw at rate 0
        let probe = mode == ActMode::Explore
            && self.probe_rate > 0.0
            && rng.random::<f32>() < self.probe_rate;
        if self.pending.as_ref().is_some_and(|p| p.reward.is_some()) {
            self.flush(Some(state), probe);
        }
        if probe {
            self.space.sample(rng, b);
        } else {
            self.a2c.act(state, mode, rng, b);
        }
        self.pending = Some(Pending {
            state: state.to_vec(),
            action: b.to_vec(),
            reward: None,
            probe,
        });
    }

    fn reward(&mut self, r_e: f32, last: bool) {
        if let Some(p) = self.pending.as_mut() {
            p.reward = Some(r_e);
        }
        if last {
            self.flush(None, false);
        }
    }

    fn train(&mut self, _rng: &mut Rng) -> Result<Stats, TrainError> {
        let mut stats = Stats::default();
        if self.a2c.recorded() < self.min_batch.max(1) {
            return Ok(stats);
        }
        let s = self
            .a2c
            .update()
            .map_err(|e| TrainError::caused_by("envgen", "the A2C update failed", e))?;
        stats.set("policy_loss", s.policy_loss as f64);
        stats.set("value_loss", s.value_loss as f64);
        stats.set("entropy", s.entropy as f64);
        stats.set("steps", self.steps as f64);
        stats.set(
            "mean_reward",
            (self.return_sum / self.steps.max(1) as f32) as f64,
        );
        if let Some(a) = self.probe_advantage() {
            stats.set("probe_advantage", a as f64);
        }
        self.steps = 0;
        self.return_sum = 0.0;
        Ok(stats)
    }
}

#[derive(Debug, Serialize, Deserialize)]
struct Saved {
    state_dim: usize,
    pending: Option<Pending>,
    steps: usize,
    return_sum: f32,
    #[serde(default)]
    recent_policy: VecDeque<f32>,
    #[serde(default)]
    recent_probe: VecDeque<f32>,
}

impl Persist for AdversarialGenerator {
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        // the learner's own RNG slot is unused (the trainer owns the RNG)
        self.a2c
            .save(dir, &eatc_core::rng_from_seed(0))
            .map_err(|e| PersistError::decode(dir, "saving the A2C learner", e))?;
        let saved = Saved {
            state_dim: self.state_dim,
            pending: self.pending.clone(),
            steps: self.steps,
            return_sum: self.return_sum,
            recent_policy: self.recent_policy.clone(),
            recent_probe: self.recent_probe.clone(),
        };
        let path = dir.join("generator.json");
        let text = serde_json::to_string(&saved)
            .map_err(|e| PersistError::decode(&path, "serialising", e))?;
        std::fs::write(&path, text).map_err(|source| PersistError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        let path = dir.join("generator.json");
        let text = std::fs::read_to_string(&path).map_err(|source| PersistError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let saved: Saved = serde_json::from_str(&text)
            .map_err(|e| PersistError::decode(&path, "corrupt checkpoint file", e))?;
        if saved.state_dim != self.state_dim {
            return Err(PersistError::Format {
                path: path.display().to_string(),
                message: format!(
                    "generator state dimension {} != {}",
                    saved.state_dim, self.state_dim
                ),
            });
        }
        let (a2c, _) =
            A2c::load(dir).map_err(|e| PersistError::decode(dir, "loading the A2C learner", e))?;
        self.a2c = a2c;
        self.pending = saved.pending;
        self.steps = saved.steps;
        self.return_sum = saved.return_sum;
        self.recent_policy = saved.recent_policy;
        self.recent_probe = saved.recent_probe;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generator learns to be adversarial: in a toy where the agent fails
    /// its sub-task whenever b > 0 (and succeeds otherwise), the generator's
    /// mean proposal becomes positive.
    #[test]
    fn learns_to_make_the_agent_fail() {
        let mut rng = eatc_core::rng_from_seed(4);
        let cfg = EnvGenConfig {
            a2c: A2cConfig {
                lr: 3e-3,
                ..EnvGenConfig::default().a2c
            },
            ..EnvGenConfig::default()
        };
        let mut eg =
            AdversarialGenerator::new(cfg, 3, &Space::uniform_box(1, -1.0, 1.0), &mut rng).unwrap();
        let mut b = [0.0f32];
        let mean_b = |eg: &mut AdversarialGenerator, rng: &mut Rng| {
            let mut b = [0.0f32];
            eg.propose(&[0.0, 1.0, 0.5], ActMode::Deterministic, rng, &mut b);
            eg.pending = None;
            b[0]
        };
        let before = mean_b(&mut eg, &mut rng);
        for _ in 0..300 {
            for t in 0..4 {
                let s = [rng.random::<f32>(), 1.0, 0.5];
                eg.propose(&s, ActMode::Explore, &mut rng, &mut b);
                let agent_succeeds = b[0] <= 0.0;
                eg.reward(if agent_succeeds { -1.0 } else { 0.0 }, t == 3);
            }
            eg.train(&mut rng).unwrap();
        }
        let after = mean_b(&mut eg, &mut rng);
        assert!(
            after > before + 0.2 && after > 0.1,
            "mean proposal {before} -> {after}"
        );
    }

    /// A 125-way toy like the gridworld's EG action: the agent fails its
    /// sub-task only under the 5 proposals `b < 5`. Per "layer" the
    /// generator makes 4 proposals and then trains once, as in the trainer.
    /// Returns (entropy of the last update, mean r_e of the last 100 layers).
    fn categorical_toy(cfg: EnvGenConfig, layers: usize) -> (f64, f32) {
        let mut rng = eatc_core::rng_from_seed(11);
        let mut eg = AdversarialGenerator::new(cfg, 4, &Space::Discrete(125), &mut rng).unwrap();
        let mut b = [0.0f32];
        let (mut entropy, mut recent) = (f64::NAN, Vec::new());
        for l in 0..layers {
            for t in 0..4 {
                let s = [rng.random::<f32>(), 1.0, 0.5, 0.25];
                eg.propose(&s, ActMode::Explore, &mut rng, &mut b);
                let r = if b[0] < 5.0 { 0.0 } else { -1.0 };
                if l + 100 >= layers {
                    recent.push(r);
                }
                eg.reward(r, t == 3);
            }
            // a layer of probes only records nothing: keep the last entropy
            if let Some(h) = eg.train(&mut rng).unwrap().get("entropy") {
                entropy = h;
            }
        }
        (entropy, recent.iter().sum::<f32>() / recent.len() as f32)
    }

    /// The defaults learn a 125-way adversary within 600 layers (a 150k-step
    /// gridworld run executes about 2,500); with SB3's A2C settings (rate
    /// 7e-4, entropy bonus 0.01, raw advantages) the policy is still at
    /// maximum entropy there — domain randomisation, the defect the defaults
    /// fix.
    #[test]
    fn default_generator_commits_to_adversarial_proposals_where_sb3_settings_do_not() {
        let max = (125f64).ln();
        // the learner's settings alone: no probes
        let cfg = EnvGenConfig {
            probe_rate: 0.0,
            ..EnvGenConfig::default()
        };
        let (h, r) = categorical_toy(cfg, 600);
        assert!(h < 0.5 * max, "entropy {h} of {max}");
        assert!(r > -0.5, "mean r_e {r} (uniform proposals: -0.96)");
        let sb3 = EnvGenConfig {
            a2c: A2cConfig {
                lr: 7e-4,
                ent_coef: 0.01,
                normalize_advantage: false,
                ..EnvGenConfig::default().a2c
            },
            probe_rate: 0.0,
            min_batch: 1,
            factored: false,
        };
        let (h, r) = categorical_toy(sb3, 600);
        assert!(
            h > 0.95 * max && r < -0.85,
            "SB3 settings: entropy {h}, r_e {r}"
        );
    }

    /// Probes measure random perturbations against the same agent: on a
    /// 125-way toy where 60 proposals make the agent fail, the learned
    /// policy's recent rewards beat the probes' (uniform: −0.52), probes
    /// are never learned from, and a rate of 0 draws no probe.
    #[test]
    fn probes_show_the_policy_beats_random_perturbations() {
        let cfg = EnvGenConfig {
            probe_rate: 0.1,
            ..EnvGenConfig::default()
        };
        let mut rng = eatc_core::rng_from_seed(11);
        let mut eg = AdversarialGenerator::new(cfg, 4, &Space::Discrete(125), &mut rng).unwrap();
        let mut b = [0.0f32];
        let (mut proposals, mut learned, mut first) = (0, 0, None);
        for _ in 0..600 {
            for t in 0..4 {
                let s = [rng.random::<f32>(), 1.0, 0.5, 0.25];
                eg.propose(&s, ActMode::Explore, &mut rng, &mut b);
                proposals += 1;
                eg.reward(if b[0] < 60.0 { 0.0 } else { -1.0 }, t == 3);
            }
            let stats = eg.train(&mut rng).unwrap();
            learned += stats.get("steps").unwrap_or(0.0) as usize;
            if first.is_none() {
                first = eg.probe_advantage();
            }
        }
        let probes = proposals - learned;
        assert!(
            (150..330).contains(&probes),
            "{probes} probes in {proposals}"
        );
        let adv = eg.probe_advantage().unwrap();
        assert!(adv > 0.3, "probe advantage {adv} (first {first:?})");

        let mut off = AdversarialGenerator::new(
            EnvGenConfig {
                probe_rate: 0.0,
                ..EnvGenConfig::default()
            },
            4,
            &Space::Discrete(125),
            &mut rng,
        )
        .unwrap();
        for t in 0..40 {
            off.propose(&[0.1, 0.2, 0.3, 0.4], ActMode::Explore, &mut rng, &mut b);
            off.reward(0.0, t == 39);
        }
        assert_eq!(off.train(&mut rng).unwrap().get("steps"), Some(40.0));
        assert!(EnvGenConfig {
            probe_rate: 1.5,
            ..EnvGenConfig::default()
        }
        .validate()
        .is_err());
    }

    #[test]
    fn categorical_generator_for_discrete_spaces() {
        let mut rng = eatc_core::rng_from_seed(1);
        let cfg = EnvGenConfig {
            probe_rate: 0.0,
            ..EnvGenConfig::default()
        };
        let mut eg = AdversarialGenerator::new(cfg, 4, &Space::Discrete(125), &mut rng).unwrap();
        let mut b = [0.0f32];
        for _ in 0..20 {
            eg.propose(&[0.1, 0.2, 0.3, 0.4], ActMode::Explore, &mut rng, &mut b);
            assert!(Space::Discrete(125).contains(&b), "{b:?}");
            eg.reward(0.0, false);
        }
        eg.reward(-1.0, true);
        let s = eg.train(&mut rng).unwrap();
        assert_eq!(s.get("steps"), Some(20.0));
    }

    #[test]
    fn factors_must_factor_the_space() {
        let space = Space::Discrete(125);
        assert_eq!(
            policy_kind(&space, Some((5, 3))).unwrap(),
            PolicyKind::Factored { n: 5, factors: 3 }
        );
        assert_eq!(
            policy_kind(&space, None).unwrap(),
            PolicyKind::Categorical { n: 125 }
        );
        let err = policy_kind(&space, Some((4, 3))).unwrap_err().to_string();
        assert!(err.contains("(4, 3)") && err.contains("125"), "{err}");
        assert!(policy_kind(&Space::uniform_box(2, -1.0, 1.0), Some((5, 3))).is_err());
    }

    #[test]
    fn checkpoint_round_trip() {
        let mut rng = eatc_core::rng_from_seed(2);
        let space = Space::uniform_box(2, -1.0, 1.0);
        let mut eg =
            AdversarialGenerator::new(EnvGenConfig::default(), 3, &space, &mut rng).unwrap();
        let mut b = [0.0f32; 2];
        eg.propose(&[0.0, 0.1, 0.2], ActMode::Explore, &mut rng, &mut b);
        eg.reward(-1.0, true);
        eg.train(&mut rng).unwrap();
        let dir = std::env::temp_dir().join(format!("eatc-envgen-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        eg.save(&dir).unwrap();
        let mut other = AdversarialGenerator::new(
            EnvGenConfig::default(),
            3,
            &space,
            &mut eatc_core::rng_from_seed(9),
        )
        .unwrap();
        other.load(&dir).unwrap();
        let (mut b1, mut b2) = ([0.0f32; 2], [0.0f32; 2]);
        eg.propose(&[0.3, 0.1, 0.2], ActMode::Deterministic, &mut rng, &mut b1);
        other.propose(&[0.3, 0.1, 0.2], ActMode::Deterministic, &mut rng, &mut b2);
        assert_eq!(b1, b2);
        let mut wrong =
            AdversarialGenerator::new(EnvGenConfig::default(), 5, &space, &mut rng).unwrap();
        assert!(
            wrong.load(&dir).is_err(),
            "a mismatched checkpoint is an error"
        );
    }
}
