//! The guarantees: same seed → same run (for any thread count), save → load
//! → identical continuation, NaN guards that name the loss and the step.

use eatc_core::{Env, Restore, Rng, Space, Split, TaskRef};
use eatc_rl::a2c::PolicyKind;
use eatc_rl::envs::Pendulum;
use eatc_rl::{
    A2c, A2cConfig, ActMode, DiscreteSac, DiscreteSacConfig, ReplaySave, RlError, Sac, SacConfig,
    SacStats, Transition,
};
use rand::Rng as _;

const TASK: TaskRef = TaskRef {
    split: Split::Train,
    env: 0,
    task: 0,
};

fn small_sac(threads: usize) -> SacConfig {
    SacConfig {
        hidden: vec![32, 32],
        batch_size: 32,
        buffer_capacity: 5_000,
        learning_starts: 50,
        threads,
        ..SacConfig::sb3()
    }
}

/// Run `steps` pendulum steps with training; returns every update's stats.
fn run_sac(
    sac: &mut Sac,
    env: &mut Pendulum,
    obs: &mut [f32; 3],
    rng: &mut Rng,
    steps: usize,
) -> Vec<SacStats> {
    let mut stats = Vec::new();
    let mut next = [0.0f32; 3];
    let mut a = [0.0f32];
    for _ in 0..steps {
        sac.act(obs, ActMode::Explore, rng, &mut a);
        let out = env.step(&a, rng, &mut next);
        sac.store(&Transition {
            obs: obs.as_slice(),
            action: &a,
            reward: out.reward,
            next_obs: &next,
            terminated: out.terminated,
            truncated: out.truncated,
            goal: &[],
        });
        if let Some(s) = sac.train_step(rng).unwrap() {
            stats.push(s);
        }
        if out.truncated {
            env.reset(TASK, rng, obs);
        } else {
            *obs = next;
        }
    }
    stats
}

