//! The task parameters a curriculum may control besides θ (ALP-GMM "control
//! all", paper Table 11): the robot's start (its base position; the arm starts
//! in [`START_JOINTS`], so this fixes the end effector's start), the object's
//! position and the goal, as the flat vector
//! `[base x, base y, object x, object y, goal x, goal y]` (metres).
//!
//! Bounds come from the arena: each point may lie anywhere in the map with its
//! body's radius (and [`CLEARANCE`]) kept from the walls. A placement is valid
//! under the same rules as the suite's task sampler ([`crate::suite::draw_task`]),
//! `crate::placement`'s: base, stretched-out arm, object and goal disc clear of
//! the obstacles, walls and each other, neither phase already complete (end
//! effector or goal not already within the goal tolerance of the object), and
//! the feasibility check (robot → object → goal through free space, and the
//! object pushable to the goal: `crate::feasibility::Feasibility`) passing. An
//! invalid one is rejected and leaves the task unchanged.
//!
//! A valid one rebuilds the episode as a reset would with that task on the
//! current θ: the world's pristine sets, the current obstacles, robot and
//! object placed at rest, phase 0, the end effector's start and the
//! exploration potential recomputed, so the phase endpoints
//! ([`GoalEnv::phase_endpoints`](eatc_core::GoalEnv::phase_endpoints)), the
//! achieved goal and the observation all reflect the new task. The suite's
//! [`TaskRef`](eatc_core::TaskRef) is kept (the next reset reloads the suite's
//! task). The step count is kept: it is meant to be called right after a reset.

use crate::geometry::HALF_MAP;
use crate::placement::{placement_valid, Task, CLEARANCE};
use crate::world::{BASE_RADIUS, N_JOINTS, OBJECT_RADIUS, START_JOINTS};
use crate::PusherEnv;
use eatc_core::{Perturbation, Space};
use std::sync::OnceLock;

/// Length of the task-parameter vector.
pub(crate) const TASK_PARAM_DIM: usize = 6;

/// The bounds of the task parameters (the same for every configuration).
pub(crate) fn task_param_space() -> &'static Space {
    static SPACE: OnceLock<Space> = OnceLock::new();
    SPACE.get_or_init(|| {
        let rb = HALF_MAP - BASE_RADIUS - CLEARANCE;
        let ro = HALF_MAP - OBJECT_RADIUS - CLEARANCE;
        Space::Box {
            low: vec![-rb, -rb, -ro, -ro, -ro, -ro],
            high: vec![rb, rb, ro, ro, ro, ro],
        }
    })
}

/// Write `task` as a task-parameter vector.
pub(crate) fn write_task(task: &Task, out: &mut [f32]) {
    assert_eq!(out.len(), TASK_PARAM_DIM, "pusher task parameters length");
    out[..2].copy_from_slice(&task.robot);
    out[2..4].copy_from_slice(&task.object);
    out[4..6].copy_from_slice(&task.goal);
}

