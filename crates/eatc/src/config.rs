//! The run configuration: every component's typed config in one serde
//! structure with the paper's defaults, presets, a TOML file and `--set`
//! overrides on top (see [`crate::overrides`]).

use anyhow::{bail, Result};
use eatc_arm::ArmConfig;
use eatc_baselines::alp_gmm::AlpGmmConfig;
use eatc_baselines::ecological::EcologicalConfig;
use eatc_baselines::hrl::HrlConfig;
use eatc_baselines::poet::PoetConfig;
use eatc_baselines::vds::VdsConfig;
use eatc_baselines::Method;
use eatc_core::trainer::{GoalSlots, TrainerConfig};
use eatc_envgen::EnvGenConfig;
use eatc_gridworld::GridConfig;
use eatc_planner::{PlannerCharge, PlannerConfig};
use eatc_pusher::PusherConfig;
use eatc_rl::{DiscreteSacConfig, GridNetConfig, SacConfig};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Size presets (docs/DESIGN.md §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Seconds: used by tests.
    Smoke,
    /// Minutes on 2 cores: the README's main command and docs/RESULTS.md.
    Small,
    /// The small learners for 1M environment steps, evaluated every 50k steps
    /// on 100 tasks per split (about 20 minutes a run on one core): the
    /// preset of the Table 2 comparison in docs/RESULTS.md.
    Medium,
    /// The paper's budgets and network sizes (hours to days; for a cluster).
    Paper,
}

impl Preset {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Smoke => "smoke",
            Preset::Small => "small",
            Preset::Medium => "medium",
            Preset::Paper => "paper",
        }
    }
}

/// Everything a run needs, written resolved into the run folder as
/// `config.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// What and how long to run.
    pub run: RunSection,
    /// The method and the EAT-C trainer (Alg. 3–5).
    pub trainer: TrainerSection,
    /// Continuous SAC (pusher, arm; paper Table 5).
    pub sac: SacConfig,
    /// Discrete SAC (gridworld; paper Table 6).
    pub discrete_sac: DiscreteSacConfig,
    /// The path planner.
    pub planner: PlannerConfig,
    /// The environment generator (A2C).
    pub envgen: EnvGenConfig,
    /// Gridworld environments.
    pub gridworld: GridConfig,
    /// 2D pusher.
    pub pusher: PusherConfig,
    /// 7-DoF arm.
    pub arm: ArmConfig,
    /// ALP-GMM (`--method alp-gmm`, `alp-gmm-all`).
    pub alp_gmm: AlpGmmConfig,
    /// Ecological RL (`--method ecological`).
    pub ecological: EcologicalConfig,
    /// POET (`--method poet`) and its mutation (`--method eatc-eg-poet`).
    pub poet: PoetConfig,
    /// Hierarchical RL (`--method hrl`; the high level uses `[sac]`).
    pub hrl: HrlConfig,
    /// Value-disagreement curriculum (`--method vds`).
    pub vds: VdsConfig,
}

/// The `[trainer]` table: `method = "…"` (a name of [`Method::ALL`]) and,
/// under every other key, the trainer's settings ([`TrainerConfig`]). The
/// method decides the trainer's components, so they are not keys of the
/// table: the settings always carry the method's
/// ([`Method::components`]; [`TrainerSection::set_method`] sets both). Reads
/// as the settings (`cfg.trainer.depth`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrainerSection {
    method: Method,
    settings: TrainerConfig,
}

impl TrainerSection {
    /// `settings` run as `method` (their components become the method's).
    pub fn new(method: Method, settings: TrainerConfig) -> Self {
        let mut s = TrainerSection { method, settings };
        s.set_method(method);
        s
    }

    /// The method (`trainer.method`).
    pub fn method(&self) -> Method {
        self.method
    }

    /// Switch to `method`, and the trainer to its components.
    pub fn set_method(&mut self, method: Method) {
        self.method = method;
        self.settings.components = method.components();
    }

    /// The trainer's config: the settings with the method's components.
    pub fn config(&self) -> &TrainerConfig {
        &self.settings
    }
}

