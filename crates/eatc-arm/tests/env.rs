//! The arm environment: conformance suite, task generation, collisions,
//! success, perturbation, rendering.

use eatc_arm::{ActionMode, ArmConfig, ArmEnv, PARAMS_PER_OBSTACLE};
use eatc_core::conformance::{check_env, check_perturbable, check_restore, CheckConfig};
use eatc_core::{
    rng_from_seed, Env, EnvParams, GoalEnv, Overlay, Perturbable, Perturbation, Render, Restore,
    Shape, Split,
};
use glam::DVec3;

fn small(mode: ActionMode) -> ArmConfig {
    ArmConfig {
        train_envs: 4,
        tasks_per_train_env: 3,
        heldout_tasks_per_train_env: 2,
        test_tasks: 4,
        action_mode: mode,
        ..ArmConfig::default()
    }
}

#[test]
fn conformance_cartesian() {
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let cfg = CheckConfig {
        tasks: 3,
        steps: 120,
        seed: 7,
    };
    check_env(&mut env, &cfg).unwrap();
    check_restore(&mut env, &cfg).unwrap();
    check_perturbable(
        &mut env,
        &CheckConfig {
            tasks: 2,
            steps: 40,
            seed: 7,
        },
    )
    .unwrap();
}

#[test]
fn conformance_joint_velocity() {
    let mut env = ArmEnv::new(small(ActionMode::JointVelocity)).unwrap();
    assert_eq!(env.spec().action.flat_dim(), 7);
    let cfg = CheckConfig {
        tasks: 2,
        steps: 120,
        seed: 3,
    };
    check_env(&mut env, &cfg).unwrap();
    check_restore(&mut env, &cfg).unwrap();
}

#[test]
fn spec_dimensions_and_suite() {
    let env = ArmEnv::new(ArmConfig::default()).unwrap();
    let s = env.spec();
    assert_eq!(s.name, "arm");
    assert_eq!(s.observation.flat_dim(), 2 * 7 + 9 + 4 * 5);
    assert_eq!(s.action.flat_dim(), 3);
    assert_eq!(s.goal.flat_dim(), 3);
    assert_eq!(s.context_dim, 20);
    assert_eq!(s.suite.len(Split::HeldOutEnv), 100);
    assert_eq!(env.perturbation_space().flat_dim(), 20);
    assert_eq!(env.param_space().flat_dim(), 20);
    assert!(s.goal_tolerance >= 0.02 && s.goal_tolerance <= 0.05);
}

