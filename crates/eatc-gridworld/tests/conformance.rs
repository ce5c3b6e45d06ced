//! The `eatc-core` conformance suite on all three tasks.

use eatc_core::conformance::{check_env, check_perturbable, check_restore, CheckConfig};
use eatc_gridworld::{GridConfig, GridEnv, TaskKind};

fn cfg() -> CheckConfig {
    CheckConfig {
        tasks: 6,
        steps: 300,
        seed: 11,
    }
}

#[test]
fn conformance_all_tasks() {
    for kind in TaskKind::ALL {
        let mut env = GridEnv::new(kind, GridConfig::default()).unwrap();
        check_env(&mut env, &cfg()).unwrap_or_else(|e| panic!("{kind}: {e}"));
        check_restore(&mut env, &cfg()).unwrap_or_else(|e| panic!("{kind}: {e}"));
        check_perturbable(&mut env, &cfg()).unwrap_or_else(|e| panic!("{kind}: {e}"));
    }
}

#[test]
fn conformance_with_other_seed_and_short_horizon() {
    for kind in TaskKind::ALL {
        let config = GridConfig {
            seed: 99,
            horizon: 37,
            exploration_scale: 8.0,
            ..GridConfig::default()
        };
        let mut env = GridEnv::new(kind, config).unwrap();
        check_env(&mut env, &cfg()).unwrap_or_else(|e| panic!("{kind}: {e}"));
        check_restore(&mut env, &cfg()).unwrap_or_else(|e| panic!("{kind}: {e}"));
    }
}