impl std::ops::Deref for TrainerSection {
    type Target = TrainerConfig;
    fn deref(&self) -> &TrainerConfig {
        &self.settings
    }
}

/// Writes the settings; their `components` belong to the method and are set
/// with [`TrainerSection::set_method`].
impl std::ops::DerefMut for TrainerSection {
    fn deref_mut(&mut self) -> &mut TrainerConfig {
        &mut self.settings
    }
}

impl Serialize for TrainerSection {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        /// `method` first, then the settings' keys in their order.
        #[derive(Serialize)]
        struct Table<'a> {
            method: Method,
            #[serde(flatten)]
            settings: &'a TrainerConfig,
        }
        Table {
            method: self.method,
            settings: &self.settings,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for TrainerSection {
    /// `method` by its name (an unknown one is an error listing the known
    /// names); every other key straight into [`TrainerConfig`], whose
    /// `deny_unknown_fields` names a stray key (a TOML error points at the
    /// key or value, as for any other section). A missing key has its
    /// default (`method`: `eatc`).
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::value::MapAccessDeserializer;
        use serde::de::{DeserializeSeed, Error, IntoDeserializer, MapAccess, Visitor};

        /// A method name, parsed inside the value so that a TOML error
        /// points at it.
        struct Name(Method);
        impl<'de> Deserialize<'de> for Name {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = String::deserialize(d)?;
                s.parse()
                    .map(Name)
                    .map_err(|e| D::Error::custom(format!("trainer.method: {e}")))
            }
        }

        /// A key of the table: `method`, which hands the settings' key seed
        /// back unused, or a key of the settings, read by their seed inside
        /// the key (so that an unknown one is reported at the key).
        enum Key<K, V> {
            Method(K),
            Setting(V),
        }
        struct KeySeed<K>(K);
        impl<'de, K: DeserializeSeed<'de>> DeserializeSeed<'de> for KeySeed<K> {
            type Value = Key<K, K::Value>;
            fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
                let key = String::deserialize(d)?;
                if key == "method" {
                    return Ok(Key::Method(self.0));
                }
                // the settings reject only unknown keys here
                self.0
                    .deserialize(key.into_deserializer())
                    .map(Key::Setting)
                    .map_err(|e: D::Error| {
                        D::Error::custom(format!("{}, or `method`", e.to_string().trim_end()))
                    })
            }
        }

        /// The table without `method`, which it stores on the way.
        struct Settings<'a, M> {
            map: M,
            method: &'a mut Option<Method>,
        }
        impl<'de, M: MapAccess<'de>> MapAccess<'de> for Settings<'_, M> {
            type Error = M::Error;
            fn next_key_seed<K: DeserializeSeed<'de>>(
                &mut self,
                mut seed: K,
            ) -> Result<Option<K::Value>, M::Error> {
                loop {
                    match self.map.next_key_seed(KeySeed(seed))? {
                        None => return Ok(None),
                        Some(Key::Setting(key)) => return Ok(Some(key)),
                        Some(Key::Method(unused)) => {
                            *self.method = Some(self.map.next_value::<Name>()?.0);
                            seed = unused;
                        }
                    }
                }
            }
            fn next_value_seed<V: DeserializeSeed<'de>>(
                &mut self,
                seed: V,
            ) -> Result<V::Value, M::Error> {
                self.map.next_value_seed(seed)
            }
        }

        struct Table;
        impl<'de> Visitor<'de> for Table {
            type Value = TrainerSection;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("the [trainer] table")
            }
            fn visit_map<M: MapAccess<'de>>(self, map: M) -> Result<TrainerSection, M::Error> {
                let mut method = None;
                let settings = TrainerConfig::deserialize(MapAccessDeserializer::new(Settings {
                    map,
                    method: &mut method,
                }))?;
                Ok(TrainerSection::new(method.unwrap_or_default(), settings))
            }
        }

        d.deserialize_map(Table)
    }
}