#[test]
fn tasks_are_valid_and_deterministic() {
    let cfg = small(ActionMode::CartesianVelocity);
    let mut a = ArmEnv::new(cfg.clone()).unwrap();
    let mut b = ArmEnv::new(cfg.clone()).unwrap();
    let mut c = ArmEnv::new(ArmConfig {
        seed: 99,
        ..cfg.clone()
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; a.spec().observation.flat_dim()];
    let mut obs2 = obs.clone();
    let mut differs = false;
    for split in [Split::Train, Split::HeldOutEnv, Split::HeldOutTask] {
        for i in 0..a.spec().suite.len(split).min(4) {
            let task = a.spec().suite.task(split, i);
            a.reset(task, &mut rng, &mut obs);
            b.reset(task, &mut rng, &mut obs2);
            assert_eq!(obs, obs2, "{task:?} not deterministic");
            c.reset(task, &mut rng, &mut obs2);
            differs |= obs != obs2;
            let s = a.state().clone();
            // start collision-free, goal solution collision-free and on target
            assert!(a.config_is_free(&s.q), "{task:?}: start in collision");
            assert!(
                a.config_is_free(&s.goal_q),
                "{task:?}: goal configuration in collision"
            );
            let g = a.chain().tip_pose(&s.goal_q).translation;
            assert!((g - DVec3::from_array(s.goal)).length() <= 1e-3);
            assert!(a.chain().within_limits(&s.q, 0.0) && a.chain().within_limits(&s.goal_q, 0.0));
            assert!(a.spec().goal.contains(&s.goal.map(|v| v as f32)));
            assert!(
                (DVec3::from_array(s.goal) - DVec3::from_array(s.ee)).length()
                    >= a.config().min_goal_distance
            );
            assert!(a.is_feasible(), "{task:?}: generated task infeasible");
            let eps = a.config().goal_tolerance;
            for o in a.obstacles() {
                let outside =
                    (0..3).any(|k| (s.goal[k] - o.center[k]).abs() >= o.half_extents[k] + eps);
                assert!(outside, "{task:?}: goal {:?} inside {o:?}", s.goal);
            }
        }
    }
    assert!(differs, "another seed must give other tasks");
    // held-out tasks of a training environment share its layout, not its tasks
    let t = a.spec().suite.task(Split::Train, 0);
    let h = a.spec().suite.task(Split::HeldOutTask, 0);
    assert_eq!((t.env, h.env), (0, 0));
    a.reset(t, &mut rng, &mut obs);
    let (theta_t, goal_t) = (a.state().theta.clone(), a.state().goal);
    a.reset(h, &mut rng, &mut obs);
    assert_eq!(theta_t, a.state().theta);
    assert_ne!(goal_t, a.state().goal);
}

/// Cartesian P-controller straight at the goal.
fn greedy(env: &ArmEnv) -> [f32; 3] {
    let s = env.state();
    let d = DVec3::from_array(s.goal) - DVec3::from_array(s.ee);
    let v = d / (env.config().max_ee_speed * env.config().control_period);
    let v = if v.length() > 1.0 { v / v.length() } else { v };
    [v.x as f32, v.y as f32, v.z as f32]
}

#[test]
fn greedy_controller_reaches_some_goals_and_success_is_consistent() {
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let mut rng = rng_from_seed(1);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let (mut successes, mut collisions) = (0, 0);
    for i in 0..env.spec().suite.len(Split::Train) {
        env.reset(env.spec().suite.task(Split::Train, i), &mut rng, &mut obs);
        loop {
            let a = greedy(&env);
            let out = env.step(&a, &mut rng, &mut obs);
            if out.success {
                successes += 1;
                assert!(out.terminated && env.phase() == 1 && out.reward >= 150.0);
                let mut g = [0.0; 3];
                env.achieved_goal(&mut g);
                let (mut s0, mut tgt) = ([0.0; 3], [0.0; 3]);
                env.phase_endpoints(0, &mut s0, &mut tgt);
                assert!(env.goal_distance(&g, &tgt) <= env.spec().goal_tolerance);
            }
            if env.last_step_collided() {
                collisions += 1;
                assert!(out.terminated && !out.success);
            }
            if out.terminated || out.truncated {
                break;
            }
        }
    }
    assert!(successes >= 3, "greedy reached only {successes} goals");
    assert_eq!(env.counters().successes, successes);
    assert_eq!(env.counters().collisions, collisions);
}

#[test]
fn driving_into_an_obstacle_terminates_and_is_counted() {
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let mut rng = rng_from_seed(2);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(env.spec().suite.task(Split::Train, 0), &mut rng, &mut obs);
    let ee = env.state().ee;
    let mut theta = vec![0.0f32; 20];
    env.params(&mut theta);
    // put obstacle 0 a few centimetres from the end effector, in some free direction
    let mut placed = None;
    for dir in [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ] {
        let mut t = theta.clone();
        for i in 0..3 {
            t[i] = (ee[i] + 0.12 * dir[i]) as f32;
        }
        t[3] = 0.06;
        if env.set_params(&t) == Perturbation::Accepted {
            placed = Some(dir);
            break;
        }
    }
    let dir = placed.expect("some direction next to the hand is free");
    assert!(!env.collided(), "no collision before the first step");
    let mut steps = 0;
    let last = loop {
        let before = DVec3::from_array(env.state().ee);
        let out = env.step(
            &[dir[0] as f32, dir[1] as f32, dir[2] as f32],
            &mut rng,
            &mut obs,
        );
        steps += 1;
        if out.terminated || out.truncated {
            assert!(out.terminated && !out.success, "{out:?}");
            break (out, before);
        }
        assert!(!env.collided(), "collided() before the collision");
        assert!(steps < 50, "never hit the obstacle");
    };
    // the trainer's collision-rate metric reads GoalEnv::collided (issue 17)
    assert!(
        env.collided(),
        "an episode ended by a collision must say so"
    );
    assert!(env.last_step_collided());
    assert!(env.last_step_info().collided);
    assert!(env.state().done);
    assert_eq!(env.counters().collisions, 1);
    // the collision costs `collision_reward` on top of the step's shaping
    let (out, before) = last;
    let cfg = env.config();
    let goal = DVec3::from_array(env.state().goal);
    let ee = DVec3::from_array(env.state().ee);
    let shaping = cfg.goal_shaping_scale * ((before - goal).length() - (ee - goal).length())
        / cfg.goal_shaping_unit;
    assert!(cfg.collision_reward < 0.0);
    assert!(
        (f64::from(out.reward) - (shaping + cfg.collision_reward)).abs() < 1e-4,
        "{} vs {shaping} + {}",
        out.reward,
        cfg.collision_reward
    );
    let scene = env.render(&Overlay::default());
    assert!(scene.caption.contains("COLLISION"));
    env.reset(env.spec().suite.task(Split::Train, 0), &mut rng, &mut obs);
    assert!(!env.collided(), "reset clears the collision flag");
}

#[test]
fn a_pursued_sub_goal_redirects_the_goal_shaping() {
    // a step toward the goal, measured against a pursued sub-goal at the
    // start: it moves away from the sub-goal and is paid negatively
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let cfg = env.config().clone();
    let mut rng = rng_from_seed(5);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(env.spec().suite.task(Split::Train, 0), &mut rng, &mut obs);
    let saved = env.save_state();
    let a = greedy(&env);
    let toward_goal = env.step(&a, &mut rng, &mut obs).reward;
    env.restore_state(&saved);
    let start = env.state().ee;
    env.pursue(Some(&[start[0] as f32, start[1] as f32, start[2] as f32]));
    let out = env.step(&a, &mut rng, &mut obs);
    let moved = (DVec3::from_array(env.state().ee) - DVec3::from_array(start)).length();
    assert!(toward_goal > 0.0, "{toward_goal}");
    let want = -cfg.goal_shaping_scale * moved / cfg.goal_shaping_unit;
    assert!(
        (f64::from(out.reward) - want).abs() < 1e-3,
        "{} vs {want}",
        out.reward
    );
    env.reset(env.spec().suite.task(Split::Train, 0), &mut rng, &mut obs);
    assert_eq!(env.state().pursued, None, "a reset pursues the goal again");
}

#[test]
fn reward_is_goal_distance_shaping_that_telescopes() {
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let cfg = env.config().clone();
    let mut rng = rng_from_seed(5);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut checked_away = false;
    for i in 0..env.spec().suite.len(Split::Train) {
        env.reset(env.spec().suite.task(Split::Train, i), &mut rng, &mut obs);
        let goal = DVec3::from_array(env.state().goal);
        let d0 = (DVec3::from_array(env.state().ee) - goal).length();
        // a step straight away from the goal is paid negatively: the old speed
        // term paid any motion
        if !checked_away {
            let saved = env.save_state();
            let a = greedy(&env);
            let out = env.step(&[-a[0], -a[1], -a[2]], &mut rng, &mut obs);
            let d1 = (DVec3::from_array(env.state().ee) - goal).length();
            if !out.terminated && d1 > d0 + 1e-3 {
                assert!(out.reward < 0.0, "moving away paid {}", out.reward);
                let want = cfg.goal_shaping_scale * (d0 - d1) / cfg.goal_shaping_unit;
                assert!((f64::from(out.reward) - want).abs() < 1e-4);
                checked_away = true;
            }
            env.restore_state(&saved);
        }
        let mut ret = 0.0f64;
        let out = loop {
            let a = greedy(&env);
            let out = env.step(&a, &mut rng, &mut obs);
            ret += f64::from(out.reward);
            if out.terminated || out.truncated {
                break out;
            }
        };
        let d_t = (DVec3::from_array(env.state().ee) - goal).length();
        let mut want = cfg.goal_shaping_scale * (d0 - d_t) / cfg.goal_shaping_unit;
        if out.success {
            want += cfg.success_reward;
        }
        if env.collided() {
            want += cfg.collision_reward;
        }
        assert!(
            (ret - want).abs() < 1e-3,
            "task {i}: return {ret} vs {want}"
        );
    }
    assert!(checked_away);
}

#[test]
fn perturbation_is_clipped_per_eq5_and_within_bounds() {
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let mut rng = rng_from_seed(4);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(env.spec().suite.task(Split::Train, 1), &mut rng, &mut obs);
    let before = env.state().theta.clone();
    let step = env.config().obstacle_ranges.step;
    let huge = vec![10.0f32; 20];
    match env.perturb(&huge) {
        Perturbation::Accepted => {
            let after = &env.state().theta;
            for (i, (a, b)) in after.iter().zip(&before).enumerate() {
                let j = i % PARAMS_PER_OBSTACLE;
                let max = env.config().obstacle_ranges.max[j];
                let want = (b + step[j]).min(max);
                assert!((a - want).abs() < 1e-6, "param {i}: {a} vs {want}");
            }
        }
        Perturbation::RevertedInfeasible | Perturbation::RevertedProtected => {
            assert_eq!(env.state().theta, before)
        }
    }
    // a zero change is always feasible on a feasible task
    let saved = env.save_state();
    assert_eq!(env.perturb(&[0.0; 20]), Perturbation::Accepted);
    assert_eq!(env.save_state().theta, saved.theta);
    let mut ctx = vec![0.0; 20];
    env.context(&mut ctx);
    let mut pobs = vec![0.0; env.perturbation_obs_dim()];
    env.perturbation_obs(&mut pobs);
    assert!((pobs[0] as f64 - (env.state().theta[0] - env.state().ee[0])).abs() < 1e-6);
    // an obstacle dropped onto the arm is infeasible and reverted
    let mut theta = vec![0.0f32; 20];
    env.params(&mut theta);
    let ee = env.state().ee;
    let mut t = theta.clone();
    t[..4].copy_from_slice(&[ee[0] as f32, ee[1] as f32, ee[2] as f32, 0.15]);
    let saved = env.save_state();
    assert_eq!(env.set_params(&t), Perturbation::RevertedInfeasible);
    assert_eq!(env.save_state(), saved);
    assert!(env.counters().infeasible_proposals >= 1);
    // a small cube on the goal point (the arm is elsewhere) is infeasible too
    let g = env.state().goal;
    let mut t = theta.clone();
    t[..4].copy_from_slice(&[g[0] as f32, g[1] as f32, g[2] as f32, 0.03]);
    assert_eq!(env.set_params(&t), Perturbation::RevertedInfeasible);
    assert_eq!(env.save_state(), saved);
}

#[test]
fn project_subgoal_leaves_obstacles() {
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let mut rng = rng_from_seed(4);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(env.spec().suite.task(Split::Train, 0), &mut rng, &mut obs);
    let o = env.obstacles()[0];
    let mut g = [
        o.center[0] as f32,
        o.center[1] as f32,
        o.center[2] as f32 + 0.001,
    ];
    env.project_subgoal(&mut g);
    let inside = (0..3).all(|i| (f64::from(g[i]) - o.center[i]).abs() < o.half_extents[i]);
    assert!(!inside, "{g:?} still inside {o:?}");
    assert!(env.spec().goal.contains(&g));
    let mut far = [5.0f32, -5.0, 5.0];
    env.project_subgoal(&mut far);
    assert!(env.spec().goal.contains(&far));
}

#[test]
fn render_has_both_views_and_overlays() {
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let mut rng = rng_from_seed(4);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(
        env.spec().suite.task(Split::HeldOutEnv, 0),
        &mut rng,
        &mut obs,
    );
    let plain = env.render(&Overlay::default());
    let mut prev = vec![0.0; 20];
    env.params(&mut prev);
    let overlay = Overlay {
        paths: vec![vec![
            vec![0.3, 0.0, 0.5],
            vec![0.4, 0.1, 0.4],
            vec![0.5, 0.2, 0.3],
        ]],
        previous_params: Some(prev),
    };
    let scene = env.render(&overlay);
    assert!(scene.shapes.len() > plain.shapes.len());
    let b = scene.bounds;
    assert!(b[2] > b[0] && b[3] > b[1]);
    // two obstacle rectangles per cube (top + side), filled
    let filled = scene
        .shapes
        .iter()
        .filter(|s| matches!(s, Shape::Rect { fill: Some(c), .. } if c.0 == 0 && c.1 == 200))
        .count();
    assert_eq!(filled, 2 * 5);
    // every shape lies inside the viewport
    let inside = |p: &[f32; 2]| p[0] >= b[0] && p[0] <= b[2] && p[1] >= b[1] && p[1] <= b[3];
    for s in &scene.shapes {
        match s {
            Shape::Circle { center, .. } => assert!(inside(center), "{s:?}"),
            Shape::Line { points, .. } => assert!(points.iter().all(inside), "{s:?}"),
            _ => {}
        }
    }
    assert!(scene.caption.contains("HeldOutEnv"));
}

#[test]
fn bad_config_is_rejected_with_the_field_name() {
    let err = ArmEnv::new(ArmConfig {
        goal_tolerance: -1.0,
        ..ArmConfig::default()
    })
    .unwrap_err();
    assert!(err.to_string().contains("goal_tolerance"), "{err}");
    let err = ArmEnv::new(ArmConfig {
        rest_posture: Some(vec![0.0; 3]),
        ..ArmConfig::default()
    })
    .unwrap_err();
    assert!(err.to_string().contains('7'), "{err}");
    let cfg: ArmConfig =
        serde_json::from_str(r#"{"seed": 5, "action_mode": "JointVelocity"}"#).unwrap();
    assert_eq!((cfg.seed, cfg.action_mode), (5, ActionMode::JointVelocity));
    assert!(serde_json::from_str::<ArmConfig>(r#"{"sed": 5}"#).is_err());
}

#[test]
fn env_is_send_for_parallel_rollouts() {
    fn is_send<T: Send>(_: &T) {}
    let env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    is_send(&env);
    is_send(&env.save_state());
}

/// A generator change that would put a cube over a pending sub-goal is
/// reverted as protected, and the state is left as it was.
#[test]
fn perturbation_never_covers_a_protected_subgoal() {
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let mut rng = rng_from_seed(4);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(env.spec().suite.task(Split::Train, 1), &mut rng, &mut obs);
    let saved = env.save_state();
    // protect the centre of obstacle 0: any proposal keeps that cube over it
    let t = &env.state().theta;
    let protected = [t[0] as f32, t[1] as f32, t[2] as f32];
    assert_eq!(
        env.perturb_protecting(&[0.0; 20], &protected),
        Perturbation::RevertedProtected
    );
    assert_eq!(env.save_state(), saved);
    assert_eq!(env.counters().protected_proposals, 1);
    // a point far outside every cube does not stop a zero change
    assert_eq!(
        env.perturb_protecting(&[0.0; 20], &[10.0, 10.0, 10.0]),
        Perturbation::Accepted
    );
}

/// The trait's `collided()` agrees with the arm's own collision detection
/// after every step of random episodes, and some episodes do end in a
/// collision (the arm's collision rate was always reported as 0 before
/// `ArmEnv` overrode `collided`).
#[test]
fn conformance_collisions_are_reported() {
    let mut env = ArmEnv::new(small(ActionMode::CartesianVelocity)).unwrap();
    let cfg = CheckConfig {
        tasks: 6,
        steps: 200,
        seed: 3,
    };
    let stats = eatc_core::conformance::check_collisions(&mut env, &cfg, |e: &ArmEnv| {
        e.last_step_info().collided
    })
    .unwrap();
    assert!(stats.collision_ends > 0, "{stats:?}");
}
