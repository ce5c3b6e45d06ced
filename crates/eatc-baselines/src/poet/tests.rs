//! POET's mechanisms, each with fixed seeds on the point environment.

use super::*;
use eatc_core::testing::PointEnv;
use eatc_core::trainer::{load_json, save_json, Strategy, TrainerConfig};
use eatc_core::{
    ActMode, Agent, EnvGenerator, EnvParams, Persist, PersistError, Rng, Space, Stats, TrainError,
    Transition,
};
use rand::Rng as _;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A goal-seeking agent with a learnable gain: moves `gain` of the way the
/// greedy agent would (so a small gain does not arrive within the horizon),
/// with exploration noise; every update raises the gain by `rate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct GainAgent {
    gain: f32,
    rate: f32,
    observed: u64,
    updates: u64,
}

impl GainAgent {
    fn new(gain: f32, rate: f32) -> Self {
        GainAgent {
            gain,
            rate,
            observed: 0,
            updates: 0,
        }
    }
}

impl Agent for GainAgent {
    fn act(&mut self, input: &[f32], mode: ActMode, rng: &mut Rng, action: &mut [f32]) {
        let d = &input[input.len() - action.len()..];
        for (a, d) in action.iter_mut().zip(d) {
            let noise = if mode == ActMode::Explore {
                rng.random_range(-0.05..0.05)
            } else {
                0.0
            };
            *a = (d / 0.05).clamp(-1.0, 1.0) * self.gain + noise;
        }
    }
    fn observe(&mut self, _t: &Transition<'_>) {
        self.observed += 1;
    }
    fn train(&mut self, steps: usize, _rng: &mut Rng) -> Result<Stats, TrainError> {
        self.updates += steps as u64;
        self.gain = (self.gain + self.rate * steps as f32).min(1.0);
        Ok(Stats(vec![("losses/critic".into(), self.gain as f64)]))
    }
}

impl Persist for GainAgent {
    fn save(&self, dir: &Path) -> Result<(), PersistError> {
        save_json(dir, "gain_agent.json", self)
    }
    fn load(&mut self, dir: &Path) -> Result<(), PersistError> {
        *self = load_json(dir, "gain_agent.json")?;
        Ok(())
    }
}

fn factory(gain: f32, rate: f32) -> MakeAgent<GainAgent> {
    Box::new(move |_rng: &mut Rng| Ok(GainAgent::new(gain, rate)))
}

fn trainer(steps: u64) -> TrainerConfig {
    TrainerConfig {
        components: crate::Method::Poet.components(),
        total_env_steps: steps,
        ..TrainerConfig::default()
    }
}