/// Identity of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// Registered environment name.
    pub env: String,
    /// Preset the config was built from.
    pub preset: Preset,
    /// The run's seed: drives every RNG (the environment suite's seed is the
    /// environment section's own `seed`).
    pub seed: u64,
    /// Threads for the learners (1 = deterministic).
    pub threads: usize,
}

impl Default for RunSection {
    fn default() -> Self {
        RunSection {
            env: "gridworld-hunting".into(),
            preset: Preset::Paper,
            seed: 0,
            threads: 1,
        }
    }
}

/// The continuous SAC's target entropy on the pusher (`sac.target_entropy`;
/// Table 5's −dim(A) = −6 elsewhere). At −6 the policy's action noise fell to
/// σ ≈ 0.1 within 30k steps and the robot stopped exploring; flat SAC at
/// 300k steps, 4 seeds, with this and [`PUSHER_EXPLORATION_SCALE`]: 4.2 %
/// success on new environments and 41 % key steps, against 0 % and 22–27 %
/// with the paper's values (docs/DECISIONS.md, docs/RESULTS.md).
pub const PUSHER_TARGET_ENTROPY: f32 = 0.0;

/// The pusher's shaping scale (`pusher.exploration_scale`), for every method,
/// where the pusher crate keeps the paper's 0.3 of EAT-C, ALP-GMM and POET.
/// At 0.3 the potential-based term pays ≈ 2 for a whole push against 150 at
/// the goal and flat SAC closed 2–7 % of the object's distance to the goal
/// after the key step; at 8 (the paper's value for hierarchical RL, value
/// disagreement and Ecological RL) 10–36 %, but no method left the floor in
/// 1M steps: the policies' mean actions stood still behind the object after
/// the key step. At 24 flat SAC reached 3.3 / 50.0 / 16.7 % success on new
/// environments at 300k steps (seeds 0–2), where at 8 its three seeds never
/// passed 6.7 % in 1M (docs/DECISIONS.md "Pusher exploration").
pub const PUSHER_EXPLORATION_SCALE: f32 = 24.0;

/// The pusher planner's initial log σ (`planner.init_log_std`; −1.5
/// elsewhere): with the default noise a sub-goal lands centimetres off the
/// planner's mean, and on the pusher that noise alone cost half of the push
/// the bisecting reach tree keeps (no-eg, 1M steps: 18.7 % over the last five
/// evaluations against 36.0 with almost no noise; docs/DECISIONS.md "The
/// pusher's curriculum defaults").
pub const PUSHER_PLANNER_INIT_LOG_STD: f32 = -4.0;

/// The gridworld agent's bound on its critics' soft targets
/// (`discrete_sac.critic_target_bound`): the largest return of the scaled
/// rewards, 1.014 / (1 − 0.99), rounded up.
pub const GRID_CRITIC_TARGET_BOUND: f32 = 102.0;

/// The arm agent's bound on its critics' soft targets
/// (`sac.critic_target_bound`): the largest return of the arm's scaled
/// rewards ([`RunConfig::arm_return_bound`], 1.0033 with the defaults),
/// rounded up. Reaching the goal (or a sub-goal) pays 150 and ends the
/// sub-task, so no return exceeds the reaching step's reward; a critic above
/// it overestimates. Without the bound two of six planner runs of Table 1
/// at the medium preset collapsed in their last 150k steps with batch-mean
/// Q rising to 2–4 (docs/RESULTS.md).
pub const ARM_CRITIC_TARGET_BOUND: f32 = 1.05;

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            run: RunSection::default(),
            trainer: TrainerSection::default(),
            sac: SacConfig::default(),
            discrete_sac: DiscreteSacConfig {
                // the view encoder reads the gridworld's egocentric one-hot
                // view; the rest of the input goes to the inventory encoder
                grid_net: Some(GridNetConfig {
                    view_dim: eatc_gridworld::VIEW_LEN,
                    ..GridNetConfig::default()
                }),
                // a gridworld step pays at most 150 (a layer-0 sub-goal) + 2
                // (a scavenging key step) + 0.08 (exploration at scale 8),
                // 1.014 after the trainer's 1/150 scaling, so with gamma =
                // 0.99 no true return exceeds 101.4: a target
                // beyond 102 is the critics' own extrapolation, which without
                // the bound diverged in four of eight EAT-C runs at the
                // medium preset (docs/DECISIONS.md, docs/RESULTS.md)
                critic_target_bound: Some(GRID_CRITIC_TARGET_BOUND),
                ..DiscreteSacConfig::default()
            },
            planner: PlannerConfig::default(),
            envgen: EnvGenConfig::default(),
            gridworld: GridConfig::default(),
            pusher: PusherConfig::default(),
            arm: ArmConfig::default(),
            alp_gmm: AlpGmmConfig::default(),
            ecological: EcologicalConfig::default(),
            poet: PoetConfig::default(),
            hrl: HrlConfig::default(),
            vds: VdsConfig::default(),
        }
    }
}

