//! Learning is tested by learning: short runs with fixed seeds.

use eatc_core::{Env, Rng, Space, Split, TaskRef};
use eatc_rl::a2c::PolicyKind;
use eatc_rl::envs::{GridNav, Pendulum};
use eatc_rl::{
    A2c, A2cConfig, ActMode, DiscreteSac, DiscreteSacConfig, EntropyCoef, Sac, SacConfig,
    Transition,
};
use rand::Rng as _;

const TASK: TaskRef = TaskRef {
    split: Split::Train,
    env: 0,
    task: 0,
};

fn pendulum_eval(sac: &mut Sac, episodes: usize, seed: u64) -> f32 {
    let mut env = Pendulum::new();
    let mut rng = eatc_core::rng_from_seed(seed);
    let mut obs = [0.0f32; 3];
    let mut a = [0.0f32];
    let mut total = 0.0;
    for _ in 0..episodes {
        env.reset(TASK, &mut rng, &mut obs);
        loop {
            sac.act(&obs, ActMode::Deterministic, &mut rng, &mut a);
            let out = env.step(&a, &mut rng, &mut obs);
            total += out.reward;
            if out.truncated || out.terminated {
                break;
            }
        }
    }
    total / episodes as f32
}

#[test]
fn sac_on_pendulum_short_run_clearly_improves() {
    let cfg = SacConfig {
        hidden: vec![64, 64],
        batch_size: 64,
        buffer_capacity: 10_000,
        learning_starts: 200,
        lr: 1e-3,
        ..SacConfig::sb3()
    };
    let mut rng = eatc_core::rng_from_seed(0);
    let mut env_rng = eatc_core::rng_from_seed(1);
    let mut sac = Sac::new(cfg, 3, &Space::uniform_box(1, -2.0, 2.0), 0, &mut rng).unwrap();
    let before = pendulum_eval(&mut sac, 5, 7);
    let mut env = Pendulum::new();
    let (mut obs, mut next, mut a) = ([0.0f32; 3], [0.0f32; 3], [0.0f32]);
    env.reset(TASK, &mut env_rng, &mut obs);
    for _ in 0..5_000 {
        sac.act(&obs, ActMode::Explore, &mut rng, &mut a);
        let out = env.step(&a, &mut env_rng, &mut next);
        sac.store(&Transition {
            obs: &obs,
            action: &a,
            reward: out.reward,
            next_obs: &next,
            terminated: out.terminated,
            truncated: out.truncated,
            goal: &[],
        });
        sac.train_step(&mut rng).unwrap();
        if out.truncated {
            env.reset(TASK, &mut env_rng, &mut obs);
        } else {
            obs = next;
        }
    }
    let after = pendulum_eval(&mut sac, 5, 7);
    assert!(
        after > -400.0 && after > before + 500.0,
        "return {before} -> {after}"
    );
}

/// Agent input: scaled agent cell ⊕ scaled goal cell.
fn grid_input(env: &GridNav, obs: &[f32], out: &mut Vec<f32>) {
    let (gx, gy) = env.goal_cell();
    let mut goal = [0.0; 2];
    env.encode_goal(&[gx as f32, gy as f32], &mut goal);
    out.clear();
    out.extend_from_slice(obs);
    out.extend_from_slice(&goal);
}

fn grid_success(sac: &mut DiscreteSac, episodes: usize, seed: u64) -> f32 {
    let mut env = GridNav::default();
    let mut rng = eatc_core::rng_from_seed(seed);
    let mut obs = vec![0.0; 2];
    let mut x = Vec::new();
    let mut a = [0.0f32];
    let mut wins = 0;
    for _ in 0..episodes {
        env.reset(TASK, &mut rng, &mut obs);
        loop {
            grid_input(&env, &obs, &mut x);
            sac.act(&x, ActMode::Deterministic, &mut rng, &mut a);
            let out = env.step(&a, &mut rng, &mut obs);
            if out.success {
                wins += 1;
            }
            if out.terminated || out.truncated {
                break;
            }
        }
    }
    wins as f32 / episodes as f32
}

