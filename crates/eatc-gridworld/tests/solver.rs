//! Each task is solvable: the scripted BFS policy completes ≥ 95 % of the 100
//! test environments of every task.

use eatc_core::{Split, TaskRef};
use eatc_gridworld::{solver, GridConfig, GridEnv, Status, TaskKind};

fn success_rate(kind: TaskKind, split: Split, n: usize) -> (f64, Vec<Status>) {
    let mut env = GridEnv::new(kind, GridConfig::default()).unwrap();
    let mut solved = 0;
    let mut failures = Vec::new();
    for e in 0..n {
        let out = solver::solve(
            &mut env,
            TaskRef {
                split,
                env: e,
                task: 0,
            },
            1000 + e as u64,
        );
        if out.success {
            solved += 1;
            assert!(out.episode_return >= kind.key_steps() as f32 * kind.key_step_reward());
        } else {
            failures.push(out.status);
        }
    }
    (solved as f64 / n as f64, failures)
}

#[test]
fn bfs_solver_solves_test_envs_of_every_task() {
    for kind in TaskKind::ALL {
        let (rate, failures) = success_rate(kind, Split::HeldOutEnv, 100);
        eprintln!("{kind}: solved {rate:.2} of the test environments; failures {failures:?}");
        assert!(
            rate >= 0.95,
            "{kind}: solver success {rate} < 0.95 ({failures:?})"
        );
    }
}

#[test]
fn bfs_solver_solves_training_envs() {
    for kind in TaskKind::ALL {
        let (rate, failures) = success_rate(kind, Split::Train, 250);
        eprintln!("{kind}: solved {rate:.2} of the training environments; failures {failures:?}");
        assert!(rate >= 0.95, "{kind}: solver success {rate} < 0.95");
    }
}
