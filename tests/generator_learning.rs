//! Learning check of the environment generator: against a fixed agent that
//! a well-placed obstacle does slow down, the real `AdversarialGenerator`
//! must learn proposals that slow it more than uniform ones do. The agent is
//! the greedy controller of `planner_learning.rs` (it walks straight at the
//! phase's target and is stuck behind any tree or stone in its way), the
//! task gridworld salad (no animals: a proposal's effect is not mixed with
//! their random moves), no planner (`no-planner`: the agent is sent at each
//! phase's target), real trainer, real gridworld, the generator's default
//! configuration. The measure is the generator's own `probe_advantage`: the
//! mean reward of its last 256 proposals minus that of its last 256 uniform
//! probes (one proposal in ten is a probe and is not learned from).
//!
//! The check is the easiest case, one training layout. With more layouts the
//! same generator learns much less (docs/RESULTS.md, "The generator against
//! a scripted agent"): over 6000 tasks on suites 3, 4, 6 and 7 the probe
//! advantage ends at 0.11–0.16 on three of the four suites with 10 layouts
//! (within noise of 0 on the fourth), and stays within noise of 0
//! (−0.14…+0.11 per block) on all four with the 250 layouts of a real run.

use eatc_core::testing::MidpointPlanner;
use eatc_core::trainer::{generator_state_dim, Components, Trainer, TrainerConfig};
use eatc_core::Perturbable;
use eatc_envgen::{AdversarialGenerator, EnvGenConfig};
use eatc_gridworld::{GridConfig, GridEnv, TaskKind};

#[path = "greedy.rs"]
mod greedy;
use greedy::Greedy;

/// `probe_advantage` after each block of `block` tasks, `blocks` blocks, on
/// gridworld suite `grid_seed` with `train_envs` training layouts.
fn probe_advantages(grid_seed: u64, train_envs: usize, blocks: usize, block: usize) -> Vec<f64> {
    let grid = GridConfig {
        seed: grid_seed,
        train_envs,
        tasks_per_train_env: 1,
        ..GridConfig::default()
    };
    let env = GridEnv::new(TaskKind::Salad, grid).unwrap();
    let mut rng = eatc_core::rng_from_seed(grid_seed + 100);
    let generator = AdversarialGenerator::new(
        EnvGenConfig::default(),
        generator_state_dim(&env),
        env.perturbation_space(),
        &mut rng,
    )
    .unwrap();
    let cfg = TrainerConfig {
        components: Components {
            planner: false, // `no-planner`
            ..Components::EATC
        },
        episodes_per_task: 1,
        total_env_steps: u64::MAX,
        ..TrainerConfig::default()
    };
    let mut tr = Trainer::new(
        env,
        Greedy::default(),
        MidpointPlanner::default(),
        generator,
        cfg,
        7,
    );
    (0..blocks)
        .map(|_| {
            for _ in 0..block {
                tr.train_task().unwrap();
            }
            let c = tr.take_counters();
            c.eg_stats.get("probe_advantage").unwrap_or(f64::NAN)
        })
        .collect()
}

#[test]
fn generator_learns_to_slow_a_greedy_agent_on_one_layout() {
    // One training layout (suite 3), 3000 tasks: the generator's start state
    // repeats, so this is the simplest case, close to a bandit. The proposals
    // pull ahead of the uniform probes within the first 600 tasks and end
    // 0.37 above them (a sub-task's reward is in [-1, 0]).
    let adv = probe_advantages(3, 1, 10, 300);
    eprintln!("probe advantage after each block of 300 tasks: {adv:.3?}");
    let last = adv[adv.len() - 1];
    assert!(
        last > 0.2,
        "the generator's proposals slow the greedy agent no more than uniform ones: \
         probe advantage per block {adv:.3?}"
    );
}
