//! Learning check of the planner (issue: "the planner's measured cost per
//! layer falls over training on a gridworld task"). The agent is a fixed
//! greedy controller — it walks straight at its sub-goal and gets stuck on
//! walls, trees and stones — so every change in the measured cost comes from
//! where the real `PathPlanner` puts the sub-goals: it must learn to route them
//! around obstacles. No generator (`no-eg`), real trainer, real gridworld.

use eatc_core::testing::CountingGenerator;
use eatc_core::trainer::{Components, Trainer, TrainerConfig};
use eatc_core::Env;
use eatc_gridworld::{GridConfig, GridEnv, TaskKind};
use eatc_planner::{PathPlanner, PlannerBaseline, PlannerConfig};

#[path = "greedy.rs"]
mod greedy;
use greedy::Greedy;

/// One training run on suite `grid_seed` with planner weights from
/// `planner_seed` and REINFORCE baseline `baseline`: the bottom layer's mean
/// measured cost over the first block of 10 tasks and over the last four of
/// `LATER_BLOCKS` later blocks.
const LATER_BLOCKS: usize = 12;

fn cost_first_and_last(grid_seed: u64, planner_seed: u64, baseline: PlannerBaseline) -> (f64, f64) {
    // one training task, practised repeatedly (as Alg. 3 does for n episodes).
    let grid = GridConfig {
        seed: grid_seed,
        train_envs: 1,
        tasks_per_train_env: 1,
        ..GridConfig::default()
    };
    let env = GridEnv::new(TaskKind::Salad, grid).unwrap();
    let spec = env.spec().clone();
    let mut rng = eatc_core::rng_from_seed(planner_seed);
    let pcfg = PlannerConfig {
        lr: 3e-3,
        policy_steps: 2,
        baseline,
        ..PlannerConfig::default()
    };
    let planner = PathPlanner::new(
        pcfg,
        &spec.goal,
        spec.context_dim,
        spec.goal_tolerance,
        &mut rng,
    )
    .unwrap();
    let cfg = TrainerConfig {
        components: Components {
            generator: false, // `no-eg`
            ..Components::EATC
        },
        depth: 2,
        max_replans: 0,
        episodes_per_task: 4,
        total_env_steps: u64::MAX,
        ..TrainerConfig::default()
    };
    let mut tr = Trainer::new(
        env,
        Greedy::default(),
        planner,
        CountingGenerator::default(),
        cfg,
        7,
    );
    // measured cost of the bottom layer, averaged over blocks of tasks
    let block = |tr: &mut Trainer<_, _, _, _>, tasks: usize| {
        for _ in 0..tasks {
            tr.train_task().unwrap();
        }
        let c = tr.take_counters();
        let (meas, _, n) = c.layer_costs[2];
        meas / n as f64
    };
    let first = block(&mut tr, 10);
    let later: Vec<f64> = (0..LATER_BLOCKS).map(|_| block(&mut tr, 10)).collect();
    let last = later[LATER_BLOCKS - 4..].iter().sum::<f64>() / 4.0;
    (first, last)
}

/// The six runs' summed bottom-layer cost, first block and last blocks.
fn summed_costs(baseline: PlannerBaseline) -> (f64, f64, Vec<String>) {
    let mut runs = Vec::new();
    for grid_seed in [3, 4, 5] {
        for planner_seed in [1, 2] {
            let (first, last) = cost_first_and_last(grid_seed, planner_seed, baseline);
            runs.push((grid_seed, planner_seed, first, last));
        }
    }
    let report = runs
        .iter()
        .map(|(g, p, f, l)| format!("suite {g} planner {p}: {f:.1} -> {l:.1} ({:.3})", l / f))
        .collect();
    let first = runs.iter().map(|r| r.2).sum();
    let last = runs.iter().map(|r| r.3).sum();
    (first, last, report)
}

fn assert_cost_falls(baseline: PlannerBaseline) {
    let (first, last, report) = summed_costs(baseline);
    let ratio = last / first;
    eprintln!("{baseline:?}: summed bottom-layer cost {first:.0} -> {last:.0} ({ratio:.3})");
    assert!(
        ratio < 0.9,
        "{baseline:?}: bottom-layer measured cost, summed over the runs: \
         {first:.0} -> {last:.0} ({ratio:.3})\n{}",
        report.join("\n")
    );
}

#[test]
fn planner_measured_cost_falls_on_a_gridworld_task() {
    // Suite seeds 3, 4 and 5 (on seeds 6 and 7 the greedy controller cannot
    // complete a key step from any side, every segment costs the failure cost
    // and there is nothing for the planner to learn), two planner
    // initialisations each. One run is a few hundred REINFORCE steps on one
    // task with a noisy signal, and a single run is at the mercy of the last
    // bit of arithmetic (a wider SIMD summation order once turned the one
    // run this test had, 836 -> 780, into 836 -> 960), so the check is on all
    // six together: their summed cost must fall clearly. (These six runs
    // also found the planner's mean running out of the goal box on two of
    // them, to sub-goals like (94, -58) on the 10 x 10 grid; it is squashed
    // into the box since.) Since phase-1 and phase-2 sub-goals count only
    // when the agent carries the phase's object, the six runs' summed cost
    // fell to 0.943 of the first block; with the planner's pull toward the
    // bisecting prior (`PlannerConfig::prior_weight` = 0.1, which keeps
    // REINFORCE's noise from walking the mean off the path) it falls to
    // 0.842. The bound, 0.9, fails without the pull.
    assert_cost_falls(PlannerBaseline::LayerMean);
}

#[test]
fn planner_cost_falls_with_the_cost_model_baseline() {
    // The same six runs with the advantage taken against the cost model's
    // price of the policy's own mean for each segment: 4839 -> 4175 (0.863).
    // It learns here about as well as the layer mean (0.842), though on
    // segments whose costs differ by context it learns faster
    // (`a_cost_model_baseline_learns_where_segment_costs_differ` in
    // crates/eatc-planner/src/planner.rs).
    assert_cost_falls(PlannerBaseline::CostModel);
}