/// Train discrete SAC on the 4×4 goal-conditioned grid for `steps` env steps
/// with the goal reward scaled by `reward_scale`; returns the agent and the
/// largest α seen.
fn train_grid(cfg: DiscreteSacConfig, reward_scale: f32, steps: usize) -> (DiscreteSac, f32) {
    let mut rng = eatc_core::rng_from_seed(3);
    let mut env_rng = eatc_core::rng_from_seed(4);
    let mut sac = DiscreteSac::new(cfg, 4, 4, 2, &mut rng).unwrap();
    let mut env = GridNav::default();
    let mut obs = vec![0.0; 2];
    let mut next = vec![0.0; 2];
    let (mut x, mut xn) = (Vec::new(), Vec::new());
    let mut a = [0.0f32];
    let mut max_alpha = sac.alpha();
    env.reset(TASK, &mut env_rng, &mut obs);
    for _ in 0..steps {
        grid_input(&env, &obs, &mut x);
        sac.act(&x, ActMode::Explore, &mut rng, &mut a);
        let out = env.step(&a, &mut env_rng, &mut next);
        grid_input(&env, &next, &mut xn);
        let (gx, gy) = env.goal_cell();
        sac.store(&Transition {
            obs: &x,
            action: &a,
            reward: out.reward * reward_scale,
            next_obs: &xn,
            terminated: out.terminated,
            truncated: out.truncated,
            goal: &[gx as f32, gy as f32],
        });
        sac.train_step(&mut rng).unwrap();
        max_alpha = max_alpha.max(sac.alpha());
        if out.terminated || out.truncated {
            env.reset(TASK, &mut env_rng, &mut obs);
        } else {
            obs.copy_from_slice(&next);
        }
    }
    (sac, max_alpha)
}

fn small_grid_config() -> DiscreteSacConfig {
    DiscreteSacConfig {
        hidden: vec![128, 128],
        batch_size: 64,
        buffer_capacity: 50_000,
        learning_starts: 500,
        lr: 1e-3,
        ..DiscreteSacConfig::default()
    }
}

#[test]
fn discrete_sac_solves_goal_conditioned_grid_navigation() {
    let cfg = DiscreteSacConfig {
        target_entropy_scale: 0.3,
        // A small initial α: the reward is 1, and this is Christodoulou's
        // algorithm as published (soft backup, squared critic loss).
        entropy_coef: EntropyCoef::Auto { initial: 0.01 },
        backup_entropy: true,
        critic_huber_delta: f32::INFINITY,
        ..small_grid_config()
    };
    let (mut sac, _) = train_grid(cfg, 1.0, 8_000);
    let success = grid_success(&mut sac, 200, 99);
    assert!(success >= 0.9, "success rate {success}");
}

/// The paper's terminal sub-goal reward (150) with the default α = 1 and
/// target entropy. Christodoulou's discrete SAC as published (entropy in
/// the backup, squared critic loss) learns to avoid the goal: the entropy
/// bonus per step soon outweighs reaching the goal, which ends the bonus
/// (3.5% success here; on the gridworld benchmarks α then runs away to
/// 10³–10⁴). The defaults (no entropy in the backup, Huber critic loss)
/// keep α small and solve the task.
#[test]
fn default_discrete_sac_solves_a_large_terminal_reward_where_the_published_one_fails() {
    let (mut sac, max_alpha) = train_grid(small_grid_config(), 150.0, 8_000);
    let success = grid_success(&mut sac, 200, 99);
    assert!(max_alpha < 30.0, "default: α reached {max_alpha}");
    assert!(success >= 0.9, "default: success rate {success}");
    let published = DiscreteSacConfig {
        backup_entropy: true,
        critic_huber_delta: f32::INFINITY,
        ..small_grid_config()
    };
    let (mut sac, max_alpha) = train_grid(published, 150.0, 8_000);
    let success = grid_success(&mut sac, 200, 99);
    assert!(
        success < 0.5,
        "published: success {success} (α reached {max_alpha})"
    );
}

/// A point on a line must move to a target: obs `[x, target]`, action `dx`
/// (clipped to ±0.25), reward `−|x − target|`, 8 steps.
fn point_episode(a2c: &mut A2c, rng: &mut Rng, mode: ActMode, learn: bool) -> f32 {
    let mut x: f32 = rng.random_range(-1.0..1.0);
    let target: f32 = rng.random_range(-1.0..1.0);
    let mut total = 0.0;
    let mut act = [0.0f32];
    for t in 0..8 {
        let obs = [x, target];
        a2c.act(&obs, mode, rng, &mut act);
        x = (x + act[0].clamp(-0.25, 0.25)).clamp(-1.5, 1.5);
        let r = -(x - target).abs();
        total += r;
        if learn {
            a2c.record(&obs, &act, r, &[x, target], false, t == 7);
        }
    }
    total
}

