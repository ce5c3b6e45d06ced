//! The trainer's typed configuration (paper Alg. 3–5 and App. C; docs/DESIGN.md §2).

use serde::{Deserialize, Serialize};

/// Which parts of EAT-C the trainer runs (paper Alg. 3–5; its Table 2
/// ablations and SGT-PG are settings of these switches). The default is full
/// EAT-C. The trainer knows no method by name: named methods and the switches
/// each uses live with the methods (crate `eatc-baselines`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Components {
    /// The planner builds a sub-goal tree of depth K
    /// ([`TrainerConfig::depth`]); without it the tree has layer 0 only (the
    /// agent is given each phase's target).
    pub planner: bool,
    /// An environment generator perturbs sub-tasks.
    pub generator: bool,
    /// Training traverses every layer bottom-up (Alg. 5), REACH re-planning
    /// failed sub-tasks when there is a planner; without it only the bottom
    /// layer runs, and a coarser midpoint is charged the bottom-layer costs of
    /// the segments it spans.
    pub bottom_up: bool,
}

impl Components {
    /// Full EAT-C: planner, generator and bottom-up curriculum.
    pub const EATC: Components = Components {
        planner: true,
        generator: true,
        bottom_up: true,
    };

    /// Whether REACH re-plans failed sub-tasks: with a planner and the
    /// bottom-up curriculum.
    pub fn uses_reach(self) -> bool {
        self.planner && self.bottom_up
    }
}

impl Default for Components {
    fn default() -> Self {
        Components::EATC
    }
}

/// The environment generator's reward r_e for one sub-task (paper §3.2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GeneratorReward {
    /// The paper's: −1 when the agent completes the sub-task, else 0.
    Completion,
    /// −(1 − τ/τ_budget) when the agent completes it in τ steps, else 0: the
    /// paper's reward graded by how long the agent took, so a generator that
    /// slows the agent down (an obstacle between agent and sub-goal) is told
    /// so before it can make the agent fail. Default (docs/DECISIONS.md).
    TimeCost,
    /// `time-cost` of the perturbed sub-task minus `time-cost` of the same
    /// sub-task without the proposal, run first from the same state with the
    /// same random numbers and nothing learned from it (a paired
    /// counterfactual): the proposal's own effect on the agent, in [−1, 1],
    /// without the sub-task's own difficulty, which dominates the raw
    /// reward's variance across layouts. A proposal that changes nothing
    /// earns 0 without a counterfactual run. The counterfactual steps are
    /// not training steps and do not count toward the budget
    /// (`eg/counterfactual_steps` logs them).
    Counterfactual,
}

impl GeneratorReward {
    /// r_e of a sub-task that was `reached` after `steps` of `budget` steps
    /// (for [`GeneratorReward::Counterfactual`]: the `time-cost` part, from
    /// which the trainer subtracts the unperturbed run's).
    pub fn of(self, reached: bool, steps: usize, budget: usize) -> f32 {
        match (self, reached) {
            (_, false) => 0.0,
            (GeneratorReward::Completion, true) => -1.0,
            (GeneratorReward::TimeCost | GeneratorReward::Counterfactual, true) => {
                -(1.0 - steps as f32 / budget.max(1) as f32).clamp(0.0, 1.0)
            }
        }
    }
}

/// When the environment generator proposes within a layer
/// (docs/DECISIONS.md "When the generator proposes").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GeneratorSchedule {
    /// The paper's (Alg. 5 line 7): before every sub-task of the layer, so a
    /// layer of 2^k sub-tasks per phase gets 2^k proposals per phase, each
    /// rewarded with its own sub-task's r_e. Default.
    #[default]
    EverySubtask,
    /// Once per phase, before the phase's first sub-task: the proposal's
    /// state holds the phase's target as its goal, and its reward is the
    /// mean r_e of the phase's sub-tasks. Every layer then perturbs as often
    /// as a layer without sub-goals, however many sub-goals split a phase.
    /// Not with `generator_reward = "counterfactual"`, whose unperturbed run
    /// covers one sub-task.
    PerPhase,
}

