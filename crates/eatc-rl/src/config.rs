//! Configurations of the learners. Every field documents its default and,
//! where the paper gives one, the paper's value (App. B, Tables 5 and 6).
//! All configs are `serde` structs with `#[serde(default)]`, so a TOML/JSON
//! file only names what it changes, and [`validate`](SacConfig::validate)
//! rejects bad values with the field and value named.

use crate::RlError;
use serde::{Deserialize, Serialize};

/// Serde for an `f32` that may be infinite: finite values are numbers,
/// ±∞ and NaN the strings `"inf"`, `"-inf"` and `"nan"`. JSON has no
/// infinity (`serde_json` writes it as `null`, which no `f32` reads back),
/// so without this a setting such as `critic_huber_delta = inf` made the
/// checkpoint of its run unreadable. Both forms are read: TOML's native
/// `inf` and the strings.
pub(crate) mod extended_float {
    use serde::{de, Deserialize, Deserializer, Serializer};

    /// Write `v`: a number when finite, else its name.
    pub fn serialize<S: Serializer>(v: &f32, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f32(*v)
        } else if v.is_nan() {
            s.serialize_str("nan")
        } else if *v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f32),
        Text(String),
    }

    /// Read a number or one of `inf`, `+inf`, `-inf`, `infinity`, `nan`
    /// (any case).
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Number(v) => Ok(v),
            Repr::Text(t) => match t.to_ascii_lowercase().as_str() {
                "inf" | "+inf" | "infinity" | "+infinity" => Ok(f32::INFINITY),
                "-inf" | "-infinity" => Ok(f32::NEG_INFINITY),
                "nan" => Ok(f32::NAN),
                _ => Err(de::Error::custom(format!(
                    "`{t}` is not a number (a number, or \"inf\")"
                ))),
            },
        }
    }
}

fn check(
    ok: bool,
    field: &'static str,
    value: impl ToString,
    reason: &'static str,
) -> Result<(), RlError> {
    if ok {
        Ok(())
    } else {
        Err(RlError::Config {
            field,
            value: value.to_string(),
            reason,
        })
    }
}

/// The largest replay capacity a config may ask for: 1e8 transitions, 100×
/// the paper's 1e6. Larger values are typos (an extra `000`) that would abort
/// the process on allocation instead of being reported.
pub const MAX_BUFFER_CAPACITY: usize = 100_000_000;

fn check_hidden(hidden: &[usize], field: &'static str) -> Result<(), RlError> {
    check(
        !hidden.is_empty() && hidden.iter().all(|&h| h > 0),
        field,
        format!("{hidden:?}"),
        "at least one hidden layer, every size > 0",
    )
}

/// `critic_target_bound`, when set, is finite and positive.
fn check_target_bound(bound: Option<f32>) -> Result<(), RlError> {
    match bound {
        Some(b) => check(
            b.is_finite() && b > 0.0,
            "critic_target_bound",
            b,
            "must be finite and > 0 (leave it out for no bound)",
        ),
        None => Ok(()),
    }
}

fn check_common(
    lr: f32,
    gamma: f32,
    tau: f32,
    batch: usize,
    capacity: usize,
    utd: usize,
    target_interval: usize,
) -> Result<(), RlError> {
    check(
        lr.is_finite() && lr > 0.0,
        "lr",
        lr,
        "must be finite and > 0",
    )?;
    check(
        (0.0..=1.0).contains(&gamma),
        "gamma",
        gamma,
        "must be in [0, 1]",
    )?;
    check(tau > 0.0 && tau <= 1.0, "tau", tau, "must be in (0, 1]")?;
    check(batch > 0, "batch_size", batch, "must be > 0")?;
    check(capacity > 0, "buffer_capacity", capacity, "must be > 0")?;
    check(
        capacity <= MAX_BUFFER_CAPACITY,
        "buffer_capacity",
        capacity,
        "must be <= 100000000 (1e8 transitions; the paper uses 1e6)",
    )?;
    check(utd > 0, "updates_per_step", utd, "must be > 0")?;
    check(
        target_interval > 0,
        "target_update_interval",
        target_interval,
        "must be > 0",
    )
}