#[test]
fn a2c_gaussian_moves_a_point_to_its_target() {
    let cfg = A2cConfig {
        lr: 3e-3,
        gamma: 0.9,
        log_std_init: -1.0,
        ..A2cConfig::default()
    };
    let mut rng = eatc_core::rng_from_seed(5);
    let mut a2c = A2c::new(cfg, 2, PolicyKind::Gaussian { dim: 1 }, &mut rng).unwrap();
    let mut eval_rng = eatc_core::rng_from_seed(6);
    let before: f32 = (0..50)
        .map(|_| point_episode(&mut a2c, &mut eval_rng, ActMode::Deterministic, false))
        .sum::<f32>()
        / 50.0;
    for _ in 0..2000 {
        for _ in 0..4 {
            point_episode(&mut a2c, &mut rng, ActMode::Explore, true);
        }
        a2c.update().unwrap();
    }
    let mut eval_rng = eatc_core::rng_from_seed(6);
    let after: f32 = (0..50)
        .map(|_| point_episode(&mut a2c, &mut eval_rng, ActMode::Deterministic, false))
        .sum::<f32>()
        / 50.0;
    // Moving optimally leaves about −0.6 per episode (distance ~0.67 at
    // speed 0.25); standing still costs about −5.3.
    assert!(
        after > -1.5 && after > before + 3.0,
        "return {before} -> {after}"
    );
}

#[test]
fn a2c_categorical_finds_the_best_bandit_arm() {
    let means = [0.1f32, 0.5, 0.9, 0.3];
    let cfg = A2cConfig {
        lr: 3e-3,
        ent_coef: 0.001,
        ..A2cConfig::default()
    };
    let mut rng = eatc_core::rng_from_seed(8);
    let mut a2c = A2c::new(cfg, 1, PolicyKind::Categorical { n: 4 }, &mut rng).unwrap();
    let obs = [1.0f32];
    let mut a = [0.0f32];
    for _ in 0..300 {
        for _ in 0..8 {
            a2c.act(&obs, ActMode::Explore, &mut rng, &mut a);
            let r = means[a[0] as usize] + rng.random_range(-0.5..0.5);
            a2c.record(&obs, &a, r, &obs, true, false);
        }
        a2c.update().unwrap();
    }
    a2c.act(&obs, ActMode::Deterministic, &mut rng, &mut a);
    assert_eq!(a[0], 2.0);
    let picks = (0..200)
        .filter(|_| {
            a2c.act(&obs, ActMode::Explore, &mut rng, &mut a);
            a[0] == 2.0
        })
        .count();
    assert!(picks > 150, "best arm sampled {picks}/200 times");
}

/// Mean reward of the last 200 of 1,200 pulls (150 updates of 8) on a
/// product-structured bandit: the action is three digits of five (one joint
/// index of 125), each digit equal to its own target earns a third of the
/// reward, plus noise in ±0.5.
fn product_bandit(kind: PolicyKind) -> f32 {
    const TARGET: [usize; 3] = [3, 1, 4];
    let cfg = A2cConfig {
        lr: 3e-3,
        ent_coef: 0.001,
        normalize_advantage: true,
        ..A2cConfig::default()
    };
    let mut rng = eatc_core::rng_from_seed(21);
    let mut a2c = A2c::new(cfg, 1, kind, &mut rng).unwrap();
    let obs = [1.0f32];
    let mut a = [0.0f32];
    let mut late = Vec::new();
    for u in 0..150 {
        for _ in 0..8 {
            a2c.act(&obs, ActMode::Explore, &mut rng, &mut a);
            let b = a[0] as usize;
            assert!(b < 125, "joint index {b}");
            let hits = (0..3)
                .filter(|&i| (b / 5usize.pow(i as u32)) % 5 == TARGET[i])
                .count();
            let r = hits as f32 / 3.0 + rng.random_range(-0.5..0.5);
            if u >= 125 {
                late.push(hits as f32 / 3.0);
            }
            a2c.record(&obs, &a, r, &obs, true, false);
        }
        a2c.update().unwrap();
    }
    late.iter().sum::<f32>() / late.len() as f32
}

/// A factored policy learns each digit from every pull that chose it, so on
/// a product-structured bandit it beats the 125-way categorical, which
/// learns each joint action only from its own pulls (uniform: 0.2).
#[test]
fn a2c_factored_policy_learns_a_product_bandit_faster_than_a_joint_one() {
    let factored = product_bandit(PolicyKind::Factored { n: 5, factors: 3 });
    let joint = product_bandit(PolicyKind::Categorical { n: 125 });
    eprintln!("last 200 pulls: factored {factored}, joint {joint}");
    assert!(
        factored > 0.8 && factored > joint + 0.2,
        "mean reward of the last 200 pulls: factored {factored}, joint {joint}"
    );
}

