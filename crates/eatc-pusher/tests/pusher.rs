//! Integration tests of the pusher: conformance, physics sanity, determinism,
//! save/restore, solvability, the generator interface, rewards, config, render.

use eatc_core::conformance::{check_env, check_perturbable, check_restore, CheckConfig};
use eatc_core::{
    rng_from_seed, Env, EnvParams, GoalEnv, Overlay, Perturbable, Perturbation, Render, Restore,
    Shape, Split, TaskRef,
};
use eatc_pusher::feasibility::OccupancyGrid;
use eatc_pusher::geometry::{
    point_box_distance, segment_box_distance, table3, wall_clearance, HALF_MAP,
};
use eatc_pusher::observation::{
    obs_dim, BASE_TO_OBJECT, EE_TO_OBJECT, EE_TO_PRE_PUSH, FIXED_DIM, OBJECT_TO_GOAL,
    POSITION_SCALE,
};
use eatc_pusher::push::{phase_distance, pre_push_point, PRE_PUSH_OFFSET};
use eatc_pusher::{
    arm_clearance, EgBound, EgSelect, PusherConfig, PusherEnv, PusherError, ScriptedPusher,
    BASE_RADIUS, GOAL_REWARD, OBJECT_RADIUS,
};

fn small(seed: u64) -> PusherConfig {
    PusherConfig {
        seed,
        train_envs: 4,
        tasks_per_train_env: 6,
        test_envs: 3,
        heldout_tasks_per_train_env: 2,
        ..PusherConfig::default()
    }
}

fn task(env: usize, task: usize) -> TaskRef {
    TaskRef {
        split: Split::Train,
        env,
        task,
    }
}

/// Random actions on `tasks`, calling `check` after every step.
fn random_steps(
    env: &mut PusherEnv,
    tasks: &[TaskRef],
    steps: usize,
    seed: u64,
    mut check: impl FnMut(&PusherEnv),
) {
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(seed);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; spec.action.flat_dim()];
    for &t in tasks {
        env.reset(t, &mut rng, &mut obs);
        for _ in 0..steps {
            spec.action.sample(&mut rng, &mut act);
            let out = env.step(&act, &mut rng, &mut obs);
            check(env);
            if out.terminated || out.truncated {
                break;
            }
        }
    }
}

#[test]
fn conformance_suite_passes() {
    let mut env = PusherEnv::new(small(3)).unwrap();
    let cfg = CheckConfig::default();
    check_env(&mut env, &cfg).unwrap();
    check_restore(&mut env, &cfg).unwrap();
    check_perturbable(&mut env, &cfg).unwrap();
}

#[test]
fn conformance_runs_into_the_horizon() {
    // a short horizon so the truncation contract is exercised
    let mut env = PusherEnv::new(PusherConfig {
        horizon: 60,
        subtask_budget: 20,
        ..small(4)
    })
    .unwrap();
    check_env(
        &mut env,
        &CheckConfig {
            tasks: 2,
            steps: 100,
            seed: 1,
        },
    )
    .unwrap();
}