impl RunConfig {
    /// The defaults with `preset` applied for environment `env` (a
    /// registered name): as [`RunConfig::preset`]; the paper preset gives
    /// the gridworld tasks the paper's 10M steps (App. B) instead of 1M, and
    /// the arm stores 4 hindsight relabels per transition (flat SAC at the
    /// small preset: 0% held-out success in 60k steps without, 5% and 18% on
    /// seeds 0 and 1 with them; docs/DECISIONS.md), and the pusher explores
    /// more: SAC's target entropy [`PUSHER_TARGET_ENTROPY`] and the shaping
    /// scale [`PUSHER_EXPLORATION_SCALE`]. The pusher's curriculum keeps
    /// the planner's tree to the reach phase (the push pursued as its
    /// target), lets the generator perturb the push phase only, runs no
    /// REACH retries, and uses the guarded planner with the balanced charge
    /// and [`PUSHER_PLANNER_INIT_LOG_STD`]: docs/DECISIONS.md "The pusher's
    /// curriculum defaults".
    pub fn preset_for_env(preset: Preset, env: &str) -> Self {
        let mut c = RunConfig::preset(preset);
        c.run.env = env.to_string();
        if preset == Preset::Paper && env.starts_with("gridworld") {
            c.trainer.total_env_steps = 10_000_000;
        }
        if env == "arm" {
            c.trainer.hindsight = 4;
            c.sac.critic_target_bound = Some(ARM_CRITIC_TARGET_BOUND);
        }
        if env == "pusher" {
            c.sac.target_entropy = Some(PUSHER_TARGET_ENTROPY);
            c.pusher.exploration_scale = PUSHER_EXPLORATION_SCALE;
            c.trainer.subgoal_phases = Some(vec![0]);
            c.trainer.generator_phases = Some(vec![1]);
            c.trainer.max_replans = 0;
            c.planner.guard = true;
            c.planner.charge = PlannerCharge::Balanced;
            c.planner.init_log_std = PUSHER_PLANNER_INIT_LOG_STD;
        }
        c
    }

    /// The defaults with `preset` applied.
    pub fn preset(preset: Preset) -> Self {
        let mut c = RunConfig::default();
        c.run.preset = preset;
        let t = &mut c.trainer;
        match preset {
            Preset::Paper => {
                t.total_env_steps = 1_000_000;
                t.eval_every = 20_000;
                t.eval_tasks = 30;
                t.checkpoint_every = 50_000;
            }
            Preset::Medium => {
                t.total_env_steps = 1_000_000;
                t.eval_every = 50_000;
                t.eval_tasks = 100;
                t.checkpoint_every = 50_000;
                t.depth = 2;
                c.shrink_learners(128, 128, 500, 500_000, 64);
            }
            Preset::Small => {
                t.total_env_steps = 30_000;
                t.eval_every = 3_000;
                t.eval_tasks = 20;
                t.checkpoint_every = 10_000;
                t.depth = 2;
                c.shrink_learners(128, 128, 500, 100_000, 64);
            }
            Preset::Smoke => {
                t.total_env_steps = 1_200;
                t.eval_every = 400;
                t.eval_tasks = 3;
                t.checkpoint_every = 400;
                t.log_every = 100;
                t.depth = 2;
                t.episodes_per_task = 2;
                c.shrink_learners(32, 32, 100, 5_000, 16);
                c.planner.cost_min_data = 16;
            }
        }
        c
    }