/// Who makes the generator's proposals (docs/DECISIONS.md "A scripted
/// adversary").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GeneratorPolicy {
    /// The learned generator π_e (A2C). Default.
    #[default]
    Learned,
    /// The environment's hand-written adversary
    /// ([`crate::Perturbable::scripted_proposal`]) in place of π_e, which
    /// then neither proposes nor learns: what an adversary that needs no
    /// learning does to the agent. Only on environments that have one.
    Scripted,
}

/// What reaching a sub-goal pays the agent (docs/DECISIONS.md "Sub-goal
/// reward").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SubgoalReward {
    /// The paper's: a layer-k sub-goal pays [`crate::GoalEnv::subgoal_reward`]`(k)`
    /// = 150/2^k, so each layer's sub-goals add up to one task's reward.
    Halving,
    /// Every sub-goal pays the layer-0 reward (150), whatever its layer.
    /// Default: the agent's input does not say the layer, and with halving
    /// the same (state, goal) pair is worth 150 as a phase target and 37.5
    /// as a layer-2 sub-goal; on the arm halving cost EAT-C about 20 points
    /// of test success.
    #[default]
    Constant,
}

impl SubgoalReward {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            SubgoalReward::Halving => "halving",
            SubgoalReward::Constant => "constant",
        }
    }

    /// The layer whose [`crate::GoalEnv::subgoal_reward`] a sub-goal of
    /// layer `k` pays.
    pub fn paid_layer(self, k: usize) -> usize {
        match self {
            SubgoalReward::Halving => k,
            SubgoalReward::Constant => 0,
        }
    }
}

/// Where the test protocol's sub-goal tree comes from (training always
/// samples the planner).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TestTree {
    /// The planner's mean at every midpoint (the paper's protocol). Default.
    #[default]
    Planner,
    /// The geometric midpoint of every segment (projected like a planner
    /// sub-goal): the untrained planner's tree, so that `eatc eval` can
    /// compare a trained planner with the prior it started from on the same
    /// agent.
    Bisect,
    /// At every midpoint, the planner's mean or the geometric midpoint,
    /// whichever the planner's own cost model prices lower for the two
    /// segments it makes (`c(a, g) + c(g, b)`, both projected): the planner
    /// keeps a proposal only where it expects it to beat the prior.
    Cheaper,
}

impl TestTree {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            TestTree::Planner => "planner",
            TestTree::Bisect => "bisect",
            TestTree::Cheaper => "cheaper",
        }
    }
}

/// How the test protocol's agent acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TestActions {
    /// The policy's deterministic action (SAC: the squashed mean), the
    /// paper's protocol. Default.
    #[default]
    Mean,
    /// Actions sampled from the policy as in training
    /// ([`crate::ActMode::Explore`]), nothing stored: a diagnostic that shows
    /// what the stochastic policy solves where its mean stalls.
    Sample,
}

impl TestActions {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            TestActions::Mean => "mean",
            TestActions::Sample => "sample",
        }
    }
}

/// Where the agent's input carries the sub-goal ([`super::InputLayout`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GoalSlots {
    /// One pair of slots `goal ⊕ (goal − achieved)` for every phase: the
    /// phase's meaning of a goal (the pusher: an end-effector point in
    /// phase 0, an object position in phase 1) is told apart only by what
    /// the observation says of the phase. Default.
    #[default]
    Shared,
    /// One pair of slots per phase, the other phases' slots zero: a goal of
    /// phase p reaches the network through weights of its own, so what the
    /// agent learnt to do with phase 0's goals (move the end effector there)
    /// is not applied to phase 1's (move the object there).
    PerPhase,
}

impl GoalSlots {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            GoalSlots::Shared => "shared",
            GoalSlots::PerPhase => "per-phase",
        }
    }
}

/// Which layers of the sub-goal tree one training episode runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LayerSchedule {
    /// Every layer, bottom-up from K to 0 (Alg. 5): K + 1 passes over each
    /// sampled task. Default (the paper's).
    #[default]
    All,
    /// One layer per episode, drawn uniformly from the layers the method
    /// trains on: one pass per task, so a planner method sees as many
    /// layouts per environment step as a flat one, and the sub-goal tree's
    /// layers are mixed over tasks instead of stacked on each. Midpoints of
    /// layers finer than the one run are charged by the cost model, coarser
    /// ones by the sums of the run layer's segments (docs/DECISIONS.md).
    One,
}