fn poet(gain: f32, rate: f32, cfg: PoetConfig, seed: u64) -> Poet<PointEnv, GainAgent> {
    Poet::new(
        PointEnv::new(3),
        factory(gain, rate),
        cfg,
        trainer(1_000_000),
        seed,
    )
    .expect("valid POET")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("eatc-poet-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

#[test]
fn config_defaults_follow_table_4_and_errors_name_the_field() {
    let c = PoetConfig::default();
    assert_eq!(
        (c.max_envs, c.max_children, c.novelty_k, c.n_transfer),
        (40, 8, 6, 25)
    );
    assert_eq!(
        (
            c.reproduction_threshold,
            c.mc_low,
            c.mc_high,
            c.mutation_step
        ),
        (80.0, 10.0, 130.0, 0.1)
    );
    assert!(c.validate().is_ok());
    let bad = PoetConfig {
        mc_low: 200.0,
        ..c.clone()
    };
    let e = bad.validate().unwrap_err();
    assert!(
        e.starts_with("poet.mc_low = 200 (must be < poet.mc_high"),
        "{e}"
    );
    let e = PoetConfig {
        max_children: 0,
        ..c.clone()
    }
    .validate()
    .unwrap_err();
    assert!(e.contains("poet.max_children = 0"), "{e}");
    let e = PoetConfig {
        mutation_step: 0.0,
        ..c.clone()
    }
    .validate()
    .unwrap_err();
    assert!(e.contains("poet.mutation_step = 0"), "{e}");
    // serde: defaults fill missing fields, unknown fields are refused
    let parsed: PoetConfig = serde_json::from_str(r#"{"max_active": 4}"#).expect("parses");
    assert_eq!(parsed.max_active, 4);
    assert_eq!(parsed.capacity(), 4);
    assert!(serde_json::from_str::<PoetConfig>(r#"{"max_env": 4}"#).is_err());
    // the strategy refuses a bad configuration
    let r = Poet::new(PointEnv::new(0), factory(1.0, 0.0), bad, trainer(10), 0);
    assert!(r.is_err());
}

#[test]
fn mutation_stays_within_bounds_and_steps_by_the_configured_amount() {
    let env = PointEnv::new(0);
    let (low, high) = env.param_space().bounds().expect("box");
    let (low, high) = (low.to_vec(), high.to_vec());
    let mut rng = eatc_core::rng_from_seed(11);
    let step = 0.1;
    let mut clipped = 0;
    for _ in 0..500 {
        let mut parent = vec![0.0; 4];
        env.param_space().sample(&mut rng, &mut parent);
        let child = mutate(&parent, &low, &high, step, &mut rng);
        assert!(
            env.param_space().contains(&child),
            "{child:?} out of bounds"
        );
        let mut moved = false;
        for i in 0..4 {
            let s = step * (high[i] - low[i]);
            let d = (child[i] - parent[i]).abs();
            let at_bound = child[i] == low[i] || child[i] == high[i];
            if d > 1e-6 {
                moved = true;
            }
            if (d - s).abs() < 1e-5 || d < 1e-6 {
                continue;
            }
            // only a clip at a bound shortens a step
            assert!(
                at_bound && d < s,
                "step {d} of parameter {i}, expected 0 or {s}"
            );
            clipped += 1;
        }
        assert!(moved, "a child must differ from its parent");
    }
    assert!(
        clipped > 0,
        "the bounds were never reached: clipping untested"
    );
}

#[test]
fn novelty_ranks_a_far_theta_above_a_near_one() {
    let low = [0.1, 0.1, 0.02, 0.02];
    let high = [0.9, 0.9, 0.2, 0.2];
    let archive = vec![
        vec![0.5, 0.5, 0.1, 0.1],
        vec![0.55, 0.5, 0.1, 0.1],
        vec![0.2, 0.8, 0.05, 0.05],
    ];
    let near = [0.52, 0.5, 0.1, 0.1];
    let far = [0.9, 0.1, 0.2, 0.2];
    assert!(novelty(&far, &archive, 2, &low, &high) > novelty(&near, &archive, 2, &low, &high));
    // k nearest only: with k = 1 the near θ is 0.02 / 0.8 from its neighbour
    let n1 = novelty(&near, &archive, 1, &low, &high);
    assert!((n1 - 0.025).abs() < 1e-5, "{n1}");
    // k larger than the archive averages over all of it
    let all = novelty(&near, &archive, 10, &low, &high);
    let mean = archive
        .iter()
        .map(|a| scaled_distance(&near, a, &low, &high))
        .sum::<f32>()
        / 3.0;
    assert!((all - mean).abs() < 1e-6);
    assert_eq!(novelty(&near, &[], 3, &low, &high), f32::INFINITY);
}

#[test]
fn minimal_criterion_rejects_too_easy_and_too_hard_children() {
    assert_eq!(minimal_criterion(5.0, 10.0, 130.0), Verdict::TooHard);
    assert_eq!(minimal_criterion(10.0, 10.0, 130.0), Verdict::Pass);
    assert_eq!(minimal_criterion(130.0, 10.0, 130.0), Verdict::Pass);
    assert_eq!(minimal_criterion(131.0, 10.0, 130.0), Verdict::TooEasy);
    assert_eq!(minimal_criterion(f32::NAN, 10.0, 130.0), Verdict::TooHard);

    let cfg = PoetConfig {
        reproduction_threshold: 0.0,
        max_admitted: 1,
        max_active: 20,
        ..PoetConfig::default()
    };
    // (agent gain, expected outcome that must occur)
    let cases = [
        (0.0, ChildOutcome::TooHard),
        (1.0, ChildOutcome::TooEasy),
        (0.02, ChildOutcome::Admitted),
    ];
    for (gain, expected) in cases {
        let mut p = poet(gain, 0.0, cfg.clone(), 5);
        // a small obstacle in a corner: easy for a greedy agent
        p.state.pairs[0].theta = vec![0.15, 0.15, 0.02, 0.02];
        let r = p.reproduce().expect("reproduction");
        assert_eq!(r.parents, vec![0]);
        assert_eq!(r.children.len(), cfg.max_children);
        let mut seen = false;
        for c in &r.children {
            seen |= c.outcome == expected;
            let s = c.score.unwrap_or(f32::NAN);
            match c.outcome {
                ChildOutcome::TooHard => assert!(s.is_nan() || s < cfg.mc_low, "{c:?}"),
                ChildOutcome::TooEasy => assert!(s > cfg.mc_high, "{c:?}"),
                ChildOutcome::Admitted | ChildOutcome::NotAdmitted => {
                    assert!((cfg.mc_low..=cfg.mc_high).contains(&s), "{c:?}");
                    assert!(c.novelty.is_some());
                }
                ChildOutcome::Infeasible | ChildOutcome::Duplicate => {}
            }
        }
        assert!(
            seen,
            "gain {gain}: no {expected:?} child in {:#?}",
            r.children
        );
        let admitted: Vec<_> = r
            .children
            .iter()
            .filter(|c| c.outcome == ChildOutcome::Admitted)
            .collect();
        assert_eq!(p.pairs().len(), 1 + admitted.len());
        assert_eq!(p.archive().len(), 1 + admitted.len());
        // the admitted child is the most novel of those that passed
        for a in &admitted {
            for c in r
                .children
                .iter()
                .filter(|c| c.outcome == ChildOutcome::NotAdmitted)
            {
                assert!(a.novelty >= c.novelty, "{a:?} less novel than {c:?}");
            }
            // with a copy of its parent's agent
            assert_eq!(p.agent(1).gain, gain);
        }
        let c = p.take_counters();
        assert_eq!(c.proposals, cfg.max_children as u64);
        let infeasible = r
            .children
            .iter()
            .filter(|c| c.outcome == ChildOutcome::Infeasible)
            .count();
        assert_eq!(c.infeasible, infeasible as u64);
    }
}

#[test]
fn ineligible_parents_do_not_reproduce() {
    // a motionless agent scores below 80 on its own θ: no children at all
    let mut p = poet(0.0, 0.0, PoetConfig::default(), 1);
    let r = p.reproduce().expect("reproduction");
    assert!(r.parents.is_empty() && r.children.is_empty());
    // (a task whose start lies within ε of its goal is solved standing still)
    let s = p.pairs()[0].score.expect("scored");
    assert!(s < 80.0, "{s}");
    assert_eq!(p.take_counters().proposals, 0);
}

#[test]
fn transfer_replaces_an_agent_only_when_the_other_is_better() {
    let cfg = PoetConfig::default();
    let mut p = poet(0.02, 0.0, cfg, 2);
    let theta = p.pairs()[0].theta.clone();
    p.add_pair(&theta, GainAgent::new(1.0, 0.0)).expect("add");
    let r = p.transfer().expect("transfer");
    assert_eq!(r.replaced, vec![(0, 1)], "scores {:?}", r.scores);
    let s = |i: usize, j: usize| r.scores[i][j].expect("scored");
    assert!(s(0, 1) > s(0, 0));
    assert!(s(1, 0) < s(1, 1));
    assert_eq!(p.agent(0).gain, 1.0, "the weak agent is replaced");
    assert_eq!(p.agent(1).gain, 1.0, "the strong agent is kept");
    assert_eq!(p.pairs()[0].score, r.scores[0][1]);
    assert_eq!(p.state().totals.transfers, 1);

    // equal agents: no replacement (the incumbent must be beaten strictly)
    let mut q = poet(1.0, 0.0, PoetConfig::default(), 2);
    let theta = q.pairs()[0].theta.clone();
    q.add_pair(&theta, GainAgent::new(1.0, 0.0)).expect("add");
    let r = q.transfer().expect("transfer");
    assert!(r.replaced.is_empty(), "{r:?}");
}

fn small_cfg() -> PoetConfig {
    PoetConfig {
        max_active: 3,
        max_admitted: 2,
        n_mutation: 2,
        n_transfer: 3,
        episodes_per_iteration: 1,
        score_episodes: 2,
        reproduction_threshold: 30.0,
        ..PoetConfig::default()
    }
}

#[test]
fn a_whole_run_fills_the_population_respects_max_active_and_evaluates() {
    let mut p = Poet::new(
        PointEnv::new(7),
        factory(0.03, 2e-5),
        small_cfg(),
        trainer(6_000),
        9,
    )
    .expect("valid");
    let mut max_pop = 0;
    let mut total = eatc_core::trainer::Counters::default();
    while !p.done() {
        let r = p.train_task().expect("iteration");
        assert!(r.env_steps > 0);
        assert!(
            p.pairs().len() <= 3,
            "population {} > max_active",
            p.pairs().len()
        );
        max_pop = max_pop.max(p.pairs().len());
        let c = p.take_counters();
        total.proposals += c.proposals;
        total.infeasible += c.infeasible;
        total.subtasks += c.subtasks;
        total.layers += c.layers;
        total.layers_solved += c.layers_solved;
        assert_eq!(
            c.subtasks, c.layers,
            "one sub-task and one layer per episode"
        );
        assert_eq!(c.subtasks_reached, c.layers_solved);
        assert_eq!(
            c.tasks_seen,
            p.episodes(),
            "a task per episode, counted from the start"
        );
        assert_eq!(
            c.agent_stats.get("poet/population"),
            Some(p.pairs().len() as f64)
        );
    }
    assert_eq!(max_pop, 3, "the population never filled");
    assert!(p.state().totals.admitted >= 2);
    assert!(
        p.state().totals.retired > 0,
        "nobody retired: {:?}",
        p.state().totals
    );
    assert!(p.state().iteration >= 3, "no transfer round ran");
    assert!(p.archive().len() >= 3);
    assert!(total.proposals > 0);
    assert_eq!(total.subtasks, p.episodes());
    assert!(total.layers_solved > 0, "no episode was solved");
    // the ids are in order of creation, the oldest first
    let ids: Vec<u64> = p.pairs().iter().map(|m| m.id).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "{ids:?}");

    let rng_before = serde_json::to_string(&p.state().rng).expect("rng");
    let steps = p.env_steps();
    let e = p.evaluate(3).expect("evaluation");
    assert_eq!(e.heldout_env.tasks, 2);
    assert_eq!(e.heldout_task.tasks, 3);
    assert!((0.0..=1.0).contains(&e.heldout_env.success_rate));
    assert!(e.heldout_task.mean_steps > 0.0);
    assert_eq!(
        serde_json::to_string(&p.state().rng).expect("rng"),
        rng_before
    );
    assert_eq!(
        p.env_steps(),
        steps,
        "evaluation must not count as training"
    );
    assert_eq!(
        p.evaluate(3).expect("again"),
        e,
        "evaluation is deterministic"
    );
}

type Snap = (Vec<PairMeta>, Vec<Vec<f32>>, u64, u64, Vec<GainAgent>);

fn snap(p: &Poet<PointEnv, GainAgent>) -> Snap {
    (
        p.pairs().to_vec(),
        p.archive().to_vec(),
        p.env_steps(),
        p.episodes(),
        (0..p.pairs().len()).map(|i| p.agent(i).clone()).collect(),
    )
}

#[test]
fn save_load_round_trip_continues_identically() {
    let make = || {
        Poet::new(
            PointEnv::new(4),
            factory(0.03, 2e-5),
            small_cfg(),
            trainer(1_000_000),
            21,
        )
        .expect("valid")
    };
    let mut a = make();
    for _ in 0..7 {
        a.train_task().expect("iteration");
    }
    assert!(
        a.pairs().len() > 1,
        "the test needs a population of several pairs"
    );
    let dir = scratch("roundtrip");
    a.save(&dir).expect("save");
    let mut trace_a = Vec::new();
    for _ in 0..6 {
        a.train_task().expect("iteration");
        trace_a.push(snap(&a));
    }
    // a fresh strategy (one pair) loads the larger population
    let mut b = make();
    assert_eq!(b.pairs().len(), 1);
    b.load(&dir).expect("load");
    let mut trace_b = Vec::new();
    for _ in 0..6 {
        b.train_task().expect("iteration");
        trace_b.push(snap(&b));
    }
    assert_eq!(trace_a, trace_b);
    assert_eq!(a.take_counters(), b.take_counters());
    let _ = std::fs::remove_dir_all(&dir);

    // a corrupt state file is an error naming it
    let bad = scratch("corrupt");
    std::fs::write(bad.join("poet.json"), "{").expect("write");
    let e = b.load(&bad).unwrap_err().to_string();
    assert!(e.contains("poet.json"), "{e}");
    let _ = std::fs::remove_dir_all(&bad);
}

/// Drive a generator like the trainer does: propose, then reward each proposal once.
fn drive(g: &mut PoetMutation, space: &Space, n: usize, reached: impl Fn(usize) -> bool) {
    let mut rng = eatc_core::rng_from_seed(3);
    let mut b = vec![0.0; space.flat_dim()];
    for i in 0..n {
        g.propose(&[], ActMode::Explore, &mut rng, &mut b);
        assert!(space.contains(&b), "proposal {b:?} outside {space:?}");
        g.reward(if reached(i) { -1.0 } else { 0.0 }, i % 5 == 4);
    }
}

#[test]
fn poet_mutation_proposals_stay_in_the_perturbation_space() {
    let cfg = PoetConfig {
        mutation_trials: 4,
        ..PoetConfig::default()
    };
    let boxed = Space::Box {
        low: vec![-1.0, -0.5, 0.0],
        high: vec![1.0, 0.5, 2.0],
    };
    for space in [boxed, Space::Discrete(125)] {
        let mut rng = eatc_core::rng_from_seed(1);
        let mut g = PoetMutation::new(cfg.clone(), &space, &mut rng);
        assert_eq!(g.state().archive.len(), 1, "the neutral mutation");
        drive(&mut g, &space, 400, |i| i % 2 == 0);
        // half the sub-tasks reached: 75 ∈ [10, 130], every child admitted
        let s = g.state();
        assert_eq!(s.admitted, 100);
        assert_eq!(s.archive.len(), cfg.max_envs);
        for a in &s.archive {
            assert!(space.contains(&a.b));
        }
        let stats = g.train(&mut rng).expect("stats");
        assert_eq!(stats.get("poet/archive"), Some(cfg.max_envs as f64));
    }
}

#[test]
fn poet_mutation_applies_the_minimal_criterion_to_sub_task_success() {
    let cfg = PoetConfig::default();
    let space = Space::uniform_box(2, -1.0, 1.0);
    let mut rng = eatc_core::rng_from_seed(2);
    let mut easy = PoetMutation::new(cfg.clone(), &space, &mut rng);
    drive(&mut easy, &space, 40, |_| true);
    assert_eq!((easy.state().too_easy, easy.state().admitted), (10, 0));
    let mut hard = PoetMutation::new(cfg.clone(), &space, &mut rng);
    drive(&mut hard, &space, 40, |_| false);
    assert_eq!((hard.state().too_hard, hard.state().admitted), (10, 0));
    assert_eq!(hard.state().archive.len(), 1);

    // children step by the configured amount from archived parents
    let mut g = PoetMutation::new(cfg.clone(), &space, &mut rng);
    drive(&mut g, &space, 4 * 8, |i| i % 4 != 0);
    let s = g.state();
    assert_eq!(s.admitted, 8);
    for a in &s.archive[1..] {
        assert!((a.score - 112.5).abs() < 1e-4);
        for v in &a.b {
            // children of the neutral mutation 0: each component 0 or ±0.2
            let d = v.abs();
            assert!(d < 1e-6 || (d - 0.2).abs() < 1e-5, "{:?}", a.b);
        }
    }

    // save → load continues identically
    let dir = scratch("mutation");
    g.save(&dir).expect("save");
    let mut h = PoetMutation::new(cfg, &space, &mut eatc_core::rng_from_seed(99));
    h.load(&dir).expect("load");
    let (mut ra, mut rb) = (eatc_core::rng_from_seed(5), eatc_core::rng_from_seed(5));
    let (mut ba, mut bb) = ([0.0; 2], [0.0; 2]);
    for i in 0..50 {
        g.propose(&[], ActMode::Explore, &mut ra, &mut ba);
        h.propose(&[], ActMode::Explore, &mut rb, &mut bb);
        assert_eq!(ba, bb);
        g.reward(-((i % 3 == 0) as u8 as f32), false);
        h.reward(-((i % 3 == 0) as u8 as f32), false);
    }
    assert_eq!(g.state(), h.state());
    let _ = std::fs::remove_dir_all(&dir);
}