/// How the entropy coefficient α is set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EntropyCoef {
    /// Learn `log α` by gradient descent on `−log α · (log π + H̄)` (Haarnoja
    /// et al. 2018b), starting from `initial` (SB3's and CleanRL's `1.0`).
    Auto {
        /// Initial α.
        initial: f32,
    },
    /// A fixed α.
    Fixed(f32),
}

impl Default for EntropyCoef {
    fn default() -> Self {
        EntropyCoef::Auto { initial: 1.0 }
    }
}

/// Continuous SAC. Defaults = paper Table 5 (the pusher's SAC); see
/// [`SacConfig::sb3`] for Stable-Baselines3's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
    /// Hidden layer sizes of actor and critics. Default `[400, 400]` (Table 5:
    /// 2 layers × 400; SB3: `[256, 256]`).
    pub hidden: Vec<usize>,
    /// Adam learning rate of actor, critics and α. Default `3e-4` (Table 5).
    pub lr: f32,
    /// Discount γ. Default `0.99` (Table 5).
    pub gamma: f32,
    /// Polyak coefficient τ of the target critics. Default `0.005` (Table 5).
    pub tau: f32,
    /// Minibatch size. Default `256` (Table 5).
    pub batch_size: usize,
    /// Replay capacity. Default `1_000_000` (Table 5).
    pub buffer_capacity: usize,
    /// Environment steps of uniformly random actions before the actor is
    /// used and updates start (not in Table 5). Default `1000`; SB3: `100`.
    pub learning_starts: usize,
    /// Gradient steps per environment step (update-to-data ratio). Default `1`
    /// (Table 5).
    pub updates_per_step: usize,
    /// Target update every this many gradient steps. Default `1` (Table 5).
    pub target_update_interval: usize,
    /// Target entropy H̄; `None` = `−dim(A)` (Table 5). Default `None`.
    pub target_entropy: Option<f32>,
    /// Entropy coefficient. Default automatic from α = 1.
    pub entropy_coef: EntropyCoef,
    /// Keep the entropy term `−α log π(ã'|s')` in the critic target (the
    /// soft backup of Haarnoja et al.). `false` backs up `min Q̄` only, so the
    /// Q scale does not grow with α. Default `true` (SB3, Table 5).
    pub backup_entropy: bool,
    /// Lower clamp of the actor's log σ. Default `−20` (SB3).
    pub log_std_min: f32,
    /// Upper clamp of the actor's log σ. Default `2` (SB3).
    pub log_std_max: f32,
    /// Bound B on the critics' soft targets: `y` is clamped to `[−B, B]`,
    /// as [`DiscreteSacConfig::critic_target_bound`] does. A target beyond
    /// the largest return the rewards allow is the critics' own
    /// extrapolation fed back through the bootstrap; the clamp leaves every
    /// target within the bound unchanged (with `backup_entropy` the bound
    /// also caps the entropy bonus while α is large). Default `None` (off):
    /// the bound depends on the reward scale (the `eatc` binary sets 1.05
    /// for the arm, whose scaled returns stay below 1.004).
    pub critic_target_bound: Option<f32>,
    /// Threads of one update: `1` = fully sequential and deterministic; `2`
    /// runs the two critics (and the two actor passes) side by side, on the
    /// calling thread and one helper thread that spins between phases. An
    /// update has two lanes, so values above 2 act as 2. The results do not
    /// depend on this value (each network's GEMMs stay single-threaded).
    /// Default `1`.
    pub threads: usize,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            hidden: vec![400, 400],
            lr: 3e-4,
            gamma: 0.99,
            tau: 0.005,
            batch_size: 256,
            buffer_capacity: 1_000_000,
            learning_starts: 1000,
            updates_per_step: 1,
            target_update_interval: 1,
            target_entropy: None,
            entropy_coef: EntropyCoef::default(),
            backup_entropy: true,
            log_std_min: -20.0,
            log_std_max: 2.0,
            critic_target_bound: None,
            threads: 1,
        }
    }
}