fn tmp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("eatc-rl-test-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

fn params(sac: &Sac) -> Vec<Vec<f32>> {
    sac.stores()
        .iter()
        .flat_map(|s| s.ids().map(|id| s.value(id).to_vec()).collect::<Vec<_>>())
        .collect()
}

#[test]
fn sac_resumed_run_continues_exactly_like_the_uninterrupted_one() {
    // Uninterrupted: 300 + 1,000 steps; resumed: load at 300, run 1,000.
    let mut rng = eatc_core::rng_from_seed(11);
    let mut sac = Sac::new(
        small_sac(1),
        3,
        &Space::uniform_box(1, -2.0, 2.0),
        0,
        &mut rng,
    )
    .unwrap();
    let mut env = Pendulum::new();
    let mut obs = [0.0f32; 3];
    env.reset(TASK, &mut rng, &mut obs);
    run_sac(&mut sac, &mut env, &mut obs, &mut rng, 300);
    let dir = tmp_dir("sac-resume");
    sac.save(&dir, &rng, ReplaySave::Include).unwrap();
    let env_state = env.save_state();
    let obs_at_save = obs;
    let reference = run_sac(&mut sac, &mut env, &mut obs, &mut rng, 1_000);

    // Resumed: load, restore the environment, run the same 1,000 steps.
    let (mut resumed, mut rng2) = Sac::load(&dir).unwrap();
    let mut env2 = Pendulum::new();
    env2.restore_state(&env_state);
    let mut obs2 = obs_at_save;
    let continued = run_sac(&mut resumed, &mut env2, &mut obs2, &mut rng2, 1_000);
    assert_eq!(continued.len(), 1_000);
    assert_eq!(reference, continued, "resumed updates differ");
    assert_eq!(params(&sac), params(&resumed));
    assert_eq!(resumed.replay().len(), sac.replay().len());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sac_results_do_not_depend_on_the_thread_count() {
    let mut out = Vec::new();
    for threads in [1, 2] {
        let mut rng = eatc_core::rng_from_seed(5);
        let mut sac = Sac::new(
            small_sac(threads),
            3,
            &Space::uniform_box(1, -2.0, 2.0),
            0,
            &mut rng,
        )
        .unwrap();
        let mut env = Pendulum::new();
        let mut obs = [0.0f32; 3];
        env.reset(TASK, &mut rng, &mut obs);
        let stats = run_sac(&mut sac, &mut env, &mut obs, &mut rng, 200);
        out.push((stats, params(&sac)));
    }
    assert_eq!(out[0], out[1]);
}

#[test]
fn sac_checkpoint_without_replay_is_small_and_loads_empty() {
    let mut rng = eatc_core::rng_from_seed(1);
    let mut sac = Sac::new(
        small_sac(1),
        3,
        &Space::uniform_box(1, -2.0, 2.0),
        0,
        &mut rng,
    )
    .unwrap();
    let mut env = Pendulum::new();
    let mut obs = [0.0f32; 3];
    env.reset(TASK, &mut rng, &mut obs);
    run_sac(&mut sac, &mut env, &mut obs, &mut rng, 80);
    let dir = tmp_dir("sac-skip");
    sac.save(&dir, &rng, ReplaySave::Skip).unwrap();
    assert!(!dir.join("replay.safetensors").exists());
    let (back, _) = Sac::load(&dir).unwrap();
    assert!(back.replay().is_empty());
    assert_eq!(params(&back), params(&sac));
    assert_eq!(back.updates(), sac.updates());
    // A corrupted weight file is an error naming the file.
    std::fs::write(dir.join("critic_qf1.safetensors"), b"garbage").unwrap();
    let e = Sac::load(&dir).unwrap_err().to_string();
    assert!(e.contains("critic_qf1.safetensors"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn nan_reward_stops_training_naming_the_critic_loss_and_step() {
    let mut rng = eatc_core::rng_from_seed(2);
    let cfg = SacConfig {
        learning_starts: 0,
        ..small_sac(1)
    };
    let mut sac = Sac::new(cfg, 3, &Space::uniform_box(1, -2.0, 2.0), 0, &mut rng).unwrap();
    for k in 0..40 {
        let r = if k == 17 { f32::NAN } else { -1.0 };
        sac.store(&Transition {
            obs: &[0.1, 0.2, 0.3],
            action: &[0.5],
            reward: r,
            next_obs: &[0.2, 0.3, 0.4],
            terminated: false,
            truncated: false,
            goal: &[],
        });
    }
    // Batches of 32 from 40 rows hit the NaN row in the first update (with
    // overwhelming probability, and deterministically for this seed).
    let err = (0..10)
        .find_map(|_| sac.update(&mut rng).err())
        .expect("NaN must be caught");
    match &err {
        RlError::NonFiniteLoss {
            what,
            step,
            learner,
            ..
        } => {
            assert_eq!((*what, *learner), ("critic loss", "sac"));
            assert_eq!(*step, sac.updates() + 1);
        }
        other => panic!("unexpected error {other}"),
    }
    let msg = err.to_string();
    assert!(
        msg.contains("critic loss") && msg.contains("update"),
        "{msg}"
    );
}

#[test]
fn discrete_sac_resume_is_exact() {
    let cfg = DiscreteSacConfig {
        hidden: vec![16, 16],
        batch_size: 16,
        buffer_capacity: 1_000,
        learning_starts: 20,
        ..DiscreteSacConfig::default()
    };
    let step = |sac: &mut DiscreteSac, rng: &mut Rng, n: usize| {
        let mut out = Vec::new();
        let mut a = [0.0f32];
        for _ in 0..n {
            let o = [
                rng.random_range(-1.0f32..1.0),
                rng.random_range(-1.0f32..1.0),
                0.5,
            ];
            sac.act(&o, ActMode::Explore, rng, &mut a);
            let r = if a[0] == 1.0 { o[0] } else { -o[0] };
            sac.store(&Transition {
                obs: &o,
                action: &a,
                reward: r,
                next_obs: &o,
                terminated: true,
                truncated: false,
                goal: &[0.0],
            });
            if let Some(s) = sac.train_step(rng).unwrap() {
                out.push(s);
            }
        }
        out
    };
    // two threads give the same updates as one
    let runs: Vec<_> = [1, 2]
        .into_iter()
        .map(|threads| {
            let mut rng = eatc_core::rng_from_seed(4);
            let cfg = DiscreteSacConfig {
                threads,
                ..cfg.clone()
            };
            let mut sac = DiscreteSac::new(cfg, 3, 3, 1, &mut rng).unwrap();
            step(&mut sac, &mut rng, 120)
        })
        .collect();
    assert!(runs[0].len() > 50);
    assert_eq!(runs[0], runs[1], "discrete SAC depends on the thread count");
    let mut rng = eatc_core::rng_from_seed(4);
    let mut sac = DiscreteSac::new(cfg, 3, 3, 1, &mut rng).unwrap();
    step(&mut sac, &mut rng, 60);
    let dir = tmp_dir("dsac-resume");
    sac.save(&dir, &rng, ReplaySave::Include).unwrap();
    let reference = step(&mut sac, &mut rng, 200);
    let (mut back, mut rng2) = DiscreteSac::load(&dir).unwrap();
    let continued = step(&mut back, &mut rng2, 200);
    assert_eq!(reference, continued);
    std::fs::remove_dir_all(&dir).ok();
}

/// A setting JSON cannot hold as a number (the squared loss, δ = ∞) still
/// gives a checkpoint that loads with the same config; `serde_json` alone
/// writes ∞ as `null`, which no `f32` reads back.
#[test]
fn a_squared_loss_discrete_sac_checkpoint_loads_with_its_config() {
    let cfg = DiscreteSacConfig {
        hidden: vec![8],
        batch_size: 4,
        buffer_capacity: 64,
        critic_huber_delta: f32::INFINITY,
        ..DiscreteSacConfig::default()
    };
    let mut rng = eatc_core::rng_from_seed(1);
    let sac = DiscreteSac::new(cfg.clone(), 3, 3, 1, &mut rng).unwrap();
    let dir = tmp_dir("dsac-inf");
    sac.save(&dir, &rng, ReplaySave::Include).unwrap();
    let (back, _) = DiscreteSac::load(&dir).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back.config(), &cfg);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a2c_resume_is_exact() {
    let run = |a2c: &mut A2c, rng: &mut Rng, n: usize| {
        let mut out = Vec::new();
        let mut a = [0.0f32; 2];
        for _ in 0..n {
            for _ in 0..5 {
                let o = [rng.random_range(-1.0f32..1.0)];
                a2c.act(&o, ActMode::Explore, rng, &mut a);
                a2c.record(&o, &a, -(a[0] - o[0]).powi(2), &o, false, true);
            }
            out.push(a2c.update().unwrap());
        }
        out
    };
    let mut rng = eatc_core::rng_from_seed(9);
    let mut a2c = A2c::new(
        A2cConfig::default(),
        1,
        PolicyKind::Gaussian { dim: 2 },
        &mut rng,
    )
    .unwrap();
    run(&mut a2c, &mut rng, 10);
    let dir = tmp_dir("a2c-resume");
    a2c.save(&dir, &rng).unwrap();
    let reference = run(&mut a2c, &mut rng, 20);
    let (mut back, mut rng2) = A2c::load(&dir).unwrap();
    assert_eq!(reference, run(&mut back, &mut rng2, 20));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a2c_nan_reward_names_the_loss() {
    let mut rng = eatc_core::rng_from_seed(0);
    let mut a2c = A2c::new(
        A2cConfig::default(),
        1,
        PolicyKind::Categorical { n: 3 },
        &mut rng,
    )
    .unwrap();
    a2c.record(&[0.0], &[1.0], f32::INFINITY, &[0.0], true, false);
    let e = a2c.update().unwrap_err().to_string();
    assert!(
        e.contains("loss") && e.contains("update 1") && e.contains("a2c"),
        "{e}"
    );
}
