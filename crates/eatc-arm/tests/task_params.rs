//! The arm's task parameters (ALP-GMM "control all", paper Table 11):
//! `[start joints…, goal x, goal y, goal z]`.

use eatc_arm::{ArmConfig, ArmEnv};
use eatc_core::{rng_from_seed, Env, EnvParams, GoalEnv, Perturbation, Restore, Split, TaskRef};

fn small() -> ArmConfig {
    ArmConfig {
        train_envs: 2,
        tasks_per_train_env: 3,
        heldout_tasks_per_train_env: 1,
        test_tasks: 1,
        ..ArmConfig::default()
    }
}

const A: TaskRef = TaskRef {
    split: Split::Train,
    env: 0,
    task: 0,
};
const B: TaskRef = TaskRef {
    split: Split::Train,
    env: 0,
    task: 1,
};

fn obs_of(env: &ArmEnv) -> Vec<f32> {
    let mut o = vec![0.0; env.spec().observation.flat_dim()];
    env.observe(&mut o);
    o
}

fn params_of(env: &ArmEnv) -> Vec<f32> {
    let mut p = vec![0.0; env.chain().dof() + 3];
    env.task_params(&mut p);
    p
}

fn dist(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

/// The env reset to `A`, and task `B`'s parameters, observation, start tip
/// and goal (`B` shares `A`'s obstacle layout, so its placement is valid on it).
fn setup() -> (ArmEnv, Vec<f32>, Vec<f32>) {
    let mut env = ArmEnv::new(small()).expect("arm config");
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut rng = rng_from_seed(2);
    env.reset(B, &mut rng, &mut obs);
    let pb = params_of(&env);
    env.reset(A, &mut rng, &mut obs);
    (env, pb, obs)
}

#[test]
fn task_params_space_and_read_back() {
    let (env, pb, _) = setup();
    let n = env.chain().dof();
    let space = env.task_param_space().expect("the arm exposes task params");
    assert_eq!(space.flat_dim(), n + 3);
    let p = params_of(&env);
    assert!(space.contains(&p) && space.contains(&pb));
    let s = env.state();
    for i in 0..n {
        assert_eq!(p[i], s.q[i] as f32, "right after reset the start is q");
    }
    assert_eq!(&p[n..], &s.goal.map(|v| v as f32));
    assert_ne!(p, pb);
}

#[test]
fn task_params_set_the_phase_endpoints_observation_and_achieved_goal() {
    let (mut env, pb, _) = setup();
    let n = env.chain().dof();
    let mut rng = rng_from_seed(2);
    let mut obs_b = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(B, &mut rng, &mut obs_b);
    let (mut sb, mut gb) = ([0.0; 3], [0.0; 3]);
    env.phase_endpoints(0, &mut sb, &mut gb);
    let mut obs = vec![0.0; obs_b.len()];
    env.reset(A, &mut rng, &mut obs);
    let suite_a = env.save_state();
    let before = env.counters();

    assert_eq!(env.set_task_params(&pb), Perturbation::Accepted);
    assert_eq!(
        env.counters().accepted_proposals,
        before.accepted_proposals + 1
    );
    assert_eq!(params_of(&env), pb);
    assert_eq!(env.phase(), 0);
    assert_eq!(env.state().task, Some(A), "the suite's task ref is kept");
    let (mut s, mut g) = ([0.0; 3], [0.0; 3]);
    env.phase_endpoints(0, &mut s, &mut g);
    assert!(dist(&s, &sb) < 1e-5, "start tip {s:?} vs {sb:?}");
    assert_eq!(g, gb, "the goal is B's");
    let mut achieved = [0.0; 3];
    env.achieved_goal(&mut achieved);
    assert!(dist(&achieved, &sb) < 1e-5);
    // the observation is B's (up to the f32 rounding of the start joints)
    let o = obs_of(&env);
    assert!(dist(&o, &obs_b) < 1e-4, "observation differs from B's");
    assert!(dist(&o, &obs) > 1e-2, "observation still A's");
    for i in 0..n {
        assert_eq!(env.state().q[i], f64::from(pb[i]));
    }
    // stepping runs on from the new start as it does from B's
    let action = [0.3, -0.2, 0.1];
    let mut stepped = obs.clone();
    let out = env.step(&action, &mut rng, &mut stepped);
    assert!(!out.terminated);
    let mut stepped_b = obs.clone();
    env.reset(B, &mut rng, &mut obs_b);
    env.step(&action, &mut rng, &mut stepped_b);
    assert!(dist(&stepped, &stepped_b) < 1e-3, "step differs from B's");

    // a reset restores the suite's task
    env.reset(A, &mut rng, &mut obs);
    assert_eq!(env.save_state(), suite_a);
}

#[test]
fn task_params_out_of_bounds_are_clipped() {
    let (mut env, pb, _) = setup();
    let n = env.chain().dof();
    let space = env.task_param_space().expect("exposed").clone();
    let eatc_core::Space::Box { low, high } = &space else {
        panic!("a box space")
    };
    let (low, high) = (low.clone(), high.clone());
    // push one coordinate far beyond a bound; some of these clipped
    // placements are feasible, and those read back exactly at the bound
    let mut clipped = 0;
    for i in 0..n + 3 {
        for over in [-1e3f32, 1e3] {
            let mut p = pb.clone();
            p[i] = over;
            let before = env.save_state();
            match env.set_task_params(&p) {
                Perturbation::Accepted => {
                    let back = params_of(&env);
                    let bound = if over < 0.0 { low[i] } else { high[i] };
                    assert_eq!(back[i], bound, "coordinate {i} clipped to its bound");
                    assert!(space.contains(&back));
                    clipped += 1;
                }
                Perturbation::RevertedInfeasible | Perturbation::RevertedProtected => {
                    assert_eq!(env.save_state(), before)
                }
            }
        }
    }
    assert!(clipped >= 4, "only {clipped} clipped placements accepted");
    // NaN clips to the middle of the range
    let mut p = pb.clone();
    p[0] = f32::NAN;
    if env.set_task_params(&p) == Perturbation::Accepted {
        assert_eq!(params_of(&env)[0], 0.5 * (low[0] + high[0]));
    }
}

#[test]
fn infeasible_placements_are_rejected_and_leave_the_state_identical() {
    let (mut env, pb, _) = setup();
    let n = env.chain().dof();
    assert_eq!(env.set_task_params(&pb), Perturbation::Accepted);
    let before = env.save_state();
    let bytes: Vec<u32> = obs_of(&env).iter().map(|v| v.to_bits()).collect();
    let counters = env.counters();
    let start_tip = env.state().start_ee.map(|v| v as f32);
    let cube = env.obstacles()[0].center.map(|v| v as f32);
    let w = env.config().workspace;

    let with_goal = |g: [f32; 3]| {
        let mut p = pb.clone();
        p[n..].copy_from_slice(&g);
        p
    };
    // the tip straight down: the wrist in the floor or the tip out of the workspace
    let mut down = pb.clone();
    down[..n].fill(0.0);
    down[1] = env.chain().limits()[1].upper as f32;
    down[3] = env.chain().limits()[3].lower as f32;
    let down_q: Vec<f64> = down[..n].iter().map(|&v| f64::from(v)).collect();
    let (mut frames, _) = env.chain().buffers();
    env.chain().forward(&down_q, &mut frames);
    let tip = frames[frames.len() - 1].translation;
    let in_ws = (0..3).all(|i| tip[i] >= w.low[i] && tip[i] <= w.high[i]);
    assert!(
        !in_ws || !env.config_is_free(&down_q),
        "the test's bad start {down_q:?} is valid"
    );
    let cases: Vec<(&str, Vec<f32>)> = vec![
        ("goal in an obstacle", with_goal(cube)),
        ("goal on the start tip", with_goal(start_tip)),
        (
            "goal out of reach",
            with_goal([w.high[0] as f32, w.high[1] as f32, w.high[2] as f32]),
        ),
        ("start in collision or out of the workspace", down),
    ];
    let k = cases.len() as u64;
    for (what, p) in cases {
        assert_eq!(
            env.set_task_params(&p),
            Perturbation::RevertedInfeasible,
            "{what} must be rejected"
        );
        assert_eq!(env.save_state(), before, "{what}: the state changed");
        let now: Vec<u32> = obs_of(&env).iter().map(|v| v.to_bits()).collect();
        assert_eq!(now, bytes, "{what}: the observation changed");
    }
    assert_eq!(
        env.counters().infeasible_proposals,
        counters.infeasible_proposals + k
    );
    assert_eq!(params_of(&env), pb);
}