impl SacConfig {
    /// Stable-Baselines3's SAC defaults: `[256, 256]`, lr `3e-4`, batch 256,
    /// buffer 1e6, learning starts 100, one gradient step per env step,
    /// automatic entropy from α = 1, target entropy `−dim(A)`.
    pub fn sb3() -> Self {
        SacConfig {
            hidden: vec![256, 256],
            learning_starts: 100,
            ..Self::default()
        }
    }

    /// Check every field; the error names the field and value.
    pub fn validate(&self) -> Result<(), RlError> {
        check_hidden(&self.hidden, "hidden")?;
        check_common(
            self.lr,
            self.gamma,
            self.tau,
            self.batch_size,
            self.buffer_capacity,
            self.updates_per_step,
            self.target_update_interval,
        )?;
        check(self.threads > 0, "threads", self.threads, "must be >= 1")?;
        check(
            self.batch_size >= 2,
            "batch_size",
            self.batch_size,
            "continuous SAC splits the batch in halves: must be >= 2",
        )?;
        check(
            self.log_std_min < self.log_std_max,
            "log_std_min",
            self.log_std_min,
            "must be < log_std_max",
        )?;
        if let Some(h) = self.target_entropy {
            check(h.is_finite(), "target_entropy", h, "must be finite")?;
        }
        check_target_bound(self.critic_target_bound)?;
        match self.entropy_coef {
            EntropyCoef::Auto { initial: a } | EntropyCoef::Fixed(a) => check(
                a.is_finite() && a > 0.0,
                "entropy_coef",
                a,
                "alpha must be > 0",
            ),
        }
    }
}

/// Discrete SAC (Christodoulou 2019). Defaults = paper Table 6.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiscreteSacConfig {
    /// Hidden layer sizes of the actor and critic MLPs. Default
    /// `[256, 256, 256]` (Table 6). Ignored when a [`GridNetConfig`] is given.
    pub hidden: Vec<usize>,
    /// The grid architecture of App. B (view + inventory encoders) instead of
    /// a plain MLP; `None` = MLP with `hidden`. Default `None`.
    pub grid_net: Option<GridNetConfig>,
    /// Adam learning rate. Default `5e-4` (Table 6).
    pub lr: f32,
    /// Discount γ. Default `0.99` (Table 6).
    pub gamma: f32,
    /// Polyak τ. Default `0.005` (Table 6).
    pub tau: f32,
    /// Minibatch size. Default `256` (Table 6).
    pub batch_size: usize,
    /// Replay capacity. Default `1_000_000` (Table 6).
    pub buffer_capacity: usize,
    /// Random-action steps before learning. Default `1000` (not in Table 6).
    pub learning_starts: usize,
    /// Gradient steps per env step. Default `1` (Table 6).
    pub updates_per_step: usize,
    /// Target update interval. Default `1` (Table 6).
    pub target_update_interval: usize,
    /// Target entropy; `None` = `target_entropy_scale · ln |A|`. Default `None`.
    ///
    /// Table 6 lists `−dim(A)`, copied from the continuous table; for a
    /// categorical policy the entropy is never negative, so a negative target
    /// only ever shrinks α to zero and turns entropy tuning off. We follow
    /// Christodoulou (2019), who targets a fraction of the maximum entropy
    /// `ln |A|`, with CleanRL's fraction 0.89 (Christodoulou's 0.98 keeps the
    /// policy near uniform on small action sets).
    pub target_entropy: Option<f32>,
    /// Fraction of `ln |A|` used when `target_entropy` is `None`. Default `0.89`.
    pub target_entropy_scale: f32,
    /// Entropy coefficient. Default automatic from α = 1.
    pub entropy_coef: EntropyCoef,
    /// Keep the entropy term `−α Σ π log π` in the critic target (the soft
    /// backup of Christodoulou 2019). Default `false`: back up `Σ π min Q̄`
    /// only, so that the Q scale does not grow with α.
    ///
    /// With the soft backup and a terminal sub-goal reward (150 in the
    /// paper), α grows to the scale of the Q differences, the entropy bonus
    /// per step then outweighs reaching the goal (which ends the bonus), the
    /// policy learns to avoid goals and α runs away (to 10³–10⁴ within
    /// 30k–60k steps on the gridworld; `docs/DECISIONS.md`). The actor and α
    /// losses keep the entropy term either way.
    pub backup_entropy: bool,
    /// Threshold δ of the critics' Huber loss: quadratic within δ of the
    /// target, linear beyond, so one large TD error moves a critic no more
    /// than an error of δ does (DQN's loss). `inf` gives Christodoulou's
    /// `½ mean (Q − y)²`. Default `1.0`: with the squared loss and the
    /// paper's terminal sub-goal reward of 150, the critics diverged in 3 of
    /// 8 gridworld runs of 150k steps (`docs/DECISIONS.md`). Written as
    /// the string `"inf"` where the format has no infinity (JSON, the
    /// checkpoint's `meta.json`); read from a number or that string.
    #[serde(with = "extended_float")]
    pub critic_huber_delta: f32,
    /// Bound B on the critics' soft targets: `y` is clamped to `[−B, B]`.
    /// A return of rewards bounded by `r` cannot exceed `r / (1 − γ)`, so a
    /// target beyond that is the critic's own extrapolation fed back; the
    /// clamp leaves every target within the bound unchanged. Default `None`
    /// (off): the bound depends on the reward scale (the `eatc` binary sets
    /// 102 for the gridworld, whose scaled returns stay below 101.4).
    pub critic_target_bound: Option<f32>,
    /// Threads of one update (`1` = sequential; `2` or more = two lanes, as
    /// for [`SacConfig::threads`]); results do not depend on it. Default `1`.
    pub threads: usize,
}