impl LayerSchedule {
    /// The config spelling.
    pub fn name(self) -> &'static str {
        match self {
            LayerSchedule::All => "all",
            LayerSchedule::One => "one",
        }
    }
}

/// Trainer settings. Every field has the paper's value (or the documented
/// choice where the paper is silent) as its default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainerConfig {
    /// The parts of EAT-C that run. Default: all of them. Not one of the
    /// serialised settings: a front end stores the choice its own way (the
    /// `eatc` binary as the method's name, `trainer.method`).
    #[serde(skip)]
    pub components: Components,
    /// Tree depth K (T = 2^K bottom-layer sub-tasks per phase). Default 3.
    pub depth: usize,
    /// Episodes n per sampled task (Alg. 3). Default 1 (the paper's n = 3
    /// made planner methods see a third of the layouts flat SAC sees, on top of
    /// the K + 1 layers each episode runs: docs/DECISIONS.md).
    pub episodes_per_task: usize,
    /// REACH re-plans per layer before the layer is given up. Default 2.
    pub max_replans: usize,
    /// Extra cost of a failed segment, as a multiple of its budget (the
    /// failure cost is budget × (1 + this)). Default 1.0 (docs/DESIGN.md §2: τ_max penalty).
    pub failure_penalty: f32,
    /// Gradient updates of the agent per environment step collected. Default 1.0.
    pub updates_per_step: f32,
    /// Environment-step budget of the run.
    pub total_env_steps: u64,
    /// Evaluate every this many environment steps (and at the end).
    pub eval_every: u64,
    /// Tasks per evaluation split (held-out environments; training environments
    /// with new tasks). Default 20.
    pub eval_tasks: usize,
    /// Write a checkpoint every this many environment steps (and at the end).
    pub checkpoint_every: u64,
    /// Write a training-statistics row (learner losses and statistics,
    /// `perf/sps`; no evaluation) every this many environment steps between
    /// evaluations; 0 = only the evaluation rows. Default 1000.
    pub log_every: u64,
    /// Capacity of the planner's data set D_p (oldest dropped first).
    pub planner_data_capacity: usize,
    /// Factor on every reward the agent stores (environment reward plus
    /// sub-goal reward). Default `1/150`: the paper's 150 becomes 1, so a
    /// critic's targets are of order 1 and a Huber loss with δ = 1 (discrete
    /// SAC's default) stays quadratic on the informative transitions instead of
    /// clipping every one of them (docs/DECISIONS.md). Logged returns are
    /// unscaled.
    pub reward_scale: f32,
    /// The generator's reward. Default `time-cost`.
    pub generator_reward: GeneratorReward,
    /// When the generator proposes within a layer. Default
    /// `every-subtask` (the paper's).
    #[serde(default)]
    pub generator_schedule: GeneratorSchedule,
    /// Who proposes: the learned generator (default) or the environment's
    /// scripted adversary.
    #[serde(default)]
    pub generator_policy: GeneratorPolicy,
    /// With `generator_policy = "scripted"`: the share of proposals the
    /// scripted adversary makes; the others change nothing (the dose of
    /// adversity). Default 1.
    pub scripted_rate: f32,
    /// Hindsight relabels per stored transition ("future" strategy): 0 = off.
    /// Default 0; see docs/DECISIONS.md for the per-benchmark choice.
    pub hindsight: usize,
    /// The test protocol's tree. Default `planner`.
    #[serde(default)]
    pub test_tree: TestTree,
    /// How the test protocol's agent acts. Default `mean`.
    #[serde(default)]
    pub test_actions: TestActions,
    /// Which layers a training episode runs. Default `all`.
    #[serde(default)]
    pub layers: LayerSchedule,
    /// Tell the environment each sub-task's goal ([`crate::GoalEnv::pursue`])
    /// so that its shaping measures progress toward the sub-goal; `false`
    /// keeps the shaping on the phase's target for every sub-task. Default
    /// true (docs/DECISIONS.md "Shaping toward the pursued goal").
    pub subgoal_shaping: bool,
    /// What a reached sub-goal pays. Default `constant` (the layer-0
    /// reward at every layer; `halving` is the paper's 150/2^k).
    #[serde(default)]
    pub subgoal_reward: SubgoalReward,
    /// Where the agent's input carries the sub-goal. Default `shared`; the
    /// agent must be built with [`super::InputLayout::dim`] of the same
    /// choice.
    #[serde(default)]
    pub goal_slots: GoalSlots,
    /// Append to the goal slot a flag telling the agent how its goal is
    /// reached: 1 for a phase target (the environment's key step, e.g. the
    /// pusher's end effector on the object's pushing side), 0 for an
    /// interior sub-goal (within the goal tolerance) or a hindsight goal.
    /// Without it the two rules share one input, and what the agent learns
    /// of the easier one (an interior sub-goal is done 5 cm from its point)
    /// is applied to the other. Default false; the agent must be built with
    /// [`super::InputLayout::dim`] of the same choice.
    #[serde(default)]
    pub target_flag: bool,
    /// The phases whose path the planner's sub-goals split; `None` (the
    /// default, and absent from a config file): every phase. A phase left
    /// out is pursued as its target alone at every layer, with the budget of
    /// all the layer's segments of that phase, in training and in the test
    /// protocol, as a flat method pursues it, and REACH inserts no midpoint
    /// into it (a failed target gives the layer up). An index must name a
    /// phase of the environment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subgoal_phases: Option<Vec<usize>>,
    /// The phases whose sub-tasks the generator perturbs; `None` (the
    /// default, and absent from a config file): every phase. A phase left
    /// out gets no proposal and its sub-tasks reward none (a change made
    /// before it still stands: the environment is restored only at the
    /// layer's start). An index must name a phase of the environment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generator_phases: Option<Vec<usize>>,
    /// Reaching an interior sub-goal bootstraps into the layer's next goal of
    /// the same phase (its next sub-goal or the phase target), as a key step
    /// bootstraps into the next phase, instead of ending as a true terminal:
    /// the agent's values then price where a sub-goal is reached for what
    /// follows it. Default false (a reached sub-goal is a terminal).
    #[serde(default)]
    pub chain_subgoals: bool,
    /// An interior sub-goal already within reach when its sub-task would
    /// start (`GoalEnv::subgoal_reached` of the achieved goal there) is
    /// skipped, in training and in the test protocol: no sub-task, no reward,
    /// a segment cost of 0. Without it such a sub-task pays the sub-goal
    /// reward and ends on its first step whatever the agent does (counted
    /// either way as `planner/subgoals_already_reached`). Default false.
    #[serde(default)]
    pub skip_reached_subgoals: bool,
}

