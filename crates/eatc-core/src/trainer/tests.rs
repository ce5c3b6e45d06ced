//! Unit tests of the orchestrator on the reference implementations of
//! [`crate::testing`].

use super::episode::charge_midpoints;
use super::*;
use crate::testing::{CountingGenerator, GreedyAgent, MidpointPlanner, PointEnv};
use crate::{SubgoalTree, Transition};

fn trainer(
    method: Method,
    depth: usize,
) -> Trainer<PointEnv, GreedyAgent, MidpointPlanner, CountingGenerator> {
    let cfg = TrainerConfig {
        method,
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
    let mids = charge_midpoints(&pending, &[t], &measured, &[], |a, b| {
        10.0 * (a[0] - b[0]).abs()
    });
    assert_eq!(mids.len(), 3);
    assert_eq!((mids[0].layer, mids[0].cost), (1, 12.0));
    assert_eq!((mids[1].layer, mids[1].cost), (2, 3.0));
    assert_eq!((mids[2].layer, mids[2].cost), (2, 20.0));
    assert_eq!(
        (mids[2].a.clone(), mids[2].b.clone()),
        (vec![2.0], vec![4.0])
    );
}

#[test]
fn episode_builds_every_layer_and_records_planner_data() {
    let mut tr = trainer(Method::Eatc, 2);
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
        method: Method::Eatc,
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
    // each attempt ends in exactly one failed segment: 3 attempts of layer 1
    // (a temporary sub-goal next to the start may be "reached" on the way) and
    // the single attempt of layer 0
    let failures = |k| {
        tr.state()
            .segments
            .iter()
            .filter(|s| s.layer == k && !s.success)
            .count()
    };
    assert_eq!((failures(1), failures(0)), (3, 1));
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
        method: Method::Eatc,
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
    for method in Method::ALL {
        let mut tr = trainer(method, 2);
        tr.train_task().unwrap();
        let c = tr.take_counters();
        assert_eq!(
            tr.generator.proposals > 0,
            method.uses_generator(),
            "{method}: generator calls"
        );
        assert_eq!(c.proposals > 0, method.uses_generator(), "{method}");
        assert_eq!(
            tr.planner.proposals > 0,
            method.uses_planner(),
            "{method}: planner calls"
        );
        let layers: std::collections::BTreeSet<_> =
            tr.state().segments.iter().map(|s| s.layer).collect();
        let want: Vec<usize> = match (method.uses_planner(), method.bottom_up()) {
            (true, true) => vec![0, 1, 2],
            (true, false) => vec![2], // SGT-PG: the bottom layer only
            (false, _) => vec![0],
        };
        assert_eq!(
            layers.into_iter().collect::<Vec<_>>(),
            want,
            "{method}: layers"
        );
    }
}

#[test]
fn greedy_agent_solves_evaluation_and_evaluation_leaves_training_unchanged() {
    let mut a = trainer(Method::Eatc, 2);
    let mut b = trainer(Method::Eatc, 2);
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
fn sgt_pg_charges_coarse_midpoints_with_the_bottom_layer_they_span() {
    let mut tr = trainer(Method::SgtPg, 2);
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