impl Default for DiscreteSacConfig {
    fn default() -> Self {
        DiscreteSacConfig {
            hidden: vec![256, 256, 256],
            grid_net: None,
            lr: 5e-4,
            gamma: 0.99,
            tau: 0.005,
            batch_size: 256,
            buffer_capacity: 1_000_000,
            learning_starts: 1000,
            updates_per_step: 1,
            target_update_interval: 1,
            target_entropy: None,
            target_entropy_scale: 0.89,
            entropy_coef: EntropyCoef::default(),
            backup_entropy: false,
            critic_huber_delta: 1.0,
            critic_target_bound: None,
            threads: 1,
        }
    }
}

impl DiscreteSacConfig {
    /// Check every field; the error names the field and value.
    pub fn validate(&self) -> Result<(), RlError> {
        check_hidden(&self.hidden, "hidden")?;
        if let Some(g) = &self.grid_net {
            g.validate()?;
        }
        check_common(
            self.lr,
            self.gamma,
            self.tau,
            self.batch_size,
            self.buffer_capacity,
            self.updates_per_step,
            self.target_update_interval,
        )?;
        check(self.threads > 0, "threads", self.threads, "must be >= 1")?;
        check(
            self.critic_huber_delta > 0.0,
            "critic_huber_delta",
            self.critic_huber_delta,
            "must be > 0 (inf = squared loss)",
        )?;
        check_target_bound(self.critic_target_bound)?;
        check(
            self.target_entropy_scale.is_finite(),
            "target_entropy_scale",
            self.target_entropy_scale,
            "must be finite",
        )?;
        match self.entropy_coef {
            EntropyCoef::Auto { initial: a } | EntropyCoef::Fixed(a) => check(
                a.is_finite() && a > 0.0,
                "entropy_coef",
                a,
                "alpha must be > 0",
            ),
        }
    }
}

/// The grid network of docs/DESIGN.md §3 / paper App. B: the flat input is split into
/// a *view* part (first `view_dim` features, e.g. the 5·5·C one-hot view)
/// and an *inventory* part (the remaining features: inventory one-hot plus
/// any appended goal features); each goes through its own ReLU MLP, the two
/// codes are concatenated and a head MLP maps them to the output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridNetConfig {
    /// Number of leading input features that form the view. Default `300`
    /// (5·5·12).
    pub view_dim: usize,
    /// View encoder widths. Default `[64, 64, 32]` (App. B).
    pub view_hidden: Vec<usize>,
    /// Inventory encoder widths. Default `[16, 16, 16]` (App. B).
    pub inventory_hidden: Vec<usize>,
    /// Hidden widths of the head before its output layer. Default `[16]`
    /// (App. B: head `(16, |A|)`).
    pub head_hidden: Vec<usize>,
}