impl Default for TrainerConfig {
    fn default() -> Self {
        TrainerConfig {
            components: Components::EATC,
            depth: 3,
            episodes_per_task: 1,
            max_replans: 2,
            failure_penalty: 1.0,
            updates_per_step: 1.0,
            total_env_steps: 1_000_000,
            eval_every: 20_000,
            eval_tasks: 20,
            checkpoint_every: 50_000,
            log_every: 1_000,
            planner_data_capacity: 20_000,
            reward_scale: 1.0 / 150.0,
            generator_reward: GeneratorReward::TimeCost,
            generator_schedule: GeneratorSchedule::EverySubtask,
            generator_policy: GeneratorPolicy::Learned,
            scripted_rate: 1.0,
            hindsight: 0,
            test_tree: TestTree::Planner,
            test_actions: TestActions::Mean,
            layers: LayerSchedule::All,
            subgoal_shaping: true,
            subgoal_reward: SubgoalReward::Constant,
            goal_slots: GoalSlots::Shared,
            target_flag: false,
            subgoal_phases: None,
            generator_phases: None,
            chain_subgoals: false,
            skip_reached_subgoals: false,
        }
    }
}

impl TrainerConfig {
    /// The tree depth actually used (0 without the planner).
    pub fn effective_depth(&self) -> usize {
        if self.components.planner {
            self.depth
        } else {
            0
        }
    }