impl PusherEnv {
    /// Clip `p` into the task-parameter bounds, check the placement and, when
    /// valid, rebuild the episode with it (see the module docs).
    pub(crate) fn apply_task_params(&mut self, p: &[f32]) -> Perturbation {
        assert_eq!(p.len(), TASK_PARAM_DIM, "pusher task parameters length");
        let mut v = [0.0; TASK_PARAM_DIM];
        v.copy_from_slice(p);
        task_param_space().clip(&mut v);
        let task = Task {
            robot: [v[0], v[1]],
            object: [v[2], v[3]],
            goal: [v[4], v[5]],
        };
        if !placement_valid(
            &task,
            &self.ep.theta,
            self.config.goal_tolerance,
            &mut self.grid,
        ) {
            self.stats.reverted += 1;
            tracing::trace!(?task, "pusher: infeasible task placement rejected");
            return Perturbation::RevertedInfeasible;
        }
        self.ep.task = task;
        self.world.sets = self.template.clone();
        for (i, th) in self.ep.theta.iter().enumerate() {
            self.world.set_obstacle(i, th);
        }
        self.world.place(task.robot, &START_JOINTS, task.object);
        self.ep.servo = START_JOINTS;
        self.ep.phase = 0;
        self.ep.kin = self.world.kin(&START_JOINTS, &[0.0; N_JOINTS]);
        self.ep.start_ee = self.ep.kin.ee;
        self.ep.pursued = None;
        self.ep.prev_dist =
            crate::push::phase_distance(0, self.ep.kin.ee, self.ep.kin.object, task.goal);
        self.stats.accepted += 1;
        Perturbation::Accepted
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm_chain;
    use crate::geometry::dist;
    use crate::observation::obs_dim;
    use crate::PusherConfig;
    use eatc_core::{rng_from_seed, Env, EnvParams, GoalEnv, Restore, Split, TaskRef};

    fn env() -> PusherEnv {
        let config = PusherConfig {
            seed: 3,
            train_envs: 2,
            tasks_per_train_env: 2,
            test_envs: 1,
            heldout_tasks_per_train_env: 1,
            ..PusherConfig::default()
        };
        let mut env = PusherEnv::new(config).expect("pusher config");
        let mut obs = vec![0.0; env.spec().observation.flat_dim()];
        let t = TaskRef {
            split: Split::Train,
            env: 1,
            task: 0,
        };
        env.reset(t, &mut rng_from_seed(0), &mut obs);
        env
    }

    /// Obstacles of the test: all moved out of the way into the map's
    /// corner (-0.45, -0.45), so that the placements below are free.
    fn clear_layout(env: &mut PusherEnv) {
        let n = env.obstacles().len();
        let theta: Vec<f32> = (0..n).flat_map(|_| [-0.44, 0.44, 0.02, 0.02]).collect();
        // the current task may block this layout; try both orders
        if env.set_params(&theta) != Perturbation::Accepted {
            let p = [0.0, 0.0, -0.2, -0.1, -0.3, -0.3];
            assert_eq!(env.set_task_params(&p), Perturbation::Accepted);
            assert_eq!(env.set_params(&theta), Perturbation::Accepted);
        }
    }

    #[test]
    fn task_params_set_the_phase_endpoints_and_the_observation() {
        let mut env = env();
        clear_layout(&mut env);
        let space = env
            .task_param_space()
            .expect("pusher exposes task params")
            .clone();
        assert_eq!(space.flat_dim(), TASK_PARAM_DIM);
        let p = [0.1, -0.05, -0.2, 0.1, 0.3, -0.3];
        assert!(space.contains(&p));
        assert_eq!(env.set_task_params(&p), Perturbation::Accepted);
        let mut back = [0.0; TASK_PARAM_DIM];
        env.task_params(&mut back);
        assert_eq!(back, p);
        assert_eq!(env.phase(), 0);

        let (mut s, mut g) = ([0.0; 2], [0.0; 2]);
        env.phase_endpoints(0, &mut s, &mut g);
        let (_, _, ee) = arm_chain([0.1, -0.05], &START_JOINTS);
        assert!(
            dist(s, ee) < 1e-5,
            "phase 0 starts at the end effector {s:?} vs {ee:?}"
        );
        assert_eq!(
            g,
            crate::push::pre_push_point([-0.2, 0.1], [0.3, -0.3]),
            "phase 0 ends at the pre-push point behind the object"
        );
        env.phase_endpoints(1, &mut s, &mut g);
        assert_eq!((s, g), ([-0.2, 0.1], [0.3, -0.3]), "phase 1: object → goal");

        let mut obs = vec![0.0; obs_dim(env.config().n_rays)];
        env.observe(&mut obs);
        let m = |i: usize| [obs[i] * HALF_MAP, obs[i + 1] * HALF_MAP];
        assert!(dist(m(0), [0.1, -0.05]) < 1e-5, "base {:?}", &obs[..2]);
        assert!(dist(m(16), ee) < 1e-5, "end effector");
        assert!(dist(m(18), [-0.2, 0.1]) < 1e-5, "object");
        assert!(dist(m(22), [0.3, -0.3]) < 1e-5, "goal");
        assert_eq!(obs[24], 0.0, "phase flag");
        let mut achieved = [0.0; 2];
        env.achieved_goal(&mut achieved);
        assert!(dist(achieved, ee) < 1e-5);

        // the simulation continues from the new placement: with zero actions
        // nothing moves, and the object stays where it was put
        let mut rng = rng_from_seed(1);
        for _ in 0..5 {
            let out = env.step(&[0.0; crate::ACTION_DIM], &mut rng, &mut obs);
            assert!(!out.terminated);
        }
        let r = env.robot_state();
        assert!(
            dist(r.base, [0.1, -0.05]) < 1e-3,
            "base drifted to {:?}",
            r.base
        );
        assert!(
            dist(r.object, [-0.2, 0.1]) < 1e-3,
            "object drifted to {:?}",
            r.object
        );

        // a reset restores the suite's task
        let t = env.task_ref();
        env.reset(t, &mut rng, &mut obs);
        assert_eq!(env.task(), env.suite_task(t));
    }

    #[test]
    fn task_params_out_of_bounds_are_clipped_into_the_arena() {
        let mut env = env();
        clear_layout(&mut env);
        let p = [0.1, -0.05, -0.2, 0.1, -3.0, 0.0];
        assert_eq!(env.set_task_params(&p), Perturbation::Accepted);
        let mut back = [0.0; TASK_PARAM_DIM];
        env.task_params(&mut back);
        let lim = HALF_MAP - OBJECT_RADIUS - CLEARANCE;
        assert_eq!(back[4], -lim);
        assert!(env.task_param_space().is_some_and(|s| s.contains(&back)));
    }

    #[test]
    fn task_params_infeasible_placements_are_rejected_and_leave_the_task_unchanged() {
        let mut env = env();
        clear_layout(&mut env);
        // one obstacle in the middle of the map
        let mut theta = vec![0.0; env.param_space().flat_dim()];
        env.params(&mut theta);
        theta[..4].copy_from_slice(&[0.0, 0.0, 0.1, 0.1]);
        let ok = [0.25, -0.25, -0.2, 0.2, -0.3, -0.3];
        assert_eq!(env.set_task_params(&ok), Perturbation::Accepted);
        assert_eq!(env.set_params(&theta), Perturbation::Accepted);
        let before = env.save_state();
        let stats = env.perturbation_stats();

        let cases: [(&str, [f32; 6]); 5] = [
            (
                "object inside the obstacle",
                [0.25, -0.25, 0.0, 0.0, -0.3, -0.3],
            ),
            (
                "goal inside the obstacle",
                [0.25, -0.25, -0.2, 0.2, 0.02, 0.01],
            ),
            (
                "base inside the obstacle",
                [0.01, -0.02, -0.2, 0.2, -0.3, -0.3],
            ),
            ("object on the goal", [0.25, -0.25, -0.2, 0.2, -0.21, 0.2]),
            (
                "object under the base",
                [0.25, -0.25, 0.26, -0.25, -0.3, -0.3],
            ),
        ];
        for (what, p) in cases {
            assert_eq!(
                env.set_task_params(&p),
                Perturbation::RevertedInfeasible,
                "{what} must be rejected"
            );
            assert!(env.save_state() == before, "{what}: the task changed");
        }
        assert_eq!(env.perturbation_stats().reverted, stats.reverted + 5);
        let mut back = [0.0; TASK_PARAM_DIM];
        env.task_params(&mut back);
        assert_eq!(back, ok);

        // a wall of four obstacles (h ≤ 0.3 each, Table 3) along x = 0
        // cutting the object off from a robot on the other side
        let mut wall = theta.clone();
        for (j, y) in [-0.375, -0.125, 0.125, 0.375].into_iter().enumerate() {
            wall[4 * j..4 * j + 4].copy_from_slice(&[0.0, y, 0.02, 0.3]);
        }
        let left = [-0.3, -0.3, -0.25, 0.2, -0.35, 0.0];
        assert_eq!(env.set_task_params(&left), Perturbation::Accepted);
        assert_eq!(env.set_params(&wall), Perturbation::Accepted);
        let right_robot = [0.3, -0.3, -0.25, 0.2, -0.35, 0.0];
        assert_eq!(
            env.set_task_params(&right_robot),
            Perturbation::RevertedInfeasible,
            "a robot cut off from the object must be rejected"
        );
        // an object too close to the wall to be pushed away from it (the
        // robot cannot stand behind it) is rejected although the base can
        // reach it: push feasibility
        let jammed = [-0.3, -0.3, -0.15, 0.2, -0.3, 0.1];
        assert_eq!(
            env.set_task_params(&jammed),
            Perturbation::RevertedInfeasible,
            "an object that cannot be pushed to the goal must be rejected"
        );
    }
}