impl Default for GridNetConfig {
    fn default() -> Self {
        GridNetConfig {
            view_dim: 300,
            view_hidden: vec![64, 64, 32],
            inventory_hidden: vec![16, 16, 16],
            head_hidden: vec![16],
        }
    }
}

impl GridNetConfig {
    /// Check the sizes.
    pub fn validate(&self) -> Result<(), RlError> {
        check(
            self.view_dim > 0,
            "grid_net.view_dim",
            self.view_dim,
            "must be > 0",
        )?;
        check(
            !self.view_hidden.is_empty() && !self.inventory_hidden.is_empty(),
            "grid_net.view_hidden",
            format!("{:?}/{:?}", self.view_hidden, self.inventory_hidden),
            "both encoders need at least one layer",
        )?;
        check_hidden(&self.view_hidden, "grid_net.view_hidden")?;
        check_hidden(&self.inventory_hidden, "grid_net.inventory_hidden")?;
        check_hidden(&self.head_hidden, "grid_net.head_hidden")
    }
}

/// A2C (Mnih et al. 2016) for the environment generator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct A2cConfig {
    /// Hidden sizes of the policy and value MLPs. Default `[64, 64]` (SB3).
    pub hidden: Vec<usize>,
    /// The grid architecture for policy and value instead of an MLP. Default `None`.
    pub grid_net: Option<GridNetConfig>,
    /// Adam learning rate. Default `7e-4` (SB3's A2C rate; SB3 uses RMSprop).
    pub lr: f32,
    /// Discount γ_e. Default `0.9` (docs/DESIGN.md §3).
    pub gamma: f32,
    /// n of the n-step returns. Default `5` (SB3's `n_steps`).
    pub n_steps: usize,
    /// Entropy bonus coefficient. Default `0.01`.
    pub ent_coef: f32,
    /// Value loss coefficient. Default `0.5` (SB3).
    pub vf_coef: f32,
    /// Global gradient-norm clip; `None` = off. Default `Some(0.5)` (SB3).
    pub max_grad_norm: Option<f32>,
    /// Initial log σ of the Gaussian policy (state-independent, learned).
    /// Default `0.0` (SB3).
    pub log_std_init: f32,
    /// Normalise advantages per update. Default `false` (SB3's A2C).
    pub normalize_advantage: bool,
    /// Factor on the policy network's output layer (weights and bias) after
    /// PyTorch's default initialisation. Default `1.0` (unchanged). SB3
    /// initialises its action head with gain 0.01 so that an untrained
    /// Gaussian policy's mean is ≈ 0 in every state and an untrained
    /// categorical one is ≈ uniform; at 1.0 the untrained mean is a
    /// seed-dependent offset of a few tenths per action component, the same
    /// in most states, which a generator applying several proposals in a row
    /// turns into a systematic drift (docs/DECISIONS.md "The generator's
    /// initial proposals", where 0.01 on the pusher is measured).
    pub policy_init_scale: f32,
}

impl Default for A2cConfig {
    fn default() -> Self {
        A2cConfig {
            hidden: vec![64, 64],
            grid_net: None,
            lr: 7e-4,
            gamma: 0.9,
            n_steps: 5,
            ent_coef: 0.01,
            vf_coef: 0.5,
            max_grad_norm: Some(0.5),
            log_std_init: 0.0,
            normalize_advantage: false,
            policy_init_scale: 1.0,
        }
    }
}