#[test]
fn fixed_alpha_is_not_tuned() {
    let cfg = SacConfig {
        hidden: vec![16],
        batch_size: 8,
        buffer_capacity: 100,
        learning_starts: 0,
        entropy_coef: EntropyCoef::Fixed(0.3),
        ..SacConfig::default()
    };
    let mut rng = eatc_core::rng_from_seed(0);
    let mut sac = Sac::new(cfg, 2, &Space::uniform_box(1, -1.0, 1.0), 0, &mut rng).unwrap();
    for k in 0..20 {
        let x = k as f32 * 0.1;
        sac.store(&Transition {
            obs: &[x, -x],
            action: &[0.5],
            reward: x,
            next_obs: &[x, x],
            terminated: false,
            truncated: false,
            goal: &[],
        });
    }
    for _ in 0..5 {
        let s = sac.update(&mut rng).unwrap();
        assert!((s.alpha - 0.3).abs() < 1e-6 && s.alpha_loss == 0.0);
    }
}

/// One state, reward 1 every step, γ = 0.5: with true terminals the critic
/// learns Q = 1; with truncations (bootstrapping) Q = 1 / (1 − γ) = 2.
#[test]
fn only_terminals_cut_bootstrapping_in_the_learned_values() {
    for (terminated, want) in [(true, 1.0f32), (false, 2.0)] {
        let cfg = DiscreteSacConfig {
            hidden: vec![16],
            batch_size: 16,
            buffer_capacity: 100,
            learning_starts: 0,
            lr: 1e-2,
            gamma: 0.5,
            tau: 0.1,
            entropy_coef: EntropyCoef::Fixed(1e-6),
            ..DiscreteSacConfig::default()
        };
        let mut rng = eatc_core::rng_from_seed(1);
        let mut sac = DiscreteSac::new(cfg, 1, 2, 0, &mut rng).unwrap();
        for k in 0..20 {
            let a = [(k % 2) as f32];
            sac.store(&Transition {
                obs: &[1.0],
                action: &a,
                reward: 1.0,
                next_obs: &[1.0],
                terminated,
                truncated: !terminated,
                goal: &[],
            });
        }
        let mut q = 0.0;
        for _ in 0..600 {
            q = sac.update(&mut rng).unwrap().q_mean;
        }
        assert!(
            (q - want).abs() < 0.05,
            "terminated={terminated}: Q = {q}, want {want}"
        );
    }
}

/// The largest |mean| over the components of an untrained 12-dim Gaussian
/// policy's deterministic action, averaged over 100 random 19-dim states
/// (the pusher generator's shape), for each of 5 seeds; and the mean over
/// seeds of the state-averaged mean's largest component (the offset every
/// proposal shares).
fn untrained_gaussian_offsets(scale: f32) -> (f32, f32) {
    let cfg = A2cConfig {
        policy_init_scale: scale,
        ..A2cConfig::default()
    };
    let (mut largest, mut shared) = (0.0f32, 0.0f32);
    for seed in 0..5 {
        let mut rng = eatc_core::rng_from_seed(seed);
        let mut a2c =
            A2c::new(cfg.clone(), 19, PolicyKind::Gaussian { dim: 12 }, &mut rng).unwrap();
        let mut sum = [0.0f32; 12];
        let mut b = [0.0f32; 12];
        for _ in 0..100 {
            let s: Vec<f32> = (0..19).map(|_| rng.random_range(-1.0..1.0)).collect();
            a2c.act(&s, ActMode::Deterministic, &mut rng, &mut b);
            for (acc, v) in sum.iter_mut().zip(&b) {
                *acc += v / 100.0;
            }
            largest = largest.max(b.iter().fold(0.0f32, |m, v| m.max(v.abs())));
        }
        shared += sum.iter().fold(0.0f32, |m, v| m.max(v.abs())) / 5.0;
    }
    (largest, shared)
}

#[test]
fn a_small_policy_init_scale_makes_the_untrained_gaussian_mean_neutral() {
    // PyTorch's default initialisation: every seed's untrained policy shares a
    // clear offset in some component across states
    let (_, shared) = untrained_gaussian_offsets(1.0);
    assert!(shared > 0.1, "default init shares an offset of {shared}");
    // SB3's 0.01 gain on the action head: ≈ 0 in every state
    let (largest, shared_small) = untrained_gaussian_offsets(0.01);
    assert!(
        largest < 0.02 && shared_small < 0.01,
        "scaled init: largest |mean| {largest}, shared offset {shared_small}"
    );
}