#[test]
fn zero_actions_nothing_drifts() {
    let mut env = PusherEnv::new(small(5)).unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(task(1, 2), &mut rng, &mut obs);
    let before = env.robot_state();
    for _ in 0..300 {
        let out = env.step(&[0.0; 6], &mut rng, &mut obs);
        assert!(!out.terminated);
    }
    let after = env.robot_state();
    for (a, b) in [
        (before.base, after.base),
        (before.object, after.object),
        (before.ee, after.ee),
    ] {
        assert!(
            (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5,
            "{a:?} drifted to {b:?}"
        );
    }
    assert_eq!(before.joints, after.joints);
}

#[test]
fn object_does_not_penetrate_obstacles_and_base_stays_in_the_map() {
    let mut env = PusherEnv::new(small(6)).unwrap();
    let tasks: Vec<TaskRef> = (0..4)
        .flat_map(|e| (0..2).map(move |t| task(e, t)))
        .collect();
    let mut worst_obj = f32::INFINITY;
    let mut worst_base = f32::INFINITY;
    let mut worst_arm = f32::INFINITY;
    random_steps(&mut env, &tasks, 400, 11, |env| {
        let s = env.robot_state();
        for t in env.obstacles() {
            worst_obj = worst_obj.min(point_box_distance(s.object, t) - OBJECT_RADIUS);
            worst_base = worst_base.min(point_box_distance(s.base, t) - BASE_RADIUS);
        }
        worst_obj = worst_obj.min(wall_clearance(s.object, OBJECT_RADIUS));
        worst_arm = worst_arm.min(arm_clearance(s.base, &s.joints, env.obstacles()));
        worst_base = worst_base.min(wall_clearance(s.base, BASE_RADIUS));
        assert!(
            s.ee[0].abs() <= HALF_MAP && s.ee[1].abs() <= HALF_MAP,
            "end effector left the map: {:?}",
            s.ee
        );
    });
    assert!(
        worst_obj > -0.003,
        "object penetrated an obstacle or wall by {}",
        -worst_obj
    );
    assert!(
        worst_base > -0.003,
        "base penetrated an obstacle or wall by {}",
        -worst_base
    );
}

#[test]
fn pushing_the_object_into_an_obstacle_or_a_wall_keeps_it_out() {
    // the obstacle-blind scripted pusher: put a box between object and goal and
    // let it shove the object against the box, then against the walls
    let mut env = PusherEnv::new(PusherConfig {
        n_obstacles: 1,
        tasks_per_train_env: 12,
        ..small(7)
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut act = [0.0; 6];
    let mut ctl = ScriptedPusher::obstacle_blind();
    let (mut contacts, mut worst) = (0, f32::INFINITY);
    for k in 0..12 {
        env.reset(task(0, k), &mut rng, &mut obs);
        let t = env.task();
        let mid = [
            0.5 * (t.object[0] + t.goal[0]),
            0.5 * (t.object[1] + t.goal[1]),
        ];
        if env.set_params(&[mid[0], mid[1], 0.06, 0.06]) != Perturbation::Accepted {
            continue;
        }
        ctl.reset();
        let mut closest = f32::INFINITY;
        for _ in 0..400 {
            ctl.act(&env, &mut act);
            env.step(&act, &mut rng, &mut obs);
            let s = env.robot_state();
            let c = (point_box_distance(s.object, &env.obstacles()[0]) - OBJECT_RADIUS)
                .min(wall_clearance(s.object, OBJECT_RADIUS));
            closest = closest.min(c);
        }
        contacts += usize::from(closest < 0.002);
        worst = worst.min(closest);
    }
    assert!(
        contacts >= 3,
        "the object was pushed against the box in only {contacts} tasks"
    );
    assert!(worst > -0.003, "object penetrated the box by {}", -worst);
}

#[test]
fn same_seed_and_actions_give_identical_trajectories() {
    let mut a = PusherEnv::new(small(8)).unwrap();
    let mut b = PusherEnv::new(small(8)).unwrap();
    let run = |env: &mut PusherEnv| {
        let mut trace = Vec::new();
        random_steps(env, &[task(2, 3), task(0, 1)], 150, 21, |env| {
            let s = env.robot_state();
            trace.extend_from_slice(&[
                s.base[0],
                s.base[1],
                s.object[0],
                s.object[1],
                s.ee[0],
                s.ee[1],
            ]);
        });
        trace
    };
    let (ta, tb) = (run(&mut a), run(&mut b));
    assert!(!ta.is_empty());
    assert_eq!(ta, tb);
    // and the suite is a function of the seed
    let c = PusherEnv::new(small(9)).unwrap();
    assert_eq!(a.layout(task(1, 0)), b.layout(task(1, 0)));
    assert_ne!(a.layout(task(1, 0)), c.layout(task(1, 0)));
    assert_ne!(a.suite_task(task(1, 0)), a.suite_task(task(1, 1)));
    let held = TaskRef {
        split: Split::HeldOutTask,
        env: 1,
        task: 0,
    };
    assert_eq!(
        a.layout(held),
        a.layout(task(1, 0)),
        "held-out tasks use the training layouts"
    );
    assert_ne!(a.suite_task(held), a.suite_task(task(1, 0)));
}

#[test]
fn save_restore_reproduces_a_trajectory_with_perturbations() {
    let mut env = PusherEnv::new(small(10)).unwrap();
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(5);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; 6];
    env.reset(task(3, 4), &mut rng, &mut obs);
    for _ in 0..50 {
        spec.action.sample(&mut rng, &mut act);
        env.step(&act, &mut rng, &mut obs);
    }
    let saved = env.save_state();
    let saved_rng = rng.clone();
    let mut run = |env: &mut PusherEnv, mut rng: eatc_core::Rng| {
        let mut trace = Vec::new();
        let mut b = vec![0.0; 12];
        for i in 0..120 {
            if i % 30 == 0 {
                env.perturbation_space().clone().sample(&mut rng, &mut b);
                trace.push(f32::from(env.perturb(&b) == Perturbation::Accepted));
            }
            spec.action.sample(&mut rng, &mut act);
            let out = env.step(&act, &mut rng, &mut obs);
            trace.extend_from_slice(&obs);
            trace.push(out.reward);
        }
        trace
    };
    let first = run(&mut env, saved_rng.clone());
    let theta_after = env.obstacles().to_vec();
    env.restore_state(&saved);
    assert_eq!(env.save_state(), saved);
    let second = run(&mut env, saved_rng);
    assert_eq!(first, second);
    assert_eq!(env.obstacles(), &theta_after[..]);
}

#[test]
fn scripted_controller_solves_obstacle_free_tasks() {
    let tasks = 40;
    let mut env = PusherEnv::new(PusherConfig {
        n_obstacles: 0,
        train_envs: 1,
        tasks_per_train_env: tasks,
        seed: 17,
        ..PusherConfig::default()
    })
    .unwrap();
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; 6];
    let mut ctl = ScriptedPusher::new();
    let mut solved = 0;
    let mut steps = 0;
    for i in 0..tasks {
        env.reset(task(0, i), &mut rng, &mut obs);
        ctl.reset();
        let mut goal_rewards = 0;
        loop {
            ctl.act(&env, &mut act);
            let out = env.step(&act, &mut rng, &mut obs);
            if out.reward >= GOAL_REWARD - 1.0 {
                goal_rewards += 1;
            }
            if out.success {
                assert!(out.terminated && env.phase() == 2);
                solved += 1;
                steps += env.steps();
                break;
            }
            if out.truncated {
                break;
            }
        }
        assert!(goal_rewards <= 1, "the goal reward is paid once");
    }
    assert!(
        solved * 10 >= tasks * 8,
        "scripted controller solved only {solved}/{tasks}"
    );
    let mean = steps as f32 / solved as f32;
    assert!(
        mean >= 200.0,
        "tasks should be long-horizon, solved in {mean} steps on average"
    );
}

/// A suite with one training environment (the paper's ablation setting,
/// `experiments/table2-medium-pusher-one-env.toml`) is the same test split
/// as the default suite's, and its one environment is the default suite's
/// first (or, with `first_train_env`, another one), with the same first
/// tasks: results of the settings are measured on the same test
/// environments, and only the training layouts differ.
#[test]
fn the_test_split_does_not_depend_on_the_training_split() {
    let many = PusherEnv::new(small(5)).unwrap();
    let one = PusherEnv::new(PusherConfig {
        train_envs: 1,
        tasks_per_train_env: 10,
        heldout_tasks_per_train_env: 5,
        ..small(5)
    })
    .unwrap();
    let at = |split, env, task| TaskRef { split, env, task };
    for e in 0..3 {
        let t = at(Split::HeldOutEnv, e, 0);
        assert_eq!(one.layout(t), many.layout(t), "test layout {e}");
        assert_eq!(one.suite_task(t), many.suite_task(t), "test task {e}");
    }
    assert_eq!(one.layout(task(0, 0)), many.layout(task(0, 0)));
    for k in 0..6 {
        assert_eq!(one.suite_task(task(0, k)), many.suite_task(task(0, k)));
    }
    for k in 0..2 {
        let t = at(Split::HeldOutTask, 0, k);
        assert_eq!(one.suite_task(t), many.suite_task(t));
    }
    // and the layouts of a training split do vary: the one environment is
    // not what every environment of the default suite looks like
    assert_ne!(many.layout(task(0, 0)), many.layout(task(1, 0)));
    // `first_train_env` picks another of them, with its tasks, and leaves
    // the test split alone
    let third = PusherEnv::new(PusherConfig {
        train_envs: 1,
        first_train_env: 2,
        ..small(5)
    })
    .unwrap();
    assert_eq!(third.layout(task(0, 0)), many.layout(task(2, 0)));
    for k in 0..6 {
        assert_eq!(third.suite_task(task(0, k)), many.suite_task(task(2, k)));
    }
    let new_task = |env| at(Split::HeldOutTask, env, 1);
    assert_eq!(third.suite_task(new_task(0)), many.suite_task(new_task(2)));
    let t = at(Split::HeldOutEnv, 1, 0);
    assert_eq!(third.layout(t), many.layout(t));
}

#[test]
fn perturbations_respect_bounds_and_feasibility() {
    let mut env = PusherEnv::new(PusherConfig {
        eg_beta: 0.05,
        ..small(12)
    })
    .unwrap();
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(3);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut act = vec![0.0; 6];
    let mut b = vec![0.0; 12];
    let mut grid = OccupancyGrid::new(env.config().grid_cell);
    let (mut accepted, mut reverted) = (0, 0);
    for t in 0..6 {
        env.reset(task(t % 4, t), &mut rng, &mut obs);
        for _ in 0..60 {
            let before = env.obstacles().to_vec();
            spec.action.sample(&mut rng, &mut act);
            env.step(&act, &mut rng, &mut obs);
            env.perturbation_space().clone().sample(&mut rng, &mut b);
            b.iter_mut().for_each(|v| *v *= 3.0);
            let result = env.perturb(&b);
            let after = env.obstacles().to_vec();
            match result {
                Perturbation::Accepted => accepted += 1,
                Perturbation::RevertedInfeasible | Perturbation::RevertedProtected => {
                    reverted += 1;
                    assert_eq!(before, after);
                }
            }
            let s = env.robot_state();
            for (o, n) in before.iter().zip(&after) {
                for k in 0..4 {
                    assert!(
                        n[k] >= table3::MIN[k] && n[k] <= table3::MAX[k],
                        "θ out of Table 3 bounds: {n:?}"
                    );
                    // Eq. 5: |Δ| ≤ min(step, β·max(|min|,|max|)), here β binds for w, h
                    let bound =
                        table3::STEP[k].min(0.05 * table3::MIN[k].abs().max(table3::MAX[k].abs()));
                    assert!(
                        (n[k] - o[k]).abs() <= bound + 1e-6,
                        "Δθ_{k} = {} > {bound}",
                        n[k] - o[k]
                    );
                }
                if n != o {
                    assert!(
                        point_box_distance(s.object, n) >= OBJECT_RADIUS,
                        "obstacle moved onto the object"
                    );
                    assert!(
                        point_box_distance(s.base, n) >= BASE_RADIUS,
                        "obstacle moved onto the robot"
                    );
                    assert!(
                        point_box_distance(env.goal(), n) >= OBJECT_RADIUS,
                        "obstacle moved onto the goal"
                    );
                }
            }
            assert!(
                grid.feasible(&after, BASE_RADIUS, s.base, s.object, env.goal()),
                "accepted layout is infeasible"
            );
        }
    }
    assert!(accepted > 0);
    let stats = env.perturbation_stats();
    assert_eq!((stats.accepted, stats.reverted), (accepted, reverted));
}

/// The largest |θ − layout| over all obstacles and components after
/// 200 proposals leaning toward growing the three nearest obstacles and
/// moving them along +x, +y from one reset, the same after restoring the
/// reset's state, and how many of the first 200 were accepted.
fn drift_from_layout(bound: EgBound) -> (f32, f32, usize) {
    let mut env = PusherEnv::new(PusherConfig {
        eg_bound: bound,
        ..small(12)
    })
    .unwrap();
    let mut rng = rng_from_seed(5);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(task(1, 2), &mut rng, &mut obs);
    let layout = env.obstacles().to_vec();
    let start = env.save_state();
    let drift = |now: &[[f32; 4]]| {
        now.iter()
            .zip(&layout)
            .flat_map(|(n, l)| (0..4).map(move |k| (n[k] - l[k]).abs()))
            .fold(0.0f32, f32::max)
    };
    // proposals leaning one way (mean +0.5 per component), as a generator
    // that keeps growing and shifting obstacles
    let mut b = vec![0.0; 12];
    let mut propose = |env: &mut PusherEnv| {
        let mut accepted = 0;
        for _ in 0..200 {
            env.perturbation_space().clone().sample(&mut rng, &mut b);
            b.iter_mut().for_each(|v| *v = (*v + 0.5).min(1.0));
            if env.perturb(&b) == Perturbation::Accepted {
                accepted += 1;
            }
        }
        accepted
    };
    let accepted = propose(&mut env);
    let after = drift(env.obstacles());
    env.restore_state(&start);
    // the band is the loaded layout's: restoring the reset state restores it
    propose(&mut env);
    (after, drift(env.obstacles()), accepted)
}

#[test]
fn the_layout_bound_keeps_every_obstacle_within_eq5_of_its_layout() {
    // β = 0.2: x, y within ±0.1 m, w, h within ±0.06 m of the layout
    let band = (0..4)
        .map(|k| 0.2 * table3::MIN[k].abs().max(table3::MAX[k].abs()))
        .fold(0.0f32, f32::max);
    let (layout, again, accepted) = drift_from_layout(EgBound::Layout);
    assert!(accepted >= 3, "{accepted} proposals accepted");
    assert!(layout <= band + 1e-6, "drift {layout} > band {band}");
    assert!(
        again <= band + 1e-6,
        "drift {again} after restore > band {band}"
    );
    assert!(layout > 0.5 * band, "the band is used ({layout})");
    // per-proposal bounds let the same proposals add up past the band
    let (proposal, _, _) = drift_from_layout(EgBound::Proposal);
    assert!(
        proposal > band + 0.02,
        "proposals add up without the layout bound ({proposal} against {band})"
    );
}

#[test]
fn set_params_rejects_infeasible_layouts_and_moves_obstacles_in_the_live_world() {
    let mut env = PusherEnv::new(PusherConfig {
        n_obstacles: 2,
        tasks_per_train_env: 40,
        ..small(13)
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    // a task whose goal sits deep in the corner, so two bars can fence it in
    let t = (0..40)
        .map(|k| task(0, k))
        .find(|&t| {
            let g = env.suite_task(t).goal;
            g[0] <= -0.27 && g[1] <= -0.27
        })
        .expect("some goal lies in the corner");
    env.reset(t, &mut rng, &mut obs);
    let g = env.goal();
    let fence = [g[0] + 0.06, -0.35, 0.02, 0.3, -0.35, g[1] + 0.06, 0.3, 0.02];
    let before = env.save_state();
    assert_eq!(env.set_params(&fence), Perturbation::RevertedInfeasible);
    assert_eq!(
        env.save_state(),
        before,
        "a rejected θ leaves the environment unchanged"
    );
    assert_eq!(env.perturbation_stats().reverted, 1);

    // put a box right of the base, then drive into it: the base stops at the box
    let s = env.robot_state();
    let x = s.base[0] + 0.12;
    let feasible = [x, s.base[1], 0.02, 0.06, -0.45, 0.45, 0.02, 0.02];
    assert_eq!(env.set_params(&feasible), Perturbation::Accepted);
    let mut theta = vec![0.0; 8];
    env.params(&mut theta);
    assert_eq!(theta, feasible);
    for _ in 0..200 {
        env.step(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &mut rng, &mut obs);
    }
    let after = env.robot_state();
    assert!(
        after.base[0] < x - 0.01 - BASE_RADIUS + 0.003,
        "base at {:?} went through the box at x = {x}",
        after.base
    );
    assert!(
        after.base[0] > s.base[0] + 0.05,
        "base should have moved up to the box"
    );
}

#[test]
fn goal_space_context_and_phase_endpoints() {
    let mut env = PusherEnv::new(small(14)).unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(task(2, 1), &mut rng, &mut obs);
    let t = env.task();
    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    env.phase_endpoints(0, &mut a, &mut b);
    assert_eq!(a, env.robot_state().ee);
    assert_eq!(
        b,
        pre_push_point(t.object, t.goal),
        "phase 0 ends behind the object"
    );
    let off = ((b[0] - t.object[0]).powi(2) + (b[1] - t.object[1]).powi(2)).sqrt();
    assert!((off - PRE_PUSH_OFFSET).abs() < 1e-5);
    env.phase_endpoints(1, &mut a, &mut b);
    assert_eq!((a, b), (t.object, t.goal));
    let mut g = [0.0; 2];
    env.achieved_goal(&mut g);
    assert_eq!(g, env.robot_state().ee);
    let mut ctx = vec![0.0; env.spec().context_dim];
    env.context(&mut ctx);
    assert_eq!(ctx.len(), 24);
    assert!(ctx.iter().all(|v| v.abs() <= 1.0));
    // a sub-goal inside an obstacle is pushed out of it
    let o = env.obstacles()[0];
    let mut p = [o[0], o[1]];
    env.project_subgoal(&mut p);
    assert!(point_box_distance(p, &o) >= OBJECT_RADIUS - 1e-4);
    let mut far = [3.0, -3.0];
    env.project_subgoal(&mut far);
    assert!(env.spec().goal.contains(&far));
}

#[test]
fn a_pursued_sub_goal_redirects_the_exploration_term() {
    // moving the base away from the pre-push point but toward a pursued
    // end-effector sub-goal behind the robot pays with the sub-goal and costs
    // without it, or once the environment is told to pursue its target again
    let mut env = PusherEnv::new(PusherConfig {
        n_obstacles: 0,
        exploration_scale: 1.0,
        ..small(15)
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    // 10 steps away from the pre-push point after `pursue(env, sub-goal)`
    let mut run = |pursue: &dyn Fn(&mut PusherEnv, [f32; 2])| {
        env.reset(task(1, 0), &mut rng, &mut obs);
        let s = env.robot_state();
        let p = pre_push_point(s.object, env.goal());
        let away = [s.ee[0] - p[0], s.ee[1] - p[1]];
        let n = (away[0] * away[0] + away[1] * away[1]).sqrt();
        let u = [away[0] / n, away[1] / n];
        pursue(&mut env, [s.ee[0] + 0.1 * u[0], s.ee[1] + 0.1 * u[1]]);
        let act = [u[0], u[1], 0.0, 0.0, 0.0, 0.0];
        (0..10)
            .map(|_| env.step(&act, &mut rng, &mut obs).reward)
            .sum::<f32>()
    };
    let with = run(&|env, g| env.pursue(Some(&g)));
    let without = run(&|_, _| {});
    let again = run(&|env, g| {
        env.pursue(Some(&g));
        env.pursue(None);
    });
    assert!(
        with > 0.3 && without < -0.3,
        "with {with}, without {without}"
    );
    assert!((again - without).abs() < 1e-4, "{again} vs {without}");
}

#[test]
fn exploration_term_is_potential_based() {
    // every step's reward is scale · (Φ_p(s_{t−1}) − Φ_p(s_t)) / 0.05 with p the
    // phase the step started in (+150 on success), so the sum telescopes to
    // Φ_0(start) − Φ_0(key step) + Φ_1(key step) − Φ_1(end): checked along the
    // scripted pusher's solved episodes, through the phase switch
    let scale = 0.3;
    let mut env = PusherEnv::new(PusherConfig {
        n_obstacles: 0,
        ..small(15)
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut act = [0.0; 6];
    let mut ctl = ScriptedPusher::new();
    let phi = |env: &PusherEnv, p: usize| {
        let s = env.robot_state();
        phase_distance(p, s.ee, s.object, env.goal())
    };
    let mut solved = 0;
    for k in 0..3 {
        env.reset(task(1, k), &mut rng, &mut obs);
        ctl.reset();
        let (mut total, mut expect) = (0.0f64, 0.0f64);
        let start = phi(&env, 0);
        let mut switched_at = None;
        loop {
            let p = env.phase();
            let before = phi(&env, p);
            ctl.act(&env, &mut act);
            let out = env.step(&act, &mut rng, &mut obs);
            let r = scale * (before - phi(&env, p)) / 0.05
                + if out.success { GOAL_REWARD } else { 0.0 };
            assert!(
                (out.reward - r).abs() < 1e-3,
                "step reward {} vs {r}",
                out.reward
            );
            total += f64::from(out.reward);
            if p == 0 && env.phase() >= 1 {
                switched_at = Some((phi(&env, 0), phi(&env, 1)));
            }
            if out.success || out.truncated {
                let end = phi(&env, 1);
                if let Some((d0, d1)) = switched_at {
                    expect = f64::from(scale * (start - d0 + d1 - end) / 0.05);
                }
                if out.success {
                    solved += 1;
                    expect += f64::from(GOAL_REWARD);
                }
                break;
            }
        }
        assert!(
            switched_at.is_some(),
            "task {k}: the key step was not reached"
        );
        assert!(
            (total - expect).abs() < 1e-2,
            "task {k}: {total} vs {expect}"
        );
    }
    assert!(solved >= 2, "only {solved}/3 solved");
}

/// Drive the base straight at `dir` (arm held) until the end effector comes
/// within the goal tolerance of the object; the phase then.
fn phase_on_arrival(env: &mut PusherEnv, dir: [f32; 2]) -> usize {
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    for _ in 0..200 {
        env.step(&[dir[0], dir[1], 0.0, 0.0, 0.0, 0.0], &mut rng, &mut obs);
        let s = env.robot_state();
        let d = ((s.ee[0] - s.object[0]).powi(2) + (s.ee[1] - s.object[1]).powi(2)).sqrt();
        if d <= 0.045 {
            return env.phase();
        }
    }
    panic!("the end effector never reached the object");
}

/// An obstacle-free pusher reset with the robot at the origin (arm along +y,
/// end effector at y = 0.125), the object above it at y = 0.22 and the goal
/// at `goal`.
fn object_above_the_robot(env: &mut PusherEnv, goal: [f32; 2]) {
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(task(0, 0), &mut rng_from_seed(0), &mut obs);
    let p = [0.0, 0.0, 0.0, 0.22, goal[0], goal[1]];
    assert_eq!(
        env.set_task_params(&p),
        Perturbation::Accepted,
        "goal {goal:?}"
    );
    assert_eq!(env.phase(), 0);
}

fn obstacle_free() -> PusherEnv {
    PusherEnv::new(PusherConfig {
        n_obstacles: 0,
        ..small(4)
    })
    .unwrap()
}

#[test]
fn key_step_requires_the_pushing_side() {
    let mut env = obstacle_free();
    // arriving from below is the pushing side for a goal above the object,
    // the wrong side for a goal to its left or below it
    for (goal, want) in [([0.0, 0.4], 1), ([-0.3, 0.22], 0), ([0.25, 0.25], 0)] {
        object_above_the_robot(&mut env, goal);
        assert_eq!(
            phase_on_arrival(&mut env, [0.0, 1.0]),
            want,
            "goal {goal:?}: the key step is {}",
            if want == 1 {
                "due"
            } else {
                "not due (wrong side)"
            }
        );
        assert_eq!(env.on_pushing_side(), want == 1);
    }
}

#[test]
fn the_key_step_s_target_follows_a_nudged_object() {
    // robot at the origin, the object above it, the goal to its left:
    // driving up arrives on the wrong side and then shoves the object
    // upward, still in phase 0; the phase target the agent is given must be
    // the pre-push point behind the object where it is now
    let mut env = obstacle_free();
    let goal = [-0.3, 0.22];
    object_above_the_robot(&mut env, goal);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut rng = rng_from_seed(0);
    let (mut start, mut at_reset) = ([0.0; 2], [0.0; 2]);
    env.phase_endpoints(0, &mut start, &mut at_reset);
    let mut tracked = at_reset;
    env.track_target(&mut tracked);
    assert_eq!(tracked, at_reset, "nothing moved yet");
    for _ in 0..60 {
        env.step(&[0.0, 1.0, 0.0, 0.0, 0.0, 0.0], &mut rng, &mut obs);
    }
    assert_eq!(env.phase(), 0, "the wrong side is no key step");
    let object = env.robot_state().object;
    assert!(object[1] > 0.22 + 0.02, "the object was shoved: {object:?}");
    env.track_target(&mut tracked);
    assert_eq!(tracked, pre_push_point(object, goal));
    let moved = ((tracked[0] - at_reset[0]).powi(2) + (tracked[1] - at_reset[1]).powi(2)).sqrt();
    assert!(moved > 0.02, "the target moved {moved} m with the object");
}

#[test]
fn scripted_pusher_solves_tasks_among_obstacles() {
    // 24 fixed training tasks with the default 6 obstacles (8 environments × 3)
    let mut env = PusherEnv::new(PusherConfig {
        seed: 21,
        train_envs: 8,
        tasks_per_train_env: 3,
        ..small(21)
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut act = [0.0; 6];
    let (mut planned, mut blind) = (ScriptedPusher::new(), ScriptedPusher::obstacle_blind());
    let (mut solved, mut solved_blind) = (0, 0);
    for e in 0..8 {
        for k in 0..3 {
            for (ctl, count) in [(&mut planned, &mut solved), (&mut blind, &mut solved_blind)] {
                env.reset(task(e, k), &mut rng, &mut obs);
                ctl.reset();
                loop {
                    ctl.act(&env, &mut act);
                    let out = env.step(&act, &mut rng, &mut obs);
                    if out.success {
                        *count += 1;
                        break;
                    }
                    if out.truncated {
                        break;
                    }
                }
            }
        }
    }
    assert!(planned.has_plan(), "the last task had an object path");
    assert!(
        solved * 2 >= 24,
        "the planned pusher solved only {solved}/24 (blind {solved_blind}/24)"
    );
    assert!(
        solved > solved_blind,
        "planning should beat the obstacle-blind pusher: {solved} vs {solved_blind}"
    );
}

#[test]
fn config_round_trips_and_bad_values_name_the_field() {
    let c = PusherConfig::default();
    let json = serde_json::to_string(&c).unwrap();
    let back: PusherConfig = serde_json::from_str(&json).unwrap();
    assert_eq!(c, back);
    let partial: PusherConfig = serde_json::from_str(r#"{"seed": 4, "n_obstacles": 3}"#).unwrap();
    assert_eq!(
        (partial.seed, partial.n_obstacles, partial.horizon),
        (4, 3, c.horizon)
    );
    assert!(serde_json::from_str::<PusherConfig>(r#"{"n_obstacle": 3}"#).is_err());
    match PusherEnv::new(PusherConfig {
        physics_dt: -1.0,
        ..c.clone()
    }) {
        Err(PusherError::InvalidConfig { field, .. }) => assert_eq!(field, "physics_dt"),
        other => panic!("expected an invalid-config error, got {other:?}"),
    }
    match PusherEnv::new(PusherConfig {
        first_train_env: 1 << 20,
        ..c.clone()
    }) {
        Err(PusherError::InvalidConfig { field, .. }) => assert_eq!(field, "first_train_env"),
        other => panic!("expected an invalid-config error, got {other:?}"),
    }
    match PusherEnv::new(PusherConfig {
        first_train_env: usize::MAX,
        ..c.clone()
    }) {
        Err(PusherError::InvalidConfig { field, .. }) => assert_eq!(field, "first_train_env"),
        other => panic!("expected an invalid-config error, got {other:?}"),
    }
    match PusherEnv::new(PusherConfig { eg_beta: 2.0, ..c }) {
        Err(PusherError::InvalidConfig { field, .. }) => assert_eq!(field, "eg_beta"),
        other => panic!("expected an invalid-config error, got {other:?}"),
    }
}

#[test]
fn render_draws_obstacles_previous_outlines_and_paths() {
    let env = PusherEnv::new(small(16)).unwrap();
    let mut prev = vec![0.0; 24];
    env.params(&mut prev);
    prev[0] += 0.05;
    let overlay = Overlay {
        paths: vec![vec![vec![0.1, 0.1], vec![0.0, 0.0], vec![-0.2, -0.2]]],
        previous_params: Some(prev),
    };
    let scene = env.render(&overlay);
    let filled = scene
        .shapes
        .iter()
        .filter(|s| matches!(s, Shape::Rect { fill: Some(_), .. }))
        .count();
    let outlined = scene
        .shapes
        .iter()
        .filter(|s| {
            matches!(
                s,
                Shape::Rect {
                    fill: None,
                    stroke: Some(_),
                    ..
                }
            )
        })
        .count();
    let lines = scene
        .shapes
        .iter()
        .filter(|s| matches!(s, Shape::Line { .. }))
        .count();
    assert_eq!(filled, 4 + 6, "4 walls and 6 obstacles");
    assert_eq!(outlined, 6, "6 previous obstacles outlined");
    assert_eq!(lines, 2, "the sub-goal path and the arm");
    assert!(scene.caption.contains("pusher"));
    let plain = env.render(&Overlay::default());
    assert!(plain.shapes.len() < scene.shapes.len());
}

#[test]
fn observation_layout_and_ray_casts() {
    let mut env = PusherEnv::new(PusherConfig {
        n_obstacles: 1,
        ..small(18)
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let dim = env.spec().observation.flat_dim();
    assert_eq!(dim, obs_dim(16));
    assert_eq!(dim, 61);
    let mut obs = vec![0.0; dim];
    env.reset(task(0, 0), &mut rng, &mut obs);
    let s = env.robot_state();
    // a box 0.1 to the right of the base (its near face at 0.1 − 0.01)
    let theta = [s.base[0] + 0.1, s.base[1], 0.02, 0.04];
    assert_eq!(env.set_params(&theta), Perturbation::Accepted);
    env.observe(&mut obs);
    let close = |i: usize, want: [f32; 2], what: &str| {
        let got = [obs[i] * POSITION_SCALE, obs[i + 1] * POSITION_SCALE];
        assert!(
            (got[0] - want[0]).abs() < 1e-5 && (got[1] - want[1]).abs() < 1e-5,
            "{what}: {got:?} want {want:?}"
        );
    };
    let rel = |a: [f32; 2], b: [f32; 2]| [b[0] - a[0], b[1] - a[1]];
    close(0, s.base, "base");
    close(16, s.ee, "end effector");
    close(18, s.object, "object");
    close(22, env.goal(), "goal");
    assert_eq!(obs[24], 0.0);
    // the pushing-relevant relative vectors
    close(EE_TO_OBJECT, rel(s.ee, s.object), "ee → object");
    close(OBJECT_TO_GOAL, rel(s.object, env.goal()), "object → goal");
    close(BASE_TO_OBJECT, rel(s.base, s.object), "base → object");
    let pre = pre_push_point(s.object, env.goal());
    close(EE_TO_PRE_PUSH, rel(s.ee, pre), "ee → pre-push point");
    // the pre-push point lies behind the object, on the far side from the goal
    let (og, op) = (rel(s.object, env.goal()), rel(s.object, pre));
    assert!(og[0] * op[0] + og[1] * op[1] < 0.0);
    // every position-like value is within the unit range scale
    assert!(obs[..FIXED_DIM].iter().all(|v| v.abs() <= 2.0), "{obs:?}");
    let rays = &obs[FIXED_DIM..FIXED_DIM + 16];
    assert!(
        (rays[0] - 0.09 / 0.5).abs() < 1e-5,
        "ray 0 reads {}",
        rays[0]
    );
    assert!(rays.iter().all(|r| (0.0..=1.0).contains(r)));
    // the ray straight down hits the bottom wall (or stops at the range)
    let down = ((s.base[1] + HALF_MAP) / 0.5).min(1.0);
    assert!(
        (rays[12] - down).abs() < 1e-5,
        "ray 12 reads {} want {down}",
        rays[12]
    );
    // nearest obstacle, relative to the base and scaled
    let near = FIXED_DIM + 16;
    close(near, [0.1, 0.0], "nearest obstacle");
    assert!((obs[near + 2] - 0.02 / 0.3).abs() < 1e-6 && (obs[near + 3] - 0.04 / 0.3).abs() < 1e-6);
    assert_eq!(&obs[near + 4..], &[0.0; 8], "absent obstacles read zero");
    let mut pobs = vec![0.0; env.perturbation_obs_dim()];
    env.perturbation_obs(&mut pobs);
    assert_eq!(&pobs[0..2], &s.base);
    assert!((pobs[7] - theta[0] / 0.5).abs() < 1e-6);
}

#[test]
fn env_and_state_can_cross_threads() {
    fn send<T: Send + 'static>() {}
    send::<PusherEnv>();
    send::<eatc_pusher::PusherState>();
}

/// A proposal that would move an obstacle onto a pending sub-goal is
/// reverted as protected; the same proposal without protection is accepted.
#[test]
fn perturbations_never_cover_a_protected_subgoal() {
    let mut env = PusherEnv::new(PusherConfig {
        eg_beta: 0.05,
        ..small(12)
    })
    .unwrap();
    let spec = env.spec().clone();
    let mut rng = rng_from_seed(5);
    let mut obs = vec![0.0; spec.observation.flat_dim()];
    let mut b = vec![0.0; 12];
    let (mut protected, mut checked) = (0, 0);
    for t in 0..8 {
        env.reset(task(t % 4, t % 6), &mut rng, &mut obs);
        let state = env.save_state();
        for _ in 0..30 {
            env.restore_state(&state);
            env.perturbation_space().clone().sample(&mut rng, &mut b);
            let before = env.obstacles().to_vec();
            if env.perturb(&b) != Perturbation::Accepted {
                continue;
            }
            // protect the centre of an obstacle the proposal moved
            let Some(moved) = env
                .obstacles()
                .iter()
                .zip(&before)
                .find(|(a, o)| a != o)
                .map(|(a, _)| *a)
            else {
                continue;
            };
            env.restore_state(&state);
            let goal = [moved[0], moved[1]];
            assert!(point_box_distance(goal, &moved) < 0.01);
            checked += 1;
            match env.perturb_protecting(&b, &goal) {
                Perturbation::RevertedProtected => {
                    protected += 1;
                    assert_eq!(env.obstacles(), &before[..], "a refused proposal is undone");
                }
                other => panic!("covering proposal {other:?}"),
            }
        }
    }
    assert!(checked > 5 && protected == checked, "{protected}/{checked}");
    assert_eq!(env.perturbation_stats().protected, protected as u64);
}

#[test]
fn an_arm_pressed_against_a_box_lets_the_base_slide_along_it() {
    let mut env = PusherEnv::new(PusherConfig {
        n_obstacles: 2,
        ..small(13)
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    env.reset(task(0, 0), &mut rng, &mut obs);
    // the arm starts stretched along +y: a flat bar 2.5 mm above its tip
    // capsule, the second obstacle out of the way in a corner
    let s = env.robot_state();
    let bottom = s.ee[1] + 0.005 + 0.0025;
    let bar = [
        s.ee[0],
        bottom + 0.005,
        0.08,
        0.01,
        -0.45,
        -0.45,
        0.02,
        0.02,
    ];
    assert_eq!(env.set_params(&bar), Perturbation::Accepted);
    // drive up and right with the arm held: the tip meets the bar after one
    // step; the base must go on sliding right along it, not freeze
    for _ in 0..10 {
        env.step(&[1.0, 1.0, 0.0, 0.0, 0.0, 0.0], &mut rng, &mut obs);
        let now = env.robot_state();
        assert!(
            arm_clearance(now.base, &now.joints, env.obstacles()) >= -1e-5,
            "the arm went into the bar: {now:?}"
        );
    }
    let after = env.robot_state();
    let (dx, dy) = (after.base[0] - s.base[0], after.base[1] - s.base[1]);
    assert!(dy <= 0.003, "the base rose {dy} m into the bar's way");
    assert!(
        dx >= 0.02,
        "the base moved only {dx} m along the bar in 10 steps of 2.5 mm"
    );
}

#[test]
fn a_pursued_push_sub_goal_is_the_goal_the_observation_shows() {
    // in the push phase a pursued sub-goal (an object position) replaces the
    // final goal in the observation's goal entries, so that the agent sees
    // the push the sub-task pays for; reaching still shows the final goal
    // (the key step is measured for it), and so does the push phase once the
    // target is pursued again or with `observe_pursued_goal = false`
    let goals = |env: &PusherEnv| {
        let mut obs = vec![0.0; env.spec().observation.flat_dim()];
        env.observe(&mut obs);
        let at = |i: usize| [obs[i] * POSITION_SCALE, obs[i + 1] * POSITION_SCALE];
        (at(22), at(OBJECT_TO_GOAL), at(EE_TO_PRE_PUSH))
    };
    let rel = |a: [f32; 2], b: [f32; 2]| [b[0] - a[0], b[1] - a[1]];
    let near = |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5;
    for observe in [true, false] {
        let mut env = PusherEnv::new(PusherConfig {
            n_obstacles: 0,
            observe_pursued_goal: observe,
            ..small(4)
        })
        .unwrap();
        let goal = [0.0, 0.4];
        object_above_the_robot(&mut env, goal);
        let sub = [0.08, 0.3];
        env.pursue(Some(&[0.0, 0.1]));
        assert!(near(goals(&env).0, goal), "reaching shows the final goal");
        env.pursue(None);
        assert_eq!(phase_on_arrival(&mut env, [0.0, 1.0]), 1);
        let s = env.robot_state();
        env.pursue(Some(&sub));
        let (g, og, ep) = goals(&env);
        let shown = if observe { sub } else { goal };
        assert!(near(g, shown), "observe {observe}: goal {g:?}");
        assert!(near(og, rel(s.object, shown)), "observe {observe}: {og:?}");
        let pre = pre_push_point(s.object, shown);
        assert!(near(ep, rel(s.ee, pre)), "observe {observe}: {ep:?}");
        assert_eq!(env.observed_goal(), shown);
        env.pursue(None);
        assert!(near(goals(&env).0, goal), "the target pursued again");
    }
}

#[test]
fn the_path_selection_gives_the_generator_the_obstacles_nearest_the_push_line() {
    let mut env = PusherEnv::new(PusherConfig {
        eg_select: EgSelect::Path,
        ..small(3)
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut s_e = vec![0.0; env.perturbation_obs_dim()];
    for e in 0..4 {
        env.reset(task(e, 0), &mut rng, &mut obs);
        let (a, g) = (env.robot_state().object, env.goal());
        let mut d: Vec<(f32, usize)> = env
            .obstacles()
            .iter()
            .enumerate()
            .map(|(i, t)| (segment_box_distance(a, g, t), i))
            .collect();
        d.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let near = env.generator_obstacles();
        let want: Vec<usize> = d.iter().take(3).map(|x| x.1).collect();
        assert_eq!(near.to_vec(), want, "environment {e}");
        // the generator's observation lists the same obstacles, in order
        env.perturbation_obs(&mut s_e);
        for (j, &i) in near.iter().enumerate() {
            let t = env.obstacles()[i];
            assert!((s_e[7 + 4 * j] * HALF_MAP - t[0]).abs() < 1e-5);
            assert!((s_e[8 + 4 * j] * HALF_MAP - t[1]).abs() < 1e-5);
        }
    }
}

/// Of the first `envs` held-out environments whose push the obstacle-aware
/// scripted pusher solves from its key step, how many it fails after the
/// scripted blocker's proposal there (accepted proposals only).
fn pushes_the_blocker_stops(select: EgSelect, envs: usize) -> (usize, usize) {
    let mut env = PusherEnv::new(PusherConfig {
        eg_select: select,
        ..PusherConfig::default()
    })
    .unwrap();
    let mut rng = rng_from_seed(0);
    let mut obs = vec![0.0; env.spec().observation.flat_dim()];
    let mut act = [0.0; 6];
    let mut b = [0.0; 12];
    let finish = |env: &mut PusherEnv, rng: &mut eatc_core::Rng, obs: &mut [f32]| {
        let mut ctl = ScriptedPusher::new();
        let mut act = [0.0; 6];
        loop {
            ctl.act(env, &mut act);
            let out = env.step(&act, rng, obs);
            if out.success || out.terminated || out.truncated {
                return out.success;
            }
        }
    };
    let (mut blocked, mut solved) = (0, 0);
    for e in 0..envs {
        env.reset(
            env.spec().suite.task(Split::HeldOutEnv, e),
            &mut rng,
            &mut obs,
        );
        let mut ctl = ScriptedPusher::new();
        while env.phase() == 0 && env.steps() < 400 {
            ctl.act(&env, &mut act);
            env.step(&act, &mut rng, &mut obs);
        }
        if env.phase() == 0 {
            continue;
        }
        let key = env.save_state();
        if !finish(&mut env, &mut rng, &mut obs) {
            continue;
        }
        env.restore_state(&key);
        env.blocker_proposal(&mut b);
        if env.perturb(&b) == Perturbation::Accepted {
            solved += 1;
            blocked += usize::from(!finish(&mut env, &mut rng, &mut obs));
        }
    }
    (blocked, solved)
}

#[test]
fn the_scripted_blocker_stops_pushes_when_it_moves_the_obstacles_by_the_push_line() {
    let (path, n_path) = pushes_the_blocker_stops(EgSelect::Path, 30);
    let (base, n_base) = pushes_the_blocker_stops(EgSelect::Base, 30);
    assert!(
        path >= 3 && path > base,
        "the blocker stopped {path}/{n_path} pushes moving the obstacles by the push line, \
         {base}/{n_base} moving those by the base"
    );
}