impl A2cConfig {
    /// Check every field; the error names the field and value.
    pub fn validate(&self) -> Result<(), RlError> {
        check_hidden(&self.hidden, "hidden")?;
        if let Some(g) = &self.grid_net {
            g.validate()?;
        }
        check(
            self.lr.is_finite() && self.lr > 0.0,
            "lr",
            self.lr,
            "must be finite and > 0",
        )?;
        check(
            (0.0..=1.0).contains(&self.gamma),
            "gamma",
            self.gamma,
            "must be in [0, 1]",
        )?;
        check(self.n_steps > 0, "n_steps", self.n_steps, "must be > 0")?;
        check(
            self.ent_coef.is_finite(),
            "ent_coef",
            self.ent_coef,
            "must be finite",
        )?;
        check(
            self.vf_coef.is_finite() && self.vf_coef >= 0.0,
            "vf_coef",
            self.vf_coef,
            "must be >= 0",
        )?;
        if let Some(m) = self.max_grad_norm {
            check(m > 0.0, "max_grad_norm", m, "must be > 0")?;
        }
        check(
            self.log_std_init.is_finite(),
            "log_std_init",
            self.log_std_init,
            "must be finite",
        )?;
        check(
            self.policy_init_scale.is_finite() && (0.0..=1.0).contains(&self.policy_init_scale),
            "policy_init_scale",
            self.policy_init_scale,
            "must be in [0, 1]",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers_tables() {
        let c = SacConfig::default();
        assert_eq!(c.hidden, vec![400, 400]);
        assert_eq!(
            (c.lr, c.gamma, c.tau, c.batch_size),
            (3e-4, 0.99, 0.005, 256)
        );
        assert_eq!(c.buffer_capacity, 1_000_000);
        let d = DiscreteSacConfig::default();
        assert_eq!(d.hidden, vec![256, 256, 256]);
        assert_eq!(d.lr, 5e-4);
        c.validate().unwrap();
        d.validate().unwrap();
        A2cConfig::default().validate().unwrap();
    }

    #[test]
    fn partial_json_fills_defaults_and_bad_values_are_named() {
        let c: SacConfig = serde_json::from_str(r#"{"lr": 0.001, "hidden": [64]}"#).unwrap();
        assert_eq!(c.lr, 1e-3);
        assert_eq!(c.batch_size, 256);
        let bad = SacConfig {
            gamma: 1.5,
            ..SacConfig::default()
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("gamma") && e.contains("1.5"), "{e}");
        assert!(serde_json::from_str::<SacConfig>(r#"{"lrr": 1}"#).is_err());
    }

    #[test]
    fn an_infinite_huber_threshold_survives_json_and_toml() {
        let inf = DiscreteSacConfig {
            critic_huber_delta: f32::INFINITY,
            ..DiscreteSacConfig::default()
        };
        let json = serde_json::to_string(&inf).unwrap();
        assert!(json.contains(r#""critic_huber_delta":"inf""#), "{json}");
        assert_eq!(
            serde_json::from_str::<DiscreteSacConfig>(&json).unwrap(),
            inf
        );
        let text = toml::to_string(&inf).unwrap();
        assert_eq!(toml::from_str::<DiscreteSacConfig>(&text).unwrap(), inf);
        let native: DiscreteSacConfig = toml::from_str("critic_huber_delta = inf").unwrap();
        assert_eq!(native.critic_huber_delta, f32::INFINITY);
        let finite: DiscreteSacConfig =
            serde_json::from_str(r#"{"critic_huber_delta": 2.5}"#).unwrap();
        assert_eq!(finite.critic_huber_delta, 2.5);
        let e = serde_json::from_str::<DiscreteSacConfig>(r#"{"critic_huber_delta": "big"}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("big"), "{e}");
    }

    #[test]
    fn a_replay_capacity_that_cannot_be_allocated_is_an_error() {
        let huge = 1_000_000_000_000;
        let c = SacConfig {
            buffer_capacity: huge,
            ..SacConfig::default()
        };
        let d = DiscreteSacConfig {
            buffer_capacity: huge,
            ..DiscreteSacConfig::default()
        };
        for e in [c.validate().unwrap_err(), d.validate().unwrap_err()] {
            let e = e.to_string();
            assert!(
                e.contains("buffer_capacity") && e.contains("1000000000000"),
                "{e}"
            );
        }
    }
}
