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
//! The factored policy (`EnvGenConfig::factored`, one 5-way choice per
//! obstacle) does no better there. The second check measures the headroom
//! on those 250 layouts: a scripted generator that knows the agent's rule
//! beats the probes by only 0.078, so a learned generator has little to find
//! against this agent, and the noise of the 256-proposal means (about ±0.04)
//! hides most of it.

use eatc_core::testing::MidpointPlanner;
use eatc_core::trainer::{Components, Trainer, TrainerConfig};
use eatc_core::{ActMode, EnvGenerator, Persist, PersistError, Rng, Space, Stats, TrainError};
use eatc_envgen::{AdversarialGenerator, EnvGenConfig};
use eatc_gridworld::{
    eg_index, GridConfig, GridEnv, TaskKind, EG_ACTIONS, EG_OBSTACLES, PERTURBATION_OBS_DIM,
};
use std::path::Path;
use std::sync::{Arc, Mutex};

#[path = "greedy.rs"]
mod greedy;
use greedy::Greedy;

/// `probe_advantage` after each block of `block` tasks, `blocks` blocks, on
/// gridworld suite `grid_seed` with `train_envs` training layouts.
fn probe_advantages(
    grid_seed: u64,
    train_envs: usize,
    blocks: usize,
    block: usize,
    eg: EnvGenConfig,
) -> Vec<f64> {
    let grid = GridConfig {
        seed: grid_seed,
        train_envs,
        tasks_per_train_env: 1,
        ..GridConfig::default()
    };
    let env = GridEnv::new(TaskKind::Salad, grid).unwrap();
    let mut rng = eatc_core::rng_from_seed(grid_seed + 100);
    let generator = AdversarialGenerator::for_env(eg, &env, &mut rng).unwrap();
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
    let adv = probe_advantages(3, 1, 10, 300, EnvGenConfig::default());
    eprintln!("probe advantage after each block of 300 tasks: {adv:.3?}");
    let last = adv[adv.len() - 1];
    assert!(
        last > 0.2,
        "the generator's proposals slow the greedy agent no more than uniform ones: \
         probe advantage per block {adv:.3?}"
    );
}

/// A scripted generator that knows the greedy agent's rule: it moves one of
/// the three selected obstacles onto the cell the agent will step into next
/// (or the one after), else proposes "stay"; one proposal in ten is a
/// uniform probe, as for the learned generator. Rewards are collected per
/// kind in `rec` (scripted, uniform).
struct Blocker {
    rec: Arc<Mutex<(Vec<f32>, Vec<f32>)>>,
    pending: Option<bool>,
}

impl EnvGenerator for Blocker {
    fn propose(&mut self, s: &[f32], _: ActMode, rng: &mut Rng, b: &mut [f32]) {
        // s_e = [perturbation obs | previous goal | goal | achieved]; the
        // perturbation obs ends with (dx/9, dy/9, present) per obstacle
        let p = PERTURBATION_OBS_DIM;
        let (gx, gy) = (s[p + 2] - s[p + 4], s[p + 3] - s[p + 5]);
        let step: (i32, i32) = if gx.abs() >= gy.abs() {
            (if gx < 0.0 { -1 } else { 1 }, 0)
        } else {
            (0, if gy > 0.0 { 1 } else { -1 })
        };
        let mut coin = [0.0f32];
        Space::Discrete(10).sample(rng, &mut coin);
        let probe = coin[0] == 0.0;
        self.pending = Some(probe);
        if probe {
            Space::Discrete(EG_ACTIONS).sample(rng, b);
            return;
        }
        let tail = &s[p - 3 * EG_OBSTACLES..p];
        let mut digits = [0usize; EG_OBSTACLES];
        'ahead: for k in [1, 2] {
            let cell = (step.0 * k, step.1 * k);
            for (i, o) in tail.chunks_exact(3).enumerate() {
                if o[2] < 0.5 {
                    continue;
                }
                let (ox, oy) = ((o[0] * 9.0).round() as i32, (o[1] * 9.0).round() as i32);
                // digits: 1 W, 2 E, 3 N (+y), 4 S
                let digit = match (cell.0 - ox, cell.1 - oy) {
                    (-1, 0) => 1,
                    (1, 0) => 2,
                    (0, 1) => 3,
                    (0, -1) => 4,
                    _ => continue,
                };
                digits[i] = digit;
                break 'ahead;
            }
        }
        b[0] = eg_index(digits) as f32;
    }
    fn reward(&mut self, r: f32, _: bool) {
        if let Some(probe) = self.pending.take() {
            let mut rec = self.rec.lock().unwrap();
            if probe {
                rec.1.push(r);
            } else {
                rec.0.push(r);
            }
        }
    }
    fn train(&mut self, _: &mut Rng) -> Result<Stats, TrainError> {
        Ok(Stats::default())
    }
}

impl Persist for Blocker {
    fn save(&self, _: &Path) -> Result<(), PersistError> {
        Ok(())
    }
    fn load(&mut self, _: &Path) -> Result<(), PersistError> {
        Ok(())
    }
}

#[test]
fn a_scripted_blocker_slows_the_greedy_agent_on_the_250_layouts_of_a_run() {
    // The ceiling the learned generator is measured against on the real
    // layout distribution: a generator that knows the agent's rule beats the
    // uniform probes by 0.078 over 3000 tasks (about 3,800 proposals and 400
    // probes; the standard error of the difference is about 0.018). The
    // learned generators stay within noise of 0 here (see the module docs),
    // so the headroom is small but real.
    let grid = GridConfig {
        seed: 3,
        train_envs: 250,
        tasks_per_train_env: 1,
        ..GridConfig::default()
    };
    let env = GridEnv::new(TaskKind::Salad, grid).unwrap();
    let cfg = TrainerConfig {
        components: Components {
            planner: false,
            ..Components::EATC
        },
        episodes_per_task: 1,
        total_env_steps: u64::MAX,
        ..TrainerConfig::default()
    };
    let rec = Arc::new(Mutex::new((Vec::new(), Vec::new())));
    let blocker = Blocker {
        rec: rec.clone(),
        pending: None,
    };
    let mut tr = Trainer::new(
        env,
        Greedy::default(),
        MidpointPlanner::default(),
        blocker,
        cfg,
        7,
    );
    for _ in 0..3000 {
        tr.train_task().unwrap();
    }
    let rec = rec.lock().unwrap();
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    let (scripted, probes) = (mean(&rec.0), mean(&rec.1));
    eprintln!(
        "scripted {scripted:.3} over {}, uniform {probes:.3} over {}",
        rec.0.len(),
        rec.1.len()
    );
    assert!(
        rec.1.len() > 200 && scripted - probes > 0.04,
        "the scripted blocker's proposals ({scripted}) are no more adversarial than \
         uniform ones ({probes})"
    );
}
