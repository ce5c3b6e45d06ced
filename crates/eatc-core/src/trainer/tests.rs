//! Unit tests of the orchestrator on the reference implementations of
//! [`crate::testing`].

use super::episode::charge_midpoints;
use super::*;
use crate::testing::{CountingGenerator, GreedyAgent, MidpointPlanner, PointEnv};
use crate::{SubgoalTree, Transition};

/// Neither planner nor generator: the agent alone (plain SAC's switches).
const FLAT: Components = Components {
    planner: false,
    generator: false,
    bottom_up: true,
};

/// The planner's tree traversed bottom-up, no generator (`no-eg`'s switches).
const NO_EG: Components = Components {
    planner: true,
    generator: false,
    bottom_up: true,
};

/// The planner's tree with its bottom layer only, no generator (SGT-PG's switches).
const BOTTOM_LAYER_ONLY: Components = Components {
    planner: true,
    generator: false,
    bottom_up: false,
};

fn trainer(
    components: Components,
    depth: usize,
) -> Trainer<PointEnv, GreedyAgent, MidpointPlanner, CountingGenerator> {
    let cfg = TrainerConfig {
        components,
        depth,
        total_env_steps: 2_000,
        episodes_per_task: 1,
        ..Default::default()
    };
    Trainer::new(
        PointEnv::new(1),
        GreedyAgent::default(),
        MidpointPlanner::default(),
        CountingGenerator::default(),
        cfg,
        5,
    )
}

#[test]
fn credit_assignment_charges_both_child_segments() {
    // depth 2 on a line 0..4: layer 1 midpoint at index 2, layer 2 at 1 and 3.
    let mut t = SubgoalTree::new(&[0.0], &[4.0], 2);
    t.set(2, &[2.0]);
    t.set(1, &[1.0]);
    t.set(3, &[3.0]);
    let pending = vec![
        (0, 1, 0, 2, vec![2.0]),
        (0, 2, 0, 1, vec![1.0]),
        (0, 2, 2, 3, vec![3.0]),
    ];
    // layer 1 executed both segments (5 and 7 steps); layer 2 executed its
    // first two segments (1, 2) but not the last two (model: 10 × distance)
    let measured = vec![
        vec![vec![None]],
        vec![vec![Some(5.0), Some(7.0)]],
        vec![vec![Some(1.0), Some(2.0), None, None]],
    ];
    let model = |a: &[f32], b: &[f32]| 10.0 * (a[0] - b[0]).abs();
    let mids = charge_midpoints(&pending, &[t.clone()], &measured, &[], model, |l, r| l + r);
    assert_eq!(mids.len(), 3);
    assert_eq!((mids[0].layer, mids[0].cost), (1, 12.0));
    assert_eq!((mids[1].layer, mids[1].cost), (2, 3.0));
    assert_eq!((mids[2].layer, mids[2].cost), (2, 20.0));
    assert_eq!(
        (mids[2].a.clone(), mids[2].b.clone()),
        (vec![2.0], vec![4.0])
    );
    // the planner's charge combines the two child costs (here: the harder twice)
    let balanced = charge_midpoints(&pending, &[t], &measured, &[], model, |l, r| 2.0 * l.max(r));
    let costs: Vec<f32> = balanced.iter().map(|m| m.cost).collect();
    assert_eq!(costs, vec![14.0, 4.0, 20.0]);
}

#[test]
fn episode_builds_every_layer_and_records_planner_data() {
    let mut tr = trainer(Components::EATC, 2);
    tr.train_task().unwrap();
    // 1 + 2 midpoints sampled top-down
    assert_eq!(tr.state().midpoints.len(), 3);
    assert_eq!(tr.state().last_tree.len(), 3);
    assert_eq!(tr.state().last_tree[2].len(), 5);
    assert!(!tr.state().segments.is_empty());
    let layers: std::collections::BTreeSet<_> =
        tr.state().segments.iter().map(|s| s.layer).collect();
    assert_eq!(layers.into_iter().collect::<Vec<_>>(), vec![0, 1, 2]);
    // the agent trained after every layer, as many updates as steps collected
    assert_eq!(tr.agent.updates as u64, tr.env_steps());
    assert!(tr.agent.terminals > 0);
    // the second episode trains the planner on the first one's midpoints
    tr.train_task().unwrap();
    assert!(tr.planner.trained.iter().any(|m| !m.is_empty()));
    assert!(tr
        .planner
        .trained
        .iter()
        .flatten()
        .all(|m| m.cost > 0.0 && m.cost.is_finite()));
}

#[test]
fn the_one_layer_schedule_runs_a_single_layer_per_task_and_covers_all_layers() {
    let mut tr = trainer(Components::EATC, 2);
    tr.cfg.layers = LayerSchedule::One;
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..30 {
        tr.train_task().unwrap();
        // the segments recorded by this episode all belong to one layer
        let layers: std::collections::BTreeSet<_> = tr
            .state()
            .segments
            .iter()
            .rev()
            .take_while(|s| s.layer == tr.state().segments.back().unwrap().layer)
            .map(|s| s.layer)
            .collect();
        assert_eq!(layers.len(), 1);
        seen.insert(tr.state().segments.back().unwrap().layer);
        // every midpoint still gets a finite cost (measured, summed or modelled)
        assert!(tr
            .state()
            .midpoints
            .iter()
            .all(|m| m.cost > 0.0 && m.cost.is_finite()));
    }
    assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![0, 1, 2]);
    // one pass per task: far fewer steps per task than the bottom-up schedule
    let one = tr.env_steps() as f64 / 30.0;
    let mut all = trainer(Components::EATC, 2);
    for _ in 0..30 {
        all.train_task().unwrap();
    }
    let every = all.env_steps() as f64 / 30.0;
    assert!(
        one < 0.6 * every,
        "steps per task: one layer {one}, all {every}"
    );
}