    /// Smaller learners for the short presets: continuous-SAC hidden width
    /// (two layers), SAC minibatch, warm-up and replay capacity (both SACs),
    /// and the planner's and generator's hidden width (two layers). The
    /// discrete agent keeps the paper's grid network.
    fn shrink_learners(
        &mut self,
        sac_width: usize,
        batch: usize,
        warmup: usize,
        buffer: usize,
        aux_width: usize,
    ) {
        self.sac.hidden = vec![sac_width; 2];
        self.sac.batch_size = batch;
        self.sac.learning_starts = warmup;
        self.sac.buffer_capacity = buffer;
        self.discrete_sac.batch_size = batch;
        self.discrete_sac.learning_starts = warmup;
        self.discrete_sac.buffer_capacity = buffer;
        self.planner.hidden = vec![aux_width; 2];
        self.envgen.a2c.hidden = vec![aux_width; 2];
    }

    /// The largest discounted return of the arm's rewards after the
    /// trainer's `reward_scale` (without the entropy bonus). A success or a
    /// reached sub-goal pays `max(success_reward, 150)` and ends the
    /// sub-task. The goal-distance shaping is potential-based: its
    /// discounted sum from a state at distance d is at most
    /// `scale · d / unit`, and reaching the goal from there takes at least
    /// `d / (max_ee_speed · dt)` steps, so the return is largest one step
    /// from the goal: the terminal reward plus one step of shaping progress.
    /// The speed-only exploration term (off by default) adds at most
    /// `0.01 · exploration_scale` a step, bounded by its geometric sum.
    /// (In the joint-velocity action mode the end effector's speed is not
    /// capped by `max_ee_speed`, and this is an estimate.)
    pub fn arm_return_bound(&self) -> f64 {
        let a = &self.arm;
        let terminal = a.success_reward.max(150.0);
        let step =
            a.goal_shaping_scale.abs() * a.max_ee_speed * a.control_period / a.goal_shaping_unit;
        let explore = 0.01 * a.exploration_scale.abs() / (1.0 - f64::from(self.sac.gamma));
        (terminal + step + explore) * f64::from(self.trainer.reward_scale)
    }

    /// Set the thread count of every learner.
    pub fn set_threads(&mut self, threads: usize) {
        self.run.threads = threads;
        self.sac.threads = threads;
        self.discrete_sac.threads = threads;
    }