    /// Whether the planner's sub-goals split phase `p`
    /// ([`TrainerConfig::subgoal_phases`]).
    pub fn plans_phase(&self, p: usize) -> bool {
        names_phase(&self.subgoal_phases, p)
    }

    /// Whether the generator perturbs phase `p`
    /// ([`TrainerConfig::generator_phases`]).
    pub fn perturbs_phase(&self, p: usize) -> bool {
        names_phase(&self.generator_phases, p)
    }

    /// Check the settings that depend on the environment: every phase
    /// [`TrainerConfig::subgoal_phases`] and
    /// [`TrainerConfig::generator_phases`] name is one of the `phases`
    /// (0-based) of the environment `env_name`. The error names the field
    /// and value.
    pub fn validate_for_env(&self, env_name: &str, phases: usize) -> Result<(), String> {
        for (field, list) in [
            ("subgoal_phases", &self.subgoal_phases),
            ("generator_phases", &self.generator_phases),
        ] {
            if let Some(p) = list.iter().flatten().find(|&&p| p >= phases) {
                return Err(format!(
                    "trainer.{field}: phase {p} is not a phase of `{env_name}`, which has {phases} (0-based)"
                ));
            }
        }
        Ok(())
    }

    /// How learning rollouts store transitions under this config.
    pub fn storage(&self) -> super::Storage {
        super::Storage {
            reward_scale: self.reward_scale,
            hindsight: self.hindsight,
            subgoal_reward: self.subgoal_reward,
        }
    }

    /// Check value ranges; the error names the field and value.
    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.scripted_rate) {
            return Err(format!(
                "trainer.scripted_rate = {} (a share of proposals, in [0, 1])",
                self.scripted_rate
            ));
        }
        if self.depth > 8 {
            return Err(format!("trainer.depth = {} (at most 8)", self.depth));
        }
        if self.episodes_per_task == 0 {
            return Err("trainer.episodes_per_task = 0 (at least 1)".into());
        }
        if !(self.updates_per_step >= 0.0 && self.updates_per_step.is_finite()) {
            return Err(format!(
                "trainer.updates_per_step = {} (finite, >= 0)",
                self.updates_per_step
            ));
        }
        if !(self.failure_penalty.is_finite() && self.failure_penalty >= 0.0) {
            return Err(format!(
                "trainer.failure_penalty = {} (finite, >= 0)",
                self.failure_penalty
            ));
        }
        if self.eval_every == 0 || self.checkpoint_every == 0 {
            return Err("trainer.eval_every and trainer.checkpoint_every must be > 0".into());
        }
        if !(self.reward_scale.is_finite() && self.reward_scale > 0.0) {
            return Err(format!(
                "trainer.reward_scale = {} (finite, > 0)",
                self.reward_scale
            ));
        }
        if self.hindsight > 64 {
            return Err(format!(
                "trainer.hindsight = {} (at most 64 relabels per transition)",
                self.hindsight
            ));
        }
        if self.planner_data_capacity == 0 {
            return Err("trainer.planner_data_capacity = 0 (at least 1)".into());
        }
        if self.eval_tasks == 0 {
            return Err("trainer.eval_tasks = 0 (at least 1 task per split)".into());
        }
        if self.generator_schedule == GeneratorSchedule::PerPhase
            && self.generator_reward == GeneratorReward::Counterfactual
        {
            return Err(
                "trainer.generator_schedule = \"per-phase\" with trainer.generator_reward = \"counterfactual\" \
                 (its unperturbed run covers one sub-task; use \"time-cost\" or \"completion\")"
                    .into(),
            );
        }
        Ok(())
    }
}

/// Whether a phase list (`None`: every phase) names phase `p`.
fn names_phase(phases: &Option<Vec<usize>>, p: usize) -> bool {
    phases.as_ref().is_none_or(|ps| ps.contains(&p))
}