/// An agent that never moves: every sub-task fails.
#[derive(Default)]
struct StuckAgent;
impl Agent for StuckAgent {
    fn act(&mut self, _: &[f32], _: ActMode, _: &mut Rng, a: &mut [f32]) {
        a.fill(0.0);
    }
    fn observe(&mut self, _: &Transition<'_>) {}
    fn train(&mut self, _: usize, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

#[test]
fn reach_is_bounded_and_records_failures() {
    let cfg = TrainerConfig {
        components: Components::EATC,
        depth: 1,
        max_replans: 2,
        episodes_per_task: 1,
        ..Default::default()
    };
    let mut tr = Trainer::new(
        PointEnv::new(1),
        StuckAgent,
        MidpointPlanner::default(),
        CountingGenerator::default(),
        cfg,
        3,
    );
    tr.train_task().unwrap();
    let c = tr.take_counters();
    // layer 1 is re-planned exactly max_replans times, then given up; layer 0's
    // single sub-task has the whole horizon, so it ends by truncation (no re-plan)
    assert_eq!(c.replans, 2);
    assert_eq!(c.layers, 2);
    assert_eq!(c.layers_solved, 0);
    // layer 1: its midpoint and the two temporary sub-goals REACH put before
    // it fail, the segment is skipped, then its target fails and ends the
    // layer (a temporary sub-goal next to the start may be "reached"); layer
    // 0: its single sub-task
    let failures = |k| {
        tr.state()
            .segments
            .iter()
            .filter(|s| s.layer == k && !s.success)
            .count()
    };
    assert_eq!((failures(1), failures(0)), (4, 1));
    let budget = subtask_budget(&tr.env, 1) as f32;
    let s = tr
        .state()
        .segments
        .iter()
        .find(|s| s.layer == 1 && !s.success)
        .unwrap();
    assert_eq!(
        s.cost,
        budget * 2.0,
        "failure costs the budget plus a budget of penalty"
    );
}

/// Moves greedily toward the first sub-goal it is ever given and stands
/// still for every other (`first_only`), or the reverse: it completes only a
/// layer's first sub-task, or every sub-task but the first.
#[derive(Default)]
struct Selective {
    first_only: bool,
    first: Option<Vec<f32>>,
}
impl Agent for Selective {
    fn act(&mut self, input: &[f32], _: ActMode, _: &mut Rng, a: &mut [f32]) {
        // input = observation (8) ⊕ sub-goal (2) ⊕ (sub-goal − achieved) (2)
        let goal = input[8..10].to_vec();
        let is_first = *self.first.get_or_insert_with(|| goal.clone()) == goal;
        if is_first == self.first_only {
            let d = &input[10..12];
            let n = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-6);
            a[0] = d[0] / n;
            a[1] = d[1] / n;
        } else {
            a.fill(0.0);
        }
    }
    fn observe(&mut self, _: &Transition<'_>) {}
    fn train(&mut self, _: usize, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

/// One training task of a depth-1, one-layer-per-episode trainer with a
/// [`Selective`] agent, for the first seed whose episode ran the bottom
/// layer and satisfies `pick` (the PointEnv's obstacle may block a path).
fn selective_task(
    components: Components,
    first_only: bool,
    pick: impl Fn(&std::collections::VecDeque<crate::SegmentRecord>) -> bool,
) -> Trainer<PointEnv, Selective, MidpointPlanner, CountingGenerator> {
    let cfg = TrainerConfig {
        components,
        depth: 1,
        max_replans: 2,
        episodes_per_task: 1,
        layers: LayerSchedule::One,
        ..Default::default()
    };
    (0..256)
        .map(|seed| {
            let agent = Selective {
                first_only,
                first: None,
            };
            let mut tr = Trainer::new(
                PointEnv::new(1),
                agent,
                MidpointPlanner::default(),
                CountingGenerator::default(),
                cfg.clone(),
                seed,
            );
            tr.train_task().unwrap();
            tr
        })
        .find(|tr| {
            let segs = &tr.state().segments;
            segs.iter().all(|s| s.layer == 1) && pick(segs)
        })
        .expect("some seed draws layer 1 with the wanted course")
}

#[test]
fn reach_retries_a_failed_sub_task_from_where_it_started_in_the_same_environment() {
    // the first sub-goal (the midpoint) is reached, the second (the target) is not
    let mut tr = selective_task(Components::EATC, true, |segs| segs[0].success);
    let segs: Vec<_> = tr.state().segments.iter().cloned().collect();
    assert_eq!(tr.take_counters().replans, 2);
    // the second sub-task (the target) fails, then its two temporary
    // midpoints, then the target once more: every try starts where the first
    // sub-goal left the agent, none from the layer's start
    assert_eq!(segs.len(), 5, "{segs:?}");
    for s in &segs[1..] {
        assert!(!s.success);
        assert!(
            crate::euclidean(&s.start, &segs[0].start) > 0.1,
            "a retry restarted the layer: {s:?}"
        );
        assert!(crate::euclidean(&s.start, &segs[1].start) < 1e-6, "{s:?}");
    }
    // the generator perturbs each of the two sub-tasks once; retries run in
    // the environment it made for the failed one
    assert_eq!(tr.generator.proposals, 2);
}

#[test]
fn an_interior_sub_goal_reach_gives_up_on_is_skipped_and_the_layer_goes_on() {
    // the first sub-goal (the midpoint) is never reached; the target is, from
    // where the agent stopped
    let mut tr = selective_task(NO_EG, false, |segs| segs.back().is_some_and(|s| s.success));
    let segs: Vec<_> = tr.state().segments.iter().cloned().collect();
    let first = segs[0].end.clone();
    let c = tr.take_counters();
    assert_eq!(c.replans, 2, "both retries spent on the first sub-goal");
    let given_up = segs.iter().filter(|s| s.end == first && !s.success).count();
    assert_eq!(
        given_up, 3,
        "the first sub-goal failed three times: {segs:?}"
    );
    // first, temporary 1, first, temporary 2, first, then the target
    assert_eq!(segs.len(), 6, "{segs:?}");
    assert_ne!(segs[5].end, first);
    assert_eq!(
        (c.layers, c.layers_solved),
        (1, 1),
        "after giving up on the interior sub-goal the agent went on and solved the task"
    );
}

/// A generator that records the obstacle it sees at the first sub-task of each
/// generator episode, and moves the obstacle as far as it can.
#[derive(Default)]
struct Recorder {
    first_states: Vec<Vec<f32>>,
    new_episode: bool,
    calls: usize,
}
impl EnvGenerator for Recorder {
    fn propose(&mut self, s: &[f32], _: ActMode, _: &mut Rng, b: &mut [f32]) {
        if self.calls == 0 || self.new_episode {
            self.first_states.push(s[..4].to_vec());
        }
        self.calls += 1;
        self.new_episode = false;
        b.fill(1.0);
    }
    fn reward(&mut self, _: f32, last: bool) {
        self.new_episode |= last;
    }
    fn train(&mut self, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

#[test]
fn bottom_up_restores_the_original_environment_at_every_layer() {
    let cfg = TrainerConfig {
        components: Components::EATC,
        depth: 2,
        max_replans: 0,
        episodes_per_task: 1,
        ..Default::default()
    };
    let mut tr = Trainer::new(
        PointEnv::new(2),
        GreedyAgent::default(),
        MidpointPlanner::default(),
        Recorder::default(),
        cfg,
        9,
    );
    tr.train_task().unwrap();
    let firsts = &tr.generator.first_states;
    assert_eq!(firsts.len(), 3, "one generator episode per layer");
    assert!(
        firsts.windows(2).all(|w| w[0] == w[1]),
        "every layer starts from E_0: {firsts:?}"
    );
    assert!(
        tr.generator.calls > 3,
        "the generator perturbs every sub-task"
    );
}

#[test]
fn ablation_switches_remove_the_components() {
    for bits in 0..8u8 {
        let components = Components {
            planner: bits & 1 != 0,
            generator: bits & 2 != 0,
            bottom_up: bits & 4 != 0,
        };
        let mut tr = trainer(components, 2);
        tr.train_task().unwrap();
        let c = tr.take_counters();
        assert_eq!(
            tr.generator.proposals > 0,
            components.generator,
            "{components:?}: generator calls"
        );
        assert_eq!(c.proposals > 0, components.generator, "{components:?}");
        assert_eq!(
            tr.planner.proposals > 0,
            components.planner,
            "{components:?}: planner calls"
        );
        let layers: std::collections::BTreeSet<_> =
            tr.state().segments.iter().map(|s| s.layer).collect();
        let want: Vec<usize> = match (components.planner, components.bottom_up) {
            (true, true) => vec![0, 1, 2],
            (true, false) => vec![2], // the bottom layer only
            (false, _) => vec![0],
        };
        assert_eq!(
            layers.into_iter().collect::<Vec<_>>(),
            want,
            "{components:?}: layers"
        );
    }
}

#[test]
fn greedy_agent_solves_evaluation_and_evaluation_leaves_training_unchanged() {
    let mut a = trainer(Components::EATC, 2);
    let mut b = trainer(Components::EATC, 2);
    let report = a.evaluate(2).unwrap();
    assert_eq!(report.heldout_env.tasks, 2);
    assert!(report.heldout_env.mean_steps > 0.0);
    for _ in 0..3 {
        a.train_task().unwrap();
        b.train_task().unwrap();
        a.evaluate(2).unwrap();
    }
    assert_eq!(a.env_steps(), b.env_steps());
    assert_eq!(a.state().segments, b.state().segments);
}

#[test]
fn bottom_layer_only_charges_coarse_midpoints_with_the_bottom_layer_they_span() {
    let mut tr = trainer(BOTTOM_LAYER_ONLY, 2);
    tr.train_task().unwrap();
    assert_eq!(tr.generator.proposals, 0, "no generator");
    assert_eq!(tr.take_counters().replans, 0, "no REACH");
    // the layer-1 midpoint's two child segments each span two bottom segments
    let bottom: Vec<f32> = tr.state().segments.iter().map(|s| s.cost).collect();
    assert!(bottom.len() >= 3, "{bottom:?}");
    assert!(tr.state().segments.iter().all(|s| s.layer == 2));
    let m1 = tr
        .state()
        .midpoints
        .iter()
        .find(|m| m.layer == 1)
        .expect("a layer-1 midpoint");
    // left child = bottom segments 0 and 1 (both ran); right child = 2 and 3
    // where both ran, else the cost model (the task was solved first)
    let mid = tr.state().last_tree[1][1].clone();
    let right = if bottom.len() == 4 {
        bottom[2] + bottom[3]
    } else {
        tr.planner.segment_cost(&mid, &m1.b, &m1.ctx)
    };
    let want = bottom[0] + bottom[1] + right;
    assert!(
        (m1.cost - want).abs() < 1e-4,
        "{} vs {want}: {bottom:?} {:?} {m1:?}",
        m1.cost,
        tr.state().last_tree
    );
}

/// A two-phase line: the agent starts at x = 5, phase 0's target is x = 8,
/// phase 1's is x = 2 (the opposite way), each reached within 0.5; the task
/// is solved at x = 2 in phase 1 and pays 150 (`success_reward`). Actions
/// move by at most 1 per step. Horizon 100, τ_max 10.
#[derive(Debug, Clone)]
struct TwoPhaseLine {
    spec: crate::EnvSpec,
    x: f32,
    phase: usize,
    t: usize,
    space: crate::Space,
    /// Every `GoalEnv::pursue` call, in order.
    pursued: Vec<Option<Vec<f32>>>,
    /// The goal pursued now (cleared at a phase change, as the pusher does).
    current: Option<f32>,
    /// Observe the pursued goal (−1 for the phase target) instead of x.
    observe_pursued: bool,
}

impl TwoPhaseLine {
    const TARGETS: [f32; 2] = [8.0, 2.0];
    fn new() -> Self {
        TwoPhaseLine {
            spec: crate::EnvSpec {
                name: "two-phase-line".into(),
                observation: crate::Space::unbounded(1),
                action: crate::Space::uniform_box(1, -1.0, 1.0),
                goal: crate::Space::uniform_box(1, 0.0, 10.0),
                goal_tolerance: 0.5,
                context_dim: 0,
                horizon: 100,
                subtask_budget: 10,
                suite: crate::SuiteSpec {
                    train_envs: 1,
                    tasks_per_train_env: 1,
                    test_envs: 1,
                    tasks_per_test_env: 1,
                    heldout_tasks_per_train_env: 1,
                },
            },
            x: 5.0,
            phase: 0,
            t: 0,
            space: crate::Space::uniform_box(1, -1.0, 1.0),
            pursued: Vec::new(),
            current: None,
            observe_pursued: false,
        }
    }
    fn observation(&self) -> f32 {
        if self.observe_pursued {
            self.current.unwrap_or(-1.0)
        } else {
            self.x
        }
    }
}

impl crate::Env for TwoPhaseLine {
    fn spec(&self) -> &crate::EnvSpec {
        &self.spec
    }
    fn reset(&mut self, _: crate::TaskRef, _: &mut Rng, obs: &mut [f32]) {
        (self.x, self.phase, self.t, self.current) = (5.0, 0, 0, None);
        obs[0] = self.observation();
    }
    fn step(&mut self, a: &[f32], _: &mut Rng, obs: &mut [f32]) -> crate::StepOutcome {
        self.x = (self.x + a[0].clamp(-1.0, 1.0)).clamp(0.0, 10.0);
        self.t += 1;
        let mut reward = 0.0;
        if self.phase < 2 && (self.x - Self::TARGETS[self.phase]).abs() <= 0.5 {
            self.phase += 1;
            self.current = None;
            if self.phase == 2 {
                reward = 150.0;
            }
        }
        obs[0] = self.observation();
        let success = self.phase == 2;
        crate::StepOutcome {
            reward,
            terminated: success,
            truncated: !success && self.t >= self.spec.horizon,
            success,
        }
    }
    fn observe(&self, obs: &mut [f32]) {
        obs[0] = self.observation();
    }
}

impl crate::GoalEnv for TwoPhaseLine {
    fn phases(&self) -> usize {
        2
    }
    fn phase(&self) -> usize {
        self.phase
    }
    fn achieved_goal(&self, out: &mut [f32]) {
        out[0] = self.x;
    }
    fn phase_endpoints(&self, p: usize, start: &mut [f32], target: &mut [f32]) {
        start[0] = if p == 0 { 5.0 } else { Self::TARGETS[0] };
        target[0] = Self::TARGETS[p];
    }
    fn context(&self, _: &mut [f32]) {}
    fn success_reward(&self) -> f32 {
        150.0
    }
    fn pursue(&mut self, goal: Option<&[f32]>) {
        self.pursued.push(goal.map(<[f32]>::to_vec));
        self.current = goal.map(|g| g[0]);
    }
}

impl crate::Perturbable for TwoPhaseLine {
    fn perturbation_space(&self) -> &crate::Space {
        &self.space
    }
    fn perturbation_obs(&self, out: &mut [f32]) {
        out[0] = self.x;
    }
    fn perturbation_obs_dim(&self) -> usize {
        1
    }
    fn perturb(&mut self, _: &[f32]) -> crate::Perturbation {
        crate::Perturbation::Accepted
    }
}

impl crate::Restore for TwoPhaseLine {
    type State = (f32, usize, usize);
    fn save_state(&self) -> Self::State {
        (self.x, self.phase, self.t)
    }
    fn restore_state(&mut self, s: &Self::State) {
        (self.x, self.phase, self.t) = *s;
    }
}

/// Stands still for its first `wait` steps, then moves greedily toward the
/// goal of its input (`obs ⊕ [goal ⊕ (goal − achieved)] × slots`, the unused
/// slots zero), and stands still again after `stop_after` steps if set;
/// records what it is shown.
#[derive(Default)]
struct SlowGreedy {
    wait: usize,
    stop_after: Option<usize>,
    steps: usize,
    seen: Vec<(Vec<f32>, f32, Vec<f32>, bool)>,
}

impl Agent for SlowGreedy {
    fn act(&mut self, input: &[f32], _: ActMode, _: &mut Rng, a: &mut [f32]) {
        self.steps += 1;
        let d: f32 = input[1..].chunks_exact(2).map(|pair| pair[1]).sum();
        let stopped = self.stop_after.is_some_and(|n| self.steps > n);
        a[0] = if self.steps <= self.wait || stopped || d.abs() < 1e-6 {
            0.0
        } else {
            d.signum()
        };
    }
    fn observe(&mut self, t: &Transition<'_>) {
        self.seen
            .push((t.obs.to_vec(), t.reward, t.next_obs.to_vec(), t.terminated));
    }
    fn train(&mut self, _: usize, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

/// Whether a two-phase-line input (`x ⊕ [g, g − x, …]`) pursues a phase target.
fn pursues_target(input: &[f32]) -> bool {
    TwoPhaseLine::TARGETS.contains(&input[1])
}

fn line_trainer(
    components: Components,
    depth: usize,
    wait: usize,
) -> Trainer<TwoPhaseLine, SlowGreedy, MidpointPlanner, CountingGenerator> {
    let cfg = TrainerConfig {
        components,
        depth,
        episodes_per_task: 1,
        ..Default::default()
    };
    let agent = SlowGreedy {
        wait,
        ..Default::default()
    };
    Trainer::new(
        TwoPhaseLine::new(),
        agent,
        MidpointPlanner::default(),
        CountingGenerator::default(),
        cfg,
        3,
    )
}

/// `GeneratorSchedule::PerPhase` proposes once per phase of a layer, for
/// the phase's target, and pays each proposal the mean time-cost reward of
/// its phase's sub-tasks; the paper's schedule proposes before every
/// sub-task and pays each its own; `generator_phases` limits either to the
/// phases it names.
#[test]
fn the_generator_proposes_per_phase_for_the_phase_mean_and_only_in_its_phases() {
    let time_cost = |tr: &Trainer<TwoPhaseLine, _, _, _>, s: &SegmentRecord| {
        GeneratorReward::TimeCost.of(s.success, s.cost as usize, subtask_budget(&tr.env, s.layer))
    };
    let mut every = line_trainer(Components::EATC, 2, 0);
    every.train_task().unwrap();
    let segs: Vec<_> = every.state().segments.iter().cloned().collect();
    assert!(segs.len() > 6, "{segs:?}");
    let paid: Vec<f32> = every.generator.rewards.iter().map(|r| r.0).collect();
    let own: Vec<f32> = segs.iter().map(|s| time_cost(&every, s)).collect();
    assert_eq!(every.generator.proposals, segs.len());
    assert_eq!(paid, own);

    let mut tr = line_trainer(Components::EATC, 2, 0);
    tr.cfg.generator_schedule = GeneratorSchedule::PerPhase;
    tr.train_task().unwrap();
    // three layers (2, 1, 0) of two phases; the greedy agent reaches each
    let g = &tr.generator;
    assert_eq!(g.proposals, 6, "{:?}", g.rewards);
    let last: Vec<bool> = g.rewards.iter().map(|r| r.1).collect();
    assert_eq!(last, [false, true].repeat(3));
    // the proposal's goal (after x and the start) is its phase's target
    let goals: Vec<f32> = g.states.iter().map(|s| s[2]).collect();
    assert_eq!(goals, TwoPhaseLine::TARGETS.repeat(3));
    // each layer's sub-tasks split into the two phases' runs, and each
    // reward is the mean of its run's time-cost rewards
    let segs: Vec<_> = tr.state().segments.iter().cloned().collect();
    assert!(segs.len() > 6, "{segs:?}");
    for (i, k) in [2usize, 1, 0].into_iter().enumerate() {
        let tc: Vec<f32> = segs
            .iter()
            .filter(|s| s.layer == k)
            .map(|s| time_cost(&tr, s))
            .collect();
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        let (r0, r1) = (g.rewards[2 * i].0, g.rewards[2 * i + 1].0);
        assert!(
            (1..tc.len()).any(|j| {
                (mean(&tc[..j]) - r0).abs() < 1e-6 && (mean(&tc[j..]) - r1).abs() < 1e-6
            }),
            "layer {k}: {tc:?} against {r0} {r1}"
        );
        assert!(r0 < 0.0 && r1 < 0.0, "reached sub-tasks pay below 0");
    }
    // `generator_phases` leaves phase 0 unperturbed: every proposal is for a
    // phase-1 sub-task (its goal between 8 and 2, below phase 0's start 5
    // or at its first split point 6.5), one reward each
    for per_phase in [false, true] {
        let mut t = line_trainer(Components::EATC, 2, 0);
        t.cfg.generator_phases = Some(vec![1]);
        if per_phase {
            t.cfg.generator_schedule = GeneratorSchedule::PerPhase;
        }
        t.train_task().unwrap();
        let g = &t.generator;
        let goals: Vec<f32> = g.states.iter().map(|s| s[2]).collect();
        assert!(g.proposals >= 3, "{goals:?}");
        assert_eq!(g.rewards.len(), g.proposals);
        assert!(goals.iter().all(|&x| x <= 5.0 || x == 6.5), "{goals:?}");
        if per_phase {
            assert_eq!(goals, [2.0; 3]);
        }
        let mut t = line_trainer(Components::EATC, 1, 0);
        t.cfg.generator_phases = Some(vec![2]);
        let e = t.train_task().unwrap_err().to_string();
        assert!(
            e.contains("trainer.generator_phases") && e.contains("phase 2"),
            "{e}"
        );
    }
    // with the paired reward the schedule is a configuration error
    tr.cfg.generator_reward = GeneratorReward::Counterfactual;
    let e = tr.cfg.validate().unwrap_err();
    assert!(e.contains("trainer.generator_schedule"), "{e}");
}

#[test]
fn test_protocol_waits_for_the_key_step_after_a_timed_out_phase() {
    // the agent dawdles 60 steps: longer than a phase's share of the horizon
    // (50) and than every sub-task budget; it must still be asked to reach
    // phase 0's target (x = 8) before being sent to phase 1's (x = 2)
    for (components, depth) in [(FLAT, 0), (Components::EATC, 1), (Components::EATC, 2)] {
        let mut tr = line_trainer(components, depth, 60);
        let task = crate::Env::spec(&tr.env).suite.task(Split::HeldOutEnv, 0);
        let ep = tr.eval_task(task, 0).unwrap();
        assert!(ep.success, "{components:?} depth {depth}: {ep:?}");
        assert_eq!(ep.steps, 60 + 3 + 6, "{components:?} depth {depth}");
        assert_eq!(ep.progress, 1.0);
    }
    // flat_episode (the baselines' test protocol) likewise
    let mut env = TwoPhaseLine::new();
    let mut agent = SlowGreedy {
        wait: 60,
        ..Default::default()
    };
    let mut rng = crate::rng_from_seed(0);
    let mut obs = [0.0];
    let task = crate::Env::spec(&env).suite.task(Split::HeldOutEnv, 0);
    crate::Env::reset(&mut env, task, &mut rng, &mut obs);
    let ep = flat_episode(&mut env, &mut agent, &mut rng, None, &mut |_| {});
    assert!(ep.success, "{ep:?}");
}

#[test]
fn evaluation_measures_how_much_of_the_last_phase_was_closed() {
    // phase 1 runs from x = 8 (its start endpoint) to x = 2: 6 to close
    let closure = |wait, stop_after| {
        let mut tr = line_trainer(FLAT, 0, wait);
        tr.agent.stop_after = stop_after;
        let task = crate::Env::spec(&tr.env).suite.task(Split::HeldOutEnv, 0);
        tr.eval_task(task, 0).unwrap().last_phase_closure
    };
    // solved: x ends within 0.5 of 2 (greedy steps of 1: x = 2)
    assert_eq!(closure(0, None), Some(1.0));
    // the key step at step 3 (x = 8), 3 steps back to x = 5, then it stops
    assert_eq!(closure(0, Some(6)), Some(0.5));
    // it stops on the key step: no progress in the last phase
    assert_eq!(closure(0, Some(3)), Some(0.0));
    // never moves: the last phase is never reached
    assert_eq!(closure(1000, None), None);
    // the report averages over the episodes that reached the last phase
    let mut tr = line_trainer(FLAT, 0, 0);
    tr.agent.stop_after = Some(6);
    let r = tr.evaluate(1).unwrap().heldout_env;
    assert_eq!(r.last_phase_episodes, 1);
    assert!((r.mean_last_phase_closure - 0.5).abs() < 1e-9, "{r:?}");
}

#[test]
fn a_key_step_bootstraps_into_the_next_goal_and_the_final_success_is_paid_once() {
    let mut tr = line_trainer(FLAT, 0, 0);
    tr.train_task().unwrap();
    let seen = &tr.agent.seen;
    // 3 steps to x = 8 (phase 0's target), 6 back to x = 2
    assert_eq!(seen.len(), 9, "{seen:?}");
    let scale = TrainerConfig::default().reward_scale;
    let (obs, r, next, terminated) = &seen[2];
    assert_eq!(obs[1], 8.0, "phase 0 pursues x = 8");
    assert!(!terminated, "the key step is no terminal: {seen:?}");
    assert_eq!(next[1], 2.0, "it bootstraps with phase 1's goal");
    assert!(
        (r - 150.0 * scale).abs() < 1e-6,
        "layer-0 sub-goal reward, scaled: {r}"
    );
    let (_, r, _, terminated) = seen.last().unwrap();
    assert!(*terminated);
    // env pays 150 for success; the layer-0 sub-goal reward (150) is not added
    assert!((r - 150.0 * scale).abs() < 1e-6, "paid once: {r}");
}

#[test]
fn per_phase_goal_slots_carry_each_phase_goal_in_its_own_slot() {
    // the two-phase line's input with a slot per phase: x ⊕ [g0, g0 − x] ⊕ [g1, g1 − x]
    let mut tr = line_trainer(FLAT, 0, 0);
    tr.cfg.goal_slots = GoalSlots::PerPhase;
    tr.cfg.hindsight = 1;
    tr.train_task().unwrap();
    let seen = &tr.agent.seen;
    // 3 steps to x = 8, 6 back to x = 2, each but the two phase-advancing
    // steps also stored once relabelled
    assert_eq!(seen.len(), 9 + 7, "{seen:?}");
    assert!(seen.iter().all(|(o, _, n, _)| o.len() == 5 && n.len() == 5));
    let (obs, _, next, terminated) = &seen[0];
    assert_eq!(obs, &[5.0, 8.0, 3.0, 0.0, 0.0], "phase 0's goal in slot 0");
    assert_eq!(next, &[6.0, 8.0, 2.0, 0.0, 0.0]);
    assert!(!terminated);
    // the key step (third real transition) bootstraps into slot 1 with phase 1's goal
    let key = seen
        .iter()
        .find(|(o, _, _, _)| o[0] == 7.0 && o[1] == 8.0)
        .expect("the key step from x = 7");
    assert_eq!(key.2, vec![8.0, 0.0, 0.0, 2.0, -6.0], "{key:?}");
    // every phase-1 input, relabelled or not, leaves slot 0 empty
    let phase1: Vec<_> = seen.iter().filter(|(o, _, _, _)| o[1] == 0.0).collect();
    assert_eq!(phase1.len(), 6 + 5, "{seen:?}");
    assert!(phase1
        .iter()
        .all(|(o, _, n, _)| o[1..3] == [0.0, 0.0] && n[1..3] == [0.0, 0.0]));
    // the test protocol reads the same layout: the slot-reading agent solves the task
    let task = crate::Env::spec(&tr.env).suite.task(Split::HeldOutEnv, 0);
    let ep = tr.eval_task(task, 0).unwrap();
    assert!(ep.success, "{ep:?}");
    // and the shared layout keeps one slot for both phases
    let mut tr = line_trainer(FLAT, 0, 0);
    tr.train_task().unwrap();
    assert!(tr.agent.seen.iter().all(|(o, _, _, _)| o.len() == 3));
    assert_eq!(
        InputLayout::of(&tr.env, GoalSlots::PerPhase, false).dim(),
        5,
        "obs 1 + 2 phases × (goal 1 + difference 1)"
    );
    assert_eq!(agent_input_dim(&tr.env), 3);
}

#[test]
fn input_layout_puts_a_goal_past_the_last_phase_in_the_last_slot() {
    let env = TwoPhaseLine::new();
    let layout = InputLayout::of(&env, GoalSlots::PerPhase, false);
    let mut out = [9.0; 5];
    layout.write(&[1.0], &[4.0], &[3.0], 7, true, &mut out);
    assert_eq!(out, [1.0, 0.0, 0.0, 4.0, 1.0]);
    let mut shared = [9.0; 3];
    InputLayout::of(&env, GoalSlots::Shared, false).write(
        &[1.0],
        &[4.0],
        &[3.0],
        1,
        true,
        &mut shared,
    );
    let mut plain = [0.0; 3];
    agent_input(&[1.0], &[4.0], &[3.0], &mut plain);
    assert_eq!(shared, plain);
    assert_eq!(plain, [1.0, 4.0, 1.0]);
}

#[test]
fn the_target_flag_tells_a_phase_target_from_an_interior_sub_goal() {
    // depth 1 on the two-phase line with the flag: x ⊕ [g, g − x, flag];
    // the phase targets (8, 2) carry 1, the midpoints (6.5, 5) 0, also in
    // the input a key step bootstraps into, and the test protocol reads the
    // same layout
    let mut tr = line_trainer(NO_EG, 1, 0);
    tr.cfg.target_flag = true;
    tr.train_task().unwrap();
    let seen = &tr.agent.seen;
    assert!(seen.len() > 10, "{seen:?}");
    let flag = |input: &[f32]| if pursues_target(input) { 1.0 } else { 0.0 };
    for (obs, _, next, _) in seen {
        assert_eq!(obs.len(), 4);
        assert_eq!(obs[3], flag(obs), "{obs:?}");
        assert_eq!(next[3], flag(next), "{next:?}");
    }
    assert!(seen
        .iter()
        .any(|(o, _, n, _)| o[1] == 8.0 && n[1] == 5.0 && n[3] == 0.0));
    assert!(seen
        .iter()
        .any(|(o, _, n, _)| o[1] == 8.0 && n[1] == 2.0 && n[3] == 1.0));
    assert_eq!(InputLayout::of(&tr.env, GoalSlots::Shared, true).dim(), 4);
    assert_eq!(InputLayout::of(&tr.env, GoalSlots::PerPhase, true).dim(), 7);
    let task = crate::Env::spec(&tr.env).suite.task(Split::HeldOutEnv, 0);
    assert!(tr.eval_task(task, 0).unwrap().success);
}

#[test]
fn every_sub_task_tells_the_environment_which_goal_the_agent_pursues() {
    // depth 1 on the two-phase line: per phase an interior midpoint, then the
    // phase target; the greedy agent reaches each in turn (layer 1, then 0);
    // the key step at 8 is told midpoint 5 before its bootstrap input is
    // observed, and the sub-task for 5 tells it again as it starts
    let mut tr = line_trainer(NO_EG, 1, 0);
    tr.train_task().unwrap();
    let p = &tr.env.pursued;
    let (g65, g5) = (Some(vec![6.5]), Some(vec![5.0]));
    assert_eq!(
        p,
        &[g65, None, g5.clone(), g5, None, None, None],
        "layer 1: midpoint 6.5, target 8, midpoint 5, target 2; layer 0: the two targets"
    ); // with the shaping kept on the phase targets nothing is pursued
    let mut tr = line_trainer(NO_EG, 1, 0);
    tr.cfg.subgoal_shaping = false;
    tr.train_task().unwrap();
    assert!(tr.env.pursued.iter().all(Option::is_none));
}

#[test]
fn a_phase_the_planner_does_not_split_is_pursued_as_its_target_alone() {
    // depth 1 on the two-phase line with sub-goals in phase 1 only: layer 1
    // pursues phase 0's target (8) directly, then midpoint 5 and target 2
    let mut tr = line_trainer(NO_EG, 1, 0);
    tr.cfg.subgoal_phases = Some(vec![1]);
    tr.train_task().unwrap();
    let g5 = Some(vec![5.0]);
    assert_eq!(
        tr.env.pursued,
        [None, g5.clone(), g5, None, None, None],
        "layer 1: target 8, midpoint 5, target 2; layer 0: the two targets"
    );
    // and phase 0 only: midpoint 6.5 and target 8, then target 2 directly
    let mut tr = line_trainer(NO_EG, 1, 0);
    tr.cfg.subgoal_phases = Some(vec![0]);
    tr.train_task().unwrap();
    assert_eq!(
        tr.env.pursued,
        [Some(vec![6.5]), None, None, None, None],
        "layer 1: midpoint 6.5, target 8, target 2; layer 0: the two targets"
    );
    // the target of an unsplit phase has the budget of all its segments: a
    // dawdler waiting 40 steps (more than one layer-1 budget of 25, less
    // than the phase's two) still reaches phase 0's target in layer 1
    let mut tr = line_trainer(NO_EG, 1, 40);
    tr.cfg.subgoal_phases = Some(vec![1]);
    tr.cfg.max_replans = 0;
    tr.train_task().unwrap();
    let first = tr.state().segments.front().unwrap();
    assert_eq!((first.layer, first.end.as_slice()), (1, &[8.0][..]));
    assert!(first.success && first.cost == 43.0, "{first:?}");
    // REACH inserts no midpoint into an unsplit phase: an agent that never
    // moves fails phase 0's target at both layers without a retry, where
    // with every phase split each layer is re-planned twice
    for (phases, replans) in [(Some(vec![1]), 0), (None, 4)] {
        let mut tr = line_trainer(NO_EG, 1, 1000);
        tr.cfg.subgoal_phases = phases;
        tr.train_task().unwrap();
        assert_eq!(tr.take_counters().replans, replans);
    }
    // the test protocol follows the same sequence (nothing learned, so no
    // bootstrap input is built at the key step)
    let mut tr = line_trainer(NO_EG, 1, 0);
    tr.cfg.subgoal_phases = Some(vec![1]);
    let task = crate::Env::spec(&tr.env).suite.task(Split::HeldOutEnv, 0);
    tr.env.pursued.clear();
    assert!(tr.eval_task(task, 0).unwrap().success);
    assert_eq!(tr.env.pursued, [None, Some(vec![5.0]), None]);
    // a phase the environment does not have is an error naming the field
    let mut tr = line_trainer(NO_EG, 1, 0);
    tr.cfg.subgoal_phases = Some(vec![2]);
    let e = tr.train_task().unwrap_err().to_string();
    assert!(
        e.contains("trainer.subgoal_phases") && e.contains("phase 2"),
        "{e}"
    );
}

#[test]
fn a_chained_sub_goal_bootstraps_into_the_next_goal_of_its_phase() {
    // depth 1 on the two-phase line, observing the pursued goal (−1 for a
    // phase target): the step that reaches phase 0's midpoint 6.5 pays the
    // sub-goal reward; chained, it bootstraps from the input for phase 0's
    // target 8, observed as that sub-task starts; unchained it is a terminal
    for chain in [true, false] {
        let mut tr = line_trainer(NO_EG, 1, 0);
        tr.env.observe_pursued = true;
        tr.cfg.chain_subgoals = chain;
        tr.train_task().unwrap();
        let seen = &tr.agent.seen;
        let reach: Vec<_> = seen
            .iter()
            .filter(|(o, r, _, _)| o[1] == 6.5 && *r > 0.5)
            .collect();
        assert_eq!(reach.len(), 1, "{seen:?}");
        let (_, _, next, terminated) = reach[0];
        if chain {
            assert!(!terminated);
            assert_eq!((next[0], next[1]), (-1.0, 8.0), "{next:?}");
        } else {
            assert!(terminated);
            assert_eq!((next[0], next[1]), (6.5, 6.5), "{next:?}");
        }
        // the key step bootstraps into phase 1 either way, and the final
        // success stays a terminal
        assert!(seen
            .iter()
            .any(|(o, _, n, t)| o[1] == 8.0 && n[1] == 5.0 && !t));
        assert!(seen
            .iter()
            .any(|(o, r, _, t)| o[1] == 2.0 && *r > 0.5 && *t));
    }
}

#[test]
fn a_sub_goal_already_within_reach_is_counted_and_skipped_when_asked() {
    // depth 3 on the two-phase line: phase 0's first bottom-layer sub-goal,
    // 5.375, lies within the tolerance 0.5 of the start x = 5
    for skip in [false, true] {
        let mut tr = line_trainer(NO_EG, 3, 0);
        tr.cfg.skip_reached_subgoals = skip;
        tr.train_task().unwrap();
        let c = tr.take_counters();
        assert!(c.subgoals_already_reached >= 1, "{c:?}");
        let pursued = tr.agent.seen.iter().any(|(o, _, _, _)| o[1] == 5.375);
        assert_eq!(pursued, !skip, "skip {skip}");
        // the test protocol skips it too
        let task = crate::Env::spec(&tr.env).suite.task(Split::HeldOutEnv, 0);
        tr.env.pursued.clear();
        assert!(tr.eval_task(task, 0).unwrap().success);
        assert_eq!(tr.env.pursued.contains(&Some(vec![5.375])), !skip);
    }
}

#[test]
fn every_input_is_observed_after_the_environment_is_told_the_pursued_goal() {
    // the two-phase line observing the goal it is told to pursue (−1 for a
    // phase target) at depth 1: each stored input, the first of a sub-task
    // and the one a key step bootstraps into included, shows the goal of the
    // sub-task it belongs to, as an environment that describes the pursued
    // goal in its observation (the pusher's push phase) needs
    let mut tr = line_trainer(NO_EG, 1, 0);
    tr.env.observe_pursued = true;
    tr.train_task().unwrap();
    let seen = &tr.agent.seen;
    let shown = |input: &[f32]| {
        if pursues_target(input) {
            -1.0
        } else {
            input[1]
        }
    };
    assert!(seen.len() > 10, "{seen:?}");
    for (obs, _, next, _) in seen {
        assert_eq!(obs[0], shown(obs), "{obs:?} in {seen:?}");
        assert_eq!(next[0], shown(next), "{next:?} in {seen:?}");
    }
    // layer 1's key step at x = 8 bootstraps into phase 1's midpoint 5
    assert!(
        seen.iter()
            .any(|(o, _, n, _)| o[1] == 8.0 && n[1] == 5.0 && n[0] == 5.0),
        "{seen:?}"
    );
}

/// Proposes every midpoint 1.5 beyond the segment's end: on the two-phase
/// line phase 0's sub-goal is x = 9.5, past its target x = 8. Its cost
/// model is the distance, or a constant with `flat_cost`.
#[derive(Default)]
struct Beyond {
    flat_cost: bool,
}
impl Planner for Beyond {
    fn propose(
        &mut self,
        _: &[f32],
        b: &[f32],
        _: &[f32],
        _: ActMode,
        _: &mut Rng,
        out: &mut [f32],
    ) {
        out[0] = b[0] + 1.5;
    }
    fn segment_cost(&self, a: &[f32], b: &[f32], _: &[f32]) -> f32 {
        if self.flat_cost {
            1.0
        } else {
            crate::euclidean(a, b)
        }
    }
    fn train(
        &mut self,
        _: &[MidpointSample],
        _: &[SegmentRecord],
        _: &mut Rng,
    ) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

/// `no-eg` at depth 1 on the two-phase line with the [`Beyond`] planner.
fn beyond_trainer() -> Trainer<TwoPhaseLine, SlowGreedy, Beyond, CountingGenerator> {
    let cfg = TrainerConfig {
        components: NO_EG,
        depth: 1,
        episodes_per_task: 1,
        ..Default::default()
    };
    Trainer::new(
        TwoPhaseLine::new(),
        SlowGreedy::default(),
        Beyond::default(),
        CountingGenerator::default(),
        cfg,
        3,
    )
}

#[test]
fn a_key_step_passed_on_the_way_to_an_interior_sub_goal_bootstraps_into_the_next_phase() {
    let mut tr = beyond_trainer();
    tr.train_task().unwrap();
    let seen = &tr.agent.seen;
    // layer 1 runs first: 5 -> 6 -> 7 -> 8 toward the sub-goal 9.5, and
    // x = 8 completes phase 0 on the third step
    let (obs, _, next, terminated) = &seen[2];
    assert_eq!(obs[1], 9.5, "pursues the interior sub-goal: {seen:?}");
    assert!(!terminated, "{seen:?}");
    // phase 1's first sub-goal on layer 1 is 2 + 1.5
    assert_eq!(
        next[1], 3.5,
        "bootstraps with the next phase's first sub-goal: {seen:?}"
    );
}

#[test]
fn hindsight_relabels_store_extra_transitions_with_achieved_goals() {
    let mut plain = line_trainer(FLAT, 0, 0);
    plain.train_task().unwrap();
    let mut her = line_trainer(FLAT, 0, 0);
    her.cfg.hindsight = 2;
    her.train_task().unwrap();
    // phase 0: 3 steps, phase 1: 6; the last step of each changes the phase
    // (its achieved goal is the next phase's) and is not relabelled
    let relabelled = her.agent.seen.len() - plain.agent.seen.len();
    assert_eq!(relabelled, 2 * (2 + 5), "{:?}", her.agent.seen);
    assert_eq!(her.env_steps(), plain.env_steps(), "relabels take no steps");
    // a relabel whose goal is the next achieved position is a reached sub-goal
    assert!(her.agent.seen.iter().any(|(o, r, n, t)| *t
        && (o[1] - n[0]).abs() < 0.5
        && *r > 0.0
        && o[1] != 8.0
        && o[1] != 2.0));
}

#[test]
fn a_constant_sub_goal_reward_pays_every_layer_what_a_phase_target_pays() {
    // depth 1 on the two-phase line: every interior sub-goal is a layer-1
    // one; with halving it pays 150/2, with `constant` 150 (scaled), and
    // hindsight relabels follow the same rule as the sub-task they come from
    let interior_rewards = |rule: SubgoalReward, hindsight: usize| {
        let mut tr = line_trainer(Components::EATC, 1, 0);
        tr.cfg.subgoal_reward = rule;
        tr.cfg.hindsight = hindsight;
        tr.train_task().unwrap();
        let scale = tr.cfg.reward_scale;
        let mut paid: Vec<f32> = tr
            .agent
            .seen
            .iter()
            .filter(|(o, r, _, t)| *t && *r > 0.0 && o[1] != 8.0 && o[1] != 2.0)
            .map(|(_, r, _, _)| r / scale)
            .collect();
        paid.dedup_by(|a, b| (*a - *b).abs() < 1e-3);
        paid
    };
    let near = |r: &f32, x: f32| (r - x).abs() < 1e-3;
    for hindsight in [0, 2] {
        // layer 1's sub-goals pay 75; relabels of the layer-0 pass pay 150
        let halving = interior_rewards(SubgoalReward::Halving, hindsight);
        assert!(halving.iter().any(|r| near(r, 75.0)), "{halving:?}");
        assert!(
            halving
                .iter()
                .all(|r| near(r, 75.0) || (hindsight > 0 && near(r, 150.0))),
            "{halving:?}"
        );
        let constant = interior_rewards(SubgoalReward::Constant, hindsight);
        assert!(
            !constant.is_empty() && constant.iter().all(|r| near(r, 150.0)),
            "{constant:?}"
        );
    }
    let cfg: TrainerConfig = serde_json::from_str(r#"{"subgoal_reward": "constant"}"#).unwrap();
    assert_eq!(cfg.subgoal_reward, SubgoalReward::Constant);
    assert_eq!(
        TrainerConfig::default().subgoal_reward,
        SubgoalReward::Constant
    );
}

#[test]
fn a_bisecting_test_tree_asks_the_planner_nothing() {
    let mut tr = trainer(Components::EATC, 2);
    tr.evaluate(2).unwrap();
    let asked = tr.planner.proposals;
    assert!(asked > 0, "the default test tree is the planner's");
    tr.cfg.test_tree = TestTree::Bisect;
    let bisected = tr.evaluate(2).unwrap();
    assert_eq!(
        tr.planner.proposals, asked,
        "no proposal for a bisecting tree"
    );
    // the reference planner bisects too: the same report either way
    tr.cfg.test_tree = TestTree::Planner;
    assert_eq!(tr.evaluate(2).unwrap(), bisected);
}

#[test]
fn components_are_not_among_the_serialised_settings() {
    let cfg = TrainerConfig {
        components: FLAT,
        depth: 1,
        ..Default::default()
    };
    let json = serde_json::to_value(&cfg).unwrap();
    assert!(json.get("components").is_none(), "{json}");
    let back: TrainerConfig = serde_json::from_value(json).unwrap();
    assert_eq!(back.depth, 1);
    assert_eq!(back.components, Components::EATC, "the default");
    let e = serde_json::from_str::<TrainerConfig>(r#"{"components": {"planner": false}}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `components`"), "{e}");
}

#[test]
fn the_cheaper_test_tree_keeps_a_proposal_only_where_the_cost_model_prefers_it() {
    let mut tr = beyond_trainer();
    // phase 0's test tree from x = 5 to x = 8: its one midpoint
    let midpoint = |tr: &mut Trainer<_, _, _, _>, tree| {
        tr.cfg.test_tree = tree;
        let mut pending = Vec::new();
        let t = tr
            .build_tree(
                &[5.0],
                &[8.0],
                &[],
                ActMode::Deterministic,
                false,
                &mut pending,
                0,
            )
            .unwrap();
        t.point(1)[0]
    };
    assert_eq!(midpoint(&mut tr, TestTree::Planner), 9.5);
    assert_eq!(midpoint(&mut tr, TestTree::Bisect), 6.5);
    // the detour 5 -> 9.5 -> 8 costs 6 by distance, the midpoint 3
    assert_eq!(midpoint(&mut tr, TestTree::Cheaper), 6.5);
    // a cost model that cannot tell them apart keeps the planner's mean
    tr.planner.flat_cost = true;
    assert_eq!(midpoint(&mut tr, TestTree::Cheaper), 9.5);
}

/// A generator that proposes nothing (b = 0: the obstacle stays) and records
/// its rewards.
#[derive(Default)]
struct StillGenerator(Vec<f32>);

impl EnvGenerator for StillGenerator {
    fn propose(&mut self, _: &[f32], _: ActMode, _: &mut Rng, b: &mut [f32]) {
        b.fill(0.0);
    }
    fn reward(&mut self, r_e: f32, _: bool) {
        self.0.push(r_e);
    }
    fn train(&mut self, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

/// A finished EAT-C run of `steps` on the point task with generator `g`
/// and generator reward `reward` (depth 1, one episode per task, seed 5).
fn point_run<G: EnvGenerator>(
    g: G,
    reward: GeneratorReward,
    steps: u64,
) -> Trainer<PointEnv, GreedyAgent, MidpointPlanner, G> {
    let cfg = TrainerConfig {
        components: Components::EATC,
        depth: 1,
        total_env_steps: steps,
        episodes_per_task: 1,
        generator_reward: reward,
        ..Default::default()
    };
    let mut t = Trainer::new(
        PointEnv::new(1),
        GreedyAgent::default(),
        MidpointPlanner::default(),
        g,
        cfg,
        5,
    );
    while !t.done() {
        t.train_task().unwrap();
    }
    t
}

/// `Counterfactual` pays a proposal what it changed: with the same seed the
/// training run is step for step the one `time-cost` makes (the
/// counterfactual sub-tasks use a copy of the RNG and store nothing), each
/// reward is the `time-cost` one minus an unperturbed run's, and a proposal
/// that changes nothing earns exactly 0 with no counterfactual run.
#[test]
fn the_counterfactual_generator_reward_pays_only_what_a_proposal_changed() {
    let run = |reward: GeneratorReward| {
        let mut t = point_run(CountingGenerator::default(), reward, 3_000);
        let c = t.take_counters();
        (
            t.state().env_steps,
            t.agent.observed,
            t.generator.rewards,
            c,
        )
    };
    let (steps_tc, observed_tc, tc, c_tc) = run(GeneratorReward::TimeCost);
    let (steps_cf, observed_cf, cf, c_cf) = run(GeneratorReward::Counterfactual);
    assert_eq!((steps_cf, observed_cf), (steps_tc, observed_tc));
    assert_eq!(tc.len(), cf.len());
    assert_eq!(c_tc.counterfactual_steps, 0);
    assert!(c_cf.counterfactual_steps > 0);
    // the unperturbed run's reward, recovered, is a time-cost reward
    let mut differ = 0;
    for ((r_tc, _), (r_cf, _)) in tc.iter().zip(&cf) {
        let base = r_tc - r_cf;
        assert!(
            (-1.0..=0.0).contains(&base) && (-1.0..=1.0).contains(r_cf),
            "{r_tc} {r_cf}"
        );
        differ += usize::from(r_cf.abs() > 1e-6);
    }
    assert!(differ > 0, "no proposal changed a sub-task's length");
    assert!(
        cf.iter().zip(&tc).any(|((a, _), (b, _))| a != b),
        "the counterfactual reward equals the time-cost one"
    );

    let mut t = point_run(
        StillGenerator::default(),
        GeneratorReward::Counterfactual,
        1_000,
    );
    assert!(!t.generator.0.is_empty());
    assert!(
        t.generator.0.iter().all(|&r| r == 0.0),
        "{:?}",
        t.generator.0
    );
    assert_eq!(t.take_counters().counterfactual_steps, 0);
}

/// [`GreedyAgent`]'s actions, counting the modes it is asked to act in.
#[derive(Default)]
struct ModeCounter {
    greedy: GreedyAgent,
    deterministic: usize,
    explore: usize,
}

impl Agent for ModeCounter {
    fn act(&mut self, input: &[f32], mode: ActMode, rng: &mut Rng, a: &mut [f32]) {
        match mode {
            ActMode::Deterministic => self.deterministic += 1,
            ActMode::Explore => self.explore += 1,
        }
        self.greedy.act(input, mode, rng, a);
    }
    fn observe(&mut self, t: &Transition<'_>) {
        self.greedy.observe(t);
    }
    fn train(&mut self, steps: usize, rng: &mut Rng) -> Result<Stats, TrainError> {
        self.greedy.train(steps, rng)
    }
}

#[test]
fn sampled_test_actions_ask_the_agent_to_explore_and_store_nothing() {
    for (actions, sampled) in [(TestActions::Mean, false), (TestActions::Sample, true)] {
        let cfg = TrainerConfig {
            components: Components::EATC,
            depth: 2,
            test_actions: actions,
            ..Default::default()
        };
        let mut tr = Trainer::new(
            PointEnv::new(1),
            ModeCounter::default(),
            MidpointPlanner::default(),
            CountingGenerator::default(),
            cfg,
            5,
        );
        let report = tr.evaluate(3).unwrap();
        assert!(report.heldout_env.mean_steps > 0.0);
        let a = &tr.agent;
        assert!(a.deterministic + a.explore > 0);
        assert_eq!(
            a.explore > 0,
            sampled,
            "{actions:?}: {} explore calls",
            a.explore
        );
        assert_eq!(
            a.deterministic > 0,
            !sampled,
            "{actions:?}: {} deterministic calls",
            a.deterministic
        );
        assert_eq!(
            a.greedy.observed, 0,
            "{actions:?}: evaluation stored transitions"
        );
        assert_eq!(
            tr.env_steps(),
            0,
            "{actions:?}: evaluation counted env steps"
        );
    }
}

#[test]
fn a_scripted_generator_policy_proposes_in_place_of_the_learned_generator() {
    let mut learned = trainer(Components::EATC, 1);
    learned.train_task().unwrap();
    let c = learned.take_counters();
    assert!(c.proposals > 0);
    assert_eq!(learned.generator.proposals as u64, c.proposals);
    assert!(learned.generator.updates > 0);

    let mut tr = trainer(Components::EATC, 1);
    tr.cfg.generator_policy = super::GeneratorPolicy::Scripted;
    tr.train_task().unwrap();
    let before = tr.state().last_theta0.clone().unwrap();
    let c = tr.take_counters();
    assert!(c.proposals > 0, "the trainer still proposes");
    // the learned generator neither proposes, nor is rewarded, nor learns
    assert_eq!(tr.generator.proposals, 0);
    assert!(tr.generator.rewards.is_empty());
    assert_eq!(tr.generator.updates, 0);
    // the scripted proposal (+1, +1) moved the obstacle up and to the right
    let after = tr.state().last_theta[0].clone().unwrap();
    assert!(
        after[0] > before[0] && after[1] > before[1],
        "{before:?} -> {after:?}"
    );
}

#[test]
fn the_scripted_rate_doses_the_scripted_adversary() {
    // the share of layers whose proposal moved the obstacle
    let moved = |rate: f32| {
        let mut tr = trainer(Components::EATC, 0);
        tr.cfg.generator_policy = super::GeneratorPolicy::Scripted;
        tr.cfg.scripted_rate = rate;
        let (mut moved, mut n) = (0, 0);
        for _ in 0..200 {
            tr.train_task().unwrap();
            let before = tr.state().last_theta0.clone().unwrap();
            let after = tr.state().last_theta[0].clone().unwrap();
            moved += usize::from(after != before);
            n += 1;
        }
        moved as f32 / n as f32
    };
    assert_eq!(moved(1.0), 1.0);
    assert_eq!(moved(0.0), 0.0);
    let quarter = moved(0.25);
    assert!((0.15..0.35).contains(&quarter), "{quarter}");
    let mut cfg = TrainerConfig {
        scripted_rate: 1.5,
        ..Default::default()
    };
    assert!(cfg
        .validate()
        .unwrap_err()
        .contains("trainer.scripted_rate"));
    cfg.scripted_rate = 0.5;
    assert!(cfg.validate().is_ok());
}