    /// Check every section before anything is built or written: the
    /// trainer, every learner, every simulator and every method's config
    /// (not only those the run uses, so a typo in an unused section is found
    /// too); the error names the section, key and value.
    pub fn validate(&self) -> Result<()> {
        if let Err(e) = self.trainer.validate() {
            bail!("{e}");
        }
        let sections: [(&str, Result<(), String>); 12] = [
            ("sac", self.sac.validate().map_err(|e| e.to_string())),
            (
                "discrete_sac",
                self.discrete_sac.validate().map_err(|e| e.to_string()),
            ),
            (
                "planner",
                self.planner.validate().map_err(|e| e.to_string()),
            ),
            ("envgen", self.envgen.validate()),
            (
                "gridworld",
                self.gridworld.validate().map_err(|e| e.to_string()),
            ),
            ("pusher", self.pusher.validate().map_err(|e| e.to_string())),
            ("arm", self.arm.validate().map_err(|e| e.to_string())),
            ("alp_gmm", self.alp_gmm.validate()),
            ("ecological", self.ecological.validate()),
            ("poet", self.poet.validate()),
            ("hrl", self.hrl.validate()),
            ("vds", self.vds.validate()),
        ];
        for (section, check) in sections {
            if let Err(e) = check {
                // most component messages name the field without its section
                if e.contains(&format!("{section}.")) {
                    bail!("{e}");
                }
                bail!("[{section}]: {e}");
            }
        }
        if self.run.threads == 0 {
            bail!("run.threads = 0 (at least 1)");
        }
        let method = self.trainer.method();
        if self.trainer.goal_slots != GoalSlots::Shared && method.own_protocol() {
            bail!(
                "trainer.goal_slots = \"{}\": method `{method}` builds its agents' inputs \
                 itself, with one goal slot (use \"shared\")",
                self.trainer.goal_slots.name()
            );
        }
        if self.trainer.target_flag && method.own_protocol() {
            bail!(
                "trainer.target_flag = true: method `{method}` builds its agents' inputs \
                 itself, without the flag (use false)"
            );
        }
        if let (true, Some(b)) = (self.run.env == "arm", self.sac.critic_target_bound) {
            let need = self.arm_return_bound();
            if f64::from(b) < need {
                bail!(
                    "sac.critic_target_bound = {b} is below the largest return of the arm's \
                     scaled rewards ({need:.4}, from arm.success_reward, the shaping and \
                     trainer.reward_scale): raise it (a very large value switches it off)"
                );
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// `config.toml` records the grid network's view width the agent is built
    /// with (it used to say 300 while the wiring used 325).
    #[test]
    fn recorded_grid_view_width_is_the_gridworld_view() {
        for &preset in <Preset as clap::ValueEnum>::value_variants() {
            let c = RunConfig::preset_for_env(preset, "gridworld-salad");
            let g = c.discrete_sac.grid_net.expect("the grid network");
            assert_eq!(g.view_dim, eatc_gridworld::VIEW_LEN, "{preset:?}");
        }
    }

    /// Every preset bounds the gridworld critics' targets (without the bound
    /// half of the medium-preset EAT-C runs diverged), and the bound is above
    /// the largest true return of the scaled rewards.
    #[test]
    fn every_preset_bounds_the_grid_critics_targets() {
        for &preset in <Preset as clap::ValueEnum>::value_variants() {
            let c = RunConfig::preset_for_env(preset, "gridworld-scavenging");
            let b = c.discrete_sac.critic_target_bound;
            assert_eq!(b, Some(GRID_CRITIC_TARGET_BOUND), "{preset:?}");
            // the largest step reward: a layer-0 sub-goal, a scavenging key
            // step and an exploration bonus at scale 8
            let max_reward = (150.0 + 2.0 + 0.08) * c.trainer.config().reward_scale;
            let max_return = max_reward / (1.0 - c.discrete_sac.gamma);
            assert!(b.unwrap() >= max_return, "{preset:?}: {b:?} < {max_return}");
        }
    }

    /// Every preset bounds the arm critics' targets (without the bound two
    /// of six planner runs of Table 1 collapsed late with the critics
    /// overestimating), the bound is above the largest return of the scaled
    /// rewards, and a config whose rewards outgrow it is refused by name.
    #[test]
    fn every_preset_bounds_the_arm_critics_targets() {
        for &preset in <Preset as clap::ValueEnum>::value_variants() {
            let c = RunConfig::preset_for_env(preset, "arm");
            assert_eq!(
                c.sac.critic_target_bound,
                Some(ARM_CRITIC_TARGET_BOUND),
                "{preset:?}"
            );
            let need = c.arm_return_bound();
            assert!((need - 150.5 / 150.0).abs() < 1e-6, "{need}");
            assert!(f64::from(ARM_CRITIC_TARGET_BOUND) >= need);
            c.validate().unwrap();
            let pusher = RunConfig::preset_for_env(preset, "pusher");
            assert_eq!(pusher.sac.critic_target_bound, None, "{preset:?}");
        }
        let mut c = RunConfig::preset_for_env(Preset::Medium, "arm");
        c.arm.success_reward = 300.0;
        let e = format!("{:#}", c.validate().unwrap_err());
        assert!(e.contains("sac.critic_target_bound = 1.05"), "{e}");
        assert!(e.contains("arm.success_reward"), "{e}");
        c.sac.critic_target_bound = Some(2.1);
        c.validate().unwrap();
    }

    #[test]
    fn per_phase_goal_slots_and_the_target_flag_are_refused_for_the_methods_with_their_own_inputs()
    {
        type Set = fn(&mut RunConfig);
        let settings: [(&str, Set); 2] = [
            ("trainer.goal_slots = \"per-phase\"", |c| {
                c.trainer.goal_slots = GoalSlots::PerPhase
            }),
            ("trainer.target_flag = true", |c| {
                c.trainer.target_flag = true
            }),
        ];
        for method in Method::ALL {
            for (setting, set) in settings {
                let mut c = RunConfig::preset_for_env(Preset::Small, "pusher");
                c.trainer.set_method(method);
                set(&mut c);
                match (method.own_protocol(), c.validate()) {
                    (false, Ok(())) => {}
                    (true, Err(e)) => {
                        let e = format!("{e:#}");
                        assert!(e.contains(setting), "{e}");
                        assert!(e.contains(method.name()), "{e}");
                    }
                    (own, r) => panic!("{method}, {setting}: own protocol {own}, validate {r:?}"),
                }
            }
        }
    }

    #[test]
    fn paper_preset_gives_the_gridworld_ten_million_steps() {
        let grid = RunConfig::preset_for_env(Preset::Paper, "gridworld-hunting");
        assert_eq!(grid.trainer.total_env_steps, 10_000_000);
        let pusher = RunConfig::preset_for_env(Preset::Paper, "pusher");
        assert_eq!(pusher.trainer.total_env_steps, 1_000_000);
        assert_eq!(pusher.trainer.hindsight, 0);
        // the pusher's exploration settings, for every preset and method
        for &preset in <Preset as clap::ValueEnum>::value_variants() {
            let c = RunConfig::preset_for_env(preset, "pusher");
            assert_eq!(c.sac.target_entropy, Some(PUSHER_TARGET_ENTROPY));
            assert_eq!(c.pusher.exploration_scale, PUSHER_EXPLORATION_SCALE);
            // and its curriculum
            assert_eq!(c.trainer.subgoal_phases, Some(vec![0]));
            assert_eq!(c.trainer.generator_phases, Some(vec![1]));
            assert_eq!(c.trainer.max_replans, 0);
            assert!(c.planner.guard);
            assert_eq!(c.planner.charge, PlannerCharge::Balanced);
            assert_eq!(c.planner.init_log_std, PUSHER_PLANNER_INIT_LOG_STD);
            let arm = RunConfig::preset_for_env(preset, "arm");
            assert_eq!(arm.sac.target_entropy, None, "the arm keeps −dim(A)");
            assert_eq!(arm.trainer.subgoal_phases, None);
            assert_eq!(arm.trainer.generator_phases, None);
            assert_eq!(arm.trainer.max_replans, 2);
            assert!(!arm.planner.guard);
        }
        assert_eq!(
            RunConfig::preset_for_env(Preset::Small, "arm")
                .trainer
                .hindsight,
            4
        );
        let medium = RunConfig::preset_for_env(Preset::Medium, "pusher");
        assert_eq!(
            (
                medium.trainer.total_env_steps,
                medium.trainer.eval_every,
                medium.trainer.eval_tasks
            ),
            (1_000_000, 50_000, 100)
        );
    }

    #[test]
    fn the_trainer_table_holds_the_method_and_the_settings() {
        let mut c = RunConfig::preset(Preset::Smoke);
        c.trainer.set_method(Method::SgtPg);
        let text = toml::to_string(&c).unwrap();
        assert!(
            text.contains("[trainer]\nmethod = \"sgt-pg\"\ndepth = 2\n"),
            "{text}"
        );
        assert!(!text.contains("components"), "{text}");
        let back: RunConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
        assert_eq!(back.trainer.method(), Method::SgtPg);
        assert_eq!(back.trainer.components, Method::SgtPg.components());
        // without the key: EAT-C
        let c: RunConfig = toml::from_str("[trainer]\ndepth = 1\n").unwrap();
        assert_eq!(c.trainer.method(), Method::Eatc);
        assert_eq!((c.trainer.depth, c.trainer.components.planner), (1, true));
    }

    #[test]
    fn a_bad_trainer_key_is_an_error_naming_it() {
        let err = |text: &str| toml::from_str::<RunConfig>(text).unwrap_err().to_string();
        let e = err("[trainer]\nmethod = \"poet-ish\"\n");
        assert!(
            e.contains("trainer.method: unknown method `poet-ish`; known: eatc, no-eg"),
            "{e}"
        );
        let e = err("[trainer]\ndepth = 2\nepisodes = 3\n");
        assert!(
            e.contains("line 3") && e.contains("unknown field `episodes`, expected one of `depth`"),
            "{e}"
        );
        assert!(e.contains("`skip_reached_subgoals`, or `method`"), "{e}");
        let e = err("[trainer]\ncomponents = { planner = false }\n");
        assert!(e.contains("unknown field `components`"), "{e}");
        let e = err("[trainer]\ndepth = \"deep\"\n");
        assert!(e.contains("depth") || e.contains("invalid type"), "{e}");
        // through `--set`, as `eatc train --set trainer.method=…` resolves it
        let base = RunConfig::preset(Preset::Smoke);
        let c = crate::overrides::resolve(&base, None, &["trainer.method=no-eg".into()]).unwrap();
        assert_eq!(c.trainer.method(), Method::NoEg);
        assert!(!c.trainer.components.generator);
        let e = crate::overrides::resolve(&base, None, &["trainer.method=poet-ish".into()])
            .unwrap_err();
        let e = format!("{e:#}");
        assert!(
            e.contains("trainer.method: unknown method `poet-ish`"),
            "{e}"
        );
    }

    /// Every `--set` of every shipped sweep file (experiments/*.toml), with
    /// each of its methods and benchmarks, resolves to a valid config as
    /// `eatc train` resolves it.
    #[test]
    fn every_shipped_sweep_resolves() {
        // every leaf of an overrides table as a `--set` argument
        let flatten = |v: &toml::Value, out: &mut Vec<String>| {
            let mut leaves = std::collections::BTreeMap::new();
            crate::resume::flatten("", v, &mut leaves);
            out.extend(leaves.iter().map(|(k, v)| format!("{k}={v}")));
        };
        let strings = |t: &toml::Table, key: &str| -> Vec<String> {
            t[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_string())
                .collect()
        };
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments");
        let mut files = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            files += 1;
            let sweep: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap())
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let config = sweep
                .get("config")
                .map(|c| path.parent().unwrap().join(c.as_str().unwrap()));
            let preset = Preset::deserialize(sweep["preset"].clone()).unwrap();
            let section = |name: &str, key: &str| {
                let mut sets = Vec::new();
                if let Some(v) = sweep.get(name).and_then(|t| t.get(key)) {
                    flatten(v, &mut sets);
                }
                sets
            };
            for b in strings(&sweep, "benchmarks") {
                for m in strings(&sweep, "methods") {
                    let mut sets = Vec::new();
                    if let Some(v) = sweep.get("overrides") {
                        flatten(v, &mut sets);
                    }
                    sets.extend(section("benchmark_overrides", &b));
                    sets.extend(section("method_overrides", &m));
                    let base = RunConfig::preset_for_env(preset, &b);
                    let mut cfg = crate::overrides::resolve(&base, config.as_deref(), &sets)
                        .unwrap_or_else(|e| panic!("{} {m} {b}: {e:#}", path.display()));
                    cfg.trainer.set_method(m.parse().unwrap());
                    cfg.validate()
                        .unwrap_or_else(|e| panic!("{} {m} {b}: {e:#}", path.display()));
                }
            }
        }
        assert!(files > 10, "sweep files in {}", dir.display());
    }
}
